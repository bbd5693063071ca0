//! `topoq-sim teach`: the teacher experiment. A hand-written docking
//! controller that sees the true geometry advises an nf-Q learner through
//! suggestions in its field for the first `--taught` trials, then stops.
//! Each seed runs with and without the teacher, so the two differ only in
//! the advice; the greedy evaluations come after all trials, when the
//! teacher is long gone. With `--remote`, every run learns on a daemon
//! brain of its own ([`super::brains`]) and the teacher's advice goes to
//! it as suggestions over the run's agent session, which the daemon
//! applies before the step that follows them: the embedded numbers.

use std::path::PathBuf;

use clap::Args;
use serde::Serialize;
use topoq_server::learn::config::{number, Method};

use super::brains::{self, RunBrain};
use crate::experiment::{teach_run, train_run, train_taught, ExperimentConfig, RunResult, Teacher};
use crate::report::{arms_chart, mean_curves, summarise, write_file, MethodSummary};
use crate::teacher::Geometric;

#[derive(Args, Debug)]
pub struct TeachArgs {
    /// Runs per arm, at least 1.
    #[arg(long, default_value_t = 7)]
    pub runs: u32,
    /// Learning trials per run, at least 2 (some taught, some after).
    #[arg(long, default_value_t = 500)]
    pub trials: u32,
    /// The teacher advises during the first K trials, 1 <= K < --trials,
    /// so that the learner also has trials of its own after the teacher.
    #[arg(long, default_value_t = 100)]
    pub taught: u32,
    /// Height of the advice blob (the Q part spans [0, 1]).
    #[arg(long, default_value_t = 1.0)]
    pub gain: f64,
    /// Width of the advice blob, in cells of each action axis.
    #[arg(long, default_value_t = 1.5)]
    pub width_cells: f64,
    /// Run i uses seed S + i, with and without the teacher [default: the
    /// config file's learner.seed, else 0].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Folder for the outputs (created if missing).
    #[arg(long, default_value = "results")]
    pub out: PathBuf,
    /// Experiment configuration (JSON: `{"learner": {...}, "sim": {...}}`);
    /// the method is nf-Q whatever its learner.method says, its
    /// learner.seed is S unless --seed is given.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Greedy evaluation episodes per start and run, at least 1.
    #[arg(long, default_value_t = 50)]
    pub eval_episodes: u32,
    /// Worker threads (default: the number of cores; with --remote four
    /// per core, since a remote run mostly waits for its round trips).
    #[arg(long, value_parser = super::jobs_parser)]
    pub jobs: Option<usize>,
    /// Run against a running topoq-server daemon at this zenoh endpoint
    /// instead of embedded learners (a build with `--features remote`).
    /// Each run of each arm needs a fresh nf-Q brain of its own,
    /// PREFIX-taught-I or PREFIX-untaught-I, started from seed S + i:
    /// --brain-configs writes their configurations and the daemon command.
    /// The teacher's advice goes to the daemon as suggestions.
    #[arg(long, value_name = "ENDPOINT", conflicts_with = "brain_configs")]
    pub remote: Option<String>,
    /// The first part of the brains' names (with --remote or
    /// --brain-configs).
    #[arg(long, value_name = "PREFIX", default_value = "teach")]
    pub brain_prefix: String,
    /// Write the learner configuration of every run's brain to
    /// DIR/PREFIX-ARM-I.json (nf-Q, seed S + i), print the topoq-server
    /// command that serves them all, and stop. Give the same --runs,
    /// --seed, --config and --brain-prefix as the --remote run.
    #[arg(long, value_name = "DIR")]
    pub brain_configs: Option<PathBuf>,
}

/// One run of one arm: taught or not, its seed, and for --remote its
/// brain.
struct Job {
    taught: bool,
    seed: u64,
    brain: String,
}

/// One arm of the experiment in `teach.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Arm {
    #[serde(flatten)]
    pub summary: MethodSummary,
    /// Mean success per trial (over runs) during the taught trials.
    pub success_while_taught: f64,
    /// The same over the 100 trials after the teacher stopped (fewer if
    /// the run ends sooner: [`after_teacher`]).
    pub success_after_teacher: f64,
}

/// `teach.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TeachSummary {
    pub runs: usize,
    pub trials: usize,
    pub taught_trials: usize,
    pub gain: f64,
    pub width_cells: f64,
    pub with_teacher: Arm,
    pub without_teacher: Arm,
}

const WITH: &str = "nfq + teacher";
const WITHOUT: &str = "nfq";

