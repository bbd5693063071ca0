//! Suggestions: Gaussian blobs that other agents (or people) add to an
//! agent's field input to steer its choice (SPEC.md section 2.3).

use serde::{Deserialize, Serialize};

use crate::error::{ErrorCode, ProtoError};
use crate::version::Version;

/// The lifetime a suggestion gets when the sender does not say: one step,
/// so a forgotten sender cannot bias a field for long.
pub const DEFAULT_TTL_STEPS: u32 = 1;

fn default_ttl() -> u32 {
    DEFAULT_TTL_STEPS
}

/// Blob width in action units: one value for every axis, or one per axis
/// (axes have different units, e.g. rad and cm/step).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Width {
    Uniform(f64),
    PerAxis(Vec<f64>),
}

impl Width {
    /// The width along axis `i`. `None` past the end of a per-axis width,
    /// which [`Suggestion::validate`] rules out.
    pub fn along(&self, i: usize) -> Option<f64> {
        match self {
            Width::Uniform(w) => Some(*w),
            Width::PerAxis(ws) => ws.get(i).copied(),
        }
    }
}

/// `{"v":1, "source", "center", "width", "gain", "ttl_steps"}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Suggestion {
    pub v: Version,
    /// Who suggests: an agent id or any name. Free text, never a key
    /// segment. The daemon does not use it: suggestions add up, several
    /// from one source included, until each one's ttl runs out.
    pub source: String,
    /// The suggested action, in axis units.
    pub center: Vec<f64>,
    pub width: Width,
    /// Positive excites the field there, negative inhibits.
    pub gain: f64,
    /// Steps of the receiving agent the suggestion stays active;
    /// [`DEFAULT_TTL_STEPS`] when absent.
    #[serde(default = "default_ttl")]
    pub ttl_steps: u32,
}

