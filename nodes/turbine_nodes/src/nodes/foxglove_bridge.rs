//! `foxglove_bridge`: a live view of the study in Foxglove. Serves the study's topics over the
//! Foxglove WebSocket protocol (subprotocol `foxglove.sdk.v1`): one channel per ROS topic, named
//! as the topic, message encoding `cdr` and a `ros2msg` schema (the full definition text), so
//! Foxglove decodes the bytes as it would a ROS 2 bag.
//!
//! A passive observer: it never publishes on the study's topics and nothing waits for it. A topic
//! is subscribed on DDS only while a Foxglove client subscribes to its channel (so with no viewer
//! the study's writers have no extra reader), and then BEST_EFFORT / VOLATILE, so a slow bridge
//! or viewer loses samples of the view instead of holding up a writer; the server drops the
//! oldest queued messages of a slow client. Only `study_progress` is always read (RELIABLE,
//! TRANSIENT_LOCAL, as every node): the bridge stops when it says the study is complete.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use crate::topics;
use anyhow::{Context as _, Result, anyhow, bail};
use foxglove::{ChannelBuilder, PartialMetadata, RawChannel, Schema, WebSocketServer};
use futures::StreamExt;
use tokio::task::JoinHandle;
use turbine_core::parameter_struct;
use turbine_interfaces::{
    Clock, EnergyReport, GeneratorState, RosMessage, SampleEnergy, StudyProgress, Time,
    TorqueCommand, WindSample, cdr::to_cdr, schema_text,
};
use turbine_ros::node::{NodeHost, RosNode, latched_qos, qos};

parameter_struct! {
    /// Live-view settings.
    pub struct BridgeParams {
        /// Namespaces of the turbines to show (`/gamma_0_9`, …); empty: the one turbine in this
        /// node's own namespace.
        turbines: Vec<String> = Vec::new(),
        /// TCP port of the Foxglove WebSocket server (0: any free port, logged at start-up).
        port: i64 = 8765,
        /// Address the server listens on (127.0.0.1: this machine only; 0.0.0.0: every
        /// interface).
        address: String = "127.0.0.1".to_string(),
    }
}

/// How often the bridge looks for channels that gained or lost their last Foxglove subscriber.
const SUBSCRIPTION_POLL: Duration = Duration::from_millis(100);
/// Time given to the server to send what it has queued once the study is complete.
const DRAIN: Duration = Duration::from_millis(300);
/// Bound on the server's graceful shutdown.
const SHUTDOWN_TIMEOUT: Duration = Duration::from_secs(2);

/// The simulated time a message is about.
trait Stamped {
    fn stamp(&self) -> &Time;
}

macro_rules! stamped_by_header {
    ($($t:ty),*) => {
        $(impl Stamped for $t {
            fn stamp(&self) -> &Time {
                &self.header.stamp
            }
        })*
    };
}
stamped_by_header!(
    WindSample,
    GeneratorState,
    TorqueCommand,
    SampleEnergy,
    EnergyReport,
    StudyProgress
);

impl Stamped for Clock {
    fn stamp(&self) -> &Time {
        &self.clock
    }
}

/// The log time of each message.
///
/// It is the message's own stamp — simulated time, the wind data's time stamps — not the time the
/// bridge received it. In lockstep the study runs thousands of times faster than the wall clock:
/// stamped by reception, a month of data would fall into a second of Foxglove's timeline, and the
/// plot of a paced run would depend on the machine's load. Stamped by simulated time, the
/// timeline is the study's (the same axis as `/clock`, `use_sim_time` and a bag's header stamps),
/// whatever the speed-up. A message without a stamp (the accountant's final progress message has
/// time 0) gets the latest simulated time seen, so the timeline never jumps back to 1970; before
/// any stamp is seen, the receive time.
#[derive(Default)]
struct SimClock {
    latest_ns: AtomicU64,
}

impl SimClock {
    fn log_time(&self, stamp: &Time) -> u64 {
        if stamp.sec >= 0 && (stamp.sec, stamp.nanosec) != (0, 0) {
            let ns = stamp.sec as u64 * 1_000_000_000 + u64::from(stamp.nanosec);
            self.latest_ns.fetch_max(ns, Ordering::Relaxed);
            return ns;
        }
        match self.latest_ns.load(Ordering::Relaxed) {
            0 => std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos() as u64),
            ns => ns,
        }
    }
}

