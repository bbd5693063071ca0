//! The learner: the paper's action-perception cycle (section IV, steps 2 to
//! 17) behind one interface that nf-Q and both baselines implement.
//!
//! A brain (one learner) is shared by many agents; what belongs to one
//! agent's episode (the pending transition and its suggestions) lives in
//! an [`AgentState`] that the caller owns. Every input is checked before
//! anything changes, so a rejected step leaves learner and agent as they
//! were.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::action_space::ActionSpace;
use super::config::{LearnerConfig, Method};
use super::error::{ConfigError, StepError};
use super::motor_map::MotorMap;
use super::nfq::{ActionModel, FieldModel, FieldTrace, Gate, TableModel};
use super::qlearn::{self, Eligibility, End};
use super::schedule::temperature;
use super::state_map::{StateActivity, StateMap};
use super::suggestion::{Suggestion, Suggestions};

/// Inputs beyond this magnitude are refused: squared in distances or added
/// up in targets they could overflow to infinity and then to NaN.
pub const MAX_INPUT_MAGNITUDE: f64 = 1e9;

/// Whether a step explores and learns, or acts greedily (T = 0) and learns
/// nothing: the evaluation mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    #[default]
    Learn,
    Greedy,
}

/// One decision, as the service replies it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    /// The action in action units, one value per axis.
    pub action: Vec<f64>,
    /// The cell nearest to the action.
    pub cell: Vec<usize>,
    /// The interpolated Q-value y^smm of that cell.
    pub q: f64,
    /// Exploration moved the choice off the greedy action.
    pub explored: bool,
    /// The field settled before k_max.
    pub settled: bool,
    /// Relaxation iterations spent.
    pub iterations: u32,
    /// Suggestions were superimposed on this decision's field.
    pub suggested: bool,
}

/// Counters of a brain.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Counters {
    /// Learning steps taken (eq. 6 once each, and eq. 7 unless
    /// `only_on_state_change` skipped it).
    pub learner_steps: u64,
    /// Episodes ended, in any mode.
    pub episodes: u64,
    /// Episodes ended in learning mode: these drive the temperature.
    pub learning_episodes: u64,
    /// Decisions made in learning mode, the first of an episode included.
    /// Each may draw from the brain's random numbers (the exploration
    /// blob) without any learning update, so a brain with none is fresh
    /// in a way `learner_steps` alone cannot tell. Brain files written
    /// before this counter read as 0.
    #[serde(default)]
    pub decisions: u64,
}

/// What one agent's learning step still waits for: x(t), y^sm2(t), the
/// SM1 winner and the gate of the action taken.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Pending {
    x: Vec<f64>,
    sm2: Vec<f64>,
    winner: usize,
    gate: Gate,
    /// max_p y^smm_p(t): what Q(lambda)'s TD error measures against.
    #[serde(default)]
    value: f64,
    /// The state map's topology version `sm2` and `winner` index neurons
    /// at: a growing map may remove or insert neurons before the reward
    /// arrives (another agent's step, or this one's own adaptation).
    /// Always 0 for Neural Gas, and then left out of a document.
    #[serde(default, skip_serializing_if = "super::state::is_default")]
    topology: u64,
}

/// One agent's episode state in a shared brain.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct AgentState {
    pending: Option<Pending>,
    suggestions: Suggestions,
    learning: bool,
    /// Q(lambda)'s traces over this episode (empty when lambda = 0).
    #[serde(default)]
    eligibility: Eligibility,
    /// The SM1 winner of the latest decision: a usize per step is cheap
    /// enough to keep for everyone, and a dashboard highlights it.
    #[serde(skip)]
    last_winner: Option<usize>,
    /// Only while someone watches this agent; see [`FieldTrace`].
    #[serde(skip)]
    trace: Option<Box<FieldTrace>>,
    /// `trace` holds a decision (not just an empty buffer).
    #[serde(skip)]
    traced: bool,
    /// Deserialised, and not yet checked against the learner it is used
    /// with ([`check_agent`]): its indices could lie past that learner's
    /// maps. A state made by steps is never this.
    #[serde(skip, default = "Unchecked::yes")]
    unchecked: Unchecked,
}

