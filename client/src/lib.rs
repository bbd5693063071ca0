//! topoq client: talk to a `topoq-server` over zenoh.
//!
//! ```no_run
//! # async fn run() -> Result<(), topoq_client::Error> {
//! use topoq_client::{Client, Done};
//! let client = Client::connect("tcp/127.0.0.1:7447").await?;
//! let brain = client.brain("default")?;
//! let mut agent = brain.agent("robot-1").await?;
//! let reply = agent.step(&[0.0; 8], None).await?;          // starts an episode
//! let action = reply.action.unwrap();                       // [steering, speed]
//! let reply = agent.step(&[0.1; 8], Some(-0.1)).await?;    // reward of the last action
//! agent.end(&[0.2; 8], 10.0, Done::Terminated).await?;     // last reward, final sensors
//! # let _ = (action, reply);
//! agent.close().await?;
//! client.close().await?;
//! # Ok(()) }
//! ```
//!
//! [`Agent::step`] keeps the episode and seq bookkeeping of the protocol
//! and retries a request that got no answer with the same (episode, seq),
//! which the daemon answers from its cache without learning twice.
//!
//! Call it from a Tokio runtime: zenoh brings its own, but the pauses
//! between re-asks and the relays of [`coordinate`] use Tokio's timer and
//! tasks.

pub mod bench;
pub mod coordinate;

use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use topoq_proto::{
    codec, keyexpr, AgentId, BrainId, ErrorReply, ProtoError, StepRequest, SuggestTarget,
};
use zenoh::bytes::Encoding;
use zenoh::key_expr::KeyExpr;
use zenoh::liveliness::LivelinessToken;
use zenoh::query::QueryTarget;
use zenoh::Session;

/// The zenoh this crate is built with, for [`Client::with_config`]'s
/// `zenoh::Config` (TLS, user/password, a router): a robot crate then
/// needs no zenoh dependency of its own, whose version must match.
pub use zenoh;

pub use topoq_proto::{
    ActionEvent, Done, ErrorCode, Info, LearnerInfo, Mode, Snapshot, StepReply, Suggestion,
    Version, Width,
};

/// Default time to wait for one answer. While nothing on the network
/// serves the key (no daemon yet, or the connection still coming up) the
/// request is asked again until this time is up.
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(2);
/// First pause before asking again a request that only got silence or
/// `unknown_brain`; it doubles up to [`REASK_PAUSE_MAX`].
const REASK_PAUSE: Duration = Duration::from_millis(25);
const REASK_PAUSE_MAX: Duration = Duration::from_millis(400);
/// Default number of attempts for a step (the first plus retries).
pub const DEFAULT_ATTEMPTS: u32 = 3;

/// Everything that can go wrong, typed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The daemon refused the request; `code` is the wire code.
    #[error("server refused: {code}: {message}")]
    Server { code: ErrorCode, message: String },
    /// No answer after every attempt, each of which waited `timeout`.
    #[error(
        "no answer from {key} within {}",
        wait_text(*.timeout, *.attempts)
    )]
    Timeout {
        key: String,
        attempts: u32,
        timeout: Duration,
    },
    /// A zenoh failure (session, declaration, query).
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// An answer that is not the expected JSON.
    #[error("bad answer: {0}")]
    Decode(String),
    /// The call does not fit the protocol (e.g. a reward with no episode).
    #[error("{0}")]
    Usage(String),
}

impl Error {
    /// The server's error code, if the server refused.
    pub fn code(&self) -> Option<ErrorCode> {
        match self {
            Error::Server { code, .. } => Some(*code),
            _ => None,
        }
    }
}

impl From<ProtoError> for Error {
    fn from(e: ProtoError) -> Self {
        Error::Server {
            code: e.code,
            message: e.message,
        }
    }
}

/// A wait in words: `2 s`, `500 ms`, or `3 attempts of 2 s each`.
pub fn wait_text(timeout: Duration, attempts: u32) -> String {
    let one = if timeout.subsec_millis() == 0 && timeout.as_secs() > 0 {
        format!("{} s", timeout.as_secs())
    } else {
        format!("{} ms", timeout.as_millis())
    };
    if attempts > 1 {
        format!("{attempts} attempts of {one} each")
    } else {
        one
    }
}

