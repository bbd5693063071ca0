//! The subcommands of `topoq-sim`, one file each; `main.rs` only parses
//! the command line and dispatches here.

pub mod brains;
pub mod outputs;
pub mod render;
pub mod reproduce;
pub mod share;
pub mod teach;
pub mod train;

use std::path::{Path, PathBuf};

use crate::experiment::ExperimentConfig;
use topoq_server::learn::config::{LearnerConfig, Method};
use topoq_server::learn::error::ConfigError;

/// Where an experiment's learner lives: embedded (the default) or a brain
/// of a running daemon.
#[derive(clap::Args, Debug, Clone)]
pub struct DaemonArgs {
    /// Run against a running topoq-server daemon at this zenoh endpoint
    /// (e.g. tcp/127.0.0.1:7447) instead of an embedded learner. Needs a
    /// build with `--features remote`.
    #[arg(long, value_name = "ENDPOINT")]
    pub remote: Option<String>,
    /// The daemon's brain (with --remote). It must start from this run's
    /// learner configuration with its seed (--seed, else the config file's
    /// learner.seed), untrained.
    #[arg(
        long,
        value_name = "NAME",
        default_value = "default",
        requires = "remote"
    )]
    pub brain: String,
}

/// Which update rule a run used, for its printed summary: the figures
/// read differently against the paper's with its one-step rule or with
/// our Q(lambda) default.
pub fn update_rule(q: &topoq_server::learn::config::QLearnConfig) -> String {
    let rule = if q.lambda > 0.0 {
        format!("Q(lambda), lambda {}", q.lambda)
    } else {
        "the paper's one-step eq. (7)".to_string()
    };
    format!("learning: {rule}, alpha {}, gamma {}", q.alpha, q.gamma)
}

/// Loads an experiment configuration file (JSON: `{"learner": {...},
/// "sim": {...}}`, both partial), or the defaults. Both halves are
/// validated here, so a bad file fails before any work starts; the learner
/// half as each method, since the flags may run any of them with it (and
/// nf-Q's limits are its own: the field's padding).
pub fn load_experiment_config(path: Option<&Path>) -> anyhow::Result<ExperimentConfig> {
    let cfg = load_quietly(path)?;
    warn_on_axes_beside_the_robot(&cfg);
    Ok(cfg)
}

/// [`load_experiment_config`] for a command that runs no learner
/// (`render`): the same checks, without the note on the learner's axes,
/// which would be about nothing it does.
pub fn load_quietly(path: Option<&Path>) -> anyhow::Result<ExperimentConfig> {
    let cfg = match path {
        None => ExperimentConfig::default(),
        Some(p) => {
            let bytes = topoq_server::persist::read_config_file(p)?;
            let text = String::from_utf8(bytes)
                .map_err(|e| anyhow::anyhow!("{}: not UTF-8 text: {e}", p.display()))?;
            topoq_server::persist::parse_config(text.as_bytes())
                .map_err(|e| anyhow::anyhow!("{}: {e}{}", p.display(), learner_only_hint(&text)))?
        }
    };
    // Named by their path in this file, `learner.` or `sim.` first.
    for method in [Method::Nfq, Method::Discrete, Method::Random] {
        LearnerConfig {
            method,
            ..cfg.learner.clone()
        }
        .validate()
        .map_err(|e| ConfigError {
            field: format!("learner.{}", e.field),
            ..e
        })?;
    }
    cfg.sim.validate().map_err(|e| {
        anyhow::anyhow!(
            "invalid simulator configuration: `sim.{}` {}",
            e.field,
            e.reason
        )
    })?;
    // The learner must take what the simulator gives and do what it asks.
    let sensors = crate::env::SENSORS;
    anyhow::ensure!(
        cfg.learner.sensor_dim == sensors,
        "learner.sensor_dim: the simulator gives {sensors} sensor values (seven fits and the energy), got {}",
        cfg.learner.sensor_dim
    );
    anyhow::ensure!(
        cfg.learner.axes.len() == 2,
        "learner.axes: the robot takes two action parts (steering, then speed), got {} axes",
        cfg.learner.axes.len()
    );
    Ok(cfg)
}

/// The learner's action axes and the robot's limits are set in two places
/// (`learner.axes`, `sim.robot`); when one is changed alone, the learner
/// either misses part of what the robot can do or gives actions the robot
/// clamps. Legal, but likelier a slip than a choice: said once. An axis's
/// `limit` is the range its actions come from (the field may overhang it).
fn warn_on_axes_beside_the_robot(cfg: &ExperimentConfig) {
    let r = &cfg.sim.robot;
    let robot = [(-r.phi_max, r.phi_max), (0.0, r.step_max)];
    for (i, (axis, (lo, hi))) in cfg.learner.axes.iter().zip(robot).enumerate() {
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-3 * (hi - lo).abs().max(1e-9);
        let (min, max) = axis.range();
        if !(close(min, lo) && close(max, hi)) {
            eprintln!(
                "note: learner.axes[{i}] ({}) gives actions in [{min}, {max}] but the robot's \
                 sim.robot limits are [{lo:.4}, {hi:.4}]: actions beyond the robot's are \
                 clamped, and the robot's beyond the axis are never chosen",
                axis.name
            );
        }
    }
}

