//! The two action models that sit on the state map: the neural-field motor
//! map of the paper (nf-Q) and the discrete 5 x 5 table it is compared to.
//! [`super::learner::Tabular`] runs either through [`ActionModel`].

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::action_space::ActionSpace;
use super::config::{DiscreteExploration, LearnerConfig};
use super::discrete::{action_grid, choose};
use super::explore::{add_exploration, add_gaussian_blob, normalise};
use super::field::{argmax, FieldEnd, NeuralField};
use super::learner::Decision;
use super::motor_map::MotorMap;
use super::suggestion::Suggestions;

/// What a decision hands to learning: the cells that learn, with their gate
/// y^dmm (for the discrete model, the chosen action with gate 1).
pub type Gate = Vec<(usize, f64)>;

/// How a traced decision's field ended, as a dashboard shows it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TraceEnd {
    /// A winner blob above 0.5.
    #[default]
    Winner,
    /// No cell rose above 0.5: a kernel blob at the input's maximum stood in.
    Fallback,
    /// k_max was reached: the action is the input's argmax, and eq. (7)
    /// updates nothing for this decision (earlier traces still learn).
    Unsettled,
    /// The discrete table chose directly; there is no field.
    Table,
}

/// Everything one decision put into and got out of the field (the paper's
/// Fig. 6), copied out only for agents someone watches: the field itself
/// keeps no history, and copying five maps per step for every agent would
/// be paid by robots nobody looks at. All maps are flat over the action
/// cells, row-major like the Q-maps.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FieldTrace {
    /// The Q part of eq. (5): (1 - T) norm(y^smm), or the raw Q-values for
    /// the table.
    pub q: Vec<f64>,
    /// The exploration blob T y^stoch of eq. (5) (zeros when T = 0).
    pub exploration: Vec<f64>,
    /// The sum of the suggestion blobs.
    pub suggestions: Vec<f64>,
    /// The field input u the field relaxed (the sum of the three).
    pub input: Vec<f64>,
    /// The settled activity y^dmm before the winner was cut out; empty for
    /// the table.
    pub settled: Vec<f64>,
    /// The winner blob (the learning gate): cells and activities.
    pub winner: Vec<(usize, f64)>,
    /// The cell the exploration blob was centred on, if one was drawn.
    pub stoch_cell: Option<usize>,
    pub temperature: f64,
    pub end: TraceEnd,
}

/// An action model: Q-maps over some action cells, read through SM2, and a
/// way to choose among them.
pub trait ActionModel {
    fn build(cfg: &LearnerConfig, rng: &mut impl Rng) -> Self;
    /// The action cells the Q-maps are indexed by.
    fn space(&self) -> &ActionSpace;
    fn maps(&self) -> &MotorMap;
    fn maps_mut(&mut self) -> &mut MotorMap;
    /// Whether this model is the one `cfg` builds (up to its learned
    /// values): a loaded document must not run with another action space
    /// than its configuration's.
    fn fits(&self, cfg: &LearnerConfig) -> bool;
    /// Eq. (4): the interpolated values y^smm over the action cells.
    fn values(&self, sm2: &[f64], out: &mut Vec<f64>) {
        self.maps().field_input(sm2, out);
    }
    /// Chooses an action from the values, the temperature and the agent's
    /// suggestions (whose lifetimes this spends). With a `trace`, also
    /// records the field's parts there; the choice is the same either way.
    fn select(
        &mut self,
        cfg: &LearnerConfig,
        values: &[f64],
        temperature: f64,
        suggestions: &mut Suggestions,
        rng: &mut impl Rng,
        trace: Option<&mut FieldTrace>,
    ) -> (Decision, Gate);
}

/// The paper's motor map: static layer (Q-maps) plus the dynamic field.
#[derive(Debug, Serialize, Deserialize)]
pub struct FieldModel {
    space: ActionSpace,
    maps: MotorMap,
    /// Rebuilt from the configuration after loading: scratch, not state.
    #[serde(skip)]
    field: Option<Box<NeuralField>>,
    #[serde(skip)]
    u: Vec<f64>,
}

