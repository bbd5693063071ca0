//! Eq. (8)'s update of z and y written out with vector intrinsics, for the
//! one thing the compiled portable loops cannot do: skip work per
//! register. Once the winner blob has formed, about half of a 21 x 21
//! field's registers of eight cells (measured with AVX-512 doubles, the
//! width of an AVX2 register of singles; not measured for sixteen) lie so deep in the global inhibition that every
//! argument of the logistic is at or below its clamp (-50), where the
//! logistic is one constant; those registers store that constant instead
//! of the polynomial and the division, which is most of the logistic's
//! cost (the division alone was the hottest instruction of a step on both
//! machines we profiled). Written as a branch in a plain loop, the
//! compiler vectorises across registers with gathers instead (measured
//! slower), hence intrinsics.
//!
//! The sweep is written once, over [`Reg`], and built for AVX2 (eight
//! singles a register) and AVX-512F (sixteen). Every operation is the
//! portable code's, in the same order and without fused multiply-adds,
//! and the partial sums of y are the portable sum's sixteen, so z, y and the
//! sum of y are the same bit for bit (tested below and in the
//! relaxation's tests). The cells left over after the sixteen-cell chunks
//! go through one AVX2 register where eight remain, in either build, and
//! the rest one by one.

use std::arch::x86_64::*;

use super::{
    axpy_plain, finish_sum, logistic, NeuralField, Rates, LANES, LATERAL_TOLERANCE, LOGISTIC_CLAMP,
};

/// One vector register of singles, with the operations the sweep needs.
///
/// # Safety
/// Every method needs the CPU feature of its implementation; they are
/// only ever inlined into functions compiled for that feature.
pub(super) trait Reg: Copy {
    /// Singles per register; divides [`LANES`].
    const WIDTH: usize;
    unsafe fn splat(x: f32) -> Self;
    unsafe fn load(p: *const f32) -> Self;
    unsafe fn store(self, p: *mut f32);
    unsafe fn add(self, o: Self) -> Self;
    unsafe fn sub(self, o: Self) -> Self;
    unsafe fn mul(self, o: Self) -> Self;
    unsafe fn div(self, o: Self) -> Self;
    unsafe fn min(self, o: Self) -> Self;
    unsafe fn max(self, o: Self) -> Self;
    /// Flips the sign bit, as `-x` does.
    unsafe fn neg(self) -> Self;
    /// Whether every lane is at or below `o`'s.
    unsafe fn all_le(self, o: Self) -> bool;
    /// A bit per lane (the lowest for the first): |self - o| > `tol`.
    unsafe fn far_from(self, o: Self, tol: f32) -> u32;
    /// 2^n from `n + ROUND` as [`logistic`] computes it: its bits minus
    /// ROUND's, plus the exponent bias, shifted into the exponent.
    unsafe fn exp2_of_rounded(shifted: Self, round: f32) -> Self;
}

#[derive(Clone, Copy)]
pub(super) struct Avx2(__m256);

