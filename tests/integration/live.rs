//! Watching a run live: `turbine topics`, `turbine nodes` and `turbine echo` against our nodes
//! started by `turbine launch` and against a foreign publisher (Cyclone DDS from PyPI, the
//! `replay` mode of `tests/interop/cyclone_peer.py`), and the launcher's progress display.
//!
//! Each test has its own `ROS_DOMAIN_ID` (81–84), every wait is bounded, and every process is
//! stopped when a test ends, passed or not.

use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::sync::mpsc::{self, Receiver};
use std::time::{Duration, Instant};
use turbine_tests::BoundedOutput;

use turbine_tests::{
    command, data_file, drain_output, forward_lines, launch_file, python, stderr, stdout,
    wait_for_line, wait_timeout, workspace_root,
};

/// How long the nodes get to appear in discovery.
const DISCOVERY_TIMEOUT: Duration = Duration::from_secs(40);
/// Longest run of one `turbine topics|nodes|echo` (its own `--timeout`s are shorter).
const TOOL_TIMEOUT: Duration = Duration::from_secs(60);

/// A child stopped like Ctrl-C stops it (SIGINT: the launcher then stops its nodes), killed if
/// it does not end in time.
struct Interrupt(Child);

impl Drop for Interrupt {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = Command::new("kill")
                .args(["-INT", &self.0.id().to_string()])
                .status();
            if wait_timeout(&mut self.0, Duration::from_secs(15)).is_none() {
                let _ = self.0.kill();
            }
        }
        let _ = self.0.wait();
    }
}

/// Runs `turbine ARGS` on `domain`, bounded by [`TOOL_TIMEOUT`].
fn tool(domain: u16, args: &[&str]) -> Output {
    let mut child = command("turbine")
        .args(args)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("turbine runs");
    // Read both pipes while waiting (a full pipe would block the child).
    let out = child.stdout.take().expect("piped");
    let err = child.stderr.take().expect("piped");
    let read = |mut r: Box<dyn std::io::Read + Send>| {
        std::thread::spawn(move || {
            let mut v = Vec::new();
            let _ = r.read_to_end(&mut v);
            v
        })
    };
    let (out, err) = (read(Box::new(out)), read(Box::new(err)));
    let started = Instant::now();
    let status = match wait_timeout(&mut child, TOOL_TIMEOUT) {
        Some(s) => s,
        None => {
            let _ = child.kill();
            let _ = child.wait();
            panic!("turbine {args:?} still running after {TOOL_TIMEOUT:?}");
        }
    };
    eprintln!(
        "turbine {} — {:.2} s, {status}",
        args.join(" "),
        started.elapsed().as_secs_f64()
    );
    Output {
        status,
        stdout: out.join().unwrap_or_default(),
        stderr: err.join().unwrap_or_default(),
    }
}

/// Runs `turbine ARGS`, asserting success; its standard output.
fn tool_ok(domain: u16, args: &[&str]) -> String {
    let o = tool(domain, args);
    assert!(
        o.status.success(),
        "turbine {args:?}: {}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        stdout(&o),
        stderr(&o)
    );
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    stdout(&o)
}

/// Polls `turbine topics` until every line of `expected` is listed.
fn wait_for_topics(domain: u16, expected: &[&str], logs: &dyn Fn() -> String) -> String {
    let deadline = Instant::now() + DISCOVERY_TIMEOUT;
    loop {
        let out = tool_ok(domain, &["topics"]);
        if expected.iter().all(|e| out.lines().any(|l| l == *e)) {
            return out;
        }
        if Instant::now() > deadline {
            panic!(
                "after {DISCOVERY_TIMEOUT:?} `turbine topics` lists\n{out}\nnot all of {expected:?}{}",
                logs()
            );
        }
        std::thread::sleep(Duration::from_millis(300));
    }
}

/// The wind speeds of the bundled file by row (`None`: missing).
fn wind_rows() -> Vec<Option<f64>> {
    std::fs::read_to_string(data_file("la_haute_borne_R80711_2014_10min.csv"))
        .expect("the bundled wind file")
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).and_then(|v| v.trim().parse().ok()))
        .collect()
}

