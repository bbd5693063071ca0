//! `topoq`: a small command line for a running `topoq-server`. Thin: every
//! command is one call of the client library.
//!
//! Errors go to stderr as `error: <message>` with exit status 1 (2 for a
//! bad command line, from clap). Output to a closed pipe (`topoq maps |
//! head -c 400`) ends the command quietly with status 0.

use std::io::Write;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use topoq_client::{bench, Brain, Client, Error, Mode, Suggestion, Width};
use topoq_proto::{AgentId, BrainId, DEFAULT_ENDPOINT};

#[derive(Parser)]
#[command(name = "topoq", version, about = "Talk to a topoq-server over zenoh")]
struct Cli {
    /// Zenoh endpoint of the daemon or a router [default:
    /// tcp/127.0.0.1:7447, or the --zenoh-config file's endpoints].
    #[arg(long, short = 'e', global = true)]
    connect: Option<String>,
    /// A zenoh json5 configuration file for the session, for TLS or
    /// user/password (e.g. server/config/robot-tls.json5); -e, if given,
    /// replaces its connect endpoints.
    #[arg(long, global = true)]
    zenoh_config: Option<std::path::PathBuf>,
    /// Brain name.
    #[arg(long, short = 'b', default_value = "default", global = true, value_parser = brain_id)]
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
    ///
    /// The agent's session on the daemon lasts only while this command
    /// runs: it ends when the command exits (its liveliness token goes).
    Step {
        /// The sensor values, comma separated, all finite.
        #[arg(
            long,
            required = true,
            value_delimiter = ',',
            allow_hyphen_values = true,
            value_parser = finite
        )]
        sensors: Vec<f64>,
        /// The agent's id (its session ends when this command exits).
        #[arg(long, value_parser = agent_id)]
        agent: String,
        /// A greedy step: no exploration, and nothing learned from it.
        #[arg(long)]
        greedy: bool,
    },
    /// Publish a suggestion to one agent (or all with no --agent); fire
    /// and forget, see --help.
    ///
    /// A suggestion is a zenoh put: the daemon sends no reply, so this
    /// command succeeds once the suggestion is published. Checked here
    /// before sending: finite values, width > 0, ttl >= 1, and one --center
    /// value per action axis of the brain (from its info, which also shows
    /// that a daemon serves the brain). The daemon checks the rest
    /// (magnitudes, the width against its cells, ttl within its limit, 100
    /// by default) and refuses a bad suggestion silently: it logs the
    /// refusal and counts it in topoq_suggestions_rejected_total (HTTP
    /// /metrics).
    ///
    /// With --agent X, the suggestion shapes X's next decisions. If X has
    /// no session (it has not stepped yet, or its process exited, as after
    /// a one-shot `topoq step --agent X`), the daemon holds the suggestion
    /// for the first step of X's next session, until the idle timeout
    /// drops it; so a mistyped name is held too, not refused. Without
    /// --agent, a suggestion while no agent has a session reaches nobody:
    /// the daemon counts it in topoq_suggestions_unheard_total.
    Suggest {
        /// The receiving agent; every agent with a session when absent.
        #[arg(long, value_parser = agent_id)]
        agent: Option<String>,
        /// The suggested action, one value per action axis, in axis units.
        #[arg(
            long,
            required = true,
            value_delimiter = ',',
            allow_hyphen_values = true,
            value_parser = finite
        )]
        center: Vec<f64>,
        /// Blob width in action units, the same on every axis (> 0).
        #[arg(long, default_value_t = 0.1, allow_hyphen_values = true, value_parser = positive)]
        width: f64,
        /// Positive excites the field there, negative inhibits.
        #[arg(long, allow_hyphen_values = true, value_parser = finite)]
        gain: f64,
        /// The receiving agent's decisions the suggestion lives for (>= 1).
        #[arg(long, default_value_t = 1, allow_hyphen_values = true, value_parser = ttl_steps)]
        ttl: u32,
        /// Who suggests: the message's `source` field.
        #[arg(long, default_value = "topoq-cli")]
        source: String,
    },
    /// Print every ActionEvent of the brain, one JSON per line.
    Watch {
        /// Stop after this many events (default: run until interrupted).
        #[arg(long, allow_hyphen_values = true)]
        count: Option<u64>,
    },
    /// Measure the step round trip: agents stepping at once, each with its
    /// own episodes. Prints p50/p99/max in us, steps/s, and the lost,
    /// duplicated and wrong replies, one named figure per line. The steps
    /// learn unless --greedy: point it at a scratch brain.
    Bench {
        /// Agents stepping at once, each with its own session (a daemon
        /// takes up to its --max-agents per brain, 1024 by default).
        #[arg(long, default_value_t = 1, allow_hyphen_values = true, value_parser = agent_count)]
        agents: usize,
        /// Steps in all, spread evenly over the agents.
        #[arg(long, default_value_t = 10_000, allow_hyphen_values = true, value_parser = one_or_more)]
        steps: u64,
        /// Steps per episode, at least 2 (a first step, and the last one,
        /// which ends it, truncated).
        #[arg(long, default_value_t = 50, allow_hyphen_values = true, value_parser = episode_len)]
        episode_len: u64,
        /// Greedy steps: no exploration, no learning, the brain unchanged.
        #[arg(long)]
        greedy: bool,
        /// Seed of the agents' random sensors and rewards (agent i uses
        /// seed + i); episode ids come from the clock.
        #[arg(long, default_value_t = 1, allow_hyphen_values = true)]
        seed: u64,
        /// Reply timeout before a query counts as lost, ms.
        #[arg(long, default_value_t = 2000, allow_hyphen_values = true, value_parser = one_or_more)]
        timeout_ms: u64,
        /// Print the report as JSON instead of lines.
        #[arg(long)]
        json: bool,
    },
}

