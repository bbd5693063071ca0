//! The learner through its public interface: learning on a toy task, the
//! gated update, terminal versus truncated targets, determinism, resuming
//! from a document, d-dimensional fields, and refusing bad input and bad
//! configurations. Fixed seeds throughout.

mod drive;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use topoq_server::learn::config::{AxisConfig, LearnerConfig, Method};
use topoq_server::learn::learner::{AgentState, AnyLearner, Decision, Learner, Mode, NfqLearner};
use topoq_server::learn::qlearn::End;
use topoq_server::learn::state::{from_document, to_document};
use topoq_server::learn::suggestion::Suggestion;

fn toy_config(method: Method, seed: u64) -> LearnerConfig {
    let mut c = LearnerConfig {
        method,
        seed,
        sensor_dim: 2,
        ..LearnerConfig::default()
    };
    c.state_map.neurons = 4;
    // The default distance weights are the 8 docking sensors'; the toy
    // task has 2 sensors, weighted alike.
    c.state_map.scale.clear();
    c
}

/// The paying region of the toy task: steering above +0.2 rad and speed
/// above 2.5 (a corner of the field, about 18 % of its cells with the
/// speed axis overhanging to 6).
fn pays(a: &[f64]) -> bool {
    a[0] > 0.2 && a[1] > 2.5
}

/// One-state bandit episodes: act once, get 1 in the paying region and 0
/// elsewhere, terminal.
fn train_bandit(l: &mut AnyLearner, episodes: usize) {
    let x = [0.3, 0.7];
    let mut agent = AgentState::default();
    for _ in 0..episodes {
        let d = l.step(&mut agent, &x, None, Mode::Learn).unwrap();
        let r = if pays(&d.action) { 1.0 } else { 0.0 };
        l.end(&mut agent, &x, r, End::Terminated).unwrap();
    }
}

fn greedy(l: &mut AnyLearner, x: &[f64]) -> Decision {
    l.step(&mut AgentState::default(), x, None, Mode::Greedy)
        .unwrap()
}

#[test]
fn nfq_finds_the_paying_region_within_a_few_hundred_steps() {
    for seed in [1, 2, 3] {
        let mut l = AnyLearner::new(toy_config(Method::Nfq, seed)).unwrap();
        // Untrained, the greedy choice does not pay: what follows is learned.
        let before = greedy(&mut l, &[0.3, 0.7]);
        assert!(!pays(&before.action), "seed {seed}: pays untrained");
        train_bandit(&mut l, 300);
        let d = greedy(&mut l, &[0.3, 0.7]);
        assert!(d.settled);
        assert!(pays(&d.action), "seed {seed}: greedy action {:?}", d.action);
    }
}

#[test]
fn discrete_baseline_learns_the_toy_task_too() {
    let mut l = AnyLearner::new(toy_config(Method::Discrete, 4)).unwrap();
    let before = greedy(&mut l, &[0.3, 0.7]);
    assert!(!pays(&before.action), "pays untrained: {:?}", before.action);
    train_bandit(&mut l, 300);
    let d = greedy(&mut l, &[0.3, 0.7]);
    assert!(pays(&d.action), "greedy action {:?}", d.action);
}

#[test]
fn the_update_touches_only_the_winner_blob() {
    let mut l = AnyLearner::new(toy_config(Method::Nfq, 9)).unwrap();
    train_bandit(&mut l, 5);
    let mut agent = AgentState::default();
    let x = [0.1, 0.9];
    l.step(&mut agent, &x, None, Mode::Learn).unwrap();
    let gate: Vec<usize> = agent.pending_gate().unwrap().iter().map(|g| g.0).collect();
    assert!(!gate.is_empty() && gate.len() < l.action_space().cells() / 4);
    let before = l.q_maps().unwrap().clone();
    l.end(&mut agent, &x, 1.0, End::Terminated).unwrap();
    let after = l.q_maps().unwrap();
    for s in 0..before.neurons() {
        for r in 0..before.cells() {
            let changed = before.q_map(s)[r] != after.q_map(s)[r];
            if changed {
                assert!(
                    gate.contains(&r),
                    "neuron {s} cell {r} outside the winner blob"
                );
            }
        }
    }
    assert!((0..before.neurons()).any(|s| before.q_map(s) != after.q_map(s)));
}

fn exact_config() -> LearnerConfig {
    let mut c = toy_config(Method::Nfq, 0);
    c.state_map.neurons = 1;
    c.motor_map.q_noise = 0.0;
    c.qlearn.alpha = 1.0;
    c.qlearn.gamma = 1.0;
    c
}

