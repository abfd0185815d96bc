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

    /// The names of the parameters declared by node `target` (fully qualified, e.g.
    /// `/turbine/generator_plant`), within `timeout`.
    pub async fn list_parameters(
        &mut self,
        target: &str,
        timeout: Duration,
    ) -> Result<Vec<String>, NodeError> {
        let name = Name::new(target, "list_parameters").map_err(dds("service name"))?;
        let client = self
            .node
            .create_client::<ListParametersRequest, ListParametersResponse>(
                ServiceMapping::Enhanced,
                &name,
                &ServiceTypeName::new("rcl_interfaces", "ListParameters"),
                Self::qos(),
                Self::qos(),
            )
            .map_err(dds("client"))?;
        let call = async {
            client.wait_for_service(&self.node).await;
            client
                .async_call_service(ListParametersRequest {
                    prefixes: vec![],
                    depth: 0,
                })
                .await
        };
        let response = tokio::time::timeout(timeout, call)
            .await
            .map_err(|_| {
                NodeError::Dds(format!(
                    "{target}: no answer from list_parameters in {timeout:?}"
                ))
            })?
            .map_err(dds("list_parameters"))?;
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
        let name = Name::new(target, "get_parameters").map_err(dds("service name"))?;
        let client = self
            .node
            .create_client::<GetParametersRequest, GetParametersResponse>(
                ServiceMapping::Enhanced,
                &name,
                &ServiceTypeName::new("rcl_interfaces", "GetParameters"),
                Self::qos(),
                Self::qos(),
            )
            .map_err(dds("client"))?;
        let call = async {
            client.wait_for_service(&self.node).await;
            client
                .async_call_service(GetParametersRequest {
                    names: names.to_vec(),
                })
                .await
        };
        let response = tokio::time::timeout(timeout, call)
            .await
            .map_err(|_| {
                NodeError::Dds(format!(
                    "{target}: no answer from get_parameters in {timeout:?}"
                ))
            })?
            .map_err(dds("get_parameters"))?;
        Ok(response
            .values
            .into_iter()
            .map(ParameterValue::from)
            .collect())
    }
}
