//! The golden files in `proto/golden/` are the wire format clients are
//! written against: each must parse into its type and re-serialise to the
//! same JSON, so a change to a field name or representation fails here
//! before it reaches a client.

use std::path::PathBuf;

use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::Value;
use topoq_proto::*;

fn golden_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("golden")
        .join(name)
}

/// Parses the golden file as `T`, checks the round trip, returns the value.
fn round_trip<T: Serialize + DeserializeOwned>(name: &str) -> T {
    let text = std::fs::read_to_string(golden_path(name)).unwrap();
    let expected: Value = serde_json::from_str(&text).unwrap();
    let parsed: T = decode(text.as_bytes(), Limits::default().max_payload_bytes)
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    let again = serde_json::to_value(&parsed).unwrap();
    assert_eq!(again, expected, "{name} does not round-trip");
    // And through the compact wire form.
    let wire = encode(&parsed).unwrap();
    let back: T = decode(&wire, usize::MAX).unwrap();
    assert_eq!(
        serde_json::to_value(&back).unwrap(),
        expected,
        "{name} via encode"
    );
    parsed
}

#[test]
fn every_golden_file_is_checked() {
    let mut names: Vec<String> = std::fs::read_dir(golden_path(""))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "action_event.json",
            "error_reply.json",
            "info.json",
            "learner_info.json",
            "snapshot.json",
            "step_reply.json",
            "step_reply_done.json",
            "step_request.json",
            "step_request_done.json",
            "suggestion.json",
            "suggestion_uniform_width.json",
        ],
        "a golden file was added or removed: give it a test below"
    );
}

#[test]
fn step_request() {
    let r: StepRequest = round_trip("step_request.json");
    assert_eq!(
        (r.episode, r.seq, r.reward, r.done),
        (7, 12, Some(-0.1), None)
    );
    assert_eq!(r.mode, Mode::Learn);
    r.validate(8).unwrap();
    let r: StepRequest = round_trip("step_request_done.json");
    assert_eq!(r.done, Some(Done::Terminated));
    r.validate(8).unwrap();
}

#[test]
fn step_reply() {
    let r: StepReply = round_trip("step_reply.json");
    assert_eq!(r.cell.as_deref(), Some(&[12, 12][..]));
    let r: StepReply = round_trip("step_reply_done.json");
    assert!(r.action.is_none() && r.cell.is_none());
}

#[test]
fn error_reply() {
    let r: ErrorReply = round_trip("error_reply.json");
    assert_eq!(r.error.code, ErrorCode::BadDimension);
}

#[test]
fn suggestion() {
    let s: Suggestion = round_trip("suggestion.json");
    assert_eq!(s.width, Width::PerAxis(vec![0.1, 0.4]));
    s.validate(2, Limits::default().max_suggestion_ttl).unwrap();
    let s: Suggestion = round_trip("suggestion_uniform_width.json");
    assert_eq!(s.width, Width::Uniform(0.2));
    s.validate(2, Limits::default().max_suggestion_ttl).unwrap();
}

#[test]
fn action_event() {
    let e: ActionEvent = round_trip("action_event.json");
    assert_eq!(e.agent, "khepera-1");
    assert!(e.suggested);
}

#[test]
fn learner_info() {
    let l: LearnerInfo = round_trip("learner_info.json");
    assert_eq!(l.learner, "topoq-server-4242-1f2e3d4c5b6a");
    assert_eq!(
        l.brains,
        [BrainId::default_brain(), BrainId::new("dock").unwrap()]
    );
}

// SPEC.md writes the steering range rounded to 0.5236 rad, not as pi/6.
#[allow(clippy::approx_constant)]
#[test]
fn info_matches_spec_example() {
    let i: Info = round_trip("info.json");
    assert_eq!(i.method, Method::Nfq);
    assert_eq!(i.brain, BrainId::default_brain());
    assert_eq!(i.sensor_dim, 8);
    assert_eq!(i.action_dim(), 2);
    assert_eq!(i.cells(), [21, 21]);
    assert_eq!(
        (
            i.axes[0].name.as_str(),
            i.axes[0].unit.as_str(),
            i.axes[0].min,
            i.axes[0].max
        ),
        ("steering", "rad", -0.5236, 0.5236)
    );
    assert_eq!(
        (
            i.axes[1].name.as_str(),
            i.axes[1].unit.as_str(),
            i.axes[1].min,
            i.axes[1].max
        ),
        ("speed", "cm/step", 0.0, 4.0)
    );
    assert_eq!(
        (i.learner_steps, i.episodes, i.decisions),
        (12345, 40, 12385)
    );
    // SPEC's example has no axis limit (beyond SPEC): it reads as none.
    assert!(i.axes.iter().all(|a| a.limit.is_none()));
}

/// SPEC.md's Info has no `decisions`: a daemon that sends none (an older
/// one, or another implementation) still parses, with none counted.
#[test]
fn info_without_decisions_reads_as_none() {
    let text = std::fs::read_to_string(golden_path("info.json")).unwrap();
    let mut v: Value = serde_json::from_str(&text).unwrap();
    v.as_object_mut().unwrap().remove("decisions").unwrap();
    let i: Info = decode(&serde_json::to_vec(&v).unwrap(), usize::MAX).unwrap();
    assert_eq!((i.learner_steps, i.decisions), (12345, 0));
}

#[test]
fn snapshot_q_is_first_axis_outermost() {
    let s: Snapshot = round_trip("snapshot.json");
    let cells = s.cells();
    assert_eq!(cells, [3, 2]);
    // q[steering][speed]: 3 rows of 2.
    assert_eq!(
        s.neurons[0].q_flat(&cells).unwrap(),
        [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    );
    let rebuilt = NeuronSnapshot::new(
        1,
        s.neurons[1].prototype.clone(),
        &[-0.25, 0.0, 0.75, 1.0, 0.0, -1.5],
        &cells,
    )
    .unwrap();
    assert_eq!(rebuilt, s.neurons[1]);
    // The wrong shape is caught, not transposed.
    assert!(s.neurons[0].q_flat(&[2, 3]).is_err());
}

#[test]
fn golden_messages_reject_another_version() {
    for name in ["step_request.json", "suggestion.json", "info.json"] {
        let text = std::fs::read_to_string(golden_path(name)).unwrap();
        let mut v: Value = serde_json::from_str(&text).unwrap();
        v["v"] = 2.into();
        let bytes = serde_json::to_vec(&v).unwrap();
        let err = match name {
            "step_request.json" => decode::<StepRequest>(&bytes, usize::MAX).unwrap_err(),
            "suggestion.json" => decode::<Suggestion>(&bytes, usize::MAX).unwrap_err(),
            _ => decode::<Info>(&bytes, usize::MAX).unwrap_err(),
        };
        assert_eq!(err.code, ErrorCode::Malformed, "{name}");
        assert!(
            err.message.contains("unsupported schema version 2"),
            "{name}: {err}"
        );
    }
}
