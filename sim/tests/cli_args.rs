//! The commands' arguments, through the real `topoq-sim` binary: bad ones
//! are refused with a message that says what to do, before anything is
//! written; the flags and the configuration file combine as the help says;
//! the printed labels follow the numbers asked for.

use std::path::PathBuf;
use std::process::{Command, Output};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("topoq-sim-args-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Runs `topoq-sim` with `args` (and `--out out` when given).
fn topoq_sim(args: &[&str], out: Option<&PathBuf>) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_topoq-sim"));
    cmd.args(args).env("RUST_BACKTRACE", "0");
    if let Some(out) = out {
        cmd.arg("--out").arg(out);
    }
    cmd.output().expect("topoq-sim runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The command failed cleanly (an error, not a panic); its stderr.
fn refused(o: &Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success(), "accepted; stdout: {}", stdout(o));
    assert!(!err.contains("panicked"), "{err}");
    err
}

fn succeeded(o: &Output) -> String {
    assert!(
        o.status.success(),
        "{}: {}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    stdout(o)
}

#[test]
fn reproduce_refuses_a_method_given_twice() {
    let out = scratch("twice");
    let o = topoq_sim(
        &[
            "reproduce",
            "--runs",
            "1",
            "--trials",
            "30",
            "--methods",
            "nfq,nfq",
        ],
        Some(&out),
    );
    let err = refused(&o);
    assert!(err.contains("--methods lists nfq twice"), "{err}");
    assert!(!out.exists(), "nothing is written");
}

/// No worker threads at all is not a way to run: refused, not quietly one.
#[test]
fn zero_jobs_are_refused() {
    for cmd in ["reproduce", "teach", "share"] {
        let out = scratch(&format!("jobs0-{cmd}"));
        let o = topoq_sim(&[cmd, "--trials", "1", "--jobs", "0"], Some(&out));
        let err = refused(&o);
        assert!(err.contains("'0' for '--jobs"), "{cmd}: {err}");
        assert!(err.contains("at least 1 worker"), "{cmd}: {err}");
        assert!(!err.contains("18446744073709551615"), "{cmd}: {err}");
        assert!(!out.exists(), "nothing is written");
    }
}

#[test]
fn render_refuses_a_scale_outside_1_to_16() {
    let dir = scratch("scale");
    std::fs::create_dir_all(&dir).unwrap();
    let png = dir.join("c.png");
    for scale in ["0", "17", "1000"] {
        let o = topoq_sim(&["render", "--scale", scale], Some(&png));
        let err = refused(&o);
        assert!(err.contains("1..=16"), "--scale {scale}: {err}");
        assert!(!png.exists(), "--scale {scale} wrote the picture");
    }
    let text = succeeded(&topoq_sim(
        &["render", "--scale", "16", "--start", "RANDOM"],
        Some(&png),
    ));
    assert!(png.exists());
    // The start as the flags spell it, whatever case was typed.
    let v: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    assert_eq!(v["start"], "random", "{text}");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn the_camera_picture_refuses_a_scale_outside_1_to_16() {
    let dir = scratch("libscale");
    std::fs::create_dir_all(&dir).unwrap();
    let png = dir.join("c.png");
    let mut env = topoq_sim::DockingEnv::new(topoq_sim::SimConfig::default()).unwrap();
    env.reset(0, topoq_sim::Start::A).unwrap();
    for scale in [0, 17] {
        let err = topoq_sim::plot::save_camera_png(env.render(), None, scale, &png).unwrap_err();
        assert!(err.to_string().contains("1 to 16"), "{err}");
    }
    assert!(!png.exists());
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn render_names_the_file_it_cannot_write_and_the_os_error() {
    let o = topoq_sim(&["render"], Some(&PathBuf::from("/nonexistent/dir/c.png")));
    let err = refused(&o);
    assert!(err.contains("cannot write /nonexistent/dir/c.png"), "{err}");
    assert!(err.contains("No such file or directory"), "{err}");

    // A folder where the picture should go: the OS's words, with the path.
    let dir = scratch("isdir").with_extension("png");
    std::fs::create_dir_all(&dir).unwrap();
    let err = refused(&topoq_sim(&["render"], Some(&dir)));
    assert!(
        err.contains(&format!("cannot write {}: ", dir.display())),
        "{err}"
    );
    assert!(err.contains("Is a directory"), "{err}");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn the_pictures_name_the_file_they_cannot_write() {
    let path = PathBuf::from("/nonexistent/dir/top.png");
    let cfg = topoq_sim::SimConfig::default();
    let err = topoq_sim::plot::save_top_view_png(&cfg, &[], 8, &path).unwrap_err();
    let err = err.to_string();
    assert!(
        err.starts_with("cannot write /nonexistent/dir/top.png: "),
        "{err}"
    );
    assert!(err.contains("No such file or directory"), "{err}");
}

#[test]
fn render_checks_every_argument_before_writing() {
    let dir = scratch("render-first");
    std::fs::create_dir_all(&dir).unwrap();
    let png = dir.join("camera.png");
    let top = dir.join("top.png");
    let top = top.to_str().unwrap();
    let err = refused(&topoq_sim(
        &["render", "--controller", "bogus", "--top-view", top],
        Some(&png),
    ));
    assert!(err.contains("bogus"), "{err}");
    assert!(!png.exists(), "camera.png written before the refusal");

    let err = refused(&topoq_sim(
        &["render", "--top-view", "/nonexistent/top.png"],
        Some(&png),
    ));
    assert!(err.contains("cannot write /nonexistent/top.png"), "{err}");
    assert!(!png.exists(), "camera.png written before the refusal");
    let _ = std::fs::remove_dir_all(dir);
}

/// An `--out` folder that exists but takes no files is refused before
/// the run (creating it succeeds whatever its permissions, so this used to
/// be found only when the results were written). /proc/self takes no new
/// files even for root, which the tests may run as.
#[cfg(target_os = "linux")]
#[test]
fn an_out_folder_that_takes_no_files_is_refused_before_the_run() {
    let out = PathBuf::from("/proc/self");
    for args in [
        &["train", "--trials", "100000"][..],
        &["reproduce", "--runs", "1", "--trials", "100000"][..],
        &["teach", "--runs", "1", "--trials", "100000"][..],
        &["share", "--runs", "1", "--trials", "100000"][..],
    ] {
        let err = refused(&topoq_sim(args, Some(&out)));
        assert!(
            err.contains("cannot write into /proc/self"),
            "{args:?}: {err}"
        );
    }
}

/// A picture name that is not a PNG's, or the same file for both
/// pictures, is refused before anything is written; before, the first
/// left an empty file behind (the encoder fails only after the drawing)
/// and the second overwrote the camera picture.
#[test]
fn render_refuses_names_that_are_not_pngs_and_one_file_for_both() {
    let dir = scratch("render-names");
    std::fs::create_dir_all(&dir).unwrap();
    for (out, top) in [("camera", None), ("cam.bmp", None), ("c.png", Some("top"))] {
        let out = dir.join(out);
        let mut args = vec!["render".to_string()];
        if let Some(top) = top {
            args.extend(["--top-view".into(), dir.join(top).display().to_string()]);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let err = refused(&topoq_sim(&args, Some(&out)));
        assert!(err.contains("give a name ending in .png"), "{err}");
        assert_eq!(
            std::fs::read_dir(&dir).unwrap().count(),
            0,
            "{out:?}: a file was left"
        );
    }
    let same = dir.join("c.png");
    let same = same.to_str().unwrap();
    let err = refused(&topoq_sim(
        &["render", "--top-view", same],
        Some(&same.into()),
    ));
    assert!(err.contains("would replace the camera picture"), "{err}");
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
    // The same file spelt another way is refused too.
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    let other = format!("{}/sub/../c.png", dir.display());
    let err = refused(&topoq_sim(
        &["render", "--top-view", &other],
        Some(&same.into()),
    ));
    assert!(err.contains("would replace the camera picture"), "{err}");
    std::fs::remove_dir(dir.join("sub")).unwrap();
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
    // Upper-case extensions are PNGs too.
    succeeded(&topoq_sim(&["render"], Some(&dir.join("C.PNG"))));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn train_takes_method_and_seed_from_the_config_file_unless_the_flags_say() {
    let dir = scratch("train-config");
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("f.json");
    std::fs::write(&cfg, r#"{"learner":{"method":"discrete","seed":5}}"#).unwrap();
    let cfg = cfg.to_str().unwrap();
    let out = dir.join("out");
    let short = ["train", "--trials", "2", "--eval-episodes", "1"];
    let with = |extra: &[&str]| {
        let args: Vec<&str> = short.iter().chain(extra).copied().collect();
        succeeded(&topoq_sim(&args, Some(&out)))
    };
    assert!(with(&["--config", cfg]).contains("method discrete, seed 5, 2 trials"));
    let flags = with(&["--config", cfg, "--method", "random", "--seed", "2"]);
    assert!(flags.contains("method random, seed 2, 2 trials"), "{flags}");
    let plain = with(&[]);
    assert!(plain.contains("method nfq, seed 0, 2 trials"), "{plain}");
    // The summary's learning row counts the trials there were.
    assert!(plain.contains("| last 2 trials (learn)"), "{plain}");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn train_and_teach_refuse_zero_trials_and_zero_evaluation_episodes() {
    let out = scratch("zeros");
    for (args, message) in [
        (
            &["train", "--trials", "0"][..],
            "--trials must be at least 1",
        ),
        (
            &["train", "--eval-episodes", "0"][..],
            "--eval-episodes must be at least 1",
        ),
        (
            &["teach", "--eval-episodes", "0"][..],
            "--eval-episodes must be at least 1",
        ),
    ] {
        let err = refused(&topoq_sim(args, Some(&out)));
        assert!(err.contains(message), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} created the output folder");
    }
}

/// Counts far beyond any run allocate their records by the gigabyte: they
/// are refused by name, before anything starts.
#[test]
fn counts_beyond_their_bounds_are_refused() {
    let out = scratch("huge-counts");
    for (args, message) in [
        (
            &["train", "--trials", "4000000000"][..],
            "--trials must be at least 1 and at most 100000, got 4000000000",
        ),
        (
            &["reproduce", "--runs", "100000"][..],
            "--runs must be at least 1 and at most 100, got 100000",
        ),
        (
            &["teach", "--eval-episodes", "4000000000"][..],
            "--eval-episodes must be at least 1 and at most 100000",
        ),
        (
            &["share", "--trials", "200000"][..],
            "--trials must be at least 1 and at most 100000",
        ),
        (
            &[
                "share", "--robots", "64", "--runs", "100", "--trials", "100000",
            ][..],
            "--runs x (--robots + 1) x --trials is 650000000 episodes, more than the 30000000",
        ),
        (
            // A flag that would do nothing is refused, not ignored.
            &["render", "--controller", "straight"][..],
            "--top-view",
        ),
        (
            &["teach", "--gain", "1e12"][..],
            "--gain must be a positive number at most 1e9",
        ),
        (
            // Written as people write it, not as 301 digits.
            &["teach", "--gain", "1e300"][..],
            "at most 1e9 (a teacher excites), got 1e300",
        ),
        (
            &["teach", "--width-cells", "0.0001"][..],
            "--width-cells must be at least 0.001 and at most 1e6",
        ),
    ] {
        let err = refused(&topoq_sim(args, Some(&out)));
        assert!(err.contains(message), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} created the output folder");
    }
}

/// Flags each within their bounds that the configuration makes too large
/// together are refused naming the flag, before anything is written.
#[test]
fn flags_too_large_for_the_configuration_are_refused_by_name() {
    let dir = scratch("flag-and-config");
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("out");
    let wide = dir.join("wide.json");
    std::fs::write(
        &wide,
        r#"{"learner":{"axes":[
            {"name":"steering","unit":"rad","min":-1e9,"max":1e9,"cells":21},
            {"name":"speed","unit":"cm/step","min":0,"max":6,"cells":21,"limit":[0,4]}]}}"#,
    )
    .unwrap();
    let err = refused(&topoq_sim(
        &[
            "teach",
            "--runs",
            "1",
            "--trials",
            "4",
            "--taught",
            "2",
            "--width-cells",
            "1e6",
            "--config",
            wide.to_str().unwrap(),
        ],
        Some(&out),
    ));
    assert!(
        err.contains("--width-cells 1e6 is 1e14 rad on the steering axis"),
        "{err}"
    );
    assert!(!out.exists(), "teach created the output folder");
    let big = dir.join("big.json");
    std::fs::write(
        &big,
        r#"{"sim":{"camera":{"width_px":1024,"height_px":1024}}}"#,
    )
    .unwrap();
    let picture = dir.join("camera.png");
    let err = refused(&topoq_sim(
        &["render", "--scale", "8", "--config", big.to_str().unwrap()],
        Some(&picture),
    ));
    assert!(err.contains("scale 8 makes a 8192 x 8320 picture"), "{err}");
    assert!(err.contains("use a smaller --scale"), "{err}");
    assert!(!picture.exists(), "render left a file");
    let _ = std::fs::remove_dir_all(dir);
}

/// A configuration the simulator cannot run (a start it cannot draw, an
/// episode it cannot hold, a learner that does not take its sensors, a
/// reward the learner refuses, an arena too big to picture) is refused
/// naming the key, before any trial runs or any folder is made.
#[test]
fn configurations_the_simulator_cannot_run_are_refused_by_key() {
    let dir = scratch("bad-configs");
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("out");
    for (i, (config, message)) in [
        (
            r#"{"sim":{"starts":{"perturb_position":1e308}}}"#,
            "starts.perturb_position",
        ),
        (
            r#"{"sim":{"starts":{"perturb_heading":1e308}}}"#,
            "starts.perturb_heading",
        ),
        (
            r#"{"sim":{"vision":{"black_sigma_x":1e-5}}}"#,
            "vision.black_sigma_x",
        ),
        (
            r#"{"sim":{"episode":{"max_steps":4000000000}}}"#,
            "episode.max_steps",
        ),
        (
            r#"{"sim":{"reward":{"reward_docked":2e9}}}"#,
            "reward.reward_docked",
        ),
        (r#"{"sim":{"arena":{"width":3000}}}"#, "arena.width"),
        (r#"{"learner":{"sensor_dim":4}}"#, "learner.sensor_dim"),
        (
            r#"{"learner":{"axes":[{"name":"steering","unit":"rad","min":-1,"max":1,"cells":21}]}}"#,
            "learner.axes",
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let file = dir.join(format!("c{i}.json"));
        std::fs::write(&file, config).unwrap();
        for command in ["train", "render"] {
            let err = refused(&topoq_sim(
                &[command, "--config", file.to_str().unwrap()],
                Some(&out),
            ));
            assert!(err.contains(message), "{command} {config}: {err}");
            assert!(!out.exists(), "{command} {config} created the output");
        }
    }
    let _ = std::fs::remove_dir_all(dir);
}

/// A value of the wrong type or shape deep in a configuration is named by
/// its path, which a one-line file's "line 1 column 34" does not give.
#[test]
fn a_mistyped_config_value_is_named_by_its_path() {
    let out = scratch("mistyped-config");
    let dir = scratch("mistyped-config-file");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("c.json");
    // An axis's key, and keys in the sections laid over their defaults
    // (the field, the state map), each named by its whole path.
    for (doc, key) in [
        (
            r#"{"learner": {"axes": [{"name": "a", "unit": "u", "min": 0, "max": 1, "cells": "21"}]}}"#,
            "learner.axes[0].cells: invalid type: string \"21\"",
        ),
        (
            r#"{"learner": {"field": {"beta": "x"}}}"#,
            "learner.field.beta: invalid type",
        ),
        (
            r#"{"learner": {"state_map": {"neurnos": 3}}}"#,
            "learner.state_map.neurnos: unknown field",
        ),
        // A pair given three numbers (serde_json alone: "trailing characters").
        (
            r#"{"sim": {"starts": {"a": [20, 0.3, 1]}}}"#,
            "sim.starts.a: invalid length 3, expected 2 numbers",
        ),
        (
            r#"{"learner": {"axes": [{"name": "a", "unit": "u", "min": 0, "max": 1, "cells": 21, "limit": [0, 1, 1]}]}}"#,
            "learner.axes[0].limit: invalid length 3, expected 2 numbers",
        ),
    ] {
        std::fs::write(&file, doc).unwrap();
        let err = refused(&topoq_sim(
            &["train", "--trials", "1", "--config", file.to_str().unwrap()],
            Some(&out),
        ));
        assert!(err.contains(key), "{err}");
        assert!(!out.exists());
    }
    let _ = std::fs::remove_dir_all(dir);
}

/// A configuration that never ends (a device, a log given by mistake)
/// is refused at its cap instead of read until memory runs out.
#[cfg(target_os = "linux")]
#[test]
fn an_endless_config_file_is_refused_at_its_cap() {
    let out = scratch("endless-config");
    let err = refused(&topoq_sim(
        &["train", "--trials", "1", "--config", "/dev/zero"],
        Some(&out),
    ));
    assert!(
        err.contains("/dev/zero: more than 1 MiB, too large for a configuration file"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn teach_refuses_taught_trials_that_leave_none_after_and_labels_the_rest() {
    let out = scratch("teach-labels");
    let err = refused(&topoq_sim(
        &["teach", "--trials", "50", "--taught", "50"],
        Some(&out),
    ));
    assert!(
        err.contains("--taught 50 leaves no trials after the teacher"),
        "{err}"
    );
    assert!(!out.exists());

    let text = succeeded(&topoq_sim(
        &[
            "teach",
            "--runs",
            "1",
            "--trials",
            "40",
            "--taught",
            "30",
            "--eval-episodes",
            "1",
        ],
        Some(&out),
    ));
    assert!(text.contains("success while taught (1-30)"), "{text}");
    assert!(text.contains("success, trials 31-40"), "{text}");
    assert!(!text.contains("100 trials after"), "{text}");
    assert!(!text.contains("NaN"), "{text}");
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn reproduce_claims_follow_the_methods_and_the_trials() {
    let out = scratch("claims");
    let short = ["reproduce", "--runs", "1", "--eval-episodes", "1"];
    let with = |extra: &[&str]| {
        let args: Vec<&str> = short.iter().chain(extra).copied().collect();
        succeeded(&topoq_sim(&args, Some(&out)))
    };
    let alone = with(&["--trials", "3", "--methods", "nfq"]);
    assert!(!alone.contains("| the paper's claim |"), "{alone}");
    assert!(
        alone.contains("The paper's claims compare nfq with discrete"),
        "{alone}"
    );

    let pair = with(&["--trials", "30", "--methods", "nfq,discrete"]);
    assert!(pair.contains("| the paper's claim |"), "{pair}");
    assert!(
        pair.contains("docking is learned within 30 trials"),
        "{pair}"
    );
    assert!(pair.contains("mean steps, trials 1-30"), "{pair}");
    assert!(!pair.contains("500"), "{pair}");
    assert!(!pair.contains("1-100"), "{pair}");
    let _ = std::fs::remove_dir_all(out);
}

#[test]
fn share_refuses_more_robots_than_one_arena_has_room_for() {
    let out = scratch("share-room");
    let err = refused(&topoq_sim(&["share", "--robots", "3"], Some(&out)));
    assert!(
        err.contains("3 robots do not fit in one arena")
            && err.contains("has room for 2")
            && err.contains("--arena separate"),
        "{err}"
    );
    assert!(!out.exists(), "nothing is written");
    let err = refused(&topoq_sim(&["share", "--robots", "65"], Some(&out)));
    assert!(err.contains("--robots must be at most 64"), "{err}");
}

/// A configuration in which no robot finds a start is not a matter of
/// room: the refusal says why the draws failed instead of suggesting
/// separate arenas, which would fail the same way.
#[test]
fn share_names_the_view_when_not_even_one_robot_finds_a_start() {
    let out = scratch("share-no-start");
    let dir = scratch("share-no-start-cfg");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("dark.json");
    std::fs::write(&file, r#"{"sim":{"reward":{"theta_b2":1.0}}}"#).unwrap();
    let err = refused(&topoq_sim(
        &["share", "--trials", "3", "--config", file.to_str().unwrap()],
        Some(&out),
    ));
    assert!(err.contains("not even one robot finds a start"), "{err}");
    assert!(err.contains("reward.theta_b2 = 1"), "{err}");
    assert!(!err.contains("--arena separate"), "{err}");
    assert!(!out.exists(), "nothing is written");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn share_in_separate_arenas_writes_its_results_and_pictures_the_robots_that_fit() {
    let out = scratch("share-separate");
    let text = succeeded(&topoq_sim(
        &[
            "share", "--robots", "5", "--arena", "separate", "--runs", "1", "--trials", "5",
        ],
        Some(&out),
    ));
    for f in ["share.json", "share.csv", "share.png"] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    // Two robots fit in the default arena, five do not: the picture says
    // how many it shows.
    assert!(
        text.contains("share_arena.png shows 2 of the 5 robots"),
        "{text}"
    );
    assert!(out.join("share_arena.png").exists());
    // The per-100 block of a 5-trial run is trials 1-5.
    assert!(text.contains("| 1-5 |"), "{text}");
    let _ = std::fs::remove_dir_all(out);
}

/// `--brain-configs` writes one learner configuration per run and method,
/// named as `--remote` will look for them, and prints the daemon command
/// that serves them; a prefix that makes no valid brain name is refused
/// before anything is written.
#[test]
fn reproduce_brain_configs_name_every_run() {
    let dir = scratch("brain-configs");
    let o = topoq_sim(
        &[
            "reproduce",
            "--runs",
            "2",
            "--seed",
            "40",
            "--methods",
            "nfq,discrete",
            "--brain-configs",
            dir.to_str().unwrap(),
        ],
        None,
    );
    let text = succeeded(&o);
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "repro-discrete-0.json",
            "repro-discrete-1.json",
            "repro-nfq-0.json",
            "repro-nfq-1.json"
        ]
    );
    let cfg: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("repro-discrete-1.json")).unwrap()).unwrap();
    assert_eq!(cfg["method"], "discrete");
    assert_eq!(cfg["seed"], 41);
    for name in &names {
        let brain = name.trim_end_matches(".json");
        let flag = format!("--brain {brain}={}", dir.join(name).display());
        assert!(text.contains(&flag), "{flag} missing from:\n{text}");
    }
    assert!(
        text.contains(&format!("--state-dir {}", dir.join("state").display())),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&dir);

    // A '/' makes no brain name; an empty prefix or a '-' would make the
    // printed command read a name as a flag.
    for (prefix, says) in [
        ("a/b", "'/'"),
        ("", "letter or a digit"),
        ("-x", "letter or a digit"),
    ] {
        let bad = scratch("bad-prefix");
        let flag = format!("--brain-prefix={prefix}");
        let o = topoq_sim(
            &["reproduce", &flag, "--brain-configs", bad.to_str().unwrap()],
            None,
        );
        let err = refused(&o);
        assert!(
            err.contains("--brain-prefix") && err.contains(says),
            "{prefix:?}: {err}"
        );
        assert!(!bad.exists(), "{prefix:?}: nothing written");
    }

    // A directory with a space is quoted in the printed command.
    let spaced = scratch("brain configs");
    let o = topoq_sim(
        &[
            "reproduce",
            "--runs",
            "1",
            "--methods",
            "random",
            "--brain-configs",
            spaced.to_str().unwrap(),
        ],
        None,
    );
    let text = succeeded(&o);
    let file = spaced.join("repro-random-0.json");
    assert!(file.exists());
    assert!(
        text.contains(&format!("--brain repro-random-0='{}'", file.display())),
        "{text}"
    );
    let _ = std::fs::remove_dir_all(&spaced);
}

/// Learner axes that no longer match the robot's limits (one side of the
/// file changed alone) are run, with a note naming both; matching ones
/// get no note.
#[test]
fn axes_that_differ_from_the_robot_are_noted() {
    let dir = scratch("axes-note");
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("wide.json");
    std::fs::write(&config, r#"{"sim":{"robot":{"phi_max":0.8}}}"#).unwrap();
    let out = dir.join("out");
    let c = config.to_str().unwrap();
    let o = topoq_sim(
        &[
            "train",
            "--trials",
            "1",
            "--eval-episodes",
            "1",
            "--config",
            c,
        ],
        Some(&out),
    );
    succeeded(&o);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("learner.axes[0] (steering)"), "{err}");
    assert!(err.contains("[-0.8000, 0.8000]"), "{err}");
    assert!(!err.contains("learner.axes[1]"), "{err}");
    let o = topoq_sim(
        &["train", "--trials", "1", "--eval-episodes", "1"],
        Some(&out),
    );
    succeeded(&o);
    assert!(!String::from_utf8_lossy(&o.stderr).contains("note: learner.axes"));
    // render runs no learner: the same file gets no note there.
    let o = topoq_sim(&["render", "--config", c], Some(&dir.join("camera.png")));
    succeeded(&o);
    assert!(!String::from_utf8_lossy(&o.stderr).contains("note: learner.axes"));
    let _ = std::fs::remove_dir_all(dir);
}

/// summary.json has no key for its evaluation count, and SPEC.md asks for
/// at least 50 episodes per rate: fewer are allowed (for quick looks) but
/// said on stderr.
#[test]
fn reproduce_says_when_its_rates_come_from_fewer_than_50_episodes() {
    let out = scratch("fewer-eval");
    let run = |eval: &str| {
        let o = topoq_sim(
            &[
                "reproduce",
                "--runs",
                "1",
                "--trials",
                "2",
                "--methods",
                "random",
                "--eval-episodes",
                eval,
            ],
            Some(&out),
        );
        succeeded(&o);
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let err = run("3");
    assert!(
        err.contains("from 3 greedy episodes per start and run, fewer than the 50"),
        "{err}"
    );
    assert!(!run("50").contains("fewer than"));
    assert!(out.join("summary.json").exists());
    // Writing brain configurations evaluates nothing: no note.
    let o = topoq_sim(
        &[
            "reproduce",
            "--runs",
            "1",
            "--eval-episodes",
            "3",
            "--brain-configs",
            out.join("brains").to_str().unwrap(),
        ],
        None,
    );
    succeeded(&o);
    assert!(!String::from_utf8_lossy(&o.stderr).contains("fewer than"));
    let _ = std::fs::remove_dir_all(out);
}

/// `share --remote` runs one team on the daemon's brain: a --runs or
/// --jobs given with it would be ignored, so it is refused.
#[test]
fn share_remote_refuses_runs_and_jobs() {
    for flag in [["--runs", "3"], ["--jobs", "2"]] {
        let mut args = vec!["share", "--remote", "tcp/127.0.0.1:9"];
        args.extend(flag);
        let err = refused(&topoq_sim(&args, None));
        assert!(
            err.contains("cannot be used with") && err.contains(flag[0]),
            "{err}"
        );
    }
}
