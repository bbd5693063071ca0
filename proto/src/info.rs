//! What a brain is: its method, its sensor dimension and its action axes.
//!
//! Served on `topoq/v1/<brain>/info` so a client can size its vectors and
//! label its plots without being configured twice.

use serde::{Deserialize, Serialize};

use crate::id::BrainId;
use crate::version::Version;

/// The learning method behind a brain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Neural-field topological Q-learning, the paper's method.
    Nfq,
    /// The discrete tabular baseline (SPEC.md section 2.6).
    Discrete,
    /// Uniformly random actions, the floor every method must beat.
    Random,
}

/// One action axis: the field spans `[min, max]` with `cells` cells.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Axis {
    pub name: String,
    /// Only for display; an empty string when the axis is unitless.
    #[serde(default)]
    pub unit: String,
    pub min: f64,
    pub max: f64,
    pub cells: usize,
    /// The actions the robot can take, `[lo, hi]` inside `[min, max]`:
    /// decisions are clamped into it and the cells beyond it stand for its
    /// ends (beyond SPEC.md; absent when it is the whole axis).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit: Option<[f64; 2]>,
}

/// `{"v":1, "brain", "method", "sensor_dim", "axes", "neurons",
/// "learner_steps", "episodes", "decisions"}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Info {
    pub v: Version,
    pub brain: BrainId,
    pub method: Method,
    pub sensor_dim: usize,
    pub axes: Vec<Axis>,
    /// State-map neurons (states, for the discrete baseline).
    pub neurons: usize,
    pub learner_steps: u64,
    pub episodes: u64,
    /// Decisions made in learning mode (beyond SPEC.md: a fresh brain has
    /// none, while a first step of an episode decides without learning).
    /// 0 from a daemon that does not send it.
    #[serde(default)]
    pub decisions: u64,
}

impl Info {
    /// The action dimension, which suggestions must match.
    pub fn action_dim(&self) -> usize {
        self.axes.len()
    }

    /// Cells per axis, first axis first, as [`crate::nest`] takes them.
    pub fn cells(&self) -> Vec<usize> {
        self.axes.iter().map(|a| a.cells).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn method_strings() {
        for (m, s) in [
            (Method::Nfq, "nfq"),
            (Method::Discrete, "discrete"),
            (Method::Random, "random"),
        ] {
            assert_eq!(serde_json::to_value(m).unwrap(), s);
            assert_eq!(serde_json::from_value::<Method>(s.into()).unwrap(), m);
        }
        assert!(serde_json::from_str::<Method>("\"NFQ\"").is_err());
    }
}

/// What a learner process answers on its own token's key,
/// `topoq/v1/learners/<id>`: the brains it serves (SPEC.md section 5: the
/// token marks "a learner process, with the brains it serves"; a token
/// carries no payload, so the list is a query away). `{"v":1, "learner",
/// "brains"}`, the brains sorted.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LearnerInfo {
    pub v: Version,
    pub learner: crate::Id,
    pub brains: Vec<BrainId>,
}
