//! `topoq`: a small command line for a running `topoq-server`. Thin: every
//! command is one call of the client library.

use clap::{Parser, Subcommand};
use topoq_client::{bench, Client, Mode, Suggestion, Width};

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
    /// Print the brain's Info JSON, with the learners and the brain's
    /// agents present (from their liveliness tokens).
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
    Watch {
        /// Stop after this many events (default: run until interrupted).
        #[arg(long)]
        count: Option<u64>,
    },
    /// Measure the step round trip: agents stepping at once, each with its
    /// own episodes. Prints p50/p99/max in us, steps/s, and the lost,
    /// duplicated and wrong replies, one named figure per line. The steps
    /// learn unless --greedy: point it at a scratch brain.
    Bench {
        #[arg(long, default_value_t = 1)]
        agents: usize,
        /// Steps in all, spread evenly over the agents.
        #[arg(long, default_value_t = 10_000)]
        steps: u64,
        /// Steps per episode (the last one ends it, truncated).
        #[arg(long, default_value_t = 50)]
        episode_len: u64,
        /// Greedy steps: no exploration, no learning, the brain unchanged.
        #[arg(long)]
        greedy: bool,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Reply timeout before a query counts as lost, ms.
        #[arg(long, default_value_t = 2000)]
        timeout_ms: u64,
        /// Print the report as JSON instead of lines.
        #[arg(long)]
        json: bool,
    },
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
        Cmd::Info => {
            let mut info = serde_json::to_value(brain.info().await?)?;
            let present = client.presence(brain.id().as_str()).await?;
            if let Some(o) = info.as_object_mut() {
                o.insert("learners".into(), serde_json::json!(present.learners));
                o.insert("agents".into(), serde_json::json!(present.agents));
            }
            print(&info)
        }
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
        Cmd::Watch { count } => {
            let sub = client
                .session()
                .declare_subscriber(topoq_proto::keyexpr::action_wildcard(brain.id()))
                .await
                .map_err(|e| e.to_string())?;
            let mut seen = 0u64;
            while count.is_none_or(|c| seen < c) {
                let Ok(s) = sub.recv_async().await else { break };
                println!("{}", String::from_utf8_lossy(&s.payload().to_bytes()));
                seen += 1;
            }
            Ok(())
        }
        Cmd::Bench {
            agents,
            steps,
            episode_len,
            greedy,
            seed,
            timeout_ms,
            json,
        } => {
            let o = bench::BenchOptions {
                agents,
                steps,
                episode_len,
                mode: if greedy { Mode::Greedy } else { Mode::Learn },
                seed,
                timeout: std::time::Duration::from_millis(timeout_ms),
                ..bench::BenchOptions::default()
            };
            let r = bench::run(&brain, &o).await?;
            if json {
                print(&r)?;
            } else {
                print!("{}", r.lines());
            }
            if r.errors > 0 {
                Err(format!("{} agent(s) stopped on an error", r.errors).into())
            } else {
                Ok(())
            }
        }
    };
    client.close().await?;
    r
}