/// Re-encodes a message as CDR and logs it on its channel (a no-op without subscribers).
fn log_message<M: RosMessage + Stamped>(channel: &RawChannel, clock: &SimClock, m: &M) {
    if channel.has_sinks() {
        let log_time = clock.log_time(m.stamp());
        channel.log_with_meta(&to_cdr(m), PartialMetadata::with_log_time(log_time));
    }
}

/// The observer's reader QoS: BEST_EFFORT (the writers keep no state for it and never resend
/// to it), VOLATILE (no history replayed on joining), a short history.
fn observer_qos() -> ros2_client::QosProfile {
    ros2_client::QosProfile::publisher_default()
        .reliability_best_effort()
        .durability(qos::Durability::Volatile)
        .history(qos::History::KeepLast { depth: 16 })
}

/// Subscribes `name` on DDS and forwards every message to `channel` until aborted (which drops
/// the reader).
type SubscribeFn = fn(&mut RosNode, &str, Arc<RawChannel>, Arc<SimClock>) -> Result<JoinHandle<()>>;

fn subscribe<M: RosMessage + Stamped + Send + Sync>(
    node: &mut RosNode,
    name: &str,
    channel: Arc<RawChannel>,
    clock: Arc<SimClock>,
) -> Result<JoinHandle<()>> {
    let sub = node.subscription::<M>(name, &observer_qos())?;
    Ok(tokio::spawn(async move {
        let mut stream = Box::pin(sub.async_stream());
        // A sample that does not decode is not the viewer's business to stop the bridge for.
        while let Some(m) = stream.next().await {
            if let Ok((m, _)) = m {
                log_message(&channel, &clock, &m);
            }
        }
    }))
}

/// One ROS topic shown as one Foxglove channel.
struct Feed {
    /// The name as given to the node (relative names resolve in its namespace, remaps apply).
    name: String,
    channel: Arc<RawChannel>,
    subscribe: SubscribeFn,
    /// The DDS reader's forwarding task while the channel has subscribers.
    task: Option<JoinHandle<()>>,
    /// The DDS reader could not be created (logged once; the study goes on without this view).
    failed: bool,
}

/// Creates the DDS reader of each channel that gained a Foxglove subscriber and drops that of
/// each channel that lost its last one.
fn follow_subscribers(node: &mut RosNode, feeds: &mut [Feed], clock: &Arc<SimClock>) {
    for f in feeds {
        let topic = f.channel.topic().to_string();
        match (f.channel.has_sinks(), f.task.take()) {
            (true, None) if !f.failed => {
                match (f.subscribe)(node, &f.name, f.channel.clone(), clock.clone()) {
                    Ok(task) => {
                        f.task = Some(task);
                        node.info(&format!(
                            "forwarding {topic} (a Foxglove client subscribed)"
                        ));
                    }
                    Err(e) => {
                        f.failed = true;
                        node.error(&format!("cannot show {topic}: {e:#}"));
                    }
                }
            }
            (false, Some(task)) => {
                task.abort();
                node.info(&format!(
                    "no longer forwarding {topic} (no Foxglove subscriber)"
                ));
            }
            (_, task) => f.task = task,
        }
    }
}

fn channel_for<M: RosMessage>(
    ctx: &Arc<foxglove::Context>,
    topic: &str,
) -> Result<Arc<RawChannel>> {
    ChannelBuilder::new(topic)
        .message_encoding("cdr")
        .schema(Schema::new(
            M::full_name(),
            "ros2msg",
            schema_text::<M>().into_bytes(),
        ))
        .context(ctx)
        .build_raw()
        .map_err(|e| anyhow!("Foxglove channel {topic}: {e}"))
}

fn feed<M: RosMessage + Stamped + Send + Sync>(
    node: &RosNode,
    ctx: &Arc<foxglove::Context>,
    name: &str,
) -> Result<Feed> {
    Ok(Feed {
        name: name.to_string(),
        channel: channel_for::<M>(ctx, &node.resolve(name))?,
        subscribe: subscribe::<M>,
        task: None,
        failed: false,
    })
}

