//! `topoq-sim train --remote`: the docking experiment driven through the
//! client library against an in-process daemon (real zenoh sessions on
//! loopback, multicast off) gives exactly the numbers of the embedded run
//! when the daemon's brain starts from the same learner configuration and
//! seed; a brain that cannot is refused.

mod common;

use common::{brain_file, dock_daemon, free_port, runtime, t};
use topoq_server::learn::config::Method;
use topoq_sim::experiment::{train_policy, train_run, ExperimentConfig};
use topoq_sim::remote::Remote;

const SEED: u64 = 11;
const TRIALS: u32 = 15;
const EVAL: u32 = 3;

#[test]
fn remote_train_gives_the_embedded_numbers() {
    let cfg = ExperimentConfig::default();
    let mut lcfg = cfg.learner.clone();
    lcfg.seed = SEED;
    let dir = tempfile::tempdir().unwrap();
    let config = brain_file(dir.path(), &lcfg);
    let rt = runtime();
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let d = dock_daemon(&rt, &ep, None, &config);

    let (embedded, _) = train_run(&cfg, SEED, TRIALS, EVAL, |_, _| {}).unwrap();

    let mut remote = Remote::connect(&ep, "dock", "sim-1", &lcfg).expect("brain accepted");
    let remote_run = train_policy(&mut remote, &cfg.sim, SEED, TRIALS, EVAL, |_, _| {}).unwrap();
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
    // Everything else too, the computed temperature included.
    assert_eq!(remote_run, embedded);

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
