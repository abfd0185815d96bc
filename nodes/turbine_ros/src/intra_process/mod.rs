//! Intra-process delivery between the nodes of one container, as rclcpp's
//! `use_intra_process_comms`: a composed node that opts in hands the samples it publishes on a
//! topic straight to the subscriptions of the other opted-in nodes of its process (a clone each,
//! in publishing order, kept as the subscription's QoS history says), and still publishes them
//! to DDS for every reader outside — `ros2 topic echo`, a bag recorder, the accountant in its
//! own process.
//!
//! RustDDS has no way to make a reader ignore the writers of its own participant (rclcpp's
//! `ignore_local_publications`), so an intra-process subscription has no DDS reader at all: the
//! container decides once, before any node starts, which topics are delivered in the process —
//! those that an opted-in node publishes, by its plugin's declared list, resolved with its
//! namespace and remaps ([`IntraProcess::new`]). Opted-in nodes subscribe those topics from
//! the process only; a publisher outside the process on such a topic is not heard by them (the
//! price of taking the process's own samples off the UDP path). Every other topic, and every
//! node that does not opt in, uses DDS as before.
//!
//! An opted-in node's publisher on such a topic writes to DDS only once a reader of the topic
//! exists outside the process's intra-process subscriptions (as rclcpp publishes inter-process
//! only when there are inter-process subscriptions): RustDDS keeps every sample it writes for
//! about 6 s, whoever reads it, which at a lockstep study's rate is hundreds of MiB per
//! container for samples that nobody outside wants. Until then it holds back what its DDS
//! writer would have kept for a late reader — the last `depth` samples of a TRANSIENT_LOCAL
//! `KEEP_LAST depth` topic (at most [`HELD_SAMPLES`] for `KEEP_ALL`), nothing of a VOLATILE one;
//! the container looks for readers in its participant's discovery data every [`READER_POLL`]
//! ([`IntraProcess::watch_readers`]), and when one appears the held samples are written first,
//! in order (with the time of that write as their source time stamp: ros2-client's `publish`
//! cannot set another), and every sample after them. The study's flow control keeps a window of
//! samples in flight well below the depth (the steady-state window of 24 samples, the recorder's
//! `record_window` of states), so the accountant or a recorder that is found late misses none.
//! A write of the held samples that fails is retried at the next look, and logged.
//!
//! The nodes of a process start one after the other (creating a node takes tens of
//! milliseconds), and a node may already be answering what arrived over DDS while the next is
//! still creating its subscriptions. So the streams of every opted-in node's subscriptions, DDS
//! ones included, first wait until each opted-in node has polled one of its own (its
//! subscriptions then exist) or has ended ([`IntraProcess::started`]); until then a topic's hub
//! also keeps what is published on it (a composed replay publishes its first window before it
//! polls anything) and hands it to each subscription that joins. A subscription created after
//! that, on a topic with samples already published, is an error (it would have missed them),
//! and so is a publisher on a topic its plugin does not declare (so that the declared list
//! cannot drift from the code).
//!
//! A subscription's queue keeps what its QoS history keeps (module `queue`, as rclcpp's
//! intra-process buffers): the last `depth` samples of `KEEP_LAST depth`, all of `KEEP_ALL`. The
//! study's data readers keep 1 024, far more than its flow control lets wait (its windows of
//! samples in flight), so none of theirs is lost; the latched topics' readers (`KEEP_LAST 1`:
//! the study's progress, the recorder's acknowledgements) keep only the last, which is all
//! they want — read at the end of a run, unbounded queues held every progress report and
//! acknowledgement of the year (a recorded year's container: 57 MiB with them, 37 MiB
//! without). Two endpoints stay on DDS whatever the option: a node's `/clock` reader
//! (`use_sim_time`) and its `/undecodable_input` writer, made while the node is created.

mod queue;

use std::any::Any;
use std::collections::{BTreeMap, BTreeSet};
use std::sync::atomic::{AtomicI64, Ordering};
use std::sync::{Arc, Mutex};

use futures::StreamExt;
use futures::stream::{FusedStream, Stream};
use queue::Queue;
use ros2_client::dds::Publisher;
use ros2_client::error::{WriteError, WriteResult};
use ros2_client::qos::{Durability, History};
use ros2_client::ros_time::{ROSTime, SystemTime};
use ros2_client::{Gid, MessageInfo, QosProfile, ReadError};