/// The YAML documents of `turbine echo` output, each as (key path, value) lines: nested keys
/// joined with `.`, array items as `key[]`.
fn yaml_docs(text: &str) -> Vec<Vec<(String, String)>> {
    assert!(text.ends_with("---\n"), "no closing ---:\n{text}");
    text.split("---\n")
        .filter(|d| !d.is_empty())
        .map(|doc| {
            let mut path: Vec<(usize, String)> = Vec::new();
            let mut out = Vec::new();
            for line in doc.lines() {
                let indent = line.len() - line.trim_start().len();
                let body = line.trim_start();
                if let Some(item) = body.strip_prefix("- ") {
                    let key = path.last().map(|(_, k)| k.clone()).unwrap_or_default();
                    out.push((format!("{key}[]"), item.to_string()));
                    continue;
                }
                path.retain(|(i, _)| *i < indent);
                let (k, v) = body.split_once(':').unwrap_or_else(|| panic!("`{line}`"));
                let full = match path.last() {
                    Some((_, parent)) => format!("{parent}.{k}"),
                    None => k.to_string(),
                };
                let v = v.trim();
                if v.is_empty() {
                    path.push((indent, full));
                } else {
                    out.push((full, v.to_string()));
                }
            }
            out
        })
        .collect()
}

fn get<'a>(doc: &'a [(String, String)], key: &str) -> &'a str {
    doc.iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
        .unwrap_or_else(|| panic!("no `{key}` in {doc:?}"))
}

