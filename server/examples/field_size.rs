//! Informal wall-clock cost of a decide+learn step on a square 2-D field
//! of N x N cells (8 neurons, docking's other defaults), the figure behind
//! the README's "a 401 x 401 field takes about 10 ms" (where a brain's
//! steps move aside from tokio's workers). Not a test, not a benchmark:
//! `cargo run --release -p topoq-server --example field_size -- 401`.

use std::time::Instant;

use topoq_server::learn::config::LearnerConfig;
use topoq_server::learn::learner::{AgentState, AnyLearner, Learner, Mode};

fn main() {
    let side: usize = std::env::args()
        .nth(1)
        .map_or(401, |a| a.parse().expect("a field side, in cells"));
    let mut cfg = LearnerConfig::default();
    for a in &mut cfg.axes {
        a.cells = side;
    }
    cfg.state_map.neurons = 8;
    let mut l = AnyLearner::new(cfg).expect("a valid configuration");
    let mut agent = AgentState::default();
    for i in 0..6 {
        let x: Vec<f64> = (0..8).map(|k| ((i * 7 + k) % 10) as f64 / 10.0).collect();
        let reward = (i > 0).then_some(0.1);
        let t = Instant::now();
        let d = l.step(&mut agent, &x, reward, Mode::Learn).unwrap();
        println!(
            "{side} x {side}, step {i}: {:.2} ms, {} iterations",
            t.elapsed().as_secs_f64() * 1e3,
            d.iterations
        );
    }
}
