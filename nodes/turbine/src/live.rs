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

use std::io::Write;
use std::time::Duration;

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use futures::StreamExt;
use futures::future::LocalBoxFuture;
use serde::Serialize;
use serde::de::DeserializeOwned;
use turbine_interfaces::{self as msg, RosMessage};
use turbine_ros::graph::{Offered, TopicInfo};
use turbine_ros::security::SecurityEnv;
use turbine_ros::tools::ToolNode;

// --------------------------------------------------------------------------------------------
// Command-line arguments

/// `turbine topics`.
#[derive(Args)]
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

/// The types `turbine echo` can subscribe to: every type of `turbine_interfaces::registry::KNOWN`
/// and `/rosout`'s `rcl_interfaces/msg/Log`.
fn echo_types() -> Vec<(String, EchoFn)> {
    fn entry<M: RosMessage>() -> (String, EchoFn) {
        (M::full_name(), boxed::<M>)
    }
    vec![
        entry::<msg::WindSample>(),
        entry::<msg::GeneratorState>(),
        entry::<msg::TorqueCommand>(),
        entry::<msg::SampleEnergy>(),
        entry::<msg::EnergyReport>(),
        entry::<msg::StudyProgress>(),
        entry::<msg::RecorderProgress>(),
        entry::<msg::GammaEstimate>(),
        entry::<msg::MonitorSample>(),
        entry::<msg::DiagnosticArray>(),
        entry::<msg::Clock>(),
        entry::<msg::Header>(),
        entry::<msg::Time>(),
        (
            "rcl_interfaces/msg/Log".to_string(),
            boxed::<ros2_client::Log> as EchoFn,
        ),
    ]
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

// --------------------------------------------------------------------------------------------
// Message values, and how ros2 prints them

/// A message as a tree of values, fields in definition order (serde's order, which is the
/// CDR order), floats kept as they are (NaN included).
#[derive(Clone, Debug, PartialEq)]
pub enum Field {
    /// `bool`.
    Bool(bool),
    /// Any integer type.
    Int(i128),
    /// `float32` / `float64`.
    Float(f64),
    /// `string`.
    Str(String),
    /// Arrays and sequences.
    Seq(Vec<Field>),
    /// A nested message.
    Struct(Vec<(String, Field)>),
}

/// Why a value has no [`Field`] form.
#[derive(Debug)]
pub struct FieldError(String);

impl std::fmt::Display for FieldError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for FieldError {}

impl serde::ser::Error for FieldError {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        FieldError(msg.to_string())
    }
}

/// The value tree of any serializable message.
pub fn to_field<T: Serialize + ?Sized>(value: &T) -> Result<Field, FieldError> {
    value.serialize(FieldSerializer)
}

struct FieldSerializer;

/// Collects the elements of a sequence, tuple or struct.
struct Collect {
    names: Option<Vec<String>>,
    values: Vec<Field>,
    pending_key: Option<String>,
}

impl Collect {
    fn seq(len: Option<usize>) -> Self {
        Collect {
            names: None,
            values: Vec::with_capacity(len.unwrap_or(0)),
            pending_key: None,
        }
    }
    fn fields(len: usize) -> Self {
        Collect {
            names: Some(Vec::with_capacity(len)),
            values: Vec::with_capacity(len),
            pending_key: None,
        }
    }
    /// Adds an element: its value tree and, where this collects named fields, its `name`.
    fn push<T: Serialize + ?Sized>(
        &mut self,
        name: Option<String>,
        v: &T,
    ) -> Result<(), FieldError> {
        if let (Some(names), Some(name)) = (&mut self.names, name) {
            names.push(name);
        }
        self.values.push(to_field(v)?);
        Ok(())
    }
    fn done(self) -> Field {
        match self.names {
            Some(names) => Field::Struct(names.into_iter().zip(self.values).collect()),
            None => Field::Seq(self.values),
        }
    }
}

macro_rules! ints {
    ($($f:ident: $t:ty),*) => {
        $(fn $f(self, v: $t) -> Result<Field, FieldError> {
            Ok(Field::Int(i128::from(v)))
        })*
    };
}

impl serde::Serializer for FieldSerializer {
    type Ok = Field;
    type Error = FieldError;
    type SerializeSeq = Collect;
    type SerializeTuple = Collect;
    type SerializeTupleStruct = Collect;
    type SerializeTupleVariant = Collect;
    type SerializeMap = Collect;
    type SerializeStruct = Collect;
    type SerializeStructVariant = Collect;