fn finite(s: &str) -> Result<f64, String> {
    let x: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number"))?;
    if x.is_finite() {
        Ok(x)
    } else {
        Err(format!("{s} is not a finite number"))
    }
}

fn positive(s: &str) -> Result<f64, String> {
    let x = finite(s)?;
    if x > 0.0 {
        Ok(x)
    } else {
        Err(format!("{s} is not above 0"))
    }
}

fn at_least(s: &str, min: u64) -> Result<u64, String> {
    let n: u64 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a whole number"))?;
    if n < min {
        Err(format!("must be at least {min}, got {n}"))
    } else {
        Ok(n)
    }
}

fn one_or_more(s: &str) -> Result<u64, String> {
    at_least(s, 1)
}

fn agent_count(s: &str) -> Result<usize, String> {
    let n = at_least(s, 1)?;
    let max = topoq_client::bench::MAX_AGENTS;
    usize::try_from(n)
        .ok()
        .filter(|n| *n <= max)
        .ok_or_else(|| format!("must be at most {max}, got {n}"))
}

fn ttl_steps(s: &str) -> Result<u32, String> {
    u32::try_from(at_least(s, 1)?).map_err(|_| format!("{s} is too large"))
}

fn episode_len(s: &str) -> Result<u64, String> {
    at_least(s, 2).map_err(|e| format!("{e}: an episode is a first step and an ending step"))
}

fn agent_id(s: &str) -> Result<String, String> {
    AgentId::new(s)
        .map(|_| s.to_owned())
        .map_err(|e| e.to_string())
}

fn brain_id(s: &str) -> Result<String, String> {
    BrainId::new(s)
        .map(|_| s.to_owned())
        .map_err(|e| e.to_string())
}

/// Why a command did not finish normally.
enum Failure {
    /// stdout was closed by its reader (`| head`): end quietly.
    StdoutClosed,
    Client(Error),
    Other(String),
}

impl From<Error> for Failure {
    fn from(e: Error) -> Self {
        Failure::Client(e)
    }
}

/// Writes to stdout and flushes, telling a closed pipe from other errors.
fn out(text: &str) -> Result<(), Failure> {
    let mut o = std::io::stdout().lock();
    o.write_all(text.as_bytes())
        .and_then(|()| o.flush())
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::BrokenPipe => Failure::StdoutClosed,
            _ => Failure::Other(format!("cannot write to stdout: {e}")),
        })
}

fn print<T: serde::Serialize>(v: &T) -> Result<(), Failure> {
    let mut s = serde_json::to_string(v).map_err(|e| Failure::Other(e.to_string()))?;
    s.push('\n');
    out(&s)
}

