//! `turbine record` (like `ros2 bag record`: runs the `bag_recorder` node) and `turbine report BAG`
//! (Table II, figures and CSV recomputed from a recorded run).

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use anyhow::{Context, Result, bail};
use clap::Args;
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

/// Runs the `bag_recorder` node in the foreground; Ctrl-C reaches it too and it finishes the bag.
pub fn record(a: &RecordArgs) -> Result<ExitCode> {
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
    // The recorder gets the terminal's Ctrl-C itself; this process only waits for it.
    ctrlc::set_handler(|| {}).context("installing the Ctrl-C handler")?;
    let status = cmd.status().context("starting bag_recorder")?;
    Ok(match status.code() {
        Some(0) => ExitCode::SUCCESS,
        _ => ExitCode::FAILURE,
    })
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