    fn serialize_bool(self, v: bool) -> Result<Field, FieldError> {
        Ok(Field::Bool(v))
    }
    ints!(serialize_i8: i8, serialize_i16: i16, serialize_i32: i32, serialize_i64: i64,
        serialize_u8: u8, serialize_u16: u16, serialize_u32: u32, serialize_u64: u64);
    fn serialize_f32(self, v: f32) -> Result<Field, FieldError> {
        Ok(Field::Float(f64::from(v)))
    }
    fn serialize_f64(self, v: f64) -> Result<Field, FieldError> {
        Ok(Field::Float(v))
    }
    fn serialize_char(self, v: char) -> Result<Field, FieldError> {
        Ok(Field::Str(v.to_string()))
    }
    fn serialize_str(self, v: &str) -> Result<Field, FieldError> {
        Ok(Field::Str(v.to_string()))
    }
    fn serialize_bytes(self, v: &[u8]) -> Result<Field, FieldError> {
        Ok(Field::Seq(
            v.iter().map(|b| Field::Int(i128::from(*b))).collect(),
        ))
    }
    fn serialize_none(self) -> Result<Field, FieldError> {
        Ok(Field::Seq(Vec::new()))
    }
    fn serialize_some<T: Serialize + ?Sized>(self, v: &T) -> Result<Field, FieldError> {
        v.serialize(self)
    }
    fn serialize_unit(self) -> Result<Field, FieldError> {
        Ok(Field::Struct(Vec::new()))
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<Field, FieldError> {
        Ok(Field::Struct(Vec::new()))
    }
    fn serialize_unit_variant(
        self,
        _: &'static str,
        _: u32,
        variant: &'static str,
    ) -> Result<Field, FieldError> {
        Ok(Field::Str(variant.to_string()))
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        v: &T,
    ) -> Result<Field, FieldError> {
        v.serialize(self)
    }
    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        v: &T,
    ) -> Result<Field, FieldError> {
        v.serialize(self)
    }
    fn serialize_seq(self, len: Option<usize>) -> Result<Collect, FieldError> {
        Ok(Collect::seq(len))
    }
    fn serialize_tuple(self, len: usize) -> Result<Collect, FieldError> {
        Ok(Collect::seq(Some(len)))
    }
    fn serialize_tuple_struct(self, _: &'static str, len: usize) -> Result<Collect, FieldError> {
        Ok(Collect::seq(Some(len)))
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        len: usize,
    ) -> Result<Collect, FieldError> {
        Ok(Collect::seq(Some(len)))
    }
    fn serialize_map(self, len: Option<usize>) -> Result<Collect, FieldError> {
        Ok(Collect::fields(len.unwrap_or(0)))
    }
    fn serialize_struct(self, _: &'static str, len: usize) -> Result<Collect, FieldError> {
        Ok(Collect::fields(len))
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        len: usize,
    ) -> Result<Collect, FieldError> {
        Ok(Collect::fields(len))
    }
}

/// `impl serde::ser::$trait for Collect`, its elements (`$method`) pushed unnamed.
macro_rules! collect_elements {
    ($($trait:ident::$method:ident),*) => {$(
        impl serde::ser::$trait for Collect {
            type Ok = Field;
            type Error = FieldError;
            fn $method<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), FieldError> {
                self.push(None, v)
            }
            fn end(self) -> Result<Field, FieldError> {
                Ok(self.done())
            }
        }
    )*};
}

collect_elements!(
    SerializeSeq::serialize_element,
    SerializeTuple::serialize_element,
    SerializeTupleStruct::serialize_field,
    SerializeTupleVariant::serialize_field
);

/// `impl serde::ser::$trait for Collect`, its fields pushed under their names.
macro_rules! collect_fields {
    ($($trait:ident),*) => {$(
        impl serde::ser::$trait for Collect {
            type Ok = Field;
            type Error = FieldError;
            fn serialize_field<T: Serialize + ?Sized>(
                &mut self,
                name: &'static str,
                v: &T,
            ) -> Result<(), FieldError> {
                self.push(Some(name.to_string()), v)
            }
            fn end(self) -> Result<Field, FieldError> {
                Ok(self.done())
            }
        }
    )*};
}

