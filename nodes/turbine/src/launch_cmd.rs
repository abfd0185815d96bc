//! `turbine launch FILE [name:=value …]`: runs a ROS 2 YAML launch file without ROS installed.
//! Each node is its own process, started with the command line `ros2 launch` would give it; its
//! output is forwarded with a `[name]` prefix. A `node_container` is one process too,
//! `turbine_container` with its composable nodes on its command line (`-- --load PLUGIN
//! --ros-args …` per node, instead of launch_ros' calls of the container's `_container/load_node`
//! service), prefixed `[container name]` and supervised like a node. The launch ends when every process has exited
//! successfully, on Ctrl-C, or — with a non-zero exit naming it — when any process fails.
//!
//! Progress: when standard error is a terminal (and not `--quiet`), an indicatif progress line
//! (spinner, simulated time, samples done/total with the percentage, rate and ETA; no drawn bar,
//! so that it fits 80 columns) follows `turbine_msgs/msg/StudyProgress` (the accountant's
//! latched `/study_progress`). Reading it makes the launcher one more DDS participant, so it
//! joins only when the line is actually drawn: a launch from a script, a test or a pipe costs no
//! participant (RustDDS finds about 12 per host over loopback; the paper study has 6, or 10 with
//! `composition:=false`). The
//! launcher's own lines and the nodes' forwarded output are printed with the progress line
//! suspended, so it never garbles them. The hidden `--progress=always` prints the same progress
//! as plain lines on standard error when it is not a terminal.

use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use turbine_ros::discovery::Discovery;
use turbine_ros::launch::{Executable, LaunchPlan, ProcessSpec, load, parse_launch_args};
use turbine_ros::security::{SecurityEnv, Strategy};

use crate::live::{Progress, ProgressEvent, progress_line, watch_study_progress};

/// How long processes get to stop after SIGINT before they are killed.
const GRACE: Duration = Duration::from_secs(3);
/// Interval of the plain progress lines (`--progress=always` without a terminal).
const PROGRESS_LINE_EVERY: Duration = Duration::from_secs(1);

/// When to show the progress.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ProgressMode {
    /// A bar when standard error is a terminal, else nothing.
    Auto,
    /// A bar on a terminal, else plain progress lines on standard error.
    Always,
    /// Never (as `--quiet`).
    Never,
}

/// How to launch.
#[derive(Clone, Copy)]
pub struct Options {
    /// Print the plan instead of running it.
    pub dry_run: bool,
    /// No progress display.
    pub quiet: bool,
    /// When to show the progress.
    pub progress: ProgressMode,
}

/// Where the launcher's and the nodes' lines go: straight to stdout/stderr, or around the
/// progress bar (suspended while a line is written, so that lines and bar never mix).
#[derive(Clone, Default)]
struct Console {
    bar: Option<ProgressBar>,
}

impl Console {
    fn write(&self, to_stderr: bool, line: &str) {
        let write = || {
            if to_stderr {
                let _ = writeln!(std::io::stderr(), "{line}");
            } else {
                let _ = writeln!(std::io::stdout(), "{line}");
            }
        };
        match &self.bar {
            Some(bar) => bar.suspend(write),
            None => write(),
        }
    }

    fn out(&self, line: &str) {
        self.write(false, line);
    }

    fn err(&self, line: &str) {
        self.write(true, line);
    }
}

/// The progress display, fed by the watcher thread.
struct ProgressDisplay {
    bar: Option<ProgressBar>,
    started: Instant,
    last_line: Option<Instant>,
    last: Arc<std::sync::Mutex<Option<String>>>,
    sim_time: Option<f64>,
    first: Option<(u64, Duration)>,
    /// Whether the line of the finished run was printed (plain lines).
    printed_end: bool,
}

