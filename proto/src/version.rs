//! The schema version field.
//!
//! Every message carries `"v": 1` so that a client and a learner built
//! against different protocol revisions fail loudly on the first message
//! instead of misreading each other's fields.

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// The protocol revision this build speaks; it is also the `v1` in every key
/// expression.
pub const SCHEMA_VERSION: u32 = 1;

/// The `"v"` field of a message.
///
/// A zero-sized marker rather than a `u32` so that a message value can never
/// hold another version: it always serialises as [`SCHEMA_VERSION`], and
/// deserialisation rejects any other number (and a missing field) with a
/// message that names both versions.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub struct Version;

impl Serialize for Version {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u32(SCHEMA_VERSION)
    }
}

impl<'de> Deserialize<'de> for Version {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = u64::deserialize(d)?;
        if v == u64::from(SCHEMA_VERSION) {
            Ok(Version)
        } else {
            Err(serde::de::Error::custom(format_args!(
                "unsupported schema version {v}: this build speaks version {SCHEMA_VERSION}"
            )))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serialises_as_one() {
        assert_eq!(serde_json::to_string(&Version).unwrap(), "1");
    }

    #[test]
    fn rejects_other_versions() {
        assert!(serde_json::from_str::<Version>("1").is_ok());
        let err = serde_json::from_str::<Version>("2")
            .unwrap_err()
            .to_string();
        assert!(err.contains("unsupported schema version 2"), "{err}");
        assert!(serde_json::from_str::<Version>("\"1\"").is_err());
        assert!(serde_json::from_str::<Version>("1.5").is_err());
    }
}
