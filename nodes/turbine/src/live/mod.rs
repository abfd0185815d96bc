//! Watching a run live, without ROS: `turbine topics` (like `ros2 topic list -t`), `turbine
//! nodes` (like `ros2 node list`), `turbine echo` (like `ros2 topic echo`), and the launcher's
//! progress line from `/study_progress`.
//!
//! Everything comes from DDS discovery, so it works against our nodes and against any ROS 2
//! participant: topic names and types from the endpoints (`rt/` prefix stripped, DDS type names
//! mapped back to `pkg/msg/Type`), nodes from `ros_discovery_info`, and echo's QoS adapted to the
//! publishers' offers as `ros2 topic echo` does. Each command is one short-lived DDS participant
//! with a hidden node (`/_turbine_echo_<pid>` …), which `turbine nodes` and `ros2 node list`
//! leave out.
//!
//! `format.rs`: a message as `ros2 topic echo` prints it (YAML, CSV); `progress.rs`: the
//! launcher's progress line.

use std::io::Write;
use std::time::Duration;

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use futures::StreamExt;
use futures::future::LocalBoxFuture;
use serde::Serialize;
use serde::de::DeserializeOwned;
use turbine_interfaces::RosMessage;
use turbine_ros::graph::{Offered, TopicInfo};
use turbine_ros::tools::ToolNode;

mod format;
mod progress;

pub use format::{csv_header, csv_line, to_field, yaml_document};
pub use progress::{Progress, ProgressEvent, progress_line, watch_study_progress};

// --------------------------------------------------------------------------------------------
// Command-line arguments

/// `turbine topics`.
#[derive(Args)]
// The field docs are the `--help` texts: `[s]`, `[W]` are units, not links.
#[allow(rustdoc::broken_intra_doc_links)]
pub struct TopicsArgs {
    /// Accepted for `ros2 topic list -t` habits: the types are always shown.
    #[arg(short = 't', long)]
    show_types: bool,
    /// Also list hidden topics (a name segment starting with `_`).
    #[arg(short = 'a', long)]
    include_hidden_topics: bool,
    /// Print only the number of topics.
    #[arg(short = 'c', long)]
    count_topics: bool,
    /// Longest wait for discovery to settle [s] (it ends earlier once nothing changed for 1 s).
    #[arg(long, value_name = "SECONDS", default_value = "5")]
    spin_time: f64,
}

/// `turbine nodes`.
#[derive(Args)]
// The field docs are the `--help` texts: `[s]`, `[W]` are units, not links.
#[allow(rustdoc::broken_intra_doc_links)]
pub struct NodesArgs {
    /// Also list hidden nodes (a name starting with `_`), such as the ROS tools' own.
    #[arg(short = 'a', long)]
    all: bool,
    /// Print only the number of nodes.
    #[arg(short = 'c', long)]
    count_nodes: bool,
    /// Longest wait for discovery to settle [s] (it ends earlier once every ROS participant
    /// has sent its nodes and nothing changed for 1 s).
    #[arg(long, value_name = "SECONDS", default_value = "5")]
    spin_time: f64,
}

/// `turbine echo`.
#[derive(Args)]
pub struct EchoArgs {
    /// The topic, e.g. /wind or /gamma_0_9/generator_state (a relative name is taken from /).
    topic: String,
    /// Exit after the first message.
    #[arg(long, conflicts_with = "count")]
    once: bool,
    /// Exit after N messages.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    count: Option<u64>,
    /// One line per message: the field values in definition order, nested fields and arrays
    /// flattened, comma-separated (as `ros2 topic echo --csv`: values only).
    #[arg(long)]
    csv: bool,
    /// With --csv, first a line with the flattened field names (header.stamp.sec, …).
    #[arg(long, requires = "csv")]
    csv_header: bool,
    /// Give up (exit 1) after this many seconds without a message, the wait for the topic's
    /// first publisher included. Default: wait as long as it takes, like ros2.
    #[arg(long, value_name = "SECONDS")]
    timeout: Option<f64>,
}

fn seconds(what: &str, s: f64) -> Result<Duration> {
    if !(s.is_finite() && s > 0.0) {
        bail!("{what}: a positive number of seconds expected, got {s}");
    }
    Duration::try_from_secs_f64(s).with_context(|| format!("{what}: {s} s is out of range"))
}

/// Runs `body` with a tool node on a one-thread runtime; Ctrl-C ends it quietly.
fn with_tool<F>(name: &str, body: F) -> Result<()>
where
    F: AsyncFnOnce(ToolNode) -> Result<()>,
{
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let result = runtime.block_on(async {
        let tool = ToolNode::start(name)?;
        tokio::select! {
            r = body(tool) => r,
            _ = tokio::signal::ctrl_c() => Ok(()),
        }
    });
    // RustDDS threads are left to the process exit.
    runtime.shutdown_background();
    result
}

