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
//!
//! Rings are bounded by count and, together, by bytes ([`Budget`]): a
//! step ring holds thousands of slots, and a flood of large messages
//! would otherwise hold gigabytes across a daemon's brains.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

use tokio::sync::Notify;
use zenoh::handlers::{Callback, IntoHandler};

/// Which messages a ring queues (see [`DropOldest::only`]).
type Wanted<T> = Box<dyn Fn(&T) -> bool + Send + Sync>;

/// What a queued message costs a [`Budget`], in bytes.
pub trait Weighed {
    fn weight(&self) -> usize;
}

/// Bookkeeping per message besides its payload and key (zenoh's query or
/// sample and our slot), roughly.
const OVERHEAD: usize = 256;

impl Weighed for zenoh::query::Query {
    fn weight(&self) -> usize {
        let payload = self.payload().map_or(0, |p| p.len());
        OVERHEAD + payload + self.key_expr().as_str().len()
    }
}

impl Weighed for zenoh::sample::Sample {
    fn weight(&self) -> usize {
        OVERHEAD + self.payload().len() + self.key_expr().as_str().len()
    }
}

/// The bytes the rings of a daemon may hold. Each ring holds up to
/// `reserve` bytes of its own, whatever the others do, and beyond that
/// draws on a pool of `max` bytes that all rings share. A ring that a new
/// message would take over makes room from its own oldest messages, never
/// another ring's, and drops the new message when even that would not do.
/// So a flood on one key costs at most its reserve and the pool, and every
/// other ring still takes up to its reserve: a flood of large `maps`
/// queries on one brain cannot refuse another brain's steps.
#[derive(Debug)]
pub struct Budget {
    max: usize,
    reserve: usize,
    used: AtomicUsize,
}

impl Budget {
    pub fn new(max: usize, reserve: usize) -> Arc<Budget> {
        Arc::new(Budget {
            max,
            reserve,
            used: AtomicUsize::new(0),
        })
    }

    /// Bytes of the shared pool held now.
    pub fn used(&self) -> usize {
        self.used.load(Ordering::Relaxed)
    }

    /// Takes `w` bytes if they fit.
    fn take(&self, w: usize) -> bool {
        self.used
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |u| {
                u.checked_add(w).filter(|n| *n <= self.max)
            })
            .is_ok()
    }

    fn give(&self, w: usize) {
        self.used.fetch_sub(w, Ordering::AcqRel);
    }
}

/// A handler for `declare_queryable(..).with(..)` and
/// `declare_subscriber(..).with(..)`: at most `capacity` messages wait,
/// and when a new one comes to a full ring the oldest goes and `on_drop`
/// is called.
pub struct DropOldest<T> {
    capacity: usize,
    on_drop: Box<dyn Fn() + Send + Sync>,
    wanted: Option<Wanted<T>>,
    budget: Arc<Budget>,
}

