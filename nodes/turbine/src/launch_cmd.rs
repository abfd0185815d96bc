//! `turbine launch FILE [name:=value …]`: runs a ROS 2 YAML launch file without ROS installed.
//! Each node is its own process, started with the command line `ros2 launch` would give it; its
//! output is forwarded with a `[name]` prefix. The launch ends when every process has exited
//! successfully, on Ctrl-C, or — with a non-zero exit naming it — when any process fails.

use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use turbine_ros::launch::{Executable, LaunchPlan, ProcessSpec, load, parse_launch_args};

/// How long processes get to stop after SIGINT before they are killed.
const GRACE: Duration = Duration::from_secs(3);

/// Resolves `$(find-pkg-share pkg)` from `AMENT_PREFIX_PATH` (`<prefix>/share/<pkg>`), as
/// ament does.
fn find_pkg_share(pkg: &str) -> Option<PathBuf> {
    let paths = std::env::var_os("AMENT_PREFIX_PATH")?;
    std::env::split_paths(&paths)
        .map(|p| p.join("share").join(pkg))
        .find(|p| p.is_dir())
}

/// Finds a node's executable: a path, `<prefix>/lib/<pkg>/<exec>` on `AMENT_PREFIX_PATH`, the
/// directory of this `turbine` binary (cargo's target directory), then `PATH`.
fn find_executable(pkg: Option<&str>, exec: &str) -> Result<PathBuf> {
    if exec.contains('/') {
        return Ok(PathBuf::from(exec));
    }
    let mut candidates = Vec::new();
    if let (Some(pkg), Some(paths)) = (pkg, std::env::var_os("AMENT_PREFIX_PATH")) {
        candidates
            .extend(std::env::split_paths(&paths).map(|p| p.join("lib").join(pkg).join(exec)));
    }
    if let Some(dir) = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(Path::to_path_buf))
    {
        candidates.push(dir.join(exec));
    }
    if let Some(paths) = std::env::var_os("PATH") {
        candidates.extend(std::env::split_paths(&paths).map(|p| p.join(exec)));
    }
    candidates
        .into_iter()
        .find(|c| c.is_file())
        .with_context(|| {
            format!(
                "executable `{exec}`{} not found (build it with `cargo build --release -p turbine_nodes`)",
                pkg.map(|p| format!(" of package `{p}`")).unwrap_or_default()
            )
        })
}

/// A started process.
struct Running {
    label: String,
    child: Child,
    status: Option<ExitStatus>,
}

fn forward(reader: impl Read + Send + 'static, label: String, to_stderr: bool) {
    std::thread::spawn(move || {
        for line in BufReader::new(reader).lines() {
            let Ok(line) = line else { break };
            if to_stderr {
                let _ = writeln!(std::io::stderr(), "[{label}] {line}");
            } else {
                let _ = writeln!(std::io::stdout(), "[{label}] {line}");
            }
        }
    });
}

fn start(spec: &ProcessSpec, params_dir: &Path, index: usize) -> Result<Running> {
    let (program, mut argv) = match &spec.executable {
        Executable::Node { pkg, exec } => {
            (find_executable(pkg.as_deref(), exec)?, spec.args.clone())
        }
        Executable::Command(cmd) => (find_executable(None, &cmd[0])?, cmd[1..].to_vec()),
    };
    let params_file = match spec.params_yaml() {
        Some(yaml) => {
            let f = params_dir.join(format!("launch_params_{index}.yaml"));
            std::fs::write(&f, yaml).with_context(|| format!("writing {}", f.display()))?;
            Some(f)
        }
        None => None,
    };
    argv.extend(spec.ros_arguments(params_file.as_deref()));
    let mut child = Command::new(&program)
        .args(&argv)
        .envs(spec.env.iter().cloned())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .with_context(|| format!("starting `{}` ({})", spec.label, program.display()))?;
    if let Some(out) = child.stdout.take() {
        forward(out, spec.label.clone(), false);
    }
    if let Some(err) = child.stderr.take() {
        forward(err, spec.label.clone(), true);
    }
    println!(
        "[launch] started {} (pid {}): {} {}",
        spec.label,
        child.id(),
        program.display(),
        argv.join(" ")
    );
    Ok(Running {
        label: spec.label.clone(),
        child,
        status: None,
    })
}

