//! `torque_monitor`: the node as a process of its own. Its body is [`turbine_nodes::nodes::torque_monitor`],
//! which `turbine_container` also composes with other nodes in one process.

fn main() -> std::process::ExitCode {
    turbine_nodes::run_node("torque_monitor")
}
