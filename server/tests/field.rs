//! The neural field's required behaviour at the default constants (SPEC.md
//! 2.4): one winner for one blob, the higher of two blobs wins, bounded
//! winners, settling before k_max on smooth and on noisy input, no NaN, and
//! suggestions that push and pull the winner. Fixed seeds throughout.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use topoq_server::learn::action_space::ActionSpace;
use topoq_server::learn::config::{AxisConfig, FieldConfig, Normalisation};
use topoq_server::learn::explore::{add_gaussian_blob, normalise};
use topoq_server::learn::field::{FieldEnd, FieldOutcome, NeuralField};
use topoq_server::learn::suggestion::Suggestion;
use topoq_server::learn::winner::BLOB_THRESHOLD;

fn space(shape: &[usize]) -> ActionSpace {
    let axes: Vec<AxisConfig> = shape
        .iter()
        .map(|m| AxisConfig {
            name: "a".into(),
            unit: "u".into(),
            min: 0.0,
            max: (*m - 1) as f64,
            cells: *m,
            limit: None,
        })
        .collect();
    ActionSpace::new(&axes)
}

fn blob(s: &ActionSpace, centre: &[f64], width: f64, height: f64, u: &mut [f64]) {
    add_gaussian_blob(s, centre, &vec![width; s.dims()], height, u);
}

/// Number of connected components of cells above the blob threshold.
fn components(s: &ActionSpace, y: &[f64]) -> usize {
    let mut seen = vec![false; y.len()];
    let mut count = 0;
    for start in 0..y.len() {
        if seen[start] || y[start] <= BLOB_THRESHOLD {
            continue;
        }
        count += 1;
        let mut stack = vec![start];
        seen[start] = true;
        while let Some(i) = stack.pop() {
            let c = s.coords_vec(i);
            for axis in 0..s.dims() {
                for dir in [-1i64, 1] {
                    let n = c[axis] as i64 + dir;
                    if n < 0 || n >= s.axes()[axis].cells as i64 {
                        continue;
                    }
                    let mut cc = c.clone();
                    cc[axis] = n as usize;
                    let j = s.index(&cc);
                    if !seen[j] && y[j] > BLOB_THRESHOLD {
                        seen[j] = true;
                        stack.push(j);
                    }
                }
            }
        }
    }
    count
}

fn smooth_random(s: &ActionSpace, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let mut u = vec![0.0; s.cells()];
    for _ in 0..3 {
        let c: Vec<f64> = s
            .shape()
            .map(|m| rng.random_range(0.0..(m - 1) as f64))
            .collect();
        let w = rng.random_range(1.5..4.0);
        let h = rng.random_range(0.3..1.0);
        blob(s, &c, w, h, &mut u);
    }
    normalise(Normalisation::MinMax, &mut u);
    u
}

fn noise(s: &ActionSpace, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let mut u: Vec<f64> = (0..s.cells()).map(|_| rng.random_range(0.0..1.0)).collect();
    normalise(Normalisation::MinMax, &mut u);
    u
}

fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// Relaxes at the defaults of the field's dimension.
fn relax(s: &ActionSpace, u: &[f64]) -> (FieldOutcome, Vec<f64>) {
    let mut f = NeuralField::new(&FieldConfig::for_dims(s.dims()), s);
    let out = f.relax(u);
    (out, f.activity().to_vec())
}

#[test]
fn one_blob_gives_one_winner_at_its_peak_in_1d_2d_3d() {
    for shape in [vec![41], vec![21, 21], vec![15, 15, 15]] {
        let s = space(&shape);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..5 {
            let peak: Vec<f64> = shape
                .iter()
                .map(|m| rng.random_range(2..m - 2) as f64)
                .collect();
            let mut u = vec![0.0; s.cells()];
            blob(&s, &peak, 2.0, 1.0, &mut u);
            let (out, y) = relax(&s, &u);
            assert_eq!(out.end, FieldEnd::Winner, "shape {shape:?}");
            assert_eq!(components(&s, &y), 1, "shape {shape:?}");
            assert!(
                out.coords
                    .iter()
                    .zip(&peak)
                    .all(|(c, p)| (c - p).abs() <= 1.0),
                "shape {shape:?}: winner at {:?}, peak {peak:?}",
                out.coords
            );
        }
    }
}

