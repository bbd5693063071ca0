//! The agent's episode bookkeeping when a step goes wrong, against a
//! daemon that misbehaves on purpose: a zenoh queryable of the test's own
//! on a real loopback session (the real daemon cannot be made to drop a
//! reply, or to answer for another seq). A step after an unanswered one
//! must get its own seq, not the old request's cached reply; a reply for
//! another request is refused; `stale_seq` ends the episode here too.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use topoq_client::{Agent, Client, Done, Error, ErrorCode};
use topoq_proto::{codec, ErrorReply, ProtoError, StepReply, StepRequest};

#[path = "../../tests/tests/common/support.rs"]
mod support;
use support::{free_endpoint, listening_peer, t};

/// What the fake does with a step whose first sensor is this value.
const DROP_UNTIL_ALLOWED: f64 = 0.5;
const WRONG_SEQ: f64 = 0.3;
const STALE: f64 = 0.4;
/// The first such step is held unanswered (its query kept open) and
/// `held` notified; later ones are answered.
const HOLD_ONCE: f64 = 0.6;
/// Refused as `bad_dimension`.
const REFUSE: f64 = 0.9;
/// Answered `unknown_brain` until `allow` is set, as by a daemon that
/// does not serve the brain while the one that does stays silent.
const UNKNOWN_UNTIL_ALLOWED: f64 = 0.2;

struct Fake {
    _session: zenoh::Session,
    serve: tokio::task::JoinHandle<()>,
    /// Every step asked, as its bytes, in order.
    asked: Arc<Mutex<Vec<Vec<u8>>>>,
    /// Until set, steps with sensor DROP_UNTIL_ALLOWED go unanswered.
    allow: Arc<AtomicBool>,
    /// Notified when the HOLD_ONCE step is held.
    held: Arc<tokio::sync::Notify>,
}

async fn fake(ep: &str) -> Fake {
    let s = listening_peer(ep).await;
    let q = t(s.declare_queryable("topoq/v1/fake/step/*").complete(true))
        .await
        .unwrap();
    let asked = Arc::new(Mutex::new(Vec::new()));
    let allow = Arc::new(AtomicBool::new(false));
    let held = Arc::new(tokio::sync::Notify::new());
    let (log, allowed, holding) = (asked.clone(), allow.clone(), held.clone());
    let serve = tokio::spawn(async move {
        let mut kept = Vec::new();
        while let Ok(q) = q.recv_async().await {
            let bytes = q.payload().unwrap().to_bytes().into_owned();
            log.lock().unwrap().push(bytes.clone());
            let req: StepRequest = codec::decode(&bytes, 1 << 16).unwrap();
            let first = req.sensors[0];
            if first == DROP_UNTIL_ALLOWED && !allowed.load(Ordering::SeqCst) {
                continue; // dropped: the query ends unanswered
            }
            if first == HOLD_ONCE && kept.is_empty() {
                kept.push(q);
                holding.notify_one();
                continue;
            }
            let key = q.key_expr().clone();
            if first == UNKNOWN_UNTIL_ALLOWED && !allowed.load(Ordering::SeqCst) {
                let e = ProtoError::new(ErrorCode::UnknownBrain, "not served here");
                let body = serde_json::to_vec(&ErrorReply::from(e)).unwrap();
                q.reply_err(body).await.unwrap();
                continue;
            }
            if first == REFUSE {
                let e = ProtoError::new(ErrorCode::BadDimension, "refused on purpose");
                let body = serde_json::to_vec(&ErrorReply::from(e)).unwrap();
                q.reply_err(body).await.unwrap();
                continue;
            }
            if first == STALE {
                let e = ProtoError::new(ErrorCode::StaleSeq, "no such episode here");
                let body = serde_json::to_vec(&ErrorReply::from(e)).unwrap();
                q.reply_err(body).await.unwrap();
                continue;
            }
            let seq = if first == WRONG_SEQ {
                req.seq + 100
            } else {
                req.seq
            };
            let reply = StepReply {
                v: topoq_proto::Version,
                episode: req.episode,
                seq,
                action: req.done.is_none().then(|| vec![first]),
                cell: req.done.is_none().then(|| vec![0]),
                q: 0.0,
                explored: false,
                settled: true,
                iterations: 1,
                learner_steps: 0,
                suggested: false,
            };
            q.reply(key, codec::encode(&reply).unwrap()).await.unwrap();
        }
    });
    Fake {
        _session: s,
        serve,
        asked,
        allow,
        held,
    }
}

