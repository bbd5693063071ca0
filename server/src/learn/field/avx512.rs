//! Eq. (8)'s update of z and y written out for AVX-512, for the one thing
//! the compiled portable loops cannot do: skip work per register. Once the
//! winner blob has formed, about half of a 21 x 21 field's registers of
//! eight cells lie so deep in the global inhibition that every argument
//! of the logistic is at or below its clamp (-50), where the logistic is
//! one constant; those registers store that constant instead of the
//! polynomial and the division, which is most of the logistic's cost.
//! Written as a branch in a plain loop, the compiler vectorises across
//! registers with gathers instead (measured slower), hence intrinsics.
//!
//! Every operation is the portable code's, in the same order and without
//! fused multiply-adds, so z, y and the sum of y are the same bit for bit
//! (tested below and in the relaxation's tests).

use std::arch::x86_64::*;

use super::{finish_sum, logistic, NeuralField, LANES, LOGISTIC_CLAMP};

impl NeuralField {
    /// Eq. (8)'s z and y for one iteration and the new sum of y, as
    /// [`NeuralField::update_activity`] computes them, in one sweep.
    ///
    /// # Safety
    /// The CPU must have AVX-512F.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn update_activity_avx512(&mut self, global: f64) -> f64 {
        let c = &self.cfg;
        let m = self.z.len();
        // The raw reads and writes below stay within these lengths.
        assert!(self.y.len() == m && self.input.len() == m && self.lateral.len() == m);
        let full = m / LANES * LANES;
        let k = _mm512_set1_pd;
        let (a, rest, gain, global_v) = (k(c.a), k(1.0 - c.a), k(c.w_s * c.w0), k(global));
        let (beta, half_beta) = (k(c.beta), k(0.5 * c.beta));
        let clamp = k(-LOGISTIC_CLAMP);
        let floor = k(logistic(-LOGISTIC_CLAMP));
        let mut partial = _mm512_setzero_pd();
        let (zp, yp) = (self.z.as_mut_ptr(), self.y.as_mut_ptr());
        let (input, lateral) = (self.input.as_ptr(), self.lateral.as_ptr());
        for i in (0..full).step_by(LANES) {
            // SAFETY: i + LANES <= full <= m, the length of all four.
            let y = unsafe {
                let drive = _mm512_add_pd(
                    _mm512_sub_pd(_mm512_loadu_pd(input.add(i)), global_v),
                    _mm512_mul_pd(gain, _mm512_loadu_pd(lateral.add(i))),
                );
                let z = _mm512_add_pd(
                    _mm512_mul_pd(rest, _mm512_loadu_pd(zp.add(i))),
                    _mm512_mul_pd(a, drive),
                );
                _mm512_storeu_pd(zp.add(i), z);
                let x = _mm512_sub_pd(_mm512_mul_pd(beta, z), half_beta);
                let y = if _mm512_cmp_pd_mask::<_CMP_LE_OQ>(x, clamp) == 0xff {
                    floor
                } else {
                    logistic_avx512(x)
                };
                _mm512_storeu_pd(yp.add(i), y);
                y
            };
            partial = _mm512_add_pd(partial, y);
        }
        self.update_cells(full, global);
        let mut lanes = [0.0f64; LANES];
        // SAFETY: `lanes` holds eight doubles.
        unsafe { _mm512_storeu_pd(lanes.as_mut_ptr(), partial) };
        finish_sum(lanes, &self.y[full..])
    }
}

