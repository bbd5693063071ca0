//! `topoq-sim train`: the README's main command. One learner, embedded,
//! trained on the docking task with a progress bar, then evaluated
//! greedily; writes `trials.csv`, `learning_curve.png` and
//! `trajectories.png` and prints a summary table.
//!
//! With `--remote ENDPOINT --brain NAME` (a build with the `remote`
//! feature) the learner is a brain of a running `topoq-server` daemon
//! instead, driven through the client library; with the daemon's brain
//! started from this run's learner configuration (`--brain
//! NAME=CONFIG_FILE`, its `seed` equal to `--seed`, a fresh state
//! directory) the numbers are the embedded run's. trials.csv's
//! `explored_t` is then computed from the configuration's schedule and the
//! number of finished learning episodes (the reply carries no T).

use std::path::PathBuf;

use super::outputs::Outputs;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use topoq_server::learn::config::{Method, QLearnConfig};
use topoq_server::learn::learner::Mode;

use crate::experiment::{
    episode_seed, run_policy_episode, train_run, Embedded, Episode, Evaluation, ExperimentConfig,
    Policy, RunResult,
};
use crate::plot::TopViewEpisode;
use crate::report::{learning_curve_png, trials_csv, write_file};
use crate::{DockingEnv, SimConfig, Start};

#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Learning trials (episodes from random starts), at least 1.
    #[arg(long, default_value_t = 500)]
    pub trials: u32,
    /// The one seed of the learner and the simulator [default: the config
    /// file's learner.seed, else 0].
    #[arg(long)]
    pub seed: Option<u64>,
    /// nfq, discrete or random [default: the config file's learner.method,
    /// else nfq].
    #[arg(long)]
    pub method: Option<Method>,
    /// Experiment configuration (JSON: `{"learner": {...}, "sim": {...}}`);
    /// --method and --seed, when given, override its learner.method and
    /// learner.seed.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "results")]
    pub out: PathBuf,
    /// Greedy evaluation episodes per start after training, at least 1.
    #[arg(long, default_value_t = 50)]
    pub eval_episodes: u32,
    #[command(flatten)]
    pub daemon: super::DaemonArgs,
    /// The agent id on the remote brain (with --remote).
    #[arg(
        long,
        value_name = "ID",
        default_value = "topoq-sim",
        requires = "remote"
    )]
    pub agent: String,
}

pub fn run(args: TrainArgs) -> anyhow::Result<()> {
    super::check_count("--trials", args.trials, 1, super::MAX_TRIALS)?;
    super::check_eval_episodes(args.eval_episodes)?;
    super::check_remote(args.daemon.remote.as_deref())?;
    let mut cfg = super::load_experiment_config(args.config.as_deref())?;
    // The flags win; without them the file's method and seed hold.
    if let Some(method) = args.method {
        cfg.learner.method = method;
    }
    if let Some(seed) = args.seed {
        cfg.learner.seed = seed;
    }
    let (method, seed) = (cfg.learner.method, cfg.learner.seed);
    // Now, so that an unwritable --out fails before the run; the files are
    // staged once the results are there.
    super::out_dir(&args.out)?;

    let bar = ProgressBar::new(args.trials as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} trial {pos}/{len} [{bar:30}] {msg} ({elapsed}, eta {eta})",
        )?
        .progress_chars("=> "),
    );
    let mut recent = std::collections::VecDeque::with_capacity(50);
    let progress = |_, e: &Episode| {
        if recent.len() == 50 {
            recent.pop_front();
        }
        recent.push_back(e.docked);
        let rate = recent.iter().filter(|d| **d).count() as f64 / recent.len() as f64;
        bar.set_message(format!(
            "success (last 50) {rate:.2}, T {:.3}",
            e.temperature
        ));
        bar.inc(1);
    };
    let result = match &args.daemon.remote {
        None => {
            let (result, mut learner) =
                train_run(&cfg, seed, args.trials, args.eval_episodes, progress)?;
            bar.finish();
            let out = Outputs::new(&args.out)?;
            write_outputs(
                &cfg,
                &result,
                &mut Embedded::new(&mut learner),
                out.staging(),
            )?;
            out.commit(&[])?;
            result
        }
        Some(endpoint) => {
            let result = train_remote(&args, &cfg, endpoint, progress)?;
            bar.finish();
            result
        }
    };
    print_summary(method, &cfg.learner.qlearn, &result, &args.out);
    Ok(())
}

#[cfg(feature = "remote")]
fn train_remote(
    args: &TrainArgs,
    cfg: &ExperimentConfig,
    endpoint: &str,
    progress: impl FnMut(u32, &Episode),
) -> anyhow::Result<RunResult> {
    let seed = cfg.learner.seed;
    let mut remote =
        crate::remote::Remote::connect(endpoint, &args.daemon.brain, &args.agent, &cfg.learner)?;
    let result = crate::experiment::train_policy(
        &mut remote,
        &cfg.sim,
        seed,
        args.trials,
        args.eval_episodes,
        progress,
    )?;
    let out = Outputs::new(&args.out)?;
    write_outputs(cfg, &result, &mut remote, out.staging())?;
    remote.close()?;
    out.commit(&[])?;
    Ok(result)
}