/// An agent of brain `fake` whose steps are sent once and wait 3 s, with
/// an episode started (asked again until the fake's queryable is routed).
/// The tests that expect a timeout wait all of it; an answered step must
/// come back within it, with room for a loaded 2-core machine running this
/// file's tests at once.
async fn started(ep: &str) -> (Client, Agent) {
    let c = t(Client::connect(ep))
        .await
        .unwrap()
        .with_timeout(Duration::from_secs(3));
    let mut agent = t(c.brain("fake").unwrap().agent("robot")).await.unwrap();
    agent.set_attempts(1);
    t(async { while agent.step(&[0.0], None).await.is_err() {} }).await;
    (c, agent)
}

/// The client resends a dropped request until its timeout (a query that
/// ends at once allows that), and the last resend may still be on its way
/// when the call returns. A probe on the same session arrives after all of
/// them: once the fake has it, nothing more of the old request comes.
async fn settle(c: &Client, f: &Fake) {
    let probe = codec::encode(&StepRequest::start(999, vec![0.0])).unwrap();
    let replies = t(c.session().get("topoq/v1/fake/step/probe").payload(probe))
        .await
        .unwrap();
    while t(replies.recv_async()).await.is_ok() {}
    assert_eq!(decoded(&f.last_asked()).episode, 999);
}