/// Without zenoh's source paths, which tell a user nothing.
fn zerr(e: impl std::fmt::Display) -> Error {
    Error::Zenoh(topoq_proto::plain_zenoh_error(&e.to_string()))
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

/// The longest per-request timeout [`Client::with_timeout`] sets: a day.
pub const MAX_TIMEOUT: Duration = Duration::from_secs(86_400);

/// A zenoh session to the topoq network.
#[derive(Clone)]
pub struct Client {
    session: Session,
    timeout: Duration,
}

/// Checks that `endpoint` parses as a zenoh endpoint, with an error that
/// gives the expected form (zenoh's own names its source file).
pub fn check_endpoint(endpoint: &str) -> Result<()> {
    endpoint
        .parse::<zenoh::config::EndPoint>()
        .map_err(|_| Error::Usage(topoq_proto::bad_endpoint(endpoint)))?;
    match topoq_proto::endpoint_problem(endpoint) {
        Some(problem) => Err(Error::Usage(problem)),
        None => Ok(()),
    }
}

/// A peer-mode config that connects to `endpoint`, with multicast
/// scouting off and listening only on loopback.
pub fn config_for(endpoint: &str) -> Result<zenoh::Config> {
    check_endpoint(endpoint)?;
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, k: &str, v: &str| c.insert_json5(k, v).map_err(zerr);
    set(&mut c, "mode", "\"peer\"")?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(&mut c, "listen/endpoints", "[\"tcp/127.0.0.1:0\"]")?;
    let ep = serde_json::to_string(&[endpoint]).map_err(zerr)?;
    set(&mut c, "connect/endpoints", &ep)?;
    Ok(c)
}

impl Client {
    /// Connects to a daemon or router at `endpoint`, e.g.
    /// `tcp/127.0.0.1:7447`.
    pub async fn connect(endpoint: &str) -> Result<Client> {
        Self::with_config(config_for(endpoint)?).await
    }

    /// Opens a session from a full zenoh configuration (TLS, usrpwd, ...).
    pub async fn with_config(config: zenoh::Config) -> Result<Client> {
        // Checked here, not where the timer is first needed: that is only
        // once a daemon has gone silent, where a robot on another executor
        // would find out by a panic ("no reactor running").
        if tokio::runtime::Handle::try_current().is_err() {
            return Err(Error::Usage(
                "topoq_client runs inside a Tokio runtime (its re-asks and relays use \
                 Tokio's timer and tasks): call it from one, such as #[tokio::main]"
                    .into(),
            ));
        }
        let session = zenoh::open(config).await.map_err(zerr)?;
        Ok(Client {
            session,
            timeout: DEFAULT_TIMEOUT,
        })
    }

    /// Wraps an open session. Unlike [`Client::connect`] it cannot refuse
    /// to run outside a Tokio runtime: use it from one, with its timer.
    pub fn from_session(session: Session) -> Client {
        Client {
            session,
            timeout: DEFAULT_TIMEOUT,
        }
    }

    /// The per-request timeout for handles made from now on, at most
    /// [`MAX_TIMEOUT`] (a longer one, such as `Duration::MAX` for "wait for
    /// ever", is taken as that: a deadline past the clock's range would
    /// panic).
    pub fn with_timeout(mut self, timeout: Duration) -> Client {
        self.timeout = timeout.min(MAX_TIMEOUT);
        self
    }

    /// A handle on a named brain (no network traffic).
    pub fn brain(&self, name: &str) -> Result<Brain> {
        let id = BrainId::new(name).map_err(|e| Error::Usage(e.to_string()))?;
        Ok(Brain {
            session: self.session.clone(),
            id,
            timeout: self.timeout,
        })
    }

    pub fn session(&self) -> &Session {
        &self.session
    }

    /// Who is present now, from the liveliness tokens: learner processes
    /// (`topoq/v1/learners/<id>`) and the agents of `brain`
    /// (`topoq/v1/<brain>/agents/<agent>`), each sorted.
    pub async fn presence(&self, brain: &str) -> Result<Presence> {
        let brain = BrainId::new(brain).map_err(|e| Error::Usage(e.to_string()))?;
        let mut p = Presence::default();
        for (key, learners) in [
            (keyexpr::learners_wildcard(), true),
            (keyexpr::agents_wildcard(&brain), false),
        ] {
            let replies = self
                .session
                .liveliness()
                .get(key)
                .timeout(self.timeout)
                .await
                .map_err(zerr)?;
            while let Ok(r) = replies.recv_async().await {
                let Ok(sample) = r.result() else { continue };
                let k = sample.key_expr().as_str();
                if learners {
                    if let Ok(id) = keyexpr::parse_learner_token(k) {
                        p.learners.push(id.to_string());
                    }
                } else if let Ok((_, a)) = keyexpr::parse_agent_token(k) {
                    p.agents.push(a.to_string());
                }
            }
        }
        p.learners.sort();
        p.learners.dedup();
        p.agents.sort();
        p.agents.dedup();
        p.serving = self.learners().await?;
        Ok(p)
    }

    /// Every learner process that answers on `topoq/v1/learners/*` within
    /// the timeout, with the brains it serves, sorted by learner id. A
    /// reply that is not a [`LearnerInfo`] is skipped.
    pub async fn learners(&self) -> Result<Vec<LearnerInfo>> {
        let replies = self
            .session
            .get(keyexpr::learners_wildcard())
            .target(zenoh::query::QueryTarget::All)
            .consolidation(zenoh::query::ConsolidationMode::None)
            .timeout(self.timeout)
            .await
            .map_err(zerr)?;
        let mut out: Vec<LearnerInfo> = Vec::new();
        while let Ok(r) = replies.recv_async().await {
            let Ok(sample) = r.result() else { continue };
            if let Ok(l) = decode::<LearnerInfo>(&sample.payload().to_bytes()) {
                out.push(l);
            }
        }
        out.sort_by(|a, b| a.learner.cmp(&b.learner));
        out.dedup();
        Ok(out)
    }

    pub async fn close(self) -> Result<()> {
        self.session.close().await.map_err(zerr)
    }
}

/// The learners and agents whose liveliness tokens are alive.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct Presence {
    pub learners: Vec<String>,
    pub agents: Vec<String>,
    /// The learners that answered with the brains they serve.
    pub serving: Vec<LearnerInfo>,
}