#[test]
fn terminal_targets_do_not_bootstrap_and_truncated_ones_do() {
    for end in [End::Terminated, End::Truncated] {
        let mut l = AnyLearner::new(exact_config()).unwrap();
        let mut agent = AgentState::default();
        l.step(&mut agent, &[0.0, 0.0], None, Mode::Learn).unwrap();
        let gate = agent.pending_gate().unwrap().to_vec();
        l.end(&mut agent, &[0.0, 0.0], 0.0, end).unwrap();
        let q = l.q_maps().unwrap().q_map(0);
        for (r, g) in gate {
            // One neuron, so y^sm2 = 1; alpha = 1: q = 0.5 + g (target - 0.5).
            let target = match end {
                End::Terminated => 0.0,
                End::Truncated => 0.5, // r = 0 plus gamma * max Q (still 0.5)
            };
            let expected = 0.5 + g * (target - 0.5);
            assert!(
                (q[r] - expected).abs() < 1e-12,
                "{end:?}: {} vs {expected}",
                q[r]
            );
        }
    }
}

/// Q(lambda): a reward at the end of an episode reaches the episode's first
/// decision through its trace, by exactly alpha * gamma lambda * y^dmm *
/// (TD error), where the TD error is measured against max Q at the later
/// state; with lambda = 0 the first decision only sees the bootstrap, as in
/// eq. (7).
#[test]
fn lambda_carries_a_later_reward_back_to_earlier_decisions() {
    let (x0, x1) = ([0.0, 0.0], [1.0, 1.0]);
    let (q0, alpha, gamma) = (0.3, 0.5, 0.8);
    // The reward that makes every target of the warm-up the ground level.
    let level = q0 - gamma * q0;
    for lambda in [0.0, 0.5, 1.0] {
        let mut c = toy_config(Method::Nfq, 0);
        c.state_map.neurons = 2;
        c.state_map.sm2_nearest = Some(1);
        c.motor_map.q0 = q0;
        c.motor_map.q_noise = 0.0;
        c.qlearn.alpha = alpha;
        c.qlearn.gamma = gamma;
        c.qlearn.lambda = lambda;
        let mut l = AnyLearner::new(c).unwrap();
        let mut agent = AgentState::default();
        // Place the two neurons on the two states. Every target of this
        // episode is the flat ground level, so no Q-value moves (beyond
        // rounding).
        l.step(&mut agent, &x0, None, Mode::Learn).unwrap();
        l.step(&mut agent, &x1, Some(level), Mode::Learn).unwrap();
        l.end(&mut agent, &x1, level, End::Truncated).unwrap();
        let flat = l.q_maps().unwrap().clone();
        assert!((0..2).all(|s| flat.q_map(s).iter().all(|q| (q - q0).abs() < 1e-12)));

        l.step(&mut agent, &x0, None, Mode::Learn).unwrap();
        let s0 = agent.last_winner().unwrap();
        let gate0 = agent.pending_gate().unwrap().to_vec();
        l.step(&mut agent, &x1, Some(level), Mode::Learn).unwrap();
        let s1 = agent.last_winner().unwrap();
        assert_ne!(s0, s1, "the two states share a neuron");
        assert_eq!(agent.traced_values() > 0, lambda > 0.0);
        l.end(&mut agent, &x1, 1.0, End::Terminated).unwrap();
        assert_eq!(
            agent.traced_values(),
            0,
            "the episode's end clears the trace"
        );

        // The second transition's TD error is 1 - max Q(x1) = 1 - q0.
        let q = l.q_maps().unwrap().q_map(s0);
        for &(r, g) in &gate0 {
            let expected = q0 + alpha * gamma * lambda * g * (1.0 - q0);
            assert!(
                (q[r] - expected).abs() < 1e-12,
                "lambda {lambda}, cell {r}: {} vs {expected}",
                q[r]
            );
        }
        let untouched = (0..q.len()).filter(|r| !gate0.iter().any(|g| g.0 == *r));
        assert!(untouched.into_iter().all(|r| q[r] == flat.q_map(s0)[r]));
    }
}

