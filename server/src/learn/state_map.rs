//! The state map: a Neural Gas vector quantiser (SM1) and its interpolating
//! read-out (SM2), section IV steps 3, 4, 11, 12 and 14 of the paper.
//!
//! SM1 ranks the reference vectors by distance and adapts all of them with a
//! rank-decaying strength, which is what lets Neural Gas cover every cluster
//! of the input without dead units. SM2 turns the distances into weights
//! that sum to one, so a Q value read through it is an interpolation between
//! the neurons most responsible for the input.

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::config::{StateMapConfig, StateMapInit};
use super::schedule::exp_decay;

/// Below this distance an input is taken to sit on a reference vector, and
/// SM2 becomes one-hot instead of dividing by (almost) zero.
pub const ZERO_DISTANCE: f64 = 1e-9;

/// The reference vectors w_s^(1) and the adaptation counter.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StateMap {
    dim: usize,
    neurons: usize,
    /// Row-major, `neurons x dim`.
    prototypes: Vec<f64>,
    /// Per-dimension distance weights (all 1 when not configured).
    scale: Vec<f64>,
    /// How many prototypes have been set from real inputs (FirstInputs).
    filled: usize,
    /// Learning steps taken: drives sigma(t) and eta(t).
    t: u64,
    schedule: StateMapConfig,
}

/// SM2 activity for one input: weights over neurons that sum to 1, plus the
/// SM1 winner (the nearest neuron).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StateActivity {
    pub sm2: Vec<f64>,
    pub winner: usize,
}

impl StateMap {
    /// A map of `cfg.neurons` reference vectors. With [`StateMapInit::FirstInputs`]
    /// they are placed by the first inputs; uniform initialisation draws
    /// from `rng` now.
    pub fn new(cfg: &StateMapConfig, dim: usize, rng: &mut impl Rng) -> Self {
        let neurons = cfg.neurons;
        let mut prototypes = vec![0.0; neurons * dim];
        let mut filled = 0;
        if let StateMapInit::Uniform { min, max } = &cfg.init {
            for row in prototypes.chunks_mut(dim) {
                for (d, w) in row.iter_mut().enumerate() {
                    *w = if max[d] > min[d] {
                        rng.random_range(min[d]..max[d])
                    } else {
                        min[d]
                    };
                }
            }
            filled = neurons;
        }
        let scale = if cfg.scale.is_empty() {
            vec![1.0; dim]
        } else {
            cfg.scale.clone()
        };
        StateMap {
            dim,
            neurons,
            prototypes,
            scale,
            filled,
            t: 0,
            schedule: cfg.clone(),
        }
    }

    pub fn neurons(&self) -> usize {
        self.neurons
    }

    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Learning steps taken so far.
    pub fn steps(&self) -> u64 {
        self.t
    }

    /// True when the map has its stated size and only finite values: the
    /// guard for a document loaded from outside.
    pub fn is_consistent(&self) -> bool {
        // Prototypes move only towards inputs, which are bounded, so a
        // larger one comes from an edited file, and its squared distances
        // would overflow.
        let bound = super::learner::MAX_INPUT_MAGNITUDE;
        self.prototypes.len() == self.neurons * self.dim
            && self.scale.len() == self.dim
            && self.filled <= self.neurons
            && self.prototypes.iter().all(|v| v.abs() <= bound)
            && self.scale.iter().all(|v| v.is_finite())
    }

    /// Whether this map is the one `cfg` builds for `dim` sensors: the same
    /// size, weights and schedule. A stored map that is not (an edited
    /// file) would otherwise run with constants its configuration refuses.
    pub fn fits(&self, cfg: &StateMapConfig, dim: usize) -> bool {
        let scale_ok = if cfg.scale.is_empty() {
            self.scale.iter().all(|s| *s == 1.0)
        } else {
            self.scale == cfg.scale
        };
        self.dim == dim && self.neurons == cfg.neurons && scale_ok && self.schedule == *cfg
    }

    pub fn prototype(&self, s: usize) -> &[f64] {
        &self.prototypes[s * self.dim..(s + 1) * self.dim]
    }

    /// Before any input has been seen, there is nothing to place the
    /// reference vectors at; the first input places all of them so that
    /// SM2 is defined from the first step on.
    fn ensure_placed(&mut self, x: &[f64]) {
        if self.filled == 0 {
            for row in self.prototypes.chunks_mut(self.dim) {
                row.copy_from_slice(x);
            }
        }
    }

    /// Weighted Euclidean distances from x to every reference vector.
    pub fn distances(&self, x: &[f64], out: &mut Vec<f64>) {
        out.clear();
        out.extend(self.prototypes.chunks(self.dim).map(|w| {
            w.iter()
                .zip(x)
                .zip(&self.scale)
                .map(|((w, x), s)| {
                    let d = s * (x - w);
                    d * d
                })
                .sum::<f64>()
                .sqrt()
        }));
    }

