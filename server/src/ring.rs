//! The queue between zenoh's receiving threads and a brain's task. zenoh's
//! own FIFO blocks those threads when it is full, so a flood on one brain
//! stalled every brain; zenoh's `RingChannel` drops the oldest waiting
//! message instead, but silently. This ring does the same and reports
//! each drop, so `/metrics` and the log show an operator that requests
//! went unanswered because the daemon could not keep up, not because the
//! network lost them.
//!
//! A dropped query is dropped whole: zenoh then sends its final message
//! (once every other local queryable that got the query has let it go),
//! so its asker sees the query end without a reply instead of waiting for
//! its timeout.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

use tokio::sync::Notify;
use zenoh::handlers::{Callback, IntoHandler};

/// Which messages a ring queues (see [`DropOldest::only`]).
type Wanted<T> = Box<dyn Fn(&T) -> bool + Send + Sync>;

/// A handler for `declare_queryable(..).with(..)` and
/// `declare_subscriber(..).with(..)`: at most `capacity` messages wait,
/// and when a new one comes to a full ring the oldest goes and `on_drop`
/// is called.
pub struct DropOldest<T> {
    capacity: usize,
    on_drop: Box<dyn Fn() + Send + Sync>,
    wanted: Option<Wanted<T>>,
}

impl<T> DropOldest<T> {
    pub fn new(capacity: usize, on_drop: impl Fn() + Send + Sync + 'static) -> DropOldest<T> {
        DropOldest {
            capacity: capacity.max(1),
            on_drop: Box::new(on_drop),
            wanted: None,
        }
    }

    /// Queues only the messages `wanted` accepts; the rest are let go at
    /// once, on zenoh's thread, and are not drops. zenoh hands a query to
    /// every local queryable whose key matches, so the daemon-wide ones
    /// see every query for the brains served here: those are not theirs,
    /// and queueing them would delay each query's end until that task
    /// came round to it (and count a burst of them as drops).
    pub fn only(mut self, wanted: impl Fn(&T) -> bool + Send + Sync + 'static) -> DropOldest<T> {
        self.wanted = Some(Box::new(wanted));
        self
    }
}

struct Shared<T> {
    // Grows on demand rather than being allocated up front: a step ring
    // holds thousands of slots and is almost always near empty.
    queue: Mutex<VecDeque<T>>,
    not_empty: Notify,
    closed: AtomicBool,
}

impl<T> Shared<T> {
    /// The queue stays usable after a panic elsewhere: its contents are
    /// whole messages either way.
    fn lock(&self) -> MutexGuard<'_, VecDeque<T>> {
        self.queue.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// The end zenoh calls, on its receiving thread.
struct Sender<T> {
    shared: Arc<Shared<T>>,
    capacity: usize,
    on_drop: Box<dyn Fn() + Send + Sync>,
    wanted: Option<Wanted<T>>,
}

impl<T> Sender<T> {
    fn send(&self, t: T) {
        if self.wanted.as_ref().is_some_and(|w| !w(&t)) {
            return;
        }
        let evicted = {
            let mut q = self.shared.lock();
            let evicted = if q.len() >= self.capacity {
                q.pop_front()
            } else {
                None
            };
            q.push_back(t);
            evicted
        };
        self.shared.not_empty.notify_one();
        if let Some(old) = evicted {
            // Counted before the drop, which sends zenoh's final message
            // for a query: whoever sees its query end unanswered finds it
            // counted. Both outside the lock.
            (self.on_drop)();
            drop(old);
        }
    }
}

/// zenoh drops the callback, and with it the sender, when the queryable or
/// subscriber is undeclared: the receiver then ends.
impl<T> Drop for Sender<T> {
    fn drop(&mut self) {
        self.shared.closed.store(true, Ordering::Release);
        self.shared.not_empty.notify_one();
    }
}

/// The brain's end: one task receives.
pub struct Receiver<T> {
    shared: Arc<Shared<T>>,
}

impl<T> Receiver<T> {
    /// The oldest waiting message, waiting for one if there is none;
    /// `None` once the sender is gone and the ring is empty.
    pub async fn recv_async(&self) -> Option<T> {
        loop {
            if let Some(t) = self.try_recv() {
                return Some(t);
            }
            if self.shared.closed.load(Ordering::Acquire) {
                // Whatever came before the close.
                return self.try_recv();
            }
            // A push between the check above and this wait left a permit
            // (`notify_one`), so it is not missed.
            self.shared.not_empty.notified().await;
        }
    }

