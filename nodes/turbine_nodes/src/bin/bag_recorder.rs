//! `bag_recorder`: the node as a process of its own. Its body is [`turbine_nodes::nodes::bag_recorder`],
//! which `turbine_container` also composes with other nodes in one process.

fn main() -> std::process::ExitCode {
    turbine_nodes::run_node("bag_recorder")
}
