//! The node set over DDS, started by `turbine launch`: reports equal the in-process study,
//! every sample is accounted once, a dying node stops the run.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use turbine_tests::BoundedOutput;

use serde_json::Value;
use turbine_core::params::Parameters;
use turbine_tests::{
    KillOnDrop, assert_results_match, bin_dir, command, head_of, launch_file, lines_of, stderr,
    stdout, wait_timeout,
};

const WIND: &str = "la_haute_borne_R80711_2014_10min.csv";
/// January 2014: 31 days of 10-min rows.
pub(crate) const MONTH: usize = 4464;
/// Two weeks of 10-min samples: the one-turbine dynamic study (the paper study runs one week).
const FORTNIGHT: usize = 2016;

/// Runs `turbine launch FILE args…` on its own domain; returns the report.
pub(crate) fn launch(file: &str, domain: u32, args: &[String], timeout: Duration) -> Value {
    launch_with_output(file, domain, args, timeout).0
}

/// As [`launch`], with the launcher's standard output and its standard error.
pub(crate) fn launch_with_output(
    file: &str,
    domain: u32,
    args: &[String],
    timeout: Duration,
) -> (Value, String, String) {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("report.json");
    let mut cmd = command("turbine");
    cmd.arg("launch")
        .arg(launch_file(file))
        .args(args)
        .arg(format!("report:={}", report.display()))
        .env("ROS_DOMAIN_ID", domain.to_string())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let child = cmd.spawn().unwrap();
    let mut guard = KillOnDrop(child);
    let drained = turbine_tests::drain_output(&mut guard.0);
    let (status, out, err) = turbine_tests::finish_drained(&mut guard.0, drained, timeout);
    let status =
        status.unwrap_or_else(|| panic!("{file} did not finish in {timeout:?}\n{out}\n{err}"));
    assert!(status.success(), "{file} failed: {status}\n{out}\n{err}");
    assert!(out.contains("Table II"), "{out}");
    let r = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    (r, out, err)
}

