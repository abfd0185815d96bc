//! `wind_replay`: the node as a process of its own. Its body is [`turbine_nodes::nodes::wind_replay`],
//! which `turbine_container` also composes with other nodes in one process.

fn main() -> std::process::ExitCode {
    turbine_nodes::run_node("wind_replay")
}
