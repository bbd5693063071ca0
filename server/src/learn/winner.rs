//! The winner blob: the connected set of cells (axis neighbours) with
//! y > 0.5 that contains the field's largest activity, and its centre of
//! gravity, the action of step 8 of the paper's algorithm.

use super::action_space::ActionSpace;

/// Activity a cell must exceed to belong to a blob: the sigmoid's midpoint.
pub const BLOB_THRESHOLD: f64 = 0.5;

/// A winner blob: its cells with their activities y^dmm, and its centre of
/// gravity in fractional cell coordinates.
#[derive(Clone, Debug, PartialEq)]
pub struct WinnerBlob {
    pub cells: Vec<(usize, f64)>,
    pub centre: Vec<f64>,
}

/// Reusable buffers for the flood fill.
#[derive(Clone, Debug)]
pub struct WinnerSearch {
    seen: Vec<bool>,
    stack: Vec<usize>,
    coords: Vec<usize>,
}

impl WinnerSearch {
    pub fn new(cells: usize) -> Self {
        WinnerSearch {
            seen: vec![false; cells],
            stack: Vec::with_capacity(cells),
            coords: Vec::new(),
        }
    }

    /// The winner blob of `y`, or `None` when no cell exceeds the threshold.
    pub fn find(&mut self, space: &ActionSpace, y: &[f64]) -> Option<WinnerBlob> {
        let peak = super::field::argmax(y);
        if y[peak] <= BLOB_THRESHOLD || !y[peak].is_finite() {
            return None;
        }
        let d = space.dims();
        self.seen.fill(false);
        self.coords.resize(d, 0);
        self.stack.clear();
        self.stack.push(peak);
        self.seen[peak] = true;
        let mut cells = Vec::new();
        let mut centre = vec![0.0; d];
        let mut mass = 0.0;
        while let Some(i) = self.stack.pop() {
            cells.push((i, y[i]));
            space.coords(i, &mut self.coords);
            for (c, ci) in centre.iter_mut().zip(&self.coords) {
                *c += y[i] * *ci as f64;
            }
            mass += y[i];
            for axis in 0..d {
                let stride = space.stride(axis);
                let m = space.axes()[axis].cells;
                let ci = self.coords[axis];
                if ci > 0 {
                    self.visit(i - stride, y);
                }
                if ci + 1 < m {
                    self.visit(i + stride, y);
                }
            }
        }
        // A weighted mean lies within its values, but rounding can carry it
        // a few ulps past the last cell: clamp it back into the field.
        for (axis, c) in centre.iter_mut().enumerate() {
            *c = (*c / mass).clamp(0.0, (space.axes()[axis].cells - 1) as f64);
        }
        cells.sort_unstable_by_key(|(i, _)| *i);
        Some(WinnerBlob { cells, centre })
    }

    fn visit(&mut self, j: usize, y: &[f64]) {
        if !self.seen[j] && y[j] > BLOB_THRESHOLD {
            self.seen[j] = true;
            self.stack.push(j);
        }
    }
}
