//! The whole service on one machine, as a user runs it: a daemon with a
//! state directory and HTTP, the docking simulator training through the
//! client library over real zenoh sessions on loopback, then curl-style
//! reads of what it learned; a daemon restarted in the middle of
//! training, which must go on exactly where it stopped; and two robots in
//! one arena sharing a daemon's brain with the embedded run's numbers.

mod common;

use common::{brain_file, dock_daemon, free_port, http, runtime, t};
use topoq_server::learn::learner::Mode;
use topoq_sim::experiment::{
    episode_seed, evaluate_policy, run_policy_episode, shared_run, shared_run_with, train_policy,
    train_run, Episode, ExperimentConfig, Layout, RunResult,
};
use topoq_sim::remote::{Remote, RemoteTeam};
use topoq_sim::{DockingEnv, Start};

/// Learning trials `range` of run `seed`, with `train_run`'s episode seeds.
fn learn(
    robot: &mut Remote,
    env: &mut DockingEnv,
    seed: u64,
    range: std::ops::Range<u32>,
) -> Vec<Episode> {
    range
        .map(|i| {
            let s = episode_seed(seed, 1, i as u64);
            run_policy_episode(robot, env, s, Start::Random, Mode::Learn)
                .unwrap()
                .0
        })
        .collect()
}

fn json(body: &[u8]) -> serde_json::Value {
    serde_json::from_slice(body).unwrap_or_else(|e| {
        panic!("not JSON ({e}): {}", String::from_utf8_lossy(body));
    })
}

#[test]
fn the_simulator_trains_through_the_daemon_and_http_shows_what_it_learned() {
    const TRIALS: u32 = 8;
    const EVAL: u32 = 2;
    let cfg = ExperimentConfig::default();
    let mut lcfg = cfg.learner.clone();
    lcfg.seed = 5;
    let dir = tempfile::tempdir().unwrap();
    let state = dir.path().join("state");
    let config = brain_file(dir.path(), &lcfg);
    let rt = runtime();
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let d = dock_daemon(&rt, &ep, Some(&state), &config);
    let addr = d.http_addr.expect("HTTP bound");

    let mut robot = Remote::connect(&ep, "dock", "sim-1", &lcfg).expect("brain accepted");
    let run = train_policy(&mut robot, &cfg.sim, lcfg.seed, TRIALS, EVAL, |_, _| {}).unwrap();
    robot.close().unwrap();
    assert_eq!(run.trials.len(), TRIALS as usize);
    let episodes = (TRIALS + 4 * EVAL) as u64;
    let info = d.registry.get("dock").unwrap().info();
    assert_eq!(info.episodes, episodes);
    let steps: u64 = run.trials.iter().map(|e| e.steps as u64).sum();
    // Every learning step learns once: the first step of an episode has no
    // transition behind it, the ending request closes the last one.
    assert_eq!(info.learner_steps, steps);

    let get = |path: &str| rt.block_on(http(addr, "GET", path, None));

    let (status, body) = get("/health");
    assert_eq!((status, json(&body)["status"].clone()), (200, "ok".into()));

    let (status, body) = get("/brains");
    assert_eq!(status, 200);
    let brains = json(&body)["brains"].as_array().unwrap().clone();
    assert_eq!(brains.len(), 1);
    assert_eq!(brains[0]["brain"], "dock");
    assert_eq!(brains[0]["episodes"], episodes);
    assert_eq!(brains[0]["learner_steps"], steps);

    let (status, body) = get("/brains/dock/maps");
    assert_eq!(status, 200);
    let maps = json(&body);
    let snap = d.registry.get("dock").unwrap().snapshot().unwrap();
    assert_eq!(maps, serde_json::to_value(&snap).unwrap());
    assert_eq!(
        maps["neurons"].as_array().unwrap().len(),
        lcfg.state_map.neurons
    );

    let (status, body) = get("/brains/dock/maps/3");
    assert_eq!(status, 200);
    let neuron = json(&body);
    assert_eq!(neuron, maps["neurons"][3]);
    // Nested by axis: steering rows of speed values.
    let q: Vec<Vec<f64>> = serde_json::from_value(neuron["q"].clone()).unwrap();
    assert_eq!(q.len(), lcfg.axes[0].cells);
    assert!(q.iter().all(|row| row.len() == lcfg.axes[1].cells));
    assert!(q.iter().flatten().all(|v| v.is_finite()));

    let (status, png) = get("/brains/dock/maps/3.png");
    assert_eq!(status, 200);
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");

    let (status, body) = get("/brains/dock/stats");
    assert_eq!(status, 200);
    let stats = json(&body);
    assert_eq!(stats["episodes"], episodes);
    assert_eq!(stats["window"], episodes);
    let docked = run.trials.iter().filter(|e| e.docked).count()
        + [&run.random, &run.a, &run.b, &run.c]
            .iter()
            .map(|e| (e.success * e.episodes as f64).round() as usize)
            .sum::<usize>();
    let rate = stats["success_rate"].as_f64().unwrap();
    assert!(
        (rate - docked as f64 / episodes as f64).abs() < 1e-12,
        "success_rate {rate} vs {docked}/{episodes} docked"
    );

    let (status, body) = get("/metrics");
    assert_eq!(status, 200);
    let text = String::from_utf8(body).unwrap();
    assert!(
        text.contains(&format!("topoq_learner_steps{{brain=\"dock\"}} {steps}\n")),
        "{text}"
    );
    assert!(
        text.contains(&format!("topoq_episodes_total {episodes}\n")),
        "{text}"
    );

    // Only `dock` is served: `/maps` (the default brain) says so.
    let (status, body) = get("/maps");
    assert_eq!(status, 404);
    assert!(String::from_utf8_lossy(&body).contains("default"));

    rt.block_on(t(d.shutdown())).unwrap();
    assert!(state.join("dock.brain.json").exists());
}

