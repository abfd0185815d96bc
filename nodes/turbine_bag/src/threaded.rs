//! A [`BagWriter`] on a thread of its own. A recorder composed with the study it records shares
//! one tokio thread with every node of it; with this it only hands each message over, and the
//! MCAP chunking, checksums and file writes run beside the study, on another core.
//!
//! Writes are handed over in batches of [`BATCH`] (a hand-over wakes the thread: once per
//! message it cost more than the writes), their bytes copied into one buffer per batch (an
//! allocation per message, freed on the other thread, cost more than the copy), at most
//! [`QUEUE`] batches at a time (a sender waits when the thread is that far behind), and written
//! in the order given; `add_topic`, `set_custom` and `finish` hand over the batch under way
//! first. A write that fails is reported by the next call — `write`, `add_topic` or `finish` —,
//! and nothing after it is written, so that no message is lost silently.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender, SyncSender, channel, sync_channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use crate::{BagError, BagMetadata, BagWriter, OfferedQos, TopicId};

/// Messages per hand-over.
pub const BATCH: usize = 1024;

/// How many batches may wait for the writer thread (each about 160 kB).
pub const QUEUE: usize = 4;

/// One message of a batch: its bytes are `Batch::bytes[end of the one before..end]`.
struct Write {
    topic: TopicId,
    log_time_ns: u64,
    publish_time_ns: u64,
    end: usize,
}

/// Messages handed over together.
#[derive(Default)]
struct Batch {
    writes: Vec<Write>,
    bytes: Vec<u8>,
}

impl Batch {
    fn with_capacity() -> Batch {
        Batch {
            writes: Vec::with_capacity(BATCH),
            // CDR messages of the study are 40-300 bytes.
            bytes: Vec::with_capacity(BATCH * 160),
        }
    }
}

enum Command {
    Writes(Batch),
    AddTopic {
        name: String,
        type_name: String,
        schema: String,
        qos: Vec<OfferedQos>,
        reply: Sender<Result<TopicId, BagError>>,
    },
    SetCustom(String, String),
    Finish(Sender<Result<BagMetadata, BagError>>),
}

/// A [`BagWriter`] that writes on its own thread (see the module documentation).
pub struct BagThread {
    queue: SyncSender<Command>,
    thread: Option<JoinHandle<()>>,
    /// The first failed write, until a call reports it.
    failed: Arc<Mutex<Option<BagError>>>,
    /// Whether `failed` holds one (read at every write without taking the lock).
    has_failed: Arc<AtomicBool>,
    /// Messages handed over per topic (by [`TopicId`] order).
    counts: Vec<u64>,
    /// The batch under way.
    batch: Batch,
    dir: PathBuf,
}

impl BagThread {
    /// Moves `writer` onto a thread of its own.
    pub fn spawn(writer: BagWriter) -> Result<BagThread, BagError> {
        let dir = writer.dir().to_path_buf();
        let (queue, commands) = sync_channel(QUEUE);
        let failed = Arc::new(Mutex::new(None));
        let has_failed = Arc::new(AtomicBool::new(false));
        let thread = std::thread::Builder::new()
            .name("bag writer".into())
            .spawn({
                let (failed, has_failed) = (failed.clone(), has_failed.clone());
                move || serve(writer, commands, failed, has_failed)
            })
            .map_err(|e| BagError::Io {
                path: dir.display().to_string(),
                message: format!("starting the bag's writer thread: {e}"),
            })?;
        Ok(BagThread {
            queue,
            thread: Some(thread),
            failed,
            has_failed,
            counts: Vec::new(),
            batch: Batch::with_capacity(),
            dir,
        })
    }

    /// As [`BagWriter::write`], queued; an earlier write's failure is returned here.
    pub fn write(
        &mut self,
        topic: TopicId,
        log_time_ns: u64,
        publish_time_ns: u64,
        cdr: &[u8],
    ) -> Result<(), BagError> {
        self.check()?;
        if topic.0 >= self.counts.len() {
            return Err(BagError::UnknownTopicId);
        }
        self.batch.bytes.extend_from_slice(cdr);
        self.batch.writes.push(Write {
            topic,
            log_time_ns,
            publish_time_ns,
            end: self.batch.bytes.len(),
        });
        self.counts[topic.0] += 1;
        if self.batch.writes.len() >= BATCH {
            self.hand_over()?;
        }
        Ok(())
    }

    fn hand_over(&mut self) -> Result<(), BagError> {
        if self.batch.writes.is_empty() {
            return Ok(());
        }
        let batch = std::mem::replace(&mut self.batch, Batch::with_capacity());
        self.send(Command::Writes(batch))
    }

    /// As [`BagWriter::add_topic`] (waits for the thread).
    pub fn add_topic(
        &mut self,
        name: &str,
        type_name: &str,
        schema: &str,
        qos: &[OfferedQos],
    ) -> Result<TopicId, BagError> {
        self.check()?;
        self.hand_over()?;
        let (reply, answer) = channel();
        self.send(Command::AddTopic {
            name: name.into(),
            type_name: type_name.into(),
            schema: schema.into(),
            qos: qos.to_vec(),
            reply,
        })?;
        let id = self.answer(answer)??;
        if id.0 >= self.counts.len() {
            self.counts.resize(id.0 + 1, 0);
        }
        Ok(id)
    }

    /// Messages handed over on `topic` so far.
    pub fn count(&self, topic: TopicId) -> u64 {
        self.counts.get(topic.0).copied().unwrap_or(0)
    }

    /// As [`BagWriter::set_custom`].
    pub fn set_custom(&mut self, key: &str, value: &str) -> Result<(), BagError> {
        self.hand_over()?;
        self.send(Command::SetCustom(key.into(), value.into()))
    }