/// Whether an [`AgentState`] still needs [`check_agent`]. Not part of the
/// state: two states are equal whatever it says (a state deserialised
/// from another equals it before and after its check).
#[derive(Clone, Copy, Debug, Default)]
struct Unchecked(bool);

impl Unchecked {
    fn yes() -> Self {
        Unchecked(true)
    }
}

impl PartialEq for Unchecked {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl AgentState {
    /// Forgets the unfinished transition without learning from it (a new
    /// episode id abandons the old one).
    pub fn abandon(&mut self) {
        self.pending = None;
        self.learning = false;
        self.eligibility.clear();
    }

    /// Number of suggestions still active.
    pub fn active_suggestions(&self) -> usize {
        self.suggestions.len()
    }

    /// The cells (and gates y^dmm) that the pending transition will update:
    /// the winner blob of the last decision.
    pub fn pending_gate(&self) -> Option<&[(usize, f64)]> {
        self.pending.as_ref().map(|p| p.gate.as_slice())
    }

    /// How many Q-values this agent's Q(lambda) trace holds: 0 at every
    /// episode's start and end, and always at lambda = 0.
    pub fn traced_values(&self) -> usize {
        self.eligibility.len()
    }

    /// Whether a transition waits for its reward.
    pub fn has_pending(&self) -> bool {
        self.pending.is_some()
    }

    /// Turns the field trace of the following decisions on or off. Off
    /// drops the last trace, so what [`AgentState::field_trace`] returns is
    /// always the latest decision, never an older one.
    pub fn set_field_trace(&mut self, on: bool) {
        if on && self.trace.is_none() {
            self.trace = Some(Box::default());
            self.traced = false;
        } else if !on {
            self.trace = None;
            self.traced = false;
        }
    }

    pub fn is_tracing(&self) -> bool {
        self.trace.is_some()
    }

    /// The field of the latest decision made while tracing was on.
    pub fn field_trace(&self) -> Option<&FieldTrace> {
        self.trace.as_deref().filter(|_| self.traced)
    }

    /// The SM1 winner (most activated state neuron) of the latest decision.
    pub fn last_winner(&self) -> Option<usize> {
        self.last_winner
    }
}

/// The interface of every learner: nf-Q, the discrete baseline and random.
pub trait Learner {
    fn config(&self) -> &LearnerConfig;

    /// One decision for the sensors x(t+1). When a transition is pending
    /// and `reward` is r(t+1), it learns first (eq. 6 and 7, bootstrapping
    /// from x(t+1)); a `None` reward starts an episode and drops whatever
    /// was pending. Greedy steps use T = 0 and leave nothing to learn.
    fn step(
        &mut self,
        agent: &mut AgentState,
        sensors: &[f64],
        reward: Option<f64>,
        mode: Mode,
    ) -> Result<Decision, StepError>;

    /// Ends the episode: the last reward and the final sensors. A terminal
    /// end learns without bootstrap; a truncated one bootstraps from the
    /// sensors.
    fn end(
        &mut self,
        agent: &mut AgentState,
        sensors: &[f64],
        reward: f64,
        end: End,
    ) -> Result<(), StepError>;

    fn counters(&self) -> Counters;

    /// The exploration temperature T the next learning step will use.
    fn temperature(&self) -> f64;

    /// The action cells the Q-maps index (the field, or the discrete grid).
    fn action_space(&self) -> &ActionSpace;

    fn state_map(&self) -> Option<&StateMap>;

    fn q_maps(&self) -> Option<&MotorMap>;

    /// Checks a suggestion against this learner's field and limits, and
    /// returns it as it would be applied (a single width spread over the
    /// axes), touching no agent.
    fn check_suggestion(&self, mut s: Suggestion) -> Result<Suggestion, StepError> {
        s.validate(
            self.action_space(),
            self.config().explore.max_suggestion_ttl,
        )?;
        Ok(s)
    }