fn signal_all(running: &mut [Running], sig: Signal) {
    for r in running.iter_mut().filter(|r| r.status.is_none()) {
        let _ = kill(Pid::from_raw(r.child.id() as i32), sig);
    }
}

fn stop_all(running: &mut [Running]) {
    signal_all(running, Signal::SIGINT);
    let deadline = Instant::now() + GRACE;
    while Instant::now() < deadline && running.iter().any(|r| r.status.is_none()) {
        for r in running.iter_mut().filter(|r| r.status.is_none()) {
            r.status = r.child.try_wait().ok().flatten();
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    for r in running.iter_mut().filter(|r| r.status.is_none()) {
        let _ = r.child.kill();
        r.status = r.child.wait().ok();
    }
}

fn describe(status: &ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit code {c}"),
        (None, Some(s)) => format!(
            "signal {}",
            Signal::try_from(s)
                .map(|s| s.as_str().to_string())
                .unwrap_or_else(|_| s.to_string())
        ),
        _ => status.to_string(),
    }
}

/// Loads a launch file and prints what it would run.
pub fn plan(file: &Path, args: &[String]) -> Result<LaunchPlan> {
    let args = parse_launch_args(args).map_err(anyhow::Error::msg)?;
    Ok(load(file, &args, &find_pkg_share)?)
}

/// Runs a launch file to the end.
pub fn run(file: &Path, args: &[String], dry_run: bool) -> Result<()> {
    let plan = plan(file, args)?;
    if plan.processes.is_empty() {
        bail!("{}: nothing to launch", file.display());
    }
    if dry_run {
        for (i, p) in plan.processes.iter().enumerate() {
            let yaml = p.params_yaml();
            let argv = p.ros_arguments(yaml.as_ref().map(|_| Path::new("<params>")));
            println!(
                "{} {:?} {} {}",
                p.label,
                p.executable,
                p.args.join(" "),
                argv.join(" ")
            );
            if let Some(y) = yaml {
                println!(
                    "  <params> of process {i}:\n{}",
                    y.trim_end().replace('\n', "\n    ")
                );
            }
        }
        return Ok(());
    }
    let interrupted = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupted.clone();
        ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
            .context("installing the Ctrl-C handler")?;
    }
    let params_dir = tempfile::Builder::new()
        .prefix("turbine_launch_")
        .tempdir()
        .context("creating a directory for the launch parameters")?;
    let mut running: Vec<Running> = Vec::new();
    for (i, spec) in plan.processes.iter().enumerate() {
        match start(spec, params_dir.path(), i) {
            Ok(r) => running.push(r),
            Err(e) => {
                stop_all(&mut running);
                return Err(e);
            }
        }
    }
    loop {
        if interrupted.load(Ordering::SeqCst) {
            eprintln!("[launch] interrupted: stopping every process");
            stop_all(&mut running);
            bail!("interrupted");
        }
        for i in 0..running.len() {
            if running[i].status.is_some() {
                continue;
            }
            let Some(status) = running[i]
                .child
                .try_wait()
                .context("waiting for a process")?
            else {
                continue;
            };
            running[i].status = Some(status);
            if !status.success() {
                let label = running[i].label.clone();
                eprintln!(
                    "[launch] process {label} died ({}): stopping the others",
                    describe(&status)
                );
                stop_all(&mut running);
                bail!(
                    "process {label} died ({}); the run is incomplete",
                    describe(&status)
                );
            }
            println!("[launch] {} finished", running[i].label);
        }
        if running.iter().all(|r| r.status.is_some()) {
            println!("[launch] all {} processes finished", running.len());
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}
