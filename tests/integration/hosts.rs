//! A study on several hosts: three network namespaces on one bridge (the LAN), the farm (wind
//! replay and accountant) on one, the turbines on the others, discovering each other by
//! multicast under the default `ROS_AUTOMATIC_DISCOVERY_RANGE` (SUBNET), each host with its own
//! `turbine launch` of fleet.launch.yaml.

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use serde_json::Value;
use turbine_tests::{
    KillOnDrop, Lan, NetNs, assert_results_match, bin_dir, launch_file, wait_timeout,
};

use crate::nodes::{check_execution, in_process};

/// `turbine launch fleet.launch.yaml ARGS` on `host`, its output in `log`.
fn launch_on(host: &NetNs, domain: u32, args: &[String], log: &Path) -> KillOnDrop {
    let out = File::create(log).unwrap();
    let child = host
        .command(bin_dir().join("turbine"))
        .arg("launch")
        .arg(launch_file("fleet.launch.yaml"))
        .args(args)
        .env("ROS_DOMAIN_ID", domain.to_string())
        // The hosts' own network: the default range (SUBNET), multicast on the bridge.
        .env_remove("ROS_AUTOMATIC_DISCOVERY_RANGE")
        .stdout(Stdio::from(out.try_clone().unwrap()))
        .stderr(Stdio::from(out))
        .spawn()
        .unwrap();
    KillOnDrop(child)
}

/// The three hosts' launches: the farm on host 0 (with `farm_args`), turbines 0 and 1 on host
/// 1, turbine 2 on host 2.
fn split_fleet(
    lan: &Lan,
    domain: u32,
    common: &[String],
    farm_args: &[String],
    dir: &Path,
) -> Vec<(KillOnDrop, PathBuf)> {
    let parts: [Vec<String>; 3] = [
        [common, farm_args, &["turbines:=".to_string()]].concat(),
        [common, &["farm:=false".into(), "turbines:=0,1".into()]].concat(),
        [common, &["farm:=false".into(), "turbines:=2".into()]].concat(),
    ];
    parts
        .iter()
        .enumerate()
        .map(|(i, args)| {
            let log = dir.join(format!("host{i}.log"));
            (launch_on(&lan.hosts[i], domain, args, &log), log)
        })
        .collect()
}

fn log_of(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_default()
}

#[test]
fn a_fleet_on_three_hosts_equals_the_in_process_study() {
    let Some(lan) = Lan::new("hosts", 3) else {
        return;
    };
    let rows = 2000;
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("farm.json");
    let common = [
        "gammas:=1.0,0.9,0.8".to_string(),
        format!("max_samples:={rows}"),
    ];
    let farm = [format!("report:={}", report.display())];
    let mut hosts = split_fleet(&lan, 55, &common, &farm, dir.path());
    for (i, (child, log)) in hosts.iter_mut().enumerate() {
        let status = wait_timeout(&mut child.0, Duration::from_secs(180));
        assert!(
            status.is_some_and(|s| s.success()),
            "host {i}: {status:?}\n{}",
            log_of(log)
        );
    }
    let r: Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    check_execution(&r, 3, "graph");
    assert_results_match(
        &r,
        &in_process(rows, &["--gamma", "1.0,0.9,0.8", "--no-monitor"]),
        1e-9,
    );
    // Each host started its part only.
    assert!(log_of(&hosts[1].1).contains("/turbine_1_container finished"));
    assert!(!log_of(&hosts[1].1).contains("turbine_2"));
    assert!(!log_of(&hosts[0].1).contains("_container"));
}

#[test]
fn cutting_a_hosts_link_fails_the_others_within_10_s_naming_what_was_lost() {
    let Some(lan) = Lan::new("cut", 3) else {
        return;
    };
    let domain = 56;
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("farm.json");
    // Long enough that the cut comes mid-run: the dynamic method, lockstep, three turbines.
    let common = [
        "gammas:=1.0,0.9,0.8".to_string(),
        "method:=dynamic".into(),
        "max_samples:=20000".into(),
    ];
    let farm = [format!("report:={}", report.display())];
    let mut hosts = split_fleet(&lan, domain, &common, &farm, dir.path());

    // Wait until the study is under way (100 samples booked), as `turbine echo` on host 2 sees.
    let mut echo = lan.hosts[2]
        .command(bin_dir().join("turbine"))
        .args(["echo", "/study_progress", "--csv", "--csv-header"])
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env_remove("ROS_AUTOMATIC_DISCOVERY_RANGE")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let lines = BufReader::new(echo.stdout.take().unwrap()).lines();
    let mut echo = KillOnDrop(echo);
    let mut column = None;
    let mut done_before_cut = 0;
    for line in lines {
        let line = line.unwrap();
        let fields: Vec<&str> = line.split(',').collect();
        match column {
            None => column = fields.iter().position(|f| *f == "samples_done"),
            Some(c) => {
                done_before_cut = fields[c].parse::<u64>().unwrap();
                if done_before_cut >= 100 {
                    break;
                }
            }
        }
    }
    let _ = echo.0.kill();
    assert!(done_before_cut >= 100, "the study never got going");

    // Host 1 (turbines 0 and 1) loses its cable.
    lan.cut(1);
    let cut = Instant::now();
    let mut exits = Vec::new();
    for (i, (child, log)) in hosts.iter_mut().enumerate() {
        let left = Duration::from_secs(30).saturating_sub(cut.elapsed());
        let status = wait_timeout(&mut child.0, left);
        exits.push((i, status, cut.elapsed(), log_of(log)));
    }
    for (i, status, after, log) in &exits {
        assert!(
            status.is_some_and(|s| s.code() == Some(1)),
            "host {i} did not fail: {status:?}\n{log}"
        );
        // The farm and the host still on the LAN within 10 s; the cut-off host too, since it
        // hears nothing any more.
        assert!(
            *after < Duration::from_secs(10),
            "host {i} failed only {after:?} after the cut\n{log}"
        );
    }
    // What was lost, by name: the accountant names the turbines whose bookings stopped (not
    // the one still connected), and its word reaches the host still connected; the cut-off
    // host names the accountant.
    let lost = |log: &str| {
        log.contains("lost /turbine_0 (")
            && log.contains(", /turbine_1 (")
            && !log.contains("/turbine_2 (")
    };
    assert!(lost(&exits[0].3), "{}", exits[0].3);
    assert!(lost(&exits[2].3), "{}", exits[2].3);
    assert!(
        exits[1]
            .3
            .contains("no study progress from the energy accountant"),
        "{}",
        exits[1].3
    );
    assert!(!report.exists(), "a report of a study that failed");
}
