//! The dynamic layer of the motor map (dMM): a neural field that relaxes
//! the field input into one winner blob (eq. 8), detects when it has
//! settled (eq. 9), and reads the action off the winner's centre of gravity
//! (step 8 of the paper's algorithm).
//!
//! The field runs once per decision, up to k_max iterations, so it is the
//! learner's hot loop. All buffers live in the struct and are reused, and
//! the global inhibition H_0 and h_1 act through the scalar sum of y, so
//! nothing is ever an M x M product. The lateral input is kept up to date
//! incrementally: at the default beta (14.94) the field is a few cells of
//! blob and its rim, and after the first iterations only those change, so
//! only their changes are spread through the kernel (see
//! [`LATERAL_TOLERANCE`]); when many cells change at once the Gaussian
//! part of the kernel is applied densely instead, as one 1-D pass per axis
//! (it is separable).
//!
//! The field's cells are single precision: a register holds twice as
//! many, which made a step a quarter cheaper (see the README's
//! performance section). The rest of the learner stays in double
//! precision; the field takes its input and gives its activity, gate and
//! centre as f64. The field amplifies rounding while the winner blob
//! forms, so its activities are within a few 1e-4 of a double-precision
//! relaxation, not 1e-6, and where two blobs compete closely the other one
//! may win (the tests below bound both); learning stayed within seed
//! noise.

use super::action_space::ActionSpace;
use super::config::FieldConfig;
use super::winner::{WinnerBlob, WinnerSearch};

#[cfg(target_arch = "x86_64")]
mod sweep;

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
    /// input and, as eq. (9) says, y^dmm = 0, so eq. (7) updates nothing
    /// for this decision (its TD error still reaches earlier traces, and
    /// the state map still adapts).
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
    taps: Vec<f32>,
    /// The kernel's rows along the last axis, for spreading one cell's
    /// change: for each row, its offsets along the other axes
    /// (`dims - 1` per row, flattened), the flat index shift they amount to,
    /// and the product of their taps.
    row_offsets: Vec<isize>,
    row_shift: Vec<isize>,
    row_weight: Vec<f32>,
    z: Vec<f32>,
    y: Vec<f32>,
    /// The activity that `lateral` is the unit kernel of, up to the
    /// rounding of the spreads. It trails y by at most
    /// [`LATERAL_TOLERANCE`] per cell.
    y_lat: Vec<f32>,
    /// w_I u of the relaxation in progress.
    input: Vec<f32>,
    lateral: Vec<f32>,
    /// y of the last relaxation in double precision, as the rest of the
    /// learner reads it.
    settled: Vec<f64>,
    tmp: Vec<f64>,
    /// The dense passes' layout and its three buffers.
    padded: PaddedGrid,
    pad_y: Vec<f32>,
    pad_b: Vec<f32>,
    pad_c: Vec<f32>,
    changed: Vec<usize>,
    /// The 2-D spread's first stage (empty in other dimensions): changes
    /// spread along their rows, zero between spreads; the span of columns
    /// touched in each row ([`EMPTY_SPAN`] if none), and the rows touched.
    stage: Vec<f32>,
    stage_span: Vec<(usize, usize)>,
    stage_rows: Vec<usize>,
    coords: Vec<usize>,
    search: WinnerSearch,
}

/// A span of no columns (start after end).
const EMPTY_SPAN: (usize, usize) = (1, 0);

/// Eq. (8)'s constants in the field's precision, rounded once, so that
/// the portable passes and the vector sweeps multiply by the same values.
#[derive(Clone, Copy)]
struct Rates {
    a: f32,
    /// 1 - a: the share of z(k) that z(k+1) keeps (not `FieldConfig::rest`).
    keep: f32,
    lateral_gain: f32,
    beta: f32,
    half_beta: f32,
}

impl Rates {
    #[inline(always)]
    fn of(c: &FieldConfig) -> Self {
        Rates {
            a: c.a as f32,
            keep: (1.0 - c.a) as f32,
            lateral_gain: (c.w_s * c.w0) as f32,
            beta: c.beta as f32,
            half_beta: (0.5 * c.beta) as f32,
        }
    }
}

/// The field is swept sixteen cells at a time: one AVX-512 register of
/// singles or two AVX2 ones, and the partial sums of [`sum`].
const LANES: usize = 16;

/// Which build of the relaxation runs: the portable loops, or those
/// compiled for AVX2 or AVX-512F with eq. (8)'s vector sweep.
const PORTABLE: u8 = 0;
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
const AVX2: u8 = 1;
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
const AVX512: u8 = 2;

/// Where [`logistic`] clamps its argument: beyond +-50 the logistic is 0
/// or 1 to 2e-22, and 2^n stays a normal number. Every argument at or
/// below -50 gives the same floor, bit for bit, which the vector sweeps
/// write for a whole register of such cells without evaluating it.
pub const LOGISTIC_CLAMP: f32 = 50.0;

/// How far the activity that the lateral input is computed from may
/// trail y, per cell: about one unit in the last place of an activity near
/// 1 in single precision. A cell's change is spread through the kernel only
/// once it exceeds this, so the lateral input (unit kernel, peak 1) is off
/// by at most this times the kernel's sum (about 14 at sigma_w = 1.5 in
/// 2-D), and z by w_s w_0 times that: about 2e-6 at the defaults, the size
/// of the field's own rounding. On top of that each spread rounds the
/// lateral input by about an ulp of it (6e-8 relative), and these add up
/// over a relaxation's spreads (a test bounds both together). Larger
/// values save nothing measurable (1e-6 took the same time), because the
/// cells that change at all change by much more than this until the field
/// has settled.
pub const LATERAL_TOLERANCE: f32 = 1e-7;

/// An empirical factor on the cost of spreading changed cells against
/// the dense passes: the spreads' axpys are a register or two and a
/// scalar tail, the passes' run the whole field long. Chosen on a 21 x
/// 21 field by instructions under callgrind over `step_profile 128 300`:
/// 1 (the plain count of kernel rows) 83.6 M, 2 81.4 M, 3 80.3 M, 4
/// 80.1 M, 5 80.2 M, 8 81.3 M; the dense passes in every iteration
/// 85.6 M. A 15^3 field was timed with it (305 and 322 us against 332
/// and 331 us with 1); 1-D fields were not measured.
const SPREAD_COST: usize = 4;

