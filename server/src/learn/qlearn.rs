//! The topologically gated Q-learning update (eq. 7, step 15 of the
//! paper's algorithm): learning is spread over the winner blob's cells and
//! over the state neurons that share responsibility for the input.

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::config::MotorMapConfig;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn terminal_target_has_no_bootstrap() {
        assert_eq!(target(1.0, 0.9, None), 1.0);
        assert!((target(0.1, 0.9, Some(0.5)) - 0.55).abs() < 1e-12);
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
