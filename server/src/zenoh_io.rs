//! The zenoh side of the daemon (SPEC.md section 5): per brain, queryables
//! on `step/*`, `maps` and `info`, a subscriber on `suggest/*`, a liveliness
//! subscriber on `agents/*`, and an ActionEvent put after each step. A
//! daemon-wide catch-all on `topoq/v1/**` answers every other concrete
//! query: `unknown_brain` for a brain this daemon does not serve,
//! `malformed` for a key that is no query key (an extra segment, a
//! publication's key), so that no mistyped key ends in silence.
//!
//! Per-brain queryables are declared `complete`, so a `BestMatching` query
//! for a served brain goes to them; the catch-all stays silent for the
//! keys they answer in any case, so it can never shadow a real answer.

use std::sync::Arc;
use std::time::{Duration, Instant};

use tokio::task::JoinHandle;
use topoq_proto::{
    codec, keyexpr, ActionEvent, BrainId, ErrorCode, ErrorReply, Key, KeyError, ProtoError,
    QueryShape,
};
use zenoh::bytes::Encoding;
use zenoh::query::Query;
use zenoh::sample::{Sample, SampleKind};
use zenoh::Session;

use crate::brain::{Brain, Registry};
use crate::heavy::{self, HeavyError, HeavyWork};
use crate::log_limit::LogLimit;
use crate::metrics::{Metrics, Queue};
use crate::ring::{Budget, DropOldest};

/// What the zenoh tasks share.
#[derive(Clone)]
pub struct Ctx {
    pub registry: Arc<Registry>,
    pub metrics: Arc<Metrics>,
    /// Refused suggestions are logged at most once a second.
    pub refused_suggestions: Arc<LogLimit>,
    /// So are messages dropped from a full queue.
    pub dropped: Arc<LogLimit>,
    /// The bytes every queue of the daemon holds together.
    pub budget: Arc<Budget>,
    /// The turns for heavy work, shared with HTTP (one `*/maps` query
    /// reaches every brain's snapshot at once), with zenoh's shorter wait.
    pub heavy: HeavyWork,
}

/// The pool of bytes a daemon's queues share beyond their reserves: a
/// thousand messages of the largest payload a brain takes, and at least
/// 64 MiB (every agent of 64 brains at the default limits with a step
/// waiting takes about that).
pub(crate) fn queue_budget(max_payload: usize) -> usize {
    max_payload.saturating_mul(1024).max(64 << 20)
}

/// The bytes each queue holds of its own, whatever the others hold: about
/// a thousand steps of the default 8 sensors, so that a flood on one key
/// never refuses another brain's traffic.
pub(crate) const QUEUE_RESERVE: usize = 512 << 10;

impl Ctx {
    pub fn new(registry: Arc<Registry>, metrics: Arc<Metrics>, heavy: HeavyWork) -> Ctx {
        let budget = Budget::new(
            queue_budget(registry.limits.max_payload_bytes),
            QUEUE_RESERVE,
        );
        Ctx {
            registry,
            metrics,
            refused_suggestions: Arc::new(LogLimit::new(Duration::from_secs(1))),
            dropped: Arc::new(LogLimit::new(Duration::from_secs(1))),
            budget,
            heavy,
        }
    }

    /// A queue of `capacity` for `queue` (of brain `brain`, if one),
    /// within the daemon's byte budget, that counts what it drops in
    /// `/metrics` and says so in the log.
    pub(crate) fn ring<T>(
        &self,
        capacity: usize,
        queue: Queue,
        brain: Option<&str>,
    ) -> DropOldest<T> {
        let (metrics, log) = (self.metrics.clone(), self.dropped.clone());
        let brain = brain.unwrap_or("*").to_owned();
        DropOldest::new(capacity, self.budget.clone(), move || {
            metrics.dropped(queue);
            if let Some(suppressed) = log.admit(Instant::now()) {
                // `suppressed`: drops since the last line, not logged.
                tracing::warn!(
                    %brain,
                    queue = queue.label(),
                    suppressed,
                    "queue full: a waiting message was dropped unanswered, the oldest \
                     (or, when the queues' bytes are spent, the new one; counted in \
                     topoq_dropped_total)"
                );
            }
        })
    }
}