fn decoded(bytes: &[u8]) -> StepRequest {
    codec::decode(bytes, 1 << 16).unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_step_after_an_unanswered_one_gets_its_own_seq() {
    let ep = free_endpoint();
    let f = fake(&ep).await;
    let (c, mut agent) = started(&ep).await;
    let (episode, seq) = agent.position().unwrap();
    assert_eq!(seq, 0);

    let err = t(agent.step(&[DROP_UNTIL_ALLOWED], Some(0.1)))
        .await
        .expect_err("the fake drops it");
    assert!(matches!(err, Error::Timeout { .. }), "{err}");
    assert_eq!(agent.position(), Some((episode, 0)));
    let dropped = f.last_asked();
    settle(&c, &f).await;

    // The daemon may have learned from seq 1: it is sent again, byte for
    // byte, and this step goes out as seq 2 with its own sensors.
    f.allow.store(true, Ordering::SeqCst);
    next_step_resends_first(&mut agent, &f, &dropped, episode).await;

    // An end that went unanswered is resolved the same way, and then the
    // episode is over.
    f.allow.store(false, Ordering::SeqCst);
    let err = t(agent.end(&[DROP_UNTIL_ALLOWED], 1.0, Done::Terminated))
        .await
        .expect_err("the fake drops it");
    assert!(matches!(err, Error::Timeout { .. }), "{err}");
    f.allow.store(true, Ordering::SeqCst);
    let err = t(agent.step(&[0.8], Some(0.0)))
        .await
        .expect_err("the end went through on resending: no episode");
    assert!(matches!(err, Error::Usage(_)), "{err}");
    let last = decoded(&f.last_asked());
    assert_eq!((last.seq, last.done), (3, Some(Done::Terminated)));
    assert_eq!(agent.position(), None);

    f.serve.abort();
    t(c.close()).await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_reply_for_another_request_is_refused() {
    let ep = free_endpoint();
    let f = fake(&ep).await;
    let (c, mut agent) = started(&ep).await;
    let (episode, _) = agent.position().unwrap();
    let err = t(agent.step(&[WRONG_SEQ], Some(0.1)))
        .await
        .expect_err("the reply says seq 101");
    assert!(matches!(err, Error::Decode(_)), "{err}");
    assert!(err.to_string().contains("seq 101"), "{err}");
    assert_eq!(agent.position(), Some((episode, 0)));
    f.serve.abort();
    t(c.close()).await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stale_seq_ends_the_episode_on_this_side_too() {
    let ep = free_endpoint();
    let f = fake(&ep).await;
    let (c, mut agent) = started(&ep).await;
    let err = t(agent.step(&[STALE], Some(0.1)))
        .await
        .expect_err("the fake says stale_seq");
    assert_eq!(err.code(), Some(ErrorCode::StaleSeq), "{err}");
    assert_eq!(agent.position(), None);
    let err = t(agent.step(&[0.0], Some(0.1)))
        .await
        .expect_err("no episode in progress");
    assert!(matches!(err, Error::Usage(_)), "{err}");
    // A new episode starts as usual.
    let r = t(agent.step(&[0.0], None)).await.unwrap();
    assert_eq!(r.seq, 0);
    f.serve.abort();
    t(c.close()).await.unwrap();
}

impl Fake {
    /// How many requests the fake has been asked.
    fn asked_len(&self) -> usize {
        self.asked.lock().unwrap().len()
    }

    /// The bytes of the latest request.
    fn last_asked(&self) -> Vec<u8> {
        self.asked.lock().unwrap().last().unwrap().clone()
    }

    /// The requests asked from `from` on, as their bytes.
    fn asked_since(&self, from: usize) -> Vec<Vec<u8>> {
        self.asked.lock().unwrap()[from..].to_vec()
    }
}

/// The step after an unanswered request `old` of `episode` (seq 1): it
/// sends `old` again, byte for byte, then its own request as seq 2 with
/// its own sensors and reward, and its reply is that one's.
async fn next_step_resends_first(agent: &mut Agent, f: &Fake, old: &[u8], episode: u64) {
    let before = f.asked_len();
    let r = t(agent.step(&[0.7], Some(0.2))).await.unwrap();
    assert_eq!((r.episode, r.seq, r.action), (episode, 2, Some(vec![0.7])));
    assert_eq!(agent.position(), Some((episode, 2)));
    let asked = f.asked_since(before);
    assert_eq!(asked.len(), 2, "the old request, then the new one");
    assert_eq!(asked[0], old);
    let new = decoded(&asked[1]);
    assert_eq!(
        (new.seq, new.sensors, new.reward),
        (2, vec![0.7], Some(0.2))
    );
}

/// A caller that gives up on a step while the daemon has it (a control
/// loop's deadline, here a select on the fake's word that it holds the
/// request) drops the step's future: the next step resends that request
/// byte for byte and then goes out with the next seq. Before, the dropped
/// future took its record with it, and the next step reused the seq with
/// other sensors, which the daemon answers from its cache: the robot
/// would run an action for the old sensors, and the new reward is lost.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_step_whose_future_is_dropped_is_resent_as_it_was() {
    let ep = free_endpoint();
    let f = fake(&ep).await;
    let (c, mut agent) = started(&ep).await;
    let (episode, _) = agent.position().unwrap();
    tokio::select! {
        r = agent.step(&[HOLD_ONCE], Some(0.1)) => panic!("the fake holds it: {r:?}"),
        _ = t(f.held.notified()) => {}
    }
    let held = f.last_asked();
    assert_eq!(decoded(&held).seq, 1);
    next_step_resends_first(&mut agent, &f, &held, episode).await;
    f.serve.abort();
    t(c.close()).await.unwrap();
}

/// An end that went unanswered carries the episode's last reward: calling
/// `end` again resends it and returns its reply (it used to answer "no
/// episode in progress" after the resend went through), and a new episode
/// sends it before its start (it used to be dropped unsent).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unanswered_end_is_resent_by_end_and_before_a_new_episode() {
    let ep = free_endpoint();
    let f = fake(&ep).await;
    let (c, mut agent) = started(&ep).await;
    for retry_by_end in [true, false] {
        let (episode, seq) = agent.position().unwrap();
        let err = t(agent.end(&[DROP_UNTIL_ALLOWED], 1.0, Done::Terminated))
            .await
            .expect_err("the fake drops it");
        assert!(matches!(err, Error::Timeout { .. }), "{err}");
        let dropped = f.last_asked();
        settle(&c, &f).await;
        f.allow.store(true, Ordering::SeqCst);
        let before = f.asked_len();
        let asked = if retry_by_end {
            let r = t(agent.end(&[0.2], 0.0, Done::Truncated)).await.unwrap();
            assert_eq!((r.episode, r.seq, r.action), (episode, seq + 1, None));
            assert_eq!(agent.position(), None);
            let asked = f.asked_since(before);
            assert_eq!(asked.len(), 1, "only the old end");
            // A new episode for the second round.
            t(agent.step(&[0.0], None)).await.unwrap();
            asked
        } else {
            let r = t(agent.step(&[0.0], None)).await.unwrap();
            assert_eq!(r.seq, 0);
            assert_ne!(r.episode, episode);
            let asked = f.asked_since(before);
            assert_eq!(asked.len(), 2, "the old end, then the start");
            assert_eq!(decoded(&asked[1]).seq, 0);
            asked
        };
        assert_eq!(asked[0], dropped, "retry by end: {retry_by_end}");
        f.allow.store(false, Ordering::SeqCst);
    }
    f.serve.abort();
    t(c.close()).await.unwrap();
}

/// A step that got only `unknown_brain` by its deadline may still have
/// reached the daemon that serves the brain (slow, or the last re-ask
/// came late): like a timeout, it is resent before the next step, which
/// then gets its own seq.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_step_answered_only_unknown_brain_is_resent_first() {
    let ep = free_endpoint();
    let f = fake(&ep).await;
    let (c, mut agent) = started(&ep).await;
    let (episode, _) = agent.position().unwrap();
    let err = t(agent.step(&[UNKNOWN_UNTIL_ALLOWED], Some(0.1)))
        .await
        .expect_err("only unknown_brain");
    assert_eq!(err.code(), Some(ErrorCode::UnknownBrain), "{err}");
    let unanswered = f.last_asked();
    settle(&c, &f).await;
    f.allow.store(true, Ordering::SeqCst);
    next_step_resends_first(&mut agent, &f, &unanswered, episode).await;
    f.serve.abort();
    t(c.close()).await.unwrap();
}