pub(crate) fn in_process(rows: usize, extra: &[&str]) -> Value {
    let dir = tempfile::tempdir().unwrap();
    let wind = head_of(WIND, rows, dir.path());
    let mut args = vec![
        "study",
        "--wind",
        wind.to_str().unwrap(),
        "--json",
        "-",
        "-q",
    ];
    args.extend_from_slice(extra);
    let o = turbine_tests::turbine(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_str(&stdout(&o)).unwrap()
}

pub(crate) fn check_execution(r: &Value, turbines: usize, reference: &str) {
    let x = &r["execution"];
    assert_eq!(x["transport"], "dds");
    assert_eq!(x["mode"], "lockstep");
    assert_eq!(x["turbines"].as_array().unwrap().len(), turbines);
    assert_eq!(x["reference"], reference);
}

#[test]
fn paper_study_over_dds_equals_in_process_steady_state() {
    let r = launch(
        "paper_study.launch.yaml",
        71,
        &[format!("max_samples:={MONTH}")],
        Duration::from_secs(120),
    );
    check_execution(&r, 4, "graph");
    assert_eq!(r["wind"]["samples"], MONTH as u64);
    assert_results_match(&r, &in_process(MONTH, &[]), 1e-9);
}

#[test]
fn one_turbine_over_dds_equals_in_process_dynamic() {
    let r = launch(
        "turbine.launch.yaml",
        72,
        &[
            format!("max_samples:={FORTNIGHT}"),
            "gamma:=0.9".into(),
            "method:=dynamic".into(),
        ],
        // About 40 s alone; twice that beside another long test on 2 cores.
        Duration::from_secs(600),
    );
    check_execution(&r, 1, "in-process");
    let ip = in_process(FORTNIGHT, &["--gamma", "0.9", "--method", "dynamic"]);
    assert_results_match(&r, &ip, 1e-9);
    // Same loop, same counters: every control step went over DDS.
    assert_eq!(
        r["dynamic_vs_steady_state"][0]["stats"],
        ip["dynamic_vs_steady_state"][0]["stats"]
    );
}

#[test]
fn one_turbine_over_dds_equals_in_process_steady_state() {
    let r = launch(
        "turbine.launch.yaml",
        73,
        &[format!("max_samples:={MONTH}"), "gamma:=0.7".into()],
        Duration::from_secs(120),
    );
    assert_results_match(&r, &in_process(MONTH, &["--gamma", "0.7"]), 1e-9);
}

#[test]
fn paper_study_over_dds_equals_in_process_dynamic_week() {
    let week = 1008;
    let r = launch(
        "paper_study.launch.yaml",
        74,
        &[format!("max_samples:={week}"), "method:=dynamic".into()],
        Duration::from_secs(300),
    );
    check_execution(&r, 4, "graph");
    assert_results_match(&r, &in_process(week, &["--method", "dynamic"]), 1e-9);
}

#[test]
fn a_killed_node_stops_the_launch_and_no_report_is_written() {
    for victim in ["generator_plant", "energy_accountant", "regime_controller"] {
        let dir = tempfile::tempdir().unwrap();
        let report = dir.path().join("report.json");
        let child = command("turbine")
            .arg("launch")
            .arg(launch_file("turbine.launch.yaml"))
            .arg("method:=dynamic")
            .arg(format!("report:={}", report.display()))
            .env("ROS_DOMAIN_ID", "75")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut guard = KillOnDrop(child);
        // The launcher prints every pid on stdout; the nodes log on stderr. Kill the victim once
        // the loop runs.
        let rx = lines_of(&mut guard.0);
        let mut pid = None;
        let mut seen = Vec::new();
        let started = Instant::now();
        let mut ready = 0;
        while ready < 2 && started.elapsed() < Duration::from_secs(30) {
            let Ok(line) = rx.recv_timeout(Duration::from_millis(200)) else {
                continue;
            };
            if let Some(rest) =
                line.strip_prefix(&format!("[launch] started /turbine/{victim} (pid "))
            {
                pid = rest.split(')').next().map(str::to_string);
            }
            if line.contains("plant ready") || line.contains("accounting 1 turbine") {
                ready += 1;
            }
            seen.push(line);
        }
        assert_eq!(ready, 2, "{victim}: the run did not start: {seen:#?}");
        std::thread::sleep(Duration::from_millis(1000));
        let pid = pid.expect("the launcher printed the pid");
        let killed = Command::new("kill").args(["-9", &pid]).status().unwrap();
        assert!(killed.success(), "{victim}: {seen:#?}");
        let t0 = Instant::now();
        let status = wait_timeout(&mut guard.0, Duration::from_secs(15)).expect("launch stopped");
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "{victim}: took {:?}",
            t0.elapsed()
        );
        assert_eq!(status.code(), Some(1), "{victim}");
        let err: Vec<String> = rx.try_iter().collect();
        let err = err.join("\n");
        assert!(
            err.contains(&format!("process /turbine/{victim} died (signal SIGKILL)")),
            "{victim}: {err}"
        );
        assert!(!report.exists(), "{victim}: a report was written");
    }
}

