//! The `topoq` binary against an in-process daemon on a free loopback port.

use std::process::{Command, Output, Stdio};
use std::time::Duration;

use topoq_client::ErrorCode;
use topoq_proto::BrainId;
use topoq_server::daemon::{self, BrainSpec, Daemon, Options};

#[path = "../../tests/tests/common/support.rs"]
mod support;
use support::{example_config, free_endpoint, HANG};

/// A daemon with the default brain, listening on a free loopback port, and
/// its endpoint.
async fn start_daemon() -> (Daemon, String) {
    let ep = free_endpoint();
    let d = start(Options {
        listen: vec![ep.clone()],
        ..Options::default()
    })
    .await;
    (d, ep)
}

async fn start(o: Options) -> Daemon {
    tokio::time::timeout(HANG, daemon::start(o))
        .await
        .expect("the daemon starts within 60 s")
        .unwrap()
}

/// Runs `topoq -e <ep> <args>` to its end (off the async threads).
async fn topoq(ep: &str, args: &[&str]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_topoq"));
    c.arg("-e").arg(ep).args(args);
    let run = tokio::task::spawn_blocking(move || c.output().unwrap());
    tokio::time::timeout(HANG, run).await.unwrap().unwrap()
}

/// Runs `topoq` with its stdout a pipe whose reader is closed before the
/// command has written anything (it first has to ask the daemon).
async fn topoq_closed_stdout(ep: &str, args: &[&str]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_topoq"));
    c.arg("-e").arg(ep).args(args);
    let run = tokio::task::spawn_blocking(move || {
        let mut child = c
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        child.wait_with_output().unwrap()
    });
    tokio::time::timeout(HANG, run).await.unwrap().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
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
    assert_eq!(info["serving"][0]["learner"], learners[0], "{info}");
    assert_eq!(info["serving"][0]["brains"], serde_json::json!(["default"]));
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

/// A client-mode file with no router at its endpoints fails with what to
/// check, not only zenoh's "Unable to connect".
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_client_mode_file_without_a_router_says_what_to_check() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("client.json5");
    let nobody = free_endpoint();
    std::fs::write(
        &file,
        format!(r#"{{mode: "client", connect: {{endpoints: ["{nobody}"]}}, scouting: {{multicast: {{enabled: false}}}}}}"#),
    )
    .unwrap();
    let mut c = Command::new(env!("CARGO_BIN_EXE_topoq"));
    c.arg("--zenoh-config").arg(&file).arg("info");
    let run = tokio::task::spawn_blocking(move || c.output().unwrap());
    let out = tokio::time::timeout(HANG, run).await.unwrap().unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("zenoh opened no session"), "{err}");
    assert!(
        err.contains("needs a router answering at the file's connect endpoints"),
        "{err}"
    );
}

