//! The step round trip over zenoh, measured from the robot's side
//! (`topoq bench`).
//!
//! Each simulated agent runs its own episode loop against one brain, as a
//! robot would, and times every step from its first query to its answer,
//! resends included (a resend is answered from the daemon's cache, so
//! timing only the last try would hide the wait and report a cheap
//! answer). The loop talks to zenoh directly rather than through
//! [`crate::Agent`], because it must see what the library hides: a second
//! reply to one query (duplicated), a reply for another (episode, seq)
//! (wrong), and a query that ended without any reply (lost, then resent
//! with the same bytes).
//!
//! Queries go to the best matching queryable, as the library's do, so a
//! second daemon serving the same brain is not asked, and its replies
//! cannot show as duplicates here: the daemon's claim check at start is
//! what catches it.

use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use topoq_proto::{codec, keyexpr, AgentId, Done, Mode, StepReply, StepRequest};
use zenoh::bytes::Encoding;
use zenoh::key_expr::KeyExpr;
use zenoh::query::QueryTarget;
use zenoh::Session;

use crate::{zerr, Brain, Error, Result};

/// What to run.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Agents stepping at once, each with its own episode state.
    pub agents: usize,
    /// Steps in all, spread evenly over the agents, so that runs with
    /// different agent counts take a similar time.
    pub steps: u64,
    /// Steps per episode, at least 2; the last one ends it (`truncated`).
    pub episode_len: u64,
    /// Greedy steps neither explore nor learn: the brain is left as it was.
    pub mode: Mode,
    /// Seeds the sensor vectors and rewards.
    pub seed: u64,
    /// How long to wait for one reply before counting it lost.
    pub timeout: Duration,
    /// Agent ids are `<prefix>-<i>`.
    pub prefix: String,
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions {
            agents: 1,
            steps: 10_000,
            episode_len: 50,
            mode: Mode::Learn,
            seed: 1,
            timeout: Duration::from_secs(2),
            prefix: "bench".into(),
        }
    }
}

/// What was seen; one named figure per field.
#[derive(Clone, Debug, Default, Serialize)]
pub struct BenchReport {
    pub agents: usize,
    /// Steps answered (each counted once, however many tries it took).
    pub steps: u64,
    pub p50_us: u64,
    pub p99_us: u64,
    pub max_us: u64,
    pub steps_per_s: f64,
    /// Queries that ended without any reply: none within the timeout, or
    /// the query ended early (no route to the brain, or the daemon's
    /// queue dropped it).
    pub lost: u64,
    /// Replies beyond the first to one query.
    pub duplicated: u64,
    /// Replies for an (episode, seq) other than the one asked.
    pub wrong: u64,
    /// Error replies (the run stops at the first one per agent).
    pub errors: u64,
    pub first_error: Option<String>,
    pub elapsed_s: f64,
}

impl BenchReport {
    /// `name value` lines, for people and for `grep`.
    pub fn lines(&self) -> String {
        let mut s = format!(
            "agents {}\nsteps {}\np50_us {}\np99_us {}\nmax_us {}\nsteps_per_s {:.0}\nlost {}\nduplicated {}\nwrong {}\nerrors {}\nelapsed_s {:.2}\n",
            self.agents,
            self.steps,
            self.p50_us,
            self.p99_us,
            self.max_us,
            self.steps_per_s,
            self.lost,
            self.duplicated,
            self.wrong,
            self.errors,
            self.elapsed_s
        );
        if let Some(e) = &self.first_error {
            s.push_str(&format!("first_error {e}\n"));
        }
        s
    }
}

/// One agent's tallies.
#[derive(Default)]
struct Tally {
    rtt_us: Vec<u64>,
    lost: u64,
    duplicated: u64,
    wrong: u64,
    error: Option<String>,
}

/// How one query went.
enum Answer {
    /// The first reply for the (episode, seq) asked, and when it came.
    Reply(StepReply, Instant),
    /// Only replies for another (episode, seq), or undecodable ones
    /// (counted as wrong): asked again, but not lost.
    Wrong,
    /// No reply at all, after `Duration`.
    Lost(Duration),
    Refused(String),
}

