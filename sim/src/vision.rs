//! The paper's preprocessing: opponent colours, image reduction, threshold
//! masks and the seven receptive-field fits.
//!
//! No explicit angle or distance is computed: each fit is a Gaussian-weighted
//! sum of a mask over the whole reduced image, the weights normalised to sum
//! to 1, so a fit is the weighted fraction of its field covered by the mask
//! and lies in [0, 1]. The black fields are tall (the back straddles the
//! horizon and grows both up and down as the robot closes in), so b_c keeps
//! growing until the back fills the view just inside the mouth; that makes
//! `b_c > theta_b1` a usable docking test. Their narrow width makes b_l,
//! b_c and b_r tell where the back is. The coverage is finally raised to
//! `fit_exponent` (0.5 by default) for contrast at a distance: b_c straight
//! ahead at 30 cm is 0.32 instead of 0.10, and ordering is unchanged.

use serde::{Deserialize, Serialize};

use crate::camera::RgbImage;
use crate::config::SimConfig;

/// The seven fit values, each in [0, 1].
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Fits {
    pub b_l: f64,
    pub b_c: f64,
    pub b_r: f64,
    pub r_l: f64,
    pub r_r: f64,
    pub g_l: f64,
    pub g_r: f64,
}

impl Fits {
    /// In the observation's order (b_l, b_c, b_r, r_l, r_r, g_l, g_r).
    pub fn to_array(&self) -> [f64; 7] {
        [
            self.b_l, self.b_c, self.b_r, self.r_l, self.r_r, self.g_l, self.g_r,
        ]
    }

    pub fn max_black(&self) -> f64 {
        self.b_l.max(self.b_c).max(self.b_r)
    }

    pub fn max_colour(&self) -> f64 {
        self.r_l.max(self.r_r).max(self.g_l).max(self.g_r)
    }
}

/// Opponent colours of one pixel (paper's Fig. 3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Opponent {
    /// R - G
    pub rg: f32,
    /// (R + G) / 2 - B
    pub yb: f32,
    /// (R + G + B) / 3
    pub bw: f32,
}

#[inline]
pub fn opponent(p: [f32; 3]) -> Opponent {
    Opponent {
        rg: p[0] - p[1],
        yb: 0.5 * (p[0] + p[1]) - p[2],
        bw: (p[0] + p[1] + p[2]) / 3.0,
    }
}

/// Mask bits of a reduced pixel.
pub const MASK_BLACK: u8 = 1;
pub const MASK_RED: u8 = 2;
pub const MASK_GREEN: u8 = 4;

/// Preprocessing state: the receptive-field weights and reusable buffers,
/// so computing fits allocates nothing.
#[derive(Debug, Clone)]
pub struct Vision {
    width: usize,
    height: usize,
    theta_black: f32,
    theta_red: f32,
    theta_green: f32,
    /// Per reduced pixel: weights of (b_l, b_c, b_r, r_l, r_r, g_l, g_r).
    weights: Vec<[f32; 7]>,
    exponent: f64,
    masks: Vec<u8>,
}

fn gaussian_field(w: usize, h: usize, cx: f64, cy: f64, sx: f64, sy: f64) -> Vec<f64> {
    let (cx, cy, sx, sy) = (cx * w as f64, cy * h as f64, sx * w as f64, sy * h as f64);
    let mut v: Vec<f64> = (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f64 + 0.5, (i / w) as f64 + 0.5);
            -0.5 * (((x - cx) / sx).powi(2) + ((y - cy) / sy).powi(2))
        })
        .collect();
    // Relative to the largest exponent, so a narrow field far from every
    // pixel centre still weighs its nearest pixel 1 instead of underflowing
    // to 0 everywhere (and 0 / 0 after the normalisation).
    let top = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    v.iter_mut().for_each(|e| *e = (*e - top).exp());
    let sum: f64 = v.iter().sum();
    v.iter_mut().for_each(|x| *x /= sum);
    v
}

impl Vision {
    pub fn new(config: &SimConfig) -> Self {
        let v = &config.vision;
        let width = config.camera.width_px / 2;
        let height = config.camera.height_px / 2;
        let fields = [
            (0.5 - v.black_side_offset, v.black_sigma_x, v.black_sigma_y),
            (0.5, v.black_sigma_x, v.black_sigma_y),
            (0.5 + v.black_side_offset, v.black_sigma_x, v.black_sigma_y),
            (0.5 - v.colour_offset, v.colour_sigma_x, v.colour_sigma_y),
            (0.5 + v.colour_offset, v.colour_sigma_x, v.colour_sigma_y),
            (0.5 - v.colour_offset, v.colour_sigma_x, v.colour_sigma_y),
            (0.5 + v.colour_offset, v.colour_sigma_x, v.colour_sigma_y),
        ]
        .map(|(cx, sx, sy)| gaussian_field(width, height, cx, 0.5, sx, sy));
        let weights = (0..width * height)
            .map(|i| std::array::from_fn(|k| fields[k][i] as f32))
            .collect();
        Self {
            width,
            height,
            theta_black: v.theta_black as f32,
            theta_red: v.theta_red as f32,
            theta_green: v.theta_green as f32,
            weights,
            exponent: v.fit_exponent,
            masks: vec![0; width * height],
        }
    }

