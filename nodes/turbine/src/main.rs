//! `turbine`: what non-ideal generator torque control costs a wind turbine.
//!
//! A thin command line over `turbine_core`: it parses flags, loads files, calls the core and
//! prints.

mod bag_cmd;
mod launch_cmd;
mod live;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand, ValueEnum};
use turbine_core::faults::FaultScenario;
use turbine_core::monitor::MonitorParams;
use turbine_core::params::Parameters;
use turbine_core::params::file::{ParamsFile, parse_value_text};
use turbine_core::study::closed_loop::{Extensions, run_extended_study, wind_model_name};
use turbine_core::study::report::{Report, ScenarioInfo, compare_measured};
use turbine_core::wind::{ReadOptions, Series};
use turbine_core::{Method, Turbine, TurbineParams, run_study};

#[derive(Parser)]
#[command(
    name = "turbine",
    version,
    about = "What non-ideal generator torque control (m_M = γ·m_ref) costs a wind turbine in energy and money",
    long_about = "Implements Hackl & Schechner, \"Non-ideal torque control of wind turbine systems: \
Impacts on annual energy production\": the regime controller, the generator plant with torque \
deviation factor γ and the energy accounting, run on real 10-min wind data."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the paper's annual-energy study (Table II) on a wind series, in-process.
    Study(Box<StudyArgs>),
    /// Print every model parameter with its default and description, as a ROS 2 parameters file.
    Params,
    /// Run a ROS 2 YAML launch file without ROS: each node its own process.
    Launch(LaunchArgs),
    /// A running node's parameters, through its parameter services (like `ros2 param`).
    #[command(subcommand)]
    Param(ParamCommand),
    /// The ROS topics in the graph with their types (like `ros2 topic list -t`).
    Topics(live::TopicsArgs),
    /// The ROS nodes in the graph (like `ros2 node list`).
    Nodes(live::NodesArgs),
    /// Print a topic's messages as YAML documents or CSV lines (like `ros2 topic echo`).
    Echo(live::EchoArgs),
    /// Record topics into a rosbag2 bag, metadata.yaml + MCAP (like `ros2 bag record`).
    Record(bag_cmd::RecordArgs),
    /// Recompute Table II from a recorded bag; figures (PNG, SVG), JSON and CSV on request.
    Report(Box<bag_cmd::ReportArgs>),
    /// Bag maintenance: `info`, `reindex` (like `ros2 bag`).
    #[command(subcommand)]
    Bag(bag_cmd::BagCommand),
    /// SROS2 keystores and enclaves for DDS Security (like `ros2 security`).
    #[command(subcommand)]
    Security(SecurityCommand),
}

/// `turbine security …`.
#[derive(Subcommand)]
enum SecurityCommand {
    /// Create a keystore: its CA, and the domain's governance signed by it (like `ros2
    /// security create_keystore`).
    CreateKeystore {
        /// The keystore directory (created; an existing keystore is not overwritten).
        dir: std::path::PathBuf,
    },
    /// Create an enclave in a keystore: key, certificate and signed permissions of one node
    /// (like `ros2 security create_enclave`). A node's enclave is its fully qualified name; its
    /// permissions allow exactly the topics that node uses (an enclave that names no node of
    /// ours, e.g. /echo, gets a tool's: read everything, publish none of a study's topics).
    CreateEnclave {
        /// The keystore directory.
        dir: std::path::PathBuf,
        /// The enclave, e.g. /turbine/generator_plant.
        enclave: String,
        /// The executables whose topics it is granted (a container's nodes share one
        /// participant, hence one enclave), e.g. generator_plant,regime_controller. Default:
        /// the node the enclave's last name is.
        #[arg(long, value_delimiter = ',')]
        nodes: Vec<String>,
    },
}

#[cfg(not(feature = "security"))]
fn security(_: &SecurityCommand) -> anyhow::Result<()> {
    anyhow::bail!(
        "this build has no DDS Security: build with `cargo build --release --features turbine/security` (OpenSSL's headers needed)"
    )
}

#[cfg(feature = "security")]
fn security(command: &SecurityCommand) -> anyhow::Result<()> {
    use turbine_ros::security::keystore;
    match command {
        SecurityCommand::CreateKeystore { dir } => {
            keystore::create_keystore(dir)?;
            println!("keystore created in {}", dir.display());
        }
        SecurityCommand::CreateEnclave {
            dir,
            enclave,
            nodes,
        } => {
            let (grant, granted) = turbine_nodes::plugins::grant_for(enclave, nodes)
                .map_err(|e| anyhow::anyhow!("--nodes: {e}"))?;
            let at = keystore::create_enclave(dir, enclave, &grant)?;
            let whose = if granted.is_empty() {
                "a tool's permissions: subscribe everything, publish none of a study's topics"
                    .to_string()
            } else {
                format!("the topics of {}", granted.join(", "))
            };
            println!("enclave {enclave} created in {} ({whose})", at.display());
        }
    }
    Ok(())
}

