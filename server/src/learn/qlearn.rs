//! The topologically gated Q-learning update (eq. 7, step 15 of the
//! paper's algorithm): learning is spread over the winner blob's cells and
//! over the state neurons that share responsibility for the input.

use serde::{Deserialize, Serialize};

use super::motor_map::MotorMap;

/// How an episode ended, which decides whether the target bootstraps.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum End {
    /// A terminal state: docked, lost, out of energy. No future value.
    Terminated,
    /// Cut off by a time limit in a non-terminal state: bootstrap as usual.
    Truncated,
}

/// The target of eq. (7): r(t+1) + gamma * max_p y^smm_p(t+1), or r(t+1)
/// alone when the episode terminated (`next_max` is `None`).
pub fn target(reward: f64, gamma: f64, next_max: Option<f64>) -> f64 {
    match next_max {
        Some(v) => reward + gamma * v,
        None => reward,
    }
}

/// Eq. (7): q_s[r] += alpha * y^dmm_r * y^sm2_s * (target - q_s[r]), for the
/// winner blob's cells r (`gate`, with y^dmm_r) and the neurons s, skipping
/// pairs whose gate y^dmm_r * y^sm2_s is below `cutoff`. Returns the number
/// of Q-values changed.
pub fn update(
    maps: &mut MotorMap,
    sm2: &[f64],
    gate: &[(usize, f64)],
    target: f64,
    alpha: f64,
    cutoff: f64,
) -> usize {
    let mut changed = 0;
    for (s, &ys) in sm2.iter().enumerate() {
        if ys == 0.0 {
            continue;
        }
        let q = maps.q_map_mut(s);
        for &(r, yr) in gate {
            let g = yr * ys;
            if g < cutoff {
                continue;
            }
            q[r] += alpha * g * (target - q[r]);
            changed += 1;
        }
    }
    changed
}

/// The Q-values of one agent's episode that still take credit for later
/// rewards: Q(lambda) traces over the same gates as eq. (7).
///
/// The paper's update is one-step, so a reward reaches a decision only
/// through the bootstrapped max of the next Q-map, one step per visit;
/// docking's +1 then has to climb back through every state of the approach
/// one episode at a time. The paper's introduction names Sutton's
/// TD(lambda) [9] beside Watkins' Q-learning [11] and asks of a function
/// approximator that it support TD(lambda) updates [10]; a trace lets each
/// TD error reach the decisions before it, discounted by gamma * lambda
/// per step. With lambda = 0 the
/// learner never builds one and the update is exactly eq. (7).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Eligibility {
    /// (index into the Q array `s * cells + r`, trace e), sorted by index.
    traces: Vec<(usize, f64)>,
    /// Scratch: this transition's gate, and the buffer the next merge
    /// writes into, kept so that a step allocates nothing.
    #[serde(skip)]
    current: Vec<(usize, f64)>,
    #[serde(skip)]
    spare: Vec<(usize, f64)>,
    /// The state map's topology version the traced neurons are valid at
    /// (always 0 for Neural Gas, and then left out of a document).
    #[serde(default, skip_serializing_if = "super::state::is_default")]
    topology: u64,
}

/// Equal when the traces are; the scratch buffers are not state.
impl PartialEq for Eligibility {
    fn eq(&self, other: &Self) -> bool {
        self.traces == other.traces && self.topology == other.topology
    }
}

impl Eligibility {
    /// Forgets every trace: the episode ended.
    pub fn clear(&mut self) {
        self.traces.clear();
    }

    /// The number of traced Q-values.
    pub fn len(&self) -> usize {
        self.traces.len()
    }

    pub fn is_empty(&self) -> bool {
        self.traces.is_empty()
    }

    /// The traces, sorted by index into the Q array.
    pub fn traces(&self) -> &[(usize, f64)] {
        &self.traces
    }

    /// The state map's topology version the traces are valid at.
    pub fn topology(&self) -> u64 {
        self.topology
    }

    /// Brings the traces to a growing state map's topology version `now`:
    /// those of neurons that `same(s, stamp)` says are not the ones they
    /// were at the traces' version are dropped, so that a later TD error
    /// never credits a neuron that was not traced (one inserted since, or
    /// moved into a removed one's index). `cells` is the Q-maps' row length.
    pub fn rebase(&mut self, now: u64, cells: usize, same: impl Fn(usize, u64) -> bool) {
        if self.topology == now {
            return;
        }
        let stamp = self.topology;
        self.traces.retain(|(i, _)| same(i / cells, stamp));
        self.topology = now;
    }
}

