//! The README's main command, end to end: the real `topoq-sim` binary, a
//! short `train` run into a real folder, its files, and a learning result
//! against random actions on the same seed.

use std::path::{Path, PathBuf};
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("topoq-sim-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn train(method: &str, out: &Path) -> Vec<(u32, bool)> {
    let status = Command::new(env!("CARGO_BIN_EXE_topoq-sim"))
        .args([
            "train",
            "--trials",
            "200",
            "--seed",
            "3",
            "--eval-episodes",
            "5",
        ])
        .args(["--method", method, "--out"])
        .arg(out)
        .status()
        .expect("topoq-sim runs");
    assert!(status.success(), "{method}: {status}");
    let csv = std::fs::read_to_string(out.join("trials.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("trial,steps,return,docked,geometric_docked,explored_t")
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[1].parse().unwrap(), f[3] == "1")
        })
        .collect()
}

#[test]
fn a_short_train_run_writes_its_files_and_beats_random() {
    let nfq_dir = scratch("nfq");
    let nfq = train("nfq", &nfq_dir);
    assert_eq!(nfq.len(), 200);
    for f in ["learning_curve.png", "trajectories.png"] {
        let bytes = std::fs::read(nfq_dir.join(f)).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{f}");
    }
    // The files were moved in from a staging folder, which is gone.
    let mut listing: Vec<String> = std::fs::read_dir(&nfq_dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    listing.sort();
    assert_eq!(
        listing,
        ["learning_curve.png", "trajectories.png", "trials.csv"]
    );
    let random_dir = scratch("random");
    let random = train("random", &random_dir);
    // nf-Q explores until T has decayed (halving every 40 trials), so the
    // comparison is over trials 151-200, when it acts on what it learned.
    let rate = |t: &[(u32, bool)]| t[150..].iter().filter(|e| e.1).count() as f64 / 50.0;
    // With this seed nf-Q docks 14 of those 50 and random actions none; a
    // single lucky docking must not pass for learning.
    assert!(
        rate(&nfq) >= 0.2 && rate(&nfq) >= rate(&random) + 0.15,
        "nfq {} vs random {} in the last 50 trials",
        rate(&nfq),
        rate(&random)
    );
    let _ = std::fs::remove_dir_all(nfq_dir);
    let _ = std::fs::remove_dir_all(random_dir);
}

/// Runs `train` on a configuration file holding `json`; it must fail
/// before writing anything. Returns its stderr.
fn refused_config(name: &str, json: &str) -> String {
    let dir = scratch(name);
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("config.json");
    std::fs::write(&cfg, json).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_topoq-sim"))
        .args(["train", "--trials", "1", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(dir.join("out"))
        // The error must stay one line even where traces are asked for.
        .env("RUST_BACKTRACE", "1")
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(!dir.join("out").join("trials.csv").exists());
    let _ = std::fs::remove_dir_all(dir);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(err.starts_with("error: "), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    err
}

#[test]
fn a_bad_configuration_file_is_refused_with_its_field() {
    let err = refused_config("badcfg", r#"{"learner": {"qlearn": {"alpha": -1.0}}}"#);
    assert!(err.contains("qlearn.alpha"), "{err}");
}

#[test]
fn an_unknown_simulator_setting_is_refused_by_name() {
    let err = refused_config("unknowncfg", r#"{"sim": {"camera": {"hfov_deg": 90.0}}}"#);
    assert!(err.contains("hfov_deg"), "{err}");
}

/// A daemon's `--brain NAME=FILE` file (the learner's part alone) is the
/// likeliest wrong file: the error says where its settings go.
#[test]
fn a_learner_only_file_is_refused_with_where_it_goes() {
    let err = refused_config("learneronly", r#"{"seed": 3, "qlearn": {"alpha": 0.4}}"#);
    assert!(err.contains("unknown field"), "{err}");
    assert!(err.contains(r#"put it under a "learner" key"#), "{err}");
    // An experiment file with a typo gets no such hint.
    let err = refused_config("typo", r#"{"learner": {"seed": 3}, "simm": {}}"#);
    assert!(!err.contains("put it under"), "{err}");
}