use crate::error::NodeError;

/// The prefix of a declared topic that a node publishes in namespaces its parameters name
/// (the accountant's `energy` of each turbine it serves): `*/energy` stands for every topic
/// whose last name is `energy`.
pub const ANY_NAMESPACE: &str = "*/";

/// The name of the load option (a composable node's `extra_arg`) that opts a node in.
pub const OPTION: &str = "use_intra_process_comms";

/// The value of load option `name` given as `value` (a composable node's `extra_arg`, the
/// container's `--extra-arg NAME:=VALUE`): the one known is [`OPTION`], `true` or `false`.
pub fn load_option(name: &str, value: &str) -> Result<bool, String> {
    if name != OPTION {
        return Err(format!("unknown load option `{name}` (known: {OPTION})"));
    }
    match value {
        "true" | "True" => Ok(true),
        "false" | "False" => Ok(false),
        _ => Err(format!("{name} must be true or false, not `{value}`")),
    }
}

/// At most this many samples of a `KEEP_ALL` topic are held back while nobody outside reads it
/// (a `KEEP_LAST` topic holds its depth).
pub const HELD_SAMPLES: usize = 1024;

/// How many samples a publisher with `qos` holds back until a reader outside wants its topic:
/// what its DDS writer would have kept for a late reader.
pub fn held_samples(qos: &QosProfile) -> usize {
    match (qos.durability, qos.history) {
        (Durability::Volatile, _) => 0,
        (Durability::TransientLocal, History::KeepLast { depth }) => depth,
        (Durability::TransientLocal, History::KeepAll) => HELD_SAMPLES,
    }
}

/// How often a container looks for readers of its intra-process topics outside it.
pub const READER_POLL: std::time::Duration = std::time::Duration::from_millis(100);

/// The DDS side of an intra-process publisher, told when a reader outside wants its topic.
trait Wanted: Send + Sync {
    /// Starts writing to DDS, the held samples first; `false` if writing them failed (they
    /// are kept, to be written at the next call).
    fn want(&self) -> bool;
}

/// The error of a lock whose holder panicked.
fn poisoned() -> NodeError {
    NodeError::Dds("intra-process: a node panicked".into())
}

/// The topics delivered within one process, and their hubs.
pub struct IntraProcess {
    /// Resolved names, each with the nodes (fully qualified) that publish it.
    local: BTreeMap<String, BTreeSet<String>>,
    hubs: Mutex<BTreeMap<String, Arc<dyn Any + Send + Sync>>>,
    /// The opted-in nodes, and those of them that have started (see the module documentation).
    nodes: BTreeSet<String>,
    started: Mutex<BTreeSet<String>>,
    all_started: tokio::sync::watch::Sender<bool>,
    /// The DDS sides not yet wanted, by topic.
    unwanted: Mutex<Vec<(String, Arc<dyn Wanted>)>>,
    /// Whether every opted-in node has started (the hubs' view of `all_started`).
    open: Arc<std::sync::atomic::AtomicBool>,
}

/// A sample as a subscription takes it.
type Sample<M> = (M, MessageInfo);

/// One topic's subscribers in the process.
struct Hub<M> {
    subscribers: Vec<Arc<Queue<Sample<M>>>>,
    published: i64,
    /// What was published before every opted-in node had started, for those that join.
    early: Vec<Sample<M>>,
    open: Arc<std::sync::atomic::AtomicBool>,
}

impl IntraProcess {
    /// The process's intra-process topics: `(node, resolved topics it publishes)` for every node
    /// that opts in (a topic may be [`ANY_NAMESPACE`] and a last name).
    pub fn new<I, T>(publishers: I) -> Arc<IntraProcess>
    where
        I: IntoIterator<Item = (String, T)>,
        T: IntoIterator<Item = String>,
    {
        let mut local: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
        let mut nodes = BTreeSet::new();
        for (node, topics) in publishers {
            for t in topics {
                local.entry(t).or_default().insert(node.clone());
            }
            nodes.insert(node);
        }
        let (all_started, _) = tokio::sync::watch::channel(nodes.is_empty());
        let open = Arc::new(std::sync::atomic::AtomicBool::new(nodes.is_empty()));
        Arc::new(IntraProcess {
            local,
            hubs: Mutex::new(BTreeMap::new()),
            nodes,
            started: Mutex::new(BTreeSet::new()),
            all_started,
            unwanted: Mutex::new(Vec::new()),
            open,
        })
    }

