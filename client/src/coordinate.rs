//! Coordination between agents through their fields (the paper's section
//! II ii): one agent's chosen actions, seen as ActionEvents, become
//! suggestions in another agent's field. A positive gain makes the follower
//! lean towards the leader's choice (agree, follow), a negative one away
//! from it (avoid choosing the same).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use tokio::task::JoinHandle;
use topoq_proto::{
    codec, keyexpr, ActionEvent, AgentId, SuggestTarget, Suggestion, Version, Width,
};

use crate::{zerr, Brain, Error, Result};

/// How a leader's actions are turned into suggestions.
#[derive(Clone, Debug, PartialEq)]
pub struct FollowOptions {
    /// Positive follows, negative avoids; in units of the normalised field
    /// input, whose Q part spans [0, 1].
    pub gain: f64,
    /// Blob width in action units: one for every axis, or one per axis.
    pub width: Width,
    /// Follower decisions each suggestion lives for.
    pub ttl_steps: u32,
}

impl Default for FollowOptions {
    fn default() -> Self {
        FollowOptions {
            gain: 1.0,
            width: Width::Uniform(0.1),
            ttl_steps: 1,
        }
    }
}

/// A running relay from a leader's ActionEvents to a follower's field.
/// Dropping it (or [`Follow::stop`]) ends the relay.
#[must_use = "dropping the Follow ends the relay at once; keep it for as long as it should run"]
pub struct Follow {
    task: JoinHandle<()>,
    relayed: Arc<AtomicU64>,
    skipped: Arc<AtomicU64>,
}

impl Follow {
    /// Suggestions published so far.
    pub fn relayed(&self) -> u64 {
        self.relayed.load(Ordering::Acquire)
    }

    /// Leader actions not relayed because the daemon would refuse the
    /// suggestion made of them: a per-axis width whose length is not the
    /// action's. (The daemon sends no reply to a put, so publishing them
    /// would count suggestions that never steer the follower.)
    pub fn skipped(&self) -> u64 {
        self.skipped.load(Ordering::Acquire)
    }

    pub fn stop(self) {}
}

impl Drop for Follow {
    fn drop(&mut self) {
        self.task.abort();
    }
}

impl Brain {
    /// Subscribes to `leader`'s ActionEvents and publishes each chosen
    /// action as a suggestion for `follower` on this brain. Events without
    /// an action (episode ends) are skipped. Returns once the subscription
    /// is declared.
    pub async fn follow(&self, leader: &str, follower: &str, o: FollowOptions) -> Result<Follow> {
        let usage = |e: topoq_proto::IdError| Error::Usage(e.to_string());
        let leader = AgentId::new(leader).map_err(usage)?;
        let follower = AgentId::new(follower).map_err(usage)?;
        let widths = match &o.width {
            Width::Uniform(w) => std::slice::from_ref(w),
            Width::PerAxis(w) => w.as_slice(),
        };
        let bad_width = widths.is_empty() || widths.iter().any(|w| !w.is_finite() || *w <= 0.0);
        if !o.gain.is_finite() || bad_width || o.ttl_steps == 0 {
            return Err(Error::Usage(format!(
                "follow needs a finite gain, a width > 0 and ttl_steps >= 1, got {o:?}"
            )));
        }
        let sub = self
            .session
            .declare_subscriber(keyexpr::action(&self.id, &leader))
            .await
            .map_err(zerr)?;
        let key = keyexpr::suggest(&self.id, &SuggestTarget::Agent(follower));
        let session = self.session.clone();
        let relayed = Arc::new(AtomicU64::new(0));
        let skipped = Arc::new(AtomicU64::new(0));
        let (count, skips) = (relayed.clone(), skipped.clone());
        let source = format!("follow:{leader}");
        let task = tokio::spawn(async move {
            while let Ok(sample) = sub.recv_async().await {
                let Ok(ev) = serde_json::from_slice::<ActionEvent>(&sample.payload().to_bytes())
                else {
                    continue;
                };
                let Some(center) = ev.action else { continue };
                let s = Suggestion {
                    v: Version,
                    source: source.clone(),
                    center,
                    width: o.width.clone(),
                    gain: o.gain,
                    ttl_steps: o.ttl_steps,
                };
                if crate::check_suggestion(&s).is_err() {
                    skips.fetch_add(1, Ordering::AcqRel);
                    continue;
                }
                let Ok(body) = codec::encode(&s) else {
                    continue;
                };
                if crate::put_suggestion(&session, key.clone(), body)
                    .await
                    .is_ok()
                {
                    count.fetch_add(1, Ordering::AcqRel);
                }
            }
        });
        Ok(Follow {
            task,
            relayed,
            skipped,
        })
    }
}
