//! Simulator configuration.
//!
//! Every geometric, optical and reward parameter of the docking task lives
//! here so that experiments can vary them from a JSON document without
//! touching code. Defaults are exactly SPEC.md section 3; numbers marked
//! *(ours)* there are our own choices. Units: cm and radians.

use serde::{Deserialize, Serialize};
use topoq_server::learn::config::{number, two_numbers};

/// A configuration value that cannot be used, naming the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid simulator configuration: `{field}` {reason}")]
pub struct ConfigError {
    /// Dotted path of the offending field, e.g. `camera.hfov`.
    pub field: &'static str,
    /// Why it is rejected.
    pub reason: String,
}

/// The whole simulator configuration.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    pub arena: ArenaConfig,
    pub station: StationConfig,
    pub robot: RobotConfig,
    pub camera: CameraConfig,
    pub vision: VisionConfig,
    pub reward: RewardConfig,
    pub episode: EpisodeConfig,
    pub starts: StartConfig,
}

/// The rectangular arena, walls light grey.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ArenaConfig {
    pub width: f64,
    pub depth: f64,
    pub wall_height: f64,
}

/// The U-shaped docking station.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StationConfig {
    /// Width of the black back wall.
    pub back_width: f64,
    /// How far the two side walls stand out from the back.
    pub side_depth: f64,
    pub height: f64,
    /// Period of the coloured/white vertical stripes on the inner faces.
    pub stripe_period: f64,
    /// Clearance kept between the station and the arena walls when placing it.
    pub placement_margin: f64,
}

/// The Khepera: a disc with differential drive.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotConfig {
    pub radius: f64,
    /// Height of the body, as other robots' cameras see it in a shared arena.
    pub height: f64,
    /// Largest steering angle of one step (rad).
    pub phi_max: f64,
    /// Largest distance of one step, v_max * dt (cm).
    pub step_max: f64,
    /// Relative motor noise, uniform in +-motor_noise, on both action parts.
    pub motor_noise: f64,
}

/// The on-board camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraConfig {
    /// Height of the optical centre above the floor.
    pub height: f64,
    /// Distance of the optical centre ahead of the robot's centre (the
    /// camera sits just behind the front edge of the disc).
    pub forward_offset: f64,
    /// Horizontal field of view (rad).
    pub hfov: f64,
    pub width_px: usize,
    pub height_px: usize,
    /// Amplitude of uniform per-pixel, per-channel noise (intensity units).
    pub pixel_noise: f64,
    /// Per-episode brightness gain is drawn uniformly in 1 +- brightness_jitter.
    pub brightness_jitter: f64,
}

/// Preprocessing: opponent colours, thresholds and receptive fields.
///
/// The receptive fields are Gaussians on the 2x2-reduced image, positions
/// and widths given as fractions of the reduced image's width/height.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VisionConfig {
    /// A reduced pixel is black when BW < theta_black.
    pub theta_black: f64,
    /// A reduced pixel is red when RG > theta_red.
    pub theta_red: f64,
    /// A reduced pixel is green when RG < -theta_green.
    pub theta_green: f64,
    /// Horizontal centres of b_l and b_r (b_c is at 0.5): 0.5 -+ this.
    pub black_side_offset: f64,
    /// Horizontal sigma of the three black fields.
    pub black_sigma_x: f64,
    /// Vertical sigma of the three black fields.
    pub black_sigma_y: f64,
    /// Horizontal centres of the left/right colour fields: 0.5 -+ this.
    pub colour_offset: f64,
    pub colour_sigma_x: f64,
    pub colour_sigma_y: f64,
    /// Each fit is reported as (weighted coverage)^fit_exponent. An exponent
    /// below 1 stretches the small coverages of a distant bay (b_c at 30 cm
    /// straight ahead: 0.10 raw, 0.32 with 0.5) without changing the order
    /// of any two views, so every threshold test keeps its meaning.
    pub fit_exponent: f64,
}

/// The paper's fit-based reward and the geometric docking truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardConfig {
    /// Docked needs b_c > theta_b1.
    pub theta_b1: f64,
    /// Docked needs max(r_l, r_r, g_l, g_r) < theta_c.
    pub theta_c: f64,
    /// Target lost when max(b_l, b_c, b_r) < theta_b2.
    pub theta_b2: f64,
    pub reward_docked: f64,
    pub reward_step: f64,
    pub reward_failed: f64,
    /// Geometric truth: largest angle between heading and bay axis (rad).
    pub phi_min: f64,
}

