//! Many subscriptions read as one stream, for nodes that take every topic's messages in one loop
//! (the recorder, the accountant).
//!
//! `futures::stream::SelectAll` wraps each stream in a task of a `FuturesUnordered` and re-queues
//! it after every item: per message a waker clone, a queue push and a release. In a container
//! where the recorder takes a million messages from 23 in-process topics that bookkeeping was
//! the largest part of its cost. [`Merged`] polls its streams in turn and stays with the one
//! that just gave an item, so a topic's waiting messages are taken one after the other; a
//! stream's waker is registered only when it has nothing (as any stream's poll does).

use std::pin::Pin;
use std::task::{Context, Poll};

use futures::stream::{FusedStream, Stream};

/// Streams merged into one (see the module documentation). Ends when every stream has ended
/// (with no stream at all, at once, as `SelectAll`: test [`Merged::is_empty`] before a stream
/// that is added later).
pub struct Merged<S> {
    streams: Vec<S>,
    /// The stream to poll first: the one that gave the last item.
    next: usize,
    /// Items in a row from `next` before the others get a turn.
    run: usize,
}

/// At most this many items in a row from one stream, so that a busy topic cannot hold back the
/// others' messages for long.
const RUN: usize = 64;

impl<S> Default for Merged<S> {
    fn default() -> Self {
        Merged {
            streams: Vec::new(),
            next: 0,
            run: 0,
        }
    }
}

impl<S: Stream + Unpin> Merged<S> {
    /// No stream yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a stream.
    pub fn push(&mut self, stream: S) {
        self.streams.push(stream);
    }

    /// Whether no stream is left.
    pub fn is_empty(&self) -> bool {
        self.streams.is_empty()
    }
}

impl<S: Stream + Unpin> FromIterator<S> for Merged<S> {
    fn from_iter<I: IntoIterator<Item = S>>(iter: I) -> Self {
        Merged {
            streams: iter.into_iter().collect(),
            next: 0,
            run: 0,
        }
    }
}

impl<S: Stream + Unpin> Stream for Merged<S> {
    type Item = S::Item;

    fn poll_next(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<Option<S::Item>> {
        let this = self.get_mut();
        if this.run >= RUN {
            this.run = 0;
            this.next += 1;
        }
        let mut tried = 0;
        while tried < this.streams.len() {
            if this.next >= this.streams.len() {
                this.next = 0;
            }
            match Pin::new(&mut this.streams[this.next]).poll_next(cx) {
                Poll::Ready(Some(item)) => {
                    this.run += 1;
                    return Poll::Ready(Some(item));
                }
                Poll::Ready(None) => {
                    // Its place goes to the last one, which has not been tried this turn
                    // unless it is the one that ended.
                    this.streams.swap_remove(this.next);
                }
                Poll::Pending => {
                    this.next += 1;
                    this.run = 0;
                    tried += 1;
                }
            }
        }
        if this.streams.is_empty() {
            Poll::Ready(None)
        } else {
            Poll::Pending
        }
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        (
            0,
            if self.streams.is_empty() {
                Some(0)
            } else {
                None
            },
        )
    }
}

impl<S: Stream + Unpin> FusedStream for Merged<S> {
    fn is_terminated(&self) -> bool {
        self.streams.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use futures::StreamExt;
    use futures::stream::{self, BoxStream};

    fn counting(tag: usize, n: usize) -> BoxStream<'static, (usize, usize)> {
        stream::iter((0..n).map(move |i| (tag, i))).boxed()
    }

    #[test]
    fn every_item_of_every_stream_once_in_each_streams_order() {
        let merged: Merged<_> = (0..5).map(|t| counting(t, 100 * t + 3)).collect();
        let items: Vec<(usize, usize)> = futures::executor::block_on(merged.collect());
        for t in 0..5 {
            let mine: Vec<usize> = items.iter().filter(|i| i.0 == t).map(|i| i.1).collect();
            assert_eq!(mine, (0..100 * t + 3).collect::<Vec<_>>(), "stream {t}");
        }
        assert_eq!(items.len(), (0..5).map(|t| 100 * t + 3).sum::<usize>());
    }

    #[test]
    fn a_busy_stream_lets_the_others_in_after_a_run() {
        let merged: Merged<_> = vec![counting(0, 1000), counting(1, 2)]
            .into_iter()
            .collect();
        let items: Vec<(usize, usize)> = futures::executor::block_on(merged.collect());
        let first_of_1 = items.iter().position(|i| i.0 == 1).unwrap();
        assert_eq!(first_of_1, RUN, "{:?}", &items[..RUN + 2]);
    }

    #[test]
    fn pending_streams_wake_the_merged_one_and_it_ends_with_the_last() {
        let (tx_a, rx_a) = futures::channel::mpsc::unbounded::<u32>();
        let (tx_b, rx_b) = futures::channel::mpsc::unbounded::<u32>();
        let mut merged = Merged::new();
        merged.push(rx_a);
        merged.push(rx_b);
        let reader = std::thread::spawn(move || {
            futures::executor::block_on(async move {
                let mut got = Vec::new();
                while let Some(x) = merged.next().await {
                    got.push(x);
                }
                assert!(merged.is_terminated());
                got
            })
        });
        for i in 0..50 {
            let tx = if i % 2 == 0 { &tx_a } else { &tx_b };
            tx.unbounded_send(i).unwrap();
            if i % 7 == 0 {
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
        }
        drop(tx_a);
        drop(tx_b);
        let mut got = reader.join().unwrap();
        got.sort();
        assert_eq!(got, (0..50).collect::<Vec<_>>());
    }

    #[test]
    fn an_empty_merge_has_ended() {
        let mut merged: Merged<BoxStream<'static, u8>> = Merged::new();
        assert!(merged.is_empty() && merged.is_terminated());
        assert_eq!(futures::executor::block_on(merged.next()), None);
    }
}
