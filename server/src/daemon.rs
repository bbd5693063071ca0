//! Putting the daemon together: brains (from files and flags), the zenoh
//! session and its declarations, the HTTP server, the saver thread, and an
//! orderly shutdown with a final checkpoint.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{anyhow, bail, Context};
use tokio::sync::oneshot;
use tokio::task::JoinHandle;
use topoq_proto::{keyexpr, BrainId, Id, Limits};
use zenoh::Session;

use crate::brain::{Brain, Registry};
use crate::dashboard::Presence;
use crate::learn::config::LearnerConfig;
use crate::learn::learner::{AnyLearner, Learner};
use crate::metrics::{Metrics, Queue};
use crate::persist::{self, Persister, StateLock};
use crate::{http, zenoh_io};

/// `--brain NAME[=CONFIG_FILE]`: a brain and the JSON `LearnerConfig` it
/// starts from (docking defaults when absent).
#[derive(Debug, Clone, PartialEq)]
pub struct BrainSpec {
    pub name: BrainId,
    pub config: Option<PathBuf>,
}

impl std::str::FromStr for BrainSpec {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (name, cfg) = match s.split_once('=') {
            // `NAME=` (a variable that expanded to nothing) would be read as
            // a file named "", reported as `cannot read : ...`.
            Some((n, "")) => {
                return Err(format!(
                    "`{n}=` gives no configuration file: write NAME=FILE, or NAME alone for \
                     the docking defaults"
                ))
            }
            Some((n, c)) => (n, Some(PathBuf::from(c))),
            None => (s, None),
        };
        let name = BrainId::new(name).map_err(|e| e.to_string())?;
        Ok(BrainSpec { name, config: cfg })
    }
}

/// Everything the daemon needs to start.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Zenoh listen endpoints, added to the configuration.
    pub listen: Vec<String>,
    pub connect: Vec<String>,
    /// Zenoh's own json5 configuration, used as is.
    pub zenoh_config: Option<PathBuf>,
    /// Multicast scouting (off unless asked for; ignored with a config file).
    pub multicast: bool,
    /// HTTP bind address; `None` turns HTTP off.
    pub http: Option<SocketAddr>,
    /// State directory; `None` turns persistence off.
    pub state_dir: Option<PathBuf>,
    pub brains: Vec<BrainSpec>,
    pub http_token: Option<String>,
    pub limits: Limits,
    /// Zenoh mode: `peer` (default), `client` (through a router only) or
    /// `router` (the daemon routes for robots and other daemons too).
    /// `None` keeps the configuration file's mode, or peer.
    pub mode: Option<ZenohMode>,
    /// HTTP connections at once, and how long one may stay silent.
    pub http_conns: crate::http_conn::ConnLimits,
}

/// The zenoh role of the daemon's session.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ZenohMode {
    Peer,
    Client,
    Router,
}

impl ZenohMode {
    fn as_str(self) -> &'static str {
        match self {
            ZenohMode::Peer => "peer",
            ZenohMode::Client => "client",
            ZenohMode::Router => "router",
        }
    }
}

/// Builds the zenoh configuration: the file if given (plus explicit
/// `--listen`/`--connect`), else a peer with multicast scouting as asked.
pub fn zenoh_config(o: &Options) -> anyhow::Result<zenoh::Config> {
    let z = |e: zenoh::Error| anyhow!("zenoh configuration: {}", zen(e));
    let mut c = match &o.zenoh_config {
        Some(p) => {
            topoq_proto::limits::check_config_file(p).map_err(|e| anyhow!("{e}"))?;
            zenoh::Config::from_file(p)
                .map_err(|e| anyhow!("zenoh configuration {}: {}", p.display(), zen(e)))?
        }
        None => {
            let mut c = zenoh::Config::default();
            c.insert_json5("mode", "\"peer\"").map_err(z)?;
            c.insert_json5(
                "scouting/multicast/enabled",
                if o.multicast { "true" } else { "false" },
            )
            .map_err(z)?;
            // A router passes on other sessions' messages, maps replies of
            // any size among them: it keeps zenoh's limit.
            if o.mode != Some(ZenohMode::Router) {
                let most = max_message_size(o.limits.max_payload_bytes);
                c.insert_json5("transport/link/rx/max_message_size", &most.to_string())
                    .map_err(z)?;
            }
            c
        }
    };
    if let Some(m) = o.mode {
        c.insert_json5("mode", &format!("\"{}\"", m.as_str()))
            .map_err(z)?;
    }
    for ep in o.listen.iter().chain(&o.connect) {
        check_endpoint(ep)?;
    }
    if !o.listen.is_empty() {
        c.insert_json5("listen/endpoints", &serde_json::to_string(&o.listen)?)
            .map_err(z)?;
    }
    if !o.connect.is_empty() {
        c.insert_json5("connect/endpoints", &serde_json::to_string(&o.connect)?)
            .map_err(z)?;
    }
    Ok(c)
}

