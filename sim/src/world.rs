//! The arena and the U-shaped docking station, and the station's own frame.
//!
//! Kept apart from the camera and the dynamics so that the ground truth
//! (where the bay is, whether the robot is docked) has a single definition
//! shared by the renderer, the reward and the teacher.

use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};

use crate::config::SimConfig;
use crate::geometry::{circle_travel, rot90, sweep_disc, Segment, Surface, CONTACT_SKIN};

/// A robot pose: centre and heading (rad, counter-clockwise from +x).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub x: f64,
    pub y: f64,
    pub theta: f64,
}

impl Pose {
    pub fn position(&self) -> Point2<f64> {
        Point2::new(self.x, self.y)
    }
}

/// Where the station stands: the centre of its black back and the unit
/// axis `u` pointing out of the bay, towards an approaching robot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StationPose {
    pub back_x: f64,
    pub back_y: f64,
    /// Direction of the axis out of the bay (rad).
    pub axis_angle: f64,
}

/// A point in the station's frame: `s` along the axis out of the bay from
/// the back, `l` lateral (positive towards `rot90(u)`, which is the robot's
/// right when it faces the back).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StationFrame {
    pub s: f64,
    pub l: f64,
}

impl StationPose {
    pub fn back_centre(&self) -> Point2<f64> {
        Point2::new(self.back_x, self.back_y)
    }

    /// Unit axis out of the bay.
    pub fn axis(&self) -> Vector2<f64> {
        Vector2::new(self.axis_angle.cos(), self.axis_angle.sin())
    }

    /// Unit lateral `rot90(u)`.
    pub fn lateral(&self) -> Vector2<f64> {
        rot90(&self.axis())
    }

    /// Centre of the mouth, `side_depth` out from the back.
    pub fn mouth_centre(&self, side_depth: f64) -> Point2<f64> {
        self.back_centre() + self.axis() * side_depth
    }

    pub fn to_frame(&self, p: &Point2<f64>) -> StationFrame {
        let d = p - self.back_centre();
        StationFrame {
            s: d.dot(&self.axis()),
            l: d.dot(&self.lateral()),
        }
    }

    pub fn from_frame(&self, f: StationFrame) -> Point2<f64> {
        self.back_centre() + self.axis() * f.s + self.lateral() * f.l
    }

    /// The heading that faces the back, i.e. along `-u`.
    pub fn facing_back(&self) -> f64 {
        crate::geometry::wrap_angle(self.axis_angle + std::f64::consts::PI)
    }
}

/// Another robot, as this robot's camera and bumper meet it: an upright
/// cylinder.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    pub centre: Point2<f64>,
    pub radius: f64,
    pub height: f64,
}

/// All wall segments of one episode's world, and the other robots in it.
#[derive(Debug, Clone)]
pub struct World {
    pub station: StationPose,
    /// Arena walls first, then the station's back, right and left walls,
    /// then (in a shared arena) the other robots' stations, three walls each.
    pub segments: Vec<Segment>,
    /// The other robots in a shared arena (empty for a robot alone).
    pub bodies: Vec<Body>,
}

/// Index of the station's back wall in [`World::segments`].
pub const BACK_SEGMENT: usize = 4;

/// Arena walls and one station.
const OWN_SEGMENTS: usize = 7;

impl World {
    pub fn new(config: &SimConfig, station: StationPose) -> Self {
        let mut segments = Vec::with_capacity(OWN_SEGMENTS);
        let (w, d, h) = (
            config.arena.width,
            config.arena.depth,
            config.arena.wall_height,
        );
        let corners = [
            Point2::new(0.0, 0.0),
            Point2::new(w, 0.0),
            Point2::new(w, d),
            Point2::new(0.0, d),
        ];
        for i in 0..4 {
            segments.push(Segment::new(
                corners[i],
                corners[(i + 1) % 4],
                h,
                Surface::Grey,
                Surface::Grey,
            ));
        }
        segments.extend(station_segments(config, &station));
        Self {
            station,
            segments,
            bodies: Vec::new(),
        }
    }

