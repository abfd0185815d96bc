//! The registry of composable nodes: every node of this package under its plugin name
//! (`turbine_nodes::GeneratorPlant`, as `rclcpp_components` names a component class), with the
//! executable that runs it alone. The container (`turbine_container --load PLUGIN`), the
//! launcher (`turbine launch` checks a `composable_node`'s `plugin` before starting anything)
//! and the documentation (a test compares `launch_configs/README.md` with it) use this one list.

use futures::future::LocalBoxFuture;
use turbine_ros::args::RosArgs;
use turbine_ros::node::NodeHost;
use turbine_ros::security::Grant;

use crate::nodes;
use crate::topics::*;

/// A node's body: started on the host with its arguments, run to the end.
pub type NodeBody = for<'a> fn(RosArgs, &'a NodeHost) -> LocalBoxFuture<'a, anyhow::Result<()>>;

/// A composable node.
pub struct Plugin {
    /// Plugin name, `turbine_nodes::CamelCase`.
    pub name: &'static str,
    /// The executable that runs the node alone; also its default node name.
    pub executable: &'static str,
    /// What the node does (one line).
    pub description: &'static str,
    /// The node handles Ctrl-C / SIGTERM itself (through [`NodeHost::interruption`]) instead
    /// of being stopped by them.
    pub handles_signals: bool,
    /// The topics it publishes (names as the node uses them, before its namespace and remaps).
    pub publishes: &'static [&'static str],
    /// Those of its `publishes` that it publishes in the namespaces its parameters name (the
    /// accountant's `energy` of each turbine), not its own: intra-process delivery takes them
    /// in any namespace.
    pub publishes_elsewhere: &'static [&'static str],
    /// The topics it subscribes.
    pub subscribes: &'static [&'static str],
    /// The body.
    pub run: NodeBody,
}

impl Plugin {
    /// What its DDS Security permissions allow: exactly its topics (in any namespace) and what
    /// every ROS node does besides (see [`Grant::node`]).
    pub fn grant(&self) -> Grant {
        Grant::node(self.publishes, self.subscribes)
    }
}

macro_rules! body {
    ($module:ident) => {{
        fn run(args: RosArgs, host: &NodeHost) -> LocalBoxFuture<'_, anyhow::Result<()>> {
            Box::pin(nodes::$module::run(args, host))
        }
        run
    }};
}

