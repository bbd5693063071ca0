//! Error codes and the wire error reply.
//!
//! The codes are part of the interface (SPEC.md section 5): clients branch
//! on them, the daemon counts errors by them in `/metrics`, so they are a
//! closed enum serialised as fixed snake_case strings.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::keyexpr::KeyError;
use crate::version::Version;

/// Why a request was refused. A refused request changes nothing in the
/// learner, whatever its code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorCode {
    /// Not JSON, wrong field types, missing fields, another schema version,
    /// or a value outside its domain (e.g. a zero suggestion lifetime).
    Malformed,
    /// A vector has the wrong length for the brain it was sent to.
    BadDimension,
    /// NaN or infinity where a number is needed, or a number beyond 1e9 in
    /// magnitude (it could overflow into one); refused so a brain is never
    /// poisoned.
    NonFinite,
    /// A `seq` lower than the last answered one, or a gap; also a new
    /// episode that does not start at seq 0, and a step after `done`.
    StaleSeq,
    /// The key names a brain this learner does not serve.
    UnknownBrain,
    /// The payload exceeds the configured size limit.
    TooLarge,
    /// A configured resource limit (agents, brains, suggestions, lifetime).
    Limit,
    /// A bug on the learner's side; the request itself may be fine.
    Internal,
}

impl ErrorCode {
    /// Every code, for metrics that must report zero counts too.
    pub const ALL: [ErrorCode; 8] = [
        ErrorCode::Malformed,
        ErrorCode::BadDimension,
        ErrorCode::NonFinite,
        ErrorCode::StaleSeq,
        ErrorCode::UnknownBrain,
        ErrorCode::TooLarge,
        ErrorCode::Limit,
        ErrorCode::Internal,
    ];

    /// The wire string, usable as a metrics label without going through serde.
    pub const fn as_str(self) -> &'static str {
        match self {
            ErrorCode::Malformed => "malformed",
            ErrorCode::BadDimension => "bad_dimension",
            ErrorCode::NonFinite => "non_finite",
            ErrorCode::StaleSeq => "stale_seq",
            ErrorCode::UnknownBrain => "unknown_brain",
            ErrorCode::TooLarge => "too_large",
            ErrorCode::Limit => "limit",
            ErrorCode::Internal => "internal",
        }
    }
}

impl fmt::Display for ErrorCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A protocol-level failure: the code a client branches on plus a message
/// for the human reading the log.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{code}: {message}")]
pub struct ProtoError {
    pub code: ErrorCode,
    pub message: String,
}

impl ProtoError {
    pub fn new(code: ErrorCode, message: impl Into<String>) -> Self {
        ProtoError {
            code,
            message: message.into(),
        }
    }

    pub fn malformed(message: impl Into<String>) -> Self {
        Self::new(ErrorCode::Malformed, message)
    }

    pub fn bad_dimension(message: impl Into<String>) -> Self {
        Self::new(ErrorCode::BadDimension, message)
    }

    pub fn non_finite(message: impl Into<String>) -> Self {
        Self::new(ErrorCode::NonFinite, message)
    }

    pub fn limit(message: impl Into<String>) -> Self {
        Self::new(ErrorCode::Limit, message)
    }

    /// The reply to send back for this error.
    pub fn to_reply(&self) -> ErrorReply {
        ErrorReply::new(self.code, self.message.clone())
    }
}

/// The `"error"` object of an [`ErrorReply`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ErrorBody {
    pub code: ErrorCode,
    pub message: String,
}

/// `{"v":1, "error": {"code": ..., "message": ...}}`, sent as a zenoh error
/// reply so clients can tell it from a [`crate::StepReply`] without parsing.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ErrorReply {
    pub v: Version,
    pub error: ErrorBody,
}

impl ErrorReply {
    pub fn new(code: ErrorCode, message: impl Into<String>) -> Self {
        ErrorReply {
            v: Version,
            error: ErrorBody {
                code,
                message: message.into(),
            },
        }
    }
}

impl From<ProtoError> for ErrorReply {
    fn from(e: ProtoError) -> Self {
        ErrorReply::new(e.code, e.message)
    }
}

impl From<KeyError> for ProtoError {
    /// A query or sample on a key that matched a wildcard but names no valid
    /// agent (e.g. `step/all`) is the sender's mistake.
    fn from(e: KeyError) -> Self {
        ProtoError::malformed(e.to_string())
    }
}

impl From<ErrorReply> for ProtoError {
    /// Lets a client surface a received error reply as its own error value.
    fn from(r: ErrorReply) -> Self {
        ProtoError::new(r.error.code, r.error.message)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_serialise_as_spec_strings() {
        for code in ErrorCode::ALL {
            let s = serde_json::to_string(&code).unwrap();
            assert_eq!(s, format!("\"{}\"", code.as_str()));
            assert_eq!(serde_json::from_str::<ErrorCode>(&s).unwrap(), code);
        }
        let names: Vec<_> = ErrorCode::ALL.iter().map(|c| c.as_str()).collect();
        assert_eq!(
            names,
            [
                "malformed",
                "bad_dimension",
                "non_finite",
                "stale_seq",
                "unknown_brain",
                "too_large",
                "limit",
                "internal"
            ]
        );
    }

    #[test]
    fn proto_error_converts_to_reply() {
        let e = ProtoError::new(ErrorCode::StaleSeq, "seq 3 after 5");
        let r: ErrorReply = e.clone().into();
        assert_eq!(r, e.to_reply());
        let json = serde_json::to_value(&r).unwrap();
        assert_eq!(
            json,
            serde_json::json!({"v": 1, "error": {"code": "stale_seq", "message": "seq 3 after 5"}})
        );
        assert_eq!(ProtoError::from(r), e);
        assert_eq!(e.to_string(), "stale_seq: seq 3 after 5");
    }

    #[test]
    fn bad_keys_are_malformed() {
        let e: ProtoError = crate::keyexpr::parse_step("topoq/v1/default/step/all")
            .unwrap_err()
            .into();
        assert_eq!(e.code, ErrorCode::Malformed);
        assert!(e.message.contains("reserved"), "{}", e.message);
    }
}
