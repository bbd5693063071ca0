//! Brain work moved aside from tokio's async workers when it is slow.
//!
//! A brain's steps run in its zenoh task, on an async worker: at tens of
//! microseconds a step, handing it to another thread would cost more than
//! the step. A brain with a large field can take milliseconds or more a
//! step, and then the worker it runs on serves nothing else meanwhile, nor
//! does any worker whose task waits for that brain's lock (an HTTP view
//! of it, `/metrics`, the zenoh `info` queryable, an agent leaving, the
//! idle sweep). So once a decision has held a brain's lock for
//! [`SLOW_STEP`], the brain's next steps, and every wait for its lock, run
//! under tokio's `block_in_place`, which first hands the worker's other
//! tasks to another thread (one of tokio's blocking pool). A decision
//! that is quick again ends it.

use std::time::Duration;

/// A decision that holds its brain's lock this long makes the brain slow.
pub const SLOW_STEP: Duration = Duration::from_millis(1);

/// Whether [`run`] can step aside here: on a multi-threaded tokio runtime
/// (a current-thread runtime has no other worker to hand its tasks to, and
/// `block_in_place` panics there; so it would inside a `LocalSet`, which
/// this crate does not use). Outside any runtime there is nothing to step
/// aside from.
#[cfg(feature = "service")]
pub fn possible() -> bool {
    use tokio::runtime::{Handle, RuntimeFlavor};
    Handle::try_current().is_ok_and(|h| h.runtime_flavor() == RuntimeFlavor::MultiThread)
}

/// Runs `f`, aside from the async workers when `aside` is set and it is
/// `possible` (never without the service: there is no runtime then).
/// Returns what `f` returns and whether it ran aside.
pub fn run<T>(aside: bool, f: impl FnOnce() -> T) -> (T, bool) {
    #[cfg(feature = "service")]
    if aside && possible() {
        return (tokio::task::block_in_place(f), true);
    }
    let _ = aside;
    (f(), false)
}

#[cfg(all(test, feature = "service"))]
mod tests {
    use super::*;

    #[test]
    fn outside_a_runtime_it_runs_in_place() {
        assert!(!possible());
        assert_eq!(run(true, || 7), (7, false));
    }

    #[tokio::test(flavor = "current_thread")]
    async fn a_current_thread_runtime_runs_in_place_without_panicking() {
        assert!(!possible());
        assert_eq!(run(true, || 7), (7, false));
    }

    /// The runtime's one worker is inside `f` until another task sends
    /// it a go; that task can run only if the worker handed its tasks on.
    #[tokio::test(flavor = "multi_thread", worker_threads = 1)]
    async fn aside_the_other_tasks_go_on_meanwhile() {
        let (started_tx, started_rx) = std::sync::mpsc::channel();
        let (go_tx, go_rx) = std::sync::mpsc::channel::<()>();
        let waiter = tokio::spawn(async move {
            run(true, move || {
                started_tx.send(()).unwrap();
                // Only a broken hand-off reaches the bound.
                go_rx.recv_timeout(Duration::from_secs(60)).is_ok()
            })
        });
        // The test's own thread is not the worker: blocking it is fine.
        started_rx.recv_timeout(Duration::from_secs(60)).unwrap();
        tokio::spawn(async move { go_tx.send(()).unwrap() });
        assert_eq!(waiter.await.unwrap(), (true, true));
        assert_eq!(run(false, || 7), (7, false));
    }
}
