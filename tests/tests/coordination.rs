//! Suggestions and coordination over real zenoh sessions on loopback
//! (the paper's section II ii): an excitatory suggestion pulls a greedy
//! (T = 0) decision to its centre, an inhibitory one pushes it off the best
//! action, an expired one no longer acts, and an agent relaying a leader's
//! ActionEvents into its own field follows (or avoids) the leader.

mod common;

use std::time::Duration;

use common::{brain_file, client, daemon, subscribed, t, Setup};
use topoq_client::coordinate::FollowOptions;
use topoq_client::{Agent, Brain, Info, Mode, StepReply, Suggestion, Version, Width};
use topoq_proto::BrainId;
use topoq_server::daemon::{BrainSpec, Daemon};
use topoq_server::learn::config::LearnerConfig;

/// Serves `default` (docking defaults, Q-maps with their initial noise)
/// and `flat` (every Q-value equal).
async fn start(dir: &std::path::Path) -> (Daemon, String) {
    let mut flat = LearnerConfig::default();
    flat.motor_map.q_noise = 0.0;
    daemon(Setup {
        brains: vec![
            BrainSpec {
                name: BrainId::default_brain(),
                config: None,
            },
            BrainSpec {
                name: BrainId::new("flat").unwrap(),
                config: Some(brain_file(dir, &flat)),
            },
        ],
        ..Setup::default()
    })
    .await
}

fn sensors(i: usize) -> Vec<f64> {
    (0..8)
        .map(|k| ((i * 7 + k * 3) % 10) as f64 / 10.0)
        .collect()
}

/// Distance in cells, per axis, between two actions.
fn cells_apart(info: &Info, a: &[f64], b: &[f64]) -> Vec<f64> {
    info.axes
        .iter()
        .zip(a.iter().zip(b))
        .map(|(ax, (x, y))| (x - y).abs() / ((ax.max - ax.min) / (ax.cells - 1) as f64))
        .collect()
}

fn within_one_cell(info: &Info, a: &[f64], b: &[f64]) -> bool {
    cells_apart(info, a, b).iter().all(|d| *d <= 1.0)
}

/// A blob `cells` cells wide on every axis.
fn suggestion(info: &Info, center: Vec<f64>, cells: f64, gain: f64, ttl: u32) -> Suggestion {
    Suggestion {
        v: Version,
        source: "test".into(),
        center,
        width: Width::PerAxis(
            info.axes
                .iter()
                .map(|a| cells * (a.max - a.min) / (a.cells - 1) as f64)
                .collect(),
        ),
        gain,
        ttl_steps: ttl,
    }
}

async fn greedy_agent(brain: &Brain, name: &str) -> Agent {
    let mut a = t(brain.agent(name)).await.unwrap();
    a.set_mode(Mode::Greedy);
    a
}

/// Publishes and waits until the daemon has applied `n` suggestions in
/// all: the step that should feel it must come after.
async fn suggest_and_wait(d: &Daemon, brain: &Brain, agent: &str, s: &Suggestion, n: u64) {
    t(brain.suggest(Some(agent), s)).await.unwrap();
    wait_applied(d, n).await;
}