    /// Notes that opted-in `node` (fully qualified) has created its subscriptions, or has ended.
    pub fn mark_started(&self, node: &str) {
        let Ok(mut started) = self.started.lock() else {
            return;
        };
        if self.nodes.contains(node) {
            started.insert(node.to_string());
        }
        if started.len() == self.nodes.len() && !self.open.load(Ordering::Acquire) {
            self.open.store(true, Ordering::Release);
            self.all_started.send_replace(true);
        }
    }

    /// Marks `node` started and waits until every opted-in node has.
    pub async fn started(&self, node: &str) {
        // Once open, at once: `async_take` asks at every sample.
        if self.open.load(Ordering::Acquire) {
            return;
        }
        let mut all = self.all_started.subscribe();
        self.mark_started(node);
        let _ = all.wait_for(|s| *s).await;
    }

    /// Tells the DDS sides of the topics that `readers` (resolved ROS names) read that they are
    /// wanted.
    pub fn readers_seen(&self, readers: &BTreeSet<String>) {
        let wanted: Vec<(String, Arc<dyn Wanted>)> = {
            let Ok(mut unwanted) = self.unwanted.lock() else {
                return;
            };
            let (now, still): (Vec<_>, Vec<_>) = unwanted
                .drain(..)
                .partition(|(topic, _)| readers.contains(topic));
            *unwanted = still;
            now
        };
        for (topic, w) in wanted {
            if !w.want()
                && let Ok(mut unwanted) = self.unwanted.lock()
            {
                unwanted.push((topic, w));
            }
        }
    }

    /// Looks for readers of the process's intra-process topics in `participant`'s discovery
    /// data (which lists its own readers too: those of nodes that do not opt in) every
    /// [`READER_POLL`], for as long as it runs.
    pub async fn watch_readers(&self, participant: ros2_client::dds::rustdds::DomainParticipant) {
        loop {
            let pending = self.unwanted.lock().map(|u| !u.is_empty()).unwrap_or(false);
            if pending {
                let readers: BTreeSet<String> = participant
                    .discovered_readers()
                    .iter()
                    .filter_map(|r| {
                        crate::graph::ros_topic_name(r.subscription_topic_data.topic_name())
                    })
                    .collect();
                self.readers_seen(&readers);
            }
            tokio::time::sleep(READER_POLL).await;
        }
    }

    /// The opted-in nodes that have not started yet.
    pub fn not_started(&self) -> Vec<String> {
        let started = self.started.lock().map(|s| s.clone()).unwrap_or_default();
        self.nodes.difference(&started).cloned().collect()
    }

    /// The topics delivered within the process, with their publishing nodes.
    pub fn topics(&self) -> &BTreeMap<String, BTreeSet<String>> {
        &self.local
    }

    /// The publishers of `topic` (resolved): those that declared it, and those that declared
    /// its last name in any namespace ([`ANY_NAMESPACE`]).
    fn publishers_of(&self, topic: &str) -> impl Iterator<Item = &BTreeSet<String>> {
        let base = topic.rsplit('/').next().unwrap_or(topic);
        let pattern = format!("{ANY_NAMESPACE}{base}");
        let exact = self.local.get(topic);
        let anywhere = (pattern != topic)
            .then(|| self.local.get(&pattern))
            .flatten();
        exact.into_iter().chain(anywhere)
    }

    /// Whether `topic` (resolved) is delivered within the process.
    pub fn is_local(&self, topic: &str) -> bool {
        self.publishers_of(topic).next().is_some()
    }

    /// Whether `node` (fully qualified) declared `topic` (resolved) among those it publishes.
    pub fn declares(&self, node: &str, topic: &str) -> bool {
        self.publishers_of(topic).any(|n| n.contains(node))
    }

