//! `turbine_container`: several of this package's nodes in one process, on one tokio
//! current-thread runtime and one DDS participant (one ros2-client `Context`), as
//! `rclcpp_components`' `component_container` hosts components. RustDDS finds only about 12
//! participants per host over loopback; composed, the paper study needs 6 instead of 10.
//!
//! Command line: the container's own ROS arguments, then one `--load PLUGIN` block per node with
//! that node's load options (`--extra-arg NAME:=VALUE`, launch_ros' `extra_arguments`) and ROS
//! arguments (each block ends at the next `--load`; a `--` closing a `--ros-args` block is
//! optional):
//!
//! ```text
//! turbine_container [--ros-args -r __node:=NAME -r __ns:=/NS …] \
//!     -- --load turbine_nodes::RegimeController --ros-args -r __node:=regime_controller -r __ns:=/gamma_0_9 --params-file F -r wind:=/wind \
//!     -- --load turbine_nodes::GeneratorPlant --extra-arg use_intra_process_comms:=true --ros-args -r __node:=generator_plant -r __ns:=/gamma_0_9 -p gamma:=0.9
//! turbine_container --list        # the plugins (plugins::PLUGINS)
//! ```
//!
//! - The container is a node itself (default name `turbine_container`, visible to
//!   `ros2 node list`); its arguments apply to it only: like rclcpp's component manager (which
//!   loads components with `use_global_arguments(false)`), a composed node gets exactly the
//!   arguments of its block — own name, namespace, parameters (`-p`, `--params-file`, all
//!   declared, with parameter services), remaps, logger name and `/rosout` writer.
//! - The domain is `ROS_DOMAIN_ID`, as for every node.
//! - Exit: 0 when every node has finished; 1 as soon as one fails, with
//!   `error: /gamma_0_9/generator_plant: …` (the node's fully qualified name; also logged FATAL on
//!   its `/rosout`) — the other nodes are stopped, a bag recorder among them gets up to 2 s to
//!   finish its bag. An unknown plugin, bad ROS arguments of any block or two nodes with the
//!   same name: exit 1 before any node starts, naming the block.
//! - Ctrl-C and SIGTERM stop every node as Ctrl-C stops a node process (error `interrupted`,
//!   exit 1), except the nodes that handle their signals (the bag recorder finishes its bag).
//!   Unlike a lone node process, a container does not die of SIGTERM's default action: it
//!   handles it, for the recorder's sake, and stops like on Ctrl-C.
//! - The load option `use_intra_process_comms:=true` (rclcpp's) hands the samples of the nodes
//!   that set it to each other within the process, off DDS (`turbine_ros::intra_process`: which
//!   topics, and what an outside publisher on them then misses); the container logs the topics.
//!   Without it, RustDDS having no in-process path, the composed nodes hear each other over UDP
//!   multicast, so a host whose only interface is `lo` without MULTICAST needs
//!   `ip link set lo multicast on` (or separate processes).
//! - Not implemented: the `_container/load_node` / `unload_node` / `list_nodes` services by which
//!   `ros2 launch` (launch_ros' `LoadComposableNodes`) and `ros2 component load` load nodes into
//!   a running `component_container`; here the nodes are given on the command line (which
//!   `turbine launch` does for a launch file's `node_container`).

use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context as _, anyhow};
use futures::StreamExt;
use futures::stream::FuturesUnordered;
use turbine_ros::args::RosArgs;
use turbine_ros::intra_process::{self, IntraProcess};
use turbine_ros::names::NodeIdentity;
use turbine_ros::node::{NodeHost, RosNode, own_context};

use crate::plugins::{self, Plugin};

/// How long nodes that handle their own signals (the recorder) get to finish once the container
/// stops (`turbine launch` kills a process 3 s after its SIGINT).
pub const STOP_GRACE: Duration = Duration::from_secs(2);

/// The container's default node name.
pub const DEFAULT_NAME: &str = "turbine_container";

/// One node to compose.
pub struct Composed {
    /// Its plugin.
    pub plugin: &'static Plugin,
    /// Its ROS arguments.
    pub args: RosArgs,
    /// Its fully qualified name (from `__ns` and `__node`, else the plugin's executable name).
    pub label: String,
    /// Its name and namespace.
    pub identity: NodeIdentity,
    /// The load option `use_intra_process_comms` (`--extra-arg use_intra_process_comms:=true`).
    pub intra_process: bool,
}

/// A parsed container command line.
pub struct ContainerArgs {
    /// The container's own ROS arguments.
    pub own: RosArgs,
    /// The nodes, in order.
    pub nodes: Vec<Composed>,
}

/// What the command line asks for.
pub enum Request {
    /// Run these nodes.
    Run(ContainerArgs),
    /// Print this text (usage, plugin list) and exit 0.
    Print(String),
}

