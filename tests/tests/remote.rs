//! `topoq-sim train`, `reproduce` and `teach` with `--remote`: the docking
//! experiments driven through the client library against an in-process
//! daemon (real zenoh sessions on loopback, multicast off) give exactly
//! the numbers of the embedded runs when the daemon's brains start from
//! the same learner configurations and seeds; brains that cannot are
//! refused.

mod common;

use std::path::Path;

use common::{dock_served, free_port, runtime, serving, t, DockServed};
use topoq_proto::BrainId;
use topoq_server::daemon::BrainSpec;
use topoq_server::learn::config::{LearnerConfig, Method};
use topoq_server::learn::learner::Learner;
use topoq_sim::experiment::{train_policy, train_run, ExperimentConfig, Policy};
use topoq_sim::remote::Remote;

const SEED: u64 = 11;
const TRIALS: u32 = 15;
const EVAL: u32 = 3;

#[test]
fn remote_train_gives_the_embedded_numbers() {
    let cfg = ExperimentConfig::default();
    let mut lcfg = cfg.learner.clone();
    lcfg.seed = SEED;
    let DockServed {
        rt,
        ep,
        d,
        config_dir: _config_dir,
    } = dock_served(&lcfg);

    let (embedded, _) = train_run(&cfg, SEED, TRIALS, EVAL, |_, _| {}).unwrap();

    let mut remote = Remote::connect(&ep, "dock", "sim-1", &lcfg).expect("brain accepted");
    let remote_run = train_policy(&mut remote, &cfg.sim, SEED, TRIALS, EVAL, |_, _| {}).unwrap();
    let remote_t = Policy::temperature(&remote);
    remote.close().unwrap();

    let key = |r: &topoq_sim::experiment::RunResult| {
        r.trials
            .iter()
            .map(|e| (e.steps, e.ret, e.docked))
            .collect::<Vec<_>>()
    };
    assert_eq!(
        key(&remote_run),
        key(&embedded),
        "per-trial (steps, return, docked)"
    );
    assert_eq!(
        [
            &remote_run.random,
            &remote_run.a,
            &remote_run.b,
            &remote_run.c
        ],
        [&embedded.random, &embedded.a, &embedded.b, &embedded.c],
        "greedy evaluations"
    );
    // Everything else too. The reply carries no temperature, so the trials'
    // T column is computed on this side from the schedule: it must be the
    // one the daemon's learner has reached.
    assert_eq!(remote_run, embedded);
    let doc = d.registry.get("dock").unwrap().document();
    let daemon_t = topoq_server::learn::state::from_document(&doc)
        .unwrap()
        .temperature();
    assert_eq!(remote_t, daemon_t);

    let info = d.registry.get("dock").unwrap().info();
    assert_eq!(info.episodes, (TRIALS + 4 * EVAL) as u64);

    // A trained brain, or one of another method, is refused.
    let err = Remote::connect(&ep, "dock", "sim-2", &lcfg)
        .err()
        .expect("a trained brain is refused")
        .to_string();
    assert!(err.contains("not fresh"), "{err}");
    let mut discrete = lcfg.clone();
    discrete.method = Method::Discrete;
    let err = Remote::connect(&ep, "dock", "sim-3", &discrete)
        .err()
        .expect("another method is refused")
        .to_string();
    assert!(err.contains("method"), "{err}");

    rt.block_on(t(d.shutdown())).unwrap();
}

/// One first step of an episode learns nothing (no reward yet), so it
/// leaves `learner_steps` and `episodes` at 0, but its decision drew the
/// exploration blob from the brain's random numbers: a remote run from
/// there would not give the embedded numbers, so it is refused.
#[test]
fn a_brain_that_has_decided_once_is_not_fresh() {
    let cfg = ExperimentConfig::default();
    let mut lcfg = cfg.learner.clone();
    lcfg.seed = SEED;
    let DockServed {
        rt,
        ep,
        d,
        config_dir: _config_dir,
    } = dock_served(&lcfg);

    rt.block_on(async {
        let c = common::client(&ep).await;
        let mut agent = t(c.brain("dock").unwrap().agent("poke")).await.unwrap();
        t(agent.step(&[0.0; 8], None)).await.unwrap();
        t(agent.close()).await.unwrap();
        t(c.close()).await.unwrap();
    });
    let info = d.registry.get("dock").unwrap().info();
    assert_eq!(
        (info.episodes, info.learner_steps, info.decisions),
        (0, 0, 1)
    );

    let err = Remote::connect(&ep, "dock", "sim-1", &lcfg)
        .err()
        .expect("a brain that has decided is refused")
        .to_string();
    assert!(
        err.contains("not fresh") && err.contains("1 decisions"),
        "{err}"
    );

    rt.block_on(t(d.shutdown())).unwrap();
}

