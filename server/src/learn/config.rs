//! The learner's configuration, with the defaults of SPEC.md section 2.
//!
//! Every field has a default so that a configuration file only needs the
//! values it changes (`#[serde(default)]` throughout). [`LearnerConfig::validate`]
//! is the single gate: a learner is never built from a configuration that
//! could divide by zero, produce an empty field or a NaN later on.

use serde::{Deserialize, Serialize};

use super::error::ConfigError;

/// Which learner a brain runs. All three share one interface
/// ([`super::Learner`]), so the simulator, the service and the experiments
/// treat them alike.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Neural-field topological Q-learning (the paper's method).
    #[default]
    Nfq,
    /// The paper's comparison model: the same state map, 5 x 5 discrete actions.
    Discrete,
    /// Uniform random actions in the action box.
    Random,
}

impl Method {
    /// The wire name (`"nfq"`, `"discrete"`, `"random"`).
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Nfq => "nfq",
            Method::Discrete => "discrete",
            Method::Random => "random",
        }
    }
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "nfq" => Ok(Method::Nfq),
            "discrete" => Ok(Method::Discrete),
            "random" => Ok(Method::Random),
            other => Err(format!(
                "unknown method {other:?}: expected nfq, discrete or random"
            )),
        }
    }
}

/// One axis of the action box. Cell centres are evenly spaced and include
/// both ends, so the extreme actions are reachable exactly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisConfig {
    pub name: String,
    pub unit: String,
    pub min: f64,
    pub max: f64,
    pub cells: usize,
    /// The actions the robot can take, `[lo, hi]` inside `[min, max]`: a
    /// decision is clamped into it, so the cells beyond it all stand for
    /// its end. `None` is the whole axis. The docking default runs the
    /// speed axis to 6 with a limit of the robot's 4: a third of the motor
    /// map is full speed, which the exploration blob then finds a third of
    /// the time, and a winner blob can reach it although its centre of
    /// gravity never touches the field's last cell (README, tuning).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "maybe_two_numbers"
    )]
    pub limit: Option<[f64; 2]>,
}

impl AxisConfig {
    /// The actions this axis can give: its limit, or the whole axis.
    pub fn range(&self) -> (f64, f64) {
        match self.limit {
            Some([lo, hi]) => (lo, hi),
            None => (self.min, self.max),
        }
    }

    /// An action part clamped into [`Self::range`].
    pub fn clamp(&self, v: f64) -> f64 {
        let (lo, hi) = self.range();
        v.clamp(lo, hi)
    }
}

/// The whole learner. The defaults are the docking task's: 8 sensors and a
/// 21 x 21 steering x speed field. A document that leaves the field
/// constants out, in part or whole, gets those of its field's dimension
/// ([`FieldConfig::for_dims`]), not the 2-D ones; one that gives only part
/// of `state_map`, or none, keeps the other keys of this default, the
/// docking sensors' distance weights among them when it has their 8
/// sensors (other sensor counts start from equal weights; `null` counts as
/// left out for both sections). Those two sections are read as JSON
/// objects first, so a key repeated inside them keeps its last value,
/// where other sections refuse it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LearnerConfig {
    pub method: Method,
    /// The one seed that drives every random draw of this learner.
    pub seed: u64,
    pub sensor_dim: usize,
    pub axes: Vec<AxisConfig>,
    pub state_map: StateMapConfig,
    pub motor_map: MotorMapConfig,
    pub explore: ExploreConfig,
    pub field: FieldConfig,
    pub qlearn: QLearnConfig,
    pub discrete: DiscreteConfig,
}

/// [`LearnerConfig`] as a document holds it: the field and state map
/// sections stay raw, so that their missing keys can come from the
/// defaults of the field's dimension and of the docking task.
#[derive(Deserialize)]
#[serde(default, deny_unknown_fields)]
struct LearnerDocument {
    method: Method,
    seed: u64,
    sensor_dim: usize,
    axes: Vec<AxisConfig>,
    state_map: Option<serde_json::Map<String, serde_json::Value>>,
    motor_map: MotorMapConfig,
    explore: ExploreConfig,
    field: Option<serde_json::Map<String, serde_json::Value>>,
    qlearn: QLearnConfig,
    discrete: DiscreteConfig,
}

impl Default for LearnerDocument {
    fn default() -> Self {
        let c = LearnerConfig::default();
        LearnerDocument {
            method: c.method,
            seed: c.seed,
            sensor_dim: c.sensor_dim,
            axes: c.axes,
            state_map: None,
            motor_map: c.motor_map,
            explore: c.explore,
            field: None,
            qlearn: c.qlearn,
            discrete: c.discrete,
        }
    }
}

impl<'de> Deserialize<'de> for LearnerConfig {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let doc = LearnerDocument::deserialize(d)?;
        let field = overlay(FieldConfig::for_dims(doc.axes.len()), doc.field, FIELD)
            .map_err(D::Error::custom)?;
        // The docking sensors' distance weights fit only their 8 inputs;
        // a document for other sensors starts from equal weights.
        let docking = LearnerConfig::default();
        let base = if doc.sensor_dim == docking.sensor_dim {
            docking.state_map
        } else {
            StateMapConfig::default()
        };
        let state_map = overlay(base, doc.state_map, STATE_MAP).map_err(D::Error::custom)?;
        Ok(LearnerConfig {
            method: doc.method,
            seed: doc.seed,
            sensor_dim: doc.sensor_dim,
            axes: doc.axes,
            state_map,
            motor_map: doc.motor_map,
            explore: doc.explore,
            field,
            qlearn: doc.qlearn,
            discrete: doc.discrete,
        })
    }
}

/// The keys a document gives for one section laid over `base`, so that a
/// partial section keeps `base`'s values for the keys it leaves out.
/// Unknown keys are still refused by the section's own type.
fn overlay<T: Serialize + serde::de::DeserializeOwned>(
    base: T,
    given: Option<serde_json::Map<String, serde_json::Value>>,
    section: &str,
) -> Result<T, String> {
    let Some(given) = given else {
        return Ok(base);
    };
    let mut merged = match serde_json::to_value(&base) {
        Ok(serde_json::Value::Object(m)) => m,
        _ => unreachable!("config sections serialise to objects"),
    };
    merged.extend(given);
    // The key within the section, as `persist::parse_config` names the
    // others: this error is raised inside the document's own
    // deserialisation, where the outer path stops.
    serde_path_to_error::deserialize(serde_json::Value::Object(merged))
        .map_err(|e| keyed_error(section, e))
}

/// The sections [`overlay`] reads, whose errors name their own key
/// (`field.beta: ...`) from inside the document's deserialisation.
const FIELD: &str = "field";
const STATE_MAP: &str = "state_map";
const OVERLAID: [&str; 2] = [FIELD, STATE_MAP];

