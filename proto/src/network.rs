//! What every side says about the network: the zenoh endpoint they meet on
//! by default, the message for an endpoint that does not parse, the
//! checks zenoh's parser leaves out (a port, a protocol these builds
//! link), and zenoh's errors without their source locations. Parsing
//! itself is zenoh's; it lives with the sides that link zenoh, since this
//! crate does not.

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

/// The protocols topoq's builds link (zenoh's `transport_tcp` and
/// `transport_tls`).
pub const PROTOCOLS: [&str; 2] = ["tcp", "tls"];

/// What is wrong with an endpoint that zenoh's parser takes but that
/// cannot work: zenoh checks only the `<protocol>/<address>` shape, so
/// `tcp/127.0.0.1` (no port) or `udp/...` (not built in) would otherwise
/// be reported much later as "no daemon answered", or in zenoh's words.
/// `None` for a usable one; its metadata and config parts (`?`, `#`) are
/// zenoh's to check.
pub fn endpoint_problem(ep: &str) -> Option<String> {
    if ep.chars().any(char::is_whitespace) {
        return Some(format!("`{ep}` holds a space"));
    }
    let (protocol, rest) = ep.split_once('/')?;
    if !PROTOCOLS.contains(&protocol) {
        return Some(format!(
            "`{ep}`: protocol `{protocol}` is not built in; topoq speaks {}",
            PROTOCOLS.join(" and ")
        ));
    }
    let address = rest.split(['?', '#']).next().unwrap_or(rest);
    let port_ok = |host: &str, port: &str| {
        !host.is_empty()
            && !port.is_empty()
            && port.bytes().all(|b| b.is_ascii_digit())
            && port.parse::<u16>().is_ok()
    };
    let ok = match address.rsplit_once(':') {
        Some((host, port)) => port_ok(host, port) && !host.contains('/'),
        None => false,
    };
    (!ok).then(|| {
        format!(
            "`{ep}`: the address must be a host and a port (0 to 65535), such as \
             127.0.0.1:7447 or [::1]:7447"
        )
    })
}

/// A zenoh error's text without the ` at /path/to/file.rs:123.` that zenoh
/// appends to each cause: that names zenoh's source, and a user who reads
/// it learns nothing about their own mistake.
pub fn plain_zenoh_error(text: &str) -> String {
    // A configuration file's error is json5's Debug form,
    // `JSON error: Message { msg: "...", location: Some(Location { .. }) }`:
    // its message is what the user needs.
    const OPEN: &str = "Message { msg: \"";
    let text = match (text.find(OPEN), text.rfind("\", location: ")) {
        (Some(i), Some(j)) if i + OPEN.len() <= j => {
            let msg = &text[i + OPEN.len()..j];
            format!("{}{}", &text[..i], msg.replace("\\\"", "\""))
        }
        _ => text.to_owned(),
    };
    let text = text.as_str();
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(i) = rest.find(" at ") {
        out.push_str(&rest[..i]);
        let after = &rest[i + 4..];
        let token_end = after.find(char::is_whitespace).unwrap_or(after.len());
        let token = after[..token_end].trim_end_matches(['.', ',', ')', ']', '"']);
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
        // A configuration file's error, as zenoh's Config::from_file gives it.
        let file = "JSON error: Message { msg: \"Endpoints must be of the form \
                    <protocol>/<address>: 127.0.0.1:17460 at /r/zenoh-protocol/src/core/endpoint.rs:615.\", \
                    location: Some(Location { line: 1, column: 24 }) }";
        assert_eq!(
            plain_zenoh_error(file),
            "JSON error: Endpoints must be of the form <protocol>/<address>: 127.0.0.1:17460"
        );
    }

    #[test]
    fn endpoints_zenoh_parses_but_cannot_use_are_named() {
        for good in [
            "tcp/127.0.0.1:7447",
            "tls/robot-7.local:7447",
            "tcp/[::1]:0",
            "tcp/h:1?x=y#z",
        ] {
            assert_eq!(endpoint_problem(good), None, "{good}");
        }
        for (bad, says) in [
            ("tcp/127.0.0.1", "a host and a port"),
            ("tcp/127.0.0.1:99999", "a host and a port"),
            ("tcp/127.0.0.1:abc", "a host and a port"),
            ("tcp/:7447", "a host and a port"),
            ("tcp//127.0.0.1:7447", "a host and a port"),
            ("tcp/127.0.0.1:-1", "a host and a port"),
            ("tcp/127.0.0.1:7447 ", "holds a space"),
            (
                "udp/127.0.0.1:7447",
                "protocol `udp` is not built in; topoq speaks tcp and tls",
            ),
            ("TCP/127.0.0.1:7447", "protocol `TCP`"),
        ] {
            let problem = endpoint_problem(bad).unwrap_or_else(|| panic!("{bad} passed"));
            assert!(problem.contains(says), "{bad}: {problem}");
        }
    }
}