impl ProgressDisplay {
    fn on(&mut self, event: ProgressEvent) {
        match event {
            ProgressEvent::Following(topic) => {
                if let Some(bar) = &self.bar {
                    bar.set_message(format!("following {topic}"));
                }
            }
            ProgressEvent::Update {
                done,
                total,
                sim_time,
                complete,
            } => {
                self.sim_time = sim_time.or(self.sim_time);
                let elapsed = self.started.elapsed();
                let first = *self.first.get_or_insert((done, elapsed));
                let line = progress_line(&Progress {
                    done,
                    total,
                    sim_time: self.sim_time,
                    elapsed,
                    first: Some(first),
                });
                if let Ok(mut last) = self.last.lock() {
                    *last = Some(line.clone());
                }
                match &self.bar {
                    Some(bar) => {
                        bar.set_length(total);
                        bar.set_position(done);
                        bar.set_message(line);
                    }
                    None => {
                        let due = self
                            .last_line
                            .is_none_or(|t| t.elapsed() >= PROGRESS_LINE_EVERY);
                        let end = complete || (total > 0 && done >= total);
                        if due || (end && !self.printed_end) {
                            self.printed_end |= end;
                            self.last_line = Some(Instant::now());
                            let _ = writeln!(std::io::stderr(), "[launch] progress: {line}");
                        }
                    }
                }
            }
            ProgressEvent::Failed(e) => {
                let line = format!("[launch] no progress display: {e}");
                match &self.bar {
                    Some(bar) => {
                        bar.suspend(|| eprintln!("{line}"));
                        bar.finish_and_clear();
                    }
                    None => eprintln!("{line}"),
                }
            }
        }
    }
}

/// Whether the progress is shown (then this process joins the domain as one more participant).
fn progress_shown(options: &Options) -> bool {
    use std::io::IsTerminal;
    !options.quiet
        && match options.progress {
            ProgressMode::Auto => std::io::stderr().is_terminal(),
            ProgressMode::Always => true,
            ProgressMode::Never => false,
        }
}