/// A daemon's `--brain NAME=FILE` file is the learner's part alone, the
/// likeliest wrong file to give here: serde only says "unknown field".
fn learner_only_hint(text: &str) -> &'static str {
    let Ok(serde_json::Value::Object(file)) = serde_json::from_str(text) else {
        return "";
    };
    let learner = serde_json::to_value(LearnerConfig::default()).unwrap_or_default();
    let learner_keys = learner.as_object().map(|o| o.keys().collect::<Vec<_>>());
    let is_learner_part = !file.contains_key("learner")
        && !file.contains_key("sim")
        && learner_keys.is_some_and(|keys| file.keys().any(|k| keys.contains(&k)));
    if is_learner_part {
        " (this looks like a learner configuration, as the daemon's --brain NAME=FILE takes: \
         put it under a \"learner\" key, {\"learner\": {...}})"
    } else {
        ""
    }
}

/// Creates the output folder, and checks that files can be made in it:
/// a folder that exists already is "created" whatever its permissions,
/// and the commands call this before their run, so that an unwritable
/// `--out` fails then, not after hours of trials.
pub fn out_dir(dir: &Path) -> anyhow::Result<PathBuf> {
    std::fs::create_dir_all(dir)
        .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", dir.display()))?;
    let probe = dir.join(format!(".topoq-write-check-{}", std::process::id()));
    std::fs::File::create(&probe)
        .map_err(|e| anyhow::anyhow!("cannot write into {}: {e}", dir.display()))?;
    let _ = std::fs::remove_file(&probe);
    Ok(dir.to_path_buf())
}

/// What a `--remote` flag gets from a build without the `remote` feature.
pub fn no_remote() -> anyhow::Error {
    anyhow::anyhow!("this build has no remote mode: build with --features remote")
}

/// Refuses `--remote` in a build without the feature, before a command
/// creates its output folder or shows a progress bar.
pub fn check_remote(remote: Option<&str>) -> anyhow::Result<()> {
    if remote.is_some() && !cfg!(feature = "remote") {
        return Err(no_remote());
    }
    Ok(())
}

/// `--jobs`: at least one worker (0 would be quietly run as one). Not
/// clap's ranged parser, whose refusal reads "0 is not in
/// 1..18446744073709551615".
pub fn jobs_parser(s: &str) -> Result<usize, String> {
    let n: usize = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a whole number"))?;
    if n == 0 {
        return Err("must be at least 1 worker, got 0".into());
    }
    Ok(n)
}

/// The cores this process may use (1 if that cannot be told).
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Runs every job on `threads` workers (default: the cores). Workers take
/// jobs in index order and result i is job i's, so the results do not
/// depend on scheduling.
pub fn run_parallel<J: Sync, R: Send>(
    jobs: &[J],
    threads: Option<usize>,
    f: impl Fn(&J) -> R + Sync,
) -> Vec<R> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Mutex;
    let threads = threads.unwrap_or_else(cores).max(1).min(jobs.len().max(1));
    let next = AtomicUsize::new(0);
    let slots: Mutex<Vec<Option<R>>> = Mutex::new((0..jobs.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| loop {
                let j = next.fetch_add(1, Ordering::Relaxed);
                let Some(job) = jobs.get(j) else { break };
                let r = f(job);
                slots.lock().expect("a worker panicked")[j] = Some(r);
            });
        }
    });
    slots
        .into_inner()
        .expect("a worker panicked")
        .into_iter()
        .map(|r| r.expect("every job ran"))
        .collect()
}

/// The most runs, trials and evaluation episodes a command takes. Every
/// trial's record is kept for the figures, so far beyond these a mistyped
/// count would allocate gigabytes (and run for weeks) instead of failing.
pub const MAX_RUNS: u32 = 100;
pub const MAX_TRIALS: u32 = 100_000;
pub const MAX_EVAL_EPISODES: u32 = 100_000;

/// A count flag within `least..=most`, or an error naming it.
pub fn check_count(flag: &str, value: u32, least: u32, most: u32) -> anyhow::Result<()> {
    anyhow::ensure!(
        (least..=most).contains(&value),
        "{flag} must be at least {least} and at most {most}, got {value}"
    );
    Ok(())
}

/// `--eval-episodes`, which train, reproduce and teach share.
pub fn check_eval_episodes(value: u32) -> anyhow::Result<()> {
    check_count("--eval-episodes", value, 1, MAX_EVAL_EPISODES)
}

/// Most episode records one command keeps for its figures (32 bytes
/// each, about 1 GB): `reproduce`'s largest counts, 3 methods x 100 runs x
/// 100,000 trials, and no more.
pub const MAX_EPISODE_RECORDS: u64 = 30_000_000;

/// The episodes a command's counts add up to, refused (naming the
/// product, `what`) beyond [`MAX_EPISODE_RECORDS`].
pub fn check_records(what: &str, episodes: u64) -> anyhow::Result<()> {
    anyhow::ensure!(
        episodes <= MAX_EPISODE_RECORDS,
        "{what} is {episodes} episodes, more than the {MAX_EPISODE_RECORDS} whose records a \
         command keeps (about 1 GB): lower one of them"
    );
    Ok(())
}

/// The progress bar of a multi-run command.
pub fn runs_bar(total_trials: u64) -> anyhow::Result<indicatif::ProgressBar> {
    let bar = indicatif::ProgressBar::new(total_trials);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} {pos}/{len} trials [{bar:30}] {msg} ({elapsed}, eta {eta})",
        )?
        .progress_chars("=> "),
    );
    Ok(bar)
}
