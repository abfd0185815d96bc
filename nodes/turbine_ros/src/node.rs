//! The DDS side shared by every node: a ros2-client node set up the way `ros2 launch` expects
//! (names, namespace, remaps, parameters from files and `-p`, `ROS_DOMAIN_ID`, declared
//! parameters for `ros2 param`, `/rosout`), typed publishers and subscriptions for
//! [`RosMessage`] types, and `/clock` as `rosgraph_msgs/msg/Clock`.

use std::sync::Arc;
use std::time::Duration;

use ros2_client::dds::{Context, Node};
use ros2_client::log::LogLevel;
use ros2_client::parameters::ParameterValue as RosParamValue;
use ros2_client::{MessageTypeName, Name, NodeName, NodeOptions, QosProfile};

use turbine_core::params::file::{ApplyError, ParamsFile};
use turbine_core::params::{ParamError, ParamValue, Parameters};
use turbine_interfaces::RosMessage;

use crate::args::RosArgs;
use crate::discovery::Discovery;
use crate::inbound::{Inbound, InputGuard, UNDECODABLE_TOPIC, undecodable_qos};
use crate::intra_process::{IntraProcess, Outbound};
use crate::names::NodeIdentity;
use crate::parameter_services::{self, DeclaredParameter, ParameterTable};
#[cfg(not(feature = "security"))]
use crate::security::SecurityError;
use crate::security::{Secured, SecurityEnv};
use turbine_interfaces::DiagnosticArray;

pub use crate::error::NodeError;
pub use crate::log::{Logger, RosoutWriter};
pub use crate::profiles::{PUBLISH_WAIT, data_qos, latched_qos, rosout_qos};
pub use ros2_client::qos;

/// The standard parameters every ROS 2 node has.
#[derive(Clone, Debug, PartialEq)]
pub struct StandardParams {
    /// `use_sim_time`: ROS time follows `/clock`.
    pub use_sim_time: bool,
}

impl Parameters for StandardParams {
    fn descriptors(&self) -> Vec<turbine_core::params::ParamDescriptor> {
        vec![turbine_core::params::ParamDescriptor {
            name: "use_sim_time",
            description: "Use /clock (rosgraph_msgs/msg/Clock) as ROS time.",
            value: ParamValue::Bool(self.use_sim_time),
        }]
    }
    fn set(&mut self, name: &str, value: &ParamValue) -> Result<bool, ParamError> {
        if name == "use_sim_time" {
            self.use_sim_time = turbine_core::params::convert(name, value)?;
            Ok(true)
        } else {
            Ok(false)
        }
    }
}

/// Reads `ROS_DOMAIN_ID` (0 when unset), as rcl does.
pub fn domain_id_from_env() -> Result<u16, NodeError> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(s) if s.trim().is_empty() => Ok(0),
        Ok(s) => match s.trim().parse::<u16>() {
            Ok(d) if d <= 232 => Ok(d),
            _ => Err(NodeError::Domain(s)),
        },
    }
}

/// A DDS participant of its own on `ROS_DOMAIN_ID`, with the discovery range of the
/// environment ([`Discovery::from_env`]) and, with `ROS_SECURITY_ENABLE=true`, DDS Security
/// from the enclave `enclave` (`-e`; see [`crate::security`]), as the ros2-client Context of
/// one process.
pub fn own_context(enclave: Option<&str>) -> Result<Context, NodeError> {
    own_context_secured(&SecurityEnv::from_env()?, enclave)
}