impl NeuralField {
    pub fn new(cfg: &FieldConfig, space: &ActionSpace) -> Self {
        // Along an axis of m cells no two cells are more than m - 1 apart,
        // so taps beyond that reach nothing: the kernel is cut to what the
        // field can use (the same sums; a configured radius far beyond the
        // field costs no memory).
        let reach = reaches(cfg.kernel_radius, space.shape());
        let r = reach.iter().copied().max().unwrap_or(0) as i64;
        let taps: Vec<f32> = (-r..=r)
            .map(|d| {
                let d = d as f64;
                (-(d * d) / (2.0 * cfg.sigma_w * cfg.sigma_w)).exp() as f32
            })
            .collect();
        let m = space.cells();
        let (row_offsets, row_shift, row_weight) = kernel_rows(space, &taps, &reach);
        let padded = PaddedGrid::new(space, &reach);
        // Only a 2-D field spreads through the stage.
        let (stage_cells, stage_rows) = match space.axes() {
            [rows, _] => (m, rows.cells),
            _ => (0, 0),
        };
        NeuralField {
            cfg: cfg.clone(),
            space: space.clone(),
            taps,
            row_offsets,
            row_shift,
            row_weight,
            z: vec![0.0; m],
            y: vec![0.0; m],
            y_lat: vec![0.0; m],
            input: vec![0.0; m],
            lateral: vec![0.0; m],
            settled: vec![0.0; m],
            tmp: vec![0.0; m],
            pad_y: vec![0.0; padded.total],
            pad_b: vec![0.0; padded.total],
            pad_c: vec![0.0; padded.total],
            padded,
            changed: Vec::with_capacity(m),
            stage: vec![0.0; stage_cells],
            stage_span: vec![EMPTY_SPAN; stage_rows],
            stage_rows: Vec::with_capacity(stage_rows),
            coords: vec![0; space.dims()],
            search: WinnerSearch::new(m),
        }
    }

    pub fn space(&self) -> &ActionSpace {
        &self.space
    }

    /// The activity y^dmm(k) the last relaxation ended with, before the
    /// winner was cut out: settled by eq. (9), or, when it reached k_max
    /// without settling, the unsettled activity of that last iteration.
    pub fn activity(&self) -> &[f64] {
        &self.settled
    }