impl Reg for Avx2 {
    const WIDTH: usize = 8;
    #[inline(always)]
    unsafe fn splat(x: f32) -> Self {
        Avx2(_mm256_set1_ps(x))
    }
    #[inline(always)]
    unsafe fn load(p: *const f32) -> Self {
        Avx2(unsafe { _mm256_loadu_ps(p) })
    }
    #[inline(always)]
    unsafe fn store(self, p: *mut f32) {
        unsafe { _mm256_storeu_ps(p, self.0) }
    }
    #[inline(always)]
    unsafe fn add(self, o: Self) -> Self {
        Avx2(_mm256_add_ps(self.0, o.0))
    }
    #[inline(always)]
    unsafe fn sub(self, o: Self) -> Self {
        Avx2(_mm256_sub_ps(self.0, o.0))
    }
    #[inline(always)]
    unsafe fn mul(self, o: Self) -> Self {
        Avx2(_mm256_mul_ps(self.0, o.0))
    }
    #[inline(always)]
    unsafe fn div(self, o: Self) -> Self {
        Avx2(_mm256_div_ps(self.0, o.0))
    }
    #[inline(always)]
    unsafe fn min(self, o: Self) -> Self {
        Avx2(_mm256_min_ps(self.0, o.0))
    }
    #[inline(always)]
    unsafe fn max(self, o: Self) -> Self {
        Avx2(_mm256_max_ps(self.0, o.0))
    }
    #[inline(always)]
    unsafe fn neg(self) -> Self {
        Avx2(_mm256_xor_ps(self.0, _mm256_set1_ps(-0.0)))
    }
    #[inline(always)]
    unsafe fn all_le(self, o: Self) -> bool {
        _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(self.0, o.0)) == 0xff
    }
    #[inline(always)]
    unsafe fn far_from(self, o: Self, tol: f32) -> u32 {
        // abs clears the sign bit.
        let d = _mm256_andnot_ps(_mm256_set1_ps(-0.0), _mm256_sub_ps(self.0, o.0));
        _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_GT_OQ>(d, _mm256_set1_ps(tol))) as u32
    }
    #[inline(always)]
    unsafe fn exp2_of_rounded(shifted: Self, round: f32) -> Self {
        let n = _mm256_sub_epi32(
            _mm256_castps_si256(shifted.0),
            _mm256_set1_epi32(round.to_bits() as i32),
        );
        Avx2(_mm256_castsi256_ps(_mm256_slli_epi32::<23>(
            _mm256_add_epi32(n, _mm256_set1_epi32(127)),
        )))
    }
}

#[derive(Clone, Copy)]
pub(super) struct Avx512(__m512);

impl Reg for Avx512 {
    const WIDTH: usize = 16;
    #[inline(always)]
    unsafe fn splat(x: f32) -> Self {
        Avx512(_mm512_set1_ps(x))
    }
    #[inline(always)]
    unsafe fn load(p: *const f32) -> Self {
        Avx512(unsafe { _mm512_loadu_ps(p) })
    }
    #[inline(always)]
    unsafe fn store(self, p: *mut f32) {
        unsafe { _mm512_storeu_ps(p, self.0) }
    }
    #[inline(always)]
    unsafe fn add(self, o: Self) -> Self {
        Avx512(_mm512_add_ps(self.0, o.0))
    }
    #[inline(always)]
    unsafe fn sub(self, o: Self) -> Self {
        Avx512(_mm512_sub_ps(self.0, o.0))
    }
    #[inline(always)]
    unsafe fn mul(self, o: Self) -> Self {
        Avx512(_mm512_mul_ps(self.0, o.0))
    }
    #[inline(always)]
    unsafe fn div(self, o: Self) -> Self {
        Avx512(_mm512_div_ps(self.0, o.0))
    }
    #[inline(always)]
    unsafe fn min(self, o: Self) -> Self {
        Avx512(_mm512_min_ps(self.0, o.0))
    }
    #[inline(always)]
    unsafe fn max(self, o: Self) -> Self {
        Avx512(_mm512_max_ps(self.0, o.0))
    }
    #[inline(always)]
    unsafe fn neg(self) -> Self {
        Avx512(_mm512_castsi512_ps(_mm512_xor_si512(
            _mm512_castps_si512(self.0),
            _mm512_set1_epi32(i32::MIN),
        )))
    }
    #[inline(always)]
    unsafe fn all_le(self, o: Self) -> bool {
        _mm512_cmp_ps_mask::<_CMP_LE_OQ>(self.0, o.0) == 0xffff
    }
    #[inline(always)]
    unsafe fn far_from(self, o: Self, tol: f32) -> u32 {
        let d = _mm512_abs_ps(_mm512_sub_ps(self.0, o.0));
        u32::from(_mm512_cmp_ps_mask::<_CMP_GT_OQ>(d, _mm512_set1_ps(tol)))
    }
    #[inline(always)]
    unsafe fn exp2_of_rounded(shifted: Self, round: f32) -> Self {
        let n = _mm512_sub_epi32(
            _mm512_castps_si512(shifted.0),
            _mm512_set1_epi32(round.to_bits() as i32),
        );
        Avx512(_mm512_castsi512_ps(_mm512_slli_epi32::<23>(
            _mm512_add_epi32(n, _mm512_set1_epi32(127)),
        )))
    }
}

