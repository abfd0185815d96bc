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
//! is killed when a test fails (the [`Procs`] guard).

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

/// (a) Our four nodes, watched by Cyclone on every topic over 500 rows (including 4 missing
/// ones and regimes II and III), steady-state.
#[test]
fn cyclone_observes_the_four_nodes() {
    let started = Instant::now();
    let (domain, start, n, method) = (61, 5000, 500, "steady-state");
    let py = python();
    let bins = bin_dir();
    assert!(py.exists() && bins.exists());
    let tmp = tempfile::tempdir().expect("a temp dir");
    let wind = write_rows(tmp.path(), start, n);
    let report = tmp.path().join("report.json");
    let mut procs = Procs::new(tmp.path(), domain);
    let wind_s = wind.to_string_lossy().into_owned();
    let shared = [
        ("max_samples", n.to_string()),
        ("method", method.to_string()),
        ("wind_file", wind_s.clone()),
    ];

    let mut peer = procs.peer(&[
        "observe".into(),
        "--csv".into(),
        wind_s.clone(),
        "--samples".into(),
        n.to_string(),
        "--method".into(),
        method.into(),
    ]);
    peer.wait_until(&mut procs, "the peer to be ready", READY_TIMEOUT, |l| {
        l.iter().any(|l| l == "EVENT ready")
    });
    // The nodes are started one by one, each once the peer has matched the previous one's
    // writers: the volatile /clock and the bounded TRANSIENT_LOCAL histories (KEEP_LAST 48) mean
    // that a sample published before the match may never reach the peer.
    procs.node("wind_replay", &shared);
    peer.wait_matched(&mut procs, &["rt/t/wind", "rt/clock"]);
    procs.node("regime_controller", &[("method", method.to_string())]);
    procs.node(
        "generator_plant",
        &[("method", method.to_string()), ("gamma", "0.9".into())],
    );
    peer.wait_matched(
        &mut procs,
        &[
            "rt/t/generator_state",
            "rt/t/torque_command",
            "rt/t/sample_energy",
        ],
    );
    let mut acc = shared.to_vec();
    acc.push(("report", report.to_string_lossy().into_owned()));
    procs.node("energy_accountant", &acc);

    let st = procs.wait_exit("cyclone_peer", PEER_EXIT_TIMEOUT);
    let summary = peer.summary(&mut procs);
    if !st.success() {
        procs.fail(&format!(
            "the Cyclone observer failed ({st}): {}",
            serde_json::to_string_pretty(&summary["errors"]).unwrap()
        ));
    }
    procs.wait_nodes(NODES_EXIT_TIMEOUT);

    assert_eq!(summary["wind_unique"], n);
    assert_eq!(summary["sample_energies"], n);
    assert_eq!(summary["valid"], 496);
    // Steady-state without a monitor: each valid sample's starting state only.
    assert_eq!(summary["states"], 496);
    assert_eq!(summary["commands"], 496);
    assert_eq!(summary["complete"], true);
    let r = read_json(&report);
    assert_eq!(r["wind"]["samples"], n);
    let res = &r["results"][0];
    assert_eq!(num(&res["gamma"]), 0.9);
    let seen = num(&summary["energy_wh"]);
    assert!(
        close(seen, num(&res["energy_wh"]), 1e-12),
        "observed {seen} Wh, report {}",
        res["energy_wh"]
    );
    let by: Vec<f64> = ["I", "II", "III", "IV"]
        .iter()
        .map(|k| num(&res["energy_by_regime_wh"][k]))
        .collect();
    for (i, b) in by.iter().enumerate() {
        assert!(close(num(&summary["energy_by_regime_wh"][i]), *b, 1e-12));
    }
    eprintln!(
        "observe: {n} samples in {:.1} s (peer {} s): {}",
        started.elapsed().as_secs_f64(),
        summary["wall_s"],
        summary["received"]
    );
}