    fn hub<M: Send + 'static>(&self, topic: &str) -> Result<Arc<Mutex<Hub<M>>>, NodeError> {
        let mut hubs = self.hubs.lock().map_err(|_| poisoned())?;
        let any = hubs
            .entry(topic.to_string())
            .or_insert_with(|| {
                Arc::new(Mutex::new(Hub::<M> {
                    subscribers: Vec::new(),
                    published: 0,
                    early: Vec::new(),
                    open: self.open.clone(),
                }))
            })
            .clone();
        any.downcast::<Mutex<Hub<M>>>().map_err(|_| {
            NodeError::Dds(format!(
                "intra-process topic `{topic}`: its publisher and a subscriber disagree on the \
                 message type"
            ))
        })
    }

    /// A subscription to `topic` (resolved, delivered within the process) that keeps the last
    /// `depth` samples (`None`: all), as a reader with that history.
    pub fn subscribe<M: Clone + Send + 'static>(
        &self,
        topic: &str,
        depth: Option<usize>,
    ) -> Result<LocalInbound<M>, NodeError> {
        let hub = self.hub::<M>(topic)?;
        let queue = Arc::new(Queue::new(depth));
        {
            let mut h = hub.lock().map_err(|_| poisoned())?;
            if h.published > 0 && h.open.load(Ordering::Acquire) {
                return Err(NodeError::Dds(format!(
                    "intra-process topic `{topic}`: subscribed after {} sample(s) were published \
                     on it (a composed node must create its subscriptions before the others \
                     publish)",
                    h.published
                )));
            }
            for item in &h.early {
                queue.push(item.clone());
            }
            h.subscribers.push(queue.clone());
        }
        Ok(LocalInbound {
            reader: Reader(queue),
            _hub: hub,
        })
    }

    /// The local side of a publisher on `topic` (resolved, delivered within the process).
    pub fn advertise<M: Send + 'static>(&self, topic: &str) -> Result<LocalOutbound<M>, NodeError> {
        Ok(LocalOutbound {
            hub: self.hub::<M>(topic)?,
            sequence: AtomicI64::new(0),
        })
    }
}

/// The receiving end of an intra-process subscription. It holds its topic's hub, so that its
/// stream never ends while it lives (as a DDS subscription's does not when its writers leave).
pub struct LocalInbound<M> {
    reader: Reader<Sample<M>>,
    _hub: Arc<Mutex<Hub<M>>>,
}

/// The subscription's side of its queue: closes it when dropped, so that the hub forgets it.
struct Reader<T>(Arc<Queue<T>>);

impl<T> Drop for Reader<T> {
    fn drop(&mut self) {
        self.0.close();
    }
}

impl<M: Send + 'static> LocalInbound<M> {
    /// The samples in publishing order.
    pub fn stream(&self) -> impl FusedStream<Item = Result<Sample<M>, ReadError>> + '_ {
        futures::stream::poll_fn(move |cx| self.reader.0.poll_pop(cx).map(|m| Some(Ok(m)))).fuse()
    }

    /// The samples in publishing order, from a stream that owns the queue (and the hub).
    pub fn into_stream(self) -> impl Stream<Item = Result<Sample<M>, ReadError>> {
        let LocalInbound { reader, _hub: hub } = self;
        futures::stream::poll_fn(move |cx| {
            // The hub lives as long as the stream: it never ends, as a DDS subscription's does
            // not when its writers leave.
            let _ = &hub;
            reader.0.poll_pop(cx).map(|m| Some(Ok(m)))
        })
    }
}

/// The sending end of an intra-process publisher.
pub struct LocalOutbound<M> {
    hub: Arc<Mutex<Hub<M>>>,
    /// This publisher's samples so far (a DDS writer's sequence numbers start at 1).
    sequence: AtomicI64,
}

impl<M: Clone + Send + 'static> LocalOutbound<M> {
    /// Hands `m` to every subscription in the process, with the message information a DDS
    /// reader would give (`gid`: the DDS writer's, so that errors name the same writer).
    fn deliver(&self, m: &M, gid: Gid) {
        let Ok(mut h) = self.hub.lock() else {
            return;
        };
        h.published += 1;
        let sequence = self.sequence.fetch_add(1, Ordering::Relaxed) + 1;
        let open = h.open.load(Ordering::Acquire);
        if h.subscribers.is_empty() && open {
            return;
        }
        let now = ROSTime::from(SystemTime::now());
        let info = MessageInfo::new(Some(now), Some(now), sequence, gid, None);
        if !open {
            h.early.push((m.clone(), info.clone()));
        } else if !h.early.is_empty() {
            h.early = Vec::new();
        }
        // A subscriber whose node has ended is forgotten.
        h.subscribers.retain(|q| q.push((m.clone(), info.clone())));
    }
}