impl NeuralField {
    /// [`NeuralField::update_activity`] in one AVX2 sweep.
    ///
    /// # Safety
    /// The CPU must have AVX2.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn update_activity_avx2(&mut self, global: f32) -> f32 {
        unsafe { self.sweep::<Avx2>(global) }
    }

    /// [`NeuralField::update_activity`] in one AVX-512 sweep.
    ///
    /// # Safety
    /// The CPU must have AVX-512F.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn update_activity_avx512(&mut self, global: f32) -> f32 {
        unsafe { self.sweep::<Avx512>(global) }
    }

    /// Eq. (8)'s z and y for one iteration and the new sum of y, as
    /// [`NeuralField::update_activity`] computes them, [`LANES`] cells at
    /// a time in registers of `R`, each register with its own partial sum
    /// so that the sixteen partial sums are the portable ones.
    ///
    /// # Safety
    /// Only inlined into a function compiled for `R`'s CPU feature.
    #[inline(always)]
    unsafe fn sweep<R: Reg>(&mut self, global: f32) -> f32 {
        const { assert!(LANES.is_multiple_of(R::WIDTH) && LANES / R::WIDTH <= 2) };
        let m = self.z.len();
        // The raw reads and writes below stay within these lengths.
        assert!(self.y.len() == m && self.input.len() == m && self.lateral.len() == m);
        let full = m / LANES * LANES;
        // SAFETY (of every block below): the caller is compiled for R, and
        // for AVX2 (which AVX-512F implies).
        let step = unsafe { Step::<R>::new(self, global) };
        let tail = unsafe { Step::<Avx2>::new(self, global) };
        let mut partial = [unsafe { R::splat(0.0) }; 2];
        for i in (0..full).step_by(LANES) {
            for (j, partial) in partial.iter_mut().take(LANES / R::WIDTH).enumerate() {
                // SAFETY: i + j * WIDTH + WIDTH <= i + LANES <= full <= m,
                // the length of all four buffers.
                unsafe { *partial = partial.add(step.cells(self, i + j * R::WIDTH)) };
            }
        }
        // The cells that fill no chunk: as many as fill AVX2 registers in
        // them (a 21 x 21 field leaves 9), then one by one. Their y is
        // summed from memory after the partial sums, as the portable sum
        // does, so the sum is the same bits either way.
        let mut done = full;
        while done + Avx2::WIDTH <= m {
            // SAFETY: done + WIDTH <= m.
            unsafe { tail.cells(self, done) };
            done += Avx2::WIDTH;
        }
        self.update_cells(done, global);
        let mut lanes = [0.0f32; LANES];
        for (j, partial) in partial.iter().take(LANES / R::WIDTH).enumerate() {
            // SAFETY: `lanes` holds LANES singles, j * WIDTH + WIDTH of them.
            unsafe { partial.store(lanes.as_mut_ptr().add(j * R::WIDTH)) };
        }
        finish_sum(lanes, &self.y[full..])
    }
}

/// Eq. (8)'s constants splat into registers of `R`, for the sweep.
struct Step<R> {
    a: R,
    keep: R,
    gain: R,
    global: R,
    beta: R,
    half_beta: R,
    clamp: R,
    floor: R,
}

