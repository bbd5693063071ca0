//! A fixed workload for instruction-level profiles of one nf-Q step: the
//! benchmark's warm-up, then `STEPS` decide+learn steps inside
//! `measured`, so a profiler can count just those. Instruction counts are
//! reproducible where wall time on a shared machine is not:
//!
//! ```text
//! cargo build --release -p topoq-server --example step_profile
//! valgrind --tool=callgrind --collect-atstart=no --toggle-collect=step_profile::measured \
//!     target/release/examples/step_profile [neurons] [steps]
//! ```

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use topoq_server::learn::config::{LearnerConfig, StateMapConfig};
use topoq_server::learn::learner::{AgentState, AnyLearner, Learner, Mode};
use topoq_server::learn::qlearn::End;

#[inline(never)]
fn measured(l: &mut AnyLearner, inputs: &[Vec<f64>], steps: usize) -> u64 {
    let mut agent = AgentState::default();
    let mut iterations = 0u64;
    for i in 0..steps {
        let d = l
            .step(
                &mut agent,
                &inputs[i % inputs.len()],
                Some(0.1),
                Mode::Learn,
            )
            .unwrap();
        iterations += d.iterations as u64;
    }
    iterations
}

fn main() {
    let mut args = std::env::args().skip(1);
    let neurons: usize = args.next().map_or(128, |a| a.parse().unwrap());
    let steps: usize = args.next().map_or(1000, |a| a.parse().unwrap());
    let cfg = LearnerConfig {
        seed: 1,
        state_map: StateMapConfig {
            neurons,
            ..LearnerConfig::default().state_map
        },
        ..LearnerConfig::default()
    };
    let mut l = AnyLearner::new(cfg).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut agent = AgentState::default();
    for i in 0..2000 {
        let x: Vec<f64> = (0..8).map(|_| rng.random_range(0.0..1.0)).collect();
        if i % 15 == 14 {
            l.end(&mut agent, &x, 0.0, End::Terminated).unwrap();
        } else {
            l.step(&mut agent, &x, Some(0.1), Mode::Learn).unwrap();
        }
    }
    let inputs: Vec<Vec<f64>> = (0..256)
        .map(|_| (0..8).map(|_| rng.random_range(0.0..1.0)).collect())
        .collect();
    let it = measured(&mut l, &inputs, steps);
    println!(
        "{steps} steps, {:.1} relaxation iterations per step",
        it as f64 / steps as f64
    );
}
