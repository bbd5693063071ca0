//! The paper's reward, computed from the fits and the energy alone, and the
//! geometric docking truth used to check it.
//!
//! Keeping both side by side makes the honesty check explicit: the learner
//! only ever sees the fit-based reward, while experiments report how often
//! it agrees with where the robot really is.

use serde::{Deserialize, Serialize};

use crate::config::SimConfig;
use crate::geometry::wrap_angle;
use crate::vision::Fits;
use crate::world::{Pose, StationPose};

/// How a step ended, by the fit-based reward.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Outcome {
    /// Neither docked nor failed: +0.1, the trial goes on.
    Running,
    /// b_c > theta_b1, no side colour, E > 0: +1, terminal.
    Docked,
    /// max(b_l, b_c, b_r) < theta_b2: 0, terminal.
    Lost,
    /// E = 0: 0, terminal.
    Exhausted,
}

impl Outcome {
    pub fn is_terminal(self) -> bool {
        self != Outcome::Running
    }
}

/// The paper's reward: (r, outcome) for the fits seen after a step and the
/// energy left. Docking is tested first, so a docking view with E > 0 wins.
pub fn fit_reward(config: &SimConfig, fits: &Fits, energy: f64) -> (f64, Outcome) {
    let r = &config.reward;
    if fits.b_c > r.theta_b1 && fits.max_colour() < r.theta_c && energy > 0.0 {
        (r.reward_docked, Outcome::Docked)
    } else if fits.max_black() < r.theta_b2 {
        (r.reward_failed, Outcome::Lost)
    } else if energy <= 0.0 {
        (r.reward_failed, Outcome::Exhausted)
    } else {
        (r.reward_step, Outcome::Running)
    }
}

/// Geometric truth: the robot's centre is inside the bay (between the back
/// and the mouth line, far enough from the side walls to fit,
/// |l| <= back_width/2 - radius) and its heading is within phi_min of
/// facing the back.
pub fn geometric_docked(config: &SimConfig, station: &StationPose, pose: &Pose) -> bool {
    let f = station.to_frame(&pose.position());
    let lateral_max = config.station.back_width / 2.0 - config.robot.radius + 1e-6;
    let heading_err = wrap_angle(pose.theta - station.facing_back()).abs();
    f.s >= 0.0
        && f.s <= config.station.side_depth
        && f.l.abs() <= lateral_max
        && heading_err <= config.reward.phi_min
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fits(b_c: f64, side: f64) -> Fits {
        Fits {
            b_l: 0.0,
            b_c,
            b_r: 0.0,
            r_l: side,
            r_r: 0.0,
            g_l: 0.0,
            g_r: 0.0,
        }
    }

    #[test]
    fn reward_cases() {
        let cfg = SimConfig::default();
        assert_eq!(
            fit_reward(&cfg, &fits(0.99, 0.0), 0.5),
            (1.0, Outcome::Docked)
        );
        assert_eq!(
            fit_reward(&cfg, &fits(0.99, 0.0), 0.0).1,
            Outcome::Exhausted
        );
        assert_eq!(
            fit_reward(&cfg, &fits(0.99, 0.5), 0.5),
            (0.1, Outcome::Running)
        );
        assert_eq!(fit_reward(&cfg, &fits(0.0, 0.0), 0.5), (0.0, Outcome::Lost));
        assert_eq!(
            fit_reward(&cfg, &fits(0.3, 0.0), 0.0),
            (0.0, Outcome::Exhausted)
        );
    }

    #[test]
    fn geometric_truth() {
        let cfg = SimConfig::default();
        let st = StationPose {
            back_x: 2.0,
            back_y: 15.0,
            axis_angle: 0.0,
        };
        let facing = std::f64::consts::PI;
        let inside = Pose {
            x: 7.0,
            y: 15.0,
            theta: facing,
        };
        assert!(geometric_docked(&cfg, &st, &inside));
        let tilted = Pose {
            theta: facing + 0.5,
            ..inside
        };
        assert!(!geometric_docked(&cfg, &st, &tilted));
        let outside = Pose { x: 10.0, ..inside };
        assert!(!geometric_docked(&cfg, &st, &outside));
        let sideways = Pose { y: 17.5, ..inside };
        assert!(!geometric_docked(&cfg, &st, &sideways));
    }
}