    /// Eq. (8) iterated from rest (z at `rest`, 0 by default; y = h = 0) until eq. (9)'s end
    /// detection fires after at least k_min iterations, or k_max is reached:
    ///
    /// z(k+1) = (1 - a) z(k) + a (w_I u - w_h h_1(k) + w_s sum_r' w(r - r') y_r'(k)),
    /// y(k+1) = 1 / (1 + exp(-beta (z(k+1) - 0.5))),
    /// h_i(k+1) = (1 - a_i) h_i(k) + a_i sum_r' y_r'(k),
    ///
    /// settled when |h_1 - h_2| < theta_d.
    pub fn relax(&mut self, u: &[f64]) -> FieldOutcome {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F, checked just above.
            return unsafe { self.relax_avx512(u) };
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            return unsafe { self.relax_avx2(u) };
        }
        self.relax_portable(u)
    }

    /// The same code compiled for AVX2: its loops run eight cells per
    /// instruction instead of four, and eq. (8)'s update of z and y is one
    /// hand-written sweep that skips the logistic where it is at its floor
    /// (see [`sweep`]). No fused multiply-add is enabled, so every
    /// operation rounds as in the portable build and the results are
    /// bit-identical (a test checks this).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn relax_avx2(&mut self, u: &[f64]) -> FieldOutcome {
        self.relax_with::<AVX2>(u)
    }

    /// The same again for AVX-512: sixteen singles per instruction, and
    /// eq. (8)'s update of z and y as one hand-written sweep that skips
    /// the logistic where it is at its floor (see [`sweep`]). (The
    /// `avx512f` target feature is stable from Rust 1.89, the workspace's
    /// rust-version.)
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn relax_avx512(&mut self, u: &[f64]) -> FieldOutcome {
        self.relax_with::<AVX512>(u)
    }

    #[inline(always)]
    fn relax_portable(&mut self, u: &[f64]) -> FieldOutcome {
        self.relax_with::<PORTABLE>(u)
    }

    /// The relaxation itself, with eq. (8)'s update as one of the vector
    /// sweeps or as the portable passes.
    #[inline(always)]
    fn relax_with<const BUILD: u8>(&mut self, u: &[f64]) -> FieldOutcome {
        let c = self.cfg.clone();
        // SPEC.md's start: z at the rest level (0 by default), y and h at 0.
        self.z.fill(c.rest as f32);
        self.y.fill(0.0);
        self.y_lat.fill(0.0);
        self.lateral.fill(0.0);
        // The largest input is w_I <= MAX_GAIN times a field input of at
        // most a Q-value (MAX_Q, unnormalised) plus the suggestions' few
        // 1e12: single precision holds it with room to spare, so the cast
        // never makes an infinity.
        const { assert!(super::config::MAX_GAIN * super::motor_map::MAX_Q * 100.0 < f32::MAX as f64) };
        for (i, ui) in self.input.iter_mut().zip(u) {
            *i = (c.w_input * ui) as f32;
        }
        let (mut h1, mut h2) = (0.0f64, 0.0f64);
        let mut sum_y = 0.0;
        let mut k = 0u32;
        let mut settled = false;
        while k < c.k_max {
            // From rest y is y_lat (zero), so the first iteration has no
            // change to spread.
            if k > 0 {
                self.update_lateral::<BUILD>();
            }
            let global = c.w_h * h1 + c.w_s * c.h0 * sum_y;
            let next_sum = f64::from(self.update::<BUILD>(global as f32));
            h1 = (1.0 - c.a1) * h1 + c.a1 * sum_y;
            h2 = (1.0 - c.a2) * h2 + c.a2 * sum_y;
            sum_y = next_sum;
            k += 1;
            if k >= c.k_min && (h1 - h2).abs() < c.theta_d {
                settled = true;
                break;
            }
        }
        for (s, y) in self.settled.iter_mut().zip(&self.y) {
            *s = f64::from(*y);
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
        match self.search.find(&self.space, &self.settled) {
            Some(WinnerBlob { cells, centre }) => FieldOutcome {
                end: FieldEnd::Winner,
                iterations: k,
                gate: cells,
                coords: centre,
            },
            None => self.fallback(u, k),
        }
    }

    /// Eq. (8)'s z and y for one iteration, by the vector sweep of the
    /// build and the portable passes otherwise (the same bits).
    #[inline(always)]
    fn update<const BUILD: u8>(&mut self, global: f32) -> f32 {
        #[cfg(target_arch = "x86_64")]
        match BUILD {
            // SAFETY: only relax_avx2 asks for it, and relax() calls that
            // only where the CPU has AVX2.
            AVX2 => return unsafe { self.update_activity_avx2(global) },
            // SAFETY: likewise for relax_avx512 and AVX-512F.
            AVX512 => return unsafe { self.update_activity_avx512(global) },
            _ => {}
        }
        self.update_activity(global)
    }

    /// Eq. (8)'s z and y for one iteration, given the global inhibition
    /// w_h h_1 + w_s H_0 sum y; returns the new sum of y. Three plain
    /// passes rather than one, because each on its own vectorises; the sum
    /// runs in sixteen interleaved partial sums, because one running sum
    /// would be a chain of dependent additions as long as the field.
    #[inline(always)]
    fn update_activity(&mut self, global: f32) -> f32 {
        self.update_cells(0, global);
        sum(&self.y)
    }

    /// Eq. (8)'s z and y for the cells from `from` on (the vector sweeps
    /// leave the cells that fill no AVX2 register to this).
    #[inline(always)]
    fn update_cells(&mut self, from: usize, global: f32) {
        let Rates {
            a,
            keep,
            lateral_gain,
            beta,
            half_beta,
        } = Rates::of(&self.cfg);
        let (z, y) = (&mut self.z[from..], &mut self.y[from..]);
        let (input, lateral) = (&self.input[from..], &self.lateral[from..]);
        for ((z, input), lat) in z.iter_mut().zip(input).zip(lateral) {
            *z = keep * *z + a * (input - global + lateral_gain * lat);
        }
        for (y, z) in y.iter_mut().zip(&*z) {
            *y = logistic(beta * z - half_beta);
        }
    }

    /// Eq. (8)'s lateral sum: brings `lateral` to the unit kernel applied
    /// to y, to within
    /// [`LATERAL_TOLERANCE`] per cell of y: the cells that moved further
    /// than that since they were last spread are spread again, by their
    /// change. When so many moved that spreading them costs more than the
    /// separable passes, the passes recompute `lateral` from y instead.
    #[inline(always)]
    fn update_lateral<const BUILD: u8>(&mut self) {
        let dense_from = self.dense_from();
        self.changed.clear();
        let mut dense = false;
        for (c, (y16, l16)) in self
            .y
            .chunks(LANES)
            .zip(self.y_lat.chunks(LANES))
            .enumerate()
        {
            // Most chunks are quiet once the blob has formed: one
            // vectorised test per chunk, then only its moved cells.
            let mut moved = moved_cells::<BUILD>(y16, l16);
            while moved != 0 {
                self.changed
                    .push(c * LANES + moved.trailing_zeros() as usize);
                moved &= moved - 1;
            }
            if self.changed.len() >= dense_from {
                dense = true;
                break;
            }
        }
        if dense {
            self.lateral_gaussian::<BUILD>();
            self.y_lat.copy_from_slice(&self.y);
            return;
        }
        self.spread_changed::<BUILD>();
    }

    /// How many changed cells make the dense passes cheaper than spreading
    /// them (so the scan can stop counting there). Spreading `n` cells
    /// costs about n times the kernel's rows, the dense passes `dims`
    /// passes over the field, with the spreads' share weighted by
    /// [`SPREAD_COST`].
    #[inline(always)]
    fn dense_from(&self) -> usize {
        (self.y.len() * self.space.dims()).div_ceil(self.row_weight.len() * SPREAD_COST)
    }

    /// Eq. (8)'s lateral sum, kept up to date: spreads the change
    /// y - y_lat of every cell in `changed` through the kernel, and brings
    /// their y_lat to y.
    #[inline(always)]
    fn spread_changed<const BUILD: u8>(&mut self) {
        if let [rows, cols] = self.space.axes() {
            let (rows, cols) = (rows.cells, cols.cells);
            return self.spread_changed_2d::<BUILD>(rows, cols);
        }
        for n in 0..self.changed.len() {
            let i = self.changed[n];
            let delta = self.y[i] - self.y_lat[i];
            self.y_lat[i] = self.y[i];
            self.spread::<BUILD>(i, delta);
        }
    }

    /// [`Self::spread_changed`] (eq. 8's lateral sum) on a plane of
    /// `rows` x `cols` cells, the default field's shape, separably: each
    /// change is first spread along its row into `stage`, then each row of
    /// `stage` that was touched is spread across the rows around it, one
    /// axpy per tap over the touched span. The changed cells are the rim
    /// of one blob and share rows, so this is a fraction of the work of
    /// stamping the whole (2R + 1)^2 kernel per cell, in loops long enough
    /// to vectorise. The sums are the same up to single precision's
    /// rounding, not to the bit.
    #[inline(always)]
    fn spread_changed_2d<const BUILD: u8>(&mut self, rows: usize, cols: usize) {
        for n in 0..self.changed.len() {
            let i = self.changed[n];
            let delta = self.y[i] - self.y_lat[i];
            self.y_lat[i] = self.y[i];
            let (row, col) = (i / cols, i % cols);
            let (lo, taps) = clipped_taps(&self.taps, col, cols);
            let hi = lo + taps.len() - 1;
            let start = row * cols + lo;
            axpy::<BUILD>(&mut self.stage[start..start + taps.len()], taps, delta);
            let span = &mut self.stage_span[row];
            if span.0 > span.1 {
                self.stage_rows.push(row);
                *span = (lo, hi);
            } else {
                *span = (span.0.min(lo), span.1.max(hi));
            }
        }
        for n in 0..self.stage_rows.len() {
            let row = self.stage_rows[n];
            let (lo, hi) = std::mem::replace(&mut self.stage_span[row], EMPTY_SPAN);
            let staged = row * cols + lo..=row * cols + hi;
            let (first, row_taps) = clipped_taps(&self.taps, row, rows);
            for (at, &w) in (first..).zip(row_taps) {
                let start = at * cols + lo;
                axpy::<BUILD>(
                    &mut self.lateral[start..=start + (hi - lo)],
                    &self.stage[staged.clone()],
                    w,
                );
            }
            self.stage[staged].fill(0.0);
        }
        self.stage_rows.clear();
    }

    /// One cell's share of eq. (8)'s lateral sum: adds `delta` times the
    /// unit kernel centred on cell `i` to `lateral`, row by row along the
    /// last axis, clipped at the borders (the zero padding of the
    /// separable passes).
    #[inline(always)]
    fn spread<const BUILD: u8>(&mut self, i: usize, delta: f32) {
        let d = self.space.dims();
        self.space.coords(i, &mut self.coords);
        let m_last = self.space.axes()[d - 1].cells;
        let c_last = self.coords[d - 1];
        let (lo, taps) = clipped_taps(&self.taps, c_last, m_last);
        let outer = d - 1;
        'rows: for row in 0..self.row_weight.len() {
            let offsets = &self.row_offsets[row * outer..(row + 1) * outer];
            for (axis, off) in offsets.iter().enumerate() {
                let c = self.coords[axis] as isize + off;
                if c < 0 || c >= self.space.axes()[axis].cells as isize {
                    continue 'rows;
                }
            }
            let start = (i as isize + self.row_shift[row]) as usize - (c_last - lo);
            let w = delta * self.row_weight[row];
            axpy::<BUILD>(&mut self.lateral[start..start + taps.len()], taps, w);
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

    /// Eq. (8)'s lateral sum from scratch: `lateral` := the unit Gaussian
    /// applied to y, one 1-D pass per axis
    /// (axis 0 first) with zero padding at the borders, run in the padded
    /// layout of [`PaddedGrid`] so that every pass is one long shifted axpy
    /// per tap.
    #[inline(always)]
    fn lateral_gaussian<const BUILD: u8>(&mut self) {
        let g = &self.padded;
        // y goes into `pad_y`, which no pass writes, so its padding stays
        // zero without clearing; the passes alternate between the other two.
        let (y, b, c) = (&mut self.pad_y, &mut self.pad_b, &mut self.pad_c);
        for &(cell, at) in &g.rows {
            copy_row::<BUILD>(&mut y[at..at + g.row_len], &self.y[cell..cell + g.row_len]);
        }
        g.pass(y, b, 0, &self.taps);
        for axis in 1..self.space.dims() {
            let (src, dst) = if axis % 2 == 1 {
                (&*b, &mut *c)
            } else {
                (&*c, &mut *b)
            };
            g.pass(src, dst, axis, &self.taps);
        }
        let out = if self.space.dims() % 2 == 1 { &*b } else { &*c };
        for &(cell, at) in &g.rows {
            copy_row::<BUILD>(
                &mut self.lateral[cell..cell + g.row_len],
                &out[at..at + g.row_len],
            );
        }
    }
}

/// The field embedded in a zero-padded box for the dense passes: each axis
/// gets as many cells of padding after its cells as the kernel reaches
/// along it (R, or m - 1 on a shorter axis), which also pads the next row
/// (or slab) from before, and zeros for the farthest read of any pass lie
/// before and after the box. A pass along any axis is then, for every tap,
/// one axpy over each long block of the box with the tap's shift, never a
/// short loop per row with its borders clipped: the taps that fall outside
/// the field read zeros. The sum per cell still runs over the taps in
/// increasing order, as the clipped passes did (a tap outside adds +0), so
/// the result is the same to the bit.
#[derive(Clone, Debug)]
struct PaddedGrid {
    /// Strides of the padded box, the last axis contiguous.
    strides: Vec<usize>,
    /// The kernel's reach along each axis (its padding).
    reach: Vec<usize>,
    /// The part of the box any pass needs, as contiguous blocks: the
    /// cells along all axes but the innermost, which is taken whole with
    /// its padding (every pass reads the padding of its own axis only, and
    /// any other padding it computes holds zeros or is never read for a
    /// cell). Blocks are one long run in 1-D and 2-D, and one slab of the
    /// outermost axis in 3-D, small enough to stay in L1 across the taps.
    blocks: Vec<usize>,
    block_len: usize,
    /// A buffer's length.
    total: usize,
    /// Each contiguous run of cells along the last axis: its first cell's
    /// index and its position in the box.
    rows: Vec<(usize, usize)>,
    row_len: usize,
}

impl PaddedGrid {
    /// `reach[i]`: how far the kernel reaches along axis i, and so the
    /// padding that axis gets.
    fn new(space: &ActionSpace, reach: &[usize]) -> Self {
        let d = space.dims();
        let shape: Vec<usize> = space.shape().collect();
        let (strides, start, total) = padded_layout(&shape, reach);
        // The blocks run over the cells of axes 0..d-2; the last of those
        // axes is spanned by each block, so only the axes before it index
        // the blocks.
        let (block_len, outer) = match d {
            1 => (space.axes()[0].cells, 0),
            _ => (space.axes()[d - 2].cells * strides[d - 2], d - 2),
        };
        let mut blocks = vec![start];
        for (axis, &step) in strides.iter().enumerate().take(outer) {
            blocks = blocks
                .iter()
                .flat_map(|b| (0..space.axes()[axis].cells).map(move |c| b + c * step))
                .collect();
        }
        let row_len = space.axes()[d - 1].cells;
        let mut coords = vec![0; d];
        let rows = (0..space.cells())
            .step_by(row_len)
            .map(|cell| {
                space.coords(cell, &mut coords);
                let at: usize = coords.iter().zip(&strides).map(|(c, s)| c * s).sum();
                (cell, start + at)
            })
            .collect();
        PaddedGrid {
            strides,
            reach: reach.to_vec(),
            blocks,
            block_len,
            total,
            rows,
            row_len,
        }
    }

    /// One 1-D convolution along `axis`, `dst` := taps applied to `src`,
    /// over the needed part of the box. `src` must hold zeros in the
    /// padding along `axis`.
    #[inline(always)]
    fn pass(&self, src: &[f32], dst: &mut [f32], axis: usize, taps: &[f32]) {
        // Only the taps within the axis's reach: the others would read
        // nothing but padding for every cell, and add +0.
        let (r, q) = (taps.len() / 2, self.reach[axis]);
        let taps = &taps[r - q..=r + q];
        let stride = self.strides[axis];
        for &at in &self.blocks {
            let out = &mut dst[at..at + self.block_len];
            let row = |t: usize| {
                let from = at + t * stride - q * stride;
                &src[from..from + self.block_len]
            };
            // The first tap sets the sum (0 + w s is w s for the activities,
            // which are never -0), the others add to it, in order.
            for (o, s) in out.iter_mut().zip(row(0)) {
                *o = taps[0] * s;
            }
            for (t, &w) in taps.iter().enumerate().skip(1) {
                for (o, s) in out.iter_mut().zip(row(t)) {
                    *o += w * s;
                }
            }
        }
    }
}

/// Index of the largest value; ties go to the lowest index, so a decision
/// never depends on anything but the input.
pub fn argmax(v: &[f64]) -> usize {
    // The best value is carried in a register rather than read back
    // through its index each time (half the instructions, run twice a
    // step over the field); the comparisons are the same, so a NaN is
    // never chosen unless it comes first.
    let Some(&first) = v.first() else {
        return 0;
    };
    let (mut best, mut top) = (0, first);
    for (i, &x) in v.iter().enumerate().skip(1) {
        if x > top {
            (best, top) = (i, x);
        }
    }
    best
}

/// The kernel's taps that land inside an axis of `m` cells when centred on
/// cell `c`, with the first cell they land on: the borders clip the
/// kernel (the zero padding of the separable passes).
#[inline(always)]
fn clipped_taps(taps: &[f32], c: usize, m: usize) -> (usize, &[f32]) {
    let r = taps.len() / 2;
    let (lo, hi) = (c.saturating_sub(r), (c + r).min(m - 1));
    (lo, &taps[lo + r - c..=hi + r - c])
}

/// The cells of a chunk (up to [`LANES`]) that moved further than
/// [`LATERAL_TOLERANCE`] from the activity their lateral input was spread
/// from, as a bit per cell. A full chunk is one vector compare and a mask;
/// testing and listing the cells one by one was a branch each (up to 15 %
/// of a step), and `Iterator::any` compiled to such a loop too.
#[inline(always)]
fn moved_cells<const BUILD: u8>(y: &[f32], lateral_from: &[f32]) -> u32 {
    let moved = |k: usize, (y, l): (&f32, &f32)| u32::from((y - l).abs() > LATERAL_TOLERANCE) << k;
    if let (Ok(y), Ok(l)) = (
        <&[f32; LANES]>::try_from(y),
        <&[f32; LANES]>::try_from(lateral_from),
    ) {
        #[cfg(target_arch = "x86_64")]
        match BUILD {
            // SAFETY: only the AVX2 build asks for it, and relax() runs
            // that only where the CPU has AVX2.
            AVX2 => return unsafe { sweep::moved_cells_reg::<sweep::Avx2>(y, l) },
            // SAFETY: likewise for the AVX-512 build and AVX-512F.
            AVX512 => return unsafe { sweep::moved_cells_reg::<sweep::Avx512>(y, l) },
            _ => {}
        }
        let mut mask = 0;
        for (k, cell) in y.iter().zip(l).enumerate() {
            mask |= moved(k, cell);
        }
        return mask;
    }
    y.iter()
        .zip(lateral_from)
        .enumerate()
        .fold(0, |mask, (k, cell)| mask | moved(k, cell))
}

/// `dst[i] += w * src[i]` over the shorter of the two, by the vector
/// build's registers (the same bits) or the plain loop.
#[inline(always)]
fn axpy<const BUILD: u8>(dst: &mut [f32], src: &[f32], w: f32) {
    #[cfg(target_arch = "x86_64")]
    match BUILD {
        // Eight lanes in the AVX-512 build too: the spans are about a
        // dozen cells, which would leave a sixteen-lane register empty.
        // SAFETY: only the two vector builds ask for it, and relax() runs
        // them only where the CPU has AVX2 (AVX-512F implies it).
        AVX2 | AVX512 => return unsafe { sweep::axpy_reg::<sweep::Avx2>(dst, src, w) },
        _ => {}
    }
    axpy_plain(dst, src, w);
}

/// `dst` := `src`, of the same length. The dense passes copy the field
/// into their padded layout and back a row at a time, and a row is a few
/// dozen bytes (21 cells at the defaults), for which a call to `memcpy`
/// cost more than the copy: the vector builds copy it in registers.
#[inline(always)]
fn copy_row<const BUILD: u8>(dst: &mut [f32], src: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    match BUILD {
        // SAFETY: only the two vector builds ask for it, and relax() runs
        // them only where the CPU has AVX2 (AVX-512F implies it).
        AVX2 | AVX512 => return unsafe { sweep::copy_reg::<sweep::Avx2>(dst, src) },
        _ => {}
    }
    dst.copy_from_slice(src);
}

/// [`axpy`] one cell at a time: the portable build, and the vector
/// build's tail.
#[inline(always)]
fn axpy_plain(dst: &mut [f32], src: &[f32], w: f32) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d += w * s;
    }
}