/// A DDS writer that holds its samples back until a reader outside the process wants them.
struct HeldBack<M: serde::Serialize> {
    dds: Publisher<M>,
    state: Mutex<Held<M>>,
    /// How many it holds (see [`held_samples`]).
    capacity: usize,
    topic: String,
}

struct Held<M> {
    wanted: bool,
    samples: std::collections::VecDeque<M>,
}

impl<M: serde::Serialize + Send> HeldBack<M> {
    fn publish(&self, m: M) -> WriteResult<(), M> {
        let Ok(mut state) = self.state.lock() else {
            return self.dds.publish(m);
        };
        if state.wanted {
            drop(state);
            return self.dds.publish(m);
        }
        // Beyond its capacity, what its DDS writer would no longer have kept for a late reader.
        if self.capacity == 0 {
            return Ok(());
        }
        if state.samples.len() == self.capacity {
            state.samples.pop_front();
        }
        state.samples.push_back(m);
        Ok(())
    }
}

impl<M: serde::Serialize + Send> Wanted for HeldBack<M>
where
    Publisher<M>: Send + Sync,
{
    fn want(&self) -> bool {
        let Ok(mut state) = self.state.lock() else {
            return true;
        };
        while let Some(m) = state.samples.pop_front() {
            if let Err(e) = self.dds.publish(m) {
                eprintln!(
                    "intra-process: writing the samples held back on {} to DDS: {e} ({} left; \
                     retried in {READER_POLL:?})",
                    self.topic,
                    state.samples.len() + 1
                );
                match e {
                    WriteError::Serialization { data, .. }
                    | WriteError::Poisoned { data, .. }
                    | WriteError::WouldBlock { data }
                    | WriteError::Middleware { data, .. } => state.samples.push_front(data),
                    WriteError::Io(_) | WriteError::Internal { .. } => {}
                }
                return false;
            }
        }
        state.wanted = true;
        true
    }
}

/// A publisher: DDS, and (for a topic delivered within the process) the process's subscribers,
/// writing to DDS once a reader outside wants the topic (see the module documentation).
pub struct Outbound<M: serde::Serialize> {
    dds: Dds<M>,
    local: Option<LocalOutbound<M>>,
}

enum Dds<M: serde::Serialize> {
    Direct(Box<Publisher<M>>),
    HeldBack(Arc<HeldBack<M>>),
}

