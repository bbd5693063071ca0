//! Named brains and the registry that holds them.
//!
//! A [`Brain`] is one learner shared by many agents, behind a
//! `std::sync::Mutex`: every operation on it is short and CPU-bound (one
//! step, one snapshot) and never awaits while holding the lock, so a tokio
//! mutex would only add cost. Holding the lock for a whole snapshot is what
//! makes snapshots consistent: they are taken between two steps, never torn.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, TryLockError};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use topoq_proto::{
    AgentId, Axis, BrainId, Done, ErrorCode, Info, Limits, NeuronSnapshot, ProtoError, Snapshot,
    StepRequest, SuggestTarget, Suggestion, Version,
};

use crate::aside;
use crate::learn::config::{LearnerConfig, Method as LearnMethod};
use crate::learn::learner::{AgentState, AnyLearner, Learner};
use crate::learn::suggestion::Suggestion as FieldSuggestion;
use crate::session::{self, AgentSession, Outcome};

/// Episodes `/stats` reports on (the latest ones).
pub const STATS_WINDOW: usize = 100;
/// Episodes kept for the dashboard's learning curve: 16 bytes each, so a
/// long curve costs little, and a curve of only 100 would not show a run.
pub const CURVE_KEPT: usize = 2000;
/// How long one request for an agent's field keeps that agent's decisions
/// traced: a page polling every second keeps it on; a closed page stops
/// costing anything at the agent's first step after this.
pub const WATCH: Duration = Duration::from_secs(30);

/// One ended episode, as `/stats` reports it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EpisodeRecord {
    /// Requests in the episode (the `seq` of its `done` request).
    pub steps: u64,
    /// Ended `terminated` with a positive final reward.
    pub success: bool,
}

/// The episodes a brain keeps for `/stats` and `/curve`, as its file holds
/// them (beside the learner, under `service.episodes`), so that both
/// survive a restart.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeLog {
    /// Episodes that fell off the front of the kept ones.
    pub dropped: u64,
    /// The kept episodes' steps and successes, oldest first.
    pub steps: Vec<u64>,
    pub success: Vec<bool>,
}

/// What the service keeps of a brain in its file, beside the learner.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServiceRecord {
    pub episodes: EpisodeLog,
}

impl ServiceRecord {
    /// Checks a loaded record: the two columns must pair up. More than
    /// [`CURVE_KEPT`] episodes (an edited file) keeps the latest ones.
    pub fn check(mut self) -> Result<ServiceRecord, String> {
        let e = &mut self.episodes;
        if e.steps.len() != e.success.len() {
            return Err(format!(
                "service.episodes: {} steps but {} successes",
                e.steps.len(),
                e.success.len()
            ));
        }
        let extra = e.steps.len().saturating_sub(CURVE_KEPT);
        e.steps.drain(..extra);
        e.success.drain(..extra);
        e.dropped = e.dropped.saturating_add(extra as u64);
        Ok(self)
    }
}

struct State {
    learner: AnyLearner,
    agents: HashMap<AgentId, AgentSession>,
    /// When each agent last sent a request that was answered.
    seen: HashMap<AgentId, Instant>,
    /// Suggestions for agents that have not stepped yet, and when the
    /// latest came: a teacher may advise an agent's very first decision.
    /// The agent's first step takes them into its new session.
    early: HashMap<AgentId, (AgentState, Instant)>,
    recent: VecDeque<EpisodeRecord>,
    /// Episodes that fell off the front of `recent`.
    dropped: u64,
    /// Agents whose field someone asked for, until when.
    watched: HashMap<AgentId, Instant>,
}

/// One named learner and its agents' sessions.
pub struct Brain {
    pub id: BrainId,
    /// The configuration it was created with, for `reset`.
    config: LearnerConfig,
    state: Mutex<State>,
    max_agents: usize,
    max_suggestion_ttl: u32,
    /// Set when something worth saving changed since the last save.
    dirty: AtomicBool,
    /// Set when an episode ended since the last save (saved promptly).
    episode_ended: AtomicBool,
    /// Set while this brain's steps are slow: its work runs aside from
    /// the async workers ([`crate::aside`]).
    slow: AtomicBool,
    /// Steps that ran aside, for `/metrics`.
    steps_aside: AtomicU64,
}

/// Wire method name of a learner configuration.
pub fn method(cfg: &LearnerConfig) -> topoq_proto::Method {
    match cfg.method {
        LearnMethod::Nfq => topoq_proto::Method::Nfq,
        LearnMethod::Discrete => topoq_proto::Method::Discrete,
        LearnMethod::Random => topoq_proto::Method::Random,
    }
}

fn axes(l: &AnyLearner) -> Vec<Axis> {
    l.action_space()
        .axes()
        .iter()
        .map(|a| Axis {
            name: a.name.clone(),
            unit: a.unit.clone(),
            min: a.min,
            max: a.max,
            cells: a.cells,
            limit: a.limit,
        })
        .collect()
}

fn internal(e: impl std::fmt::Display) -> ProtoError {
    ProtoError::new(ErrorCode::Internal, e.to_string())
}

impl Brain {
    pub fn new(id: BrainId, learner: AnyLearner, limits: &Limits) -> Brain {
        Brain {
            id,
            config: learner.config().clone(),
            state: Mutex::new(State {
                learner,
                agents: HashMap::new(),
                seen: HashMap::new(),
                early: HashMap::new(),
                recent: VecDeque::new(),
                dropped: 0,
                watched: HashMap::new(),
            }),
            max_agents: limits.max_agents_per_brain,
            max_suggestion_ttl: limits.max_suggestion_ttl,
            dirty: AtomicBool::new(false),
            episode_ended: AtomicBool::new(false),
            slow: AtomicBool::new(false),
            steps_aside: AtomicU64::new(0),
        }
    }

