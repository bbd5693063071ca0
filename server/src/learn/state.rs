//! The learner's whole state as one versioned document: maps, schedules'
//! counters, temperature, RNG state and configuration. Loading it resumes
//! exactly where saving left off. Bytes in, bytes out: files and atomic
//! writes are the service's business.

use serde::de::{DeserializeOwned, IgnoredAny};
use serde::{Deserialize, Serialize};

use super::error::StateError;
use super::learner::{AnyLearner, Learner};

/// For `skip_serializing_if`: a key added to the document after its
/// default had been written for years (a topology version, the field's
/// rest level) is left out at that default, so documents that do not use
/// it stay byte for byte as they were, and older builds still read them.
pub(crate) fn is_default<T: Default + PartialEq>(v: &T) -> bool {
    *v == T::default()
}

/// The document version this build writes. It also reads version 1, the
/// documents saved before Q(lambda): those learned with the one-step rule,
/// and resume with it (`lambda` 0) rather than with today's default.
pub const STATE_VERSION: u32 = 2;

#[derive(Serialize)]
struct DocumentRef<'a, S: Serialize> {
    version: u32,
    learner: &'a AnyLearner,
    #[serde(skip_serializing_if = "Option::is_none")]
    service: Option<&'a S>,
}

/// Unknown keys are refused, as in a configuration: a misspelt `service`
/// would otherwise load the brain without its record, and say nothing.
#[derive(Deserialize)]
#[serde(bound = "S: DeserializeOwned", deny_unknown_fields)]
struct Document<S> {
    /// Read (and checked) by [`VersionOnly`] first; named here only so
    /// that it is not an unknown key.
    #[allow(dead_code)]
    version: IgnoredAny,
    learner: AnyLearner,
    service: Option<S>,
}

#[derive(Deserialize)]
struct VersionOnly {
    version: Option<u32>,
}

/// Serialises a learner to its versioned JSON document.
pub fn to_document(learner: &AnyLearner) -> Vec<u8> {
    to_document_with::<()>(learner, None)
}

/// [`to_document`] with the service's own record of the brain (such as the
/// episodes its clients reported) under `service`: the learner neither
/// reads nor needs it, but one file keeps both consistent.
pub fn to_document_with<S: Serialize>(learner: &AnyLearner, service: Option<&S>) -> Vec<u8> {
    serde_json::to_vec(&DocumentRef {
        version: STATE_VERSION,
        learner,
        service,
    })
    .expect("a learner always serialises: it holds no maps with non-string keys")
}

/// A version-1 document has no `qlearn.lambda`: it was saved by a learner
/// with the paper's one-step rule, which is what it must resume with.
fn one_step_rule_for_v1(doc: &mut serde_json::Value) {
    let Some(learners) = doc.get_mut("learner").and_then(|l| l.as_object_mut()) else {
        return;
    };
    for body in learners.values_mut() {
        if let Some(q) = body
            .pointer_mut("/config/qlearn")
            .and_then(|q| q.as_object_mut())
        {
            q.entry("lambda").or_insert(0.0.into());
        }
    }
}

/// Loads a learner from its document, refusing other versions, broken
/// documents, invalid configurations and maps that do not fit them.
pub fn from_document(bytes: &[u8]) -> Result<AnyLearner, StateError> {
    from_document_with::<IgnoredAny>(bytes).map(|(learner, _)| learner)
}

/// [`from_document`], with the `service` record if the document has one (a
/// record that is not an `S` refuses the document like a broken map).
pub fn from_document_with<S: DeserializeOwned>(
    bytes: &[u8],
) -> Result<(AnyLearner, Option<S>), StateError> {
    let head: VersionOnly =
        serde_json::from_slice(bytes).map_err(|e| StateError::Invalid(e.to_string()))?;
    let doc: Document<S> = match head.version {
        Some(STATE_VERSION) => {
            serde_json::from_slice(bytes).map_err(|e| StateError::Invalid(e.to_string()))?
        }
        Some(1) => {
            let mut v: serde_json::Value =
                serde_json::from_slice(bytes).map_err(|e| StateError::Invalid(e.to_string()))?;
            one_step_rule_for_v1(&mut v);
            serde_json::from_value(v).map_err(|e| StateError::Invalid(e.to_string()))?
        }
        Some(found) => {
            return Err(StateError::Version {
                found,
                supported: STATE_VERSION,
            })
        }
        None => return Err(StateError::Invalid("no \"version\" field".into())),
    };
    let Document {
        learner, service, ..
    } = doc;
    let cfg = learner.config();
    cfg.validate()?;
    // An edited method would serve one learner and report, validate and
    // reset as another.
    if learner.method() != cfg.method {
        return Err(StateError::Invalid(format!(
            "the stored learner is {} but its configuration says method {}",
            learner.method().as_str(),
            cfg.method.as_str()
        )));
    }
    if !learner.fits_config() {
        return Err(StateError::Invalid(
            "the stored state map or action space is not the one its configuration builds".into(),
        ));
    }
    if let Some(sm) = learner.state_map() {
        if !sm.is_consistent() {
            return Err(StateError::Invalid(
                "the state map's reference vectors (or a growing map's edges, errors or \
                 counts) are broken or not finite"
                    .into(),
            ));
        }
    }
    if let Some(q) = learner.q_maps() {
        if q.neurons() != cfg.state_map.neurons
            || q.cells() != learner.action_space().cells()
            || !q.is_consistent()
        {
            return Err(StateError::Invalid(format!(
                "the Q-maps do not match the configuration, or hold a value that is not \
                 finite or is beyond {:e}",
                super::motor_map::MAX_Q
            )));
        }
    }
    Ok((learner, service))
}