collect_fields!(SerializeStruct, SerializeStructVariant);

impl serde::ser::SerializeMap for Collect {
    type Ok = Field;
    type Error = FieldError;
    fn serialize_key<T: Serialize + ?Sized>(&mut self, k: &T) -> Result<(), FieldError> {
        self.pending_key = Some(match to_field(k)? {
            Field::Str(s) => s,
            Field::Int(i) => i.to_string(),
            other => format!("{other:?}"),
        });
        Ok(())
    }
    fn serialize_value<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), FieldError> {
        let key = self.pending_key.take().unwrap_or_default();
        self.push(Some(key), v)
    }
    fn end(self) -> Result<Field, FieldError> {
        Ok(self.done())
    }
}

/// Python's `repr(float)` (what `ros2 topic echo --csv` prints): the shortest digits that read
/// back the same, fixed notation for exponents −4 … 15 (with `.0` if integral), else
/// `d.ddde±XX`; `nan`, `inf`, `-inf`.
pub fn python_float(x: f64) -> String {
    if x.is_nan() {
        return "nan".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf" } else { "-inf" }.into();
    }
    if x == 0.0 {
        return if x.is_sign_negative() { "-0.0" } else { "0.0" }.into();
    }
    // Rust's `{:e}` gives the shortest round-trip digits: `-1.2345e-5`, `5e0`.
    let s = format!("{:e}", x.abs());
    let (mantissa, exp) = s.split_once('e').unwrap_or((&s, "0"));
    let exp: i32 = exp.parse().unwrap_or(0);
    let digits: String = mantissa.chars().filter(char::is_ascii_digit).collect();
    let sign = if x < 0.0 { "-" } else { "" };
    if (-4..16).contains(&exp) {
        if exp >= 0 {
            let int_len = exp as usize + 1;
            if digits.len() <= int_len {
                format!("{sign}{digits}{}.0", "0".repeat(int_len - digits.len()))
            } else {
                format!("{sign}{}.{}", &digits[..int_len], &digits[int_len..])
            }
        } else {
            format!("{sign}0.{}{digits}", "0".repeat((-exp - 1) as usize))
        }
    } else {
        let m = if digits.len() == 1 {
            digits
        } else {
            format!("{}.{}", &digits[..1], &digits[1..])
        };
        format!(
            "{sign}{m}e{}{:02}",
            if exp < 0 { '-' } else { '+' },
            exp.abs()
        )
    }
}

/// A float as PyYAML writes it (ros2 topic echo's YAML): Python's repr, `.0` added before an
/// exponent without a point (`1.0e-05`), `.nan`, `.inf`, `-.inf`.
pub fn yaml_float(x: f64) -> String {
    if x.is_nan() {
        return ".nan".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { ".inf" } else { "-.inf" }.into();
    }
    let r = python_float(x);
    if !r.contains('.') && r.contains('e') {
        r.replacen('e', ".0e", 1)
    } else {
        r
    }
}

/// Whether PyYAML would read `s`, unquoted, as something other than a string (YAML 1.1 bool,
/// null, int, float, timestamp, merge, value); conservative: numeric-looking text counts.
fn resolves_to_non_string(s: &str) -> bool {
    const WORDS: &[&str] = &[
        "yes", "Yes", "YES", "no", "No", "NO", "true", "True", "TRUE", "false", "False", "FALSE",
        "on", "On", "ON", "off", "Off", "OFF", "y", "Y", "n", "N", "null", "Null", "NULL", "~",
        "=", "<<", ".inf", ".Inf", ".INF", "-.inf", "+.inf", ".nan", ".NaN", ".NAN",
    ];
    if WORDS.contains(&s) {
        return true;
    }
    let body = s.strip_prefix(['+', '-']).unwrap_or(s);
    let starts_numeric = body.starts_with(|c: char| c.is_ascii_digit())
        || (body.starts_with('.') && body[1..].starts_with(|c: char| c.is_ascii_digit()));
    starts_numeric
        && body
            .chars()
            .all(|c| c.is_ascii_hexdigit() || "xXoO_.:+-eE TtZz".contains(c))
}