    /// The brain's lock. While the brain is slow and the lock is taken,
    /// the wait for it runs aside from the async workers, since a step
    /// may hold it for long; a free lock is taken at once.
    fn lock(&self) -> MutexGuard<'_, State> {
        match self.state.try_lock() {
            Ok(st) => st,
            Err(TryLockError::Poisoned(p)) => p.into_inner(),
            Err(TryLockError::WouldBlock) => aside::run(self.is_slow(), || self.lock_here()).0,
        }
    }

    /// A poisoned lock is still used. Inputs are checked before anything
    /// changes, so only a bug can panic under the lock, and it may leave
    /// that one step part-done; serving on (the panic is logged, the step
    /// answered `internal`) beats refusing every agent from then on.
    fn lock_here(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Whether the last decision served held the lock for
    /// [`aside::SLOW_STEP`] or more. Retries and episode ends, which
    /// decide nothing, leave it as it was.
    pub fn is_slow(&self) -> bool {
        self.slow.load(Ordering::Relaxed)
    }

    /// How many steps ran aside from the async workers.
    pub fn steps_aside(&self) -> u64 {
        self.steps_aside.load(Ordering::Relaxed)
    }

    /// Answers one step request for `agent` (SPEC.md section 5), aside
    /// from the async workers while the brain is slow.
    pub fn step(&self, agent: &AgentId, req: &StepRequest) -> Result<Outcome, ProtoError> {
        let (out, aside) = aside::run(self.is_slow(), || self.step_here(agent, req));
        if aside {
            self.steps_aside.fetch_add(1, Ordering::Relaxed);
        }
        out
    }

    fn step_here(&self, agent: &AgentId, req: &StepRequest) -> Result<Outcome, ProtoError> {
        let mut st = self.lock_here();
        // After the lock: both the session times and how long this
        // decision held the lock count from here.
        let now = Instant::now();
        let State {
            learner,
            agents,
            seen,
            early,
            recent,
            dropped,
            watched,
        } = &mut *st;
        let learned_before = learner.counters().learner_steps;
        let out = match agents.get_mut(agent) {
            Some(sess) => {
                let watching = match watched.get(agent) {
                    Some(until) if now < *until => true,
                    Some(_) => {
                        watched.remove(agent);
                        false
                    }
                    None => false,
                };
                // Tracing must be on while the step decides, but only a step
                // that is served may start or end a watch's trace: a refused
                // one changes nothing.
                let was_tracing = sess.agent.is_tracing();
                if watching {
                    sess.agent.set_field_trace(true);
                }
                match session::step(learner, sess, false, req) {
                    Ok(out) => {
                        if !watching {
                            sess.agent.set_field_trace(false);
                        }
                        out
                    }
                    Err(e) => {
                        if !was_tracing {
                            sess.agent.set_field_trace(false);
                        }
                        return Err(e);
                    }
                }
            }
            None => {
                session::check_input(learner, req)?;
                if agents.len() >= self.max_agents {
                    return Err(ProtoError::limit(format!(
                        "brain {} already has {} agents (the limit)",
                        self.id, self.max_agents
                    )));
                }
                // Suggestions made before this first step shape it.
                let mut sess = AgentSession::default();
                let since = early.remove(agent).map(|(state, since)| {
                    sess.agent = state;
                    since
                });
                match session::step(learner, &mut sess, true, req) {
                    Ok(out) => {
                        agents.insert(agent.clone(), sess);
                        out
                    }
                    Err(e) => {
                        // A refused step leaves the session as it was, so
                        // the suggestions wait on for the next attempt.
                        if let Some(since) = since {
                            early.insert(agent.clone(), (sess.agent, since));
                        }
                        return Err(e);
                    }
                }
            }
        };
        seen.insert(agent.clone(), now);
        // A greedy step that follows learning steps still learns their last
        // transition, so it too leaves something to save.
        let learned = learner.counters().learner_steps != learned_before;
        if out.fresh && (req.mode == topoq_proto::Mode::Learn || learned) {
            self.dirty.store(true, Ordering::Release);
        }
        if let Some(done) = out.ended {
            recent.push_back(EpisodeRecord {
                steps: req.seq,
                success: done == Done::Terminated && req.reward.unwrap_or(0.0) > 0.0,
            });
            if recent.len() > CURVE_KEPT {
                recent.pop_front();
                *dropped = dropped.saturating_add(1);
            }
            self.dirty.store(true, Ordering::Release);
            self.episode_ended.store(true, Ordering::Release);
        }
        if out.fresh && out.reply.action.is_some() {
            self.slow
                .store(now.elapsed() >= aside::SLOW_STEP, Ordering::Relaxed);
        }
        Ok(out)
    }

    /// Validates a suggestion and adds it to one agent's field or to every
    /// agent's with a session. Returns how many agents received it (a
    /// suggestion held for an agent's first step counts one).
    pub fn suggest(&self, target: &SuggestTarget, s: &Suggestion) -> Result<usize, ProtoError> {
        let mut st = self.lock();
        let d = st.learner.action_space().dims();
        // The daemon's limit, or the brain's configured one if lower: a
        // refusal then names the limit that applies.
        let ttl = (st.learner.config().explore.max_suggestion_ttl).min(self.max_suggestion_ttl);
        s.validate(d, ttl)?;
        let field = FieldSuggestion {
            center: s.center.clone(),
            width: (0..d)
                .map(|i| s.width.along(i).unwrap_or(f64::NAN))
                .collect(),
            gain: s.gain,
            ttl_steps: s.ttl_steps,
        };
        let State {
            learner,
            agents,
            early,
            ..
        } = &mut *st;
        match target {
            SuggestTarget::Agent(a) => match agents.get_mut(a) {
                Some(sess) => learner
                    .suggest(&mut sess.agent, field)
                    .map_err(session::step_error)
                    .map(|()| 1),
                None => self.suggest_early(learner, early, a, field).map(|()| 1),
            },
            SuggestTarget::All => {
                // Checked up front, so a bad suggestion is refused (and
                // counted so) even when no agent is there to get it.
                let field = learner
                    .check_suggestion(field)
                    .map_err(session::step_error)?;
                for sess in agents.values_mut() {
                    learner
                        .suggest(&mut sess.agent, field.clone())
                        .map_err(session::step_error)?;
                }
                Ok(agents.len())
            }
        }
    }

    /// Holds a suggestion for an agent that has not stepped yet (its
    /// session begins with its first step), so that the first decision can
    /// be advised too. At most `max_agents` agents wait so; the idle
    /// timeout or a reset drops what they hold. The agent's token going
    /// away does not: a robot that reconnects declares a new token, and
    /// the old one's removal may reach the daemon after the new session's
    /// first suggestion.
    fn suggest_early(
        &self,
        learner: &AnyLearner,
        early: &mut HashMap<AgentId, (AgentState, Instant)>,
        agent: &AgentId,
        s: FieldSuggestion,
    ) -> Result<(), ProtoError> {
        // The learner refuses a suggestion before it changes the state, so
        // a refused one leaves the hold (and its time) as it was.
        let now = Instant::now();
        if let Some((held, at)) = early.get_mut(agent) {
            learner.suggest(held, s).map_err(session::step_error)?;
            *at = now;
            return Ok(());
        }
        // A bad suggestion is refused as such, full table or not.
        let mut held = AgentState::default();
        learner.suggest(&mut held, s).map_err(session::step_error)?;
        if early.len() >= self.max_agents {
            return Err(ProtoError::limit(format!(
                "brain {} already holds suggestions for {} agents that have not stepped yet \
                 (the limit)",
                self.id, self.max_agents
            )));
        }
        early.insert(agent.clone(), (held, now));
        Ok(())
    }

    pub fn info(&self) -> Info {
        let st = self.lock();
        let l = &st.learner;
        let c = l.counters();
        Info {
            v: Version,
            brain: self.id.clone(),
            method: method(l.config()),
            sensor_dim: l.config().sensor_dim,
            axes: axes(l),
            // A growing map's current size, not its configured maximum;
            // none for random actions, which have no state map (as their
            // snapshot lists no neurons).
            neurons: l.state_map().map_or(0, |sm| sm.neurons()),
            learner_steps: c.learner_steps,
            episodes: c.episodes,
            decisions: c.decisions,
        }
    }

    /// The whole snapshot. Only the flat copies are made under the lock
    /// (one slice copy per neuron); nesting the Q-maps by axis, which
    /// costs ten times more (about 180 us against 15 at the
    /// defaults), happens after it is released, so a `/maps` request
    /// holds up the brain's steps as little as it can.
    pub fn snapshot(&self) -> Result<Snapshot, ProtoError> {
        let (head, cells, flat) = {
            let st = self.lock();
            let l = &st.learner;
            let c = l.counters();
            let cells: Vec<usize> = l.action_space().axes().iter().map(|a| a.cells).collect();
            let mut flat: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
            if let (Some(sm), Some(q)) = (l.state_map(), l.q_maps()) {
                // The map's current neurons: a growing map's Q-maps hold
                // rows for its capacity, the ones beyond unused.
                flat = (0..sm.neurons())
                    .map(|s| (sm.prototype(s).to_vec(), q.q_map(s).to_vec()))
                    .collect();
            }
            let head = Snapshot {
                v: Version,
                brain: self.id.clone(),
                learner_steps: c.learner_steps,
                episodes: c.episodes,
                sensor_dim: l.config().sensor_dim,
                axes: axes(l),
                neurons: Vec::new(),
            };
            (head, cells, flat)
        };
        let neurons = flat
            .into_iter()
            .enumerate()
            .map(|(s, (prototype, q))| NeuronSnapshot::new(s, prototype, &q, &cells))
            .collect::<Result<Vec<_>, _>>()
            .map_err(internal)?;
        Ok(Snapshot { neurons, ..head })
    }

    /// One neuron's prototype and flat Q-map, with the action cells.
    pub fn neuron(&self, s: usize) -> Option<(Vec<f64>, Vec<f64>, Vec<usize>)> {
        let st = self.lock();
        let l = &st.learner;
        let (sm, q) = (l.state_map()?, l.q_maps()?);
        if s >= sm.neurons() {
            return None;
        }
        let cells = l.action_space().axes().iter().map(|a| a.cells).collect();
        Some((sm.prototype(s).to_vec(), q.q_map(s).to_vec(), cells))
    }

    /// The learner's versioned document with the kept episodes (what a
    /// checkpoint writes). The bytes include the RNG state, so equal bytes
    /// mean an unchanged brain.
    pub fn document(&self) -> Vec<u8> {
        let (learner, record) = Self::copy_for_document(&self.lock());
        crate::learn::state::to_document_with(&learner, Some(&record))
    }

    /// [`Brain::document`] for a checkpoint: also clears the dirty flags.
    pub fn checkpoint_document(&self) -> Vec<u8> {
        let (learner, record) = {
            let st = self.lock();
            self.dirty.store(false, Ordering::Release);
            self.episode_ended.store(false, Ordering::Release);
            Self::copy_for_document(&st)
        };
        crate::learn::state::to_document_with(&learner, Some(&record))
    }

    /// What a document holds, copied under the lock so that the JSON is
    /// written after it is released: at 128 neurons the copy takes about
    /// 10 us and the JSON 1.2 ms (the default 256 write twice the bytes),
    /// which every checkpoint (up to one per 0.8 s while episodes end)
    /// would otherwise hold all the brain's agents up for.
    fn copy_for_document(st: &State) -> (AnyLearner, ServiceRecord) {
        let record = ServiceRecord {
            episodes: EpisodeLog {
                dropped: st.dropped,
                steps: st.recent.iter().map(|e| e.steps).collect(),
                success: st.recent.iter().map(|e| e.success).collect(),
            },
        };
        (st.learner.clone(), record)
    }

    /// Puts back the episodes a brain file kept (see [`ServiceRecord::check`]).
    pub fn restore(&self, record: ServiceRecord) {
        let mut st = self.lock();
        let e = record.episodes;
        st.dropped = e.dropped;
        st.recent = e
            .steps
            .into_iter()
            .zip(e.success)
            .map(|(steps, success)| EpisodeRecord { steps, success })
            .collect();
    }

    /// Marks the brain as needing a save again after a failed write, as
    /// soon as an ended episode would make it due: what the write should
    /// have kept is still only in memory.
    pub fn mark_dirty(&self) {
        self.dirty.store(true, Ordering::Release);
        self.episode_ended.store(true, Ordering::Release);
    }

    pub fn is_dirty(&self) -> bool {
        self.dirty.load(Ordering::Acquire)
    }

    pub fn episode_ended_since_save(&self) -> bool {
        self.episode_ended.load(Ordering::Acquire)
    }

    /// Back to a fresh learner from the original configuration; every agent
    /// session is dropped.
    pub fn reset(&self) -> Result<(), ProtoError> {
        let fresh = AnyLearner::new(self.config.clone()).map_err(internal)?;
        let mut st = self.lock();
        st.learner = fresh;
        st.agents.clear();
        st.seen.clear();
        st.early.clear();
        st.recent.clear();
        st.dropped = 0;
        st.watched.clear();
        // Due at once, like an ended episode: a crash soon after a reset
        // must not bring the old maps back.
        self.mark_dirty();
        Ok(())
    }

    pub fn agents(&self) -> usize {
        self.lock().agents.len()
    }

    /// Drops an agent's session (its liveliness token went away).
    pub fn remove_agent(&self, agent: &AgentId) -> bool {
        let mut st = self.lock();
        st.seen.remove(agent);
        st.watched.remove(agent);
        st.agents.remove(agent).is_some()
    }

    /// Drops the sessions of agents silent for longer than `idle` at
    /// `now`, and suggestions held that long for agents that never
    /// stepped; returns how many sessions went.
    pub fn drop_idle(&self, now: Instant, idle: Duration) -> usize {
        let mut st = self.lock();
        let State {
            agents,
            seen,
            early,
            watched,
            ..
        } = &mut *st;
        early.retain(|_, (_, t)| now.saturating_duration_since(*t) <= idle);
        let before = agents.len();
        seen.retain(|id, t| {
            let keep = now.saturating_duration_since(*t) <= idle;
            if !keep {
                agents.remove(id);
                watched.remove(id);
            }
            keep
        });
        before - agents.len()
    }

    pub fn stats(&self) -> Stats {
        let st = self.lock();
        let c = st.learner.counters();
        let skip = st.recent.len().saturating_sub(STATS_WINDOW);
        let last: Vec<EpisodeRecord> = st.recent.iter().skip(skip).copied().collect();
        let n = last.len();
        let curve: Vec<u64> = last.iter().map(|e| e.steps).collect();
        Stats {
            brain: self.id.clone(),
            episodes: c.episodes,
            learner_steps: c.learner_steps,
            agents: st.agents.len(),
            window: n,
            success_rate: (n > 0)
                .then(|| last.iter().filter(|e| e.success).count() as f64 / n as f64),
            // Summed wide: the counts may come from an edited state file.
            mean_steps: (n > 0)
                .then(|| curve.iter().map(|&s| s as u128).sum::<u128>() as f64 / n as f64),
            learning_curve: curve,
        }
    }

    /// The dashboard's learning curve: every kept episode, and trailing
    /// moving averages over `window` episodes (fewer at the start).
    pub fn curve(&self, window: usize) -> Curve {
        let st = self.lock();
        let window = window.max(1);
        let steps: Vec<u64> = st.recent.iter().map(|e| e.steps).collect();
        let success: Vec<bool> = st.recent.iter().map(|e| e.success).collect();
        let (mut mean_steps, mut success_rate) = (Vec::new(), Vec::new());
        // Wide, as in `stats`: no sum of u64 counts overflows a u128.
        let (mut sum, mut wins) = (0u128, 0usize);
        for i in 0..steps.len() {
            sum += steps[i] as u128;
            wins += usize::from(success[i]);
            if i >= window {
                sum -= steps[i - window] as u128;
                wins -= usize::from(success[i - window]);
            }
            let n = (i + 1).min(window) as f64;
            mean_steps.push(sum as f64 / n);
            success_rate.push(wins as f64 / n);
        }
        Curve {
            brain: self.id.clone(),
            episodes: st.learner.counters().episodes,
            first: st.dropped.saturating_add(1),
            window,
            steps,
            success,
            mean_steps,
            success_rate,
        }
    }

    /// The agents present, for the dashboard's picker.
    pub fn agent_views(&self, now: Instant) -> Vec<AgentView> {
        let st = self.lock();
        let mut v: Vec<AgentView> = st
            .agents
            .iter()
            .map(|(id, s)| AgentView {
                agent: id.clone(),
                episode: s.episode,
                seq: s.last_seq,
                ended: s.ended,
                winner_neuron: s.agent.last_winner(),
                action: s.last_decision.as_ref().and_then(|d| d.action.clone()),
                idle_s: st
                    .seen
                    .get(id)
                    .map(|t| now.saturating_duration_since(*t).as_secs_f64()),
                watched: st.watched.get(id).is_some_and(|t| now < *t),
            })
            .collect();
        v.sort_by(|a, b| a.agent.cmp(&b.agent));
        v
    }

    /// The field of `agent`'s latest decision. Asking also turns tracing on
    /// for that agent (for [`WATCH`]), so the first answer may be that
    /// there is nothing yet: the agent's next decision fills it.
    pub fn field(&self, agent: &str, now: Instant) -> Result<FieldView, ViewError> {
        let mut st = self.lock();
        let method = method(st.learner.config());
        if method == topoq_proto::Method::Random {
            return Err(ViewError::Conflict(format!(
                "brain {} is a random learner: it has no field and no Q-maps",
                self.id
            )));
        }
        let axes = axes(&st.learner);
        let space = st.learner.action_space().clone();
        let State {
            agents, watched, ..
        } = &mut *st;
        let (id, sess) = agents
            .iter_mut()
            .find(|(id, _)| id.as_str() == agent)
            .ok_or_else(|| {
                ViewError::NotFound(format!(
                    "brain {} has no agent {:?}",
                    self.id,
                    topoq_proto::keyexpr::shown(agent)
                ))
            })?;
        watched.insert(id.clone(), now + WATCH);
        sess.agent.set_field_trace(true);
        let (Some(t), Some(d)) = (sess.agent.field_trace(), &sess.last_decision) else {
            return Err(ViewError::NotFound(format!(
                "agent {agent} has no traced decision yet: its field is recorded from its next \
                 decision on, for {} s after each request",
                WATCH.as_secs()
            )));
        };
        let coords = |c: usize| space.coords_vec(c);
        Ok(FieldView {
            brain: self.id.clone(),
            agent: id.clone(),
            method,
            episode: d.episode,
            seq: d.seq,
            axes,
            cells: space.axes().iter().map(|a| a.cells).collect(),
            action: d.action.clone().unwrap_or_default(),
            cell: d.cell.clone().unwrap_or_default(),
            q: d.q,
            explored: d.explored,
            settled: d.settled,
            iterations: d.iterations,
            suggested: d.suggested,
            end: t.end,
            temperature: t.temperature,
            stoch_cell: t.stoch_cell.map(coords),
            winner: t
                .winner
                .iter()
                .map(|(c, y)| WinnerCell {
                    cell: coords(*c),
                    y: *y,
                })
                .collect(),
            winner_neuron: sess.agent.last_winner(),
            parts: FieldParts {
                q: t.q.clone(),
                exploration: t.exploration.clone(),
                suggestions: t.suggestions.clone(),
                input: t.input.clone(),
                settled: t.settled.clone(),
            },
        })
    }

    /// Ends a watch early: the agent's next step drops its trace.
    pub fn unwatch(&self, agent: &AgentId) {
        self.lock().watched.remove(agent);
    }

    /// Every reference vector, each component times the state map's
    /// distance weight, so that a projection sees the metric the map uses.
    pub fn weighted_prototypes(&self) -> Option<Vec<Vec<f64>>> {
        let st = self.lock();
        let sm = st.learner.state_map()?;
        let scale = &st.learner.config().state_map.scale;
        Some(
            (0..sm.neurons())
                .map(|s| {
                    sm.prototype(s)
                        .iter()
                        .enumerate()
                        .map(|(i, w)| w * scale.get(i).copied().unwrap_or(1.0))
                        .collect()
                })
                .collect(),
        )
    }
}