async fn ask(
    session: &Session,
    key: &KeyExpr<'static>,
    body: &[u8],
    want: (u64, u64),
    timeout: Duration,
    t: &mut Tally,
) -> Result<Answer> {
    let t0 = Instant::now();
    let replies = session
        .get(key)
        .payload(body.to_vec())
        .encoding(Encoding::APPLICATION_JSON)
        .target(QueryTarget::BestMatching)
        // Every reply: zenoh's default consolidation keeps one per key,
        // which would hide exactly the duplicates this counts.
        .consolidation(zenoh::query::ConsolidationMode::None)
        .timeout(timeout)
        .await
        .map_err(zerr)?;
    let mut first: Option<(StepReply, Instant)> = None;
    let mut refused = None;
    let mut any = false;
    // The channel closes when every queryable has finished, so draining it
    // is what reveals duplicates.
    while let Ok(reply) = replies.recv_async().await {
        match reply.result() {
            Ok(sample) => {
                any = true;
                // A reply that is no StepReply is a wrong one to count, not
                // the end of the run.
                let Ok(r) = serde_json::from_slice::<StepReply>(&sample.payload().to_bytes())
                else {
                    t.wrong += 1;
                    continue;
                };
                if (r.episode, r.seq) != want {
                    t.wrong += 1;
                } else if first.is_some() {
                    t.duplicated += 1;
                } else {
                    first = Some((r, Instant::now()));
                }
            }
            Err(e) => {
                let bytes = e.payload().to_bytes();
                // zenoh's "Timeout": the query got nothing in time (lost).
                if crate::is_zenoh_timeout(&bytes) {
                    continue;
                }
                crate::keep_refusal(&mut refused, crate::refusal(&bytes));
            }
        }
    }
    Ok(match (first, refused) {
        (Some((r, at)), _) => Answer::Reply(r, at),
        (None, Some(e)) => Answer::Refused(e.to_string()),
        (None, None) if any => Answer::Wrong,
        (None, None) => Answer::Lost(t0.elapsed()),
    })
}

/// The pause before resending a query that ended without a reply before
/// its timeout.
const RETRY_PAUSE: Duration = Duration::from_millis(100);

/// Round trips reserved for up front, per agent and in all.
const RESERVE: u64 = 1 << 20;

/// One agent's episode loop: `steps` steps, each retried (same bytes)
/// until answered, up to 5 tries.
async fn agent_loop(
    brain: Brain,
    index: usize,
    steps: u64,
    sensor_dim: usize,
    o: BenchOptions,
) -> Result<Tally> {
    let id =
        AgentId::new(format!("{}-{index}", o.prefix)).map_err(|e| Error::Usage(e.to_string()))?;
    let session = brain.session.clone();
    let _token = session
        .liveliness()
        .declare_token(keyexpr::agent_token(&brain.id, &id))
        .await
        .map_err(zerr)?;
    let key = session
        .declare_keyexpr(keyexpr::step(&brain.id, &id))
        .await
        .map_err(zerr)?;
    let mut rng = ChaCha8Rng::seed_from_u64(o.seed.wrapping_add(index as u64));
    // Episode ids from the clock, as the client's agents take them: a rerun
    // with the same seed while the last run's sessions linger must not hit
    // their cached replies.
    let mut episode = crate::first_episode();
    let mut seq = 0u64;
    let mut t = Tally {
        // Grows past this if it must; a huge --steps must not reserve it all.
        rtt_us: Vec::with_capacity(steps.min(RESERVE) as usize),
        ..Tally::default()
    };
    let len = o.episode_len;
    for _ in 0..steps {
        let sensors: Vec<f64> = (0..sensor_dim)
            .map(|_| rng.random_range(0.0..1.0))
            .collect();
        let mut req = if seq == 0 {
            StepRequest::start(episode, sensors)
        } else {
            StepRequest::next(episode, seq, sensors, rng.random_range(-0.1..0.1))
        };
        if seq + 1 == len {
            req.done = Some(Done::Truncated);
        }
        req.mode = o.mode;
        let body = codec::encode(&req)?;
        let mut answered = false;
        let t0 = Instant::now();
        for _ in 0..5 {
            match ask(&session, &key, &body, (episode, seq), o.timeout, &mut t).await? {
                Answer::Reply(r, at) => {
                    // A step must bring an action, and an ending none.
                    if r.action.is_some() == req.done.is_some() {
                        t.wrong += 1;
                    }
                    // Up to the reply, as a robot's `step` returns then;
                    // the wait for the query's end only counts duplicates.
                    t.rtt_us.push(at.duration_since(t0).as_micros() as u64);
                    answered = true;
                    break;
                }
                Answer::Wrong => {}
                Answer::Lost(after) => {
                    t.lost += 1;
                    // Ended at once (no route yet, a restarting daemon):
                    // five tries back to back would all meet the same.
                    if after < o.timeout {
                        tokio::time::sleep(RETRY_PAUSE.min(o.timeout)).await;
                    }
                }
                Answer::Refused(e) => {
                    t.error = Some(e);
                    return Ok(t);
                }
            }
        }
        if !answered {
            t.error = Some(format!("{key}: no answer after 5 tries"));
            return Ok(t);
        }
        if req.done.is_some() {
            episode += 1;
            seq = 0;
        } else {
            seq += 1;
        }
    }
    Ok(t)
}

