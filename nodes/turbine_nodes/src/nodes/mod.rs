//! The nodes' bodies, one module per node, each `pub async fn run(args, host)`: the same code
//! runs as a process of its own (the binary of the same name, `src/bin/`) and composed with
//! others in one process on one DDS participant (`turbine_container`). The
//! [`crate::plugins::PLUGINS`] registry lists them.

pub mod bag_recorder;
pub mod energy_accountant;
pub mod foxglove_bridge;
pub mod generator_plant;
pub mod regime_controller;
pub mod torque_monitor;
pub mod wind_replay;
