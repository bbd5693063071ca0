//! The step protocol of SPEC.md section 5 for one agent of one brain.
//!
//! An [`AgentSession`] remembers the agent's current episode, the last seq
//! answered and that answer, so a retry (same episode and seq) gets the
//! identical reply and learns nothing. [`step`] is pure: no I/O, no clock.
//! It checks everything that can be checked before it touches the learner,
//! and the learner checks its own inputs before changing anything, so a
//! refused request leaves learner and session exactly as they were.

use topoq_proto::{Done, ErrorCode, ProtoError, StepReply, StepRequest, Version};

use crate::learn::error::StepError;
use crate::learn::learner::{check_step, AgentState, AnyLearner, Learner, Mode as LearnMode};
use crate::learn::qlearn::End;

/// What the daemon keeps per agent between requests.
#[derive(Debug, Default)]
pub struct AgentSession {
    /// The episode in progress (or the last one), and its last answered seq.
    pub episode: u64,
    pub last_seq: u64,
    /// The episode received its `done` request.
    pub ended: bool,
    /// The reply to the last answered request, for safe retries.
    pub last_reply: Option<StepReply>,
    /// Pending transition and suggestions, owned by the learner core.
    pub agent: AgentState,
    /// The reply to the latest request that made a decision (an episode's
    /// `done` makes none), for the dashboard's view of that decision.
    pub last_decision: Option<StepReply>,
}

/// The result of an accepted request.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub reply: StepReply,
    /// `false` when this was a retry answered from the cache.
    pub fresh: bool,
    /// This request ended an episode (never true for a retry).
    pub ended: Option<Done>,
}

/// Maps a learner refusal to its wire code.
pub fn step_error(e: StepError) -> ProtoError {
    let code = match e {
        StepError::BadDimension { .. } | StepError::BadSuggestionDimension { .. } => {
            ErrorCode::BadDimension
        }
        StepError::NonFinite { .. } => ErrorCode::NonFinite,
        StepError::BadSuggestion(_) => ErrorCode::Malformed,
        // The daemon's agent states come only from its own learner (never
        // from a file or a client), so a broken one is our bug, not the
        // request's.
        StepError::BadAgentState(_) => ErrorCode::Internal,
    };
    ProtoError::new(code, e.to_string())
}

fn stale(msg: String) -> ProtoError {
    ProtoError::new(ErrorCode::StaleSeq, msg)
}

/// What a request's own fields must be at its seq, whatever the session:
/// seq 0 starts an episode (no reward, no ending), a later seq carries
/// the reward of the previous action.
fn check_fields_at_seq(req: &StepRequest) -> Result<(), ProtoError> {
    if req.seq == 0 {
        if req.reward.is_some() {
            return Err(ProtoError::malformed(
                "seq 0 starts an episode: its reward must be null",
            ));
        }
        if req.done.is_some() {
            return Err(ProtoError::malformed(
                "an episode cannot end at seq 0: no action was taken yet",
            ));
        }
    } else if req.reward.is_none() {
        return Err(ProtoError::malformed(
            "seq > 0 must carry the reward of the previous action",
        ));
    }
    Ok(())
}

/// Whether a request's values fit the brain, whatever the session: the
/// schema's rules and the learner's own bounds. A brain checks this before
/// its agent limit, so a bad request is told what is wrong with it.
pub fn check_input(learner: &AnyLearner, req: &StepRequest) -> Result<(), ProtoError> {
    let dim = learner.config().sensor_dim;
    req.validate(dim)?;
    check_step(&req.sensors, req.reward, dim).map_err(step_error)
}