/// [`own_context`] with the security settings `security` instead of the environment's (the
/// launcher's progress participant under `keystore:=`).
pub fn own_context_secured(
    security: &SecurityEnv,
    enclave: Option<&str>,
) -> Result<Context, NodeError> {
    // RustDDS and ros2-client log through `log`; RUST_LOG shows those records (once per process).
    if std::env::var_os("RUST_LOG").is_some() {
        let _ = env_logger::try_init();
    }
    let domain = domain_id_from_env()?;
    #[cfg_attr(not(feature = "security"), allow(unused_mut))]
    let mut builder = Discovery::from_env()?.participant_builder(domain);
    match security.secured(enclave)? {
        Secured::Off => {}
        #[cfg(feature = "security")]
        Secured::With(dir) => {
            builder = builder.builtin_security(
                ros2_client::dds::rustdds::DomainParticipantSecurityConfigFiles::with_ros_default_names(
                    dir,
                    String::new(),
                ),
            );
        }
        #[cfg(not(feature = "security"))]
        Secured::With(_) => return Err(SecurityError::NotBuilt.into()),
        // As rcl: Permissive runs without, and says so.
        Secured::Unsecured(why) => {
            eprintln!(
                "[WARN] security: {why}: running unsecured (ROS_SECURITY_STRATEGY=Permissive)"
            )
        }
    }
    let participant = builder
        .build()
        .map_err(|e| NodeError::Dds(format!("{e:?}")))?;
    Context::from_domain_participant(participant).map_err(|e| NodeError::Dds(format!("{e:?}")))
}

/// Applies parameters files and `-p` rules to the parameter sets, in the order rcl does
/// (files in order, then `-p`); a name no set knows is an error naming it.
pub fn apply_parameters(
    args: &RosArgs,
    identity: &NodeIdentity,
    sets: &mut [&mut dyn Parameters],
) -> Result<(), NodeError> {
    let fq = identity.fully_qualified();
    let known: Vec<&'static str> = sets.iter().flat_map(|s| s.names()).collect();
    let set_one = |sets: &mut [&mut dyn Parameters], name: &str, value: &ParamValue| {
        for s in sets.iter_mut() {
            if s.set(name, value)? {
                return Ok(());
            }
        }
        Err(ParamError::Unknown {
            name: name.to_string(),
            known: known.join(", "),
        })
    };
    for file in &args.params_files {
        let f = ParamsFile::read(file)?;
        for (name, value) in f.params_for(&fq) {
            set_one(sets, &name, &value).map_err(|error| ApplyError {
                path: f.path.clone(),
                error,
            })?;
        }
    }
    for p in args.params_for(&identity.name) {
        set_one(sets, &p.name, &p.value).map_err(|source| NodeError::Param {
            name: p.name.clone(),
            source,
        })?;
    }
    Ok(())
}

/// A parameter value as ros2-client carries it.
pub fn to_ros_value(v: &ParamValue) -> RosParamValue {
    match v {
        ParamValue::Bool(b) => RosParamValue::Boolean(*b),
        ParamValue::Integer(i) => RosParamValue::Integer(*i),
        ParamValue::Double(d) => RosParamValue::Double(*d),
        ParamValue::String(s) => RosParamValue::String(s.clone()),
        ParamValue::BoolArray(v) => RosParamValue::BooleanArray(v.clone()),
        ParamValue::IntegerArray(v) => RosParamValue::IntegerArray(v.clone()),
        ParamValue::DoubleArray(v) => RosParamValue::DoubleArray(v.clone()),
        ParamValue::StringArray(v) => RosParamValue::StringArray(v.clone()),
    }
}

/// What the parameter services show of a parameter.
fn declared_parameter(d: &turbine_core::params::ParamDescriptor) -> DeclaredParameter {
    DeclaredParameter {
        name: d.name.to_string(),
        value: to_ros_value(&d.value),
        description: d.description.to_string(),
    }
}

/// Where a node runs: on a DDS participant of its own (one node per process, as `ros2 run`
/// starts it) or on a [`Context`] shared by the nodes of a container (one participant for them
/// all, as `rclcpp_components`' container does). Each node keeps its own name, namespace,
/// parameters (declared, with their services), remaps, logger name and `/rosout` writer either
/// way; every node has its own `/rosout` and `/parameter_events` writers and parameter services,
/// while the Context publishes one `ros_discovery_info` listing all of its nodes.
///
/// A host serves one node: it also keeps that node's `/rosout` handle, so that a fatal error can
/// be logged after the node's task has ended ([`NodeHost::log_fatal`]), and tells a node that
/// handles its own signals when to stop ([`NodeHost::interruption`]).
pub struct NodeHost {
    /// The shared Context; `None`: the node creates its own on `ROS_DOMAIN_ID`.
    context: Option<Context>,
    /// The container's stop request (Ctrl-C, SIGTERM or another node's failure).
    stop: Option<tokio::sync::watch::Receiver<bool>>,
    fatal: std::sync::OnceLock<Logger>,
    /// The container's intra-process topics, when the node opts in.
    intra: Option<Arc<IntraProcess>>,
}