/// The sum of `v` in sixteen interleaved partial sums, which vectorises and
/// does not wait on one addition per element; the order is fixed, so the
/// result is too.
#[inline(always)]
fn sum(v: &[f32]) -> f32 {
    let mut partial = [0.0f32; LANES];
    let chunks = v.chunks_exact(LANES);
    let tail = chunks.remainder();
    for chunk in chunks {
        for (p, x) in partial.iter_mut().zip(chunk) {
            *p += x;
        }
    }
    finish_sum(partial, tail)
}

/// The end of [`sum`]: its partial sums added in order, then the tail.
#[inline(always)]
fn finish_sum(partial: [f32; LANES], tail: &[f32]) -> f32 {
    let tail: f32 = tail.iter().sum();
    partial.iter().sum::<f32>() + tail
}

/// How far the kernel reaches along each axis: along an axis of m cells no
/// two cells are more than m - 1 apart, so taps beyond that reach nothing.
fn reaches(kernel_radius: usize, shape: impl Iterator<Item = usize>) -> Vec<usize> {
    shape.map(|m| kernel_radius.min(m - 1)).collect()
}

/// The padded box of [`PaddedGrid`]: its strides (the last axis
/// contiguous), the zeros before (and after) it for the farthest read of
/// any pass (the outermost axis's, unless that axis is too short to reach
/// as far as an inner one), and a buffer's whole length, zeros included.
/// Saturating, so that [`footprint`] can size any configuration before it
/// is built.
fn padded_layout(cells: &[usize], reach: &[usize]) -> (Vec<usize>, usize, usize) {
    let d = cells.len();
    let mut strides = vec![1usize; d];
    for i in (0..d.saturating_sub(1)).rev() {
        strides[i] = strides[i + 1].saturating_mul(cells[i + 1].saturating_add(reach[i + 1]));
    }
    let start = reach
        .iter()
        .zip(&strides)
        .map(|(q, s)| q.saturating_mul(*s))
        .max()
        .unwrap_or(0);
    let len = cells.first().map_or(0, |c| c.saturating_mul(strides[0]));
    (strides, start, start.saturating_mul(2).saturating_add(len))
}