    /// Writes what is queued and finishes the bag ([`BagWriter::finish`]).
    pub fn finish(mut self) -> Result<BagMetadata, BagError> {
        self.hand_over()?;
        let (reply, answer) = channel();
        self.send(Command::Finish(reply))?;
        let finished = self.answer(answer);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        self.check()?;
        finished?
    }

    /// The bag directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn check(&self) -> Result<(), BagError> {
        if !self.has_failed.load(Ordering::Acquire) {
            return Ok(());
        }
        match self.failed.lock().map(|mut f| f.take()) {
            // Reported before: every later call fails too.
            Ok(None) => Err(BagError::Io {
                path: self.dir.display().to_string(),
                message: "an earlier write to the bag failed".into(),
            }),
            Ok(Some(e)) => Err(e),
            Err(_) => Err(self.stopped()),
        }
    }

    fn send(&self, c: Command) -> Result<(), BagError> {
        self.queue.send(c).map_err(|_| self.stopped())
    }

    fn answer<T>(&self, answer: Receiver<T>) -> Result<T, BagError> {
        answer.recv().map_err(|_| self.stopped())
    }

    fn stopped(&self) -> BagError {
        BagError::Io {
            path: self.dir.display().to_string(),
            message: "the bag's writer thread stopped".into(),
        }
    }
}

fn serve(
    mut writer: BagWriter,
    commands: Receiver<Command>,
    failed: Arc<Mutex<Option<BagError>>>,
    has_failed: Arc<AtomicBool>,
) {
    let mut broken = false;
    let fail = |e: BagError| {
        if let Ok(mut f) = failed.lock() {
            f.get_or_insert(e);
        }
        has_failed.store(true, Ordering::Release);
    };
    for c in commands {
        match c {
            Command::Writes(batch) => {
                let mut start = 0;
                for w in &batch.writes {
                    if broken {
                        break;
                    }
                    let cdr = &batch.bytes[start..w.end];
                    start = w.end;
                    if let Err(e) = writer.write(w.topic, w.log_time_ns, w.publish_time_ns, cdr) {
                        broken = true;
                        fail(e);
                    }
                }
            }
            Command::AddTopic {
                name,
                type_name,
                schema,
                qos,
                reply,
            } => {
                let _ = reply.send(writer.add_topic(&name, &type_name, &schema, &qos));
            }
            Command::SetCustom(k, v) => writer.set_custom(&k, &v),
            Command::Finish(reply) => {
                let _ = reply.send(writer.finish());
                return;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Bag, BagOptions, MetadataVersion};

    fn options() -> BagOptions {
        BagOptions {
            version: MetadataVersion::V9,
            ros_distro: "jazzy".into(),
            custom_data: Default::default(),
        }
    }

    #[test]
    fn writes_in_order_what_it_is_given_and_finishes_the_bag() {
        let d = tempfile::tempdir().unwrap();
        let dir = d.path().join("bag");
        let mut bag = BagThread::spawn(BagWriter::create(&dir, options()).unwrap()).unwrap();
        let a = bag
            .add_topic("/a", "std_msgs/msg/String", "string data", &[])
            .unwrap();
        let b = bag
            .add_topic("/b", "std_msgs/msg/String", "string data", &[])
            .unwrap();
        assert_eq!(
            bag.add_topic("/a", "std_msgs/msg/String", "string data", &[])
                .unwrap(),
            a
        );
        for i in 0..3 * (QUEUE * BATCH) as u64 + 7 {
            let topic = if i % 3 == 0 { b } else { a };
            bag.write(
                topic,
                i,
                i,
                &[0, 1, 0, 0, i as u8, 0, 0, 0][..4 + (i % 5) as usize],
            )
            .unwrap();
        }
        let n = 3 * (QUEUE * BATCH) as u64 + 7;
        assert_eq!(bag.count(a) + bag.count(b), n);
        assert_eq!(bag.count(b), n.div_ceil(3));
        bag.set_custom("k", "v").unwrap();
        let meta = bag.finish().unwrap();
        assert_eq!(meta.message_count, n);
        let read = Bag::open(&dir).unwrap();
        assert_eq!(read.custom_data("k"), Some("v"));
        let mut times = Vec::new();
        read.for_each(|m| {
            let i = m.log_time_ns;
            times.push(i);
            // Each message's own bytes, cut from its batch's buffer at the right place.
            assert_eq!(
                m.data,
                &[0, 1, 0, 0, i as u8, 0, 0, 0][..4 + (i % 5) as usize],
                "message {i}"
            );
            assert_eq!(m.topic, if i % 3 == 0 { "/b" } else { "/a" });
            Ok(())
        })
        .unwrap();
        assert_eq!(times, (0..n).collect::<Vec<_>>());
    }

    #[test]
    fn a_topic_of_another_type_and_an_unknown_topic_are_errors() {
        let d = tempfile::tempdir().unwrap();
        let mut bag =
            BagThread::spawn(BagWriter::create(&d.path().join("bag"), options()).unwrap()).unwrap();
        let a = bag
            .add_topic("/a", "std_msgs/msg/String", "string data", &[])
            .unwrap();
        let e = bag
            .add_topic("/a", "std_msgs/msg/Int32", "int32 data", &[])
            .unwrap_err();
        assert!(matches!(e, BagError::TopicType { .. }), "{e}");
        let mut unknown = a;
        unknown.0 = 7;
        assert!(matches!(
            bag.write(unknown, 0, 0, &[]),
            Err(BagError::UnknownTopicId)
        ));
        bag.finish().unwrap();
    }
}