/// A trace never outlives its episode: ends, abandoning, a new episode
/// (reward None) and greedy steps all start the next one untraced.
#[test]
fn traces_end_with_their_episode() {
    let mut l = AnyLearner::new(toy_config(Method::Nfq, 5)).unwrap();
    let mut agent = AgentState::default();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut x = || [rng.random_range(0.0..1.0), rng.random_range(0.0..1.0)];
    let mut traced = |l: &mut AnyLearner, agent: &mut AgentState| {
        l.step(agent, &x(), None, Mode::Learn).unwrap();
        for _ in 0..3 {
            l.step(agent, &x(), Some(0.1), Mode::Learn).unwrap();
        }
        assert!(agent.traced_values() > 0);
    };
    for end in [End::Terminated, End::Truncated] {
        traced(&mut l, &mut agent);
        l.end(&mut agent, &[0.5, 0.5], 1.0, end).unwrap();
        assert_eq!(agent.traced_values(), 0, "{end:?}");
    }
    traced(&mut l, &mut agent);
    agent.abandon();
    assert_eq!(agent.traced_values(), 0, "abandon");
    traced(&mut l, &mut agent);
    l.step(&mut agent, &[0.5, 0.5], None, Mode::Learn).unwrap();
    assert_eq!(agent.traced_values(), 0, "a new episode");
    traced(&mut l, &mut agent);
    l.step(&mut agent, &[0.5, 0.5], Some(0.1), Mode::Greedy)
        .unwrap();
    l.step(&mut agent, &[0.5, 0.5], None, Mode::Greedy).unwrap();
    assert_eq!(agent.traced_values(), 0, "greedy steps");
}

/// A version-1 document (saved before Q(lambda)) resumes with the one-step
/// rule it learned with, not with today's default.
#[test]
fn documents_from_before_the_traces_resume_with_the_one_step_rule() {
    let l = AnyLearner::new(LearnerConfig::default()).unwrap();
    let mut v: serde_json::Value = serde_json::from_slice(&to_document(&l)).unwrap();
    v["version"] = 1.into();
    let q = v["learner"]["nfq"]["config"]["qlearn"]
        .as_object_mut()
        .unwrap();
    q.remove("lambda");
    q.remove("trace_cutoff");
    let old = from_document(&serde_json::to_vec(&v).unwrap()).unwrap();
    assert_eq!(old.config().qlearn.lambda, 0.0);
    assert_eq!(
        to_document(&old),
        to_document(&{
            let mut c = LearnerConfig::default();
            c.qlearn.lambda = 0.0;
            AnyLearner::new(c).unwrap()
        })
    );
}

/// Drives a learner with a seeded stream of uniform inputs; rewards and
/// ends come from the stream too, so two runs see identical inputs.
fn drive(
    l: &mut AnyLearner,
    agent: &mut AgentState,
    inputs: &mut ChaCha8Rng,
    steps: usize,
) -> Vec<Decision> {
    let dim = l.config().sensor_dim;
    drive::episodes(l, agent, inputs, steps, 8, |rng| {
        (0..dim).map(|_| rng.random_range(0.0..1.0)).collect()
    })
}

#[test]
fn same_seed_same_inputs_bit_identical_actions() {
    for method in [Method::Nfq, Method::Discrete, Method::Random] {
        let cfg = LearnerConfig {
            method,
            seed: 42,
            ..LearnerConfig::default()
        };
        let mut a = AnyLearner::new(cfg.clone()).unwrap();
        let mut b = AnyLearner::new(cfg).unwrap();
        let da = drive(
            &mut a,
            &mut AgentState::default(),
            &mut ChaCha8Rng::seed_from_u64(1),
            300,
        );
        let db = drive(
            &mut b,
            &mut AgentState::default(),
            &mut ChaCha8Rng::seed_from_u64(1),
            300,
        );
        assert_eq!(da, db, "{method:?}");
        assert_eq!(to_document(&a), to_document(&b));
        // A different seed must give a different run, or the test proves nothing.
        let mut c = AnyLearner::new(LearnerConfig {
            method,
            seed: 43,
            ..LearnerConfig::default()
        })
        .unwrap();
        let dc = drive(
            &mut c,
            &mut AgentState::default(),
            &mut ChaCha8Rng::seed_from_u64(1),
            300,
        );
        assert_ne!(da, dc, "{method:?}");
    }
}

/// Reading a map is not learning: greedy steps on a brain that has seen
/// no input yet must not place its state map's neurons at their inputs
/// (they once did, all of them, at every greedy step). The random
/// baseline is left out: its greedy action is a draw, so its generator
/// moves, by design.
#[test]
fn greedy_steps_leave_a_fresh_brain_unchanged() {
    for method in [Method::Nfq, Method::Discrete] {
        for kind in ["neural_gas", "growing"] {
            let mut cfg = LearnerConfig {
                method,
                seed: 5,
                ..LearnerConfig::default()
            };
            cfg.state_map.kind = serde_json::from_value(serde_json::json!(kind)).unwrap();
            let mut l = AnyLearner::new(cfg).unwrap();
            let before = to_document(&l);
            let mut agent = AgentState::default();
            let mut rng = ChaCha8Rng::seed_from_u64(9);
            for _ in 0..20 {
                let x: Vec<f64> = (0..8).map(|_| rng.random_range(0.0..1.0)).collect();
                let d = l.step(&mut agent, &x, None, Mode::Greedy).unwrap();
                assert!(d.action.iter().all(|a| a.is_finite()));
            }
            assert_eq!(to_document(&l), before, "{method:?} {kind}");
            // Learning still places the map from its first input.
            let x = [0.25; 8];
            l.step(&mut agent, &x, None, Mode::Learn).unwrap();
            l.step(&mut agent, &x, Some(0.1), Mode::Learn).unwrap();
            assert_ne!(to_document(&l), before, "{method:?} {kind}");
        }
    }
}

