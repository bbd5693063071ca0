//! `topoq-sim render`: the camera view and the fits at a start, to check
//! the vision by eye, and optionally a scripted episode's top view.

use std::path::PathBuf;

use clap::Args;

use crate::plot::{save_camera_png, save_top_view_png, TopViewEpisode};
use crate::teacher::{Controller, Geometric, Straight};
use crate::{DockingEnv, Start};

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Start: random, A, B or C.
    #[arg(long, default_value = "A")]
    pub start: Start,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Camera PNG to write.
    #[arg(long, default_value = "camera.png")]
    pub out: PathBuf,
    /// Upscaling factor of the camera image.
    #[arg(long, default_value_t = 8)]
    pub scale: u32,
    /// Also run a scripted episode and write its top view here.
    #[arg(long)]
    pub top_view: Option<PathBuf>,
    /// Controller of that episode: straight or teacher.
    #[arg(long, default_value = "teacher")]
    pub controller: String,
    /// Experiment configuration (JSON, `{"sim": {...}}`); defaults otherwise.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

pub fn run(args: RenderArgs) -> anyhow::Result<()> {
    let config = super::load_experiment_config(args.config.as_deref())?.sim;
    let mut env = DockingEnv::new(config.clone())?;
    let obs = env.reset(args.seed, args.start)?;
    let fits = env.fits();
    save_camera_png(env.render(), Some(&fits), args.scale, &args.out)?;
    println!(
        "{}",
        serde_json::json!({
            "start": format!("{:?}", args.start),
            "seed": args.seed,
            "fits": fits,
            "observation": obs.0,
            "pose": env.pose(),
            "station": env.station(),
            "camera_png": args.out,
        })
    );
    if let Some(path) = args.top_view {
        let mut controller: Box<dyn Controller> = match args.controller.as_str() {
            "straight" => Box::new(Straight),
            "teacher" => Box::new(Geometric::default()),
            other => anyhow::bail!("unknown controller `{other}` (straight or teacher)"),
        };
        let mut docked = false;
        while !env.is_done() {
            let step = env.step(&controller.act(&env))?;
            docked = step.info.outcome == crate::Outcome::Docked;
        }
        let episode = TopViewEpisode {
            station: env.station(),
            trajectory: env.trajectory().to_vec(),
            docked,
        };
        save_top_view_png(&config, &[episode], 10, &path)?;
        println!(
            "{}",
            serde_json::json!({"top_view_png": path, "steps": env.steps(), "docked": docked})
        );
    }
    Ok(())
}
