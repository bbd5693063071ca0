//! The state map: a Neural Gas vector quantiser (SM1) and its interpolating
//! read-out (SM2), section IV steps 3, 4, 11, 12 and 14 of the paper.
//!
//! SM1 ranks the reference vectors by distance and adapts all of them with a
//! rank-decaying strength, which is what lets Neural Gas cover every cluster
//! of the input without dead units. SM2 turns the distances into weights
//! that sum to one, so a Q value read through it is an interpolation between
//! the neurons most responsible for the input.
//!
//! With `kind: growing` SM1 is instead Fritzke's (1995) Growing Neural Gas,
//! the paper's outlook: the map starts small and inserts neurons where the
//! accumulated quantisation error is largest, up to `neurons`. Its indices
//! stay dense (0..neurons()): a removed neuron's slot is taken by the last
//! one (swap-remove), and [`Change`] tells the owner of per-neuron data
//! (the Q-maps) what moved. Data held elsewhere (an agent's pending SM2
//! vector and Q(lambda) traces) is stamped with [`StateMap::topology`] and
//! checked with [`StateMap::same_neuron`], so that credit for a neuron
//! that has since gone, or whose index another neuron took, is dropped
//! rather than given to whichever neuron holds that index now.

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::config::{StateMapConfig, StateMapInit, StateMapKind};
use super::field::argmax;
use super::schedule::exp_decay;

/// Below this distance an input is taken to sit on a reference vector, and
/// SM2 becomes one-hot instead of dividing by (almost) zero.
pub const ZERO_DISTANCE: f64 = 1e-9;

/// The reference vectors w_s^(1) and the adaptation counter.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StateMap {
    dim: usize,
    /// The current number of neurons: fixed for Neural Gas, between 2 and
    /// `schedule.neurons` for a growing map.
    neurons: usize,
    /// Row-major, `neurons x dim`.
    prototypes: Vec<f64>,
    /// Per-dimension distance weights (all 1 when not configured).
    scale: Vec<f64>,
    /// How many prototypes have been set from real inputs (FirstInputs).
    filled: usize,
    /// Learning steps taken: drives sigma(t) and eta(t), and a growing
    /// map's insertions.
    t: u64,
    schedule: StateMapConfig,
    /// A growing map's edges and errors; absent for Neural Gas, whose
    /// documents then read exactly as before the option existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    growth: Option<Growth>,
}

/// What Growing Neural Gas keeps beside the reference vectors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Growth {
    /// Undirected edges, each once with `a < b`.
    edges: Vec<Edge>,
    /// Fritzke's accumulated error E_s: squared weighted distances.
    error: Vec<f64>,
    /// Per neuron, the topology version at which its index got the neuron
    /// it holds now: what [`StateMap::same_neuron`] compares a stamp with.
    since: Vec<u64>,
    /// One more at every removal and insertion.
    version: u64,
}

/// The highest topology version a loaded document may hold. The version
/// grows by one per insertion or removal, at most a few per step, so no
/// run reaches this; a document beyond it was edited, and its next
/// increments would wrap the version below the neurons' stamps (writing a
/// checkpoint its own loader refuses) or, in a debug build, panic half
/// way through a removal.
const MAX_TOPOLOGY_VERSION: u64 = u64::MAX / 2;

/// An edge of the Growing Neural Gas between neurons `a < b`, `age` steps
/// since it was last refreshed by an input whose two nearest neurons these
/// were.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Edge {
    pub a: usize,
    pub b: usize,
    pub age: u32,
}

impl Edge {
    fn touches(&self, s: usize) -> bool {
        self.a == s || self.b == s
    }

    /// The other end, when `s` is one.
    fn other(&self, s: usize) -> Option<usize> {
        match (self.a == s, self.b == s) {
            (true, _) => Some(self.b),
            (_, true) => Some(self.a),
            _ => None,
        }
    }
}

/// A change of a growing map's neurons, for whoever keeps per-neuron data
/// indexed like them (the Q-maps), to be applied in the order given.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Change {
    /// Neuron `removed` went, and the last neuron, index `last`, now has
    /// its index; nothing moved when the two are equal.
    Removed { removed: usize, last: usize },
    /// Neuron `new` (the new last index) was inserted halfway between
    /// neurons `q` and `f`.
    Inserted { new: usize, q: usize, f: usize },
}

/// SM2 activity for one input: weights over neurons that sum to 1, plus the
/// SM1 winner (the nearest neuron), and the map's topology version they
/// were computed at.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StateActivity {
    pub sm2: Vec<f64>,
    pub winner: usize,
    #[serde(default)]
    pub topology: u64,
}