#[cfg(not(feature = "remote"))]
fn train_remote(
    _args: &TrainArgs,
    _cfg: &ExperimentConfig,
    _endpoint: &str,
    _progress: impl FnMut(u32, &Episode),
) -> anyhow::Result<RunResult> {
    Err(super::no_remote())
}

fn write_outputs<P: Policy + ?Sized>(
    cfg: &ExperimentConfig,
    result: &RunResult,
    policy: &mut P,
    out: &std::path::Path,
) -> anyhow::Result<()> {
    write_file(&out.join("trials.csv"), trials_csv(&result.trials))?;
    learning_curve_png(
        &out.join("learning_curve.png"),
        cfg.learner.method.as_str(),
        &result.trials,
    )?;
    trajectories_png(&out.join("trajectories.png"), &cfg.sim, policy, result.seed)
}

/// Greedy episodes from A, B, C and three random starts, one panel each,
/// like the paper's Fig. 7. Blue docked, orange did not.
fn trajectories_png<P: Policy + ?Sized>(
    path: &std::path::Path,
    sim: &SimConfig,
    policy: &mut P,
    seed: u64,
) -> anyhow::Result<()> {
    let starts = [
        ("A", Start::A),
        ("B", Start::B),
        ("C", Start::C),
        ("random 1", Start::Random),
        ("random 2", Start::Random),
        ("random 3", Start::Random),
    ];
    let mut env = DockingEnv::new(sim.clone())?;
    let mut panels = Vec::new();
    for (i, (name, start)) in starts.iter().enumerate() {
        let (e, trajectory) = run_policy_episode(
            policy,
            &mut env,
            episode_seed(seed, 200, i as u64),
            *start,
            Mode::Greedy,
        )?;
        let title = format!(
            "{name}: {} in {} steps",
            if e.docked { "docked" } else { "not docked" },
            e.steps
        );
        panels.push((
            title,
            vec![TopViewEpisode {
                station: env.station(),
                trajectory,
                docked: e.docked,
            }],
        ));
    }
    crate::charts::save_top_view_grid(path, sim, (2, 3), &panels)?;
    Ok(())
}

fn print_summary(method: Method, q: &QLearnConfig, r: &RunResult, out: &std::path::Path) {
    let n = r.trials.len();
    let last = &r.trials[n.saturating_sub(50)..];
    let label = format!("last {} trials (learn)", last.len());
    let row = |name: &str, e: &Evaluation| {
        println!(
            "| greedy from {name:<10} | {:>7.2} | {:>9.2} | {:>5.1} |",
            e.success, e.geometric_success, e.mean_steps
        )
    };
    println!();
    println!("method {}, seed {}, {} trials", method.as_str(), r.seed, n);
    if method != Method::Random {
        println!("{}", super::update_rule(q));
    }
    let share = |f: fn(&crate::experiment::Episode) -> bool| {
        last.iter().filter(|e| f(e)).count() as f64 / last.len().max(1) as f64
    };
    println!("| what                   | success | geometric | steps |");
    println!("|------------------------|---------|-----------|-------|");
    println!(
        "| {label:<22} | {:>7.2} | {:>9.2} | {:>5.1} |",
        share(|e| e.docked),
        share(|e| e.geometric_docked),
        last.iter().map(|e| e.steps as f64).sum::<f64>() / last.len().max(1) as f64
    );
    row("random", &r.random);
    row("A", &r.a);
    row("B", &r.b);
    row("C", &r.c);
    println!();
    println!(
        "fit-based reward vs geometric truth, learning trials: {}",
        crate::report::Agreement::of(&r.trials)
    );
    for f in ["trials.csv", "learning_curve.png", "trajectories.png"] {
        println!("wrote {}", out.join(f).display());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        train: TrainArgs,
    }

    #[test]
    fn remote_flags_parse() {
        let cli = Cli::parse_from(["train", "--remote", "tcp/127.0.0.1:7447", "--brain", "dock"]);
        assert_eq!(
            cli.train.daemon.remote.as_deref(),
            Some("tcp/127.0.0.1:7447")
        );
        assert_eq!(cli.train.daemon.brain, "dock");
        assert!(Cli::try_parse_from(["train", "--brain", "dock"]).is_err());
    }

    #[cfg(not(feature = "remote"))]
    #[test]
    fn remote_without_the_feature_fails_clearly() {
        let out = std::env::temp_dir().join(format!("topoq-sim-noremote-{}", std::process::id()));
        let mut cli = Cli::parse_from(
            ["train", "--remote", "tcp/127.0.0.1:1", "--out"]
                .into_iter()
                .map(String::from)
                .chain([out.display().to_string()]),
        );
        cli.train.trials = 1;
        let err = run(cli.train).unwrap_err().to_string();
        assert_eq!(
            err,
            "this build has no remote mode: build with --features remote"
        );
        assert!(!out.exists(), "refused before the output folder is made");
        let _ = std::fs::remove_dir_all(out);
    }
}