impl NodeHost {
    /// A node in a process of its own: its own participant on `ROS_DOMAIN_ID`, the process's
    /// signals.
    pub fn standalone() -> NodeHost {
        NodeHost {
            context: None,
            stop: None,
            fatal: std::sync::OnceLock::new(),
            intra: None,
        }
    }

    /// A node of a container: on the container's `context`, stopping when `stop` turns true.
    pub fn shared(context: Context, stop: tokio::sync::watch::Receiver<bool>) -> NodeHost {
        NodeHost {
            context: Some(context),
            stop: Some(stop),
            fatal: std::sync::OnceLock::new(),
            intra: None,
        }
    }

    /// The same host, its node delivering and receiving `intra`'s topics within the process
    /// ([`crate::intra_process`]).
    pub fn with_intra_process(mut self, intra: Arc<IntraProcess>) -> NodeHost {
        self.intra = Some(intra);
        self
    }

    /// Whether the node shares a container's participant.
    pub fn is_shared(&self) -> bool {
        self.context.is_some()
    }

    /// Starts the node (see [`RosNode::start_on`]) and keeps its `/rosout` handle for
    /// [`NodeHost::log_fatal`].
    pub fn start(
        &self,
        default_name: &str,
        args: RosArgs,
        sets: &mut [&mut dyn Parameters],
    ) -> Result<RosNode, NodeError> {
        let node = RosNode::create(
            self.context.as_ref(),
            self.intra.clone(),
            default_name,
            args,
            sets,
        )?;
        let _ = self.fatal.set(node.logger.clone());
        Ok(node)
    }

    /// Logs a fatal error on `/rosout` from the node this host started (if any), so that a user
    /// watching `/rosout` sees why the node stops; stderr is the caller's business.
    pub fn log_fatal(&self, message: &str) {
        if let Some(logger) = self.fatal.get() {
            logger.rosout_fatal(message, file!(), line!());
        }
    }

    /// The stop request of a node that handles its own signals (the bag recorder finishes its
    /// bag): in a process of its own Ctrl-C or SIGTERM (whose handler is installed here, so
    /// create it once, early), in a container the container's stop request (the container
    /// turns both signals into one).
    pub fn interruption(&self) -> std::io::Result<Interruption> {
        Ok(match &self.stop {
            Some(stop) => Interruption {
                sigterm: None,
                stop: Some(stop.clone()),
            },
            None => Interruption {
                sigterm: Some(tokio::signal::unix::signal(
                    tokio::signal::unix::SignalKind::terminate(),
                )?),
                stop: None,
            },
        })
    }

    /// Resolves when the container asks its nodes to stop; never for a node of its own process
    /// (the process's Ctrl-C is the runner's business there).
    pub async fn stopped(&self) {
        match self.stop.clone() {
            Some(mut stop) => {
                let _ = stop.wait_for(|s| *s).await;
            }
            None => std::future::pending().await,
        }
    }
}

/// A node's stop request: see [`NodeHost::interruption`].
pub struct Interruption {
    sigterm: Option<tokio::signal::unix::Signal>,
    stop: Option<tokio::sync::watch::Receiver<bool>>,
}

impl Interruption {
    /// Waits for the stop request; returns what it was (`SIGINT`, `SIGTERM`, or the
    /// container's stop request).
    pub async fn wait(&mut self) -> &'static str {
        if let Some(stop) = &mut self.stop {
            let _ = stop.wait_for(|s| *s).await;
            return "the stop request of its container";
        }
        match &mut self.sigterm {
            Some(sigterm) => {
                tokio::select! {
                    _ = tokio::signal::ctrl_c() => "SIGINT",
                    _ = sigterm.recv() => "SIGTERM",
                }
            }
            None => std::future::pending().await,
        }
    }
}

