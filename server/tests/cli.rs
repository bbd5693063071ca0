//! The daemon's command line, through the real binary: a bad value is
//! refused with a message that says what to give instead, and the daemon
//! creates nothing (no state directory) on the way out.

use std::process::{Command, Output};

fn daemon(args: &[&str]) -> (Output, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_topoq-server"))
        .args(["--listen", "tcp/127.0.0.1:1", "--state-dir"])
        .arg(dir.path().join("state"))
        .args(args)
        .current_dir(dir.path())
        .env("RUST_BACKTRACE", "0")
        .output()
        .expect("topoq-server runs");
    (out, dir)
}

fn refused(o: &Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success(), "accepted: {err}");
    assert!(!err.contains("panicked"), "{err}");
    err
}

#[test]
fn a_host_name_for_http_is_refused_with_the_form_expected() {
    let (out, dir) = daemon(&["--http", "localhost:8080"]);
    let err = refused(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("expected an IP and a port, such as 127.0.0.1:8080"),
        "{err}"
    );
    assert!(!dir.path().join("state").exists());
}

/// A listen or connect endpoint with no port, or a protocol this build
/// lacks, is refused at once with what to give instead.
#[test]
fn an_endpoint_zenoh_cannot_use_is_refused_by_what_it_lacks() {
    for (flag, ep, want) in [
        (
            "--listen",
            "tcp/127.0.0.1",
            "the address must be a host and a port",
        ),
        (
            "--connect",
            "udp/127.0.0.1:7447",
            "protocol `udp` is not built in",
        ),
    ] {
        let (out, dir) = daemon(&["--no-http", flag, ep]);
        let err = refused(&out);
        assert!(err.contains(want), "{flag} {ep}: {err}");
        assert!(!dir.path().join("state").exists());
    }
}

/// `--no-http` with an `--http` address is a contradiction, not a daemon
/// that quietly ignores the address.
#[test]
fn http_and_no_http_together_are_refused() {
    let (out, dir) = daemon(&["--http", "127.0.0.1:8080", "--no-http"]);
    let err = refused(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("cannot be used with"), "{err}");
    assert!(!dir.path().join("state").exists());
}

#[test]
fn a_simulator_config_file_is_refused_with_its_learner_part_named() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("experiment.json");
    std::fs::write(&file, r#"{"learner": {"seed": 3}, "sim": {}}"#).unwrap();
    let brain = format!("dock={}", file.display());
    let (out, state) = daemon(&["--no-http", "--brain", &brain]);
    let err = refused(&out);
    assert!(err.contains("not a learner configuration"), "{err}");
    assert!(
        err.contains(r#"the object under its "learner" key"#),
        "{err}"
    );
    assert!(!state.path().join("state").exists());

    // A learner file with a typo gets no such hint.
    std::fs::write(&file, r#"{"seeed": 3}"#).unwrap();
    let (out, _state) = daemon(&["--no-http", "--brain", &brain]);
    let err = refused(&out);
    assert!(err.contains("seeed") && !err.contains("topoq-sim"), "{err}");

    // An array is not read field by field as a configuration.
    std::fs::write(&file, r#"["random", 7]"#).unwrap();
    let (out, state) = daemon(&["--no-http", "--brain", &brain]);
    let err = refused(&out);
    assert!(err.contains("a configuration is a JSON object"), "{err}");
    assert!(!state.path().join("state").exists());

    // `NAME=` names no file.
    let (out, _state) = daemon(&["--no-http", "--brain", "dock="]);
    let err = refused(&out);
    assert!(err.contains("`dock=` gives no configuration file"), "{err}");
}

/// A value of the wrong type is named by its key, not only by a line
/// and column, and a file too large for a configuration (the learner's or
/// zenoh's) is refused.
#[test]
fn a_bad_config_value_is_named_by_its_key() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("brain.json");
    std::fs::write(&file, r#"{"qlearn": {"gamma": "0.9"}}"#).unwrap();
    let brain = format!("dock={}", file.display());
    let (out, state) = daemon(&["--no-http", "--brain", &brain]);
    let err = refused(&out);
    assert!(
        err.contains("qlearn.gamma: invalid type: string \"0.9\", expected f64"),
        "{err}"
    );
    assert!(!state.path().join("state").exists());

    std::fs::write(&file, vec![b' '; (1 << 20) + 1]).unwrap();
    let (out, _state) = daemon(&["--no-http", "--brain", &brain]);
    let err = refused(&out);
    assert!(err.contains("too large for a configuration file"), "{err}");
    // zenoh's own file too: it would read a device without end.
    let zenoh_config = dir.path().join("zenoh.json5");
    std::fs::write(&zenoh_config, vec![b' '; (1 << 20) + 1]).unwrap();
    let (out, _state) = daemon(&[
        "--no-http",
        "--zenoh-config",
        zenoh_config.to_str().unwrap(),
    ]);
    let err = refused(&out);
    assert!(err.contains("too large for a configuration file"), "{err}");
    #[cfg(target_os = "linux")]
    {
        let (out, _state) = daemon(&["--no-http", "--zenoh-config", "/dev/zero"]);
        let err = refused(&out);
        assert!(err.contains("/dev/zero: not a regular file"), "{err}");
    }
}