/// Episode length and energy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EpisodeConfig {
    /// Energy lost per step; E starts at 1.
    pub energy_per_step: f64,
    /// Hard cap on steps; reaching it with E > 0 truncates the episode.
    pub max_steps: u32,
}

/// Start poses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StartConfig {
    /// Random starts: distance from the mouth's centre, in [min, max].
    pub random_distance_min: f64,
    pub random_distance_max: f64,
    /// Random starts: largest angle off the bay's axis (rad).
    pub random_angle_max: f64,
    /// Fixed starts (A, B, C): uniform position perturbation, +- cm along
    /// each of the arena's (world) axes, not the station's (so, seen from
    /// the station, the square of perturbed starts turns with its angle).
    pub perturb_position: f64,
    /// Fixed starts: uniform heading perturbation, +- rad.
    pub perturb_heading: f64,
    /// Start A, B, C: (distance from mouth centre, angle off the axis in rad).
    #[serde(deserialize_with = "two_numbers")]
    pub a: (f64, f64),
    #[serde(deserialize_with = "two_numbers")]
    pub b: (f64, f64),
    #[serde(deserialize_with = "two_numbers")]
    pub c: (f64, f64),
    /// Clearance between a start disc and any wall.
    pub clearance: f64,
    /// Attempts before giving up on finding a valid start.
    pub max_attempts: u32,
}

impl Default for ArenaConfig {
    fn default() -> Self {
        Self {
            width: 60.0,
            depth: 30.0,
            wall_height: 5.0,
        }
    }
}

impl Default for StationConfig {
    fn default() -> Self {
        Self {
            back_width: 10.0,
            side_depth: 7.0,
            height: 4.0,
            stripe_period: 1.0,
            placement_margin: 0.5,
        }
    }
}

impl Default for RobotConfig {
    fn default() -> Self {
        Self {
            radius: 2.75,
            height: 3.0,
            phi_max: 30f64.to_radians(),
            step_max: 4.0,
            motor_noise: 0.05,
        }
    }
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            height: 3.0,
            forward_offset: 2.5,
            hfov: 60f64.to_radians(),
            width_px: 64,
            height_px: 48,
            pixel_noise: 0.03,
            brightness_jitter: 0.1,
        }
    }
}

impl Default for VisionConfig {
    fn default() -> Self {
        Self {
            theta_black: 0.2,
            theta_red: 0.2,
            theta_green: 0.2,
            black_side_offset: 1.0 / 3.0,
            black_sigma_x: 0.15,
            black_sigma_y: 0.35,
            colour_offset: 0.25,
            colour_sigma_x: 0.2,
            colour_sigma_y: 0.3,
            fit_exponent: 0.5,
        }
    }
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            theta_b1: 0.91,
            theta_c: 0.1,
            theta_b2: 0.05,
            reward_docked: 1.0,
            reward_step: 0.1,
            reward_failed: 0.0,
            phi_min: 20f64.to_radians(),
        }
    }
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        Self {
            energy_per_step: 1.0 / 20.0,
            max_steps: 20,
        }
    }
}

impl Default for StartConfig {
    fn default() -> Self {
        Self {
            random_distance_min: 15.0,
            random_distance_max: 40.0,
            random_angle_max: 50f64.to_radians(),
            perturb_position: 0.5,
            perturb_heading: 1f64.to_radians(),
            a: (30.0, 0.0),
            b: (30.0, 35f64.to_radians()),
            c: (25.0, 50f64.to_radians()),
            clearance: 0.5,
            max_attempts: 10_000,
        }
    }
}

fn positive(field: &'static str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError {
            field,
            reason: format!("must be finite and > 0, got {}", number(v)),
        })
    }
}

fn non_negative(field: &'static str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError {
            field,
            reason: format!("must be finite and >= 0, got {}", number(v)),
        })
    }
}

fn in_range(field: &'static str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(ConfigError {
            field,
            reason: format!(
                "must be in [{}, {}], got {}",
                number(lo),
                number(hi),
                number(v)
            ),
        })
    }
}

fn check(field: &'static str, ok: bool, reason: &str) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(ConfigError {
            field,
            reason: reason.to_string(),
        })
    }
}