/// A running ROS 2 node.
pub struct RosNode {
    node: Node,
    logger: Logger,
    /// Where undecodable samples are counted (set once the node exists).
    input: Option<std::sync::Arc<InputGuard>>,
    identity: NodeIdentity,
    args: RosArgs,
    /// Set by its host once the node exists: its own start-up endpoints use DDS.
    intra: Option<Arc<IntraProcess>>,
    _context: Context,
}

impl RosNode {
    /// Parses the parameters for `sets` from the command line, creates the DDS participant on
    /// `ROS_DOMAIN_ID` and the node with every parameter declared, and serves its parameter
    /// services on the current tokio runtime.
    pub fn start(
        default_name: &str,
        args: RosArgs,
        sets: &mut [&mut dyn Parameters],
    ) -> Result<RosNode, NodeError> {
        RosNode::start_on(None, default_name, args, sets)
    }

    /// As [`RosNode::start`], on `context` when given (a participant shared with other nodes of
    /// the process: `ROS_DOMAIN_ID` is then the Context's business), else on a participant of
    /// its own. Either way the node has its own parameters and parameter services,
    /// `/rosout` writer and logger name.
    pub fn start_on(
        context: Option<&Context>,
        default_name: &str,
        args: RosArgs,
        sets: &mut [&mut dyn Parameters],
    ) -> Result<RosNode, NodeError> {
        RosNode::create(context, None, default_name, args, sets)
    }

    /// As [`RosNode::start_on`], delivering and receiving `intra`'s topics within the process
    /// when given — its `/clock` too, when the process's replay publishes it.
    fn create(
        context: Option<&Context>,
        intra: Option<Arc<IntraProcess>>,
        default_name: &str,
        args: RosArgs,
        sets: &mut [&mut dyn Parameters],
    ) -> Result<RosNode, NodeError> {
        let identity = NodeIdentity::new(
            args.namespace.as_deref().unwrap_or("/"),
            args.node_name.as_deref().unwrap_or(default_name),
        )?;
        let mut standard = StandardParams {
            use_sim_time: false,
        };
        {
            let mut all: Vec<&mut dyn Parameters> = Vec::with_capacity(sets.len() + 1);
            all.push(&mut standard);
            for s in sets.iter_mut() {
                all.push(&mut **s);
            }
            apply_parameters(&args, &identity, &mut all)?;
        }
        let context = match context {
            Some(c) => c.clone(),
            None => own_context(args.enclave.as_deref())?,
        };
        let mut declared = Vec::new();
        for d in standard.descriptors() {
            declared.push(declared_parameter(&d));
        }
        for s in sets.iter() {
            for d in s.descriptors() {
                declared.push(declared_parameter(&d));
            }
        }
        // `/rosout` is ours (rcl's QoS), and so are the parameter services: ros2-client's
        // spinner would serve them, but it also subscribes `/clock` with the wrong type.
        let options = NodeOptions::new()
            .enable_rosout(false)
            .start_parameter_services(false);
        let name = NodeName::new(&identity.namespace, &identity.name)
            .map_err(|e| NodeError::Dds(format!("node name: {e:?}")))?;
        let mut node = context
            .new_node(name, options)
            .map_err(|e| NodeError::Dds(format!("{e:?}")))?;
        let writer = if args.rosout_disabled {
            None
        } else {
            let topic = context.get_rosout_topic();
            Some(
                node.create_publisher(&topic, Some(rosout_qos()))
                    .map_err(|e| NodeError::Dds(format!("/rosout writer: {e:?}")))?,
            )
        };
        let rosout = RosoutWriter::new(writer, identity.name.clone());
        parameter_services::serve(&mut node, ParameterTable::new(declared))?;
        let logger = Logger::new(
            rosout,
            identity.logger_name(),
            args.stdout_disabled,
            standard
                .use_sim_time
                .then(|| std::sync::Arc::new(std::sync::atomic::AtomicI64::new(0))),
        );
        let mut ros_node = RosNode {
            node,
            logger,
            input: None,
            identity,
            args,
            intra: None,
            _context: context,
        };
        let counts_pub =
            ros_node.publisher::<DiagnosticArray>(UNDECODABLE_TOPIC, &undecodable_qos())?;
        ros_node.input = Some(std::sync::Arc::new(InputGuard::new(
            ros_node.logger.clone(),
            ros_node.identity.fully_qualified(),
            ros_node.identity.namespace.clone(),
            counts_pub,
        )));
        // After the `/undecodable_input` writer, which stays on DDS (the accountant reads it
        // from every node, in the process or not).
        ros_node.intra = intra;
        if let Some(now) = ros_node.logger.sim_time() {
            ros_node.follow_clock(now)?;
        }
        Ok(ros_node)
    }