    /// Puts the other robots of a shared arena, and their stations, into
    /// this robot's world (replacing any earlier ones). Their stations are
    /// walls like its own, which it sees and bumps into; their bodies are
    /// cylinders of `config.robot.radius` and `config.robot.height`.
    pub fn set_neighbours(
        &mut self,
        config: &SimConfig,
        stations: &[StationPose],
        robots: &[Point2<f64>],
    ) {
        self.segments.truncate(OWN_SEGMENTS);
        for st in stations {
            self.segments.extend(station_segments(config, st));
        }
        self.bodies.clear();
        self.bodies.extend(robots.iter().map(|&centre| Body {
            centre,
            radius: config.robot.radius,
            height: config.robot.height,
        }));
    }

    /// The walls of this robot's own station (back, right, left).
    pub fn own_station_segments(&self) -> &[Segment] {
        &self.segments[BACK_SEGMENT..OWN_SEGMENTS]
    }

    /// The walls of the other robots' stations.
    pub fn other_station_segments(&self) -> &[Segment] {
        &self.segments[OWN_SEGMENTS..]
    }

    /// How far a disc of radius `r` at `c` moves along unit `dir`, up to
    /// `dist`, before it touches a wall or another robot.
    pub fn sweep(&self, c: &Point2<f64>, dir: &Vector2<f64>, r: f64, dist: f64) -> f64 {
        let walls = sweep_disc(&self.segments, c, dir, r, dist);
        self.bodies
            .iter()
            .map(|b| circle_travel(c, dir, &b.centre, r + b.radius + CONTACT_SKIN))
            .fold(walls, f64::min)
            .max(0.0)
    }

    /// True if every corner of the station is inside the arena with `margin`.
    pub fn station_fits(config: &SimConfig, station: &StationPose, margin: f64) -> bool {
        let st = &config.station;
        let half = st.back_width / 2.0;
        [
            StationFrame { s: 0.0, l: -half },
            StationFrame { s: 0.0, l: half },
            StationFrame {
                s: st.side_depth,
                l: -half,
            },
            StationFrame {
                s: st.side_depth,
                l: half,
            },
        ]
        .iter()
        .all(|f| {
            let p = station.from_frame(*f);
            p.x >= margin
                && p.y >= margin
                && p.x <= config.arena.width - margin
                && p.y <= config.arena.depth - margin
        })
    }

    /// Smallest distance from `p` to any wall or other robot's body.
    pub fn clearance(&self, p: &Point2<f64>) -> f64 {
        let walls = self
            .segments
            .iter()
            .map(|s| s.distance(p))
            .fold(f64::INFINITY, f64::min);
        self.bodies
            .iter()
            .map(|b| (p - b.centre).norm() - b.radius)
            .fold(walls, f64::min)
    }

    /// True if `p` is strictly inside the arena rectangle.
    pub fn in_arena(config: &SimConfig, p: &Point2<f64>) -> bool {
        p.x > 0.0 && p.y > 0.0 && p.x < config.arena.width && p.y < config.arena.depth
    }
}

/// The back, right and left walls of the U-shaped bay at `station`.
fn station_segments(config: &SimConfig, station: &StationPose) -> [Segment; 3] {
    let st = &config.station;
    let c = station.back_centre();
    let u = station.axis();
    let lat = station.lateral();
    let half = st.back_width / 2.0;
    [
        // Back: a -> b along +lat; its left normal is -u (outside, grey),
        // its right face looks into the bay (black).
        Segment::new(
            c - lat * half,
            c + lat * half,
            st.height,
            Surface::Grey,
            Surface::Black,
        ),
        // Side wall at +lat (the approaching robot's right): along +u, left
        // normal +lat points outwards (grey), inner face red.
        Segment::new(
            c + lat * half,
            c + lat * half + u * st.side_depth,
            st.height,
            Surface::Grey,
            Surface::RedStripes,
        ),
        // Side wall at -lat (the robot's left): left normal +lat points into
        // the bay (green), outer face grey.
        Segment::new(
            c - lat * half,
            c - lat * half + u * st.side_depth,
            st.height,
            Surface::GreenStripes,
            Surface::Grey,
        ),
    ]
}
