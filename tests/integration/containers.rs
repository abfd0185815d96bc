//! Composition: several nodes in one `turbine_container` process on one DDS participant. The
//! paper study composed (6 processes) reports what it reports as 10 separate processes; a dead
//! container stops the launch; composed nodes keep their own names and parameters in the graph;
//! bad container input is refused; the whole study in one container. ROS domains 47, 96, 97, 100
//! and 101.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use turbine_tests::BoundedOutput;

use serde_json::Value;
use turbine_tests::{
    KillOnDrop, assert_fails_with, assert_results_match, command, launch_file, lines_of, stderr,
    stdout, wait_timeout,
};

use crate::nodes::{MONTH, check_execution, in_process, launch_with_output};

/// `turbine launch FILE args…` on its own domain: the report and the launcher's stdout.
fn launch(file: &str, domain: u32, args: &[String], timeout: Duration) -> (Value, String) {
    let (r, out, _) = launch_with_output(file, domain, args, timeout);
    (r, out)
}

/// Every energy of the two reports' `results`, to `tol` relative.
fn assert_energies_match(a: &Value, b: &Value, tol: f64) {
    let (ra, rb) = (
        a["results"].as_array().unwrap(),
        b["results"].as_array().unwrap(),
    );
    assert_eq!(ra.len(), rb.len());
    for (x, y) in ra.iter().zip(rb) {
        assert_eq!(x["gamma"], y["gamma"]);
        let mut pairs = vec![(x["energy_wh"].as_f64(), y["energy_wh"].as_f64())];
        for k in ["I", "II", "III", "IV"] {
            pairs.push((
                x["energy_by_regime_wh"][k].as_f64(),
                y["energy_by_regime_wh"][k].as_f64(),
            ));
        }
        for (p, q) in pairs {
            let (p, q) = (p.unwrap(), q.unwrap());
            assert!(
                (p - q).abs() <= tol * p.abs().max(q.abs()),
                "gamma {}: {p} vs {q}",
                x["gamma"]
            );
        }
    }
    assert_results_match(a, b, 1e-12);
}

#[test]
fn paper_study_composed_equals_separate_processes() {
    let month = format!("max_samples:={MONTH}");
    let (composed, out_c, err_c) = launch_with_output(
        "paper_study.launch.yaml",
        100,
        std::slice::from_ref(&month),
        Duration::from_secs(180),
    );
    let (separate, out_s) = launch(
        "paper_study.launch.yaml",
        100,
        &[month, "composition:=false".into()],
        Duration::from_secs(180),
    );
    // 6 processes (= DDS participants) instead of 14 (with the torque monitors).
    assert!(
        out_c.contains("[launch] all 6 processes finished"),
        "{out_c}"
    );
    assert!(
        out_s.contains("[launch] all 14 processes finished"),
        "{out_s}"
    );
    for ns in ["gamma_1_0", "gamma_0_9", "gamma_0_8", "gamma_0_7"] {
        assert!(
            out_c.contains(&format!("[launch] started /{ns}_container (pid ")),
            "{out_c}"
        );
        // The composed nodes hand each other their samples within the process (the default).
        assert!(
            err_c.contains(&format!(
                "[{ns}_container]: intra-process delivery of /diagnostics, /{ns}/gamma_estimate, \
                 /{ns}/generator_state, /{ns}/monitor_sample, /{ns}/sample_energy, /{ns}/torque_command"
            )),
            "{err_c}"
        );
    }
    assert!(!out_s.contains("intra-process delivery"), "{out_s}");
    check_execution(&composed, 4, "graph");
    check_execution(&separate, 4, "graph");
    assert_eq!(composed["wind"]["samples"], MONTH as u64);
    assert_energies_match(&composed, &separate, 1e-12);
    assert_results_match(&composed, &in_process(MONTH, &[]), 1e-9);
}