/// A deserialisation error named by the key it is at, below `prefix`
/// (empty for a whole document): `qlearn.gamma: invalid type: ...`. An
/// overlaid section's error already starts with its key within the
/// document, which is joined on: `learner.field.beta: ...` rather than
/// `learner: field.beta: ...`.
pub fn keyed_error(prefix: &str, e: serde_path_to_error::Error<serde_json::Error>) -> String {
    let path = e.path().to_string();
    // A segment serde_path_to_error cannot name (a syntax error where a
    // key should be, as in `{bad`) is written `?`: no help to a reader.
    let mut path = path.as_str();
    while let Some(rest) = path.strip_suffix('?') {
        path = rest.strip_suffix('.').unwrap_or(rest);
    }
    let key = match (prefix, path) {
        (_, "" | ".") => prefix.to_string(),
        ("", path) => path.to_string(),
        (prefix, path) => format!("{prefix}.{path}"),
    };
    let inner = e.into_inner().to_string();
    let section_key = OVERLAID.iter().any(|s| {
        inner
            .strip_prefix(s)
            .is_some_and(|rest| rest.starts_with('.') || rest.starts_with(':'))
    });
    match key.as_str() {
        "" => inner,
        key if section_key => format!("{key}.{inner}"),
        key => format!("{key}: {inner}"),
    }
}

impl Default for LearnerConfig {
    fn default() -> Self {
        LearnerConfig {
            method: Method::Nfq,
            seed: 0,
            sensor_dim: 8,
            axes: vec![
                AxisConfig {
                    name: "steering".into(),
                    unit: "rad".into(),
                    min: -30f64.to_radians(),
                    max: 30f64.to_radians(),
                    cells: 21,
                    limit: None,
                },
                AxisConfig {
                    name: "speed".into(),
                    unit: "cm/step".into(),
                    min: 0.0,
                    max: 6.0,
                    cells: 21,
                    limit: Some([0.0, 4.0]),
                },
            ],
            state_map: StateMapConfig {
                // The docking sensors (b_l, b_c, b_r, r_l, r_r, g_l, g_r, E):
                // the colour fits weigh 3 times the black ones, so that views
                // from off the axis (one side wall's colour) separate from
                // views along it; the energy weighs 0.2, so that the map
                // clusters views, not time. Chosen by measurement on the
                // docking simulator (sweep in the tune branch's commits).
                scale: vec![1.0, 1.0, 1.0, 3.0, 3.0, 3.0, 3.0, 0.2],
                ..StateMapConfig::default()
            },
            motor_map: MotorMapConfig::default(),
            explore: ExploreConfig::default(),
            field: FieldConfig::default(),
            qlearn: QLearnConfig::default(),
            discrete: DiscreteConfig::default(),
        }
    }
}

/// How the state map's reference vectors start.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum StateMapInit {
    /// The first N inputs seen become the reference vectors (the paper
    /// gives no rule; this one starts every neuron on real data).
    FirstInputs,
    /// Uniform in a box, one `[min, max]` pair per sensor dimension.
    Uniform { min: Vec<f64>, max: Vec<f64> },
}

/// Which vector quantiser the state map is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum StateMapKind {
    /// The paper's Neural Gas: a fixed `neurons`, rank-based adaptation (eq. 6).
    #[default]
    NeuralGas,
    /// Fritzke's (1995) Growing Neural Gas, the paper's outlook: it starts
    /// with `growing.start` neurons and inserts one where the accumulated
    /// error is largest, up to `neurons`. Its edges also remove neurons
    /// that no input reaches any more.
    Growing,
}

/// Fritzke's (1995) Growing Neural Gas parameters, used when the state map's
/// `kind` is `growing`. The defaults are Fritzke's, except eps_winner (0.05
/// instead of his 0.2: here every learning step is one robot step and
/// consecutive inputs are alike, so a large step drags the winner along
/// the trajectory) and lambda (10 instead of 100: a docking run of 500
/// trials is about 7,600 learning steps, in which lambda 100 grows a map
/// to only about 78 neurons, and nf-Q then docked 0.30 from random starts
/// against 0.59 at lambda 10; see the README).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GrowingConfig {
    /// Neurons at the start (Fritzke: 2), placed like Neural Gas's: the
    /// first inputs, or uniform in `init`'s box.
    pub start: usize,
    /// lambda: one neuron is inserted every this many learning steps.
    pub insert_every: u64,
    /// epsilon_b: the winner's step towards the input.
    pub eps_winner: f64,
    /// epsilon_n: the step of the winner's topological neighbours.
    pub eps_neighbour: f64,
    /// a_max: an edge not refreshed for more steps than this goes.
    pub max_edge_age: u32,
    /// alpha: q's and f's errors are multiplied by this at an insertion.
    pub insert_error_decay: f64,
    /// d: every error is multiplied by this after each step.
    pub error_decay: f64,
}

impl Default for GrowingConfig {
    fn default() -> Self {
        GrowingConfig {
            start: 2,
            insert_every: 10,
            eps_winner: 0.05,
            eps_neighbour: 0.006,
            max_edge_age: 50,
            insert_error_decay: 0.5,
            error_decay: 0.995,
        }
    }
}

impl GrowingConfig {
    /// Serde's test for leaving the section out of a document: a Neural Gas
    /// configuration then serialises exactly as before the option existed.
    fn is_default(&self) -> bool {
        *self == GrowingConfig::default()
    }
}

impl StateMapKind {
    fn is_neural_gas(&self) -> bool {
        *self == StateMapKind::NeuralGas
    }
}

/// The state map (SM1/SM2): Neural Gas, or Growing Neural Gas by `kind`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StateMapConfig {
    /// The number of neurons; for a growing map, the most it grows to.
    pub neurons: usize,
    pub sigma_initial: f64,
    pub sigma_final: f64,
    pub eta_initial: f64,
    pub eta_final: f64,
    /// Learning steps over which sigma and eta decay; they stay at their
    /// final values afterwards, so the map never freezes.
    pub t_max: u64,
    /// Per-dimension weights of the distance. Empty means all 1 (this
    /// struct's default); `LearnerConfig::default()` sets the docking
    /// sensors' weights. The docking fits are small numbers beside an
    /// energy in [0, 1]; unweighted, the energy would weigh as much as a
    /// fit and the map would partly cluster time instead of views.
    pub scale: Vec<f64>,
    /// SM2 over the k nearest neurons only; `None` is the paper's sum over all.
    pub sm2_nearest: Option<usize>,
    pub init: StateMapInit,
    /// Left out of a document when it is Neural Gas, so that those
    /// documents stay as they were.
    #[serde(skip_serializing_if = "StateMapKind::is_neural_gas")]
    pub kind: StateMapKind,
    /// Read only when `kind` is `growing` (validated always). sigma, eta
    /// and t_max are Neural Gas's and are not used by a growing map.
    #[serde(skip_serializing_if = "GrowingConfig::is_default")]
    pub growing: GrowingConfig,
}