/// Every composable node of the package.
pub const PLUGINS: &[Plugin] = &[
    Plugin {
        name: "turbine_nodes::WindReplay",
        executable: "wind_replay",
        description: "replays the wind series and /clock, flow-controlled by the accountant",
        handles_signals: false,
        publishes: &[WIND, CLOCK],
        publishes_elsewhere: &[],
        subscribes: &[STUDY_PROGRESS, RECORD_ACK],
        run: body!(wind_replay),
    },
    Plugin {
        name: "turbine_nodes::RegimeController",
        executable: "regime_controller",
        description: "the MPPT / regime controller of one turbine",
        handles_signals: false,
        publishes: &[TORQUE_COMMAND],
        publishes_elsewhere: &[],
        subscribes: &[
            WIND,
            GENERATOR_STATE,
            STUDY_PROGRESS,
            GAMMA_ESTIMATE,
            MONITOR_SAMPLE,
            RECORD_ACK,
        ],
        run: body!(regime_controller),
    },
    Plugin {
        name: "turbine_nodes::GeneratorPlant",
        executable: "generator_plant",
        description: "the drive train with the torque deviation factor gamma",
        handles_signals: false,
        publishes: &[GENERATOR_STATE, SAMPLE_ENERGY],
        publishes_elsewhere: &[],
        subscribes: &[WIND, TORQUE_COMMAND, STUDY_PROGRESS, RECORD_ACK],
        run: body!(generator_plant),
    },
    Plugin {
        name: "turbine_nodes::TorqueMonitor",
        executable: "torque_monitor",
        description: "estimates gamma from speed, torque reference and metered power; alarms on /diagnostics",
        handles_signals: false,
        publishes: &[GAMMA_ESTIMATE, MONITOR_SAMPLE, DIAGNOSTICS],
        publishes_elsewhere: &[],
        subscribes: &[
            GENERATOR_STATE,
            TORQUE_COMMAND,
            SAMPLE_ENERGY,
            STUDY_PROGRESS,
            RECORD_ACK,
        ],
        run: body!(torque_monitor),
    },
    Plugin {
        name: "turbine_nodes::EnergyAccountant",
        executable: "energy_accountant",
        description: "books every turbine's energy, drives the flow control, writes the report",
        handles_signals: false,
        publishes: &[ENERGY, STUDY_PROGRESS],
        publishes_elsewhere: &[ENERGY],
        subscribes: &[SAMPLE_ENERGY, MONITOR_SAMPLE, UNDECODABLE, RECORD_ACK],
        run: body!(energy_accountant),
    },
    Plugin {
        name: "turbine_nodes::BagRecorder",
        executable: "bag_recorder",
        description: "records the study into a rosbag2 bag (MCAP), losing nothing",
        handles_signals: true,
        publishes: &[RECORD_ACK],
        publishes_elsewhere: &[RECORD_ACK],
        subscribes: &["*"],
        run: body!(bag_recorder),
    },
    Plugin {
        name: "turbine_nodes::FoxgloveBridge",
        executable: "foxglove_bridge",
        description: "serves the study's topics to Foxglove over WebSocket",
        handles_signals: false,
        publishes: &[],
        publishes_elsewhere: &[],
        subscribes: &[
            WIND,
            CLOCK,
            GENERATOR_STATE,
            TORQUE_COMMAND,
            SAMPLE_ENERGY,
            ENERGY,
            STUDY_PROGRESS,
        ],
        run: body!(foxglove_bridge),
    },
];

/// The plugin of that name.
pub fn find(name: &str) -> Option<&'static Plugin> {
    PLUGINS.iter().find(|p| p.name == name)
}

/// The plugin an executable runs.
pub fn by_executable(executable: &str) -> Option<&'static Plugin> {
    PLUGINS.iter().find(|p| p.executable == executable)
}

/// The plugin names, comma-separated (for messages).
pub fn names() -> String {
    PLUGINS
        .iter()
        .map(|p| p.name)
        .collect::<Vec<_>>()
        .join(", ")
}