impl<R: Reg> Step<R> {
    /// # Safety
    /// Only inlined into a function compiled for `R`'s CPU feature.
    #[inline(always)]
    unsafe fn new(field: &NeuralField, global: f32) -> Self {
        let rates = Rates::of(&field.cfg);
        // SAFETY: the caller is compiled for R.
        let k = |x| unsafe { R::splat(x) };
        Step {
            a: k(rates.a),
            keep: k(rates.keep),
            gain: k(rates.lateral_gain),
            global: k(global),
            beta: k(rates.beta),
            half_beta: k(rates.half_beta),
            clamp: k(-LOGISTIC_CLAMP),
            floor: k(logistic(-LOGISTIC_CLAMP)),
        }
    }

    /// z and y of the register of cells from `at` on, stored; returns y.
    ///
    /// # Safety
    /// `at + R::WIDTH` must not exceed the field's length, and the caller
    /// must be compiled for `R`'s CPU feature.
    #[inline(always)]
    unsafe fn cells(&self, field: &mut NeuralField, at: usize) -> R {
        let (zp, yp) = (field.z.as_mut_ptr(), field.y.as_mut_ptr());
        let (input, lateral) = (field.input.as_ptr(), field.lateral.as_ptr());
        // SAFETY: the caller keeps at + WIDTH within the four buffers.
        unsafe {
            let drive = R::load(input.add(at))
                .sub(self.global)
                .add(self.gain.mul(R::load(lateral.add(at))));
            let z = self.keep.mul(R::load(zp.add(at))).add(self.a.mul(drive));
            z.store(zp.add(at));
            let x = self.beta.mul(z).sub(self.half_beta);
            let y = if x.all_le(self.clamp) {
                self.floor
            } else {
                logistic_reg(x)
            };
            y.store(yp.add(at));
            y
        }
    }
}

/// [`super::moved_cells`] of a full chunk, in registers of `R`.
///
/// # Safety
/// Only inlined into a function compiled for `R`'s CPU feature.
#[inline(always)]
pub(super) unsafe fn moved_cells_reg<R: Reg>(y: &[f32; LANES], lateral_from: &[f32; LANES]) -> u32 {
    let mut mask = 0;
    for j in 0..LANES / R::WIDTH {
        let at = j * R::WIDTH;
        // SAFETY: at + WIDTH <= LANES, the length of both.
        let moved = unsafe {
            R::load(y.as_ptr().add(at))
                .far_from(R::load(lateral_from.as_ptr().add(at)), LATERAL_TOLERANCE)
        };
        mask |= moved << at;
    }
    mask
}

/// `dst[i] += w * src[i]` over the shorter of the two, as the portable
/// loop computes it (the product rounded, then the sum): whole registers,
/// then the rest one by one. The sparse spread adds spans of about a
/// dozen cells, which the compiled loop took four lanes at a time (its
/// eight-lane body wants longer runs). A masked register for the rest
/// measured slower than the plain loop on Zen 2, whose masked stores are
/// slow.
///
/// # Safety
/// Only inlined into a function compiled for `R`'s CPU feature.
#[inline(always)]
pub(super) unsafe fn axpy_reg<R: Reg>(dst: &mut [f32], src: &[f32], w: f32) {
    let n = dst.len().min(src.len());
    let full = n / R::WIDTH * R::WIDTH;
    let (dp, sp) = (dst.as_mut_ptr(), src.as_ptr());
    // SAFETY: every lane read or written lies below `full` <= n, within
    // both slices; the caller is compiled for R.
    unsafe {
        let wv = R::splat(w);
        for at in (0..full).step_by(R::WIDTH) {
            R::load(dp.add(at))
                .add(wv.mul(R::load(sp.add(at))))
                .store(dp.add(at));
        }
    }
    axpy_plain(&mut dst[full..n], &src[full..n], w);
}