impl StateMap {
    /// A map of `cfg.neurons` reference vectors. With [`StateMapInit::FirstInputs`]
    /// they are placed by the first inputs; uniform initialisation draws
    /// from `rng` now.
    pub fn new(cfg: &StateMapConfig, dim: usize, rng: &mut impl Rng) -> Self {
        let growing = cfg.kind == StateMapKind::Growing;
        let neurons = if growing {
            cfg.growing.start
        } else {
            cfg.neurons
        };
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
        let growth = growing.then(|| Growth {
            edges: Vec::new(),
            error: vec![0.0; neurons],
            since: vec![0; neurons],
            version: 0,
        });
        StateMap {
            dim,
            neurons,
            prototypes,
            scale,
            filled,
            t: 0,
            schedule: cfg.clone(),
            growth,
        }
    }

    /// The current number of neurons; indices 0..neurons() are all live.
    pub fn neurons(&self) -> usize {
        self.neurons
    }

    /// The most neurons this map can hold (`state_map.neurons`): what
    /// per-neuron storage such as the Q-maps is allocated for.
    pub fn capacity(&self) -> usize {
        self.schedule.neurons
    }

    pub fn is_growing(&self) -> bool {
        self.growth.is_some()
    }

    /// A growing map's edges (none for Neural Gas).
    pub fn edges(&self) -> &[Edge] {
        self.growth.as_ref().map_or(&[], |g| &g.edges)
    }

    /// A growing map's accumulated errors, one per neuron (none for Neural Gas).
    pub fn errors(&self) -> &[f64] {
        self.growth.as_ref().map_or(&[], |g| &g.error)
    }

    /// The topology version: it changes exactly when a neuron is removed
    /// or inserted, and is always 0 for Neural Gas. Data indexed by neuron
    /// and kept across steps outside the map carries the version it was
    /// made at.
    pub fn topology(&self) -> u64 {
        self.growth.as_ref().map_or(0, |g| g.version)
    }

    /// Whether index `s` holds the same neuron now as it did at topology
    /// version `stamp`: false when that neuron has been removed since, or
    /// its index given to another (a later insertion, or the last neuron
    /// moved there by a removal). A stamp from the future (a document
    /// reloaded from before it was taken) trusts nothing.
    pub fn same_neuron(&self, s: usize, stamp: u64) -> bool {
        match &self.growth {
            None => s < self.neurons,
            Some(g) => stamp <= g.version && s < self.neurons && g.since[s] <= stamp,
        }
    }

