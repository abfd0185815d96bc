//! Helpers for the integration tests: build the real binaries once and run them.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

/// The workspace root.
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is inside the workspace")
        .to_path_buf()
}

/// Cargo's target directory (`CARGO_TARGET_DIR` or `target/`).
pub fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace_root().join("target"))
}

/// Runs `scripts/setup-test-deps` (once per test process: the Python peers and readers from
/// PyPI) and returns the venv's python.
pub fn python() -> &'static Path {
    static PY: OnceLock<PathBuf> = OnceLock::new();
    PY.get_or_init(|| {
        let script = workspace_root().join("scripts").join("setup-test-deps");
        let out = Command::new("bash")
            .arg(&script)
            .current_dir(workspace_root())
            // Unbounded here: on a fresh machine it installs from PyPI (`scripts/test` runs it
            // before the tests; nextest's slow-timeout bounds a test that waits on it).
            .output()
            .expect("bash runs");
        assert!(
            out.status.success(),
            "{} failed:\n{}{}",
            script.display(),
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        let py = target_dir().join("pyenv").join("bin").join("python");
        assert!(py.exists(), "{} missing after setup", py.display());
        py
    })
}

/// Path of a launch file of `launch_configs/`, as text for a command line.
pub fn launch_file(name: &str) -> String {
    workspace_root()
        .join("launch_configs")
        .join(name)
        .display()
        .to_string()
}

/// Reads a child's stdout and stderr to the end on threads of their own (a launcher forwards
/// every node's output: undrained, a full pipe would stall it); join the handles for the text.
pub fn drain_output(
    child: &mut std::process::Child,
) -> (
    std::thread::JoinHandle<String>,
    std::thread::JoinHandle<String>,
) {
    fn text(r: Option<impl std::io::Read + Send + 'static>) -> std::thread::JoinHandle<String> {
        std::thread::spawn(move || String::from_utf8_lossy(&read_all(r)).into_owned())
    }
    (text(child.stdout.take()), text(child.stderr.take()))
}

/// Everything `r` (if any) gives, to its end.
fn read_all(r: Option<impl std::io::Read>) -> Vec<u8> {
    let mut bytes = Vec::new();
    if let Some(mut r) = r {
        let _ = r.read_to_end(&mut bytes);
    }
    bytes
}

/// Sends each line of `reader` to `tx`, from a thread of its own, to the end of the stream
/// (lines nobody receives any more are read and dropped: the writer never stalls on a full
/// pipe).
pub fn forward_lines(
    reader: impl std::io::Read + Send + 'static,
    tx: std::sync::mpsc::Sender<String>,
) {
    use std::io::BufRead;
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(reader)
            .lines()
            .map_while(Result::ok)
        {
            let _ = tx.send(line);
        }
    });
}

/// The lines of a child's piped stdout and stderr, as they come.
pub fn lines_of(child: &mut std::process::Child) -> std::sync::mpsc::Receiver<String> {
    let (tx, rx) = std::sync::mpsc::channel();
    forward_lines(child.stdout.take().expect("piped stdout"), tx.clone());
    forward_lines(child.stderr.take().expect("piped stderr"), tx);
    rx
}

/// Moves lines from `rx` into `seen` until one contains `what`; panics after `timeout` showing
/// what came.
pub fn wait_for_line(
    rx: &std::sync::mpsc::Receiver<String>,
    seen: &mut Vec<String>,
    what: &str,
    timeout: std::time::Duration,
) {
    let deadline = std::time::Instant::now() + timeout;
    while !seen.iter().any(|l| l.contains(what)) {
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        match rx.recv_timeout(left) {
            Ok(l) => seen.push(l),
            Err(_) => panic!("no line with `{what}` within {timeout:?}: {seen:#?}"),
        }
    }
}

