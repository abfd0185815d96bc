//! Fleets: `launch_configs/fleet.launch.yaml gammas:=…` — one turbine (a container of controller
//! and plant) per γ, one wind replay, one accountant — against `turbine study --gamma` with the
//! same list, past the dozen participants RustDDS finds over loopback without multicast.
//! ROS domains 46, 49 and 51.

use std::process::Stdio;
use std::time::Duration;
use turbine_tests::BoundedOutput;

use serde_json::Value;
use turbine_tests::{
    KillOnDrop, assert_results_match, command, drain_output, finish_drained, head_of, launch_file,
    rel, wait_timeout,
};

const WIND: &str = "la_haute_borne_R80711_2014_10min.csv";

#[test]
fn a_fleet_of_24_turbines_equals_the_in_process_study() {
    let dir = tempfile::tempdir().unwrap();
    // Ten days, 24 turbines with γ = 1.00, 0.99, …, 0.77.
    let wind = head_of(WIND, 1440, dir.path());
    let gammas: Vec<String> = (0..24)
        .map(|i| format!("{:.2}", 1.0 - 0.01 * i as f64))
        .collect();
    let list = gammas.join(",");
    let report = dir.path().join("fleet.json");
    let mut launch = KillOnDrop(
        command("turbine")
            .arg("launch")
            .arg(launch_file("fleet.launch.yaml"))
            .arg(format!("gammas:={list}"))
            .arg(format!("wind:={}", wind.display()))
            .arg(format!("report:={}", report.display()))
            .arg("--quiet")
            .env("ROS_DOMAIN_ID", "46")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let drained = drain_output(&mut launch.0);
    let (status, out, err) = finish_drained(&mut launch.0, drained, Duration::from_secs(300));
    let text = format!("{out}{err}");
    let status = status.unwrap_or_else(|| panic!("the fleet did not finish in 300 s\n{text}"));
    assert!(status.success(), "{status}\n{text}");
    assert!(text.contains("all 26 processes finished"), "{text}");
    let fleet: Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();

    let json = dir.path().join("study.json");
    let o = command("turbine")
        .arg("study")
        .arg("--wind")
        .arg(&wind)
        .arg("--gamma")
        .arg(&list)
        // The fleet's default: no torque monitor.
        .arg("--no-monitor")
        .arg("--json")
        .arg(&json)
        .bounded_output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let study: Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();

    assert_results_match(&fleet, &study, 1e-9);
    let names: Vec<String> = (0..24).map(|i| format!("/turbine_{i}")).collect();
    assert_eq!(fleet["execution"]["turbines"], serde_json::json!(names));
    assert_eq!(fleet["execution"]["mode"], "lockstep");
    for (r, g) in fleet["results"].as_array().unwrap().iter().zip(&gammas) {
        assert_eq!(r["gamma"].as_f64().unwrap(), g.parse::<f64>().unwrap());
    }
    // The farm's totals: the sums of its turbines, as the in-process study has them.
    let (f, s) = (&fleet["farm"], &study["farm"]);
    assert_eq!(f["turbines"], 24);
    for key in [
        "energy_wh",
        "earnings_eur",
        "loss_wh",
        "loss_pct",
        "loss_eur",
    ] {
        let (a, b) = (f[key].as_f64().unwrap(), s[key].as_f64().unwrap());
        assert!(rel(a, b) < 1e-9, "farm {key}: {a} against {b}");
    }
    let energy: f64 = fleet["results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["energy_wh"].as_f64().unwrap())
        .sum();
    assert!(rel(f["energy_wh"].as_f64().unwrap(), energy) < 1e-12);
}

#[test]
fn fleet_lists_that_are_no_fleet_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let wind = head_of(WIND, 6, dir.path());
    // `turbines:=` starts the farm's side alone, so that the accountant's check of the whole
    // list is what stops the launch (with the turbines, the plant of the turbine given `x`
    // may refuse its `gamma` first and the launch stop the accountant before it says more).
    let run = |gammas: &str, turbines: Option<&str>| {
        let mut c = command("turbine");
        c.arg("launch")
            .arg(launch_file("fleet.launch.yaml"))
            .arg(format!("gammas:={gammas}"))
            .arg(format!("wind:={}", wind.display()))
            .arg("--quiet")
            .env("ROS_DOMAIN_ID", "49");
        if let Some(t) = turbines {
            c.arg(format!("turbines:={t}"));
        }
        let o = c.bounded_output().unwrap();
        assert!(!o.status.success(), "gammas:={gammas} ran");
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let e = run("1.0,x", Some(""));
    assert!(
        e.contains("parameter `fleet`: γ number 2 is `x`: every γ must be a finite number > 0"),
        "{e}"
    );
    let e = run("", None);
    assert!(e.contains("parameter `fleet`: no γ given"), "{e}");
    // The whole farm: whichever node refuses `x` first, the launch fails naming it.
    let e = run("1.0,x", None);
    assert!(
        e.contains("parameter `fleet`: γ number 2 is `x`")
            || e.contains("parameter `gamma` must be of type double, got string `'x'`"),
        "{e}"
    );
}

#[test]
fn a_lockstep_study_that_stops_moving_names_the_turbine_it_waits_for() {
    // An accountant of two turbines of which one never publishes: after `stall_timeout` it
    // fails naming that one, instead of waiting forever.
    let dir = tempfile::tempdir().unwrap();
    let wind = head_of(WIND, 6, dir.path());
    let mut accountant = KillOnDrop(
        command("energy_accountant")
            .args(["--ros-args", "-p", "turbines:=[/nobody, /nobody_either]"])
            .args(["-p", "stall_timeout:=2.0", "-p", "monitor:=false"])
            .arg("-p")
            .arg(format!("wind_file:={}", wind.display()))
            .env("ROS_DOMAIN_ID", "51")
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let status = wait_timeout(&mut accountant.0, Duration::from_secs(30))
        .expect("the accountant gives up within 30 s");
    let mut err = String::new();
    std::io::Read::read_to_string(&mut accountant.0.stderr.take().unwrap(), &mut err).unwrap();
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(
        err.contains(
            "no sample booked for 2 s in lockstep (0 of 6 done; parameter `stall_timeout`): waiting for /nobody (sample_energy of sample 0), /nobody_either (sample_energy of sample 0)"
        ),
        "{err}"
    );
    // A bad timeout is named.
    let o = command("energy_accountant")
        .args(["--ros-args", "-p", "stall_timeout:=-1.0"])
        .env("ROS_DOMAIN_ID", "51")
        .bounded_output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("parameter `stall_timeout` must be a finite number of seconds >= 0, got -1"),
        "{e}"
    );
    // So is a bad `peer_timeout`, which every node of the study takes.
    for node in ["energy_accountant", "wind_replay", "generator_plant"] {
        let o = command(node)
            .args(["--ros-args", "-p", "peer_timeout:=-1.0"])
            .env("ROS_DOMAIN_ID", "51")
            .bounded_output()
            .unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{node}: {e}");
        assert!(
            e.contains("peer_timeout") && e.contains("-1"),
            "{node}: {e}"
        );
    }
}