    /// Adds a suggestion to an agent's field input after checking it.
    fn suggest(&self, agent: &mut AgentState, s: Suggestion) -> Result<(), StepError> {
        let s = self.check_suggestion(s)?;
        agent
            .suggestions
            .push(s, self.config().explore.max_suggestions);
        Ok(())
    }
}

fn check_sensors(x: &[f64], dim: usize) -> Result<(), StepError> {
    if x.len() != dim {
        return Err(StepError::BadDimension {
            expected: dim,
            got: x.len(),
        });
    }
    match x
        .iter()
        .position(|v| !(v.is_finite() && v.abs() <= MAX_INPUT_MAGNITUDE))
    {
        Some(i) => Err(StepError::NonFinite {
            what: format!(
                "sensor {i} is {:e}: sensor values must be finite and within \
                 +-{MAX_INPUT_MAGNITUDE:e}",
                x[i]
            ),
        }),
        None => Ok(()),
    }
}

fn check_reward(r: f64) -> Result<(), StepError> {
    if r.is_finite() && r.abs() <= MAX_INPUT_MAGNITUDE {
        Ok(())
    } else {
        Err(StepError::NonFinite {
            what: format!(
                "the reward is {r:e}: it must be finite and within +-{MAX_INPUT_MAGNITUDE:e}"
            ),
        })
    }
}

/// Checks a step's inputs before anything changes (the service also asks
/// before it answers a retry from its cache).
pub fn check_step(x: &[f64], reward: Option<f64>, dim: usize) -> Result<(), StepError> {
    check_sensors(x, dim)?;
    reward.map_or(Ok(()), check_reward)
}

/// The bookkeeping of an ended episode, the same for every learner.
fn count_episode(counters: &mut Counters, agent: &mut AgentState) {
    counters.episodes = counters.episodes.saturating_add(1);
    if agent.learning {
        counters.learning_episodes = counters.learning_episodes.saturating_add(1);
    }
    agent.learning = false;
    agent.eligibility.clear();
}

/// A learner on the state map: nf-Q with [`FieldModel`], the discrete
/// baseline with [`TableModel`].
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Tabular<M> {
    config: LearnerConfig,
    rng: ChaCha8Rng,
    counters: Counters,
    state_map: StateMap,
    model: M,
    #[serde(skip)]
    activity: StateActivity,
    #[serde(skip)]
    values: Vec<f64>,
}

/// The paper's learner.
pub type NfqLearner = Tabular<FieldModel>;
/// The paper's discrete 5 x 5 comparison model.
pub type DiscreteLearner = Tabular<TableModel>;

impl<M: ActionModel> Tabular<M> {
    pub fn new(config: LearnerConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let state_map = StateMap::new(&config.state_map, config.sensor_dim, &mut rng);
        let model = M::build(&config, &mut rng);
        Ok(Tabular {
            config,
            rng,
            counters: Counters::default(),
            state_map,
            model,
            activity: StateActivity::default(),
            values: Vec::new(),
        })
    }

    fn fits_config(&self) -> bool {
        let c = &self.config;
        self.state_map.fits(&c.state_map, c.sensor_dim) && self.model.fits(c)
    }

    /// Steps 12 and 13 for x(t+1): SM2 activity (eq. 3) and the values
    /// over the action cells (eq. 4), into the scratch buffers. Step 11's
    /// SM1 ranking (eq. 2) is needed only by step 14, so the state map's
    /// `adapt` makes it there, one step later than the paper: against the
    /// reference vectors after eq. (6) for x(t) (and, on a shared brain,
    /// other agents' inputs) has moved them (README, choices).
    fn perceive(&mut self, x: &[f64]) {
        self.state_map
            .activity(x, self.config.state_map.sm2_nearest, &mut self.activity);
        self.model.values(&self.activity.sm2, &mut self.values);
    }