/// The node's body: starts the node on `host` with `args` and runs it to the end.
pub async fn run(args: turbine_ros::args::RosArgs, host: &NodeHost) -> Result<()> {
    let mut settings = BridgeParams::default();
    let mut node = host.start("foxglove_bridge", args, &mut [&mut settings])?;
    let port = u16::try_from(settings.port).map_err(|_| {
        anyhow!(
            "parameter `port` must be between 0 and 65535, got {}",
            settings.port
        )
    })?;
    let address = settings.address.clone();
    if address.trim().is_empty() {
        bail!("parameter `address` must not be empty");
    }

    let ctx = foxglove::Context::new();

    // The topics of the study, each once, in a stable order.
    let namespaces: Vec<String> = if settings.turbines.is_empty() {
        vec![String::new()]
    } else {
        settings.turbines.clone()
    };
    let mut feeds = vec![
        feed::<WindSample>(&node, &ctx, topics::WIND)?,
        feed::<Clock>(&node, &ctx, topics::CLOCK)?,
    ];
    for ns in &namespaces {
        feeds.push(feed::<GeneratorState>(
            &node,
            &ctx,
            &topics::of_turbine(ns, topics::GENERATOR_STATE),
        )?);
        feeds.push(feed::<TorqueCommand>(
            &node,
            &ctx,
            &topics::of_turbine(ns, topics::TORQUE_COMMAND),
        )?);
        feeds.push(feed::<SampleEnergy>(
            &node,
            &ctx,
            &topics::of_turbine(ns, topics::SAMPLE_ENERGY),
        )?);
        feeds.push(feed::<EnergyReport>(
            &node,
            &ctx,
            &topics::of_turbine(ns, topics::ENERGY),
        )?);
    }
    let mut seen = std::collections::HashSet::new();
    feeds.retain(|f| seen.insert(f.channel.topic().to_string()));
    // Flow control and completion: always read, as every node of the study does.
    let progress_channel =
        channel_for::<StudyProgress>(&ctx, &node.resolve(topics::STUDY_PROGRESS))?;
    let progress_sub =
        node.subscription::<StudyProgress>(topics::STUDY_PROGRESS, &latched_qos())?;
    let clock = Arc::new(SimClock::default());

    // Every channel exists before the server starts: a client's first `advertise` lists them all.
    let server = WebSocketServer::new()
        .name(node.identity().fully_qualified())
        .bind(&address, port)
        .context(&ctx)
        .start()
        .await
        .map_err(|e| {
            let why = match e {
                foxglove::FoxgloveError::Bind(io) => io.to_string(),
                other => other.to_string(),
            };
            anyhow!(
                "cannot serve Foxglove on {address}:{port}: {why} (is another server on that \
                 port? choose another with `foxglove_port:=N` or `-p port:=N`)"
            )
        })?;

    let url = format!("ws://{address}:{}", server.port());
    node.info(&format!(
        "Foxglove live view on {url} ({} channels; in Foxglove: Open connection → Foxglove \
         WebSocket → {url})",
        feeds.len() + 1
    ));

    let mut progress = Box::pin(progress_sub.async_stream());
    let mut poll = tokio::time::interval(SUBSCRIPTION_POLL);
    poll.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            p = progress.next() => {
                let (p, _) = p
                    .context("study progress stream ended")?
                    .map_err(|e| anyhow!("reading study progress: {e:?}"))?;
                log_message(&progress_channel, &clock, &p);
                if p.complete {
                    node.info("study complete");
                    break;
                }
            }
            _ = poll.tick() => follow_subscribers(&mut node, &mut feeds, &clock),
        }
    }
    for f in &mut feeds {
        if let Some(t) = f.task.take() {
            t.abort();
        }
    }
    // Let the server send what it has queued (the completion among it), then close the
    // connections cleanly.
    tokio::time::sleep(DRAIN).await;
    let _ = tokio::time::timeout(SHUTDOWN_TIMEOUT, server.stop().wait()).await;
    Ok(())
}