/// A brain served by some daemon on the network.
#[derive(Clone)]
pub struct Brain {
    session: Session,
    id: BrainId,
    timeout: Duration,
}

/// One request; `Ok(None)` when nobody answered within `timeout`. An `Ok`
/// reply wins over errors; among errors, `unknown_brain` (from daemons that
/// do not serve the brain) loses to any other.
///
/// zenoh ends a query at once when nothing serves its key, and a daemon
/// that does not serve the brain answers `unknown_brain` at once, maybe
/// before the route to the daemon that does serve it is up (a peer learns
/// of other daemons through the one it connected to). So a query that got
/// only silence or `unknown_brain` is asked again, with the same bytes (a
/// step retry is answered from the daemon's cache), until `timeout` is up;
/// then `unknown_brain`, if some daemon said so, is the answer. `timeout`
/// is a handle's, so at most [`MAX_TIMEOUT`] ([`Client::with_timeout`]):
/// the deadline stays in the clock's range.
async fn query(
    session: &Session,
    key: &KeyExpr<'_>,
    payload: Option<Vec<u8>>,
    timeout: Duration,
) -> Result<Option<Vec<u8>>> {
    let deadline = Instant::now() + timeout;
    let mut pause = REASK_PAUSE;
    let mut unknown: Option<Error> = None;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match query_once(session, key, payload.clone(), left).await? {
            Some(Ok(bytes)) => return Ok(Some(bytes)),
            Some(Err(e)) if e.code() != Some(ErrorCode::UnknownBrain) => return Err(e),
            Some(Err(e)) => unknown = Some(e),
            None => {}
        }
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return match unknown {
                Some(e) => Err(e),
                None => Ok(None),
            };
        }
        tokio::time::sleep(left.min(pause)).await;
        pause = (pause * 2).min(REASK_PAUSE_MAX);
    }
}