/// `dst` := `src` (slices of one length), whole registers of `R`, the
/// last one overlapping the one before it where the length is no
/// multiple of the width; shorter rows are copied as slices.
///
/// # Safety
/// Only inlined into a function compiled for `R`'s CPU feature.
#[inline(always)]
pub(super) unsafe fn copy_reg<R: Reg>(dst: &mut [f32], src: &[f32]) {
    let n = src.len();
    assert_eq!(dst.len(), n, "copy between rows of one length");
    if n < R::WIDTH {
        return dst.copy_from_slice(src);
    }
    let (dp, sp) = (dst.as_mut_ptr(), src.as_ptr());
    // SAFETY: every register read or written starts at or before
    // n - WIDTH, within both slices; the caller is compiled for R.
    unsafe {
        let mut at = 0;
        while at + R::WIDTH < n {
            R::load(sp.add(at)).store(dp.add(at));
            at += R::WIDTH;
        }
        let last = n - R::WIDTH;
        R::load(sp.add(last)).store(dp.add(last));
    }
}

/// [`logistic`] of a register, operation for operation.
///
/// # Safety
/// Only inlined into a function compiled for `R`'s CPU feature.
#[inline(always)]
unsafe fn logistic_reg<R: Reg>(x: R) -> R {
    use super::logistic_constants::{LN2_HI, LN2_LO, ROUND, TAYLOR};
    unsafe {
        let k = |x| R::splat(x);
        let t = k(LOGISTIC_CLAMP).min(k(-LOGISTIC_CLAMP).max(x)).neg();
        let shifted = t.mul(k(std::f32::consts::LOG2_E)).add(k(ROUND));
        let n = shifted.sub(k(ROUND));
        let r = t.sub(n.mul(k(LN2_HI))).sub(n.mul(k(LN2_LO)));
        // Horner's rule from the highest coefficient down, as the scalar
        // nesting evaluates it.
        let mut p = k(TAYLOR[TAYLOR.len() - 1]);
        for &c in TAYLOR.iter().rev().skip(1) {
            p = k(c).add(r.mul(p));
        }
        let two_n = R::exp2_of_rounded(shifted, ROUND);
        k(1.0).div(k(1.0).add(p.mul(two_n)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::action_space::ActionSpace;
    use crate::learn::config::{AxisConfig, FieldConfig};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn bits(v: &[f32]) -> Vec<u32> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    fn has(feature: &str) -> bool {
        match feature {
            "avx2" => std::arch::is_x86_feature_detected!("avx2"),
            _ => std::arch::is_x86_feature_detected!("avx512f"),
        }
    }

    #[target_feature(enable = "avx2")]
    fn logistic16_avx2(x: &[f32; LANES]) -> [f32; LANES] {
        let mut got = [0.0f32; LANES];
        for j in 0..2 {
            // SAFETY: AVX2 is enabled here; both buffers hold sixteen singles.
            unsafe {
                logistic_reg(Avx2::load(x.as_ptr().add(8 * j))).store(got.as_mut_ptr().add(8 * j))
            };
        }
        got
    }

    #[target_feature(enable = "avx512f")]
    fn logistic16_avx512(x: &[f32; LANES]) -> [f32; LANES] {
        let mut got = [0.0f32; LANES];
        // SAFETY: AVX-512F is enabled here; both buffers hold sixteen singles.
        unsafe { logistic_reg(Avx512::load(x.as_ptr())).store(got.as_mut_ptr()) };
        got
    }

    #[target_feature(enable = "avx2")]
    fn scan_avx2(y: &[f32; LANES], l: &[f32; LANES]) -> u32 {
        // SAFETY: AVX2 is enabled here.
        unsafe { moved_cells_reg::<Avx2>(y, l) }
    }

    #[target_feature(enable = "avx512f")]
    fn scan_avx512(y: &[f32; LANES], l: &[f32; LANES]) -> u32 {
        // SAFETY: AVX-512F is enabled here.
        unsafe { moved_cells_reg::<Avx512>(y, l) }
    }

    #[target_feature(enable = "avx2")]
    fn axpy_avx2(dst: &mut [f32], src: &[f32], w: f32) {
        // SAFETY: AVX2 is enabled here.
        unsafe { axpy_reg::<Avx2>(dst, src, w) }
    }

    /// The vector axpy gives the plain loop's sums bit for bit at every
    /// length from none to several registers with a tail, touches nothing
    /// past the shorter slice, and takes negative weights and zeros as
    /// the loop does.
    #[test]
    fn the_vector_axpy_is_the_plain_loop() {
        if !has("avx2") {
            return;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for len in 0..40 {
            for extra in [0, 3] {
                let src: Vec<f32> = (0..len + extra)
                    .map(|k| {
                        if k % 5 == 0 {
                            0.0
                        } else {
                            rng.random_range(-1.0..1.0)
                        }
                    })
                    .collect();
                let start: Vec<f32> = (0..len).map(|_| rng.random_range(-1.0..1.0)).collect();
                let w = rng.random_range(-2.0..2.0);
                let mut want = start.clone();
                for (d, s) in want.iter_mut().zip(&src) {
                    *d += w * s;
                }
                // One more cell beyond `dst`'s end, which must stay as it is.
                let mut got = start.clone();
                got.push(7.0);
                let (dst, guard) = got.split_at_mut(len);
                // SAFETY: AVX2 was detected above.
                unsafe { axpy_avx2(dst, &src, w) };
                assert_eq!(guard, [7.0], "len {len}");
                assert_eq!(bits(dst), bits(&want), "len {len} extra {extra}");
            }
        }
    }

    /// The vector change scan marks the cells the scalar test marks, each
    /// at its own bit, for changes well inside, just inside, at and beyond
    /// the tolerance, either way.
    #[test]
    fn the_vector_change_scan_marks_the_cells_the_scalar_one_does() {
        type Scan = unsafe fn(&[f32; LANES], &[f32; LANES]) -> u32;
        let builds: [(&str, Scan); 2] = [("avx2", scan_avx2), ("avx512f", scan_avx512)];
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let steps = [0.0, 0.5, 0.999, 1.0, 1.001, 2.0, 1e6];
        for (feature, scan) in builds {
            if !has(feature) {
                continue;
            }
            let mut mixed = 0;
            for _ in 0..2000 {
                let y: [f32; LANES] = std::array::from_fn(|_| rng.random_range(0.0..1.0));
                let l: [f32; LANES] = std::array::from_fn(|k| {
                    let step = steps[rng.random_range(0..steps.len())] * LATERAL_TOLERANCE;
                    let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                    (y[k] + sign * step).clamp(0.0, 1.0)
                });
                let want = (0..LANES).fold(0u32, |mask, k| {
                    mask | u32::from((y[k] - l[k]).abs() > LATERAL_TOLERANCE) << k
                });
                // SAFETY: the feature was detected above.
                let got = unsafe { scan(&y, &l) };
                assert_eq!(got, want, "{feature} {y:?} {l:?}");
                mixed += usize::from(want != 0 && want != (1 << LANES) - 1);
            }
            assert!(mixed > 1000, "{feature}: too few mixed chunks ({mixed})");
        }
    }

    #[test]
    fn the_vector_logistic_is_the_scalar_one_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut xs: Vec<f32> = (0..80_000).map(|_| rng.random_range(-60.0..60.0)).collect();
        xs.extend([
            -50.0,
            50.0,
            -49.999_996,
            50.000_004,
            -0.0,
            0.0,
            1e-30,
            -1e30,
            1e30,
            f32::MIN,
            f32::MAX,
        ]);
        xs.resize(xs.len().div_ceil(LANES) * LANES, 0.5);
        type Logistic16 = unsafe fn(&[f32; LANES]) -> [f32; LANES];
        let builds: [(&str, Logistic16); 2] =
            [("avx2", logistic16_avx2), ("avx512f", logistic16_avx512)];
        for (feature, logistic16) in builds {
            if !has(feature) {
                continue;
            }
            for x16 in xs.chunks(LANES) {
                let x16: &[f32; LANES] = x16.try_into().unwrap();
                // SAFETY: the feature was detected above.
                let got = unsafe { logistic16(x16) };
                let want: Vec<f32> = x16.iter().map(|x| logistic(*x)).collect();
                assert_eq!(bits(&got), bits(&want), "{feature} {x16:?}");
            }
        }
    }

    /// Row copies in registers copy exactly the row, whatever its length,
    /// and touch nothing past it.
    #[test]
    fn register_row_copies_copy_the_row_and_nothing_else() {
        /// `copy_reg` inlined into an AVX2 function, as the relaxation
        /// runs it.
        #[target_feature(enable = "avx2")]
        fn copy_avx2(dst: &mut [f32], src: &[f32]) {
            // SAFETY: compiled for AVX2.
            unsafe { copy_reg::<Avx2>(dst, src) }
        }
        if !has("avx2") {
            return;
        }
        for n in 0..=40 {
            let src: Vec<f32> = (0..n).map(|i| i as f32 + 0.5).collect();
            let mut dst = vec![-1.0f32; n + 1];
            // SAFETY: the CPU has AVX2, checked above.
            unsafe { copy_avx2(&mut dst[..n], &src) };
            assert_eq!(&dst[..n], &src[..], "length {n}");
            assert_eq!(dst[n], -1.0, "length {n}: the cell after the row");
        }
    }

    /// The sweep with its skipped registers against the portable passes,
    /// on fields where registers lie wholly below the clamp, wholly above
    /// it or straddle it, with leftover cells that one AVX2 register
    /// covers in part (441, 15) or not at all (50).
    #[test]
    fn the_sweep_equals_the_portable_passes_bit_for_bit() {
        type Sweep = unsafe fn(&mut NeuralField, f32) -> f32;
        let builds: [(&str, Sweep, usize); 2] = [
            ("avx2", NeuralField::update_activity_avx2, 8),
            ("avx512f", NeuralField::update_activity_avx512, 16),
        ];
        for (feature, sweep, width) in builds {
            if !has(feature) {
                continue;
            }
            for cells in [21 * 21, 16, 15, 50] {
                let axes = [AxisConfig {
                    name: "a".into(),
                    unit: "u".into(),
                    min: 0.0,
                    max: 1.0,
                    cells,
                    limit: None,
                }];
                let space = ActionSpace::new(&axes);
                let cfg = FieldConfig::default();
                let mut rng = ChaCha8Rng::seed_from_u64(9);
                let mut skipped = 0;
                for round in 0..200 {
                    let mut a = NeuralField::new(&cfg, &space);
                    for i in 0..cells {
                        // Registers of deeply inhibited cells, of cells
                        // around the logistic's steep part, and of both.
                        let deep = match (i / width + round) % 3 {
                            0 => false,
                            1 => true,
                            _ => i % width != 5,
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
                    // SAFETY: the feature was detected above.
                    let fast = unsafe { sweep(&mut a, global) };
                    let portable = b.update_activity(global);
                    let at = format!("{feature} {cells} round {round}");
                    assert_eq!(fast.to_bits(), portable.to_bits(), "{at}");
                    assert_eq!(bits(&a.z), bits(&b.z), "{at}");
                    assert_eq!(bits(&a.y), bits(&b.y), "{at}");
                    let floor = logistic(-LOGISTIC_CLAMP).to_bits();
                    skipped += a.y[..cells / LANES * LANES]
                        .chunks(width)
                        .filter(|y| y.iter().all(|y| y.to_bits() == floor))
                        .count();
                }
                if cells >= LANES {
                    assert!(
                        skipped > 0,
                        "{feature} {cells}: no register was all below the clamp"
                    );
                }
            }
        }
    }
}
