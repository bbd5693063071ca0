//! `topoq-sim render`: the camera view and the fits at a start, to check
//! the vision by eye, and optionally a scripted episode's top view.

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};

use crate::plot::{save_camera_png, save_top_view_png, TopViewEpisode, MAX_CAMERA_SCALE};
use crate::teacher::{Controller, Geometric, Straight};
use crate::{DockingEnv, Start};

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Start: random, A, B or C.
    #[arg(long, default_value = "A")]
    pub start: Start,
    /// Seed of the episode: the station's place, the noise, the gain.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Camera PNG to write.
    #[arg(long, default_value = "camera.png")]
    pub out: PathBuf,
    /// Upscaling factor of the camera image, 1 to 16 (16 makes the default
    /// 64x48 camera 1024 pixels wide).
    #[arg(
        long,
        default_value_t = 8,
        value_parser = clap::value_parser!(u32).range(1..=MAX_CAMERA_SCALE as i64)
    )]
    pub scale: u32,
    /// Also run a scripted episode and write its top view here.
    #[arg(long)]
    pub top_view: Option<PathBuf>,
    /// Controller of that episode (so only with --top-view).
    #[arg(long, value_enum, default_value_t = ControllerArg::Teacher, requires = "top_view")]
    pub controller: ControllerArg,
    /// Experiment configuration (JSON, `{"sim": {...}}`); defaults otherwise.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// The scripted controllers of `--controller`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ControllerArg {
    /// Full speed straight ahead.
    Straight,
    /// The pose-reading geometric teacher.
    Teacher,
}

/// A picture goes into an existing folder: checked for every output before
/// anything is written, so a bad `--top-view` does not leave a lone
/// camera.png behind.
fn check_folder(path: &Path) -> anyhow::Result<()> {
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let cannot = |why: String| anyhow::anyhow!("cannot write {}: {why}", path.display());
    match std::fs::metadata(folder) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => return Err(cannot(format!("{} is not a folder", folder.display()))),
        Err(e) => return Err(cannot(format!("{}: {e}", folder.display()))),
    }
    // The pictures are PNGs; another name would fail only after the
    // drawing, leaving an empty file behind.
    let png = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if !png {
        return Err(cannot(
            "the pictures are PNG files: give a name ending in .png".into(),
        ));
    }
    Ok(())
}

/// Whether two picture paths name the same file, however they are
/// spelt (`a.png`, `./a.png`, `dir/../a.png`): their folders, which
/// exist, are resolved, and the files need not exist yet.
fn same_place(a: &Path, b: &Path) -> bool {
    let place = |p: &Path| {
        let folder = match p.parent() {
            Some(f) if !f.as_os_str().is_empty() => f,
            _ => Path::new("."),
        };
        (
            std::fs::canonicalize(folder).ok(),
            p.file_name().map(|n| n.to_owned()),
        )
    };
    a == b || place(a) == place(b)
}

pub fn run(args: RenderArgs) -> anyhow::Result<()> {
    let config = super::load_quietly(args.config.as_deref())?.sim;
    check_folder(&args.out)?;
    if let Some(path) = &args.top_view {
        check_folder(path)?;
        if same_place(path, &args.out) {
            anyhow::bail!(
                "--top-view and --out are both {}: the top view would replace the camera picture",
                path.display()
            );
        }
    }
    let mut env = DockingEnv::new(config.clone())?;
    let obs = env.reset(args.seed, args.start)?;
    let fits = env.fits();
    save_camera_png(env.render(), Some(&fits), args.scale, &args.out)?;
    println!(
        "{}",
        serde_json::json!({
            "start": args.start.name(),
            "seed": args.seed,
            "fits": fits,
            "observation": obs.0,
            "pose": env.pose(),
            "station": env.station(),
            "camera_png": args.out,
        })
    );
    if let Some(path) = args.top_view {
        let mut controller: Box<dyn Controller> = match args.controller {
            ControllerArg::Straight => Box::new(Straight),
            ControllerArg::Teacher => Box::new(Geometric::default()),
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