/// The trials (1-based, inclusive) over which `success_after_teacher` is
/// measured: the 100 after the taught ones, or as many as the run has.
pub fn after_teacher(taught: usize, trials: usize) -> (usize, usize) {
    (taught + 1, (taught + 100).min(trials))
}

pub fn run(args: TeachArgs) -> anyhow::Result<()> {
    super::check_count("--runs", args.runs, 1, super::MAX_RUNS)?;
    anyhow::ensure!(
        args.trials >= 2,
        "--trials must be at least 2 (taught trials, then trials after the teacher)"
    );
    super::check_count("--trials", args.trials, 2, super::MAX_TRIALS)?;
    super::check_eval_episodes(args.eval_episodes)?;
    anyhow::ensure!(
        args.taught >= 1,
        "--taught must be at least 1 (the run without the teacher is the other arm)"
    );
    anyhow::ensure!(
        args.taught < args.trials,
        "--taught {} leaves no trials after the teacher: it must be below --trials {}",
        args.taught,
        args.trials
    );
    // The learner's own bounds on a suggestion, checked here so that the
    // refusal names the flag and comes before anything starts.
    let most = topoq_server::learn::learner::MAX_INPUT_MAGNITUDE;
    anyhow::ensure!(
        args.gain.is_finite() && args.gain > 0.0 && args.gain <= most,
        "--gain must be a positive number at most {most:e} (a teacher excites), got {}",
        number(args.gain)
    );
    let least = topoq_server::learn::suggestion::MIN_WIDTH_CELLS;
    anyhow::ensure!(
        args.width_cells.is_finite() && (least..=1e6).contains(&args.width_cells),
        "--width-cells must be at least {least} and at most 1e6 (cells), got {}",
        number(args.width_cells)
    );
    let mut cfg = super::load_experiment_config(args.config.as_deref())?;
    cfg.learner.method = Method::Nfq;
    let base_seed = args.seed.unwrap_or(cfg.learner.seed);
    let teacher = Teacher {
        controller: Geometric::default(),
        gain: args.gain,
        width: cfg
            .learner
            .axes
            .iter()
            .map(|a| args.width_cells * (a.max - a.min) / (a.cells.max(2) - 1) as f64)
            .collect(),
    };
    // In action units too: wide axes make a width in cells that the
    // learner would refuse at the first suggestion, after the runs began.
    for (axis, w) in cfg.learner.axes.iter().zip(&teacher.width) {
        anyhow::ensure!(
            *w <= most,
            "--width-cells {} is {} {} on the {} axis of --config, beyond the learner's \
             bound of {most:e}: use fewer cells",
            number(args.width_cells),
            number(*w),
            axis.unit,
            axis.name
        );
    }

    let jobs: Vec<Job> = [true, false]
        .into_iter()
        .flat_map(|taught| {
            let label = if taught { "taught" } else { "untaught" };
            let prefix = &args.brain_prefix;
            (0..args.runs as u64).map(move |i| Job {
                taught,
                seed: base_seed.wrapping_add(i),
                brain: brains::name(prefix, label, i),
            })
        })
        .collect();
    let run_brains: Vec<RunBrain> = jobs
        .iter()
        .map(|j| RunBrain {
            name: j.brain.clone(),
            config: run_config(&cfg, j.seed).learner,
        })
        .collect();
    let remote = args.remote.as_deref();
    if brains::prepare(
        &args.brain_prefix,
        &run_brains,
        args.brain_configs.as_deref(),
        remote,
        "teach",
        "--runs, --seed, --config and --brain-prefix",
    )? {
        return Ok(());
    }
    // Now, so that an unwritable --out fails before the runs; the files
    // are staged once the results are there.
    super::out_dir(&args.out)?;

    let started = std::time::Instant::now();
    let bar = super::runs_bar(jobs.len() as u64 * args.trials as u64)?;
    let threads = brains::threads(args.jobs, remote.is_some());
    let results = super::run_parallel(&jobs, threads, |job| {
        let tick = |_, _: &_| bar.inc(1);
        match remote {
            // The teacher's advice goes as suggestions over the run's
            // agent session.
            Some(endpoint) => {
                let c = run_config(&cfg, job.seed);
                brains::remote_run(endpoint, &job.brain, "teach", &c.learner, |p| {
                    train_taught(
                        p,
                        &c.sim,
                        job.seed,
                        args.trials,
                        job.taught.then(|| (teacher.clone(), args.taught)),
                        args.eval_episodes,
                        tick,
                    )
                })
            }
            None if job.taught => teach_run(
                &cfg,
                job.seed,
                args.trials,
                args.taught,
                &teacher,
                args.eval_episodes,
                tick,
            ),
            None => {
                train_run(&cfg, job.seed, args.trials, args.eval_episodes, tick).map(|(r, _)| r)
            }
        }
    });
    bar.finish();
    let (mut with, mut without) = (Vec::new(), Vec::new());
    for (job, r) in jobs.iter().zip(results) {
        if job.taught { &mut with } else { &mut without }.push(r?);
    }
    let seconds = started.elapsed().as_secs_f64();

    let arm = |runs: &[RunResult]| {
        let c = mean_curves(runs);
        let mean = |from: usize, to: usize| {
            let to = to.min(c.success.len());
            if to > from {
                c.success[from..to].iter().sum::<f64>() / (to - from) as f64
            } else {
                f64::NAN
            }
        };
        let k = args.taught as usize;
        let (_, last) = after_teacher(k, args.trials as usize);
        Arm {
            summary: summarise(runs),
            success_while_taught: mean(0, k),
            success_after_teacher: mean(k, last),
        }
    };
    let summary = TeachSummary {
        runs: args.runs as usize,
        trials: args.trials as usize,
        taught_trials: args.taught as usize,
        gain: args.gain,
        width_cells: args.width_cells,
        with_teacher: arm(&with),
        without_teacher: arm(&without),
    };
    let out = super::outputs::Outputs::new(&args.out)?;
    // Through a Value, whose keys are sorted, as teach.json always was.
    write_file(
        &out.staging().join("teach.json"),
        serde_json::to_string_pretty(&serde_json::to_value(&summary)?)?,
    )?;
    arms_chart(
        out.staging(),
        "teach",
        &format!("teacher in trials 1-{}", args.taught),
        &[(WITH, mean_curves(&with)), (WITHOUT, mean_curves(&without))],
    )?;
    out.commit(&[])?;
    print_report(&summary, seconds);
    for f in ["teach.json", "teach.csv", "teach.png"] {
        println!("wrote {}", args.out.join(f).display());
    }
    Ok(())
}

