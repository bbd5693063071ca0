//! One decision-and-learning step of nf-Q at the defaults (N = 128 since
//! the tuning, a 21 x 21 field, D_in = 8), the same at the N = 64,
//! and one greedy decision. The inputs are a seeded stream, and the
//! learner is warmed up first so that the Q-maps are no longer flat and
//! the state map's schedules have moved off their start.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use topoq_server::learn::config::{LearnerConfig, StateMapConfig};
use topoq_server::learn::learner::{AgentState, AnyLearner, Learner, Mode};
use topoq_server::learn::qlearn::End;

fn warmed(seed: u64, neurons: usize) -> (AnyLearner, ChaCha8Rng) {
    let mut l = AnyLearner::new(LearnerConfig {
        seed,
        state_map: StateMapConfig {
            neurons,
            ..LearnerConfig::default().state_map
        },
        ..LearnerConfig::default()
    })
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut agent = AgentState::default();
    for i in 0..2000 {
        let x: Vec<f64> = (0..8).map(|_| rng.random_range(0.0..1.0)).collect();
        if i % 15 == 14 {
            l.end(&mut agent, &x, 0.0, End::Terminated).unwrap();
        } else {
            l.step(&mut agent, &x, Some(0.1), Mode::Learn).unwrap();
        }
    }
    (l, rng)
}

fn bench_step(c: &mut Criterion) {
    let default_n = LearnerConfig::default().state_map.neurons;
    for neurons in [default_n, 64] {
        let (mut l, mut rng) = warmed(1, neurons);
        let mut agent = AgentState::default();
        let inputs: Vec<Vec<f64>> = (0..256)
            .map(|_| (0..8).map(|_| rng.random_range(0.0..1.0)).collect())
            .collect();
        let mut i = 0;
        c.bench_function(
            &format!("nfq decide+learn (N={neurons}, 21x21, D=8)"),
            |b| {
                b.iter(|| {
                    i = (i + 1) % inputs.len();
                    black_box(
                        l.step(&mut agent, black_box(&inputs[i]), Some(0.1), Mode::Learn)
                            .unwrap(),
                    )
                })
            },
        );
        c.bench_function(
            &format!("nfq greedy decision (N={neurons}, 21x21, D=8)"),
            |b| {
                b.iter(|| {
                    i = (i + 1) % inputs.len();
                    black_box(
                        l.step(
                            &mut AgentState::default(),
                            black_box(&inputs[i]),
                            None,
                            Mode::Greedy,
                        )
                        .unwrap(),
                    )
                })
            },
        );
    }
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
