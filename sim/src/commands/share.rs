//! `topoq-sim share`: several robots learning at once on one brain. By
//! default they are in one arena, each with its own station: they see and
//! bump into each other and each other's stations (`--arena separate` gives
//! each its own copy instead). Each has its own episode state, and every
//! step of every robot trains the shared maps. Compared, per robot trial, with one robot alone on the same
//! seeds: how much sooner each robot learns.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use serde::Serialize;

use crate::experiment::{shared_greedy_round, shared_run_learner, Episode, Layout};
use crate::report::{arms_chart, mean_episode_curves, trials_to_reach, Curves};

#[derive(Args, Debug)]
pub struct ShareArgs {
    /// Robots sharing the brain (compared with one robot alone).
    #[arg(long, default_value_t = 2)]
    pub robots: usize,
    #[arg(long, default_value_t = 7)]
    pub runs: u32,
    /// Trials per robot.
    #[arg(long, default_value_t = 300)]
    pub trials: u32,
    /// Run i uses seed S + i.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(long, default_value = "results")]
    pub out: PathBuf,
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Worker threads (default: the number of cores).
    #[arg(long)]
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

pub fn run(args: ShareArgs) -> anyhow::Result<()> {
    let cfg = super::load_experiment_config(args.config.as_deref())?;
    let out = super::out_dir(&args.out)?;
    anyhow::ensure!(
        args.robots >= 2,
        "--robots must be at least 2 (one robot alone is the baseline)"
    );
    anyhow::ensure!(
        args.runs > 0 && args.trials > 0,
        "--runs and --trials must be at least 1"
    );
    if let Some(endpoint) = &args.daemon.remote {
        return share_remote(&args, &cfg, endpoint, &out);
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
        shared_run_learner(&cfg, args.seed + i, *n, args.trials, layout, || bar.inc(1))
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
    if let Some(mut brain) = team_brain {
        arena_picture(
            &mut brain,
            &cfg.sim,
            args.seed,
            args.robots,
            &out.join("share_arena.png"),
        )?;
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
    std::fs::write(
        out.join("share.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;
    let (la, ls) = (label(1), label(args.robots));
    arms_chart(&out, "share", "per robot trial", &[(&la, ca), (&ls, cs)])?;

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
        println!("| {}-{} | {a:.2} | {s:.2} |", i * 100 + 1, (i + 1) * 100);
    }
    println!();
    for f in ["share.json", "share.csv", "share.png", "share_arena.png"] {
        println!("wrote {}", out.join(f).display());
    }
    Ok(())
}

/// `share_arena.png`: three greedy rounds of the first run's robots, after
/// learning, all at once in one arena (whatever `--arena` was), each robot
/// with its own station: blue trajectories docked, orange did not.
fn arena_picture(
    brain: &mut topoq_server::learn::learner::AnyLearner,
    sim: &crate::SimConfig,
    seed: u64,
    robots: usize,
    path: &std::path::Path,
) -> anyhow::Result<()> {
    let mut panels = Vec::with_capacity(3);
    for round in 0..3 {
        let episodes = shared_greedy_round(brain, sim, seed + round as u64, robots)?;
        let docked = episodes.iter().filter(|e| e.docked).count();
        let title = format!("round {}: {docked} of {robots} docked", round + 1);
        panels.push((title, episodes));
    }
    crate::charts::save_top_view_grid(path, sim, (1, 3), &panels)?;
    Ok(())
}

/// `--remote`: one run of the team on the daemon's brain. Writes
/// `share_remote.csv` (a row per robot trial) and prints each robot's
/// success per 100 trials.
#[cfg(feature = "remote")]
fn share_remote(
    args: &ShareArgs,
    cfg: &crate::experiment::ExperimentConfig,
    endpoint: &str,
    out: &std::path::Path,
) -> anyhow::Result<()> {
    use std::fmt::Write as _;
    let mut lcfg = cfg.learner.clone();
    lcfg.seed = args.seed;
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
        args.seed,
        args.robots,
        args.trials,
        args.arena.into(),
        || bar.inc(1),
    )?;
    bar.finish();
    team.close()?;
    let mut csv = String::from("robot,trial,steps,return,docked,geometric_docked,temperature\n");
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
    let path = out.join("share_remote.csv");
    std::fs::write(&path, csv)?;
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
    println!("wrote {}", path.display());
    Ok(())
}

#[cfg(not(feature = "remote"))]
fn share_remote(
    _: &ShareArgs,
    _: &crate::experiment::ExperimentConfig,
    _: &str,
    _: &std::path::Path,
) -> anyhow::Result<()> {
    anyhow::bail!("this build has no remote mode: build with --features remote")
}
