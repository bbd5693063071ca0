//! The key expressions of SPEC.md section 5.
//!
//! Built and parsed in one place so that the daemon, the client and the CLI
//! cannot drift apart on a segment name. Builders take validated ids and so
//! cannot fail; [`Key::parse`] turns a concrete key that zenoh delivered
//! (e.g. the key of a query on `topoq/v1/<brain>/step/*`) back into the
//! brain and agent it names.
//!
//! | key expression | kind |
//! | --- | --- |
//! | `topoq/v1/<brain>/step/<agent>` | queryable (learner) |
//! | `topoq/v1/<brain>/action/<agent>` | publication (learner) |
//! | `topoq/v1/<brain>/suggest/<agent>` | subscription (learner) |
//! | `topoq/v1/<brain>/suggest/all` | subscription (learner) |
//! | `topoq/v1/<brain>/maps` | queryable (learner) |
//! | `topoq/v1/<brain>/info` | queryable (learner) |
//! | `topoq/v1/<brain>/agents/<agent>` | liveliness token (client) |
//! | `topoq/v1/learners/<learner-id>` | liveliness token (learner) |

use std::fmt;
use std::str::FromStr;

use crate::id::{AgentId, BrainId, Id, IdError, MAX_ID_LEN};

/// The root every topoq key starts with; the `v1` follows
/// [`crate::SCHEMA_VERSION`] so two protocol revisions never see each other.
pub const PREFIX: &str = "topoq/v1";

/// The segment after [`PREFIX`] that holds learner liveliness tokens.
pub const LEARNERS: &str = "learners";

/// The suggestion target segment that addresses every agent of a brain.
pub const ALL: &str = "all";

/// Who a suggestion is for.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum SuggestTarget {
    Agent(AgentId),
    /// Every agent of the brain (`suggest/all`).
    All,
}

impl fmt::Display for SuggestTarget {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SuggestTarget::Agent(a) => f.write_str(a.as_str()),
            SuggestTarget::All => f.write_str(ALL),
        }
    }
}

/// A concrete topoq key expression, parsed.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Key {
    Step {
        brain: BrainId,
        agent: AgentId,
    },
    Action {
        brain: BrainId,
        agent: AgentId,
    },
    Suggest {
        brain: BrainId,
        target: SuggestTarget,
    },
    Maps {
        brain: BrainId,
    },
    Info {
        brain: BrainId,
    },
    /// An agent's liveliness token.
    Agent {
        brain: BrainId,
        agent: AgentId,
    },
    /// A learner process's liveliness token.
    Learner {
        id: Id,
    },
}

/// Why a string is not a topoq key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KeyError {
    #[error("key {key:?} does not start with {PREFIX:?}")]
    Prefix { key: String },
    #[error("key {key:?} is not one of the topoq/v1 key expressions")]
    Shape { key: String },
    #[error("key {key:?}: bad id segment: {source}")]
    Id {
        key: String,
        #[source]
        source: IdError,
    },
}

/// Keys (and names taken from them) in errors are cut short: the error
/// text must stay bounded whatever a peer sends.
pub fn shown(key: &str) -> String {
    const MAX: usize = 4 * MAX_ID_LEN + 32;
    if key.len() <= MAX {
        key.to_owned()
    } else {
        let mut end = MAX;
        while !key.is_char_boundary(end) {
            end -= 1;
        }
        format!("{}...", &key[..end])
    }
}

/// What follows `topoq/v1/` in `key`.
fn after_prefix(key: &str) -> Option<&str> {
    key.strip_prefix(PREFIX).and_then(|r| r.strip_prefix('/'))
}

/// The segment after the prefix, unchecked: the brain of a brain's key
/// (or `learners`), even where the rest of the key does not parse.
pub fn brain_segment(key: &str) -> Option<&str> {
    after_prefix(key).and_then(|rest| rest.split('/').next())
}

/// Who answers a query on a concrete key, by its shape alone (ids
/// unchecked): the daemon's catch-all must answer exactly the queries that
/// no other queryable will, or a mistyped key would end in silence.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QueryShape<'a> {
    /// `<brain>/step/<agent>`, `<brain>/maps` or `<brain>/info`: the
    /// queryables of the brain it names, where that brain is served.
    Brain(&'a str),
    /// `learners/<learner-id>`: that learner's own queryable.
    Learner,
    /// Anything else: no learner declares a queryable of its shape.
    Other,
}

