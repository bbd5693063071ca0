//! Scripted controllers: sanity baselines and a teacher with perfect
//! knowledge.
//!
//! [`Straight`] drives full speed straight ahead: from start A it must dock,
//! which checks the whole render/fit/reward chain end to end. [`Geometric`]
//! reads the true pose (which no learner sees) and steers by pure pursuit
//! onto the bay's axis while keeping the black back in view, so that the
//! fit-based reward does not end the trial as "lost"; it shows the task is
//! feasible within 20 steps and can later teach a learner.

use nalgebra::{Point2, Vector2};

use crate::config::SimConfig;
use crate::env::DockingEnv;
use crate::geometry::{heading_vector, ray_circle, wrap_angle};
use crate::world::{Pose, StationFrame, World, BACK_SEGMENT};

/// Something that picks an action [phi, v] for the environment's state.
pub trait Controller {
    fn act(&mut self, env: &DockingEnv) -> [f64; 2];
}

/// Full speed straight ahead.
#[derive(Debug, Clone, Copy, Default)]
pub struct Straight;

impl Controller for Straight {
    fn act(&mut self, env: &DockingEnv) -> [f64; 2] {
        [0.0, env.config().robot.step_max]
    }
}

/// Pure pursuit onto the bay's axis with a visibility constraint.
#[derive(Debug, Clone, Copy)]
pub struct Geometric {
    /// Distance ahead along the axis of the pursued point (cm).
    pub lookahead: f64,
    /// The back must stay this far inside the field of view (rad).
    pub view_margin: f64,
    /// The pursued point stays at least `approach_slope * |l|` in front of
    /// the mouth.
    pub approach_slope: f64,
    /// Steering candidates tried per step (odd, spanning +-phi_max).
    pub candidates: usize,
}

impl Default for Geometric {
    fn default() -> Self {
        Self {
            lookahead: 10.0,
            approach_slope: 2.0,
            view_margin: 3f64.to_radians(),
            candidates: 31,
        }
    }
}

/// Number of sample points along the back used for the visibility test.
const BACK_SAMPLES: usize = 11;

/// Largest angle by which an unoccluded point of the back lies inside the
/// field of view from `pose` (negative: the nearest point is outside).
fn back_view_margin(config: &SimConfig, world: &World, pose: &Pose) -> f64 {
    let h = heading_vector(pose.theta);
    let cam = pose.position() + h * config.camera.forward_offset;
    let back = &world.segments[BACK_SEGMENT];
    let half_fov = config.camera.hfov / 2.0;
    let mut best = f64::NEG_INFINITY;
    for i in 0..BACK_SAMPLES {
        // Stay a little inside the ends, where the side walls meet the back.
        let f = (i as f64 + 0.5) / BACK_SAMPLES as f64;
        let p: Point2<f64> = back.a + (back.b - back.a) * f;
        let to: Vector2<f64> = p - cam;
        let dist = to.norm();
        if dist < 1e-9 {
            continue;
        }
        let dir = to / dist;
        let occluded = world.segments.iter().enumerate().any(|(k, s)| {
            k != BACK_SEGMENT && s.ray_hit(&cam, &dir).is_some_and(|hit| hit.t < dist - 1e-6)
        }) || world
            .bodies
            .iter()
            .any(|b| ray_circle(&cam, &dir, &b.centre, b.radius).is_some_and(|t| t < dist - 1e-6));
        let facing_black = back
            .ray_hit(&cam, &dir)
            .is_some_and(|hit| hit.surface == crate::geometry::Surface::Black);
        if occluded || !facing_black {
            continue;
        }
        let off = wrap_angle(dir.y.atan2(dir.x) - pose.theta).abs();
        best = best.max(half_fov - off);
    }
    best
}

impl Controller for Geometric {
    fn act(&mut self, env: &DockingEnv) -> [f64; 2] {
        let cfg = env.config();
        let world = env.world();
        let station = env.station();
        let pose = env.pose();
        let f = station.to_frame(&pose.position());
        let depth = cfg.station.side_depth;
        let carrot = station.from_frame(StationFrame {
            // In front of the mouth, further out the further off the axis,
            // so the path lines up with the axis before entering.
            s: (f.s - self.lookahead).max(depth + self.approach_slope * f.l.abs()),
            l: 0.0,
        });
        let to = carrot - pose.position();
        let desired = if f.s <= depth + 1.0 && f.l.abs() < 1.5 {
            station.facing_back()
        } else {
            to.y.atan2(to.x)
        };
        let phi_max = cfg.robot.phi_max;
        let n = self.candidates.max(1);
        let mut best: Option<(bool, f64, [f64; 2])> = None;
        for i in 0..n {
            let phi = if n == 1 {
                0.0
            } else {
                -phi_max + 2.0 * phi_max * i as f64 / (n - 1) as f64
            };
            let theta = wrap_angle(pose.theta + phi);
            let v = cfg.robot.step_max;
            let dir = heading_vector(theta);
            let travel = world.sweep(&pose.position(), &dir, cfg.robot.radius, v);
            let p = pose.position() + dir * travel;
            let next = Pose {
                x: p.x,
                y: p.y,
                theta,
            };
            let visible = back_view_margin(cfg, world, &next) >= self.view_margin
                || crate::reward::geometric_docked(cfg, &station, &next);
            let cost = wrap_angle(theta - desired).abs() + (v - travel);
            let better = match best {
                None => true,
                Some((bv, bc, _)) => (visible && !bv) || (visible == bv && cost < bc),
            };
            if better {
                best = Some((visible, cost, [phi, v]));
            }
        }
        best.map(|b| b.2).unwrap_or([0.0, 0.0])
    }
}