    /// Eq. (3)'s weights as given at topology version `stamp`, restricted to
    /// the neurons that are still the same ([`StateMap::same_neuron`]): the
    /// others get 0, so that no update reaches a neuron the input never
    /// activated. Borrowed, unchanged, when nothing changed since.
    pub fn surviving<'a>(&self, sm2: &'a [f64], stamp: u64) -> std::borrow::Cow<'a, [f64]> {
        if stamp == self.topology() && sm2.len() == self.neurons {
            return std::borrow::Cow::Borrowed(sm2);
        }
        std::borrow::Cow::Owned(
            sm2.iter()
                .enumerate()
                .map(|(s, w)| if self.same_neuron(s, stamp) { *w } else { 0.0 })
                .collect(),
        )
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
            && (self.growth.is_some() || self.filled <= self.neurons)
            && self.prototypes.iter().all(|v| v.abs() <= bound)
            && self.scale.iter().all(|v| v.is_finite())
            && self
                .growth
                .as_ref()
                .is_none_or(|g| self.growth_is_consistent(g))
    }

    /// A growing map's part of [`StateMap::is_consistent`]: every edge joins
    /// two distinct existing neurons once and is no older than the age
    /// limit, the counts are within the limits (at least the two neurons
    /// Fritzke's step 2 needs, at most `neurons`), the errors are finite,
    /// no index is newer than the topology version (itself far from
    /// overflowing, [`MAX_TOPOLOGY_VERSION`]), and a map still being
    /// placed from its first inputs has not grown yet.
    fn growth_is_consistent(&self, g: &Growth) -> bool {
        let c = &self.schedule.growing;
        let n = self.neurons;
        let mut pairs: Vec<(usize, usize)> = g.edges.iter().map(|e| (e.a, e.b)).collect();
        pairs.sort_unstable();
        pairs.dedup();
        (2..=self.schedule.neurons).contains(&n)
            && self.filled <= c.start
            && (self.filled == c.start || n == c.start)
            && g.error.len() == n
            && g.since.len() == n
            && g.error.iter().all(|e| e.is_finite() && *e >= 0.0)
            && g.version <= MAX_TOPOLOGY_VERSION
            && g.since.iter().all(|v| *v <= g.version)
            && pairs.len() == g.edges.len()
            && g.edges
                .iter()
                .all(|e| e.a < e.b && e.b < n && e.age <= c.max_edge_age)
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
        let size_ok = match cfg.kind {
            StateMapKind::NeuralGas => self.growth.is_none() && self.neurons == cfg.neurons,
            StateMapKind::Growing => self.growth.is_some() && self.neurons <= cfg.neurons,
        };
        self.dim == dim && size_ok && scale_ok && self.schedule == *cfg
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
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            return unsafe { self.distances_avx2(x, out) };
        }
        self.distances_portable(x, out);
    }

    /// [`Self::distances`] compiled for AVX2, four neurons at a time:
    /// each register lane holds one neuron's running sum, which still adds
    /// its coordinates in order, so the distances are the portable ones to
    /// the bit (tested).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn distances_avx2(&self, x: &[f64], out: &mut Vec<f64>) {
        // The docking task's eight sensors, unrolled: the compiler then
        // keeps each block of four neurons in registers (measured: -3.5 %
        // of a step's instructions against the loop over any `dim`).
        if self.dim == 8 {
            return self.distances_by_four::<8>(x, out);
        }
        self.distances_by_four::<0>(x, out);
    }

    /// Four neurons at a time, then the rest one by one, for inputs of
    /// `DIM` coordinates (0: `self.dim`, known only at run time). Each
    /// neuron's sum starts at +0 where `Iterator::sum` starts at -0; the
    /// first term is a square, never -0, so the sums are the same.
    #[inline(always)]
    fn distances_by_four<const DIM: usize>(&self, x: &[f64], out: &mut Vec<f64>) {
        let dim = if DIM == 0 { self.dim } else { DIM };
        debug_assert_eq!(dim, self.dim);
        out.clear();
        out.resize(self.neurons, 0.0);
        let blocks = out
            .chunks_exact_mut(4)
            .zip(self.prototypes.chunks_exact(4 * dim));
        let (xs, scale) = (&x[..dim], &self.scale[..dim]);
        for (o4, w4) in blocks {
            let mut acc = [0.0f64; 4];
            for k in 0..dim {
                for (j, a) in acc.iter_mut().enumerate() {
                    let d = scale[k] * (xs[k] - w4[j * dim + k]);
                    *a += d * d;
                }
            }
            for (o, a) in o4.iter_mut().zip(acc) {
                *o = a.sqrt();
            }
        }
        let done = self.neurons / 4 * 4;
        let rest = self.prototypes[done * dim..].chunks(dim);
        for (o, w) in out[done..].iter_mut().zip(rest) {
            *o = squared_distance(w, x, &self.scale).sqrt();
        }
    }

    #[inline(always)]
    fn distances_portable(&self, x: &[f64], out: &mut Vec<f64>) {
        out.clear();
        out.extend(
            self.prototypes
                .chunks(self.dim)
                .map(|w| squared_distance(w, x, &self.scale).sqrt()),
        );
    }

    /// Eq. (3): the SM2 interpolating activation
    /// y_s = (1/||x - w_s||) / sum_i (1/||x - w_i||), optionally restricted
    /// to the `nearest` closest neurons. Exactly one-hot when x sits on a
    /// reference vector, so it never divides by zero.
    ///
    /// A map that has seen no input yet answers as if the input had placed
    /// every neuron (one-hot on neuron 0) without placing them: reading
    /// the map is not learning, so a greedy step leaves it untouched.
    pub fn activity(&self, x: &[f64], nearest: Option<usize>, out: &mut StateActivity) {
        let mut dist = std::mem::take(&mut out.sm2);
        if self.filled == 0 {
            dist.clear();
            dist.resize(self.neurons, 0.0);
        } else {
            self.distances(x, &mut dist);
        }
        let winner = argmin(&dist);
        out.winner = winner;
        out.topology = self.topology();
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
        for (rank, s) in self.nearest(x, self.neurons).enumerate() {
            out[s] = rank_value(rank, sigma);
        }
    }

    /// The `count` neurons nearest to x, nearest first, ties broken by
    /// index so that the ranking is deterministic: a selection of the
    /// `count` and a sort of those, never of all N when fewer are needed.
    fn nearest(&self, x: &[f64], count: usize) -> impl Iterator<Item = usize> {
        let mut dist = Vec::with_capacity(self.neurons);
        self.distances(x, &mut dist);
        // One integer key per neuron, its distance's bits above its index:
        // a distance is never negative nor NaN, and such floats order as
        // their bits do, so the keys order by distance, then by index, as
        // `total_cmp` would, in one integer comparison. The index makes
        // the keys distinct, so an unstable sort gives the one order.
        let mut order: Vec<u128> = dist
            .iter()
            .zip(0u128..)
            .map(|(d, s)| {
                debug_assert!(d.is_sign_positive() && !d.is_nan());
                (u128::from(d.to_bits()) << 64) | s
            })
            .collect();
        if count == 0 {
            order.clear();
        } else if count < self.neurons {
            order.select_nth_unstable(count - 1);
            order.truncate(count);
        }
        order.sort_unstable();
        // The index is the key's low 64 bits.
        order.into_iter().map(|k| k as u64 as usize)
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

    /// One learning step of SM1 for input x: eq. (6) for Neural Gas, or
    /// Fritzke's steps 2 to 9 for a growing map ([`StateMap::grow`]). The
    /// changes of the neurons, in order, are returned for the owner of the
    /// Q-maps; Neural Gas never has any.
    pub fn adapt(&mut self, x: &[f64]) -> Vec<Change> {
        if self.growth.is_some() {
            return self.grow(x);
        }
        self.adapt_neural_gas(x);
        Vec::new()
    }

    /// Eq. (6): w_s += eta(t) * y_s^sm1 * (x - w_s), for every neuron, then
    /// one step on the schedules. Under [`StateMapInit::FirstInputs`] the
    /// first N inputs are first copied into the reference vectors.
    fn adapt_neural_gas(&mut self, x: &[f64]) {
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
        // (Reserved whole: `take_while` does not know its length, and
        // collecting would grow the list by doubling.)
        let mut steps = Vec::with_capacity(self.neurons);
        steps.extend(
            (0..self.neurons)
                .map(|rank| eta * rank_value(rank, sigma))
                .take_while(|g| *g >= 1e-12),
        );
        for (s, g) in self.nearest(x, steps.len()).zip(steps) {
            step_toward(&mut self.prototypes[s * self.dim..(s + 1) * self.dim], x, g);
        }
        self.t = self.t.saturating_add(1);
    }
}