    /// Subscribes `/clock` as `rosgraph_msgs/msg/Clock` (ros2-client's own sim-time reader
    /// expects `builtin_interfaces/msg/Time` there, which standard publishers do not send) and
    /// keeps the latest value as this node's ROS time.
    fn follow_clock(
        &mut self,
        now: std::sync::Arc<std::sync::atomic::AtomicI64>,
    ) -> Result<(), NodeError> {
        use futures::StreamExt;
        let qos = QosProfile::publisher_default()
            .reliability_best_effort()
            .history(qos::History::KeepLast { depth: 1 });
        // Of a `/clock` published in the process, its hub's samples, taken at once: waiting for
        // the other nodes' start (`Inbound::gated`) would mark this node started before it
        // has made its own subscriptions.
        let sub = match self.intra.as_ref().filter(|i| i.is_local("/clock")) {
            Some(intra) => Inbound::local(intra.subscribe("/clock", Some(1))?, "/clock".into()),
            None => self.subscription::<turbine_interfaces::Clock>("/clock", &qos)?,
        };
        tokio::spawn(async move {
            let mut clock = Box::pin(sub.async_stream());
            while let Some(m) = clock.next().await {
                if let Ok((c, _)) = m {
                    let ns = c.clock.sec as i64 * 1_000_000_000 + c.clock.nanosec as i64;
                    now.store(ns, std::sync::atomic::Ordering::Relaxed);
                }
            }
        });
        Ok(())
    }

    /// ROS time \[s\]: the latest `/clock` with `use_sim_time` (0 before the first), else the
    /// system clock.
    pub fn now(&self) -> f64 {
        self.logger.now()
    }

    /// Says which writer sent a sample, for an error about it: `writer 0110…c1 of node
    /// /turbine/wind_replay` when a node announces it in `ros_discovery_info` (read for at most
    /// `wait`), else `writer 0110…c1, which no ROS node announces`.
    pub async fn describe_writer(&mut self, writer: ros2_client::Gid, wait: Duration) -> String {
        use futures::StreamExt;
        let hex: String = writer
            .as_bytes()
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        let sub = crate::graph::discovery_info_subscription(&self._context, &mut self.node).ok();
        let mut graph = crate::graph::NodeGraph::default();
        if let Some(sub) = sub {
            let mut infos = Box::pin(sub.async_stream());
            let _ = tokio::time::timeout(wait, async {
                while let Some(m) = infos.next().await {
                    if let Ok((info, _)) = m {
                        graph.update(info);
                        if graph.writer_node(&writer).is_some() {
                            break;
                        }
                    }
                }
            })
            .await;
        }
        match graph.writer_node(&writer) {
            Some(node) => format!("writer {hex} of node {node}"),
            None => format!("writer {hex}, which no ROS node announces"),
        }
    }

    /// The samples this node dropped because they did not decode, per (resolved) topic.
    pub fn undecodable(&self) -> Vec<(String, u64)> {
        self.input.as_ref().map(|g| g.counts()).unwrap_or_default()
    }

    /// The node's name and namespace.
    pub fn identity(&self) -> &NodeIdentity {
        &self.identity
    }

    /// The parsed arguments (application arguments included).
    pub fn args(&self) -> &RosArgs {
        &self.args
    }

    /// The underlying ros2-client node.
    pub fn inner(&mut self) -> &mut Node {
        &mut self.node
    }