#[derive(Subcommand)]
enum ParamCommand {
    /// List the parameters a node declares (like `ros2 param list NODE`).
    List {
        /// Fully qualified node name, e.g. /gamma_0_9/generator_plant.
        node: String,
        /// Seconds to wait for the node.
        #[arg(long, default_value = "10")]
        timeout: f64,
    },
    /// Print parameter values (like `ros2 param get NODE NAME`).
    Get {
        /// Fully qualified node name.
        node: String,
        /// Parameter names.
        #[arg(required = true)]
        names: Vec<String>,
        /// Seconds to wait for the node.
        #[arg(long, default_value = "10")]
        timeout: f64,
    },
    /// Describe parameters: type, description, constraints (like `ros2 param describe NODE
    /// NAME`).
    Describe {
        /// Fully qualified node name.
        node: String,
        /// Parameter names.
        #[arg(required = true)]
        names: Vec<String>,
        /// Seconds to wait for the node.
        #[arg(long, default_value = "10")]
        timeout: f64,
    },
    /// Set a parameter (like `ros2 param set NODE NAME VALUE`; the value is YAML, as for `-p`).
    /// Our nodes read their parameters at start-up and refuse a change with the reason.
    Set {
        /// Fully qualified node name.
        node: String,
        /// Parameter name.
        name: String,
        /// The value (`0.9`, `true`, `dynamic`, `[1, 2]`).
        value: String,
        /// Seconds to wait for the node.
        #[arg(long, default_value = "10")]
        timeout: f64,
    },
}

#[derive(Args)]
struct LaunchArgs {
    /// The launch file (e.g. launch_configs/paper_study.launch.yaml).
    file: PathBuf,
    /// Launch arguments, `name:=value` (e.g. `gamma:=0.9 method:=dynamic report:=out.json`).
    #[arg(value_name = "NAME:=VALUE")]
    args: Vec<String>,
    /// Print the processes and their command lines instead of starting them.
    #[arg(long)]
    dry_run: bool,
    /// No progress line. (It follows /study_progress, is drawn only when standard error is a
    /// terminal, and makes the launcher one more DDS participant.)
    #[arg(long, short)]
    quiet: bool,
    /// Progress display: `auto` (a bar when standard error is a terminal), `always` (plain
    /// progress lines when it is not), `never`.
    #[arg(long, value_enum, default_value = "auto", hide = true)]
    progress: launch_cmd::ProgressMode,
}

#[derive(Clone, Copy, ValueEnum)]
enum MethodArg {
    /// Eqs. (16)–(19): each valid sample's steady-state power × its duration.
    SteadyState,
    /// The closed loop (6)+(7) integrated through the series.
    Dynamic,
}