/// The black mask must tell the bay's back from everything else at every
/// gain and noise the camera can give: a dark enough episode would
/// otherwise see its whole view black, b_c high and no colour, and "dock"
/// at its first step whatever it does.
fn black_stays_apart(c: &CameraConfig, v: &VisionConfig) -> Result<(), ConfigError> {
    use crate::camera::palette::*;
    let bw = |p: [f32; 3]| f64::from(p[0] + p[1] + p[2]) / 3.0;
    let darkest = [GREY, GREEN, RED, WHITE, FLOOR, BACKGROUND, BODY]
        .map(bw)
        .into_iter()
        .fold(f64::INFINITY, f64::min);
    let (j, n, t) = (c.brightness_jitter, c.pixel_noise, v.theta_black);
    check(
        "camera.brightness_jitter",
        bw(BLACK) * (1.0 + j) + n < t && darkest * (1.0 - j) - n >= t,
        &format!(
            "with camera.pixel_noise {n} and vision.theta_black {t}, gains in 1 +- {j} \
             let the black mask take other surfaces (the darkest has BW {darkest:.3}) or miss \
             the black back: lower the jitter or the noise, or move theta_black"
        ),
    )
}

/// The longest arena side (cm): `train`'s top views, at 8 px per cm and
/// six to a picture (2 x 3), must fit in one image (64 M pixels).
pub const MAX_ARENA_SIDE: f64 = 400.0;

/// The most steps an episode may last: each step's pose is kept for the
/// trajectory pictures.
pub const MAX_EPISODE_STEPS: u32 = 100_000;

/// The most pixels a camera may have (1024 x 1024; ours is 64 x 48, the
/// paper's was 500 x 582).
pub const MAX_CAMERA_PIXELS: usize = 1 << 20;

/// The most tries at a start position that keeps its clearance.
pub const MAX_START_ATTEMPTS: u32 = 1_000_000;

impl SimConfig {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let a = &self.arena;
        for (field, side) in [("arena.width", a.width), ("arena.depth", a.depth)] {
            positive(field, side)?;
            check(
                field,
                side <= MAX_ARENA_SIDE,
                &format!("must be at most {MAX_ARENA_SIDE} cm, got {}", number(side)),
            )?;
        }
        positive("arena.wall_height", a.wall_height)?;

        let s = &self.station;
        positive("station.back_width", s.back_width)?;
        positive("station.side_depth", s.side_depth)?;
        positive("station.height", s.height)?;
        positive("station.stripe_period", s.stripe_period)?;
        non_negative("station.placement_margin", s.placement_margin)?;

        let r = &self.robot;
        positive("robot.radius", r.radius)?;
        positive("robot.height", r.height)?;
        check(
            "robot.radius",
            2.0 * r.radius < s.back_width,
            "the robot must fit between the station's side walls",
        )?;
        in_range("robot.phi_max", r.phi_max, 0.0, std::f64::consts::PI)?;
        positive("robot.step_max", r.step_max)?;
        // A longer step would cross the whole arena; and the teacher's
        // suggestions carry it, which the learner bounds too.
        let diagonal = a.width.hypot(a.depth);
        check(
            "robot.step_max",
            r.step_max <= diagonal,
            &format!(
                "must be at most the arena's diagonal, {diagonal:.1} cm, got {}",
                r.step_max
            ),
        )?;
        in_range("robot.motor_noise", r.motor_noise, 0.0, 1.0)?;

        let c = &self.camera;
        positive("camera.height", c.height)?;
        check(
            "camera.height",
            c.height < s.height && c.height < a.wall_height,
            "must be below the station's and the arena walls' tops",
        )?;
        in_range("camera.forward_offset", c.forward_offset, 0.0, r.radius)?;
        check(
            "camera.hfov",
            c.hfov.is_finite() && c.hfov > 0.0 && c.hfov < 170f64.to_radians(),
            "must be in (0, 170 degrees)",
        )?;
        check(
            "camera.width_px",
            c.width_px >= 2 && c.width_px.is_multiple_of(2) && c.width_px <= 4096,
            "must be even and in [2, 4096] (2x2 reduction)",
        )?;
        check(
            "camera.height_px",
            c.height_px >= 2 && c.height_px.is_multiple_of(2) && c.height_px <= 4096,
            "must be even and in [2, 4096] (2x2 reduction)",
        )?;
        // Each robot keeps its image (three f32 a pixel) and the fits'
        // weights; at 4096 x 4096 that was about a third of a GB a robot, and
        // `share` runs many robots per team, several teams at once.
        check(
            "camera.height_px",
            c.width_px * c.height_px <= MAX_CAMERA_PIXELS,
            &format!(
                "width_px x height_px must be at most {MAX_CAMERA_PIXELS} pixels (about 20 MB \
                 a robot at that size), got {} x {}",
                c.width_px, c.height_px
            ),
        )?;
        in_range("camera.pixel_noise", c.pixel_noise, 0.0, 1.0)?;
        in_range("camera.brightness_jitter", c.brightness_jitter, 0.0, 0.9)?;

