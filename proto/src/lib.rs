//! topoq wire protocol: the JSON messages, key expressions, ids, error codes
//! and limits that the learner daemon, the client library and the simulator
//! share (SPEC.md section 5). No networking and no zenoh here (the one
//! file-system call is [`limits::check_config_file`]'s size check), so
//! every side can depend on it and the protocol can be tested without a
//! network.
//!
//! One concern per module:
//!
//! - [`version`]: the `"v": 1` field every message carries, and its check.
//! - [`error`]: [`ErrorCode`], [`ProtoError`] and the wire [`ErrorReply`].
//! - [`id`]: validated brain, agent and learner ids.
//! - [`keyexpr`]: building and parsing the `topoq/v1/...` key expressions.
//! - [`step`]: [`StepRequest`] / [`StepReply`], their validation and decoder.
//! - [`action`]: the [`ActionEvent`] published after each step.
//! - [`suggestion`]: [`Suggestion`] (field input from other agents) and its validation.
//! - [`info`]: [`Info`], the action [`Axis`] description, and [`LearnerInfo`].
//! - [`snapshot`]: the Q-map [`Snapshot`] served on `maps` and HTTP `/maps`.
//! - [`nested`]: flat row-major Q-maps to nested JSON arrays and back.
//! - [`limits`]: the configurable [`Limits`] with SPEC.md section 8 defaults.
//! - [`network`]: the default zenoh endpoint, the bad-endpoint message, and
//!   zenoh's errors without their source locations.
//! - [`codec`]: size-bounded decoding of any message into a [`ProtoError`].

pub mod action;
pub mod codec;
pub mod error;
pub mod id;
pub mod info;
pub mod keyexpr;
pub mod limits;
pub mod nested;
pub mod network;
pub mod snapshot;
pub mod step;
pub mod suggestion;
pub mod version;

pub use action::ActionEvent;
pub use codec::{decode, decode_step_request, decode_suggestion, encode};
pub use error::{ErrorBody, ErrorCode, ErrorReply, ProtoError};
pub use id::{AgentId, BrainId, Id, IdError, MAX_ID_LEN};
pub use info::{Axis, Info, LearnerInfo, Method};
pub use keyexpr::{Key, KeyError, QueryShape, SuggestTarget};
pub use limits::Limits;
pub use nested::{flatten, nest, NestError};
pub use network::{bad_endpoint, endpoint_problem, plain_zenoh_error, DEFAULT_ENDPOINT};
pub use snapshot::{NeuronSnapshot, Snapshot};
pub use step::{Done, Mode, StepReply, StepRequest};
pub use suggestion::{Suggestion, Width};
pub use version::{Version, SCHEMA_VERSION};