/// A zenoh failure, without zenoh's source paths.
pub(crate) fn zerr(e: zenoh::Error) -> anyhow::Error {
    anyhow::anyhow!("zenoh: {}", topoq_proto::plain_zenoh_error(&e.to_string()))
}

async fn reply_error(query: &Query, metrics: &Metrics, e: ProtoError) {
    metrics.error(e.code);
    tracing::debug!(key = %query.key_expr(), code = %e.code, "refused: {}", e.message);
    let body = serde_json::to_vec(&ErrorReply::from(e)).unwrap_or_default();
    if let Err(err) = query
        .reply_err(body)
        .encoding(Encoding::APPLICATION_JSON)
        .await
    {
        tracing::warn!("cannot send error reply: {err}");
    }
}

/// Replies on `key`, the concrete key of what answers: a wildcard query
/// (`topoq/v1/*/info`) then tells by its replies' keys who answered.
async fn reply_ok(query: &Query, key: &str, body: Vec<u8>) {
    if let Err(err) = query
        .reply(key, body)
        .encoding(Encoding::APPLICATION_JSON)
        .await
    {
        tracing::warn!("cannot send reply: {err}");
    }
}

/// Runs one request's synchronous work so that a bug in it (a panic)
/// answers `internal` instead of ending the task that serves the brain:
/// one bad step must not take every later step of every agent with it.
/// The brain's lock recovers from the poisoning (see `brain.rs`).
fn guarded<T>(what: &str, f: impl FnOnce() -> Result<T, ProtoError>) -> Result<T, ProtoError> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).unwrap_or_else(|_| {
        tracing::error!("{what} panicked; answered as an internal error");
        Err(ProtoError::new(
            ErrorCode::Internal,
            format!("{what} failed inside the learner (a bug; see the daemon's log)"),
        ))
    })
}

/// The query's payload, refused as `too_large` before it is copied (a
/// peer can send zenoh messages far over our limit).
fn payload(query: &Query, limit: usize) -> Result<Vec<u8>, ProtoError> {
    let Some(p) = query.payload() else {
        return Ok(Vec::new());
    };
    codec::check_len(p.len(), limit)?;
    Ok(p.to_bytes().into_owned())
}

fn handle_suggestion(ctx: &Ctx, brain: &Brain, sample: &Sample) {
    let limit = ctx.registry.limits.max_payload_bytes;
    let res = (|| {
        let (_, target) = keyexpr::parse_suggest(sample.key_expr().as_str())?;
        codec::check_len(sample.payload().len(), limit)?;
        let s = codec::decode_suggestion(&sample.payload().to_bytes(), limit)?;
        guarded("the suggestion", || brain.suggest(&target, &s))
    })();
    match res {
        Ok(0) => {
            ctx.metrics.suggestion_unheard();
            tracing::debug!(brain = %brain.id, "a suggestion for all found no agent");
        }
        Ok(n) => {
            ctx.metrics.suggestion(true);
            tracing::debug!(brain = %brain.id, agents = n, "suggestion applied");
        }
        Err(e) => {
            ctx.metrics.suggestion(false);
            if let Some(suppressed) = ctx.refused_suggestions.admit(Instant::now()) {
                // `suppressed`: refusals since the last line, not logged.
                tracing::info!(
                    brain = %brain.id,
                    key = %sample.key_expr(),
                    suppressed,
                    "suggestion refused: {e}"
                )
            }
        }
    }
}