#[test]
fn a_restart_in_the_middle_of_training_goes_on_exactly_where_it_stopped() {
    const TRIALS: u32 = 12;
    const BEFORE: u32 = 5;
    const EVAL: u32 = 2;
    let cfg = ExperimentConfig::default();
    let mut lcfg = cfg.learner.clone();
    lcfg.seed = 9;
    let (uninterrupted, _) = train_run(&cfg, lcfg.seed, TRIALS, EVAL, |_, _| {}).unwrap();

    let dir = tempfile::tempdir().unwrap();
    let state = dir.path().join("state");
    let config = brain_file(dir.path(), &lcfg);
    let rt = runtime();
    let mut env = DockingEnv::new(cfg.sim.clone()).unwrap();
    let mut trials = Vec::new();

    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let d = dock_daemon(&rt, &ep, Some(&state), &config);
    let mut robot = Remote::connect(&ep, "dock", "sim-1", &lcfg).unwrap();
    trials.extend(learn(&mut robot, &mut env, lcfg.seed, 0..BEFORE));
    robot.close().unwrap();
    let before = d.registry.get("dock").unwrap().document();
    // SIGINT's path: the final checkpoint, then everything stops.
    rt.block_on(t(d.shutdown())).unwrap();

    // Another port too: nothing of the old process is reused.
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let d = dock_daemon(&rt, &ep, Some(&state), &config);
    assert_eq!(d.registry.get("dock").unwrap().document(), before);
    let err = Remote::connect(&ep, "dock", "sim-1", &lcfg)
        .err()
        .expect("a fresh-run connect refuses the trained brain")
        .to_string();
    assert!(err.contains("not fresh"), "{err}");
    let err = Remote::resume(&ep, "dock", "sim-1", &lcfg, BEFORE as u64 + 1)
        .err()
        .expect("the wrong episode count is refused")
        .to_string();
    assert!(err.contains(&format!("has {BEFORE} episodes")), "{err}");
    let mut robot = Remote::resume(&ep, "dock", "sim-1", &lcfg, BEFORE as u64).unwrap();
    trials.extend(learn(&mut robot, &mut env, lcfg.seed, BEFORE..TRIALS));
    let mut eval = |start| evaluate_policy(&mut robot, &mut env, lcfg.seed, start, EVAL).unwrap();
    let resumed = RunResult {
        seed: lcfg.seed,
        trials,
        random: eval(Start::Random),
        a: eval(Start::A),
        b: eval(Start::B),
        c: eval(Start::C),
    };
    robot.close().unwrap();
    assert_eq!(resumed, uninterrupted);
    rt.block_on(t(d.shutdown())).unwrap();
}

#[test]
fn two_robots_in_one_arena_share_a_daemon_brain_with_the_embedded_numbers() {
    const TRIALS: u32 = 8;
    let cfg = ExperimentConfig::default();
    let mut lcfg = cfg.learner.clone();
    lcfg.seed = 3;
    let embedded = shared_run(&cfg, lcfg.seed, 2, TRIALS, Layout::OneArena, || {}).unwrap();

    let dir = tempfile::tempdir().unwrap();
    let config = brain_file(dir.path(), &lcfg);
    let rt = runtime();
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let d = dock_daemon(&rt, &ep, Some(&dir.path().join("state")), &config);
    let mut team = RemoteTeam::connect(&ep, "dock", "robot", &lcfg, 2).expect("brain accepted");
    let remote = shared_run_with(
        &mut team,
        &cfg.sim,
        lcfg.seed,
        2,
        TRIALS,
        Layout::OneArena,
        || {},
    )
    .unwrap();
    // Both robots are agents of the one brain. A session just opened may
    // not know the tokens yet, so ask until both show (or time runs out).
    let agents = rt.block_on(async {
        let c = t(topoq_client::Client::connect(&ep)).await.unwrap();
        let deadline = std::time::Instant::now() + common::HANG;
        let agents = loop {
            let a = t(c.presence("dock")).await.unwrap().agents;
            if a.len() >= 2 || std::time::Instant::now() > deadline {
                break a;
            }
            tokio::time::sleep(std::time::Duration::from_millis(100)).await;
        };
        t(c.close()).await.unwrap();
        agents
    });
    team.close().unwrap();

    assert_eq!(agents, ["robot-0", "robot-1"]);
    assert_eq!(remote, embedded);
    let info = d.registry.get("dock").unwrap().info();
    assert_eq!(info.episodes, 2 * TRIALS as u64);
    rt.block_on(t(d.shutdown())).unwrap();
}
