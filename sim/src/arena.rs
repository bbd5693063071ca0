//! Several robots in one arena, each with its own docking station.
//!
//! Each robot is a [`DockingEnv`] of its own (its own episode, energy,
//! noise stream and station), and before it moves or starts an episode
//! the arena puts the others into its world: their stations become walls
//! it sees and bumps into, their bodies cylinders in its camera and in its
//! way. Robots take turns, so each one sees and meets the arena as it is
//! at its own step; two robots can never overlap, since every move is
//! swept against the others' current positions.

use nalgebra::Point2;

use crate::config::SimConfig;
use crate::env::{DockingEnv, EnvError, Observation, Start, Step};
use crate::experiment::episode_seed;
use crate::world::StationPose;

/// Fixed layouts [`SharedArena::room`] tries: enough to catch a team that
/// misses in one layout in twenty ((19/20)^100 < 0.6 %); a third robot in
/// the default arena misses in about one in five.
const ROOM_LAYOUTS: u64 = 100;

/// Robots sharing one arena.
#[derive(Debug, Clone)]
pub struct SharedArena {
    robots: Vec<DockingEnv>,
    /// Whether each robot has been placed by a first reset; robots not yet
    /// placed are not in anyone's way.
    placed: Vec<bool>,
    /// False for [`SharedArena::separate`]: each robot alone in a copy.
    together: bool,
}

impl SharedArena {
    /// `robots` robots, none placed yet: call [`reset`](Self::reset) for
    /// each next.
    pub fn new(config: SimConfig, robots: usize) -> Result<Self, EnvError> {
        let env = DockingEnv::new(config)?;
        Ok(Self {
            robots: vec![env; robots],
            placed: vec![false; robots],
            together: true,
        })
    }

    /// The control arm: each robot alone in its own copy of the arena,
    /// with the same interface (a robot alone is exactly a [`DockingEnv`]).
    pub fn separate(config: SimConfig, robots: usize) -> Result<Self, EnvError> {
        Ok(Self {
            together: false,
            ..Self::new(config, robots)?
        })
    }

    /// How many robots, up to `most`, one arena has room for at `config`:
    /// the most that can be placed one after another, each station and
    /// start clear of the others', in every one of [`ROOM_LAYOUTS`] fixed
    /// layouts. Room is what limits a team in one arena: every reset draws
    /// a station and a start 15-40 cm (`starts.random_distance_*`) from its
    /// mouth clear of the other robots, their stations and their ways in,
    /// and gives up after `starts.max_attempts` draws. In the default
    /// 60 x 30 cm arena two robots always find room; a third finds none in
    /// about a fifth of the layouts, and in a few percent of its resets
    /// while the others are out in the arena.
    pub fn room(config: &SimConfig, most: usize) -> Result<usize, EnvError> {
        let mut fits = most;
        for layout in 0..ROOM_LAYOUTS {
            if fits == 0 {
                break;
            }
            let mut arena = SharedArena::new(config.clone(), fits)?;
            for r in 0..fits {
                match arena.reset(r, episode_seed(layout, 400 + r as u64, 0), Start::Random) {
                    Ok(_) => {}
                    Err(EnvError::NoValidStart(_)) => {
                        fits = r;
                        break;
                    }
                    Err(e) => return Err(e),
                }
            }
        }
        Ok(fits)
    }

    pub fn len(&self) -> usize {
        self.robots.len()
    }

    pub fn is_empty(&self) -> bool {
        self.robots.is_empty()
    }

    /// Robot `i`'s environment (its pose, station, view, trajectory).
    pub fn robot(&self, i: usize) -> &DockingEnv {
        &self.robots[i]
    }

    /// Starts robot `i`'s next episode: its new station and start are drawn
    /// clear of the other robots and their stations, which stay as they are.
    pub fn reset(&mut self, i: usize, seed: u64, start: Start) -> Result<Observation, EnvError> {
        self.meet_the_others(i);
        let x = self.robots[i].reset(seed, start)?;
        self.placed[i] = true;
        Ok(x)
    }

    /// Robot `i` acts, in the arena as the others leave it now.
    pub fn step(&mut self, i: usize, action: &[f64]) -> Result<Step, EnvError> {
        self.meet_the_others(i);
        self.robots[i].step(action)
    }

    /// Puts every other placed robot and its station into robot `i`'s world.
    fn meet_the_others(&mut self, i: usize) {
        if !self.together {
            return;
        }
        let others = || (0..self.robots.len()).filter(|&j| j != i && self.placed[j]);
        let stations: Vec<StationPose> = others().map(|j| self.robots[j].station()).collect();
        let bodies: Vec<Point2<f64>> = others().map(|j| self.robots[j].pose().position()).collect();
        self.robots[i].set_neighbours(&stations, &bodies);
    }
}
