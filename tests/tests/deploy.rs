//! Brains spread over processes on one zenoh network, on loopback with
//! multicast scouting off: two daemons in peer mode, each serving its own
//! brain, reached by a client that knows only one of them; a third that
//! claims a brain already served is refused; and the routed deployment,
//! a daemon in router mode with two daemons and a robot in client mode.

mod common;

use std::time::{Duration, Instant};

use common::{free_port, t, HANG};
use topoq_client::{Brain, Client};
use topoq_proto::BrainId;
use topoq_server::daemon::{self, BrainSpec, Daemon, Options, ZenohMode};

fn spec(name: &str) -> BrainSpec {
    BrainSpec {
        name: BrainId::new(name).unwrap(),
        config: None,
    }
}

fn ep() -> String {
    format!("tcp/127.0.0.1:{}", free_port())
}

async fn start(
    listen: Option<String>,
    connect: Option<&str>,
    brains: &[&str],
    mode: ZenohMode,
) -> anyhow::Result<Daemon> {
    t(daemon::start(Options {
        listen: listen.into_iter().collect(),
        connect: connect.into_iter().map(str::to_owned).collect(),
        brains: brains.iter().map(|b| spec(b)).collect(),
        mode: Some(mode),
        ..Options::default()
    }))
    .await
}