/// `composition:=host`: the replay, the accountant and every turbine's nodes in one container,
/// each sample handed over within the process (topics published in the turbines' namespaces by
/// the accountant included): the report the per-turbine containers give, to the last bit.
#[test]
fn paper_study_in_one_container_equals_the_containers_per_turbine() {
    let month = format!("max_samples:={MONTH}");
    let (host, out_h, err_h) = launch_with_output(
        "paper_study.launch.yaml",
        47,
        &[month.clone(), "composition:=host".into()],
        Duration::from_secs(180),
    );
    let (per_turbine, _) = launch(
        "paper_study.launch.yaml",
        47,
        std::slice::from_ref(&month),
        Duration::from_secs(180),
    );
    assert!(
        out_h.contains("[launch] all 1 processes finished"),
        "{out_h}"
    );
    assert!(
        out_h.contains("[launch] started /study_container (pid "),
        "{out_h}"
    );
    let delivery = err_h
        .lines()
        .find(|l| l.contains("[study_container]: intra-process delivery of "))
        .unwrap_or_else(|| panic!("no intra-process line\n{err_h}"));
    for topic in [
        "*/energy",
        "/clock",
        "/study_progress",
        "/wind",
        "/gamma_0_7/sample_energy",
        "/gamma_0_7/monitor_sample",
    ] {
        assert!(delivery.contains(topic), "{topic}: {delivery}");
    }
    check_execution(&host, 4, "graph");
    assert_eq!(host["wind"]["samples"], MONTH as u64);
    assert_energies_match(&host, &per_turbine, 0.0);
    for (h, p) in host["results"]
        .as_array()
        .unwrap()
        .iter()
        .zip(per_turbine["results"].as_array().unwrap())
    {
        assert_eq!(h["monitor"], p["monitor"], "γ {}", h["gamma"]);
    }
}

#[test]
fn a_killed_container_stops_the_launch_and_no_report_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report.json");
    let child = command("turbine")
        .arg("launch")
        .arg(launch_file("paper_study.launch.yaml"))
        .arg("method:=dynamic")
        .arg(format!("max_samples:={MONTH}"))
        .arg(format!("report:={}", report.display()))
        .env("ROS_DOMAIN_ID", "101")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut guard = KillOnDrop(child);
    let rx = lines_of(&mut guard.0);
    let mut pid = None;
    let mut seen = Vec::new();
    let started = Instant::now();
    let mut ready = 0;
    // The four plants and the accountant are up.
    while ready < 5 && started.elapsed() < Duration::from_secs(40) {
        let Ok(line) = rx.recv_timeout(Duration::from_millis(200)) else {
            continue;
        };
        if let Some(rest) = line.strip_prefix("[launch] started /gamma_0_9_container (pid ") {
            pid = rest.split(')').next().map(str::to_string);
        }
        if line.contains("plant ready") || line.contains("accounting 4 turbine") {
            ready += 1;
        }
        seen.push(line);
    }
    assert_eq!(ready, 5, "the run did not start: {seen:#?}");
    assert!(
        seen.iter().any(|l| l.starts_with("[/gamma_0_9_container] ")
            && l.contains("[gamma_0_9.generator_plant]")),
        "the container's output is prefixed with its name: {seen:#?}"
    );
    std::thread::sleep(Duration::from_millis(1000));
    let pid = pid.expect("the launcher printed the container's pid");
    assert!(
        Command::new("kill")
            .args(["-9", &pid])
            .status()
            .unwrap()
            .success()
    );
    let t0 = Instant::now();
    let status = wait_timeout(&mut guard.0, Duration::from_secs(15)).expect("launch stopped");
    assert!(
        t0.elapsed() < Duration::from_secs(10),
        "took {:?}",
        t0.elapsed()
    );
    assert_eq!(status.code(), Some(1));
    let err = rx.try_iter().collect::<Vec<_>>().join("\n");
    assert!(
        err.contains("process /gamma_0_9_container died (signal SIGKILL)"),
        "{err}"
    );
    assert!(!report.exists(), "a report was written");
}