#[test]
fn save_load_continue_equals_the_uninterrupted_run() {
    for method in [Method::Nfq, Method::Discrete, Method::Random] {
        let cfg = LearnerConfig {
            method,
            seed: 7,
            ..LearnerConfig::default()
        };
        let mut whole = AnyLearner::new(cfg.clone()).unwrap();
        let mut wa = AgentState::default();
        let mut inputs = ChaCha8Rng::seed_from_u64(3);
        let mut expected = drive(&mut whole, &mut wa, &mut inputs, 200);
        expected.extend(drive(&mut whole, &mut wa, &mut inputs, 200));

        let mut first = AnyLearner::new(cfg).unwrap();
        let mut fa = AgentState::default();
        let mut inputs = ChaCha8Rng::seed_from_u64(3);
        let mut got = drive(&mut first, &mut fa, &mut inputs, 200);
        // Save mid-episode: the agent's pending transition travels too.
        let doc = to_document(&first);
        let agent_doc = serde_json::to_vec(&fa).unwrap();
        drop(first);
        let mut resumed = from_document(&doc).unwrap();
        let mut ra: AgentState = serde_json::from_slice(&agent_doc).unwrap();
        got.extend(drive(&mut resumed, &mut ra, &mut inputs, 200));
        assert_eq!(got, expected, "{method:?}");
        assert_eq!(to_document(&resumed), to_document(&whole), "{method:?}");
    }
}

/// The docking default's speed axis runs past the robot's top speed: nf-Q
/// must clamp its decisions into the limit, and reach the limit itself;
/// the discrete and random methods must draw from the limit alone.
#[test]
fn decisions_stay_inside_each_axis_limit() {
    let cfg = LearnerConfig::default();
    let (lo, hi) = cfg.axes[1].range();
    assert!(hi < cfg.axes[1].max, "the default overhangs its limit");
    for method in [Method::Nfq, Method::Discrete, Method::Random] {
        let mut l = AnyLearner::new(LearnerConfig {
            method,
            seed: 5,
            ..cfg.clone()
        })
        .unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut agent = AgentState::default();
        let mut top = 0.0f64;
        for step in 0..400 {
            let x: Vec<f64> = (0..8).map(|_| rng.random_range(0.0..1.0)).collect();
            let reward = (step % 20 != 0).then_some(0.1);
            let d = l.step(&mut agent, &x, reward, Mode::Learn).unwrap();
            let v = d.action[1];
            assert!(
                (lo..=hi).contains(&v),
                "{method:?}: speed {v} outside [{lo}, {hi}]"
            );
            top = top.max(v);
            if step % 20 == 19 {
                l.end(&mut agent, &x, 0.0, End::Truncated).unwrap();
            }
        }
        // Exploration covers the overhang, which all stands for the limit.
        if method != Method::Random {
            assert_eq!(top, hi, "{method:?}");
        }
    }
}

#[test]
fn fields_of_one_two_and_three_dimensions_run_the_same_code() {
    let axis = |cells| AxisConfig {
        name: "a".into(),
        unit: "u".into(),
        min: -1.0,
        max: 1.0,
        cells,
        limit: None,
    };
    for axes in [
        vec![axis(31)],
        vec![axis(11), axis(9)],
        vec![axis(9), axis(9), axis(9)],
    ] {
        let d = axes.len();
        let mut cfg = toy_config(Method::Nfq, 5);
        cfg.axes = axes;
        let mut l = AnyLearner::new(cfg).unwrap();
        let decisions = drive(
            &mut l,
            &mut AgentState::default(),
            &mut ChaCha8Rng::seed_from_u64(2),
            100,
        );
        assert!(!decisions.is_empty());
        for dec in &decisions {
            assert_eq!(dec.action.len(), d);
            assert!(
                dec.action.iter().all(|a| (-1.0..=1.0).contains(a)),
                "{:?}",
                dec.action
            );
        }
        let settled = decisions.iter().filter(|d| d.settled).count();
        assert!(settled * 10 >= decisions.len() * 9, "d = {d}");
        assert!(l.q_maps().unwrap().is_consistent());
    }
}