/// The experiment configuration of the runs with seed `seed`.
fn run_config(cfg: &ExperimentConfig, seed: u64) -> ExperimentConfig {
    let mut c = cfg.clone();
    c.learner.seed = seed;
    c
}

fn print_report(s: &TeachSummary, seconds: f64) {
    let never = |t: Option<usize>| t.map_or("never".into(), |t| t.to_string());
    let (from, to) = after_teacher(s.taught_trials, s.trials);
    println!();
    println!(
        "{} runs x {} trials per arm, teacher in the first {} trials (gain {}, width {} cells), {seconds:.1} s",
        s.runs, s.trials, s.taught_trials, s.gain, s.width_cells
    );
    println!();
    println!(
        "| arm | trials to 80 % | success while taught (1-{}) | success, trials {from}-{to} | greedy success random | A | B | C |",
        s.taught_trials
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (name, a) in [(WITH, &s.with_teacher), (WITHOUT, &s.without_teacher)] {
        println!(
            "| {name} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |",
            never(a.summary.trials_to_80pct),
            a.success_while_taught,
            a.success_after_teacher,
            a.summary.success_random,
            a.summary.success_a,
            a.summary.success_b,
            a.summary.success_c
        );
    }
    let (w, o) = (&s.with_teacher, &s.without_teacher);
    let yes = |b: bool| if b { "yes" } else { "no" };
    let sooner = match (w.summary.trials_to_80pct, o.summary.trials_to_80pct) {
        (Some(a), Some(b)) => a < b,
        (Some(_), None) => true,
        _ => false,
    };
    println!();
    println!("| claim | here | holds |");
    println!("|---|---|---|");
    println!(
        "| the teacher shortens learning (trials to 80 %) | {} vs {} | {} |",
        never(w.summary.trials_to_80pct),
        never(o.summary.trials_to_80pct),
        yes(sooner)
    );
    println!(
        "| learning is ahead after the teacher stops (success, trials {from}-{to}) | {:.2} vs {:.2} | {} |",
        w.success_after_teacher,
        o.success_after_teacher,
        yes(w.success_after_teacher > o.success_after_teacher)
    );
    println!(
        "| what was learned holds (final greedy success, random starts) | {:.2} vs {:.2} | {} |",
        w.summary.success_random,
        o.summary.success_random,
        yes(w.summary.success_random >= o.summary.success_random)
    );
    println!();
}
