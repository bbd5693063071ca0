//! `topoq-sim share`: several robots learning at once on one brain. By
//! default they are in one arena, each with its own station: they see and
//! bump into each other and each other's stations (`--arena separate` gives
//! each its own copy instead). Each has its own episode state, and every
//! step of every robot trains the shared maps. Compared, per robot trial, with one robot alone on the same
//! seeds: how much sooner each robot learns.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use serde::Serialize;

use crate::arena::SharedArena;
use crate::experiment::{
    shared_greedy_room, shared_greedy_round, shared_run_learner, Episode, Layout,
};
use crate::report::{arms_chart, mean_episode_curves, trials_to_reach, write_file, Curves};

/// Most robots of one team: each is a simulator of its own, so a typo
/// like 10000 would only exhaust the memory.
pub const MAX_ROBOTS: usize = 64;

#[derive(Args, Debug)]
pub struct ShareArgs {
    /// Robots sharing the brain, 2 to 64 (compared with one robot alone).
    /// In one arena only as many as it has room for: 2 in the default
    /// 60 x 30 cm arena; a larger sim.arena in --config takes more, and
    /// the command says how many fit before it starts.
    #[arg(long, default_value_t = 2)]
    pub robots: usize,
    /// Runs per arm, at least 1 (not with --remote, which runs one team
    /// on the daemon's brain).
    #[arg(long, default_value_t = 7, conflicts_with = "remote")]
    pub runs: u32,
    /// Trials per robot, at least 1.
    #[arg(long, default_value_t = 300)]
    pub trials: u32,
    /// Run i uses seed S + i [default: the config file's learner.seed,
    /// else 0].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Folder for the outputs (created if missing).
    #[arg(long, default_value = "results")]
    pub out: PathBuf,
    /// Experiment configuration (JSON: `{"learner": {...}, "sim": {...}}`);
    /// its learner.method is the brain's (nf-Q by default), its
    /// learner.seed is S unless --seed is given.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Worker threads (default: the number of cores; not with --remote,
    /// whose robots step in turn).
    #[arg(long, value_parser = super::jobs_parser, conflicts_with = "remote")]
    pub jobs: Option<usize>,
    /// `one`: the robots share one arena; `separate`: each has its own copy.
    #[arg(long, value_enum, default_value_t = ArenaArg::One)]
    pub arena: ArenaArg,
    #[command(flatten)]
    pub daemon: super::DaemonArgs,
}

/// Where the sharing robots live.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ArenaArg {
    One,
    Separate,
}

impl From<ArenaArg> for Layout {
    fn from(a: ArenaArg) -> Self {
        match a {
            ArenaArg::One => Layout::OneArena,
            ArenaArg::Separate => Layout::Separate,
        }
    }
}

/// Success levels whose per-robot trial counts are compared.
const LEVELS: [f64; 3] = [0.2, 0.3, 0.4];

/// One arm in `share.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Team {
    pub robots: usize,
    /// Per level, the robot trial at which the mean success moving average
    /// (over robots and runs) first reaches it.
    pub trials_to_level: Vec<(f64, Option<usize>)>,
    /// Mean success over each block of 100 robot trials.
    pub success_per_100: Vec<f64>,
}

/// `share.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ShareSummary {
    /// Whether the sharing robots were in one arena or in separate copies.
    pub arena: ArenaArg,
    pub runs: usize,
    pub trials_per_robot: usize,
    pub alone: Team,
    pub shared: Team,
    /// Per level: robot trials alone / robot trials shared.
    pub speed_up: Vec<(f64, Option<f64>)>,
}

fn label(robots: usize) -> String {
    if robots == 1 {
        "1 robot".into()
    } else {
        format!("{robots} robots")
    }
}

fn team(robots: usize, c: &Curves) -> Team {
    Team {
        robots,
        trials_to_level: LEVELS
            .iter()
            .map(|l| (*l, trials_to_reach(&c.success, *l)))
            .collect(),
        success_per_100: c
            .success
            .chunks(100)
            .map(|b| b.iter().sum::<f64>() / b.len() as f64)
            .collect(),
    }
}

/// Refuses a team that one arena has no room for, saying how many fit.
fn check_room(sim: &crate::SimConfig, robots: usize) -> anyhow::Result<()> {
    let room = SharedArena::room(sim, robots)?;
    if room >= robots {
        return Ok(());
    }
    if room == 0 {
        // Not the team's size but the configuration: no arena layout
        // helps, so the advice below would send the user round in a circle.
        let alone = crate::DockingEnv::new(sim.clone())?.reset(0, crate::Start::Random);
        anyhow::bail!(
            "not even one robot finds a start in this configuration{}",
            match alone {
                Err(e) => format!(": {e}"),
                Ok(_) =>
                    " in every arena layout tried; check sim.starts, sim.station and sim.arena"
                        .into(),
            }
        );
    }
    let fewer = if room >= 2 {
        format!("--robots {room}, ")
    } else {
        String::new()
    };
    anyhow::bail!(
        "{robots} robots do not fit in one arena: the {} x {} cm arena of this configuration \
         has room for {room} (each robot needs its station and a start {}-{} cm from its mouth, \
         clear of the others); use {fewer}--arena separate, or a larger sim.arena",
        sim.arena.width,
        sim.arena.depth,
        sim.starts.random_distance_min,
        sim.starts.random_distance_max
    )
}

