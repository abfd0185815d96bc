//! Non-ideal torque end to end, in-process: fault scenarios, the torque monitor's estimate and
//! alarms, and what the compensating controller wins back (issue 8's targets), through
//! `turbine study`.

use serde_json::Value;
use turbine_tests::{stderr, stdout, turbine};

fn study(extra: &[&str]) -> Value {
    let mut args = vec!["study", "--json", "-", "--quiet"];
    args.extend_from_slice(extra);
    let o = turbine(&args);
    assert!(o.status.success(), "turbine {args:?}: {}", stderr(&o));
    serde_json::from_str(&stdout(&o)).expect("the report is JSON")
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// A scenario file in a fresh temporary directory (kept alive by the returned guard).
fn scenario(text: &str) -> (tempfile::TempDir, String) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("faults.yaml");
    std::fs::write(&path, text).unwrap();
    (dir, path.display().to_string())
}

/// The bundled default wind year (La Haute Borne 2014).
const LA_HAUTE_BORNE: &str = "la_haute_borne_R80711_2014_10min.csv";
/// The second bundled year (brightwind's demo mast, 2016): the targets must hold on wind the
/// method was not tuned on, too.
const BRIGHTWIND: &str = "brightwind_demo_80m_2016-01-10_to_2017-01-09_10min.csv";
/// Both bundled years.
const YEARS: [&str; 2] = [LA_HAUTE_BORNE, BRIGHTWIND];

/// Each bundled year with each method.
fn years_and_methods() -> impl Iterator<Item = (&'static str, &'static str)> {
    YEARS
        .into_iter()
        .flat_map(|f| [(f, "steady-state"), (f, "dynamic")])
}

/// Whether a sample's wind makes the turbine produce (regimes II and III).
fn producing(wind: f64) -> bool {
    (4.0..25.0).contains(&wind)
}

/// The first `rows` rows of the bundled wind year `file`, as a file.
fn wind_rows(file: &str, rows: usize) -> (tempfile::TempDir, String) {
    wind_rows_from(file, 0, rows)
}

/// Rows of the bundled year `file` up to and including the one that completes a day (144
/// samples) of production (regimes II and III).
fn one_day_of_production(file: &str) -> usize {
    wind_table(file)
        .iter()
        .enumerate()
        .filter(|(_, (_, v))| producing(*v))
        .nth(143)
        .map(|(i, _)| i + 1)
        .unwrap_or_else(|| panic!("{file} has less than a day of production"))
}

#[test]
fn the_monitor_finds_a_constant_gamma_within_one_percent_after_a_day_of_production() {
    for (file, method) in years_and_methods() {
        let rows = one_day_of_production(file);
        let (_dir, wind) = wind_rows(file, rows);
        let r = study(&[
            "--wind",
            &wind,
            "--method",
            method,
            "--gamma",
            "1.0,0.9,0.8,0.7",
        ]);
        for res in r["results"].as_array().unwrap() {
            let g = f(&res["gamma"]);
            let m = &res["monitor"];
            let hat = f(&m["gamma_hat"]);
            assert!(
                (hat - g).abs() <= 0.01 * g,
                "{file}, {method}, γ = {g}: γ̂ = {hat} after {rows} rows: {m}"
            );
            // A deviation from nominal torque is an alarm; nominal torque is none.
            let alarms = m["alarms"].as_array().unwrap();
            assert_eq!(
                alarms.is_empty(),
                g == 1.0,
                "{file}, {method}, γ = {g}: {m}"
            );
        }
    }
}

#[test]
fn compensation_with_a_converter_margin_wins_back_nine_tenths_of_the_loss() {
    // A month: the dynamic method integrates every period once the compensation acts.
    for (file, method) in years_and_methods() {
        let (_dir, wind) = wind_rows(file, 4464);
        let r = study(&[
            "--wind",
            &wind,
            "--method",
            method,
            "--compensate",
            "-p",
            "max_torque_pu:=1.5",
        ]);
        let ideal = f(&r["results"][0]["energy_wh"]);
        for res in r["results"].as_array().unwrap() {
            let g = f(&res["gamma"]);
            let c = &res["compensation"];
            let e = f(&c["energy_wh"]);
            // Never above ideal control by more than what the meter's noise allows.
            assert!(
                e <= ideal * 1.002,
                "{file}, {method}, γ = {g}: {e} > {ideal}"
            );
            if g < 1.0 {
                let recovered = f(&c["recovered_pct"]);
                assert!(
                    recovered >= 90.0,
                    "{file}, {method}, γ = {g}: {recovered} % recovered: {c}"
                );
            }
        }
    }
}

