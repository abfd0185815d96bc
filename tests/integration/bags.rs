//! Recorded runs: a study recorded with `record:=DIR` (rosbag2, MCAP) and read back by our
//! `turbine report` and by readers nobody here wrote (Python `rosbags`, `mcap` +
//! `mcap-ros2-support`, `pymcap-cli doctor`); a bag rewritten by rosbags' own writer; broken
//! bags; a study recorded in one container. ROS domains 66 and 90–95.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;
use turbine_tests::BoundedOutput;

use serde_json::Value;
use turbine_tests::{
    KillOnDrop, assert_fails_with, assert_results_match, assert_same_study, check_bag, command,
    data_file, drain_output, finish_drained, head_of, launch_file, python_readers, target_dir,
    wait_success, workspace_root,
};

const WIND: &str = "la_haute_borne_R80711_2014_10min.csv";

/// Launches the paper study on `rows` rows with `record:=DIR`; returns the live report and the
/// launcher's output.
fn record_study(
    dir: &Path,
    rows: usize,
    domain: u32,
    extra: &[&str],
    timeout: Duration,
) -> (Value, String) {
    let wind = head_of(WIND, rows, dir);
    let report = dir.join("live.json");
    let mut cmd = command("turbine");
    cmd.arg("launch")
        .arg(launch_file("paper_study.launch.yaml"))
        .arg(format!("wind:={}", wind.display()))
        .arg(format!("report:={}", report.display()))
        .arg(format!("record:={}", dir.join("bag").display()))
        // Without the monitors (one generator state per sample; the monitored study is
        // `a_study_recorded_with_its_monitors_…`), unless `extra` says otherwise.
        .arg("monitor:=false")
        .args(extra)
        .arg("--quiet")
        .env("ROS_DOMAIN_ID", domain.to_string())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let mut guard = KillOnDrop(cmd.spawn().unwrap());
    let drained = drain_output(&mut guard.0);
    let (status, out, err) = finish_drained(&mut guard.0, drained, timeout);
    let text = format!("{out}{err}");
    let status = status.unwrap_or_else(|| panic!("study did not finish in {timeout:?}\n{text}"));
    assert!(status.success(), "study failed: {status}\n{text}");
    let live = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    (live, text)
}

fn report_of(bag: &Path, extra: &[&str]) -> Value {
    let json = bag.with_extension("report.json");
    let o = command("turbine")
        .arg("report")
        .arg(bag)
        .arg("--json")
        .arg(&json)
        .args(extra)
        .bounded_output()
        .unwrap();
    assert!(
        o.status.success(),
        "turbine report {}: {}",
        bag.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap()
}

fn counts(readers: &Value, reader: &str) -> serde_json::Map<String, Value> {
    readers[reader]["counts"].as_object().unwrap().clone()
}

/// Waits (at most 30 s) for a recorder that stops by itself, asserts its success and returns
/// its standard error.
fn finished_recorder(recorder: &mut KillOnDrop, what: &str) -> String {
    wait_success(&mut recorder.0, Duration::from_secs(30), what)
}

fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap();
    assert_eq!(&b[1..4], b"PNG", "{}", path.display());
    let be = |i: usize| u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    (be(16), be(20))
}

/// A count from the recorder's closing line (`bag … finished: N messages (/topic n, …)`).
fn recorded_count(output: &str, topic: &str) -> u64 {
    let line = output
        .lines()
        .find(|l| l.contains("finished:") && l.contains(" messages ("))
        .unwrap_or_else(|| panic!("no closing line of the recorder\n{output}"));
    let at = line
        .find(&format!("{topic} "))
        .unwrap_or_else(|| panic!("{topic} not in {line}"));
    line[at + topic.len() + 1..]
        .split([',', ')'])
        .next()
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or_else(|| panic!("no count of {topic} in {line}"))
}