/// One zenoh get: `None` when no reply came, else the chosen reply.
async fn query_once(
    session: &Session,
    key: &KeyExpr<'_>,
    payload: Option<Vec<u8>>,
    timeout: Duration,
) -> Result<Option<Result<Vec<u8>>>> {
    let mut get = session
        .get(key)
        .target(QueryTarget::BestMatching)
        // Each reply as it comes: zenoh's default (latest per key) holds
        // every reply back until all queryables have finished.
        .consolidation(zenoh::query::ConsolidationMode::None)
        .timeout(timeout);
    if let Some(p) = payload {
        get = get.payload(p).encoding(Encoding::APPLICATION_JSON);
    }
    let replies = get.await.map_err(zerr)?;
    let mut error: Option<ProtoError> = None;
    while let Ok(reply) = replies.recv_async().await {
        match reply.result() {
            Ok(sample) => return Ok(Some(Ok(sample.payload().to_bytes().into_owned()))),
            Err(e) => {
                let bytes = e.payload().to_bytes();
                if is_zenoh_timeout(&bytes) {
                    continue;
                }
                keep_refusal(&mut error, refusal(&bytes));
            }
        }
    }
    Ok(error.map(|e| Err(e.into())))
}

/// An error reply's payload as the learner's refusal; one that is no
/// `ErrorReply` (from something else on the key) counts as internal.
pub(crate) fn refusal(bytes: &[u8]) -> ProtoError {
    match serde_json::from_slice::<ErrorReply>(bytes) {
        Ok(r) => ProtoError::from(r),
        Err(_) => ProtoError::new(
            ErrorCode::Internal,
            String::from_utf8_lossy(bytes).into_owned(),
        ),
    }
}

/// Keeps the refusal that says most of several daemons' replies: the
/// first, unless it is `unknown_brain` (another daemon's, beside the
/// owner's real refusal).
pub(crate) fn keep_refusal(kept: &mut Option<ProtoError>, new: ProtoError) {
    if kept
        .as_ref()
        .is_none_or(|old| old.code == ErrorCode::UnknownBrain)
    {
        *kept = Some(new);
    }
}

/// zenoh's own error reply when a query's time is up with a queryable that
/// has not finished: no answer, not a refusal (the daemon's errors are
/// JSON `ErrorReply`s).
pub(crate) fn is_zenoh_timeout(payload: &[u8]) -> bool {
    payload == b"Timeout"
}

fn decode<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Result<T> {
    serde_json::from_slice(bytes).map_err(|e| Error::Decode(e.to_string()))
}

impl Brain {
    pub fn id(&self) -> &BrainId {
        &self.id
    }

    async fn get<T: serde::de::DeserializeOwned>(&self, key: String) -> Result<T> {
        let expr = KeyExpr::try_from(key.as_str()).map_err(zerr)?;
        match query(&self.session, &expr, None, self.timeout).await? {
            Some(b) => decode(&b),
            None => Err(Error::Timeout {
                key,
                attempts: 1,
                timeout: self.timeout,
            }),
        }
    }

    /// Configuration and counters (`topoq/v1/<brain>/info`).
    pub async fn info(&self) -> Result<Info> {
        self.get(keyexpr::info(&self.id)).await
    }

    /// The Q-map snapshot (`topoq/v1/<brain>/maps`).
    pub async fn maps(&self) -> Result<Snapshot> {
        self.get(keyexpr::maps(&self.id)).await
    }