#[test]
fn the_higher_of_two_blobs_wins() {
    let s = space(&[21, 21]);
    let pairs: [(&[f64], &[f64]); 2] = [(&[5.0, 5.0], &[15.0, 15.0]), (&[15.0, 4.0], &[4.0, 16.0])];
    the_higher_wins(&s, &pairs);
    let s = space(&[15, 15, 15]);
    let pairs: [(&[f64], &[f64]); 2] = [
        (&[3.0, 4.0, 5.0], &[11.0, 10.0, 9.0]),
        (&[12.0, 3.0, 7.0], &[3.0, 12.0, 7.0]),
    ];
    the_higher_wins(&s, &pairs);
}

fn the_higher_wins(s: &ActionSpace, pairs: &[(&[f64], &[f64])]) {
    for &(hi, lo) in pairs {
        let mut u = vec![0.0; s.cells()];
        blob(s, hi, 2.0, 1.0, &mut u);
        blob(s, lo, 2.0, 0.8, &mut u);
        let (out, y) = relax(s, &u);
        assert_eq!(out.end, FieldEnd::Winner);
        assert_eq!(components(s, &y), 1, "both blobs survived");
        assert!(dist(&out.coords, hi) <= 1.0, "winner {:?}", out.coords);
    }
}

fn assert_bounded(s: &ActionSpace, out: &FieldOutcome, what: &str) {
    // Bounded: a winner is about the kernel's size, whatever the input.
    assert!(out.gate.len() <= 45, "{what}: {} cells", out.gate.len());
    for axis in 0..s.dims() {
        let cs: Vec<usize> = out
            .gate
            .iter()
            .map(|(c, _)| s.coords_vec(*c)[axis])
            .collect();
        let extent = cs.iter().max().unwrap() - cs.iter().min().unwrap() + 1;
        assert!(extent <= 11, "{what}: extent {extent}");
    }
}

#[test]
fn smooth_inputs_settle_with_one_bounded_winner() {
    for (shape, inputs) in [(vec![21, 21], 40), (vec![15, 15, 15], 20)] {
        smooth_inputs_settle(&space(&shape), inputs);
    }
}

fn smooth_inputs_settle(s: &ActionSpace, inputs: usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for i in 0..inputs {
        let u = smooth_random(s, &mut rng);
        let (out, y) = relax(s, &u);
        assert!(out.settled(), "input {i} did not settle");
        assert_eq!(out.end, FieldEnd::Winner, "input {i}: no winner");
        assert_eq!(components(s, &y), 1, "input {i}");
        assert_bounded(s, &out, &format!("input {i}"));
        assert!(out.iterations < FieldConfig::default().k_max);
    }
}

/// Pure noise is what min-max scaling makes of untrained Q-maps. The field
/// must still settle and form a bounded winner there, or the learner would
/// never start learning. A second, weaker blob may survive on noise; the
/// winner blob is the one holding the largest activity, the rest is cut.
#[test]
fn noise_settles_with_a_bounded_winner() {
    let s = space(&[21, 21]);
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let mut several = 0;
    for i in 0..60 {
        let u = noise(&s, &mut rng);
        let (out, y) = relax(&s, &u);
        assert!(out.settled(), "noise {i} did not settle");
        assert_eq!(out.end, FieldEnd::Winner, "noise {i}: no winner");
        assert_bounded(&s, &out, &format!("noise {i}"));
        if components(&s, &y) > 1 {
            several += 1;
        }
    }
    assert!(
        several <= 3,
        "{several} of 60 noise inputs kept several blobs"
    );
}