    /// Eq. (4) again for x(t), after this step's update: Q(lambda)'s error
    /// at the next step, r + gamma max y^smm(t+1) - max y^smm(t), takes
    /// both maxima under the Q-maps this agent's update left (Peng and
    /// Williams' V(s_t) and V(s_t+1) under one Q; on a shared brain other
    /// agents' updates come between). The decision at t used y^smm from before
    /// the update, as the paper's step 16 has it; the one-step rule
    /// (lambda = 0) never reads this value. Taking max y^smm(t) from
    /// before the update instead gave nf-Q 0.64 / 0.84 / 0.47 / 0.07
    /// greedy success (random starts, A, B, C; the mean over `reproduce`
    /// seed sets 0, 100, 200) where this gives 0.67 / 0.83 / 0.62 / 0.15.
    fn revalue(&mut self) {
        // A growing map may have moved or removed a neuron SM2 weighed.
        let sm2 = self
            .state_map
            .surviving(&self.activity.sm2, self.activity.topology);
        self.model.values(&sm2, &mut self.values);
    }

    fn max_value(&self) -> f64 {
        self.values
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Steps 14 and 15: eq. (6) for x(t) and eq. (7) over the gate, with
    /// Q(lambda)'s traces first when lambda > 0. First, so that eq. (7)
    /// on a value that is also traced starts from its value after the
    /// trace step; Peng and Williams' online rule takes both errors from
    /// the Q before it, which in `reproduce` (seed sets 0, 100, 200)
    /// docked less: 0.645 / 0.81 / 0.62 / 0.06 against 0.67 / 0.83 / 0.62
    /// / 0.15 (random starts / A / B / C).
    fn learn(
        &mut self,
        p: Pending,
        elig: &mut Eligibility,
        reward: f64,
        next: Option<(f64, usize)>,
    ) {
        let q = &self.config.qlearn;
        let target = qlearn::target(reward, q.gamma, next.map(|(v, _)| v));
        // A growing map may have changed since x(t) was perceived: credit
        // goes only to the neurons that are still the ones SM2 weighed.
        let map = &self.state_map;
        let sm2 = map.surviving(&p.sm2, p.topology);
        let unchanged =
            next.is_some_and(|(_, w)| w == p.winner) && map.same_neuron(p.winner, p.topology);
        if !(q.only_on_state_change && unchanged) {
            if q.lambda > 0.0 {
                let cells = self.model.maps().cells();
                elig.rebase(map.topology(), cells, |s, stamp| map.same_neuron(s, stamp));
                qlearn::update_traced(
                    self.model.maps_mut(),
                    elig,
                    &sm2,
                    &p.gate,
                    target - p.value,
                    q.gamma * q.lambda,
                    q.alpha,
                    q.trace_cutoff.max(q.gate_cutoff),
                );
            }
            qlearn::update(
                self.model.maps_mut(),
                &sm2,
                &p.gate,
                target,
                q.alpha,
                q.gate_cutoff,
            );
        }
        for change in self.state_map.adapt(&p.x) {
            self.model.maps_mut().apply(change);
        }
        self.counters.learner_steps = self.counters.learner_steps.saturating_add(1);
    }
}

impl<M: ActionModel> Learner for Tabular<M> {
    fn config(&self) -> &LearnerConfig {
        &self.config
    }

    fn step(
        &mut self,
        agent: &mut AgentState,
        sensors: &[f64],
        reward: Option<f64>,
        mode: Mode,
    ) -> Result<Decision, StepError> {
        check_step(sensors, reward, self.config.sensor_dim)?;
        check_agent(self, agent)?;
        self.perceive(sensors);
        let learned = match (agent.pending.take(), reward) {
            (Some(p), Some(r)) => {
                let next = (self.max_value(), self.activity.winner);
                self.learn(p, &mut agent.eligibility, r, Some(next));
                true
            }
            // A new episode: nothing before it takes credit.
            _ => {
                agent.eligibility.clear();
                false
            }
        };
        let t = match mode {
            Mode::Learn => self.temperature(),
            Mode::Greedy => 0.0,
        };
        let (decision, gate) = self.model.select(
            &self.config,
            &self.values,
            t,
            &mut agent.suggestions,
            &mut self.rng,
            agent.trace.as_deref_mut(),
        );
        agent.traced |= agent.trace.is_some();
        agent.last_winner = Some(self.activity.winner);
        agent.learning = mode == Mode::Learn;
        if mode == Mode::Learn {
            self.counters.decisions = self.counters.decisions.saturating_add(1);
            if learned && self.config.qlearn.lambda > 0.0 {
                self.revalue();
            }
            agent.pending = Some(Pending {
                x: sensors.to_vec(),
                sm2: self.activity.sm2.clone(),
                winner: self.activity.winner,
                gate,
                value: self.max_value(),
                topology: self.activity.topology,
            });
        }
        Ok(decision)
    }

