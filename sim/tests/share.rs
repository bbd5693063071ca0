//! Robots sharing one brain: one robot alone is exactly the training of
//! `train_run`, and with fixed seeds two robots on one brain dock more in
//! their first 150 trials each than one robot alone does; a robot that finds
//! no room in a crowded arena waits for it.

use topoq_sim::experiment::{shared_run, train_run, ExperimentConfig, Layout};

#[test]
fn one_robot_is_train_run_and_two_learn_sooner_per_robot() {
    let cfg = ExperimentConfig::default();
    let (single, _) = train_run(&cfg, 4, 40, 1, |_, _| {}).unwrap();
    let alone = shared_run(&cfg, 4, 1, 40, Layout::OneArena, || {}).unwrap();
    assert_eq!(alone.len(), 1);
    assert_eq!(alone[0], single.trials);

    let docked = |v: &[Vec<topoq_sim::experiment::Episode>]| -> f64 {
        let n: usize = v
            .iter()
            .map(|l| l.iter().filter(|e| e.docked).count())
            .sum();
        n as f64 / v.len() as f64
    };
    let (mut one, mut two) = (0.0, 0.0);
    for seed in [1, 2, 3] {
        one += docked(&shared_run(&cfg, seed, 1, 150, Layout::OneArena, || {}).unwrap());
        let pair = shared_run(&cfg, seed, 2, 150, Layout::OneArena, || {}).unwrap();
        assert_eq!(pair.len(), 2);
        assert!(pair.iter().all(|l| l.len() == 150));
        two += docked(&pair);
    }
    assert!(
        two > 1.3 * one,
        "docked per robot in 150 trials, 3 seeds: {two} with two robots vs {one} alone"
    );
}

/// Three robots crowd the default arena: a reset finds no room in a few
/// percent of draws while the others are out in it. Such a robot waits for
/// room instead of failing every robot's run (each of these seeds failed
/// before, at its first reset or later, and each run has a robot that
/// waited), and the run stays deterministic.
#[test]
fn a_robot_without_room_waits_instead_of_ending_the_run() {
    let cfg = ExperimentConfig::default();
    for seed in [0, 2, 4, 6] {
        let team = shared_run(&cfg, seed, 3, 40, Layout::OneArena, || {})
            .unwrap_or_else(|e| panic!("seed {seed}: {e:#}"));
        assert_eq!(team.len(), 3);
        assert!(team.iter().all(|l| l.len() == 40), "seed {seed}");
        let waits: u32 = team.iter().flatten().map(|e| e.waited).sum();
        assert!(waits > 0, "seed {seed}: no robot waited for room");
        if seed == 0 {
            let again = shared_run(&cfg, seed, 3, 40, Layout::OneArena, || {}).unwrap();
            assert_eq!(again, team);
        }
    }
}
