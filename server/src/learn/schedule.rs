//! Decay schedules. The paper asks for time-dependent sigma(t) and eta(t)
//! (eq. 2, 6) and a decreasing temperature T (eq. 5) without giving their
//! form; we use exponential decay that bottoms out at a floor, so the
//! learner keeps its plasticity (the paper: "no freezing").

/// Exponential decay from `initial` to `fin` over `t_max` steps, then
/// constant at `fin` (the schedule of sigma(t) and eta(t) in eq. 2 and 6).
pub fn exp_decay(initial: f64, fin: f64, t: u64, t_max: u64) -> f64 {
    if t >= t_max {
        return fin;
    }
    let frac = t as f64 / t_max as f64;
    initial * (fin / initial).powf(frac)
}

/// The exploration temperature T of eq. (5) after `episodes` finished
/// learning episodes: halving every `halving` episodes, never below `t_min`.
pub fn temperature(t_initial: f64, t_min: f64, halving: f64, episodes: u64) -> f64 {
    let t = t_initial * 0.5f64.powf(episodes as f64 / halving);
    t.max(t_min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decay_hits_both_ends_and_stays() {
        assert!((exp_decay(10.0, 0.5, 0, 100) - 10.0).abs() < 1e-12);
        assert!((exp_decay(10.0, 0.5, 100, 100) - 0.5).abs() < 1e-12);
        assert_eq!(exp_decay(10.0, 0.5, 10_000, 100), 0.5);
        let mid = exp_decay(10.0, 0.5, 50, 100);
        assert!(mid < 10.0 && mid > 0.5);
    }

    #[test]
    fn temperature_halves_and_floors() {
        assert!((temperature(1.0, 0.02, 40.0, 40) - 0.5).abs() < 1e-12);
        assert_eq!(temperature(1.0, 0.02, 40.0, 100_000), 0.02);
    }
}