/// With the monitors the plants also publish each sample's settled state, after the starting
/// states of the samples already waiting: the recorder's acknowledgements must release the
/// states in the order they were published, or a plant's window fills and the study stalls
/// (it did, within the first 100–2 900 samples of every full-year run). The bag keeps each
/// monitor's summaries, and the report from the bag has the live report's monitor sections.
#[test]
fn a_study_recorded_with_its_monitors_keeps_every_state_and_its_monitor_findings() {
    let dir = tempfile::tempdir().unwrap();
    let rows = 4464;
    let (live, out) = record_study(
        dir.path(),
        rows,
        99,
        &["monitor:=true"],
        Duration::from_secs(240),
    );
    assert!(!out.contains("going on without it"), "{out}");
    let results = live["results"].as_array().unwrap();
    assert_eq!(results.len(), 4);
    for r in results {
        assert!(r["monitor"]["gamma_hat"].is_number(), "{r}");
    }
    for ns in ["/gamma_1_0", "/gamma_0_9", "/gamma_0_8", "/gamma_0_7"] {
        // Every sample of the month is valid: a starting and a settled state each.
        let states = recorded_count(&out, &format!("{ns}/generator_state"));
        assert_eq!(states, 2 * rows as u64, "{ns}");
        assert_eq!(
            recorded_count(&out, &format!("{ns}/torque_command")),
            rows as u64
        );
        assert_eq!(
            recorded_count(&out, &format!("{ns}/sample_energy")),
            rows as u64
        );
        assert_eq!(
            recorded_count(&out, &format!("{ns}/monitor_sample")),
            rows as u64
        );
    }
    let from_bag = report_of(&dir.path().join("bag"), &[]);
    assert_same_study(&live, &from_bag);
    for (l, b) in results.iter().zip(from_bag["results"].as_array().unwrap()) {
        assert_eq!(l["gamma"], b["gamma"]);
        assert_eq!(l["monitor"], b["monitor"], "γ {}", l["gamma"]);
    }
    // The γ = 0.7 turbine's monitor raised its alarm; the bag's report says so too.
    let alarms = &from_bag["results"][3]["monitor"]["alarms"];
    assert!(!alarms.as_array().unwrap().is_empty(), "{alarms}");
}

/// The recorder composed with the whole study (`composition:=host`): it takes every sample
/// within the process, and the bag holds what the per-turbine layout's recorder writes over DDS
/// (the counts of the monitored study above), from which `turbine report` rebuilds the study.
#[test]
fn a_study_recorded_in_one_container_keeps_every_message() {
    let dir = tempfile::tempdir().unwrap();
    let rows = 4464;
    let (live, out) = record_study(
        dir.path(),
        rows,
        66,
        &["monitor:=true", "composition:=host"],
        Duration::from_secs(240),
    );
    assert!(out.contains("[launch] all 1 processes finished"), "{out}");
    assert_eq!(recorded_count(&out, "/wind"), rows as u64);
    assert_eq!(recorded_count(&out, "/clock"), rows as u64);
    for ns in ["/gamma_1_0", "/gamma_0_9", "/gamma_0_8", "/gamma_0_7"] {
        assert_eq!(
            recorded_count(&out, &format!("{ns}/generator_state")),
            2 * rows as u64,
            "{ns}"
        );
        for topic in ["torque_command", "sample_energy", "monitor_sample"] {
            assert_eq!(
                recorded_count(&out, &format!("{ns}/{topic}")),
                rows as u64,
                "{ns}/{topic}"
            );
        }
    }
    let from_bag = report_of(&dir.path().join("bag"), &[]);
    assert_same_study(&live, &from_bag);
    for (l, b) in live["results"]
        .as_array()
        .unwrap()
        .iter()
        .zip(from_bag["results"].as_array().unwrap())
    {
        assert_eq!(l["monitor"], b["monitor"], "γ {}", l["gamma"]);
    }
}