/// Waits until the daemon has applied `n` suggestions in all.
async fn wait_applied(d: &Daemon, n: u64) {
    t(async {
        while d.metrics.suggestions_applied() < n {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await;
}

async fn step(a: &mut Agent, x: &[f64], first: bool) -> StepReply {
    t(a.step(x, if first { None } else { Some(0.0) }))
        .await
        .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn excitatory_inhibitory_and_expired_suggestions() {
    let dir = tempfile::tempdir().unwrap();
    let (d, ep) = start(dir.path()).await;
    let c = client(&ep).await;

    // Flat map, T = 0: the suggestion alone decides, to within one cell.
    let flat = c.brain("flat").unwrap();
    let info = t(flat.info()).await.unwrap();
    let mut r = greedy_agent(&flat, "r").await;
    step(&mut r, &sensors(0), true).await;
    let target = vec![
        info.axes[0].min + 0.8 * (info.axes[0].max - info.axes[0].min),
        info.axes[1].min + 0.3 * (info.axes[1].max - info.axes[1].min),
    ];
    suggest_and_wait(
        &d,
        &flat,
        "r",
        &suggestion(&info, target.clone(), 1.5, 2.0, 1),
        1,
    )
    .await;
    let reply = step(&mut r, &sensors(1), false).await;
    assert!(reply.suggested);
    let action = reply.action.unwrap();
    assert!(
        within_one_cell(&info, &action, &target),
        "chose {action:?} for a suggestion at {target:?}: {:?} cells apart",
        cells_apart(&info, &action, &target)
    );

    // The noisy map has a best action for these sensors; greedy decisions
    // repeat it exactly, which is what the next checks compare against.
    let brain = c.brain("default").unwrap();
    let info = t(brain.info()).await.unwrap();
    let mut g = greedy_agent(&brain, "g").await;
    let x = sensors(3);
    let best = step(&mut g, &x, true).await.action.unwrap();
    assert_eq!(step(&mut g, &x, false).await.action.unwrap(), best);

    // Inhibition on the best action: the choice moves off it.
    suggest_and_wait(
        &d,
        &brain,
        "g",
        &suggestion(&info, best.clone(), 2.0, -1.5, 1),
        2,
    )
    .await;
    let reply = step(&mut g, &x, false).await;
    assert!(reply.suggested);
    let away = reply.action.unwrap();
    assert!(
        cells_apart(&info, &away, &best).iter().any(|d| *d >= 2.0),
        "inhibited {best:?} but chose {away:?}"
    );

    // A suggestion lives for its steps: two with it, then it has expired
    // and the best action is back, exactly.
    let far: Vec<f64> = info
        .axes
        .iter()
        .zip(&best)
        .map(|(a, b)| {
            if *b > 0.5 * (a.min + a.max) {
                a.min
            } else {
                a.max
            }
        })
        .collect();
    suggest_and_wait(
        &d,
        &brain,
        "g",
        &suggestion(&info, far.clone(), 1.5, 2.5, 2),
        3,
    )
    .await;
    for _ in 0..2 {
        let reply = step(&mut g, &x, false).await;
        assert!(reply.suggested);
        let a = reply.action.unwrap();
        assert!(
            !within_one_cell(&info, &a, &best),
            "a live suggestion at {far:?} left the choice at {a:?}"
        );
    }
    let reply = step(&mut g, &x, false).await;
    assert!(!reply.suggested, "expired suggestion still acting");
    assert_eq!(reply.action.unwrap(), best);

    for a in [r, g] {
        t(a.close()).await.unwrap();
    }
    t(c.close()).await.unwrap();
    t(d.shutdown()).await.unwrap();
}

/// A teacher advises every decision, the first included, by putting its
/// suggestion just before the step, with no wait: the daemon holds a
/// suggestion for an agent that has not stepped yet, and applies a
/// suggestion and a step from one session in the order sent.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_suggestion_put_just_before_a_step_shapes_it_the_first_too() {
    let dir = tempfile::tempdir().unwrap();
    let (d, ep) = start(dir.path()).await;
    let c = client(&ep).await;
    let flat = c.brain("flat").unwrap();
    let info = t(flat.info()).await.unwrap();
    let mut r = greedy_agent(&flat, "pupil").await;
    // Targets spread over the field, a new one every step.
    let target = |i: usize| -> Vec<f64> {
        info.axes
            .iter()
            .enumerate()
            .map(|(k, a)| {
                // Inside the borders, where a blob is not clipped.
                let f = 0.15 + 0.7 * ((i * (3 + 2 * k) + k) % 10) as f64 / 9.0;
                a.min + f * (a.max - a.min)
            })
            .collect()
    };
    for i in 0..40 {
        let goal = target(i);
        t(r.suggest(&suggestion(&info, goal.clone(), 1.5, 2.0, 1)))
            .await
            .unwrap();
        let reply = step(&mut r, &sensors(i), i % 10 == 0).await;
        assert!(
            reply.suggested,
            "step {i} did not feel the suggestion put before it"
        );
        let action = reply.action.unwrap();
        assert!(
            within_one_cell(&info, &action, &goal),
            "step {i} chose {action:?} for a suggestion at {goal:?}"
        );
        if i % 10 == 9 {
            t(r.end(&sensors(i), 0.0, topoq_client::Done::Truncated))
                .await
                .unwrap();
        }
    }
    assert_eq!(d.metrics.suggestions_applied(), 40);
    assert_eq!(d.metrics.suggestions_rejected(), 0);
    t(r.close()).await.unwrap();
    t(c.close()).await.unwrap();
    t(d.shutdown()).await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_follower_ends_next_to_its_leader_and_an_avoider_away_from_it() {
    let dir = tempfile::tempdir().unwrap();
    let (d, ep) = start(dir.path()).await;
    let c = client(&ep).await;
    let brain = c.brain("default").unwrap();
    let info = t(brain.info()).await.unwrap();
    let cells = |n: f64| {
        Width::PerAxis(
            info.axes
                .iter()
                .map(|a| n * (a.max - a.min) / (a.cells - 1) as f64)
                .collect(),
        )
    };

    let mut leader = greedy_agent(&brain, "leader").await;
    let mut follower = greedy_agent(&brain, "follower").await;
    // A relay whose width has one value too many for the leader's action:
    // the daemon would refuse each of its suggestions without a reply, so
    // it sends none and says so.
    let misfit = t(brain.follow(
        "leader",
        "bystander",
        FollowOptions {
            gain: 1.0,
            width: Width::PerAxis(vec![0.1; info.axes.len() + 1]),
            ttl_steps: 1,
        },
    ))
    .await
    .unwrap();
    let follow = t(brain.follow(
        "leader",
        "follower",
        FollowOptions {
            gain: 2.0,
            width: cells(1.5),
            ttl_steps: 1,
        },
    ))
    .await
    .unwrap();
    // The relay's subscription must have reached the daemon.
    let leader_key = "topoq/v1/default/action/leader";
    subscribed(&d, leader_key, true).await;
    step(&mut follower, &sensors(19), true).await;
    let mut applied = 0;
    for i in 0..4 {
        // The leader acts on its sensors; the follower on other ones, so
        // on its own it would choose something else.
        let la = step(&mut leader, &sensors(10 + i), i == 0)
            .await
            .action
            .unwrap();
        applied += 1;
        wait_applied(&d, applied).await;
        let reply = step(&mut follower, &sensors(20 + i), false).await;
        assert!(reply.suggested);
        let fa = reply.action.unwrap();
        assert!(
            within_one_cell(&info, &fa, &la),
            "leader {la:?}, follower {fa:?}: {:?} cells apart",
            cells_apart(&info, &fa, &la)
        );
    }
    assert_eq!(follow.relayed(), 4);
    follow.stop();
    t(async {
        while misfit.skipped() < 4 {
            tokio::time::sleep(std::time::Duration::from_millis(20)).await;
        }
    })
    .await;
    assert_eq!((misfit.relayed(), misfit.skipped()), (0, 4));
    misfit.stop();
    subscribed(&d, leader_key, false).await;

    // Same map, same sensors, T = 0: an avoider on its own would choose
    // exactly the leader's action; relayed with a negative gain it does not.
    let mut avoider = greedy_agent(&brain, "avoider").await;
    let x = sensors(5);
    let own = step(&mut avoider, &x, true).await.action.unwrap();
    let avoid = t(brain.follow(
        "leader",
        "avoider",
        FollowOptions {
            gain: -1.5,
            width: cells(2.0),
            ttl_steps: 1,
        },
    ))
    .await
    .unwrap();
    subscribed(&d, leader_key, true).await;
    let la = step(&mut leader, &x, false).await.action.unwrap();
    assert_eq!(la, own);
    wait_applied(&d, applied + 1).await;
    let reply = step(&mut avoider, &x, false).await;
    assert!(reply.suggested);
    let aa = reply.action.unwrap();
    assert!(
        cells_apart(&info, &aa, &la).iter().any(|d| *d >= 2.0),
        "avoider chose {aa:?}, next to the leader's {la:?}"
    );
    drop(avoid);

    for a in [leader, follower, avoider] {
        t(a.close()).await.unwrap();
    }
    t(c.close()).await.unwrap();
    t(d.shutdown()).await.unwrap();
}