/// A run of one turbine (`turbine.launch.yaml`, namespace /turbine, 5 processes) paced at
/// 20 samples/s (100 s): the three tools against it, as a user would run them.
#[test]
fn live_tools_watch_a_launched_turbine() {
    const DOMAIN: u16 = 81;
    let dir = tempfile::tempdir().unwrap();
    let out_log = dir.path().join("launch.out");
    let err_log = dir.path().join("launch.err");
    let launch = Interrupt(
        command("turbine")
            .args([
                "launch",
                &launch_file("turbine.launch.yaml"),
                "speedup:=12000",
                "max_samples:=2000",
            ])
            .env("ROS_DOMAIN_ID", DOMAIN.to_string())
            .stdin(Stdio::null())
            .stdout(std::fs::File::create(&out_log).unwrap())
            .stderr(std::fs::File::create(&err_log).unwrap())
            .spawn()
            .expect("turbine launch runs"),
    );
    let logs = || {
        format!(
            "\n--- launch stdout\n{}\n--- launch stderr\n{}",
            std::fs::read_to_string(&out_log).unwrap_or_default(),
            std::fs::read_to_string(&err_log).unwrap_or_default()
        )
    };
    let wind = "/turbine/wind [turbine_msgs/msg/WindSample]";
    let topics = wait_for_topics(
        DOMAIN,
        &[
            wind,
            "/turbine/generator_state [turbine_msgs/msg/GeneratorState]",
            "/turbine/torque_command [turbine_msgs/msg/TorqueCommand]",
            "/turbine/sample_energy [turbine_msgs/msg/SampleEnergy]",
            "/turbine/energy [turbine_msgs/msg/EnergyReport]",
            "/turbine/study_progress [turbine_msgs/msg/StudyProgress]",
            "/rosout [rcl_interfaces/msg/Log]",
            "/parameter_events [rcl_interfaces/msg/ParameterEvent]",
        ],
        &logs,
    );
    eprintln!("turbine topics:\n{topics}");
    let names: Vec<&str> = topics
        .lines()
        .map(|l| l.split(' ').next().unwrap())
        .collect();
    let mut sorted = names.clone();
    sorted.sort();
    assert_eq!(names, sorted, "topics sorted by name");
    assert!(
        names
            .iter()
            .all(|n| n.starts_with('/') && !n.contains("/_"))
    );
    let clock = topics
        .lines()
        .find(|l| l.starts_with("/clock ["))
        .expect("/clock listed");
    // Exactly one type on /clock (no node, nor this tool, subscribes it as
    // builtin_interfaces/msg/Time, as ros2-client's spinner would).
    assert_eq!(clock, "/clock [rosgraph_msgs/msg/Clock]");
    assert_eq!(
        tool_ok(DOMAIN, &["topics", "-c"]).trim(),
        names.len().to_string()
    );

    // ros2 node list: the four nodes (this tool's own hidden node is left out, with or
    // without --all).
    let nodes = tool_ok(DOMAIN, &["nodes"]);
    eprintln!("turbine nodes:\n{nodes}");
    assert_eq!(
        nodes.lines().collect::<Vec<_>>(),
        [
            "/turbine/energy_accountant",
            "/turbine/generator_plant",
            "/turbine/regime_controller",
            "/turbine/torque_monitor",
            "/turbine/wind_replay"
        ],
        "{}",
        logs()
    );
    assert_eq!(tool_ok(DOMAIN, &["nodes", "--all", "-c"]).trim(), "5");

    // ros2 topic echo --once: one YAML document, the fields in .msg order.
    let once = tool_ok(
        DOMAIN,
        &["echo", "/turbine/wind", "--once", "--timeout", "30"],
    );
    eprintln!("turbine echo /turbine/wind --once:\n{once}");
    let docs = yaml_docs(&once);
    assert_eq!(docs.len(), 1, "{once}");
    let keys: Vec<&str> = docs[0].iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(
        keys,
        [
            "header.stamp.sec",
            "header.stamp.nanosec",
            "header.frame_id",
            "sequence",
            "total",
            "valid",
            "measured_speed",
            "true_speed",
            "duration",
            "turbulence_intensity",
            "turbulence_seed"
        ]
    );
    assert!(once.starts_with("header:\n  stamp:\n    sec: "), "{once}");
    assert_eq!(get(&docs[0], "header.frame_id"), "''");
    assert_eq!(get(&docs[0], "total"), "2000");
    assert_eq!(get(&docs[0], "duration"), "600.0");
    let seq: usize = get(&docs[0], "sequence").parse().unwrap();
    let rows = wind_rows();
    match rows[seq] {
        Some(v) => {
            assert_eq!(get(&docs[0], "valid"), "true");
            assert_eq!(get(&docs[0], "measured_speed").parse::<f64>().unwrap(), v);
        }
        None => assert_eq!(get(&docs[0], "valid"), "false"),
    }
    let sec: i64 = get(&docs[0], "header.stamp.sec").parse().unwrap();
    assert_eq!(
        sec,
        1_388_534_400 + 600 * seq as i64,
        "2014-01-01 + sequence × 10 min"
    );

    // --csv --count 2 (a relative name is taken from /): the header line, then values only.
    let csv = tool_ok(
        DOMAIN,
        &[
            "echo",
            "turbine/energy",
            "--csv",
            "--csv-header",
            "--count",
            "2",
            "--timeout",
            "30",
        ],
    );
    eprintln!("turbine echo turbine/energy --csv --csv-header --count 2:\n{csv}");
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 3, "{csv}");
    assert_eq!(
        lines[0],
        "header.stamp.sec,header.stamp.nanosec,header.frame_id,turbine,gamma,samples_accounted,\
         samples_total,energy_by_regime[0],energy_by_regime[1],energy_by_regime[2],\
         energy_by_regime[3],energy,earnings"
    );
    for l in &lines[1..] {
        let v: Vec<&str> = l.split(',').collect();
        assert_eq!(v.len(), 13, "{l}");
        assert_eq!(v[3], "/turbine");
        assert_eq!(v[6], "2000");
        assert!(v[11].parse::<f64>().unwrap() >= 0.0, "{l}");
    }

    // A type this tool does not know: a clear error naming the topic and the type, exit 1.
    let o = tool(
        DOMAIN,
        &["echo", "/parameter_events", "--once", "--timeout", "30"],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("[/parameter_events]") && err.contains("rcl_interfaces/msg/ParameterEvent"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");

    // A topic nobody publishes: the ros2 warning, then exit 1 at --timeout.
    let o = tool(DOMAIN, &["echo", "/turbine/nothing", "--timeout", "3"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("WARNING: topic [/turbine/nothing] does not appear to be published yet"),
        "{err}"
    );
    assert!(err.contains("is not published"), "{err}");
    assert!(stdout(&o).is_empty());

    // The run is still going (paced): the tools disturbed nothing.
    drop(launch);
    let err = std::fs::read_to_string(&err_log).unwrap_or_default();
    assert!(!err.contains("died"), "{}", logs());
}

/// Waits for a line of the peer starting with `prefix`.
fn wait_line(rx: &Receiver<String>, prefix: &str, timeout: Duration, log: &Path) -> String {
    let deadline = Instant::now() + timeout;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match rx.recv_timeout(left) {
            Ok(l) if l.starts_with(prefix) => return l,
            Ok(_) => {}
            Err(e) => panic!(
                "no `{prefix}` from the Cyclone peer ({e}); its log:\n{}",
                std::fs::read_to_string(log).unwrap_or_default()
            ),
        }
    }
}

/// Cyclone DDS (a DDS nobody here wrote) publishes the wind as a foreign ROS 2 node would:
/// `turbine topics` lists it with the type mapped back, `turbine echo` adapts to Cyclone's
/// offer (RELIABLE, TRANSIENT_LOCAL, history 48) and prints what Cyclone wrote, and `turbine
/// nodes` shows no node (Cyclone publishes no `ros_discovery_info`, as a bare DDS app).
#[test]
fn live_tools_read_a_foreign_cyclone_publisher() {
    const DOMAIN: u16 = 82;
    const WINDOW: usize = 16;
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("cyclone_peer.log");
    let mut child = Command::new(python())
        .arg(workspace_root().join("tests/interop/cyclone_peer.py"))
        .args([
            "replay",
            "--samples",
            "100",
            "--ns",
            "/t",
            "--timeout",
            "90",
        ])
        .args([
            "--window",
            &WINDOW.to_string(),
            "--domain",
            &DOMAIN.to_string(),
        ])
        .env("ROS_DOMAIN_ID", DOMAIN.to_string())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .expect("the python peer starts");
    let peer_out = child.stdout.take().expect("piped");
    let _peer = Interrupt(child);
    let (tx, rx) = mpsc::channel();
    forward_lines(peer_out, tx);
    wait_line(
        &rx,
        &format!("EVENT published {WINDOW}"),
        Duration::from_secs(60),
        &log,
    );

    let logs = || std::fs::read_to_string(&log).unwrap_or_default();
    let topics = wait_for_topics(
        DOMAIN,
        &[
            "/t/wind [turbine_msgs/msg/WindSample]",
            "/clock [rosgraph_msgs/msg/Clock]",
            "/t/study_progress [turbine_msgs/msg/StudyProgress]",
        ],
        &logs,
    );
    eprintln!("turbine topics (Cyclone):\n{topics}");
    assert_eq!(topics.lines().count(), 3, "{topics}");

    let yaml = tool_ok(
        DOMAIN,
        &[
            "echo",
            "/t/wind",
            "--count",
            &WINDOW.to_string(),
            "--timeout",
            "30",
        ],
    );
    let docs = yaml_docs(&yaml);
    assert_eq!(docs.len(), WINDOW, "{yaml}");
    let rows = wind_rows();
    for (i, d) in docs.iter().enumerate() {
        // TRANSIENT_LOCAL adapted: the history from the first sample on, in order.
        assert_eq!(get(d, "sequence"), i.to_string(), "{yaml}");
        assert_eq!(get(d, "total"), "100");
        assert_eq!(
            get(d, "header.stamp.sec"),
            (1_388_534_400 + 600 * i).to_string()
        );
        assert_eq!(
            get(d, "valid"),
            if rows[i].is_some() { "true" } else { "false" }
        );
        assert_eq!(
            get(d, "measured_speed").parse::<f64>().unwrap(),
            rows[i].unwrap_or(0.0)
        );
    }
    eprintln!(
        "turbine echo /t/wind (Cyclone), first document:\n{}",
        yaml.split("---\n").next().unwrap()
    );

    let csv = tool_ok(
        DOMAIN,
        &["echo", "/t/wind", "--csv", "--once", "--timeout", "30"],
    );
    assert_eq!(
        csv.trim(),
        format!(
            "1388534400,0,,0,100,True,{v},{v},600.0,0.0,0",
            v = rows[0].unwrap()
        ),
    );

    assert_eq!(tool_ok(DOMAIN, &["nodes"]), "", "Cyclone is a bare DDS app");
}

/// `--progress=always` without a terminal: plain progress lines on stderr from the
/// accountant's `/study_progress` (paper study: 6 participants with its containers, the launcher
/// the 7th);
/// `--quiet` turns them off and keeps the launcher out of the domain.
#[test]
fn live_launch_shows_the_progress() {
    const DOMAIN: u16 = 83;
    let run = |extra: &[&str]| {
        let mut cmd = command("turbine");
        cmd.args([
            "launch",
            &launch_file("paper_study.launch.yaml"),
            "max_samples:=2000",
            "--progress=always",
        ])
        .args(extra)
        .env("ROS_DOMAIN_ID", DOMAIN.to_string())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
        let started = Instant::now();
        let child = cmd.spawn().expect("turbine launch runs");
        let mut guard = Interrupt(child);
        let (out, err) = drain_output(&mut guard.0);
        let status = wait_timeout(&mut guard.0, Duration::from_secs(120)).expect("launch ends");
        let (out, err) = (out.join().unwrap(), err.join().unwrap());
        assert!(status.success(), "{status}\n{out}\n{err}");
        eprintln!("launch {extra:?}: {:.1} s", started.elapsed().as_secs_f64());
        (out, err)
    };
    let (out, err) = run(&[]);
    let progress: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("[launch] progress: "))
        .collect();
    eprintln!("{}", progress.join("\n"));
    let last = progress
        .last()
        .unwrap_or_else(|| panic!("no progress line:\n{err}"));
    assert!(
        last.contains("  2000/2000 samples (100.0 %)  ") && last.contains(" samples/s  done in "),
        "{last}"
    );
    // The simulated time of the last sample: 2000 × 10 min after 2014-01-01.
    assert!(
        last.starts_with("[launch] progress: 2014-01-14 21:20Z  "),
        "{last}"
    );
    for l in &progress {
        assert!(l.contains(" samples/s  "), "{l}");
    }
    // The launcher's own lines are where they were.
    assert!(out.contains("[launch] all 6 processes finished"), "{out}");
    assert!(out.contains("[launch] started /wind_replay (pid "), "{out}");

    let (out, err) = run(&["--quiet"]);
    assert!(!err.contains("[launch] progress"), "{err}");
    assert!(out.contains("[launch] all 6 processes finished"), "{out}");
}