#[test]
fn compensation_within_the_default_limit_reports_and_explains_the_residual_loss() {
    let r = study(&["--compensate"]);
    let res = &r["results"][3];
    assert_eq!(f(&res["gamma"]), 0.7);
    let c = &res["compensation"];
    assert_eq!(f(&c["max_torque_pu"]), 1.1);
    assert!(f(&c["residual_loss_wh"]) > 0.0, "{c}");
    assert!(f(&c["recovered_pct"]) < 90.0, "{c}");
    let o = turbine(&["study", "--compensate"]);
    let text = stdout(&o);
    assert!(text.contains("Compensation"), "{text}");
    assert!(text.contains("Why some loss remains"), "{text}");
}

#[test]
fn a_scale_step_mid_year_is_alarmed_within_an_hour_of_production_and_not_before() {
    for (file, step_at) in [
        (LA_HAUTE_BORNE, "2014-07-01T00:00:00Z"),
        (BRIGHTWIND, "2016-07-10T00:00:00Z"),
    ] {
        let step_s = unix_s(step_at);
        let (_d, faults) = scenario(&format!(
            "seed: 3\ntorque:\n  - at: {step_at}\n    scale: 0.9\n"
        ));
        let rows = wind_table(file);
        let step_row = rows.iter().position(|(t, _)| *t >= step_s).unwrap();
        // Steady-state: the year. Dynamic (every period integrated): ten days either side.
        let (_w, around) = wind_rows_from(file, step_row - 1_440, 2_880);
        // The end of the step's first hour of production (six 10-min samples in II or III).
        let deadline = rows
            .iter()
            .filter(|(t, v)| *t >= step_s && producing(*v))
            .nth(5)
            .map(|(t, _)| t + 600.0)
            .unwrap();
        let year = turbine_tests::data_file(file).display().to_string();
        for (method, wind) in [("steady-state", &year), ("dynamic", &around)] {
            let r = study(&[
                "--faults",
                faults.as_str(),
                "--method",
                method,
                "--gamma",
                "1.0",
                "--wind",
                wind,
            ]);
            let alarms = r["results"][0]["monitor"]["alarms"]
                .as_array()
                .unwrap()
                .clone();
            assert!(!alarms.is_empty(), "{file}, {method}: no alarm");
            let first = alarms[0]["at"].as_str().unwrap();
            let at = unix_s(first);
            assert!(
                at >= step_s,
                "{file}, {method}: alarm at {first}, before the step"
            );
            assert!(
                at <= deadline,
                "{file}, {method}: first alarm at {first}, after {deadline}"
            );
            assert_eq!(alarms[0]["level"], "WARN", "{file}, {method}");
        }
    }
}

/// An ISO-8601 time as Unix seconds.
fn unix_s(text: &str) -> f64 {
    turbine_core::wind::parse_time(text).unwrap_or_else(|| panic!("not a time: {text}")) as f64
        / 1000.0
}

/// (start time [Unix s], wind [m/s]; NaN when missing) of every row of the bundled year `file`.
fn wind_table(file: &str) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(turbine_tests::data_file(file)).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let mut c = l.split(',');
            let t = unix_s(c.next().unwrap());
            (t, c.next().and_then(|v| v.parse().ok()).unwrap_or(f64::NAN))
        })
        .collect()
}

/// `rows` rows of the bundled wind year `file` from row `first` on (0-based), as a file.
fn wind_rows_from(file: &str, first: usize, rows: usize) -> (tempfile::TempDir, String) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("wind.csv");
    let text = std::fs::read_to_string(turbine_tests::data_file(file)).unwrap();
    let mut lines = text.lines();
    let mut out = vec![lines.next().unwrap()];
    out.extend(lines.skip(first).take(rows));
    std::fs::write(&path, out.join("\n") + "\n").unwrap();
    (dir, path.display().to_string())
}