#[test]
fn bad_launch_arguments_and_node_parameters() {
    let o = turbine_tests::turbine(&["launch", &launch_file("turbine.launch.yaml"), "gama:=0.9"]);
    turbine_tests::assert_fails_with(&o, "unknown launch argument `gama`");
    let o = turbine_tests::turbine(&["launch", &launch_file("turbine.launch.yaml"), "gamma"]);
    turbine_tests::assert_fails_with(&o, "launch argument `gamma`: expected NAME:=VALUE");
    // A node refusing its parameters stops the launch, which names it.
    let o = command("turbine")
        .args(["launch", &launch_file("turbine.launch.yaml"), "gamma:=-1"])
        .env("ROS_DOMAIN_ID", "76")
        .bounded_output()
        .unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("parameter `gamma` must be finite and > 0, got -1"),
        "{err}"
    );
    assert!(
        err.contains("process /turbine/generator_plant died (exit code 1)"),
        "{err}"
    );
    // Nodes alone: bad ROS arguments and parameters exit non-zero with the name.
    for (args, expected) in [
        (
            vec!["--ros-args", "-p", "method:=fast"],
            "parameter `method` must be `steady-state` or `dynamic`",
        ),
        (
            vec!["--ros-args", "-p", "rotor_radius:=-3"],
            "parameter `rotor_radius` must be finite and > 0",
        ),
        (
            vec!["--ros-args", "-p", "no_such:=1"],
            "unknown parameter `no_such`",
        ),
        (vec!["--ros-args", "--bogus"], "unknown argument `--bogus`"),
        (vec!["--ros-args", "-r", "__node:=9x"], "node name `9x`"),
    ] {
        let o = Command::new(bin_dir().join("regime_controller"))
            .args(&args)
            .env("ROS_DOMAIN_ID", "77")
            .bounded_output()
            .unwrap();
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(expected), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    let o = Command::new(bin_dir().join("wind_replay"))
        .args(["--ros-args", "-p", "wind_file:=/nonexistent.csv"])
        .env("ROS_DOMAIN_ID", "77")
        .bounded_output()
        .unwrap();
    assert!(
        stderr(&o).contains("/nonexistent.csv: cannot read"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn paced_run_follows_the_wall_clock_and_reports_itself() {
    // 24 samples of 600 s at 3000 × real time: 4.8 s of wall time, a control period 333 µs. On
    // a loaded machine the controller's first answer came 15 periods late, and a plant that
    // ran its rotor free until then ended at a standstill (RELIABILITY.md); it waits for it now.
    let t0 = Instant::now();
    let r = launch(
        "turbine.launch.yaml",
        78,
        &[
            "max_samples:=24".into(),
            "speedup:=3000".into(),
            "method:=dynamic".into(),
        ],
        Duration::from_secs(60),
    );
    let wall = t0.elapsed().as_secs_f64();
    assert!(wall > 4.5, "paced run took only {wall} s");
    let x = &r["execution"];
    assert_eq!(x["mode"], "paced");
    assert_eq!(x["speedup"], 3000.0);
    assert_eq!(r["wind"]["samples"], 24);
    // Real delays, and only the simulated time the plant kept up with (on a loaded machine it
    // integrates less of each sample): never more than the lockstep result, and at least what
    // that coverage gives.
    let coverage = x["time_coverage"].as_f64().unwrap();
    assert!(coverage > 0.2 && coverage <= 1.0, "{coverage}");
    let lockstep = in_process(24, &["--gamma", "1", "--method", "dynamic"]);
    let (e, e0) = (
        r["results"][0]["energy_wh"].as_f64().unwrap(),
        lockstep["results"][0]["energy_wh"].as_f64().unwrap(),
    );
    assert!(e <= 1.05 * e0, "{e} vs lockstep {e0}");
    assert!(
        e >= 0.8 * coverage * e0,
        "{e} vs lockstep {e0} at coverage {coverage}"
    );
}

#[test]
fn a_rotor_braked_to_a_standstill_is_named_and_booked_as_in_process() {
    // Every command 15 control periods late: the stale MPPT torque brakes the rotor to a
    // standstill it never leaves (README, faults), within the first hour.
    let dir = tempfile::tempdir().unwrap();
    let faults = dir.path().join("delay.yaml");
    std::fs::write(&faults, "seed: 1\ncommands:\n  delay_steps: 15\n").unwrap();
    let faults = faults.to_str().unwrap();
    let (r, out, err) = launch_with_output(
        "turbine.launch.yaml",
        37,
        &[
            "max_samples:=12".into(),
            "method:=dynamic".into(),
            format!("faults:={faults}"),
        ],
        Duration::from_secs(120),
    );
    let out = format!("{out}{err}");
    let warning = out
        .lines()
        .find(|l| l.contains("the rotor stands still in"))
        .unwrap_or_else(|| panic!("no standstill named:\n{out}"));
    assert!(
        warning.contains("[WARN]") && warning.contains("generator_plant"),
        "{warning}"
    );
    assert!(
        warning.contains("delays by 15 control period(s)"),
        "{warning}"
    );
    let alone = in_process(
        12,
        &["--gamma", "1", "--method", "dynamic", "--faults", faults],
    );
    assert_results_match(&r, &alone, 1e-9);
    // Nothing like it without the delay.
    let e = r["results"][0]["energy_wh"].as_f64().unwrap();
    let e0 = in_process(12, &["--gamma", "1", "--method", "dynamic"])["results"][0]["energy_wh"]
        .as_f64()
        .unwrap();
    assert!(e < 0.5 * e0, "{e} vs {e0} without the delay");
}

#[test]
fn declared_parameters_are_visible_through_the_parameter_services() {
    let domain = "79";
    let start = |exe: &str, extra: &[&str]| {
        let mut args = vec!["--ros-args", "-r", "__ns:=/p"];
        args.extend_from_slice(extra);
        KillOnDrop(
            Command::new(bin_dir().join(exe))
                .args(&args)
                .env("ROS_DOMAIN_ID", domain)
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap(),
        )
    };
    let _plant = start(
        "generator_plant",
        &["-p", "gamma:=0.8", "-p", "method:=dynamic"],
    );
    let _controller = start("regime_controller", &[]);
    let param = |args: &[&str]| {
        command("turbine")
            .arg("param")
            .args(args)
            .env("ROS_DOMAIN_ID", domain)
            .bounded_output()
            .unwrap()
    };
    let o = param(&["list", "/p/generator_plant"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let names: Vec<String> = stdout(&o).lines().map(|l| l.trim().to_string()).collect();
    for n in [
        "gamma",
        "method",
        "use_sim_time",
        "inertia",
        "rotor_radius",
        "speedup",
    ] {
        assert!(names.iter().any(|x| x == n), "{n} not in {names:?}");
    }
    let o = param(&[
        "get",
        "/p/generator_plant",
        "gamma",
        "method",
        "rotor_radius",
    ]);
    assert_eq!(
        stdout(&o),
        "gamma: Double value is: 0.8\nmethod: String value is: dynamic\nrotor_radius: Double value is: 40.0\n"
    );
    // ros2 param describe: the parameter struct's doc comment, read-only.
    let gamma_doc = turbine_core::model::plant::PlantParams::default()
        .descriptors()
        .into_iter()
        .find(|d| d.name == "gamma")
        .unwrap()
        .description;
    let o = param(&["describe", "/p/generator_plant", "gamma", "method"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(
        text.starts_with(&format!(
            "Parameter name: gamma\n  Type: double\n  Description: {gamma_doc}\n  Constraints:\n    Read only: true\n"
        )),
        "{text}"
    );
    assert!(
        text.contains("Parameter name: method\n  Type: string\n"),
        "{text}"
    );
    let o = param(&["describe", "/p/generator_plant", "gama"]);
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    assert!(
        stderr(&o).contains("`gama` is not declared"),
        "{}",
        stderr(&o)
    );
    // ros2 param set: parameters are read at start-up; only the value the node has is accepted.
    let o = param(&["set", "/p/generator_plant", "gamma", "0.8"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stdout(&o), "Set parameter successful\n");
    let o = param(&["set", "/p/generator_plant", "gamma", "0.7"]);
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    assert!(
        stderr(&o).contains("setting parameter failed: parameter `gamma` is read at start-up")
            && stderr(&o).contains("-p gamma:=VALUE"),
        "{}",
        stderr(&o)
    );
    let o = param(&["set", "/p/generator_plant", "gama", "0.7"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("`gama` is not declared"),
        "{}",
        stderr(&o)
    );
    // The value the node has is still the one it started with.
    let o = param(&["get", "/p/generator_plant", "gamma"]);
    assert_eq!(
        stdout(&o),
        "gamma: Double value is: 0.8\n",
        "{}",
        stderr(&o)
    );
    // γ exists only in the plant.
    let o = param(&["list", "/p/regime_controller"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        !stdout(&o).lines().any(|l| l.trim() == "gamma"),
        "{}",
        stdout(&o)
    );
    assert!(stdout(&o).contains("rotor_radius"));
    let o = param(&["list", "/p/no_such_node", "--timeout", "1"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("no answer from list_parameters"),
        "{}",
        stderr(&o)
    );
}
