//! Interop with a DDS implementation nobody here wrote: Eclipse Cyclone DDS through its Python
//! binding (PyPI `cyclonedds`, installed into `target/pyenv` by `scripts/setup-test-deps`).
//! `tests/interop/cyclone_peer.py` builds its types from our .msg files at run time and
//!
//! * `observe`s the four nodes (every topic, every value checked against the wind file), and
//! * `replay`s the wind itself, as a foreign publisher the three other nodes must accept; their
//!   report must then equal the in-process `turbine study` on the same rows;
//! * `replay`s it with a sample dropped or repeated (`--drop` / `--repeat`): the plant and the
//!   controller must stop with exit code 1 naming the sample, the accountant must write no report;
//! * watches the ROS graph (`graph`): `ros_discovery_info` (what `ros2 node list` and
//!   `ros2 node info` read) and `/rosout`.
//!
//! Each test has its own `ROS_DOMAIN_ID` (61–66), every wait is bounded, and every child process
//! is killed when a test fails (the [`Procs`] guard). The peer and process helpers are here;
//! `observe.rs` holds the observing tests (the nodes' topics, the ROS graph), `replay.rs` the
//! tests where the peer replays the wind.

mod observe;
mod replay;

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use serde_json::Value;
use turbine_tests::{bin_dir, data_file, forward_lines, python, workspace_root};

/// The namespace of the turbine in these tests.
const NS: &str = "/t";
/// How long the peer itself may run before it gives up (it then exits 3 with a summary).
const PEER_TIMEOUT_S: u64 = 60;
/// Python start-up, import and participant creation.
const READY_TIMEOUT: Duration = Duration::from_secs(30);
/// Discovery and matching of one more node (about 0.5 s when all is well).
const MATCH_TIMEOUT: Duration = Duration::from_secs(30);
/// The peer's end, with a margin over its own timeout.
const PEER_EXIT_TIMEOUT: Duration = Duration::from_secs(PEER_TIMEOUT_S + 30);
/// The nodes' end once the study is complete (the accountant lingers 1.5 s).
const NODES_EXIT_TIMEOUT: Duration = Duration::from_secs(30);
/// From the faulty sample's publication to the plant's and the controller's exit (observed:
/// well under a second).
const FAULT_TIMEOUT: Duration = Duration::from_secs(10);
/// How long the accountant must go on waiting, without a report, once the others have stopped.
const STUCK_FOR: Duration = Duration::from_secs(2);

fn peer_script() -> PathBuf {
    workspace_root()
        .join("tests")
        .join("interop")
        .join("cyclone_peer.py")
}

/// Writes the header and rows `start..start + n` of the bundled La Haute Borne 2014 wind file.
fn write_rows(dir: &Path, start: usize, n: usize) -> PathBuf {
    let text = std::fs::read_to_string(data_file("la_haute_borne_R80711_2014_10min.csv"))
        .expect("the bundled wind file");
    let mut lines = text.lines();
    let mut out = String::from(lines.next().expect("a header"));
    out.push('\n');
    let rows: Vec<&str> = lines.skip(start).take(n).collect();
    assert_eq!(rows.len(), n, "the wind file has too few rows");
    for r in rows {
        out.push_str(r);
        out.push('\n');
    }
    let path = dir.join(format!("wind_{start}_{n}.csv"));
    std::fs::write(&path, out).expect("writing the wind rows");
    path
}

/// Child processes of one test, killed (and reaped) when the test ends, passed or not. Their
/// output goes to `<dir>/<name>.log`; the peer's standard output comes through [`Peer`].
struct Procs {
    dir: PathBuf,
    domain: u16,
    children: Vec<(String, Child)>,
}

impl Procs {
    fn new(dir: &Path, domain: u16) -> Procs {
        Procs {
            dir: dir.to_path_buf(),
            domain,
            children: Vec::new(),
        }
    }

    fn log_path(&self, name: &str) -> PathBuf {
        self.dir.join(format!("{name}.log"))
    }

    fn command(&self, name: &str, program: &Path) -> Command {
        let mut c = Command::new(program);
        c.env("ROS_DOMAIN_ID", self.domain.to_string())
            .stdin(Stdio::null())
            .stderr(File::create(self.log_path(name)).expect("log file"));
        c
    }