/// The [`QueryShape`] of `key`; looks at no more than four segments, since
/// the catch-all asks this of every query under `topoq/v1`.
pub fn query_shape(key: &str) -> QueryShape<'_> {
    let Some(rest) = after_prefix(key) else {
        return QueryShape::Other;
    };
    let mut segs = rest.split('/');
    let shape = (segs.next(), segs.next(), segs.next(), segs.next());
    match shape {
        (Some(LEARNERS), Some(_), None, _) => QueryShape::Learner,
        (Some(brain), Some("step"), Some(_), None)
        | (Some(brain), Some("maps" | "info"), None, _) => QueryShape::Brain(brain),
        _ => QueryShape::Other,
    }
}

/// The key expressions a learner answers queries on, for an error that
/// has to say where a query should have gone.
pub const QUERY_KEYS: &str =
    "topoq/v1/<brain>/step/<agent>, topoq/v1/<brain>/maps and topoq/v1/<brain>/info";

impl Key {
    /// Parses a concrete key (no wildcards).
    pub fn parse(key: &str) -> Result<Key, KeyError> {
        if key == PREFIX {
            // The root alone starts with the prefix; it is only not a key.
            return Err(KeyError::Shape { key: shown(key) });
        }
        let rest = after_prefix(key).ok_or_else(|| KeyError::Prefix { key: shown(key) })?;
        let id_err = |source| KeyError::Id {
            key: shown(key),
            source,
        };
        let shape = || KeyError::Shape { key: shown(key) };
        let segs: Vec<&str> = rest.split('/').collect();
        match segs.as_slice() {
            [LEARNERS, id] => Ok(Key::Learner {
                id: Id::new(*id).map_err(id_err)?,
            }),
            [brain, "maps"] => Ok(Key::Maps {
                brain: BrainId::new(*brain).map_err(id_err)?,
            }),
            [brain, "info"] => Ok(Key::Info {
                brain: BrainId::new(*brain).map_err(id_err)?,
            }),
            [brain, "suggest", ALL] => Ok(Key::Suggest {
                brain: BrainId::new(*brain).map_err(id_err)?,
                target: SuggestTarget::All,
            }),
            [brain, kind @ ("step" | "action" | "suggest" | "agents"), agent] => {
                let brain = BrainId::new(*brain).map_err(id_err)?;
                let agent = AgentId::new(*agent).map_err(id_err)?;
                Ok(match *kind {
                    "step" => Key::Step { brain, agent },
                    "action" => Key::Action { brain, agent },
                    "suggest" => Key::Suggest {
                        brain,
                        target: SuggestTarget::Agent(agent),
                    },
                    _ => Key::Agent { brain, agent },
                })
            }
            _ => Err(shape()),
        }
    }

    /// The brain the key belongs to; `None` for a learner token.
    pub fn brain(&self) -> Option<&BrainId> {
        match self {
            Key::Step { brain, .. }
            | Key::Action { brain, .. }
            | Key::Suggest { brain, .. }
            | Key::Maps { brain }
            | Key::Info { brain }
            | Key::Agent { brain, .. } => Some(brain),
            Key::Learner { .. } => None,
        }
    }

    /// The single agent the key names; `None` for `suggest/all` and for
    /// brain- or learner-wide keys.
    pub fn agent(&self) -> Option<&AgentId> {
        match self {
            Key::Step { agent, .. } | Key::Action { agent, .. } | Key::Agent { agent, .. } => {
                Some(agent)
            }
            Key::Suggest {
                target: SuggestTarget::Agent(agent),
                ..
            } => Some(agent),
            _ => None,
        }
    }
}

impl fmt::Display for Key {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Key::Step { brain, agent } => write!(f, "{PREFIX}/{brain}/step/{agent}"),
            Key::Action { brain, agent } => write!(f, "{PREFIX}/{brain}/action/{agent}"),
            Key::Suggest { brain, target } => write!(f, "{PREFIX}/{brain}/suggest/{target}"),
            Key::Maps { brain } => write!(f, "{PREFIX}/{brain}/maps"),
            Key::Info { brain } => write!(f, "{PREFIX}/{brain}/info"),
            Key::Agent { brain, agent } => write!(f, "{PREFIX}/{brain}/agents/{agent}"),
            Key::Learner { id } => write!(f, "{PREFIX}/{LEARNERS}/{id}"),
        }
    }
}