/// Runs `turbine ARGS` on `domain` (bounded).
fn tool(domain: &str, args: &[&str]) -> std::process::Output {
    let mut child = command("turbine")
        .args(args)
        .env("ROS_DOMAIN_ID", domain)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (out, err) = turbine_tests::drain_output(&mut child);
    let status = wait_timeout(&mut child, Duration::from_secs(60)).unwrap_or_else(|| {
        let _ = child.kill();
        panic!("turbine {args:?} did not finish")
    });
    std::process::Output {
        status,
        stdout: out.join().unwrap().into_bytes(),
        stderr: err.join().unwrap().into_bytes(),
    }
}

#[test]
fn composed_nodes_have_their_own_names_and_parameters_in_the_graph() {
    let domain = "96";
    // The paper study, paced (two minutes at most; stopped by SIGINT, the launcher then stops the
    // containers and nodes).
    let mut child = command("turbine")
        .args([
            "launch",
            &launch_file("paper_study.launch.yaml"),
            "speedup:=600",
            "max_samples:=120",
        ])
        .env("ROS_DOMAIN_ID", domain)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let expected = [
        "/energy_accountant",
        "/gamma_0_7/generator_plant",
        "/gamma_0_7/regime_controller",
        "/gamma_0_7/torque_monitor",
        "/gamma_0_7_container",
        "/gamma_0_8/generator_plant",
        "/gamma_0_8/regime_controller",
        "/gamma_0_8/torque_monitor",
        "/gamma_0_8_container",
        "/gamma_0_9/generator_plant",
        "/gamma_0_9/regime_controller",
        "/gamma_0_9/torque_monitor",
        "/gamma_0_9_container",
        "/gamma_1_0/generator_plant",
        "/gamma_1_0/regime_controller",
        "/gamma_1_0/torque_monitor",
        "/gamma_1_0_container",
        "/wind_replay",
    ];
    let deadline = Instant::now() + Duration::from_secs(40);
    let mut nodes = String::new();
    while Instant::now() < deadline {
        let o = tool(domain, &["nodes"]);
        nodes = stdout(&o);
        if nodes.lines().collect::<Vec<_>>() == expected {
            break;
        }
        std::thread::sleep(Duration::from_millis(500));
    }
    // A loaded machine answers slowly: 30 s per call rather than the default 10.
    // A service request of ros2-client can go unanswered right after discovery: ask again
    // (three times at most) before calling the node deaf.
    let param = |args: &[&str]| {
        let mut a = vec!["param"];
        a.extend_from_slice(args);
        a.extend_from_slice(&["--timeout", "20"]);
        let mut o = tool(domain, &a);
        for _ in 0..2 {
            if o.status.success() {
                break;
            }
            o = tool(domain, &a);
        }
        o
    };
    let plant = param(&["get", "/gamma_0_9/generator_plant", "gamma", "use_sim_time"]);
    let controller = param(&["list", "/gamma_0_9/regime_controller"]);
    let container = param(&["list", "/gamma_0_9_container"]);
    let _ = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status();
    if wait_timeout(&mut child, Duration::from_secs(15)).is_none() {
        let _ = child.kill();
        let _ = child.wait();
    }
    assert_eq!(nodes.lines().collect::<Vec<_>>(), expected, "{nodes}");
    assert_eq!(
        stdout(&plant),
        "gamma: Double value is: 0.9\nuse_sim_time: Boolean value is: true\n",
        "{}",
        stderr(&plant)
    );
    // The controller in the same participant has its own parameters (no γ).
    assert!(controller.status.success(), "{}", stderr(&controller));
    let listed = stdout(&controller);
    let names: Vec<&str> = listed.lines().map(str::trim).collect();
    assert!(
        names.contains(&"rotor_radius") && !names.contains(&"gamma"),
        "{names:?}"
    );
    // The container is a node with only the standard parameter.
    assert_eq!(
        stdout(&container).trim(),
        "use_sim_time",
        "{}",
        stderr(&container)
    );
}