/// A string as PyYAML writes it: plain when unambiguous, else single-quoted (`''` for `'`), or
/// double-quoted with escapes when it holds control characters.
pub fn yaml_string(s: &str) -> String {
    if s.chars().any(|c| c.is_control()) {
        return serde_json::to_string(s).unwrap_or_else(|_| format!("{s:?}"));
    }
    let plain = !s.is_empty()
        && !s.starts_with(|c: char| "-?:,[]{}#&*!|>'\"%@` ".contains(c))
        && !s.ends_with([' ', ':'])
        && !s.contains(": ")
        && !s.contains(" #")
        && !resolves_to_non_string(s);
    if plain {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "''"))
    }
}

fn yaml_scalar(v: &Field) -> Option<String> {
    Some(match v {
        Field::Bool(b) => b.to_string(),
        Field::Int(i) => i.to_string(),
        Field::Float(x) => yaml_float(*x),
        Field::Str(s) => yaml_string(s),
        Field::Seq(items) if items.is_empty() => "[]".into(),
        Field::Struct(fields) if fields.is_empty() => "{}".into(),
        _ => return None,
    })
}

/// Replaces the first `indent` spaces of `block` by `prefix` (a `- ` item marker).
fn with_item_marker(block: String, indent: usize, prefix: &str) -> String {
    format!("{prefix}{}", &block[indent..])
}

fn yaml_mapping(fields: &[(String, Field)], indent: usize, out: &mut String) {
    let pad = " ".repeat(indent);
    for (k, v) in fields {
        match yaml_scalar(v) {
            Some(s) => out.push_str(&format!("{pad}{k}: {s}\n")),
            None => {
                out.push_str(&format!("{pad}{k}:\n"));
                match v {
                    Field::Struct(f) => yaml_mapping(f, indent + 2, out),
                    // PyYAML's block sequences are not indented under their key.
                    Field::Seq(items) => yaml_sequence(items, indent, out),
                    _ => unreachable!("scalars are handled above"),
                }
            }
        }
    }
}

fn yaml_sequence(items: &[Field], indent: usize, out: &mut String) {
    let pad = " ".repeat(indent);
    for item in items {
        match yaml_scalar(item) {
            Some(s) => out.push_str(&format!("{pad}- {s}\n")),
            None => {
                let mut block = String::new();
                match item {
                    Field::Struct(f) => yaml_mapping(f, indent + 2, &mut block),
                    Field::Seq(inner) => yaml_sequence(inner, indent + 2, &mut block),
                    _ => unreachable!("scalars are handled above"),
                }
                out.push_str(&with_item_marker(block, indent + 2, &format!("{pad}- ")));
            }
        }
    }
}

/// One message as `ros2 topic echo` prints it (before its `---` line): a block mapping, nested
/// messages indented by two spaces, arrays as `- item` lines at their key's indentation.
pub fn yaml_document(v: &Field) -> String {
    let mut out = String::new();
    match v {
        Field::Struct(fields) => yaml_mapping(fields, 0, &mut out),
        Field::Seq(items) => yaml_sequence(items, 0, &mut out),
        scalar => {
            out.push_str(&yaml_scalar(scalar).unwrap_or_default());
            out.push('\n');
        }
    }
    out
}

fn csv_values(v: &Field, out: &mut Vec<String>) {
    match v {
        Field::Bool(b) => out.push(if *b { "True" } else { "False" }.into()),
        Field::Int(i) => out.push(i.to_string()),
        Field::Float(x) => out.push(python_float(*x)),
        Field::Str(s) => out.push(s.clone()),
        Field::Seq(items) => items.iter().for_each(|i| csv_values(i, out)),
        Field::Struct(fields) => fields.iter().for_each(|(_, f)| csv_values(f, out)),
    }
}

/// One message as `ros2 topic echo --csv` prints it: every value in definition order, nested
/// messages and arrays flattened, Python's `str()` of each (`True`, `nan`), comma-separated.
pub fn csv_line(v: &Field) -> String {
    let mut out = Vec::new();
    csv_values(v, &mut out);
    out.join(",")
}

fn csv_names(v: &Field, prefix: &str, out: &mut Vec<String>) {
    match v {
        Field::Seq(items) => {
            for (i, item) in items.iter().enumerate() {
                csv_names(item, &format!("{prefix}[{i}]"), out);
            }
        }
        Field::Struct(fields) => {
            for (k, f) in fields {
                let name = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                csv_names(f, &name, out);
            }
        }
        _ => out.push(prefix.to_string()),
    }
}

