//! The learner core: neural-field topological Q-learning, after the seed
//! paper (section IV). Pure and deterministic: no I/O, no clock, no global
//! random state. One file per part of the paper.
pub mod action_space;
pub mod config;
pub mod discrete;
pub mod error;
pub mod explore;
pub mod field;
pub mod learner;
pub mod motor_map;
pub mod nfq;
pub mod qlearn;
pub mod schedule;
pub mod state;
pub mod state_map;
pub mod suggestion;
pub mod winner;
