//! Prometheus counters, written by hand from atomics: a handful of series
//! does not justify a metrics crate and its global recorder.

use std::fmt::Write;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::time::Duration;

use topoq_proto::ErrorCode;

use crate::brain::Registry;

/// Upper bounds of the step latency histogram, in seconds.
pub const LATENCY_BUCKETS: [f64; 10] = [
    50e-6, 100e-6, 250e-6, 500e-6, 1e-3, 2.5e-3, 5e-3, 10e-3, 50e-3, 250e-3,
];

#[derive(Default)]
pub struct Metrics {
    steps: AtomicU64,
    retries: AtomicU64,
    episodes: AtomicU64,
    iterations: AtomicU64,
    errors: [AtomicU64; 8],
    suggestions_applied: AtomicU64,
    suggestions_rejected: AtomicU64,
    suggestions_unheard: AtomicU64,
    latency_buckets: [AtomicU64; LATENCY_BUCKETS.len()],
    latency_count: AtomicU64,
    latency_sum_ns: AtomicU64,
    saves: AtomicU64,
    save_errors: AtomicU64,
    dropped: [AtomicU64; Queue::ALL.len()],
}

/// The queues between zenoh and the brains' tasks (see `ring.rs`), named
/// for the counter of what each dropped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Queue {
    Step,
    Suggest,
    Maps,
    Info,
    Agents,
    /// The daemon-wide catch-all, which refuses brains served elsewhere and
    /// keys of no query's shape (the label predates the second).
    UnknownBrain,
    /// Other learners' liveliness tokens, and the LearnerInfo queries on
    /// this learner's own key.
    Learners,
}

impl Queue {
    pub const ALL: [Queue; 7] = [
        Queue::Step,
        Queue::Suggest,
        Queue::Maps,
        Queue::Info,
        Queue::Agents,
        Queue::UnknownBrain,
        Queue::Learners,
    ];

    pub fn label(self) -> &'static str {
        match self {
            Queue::Step => "step",
            Queue::Suggest => "suggest",
            Queue::Maps => "maps",
            Queue::Info => "info",
            Queue::Agents => "agents",
            Queue::UnknownBrain => "unknown_brain",
            Queue::Learners => "learners",
        }
    }
}

fn code_index(c: ErrorCode) -> usize {
    ErrorCode::ALL.iter().position(|x| *x == c).unwrap_or(7)
}

impl Metrics {
    pub fn step(&self, fresh: bool, ended: bool, iterations: u32, latency: Duration) {
        if fresh {
            self.steps.fetch_add(1, Relaxed);
            // A retry's reply carries its step's iterations, but no
            // relaxation ran for it.
            self.iterations.fetch_add(iterations as u64, Relaxed);
        } else {
            self.retries.fetch_add(1, Relaxed);
        }
        if ended {
            self.episodes.fetch_add(1, Relaxed);
        }
        let s = latency.as_secs_f64();
        for (b, le) in self.latency_buckets.iter().zip(LATENCY_BUCKETS) {
            if s <= le {
                b.fetch_add(1, Relaxed);
            }
        }
        self.latency_count.fetch_add(1, Relaxed);
        self.latency_sum_ns
            .fetch_add(latency.as_nanos().min(u64::MAX as u128) as u64, Relaxed);
    }

    pub fn error(&self, code: ErrorCode) {
        self.errors[code_index(code)].fetch_add(1, Relaxed);
    }

    pub fn errors(&self, code: ErrorCode) -> u64 {
        self.errors[code_index(code)].load(Relaxed)
    }

    pub fn suggestion(&self, accepted: bool) {
        if accepted {
            self.suggestions_applied.fetch_add(1, Relaxed);
        } else {
            self.suggestions_rejected.fetch_add(1, Relaxed);
        }
    }

    pub fn suggestions_applied(&self) -> u64 {
        self.suggestions_applied.load(Relaxed)
    }

    pub fn suggestions_rejected(&self) -> u64 {
        self.suggestions_rejected.load(Relaxed)
    }

    /// A valid suggestion for `all` that found no agent with a session: a
    /// teacher talking to nobody should see it, not an applied count.
    pub fn suggestion_unheard(&self) {
        self.suggestions_unheard.fetch_add(1, Relaxed);
    }

    pub fn suggestions_unheard(&self) -> u64 {
        self.suggestions_unheard.load(Relaxed)
    }

    pub fn save(&self, ok: bool) {
        if ok {
            self.saves.fetch_add(1, Relaxed);
        } else {
            self.save_errors.fetch_add(1, Relaxed);
        }
    }

    /// A message that waited in `queue` was dropped unanswered: the queue
    /// was full.
    pub fn dropped(&self, queue: Queue) {
        self.dropped[queue as usize].fetch_add(1, Relaxed);
    }

    pub fn dropped_from(&self, queue: Queue) -> u64 {
        self.dropped[queue as usize].load(Relaxed)
    }

