//! Samples from the network that do not decode (truncated, another layout under our type name,
//! absurd string or sequence lengths): dropped, never the end of a node. Each node counts them
//! per topic, logs a WARN on `/rosout` at most once a second per topic, and publishes its counts
//! then on [`UNDECODABLE_TOPIC`] (`diagnostic_msgs/msg/DiagnosticArray`, latched: a status named
//! `<node>: undecodable input`, one `KeyValue` per topic), where the energy accountant picks them
//! up for its report. (Not on `/diagnostics` itself: the accountant would then also decode every
//! torque monitor status.)
//!
//! The decoder itself (RustDDS's CDR, via serde) reads lengths against the bytes received, so a
//! hostile length costs no allocation beyond the sample.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use futures::StreamExt;
use ros2_client::dds::Subscription;
use ros2_client::log::LogLevel;
use ros2_client::{MessageInfo, QosProfile, ReadError};
use turbine_interfaces::{Byte, DiagnosticArray, DiagnosticStatus, Header, KeyValue, Time};

use crate::intra_process::{IntraProcess, LocalInbound, Outbound};
use crate::log::Logger;

/// Where nodes publish their counts of undecodable samples.
pub const UNDECODABLE_TOPIC: &str = "/undecodable_input";

/// How the name of a node's undecodable-input status ends (`/ns/node: undecodable input`).
pub const UNDECODABLE_STATUS: &str = ": undecodable input";

/// At most one WARN per topic in this time.
const WARN_INTERVAL: Duration = Duration::from_secs(1);

/// QoS of [`UNDECODABLE_TOPIC`]: latched (RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 1), so that a
/// reader that joins late gets each node's latest counts.
pub fn undecodable_qos() -> QosProfile {
    crate::profiles::latched_qos()
}

#[derive(Default)]
struct TopicCount {
    total: u64,
    /// Dropped since the last WARN.
    unreported: u64,
    warned_at: Option<Instant>,
}

/// One node's count of undecodable samples, per topic.
pub struct InputGuard {
    logger: Logger,
    node: String,
    namespace: String,
    counts_pub: Outbound<DiagnosticArray>,
    topics: Mutex<BTreeMap<String, TopicCount>>,
}

impl InputGuard {
    /// The guard of node `node` (fully qualified) in `namespace`.
    pub fn new(
        logger: Logger,
        node: String,
        namespace: String,
        counts_pub: Outbound<DiagnosticArray>,
    ) -> Self {
        InputGuard {
            logger,
            node,
            namespace,
            counts_pub,
            topics: Mutex::new(BTreeMap::new()),
        }
    }

    /// Counts a sample on `topic` that did not decode; WARNs (and publishes the counts) unless
    /// it did so for this topic less than a second ago.
    pub fn dropped(&self, topic: &str, reason: &str) {
        let Ok(mut topics) = self.topics.lock() else {
            return;
        };
        let c = topics.entry(topic.to_string()).or_default();
        c.total += 1;
        c.unreported += 1;
        if c.warned_at.is_some_and(|t| t.elapsed() < WARN_INTERVAL) {
            return;
        }
        c.warned_at = Some(Instant::now());
        let (n, total) = (c.unreported, c.total);
        c.unreported = 0;
        let counts: Vec<(String, u64)> = topics.iter().map(|(t, c)| (t.clone(), c.total)).collect();
        drop(topics);
        self.logger.log(
            LogLevel::Warn,
            &format!(
                "dropped {n} sample{} on {topic} that do{} not decode ({reason}); {total} in all",
                if n == 1 { "" } else { "s" },
                if n == 1 { "es" } else { "" }
            ),
            file!(),
            line!(),
        );
        let _ = self.counts_pub.publish(status_of(
            &self.node,
            &self.namespace,
            self.logger.now(),
            &counts,
        ));
    }

    /// The counts so far, per topic.
    pub fn counts(&self) -> Vec<(String, u64)> {
        self.topics
            .lock()
            .map(|t| t.iter().map(|(k, c)| (k.clone(), c.total)).collect())
            .unwrap_or_default()
    }
}

/// The [`UNDECODABLE_TOPIC`] message of `node`'s counts.
pub fn status_of(
    node: &str,
    namespace: &str,
    now: f64,
    counts: &[(String, u64)],
) -> DiagnosticArray {
    DiagnosticArray {
        header: Header {
            stamp: Time::from_secs_f64(now),
            frame_id: String::new(),
        },
        status: vec![DiagnosticStatus {
            level: Byte(1), // WARN
            name: format!("{node}{UNDECODABLE_STATUS}"),
            message: "samples that do not decode were dropped".into(),
            hardware_id: namespace.to_string(),
            values: counts
                .iter()
                .map(|(topic, n)| KeyValue {
                    key: topic.clone(),
                    value: n.to_string(),
                })
                .collect(),
        }],
    }
}

/// The node and its per-topic counts, if `status` is an undecodable-input status.
pub fn counts_of(status: &DiagnosticStatus) -> Option<(String, Vec<(String, u64)>)> {
    let node = status.name.strip_suffix(UNDECODABLE_STATUS)?;
    let counts = status
        .values
        .iter()
        .filter_map(|kv| Some((kv.key.clone(), kv.value.parse().ok()?)))
        .collect();
    Some((node.to_string(), counts))
}

