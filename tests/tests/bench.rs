//! `topoq bench`'s measurement against an in-process daemon over real
//! zenoh on loopback: every step is answered once, with the right
//! (episode, seq), by many agents at once; greedy steps leave the brain
//! unchanged. (The figures themselves are a benchmark, not a test.)

mod common;

use common::{client, daemon, t, Setup, HANG};
use topoq_client::bench::{self, BenchOptions};
use topoq_client::Mode;

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn many_agents_get_every_reply_once_and_greedy_changes_nothing() {
    let (d, ep) = daemon(Setup::default()).await;
    let c = client(&ep).await;
    let brain = c.brain("default").unwrap();

    let o = BenchOptions {
        agents: 8,
        steps: 403,
        episode_len: 10,
        // Only a hang may count as lost: a loaded machine is no loss.
        timeout: HANG,
        ..BenchOptions::default()
    };
    let r = t(bench::run(&brain, &o)).await.unwrap();
    assert_eq!(r.agents, 8);
    assert_eq!(r.steps, 403, "{}", r.lines());
    assert_eq!(
        (r.lost, r.duplicated, r.wrong, r.errors),
        (0, 0, 0, 0),
        "{}",
        r.lines()
    );
    assert!(r.p50_us <= r.p99_us && r.p99_us <= r.max_us && r.p50_us > 0);
    // The rate is the answered steps over the run's time, not a constant.
    assert!(r.elapsed_s > 0.0, "{}", r.lines());
    let rate = r.steps as f64 / r.elapsed_s;
    assert!(
        (r.steps_per_s - rate).abs() <= 1e-9 * rate,
        "{} vs {rate}: {}",
        r.steps_per_s,
        r.lines()
    );
    // 403 steps over 8 agents: 51 for three of them, 50 for five; an
    // episode of 10 requests learns 9 times (the first has no transition
    // behind it) and every tenth request ends one.
    let info = d.registry.get("default").unwrap().info();
    let learned: u64 = [51u64, 51, 51, 50, 50, 50, 50, 50]
        .iter()
        .map(|n| n - n.div_ceil(10))
        .sum();
    assert_eq!(info.learner_steps, learned);
    assert_eq!(info.episodes, 3 * 5 + 5 * 5);

    let before = d.registry.get("default").unwrap().document();
    let greedy = BenchOptions {
        agents: 4,
        steps: 100,
        mode: Mode::Greedy,
        seed: 2,
        prefix: "eval".into(),
        ..BenchOptions::default()
    };
    let r = t(bench::run(&brain, &greedy)).await.unwrap();
    assert_eq!((r.steps, r.lost, r.duplicated, r.errors), (100, 0, 0, 0));
    assert_eq!(d.registry.get("default").unwrap().document(), before);

    // A brain nobody serves is an error, not a hang or a zero report.
    let err = t(bench::run(&c.brain("nobody").unwrap(), &o))
        .await
        .expect_err("unknown brain refused");
    assert_eq!(err.code(), Some(topoq_client::ErrorCode::UnknownBrain));

    t(c.close()).await.unwrap();
    t(d.shutdown()).await.unwrap();
}

