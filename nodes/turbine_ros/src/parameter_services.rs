//! A node's six `rcl_interfaces` parameter services (what `ros2 param list/get/describe/set`
//! call), served by the node itself instead of ros2-client's spinner: the spinner also
//! subscribes `/clock` as `builtin_interfaces/msg/Time` (ros2-client 0.12.1, `node.rs:169`),
//! which puts a second type on `/clock` beside `rosgraph_msgs/msg/Clock`, and ROS tools refuse
//! or warn on a topic with two types.
//!
//! [`ParameterTable`] answers the requests (pure, unit-tested); [`serve`] wires it to the
//! services. Parameters are read once at start-up and validated as a whole there, so a set
//! request succeeds only when it sets the value the node already has; otherwise it is answered
//! as rclcpp answers one for a read-only parameter: unsuccessful, with the reason.

use futures::StreamExt;
use ros2_client::dds::{Node, Server, ServiceMapping};
use ros2_client::parameters::{ParameterValue, raw};
use ros2_client::qos::History;
use ros2_client::rcl_interfaces::{
    DescribeParametersRequest, DescribeParametersResponse, GetParameterTypesRequest,
    GetParameterTypesResponse, GetParametersRequest, GetParametersResponse, ListParametersRequest,
    ListParametersResponse, ListParametersResult, SetParametersAtomicallyResponse,
    SetParametersRequest, SetParametersResponse,
};
use ros2_client::{Name, QosProfile, ServiceTypeName};

use crate::error::NodeError;

/// rcl's separator of parameter name parts (`a.b.c`).
const SEPARATOR: char = '.';

/// One declared parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct DeclaredParameter {
    /// Its name.
    pub name: String,
    /// Its value, fixed at start-up.
    pub value: ParameterValue,
    /// What it means (the parameter struct's doc comment), shown by `ros2 param describe`.
    pub description: String,
}

/// A node's parameters, as its services show them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ParameterTable {
    parameters: Vec<DeclaredParameter>,
}

impl ParameterTable {
    /// The table of `parameters` (names unique; a later duplicate is ignored).
    pub fn new(parameters: Vec<DeclaredParameter>) -> Self {
        let mut unique: Vec<DeclaredParameter> = Vec::with_capacity(parameters.len());
        for p in parameters {
            if !unique.iter().any(|u| u.name == p.name) {
                unique.push(p);
            }
        }
        ParameterTable { parameters: unique }
    }

    fn find(&self, name: &str) -> Option<&DeclaredParameter> {
        self.parameters.iter().find(|p| p.name == name)
    }

    /// `get_parameters`: each value, `NOT_SET` for a name the node does not declare.
    pub fn get(&self, request: &GetParametersRequest) -> GetParametersResponse {
        GetParametersResponse {
            values: request
                .names
                .iter()
                .map(|n| {
                    raw::ParameterValue::from(
                        self.find(n)
                            .map_or(ParameterValue::NotSet, |p| p.value.clone()),
                    )
                })
                .collect(),
        }
    }

    /// `get_parameter_types`: each type code, `NOT_SET` (0) for an undeclared name.
    pub fn types(&self, request: &GetParameterTypesRequest) -> GetParameterTypesResponse {
        GetParameterTypesResponse {
            values: request
                .names
                .iter()
                .map(|n| {
                    self.find(n).map_or(raw::ParameterType::NOT_SET, |p| {
                        ParameterValue::to_parameter_type_raw(&p.value)
                    })
                })
                .collect(),
        }
    }