#[test]
fn bad_input_is_refused_and_changes_nothing() {
    let mut l = AnyLearner::new(LearnerConfig {
        seed: 1,
        ..LearnerConfig::default()
    })
    .unwrap();
    let mut agent = AgentState::default();
    drive(&mut l, &mut agent, &mut ChaCha8Rng::seed_from_u64(4), 50);
    l.step(&mut agent, &[0.5; 8], None, Mode::Learn).unwrap();
    let before = (to_document(&l), agent.clone());
    let bad_inputs: Vec<(Vec<f64>, Option<f64>)> = vec![
        (vec![0.5; 7], Some(0.1)),
        (vec![0.5; 9], Some(0.1)),
        (vec![f64::NAN; 8], Some(0.1)),
        ([vec![0.5; 7], vec![f64::INFINITY]].concat(), Some(0.1)),
        (vec![0.5; 8], Some(f64::NAN)),
        (vec![0.5; 8], Some(f64::NEG_INFINITY)),
        (vec![1e300; 8], Some(0.1)),
        (vec![0.5; 8], Some(1e300)),
    ];
    for (x, r) in &bad_inputs {
        assert!(
            l.step(&mut agent, x, *r, Mode::Learn).is_err(),
            "{x:?} {r:?}"
        );
        assert!(
            l.end(&mut agent, x, r.unwrap_or(0.0), End::Truncated)
                .is_err()
                || r.is_none()
        );
        assert_eq!(
            (to_document(&l), agent.clone()),
            before,
            "{x:?} {r:?} changed the learner"
        );
    }
    let bad = Suggestion {
        center: vec![0.0],
        width: vec![0.1],
        gain: 1.0,
        ttl_steps: 1,
    };
    assert!(l.suggest(&mut agent, bad).is_err());
    let bad = Suggestion {
        center: vec![0.0, f64::NAN],
        width: vec![0.1],
        gain: 1.0,
        ttl_steps: 1,
    };
    assert!(l.suggest(&mut agent, bad).is_err());
    let bad = Suggestion {
        center: vec![0.0, 1.0],
        width: vec![0.1],
        gain: 1.0,
        ttl_steps: 1000,
    };
    assert!(l.suggest(&mut agent, bad).is_err());
    // Finite, but infinite or zero once in cells: the blob would be NaN.
    for (center, width, gain) in [
        (vec![1.7e308, 0.0], vec![1e308], 1.0),
        (vec![0.0, 1.0], vec![1e-320], 1.0),
        (vec![0.0, 1.0], vec![0.1], 1e300),
    ] {
        let bad = Suggestion {
            center,
            width,
            gain,
            ttl_steps: 5,
        };
        assert!(l.suggest(&mut agent, bad.clone()).is_err(), "{bad:?}");
    }
    assert_eq!(agent.active_suggestions(), 0);
}