    /// Resolves a topic name (relative to the namespace, remapped).
    pub fn resolve(&self, topic: &str) -> String {
        self.identity.resolve(topic, &self.args.remaps)
    }

    fn topic<M: RosMessage>(
        &self,
        topic: &str,
        qos: &QosProfile,
    ) -> Result<ros2_client::dds::rustdds::Topic, NodeError> {
        let resolved = self.resolve(topic);
        let name = Name::parse(&resolved)
            .map_err(|e| NodeError::Dds(format!("topic `{resolved}`: {e:?}")))?;
        self.node
            .create_topic(&name, MessageTypeName::new(M::PACKAGE, M::NAME), qos)
            .map_err(|e| NodeError::Dds(format!("topic `{resolved}`: {e:?}")))
    }

    /// The DDS context (for discovery: the participant's discovered writers and readers).
    pub fn context(&self) -> &Context {
        &self._context
    }

    /// A publisher on `topic` (resolved and remapped); in a container with intra-process
    /// delivery also to the process's subscriptions of it ([`crate::intra_process`]), where it
    /// must be among the topics the node's plugin declares.
    pub fn publisher<M: RosMessage + Send + Sync>(
        &mut self,
        topic: &str,
        qos: &QosProfile,
    ) -> Result<Outbound<M>, NodeError> {
        let t = self.topic::<M>(topic, qos)?;
        let dds = self
            .node
            .create_publisher(&t, Some(qos.clone()))
            .map_err(|e| NodeError::Dds(format!("publisher `{topic}`: {e:?}")))?;
        match &self.intra {
            None => Ok(Outbound::new(dds)),
            Some(intra) => {
                let resolved = self.resolve(topic);
                if !intra.declares(&self.identity.fully_qualified(), &resolved) {
                    return Err(NodeError::Dds(format!(
                        "publisher `{resolved}`: not among the topics this node's plugin \
                         declares, which intra-process delivery relies on"
                    )));
                }
                Outbound::intra_process(dds, qos, intra, &resolved)
            }
        }
    }

    /// A subscription on `topic` (resolved and remapped) whose streams drop the samples that do
    /// not decode, counted by the node's [`InputGuard`]; in a container with intra-process
    /// delivery, of a topic another node of the process publishes, the process's samples only.
    pub fn subscription<M: RosMessage + Send>(
        &mut self,
        topic: &str,
        qos: &QosProfile,
    ) -> Result<Inbound<M>, NodeError> {
        let resolved = self.resolve(topic);
        let node = self.identity.fully_qualified();
        if let Some(intra) = self.intra.as_ref().filter(|i| i.is_local(&resolved)) {
            let depth = match qos.history {
                qos::History::KeepLast { depth } => Some(depth.max(1)),
                qos::History::KeepAll => None,
            };
            return Ok(
                Inbound::local(intra.subscribe::<M>(&resolved, depth)?, resolved)
                    .gated(intra.clone(), &node),
            );
        }
        let t = self.topic::<M>(topic, qos)?;
        let sub = self
            .node
            .create_subscription(&t, Some(qos.clone()))
            .map_err(|e| NodeError::Dds(format!("subscription `{topic}`: {e:?}")))?;
        let inbound = Inbound::new(sub, resolved, self.input.clone());
        Ok(match &self.intra {
            Some(intra) => inbound.gated(intra.clone(), &node),
            None => inbound,
        })
    }

    /// Logs to `/rosout` (logger `ns.name`, with the caller's file and line) and to stderr.
    #[track_caller]
    pub fn log(&self, level: LogLevel, message: &str) {
        let caller = std::panic::Location::caller();
        self.logger
            .log(level, message, caller.file(), caller.line());
    }

    /// Logs at INFO.
    #[track_caller]
    pub fn info(&self, message: &str) {
        self.log(LogLevel::Info, message);
    }

    /// Logs at WARN.
    #[track_caller]
    pub fn warn(&self, message: &str) {
        self.log(LogLevel::Warn, message);
    }

    /// Logs at ERROR.
    #[track_caller]
    pub fn error(&self, message: &str) {
        self.log(LogLevel::Error, message);
    }
}