/// The largest message zenoh takes in for a peer or client daemon, when
/// no `--zenoh-config` file says otherwise: zenoh's own default is 1 GiB,
/// all of it in memory before the daemon can see that a step's payload is
/// over `--max-payload`. Up to this (16 times `--max-payload`, and at
/// least 64 MiB, so that a peer brokering for others still passes a large
/// brain's maps reply) a message reaches the daemon and is answered
/// `too_large`; anything larger zenoh drops unanswered.
pub fn max_message_size(max_payload: usize) -> usize {
    max_payload.saturating_mul(16).max(64 << 20)
}

/// A zenoh error as a user should read it: without zenoh's source paths.
fn zen(e: impl std::fmt::Display) -> String {
    topoq_proto::plain_zenoh_error(&e.to_string())
}

/// Zenoh's own parse error names its source file and line; a user who
/// typed `--connect 127.0.0.1:7447` needs the expected form instead.
fn check_endpoint(ep: &str) -> anyhow::Result<()> {
    ep.parse::<zenoh::config::EndPoint>()
        .map_err(|_| anyhow!("{}", topoq_proto::bad_endpoint(ep)))?;
    match topoq_proto::endpoint_problem(ep) {
        Some(problem) => bail!("{problem}"),
        None => Ok(()),
    }
}

fn read_config(path: &Path) -> anyhow::Result<LearnerConfig> {
    let text = crate::persist::read_config_file(path)?;
    let cfg: LearnerConfig = crate::persist::parse_config(&text)
        .map_err(|e| anyhow!("{e}"))
        .with_context(|| {
            // `topoq-sim --config` files nest the learner's part: the likeliest
            // wrong file, and serde's "unknown field `learner`" does not say so.
            let nested = serde_json::from_slice::<serde_json::Value>(&text)
                .is_ok_and(|v| v.get("learner").is_some());
            let hint = if nested {
                " (this looks like a topoq-sim --config file: give the daemon the object under \
             its \"learner\" key, in a file of its own)"
            } else {
                ""
            };
            format!("{}: not a learner configuration{hint}", path.display())
        })?;
    cfg.validate().with_context(|| path.display().to_string())?;
    Ok(cfg)
}

/// The brains to serve: every file in the state directory, then each
/// `--brain` not already loaded, then `default` when no `--brain` is given
/// (unless the directory held it).
pub fn load_brains(o: &Options) -> anyhow::Result<Registry> {
    let mut reg = Registry::new(o.limits);
    let loaded = match &o.state_dir {
        Some(d) => persist::load_all(d)?,
        None => Vec::new(),
    };
    let mut saved_configs = std::collections::HashMap::new();
    for (id, l, record) in loaded {
        tracing::info!(brain = %id, "loaded from the state directory");
        saved_configs.insert(id.clone(), l.config().clone());
        let brain = Brain::new(id, l, &o.limits);
        brain.restore(record);
        reg.insert(brain).map_err(|e| {
            anyhow!(
                "{e}: the state directory holds more saved brains than that (saved brains \
                 count; raise --max-brains, or move brain files out of the directory)"
            )
        })?;
    }
    let mut specs = o.brains.clone();
    for (i, spec) in specs.iter().enumerate() {
        if specs[..i].iter().any(|s| s.name == spec.name) {
            bail!(
                "--brain {} is given twice: a brain has one configuration",
                spec.name
            );
        }
    }
    if specs.is_empty() && !reg.contains("default") {
        specs.push(BrainSpec {
            name: BrainId::default_brain(),
            config: None,
        });
    }
    if let Some(dir) = &o.state_dir {
        let names = reg.brains().map(|b| b.id.clone());
        let names: Vec<BrainId> = names.chain(specs.iter().map(|s| s.name.clone())).collect();
        check_file_names(dir, &names)?;
    }
    for spec in specs {
        // The file is read and checked even when saved state wins: a
        // mistyped path or a broken file must not pass unnoticed until the
        // day the state is reset.
        let cfg = match &spec.config {
            Some(p) => read_config(p).with_context(|| format!("--brain {}", spec.name))?,
            None => LearnerConfig::default(),
        };
        if reg.contains(spec.name.as_str()) {
            if let (Some(file), Some(saved)) = (&spec.config, saved_configs.get(&spec.name)) {
                let keys = differing_keys(saved, &cfg);
                if keys.is_empty() {
                    tracing::info!(brain = %spec.name, "saved state has the configuration of {}", file.display());
                } else {
                    let shown = keys.iter().take(8).cloned().collect::<Vec<_>>().join(", ");
                    let more = keys.len().saturating_sub(8);
                    let more = if more > 0 {
                        format!(" and {more} more")
                    } else {
                        String::new()
                    };
                    tracing::warn!(
                        brain = %spec.name,
                        "saved state wins over {}, whose configuration differs in {shown}{more} \
                         (the saved values stay, through a reset too; to start from the \
                         file's, stop the daemon, move the brain file out of the state \
                         directory and start again)",
                        file.display()
                    );
                }
            }
            continue;
        }
        let l = AnyLearner::new(cfg).map_err(|e| anyhow!("brain {}: {e}", spec.name))?;
        let saved = match saved_configs.len() {
            0 => String::new(),
            n => format!(", and the state directory's {n} saved brains count"),
        };
        reg.insert(Brain::new(spec.name, l, &o.limits))
            .map_err(|e| anyhow!("{e}{saved}"))?;
    }
    Ok(reg)
}

