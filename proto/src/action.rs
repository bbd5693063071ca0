//! The event a learner publishes after every step.
//!
//! Other agents and observers subscribe to `action/*` to see what each agent
//! does, e.g. to turn one robot's choice into a suggestion for another.

use serde::{Deserialize, Serialize};

use crate::id::AgentId;
use crate::step::StepReply;
use crate::version::Version;

/// `{"v":1, "agent", "episode", "seq", "action", "explored", "q", "suggested"}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActionEvent {
    pub v: Version,
    pub agent: AgentId,
    pub episode: u64,
    pub seq: u64,
    /// `null` for the step that ended an episode.
    pub action: Option<Vec<f64>>,
    pub explored: bool,
    pub q: f64,
    /// As in [`StepReply::suggested`]; absent reads as `false`.
    #[serde(default)]
    pub suggested: bool,
}

impl ActionEvent {
    /// The event for a reply just sent to `agent`, so the two cannot disagree.
    pub fn from_reply(agent: AgentId, reply: &StepReply) -> Self {
        ActionEvent {
            v: Version,
            agent,
            episode: reply.episode,
            seq: reply.seq,
            action: reply.action.clone(),
            explored: reply.explored,
            q: reply.q,
            suggested: reply.suggested,
        }
    }
}
