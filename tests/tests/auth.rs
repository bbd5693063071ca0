//! The example security configurations shipped in server/config/:
//! user/password (a robot with the wrong password is refused, one with the
//! right password is served) and TLS (a robot that trusts the example CA is
//! served; one that does not, or speaks plain TCP, is not).

mod common;

use common::{example_config, free_port, t, HANG};
use topoq_client::Client;
use topoq_server::daemon::{self, Options};

fn robot_config(ep: &str, user: Option<(&str, &str)>) -> zenoh::Config {
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", "\"client\"").unwrap();
    c.insert_json5("scouting/multicast/enabled", "false")
        .unwrap();
    c.insert_json5("connect/endpoints", &serde_json::to_string(&[ep]).unwrap())
        .unwrap();
    if let Some((u, p)) = user {
        c.insert_json5(
            "transport/auth/usrpwd/user",
            &serde_json::to_string(u).unwrap(),
        )
        .unwrap();
        c.insert_json5(
            "transport/auth/usrpwd/password",
            &serde_json::to_string(p).unwrap(),
        )
        .unwrap();
    }
    c
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn usrpwd_refuses_a_wrong_password_and_serves_the_right_one() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = example_config("usrpwd.json5", dir.path());
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let d = t(daemon::start(Options {
        listen: vec![ep.clone()],
        zenoh_config: Some(cfg),
        ..Options::default()
    }))
    .await
    .unwrap();

    let wrong = t(Client::with_config(robot_config(
        &ep,
        Some(("robot", "nope")),
    )))
    .await;
    assert!(wrong.is_err(), "a wrong password must be refused");
    let anonymous = t(Client::with_config(robot_config(&ep, None))).await;
    assert!(anonymous.is_err(), "no credentials must be refused");

    let c = t(Client::with_config(robot_config(
        &ep,
        Some(("robot", "change-me-robot")),
    )))
    .await
    .expect("the right password is accepted")
    // The query asks again until the daemon's queryables are routed to
    // the robot; HANG only bounds a hang.
    .with_timeout(HANG);
    let info = t(c.brain("default").unwrap().info()).await.unwrap();
    assert_eq!(info.brain, "default");
    t(c.close()).await.unwrap();
    t(d.shutdown()).await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn tls_serves_a_robot_that_trusts_the_ca_and_no_other() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = example_config("tls.json5", dir.path());
    let port = free_port();
    let ep = format!("tls/127.0.0.1:{port}");
    let d = t(daemon::start(Options {
        listen: vec![ep.clone()],
        zenoh_config: Some(cfg),
        ..Options::default()
    }))
    .await
    .unwrap();

    // The robot's example file, pointed at this daemon's port.
    let robot = example_config("robot-tls.json5", dir.path());
    let mut trusting = zenoh::Config::from_file(&robot).unwrap();
    trusting
        .insert_json5("connect/endpoints", &serde_json::to_string(&[&ep]).unwrap())
        .unwrap();

    // Without the CA the daemon's certificate is not trusted.
    let untrusting = robot_config(&ep, None);
    assert!(
        t(Client::with_config(untrusting)).await.is_err(),
        "a robot that does not trust the CA must not connect"
    );
    let plain = robot_config(&format!("tcp/127.0.0.1:{port}"), None);
    let plain = t(Client::with_config(plain)).await;
    if let Ok(c) = plain {
        // The TCP connection may open, but no zenoh session over it does.
        let info = t(c.brain("default").unwrap().info()).await;
        assert!(info.is_err(), "plain TCP must not reach the brain");
    }

    let c = t(Client::with_config(trusting))
        .await
        .expect("a robot that trusts the CA connects")
        .with_timeout(HANG);
    let info = t(c.brain("default").unwrap().info()).await.unwrap();
    assert_eq!(info.brain, "default");
    t(c.close()).await.unwrap();
    t(d.shutdown()).await.unwrap();
}
