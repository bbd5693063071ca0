//! topoq learner.
pub mod learn;
