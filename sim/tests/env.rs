//! Behaviour of the docking simulator, all with fixed seeds.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use topoq_sim::camera::Camera;
use topoq_sim::geometry::wrap_angle;
use topoq_sim::plot::{save_camera_png, save_top_view_png, TopViewEpisode};
use topoq_sim::teacher::{Controller, Geometric, Straight};
use topoq_sim::vision::Vision;
use topoq_sim::world::{StationFrame, World};
use topoq_sim::*;

fn station() -> StationPose {
    StationPose {
        back_x: 1.0,
        back_y: 30.0,
        axis_angle: 0.0,
    }
}

/// Fits seen from station-frame position (s, l), facing the back's centre
/// turned by `turn`, with pixel noise from a fixed seed. The arena is made
/// deeper so that far off-axis poses stay inside it.
fn fits_at(s: f64, l: f64, turn: f64) -> Fits {
    let mut cfg = SimConfig::default();
    cfg.arena.depth = 60.0;
    let st = station();
    let world = World::new(&cfg, st);
    let cam = Camera::new(&cfg);
    let mut vision = Vision::new(&cfg);
    let mut img = RgbImage::new(cam.width(), cam.height());
    let p = st.from_frame(StationFrame { s, l });
    let to = st.back_centre() - p;
    let pose = Pose {
        x: p.x,
        y: p.y,
        theta: to.y.atan2(to.x) + turn,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    cam.render(&world, &pose, 1.0, Some(&mut rng), &mut img);
    vision.fits(&img)
}

#[test]
fn close_in_front_b_c_high_and_sides_low() {
    let f = fits_at(9.0, 0.0, 0.0);
    assert!(f.b_c > 0.8, "{f:?}");
    assert!(f.max_colour() < 0.05, "{f:?}");
    // At 30 cm from the mouth the back is small but b_c clearly dominates.
    let f = fits_at(37.0, 0.0, 0.0);
    assert!(f.b_c > 0.25, "{f:?}");
    assert!(f.b_c > 2.0 * f.b_l.max(f.b_r), "{f:?}");
}

#[test]
fn off_axis_views_show_one_side_colour() {
    let a = 35f64.to_radians();
    // On the robot's right of the axis (l > 0) the green inner face shows.
    let right = fits_at(7.0 + 30.0 * a.cos(), 30.0 * a.sin(), 0.0);
    assert!(right.g_l.max(right.g_r) > 0.1, "{right:?}");
    assert!(right.r_l.max(right.r_r) < 0.02, "{right:?}");
    // On the left the red one.
    let left = fits_at(7.0 + 30.0 * a.cos(), -30.0 * a.sin(), 0.0);
    assert!(left.r_l.max(left.r_r) > 0.1, "{left:?}");
    assert!(left.g_l.max(left.g_r) < 0.02, "{left:?}");
}

#[test]
fn turning_moves_the_back_across_the_view() {
    // Turned left (counter-clockwise) the back moves to the right of the image.
    let f = fits_at(25.0, 0.0, 20f64.to_radians());
    assert!(f.b_r > f.b_c && f.b_r > 2.0 * f.b_l, "{f:?}");
    let f = fits_at(25.0, 0.0, -20f64.to_radians());
    assert!(f.b_l > f.b_c && f.b_l > 2.0 * f.b_r, "{f:?}");
}

#[test]
fn facing_away_sees_no_black() {
    let cfg = SimConfig::default();
    for s in [10.0, 25.0, 40.0] {
        let f = fits_at(s, 0.0, std::f64::consts::PI);
        assert!(f.max_black() < cfg.reward.theta_b2, "{f:?}");
    }
}

fn random_action(rng: &mut ChaCha8Rng, cfg: &SimConfig) -> [f64; 2] {
    [
        rng.random_range(-cfg.robot.phi_max..=cfg.robot.phi_max),
        rng.random_range(0.0..=cfg.robot.step_max),
    ]
}

/// Runs one episode; returns the final step.
fn run(
    env: &mut DockingEnv,
    seed: u64,
    start: Start,
    policy: &mut dyn FnMut(&DockingEnv) -> [f64; 2],
) -> Step {
    env.reset(seed, start).unwrap();
    loop {
        let a = policy(env);
        let step = env.step(&a).unwrap();
        if step.terminated || step.truncated {
            return step;
        }
    }
}

#[test]
fn fit_reward_agrees_with_geometric_truth_under_random_policy() {
    let cfg = SimConfig::default();
    let mut env = DockingEnv::new(cfg.clone()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let (mut agree, mut fit_docked, mut geo_docked, mut both, n) = (0, 0, 0, 0, 2000);
    for seed in 0..n {
        let last = run(&mut env, 10_000 + seed, Start::Random, &mut |_| {
            random_action(&mut rng, &cfg)
        });
        let fit = last.info.outcome == Outcome::Docked;
        let geo = last.info.geometric_docked;
        agree += usize::from(fit == geo);
        fit_docked += usize::from(fit);
        geo_docked += usize::from(geo);
        both += usize::from(fit && geo);
    }
    let rate = agree as f64 / n as f64;
    // Mismatches are almost all fit-docked deep in the bay with the heading
    // 20-35 degrees off the axis: there the back fills the whole view, so
    // no fit can see the heading.
    println!(
        "random policy, {n} random starts: agreement {rate:.4}; fit-docked {fit_docked}, \
         geometric-docked {geo_docked}, both {both}"
    );
    assert!(rate >= 0.95, "agreement {rate}");
    // Random actions dock rarely, but sometimes.
    assert!((fit_docked as f64 / n as f64) < 0.15, "{fit_docked}");
    // Agreement is mostly on episodes that did not dock; a fit reward that
    // never docked would still agree about 96 % of the time. So the
    // dockings themselves must agree too (71 of 72 geometric dockings and
    // 71 of 78 fit dockings with this seed).
    assert!(geo_docked >= 20, "{geo_docked} geometric dockings");
    let recall = both as f64 / geo_docked as f64;
    let precision = both as f64 / fit_docked as f64;
    assert!(
        recall >= 0.9 && precision >= 0.85,
        "recall {recall}, precision {precision}"
    );
}

#[test]
fn fit_reward_agrees_with_geometric_truth_under_teacher() {
    let mut env = DockingEnv::new(SimConfig::default()).unwrap();
    let (mut agree, n) = (0, 200);
    for seed in 0..n {
        let mut t = Geometric::default();
        let last = run(&mut env, 20_000 + seed, Start::Random, &mut |e| t.act(e));
        agree += usize::from((last.info.outcome == Outcome::Docked) == last.info.geometric_docked);
    }
    let rate = agree as f64 / n as f64;
    println!("teacher, {n} random starts: agreement {rate:.3}");
    assert!(rate >= 0.95, "agreement {rate}");
}

#[test]
fn driving_straight_from_a_docks() {
    let mut env = DockingEnv::new(SimConfig::default()).unwrap();
    for seed in 0..30 {
        let last = run(&mut env, seed, Start::A, &mut |e| Straight.act(e));
        assert_eq!(last.info.outcome, Outcome::Docked, "seed {seed}: {last:?}");
        assert!(last.info.geometric_docked, "seed {seed}");
        assert_eq!(last.reward, 1.0);
        assert!(last.terminated && !last.truncated);
    }
}

#[test]
fn random_actions_from_fixed_starts_rarely_dock() {
    let cfg = SimConfig::default();
    let mut env = DockingEnv::new(cfg.clone()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    for start in [Start::A, Start::B, Start::C] {
        let mut docked = 0;
        for seed in 0..100 {
            let last = run(&mut env, seed, start, &mut |_| {
                random_action(&mut rng, &cfg)
            });
            docked += usize::from(last.info.outcome == Outcome::Docked);
        }
        println!("random actions from {start:?}: {docked}/100 docked");
        assert!(docked <= 5, "{start:?}: {docked}");
    }
}

#[test]
fn geometric_teacher_docks_from_fixed_and_random_starts() {
    let mut env = DockingEnv::new(SimConfig::default()).unwrap();
    for (start, n, need) in [
        (Start::A, 50, 1.0),
        (Start::B, 50, 1.0),
        (Start::C, 50, 1.0),
        (Start::Random, 300, 0.9),
    ] {
        let (mut docked, mut steps) = (0, 0);
        for seed in 0..n {
            let mut t = Geometric::default();
            let last = run(&mut env, 500 + seed, start, &mut |e| t.act(e));
            if last.info.outcome == Outcome::Docked && last.info.geometric_docked {
                docked += 1;
                steps += last.info.steps;
            }
        }
        let rate = docked as f64 / n as f64;
        println!(
            "teacher from {start:?}: {docked}/{n} docked ({rate:.3}), mean steps {:.1}",
            steps as f64 / docked.max(1) as f64
        );
        assert!(rate >= need, "{start:?}: {rate}");
    }
}

#[test]
fn same_seed_same_episode() {
    let cfg = SimConfig::default();
    let episode = |seed: u64| {
        let mut env = DockingEnv::new(cfg.clone()).unwrap();
        // Run something else first: it must not leak into the episode.
        env.reset(seed ^ 0xdead, Start::B).unwrap();
        let first = env.reset(seed, Start::Random).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut steps = vec![];
        while !env.is_done() {
            steps.push(env.step(&random_action(&mut rng, &cfg)).unwrap());
        }
        (
            first,
            steps,
            env.trajectory().to_vec(),
            env.render().clone(),
        )
    };
    for seed in [1, 2, 3] {
        assert_eq!(episode(seed), episode(seed));
    }
    assert_ne!(episode(1).2, episode(2).2);
}

#[test]
fn collisions_stop_motion_and_never_enter_walls() {
    let mut cfg = SimConfig::default();
    // Never docked or lost: episodes last all 20 steps and bump into walls.
    cfg.reward.theta_b1 = 1.0;
    cfg.reward.theta_b2 = 0.0;
    let mut env = DockingEnv::new(cfg.clone()).unwrap();
    // Straight from A into the back: stops with the disc touching it.
    env.reset(5, Start::A).unwrap();
    let mut collided = false;
    while !env.is_done() {
        collided |= env.step(&[0.0, 4.0]).unwrap().info.collided;
    }
    assert!(collided);
    let f = env.station().to_frame(&env.pose().position());
    assert!((f.s - cfg.robot.radius).abs() < 1e-3, "{f:?}");
    // Random actions: never closer to a wall than the radius.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut contacts = 0;
    for seed in 0..200 {
        env.reset(seed, Start::Random).unwrap();
        while !env.is_done() {
            let a = [rng.random_range(-0.5..=0.5), rng.random_range(2.0..=4.0)];
            let step = env.step(&a).unwrap();
            contacts += usize::from(step.info.collided);
            let c = env.world().clearance(&env.pose().position());
            assert!(c >= cfg.robot.radius - 1e-6, "seed {seed}: clearance {c}");
            assert!(World::in_arena(&cfg, &env.pose().position()));
        }
    }
    assert!(contacts > 50, "collisions exercised: {contacts}");
}

#[test]
fn actions_are_validated_and_clamped() {
    let cfg = SimConfig::default();
    let mut env = DockingEnv::new(cfg.clone()).unwrap();
    env.reset(1, Start::A).unwrap();
    assert!(matches!(
        env.step(&[f64::NAN, 1.0]),
        Err(EnvError::NonFiniteAction { index: 0, .. })
    ));
    assert!(matches!(
        env.step(&[0.0, f64::INFINITY]),
        Err(EnvError::NonFiniteAction { index: 1, .. })
    ));
    assert!(matches!(env.step(&[0.0]), Err(EnvError::ActionLength(1))));
    // The rejected actions did not advance the episode.
    assert_eq!(env.steps(), 0);
    let before = env.pose();
    let step = env.step(&[10.0, 100.0]).unwrap();
    let noise = 1.0 + cfg.robot.motor_noise;
    assert!(step.info.applied[0] <= cfg.robot.phi_max * noise + 1e-12);
    assert!(step.info.applied[0] >= cfg.robot.phi_max / noise);
    let moved = (step.info.pose.position() - before.position()).norm();
    assert!(moved <= cfg.robot.step_max * noise + 1e-12);
    let step = env.step(&[-10.0, -5.0]).unwrap();
    assert_eq!(step.info.applied[1], 0.0);
}

#[test]
fn energy_runs_out_after_twenty_steps_as_terminal() {
    let mut env = DockingEnv::new(SimConfig::default()).unwrap();
    env.reset(4, Start::A).unwrap();
    for k in 1..=20 {
        let step = env.step(&[0.0, 0.0]).unwrap();
        assert!((step.observation.energy() - (1.0 - k as f64 / 20.0)).abs() < 1e-9);
        if k < 20 {
            assert_eq!(step.reward, 0.1);
            assert!(!step.terminated && !step.truncated);
        } else {
            assert_eq!(step.reward, 0.0);
            assert_eq!(step.info.outcome, Outcome::Exhausted);
            assert!(step.terminated && !step.truncated);
        }
    }
    assert!(matches!(env.step(&[0.0, 0.0]), Err(EnvError::EpisodeOver)));
}

#[test]
fn step_cap_with_energy_left_truncates() {
    let mut cfg = SimConfig::default();
    cfg.episode.energy_per_step = 0.01;
    cfg.episode.max_steps = 5;
    let mut env = DockingEnv::new(cfg).unwrap();
    env.reset(4, Start::A).unwrap();
    let mut last = None;
    while !env.is_done() {
        last = Some(env.step(&[0.0, 0.0]).unwrap());
    }
    let last = last.unwrap();
    assert_eq!(last.info.steps, 5);
    assert!(last.truncated && !last.terminated);
    assert_eq!(last.reward, 0.1);
}

#[test]
fn random_starts_follow_the_spec() {
    let cfg = SimConfig::default();
    let mut env = DockingEnv::new(cfg.clone()).unwrap();
    for seed in 0..200 {
        let obs = env.reset(seed, Start::Random).unwrap();
        let st = env.station();
        let mouth = st.mouth_centre(cfg.station.side_depth);
        let p = env.pose().position();
        let d = (p - mouth).norm();
        assert!((15.0 - 1e-9..=40.0 + 1e-9).contains(&d), "{d}");
        let f = st.to_frame(&p);
        let angle = (f.l).atan2(f.s - cfg.station.side_depth).abs();
        assert!(angle <= 50f64.to_radians() + 1e-9);
        let to = st.back_centre() - p;
        assert!(wrap_angle(env.pose().theta - to.y.atan2(to.x)).abs() < 1e-9);
        assert!(obs.0[..3].iter().cloned().fold(0.0, f64::max) >= cfg.reward.theta_b2);
        assert!(World::station_fits(&cfg, &st, 0.0));
        assert_eq!(obs.energy(), 1.0);
    }
}

#[test]
fn bad_config_is_rejected_naming_the_field() {
    let mut cfg = SimConfig::default();
    cfg.camera.hfov = -1.0;
    let e = cfg.validate().unwrap_err();
    assert_eq!(e.field, "camera.hfov");
    assert!(e.to_string().contains("camera.hfov"));
    assert!(matches!(DockingEnv::new(cfg), Err(EnvError::Config(_))));

    let cfg: SimConfig = serde_json::from_str(r#"{"camera": {"width_px": 63}}"#).unwrap();
    assert_eq!(cfg.validate().unwrap_err().field, "camera.width_px");
    let cfg: SimConfig = serde_json::from_str(r#"{"robot": {"radius": 6.0}}"#).unwrap();
    assert_eq!(cfg.validate().unwrap_err().field, "robot.radius");
    let cfg: SimConfig = serde_json::from_str(r#"{"reward": {"theta_b1": 1.5}}"#).unwrap();
    assert_eq!(cfg.validate().unwrap_err().field, "reward.theta_b1");
    // A step that crosses the arena (and that the teacher would suggest,
    // past what the learner takes).
    let cfg: SimConfig = serde_json::from_str(r#"{"robot": {"step_max": 2e9}}"#).unwrap();
    let e = cfg.validate().unwrap_err();
    assert_eq!(e.field, "robot.step_max");
    assert!(e.to_string().contains("diagonal, 67.1 cm"), "{e}");
    for (doc, field) in [
        (
            r#"{"starts": {"random_distance_min": 100.0, "random_distance_max": 1e6}}"#,
            "starts.random_distance_min",
        ),
        (r#"{"starts": {"a": [100.0, 0.0]}}"#, "starts.a"),
    ] {
        let cfg: SimConfig = serde_json::from_str(doc).unwrap();
        let e = cfg.validate().unwrap_err();
        assert_eq!(e.field, field);
        assert!(e.to_string().contains("diagonal, 67.1 cm"), "{e}");
    }
    // A range that only reaches beyond the diagonal still has starts.
    let far: SimConfig =
        serde_json::from_str(r#"{"starts": {"random_distance_max": 1e6}}"#).unwrap();
    assert!(far.validate().is_ok());
    // So dark an episode that every surface is black would dock at once.
    for doc in [
        r#"{"camera": {"brightness_jitter": 0.9}}"#,
        r#"{"camera": {"pixel_noise": 0.5}}"#,
        r#"{"vision": {"theta_black": 0.3}}"#,
    ] {
        let cfg: SimConfig = serde_json::from_str(doc).unwrap();
        let e = cfg.validate().unwrap_err();
        assert_eq!(e.field, "camera.brightness_jitter", "{doc}");
        assert!(e.to_string().contains("the darkest has BW 0.333"), "{e}");
    }
    let big = r#"{"camera": {"width_px": 4096, "height_px": 4096}}"#;
    let cfg: SimConfig = serde_json::from_str(big).unwrap();
    let e = cfg.validate().unwrap_err();
    assert_eq!(e.field, "camera.height_px");
    assert!(e.to_string().contains("at most 1048576 pixels"), "{e}");
    let cfg: SimConfig =
        serde_json::from_str(r#"{"camera": {"width_px": 1024, "height_px": 1024}}"#).unwrap();
    assert!(cfg.validate().is_ok());
    // Partial documents keep the other defaults.
    let cfg: SimConfig = serde_json::from_str(r#"{"arena": {"width": 80.0}}"#).unwrap();
    assert_eq!(cfg.arena.width, 80.0);
    assert_eq!(cfg.arena.depth, 30.0);
    assert!(cfg.validate().is_ok());
    let round: SimConfig =
        serde_json::from_str(&serde_json::to_string(&SimConfig::default()).unwrap()).unwrap();
    assert_eq!(round, SimConfig::default());
}

#[test]
fn pngs_are_written() {
    let dir = std::env::temp_dir().join(format!("topoq-sim-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = SimConfig::default();
    let mut env = DockingEnv::new(cfg.clone()).unwrap();
    env.reset(3, Start::B).unwrap();
    let cam = dir.join("camera.png");
    save_camera_png(env.render(), Some(&env.fits()), 4, &cam).unwrap();
    let mut t = Geometric::default();
    while !env.is_done() {
        let a = t.act(&env);
        env.step(&a).unwrap();
    }
    let top = dir.join("top.png");
    let ep = TopViewEpisode {
        station: env.station(),
        trajectory: env.trajectory().to_vec(),
        docked: true,
    };
    save_top_view_png(&cfg, &[ep], 8, &top).unwrap();
    for p in [cam, top] {
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn start_parses_from_cli_names() {
    assert_eq!("A".parse::<Start>(), Ok(Start::A));
    assert_eq!("c".parse::<Start>(), Ok(Start::C));
    assert_eq!("random".parse::<Start>(), Ok(Start::Random));
    assert!("D".parse::<Start>().is_err());
}

#[test]
fn impossible_arena_fails_reset_instead_of_hanging() {
    let mut cfg = SimConfig::default();
    cfg.arena.width = 10.0;
    cfg.arena.depth = 10.0;
    // Starts within the arena's diagonal (14.1 cm), as the configuration
    // checks: it is the station and the robot that cannot both fit.
    cfg.starts.random_distance_min = 5.0;
    cfg.starts.a.0 = 10.0;
    cfg.starts.b.0 = 10.0;
    cfg.starts.c.0 = 10.0;
    cfg.starts.max_attempts = 2000;
    let mut env = DockingEnv::new(cfg).unwrap();
    // Every draw fails for room, none for the view, and the message says so.
    let Err(EnvError::NoValidStart(why)) = env.reset(1, Start::A) else {
        panic!("the reset found a start in an arena with no room");
    };
    assert_eq!(why.attempts, 2000);
    assert_eq!(why.dark, 0);
    assert_eq!(why.no_station + why.blocked, 2000);
    let text = EnvError::NoValidStart(why).to_string();
    assert!(text.contains("2000 attempts"), "{text}");
    assert!(env.is_done());
    assert!(matches!(env.step(&[0.0, 1.0]), Err(EnvError::EpisodeOver)));
}

/// A robot of a shared arena waits where it is when its reset finds no
/// start: a failed reset must not leave it at the last candidate drawn
/// (each candidate passes the clearance checks before the view is tested).
#[test]
fn a_reset_that_finds_no_start_leaves_the_robot_where_it_was() {
    let mut cfg = SimConfig::default();
    // The back is never in view enough: every candidate fails the view.
    cfg.reward.theta_b2 = 1.0;
    cfg.starts.max_attempts = 50;
    let mut env = DockingEnv::new(cfg).unwrap();
    let (pose, station) = (env.pose(), env.station());
    // The message names the view and its threshold, not room.
    let Err(EnvError::NoValidStart(why)) = env.reset(3, Start::Random) else {
        panic!("a start passed a view threshold of 1");
    };
    assert_eq!(
        (why.attempts, why.dark, why.theta_b2),
        (50, 50 - why.no_station - why.blocked, 1.0)
    );
    assert!(why.dark > 0);
    let text = EnvError::NoValidStart(why).to_string();
    assert!(text.contains("reward.theta_b2 = 1"), "{text}");
    assert_eq!(env.pose(), pose);
    assert_eq!(env.station(), station);
}