    /// Publishes a suggestion for one agent (`Some`) or every agent
    /// (`None`). Fire and forget: a zenoh put that nobody answers. What one
    /// message tells on its own is checked here ([`check_suggestion`]:
    /// finite values, widths > 0, `ttl_steps` >= 1) and refused with
    /// [`Error::Usage`]; the daemon checks the rest (the dimension, the
    /// magnitudes, its ttl limit), logs a refusal and counts it in
    /// `topoq_suggestions_rejected_total`. Once this returns, the daemon
    /// applies the suggestion before any step sent after it over this
    /// client's session (it is put with congestion control `Block`, so the
    /// link does not drop it), and holds one for an agent without a
    /// session for that agent's first step. The daemon queues at most 256
    /// suggestions per brain between two steps; beyond that, under a
    /// flood, it drops the oldest.
    pub async fn suggest(&self, agent: Option<&str>, s: &Suggestion) -> Result<()> {
        check_suggestion(s)?;
        let target = match agent {
            Some(a) => {
                SuggestTarget::Agent(AgentId::new(a).map_err(|e| Error::Usage(e.to_string()))?)
            }
            None => SuggestTarget::All,
        };
        let body = codec::encode(s)?;
        put_suggestion(&self.session, keyexpr::suggest(&self.id, &target), body)
            .await
            .map_err(zerr)
    }

    /// An agent of this brain; declares its liveliness token.
    pub async fn agent(&self, id: &str) -> Result<Agent> {
        let id = AgentId::new(id).map_err(|e| Error::Usage(e.to_string()))?;
        let token = self
            .session
            .liveliness()
            .declare_token(keyexpr::agent_token(&self.id, &id))
            .await
            .map_err(zerr)?;
        let first = first_episode();
        // Declared once, so that every step carries a numeric id for the
        // key instead of the string, and neither side parses or routes the
        // string again (about 5 % more steps/s with 64 agents).
        let key = self
            .session
            .declare_keyexpr(keyexpr::step(&self.id, &id))
            .await
            .map_err(zerr)?;
        Ok(Agent {
            key,
            brain: self.clone(),
            id,
            _token: token,
            next_episode: first,
            current: None,
            unresolved: None,
            mode: Mode::Learn,
            attempts: DEFAULT_ATTEMPTS,
        })
    }
}

/// Episode ids start from the clock (ns) so that a restarted robot never
/// reuses the id of the episode the daemon still holds for it.
pub(crate) fn first_episode() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(1)
}

/// Refuses, before sending, a step whose sensors or reward are not finite
/// (JSON has no NaN or infinity: they would go out as `null`).
fn check_step(req: &StepRequest) -> Result<()> {
    req.validate(req.sensors.len())
        .map_err(|e| Error::Usage(format!("not sent: {}; values must be finite", e.message)))
}

/// What a suggestion tells on its own: a non-empty centre, finite centre,
/// width and gain, widths > 0 (one per centre value when per axis) and
/// `ttl_steps` >= 1. The action space's dimension and the daemon's ttl
/// limit are the daemon's to check.
pub fn check_suggestion(s: &Suggestion) -> Result<()> {
    if s.center.is_empty() {
        return Err(Error::Usage(
            "not sent: the suggestion's center is empty; give one value per action axis".into(),
        ));
    }
    if let Width::PerAxis(w) = &s.width {
        if w.len() != s.center.len() {
            return Err(Error::Usage(format!(
                "not sent: width has {} values and center {}; give one width, or one per center value",
                w.len(),
                s.center.len()
            )));
        }
    }
    s.validate(s.center.len(), u32::MAX)
        .map_err(|e| Error::Usage(format!("not sent: {}", e.message)))
}

/// One robot's view: its episodes and steps.
pub struct Agent {
    brain: Brain,
    id: AgentId,
    key: KeyExpr<'static>,
    _token: LivelinessToken,
    next_episode: u64,
    /// (episode, seq of the last answered request).
    current: Option<(u64, u64)>,
    /// A request sent without a reply (no answer, or a bad one): the
    /// daemon may have learned from it. The next call resends its bytes
    /// first, so that call's own request gets the next seq instead of the
    /// old one's cached reply.
    unresolved: Option<Sent>,
    mode: Mode,
    attempts: u32,
}

/// A step request as it went out.
#[derive(Clone)]
struct Sent {
    episode: u64,
    seq: u64,
    ends: bool,
    body: Vec<u8>,
}

impl Agent {
    pub fn id(&self) -> &AgentId {
        &self.id
    }

