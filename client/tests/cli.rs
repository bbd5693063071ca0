//! The `topoq` binary against an in-process daemon on a free loopback port.

use std::process::Command;
use std::time::Duration;

use topoq_server::daemon::{self, Daemon, Options};

/// A daemon with the default brain, listening on a free loopback port, and
/// its endpoint.
async fn start_daemon() -> (Daemon, String) {
    let ep = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        format!("tcp/127.0.0.1:{}", l.local_addr().unwrap().port())
    };
    let d = tokio::time::timeout(
        Duration::from_secs(60),
        daemon::start(Options {
            listen: vec![ep.clone()],
            ..Options::default()
        }),
    )
    .await
    .expect("the daemon starts within 60 s")
    .unwrap();
    (d, ep)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn info_step_and_maps_print_json() {
    let (d, ep) = start_daemon().await;
    let run = |args: &[&str]| {
        let ep = ep.clone();
        let args: Vec<String> = args.iter().map(|s| s.to_string()).collect();
        tokio::task::spawn_blocking(move || {
            let out = Command::new(env!("CARGO_BIN_EXE_topoq"))
                .arg("-e")
                .arg(&ep)
                .args(&args)
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "{args:?}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
        })
    };
    let timeout = Duration::from_secs(60);
    let info = tokio::time::timeout(timeout, run(&["info"]))
        .await
        .unwrap()
        .unwrap();
    assert_eq!(info["brain"], "default");
    assert_eq!(info["sensor_dim"], 8);
    // The daemon's liveliness token; no agent is present yet.
    let learners = info["learners"].as_array().unwrap();
    assert_eq!(learners.len(), 1, "{info}");
    assert!(learners[0].as_str().unwrap().starts_with("topoq-server-"));
    assert_eq!(info["agents"], serde_json::json!([]));
    let step = tokio::time::timeout(
        timeout,
        run(&[
            "step",
            "--agent",
            "cli",
            "--sensors",
            "0,0.1,0.2,0.3,0.4,0.5,0.6,-0.7",
        ]),
    )
    .await
    .unwrap()
    .unwrap();
    assert_eq!(step["seq"], 0);
    assert_eq!(step["action"].as_array().unwrap().len(), 2);
    let maps = tokio::time::timeout(timeout, run(&["maps"]))
        .await
        .unwrap()
        .unwrap();
    let neurons = topoq_server::learn::config::LearnerConfig::default()
        .state_map
        .neurons;
    assert_eq!(maps["neurons"].as_array().unwrap().len(), neurons);
    d.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn watch_prints_the_action_events_of_steps() {
    let (d, ep) = start_daemon().await;
    let timeout = Duration::from_secs(60);
    let watcher = Command::new(env!("CARGO_BIN_EXE_topoq"))
        .args(["-e", &ep, "watch", "--count", "3"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let watched = tokio::task::spawn_blocking(move || watcher.wait_with_output().unwrap());

    // Step until the watcher has seen three events: its subscription needs
    // a moment to reach the daemon, and events before that are not replayed.
    let c = topoq_client::Client::connect(&ep).await.unwrap();
    let mut agent = c.brain("default").unwrap().agent("w").await.unwrap();
    let mut sent = Vec::new();
    let deadline = std::time::Instant::now() + timeout;
    let r = agent.step(&[0.5; 8], None).await.unwrap();
    // The watcher may already see this first step's event.
    sent.push((r.episode, r.seq, r.action.unwrap()));
    while !watched.is_finished() && std::time::Instant::now() < deadline {
        let r = agent.step(&[0.4; 8], Some(0.0)).await.unwrap();
        sent.push((r.episode, r.seq, r.action.unwrap()));
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let out = tokio::time::timeout(timeout, watched)
        .await
        .unwrap()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 3);
    for ev in &lines {
        assert_eq!(ev["agent"], "w");
        let key = (ev["episode"].as_u64().unwrap(), ev["seq"].as_u64().unwrap());
        // Each event is one of the steps taken, with that step's action.
        let (_, _, action) = sent
            .iter()
            .find(|(e, s, _)| (*e, *s) == key)
            .unwrap_or_else(|| panic!("event {ev} is no step of ours"));
        assert_eq!(ev["action"], serde_json::json!(action));
    }
    // In order, without gaps.
    let seqs: Vec<u64> = lines.iter().map(|e| e["seq"].as_u64().unwrap()).collect();
    assert_eq!(seqs, vec![seqs[0], seqs[0] + 1, seqs[0] + 2]);
    agent.close().await.unwrap();
    c.close().await.unwrap();
    d.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn bench_prints_one_named_figure_per_line() {
    let (d, ep) = start_daemon().await;
    let out = tokio::task::spawn_blocking(move || {
        Command::new(env!("CARGO_BIN_EXE_topoq"))
            .args(["-e", &ep, "bench", "--agents", "2", "--steps", "60"])
            .output()
            .unwrap()
    })
    .await
    .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let figure = |name: &str| -> f64 {
        text.lines()
            .find_map(|l| l.strip_prefix(&format!("{name} ")))
            .unwrap_or_else(|| panic!("no {name} line in\n{text}"))
            .parse()
            .unwrap()
    };
    assert_eq!(figure("agents"), 2.0);
    assert_eq!(figure("steps"), 60.0);
    assert_eq!(figure("lost"), 0.0);
    assert_eq!(figure("duplicated"), 0.0);
    assert!(figure("p50_us") <= figure("p99_us"));
    assert!(figure("p99_us") <= figure("max_us"));
    d.shutdown().await.unwrap();
}