/// Why a dashboard view cannot be given.
#[derive(Debug, Clone, PartialEq)]
pub enum ViewError {
    NotFound(String),
    Conflict(String),
}

/// `/brains/{brain}/curve`.
#[derive(Debug, Clone, Serialize)]
pub struct Curve {
    pub brain: BrainId,
    /// Episodes the brain has ended in all (saved runs included).
    pub episodes: u64,
    /// The ordinal of the first episode below among all those the clients
    /// reported to this brain (restarts included).
    pub first: u64,
    pub window: usize,
    /// Steps per episode, oldest first (at most [`CURVE_KEPT`]).
    pub steps: Vec<u64>,
    pub success: Vec<bool>,
    /// Trailing moving averages over `window` episodes.
    pub mean_steps: Vec<f64>,
    pub success_rate: Vec<f64>,
}

/// One agent in `/brains/{brain}/agents`.
#[derive(Debug, Clone, Serialize)]
pub struct AgentView {
    pub agent: AgentId,
    pub episode: u64,
    pub seq: u64,
    pub ended: bool,
    /// The state neuron its latest decision activated most (the SM1 winner).
    pub winner_neuron: Option<usize>,
    pub action: Option<Vec<f64>>,
    pub idle_s: Option<f64>,
    /// Its decisions are being traced for a field view.
    pub watched: bool,
}