/// In a 15^3 field pure noise holds 3375 cells of activity, whose sum
/// inhibits every cell below 0.5: no winner forms, and the kernel-shaped
/// fallback at the input's maximum stands in. What must hold is that the
/// field settles (so the step learns) and that the gate stays bounded.
#[test]
fn noise_settles_with_a_bounded_gate_in_3d() {
    let s = space(&[15, 15, 15]);
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    for i in 0..20 {
        let u = noise(&s, &mut rng);
        let (out, _) = relax(&s, &u);
        assert!(out.settled(), "noise {i} did not settle");
        assert!(!out.gate.is_empty(), "noise {i}: no gate");
        assert_bounded(&s, &out, &format!("noise {i}"));
    }
}

#[test]
fn wide_input_still_gives_a_bounded_winner() {
    let s = space(&[21, 21]);
    let mut u = vec![0.0; s.cells()];
    blob(&s, &[10.0, 10.0], 8.0, 1.0, &mut u);
    let (out, _) = relax(&s, &u);
    assert_eq!(out.end, FieldEnd::Winner);
    assert!(out.gate.len() <= 45, "{} cells", out.gate.len());
}

#[test]
fn flat_input_gives_no_nan() {
    let s = space(&[21, 21]);
    for level in [0.0, 0.5, 1.0] {
        let u = vec![level; s.cells()];
        let (out, y) = relax(&s, &u);
        assert!(y.iter().all(|v| v.is_finite()));
        assert!(out.coords.iter().all(|v| v.is_finite()));
        assert!(out.gate.iter().all(|(_, g)| g.is_finite()));
    }
}

#[test]
fn an_inhibitory_suggestion_on_the_best_cell_moves_the_winner_away() {
    let s = space(&[21, 21]);
    let best = [6.0, 6.0];
    let mut u = vec![0.0; s.cells()];
    blob(&s, &best, 2.0, 1.0, &mut u);
    blob(&s, &[15.0, 14.0], 2.0, 0.8, &mut u);
    let (before, _) = relax(&s, &u);
    assert!(dist(&before.coords, &best) <= 1.0);
    Suggestion {
        center: best.to_vec(),
        width: vec![2.0, 2.0],
        gain: -1.0,
        ttl_steps: 1,
    }
    .superimpose(&s, &mut u);
    let (after, _) = relax(&s, &u);
    assert!(
        dist(&after.coords, &best) > 3.0,
        "winner stayed at {:?}",
        after.coords
    );
}

#[test]
fn a_strong_excitatory_suggestion_pulls_the_winner_to_it() {
    let s = space(&[21, 21]);
    let mut u = vec![0.0; s.cells()];
    blob(&s, &[5.0, 5.0], 2.0, 1.0, &mut u);
    let target = [16.0, 12.0];
    Suggestion {
        center: target.to_vec(),
        width: vec![1.5, 1.5],
        gain: 2.0,
        ttl_steps: 1,
    }
    .superimpose(&s, &mut u);
    let (out, _) = relax(&s, &u);
    assert_eq!(out.end, FieldEnd::Winner);
    assert!(dist(&out.coords, &target) <= 1.0, "winner {:?}", out.coords);
}

/// SPEC.md 2.4's configured rest level: z starts there. Below 0 a blob
/// needs more iterations to rise over the logistic's threshold, above 0
/// fewer, and the winner is the same blob either way.
#[test]
fn a_rest_level_moves_the_settling_time_not_the_winner() {
    let s = space(&[21, 21]);
    let peak = [7.0, 12.0];
    let mut u = vec![0.0; s.cells()];
    blob(&s, &peak, 2.0, 1.0, &mut u);
    let at = |rest: f64| {
        let cfg = FieldConfig {
            rest,
            ..FieldConfig::default()
        };
        let out = NeuralField::new(&cfg, &s).relax(&u);
        assert_eq!(out.end, FieldEnd::Winner, "rest {rest}");
        assert!(
            dist(&out.coords, &peak) <= 1.0,
            "rest {rest}: {:?}",
            out.coords
        );
        out.iterations
    };
    let (low, zero, high) = (at(-2.0), at(0.0), at(0.3));
    assert!(low > zero, "rest -2: {low} iterations, rest 0: {zero}");
    assert!(high < zero, "rest 0.3: {high} iterations, rest 0: {zero}");
}
