//! The Growing Neural Gas state map through the learner's public
//! interface: its configuration and validation, learning and growing with
//! several agents, resuming from a document bit-identically, and refusing
//! documents whose growing state is inconsistent. Fixed seeds throughout.

mod drive;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use topoq_server::learn::config::{LearnerConfig, Method, StateMapKind};
use topoq_server::learn::learner::{AgentState, AnyLearner, Decision, Learner, Mode};
use topoq_server::learn::state::{from_document, to_document};

/// The docking learner (8 sensors, 21 x 21 field) on a growing map of at
/// most `max` neurons that inserts every `insert_every` steps and drops
/// edges older than `max_age`.
fn growing(max: usize, insert_every: u64, max_age: u32) -> LearnerConfig {
    let mut c = LearnerConfig {
        seed: 9,
        ..LearnerConfig::default()
    };
    c.state_map.neurons = max;
    c.state_map.kind = StateMapKind::Growing;
    c.state_map.growing.insert_every = insert_every;
    c.state_map.growing.max_edge_age = max_age;
    c
}

/// Sensor vectors from three regions visited in turn, so that neurons are
/// stranded and removed as well as inserted.
fn input(step: usize, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let region = (step / 40 % 3) as f64;
    (0..8)
        .map(|d| {
            0.3 * region
                + if d == 7 {
                    0.0
                } else {
                    rng.random_range(0.0..0.2)
                }
        })
        .collect()
}

/// Drives a learner like the learner tests do, its inputs from
/// [`input`] for steps `from..from + steps`.
fn drive(
    l: &mut AnyLearner,
    agent: &mut AgentState,
    inputs: &mut ChaCha8Rng,
    from: usize,
    steps: usize,
) -> Vec<Decision> {
    let mut step = from;
    drive::episodes(l, agent, inputs, steps, 10, |rng| {
        let x = input(step, rng);
        step += 1;
        x
    })
}