    /// `Mode::Greedy` acts with T = 0 and learns nothing (evaluation).
    pub fn set_mode(&mut self, mode: Mode) {
        self.mode = mode;
    }

    /// How many times a step is sent before giving up (at least 1).
    pub fn set_attempts(&mut self, attempts: u32) {
        self.attempts = attempts.max(1);
    }

    /// A suggestion for this agent's own field ([`Brain::suggest`]). It
    /// goes over the agent's session, so the daemon applies it before the
    /// agent's next step: a teacher in the robot's process advises exactly
    /// that decision, the first of all included.
    pub async fn suggest(&self, s: &Suggestion) -> Result<()> {
        self.brain.suggest(Some(self.id.as_str()), s).await
    }

    /// The episode in progress and the seq of its last answered step.
    pub fn position(&self) -> Option<(u64, u64)> {
        self.current
    }

    /// One step. `reward: None` starts a new episode (abandoning one in
    /// progress); `Some(r)` is the reward of the previous action.
    ///
    /// After a step or end that failed without the daemon's answer (a
    /// timeout, say), the next `step(.., Some(r))` or `end` first resends
    /// that request's bytes, which the daemon answers from its cache if it
    /// had them (that reply is not returned), and then sends its own with
    /// the next seq: its action is for these sensors, never the old
    /// request's. If the daemon answers `stale_seq` (it no longer holds the
    /// episode: a restart, or the idle timeout), the episode is over on
    /// this side too; start a new one with `reward: None`.
    ///
    /// A new episode (`reward: None`) abandons the old one's unanswered
    /// step, but first resends an unanswered end, whose reward the daemon
    /// must not miss (unless that resend is refused, or answered
    /// `unknown_brain` or `internal`: then the end is given up and the
    /// episode starts). A refused start leaves no episode in progress.
    /// A request answered `unknown_brain` or `internal` stays unanswered
    /// and is resent at the next call like a timed-out one; starting a new
    /// episode is the way out of a step the daemon keeps answering so.
    ///
    /// Cancel-safe: a step or end whose future is dropped before its
    /// answer (a deadline around the call) counts as unanswered, so the
    /// next call resends its bytes before it uses the next seq.
    pub async fn step(&mut self, sensors: &[f64], reward: Option<f64>) -> Result<StepReply> {
        if reward.is_none() {
            // A new episode abandons whatever the old one left open, but
            // an end is the episode's last reward: it goes first.
            if self.unanswered_end().is_some() {
                // Answered, or refused (`stale_seq`: the daemon no longer
                // holds the episode), the start goes ahead; unreachable, it
                // could not go out either.
                if let Err(e @ (Error::Timeout { .. } | Error::Zenoh(_))) = self.resolve().await {
                    return Err(e);
                }
            }
            self.unresolved = None;
        } else {
            self.resolve().await?;
        }
        let req = match (reward, self.current) {
            (None, _) => {
                // Abandoned here whatever the daemon answers: a refused
                // start must not leave the old episode to continue.
                self.current = None;
                let e = self.next_episode;
                self.next_episode = e.wrapping_add(1);
                StepRequest::start(e, sensors.to_vec())
            }
            (Some(r), Some((e, seq))) => StepRequest::next(e, seq + 1, sensors.to_vec(), r),
            (Some(_), None) => {
                return Err(Error::Usage(
                    "no episode in progress: start one with reward None".into(),
                ))
            }
        };
        self.send(req).await
    }

    /// Ends the episode with the last reward and the final sensors.
    ///
    /// After an end that got no answer, calling `end` again resends that
    /// end's bytes (the same seq must carry the same request) and returns
    /// its reply; these `sensors`, `reward` and `done` are not used.
    pub async fn end(&mut self, sensors: &[f64], reward: f64, done: Done) -> Result<StepReply> {
        if let Some(sent) = self.unanswered_end().cloned() {
            return self.exchange(sent).await;
        }
        self.resolve().await?;
        let Some((e, seq)) = self.current else {
            return Err(Error::Usage("no episode in progress".into()));
        };
        let mut req = StepRequest::next(e, seq + 1, sensors.to_vec(), reward);
        req.done = Some(done);
        self.send(req).await
    }

