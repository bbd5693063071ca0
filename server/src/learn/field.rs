//! The dynamic layer of the motor map (dMM): a neural field that relaxes
//! the field input into one winner blob (eq. 8), detects when it has
//! settled (eq. 9), and reads the action off the winner's centre of gravity
//! (step 8 of the paper's algorithm).
//!
//! The field runs once per decision, up to k_max iterations, so it is the
//! learner's hot loop. All buffers live in the struct and are reused; the
//! Gaussian part of the lateral kernel is applied as one 1-D pass per axis
//! (it is separable), and the global inhibition H_0 and h_1 act through the
//! scalar sum of y. Nothing is ever an M x M product.

use super::action_space::ActionSpace;
use super::config::FieldConfig;
use super::winner::{WinnerBlob, WinnerSearch};

/// How a decision's field ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FieldEnd {
    /// Settled with a winner blob above 0.5.
    Winner,
    /// Settled, but no cell rose above 0.5 (typical of noisy or flat input):
    /// a kernel-shaped blob at the input's maximum stands in for the winner,
    /// for the action and for the learning gate.
    Fallback,
    /// k_max was reached without settling: the action is the argmax of the
    /// input and, as eq. (9) says, y^dmm = 0, so the step does not learn.
    Unsettled,
}

/// The result of one relaxation.
#[derive(Clone, Debug, PartialEq)]
pub struct FieldOutcome {
    pub end: FieldEnd,
    pub iterations: u32,
    /// The learning gate y^dmm: the winner's cells and activities (empty
    /// when unsettled).
    pub gate: Vec<(usize, f64)>,
    /// The action in (fractional) cell coordinates.
    pub coords: Vec<f64>,
}

impl FieldOutcome {
    pub fn settled(&self) -> bool {
        self.end != FieldEnd::Unsettled
    }
}

/// A neural field over an action space, with its scratch buffers.
#[derive(Clone, Debug)]
pub struct NeuralField {
    cfg: FieldConfig,
    space: ActionSpace,
    /// Unit Gaussian taps exp(-d^2 / 2 sigma_w^2), d = -R..=R; w_0 is
    /// applied once after all passes, so the kernel's peak is w_0 in any
    /// dimension.
    taps: Vec<f64>,
    z: Vec<f64>,
    y: Vec<f64>,
    lateral: Vec<f64>,
    tmp: Vec<f64>,
    search: WinnerSearch,
}

impl NeuralField {
    pub fn new(cfg: &FieldConfig, space: &ActionSpace) -> Self {
        let r = cfg.kernel_radius as i64;
        let taps = (-r..=r)
            .map(|d| {
                let d = d as f64;
                (-(d * d) / (2.0 * cfg.sigma_w * cfg.sigma_w)).exp()
            })
            .collect();
        let m = space.cells();
        NeuralField {
            cfg: cfg.clone(),
            space: space.clone(),
            taps,
            z: vec![0.0; m],
            y: vec![0.0; m],
            lateral: vec![0.0; m],
            tmp: vec![0.0; m],
            search: WinnerSearch::new(m),
        }
    }

    pub fn space(&self) -> &ActionSpace {
        &self.space
    }

    /// The settled activity y^dmm(k) of the last relaxation, before the
    /// winner was cut out.
    pub fn activity(&self) -> &[f64] {
        &self.y
    }

    /// Eq. (8) iterated from rest (z = y = h = 0) until eq. (9)'s end
    /// detection fires after at least k_min iterations, or k_max is reached:
    ///
    /// z(k+1) = (1 - a) z(k) + a (w_I u - w_h h_1(k) + w_s sum_r' w(r - r') y_r'(k)),
    /// y(k+1) = 1 / (1 + exp(-beta (z(k+1) - 0.5))),
    /// h_i(k+1) = (1 - a_i) h_i(k) + a_i sum_r' y_r'(k),
    ///
    /// settled when |h_1 - h_2| < theta_d.
    pub fn relax(&mut self, u: &[f64]) -> FieldOutcome {
        let c = self.cfg.clone();
        let (a, beta) = (c.a, c.beta);
        self.z.fill(0.0);
        self.y.fill(0.0);
        let (mut h1, mut h2) = (0.0f64, 0.0f64);
        let mut k = 0u32;
        let mut settled = false;
        while k < c.k_max {
            let sum_y: f64 = self.y.iter().sum();
            self.lateral_gaussian();
            let global = c.w_h * h1 + c.w_s * c.h0 * sum_y;
            for ((z, y), (lat, ui)) in self
                .z
                .iter_mut()
                .zip(self.y.iter_mut())
                .zip(self.lateral.iter().zip(u))
            {
                let drive = c.w_input * ui - global + c.w_s * c.w0 * lat;
                *z = (1.0 - a) * *z + a * drive;
                *y = 1.0 / (1.0 + (-beta * (*z - 0.5)).exp());
            }
            h1 = (1.0 - c.a1) * h1 + c.a1 * sum_y;
            h2 = (1.0 - c.a2) * h2 + c.a2 * sum_y;
            k += 1;
            if k >= c.k_min && (h1 - h2).abs() < c.theta_d {
                settled = true;
                break;
            }
        }
        if !settled {
            let peak = argmax(u);
            return FieldOutcome {
                end: FieldEnd::Unsettled,
                iterations: k,
                gate: Vec::new(),
                coords: self.cell_coords(peak),
            };
        }
        match self.search.find(&self.space, &self.y) {
            Some(WinnerBlob { cells, centre }) => FieldOutcome {
                end: FieldEnd::Winner,
                iterations: k,
                gate: cells,
                coords: centre,
            },
            None => self.fallback(u, k),
        }
    }