/// The usage text, with the plugin registry.
pub fn usage() -> String {
    let mut s = String::from(
        "usage: turbine_container [--ros-args CONTAINER_ROS_ARGS…] -- --load PLUGIN [--extra-arg use_intra_process_comms:=true] [--ros-args NODE_ROS_ARGS…] [-- --load PLUGIN …]\n       turbine_container --list\n\nplugins:\n",
    );
    for p in plugins::PLUGINS {
        s.push_str(&format!(
            "  {:<34} {} (executable {})\n",
            p.name, p.description, p.executable
        ));
    }
    s
}

/// Parses the arguments after the program name.
pub fn parse<I, S>(argv: I) -> Result<Request, String>
where
    I: IntoIterator<Item = S>,
    S: Into<String>,
{
    let mut segments: Vec<Vec<String>> = vec![Vec::new()];
    for a in argv.into_iter().map(Into::into) {
        if a == "--load" {
            segments.push(vec![a]);
        } else if let Some(last) = segments.last_mut() {
            last.push(a);
        }
    }
    let own_argv = segments.remove(0);
    let own = RosArgs::parse(own_argv).map_err(|e| format!("container: {e}"))?;
    match own.app_args.first().map(String::as_str) {
        None => {}
        Some("--list") => {
            return Ok(Request::Print(
                plugins::PLUGINS
                    .iter()
                    .map(|p| format!("{}\n", p.name))
                    .collect(),
            ));
        }
        Some("-h" | "--help") => return Ok(Request::Print(usage())),
        Some(other) => {
            return Err(format!(
                "container: unexpected argument `{other}` (nodes are given as `--load PLUGIN [--ros-args …]`; see --help)"
            ));
        }
    }
    let mut nodes: Vec<Composed> = Vec::new();
    for (i, seg) in segments.into_iter().enumerate() {
        let n = i + 1;
        let Some(name) = seg.get(1) else {
            return Err(format!("node {n}: `--load` needs a plugin name"));
        };
        let plugin = plugins::find(name).ok_or_else(|| {
            format!(
                "node {n}: unknown plugin `{name}` (known: {})",
                plugins::names()
            )
        })?;
        // Load options first (`--extra-arg NAME:=VALUE`, launch_ros' `extra_arguments`).
        let mut rest = &seg[2..];
        let mut intra_process = false;
        while rest.first().map(String::as_str) == Some("--extra-arg") {
            let option = rest
                .get(1)
                .ok_or_else(|| format!("node {n} ({name}): `--extra-arg` needs NAME:=VALUE"))?;
            intra_process = load_option(option).map_err(|e| format!("node {n} ({name}): {e}"))?;
            rest = &rest[2..];
        }
        let args =
            RosArgs::parse(rest.iter().cloned()).map_err(|e| format!("node {n} ({name}): {e}"))?;
        if let Some(a) = args.app_args.first() {
            return Err(format!(
                "node {n} ({name}): unexpected argument `{a}` (a node's arguments go after `--ros-args`)"
            ));
        }
        let identity = NodeIdentity::new(
            args.namespace.as_deref().unwrap_or("/"),
            args.node_name.as_deref().unwrap_or(plugin.executable),
        )
        .map_err(|e| format!("node {n} ({name}): {e}"))?;
        let label = identity.fully_qualified();
        if nodes.iter().any(|c| c.label == label) {
            return Err(format!(
                "node {n} ({name}): a node named {label} is already loaded"
            ));
        }
        nodes.push(Composed {
            plugin,
            args,
            label,
            identity,
            intra_process,
        });
    }
    if nodes.is_empty() {
        return Err("no node to load: give `-- --load PLUGIN [--ros-args …]` (see --help)".into());
    }
    Ok(Request::Run(ContainerArgs { own, nodes }))
}

/// The value of a load option `NAME:=VALUE`; the one known is
/// [`turbine_ros::intra_process::OPTION`] (`true` / `false`).
fn load_option(option: &str) -> Result<bool, String> {
    let (key, value) = option
        .split_once(":=")
        .ok_or_else(|| format!("`--extra-arg {option}`: expected NAME:=VALUE"))?;
    intra_process::load_option(key, value).map_err(|e| format!("`--extra-arg {option}`: {e}"))
}

/// The topics delivered within the container: those each node that opts in publishes, by its
/// plugin's declared list, resolved with its namespace and remaps.
pub fn intra_process_topics(nodes: &[Composed]) -> Arc<IntraProcess> {
    IntraProcess::new(nodes.iter().filter(|c| c.intra_process).map(|c| {
        let topics: Vec<String> = c
            .plugin
            .publishes
            .iter()
            .map(|t| {
                if c.plugin.publishes_elsewhere.contains(t) {
                    format!("{}{t}", intra_process::ANY_NAMESPACE)
                } else {
                    c.identity.resolve(t, &c.args.remaps)
                }
            })
            .collect();
        (c.label.clone(), topics)
    }))
}