/// Eq. (6)'s step w += g (x - w) for one reference vector, clamped to
/// the segment from w to x: at g near 1 the rounded step can pass x by an
/// ulp (w = -957930653.8282574, x = 1e9, g = 1 gives 1000000000.0000001),
/// and a reference vector beyond the input bound would make the saved map
/// refuse to load. Inside the segment, as almost always, it is the plain
/// step to the bit. Below g = 1/2 the rounded step cannot leave the
/// segment (it stays within (1 + 2^-53)^2 g of the way, short of the
/// end), so only those steps skip the clamp's cost, which the Neural
/// Gas's dozens of moved neurons a step otherwise pay.
fn step_toward(w: &mut [f64], x: &[f64], g: f64) {
    if g < 0.5 {
        for (w, xi) in w.iter_mut().zip(x) {
            *w += g * (xi - *w);
        }
        return;
    }
    for (w, xi) in w.iter_mut().zip(x) {
        let (lo, hi) = (w.min(*xi), w.max(*xi));
        *w = (*w + g * (xi - *w)).clamp(lo, hi);
    }
}

/// The invariant behind the growing steps' `expect`: [`StateMap::adapt`]
/// calls them only when the map has its growth.
const GROWING: &str = "the growing steps run on growing maps only";

/// Growing Neural Gas (Fritzke 1995, "A growing neural gas network learns
/// topologies"). The distance throughout is the map's weighted one, the
/// same SM2 uses, so that the error that drives insertion is measured in
/// the metric the map quantises in.
impl StateMap {
    fn growth_mut(&mut self) -> &mut Growth {
        self.growth.as_mut().expect(GROWING)
    }

    /// Fritzke's steps 1 to 9 for one input. Under
    /// [`StateMapInit::FirstInputs`] the first `growing.start` inputs only
    /// place the starting neurons (his step 0, with "random" positions
    /// drawn from the input distribution itself).
    fn grow(&mut self, x: &[f64]) -> Vec<Change> {
        self.ensure_placed(x);
        self.t = self.t.saturating_add(1);
        if self.filled < self.schedule.growing.start {
            let s = self.filled;
            self.prototypes[s * self.dim..(s + 1) * self.dim].copy_from_slice(x);
            self.filled += 1;
            return Vec::new();
        }
        let c = self.schedule.growing.clone();
        let (s1, s2, error) = self.two_nearest(x);
        let g = self.growth_mut();
        // Step 3: age every edge of the winner.
        for e in g.edges.iter_mut().filter(|e| e.touches(s1)) {
            e.age = e.age.saturating_add(1);
        }
        // Step 4: the winner accumulates its squared distance.
        g.error[s1] += error;
        // Step 5: the winner and its neighbours move towards x.
        self.move_winner_and_neighbours(x, s1, c.eps_winner, c.eps_neighbour);
        self.connect(s1, s2);
        let mut changes = self.prune(c.max_edge_age);
        if self.t.is_multiple_of(c.insert_every) && self.neurons < self.schedule.neurons {
            changes.extend(self.insert(c.insert_error_decay));
        }
        // Step 9: every error decays, so that old errors count less than
        // recent ones.
        let g = self.growth_mut();
        g.error.iter_mut().for_each(|e| *e *= c.error_decay);
        changes
    }

