//! Client side of the ROS graph, for the command-line tools: the parameter services of a running
//! node (what `ros2 param list` / `ros2 param get` call), the discovered topics and nodes (what
//! `ros2 topic list` / `ros2 node list` read, see [`crate::graph`]) and typed subscriptions to
//! topics found at run time (`ros2 topic echo`).

use std::time::Duration;

use ros2_client::dds::rustdds::{DomainParticipant, RTPSEntity};
use ros2_client::dds::{Context, Node, Subscription};
use ros2_client::parameters::ParameterValue;
use ros2_client::qos;
use ros2_client::rcl_interfaces::{
    DescribeParametersRequest, DescribeParametersResponse, GetParametersRequest,
    GetParametersResponse, ListParametersRequest, ListParametersResponse, SetParametersRequest,
    SetParametersResponse,
};
use ros2_client::{Name, NodeName, NodeOptions, QosProfile, ServiceMapping, ServiceTypeName};

use crate::graph::{self, NodeGraph, Offered, TopicInfo};
use crate::node::NodeError;

/// A short-lived tool node on `ROS_DOMAIN_ID` (one DDS participant). Name it with a leading `_`
/// to keep it out of `ros2 node list` (as the ROS tools' own `_ros2cli_…` nodes).
pub struct ToolNode {
    node: Node,
    context: Context,
}

fn dds<E: std::fmt::Debug>(what: &str) -> impl FnOnce(E) -> NodeError + '_ {
    move |e| NodeError::Dds(format!("{what}: {e:?}"))
}

impl ToolNode {
    /// Starts a node named `name` (in `/`) on the current tokio runtime.
    pub fn start(name: &str) -> Result<Self, NodeError> {
        Self::start_secured(name, &crate::security::SecurityEnv::from_env()?)
    }

    /// [`ToolNode::start`] with the security settings `security` (its enclave: their
    /// `enclave_override`) instead of the environment's.
    pub fn start_secured(
        name: &str,
        security: &crate::security::SecurityEnv,
    ) -> Result<Self, NodeError> {
        let context = crate::node::own_context_secured(security, None)?;
        let node_name = NodeName::new("/", &format!("{name}_{}", std::process::id()))
            .map_err(dds("node name"))?;
        let node = context
            .new_node(
                node_name,
                NodeOptions::new()
                    .enable_rosout(false)
                    .start_parameter_services(false),
            )
            .map_err(dds("node"))?;
        // No spinner: it would subscribe `/clock` as `builtin_interfaces/msg/Time`, a second type
        // on the topic for as long as the tool runs (ros2-client 0.12.1, `node.rs:169`).
        Ok(ToolNode { node, context })
    }

    /// The node's DDS participant (for discovery queries).
    pub fn participant(&self) -> DomainParticipant {
        self.context.domain_participant()
    }

    /// The Gid of this tool's participant.
    pub fn gid(&self) -> ros2_client::Gid {
        ros2_client::Gid::from(self.participant().guid())
    }

    /// Every ROS topic discovered so far, sorted by name; this tool's own endpoints (RustDDS's
    /// discovery database lists the local ones too) are left out.
    pub fn topics(&self) -> Vec<TopicInfo> {
        let own = self.gid();
        let (p, s) = graph::discovered_endpoints(&self.participant());
        let others =
            |v: Vec<graph::Endpoint>| v.into_iter().filter(|e| e.participant != own).collect();
        graph::collect_topics(others(p), others(s))
    }

    /// The other participants that publish `ros_discovery_info`.
    fn graph_participants(&self) -> std::collections::BTreeSet<ros2_client::Gid> {
        let mut set = graph::graph_participants(&self.participant());
        set.remove(&self.gid());
        set
    }