/// `/rosout` keeps rcl's history (RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 1000): an echo that joins
/// after a node has logged two lines gets both, in order, also after another reader has
/// acknowledged them (ros2-client's own writer then kept only the last one).
#[test]
fn a_late_rosout_echo_sees_the_history() {
    const DOMAIN: u16 = 85;
    let bag = tempfile::tempdir().unwrap();
    // With `record`, the plant logs where it records and then that it is ready; then it waits.
    let plant = command("generator_plant")
        .args(["--ros-args", "-p"])
        .arg(format!("record:={}", bag.path().join("bag").display()))
        .env("ROS_DOMAIN_ID", DOMAIN.to_string())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut plant = Interrupt(plant);
    let (tx, rx) = mpsc::channel();
    forward_lines(plant.0.stderr.take().unwrap(), tx);
    let mut seen = Vec::new();
    wait_for_line(&rx, &mut seen, "plant ready", DISCOVERY_TIMEOUT);
    // Twice: RustDDS keeps what no reader has acknowledged whatever the depth, so only an echo
    // after a first one that acknowledged both lines shows the depth the writer keeps.
    for _ in 0..2 {
        let out = tool_ok(
            DOMAIN,
            &["echo", "/rosout", "--count", "2", "--timeout", "5"],
        );
        let docs = yaml_docs(&out);
        let msgs: Vec<&str> = docs.iter().map(|d| get(d, "msg")).collect();
        assert_eq!(msgs.len(), 2, "{out}");
        assert!(msgs[0].contains("recorded into"), "{out}");
        assert!(msgs[1].contains("plant ready"), "{out}");
        assert!(
            docs.iter().all(|d| get(d, "name") == "generator_plant"),
            "{out}"
        );
    }
}