/// The brain's info once routes are known (gossip or the router needs a
/// moment after a session opens).
async fn reach(b: &Brain) -> topoq_client::Info {
    let deadline = Instant::now() + HANG;
    loop {
        match b.info().await {
            Ok(i) => return i,
            Err(e) if Instant::now() < deadline => {
                let _ = e;
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
            Err(e) => panic!("brain {} never answered: {e}", b.id()),
        }
    }
}

/// One learning episode of three steps on `b`.
async fn episode(b: &Brain, agent: &str) {
    let mut a = t(b.agent(agent)).await.unwrap();
    t(a.step(&[0.5; 8], None)).await.unwrap();
    t(a.step(&[0.4; 8], Some(0.0))).await.unwrap();
    t(a.end(&[0.3; 8], 1.0, topoq_client::Done::Terminated))
        .await
        .unwrap();
    t(a.close()).await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn two_peer_daemons_serve_their_brains_and_a_brain_has_one_owner() {
    let (ea, eb) = (ep(), ep());
    let a = start(Some(ea.clone()), None, &["alpha", "gamma"], ZenohMode::Peer)
        .await
        .unwrap();
    let b = start(Some(eb.clone()), Some(&ea), &["beta"], ZenohMode::Peer)
        .await
        .unwrap();

    // The client knows only B's endpoint.
    let c = t(Client::connect(&eb)).await.unwrap();
    for name in ["alpha", "beta"] {
        let brain = c.brain(name).unwrap();
        assert_eq!(reach(&brain).await.brain.as_str(), name);
        episode(&brain, "robot").await;
    }
    assert_eq!(a.registry.get("alpha").unwrap().info().episodes, 1);
    assert_eq!(b.registry.get("beta").unwrap().info().episodes, 1);
    assert!(a.registry.get("beta").is_none() && b.registry.get("alpha").is_none());

    // Both learners are present (their liveliness tokens).
    let p = t(c.presence("alpha")).await.unwrap();
    assert_eq!(p.learners.len(), 2, "{p:?}");
    assert!(p.learners.iter().all(|l| l.starts_with("topoq-server-")));
    // And each says which brain it serves.
    let serving: Vec<(String, Vec<String>)> = p
        .serving
        .iter()
        .map(|l| {
            let brains = l.brains.iter().map(|b| b.to_string()).collect();
            (l.learner.to_string(), brains)
        })
        .collect();
    let mut brains: Vec<&[String]> = serving.iter().map(|(_, b)| b.as_slice()).collect();
    brains.sort();
    assert_eq!(
        brains,
        [
            vec!["alpha".to_owned(), "gamma".to_owned()],
            vec!["beta".to_owned()]
        ],
        "{p:?}"
    );
    let ids: Vec<&String> = serving.iter().map(|(l, _)| l).collect();
    assert_eq!(ids, p.learners.iter().collect::<Vec<_>>());
    // Each reply to the wildcard query is on its learner's own key.
    let replies = t(c.session().get("topoq/v1/learners/*")).await.unwrap();
    let mut keys = Vec::new();
    while let Ok(r) = t(replies.recv_async()).await {
        let s = r.result().expect("a LearnerInfo");
        let info: topoq_proto::LearnerInfo =
            serde_json::from_slice(&s.payload().to_bytes()).unwrap();
        assert_eq!(
            s.key_expr().as_str(),
            format!("topoq/v1/learners/{}", info.learner)
        );
        keys.push(info.learner.to_string());
    }
    keys.sort();
    let mut want: Vec<String> = p.learners.iter().map(|l| l.to_string()).collect();
    want.sort();
    assert_eq!(keys, want);
    // A query on one learner's own key is its alone to answer: the other
    // daemon's catch-all (which answers keys no queryable has) keeps out.
    for l in &want {
        let replies = t(c.session().get(format!("topoq/v1/learners/{l}")))
            .await
            .unwrap();
        let mut n = 0;
        while let Ok(r) = t(replies.recv_async()).await {
            r.result().expect("a LearnerInfo");
            n += 1;
        }
        assert_eq!(n, 1, "{l}");
    }
    // A step key with an extra segment under alpha: its owner says
    // malformed, the other daemon unknown_brain, and nobody is silent.
    let replies = t(c.session().get("topoq/v1/alpha/step/robot/x"))
        .await
        .unwrap();
    let mut codes = Vec::new();
    while let Ok(r) = t(replies.recv_async()).await {
        let e = r.result().expect_err("an error reply");
        let e: topoq_proto::ErrorReply = serde_json::from_slice(&e.payload().to_bytes()).unwrap();
        codes.push(e.error.code.to_string());
    }
    codes.sort();
    assert_eq!(codes, ["malformed", "unknown_brain"]);

    // A third daemon that claims alpha is refused, and alpha is untouched.
    let err = start(Some(ep()), Some(&ea), &["alpha"], ZenohMode::Peer)
        .await
        .err()
        .expect("a second owner of alpha is refused");
    let msg = format!("{err:#}");
    assert!(
        msg.contains("brain alpha is already served") && msg.contains("one owner"),
        "{msg}"
    );
    assert_eq!(
        t(c.brain("alpha").unwrap().info()).await.unwrap().episodes,
        1
    );
    // So is one that claims the owner's second brain (its answer to the
    // probe is not consolidated away behind alpha's).
    let err = start(Some(ep()), Some(&ea), &["gamma"], ZenohMode::Peer)
        .await
        .err()
        .expect("a second owner of gamma is refused");
    assert!(
        format!("{err:#}").contains("brain gamma is already served"),
        "{err:#}"
    );

    t(c.close()).await.unwrap();
    t(b.shutdown()).await.unwrap();
    t(a.shutdown()).await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_router_joins_daemons_and_robots_in_client_mode() {
    // The router is a daemon in router mode (the README's "a daemon that
    // also routes"; zenohd plays the same part): it serves its own brain
    // and routes for the daemons and the robot, which all run as clients.
    let er = ep();
    let router = start(Some(er.clone()), None, &["hub"], ZenohMode::Router)
        .await
        .unwrap();

    let one = start(None, Some(&er), &["left"], ZenohMode::Client)
        .await
        .unwrap();
    let two = start(None, Some(&er), &["right"], ZenohMode::Client)
        .await
        .unwrap();

    let mut cc = zenoh::Config::default();
    cc.insert_json5("mode", "\"client\"").unwrap();
    cc.insert_json5("connect/endpoints", &serde_json::to_string(&[&er]).unwrap())
        .unwrap();
    cc.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    let c = t(Client::with_config(cc)).await.unwrap();
    for name in ["left", "right", "hub"] {
        let brain = c.brain(name).unwrap();
        assert_eq!(reach(&brain).await.brain.as_str(), name);
        episode(&brain, "robot").await;
    }
    assert_eq!(one.registry.get("left").unwrap().info().episodes, 1);
    assert_eq!(two.registry.get("right").unwrap().info().episodes, 1);
    assert_eq!(router.registry.get("hub").unwrap().info().episodes, 1);
    assert_eq!(t(c.presence("left")).await.unwrap().learners.len(), 3);

    let err = start(None, Some(&er), &["right"], ZenohMode::Client)
        .await
        .err()
        .expect("a second owner of right is refused through the router");
    assert!(format!("{err:#}").contains("brain right is already served"));

    t(c.close()).await.unwrap();
    t(two.shutdown()).await.unwrap();
    t(one.shutdown()).await.unwrap();
    t(router.shutdown()).await.unwrap();
}