/// The message for a failure, in words, naming what was asked of whom.
fn message(f: &Failure, endpoint: &str, brain: &str) -> String {
    match f {
        Failure::StdoutClosed => "stdout closed".into(),
        Failure::Other(m) => m.clone(),
        Failure::Client(Error::Timeout {
            key,
            attempts,
            timeout,
        }) => format!(
            "no daemon answered for brain `{brain}` at {endpoint} within {} (nothing replied to {key}); \
             check that topoq-server runs, is reachable at {endpoint}, and serves brain `{brain}` \
             (topoq-server --brain {brain})",
            topoq_client::wait_text(*timeout, *attempts)
        ),
        Failure::Client(e) => e.to_string(),
    }
}

#[tokio::main]
async fn main() -> ExitCode {
    let cli = Cli::parse();
    let endpoint = match (&cli.connect, &cli.zenoh_config) {
        (Some(ep), _) => ep.clone(),
        (None, Some(file)) => format!("the endpoints of {}", file.display()),
        (None, None) => DEFAULT_ENDPOINT.to_owned(),
    };
    let brain = cli.brain.clone();
    match run(cli).await {
        Ok(()) | Err(Failure::StdoutClosed) => ExitCode::SUCCESS,
        Err(f) => {
            // Nothing more to do if stderr is closed too.
            let _ = writeln!(
                std::io::stderr(),
                "error: {}",
                message(&f, &endpoint, &brain)
            );
            ExitCode::FAILURE
        }
    }
}

/// The session: from the configuration file if one is given, with `-e`
/// replacing its endpoints, else a plain peer on `-e`.
async fn open(cli: &Cli) -> Result<Client, Failure> {
    let Some(file) = &cli.zenoh_config else {
        let ep = cli.connect.as_deref().unwrap_or(DEFAULT_ENDPOINT);
        return Ok(Client::connect(ep).await?);
    };
    let bad = |e: &dyn std::fmt::Display| {
        let e = topoq_proto::plain_zenoh_error(&e.to_string());
        Failure::Other(format!("{}: {e}", file.display()))
    };
    topoq_proto::limits::check_config_file(file).map_err(Failure::Other)?;
    let mut config = zenoh::Config::from_file(file).map_err(|e| bad(&e))?;
    if let Some(ep) = &cli.connect {
        topoq_client::check_endpoint(ep)?;
        let eps = serde_json::to_string(&[ep]).map_err(|e| bad(&e))?;
        config
            .insert_json5("connect/endpoints", &eps)
            .map_err(|e| bad(&e))?;
    }
    // zenoh's own words ("timeout", "Unable to connect to any of [..]")
    // do not say that it is the file's mode and endpoints at fault.
    Client::with_config(config).await.map_err(|e| match e {
        Error::Zenoh(m) => Failure::Other(format!(
            "{}: zenoh opened no session: {m} (in client mode it needs a router answering at \
             the file's connect endpoints, or -e ENDPOINT; check that the router or daemon runs \
             and that ROUTER_HOST-style placeholders are filled in)",
            file.display(),
            m = m.trim_end()
        )),
        e => e.into(),
    })
}

async fn run(cli: Cli) -> Result<(), Failure> {
    let client = open(&cli).await?;
    let r = match client.brain(&cli.brain) {
        Ok(brain) => command(&client, &brain, cli.cmd).await,
        Err(e) => Err(e.into()),
    };
    let closed = closed_within(client.close()).await;
    r?;
    Ok(closed?)
}

/// How long a command waits for its session (or agent) to close before it
/// exits anyway.
const CLOSE_WAIT: std::time::Duration = std::time::Duration::from_secs(1);

/// A close that waits for a stopped or half-connected peer (zenoh gives
/// an open handshake 10 s) would keep the command running long after the
/// wait its error names; the process's exit closes the sockets anyway.
async fn closed_within(
    close: impl std::future::Future<Output = topoq_client::Result<()>>,
) -> topoq_client::Result<()> {
    tokio::time::timeout(CLOSE_WAIT, close)
        .await
        .unwrap_or(Ok(()))
}