    /// Starts a node binary with `--ros-args -r __ns:=/t` and `-p` parameters.
    fn node(&mut self, bin: &str, params: &[(&str, String)]) {
        let mut c = self.command(bin, &bin_dir().join(bin));
        let out = File::create(self.dir.join(format!("{bin}.out"))).expect("out file");
        c.stdout(out)
            .args(["--ros-args", "-r"])
            .arg(format!("__ns:={NS}"));
        for (k, v) in params {
            c.arg("-p").arg(format!("{k}:={v}"));
        }
        let child = c
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {bin}: {e}"));
        self.children.push((bin.to_string(), child));
    }

    /// Starts the Cyclone peer; its stdout lines arrive through the returned [`Peer`].
    fn peer(&mut self, args: &[String]) -> Peer {
        let mut c = self.command("cyclone_peer", python());
        c.arg(peer_script())
            .args(args)
            .arg("--domain")
            .arg(self.domain.to_string())
            .arg("--ns")
            .arg(NS)
            .arg("--timeout")
            .arg(PEER_TIMEOUT_S.to_string())
            .stdout(Stdio::piped());
        let mut child = c.spawn().expect("cannot start the python peer");
        let stdout = child.stdout.take().expect("piped stdout");
        let (tx, rx) = mpsc::channel();
        forward_lines(stdout, tx);
        self.children.push(("cyclone_peer".into(), child));
        Peer {
            rx,
            lines: Vec::new(),
        }
    }

    /// The end of every log, for failure messages.
    fn logs(&self) -> String {
        let mut s = String::new();
        for (name, _) in &self.children {
            for path in [self.log_path(name), self.dir.join(format!("{name}.out"))] {
                let text = std::fs::read_to_string(&path).unwrap_or_default();
                if text.is_empty() {
                    continue;
                }
                let lines: Vec<&str> = text.lines().collect();
                let tail = &lines[lines.len().saturating_sub(25)..];
                s.push_str(&format!(
                    "\n--- {} (last {} lines)\n{}\n",
                    path.file_name().unwrap().to_string_lossy(),
                    tail.len(),
                    tail.join("\n")
                ));
            }
        }
        s
    }

    /// Fails the test, with every process's log.
    fn fail(&self, msg: &str) -> ! {
        panic!("{msg}\nlogs in {}:{}", self.dir.display(), self.logs())
    }

    /// A child that has exited unsuccessfully (or a test-process error), if any.
    fn crashed(&mut self) -> Option<(String, ExitStatus)> {
        for (name, child) in &mut self.children {
            if let Ok(Some(st)) = child.try_wait()
                && !st.success()
            {
                return Some((name.clone(), st));
            }
        }
        None
    }

    fn child(&mut self, name: &str) -> &mut Child {
        let i = self
            .children
            .iter()
            .position(|(n, _)| n == name)
            .unwrap_or_else(|| panic!("no process {name}"));
        &mut self.children[i].1
    }

    /// The exit status of the named child, if it has exited.
    fn status(&mut self, name: &str) -> Option<ExitStatus> {
        match self.child(name).try_wait() {
            Ok(st) => st,
            Err(e) => self.fail(&format!("waiting for {name}: {e}")),
        }
    }

    /// Kills (and reaps) the named child.
    fn kill(&mut self, name: &str) {
        let c = self.child(name);
        let _ = c.kill();
        let _ = c.wait();
    }

    /// Waits until the named child exits, failing on timeout or when another child fails first.
    fn wait_exit(&mut self, name: &str, timeout: Duration) -> ExitStatus {
        self.wait_exit_watching(name, timeout, true)
    }

