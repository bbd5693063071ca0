//! The Khepera docking simulator of the paper's experiments (SPEC.md §3).
//!
//! One concern per module: [`config`] (all parameters), [`geometry`] (walls,
//! rays, disc collision), [`world`] (arena, station, station frame),
//! [`camera`] (ray-cast rendering), [`vision`] (opponent colours, masks,
//! fits), [`reward`] (the paper's reward and the geometric truth), [`env`]
//! (the Gymnasium-style environment), [`arena`] (several robots, each with
//! its own station, in one arena), [`teacher`] (scripted controllers),
//! [`plot`] (PNG output of the camera view and the top view), [`charts`]
//! (the Fig. 8 and Fig. 9 charts), [`experiment`] (episodes and training
//! runs of a learner), [`report`] (the CSV, JSON and tables the runs
//! write), `remote` (the same runs against a daemon, with the `remote`
//! feature) and [`commands`] (the subcommands of `topoq-sim`).

pub mod arena;
pub mod camera;
pub mod charts;
pub mod commands;
pub mod config;
pub mod env;
pub mod experiment;
pub mod geometry;
pub mod plot;
#[cfg(feature = "remote")]
pub mod remote;
pub mod report;
pub mod reward;
pub mod teacher;
pub mod vision;
pub mod world;

pub use camera::RgbImage;
pub use config::{ConfigError, SimConfig};
pub use env::{DockingEnv, EnvError, Info, Observation, Start, StartFailures, Step};
pub use reward::Outcome;
pub use vision::Fits;
pub use world::{Pose, StationPose};