/// A cell of the winner blob and its activity.
#[derive(Debug, Clone, Serialize)]
pub struct WinnerCell {
    pub cell: Vec<usize>,
    #[serde(serialize_with = "single")]
    pub y: f64,
}

/// The field computes in single precision, and an f32 widened to f64
/// prints as its exact binary value (0.9 as 0.8999999761581421): the
/// field's activities are written as the f32 they are, so that the JSON
/// shows 0.9. (A fallback blob's activities, computed in double
/// precision, are rounded to single: a view, not the learner's state.)
fn single<S: serde::Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_f32(*v as f32)
}

fn singles<S: serde::Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(v.iter().map(|x| *x as f32))
}

/// The maps of one decision, flat and row-major over the cells (first
/// axis outermost, like the Q-maps' nesting).
#[derive(Debug, Clone, Serialize)]
pub struct FieldParts {
    pub q: Vec<f64>,
    pub exploration: Vec<f64>,
    pub suggestions: Vec<f64>,
    pub input: Vec<f64>,
    #[serde(serialize_with = "singles")]
    pub settled: Vec<f64>,
}

/// `/brains/{brain}/agents/{agent}/field`: the latest decision (Fig. 6).
#[derive(Debug, Clone, Serialize)]
pub struct FieldView {
    pub brain: BrainId,
    pub agent: AgentId,
    pub method: topoq_proto::Method,
    pub episode: u64,
    pub seq: u64,
    pub axes: Vec<Axis>,
    pub cells: Vec<usize>,
    pub action: Vec<f64>,
    pub cell: Vec<usize>,
    pub q: f64,
    pub explored: bool,
    pub settled: bool,
    pub iterations: u32,
    pub suggested: bool,
    pub end: crate::learn::nfq::TraceEnd,
    pub temperature: f64,
    pub stoch_cell: Option<Vec<usize>>,
    pub winner: Vec<WinnerCell>,
    pub winner_neuron: Option<usize>,
    pub parts: FieldParts,
}