    fn end(
        &mut self,
        agent: &mut AgentState,
        sensors: &[f64],
        reward: f64,
        end: End,
    ) -> Result<(), StepError> {
        check_step(sensors, Some(reward), self.config.sensor_dim)?;
        check_agent(self, agent)?;
        if let Some(p) = agent.pending.take() {
            let next = match end {
                End::Terminated => None,
                End::Truncated => {
                    self.perceive(sensors);
                    Some((self.max_value(), self.activity.winner))
                }
            };
            self.learn(p, &mut agent.eligibility, reward, next);
        }
        count_episode(&mut self.counters, agent);
        Ok(())
    }

    fn counters(&self) -> Counters {
        self.counters
    }

    fn temperature(&self) -> f64 {
        let e = &self.config.explore;
        temperature(
            e.t_initial,
            e.t_min,
            e.halving_episodes,
            self.counters.learning_episodes,
        )
    }

    fn action_space(&self) -> &ActionSpace {
        self.model.space()
    }

    fn state_map(&self) -> Option<&StateMap> {
        Some(&self.state_map)
    }

    fn q_maps(&self) -> Option<&MotorMap> {
        Some(self.model.maps())
    }
}

/// Uniform random actions in the action box: the paper's floor.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RandomLearner {
    config: LearnerConfig,
    space: ActionSpace,
    rng: ChaCha8Rng,
    counters: Counters,
}

impl RandomLearner {
    pub fn new(config: LearnerConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(RandomLearner {
            space: ActionSpace::new(&config.axes),
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            config,
            counters: Counters::default(),
        })
    }
}

impl Learner for RandomLearner {
    fn config(&self) -> &LearnerConfig {
        &self.config
    }

    fn step(
        &mut self,
        agent: &mut AgentState,
        sensors: &[f64],
        reward: Option<f64>,
        mode: Mode,
    ) -> Result<Decision, StepError> {
        check_step(sensors, reward, self.config.sensor_dim)?;
        check_agent(self, agent)?;
        let action: Vec<f64> = self
            .config
            .axes
            .iter()
            .map(|a| {
                let (lo, hi) = a.range();
                self.rng.random_range(lo..=hi)
            })
            .collect();
        let cell = self.space.coords_vec(self.space.nearest_cell(&action));
        agent.learning = mode == Mode::Learn;
        if mode == Mode::Learn {
            self.counters.decisions = self.counters.decisions.saturating_add(1);
        }
        Ok(Decision {
            action,
            cell,
            q: 0.0,
            explored: true,
            settled: true,
            iterations: 0,
            suggested: false,
        })
    }

    fn end(
        &mut self,
        agent: &mut AgentState,
        sensors: &[f64],
        reward: f64,
        _end: End,
    ) -> Result<(), StepError> {
        check_step(sensors, Some(reward), self.config.sensor_dim)?;
        check_agent(self, agent)?;
        count_episode(&mut self.counters, agent);
        Ok(())
    }

    fn counters(&self) -> Counters {
        self.counters
    }

    fn temperature(&self) -> f64 {
        1.0
    }

    fn action_space(&self) -> &ActionSpace {
        &self.space
    }

    fn state_map(&self) -> Option<&StateMap> {
        None
    }

    fn q_maps(&self) -> Option<&MotorMap> {
        None
    }

