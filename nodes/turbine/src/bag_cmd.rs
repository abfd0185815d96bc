//! `turbine record` (like `ros2 bag record`: runs the `bag_recorder` node), `turbine report BAG`
//! (Table II, figures and CSV recomputed from a recorded run) and `turbine bag …` (like
//! `ros2 bag info` / `ros2 bag reindex`).

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use turbine_bag::{Bag, RecordedRun};
use turbine_core::params::file::ParamsFile;

/// `turbine record`.
#[derive(Args)]
pub struct RecordArgs {
    /// The bag directory to create (must not exist, or be empty).
    #[arg(short, long, value_name = "DIR")]
    pub output: PathBuf,
    /// Topics to record. None (and no --all): the study's topics of --turbines.
    #[arg(value_name = "TOPIC", conflicts_with = "all")]
    pub topics: Vec<String>,
    /// Record every topic of a known type, as it appears.
    #[arg(short, long)]
    pub all: bool,
    /// Turbine namespaces of the study (their plants wait for the recorder when launched with
    /// `record:=DIR`); default: the paper study's four.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "/gamma_1_0,/gamma_0_9,/gamma_0_8,/gamma_0_7"
    )]
    pub turbines: Vec<String>,
    /// metadata.yaml version: 9 (Jazzy and later) or 5 (Humble).
    #[arg(long, default_value = "9", value_parser = ["9", "5"])]
    pub storage_version: String,
    /// Keep recording after the study reports completion (stop with Ctrl-C).
    #[arg(long)]
    pub no_stop_on_complete: bool,
}

/// `turbine bag …`.
#[derive(Subcommand)]
pub enum BagCommand {
    /// Rebuild a bag whose recorder never finished it (killed, power lost): every complete
    /// record of its MCAP file is kept, the file gets its summary again and metadata.yaml is
    /// regenerated (like `ros2 bag reindex`).
    Reindex {
        /// The bag directory.
        dir: PathBuf,
        /// metadata.yaml version: 9 (Jazzy and later) or 5 (Humble); default: as the bag's
        /// writer recorded it.
        #[arg(long, value_parser = ["9", "5"])]
        storage_version: Option<String>,
    },
    /// Print a bag's metadata: files, duration, topics with types and counts, custom data
    /// (like `ros2 bag info`).
    Info {
        /// The bag: a rosbag2 directory or an .mcap file.
        bag: PathBuf,
    },
}

/// Runs `turbine bag …`.
pub fn bag(c: &BagCommand) -> Result<()> {
    match c {
        BagCommand::Reindex {
            dir,
            storage_version,
        } => {
            let version = storage_version
                .as_deref()
                .map(|v| {
                    v.parse()
                        .ok()
                        .and_then(turbine_bag::MetadataVersion::from_number)
                })
                .map(|v| v.context("--storage-version must be 9 or 5"))
                .transpose()?;
            let r = turbine_bag::reindex(dir, version)?;
            for (file, torn) in &r.rewritten {
                match torn {
                    Some(why) => println!(
                        "{file}: had no summary; rewritten with every complete record (the torn tail ended: {why})"
                    ),
                    None => println!("{file}: had no summary; rewritten with every record"),
                }
            }
            println!(
                "{}: metadata.yaml written: {} messages on {} topics",
                dir.display(),
                r.metadata.message_count,
                r.metadata.topics.len()
            );
            Ok(())
        }
        BagCommand::Info { bag } => {
            let b = Bag::open(bag)?;
            print!("{}", info(bag, b.metadata()));
            Ok(())
        }
    }
}

/// `ros2 bag info`'s summary of a bag.
fn info(path: &Path, m: &turbine_bag::BagMetadata) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let secs = |ns: u64| ns as f64 / 1e9;
    let _ = writeln!(s, "Bag:               {}", path.display());
    let _ = writeln!(s, "Files:             {}", m.relative_file_paths.join(", "));
    let _ = writeln!(s, "Storage id:        {}", m.storage_identifier);
    let _ = writeln!(s, "ROS distro:        {}", m.ros_distro);
    let _ = writeln!(s, "Metadata version:  {}", m.version);
    let _ = writeln!(s, "Duration:          {:.9}s", secs(m.duration_ns));
    let _ = writeln!(s, "Start:             {:.9}", secs(m.starting_time_ns));
    let _ = writeln!(
        s,
        "End:               {:.9}",
        secs(m.starting_time_ns + m.duration_ns)
    );
    let _ = writeln!(s, "Messages:          {}", m.message_count);
    let _ = writeln!(s, "Topic information:");
    for t in &m.topics {
        let _ = writeln!(
            s,
            "  Topic: {} | Type: {} | Count: {} | Serialization Format: {}",
            t.name, t.type_name, t.message_count, t.serialization_format
        );
    }
    if !m.custom_data.is_empty() {
        let _ = writeln!(s, "Custom data:");
        for (k, v) in &m.custom_data {
            let first = v.lines().next().unwrap_or("");
            let more = if v.lines().count() > 1 { " …" } else { "" };
            let _ = writeln!(s, "  {k}: {first}{more}");
        }
    }
    s
}