async fn handle_step(session: &Session, ctx: &Ctx, brain: &Brain, query: Query) {
    let t0 = Instant::now();
    let limit = ctx.registry.limits.max_payload_bytes;
    let res = (|| {
        let (_, agent) = keyexpr::parse_step(query.key_expr().as_str())?;
        let bytes = payload(&query, limit)?;
        let req = codec::decode_step_request(&bytes, limit)?;
        let out = guarded("the step", || brain.step(&agent, &req))?;
        Ok::<_, ProtoError>((agent, out))
    })();
    match res {
        Ok((agent, out)) => {
            let body = match codec::encode(&out.reply) {
                Ok(b) => b,
                Err(e) => return reply_error(&query, &ctx.metrics, e).await,
            };
            // Counted before the reply (its latency up to here): whoever
            // has the reply finds the step in /metrics.
            ctx.metrics.step(
                out.fresh,
                out.ended.is_some(),
                out.reply.iterations,
                t0.elapsed(),
            );
            let key = query.key_expr().to_string();
            reply_ok(&query, &key, body).await;
            // Dropping the query sends its final message now, so a client
            // that waits for the end of the query is not held up by the
            // ActionEvent below.
            drop(query);
            if out.fresh {
                let ev = ActionEvent::from_reply(agent.clone(), &out.reply);
                if let Ok(b) = codec::encode(&ev) {
                    let key = keyexpr::action(&brain.id, &agent);
                    if let Err(e) = session
                        .put(key, b)
                        .encoding(Encoding::APPLICATION_JSON)
                        .await
                    {
                        tracing::warn!("cannot publish action event: {e}");
                    }
                }
            }
        }
        Err(e) => reply_error(&query, &ctx.metrics, e).await,
    }
}

/// How many queries or samples wait for one handler. zenoh's own channel
/// blocks its receiving threads when full, so a flood on one brain's key
/// (thousands of `maps` queries) stalled every brain; a ring drops the
/// oldest waiting query instead (its asker sees the query end with no
/// reply, and `/metrics` counts it), and the receiving threads never wait
/// for us.
pub(crate) const QUEUE: usize = 256;
/// The largest step queue (or agents' liveliness queue) of one brain:
/// every agent of 4096 with a step and a retry waiting.
const MAX_STEP_QUEUE: usize = 8448;

/// Serving tasks that are aborted when dropped: a start that fails half
/// way (a declaration refused) leaves none of them serving on the session.
#[derive(Default)]
pub struct Tasks(Vec<JoinHandle<()>>);

impl Tasks {
    pub fn push(&mut self, task: JoinHandle<()>) {
        self.0.push(task);
    }

    /// The tasks, now the caller's to stop.
    pub fn into_inner(mut self) -> Vec<JoinHandle<()>> {
        std::mem::take(&mut self.0)
    }
}

impl Drop for Tasks {
    fn drop(&mut self) {
        for t in &self.0 {
            t.abort();
        }
    }
}

