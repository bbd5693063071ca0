//! Action suggestions: Gaussian blobs in action units that other agents or
//! higher levels superimpose on an agent's field input (the paper's section
//! II ii). Excitatory blobs pull the winner towards them, inhibitory ones
//! push it away; several add up. Each lives for a number of the receiving
//! agent's decisions.

use serde::{Deserialize, Serialize};

use super::action_space::ActionSpace;
use super::error::StepError;
use super::explore::add_gaussian_blob_within;

/// The narrowest suggestion, as a fraction of a cell: the field cannot
/// tell a narrower blob from a single cell.
pub const MIN_WIDTH_CELLS: f64 = 1e-3;

/// A suggestion as it arrives: centre and width in action units.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Suggestion {
    pub center: Vec<f64>,
    /// Per-axis widths in action units (one value per axis).
    pub width: Vec<f64>,
    /// Positive excites, negative inhibits.
    pub gain: f64,
    /// Remaining decisions of the receiving agent.
    pub ttl_steps: u32,
}

impl Suggestion {
    /// Checks a suggestion against the field before it may touch an agent.
    /// A single width is accepted and applied to every axis.
    pub fn validate(&mut self, space: &ActionSpace, max_ttl: u32) -> Result<(), StepError> {
        let d = space.dims();
        if self.center.len() != d {
            return Err(StepError::BadSuggestionDimension {
                expected: d,
                got: self.center.len(),
            });
        }
        if self.width.len() == 1 && d > 1 {
            self.width = vec![self.width[0]; d];
        }
        if self.width.len() != d {
            return Err(StepError::BadSuggestionDimension {
                expected: d,
                got: self.width.len(),
            });
        }
        if !self.center.iter().all(|v| v.is_finite()) {
            return Err(StepError::NonFinite {
                what: "the suggestion's centre is not a finite number".into(),
            });
        }
        if !self.width.iter().all(|v| v.is_finite()) || !self.gain.is_finite() {
            return Err(StepError::NonFinite {
                what: "the suggestion's width or gain is not a finite number".into(),
            });
        }
        if self.width.iter().any(|w| *w <= 0.0) {
            return Err(StepError::BadSuggestion("width must be > 0".into()));
        }
        // In cell units a centre of 1e300 or a width of 1e-320 would be
        // infinite or zero, and the blob NaN: bounded like sensors, and no
        // narrower than the field can resolve.
        let bound = super::learner::MAX_INPUT_MAGNITUDE;
        let values = self.center.iter().chain(&self.width);
        if values.chain([&self.gain]).any(|v| v.abs() > bound) {
            return Err(StepError::BadSuggestion(format!(
                "centre, width and gain must be within {bound:e} in magnitude"
            )));
        }
        for (i, w) in self.width.iter().enumerate() {
            let cell = space.cell_width(i);
            if *w < cell * MIN_WIDTH_CELLS {
                return Err(StepError::BadSuggestion(format!(
                    "width {w} on axis {i} is below {MIN_WIDTH_CELLS} of a cell ({cell} action units)"
                )));
            }
        }
        if self.ttl_steps == 0 || self.ttl_steps > max_ttl {
            return Err(StepError::BadSuggestion(format!(
                "ttl_steps must be in 1..={max_ttl}, got {}",
                self.ttl_steps
            )));
        }
        Ok(())
    }

    /// Adds this suggestion's blob to the field input. Past an axis's
    /// limit every cell gives the limit's action. To rule an action out,
    /// an inhibition must reach every cell that gives it, so there each
    /// takes the limit cell's weight; to ask for one, a single cell that
    /// gives it is enough, and an excitation keeps its plain blob (spread
    /// over the overhang's 7 cells at full weight, advice near the limit
    /// would outweigh its own centre and pull the winner to the limit).
    pub fn superimpose(&self, space: &ActionSpace, u: &mut [f64]) {
        let d = space.dims();
        let mut centre = Vec::with_capacity(d);
        let mut widths = Vec::with_capacity(d);
        let mut bounds = Vec::with_capacity(d);
        for i in 0..d {
            centre.push(space.to_coord(i, self.center[i]));
            let cw = space.cell_width(i);
            widths.push(if cw > 0.0 { self.width[i] / cw } else { 1.0 });
            bounds.push(match space.axes()[i].limit {
                Some([lo, hi]) if cw > 0.0 && self.gain < 0.0 => {
                    (space.to_coord(i, lo), space.to_coord(i, hi))
                }
                _ => (f64::NEG_INFINITY, f64::INFINITY),
            });
        }
        add_gaussian_blob_within(space, &centre, &widths, &bounds, self.gain, u);
    }
}

/// The suggestions active for one agent, oldest first.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Suggestions {
    active: Vec<Suggestion>,
}

impl Suggestions {
    /// Adds a validated suggestion; beyond `max` the oldest is dropped.
    pub fn push(&mut self, s: Suggestion, max: usize) {
        self.active.push(s);
        while self.active.len() > max {
            self.active.remove(0);
        }
    }

    pub fn len(&self) -> usize {
        self.active.len()
    }

    pub fn is_empty(&self) -> bool {
        self.active.is_empty()
    }

    pub fn iter(&self) -> impl Iterator<Item = &Suggestion> {
        self.active.iter()
    }

    /// Superimposes every active suggestion on `u` and spends one step of
    /// each lifetime. Returns whether any acted.
    pub fn apply_and_age(&mut self, space: &ActionSpace, u: &mut [f64]) -> bool {
        let acted = !self.active.is_empty();
        for s in &self.active {
            s.superimpose(space, u);
        }
        self.active.iter_mut().for_each(|s| s.ttl_steps -= 1);
        self.active.retain(|s| s.ttl_steps > 0);
        acted
    }

    pub fn clear(&mut self) {
        self.active.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::config::LearnerConfig;

    /// An inhibition at full speed reaches every cell that means full
    /// speed: the overhang past the limit takes the limit cell's weight,
    /// where a field without the limit fades over the same cells. An
    /// excitation keeps its plain blob.
    #[test]
    fn an_inhibition_at_the_limit_covers_the_overhang() {
        let mut axes = LearnerConfig::default().axes;
        let with = ActionSpace::new(&axes);
        axes[1].limit = None;
        let without = ActionSpace::new(&axes);
        let mut s = Suggestion {
            center: vec![0.0, 4.0],
            width: vec![0.3, 0.3],
            gain: -1.0,
            ttl_steps: 1,
        };
        let blob = |s: &Suggestion, space: &ActionSpace| {
            let mut u = vec![0.0; space.cells()];
            s.superimpose(space, &mut u);
            u
        };
        let (a, b) = (blob(&s, &with), blob(&s, &without));
        // Steering cell 10 is 0; speed 4 is cell 13.33 of 0..20 over [0, 6].
        let at = |u: &[f64], speed_cell: usize| u[with.index(&[10, speed_cell])];
        let top = at(&a, 14);
        assert!(top < -0.99, "{top}");
        for c in 14..=20 {
            assert_eq!(at(&a, c), top, "cell {c}");
        }
        assert!(at(&b, 20).abs() < 1e-3, "{}", at(&b, 20));
        // Below the limit the two are the same blob.
        for c in 0..=13 {
            assert_eq!(at(&a, c), at(&b, c), "cell {c}");
        }
        // Advice to go at full speed is the plain blob, limit or none.
        s.gain = 1.0;
        assert_eq!(blob(&s, &with), blob(&s, &without));
    }
}