    /// Refused: random actions have no field for a suggestion to enter,
    /// and one taken would only wait, never acting and never expiring.
    fn check_suggestion(&self, _s: Suggestion) -> Result<Suggestion, StepError> {
        Err(StepError::BadSuggestion(
            "a brain of method random acts at random and takes no suggestions".into(),
        ))
    }
}

/// Checks, once, an agent state that was deserialised (to resume an
/// episode across a save, say) against the learner it is now used with:
/// its pending transition, traces and suggestions index that learner's
/// maps, and one from another learner or an edited file would index past
/// them, or feed them values no step could have made. A state made by
/// steps is not checked, so this costs a step nothing. Refused, the state
/// stays as it was, and unchecked.
fn check_agent(l: &impl Learner, agent: &mut AgentState) -> Result<(), StepError> {
    if !agent.unchecked.0 {
        return Ok(());
    }
    let bad = |m: String| Err(StepError::BadAgentState(m));
    let cells = l.action_space().cells();
    let (topology, q_len) = match (l.state_map(), l.q_maps()) {
        (Some(map), Some(q)) => (map.topology(), q.neurons().saturating_mul(q.cells())),
        _ => (0, 0),
    };
    if let Some(p) = &agent.pending {
        if l.state_map().is_none() {
            return bad("a pending transition, but a random learner learns nothing".into());
        }
        check_sensors(&p.x, l.config().sensor_dim)
            .map_err(|e| StepError::BadAgentState(format!("its pending sensors: {e}")))?;
        if !(p.value.is_finite() && p.value.abs() <= super::motor_map::MAX_Q) {
            return bad(format!("its pending value is {:e}", p.value));
        }
        if let Some(w) = p.sm2.iter().find(|w| !(0.0..=1.0).contains(*w)) {
            return bad(format!("an SM2 weight of {w:e}, outside [0, 1]"));
        }
        if let Some((r, g)) = p
            .gate
            .iter()
            .find(|(r, g)| *r >= cells || !(0.0..=1.0).contains(g))
        {
            return bad(format!(
                "a gate of {g:e} at cell {r}, of {cells} cells with gates in [0, 1]"
            ));
        }
        if p.topology > topology {
            return bad(format!(
                "its transition is at topology version {}, past the state map's {topology}",
                p.topology
            ));
        }
    }
    let e = &agent.eligibility;
    if e.topology() > topology {
        return bad(format!(
            "its traces are at topology version {}, past the state map's {topology}",
            e.topology()
        ));
    }
    let mut last = None;
    for &(i, v) in e.traces() {
        if i >= q_len || last.is_some_and(|j| j >= i) || !(0.0..=1.0).contains(&v) {
            return bad(format!(
                "a trace of {v:e} at Q-value {i}: traces must be in [0, 1], in increasing \
                 order of index, below the {q_len} Q-values"
            ));
        }
        last = Some(i);
    }
    let max = l.config().explore.max_suggestions;
    if agent.suggestions.len() > max {
        return bad(format!(
            "{} suggestions, of at most {max}",
            agent.suggestions.len()
        ));
    }
    for s in agent.suggestions.iter() {
        l.check_suggestion(s.clone())
            .map_err(|e| StepError::BadAgentState(format!("one of its suggestions: {e}")))?;
    }
    agent.unchecked = Unchecked(false);
    Ok(())
}

/// Any of the three learners, chosen by the configuration's method. This is
/// what a brain holds and what a state document stores.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AnyLearner {
    Nfq(NfqLearner),
    Discrete(DiscreteLearner),
    Random(RandomLearner),
}

impl AnyLearner {
    /// Builds the learner the configuration names.
    pub fn new(config: LearnerConfig) -> Result<Self, ConfigError> {
        Ok(match config.method {
            Method::Nfq => AnyLearner::Nfq(NfqLearner::new(config)?),
            Method::Discrete => AnyLearner::Discrete(DiscreteLearner::new(config)?),
            Method::Random => AnyLearner::Random(RandomLearner::new(config)?),
        })
    }

    /// The method this learner runs (a loaded document's configuration
    /// must say the same).
    pub fn method(&self) -> Method {
        match self {
            AnyLearner::Nfq(_) => Method::Nfq,
            AnyLearner::Discrete(_) => Method::Discrete,
            AnyLearner::Random(_) => Method::Random,
        }
    }