/// Waits (at most `timeout`; `what` names the wait if it runs out) for a child whose stderr is
/// piped, asserts that it succeeded and returns its stderr.
pub fn wait_success(
    child: &mut std::process::Child,
    timeout: std::time::Duration,
    what: &str,
) -> String {
    use std::io::Read;
    let status = wait_or_stop(child, timeout);
    let mut err = String::new();
    child
        .stderr
        .take()
        .expect("piped stderr")
        .read_to_string(&mut err)
        .unwrap();
    let Some(status) = status else {
        panic!("{what}: not within {timeout:?}; its stderr:\n{err}");
    };
    assert!(status.success(), "{err}");
    err
}

/// Path of a bundled data file.
pub fn data_file(name: &str) -> PathBuf {
    workspace_root().join("data").join(name)
}

/// Builds the workspace binaries (once per test process) and returns the directory holding them:
/// the dev profile's, or the release profile's with `TURBINE_TEST_PROFILE=release` (scripts/soak);
/// with the cargo features in `TURBINE_TEST_FEATURES` (scripts/test-security: DDS Security).
pub fn bin_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let release = std::env::var("TURBINE_TEST_PROFILE").as_deref() == Ok("release");
        let status = Command::new(cargo)
            .current_dir(workspace_root())
            .args([
                "build",
                "--quiet",
                "-p",
                "turbine",
                "-p",
                "turbine_nodes",
                "--bins",
            ])
            .args(release.then_some("--release"))
            .args(
                std::env::var("TURBINE_TEST_FEATURES")
                    .ok()
                    .filter(|f| !f.is_empty())
                    .map(|f| format!("--features={f}")),
            )
            .status()
            .expect("cargo runs");
        assert!(status.success(), "building the binaries failed");
        let target = std::env::var_os("CARGO_TARGET_DIR")
            .map(PathBuf::from)
            .unwrap_or_else(|| workspace_root().join("target"));
        target.join(if release { "release" } else { "debug" })
    })
}

/// A command for one of the workspace's binaries.
pub fn command(bin: &str) -> Command {
    Command::new(bin_dir().join(bin))
}

/// Runs `turbine` with arguments.
pub fn turbine(args: &[&str]) -> Output {
    command("turbine")
        .args(args)
        .bounded_output()
        .expect("turbine runs")
}

/// Standard output as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts a failed run: exit code 1, the expected text on stderr, and no panic.
pub fn assert_fails_with(o: &Output, expected: &str) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "exit code; stderr: {err}");
    assert!(!err.contains("panicked"), "panic: {err}");
    assert!(err.contains(expected), "expected `{expected}` in: {err}");
}

/// A network namespace of this test run with `lo` up, deleted on drop (needs root and
/// iproute2, as the tests have).
pub struct NetNs(pub String);

impl NetNs {
    /// Creates `turbine_<tag>_<pid>`.
    pub fn new(tag: &str) -> Self {
        let ns = NetNs(format!("turbine_{tag}_{}", std::process::id()));
        let add = std::process::Command::new("ip")
            .args(["netns", "add", &ns.0])
            .status()
            .unwrap();
        assert!(
            add.success(),
            "`ip netns add` failed (the tests run as root with iproute2)"
        );
        ns.run(&["ip", "link", "set", "lo", "up"]);
        ns
    }

    /// `program` to run in the namespace.
    pub fn command(&self, program: impl AsRef<std::ffi::OsStr>) -> std::process::Command {
        let mut c = std::process::Command::new("ip");
        c.args(["netns", "exec", &self.0]).arg(program);
        c
    }

    /// Runs `argv` in the namespace and returns its stdout; it must succeed.
    pub fn output(&self, argv: &[&str]) -> String {
        let o = self
            .command(argv[0])
            .args(&argv[1..])
            .bounded_output()
            .unwrap();
        assert!(o.status.success(), "{argv:?}: {}", stderr(&o));
        stdout(&o)
    }

