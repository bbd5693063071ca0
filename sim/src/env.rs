//! The docking task as a Gymnasium-style environment.
//!
//! `reset(seed, start)` seeds a fresh ChaCha8 generator from which every
//! random draw of the episode comes (station placement, start, brightness
//! gain, motor noise, pixel noise), so the same seed and actions give the
//! same episode bit for bit, regardless of what ran before.
//!
//! Termination: all three of the paper's terminal events set `terminated`:
//! docked (+1), target lost (0) and E = 0 (0). E is part of the observation,
//! so running out of energy is a true terminal state of the MDP and a
//! learner must not bootstrap past it; the spec's return analysis (lingering
//! returns 1 - 0.9^19) assumes exactly that. `truncated` is set only when
//! `episode.max_steps` is reached while E > 0 (possible only if
//! `energy_per_step` is configured below 1/max_steps); a learner bootstraps
//! on truncation.

use nalgebra::Point2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::camera::{Camera, RgbImage};
use crate::config::{ConfigError, SimConfig};
use crate::geometry::{heading_vector, segment_distance, wrap_angle, Segment, Surface};
use crate::reward::{fit_reward, geometric_docked, Outcome};
use crate::vision::{Fits, Vision};
use crate::world::{Pose, StationFrame, StationPose, World};

/// Where an episode starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Start {
    /// 15..40 from the mouth, within +-50 degrees of the axis, facing the back.
    Random,
    /// Straight in front at 30, facing the back.
    A,
    /// At 30, 35 degrees off the axis, facing the back.
    B,
    /// At 25, 50 degrees off the axis, facing the back.
    C,
}

impl Start {
    /// As the flags and the other outputs spell it.
    pub fn name(self) -> &'static str {
        match self {
            Start::Random => "random",
            Start::A => "A",
            Start::B => "B",
            Start::C => "C",
        }
    }
}

impl std::str::FromStr for Start {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "random" => Ok(Start::Random),
            "a" => Ok(Start::A),
            "b" => Ok(Start::B),
            "c" => Ok(Start::C),
            _ => Err(format!("unknown start `{s}` (expected random, A, B or C)")),
        }
    }
}

/// How many sensor values an observation holds: the learner's D_in.
pub const SENSORS: usize = 8;

/// The learner's input x = (b_l, b_c, b_r, r_l, r_r, g_l, g_r, E).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Observation(pub [f64; SENSORS]);

impl Observation {
    pub fn new(fits: &Fits, energy: f64) -> Self {
        let f = fits.to_array();
        Self([f[0], f[1], f[2], f[3], f[4], f[5], f[6], energy])
    }

    pub fn as_slice(&self) -> &[f64] {
        &self.0
    }

    pub fn energy(&self) -> f64 {
        self.0[7]
    }
}

/// What the simulator knows beyond the observation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Info {
    /// Geometric truth after this step.
    pub geometric_docked: bool,
    /// The fit-based outcome that produced the reward.
    pub outcome: Outcome,
    pub pose: Pose,
    pub station: StationPose,
    pub fits: Fits,
    pub energy: f64,
    /// Steps taken so far in this episode.
    pub steps: u32,
    /// The motion was cut short by a wall (any station's, in a shared
    /// arena) or by another robot's body.
    pub collided: bool,
    /// (phi, distance) actually applied, after clamping and motor noise.
    pub applied: [f64; 2],
}

/// Result of one step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Step {
    pub observation: Observation,
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
    pub info: Info,
}

/// Errors of the environment API.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EnvError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("action must have 2 components (phi, v), got {0}")]
    ActionLength(usize),
    #[error("action component {index} is not finite ({value})")]
    NonFiniteAction { index: usize, value: f64 },
    #[error("the episode has ended; call reset first")]
    EpisodeOver,
    /// Why the draws failed, so that a configuration that rules out every
    /// start says whether room or the view is what is missing.
    #[error(
        "no valid start found in {} attempts: {} found no place for the station, {} put the \
         robot outside the arena, against a wall or with its way in blocked, and {} saw too \
         little of the black back (every black fit below reward.theta_b2 = {})",
        .0.attempts, .0.no_station, .0.blocked, .0.dark, .0.theta_b2
    )]
    NoValidStart(StartFailures),
}

