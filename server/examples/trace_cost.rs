//! What the dashboard's field trace costs a step, in-process (no zenoh, no
//! HTTP): one brain and agent stepping in alternating blocks of 500 steps,
//! watched (trace on) and not, so drift in the machine's load hits both.
//!
//! ```sh
//! cargo run --release -p topoq-server --example trace_cost
//! ```

use std::time::{Duration, Instant};
use topoq_proto::{AgentId, BrainId, Limits, StepRequest};
use topoq_server::brain::Brain;
use topoq_server::learn::config::LearnerConfig;
use topoq_server::learn::learner::AnyLearner;

fn main() {
    let l = AnyLearner::new(LearnerConfig::default()).unwrap();
    let b = Brain::new(BrainId::default_brain(), l, &Limits::default());
    let a = AgentId::new("a").unwrap();
    let x = |i: usize| -> Vec<f64> {
        (0..8)
            .map(|k| (((i * 7919 + k * 104729) % 1000) as f64) / 1000.0)
            .collect()
    };
    let mut i = 0usize;
    let mut ep = 1u64;
    let mut step = |b: &Brain| {
        let s = (i % 50) as u64;
        let req = if s == 0 {
            ep += 1;
            StepRequest::start(ep, x(i))
        } else {
            StepRequest::next(ep, s, x(i), -0.01)
        };
        b.step(&a, &req).unwrap();
        i += 1;
    };
    for _ in 0..3000 {
        step(&b);
    }
    let (mut on, mut off) = (Duration::ZERO, Duration::ZERO);
    for block in 0..40 {
        let watch = block % 2 == 1;
        if watch {
            let _ = b.field("a", Instant::now());
        } else {
            b.unwatch(&a);
        }
        let t0 = Instant::now();
        for _ in 0..500 {
            step(&b);
        }
        if watch {
            on += t0.elapsed()
        } else {
            off += t0.elapsed()
        }
    }
    let n = 20.0 * 500.0;
    println!(
        "brain.step in-process: off {:.1} us, traced {:.1} us ({:+.1} %)",
        off.as_secs_f64() * 1e6 / n,
        on.as_secs_f64() * 1e6 / n,
        100.0 * (on.as_secs_f64() / off.as_secs_f64() - 1.0)
    );
}
