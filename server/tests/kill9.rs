//! The real binary: train over zenoh, `kill -9`, restart. Every episode
//! that ended more than a second before the kill must be back (SPEC.md
//! section 7), with the maps of the last checkpoint.

use std::time::{Duration, Instant};

use topoq_client::{Client, Done};
use topoq_server::learn::learner::Learner;

mod common;
use common::{free_port, spawn, t};

/// Waits until the daemon answers `info` (it is starting up).
async fn ready(c: &Client) -> topoq_client::Info {
    let b = c.brain("default").unwrap();
    t(async {
        loop {
            if let Ok(i) = b.info().await {
                return i;
            }
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
    })
    .await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn kill_9_keeps_every_episode_older_than_a_second() {
    let dir = tempfile::tempdir().unwrap();
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let mut child = spawn(&ep, dir.path(), &["--no-http"]);
    let c = t(Client::connect(&ep)).await.unwrap();
    ready(&c).await;
    let mut agent = t(c.brain("default").unwrap().agent("r")).await.unwrap();

    let sensors = |i: usize| -> Vec<f64> { (0..8).map(|k| ((i + k) % 7) as f64 / 7.0).collect() };
    let mut ended = Vec::new();
    let start = Instant::now();
    // Train for a while (the duration only sets how much is trained).
    while start.elapsed() < Duration::from_secs(3) {
        t(agent.step(&sensors(0), None)).await.unwrap();
        for i in 1..8 {
            t(agent.step(&sensors(i), Some(-0.05))).await.unwrap();
        }
        t(agent.end(&sensors(8), 1.0, Done::Terminated))
            .await
            .unwrap();
        ended.push(Instant::now());
    }
    let killed = Instant::now();
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    drop(agent);

    let file = std::fs::read(dir.path().join("default.brain.json")).expect("a checkpoint exists");
    let saved = topoq_server::learn::state::from_document(&file).unwrap();
    let must_have = ended
        .iter()
        .filter(|e| killed.duration_since(**e) > Duration::from_secs(1))
        .count() as u64;

    let mut child = spawn(&ep, dir.path(), &["--no-http"]);
    let info = ready(&c).await;
    assert!(
        info.episodes >= must_have,
        "{} episodes back, {must_have} ended more than 1 s before the kill",
        info.episodes
    );
    assert_eq!(info.episodes, saved.counters().episodes);
    assert_eq!(info.learner_steps, saved.counters().learner_steps);
    let maps = t(c.brain("default").unwrap().maps()).await.unwrap();
    let q = saved.q_maps().unwrap();
    for n in &maps.neurons {
        assert_eq!(n.q_flat(&maps.cells()).unwrap(), q.q_map(n.id));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    t(c.close()).await.unwrap();
}
