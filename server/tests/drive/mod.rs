//! Seeded episodes through a learner's public interface, as the
//! learner-level tests drive it.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use topoq_server::learn::learner::{AgentState, AnyLearner, Decision, Learner, Mode};
use topoq_server::learn::qlearn::End;

/// `steps` iterations for `agent`: each takes an input from `x`, then
/// ends the episode one time in `end_one_in` (terminated or truncated at
/// random, with a random final reward) or learns a step, the previous
/// action's reward drawn at random. Everything comes from `inputs`, so
/// two runs from one seed see one stream. Returns the decisions.
pub fn episodes(
    l: &mut AnyLearner,
    agent: &mut AgentState,
    inputs: &mut ChaCha8Rng,
    steps: usize,
    end_one_in: u32,
    mut x: impl FnMut(&mut ChaCha8Rng) -> Vec<f64>,
) -> Vec<Decision> {
    let mut out = Vec::new();
    let mut reward = None;
    for _ in 0..steps {
        let x = x(inputs);
        if inputs.random_range(0..end_one_in) == 0 {
            let end = if inputs.random_bool(0.5) {
                End::Terminated
            } else {
                End::Truncated
            };
            l.end(agent, &x, inputs.random_range(0.0..1.0), end)
                .unwrap();
            reward = None;
            continue;
        }
        out.push(l.step(agent, &x, reward, Mode::Learn).unwrap());
        reward = Some(inputs.random_range(0.0..1.0));
    }
    out
}
