//! Plane geometry of the world: two-faced wall segments, ray casting and
//! the swept-disc collision of the robot.
//!
//! Walls are zero-thickness segments with a surface on each face, so one
//! segment describes, e.g., a side wall's striped inner face and its grey
//! outer face; which face a ray sees follows from the direction it comes
//! from, which gives the bay's self-occlusion for free.

use nalgebra::{Point2, Vector2};

/// What a wall face looks like.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Surface {
    /// Light grey: arena walls and the station's outer faces.
    Grey,
    /// The bay's back.
    Black,
    /// Green vertical stripes alternating with white.
    GreenStripes,
    /// Red vertical stripes alternating with white.
    RedStripes,
    /// Another robot's body in a shared arena: a mid grey-blue shell,
    /// neither dark enough for the black mask nor red or green enough for
    /// the colour masks.
    Body,
}

/// A wall segment from `a` to `b`, `height` tall, with a surface on each face.
/// `left` is the face on the side of the normal `rot90ccw(b - a)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    pub a: Point2<f64>,
    pub b: Point2<f64>,
    pub height: f64,
    pub left: Surface,
    pub right: Surface,
}

/// A ray's hit on a segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance along the (unit) ray.
    pub t: f64,
    /// Distance from the segment's start `a` to the hit point.
    pub along: f64,
    /// The face that was seen.
    pub surface: Surface,
}

/// 2-D cross product (z component).
#[inline]
pub fn cross(u: &Vector2<f64>, v: &Vector2<f64>) -> f64 {
    u.x * v.y - u.y * v.x
}

/// `v` rotated by +90 degrees.
#[inline]
pub fn rot90(v: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-v.y, v.x)
}

/// Unit vector of heading `theta` (counter-clockwise from +x).
#[inline]
pub fn heading_vector(theta: f64) -> Vector2<f64> {
    Vector2::new(theta.cos(), theta.sin())
}

/// Wraps an angle into (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let mut r = a.rem_euclid(two_pi);
    if r > std::f64::consts::PI {
        r -= two_pi;
    }
    r
}

impl Segment {
    pub fn new(a: Point2<f64>, b: Point2<f64>, height: f64, left: Surface, right: Surface) -> Self {
        Self {
            a,
            b,
            height,
            left,
            right,
        }
    }

    /// Where the unit ray `origin + t * dir` (t > 0) meets this segment.
    #[inline]
    pub fn ray_hit(&self, origin: &Point2<f64>, dir: &Vector2<f64>) -> Option<Hit> {
        let e = self.b - self.a;
        let denom = cross(dir, &e);
        if denom.abs() < 1e-12 {
            return None;
        }
        let ao = self.a - origin;
        let t = cross(&ao, &e) / denom;
        let s = cross(&ao, dir) / denom;
        if t <= 1e-9 || !(0.0..=1.0).contains(&s) {
            return None;
        }
        // The left face's normal is rot90(e); a ray moving against it sees it.
        let surface = if dir.dot(&rot90(&e)) < 0.0 {
            self.left
        } else {
            self.right
        };
        Some(Hit {
            t,
            along: s * e.norm(),
            surface,
        })
    }