    /// Runs `argv` in the namespace; it must succeed.
    pub fn run(&self, argv: &[&str]) {
        self.output(argv);
    }
}

impl Drop for NetNs {
    fn drop(&mut self) {
        let _ = std::process::Command::new("ip")
            .args(["netns", "del", &self.0])
            .status();
    }
}

/// Hosts on one LAN, as network namespaces: each has `lo` and an `eth0` (10.23.0.<i+1>/24,
/// MULTICAST) whose other end is a port of a bridge in a namespace of its own (the switch).
/// Dropped, every namespace goes, and their links with them.
pub struct Lan {
    /// The hosts, in order.
    pub hosts: Vec<NetNs>,
    switch: NetNs,
}

impl Lan {
    /// `n` hosts; `None`, after saying why, where network namespaces cannot be made (not root,
    /// no iproute2): the test that asked then has nothing to run on.
    pub fn new(tag: &str, n: usize) -> Option<Lan> {
        let probe = std::process::Command::new("ip")
            .args(["netns", "list"])
            .bounded_output();
        let root = std::process::Command::new("id")
            .arg("-u")
            .bounded_output()
            .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0");
        if !root || !probe.is_ok_and(|o| o.status.success()) {
            eprintln!(
                "SKIPPED: {tag} needs network namespaces (`ip netns`, as root): not available here"
            );
            return None;
        }
        let switch = NetNs::new(&format!("{tag}_switch"));
        switch.run(&["ip", "link", "add", "br0", "type", "bridge"]);
        switch.run(&["ip", "link", "set", "br0", "up"]);
        let hosts = (0..n)
            .map(|i| {
                let host = NetNs::new(&format!("{tag}_host{i}"));
                let port = format!("port{i}");
                switch.run(&[
                    "ip", "link", "add", &port, "type", "veth", "peer", "name", "eth0", "netns",
                    &host.0,
                ]);
                switch.run(&["ip", "link", "set", &port, "master", "br0", "up"]);
                let address = format!("10.23.0.{}/24", i + 1);
                host.run(&["ip", "addr", "add", &address, "dev", "eth0"]);
                host.run(&["ip", "link", "set", "eth0", "up"]);
                host
            })
            .collect();
        Some(Lan { hosts, switch })
    }

    /// Cuts host `i`'s link: its bridge port goes down, as a pulled cable.
    pub fn cut(&self, i: usize) {
        self.switch
            .run(&["ip", "link", "set", &format!("port{i}"), "down"]);
    }
}