/// Refuses two brains whose names differ only in case: on a file system
/// that ignores case (macOS's and Windows' defaults) their files in the
/// state directory would be one, and each save would overwrite the other
/// brain. Brain names themselves stay case-sensitive, as zenoh keys and
/// URLs are.
fn check_file_names(dir: &std::path::Path, names: &[BrainId]) -> anyhow::Result<()> {
    for (i, a) in names.iter().enumerate() {
        let same = names[..i]
            .iter()
            .find(|b| *b != a && b.as_str().eq_ignore_ascii_case(a.as_str()));
        if let Some(b) = same {
            bail!(
                "brains {b} and {a} differ only in case: their files in {} would be one file \
                 on a file system that ignores case; rename one",
                dir.display()
            );
        }
    }
    Ok(())
}

/// The keys, as dotted paths (`field.beta`, `axes`), where two
/// configurations differ: what a start with saved state tells the
/// operator it kept instead of the file's. Lists are compared whole.
fn differing_keys(saved: &LearnerConfig, file: &LearnerConfig) -> Vec<String> {
    fn walk(path: &str, a: &serde_json::Value, b: &serde_json::Value, out: &mut Vec<String>) {
        use serde_json::Value::Object;
        match (a, b) {
            (Object(x), Object(y)) => {
                let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
                keys.sort();
                keys.dedup();
                for k in keys {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    let null = serde_json::Value::Null;
                    walk(
                        &p,
                        x.get(k).unwrap_or(&null),
                        y.get(k).unwrap_or(&null),
                        out,
                    );
                }
            }
            _ if a != b => out.push(path.to_owned()),
            _ => {}
        }
    }
    let (Ok(a), Ok(b)) = (serde_json::to_value(saved), serde_json::to_value(file)) else {
        return vec!["(the configurations)".to_owned()];
    };
    let mut out = Vec::new();
    walk("", &a, &b, &mut out);
    out
}

/// How long a joining daemon listens for brains already served. Right
/// after the session opens the routes to the others arrive one by one (a
/// query with no route ends at once, empty, and one daemon answering does
/// not mean all routes are known), so it asks again, a pause apart, for
/// about two seconds.
const CLAIM_PROBES: u32 = 8;
const CLAIM_PROBE_TIMEOUT: Duration = Duration::from_millis(500);
const CLAIM_PROBE_PAUSE: Duration = Duration::from_millis(250);

/// A brain has one owner (SPEC.md section 5): refuses to start when another
/// learner on the network already answers `info` for a brain of ours.
/// Best effort against two daemons that start at the same instant.
async fn refuse_claimed_brains(session: &Session, registry: &Registry) -> anyhow::Result<()> {
    let key = format!("{}/*/info", keyexpr::PREFIX);
    for _ in 0..CLAIM_PROBES {
        let replies = session
            .get(&key)
            .target(zenoh::query::QueryTarget::All)
            // Every brain's answer, not one per key.
            .consolidation(zenoh::query::ConsolidationMode::None)
            .timeout(CLAIM_PROBE_TIMEOUT)
            .await
            .map_err(zenoh_io::zerr)?;
        // Drained to the end before refusing: closing the session with
        // the query still open at a router trips zenoh's router.
        let mut claimed = None;
        while let Ok(reply) = replies.recv_async().await {
            let Ok(sample) = reply.result() else { continue };
            let Ok(info) =
                serde_json::from_slice::<topoq_proto::Info>(&sample.payload().to_bytes())
            else {
                continue;
            };
            if claimed.is_none() && registry.contains(info.brain.as_str()) {
                claimed = Some((info.brain, sample.key_expr().to_string()));
            }
        }
        if let Some((brain, key)) = claimed {
            bail!(
                "brain {brain} is already served by another learner on this zenoh network \
                 (it answered {key}): a brain has one owner; serve another name, or stop that \
                 daemon first"
            );
        }
        tokio::time::sleep(CLAIM_PROBE_PAUSE).await;
    }
    Ok(())
}

