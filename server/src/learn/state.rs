//! The learner's whole state as one versioned document: maps, schedules'
//! counters, temperature, RNG state and configuration. Loading it resumes
//! exactly where saving left off. Bytes in, bytes out: files and atomic
//! writes are the service's business.

use serde::{Deserialize, Serialize};

use super::error::StateError;
use super::learner::{AnyLearner, Learner};

/// The document version this build writes and reads.
pub const STATE_VERSION: u32 = 1;

#[derive(Serialize)]
struct DocumentRef<'a> {
    version: u32,
    learner: &'a AnyLearner,
}

#[derive(Deserialize)]
struct Document {
    learner: AnyLearner,
}

#[derive(Deserialize)]
struct VersionOnly {
    version: Option<u32>,
}

/// Serialises a learner to its versioned JSON document.
pub fn to_document(learner: &AnyLearner) -> Vec<u8> {
    serde_json::to_vec(&DocumentRef {
        version: STATE_VERSION,
        learner,
    })
    .expect("a learner always serialises: it holds no maps with non-string keys")
}

/// Loads a learner from its document, refusing other versions, broken
/// documents, invalid configurations and maps that do not fit them.
pub fn from_document(bytes: &[u8]) -> Result<AnyLearner, StateError> {
    let head: VersionOnly =
        serde_json::from_slice(bytes).map_err(|e| StateError::Invalid(e.to_string()))?;
    match head.version {
        Some(STATE_VERSION) => {}
        Some(found) => {
            return Err(StateError::Version {
                found,
                supported: STATE_VERSION,
            })
        }
        None => return Err(StateError::Invalid("no \"version\" field".into())),
    }
    let doc: Document =
        serde_json::from_slice(bytes).map_err(|e| StateError::Invalid(e.to_string()))?;
    let learner = doc.learner;
    let cfg = learner.config();
    cfg.validate()?;
    if let Some(sm) = learner.state_map() {
        if sm.dim() != cfg.sensor_dim || sm.neurons() != cfg.state_map.neurons {
            return Err(StateError::Invalid(
                "the state map does not match the configuration".into(),
            ));
        }
        if !sm.is_consistent() {
            return Err(StateError::Invalid(
                "the state map's reference vectors are broken or not finite".into(),
            ));
        }
    }
    if let Some(q) = learner.q_maps() {
        if q.neurons() != cfg.state_map.neurons
            || q.cells() != learner.action_space().cells()
            || !q.is_consistent()
        {
            return Err(StateError::Invalid(
                "the Q-maps do not match the configuration or are not finite".into(),
            ));
        }
    }
    Ok(learner)
}
