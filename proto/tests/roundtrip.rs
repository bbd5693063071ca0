//! Property tests: every message survives serialisation, through the wire
//! form, unchanged, including arbitrary finite f64 values bit for bit.

use proptest::option;
use proptest::prelude::*;
use topoq_proto::*;

fn finite() -> impl Strategy<Value = f64> {
    // NORMAL | SUBNORMAL | ZERO covers the whole finite range, both signs.
    proptest::num::f64::POSITIVE
        | proptest::num::f64::NEGATIVE
        | proptest::num::f64::NORMAL
        | proptest::num::f64::SUBNORMAL
        | proptest::num::f64::ZERO
}

fn vec_f64(max: usize) -> impl Strategy<Value = Vec<f64>> {
    proptest::collection::vec(finite(), 0..max)
}

fn agent() -> impl Strategy<Value = AgentId> {
    "[A-Za-z0-9_-]{1,64}"
        .prop_filter("reserved", |s| s != "all")
        .prop_map(|s| AgentId::new(s).unwrap())
}

fn brain() -> impl Strategy<Value = BrainId> {
    "[A-Za-z0-9_-]{1,64}"
        .prop_filter("reserved", |s| s != "learners")
        .prop_map(|s| BrainId::new(s).unwrap())
}

fn step_request() -> impl Strategy<Value = StepRequest> {
    (
        any::<u64>(),
        any::<u64>(),
        vec_f64(16),
        option::of(finite()),
        option::of(prop_oneof![Just(Done::Terminated), Just(Done::Truncated)]),
        prop_oneof![Just(Mode::Learn), Just(Mode::Greedy)],
    )
        .prop_map(|(episode, seq, sensors, reward, done, mode)| StepRequest {
            v: Version,
            episode,
            seq,
            sensors,
            reward,
            done,
            mode,
        })
}

fn step_reply() -> impl Strategy<Value = StepReply> {
    (
        (any::<u64>(), any::<u64>()),
        option::of(vec_f64(4)),
        option::of(proptest::collection::vec(any::<usize>(), 0..4)),
        finite(),
        any::<(bool, bool, bool)>(),
        any::<u32>(),
        any::<u64>(),
    )
        .prop_map(
            |((episode, seq), action, cell, q, (explored, settled, suggested), iterations, ls)| {
                StepReply {
                    v: Version,
                    episode,
                    seq,
                    action,
                    cell,
                    q,
                    explored,
                    settled,
                    iterations,
                    learner_steps: ls,
                    suggested,
                }
            },
        )
}

fn suggestion() -> impl Strategy<Value = Suggestion> {
    (
        ".{0,20}",
        vec_f64(4),
        prop_oneof![
            finite().prop_map(Width::Uniform),
            vec_f64(4).prop_map(Width::PerAxis)
        ],
        finite(),
        any::<u32>(),
    )
        .prop_map(|(source, center, width, gain, ttl_steps)| Suggestion {
            v: Version,
            source,
            center,
            width,
            gain,
            ttl_steps,
        })
}

fn action_event() -> impl Strategy<Value = ActionEvent> {
    (
        agent(),
        any::<(u64, u64)>(),
        option::of(vec_f64(4)),
        any::<(bool, bool)>(),
        finite(),
    )
        .prop_map(
            |(agent, (episode, seq), action, (explored, suggested), q)| ActionEvent {
                v: Version,
                agent,
                episode,
                seq,
                action,
                explored,
                q,
                suggested,
            },
        )
}

fn axis() -> impl Strategy<Value = Axis> {
    (
        "[a-z]{1,8}",
        "[a-z/]{0,8}",
        finite(),
        finite(),
        1usize..4,
        proptest::option::of((finite(), finite())),
    )
        .prop_map(|(name, unit, min, max, cells, limit)| Axis {
            name,
            unit,
            min,
            max,
            cells,
            limit: limit.map(|(lo, hi)| [lo, hi]),
        })
}

fn info() -> impl Strategy<Value = Info> {
    (
        brain(),
        prop_oneof![
            Just(Method::Nfq),
            Just(Method::Discrete),
            Just(Method::Random)
        ],
        any::<usize>(),
        proptest::collection::vec(axis(), 0..4),
        any::<(usize, u64, u64, u64)>(),
    )
        .prop_map(
            |(brain, method, sensor_dim, axes, (neurons, learner_steps, episodes, decisions))| {
                Info {
                    v: Version,
                    brain,
                    method,
                    sensor_dim,
                    axes,
                    neurons,
                    learner_steps,
                    episodes,
                    decisions,
                }
            },
        )
}