/// Starts the progress display if it is to be shown: returns the console to print through and
/// the latest progress line (for the end of the run).
fn start_progress(
    options: &Options,
    security: Option<SecurityEnv>,
) -> (Console, Option<Arc<std::sync::Mutex<Option<String>>>>) {
    use std::io::IsTerminal;
    let terminal = std::io::stderr().is_terminal();
    let Some(security) = security.filter(|_| progress_shown(options)) else {
        return (Console::default(), None);
    };
    let bar = terminal.then(|| {
        let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
        // No drawn bar: the line (percentage included) fits 80 columns as it is.
        if let Ok(style) = ProgressStyle::with_template("{spinner} {wide_msg}") {
            bar.set_style(style);
        }
        bar.set_message("waiting for the study progress (turbine_msgs/msg/StudyProgress)");
        bar.enable_steady_tick(Duration::from_millis(200));
        bar
    });
    let last = Arc::new(std::sync::Mutex::new(None));
    let mut display = ProgressDisplay {
        bar: bar.clone(),
        started: Instant::now(),
        last_line: None,
        last: last.clone(),
        sim_time: None,
        first: None,
        printed_end: false,
    };
    watch_study_progress(security, move |e| display.on(e));
    (Console { bar }, Some(last))
}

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
pub(crate) fn find_executable(pkg: Option<&str>, exec: &str) -> Result<PathBuf> {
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

fn forward(reader: impl Read + Send + 'static, label: String, to_stderr: bool, console: Console) {
    std::thread::spawn(move || {
        for line in BufReader::new(reader).lines() {
            let Ok(line) = line else { break };
            console.write(to_stderr, &format!("[{label}] {line}"));
        }
    });
}

fn start(
    spec: &ProcessSpec,
    params_dir: &Path,
    index: usize,
    console: &Console,
) -> Result<Running> {
    let (program, mut argv) = match &spec.executable {
        Executable::Node { pkg, exec } => {
            (find_executable(pkg.as_deref(), exec)?, spec.args.clone())
        }
        Executable::Command(cmd) => (find_executable(None, &cmd[0])?, cmd[1..].to_vec()),
    };
    let write = |yaml: Option<String>, name: String| -> Result<Option<PathBuf>> {
        let Some(yaml) = yaml else { return Ok(None) };
        let f = params_dir.join(name);
        std::fs::write(&f, yaml).with_context(|| format!("writing {}", f.display()))?;
        Ok(Some(f))
    };
    let params_file = write(spec.params_yaml(), format!("launch_params_{index}.yaml"))?;
    argv.extend(spec.ros_arguments(params_file.as_deref()));
    // A container: its composable nodes, each with its own parameters file.
    let node_files = spec
        .composable_nodes
        .iter()
        .enumerate()
        .map(|(j, c)| {
            write(
                c.ros.params_yaml(),
                format!("launch_params_{index}_{j}.yaml"),
            )
        })
        .collect::<Result<Vec<_>>>()?;
    argv.extend(spec.load_arguments(&node_files));
    let mut child = Command::new(&program)
        .args(&argv)
        .envs(spec.env.iter().cloned())
        // The nodes end with this launcher, however it ends (see turbine_nodes).
        .env(
            turbine_nodes::LAUNCHER_PID_ENV,
            std::process::id().to_string(),
        )
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .with_context(|| format!("starting `{}` ({})", spec.label, program.display()))?;
    if let Some(out) = child.stdout.take() {
        forward(out, spec.label.clone(), false, console.clone());
    }
    if let Some(err) = child.stderr.take() {
        forward(err, spec.label.clone(), true, console.clone());
    }
    console.out(&format!(
        "[launch] started {} (pid {}): {} {}",
        spec.label,
        child.id(),
        program.display(),
        argv.join(" ")
    ));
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

/// Stops every running process as `ros2 launch` does: SIGINT, then SIGKILL for any that is
/// still running after [`GRACE`] (named on the console: a node that ignores SIGINT is a bug).
fn stop_all(running: &mut [Running], console: &Console) {
    let start = Instant::now();
    signal_all(running, Signal::SIGINT);
    let deadline = start + GRACE;
    while Instant::now() < deadline && running.iter().any(|r| r.status.is_none()) {
        for r in running.iter_mut().filter(|r| r.status.is_none()) {
            r.status = r.child.try_wait().ok().flatten();
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    for r in running.iter_mut().filter(|r| r.status.is_none()) {
        console.err(&format!(
            "[launch] {} did not stop within {GRACE:?} of SIGINT: killing it",
            r.label
        ));
        let _ = r.child.kill();
        r.status = r.child.wait().ok();
    }
    console.err(&format!(
        "[launch] every process stopped ({:.2} s after SIGINT)",
        start.elapsed().as_secs_f64()
    ));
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

/// The container executable `turbine launch` runs a `node_container` with.
const CONTAINER_EXEC: &str = "turbine_container";

/// The enclave a secured launch's progress participant uses, when the keystore has it.
const LAUNCHER_ENCLAVE: &str = "/turbine_launch";

/// Loads a launch file and checks its containers: each is `turbine_container`, each composable
/// node a plugin of the registry (`turbine_nodes::plugins`), before anything starts. Returns
/// the plan and the keystore of the launcher's own `keystore:=DIR` argument (not the launch
/// file's: every launch takes it), with which every ROS process is secured — after checking
/// that the keystore holds every enclave the processes need, naming the commands that create
/// the missing ones.
fn plan(file: &Path, args: &[String]) -> Result<(LaunchPlan, Option<PathBuf>)> {
    let mut args = parse_launch_args(args).map_err(anyhow::Error::msg)?;
    let keystore = match args.iter().position(|(name, _)| name == "keystore") {
        Some(i) => {
            let dir = PathBuf::from(args.remove(i).1);
            if !cfg!(feature = "security") {
                bail!(
                    "keystore:={}: {}",
                    dir.display(),
                    turbine_ros::security::SecurityError::NotBuilt
                );
            }
            if !dir.join("enclaves").is_dir() {
                bail!(
                    "keystore:={}: not a keystore (no enclaves/; create one with `turbine security create-keystore {}`)",
                    dir.display(),
                    dir.display()
                );
            }
            Some(
                std::path::absolute(&dir)
                    .with_context(|| format!("keystore:={}", dir.display()))?,
            )
        }
        None => None,
    };
    let mut plan = load(file, &args, &find_pkg_share)?;
    for p in plan.processes.iter().filter(|p| p.is_container()) {
        let exec = match &p.executable {
            Executable::Node { exec, .. } => exec.as_str(),
            Executable::Command(cmd) => cmd[0].as_str(),
        };
        if Path::new(exec).file_name().and_then(|n| n.to_str()) != Some(CONTAINER_EXEC) {
            bail!(
                "{}: container {} runs `{exec}`: `turbine launch` hosts composable nodes only in \
                 `{CONTAINER_EXEC}` (pkg turbine_nodes), which takes them on its command line",
                file.display(),
                p.label
            );
        }
        for c in &p.composable_nodes {
            if turbine_nodes::plugins::find(&c.plugin).is_none() || c.pkg != "turbine_nodes" {
                bail!(
                    "{}: composable node {} of container {}: unknown plugin `{}` of package `{}` \
                     (known: {}, of package turbine_nodes)",
                    file.display(),
                    c.label,
                    p.label,
                    c.plugin,
                    c.pkg,
                    turbine_nodes::plugins::names()
                );
            }
        }
    }
    if let Some(keystore) = &keystore {
        let enforce = enforce_with(keystore, None);
        let mut missing = Vec::new();
        for used in plan.use_keystore(keystore) {
            if enforce.secured(Some(&used.enclave)).is_err() {
                let nodes: Vec<&str> = used
                    .plugins
                    .iter()
                    .filter_map(|p| turbine_nodes::plugins::find(p).map(|p| p.executable))
                    .collect();
                let nodes = if nodes.is_empty() {
                    String::new()
                } else {
                    format!(" --nodes {}", nodes.join(","))
                };
                let whose = if used.label == used.enclave {
                    String::new()
                } else {
                    format!("    # {}", used.label)
                };
                missing.push(format!(
                    "  turbine security create-enclave {} {}{nodes}{whose}",
                    keystore.display(),
                    used.enclave,
                ));
            }
        }
        if !missing.is_empty() {
            bail!(
                "{}: keystore:={}: {} of the launch's enclaves are missing or incomplete; create them with\n{}",
                file.display(),
                keystore.display(),
                missing.len(),
                missing.join("\n")
            );
        }
    }
    Ok((plan, keystore))
}

/// Security on, Enforce, with `keystore` (and the enclave `enclave`, if any).
fn enforce_with(keystore: &Path, enclave: Option<&str>) -> SecurityEnv {
    SecurityEnv {
        enabled: true,
        strategy: Strategy::Enforce,
        keystore: Some(keystore.to_path_buf()),
        enclave_override: enclave.map(String::from),
    }
}

/// Runs a launch file to the end.
pub fn run(file: &Path, args: &[String], options: &Options) -> Result<()> {
    let (plan, keystore) = plan(file, args)?;
    if plan.processes.is_empty() {
        bail!("{}: nothing to launch", file.display());
    }
    if options.dry_run {
        for (i, p) in plan.processes.iter().enumerate() {
            let yaml = p.params_yaml();
            let mut argv = p.ros_arguments(yaml.as_ref().map(|_| Path::new("<params>")));
            let node_yaml: Vec<Option<String>> = p
                .composable_nodes
                .iter()
                .map(|c| c.ros.params_yaml())
                .collect();
            let node_files: Vec<Option<PathBuf>> = node_yaml
                .iter()
                .enumerate()
                .map(|(j, y)| y.as_ref().map(|_| PathBuf::from(format!("<params_{j}>"))))
                .collect();
            argv.extend(p.load_arguments(&node_files));
            println!(
                "{} {:?} {} {}",
                p.label,
                p.executable,
                p.args.join(" "),
                argv.join(" ")
            );
            if !p.env.is_empty() {
                let env: Vec<String> = p.env.iter().map(|(k, v)| format!("{k}={v}")).collect();
                println!("  env: {}", env.join(" "));
            }
            let show = |name: String, y: &str| {
                println!("  {name}:\n{}", y.trim_end().replace('\n', "\n    "));
            };
            if let Some(y) = yaml {
                show(format!("<params> of process {i}"), &y);
            }
            for (j, (c, y)) in p.composable_nodes.iter().zip(&node_yaml).enumerate() {
                if let Some(y) = y {
                    show(format!("<params_{j}> of {} in process {i}", c.label), y);
                }
            }
        }
        return Ok(());
    }
    // The progress participant of a secured launch needs an enclave of the keystore too.
    let progress_security = match &keystore {
        None => Some(SecurityEnv::from_env()?),
        Some(ks) => {
            let security = enforce_with(ks, Some(LAUNCHER_ENCLAVE));
            if security.secured(None).is_ok() {
                Some(security)
            } else {
                if progress_shown(options) {
                    eprintln!(
                        "[launch] no progress display: keystore {} has no enclave {LAUNCHER_ENCLAVE} for it (`turbine security create-enclave {} {LAUNCHER_ENCLAVE}`)",
                        ks.display(),
                        ks.display()
                    );
                }
                None
            }
        }
    };
    let options = &Options {
        quiet: options.quiet || progress_security.is_none(),
        ..*options
    };
    // Refuse a plan whose participants could not all meet, before anything starts.
    let participants = plan.processes.len() + usize::from(progress_shown(options));
    let containers = plan
        .processes
        .iter()
        .filter(|p| p.composed_over_dds())
        .count();
    Discovery::from_env()
        .and_then(|d| d.check_participants(participants, containers))
        .with_context(|| format!("{}", file.display()))?;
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
    let (console, last_progress) = start_progress(options, progress_security);
    let result = supervise(&plan, params_dir.path(), &interrupted, &console);
    if let Some(bar) = &console.bar {
        bar.finish_and_clear();
        // The bar is gone; its last state stays on the terminal.
        if let Some(line) = last_progress.and_then(|l| l.lock().ok().and_then(|l| l.clone())) {
            eprintln!("[launch] progress: {line}");
        }
    }
    result
}

/// Starts every process and watches them to the end.
fn supervise(
    plan: &LaunchPlan,
    params_dir: &Path,
    interrupted: &AtomicBool,
    console: &Console,
) -> Result<()> {
    let mut running: Vec<Running> = Vec::new();
    for (i, spec) in plan.processes.iter().enumerate() {
        match start(spec, params_dir, i, console) {
            Ok(r) => running.push(r),
            Err(e) => {
                stop_all(&mut running, console);
                return Err(e);
            }
        }
    }
    loop {
        if interrupted.load(Ordering::SeqCst) {
            // Which processes were still at work says where a run that never ended stood.
            let still: Vec<&str> = running
                .iter()
                .filter(|r| r.status.is_none())
                .map(|r| r.label.as_str())
                .collect();
            console.err(&format!(
                "[launch] interrupted: stopping every process (still running: {})",
                still.join(", ")
            ));
            stop_all(&mut running, console);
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
                console.err(&format!(
                    "[launch] process {label} died ({}): stopping the others",
                    describe(&status)
                ));
                stop_all(&mut running, console);
                bail!(
                    "process {label} died ({}); the run is incomplete",
                    describe(&status)
                );
            }
            console.out(&format!("[launch] {} finished", running[i].label));
        }
        if running.iter().all(|r| r.status.is_some()) {
            console.out(&format!(
                "[launch] all {} processes finished",
                running.len()
            ));
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}