/// An agent state deserialised to resume an episode is checked against
/// the learner it is used with: one from a learner with a larger field
/// and more neurons, or one edited, is refused (its gate, traces or
/// suggestions would index past the maps, or count a lifetime down from 0)
/// and changes nothing; its own learner takes it.
#[test]
fn an_agent_state_that_does_not_fit_the_learner_is_refused() {
    let cfg = LearnerConfig {
        seed: 3,
        ..LearnerConfig::default()
    };
    let mut own = AnyLearner::new(cfg.clone()).unwrap();
    let mut agent = AgentState::default();
    drive(&mut own, &mut agent, &mut ChaCha8Rng::seed_from_u64(4), 30);
    own.step(&mut agent, &[0.5; 8], None, Mode::Learn).unwrap();
    own.step(&mut agent, &[0.4; 8], Some(0.1), Mode::Learn)
        .unwrap();
    own.suggest(
        &mut agent,
        Suggestion {
            center: vec![0.0, 1.0],
            width: vec![0.1],
            gain: 1.0,
            ttl_steps: 5,
        },
    )
    .unwrap();
    let doc: serde_json::Value = serde_json::to_value(&agent).unwrap();
    assert!(!doc["pending"]["gate"].as_array().unwrap().is_empty());
    assert!(!doc["eligibility"]["traces"].as_array().unwrap().is_empty());

    // A learner with a 5 x 5 field and 4 neurons: the gate's cells and
    // the traces' Q indices lie beyond its maps.
    let mut small_cfg = cfg.clone();
    small_cfg.axes.iter_mut().for_each(|a| a.cells = 5);
    small_cfg.state_map.neurons = 4;
    let mut small = AnyLearner::new(small_cfg).unwrap();
    let mut edited_ttl = doc.clone();
    edited_ttl["suggestions"]["active"][0]["ttl_steps"] = 0.into();
    let mut edited_order = doc.clone();
    edited_order["eligibility"]["traces"]
        .as_array_mut()
        .unwrap()
        .reverse();
    let cases = [
        ("another learner's", true, doc.clone(), "cell"),
        ("a lifetime of 0", false, edited_ttl, "suggestions"),
        ("traces out of order", false, edited_order, "increasing"),
    ];
    for (what, other, doc, why) in cases {
        let l = if other { &mut small } else { &mut own };
        let before = to_document(l);
        let mut resumed: AgentState = serde_json::from_value(doc.clone()).unwrap();
        let e = l
            .step(&mut resumed, &[0.5; 8], Some(0.2), Mode::Learn)
            .expect_err(what)
            .to_string();
        assert!(
            e.contains("agent state does not fit") && e.contains(why),
            "{what}: {e}"
        );
        let e = l.end(&mut resumed, &[0.5; 8], 0.2, End::Terminated);
        assert!(e.is_err(), "{what}");
        assert_eq!(to_document(l), before, "{what} changed the learner");
        assert_eq!(serde_json::to_value(&resumed).unwrap(), doc, "{what}");
    }
    // The learner types themselves check too, not only AnyLearner.
    let mut small_nfq = NfqLearner::new(small.config().clone()).unwrap();
    let mut resumed: AgentState = serde_json::from_value(doc.clone()).unwrap();
    let e = small_nfq
        .step(&mut resumed, &[0.5; 8], Some(0.2), Mode::Learn)
        .expect_err("the nf-Q learner's own step");
    assert!(e.to_string().contains("agent state does not fit"), "{e}");

    // Its own learner takes it, and steps from it exactly as from the
    // state it was saved from.
    let mut resumed: AgentState = serde_json::from_value(doc).unwrap();
    let mut twin = agent.clone();
    let mut own_twin = from_document(&to_document(&own)).unwrap();
    assert_eq!(
        own.step(&mut resumed, &[0.5; 8], Some(0.2), Mode::Learn),
        own_twin.step(&mut twin, &[0.5; 8], Some(0.2), Mode::Learn)
    );
    assert_eq!(resumed, twin);

    // Values as large as the configuration allows are no misfit: Q-maps
    // that start at 1e9 give pending values of about 1e9.
    let mut big = cfg.clone();
    big.motor_map.q0 = 1e9;
    let mut l = AnyLearner::new(big).unwrap();
    let mut agent = AgentState::default();
    l.step(&mut agent, &[0.5; 8], None, Mode::Learn).unwrap();
    let doc = serde_json::to_value(&agent).unwrap();
    assert!(doc["pending"]["value"].as_f64().unwrap() > 5e8);
    let mut resumed: AgentState = serde_json::from_value(doc).unwrap();
    l.step(&mut resumed, &[0.4; 8], Some(0.1), Mode::Learn)
        .unwrap();
}

#[test]
fn suggestions_live_for_their_lifetime() {
    let mut cfg = toy_config(Method::Nfq, 3);
    cfg.motor_map.q_noise = 0.0;
    let mut l = AnyLearner::new(cfg).unwrap();
    let mut agent = AgentState::default();
    let s = Suggestion {
        center: vec![0.35, 3.0],
        width: vec![0.1],
        gain: 2.0,
        ttl_steps: 2,
    };
    l.suggest(&mut agent, s).unwrap();
    for i in 0..3 {
        let d = l.step(&mut agent, &[0.3, 0.7], None, Mode::Greedy).unwrap();
        assert_eq!(d.suggested, i < 2);
        if i < 2 {
            assert!(
                (d.action[0] - 0.35).abs() < 0.06 && (d.action[1] - 3.0).abs() < 0.21,
                "{:?}",
                d.action
            );
        }
    }
    assert_eq!(agent.active_suggestions(), 0);
}

