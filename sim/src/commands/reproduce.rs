//! `topoq-sim reproduce`: the paper's comparison (Fig. 8 and 9). Runs
//! `--runs` independent runs (run i uses seed S + i) of each method in
//! parallel over the cores, then writes the figures and `summary.json` and
//! prints the results beside the paper's claims.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use clap::Args;
use topoq_server::learn::config::{Method, QLearnConfig};

use super::brains::{self, RunBrain};
use crate::experiment::{train_policy, train_run, ExperimentConfig, RunResult};
use crate::report::{
    fig8, fig9, mean_curves, summarise, trials_to_reach, write_file, Curves, Summary,
};

#[derive(Args, Debug)]
pub struct ReproduceArgs {
    /// Runs per method, at least 1.
    #[arg(long, default_value_t = 7)]
    pub runs: u32,
    /// Learning trials per run, at least 1.
    #[arg(long, default_value_t = 500)]
    pub trials: u32,
    /// Run i uses seed S + i [default: the config file's learner.seed,
    /// else 0].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Folder for the outputs (created if missing).
    #[arg(long, default_value = "results")]
    pub out: PathBuf,
    /// Experiment configuration (JSON: `{"learner": {...}, "sim": {...}}`);
    /// its learner.method is ignored (--methods picks the methods), its
    /// learner.seed is S unless --seed is given.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Methods to compare, comma-separated, each once.
    #[arg(long, value_delimiter = ',', default_value = "nfq,discrete,random")]
    pub methods: Vec<Method>,
    /// Greedy evaluation episodes per start and run, at least 1.
    #[arg(long, default_value_t = SPEC_EVAL_EPISODES)]
    pub eval_episodes: u32,
    /// Worker threads (default: the number of cores; with --remote four
    /// per core, since a remote run mostly waits for its round trips).
    #[arg(long, value_parser = super::jobs_parser)]
    pub jobs: Option<usize>,
    /// Run against a running topoq-server daemon at this zenoh endpoint
    /// instead of embedded learners (a build with `--features remote`).
    /// Each run needs a fresh brain of its own, PREFIX-METHOD-I (e.g.
    /// repro-nfq-0), started from its method and seed: --brain-configs
    /// writes their configurations and the daemon command.
    #[arg(long, value_name = "ENDPOINT", conflicts_with = "brain_configs")]
    pub remote: Option<String>,
    /// The first part of the brains' names (with --remote or
    /// --brain-configs).
    #[arg(long, value_name = "PREFIX", default_value = "repro")]
    pub brain_prefix: String,
    /// Write the learner configuration of every run's brain to
    /// DIR/PREFIX-METHOD-I.json (its method and seed S + i), print the
    /// topoq-server command that serves them all, and stop. Give the same
    /// --runs, --seed, --methods, --config and --brain-prefix as the
    /// --remote run.
    #[arg(long, value_name = "DIR")]
    pub brain_configs: Option<PathBuf>,
}

/// Greedy episodes per start and run behind each success rate of
/// `summary.json`, at least, by SPEC.md section 4 (and the default).
pub const SPEC_EVAL_EPISODES: u32 = 50;