/// [`logistic`] of eight arguments, operation for operation.
#[target_feature(enable = "avx512f")]
fn logistic_avx512(x: __m512d) -> __m512d {
    use super::logistic_constants::{LN2_HI, LN2_LO, ROUND, TAYLOR};
    let k = _mm512_set1_pd;
    let clamped = _mm512_min_pd(k(LOGISTIC_CLAMP), _mm512_max_pd(k(-LOGISTIC_CLAMP), x));
    // Negation flips the sign bit, as `-x` does.
    let t = _mm512_castsi512_pd(_mm512_xor_si512(
        _mm512_castpd_si512(clamped),
        _mm512_set1_epi64(i64::MIN),
    ));
    let shifted = _mm512_add_pd(_mm512_mul_pd(t, k(std::f64::consts::LOG2_E)), k(ROUND));
    let n = _mm512_sub_pd(shifted, k(ROUND));
    let r = _mm512_sub_pd(
        _mm512_sub_pd(t, _mm512_mul_pd(n, k(LN2_HI))),
        _mm512_mul_pd(n, k(LN2_LO)),
    );
    // Horner's rule from the highest coefficient down, as the scalar
    // nesting evaluates it.
    let mut p = k(TAYLOR[TAYLOR.len() - 1]);
    for &c in TAYLOR.iter().rev().skip(1) {
        p = _mm512_add_pd(k(c), _mm512_mul_pd(r, p));
    }
    let n_bits = _mm512_sub_epi64(
        _mm512_castpd_si512(shifted),
        _mm512_set1_epi64(ROUND.to_bits() as i64),
    );
    let two_n = _mm512_castsi512_pd(_mm512_slli_epi64::<52>(_mm512_add_epi64(
        n_bits,
        _mm512_set1_epi64(1023),
    )));
    _mm512_div_pd(k(1.0), _mm512_add_pd(k(1.0), _mm512_mul_pd(p, two_n)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::action_space::ActionSpace;
    use crate::learn::config::{AxisConfig, FieldConfig};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn the_vector_logistic_is_the_scalar_one_bit_for_bit() {
        if !std::arch::is_x86_feature_detected!("avx512f") {
            return;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut xs: Vec<f64> = (0..80_000).map(|_| rng.random_range(-60.0..60.0)).collect();
        xs.extend([
            -50.0,
            50.0,
            -49.999_999,
            50.000_001,
            -0.0,
            0.0,
            1e-300,
            -1e300,
            1e300,
            f64::MIN,
            f64::MAX,
        ]);
        xs.resize(xs.len().div_ceil(LANES) * LANES, 0.5);
        for x8 in xs.chunks(LANES) {
            let mut got = [0.0f64; LANES];
            // SAFETY: AVX-512F detected above; both buffers hold eight doubles.
            unsafe {
                let v = logistic_avx512(_mm512_loadu_pd(x8.as_ptr()));
                _mm512_storeu_pd(got.as_mut_ptr(), v);
            }
            let want: Vec<f64> = x8.iter().map(|x| logistic(*x)).collect();
            assert_eq!(bits(&got), bits(&want), "{x8:?}");
        }
    }

    /// The sweep with its skipped registers against the portable passes,
    /// on fields where registers lie wholly below the clamp, wholly above
    /// it or straddle it, with a tail of cells that no register covers.
    #[test]
    fn the_sweep_equals_the_portable_passes_bit_for_bit() {
        if !std::arch::is_x86_feature_detected!("avx512f") {
            return;
        }
        for cells in [21 * 21, 8, 7, 30] {
            let axes = [AxisConfig {
                name: "a".into(),
                unit: "u".into(),
                min: 0.0,
                max: 1.0,
                cells,
            }];
            let space = ActionSpace::new(&axes);
            let cfg = FieldConfig::default();
            let mut rng = ChaCha8Rng::seed_from_u64(9);
            let mut skipped = 0;
            for round in 0..200 {
                let mut a = NeuralField::new(&cfg, &space);
                for i in 0..cells {
                    // Registers of deeply inhibited cells, of cells around
                    // the logistic's steep part, and of both.
                    let deep = match (i / LANES + round) % 3 {
                        0 => false,
                        1 => true,
                        _ => i % LANES != 3,
                    };
                    if deep {
                        a.z[i] = rng.random_range(-16.0..-6.0);
                        a.lateral[i] = rng.random_range(0.0..0.1);
                    } else {
                        a.z[i] = rng.random_range(-1.0..1.5);
                        a.lateral[i] = rng.random_range(0.0..3.0);
                    }
                    a.input[i] = rng.random_range(0.0..1.0);
                }
                let mut b = a.clone();
                let global = rng.random_range(0.0..5.0);
                // SAFETY: AVX-512F detected above.
                let fast = unsafe { a.update_activity_avx512(global) };
                let portable = b.update_activity(global);
                assert_eq!(fast.to_bits(), portable.to_bits(), "{cells} round {round}");
                assert_eq!(bits(&a.z), bits(&b.z), "{cells} round {round}");
                assert_eq!(bits(&a.y), bits(&b.y), "{cells} round {round}");
                let floor = logistic(-LOGISTIC_CLAMP).to_bits();
                skipped += a.y[..cells / LANES * LANES]
                    .chunks(LANES)
                    .filter(|y8| y8.iter().all(|y| y.to_bits() == floor))
                    .count();
            }
            if cells >= LANES {
                assert!(skipped > 0, "{cells}: no register was all below the clamp");
            }
        }
    }
}
