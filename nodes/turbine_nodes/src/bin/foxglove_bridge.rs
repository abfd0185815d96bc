//! `foxglove_bridge`: the node as a process of its own. Its body is [`turbine_nodes::nodes::foxglove_bridge`],
//! which `turbine_container` also composes with other nodes in one process.

fn main() -> std::process::ExitCode {
    turbine_nodes::run_node("foxglove_bridge")
}
