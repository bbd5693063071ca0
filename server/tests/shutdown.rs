//! The real binary under SIGTERM while an HTTP client has sent half a
//! request and stalls: graceful HTTP shutdown would wait for that
//! connection for ever, so the daemon must cut it after its grace period
//! and still write the final checkpoint of what was learned.

use std::io::Write;
use std::process::{Child, Command};
use std::time::{Duration, Instant};

use topoq_client::Client;
use topoq_server::learn::learner::Learner;

mod common;
use common::{free_port, spawn, t, HANG};

/// Waits for the child to exit, failing (and killing it) after [`HANG`].
fn wait_bounded(child: &mut Child) -> std::process::ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if start.elapsed() > HANG {
            child.kill().unwrap();
            child.wait().unwrap();
            panic!("the daemon did not exit within {HANG:?} of SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn sigterm_with_a_stalled_http_client_still_checkpoints_and_exits() {
    let dir = tempfile::tempdir().unwrap();
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let http = format!("127.0.0.1:{}", free_port());
    let mut child = spawn(&ep, dir.path(), &["--http", &http]);
    let c = t(Client::connect(&ep)).await.unwrap();
    let b = c.brain("default").unwrap();
    t(async {
        while b.info().await.is_err() {
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
    })
    .await;
    // Learning steps in one unfinished episode: no episode end makes the
    // saver write them, so only the final checkpoint can.
    let mut agent = t(b.agent("r")).await.unwrap();
    let x = |i: usize| -> Vec<f64> { (0..8).map(|k| ((i + k) % 5) as f64 / 5.0).collect() };
    t(agent.step(&x(0), None)).await.unwrap();
    for i in 1..10 {
        t(agent.step(&x(i), Some(0.1))).await.unwrap();
    }
    let steps = t(b.info()).await.unwrap().learner_steps;
    assert_eq!(steps, 9);

    let mut stalled = std::net::TcpStream::connect(&http).unwrap();
    stalled.write_all(b"GET /brains HTTP/1.1\r\n").unwrap();
    std::thread::sleep(Duration::from_millis(300));

    let pid = child.id().to_string();
    let killed = Command::new("kill").args(["-TERM", &pid]).status().unwrap();
    assert!(killed.success());
    let status = wait_bounded(&mut child);
    assert!(status.success(), "exit status {status}");
    drop(stalled);

    let file = std::fs::read(dir.path().join("default.brain.json")).expect("a final checkpoint");
    let saved = topoq_server::learn::state::from_document(&file).unwrap();
    assert_eq!(saved.counters().learner_steps, steps);
    drop(agent);
    t(c.close()).await.unwrap();
}