    /// Fritzke step 2: the nearest neuron s1, the second nearest s2 (ties
    /// to the lower index, like SM1's ranking), and s1's squared weighted
    /// distance for step 4. The map always has at least two neurons.
    fn two_nearest(&self, x: &[f64]) -> (usize, usize, f64) {
        let (mut s1, mut d1) = (usize::MAX, f64::INFINITY);
        let (mut s2, mut d2) = (usize::MAX, f64::INFINITY);
        for (s, w) in self.prototypes.chunks(self.dim).enumerate() {
            let d = squared_distance(w, x, &self.scale);
            if d < d1 || s1 == usize::MAX {
                (s2, d2) = (s1, d1);
                (s1, d1) = (s, d);
            } else if d < d2 || s2 == usize::MAX {
                (s2, d2) = (s, d);
            }
        }
        (s1, s2, d1)
    }

    /// Fritzke step 5: w_s1 += eps_b (x - w_s1), and w_n += eps_n (x - w_n)
    /// for s1's topological neighbours n. Only these move: it is the edges,
    /// not a global ranking, that say which neurons are near the input.
    fn move_winner_and_neighbours(&mut self, x: &[f64], s1: usize, eps_b: f64, eps_n: f64) {
        let g = self.growth.as_ref().expect(GROWING);
        let neighbours: Vec<usize> = g.edges.iter().filter_map(|e| e.other(s1)).collect();
        let dim = self.dim;
        let mut step = |s: usize, eps: f64| {
            step_toward(&mut self.prototypes[s * dim..(s + 1) * dim], x, eps);
        };
        step(s1, eps_b);
        for n in neighbours {
            step(n, eps_n);
        }
    }

    /// Fritzke step 6: the edge s1-s2 gets age 0, created if missing
    /// (competitive Hebbian learning: the two nearest neurons of an input
    /// are neighbours).
    fn connect(&mut self, s1: usize, s2: usize) {
        let (a, b) = (s1.min(s2), s1.max(s2));
        let g = self.growth_mut();
        match g.edges.iter_mut().find(|e| e.a == a && e.b == b) {
            Some(e) => e.age = 0,
            None => g.edges.push(Edge { a, b, age: 0 }),
        }
    }

    /// Fritzke step 7: edges older than a_max go, then the neurons this
    /// left without an edge (no input has had them among its two nearest
    /// while a_max of their neighbours' wins went by). Only neurons that
    /// lost their last edge now go: the starting neurons beyond Fritzke's
    /// two have none until inputs connect them, and must not be removed
    /// for it. Each removal is a swap-remove, in descending index order so
    /// that the last neuron, which takes the removed one's index, is never
    /// itself still to be removed.
    fn prune(&mut self, max_age: u32) -> Vec<Change> {
        let n = self.neurons;
        let g = self.growth_mut();
        let mut lost = vec![false; n];
        g.edges.retain(|e| {
            let keep = e.age <= max_age;
            if !keep {
                (lost[e.a], lost[e.b]) = (true, true);
            }
            keep
        });
        if !lost.contains(&true) {
            return Vec::new();
        }
        for e in &g.edges {
            (lost[e.a], lost[e.b]) = (false, false);
        }
        let mut changes = Vec::new();
        for s in (0..n).rev().filter(|s| lost[*s]) {
            changes.push(self.swap_remove(s));
        }
        changes
    }

    /// Removes neuron `s`, which has no edges: the last neuron takes its
    /// index, prototype, error and edges, and counts as a new neuron at
    /// that index for [`StateMap::same_neuron`].
    fn swap_remove(&mut self, s: usize) -> Change {
        let last = self.neurons - 1;
        let dim = self.dim;
        self.prototypes
            .copy_within(last * dim..(last + 1) * dim, s * dim);
        self.prototypes.truncate(last * dim);
        self.neurons = last;
        let g = self.growth_mut();
        g.version += 1;
        g.error.swap_remove(s);
        g.since.swap_remove(s);
        if s != last {
            g.since[s] = g.version;
            for e in g.edges.iter_mut().filter(|e| e.touches(last)) {
                let other = e.other(last).expect("the edge touches last");
                (e.a, e.b) = (other.min(s), other.max(s));
            }
        }
        Change::Removed { removed: s, last }
    }

    /// Fritzke step 8: a neuron r halfway between the neuron q of largest
    /// error and q's neighbour f of largest error (ties to the lower
    /// index); edge q-f is replaced by q-r and r-f, q's and f's errors are
    /// multiplied by alpha, and r starts with q's new error. Nothing is
    /// inserted if q has no neighbour (it always has one after step 7).
    fn insert(&mut self, alpha: f64) -> Option<Change> {
        let r = self.neurons;
        let g = self.growth_mut();
        let q = argmax(&g.error);
        let f = g
            .edges
            .iter()
            .filter_map(|e| e.other(q))
            .max_by(|a, b| g.error[*a].total_cmp(&g.error[*b]).then(b.cmp(a)))?;
        // r is the new last index, above both q and f.
        g.edges.retain(|e| !(e.touches(q) && e.touches(f)));
        g.edges.push(Edge { a: q, b: r, age: 0 });
        g.edges.push(Edge { a: f, b: r, age: 0 });
        g.error[q] *= alpha;
        g.error[f] *= alpha;
        g.error.push(g.error[q]);
        g.version += 1;
        g.since.push(g.version);
        let dim = self.dim;
        for d in 0..dim {
            let w = 0.5 * (self.prototypes[q * dim + d] + self.prototypes[f * dim + d]);
            self.prototypes.push(w);
        }
        self.neurons += 1;
        Some(Change::Inserted { new: r, q, f })
    }
}