/// The value at quantile `q` of sorted samples (nearest rank).
fn quantile(sorted: &[u64], q: f64) -> u64 {
    if sorted.is_empty() {
        return 0;
    }
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// The most agents a bench runs: each is a task and a zenoh liveliness
/// token, and a daemon takes at most a few thousand per brain (1024 by
/// default), so more would only exhaust memory here and flood it there.
pub const MAX_AGENTS: usize = 4096;

/// Runs the agents at once against `brain` and gathers their figures.
pub async fn run(brain: &Brain, o: &BenchOptions) -> Result<BenchReport> {
    if o.agents == 0 || o.steps == 0 {
        return Err(Error::Usage(
            "bench needs at least one agent and one step".into(),
        ));
    }
    if o.agents > MAX_AGENTS {
        return Err(Error::Usage(format!(
            "bench runs at most {MAX_AGENTS} agents, got {}",
            o.agents
        )));
    }
    if o.steps < o.agents as u64 {
        return Err(Error::Usage(format!(
            "{} steps for {} agents: every agent needs a step, or the report would count \
             agents that never stepped",
            o.steps, o.agents
        )));
    }
    if o.episode_len < 2 {
        return Err(Error::Usage(format!(
            "bench episodes need at least 2 steps (a first step and the ending one), got {}",
            o.episode_len
        )));
    }
    let info = brain.info().await?;
    let per = o.steps / o.agents as u64;
    let extra = o.steps % o.agents as u64;
    let t0 = Instant::now();
    let tasks: Vec<_> = (0..o.agents)
        .map(|i| {
            let steps = per + u64::from((i as u64) < extra);
            tokio::spawn(agent_loop(
                brain.clone(),
                i,
                steps,
                info.sensor_dim,
                o.clone(),
            ))
        })
        .collect();
    let mut all = Vec::with_capacity(o.steps.min(RESERVE) as usize);
    let mut r = BenchReport {
        agents: o.agents,
        ..BenchReport::default()
    };
    let mut tasks = tasks.into_iter();
    while let Some(task) = tasks.next() {
        let t = task
            .await
            .map_err(|e| Error::Usage(format!("bench agent failed: {e}")))
            .and_then(|t| t);
        let t = match t {
            Ok(t) => t,
            Err(e) => {
                // The others would go on stepping the brain (a library
                // caller's process does not exit here).
                for rest in tasks {
                    rest.abort();
                }
                return Err(e);
            }
        };
        all.extend_from_slice(&t.rtt_us);
        r.lost += t.lost;
        r.duplicated += t.duplicated;
        r.wrong += t.wrong;
        if let Some(e) = t.error {
            r.errors += 1;
            r.first_error.get_or_insert(e);
        }
    }
    let elapsed = t0.elapsed().as_secs_f64();
    all.sort_unstable();
    r.steps = all.len() as u64;
    r.p50_us = quantile(&all, 0.50);
    r.p99_us = quantile(&all, 0.99);
    r.max_us = all.last().copied().unwrap_or(0);
    r.elapsed_s = elapsed;
    r.steps_per_s = if elapsed > 0.0 {
        r.steps as f64 / elapsed
    } else {
        0.0
    };
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::quantile;

    #[test]
    fn nearest_rank_quantiles() {
        let v: Vec<u64> = (1..=100).collect();
        assert_eq!(quantile(&v, 0.5), 50);
        assert_eq!(quantile(&v, 0.99), 99);
        assert_eq!(quantile(&v, 1.0), 100);
        assert_eq!(quantile(&[7], 0.99), 7);
        assert_eq!(quantile(&[], 0.5), 0);
    }
}