impl Default for StateMapConfig {
    fn default() -> Self {
        StateMapConfig {
            neurons: 256,
            sigma_initial: 10.0,
            sigma_final: 0.5,
            eta_initial: 0.5,
            eta_final: 0.01,
            t_max: 5000,
            scale: Vec::new(),
            sm2_nearest: Some(4),
            init: StateMapInit::FirstInputs,
            kind: StateMapKind::NeuralGas,
            growing: GrowingConfig::default(),
        }
    }
}

/// The static motor map: the Q-maps' initial "optimum ground level".
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotorMapConfig {
    pub q0: f64,
    pub q_noise: f64,
}

impl Default for MotorMapConfig {
    fn default() -> Self {
        MotorMapConfig {
            q0: 0.5,
            q_noise: 0.05,
        }
    }
}

/// How y^smm is scaled before it enters the field.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Normalisation {
    /// Min-max to [0, 1]: keeps the field's constants independent of Q's scale.
    MinMax,
    None,
}

/// Exploration (eq. 5) and its temperature schedule.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExploreConfig {
    /// Width of the random blob, in cells.
    pub sigma_stoch: f64,
    pub t_initial: f64,
    pub t_min: f64,
    /// T halves every this many finished learning episodes.
    pub halving_episodes: f64,
    pub normalisation: Normalisation,
    /// At most this many suggestions are active per agent; the oldest goes.
    pub max_suggestions: usize,
    /// The longest lifetime a suggestion may ask for, in steps.
    pub max_suggestion_ttl: u32,
}

impl Default for ExploreConfig {
    fn default() -> Self {
        ExploreConfig {
            sigma_stoch: 2.0,
            t_initial: 1.0,
            t_min: 0.02,
            halving_episodes: 40.0,
            normalisation: Normalisation::MinMax,
            max_suggestions: 64,
            max_suggestion_ttl: 100,
        }
    }
}

/// The dynamic layer's constants (eq. 8 and 9).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FieldConfig {
    /// The relaxation rate `a` of eq. (8).
    pub a: f64,
    pub w_input: f64,
    pub w_h: f64,
    pub w_s: f64,
    pub w0: f64,
    /// Kernel width in cells.
    pub sigma_w: f64,
    pub h0: f64,
    pub beta: f64,
    pub a1: f64,
    /// The slower end-detection neuron's rate. Faster rates end a
    /// relaxation sooner once the blob has formed, but too fast a one lets
    /// eq. (9) fire on an early crossing of h_1 and h_2 before any winner
    /// exists; the defaults were chosen together with the other constants
    /// against the field tests (README, field constants).
    pub a2: f64,
    pub theta_d: f64,
    pub k_min: u32,
    pub k_max: u32,
    /// The Gaussian part of the kernel is truncated at this many cells on
    /// each axis (a square or cube of taps: the passes are separable). 4
    /// at the defaults: at sigma_w = 1.5 the taps at 5 cells are 0.004
    /// and hold 0.4 % of a 2-D kernel's mass, while dropping them saves
    /// about 5 % of a decide+learn step (README, field constants).
    pub kernel_radius: usize,
    /// The rest level z starts each decision from (y, h_1 and h_2 start
    /// at 0, as at rest 0: the first iteration computes y from z). Below 0
    /// a weak input needs more iterations to rise above the logistic's
    /// threshold, above 0 less. Left out of a document at 0, the default,
    /// so that those documents stay as they were.
    #[serde(skip_serializing_if = "super::state::is_default")]
    pub rest: f64,
}

impl FieldConfig {
    /// The defaults for a field of `dims` axes. The constants were found on
    /// a 21 x 21 field, and they balance how strongly a saturated blob
    /// excites itself (the kernel's mass, (2 pi sigma_w^2)^(d/2): 14 cells
    /// at sigma_w = 1.5 in 2-D but 53 in 3-D) against the inhibition by
    /// the sum of y. With the 2-D ones of before a 15^3 field failed to
    /// settle in a fifth of a learner's steps (which then do not learn)
    /// and let two blobs survive smooth input. From 3 axes on the kernel
    /// is therefore narrower, sigma_w = 1.3 (mass 35; truncated at radius
    /// 4, as every field's default is since session 25), with H_0 = 0.3
    /// and the earlier 2-D dynamics (a 0.7, w_h 0.2, beta 14, a_1 0.3,
    /// a_2 0.15, theta_d 0.2). These pass the field
    /// tests in 3-D for every H_0 from 0.25 to 0.4 (README, field
    /// constants); the faster 2-D set was chosen on 2-D fields only. One
    /// and two axes take the 2-D constants.
    pub fn for_dims(dims: usize) -> Self {
        let two_d = FieldConfig::default();
        if dims < 3 {
            return two_d;
        }
        FieldConfig {
            a: 0.7,
            w_h: 0.2,
            sigma_w: 1.3,
            h0: 0.3,
            beta: 14.0,
            a1: 0.3,
            a2: 0.15,
            theta_d: 0.2,
            kernel_radius: 4,
            ..two_d
        }
    }
}

impl Default for FieldConfig {
    /// The 1-D and 2-D defaults; see [`FieldConfig::for_dims`]. The second
    /// fastest-settling setting (the fastest was a tie, not yet measured
    /// on docking) of a random search that passed every field test
    /// (README, field constants): 17 iterations a step where the earlier
    /// set (a 0.7, w_h 0.2, H_0 0.2, beta 14, a_1 0.3, a_2 0.15, theta_d
    /// 0.2) took 26.
    fn default() -> Self {
        FieldConfig {
            a: 0.519,
            w_input: 1.0,
            w_h: 0.176,
            w_s: 1.0,
            w0: 1.2,
            sigma_w: 1.5,
            h0: 0.083,
            beta: 14.94,
            a1: 0.42,
            a2: 0.235,
            theta_d: 0.233,
            k_min: 5,
            k_max: 100,
            kernel_radius: 4,
            rest: 0.0,
        }
    }
}

/// The gated Q-learning update (eq. 7).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QLearnConfig {
    pub alpha: f64,
    pub gamma: f64,
    /// Updates whose gate y^dmm * y^sm2 is below this are skipped.
    pub gate_cutoff: f64,
    /// Learn only when the SM1 winner changed between t and t+1 (the
    /// paper's outlook, after Asada's state-action deviation problem).
    pub only_on_state_change: bool,
    /// Q(lambda)'s trace decay: 0 is the paper's one-step eq. (7); above 0
    /// each TD error also reaches the episode's earlier decisions,
    /// discounted by gamma * lambda per step (`qlearn::update_traced`).
    pub lambda: f64,
    /// Q(lambda) traces below this are dropped. A trace e moves a Q-value
    /// by at most alpha * e times the TD error, so at 1e-2 a dropped trace
    /// would have moved a value by at most 0.005 times the error a step
    /// (0.013 times it over the rest of its life), and at gamma lambda =
    /// 0.72 a gate of 0.3 stays traced for about 10 steps (a docking
    /// episode's length) instead of the 40 it would take to fall to the
    /// gate cutoff (17 at 1e-3, the default before session 24, which
    /// learned no better: README, tuning). At gamma = lambda = 1 traces
    /// never decay: they end only with the episode (at most every Q-value
    /// traced).
    pub trace_cutoff: f64,
}