impl<T> DropOldest<T> {
    /// At most `capacity` messages, taking their bytes from `budget`.
    pub fn new(
        capacity: usize,
        budget: Arc<Budget>,
        on_drop: impl Fn() + Send + Sync + 'static,
    ) -> DropOldest<T> {
        DropOldest {
            capacity: capacity.max(1),
            on_drop: Box::new(on_drop),
            wanted: None,
            budget,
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

/// A ring's messages, each with its weight, and its bytes: `held` in all,
/// `charged` of them to the shared pool (those beyond the reserve).
struct Queue<T> {
    // Grows on demand rather than being allocated up front: a step ring
    // holds thousands of slots and is almost always near empty.
    items: VecDeque<(T, usize)>,
    held: usize,
    charged: usize,
}

impl<T> Queue<T> {
    /// Takes the oldest message out, giving back to the pool what the ring
    /// no longer needs from it.
    fn pop(&mut self, budget: &Budget) -> Option<T> {
        let (t, w) = self.items.pop_front()?;
        self.held -= w;
        let charge = self.held.saturating_sub(budget.reserve);
        if charge < self.charged {
            budget.give(self.charged - charge);
            self.charged = charge;
        }
        Some(t)
    }
}

struct Shared<T> {
    queue: Mutex<Queue<T>>,
    not_empty: Notify,
    closed: AtomicBool,
    budget: Arc<Budget>,
}

impl<T> Shared<T> {
    /// The queue stays usable after a panic elsewhere: its contents are
    /// whole messages either way.
    fn lock(&self) -> MutexGuard<'_, Queue<T>> {
        self.queue.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// Messages still queued when both ends are gone give their bytes back.
impl<T> Drop for Shared<T> {
    fn drop(&mut self) {
        let q = self.queue.get_mut().unwrap_or_else(|p| p.into_inner());
        self.budget.give(q.charged);
    }
}

/// The end zenoh calls, on its receiving thread.
struct Sender<T> {
    shared: Arc<Shared<T>>,
    capacity: usize,
    on_drop: Box<dyn Fn() + Send + Sync>,
    wanted: Option<Wanted<T>>,
}

impl<T: Weighed> Sender<T> {
    fn send(&self, t: T) {
        if self.wanted.as_ref().is_some_and(|w| !w(&t)) {
            return;
        }
        let w = t.weight();
        let budget = &*self.shared.budget;
        let mut evicted = Vec::new();
        let refused = {
            let mut q = self.shared.lock();
            // Even with this ring emptied, the message alone would take
            // more of the pool than the other rings leave: refused at once,
            // rather than after dropping every message waiting here.
            let alone = w.saturating_sub(budget.reserve);
            let others = budget.used().saturating_sub(q.charged);
            if alone > budget.max.saturating_sub(others) {
                Some(t)
            } else {
                if q.items.len() >= self.capacity {
                    evicted.extend(q.pop(budget));
                }
                // Room in bytes from this ring's own oldest, if need be.
                loop {
                    let charge = (q.held + w).saturating_sub(budget.reserve);
                    let more = charge.saturating_sub(q.charged);
                    if more == 0 || budget.take(more) {
                        q.charged += more;
                        q.held += w;
                        q.items.push_back((t, w));
                        break None;
                    }
                    match q.pop(budget) {
                        Some(old) => evicted.push(old),
                        None => break Some(t),
                    }
                }
            }
        };
        if refused.is_none() {
            self.shared.not_empty.notify_one();
        }
        // Counted before the drop, which sends zenoh's final message for a
        // query: whoever sees its query end unanswered finds it counted.
        // Both outside the lock.
        for _ in 0..evicted.len() + usize::from(refused.is_some()) {
            (self.on_drop)();
        }
        drop(evicted);
        drop(refused);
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
        self.shared.lock().pop(&self.shared.budget)
    }
}

fn channel<T>(ring: DropOldest<T>) -> (Sender<T>, Receiver<T>) {
    let shared = Arc::new(Shared {
        queue: Mutex::new(Queue {
            items: VecDeque::new(),
            held: 0,
            charged: 0,
        }),
        not_empty: Notify::new(),
        closed: AtomicBool::new(false),
        budget: ring.budget,
    });
    let sender = Sender {
        shared: shared.clone(),
        capacity: ring.capacity,
        on_drop: ring.on_drop,
        wanted: ring.wanted,
    };
    (sender, Receiver { shared })
}

impl<T: Weighed + Send + 'static> IntoHandler<T> for DropOldest<T> {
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

    impl Weighed for u32 {
        fn weight(&self) -> usize {
            1
        }
    }

    /// A message `.0` of `.1` bytes.
    #[derive(Debug, PartialEq)]
    struct M(u32, usize);

    impl Weighed for M {
        fn weight(&self) -> usize {
            self.1
        }
    }

    fn ring_in<T>(
        capacity: usize,
        budget: &Arc<Budget>,
    ) -> (Sender<T>, Receiver<T>, Arc<AtomicU64>) {
        let drops = Arc::new(AtomicU64::new(0));
        let d = drops.clone();
        let (s, r) = channel(DropOldest::new(capacity, budget.clone(), move || {
            d.fetch_add(1, Ordering::Relaxed);
        }));
        (s, r, drops)
    }

    fn counted(capacity: usize) -> (Sender<u32>, Receiver<u32>, Arc<AtomicU64>) {
        ring_in(capacity, &Budget::new(usize::MAX, 0))
    }

    #[test]
    fn a_ring_makes_room_in_bytes_from_its_own_oldest() {
        let budget = Budget::new(100, 0);
        let (s, r, drops) = ring_in(10, &budget);
        for i in 0..3 {
            s.send(M(i, 40));
        }
        assert_eq!(drops.load(Ordering::Relaxed), 1);
        assert_eq!(budget.used(), 80);
        // One message as large as the budget takes the room of all.
        s.send(M(3, 100));
        assert_eq!(drops.load(Ordering::Relaxed), 3);
        assert_eq!((r.try_recv(), r.try_recv()), (Some(M(3, 100)), None));
        assert_eq!(budget.used(), 0);
        // One larger than the budget cannot be queued at all.
        s.send(M(4, 101));
        assert_eq!(drops.load(Ordering::Relaxed), 4);
        assert_eq!(r.try_recv(), None);
    }

    #[test]
    fn a_flood_on_one_ring_leaves_the_others_their_reserve() {
        let budget = Budget::new(100, 50);
        let (a, ra, drops_a) = ring_in(10, &budget);
        let (b, rb, drops_b) = ring_in(10, &budget);
        // a: 50 of its reserve and 70 of the pool, then it makes room from
        // its own oldest.
        for i in 0..3 {
            a.send(M(i, 60));
        }
        assert_eq!((drops_a.load(Ordering::Relaxed), budget.used()), (1, 70));
        // b still takes its reserve, then draws on what the pool has left,
        // then makes room from its own oldest; a keeps its messages.
        for i in 10..13 {
            b.send(M(i, 40));
        }
        assert_eq!((drops_b.load(Ordering::Relaxed), budget.used()), (1, 100));
        assert_eq!(drops_a.load(Ordering::Relaxed), 1);
        assert_eq!(
            (ra.try_recv(), ra.try_recv()),
            (Some(M(1, 60)), Some(M(2, 60)))
        );
        assert_eq!(
            (rb.try_recv(), rb.try_recv()),
            (Some(M(11, 40)), Some(M(12, 40)))
        );
        assert_eq!(budget.used(), 0);
    }

    #[test]
    fn a_message_that_cannot_fit_is_refused_without_emptying_its_ring() {
        let budget = Budget::new(100, 0);
        let (a, _ra, _) = ring_in(10, &budget);
        let (b, rb, drops_b) = ring_in(10, &budget);
        a.send(M(1, 90));
        b.send(M(2, 5));
        // Emptying b would free 5, and 50 would still not fit.
        b.send(M(3, 50));
        assert_eq!(drops_b.load(Ordering::Relaxed), 1);
        assert_eq!((rb.try_recv(), rb.try_recv()), (Some(M(2, 5)), None));
    }

    #[test]
    fn a_ring_gone_with_messages_in_it_gives_their_bytes_back() {
        let budget = Budget::new(100, 10);
        let (s, r, _) = ring_in(10, &budget);
        s.send(M(1, 30));
        s.send(M(2, 30));
        assert_eq!(
            budget.used(),
            50,
            "the 10 of its reserve are not the pool's"
        );
        drop((s, r));
        assert_eq!(budget.used(), 0);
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
        let ring = DropOldest::new(2, Budget::new(usize::MAX, 0), move || {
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