/// Writes a line to stdout; `false` once stdout is closed (e.g. piped into `head`).
fn out_line(line: &str) -> bool {
    writeln!(std::io::stdout().lock(), "{line}").is_ok()
}

// --------------------------------------------------------------------------------------------
// topics, nodes

/// `turbine topics`: the ROS topics, sorted, with their types.
pub fn topics(args: &TopicsArgs) -> Result<()> {
    let max = seconds("--spin-time", args.spin_time)?;
    let _ = args.show_types;
    with_tool("_turbine_topics", async |tool| {
        let settle = Duration::from_secs(1).min(max);
        let topics: Vec<TopicInfo> = tool
            .settled_topics(settle, max)
            .await
            .into_iter()
            .filter(|t| args.include_hidden_topics || !t.hidden())
            .collect();
        if args.count_topics {
            out_line(&topics.len().to_string());
        } else {
            for t in &topics {
                if !out_line(&t.list_line(true)) {
                    break;
                }
            }
        }
        Ok(())
    })
}

/// `turbine nodes`: the fully qualified names of the nodes in `ros_discovery_info`, sorted.
pub fn nodes(args: &NodesArgs) -> Result<()> {
    let max = seconds("--spin-time", args.spin_time)?;
    with_tool("_turbine_nodes", async |mut tool| {
        let settle = Duration::from_secs(1).min(max);
        let graph = tool.node_graph(settle, max).await?;
        let names = graph.node_names(args.all);
        if args.count_nodes {
            out_line(&names.len().to_string());
            return Ok(());
        }
        if names.windows(2).any(|w| w[0] == w[1]) {
            eprintln!(
                "WARNING: Be aware that there are nodes in the graph that share an exact name, \
                 which can have unintended side effects."
            );
        }
        for n in &names {
            if !out_line(n) {
                break;
            }
        }
        Ok(())
    })
}

// --------------------------------------------------------------------------------------------
// echo

/// What a typed echo needs.
struct EchoJob {
    tool: ToolNode,
    topic: String,
    ros_type: String,
    qos: ros2_client::QosProfile,
    count: Option<u64>,
    csv: bool,
    csv_header: bool,
    /// Idle limit for the first message (what is left of --timeout after finding the topic).
    first_timeout: Option<Duration>,
    /// Idle limit between messages (--timeout).
    timeout: Option<Duration>,
}

type EchoFn = fn(EchoJob) -> LocalBoxFuture<'static, Result<()>>;

fn boxed<M: Serialize + DeserializeOwned + 'static>(
    job: EchoJob,
) -> LocalBoxFuture<'static, Result<()>> {
    Box::pin(echo_typed::<M>(job))
}

/// The types `turbine echo` can subscribe to: every type the project knows
/// ([`turbine_interfaces::for_each_known_type`]) and `/rosout`'s `rcl_interfaces/msg/Log`.
fn echo_types() -> Vec<(String, EchoFn)> {
    macro_rules! entries {
        ($($t:ty),*) => {
            vec![$((<$t as RosMessage>::full_name(), boxed::<$t> as EchoFn)),*]
        };
    }
    let mut types = turbine_interfaces::for_each_known_type!(entries);
    types.push((
        "rcl_interfaces/msg/Log".to_string(),
        boxed::<ros2_client::Log> as EchoFn,
    ));
    types
}

/// A fully qualified topic name (`wind` → `/wind`).
fn absolute(topic: &str) -> String {
    if topic.starts_with('/') {
        topic.to_string()
    } else {
        format!("/{topic}")
    }
}

/// History depth of echo's subscription: RustDDS's reader cache (a TRANSIENT_LOCAL publisher's
/// history is delivered at once; ros2's sensor-data depth 5 would drop most of it).
const ECHO_DEPTH: usize = 64;
/// How long to wait for a topic before warning that it is not published.
const NOT_PUBLISHED_WARNING_AFTER: Duration = Duration::from_secs(2);