/// `reproduce --remote`: every run on its own daemon brain, whose
/// configurations `--brain-configs` wrote, gives byte for byte the
/// figures and summary of the embedded `reproduce`; brains that are
/// missing or already trained are refused before any output is written.
#[test]
fn remote_reproduce_gives_the_embedded_figures() {
    use topoq_sim::commands::reproduce::{run, ReproduceArgs};

    let dir = tempfile::tempdir().unwrap();
    let args = |out: &str, remote: Option<&str>, configs: bool| ReproduceArgs {
        runs: 2,
        trials: 6,
        seed: Some(SEED),
        out: dir.path().join(out),
        config: None,
        methods: vec![Method::Nfq, Method::Random],
        eval_episodes: 2,
        jobs: Some(2),
        remote: remote.map(str::to_owned),
        brain_prefix: "repro".into(),
        brain_configs: configs.then(|| dir.path().join("brains")),
    };

    run(args("unused", None, true)).expect("brain configurations written");
    let specs = brain_specs(&dir.path().join("brains"));
    for (spec, cfg) in &specs {
        let name = spec.name.as_str();
        let (method, run) = name
            .strip_prefix("repro-")
            .and_then(|r| r.rsplit_once('-'))
            .expect("PREFIX-METHOD-I");
        assert_eq!(cfg.method.as_str(), method, "{name}");
        assert_eq!(cfg.seed, SEED + run.parse::<u64>().unwrap(), "{name}");
    }
    let specs: Vec<BrainSpec> = specs.into_iter().map(|(s, _)| s).collect();
    let names: Vec<&str> = specs.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "repro-nfq-0",
            "repro-nfq-1",
            "repro-random-0",
            "repro-random-1"
        ]
    );
    assert!(
        !dir.path().join("unused").exists(),
        "--brain-configs runs nothing"
    );

    let rt = runtime();
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let d = serving(&rt, &ep, specs, None, None);

    // Another prefix names brains the daemon does not serve.
    let mut missing = args("missing", Some(&ep), false);
    missing.brain_prefix = "other".into();
    let err = run(missing)
        .expect_err("missing brains are refused")
        .to_string();
    assert!(
        err.contains("4 of the 4 brains")
            && err.contains("other-nfq-0")
            && err.contains("--brain-configs"),
        "{err}"
    );
    assert!(!dir.path().join("missing").exists(), "nothing written");

    run(args("remote", Some(&ep), false)).expect("remote reproduce");
    run(args("embedded", None, false)).expect("embedded reproduce");
    for f in ["fig8.csv", "fig9.csv", "summary.json"] {
        let read = |out: &str| std::fs::read(dir.path().join(out).join(f)).unwrap();
        assert_eq!(read("remote"), read("embedded"), "{f}");
    }
    let info = d.registry.get("repro-nfq-1").unwrap().info();
    assert_eq!(info.episodes, 6 + 4 * 2);

    // The brains have learned now: a second remote run is refused.
    let err = run(args("again", Some(&ep), false))
        .expect_err("trained brains are refused")
        .to_string();
    assert!(err.contains("not fresh"), "{err}");
    // Every trained brain is named at once, not one a try.
    for name in ["repro-nfq-0", "repro-nfq-1"] {
        assert!(err.contains(name), "{name}: {err}");
    }
    assert!(
        err.contains("more of this run's brains are refused"),
        "{err}"
    );
    assert!(!dir.path().join("again").exists(), "nothing written");

    rt.block_on(t(d.shutdown())).unwrap();
}

/// The brains a `--brain-configs` directory describes, sorted by name,
/// with the configuration each file holds.
fn brain_specs(dir: &Path) -> Vec<(BrainSpec, LearnerConfig)> {
    let mut specs: Vec<(BrainSpec, LearnerConfig)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|entry| entry.unwrap().path())
        .filter(|path| path.extension().is_some_and(|e| e == "json"))
        .map(|path| {
            let name = path.file_stem().unwrap().to_str().unwrap().to_owned();
            let cfg = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
            let spec = BrainSpec {
                name: BrainId::new(name).unwrap(),
                config: Some(path),
            };
            (spec, cfg)
        })
        .collect();
    specs.sort_by(|a, b| a.0.name.as_str().cmp(b.0.name.as_str()));
    specs
}

