//! Discovery as ROS 2 configures it (`ROS_AUTOMATIC_DISCOVERY_RANGE`, `ROS_STATIC_PEERS`,
//! `ROS_LOCALHOST_ONLY`) and where RustDDS's discovery reaches, in network namespaces of their
//! own (the tests run as root with iproute2).

use std::process::Stdio;
use std::time::Duration;
use turbine_tests::BoundedOutput;

use serde_json::Value;
use turbine_tests::{
    KillOnDrop, NetNs, assert_fails_with, assert_results_match, bin_dir, command, launch_file,
    stderr, wait_success,
};

use crate::nodes::{check_execution, in_process};

#[test]
fn paper_study_works_where_loopback_without_multicast_is_the_only_interface() {
    // A namespace of our own with nothing but `lo` (which has no MULTICAST flag): separate
    // processes must find each other by unicast on 127.0.0.1.
    let ns = NetNs::new("loopback");
    let links = ns.output(&["ip", "-o", "link"]);
    assert_eq!(links.lines().count(), 1, "{links}");
    assert!(!links.contains("MULTICAST"), "{links}");

    let rows = 500;
    let launch = |args: &[&str]| {
        let mut command = ns.command(bin_dir().join("turbine"));
        command
            .arg("launch")
            .arg(launch_file("paper_study.launch.yaml"))
            .arg(format!("max_samples:={rows}"))
            .args(args)
            .env("ROS_DOMAIN_ID", "80")
            .env_remove("ROS_AUTOMATIC_DISCOVERY_RANGE")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        command
    };
    let run = |args: &[&str], expected: &Value| {
        let dir = tempfile::tempdir().unwrap();
        let report = dir.path().join("report.json");
        let child = launch(args)
            .arg(format!("report:={}", report.display()))
            .spawn()
            .unwrap();
        let mut guard = KillOnDrop(child);
        wait_success(&mut guard.0, Duration::from_secs(120), "finished in time");
        let r: Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
        check_execution(&r, 4, "graph");
        assert_results_match(&r, expected, 1e-9);
    };
    // Fourteen processes (four turbines with monitors, replay, accountant) are more than can
    // meet without multicast (RustDDS sends SPDP to participant ids 0..11 on 127.0.0.1 only):
    // refused before anything starts, naming the limit, rather than a study that never ends.
    let refused = launch(&["composition:=false"]).bounded_output().unwrap();
    assert_eq!(refused.status.code(), Some(1), "{}", stderr(&refused));
    let err = stderr(&refused);
    assert!(
        err.contains("14 DDS participants") && err.contains("first 12 participant ids"),
        "{err}"
    );
    // Ten processes (no monitors): unicast on 127.0.0.1 between participants.
    run(
        &["composition:=false", "monitor:=false"],
        &in_process(rows, &["--no-monitor"]),
    );
    // Composed with intra-process delivery (the default), a turbine's nodes hand each other
    // their samples within the process: no multicast needed.
    run(&["composition:=true"], &in_process(rows, &[]));
    // Composed over DDS, a reader gets what a writer of its own participant publishes only by
    // multicast (RustDDS 0.15.1 has no in-process path): refused without it, and with
    // MULTICAST on `lo`, as the containers then need, the study runs.
    let refused = launch(&["composition:=true", "intra_process:=false"])
        .bounded_output()
        .unwrap();
    assert_eq!(refused.status.code(), Some(1), "{}", stderr(&refused));
    assert!(
        stderr(&refused).contains("composed nodes in one process need multicast"),
        "{}",
        stderr(&refused)
    );
    ns.run(&["ip", "link", "set", "lo", "multicast", "on"]);
    run(
        &["composition:=true", "intra_process:=false"],
        &in_process(rows, &[]),
    );
}

/// Packets `dev` of `ns` has sent.
fn tx_packets(ns: &NetNs, dev: &str) -> u64 {
    let path = format!("/sys/class/net/{dev}/statistics/tx_packets");
    let text = ns.output(&["cat", &path]);
    text.trim()
        .parse()
        .unwrap_or_else(|_| panic!("{path}: {text}"))
}

