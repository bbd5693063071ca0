//! Property tests: whatever finite input arrives, SM2 is a partition of
//! one, the field's action stays in the box, and no map ever holds a NaN,
//! growing state maps included.

use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use topoq_server::learn::action_space::ActionSpace;
use topoq_server::learn::config::{
    FieldConfig, LearnerConfig, Method, StateMapConfig, StateMapInit, StateMapKind,
};
use topoq_server::learn::field::NeuralField;
use topoq_server::learn::learner::{AgentState, AnyLearner, Learner, Mode};
use topoq_server::learn::qlearn::End;
use topoq_server::learn::state_map::{StateActivity, StateMap};
use topoq_server::learn::suggestion::Suggestion;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn sm2_is_a_partition_of_one(
        seed in any::<u64>(),
        xs in prop::collection::vec(prop::collection::vec(-1e6f64..1e6, 3), 1..20),
        k in prop::option::of(1usize..10),
    ) {
        let cfg = StateMapConfig {
            neurons: 8,
            init: StateMapInit::Uniform { min: vec![-1.0; 3], max: vec![1.0; 3] },
            ..StateMapConfig::default()
        };
        let mut map = StateMap::new(&cfg, 3, &mut ChaCha8Rng::seed_from_u64(seed));
        let mut act = StateActivity::default();
        for x in &xs {
            map.activity(x, k, &mut act);
            let sum: f64 = act.sm2.iter().sum();
            prop_assert!((sum - 1.0).abs() < 1e-9, "sum {}", sum);
            prop_assert!(act.sm2.iter().all(|v| v.is_finite() && *v >= 0.0));
            map.adapt(x);
        }
    }

    /// Inputs up to 64 suggestions of the largest gain (1e9) on top of
    /// the normalised Q part included.
    #[test]
    fn the_field_action_stays_inside_the_field(
        u in prop::collection::vec(prop_oneof![-10.0f64..10.0, -6.4e10f64..6.4e10], 21 * 21),
    ) {
        let space = ActionSpace::new(&LearnerConfig::default().axes);
        let mut field = NeuralField::new(&FieldConfig::default(), &space);
        let out = field.relax(&u);
        prop_assert!(field.activity().iter().all(|v| v.is_finite()));
        for (i, c) in out.coords.iter().enumerate() {
            prop_assert!(c.is_finite() && *c >= 0.0 && *c <= (space.axes()[i].cells - 1) as f64);
        }
        prop_assert!(out.gate.iter().all(|(_, g)| g.is_finite() && *g > 0.0 && *g <= 1.0));
    }

    /// nf-Q and the discrete model, with or without traces, under any
    /// finite sensors and rewards and any suggestion (refused ones
    /// included: the learner checks them, and they change nothing).
    #[test]
    fn no_finite_input_puts_a_nan_in_a_map(
        seed in any::<u64>(),
        method in prop::sample::select(vec![Method::Nfq, Method::Discrete]),
        lambda in prop::sample::select(vec![0.0, 0.9, 1.0]),
        steps in prop::collection::vec(
            (prop::collection::vec(-1e9f64..1e9, 8), -1e9f64..1e9, 0u8..5),
            1..40,
        ),
        suggestions in prop::collection::vec(
            (
                prop::collection::vec(
                    prop_oneof![-1e9f64..1e9, prop::sample::select(vec![-0.5, 0.0, 0.4, 2.0, 4.0])],
                    2,
                ),
                prop::collection::vec(prop::sample::select(vec![1e-9, 1e-4, 0.05, 1.0, 1e9]), 1..3),
                prop::sample::select(vec![-2e9, -1e9, -1.0, 0.0, 1e-300, 1.0, 1e9, 2e9]),
                0u32..150,
            ),
            40,
        ),
    ) {
        let mut config = LearnerConfig { seed, method, ..LearnerConfig::default() };
        config.qlearn.lambda = lambda;
        let mut l = AnyLearner::new(config).unwrap();
        let mut agent = AgentState::default();
        let mut reward = None;
        for (i, (x, r, kind)) in steps.iter().enumerate() {
            match kind {
                0 => { l.end(&mut agent, x, *r, End::Terminated).unwrap(); reward = None; }
                1 => { l.end(&mut agent, x, *r, End::Truncated).unwrap(); reward = None; }
                2 => {
                    let (center, width, gain, ttl_steps) = suggestions[i].clone();
                    let before = agent.clone();
                    let s = Suggestion { center, width, gain, ttl_steps };
                    if l.suggest(&mut agent, s).is_err() {
                        prop_assert_eq!(&agent, &before, "a refused suggestion changed the agent");
                    }
                }
                _ => {
                    let d = l.step(&mut agent, x, reward, Mode::Learn).unwrap();
                    prop_assert!(d.action.iter().all(|a| a.is_finite()));
                    prop_assert!(d.q.is_finite());
                    reward = Some(*r);
                }
            }
        }
        prop_assert!(l.q_maps().unwrap().is_consistent());
        prop_assert!(l.state_map().unwrap().is_consistent());
    }

    /// A growing map that inserts every other step and drops edges after
    /// two, shared by two agents, under any finite input: its SM2 stays a
    /// partition of one and every map stays consistent and finite.
    #[test]
    fn no_finite_input_breaks_a_growing_map(
        seed in any::<u64>(),
        lambda in prop::sample::select(vec![0.0, 0.9]),
        steps in prop::collection::vec(
            (prop::collection::vec(-1e9f64..1e9, 8), -1e9f64..1e9, 0u8..6),
            1..60,
        ),
    ) {
        let mut config = LearnerConfig { seed, ..LearnerConfig::default() };
        config.qlearn.lambda = lambda;
        config.state_map.neurons = 12;
        config.state_map.kind = StateMapKind::Growing;
        config.state_map.growing.insert_every = 2;
        config.state_map.growing.max_edge_age = 2;
        let mut l = AnyLearner::new(config).unwrap();
        let mut agents = [AgentState::default(), AgentState::default()];
        let mut act = StateActivity::default();
        for (i, (x, r, kind)) in steps.iter().enumerate() {
            let agent = &mut agents[i % 2];
            match kind {
                0 => { l.end(agent, x, *r, End::Terminated).unwrap(); }
                _ => {
                    let reward = agent.has_pending().then_some(*r);
                    let d = l.step(agent, x, reward, Mode::Learn).unwrap();
                    prop_assert!(d.action.iter().all(|a| a.is_finite()));
                    prop_assert!(d.q.is_finite());
                }
            }
            let map = l.state_map().unwrap().clone();
            prop_assert!(map.is_consistent());
            map.activity(x, Some(4), &mut act);
            prop_assert!((act.sm2.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        }
        prop_assert!(l.q_maps().unwrap().is_consistent());
    }
}
