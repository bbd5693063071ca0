//! The daemon over real zenoh sessions on loopback: learning, safe
//! retries, every refused input leaving the brain unchanged, HTTP, and
//! persistence across restarts.

mod common;

use std::time::Duration;

use common::{client, daemon, http, raw, subscribed, t, Setup};
use topoq_client::{Done, ErrorCode, Mode};
use topoq_proto::{codec, ErrorReply, Limits, Snapshot, StepReply, StepRequest};

/// The default brain's state-map size (the docking defaults).
fn neurons() -> usize {
    topoq_server::learn::config::LearnerConfig::default()
        .state_map
        .neurons
}

fn sensors(i: usize) -> Vec<f64> {
    (0..8).map(|k| ((i * 7 + k) % 10) as f64 / 10.0).collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn learning_episodes_retry_and_action_events() {
    let (d, ep) = daemon(Setup::default()).await;
    let c = client(&ep).await;
    let brain = c.brain("default").unwrap();
    let events = t(c.session().declare_subscriber("topoq/v1/default/action/*"))
        .await
        .unwrap();
    let mut agent = t(brain.agent("robot-1")).await.unwrap();
    subscribed(&d, "topoq/v1/default/action/robot-1", true).await;

    let mut steps = 0;
    for ep_i in 0..3 {
        let r = t(agent.step(&sensors(0), None)).await.unwrap();
        assert_eq!(r.seq, 0);
        assert_eq!(r.action.as_ref().unwrap().len(), 2);
        steps += 1;
        for i in 1..10 {
            let r = t(agent.step(&sensors(i), Some(-0.1))).await.unwrap();
            assert_eq!(r.seq, i as u64);
            let speed = r.action.as_ref().unwrap()[1];
            assert!(
                (0.0..=4.0).contains(&speed),
                "speed {speed} beyond the limit"
            );
            steps += 1;
        }
        let done = if ep_i == 0 {
            Done::Truncated
        } else {
            Done::Terminated
        };
        let r = t(agent.end(&sensors(10), 1.0, done)).await.unwrap();
        assert!(r.action.is_none() && r.cell.is_none());
        steps += 1;
    }
    let info = t(brain.info()).await.unwrap();
    assert_eq!(info.episodes, 3);
    assert_eq!(info.sensor_dim, 8);
    // The speed axis overhangs the robot's range, and says so.
    assert_eq!(info.axes[1].max, 6.0);
    assert_eq!(info.axes[1].limit, Some([0.0, 4.0]));
    assert_eq!(info.axes[0].limit, None);
    // Every request after an episode's first learns once: 10 an episode.
    assert_eq!(info.learner_steps, 30, "{info:?}");

    // Greedy steps learn nothing.
    let before = info.learner_steps;
    agent.set_mode(Mode::Greedy);
    t(agent.step(&sensors(0), None)).await.unwrap();
    t(agent.step(&sensors(1), Some(0.0))).await.unwrap();
    assert_eq!(t(brain.info()).await.unwrap().learner_steps, before);
    steps += 2;

    // A retry (same episode and seq) returns the identical reply and
    // learns nothing.
    let b = d.registry.get("default").unwrap();
    let key = "topoq/v1/default/step/robot-2";
    let first = raw(
        &c,
        key,
        codec::encode(&StepRequest::start(5, sensors(1))).unwrap(),
    )
    .await
    .unwrap();
    let req = codec::encode(&StepRequest::next(5, 1, sensors(2), 0.5)).unwrap();
    let a = raw(&c, key, req.clone()).await.unwrap();
    let doc = b.document();
    let again = raw(&c, key, req).await.unwrap();
    assert_eq!(a, again);
    assert_eq!(b.document(), doc, "a retry must not change the brain");
    let r: StepReply = serde_json::from_slice(&a).unwrap();
    assert_eq!(r.learner_steps, b.info().learner_steps);
    assert_ne!(first, a);
    steps += 2;

    // One ActionEvent per fresh step (ends included), none for the retry.
    let mut n = 0;
    while n < steps {
        let s = t(events.recv_async()).await.unwrap();
        let ev: topoq_client::ActionEvent =
            serde_json::from_slice(&s.payload().to_bytes()).unwrap();
        assert!(ev.agent == "robot-1" || ev.agent == "robot-2");
        n += 1;
    }
    // A fresh step as a marker: one publisher's events arrive in order, so
    // an event for the retry would come before it.
    raw(
        &c,
        key,
        codec::encode(&StepRequest::next(5, 2, sensors(3), 0.0)).unwrap(),
    )
    .await
    .unwrap();
    let s = t(events.recv_async()).await.unwrap();
    let ev: topoq_client::ActionEvent = serde_json::from_slice(&s.payload().to_bytes()).unwrap();
    assert_eq!(
        (ev.agent.as_str(), ev.episode, ev.seq),
        ("robot-2", 5, 2),
        "no event for the retry"
    );

    t(agent.close()).await.unwrap();
    drop(events);
    t(c.close()).await.unwrap();
    t(d.shutdown()).await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn bad_inputs_get_their_code_and_change_nothing() {
    let limits = Limits {
        max_agents_per_brain: 2,
        max_payload_bytes: 4096,
        ..Limits::default()
    };
    let (d, ep) = daemon(Setup {
        limits,
        ..Setup::default()
    })
    .await;
    let c = client(&ep).await;
    let key = "topoq/v1/default/step/r1";
    let enc = |r: &StepRequest| codec::encode(r).unwrap();
    raw(&c, key, enc(&StepRequest::start(1, sensors(0))))
        .await
        .unwrap();
    raw(&c, key, enc(&StepRequest::next(1, 1, sensors(1), 0.0)))
        .await
        .unwrap();
    raw(
        &c,
        "topoq/v1/default/step/r2",
        enc(&StepRequest::start(1, sensors(0))),
    )
    .await
    .unwrap();

    let b = d.registry.get("default").unwrap().clone();
    let doc = b.document();
    let maps = raw(&c, "topoq/v1/default/maps", vec![]).await.unwrap();
    let snap: Snapshot = serde_json::from_slice(&maps).unwrap();
    assert_eq!(snap.neurons.len(), neurons());

    let nonfinite = br#"{"v":1,"episode":1,"seq":2,"sensors":[1e999,0,0,0,0,0,0,0],"reward":0}"#;
    let cases: Vec<(&str, &str, Vec<u8>, ErrorCode)> = vec![
        (
            "malformed",
            key,
            b"{not json".to_vec(),
            ErrorCode::Malformed,
        ),
        ("empty", key, vec![], ErrorCode::Malformed),
        (
            "dimension",
            key,
            enc(&StepRequest::next(1, 2, vec![0.0; 3], 0.0)),
            ErrorCode::BadDimension,
        ),
        ("non-finite", key, nonfinite.to_vec(), ErrorCode::NonFinite),
        (
            "stale",
            key,
            enc(&StepRequest::next(1, 0, sensors(1), 0.0)),
            ErrorCode::StaleSeq,
        ),
        (
            "gap",
            key,
            enc(&StepRequest::next(1, 3, sensors(1), 0.0)),
            ErrorCode::StaleSeq,
        ),
        ("oversized", key, vec![b' '; 5000], ErrorCode::TooLarge),
        (
            "unknown brain",
            "topoq/v1/nobrain/step/r1",
            enc(&StepRequest::start(1, sensors(0))),
            ErrorCode::UnknownBrain,
        ),
        (
            // The brain is what is wrong first, not the agent's name.
            "unknown brain, bad agent name",
            "topoq/v1/nobrain/step/bad.name",
            enc(&StepRequest::start(1, sensors(0))),
            ErrorCode::UnknownBrain,
        ),
        (
            // An invalid brain name (reserved here) is answered, not ignored.
            "bad brain name",
            "topoq/v1/learners/step/r1",
            enc(&StepRequest::start(1, sensors(0))),
            ErrorCode::Malformed,
        ),
        (
            // Keys no queryable of a brain has are answered, not left to
            // time out: one segment too many or too few, or a query on a
            // key that is put to.
            "extra segment",
            "topoq/v1/default/step/r1/x",
            enc(&StepRequest::start(1, sensors(0))),
            ErrorCode::Malformed,
        ),
        (
            "no agent segment",
            "topoq/v1/default/step",
            enc(&StepRequest::start(1, sensors(0))),
            ErrorCode::Malformed,
        ),
        (
            "maps, extra segment",
            "topoq/v1/default/maps/x",
            vec![],
            ErrorCode::Malformed,
        ),
        (
            "a publication's key",
            "topoq/v1/default/action/r1",
            vec![],
            ErrorCode::Malformed,
        ),
        ("the root", "topoq/v1", vec![], ErrorCode::Malformed),
        (
            "unknown brain, extra segment",
            "topoq/v1/nobrain/step/r1/x",
            enc(&StepRequest::start(1, sensors(0))),
            ErrorCode::UnknownBrain,
        ),
        (
            "agents",
            "topoq/v1/default/step/r3",
            enc(&StepRequest::start(1, sensors(0))),
            ErrorCode::Limit,
        ),
    ];
    for (name, k, body, code) in cases {
        let before = d.metrics.errors(code);
        let e: ErrorReply = raw(&c, k, body).await.expect_err(name);
        assert_eq!(e.error.code, code, "{name}: {}", e.error.message);
        assert!(b.document() == doc, "{name} changed the brain");
        assert_eq!(d.metrics.errors(code), before + 1, "{name} counted once");
    }
    // Far over --max-payload but within zenoh's limit for us (16 x, at
    // least 64 MiB): answered too_large. Over that limit zenoh drops it
    // before it is whole in memory, so it ends unanswered.
    let e = raw(&c, key, vec![b' '; 1000 << 10])
        .await
        .expect_err("1000 KiB");
    assert_eq!(e.error.code, ErrorCode::TooLarge);
    let replies = t(c
        .session()
        .get(key)
        .payload(vec![b' '; 65 << 20])
        .timeout(Duration::from_secs(5)))
    .await
    .unwrap();
    // The query's own timeout is all that ends it (zenoh's local error
    // reply, not an ErrorReply of the daemon's).
    while let Ok(r) = t(replies.recv_async()).await {
        let e = r.result().expect_err("a 65 MiB step was answered");
        let body = e.payload().to_bytes();
        assert!(
            serde_json::from_slice::<ErrorReply>(&body).is_err(),
            "the daemon answered a 65 MiB step: {}",
            String::from_utf8_lossy(&body)
        );
    }
    assert!(b.document() == doc, "the 65 MiB step changed the brain");
    assert_eq!(
        raw(&c, "topoq/v1/default/maps", vec![]).await.unwrap(),
        maps
    );
    assert_eq!(b.agents(), 2);
    // The sequence is intact: seq 2 still goes through.
    raw(&c, key, enc(&StepRequest::next(1, 2, sensors(2), 0.0)))
        .await
        .unwrap();
    // A bad agent name under a served brain is refused once, by the
    // brain's queryable alone (not again by the daemon's catch-all).
    let all = every_reply(&c, "topoq/v1/default/step/bad.name").await;
    assert_eq!(all.len(), 1, "{all:?}");
    assert!(all[0].1.is_err(), "{all:?}");
    // The catch-all's answer to a key of the wrong shape says where
    // queries go.
    let e = raw(&c, "topoq/v1/default/step/r1/x", vec![])
        .await
        .expect_err("extra segment");
    for part in [
        "topoq/v1/default/step/r1/x",
        "topoq/v1/<brain>/step/<agent>",
    ] {
        assert!(e.error.message.contains(part), "{}", e.error.message);
    }
    // A wildcard query's replies name who answered.
    for pattern in ["topoq/v1/*/info", "topoq/v1/*/maps"] {
        let all = every_reply(&c, pattern).await;
        let keys: Vec<&str> = all.iter().map(|(k, _)| k.as_str()).collect();
        let want = pattern.replace('*', "default");
        assert_eq!(keys, [want.as_str()], "{pattern}");
        assert!(all[0].1.is_ok(), "{pattern}");
    }
    // The typed client surfaces codes too.
    let err = t(c.brain("nobrain").unwrap().info()).await.unwrap_err();
    assert_eq!(err.code(), Some(ErrorCode::UnknownBrain), "{err}");
    let err = t(c.brain("nobrain").unwrap().maps()).await.unwrap_err();
    assert_eq!(err.code(), Some(ErrorCode::UnknownBrain), "{err}");
    // Served brains are never shadowed by the catch-all.
    assert_eq!(
        t(c.brain("default").unwrap().info()).await.unwrap().brain,
        "default"
    );

    t(c.close()).await.unwrap();
    t(d.shutdown()).await.unwrap();
}

/// Every reply to an empty query on `key`: its key, and OK or error.
async fn every_reply(c: &topoq_client::Client, key: &str) -> Vec<(String, Result<(), ()>)> {
    let replies = t(c.session().get(key).timeout(Duration::from_secs(2)))
        .await
        .unwrap();
    let mut all = Vec::new();
    while let Ok(r) = t(replies.recv_async()).await {
        match r.result() {
            Ok(s) => all.push((s.key_expr().to_string(), Ok(()))),
            Err(_) => all.push((String::new(), Err(()))),
        }
    }
    all
}

/// A snapshot reduced to its counters and a hash of the bits of every
/// prototype and Q-value, neuron by neuron.
fn fingerprint(steps: u64, episodes: u64, values: Vec<f64>) -> (u64, u64, u64) {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for v in values {
        v.to_bits().hash(&mut h);
    }
    (steps, episodes, h.finish())
}

/// The writer's episodes below, in an embedded learner: the fingerprint
/// of every state between two of its calls.
fn replay_writer() -> std::collections::HashSet<(u64, u64, u64)> {
    use topoq_server::learn::config::LearnerConfig;
    use topoq_server::learn::learner::{AgentState, AnyLearner, Learner, Mode as Learn};
    use topoq_server::learn::qlearn::End;
    let mut l = AnyLearner::new(LearnerConfig::default()).unwrap();
    let mut agent = AgentState::default();
    let mut states = std::collections::HashSet::new();
    let mut record = |l: &AnyLearner| {
        let (sm, q) = (l.state_map().unwrap(), l.q_maps().unwrap());
        let mut values = Vec::new();
        for n in 0..sm.neurons() {
            values.extend(sm.prototype(n));
            values.extend(q.q_map(n));
        }
        let c = l.counters();
        states.insert(fingerprint(c.learner_steps, c.episodes, values));
    };
    record(&l);
    for e in 0..6 {
        l.step(&mut agent, &sensors(e), None, Learn::Learn).unwrap();
        record(&l);
        for i in 1..15 {
            l.step(&mut agent, &sensors(i + e), Some(0.1), Learn::Learn)
                .unwrap();
            record(&l);
        }
        l.end(&mut agent, &sensors(0), 1.0, End::Terminated)
            .unwrap();
        record(&l);
    }
    states
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn http_endpoints_and_consistent_snapshots_under_a_writer() {
    let dir = tempfile::tempdir().unwrap();
    let (d, ep) = daemon(Setup {
        http_token: Some("s3cret".into()),
        state_dir: Some(dir.path().to_path_buf()),
        ..Setup::default()
    })
    .await;
    let addr = d.http_addr.unwrap();
    let c = client(&ep).await;

    // A writer keeps learning while snapshots are read.
    let brain = c.brain("default").unwrap();
    let writer = tokio::spawn(async move {
        let mut a = brain.agent("w").await.unwrap();
        for e in 0..6 {
            a.step(&sensors(e), None).await.unwrap();
            for i in 1..15 {
                a.step(&sensors(i + e), Some(0.1)).await.unwrap();
            }
            a.end(&sensors(0), 1.0, Done::Terminated).await.unwrap();
        }
        a.close().await.unwrap();
    });
    let mut last = 0;
    let mut shown = Vec::new();
    // At least 8 reads, and on until the writer is done, so that reads
    // overlap its steps however the two are scheduled.
    while shown.len() < 8 || !writer.is_finished() {
        let (st, body) = http(addr, "GET", "/maps", None).await;
        assert_eq!(st, 200);
        let s: Snapshot = serde_json::from_slice(&body).unwrap();
        assert!(s.learner_steps >= last);
        last = s.learner_steps;
        assert_eq!(s.neurons.len(), neurons());
        let mut values = Vec::new();
        for n in &s.neurons {
            let q = n.q_flat(&s.cells()).unwrap();
            assert_eq!(q.len(), 21 * 21);
            assert!(q.iter().all(|x| x.is_finite()));
            values.extend(&n.prototype);
            values.extend(q);
        }
        shown.push(fingerprint(s.learner_steps, s.episodes, values));
    }
    t(writer).await.unwrap();
    // Each snapshot is one the learner passed through between two steps:
    // the same steps replayed in an embedded learner (same seed, so the
    // same exploration) give every state it could show.
    let states = replay_writer();
    for (i, f) in shown.iter().enumerate() {
        assert!(
            states.contains(f),
            "snapshot {i} (learner_steps {}, episodes {}) is no state the learner passed through",
            f.0,
            f.1
        );
    }

    let (st, body) = http(addr, "GET", "/health", None).await;
    assert_eq!((st, body.as_slice()), (200, &br#"{"status":"ok"}"#[..]));
    let (st, body) = http(addr, "GET", "/brains", None).await;
    let v: serde_json::Value = serde_json::from_slice(&body).unwrap();
    assert_eq!(st, 200);
    assert_eq!(v["brains"][0]["brain"], "default");
    assert_eq!(v["brains"][0]["episodes"], 6);
    let (st, body) = http(addr, "GET", "/brains/default/maps/3", None).await;
    assert_eq!(st, 200);
    let n: serde_json::Value = serde_json::from_slice(&body).unwrap();
    assert_eq!(n["id"], 3);
    assert_eq!(n["q"].as_array().unwrap().len(), 21);
    let (st, png) = http(addr, "GET", "/brains/default/maps/3.png", None).await;
    assert_eq!(st, 200);
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(
        http(
            addr,
            "GET",
            &format!("/brains/default/maps/{}", neurons()),
            None
        )
        .await
        .0,
        404
    );
    assert_eq!(http(addr, "GET", "/brains/nope/maps", None).await.0, 404);
    // Only digits name a neuron, and a long name is not echoed in full.
    assert_eq!(
        http(addr, "GET", "/brains/default/maps/+1", None).await.0,
        404
    );
    let long = format!("/brains/{}/maps", "a".repeat(10_000));
    let (st, body) = http(addr, "GET", &long, None).await;
    assert_eq!(st, 404);
    assert!(body.len() < 1000, "{} bytes", body.len());
    let (st, body) = http(addr, "GET", "/brains/default/stats", None).await;
    let v: serde_json::Value = serde_json::from_slice(&body).unwrap();
    assert_eq!(st, 200);
    assert_eq!(v["window"], 6);
    assert_eq!(v["success_rate"], 1.0);
    assert_eq!(v["mean_steps"], 15.0);
    let (st, body) = http(addr, "GET", "/metrics", None).await;
    let text = String::from_utf8(body).unwrap();
    assert_eq!(st, 200);
    assert!(text.contains("topoq_steps_total 96\n"), "{text}");
    assert!(text.contains("topoq_episodes_total 6\n"), "{text}");
    assert!(text.contains("topoq_errors_total{code=\"stale_seq\"} 0\n"));

    // A refused reset changes nothing.
    let b = d.registry.get("default").unwrap();
    let doc = b.document();
    for token in [None, Some("bad")] {
        assert_eq!(
            http(addr, "POST", "/brains/default/reset", token).await.0,
            401
        );
        assert!(
            b.document() == doc,
            "a refused reset ({token:?}) changed the brain"
        );
    }
    assert_eq!(
        t(c.brain("default").unwrap().info())
            .await
            .unwrap()
            .episodes,
        6
    );

    assert_eq!(
        http(addr, "POST", "/brains/default/checkpoint", None)
            .await
            .0,
        401
    );
    assert_eq!(
        http(addr, "POST", "/brains/default/checkpoint", Some("bad"))
            .await
            .0,
        401
    );
    assert_eq!(
        http(addr, "POST", "/brains/default/checkpoint", Some("s3cret"))
            .await
            .0,
        200
    );
    assert_eq!(
        http(addr, "POST", "/brains/default/reset", Some("s3cret"))
            .await
            .0,
        200
    );
    assert_eq!(
        t(c.brain("default").unwrap().info())
            .await
            .unwrap()
            .episodes,
        0
    );

    t(c.close()).await.unwrap();
    t(d.shutdown()).await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn restart_loads_the_same_maps_and_a_corrupt_file_stops_the_start() {
    let dir = tempfile::tempdir().unwrap();
    let setup = || Setup {
        state_dir: Some(dir.path().to_path_buf()),
        ..Setup::default()
    };
    let (d, ep) = daemon(setup()).await;
    let c = client(&ep).await;
    let mut a = t(c.brain("default").unwrap().agent("r")).await.unwrap();
    for _ in 0..2 {
        t(a.step(&sensors(0), None)).await.unwrap();
        for i in 1..6 {
            t(a.step(&sensors(i), Some(0.0))).await.unwrap();
        }
        t(a.end(&sensors(6), 1.0, Done::Terminated)).await.unwrap();
    }
    t(a.close()).await.unwrap();
    t(c.close()).await.unwrap();
    let doc = d.registry.get("default").unwrap().document();
    let snap = d.registry.get("default").unwrap().snapshot().unwrap();
    t(d.shutdown()).await.unwrap();

    let (d, _) = daemon(setup()).await;
    let b = d.registry.get("default").unwrap();
    assert_eq!(b.document(), doc);
    assert_eq!(b.snapshot().unwrap(), snap);
    assert_eq!(b.info().episodes, 2);
    t(d.shutdown()).await.unwrap();

    let bad = dir.path().join("broken.brain.json");
    std::fs::write(&bad, b"{\"version\": 1, \"learner\": 42}").unwrap();
    let before = std::fs::read(dir.path().join("default.brain.json")).unwrap();
    let err = t(topoq_server::daemon::start(topoq_server::daemon::Options {
        state_dir: Some(dir.path().to_path_buf()),
        ..Default::default()
    }))
    .await
    .err()
    .expect("a corrupt file stops the start");
    let msg = format!("{err:#}");
    assert!(
        msg.contains("broken.brain.json") && msg.contains("refusing to start"),
        "{msg}"
    );
    assert_eq!(
        std::fs::read(&bad).unwrap(),
        b"{\"version\": 1, \"learner\": 42}"
    );
    assert_eq!(
        std::fs::read(dir.path().join("default.brain.json")).unwrap(),
        before
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn two_agents_share_a_brain_and_suggestions_are_validated() {
    let (d, ep) = daemon(Setup::default()).await;
    let c = client(&ep).await;
    let brain = c.brain("default").unwrap();
    let run = |name: &'static str| {
        let brain = brain.clone();
        tokio::spawn(async move {
            let mut a = brain.agent(name).await.unwrap();
            for e in 0..3 {
                a.step(&sensors(e), None).await.unwrap();
                for i in 1..8 {
                    a.step(&sensors(i), Some(0.0)).await.unwrap();
                }
                a.end(&sensors(9), 1.0, Done::Truncated).await.unwrap();
            }
            a
        })
    };
    let (a, b) = (run("left"), run("right"));
    let (a, b) = (t(a).await.unwrap(), t(b).await.unwrap());
    assert_eq!(t(brain.info()).await.unwrap().episodes, 6);
    assert_eq!(d.registry.get("default").unwrap().agents(), 2);

    // A valid suggestion for every agent, one with a wrong dimension, and
    // one for an agent without a session (held for its first step): two
    // applied, one refused.
    let good = topoq_client::Suggestion {
        v: topoq_client::Version,
        source: "test".into(),
        center: vec![0.0, 2.0],
        width: topoq_client::Width::Uniform(0.2),
        gain: 1.0,
        ttl_steps: 3,
    };
    let bad = topoq_client::Suggestion {
        center: vec![0.0],
        ..good.clone()
    };
    t(brain.suggest(None, &good)).await.unwrap();
    t(brain.suggest(Some("left"), &bad)).await.unwrap();
    t(brain.suggest(Some("nobody"), &good)).await.unwrap();
    t(async {
        while d.metrics.suggestions_rejected() + d.metrics.suggestions_applied() < 3 {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await;
    suggestion_counts_are(&d, 2, 1, 0).await;

    // An agent that leaves (token undeclared) loses its session.
    t(a.close()).await.unwrap();
    t(async {
        while d.registry.get("default").unwrap().agents() > 1 {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await;
    t(b.close()).await.unwrap();
    t(async {
        while d.registry.get("default").unwrap().agents() > 0 {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await;
    // A valid suggestion for all with no agent there reached no field: it
    // is counted apart, not as applied.
    t(brain.suggest(None, &good)).await.unwrap();
    t(async {
        while d.metrics.suggestions_unheard() < 1 {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await;
    suggestion_counts_are(&d, 2, 1, 1).await;
    t(c.close()).await.unwrap();
    t(d.shutdown()).await.unwrap();
}

/// `/metrics` shows these suggestion counters, each as a whole line (so
/// that 2 is not passed by 20).
async fn suggestion_counts_are(
    d: &topoq_server::daemon::Daemon,
    applied: u64,
    rejected: u64,
    unheard: u64,
) {
    let (_, body) = http(d.http_addr.unwrap(), "GET", "/metrics", None).await;
    let text = String::from_utf8(body).unwrap();
    for (name, n) in [
        ("applied", applied),
        ("rejected", rejected),
        ("unheard", unheard),
    ] {
        let line = format!("topoq_suggestions_{name}_total {n}");
        assert!(text.lines().any(|l| l == line), "{line}: {text}");
    }
}

/// The per-brain queues are sized from the agent limit (and grow on
/// demand up to that size): a huge limit (or usize::MAX) must still
/// start a daemon that serves, not abort on the allocation or overflow.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_huge_agent_limit_still_starts() {
    for max_agents_per_brain in [100_000_000, usize::MAX] {
        let (d, ep) = daemon(Setup {
            limits: Limits {
                max_agents_per_brain,
                ..Limits::default()
            },
            ..Setup::default()
        })
        .await;
        let c = client(&ep).await;
        let mut agent = t(c.brain("default").unwrap().agent("r")).await.unwrap();
        assert!(t(agent.step(&sensors(0), None)).await.is_ok());
        t(agent.close()).await.unwrap();
        t(c.close()).await.unwrap();
        t(d.shutdown()).await.unwrap();
    }
}

/// A flood of `maps` queries overfills the brain's queue (256): every
/// query is then either answered or dropped and counted, in the daemon's
/// counter and in `/metrics`, and a dropped query ends at once with no
/// reply rather than at its timeout. A brain of two neurons keeps the
/// answered snapshots small.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_flooded_queue_counts_every_query_it_drops() {
    use topoq_server::daemon::{self, BrainSpec, Options};
    use topoq_server::learn::config::{LearnerConfig, StateMapConfig};
    use topoq_server::metrics::Queue;
    use zenoh::query::ConsolidationMode;

    let dir = tempfile::tempdir().unwrap();
    let cfg = LearnerConfig {
        state_map: StateMapConfig {
            neurons: 2,
            ..LearnerConfig::default().state_map
        },
        ..LearnerConfig::default()
    };
    let ep = common::free_endpoint();
    let d = t(daemon::start(Options {
        listen: vec![ep.clone()],
        http: Some("127.0.0.1:0".parse().unwrap()),
        state_dir: Some(dir.path().join("state")),
        brains: vec![BrainSpec {
            name: topoq_proto::BrainId::new("tiny").unwrap(),
            config: Some(common::brain_file(dir.path(), &cfg)),
        }],
        ..Options::default()
    }))
    .await
    .expect("daemon starts");
    let c = client(&ep).await;

    const FLOOD: u64 = 2000;
    let mut pending = Vec::new();
    for _ in 0..FLOOD {
        // Far past `t`'s bound: a dropped query left open would trip it.
        let replies = c
            .session()
            .get("topoq/v1/tiny/maps")
            .consolidation(ConsolidationMode::None)
            .timeout(3 * common::HANG);
        pending.push(t(replies).await.unwrap());
    }
    let (mut answered, mut refused) = (0u64, 0u64);
    for replies in pending {
        while let Ok(r) = t(replies.recv_async()).await {
            match r.result() {
                Ok(s) => {
                    let snap: Snapshot = serde_json::from_slice(&s.payload().to_bytes()).unwrap();
                    assert_eq!(snap.neurons.len(), 2);
                    answered += 1;
                }
                Err(_) => refused += 1,
            }
        }
    }
    let dropped = d.metrics.dropped_from(Queue::Maps);
    assert_eq!(refused, 0);
    // 2000 sent without waiting against a queue of 256: answering would
    // have to keep pace with sending (one run: 363 answered).
    assert!(
        dropped > 0,
        "nothing was dropped: the counting went untested"
    );
    // The daemon-wide `*/maps` queryable sees these queries too, and must
    // let them go rather than queue (and drop) them.
    assert_eq!(d.metrics.dropped_from(Queue::UnknownBrain), 0);
    assert_eq!(
        answered + dropped,
        FLOOD,
        "{answered} answered, {dropped} counted as dropped"
    );
    let (status, body) = http(d.http_addr.unwrap(), "GET", "/metrics", None).await;
    assert_eq!(status, 200);
    let text = String::from_utf8(body).unwrap();
    assert!(
        text.contains(&format!(
            "topoq_dropped_total{{queue=\"maps\"}} {dropped}\n"
        )),
        "{text}"
    );
    assert!(
        text.contains("topoq_dropped_total{queue=\"step\"} 0\n"),
        "{text}"
    );
    eprintln!("{FLOOD} maps queries: {answered} answered, {dropped} dropped");
    t(c.close()).await.unwrap();
    t(d.shutdown()).await.unwrap();
}

/// A brain with a 401 x 401 field takes about 10 ms a step (release build,
/// this project's 2-core host; the test profile optimises too), ten times
/// `aside::SLOW_STEP`: its steps after the first run aside from the async
/// workers (the hand-off itself is tested in `server/src/aside.rs`),
/// `/metrics` counts them, and the replies, and the docking brain's
/// beside it, are well formed. (The docking brain's count is not asserted:
/// on a busy host one of its 40 us steps may be preempted for a
/// millisecond, and then it rightly steps aside.)
#[tokio::test(flavor = "multi_thread", worker_threads = 1)]
async fn a_slow_brains_steps_run_aside_and_metrics_count_them() {
    use topoq_proto::BrainId;
    use topoq_server::daemon::BrainSpec;
    use topoq_server::learn::config::LearnerConfig;

    let mut slow = LearnerConfig::default();
    for a in &mut slow.axes {
        a.cells = 401;
    }
    slow.state_map.neurons = 8;
    let dir = tempfile::tempdir().unwrap();
    let (d, ep) = daemon(Setup {
        brains: vec![
            BrainSpec {
                name: BrainId::default_brain(),
                config: None,
            },
            BrainSpec {
                name: BrainId::new("slow").unwrap(),
                config: Some(common::brain_file(dir.path(), &slow)),
            },
        ],
        ..Setup::default()
    })
    .await;
    let addr = d.http_addr.unwrap();
    let c = client(&ep).await;
    let (slow_brain, quick_brain) = (c.brain("slow").unwrap(), c.brain("default").unwrap());
    let mut robot = t(slow_brain.agent("r")).await.unwrap();
    let mut quick = t(quick_brain.agent("q")).await.unwrap();
    let first = t(robot.step(&sensors(0), None)).await.unwrap();
    assert_eq!(first.seq, 0);
    assert!(d.registry.get("slow").unwrap().is_slow());
    for i in 1..3 {
        let r = t(robot.step(&sensors(i), Some(0.1))).await.unwrap();
        assert_eq!(r.seq, i as u64);
        let a = r.action.expect("an action");
        assert!(a.iter().all(|v| v.is_finite()), "{a:?}");
        let q = t(quick.step(&sensors(i), if i == 1 { None } else { Some(0.1) }))
            .await
            .unwrap();
        assert_eq!(q.seq, i as u64 - 1);
    }
    let (status, body) = t(http(addr, "GET", "/metrics", None)).await;
    assert_eq!(status, 200);
    let text = String::from_utf8(body).unwrap();
    // The first step found the brain quick; the two after it ran aside.
    assert!(
        text.contains("topoq_steps_aside_total{brain=\"slow\"} 2\n"),
        "{text}"
    );
    assert_eq!(d.registry.get("slow").unwrap().info().learner_steps, 2);
    // An episode's end decides nothing, however quick: the brain stays
    // slow, and the next episode's first step runs aside too.
    let end = t(robot.end(&sensors(3), 1.0, Done::Terminated))
        .await
        .unwrap();
    assert!(end.action.is_none());
    assert!(d.registry.get("slow").unwrap().is_slow());
    t(robot.step(&sensors(4), None)).await.unwrap();
    assert_eq!(d.registry.get("slow").unwrap().steps_aside(), 4);
    t(d.shutdown()).await.unwrap();
}
