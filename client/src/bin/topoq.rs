//! `topoq`: a small command line for a running `topoq-server`. Thin: every
//! command is one call of the client library.

use clap::{Parser, Subcommand};
use topoq_client::{Client, Mode, Suggestion, Width};

#[derive(Parser)]
#[command(name = "topoq", version, about = "Talk to a topoq-server over zenoh")]
struct Cli {
    /// Zenoh endpoint of the daemon or a router.
    #[arg(long, short = 'e', default_value = "tcp/127.0.0.1:7447", global = true)]
    connect: String,
    /// Brain name.
    #[arg(long, short = 'b', default_value = "default", global = true)]
    brain: String,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Print the brain's Info JSON.
    Info,
    /// Print the Q-map snapshot JSON.
    Maps,
    /// Start a new episode for an agent (seq 0) and print the reply.
    Step {
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        sensors: Vec<f64>,
        #[arg(long)]
        agent: String,
        #[arg(long)]
        greedy: bool,
    },
    /// Publish a suggestion to one agent (or all with no --agent).
    Suggest {
        #[arg(long)]
        agent: Option<String>,
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        center: Vec<f64>,
        #[arg(long, default_value_t = 0.1)]
        width: f64,
        #[arg(long, allow_hyphen_values = true)]
        gain: f64,
        #[arg(long, default_value_t = 1)]
        ttl: u32,
        #[arg(long, default_value = "topoq-cli")]
        source: String,
    },
    /// Print every ActionEvent of the brain, one JSON per line.
    Watch,
}

fn print<T: serde::Serialize>(v: &T) -> Result<(), Box<dyn std::error::Error>> {
    println!("{}", serde_json::to_string(v)?);
    Ok(())
}

#[tokio::main]
async fn main() -> Result<(), Box<dyn std::error::Error>> {
    let cli = Cli::parse();
    let client = Client::connect(&cli.connect).await?;
    let brain = client.brain(&cli.brain)?;
    let r = match cli.cmd {
        Cmd::Info => print(&brain.info().await?),
        Cmd::Maps => print(&brain.maps().await?),
        Cmd::Step {
            sensors,
            agent,
            greedy,
        } => {
            let mut a = brain.agent(&agent).await?;
            if greedy {
                a.set_mode(Mode::Greedy);
            }
            let r = print(&a.step(&sensors, None).await?);
            a.close().await?;
            r
        }
        Cmd::Suggest {
            agent,
            center,
            width,
            gain,
            ttl,
            source,
        } => {
            let s = Suggestion {
                v: topoq_client::Version,
                source,
                center,
                width: Width::Uniform(width),
                gain,
                ttl_steps: ttl,
            };
            brain.suggest(agent.as_deref(), &s).await?;
            Ok(())
        }
        Cmd::Watch => {
            let key = format!("topoq/v1/{}/action/*", brain.id());
            let sub = client
                .session()
                .declare_subscriber(key)
                .await
                .map_err(|e| e.to_string())?;
            while let Ok(s) = sub.recv_async().await {
                println!("{}", String::from_utf8_lossy(&s.payload().to_bytes()));
            }
            Ok(())
        }
    };
    client.close().await?;
    r
}
