//! `topoq-sim`: a thin clap dispatcher. Each subcommand is one variant of
//! [`Command`] and one module of `topoq_sim::commands`.

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use topoq_sim::commands::{render, reproduce, share, teach, train};

#[derive(Parser, Debug)]
#[command(
    name = "topoq-sim",
    version,
    about = "The Khepera docking simulator of topoq, and the paper's experiments"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Train one learner on the docking task (embedded, no daemon) and
    /// write trials.csv, learning_curve.png and trajectories.png.
    Train(train::TrainArgs),
    /// The paper's comparison: nf-Q, discrete 5x5 and random over several
    /// runs; writes fig8, fig9 and summary.json.
    Reproduce(reproduce::ReproduceArgs),
    /// The teacher experiment: a geometric controller advises nf-Q through
    /// suggestions for the first trials; with and without, over several
    /// seeds; writes teach.json, teach.csv and teach.png.
    Teach(teach::TeachArgs),
    /// Several robots learning at once on one brain, in one arena with a
    /// station each, against one robot alone; writes share.json, share.csv,
    /// share.png and share_arena.png. With --remote: one run of the team on
    /// a daemon's brain (agents robot-0, robot-1, ...), share_remote.csv.
    Share(share::ShareArgs),
    /// Render the camera view at a start (PNG, upscaled, with fit bars) and
    /// print the fits as JSON; optionally a top view of a scripted episode.
    Render(render::RenderArgs),
}

/// Errors are printed as one line of causes, not returned from `main`:
/// that would print `Debug`, with a stack trace when RUST_BACKTRACE is set.
fn main() -> ExitCode {
    let done = match Cli::parse().command {
        Command::Train(args) => train::run(args),
        Command::Reproduce(args) => reproduce::run(args),
        Command::Teach(args) => teach::run(args),
        Command::Share(args) => share::run(args),
        Command::Render(args) => render::run(args),
    };
    match done {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