/// Declares everything for every brain and spawns the serving tasks.
pub async fn serve(session: &Session, ctx: Ctx) -> anyhow::Result<Tasks> {
    let mut tasks = Tasks::default();
    // Every agent may have a step waiting (and a retry of it), up to a
    // bound: the ring grows on demand, and a flood must not grow it
    // without limit.
    let step_queue = ctx
        .registry
        .limits
        .max_agents_per_brain
        .saturating_mul(2)
        .saturating_add(QUEUE)
        .min(MAX_STEP_QUEUE);
    for brain in ctx.registry.brains() {
        let id = brain.id.clone();

        let q = session
            .declare_queryable(keyexpr::step_wildcard(&id))
            .complete(true)
            .with(ctx.ring(step_queue, Queue::Step, Some(id.as_str())))
            .await
            .map_err(zerr)?;
        // Suggestions are served by the step task. zenoh's receiving
        // thread hands one session's messages to the two handlers in the
        // order they were sent, so when a step query is visible, every
        // suggestion put before it on the same session is already in
        // `sub`: those (all that are there, at most the channel's
        // capacity) go first, and that step feels them. A suggestion from
        // another session acts on whichever step follows its arrival.
        let sub = session
            .declare_subscriber(keyexpr::suggest_wildcard(&id))
            .with(ctx.ring(QUEUE, Queue::Suggest, Some(id.as_str())))
            .await
            .map_err(zerr)?;
        let (s, c, b) = (session.clone(), ctx.clone(), brain.clone());
        tasks.push(tokio::spawn(async move {
            loop {
                tokio::select! {
                    sample = sub.recv_async() => match sample {
                        Some(sample) => handle_suggestion(&c, &b, &sample),
                        None => break,
                    },
                    query = q.recv_async() => match query {
                        Some(query) => {
                            for _ in 0..QUEUE {
                                match sub.try_recv() {
                                    Some(sample) => handle_suggestion(&c, &b, &sample),
                                    None => break,
                                }
                            }
                            handle_step(&s, &c, &b, query).await
                        }
                        None => break,
                    },
                }
            }
        }));

        let q = session
            .declare_queryable(keyexpr::maps(&id))
            .complete(true)
            .with(ctx.ring(QUEUE, Queue::Maps, Some(id.as_str())))
            .await
            .map_err(zerr)?;
        let (c, b, key) = (ctx.clone(), brain.clone(), keyexpr::maps(&id));
        tasks.push(tokio::spawn(async move {
            while let Some(query) = q.recv_async().await {
                // Off the async workers (a large brain's snapshot takes long
                // enough to hold up the steps served there), and in turn
                // with HTTP's heavy work, whose memory bound it shares.
                let b = b.clone();
                let answer = heavy::run(&c.heavy, move || {
                    guarded("the maps snapshot", || b.snapshot()).and_then(|s| codec::encode(&s))
                })
                .await
                .map_err(|e| match e {
                    HeavyError::Busy(m) => ProtoError::new(ErrorCode::Limit, m),
                    HeavyError::Lost(m) => ProtoError::new(
                        ErrorCode::Internal,
                        format!("the maps snapshot did not finish: {m}"),
                    ),
                    HeavyError::Failed(e) => e,
                });
                match answer {
                    Ok(body) => reply_ok(&query, &key, body).await,
                    Err(e) => reply_error(&query, &c.metrics, e).await,
                }
            }
        }));

        let q = session
            .declare_queryable(keyexpr::info(&id))
            .complete(true)
            .with(ctx.ring(QUEUE, Queue::Info, Some(id.as_str())))
            .await
            .map_err(zerr)?;
        let (c, b, key) = (ctx.clone(), brain.clone(), keyexpr::info(&id));
        tasks.push(tokio::spawn(async move {
            while let Some(query) = q.recv_async().await {
                match guarded("the info", || Ok(b.info())).and_then(|i| codec::encode(&i)) {
                    Ok(body) => reply_ok(&query, &key, body).await,
                    Err(e) => reply_error(&query, &c.metrics, e).await,
                }
            }
        }));

        let live = session
            .liveliness()
            .declare_subscriber(keyexpr::agents_wildcard(&id))
            // Every agent may leave at once; a lost delete would leave its
            // session until the idle timeout.
            .with(ctx.ring(step_queue, Queue::Agents, Some(id.as_str())))
            .await
            .map_err(zerr)?;
        let b = brain.clone();
        tasks.push(tokio::spawn(async move {
            while let Some(sample) = live.recv_async().await {
                if sample.kind() != SampleKind::Delete {
                    continue;
                }
                if let Ok((_, agent)) = keyexpr::parse_agent_token(sample.key_expr().as_str()) {
                    if b.remove_agent(&agent) {
                        tracing::info!(brain = %b.id, %agent, "agent left: session dropped");
                    }
                }
            }
        }));
        tracing::info!(brain = %id, "serving on {}", keyexpr::step_wildcard(&id));
    }

    // One catch-all under the whole root: a query on any concrete key that
    // no queryable of ours answers gets an error reply, not silence (a
    // step key with an extra segment used to wait out its timeout).
    let q = session
        .declare_queryable(format!("{}/**", keyexpr::PREFIX))
        .with(ctx.ring(QUEUE, Queue::UnknownBrain, None).only({
            let registry = ctx.registry.clone();
            move |q: &Query| for_the_catch_all(&registry, q.key_expr().as_str())
        }))
        .await
        .map_err(zerr)?;
    let c = ctx.clone();
    tasks.push(tokio::spawn(async move {
        // The ring admits only the keys [`for_the_catch_all`] gives it (the
        // registry is fixed at start), so every query that reaches this
        // loop is one to refuse.
        while let Some(query) = q.recv_async().await {
            let e = catch_all_error(&c.registry, query.key_expr().as_str());
            reply_error(&query, &c.metrics, e).await;
        }
    }));
    Ok(tasks)
}