/// A running daemon.
pub struct Daemon {
    pub registry: Arc<Registry>,
    pub metrics: Arc<Metrics>,
    /// The HTTP address actually bound (port 0 resolved).
    pub http_addr: Option<SocketAddr>,
    session: Session,
    tasks: Vec<JoinHandle<()>>,
    http: Option<(oneshot::Sender<()>, JoinHandle<()>)>,
    persister: Option<(Arc<Persister>, std::thread::JoinHandle<()>)>,
    /// Held until the daemon is dropped, after its final checkpoint.
    _state_lock: Option<StateLock>,
}

/// Starts everything; returns once all declarations are made. The flags
/// are checked before the state directory is touched; a start that fails
/// after it was taken gives it back ([`StateLock::give_back`]).
pub async fn start(o: Options) -> anyhow::Result<Daemon> {
    let zconfig = check_options(&o)?;
    let mut lock = o.state_dir.as_deref().map(StateLock::take).transpose()?;
    let started = start_with(o, zconfig, &mut lock).await;
    if started.is_err() {
        if let Some(lock) = lock {
            lock.give_back();
        }
    }
    started
}

/// What can be refused from the options alone; the zenoh configuration.
fn check_options(o: &Options) -> anyhow::Result<zenoh::Config> {
    // An empty token (`TOPOQ_HTTP_TOKEN=` left set) would pass the guard
    // below and then refuse every request that could present it.
    if let Some(t) = o.http_token.as_deref() {
        if t.trim().is_empty() {
            bail!(
                "the HTTP token is empty (--http-token or TOPOQ_HTTP_TOKEN): give a real one, \
                 or none"
            );
        }
        // The header's token is trimmed and, to be read, visible ASCII: a
        // token with spaces at its ends or other characters could never
        // match, so such tokens are refused (inner spaces too, for one rule).
        if !t.bytes().all(|b| b.is_ascii_graphic()) {
            bail!(
                "the HTTP token (--http-token or TOPOQ_HTTP_TOKEN) must be visible ASCII with no \
                 spaces, as a bearer header carries it"
            );
        }
    }
    let l = &o.limits;
    let zero: Vec<&str> = [
        ("--max-agents", l.max_agents_per_brain == 0),
        ("--max-payload", l.max_payload_bytes == 0),
        ("--max-brains", l.max_brains == 0),
        ("--max-suggestion-ttl", l.max_suggestion_ttl == 0),
        ("--idle-timeout", l.idle_timeout.is_zero()),
    ]
    .into_iter()
    .filter_map(|(flag, is_zero)| is_zero.then_some(flag))
    .collect();
    if !zero.is_empty() {
        bail!(
            "{} must be at least 1: a daemon with a zero limit refuses everything it is for",
            zero.join(", ")
        );
    }
    if let Some(addr) = o.http {
        if !addr.ip().is_loopback() && o.http_token.is_none() {
            bail!("HTTP on {addr} is not loopback: give --http-token (SPEC section 8)");
        }
    }
    zenoh_config(o)
}

/// The start once the state directory is ours: `lock` moves into the
/// daemon when it is up, and stays with the caller if anything fails.
/// Everything that can fail comes before the saver thread; the zenoh
/// tasks started before a failure are aborted and the session closed
/// ([`serve_zenoh`]), so a failed start leaves nothing serving.
async fn start_with(
    o: Options,
    zconfig: zenoh::Config,
    lock: &mut Option<StateLock>,
) -> anyhow::Result<Daemon> {
    let registry = Arc::new(load_brains(&o)?);
    let metrics = Arc::new(Metrics::default());
    let listener = match o.http {
        Some(addr) => {
            let l = tokio::net::TcpListener::bind(addr)
                .await
                .with_context(|| format!("cannot bind HTTP on {addr}"))?;
            let bound = l.local_addr()?;
            Some((l, bound))
        }
        None => None,
    };
    let session = zenoh::open(zconfig)
        .await
        .map_err(|e| anyhow!("cannot open the zenoh session: {}", zen(e)))?;
    let heavy = crate::heavy::HeavyWork::default();
    let presence = Arc::new(Presence::default());
    let ctx = zenoh_io::Ctx::new(
        registry.clone(),
        metrics.clone(),
        heavy.waiting(crate::heavy::ZENOH_HEAVY_WAIT),
    );
    let tasks = match serve_zenoh(&o, &session, ctx, &presence).await {
        Ok(tasks) => tasks.into_inner(),
        Err(e) => {
            let _ = session.close().await;
            return Err(e);
        }
    };

    let persister = o.state_dir.as_ref().map(|d| {
        let p = Arc::new(Persister::new(d.clone(), registry.clone(), metrics.clone()));
        let t = p.spawn();
        (p, t)
    });

    let (mut http_addr, mut http) = (None, None);
    if let Some((listener, addr)) = listener {
        http_addr = Some(addr);
        let app = http::router(http::AppState {
            registry: registry.clone(),
            metrics: metrics.clone(),
            token: o.http_token.clone(),
            persister: persister.as_ref().map(|(p, _)| p.clone()),
            presence: presence.clone(),
            heavy,
        });
        let (tx, rx) = oneshot::channel::<()>();
        let conns = o.http_conns;
        let task = tokio::spawn(async move {
            let listener = crate::http_conn::Bounded::new(listener, conns);
            let r = crate::http_conn::serve(listener, app)
                .with_graceful_shutdown(async {
                    let _ = rx.await;
                })
                .await;
            if let Err(e) = r {
                tracing::error!("HTTP server: {e}");
            }
        });
        tracing::info!("HTTP on http://{addr}");
        http = Some((tx, task));
    }
    Ok(Daemon {
        registry,
        metrics,
        http_addr,
        session,
        tasks,
        http,
        persister,
        _state_lock: lock.take(),
    })
}