/// The column names of [`csv_line`]: `header.stamp.sec`, …, `energy_by_regime[0]`, ….
pub fn csv_header(v: &Field) -> String {
    let mut out = Vec::new();
    csv_names(v, "", &mut out);
    out.join(",")
}

// --------------------------------------------------------------------------------------------
// The launcher's progress

/// Where a run stands, from `/study_progress`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Progress {
    /// Samples every turbine has accounted.
    pub done: u64,
    /// Samples in the series.
    pub total: u64,
    /// Simulated time of the newest accounted sample [s since the Unix epoch], if known.
    pub sim_time: Option<f64>,
    /// Wall time since the launch started.
    pub elapsed: Duration,
    /// `done` and `elapsed` at the first progress message: the rate is taken from there on
    /// (once a second has passed), leaving the start-up of the nodes out.
    pub first: Option<(u64, Duration)>,
}

/// `1:05`, `1:02:03`, `42 s`.
pub fn format_duration(d: Duration) -> String {
    let s = d.as_secs_f64().round() as u64;
    match s {
        0..60 => format!("{s} s"),
        60..3600 => format!("{}:{:02}", s / 60, s % 60),
        _ => format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60),
    }
}

/// The progress line (under 80 columns for a year): simulated time (UTC, to the minute),
/// samples done/total, rate and ETA, e.g.
/// `2014-03-05 12:40Z  12345/52560 samples (23.5 %)  4321 samples/s  ETA 9 s`.
pub fn progress_line(p: &Progress) -> String {
    let sim = match p.sim_time {
        Some(t) => {
            let iso = turbine_core::wind::format_time((t * 1000.0).round() as i64);
            match (iso.get(..10), iso.get(11..16)) {
                (Some(day), Some(hm)) if iso.as_bytes().get(10) == Some(&b'T') => {
                    format!("{day} {hm}Z")
                }
                _ => iso,
            }
        }
        None => "–".into(),
    };
    let pct = if p.total > 0 {
        100.0 * p.done as f64 / p.total as f64
    } else {
        0.0
    };
    let secs = p.elapsed.as_secs_f64();
    // The ETA waits for a rate measured past the start-up (when `first` is known).
    let (rate, rate_known) = match p.first {
        Some((done0, t0)) if p.elapsed >= t0 + Duration::from_secs(1) && p.done >= done0 => (
            (p.done - done0) as f64 / (p.elapsed - t0).as_secs_f64(),
            true,
        ),
        first if secs > 0.0 => (p.done as f64 / secs, first.is_none()),
        _ => (0.0, false),
    };
    let eta = if p.total > 0 && p.done >= p.total {
        format!("done in {}", format_duration(p.elapsed))
    } else if rate > 0.0 && rate_known {
        let left = (p.total.saturating_sub(p.done)) as f64 / rate;
        format!(
            "ETA {}",
            format_duration(Duration::from_secs_f64(left.min(1e9)))
        )
    } else {
        "ETA ?".into()
    };
    format!(
        "{sim}  {}/{} samples ({pct:.1} %)  {rate:.0} samples/s  {eta}",
        p.done, p.total
    )
}

/// What the progress watcher reports.
#[derive(Clone, Debug, PartialEq)]
pub enum ProgressEvent {
    /// Following this topic.
    Following(String),
    /// A `StudyProgress` message.
    Update {
        /// Samples done.
        done: u64,
        /// Samples in all.
        total: u64,
        /// Its stamp [s], none on the completion message (which has no sample time).
        sim_time: Option<f64>,
        /// The study is complete.
        complete: bool,
    },
    /// The watcher gave up (it cannot join the domain).
    Failed(String),
}

