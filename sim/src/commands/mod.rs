//! The subcommands of `topoq-sim`, one file each; `main.rs` only parses
//! the command line and dispatches here.

pub mod render;
pub mod reproduce;
pub mod train;

use std::path::{Path, PathBuf};

use crate::experiment::ExperimentConfig;

/// Loads an experiment configuration file (JSON: `{"learner": {...},
/// "sim": {...}}`, both partial), or the defaults. Both halves are
/// validated here, so a bad file fails before any work starts.
pub fn load_experiment_config(path: Option<&Path>) -> anyhow::Result<ExperimentConfig> {
    let cfg = match path {
        None => ExperimentConfig::default(),
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| anyhow::anyhow!("cannot read {}: {e}", p.display()))?;
            serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?
        }
    };
    cfg.learner.validate()?;
    cfg.sim.validate()?;
    Ok(cfg)
}

/// Creates the output folder.
pub fn out_dir(dir: &Path) -> anyhow::Result<PathBuf> {
    std::fs::create_dir_all(dir)
        .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", dir.display()))?;
    Ok(dir.to_path_buf())
}