    /// `list_parameters`, as rclcpp lists them: every name when no prefix is given, else the
    /// names equal to a prefix or below it (`prefix.`); with `depth` > 0 only names with fewer
    /// than `depth` separators (below the prefix). `prefixes` of the answer: the distinct
    /// parents (`a.b` of `a.b.c`) of the names listed.
    pub fn list(&self, request: &ListParametersRequest) -> ListParametersResponse {
        let depth = request.depth;
        let shallow = |part: &str| depth == 0 || (part.matches(SEPARATOR).count() as u64) < depth;
        let mut result = ListParametersResult {
            names: Vec::new(),
            prefixes: Vec::new(),
        };
        for p in &self.parameters {
            let name = p.name.as_str();
            let all = request.prefixes.is_empty() && shallow(name);
            let below = request.prefixes.iter().any(|prefix| {
                name == prefix
                    || name
                        .strip_prefix(prefix.as_str())
                        .is_some_and(|rest| rest.starts_with(SEPARATOR) && shallow(rest))
            });
            if all || below {
                result.names.push(name.to_string());
                if let Some((parent, _)) = name.rsplit_once(SEPARATOR)
                    && !result.prefixes.iter().any(|x| x == parent)
                {
                    result.prefixes.push(parent.to_string());
                }
            }
        }
        ListParametersResponse { result }
    }

    /// `describe_parameters`: type, description, read-only (every parameter is: they are read
    /// at start-up); an undeclared name gets type `NOT_SET` and says so.
    pub fn describe(&self, request: &DescribeParametersRequest) -> DescribeParametersResponse {
        DescribeParametersResponse {
            values: request
                .names
                .iter()
                .map(|n| match self.find(n) {
                    Some(p) => raw::ParameterDescriptor {
                        name: p.name.clone(),
                        r#type: ParameterValue::to_parameter_type_raw(&p.value),
                        description: p.description.clone(),
                        additional_constraints:
                            "read at start-up: set it with --ros-args -p or a parameters file"
                                .to_string(),
                        read_only: true,
                        dynamic_typing: false,
                        floating_point_range: Vec::new(),
                        integer_range: Vec::new(),
                    },
                    None => raw::ParameterDescriptor {
                        name: n.clone(),
                        r#type: raw::ParameterType::NOT_SET,
                        description: "parameter not declared by this node".to_string(),
                        additional_constraints: String::new(),
                        read_only: true,
                        dynamic_typing: false,
                        floating_point_range: Vec::new(),
                        integer_range: Vec::new(),
                    },
                })
                .collect(),
        }
    }

    /// Whether `parameter` may be set: only to the value it has.
    pub fn set_one(&self, parameter: &raw::Parameter) -> raw::SetParametersResult {
        let value = ParameterValue::from(parameter.value.clone());
        let name = &parameter.name;
        let refused = |reason: String| raw::SetParametersResult {
            successful: false,
            reason,
        };
        match self.find(name) {
            None => refused(format!("parameter `{name}` is not declared by this node")),
            Some(p) if p.value == value => raw::SetParametersResult {
                successful: true,
                reason: String::new(),
            },
            Some(_) => refused(format!(
                "parameter `{name}` is read at start-up; restart the node with \
                 `--ros-args -p {name}:=VALUE` to change it"
            )),
        }
    }

    /// `set_parameters`: a result per parameter.
    pub fn set(&self, request: &SetParametersRequest) -> SetParametersResponse {
        SetParametersResponse {
            results: request.parameter.iter().map(|p| self.set_one(p)).collect(),
        }
    }

    /// `set_parameters_atomically`: all or none; the first refusal's reason.
    pub fn set_atomically(&self, request: &SetParametersRequest) -> raw::SetParametersResult {
        request
            .parameter
            .iter()
            .map(|p| self.set_one(p))
            .find(|r| !r.successful)
            .unwrap_or(raw::SetParametersResult {
                successful: true,
                reason: String::new(),
            })
    }
}