/// `teach --remote`: the teacher's advice reaches each taught run's brain
/// as suggestions, put over the run's agent session just before each
/// decision, the very first included; teach.json and teach.csv are byte
/// for byte those of the embedded `teach`, which they could not be if a
/// suggestion missed its step.
#[test]
fn remote_teach_gives_the_embedded_figures() {
    use topoq_sim::commands::teach::{run, TeachArgs};

    let dir = tempfile::tempdir().unwrap();
    let args = |out: &str, remote: Option<&str>, configs: bool| TeachArgs {
        runs: 2,
        trials: 10,
        taught: 5,
        gain: 1.0,
        width_cells: 1.5,
        seed: Some(SEED),
        out: dir.path().join(out),
        config: None,
        eval_episodes: 2,
        jobs: Some(2),
        remote: remote.map(str::to_owned),
        brain_prefix: "teach".into(),
        brain_configs: configs.then(|| dir.path().join("brains")),
    };

    run(args("unused", None, true)).expect("brain configurations written");
    let specs = brain_specs(&dir.path().join("brains"));
    let names: Vec<&str> = specs.iter().map(|(s, _)| s.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "teach-taught-0",
            "teach-taught-1",
            "teach-untaught-0",
            "teach-untaught-1"
        ]
    );
    for (spec, cfg) in &specs {
        assert_eq!(cfg.method, Method::Nfq, "{}", spec.name.as_str());
        let run: u64 = spec
            .name
            .as_str()
            .rsplit_once('-')
            .unwrap()
            .1
            .parse()
            .unwrap();
        assert_eq!(cfg.seed, SEED + run, "{}", spec.name.as_str());
    }
    assert!(
        !dir.path().join("unused").exists(),
        "--brain-configs runs nothing"
    );

    let rt = runtime();
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let d = serving(
        &rt,
        &ep,
        specs.into_iter().map(|(s, _)| s).collect(),
        None,
        None,
    );

    let mut missing = args("missing", Some(&ep), false);
    missing.brain_prefix = "other".into();
    let err = run(missing)
        .expect_err("missing brains are refused")
        .to_string();
    assert!(
        err.contains("4 of the 4 brains") && err.contains("topoq-sim teach --brain-configs"),
        "{err}"
    );
    assert!(!dir.path().join("missing").exists(), "nothing written");

    run(args("remote", Some(&ep), false)).expect("remote teach");
    run(args("embedded", None, false)).expect("embedded teach");
    for f in ["teach.json", "teach.csv"] {
        let read = |out: &str| std::fs::read(dir.path().join(out).join(f)).unwrap();
        assert_eq!(read("remote"), read("embedded"), "{f}");
    }
    // The advice mattered (the arms differ), at least one suggestion per
    // taught trial went in, and none was refused.
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("remote/teach.json")).unwrap())
            .unwrap();
    assert_ne!(summary["with_teacher"], summary["without_teacher"]);
    assert_eq!(d.metrics.suggestions_rejected(), 0);
    assert!(
        d.metrics.suggestions_applied() >= 2 * 5,
        "{}",
        d.metrics.suggestions_applied()
    );

    rt.block_on(t(d.shutdown())).unwrap();
}

/// A suggestion the daemon refuses (here narrower than a thousandth of a
/// cell) would leave a remote run quietly unadvised where the embedded
/// learner refuses it too: the step after it says no suggestion shaped
/// it, and the remote policy stops there.
#[test]
fn a_refused_suggestion_stops_a_remote_run() {
    use topoq_server::learn::learner::Mode;
    use topoq_server::learn::suggestion::Suggestion;
    use topoq_sim::experiment::Policy;

    let mut lcfg = ExperimentConfig::default().learner;
    lcfg.seed = SEED;
    let DockServed {
        rt,
        ep,
        d,
        config_dir: _config_dir,
    } = dock_served(&lcfg);
    let mut remote = Remote::connect(&ep, "dock", "pupil", &lcfg).expect("brain accepted");
    let advice = |width: f64| Suggestion {
        center: vec![0.0, 1.0],
        width: vec![width; 2],
        gain: 1.0,
        ttl_steps: 1,
    };
    let x = [0.5; 8];
    remote.suggest(advice(0.1)).unwrap();
    remote
        .step(&x, None, Mode::Learn)
        .expect("an applied suggestion");
    remote.suggest(advice(1e-9)).unwrap();
    let err = remote
        .step(&x, Some(0.0), Mode::Learn)
        .expect_err("the refused suggestion is noticed")
        .to_string();
    assert!(
        err.contains("did not apply the suggestion put before step 1"),
        "{err}"
    );
    assert_eq!(d.metrics.suggestions_rejected(), 1);
    assert_eq!(d.metrics.suggestions_applied(), 1);
    drop(remote);
    rt.block_on(t(d.shutdown())).unwrap();
}