async fn command(client: &Client, brain: &Brain, cmd: Cmd) -> Result<(), Failure> {
    match cmd {
        Cmd::Info => {
            let mut info = serde_json::to_value(brain.info().await?)
                .map_err(|e| Failure::Other(e.to_string()))?;
            let present = client.presence(brain.id().as_str()).await?;
            if let Some(o) = info.as_object_mut() {
                o.insert("learners".into(), serde_json::json!(present.learners));
                o.insert("agents".into(), serde_json::json!(present.agents));
                o.insert("serving".into(), serde_json::json!(present.serving));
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
            let r = match a.step(&sensors, None).await {
                Ok(reply) => print(&reply),
                Err(e) => Err(e.into()),
            };
            let closed = closed_within(a.close()).await;
            r?;
            Ok(closed?)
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
            topoq_client::check_suggestion(&s)?;
            // The put gets no answer; the brain's info shows that a daemon
            // serves the brain and gives its action axes.
            let info = brain.info().await?;
            if s.center.len() != info.axes.len() {
                let names: Vec<&str> = info.axes.iter().map(|a| a.name.as_str()).collect();
                return Err(Failure::Other(format!(
                    "--center has {} value(s); brain `{}` has {} action axes ({}): give one value per axis",
                    s.center.len(),
                    brain.id(),
                    info.axes.len(),
                    names.join(", ")
                )));
            }
            brain.suggest(agent.as_deref(), &s).await?;
            let _ = writeln!(
                std::io::stderr(),
                "suggestion published for {}; the daemon sends no reply: it logs a refusal and counts it \
                 in topoq_suggestions_rejected_total (for an agent without a session it holds the suggestion \
                 until that agent's first step; for every agent while none has a session, it counts it in \
                 topoq_suggestions_unheard_total)",
                agent.as_deref().unwrap_or("every agent")
            );
            Ok(())
        }
        Cmd::Watch { count } => {
            let sub = client
                .session()
                .declare_subscriber(topoq_proto::keyexpr::action_wildcard(brain.id()))
                .await
                .map_err(|e| Error::Zenoh(e.to_string()))?;
            // Events carry no answer; the brain's info (asked after
            // subscribing, so no event is missed) shows that a daemon
            // serves the brain, or names what is missing.
            brain.info().await?;
            // Nor does silence: the serving daemons' liveliness tokens say
            // when the last of them has gone, so that watch ends instead
            // of waiting for events that cannot come.
            let gone = client
                .session()
                .liveliness()
                .declare_subscriber(topoq_proto::keyexpr::learners_wildcard())
                .await
                .map_err(|e| Error::Zenoh(e.to_string()))?;
            let mut serving: Vec<String> = client
                .learners()
                .await?
                .into_iter()
                .filter(|l| l.brains.contains(brain.id()))
                .map(|l| l.learner.to_string())
                .collect();
            let mut seen = 0u64;
            while count.is_none_or(|c| seen < c) {
                tokio::select! {
                    s = sub.recv_async() => {
                        let Ok(s) = s else { break };
                        let mut line = String::from_utf8_lossy(&s.payload().to_bytes()).into_owned();
                        line.push('\n');
                        out(&line)?;
                        seen += 1;
                    }
                    t = gone.recv_async() => {
                        let Ok(t) = t else { break };
                        if t.kind() != zenoh::sample::SampleKind::Delete {
                            continue;
                        }
                        let Ok(id) = topoq_proto::keyexpr::parse_learner_token(t.key_expr().as_str()) else {
                            continue;
                        };
                        let before = serving.len();
                        serving.retain(|l| l != id.as_str());
                        if serving.len() < before && serving.is_empty() {
                            return Err(Failure::Other(format!(
                                "the daemon serving brain `{}` has gone (its learner token \
                                 {id} ended): no more events will come",
                                brain.id()
                            )));
                        }
                    }
                }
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
            let r = bench::run(brain, &o).await?;
            if json {
                print(&r)?;
            } else {
                out(&r.lines())?;
            }
            if r.errors > 0 {
                Err(Failure::Other(format!(
                    "{} agent(s) stopped on an error; the first: {}",
                    r.errors,
                    r.first_error.as_deref().unwrap_or("?")
                )))
            } else {
                Ok(())
            }
        }
    }
}