#[test]
fn a_fault_free_year_raises_no_alarm() {
    for (file, method) in years_and_methods() {
        let wind = turbine_tests::data_file(file).display().to_string();
        let r = study(&["--method", method, "--gamma", "1.0", "--wind", &wind]);
        let m = &r["results"][0]["monitor"];
        assert_eq!(
            m["alarms"].as_array().unwrap().len(),
            0,
            "{file}, {method}: {m}"
        );
        assert!(
            (f(&m["gamma_hat"]) - 1.0).abs() < 0.005,
            "{file}, {method}: {m}"
        );
    }
}

#[test]
fn bad_scenarios_are_named_with_file_key_and_line() {
    let cases = [
        (
            "seed: 1\ntorque:\n  - scale: 0.9\n    colour: red\n",
            "colour",
            4,
        ),
        (
            "torque:\n  - at: 2030-01-01T00:00:00Z\n    scale: 0.9\n",
            "at",
            2,
        ),
        ("sensors:\n  wind_speed: {gain: .nan}\n", "gain", 2),
        ("torque:\n  - scale: 5.0\n", "scale", 2),
        (
            "commands:\n  loss_probability: 1.5\n",
            "loss_probability",
            2,
        ),
        ("torque: [\n", "", 1),
    ];
    for (text, key, line) in cases {
        let (_d, path) = scenario(text);
        let o = turbine(&["study", "--quiet", "--faults", &path]);
        let e = stderr(&o);
        assert!(!o.status.success(), "{text}: accepted");
        assert!(!e.contains("panicked"), "{e}");
        assert!(e.contains("faults.yaml"), "{text}: {e}");
        assert!(e.contains(key), "{text}: {e}");
        assert!(
            e.contains(&format!(":{line}")),
            "{text}: line {line} not named: {e}"
        );
    }
    let o = turbine(&["study", "--quiet", "--faults", "/nonexistent/faults.yaml"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("/nonexistent/faults.yaml"),
        "{}",
        stderr(&o)
    );
}

/// A scenario with every kind of cause on January 1st: a ramp of the scale, the thermal drift
/// driven by the bundled ambient temperature, a noisy speed sensor, lost commands.
fn mixed_scenario() -> (tempfile::TempDir, String) {
    let ambient = turbine_tests::data_file("la_haute_borne_R80711_2014_ambient_c.csv");
    scenario(&format!(
        "seed: 7\ntorque:\n  - at: 2014-01-01T12:00:00Z\n    scale: 0.95\n    ramp_s: 3600\n  \
         - temperature_coefficient_per_k: -0.001\n    ambient: {}\n    rise_at_rated_k: 60\n    \
         time_constant_s: 3600\nsensors:\n  generator_speed: {{noise_std: 0.001}}\n\
         commands:\n  loss_probability: 0.01\n",
        ambient.display()
    ))
}

#[test]
fn faults_and_compensation_over_dds_equal_in_process_dynamic() {
    let (_d, faults) = mixed_scenario();
    let day = 144;
    let r = crate::nodes::launch(
        "turbine.launch.yaml",
        52,
        &[
            format!("max_samples:={day}"),
            "gamma:=0.9".into(),
            "method:=dynamic".into(),
            format!("faults:={faults}"),
            "compensate:=true".into(),
        ],
        std::time::Duration::from_secs(400),
    );
    let ip = crate::nodes::in_process(
        day,
        &[
            "--gamma",
            "0.9",
            "--method",
            "dynamic",
            "--faults",
            &faults,
            "--compensate",
        ],
    );
    // Energies, γ̂, its error and every alarm time.
    turbine_tests::assert_results_match(&r, &ip, 1e-9);
    let m = &r["results"][0]["compensation"]["monitor"];
    assert!(!m["alarms"].as_array().unwrap().is_empty(), "{m}");
}

#[test]
fn faults_and_compensation_over_dds_equal_in_process_steady_state_paper_study() {
    let (_d, faults) = mixed_scenario();
    let month = crate::nodes::MONTH;
    let r = crate::nodes::launch(
        "paper_study.launch.yaml",
        53,
        &[
            format!("max_samples:={month}"),
            format!("faults:={faults}"),
            "compensate:=true".into(),
        ],
        std::time::Duration::from_secs(300),
    );
    let ip = crate::nodes::in_process(month, &["--faults", &faults, "--compensate"]);
    turbine_tests::assert_results_match(&r, &ip, 1e-9);
    for res in r["results"].as_array().unwrap() {
        assert!(
            res["monitor"].is_object() && res["compensation"].is_object(),
            "{res}"
        );
    }
}

#[test]
fn diagnostics_are_decoded_by_cyclone_from_the_standard_definition() {
    use std::process::{Command, Stdio};
    use std::time::{Duration, Instant};
    let domain = 54;
    let script = turbine_tests::workspace_root()
        .join("tests")
        .join("interop")
        .join("diagnostics_peer.py");
    let mut child = Command::new(turbine_tests::python())
        .arg(&script)
        .args(["--count", "30", "--timeout", "240"])
        .env("ROS_DOMAIN_ID", domain.to_string())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the python peer starts");
    let lines = turbine_tests::lines_of(&mut child);
    let _peer = turbine_tests::KillOnDrop(child);
    let wait_for = |prefix: &str, timeout: Duration| -> String {
        let end = Instant::now() + timeout;
        let mut seen = Vec::new();
        while let Some(left) = end.checked_duration_since(Instant::now()) {
            match lines.recv_timeout(left) {
                Ok(l) if l.starts_with(prefix) => return l,
                Ok(l) => seen.push(l),
                Err(_) => break,
            }
        }
        panic!(
            "no `{prefix}` from the peer in {timeout:?}:\n{}",
            seen.join("\n")
        )
    };
    wait_for("EVENT ready", Duration::from_secs(60));
    crate::nodes::launch(
        "turbine.launch.yaml",
        domain,
        &["max_samples:=300".into(), "gamma:=0.9".into()],
        Duration::from_secs(240),
    );
    let line = wait_for("SUMMARY ", Duration::from_secs(60));
    let s: Value = serde_json::from_str(line.trim_start_matches("SUMMARY ")).unwrap();
    assert!(s["arrays"].as_u64().unwrap() >= 30, "{s}");
    assert!(
        s["names"]
            .as_array()
            .unwrap()
            .iter()
            .any(|n| n.as_str().unwrap().contains("torque")),
        "{s}"
    );
    assert_eq!(s["hardware_ids"], serde_json::json!(["/turbine"]), "{s}");
    // γ = 0.9 deviates from nominal torque: WARN.
    assert!(s["levels"].as_array().unwrap().contains(&1.into()), "{s}");
    let hat = f(&s["gamma_hat"]["/turbine"]);
    assert!((hat - 0.9).abs() < 0.009, "{s}");
}

#[test]
fn monitor_and_compensation_work_in_turbulence() {
    // The windiest two days of the year (December 11th and 12th, mean 10.6 m/s: regimes II
    // and III), Kaimal turbulence at 12 %.
    let (_w, wind) = wind_rows_from(LA_HAUTE_BORNE, 344 * 144, 288);
    let r = study(&[
        "--wind",
        &wind,
        "--method",
        "dynamic",
        "--turbulence-intensity",
        "0.12",
        "--gamma",
        "1.0,0.8",
        "--compensate",
        "-p",
        "max_torque_pu:=1.5",
    ]);
    assert_eq!(r["scenario"]["turbulence_intensity"], 0.12);
    assert!(
        r["scenario"]["wind_model"]
            .as_str()
            .unwrap()
            .contains("Kaimal"),
        "{}",
        r["scenario"]
    );
    let res = &r["results"][1];
    let hat = f(&res["monitor"]["gamma_hat"]);
    assert!((hat - 0.8).abs() <= 0.008, "γ̂ = {hat} in turbulence");
    let recovered = f(&res["compensation"]["recovered_pct"]);
    assert!(
        recovered >= 90.0,
        "{recovered} % recovered in turbulence: {}",
        res["compensation"]
    );
    // Nothing settles in turbulence: every control period was integrated.
    let stats = &r["dynamic_vs_steady_state"][1]["stats"];
    assert_eq!(f(&stats["fast_forwarded_s"]), 0.0, "{stats}");
}