impl<M: serde::Serialize + Clone + Send + 'static> Outbound<M> {
    /// A publisher on DDS only.
    pub fn new(dds: Publisher<M>) -> Self {
        Outbound {
            dds: Dds::Direct(Box::new(dds)),
            local: None,
        }
    }

    /// A publisher on (resolved) `topic` of `intra`'s process: to its subscriptions there, and
    /// to DDS once a reader outside wants it.
    pub fn intra_process(
        dds: Publisher<M>,
        qos: &QosProfile,
        intra: &IntraProcess,
        topic: &str,
    ) -> Result<Self, NodeError>
    where
        Publisher<M>: Send + Sync,
    {
        let local = intra.advertise::<M>(topic)?;
        let held = Arc::new(HeldBack {
            dds,
            state: Mutex::new(Held {
                wanted: false,
                samples: std::collections::VecDeque::new(),
            }),
            capacity: held_samples(qos),
            topic: topic.to_string(),
        });
        intra
            .unwanted
            .lock()
            .map_err(|_| poisoned())?
            .push((topic.to_string(), held.clone()));
        Ok(Outbound {
            dds: Dds::HeldBack(held),
            local: Some(local),
        })
    }

    /// Publishes `m`: first to the subscriptions in the process, then to DDS.
    pub fn publish(&self, m: M) -> WriteResult<(), M> {
        if let Some(l) = &self.local {
            l.deliver(&m, self.gid());
        }
        match &self.dds {
            Dds::Direct(p) => p.publish(m),
            Dds::HeldBack(h) => h.publish(m),
        }
    }

    /// The DDS writer's Gid.
    pub fn gid(&self) -> Gid {
        match &self.dds {
            Dds::Direct(p) => p.gid(),
            Dds::HeldBack(h) => h.dds.gid(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ipc(pairs: &[(&str, &[&str])]) -> Arc<IntraProcess> {
        IntraProcess::new(
            pairs
                .iter()
                .map(|(n, ts)| (n.to_string(), ts.iter().map(|t| t.to_string()))),
        )
    }

    #[tokio::test]
    async fn every_subscriber_gets_every_sample_in_order() {
        let p = ipc(&[
            ("/t/plant", &["/t/state"]),
            ("/t/controller", &["/t/command"]),
        ]);
        assert!(p.is_local("/t/state") && p.is_local("/t/command") && !p.is_local("/wind"));
        assert!(p.declares("/t/plant", "/t/state") && !p.declares("/t/plant", "/t/command"));
        let a = p.subscribe::<u32>("/t/state", None).unwrap();
        let b = p.subscribe::<u32>("/t/state", None).unwrap();
        let out = p.advertise::<u32>("/t/state").unwrap();
        let gid = Gid::from([7u8; 16]);
        for i in 0..5 {
            out.deliver(&i, gid);
        }
        for s in [&a, &b] {
            let got: Vec<(u32, i64)> = s
                .stream()
                .take(5)
                .map(|r| {
                    let (m, info) = r.unwrap();
                    assert_eq!(info.publisher_gid(), gid);
                    (m, info.sequence_number())
                })
                .collect()
                .await;
            assert_eq!(got, vec![(0, 1), (1, 2), (2, 3), (3, 4), (4, 5)]);
        }
        // A dropped subscriber is forgotten, the others still served.
        drop(b);
        out.deliver(&9, gid);
        assert_eq!(Box::pin(a.stream()).next().await.unwrap().unwrap().0, 9);
    }

    #[tokio::test]
    async fn streams_wait_until_every_opted_in_node_has_started() {
        let p = ipc(&[("/t/plant", &["/t/state"]), ("/t/monitor", &[])]);
        let waiting = {
            let p = p.clone();
            tokio::spawn(async move { p.started("/t/plant").await })
        };
        tokio::task::yield_now().await;
        assert!(!waiting.is_finished());
        assert_eq!(p.not_started(), ["/t/monitor"]);
        // A node that is not opted in does not count; an opted-in one that ends does.
        p.mark_started("/other");
        tokio::task::yield_now().await;
        assert!(!waiting.is_finished());
        p.mark_started("/t/monitor");
        tokio::time::timeout(std::time::Duration::from_secs(5), waiting)
            .await
            .unwrap()
            .unwrap();
        assert!(p.not_started().is_empty());
        p.started("/t/monitor").await;
    }

    struct Fake(std::sync::atomic::AtomicUsize);
    impl Wanted for Fake {
        fn want(&self) -> bool {
            self.0.fetch_add(1, Ordering::Relaxed);
            true
        }
    }

    #[test]
    fn a_reader_outside_wakes_the_dds_side_of_its_topic_once() {
        let p = ipc(&[("/t/plant", &["/t/state", "/t/energy"])]);
        let (state, energy) = (
            Arc::new(Fake(Default::default())),
            Arc::new(Fake(Default::default())),
        );
        p.unwanted.lock().unwrap().extend([
            ("/t/state".to_string(), state.clone() as Arc<dyn Wanted>),
            ("/t/energy".to_string(), energy.clone() as Arc<dyn Wanted>),
        ]);
        let seen = |names: &[&str]| names.iter().map(|n| n.to_string()).collect();
        p.readers_seen(&seen(&["/wind", "/t/energy"]));
        p.readers_seen(&seen(&["/t/energy"]));
        assert_eq!(energy.0.load(Ordering::Relaxed), 1);
        assert_eq!(state.0.load(Ordering::Relaxed), 0);
        p.readers_seen(&seen(&["/t/state", "/t/energy"]));
        assert_eq!(state.0.load(Ordering::Relaxed), 1);
        assert!(p.unwanted.lock().unwrap().is_empty());
    }

    #[test]
    fn a_topic_declared_in_any_namespace_is_local_by_its_last_name() {
        let p = ipc(&[
            ("/accountant", &["*/energy", "/study_progress"]),
            ("/t/plant", &["/t/sample_energy"]),
        ]);
        for t in [
            "/t/energy",
            "/u/energy",
            "/energy",
            "/study_progress",
            "/t/sample_energy",
        ] {
            assert!(p.is_local(t), "{t}");
        }
        assert!(p.declares("/accountant", "/gamma_0_9/energy"));
        assert!(!p.declares("/t/plant", "/t/energy"));
        assert!(!p.declares("/accountant", "/t/sample_energy"));
        for t in ["/t/energy_total", "/t/energy/x", "/wind"] {
            assert!(!p.is_local(t), "{t}");
        }
    }

    /// Once every node has started, asking again (`async_take` does, at every sample) neither
    /// waits nor wakes anyone.
    #[test]
    fn started_returns_at_once_when_open() {
        let p = ipc(&[("/replay", &["/wind"]), ("/plant", &[])]);
        p.mark_started("/replay");
        assert!(!p.open.load(Ordering::Acquire));
        p.mark_started("/plant");
        assert!(p.open.load(Ordering::Acquire));
        let mut all = p.all_started.subscribe();
        all.mark_unchanged();
        futures::executor::block_on(p.started("/plant"));
        p.mark_started("/replay");
        assert!(!all.has_changed().unwrap(), "no second notification");
    }

    #[test]
    fn an_owned_stream_reads_what_the_borrowed_one_reads() {
        let p = ipc(&[("/replay", &["/wind"])]);
        let out = p.advertise::<u32>("/wind").unwrap();
        let sub = p.subscribe::<u32>("/wind", None).unwrap();
        p.mark_started("/replay");
        for i in 1..=3 {
            out.deliver(&i, Gid::from([0u8; 16]));
        }
        let got: Vec<u32> =
            futures::executor::block_on(sub.into_stream().take(3).map(|r| r.unwrap().0).collect());
        assert_eq!(got, [1, 2, 3]);
    }

    #[test]
    fn what_is_published_before_every_node_has_started_reaches_those_that_join() {
        let p = ipc(&[("/replay", &["/wind"]), ("/plant", &[])]);
        let out = p.advertise::<u32>("/wind").unwrap();
        out.deliver(&1, Gid::from([0u8; 16]));
        out.deliver(&2, Gid::from([0u8; 16]));
        let plant = p.subscribe::<u32>("/wind", None).unwrap();
        p.mark_started("/replay");
        p.mark_started("/plant");
        out.deliver(&3, Gid::from([0u8; 16]));
        let got: Vec<u32> =
            futures::executor::block_on(plant.stream().take(3).map(|r| r.unwrap().0).collect());
        assert_eq!(got, [1, 2, 3]);
        // Once all have started, a late subscription is refused.
        let e = p.subscribe::<u32>("/wind", None).err().unwrap().to_string();
        assert!(e.contains("subscribed after 3 sample(s)"), "{e}");
    }

    #[test]
    fn a_publisher_holds_back_what_its_dds_writer_would_have_kept() {
        use ros2_client::qos::History;
        let latched = |depth| {
            QosProfile::publisher_default()
                .durability(Durability::TransientLocal)
                .history(History::KeepLast { depth })
        };
        assert_eq!(held_samples(&latched(48)), 48);
        assert_eq!(
            held_samples(&latched(1).history(History::KeepAll)),
            HELD_SAMPLES
        );
        assert_eq!(
            held_samples(&latched(48).durability(Durability::Volatile)),
            0
        );
    }

    #[test]
    fn a_late_subscriber_and_a_type_clash_are_errors() {
        let p = ipc(&[("/t/plant", &["/t/state"])]);
        p.mark_started("/t/plant");
        let out = p.advertise::<u32>("/t/state").unwrap();
        out.deliver(&1, Gid::from([0u8; 16]));
        let e = p
            .subscribe::<u32>("/t/state", None)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("subscribed after 1 sample(s)"), "{e}");
        let e = p
            .subscribe::<f64>("/t/state", None)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("disagree on the message type"), "{e}");
    }
}
