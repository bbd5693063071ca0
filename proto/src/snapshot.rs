//! The Q-map snapshot served on `topoq/v1/<brain>/maps` and HTTP `/maps`.
//!
//! One shape for both transports so a tool written against one works on
//! the other. The Q-map of each neuron is nested (see [`crate::nested`])
//! because the snapshot is read by people and plotting scripts, not by the
//! learner.

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::id::BrainId;
use crate::info::Axis;
use crate::nested::{flatten, nest, NestError};
use crate::version::Version;

/// One state neuron: its reference vector and its Q-map over the field.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NeuronSnapshot {
    pub id: usize,
    /// The neuron's reference vector in sensor space.
    pub prototype: Vec<f64>,
    /// Nested arrays, outer index = first axis.
    pub q: Value,
}

impl NeuronSnapshot {
    /// Builds the entry from the learner's flat row-major Q-map.
    pub fn new(
        id: usize,
        prototype: Vec<f64>,
        q_flat: &[f64],
        cells: &[usize],
    ) -> Result<Self, NestError> {
        Ok(NeuronSnapshot {
            id,
            prototype,
            q: nest(q_flat, cells)?,
        })
    }

    /// The Q-map back in flat row-major order, checked against `cells`.
    pub fn q_flat(&self, cells: &[usize]) -> Result<Vec<f64>, NestError> {
        flatten(&self.q, cells)
    }
}

/// `{"v":1, "brain", "learner_steps", "episodes", "sensor_dim", "axes",
/// "neurons": [{"id", "prototype", "q"}]}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    pub v: Version,
    pub brain: BrainId,
    pub learner_steps: u64,
    pub episodes: u64,
    pub sensor_dim: usize,
    pub axes: Vec<Axis>,
    pub neurons: Vec<NeuronSnapshot>,
}

impl Snapshot {
    /// Cells per axis, first axis first, for [`NeuronSnapshot::q_flat`].
    pub fn cells(&self) -> Vec<usize> {
        self.axes.iter().map(|a| a.cells).collect()
    }
}