#[derive(Args)]
// The field docs are the `--help` texts: `[s]`, `[W]` are units, not links.
#[allow(rustdoc::broken_intra_doc_links)]
struct StudyArgs {
    /// Wind file (delimited text with a header). Default: the bundled La Haute Borne 2014 data.
    #[arg(long, value_name = "FILE")]
    wind: Option<PathBuf>,
    /// Name of the time column (ISO-8601 or Unix seconds). Detected when unambiguous.
    #[arg(long, value_name = "C")]
    time_column: Option<String>,
    /// Name of the wind-speed column [m/s]. Detected when unambiguous.
    #[arg(long, value_name = "C")]
    speed_column: Option<String>,
    /// Cell texts meaning "missing", comma-separated (replaces the default `,NaN,NA,-999,-9999`;
    /// an empty cell is always missing).
    #[arg(long, value_name = "LIST")]
    missing: Option<String>,
    /// Count invalid values (negative, > 100 m/s, text) as missing instead of failing.
    #[arg(long)]
    invalid_as_missing: bool,
    /// Torque deviation factors γ, comma-separated. Losses are taken against γ = 1.
    #[arg(
        long,
        value_name = "LIST",
        default_value = "1.0,0.9,0.8,0.7",
        value_delimiter = ','
    )]
    gamma: Vec<f64>,
    /// How energy is computed.
    #[arg(long, value_enum, default_value = "steady-state")]
    method: MethodArg,
    /// ROS 2 parameters file (`/**:` or node keys with `ros__parameters:`).
    #[arg(long, value_name = "FILE.yaml")]
    params: Option<PathBuf>,
    /// Node whose sections of the parameters file apply (wildcard sections always do).
    #[arg(long, value_name = "NAME", default_value = "/turbine_study")]
    node: String,
    /// Set one parameter, as `name:=value` (or `name=value`); repeatable; after --params.
    #[arg(short = 'p', long = "param", value_name = "NAME:=VALUE")]
    param: Vec<String>,
    /// Nominal power p_T,nom [W], or `cp` for c*_P,opt·p_W(v_nom) (no power jump at v_nom).
    #[arg(long, value_name = "W|cp")]
    p_nom: Option<String>,
    /// Measured turbine power (delimited text with a header, unit from the column name: kW, MW,
    /// else W), compared with the model at γ = 1. `bundled` = La Haute Borne 2014.
    #[arg(long, value_name = "FILE")]
    measured: Option<PathBuf>,
    /// Name of the measured power column. Detected when unambiguous.
    #[arg(long, value_name = "C")]
    measured_column: Option<String>,
    /// Fault scenario (YAML: torque scale steps/ramps, offsets, thermal drift; sensor and
    /// power-meter errors; command delay and loss). See the README's "Fault scenarios".
    #[arg(long, value_name = "FILE")]
    faults: Option<PathBuf>,
    /// The controller divides its torque reference by the torque monitor's γ̂ (limited to
    /// `max_torque_pu`); the report shows what comes back.
    #[arg(long)]
    compensate: bool,
    /// Run without the torque monitor (the paper's study alone).
    #[arg(long, conflicts_with = "compensate")]
    no_monitor: bool,
    /// Turbulence intensity of a Kaimal (IEC 61400-1) wind synthesised at the control period
    /// around each 10-min mean (dynamic method; 0: the paper's held means).
    #[arg(long, value_name = "TI", default_value = "0")]
    turbulence_intensity: f64,
    /// Seed of the turbulence.
    #[arg(long, value_name = "N", default_value = "1")]
    turbulence_seed: u64,
    /// Write the JSON report here (`-` for standard output).
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Write the figures (PNG and SVG, 1200x800) into this directory: Fig. 4, 6b, 6c, 7; Fig. 6a
    /// for the steady-state method without faults; Fig. 8 (the torque monitor and the energy
    /// recovered) unless --no-monitor.
    #[arg(long, value_name = "DIR")]
    figures: Option<PathBuf>,
    /// Print no table.
    #[arg(long, short)]
    quiet: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Study(args) => study(*args),
        Command::Params => {
            print!(
                "{}",
                turbine_core::params::file::to_params_file(&TurbineParams::default())
            );
            Ok(())
        }
        Command::Launch(a) => launch_cmd::run(
            &a.file,
            &a.args,
            &launch_cmd::Options {
                dry_run: a.dry_run,
                quiet: a.quiet,
                progress: a.progress,
            },
        ),
        Command::Param(p) => param(p),
        Command::Topics(a) => live::topics(&a),
        Command::Nodes(a) => live::nodes(&a),
        Command::Echo(a) => live::echo(&a),
        Command::Record(a) => bag_cmd::record(&a),
        Command::Report(a) => bag_cmd::report(&a),
        Command::Bag(c) => bag_cmd::bag(&c),
        Command::Security(c) => security(&c),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Applies the parameters file, `-p` overrides and `--p-nom` to the defaults: the model's and
/// the torque monitor's parameters.
fn turbine_params(args: &StudyArgs) -> Result<(TurbineParams, MonitorParams)> {
    let mut params = TurbineParams::default();
    let mut monitor = MonitorParams::default();
    if let Some(path) = &args.params {
        let file = ParamsFile::read(path)?;
        file.apply_all(
            &mut [&mut params, &mut monitor],
            &args.node,
            turbine_core::ROS_STANDARD_PARAMS,
        )?;
    }
    for item in &args.param {
        let (name, value) = item
            .split_once(":=")
            .or_else(|| item.split_once('='))
            .with_context(|| format!("-p `{item}`: expected NAME:=VALUE"))?;
        let value = parse_value_text(name, value)?;
        if !monitor
            .set(name, &value)
            .with_context(|| format!("-p `{item}`"))?
        {
            params
                .set_known(name, &value)
                .with_context(|| format!("-p `{item}`"))?;
        }
    }
    monitor.validate()?;
    match args.p_nom.as_deref() {
        None => {}
        Some("cp") => params.rated_power_from_cp = true,
        Some(w) => {
            params.rated_power = w
                .parse()
                .with_context(|| format!("--p-nom `{w}`: expected watts or `cp`"))?;
            params.rated_power_from_cp = false;
        }
    }
    Ok((params, monitor))
}