/// Everything the daemon serves over zenoh: the brains' keys, the
/// learner presence it shows, its own learner token and queryable, and
/// the idle-agent sweep. On an error the tasks started so far are
/// aborted (dropping [`zenoh_io::Tasks`]); the caller closes the session.
async fn serve_zenoh(
    o: &Options,
    session: &Session,
    ctx: zenoh_io::Ctx,
    presence: &Arc<Presence>,
) -> anyhow::Result<zenoh_io::Tasks> {
    let registry = ctx.registry.clone();
    // Only a daemon that joins a network can meet another owner at start;
    // one that only listens is met by those that connect to it later.
    if !o.connect.is_empty() || o.zenoh_config.is_some() || o.multicast {
        refuse_claimed_brains(session, &registry).await?;
    }
    let mut tasks = zenoh_io::serve(session, ctx.clone()).await?;
    // Declared before our own token, with history: the set then holds
    // every learner already up, this one included.
    let learners = session
        .liveliness()
        .declare_subscriber(keyexpr::learners_wildcard())
        // Room for every learner present to come and go at once.
        .with(ctx.ring(
            2 * crate::dashboard::MAX_LEARNERS + zenoh_io::QUEUE,
            Queue::Learners,
            None,
        ))
        .history(true)
        .await
        .map_err(zenoh_io::zerr)?;
    let p = presence.clone();
    tasks.push(tokio::spawn(async move {
        while let Some(s) = learners.recv_async().await {
            let key = s.key_expr().as_str();
            let id = key.rsplit('/').next().unwrap_or(key);
            match s.kind() {
                zenoh::sample::SampleKind::Put => p.join(id),
                zenoh::sample::SampleKind::Delete => p.leave(id),
            }
        }
    }));
    // The session id keeps two daemons of one process (tests) apart.
    let lid = Id::new(format!(
        "topoq-server-{}-{}",
        std::process::id(),
        session.zid()
    ))
    .map_err(|e| anyhow!("{e}"))?;
    let token = session
        .liveliness()
        .declare_token(keyexpr::learner_token(&lid))
        .await
        .map_err(zenoh_io::zerr)?;
    tasks.push(tokio::spawn(async move {
        // Holds the learner token for the daemon's lifetime; aborted at shutdown.
        let _token = token;
        std::future::pending::<()>().await
    }));
    // The token says a learner is there; a query on its key says which
    // brains it serves (a token has no payload).
    let mut brains: Vec<BrainId> = registry.brains().map(|b| b.id.clone()).collect();
    brains.sort();
    let about = topoq_proto::LearnerInfo {
        v: topoq_proto::Version,
        learner: lid.clone(),
        brains,
    };
    let about = topoq_proto::encode(&about).map_err(|e| anyhow!("{e}"))?;
    let key = keyexpr::learner_token(&lid);
    let q = session
        .declare_queryable(&key)
        .with(ctx.ring(zenoh_io::QUEUE, Queue::Learners, None))
        .await
        .map_err(zenoh_io::zerr)?;
    tasks.push(tokio::spawn(async move {
        while let Some(query) = q.recv_async().await {
            // On its own key, so that a `learners/*` query tells who answered.
            let reply = query
                .reply(&key, about.clone())
                .encoding(zenoh::bytes::Encoding::APPLICATION_JSON)
                .await;
            if let Err(e) = reply {
                tracing::warn!("cannot answer a learner query: {e}");
            }
        }
    }));

    let reg = registry.clone();
    tasks.push(tokio::spawn(async move {
        let idle = reg.limits.idle_timeout;
        let mut tick = tokio::time::interval(Duration::from_secs(10).min(idle));
        loop {
            tick.tick().await;
            for b in reg.brains() {
                let n = b.drop_idle(std::time::Instant::now(), idle);
                if n > 0 {
                    tracing::info!(brain = %b.id, agents = n, "idle agents dropped");
                }
            }
        }
    }));

    Ok(tasks)
}