/// How many values a field of `shape` holds beyond its cells: the three
/// padded buffers and the kernel's rows (each with its offsets, shift and
/// weight). Both grow with the number of axes, as (cells + reach)^d and
/// (2 reach + 1)^(d-1), so a field of many short axes can need far more
/// than its cell count; configuration checks bound this (saturating).
pub fn footprint(kernel_radius: usize, shape: &[usize]) -> usize {
    if shape.contains(&0) {
        return 0;
    }
    let reach = reaches(kernel_radius, shape.iter().copied());
    let (_, _, total) = padded_layout(shape, &reach);
    let outer = shape.len().saturating_sub(1);
    let rows = reach[..outer].iter().fold(1usize, |n, q| {
        n.saturating_mul(q.saturating_mul(2).saturating_add(1))
    });
    total
        .saturating_mul(3)
        .saturating_add(rows.saturating_mul(outer.saturating_add(2)))
}

/// The rows of the d-dimensional unit kernel along the last axis: every
/// combination of offsets -R..=R along the other axes, with the flat index
/// shift it amounts to and the product of its taps (one row, weight 1, in
/// 1-D).
fn kernel_rows(
    space: &ActionSpace,
    taps: &[f32],
    reach: &[usize],
) -> (Vec<isize>, Vec<isize>, Vec<f32>) {
    let outer = space.dims() - 1;
    let r = (taps.len() / 2) as isize;
    let reach: Vec<isize> = reach.iter().map(|&q| q as isize).collect();
    let (mut offsets, mut shifts, mut weights) = (Vec::new(), Vec::new(), Vec::new());
    let mut current: Vec<isize> = reach[..outer].iter().map(|q| -q).collect();
    loop {
        offsets.extend_from_slice(&current);
        shifts.push(
            current
                .iter()
                .enumerate()
                .map(|(axis, o)| o * space.stride(axis) as isize)
                .sum(),
        );
        weights.push(current.iter().map(|o| taps[(o + r) as usize]).product());
        // Odometer over the outer offsets; done when it wraps (at once in 1-D).
        let mut axis = outer;
        loop {
            if axis == 0 {
                return (offsets, shifts, weights);
            }
            axis -= 1;
            current[axis] += 1;
            if current[axis] <= reach[axis] {
                break;
            }
            current[axis] = -reach[axis];
        }
    }
}