impl Default for QLearnConfig {
    fn default() -> Self {
        QLearnConfig {
            alpha: 0.5,
            gamma: 0.8,
            gate_cutoff: 1e-6,
            only_on_state_change: false,
            lambda: 0.9,
            trace_cutoff: 1e-2,
        }
    }
}

/// Exploration of the discrete baseline.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", deny_unknown_fields)]
pub enum DiscreteExploration {
    /// A uniformly random action with probability T. (An empty struct
    /// variant, not a unit one: serde lets a unit variant of a tagged enum
    /// take unknown fields even under `deny_unknown_fields`; the JSON is
    /// the same `{"kind": "epsilon_greedy"}`.)
    EpsilonGreedy {},
    /// Softmax over Q with temperature `T * scale`.
    Boltzmann { scale: f64 },
}

/// The discrete 5 x 5 baseline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DiscreteConfig {
    /// Discrete actions per axis, evenly spread over the same action box.
    pub actions_per_axis: usize,
    pub exploration: DiscreteExploration,
}

impl Default for DiscreteConfig {
    fn default() -> Self {
        DiscreteConfig {
            actions_per_axis: 5,
            exploration: DiscreteExploration::EpsilonGreedy {},
        }
    }
}

fn finite(field: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ConfigError::new(
            field,
            format!("must be finite, got {}", number(v)),
        ))
    }
}

fn positive(field: &str, v: f64) -> Result<(), ConfigError> {
    finite(field, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(
            field,
            format!("must be > 0, got {}", number(v)),
        ))
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), ConfigError> {
    finite(field, v)?;
    if v >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(
            field,
            format!("must be >= 0, got {}", number(v)),
        ))
    }
}

fn unit_interval(field: &str, v: f64) -> Result<(), ConfigError> {
    finite(field, v)?;
    if (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(ConfigError::new(
            field,
            format!("must be in [0, 1], got {}", number(v)),
        ))
    }
}

/// Rates that scale a step towards a target: in [MIN_RATE, 1]. A rate
/// below the floor is no rate at all, and the decay schedules divide by
/// it: a subnormal eta_initial makes eta_final / eta_initial infinite.
fn rate(field: &str, v: f64) -> Result<(), ConfigError> {
    within(field, v, MIN_RATE, 1.0)
}

/// The most steps between insertions, and the oldest edge age, accepted:
/// beyond them a map would not grow or forget within any run.
pub const MAX_GROWING_PERIOD: u64 = 1_000_000;

/// The Growing Neural Gas section. Its values are checked whatever the
/// kind, so a typo shows before someone switches it on; only the start
/// size against `neurons` is a growing map's own check, since a Neural
/// Gas of one neuron is fine with the default start of two.
fn validate_growing(sm: &StateMapConfig) -> Result<(), ConfigError> {
    let g = &sm.growing;
    // With fewer than two neurons there is no second-nearest one for
    // Fritzke's step 2, nor an edge to create.
    if g.start < 2 {
        return Err(ConfigError::new(
            "state_map.growing.start",
            format!("must be at least 2, got {}", g.start),
        ));
    }
    if sm.kind == StateMapKind::Growing && g.start > sm.neurons {
        return Err(ConfigError::new(
            "state_map.growing.start",
            format!(
                "must be in [2, {}] (state_map.neurons, the most a growing map \
                 holds), got {}",
                sm.neurons, g.start
            ),
        ));
    }
    count_within(
        "state_map.growing.insert_every",
        g.insert_every,
        1,
        MAX_GROWING_PERIOD,
    )?;
    within("state_map.growing.eps_winner", g.eps_winner, 0.0, 1.0)?;
    within("state_map.growing.eps_neighbour", g.eps_neighbour, 0.0, 1.0)?;
    count_within(
        "state_map.growing.max_edge_age",
        u64::from(g.max_edge_age),
        1,
        MAX_GROWING_PERIOD,
    )?;
    within(
        "state_map.growing.insert_error_decay",
        g.insert_error_decay,
        0.0,
        1.0,
    )?;
    within("state_map.growing.error_decay", g.error_decay, 0.0, 1.0)
}

/// An integer `lo <= v <= hi`, with both bounds in the message as integers.
fn count_within(field: &str, v: u64, lo: u64, hi: u64) -> Result<(), ConfigError> {
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(ConfigError::new(
            field,
            format!("must be in [{lo}, {hi}], got {v}"),
        ))
    }
}

/// `lo <= v <= hi`, with both bounds in the message.
fn within(field: &str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    finite(field, v)?;
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(ConfigError::new(
            field,
            format!(
                "must be in [{}, {}], got {}",
                number(lo),
                number(hi),
                number(v)
            ),
        ))
    }
}

