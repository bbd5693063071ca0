//! topoq learner: the pure learner core and the service around it.
//!
//! Layout, one concern per module:
//!
//! - [`learn`]: the learner core (no I/O, no clock, no network).
//! - [`session`]: the step protocol of SPEC.md section 5 for one agent.
//! - [`aside`]: a slow brain's work moved aside from tokio's workers.
//! - [`brain`]: a named brain (one learner, many agent sessions) and the
//!   [`brain::Registry`] of all brains, with their limits.
//! - [`metrics`]: atomic counters rendered as Prometheus text.
//! - [`log_limit`]: one log line per interval for peer-caused events.
//! - [`persist`]: versioned brain files, atomic writes, the saver thread.
//! - [`zenoh_io`]: queryables, subscribers and publications over zenoh.
//! - [`ring`]: the queues between zenoh and the brains, counting drops.
//! - [`heavy`]: the turns HTTP and zenoh share for snapshots and saves.
//! - [`http`]: the axum router (SPEC.md section 6).
//! - [`http_conn`]: the HTTP listener's connection cap and idle timeout.
//! - [`dashboard`]: the live web page and its JSON views.
//! - [`daemon`]: start-up, wiring and graceful shutdown.
//!
//! The last seven need the `service` feature (on by default).
pub mod aside;
pub mod brain;
#[cfg(feature = "service")]
pub mod daemon;
#[cfg(feature = "service")]
pub mod dashboard;
#[cfg(feature = "service")]
pub mod heavy;
#[cfg(feature = "service")]
pub mod http;
#[cfg(feature = "service")]
pub mod http_conn;
pub mod learn;
pub mod log_limit;
pub mod metrics;
pub mod persist;
#[cfg(feature = "service")]
pub mod ring;
pub mod session;
#[cfg(feature = "service")]
pub mod zenoh_io;