/// Closing an agent whose end went unanswered sends that end once more:
/// it is the episode's last reward.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn close_sends_an_unanswered_end() {
    let ep = free_endpoint();
    let f = fake(&ep).await;
    let (c, mut agent) = started(&ep).await;
    let err = t(agent.end(&[DROP_UNTIL_ALLOWED], 1.0, Done::Terminated))
        .await
        .expect_err("the fake drops it");
    assert!(matches!(err, Error::Timeout { .. }), "{err}");
    let dropped = f.last_asked();
    settle(&c, &f).await;
    f.allow.store(true, Ordering::SeqCst);
    let before = f.asked_len();
    t(agent.close()).await.unwrap();
    assert_eq!(f.asked_since(before), vec![dropped]);
    f.serve.abort();
    t(c.close()).await.unwrap();
}

/// A start the daemon refuses still abandons the old episode here: a
/// following `step(.., Some(r))` is a usage error, not a silent
/// continuation of the episode the caller meant to leave.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_refused_start_leaves_no_episode_to_continue() {
    let ep = free_endpoint();
    let f = fake(&ep).await;
    let (c, mut agent) = started(&ep).await;
    let err = t(agent.step(&[REFUSE], None)).await.expect_err("refused");
    assert_eq!(err.code(), Some(ErrorCode::BadDimension), "{err}");
    assert_eq!(agent.position(), None);
    let before = f.asked_len();
    let err = t(agent.step(&[0.0], Some(0.1)))
        .await
        .expect_err("no episode in progress");
    assert!(matches!(err, Error::Usage(_)), "{err}");
    assert_eq!(f.asked_len(), before, "nothing was sent");
    f.serve.abort();
    t(c.close()).await.unwrap();
}

/// Outside a Tokio runtime, connecting says what is needed instead of
/// working until the first re-ask, which would panic for want of Tokio's
/// timer.
#[test]
fn connecting_outside_a_tokio_runtime_is_a_usage_error() {
    use std::future::Future;
    use std::task::{Context, Poll, Waker};
    let mut connect = std::pin::pin!(Client::connect("tcp/127.0.0.1:9"));
    let mut cx = Context::from_waker(Waker::noop());
    match connect.as_mut().poll(&mut cx) {
        Poll::Ready(Err(Error::Usage(m))) => assert!(m.contains("Tokio runtime"), "{m}"),
        Poll::Ready(Err(e)) => panic!("another error: {e}"),
        Poll::Ready(Ok(_)) => panic!("connected outside a runtime"),
        Poll::Pending => panic!("pending outside a runtime"),
    }
}

/// `Duration::MAX` reads as "wait for ever": it is taken as a day, and a
/// step with it is answered instead of panicking on the deadline.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unbounded_timeout_is_taken_as_a_day() {
    let ep = free_endpoint();
    let f = fake(&ep).await;
    let (c, _) = started(&ep).await;
    let c = c.with_timeout(Duration::MAX);
    let mut agent = t(c.brain("fake").unwrap().agent("patient")).await.unwrap();
    let reply = t(agent.step(&[0.0], None)).await.unwrap();
    assert_eq!(reply.seq, 0);
    f.serve.abort();
    t(c.close()).await.unwrap();
}
