//! The on-board colour camera, rendered by per-column ray casting.
//!
//! One ray per image column is cast against every wall segment; each hit's
//! wall is drawn between its projected top and bottom rows, far hits first
//! so that nearer walls occlude farther ones (a taller arena wall can still
//! show above the lower station). This is cheap (a few hundred ray/segment
//! tests per frame) and reproduces what the fits need: the apparent size,
//! position and colour of the bay's faces, including the bay's occlusion of
//! its own back from steep angles.

use rand::RngCore;

use crate::config::SimConfig;
use crate::geometry::{heading_vector, ray_circle, Hit, Surface};
use crate::world::{Pose, World};

/// A linear RGB image, intensities in [0, 1], row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct RgbImage {
    pub width: usize,
    pub height: usize,
    pub data: Vec<[f32; 3]>,
}

impl RgbImage {
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            data: vec![[0.0; 3]; width * height],
        }
    }

    #[inline]
    pub fn pixel(&self, x: usize, y: usize) -> [f32; 3] {
        self.data[y * self.width + x]
    }

    /// 8-bit RGB bytes, row-major, for writing image files.
    pub fn to_rgb8(&self) -> Vec<u8> {
        self.data
            .iter()
            .flat_map(|p| p.map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8))
            .collect()
    }
}

/// Surface colours. Chosen so that the opponent channels separate them:
/// black is the only dark surface, red and green the only ones with a
/// strong red-green component.
pub mod palette {
    pub const GREY: [f32; 3] = [0.78, 0.78, 0.78];
    pub const BLACK: [f32; 3] = [0.05, 0.05, 0.05];
    pub const GREEN: [f32; 3] = [0.10, 0.75, 0.15];
    pub const RED: [f32; 3] = [0.85, 0.10, 0.10];
    pub const WHITE: [f32; 3] = [0.95, 0.95, 0.95];
    pub const FLOOR: [f32; 3] = [0.55, 0.50, 0.42];
    pub const BACKGROUND: [f32; 3] = [0.92, 0.93, 0.96];
    /// Another robot: BW 0.5 and |RG| 0.05, so no mask takes it.
    pub const BODY: [f32; 3] = [0.45, 0.50, 0.60];
}

/// At most this many walls and bodies are drawn per column (4 arena walls
/// and 3 per station, plus other robots in a shared arena; a ray meets at
/// most two walls of a bay). Beyond this the farthest hits are dropped:
/// the nearest hide them anyway.
const MAX_HITS: usize = 16;

/// Adds a hit to a column's list, or, when the list is full, puts it in
/// the place of the farthest one if it is nearer.
fn keep_nearest(hits: &mut [(Hit, f64); MAX_HITS], n: &mut usize, hit: (Hit, f64)) {
    if *n < MAX_HITS {
        hits[*n] = hit;
        *n += 1;
        return;
    }
    let far = (1..MAX_HITS).fold(0, |f, i| if hits[i].0.t > hits[f].0.t { i } else { f });
    if hit.0.t < hits[far].0.t {
        hits[far] = hit;
    }
}

/// Precomputed projection for one camera configuration.
#[derive(Debug, Clone)]
pub struct Camera {
    width: usize,
    height: usize,
    /// Focal length in pixels (square pixels).
    focal: f64,
    /// Row of the horizon.
    cy: f64,
    /// Per column: (cos, sin) of the angle from the optical axis,
    /// positive to the right (clockwise).
    columns: Vec<(f64, f64)>,
    cam_height: f64,
    forward_offset: f64,
    stripe_half: f64,
    pixel_noise: f32,
}

impl Camera {
    pub fn new(config: &SimConfig) -> Self {
        let c = &config.camera;
        let focal = (c.width_px as f64 / 2.0) / (c.hfov / 2.0).tan();
        let columns = (0..c.width_px)
            .map(|x| {
                let a = ((x as f64 + 0.5 - c.width_px as f64 / 2.0) / focal).atan();
                (a.cos(), a.sin())
            })
            .collect();
        Self {
            width: c.width_px,
            height: c.height_px,
            focal,
            cy: c.height_px as f64 / 2.0,
            columns,
            cam_height: c.height,
            forward_offset: c.forward_offset,
            stripe_half: config.station.stripe_period / 2.0,
            pixel_noise: c.pixel_noise as f32,
        }
    }

    pub fn width(&self) -> usize {
        self.width
    }

    pub fn height(&self) -> usize {
        self.height
    }