/// A number as people write it: 0.5 and 1000, but 1e-12, 1e9 and 1e300
/// (not 301 digits), for the bounds and values of refusals.
pub fn number(x: f64) -> String {
    if x == 0.0 || (1e-3..1e6).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// A `[a, b]` pair in a configuration document (an axis's `limit`, the
/// simulator's starts A, B, C). serde's fixed-size arrays and tuples read
/// the first two numbers of a longer list and leave serde_json to say
/// only "trailing characters", which names neither the field nor its
/// shape; this says how many numbers it got.
pub fn two_numbers<'de, D, T>(d: D) -> Result<T, D::Error>
where
    D: serde::Deserializer<'de>,
    T: From<[f64; 2]>,
{
    let v = Vec::<f64>::deserialize(d)?;
    <[f64; 2]>::try_from(v.as_slice())
        .map(T::from)
        .map_err(|_| serde::de::Error::invalid_length(v.len(), &"2 numbers, [a, b]"))
}

/// [`two_numbers`] for a pair that may be left out or `null`.
pub fn maybe_two_numbers<'de, D, T>(d: D) -> Result<Option<T>, D::Error>
where
    D: serde::Deserializer<'de>,
    T: From<[f64; 2]>,
{
    #[derive(Deserialize)]
    struct Pair<T: From<[f64; 2]>>(#[serde(deserialize_with = "two_numbers")] T);
    Ok(Option::<Pair<T>>::deserialize(d)?.map(|p| p.0))
}

/// |v| <= [`MAX_MAGNITUDE`].
fn magnitude(field: &str, v: f64) -> Result<(), ConfigError> {
    within(field, v, -MAX_MAGNITUDE, MAX_MAGNITUDE)
}

/// The smallest rate (eta, alpha, a, a_1, a_2) accepted.
pub const MIN_RATE: f64 = 1e-12;

/// The largest magnitude of a configured position, value or width (axis
/// ends, Q ground level and noise, initial prototypes). Sensors and
/// rewards have the same bound ([`super::learner::MAX_INPUT_MAGNITUDE`]):
/// their squares and spans stay far from overflowing.
pub const MAX_MAGNITUDE: f64 = 1e9;

/// The largest gain of the field (w_I, w_h, w_s, w_0, H_0, beta, theta_d)
/// and the largest distance weight: products of these with activities and
/// inputs stay finite.
pub const MAX_GAIN: f64 = 1e6;

/// The narrowest kernel or Gaussian width, in cells or sensor units: below
/// it 2 sigma^2 underflows towards 0 and a tap becomes 0 / 0.
pub const MIN_WIDTH: f64 = 1e-3;

/// The narrowest action axis: its cells must stay apart in floating point
/// for any action of magnitude up to [`MAX_MAGNITUDE`].
pub const MIN_SPAN: f64 = 1e-6;

/// The most relaxation iterations per decision.
pub const MAX_K: u32 = 100_000;

/// The most suggestions active per agent (ours; the default is 64).
pub const MAX_SUGGESTIONS: usize = 1024;

/// The largest field we accept: beyond this the per-step cost and the map
/// memory (neurons x cells) stop being a learner and start being an outage.
pub const MAX_FIELD_CELLS: usize = 1 << 20;

/// The most entries a state map (neurons x sensor_dim) or a set of Q-maps
/// (neurons x cells) may have: 32 MiB each. A snapshot serves every
/// Q-value as JSON to anyone who asks for `/maps`, about 20 bytes each, and
/// building it takes several times that; 2^22 keeps one request near a
/// few hundred MB at worst. The docking defaults have 2,048 and 112,896.
pub const MAX_MAP_VALUES: usize = 1 << 22;

/// The most values a field's padded buffers and kernel rows may take
/// ([`super::field::footprint`]): 128 MiB. 16^5 cells fit at the default
/// kernel radius; twenty axes of two cells (about as many cells) would
/// need billions.
pub const MAX_FIELD_FOOTPRINT: usize = 1 << 24;

impl LearnerConfig {
    /// Number of cells of the action field.
    pub fn field_cells(&self) -> usize {
        self.axes.iter().map(|a| a.cells).product()
    }

    /// Rejects a configuration that cannot run, naming the bad field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.sensor_dim == 0 {
            return Err(ConfigError::new("sensor_dim", "must be at least 1"));
        }
        if self.axes.is_empty() {
            return Err(ConfigError::new("axes", "need at least one action axis"));
        }
        let mut cells: usize = 1;
        for (i, axis) in self.axes.iter().enumerate() {
            let f = |name: &str| format!("axes[{i}].{name}");
            if axis.cells == 0 {
                return Err(ConfigError::new(f("cells"), "must be at least 1"));
            }
            magnitude(&f("min"), axis.min)?;
            magnitude(&f("max"), axis.max)?;
            if axis.max - axis.min < MIN_SPAN {
                return Err(ConfigError::new(
                    f("min"),
                    format!(
                        "min ({}) must be below max ({}) by at least {MIN_SPAN:e}",
                        axis.min, axis.max
                    ),
                ));
            }
            if let Some([lo, hi]) = axis.limit {
                magnitude(&f("limit"), lo)?;
                magnitude(&f("limit"), hi)?;
                if !(axis.min <= lo && hi <= axis.max && hi - lo >= MIN_SPAN) {
                    return Err(ConfigError::new(
                        f("limit"),
                        format!(
                            "[{lo}, {hi}] must be a range inside the axis [{}, {}], at least \
                             {MIN_SPAN:e} wide",
                            axis.min, axis.max
                        ),
                    ));
                }
            }
            cells = cells.saturating_mul(axis.cells);
        }
        if cells > MAX_FIELD_CELLS {
            return Err(ConfigError::new(
                "axes",
                format!("the field has {cells} cells, more than the limit {MAX_FIELD_CELLS}"),
            ));
        }
        let shape: Vec<usize> = self.axes.iter().map(|a| a.cells).collect();
        let padded = super::field::footprint(self.field.kernel_radius, &shape);
        // Only nf-Q builds a field.
        if self.method == Method::Nfq && padded > MAX_FIELD_FOOTPRINT {
            return Err(ConfigError::new(
                "axes",
                format!(
                    "the field's kernel and padding need {padded} values, more than the limit \
                     {MAX_FIELD_FOOTPRINT}: use fewer axes or cells, or a smaller \
                     field.kernel_radius"
                ),
            ));
        }

        let sm = &self.state_map;
        if sm.neurons == 0 {
            return Err(ConfigError::new("state_map.neurons", "must be at least 1"));
        }
        let entries = sm.neurons.saturating_mul(self.sensor_dim);
        if entries > MAX_MAP_VALUES {
            // Named by the likelier culprit, the larger of the two.
            let key = if sm.neurons > self.sensor_dim {
                "state_map.neurons"
            } else {
                "sensor_dim"
            };
            return Err(ConfigError::new(
                key,
                format!(
                    "neurons x sensor_dim is {entries}, more than {MAX_MAP_VALUES} (2^22) \
                     reference vector entries"
                ),
            ));
        }
        within(
            "state_map.sigma_initial",
            sm.sigma_initial,
            MIN_WIDTH,
            MAX_MAGNITUDE,
        )?;
        within(
            "state_map.sigma_final",
            sm.sigma_final,
            MIN_WIDTH,
            MAX_MAGNITUDE,
        )?;
        rate("state_map.eta_initial", sm.eta_initial)?;
        rate("state_map.eta_final", sm.eta_final)?;
        if sm.t_max == 0 {
            return Err(ConfigError::new("state_map.t_max", "must be at least 1"));
        }
        if !sm.scale.is_empty() {
            if sm.scale.len() != self.sensor_dim {
                return Err(ConfigError::new(
                    "state_map.scale",
                    format!(
                        "has {} entries, expected sensor_dim = {} (the default \
                         weights are the 8 docking sensors'; use [] for equal weights)",
                        sm.scale.len(),
                        self.sensor_dim
                    ),
                ));
            }
            for (i, s) in sm.scale.iter().enumerate() {
                within(&format!("state_map.scale[{i}]"), *s, 0.0, MAX_GAIN)?;
            }
            if sm.scale.iter().all(|s| *s == 0.0) {
                return Err(ConfigError::new(
                    "state_map.scale",
                    "at least one weight must be > 0",
                ));
            }
        }
        if sm.sm2_nearest == Some(0) {
            return Err(ConfigError::new(
                "state_map.sm2_nearest",
                "must be at least 1 (or absent for all neurons)",
            ));
        }
        if let StateMapInit::Uniform { min, max } = &sm.init {
            if min.len() != self.sensor_dim || max.len() != self.sensor_dim {
                return Err(ConfigError::new(
                    "state_map.init",
                    format!("min and max need sensor_dim = {} entries", self.sensor_dim),
                ));
            }
            for (i, (lo, hi)) in min.iter().zip(max).enumerate() {
                magnitude(&format!("state_map.init.min[{i}]"), *lo)?;
                magnitude(&format!("state_map.init.max[{i}]"), *hi)?;
                if lo > hi {
                    return Err(ConfigError::new(
                        format!("state_map.init.min[{i}]"),
                        format!("min ({lo}) must not exceed max ({hi})"),
                    ));
                }
            }
        }
        validate_growing(sm)?;
        // Each method's own table: nf-Q's over the field's cells, the
        // baseline's over its discrete actions; random actions keep none.
        let per_neuron = match self.method {
            Method::Nfq => Some((cells, "field cells")),
            Method::Discrete => Some((self.discrete_actions(), "discrete actions")),
            Method::Random => None,
        };
        if let Some((per_neuron, what)) = per_neuron {
            let q_values = sm.neurons.saturating_mul(per_neuron);
            if q_values > MAX_MAP_VALUES {
                return Err(ConfigError::new(
                    "state_map.neurons",
                    format!(
                        "neurons x {what} is {q_values}, more than {MAX_MAP_VALUES} (2^22) \
                         Q-values"
                    ),
                ));
            }
        }

        magnitude("motor_map.q0", self.motor_map.q0)?;
        within(
            "motor_map.q_noise",
            self.motor_map.q_noise,
            0.0,
            MAX_MAGNITUDE,
        )?;

        let ex = &self.explore;
        within(
            "explore.sigma_stoch",
            ex.sigma_stoch,
            MIN_WIDTH,
            MAX_MAGNITUDE,
        )?;
        unit_interval("explore.t_initial", ex.t_initial)?;
        unit_interval("explore.t_min", ex.t_min)?;
        if ex.t_min > ex.t_initial {
            return Err(ConfigError::new(
                "explore.t_min",
                "must not exceed explore.t_initial",
            ));
        }
        positive("explore.halving_episodes", ex.halving_episodes)?;
        if !(1..=MAX_SUGGESTIONS).contains(&ex.max_suggestions) {
            return Err(ConfigError::new(
                "explore.max_suggestions",
                format!(
                    "must be in 1..={MAX_SUGGESTIONS}, got {}",
                    ex.max_suggestions
                ),
            ));
        }
        if ex.max_suggestion_ttl == 0 {
            return Err(ConfigError::new(
                "explore.max_suggestion_ttl",
                "must be at least 1",
            ));
        }

        let f = &self.field;
        rate("field.a", f.a)?;
        within("field.w_input", f.w_input, 0.0, MAX_GAIN)?;
        within("field.w_h", f.w_h, 0.0, MAX_GAIN)?;
        within("field.w_s", f.w_s, 0.0, MAX_GAIN)?;
        within("field.w0", f.w0, 0.0, MAX_GAIN)?;
        within("field.sigma_w", f.sigma_w, MIN_WIDTH, MAX_MAGNITUDE)?;
        within("field.h0", f.h0, 0.0, MAX_GAIN)?;
        within("field.rest", f.rest, -MAX_GAIN, MAX_GAIN)?;
        positive("field.beta", f.beta)?;
        within("field.beta", f.beta, 0.0, MAX_GAIN)?;
        rate("field.a1", f.a1)?;
        rate("field.a2", f.a2)?;
        // Eq. (9) compares two low-pass filters of the summed activity: at
        // one rate they are the same filter, h_1 = h_2 always, and every
        // relaxation would "settle" at k_min whatever the field is doing.
        if f.a1 == f.a2 {
            return Err(ConfigError::new(
                "field.a2",
                format!(
                    "must differ from field.a1 ({}): eq. (9) ends a relaxation when the two \
                     end-detection neurons agree, and at one rate they always do",
                    f.a1
                ),
            ));
        }
        positive("field.theta_d", f.theta_d)?;
        within("field.theta_d", f.theta_d, 0.0, MAX_GAIN)?;
        // 2, not 1: field.k_min must be at least 2 (below) and at most this.
        if !(2..=MAX_K).contains(&f.k_max) {
            return Err(ConfigError::new(
                "field.k_max",
                format!("must be in 2..={MAX_K}, got {}", f.k_max),
            ));
        }
        // After one iteration both end-detection neurons still hold the
        // sum of y from rest, 0: eq. (9) would end the relaxation before
        // any competition between blobs.
        if f.k_min < 2 {
            return Err(ConfigError::new(
                "field.k_min",
                format!(
                    "must be at least 2, got {}: after one iteration h_1 = h_2 = 0, so eq. (9) \
                     would end every relaxation before a winner blob forms",
                    f.k_min
                ),
            ));
        }
        if f.k_min > f.k_max {
            return Err(ConfigError::new(
                "field.k_min",
                format!("must not exceed field.k_max ({}), got {}", f.k_max, f.k_min),
            ));
        }

        let q = &self.qlearn;
        rate("qlearn.alpha", q.alpha)?;
        unit_interval("qlearn.gamma", q.gamma)?;
        non_negative("qlearn.gate_cutoff", q.gate_cutoff)?;
        unit_interval("qlearn.lambda", q.lambda)?;
        finite("qlearn.trace_cutoff", q.trace_cutoff)?;
        if !(q.trace_cutoff > 0.0 && q.trace_cutoff < 1.0) {
            return Err(ConfigError::new(
                "qlearn.trace_cutoff",
                format!("must be in (0, 1), got {}", q.trace_cutoff),
            ));
        }

        if self.discrete.actions_per_axis == 0 {
            return Err(ConfigError::new(
                "discrete.actions_per_axis",
                "must be at least 1",
            ));
        }
        if let DiscreteExploration::Boltzmann { scale } = self.discrete.exploration {
            positive("discrete.exploration.scale", scale)?;
            within("discrete.exploration.scale", scale, 0.0, MAX_MAGNITUDE)?;
        }
        Ok(())
    }

    /// Number of discrete actions of the baseline (actions_per_axis ^ d).
    pub fn discrete_actions(&self) -> usize {
        self.axes.iter().fold(1usize, |n, _| {
            n.saturating_mul(self.discrete.actions_per_axis)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_docking_defaults_are_valid_and_weigh_all_eight_sensors() {
        let c = LearnerConfig::default();
        c.validate().unwrap();
        assert_eq!(c.state_map.scale.len(), c.sensor_dim);
        // Colour fits weigh more than black ones, the energy least.
        let s = &c.state_map.scale;
        assert!(s[3..7].iter().all(|w| *w > s[0]) && s[7] < s[0]);
    }

    /// A limit must be a range inside its axis; the error names it.
    #[test]
    fn an_axis_limit_outside_its_axis_is_refused_by_name() {
        let with = |limit: [f64; 2]| {
            let mut c = LearnerConfig::default();
            c.axes[1].limit = Some(limit);
            c.validate()
        };
        with([0.0, 6.0]).unwrap();
        with([1.0, 2.0]).unwrap();
        for bad in [
            [0.0, 7.0],
            [-1.0, 4.0],
            [4.0, 4.0],
            [1.0, 1.0 + 1e-12],
            [4.0, 1.0],
            [f64::NAN, 4.0],
            [0.0, f64::INFINITY],
        ] {
            let e = with(bad).unwrap_err();
            assert_eq!(e.field, "axes[1].limit", "{bad:?}: {e}");
        }
        // A document says it as a pair, and leaves it out when it is none.
        let json = serde_json::to_value(&LearnerConfig::default().axes).unwrap();
        assert_eq!(json[1]["limit"], serde_json::json!([0.0, 4.0]));
        assert!(json[0].get("limit").is_none());
    }

    /// A limit of other than two numbers says how many it got, not
    /// serde_json's bare "trailing characters"; `null` is no limit.
    #[test]
    fn an_axis_limit_of_other_than_two_numbers_says_how_many() {
        let axis = |limit: &str| {
            serde_json::from_str::<AxisConfig>(&format!(
                r#"{{"name": "v", "unit": "cm", "min": 0, "max": 6, "cells": 21, "limit": {limit}}}"#
            ))
        };
        assert_eq!(axis("[0, 4]").unwrap().limit, Some([0.0, 4.0]));
        assert_eq!(axis("null").unwrap().limit, None);
        for (bad, n) in [("[0, 4, 5]", 3), ("[4]", 1), ("[]", 0)] {
            let e = axis(bad).unwrap_err().to_string();
            assert!(
                e.contains(&format!("invalid length {n}, expected 2 numbers")),
                "{bad}: {e}"
            );
        }
        assert!(axis(r#""0-4""#).is_err());
    }

    #[test]
    fn a_rest_level_beyond_the_gains_is_refused_by_name() {
        let with = |rest: f64| {
            let mut c = LearnerConfig::default();
            c.field.rest = rest;
            c.validate()
        };
        with(-1.0).unwrap();
        with(0.3).unwrap();
        for bad in [f64::NAN, f64::INFINITY, -2.0 * MAX_GAIN, 2.0 * MAX_GAIN] {
            assert_eq!(with(bad).unwrap_err().field, "field.rest", "{bad}");
        }
        // A document leaves the default out, and reads a set one back.
        let json = serde_json::to_value(LearnerConfig::default().field).unwrap();
        assert!(json.get("rest").is_none(), "{json}");
        let c: LearnerConfig = serde_json::from_str(r#"{"field": {"rest": -0.5}}"#).unwrap();
        assert_eq!(c.field.rest, -0.5);
        let json = serde_json::to_value(&c.field).unwrap();
        assert_eq!(json["rest"], serde_json::json!(-0.5));
    }

    /// The limits on sizes: each names its field, and what only nf-Q
    /// builds (the field's padding) does not refuse the other methods.
    #[test]
    fn sizes_beyond_the_limits_are_refused_by_name() {
        let small = |axes: usize, cells: usize, method: Method| LearnerConfig {
            method,
            axes: (0..axes)
                .map(|i| AxisConfig {
                    name: format!("a{i}"),
                    unit: "u".into(),
                    min: 0.0,
                    max: 1.0,
                    cells,
                    limit: None,
                })
                .collect(),
            sensor_dim: 2,
            state_map: StateMapConfig {
                neurons: 2,
                scale: vec![],
                ..StateMapConfig::default()
            },
            discrete: DiscreteConfig {
                actions_per_axis: 2,
                ..DiscreteConfig::default()
            },
            // What a configuration file without a field section gets.
            field: FieldConfig::for_dims(axes),
            ..LearnerConfig::default()
        };
        // A million cells in twenty axes: fine for random actions, but
        // nf-Q's kernel rows and padding would take billions of values.
        small(20, 2, Method::Random).validate().unwrap();
        let e = small(20, 2, Method::Nfq).validate().unwrap_err();
        assert_eq!(e.field, "axes");
        assert!(e.to_string().contains("kernel and padding"), "{e}");
        // A million cells in five axes fit.
        let mut c = small(5, 16, Method::Nfq);
        c.validate().unwrap();
        c.state_map.neurons = 5;
        let e = c.validate().unwrap_err();
        assert_eq!(e.field, "state_map.neurons");
        assert!(e.to_string().contains("Q-values"), "{e}");
        // Two neurons: the limit exactly, then one entry over it.
        let mut c = small(1, 3, Method::Nfq);
        c.sensor_dim = MAX_MAP_VALUES / 2;
        c.validate().unwrap();
        c.sensor_dim += 1;
        let e = c.validate().unwrap_err();
        assert_eq!(e.field, "sensor_dim");
        // A million neurons on 8 sensors: the neurons are the ones to cut.
        let mut c = LearnerConfig::default();
        c.state_map.neurons = 1_000_000;
        let e = c.validate().unwrap_err();
        assert_eq!(e.field, "state_map.neurons");
        assert!(e.to_string().contains("sensor_dim"), "{e}");
    }

    /// Each method's Q-table is bounded by its own size: a fine discrete
    /// grid does not stop nf-Q, which never builds it, and vice versa.
    #[test]
    fn each_method_bounds_only_its_own_q_table() {
        let mut fine_grid = LearnerConfig::default();
        fine_grid.discrete.actions_per_axis = 1000;
        fine_grid.validate().unwrap();
        fine_grid.method = Method::Discrete;
        let e = fine_grid.validate().unwrap_err();
        assert_eq!(e.field, "state_map.neurons");
        assert!(e.to_string().contains("discrete actions"), "{e}");
        // 20,000 neurons: 500,000 discrete values, 8.8 million field ones.
        let mut many = LearnerConfig {
            method: Method::Discrete,
            ..LearnerConfig::default()
        };
        many.state_map.neurons = 20_000;
        many.validate().unwrap();
        many.method = Method::Nfq;
        let e = many.validate().unwrap_err();
        assert_eq!(e.field, "state_map.neurons");
        assert!(e.to_string().contains("field cells"), "{e}");
    }

    #[test]
    fn other_sensor_counts_need_their_own_weights() {
        let mut c = LearnerConfig {
            sensor_dim: 3,
            ..LearnerConfig::default()
        };
        let err = c.validate().unwrap_err();
        assert_eq!(err.field, "state_map.scale");
        c.state_map.scale.clear();
        c.validate().unwrap();
    }

    /// A partial state map section keeps the docking weights (the README's
    /// own example gives only `neurons`); an explicit `scale` replaces them.
    #[test]
    fn a_partial_state_map_keeps_the_docking_weights() {
        let docking = LearnerConfig::default().state_map;
        let c: LearnerConfig = serde_json::from_str(r#"{"state_map": {"neurons": 64}}"#).unwrap();
        assert_eq!(c.state_map.neurons, 64);
        assert_eq!(c.state_map.scale, docking.scale);
        assert_eq!(c.state_map.sm2_nearest, docking.sm2_nearest);
        let c: LearnerConfig = serde_json::from_str(r#"{"state_map": {"scale": []}}"#).unwrap();
        assert!(c.state_map.scale.is_empty());
        let c: LearnerConfig = serde_json::from_str(r#"{"state_map": null}"#).unwrap();
        assert_eq!(c.state_map, docking);
        // Other sensors start from equal weights, with or without a section.
        for doc in [
            r#"{"sensor_dim": 2, "state_map": {"neurons": 4}}"#,
            r#"{"sensor_dim": 2}"#,
        ] {
            let c: LearnerConfig = serde_json::from_str(doc).unwrap();
            assert!(c.state_map.scale.is_empty(), "{doc}");
            c.validate().unwrap();
        }
        let err = serde_json::from_str::<LearnerConfig>(r#"{"state_map": {"nuerons": 64}}"#)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("state_map") && err.contains("nuerons"),
            "{err}"
        );
    }

    fn axes_json(n: usize) -> String {
        let axis = r#"{"name": "a", "unit": "u", "min": 0.0, "max": 1.0, "cells": 9}"#;
        vec![axis; n].join(", ")
    }

    /// A document's missing field constants come from its own dimension's
    /// defaults, and the ones it gives are kept, in 2-D and 3-D alike.
    #[test]
    fn missing_field_constants_follow_the_field_dimension() {
        for dims in [1, 2, 3] {
            let bare: LearnerConfig =
                serde_json::from_str(&format!(r#"{{"axes": [{}]}}"#, axes_json(dims))).unwrap();
            assert_eq!(bare.field, FieldConfig::for_dims(dims), "{dims} axes");
            let partial: LearnerConfig = serde_json::from_str(&format!(
                r#"{{"axes": [{}], "field": {{"theta_d": 0.3}}}}"#,
                axes_json(dims)
            ))
            .unwrap();
            let expected = FieldConfig {
                theta_d: 0.3,
                ..FieldConfig::for_dims(dims)
            };
            assert_eq!(partial.field, expected, "{dims} axes");
            partial.validate().unwrap();
        }
        assert_eq!(FieldConfig::for_dims(2), FieldConfig::default());
        assert!(FieldConfig::for_dims(3).sigma_w < FieldConfig::default().sigma_w);
        // The resolved configuration round-trips as it is.
        let three: LearnerConfig =
            serde_json::from_str(&format!(r#"{{"axes": [{}]}}"#, axes_json(3))).unwrap();
        let again: LearnerConfig =
            serde_json::from_str(&serde_json::to_string(&three).unwrap()).unwrap();
        assert_eq!(again, three);
    }

    /// An overlaid section's key joins the path of the document it sits
    /// in, whether the learner is the whole file (a brain's) or a part
    /// of one (a sim experiment's).
    #[test]
    fn an_overlaid_sections_error_is_named_by_its_whole_path() {
        #[derive(Debug, Deserialize)]
        #[allow(dead_code)]
        struct Experiment {
            learner: LearnerConfig,
        }
        let bare = crate::persist::parse_config::<LearnerConfig>(br#"{"field": {"beta": "x"}}"#)
            .unwrap_err();
        assert!(bare.starts_with("field.beta: invalid type"), "{bare}");
        let nested = crate::persist::parse_config::<Experiment>(
            br#"{"learner": {"state_map": {"neurons": "x"}}}"#,
        )
        .unwrap_err();
        assert!(
            nested.starts_with("learner.state_map.neurons: invalid type"),
            "{nested}"
        );
        // Other errors keep the colon after their key.
        let plain = crate::persist::parse_config::<Experiment>(br#"{"learner": {"seed": "x"}}"#)
            .unwrap_err();
        assert!(plain.starts_with("learner.seed: invalid type"), "{plain}");
        // A syntax error where a key should be names the key it is in,
        // or none, never serde_path_to_error's `?`.
        let top = crate::persist::parse_config::<Experiment>(b"{bad").unwrap_err();
        assert!(top.starts_with("key must be a string at line 1"), "{top}");
        let inner = crate::persist::parse_config::<Experiment>(br#"{"learner": {bad"#).unwrap_err();
        assert!(
            inner.starts_with("learner: key must be a string at line 1"),
            "{inner}"
        );
        // A file that is not an object says so, not which struct serde
        // wanted.
        for text in [&b"[1]"[..], b" 3", b"\"x\"", b"null"] {
            let err = crate::persist::parse_config::<Experiment>(text).unwrap_err();
            assert!(err.starts_with("a configuration is a JSON object"), "{err}");
            assert!(!err.contains("struct"), "{err}");
        }
    }

    #[test]
    fn unknown_or_mistyped_field_constants_are_refused_by_name() {
        let err =
            serde_json::from_str::<LearnerConfig>(r#"{"field": {"theta": 0.3}}"#).unwrap_err();
        assert!(err.to_string().contains("theta"), "{err}");
        let err =
            serde_json::from_str::<LearnerConfig>(r#"{"field": {"beta": "high"}}"#).unwrap_err();
        assert!(
            err.to_string()
                .contains(r#"field.beta: invalid type: string "high""#),
            "{err}"
        );
        let err =
            serde_json::from_str::<LearnerConfig>(r#"{"state_map": {"neurons": -1}}"#).unwrap_err();
        assert!(err.to_string().contains("state_map.neurons: "), "{err}");
        let err = serde_json::from_str::<LearnerConfig>(r#"{"feild": {}}"#).unwrap_err();
        assert!(err.to_string().contains("feild"), "{err}");
    }

    /// The nested parts refuse a typo too: an axis, the state map's
    /// uniform start and the discrete model's exploration once took one
    /// and dropped it without a word.
    #[test]
    fn a_typo_in_a_nested_part_is_refused_by_name() {
        let axis = r#"{"name": "v", "unit": "", "min": 0, "max": 1, "cells": 3, "cell": 5}"#;
        let err = serde_json::from_str::<AxisConfig>(axis).unwrap_err();
        assert!(err.to_string().contains("cell"), "{err}");
        let init = r#"{"uniform": {"min": [0], "max": [1], "mx": [2]}}"#;
        let err = serde_json::from_str::<StateMapInit>(init).unwrap_err();
        assert!(err.to_string().contains("mx"), "{err}");
        let explore = r#"{"kind": "epsilon_greedy", "epsilon": 0.05}"#;
        let err = serde_json::from_str::<DiscreteExploration>(explore).unwrap_err();
        assert!(err.to_string().contains("epsilon"), "{err}");
        let explore = r#"{"kind": "boltzmann", "scale": 2, "temp": 1}"#;
        let err = serde_json::from_str::<DiscreteExploration>(explore).unwrap_err();
        assert!(err.to_string().contains("temp"), "{err}");
        // And the right spellings still load, and write as they did.
        let e: DiscreteExploration = serde_json::from_str(r#"{"kind": "epsilon_greedy"}"#).unwrap();
        assert_eq!(e, DiscreteExploration::EpsilonGreedy {});
        assert_eq!(
            serde_json::to_string(&e).unwrap(),
            r#"{"kind":"epsilon_greedy"}"#
        );
        let ok = r#"{"kind": "boltzmann", "scale": 2}"#;
        assert!(serde_json::from_str::<DiscreteExploration>(ok).is_ok());
        let ok = r#"{"uniform": {"min": [0], "max": [1]}}"#;
        assert!(serde_json::from_str::<StateMapInit>(ok).is_ok());
        assert!(serde_json::from_str::<StateMapInit>(r#""first_inputs""#).is_ok());
    }
}