    /// Whether the parts a document stores beside its configuration (the
    /// state map's size, weights and schedule, the action space, the
    /// discrete exploration) are the ones that configuration builds.
    pub fn fits_config(&self) -> bool {
        match self {
            AnyLearner::Nfq(l) => l.fits_config(),
            AnyLearner::Discrete(l) => l.fits_config(),
            AnyLearner::Random(l) => l.space == ActionSpace::new(&l.config.axes),
        }
    }

    fn inner(&self) -> &dyn Learner {
        match self {
            AnyLearner::Nfq(l) => l,
            AnyLearner::Discrete(l) => l,
            AnyLearner::Random(l) => l,
        }
    }

    fn inner_mut(&mut self) -> &mut dyn Learner {
        match self {
            AnyLearner::Nfq(l) => l,
            AnyLearner::Discrete(l) => l,
            AnyLearner::Random(l) => l,
        }
    }
}

impl Learner for AnyLearner {
    fn config(&self) -> &LearnerConfig {
        self.inner().config()
    }

    fn step(
        &mut self,
        agent: &mut AgentState,
        sensors: &[f64],
        reward: Option<f64>,
        mode: Mode,
    ) -> Result<Decision, StepError> {
        self.inner_mut().step(agent, sensors, reward, mode)
    }

    fn end(
        &mut self,
        agent: &mut AgentState,
        sensors: &[f64],
        reward: f64,
        end: End,
    ) -> Result<(), StepError> {
        self.inner_mut().end(agent, sensors, reward, end)
    }

    fn counters(&self) -> Counters {
        self.inner().counters()
    }

    fn temperature(&self) -> f64 {
        self.inner().temperature()
    }

    fn action_space(&self) -> &ActionSpace {
        self.inner().action_space()
    }

    fn state_map(&self) -> Option<&StateMap> {
        self.inner().state_map()
    }

    fn q_maps(&self) -> Option<&MotorMap> {
        self.inner().q_maps()
    }