    /// Renders the view from `pose` into `image` (which must have the
    /// camera's size), applying `gain` and, if `rng` is given, pixel noise.
    pub fn render(
        &self,
        world: &World,
        pose: &Pose,
        gain: f32,
        rng: Option<&mut dyn RngCore>,
        image: &mut RgbImage,
    ) {
        assert_eq!((image.width, image.height), (self.width, self.height));
        let h = heading_vector(pose.theta);
        let origin = pose.position() + h * self.forward_offset;
        let horizon = (self.cy.ceil() as usize).min(self.height);
        let mut hits: [(Hit, f64); MAX_HITS] = [(
            Hit {
                t: 0.0,
                along: 0.0,
                surface: Surface::Grey,
            },
            0.0,
        ); MAX_HITS];
        for (x, &(ca, sa)) in self.columns.iter().enumerate() {
            // Rotate the heading clockwise by the column angle.
            let dir = nalgebra::Vector2::new(h.x * ca + h.y * sa, h.y * ca - h.x * sa);
            let mut n = 0;
            for seg in &world.segments {
                if let Some(hit) = seg.ray_hit(&origin, &dir) {
                    keep_nearest(&mut hits, &mut n, (hit, seg.height));
                }
            }
            for body in &world.bodies {
                if let Some(t) = ray_circle(&origin, &dir, &body.centre, body.radius) {
                    let hit = Hit {
                        t,
                        along: 0.0,
                        surface: Surface::Body,
                    };
                    keep_nearest(&mut hits, &mut n, (hit, body.height));
                }
            }
            // Far to near (insertion sort on a handful of hits).
            for i in 1..n {
                let mut j = i;
                while j > 0 && hits[j - 1].0.t < hits[j].0.t {
                    hits.swap(j - 1, j);
                    j -= 1;
                }
            }
            for y in 0..horizon {
                image.data[y * self.width + x] = palette::BACKGROUND;
            }
            for y in horizon..self.height {
                image.data[y * self.width + x] = palette::FLOOR;
            }
            for &(hit, wall_height) in &hits[..n] {
                let z = (hit.t * ca).max(1e-3);
                let top = self.cy - self.focal * (wall_height - self.cam_height) / z;
                let bot = self.cy + self.focal * self.cam_height / z;
                let r0 = (top - 0.5).ceil().clamp(0.0, self.height as f64) as usize;
                let r1 = (bot - 0.5).ceil().clamp(0.0, self.height as f64) as usize;
                let colour = self.surface_colour(hit.surface, hit.along);
                for y in r0..r1 {
                    image.data[y * self.width + x] = colour;
                }
            }
        }
        self.post_process(gain, rng, image);
    }

    fn surface_colour(&self, surface: Surface, along: f64) -> [f32; 3] {
        let stripe = || ((along / self.stripe_half).floor() as i64) & 1 == 0;
        match surface {
            Surface::Grey => palette::GREY,
            Surface::Black => palette::BLACK,
            Surface::Body => palette::BODY,
            Surface::GreenStripes => {
                if stripe() {
                    palette::GREEN
                } else {
                    palette::WHITE
                }
            }
            Surface::RedStripes => {
                if stripe() {
                    palette::RED
                } else {
                    palette::WHITE
                }
            }
        }
    }

    /// Brightness gain, then uniform noise, then clipping to [0, 1] as a
    /// real sensor would.
    ///
    /// The noise comes from a SplitMix64 stream keyed by one draw from the
    /// episode's generator per frame: just as deterministic, but about ten
    /// times cheaper than drawing all 9216 values from ChaCha8, which
    /// would otherwise dominate the step cost. Its quality is ample for
    /// sensor noise.
    fn post_process(&self, gain: f32, rng: Option<&mut dyn RngCore>, image: &mut RgbImage) {
        match rng {
            Some(rng) if self.pixel_noise > 0.0 => {
                let mut noise = SplitMix64(rng.next_u64());
                let scale = 2.0 * self.pixel_noise / 65535.0;
                let offset = self.pixel_noise;
                for p in image.data.iter_mut() {
                    let mut bits = noise.next();
                    for c in p.iter_mut() {
                        let u = (bits & 0xffff) as f32;
                        bits >>= 16;
                        *c = (*c * gain + (u * scale - offset)).clamp(0.0, 1.0);
                    }
                }
            }
            _ => {
                for p in image.data.iter_mut() {
                    for c in p.iter_mut() {
                        *c = (*c * gain).clamp(0.0, 1.0);
                    }
                }
            }
        }
    }
}

/// SplitMix64 (Steele, Lea, Flood 2014): a tiny, fast, well-mixed stream.
struct SplitMix64(u64);

impl SplitMix64 {
    #[inline]
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Segment;
    use crate::world::{Body, StationPose};
    use nalgebra::Point2;

    /// A robot right in front of the camera is seen even when the column
    /// also crosses more walls than it keeps (a crowded shared arena): the
    /// farthest walls are the ones dropped.
    #[test]
    fn a_near_body_is_seen_behind_more_walls_than_a_column_keeps() {
        let cfg = SimConfig::default();
        let station = StationPose {
            back_x: 10.0,
            back_y: 10.0,
            axis_angle: 0.0,
        };
        let mut world = World::new(&cfg, station);
        world.segments.clear();
        for i in 0..2 * MAX_HITS {
            let x = 40.0 + i as f64;
            world.segments.push(Segment::new(
                Point2::new(x, -50.0),
                Point2::new(x, 50.0),
                10.0,
                Surface::Black,
                Surface::Black,
            ));
        }
        world.bodies.push(Body {
            centre: Point2::new(15.0, 0.0),
            radius: 3.0,
            height: 20.0,
        });
        let camera = Camera::new(&cfg);
        let mut image = RgbImage::new(camera.width(), camera.height());
        let pose = Pose {
            x: 0.0,
            y: 0.0,
            theta: 0.0,
        };
        camera.render(&world, &pose, 1.0, None, &mut image);
        let (x, y) = (camera.width() / 2, camera.height() / 2);
        assert_eq!(image.data[y * camera.width() + x], palette::BODY);
    }
}