/// A reset's rejected draws, by reason; they add up to `attempts`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StartFailures {
    pub attempts: u32,
    pub no_station: u32,
    pub blocked: u32,
    pub dark: u32,
    pub theta_b2: f64,
}

/// The docking simulator.
#[derive(Debug, Clone)]
pub struct DockingEnv {
    config: SimConfig,
    camera: Camera,
    vision: Vision,
    image: RgbImage,
    rng: ChaCha8Rng,
    world: World,
    pose: Pose,
    steps: u32,
    energy: f64,
    gain: f32,
    fits: Fits,
    done: bool,
    trajectory: Vec<Pose>,
    neighbours: Neighbours,
}

/// The other robots of a shared arena and their stations, which this
/// robot's world holds as walls and bodies (empty for a robot alone).
/// `stations[j]` is the station of the robot at `robots[j]`.
#[derive(Debug, Clone, Default)]
struct Neighbours {
    stations: Vec<StationPose>,
    robots: Vec<Point2<f64>>,
}

impl Neighbours {
    /// Each other robot's straight way from where it stands to its mouth.
    fn ways_in<'a>(&'a self, cfg: &'a SimConfig) -> impl Iterator<Item = Segment> + 'a {
        self.stations.iter().zip(&self.robots).map(|(st, at)| {
            let mouth = st.mouth_centre(cfg.station.side_depth);
            Segment::new(*at, mouth, 0.0, Surface::Grey, Surface::Grey)
        })
    }
}

fn symmetric(rng: &mut ChaCha8Rng, a: f64) -> f64 {
    if a > 0.0 {
        rng.random_range(-a..=a)
    } else {
        0.0
    }
}

impl DockingEnv {
    /// Validates `config` and builds the environment; call [`reset`](Self::reset) next.
    pub fn new(config: SimConfig) -> Result<Self, EnvError> {
        config.validate()?;
        let camera = Camera::new(&config);
        let vision = Vision::new(&config);
        let image = RgbImage::new(camera.width(), camera.height());
        let station = StationPose {
            back_x: config.station.placement_margin,
            back_y: config.arena.depth / 2.0,
            axis_angle: 0.0,
        };
        let world = World::new(&config, station);
        let pose = Pose {
            x: config.arena.width / 2.0,
            y: config.arena.depth / 2.0,
            theta: std::f64::consts::PI,
        };
        Ok(Self {
            camera,
            vision,
            image,
            rng: ChaCha8Rng::seed_from_u64(0),
            world,
            pose,
            steps: 0,
            energy: 1.0,
            gain: 1.0,
            fits: Fits::default(),
            done: true,
            trajectory: Vec::with_capacity(config.episode.max_steps as usize + 1),
            neighbours: Neighbours::default(),
            config,
        })
    }

    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// The true pose (for teachers, plots and tests, not for the learner).
    pub fn pose(&self) -> Pose {
        self.pose
    }

