//! Validated ids for brains, agents and learner processes.
//!
//! Ids become single key-expression segments, so they are restricted to
//! `[A-Za-z0-9_-]`, 1 to 64 characters: no `/` to split a segment, no `*`
//! or `$` for zenoh to read as a wildcard, and a bound so a hostile client
//! cannot make the daemon hold huge keys. The newtypes validate once at
//! construction (and on deserialisation), so code holding one never checks
//! again.

use std::borrow::Borrow;
use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// Longest id accepted, in bytes (the allowed characters are all ASCII).
pub const MAX_ID_LEN: usize = 64;

/// Why a string is not a valid id.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum IdError {
    #[error("id is empty")]
    Empty,
    #[error("id is {len} bytes long; at most {MAX_ID_LEN} are allowed")]
    TooLong { len: usize },
    #[error("id {id:?} has {ch:?} at byte {pos}; only A-Z, a-z, 0-9, '_' and '-' are allowed")]
    BadChar { id: String, ch: char, pos: usize },
    #[error("{id:?} is reserved and cannot be used as {what}")]
    Reserved { id: String, what: &'static str },
}

fn check(s: &str) -> Result<(), IdError> {
    if s.is_empty() {
        return Err(IdError::Empty);
    }
    // Characters first: a long id of garbage is better reported as garbage.
    if let Some((pos, ch)) = s
        .char_indices()
        .find(|&(_, c)| !(c.is_ascii_alphanumeric() || c == '_' || c == '-'))
    {
        // Truncated so the error message is bounded by us, not by the input.
        let id: String = s.chars().take(MAX_ID_LEN).collect();
        return Err(IdError::BadChar { id, ch, pos });
    }
    if s.len() > MAX_ID_LEN {
        return Err(IdError::TooLong { len: s.len() });
    }
    Ok(())
}

macro_rules! id_type {
    ($(#[$doc:meta])* $name:ident, reserved = [$($reserved:literal),*], what = $what:literal) => {
        $(#[$doc])*
        #[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
        #[serde(try_from = "String", into = "String")]
        pub struct $name(String);

        impl $name {
            /// Validates `s`; see the module doc for the rules.
            pub fn new(s: impl Into<String>) -> Result<Self, IdError> {
                let s = s.into();
                check(&s)?;
                $(
                    if s == $reserved {
                        return Err(IdError::Reserved { id: s, what: $what });
                    }
                )*
                Ok($name(s))
            }

            pub fn as_str(&self) -> &str {
                &self.0
            }

            pub fn into_string(self) -> String {
                self.0
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(&self.0)
            }
        }

        impl FromStr for $name {
            type Err = IdError;
            fn from_str(s: &str) -> Result<Self, IdError> {
                Self::new(s)
            }
        }

        impl TryFrom<String> for $name {
            type Error = IdError;
            fn try_from(s: String) -> Result<Self, IdError> {
                Self::new(s)
            }
        }

        impl TryFrom<&str> for $name {
            type Error = IdError;
            fn try_from(s: &str) -> Result<Self, IdError> {
                Self::new(s)
            }
        }

        impl From<$name> for String {
            fn from(id: $name) -> String {
                id.0
            }
        }

        impl AsRef<str> for $name {
            fn as_ref(&self) -> &str {
                &self.0
            }
        }

        impl Borrow<str> for $name {
            fn borrow(&self) -> &str {
                &self.0
            }
        }

        impl PartialEq<str> for $name {
            fn eq(&self, other: &str) -> bool {
                self.0 == other
            }
        }

        impl PartialEq<&str> for $name {
            fn eq(&self, other: &&str) -> bool {
                self.0 == *other
            }
        }
    };
}

id_type!(
    /// A plain id, used for learner processes (`topoq/v1/learners/<id>`).
    Id,
    reserved = [],
    what = "an id"
);

id_type!(
    /// The name of a brain (one learner's state and Q-maps).
    ///
    /// `learners` is reserved: `topoq/v1/learners/<id>` would otherwise be
    /// indistinguishable from the `maps` and `info` keys of a brain with
    /// that name.
    BrainId,
    reserved = ["learners"],
    what = "a brain id"
);

id_type!(
    /// The name of an agent (one robot or simulated robot).
    ///
    /// `all` is reserved: `topoq/v1/<brain>/suggest/all` addresses every
    /// agent of a brain, so an agent called `all` could not be told apart.
    AgentId,
    reserved = ["all"],
    what = "an agent id"
);

impl BrainId {
    /// The brain a daemon serves when no `--brain` flag is given.
    pub fn default_brain() -> Self {
        BrainId("default".to_owned())
    }
}

impl From<BrainId> for Id {
    fn from(b: BrainId) -> Id {
        Id(b.0)
    }
}

impl From<AgentId> for Id {
    fn from(a: AgentId) -> Id {
        Id(a.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accepts_the_allowed_alphabet() {
        for s in ["a", "robot-1", "Khepera_II", "0", "-", "_", &"x".repeat(64)] {
            assert!(Id::new(s).is_ok(), "{s}");
            assert!(AgentId::new(s).is_ok(), "{s}");
            assert!(BrainId::new(s).is_ok(), "{s}");
        }
    }

    #[test]
    fn rejects_empty_long_and_bad_chars() {
        assert_eq!(Id::new(""), Err(IdError::Empty));
        assert_eq!(Id::new("x".repeat(65)), Err(IdError::TooLong { len: 65 }));
        for (s, ch, pos) in [
            ("a/b", '/', 1),
            ("*", '*', 0),
            ("**", '*', 0),
            ("$*", '$', 0),
            ("a b", ' ', 1),
            ("robot.1", '.', 5),
            ("é", 'é', 0),
            ("a\n", '\n', 1),
        ] {
            match Id::new(s) {
                Err(IdError::BadChar { ch: c, pos: p, .. }) => assert_eq!((c, p), (ch, pos), "{s}"),
                other => panic!("{s:?}: {other:?}"),
            }
        }
    }

    #[test]
    fn reserved_names() {
        assert!(matches!(AgentId::new("all"), Err(IdError::Reserved { .. })));
        assert!(AgentId::new("All").is_ok(), "zenoh keys are case-sensitive");
        assert!(Id::new("all").is_ok());
        assert!(BrainId::new("all").is_ok());
        assert!(matches!(
            BrainId::new("learners"),
            Err(IdError::Reserved { .. })
        ));
        assert!(AgentId::new("learners").is_ok());
    }

    #[test]
    fn serde_validates() {
        let a: AgentId = serde_json::from_str("\"r1\"").unwrap();
        assert_eq!(a, "r1");
        assert_eq!(serde_json::to_string(&a).unwrap(), "\"r1\"");
        assert!(serde_json::from_str::<AgentId>("\"all\"").is_err());
        assert!(serde_json::from_str::<AgentId>("\"a/b\"").is_err());
        assert!(serde_json::from_str::<BrainId>("\"\"").is_err());
    }

    #[test]
    fn error_message_is_bounded() {
        let long = format!("{}!", "y".repeat(10_000));
        let msg = Id::new(long).unwrap_err().to_string();
        assert!(msg.len() < 300, "{msg}");
    }
}