    fn check_suggestion(&self, s: Suggestion) -> Result<Suggestion, StepError> {
        self.inner().check_suggestion(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::config::{StateMapConfig, StateMapKind};

    /// A 2-sensor nf-Q learner on a growing map that changes often: an
    /// insertion every 3 steps, edges that live 3 steps.
    fn churning(lambda: f64) -> LearnerConfig {
        let mut c = LearnerConfig {
            sensor_dim: 2,
            seed: 5,
            state_map: StateMapConfig {
                neurons: 10,
                kind: StateMapKind::Growing,
                scale: Vec::new(),
                ..StateMapConfig::default()
            },
            ..LearnerConfig::default()
        };
        c.state_map.growing.insert_every = 3;
        c.state_map.growing.max_edge_age = 3;
        c.qlearn.lambda = lambda;
        c
    }

    /// An agent's transition perceived before other agents' steps removed
    /// or moved some of the neurons its SM2 weighed learns exactly as if
    /// those neurons had had weight 0 (and their traces had gone), never
    /// crediting whichever neuron holds their index now; and trusting the
    /// stale indices would have learned differently, so the case arose.
    #[test]
    fn credit_from_before_a_topology_change_reaches_only_surviving_neurons() {
        for lambda in [0.0, 0.9] {
            let mut l = NfqLearner::new(churning(lambda)).unwrap();
            let mut inputs = ChaCha8Rng::seed_from_u64(2);
            let x = |step: usize, rng: &mut ChaCha8Rng| -> Vec<f64> {
                let c = (step / 20 % 3) as f64 * 4.0;
                vec![c + rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)]
            };
            let (mut a, mut b) = (AgentState::default(), AgentState::default());
            let mut found = false;
            for step in 0..3000 {
                let xa = x(step, &mut inputs);
                l.step(&mut a, &xa, Some(0.1), Mode::Learn).unwrap();
                let stamp = a.pending.as_ref().unwrap().topology;
                for k in 0..4 {
                    let xb = x(step + k, &mut inputs);
                    l.step(&mut b, &xb, Some(0.0), Mode::Learn).unwrap();
                }
                let p = a.pending.as_ref().unwrap();
                let map = &l.state_map;
                let stale = p
                    .sm2
                    .iter()
                    .enumerate()
                    .any(|(s, w)| *w > 0.0 && !map.same_neuron(s, stamp));
                if !stale {
                    continue;
                }
                found = true;
                let next = x(step, &mut inputs);
                // What the learner must do: the changed neurons weigh 0.
                let mut expected = l.clone();
                let mut ea = a.clone();
                let ep = ea.pending.as_mut().unwrap();
                ep.sm2 = map.surviving(&ep.sm2, stamp).into_owned();
                ep.topology = map.topology();
                if lambda > 0.0 {
                    let cells = l.model.maps().cells();
                    ea.eligibility
                        .rebase(map.topology(), cells, |s, t| map.same_neuron(s, t));
                }
                // What trusting the stale indices would do.
                let mut naive = l.clone();
                let mut na = a.clone();
                na.pending.as_mut().unwrap().topology = map.topology();
                l.step(&mut a, &next, Some(1.0), Mode::Learn).unwrap();
                expected
                    .step(&mut ea, &next, Some(1.0), Mode::Learn)
                    .unwrap();
                naive.step(&mut na, &next, Some(1.0), Mode::Learn).unwrap();
                assert_eq!(l.model.maps(), expected.model.maps(), "lambda {lambda}");
                assert_eq!(a, ea, "lambda {lambda}");
                assert_ne!(l.model.maps(), naive.model.maps(), "lambda {lambda}");
                break;
            }
            assert!(found, "lambda {lambda}: no transition outlived its neurons");
        }
    }

    /// Q(lambda)'s error at t+1 subtracts max y^smm(t) under the Q-maps
    /// as this agent's step t left them, the ones its target's max
    /// y^smm(t+1) is read from; and that differs from the max the decision
    /// at t saw (before step t's update), so the case arose. For nf-Q and
    /// the discrete table, and on a growing map whose own adaptation
    /// removes and moves neurons (only the surviving ones count).
    #[test]
    fn the_traced_error_takes_both_maxima_under_one_q() {
        fn check<M: ActionModel>(mut l: Tabular<M>, dim: usize, what: &str, least: usize) {
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            let mut a = AgentState::default();
            let mut moved = 0;
            for step in 0..300 {
                let x: Vec<f64> = (0..dim).map(|_| rng.random_range(0.0..1.0)).collect();
                let reward = (step > 0).then(|| rng.random_range(0.0..1.0));
                l.perceive(&x);
                let before = l.max_value();
                l.step(&mut a, &x, reward, Mode::Learn).unwrap();
                let p = a.pending.as_ref().unwrap();
                let mut now = Vec::new();
                let sm2 = l.state_map.surviving(&p.sm2, p.topology);
                l.model.values(&sm2, &mut now);
                let now = now.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                assert_eq!(p.value, now, "{what}, step {step}");
                moved += usize::from(before != now);
            }
            assert!(
                moved > least,
                "{what}: only {moved} of 300 updates moved the max"
            );
        }
        let mut nfq = LearnerConfig::default();
        nfq.state_map.neurons = 128;
        let discrete = LearnerConfig {
            method: Method::Discrete,
            ..nfq.clone()
        };
        // The check needs updates that move the max. Traces kept down to
        // 1e-3 (the default before session 24) reach more Q-values a step,
        // so that more of the 300 do (over 100 each); at the default 1e-2
        // fewer do (88 for nf-Q, 71 for the table, 218 for the growing
        // map), and what is checked holds at any cutoff. The maps keep 128
        // neurons (the default before session 26): with the 256 of today a
        // neuron is visited half as often, and fewer of the 300 move the
        // max (97 for the table at 1e-3).
        for (cutoff, least) in [(None, 50), (Some(1e-3), 100)] {
            let cut = |mut c: LearnerConfig| {
                if let Some(v) = cutoff {
                    c.qlearn.trace_cutoff = v;
                }
                c
            };
            check(NfqLearner::new(cut(nfq.clone())).unwrap(), 8, "nf-Q", least);
            let table = DiscreteLearner::new(cut(discrete.clone())).unwrap();
            check(table, 8, "discrete", least);
            let growing = NfqLearner::new(cut(churning(0.9))).unwrap();
            check(growing, 2, "growing", least);
        }
    }
}