/// Answers one request. `session` is `None` for an agent the brain has not
/// seen; the caller inserts the returned session only on success (so a bad
/// first request creates nothing).
pub fn step(
    learner: &mut AnyLearner,
    session: &mut AgentSession,
    is_new: bool,
    req: &StepRequest,
) -> Result<Outcome, ProtoError> {
    // Before the cache: a retry carrying input that a fresh request could
    // not is refused like one.
    check_input(learner, req)?;
    // Retry of the last answered request: same reply, nothing learned.
    if !is_new && req.episode == session.episode && req.seq == session.last_seq {
        if let Some(r) = &session.last_reply {
            check_fields_at_seq(req)?;
            return Ok(Outcome {
                reply: r.clone(),
                fresh: false,
                ended: None,
            });
        }
    }
    let new_episode = is_new || req.episode != session.episode;
    if new_episode {
        if req.seq != 0 {
            return Err(stale(format!(
                "episode {} is new here: it must start at seq 0, got {}",
                req.episode, req.seq
            )));
        }
    } else {
        if session.ended {
            return Err(stale(format!(
                "episode {} already ended at seq {}",
                session.episode, session.last_seq
            )));
        }
        if req.seq != session.last_seq + 1 {
            return Err(stale(format!(
                "seq {} in episode {}: expected {} (or {} to retry)",
                req.seq,
                req.episode,
                session.last_seq + 1,
                session.last_seq
            )));
        }
    }
    check_fields_at_seq(req)?;
    let mode = match req.mode {
        topoq_proto::Mode::Learn => LearnMode::Learn,
        topoq_proto::Mode::Greedy => LearnMode::Greedy,
    };
    let reply = match req.done {
        Some(done) => {
            let end = match done {
                Done::Terminated => End::Terminated,
                Done::Truncated => End::Truncated,
            };
            let reward = req.reward.unwrap_or_default();
            learner
                .end(&mut session.agent, &req.sensors, reward, end)
                .map_err(step_error)?;
            StepReply {
                v: Version,
                episode: req.episode,
                seq: req.seq,
                action: None,
                cell: None,
                q: 0.0,
                explored: false,
                settled: true,
                iterations: 0,
                learner_steps: learner.counters().learner_steps,
                suggested: false,
            }
        }
        None => {
            let d = learner
                .step(&mut session.agent, &req.sensors, req.reward, mode)
                .map_err(step_error)?;
            StepReply {
                v: Version,
                episode: req.episode,
                seq: req.seq,
                action: Some(d.action),
                cell: Some(d.cell),
                q: d.q,
                explored: d.explored,
                settled: d.settled,
                iterations: d.iterations,
                learner_steps: learner.counters().learner_steps,
                suggested: d.suggested,
            }
        }
    };
    if reply.action.is_some() {
        session.last_decision = Some(reply.clone());
    }
    session.episode = req.episode;
    session.last_seq = req.seq;
    session.ended = req.done.is_some();
    session.last_reply = Some(reply.clone());
    Ok(Outcome {
        reply,
        fresh: true,
        ended: req.done,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::config::LearnerConfig;

    fn learner() -> AnyLearner {
        AnyLearner::new(LearnerConfig::default()).unwrap()
    }

    fn s(x: f64) -> Vec<f64> {
        vec![x; 8]
    }

    #[test]
    fn episode_retry_and_end() {
        let mut l = learner();
        let mut sess = AgentSession::default();
        let a = step(&mut l, &mut sess, true, &StepRequest::start(7, s(0.1))).unwrap();
        assert!(a.fresh && a.reply.action.is_some());
        let b = step(
            &mut l,
            &mut sess,
            false,
            &StepRequest::next(7, 1, s(0.2), 1.0),
        )
        .unwrap();
        let steps = l.counters().learner_steps;
        assert_eq!(b.reply.learner_steps, steps);
        let again = step(
            &mut l,
            &mut sess,
            false,
            &StepRequest::next(7, 1, s(0.2), 1.0),
        )
        .unwrap();
        assert!(!again.fresh);
        assert_eq!(again.reply, b.reply);
        assert_eq!(l.counters().learner_steps, steps);
        let mut end = StepRequest::next(7, 2, s(0.3), 5.0);
        end.done = Some(Done::Terminated);
        let e = step(&mut l, &mut sess, false, &end).unwrap();
        assert_eq!(e.ended, Some(Done::Terminated));
        assert!(e.reply.action.is_none() && e.reply.cell.is_none());
        assert_eq!(l.counters().episodes, 1);
        // After the end only a new episode (or the retry) is accepted.
        let err = step(
            &mut l,
            &mut sess,
            false,
            &StepRequest::next(7, 3, s(0.3), 0.0),
        );
        assert_eq!(err.unwrap_err().code, ErrorCode::StaleSeq);
        assert!(!step(&mut l, &mut sess, false, &end).unwrap().fresh);
        step(&mut l, &mut sess, false, &StepRequest::start(8, s(0.3))).unwrap();
    }

    /// A retry is answered from the cache only if a fresh request with the
    /// same fields would have been accepted.
    #[test]
    fn a_retry_with_bad_input_is_refused_not_answered() {
        let mut l = learner();
        let mut sess = AgentSession::default();
        step(&mut l, &mut sess, true, &StepRequest::start(3, s(0.1))).unwrap();
        let ok = StepRequest::next(3, 1, s(0.2), 0.1);
        step(&mut l, &mut sess, false, &ok).unwrap();
        let steps = l.counters().learner_steps;
        let mut big = ok.clone();
        big.sensors[0] = 2e9;
        let mut big_reward = ok.clone();
        big_reward.reward = Some(-1e308);
        let mut no_reward = ok.clone();
        no_reward.reward = None;
        for (bad, code, says) in [
            (
                big,
                ErrorCode::NonFinite,
                "sensor 0 is 2e9: sensor values must be finite",
            ),
            (
                big_reward,
                ErrorCode::NonFinite,
                "the reward is -1e308: it must be finite",
            ),
            (no_reward, ErrorCode::Malformed, "reward"),
        ] {
            let e = step(&mut l, &mut sess, false, &bad).unwrap_err();
            assert_eq!(e.code, code, "{bad:?}: {}", e.message);
            assert!(e.message.contains(says), "{}", e.message);
        }
        let mut retry_zero = StepRequest::start(4, s(0.1));
        let mut s4 = AgentSession::default();
        step(&mut l, &mut s4, true, &retry_zero).unwrap();
        retry_zero.reward = Some(0.5);
        let e = step(&mut l, &mut s4, false, &retry_zero).unwrap_err();
        assert_eq!(e.code, ErrorCode::Malformed, "{}", e.message);
        // The good retry is still answered, and nothing was learned.
        assert!(!step(&mut l, &mut sess, false, &ok).unwrap().fresh);
        assert_eq!(l.counters().learner_steps, steps);
    }

    #[test]
    fn bad_requests_are_refused() {
        let mut l = learner();
        let mut sess = AgentSession::default();
        step(&mut l, &mut sess, true, &StepRequest::start(1, s(0.1))).unwrap();
        step(
            &mut l,
            &mut sess,
            false,
            &StepRequest::next(1, 1, s(0.1), 0.0),
        )
        .unwrap();
        let code = |l: &mut AnyLearner, sess: &mut AgentSession, r: StepRequest| {
            step(l, sess, false, &r).unwrap_err().code
        };
        use ErrorCode::*;
        assert_eq!(
            code(&mut l, &mut sess, StepRequest::next(1, 0, s(0.1), 0.0)),
            StaleSeq
        );
        assert_eq!(
            code(&mut l, &mut sess, StepRequest::next(1, 3, s(0.1), 0.0)),
            StaleSeq
        );
        assert_eq!(
            code(
                &mut l,
                &mut sess,
                StepRequest::next(1, 2, vec![0.0; 3], 0.0)
            ),
            BadDimension
        );
        assert_eq!(
            code(&mut l, &mut sess, StepRequest::next(1, 2, s(f64::NAN), 0.0)),
            NonFinite
        );
        assert_eq!(
            code(&mut l, &mut sess, StepRequest::next(1, 2, s(1e12), 0.0)),
            NonFinite
        );
        assert_eq!(
            code(&mut l, &mut sess, StepRequest::next(2, 1, s(0.1), 0.0)),
            StaleSeq
        );
        let mut r = StepRequest::start(2, s(0.1));
        r.reward = Some(1.0);
        assert_eq!(code(&mut l, &mut sess, r), Malformed);
        let mut r = StepRequest::next(1, 2, s(0.1), 0.0);
        r.reward = None;
        assert_eq!(code(&mut l, &mut sess, r), Malformed);
        assert_eq!((sess.episode, sess.last_seq), (1, 1));
        step(
            &mut l,
            &mut sess,
            false,
            &StepRequest::next(1, 2, s(0.1), 0.0),
        )
        .unwrap();
    }
}