#[test]
fn bad_container_input_is_refused() {
    let container = |args: &[&str]| {
        command("turbine_container")
            .args(args)
            .env("ROS_DOMAIN_ID", "97")
            .bounded_output()
            .unwrap()
    };
    assert_fails_with(
        &container(&["--load", "turbine_nodes::Turbine"]),
        "error: node 1: unknown plugin `turbine_nodes::Turbine` (known: turbine_nodes::WindReplay, turbine_nodes::RegimeController",
    );
    assert_fails_with(
        &container(&[
            "--load",
            "turbine_nodes::WindReplay",
            "--ros-args",
            "--bogus",
        ]),
        "error: node 1 (turbine_nodes::WindReplay): --ros-args: unknown argument `--bogus`",
    );
    assert_fails_with(
        &container(&[
            "--ros-args",
            "-r",
            "__node:=9c",
            "--",
            "--load",
            "turbine_nodes::WindReplay",
        ]),
        "node name `9c`",
    );
    assert_fails_with(&container(&[]), "error: no node to load");
    // A composed node refusing its parameters ends the container, which names it.
    let o = container(&[
        "--load",
        "turbine_nodes::RegimeController",
        "--ros-args",
        "-r",
        "__ns:=/g",
        "--",
        "--load",
        "turbine_nodes::GeneratorPlant",
        "--ros-args",
        "-r",
        "__ns:=/g",
        "-p",
        "gamma:=-1",
    ]);
    assert_fails_with(
        &o,
        "error: /g/generator_plant: parameter `gamma` must be finite and > 0, got -1",
    );
    let o = container(&["--list"]);
    assert!(o.status.success());
    assert!(
        stdout(&o).contains("turbine_nodes::GeneratorPlant\n"),
        "{}",
        stdout(&o)
    );

    // A launch file naming an unknown plugin stops before anything starts.
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("bad.launch.yaml");
    std::fs::write(
        &f,
        "launch:\n- node_container:\n    pkg: turbine_nodes\n    exec: turbine_container\n    name: c\n    namespace: ''\n    composable_node:\n    - {pkg: turbine_nodes, plugin: turbine_nodes::Nope, name: n, namespace: t}\n",
    )
    .unwrap();
    let o = command("turbine")
        .args(["launch", f.to_str().unwrap()])
        .env("ROS_DOMAIN_ID", "97")
        .bounded_output()
        .unwrap();
    assert_fails_with(
        &o,
        "composable node /t/n of container /c: unknown plugin `turbine_nodes::Nope` of package `turbine_nodes`",
    );
    assert!(!stdout(&o).contains("[launch] started"), "{}", stdout(&o));
}

#[test]
fn dry_run_prints_the_container_command_line() {
    let o = command("turbine")
        .args([
            "launch",
            &launch_file("paper_study.launch.yaml"),
            "--dry-run",
        ])
        .bounded_output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    let line = out
        .lines()
        .find(|l| l.starts_with("/gamma_0_9_container "))
        .unwrap_or_else(|| panic!("{out}"));
    assert!(line.contains("exec: \"turbine_container\""), "{line}");
    assert!(
        line.contains("--ros-args -r __node:=gamma_0_9_container -- --load turbine_nodes::RegimeController --extra-arg use_intra_process_comms:=true --ros-args -r __node:=regime_controller -r __ns:=/gamma_0_9 --params-file "),
        "{line}"
    );
    assert!(
        line.contains("-- --load turbine_nodes::GeneratorPlant --extra-arg use_intra_process_comms:=true --ros-args -r __node:=generator_plant -r __ns:=/gamma_0_9 "),
        "{line}"
    );
    assert!(
        out.contains("<params_1> of /gamma_0_9/generator_plant in process"),
        "{out}"
    );
    assert!(out.contains("    gamma: 0.9"), "{out}");
    assert_eq!(
        out.lines().filter(|l| l.contains(" Node { pkg: ")).count(),
        6,
        "{out}"
    );
}
