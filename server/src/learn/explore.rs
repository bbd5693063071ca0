//! The field input: the Q part, the exploration blob and the suggestions,
//! superimposed additively (eq. 5 and the paper's section II ii).

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::action_space::ActionSpace;
use super::config::Normalisation;

/// Adds `gain * exp(-sum_i (c_i - centre_i)^2 / (2 width_i^2))` to every
/// cell, with centre and widths in (fractional) cell coordinates. The
/// Gaussian is a product of per-axis profiles, so this costs O(M d), not
/// O(M^2); it is the shape of the exploration blob, of suggestions and of
/// the fallback winner.
pub fn add_gaussian_blob(
    space: &ActionSpace,
    centre: &[f64],
    widths: &[f64],
    gain: f64,
    out: &mut [f64],
) {
    let unbounded = vec![(f64::NEG_INFINITY, f64::INFINITY); space.dims()];
    add_gaussian_blob_within(space, centre, widths, &unbounded, gain, out);
}

/// [`add_gaussian_blob`] with each cell's coordinate clamped into
/// `bounds[i]` before its distance from the centre is taken: the cells of
/// an axis's overhang, which all give the limit's action, then all get
/// the weight of the limit's cell, so that an inhibitory suggestion at
/// full speed rules out every cell that means full speed, not only the
/// one at 4. Unbounded axes are exactly [`add_gaussian_blob`].
pub fn add_gaussian_blob_within(
    space: &ActionSpace,
    centre: &[f64],
    widths: &[f64],
    bounds: &[(f64, f64)],
    gain: f64,
    out: &mut [f64],
) {
    let d = space.dims();
    let mut profiles: Vec<Vec<f64>> = Vec::with_capacity(d);
    for i in 0..d {
        let m = space.axes()[i].cells;
        let w = widths[i].max(1e-9);
        let (lo, hi) = bounds[i];
        profiles.push(
            (0..m)
                .map(|c| {
                    let t = ((c as f64).clamp(lo, hi) - centre[i]) / w;
                    (-0.5 * t * t).exp()
                })
                .collect(),
        );
    }
    // Row by row along the last axis: the product over the outer axes is
    // formed once per row, in the same order as per cell (gain, then axis
    // 0, 1, ...), so every value is the same to the bit, and the row
    // itself is one vectorised multiply-add.
    let (outer, last) = profiles.split_at(d - 1);
    let last = &last[0];
    let mut coords = vec![0usize; d - 1];
    let rows = space.cells() / last.len();
    for row in out.chunks_mut(last.len()).take(rows) {
        let mut v = gain;
        for (p, c) in outer.iter().zip(&coords) {
            v *= p[*c];
        }
        for (o, p) in row.iter_mut().zip(last) {
            *o += v * p;
        }
        // Odometer step over the outer coordinates.
        for i in (0..d - 1).rev() {
            coords[i] += 1;
            if coords[i] < outer[i].len() {
                break;
            }
            coords[i] = 0;
        }
    }
}

/// What eq. (5) is given as y^smm: min-max scaling to [0, 1] (SPEC.md's
/// choice, not the paper's; it keeps the field constants independent of
/// the scale of Q). A flat map becomes all zeros rather than 0/0.
pub fn normalise(mode: Normalisation, y: &mut [f64]) {
    if mode == Normalisation::None {
        return;
    }
    let (lo, hi) = y
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(*v), hi.max(*v))
        });
    let span = hi - lo;
    if span > 1e-12 && span.is_finite() {
        y.iter_mut().for_each(|v| *v = (*v - lo) / span);
    } else {
        y.iter_mut().for_each(|v| *v = 0.0);
    }
}

/// Where the exploration blob of this decision went (kept for dashboards
/// and for the `explored` flag).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StochBlob {
    pub cell: usize,
}

/// Eq. (5): u = T * y^stoch + (1 - T) * y^smm, where y^stoch is a Gaussian
/// blob of height 1 and width `sigma_stoch` cells on a uniformly drawn cell.
/// `u` holds the (normalised) y^smm on entry. With T = 0 nothing is drawn,
/// so greedy decisions leave the random stream untouched.
pub fn add_exploration(
    space: &ActionSpace,
    temperature: f64,
    sigma_stoch: f64,
    rng: &mut impl Rng,
    u: &mut [f64],
) -> Option<StochBlob> {
    if temperature <= 0.0 {
        return None;
    }
    u.iter_mut().for_each(|v| *v *= 1.0 - temperature);
    let cell = rng.random_range(0..space.cells());
    let centre: Vec<f64> = space.coords_vec(cell).iter().map(|c| *c as f64).collect();
    let widths = vec![sigma_stoch; space.dims()];
    add_gaussian_blob(space, &centre, &widths, temperature, u);
    Some(StochBlob { cell })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::config::AxisConfig;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn space(cells: &[usize]) -> ActionSpace {
        let axes: Vec<AxisConfig> = cells
            .iter()
            .map(|c| AxisConfig {
                name: "a".into(),
                unit: "u".into(),
                min: 0.0,
                max: 1.0,
                cells: *c,
                limit: None,
            })
            .collect();
        ActionSpace::new(&axes)
    }

    #[test]
    fn blob_peaks_at_its_centre_in_any_dimension() {
        for shape in [vec![9], vec![9, 7], vec![5, 6, 7]] {
            let s = space(&shape);
            let centre: Vec<f64> = shape.iter().map(|m| (m / 2) as f64).collect();
            let mut out = vec![0.0; s.cells()];
            add_gaussian_blob(&s, &centre, &vec![1.5; shape.len()], 2.0, &mut out);
            let c: Vec<usize> = shape.iter().map(|m| m / 2).collect();
            let peak = s.index(&c);
            let (argmax, max) =
                out.iter().enumerate().fold(
                    (0, f64::MIN),
                    |b, (i, v)| if *v > b.1 { (i, *v) } else { b },
                );
            assert_eq!(argmax, peak);
            assert!((max - 2.0).abs() < 1e-12);
        }
    }

    #[test]
    fn flat_input_normalises_to_zero_not_nan() {
        let mut y = vec![0.5; 10];
        normalise(Normalisation::MinMax, &mut y);
        assert!(y.iter().all(|v| *v == 0.0));
        let mut y = vec![1.0, 3.0, 2.0];
        normalise(Normalisation::MinMax, &mut y);
        assert_eq!(y, vec![0.0, 1.0, 0.5]);
    }

    #[test]
    fn exploration_mixes_by_temperature() {
        let s = space(&[11, 11]);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut u = vec![1.0; s.cells()];
        assert!(add_exploration(&s, 0.0, 2.0, &mut rng, &mut u).is_none());
        assert!(u.iter().all(|v| *v == 1.0));
        let blob = add_exploration(&s, 1.0, 2.0, &mut rng, &mut u).unwrap();
        assert!((u[blob.cell] - 1.0).abs() < 1e-12);
        assert!(u.iter().all(|v| *v <= 1.0 + 1e-12));
    }
}