/// Eq. (8)'s output nonlinearity 1 / (1 + exp(-x)) in single precision,
/// to within 1e-7 absolute, without calling libm: the relaxation evaluates
/// it for every cell in every iteration, and a call to `exp` cannot be
/// vectorised. exp(-x) is 2^n e^r with n = round(-x / ln 2),
/// |r| <= ln 2 / 2, and e^r its Taylor polynomial of degree 6 (relative
/// error below 2e-7, about f32's own). x is clamped to +-50, where the
/// logistic is 0 or 1 to 2e-22, which keeps 2^n a normal number. Plain
/// multiplications and additions only (no fused multiply-add), so the
/// result is the same bit for bit on every x86-64.
#[inline(always)]
pub fn logistic(x: f32) -> f32 {
    use logistic_constants::{LN2_HI, LN2_LO, ROUND, TAYLOR};
    let t = -x.clamp(-LOGISTIC_CLAMP, LOGISTIC_CLAMP);
    let shifted = t * std::f32::consts::LOG2_E + ROUND;
    let n = shifted - ROUND;
    let r = (t - n * LN2_HI) - n * LN2_LO;
    // Horner's rule, from the highest coefficient down.
    let mut p = TAYLOR[TAYLOR.len() - 1];
    for &c in TAYLOR.iter().rev().skip(1) {
        p = c + r * p;
    }
    let n_bits = shifted.to_bits().wrapping_sub(ROUND.to_bits());
    let two_n = f32::from_bits(n_bits.wrapping_add(127) << 23);
    1.0 / (1.0 + p * two_n)
}

/// The constants of [`logistic`], shared with its vector twin in
/// `field/sweep.rs`.
mod logistic_constants {
    /// Adding 1.5 * 2^23 rounds to an integer and leaves it in the low
    /// mantissa bits.
    pub const ROUND: f32 = 12_582_912.0;
    /// ln 2 in two parts (Cephes's): the first has nine significant bits,
    /// so n LN2_HI is exact for every n the clamp allows.
    pub const LN2_HI: f32 = 355.0 / 512.0;
    pub const LN2_LO: f32 = -2.121_944_4e-4;
    /// e^r's Taylor coefficients 1 / k!, k = 0..=6.
    pub const TAYLOR: [f32; 7] = [
        1.0,
        1.0,
        1.0 / 2.0,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
    ];
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::config::AxisConfig;
    use crate::learn::winner::WinnerBlob;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Single precision's rounding of a sum of the field's values: a few
    /// units in the last place of the larger of 1 and the sum.
    fn single_rounding(sum: f64) -> f64 {
        8.0 * f64::from(f32::EPSILON) * sum.abs().max(1.0)
    }