pub fn run(args: ReproduceArgs) -> anyhow::Result<()> {
    super::check_count("--runs", args.runs, 1, super::MAX_RUNS)?;
    super::check_count("--trials", args.trials, 1, super::MAX_TRIALS)?;
    super::check_eval_episodes(args.eval_episodes)?;
    check_methods(&args.methods)?;
    // With --brain-configs nothing is evaluated, so there is nothing to warn of.
    if args.eval_episodes < SPEC_EVAL_EPISODES && args.brain_configs.is_none() {
        // summary.json has no key to say so, and its readers expect SPEC's.
        eprintln!(
            "note: summary.json's success rates will come from {} greedy episodes per start and \
             run, fewer than the {SPEC_EVAL_EPISODES} that SPEC.md asks for",
            args.eval_episodes
        );
    }
    let cfg = super::load_experiment_config(args.config.as_deref())?;
    let seed = args.seed.unwrap_or(cfg.learner.seed);
    let jobs = job_list(&args, seed);
    if brains::prepare(
        &args.brain_prefix,
        &run_brains(&cfg, &jobs),
        args.brain_configs.as_deref(),
        args.remote.as_deref(),
        "reproduce",
        "--runs, --seed, --methods, --config and --brain-prefix",
    )? {
        return Ok(());
    }
    // Now, so that an unwritable --out fails before the runs; the files
    // are staged once the results are there.
    super::out_dir(&args.out)?;
    let started = std::time::Instant::now();
    let results = run_all(&cfg, &args, &jobs)?;
    let seconds = started.elapsed().as_secs_f64();
    let out = super::outputs::Outputs::new(&args.out)?;

    fig8(out.staging(), &results)?;
    fig9(out.staging(), &results)?;
    let summary = Summary {
        runs: args.runs as usize,
        trials: args.trials as usize,
        methods: results
            .iter()
            .map(|(m, runs)| (m.clone(), summarise(runs)))
            .collect::<BTreeMap<_, _>>(),
    };
    write_file(
        &out.staging().join("summary.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;
    out.commit(&[])?;
    print_report(&summary, &results, seconds, &cfg.learner.qlearn);
    for f in [
        "fig8.csv",
        "fig8.png",
        "fig9.csv",
        "fig9.png",
        "summary.json",
    ] {
        println!("wrote {}", args.out.join(f).display());
    }
    Ok(())
}

/// Each method at most once: the results, the figures and summary.json
/// are keyed by method, so a repeat would have no place of its own.
fn check_methods(methods: &[Method]) -> anyhow::Result<()> {
    anyhow::ensure!(!methods.is_empty(), "--methods needs at least one method");
    for (i, m) in methods.iter().enumerate() {
        anyhow::ensure!(
            !methods[..i].contains(m),
            "--methods lists {} twice; give each method once",
            m.as_str()
        );
    }
    Ok(())
}

/// One (method, run) pair: its seed and, for --remote, its brain.
struct Job {
    method: Method,
    seed: u64,
    brain: String,
}

/// Every (method, run) pair, method by method: run i of each method uses
/// seed `seed + i` and brain PREFIX-METHOD-i.
fn job_list(args: &ReproduceArgs, seed: u64) -> Vec<Job> {
    let mut jobs = Vec::new();
    for method in &args.methods {
        for i in 0..args.runs as u64 {
            jobs.push(Job {
                method: *method,
                seed: seed.wrapping_add(i),
                brain: brains::name(&args.brain_prefix, method.as_str(), i),
            });
        }
    }
    jobs
}

/// The experiment configuration of one job: the shared one with the
/// job's method and seed.
fn job_config(cfg: &ExperimentConfig, job: &Job) -> ExperimentConfig {
    let mut c = cfg.clone();
    c.learner.method = job.method;
    c.learner.seed = job.seed;
    c
}

/// Each job's brain and the learner configuration it starts from.
fn run_brains(cfg: &ExperimentConfig, jobs: &[Job]) -> Vec<RunBrain> {
    jobs.iter()
        .map(|j| RunBrain {
            name: j.brain.clone(),
            config: job_config(cfg, j).learner,
        })
        .collect()
}

/// Every job in parallel, embedded or against its brain on the daemon.
fn run_all(
    cfg: &ExperimentConfig,
    args: &ReproduceArgs,
    jobs: &[Job],
) -> anyhow::Result<Vec<(String, Vec<RunResult>)>> {
    let bar = super::runs_bar(jobs.len() as u64 * args.trials as u64)?;
    let done = AtomicUsize::new(0);
    let threads = brains::threads(args.jobs, args.remote.is_some());
    let results = super::run_parallel(jobs, threads, |job| {
        let c = job_config(cfg, job);
        let progress = |_: u32, _: &crate::experiment::Episode| bar.inc(1);
        let r = match &args.remote {
            None => {
                train_run(&c, job.seed, args.trials, args.eval_episodes, progress).map(|(r, _)| r)
            }
            Some(endpoint) => {
                brains::remote_run(endpoint, &job.brain, "reproduce", &c.learner, |p| {
                    train_policy(
                        p,
                        &c.sim,
                        job.seed,
                        args.trials,
                        args.eval_episodes,
                        progress,
                    )
                })
            }
        };
        let d = done.fetch_add(1, Ordering::Relaxed) + 1;
        bar.set_message(format!("{d}/{} runs done", jobs.len()));
        r
    });
    bar.finish();
    // The jobs go method by method, `runs` each, and result j is job j's.
    let mut results = results.into_iter();
    args.methods
        .iter()
        .map(|m| {
            let runs = results
                .by_ref()
                .take(args.runs as usize)
                .collect::<anyhow::Result<Vec<_>>>()?;
            Ok((m.as_str().to_string(), runs))
        })
        .collect()
}

/// The results as a markdown table, then the paper's qualitative claims
/// with what this run shows.
fn print_report(s: &Summary, results: &[(String, Vec<RunResult>)], seconds: f64, q: &QLearnConfig) {
    println!();
    println!(
        "{} runs x {} trials per method, {seconds:.1} s",
        s.runs, s.trials
    );
    println!("{}", super::update_rule(q));
    println!();
    // The spans the figures cover: shorter runs have fewer trials.
    let first = s.trials.min(30);
    let early = s.trials.min(100);
    println!("| method | success random | A | B | C | mean steps (random) | trials to 80 % | mean return, first {first} |");
    println!("|---|---|---|---|---|---|---|---|");
    for (m, v) in &s.methods {
        println!(
            "| {m} | {:.2} | {:.2} | {:.2} | {:.2} | {:.1} | {} | {:.3} |",
            v.success_random,
            v.success_a,
            v.success_b,
            v.success_c,
            v.mean_steps_random,
            v.trials_to_80pct.map_or("never".into(), |t| t.to_string()),
            v.mean_return_first_30
        );
    }
    // The table's success is the fit-based reward's, which is what the
    // learners are rewarded for; the geometry says how many are real docks.
    println!();
    println!("| method | geometric success random | A | B | C |");
    println!("|---|---|---|---|---|");
    for (name, runs) in results {
        let mean =
            |f: fn(&RunResult) -> f64| runs.iter().map(f).sum::<f64>() / runs.len().max(1) as f64;
        println!(
            "| {name} | {:.2} | {:.2} | {:.2} | {:.2} |",
            mean(|r| r.random.geometric_success),
            mean(|r| r.a.geometric_success),
            mean(|r| r.b.geometric_success),
            mean(|r| r.c.geometric_success)
        );
    }
    println!();
    for (name, runs) in results {
        let a = crate::report::Agreement::of(runs.iter().flat_map(|r| &r.trials));
        println!("{name}: fit-based reward vs geometric truth, learning trials: {a}");
    }
    let get = |m: &str| s.methods.get(m);
    // Each method's per-trial means, computed once for the claims below.
    let curves: BTreeMap<&str, Curves> = results
        .iter()
        .map(|(name, runs)| (name.as_str(), mean_curves(runs)))
        .collect();
    let early_steps = |m: &str| {
        curves.get(m).map(|c| {
            let n = c.steps.len().min(early);
            c.steps[..n].iter().sum::<f64>() / n.max(1) as f64
        })
    };
    let to_half = |m: &str| curves.get(m).map(|c| trials_to_reach(&c.success, 0.5));
    let pair = get("nfq").zip(get("discrete"));
    let random = get("random");
    println!();
    if pair.is_some() || random.is_some() {
        println!("| the paper's claim | here | holds |");
        println!("|---|---|---|");
    }
    if let Some((n, d)) = pair {
        let yes = |b: bool| if b { "yes" } else { "no" };
        println!(
            "| nf-Q shows a higher mean reinforcement after {first} trials (Fig. 8 left) | {:.3} vs {:.3} | {} |",
            n.mean_return_first_30,
            d.mean_return_first_30,
            yes(n.mean_return_first_30 > d.mean_return_first_30)
        );
        if let (Some(ns), Some(ds)) = (early_steps("nfq"), early_steps("discrete")) {
            println!(
                "| nf-Q's mean trial length rises faster (Fig. 8 right; mean steps, trials 1-{early}) | {ns:.1} vs {ds:.1} | {} |",
                yes(ns > ds)
            );
        }
        let earlier = |a: Option<usize>, b: Option<usize>| match (a, b) {
            (Some(a), Some(b)) => a < b,
            (Some(_), None) => true,
            _ => false,
        };
        let show = |t: Option<usize>| t.map_or("never".to_string(), |t| t.to_string());
        let sooner = earlier(n.trials_to_80pct, d.trials_to_80pct);
        println!(
            "| nf-Q learns docking sooner (trials to 80 % success) | {} vs {} | {} |",
            show(n.trials_to_80pct),
            show(d.trials_to_80pct),
            yes(sooner)
        );
        // When neither reaches 80 %, a lower level still shows which one
        // learns sooner (not a key of summary.json, whose keys SPEC fixes).
        if let (Some(a), Some(b)) = (to_half("nfq"), to_half("discrete")) {
            println!(
                "| ... and to 50 % (first trial the 50-trial average of success reaches 0.5) | {} vs {} | {} |",
                show(a),
                show(b),
                yes(earlier(a, b))
            );
        }
        for (start, a, b) in [
            ("A", n.success_a, d.success_a),
            ("B", n.success_b, d.success_b),
            ("C", n.success_c, d.success_c),
        ] {
            println!(
                "| nf-Q's success from {start} is higher than discrete's (Fig. 9) | {a:.2} vs {b:.2} | {} |",
                yes(a > b)
            );
        }
        println!(
            "| docking is learned within {} trials (greedy success from random starts >= 0.8) | {:.2} | {} |",
            s.trials,
            n.success_random,
            yes(crate::report::reaches(n.success_random, 0.8))
        );
    }
    if let Some(r) = random {
        println!(
            "| random actions rarely dock (< 0.15) | {:.2} | {} |",
            r.success_random,
            if r.success_random < 0.15 { "yes" } else { "no" }
        );
    }
    if pair.is_none() {
        if random.is_some() {
            println!();
        }
        println!(
            "The paper's claims compare nfq with discrete (and random actions with chance), \
             so they need those methods: --methods nfq,discrete,random (the default)."
        );
    }
    println!();
}