impl Daemon {
    /// The daemon's zenoh session (e.g. for an in-process client).
    pub fn session(&self) -> &Session {
        &self.session
    }

    /// Stops serving, writes a final checkpoint of every brain, closes the
    /// zenoh session. An error is the checkpoint's; one closing the
    /// session is logged.
    pub async fn shutdown(self) -> anyhow::Result<()> {
        if let Some((tx, mut task)) = self.http {
            let _ = tx.send(());
            // Graceful shutdown waits for open connections, and a client
            // that sends half a request and stalls would hold the final
            // checkpoint back for ever: it gets a grace period, then is cut.
            if tokio::time::timeout(HTTP_GRACE, &mut task).await.is_err() {
                tracing::warn!("HTTP connections still open after {HTTP_GRACE:?}; closing them");
                task.abort();
                let _ = task.await;
            }
        }
        for t in &self.tasks {
            t.abort();
        }
        for t in self.tasks {
            let _ = t.await;
        }
        let saved = match self.persister {
            Some((p, thread)) => {
                p.stop();
                tokio::task::spawn_blocking(move || {
                    let _ = thread.join();
                    p.save_all()
                })
                .await
                .map_err(|e| anyhow!("{e}"))?
            }
            None => Ok(()),
        };
        // The result is the final checkpoint's, which is what the caller
        // reports (and exits 1 on): a session that does not close cleanly
        // at exit loses nothing, so it is only logged.
        if let Err(e) = self.session.close().await {
            tracing::warn!("closing zenoh: {}", zen(e));
        }
        saved
    }
}

/// How long shutdown waits for open HTTP connections to finish.
pub const HTTP_GRACE: Duration = Duration::from_secs(5);

/// Resolves on SIGINT, SIGTERM or SIGHUP (the terminal that started the
/// daemon closed: without a handler that would end it with no final
/// checkpoint). A SIGHUP that the process inherited as ignored (`nohup`,
/// a supervisor) stays ignored: such a daemon is meant to outlive its
/// terminal.
pub async fn shutdown_signal() {
    let ctrl_c = tokio::signal::ctrl_c();
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        let Ok(mut term) = signal(SignalKind::terminate()) else {
            let _ = ctrl_c.await;
            return;
        };
        let mut hup = if hangup_ignored() {
            None
        } else {
            signal(SignalKind::hangup()).ok()
        };
        let hangup = async {
            match hup.as_mut() {
                Some(h) => {
                    h.recv().await;
                }
                None => std::future::pending::<()>().await,
            }
        };
        tokio::select! {
            _ = ctrl_c => {},
            _ = term.recv() => {},
            _ = hangup => {},
        }
    }
    #[cfg(not(unix))]
    {
        let _ = ctrl_c.await;
    }
}

/// Whether SIGHUP is ignored in this process right now.
#[cfg(unix)]
fn hangup_ignored() -> bool {
    // SAFETY: with a null new action, sigaction only reads the current
    // disposition into `old`, a plain struct that zeroes are valid for.
    unsafe {
        let mut old: libc::sigaction = std::mem::zeroed();
        libc::sigaction(libc::SIGHUP, std::ptr::null(), &mut old) == 0
            && old.sa_sigaction == libc::SIG_IGN
    }
}

/// Raises the soft limit on open files to the hard one (at most 65,536)
/// and returns the limit in force. The usual soft default, 1024 (256 on
/// some systems), is few for a daemon with HTTP clients, robots' zenoh
/// links and checkpoint files at once.
#[cfg(unix)]
pub fn raise_open_files_limit() -> Option<u64> {
    // SAFETY: getrlimit and setrlimit read and write a plain struct.
    unsafe {
        let mut r: libc::rlimit = std::mem::zeroed();
        if libc::getrlimit(libc::RLIMIT_NOFILE, &mut r) != 0 {
            return None;
        }
        let want = r.rlim_max.min(65_536);
        if r.rlim_cur < want {
            let raised = libc::rlimit {
                rlim_cur: want,
                rlim_max: r.rlim_max,
            };
            if libc::setrlimit(libc::RLIMIT_NOFILE, &raised) == 0 {
                r.rlim_cur = want;
            }
        }
        Some(r.rlim_cur as u64)
    }
}