/// Whether the daemon-wide catch-all answers a query on `key`: a concrete
/// key that neither a served brain's queryables nor a learner's own one
/// will answer. Wildcard queries name no single key: not ours to refuse.
fn for_the_catch_all(registry: &Registry, key: &str) -> bool {
    if key.contains(['*', '$']) {
        return false;
    }
    match keyexpr::query_shape(key) {
        QueryShape::Brain(brain) => !registry.contains(brain),
        // A learner's key with a bad id has no learner to answer it.
        QueryShape::Learner => keyexpr::parse_learner_token(key).is_err(),
        QueryShape::Other => true,
    }
}

/// The catch-all's answer to a query on `key`, one that
/// [`for_the_catch_all`] admitted.
fn catch_all_error(registry: &Registry, key: &str) -> ProtoError {
    let unknown = |brain: &str| {
        ProtoError::new(
            ErrorCode::UnknownBrain,
            format!(
                "no brain named {brain:?} is served here (this daemon serves {})",
                registry.names(8)
            ),
        )
    };
    let not_a_query = |what: &str| {
        ProtoError::malformed(format!(
            "key {:?} is {what}, not a queryable: a learner answers queries on {}",
            keyexpr::shown(key),
            keyexpr::QUERY_KEYS
        ))
    };
    match Key::parse(key) {
        Ok(Key::Step { brain, .. } | Key::Maps { brain } | Key::Info { brain }) => {
            unknown(brain.as_str())
        }
        // Every daemon says the same of these, served brain or not.
        Ok(Key::Action { .. }) => not_a_query("where ActionEvents are put (subscribe to it)"),
        Ok(Key::Suggest { .. }) => not_a_query("where suggestions are put"),
        Ok(Key::Agent { .. }) => not_a_query("an agent's liveliness token"),
        // Never admitted (its learner answers it); were it, this is what
        // its silence would mean.
        Ok(Key::Learner { id }) => ProtoError::malformed(format!(
            "no learner {id} answered: it is not this daemon, and learners' ids come from \
             a query on topoq/v1/learners/*"
        )),
        // A valid brain name that is not served is the first thing wrong,
        // whatever the rest of the key holds: fixing the rest would only
        // bring this answer next.
        Err(e) => match keyexpr::brain_segment(key).map(BrainId::new) {
            Some(Ok(brain)) if !registry.contains(brain.as_str()) => unknown(brain.as_str()),
            _ => match e {
                KeyError::Shape { .. } => not_a_query("not one of the topoq/v1 key expressions"),
                e => ProtoError::from(e),
            },
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_request_that_panics_is_answered_internal_and_the_next_one_served() {
        let r: Result<(), ProtoError> = guarded("the step", || panic!("a bug"));
        let e = r.unwrap_err();
        assert_eq!(e.code, ErrorCode::Internal);
        assert!(e.message.contains("the step"), "{}", e.message);
        assert_eq!(guarded("the step", || Ok(7)).unwrap(), 7);
    }
}
