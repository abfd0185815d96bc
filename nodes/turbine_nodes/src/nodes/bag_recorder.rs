//! `bag_recorder`: records topics into a rosbag2 bag (metadata.yaml + MCAP), like
//! `ros2 bag record`. By default it records the study's topics and takes part in its flow
//! control: it acknowledges each plant's generator states (`record_ack`, RecorderProgress), and
//! a plant started with `record` set keeps at most `record_window` states ahead, so the bag
//! loses nothing even in the dynamic loop's torrent of messages. It stops when the study is
//! complete (or on Ctrl-C / SIGTERM), finishing the bag either way.

use std::collections::{BTreeMap, VecDeque};
use std::path::PathBuf;
use std::pin::Pin;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use crate::{RECORDER_SILENCE, StudyParams, WindParams, energy_qos, step_qos, topics, wind_qos};
use anyhow::{Context as _, Result, anyhow, bail};
use futures::FutureExt;
use futures::stream::{Stream, StreamExt};
use ros2_client::QosProfile;
use ros2_client::qos;
use turbine_bag::{
    BagOptions, BagThread, BagWriter, MetadataVersion, OfferedQos, TopicId, custom_keys,
};
use turbine_core::parameter_struct;
use turbine_core::{TurbineParams, params::file::to_params_file};
use turbine_interfaces::cdr::to_cdr;
use turbine_interfaces::{
    Clock, DiagnosticArray, EnergyReport, GammaEstimate, GeneratorState, Header, MonitorSample,
    RecorderProgress, RosMessage, SampleEnergy, StudyProgress, Time, TorqueCommand, WindSample,
    registry,
};
use turbine_ros::graph;
use turbine_ros::merge::Merged;
use turbine_ros::node::{NodeHost, RosNode, data_qos, latched_qos};
use turbine_ros::tools::ToolNode;

mod checks;
use checks::{Samples, sequence_problem, state_complete, states_missing, tail_missing};

parameter_struct! {
    /// What to record and how.
    pub struct RecorderParams {
        /// The bag directory to create (must not exist or be empty).
        output: String = String::new(),
        /// Topics to record; empty: the study's topics of `turbines` (wind, clock, progress and
        /// each turbine's generator_state, torque_command, sample_energy, energy, and with
        /// `monitor` its monitor_sample).
        topics: Vec<String> = Vec::new(),
        /// Record every topic of a known type that appears (the study's and any other).
        all: bool = false,
        /// Turbine namespaces (`/gamma_0_9`, …) whose plants wait for this recorder's
        /// acknowledgements; empty with no `topics`: the one turbine in this node's namespace.
        turbines: Vec<String> = Vec::new(),
        /// metadata.yaml version: 9 (Jazzy and later) or 5 (Humble).
        storage_version: i64 = 9,
        /// Stop when `/study_progress` says the study is complete.
        stop_on_complete: bool = true,
        /// Acknowledge a plant's states every this many (at most a quarter of the plants'
        /// `record_window`).
        ack_every: i64 = 8,
    }
}

/// A received message, encoded for the bag.
struct Received {
    topic: usize,
    cdr: Vec<u8>,
    sent_ns: u64,
    /// (sequence, step) of the study's sequenced messages, for the loss check.
    position: Option<(u64, u32)>,
    /// Samples in the study, as the wind samples say.
    total: Option<u64>,
    /// Whether the sample has data, as the wind samples say.
    valid: Option<bool>,
}

type Incoming = Pin<Box<dyn Stream<Item = Result<Received>>>>;

/// At most this many waiting messages are recorded in one go, before the recorder looks at its
/// other inputs (the study's progress, discovery, a stop).
const BURST: usize = 256;

