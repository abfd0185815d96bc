//! A subscription's queue of samples within the process. Like a DDS reader's history (and
//! rclcpp's intra-process buffers) it keeps the last `depth` samples of a `KEEP_LAST depth`
//! subscription — a sample that comes to a full queue pushes the oldest out — and every sample of
//! a `KEEP_ALL` one.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, MutexGuard};
use std::task::{Context, Poll};

use futures::task::AtomicWaker;

/// One subscription's samples, shared by the topic's hub (which pushes) and the subscription
/// (which takes).
pub(super) struct Queue<T> {
    items: Mutex<VecDeque<T>>,
    /// `None`: every sample is kept.
    depth: Option<usize>,
    waker: AtomicWaker,
    /// The subscription is gone: its hub forgets the queue.
    closed: AtomicBool,
}

impl<T> Queue<T> {
    /// A queue that keeps the last `depth` samples (`None`: all of them; a depth of 0 is 1).
    pub(super) fn new(depth: Option<usize>) -> Queue<T> {
        Queue {
            items: Mutex::new(VecDeque::new()),
            depth: depth.map(|d| d.max(1)),
            waker: AtomicWaker::new(),
            closed: AtomicBool::new(false),
        }
    }

    fn items(&self) -> MutexGuard<'_, VecDeque<T>> {
        // A panic elsewhere while the lock was held leaves a queue that is still whole.
        self.items.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Adds `item` (the oldest goes if the queue is full) and wakes the subscription; false if
    /// the subscription is gone.
    pub(super) fn push(&self, item: T) -> bool {
        if self.closed.load(Ordering::Acquire) {
            return false;
        }
        {
            let mut items = self.items();
            if self.depth.is_some_and(|d| items.len() >= d) {
                items.pop_front();
            }
            items.push_back(item);
        }
        self.waker.wake();
        true
    }

    /// The oldest sample, or `Pending` (woken by the next push).
    pub(super) fn poll_pop(&self, cx: &mut Context<'_>) -> Poll<T> {
        if let Some(item) = self.items().pop_front() {
            return Poll::Ready(item);
        }
        self.waker.register(cx.waker());
        // A push between the first look and the registration woke nobody.
        match self.items().pop_front() {
            Some(item) => Poll::Ready(item),
            None => Poll::Pending,
        }
    }

    /// The subscription is gone: nothing more is kept.
    pub(super) fn close(&self) {
        self.closed.store(true, Ordering::Release);
        self.items().clear();
    }

    /// How many samples wait.
    #[cfg(test)]
    pub(super) fn len(&self) -> usize {
        self.items().len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    fn drain<T>(q: &Queue<T>) -> Vec<T> {
        let waker = futures::task::noop_waker();
        let mut cx = Context::from_waker(&waker);
        let mut got = Vec::new();
        while let Poll::Ready(x) = q.poll_pop(&mut cx) {
            got.push(x);
        }
        got
    }

    #[test]
    fn keep_last_keeps_the_newest_depth_samples_in_order() {
        let q = Queue::new(Some(3));
        for i in 0..10 {
            assert!(q.push(i));
        }
        assert_eq!(q.len(), 3);
        assert_eq!(drain(&q), [7, 8, 9]);
        q.push(10);
        assert_eq!(drain(&q), [10]);
        // KEEP_LAST 0 is 1.
        let one = Queue::new(Some(0));
        one.push('a');
        one.push('b');
        assert_eq!(drain(&one), ['b']);
    }

    #[test]
    fn keep_all_keeps_every_sample() {
        let q = Queue::new(None);
        for i in 0..10_000 {
            q.push(i);
        }
        assert_eq!(drain(&q), (0..10_000).collect::<Vec<_>>());
    }

    #[test]
    fn a_closed_queue_refuses_and_holds_nothing() {
        let q = Queue::new(None);
        q.push(1);
        q.close();
        assert_eq!(q.len(), 0);
        assert!(!q.push(2));
    }

    #[test]
    fn a_waiting_subscription_is_woken_by_a_push_from_another_thread() {
        let q = Arc::new(Queue::new(Some(1024)));
        let reader = {
            let q = q.clone();
            std::thread::spawn(move || {
                futures::executor::block_on(async {
                    let mut got = Vec::new();
                    while got.len() < 500 {
                        got.push(futures::future::poll_fn(|cx| q.poll_pop(cx)).await);
                    }
                    got
                })
            })
        };
        for i in 0..500 {
            q.push(i);
            if i % 50 == 0 {
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
        }
        assert_eq!(reader.join().unwrap(), (0..500).collect::<Vec<_>>());
    }
}
