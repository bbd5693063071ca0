//! How the cost of one nf-Q decide+learn step grows with the state map
//! (N = 16, 64, 256, 1024 on the default 21 x 21 field) and with the field
//! (11 x 11, 21 x 21, 41 x 41 and a 3-D 15 x 15 x 15, at the default
//! N = 128), D_in = 8 throughout. `docs/scaling.png` is drawn from these
//! results by `cargo run --release -p topoq-sim --example scaling_plot`.
//!
//! Expected slopes: the state map costs O(N D) per step (distances,
//! SM2, adaptation) plus an O(N) selection of the neurons the Neural Gas
//! still moves and a sort of those; the field
//! input O(k M) with SM2 over the k = 4 nearest neurons; the relaxation
//! O(M d R) per dense iteration and, per sparse one, O(c (2R+1)) along
//! the rows plus O(rows (2R+1)) across them on a 2-D field (separably),
//! O(c (2R+1)^d) in other dimensions, where c cells changed, for about 17
//! iterations at the 2-D defaults.

use criterion::{black_box, criterion_group, criterion_main, BenchmarkId, Criterion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Duration;
use topoq_server::learn::config::{AxisConfig, FieldConfig, LearnerConfig};
use topoq_server::learn::learner::{AgentState, AnyLearner, Learner, Mode};
use topoq_server::learn::qlearn::End;

fn axes(shape: &[usize]) -> Vec<AxisConfig> {
    shape
        .iter()
        .enumerate()
        .map(|(i, m)| AxisConfig {
            name: format!("a{i}"),
            unit: "u".into(),
            min: -1.0,
            max: 1.0,
            cells: *m,
            limit: None,
        })
        .collect()
}

/// A learner warmed up on a seeded input stream (so that its maps are no
/// longer flat), and the inputs to time it on.
fn warmed(neurons: usize, shape: &[usize]) -> (AnyLearner, Vec<Vec<f64>>) {
    // The field constants of the field's dimension, as a configuration
    // document that names only the axes gets them.
    let mut cfg = LearnerConfig {
        seed: 1,
        axes: axes(shape),
        field: FieldConfig::for_dims(shape.len()),
        ..LearnerConfig::default()
    };
    cfg.state_map.neurons = neurons;
    let mut l = AnyLearner::new(cfg).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut agent = AgentState::default();
    for i in 0..(2 * neurons).max(1000) {
        let x: Vec<f64> = (0..8).map(|_| rng.random_range(0.0..1.0)).collect();
        if i % 15 == 14 {
            l.end(&mut agent, &x, 0.0, End::Terminated).unwrap();
        } else {
            l.step(&mut agent, &x, Some(0.1), Mode::Learn).unwrap();
        }
    }
    let inputs = (0..256)
        .map(|_| (0..8).map(|_| rng.random_range(0.0..1.0)).collect())
        .collect();
    (l, inputs)
}

fn time_steps(
    group: &mut criterion::BenchmarkGroup<criterion::measurement::WallTime>,
    id: BenchmarkId,
    neurons: usize,
    shape: &[usize],
) {
    let (mut l, inputs) = warmed(neurons, shape);
    let mut agent = AgentState::default();
    let mut i = 0;
    group.bench_function(id, |b| {
        b.iter(|| {
            i = (i + 1) % inputs.len();
            black_box(
                l.step(&mut agent, black_box(&inputs[i]), Some(0.1), Mode::Learn)
                    .unwrap(),
            )
        })
    });
}

fn scaling(c: &mut Criterion) {
    let mut g = c.benchmark_group("scaling_neurons");
    g.sample_size(30).measurement_time(Duration::from_secs(3));
    for n in [16, 64, 256, 1024] {
        time_steps(&mut g, BenchmarkId::from_parameter(n), n, &[21, 21]);
    }
    g.finish();
    let n = LearnerConfig::default().state_map.neurons;
    let mut g = c.benchmark_group("scaling_field");
    g.sample_size(30).measurement_time(Duration::from_secs(3));
    for shape in [vec![11, 11], vec![21, 21], vec![41, 41], vec![15, 15, 15]] {
        let name = shape
            .iter()
            .map(|m| m.to_string())
            .collect::<Vec<_>>()
            .join("x");
        time_steps(&mut g, BenchmarkId::from_parameter(name), n, &shape);
    }
    g.finish();
}

criterion_group!(benches, scaling);
criterion_main!(benches);