impl FromStr for Key {
    type Err = KeyError;
    fn from_str(s: &str) -> Result<Key, KeyError> {
        Key::parse(s)
    }
}

/// `topoq/v1/<brain>/step/<agent>`
pub fn step(brain: &BrainId, agent: &AgentId) -> String {
    format!("{PREFIX}/{brain}/step/{agent}")
}

/// `topoq/v1/<brain>/step/*`: the learner's queryable for all agents.
pub fn step_wildcard(brain: &BrainId) -> String {
    format!("{PREFIX}/{brain}/step/*")
}

/// `topoq/v1/<brain>/action/<agent>`
pub fn action(brain: &BrainId, agent: &AgentId) -> String {
    format!("{PREFIX}/{brain}/action/{agent}")
}

/// `topoq/v1/<brain>/action/*`: to watch every agent's decisions.
pub fn action_wildcard(brain: &BrainId) -> String {
    format!("{PREFIX}/{brain}/action/*")
}

/// `topoq/v1/<brain>/suggest/<agent>` or `.../suggest/all`.
pub fn suggest(brain: &BrainId, target: &SuggestTarget) -> String {
    format!("{PREFIX}/{brain}/suggest/{target}")
}

/// `topoq/v1/<brain>/suggest/<agent>`
pub fn suggest_agent(brain: &BrainId, agent: &AgentId) -> String {
    format!("{PREFIX}/{brain}/suggest/{agent}")
}

/// `topoq/v1/<brain>/suggest/all`
pub fn suggest_all(brain: &BrainId) -> String {
    format!("{PREFIX}/{brain}/suggest/{ALL}")
}

/// `topoq/v1/<brain>/suggest/*`: one learner subscription that receives
/// both per-agent and `all` suggestions (`all` is just another segment).
pub fn suggest_wildcard(brain: &BrainId) -> String {
    format!("{PREFIX}/{brain}/suggest/*")
}

/// `topoq/v1/<brain>/maps`
pub fn maps(brain: &BrainId) -> String {
    format!("{PREFIX}/{brain}/maps")
}

/// `topoq/v1/<brain>/info`
pub fn info(brain: &BrainId) -> String {
    format!("{PREFIX}/{brain}/info")
}

/// `topoq/v1/*/info`: discovers every brain on the network with one get.
pub fn info_wildcard() -> String {
    format!("{PREFIX}/*/info")
}

/// `topoq/v1/<brain>/agents/<agent>`: an agent's liveliness token.
pub fn agent_token(brain: &BrainId, agent: &AgentId) -> String {
    format!("{PREFIX}/{brain}/agents/{agent}")
}

/// `topoq/v1/<brain>/agents/*`: what a learner watches to see agents leave.
pub fn agents_wildcard(brain: &BrainId) -> String {
    format!("{PREFIX}/{brain}/agents/*")
}

/// `topoq/v1/learners/<learner-id>`: a learner process's liveliness token.
pub fn learner_token(id: &Id) -> String {
    format!("{PREFIX}/{LEARNERS}/{id}")
}

/// `topoq/v1/learners/*`
pub fn learners_wildcard() -> String {
    format!("{PREFIX}/{LEARNERS}/*")
}

/// The brain and agent of a `step` key, for the learner's queryable.
pub fn parse_step(key: &str) -> Result<(BrainId, AgentId), KeyError> {
    match Key::parse(key)? {
        Key::Step { brain, agent } => Ok((brain, agent)),
        _ => Err(KeyError::Shape { key: shown(key) }),
    }
}

/// The brain and agent of an `action` key, for watchers.
pub fn parse_action(key: &str) -> Result<(BrainId, AgentId), KeyError> {
    match Key::parse(key)? {
        Key::Action { brain, agent } => Ok((brain, agent)),
        _ => Err(KeyError::Shape { key: shown(key) }),
    }
}

/// The brain and target of a `suggest` key, for the learner's subscriber.
pub fn parse_suggest(key: &str) -> Result<(BrainId, SuggestTarget), KeyError> {
    match Key::parse(key)? {
        Key::Suggest { brain, target } => Ok((brain, target)),
        _ => Err(KeyError::Shape { key: shown(key) }),
    }
}