/// Peng's Q(lambda) on top of eq. (7): every Q-value traced by the
/// episode's earlier transitions moves by alpha * gamma lambda * e * delta,
/// where delta = target - max_p y^smm_p(t) is this transition's TD error
/// (target as in eq. 7). Then the traces decay by `decay` = gamma * lambda
/// and this transition's gate products y^dmm_r y^sm2_s replace smaller ones
/// (replacing traces: a robot that stays put does not pile up credit);
/// traces below `cutoff` are dropped. The caller applies eq. (7) itself to
/// this transition's gate (Peng's one-step error for the current
/// decision). Traces are not cut after exploratory actions, unlike
/// Watkins' Q(lambda): measured on docking, cutting them learned less.
/// Returns the number of Q-values the traces changed.
#[allow(clippy::too_many_arguments)]
pub fn update_traced(
    maps: &mut MotorMap,
    elig: &mut Eligibility,
    sm2: &[f64],
    gate: &[(usize, f64)],
    delta: f64,
    decay: f64,
    alpha: f64,
    cutoff: f64,
) -> usize {
    let cells = maps.cells();
    let q = maps.q_all_mut();
    let step = alpha * decay * delta;
    let changed = elig.traces.len();

    // This transition's gate products, in index order (neurons ascending,
    // then the gate's cells sorted).
    let fresh = &mut elig.current;
    fresh.clear();
    for (s, &ys) in sm2.iter().enumerate() {
        if ys == 0.0 {
            continue;
        }
        let start = fresh.len();
        for &(r, yr) in gate {
            let g = yr * ys;
            if g >= cutoff {
                fresh.push((s * cells + r, g));
            }
        }
        fresh[start..].sort_unstable_by_key(|t| t.0);
    }

    // One pass over the old traces, both lists sorted: the update, the
    // decay, the merge with this gate (replacing: the larger trace stays),
    // and dropping what fell below the cutoff.
    let old = std::mem::replace(&mut elig.traces, std::mem::take(&mut elig.spare));
    let merged = &mut elig.traces;
    merged.clear();
    merged.reserve(old.len() + fresh.len());
    let mut new = fresh.iter().copied().peekable();
    for (i, e) in old.iter().copied() {
        q[i] += step * e;
        let mut e = e * decay;
        while let Some(&(j, g)) = new.peek() {
            if j > i {
                break;
            }
            new.next();
            if j == i {
                e = e.max(g);
            } else {
                merged.push((j, g));
            }
        }
        if e >= cutoff {
            merged.push((i, e));
        }
    }
    merged.extend(new);
    elig.spare = old;
    changed
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::config::MotorMapConfig;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn terminal_target_has_no_bootstrap() {
        assert_eq!(target(1.0, 0.9, None), 1.0);
        assert!((target(0.1, 0.9, Some(0.5)) - 0.55).abs() < 1e-12);
    }

    fn flat_maps() -> MotorMap {
        let cfg = MotorMapConfig {
            q0: 0.5,
            q_noise: 0.0,
        };
        MotorMap::new(&cfg, 2, 3, &mut ChaCha8Rng::seed_from_u64(0))
    }

    #[test]
    fn traces_carry_a_td_error_back_one_discount_per_step() {
        let mut mm = flat_maps();
        let mut e = Eligibility::default();
        let (decay, alpha) = (0.72, 0.5);
        // The first transition has no earlier ones: nothing moves.
        let n = update_traced(
            &mut mm,
            &mut e,
            &[1.0, 0.0],
            &[(0, 1.0), (1, 0.5)],
            0.3,
            decay,
            alpha,
            1e-6,
        );
        assert_eq!((n, e.len()), (0, 2));
        assert_eq!(mm, flat_maps());
        // The second one's TD error reaches the first one's gate.
        let n = update_traced(
            &mut mm,
            &mut e,
            &[0.0, 1.0],
            &[(2, 1.0)],
            0.4,
            decay,
            alpha,
            1e-6,
        );
        assert_eq!((n, e.len()), (2, 3));
        let q0 = mm.q_map(0);
        assert!((q0[0] - (0.5 + alpha * decay * 1.0 * 0.4)).abs() < 1e-12);
        assert!((q0[1] - (0.5 + alpha * decay * 0.5 * 0.4)).abs() < 1e-12);
        assert_eq!(q0[2], 0.5);
        assert_eq!(mm.q_map(1), flat_maps().q_map(1));
        // A third: the first gate is two steps back now.
        let before = mm.q_map(0)[0];
        update_traced(
            &mut mm,
            &mut e,
            &[0.0, 1.0],
            &[(2, 1.0)],
            1.0,
            decay,
            alpha,
            1e-6,
        );
        let moved = mm.q_map(0)[0] - before;
        assert!((moved - alpha * decay * decay).abs() < 1e-12, "{moved}");
    }

    #[test]
    fn replacing_traces_do_not_pile_up_and_small_ones_go() {
        let mut mm = flat_maps();
        let mut e = Eligibility::default();
        for _ in 0..10 {
            update_traced(
                &mut mm,
                &mut e,
                &[1.0, 0.0],
                &[(0, 0.8)],
                0.0,
                0.9,
                0.5,
                0.1,
            );
        }
        // Ten visits of one cell leave one trace of 0.8, not a sum.
        update_traced(&mut mm, &mut e, &[0.0, 1.0], &[], 1.0, 0.9, 0.5, 0.1);
        assert!((mm.q_map(0)[0] - (0.5 + 0.5 * 0.9 * 0.8)).abs() < 1e-12);
        // 0.8 * 0.9^k falls below the cutoff 0.1 after k = 20 decays.
        for _ in 0..18 {
            update_traced(&mut mm, &mut e, &[0.0, 1.0], &[], 0.0, 0.9, 0.5, 0.1);
        }
        assert_eq!(e.len(), 1);
        update_traced(&mut mm, &mut e, &[0.0, 1.0], &[], 0.0, 0.9, 0.5, 0.1);
        assert!(e.is_empty());
    }

    /// The sparse, sorted traces against a dense reference that keeps one
    /// trace per Q-value: bit-identical Q-values over random transitions.
    #[test]
    fn sparse_traces_equal_a_dense_reference() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (neurons, cells, decay, alpha, cutoff) = (3, 9, 0.6, 0.5, 0.05);
        let cfg = MotorMapConfig::default();
        let mut mm = MotorMap::new(&cfg, neurons, cells, &mut rng);
        let mut dense_q = mm.clone();
        let mut dense_e = vec![0.0; neurons * cells];
        let mut e = Eligibility::default();
        for _ in 0..200 {
            let sm2: Vec<f64> = (0..neurons)
                .map(|_| {
                    if rng.random_bool(0.6) {
                        rng.random_range(0.0..1.0)
                    } else {
                        0.0
                    }
                })
                .collect();
            let mut gate: Vec<(usize, f64)> = Vec::new();
            for r in 0..cells {
                if rng.random_bool(0.3) {
                    gate.push((r, rng.random_range(0.0..1.0)));
                }
            }
            gate.reverse();
            let delta = rng.random_range(-1.0..1.0);
            update_traced(&mut mm, &mut e, &sm2, &gate, delta, decay, alpha, cutoff);

            let step = alpha * decay * delta;
            let q = dense_q.q_all_mut();
            for (i, t) in dense_e.iter_mut().enumerate() {
                if *t != 0.0 {
                    q[i] += step * *t;
                    *t *= decay;
                }
            }
            for (s, &ys) in sm2.iter().enumerate() {
                for &(r, yr) in &gate {
                    let g = yr * ys;
                    if ys != 0.0 && g >= cutoff {
                        let t = &mut dense_e[s * cells + r];
                        *t = t.max(g);
                    }
                }
            }
            dense_e
                .iter_mut()
                .filter(|t| **t < cutoff)
                .for_each(|t| *t = 0.0);
            assert_eq!(mm, dense_q);
            assert_eq!(e.len(), dense_e.iter().filter(|t| **t != 0.0).count());
        }
    }

    /// Rebasing drops exactly the traces of the neurons that changed, and
    /// does nothing when the topology did not.
    #[test]
    fn rebase_drops_the_traces_of_changed_neurons() {
        let mut mm = flat_maps();
        let mut e = Eligibility::default();
        let gate = [(0, 1.0), (2, 0.5)];
        update_traced(&mut mm, &mut e, &[0.6, 0.4], &gate, 0.0, 0.9, 0.5, 1e-6);
        assert_eq!(e.len(), 4);
        e.rebase(0, 3, |_, _| false);
        assert_eq!(e.len(), 4, "same topology: nothing to check");
        e.rebase(5, 3, |s, stamp| {
            assert_eq!(stamp, 0);
            s == 1
        });
        assert_eq!(e.traces.iter().map(|t| t.0).collect::<Vec<_>>(), vec![3, 5]);
        // Now at version 5: a later check asks about that version.
        e.rebase(6, 3, |_, stamp| {
            assert_eq!(stamp, 5);
            true
        });
        assert_eq!(e.len(), 2);
    }

    #[test]
    fn update_touches_only_gated_cells() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut mm = MotorMap::new(&MotorMapConfig::default(), 2, 9, &mut rng);
        let before = mm.clone();
        let n = update(&mut mm, &[1.0, 0.0], &[(4, 1.0), (5, 0.5)], 1.0, 0.5, 1e-6);
        assert_eq!(n, 2);
        for r in 0..9 {
            let (b, a) = (before.q_map(0)[r], mm.q_map(0)[r]);
            match r {
                4 => assert!((a - (b + 0.5 * (1.0 - b))).abs() < 1e-12),
                5 => assert!((a - (b + 0.25 * (1.0 - b))).abs() < 1e-12),
                _ => assert_eq!(a, b),
            }
        }
        assert_eq!(before.q_map(1), mm.q_map(1));
    }
}