/// Starts a thread with one more DDS participant (a hidden tool node) that waits for a
/// publisher of `turbine_msgs/msg/StudyProgress` (`/study_progress` preferred; any namespace),
/// follows it and hands every message to `sink`, until the study is complete. `security`: the
/// participant's DDS Security settings (the launcher's own, or those of its `keystore:=`).
pub fn watch_study_progress(
    security: SecurityEnv,
    mut sink: impl FnMut(ProgressEvent) + Send + 'static,
) {
    std::thread::spawn(move || {
        let result = (|| -> Result<()> {
            let runtime = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()?;
            runtime.block_on(async {
                let mut tool = ToolNode::start_secured("_turbine_launch", &security)?;
                let wanted = msg::StudyProgress::full_name();
                let info = loop {
                    let mut found: Vec<TopicInfo> = tool
                        .topics()
                        .into_iter()
                        .filter(|t| t.publisher_types().contains(&wanted))
                        .collect();
                    found.sort_by_key(|t| (t.name != "/study_progress", t.name.clone()));
                    if let Some(t) = found.into_iter().next() {
                        break t;
                    }
                    tokio::time::sleep(Duration::from_millis(200)).await;
                };
                sink(ProgressEvent::Following(info.name.clone()));
                let qos = ToolNode::subscription_qos(info.subscription_qos(), 16);
                let sub = tool.subscribe::<msg::StudyProgress>(&info.name, &wanted, &qos)?;
                let mut stream = Box::pin(sub.async_stream());
                while let Some(m) = stream.next().await {
                    let Ok((p, _)) = m else { continue };
                    let stamp = p.header.stamp.as_secs_f64();
                    sink(ProgressEvent::Update {
                        done: p.samples_done,
                        total: p.samples_total,
                        sim_time: (!p.complete && stamp != 0.0).then_some(stamp),
                        complete: p.complete,
                    });
                    if p.complete {
                        break;
                    }
                }
                Ok(())
            })
        })();
        if let Err(e) = result {
            sink(ProgressEvent::Failed(format!("{e:#}")));
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats_print_as_python_and_pyyaml_do() {
        for (x, py) in [
            (0.0, "0.0"),
            (-0.0, "-0.0"),
            (1.0, "1.0"),
            (5.3, "5.3"),
            (-2.5, "-2.5"),
            (0.1, "0.1"),
            (0.0001, "0.0001"),
            (0.00001, "1e-05"),
            (1.5e-7, "1.5e-07"),
            (123456.789, "123456.789"),
            (1e15, "1000000000000000.0"),
            (1e16, "1e+16"),
            (1.2345678901234566e17, "1.2345678901234566e+17"),
            (2_000_000.0, "2000000.0"),
            (0.1 + 0.2, "0.30000000000000004"),
            (f64::NAN, "nan"),
            (f64::INFINITY, "inf"),
            (f64::NEG_INFINITY, "-inf"),
        ] {
            assert_eq!(python_float(x), py, "{x:?}");
        }
        assert_eq!(yaml_float(1e-5), "1.0e-05");
        assert_eq!(yaml_float(1e16), "1.0e+16");
        assert_eq!(yaml_float(1.5e-7), "1.5e-07");
        assert_eq!(yaml_float(f64::NAN), ".nan");
        assert_eq!(yaml_float(f64::INFINITY), ".inf");
        assert_eq!(yaml_float(f64::NEG_INFINITY), "-.inf");
        assert_eq!(yaml_float(600.0), "600.0");
    }

    #[test]
    fn strings_are_quoted_only_when_pyyaml_would() {
        assert_eq!(yaml_string(""), "''");
        assert_eq!(yaml_string("/gamma_0_9"), "/gamma_0_9");
        assert_eq!(yaml_string("wind sample"), "wind sample");
        assert_eq!(yaml_string("true"), "'true'");
        assert_eq!(yaml_string("1.5"), "'1.5'");
        assert_eq!(yaml_string("2014-01-01"), "'2014-01-01'");
        assert_eq!(yaml_string("it's"), "it's");
        assert_eq!(yaml_string("'x'"), "'''x'''");
        assert_eq!(yaml_string("a: b"), "'a: b'");
        assert_eq!(yaml_string("- x"), "'- x'");
        assert_eq!(yaml_string("line\nbreak"), "\"line\\nbreak\"");
    }

    fn energy_report() -> msg::EnergyReport {
        msg::EnergyReport {
            header: msg::Header::at(1388534400.5),
            turbine: "/gamma_0_9".into(),
            gamma: f64::NAN,
            samples_accounted: 3,
            samples_total: 10,
            energy_by_regime: [0.0, 1.5, 1e-5, 2.0],
            energy: 3.50001,
            earnings: 0.28,
        }
    }

    #[test]
    fn messages_print_as_ros2_topic_echo_does() {
        let v = to_field(&energy_report()).unwrap();
        assert_eq!(
            yaml_document(&v),
            "header:\n  stamp:\n    sec: 1388534400\n    nanosec: 500000000\n  frame_id: ''\n\
             turbine: /gamma_0_9\ngamma: .nan\nsamples_accounted: 3\nsamples_total: 10\n\
             energy_by_regime:\n- 0.0\n- 1.5\n- 1.0e-05\n- 2.0\nenergy: 3.50001\nearnings: 0.28\n"
        );
        assert_eq!(
            csv_line(&v),
            "1388534400,500000000,,/gamma_0_9,nan,3,10,0.0,1.5,1e-05,2.0,3.50001,0.28"
        );
        assert_eq!(
            csv_header(&v),
            "header.stamp.sec,header.stamp.nanosec,header.frame_id,turbine,gamma,\
             samples_accounted,samples_total,energy_by_regime[0],energy_by_regime[1],\
             energy_by_regime[2],energy_by_regime[3],energy,earnings"
        );
        let w = to_field(&msg::WindSample {
            valid: true,
            ..Default::default()
        })
        .unwrap();
        assert!(csv_line(&w).contains(",True,"));
        assert!(yaml_document(&w).contains("\nvalid: true\n"));
    }

    #[test]
    fn nested_sequences_get_item_markers() {
        let v = Field::Struct(vec![
            (
                "points".into(),
                Field::Seq(vec![
                    Field::Struct(vec![
                        ("x".into(), Field::Float(1.0)),
                        (
                            "inner".into(),
                            Field::Struct(vec![("y".into(), Field::Int(2))]),
                        ),
                    ]),
                    Field::Struct(vec![("x".into(), Field::Float(3.0))]),
                ]),
            ),
            ("empty".into(), Field::Seq(vec![])),
            (
                "matrix".into(),
                Field::Seq(vec![Field::Seq(vec![Field::Int(1), Field::Int(2)])]),
            ),
        ]);
        assert_eq!(
            yaml_document(&v),
            "points:\n- x: 1.0\n  inner:\n    y: 2\n- x: 3.0\nempty: []\nmatrix:\n- - 1\n  - 2\n"
        );
    }

    #[test]
    fn every_known_type_can_be_echoed() {
        let names: Vec<String> = echo_types().into_iter().map(|(n, _)| n).collect();
        for t in turbine_interfaces::registry::KNOWN {
            assert!(names.iter().any(|n| n == t.name), "{} has no echo", t.name);
        }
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

    #[test]
    fn progress_line_shows_time_samples_rate_and_eta() {
        let p = Progress {
            done: 13140,
            total: 52560,
            sim_time: Some(1388534400.0 + 91.25 * 86400.0),
            elapsed: Duration::from_secs(3),
            first: None,
        };
        assert_eq!(
            progress_line(&p),
            "2014-04-02 06:00Z  13140/52560 samples (25.0 %)  4380 samples/s  ETA 9 s"
        );
        let start = Progress {
            done: 0,
            total: 0,
            sim_time: None,
            elapsed: Duration::ZERO,
            first: None,
        };
        assert_eq!(
            progress_line(&start),
            "–  0/0 samples (0.0 %)  0 samples/s  ETA ?"
        );
        let end = Progress {
            done: 52560,
            total: 52560,
            sim_time: None,
            elapsed: Duration::from_secs_f64(11.7),
            first: Some((8, Duration::from_secs_f64(1.7))),
        };
        assert!(progress_line(&end).ends_with("samples/s  done in 12 s"));
        let slow = Progress {
            done: 10,
            total: 52560,
            sim_time: None,
            elapsed: Duration::from_secs(10),
            first: None,
        };
        assert!(progress_line(&slow).ends_with("ETA 14:35:50"));
        // From the first message on: 8 samples at 2 s, 4008 at 4 s → 2000 samples/s.
        let steady = Progress {
            done: 4008,
            total: 52560,
            sim_time: None,
            elapsed: Duration::from_secs(4),
            first: Some((8, Duration::from_secs(2))),
        };
        assert!(
            progress_line(&steady).ends_with("(7.6 %)  2000 samples/s  ETA 24 s"),
            "{}",
            progress_line(&steady)
        );
        // Under a second after the first message: the overall average.
        let early = Progress {
            first: Some((8, Duration::from_secs_f64(3.5))),
            ..steady
        };
        assert!(progress_line(&early).ends_with("  1002 samples/s  ETA ?"));
        assert_eq!(format_duration(Duration::from_secs(65)), "1:05");
    }
}
