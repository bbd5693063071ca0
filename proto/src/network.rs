//! What every side says about the network: the zenoh endpoint they meet on
//! by default, the message for an endpoint that does not parse, and
//! zenoh's errors without their source locations. Parsing and the errors
//! themselves are zenoh's; they live with the sides that link zenoh.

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

/// A zenoh error's text without the ` at /path/to/file.rs:123.` that zenoh
/// appends to each cause: that names zenoh's source, and a user who reads
/// it learns nothing about their own mistake.
pub fn plain_zenoh_error(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(i) = rest.find(" at ") {
        out.push_str(&rest[..i]);
        let after = &rest[i + 4..];
        let token_end = after.find(char::is_whitespace).unwrap_or(after.len());
        let token = after[..token_end].trim_end_matches(['.', ',', ')', ']']);
        let is_location = token
            .rsplit_once(".rs:")
            .is_some_and(|(_, line)| !line.is_empty() && line.bytes().all(|b| b.is_ascii_digit()));
        if is_location {
            // Drop the location and the full stop zenoh puts after it.
            let tail = &after[token.len()..];
            rest = tail.strip_prefix('.').unwrap_or(tail);
        } else {
            out.push_str(" at ");
            rest = after;
        }
    }
    out.push_str(rest);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zenoh_source_locations_are_dropped_and_the_rest_kept() {
        let e = "Can not create a new TCP listener bound to tcp/127.0.0.1:7447: Address in use \
                 at /root/.cargo/registry/src/x/zenoh-1.10.2/src/net/runtime/orchestrator.rs:447.";
        assert_eq!(
            plain_zenoh_error(e),
            "Can not create a new TCP listener bound to tcp/127.0.0.1:7447: Address in use"
        );
        let bracketed = "bound to x: [x: Address already in use (os error 98) at /r/tcp.rs:61.]";
        assert_eq!(
            plain_zenoh_error(bracketed),
            "bound to x: [x: Address already in use (os error 98)]"
        );
        let nested = "a at /x/a.rs:1. b at /y/b.rs:22.";
        assert_eq!(plain_zenoh_error(nested), "a b");
        let plain = "no daemon at tcp/127.0.0.1:7447 answered; look at it";
        assert_eq!(plain_zenoh_error(plain), plain);
    }
}