/// A watch without --count ends, with a message and exit 1, when the
/// daemon serving its brain goes: silence alone would look like a brain
/// nobody steps.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn watch_ends_when_the_daemon_serving_its_brain_goes() {
    use std::io::BufRead;
    let (d, ep) = start_daemon().await;
    let mut watcher = Command::new(env!("CARGO_BIN_EXE_topoq"))
        .args(["-e", &ep, "watch"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Its first line says it is in its loop, past its subscriptions.
    let stdout = watcher.stdout.take().unwrap();
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stdout).lines() {
            let _ = tx.send(line);
        }
    });
    let c = topoq_client::Client::connect(&ep).await.unwrap();
    let mut agent = c.brain("default").unwrap().agent("g").await.unwrap();
    agent.step(&[0.5; 8], None).await.unwrap();
    let seen = tokio::time::timeout(HANG, async {
        loop {
            tokio::select! {
                line = rx.recv() => break line,
                _ = tokio::time::sleep(Duration::from_millis(100)) => {
                    agent.step(&[0.4; 8], Some(0.0)).await.unwrap();
                }
            }
        }
    })
    .await
    .expect("the watcher prints an event");
    assert!(seen.is_some());
    agent.close().await.unwrap();
    c.close().await.unwrap();
    d.shutdown().await.unwrap();
    let out = tokio::time::timeout(
        HANG,
        tokio::task::spawn_blocking(move || watcher.wait_with_output().unwrap()),
    )
    .await
    .expect("watch ends once the daemon has gone")
    .unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("the daemon serving brain `default` has gone"),
        "{err}"
    );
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

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn output_to_a_closed_pipe_ends_quietly() {
    let (d, ep) = start_daemon().await;
    for args in [
        &["info"][..],
        &["maps"],
        &["step", "--agent", "pipe", "--sensors", "0,0,0,0,0,0,0,0"],
        &["bench", "--steps", "4", "--episode-len", "2"],
    ] {
        let out = topoq_closed_stdout(&ep, args).await;
        let err = stderr(&out);
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
        assert!(out.status.success(), "{args:?}: {:?} {err}", out.status);
        assert_eq!(err, "", "{args:?}");
    }

    // `watch` without --count ends only when it cannot write: step until it
    // has an event to write and exits.
    let watch = {
        let ep = ep.clone();
        tokio::spawn(async move { topoq_closed_stdout(&ep, &["watch"]).await })
    };
    let c = topoq_client::Client::connect(&ep).await.unwrap();
    let mut agent = c.brain("default").unwrap().agent("w").await.unwrap();
    agent.step(&[0.5; 8], None).await.unwrap();
    let deadline = std::time::Instant::now() + HANG;
    while !watch.is_finished() && std::time::Instant::now() < deadline {
        agent.step(&[0.4; 8], Some(0.0)).await.unwrap();
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let out = tokio::time::timeout(HANG, watch).await.unwrap().unwrap();
    let err = stderr(&out);
    assert!(!err.contains("panicked"), "watch panicked: {err}");
    assert!(out.status.success(), "watch: {:?} {err}", out.status);
    agent.close().await.unwrap();
    c.close().await.unwrap();
    d.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn without_a_daemon_the_error_names_endpoint_brain_and_wait() {
    // Nothing listens there.
    let ep = free_endpoint();
    for args in [
        &["info"][..],
        &["-b", "dock", "maps"],
        &["suggest", "--center", "0,1", "--gain", "1"],
        &["watch", "--count", "1"],
    ] {
        let out = topoq(&ep, args).await;
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        let brain = if args[0] == "-b" { "dock" } else { "default" };
        let want =
            format!("error: no daemon answered for brain `{brain}` at {ep} within 2 s (nothing");
        assert!(err.starts_with(&want), "{args:?}: {err}");
        assert!(err.contains("check that topoq-server runs"), "{err}");
        assert!(err.contains(&format!("serves brain `{brain}`")), "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(!err.contains("Timeout {"), "Debug form: {err}");
        assert_eq!(out.stdout, b"");
    }
    // A step is sent three times before it gives up.
    let out = topoq(&ep, &["step", "--agent", "a", "--sensors", "0,0"]).await;
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!(
            "at {ep} within 3 attempts of 2 s each (nothing replied to topoq/v1/default/step/a)"
        )),
        "{err}"
    );
}

/// A mistyped endpoint gets the form it should have, on one line, and not
/// zenoh's message with its source file in it.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_mistyped_endpoint_is_named_with_the_expected_form() {
    for ep in ["127.0.0.1:7447", "foo", "tcp"] {
        let out = topoq(ep, &["info"]).await;
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(1), "{ep}: {err}");
        assert_eq!(
            err.trim_end(),
            format!("error: {}", topoq_proto::bad_endpoint(ep))
        );
        assert_eq!(out.stdout, b"");
    }
    // Endpoints zenoh's parser takes but that cannot work are refused at
    // once too, not reported later as "no daemon answered".
    for (ep, want) in [
        ("tcp/127.0.0.1", "the address must be a host and a port"),
        (
            "tcp/127.0.0.1:99999",
            "the address must be a host and a port",
        ),
        ("udp/127.0.0.1:7447", "protocol `udp` is not built in"),
    ] {
        let out = topoq(ep, &["info"]).await;
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(1), "{ep}: {err}");
        assert!(err.contains(want), "{ep}: {err}");
        assert!(!err.contains("no daemon answered"), "{ep}: {err}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn refusals_are_printed_as_one_error_line() {
    let (d, ep) = start_daemon().await;
    let out = topoq(&ep, &["-b", "nosuch", "info"]).await;
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(
        stderr(&out),
        "error: server refused: unknown_brain: no brain named \"nosuch\" is served here \
         (this daemon serves default)\n"
    );
    let out = topoq(&ep, &["step", "--agent", "a", "--sensors", "0,0,0"]).await;
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(
        stderr(&out),
        "error: server refused: bad_dimension: sensors has 3 values; this brain takes 8\n"
    );
    // A bad id is the command line's fault (clap: status 2), in words.
    let out = topoq(&ep, &["step", "--agent", "", "--sensors", "0"]).await;
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).starts_with("error: invalid value '' for '--agent <AGENT>': id is empty"),
        "{}",
        stderr(&out)
    );
    d.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn bad_numbers_are_refused_before_anything_is_sent() {
    let (d, ep) = start_daemon().await;
    let cases: [(&[&str], &str); 14] = [
        (
            &["step", "--agent", "a2", "--sensors", "nan,0,0,0,0,0,0,0"],
            "'nan' for '--sensors <SENSORS>': nan is not a finite number",
        ),
        (
            &["step", "--agent", "a2", "--sensors", "0,0,0,0,0,0,0,1e999"],
            "'1e999' for '--sensors <SENSORS>': 1e999 is not a finite number",
        ),
        (
            &["step", "--agent", "a2"],
            "the following required arguments were not provided:\n  --sensors <SENSORS>",
        ),
        (
            &["suggest", "--center", "0,1", "--gain", "NaN"],
            "'NaN' for '--gain <GAIN>': NaN is not a finite number",
        ),
        (
            &["suggest", "--center", "0,inf", "--gain", "1"],
            "'inf' for '--center <CENTER>': inf is not a finite number",
        ),
        (
            &[
                "suggest", "--center", "0,1", "--gain", "1", "--width", "-inf",
            ],
            "'-inf' for '--width <WIDTH>': -inf is not a finite number",
        ),
        (
            &["suggest", "--center", "0,1", "--gain", "1", "--width", "0"],
            "'0' for '--width <WIDTH>': 0 is not above 0",
        ),
        (
            &["suggest", "--center", "0,1", "--gain", "1", "--ttl", "0"],
            "'0' for '--ttl <TTL>': must be at least 1, got 0",
        ),
        (
            &["bench", "--episode-len", "0"],
            "'0' for '--episode-len <EPISODE_LEN>': must be at least 2, got 0",
        ),
        (
            &["bench", "--agents", "0"],
            "'0' for '--agents <AGENTS>': must be at least 1, got 0",
        ),
        (
            &["bench", "--agents", "100000000"],
            "'100000000' for '--agents <AGENTS>': must be at most 4096, got 100000000",
        ),
        // A negative count is a bad value, not an unknown flag.
        (
            &["watch", "--count", "-1"],
            "invalid value '-1' for '--count <COUNT>'",
        ),
        (
            &["bench", "--steps", "-5"],
            "invalid value '-5' for '--steps <STEPS>'",
        ),
        (
            &["suggest", "--center", "0,1", "--gain", "1", "--ttl", "-1"],
            "invalid value '-1' for '--ttl <TTL>'",
        ),
    ];
    for (args, want) in cases {
        let out = topoq(&ep, args).await;
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.starts_with("error: "), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
    // The daemon saw none of them.
    assert_eq!(d.metrics.errors(ErrorCode::Malformed), 0);
    assert_eq!(d.metrics.errors(ErrorCode::NonFinite), 0);
    assert_eq!(d.metrics.errors(ErrorCode::BadDimension), 0);
    assert_eq!(d.metrics.suggestions_rejected(), 0);
    assert_eq!(d.registry.get("default").unwrap().agents(), 0);

    // The library refuses them too, before sending.
    let c = topoq_client::Client::connect(&ep).await.unwrap();
    let brain = c.brain("default").unwrap();
    let mut agent = brain.agent("lib").await.unwrap();
    let mut sensors = [0.0; 8];
    sensors[3] = f64::NAN;
    let e = agent.step(&sensors, None).await.unwrap_err();
    assert!(matches!(e, topoq_client::Error::Usage(_)), "{e:?}");
    assert_eq!(
        e.to_string(),
        "not sent: sensors[3] is NaN; values must be finite"
    );
    agent.step(&[0.0; 8], None).await.unwrap();
    let e = agent
        .step(&[0.0; 8], Some(f64::INFINITY))
        .await
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "not sent: reward is inf; values must be finite"
    );
    // The episode goes on at the next seq: the refused step changed nothing.
    let r = agent.step(&[0.0; 8], Some(0.0)).await.unwrap();
    assert_eq!(r.seq, 1);
    let s = topoq_client::Suggestion {
        v: topoq_client::Version,
        source: "t".into(),
        center: vec![0.0, 1.0],
        width: topoq_client::Width::Uniform(0.1),
        gain: f64::NAN,
        ttl_steps: 1,
    };
    let e = brain.suggest(Some("lib"), &s).await.unwrap_err();
    assert_eq!(e.to_string(), "not sent: gain is NaN");
    // A bench with more agents than steps, or beyond its bound, starts none.
    for (agents, steps, want) in [
        (10, 3, "3 steps for 10 agents"),
        (4097, 10_000, "at most 4096 agents"),
    ] {
        let o = topoq_client::bench::BenchOptions {
            agents,
            steps,
            ..Default::default()
        };
        let e = topoq_client::bench::run(&brain, &o).await.unwrap_err();
        assert!(matches!(e, topoq_client::Error::Usage(_)), "{e:?}");
        assert!(e.to_string().contains(want), "{e}");
    }
    assert_eq!(d.metrics.errors(ErrorCode::Malformed), 0);
    assert_eq!(d.metrics.errors(ErrorCode::NonFinite), 0);
    agent.close().await.unwrap();
    c.close().await.unwrap();
    d.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn suggest_checks_the_brain_and_says_the_daemon_decides() {
    let (d, ep) = start_daemon().await;
    let out = topoq(&ep, &["suggest", "--center", "0,1,2", "--gain", "1"]).await;
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(
        stderr(&out),
        "error: --center has 3 value(s); brain `default` has 2 action axes (steering, speed): \
         give one value per axis\n"
    );
    assert_eq!(d.metrics.suggestions_rejected(), 0);
    let out = topoq(
        &ep,
        &["-b", "nosuch", "suggest", "--center", "0,1", "--gain", "1"],
    )
    .await;
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).starts_with("error: server refused: unknown_brain"),
        "{}",
        stderr(&out)
    );
    // Published: the daemon holds it for the agent's first step, and would
    // say a refusal only in its log and metrics; the command says that.
    let out = topoq(
        &ep,
        &[
            "suggest", "--agent", "gone", "--center", "0,1", "--gain", "1",
        ],
    )
    .await;
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("the daemon sends no reply"), "{err}");
    assert!(err.contains("topoq_suggestions_rejected_total"), "{err}");
    assert!(err.contains("holds the suggestion"), "{err}");
    // Held, not refused: the daemon counts it applied.
    tokio::time::timeout(std::time::Duration::from_secs(10), async {
        while d.metrics.suggestions_applied() < 1 {
            tokio::time::sleep(std::time::Duration::from_millis(20)).await;
        }
    })
    .await
    .expect("the held suggestion is counted as applied");
    assert_eq!(d.metrics.suggestions_rejected(), 0);
    // The help says where a suggestion for a one-shot step's agent goes.
    let help = topoq(&ep, &["suggest", "--help"]).await;
    let text = String::from_utf8(help.stdout).unwrap();
    assert!(text.contains("topoq_suggestions_rejected_total"), "{text}");
    assert!(text.contains("one-shot `topoq step --agent X`"), "{text}");
    d.shutdown().await.unwrap();
}