#[test]
fn bad_configurations_are_rejected_naming_the_field() {
    type Mutation = Box<dyn Fn(&mut LearnerConfig)>;
    let cases: Vec<(&str, Mutation)> = vec![
        ("axes[0].cells", Box::new(|c| c.axes[0].cells = 0)),
        ("axes[1].min", Box::new(|c| c.axes[1].min = c.axes[1].max)),
        ("qlearn.alpha", Box::new(|c| c.qlearn.alpha = -0.1)),
        (
            "state_map.eta_initial",
            Box::new(|c| c.state_map.eta_initial = -1.0),
        ),
        ("sensor_dim", Box::new(|c| c.sensor_dim = 0)),
        ("state_map.neurons", Box::new(|c| c.state_map.neurons = 0)),
        ("field.beta", Box::new(|c| c.field.beta = f64::NAN)),
        ("field.k_min", Box::new(|c| c.field.k_min = 500)),
        ("field.k_min", Box::new(|c| c.field.k_min = 1)),
        ("field.k_min", Box::new(|c| c.field.k_min = 0)),
        (
            "field.k_max",
            Box::new(|c| {
                c.field.k_min = 1;
                c.field.k_max = 1;
            }),
        ),
        ("field.a2", Box::new(|c| c.field.a2 = c.field.a1)),
        ("qlearn.gamma", Box::new(|c| c.qlearn.gamma = 1.5)),
        ("qlearn.lambda", Box::new(|c| c.qlearn.lambda = -0.5)),
        ("qlearn.lambda", Box::new(|c| c.qlearn.lambda = f64::NAN)),
        ("qlearn.lambda", Box::new(|c| c.qlearn.lambda = 1.5)),
        (
            "qlearn.trace_cutoff",
            Box::new(|c| c.qlearn.trace_cutoff = 0.0),
        ),
        (
            "qlearn.trace_cutoff",
            Box::new(|c| c.qlearn.trace_cutoff = 1.0),
        ),
        (
            "qlearn.trace_cutoff",
            Box::new(|c| c.qlearn.trace_cutoff = f64::INFINITY),
        ),
        (
            "state_map.scale",
            Box::new(|c| c.state_map.scale = vec![1.0; 3]),
        ),
        // Finite, but large or small enough to overflow into infinities
        // and NaN later (distances, spans, schedules, kernel taps).
        (
            "state_map.scale[0]",
            Box::new(|c| c.state_map.scale[0] = 1e300),
        ),
        (
            "axes[0].min",
            Box::new(|c| {
                c.axes[0].min = -1e308;
                c.axes[0].max = 1e308;
            }),
        ),
        (
            "axes[0].min",
            Box::new(|c| c.axes[0].max = c.axes[0].min + 1e-9),
        ),
        (
            "state_map.eta_initial",
            Box::new(|c| c.state_map.eta_initial = 1e-310),
        ),
        (
            "state_map.sigma_final",
            Box::new(|c| c.state_map.sigma_final = 1e-310),
        ),
        ("field.sigma_w", Box::new(|c| c.field.sigma_w = 1e-200)),
        ("field.beta", Box::new(|c| c.field.beta = 1e300)),
        ("field.k_max", Box::new(|c| c.field.k_max = u32::MAX)),
        (
            "motor_map.q_noise",
            Box::new(|c| c.motor_map.q_noise = 1e308),
        ),
        ("motor_map.q0", Box::new(|c| c.motor_map.q0 = -1e300)),
        (
            "explore.max_suggestions",
            Box::new(|c| c.explore.max_suggestions = 1 << 40),
        ),
        ("sensor_dim", Box::new(|c| c.sensor_dim = 1 << 40)),
    ];
    for (field, mutate) in cases {
        let mut c = LearnerConfig::default();
        mutate(&mut c);
        let err = AnyLearner::new(c).expect_err(field);
        assert_eq!(err.field, field);
        assert!(err.to_string().contains(field));
    }
    // And from a configuration file: unknown keys are named too.
    let err = serde_json::from_str::<LearnerConfig>(r#"{"qlearn": {"alpah": 0.3}}"#).unwrap_err();
    assert!(err.to_string().contains("alpah"), "{err}");
}

#[test]
fn corrupt_or_foreign_documents_are_refused() {
    let l = AnyLearner::new(LearnerConfig::default()).unwrap();
    let doc = to_document(&l);
    assert!(from_document(&doc[..doc.len() / 2]).is_err());
    let mut v: serde_json::Value = serde_json::from_slice(&doc).unwrap();
    v["version"] = 99.into();
    let err = from_document(&serde_json::to_vec(&v).unwrap()).unwrap_err();
    assert!(err.to_string().contains("99"), "{err}");
    let mut v: serde_json::Value = serde_json::from_slice(&doc).unwrap();
    v["learner"]["nfq"]["state_map"]["neurons"] = 3.into();
    assert!(from_document(&serde_json::to_vec(&v).unwrap()).is_err());
    // Edits that keep every size consistent but would run the learner with
    // parts its configuration does not build (and panic or go NaN).
    type Edit = Box<dyn Fn(&mut serde_json::Value)>;
    let builds = "not the one its configuration builds";
    let nfq_edits: Vec<(&str, &str, Edit)> = vec![
        (
            "empty action space",
            builds,
            Box::new(|v| {
                let m = &mut v["learner"]["nfq"]["model"];
                m["space"]["cells"] = 0.into();
                m["maps"]["cells"] = 0.into();
                m["maps"]["q"] = serde_json::json!([]);
            }),
        ),
        (
            "schedule",
            builds,
            Box::new(|v| {
                let s = &mut v["learner"]["nfq"]["state_map"]["schedule"];
                s["sigma_final"] = (-1.0).into();
                s["t_max"] = 1.into();
            }),
        ),
        (
            "axes",
            builds,
            Box::new(|v| v["learner"]["nfq"]["config"]["axes"][0]["max"] = 2.0.into()),
        ),
        (
            "prototype",
            "not finite",
            Box::new(|v| v["learner"]["nfq"]["state_map"]["prototypes"][0] = 1e300.into()),
        ),
        (
            // Finite, but eq. (7)'s difference with it overflows.
            "huge Q-value",
            "beyond 1e30",
            Box::new(|v| v["learner"]["nfq"]["model"]["maps"]["q"][0] = 1.7e308.into()),
        ),
        (
            "misspelt top-level key",
            "unknown field `servce`",
            Box::new(|v| v["servce"] = serde_json::json!({"episodes": 3})),
        ),
        (
            "method",
            "the stored learner is nfq but its configuration says method random",
            Box::new(|v| v["learner"]["nfq"]["config"]["method"] = "random".into()),
        ),
    ];
    let base: serde_json::Value = serde_json::from_slice(&doc).unwrap();
    assert!(
        base["learner"]["nfq"]["model"]["space"].is_object(),
        "{base:.200}"
    );
    for (what, why, edit) in nfq_edits {
        let mut v = base.clone();
        edit(&mut v);
        let err = from_document(&serde_json::to_vec(&v).unwrap())
            .map(|_| ())
            .expect_err(what);
        assert!(err.to_string().contains(why), "{what}: {err}");
    }
    let d = AnyLearner::new(LearnerConfig {
        method: Method::Discrete,
        ..LearnerConfig::default()
    })
    .unwrap();
    let mut v: serde_json::Value = serde_json::from_slice(&to_document(&d)).unwrap();
    v["learner"]["discrete"]["model"]["exploration"] =
        serde_json::json!({"kind": "boltzmann", "scale": -1.0});
    let err = from_document(&serde_json::to_vec(&v).unwrap())
        .map(|_| ())
        .unwrap_err();
    assert!(err.to_string().contains(builds), "{err}");
    // The unedited documents still load.
    assert!(from_document(&doc).is_ok());
    assert!(from_document(&to_document(&d)).is_ok());
}

/// The dashboard's field trace only watches: a traced agent gets the same
/// decisions and leaves the same brain as an untraced one, and the parts
/// it reports add up to the input the field relaxed.
#[test]
fn field_trace_changes_nothing_and_its_parts_add_up() {
    for method in [Method::Nfq, Method::Discrete] {
        let mut plain = AnyLearner::new(toy_config(method, 4)).unwrap();
        let mut traced = AnyLearner::new(toy_config(method, 4)).unwrap();
        let (mut a, mut b) = (AgentState::default(), AgentState::default());
        b.set_field_trace(true);
        assert!(b.field_trace().is_none(), "no decision yet");
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let suggestion = Suggestion {
            center: vec![0.3, 2.0],
            width: vec![0.2, 0.5],
            gain: 0.8,
            ttl_steps: 3,
        };
        plain.suggest(&mut a, suggestion.clone()).unwrap();
        traced.suggest(&mut b, suggestion).unwrap();
        let mut saw_suggestion = false;
        for i in 0..60 {
            let x = [rng.random_range(0.0..1.0), rng.random_range(0.0..1.0)];
            let r = (i > 0).then_some(0.1);
            let da = plain.step(&mut a, &x, r, Mode::Learn).unwrap();
            let db = traced.step(&mut b, &x, r, Mode::Learn).unwrap();
            assert_eq!(da, db, "{method:?} step {i}");
            let t = b.field_trace().expect("traced");
            let cells = traced.action_space().cells();
            assert_eq!(t.input.len(), cells);
            for c in 0..cells {
                let sum = t.q[c] + t.exploration[c] + t.suggestions[c];
                assert!((sum - t.input[c]).abs() < 1e-9, "{method:?} cell {c}");
            }
            saw_suggestion |= t.suggestions.iter().any(|v| *v > 0.1);
            assert_eq!(b.last_winner(), a.last_winner());
            assert!(b.last_winner().is_some());
            let chosen = traced.action_space().index(&db.cell);
            if method == Method::Nfq {
                assert_eq!(t.settled.len(), cells);
                assert!(t.temperature > 0.0 && t.stoch_cell.is_some());
                if db.settled {
                    assert!(!t.winner.is_empty());
                }
            } else {
                assert_eq!(t.winner, vec![(chosen, 1.0)]);
            }
        }
        assert!(
            saw_suggestion,
            "{method:?}: the suggestion shows in its part"
        );
        assert_eq!(to_document(&plain), to_document(&traced), "{method:?}");
        b.set_field_trace(false);
        assert!(b.field_trace().is_none() && !b.is_tracing());
    }
}