    /// A kernel-shaped blob (height 1, width sigma_w) at the input's
    /// maximum, its cells above 0.5 forming the gate.
    fn fallback(&mut self, u: &[f64], iterations: u32) -> FieldOutcome {
        let peak = argmax(u);
        let coords = self.cell_coords(peak);
        self.tmp.fill(0.0);
        let widths = vec![self.cfg.sigma_w; self.space.dims()];
        super::explore::add_gaussian_blob(&self.space, &coords, &widths, 1.0, &mut self.tmp);
        let gate = self
            .tmp
            .iter()
            .enumerate()
            .filter(|(_, v)| **v > 0.5)
            .map(|(i, v)| (i, *v))
            .collect();
        FieldOutcome {
            end: FieldEnd::Fallback,
            iterations,
            gate,
            coords,
        }
    }

    fn cell_coords(&self, index: usize) -> Vec<f64> {
        self.space
            .coords_vec(index)
            .into_iter()
            .map(|c| c as f64)
            .collect()
    }

    /// `lateral` := the unit Gaussian applied to y, one 1-D
    /// pass per axis with zero padding at the borders.
    fn lateral_gaussian(&mut self) {
        let d = self.space.dims();
        // Passes alternate between `lateral` and `tmp`; the first reads y.
        let mut src_is_y = true;
        for axis in 0..d {
            let m = self.space.axes()[axis].cells;
            let stride = self.space.stride(axis);
            let last = axis + 1 == d;
            // The last pass must land in `lateral`.
            let into_lateral = (d - axis) % 2 == 1;
            let (src, dst): (&[f64], &mut [f64]) = match (src_is_y, into_lateral) {
                (true, true) => (&self.y, &mut self.lateral),
                (true, false) => (&self.y, &mut self.tmp),
                (false, true) => (&self.tmp, &mut self.lateral),
                (false, false) => (&self.lateral, &mut self.tmp),
            };
            convolve_axis(src, dst, m, stride, &self.taps);
            src_is_y = false;
            debug_assert!(!last || into_lateral);
        }
    }
}

/// One 1-D convolution along an axis of length `m` and stride `stride`,
/// with zero padding. Rows along the axis are `stride` apart; for inner
/// axes the innermost loop runs over contiguous memory.
fn convolve_axis(src: &[f64], dst: &mut [f64], m: usize, stride: usize, taps: &[f64]) {
    let r = taps.len() / 2;
    let block = m * stride;
    for (src_block, dst_block) in src.chunks(block).zip(dst.chunks_mut(block)) {
        if stride == 1 {
            // The innermost axis: one contiguous row, taps over neighbours.
            for (j, out) in dst_block.iter_mut().enumerate() {
                let lo = j.saturating_sub(r);
                let hi = (j + r).min(m - 1);
                *out = src_block[lo..=hi]
                    .iter()
                    .zip(&taps[lo + r - j..=hi + r - j])
                    .map(|(s, t)| s * t)
                    .sum();
            }
            continue;
        }
        for j in 0..m {
            let out = &mut dst_block[j * stride..(j + 1) * stride];
            out.fill(0.0);
            let lo = j.saturating_sub(r);
            let hi = (j + r).min(m - 1);
            for jj in lo..=hi {
                let t = taps[jj + r - j];
                let inp = &src_block[jj * stride..(jj + 1) * stride];
                for (o, i) in out.iter_mut().zip(inp) {
                    *o += t * i;
                }
            }
        }
    }
}

/// Index of the largest value; ties go to the lowest index, so a decision
/// never depends on anything but the input.
pub fn argmax(v: &[f64]) -> usize {
    let mut best = 0;
    for (i, x) in v.iter().enumerate() {
        if *x > v[best] {
            best = i;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::config::AxisConfig;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The separable passes equal the direct sum over the truncated kernel
    /// w_0 exp(-||d||^2 / 2 sigma^2), |d_i| <= R, with zero padding.
    #[test]
    fn separable_lateral_equals_the_direct_sum() {
        for shape in [vec![13], vec![9, 7], vec![5, 6, 7]] {
            let axes: Vec<AxisConfig> = shape
                .iter()
                .map(|m| AxisConfig {
                    name: "a".into(),
                    unit: "u".into(),
                    min: 0.0,
                    max: 1.0,
                    cells: *m,
                })
                .collect();
            let space = ActionSpace::new(&axes);
            let cfg = FieldConfig {
                kernel_radius: 2,
                ..FieldConfig::default()
            };
            let mut f = NeuralField::new(&cfg, &space);
            let mut rng = ChaCha8Rng::seed_from_u64(1);
            f.y.iter_mut().for_each(|v| *v = rng.random_range(0.0..1.0));
            f.lateral_gaussian();
            for i in 0..space.cells() {
                let ci = space.coords_vec(i);
                let mut direct = 0.0;
                for j in 0..space.cells() {
                    let cj = space.coords_vec(j);
                    let d: Vec<i64> = ci
                        .iter()
                        .zip(&cj)
                        .map(|(a, b)| *a as i64 - *b as i64)
                        .collect();
                    if d.iter()
                        .any(|x| x.unsigned_abs() as usize > cfg.kernel_radius)
                    {
                        continue;
                    }
                    let d2: i64 = d.iter().map(|x| x * x).sum();
                    direct +=
                        cfg.w0 * (-(d2 as f64) / (2.0 * cfg.sigma_w * cfg.sigma_w)).exp() * f.y[j];
                }
                // `lateral` is the unit Gaussian; relax() applies w_0 once.
                assert!(
                    (cfg.w0 * f.lateral[i] - direct).abs() < 1e-9,
                    "{shape:?} cell {i}"
                );
            }
        }
    }
}
