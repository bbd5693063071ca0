//! Resource limits (SPEC.md section 8).
//!
//! They live in the protocol crate because clients need them too: a client
//! that knows the payload limit can refuse an oversize request locally with
//! the same `too_large` code the learner would send.

use std::path::Path;
use std::time::Duration;

/// Largest message accepted, in bytes (64 KiB): far above any real step
/// (8 sensors) or snapshot request. A larger payload is refused before
/// the daemon copies it; zenoh's own bound on what it reassembles is its
/// `transport.link.rx.max_message_size` (1 GiB unless configured).
pub const DEFAULT_MAX_PAYLOAD_BYTES: usize = 64 * 1024;
/// Agents one brain keeps sessions for.
pub const DEFAULT_MAX_AGENTS_PER_BRAIN: usize = 1024;
/// Brains one learner process serves.
pub const DEFAULT_MAX_BRAINS: usize = 64;
/// Longest suggestion lifetime, in the receiving agent's steps.
pub const DEFAULT_MAX_SUGGESTION_TTL: u32 = 100;
/// An agent silent for this long is dropped even if its token lingers.
pub const DEFAULT_IDLE_TIMEOUT: Duration = Duration::from_secs(10 * 60);

/// The most a configuration file (`topoq-sim --config`, the daemon's
/// `--brain NAME=FILE`, either side's `--zenoh-config`) may hold. Real
/// ones are a few KiB; the cap is what keeps `--config /dev/zero` (or a
/// log given by mistake) from being read until memory runs out.
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

/// The refusal of a file over [`MAX_CONFIG_BYTES`].
pub fn config_too_large(path: &Path) -> String {
    format!(
        "{}: more than {} MiB, too large for a configuration file",
        path.display(),
        MAX_CONFIG_BYTES >> 20
    )
}

/// Checks a configuration file before a parser that reads it whole is
/// given it (zenoh's `Config::from_file`): it must be a regular file
/// within [`MAX_CONFIG_BYTES`]. A device or a pipe has no length to check,
/// so it is refused by name.
pub fn check_config_file(path: &Path) -> Result<(), String> {
    let meta =
        std::fs::metadata(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    if !meta.is_file() {
        return Err(format!(
            "{}: not a regular file (a configuration is read from a file)",
            path.display()
        ));
    }
    if meta.len() > MAX_CONFIG_BYTES {
        return Err(config_too_large(path));
    }
    Ok(())
}

/// The configurable limits; [`Limits::default`] gives SPEC.md's values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    pub max_payload_bytes: usize,
    pub max_agents_per_brain: usize,
    pub max_brains: usize,
    pub max_suggestion_ttl: u32,
    pub idle_timeout: Duration,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_payload_bytes: DEFAULT_MAX_PAYLOAD_BYTES,
            max_agents_per_brain: DEFAULT_MAX_AGENTS_PER_BRAIN,
            max_brains: DEFAULT_MAX_BRAINS,
            max_suggestion_ttl: DEFAULT_MAX_SUGGESTION_TTL,
            idle_timeout: DEFAULT_IDLE_TIMEOUT,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spec_defaults() {
        let l = Limits::default();
        assert_eq!(l.max_payload_bytes, 65_536);
        assert_eq!(l.max_agents_per_brain, 1024);
        assert_eq!(l.max_brains, 64);
        assert_eq!(l.max_suggestion_ttl, 100);
        assert_eq!(l.idle_timeout, Duration::from_secs(600));
    }
}