fn read_series(
    path: Option<&Path>,
    bundled: (&str, &str),
    options: &ReadOptions,
) -> Result<Series> {
    Ok(match path {
        Some(p) if p != Path::new("bundled") => Series::read(p, options)?,
        _ => Series::parse(bundled.1, bundled.0, options)?,
    })
}

fn study(args: StudyArgs) -> Result<()> {
    let (params, monitor) = turbine_params(&args)?;
    let turbine = Turbine::new(params)?;
    let mut options = ReadOptions::wind();
    options.time_column = args.time_column.clone();
    options.value_column = args.speed_column.clone();
    options.invalid_as_missing = args.invalid_as_missing;
    if let Some(list) = &args.missing {
        options.missing_tokens = std::iter::once(String::new())
            .chain(list.split(',').map(|t| t.trim().to_string()))
            .collect();
    }
    let wind = read_series(
        args.wind.as_deref(),
        (
            turbine_core::data::DEFAULT_WIND_NAME,
            turbine_core::data::DEFAULT_WIND,
        ),
        &options,
    )?;
    if args.gamma.iter().any(|g| !g.is_finite() || *g <= 0.0) {
        bail!(
            "--gamma: every γ must be finite and > 0, got {:?}",
            args.gamma
        );
    }
    let method = match args.method {
        MethodArg::SteadyState => Method::SteadyState,
        MethodArg::Dynamic => Method::Dynamic,
    };
    let scenario = match &args.faults {
        Some(path) => {
            let s = FaultScenario::load(path)?;
            s.validate_for(&wind, &turbine, &args.gamma)?;
            s
        }
        None => FaultScenario::default(),
    };
    if !(args.turbulence_intensity >= 0.0 && args.turbulence_intensity <= 1.0) {
        bail!(
            "--turbulence-intensity must be between 0 and 1, got {}",
            args.turbulence_intensity
        );
    }
    if args.turbulence_intensity > 0.0 && method != Method::Dynamic {
        bail!(
            "--turbulence-intensity needs --method dynamic (the steady-state method has no control period)"
        );
    }
    let ext = Extensions {
        scenario,
        monitor: (!args.no_monitor).then_some(monitor),
        compensate: args.compensate,
        turbulence_intensity: args.turbulence_intensity,
        turbulence_seed: args.turbulence_seed,
    };
    let mut extended_study = None;
    let mut report = if args.no_monitor && ext.is_paper() {
        let study = run_study(&turbine, &wind, &args.gamma, method)?;
        Report::new(&turbine, &wind, &study)
    } else {
        let extended = run_extended_study(&turbine, &wind, &args.gamma, method, &ext)?;
        let report = extended.report(&turbine, &wind, scenario_info(args.faults.as_deref(), &ext));
        extended_study = Some(extended);
        report
    };
    if let Some(path) = &args.measured {
        let mut options = ReadOptions::power();
        options.value_column = args.measured_column.clone();
        let power = read_series(
            Some(path),
            (
                turbine_core::data::DEFAULT_POWER_NAME,
                turbine_core::data::DEFAULT_POWER,
            ),
            &options,
        )?;
        report.measured = Some(compare_measured(&turbine, &wind, &power));
    }
    if !args.quiet {
        print!("{}", report.table());
    }
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&report)?;
        if path == Path::new("-") {
            println!("{text}");
        } else {
            std::fs::write(path, text + "\n")
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
    }
    if let Some(dir) = &args.figures {
        // Fig. 6a's powers are the steady-state ones: only for that method, without faults.
        let series = (method == Method::SteadyState && ext.scenario.is_static())
            .then(|| turbine_plots::RunSeries::steady_state(&turbine, &wind, &args.gamma))
            .transpose()?;
        // Fig. 8 from the runs as operated (compensated when asked for), with the monitor only.
        let monitors = extended_study
            .as_ref()
            .filter(|_| !args.no_monitor)
            .map(turbine_plots::MonitorRuns::of);
        let files = turbine_plots::render_figure_set(
            &report,
            &turbine,
            series.as_ref(),
            monitors.as_ref(),
            dir,
            turbine_plots::DEFAULT_SIZE,
            &turbine_plots::Format::ALL,
        )?;
        if !args.quiet {
            for f in files {
                eprintln!("wrote {}", f.path.display());
            }
        }
    }
    Ok(())
}

