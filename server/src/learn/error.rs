//! Errors of the learner core. They are values, never panics: the daemon
//! turns them into error replies, and a rejected input changes nothing.

use thiserror::Error;

/// A configuration that cannot run. `field` is the dotted path of the bad
/// value, so a user can find it in their file.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("invalid configuration: {field}: {message}")]
pub struct ConfigError {
    pub field: String,
    pub message: String,
}

impl ConfigError {
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        ConfigError {
            field: field.into(),
            message: message.into(),
        }
    }
}

/// An input the learner refuses. Checked before anything is touched.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum StepError {
    #[error("expected {expected} sensor values, got {got}")]
    BadDimension { expected: usize, got: usize },
    /// A value out of bounds, named with its index where it has one.
    #[error("{what}")]
    NonFinite { what: String },
    #[error("expected {expected} suggestion coordinates, got {got}")]
    BadSuggestionDimension { expected: usize, got: usize },
    #[error("invalid suggestion: {0}")]
    BadSuggestion(String),
    /// An [`AgentState`](super::learner::AgentState) that was not made by
    /// this learner's own steps (one deserialised to resume an episode)
    /// and does not fit its maps.
    #[error("agent state does not fit this learner: {0}")]
    BadAgentState(String),
}

/// A learner document that cannot be loaded.
#[derive(Debug, Error)]
pub enum StateError {
    #[error(
        "learner state version {found} is not supported (this build reads version {supported})"
    )]
    Version { found: u32, supported: u32 },
    #[error("learner state is not valid: {0}")]
    Invalid(String),
    #[error(transparent)]
    Config(#[from] ConfigError),
}