        let v = &self.vision;
        in_range("vision.theta_black", v.theta_black, 0.0, 1.0)?;
        in_range("vision.theta_red", v.theta_red, 0.0, 1.0)?;
        in_range("vision.theta_green", v.theta_green, 0.0, 1.0)?;
        in_range("vision.black_side_offset", v.black_side_offset, 0.0, 0.5)?;
        // Fractions of the image; below a thousandth a field is one pixel
        // whatever its value, above 100 it is flat.
        in_range("vision.black_sigma_x", v.black_sigma_x, 1e-3, 100.0)?;
        in_range("vision.black_sigma_y", v.black_sigma_y, 1e-3, 100.0)?;
        in_range("vision.colour_offset", v.colour_offset, 0.0, 0.5)?;
        in_range("vision.colour_sigma_x", v.colour_sigma_x, 1e-3, 100.0)?;
        in_range("vision.colour_sigma_y", v.colour_sigma_y, 1e-3, 100.0)?;
        in_range("vision.fit_exponent", v.fit_exponent, 0.05, 4.0)?;
        black_stays_apart(c, v)?;

        let w = &self.reward;
        in_range("reward.theta_b1", w.theta_b1, 0.0, 1.0)?;
        in_range("reward.theta_c", w.theta_c, 0.0, 1.0)?;
        in_range("reward.theta_b2", w.theta_b2, 0.0, 1.0)?;
        // The learner refuses rewards beyond its input bound.
        let big = topoq_server::learn::learner::MAX_INPUT_MAGNITUDE;
        in_range("reward.reward_docked", w.reward_docked, -big, big)?;
        in_range("reward.reward_step", w.reward_step, -big, big)?;
        in_range("reward.reward_failed", w.reward_failed, -big, big)?;
        in_range("reward.phi_min", w.phi_min, 0.0, std::f64::consts::PI)?;

        let e = &self.episode;
        in_range("episode.energy_per_step", e.energy_per_step, 0.0, 1.0)?;
        check(
            "episode.max_steps",
            (1..=MAX_EPISODE_STEPS).contains(&e.max_steps),
            &format!("must be 1 to {MAX_EPISODE_STEPS}"),
        )?;

        let st = &self.starts;
        positive("starts.random_distance_min", st.random_distance_min)?;
        check(
            "starts.random_distance_max",
            st.random_distance_max.is_finite() && st.random_distance_max >= st.random_distance_min,
            "must be finite and >= starts.random_distance_min",
        )?;
        // Farther from the station than the arena's diagonal is outside
        // the arena. A random range that reaches beyond it still gives
        // starts (each attempt draws its distance again), but one that
        // begins beyond it, or a fixed start there, could only fail, one
        // reset after another, and the run end hours in with "no valid
        // start".
        let diagonal = a.width.hypot(a.depth);
        let within = format!("must be at most the arena's diagonal, {diagonal:.1} cm");
        check(
            "starts.random_distance_min",
            st.random_distance_min <= diagonal,
            &within,
        )?;
        in_range(
            "starts.random_angle_max",
            st.random_angle_max,
            0.0,
            std::f64::consts::FRAC_PI_2,
        )?;
        let side = a.width.max(a.depth);
        in_range("starts.perturb_position", st.perturb_position, 0.0, side)?;
        in_range(
            "starts.perturb_heading",
            st.perturb_heading,
            0.0,
            std::f64::consts::PI,
        )?;
        for (field, (d, ang)) in [("starts.a", st.a), ("starts.b", st.b), ("starts.c", st.c)] {
            check(
                field,
                d.is_finite()
                    && d > 0.0
                    && ang.is_finite()
                    && ang.abs() < std::f64::consts::FRAC_PI_2,
                "needs a distance > 0 and |angle| < 90 degrees",
            )?;
            check(field, d <= diagonal, &format!("its distance {within}"))?;
        }
        non_negative("starts.clearance", st.clearance)?;
        check(
            "starts.max_attempts",
            (1..=MAX_START_ATTEMPTS).contains(&st.max_attempts),
            &format!("must be 1 to {MAX_START_ATTEMPTS}"),
        )?;
        Ok(())
    }
}
