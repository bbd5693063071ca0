//! `topoq bench`'s measurement against an in-process daemon over real
//! zenoh on loopback: every step is answered once, with the right
//! (episode, seq), by many agents at once; greedy steps leave the brain
//! unchanged. (The figures themselves are a benchmark, not a test.)

mod common;

use common::{client, daemon, t, Setup};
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
    assert!(r.steps_per_s > 0.0);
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
