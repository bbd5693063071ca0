//! The zenoh endpoint every side meets on by default, and the message for
//! an endpoint that does not parse. Parsing itself is zenoh's; it lives
//! with the sides that link zenoh.

/// Where the daemon listens and the CLI connects when told nothing else.
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";

/// The error for a string that is not a zenoh endpoint, with the form it
/// should have (zenoh's own message names its source file instead).
pub fn bad_endpoint(ep: &str) -> String {
    format!(
        "`{ep}` is not a zenoh endpoint: expected <protocol>/<address>, \
         e.g. {DEFAULT_ENDPOINT} or tls/robot-7.local:7447"
    )
}