    /// The topics once discovery has settled: polled until nothing changed for `settle` (and
    /// at least `settle` has passed), at most `max`.
    pub async fn settled_topics(&self, settle: Duration, max: Duration) -> Vec<TopicInfo> {
        let start = tokio::time::Instant::now();
        let mut last = self.topics();
        let mut changed = start;
        loop {
            let now = tokio::time::Instant::now();
            if now - changed >= settle || now - start >= max {
                return last;
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
            let t = self.topics();
            if t != last {
                last = t;
                changed = tokio::time::Instant::now();
            }
        }
    }

    /// The QoS `ros2 topic echo` would request for publishers offering `offered`: sensor-data
    /// based, RELIABLE / TRANSIENT_LOCAL as adapted, KEEP_LAST `depth`.
    pub fn subscription_qos(offered: Offered, depth: usize) -> QosProfile {
        let q = QosProfile::publisher_default().history(qos::History::KeepLast { depth });
        let q = if offered.reliable {
            q.reliability_reliable(qos::WhenFull::DEFAULT)
        } else {
            q.reliability_best_effort()
        };
        q.durability(if offered.transient_local {
            qos::Durability::TransientLocal
        } else {
            qos::Durability::Volatile
        })
    }

    /// A subscription to ROS topic `topic` (fully qualified) of type `ros_type`
    /// (`pkg/msg/Type`), decoded as `M`.
    pub fn subscribe<M>(
        &mut self,
        topic: &str,
        ros_type: &str,
        qos: &QosProfile,
    ) -> Result<Subscription<M>, NodeError>
    where
        M: serde::de::DeserializeOwned + 'static,
    {
        let (pkg, name) = match ros_type.split('/').collect::<Vec<_>>()[..] {
            [pkg, "msg", name] | [pkg, name] => (pkg, name),
            _ => {
                return Err(NodeError::Dds(format!(
                    "`{ros_type}` is not a message type name (pkg/msg/Type)"
                )));
            }
        };
        let topic_name = Name::parse(topic).map_err(dds("topic name"))?;
        let t = self
            .node
            .create_topic(
                &topic_name,
                ros2_client::MessageTypeName::new(pkg, name),
                qos,
            )
            .map_err(dds("topic"))?;
        self.node
            .create_subscription(&t, Some(qos.clone()))
            .map_err(dds("subscription"))
    }

    /// Reads `ros_discovery_info` until every ROS participant discovered has sent its nodes
    /// and nothing changed for `settle` (at least `settle` in all), at most `max`: the graph
    /// `ros2 node list` shows. This tool's own node is left out.
    pub async fn node_graph(
        &mut self,
        settle: Duration,
        max: Duration,
    ) -> Result<NodeGraph, NodeError> {
        use futures::StreamExt;
        let sub = graph::discovery_info_subscription(&self.context, &mut self.node)
            .map_err(NodeError::Dds)?;
        let own = self.gid();
        let mut stream = Box::pin(sub.async_stream());
        let mut graph = NodeGraph::default();
        let start = tokio::time::Instant::now();
        let mut changed = start;
        let mut alive = self.graph_participants();
        loop {
            let now = tokio::time::Instant::now();
            let heard = graph.participants();
            let complete = alive.iter().all(|g| heard.contains(g));
            if (complete && now - changed >= settle) || now - start >= max {
                break;
            }
            let tick = tokio::time::sleep(Duration::from_millis(100));
            tokio::select! {
                m = stream.next() => match m {
                    Some(Ok((info, _))) => {
                        if info.gid != own && graph.update(info) {
                            changed = tokio::time::Instant::now();
                        }
                    }
                    Some(Err(e)) => log::warn!("ros_discovery_info: {e:?}"),
                    None => break,
                },
                _ = tick => {}
            }
            let now_alive = self.graph_participants();
            if now_alive != alive {
                alive = now_alive;
                changed = tokio::time::Instant::now();
            }
        }
        graph.retain(&alive);
        Ok(graph)
    }

    fn qos() -> QosProfile {
        QosProfile::publisher_default().history(ros2_client::qos::History::KeepLast { depth: 1 })
    }

    /// Calls service `service` (type `rcl_interfaces/srv/<type_name>`) of node `target`,
    /// waiting for it at most `timeout`.
    async fn call<Req, Resp>(
        &mut self,
        target: &str,
        service: &str,
        type_name: &str,
        request: Req,
        timeout: Duration,
    ) -> Result<Resp, NodeError>
    where
        Req: ros2_client::Message + Clone + 'static,
        Resp: ros2_client::Message + 'static,
    {
        let name = Name::new(target, service).map_err(dds("service name"))?;
        let client = self
            .node
            .create_client::<Req, Resp>(
                ServiceMapping::Enhanced,
                &name,
                &ServiceTypeName::new("rcl_interfaces", type_name),
                Self::qos(),
                Self::qos(),
            )
            .map_err(dds("client"))?;
        let call = async {
            // A request sent before the service's request reader has matched this client's
            // writer is lost (and discovery is not symmetric in time): ask again until an
            // answer comes, soon at first (discovery takes about half a second), then every
            // second.
            let mut patience = Duration::from_millis(250);
            loop {
                match tokio::time::timeout(patience, client.async_call_service(request.clone()))
                    .await
                {
                    Ok(answer) => break answer,
                    Err(_) => patience = (patience * 2).min(Duration::from_secs(1)),
                }
            }
        };
        tokio::time::timeout(timeout, call)
            .await
            .map_err(|_| {
                NodeError::Dds(format!("{target}: no answer from {service} in {timeout:?}"))
            })?
            .map_err(dds(service))
    }

    /// The names of the parameters declared by node `target` (fully qualified, e.g.
    /// `/turbine/generator_plant`), sorted.
    pub async fn list_parameters(
        &mut self,
        target: &str,
        timeout: Duration,
    ) -> Result<Vec<String>, NodeError> {
        let request = ListParametersRequest {
            prefixes: vec![],
            depth: 0,
        };
        let response: ListParametersResponse = self
            .call(
                target,
                "list_parameters",
                "ListParameters",
                request,
                timeout,
            )
            .await?;
        let mut names = response.result.names;
        names.sort();
        Ok(names)
    }

    /// The values of parameters `names` of node `target`.
    pub async fn get_parameters(
        &mut self,
        target: &str,
        names: &[String],
        timeout: Duration,
    ) -> Result<Vec<ParameterValue>, NodeError> {
        let request = GetParametersRequest {
            names: names.to_vec(),
        };
        let response: GetParametersResponse = self
            .call(target, "get_parameters", "GetParameters", request, timeout)
            .await?;
        Ok(response
            .values
            .into_iter()
            .map(ParameterValue::from)
            .collect())
    }

    /// The descriptors of parameters `names` of node `target` (type `NOT_SET` for one it does
    /// not declare).
    pub async fn describe_parameters(
        &mut self,
        target: &str,
        names: &[String],
        timeout: Duration,
    ) -> Result<Vec<ros2_client::parameters::raw::ParameterDescriptor>, NodeError> {
        let request = DescribeParametersRequest {
            names: names.to_vec(),
        };
        let response: DescribeParametersResponse = self
            .call(
                target,
                "describe_parameters",
                "DescribeParameters",
                request,
                timeout,
            )
            .await?;
        Ok(response.values)
    }

    /// Sets parameter `name` of node `target` to `value`: the node's answer (`Err` with its
    /// reason when it refuses).
    pub async fn set_parameter(
        &mut self,
        target: &str,
        name: &str,
        value: ParameterValue,
        timeout: Duration,
    ) -> Result<Result<(), String>, NodeError> {
        let request = SetParametersRequest {
            parameter: vec![ros2_client::parameters::raw::Parameter {
                name: name.to_string(),
                value: value.into(),
            }],
        };
        let response: SetParametersResponse = self
            .call(target, "set_parameters", "SetParameters", request, timeout)
            .await?;
        match response.results.as_slice() {
            [one] if one.successful => Ok(Ok(())),
            [one] => Ok(Err(one.reason.clone())),
            other => Err(NodeError::Dds(format!(
                "{target}: set_parameters answered {} results for one parameter",
                other.len()
            ))),
        }
    }
}