fn snapshot() -> impl Strategy<Value = Snapshot> {
    (brain(), proptest::collection::vec(axis(), 1..4), 0usize..4)
        .prop_flat_map(|(brain, axes, n)| {
            let cells: Vec<usize> = axes.iter().map(|a| a.cells).collect();
            let size: usize = cells.iter().product();
            let neurons = proptest::collection::vec(
                (vec_f64(8), proptest::collection::vec(finite(), size)),
                n,
            );
            (Just(brain), Just(axes), neurons, any::<(u64, u64, usize)>())
        })
        .prop_map(
            |(brain, axes, neurons, (learner_steps, episodes, sensor_dim))| {
                let cells: Vec<usize> = axes.iter().map(|a| a.cells).collect();
                Snapshot {
                    v: Version,
                    brain,
                    learner_steps,
                    episodes,
                    sensor_dim,
                    neurons: neurons
                        .into_iter()
                        .enumerate()
                        .map(|(id, (p, q))| NeuronSnapshot::new(id, p, &q, &cells).unwrap())
                        .collect(),
                    axes,
                }
            },
        )
}

fn error_reply() -> impl Strategy<Value = ErrorReply> {
    (proptest::sample::select(ErrorCode::ALL.to_vec()), ".{0,40}")
        .prop_map(|(code, message)| ErrorReply::new(code, message))
}

/// Encodes, decodes, and compares with the original (exact, f64 bits
/// included, since PartialEq on f64 is exact for finite values).
fn check<T>(msg: &T) -> Result<(), TestCaseError>
where
    T: serde::Serialize + serde::de::DeserializeOwned + PartialEq + std::fmt::Debug,
{
    let wire = encode(msg).unwrap();
    let back: T = decode(&wire, usize::MAX).unwrap();
    prop_assert_eq!(&back, msg);
    let pretty = serde_json::to_string_pretty(msg).unwrap();
    let back: T = serde_json::from_str(&pretty).unwrap();
    prop_assert_eq!(&back, msg);
    Ok(())
}

proptest! {
    #[test]
    fn step_request_round_trips(m in step_request()) { check(&m)?; }

    #[test]
    fn step_reply_round_trips(m in step_reply()) { check(&m)?; }

    #[test]
    fn suggestion_round_trips(m in suggestion()) { check(&m)?; }

    #[test]
    fn action_event_round_trips(m in action_event()) { check(&m)?; }

    #[test]
    fn info_round_trips(m in info()) { check(&m)?; }

    #[test]
    fn snapshot_round_trips(m in snapshot()) {
        check(&m)?;
        let cells = m.cells();
        for n in &m.neurons {
            let flat = n.q_flat(&cells).unwrap();
            prop_assert_eq!(NeuronSnapshot::new(n.id, n.prototype.clone(), &flat, &cells).unwrap(), n.clone());
        }
    }

    #[test]
    fn error_reply_round_trips(m in error_reply()) { check(&m)?; }

    #[test]
    fn keys_round_trip(b in brain(), a in agent(), all in any::<bool>()) {
        let target = if all { SuggestTarget::All } else { SuggestTarget::Agent(a.clone()) };
        prop_assert_eq!(
            keyexpr::parse_step(&keyexpr::step(&b, &a)).unwrap(),
            (b.clone(), a.clone())
        );
        prop_assert_eq!(
            keyexpr::parse_suggest(&keyexpr::suggest(&b, &target)).unwrap(),
            (b.clone(), target)
        );
        prop_assert_eq!(
            keyexpr::parse_agent_token(&keyexpr::agent_token(&b, &a)).unwrap(),
            (b.clone(), a.clone())
        );
    }

    /// Whatever bytes arrive, decoding returns a value or an error with a
    /// code; it never panics.
    #[test]
    fn decoding_garbage_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..256)) {
        let _ = decode_step_request(&bytes, 1024);
        let _ = decode_suggestion(&bytes, 1024);
    }

    #[test]
    fn parsing_any_key_never_panics(s in ".{0,100}") {
        let _ = Key::parse(&s);
        let _ = Key::parse(&format!("topoq/v1/{s}"));
    }
}