/// What the study's messages say about their place in the run.
trait Sequenced {
    fn position(&self) -> Option<(u64, u32)> {
        None
    }
    fn total(&self) -> Option<u64> {
        None
    }
    /// Whether the sample has data (the wind samples say).
    fn valid(&self) -> Option<bool> {
        None
    }
}
impl Sequenced for WindSample {
    fn position(&self) -> Option<(u64, u32)> {
        Some((self.sequence, 0))
    }
    fn total(&self) -> Option<u64> {
        Some(self.total)
    }
    fn valid(&self) -> Option<bool> {
        Some(self.valid)
    }
}
impl Sequenced for SampleEnergy {
    fn position(&self) -> Option<(u64, u32)> {
        Some((self.sequence, 0))
    }
}
impl Sequenced for GeneratorState {
    fn position(&self) -> Option<(u64, u32)> {
        Some((self.sequence, self.step))
    }
}
impl Sequenced for TorqueCommand {
    fn position(&self) -> Option<(u64, u32)> {
        Some((self.sequence, self.step))
    }
}
impl Sequenced for Clock {}
impl Sequenced for GammaEstimate {}
impl Sequenced for MonitorSample {
    fn position(&self) -> Option<(u64, u32)> {
        Some((self.sequence, 0))
    }
}
impl Sequenced for DiagnosticArray {}
impl Sequenced for Header {}
impl Sequenced for Time {}

impl Sequenced for StudyProgress {}
impl Sequenced for EnergyReport {}
impl Sequenced for RecorderProgress {}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

fn subscribe<M: RosMessage + Sequenced + Send>(
    node: &mut RosNode,
    topic: &str,
    index: usize,
    qos: &QosProfile,
) -> Result<Incoming> {
    let sub = node.subscription::<M>(topic, qos)?;
    let name = topic.to_string();
    // The stream owns its subscription (topics come and go with discovery).
    let messages = sub.into_stream();
    Ok(Box::pin(messages.map(move |m| {
        let (m, info) = m.map_err(|e| anyhow!("reading {name}: {e:?}"))?;
        Ok(Received {
            topic: index,
            cdr: to_cdr(&m),
            sent_ns: info
                .source_timestamp()
                .map_or(0, |t| t.to_nanos().max(0) as u64),
            position: m.position(),
            total: m.total(),
            valid: m.valid(),
        })
    })))
}

/// Subscribes `topic` of ROS type `type_name` (`pkg/msg/Type`).
fn subscribe_by_name(
    node: &mut RosNode,
    topic: &str,
    type_name: &str,
    index: usize,
    qos: &QosProfile,
) -> Result<Incoming> {
    macro_rules! by_name {
        ($($t:ty),*) => {
            $(if type_name == <$t>::full_name() {
                return subscribe::<$t>(node, topic, index, qos);
            })*
        };
    }
    turbine_interfaces::for_each_known_type!(by_name);
    bail!(
        "topic {topic}: type {type_name} is unknown to this build (known: {})",
        registry::KNOWN
            .iter()
            .map(|t| t.full_name())
            .collect::<Vec<_>>()
            .join(", ")
    )
}

fn offered(q: &QosProfile) -> OfferedQos {
    OfferedQos {
        depth: match q.history {
            qos::History::KeepLast { depth } => Some(depth as u32),
            qos::History::KeepAll => None,
        },
        reliable: matches!(q.reliability, qos::Reliability::Reliable { .. }),
        transient_local: matches!(q.durability, qos::Durability::TransientLocal),
    }
}

/// One recorded topic.
struct Recorded {
    name: String,
    id: TopicId,
    /// Next expected (sequence, step) for the study's sequenced topics: a jump or a repeat is a
    /// lost or doubled message.
    last: Option<(u64, u32)>,
    /// Step-sequenced (generator_state / torque_command) or one message per sample.
    stepped: bool,
    /// One message for every sample of the study (wind, sample_energy): complete only with the
    /// last sample.
    per_sample: bool,
    /// Index into the plants' flow-control books, for generator_state topics.
    plant: Option<usize>,
    /// Index into the plants' books, for torque_command topics.
    commands_of: Option<usize>,
    /// The samples whose starting state (step 0) is in the bag, for generator_state topics.
    starts: Samples,
}

/// A plant's acknowledgements.
struct PlantAcks {
    turbine: String,
    publisher: turbine_ros::intra_process::Outbound<RecorderProgress>,
    /// Recorded states not yet acknowledged (waiting for their wind sample to be in the bag too).
    pending: VecDeque<(u64, u32)>,
    /// The last acknowledged state and the count so far.
    last: (u64, u32),
    acked: u64,
    announced: u64,
    /// The turbine's `torque_command` topic.
    command_topic: String,
    /// `None` while that topic is not recorded; then the last command recorded. A state is
    /// acknowledged only once the commands have reached it: the plant then cannot run further
    /// ahead of a command still on its way than its window, which the controller's writer keeps
    /// (KEEP_LAST 48) for a repair. Acknowledged on the wind alone, a command that UDP dropped
    /// was overwritten before its repair when the plants went on (seen under load: 169 of a
    /// turbine's 9 182 commands missing from a bag).
    commands: Option<Option<(u64, u32)>>,
}