    /// Eq. (3): the SM2 interpolating activation
    /// y_s = (1/||x - w_s||) / sum_i (1/||x - w_i||), optionally restricted
    /// to the `nearest` closest neurons. Exactly one-hot when x sits on a
    /// reference vector, so it never divides by zero.
    pub fn activity(&mut self, x: &[f64], nearest: Option<usize>, out: &mut StateActivity) {
        self.ensure_placed(x);
        let mut dist = std::mem::take(&mut out.sm2);
        self.distances(x, &mut dist);
        let winner = argmin(&dist);
        out.winner = winner;
        if dist[winner] < ZERO_DISTANCE {
            dist.iter_mut().for_each(|v| *v = 0.0);
            dist[winner] = 1.0;
            out.sm2 = dist;
            return;
        }
        let cutoff = match nearest {
            Some(k) if k < self.neurons => kth_smallest(&dist, k),
            _ => f64::INFINITY,
        };
        let mut total = 0.0;
        for d in dist.iter_mut() {
            *d = if *d <= cutoff { 1.0 / *d } else { 0.0 };
            total += *d;
        }
        dist.iter_mut().for_each(|v| *v /= total);
        out.sm2 = dist;
    }

    /// Eq. (2): the SM1 rank activation y_s = exp(-k_s / sigma(t)), where
    /// k_s is the neuron's rank by distance (0 for the nearest).
    pub fn rank_activation(&self, x: &[f64], out: &mut Vec<f64>) {
        let sigma = self.sigma();
        out.clear();
        out.resize(self.neurons, 0.0);
        for (rank, s) in self.nearest(x, self.neurons).into_iter().enumerate() {
            out[s] = rank_value(rank, sigma);
        }
    }

    /// The `count` neurons nearest to x, nearest first, ties broken by
    /// index so that the ranking is deterministic: a selection of the
    /// `count` and a sort of those, never of all N when fewer are needed.
    fn nearest(&self, x: &[f64], count: usize) -> Vec<usize> {
        if count == 0 {
            return Vec::new();
        }
        let mut dist = Vec::with_capacity(self.neurons);
        self.distances(x, &mut dist);
        let mut order: Vec<usize> = (0..self.neurons).collect();
        let by_distance = |a: &usize, b: &usize| dist[*a].total_cmp(&dist[*b]).then(a.cmp(b));
        if count < self.neurons {
            order.select_nth_unstable_by(count - 1, by_distance);
            order.truncate(count);
        }
        order.sort_by(by_distance);
        order
    }

    /// sigma(t) of eq. (2).
    pub fn sigma(&self) -> f64 {
        let c = &self.schedule;
        exp_decay(c.sigma_initial, c.sigma_final, self.t, c.t_max)
    }

    /// eta(t) of eq. (6).
    pub fn eta(&self) -> f64 {
        let c = &self.schedule;
        exp_decay(c.eta_initial, c.eta_final, self.t, c.t_max)
    }

    /// Eq. (6): w_s += eta(t) * y_s^sm1 * (x - w_s), for every neuron, then
    /// one step on the schedules. Under [`StateMapInit::FirstInputs`] the
    /// first N inputs are first copied into the reference vectors.
    pub fn adapt(&mut self, x: &[f64]) {
        self.ensure_placed(x);
        if self.filled < self.neurons {
            let s = self.filled;
            self.prototypes[s * self.dim..(s + 1) * self.dim].copy_from_slice(x);
            self.filled += 1;
        }
        let eta = self.eta();
        let sigma = self.sigma();
        // Ranks whose step eta y_s falls below 1e-12 move nothing, so only
        // the neurons before the first such rank need ranking at all: once
        // sigma has decayed that is about a dozen of N.
        let moves = |rank: usize| eta * rank_value(rank, sigma) >= 1e-12;
        let ranked = (0..self.neurons).take_while(|r| moves(*r)).count();
        for (rank, s) in self.nearest(x, ranked).into_iter().enumerate() {
            let g = eta * rank_value(rank, sigma);
            let row = &mut self.prototypes[s * self.dim..(s + 1) * self.dim];
            for (w, xi) in row.iter_mut().zip(x) {
                *w += g * (xi - *w);
            }
        }
        self.t = self.t.saturating_add(1);
    }
}

/// Eq. (2)'s y^sm1 of the neuron at `rank` (0 for the nearest).
fn rank_value(rank: usize, sigma: f64) -> f64 {
    (-(rank as f64) / sigma).exp()
}

fn argmin(v: &[f64]) -> usize {
    let mut best = 0;
    for (i, x) in v.iter().enumerate() {
        if *x < v[best] {
            best = i;
        }
    }
    best
}

