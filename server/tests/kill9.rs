//! The real binary: train over zenoh, `kill -9`, restart. Every episode
//! of a checkpoint written before the kill must be back, with the maps of
//! the last checkpoint, even when the kill lands while a checkpoint is
//! being written. Where the kill lands is chance, so the test also leaves
//! what a kill mid-save leaves, a half-written temporary file beside the
//! last checkpoint, before the restart. (That the saver writes an ended episode within SPEC.md
//! section 7's second is a unit test of its rule, in persist.rs: a
//! clock-bound assertion here would fail on a slow disk, not on a bug.)

use std::time::Duration;

use topoq_client::{Agent, Client, Done};
use topoq_server::learn::learner::Learner;

mod common;
use common::{free_port, ready, spawn, t};

fn sensors(i: usize) -> Vec<f64> {
    (0..8).map(|k| ((i + k) % 7) as f64 / 7.0).collect()
}

/// One docking-like episode of nine steps.
async fn episode(agent: &mut Agent) {
    t(agent.step(&sensors(0), None)).await.unwrap();
    for i in 1..8 {
        t(agent.step(&sensors(i), Some(-0.05))).await.unwrap();
    }
    t(agent.end(&sensors(8), 1.0, Done::Terminated))
        .await
        .unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn kill_9_keeps_every_saved_episode_even_mid_save() {
    let dir = tempfile::tempdir().unwrap();
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let mut child = spawn(&ep, dir.path(), &["--no-http"]);
    let c = t(Client::connect(&ep)).await.unwrap();
    ready(&c).await;
    let mut agent = t(c.brain("default").unwrap().agent("r")).await.unwrap();

    // A fixed number of episodes, then a wait until the saver has written
    // them all: by an event, not a sleep, so a slow disk cannot fail the
    // test (the saver's one-second rule is a unit test in persist.rs).
    const OLD: u64 = 25;
    for _ in 0..OLD {
        episode(&mut agent).await;
    }
    let file = dir.path().join("default.brain.json");
    t(async {
        loop {
            let saved = std::fs::read(&file)
                .ok()
                .and_then(|f| topoq_server::learn::state::from_document(&f).ok());
            if saved.is_some_and(|s| s.counters().episodes >= OLD) {
                break;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await;
    // Then more, right up to the kill, so that it can land mid-save.
    for _ in 0..10 {
        episode(&mut agent).await;
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    drop(agent);

    let file = std::fs::read(&file).expect("a checkpoint exists");
    let saved = topoq_server::learn::state::from_document(&file).unwrap();
    // The next checkpoint, cut off where the kill would have cut it.
    let tmp = dir.path().join(".default.brain.json.tmp");
    std::fs::write(&tmp, &file[..file.len() / 2]).unwrap();

    let mut child = spawn(&ep, dir.path(), &["--no-http"]);
    let info = ready(&c).await;
    assert!(
        info.episodes >= OLD,
        "{} episodes back, {OLD} were saved before the kill",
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
