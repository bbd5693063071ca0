//! `topoq-sim`: a thin clap dispatcher. Each subcommand is one variant of
//! [`Command`] and one function; `train` and `reproduce` are added later.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};
use topoq_sim::plot::{save_camera_png, save_top_view_png, TopViewEpisode};
use topoq_sim::teacher::{Controller, Geometric, Straight};
use topoq_sim::{DockingEnv, SimConfig, Start};

#[derive(Parser, Debug)]
#[command(
    name = "topoq-sim",
    version,
    about = "The Khepera docking simulator of topoq"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Render the camera view at a start (PNG, upscaled, with fit bars) and
    /// print the fits as JSON; optionally a top view of a scripted episode.
    Render(RenderArgs),
}

#[derive(Args, Debug)]
struct RenderArgs {
    /// Start: random, A, B or C.
    #[arg(long, default_value = "A")]
    start: Start,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Camera PNG to write.
    #[arg(long, default_value = "camera.png")]
    out: PathBuf,
    /// Upscaling factor of the camera image.
    #[arg(long, default_value_t = 8)]
    scale: u32,
    /// Also run a scripted episode and write its top view here.
    #[arg(long)]
    top_view: Option<PathBuf>,
    /// Controller of that episode: straight or teacher.
    #[arg(long, default_value = "teacher")]
    controller: String,
    /// Simulator configuration (JSON); defaults otherwise.
    #[arg(long)]
    config: Option<PathBuf>,
}

fn load_config(path: Option<&PathBuf>) -> anyhow::Result<SimConfig> {
    match path {
        None => Ok(SimConfig::default()),
        Some(p) => {
            let text = std::fs::read_to_string(p)?;
            let cfg: SimConfig = serde_json::from_str(&text)?;
            cfg.validate()?;
            Ok(cfg)
        }
    }
}

fn render(args: RenderArgs) -> anyhow::Result<()> {
    let config = load_config(args.config.as_ref())?;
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
            docked = step.info.outcome == topoq_sim::Outcome::Docked;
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

fn main() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Render(args) => render(args),
    }
}
