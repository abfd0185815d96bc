//! Client side of the ROS graph, for the command-line tools: the parameter services of a running
//! node (what `ros2 param list` / `ros2 param get` call).

use std::time::Duration;

use ros2_client::dds::{Context, ContextOptions, Node};
use ros2_client::parameters::ParameterValue;
use ros2_client::rcl_interfaces::{
    GetParametersRequest, GetParametersResponse, ListParametersRequest, ListParametersResponse,
};
use ros2_client::{Name, NodeName, NodeOptions, QosProfile, ServiceMapping, ServiceTypeName};

use crate::node::{NodeError, domain_id_from_env};

/// A short-lived tool node on `ROS_DOMAIN_ID`.
pub struct ToolNode {
    node: Node,
    _context: Context,
}

fn dds<E: std::fmt::Debug>(what: &str) -> impl FnOnce(E) -> NodeError + '_ {
    move |e| NodeError::Dds(format!("{what}: {e:?}"))
}

impl ToolNode {
    /// Starts a node named `name` (in `/`), its spinner on the current tokio runtime.
    pub fn start(name: &str) -> Result<Self, NodeError> {
        let context = Context::with_options(ContextOptions::new().domain_id(domain_id_from_env()?))
            .map_err(dds("context"))?;
        let node_name = NodeName::new("/", &format!("{name}_{}", std::process::id()))
            .map_err(dds("node name"))?;
        let mut node = context
            .new_node(
                node_name,
                NodeOptions::new()
                    .enable_rosout(false)
                    .start_parameter_services(false),
            )
            .map_err(dds("node"))?;
        let spinner = node.spinner().map_err(dds("spinner"))?;
        tokio::spawn(async move {
            let _ = spinner.spin().await;
        });
        Ok(ToolNode {
            node,
            _context: context,
        })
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
            client.wait_for_service(&self.node).await;
            client.async_call_service(request).await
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
}