/// `turbine echo TOPIC`.
pub fn echo(args: &EchoArgs) -> Result<()> {
    let timeout = args.timeout.map(|t| seconds("--timeout", t)).transpose()?;
    let count = if args.once { Some(1) } else { args.count };
    let topic = absolute(&args.topic);
    with_tool("_turbine_echo", async |tool| {
        let start = tokio::time::Instant::now();
        let mut warned = false;
        let info = loop {
            if let Some(t) = tool.topics().into_iter().find(|t| t.name == topic)
                && !t.publishers.is_empty()
            {
                // Publishers of one topic are usually discovered together; a moment more
                // lets a second one's offer take part in the QoS choice.
                tokio::time::sleep(Duration::from_millis(300)).await;
                break tool
                    .topics()
                    .into_iter()
                    .find(|t| t.name == topic)
                    .unwrap_or(t);
            }
            let waited = start.elapsed();
            if let Some(limit) = timeout
                && waited >= limit
            {
                bail!("topic [{topic}] is not published: no publisher found in {limit:?}");
            }
            if !warned && waited >= NOT_PUBLISHED_WARNING_AFTER {
                eprintln!("WARNING: topic [{topic}] does not appear to be published yet");
                warned = true;
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        };
        let types = info.publisher_types();
        if types.len() > 1 {
            bail!(
                "cannot echo topic [{topic}]: its publishers have more than one type: {}",
                types.join(", ")
            );
        }
        let ros_type = types[0].clone();
        let Some((_, run)) = echo_types().into_iter().find(|(n, _)| *n == ros_type) else {
            let dds = &info.publishers[0].dds_type;
            let known: Vec<String> = echo_types().into_iter().map(|(n, _)| n).collect();
            bail!(
                "cannot echo topic [{topic}]: its type {ros_type}{} is not one this tool knows ({})",
                if *dds == ros_type {
                    String::new()
                } else {
                    format!(" (DDS type {dds})")
                },
                known.join(", ")
            );
        };
        let offered: Offered = info.subscription_qos();
        let qos = ToolNode::subscription_qos(offered, ECHO_DEPTH);
        let first_timeout = timeout.map(|t| {
            t.saturating_sub(start.elapsed())
                .max(Duration::from_secs(1))
        });
        run(EchoJob {
            tool,
            topic,
            ros_type,
            qos,
            count,
            csv: args.csv,
            csv_header: args.csv_header,
            first_timeout,
            timeout,
        })
        .await
    })
}

async fn echo_typed<M: Serialize + DeserializeOwned + 'static>(mut job: EchoJob) -> Result<()> {
    let sub = job
        .tool
        .subscribe::<M>(&job.topic, &job.ros_type, &job.qos)?;
    let mut stream = Box::pin(sub.async_stream());
    let mut received = 0u64;
    loop {
        let limit = if received == 0 {
            job.first_timeout
        } else {
            job.timeout
        };
        let next = match limit {
            Some(limit) => tokio::time::timeout(limit, stream.next())
                .await
                .map_err(|_| {
                    anyhow!(
                        "no message on [{}] for {limit:?} ({received} received{})",
                        job.topic,
                        job.count.map(|c| format!(" of {c}")).unwrap_or_default()
                    )
                })?,
            None => stream.next().await,
        };
        let (m, _) = match next {
            Some(Ok(m)) => m,
            Some(Err(e)) => {
                eprintln!(
                    "WARNING: [{}]: a message could not be read: {e:?}",
                    job.topic
                );
                continue;
            }
            None => bail!("the subscription to [{}] ended", job.topic),
        };
        let value = to_field(&m).map_err(|e| anyhow!("{}: {e}", job.topic))?;
        let text = if job.csv {
            let mut s = String::new();
            if job.csv_header && received == 0 {
                s.push_str(&csv_header(&value));
                s.push('\n');
            }
            s.push_str(&csv_line(&value));
            s
        } else {
            format!("{}---", yaml_document(&value))
        };
        if !out_line(&text) {
            return Ok(());
        }
        received += 1;
        if job.count.is_some_and(|c| received >= c) {
            return Ok(());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_known_type_can_be_echoed() {
        let names: Vec<String> = echo_types().into_iter().map(|(n, _)| n).collect();
        assert_eq!(names.len(), turbine_interfaces::registry::KNOWN.len() + 1);
        assert!(names.iter().any(|n| n == "rcl_interfaces/msg/Log"));
        // And rosout's Log keeps its field order.
        let log = to_field(&ros2_client::Log {
            stamp: ros2_client::builtin_interfaces::Time::from_nanos(1_500_000_000),
            level: 20,
            name: "turbine.generator_plant".into(),
            msg: "hello".into(),
            file: "f.rs".into(),
            function: String::new(),
            line: 7,
        })
        .unwrap();
        assert_eq!(
            yaml_document(&log),
            "stamp:\n  sec: 1\n  nanosec: 500000000\nlevel: 20\nname: turbine.generator_plant\n\
             msg: hello\nfile: f.rs\nfunction: ''\nline: 7\n"
        );
    }
}