/// A copy without the field's scratch buffers, which the copy rebuilds on
/// its first decision: a checkpoint copies the learner under the brain's
/// lock, and on a large field the scratch (several buffers of the field's
/// size) would be most of what it copies, for nothing it writes.
impl Clone for FieldModel {
    fn clone(&self) -> Self {
        FieldModel {
            space: self.space.clone(),
            maps: self.maps.clone(),
            field: None,
            u: Vec::new(),
        }
    }
}

impl ActionModel for FieldModel {
    fn build(cfg: &LearnerConfig, rng: &mut impl Rng) -> Self {
        let space = ActionSpace::new(&cfg.axes);
        let maps = MotorMap::new(&cfg.motor_map, cfg.state_map.neurons, space.cells(), rng);
        FieldModel {
            space,
            maps,
            field: None,
            u: Vec::new(),
        }
    }

    fn space(&self) -> &ActionSpace {
        &self.space
    }

    fn maps(&self) -> &MotorMap {
        &self.maps
    }

    fn maps_mut(&mut self) -> &mut MotorMap {
        &mut self.maps
    }

    fn fits(&self, cfg: &LearnerConfig) -> bool {
        self.space == ActionSpace::new(&cfg.axes)
    }

    /// Steps 6 to 8: u = T y^stoch + (1 - T) norm(y^smm) + suggestions (eq.
    /// 5), relaxed by the field into a winner blob whose centre of gravity
    /// is the action.
    fn select(
        &mut self,
        cfg: &LearnerConfig,
        values: &[f64],
        temperature: f64,
        suggestions: &mut Suggestions,
        rng: &mut impl Rng,
        mut trace: Option<&mut FieldTrace>,
    ) -> (Decision, Gate) {
        let space = &self.space;
        let field = self
            .field
            .get_or_insert_with(|| Box::new(NeuralField::new(&cfg.field, space)));
        let u = &mut self.u;
        u.clear();
        u.extend_from_slice(values);
        normalise(cfg.explore.normalisation, u);
        let greedy = argmax(values);
        if let Some(t) = trace.as_deref_mut() {
            t.q.clear();
            t.q.extend_from_slice(u);
        }
        let stoch = add_exploration(space, temperature, cfg.explore.sigma_stoch, rng, u);
        if let Some(t) = trace.as_deref_mut() {
            // Redone on zeros with the same blob function, so the parts are
            // exact rather than differences of rounded sums.
            t.exploration.clear();
            t.exploration.resize(u.len(), 0.0);
            if let Some(b) = &stoch {
                t.q.iter_mut().for_each(|v| *v *= 1.0 - temperature);
                let centre: Vec<f64> = space.coords_vec(b.cell).iter().map(|c| *c as f64).collect();
                let widths = vec![cfg.explore.sigma_stoch; space.dims()];
                add_gaussian_blob(space, &centre, &widths, temperature, &mut t.exploration);
            }
            t.stoch_cell = stoch.as_ref().map(|b| b.cell);
            t.temperature = temperature;
            suggestions_part(space, suggestions, u.len(), &mut t.suggestions);
        }
        let suggested = suggestions.apply_and_age(space, u);
        let outcome = field.relax(u);
        if let Some(t) = trace {
            t.input.clear();
            t.input.extend_from_slice(u);
            t.settled.clear();
            t.settled.extend_from_slice(field.activity());
            t.winner.clone_from(&outcome.gate);
            t.end = match outcome.end {
                FieldEnd::Winner => TraceEnd::Winner,
                FieldEnd::Fallback => TraceEnd::Fallback,
                FieldEnd::Unsettled => TraceEnd::Unsettled,
            };
        }

        let d = space.dims();
        let mut action = Vec::with_capacity(d);
        let mut cell = Vec::with_capacity(d);
        for (i, c) in outcome.coords.iter().enumerate() {
            let m = space.axes()[i].cells;
            let c = c.clamp(0.0, (m - 1) as f64);
            action.push(space.axes()[i].clamp(space.to_action(i, c)));
            cell.push(c.round() as usize);
        }
        let chosen = space.index(&cell);
        let explored = stoch.is_some()
            && match outcome.end {
                FieldEnd::Winner => !outcome.gate.iter().any(|(r, _)| *r == greedy),
                _ => chosen != greedy,
            };
        let decision = Decision {
            action,
            cell,
            q: values[chosen],
            explored,
            settled: outcome.settled(),
            iterations: outcome.iterations,
            suggested,
        };
        (decision, outcome.gate)
    }
}