    /// [`Procs::wait_exit`], with `watch_others` false: other children may fail meanwhile.
    fn wait_exit_watching(
        &mut self,
        name: &str,
        timeout: Duration,
        watch_others: bool,
    ) -> ExitStatus {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(st) = self.status(name) {
                return st;
            }
            if let Some((other, st)) = self
                .crashed()
                .filter(|(other, _)| watch_others && other != name)
            {
                self.fail(&format!("{other} failed ({st}) while waiting for {name}"));
            }
            if Instant::now() > deadline {
                self.fail(&format!("{name} still running after {timeout:?}"));
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Waits for every node (every child but the peer) to exit successfully.
    fn wait_nodes(&mut self, timeout: Duration) {
        let names: Vec<String> = self
            .children
            .iter()
            .map(|(n, _)| n.clone())
            .filter(|n| n != "cyclone_peer")
            .collect();
        let deadline = Instant::now() + timeout;
        for n in names {
            let left = deadline.saturating_duration_since(Instant::now());
            let st = self.wait_exit(&n, left.max(Duration::from_millis(1)));
            if !st.success() {
                self.fail(&format!("{n} exited with {st}"));
            }
        }
    }
}

impl Drop for Procs {
    fn drop(&mut self) {
        for (_, child) in &mut self.children {
            if let Ok(None) = child.try_wait() {
                let _ = child.kill();
            }
            let _ = child.wait();
        }
    }
}

/// The peer's standard output: `EVENT …` lines and the final `SUMMARY {json}`.
struct Peer {
    rx: Receiver<String>,
    lines: Vec<String>,
}

impl Peer {
    /// Takes the lines that have arrived (without waiting); returns them.
    fn drain(&mut self) -> Vec<String> {
        let mut new = Vec::new();
        while let Ok(line) = self.rx.try_recv() {
            self.lines.push(line.clone());
            new.push(line);
        }
        new
    }

    /// Takes lines until `done(lines so far)` holds, failing (with logs) after `timeout`, when
    /// the peer closes its output, or when a child process fails.
    fn wait_until(
        &mut self,
        procs: &mut Procs,
        what: &str,
        timeout: Duration,
        done: impl Fn(&[String]) -> bool,
    ) {
        self.take_until(procs, what, timeout, true, done);
    }

    fn take_until(
        &mut self,
        procs: &mut Procs,
        what: &str,
        timeout: Duration,
        watch_children: bool,
        done: impl Fn(&[String]) -> bool,
    ) {
        let deadline = Instant::now() + timeout;
        while !done(&self.lines) {
            if let Some((name, st)) = procs.crashed().filter(|_| watch_children) {
                procs.fail(&format!(
                    "{name} failed ({st}) while waiting for {what}; peer said:\n{}",
                    self.lines.join("\n")
                ));
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                procs.fail(&format!(
                    "timed out after {timeout:?} waiting for {what}; peer said:\n{}",
                    self.lines.join("\n")
                ));
            }
            match self.rx.recv_timeout(left.min(Duration::from_millis(100))) {
                Ok(line) => self.lines.push(line),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => {
                    if !done(&self.lines) {
                        procs.fail(&format!(
                            "the peer ended while waiting for {what}; it said:\n{}",
                            self.lines.join("\n")
                        ));
                    }
                }
            }
        }
    }

    /// Waits until the peer's readers/writers on each DDS topic have matched a remote endpoint.
    fn wait_matched(&mut self, procs: &mut Procs, topics: &[&str]) {
        let what = format!("matches on {}", topics.join(", "));
        self.wait_until(procs, &what, MATCH_TIMEOUT, |lines| {
            topics.iter().all(|t| {
                let prefix = format!("EVENT matched {t} ");
                lines.iter().any(|l| {
                    l.strip_prefix(&prefix)
                        .and_then(|n| n.trim().parse::<u32>().ok())
                        .is_some_and(|n| n >= 1)
                })
            })
        });
    }

    /// Drains the remaining output (the peer has exited) and returns the summary.
    fn summary(&mut self, procs: &mut Procs) -> Value {
        // The peer has exited (with any status): only its output matters now.
        self.take_until(
            procs,
            "the peer's summary",
            Duration::from_secs(5),
            false,
            |lines| lines.iter().any(|l| l.starts_with("SUMMARY ")),
        );
        let line = self
            .lines
            .iter()
            .find_map(|l| l.strip_prefix("SUMMARY "))
            .expect("a summary line");
        serde_json::from_str(line).unwrap_or_else(|e| procs.fail(&format!("bad summary: {e}")))
    }
}

fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{} is not JSON: {e}", path.display()))
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    a == b || (a - b).abs() <= rel * a.abs().max(b.abs())
}

/// Every value of `expected` is in `actual`, numbers equal to `rel` relative.
fn assert_json_close(actual: &Value, expected: &Value, rel: f64, at: &str) {
    match (actual, expected) {
        (Value::Object(a), Value::Object(e)) => {
            for (k, ev) in e {
                let av = a
                    .get(k)
                    .unwrap_or_else(|| panic!("{at}.{k}: missing in the nodes' report"));
                assert_json_close(av, ev, rel, &format!("{at}.{k}"));
            }
        }
        (Value::Array(a), Value::Array(e)) => {
            assert_eq!(a.len(), e.len(), "{at}: lengths differ");
            for (i, (av, ev)) in a.iter().zip(e).enumerate() {
                assert_json_close(av, ev, rel, &format!("{at}[{i}]"));
            }
        }
        (Value::Number(_), Value::Number(_)) => {
            let (x, y) = (num(actual), num(expected));
            assert!(close(x, y, rel), "{at}: nodes {x}, in-process {y}");
        }
        _ => assert_eq!(actual, expected, "{at}"),
    }
}