    /// The request that got no answer, if it is an end: the episode's last
    /// reward, which a new episode, a repeated `end` and `close` send
    /// first.
    fn unanswered_end(&self) -> Option<&Sent> {
        self.unresolved.as_ref().filter(|s| s.ends)
    }

    /// Resends the request that got no answer, if one did (see
    /// [`Agent::step`]); its reply only moves the bookkeeping on.
    async fn resolve(&mut self) -> Result<()> {
        let Some(sent) = self.unresolved.clone() else {
            return Ok(());
        };
        self.exchange(sent).await.map(drop)
    }

    async fn send(&mut self, mut req: StepRequest) -> Result<StepReply> {
        req.mode = self.mode;
        check_step(&req)?;
        let sent = Sent {
            episode: req.episode,
            seq: req.seq,
            ends: req.done.is_some(),
            body: codec::encode(&req)?,
        };
        self.exchange(sent).await
    }

    /// Sends `sent` until an answer, and keeps the bookkeeping: an OK
    /// reply for it moves the episode on, a refusal leaves it where it was
    /// (the daemon changed nothing), `stale_seq` ends it, and anything else
    /// (`unknown_brain` and `internal` included) leaves the request
    /// unresolved.
    async fn exchange(&mut self, sent: Sent) -> Result<StepReply> {
        // Unresolved from before the first await: if the caller drops this
        // future (a deadline), the daemon may have the request, and the
        // next call must resend these bytes, not reuse the seq for others.
        self.unresolved = Some(sent.clone());
        let outcome = self.ask(&sent).await;
        match &outcome {
            Ok(_) => {
                self.unresolved = None;
                self.current = (!sent.ends).then_some((sent.episode, sent.seq));
            }
            Err(e) if e.code() == Some(ErrorCode::StaleSeq) => {
                self.unresolved = None;
                self.current = None;
            }
            // `unknown_brain` is what came by the deadline, not a refusal
            // by the daemon that has the brain: that one may yet have had
            // the request, and be slow. `internal` may be a reply that was
            // not ours to read. Both stay unresolved, as a timeout does.
            Err(Error::Server {
                code: ErrorCode::UnknownBrain | ErrorCode::Internal,
                ..
            }) => {}
            Err(Error::Server { .. } | Error::Usage(_)) => self.unresolved = None,
            Err(_) => {}
        }
        outcome
    }

    async fn ask(&self, sent: &Sent) -> Result<StepReply> {
        for _ in 0..self.attempts {
            // Same bytes every time: a retry is the same (episode, seq).
            if let Some(b) = query(
                &self.brain.session,
                &self.key,
                Some(sent.body.clone()),
                self.brain.timeout,
            )
            .await?
            {
                let reply: StepReply = decode(&b)?;
                if (reply.episode, reply.seq) != (sent.episode, sent.seq)
                    || reply.action.is_some() == sent.ends
                {
                    return Err(Error::Decode(format!(
                        "the reply is for episode {} seq {} ({}), the request was episode {} \
                         seq {} ({})",
                        reply.episode,
                        reply.seq,
                        if reply.action.is_some() {
                            "an action"
                        } else {
                            "no action"
                        },
                        sent.episode,
                        sent.seq,
                        if sent.ends { "an end" } else { "a step" },
                    )));
                }
                return Ok(reply);
            }
        }
        Err(Error::Timeout {
            key: self.key.to_string(),
            attempts: self.attempts,
            timeout: self.brain.timeout,
        })
    }

    /// Undeclares the liveliness token (the daemon drops the session)
    /// and the step's key expression (which dropping the agent would
    /// also undeclare, silently). An end that got no answer is sent once
    /// more first (one attempt, so a gone daemon holds the close up one
    /// timeout at most), as the episode's last reward; if that fails too,
    /// the agent still closes and that error is returned.
    pub async fn close(mut self) -> Result<()> {
        let resent = match self.unanswered_end().cloned() {
            Some(sent) => {
                self.attempts = 1;
                self.exchange(sent).await.map(drop)
            }
            None => Ok(()),
        };
        let token = self._token.undeclare().await.map_err(zerr);
        let key = self.brain.session.undeclare(self.key).await.map_err(zerr);
        resent.and(token).and(key)
    }
}