/// `/brains/{brain}/stats`.
#[derive(Debug, Clone, Serialize)]
pub struct Stats {
    pub brain: BrainId,
    pub episodes: u64,
    pub learner_steps: u64,
    pub agents: usize,
    /// The last episodes ended (at most [`STATS_WINDOW`], kept across
    /// restarts in the brain file, dropped by a reset) that the next three
    /// fields are over.
    pub window: usize,
    /// Fraction ended `terminated` with a positive final reward.
    pub success_rate: Option<f64>,
    pub mean_steps: Option<f64>,
    /// Steps of each of those episodes, oldest first.
    pub learning_curve: Vec<u64>,
}

/// All brains of this daemon, fixed at start.
pub struct Registry {
    brains: BTreeMap<BrainId, Arc<Brain>>,
    pub limits: Limits,
}

impl Registry {
    pub fn new(limits: Limits) -> Registry {
        Registry {
            brains: BTreeMap::new(),
            limits,
        }
    }

    pub fn insert(&mut self, brain: Brain) -> Result<(), ProtoError> {
        if self.brains.len() >= self.limits.max_brains && !self.brains.contains_key(&brain.id) {
            let max = self.limits.max_brains;
            let brains = if max == 1 { "brain" } else { "brains" };
            return Err(ProtoError::limit(format!(
                "at most {max} {brains} per daemon (--max-brains)"
            )));
        }
        self.brains.insert(brain.id.clone(), Arc::new(brain));
        Ok(())
    }

