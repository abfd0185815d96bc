//! `turbine_container`: several nodes of this package in one process on one DDS participant, as
//! `rclcpp_components`' `component_container` (see [`turbine_nodes::container`] for the command
//! line).

fn main() -> std::process::ExitCode {
    turbine_nodes::container::main()
}