/// (b) Cyclone replays the wind; our controller, plant and accountant must give the in-process
/// study's result on the same 300 rows (4 of them missing). With `peer_first` the peer starts
/// alone and publishes its first window before any node exists (our readers must take it from
/// the foreign writer's TRANSIENT_LOCAL history); otherwise the nodes are up first and the
/// samples arrive live (or part each way, as discovery goes).
fn cyclone_replays_the_wind(domain: u16, method: &str, peer_first: bool) {
    let started = Instant::now();
    let (start, n) = (5200, 300);
    let py = python();
    let bins = bin_dir();
    assert!(py.exists() && bins.exists());
    let tmp = tempfile::tempdir().expect("a temp dir");
    let wind = write_rows(tmp.path(), start, n);
    let wind_s = wind.to_string_lossy().into_owned();
    let report = tmp.path().join("report.json");
    let inproc = tmp.path().join("in_process.json");

    // The nodes started here have no torque monitor: nor has the in-process study.
    let o = turbine_tests::turbine(&[
        "study",
        "--no-monitor",
        "--wind",
        &wind_s,
        "--gamma",
        "0.9",
        "--method",
        method,
        "--json",
        &inproc.to_string_lossy(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", turbine_tests::stderr(&o));

    let mut procs = Procs::new(tmp.path(), domain);
    let shared = [
        ("max_samples", n.to_string()),
        ("method", method.to_string()),
        ("wind_file", wind_s.clone()),
    ];
    let mut acc = shared.to_vec();
    acc.push(("report", report.to_string_lossy().into_owned()));
    let start_nodes = |procs: &mut Procs| {
        procs.node("energy_accountant", &acc);
        procs.node(
            "generator_plant",
            &[("method", method.to_string()), ("gamma", "0.9".into())],
        );
        procs.node("regime_controller", &[("method", method.to_string())]);
    };
    if !peer_first {
        start_nodes(&mut procs);
    }
    let mut peer = procs.peer(&[
        "replay".into(),
        "--csv".into(),
        wind_s,
        "--samples".into(),
        n.to_string(),
        "--window".into(),
        "16".into(),
    ]);
    peer.wait_until(&mut procs, "the peer to be ready", READY_TIMEOUT, |l| {
        l.iter().any(|l| l == "EVENT ready")
    });
    if peer_first {
        // The peer publishes its window right after `ready`; let it be history.
        peer.wait_until(&mut procs, "the first window", READY_TIMEOUT, |l| {
            l.iter().any(|l| l == "EVENT published 16")
        });
        start_nodes(&mut procs);
    }
    // Proof of the link both ways before the end: our readers took the foreign writer, the
    // accountant's progress reached the foreign reader.
    peer.wait_matched(&mut procs, &["rt/t/wind", "rt/t/study_progress"]);
    let st = procs.wait_exit("cyclone_peer", PEER_EXIT_TIMEOUT);
    let summary = peer.summary(&mut procs);
    if !st.success() {
        procs.fail(&format!(
            "the Cyclone replay failed ({st}): {}",
            serde_json::to_string_pretty(&summary).unwrap()
        ));
    }
    procs.wait_nodes(NODES_EXIT_TIMEOUT);
    assert_eq!(summary["published"], n);
    assert_eq!(summary["complete"], true);

    let nodes = read_json(&report);
    let expected = read_json(&inproc);
    assert_eq!(nodes["method"], method);
    assert_eq!(nodes["wind"]["samples"], n);
    assert_eq!(nodes["wind"]["missing"], 4);
    assert_json_close(&nodes, &expected, 1e-9, "report");
    eprintln!(
        "replay ({method}): {n} samples in {:.1} s (peer {} s), {} Wh",
        started.elapsed().as_secs_f64(),
        summary["wall_s"],
        nodes["results"][0]["energy_wh"]
    );
}

#[test]
fn cyclone_replays_the_wind_steady_state() {
    cyclone_replays_the_wind(62, "steady-state", true);
}

#[test]
fn cyclone_replays_the_wind_dynamic() {
    cyclone_replays_the_wind(63, "dynamic", false);
}

/// (c) Cyclone replays 100 rows (steady-state) with one wind sample dropped (`--drop`) or
/// published twice (`--repeat`): the plant and the controller must stop within seconds with exit
/// code 1, naming the sample (`wind sample {got} arrived where {want} was expected`); the
/// accountant, short of that sample's energy, must go on waiting and write no report. The peer
/// itself ends once every wind reader has left (exit 0), or fails if the study completes anyway.
fn cyclone_replay_fault(domain: u16, fault: &str, seq: u64, got: u64, want: u64) {
    let started = Instant::now();
    let (start, n, method) = (5200, 100, "steady-state");
    let py = python();
    let bins = bin_dir();
    assert!(py.exists() && bins.exists());
    let tmp = tempfile::tempdir().expect("a temp dir");
    let wind = write_rows(tmp.path(), start, n);
    let wind_s = wind.to_string_lossy().into_owned();
    let report = tmp.path().join("report.json");

    let mut procs = Procs::new(tmp.path(), domain);
    let mut acc = vec![
        ("max_samples", n.to_string()),
        ("method", method.to_string()),
        ("wind_file", wind_s.clone()),
    ];
    acc.push(("report", report.to_string_lossy().into_owned()));
    procs.node("energy_accountant", &acc);
    procs.node(
        "generator_plant",
        &[("method", method.to_string()), ("gamma", "0.9".into())],
    );
    procs.node("regime_controller", &[("method", method.to_string())]);
    let mut peer = procs.peer(&[
        "replay".into(),
        "--csv".into(),
        wind_s,
        "--samples".into(),
        n.to_string(),
        "--window".into(),
        "16".into(),
        fault.into(),
        seq.to_string(),
    ]);
    // The peer's word for the fault, in its events and its summary.
    let kind = if fault == "--drop" {
        "dropped"
    } else {
        "repeated"
    };
    let event = format!("EVENT {kind} {seq}");
    let failing = ["generator_plant", "regime_controller"];
    let deadline = Instant::now() + READY_TIMEOUT + MATCH_TIMEOUT + FAULT_TIMEOUT;
    let mut fault_at: Option<Instant> = None;
    let mut exits: Vec<(&str, ExitStatus, Duration)> = Vec::new();
    while exits.len() < failing.len() {
        if fault_at.is_none() && peer.drain().contains(&event) {
            fault_at = Some(Instant::now());
        }
        for name in failing {
            if exits.iter().all(|(n, _, _)| *n != name)
                && let Some(st) = procs.status(name)
            {
                let Some(t) = fault_at else {
                    procs.fail(&format!("{name} exited ({st}) before `{event}`"));
                };
                exits.push((name, st, t.elapsed()));
            }
        }
        if let Some(st) = procs.status("energy_accountant") {
            procs.fail(&format!("the accountant exited ({st}) instead of waiting"));
        }
        if let Some(st) = procs.status("cyclone_peer").filter(|st| !st.success()) {
            procs.fail(&format!("the peer failed ({st}) before the nodes stopped"));
        }
        let now = Instant::now();
        if now > deadline || fault_at.is_some_and(|t| now > t + FAULT_TIMEOUT) {
            procs.fail(&format!(
                "{fault} {seq}: after {:?}, only {:?} of {failing:?} stopped; peer said:\n{}",
                fault_at.map(|t| t.elapsed()),
                exits.iter().map(|e| e.0).collect::<Vec<_>>(),
                peer.lines.join("\n")
            ));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let message = format!("wind sample {got} arrived where {want} was expected");
    for (name, st, _) in &exits {
        if st.code() != Some(1) {
            procs.fail(&format!("{name} exited with {st}, expected code 1"));
        }
        let log = std::fs::read_to_string(procs.log_path(name)).unwrap_or_default();
        if !log.contains(&message) {
            procs.fail(&format!("{name}'s stderr does not say `{message}`"));
        }
    }
    // The accountant has booked the samples before the fault and waits for the next one.
    std::thread::sleep(STUCK_FOR);
    if let Some(st) = procs.status("energy_accountant") {
        procs.fail(&format!("the accountant exited ({st}) instead of waiting"));
    }
    procs.kill("energy_accountant");
    assert!(
        !report.exists(),
        "the accountant wrote a report although sample {seq} was {kind}"
    );
    let acc_log = std::fs::read_to_string(procs.log_path("energy_accountant")).unwrap_or_default();
    assert!(
        !acc_log.contains("error"),
        "the accountant reported an error:\n{acc_log}"
    );

    let st = procs.wait_exit_watching("cyclone_peer", FAULT_TIMEOUT, false);
    let summary = peer.summary(&mut procs);
    if !st.success() {
        procs.fail(&format!(
            "the Cyclone replay failed ({st}): {}",
            serde_json::to_string_pretty(&summary).unwrap()
        ));
    }
    assert_eq!(summary["complete"], false);
    assert_eq!(summary["readers_left"], true);
    assert_eq!(summary[kind], serde_json::json!([seq]));
    assert!(num(&summary["published"]) > (seq + 1) as f64, "{summary}");
    let secs = |name: &str| {
        exits
            .iter()
            .find(|e| e.0 == name)
            .map_or(f64::NAN, |e| e.2.as_secs_f64())
    };
    eprintln!(
        "{fault} {seq}: plant stopped {:.3} s and controller {:.3} s after the fault; peer \
         published {}, accounted {}; {:.1} s in all",
        secs("generator_plant"),
        secs("regime_controller"),
        summary["published"],
        summary["samples_done"],
        started.elapsed().as_secs_f64()
    );
}

#[test]
fn cyclone_drops_a_wind_sample() {
    cyclone_replay_fault(64, "--drop", 40, 41, 40);
}

#[test]
fn cyclone_repeats_a_wind_sample() {
    cyclone_replay_fault(65, "--repeat", 40, 40, 41);
}

/// (d) The ROS graph as `ros2 node list` / `ros2 node info` and `/rosout` show it: Cyclone reads
/// `ros_discovery_info` (rmw_dds_common `ParticipantEntitiesInfo`, Jazzy's 16-byte Gid) and
/// `rt/rosout` (rcl_interfaces `Log`) while the four nodes run a 100-row study. Each node must
/// appear with namespace `/t` and its name, its participant's GUID as gid and at least one
/// writer gid, every writer the peer discovered on its topics (and `rosout`) listed among them;
/// each must log its start line at INFO (20) as logger `t.<name>`; each must leave the graph at
/// the end. The nodes start one at a time, the accountant first and the replay last, each once
/// the peer has its start line: nothing flows before the replay exists, and the node's
/// `/rosout` writer keeps rcl's history (KEEP_LAST 1000), so Cyclone gets the start line
/// whenever it matches.
#[test]
fn cyclone_sees_the_ros_graph() {
    let started = Instant::now();
    let (domain, start, n, method) = (66, 5000, 100, "steady-state");
    let py = python();
    let bins = bin_dir();
    assert!(py.exists() && bins.exists());
    let tmp = tempfile::tempdir().expect("a temp dir");
    let wind = write_rows(tmp.path(), start, n);
    let wind_s = wind.to_string_lossy().into_owned();
    let report = tmp.path().join("report.json");
    let mut procs = Procs::new(tmp.path(), domain);
    let shared = vec![
        ("max_samples", n.to_string()),
        ("method", method.to_string()),
        ("wind_file", wind_s.clone()),
    ];
    let mut acc = shared.clone();
    acc.push(("report", report.to_string_lossy().into_owned()));
    // (binary, parameters, start line)
    type NodeSpec<'a> = (&'a str, Vec<(&'a str, String)>, &'a str);
    let nodes: [NodeSpec; 4] = [
        ("energy_accountant", acc, "accounting "),
        (
            "generator_plant",
            vec![("method", method.to_string()), ("gamma", "0.9".into())],
            "plant ready",
        ),
        (
            "regime_controller",
            vec![("method", method.to_string())],
            "controller ready",
        ),
        ("wind_replay", shared, "replaying "),
    ];

    let mut peer = procs.peer(&["graph".into(), "--until-left".into()]);
    peer.wait_until(&mut procs, "the peer to be ready", READY_TIMEOUT, |l| {
        l.iter().any(|l| l == "EVENT ready")
    });
    for (bin, params, _) in &nodes {
        procs.node(bin, params);
        let event = format!("EVENT started {NS}/{bin}");
        peer.wait_until(
            &mut procs,
            &format!("{bin} in ros_discovery_info and its start line on /rosout"),
            MATCH_TIMEOUT,
            |l| l.contains(&event),
        );
    }
    let st = procs.wait_exit("cyclone_peer", PEER_EXIT_TIMEOUT);
    let summary = peer.summary(&mut procs);
    if !st.success() {
        procs.fail(&format!(
            "the Cyclone graph watcher failed ({st}): {}",
            serde_json::to_string_pretty(&summary).unwrap()
        ));
    }
    procs.wait_nodes(NODES_EXIT_TIMEOUT);
    assert_eq!(read_json(&report)["wind"]["samples"], n, "the study ran");

    let g = &summary["graph"];
    assert_eq!(g["gid_bytes"], 16, "Jazzy's Gid");
    let mut participants = Vec::new();
    let mut left = Vec::new();
    for (bin, _, line) in &nodes {
        let fq = format!("{NS}/{bin}");
        let node = &g["nodes"][&fq];
        assert!(node.is_object(), "{fq} not in the graph: {g}");
        assert_eq!(node["namespace"], NS, "{fq}");
        assert_eq!(node["name"], *bin, "{fq}");
        let p = node["participant"].as_str().unwrap_or_default();
        assert!(
            p.len() == 32 && p.ends_with("000001c1"),
            "{fq}: participant gid {p} is not a 16-byte participant GUID"
        );
        participants.push(p.to_string());
        assert!(num(&node["max_writers"]) >= 1.0, "{fq}: no writer gid");
        assert_eq!(
            node["logger"],
            format!("{}.{bin}", NS.trim_start_matches('/'))
        );
        assert_eq!(node["level"], 20, "{fq}: start line not at INFO");
        let got = node["start_line"].as_str().unwrap_or_default();
        assert!(got.starts_with(line), "{fq}: start line `{got}`");
        let how = node["left"].as_str().unwrap_or_default();
        assert!(
            how == "withdrawn" || how == "gone",
            "{fq} did not leave the graph: {node}"
        );
        left.push(format!("{bin} {how}"));
    }
    participants.sort();
    participants.dedup();
    assert_eq!(participants.len(), nodes.len(), "one participant per node");
    eprintln!(
        "graph: 4 nodes seen, logged and left in {:.1} s (peer {} s, {} ros_discovery_info \
         updates): {}",
        started.elapsed().as_secs_f64(),
        summary["wall_s"],
        g["updates"],
        left.join(", ")
    );
}
