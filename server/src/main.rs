//! `topoq-server`: the learner daemon. Thin: flags, logging, then
//! [`topoq_server::daemon`].

use std::net::SocketAddr;
use std::path::PathBuf;

use clap::Parser;
use topoq_proto::Limits;
use topoq_server::daemon::{self, BrainSpec, Options, ZenohMode};
use tracing_subscriber::EnvFilter;

/// The topoq learner daemon: serves brains over zenoh and HTTP.
#[derive(Parser, Debug)]
#[command(name = "topoq-server", version)]
struct Args {
    /// Zenoh endpoint to listen on (repeatable). Default tcp/127.0.0.1:7447
    /// unless --zenoh-config is given.
    #[arg(long)]
    listen: Vec<String>,
    /// Zenoh endpoint (router or peer) to connect to (repeatable).
    #[arg(long)]
    connect: Vec<String>,
    /// Zenoh json5 configuration file, used unchanged (TLS, usrpwd, ACL).
    #[arg(long)]
    zenoh_config: Option<PathBuf>,
    /// Zenoh mode: peer (default), client (through a router only), or
    /// router (route for robots and other daemons). Overrides the mode of
    /// --zenoh-config.
    #[arg(long, value_enum)]
    mode: Option<ZenohMode>,
    /// Turn zenoh multicast scouting on (off by default).
    #[arg(long)]
    multicast_scouting: bool,
    /// HTTP bind address: an IP and a port (a host name such as localhost
    /// is not resolved).
    #[arg(long, default_value = "127.0.0.1:8080", value_parser = http_addr)]
    http: SocketAddr,
    /// Disable HTTP (so --http cannot be given with it).
    #[arg(long, conflicts_with = "http")]
    no_http: bool,
    /// Directory with one file per brain.
    #[arg(long, default_value = "topoq-state")]
    state_dir: PathBuf,
    /// A brain to serve, NAME or NAME=CONFIG_FILE (JSON LearnerConfig).
    /// Repeatable; with none, `default` is served.
    #[arg(long = "brain")]
    brains: Vec<BrainSpec>,
    /// Bearer token for POST checkpoint/reset; those are off without it.
    #[arg(long, env = "TOPOQ_HTTP_TOKEN", hide_env_values = true)]
    http_token: Option<String>,
    /// Most agents per brain.
    #[arg(long, default_value_t = topoq_proto::limits::DEFAULT_MAX_AGENTS_PER_BRAIN)]
    max_agents: usize,
    /// Largest request payload, bytes.
    #[arg(long, default_value_t = topoq_proto::limits::DEFAULT_MAX_PAYLOAD_BYTES)]
    max_payload: usize,
    /// Most brains this daemon serves (saved ones included).
    #[arg(long, default_value_t = topoq_proto::limits::DEFAULT_MAX_BRAINS)]
    max_brains: usize,
    /// Longest suggestion lifetime, in the receiving agent's steps (a
    /// brain's configuration may set a lower one).
    #[arg(long, default_value_t = topoq_proto::limits::DEFAULT_MAX_SUGGESTION_TTL)]
    max_suggestion_ttl: u32,
    /// Seconds after which a silent agent's session is dropped, even if
    /// its liveliness token lingers.
    #[arg(long, default_value_t = topoq_proto::limits::DEFAULT_IDLE_TIMEOUT.as_secs())]
    idle_timeout: u64,
}

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    use std::io::IsTerminal;
    tracing_subscriber::fmt()
        // Colour codes only where a terminal shows them, not in log files.
        .with_ansi(std::io::stdout().is_terminal())
        .with_env_filter(
            EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| EnvFilter::new("topoq_server=info,zenoh=warn")),
        )
        .init();
    let a = Args::parse();
    let listen = if a.listen.is_empty() && a.zenoh_config.is_none() {
        vec![topoq_proto::DEFAULT_ENDPOINT.to_owned()]
    } else {
        a.listen
    };
    let opts = Options {
        listen,
        connect: a.connect,
        zenoh_config: a.zenoh_config,
        multicast: a.multicast_scouting,
        mode: a.mode,
        http: (!a.no_http).then_some(a.http),
        state_dir: Some(a.state_dir),
        brains: a.brains,
        http_token: a.http_token,
        limits: Limits {
            max_agents_per_brain: a.max_agents,
            max_payload_bytes: a.max_payload,
            max_brains: a.max_brains,
            max_suggestion_ttl: a.max_suggestion_ttl,
            idle_timeout: std::time::Duration::from_secs(a.idle_timeout),
        },
        http_conns: http_conns(),
    };
    let d = match daemon::start(opts).await {
        Ok(d) => d,
        Err(e) => {
            // Once on the terminal; the log gets it too when it goes
            // elsewhere (a file, journald).
            if !std::io::stdout().is_terminal() {
                tracing::error!("{e:#}");
            }
            eprintln!("topoq-server: {e:#}");
            std::process::exit(2);
        }
    };
    tracing::info!("ready");
    daemon::shutdown_signal().await;
    tracing::info!("shutting down: final checkpoint");
    // A second signal while the shutdown waits (for stalled HTTP clients,
    // or a slow disk) ends the process at once. The brain files stay as
    // they were: a save is a rename, never a partial overwrite. (No
    // eprintln: after a hangup stderr may be gone, and its panic would
    // stop the exit.)
    tokio::spawn(async {
        daemon::shutdown_signal().await;
        use std::io::Write;
        let _ = writeln!(
            std::io::stderr(),
            "topoq-server: second signal: exiting without the final checkpoint"
        );
        std::process::exit(130);
    });
    // One line, as at the start, not anyhow's report (with a backtrace
    // when RUST_BACKTRACE is set); logged first, as stderr may be gone.
    if let Err(e) = d.shutdown().await {
        tracing::error!("final checkpoint failed: {e:#}");
        use std::io::Write;
        let _ = writeln!(
            std::io::stderr(),
            "topoq-server: final checkpoint failed: {e:#}"
        );
        std::process::exit(1);
    }
    Ok(())
}

/// `--http`: clap's own message for a host name is only "invalid socket
/// address syntax", which does not say what to give instead.
fn http_addr(s: &str) -> Result<SocketAddr, String> {
    s.parse().map_err(|_| {
        "expected an IP and a port, such as 127.0.0.1:8080 or [::1]:8080 (host names are not resolved)".to_string()
    })
}

/// The HTTP connection cap: 256, or a quarter of the open-files limit
/// where that is lower (but at least 8), so that idle HTTP clients leave
/// descriptors for robots' zenoh links and checkpoint files.
fn http_conns() -> topoq_server::http_conn::ConnLimits {
    let mut limits = topoq_server::http_conn::ConnLimits::default();
    #[cfg(unix)]
    if let Some(files) = daemon::raise_open_files_limit() {
        let quarter = usize::try_from(files / 4).unwrap_or(usize::MAX);
        limits.max = limits.max.min(quarter).max(8);
    }
    limits
}