/// Puts a suggestion, blocking rather than zenoh's default of dropping a
/// put when the link is congested: a lost suggestion would leave the step
/// sent after it unadvised, with no error anywhere.
pub(crate) async fn put_suggestion(
    session: &Session,
    key: String,
    body: Vec<u8>,
) -> zenoh::Result<()> {
    session
        .put(key, body)
        .encoding(Encoding::APPLICATION_JSON)
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .await
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The owner's refusal wins over another daemon's `unknown_brain`,
    /// whichever came first; otherwise the first refusal stays.
    #[test]
    fn a_real_refusal_beats_unknown_brain() {
        let e = |code| ProtoError::new(code, "x");
        for (first, second, kept) in [
            (ErrorCode::UnknownBrain, ErrorCode::Limit, ErrorCode::Limit),
            (ErrorCode::Limit, ErrorCode::UnknownBrain, ErrorCode::Limit),
            (ErrorCode::StaleSeq, ErrorCode::Limit, ErrorCode::StaleSeq),
        ] {
            let mut k = None;
            keep_refusal(&mut k, e(first));
            keep_refusal(&mut k, e(second));
            assert_eq!(k.map(|k| k.code), Some(kept), "{first:?} then {second:?}");
        }
        assert_eq!(refusal(b"no json").code, ErrorCode::Internal);
    }

    fn suggestion() -> Suggestion {
        Suggestion {
            v: Version,
            source: "t".into(),
            center: vec![0.0, 1.0],
            width: Width::PerAxis(vec![0.1, 0.2]),
            gain: -1.0,
            ttl_steps: 3,
        }
    }

    #[test]
    fn suggestions_are_checked_for_what_they_tell_on_their_own() {
        assert!(check_suggestion(&suggestion()).is_ok());
        let bad = |f: fn(&mut Suggestion)| {
            let mut s = suggestion();
            f(&mut s);
            match check_suggestion(&s) {
                Err(Error::Usage(m)) => m,
                other => panic!("{s:?} accepted: {other:?}"),
            }
        };
        assert!(bad(|s| s.center.clear()).contains("center is empty"));
        assert_eq!(
            bad(|s| s.center[1] = f64::NEG_INFINITY),
            "not sent: center[1] is -inf"
        );
        assert_eq!(bad(|s| s.gain = f64::NAN), "not sent: gain is NaN");
        assert_eq!(
            bad(|s| s.width = Width::Uniform(0.0)),
            "not sent: width is 0; widths must be positive"
        );
        assert_eq!(
            bad(|s| s.width = Width::PerAxis(vec![0.1, f64::NAN])),
            "not sent: width[1] is NaN"
        );
        assert!(bad(|s| s.width = Width::PerAxis(vec![0.1]))
            .contains("width has 1 values and center 2"));
        assert_eq!(
            bad(|s| s.ttl_steps = 0),
            "not sent: ttl_steps is 0; a suggestion must live at least one step"
        );
        // The daemon's ttl limit is the daemon's to check.
        let mut s = suggestion();
        s.ttl_steps = 1000;
        assert!(check_suggestion(&s).is_ok());
    }

    #[test]
    fn waits_in_words() {
        assert_eq!(wait_text(Duration::from_secs(2), 1), "2 s");
        assert_eq!(wait_text(Duration::from_millis(500), 1), "500 ms");
        assert_eq!(wait_text(Duration::from_millis(2500), 1), "2500 ms");
        assert_eq!(
            wait_text(Duration::from_secs(2), 3),
            "3 attempts of 2 s each"
        );
        let e = Error::Timeout {
            key: "topoq/v1/b/info".into(),
            attempts: 1,
            timeout: Duration::from_secs(2),
        };
        assert_eq!(e.to_string(), "no answer from topoq/v1/b/info within 2 s");
    }
}