/// A misbehaving learner, which the real daemon cannot be made into: it
/// answers every third step twice, every fifth also once with a wrong seq,
/// seq 11 first with bytes that are no StepReply, the ending with an
/// action, and lets the first ask of seq 7 go unanswered. The bench must count
/// exactly that, and still finish every step.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn the_bench_counts_duplicated_wrong_and_lost_replies() {
    use std::collections::HashSet;
    use std::time::Duration;
    use topoq_proto::{codec, Axis, Info, Method, StepReply, StepRequest};

    // The fake is a zenoh peer of its own that the bench connects to (with
    // a daemon on the network its catch-all would answer `fake` too).
    let ep = common::free_endpoint();
    let s = common::listening_peer(&ep).await;
    let info = Info {
        v: topoq_proto::Version,
        brain: topoq_proto::BrainId::new("fake").unwrap(),
        method: Method::Random,
        sensor_dim: 2,
        axes: vec![Axis {
            name: "x".into(),
            unit: String::new(),
            min: 0.0,
            max: 1.0,
            cells: 3,
            limit: None,
        }],
        neurons: 0,
        learner_steps: 0,
        episodes: 0,
        decisions: 0,
    };
    let info_q = t(s.declare_queryable("topoq/v1/fake/info").complete(true))
        .await
        .unwrap();
    let step_q = t(s.declare_queryable("topoq/v1/fake/step/*").complete(true))
        .await
        .unwrap();
    let serve_info = tokio::spawn(async move {
        while let Ok(q) = info_q.recv_async().await {
            let body = codec::encode(&info).unwrap();
            q.reply("topoq/v1/fake/info", body).await.unwrap();
        }
    });
    let serve_steps = tokio::spawn(async move {
        let mut asked = HashSet::new();
        while let Ok(q) = step_q.recv_async().await {
            let bytes = q.payload().unwrap().to_bytes().into_owned();
            let req: StepRequest = codec::decode(&bytes, 1 << 16).unwrap();
            let first_ask = asked.insert((req.episode, req.seq));
            if req.seq == 7 && first_ask {
                continue; // lost: dropping the query ends it unanswered
            }
            let reply = |seq| StepReply {
                v: topoq_proto::Version,
                episode: req.episode,
                seq,
                // The ending (seq 19) wrongly carries an action too.
                action: Some(vec![0.5]),
                cell: req.done.is_none().then(|| vec![1]),
                q: 0.0,
                explored: false,
                settled: true,
                iterations: 1,
                learner_steps: 0,
                suggested: false,
            };
            let key = q.key_expr().clone();
            if req.seq == 13 && first_ask {
                // Only a reply for another seq: wrong, asked again, not lost.
                let r = reply(req.seq + 100);
                q.reply(key.clone(), codec::encode(&r).unwrap())
                    .await
                    .unwrap();
                continue;
            }
            if req.seq == 11 {
                // Not a StepReply at all: counted wrong, not the run's end.
                q.reply(key.clone(), b"not json".to_vec()).await.unwrap();
            }
            let send = |r: StepReply| q.reply(key.clone(), codec::encode(&r).unwrap());
            send(reply(req.seq)).await.unwrap();
            if req.seq.is_multiple_of(3) {
                send(reply(req.seq)).await.unwrap();
            }
            if req.seq.is_multiple_of(5) {
                send(reply(req.seq + 100)).await.unwrap();
            }
        }
    });

    // Not common::client: its readiness probe asks a daemon's catch-all,
    // and the fake has none. The bench's info query asks again until the
    // fake's queryable is routed.
    let c = t(topoq_client::Client::connect(&ep)).await.unwrap();
    let o = BenchOptions {
        agents: 1,
        steps: 20,
        episode_len: 20,
        // The fake's lost query ends at once (it is dropped); only a hang
        // of an answered one reaches this.
        timeout: Duration::from_secs(30),
        ..BenchOptions::default()
    };
    let r = t(bench::run(&c.brain("fake").unwrap(), &o)).await.unwrap();
    // seq 0..19: multiples of 3 (7 of them) duplicated; wrong: multiples
    // of 5 (4), seq 11's undecodable reply, seq 13's first answer and the
    // ending's action (7); lost: seq 7's first query.
    assert_eq!(r.steps, 20, "{}", r.lines());
    assert_eq!(
        (r.duplicated, r.wrong, r.lost, r.errors),
        (7, 7, 1, 0),
        "{}",
        r.lines()
    );
    // Seq 7's time is from its first query: it holds the pause before the
    // resend (a lower bound that a sleep sets, not a speed).
    assert!(r.max_us >= 100_000, "{}", r.lines());

    serve_info.abort();
    serve_steps.abort();
    t(c.close()).await.unwrap();
    t(s.close()).await.unwrap();
}