    /// The Prometheus text exposition format.
    pub fn render(&self, registry: &Registry) -> String {
        let mut o = String::new();
        let mut counter = |name: &str, help: &str, v: u64| {
            let _ = writeln!(o, "# HELP {name} {help}\n# TYPE {name} counter\n{name} {v}");
        };
        counter(
            "topoq_steps_total",
            "Step requests answered (retries excluded).",
            self.steps.load(Relaxed),
        );
        counter(
            "topoq_retries_total",
            "Retried step requests answered from the cache.",
            self.retries.load(Relaxed),
        );
        counter(
            "topoq_episodes_total",
            "Episodes ended through the step protocol.",
            self.episodes.load(Relaxed),
        );
        counter(
            "topoq_field_iterations_total",
            "Neural field relaxation iterations.",
            self.iterations.load(Relaxed),
        );
        counter(
            "topoq_suggestions_applied_total",
            "Suggestions accepted into at least one agent's field (or held for its first step).",
            self.suggestions_applied.load(Relaxed),
        );
        counter(
            "topoq_suggestions_rejected_total",
            "Suggestions refused as invalid.",
            self.suggestions_rejected.load(Relaxed),
        );
        counter(
            "topoq_suggestions_unheard_total",
            "Valid suggestions for all agents that found no agent with a session.",
            self.suggestions_unheard.load(Relaxed),
        );
        counter(
            "topoq_checkpoints_total",
            "Brain files written.",
            self.saves.load(Relaxed),
        );
        counter(
            "topoq_checkpoint_errors_total",
            "Brain file writes that failed.",
            self.save_errors.load(Relaxed),
        );
        let _ = writeln!(
            o,
            "# HELP topoq_errors_total Error replies by code.\n# TYPE topoq_errors_total counter"
        );
        for c in ErrorCode::ALL {
            let _ = writeln!(o, "topoq_errors_total{{code=\"{c}\"}} {}", self.errors(c));
        }
        let _ = writeln!(
            o,
            "# HELP topoq_dropped_total Requests and messages dropped unanswered because their \
             queue was full (the oldest waiting one goes) or the queues' bytes were spent.\n# TYPE topoq_dropped_total counter"
        );
        for q in Queue::ALL {
            let _ = writeln!(
                o,
                "topoq_dropped_total{{queue=\"{}\"}} {}",
                q.label(),
                self.dropped_from(q)
            );
        }
        let _ = writeln!(o, "# HELP topoq_step_latency_seconds Time to answer a step in the daemon, from its task taking the query to the encoded reply.\n# TYPE topoq_step_latency_seconds histogram");
        // A step raises its buckets, smallest first, and then the count,
        // so a scrape in between could read a bucket above the count or
        // above a wider bucket. The count is read first and each bucket
        // held between the one before it and the count: a histogram
        // Prometheus accepts, at most that one step behind.
        let n = self.latency_count.load(Relaxed);
        let mut below = 0;
        for (b, le) in self.latency_buckets.iter().zip(LATENCY_BUCKETS) {
            below = b.load(Relaxed).max(below).min(n);
            let _ = writeln!(
                o,
                "topoq_step_latency_seconds_bucket{{le=\"{le}\"}} {below}"
            );
        }
        let _ = writeln!(o, "topoq_step_latency_seconds_bucket{{le=\"+Inf\"}} {n}");
        let _ = writeln!(
            o,
            "topoq_step_latency_seconds_sum {}",
            self.latency_sum_ns.load(Relaxed) as f64 * 1e-9
        );
        let _ = writeln!(o, "topoq_step_latency_seconds_count {n}");
        let _ = writeln!(
            o,
            "# HELP topoq_agents Agents with a session, per brain.\n# TYPE topoq_agents gauge"
        );
        for b in registry.brains() {
            let _ = writeln!(o, "topoq_agents{{brain=\"{}\"}} {}", b.id, b.agents());
        }
        let _ = writeln!(o, "# HELP topoq_learner_steps Learning updates, per brain.\n# TYPE topoq_learner_steps gauge");
        for b in registry.brains() {
            let i = b.info();
            let _ = writeln!(
                o,
                "topoq_learner_steps{{brain=\"{}\"}} {}",
                b.id, i.learner_steps
            );
        }
        let _ = writeln!(
            o,
            "# HELP topoq_steps_aside_total Steps run aside from the async workers, \
             their brain's last decision having held its lock for {} us or more, per brain.\n\
             # TYPE topoq_steps_aside_total counter",
            crate::aside::SLOW_STEP.as_micros()
        );
        for b in registry.brains() {
            let _ = writeln!(
                o,
                "topoq_steps_aside_total{{brain=\"{}\"}} {}",
                b.id,
                b.steps_aside()
            );
        }
        o
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use topoq_proto::Limits;

    fn series(text: &str, name: &str) -> Vec<u64> {
        text.lines()
            .filter(|l| l.starts_with(name))
            .map(|l| l.rsplit(' ').next().unwrap().parse().unwrap())
            .collect()
    }

    /// A scrape that falls between a step's bucket and count updates (set
    /// up here by hand) still shows cumulative buckets within the count.
    #[test]
    fn a_scrape_mid_step_shows_a_valid_histogram() {
        let m = Metrics::default();
        m.step(true, false, 1, Duration::from_micros(300));
        // The next step's smallest buckets are raised, the rest not yet.
        m.latency_buckets[0].fetch_add(1, Relaxed);
        m.latency_buckets[1].fetch_add(1, Relaxed);
        let text = m.render(&Registry::new(Limits::default()));
        let buckets = series(&text, "topoq_step_latency_seconds_bucket");
        let count = series(&text, "topoq_step_latency_seconds_count")[0];
        assert_eq!(count, 1);
        assert_eq!(buckets.len(), LATENCY_BUCKETS.len() + 1);
        assert!(buckets.windows(2).all(|w| w[0] <= w[1]), "{buckets:?}");
        assert!(buckets.iter().all(|b| *b <= count), "{buckets:?}");
        assert_eq!(buckets[3], 1, "300 us is within 500 us: {buckets:?}");
    }
}