/// Creates the parameter services of `node` (`<node>/get_parameters`, …, the QoS ros2-client
/// gives them) and answers them from `table` on a task of the current tokio runtime, for the
/// life of the process.
pub fn serve(node: &mut Node, table: ParameterTable) -> Result<(), NodeError> {
    let fqn = node.fully_qualified_name();
    let qos = QosProfile::publisher_default().history(History::KeepLast { depth: 1 });
    // Each service `<node>/<service>` of type `rcl_interfaces/srv/<type_name>`, as rcl names them.
    macro_rules! server {
        ($service:literal, $type_name:literal) => {{
            let service = $service;
            let name = Name::new(&fqn, service)
                .map_err(|e| NodeError::Dds(format!("service {fqn}/{service}: {e:?}")))?;
            node.create_server(
                ServiceMapping::Enhanced,
                &name,
                &ServiceTypeName::new("rcl_interfaces", $type_name),
                qos.clone(),
                qos.clone(),
            )
            .map_err(|e| NodeError::Dds(format!("service {fqn}/{service}: {e:?}")))?
        }};
    }
    let get: Server<GetParametersRequest, GetParametersResponse> =
        server!("get_parameters", "GetParameters");
    let types: Server<GetParameterTypesRequest, GetParameterTypesResponse> =
        server!("get_parameter_types", "GetParameterTypes");
    let set: Server<SetParametersRequest, SetParametersResponse> =
        server!("set_parameters", "SetParameters");
    let atomic: Server<SetParametersRequest, SetParametersAtomicallyResponse> =
        server!("set_parameters_atomically", "SetParametersAtomically");
    let list: Server<ListParametersRequest, ListParametersResponse> =
        server!("list_parameters", "ListParameters");
    let describe: Server<DescribeParametersRequest, DescribeParametersResponse> =
        server!("describe_parameters", "DescribeParameters");
    tokio::spawn(async move {
        let mut get_rq = std::pin::pin!(get.receive_request_stream());
        let mut types_rq = std::pin::pin!(types.receive_request_stream());
        let mut set_rq = std::pin::pin!(set.receive_request_stream());
        let mut atomic_rq = std::pin::pin!(atomic.receive_request_stream());
        let mut list_rq = std::pin::pin!(list.receive_request_stream());
        let mut describe_rq = std::pin::pin!(describe.receive_request_stream());
        macro_rules! answer {
            ($server:ident, $request:expr, $respond:expr) => {
                match $request {
                    Ok((id, request)) => {
                        let response = $respond(&request);
                        if let Err(e) = $server.async_send_response(id, response).await {
                            log::warn!("{fqn}: answering {}: {e:?}", stringify!($server));
                        }
                    }
                    Err(e) => log::warn!("{fqn}: a {} request: {e:?}", stringify!($server)),
                }
            };
        }
        loop {
            tokio::select! {
                Some(r) = get_rq.next() => answer!(get, r, |q| table.get(q)),
                Some(r) = types_rq.next() => answer!(types, r, |q| table.types(q)),
                Some(r) = set_rq.next() => answer!(set, r, |q| table.set(q)),
                Some(r) = atomic_rq.next() => answer!(atomic, r, |q| SetParametersAtomicallyResponse {
                    result: table.set_atomically(q),
                }),
                Some(r) = list_rq.next() => answer!(list, r, |q| table.list(q)),
                Some(r) = describe_rq.next() => answer!(describe, r, |q| table.describe(q)),
                else => break,
            }
        }
    });
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> ParameterTable {
        let p = |name: &str, value: ParameterValue| DeclaredParameter {
            name: name.to_string(),
            value,
            description: format!("the {name}"),
        };
        ParameterTable::new(vec![
            p("gamma", ParameterValue::Double(0.9)),
            p("method", ParameterValue::String("dynamic".into())),
            p("use_sim_time", ParameterValue::Boolean(false)),
            p("qos.depth", ParameterValue::Integer(5)),
            p("qos.wind.reliable", ParameterValue::Boolean(true)),
            p("gamma", ParameterValue::Double(0.1)),
        ])
    }

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    fn list(prefixes: &[&str], depth: u64) -> ListParametersResult {
        table()
            .list(&ListParametersRequest {
                prefixes: names(prefixes),
                depth,
            })
            .result
    }

    #[test]
    fn get_and_types_answer_each_name_in_order() {
        let t = table();
        let values = t
            .get(&GetParametersRequest {
                names: names(&["method", "nope", "gamma"]),
            })
            .values;
        let values: Vec<ParameterValue> = values.into_iter().map(ParameterValue::from).collect();
        assert_eq!(
            values,
            vec![
                ParameterValue::String("dynamic".into()),
                ParameterValue::NotSet,
                // The first declaration wins.
                ParameterValue::Double(0.9),
            ]
        );
        let types = t
            .types(&GetParameterTypesRequest {
                names: names(&["gamma", "use_sim_time", "nope", "qos.depth"]),
            })
            .values;
        assert_eq!(
            types,
            vec![
                raw::ParameterType::DOUBLE,
                raw::ParameterType::BOOL,
                raw::ParameterType::NOT_SET,
                raw::ParameterType::INTEGER
            ]
        );
    }

    #[test]
    fn lists_as_rclcpp_does() {
        let all = list(&[], 0);
        assert_eq!(
            all.names,
            names(&[
                "gamma",
                "method",
                "use_sim_time",
                "qos.depth",
                "qos.wind.reliable"
            ])
        );
        assert_eq!(all.prefixes, names(&["qos", "qos.wind"]));
        // Depth 1: names without a separator.
        assert_eq!(
            list(&[], 1).names,
            names(&["gamma", "method", "use_sim_time"])
        );
        assert_eq!(list(&[], 2).names.len(), 4);
        // Below a prefix; `qo` is not a parent of `qos.depth`.
        assert_eq!(
            list(&["qos"], 0).names,
            names(&["qos.depth", "qos.wind.reliable"])
        );
        // rclcpp counts the separator after the prefix too: depth 2 is one level below it.
        assert!(list(&["qos"], 1).names.is_empty());
        assert_eq!(list(&["qos"], 2).names, names(&["qos.depth"]));
        assert!(list(&["qo"], 0).names.is_empty());
        assert_eq!(list(&["gamma"], 0).names, names(&["gamma"]));
    }

    #[test]
    fn describes_with_the_description_and_read_only() {
        let d = table()
            .describe(&DescribeParametersRequest {
                names: names(&["gamma", "nope"]),
            })
            .values;
        assert_eq!(d.len(), 2);
        assert_eq!(d[0].name, "gamma");
        assert_eq!(d[0].r#type, raw::ParameterType::DOUBLE);
        assert_eq!(d[0].description, "the gamma");
        assert!(d[0].read_only);
        assert_eq!(d[1].r#type, raw::ParameterType::NOT_SET);
        assert!(
            d[1].description.contains("not declared"),
            "{}",
            d[1].description
        );
    }

    #[test]
    fn sets_only_the_value_it_has() {
        let t = table();
        let set = |name: &str, value: ParameterValue| raw::Parameter {
            name: name.to_string(),
            value: value.into(),
        };
        let same = set("gamma", ParameterValue::Double(0.9));
        let other = set("gamma", ParameterValue::Double(0.8));
        let wrong_type = set("gamma", ParameterValue::String("0.9".into()));
        let unknown = set("gama", ParameterValue::Double(0.9));
        let results = t
            .set(&SetParametersRequest {
                parameter: vec![same.clone(), other.clone(), wrong_type, unknown.clone()],
            })
            .results;
        assert!(results[0].successful && results[0].reason.is_empty());
        assert!(!results[1].successful);
        assert!(
            results[1].reason.contains("read at start-up")
                && results[1].reason.contains("-p gamma:=VALUE"),
            "{}",
            results[1].reason
        );
        assert!(!results[2].successful);
        assert!(!results[3].successful && results[3].reason.contains("`gama` is not declared"));
        // Atomically: all or none, the first refusal named.
        let ok = t.set_atomically(&SetParametersRequest {
            parameter: vec![same.clone()],
        });
        assert!(ok.successful);
        let refused = t.set_atomically(&SetParametersRequest {
            parameter: vec![same, unknown, other],
        });
        assert!(!refused.successful && refused.reason.contains("`gama`"));
    }
}