/// Bad input: clear messages and exit codes (clap's 2 for bad arguments, 1 otherwise).
#[test]
fn live_tools_refuse_bad_input() {
    const DOMAIN: u16 = 84;
    let fails = |args: &[&str], code: i32, expected: &str| {
        let o = tool(DOMAIN, args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(code), "{args:?}: {err}");
        assert!(
            err.contains(expected),
            "{args:?}: expected `{expected}` in {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    };
    fails(
        &["echo", "/wind", "--count", "0"],
        2,
        "invalid value '0' for '--count <N>'",
    );
    fails(
        &["echo", "/wind", "--count", "ten"],
        2,
        "invalid value 'ten' for '--count <N>'",
    );
    fails(
        &["echo", "/wind", "--once", "--count", "2"],
        2,
        "cannot be used with",
    );
    fails(&["echo", "/wind", "--csv-header"], 2, "--csv");
    fails(
        &["echo", "/wind", "--timeout=-1"],
        1,
        "--timeout: a positive number of seconds expected",
    );
    fails(&["topics", "--spin-time", "0"], 1, "--spin-time");
    let o = command("turbine")
        .args(["nodes"])
        .env("ROS_DOMAIN_ID", "999")
        .bounded_output()
        .expect("turbine runs");
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("ROS_DOMAIN_ID=`999`"), "{}", stderr(&o));
}
