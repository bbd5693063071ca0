//! The paper's comparison model (section V): the same state map, but a
//! non-topological table of 5 x 5 discrete actions. Q(x, a) is interpolated
//! through SM2 like the field input, and only the chosen action learns, so
//! nothing generalises across neighbouring actions.

use rand::Rng;

use super::action_space::ActionSpace;
use super::config::{AxisConfig, DiscreteExploration, LearnerConfig};

/// The discrete action set: an `actions_per_axis`^d grid over the actions
/// the robot can take (each axis's limit, which nf-Q's field may overhang).
pub fn action_grid(cfg: &LearnerConfig) -> ActionSpace {
    let axes: Vec<AxisConfig> = cfg
        .axes
        .iter()
        .map(|a| {
            let (min, max) = a.range();
            AxisConfig {
                min,
                max,
                cells: cfg.discrete.actions_per_axis,
                limit: None,
                ..a.clone()
            }
        })
        .collect();
    ActionSpace::new(&axes)
}

/// Picks an action from interpolated values: epsilon-greedy with epsilon = T
/// or Boltzmann with temperature T * scale. Returns the action and whether
/// it was an exploratory pick (not the greedy one).
pub fn choose(
    exploration: DiscreteExploration,
    values: &[f64],
    temperature: f64,
    rng: &mut impl Rng,
) -> (usize, bool) {
    let greedy = super::field::argmax(values);
    if temperature <= 0.0 {
        return (greedy, false);
    }
    let pick = match exploration {
        DiscreteExploration::EpsilonGreedy {} => {
            if rng.random::<f64>() < temperature {
                rng.random_range(0..values.len())
            } else {
                greedy
            }
        }
        DiscreteExploration::Boltzmann { scale } => {
            let tau = temperature * scale;
            let top = values[greedy];
            // The best weighs 1 even when tau underflows to 0, where
            // (top - top) / tau would be NaN and poison the draw.
            let weight = |v: f64| {
                if v == top {
                    1.0
                } else {
                    ((v - top) / tau).exp()
                }
            };
            let total: f64 = values.iter().map(|&v| weight(v)).sum();
            let mut draw = rng.random::<f64>() * total;
            let mut pick = values.len() - 1;
            for (i, &v) in values.iter().enumerate() {
                draw -= weight(v);
                if draw <= 0.0 {
                    pick = i;
                    break;
                }
            }
            pick
        }
    };
    (pick, pick != greedy)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn grid_spans_the_box() {
        let g = action_grid(&LearnerConfig::default());
        assert_eq!(g.cells(), 25);
        assert_eq!(g.cell_center(0), vec![-30f64.to_radians(), 0.0]);
        let last = g.cell_center(24);
        assert!((last[0] - 30f64.to_radians()).abs() < 1e-12 && (last[1] - 4.0).abs() < 1e-12);
    }

    #[test]
    fn greedy_at_zero_temperature_and_explores_otherwise() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let v = [0.1, 0.9, 0.2];
        for e in [
            DiscreteExploration::EpsilonGreedy {},
            DiscreteExploration::Boltzmann { scale: 1.0 },
        ] {
            assert_eq!(choose(e, &v, 0.0, &mut rng), (1, false));
            let explored = (0..500).filter(|_| choose(e, &v, 1.0, &mut rng).1).count();
            assert!(explored > 50, "{e:?} explored {explored}");
        }
    }

    /// A temperature so small that T x scale underflows to 0 is greedy,
    /// not a NaN draw that falls through to the last action.
    #[test]
    fn boltzmann_with_an_underflowing_temperature_is_greedy() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let e = DiscreteExploration::Boltzmann { scale: 1e-300 };
        for _ in 0..20 {
            assert_eq!(choose(e, &[0.1, 0.9, 0.2], 1e-300, &mut rng), (1, false));
        }
    }
}