#[test]
fn a_growing_configuration_reads_with_defaults_and_keeps_the_rest() {
    let c: LearnerConfig = serde_json::from_str(
        r#"{"state_map": {"kind": "growing", "neurons": 64, "growing": {"insert_every": 50}}}"#,
    )
    .unwrap();
    c.validate().unwrap();
    let docking = LearnerConfig::default().state_map;
    assert_eq!(c.state_map.kind, StateMapKind::Growing);
    assert_eq!(c.state_map.growing.insert_every, 50);
    assert_eq!(c.state_map.growing.start, 2);
    assert_eq!(c.state_map.growing.max_edge_age, 50);
    assert_eq!(c.state_map.growing.eps_winner, 0.05);
    assert_eq!(c.state_map.growing.eps_neighbour, 0.006);
    assert_eq!(c.state_map.growing.insert_error_decay, 0.5);
    assert_eq!(c.state_map.growing.error_decay, 0.995);
    assert_eq!(c.state_map.scale, docking.scale);
    // Without the keys, the map is the Neural Gas it always was, and its
    // configuration serialises without them.
    let plain: LearnerConfig = serde_json::from_str(r#"{"state_map": {"neurons": 64}}"#).unwrap();
    assert_eq!(plain.state_map.kind, StateMapKind::NeuralGas);
    let text = serde_json::to_string(&plain).unwrap();
    assert!(
        !text.contains("kind\":\"neural_gas") && !text.contains("growing"),
        "{text}"
    );
    let again: LearnerConfig = serde_json::from_str(&serde_json::to_string(&c).unwrap()).unwrap();
    assert_eq!(again, c);
    for bad in [
        r#"{"state_map": {"kind": "grown"}}"#,
        r#"{"state_map": {"growing": {"insert_evry": 5}}}"#,
    ] {
        let err = serde_json::from_str::<LearnerConfig>(bad).unwrap_err();
        assert!(err.to_string().contains("state_map"), "{bad}: {err}");
    }
}

#[test]
fn bad_growing_values_are_rejected_naming_the_field() {
    type Mutation = Box<dyn Fn(&mut LearnerConfig)>;
    let cases: Vec<(&str, &str, Mutation)> = vec![
        (
            "state_map.growing.insert_every",
            "must be in [1, 1000000], got 0",
            Box::new(|c| c.state_map.growing.insert_every = 0),
        ),
        (
            "state_map.growing.insert_every",
            "got 1000001",
            Box::new(|c| c.state_map.growing.insert_every = 1_000_001),
        ),
        (
            "state_map.growing.start",
            "must be at least 2, got 1",
            Box::new(|c| c.state_map.growing.start = 1),
        ),
        (
            "state_map.growing.start",
            "must be in [2, 8]",
            Box::new(|c| {
                c.state_map.neurons = 8;
                c.state_map.growing.start = 9;
            }),
        ),
        (
            "state_map.growing.eps_winner",
            "must be in [0, 1], got 1.5",
            Box::new(|c| c.state_map.growing.eps_winner = 1.5),
        ),
        (
            "state_map.growing.eps_neighbour",
            "must be finite",
            Box::new(|c| c.state_map.growing.eps_neighbour = f64::NAN),
        ),
        (
            "state_map.growing.max_edge_age",
            "must be in [1, 1000000], got 0",
            Box::new(|c| c.state_map.growing.max_edge_age = 0),
        ),
        (
            "state_map.growing.insert_error_decay",
            "got -0.5",
            Box::new(|c| c.state_map.growing.insert_error_decay = -0.5),
        ),
        (
            "state_map.growing.error_decay",
            "got inf",
            Box::new(|c| c.state_map.growing.error_decay = f64::INFINITY),
        ),
    ];
    for (field, message, mutate) in cases {
        let mut c = growing(16, 100, 50);
        mutate(&mut c);
        let err = AnyLearner::new(c).expect_err(field);
        assert_eq!(err.field, field);
        assert!(err.to_string().contains(message), "{err}");
    }
    // A Neural Gas of one neuron does not care about the growing start.
    let mut c = LearnerConfig::default();
    c.state_map.neurons = 1;
    c.validate().unwrap();
    // The growing map's start must fit its maximum.
    let mut c = growing(2, 100, 50);
    c.validate().unwrap();
    c.state_map.growing.start = 3;
    assert_eq!(c.validate().unwrap_err().field, "state_map.growing.start");
}

/// Three agents share a brain whose map inserts every 5 steps and loses
/// edges after 4: neurons are inserted and removed under their pending
/// transitions and traces. Nothing panics, every Q-value stays finite,
/// the map grows to its maximum, and the brain reloads at every stage.
#[test]
fn agents_learn_through_insertions_and_removals_without_breaking() {
    for method in [Method::Nfq, Method::Discrete] {
        let mut l = AnyLearner::new(LearnerConfig {
            method,
            ..growing(24, 5, 4)
        })
        .unwrap();
        let mut agents = vec![AgentState::default(); 3];
        let mut inputs = ChaCha8Rng::seed_from_u64(1);
        let mut topology = Vec::new();
        for round in 0..60 {
            for (i, a) in agents.iter_mut().enumerate() {
                drive(&mut l, a, &mut inputs, round * 30 + i * 7, 10);
            }
            let sm = l.state_map().unwrap();
            assert!((2..=24).contains(&sm.neurons()));
            assert!(sm.edges().iter().all(|e| e.a < e.b && e.b < sm.neurons()));
            topology.push(sm.topology());
            let q = l.q_maps().unwrap();
            assert_eq!(q.neurons(), 24, "the Q-maps are allocated for the maximum");
            for s in 0..sm.neurons() {
                assert!(q.q_map(s).iter().all(|v| v.is_finite()), "{method:?}");
            }
            from_document(&to_document(&l)).unwrap();
        }
        let sm = l.state_map().unwrap();
        assert_eq!(sm.neurons(), 24, "{method:?}");
        // Growing from 2 to 24 by insertions alone would be 22 changes;
        // more means neurons were removed (and replaced) too.
        assert!(sm.topology() > 22, "{method:?}: {}", sm.topology());
        let d = l
            .step(&mut agents[0], &[0.1; 8], None, Mode::Greedy)
            .unwrap();
        assert!(d.q.is_finite());
    }
}

/// Saving mid-episode and resuming gives the run that was never
/// interrupted, bit for bit: edges, ages, errors and counts all travel.
#[test]
fn a_growing_map_saves_and_resumes_bit_identically() {
    for method in [Method::Nfq, Method::Discrete] {
        let cfg = LearnerConfig {
            method,
            ..growing(32, 10, 8)
        };
        let mut whole = AnyLearner::new(cfg.clone()).unwrap();
        let mut wa = AgentState::default();
        let mut inputs = ChaCha8Rng::seed_from_u64(3);
        let mut expected = drive(&mut whole, &mut wa, &mut inputs, 0, 250);
        expected.extend(drive(&mut whole, &mut wa, &mut inputs, 250, 250));

        let mut first = AnyLearner::new(cfg).unwrap();
        let mut fa = AgentState::default();
        let mut inputs = ChaCha8Rng::seed_from_u64(3);
        let mut got = drive(&mut first, &mut fa, &mut inputs, 0, 250);
        let sm = first.state_map().unwrap();
        assert!(sm.neurons() > 2 && !sm.edges().is_empty(), "{method:?}");
        assert!(sm.errors().iter().any(|e| *e > 0.0));
        assert!(sm.topology() > 0);
        let doc = to_document(&first);
        let agent_doc = serde_json::to_vec(&fa).unwrap();
        let mut resumed = from_document(&doc).unwrap();
        assert_eq!(resumed.state_map(), first.state_map());
        assert_eq!(to_document(&resumed), doc);
        drop(first);
        let mut ra: AgentState = serde_json::from_slice(&agent_doc).unwrap();
        got.extend(drive(&mut resumed, &mut ra, &mut inputs, 250, 250));
        assert_eq!(got, expected, "{method:?}");
        assert_eq!(to_document(&resumed), to_document(&whole), "{method:?}");
        assert_eq!(ra, wa, "{method:?}");
    }
}

#[test]
fn inconsistent_growing_documents_are_refused() {
    let mut l = AnyLearner::new(growing(40, 10, 8)).unwrap();
    drive(
        &mut l,
        &mut AgentState::default(),
        &mut ChaCha8Rng::seed_from_u64(5),
        0,
        300,
    );
    let doc = to_document(&l);
    let base: serde_json::Value = serde_json::from_slice(&doc).unwrap();
    let n = base["learner"]["nfq"]["state_map"]["neurons"]
        .as_u64()
        .unwrap();
    assert!(n > 3 && n < 40, "{n} neurons");
    assert!(from_document(&doc).is_ok());
    type Edit = Box<dyn Fn(&mut serde_json::Value)>;
    let edits: Vec<(&str, Edit)> = vec![
        (
            "edge to a missing neuron",
            Box::new(move |v| v["growth"]["edges"][0]["b"] = n.into()),
        ),
        (
            "edge to itself",
            Box::new(|v| {
                let a = v["growth"]["edges"][0]["a"].clone();
                v["growth"]["edges"][0]["b"] = a;
            }),
        ),
        (
            "edge twice",
            Box::new(|v| {
                let e = v["growth"]["edges"][0].clone();
                v["growth"]["edges"].as_array_mut().unwrap().push(e);
            }),
        ),
        (
            "edge older than the limit",
            Box::new(|v| v["growth"]["edges"][0]["age"] = 9.into()),
        ),
        (
            "negative error",
            Box::new(|v| v["growth"]["error"][0] = (-1.0).into()),
        ),
        (
            "non-finite error",
            Box::new(|v| v["growth"]["error"][0] = serde_json::Value::Null),
        ),
        (
            "one error too few",
            Box::new(|v| {
                v["growth"]["error"].as_array_mut().unwrap().pop();
            }),
        ),
        (
            "index newer than the topology",
            Box::new(|v| {
                let t = v["growth"]["version"].as_u64().unwrap();
                v["growth"]["since"][0] = (t + 1).into();
            }),
        ),
        (
            "topology version about to overflow",
            Box::new(|v| v["growth"]["version"] = u64::MAX.into()),
        ),
        (
            "more neurons than the maximum",
            Box::new(|v| {
                // Every per-neuron list grown consistently to 41 of 40.
                let extra = 41 - v["neurons"].as_u64().unwrap() as usize;
                for _ in 0..extra {
                    for (list, value) in [
                        ("error", serde_json::json!(0.0)),
                        ("since", serde_json::json!(0)),
                    ] {
                        v["growth"][list].as_array_mut().unwrap().push(value);
                    }
                    let p = v["prototypes"].as_array_mut().unwrap();
                    p.extend((0..8).map(|_| serde_json::json!(0.5)));
                }
                v["neurons"] = 41.into();
            }),
        ),
        (
            "fewer than two neurons",
            Box::new(|v| {
                v["neurons"] = 1.into();
                v["prototypes"].as_array_mut().unwrap().truncate(8);
                v["growth"]["error"].as_array_mut().unwrap().truncate(1);
                v["growth"]["since"].as_array_mut().unwrap().truncate(1);
                v["growth"]["edges"] = serde_json::json!([]);
            }),
        ),
        (
            "growth removed",
            Box::new(|v| {
                v.as_object_mut().unwrap().remove("growth");
            }),
        ),
        (
            "a Neural Gas configuration",
            Box::new(|v| {
                v["schedule"].as_object_mut().unwrap().remove("kind");
            }),
        ),
    ];
    for (what, edit) in edits {
        let mut v = base.clone();
        edit(&mut v["learner"]["nfq"]["state_map"]);
        let err = from_document(&serde_json::to_vec(&v).unwrap())
            .map(|_| ())
            .expect_err(what);
        let why = match what {
            "non-finite error" => "expected f64",
            "more neurons than the maximum" | "growth removed" | "a Neural Gas configuration" => {
                "not the one its configuration builds"
            }
            _ => "edges, errors or counts",
        };
        assert!(err.to_string().contains(why), "{what}: {err}");
    }
    // A Neural Gas document cannot become a growing one by its config.
    let ng = to_document(&AnyLearner::new(LearnerConfig::default()).unwrap());
    let mut v: serde_json::Value = serde_json::from_slice(&ng).unwrap();
    v["learner"]["nfq"]["config"]["state_map"]["kind"] = "growing".into();
    v["learner"]["nfq"]["state_map"]["schedule"]["kind"] = "growing".into();
    assert!(from_document(&serde_json::to_vec(&v).unwrap()).is_err());
}

/// The state document of a Neural Gas learner has none of the growing
/// map's keys: its documents are what they were before the option.
#[test]
fn neural_gas_documents_have_no_growing_keys() {
    let mut l = AnyLearner::new(LearnerConfig::default()).unwrap();
    let mut agent = AgentState::default();
    drive(&mut l, &mut agent, &mut ChaCha8Rng::seed_from_u64(2), 0, 50);
    let text = String::from_utf8(to_document(&l)).unwrap();
    for key in ["growth", "growing", "\"kind\":\"neural_gas\"", "topology"] {
        assert!(!text.contains(key), "{key} in the document");
    }
    let agent_text = serde_json::to_string(&agent).unwrap();
    assert!(!agent_text.contains("topology"), "{agent_text}");
}

/// What the service shows of a growing brain is its current neurons: the
/// info's count, the snapshot's list and the maps route's range, not the
/// configured maximum the Q-maps are allocated for.
#[test]
fn a_growing_brain_shows_its_current_neurons() {
    use topoq_proto::{AgentId, BrainId, Limits, StepRequest};
    use topoq_server::brain::Brain;
    let l = AnyLearner::new(growing(64, 10, 50)).unwrap();
    let b = Brain::new(BrainId::default_brain(), l, &Limits::default());
    let agent = AgentId::new("a").unwrap();
    let mut inputs = ChaCha8Rng::seed_from_u64(8);
    b.step(&agent, &StepRequest::start(1, input(0, &mut inputs)))
        .unwrap();
    for seq in 1..200 {
        let req = StepRequest::next(1, seq, input(seq as usize, &mut inputs), 0.1);
        b.step(&agent, &req).unwrap();
    }
    let n = b.info().neurons;
    assert!(n > 2 && n < 64, "{n} neurons");
    let snap = b.snapshot().unwrap();
    assert_eq!(snap.neurons.len(), n);
    assert!(snap.neurons.iter().enumerate().all(|(i, s)| s.id == i));
    assert!(b.neuron(n - 1).is_some() && b.neuron(n).is_none());
    assert_eq!(b.weighted_prototypes().unwrap().len(), n);
}