/// The node's body: starts the node on `host` with `args` and runs it to the end.
pub async fn run(args: turbine_ros::args::RosArgs, host: &NodeHost) -> Result<()> {
    let (mut model, mut study, mut wind, mut settings) = (
        TurbineParams::default(),
        StudyParams::default(),
        WindParams::default(),
        RecorderParams::default(),
    );
    let mut node = host.start(
        "bag_recorder",
        args,
        &mut [&mut model, &mut study, &mut wind, &mut settings],
    )?;
    if settings.output.is_empty() {
        bail!("parameter `output` (the bag directory) is required");
    }
    let version = u32::try_from(settings.storage_version)
        .ok()
        .and_then(MetadataVersion::from_number)
        .ok_or_else(|| {
            anyhow!(
                "parameter `storage_version` must be 9 (Jazzy) or 5 (Humble), got {}",
                settings.storage_version
            )
        })?;
    if settings.ack_every < 1 {
        bail!(
            "parameter `ack_every` must be >= 1, got {}",
            settings.ack_every
        );
    }
    model.validate()?;
    study.validate()?;
    let mut custom = BTreeMap::from([
        (custom_keys::PARAMETERS.to_string(), to_params_file(&model)),
        (custom_keys::METHOD.to_string(), study.method.clone()),
        (custom_keys::SPEEDUP.to_string(), study.speedup.to_string()),
    ]);
    // The replayed file as the other nodes name it (the bundled year when none is given), read
    // so that a bad one is refused before anything is recorded; the series itself is not kept.
    let wind_file = wind.read()?.path;
    custom.insert(custom_keys::WIND_FILE.to_string(), wind_file);
    let distro = if cfg!(feature = "humble") {
        "humble"
    } else {
        "jazzy"
    };
    // Written on a thread of its own: composed with the study, this node shares one thread
    // with all of its nodes.
    let mut bag = BagThread::spawn(BagWriter::create(
        &PathBuf::from(&settings.output),
        BagOptions {
            version,
            ros_distro: distro.into(),
            custom_data: custom,
        },
    )?)?;

    let own_ns = node.identity().namespace.clone();
    // Fully qualified, as discovery names the topics this recorder compares with.
    let identity = node.identity().clone();
    let in_turbine = |ns: &str, t: &str| identity.expand(&topics::of_turbine(ns, t));
    let turbines: Vec<String> = if settings.turbines.is_empty() {
        vec![own_ns.clone()]
    } else {
        settings.turbines.clone()
    };
    // The study's topics with the QoS their publishers offer.
    let mut study_topics: Vec<(String, String, QosProfile)> = vec![
        (
            identity.expand(topics::WIND),
            WindSample::full_name(),
            wind_qos(),
        ),
        (topics::CLOCK.into(), Clock::full_name(), wind_qos()),
        (
            identity.expand(topics::STUDY_PROGRESS),
            StudyProgress::full_name(),
            latched_qos(),
        ),
    ];
    for ns in &turbines {
        study_topics.extend([
            (
                in_turbine(ns, topics::GENERATOR_STATE),
                GeneratorState::full_name(),
                step_qos(),
            ),
            (
                in_turbine(ns, topics::TORQUE_COMMAND),
                TorqueCommand::full_name(),
                step_qos(),
            ),
            (
                in_turbine(ns, topics::SAMPLE_ENERGY),
                SampleEnergy::full_name(),
                energy_qos(),
            ),
            (
                in_turbine(ns, topics::ENERGY),
                EnergyReport::full_name(),
                data_qos(10),
            ),
        ]);
        // The torque monitor's summary of each sample: what `turbine report` rebuilds the
        // report's monitor section from.
        if study.monitor {
            study_topics.push((
                in_turbine(ns, topics::MONITOR_SAMPLE),
                MonitorSample::full_name(),
                energy_qos(),
            ));
        }
    }
    let wanted: Vec<(String, String, QosProfile)> = if settings.topics.is_empty() {
        study_topics.clone()
    } else {
        let mut w = Vec::new();
        for t in &settings.topics {
            let name = node.resolve(t);
            match study_topics.iter().find(|(n, _, _)| *n == name) {
                Some(known) => w.push(known.clone()),
                None => w.push((name, String::new(), data_qos(10))),
            }
        }
        w
    };

    let mut incoming: Merged<Incoming> = Merged::new();
    let mut recorded: Vec<Recorded> = Vec::new();
    let mut plants: Vec<PlantAcks> = Vec::new();
    // Topics whose type must come from discovery (named explicitly, or `all`).
    let mut undiscovered: Vec<String> = Vec::new();

    // Our reader: as reliable/durable as offered, as deep as the nodes' data readers.
    let reader_qos = |q: &QosProfile| crate::reader_qos(q.clone());
    let add = |node: &mut RosNode,
               bag: &mut BagThread,
               recorded: &mut Vec<Recorded>,
               plants: &mut Vec<PlantAcks>,
               incoming: &mut Merged<Incoming>,
               name: &str,
               type_name: &str,
               qos: &QosProfile|
     -> Result<()> {
        let known = registry::find(type_name)
            .ok_or_else(|| anyhow!("topic {name}: type {type_name} is unknown to this build"))?;
        let known_name = known.full_name();
        let id = bag.add_topic(name, &known_name, &(known.schema)(), &[offered(qos)])?;
        let index = recorded.len();
        incoming.push(subscribe_by_name(
            node,
            name,
            &known_name,
            index,
            &reader_qos(qos),
        )?);
        let stepped =
            type_name == GeneratorState::full_name() || type_name == TorqueCommand::full_name();
        let mut plant = None;
        if type_name == GeneratorState::full_name()
            && let Some(ns) = turbines
                .iter()
                .find(|ns| in_turbine(ns, topics::GENERATOR_STATE) == name)
        {
            let p = plants.len();
            plant = Some(p);
            let command_topic = in_turbine(ns, topics::TORQUE_COMMAND);
            // Its commands may have been added before it (or are added after: below).
            let mut commands = None;
            for r in recorded.iter_mut().filter(|r| r.name == command_topic) {
                r.commands_of = Some(p);
                commands = Some(None);
            }
            plants.push(PlantAcks {
                turbine: ns.clone(),
                publisher: node.publisher::<RecorderProgress>(
                    &in_turbine(ns, topics::RECORD_ACK),
                    &latched_qos(),
                )?,
                pending: VecDeque::new(),
                last: (0, 0),
                acked: 0,
                announced: 0,
                command_topic,
                commands,
            });
        }
        // The plant whose commands these are, if its states were added before.
        let mut commands_of = None;
        if type_name == TorqueCommand::full_name() {
            commands_of = plants.iter().position(|p| p.command_topic == name);
            if let Some(p) = commands_of {
                plants[p].commands.get_or_insert(None);
            }
        }
        recorded.push(Recorded {
            name: name.to_string(),
            id,
            last: None,
            stepped,
            per_sample: type_name == WindSample::full_name()
                || type_name == SampleEnergy::full_name()
                || type_name == MonitorSample::full_name(),
            plant,
            commands_of,
            starts: Samples::default(),
        });
        Ok(())
    };
    for (name, ty, q) in &wanted {
        if ty.is_empty() {
            undiscovered.push(name.clone());
        } else {
            add(
                &mut node,
                &mut bag,
                &mut recorded,
                &mut plants,
                &mut incoming,
                name,
                ty,
                q,
            )?;
        }
    }
    // The study's nodes outside the turbines' namespaces (the replay and the accountant of the
    // paper study) hear on `record_ack` of this recorder's namespace that it has finished.
    let own_ack = identity.expand(topics::RECORD_ACK);
    let done_pub = if plants
        .iter()
        .any(|p| in_turbine(&p.turbine, topics::RECORD_ACK) == own_ack)
    {
        None
    } else {
        Some(node.publisher::<RecorderProgress>(topics::RECORD_ACK, &latched_qos())?)
    };
    let progress_sub =
        node.subscription::<StudyProgress>(topics::STUDY_PROGRESS, &latched_qos())?;
    let mut progress = Box::pin(progress_sub.async_stream());
    node.info(&format!(
        "recording {} topic(s){} into {} (metadata version {})",
        recorded.len() + undiscovered.len(),
        if settings.all {
            " and every other of a known type"
        } else {
            ""
        },
        settings.output,
        version.number()
    ));

    let mut discovery = tokio::time::interval(Duration::from_millis(250));
    let ack_every = settings.ack_every as u64;
    let mut wind_last: Option<u64> = None;
    // The first wind sample recorded, and which samples have data.
    let mut wind_first: Option<u64> = None;
    let mut valid_wind = Samples::default();
    let mut total: Option<u64> = None;
    // When `/study_progress` said the study is complete.
    let mut completed_at: Option<tokio::time::Instant> = None;
    let mut warned_unknown: Vec<String> = Vec::new();
    // Ctrl-C / SIGTERM (in a container: its stop request) finish the bag.
    let mut interruption = host
        .interruption()
        .context("installing the SIGTERM handler")?;
    let mut losses: Vec<String> = Vec::new();
    let wind_topic = identity.expand(topics::WIND);

    let mut last_message = tokio::time::Instant::now();
    let mut stopped_on_completion = false;
    let mut interrupted_by: Option<&'static str> = None;
    let mut study_failure: Option<String> = None;
    loop {
        // After completion, keep draining until no message has come for a moment, and while a
        // per-sample topic still lacks the last samples, for up to RECORDER_SILENCE (the nodes
        // wait for this recorder, so their writers can still resend).
        let drained = last_message + Duration::from_millis(500);
        let stop_at = match completed_at {
            Some(t) if !tail_missing(&recorded, total).is_empty() => {
                drained.max(t + RECORDER_SILENCE)
            }
            _ => drained,
        };
        let quiet = tokio::time::sleep_until(stop_at);
        tokio::select! {
            m = incoming.next(), if !incoming.is_empty() => {
                // This message and those already waiting behind it, up to BURST: the select
                // and its timer are set up once for them, not per message.
                let mut next = m;
                let mut burst = 0;
                // One receive time for the burst: these messages were all waiting when it began.
                let received_ns = now_ns();
                while let Some(m) = next {
                    let m = m?;
                    let r = &mut recorded[m.topic];
                    bag.write(r.id, received_ns, m.sent_ns, &m.cdr)?;
                    total = total.or(m.total);
                    if let Some(pos) = m.position {
                        if let Some(problem) = sequence_problem(r, pos) {
                            losses.push(problem);
                        }
                        if r.last.is_none_or(|l| pos > l) {
                            r.last = Some(pos);
                        }
                        if r.name == wind_topic {
                            wind_last = Some(pos.0);
                            wind_first.get_or_insert(pos.0);
                            if m.valid == Some(true) {
                                valid_wind.insert(pos.0);
                            }
                        }
                        if let Some(p) = r.plant {
                            plants[p].pending.push_back(pos);
                            if pos.1 == 0 {
                                r.starts.insert(pos.0);
                            }
                        }
                        if let Some(p) = r.commands_of
                            && let Some(last) = &mut plants[p].commands
                        {
                            *last = Some(last.map_or(pos, |c| c.max(pos)));
                        }
                    }
                    // Acknowledge states whose wind sample and commands are in the bag too.
                    for p in &mut plants {
                        while let Some(&pos) = p.pending.front()
                            && state_complete(pos, wind_last, p.commands)
                        {
                            p.pending.pop_front();
                            p.last = pos;
                            p.acked += 1;
                        }
                        // The first acknowledgement at once: a plant that did not wait for this
                        // recorder (it joined a running study) starts waiting now.
                        if p.acked >= p.announced + ack_every || (p.announced == 0 && p.acked > 0) {
                            p.announced = p.acked;
                            acknowledge(p, node.now(), true)?;
                        }
                    }
                    burst += 1;
                    if burst == BURST {
                        break;
                    }
                    next = incoming.next().now_or_never().flatten();
                }
                if burst > 0 {
                    last_message = tokio::time::Instant::now();
                }
            }
            p = progress.next() => {
                if let Some(Ok((p, _))) = p {
                    if !p.failure.is_empty() {
                        // The study will not go on: what is in the bag is all there is.
                        study_failure = Some(p.failure);
                        break;
                    }
                    if p.complete && settings.stop_on_complete {
                        completed_at.get_or_insert_with(tokio::time::Instant::now);
                    }
                }
            }
            _ = discovery.tick(), if settings.all || !undiscovered.is_empty() => {
                // The topics, their publishers' types and QoS, as `turbine topics` sees them.
                for info in graph::discovered_topics(&node.context().domain_participant()) {
                    let name = info.name.as_str();
                    // Already recorded, or this recorder's own acknowledgements.
                    if recorded.iter().any(|r| r.name == name)
                        || turbines.iter().any(|ns| in_turbine(ns, topics::RECORD_ACK) == name)
                    {
                        continue;
                    }
                    let explicit = undiscovered.iter().any(|u| u == name);
                    if !explicit && !settings.all {
                        continue;
                    }
                    let types = info.publisher_types();
                    let ros_type = match types.as_slice() {
                        [] => continue, // only subscribers so far
                        [one] if registry::find(one).is_some() => one.clone(),
                        _ => {
                            let why = if types.len() == 1 {
                                format!("type {} is unknown to this build", types[0])
                            } else {
                                format!("it is published with several types ({})", types.join(", "))
                            };
                            if explicit {
                                bail!("topic {name}: {why}");
                            }
                            if !warned_unknown.iter().any(|u| u == name) {
                                node.info(&format!("not recording {name}: {why}"));
                                warned_unknown.push(name.to_string());
                            }
                            continue;
                        }
                    };
                    // What `ros2 topic echo` would ask for: matching every publisher.
                    let q = ToolNode::subscription_qos(info.subscription_qos(), 10);
                    add(&mut node, &mut bag, &mut recorded, &mut plants, &mut incoming, name, &ros_type, &q)?;
                    undiscovered.retain(|u| u != name);
                    node.info(&format!("recording {name} [{ros_type}]"));
                }
            }
            _ = quiet, if completed_at.is_some() => {
                stopped_on_completion = true;
                break;
            }
            how = interruption.wait() => {
                interrupted_by = Some(how);
                break;
            }
        }
    }
    if stopped_on_completion {
        losses.extend(tail_missing(&recorded, total));
        // A recorder that joined a running study has only what came after it.
        if wind_first == Some(0) {
            losses.extend(states_missing(&recorded, &valid_wind, total));
        }
    }
    // The study's nodes need not wait for this recorder any more.
    for p in &plants {
        acknowledge(p, node.now(), false)?;
    }
    if let Some(done) = &done_pub {
        done.publish(RecorderProgress {
            header: Header::at(node.now()),
            turbine: own_ns.clone(),
            recording: false,
            ..RecorderProgress::default()
        })
        .map_err(|e| anyhow!("publishing record_ack: {e:?}"))?;
    }
    let counts: Vec<String> = recorded
        .iter()
        .map(|r| format!("{} {}", r.name, bag.count(r.id)))
        .collect();
    bag.set_custom(
        custom_keys::ENDED,
        &match (interrupted_by, &study_failure) {
            (Some(how), _) => format!("interrupted by {how}"),
            (None, Some(why)) => format!("interrupted by the study's failure ({why})"),
            (None, None) => turbine_bag::recorded::ENDED_COMPLETE.to_string(),
        },
    )?;
    let meta = bag.finish()?;
    node.info(&format!(
        "bag {} finished: {} messages ({})",
        settings.output,
        meta.message_count,
        counts.join(", ")
    ));
    if !undiscovered.is_empty() {
        node.info(&format!(
            "never published, not in the bag: {}",
            undiscovered.join(", ")
        ));
    }
    // Let the last word reach the nodes waiting for it (else they wait RECORDER_SILENCE).
    tokio::time::sleep(Duration::from_millis(300)).await;
    if let Some(why) = study_failure {
        bail!("the study failed, the bag holds it up to then: {why}");
    }
    if !losses.is_empty() {
        bail!(
            "the bag is incomplete: {} (and {} more)",
            losses[0],
            losses.len() - 1
        );
    }
    Ok(())
}

/// Tells a plant which of its states are in the bag (and whether this recorder goes on).
fn acknowledge(p: &PlantAcks, now: f64, recording: bool) -> Result<()> {
    p.publisher
        .publish(RecorderProgress {
            header: Header::at(now),
            turbine: p.turbine.clone(),
            sequence: p.last.0,
            step: p.last.1,
            generator_states: p.acked,
            recording,
        })
        .map_err(|e| anyhow!("publishing record_ack of {}: {e:?}", p.turbine))
}