impl Suggestion {
    /// Checks a suggestion against the receiving brain before it enters any
    /// field, so a bad one is refused whole rather than half applied.
    ///
    /// Codes: `bad_dimension` for a `center` or per-axis `width` of the wrong
    /// length, `non_finite` for NaN or infinity anywhere, `malformed` for a
    /// width that is not positive or a zero lifetime, `limit` for a lifetime
    /// above `max_ttl` (the configured maximum, a resource bound).
    pub fn validate(&self, action_dim: usize, max_ttl: u32) -> Result<(), ProtoError> {
        if self.center.len() != action_dim {
            return Err(ProtoError::bad_dimension(format!(
                "center has {} values; the action space has {action_dim} axes",
                self.center.len()
            )));
        }
        if let Width::PerAxis(ws) = &self.width {
            if ws.len() != action_dim {
                return Err(ProtoError::bad_dimension(format!(
                    "width has {} values; the action space has {action_dim} axes",
                    ws.len()
                )));
            }
        }
        if let Some(i) = self.center.iter().position(|x| !x.is_finite()) {
            return Err(ProtoError::non_finite(format!(
                "center[{i}] is {}",
                self.center[i]
            )));
        }
        if !self.gain.is_finite() {
            return Err(ProtoError::non_finite(format!("gain is {}", self.gain)));
        }
        let widths: &[f64] = match &self.width {
            Width::Uniform(w) => std::slice::from_ref(w),
            Width::PerAxis(ws) => ws,
        };
        for (i, &w) in widths.iter().enumerate() {
            let which = match self.width {
                Width::Uniform(_) => "width".to_owned(),
                Width::PerAxis(_) => format!("width[{i}]"),
            };
            if !w.is_finite() {
                return Err(ProtoError::non_finite(format!("{which} is {w}")));
            }
            if w <= 0.0 {
                return Err(ProtoError::malformed(format!(
                    "{which} is {w}; widths must be positive"
                )));
            }
        }
        if self.ttl_steps == 0 {
            return Err(ProtoError::malformed(
                "ttl_steps is 0; a suggestion must live at least one step",
            ));
        }
        if self.ttl_steps > max_ttl {
            return Err(ProtoError::new(
                ErrorCode::Limit,
                format!(
                    "ttl_steps is {}; this learner allows at most {max_ttl}",
                    self.ttl_steps
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn good() -> Suggestion {
        Suggestion {
            v: Version,
            source: "r2".into(),
            center: vec![0.1, 2.0],
            width: Width::PerAxis(vec![0.05, 0.4]),
            gain: 0.5,
            ttl_steps: 5,
        }
    }

    fn code(s: &Suggestion) -> ErrorCode {
        s.validate(2, 100).unwrap_err().code
    }

    #[test]
    fn accepts_good() {
        good().validate(2, 100).unwrap();
        Suggestion {
            width: Width::Uniform(1.0),
            gain: -2.0,
            ttl_steps: 100,
            ..good()
        }
        .validate(2, 100)
        .unwrap();
    }

    #[test]
    fn width_is_untagged_and_ttl_defaults() {
        let s: Suggestion =
            serde_json::from_str(r#"{"v":1,"source":"x","center":[0,1],"width":0.2,"gain":1}"#)
                .unwrap();
        assert_eq!(s.width, Width::Uniform(0.2));
        assert_eq!(s.ttl_steps, DEFAULT_TTL_STEPS);
        assert_eq!(s.width.along(1), Some(0.2));
        let s: Suggestion = serde_json::from_str(
            r#"{"v":1,"source":"x","center":[0,1],"width":[0.2,3],"gain":1,"ttl_steps":4}"#,
        )
        .unwrap();
        assert_eq!(s.width, Width::PerAxis(vec![0.2, 3.0]));
        assert_eq!(s.width.along(1), Some(3.0));
        assert_eq!(s.width.along(2), None);
        assert_eq!(
            serde_json::to_value(&s.width).unwrap(),
            serde_json::json!([0.2, 3.0])
        );
        assert!(serde_json::from_str::<Width>("\"wide\"").is_err());
    }

    #[test]
    fn bad_dimension() {
        assert_eq!(
            code(&Suggestion {
                center: vec![0.0],
                ..good()
            }),
            ErrorCode::BadDimension
        );
        assert_eq!(
            code(&Suggestion {
                center: vec![0.0; 3],
                ..good()
            }),
            ErrorCode::BadDimension
        );
        assert_eq!(
            code(&Suggestion {
                width: Width::PerAxis(vec![1.0]),
                ..good()
            }),
            ErrorCode::BadDimension
        );
    }

    #[test]
    fn non_finite() {
        for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            assert_eq!(
                code(&Suggestion {
                    center: vec![0.0, x],
                    ..good()
                }),
                ErrorCode::NonFinite
            );
            assert_eq!(
                code(&Suggestion { gain: x, ..good() }),
                ErrorCode::NonFinite
            );
            assert_eq!(
                code(&Suggestion {
                    width: Width::Uniform(x),
                    ..good()
                }),
                ErrorCode::NonFinite
            );
            assert_eq!(
                code(&Suggestion {
                    width: Width::PerAxis(vec![1.0, x]),
                    ..good()
                }),
                ErrorCode::NonFinite
            );
        }
    }

    #[test]
    fn width_must_be_positive() {
        for w in [0.0, -0.0, -1.0] {
            assert_eq!(
                code(&Suggestion {
                    width: Width::Uniform(w),
                    ..good()
                }),
                ErrorCode::Malformed
            );
            assert_eq!(
                code(&Suggestion {
                    width: Width::PerAxis(vec![w, 1.0]),
                    ..good()
                }),
                ErrorCode::Malformed
            );
        }
    }

    #[test]
    fn ttl_bounds() {
        assert_eq!(
            code(&Suggestion {
                ttl_steps: 0,
                ..good()
            }),
            ErrorCode::Malformed
        );
        assert_eq!(
            code(&Suggestion {
                ttl_steps: 101,
                ..good()
            }),
            ErrorCode::Limit
        );
        assert_eq!(
            code(&Suggestion {
                ttl_steps: u32::MAX,
                ..good()
            }),
            ErrorCode::Limit
        );
    }
}