/// The discrete baseline: one Q-value per state neuron and discrete action.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TableModel {
    grid: ActionSpace,
    maps: MotorMap,
    exploration: DiscreteExploration,
    #[serde(skip)]
    u: Vec<f64>,
}

impl ActionModel for TableModel {
    fn build(cfg: &LearnerConfig, rng: &mut impl Rng) -> Self {
        let grid = action_grid(cfg);
        let maps = MotorMap::new(&cfg.motor_map, cfg.state_map.neurons, grid.cells(), rng);
        TableModel {
            grid,
            maps,
            exploration: cfg.discrete.exploration,
            u: Vec::new(),
        }
    }

    fn space(&self) -> &ActionSpace {
        &self.grid
    }

    fn maps(&self) -> &MotorMap {
        &self.maps
    }

    fn maps_mut(&mut self) -> &mut MotorMap {
        &mut self.maps
    }

    fn fits(&self, cfg: &LearnerConfig) -> bool {
        self.grid == action_grid(cfg) && self.exploration == cfg.discrete.exploration
    }

    /// Epsilon-greedy (or Boltzmann) over Q(x, a); suggestions, when
    /// present, are added to the min-max scaled values like in the field.
    fn select(
        &mut self,
        cfg: &LearnerConfig,
        values: &[f64],
        temperature: f64,
        suggestions: &mut Suggestions,
        rng: &mut impl Rng,
        mut trace: Option<&mut FieldTrace>,
    ) -> (Decision, Gate) {
        let u = &mut self.u;
        u.clear();
        u.extend_from_slice(values);
        let suggested = !suggestions.is_empty();
        if let Some(t) = trace.as_deref_mut() {
            t.q.clone_from(u);
            if suggested {
                normalise(cfg.explore.normalisation, &mut t.q);
            }
            t.exploration.clear();
            t.exploration.resize(u.len(), 0.0);
            suggestions_part(&self.grid, suggestions, u.len(), &mut t.suggestions);
            t.settled.clear();
            t.stoch_cell = None;
            t.temperature = temperature;
            t.end = TraceEnd::Table;
        }
        if suggested {
            normalise(cfg.explore.normalisation, u);
            suggestions.apply_and_age(&self.grid, u);
        }
        let (pick, explored) = choose(self.exploration, u, temperature, rng);
        let decision = Decision {
            action: self.grid.cell_center(pick),
            cell: self.grid.coords_vec(pick),
            q: values[pick],
            explored,
            settled: true,
            iterations: 0,
            suggested,
        };
        if let Some(t) = trace {
            t.input.clone_from(u);
            t.winner = vec![(pick, 1.0)];
        }
        (decision, vec![(pick, 1.0)])
    }
}

/// The suggestions' share of the field input: the same blobs superimposed
/// on zeros, from a copy, so the agent's lifetimes are spent only once.
fn suggestions_part(space: &ActionSpace, s: &Suggestions, cells: usize, out: &mut Vec<f64>) {
    out.clear();
    out.resize(cells, 0.0);
    s.clone().apply_and_age(space, out);
}