fn brain(name: &str) -> BrainSpec {
    BrainSpec {
        name: BrainId::new(name).unwrap(),
        config: None,
    }
}

/// Daemon A serves `default`; daemon B, connected to A, serves `beta`, and
/// its daemon-wide queryable answers `unknown_brain` for `default` beside
/// A's answer. Clients that know only B reach `default` all the same.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn an_ok_reply_wins_over_another_daemons_unknown_brain() {
    let (a, ea) = start_daemon().await;
    let eb = free_endpoint();
    let b = start(Options {
        listen: vec![eb.clone()],
        connect: vec![ea.clone()],
        brains: vec![brain("beta")],
        ..Options::default()
    })
    .await;

    // A zenoh client (routed through B) gets both replies to one query.
    let mut config = zenoh::Config::default();
    config.insert_json5("mode", "\"client\"").unwrap();
    config
        .insert_json5("connect/endpoints", &format!("[\"{eb}\"]"))
        .unwrap();
    config
        .insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    let c = topoq_client::Client::with_config(config).await.unwrap();
    // Until B has learnt the route to A's queryable, only B answers: ask
    // again until both do (bounded by HANG; a sleep only hoped).
    let kinds = support::t(async {
        loop {
            let replies = c.session().get("topoq/v1/default/info").await.unwrap();
            let mut kinds = Vec::new();
            while let Ok(r) = replies.recv_async().await {
                kinds.push(r.result().is_ok());
            }
            kinds.sort();
            if kinds.contains(&true) {
                return kinds;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await;
    assert_eq!(kinds, [false, true], "one unknown_brain, one OK");
    let before = b.metrics.errors(ErrorCode::UnknownBrain);
    assert!(before >= 1);
    assert_eq!(
        c.brain("default")
            .unwrap()
            .info()
            .await
            .unwrap()
            .brain
            .as_str(),
        "default"
    );
    assert_eq!(
        c.brain("beta")
            .unwrap()
            .info()
            .await
            .unwrap()
            .brain
            .as_str(),
        "beta"
    );
    let e = c.brain("nosuch").unwrap().info().await.unwrap_err();
    assert_eq!(e.code(), Some(ErrorCode::UnknownBrain), "{e}");
    c.close().await.unwrap();

    // The CLI, a peer that knows only B.
    let out = topoq(&eb, &["info"]).await;
    assert!(out.status.success(), "{}", stderr(&out));
    let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(info["brain"], "default");

    // The Python example: with the interpreter TOPOQ_PYTHON names (as
    // `.ci/run` sets, from a venv with eclipse-zenoh), which must then
    // import zenoh; otherwise with python3 where it has the package.
    let required = std::env::var_os("TOPOQ_PYTHON");
    let python = required.clone().unwrap_or_else(|| "python3".into());
    let imports = Command::new(&python)
        .args(["-c", "import zenoh"])
        .output()
        .is_ok_and(|o| o.status.success());
    if imports {
        let script = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/python/episode.py");
        let mut cmd = Command::new(&python);
        cmd.arg(script).arg(&eb);
        let run = tokio::task::spawn_blocking(move || cmd.output().unwrap());
        let out = tokio::time::timeout(HANG, run).await.unwrap().unwrap();
        let text = String::from_utf8_lossy(&out.stdout).into_owned();
        assert!(out.status.success(), "{text}{}", stderr(&out));
        assert!(text.starts_with("brain default: method nfq"), "{text}");
        assert!(text.contains("seq 10: done"), "{text}");
    } else {
        assert!(
            required.is_none(),
            "TOPOQ_PYTHON={python:?} cannot import zenoh"
        );
        eprintln!("skipped the Python example: python3 cannot import zenoh (TOPOQ_PYTHON unset)");
    }
    b.shutdown().await.unwrap();
    a.shutdown().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn zenoh_config_reaches_a_tls_daemon() {
    let dir = tempfile::tempdir().unwrap();
    let ep = free_endpoint().replace("tcp/", "tls/");
    let d = start(Options {
        listen: vec![ep.clone()],
        zenoh_config: Some(example_config("tls.json5", dir.path())),
        ..Options::default()
    })
    .await;
    let robot = example_config("robot-tls.json5", dir.path());
    let robot = robot.to_str().unwrap();

    // The robot's file trusts the example CA; -e points it at this port.
    let out = topoq(&ep, &["--zenoh-config", robot, "info"]).await;
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(info["brain"], "default");

    // Without it the daemon's certificate is not trusted: no answer.
    let out = topoq(&ep, &["info"]).await;
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.starts_with("error: ") && err.contains(&ep), "{err}");

    // A file that is not there is a one-line error naming it.
    let out = topoq(&ep, &["--zenoh-config", "/nonexistent/robot.json5", "info"]).await;
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent/robot.json5"), "{err}");

    // A device is refused before zenoh would read it without end.
    #[cfg(target_os = "linux")]
    {
        let out = topoq(&ep, &["--zenoh-config", "/dev/zero", "info"]).await;
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("/dev/zero: not a regular file"), "{err}");
    }
    d.shutdown().await.unwrap();
}
