//! The teacher's advice reaches the learner's field: with fixed seeds, a
//! learner advised by the geometric controller docks far more often during
//! the taught trials than the same learner without advice, and the advice
//! stops when the taught trials are over.

use topoq_sim::experiment::{teach_run, train_run, ExperimentConfig, Teacher};
use topoq_sim::teacher::Geometric;

fn teacher(cfg: &ExperimentConfig) -> Teacher {
    Teacher {
        controller: Geometric::default(),
        gain: 1.0,
        width: cfg
            .learner
            .axes
            .iter()
            .map(|a| 1.5 * (a.max - a.min) / (a.cells - 1) as f64)
            .collect(),
    }
}

fn docked(r: &topoq_sim::experiment::RunResult, from: usize, to: usize) -> usize {
    r.trials[from..to].iter().filter(|e| e.docked).count()
}

#[test]
fn advice_makes_the_taught_trials_dock_and_stops_after_them() {
    let cfg = ExperimentConfig::default();
    let t = teacher(&cfg);
    let (alone, _) = train_run(&cfg, 3, 80, 2, |_, _| {}).unwrap();
    let taught = teach_run(&cfg, 3, 80, 60, &t, 2, |_, _| {}).unwrap();
    let (a, b) = (docked(&alone, 20, 60), docked(&taught, 20, 60));
    assert!(
        b >= 20 && b >= 3 * a.max(1),
        "docked in trials 21-60: {b} taught vs {a} alone"
    );

    // With no taught trials it is exactly the plain run: the teacher path
    // changes nothing else.
    let none = teach_run(&cfg, 3, 80, 0, &t, 2, |_, _| {}).unwrap();
    assert_eq!(none, alone);
}