pub fn run(args: ShareArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.robots >= 2,
        "--robots must be at least 2 (one robot alone is the baseline)"
    );
    anyhow::ensure!(
        args.robots <= MAX_ROBOTS,
        "--robots must be at most {MAX_ROBOTS}"
    );
    super::check_count("--runs", args.runs, 1, super::MAX_RUNS)?;
    super::check_count("--trials", args.trials, 1, super::MAX_TRIALS)?;
    super::check_records(
        "--runs x (--robots + 1) x --trials",
        u64::from(args.runs) * (args.robots as u64 + 1) * u64::from(args.trials),
    )?;
    super::check_remote(args.daemon.remote.as_deref())?;
    let cfg = super::load_experiment_config(args.config.as_deref())?;
    let seed = args.seed.unwrap_or(cfg.learner.seed);
    if args.arena == ArenaArg::One {
        check_room(&cfg.sim, args.robots)?;
    }
    // Now, so that an unwritable --out fails before the runs; the files
    // are staged once the results are there.
    super::out_dir(&args.out)?;
    if let Some(endpoint) = &args.daemon.remote {
        return share_remote(&args, &cfg, seed, endpoint);
    }
    let started = std::time::Instant::now();
    let jobs: Vec<(usize, u64)> = [1, args.robots]
        .into_iter()
        .flat_map(|n| (0..args.runs as u64).map(move |i| (n, i)))
        .collect();
    let total: u64 = jobs
        .iter()
        .map(|(n, _)| *n as u64 * args.trials as u64)
        .sum();
    let bar = super::runs_bar(total)?;
    let results = super::run_parallel(&jobs, args.jobs, |(n, i)| {
        let layout = args.arena.into();
        shared_run_learner(&cfg, seed.wrapping_add(*i), *n, args.trials, layout, || {
            bar.inc(1)
        })
    });
    bar.finish();
    let (mut alone, mut shared): (Vec<Vec<Episode>>, Vec<Vec<Episode>>) = (Vec::new(), Vec::new());
    let mut team_brain = None;
    for ((n, _), r) in jobs.iter().zip(results) {
        let (trials, learner) = r?;
        if *n == 1 {
            alone.extend(trials);
        } else {
            shared.extend(trials);
            team_brain.get_or_insert(learner);
        }
    }
    let seconds = started.elapsed().as_secs_f64();
    let curves = |v: &[Vec<Episode>]| {
        let lists: Vec<&[Episode]> = v.iter().map(|l| l.as_slice()).collect();
        mean_episode_curves(&lists)
    };
    let (ca, cs) = (curves(&alone), curves(&shared));
    let (ta, ts) = (team(1, &ca), team(args.robots, &cs));
    let speed_up = ta
        .trials_to_level
        .iter()
        .zip(&ts.trials_to_level)
        .map(|((l, a), (_, s))| (*l, a.zip(*s).map(|(a, s)| a as f64 / s as f64)))
        .collect();
    let summary = ShareSummary {
        arena: args.arena,
        runs: args.runs as usize,
        trials_per_robot: args.trials as usize,
        alone: ta,
        shared: ts,
        speed_up,
    };
    let out = super::outputs::Outputs::new(&args.out)?;
    write_file(
        &out.staging().join("share.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;
    let (la, ls) = (label(1), label(args.robots));
    arms_chart(
        out.staging(),
        "share",
        "per robot trial",
        &[(&la, ca), (&ls, cs)],
    )?;
    // Last: a team trained in separate arenas may not all fit in the one
    // arena of the picture, and the results stand without it.
    let picture = out.staging().join("share_arena.png");
    let shown = match team_brain {
        Some(mut brain) => arena_picture(&mut brain, &cfg.sim, seed, args.robots, &picture),
        None => Ok(0),
    };
    if !matches!(shown, Ok(n) if n > 0) {
        let _ = std::fs::remove_file(&picture);
    }
    // Not drawn this time, a picture from an earlier run in this folder
    // would pass for this one's: it goes.
    out.commit(&["share_arena.png"])?;
    let shown = shown?;

    let never = |t: Option<usize>| t.map_or("never".into(), |t| t.to_string());
    println!();
    println!(
        "{} runs x {} trials per robot, {} robots on one brain ({}) vs one alone, {seconds:.1} s",
        summary.runs,
        summary.trials_per_robot,
        args.robots,
        match args.arena {
            ArenaArg::One => "in one arena",
            ArenaArg::Separate => "in separate arenas",
        }
    );
    println!();
    println!(
        "| success level (MA {}) | robot trials alone | robot trials, {} robots | speed-up |",
        crate::report::SUCCESS_WINDOW,
        args.robots
    );
    println!("|---|---|---|---|");
    for (((l, a), (_, s)), (_, x)) in summary
        .alone
        .trials_to_level
        .iter()
        .zip(&summary.shared.trials_to_level)
        .zip(&summary.speed_up)
    {
        println!(
            "| {l:.1} | {} | {} | {} |",
            never(*a),
            never(*s),
            x.map_or("-".into(), |x| format!("{x:.2}x"))
        );
    }
    println!();
    println!(
        "| robot trials | success alone | success, {} robots |",
        args.robots
    );
    println!("|---|---|---|");
    for (i, (a, s)) in summary
        .alone
        .success_per_100
        .iter()
        .zip(&summary.shared.success_per_100)
        .enumerate()
    {
        let last = ((i + 1) * 100).min(summary.trials_per_robot);
        println!("| {}-{last} | {a:.2} | {s:.2} |", i * 100 + 1);
    }
    println!();
    let mut wrote = vec!["share.json", "share.csv", "share.png"];
    if shown > 0 {
        wrote.push("share_arena.png");
    }
    for f in wrote {
        println!("wrote {}", args.out.join(f).display());
    }
    if shown == 0 {
        println!("share_arena.png not drawn: not one robot found room in one arena at its starts");
    } else if shown < args.robots {
        println!(
            "share_arena.png shows {shown} of the {} robots: one arena has no room for more",
            args.robots
        );
    }
    Ok(())
}

/// `share_arena.png`: three greedy rounds of the first run's robots, after
/// learning, all at once in one arena (whatever `--arena` was), each robot
/// with its own station: blue trajectories docked, orange did not. A team
/// trained in separate arenas may be more than one arena has room for:
/// then the first robots that fit in all three rounds are drawn. Returns
/// how many are; with none, nothing is drawn.
fn arena_picture(
    brain: &mut topoq_server::learn::learner::AnyLearner,
    sim: &crate::SimConfig,
    seed: u64,
    robots: usize,
    path: &std::path::Path,
) -> anyhow::Result<usize> {
    let rounds: Vec<u64> = (0..3).map(|round| seed.wrapping_add(round)).collect();
    let mut shown = robots;
    for s in &rounds {
        shown = shared_greedy_room(sim, *s, shown)?;
    }
    if shown == 0 {
        return Ok(0);
    }
    let mut panels = Vec::with_capacity(rounds.len());
    for (round, s) in rounds.iter().enumerate() {
        let episodes = shared_greedy_round(brain, sim, *s, shown)?;
        let docked = episodes.iter().filter(|e| e.docked).count();
        let title = format!("round {}: {docked} of {shown} docked", round + 1);
        panels.push((title, episodes));
    }
    crate::charts::save_top_view_grid(path, sim, (1, 3), &panels)?;
    Ok(shown)
}

/// `--remote`: one run of the team on the daemon's brain. Writes
/// `share_remote.csv` (a row per robot trial) and prints each robot's
/// success per 100 trials.
#[cfg(feature = "remote")]
fn share_remote(
    args: &ShareArgs,
    cfg: &crate::experiment::ExperimentConfig,
    seed: u64,
    endpoint: &str,
) -> anyhow::Result<()> {
    use std::fmt::Write as _;
    let mut lcfg = cfg.learner.clone();
    lcfg.seed = seed;
    let mut team = crate::remote::RemoteTeam::connect(
        endpoint,
        &args.daemon.brain,
        "robot",
        &lcfg,
        args.robots,
    )?;
    let bar = super::runs_bar(args.robots as u64 * args.trials as u64)?;
    let trials = crate::experiment::shared_run_with(
        &mut team,
        &cfg.sim,
        seed,
        args.robots,
        args.trials,
        args.arena.into(),
        || bar.inc(1),
    )?;
    bar.finish();
    team.close()?;
    let mut csv = String::from("robot,trial,steps,return,docked,geometric_docked,explored_t\n");
    for (r, list) in trials.iter().enumerate() {
        for (t, e) in list.iter().enumerate() {
            writeln!(
                csv,
                "robot-{r},{},{},{:.4},{},{},{:.4}",
                t + 1,
                e.steps,
                e.ret,
                e.docked as u8,
                e.geometric_docked as u8,
                e.temperature
            )?;
        }
    }
    let out = super::outputs::Outputs::new(&args.out)?;
    write_file(&out.staging().join("share_remote.csv"), csv)?;
    out.commit(&[])?;
    println!();
    println!(
        "{} robots on brain {} at {endpoint}, {} trials each",
        args.robots, args.daemon.brain, args.trials
    );
    println!();
    println!("| robot | success per 100 trials |");
    println!("|---|---|");
    for (r, list) in trials.iter().enumerate() {
        let blocks: Vec<String> = list
            .chunks(100)
            .map(|b| {
                format!(
                    "{:.2}",
                    b.iter().filter(|e| e.docked).count() as f64 / b.len() as f64
                )
            })
            .collect();
        println!("| robot-{r} | {} |", blocks.join(", "));
    }
    println!();
    println!("wrote {}", args.out.join("share_remote.csv").display());
    Ok(())
}

#[cfg(not(feature = "remote"))]
fn share_remote(
    _: &ShareArgs,
    _: &crate::experiment::ExperimentConfig,
    _: u64,
    _: &str,
) -> anyhow::Result<()> {
    Err(super::no_remote())
}