/// The `turbine_container` process: parses the command line, runs the nodes, and gives the exit
/// code (see the module documentation).
pub fn main() -> ExitCode {
    let args = match parse(std::env::args().skip(1)) {
        Ok(Request::Run(a)) => a,
        Ok(Request::Print(text)) => {
            print!("{text}");
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    if let Err(e) = crate::end_with_launcher() {
        eprintln!("error: {e}");
        return ExitCode::FAILURE;
    }
    let Some(runtime) = crate::runtime() else {
        return ExitCode::FAILURE;
    };
    let result = runtime.block_on(run(args));
    runtime.shutdown_background();
    crate::print_peak_memory();
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Runs the nodes on one participant until all have finished (Ok) or one has failed (its error,
/// in the context of its fully qualified name).
pub async fn run(args: ContainerArgs) -> anyhow::Result<()> {
    let context = own_context(args.own.enclave.as_deref())?;
    let container =
        RosNode::start_on(Some(&context), DEFAULT_NAME, args.own, &mut []).context("container")?;
    let (stop, stop_rx) = tokio::sync::watch::channel(false);
    let intra = intra_process_topics(&args.nodes);
    if !intra.topics().is_empty() {
        container.info(&format!(
            "intra-process delivery of {}",
            intra
                .topics()
                .keys()
                .cloned()
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    let hosts: Vec<NodeHost> = args
        .nodes
        .iter()
        .map(|c| {
            let host = NodeHost::shared(context.clone(), stop_rx.clone());
            if c.intra_process {
                host.with_intra_process(intra.clone())
            } else {
                host
            }
        })
        .collect();
    let labels: Vec<String> = args.nodes.iter().map(|c| c.label.clone()).collect();
    // The intra-process publishers write to DDS once a reader outside wants their topic.
    let watch = (!intra.topics().is_empty()).then(|| {
        let (intra, participant) = (intra.clone(), context.domain_participant());
        tokio::spawn(async move { intra.watch_readers(participant).await })
    });
    let mut running = FuturesUnordered::new();
    for (i, c) in args.nodes.into_iter().enumerate() {
        let host = &hosts[i];
        container.info(&format!("loading {} as {}", c.plugin.name, c.label));
        let plugin = c.plugin;
        let intra = intra.clone();
        running.push(async move {
            let body = (plugin.run)(c.args, host);
            let r = if plugin.handles_signals {
                body.await
            } else {
                tokio::select! {
                    r = body => r,
                    _ = host.stopped() => Err(anyhow!("interrupted")),
                }
            };
            // The others need not wait for a node that has ended.
            intra.mark_started(&c.label);
            (i, r)
        });
    }
    let mut sigterm = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
        .context("installing the SIGTERM handler")?;
    let mut failure: Option<anyhow::Error> = None;
    let mut deadline: Option<tokio::time::Instant> = None;
    let mut interrupted = false;
    loop {
        let grace = async {
            match deadline {
                Some(d) => tokio::time::sleep_until(d).await,
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            done = running.next() => match done {
                None => break,
                Some((i, Ok(()))) => container.info(&format!("{} finished", labels[i])),
                Some((i, Err(e))) => {
                    if failure.is_none() {
                        hosts[i].log_fatal(&format!("{e:#}"));
                        failure = Some(e.context(labels[i].clone()));
                        stop.send_replace(true);
                        deadline = Some(tokio::time::Instant::now() + STOP_GRACE);
                    }
                }
            },
            _ = tokio::signal::ctrl_c(), if !interrupted => {
                interrupted = true;
                stop.send_replace(true);
            }
            _ = sigterm.recv(), if !interrupted => {
                interrupted = true;
                stop.send_replace(true);
            }
            _ = grace => break,
        }
    }
    drop(running);
    if let Some(watch) = watch {
        watch.abort();
    }
    match failure {
        Some(e) => {
            // Let the FATAL log leave.
            tokio::time::sleep(Duration::from_millis(100)).await;
            Err(e)
        }
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse_str(s: &str) -> Result<Request, String> {
        parse(s.split_whitespace())
    }

    fn run_args(s: &str) -> ContainerArgs {
        match parse_str(s) {
            Ok(Request::Run(a)) => a,
            Ok(Request::Print(_)) => panic!("{s}: printed"),
            Err(e) => panic!("{s}: {e}"),
        }
    }

    #[test]
    fn blocks_of_nodes() {
        let a = run_args(
            "--ros-args -r __node:=c -- --load turbine_nodes::RegimeController --ros-args -r __node:=regime_controller -r __ns:=/gamma_0_9 -r wind:=/wind -- --load turbine_nodes::GeneratorPlant --ros-args -r __ns:=/gamma_0_9 -p gamma:=0.9",
        );
        assert_eq!(a.own.node_name.as_deref(), Some("c"));
        assert_eq!(a.nodes.len(), 2);
        assert_eq!(a.nodes[0].label, "/gamma_0_9/regime_controller");
        assert_eq!(a.nodes[0].args.remaps[0].to, "/wind");
        assert_eq!(a.nodes[1].label, "/gamma_0_9/generator_plant");
        assert_eq!(a.nodes[1].plugin.executable, "generator_plant");
        assert_eq!(a.nodes[1].args.params[0].name, "gamma");
        assert!(!a.nodes[0].intra_process);
        // Load options before the ROS arguments; the topics delivered within the process are
        // those the opted-in nodes publish, resolved.
        let a = run_args(
            "--load turbine_nodes::RegimeController --extra-arg use_intra_process_comms:=true --ros-args -r __ns:=/t \
             --load turbine_nodes::GeneratorPlant --extra-arg use_intra_process_comms:=true --ros-args -r __ns:=/t -r sample_energy:=/e \
             --load turbine_nodes::TorqueMonitor --ros-args -r __ns:=/t",
        );
        assert!(a.nodes[0].intra_process && a.nodes[1].intra_process && !a.nodes[2].intra_process);
        let intra = intra_process_topics(&a.nodes);
        let topics: Vec<&str> = intra.topics().keys().map(String::as_str).collect();
        assert_eq!(topics, ["/e", "/t/generator_state", "/t/torque_command"]);
        assert!(intra.declares("/t/generator_plant", "/e"));
        // No container arguments, no closing `--`.
        let a = run_args("--load turbine_nodes::WindReplay");
        assert_eq!(a.nodes[0].label, "/wind_replay");
        assert!(
            matches!(parse_str("--list"), Ok(Request::Print(t)) if t.contains("turbine_nodes::BagRecorder\n"))
        );
        assert!(matches!(parse_str("--help"), Ok(Request::Print(t)) if t.contains("usage:")));
    }

    #[test]
    fn bad_command_lines() {
        let err = |s: &str| match parse_str(s) {
            Err(e) => e,
            Ok(_) => panic!("{s}: accepted"),
        };
        assert!(
            err("--load turbine_nodes::Nope").starts_with(
                "node 1: unknown plugin `turbine_nodes::Nope` (known: turbine_nodes::WindReplay,"
            ),
            "{}",
            err("--load turbine_nodes::Nope")
        );
        assert_eq!(err("--load"), "node 1: `--load` needs a plugin name");
        assert_eq!(
            err("--load turbine_nodes::WindReplay --ros-args --bogus")
                .split(" (known")
                .next()
                .unwrap(),
            "node 1 (turbine_nodes::WindReplay): --ros-args: unknown argument `--bogus`"
        );
        assert!(
            err("--load turbine_nodes::WindReplay --ros-args -r __node:=9x")
                .contains("node 1 (turbine_nodes::WindReplay): ")
        );
        assert!(err("").starts_with("no node to load"));
        assert!(err("--ros-args -r __node:=c").starts_with("no node to load"));
        assert!(err("--ros-args -x").starts_with("container: --ros-args: unknown argument `-x`"));
        assert!(
            err("stray --load turbine_nodes::WindReplay").contains("unexpected argument `stray`")
        );
        assert!(
            err("--load turbine_nodes::WindReplay x")
                .contains("node 1 (turbine_nodes::WindReplay): unexpected argument `x`")
        );
        assert_eq!(
            err("--load turbine_nodes::WindReplay --extra-arg"),
            "node 1 (turbine_nodes::WindReplay): `--extra-arg` needs NAME:=VALUE"
        );
        assert_eq!(
            err("--load turbine_nodes::WindReplay --extra-arg enable_rosout:=true"),
            "node 1 (turbine_nodes::WindReplay): `--extra-arg enable_rosout:=true`: unknown load option `enable_rosout` (known: use_intra_process_comms)"
        );
        assert_eq!(
            err("--load turbine_nodes::WindReplay --extra-arg use_intra_process_comms:=yes"),
            "node 1 (turbine_nodes::WindReplay): `--extra-arg use_intra_process_comms:=yes`: use_intra_process_comms must be true or false, not `yes`"
        );
        assert_eq!(
            err("--load turbine_nodes::WindReplay --load turbine_nodes::WindReplay"),
            "node 2 (turbine_nodes::WindReplay): a node named /wind_replay is already loaded"
        );
    }
}