    /// Size of the reduced image.
    pub fn reduced_size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// The masks of the last [`Vision::fits`] call, one byte per reduced
    /// pixel, bits [`MASK_BLACK`], [`MASK_RED`], [`MASK_GREEN`].
    pub fn masks(&self) -> &[u8] {
        &self.masks
    }

    /// Reduces `image` 2x2, thresholds it and returns the seven fits.
    pub fn fits(&mut self, image: &RgbImage) -> Fits {
        assert_eq!(
            (image.width, image.height),
            (self.width * 2, self.height * 2)
        );
        let w = image.width;
        let mut acc = [0f32; 7];
        for ry in 0..self.height {
            let row0 = &image.data[2 * ry * w..(2 * ry + 1) * w];
            let row1 = &image.data[(2 * ry + 1) * w..(2 * ry + 2) * w];
            for rx in 0..self.width {
                let (a, b, c, d) = (
                    row0[2 * rx],
                    row0[2 * rx + 1],
                    row1[2 * rx],
                    row1[2 * rx + 1],
                );
                let mean = std::array::from_fn(|k| 0.25 * (a[k] + b[k] + c[k] + d[k]));
                let o = opponent(mean);
                let i = ry * self.width + rx;
                let wt = &self.weights[i];
                let mut m = 0u8;
                if o.bw < self.theta_black {
                    m |= MASK_BLACK;
                    acc[0] += wt[0];
                    acc[1] += wt[1];
                    acc[2] += wt[2];
                }
                if o.rg > self.theta_red {
                    m |= MASK_RED;
                    acc[3] += wt[3];
                    acc[4] += wt[4];
                } else if o.rg < -self.theta_green {
                    m |= MASK_GREEN;
                    acc[5] += wt[5];
                    acc[6] += wt[6];
                }
                self.masks[i] = m;
            }
        }
        let f = acc.map(|x| (x as f64).clamp(0.0, 1.0).powf(self.exponent));
        Fits {
            b_l: f[0],
            b_c: f[1],
            b_r: f[2],
            r_l: f[3],
            r_r: f[4],
            g_l: f[5],
            g_r: f[6],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The narrowest fields the configuration takes, at the smallest
    /// camera, still weigh a pixel: their fits are numbers, not 0 / 0
    /// (1e-5 was taken once and gave NaN fits; it is refused now).
    #[test]
    fn the_narrowest_fields_give_finite_fits() {
        let mut cfg = SimConfig::default();
        cfg.camera.width_px = 2;
        cfg.camera.height_px = 2;
        cfg.vision.black_sigma_x = 1e-3;
        cfg.vision.black_sigma_y = 1e-3;
        cfg.vision.colour_sigma_x = 1e-3;
        cfg.vision.colour_sigma_y = 1e-3;
        cfg.vision.colour_offset = 0.5;
        cfg.vision.black_side_offset = 0.5;
        cfg.validate().unwrap();
        let mut v = Vision::new(&cfg);
        let mut img = RgbImage::new(2, 2);
        img.data.fill([0.02, 0.02, 0.02]);
        let f = v.fits(&img);
        let all = [f.b_l, f.b_c, f.b_r, f.r_l, f.r_r, f.g_l, f.g_r];
        assert!(all.iter().all(|x| x.is_finite()), "{f:?}");
        assert!(f.b_c > 0.999, "{f:?}");
        cfg.vision.black_sigma_x = 1e-5;
        let e = cfg.validate().unwrap_err();
        assert_eq!(e.field, "vision.black_sigma_x");
    }

    #[test]
    fn uniform_images_give_extreme_fits() {
        let cfg = SimConfig::default();
        let mut v = Vision::new(&cfg);
        let mut img = RgbImage::new(64, 48);
        img.data.fill([0.02, 0.02, 0.02]);
        let f = v.fits(&img);
        assert!(f.b_c > 0.999 && f.b_l > 0.999 && f.b_r > 0.999);
        assert!(f.max_colour() < 1e-6);
        img.data.fill([0.9, 0.1, 0.1]);
        let f = v.fits(&img);
        assert!(f.r_l > 0.999 && f.r_r > 0.999 && f.max_black() < 1e-6);
        assert!(f.g_l < 1e-6);
    }

    #[test]
    fn opponent_channels() {
        let o = opponent([1.0, 0.0, 0.5]);
        assert_eq!(o.rg, 1.0);
        assert_eq!(o.yb, 0.0);
        assert_eq!(o.bw, 0.5);
    }
}
