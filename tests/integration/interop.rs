//! Interop with a DDS implementation nobody here wrote: Eclipse Cyclone DDS through its Python
//! binding (PyPI `cyclonedds`, installed into `target/pyenv` by `scripts/setup-test-deps`).
//! `tests/interop/cyclone_peer.py` builds its types from our .msg files at run time and
//!
//! * `observe`s the four nodes (every topic, every value checked against the wind file), and
//! * `replay`s the wind itself, as a foreign publisher the three other nodes must accept; their
//!   report must then equal the in-process `turbine study` on the same rows.
//!
//! Each test has its own `ROS_DOMAIN_ID` (61–63), every wait is bounded, and every child process
//! is killed when a test fails (the [`Procs`] guard).

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::OnceLock;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use serde_json::Value;
use turbine_tests::{data_file, workspace_root};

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

fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace_root().join("target"))
}

/// Builds the node binaries (once per test process) and returns the directory holding them.
fn nodes_bin_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let status = Command::new(cargo)
            .current_dir(workspace_root())
            .args(["build", "--quiet", "-p", "turbine_nodes", "--bins"])
            .status()
            .expect("cargo runs");
        assert!(status.success(), "building the node binaries failed");
        target_dir().join("debug")
    })
}

/// Runs `scripts/setup-test-deps` (once per test process) and returns the venv's python.
fn python() -> &'static Path {
    static PY: OnceLock<PathBuf> = OnceLock::new();
    PY.get_or_init(|| {
        let script = workspace_root().join("scripts").join("setup-test-deps");
        let out = Command::new("bash")
            .arg(&script)
            .current_dir(workspace_root())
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
        let mut c = self.command(bin, &nodes_bin_dir().join(bin));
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
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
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

    /// Waits until the named child exits, failing on timeout or when another child fails first.
    fn wait_exit(&mut self, name: &str, timeout: Duration) -> ExitStatus {
        let deadline = Instant::now() + timeout;
        loop {
            let i = self
                .children
                .iter()
                .position(|(n, _)| n == name)
                .unwrap_or_else(|| panic!("no process {name}"));
            match self.children[i].1.try_wait() {
                Ok(Some(st)) => return st,
                Ok(None) => {}
                Err(e) => self.fail(&format!("waiting for {name}: {e}")),
            }
            if let Some((other, st)) = self.crashed().filter(|(other, _)| other != name) {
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
    let bins = nodes_bin_dir();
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
    let bins = nodes_bin_dir();
    assert!(py.exists() && bins.exists());
    let tmp = tempfile::tempdir().expect("a temp dir");
    let wind = write_rows(tmp.path(), start, n);
    let wind_s = wind.to_string_lossy().into_owned();
    let report = tmp.path().join("report.json");
    let inproc = tmp.path().join("in_process.json");

    let o = turbine_tests::turbine(&[
        "study",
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
