//! At most one log line per interval for an event that a peer can cause
//! at will. A refused suggestion is a put, so no reply carries the error
//! back: the daemon's log and the refusal counter in `/metrics` are its
//! only trace, and a peer that publishes bad suggestions in a loop must
//! not fill the log (or the disk under it) at the rate it publishes.

use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Admits one event per `interval` and counts the ones in between.
#[derive(Debug)]
pub struct LogLimit {
    interval: Duration,
    state: Mutex<State>,
}

#[derive(Debug, Default)]
struct State {
    last: Option<Instant>,
    suppressed: u64,
}

impl LogLimit {
    pub fn new(interval: Duration) -> LogLimit {
        LogLimit {
            interval,
            state: Mutex::new(State::default()),
        }
    }

    /// Whether an event at `now` should be logged: `Some(n)` with the
    /// number of events not logged since the last one that was, or `None`
    /// (the event is counted instead).
    pub fn admit(&self, now: Instant) -> Option<u64> {
        // A panic elsewhere while holding the lock leaves the counts
        // usable, so poisoning is ignored.
        let mut s = self.state.lock().unwrap_or_else(|p| p.into_inner());
        match s.last {
            Some(t) if now.saturating_duration_since(t) < self.interval => {
                s.suppressed += 1;
                None
            }
            _ => {
                s.last = Some(now);
                Some(std::mem::take(&mut s.suppressed))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_event_per_interval_is_admitted_and_the_rest_are_counted() {
        let limit = LogLimit::new(Duration::from_secs(1));
        let t0 = Instant::now();
        let ms = |n| t0 + Duration::from_millis(n);
        assert_eq!(limit.admit(t0), Some(0));
        assert_eq!(limit.admit(ms(10)), None);
        assert_eq!(limit.admit(ms(999)), None);
        assert_eq!(limit.admit(ms(1000)), Some(2));
        assert_eq!(limit.admit(ms(1500)), None);
        assert_eq!(limit.admit(ms(5000)), Some(1));
        // A clock read out of order (another thread's older `now`) is
        // within the interval, not a panic.
        assert_eq!(limit.admit(ms(4000)), None);
        assert_eq!(limit.admit(ms(6000)), Some(1));
    }
}
