//! The registry of composable nodes: every node of this package under its plugin name
//! (`turbine_nodes::GeneratorPlant`, as `rclcpp_components` names a component class), with the
//! executable that runs it alone. The container (`turbine_container --load PLUGIN`), the
//! launcher (`turbine launch` checks a `composable_node`'s `plugin` before starting anything)
//! and the documentation (a test compares `launch_configs/README.md` with it) use this one list.

use futures::future::LocalBoxFuture;
use turbine_ros::args::RosArgs;
use turbine_ros::node::NodeHost;

use crate::nodes;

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
    /// The body.
    pub run: NodeBody,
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
        run: body!(wind_replay),
    },
    Plugin {
        name: "turbine_nodes::RegimeController",
        executable: "regime_controller",
        description: "the MPPT / regime controller of one turbine",
        handles_signals: false,
        run: body!(regime_controller),
    },
    Plugin {
        name: "turbine_nodes::GeneratorPlant",
        executable: "generator_plant",
        description: "the drive train with the torque deviation factor gamma",
        handles_signals: false,
        run: body!(generator_plant),
    },
    Plugin {
        name: "turbine_nodes::TorqueMonitor",
        executable: "torque_monitor",
        description: "estimates gamma from speed, torque reference and metered power; alarms on /diagnostics",
        handles_signals: false,
        run: body!(torque_monitor),
    },
    Plugin {
        name: "turbine_nodes::EnergyAccountant",
        executable: "energy_accountant",
        description: "books every turbine's energy, drives the flow control, writes the report",
        handles_signals: false,
        run: body!(energy_accountant),
    },
    Plugin {
        name: "turbine_nodes::BagRecorder",
        executable: "bag_recorder",
        description: "records the study into a rosbag2 bag (MCAP), losing nothing",
        handles_signals: true,
        run: body!(bag_recorder),
    },
    Plugin {
        name: "turbine_nodes::FoxgloveBridge",
        executable: "foxglove_bridge",
        description: "serves the study's topics to Foxglove over WebSocket",
        handles_signals: false,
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
}