/// A child process that is killed when dropped (a failed test leaves nothing running).
pub struct KillOnDrop(pub std::process::Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The Cyclone DDS peer (`tests/interop/cyclone_peer.py ARGS…`, Python from
/// [`python`]) on ROS domain `domain`, started and ready (its `EVENT ready` line seen within
/// 60 s), killed when dropped. Its stdout and stderr lines arrive on `rx`; those seen so far are
/// in `lines`.
pub struct CyclonePeer {
    /// The process.
    pub child: KillOnDrop,
    /// Its output lines, as they come.
    pub rx: std::sync::mpsc::Receiver<String>,
    /// The lines received so far.
    pub lines: Vec<String>,
}

impl CyclonePeer {
    /// Starts the peer with `args` (its mode first) and waits until it is ready.
    pub fn start(domain: &str, args: &[&str]) -> Self {
        let mut child = Command::new(python())
            .arg(workspace_root().join("tests/interop/cyclone_peer.py"))
            .args(args)
            .env("ROS_DOMAIN_ID", domain)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("cannot start the Cyclone DDS peer");
        let rx = lines_of(&mut child);
        let mut peer = CyclonePeer {
            child: KillOnDrop(child),
            rx,
            lines: Vec::new(),
        };
        wait_for_line(
            &peer.rx,
            &mut peer.lines,
            "EVENT ready",
            std::time::Duration::from_secs(60),
        );
        peer
    }
}

/// Waits for a child with a timeout; `None` if it did not exit in time.
pub fn wait_timeout(
    child: &mut std::process::Child,
    timeout: std::time::Duration,
) -> Option<std::process::ExitStatus> {
    let deadline = std::time::Instant::now() + timeout;
    loop {
        if let Ok(Some(s)) = child.try_wait() {
            return Some(s);
        }
        if std::time::Instant::now() >= deadline {
            return None;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// Waits (at most `timeout`) for a child; if it has not exited by then, interrupts it as Ctrl-C
/// would (a launcher then stops its nodes and says which were still running) and kills it if
/// that does not end it within 15 s. `None` if it had to be stopped. Either way the child has
/// ended on return, so its pipes close and readers of its output reach their end.
pub fn wait_or_stop(
    child: &mut std::process::Child,
    timeout: std::time::Duration,
) -> Option<std::process::ExitStatus> {
    let status = wait_timeout(child, timeout);
    if status.is_none() {
        send_signal(child.id(), "INT");
        if wait_timeout(child, std::time::Duration::from_secs(15)).is_none() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
    status
}

/// Waits for a child whose output [`drain_output`] reads, as [`wait_or_stop`] does, and returns
/// its exit status (`None`: stopped after `timeout`) with its stdout and stderr.
pub fn finish_drained(
    child: &mut std::process::Child,
    (out, err): (
        std::thread::JoinHandle<String>,
        std::thread::JoinHandle<String>,
    ),
    timeout: std::time::Duration,
) -> (Option<std::process::ExitStatus>, String, String) {
    let status = wait_or_stop(child, timeout);
    (status, out.join().unwrap(), err.join().unwrap())
}

/// The longest any one tool run of a test may take ([`BoundedOutput`]).
pub const TOOL_RUN_LIMIT: std::time::Duration = std::time::Duration::from_secs(300);

/// `Command::output` with a bound: a child still running after [`TOOL_RUN_LIMIT`] is stopped
/// (see [`wait_or_stop`]) and the test fails, showing what it had printed, instead of waiting
/// for ever.
pub trait BoundedOutput {
    /// Runs the command to its end, its stdout and stderr captured, within [`TOOL_RUN_LIMIT`].
    fn bounded_output(&mut self) -> std::io::Result<Output>;
}

impl BoundedOutput for Command {
    fn bounded_output(&mut self) -> std::io::Result<Output> {
        use std::process::Stdio;
        // As `output` does: no stdin.
        let mut child = self
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()?;
        let (out, err) = (child.stdout.take(), child.stderr.take());
        let (out, err) = (
            std::thread::spawn(move || read_all(out)),
            std::thread::spawn(move || read_all(err)),
        );
        let status = wait_or_stop(&mut child, TOOL_RUN_LIMIT);
        let (stdout, stderr) = (out.join().unwrap(), err.join().unwrap());
        let Some(status) = status else {
            panic!(
                "{self:?}: not finished within {TOOL_RUN_LIMIT:?}\n{}\n{}",
                String::from_utf8_lossy(&stdout),
                String::from_utf8_lossy(&stderr)
            );
        };
        Ok(Output {
            status,
            stdout,
            stderr,
        })
    }
}

/// The first `rows` data rows of a bundled data file, written to `dir`.
pub fn head_of(name: &str, rows: usize, dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(data_file(name)).expect("bundled data");
    let out: Vec<&str> = text.lines().take(rows + 1).collect();
    let p = dir.join(format!("head_{rows}_{name}"));
    std::fs::write(&p, out.join("\n") + "\n").expect("write");
    p
}

/// Asserts that two reports' `results` agree to `tol` relative in every number.
pub fn assert_results_match(a: &serde_json::Value, b: &serde_json::Value, tol: f64) {
    fn walk(a: &serde_json::Value, b: &serde_json::Value, path: &str, tol: f64) {
        use serde_json::Value::*;
        match (a, b) {
            (Number(x), Number(y)) => {
                let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
                let scale = x.abs().max(y.abs()).max(1e-300);
                assert!(
                    (x - y).abs() <= tol * scale || (x - y).abs() < 1e-9,
                    "{path}: {x} vs {y}"
                );
            }
            (Object(m), Object(n)) => {
                assert_eq!(m.len(), n.len(), "{path}: keys differ");
                for (k, v) in m {
                    walk(v, &n[k], &format!("{path}.{k}"), tol);
                }
            }
            (Array(m), Array(n)) => {
                assert_eq!(m.len(), n.len(), "{path}: lengths differ");
                for (i, (v, w)) in m.iter().zip(n).enumerate() {
                    walk(v, w, &format!("{path}[{i}]"), tol);
                }
            }
            _ => assert_eq!(a, b, "{path}"),
        }
    }
    walk(&a["results"], &b["results"], "results", tol);
}

/// Relative difference.
pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// The processes (pid and command line) whose environment holds `key=value`: what a test that
/// set, say, its own `ROS_DOMAIN_ID` left running.
pub fn processes_with_env(key: &str, value: &str) -> Vec<String> {
    let wanted = format!("{key}={value}");
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    dir.filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().parse::<u32>().is_ok())
        .filter(|e| {
            std::fs::read(e.path().join("environ"))
                .map(|env| env.split(|b| *b == 0).any(|v| v == wanted.as_bytes()))
                .unwrap_or(false)
        })
        .map(|e| {
            let cmd = std::fs::read(e.path().join("cmdline")).unwrap_or_default();
            format!(
                "{} {}",
                e.file_name().to_string_lossy(),
                String::from_utf8_lossy(&cmd).replace('\0', " ")
            )
        })
        .collect()
}

/// Sends `signal` (`INT`, `TERM`, `KILL`, …) to process `pid` with kill(1).
pub fn send_signal(pid: u32, signal: &str) {
    let ok = std::process::Command::new("kill")
        .args([format!("-{signal}"), pid.to_string()])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    assert!(ok, "kill -{signal} {pid}");
}

/// Waits (at most `timeout`) until `file` has at least `bytes` bytes.
pub fn wait_for_size(file: &Path, bytes: u64, timeout: std::time::Duration) {
    let deadline = std::time::Instant::now() + timeout;
    loop {
        let size = std::fs::metadata(file).map(|m| m.len()).unwrap_or(0);
        if size >= bytes {
            return;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "{} did not reach {bytes} bytes within {timeout:?} ({size} bytes)",
            file.display()
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
}

/// A live report and the report of its bag: everything but `execution` (how the run was executed) agrees, the wind section included.
pub fn assert_same_study(live: &serde_json::Value, bag: &serde_json::Value) {
    assert_results_match(live, bag, 1e-12);
    assert_eq!(live["wind"], bag["wind"], "wind sections");
    assert_eq!(live["method"], bag["method"]);
    assert_eq!(live["turbine"], bag["turbine"]);
    assert_eq!(bag["execution"]["transport"], "bag");
    assert_eq!(
        live["execution"]["turbines"], bag["execution"]["turbines"],
        "turbine order"
    );
}

/// Runs tests/interop/check_bag.py (Python `rosbags` and `mcap` readers) with `args`.
pub fn check_bag(args: &[&Path]) -> Output {
    Command::new(python())
        .arg(workspace_root().join("tests/interop/check_bag.py"))
        .args(args)
        .bounded_output()
        .expect("python runs")
}

/// What the Python readers found in `bag` (see tests/interop/check_bag.py); fails the test,
/// naming the bag, if a reader fails.
pub fn python_readers(bag: &Path) -> serde_json::Value {
    let o = check_bag(&[bag]);
    assert!(
        o.status.success(),
        "foreign readers on {}: {}",
        bag.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}
