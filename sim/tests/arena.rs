//! Two robots in one arena: they see each other and each other's stations,
//! they stop at contact and never overlap, their stations are placed apart,
//! and the geometric teacher still docks both.

use nalgebra::Point2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use topoq_sim::arena::SharedArena;
use topoq_sim::camera::{palette, Camera, RgbImage};
use topoq_sim::geometry::{heading_vector, segment_distance};
use topoq_sim::teacher::{Controller, Geometric};
use topoq_sim::world::World;
use topoq_sim::{Pose, SimConfig, Start, StationPose};

/// A station tucked into a corner, facing away from the scene in front of
/// the robot (so only the arena walls and the other robot are in view).
fn corner_station(cfg: &SimConfig) -> StationPose {
    StationPose {
        back_x: cfg.station.placement_margin,
        back_y: cfg.arena.depth / 2.0,
        axis_angle: 0.0,
    }
}

fn body_columns(image: &RgbImage, row: usize) -> usize {
    (0..image.width)
        .filter(|&x| image.pixel(x, row) == palette::BODY)
        .count()
}

#[test]
fn a_robot_sees_another_in_front_of_it_and_stops_at_contact() {
    let cfg = SimConfig::default();
    let camera = Camera::new(&cfg);
    let me = Pose {
        x: 40.0,
        y: 15.0,
        theta: 0.0,
    };
    let other = Point2::new(50.0, 15.0);
    let mut world = World::new(&cfg, corner_station(&cfg));
    let mut image = RgbImage::new(camera.width(), camera.height());
    camera.render(&world, &me, 1.0, None, &mut image);
    let row = camera.height() * 5 / 6;
    assert_eq!(body_columns(&image, row), 0, "nobody there yet");

    world.set_neighbours(&cfg, &[], &[other]);
    camera.render(&world, &me, 1.0, None, &mut image);
    // The body (radius 2.75) 10 cm ahead, seen from the camera 2.5 cm in
    // front of the centre: about 2 atan(2.75 / 7.5) of the 60 degree view.
    let expected = 2.0 * (2.75f64 / 7.5).atan() / cfg.camera.hfov * camera.width() as f64;
    let seen = body_columns(&image, row) as f64;
    assert!(
        (seen - expected).abs() <= 3.0,
        "{seen} body columns, expected about {expected:.1}"
    );
    let centre = camera.width() / 2;
    assert_eq!(image.pixel(centre, row), palette::BODY);
    assert_ne!(image.pixel(2, row), palette::BODY, "the body is centred");

    // Driving at it stops with the two discs touching.
    let r = cfg.robot.radius;
    let travel = world.sweep(&me.position(), &heading_vector(0.0), r, 20.0);
    assert!(
        (travel - (10.0 - 2.0 * r)).abs() < 1e-5,
        "travelled {travel}"
    );
    // Passing beside it is free.
    let beside = Point2::new(40.0, 15.0 + 2.0 * r + 0.1);
    let travel = world.sweep(&beside, &heading_vector(0.0), r, 10.0);
    assert_eq!(travel, 10.0);
}

#[test]
fn robots_in_one_arena_never_overlap_and_keep_their_stations_apart() {
    let cfg = SimConfig::default();
    let r = cfg.robot.radius;
    let mut arena = SharedArena::new(cfg.clone(), 2).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut episodes = [0u64; 2];
    for i in 0..2 {
        arena.reset(i, i as u64, Start::Random).unwrap();
    }
    let (mut steps, mut closest, mut resets) = (0, f64::INFINITY, 0);
    while steps < 4000 {
        for (i, count) in episodes.iter_mut().enumerate() {
            let action = [
                rng.random_range(-cfg.robot.phi_max..=cfg.robot.phi_max),
                rng.random_range(0.0..=cfg.robot.step_max),
            ];
            let step = arena.step(i, &action).unwrap();
            steps += 1;
            let gap = (arena.robot(0).pose().position() - arena.robot(1).pose().position()).norm();
            assert!(gap >= 2.0 * r - 1e-6, "robots overlap: centres {gap} apart");
            closest = f64::min(closest, gap);
            // Each robot's world holds the other's station and body.
            let world = arena.robot(i).world();
            assert_eq!(world.other_station_segments().len(), 3);
            assert_eq!(world.bodies.len(), 1);
            if step.terminated || step.truncated {
                *count += 1;
                arena
                    .reset(i, 100 * *count + i as u64, Start::Random)
                    .unwrap();
                resets += 1;
                let (a, b) = (arena.robot(0).world(), arena.robot(1).world());
                let mine = &a.segments[4..7];
                let theirs = &b.segments[4..7];
                for s in mine {
                    for o in theirs {
                        let d = segment_distance(s, o);
                        assert!(d >= 2.0 * r, "stations {d} apart");
                    }
                }
            }
        }
    }
    assert!(resets > 300, "{resets} episodes");
    // The random walk did bring them close: the test saw near meetings.
    assert!(closest < 4.0 * r, "closest approach {closest}");
}

#[test]
fn the_teacher_docks_both_robots_in_one_arena() {
    let cfg = SimConfig::default();
    let mut arena = SharedArena::new(cfg.clone(), 2).unwrap();
    let mut teacher = Geometric::default();
    let mut docked = [0u32; 2];
    let mut done = [0u32; 2];
    for i in 0..2 {
        arena.reset(i, 1000 + i as u64, Start::Random).unwrap();
    }
    while done.iter().any(|&d| d < 60) {
        for i in 0..2 {
            if done[i] >= 60 {
                continue;
            }
            let action = teacher.act(arena.robot(i));
            let step = arena.step(i, &action).unwrap();
            if step.terminated || step.truncated {
                docked[i] += u32::from(step.reward >= 1.0 && step.info.geometric_docked);
                done[i] += 1;
                let seed = 1000 * (done[i] as u64 + 1) + i as u64;
                arena.reset(i, seed, Start::Random).unwrap();
            }
        }
    }
    // Alone it docks from every random start; the other robot and its
    // station sometimes stand in the way.
    for (i, d) in docked.iter().enumerate() {
        assert!(*d >= 48, "robot {i} docked {d} of 60 at its own station");
    }
}

#[test]
fn room_is_what_limits_a_team_in_one_arena() {
    // Two robots always find room in the default 60 x 30 cm arena, a third
    // does not; an arena twice as wide and deep takes four.
    let cfg = SimConfig::default();
    assert_eq!(SharedArena::room(&cfg, 5).unwrap(), 2);
    assert_eq!(SharedArena::room(&cfg, 2).unwrap(), 2);
    let mut big = cfg.clone();
    big.arena.width = 120.0;
    big.arena.depth = 60.0;
    assert_eq!(SharedArena::room(&big, 4).unwrap(), 4);
}