/// The permissions of enclave `enclave` (`/turbine_0/generator_plant`): those of the plugins
/// whose executables `nodes` names (a container's nodes share its participant), else of the
/// node its last name is, else a tool's ([`Grant::tool`]: reads everything, writes none of a
/// study's topics). Also returns the executables granted (none: a tool).
pub fn grant_for(enclave: &str, nodes: &[String]) -> Result<(Grant, Vec<&'static str>), String> {
    let plugins: Vec<&'static Plugin> = if nodes.is_empty() {
        enclave
            .rsplit('/')
            .next()
            .and_then(by_executable)
            .into_iter()
            .collect()
    } else {
        nodes
            .iter()
            .map(|n| {
                by_executable(n).ok_or_else(|| {
                    let known: Vec<&str> = PLUGINS.iter().map(|p| p.executable).collect();
                    format!("unknown node `{n}` (known: {})", known.join(", "))
                })
            })
            .collect::<Result<_, _>>()?
    };
    let grant = match plugins.split_first() {
        None => Grant::tool(),
        Some((first, rest)) => rest.iter().fold(first.grant(), |g, p| g.union(&p.grant())),
    };
    Ok((grant, plugins.iter().map(|p| p.executable).collect()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_documented() {
        let readme = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../launch_configs/README.md"
        ))
        .unwrap();
        for (i, p) in PLUGINS.iter().enumerate() {
            assert!(p.name.starts_with("turbine_nodes::"), "{}", p.name);
            assert!(
                PLUGINS[..i]
                    .iter()
                    .all(|q| q.name != p.name && q.executable != p.executable),
                "{} twice",
                p.name
            );
            assert!(
                readme.contains(&format!("`{}`", p.name)),
                "launch_configs/README.md does not list {}",
                p.name
            );
            let bin = format!("{}/src/bin/{}.rs", env!("CARGO_MANIFEST_DIR"), p.executable);
            assert!(std::path::Path::new(&bin).is_file(), "{bin}");
        }
        assert_eq!(
            find("turbine_nodes::GeneratorPlant").unwrap().executable,
            "generator_plant"
        );
        assert!(find("GeneratorPlant").is_none());
        assert_eq!(
            by_executable("bag_recorder").unwrap().name,
            "turbine_nodes::BagRecorder"
        );
    }

    /// The topics a node's body names (`topics::WIND`) are the ones its grant lists, so that
    /// a secured node is never refused a topic it uses, nor granted one it does not.
    #[test]
    fn every_topic_a_node_uses_is_in_its_grant_and_no_other() {
        let constants: &[(&str, &str)] = &[
            ("WIND", WIND),
            ("GENERATOR_STATE", GENERATOR_STATE),
            ("TORQUE_COMMAND", TORQUE_COMMAND),
            ("SAMPLE_ENERGY", SAMPLE_ENERGY),
            ("ENERGY", ENERGY),
            ("STUDY_PROGRESS", STUDY_PROGRESS),
            ("CLOCK", CLOCK),
            ("RECORD_ACK", RECORD_ACK),
            ("GAMMA_ESTIMATE", GAMMA_ESTIMATE),
            ("MONITOR_SAMPLE", MONITOR_SAMPLE),
            ("DIAGNOSTICS", DIAGNOSTICS),
        ];
        for p in PLUGINS.iter().filter(|p| p.executable != "bag_recorder") {
            let file = format!(
                "{}/src/nodes/{}.rs",
                env!("CARGO_MANIFEST_DIR"),
                p.executable
            );
            let body = std::fs::read_to_string(&file).unwrap();
            let mut used: Vec<&str> = constants
                .iter()
                .filter(|(c, _)| {
                    body.contains(&format!("topics::{c})"))
                        || body.contains(&format!("topics::{c},"))
                })
                .map(|(_, v)| *v)
                .collect();
            // `recorder_acks` (lib.rs) subscribes record_ack; the UNDECODABLE_TOPIC reader.
            if body.contains("recorder_acks(") {
                used.push(RECORD_ACK);
            }
            if body.contains("UNDECODABLE_TOPIC") {
                used.push(UNDECODABLE);
            }
            let mut listed: Vec<&str> = p.publishes.iter().chain(p.subscribes).copied().collect();
            used.sort_unstable();
            used.dedup();
            listed.sort_unstable();
            listed.dedup();
            assert_eq!(used, listed, "{file}");
        }
    }

    #[test]
    fn an_enclave_is_granted_its_nodes() {
        let (plant, nodes) = grant_for("/turbine_0/generator_plant", &[]).unwrap();
        assert_eq!(nodes, ["generator_plant"]);
        assert!(plant.subscribe.contains(&"rt/*/torque_command".to_string()));
        assert!(!plant.publish.iter().any(|t| t.contains("torque_command")));
        let (controller, _) = grant_for("/turbine_0/regime_controller", &[]).unwrap();
        assert!(
            controller
                .publish
                .contains(&"rt/*/torque_command".to_string())
        );
        let (container, nodes) = grant_for(
            "/turbine_container",
            &["generator_plant".into(), "regime_controller".into()],
        )
        .unwrap();
        assert_eq!(nodes, ["generator_plant", "regime_controller"]);
        assert!(
            container
                .publish
                .contains(&"rt/*/torque_command".to_string())
        );
        let (tool, nodes) = grant_for("/echo", &[]).unwrap();
        assert!(nodes.is_empty());
        assert_eq!(tool, Grant::tool());
        let e = grant_for("/c", &["plant".into()]).unwrap_err();
        assert!(
            e.contains("unknown node `plant`") && e.contains("generator_plant"),
            "{e}"
        );
    }
}
