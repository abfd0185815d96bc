//! Hostile network input: a foreign participant (Cyclone DDS from PyPI, the `garbage` mode of
//! `tests/interop/cyclone_peer.py`) publishes samples under our type names that do not decode,
//! at 50 Hz on `wind`, `generator_state` and `torque_command`, while a lockstep study runs. The
//! nodes drop and count them (a WARN on `/rosout`, the counts in the report) and the study's
//! results equal the in-process study. A well-formed sample out of sequence from a node that is
//! not part of the study still ends it, naming the sample and the writer's node.

use std::process::Stdio;
use std::sync::mpsc;
use std::time::Duration;

use turbine_tests::{
    CyclonePeer, KillOnDrop, assert_results_match, command, forward_lines, launch_file,
    wait_for_line, wait_timeout,
};

use crate::nodes::{check_execution, in_process, launch};

#[test]
fn a_lockstep_study_shrugs_off_undecodable_samples_at_50_hz() {
    const DOMAIN: u16 = 64;
    let _peer = CyclonePeer::start(
        &DOMAIN.to_string(),
        &[
            "garbage",
            "--ns",
            "/turbine",
            "--rate",
            "50",
            "--timeout",
            "120",
        ],
    );
    // Garbage already queued for late joiners (TRANSIENT_LOCAL) and arriving all along.
    std::thread::sleep(Duration::from_secs(1));
    let day = 144;
    let r = launch(
        "turbine.launch.yaml",
        DOMAIN.into(),
        &[
            format!("max_samples:={day}"),
            "gamma:=0.9".into(),
            "method:=dynamic".into(),
        ],
        Duration::from_secs(300),
    );
    check_execution(&r, 1, "in-process");
    let expected = in_process(day, &["--gamma", "0.9", "--method", "dynamic"]);
    assert_results_match(&r, &expected, 1e-9);
    // Every node that subscribes a hostile topic counted what it dropped there.
    let counts: Vec<(String, String, u64)> = r["execution"]["undecodable"]
        .as_array()
        .unwrap_or_else(|| panic!("no undecodable counts: {}", r["execution"]))
        .iter()
        .map(|c| {
            (
                c["node"].as_str().unwrap().to_string(),
                c["topic"].as_str().unwrap().to_string(),
                c["samples"].as_u64().unwrap(),
            )
        })
        .collect();
    for (node, topic) in [
        ("generator_plant", "wind"),
        ("generator_plant", "torque_command"),
        ("regime_controller", "wind"),
        ("regime_controller", "generator_state"),
        ("torque_monitor", "generator_state"),
        ("torque_monitor", "torque_command"),
    ] {
        let (node, topic) = (format!("/turbine/{node}"), format!("/turbine/{topic}"));
        let n = counts
            .iter()
            .find(|(n, t, _)| *n == node && *t == topic)
            .map(|c| c.2);
        assert!(n.is_some_and(|n| n > 0), "{node} on {topic}: {counts:?}");
    }
}

#[test]
fn a_foreign_node_breaking_the_wind_sequence_fails_the_study_naming_it() {
    const DOMAIN: u16 = 65;
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report.json");
    let study = command("turbine")
        .arg("launch")
        .arg(launch_file("turbine.launch.yaml"))
        .args(["method:=dynamic", "max_samples:=2000"])
        .arg(format!("report:={}", report.display()))
        .env("ROS_DOMAIN_ID", DOMAIN.to_string())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut study = KillOnDrop(study);
    let (tx, rx) = mpsc::channel();
    forward_lines(study.0.stdout.take().unwrap(), tx.clone());
    forward_lines(study.0.stderr.take().unwrap(), tx);
    let mut lines = Vec::new();
    wait_for_line(&rx, &mut lines, "plant ready", Duration::from_secs(60));
    std::thread::sleep(Duration::from_secs(2));
    // A second replay, a ROS node of its own, publishes well-formed wind from sample 0.
    let intruder = command("wind_replay")
        .args([
            "--ros-args",
            "-r",
            "__ns:=/turbine",
            "-r",
            "__node:=intruder",
        ])
        .args(["-p", "max_samples:=5", "-p", "method:=dynamic"])
        .env("ROS_DOMAIN_ID", DOMAIN.to_string())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let _intruder = KillOnDrop(intruder);
    let status = wait_timeout(&mut study.0, Duration::from_secs(60)).expect("the study stopped");
    while let Ok(l) = rx.recv_timeout(Duration::from_millis(200)) {
        lines.push(l);
    }
    let text = lines.join("\n");
    assert!(!status.success(), "the study went on: {text}");
    let named = lines
        .iter()
        .find(|l| l.contains("arrived where") && l.contains("was expected"))
        .unwrap_or_else(|| panic!("no sequence error: {text}"));
    assert!(
        named.contains("of node /turbine/intruder"),
        "the writer is not named: {named}"
    );
    assert!(!report.exists(), "a report was written");
}