    /// The first index of the largest value, as the plain definition
    /// gives it: ties to the lowest index, and a NaN never chosen unless
    /// it comes first (then nothing compares greater).
    #[test]
    fn argmax_takes_the_first_of_the_largest() {
        let plain = |v: &[f64]| {
            let mut best = 0;
            for (i, x) in v.iter().enumerate() {
                if *x > v[best] {
                    best = i;
                }
            }
            best
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for case in 0..2000 {
            let n = rng.random_range(1..40);
            let v: Vec<f64> = (0..n)
                .map(|_| match rng.random_range(0..10) {
                    0 if case % 2 == 0 => f64::NAN,
                    1 => 1.0,
                    _ => f64::from(rng.random_range(0..4u8)) / 4.0,
                })
                .collect();
            assert_eq!(argmax(&v), plain(&v), "{v:?}");
        }
        assert_eq!(argmax(&[]), 0);
        assert_eq!(argmax(&[f64::NAN, 2.0]), 0);
        assert_eq!(argmax(&[0.5, 2.0, f64::NAN, 2.0]), 1);
    }

    /// The separable passes equal the direct sum over the truncated kernel
    /// w_0 exp(-||d||^2 / 2 sigma^2), |d_i| <= R, with zero padding.
    #[test]
    fn separable_lateral_equals_the_direct_sum() {
        // Radius 50 reaches past every axis, and the one-cell axes have no
        // neighbours at all along them.
        let cases = [
            (2, vec![13]),
            (2, vec![9, 7]),
            (2, vec![5, 6, 7]),
            (50, vec![13]),
            (50, vec![1, 9]),
            (2, vec![9, 1]),
            (50, vec![9, 1]),
            (50, vec![3, 1, 4]),
        ];
        for (radius, shape) in cases {
            let axes: Vec<AxisConfig> = shape
                .iter()
                .map(|m| AxisConfig {
                    name: "a".into(),
                    unit: "u".into(),
                    min: 0.0,
                    max: 1.0,
                    cells: *m,
                    limit: None,
                })
                .collect();
            let space = ActionSpace::new(&axes);
            let cfg = FieldConfig {
                kernel_radius: radius,
                ..FieldConfig::default()
            };
            let mut f = NeuralField::new(&cfg, &space);
            let mut rng = ChaCha8Rng::seed_from_u64(1);
            f.y.iter_mut().for_each(|v| *v = rng.random_range(0.0..1.0));
            f.lateral_gaussian::<PORTABLE>();
            // The sparse spreads must agree too (every cell spread once).
            let dense = f.lateral.clone();
            f.lateral.fill(0.0);
            f.y_lat.fill(0.0);
            f.changed = (0..space.cells()).collect();
            f.spread_changed::<PORTABLE>();
            for (i, (a, b)) in f.lateral.iter().zip(&dense).enumerate() {
                assert!(
                    f64::from((a - b).abs()) <= single_rounding(f64::from(*b)),
                    "{shape:?} r {radius} cell {i}: {a} vs {b}"
                );
            }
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
                    direct += cfg.w0
                        * (-(d2 as f64) / (2.0 * cfg.sigma_w * cfg.sigma_w)).exp()
                        * f64::from(f.y[j]);
                }
                // `lateral` is the unit Gaussian; relax() applies w_0 once.
                let err = (cfg.w0 * f64::from(f.lateral[i]) - direct).abs();
                assert!(
                    err <= single_rounding(direct),
                    "{shape:?} r {radius} cell {i}: {err}"
                );
            }
        }
    }

    /// A configured radius far beyond the field costs no memory: the
    /// kernel stops where the field does.
    #[test]
    fn a_huge_kernel_radius_is_cut_to_the_field() {
        let cfg = FieldConfig {
            kernel_radius: 1 << 40,
            ..FieldConfig::default()
        };
        for shape in [vec![21, 21], vec![1, 500], vec![15, 15, 15]] {
            let space = space_of(&shape);
            let mut f = NeuralField::new(&cfg, &space);
            let cells = space.cells();
            assert!(f.pad_y.len() <= 16 * cells, "{shape:?}: {}", f.pad_y.len());
            assert!(f.row_weight.len() <= 4 * cells, "{shape:?}");
            let u: Vec<f64> = (0..cells).map(|i| (i % 7) as f64 / 7.0).collect();
            let out = f.relax(&u);
            assert!(out.coords.iter().all(|c| c.is_finite()), "{shape:?}");
        }
    }

    /// What validation bounds is what the field allocates.
    #[test]
    fn the_footprint_is_what_a_field_allocates() {
        for (radius, shape) in [
            (4, vec![21, 21]),
            (4, vec![1, 500]),
            (5, vec![15, 15, 15]),
            (4, vec![7]),
            (2, vec![3, 4, 5, 6]),
            (1 << 40, vec![9, 2, 2]),
        ] {
            let cfg = FieldConfig {
                kernel_radius: radius,
                ..FieldConfig::default()
            };
            let f = NeuralField::new(&cfg, &space_of(&shape));
            let outer = shape.len() - 1;
            assert_eq!(f.row_offsets.len(), f.row_weight.len() * outer);
            let held =
                f.pad_y.len() + f.pad_b.len() + f.pad_c.len() + f.row_weight.len() * (outer + 2);
            assert_eq!(footprint(radius, &shape), held, "{radius} {shape:?}");
        }
        // Twenty axes of two cells: a million cells, billions of values.
        assert!(footprint(4, &[2; 20]) > 1 << 30);
        assert_eq!(footprint(4, &[2; 200]), usize::MAX);
    }

    fn space_of(shape: &[usize]) -> ActionSpace {
        let axes: Vec<AxisConfig> = shape
            .iter()
            .map(|m| AxisConfig {
                name: "a".into(),
                unit: "u".into(),
                min: 0.0,
                max: 1.0,
                cells: *m,
                limit: None,
            })
            .collect();
        ActionSpace::new(&axes)
    }

    #[test]
    fn fast_logistic_is_within_1e_7_of_the_exact_one() {
        let mut worst = 0.0f64;
        for i in -800_000..=800_000 {
            let x = i as f32 * 1e-4;
            let exact = 1.0 / (1.0 + (-f64::from(x)).exp());
            worst = worst.max((f64::from(logistic(x)) - exact).abs());
        }
        for x in [-1e30, -709.0, 709.0, 1e30, f32::MIN, f32::MAX] {
            let y = logistic(x);
            assert!((0.0..=1.0).contains(&y), "{x}: {y}");
        }
        // The vector sweeps write this floor for every argument at or
        // below the clamp without evaluating them.
        let floor = logistic(-LOGISTIC_CLAMP).to_bits();
        for x in [-50.000_004, -51.0, -709.0, -1e30, f32::MIN] {
            assert_eq!(logistic(x).to_bits(), floor, "{x}");
        }
        assert!(worst < 1e-7, "worst error {worst}");
    }

    /// Spreading cell changes one by one lands within the stated tolerance
    /// of the dense passes, after many rounds of random changes to a
    /// mostly quiet field (most cells below the tolerance, a few large),
    /// in 1, 2 and 3 dimensions and with cells at every border.
    #[test]
    fn sparse_lateral_equals_the_dense_one() {
        // Long enough that the up to 7 changes of a round stay below
        // where the dense passes take over (26 cells in 1-D at 101 cells,
        // 25 in 2-D, 8 in 3-D): every round tests the spreads.
        for shape in [vec![101], vec![21, 21], vec![9, 8, 11]] {
            let space = space_of(&shape);
            let cfg = FieldConfig::default();
            let mut f = NeuralField::new(&cfg, &space);
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            let kernel_sum: f32 = f.row_weight.iter().sum::<f32>() * f.taps.iter().sum::<f32>();
            let mut spreads = 0;
            for round in 0..60 {
                // Few cells change at a time, so the sparse path runs.
                for _ in 0..(1 + round % 7) {
                    let i = rng.random_range(0..space.cells());
                    f.y[i] = if rng.random_bool(0.5) {
                        rng.random_range(0.0..1.0)
                    } else {
                        rng.random_range(0.0..LATERAL_TOLERANCE)
                    };
                }
                f.update_lateral::<PORTABLE>();
                assert!(f.changed.len() < f.dense_from(), "{shape:?}: dense passes");
                spreads += f.changed.len();
                let sparse = f.lateral.clone();
                f.lateral_gaussian::<PORTABLE>();
                for (i, (s, d)) in sparse.iter().zip(&f.lateral).enumerate() {
                    assert!(
                        f64::from((s - d).abs())
                            <= f64::from(kernel_sum * LATERAL_TOLERANCE)
                                + single_rounding(f64::from(kernel_sum)),
                        "{shape:?} round {round} cell {i}: {s} vs {d}"
                    );
                }
                f.lateral.copy_from_slice(&sparse);
            }
            assert!(spreads > 100, "{shape:?}: the sparse path hardly ran");
        }
    }

    /// The relaxation as first written: the direct sum over the kernel
    /// and libm's exp, with no tolerance anywhere. The reference the fast
    /// one is held to.
    fn relax_reference(
        cfg: &FieldConfig,
        space: &ActionSpace,
        u: &[f64],
    ) -> (FieldOutcome, Vec<f64>) {
        let m = space.cells();
        let r = cfg.kernel_radius as i64;
        let (mut z, mut y) = (vec![0.0; m], vec![0.0; m]);
        let coords: Vec<Vec<usize>> = (0..m).map(|i| space.coords_vec(i)).collect();
        let (mut h1, mut h2) = (0.0f64, 0.0f64);
        let mut k = 0;
        let mut settled = false;
        while k < cfg.k_max {
            let sum_y: f64 = y.iter().sum();
            let lateral: Vec<f64> = (0..m)
                .map(|i| {
                    let mut acc = 0.0;
                    for j in 0..m {
                        let d2: Option<i64> =
                            coords[i].iter().zip(&coords[j]).try_fold(0, |acc, (a, b)| {
                                let d = *a as i64 - *b as i64;
                                (d.abs() <= r).then_some(acc + d * d)
                            });
                        if let Some(d2) = d2 {
                            acc += (-(d2 as f64) / (2.0 * cfg.sigma_w * cfg.sigma_w)).exp() * y[j];
                        }
                    }
                    acc
                })
                .collect();
            let global = cfg.w_h * h1 + cfg.w_s * cfg.h0 * sum_y;
            for i in 0..m {
                let drive = cfg.w_input * u[i] - global + cfg.w_s * cfg.w0 * lateral[i];
                z[i] = (1.0 - cfg.a) * z[i] + cfg.a * drive;
                y[i] = 1.0 / (1.0 + (-cfg.beta * (z[i] - 0.5)).exp());
            }
            h1 = (1.0 - cfg.a1) * h1 + cfg.a1 * sum_y;
            h2 = (1.0 - cfg.a2) * h2 + cfg.a2 * sum_y;
            k += 1;
            if k >= cfg.k_min && (h1 - h2).abs() < cfg.theta_d {
                settled = true;
                break;
            }
        }
        let mut f = NeuralField::new(cfg, space);
        let out = if !settled {
            FieldOutcome {
                end: FieldEnd::Unsettled,
                iterations: k,
                gate: Vec::new(),
                coords: f.cell_coords(argmax(u)),
            }
        } else {
            match f.search.find(space, &y) {
                Some(WinnerBlob { cells, centre }) => FieldOutcome {
                    end: FieldEnd::Winner,
                    iterations: k,
                    gate: cells,
                    coords: centre,
                },
                None => f.fallback(u, k),
            }
        };
        (out, y)
    }

    /// On seeded inputs (smooth sums of blobs, pure noise as untrained
    /// maps give it, and inputs with a second blob nearly as high), in 1-D,
    /// 2-D and 3-D fields at their defaults, the fast
    /// relaxation, in single precision, ends the same way as the
    /// double-precision reference after the same number of iterations.
    /// Its winner is the reference's, with gates and every activity within
    /// 1e-3 and the centre within 2e-4 cells: the field amplifies rounding
    /// while the blob forms, from about 1e-7 to a few 1e-4. So a rim cell
    /// within 1e-3 of the threshold may fall on the other side of it (the
    /// centre is then not compared), and the competition between two blobs
    /// can tip: there the other blob may win, but only where both rise to
    /// at least 3/4 of the input's peak, and rarely.
    #[test]
    fn relax_equals_the_reference_on_seeded_inputs() {
        let (mut cases, mut other_winner) = (0, 0);
        // Each shape at its own defaults, and 2-D and 3-D fields also at
        // the 2-D constants with the radius they had until session 25 (5),
        // as this test ran them before. A 3-D field at the 2-D constants
        // with radius 4, which no default gives, fails it: 1.4e-3 from the
        // reference on one of its 30 inputs, a near-tie of two blobs
        // (the per-cell spread of 3-D fields accumulates the most
        // rounding).
        let old_2d = FieldConfig {
            kernel_radius: 5,
            ..FieldConfig::default()
        };
        for (shape, cfg) in [
            (vec![41], FieldConfig::for_dims(1)),
            (vec![21, 21], FieldConfig::for_dims(2)),
            (vec![11, 11], FieldConfig::for_dims(2)),
            (vec![7, 7, 7], FieldConfig::for_dims(3)),
            (vec![21, 21], old_2d.clone()),
            (vec![7, 7, 7], old_2d),
        ] {
            let space = space_of(&shape);
            let mut field = NeuralField::new(&cfg, &space);
            let mut rng = ChaCha8Rng::seed_from_u64(17);
            for case in 0..30 {
                let mut u = vec![0.0; space.cells()];
                match case % 3 {
                    0 => u.iter_mut().for_each(|v| *v = rng.random_range(0.0..1.0)),
                    _ => {
                        for height in [1.0, rng.random_range(0.5..0.95)] {
                            let c: Vec<f64> = space
                                .shape()
                                .map(|m| rng.random_range(0.0..(m - 1) as f64))
                                .collect();
                            let w = vec![rng.random_range(1.0..4.0); space.dims()];
                            crate::learn::explore::add_gaussian_blob(
                                &space, &c, &w, height, &mut u,
                            );
                        }
                    }
                }
                crate::learn::explore::normalise(
                    crate::learn::config::Normalisation::MinMax,
                    &mut u,
                );
                let (want, want_y) = relax_reference(&cfg, &space, &u);
                let got = field.relax(&u);
                let what = format!("{shape:?} case {case}");
                cases += 1;
                assert_eq!(got.end, want.end, "{what}");
                assert_eq!(got.iterations, want.iterations, "{what}");
                let cells = |o: &FieldOutcome| o.gate.iter().map(|(c, _)| *c).collect::<Vec<_>>();
                let (got_cells, want_cells) = (cells(&got), cells(&want));
                let shared = got_cells.iter().any(|c| want_cells.contains(c));
                if got_cells == want_cells || shared {
                    // The same blob: only rim cells at the threshold may
                    // fall on the other side of it.
                    for c in got_cells.iter().chain(&want_cells) {
                        if !(got_cells.contains(c) && want_cells.contains(c)) {
                            assert!(
                                (want_y[*c] - 0.5).abs() < 1e-3,
                                "{what}: cell {c} at {} leaves the winner",
                                want_y[*c]
                            );
                        }
                    }
                } else {
                    let peak =
                        |o: &FieldOutcome| o.gate.iter().map(|(c, _)| u[*c]).fold(0.0f64, f64::max);
                    let top = u.iter().copied().fold(0.0f64, f64::max);
                    assert!(case % 3 != 0, "{what}: another winner on noise");
                    for o in [&got, &want] {
                        assert!(peak(o) >= 0.75 * top, "{what}: a winner at {}", peak(o));
                    }
                    other_winner += 1;
                    continue;
                }
                for (c, g) in &got.gate {
                    if let Some((_, w)) = want.gate.iter().find(|(w, _)| w == c) {
                        assert!((g - w).abs() < 1e-3, "{what}: gate {g} vs {w}");
                    }
                }
                if got_cells == want_cells {
                    for (g, w) in got.coords.iter().zip(&want.coords) {
                        assert!((g - w).abs() < 2e-4, "{what}: centre {g} vs {w}");
                    }
                }
                for (g, w) in field.activity().iter().zip(&want_y) {
                    assert!((g - w).abs() < 1e-3, "{what}: activity {g} vs {w}");
                }
            }
        }
        assert!(
            other_winner * 20 <= cases,
            "another winner in {other_winner} of {cases} cases"
        );
    }

    /// The AVX2 and AVX-512 builds of the relaxation give the portable
    /// one's results bit for bit (each where the CPU has it; elsewhere only
    /// the portable one runs).
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn vector_builds_of_the_relaxation_are_bit_identical_to_the_portable_one() {
        let cfg = FieldConfig::default();
        type Relax = unsafe fn(&mut NeuralField, &[f64]) -> FieldOutcome;
        let builds: [(&str, Relax); 2] = [
            ("avx2", NeuralField::relax_avx2),
            ("avx512f", NeuralField::relax_avx512),
        ];
        for (feature, relax) in builds {
            let available = match feature {
                "avx2" => std::arch::is_x86_feature_detected!("avx2"),
                _ => std::arch::is_x86_feature_detected!("avx512f"),
            };
            if !available {
                continue;
            }
            for shape in [vec![21, 21], vec![7, 7, 7], vec![30]] {
                let space = space_of(&shape);
                let mut a = NeuralField::new(&cfg, &space);
                let mut b = NeuralField::new(&cfg, &space);
                let mut rng = ChaCha8Rng::seed_from_u64(23);
                for _ in 0..20 {
                    let u: Vec<f64> = (0..space.cells())
                        .map(|_| rng.random_range(0.0..1.0))
                        .collect();
                    // SAFETY: the feature was detected above.
                    let fast = unsafe { relax(&mut a, &u) };
                    let portable = b.relax_portable(&u);
                    assert_eq!(fast, portable, "{feature} {shape:?}");
                    let bits =
                        |f: &NeuralField| f.y.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&a), bits(&b), "{feature} {shape:?}");
                }
            }
        }
    }
}
