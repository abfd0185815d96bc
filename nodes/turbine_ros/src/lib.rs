//! ROS 2 conventions that ros2-client does not provide, implemented once for all nodes:
//!
//! - [`args`]: `--ros-args` (`-r`, `-p`, `--params-file`, `__node`, `__ns`, log flags);
//! - [`discovery`]: `ROS_AUTOMATIC_DISCOVERY_RANGE`, `ROS_STATIC_PEERS`, `ROS_LOCALHOST_ONLY`;
//! - [`inbound`]: subscriptions that drop (and count) samples that do not decode;
//! - [`intra_process`]: delivery between the composed nodes of one container without DDS;
//! - [`merge`]: many subscriptions read as one stream, in turn;
//! - [`names`]: name expansion and remapping;
//! - [`launch`]: ROS 2 YAML launch files, read without ROS;
//! - [`node`]: the DDS node (ros2-client) with parameters declared, `ROS_DOMAIN_ID`, `/rosout`,
//!   typed publishers and subscriptions; the parts it is made of and that others use without it:
//!   [`error`] (why a node could not start), [`log`] (its `/rosout` writer and logger) and
//!   [`profiles`] (the QoS profiles of its writers and readers);
//! - [`parameter_services`]: the node's `rcl_interfaces` parameter services (`ros2 param`);
//! - [`graph`]: the ROS graph from DDS discovery (topics, types, offered QoS, nodes of
//!   `ros_discovery_info`) and [`tools`]: the tool node the `turbine` commands use;
//! - [`security`]: DDS Security as SROS2 configures it, and SROS2 keystores.
//!
//! The ROS distribution is chosen at build time: feature `jazzy` (default; Iron and later) or
//! `humble` (Humble and earlier), which sets the Gid size that `ros2 node list` expects in
//! `ros_discovery_info`.

pub mod args;
pub mod discovery;
pub mod error;
pub mod graph;
pub mod inbound;
pub mod intra_process;
pub mod launch;
pub mod log;
pub mod merge;
pub mod names;
pub mod node;
pub mod parameter_services;
pub mod profiles;
pub mod security;
pub mod tools;

#[cfg(all(feature = "humble", feature = "jazzy"))]
compile_error!(
    "choose one ROS distribution: build with `--no-default-features --features humble` for Humble"
);