#[test]
fn recorded_month_equals_the_live_report_for_us_and_for_foreign_readers() {
    let dir = tempfile::tempdir().unwrap();
    let (live, _) = record_study(dir.path(), 4464, 90, &[], Duration::from_secs(240));
    let bag = dir.path().join("bag");
    let meta = std::fs::read_to_string(bag.join("metadata.yaml")).unwrap();
    assert!(meta.contains("  version: 9\n"), "{meta}");
    assert!(bag.join("bag_0.mcap").exists());

    // Our report from the bag = the live report; figures and CSV on the way.
    let figs = dir.path().join("figs");
    let csv = dir.path().join("series.csv");
    let from_bag = report_of(
        &bag,
        &[
            "--out",
            figs.to_str().unwrap(),
            "--csv",
            csv.to_str().unwrap(),
            "--size",
            "900x600",
        ],
    );
    assert_same_study(&live, &from_bag);
    let pngs: Vec<PathBuf> = std::fs::read_dir(&figs)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    assert!(pngs.len() >= 5, "{pngs:?}");
    for p in &pngs {
        assert_eq!(png_size(p), (900, 600), "{}", p.display());
        assert!(p.with_extension("svg").exists());
    }
    let rows = std::fs::read_to_string(&csv).unwrap();
    let mut lines = rows.lines();
    assert_eq!(
        lines.next().unwrap(),
        "time,sequence,turbine,gamma,wind_speed_mps,valid,regime,energy_wh,mean_power_w,control_steps"
    );
    assert_eq!(lines.count(), 4 * 4464);

    // Foreign readers decode every message; counts = what was published.
    let readers = python_readers(&bag);
    for reader in ["rosbags", "mcap"] {
        let c = counts(&readers, reader);
        assert_eq!(c["/wind"], 4464, "{reader}");
        assert_eq!(c["/clock"], 4464, "{reader}");
        assert_eq!(
            readers[reader]["wind"][1],
            (0..4464u64).sum::<u64>(),
            "{reader}: every sequence once"
        );
        for ns in ["/gamma_1_0", "/gamma_0_9", "/gamma_0_8", "/gamma_0_7"] {
            assert_eq!(c[&format!("{ns}/sample_energy")], 4464, "{reader} {ns}");
            // Steady-state without a monitor: one state and one command per valid sample.
            assert_eq!(c[&format!("{ns}/generator_state")], 4464, "{reader} {ns}");
            assert_eq!(c[&format!("{ns}/torque_command")], 4464, "{reader} {ns}");
            // Running totals every 144 samples and at the end.
            assert_eq!(c[&format!("{ns}/energy")], 31, "{reader} {ns}");
            let joules = readers[reader]["energy_j"][&format!("{ns}/sample_energy")]
                .as_f64()
                .unwrap();
            let row = live["results"]
                .as_array()
                .unwrap()
                .iter()
                .find(|r| {
                    format!(
                        "/gamma_{}",
                        format!("{:.1}", r["gamma"].as_f64().unwrap()).replace('.', "_")
                    ) == ns
                })
                .unwrap();
            let wh = row["energy_wh"].as_f64().unwrap();
            assert!(
                (joules / 3600.0 - wh).abs() <= 1e-9 * wh,
                "{reader} {ns}: {} Wh vs live {wh} Wh",
                joules / 3600.0
            );
        }
    }
    assert_eq!(readers["mcap"]["header"]["profile"], "ros2");

    // The MCAP file passes the spec checks of pymcap-cli.
    let doctor = Command::new(target_dir().join("pyenv/bin/pymcap-cli"))
        .arg("doctor")
        .arg(bag.join("bag_0.mcap"))
        .bounded_output()
        .unwrap();
    assert!(
        doctor.status.success(),
        "pymcap-cli doctor: {}{}",
        String::from_utf8_lossy(&doctor.stdout),
        String::from_utf8_lossy(&doctor.stderr)
    );

    // The same messages written by rosbags' own writer: our report reads that bag too.
    let foreign = dir.path().join("rosbags_bag");
    let o = check_bag(&[Path::new("--rewrite"), &bag, &foreign]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let from_foreign = report_of(&foreign, &[]);
    assert_results_match(&live, &from_foreign, 1e-12);

    // Truncated and broken bags: clear errors naming the file, no panic.
    let mcap = bag.join("bag_0.mcap");
    let bytes = std::fs::read(&mcap).unwrap();
    std::fs::write(&mcap, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let o = command("turbine")
        .arg("report")
        .arg(&bag)
        .bounded_output()
        .unwrap();
    assert_fails_with(&o, "bag_0.mcap");
    std::fs::remove_file(bag.join("metadata.yaml")).unwrap();
    let o = command("turbine")
        .arg("report")
        .arg(&bag)
        .bounded_output()
        .unwrap();
    assert_fails_with(&o, "no metadata.yaml");
}

#[test]
fn recorded_dynamic_days_for_humble_lose_no_control_step() {
    let dir = tempfile::tempdir().unwrap();
    // Two days: about 12 000 control steps per turbine (the rest fast-forwarded), each a state
    // and a command.
    let (live, text) = record_study(
        dir.path(),
        288,
        91,
        &["method:=dynamic", "record_version:=5"],
        Duration::from_secs(180),
    );
    assert!(
        text.contains("bag_recorder") && text.contains("finished"),
        "{text}"
    );
    let bag = dir.path().join("bag");
    let meta = std::fs::read_to_string(bag.join("metadata.yaml")).unwrap();
    assert!(meta.contains("  version: 5\n"), "{meta}");
    assert!(
        meta.contains("offered_qos_profiles: \"- history: 1\\n"),
        "{meta}"
    );
    let from_bag = report_of(&bag, &[]);
    assert_same_study(&live, &from_bag);

    let readers = python_readers(&bag);
    for reader in ["rosbags", "mcap"] {
        let c = counts(&readers, reader);
        for row in live["dynamic_vs_steady_state"].as_array().unwrap() {
            let g = row["gamma"].as_f64().unwrap();
            let ns = format!("/gamma_{}", format!("{g:.1}").replace('.', "_"));
            // One state and one command per control step: every step is in the bag.
            let steps = row["stats"]["control_steps"].as_u64().unwrap();
            assert!(steps > 2 * 288, "{steps}");
            assert_eq!(c[&format!("{ns}/generator_state")], steps, "{reader} {ns}");
            assert_eq!(c[&format!("{ns}/torque_command")], steps, "{reader} {ns}");
            assert_eq!(c[&format!("{ns}/sample_energy")], 288, "{reader} {ns}");
        }
    }
}

#[test]
fn reports_of_bags_that_are_no_study_are_clear_errors() {
    let sample = workspace_root().join("nodes/turbine_bag/tests/data/sample_bag");
    let o = command("turbine")
        .arg("report")
        .arg(&sample)
        .bounded_output()
        .unwrap();
    assert_fails_with(&o, "no turbine_msgs/msg/WindSample topic");
    let dir = tempfile::tempdir().unwrap();
    let o = command("turbine")
        .arg("report")
        .arg(dir.path())
        .bounded_output()
        .unwrap();
    assert_fails_with(&o, "no metadata.yaml");
    let o = command("turbine")
        .arg("report")
        .arg(data_file(WIND))
        .bounded_output()
        .unwrap();
    assert_fails_with(&o, "not a readable MCAP file");
    let o = command("turbine")
        .args(["report", "x", "--size", "10x10"])
        .bounded_output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "clap usage error");
    // Nothing asked for: said before any bag is read.
    let o = command("turbine")
        .args(["report", "no_such_bag", "--quiet"])
        .bounded_output()
        .unwrap();
    assert_fails_with(&o, "nothing to do: --quiet without --json, --csv or --out");
}

#[test]
fn turbine_record_all_records_a_running_study_until_it_completes() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("all");
    let mut rec = command("turbine");
    rec.args(["record", "--all", "-o"])
        .arg(&bag)
        .env("ROS_DOMAIN_ID", "92")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let mut recorder = KillOnDrop(rec.spawn().unwrap());
    // A second recorder with named topics (one that nobody publishes).
    let named = dir.path().join("named");
    let mut rec = command("turbine");
    rec.args(["record", "-o"])
        .arg(&named)
        .args([
            "/wind",
            "/gamma_0_9/sample_energy",
            "/gamma_0_9/energy",
            "/nobody",
        ])
        .env("ROS_DOMAIN_ID", "92")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    let mut named_recorder = KillOnDrop(rec.spawn().unwrap());
    // The study, without `record:=`: the plants wait for this recorder only from its first
    // acknowledgement on, so the study is paced (100 samples/s) to let it join in time.
    let wind = head_of(WIND, 600, dir.path());
    let o = command("turbine")
        .arg("launch")
        .arg(launch_file("paper_study.launch.yaml"))
        .arg(format!("wind:={}", wind.display()))
        .arg("speedup:=60000")
        .arg("monitor:=false")
        .arg("--quiet")
        .env("ROS_DOMAIN_ID", "92")
        .bounded_output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = finished_recorder(
        &mut recorder,
        "the recorder stops when the study is complete",
    );
    assert!(
        err.contains("recording 19 topic(s) and every other of a known type"),
        "{err}"
    );
    assert!(
        err.contains("not recording /rosout: type rcl_interfaces/msg/Log is unknown"),
        "{err}"
    );
    let readers = python_readers(&bag);
    let c = counts(&readers, "rosbags");
    assert_eq!(c["/wind"], 600);
    assert_eq!(readers["rosbags"]["wind"][1], (0..600u64).sum::<u64>());
    for ns in ["/gamma_1_0", "/gamma_0_9", "/gamma_0_8", "/gamma_0_7"] {
        assert_eq!(c[&format!("{ns}/sample_energy")], 600, "{ns}");
        assert_eq!(c[&format!("{ns}/generator_state")], 600, "{ns}");
    }
    // And the recording is a complete study.
    let r = report_of(&bag, &[]);
    assert_eq!(r["wind"]["samples"], 600);

    let err = finished_recorder(&mut named_recorder, "the second recorder stops too");
    assert!(
        err.contains("never published, not in the bag: /nobody"),
        "{err}"
    );
    let readers = python_readers(&named);
    let c = counts(&readers, "mcap");
    assert_eq!(c.len(), 3, "{c:?}");
    assert_eq!(c["/wind"], 600);
    assert_eq!(c["/gamma_0_9/sample_energy"], 600);
    assert_eq!(c["/gamma_0_9/energy"], 5);
}