/// A subscription whose streams pass decoded samples and every other error through, and drop
/// (counting them) the samples that do not decode. For a topic delivered within the process
/// ([`crate::intra_process`]) it reads the process's samples instead, which need no decoding.
pub struct Inbound<M> {
    source: Source<M>,
    topic: Arc<str>,
    guard: Option<Arc<InputGuard>>,
    /// A node with intra-process delivery: its process's opted-in nodes, and its own name.
    gate: Option<(Arc<IntraProcess>, Arc<str>)>,
}

enum Source<M> {
    Dds(Box<Subscription<M>>),
    Local(LocalInbound<M>),
}

impl<M: Send + 'static> Inbound<M> {
    /// Wraps `sub` on (resolved) `topic`; without a guard, drops are only logged to stderr.
    pub fn new(sub: Subscription<M>, topic: String, guard: Option<Arc<InputGuard>>) -> Self {
        Inbound {
            source: Source::Dds(Box::new(sub)),
            topic: topic.into(),
            guard,
            gate: None,
        }
    }

    /// A subscription to (resolved) `topic` delivered within the process.
    pub fn local(local: LocalInbound<M>, topic: String) -> Self {
        Inbound {
            source: Source::Local(local),
            topic: topic.into(),
            guard: None,
            gate: None,
        }
    }

    /// The same subscription of opted-in node `node` of `intra`'s process: its streams first
    /// wait until every opted-in node has started ([`IntraProcess::started`]).
    pub fn gated(mut self, intra: Arc<IntraProcess>, node: &str) -> Self {
        self.gate = Some((intra, node.into()));
        self
    }

    /// The decoded samples (and errors other than decoding), as
    /// [`Subscription::async_stream`] yields them.
    pub fn async_stream(
        &self,
    ) -> impl futures::stream::FusedStream<Item = Result<(M, MessageInfo), ReadError>> + '_
    where
        M: serde::de::DeserializeOwned,
    {
        let started = started_first(self.gate.clone());
        let samples = match &self.source {
            Source::Dds(sub) => {
                futures::future::Either::Left(sub.async_stream().filter(move |r| {
                    let keep = match r {
                        Err(ReadError::Deserialization { reason }) => {
                            self.note(reason);
                            false
                        }
                        _ => true,
                    };
                    std::future::ready(keep)
                }))
            }
            Source::Local(l) => futures::future::Either::Right(l.stream()),
        };
        started.chain(samples).fuse()
    }

    /// The subscription as a stream that owns it, for a reader that keeps it for good (the
    /// bag recorder). Of a topic delivered within the process it reads the channel itself;
    /// over DDS it takes one sample at a time, as [`Inbound::async_take`].
    pub fn into_stream(
        self,
    ) -> futures::stream::LocalBoxStream<'static, Result<(M, MessageInfo), ReadError>>
    where
        M: serde::de::DeserializeOwned,
    {
        match self.source {
            Source::Local(local) => started_first(self.gate)
                .chain(local.into_stream())
                .boxed_local(),
            Source::Dds(_) => futures::stream::unfold(self, |sub| async move {
                let m = sub.async_take().await;
                Some((m, sub))
            })
            .boxed_local(),
        }
    }

    /// The next decoded sample.
    pub async fn async_take(&self) -> Result<(M, MessageInfo), ReadError>
    where
        M: serde::de::DeserializeOwned,
    {
        let mut s = Box::pin(self.async_stream());
        match s.next().await {
            Some(r) => r,
            None => Err(ReadError::Closed),
        }
    }

    fn note(&self, reason: &str) {
        match &self.guard {
            Some(g) => g.dropped(&self.topic, reason),
            None => eprintln!(
                "dropped a sample on {} that does not decode ({reason})",
                self.topic
            ),
        }
    }
}

/// An empty stream that, of a gated subscription, first waits until every opted-in node of the
/// process has started ([`IntraProcess::started`]); a subscription's streams begin with it.
fn started_first<T>(
    gate: Option<(Arc<IntraProcess>, Arc<str>)>,
) -> impl futures::stream::Stream<Item = T> {
    futures::stream::once(async move {
        if let Some((intra, node)) = gate {
            intra.started(&node).await;
        }
    })
    .filter_map(|()| std::future::ready(None))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_travel_through_a_status_and_back() {
        let counts = vec![
            ("/t/wind".to_string(), 12),
            ("/t/torque_command".to_string(), 3),
        ];
        let a = status_of("/t/generator_plant", "/t", 5.0, &counts);
        assert_eq!(a.status[0].name, "/t/generator_plant: undecodable input");
        let (node, back) = counts_of(&a.status[0]).unwrap();
        assert_eq!(node, "/t/generator_plant");
        assert_eq!(back, counts);
        // A torque monitor's status is no such status.
        let mut other = a.status[0].clone();
        other.name = "/t/torque_monitor: generator torque".into();
        assert_eq!(counts_of(&other), None);
    }
}