    pub fn get(&self, id: &str) -> Option<&Arc<Brain>> {
        self.brains.get(id)
    }

    pub fn brains(&self) -> impl Iterator<Item = &Arc<Brain>> {
        self.brains.values()
    }

    pub fn contains(&self, id: &str) -> bool {
        self.brains.contains_key(id)
    }

    /// The first `at_most` brain names, for a message: `a, b and 3 more`.
    pub fn names(&self, at_most: usize) -> String {
        let mut names: Vec<&str> = self
            .brains
            .keys()
            .take(at_most)
            .map(|b| b.as_str())
            .collect();
        let more = self.brains.len().saturating_sub(at_most);
        let more = format!("{more} more");
        if self.brains.len() > at_most {
            names.push(&more);
        }
        match names.split_last() {
            None => "no brain".into(),
            Some((last, [])) => (*last).into(),
            Some((last, rest)) => format!("{} and {last}", rest.join(", ")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn idle_agents_are_dropped_and_limits_hold() {
        let limits = Limits {
            max_agents_per_brain: 1,
            ..Limits::default()
        };
        let l = AnyLearner::new(LearnerConfig::default()).unwrap();
        let b = Brain::new(BrainId::default_brain(), l, &limits);
        let a = AgentId::new("a").unwrap();
        let req = StepRequest::start(1, vec![0.5; 8]);
        b.step(&a, &req).unwrap();
        let e = b.step(&AgentId::new("b").unwrap(), &req).unwrap_err();
        assert_eq!(e.code, ErrorCode::Limit);
        let idle = Duration::from_secs(600);
        assert_eq!(b.drop_idle(Instant::now(), idle), 0);
        assert_eq!(b.drop_idle(Instant::now() + idle * 2, idle), 1);
        assert_eq!(b.agents(), 0);
        b.step(&AgentId::new("b").unwrap(), &req).unwrap();
    }

    #[test]
    fn brain_names_for_a_message() {
        let limits = Limits::default();
        let mut reg = Registry::new(limits);
        assert_eq!(reg.names(2), "no brain");
        for name in ["c", "a", "b", "d"] {
            let l = AnyLearner::new(LearnerConfig::default()).unwrap();
            reg.insert(Brain::new(BrainId::new(name).unwrap(), l, &limits))
                .unwrap();
            if name == "c" {
                assert_eq!(reg.names(2), "c");
            }
        }
        assert_eq!(reg.names(4), "a, b, c and d");
        assert_eq!(reg.names(2), "a, b and 2 more");
    }

    /// Episode counts from an edited state file, however large, give sane
    /// statistics rather than an overflow.
    #[test]
    fn huge_episode_counts_from_a_file_do_not_overflow() {
        let b = brain(LearnMethod::Nfq);
        let record = ServiceRecord {
            episodes: EpisodeLog {
                dropped: u64::MAX,
                steps: vec![u64::MAX; 3],
                success: vec![true; 3],
            },
        };
        b.restore(record.check().unwrap());
        let c = b.curve(2);
        assert_eq!(c.first, u64::MAX);
        assert_eq!(c.mean_steps, vec![u64::MAX as f64; 3]);
        assert_eq!(b.stats().mean_steps, Some(u64::MAX as f64));
    }

    /// A brain configured for shorter suggestions than the daemon allows
    /// refuses by its own limit, and says which.
    #[test]
    fn a_suggestion_ttl_is_held_to_the_lower_of_daemon_and_brain() {
        let mut cfg = LearnerConfig::default();
        cfg.explore.max_suggestion_ttl = 10;
        let b = Brain::new(
            BrainId::default_brain(),
            AnyLearner::new(cfg).unwrap(),
            &Limits::default(),
        );
        let a = AgentId::new("a").unwrap();
        b.step(&a, &StepRequest::start(1, vec![0.5; 8])).unwrap();
        let s = |ttl_steps| suggestion(1.0, 0.2, ttl_steps);
        let e = b.suggest(&SuggestTarget::All, &s(50)).unwrap_err();
        assert_eq!(e.code, ErrorCode::Limit);
        assert!(e.message.contains("at most 10"), "{}", e.message);
        assert_eq!(b.suggest(&SuggestTarget::All, &s(10)).unwrap(), 1);
    }

    /// A suggestion for all agents is checked even when no agent has a
    /// session, so a bad one is refused rather than counted as applied.
    #[test]
    fn a_bad_suggestion_for_all_is_refused_with_no_agents_there() {
        let b = brain(LearnMethod::Nfq);
        let s = |gain, width| suggestion(gain, width, 5);
        for bad in [s(2e9, 0.2), s(1.0, 1e-5)] {
            let e = b.suggest(&SuggestTarget::All, &bad).unwrap_err();
            assert_eq!(e.code, ErrorCode::Malformed, "{}", e.message);
        }
        assert_eq!(b.suggest(&SuggestTarget::All, &s(1.0, 0.2)).unwrap(), 0);
    }

    /// A suggestion for an agent that has not stepped yet waits for its
    /// first step, survives a refused one, and is bounded and dropped like
    /// a session.
    #[test]
    fn suggestions_before_the_first_step_are_held_for_it() {
        let b = one_agent_brain();
        let s = suggestion(1.0, 0.2, 1);
        let (a, other) = (AgentId::new("a").unwrap(), AgentId::new("b").unwrap());
        assert_eq!(b.suggest(&SuggestTarget::Agent(a.clone()), &s).unwrap(), 1);
        assert_eq!(b.agents(), 0, "a suggestion opens no session");
        let e = b
            .suggest(&SuggestTarget::Agent(other.clone()), &s)
            .unwrap_err();
        assert_eq!(e.code, ErrorCode::Limit);
        // A bad one is refused as bad, full table or not.
        let bad_gain = Suggestion {
            gain: 2e9,
            ..s.clone()
        };
        let e = b
            .suggest(&SuggestTarget::Agent(other.clone()), &bad_gain)
            .unwrap_err();
        assert_eq!(e.code, ErrorCode::Malformed, "{}", e.message);
        // Not for `all`, which means the agents with a session.
        assert_eq!(b.suggest(&SuggestTarget::All, &s).unwrap(), 0);
        let bad = StepRequest::start(1, vec![0.5; 3]);
        assert_eq!(b.step(&a, &bad).unwrap_err().code, ErrorCode::BadDimension);
        let first = b.step(&a, &StepRequest::start(1, vec![0.5; 8])).unwrap();
        assert!(
            first.reply.suggested,
            "the held suggestion shaped the first step"
        );
        let next = b
            .step(&a, &StepRequest::next(1, 1, vec![0.5; 8], 0.0))
            .unwrap();
        assert!(!next.reply.suggested, "a ttl of one step is spent");

        // A hold outlives the agent's old token (a reconnecting robot's
        // suggestion may come before the old token's removal), and goes
        // with the idle timeout.
        let idle = Duration::from_secs(600);
        assert!(b.remove_agent(&a));
        b.suggest(&SuggestTarget::Agent(a.clone()), &s).unwrap();
        assert!(!b.remove_agent(&a), "no session to remove");
        let again = b.step(&a, &StepRequest::start(2, vec![0.5; 8])).unwrap();
        assert!(again.reply.suggested, "the hold survived the token");
        assert!(b.remove_agent(&a));
        b.suggest(&SuggestTarget::Agent(other.clone()), &s).unwrap();
        assert_eq!(b.drop_idle(Instant::now() + idle * 2, idle), 0);
        // b's hold went, or the limit of one would refuse a's.
        b.suggest(&SuggestTarget::Agent(a.clone()), &s).unwrap();
        b.checkpoint_document();
        assert!(!b.episode_ended_since_save());
        b.reset().unwrap();
        assert!(b.episode_ended_since_save(), "a reset is saved soon");
        let fresh = b.step(&a, &StepRequest::start(3, vec![0.5; 8])).unwrap();
        assert!(!fresh.reply.suggested, "a reset drops holds");
    }

    /// A full brain still tells a new agent's bad request what is wrong
    /// with it; only a request it could serve gets `limit`.
    #[test]
    fn a_full_brain_names_a_new_agents_real_error_before_its_limit() {
        let b = one_agent_brain();
        let (a, late) = (AgentId::new("a").unwrap(), AgentId::new("late").unwrap());
        b.step(&a, &StepRequest::start(1, vec![0.5; 8])).unwrap();
        let short = StepRequest::start(1, vec![0.5; 7]);
        assert_eq!(
            b.step(&late, &short).unwrap_err().code,
            ErrorCode::BadDimension
        );
        let mut huge = StepRequest::start(1, vec![0.5; 8]);
        huge.sensors[3] = 1e300;
        assert_eq!(b.step(&late, &huge).unwrap_err().code, ErrorCode::NonFinite);
        let fine = StepRequest::start(1, vec![0.5; 8]);
        assert_eq!(b.step(&late, &fine).unwrap_err().code, ErrorCode::Limit);
        assert_eq!(b.agents(), 1);
    }

    /// Random actions have no field: a suggestion there would wait without
    /// ever acting or expiring, so every target refuses it and none is held.
    #[test]
    fn a_random_brain_refuses_suggestions_for_every_target() {
        let b = brain(LearnMethod::Random);
        let s = suggestion(1.0, 0.2, 1);
        let (a, early) = (AgentId::new("a").unwrap(), AgentId::new("e").unwrap());
        b.step(&a, &StepRequest::start(1, vec![0.5; 8])).unwrap();
        for target in [
            SuggestTarget::Agent(a.clone()),
            SuggestTarget::Agent(early.clone()),
            SuggestTarget::All,
        ] {
            let e = b.suggest(&target, &s).unwrap_err();
            assert_eq!(e.code, ErrorCode::Malformed, "{}", e.message);
            assert!(e.message.contains("method random"), "{}", e.message);
        }
        assert_eq!(b.lock().early.len(), 0, "nothing held");
        let (nfq, agent) = (brain(LearnMethod::Nfq), SuggestTarget::Agent(a));
        assert_eq!(nfq.suggest(&agent, &s).unwrap(), 1, "nf-Q takes it");
    }

    /// A teacher's suggestion at the field's (0, 1).
    fn suggestion(gain: f64, width: f64, ttl_steps: u32) -> Suggestion {
        Suggestion {
            v: Version,
            source: "t".into(),
            center: vec![0.0, 1.0],
            width: topoq_proto::Width::Uniform(width),
            gain,
            ttl_steps,
        }
    }

    /// A default nf-Q brain that takes one agent.
    fn one_agent_brain() -> Brain {
        let limits = Limits {
            max_agents_per_brain: 1,
            ..Limits::default()
        };
        Brain::new(
            BrainId::default_brain(),
            AnyLearner::new(LearnerConfig::default()).unwrap(),
            &limits,
        )
    }

    fn brain(method: LearnMethod) -> Brain {
        let cfg = LearnerConfig {
            method,
            ..LearnerConfig::default()
        };
        let l = AnyLearner::new(cfg).unwrap();
        Brain::new(BrainId::default_brain(), l, &Limits::default())
    }

    #[test]
    fn info_counts_the_neurons_the_snapshot_lists() {
        for method in [LearnMethod::Nfq, LearnMethod::Discrete, LearnMethod::Random] {
            let b = brain(method);
            assert_eq!(
                b.info().neurons,
                b.snapshot().unwrap().neurons.len(),
                "{method:?}"
            );
        }
        assert_eq!(brain(LearnMethod::Random).info().neurons, 0);
    }

    #[test]
    fn the_field_is_traced_only_once_asked_for_and_the_table_has_one_too() {
        let a = AgentId::new("a").unwrap();
        let now = Instant::now();
        for m in [LearnMethod::Nfq, LearnMethod::Discrete] {
            let b = brain(m);
            assert!(matches!(b.field("a", now), Err(ViewError::NotFound(_))));
            b.step(&a, &StepRequest::start(1, vec![0.5; 8])).unwrap();
            // Known agent, but nobody asked before its decision.
            let e = b.field("a", now).unwrap_err();
            assert!(
                matches!(&e, ViewError::NotFound(m) if m.contains("next")),
                "{e:?}"
            );
            b.step(&a, &StepRequest::next(1, 1, vec![0.4; 8], 0.0))
                .unwrap();
            let f = b.field("a", now).unwrap();
            assert_eq!(
                (f.seq, f.cells.clone()),
                (1, b.info().axes.iter().map(|x| x.cells).collect())
            );
            let cells: usize = f.cells.iter().product();
            assert_eq!(f.parts.input.len(), cells);
            let views = b.agent_views(now);
            assert_eq!(views.len(), 1);
            assert!(views[0].watched && views[0].winner_neuron == f.winner_neuron);
            if m == LearnMethod::Discrete {
                assert_eq!(f.end, crate::learn::nfq::TraceEnd::Table);
                assert!(f.parts.settled.is_empty() && f.winner.len() == 1);
            } else {
                assert_eq!(f.parts.settled.len(), cells);
            }
            // A refused step (a seq gap) leaves the trace as it was, in
            // a watch and after one.
            let stale = StepRequest::next(1, 5, vec![0.1; 8], 0.0);
            assert!(b.step(&a, &stale).is_err());
            assert_eq!(b.field("a", now).unwrap().seq, 1);
            b.lock().watched.insert(a.clone(), now);
            assert!(b.step(&a, &stale).is_err());
            assert!(b.lock().agents[&a].agent.field_trace().is_some());
            // The watch ends: the next step drops the trace.
            b.step(&a, &StepRequest::next(1, 2, vec![0.3; 8], 0.0))
                .unwrap();
            assert!(!b.lock().agents[&a].agent.is_tracing());
        }
        let b = brain(LearnMethod::Random);
        b.step(&a, &StepRequest::start(1, vec![0.5; 8])).unwrap();
        assert!(matches!(b.field("a", now), Err(ViewError::Conflict(_))));
        assert!(b.weighted_prototypes().is_none());
    }

    #[test]
    fn the_field_view_writes_its_activities_as_the_singles_they_are() {
        let a = AgentId::new("a").unwrap();
        let now = Instant::now();
        let b = brain(LearnMethod::Nfq);
        b.step(&a, &StepRequest::start(1, vec![0.5; 8])).unwrap();
        let _ = b.field("a", now);
        b.step(&a, &StepRequest::next(1, 1, vec![0.4; 8], 0.0))
            .unwrap();
        let f = b.field("a", now).unwrap();
        let text = serde_json::to_string(&f).unwrap();
        let json: serde_json::Value = serde_json::from_str(&text).unwrap();
        let settled = json["parts"]["settled"].as_array().unwrap();
        assert_eq!(settled.len(), f.parts.settled.len());
        // Each written value reads back as the f32 the field computed,
        // in the fewest digits that do (0.9, not 0.8999999761581421).
        let shortest = |v: f64| format!("{}", v as f32).parse::<f64>().unwrap();
        for (w, v) in settled.iter().zip(&f.parts.settled) {
            assert_eq!(w.as_f64().unwrap(), shortest(*v));
        }
        assert!(!f.winner.is_empty());
        for (w, c) in json["winner"].as_array().unwrap().iter().zip(&f.winner) {
            assert_eq!(w["y"].as_f64().unwrap(), shortest(c.y));
        }
        // Some activity is not an f64 of few digits, or this proves nothing.
        assert!(f.parts.settled.iter().any(|v| shortest(*v) != *v));
    }

    #[test]
    fn the_curve_averages_trailing_windows() {
        let b = brain(LearnMethod::Random);
        let a = AgentId::new("a").unwrap();
        for (e, len) in [(1u64, 2u64), (2, 4), (3, 6)] {
            b.step(&a, &StepRequest::start(e, vec![0.5; 8])).unwrap();
            for s in 1..len {
                b.step(&a, &StepRequest::next(e, s, vec![0.5; 8], 0.0))
                    .unwrap();
            }
            let mut end = StepRequest::next(e, len, vec![0.5; 8], 1.0);
            end.done = Some(Done::Terminated);
            b.step(&a, &end).unwrap();
        }
        let c = b.curve(2);
        assert_eq!(c.steps, vec![2, 4, 6]);
        assert_eq!(c.mean_steps, vec![2.0, 3.0, 5.0]);
        assert_eq!(c.success_rate, vec![1.0, 1.0, 1.0]);
        assert_eq!((c.first, c.episodes), (1, 3));
        assert_eq!(b.stats().learning_curve, vec![2, 4, 6]);
    }
}