/// The k-th smallest value (1-based k) of `v`, for the SM2 k-nearest
/// option: a selection, not a sort, since only that one value is needed.
fn kth_smallest(v: &[f64], k: usize) -> f64 {
    let mut values = v.to_vec();
    *values.select_nth_unstable_by(k - 1, f64::total_cmp).1
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn cfg(neurons: usize) -> StateMapConfig {
        StateMapConfig {
            neurons,
            t_max: 2000,
            ..StateMapConfig::default()
        }
    }

    #[test]
    fn sm2_sums_to_one_and_is_one_hot_on_a_prototype() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let init = StateMapInit::Uniform {
            min: vec![0.0; 3],
            max: vec![1.0; 3],
        };
        let mut map = StateMap::new(&StateMapConfig { init, ..cfg(16) }, 3, &mut rng);
        let mut act = StateActivity::default();
        for _ in 0..50 {
            let x: Vec<f64> = (0..3).map(|_| rng.random_range(-0.5..1.5)).collect();
            map.activity(&x, None, &mut act);
            let sum: f64 = act.sm2.iter().sum();
            assert!((sum - 1.0).abs() < 1e-12, "sum {sum}");
            assert!(act.sm2.iter().all(|v| v.is_finite() && *v >= 0.0));
            map.activity(&x, Some(4), &mut act);
            assert_eq!(act.sm2.iter().filter(|v| **v > 0.0).count(), 4);
            assert!((act.sm2.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        }
        let on = map.prototype(7).to_vec();
        map.activity(&on, None, &mut act);
        assert_eq!(act.winner, 7);
        for (s, v) in act.sm2.iter().enumerate() {
            assert_eq!(*v, if s == 7 { 1.0 } else { 0.0 });
        }
    }

    #[test]
    fn neural_gas_covers_every_cluster() {
        let centres = [[0.0, 0.0], [5.0, 0.0], [0.0, 5.0], [5.0, 5.0], [2.5, 9.0]];
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut map = StateMap::new(&cfg(10), 2, &mut rng);
        // Feed the clusters in blocks, the hardest order for a quantiser
        // without neighbourhood ranking: early clusters tempt every unit.
        for block in 0..40 {
            let c = centres[block % centres.len()];
            for _ in 0..50 {
                let x = [
                    c[0] + rng.random_range(-0.3..0.3),
                    c[1] + rng.random_range(-0.3..0.3),
                ];
                map.adapt(&x);
            }
        }
        for c in centres {
            let nearest = (0..map.neurons())
                .map(|s| {
                    let w = map.prototype(s);
                    ((w[0] - c[0]).powi(2) + (w[1] - c[1]).powi(2)).sqrt()
                })
                .fold(f64::INFINITY, f64::min);
            assert!(nearest < 0.5, "cluster {c:?} uncovered: nearest {nearest}");
        }
    }

    #[test]
    fn schedules_decay_but_never_freeze() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut map = StateMap::new(&cfg(4), 1, &mut rng);
        assert!((map.sigma() - 10.0).abs() < 1e-12);
        for i in 0..3000 {
            map.adapt(&[i as f64 % 3.0]);
        }
        assert_eq!(map.sigma(), 0.5);
        assert_eq!(map.eta(), 0.01);
        let before = map.prototype(0).to_vec();
        map.adapt(&[100.0]);
        assert_ne!(map.prototype(0), &before[..], "the map froze");
    }

    #[test]
    fn rank_activation_is_one_for_the_winner_and_decays() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let init = StateMapInit::Uniform {
            min: vec![0.0],
            max: vec![10.0],
        };
        let map = StateMap::new(&StateMapConfig { init, ..cfg(5) }, 1, &mut rng);
        let mut y = Vec::new();
        map.rank_activation(&[5.0], &mut y);
        let mut sorted = y.clone();
        sorted.sort_by(|a, b| b.total_cmp(a));
        assert_eq!(sorted[0], 1.0);
        for (rank, v) in sorted.iter().enumerate() {
            assert!((v - (-(rank as f64) / 10.0).exp()).abs() < 1e-12);
        }
    }

    /// Eq. (6) as first written: every neuron ranked by rank_activation's
    /// full sort, the steps below 1e-12 skipped. The partial ranking in
    /// `adapt` must move the reference vectors exactly as this does, early
    /// (sigma 10, all neurons move) and late (sigma 0.5, a dozen move).
    #[test]
    fn partial_ranking_adapts_exactly_as_the_full_ranking() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let config = StateMapConfig {
            t_max: 400,
            ..cfg(64)
        };
        let mut fast = StateMap::new(&config, 4, &mut rng);
        let mut slow = fast.clone();
        for _ in 0..900 {
            let x: Vec<f64> = (0..4).map(|_| rng.random_range(0.0..1.0)).collect();
            fast.adapt(&x);
            slow.ensure_placed(&x);
            if slow.filled < slow.neurons {
                let s = slow.filled;
                slow.prototypes[s * slow.dim..(s + 1) * slow.dim].copy_from_slice(&x);
                slow.filled += 1;
            }
            let mut y = Vec::new();
            slow.rank_activation(&x, &mut y);
            let eta = slow.eta();
            for (row, ys) in slow.prototypes.chunks_mut(slow.dim).zip(&y) {
                let g = eta * ys;
                if g >= 1e-12 {
                    for (w, xi) in row.iter_mut().zip(&x) {
                        *w += g * (xi - *w);
                    }
                }
            }
            slow.t += 1;
            let bits = |m: &StateMap| m.prototypes.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&fast), bits(&slow), "t = {}", slow.t);
        }
    }
}