    /// The oldest waiting message, if any, without waiting.
    pub fn try_recv(&self) -> Option<T> {
        self.shared.lock().pop_front()
    }
}

fn channel<T>(ring: DropOldest<T>) -> (Sender<T>, Receiver<T>) {
    let shared = Arc::new(Shared {
        queue: Mutex::new(VecDeque::new()),
        not_empty: Notify::new(),
        closed: AtomicBool::new(false),
    });
    let sender = Sender {
        shared: shared.clone(),
        capacity: ring.capacity,
        on_drop: ring.on_drop,
        wanted: ring.wanted,
    };
    (sender, Receiver { shared })
}

impl<T: Send + 'static> IntoHandler<T> for DropOldest<T> {
    type Handler = Receiver<T>;

    fn into_handler(self) -> (Callback<T>, Receiver<T>) {
        let (sender, receiver) = channel(self);
        (Callback::from(move |t| sender.send(t)), receiver)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicU64;
    use std::time::Duration;

    fn counted(capacity: usize) -> (Sender<u32>, Receiver<u32>, Arc<AtomicU64>) {
        let drops = Arc::new(AtomicU64::new(0));
        let d = drops.clone();
        let (s, r) = channel(DropOldest::new(capacity, move || {
            d.fetch_add(1, Ordering::Relaxed);
        }));
        (s, r, drops)
    }

    #[tokio::test]
    async fn a_full_ring_drops_the_oldest_and_counts_each_drop() {
        let (s, r, drops) = counted(3);
        for i in 0..8 {
            s.send(i);
        }
        assert_eq!(drops.load(Ordering::Relaxed), 5);
        let mut got = Vec::new();
        while let Some(i) = r.try_recv() {
            got.push(i);
        }
        assert_eq!(got, [5, 6, 7]);
        s.send(8);
        assert_eq!(r.recv_async().await, Some(8));
        assert_eq!(drops.load(Ordering::Relaxed), 5, "room again: no drop");
    }

    #[tokio::test]
    async fn unwanted_messages_are_let_go_and_are_not_drops() {
        let drops = Arc::new(AtomicU64::new(0));
        let d = drops.clone();
        let ring = DropOldest::new(2, move || {
            d.fetch_add(1, Ordering::Relaxed);
        })
        .only(|i: &u32| i.is_multiple_of(10));
        let (s, r) = channel(ring);
        for i in 0..35 {
            s.send(i);
        }
        assert_eq!(drops.load(Ordering::Relaxed), 2, "0 and 10 made way");
        assert_eq!(
            (r.try_recv(), r.try_recv(), r.try_recv()),
            (Some(20), Some(30), None)
        );
    }

    #[tokio::test]
    async fn the_receiver_drains_then_ends_when_the_sender_goes() {
        let (s, r, _) = counted(4);
        s.send(1);
        s.send(2);
        drop(s);
        assert_eq!(r.recv_async().await, Some(1));
        assert_eq!(r.recv_async().await, Some(2));
        assert_eq!(r.recv_async().await, None);
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_waiting_receiver_wakes_for_a_message_from_another_thread() {
        let (s, r, drops) = counted(2);
        let t = std::thread::spawn(move || {
            for i in 0..1000 {
                s.send(i);
                if i % 100 == 0 {
                    std::thread::sleep(Duration::from_millis(1));
                }
            }
        });
        let mut received = 0u64;
        let mut last = None;
        while let Some(i) = tokio::time::timeout(Duration::from_secs(10), r.recv_async())
            .await
            .expect("a message or the end")
        {
            assert!(last.is_none_or(|l| i > l), "in order: {i} after {last:?}");
            last = Some(i);
            received += 1;
        }
        t.join().unwrap();
        assert_eq!(last, Some(999), "the newest is never the one dropped");
        assert_eq!(received + drops.load(Ordering::Relaxed), 1000);
    }
}