    pub fn station(&self) -> StationPose {
        self.world.station
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn fits(&self) -> Fits {
        self.fits
    }

    pub fn energy(&self) -> f64 {
        self.energy
    }

    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// True after a terminal or truncated step, and before the first reset.
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// Poses of the current episode, start included.
    pub fn trajectory(&self) -> &[Pose] {
        &self.trajectory
    }

    /// The current camera image.
    pub fn render(&self) -> &RgbImage {
        &self.image
    }

    /// The current observation.
    pub fn observation(&self) -> Observation {
        Observation::new(&self.fits, self.energy)
    }

    /// Places the other robots of a shared arena (their centres) and their
    /// stations in this robot's world, from now on: it sees them, bumps
    /// into them, and its next [`reset`](Self::reset) keeps its station and
    /// start clear of them. The current view is not re-rendered; the next
    /// step's is. Empty slices make the robot alone again.
    pub fn set_neighbours(&mut self, stations: &[StationPose], robots: &[Point2<f64>]) {
        self.neighbours = Neighbours {
            stations: stations.to_vec(),
            robots: robots.to_vec(),
        };
        self.world.set_neighbours(&self.config, stations, robots);
    }

    /// The world with `station` as this robot's own, and its neighbours.
    fn world_at(&self, station: StationPose) -> World {
        let mut world = World::new(&self.config, station);
        let n = &self.neighbours;
        if !(n.stations.is_empty() && n.robots.is_empty()) {
            world.set_neighbours(&self.config, &n.stations, &n.robots);
        }
        world
    }

    /// Geometric docking truth for the current pose.
    pub fn geometric_docked(&self) -> bool {
        geometric_docked(&self.config, &self.world.station, &self.pose)
    }

    /// Starts an episode: places the station at random and the robot at
    /// `start`, redrawing until the start is clear of walls and the back is
    /// in view (max black fit >= theta_b2).
    pub fn reset(&mut self, seed: u64, start: Start) -> Result<Observation, EnvError> {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        let jitter = self.config.camera.brightness_jitter;
        self.gain = (1.0 + symmetric(&mut self.rng, jitter)) as f32;
        let max_attempts = self.config.starts.max_attempts;
        // A reset that finds no start leaves the robot as it was (a shared
        // arena's waiting robot stays at its station, where the others see
        // it), not at the last candidate it drew.
        let before = (self.world.clone(), self.pose, self.fits, self.image.clone());
        let mut failed = StartFailures {
            attempts: max_attempts,
            theta_b2: self.config.reward.theta_b2,
            ..StartFailures::default()
        };
        for _ in 0..max_attempts {
            let Some(station) = self.sample_station() else {
                failed.no_station += 1;
                continue;
            };
            let pose = self.sample_start(&station, start);
            let world = self.world_at(station);
            let p = pose.position();
            let clear = self.config.robot.radius + self.config.starts.clearance;
            if !World::in_arena(&self.config, &p)
                || world.clearance(&p) < clear
                || !self.way_in_is_clear(&world, &p)
            {
                failed.blocked += 1;
                continue;
            }
            self.world = world;
            self.pose = pose;
            self.observe_now();
            if self.fits.max_black() < self.config.reward.theta_b2 {
                failed.dark += 1;
                continue;
            }
            self.steps = 0;
            self.energy = 1.0;
            self.done = false;
            self.trajectory.clear();
            self.trajectory.push(pose);
            return Ok(self.observation());
        }
        self.done = true;
        (self.world, self.pose, self.fits, self.image) = before;
        Err(EnvError::NoValidStart(failed))
    }

    /// A station pose inside the arena whose mouth opens onto free floor,
    /// or None if this draw does not fit (the caller counts attempts, so an
    /// impossible configuration ends in an error, not a hang).
    fn sample_station(&mut self) -> Option<StationPose> {
        let cfg = &self.config;
        let station = StationPose {
            back_x: self.rng.random_range(0.0..cfg.arena.width),
            back_y: self.rng.random_range(0.0..cfg.arena.depth),
            axis_angle: self
                .rng
                .random_range(-std::f64::consts::PI..std::f64::consts::PI),
        };
        if !World::station_fits(cfg, &station, cfg.station.placement_margin) {
            return None;
        }
        // The mouth must open onto the arena: the spot right in front of it
        // has room for the robot.
        let front = station.from_frame(StationFrame {
            s: cfg.station.side_depth + 2.0 * cfg.robot.radius,
            l: 0.0,
        });
        let world = self.world_at(station);
        let open = World::in_arena(cfg, &front) && world.clearance(&front) >= cfg.robot.radius;
        (open && self.clear_of_neighbours(&world)).then_some(station)
    }

    /// In a shared arena, a new station keeps a robot's width between its
    /// walls and the other stations', and no other robot stands on its
    /// walls or in its bay.
    fn clear_of_neighbours(&self, world: &World) -> bool {
        let cfg = &self.config;
        let (r, gap) = (cfg.robot.radius, cfg.starts.clearance);
        let apart = 2.0 * r + gap;
        let own = world.own_station_segments();
        let walls_apart = own.iter().all(|s| {
            world
                .other_station_segments()
                .iter()
                .all(|o| segment_distance(s, o) >= apart)
        });
        let half = cfg.station.back_width / 2.0;
        let bay_free = world.bodies.iter().all(|b| {
            let f = world.station.to_frame(&b.centre);
            let in_bay = f.s < cfg.station.side_depth + 2.0 * r && f.l.abs() < half + r + gap;
            !in_bay && own.iter().all(|s| s.distance(&b.centre) >= b.radius + gap)
        });
        walls_apart && bay_free
    }

    /// In a shared arena, a start from which the straight way to the bay's
    /// mouth runs through another station or robot, or that stands in
    /// another robot's straight way to its own mouth, is redrawn: the
    /// robots may get in each other's way later, but no trial begins blocked.
    fn way_in_is_clear(&self, world: &World, start: &Point2<f64>) -> bool {
        let r = self.config.robot.radius;
        let mouth = world.station.mouth_centre(self.config.station.side_depth);
        let way = Segment::new(*start, mouth, 0.0, Surface::Grey, Surface::Grey);
        world
            .other_station_segments()
            .iter()
            .all(|o| segment_distance(&way, o) >= r)
            && world
                .bodies
                .iter()
                .all(|b| way.distance(&b.centre) >= r + b.radius)
            && self
                .neighbours
                .ways_in(&self.config)
                .all(|w| w.distance(start) >= 2.0 * r)
    }

    fn sample_start(&mut self, station: &StationPose, start: Start) -> Pose {
        let st = self.config.starts.clone();
        let (dist, angle, perturbed) = match start {
            Start::Random => (
                self.rng
                    .random_range(st.random_distance_min..=st.random_distance_max),
                symmetric(&mut self.rng, st.random_angle_max),
                false,
            ),
            Start::A => (st.a.0, st.a.1, true),
            Start::B => (st.b.0, st.b.1, true),
            Start::C => (st.c.0, st.c.1, true),
        };
        let depth = self.config.station.side_depth;
        let mut p = station.from_frame(StationFrame {
            s: depth + dist * angle.cos(),
            l: dist * angle.sin(),
        });
        let mut dtheta = 0.0;
        if perturbed {
            p.x += symmetric(&mut self.rng, st.perturb_position);
            p.y += symmetric(&mut self.rng, st.perturb_position);
            dtheta = symmetric(&mut self.rng, st.perturb_heading);
        }
        let to_back = station.back_centre() - p;
        Pose {
            x: p.x,
            y: p.y,
            theta: wrap_angle(to_back.y.atan2(to_back.x) + dtheta),
        }
    }

    /// Renders the camera and computes the fits for the current pose.
    fn observe_now(&mut self) {
        let noise: &mut dyn rand::RngCore = &mut self.rng;
        self.camera.render(
            &self.world,
            &self.pose,
            self.gain,
            Some(noise),
            &mut self.image,
        );
        self.fits = self.vision.fits(&self.image);
    }

    /// Applies `action = [phi (rad), v (cm per step)]`: turn by phi, then
    /// drive v straight ahead, stopping at the first wall contact. Values out
    /// of range are clamped; non-finite values are rejected.
    pub fn step(&mut self, action: &[f64]) -> Result<Step, EnvError> {
        if action.len() != 2 {
            return Err(EnvError::ActionLength(action.len()));
        }
        for (index, &value) in action.iter().enumerate() {
            if !value.is_finite() {
                return Err(EnvError::NonFiniteAction { index, value });
            }
        }
        if self.done {
            return Err(EnvError::EpisodeOver);
        }
        let r = &self.config.robot;
        let (noise, radius) = (r.motor_noise, r.radius);
        let phi = action[0].clamp(-r.phi_max, r.phi_max);
        let v = action[1].clamp(0.0, r.step_max);
        let phi = phi * (1.0 + symmetric(&mut self.rng, noise));
        let v = v * (1.0 + symmetric(&mut self.rng, noise));
        self.pose.theta = wrap_angle(self.pose.theta + phi);
        let dir = heading_vector(self.pose.theta);
        let centre = self.pose.position();
        let travel = self.world.sweep(&centre, &dir, radius, v);
        let moved = centre + dir * travel;
        self.pose.x = moved.x;
        self.pose.y = moved.y;
        self.steps += 1;
        let e = 1.0 - self.steps as f64 * self.config.episode.energy_per_step;
        self.energy = if e < 1e-9 { 0.0 } else { e };
        self.trajectory.push(self.pose);
        self.observe_now();
        let (reward, outcome) = fit_reward(&self.config, &self.fits, self.energy);
        let terminated = outcome.is_terminal();
        let truncated = !terminated && self.steps >= self.config.episode.max_steps;
        self.done = terminated || truncated;
        Ok(Step {
            observation: self.observation(),
            reward,
            terminated,
            truncated,
            info: Info {
                geometric_docked: self.geometric_docked(),
                outcome,
                pose: self.pose,
                station: self.world.station,
                fits: self.fits,
                energy: self.energy,
                steps: self.steps,
                collided: travel < v - 1e-9,
                applied: [phi, travel],
            },
        })
    }
}
