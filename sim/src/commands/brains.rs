//! One fresh daemon brain per run, for the multi-run experiments
//! (`reproduce` and `teach`) with `--remote`: a run's numbers are the
//! embedded run's only if its learner starts untrained from the run's
//! configuration and seed, so every run gets a brain of its own,
//! PREFIX-LABEL-I. `--brain-configs DIR` writes their configurations and
//! prints the daemon command that serves them; before any `--remote` run
//! starts, every brain must be served, fresh, and of its method.

use std::path::Path;

use topoq_server::learn::config::LearnerConfig;

use crate::experiment::Policy;
use crate::report::write_file;

/// One run's brain: its name and the learner configuration it must start
/// from.
#[derive(Clone, Debug)]
pub struct RunBrain {
    pub name: String,
    pub config: LearnerConfig,
}

/// The brain of run `i` under `label` (a method, an arm).
pub fn name(prefix: &str, label: &str, i: u64) -> String {
    format!("{prefix}-{label}-{i}")
}

/// What a multi-run command does with `--brain-configs DIR` or
/// `--remote ENDPOINT` before its runs: checks the names, then writes the
/// configurations (and returns `true`: the command is done) or checks
/// that the daemon serves every brain fresh. `command` and `flags` name
/// the `--brain-configs` call that writes them, for the error.
pub fn prepare(
    prefix: &str,
    brains: &[RunBrain],
    configs: Option<&Path>,
    remote: Option<&str>,
    command: &str,
    flags: &str,
) -> anyhow::Result<bool> {
    if configs.is_none() && remote.is_none() {
        return Ok(false);
    }
    check_names(prefix, brains.iter().map(|b| b.name.as_str()))?;
    if let Some(dir) = configs {
        write_configs(brains, dir)?;
        return Ok(true);
    }
    if let Some(endpoint) = remote {
        check_served(endpoint, brains, command, flags)?;
    }
    Ok(false)
}

/// Checks `--brain-prefix` and the names made from it, so that a bad
/// prefix fails before anything is written or run.
fn check_names<'a>(prefix: &str, names: impl IntoIterator<Item = &'a str>) -> anyhow::Result<()> {
    // A name starting with '-' would read as a flag on the daemon's
    // command line.
    anyhow::ensure!(
        prefix.starts_with(|c: char| c.is_ascii_alphanumeric()),
        "--brain-prefix {prefix:?}: must start with a letter or a digit"
    );
    for n in names {
        topoq_proto::BrainId::new(n)
            .map_err(|e| anyhow::anyhow!("--brain-prefix {prefix:?}: {e}"))?;
    }
    Ok(())
}

/// Remote runs in flight per core by default. Measured with `reproduce`
/// at the defaults (21 runs, daemon and simulator on 2 cores): 46.4 s
/// with 2 in flight, 26.5-28.0 s with 8, 26.4 s with all 21, each run a
/// zenoh session and two threads of its own; 8 keeps most of the gain.
const REMOTE_JOBS_PER_CORE: usize = 4;

/// Worker threads of a multi-run command: `--jobs` if given, else four
/// per core with `--remote` (a remote run mostly waits for its round
/// trips), else `None`, the cores.
pub fn threads(jobs: Option<usize>, remote: bool) -> Option<usize> {
    jobs.or_else(|| remote.then(|| REMOTE_JOBS_PER_CORE * super::cores()))
}

/// `--brain-configs DIR`: each brain's learner configuration as the file
/// a daemon's `--brain NAME=FILE` reads, and the command that serves them.
fn write_configs(brains: &[RunBrain], dir: &Path) -> anyhow::Result<()> {
    let dir = super::out_dir(dir)?;
    // The brains must start fresh: a state directory of their own, next
    // to their configurations, which a later serving must not reuse.
    let state = dir.join("state");
    let mut command = format!("topoq-server --state-dir {}", shell_word(&state));
    for b in brains {
        let file = dir.join(format!("{}.json", b.name));
        write_file(&file, serde_json::to_string_pretty(&b.config)?)?;
        command.push_str(&format!(
            " \\\n    --brain {}={}",
            b.name,
            shell_word(&file)
        ));
    }
    if brains.len() > topoq_proto::limits::DEFAULT_MAX_BRAINS {
        command.push_str(&format!(" \\\n    --max-brains {}", brains.len()));
    }
    println!(
        "wrote {} brain configurations to {}",
        brains.len(),
        dir.display()
    );
    let stale = if state.exists() {
        format!(
            " (delete {} first: its brains have learned)",
            state.display()
        )
    } else {
        String::new()
    };
    println!("serve them, fresh{stale}, with\n\n{command}\n");
    Ok(())
}

/// A path as one word of a POSIX shell command: as it is when it holds
/// only characters no shell treats specially, else in single quotes.
fn shell_word(path: &Path) -> String {
    let p = path.display().to_string();
    let plain = |c: char| c.is_ascii_alphanumeric() || "/._-+:@%,=".contains(c);
    if !p.is_empty() && p.chars().all(plain) {
        p
    } else {
        format!("'{}'", p.replace('\'', "'\\''"))
    }
}

/// Every brain must be served, fresh and of its method before any run
/// starts, so a bad daemon fails the command before it writes anything.
/// `command` and `flags` name the `--brain-configs` call that writes
/// these brains' configurations.
#[cfg(feature = "remote")]
fn check_served(
    endpoint: &str,
    brains: &[RunBrain],
    command: &str,
    flags: &str,
) -> anyhow::Result<()> {
    let named: Vec<(String, LearnerConfig)> = brains
        .iter()
        .map(|b| (b.name.clone(), b.config.clone()))
        .collect();
    let missing = crate::remote::missing_brains(endpoint, &named)?;
    anyhow::ensure!(
        missing.is_empty(),
        "{} of the {} brains this run needs are not served at {endpoint} ({}{}): write their \
         configurations with `topoq-sim {command} --brain-configs DIR` and the same {flags}, \
         and start the daemon with the command it prints",
        missing.len(),
        brains.len(),
        missing[..missing.len().min(3)].join(", "),
        if missing.len() > 3 { ", ..." } else { "" }
    );
    Ok(())
}

#[cfg(not(feature = "remote"))]
fn check_served(
    _endpoint: &str,
    _brains: &[RunBrain],
    _command: &str,
    _flags: &str,
) -> anyhow::Result<()> {
    Err(super::no_remote())
}

/// One run on brain `brain` at `endpoint`, as agent `agent`: connects (the
/// brain checked against `config` as `crate::remote::Remote::connect`
/// does), hands the remote policy to `run`, and closes.
#[cfg(feature = "remote")]
pub fn remote_run<R>(
    endpoint: &str,
    brain: &str,
    agent: &str,
    config: &LearnerConfig,
    run: impl FnOnce(&mut dyn Policy) -> anyhow::Result<R>,
) -> anyhow::Result<R> {
    let mut remote = crate::remote::Remote::connect(endpoint, brain, agent, config)?;
    let r = run(&mut remote).map_err(|e| e.context(format!("brain {brain}")))?;
    remote.close()?;
    Ok(r)
}

#[cfg(not(feature = "remote"))]
pub fn remote_run<R>(
    _endpoint: &str,
    _brain: &str,
    _agent: &str,
    _config: &LearnerConfig,
    _run: impl FnOnce(&mut dyn Policy) -> anyhow::Result<R>,
) -> anyhow::Result<R> {
    Err(super::no_remote())
}
