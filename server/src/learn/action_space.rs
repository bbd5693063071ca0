//! The geometry of the d-dimensional action field: cells, strides and the
//! mapping between cell coordinates and action units.
//!
//! Cells are stored row-major with the first axis outermost, the layout of
//! the snapshots' nested arrays. Nothing here assumes d = 2.

use serde::{Deserialize, Serialize};

use super::config::AxisConfig;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ActionSpace {
    axes: Vec<AxisConfig>,
    strides: Vec<usize>,
    cells: usize,
}

impl ActionSpace {
    /// Builds the space; `axes` must have passed config validation.
    pub fn new(axes: &[AxisConfig]) -> Self {
        let mut strides = vec![1usize; axes.len()];
        for i in (0..axes.len().saturating_sub(1)).rev() {
            strides[i] = strides[i + 1] * axes[i + 1].cells;
        }
        let cells = axes.iter().map(|a| a.cells).product();
        ActionSpace {
            axes: axes.to_vec(),
            strides,
            cells,
        }
    }

    pub fn dims(&self) -> usize {
        self.axes.len()
    }

    pub fn cells(&self) -> usize {
        self.cells
    }

    pub fn axes(&self) -> &[AxisConfig] {
        &self.axes
    }

    pub fn shape(&self) -> impl Iterator<Item = usize> + '_ {
        self.axes.iter().map(|a| a.cells)
    }

    pub fn stride(&self, axis: usize) -> usize {
        self.strides[axis]
    }

    /// Coordinates of a flat cell index, written into `out` (length d).
    pub fn coords(&self, mut index: usize, out: &mut [usize]) {
        for (o, s) in out.iter_mut().zip(&self.strides) {
            *o = index / s;
            index %= s;
        }
    }

    /// Coordinates of a flat cell index as a new vector.
    pub fn coords_vec(&self, index: usize) -> Vec<usize> {
        let mut c = vec![0; self.dims()];
        self.coords(index, &mut c);
        c
    }

    /// Flat index of cell coordinates.
    pub fn index(&self, coords: &[usize]) -> usize {
        coords.iter().zip(&self.strides).map(|(c, s)| c * s).sum()
    }

    /// Action units per cell along an axis (0 for a one-cell axis).
    pub fn cell_width(&self, axis: usize) -> f64 {
        let a = &self.axes[axis];
        if a.cells > 1 {
            (a.max - a.min) / (a.cells - 1) as f64
        } else {
            0.0
        }
    }

    /// A (fractional) cell coordinate along an axis in action units. Step 8
    /// of the paper's algorithm: the action is read off continuously, not
    /// snapped to a cell. A one-cell axis sits at the middle of the actions
    /// it can give ([`AxisConfig::range`]), so that a `limit` moves it too
    /// rather than clamping the axis's middle onto the limit's end.
    pub fn to_action(&self, axis: usize, coord: f64) -> f64 {
        let a = &self.axes[axis];
        if a.cells > 1 {
            a.min + coord * self.cell_width(axis)
        } else {
            let (lo, hi) = a.range();
            0.5 * (lo + hi)
        }
    }

    /// An action value as a fractional cell coordinate (inverse of
    /// [`Self::to_action`]); not clamped.
    pub fn to_coord(&self, axis: usize, value: f64) -> f64 {
        let w = self.cell_width(axis);
        if w > 0.0 {
            (value - self.axes[axis].min) / w
        } else {
            0.0
        }
    }

    /// The nearest cell to an action, clamped into the field.
    pub fn nearest_cell(&self, action: &[f64]) -> usize {
        let mut index = 0;
        for (i, v) in action.iter().enumerate() {
            let m = self.axes[i].cells;
            let c = self.to_coord(i, *v).round().clamp(0.0, (m - 1) as f64) as usize;
            index += c * self.strides[i];
        }
        index
    }

    /// Centre of a cell in action units.
    pub fn cell_center(&self, index: usize) -> Vec<f64> {
        let c = self.coords_vec(index);
        c.iter()
            .enumerate()
            .map(|(i, ci)| self.to_action(i, *ci as f64))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axis(cells: usize, min: f64, max: f64) -> AxisConfig {
        AxisConfig {
            name: "a".into(),
            unit: "u".into(),
            min,
            max,
            cells,
            limit: None,
        }
    }

    #[test]
    fn index_and_coords_round_trip_in_3d() {
        let s = ActionSpace::new(&[axis(3, 0.0, 1.0), axis(4, 0.0, 1.0), axis(5, 0.0, 1.0)]);
        assert_eq!(s.cells(), 60);
        for i in 0..60 {
            assert_eq!(s.index(&s.coords_vec(i)), i);
        }
        assert_eq!(s.stride(0), 20);
        assert_eq!(s.stride(2), 1);
    }

    #[test]
    fn centres_include_both_ends() {
        let s = ActionSpace::new(&[axis(21, -0.5, 0.5)]);
        assert_eq!(s.cell_center(0), vec![-0.5]);
        assert!((s.cell_center(20)[0] - 0.5).abs() < 1e-12);
        assert!((s.cell_center(10)[0]).abs() < 1e-12);
        assert_eq!(s.nearest_cell(&[0.49]), 20);
        assert_eq!(s.nearest_cell(&[7.0]), 20);
    }

    /// A one-cell axis has one action: the middle of what the robot can
    /// do there, which with a limit is the limit's middle, not the axis's.
    #[test]
    fn a_one_cell_axis_acts_at_the_middle_of_its_limit() {
        let mut limited = axis(1, 0.0, 6.0);
        limited.limit = Some([0.0, 2.0]);
        let s = ActionSpace::new(&[axis(1, -1.0, 3.0), limited]);
        assert_eq!(s.cell_center(0), vec![1.0, 1.0]);
    }
}
