//! Named brains and the registry that holds them.
//!
//! A [`Brain`] is one learner shared by many agents, behind a
//! `std::sync::Mutex`: every operation on it is short and CPU-bound (one
//! step, one snapshot) and never awaits while holding the lock, so a tokio
//! mutex would only add cost. Holding the lock for a whole snapshot is what
//! makes snapshots consistent: they are taken between two steps, never torn.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use serde::Serialize;
use topoq_proto::{
    AgentId, Axis, BrainId, Done, ErrorCode, Info, Limits, NeuronSnapshot, ProtoError, Snapshot,
    StepRequest, SuggestTarget, Suggestion, Version,
};

use crate::learn::config::{LearnerConfig, Method as LearnMethod};
use crate::learn::learner::{AnyLearner, Learner};
use crate::learn::suggestion::Suggestion as FieldSuggestion;
use crate::session::{self, AgentSession, Outcome};

/// Episodes kept for `/stats`.
pub const STATS_WINDOW: usize = 100;

/// One ended episode, as `/stats` reports it.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct EpisodeRecord {
    /// Requests in the episode (the `seq` of its `done` request).
    pub steps: u64,
    /// Ended `terminated` with a positive final reward.
    pub success: bool,
}

struct State {
    learner: AnyLearner,
    agents: HashMap<AgentId, AgentSession>,
    /// When each agent last sent a request that was answered.
    seen: HashMap<AgentId, Instant>,
    recent: VecDeque<EpisodeRecord>,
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
                recent: VecDeque::new(),
            }),
            max_agents: limits.max_agents_per_brain,
            max_suggestion_ttl: limits.max_suggestion_ttl,
            dirty: AtomicBool::new(false),
            episode_ended: AtomicBool::new(false),
        }
    }

    /// A panic in another thread while holding the lock cannot leave the
    /// learner half-updated (it checks inputs before changing anything), so
    /// a poisoned lock is still usable.
    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Answers one step request for `agent` (SPEC.md section 5).
    pub fn step(&self, agent: &AgentId, req: &StepRequest) -> Result<Outcome, ProtoError> {
        let mut st = self.lock();
        let State {
            learner,
            agents,
            seen,
            recent,
        } = &mut *st;
        let out = match agents.get_mut(agent) {
            Some(sess) => session::step(learner, sess, false, req)?,
            None => {
                if agents.len() >= self.max_agents {
                    return Err(ProtoError::limit(format!(
                        "brain {} already has {} agents (the limit)",
                        self.id, self.max_agents
                    )));
                }
                let mut sess = AgentSession::default();
                let out = session::step(learner, &mut sess, true, req)?;
                agents.insert(agent.clone(), sess);
                out
            }
        };
        seen.insert(agent.clone(), Instant::now());
        if out.fresh && req.mode == topoq_proto::Mode::Learn {
            self.dirty.store(true, Ordering::Release);
        }
        if let Some(done) = out.ended {
            recent.push_back(EpisodeRecord {
                steps: req.seq,
                success: done == Done::Terminated && req.reward.unwrap_or(0.0) > 0.0,
            });
            if recent.len() > STATS_WINDOW {
                recent.pop_front();
            }
            self.dirty.store(true, Ordering::Release);
            self.episode_ended.store(true, Ordering::Release);
        }
        Ok(out)
    }

    /// Validates a suggestion and adds it to one agent's field or to every
    /// agent's. Returns how many agents received it.
    pub fn suggest(&self, target: &SuggestTarget, s: &Suggestion) -> Result<usize, ProtoError> {
        let mut st = self.lock();
        let d = st.learner.action_space().dims();
        s.validate(d, self.max_suggestion_ttl)?;
        let field = FieldSuggestion {
            center: s.center.clone(),
            width: (0..d)
                .map(|i| s.width.along(i).unwrap_or(f64::NAN))
                .collect(),
            gain: s.gain,
            ttl_steps: s.ttl_steps,
        };
        let State {
            learner, agents, ..
        } = &mut *st;
        let mut n = 0;
        for (id, sess) in agents.iter_mut() {
            if matches!(target, SuggestTarget::Agent(a) if a != id) {
                continue;
            }
            learner
                .suggest(&mut sess.agent, field.clone())
                .map_err(session::step_error)?;
            n += 1;
        }
        if n == 0 {
            if let SuggestTarget::Agent(a) = target {
                return Err(ProtoError::malformed(format!(
                    "agent {a} has no session in brain {}: step first",
                    self.id
                )));
            }
        }
        Ok(n)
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
            neurons: l.config().state_map.neurons,
            learner_steps: c.learner_steps,
            episodes: c.episodes,
        }
    }

    /// The whole snapshot, taken under the lock.
    pub fn snapshot(&self) -> Result<Snapshot, ProtoError> {
        let st = self.lock();
        let l = &st.learner;
        let c = l.counters();
        let cells: Vec<usize> = l.action_space().axes().iter().map(|a| a.cells).collect();
        let mut neurons = Vec::new();
        if let (Some(sm), Some(q)) = (l.state_map(), l.q_maps()) {
            for s in 0..q.neurons() {
                neurons.push(
                    NeuronSnapshot::new(s, sm.prototype(s).to_vec(), q.q_map(s), &cells)
                        .map_err(internal)?,
                );
            }
        }
        Ok(Snapshot {
            v: Version,
            brain: self.id.clone(),
            learner_steps: c.learner_steps,
            episodes: c.episodes,
            sensor_dim: l.config().sensor_dim,
            axes: axes(l),
            neurons,
        })
    }

    /// One neuron's prototype and flat Q-map, with the action cells.
    pub fn neuron(&self, s: usize) -> Option<(Vec<f64>, Vec<f64>, Vec<usize>)> {
        let st = self.lock();
        let l = &st.learner;
        let (sm, q) = (l.state_map()?, l.q_maps()?);
        if s >= q.neurons() {
            return None;
        }
        let cells = l.action_space().axes().iter().map(|a| a.cells).collect();
        Some((sm.prototype(s).to_vec(), q.q_map(s).to_vec(), cells))
    }

    /// The learner's versioned document (what a checkpoint writes). The
    /// bytes include the RNG state, so equal bytes mean an unchanged brain.
    pub fn document(&self) -> Vec<u8> {
        crate::learn::state::to_document(&self.lock().learner)
    }

    /// [`Brain::document`] for a checkpoint: also clears the dirty flags.
    pub fn checkpoint_document(&self) -> Vec<u8> {
        let st = self.lock();
        self.dirty.store(false, Ordering::Release);
        self.episode_ended.store(false, Ordering::Release);
        crate::learn::state::to_document(&st.learner)
    }

    /// Marks the brain as needing a save again (after a failed write).
    pub fn mark_dirty(&self) {
        self.dirty.store(true, Ordering::Release);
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
        st.recent.clear();
        self.dirty.store(true, Ordering::Release);
        Ok(())
    }

    pub fn agents(&self) -> usize {
        self.lock().agents.len()
    }

    /// Drops an agent's session (its liveliness token went away).
    pub fn remove_agent(&self, agent: &AgentId) -> bool {
        let mut st = self.lock();
        st.seen.remove(agent);
        st.agents.remove(agent).is_some()
    }

    /// Drops the sessions of agents silent for longer than `idle` at
    /// `now`; returns how many went.
    pub fn drop_idle(&self, now: Instant, idle: Duration) -> usize {
        let mut st = self.lock();
        let State { agents, seen, .. } = &mut *st;
        let before = agents.len();
        seen.retain(|id, t| {
            let keep = now.saturating_duration_since(*t) <= idle;
            if !keep {
                agents.remove(id);
            }
            keep
        });
        before - agents.len()
    }

    pub fn stats(&self) -> Stats {
        let st = self.lock();
        let c = st.learner.counters();
        let n = st.recent.len();
        let curve: Vec<u64> = st.recent.iter().map(|e| e.steps).collect();
        Stats {
            brain: self.id.clone(),
            episodes: c.episodes,
            learner_steps: c.learner_steps,
            agents: st.agents.len(),
            window: n,
            success_rate: (n > 0)
                .then(|| st.recent.iter().filter(|e| e.success).count() as f64 / n as f64),
            mean_steps: (n > 0).then(|| curve.iter().sum::<u64>() as f64 / n as f64),
            learning_curve: curve,
        }
    }
}

/// `/brains/{brain}/stats`.
#[derive(Debug, Clone, Serialize)]
pub struct Stats {
    pub brain: BrainId,
    pub episodes: u64,
    pub learner_steps: u64,
    pub agents: usize,
    /// Episodes ended since the start (or reset) of this process, at most
    /// [`STATS_WINDOW`], that the next three fields are over.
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
            return Err(ProtoError::limit(format!(
                "at most {} brains per daemon",
                self.limits.max_brains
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
}