    /// Shortest distance from `p` to the segment.
    pub fn distance(&self, p: &Point2<f64>) -> f64 {
        let e = self.b - self.a;
        let len2 = e.norm_squared();
        let s = if len2 > 0.0 {
            ((p - self.a).dot(&e) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (p - (self.a + e * s)).norm()
    }

    /// Distance a disc of radius `r` centred at `c` can travel along unit
    /// `dir` before touching this segment (`f64::INFINITY` if never).
    /// A disc already touching or overlapping and moving inwards gets 0.
    pub fn disc_travel(&self, c: &Point2<f64>, dir: &Vector2<f64>, r: f64) -> f64 {
        let mut best = f64::INFINITY;
        let e = self.b - self.a;
        let len = e.norm();
        if len > 0.0 {
            let eu = e / len;
            let n = rot90(&eu);
            let d0 = (c - self.a).dot(&n);
            let rate = dir.dot(&n);
            // Moving towards the line from the side we are on.
            if d0 * rate < 0.0 {
                let t = ((d0.abs() - r) / rate.abs()).max(0.0);
                let centre = c + dir * t;
                let along = (centre - self.a).dot(&eu);
                if (0.0..=len).contains(&along) {
                    best = best.min(t);
                }
            } else if d0.abs() < r && rate == 0.0 {
                // Parallel and overlapping: handled by the end caps below.
            }
        }
        for p in [self.a, self.b] {
            best = best.min(circle_travel(c, dir, &p, r));
        }
        best
    }
}

/// Distance along unit `dir` from `c` until a disc of radius `r` touches the
/// point `p`; 0 if already within `r` and approaching.
pub fn circle_travel(c: &Point2<f64>, dir: &Vector2<f64>, p: &Point2<f64>, r: f64) -> f64 {
    let m = c - p;
    let b = m.dot(dir);
    let cc = m.norm_squared() - r * r;
    if cc <= 0.0 {
        // Touching or inside: blocked only when moving closer.
        return if b < 0.0 { 0.0 } else { f64::INFINITY };
    }
    if b >= 0.0 {
        return f64::INFINITY;
    }
    let disc = b * b - cc;
    if disc < 0.0 {
        return f64::INFINITY;
    }
    -b - disc.sqrt()
}

/// Distance along unit `dir` from `origin` to the first point of the circle
/// (`centre`, `radius`), if the ray meets it ahead of the origin.
pub fn ray_circle(
    origin: &Point2<f64>,
    dir: &Vector2<f64>,
    centre: &Point2<f64>,
    radius: f64,
) -> Option<f64> {
    let m = origin - centre;
    let b = m.dot(dir);
    let c = m.norm_squared() - radius * radius;
    let disc = b * b - c;
    if disc < 0.0 {
        return None;
    }
    let root = disc.sqrt();
    // The near root, or the far one if the origin is inside the circle.
    [-b - root, -b + root].into_iter().find(|&t| t > 1e-9)
}

/// Smallest distance between two segments (0 if they cross).
pub fn segment_distance(s: &Segment, o: &Segment) -> f64 {
    let (e, f) = (s.b - s.a, o.b - o.a);
    let d1 = cross(&e, &(o.a - s.a));
    let d2 = cross(&e, &(o.b - s.a));
    let d3 = cross(&f, &(s.a - o.a));
    let d4 = cross(&f, &(s.b - o.a));
    if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
        return 0.0;
    }
    s.distance(&o.a)
        .min(s.distance(&o.b))
        .min(o.distance(&s.a))
        .min(o.distance(&s.b))
}

/// A hair of skin added to a moving disc's radius, so that rounding never
/// places it inside a wall or another body.
pub const CONTACT_SKIN: f64 = 1e-7;

/// Moves a disc from `c` by up to `dist` along unit `dir`, stopping at the
/// first contact with any segment. Returns the distance actually travelled.
pub fn sweep_disc(
    segments: &[Segment],
    c: &Point2<f64>,
    dir: &Vector2<f64>,
    r: f64,
    dist: f64,
) -> f64 {
    let mut travel = dist;
    for s in segments {
        let t = s.disc_travel(c, dir, r + CONTACT_SKIN);
        if t < travel {
            travel = t;
        }
    }
    travel.max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wall() -> Segment {
        Segment::new(
            Point2::new(0.0, 0.0),
            Point2::new(10.0, 0.0),
            1.0,
            Surface::Grey,
            Surface::Black,
        )
    }

    #[test]
    fn ray_hits_the_face_it_approaches() {
        let w = wall();
        // Left face normal is +y (rot90 of +x).
        let from_above = w
            .ray_hit(&Point2::new(3.0, 5.0), &Vector2::new(0.0, -1.0))
            .unwrap();
        assert!((from_above.t - 5.0).abs() < 1e-12);
        assert!((from_above.along - 3.0).abs() < 1e-12);
        assert_eq!(from_above.surface, Surface::Grey);
        let from_below = w
            .ray_hit(&Point2::new(3.0, -2.0), &Vector2::new(0.0, 1.0))
            .unwrap();
        assert_eq!(from_below.surface, Surface::Black);
        assert!(w
            .ray_hit(&Point2::new(11.0, 5.0), &Vector2::new(0.0, -1.0))
            .is_none());
        assert!(w
            .ray_hit(&Point2::new(3.0, 5.0), &Vector2::new(0.0, 1.0))
            .is_none());
    }

    #[test]
    fn disc_stops_at_contact_with_face_and_end() {
        let w = wall();
        let t = w.disc_travel(&Point2::new(5.0, 5.0), &Vector2::new(0.0, -1.0), 1.0);
        assert!((t - 4.0).abs() < 1e-12);
        // Towards the end cap at (10, 0) from the right.
        let t = w.disc_travel(&Point2::new(15.0, 0.0), &Vector2::new(-1.0, 0.0), 1.0);
        assert!((t - 4.0).abs() < 1e-12);
        // Moving away is free.
        let t = w.disc_travel(&Point2::new(5.0, 5.0), &Vector2::new(0.0, 1.0), 1.0);
        assert!(t.is_infinite());
        let segs = [w];
        let d = sweep_disc(
            &segs,
            &Point2::new(5.0, 2.0),
            &Vector2::new(0.0, -1.0),
            1.0,
            4.0,
        );
        assert!((d - 1.0).abs() < 1e-6);
        let p = Point2::new(5.0, 2.0) + Vector2::new(0.0, -1.0) * d;
        assert!(w.distance(&p) >= 1.0);
    }

    #[test]
    fn wrap_angle_range() {
        assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-12);
    }
}