/// What the report says of the scenario.
fn scenario_info(faults: Option<&Path>, ext: &Extensions) -> ScenarioInfo {
    ScenarioInfo {
        faults: faults.map(|p| p.display().to_string()),
        seed: ext.scenario.seed,
        compensate: ext.compensate,
        wind_model: wind_model_name(ext.turbulence_intensity).to_string(),
        turbulence_intensity: ext.turbulence_intensity,
        turbulence_seed: ext.turbulence_seed,
    }
}

/// How `ros2 param get` prints a value.
fn value_text(value: &ros2_client::parameters::ParameterValue) -> String {
    use ros2_client::parameters::ParameterValue as V;
    match value {
        V::NotSet => "Parameter not set.".to_string(),
        V::Boolean(b) => format!("Boolean value is: {b}"),
        V::Integer(i) => format!("Integer value is: {i}"),
        V::Double(d) => format!("Double value is: {d:?}"),
        V::String(s) => format!("String value is: {s}"),
        V::ByteArray(v) => format!("Byte values are: {v:?}"),
        V::BooleanArray(v) => format!("Boolean values are: {v:?}"),
        V::IntegerArray(v) => format!("Integer values are: {v:?}"),
        V::DoubleArray(v) => format!("Double values are: {v:?}"),
        V::StringArray(v) => format!("String values are: {v:?}"),
    }
}

/// How `ros2 param describe` names a type (`rcl_interfaces/msg/ParameterType`); `None` for
/// `NOT_SET`, an undeclared parameter.
fn parameter_type_name(code: u8) -> Option<&'static str> {
    use ros2_client::parameters::raw::ParameterType as T;
    Some(match code {
        T::BOOL => "boolean",
        T::INTEGER => "integer",
        T::DOUBLE => "double",
        T::STRING => "string",
        T::BYTE_ARRAY => "byte array",
        T::BOOL_ARRAY => "boolean array",
        T::INTEGER_ARRAY => "integer array",
        T::DOUBLE_ARRAY => "double array",
        T::STRING_ARRAY => "string array",
        _ => return None,
    })
}

impl ParamCommand {
    /// `--timeout`, which every subcommand has.
    fn timeout(&self) -> Result<std::time::Duration> {
        let (ParamCommand::List { timeout, .. }
        | ParamCommand::Get { timeout, .. }
        | ParamCommand::Describe { timeout, .. }
        | ParamCommand::Set { timeout, .. }) = self;
        std::time::Duration::try_from_secs_f64(*timeout).context("--timeout: seconds expected")
    }
}

fn param(cmd: ParamCommand) -> Result<()> {
    use ros2_client::parameters::ParameterValue as V;
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    runtime.block_on(async {
        let mut tool = turbine_ros::tools::ToolNode::start("turbine_param")?;
        let timeout = cmd.timeout()?;
        match cmd {
            ParamCommand::List { node, .. } => {
                for name in tool.list_parameters(&node, timeout).await? {
                    println!("  {name}");
                }
            }
            ParamCommand::Get { node, names, .. } => {
                let values = tool.get_parameters(&node, &names, timeout).await?;
                for (name, value) in names.iter().zip(values) {
                    if value == V::NotSet {
                        bail!("{node}: parameter `{name}` is not set");
                    }
                    println!("{name}: {}", value_text(&value));
                }
            }
            ParamCommand::Describe { node, names, .. } => {
                let descriptors = tool.describe_parameters(&node, &names, timeout).await?;
                for d in descriptors {
                    let Some(type_name) = parameter_type_name(d.r#type) else {
                        bail!("{node}: parameter `{}` is not declared", d.name);
                    };
                    println!("Parameter name: {}", d.name);
                    println!("  Type: {type_name}");
                    println!("  Description: {}", d.description);
                    println!("  Constraints:");
                    if d.read_only {
                        println!("    Read only: true");
                    }
                    if !d.additional_constraints.is_empty() {
                        println!("    {}", d.additional_constraints);
                    }
                }
            }
            ParamCommand::Set {
                node, name, value, ..
            } => {
                let parsed = turbine_core::params::file::parse_value_text(&name, &value)?;
                let value = turbine_ros::node::to_ros_value(&parsed);
                match tool.set_parameter(&node, &name, value, timeout).await? {
                    Ok(()) => println!("Set parameter successful"),
                    Err(reason) => bail!("{node}: setting parameter failed: {reason}"),
                }
            }
        }
        Ok(())
    })
}