/// The brain and agent of an agent liveliness token.
pub fn parse_agent_token(key: &str) -> Result<(BrainId, AgentId), KeyError> {
    match Key::parse(key)? {
        Key::Agent { brain, agent } => Ok((brain, agent)),
        _ => Err(KeyError::Shape { key: shown(key) }),
    }
}

/// The learner id of a learner liveliness token.
pub fn parse_learner_token(key: &str) -> Result<Id, KeyError> {
    match Key::parse(key)? {
        Key::Learner { id } => Ok(id),
        _ => Err(KeyError::Shape { key: shown(key) }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_brain_segment_is_read_even_where_the_key_does_not_parse() {
        let bad_agent = "topoq/v1/default/step/bad.name";
        assert!(Key::parse(bad_agent).is_err());
        assert_eq!(brain_segment(bad_agent), Some("default"));
        assert_eq!(brain_segment("topoq/v1/b"), Some("b"));
        assert_eq!(brain_segment("topoq/v2/b/info"), None);
        assert_eq!(brain_segment("topoq/v1"), None);
    }

    #[test]
    fn a_query_shape_names_who_answers_it() {
        use QueryShape::*;
        for (key, want) in [
            ("topoq/v1/default/step/r1", Brain("default")),
            ("topoq/v1/default/step/bad.name", Brain("default")),
            ("topoq/v1/nobrain/maps", Brain("nobrain")),
            ("topoq/v1/default/info", Brain("default")),
            ("topoq/v1/learners/step/r1", Brain("learners")),
            ("topoq/v1/learners/abc", Learner),
            ("topoq/v1/default/step/a/b", Other),
            ("topoq/v1/default/step", Other),
            ("topoq/v1/default/maps/x", Other),
            ("topoq/v1/default/action/r1", Other),
            ("topoq/v1/default/suggest/all", Other),
            ("topoq/v1/default", Other),
            ("topoq/v1/learners", Other),
            ("topoq/v1", Other),
            ("topoq/v2/default/info", Other),
        ] {
            assert_eq!(query_shape(key), want, "{key}");
        }
    }

    fn b(s: &str) -> BrainId {
        BrainId::new(s).unwrap()
    }
    fn a(s: &str) -> AgentId {
        AgentId::new(s).unwrap()
    }

    #[test]
    fn builders_match_the_spec_table() {
        let (br, ag) = (b("default"), a("khepera-1"));
        assert_eq!(step(&br, &ag), "topoq/v1/default/step/khepera-1");
        assert_eq!(step_wildcard(&br), "topoq/v1/default/step/*");
        assert_eq!(action(&br, &ag), "topoq/v1/default/action/khepera-1");
        assert_eq!(action_wildcard(&br), "topoq/v1/default/action/*");
        assert_eq!(
            suggest_agent(&br, &ag),
            "topoq/v1/default/suggest/khepera-1"
        );
        assert_eq!(
            suggest(&br, &SuggestTarget::Agent(ag.clone())),
            "topoq/v1/default/suggest/khepera-1"
        );
        assert_eq!(suggest_all(&br), "topoq/v1/default/suggest/all");
        assert_eq!(
            suggest(&br, &SuggestTarget::All),
            "topoq/v1/default/suggest/all"
        );
        assert_eq!(suggest_wildcard(&br), "topoq/v1/default/suggest/*");
        assert_eq!(maps(&br), "topoq/v1/default/maps");
        assert_eq!(info(&br), "topoq/v1/default/info");
        assert_eq!(info_wildcard(), "topoq/v1/*/info");
        assert_eq!(agent_token(&br, &ag), "topoq/v1/default/agents/khepera-1");
        assert_eq!(agents_wildcard(&br), "topoq/v1/default/agents/*");
        let l = Id::new("host-7_pid42").unwrap();
        assert_eq!(learner_token(&l), "topoq/v1/learners/host-7_pid42");
        assert_eq!(learners_wildcard(), "topoq/v1/learners/*");
    }

    #[test]
    fn parse_round_trips_every_kind() {
        let (br, ag) = (b("dock"), a("r_2"));
        let keys = [
            Key::Step {
                brain: br.clone(),
                agent: ag.clone(),
            },
            Key::Action {
                brain: br.clone(),
                agent: ag.clone(),
            },
            Key::Suggest {
                brain: br.clone(),
                target: SuggestTarget::Agent(ag.clone()),
            },
            Key::Suggest {
                brain: br.clone(),
                target: SuggestTarget::All,
            },
            Key::Maps { brain: br.clone() },
            Key::Info { brain: br.clone() },
            Key::Agent {
                brain: br.clone(),
                agent: ag.clone(),
            },
            Key::Learner {
                id: Id::new("L1").unwrap(),
            },
        ];
        for k in keys {
            let s = k.to_string();
            assert_eq!(Key::parse(&s).unwrap(), k, "{s}");
            assert_eq!(s.parse::<Key>().unwrap(), k);
        }
    }

    #[test]
    fn typed_parsers() {
        assert_eq!(
            parse_step("topoq/v1/default/step/r1").unwrap(),
            (b("default"), a("r1"))
        );
        assert_eq!(
            parse_action("topoq/v1/default/action/r1").unwrap(),
            (b("default"), a("r1"))
        );
        assert_eq!(
            parse_suggest("topoq/v1/default/suggest/all").unwrap(),
            (b("default"), SuggestTarget::All)
        );
        assert_eq!(
            parse_suggest("topoq/v1/default/suggest/r1").unwrap(),
            (b("default"), SuggestTarget::Agent(a("r1")))
        );
        assert_eq!(
            parse_agent_token("topoq/v1/default/agents/r1").unwrap(),
            (b("default"), a("r1"))
        );
        assert_eq!(parse_learner_token("topoq/v1/learners/x").unwrap(), "x");
        // The right shape for another parser is still an error here.
        assert!(matches!(
            parse_step("topoq/v1/default/action/r1"),
            Err(KeyError::Shape { .. })
        ));
        assert!(parse_learner_token("topoq/v1/default/maps").is_err());
    }

    #[test]
    fn accessors() {
        let k = Key::parse("topoq/v1/d/step/r").unwrap();
        assert_eq!(k.brain().unwrap(), "d");
        assert_eq!(k.agent().unwrap(), "r");
        let k = Key::parse("topoq/v1/d/suggest/all").unwrap();
        assert_eq!(k.agent(), None);
        assert_eq!(Key::parse("topoq/v1/learners/x").unwrap().brain(), None);
    }

    #[test]
    fn rejects_bad_keys() {
        let long = "x".repeat(65);
        let bad_prefix = [
            "",
            "topoq",
            "topoq/v2/default/maps",
            "topoq/v1default/maps",
            "other/v1/default/maps",
        ];
        for k in bad_prefix {
            assert!(
                matches!(Key::parse(k), Err(KeyError::Prefix { .. })),
                "{k:?}"
            );
        }
        // The bare root starts with the prefix: it is the shape that is
        // wrong ("does not start with topoq/v1" would be untrue).
        let bad_shape = [
            "topoq/v1",
            "topoq/v1/",
            "topoq/v1/default",
            "topoq/v1/default/step",
            "topoq/v1/default/step/r1/extra",
            "topoq/v1/default/maps/extra",
            "topoq/v1/default/unknown/r1",
            "topoq/v1/default/agents",
            "topoq/v1/learners",
            "topoq/v1/learners/a/b",
        ];
        for k in bad_shape {
            assert!(
                matches!(Key::parse(k), Err(KeyError::Shape { .. })),
                "{k:?}"
            );
        }
        let bad_id = [
            "topoq/v1/default/step/*".to_owned(),
            "topoq/v1/*/info".to_owned(),
            "topoq/v1/**/maps".to_owned(),
            "topoq/v1/default/step/".to_owned(),
            "topoq/v1//maps".to_owned(),
            "topoq/v1/de fault/maps".to_owned(),
            "topoq/v1/default/step/r.1".to_owned(),
            "topoq/v1/default/step/all".to_owned(),
            "topoq/v1/default/agents/all".to_owned(),
            "topoq/v1/learners/step/r1".to_owned(),
            format!("topoq/v1/{long}/maps"),
            format!("topoq/v1/default/step/{long}"),
            format!("topoq/v1/learners/{long}"),
        ];
        for k in &bad_id {
            assert!(matches!(Key::parse(k), Err(KeyError::Id { .. })), "{k:?}");
        }
        assert!(Key::parse(&format!("topoq/v1/{}/maps", "x".repeat(64))).is_ok());
    }

    #[test]
    fn error_text_is_bounded() {
        let key = format!("topoq/v1/{}", "é".repeat(100_000));
        let msg = Key::parse(&key).unwrap_err().to_string();
        assert!(msg.len() < 1000, "{}", msg.len());
    }
}