#[test]
fn localhost_sends_not_one_packet_off_the_machine_and_subnet_does() {
    // A "machine" with a network: a veth link (MULTICAST, an address of its own) besides `lo`.
    // IPv6 off so that the kernel's own router solicitations do not move the counter.
    let ns = NetNs::new("range");
    ns.run(&["sysctl", "-qw", "net.ipv6.conf.all.disable_ipv6=1"]);
    ns.run(&["sysctl", "-qw", "net.ipv6.conf.default.disable_ipv6=1"]);
    ns.run(&[
        "ip", "link", "add", "v0", "type", "veth", "peer", "name", "v1",
    ]);
    ns.run(&["ip", "addr", "add", "10.231.0.1/24", "dev", "v0"]);
    ns.run(&["ip", "link", "set", "v1", "up"]);
    ns.run(&["ip", "link", "set", "v0", "up"]);
    assert!(
        ns.output(&["ip", "-o", "link", "show", "v0"])
            .contains("MULTICAST")
    );
    let rows = 100;
    let expected = in_process(rows, &["--gamma", "1.0"]);
    // One turbine: five processes.
    let study = |range: &str| -> u64 {
        let dir = tempfile::tempdir().unwrap();
        let report = dir.path().join("report.json");
        let before = tx_packets(&ns, "v0");
        let child = ns
            .command(bin_dir().join("turbine"))
            .arg("launch")
            .arg(launch_file("turbine.launch.yaml"))
            .arg(format!("max_samples:={rows}"))
            .arg(format!("report:={}", report.display()))
            .env("ROS_DOMAIN_ID", "61")
            .env("ROS_AUTOMATIC_DISCOVERY_RANGE", range)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut guard = KillOnDrop(child);
        wait_success(&mut guard.0, Duration::from_secs(90), range);
        let sent = tx_packets(&ns, "v0") - before;
        let r: Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
        check_execution(&r, 1, "graph");
        assert_results_match(&r, &expected, 1e-9);
        sent
    };
    assert_eq!(study("LOCALHOST"), 0, "LOCALHOST sent packets on v0");
    // The control: the same study under SUBNET multicasts its discovery on v0.
    let subnet = study("SUBNET");
    assert!(subnet > 10, "SUBNET sent only {subnet} packets on v0");
}

#[test]
fn bad_discovery_settings_are_named_by_nodes_tools_and_launch() {
    let with = |var: &str, value: &str, program: &str, args: &[&str]| {
        let o = command(program)
            .args(args)
            .env("ROS_DOMAIN_ID", "62")
            .env(var, value)
            .bounded_output()
            .unwrap();
        let err = stderr(&o);
        assert!(
            err.contains(&format!("{var}=`{value}`")),
            "{program}: {err}"
        );
        o
    };
    let nearby = "NEARBY";
    let range = "ROS_AUTOMATIC_DISCOVERY_RANGE";
    assert_fails_with(
        &with(range, nearby, "generator_plant", &[]),
        "must be SUBNET",
    );
    assert_fails_with(
        &with(range, nearby, "turbine", &["topics"]),
        "must be SUBNET",
    );
    let launch = launch_file("turbine.launch.yaml");
    let launch = launch.as_str();
    assert_fails_with(
        &with(range, nearby, "turbine", &["launch", launch]),
        "must be SUBNET",
    );
    assert_fails_with(
        &with(
            "ROS_STATIC_PEERS",
            "10.0.0.2;remote.example",
            "wind_replay",
            &[],
        ),
        "static peers are not supported",
    );
    assert_fails_with(
        &with("ROS_LOCALHOST_ONLY", "yes", "regime_controller", &[]),
        "must be 0 or 1",
    );
    // OFF: one lone node may run, several processes can never meet.
    let o = command("turbine")
        .args(["launch", launch])
        .env("ROS_DOMAIN_ID", "62")
        .env(range, "OFF")
        .bounded_output()
        .unwrap();
    assert_fails_with(
        &o,
        "the 5 DDS participants of this launch would never find each other",
    );
}