/// The tests' shared helpers (free ports), declared here rather than in
/// `tests` so that the path is relative to this file's folder.
#[cfg(test)]
#[path = "../../tests/tests/common/support.rs"]
mod test_support;

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(name: &str, config: Option<PathBuf>) -> BrainSpec {
        BrainSpec {
            name: BrainId::new(name).unwrap(),
            config,
        }
    }

    /// What a start with saved state names as kept over the file's.
    #[test]
    fn differing_keys_name_each_changed_setting() {
        let saved = LearnerConfig::default();
        assert!(differing_keys(&saved, &saved.clone()).is_empty());
        let mut file = saved.clone();
        file.field.beta = 20.0;
        file.qlearn.gamma = 0.5;
        file.sensor_dim = 3;
        assert_eq!(
            differing_keys(&saved, &file),
            ["field.beta", "qlearn.gamma", "sensor_dim"]
        );
    }

    /// Saved brains count towards --max-brains, and the refusal says so
    /// (a limit below what the directory holds looks like a bug otherwise).
    #[test]
    fn the_brain_limit_names_the_saved_brains() {
        let dir = tempfile::tempdir().unwrap();
        let o = Options {
            brains: vec![spec("a", None), spec("b", None)],
            state_dir: Some(dir.path().to_path_buf()),
            ..Options::default()
        };
        let reg = load_brains(&o).unwrap();
        for b in reg.brains() {
            crate::persist::save(dir.path(), &b.id, &b.document()).unwrap();
        }
        let limits = Limits {
            max_brains: 1,
            ..Limits::default()
        };
        let saved_only = Options {
            brains: Vec::new(),
            limits,
            ..o.clone()
        };
        let e = format!("{:#}", load_brains(&saved_only).err().expect("refused"));
        assert!(
            e.contains("at most 1 brain per daemon (--max-brains)"),
            "{e}"
        );
        assert!(e.contains("saved brains count"), "{e}");
        let one_more = Options {
            brains: vec![spec("c", None)],
            limits: Limits {
                max_brains: 2,
                ..limits
            },
            ..o
        };
        let e = format!("{:#}", load_brains(&one_more).err().expect("refused"));
        assert!(
            e.contains("the state directory's 2 saved brains count"),
            "{e}"
        );
    }

    #[test]
    fn brains_differing_only_in_case_are_refused_with_a_state_dir() {
        let dir = tempfile::tempdir().unwrap();
        let o = Options {
            brains: vec![spec("dock", None), spec("Dock", None)],
            state_dir: Some(dir.path().to_path_buf()),
            ..Options::default()
        };
        let e = load_brains(&o).err().expect("refused");
        assert!(
            e.to_string()
                .contains("brains dock and Dock differ only in case"),
            "{e}"
        );
        // A saved brain and a new --brain collide the same way.
        let saved = Options {
            brains: vec![spec("dock", None)],
            ..o.clone()
        };
        let reg = load_brains(&saved).unwrap();
        let dock = reg.get("dock").unwrap();
        crate::persist::save(dir.path(), &dock.id, &dock.document()).unwrap();
        let again = Options {
            brains: vec![spec("DOCK", None)],
            ..o.clone()
        };
        let e = load_brains(&again).err().expect("refused");
        assert!(e.to_string().contains("dock and DOCK"), "{e}");
        // Without a state directory there are no files to collide.
        let memory = Options {
            state_dir: None,
            ..o
        };
        assert_eq!(load_brains(&memory).unwrap().brains().count(), 2);
    }

    #[test]
    fn a_brain_given_twice_is_refused() {
        let o = Options {
            brains: vec![spec("a", None), spec("b", None), spec("a", None)],
            ..Options::default()
        };
        let e = load_brains(&o).err().expect("refused");
        assert!(e.to_string().contains("--brain a is given twice"), "{e}");
    }

    /// Saved state wins over `--brain NAME=FILE`, but the file is still
    /// checked: a typo in its path or a broken value is reported now.
    #[test]
    fn a_broken_brain_file_is_refused_even_when_saved_state_wins() {
        let dir = tempfile::tempdir().unwrap();
        let id = BrainId::new("x").unwrap();
        let saved = AnyLearner::new(LearnerConfig::default()).unwrap();
        persist::save(dir.path(), &id, &crate::learn::state::to_document(&saved)).unwrap();
        let bad = dir.path().join("bad.json");
        std::fs::write(&bad, r#"{"qlearn": {"alpha": -1}}"#).unwrap();
        let good = dir.path().join("good.json");
        std::fs::write(&good, r#"{"qlearn": {"alpha": 0.2}}"#).unwrap();
        let with = |config: PathBuf| Options {
            state_dir: Some(dir.path().to_owned()),
            brains: vec![spec("x", Some(config))],
            ..Options::default()
        };
        for (file, why) in [
            (dir.path().join("missing.json"), "missing.json"),
            (bad, "qlearn.alpha"),
        ] {
            let e = load_brains(&with(file)).err().expect("refused");
            assert!(format!("{e:#}").contains(why), "{e:#}");
        }
        let reg = load_brains(&with(good)).unwrap();
        let doc = reg.get("x").unwrap().document();
        let served = crate::learn::state::from_document(&doc).unwrap();
        use crate::learn::learner::Learner;
        assert_eq!(served.config().qlearn.alpha, saved.config().qlearn.alpha);
    }

    #[tokio::test]
    async fn an_empty_token_and_zero_limits_are_refused_before_anything_starts() {
        let empty = Options {
            http_token: Some(" ".into()),
            ..Options::default()
        };
        let e = start(empty).await.err().expect("refused");
        assert!(e.to_string().contains("token is empty"), "{e}");
        for token in [" secret", "secret\n", "se cret", "sécret"] {
            let o = Options {
                http_token: Some(token.into()),
                ..Options::default()
            };
            let e = start(o).await.err().expect("refused");
            assert!(e.to_string().contains("visible ASCII"), "{token:?}: {e}");
        }
        for (flag, limits) in [
            (
                "--max-agents",
                Limits {
                    max_agents_per_brain: 0,
                    ..Limits::default()
                },
            ),
            (
                "--max-payload",
                Limits {
                    max_payload_bytes: 0,
                    ..Limits::default()
                },
            ),
            (
                "--max-brains",
                Limits {
                    max_brains: 0,
                    ..Limits::default()
                },
            ),
            (
                "--max-suggestion-ttl",
                Limits {
                    max_suggestion_ttl: 0,
                    ..Limits::default()
                },
            ),
            (
                "--idle-timeout",
                Limits {
                    idle_timeout: std::time::Duration::ZERO,
                    ..Limits::default()
                },
            ),
        ] {
            let o = Options {
                limits,
                ..Options::default()
            };
            let e = start(o).await.err().expect("refused");
            // The message names the flag that is zero, and only that one.
            assert!(
                e.to_string()
                    .starts_with(&format!("{flag} must be at least 1")),
                "{e}"
            );
        }
    }

    /// A mistyped endpoint is named with the form it should have, and a
    /// start that fails leaves no state directory behind.
    #[tokio::test(flavor = "multi_thread", worker_threads = 1)]
    async fn a_bad_endpoint_is_refused_and_leaves_no_state_dir() {
        let dir = tempfile::tempdir().unwrap();
        let state = dir.path().join("state");
        for (listen, connect) in [(vec!["127.0.0.1:7447"], vec![]), (vec![], vec!["foo"])] {
            let o = Options {
                listen: listen.iter().map(|s| s.to_string()).collect(),
                connect: connect.iter().map(|s| s.to_string()).collect(),
                state_dir: Some(state.clone()),
                ..Options::default()
            };
            let e = format!("{:#}", start(o).await.err().expect("refused"));
            let bad = listen.first().or(connect.first()).unwrap();
            assert!(e.contains(&topoq_proto::bad_endpoint(bad)), "{e}");
            assert!(!e.contains(".rs:"), "zenoh's source location leaked: {e}");
            assert!(!state.exists(), "a failed start left {}", state.display());
        }
        // A start that fails after it made the directory: the port is taken.
        let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let o = Options {
            listen: vec![format!("tcp/{}", taken.local_addr().unwrap())],
            state_dir: Some(state.clone()),
            ..Options::default()
        };
        let e = start(o).await.err().expect("refused");
        let e = format!("{e:#}");
        assert!(e.contains("zenoh session"), "{e}");
        assert!(!e.contains(".rs:"), "zenoh's source location leaked: {e}");
        assert!(!state.exists(), "a failed start left {}", state.display());
    }

    /// Two daemons on one state directory would overwrite each other's
    /// checkpoints: the second is refused until the first has shut down.
    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_state_directory_serves_one_daemon_at_a_time() {
        let dir = tempfile::tempdir().unwrap();
        let on = |port: u16| Options {
            listen: vec![format!("tcp/127.0.0.1:{port}")],
            state_dir: Some(dir.path().to_owned()),
            ..Options::default()
        };
        // Not bind(0): that port, once released, any outgoing connection
        // of the tests running beside this one could take.
        let free = super::test_support::free_port;
        let first = start(on(free())).await.unwrap();
        let e = start(on(free())).await.err().expect("refused");
        assert!(
            format!("{e:#}").contains("is in use by another topoq-server"),
            "{e:#}"
        );
        // The refused start gave back nothing it did not hold: the first
        // daemon's lock is still there, and still refuses.
        assert!(dir.path().join(persist::LOCK_FILE).exists());
        let again = start(on(free())).await.err().expect("still refused");
        assert!(
            format!("{again:#}").contains("is in use by another topoq-server"),
            "{again:#}"
        );
        first.shutdown().await.unwrap();
        // The first one's checkpoint is there, and the directory is free.
        assert!(persist::path_of(dir.path(), &BrainId::default_brain()).exists());
        start(on(free())).await.unwrap().shutdown().await.unwrap();
    }
}
