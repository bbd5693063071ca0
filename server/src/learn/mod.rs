//! learner core