/// `turbine report`.
#[derive(Args)]
pub struct ReportArgs {
    /// The bag: a rosbag2 directory (metadata.yaml + MCAP) or an .mcap file.
    pub bag: PathBuf,
    /// Write the figures (Fig. 4, 6a, 6b, 6c, 7; PNG and SVG) into this directory.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Write the JSON report (the `turbine study --json` format) here (`-`: standard output).
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Write the time series (one row per sample and turbine) as CSV here (`-`: standard
    /// output).
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// A ROS 2 parameters file applied over the parameters the bag recorded (or the defaults,
    /// for a bag from another recorder).
    #[arg(long, value_name = "FILE.yaml")]
    pub params_file: Option<PathBuf>,
    /// Figure size in pixels, WIDTHxHEIGHT.
    #[arg(long, default_value = "1200x800", value_parser = parse_size)]
    pub size: (u32, u32),
    /// Print no table.
    #[arg(long, short)]
    pub quiet: bool,
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once('x')
        .ok_or_else(|| format!("`{s}`: expected WIDTHxHEIGHT, e.g. 1200x800"))?;
    let num = |v: &str| {
        v.parse::<u32>()
            .ok()
            .filter(|n| (200..=8000).contains(n))
            .ok_or_else(|| format!("`{s}`: width and height must be 200..=8000 pixels"))
    };
    Ok((num(w)?, num(h)?))
}

/// A ROS parameter list value for `-p name:=[a,b]`.
fn list(items: &[String]) -> String {
    format!("[{}]", items.join(","))
}

/// Runs the `bag_recorder` node in this process (exec): Ctrl-C or SIGTERM finish the bag.
pub fn record(a: &RecordArgs) -> Result<()> {
    let exe = crate::launch_cmd::find_executable(Some("turbine_nodes"), "bag_recorder")?;
    let mut cmd = Command::new(exe);
    cmd.args(["--ros-args", "-r", "__node:=turbine_record"])
        .args(["-p", &format!("output:={}", a.output.display())])
        .args(["-p", &format!("storage_version:={}", a.storage_version)])
        .args(["-p", &format!("all:={}", a.all)])
        .args([
            "-p",
            &format!("stop_on_complete:={}", !a.no_stop_on_complete),
        ])
        .args(["-p", &format!("turbines:={}", list(&a.turbines))]);
    if !a.topics.is_empty() {
        cmd.args(["-p", &format!("topics:={}", list(&a.topics))]);
    }
    // This process becomes the recorder (as `ros2 bag record` is one process): every signal
    // sent to it — Ctrl-C, SIGTERM, also SIGKILL — reaches the recorder itself.
    let e = cmd.exec();
    Err(anyhow::Error::new(e).context("starting bag_recorder"))
}

fn write_out(path: &Path, text: &[u8]) -> Result<()> {
    if path == Path::new("-") {
        use std::io::Write;
        std::io::stdout().write_all(text)?;
        Ok(())
    } else {
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
    }
}

/// Reads the bag, recomputes the study and writes what was asked.
pub fn report(a: &ReportArgs) -> Result<()> {
    if a.json.is_none() && a.csv.is_none() && a.out.is_none() && a.quiet {
        bail!("nothing to do: --quiet without --json, --csv or --out");
    }
    let bag = Bag::open(&a.bag)?;
    let overrides = a.params_file.as_deref().map(ParamsFile::read).transpose()?;
    let run = RecordedRun::read(&bag, overrides.as_ref())?;
    let report = run.report()?;
    if !a.quiet
        && a.json.as_deref() != Some(Path::new("-"))
        && a.csv.as_deref() != Some(Path::new("-"))
    {
        println!(
            "{}: {} wind samples, {} turbine(s), method {}, recorded over {:.1} s",
            a.bag.display(),
            run.wind.len(),
            run.turbines.len(),
            run.method.as_str(),
            run.recorded_s
        );
        print!("{}", report.table());
    }
    if let Some(path) = &a.json {
        let text = serde_json::to_string_pretty(&report)? + "\n";
        write_out(path, text.as_bytes())?;
    }
    if let Some(path) = &a.csv {
        let mut buf = Vec::new();
        run.write_csv(&mut buf)
            .with_context(|| format!("writing the CSV of {}", a.bag.display()))?;
        write_out(path, &buf)?;
    }
    if let Some(dir) = &a.out {
        let turbine = run.turbine()?;
        let series = run_series(&run);
        let files = turbine_plots::render_all(&report, &turbine, Some(&series), dir, a.size)?;
        if !a.quiet {
            for f in files {
                eprintln!("wrote {}", f.display());
            }
        }
    }
    Ok(())
}

/// The recorded time series as the figures take it.
fn run_series(run: &RecordedRun) -> turbine_plots::RunSeries {
    turbine_plots::RunSeries {
        start_unix_s: run
            .wind
            .first()
            .map_or(0.0, |w| w.header.stamp.as_secs_f64()),
        step_s: run.wind.first().map_or(600.0, |w| w.duration),
        wind_speed: run
            .wind
            .iter()
            .map(|w| w.valid.then_some(w.measured_speed))
            .collect(),
        turbines: run
            .turbines
            .iter()
            .map(|t| turbine_plots::TurbineSeries {
                name: t.name.clone(),
                gamma: t
                    .samples
                    .iter()
                    .find(|s| s.valid)
                    .map_or(f64::NAN, |s| s.gamma),
                power_w: run.mean_power(t),
            })
            .collect(),
    }
}
