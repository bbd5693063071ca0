//! The `topoq` binary against an in-process daemon on a free loopback port.

use std::process::Command;
use std::time::Duration;

use topoq_server::daemon::{self, Options};

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn info_step_and_maps_print_json() {
    let port = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        l.local_addr().unwrap().port()
    };
    let ep = format!("tcp/127.0.0.1:{port}");
    let d = tokio::time::timeout(
        Duration::from_secs(60),
        daemon::start(Options {
            listen: vec![ep.clone()],
            ..Options::default()
        }),
    )
    .await
    .unwrap()
    .unwrap();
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
