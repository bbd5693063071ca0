//! Informal per-step cost of the simulator (render + fits + reward),
//! measured with a wall clock: `cargo run --release -p topoq-sim --example step_time`.
//! Not a test: timings depend on the machine.

use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use topoq_sim::{DockingEnv, SimConfig, Start};

fn main() {
    let mut cfg = SimConfig::default();
    if std::env::args().any(|a| a == "--no-noise") {
        cfg.camera.pixel_noise = 0.0;
    }
    let mut env = DockingEnv::new(cfg.clone()).expect("default config is valid");
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let (mut steps, mut resets) = (0u64, 0u64);
    let t0 = Instant::now();
    let mut reset_time = 0.0;
    for seed in 0..5000 {
        let r0 = Instant::now();
        env.reset(seed, Start::Random).expect("valid start");
        reset_time += r0.elapsed().as_secs_f64();
        resets += 1;
        while !env.is_done() {
            let a = [
                rng.random_range(-cfg.robot.phi_max..=cfg.robot.phi_max),
                rng.random_range(0.0..=cfg.robot.step_max),
            ];
            env.step(&a).expect("finite action");
            steps += 1;
        }
    }
    let total = t0.elapsed().as_secs_f64();
    parts(&cfg);
    println!(
        "{steps} steps in {:.3} s of stepping: {:.2} us/step; reset {:.2} us on average",
        total - reset_time,
        (total - reset_time) / steps as f64 * 1e6,
        reset_time / resets as f64 * 1e6
    );
}

/// Splits the cost into rendering and fits for one fixed view.
#[allow(dead_code)]
fn parts(cfg: &SimConfig) {
    use topoq_sim::camera::Camera;
    use topoq_sim::vision::Vision;
    use topoq_sim::world::{Pose, StationPose, World};
    let world = World::new(
        cfg,
        StationPose {
            back_x: 1.0,
            back_y: 15.0,
            axis_angle: 0.0,
        },
    );
    let cam = Camera::new(cfg);
    let mut vision = Vision::new(cfg);
    let mut img = topoq_sim::RgbImage::new(cam.width(), cam.height());
    let pose = Pose {
        x: 30.0,
        y: 15.0,
        theta: std::f64::consts::PI,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let n = 20000;
    let t = Instant::now();
    for _ in 0..n {
        cam.render(&world, &pose, 1.0, Some(&mut rng), &mut img);
    }
    let render = t.elapsed().as_secs_f64() / n as f64 * 1e6;
    let t = Instant::now();
    let mut acc = 0.0;
    for _ in 0..n {
        acc += vision.fits(&img).b_c;
    }
    let fits = t.elapsed().as_secs_f64() / n as f64 * 1e6;
    println!("render {render:.2} us, fits {fits:.2} us (checksum {acc:.1})");
}