/// The squared weighted distance sum_d (s_d (x_d - w_d))^2: Fritzke's
/// error term, in the metric of [`StateMap::distances`].
fn squared_distance(w: &[f64], x: &[f64], scale: &[f64]) -> f64 {
    w.iter()
        .zip(x)
        .zip(scale)
        .map(|((w, x), s)| {
            let d = s * (x - w);
            d * d
        })
        .sum()
}

/// Eq. (2)'s y^sm1 of the neuron at `rank` (0 for the nearest).
fn rank_value(rank: usize, sigma: f64) -> f64 {
    (-(rank as f64) / sigma).exp()
}

/// The first index of the smallest value, the way [`argmax`] finds the
/// largest.
fn argmin(v: &[f64]) -> usize {
    let Some(&first) = v.first() else {
        return 0;
    };
    let (mut best, mut low) = (0, first);
    for (i, &x) in v.iter().enumerate().skip(1) {
        if x < low {
            (best, low) = (i, x);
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

    /// The vector build of the distances is the plain one to the bit, for
    /// the docking task's eight inputs and others, neuron counts that
    /// fill no block of four, scaled coordinates, and inputs on a
    /// reference vector (a zero distance).
    #[test]
    fn vector_distances_are_the_portable_ones() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for (neurons, dim) in [(128, 8), (7, 8), (13, 3), (4, 1), (9, 12), (3, 5)] {
            let init = StateMapInit::Uniform {
                min: vec![-2.0; dim],
                max: vec![2.0; dim],
            };
            let scale: Vec<f64> = (0..dim).map(|k| [1.0, 3.0, 0.2, 0.0][k % 4]).collect();
            let c = StateMapConfig {
                init,
                scale,
                ..cfg(neurons)
            };
            let map = StateMap::new(&c, dim, &mut rng);
            for trial in 0..20 {
                let x: Vec<f64> = if trial == 0 {
                    map.prototype(neurons / 2).to_vec()
                } else {
                    (0..dim).map(|_| rng.random_range(-3.0..3.0)).collect()
                };
                let (mut fast, mut plain) = (vec![1.0; 2], Vec::new());
                map.distances(&x, &mut fast);
                map.distances_portable(&x, &mut plain);
                let bits = |v: &[f64]| v.iter().map(|d| d.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&fast), bits(&plain), "{neurons} x {dim}");
                let mut by_four = Vec::new();
                map.distances_by_four::<0>(&x, &mut by_four);
                assert_eq!(bits(&by_four), bits(&plain), "{neurons} x {dim}, any dim");
            }
        }
    }

    #[test]
    fn sm2_sums_to_one_and_is_one_hot_on_a_prototype() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let init = StateMapInit::Uniform {
            min: vec![0.0; 3],
            max: vec![1.0; 3],
        };
        let map = StateMap::new(&StateMapConfig { init, ..cfg(16) }, 3, &mut rng);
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

    /// A full step (eta 1) onto an input at the bound lands on it, not an
    /// ulp past, so the map stays one that loads: unclamped, the example
    /// below gave 1000000000.0000001 and `is_consistent` refused the map.
    #[test]
    fn a_full_step_onto_the_input_bound_stays_within_it() {
        let (w0, x) = (
            -957_930_653.828_257_4,
            super::super::learner::MAX_INPUT_MAGNITUDE,
        );
        assert!(w0 + 1.0 * (x - w0) > x, "the example no longer overshoots");
        let mut w = [w0];
        step_toward(&mut w, &[x], 1.0);
        assert_eq!(w[0], x);
        let init = StateMapInit::Uniform {
            min: vec![w0],
            max: vec![w0],
        };
        let sched = StateMapConfig {
            init,
            eta_initial: 1.0,
            eta_final: 1.0,
            ..cfg(1)
        };
        let mut map = StateMap::new(&sched, 1, &mut ChaCha8Rng::seed_from_u64(1));
        map.adapt(&[x]);
        assert_eq!(map.prototype(0), [x]);
        assert!(map.is_consistent());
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

    fn growing(max: usize, insert_every: u64) -> StateMapConfig {
        StateMapConfig {
            neurons: max,
            kind: StateMapKind::Growing,
            growing: crate::learn::config::GrowingConfig {
                insert_every,
                ..Default::default()
            },
            ..StateMapConfig::default()
        }
    }

    /// Two unit squares 10 apart, the clusters a topology learner must
    /// keep apart.
    fn two_squares(rng: &mut ChaCha8Rng) -> [f64; 2] {
        let left = rng.random_bool(0.5);
        let x0 = if left { 0.0 } else { 10.0 };
        [x0 + rng.random_range(0.0..1.0), rng.random_range(0.0..1.0)]
    }

    /// Mean distance from held-out inputs to their nearest reference vector.
    fn quantisation_error(map: &StateMap, samples: &[[f64; 2]]) -> f64 {
        let mut d = Vec::new();
        let total: f64 = samples
            .iter()
            .map(|x| {
                map.distances(x, &mut d);
                d.iter().copied().fold(f64::INFINITY, f64::min)
            })
            .sum();
        total / samples.len() as f64
    }

    /// Every edge joins two distinct neurons that exist, once.
    fn assert_edges_valid(map: &StateMap) {
        let mut pairs = Vec::new();
        for e in map.edges() {
            assert!(
                e.a < e.b && e.b < map.neurons(),
                "{e:?} in {} neurons",
                map.neurons()
            );
            pairs.push((e.a, e.b));
        }
        pairs.sort_unstable();
        pairs.dedup();
        assert_eq!(pairs.len(), map.edges().len(), "duplicate edge");
        assert_eq!(map.errors().len(), map.neurons());
        assert!(map.is_consistent());
    }

    #[test]
    fn growing_map_grows_to_its_maximum_and_covers_two_clusters() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut map = StateMap::new(&growing(20, 100), 2, &mut rng);
        assert_eq!((map.neurons(), map.capacity()), (2, 20));
        let held_out: Vec<[f64; 2]> = (0..500).map(|_| two_squares(&mut rng)).collect();
        // The starting placement: two of the first inputs.
        let mut start = map.clone();
        start.adapt(&two_squares(&mut ChaCha8Rng::seed_from_u64(5)));
        start.adapt(&two_squares(&mut ChaCha8Rng::seed_from_u64(6)));
        let initial = quantisation_error(&start, &held_out);
        for _ in 0..5000 {
            map.adapt(&two_squares(&mut rng));
            assert_edges_valid(&map);
        }
        assert_eq!(map.neurons(), 20);
        let trained = quantisation_error(&map, &held_out);
        // 10 neurons spread over a unit square are about 0.12 from an input.
        assert!(trained < 0.2, "quantisation error {trained}");
        assert!(initial > 0.3, "the bound proves nothing: {initial}");
        // Both squares hold neurons, and no edge between two neurons that
        // inputs reach crosses the gap between them: the edges learned the
        // inputs' topology. (An edge between two neurons that never win
        // never ages, Fritzke's rule: such a pair may stay where an early
        // insertion put it.)
        let left = (0..map.neurons())
            .filter(|s| map.prototype(*s)[0] < 5.0)
            .count();
        assert!((5..=15).contains(&left), "{left} of 20 on the left");
        let mut wins = vec![0; map.neurons()];
        let mut d = Vec::new();
        for x in &held_out {
            map.distances(x, &mut d);
            wins[argmin(&d)] += 1;
        }
        let mut within = 0;
        for e in map
            .edges()
            .iter()
            .filter(|e| wins[e.a] > 0 && wins[e.b] > 0)
        {
            let side = |s: usize| map.prototype(s)[0] < 5.0;
            assert_eq!(side(e.a), side(e.b), "edge {e:?} crosses the gap");
            within += 1;
        }
        assert!(within >= 18, "only {within} edges between live neurons");
    }

    /// Ages one edge out and checks what removal reports: a swap-remove,
    /// with the last neuron in the freed index, its prototype moved along,
    /// and `same_neuron` telling the moved neuron from the one it replaced.
    #[test]
    fn a_neuron_left_without_edges_is_swap_removed_and_reported() {
        let mut cfg = growing(3, 1_000_000);
        cfg.growing.start = 3;
        cfg.growing.max_edge_age = 2;
        let mut map = StateMap::new(&cfg, 1, &mut ChaCha8Rng::seed_from_u64(0));
        for x in [0.0, 5.0, 10.0] {
            assert!(map.adapt(&[x]).is_empty());
        }
        // An input near 0 makes 0-1 an edge; neuron 2 has none yet, and
        // stays: it never lost one.
        assert!(map.adapt(&[1.0]).is_empty());
        assert_eq!(map.edges(), &[Edge { a: 0, b: 1, age: 0 }]);
        let stamp = map.topology();
        let moved = map.prototype(2).to_vec();
        let mut changes = Vec::new();
        for _ in 0..3 {
            changes.extend(map.adapt(&[7.0]));
        }
        // Inputs at 7 have neurons 1 and 2 nearest: each ages 1's edges
        // and refreshes 1-2, so edge 0-1 exceeds age 2 at the third; 0 went,
        // and 2 took index 0.
        assert_eq!(
            changes,
            vec![Change::Removed {
                removed: 0,
                last: 2
            }]
        );
        assert_eq!(map.neurons(), 2);
        assert_eq!(map.edges().len(), 1);
        assert_edges_valid(&map);
        assert!(
            map.prototype(0)[0] > moved[0] - 1.0,
            "index 0 holds the old neuron 2"
        );
        assert!(!map.same_neuron(0, stamp), "index 0 is another neuron now");
        assert!(map.same_neuron(1, stamp));
        assert!(!map.same_neuron(2, stamp), "index 2 is gone");
        assert!(
            !map.same_neuron(1, map.topology() + 1),
            "a stamp from the future"
        );
        let kept = map.surviving(&[0.2, 0.5, 0.3], stamp);
        assert_eq!(&kept[..], &[0.0, 0.5, 0.0]);
    }

    /// Under heavy churn (an insertion every step, edges that live two
    /// steps), a shadow list of neuron identities kept by applying the
    /// reported changes agrees with `same_neuron` for stamps of every age.
    #[test]
    fn reported_changes_track_every_neuron_identity() {
        let mut cfg = growing(12, 3);
        cfg.growing.max_edge_age = 3;
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let mut map = StateMap::new(&cfg, 2, &mut rng);
        let mut ids: Vec<u64> = vec![0, 1];
        let mut next_id = 2;
        let mut history: Vec<(u64, Vec<u64>)> = vec![(map.topology(), ids.clone())];
        let (mut removals, mut insertions) = (0, 0);
        for step in 0..3000 {
            // Jumps between far regions strand neurons, so removals happen.
            let centre = [(step / 50 % 3) as f64 * 4.0, 0.0];
            let x = [
                centre[0] + rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            ];
            for c in map.adapt(&x) {
                match c {
                    Change::Removed { removed, last } => {
                        assert_eq!(last, ids.len() - 1);
                        ids.swap_remove(removed);
                        removals += 1;
                    }
                    Change::Inserted { new, q, f } => {
                        assert_eq!(new, ids.len());
                        assert!(q != f && q < new && f < new);
                        ids.push(next_id);
                        next_id += 1;
                        insertions += 1;
                    }
                }
            }
            assert_eq!(ids.len(), map.neurons());
            assert_edges_valid(&map);
            history.push((map.topology(), ids.clone()));
            for (stamp, then) in history.iter().rev().take(40) {
                for s in 0..then.len().max(ids.len()) {
                    let same = then.get(s).is_some() && then.get(s) == ids.get(s);
                    assert_eq!(map.same_neuron(s, *stamp), same, "step {step}, index {s}");
                }
            }
        }
        assert!(
            removals > 20 && insertions > 20,
            "{removals} removals, {insertions} insertions"
        );
    }

    #[test]
    fn growing_map_stays_finite_under_adversarial_inputs() {
        let mut cfg = growing(16, 1);
        cfg.growing.max_edge_age = 1;
        cfg.scale = vec![1e6, 0.0, 1e-6];
        cfg.growing.eps_winner = 1.0;
        cfg.growing.eps_neighbour = 1.0;
        cfg.growing.error_decay = 1.0;
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut map = StateMap::new(&cfg, 3, &mut rng);
        let mut act = StateActivity::default();
        let big = super::super::learner::MAX_INPUT_MAGNITUDE;
        for i in 0..2000 {
            let x: Vec<f64> = match i % 4 {
                // The same input again and again: zero distances.
                0 => vec![1.0, 1.0, 1.0],
                // The extremes, alternating in sign.
                1 => vec![big, -big, big],
                2 => vec![-big, big, -big],
                _ => (0..3).map(|_| rng.random_range(-big..big)).collect(),
            };
            map.adapt(&x);
            assert_edges_valid(&map);
            assert!(map.errors().iter().all(|e| e.is_finite()));
            map.activity(&x, Some(4), &mut act);
            assert!(act.sm2.iter().all(|v| v.is_finite() && *v >= 0.0));
            assert!((act.sm2.iter().sum::<f64>() - 1.0).abs() < 1e-9);
            assert_eq!(act.sm2.len(), map.neurons());
        }
    }

    #[test]
    fn neural_gas_has_no_growth_and_serialises_as_before() {
        let map = StateMap::new(&cfg(8), 2, &mut ChaCha8Rng::seed_from_u64(1));
        assert!(!map.is_growing() && map.edges().is_empty() && map.topology() == 0);
        let json = serde_json::to_value(&map).unwrap();
        assert!(json.get("growth").is_none(), "{json}");
        assert!(json["schedule"].get("kind").is_none(), "{json}");
        assert!(json["schedule"].get("growing").is_none(), "{json}");
    }
}
