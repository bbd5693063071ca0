//! The static layer of the motor map (sMM): one Q-map per state neuron
//! (the weights W^(2)) and the interpolated field input of eq. (4).

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::config::MotorMapConfig;
use super::state_map::Change;

/// Q-maps, row-major `neurons x cells`: q_s[r] = W^(2)_{r s}. For a growing
/// state map `neurons` is its capacity, and the rows beyond its current
/// neurons are unused until an insertion writes them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MotorMap {
    neurons: usize,
    cells: usize,
    q: Vec<f64>,
}

impl MotorMap {
    /// The paper's "random map initialisation at an optimum ground level":
    /// q = q0 + uniform(-delta, delta).
    pub fn new(cfg: &MotorMapConfig, neurons: usize, cells: usize, rng: &mut impl Rng) -> Self {
        let q = (0..neurons * cells)
            .map(|_| {
                if cfg.q_noise > 0.0 {
                    cfg.q0 + rng.random_range(-cfg.q_noise..cfg.q_noise)
                } else {
                    cfg.q0
                }
            })
            .collect();
        MotorMap { neurons, cells, q }
    }

    pub fn cells(&self) -> usize {
        self.cells
    }

    pub fn neurons(&self) -> usize {
        self.neurons
    }

    /// The Q-map of one state neuron.
    pub fn q_map(&self, s: usize) -> &[f64] {
        &self.q[s * self.cells..(s + 1) * self.cells]
    }

    pub(crate) fn q_map_mut(&mut self, s: usize) -> &mut [f64] {
        &mut self.q[s * self.cells..(s + 1) * self.cells]
    }

    /// Every Q-value, row-major `neurons x cells`: the traces of Q(lambda)
    /// index them flat.
    pub(crate) fn q_all_mut(&mut self) -> &mut [f64] {
        &mut self.q
    }

    /// Eq. (4): y^smm_r = sum_s q_s[r] * y^sm2_s. Neurons with zero weight
    /// (the k-nearest option, or a one-hot SM2) cost nothing.
    pub fn field_input(&self, sm2: &[f64], out: &mut Vec<f64>) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            return unsafe { self.field_input_avx2(sm2, out) };
        }
        self.field_input_portable(sm2, out);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn field_input_avx2(&self, sm2: &[f64], out: &mut Vec<f64>) {
        self.field_input_portable(sm2, out);
    }

    /// Eq. (4)'s sum, portably. The sum starts from +0 (as a zeroed
    /// buffer would, so a -0 product still sums to +0), and the first
    /// weighted map writes the buffer instead of adding to zeros.
    #[inline(always)]
    fn field_input_portable(&self, sm2: &[f64], out: &mut Vec<f64>) {
        out.clear();
        let mut weighted = sm2.iter().enumerate().filter(|(_, w)| **w != 0.0);
        match weighted.next() {
            Some((s, &w)) => out.extend(self.q_map(s).iter().map(|q| 0.0 + w * q)),
            None => out.resize(self.cells, 0.0),
        }
        for (s, &w) in weighted {
            for (o, q) in out.iter_mut().zip(self.q_map(s)) {
                *o += w * q;
            }
        }
    }

    /// Keeps the rows indexed like a growing state map's neurons after one
    /// of its changes (applied in the order the map gave them). A removal
    /// moves the last neuron's Q-map into the removed one's row, as the map
    /// moved its reference vector. An inserted neuron's Q-map is the mean
    /// of q's and f's: its reference vector lies halfway between theirs,
    /// and SM2 would have interpolated their Q-maps for an input there.
    pub(crate) fn apply(&mut self, change: Change) {
        let c = self.cells;
        match change {
            Change::Removed { removed, last } => {
                if removed != last {
                    self.q.copy_within(last * c..(last + 1) * c, removed * c);
                }
            }
            Change::Inserted { new, q, f } => {
                for r in 0..c {
                    self.q[new * c + r] = 0.5 * (self.q[q * c + r] + self.q[f * c + r]);
                }
            }
        }
    }

    /// True when the maps have their stated size and every Q-value is
    /// within [`MAX_Q`]: the guard for a document loaded from outside.
    pub fn is_consistent(&self) -> bool {
        self.q.len() == self.neurons * self.cells && self.q.iter().all(|v| v.abs() <= MAX_Q)
    }
}

/// The largest |Q| a loaded document may hold. Learning cannot get near it
/// (each update moves a value by less than the reward bound, 1e9, plus its
/// own distance to the target), but an edited file's 1e308 would overflow
/// in eq. (7)'s difference and the growing map's midpoints, into inf and
/// then NaN.
pub const MAX_Q: f64 = 1e30;

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn ground_level_and_interpolation() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut mm = MotorMap::new(&MotorMapConfig::default(), 3, 4, &mut rng);
        for s in 0..3 {
            assert!(mm.q_map(s).iter().all(|q| (q - 0.5).abs() <= 0.05));
        }
        mm.q_map_mut(0).fill(1.0);
        mm.q_map_mut(1).fill(0.0);
        let mut out = Vec::new();
        mm.field_input(&[0.25, 0.75, 0.0], &mut out);
        assert!(out.iter().all(|v| (v - 0.25).abs() < 1e-12));
    }

    /// Eq. (4) is the sum over the weighted neurons from a zeroed buffer,
    /// in neuron order, to the bit, in every build: with a -0 Q-value
    /// (which must still sum to +0), with no weight at all (zeros), and
    /// into a buffer that held something else before.
    #[test]
    fn field_input_is_the_plain_sum_from_zero() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut mm = MotorMap::new(&MotorMapConfig::default(), 4, 13, &mut rng);
        mm.q_map_mut(1)[3] = -0.0;
        let reference = |mm: &MotorMap, sm2: &[f64]| {
            let mut out = [0.0; 13];
            for (s, &w) in sm2.iter().enumerate() {
                if w != 0.0 {
                    for (o, q) in out.iter_mut().zip(mm.q_map(s)) {
                        *o += w * q;
                    }
                }
            }
            out.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        };
        let weights: [&[f64]; 4] = [
            &[0.1, 0.2, 0.3, 0.4],
            &[0.0, 1.0, 0.0, 0.0],
            &[0.0, 0.0, 0.0, 0.0],
            &[0.7, 0.0, 0.0, 0.3],
        ];
        for sm2 in weights {
            let want = reference(&mm, sm2);
            let mut out = vec![9.0; 40];
            mm.field_input(sm2, &mut out);
            let got: Vec<u64> = out.iter().map(|v| v.to_bits()).collect();
            assert_eq!(got, want, "{sm2:?}");
            let mut out = vec![9.0; 2];
            mm.field_input_portable(sm2, &mut out);
            let got: Vec<u64> = out.iter().map(|v| v.to_bits()).collect();
            assert_eq!(got, want, "portable {sm2:?}");
        }
        assert_eq!(reference(&mm, &[0.0, 1.0, 0.0, 0.0])[3], 0.0f64.to_bits());
    }
}
