//! One decision-and-learning step: the request a robot sends and the reply.
//!
//! An episode starts at `seq` 0 with `reward: null`; each later request
//! brings the reward of the previous action and the new sensors; a request
//! with `done` set ends the episode and its reply carries no action
//! (SPEC.md section 5). The session rules that need state (retries,
//! `stale_seq`) live in the daemon; what can be checked from one message
//! alone is checked by [`StepRequest::validate`].

use serde::{Deserialize, Serialize};

use crate::error::ProtoError;
use crate::version::Version;

/// How an episode ended, in Gymnasium's terms, because the update differs:
/// a terminal state has no future value, a cut-off one still has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Done {
    /// The task reached a terminal state (docked, or failed for good).
    Terminated,
    /// The episode was cut off (step limit) in a non-terminal state.
    Truncated,
}

/// Whether a step may learn and explore.
///
/// Absent means `learn`, so the simplest client (a training loop) need not
/// send it; evaluation must ask for `greedy` explicitly.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    #[default]
    Learn,
    /// No exploration noise (T = 0) and no update: for evaluation runs.
    Greedy,
}

/// `{"v":1, "episode", "seq", "sensors", "reward", "done", "mode"}`.
///
/// Unknown fields are ignored rather than refused so that a newer client
/// can add optional fields without breaking older learners.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepRequest {
    pub v: Version,
    pub episode: u64,
    pub seq: u64,
    pub sensors: Vec<f64>,
    /// The reward of the previous action; `null` at `seq` 0.
    #[serde(default)]
    pub reward: Option<f64>,
    #[serde(default)]
    pub done: Option<Done>,
    #[serde(default)]
    pub mode: Mode,
}

impl StepRequest {
    /// The first request of an episode: `seq` 0, no reward.
    pub fn start(episode: u64, sensors: Vec<f64>) -> Self {
        StepRequest {
            v: Version,
            episode,
            seq: 0,
            sensors,
            reward: None,
            done: None,
            mode: Mode::Learn,
        }
    }

    /// A later request of an episode, bringing the previous action's reward.
    pub fn next(episode: u64, seq: u64, sensors: Vec<f64>, reward: f64) -> Self {
        StepRequest {
            seq,
            reward: Some(reward),
            ..Self::start(episode, sensors)
        }
    }

    /// Checks what one message can tell on its own, so the daemon can refuse
    /// a bad request before it touches (and possibly poisons) a learner.
    ///
    /// Does not check `seq` against the session (that is `stale_seq`, which
    /// needs the daemon's state), nor whether `reward` is present at the
    /// right `seq`s.
    pub fn validate(&self, sensor_dim: usize) -> Result<(), ProtoError> {
        if self.sensors.len() != sensor_dim {
            return Err(ProtoError::bad_dimension(format!(
                "sensors has {} values; this brain takes {sensor_dim}",
                self.sensors.len()
            )));
        }
        if let Some(i) = self.sensors.iter().position(|x| !x.is_finite()) {
            return Err(ProtoError::non_finite(format!(
                "sensors[{i}] is {}",
                self.sensors[i]
            )));
        }
        if let Some(r) = self.reward.filter(|r| !r.is_finite()) {
            return Err(ProtoError::non_finite(format!("reward is {r}")));
        }
        Ok(())
    }

    /// The pair that identifies a step, for retry detection.
    pub fn step_id(&self) -> (u64, u64) {
        (self.episode, self.seq)
    }
}

/// `{"v":1, "episode", "seq", "action", "cell", "q", "explored", "settled",
/// "iterations", "learner_steps", "suggested"}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepReply {
    pub v: Version,
    pub episode: u64,
    pub seq: u64,
    /// The action in axis units; `null` when the request ended the episode.
    pub action: Option<Vec<f64>>,
    /// The winning field cell, one index per axis; `null` with `action`.
    pub cell: Option<Vec<usize>>,
    /// Q of the chosen action in the winning state (0 when there is none),
    /// so clients can plot value estimates without fetching the maps.
    pub q: f64,
    /// The choice differs from the greedy one because of exploration noise.
    pub explored: bool,
    /// The field relaxation converged within its iteration budget; `false`
    /// flags a decision taken from an unsettled field.
    pub settled: bool,
    /// Field iterations spent on this decision.
    pub iterations: u32,
    /// Learning steps this brain has taken in total, across agents.
    pub learner_steps: u64,
    /// Active suggestions contributed to the field input of this decision.
    /// Always serialised; absent (older learners) reads as `false`.
    #[serde(default)]
    pub suggested: bool,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::ErrorCode;

    #[test]
    fn defaults_when_absent() {
        let r: StepRequest =
            serde_json::from_str(r#"{"v":1,"episode":3,"seq":0,"sensors":[0.5]}"#).unwrap();
        assert_eq!(r, StepRequest::start(3, vec![0.5]));
        assert_eq!(r.mode, Mode::Learn);
    }

    #[test]
    fn enums_use_spec_strings() {
        let r = StepRequest {
            done: Some(Done::Truncated),
            mode: Mode::Greedy,
            ..StepRequest::next(1, 2, vec![], 1.0)
        };
        let v = serde_json::to_value(&r).unwrap();
        assert_eq!(v["done"], "truncated");
        assert_eq!(v["mode"], "greedy");
        assert_eq!(
            serde_json::to_value(Done::Terminated).unwrap(),
            "terminated"
        );
        assert_eq!(serde_json::to_value(Mode::Learn).unwrap(), "learn");
        // Absent fields are written out, as null or their default.
        let v = serde_json::to_value(StepRequest::start(0, vec![])).unwrap();
        assert!(v["reward"].is_null() && v["done"].is_null());
        assert_eq!(v["mode"], "learn");
        assert!(serde_json::from_str::<Mode>("\"Greedy\"").is_err());
        assert!(serde_json::from_str::<Done>("\"done\"").is_err());
    }

    #[test]
    fn validate_accepts_good_requests() {
        StepRequest::start(0, vec![0.0; 8]).validate(8).unwrap();
        StepRequest::next(0, 1, vec![-1e300; 8], -1.0)
            .validate(8)
            .unwrap();
    }

    #[test]
    fn validate_bad_dimension() {
        for n in [0, 7, 9] {
            let e = StepRequest::start(0, vec![0.0; n]).validate(8).unwrap_err();
            assert_eq!(e.code, ErrorCode::BadDimension, "{n}");
        }
    }

    #[test]
    fn validate_non_finite() {
        for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut s = vec![0.0; 8];
            s[5] = x;
            let e = StepRequest::start(0, s).validate(8).unwrap_err();
            assert_eq!(e.code, ErrorCode::NonFinite);
            assert!(e.message.contains("sensors[5]"), "{}", e.message);
            let e = StepRequest::next(0, 1, vec![0.0; 8], x)
                .validate(8)
                .unwrap_err();
            assert_eq!(e.code, ErrorCode::NonFinite);
            assert!(e.message.contains("reward"), "{}", e.message);
        }
    }

    #[test]
    fn reply_suggested_defaults_false_and_is_always_written() {
        let json = r#"{"v":1,"episode":1,"seq":4,"action":null,"cell":null,"q":0.0,
            "explored":false,"settled":true,"iterations":0,"learner_steps":9}"#;
        let r: StepReply = serde_json::from_str(json).unwrap();
        assert!(!r.suggested);
        let v = serde_json::to_value(&r).unwrap();
        assert_eq!(v["suggested"], false);
        assert!(v["action"].is_null() && v["cell"].is_null());
    }
}
