//! Scenario files: parsing, validation and their messages; determinism of the instances.

use std::path::{Path, PathBuf};

use proptest::prelude::*;

use super::*;
use crate::model::turbine::Turbine;
use crate::wind::parse_time;

/// 2014 in Unix seconds, the span of the bundled data.
fn span() -> (f64, f64) {
    let a = parse_time("2014-01-01T00:00:00Z").unwrap() as f64 / 1000.0;
    let b = parse_time("2015-01-01T00:00:00Z").unwrap() as f64 / 1000.0;
    (a, b)
}

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn parse(text: &str) -> Result<FaultScenario, ScenarioError> {
    FaultScenario::parse_in(text, "faults.yaml", Some(&data_dir()))
}

fn validate(text: &str, gammas: &[f64]) -> Result<FaultScenario, ScenarioError> {
    let s = parse(text)?;
    let (a, b) = span();
    s.validate(a, b, &Turbine::paper(), gammas)?;
    Ok(s)
}

fn message(r: Result<FaultScenario, ScenarioError>) -> String {
    r.expect_err("the scenario must be rejected").to_string()
}

const FULL: &str = "\
seed: 1
torque:
  - at: 2014-05-01T00:00:00Z
    scale: 0.9
  - at: 2014-06-01T00:00:00Z
    offset_nm: -20000
    ramp_s: 600
  - temperature_coefficient_per_k: -0.001
    reference_c: 20
    ambient: data/la_haute_borne_R80711_2014_ambient_c.csv
    rise_at_rated_k: 60
    time_constant_s: 3600
sensors:
  generator_speed: {gain: 1.0, bias: 0.0, noise_std: 0.1}
  wind_speed:
    gain: 1.02
    stuck_from: 2014-12-01T00:00:00Z
    dropouts: [{at: 2014-03-01T00:00:00Z, duration_s: 3600}]
  electrical_power: {gain: 1.0, noise_std_pct: 0.5, bias_w: 10}
commands:
  delay_steps: 2
  loss_probability: 0.01
";

#[test]
fn full_scenario() {
    let s = validate(FULL, &[0.9, 1.0, 1.1]).unwrap();
    assert_eq!(s.seed, 1);
    assert_eq!(s.torque.len(), 3);
    let may = parse_time("2014-05-01T00:00:00Z").unwrap() as f64 / 1000.0;
    assert_eq!(
        s.torque[0],
        TorqueEntry::Scale(Step {
            at: Some(may),
            value: 0.9,
            ramp_s: 0.0
        })
    );
    let th = s.thermal().unwrap();
    assert_eq!(th.rise_at_rated_k, 60.0);
    let Ambient::Series(a) = &th.ambient else {
        panic!()
    };
    assert_eq!(a.at(may), 11.30); // line 17282 of the file
    assert_eq!(s.sensors.wind_speed.dropouts[0].duration_s, 3600.0);
    assert_eq!(s.sensors.electrical_power.noise_std_pct, 0.5);
    assert_eq!(s.commands.delay_steps, 2);
    assert_eq!(s.line_of("torque[1].offset_nm"), 6);
    assert_eq!(s.line_of("sensors.wind_speed.dropouts[0].at"), 18);
    assert!(!s.is_fault_free_torque());
    assert!(!s.is_fault_free_sensors());
    assert!(!s.is_fault_free_commands());
}

#[test]
fn defaults() {
    let s = parse("").unwrap();
    assert_eq!(
        FaultScenario {
            name: "(no fault scenario)".into(),
            ..s.clone()
        },
        FaultScenario::default()
    );
    assert_eq!(s.sensors.electrical_power.noise_std_pct, 1.0);
    assert!(s.is_fault_free_torque() && s.is_fault_free_sensors() && s.is_fault_free_commands());
    let s = parse("sensors:\n  electrical_power: {noise_std_pct: 0}\n").unwrap();
    assert_eq!(s.sensors.electrical_power.noise_std_pct, 0.0);
    let (a, b) = span();
    FaultScenario::default()
        .validate(a, b, &Turbine::paper(), &[0.5, 2.0])
        .unwrap();
    // A γ beyond γ_max is the study's error, not the scenario's.
    FaultScenario::default()
        .validate(a, b, &Turbine::paper(), &[3.0])
        .unwrap();
}

#[test]
fn bundled_ambient_file() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("faults.yaml");
    let ambient = data_dir().join("data/la_haute_borne_R80711_2014_ambient_c.csv");
    std::fs::write(
        &file,
        format!(
            "torque:\n  - temperature_coefficient_per_k: -0.001\n    ambient: {}\n",
            ambient.display()
        ),
    )
    .unwrap();
    let s = FaultScenario::load(&file).unwrap();
    let Ambient::Series(a) = &s.thermal().unwrap().ambient else {
        panic!()
    };
    let (t0, t1) = span();
    assert_eq!((a.start_s(), a.end_s()), (t0, t1));
    assert_eq!(a.at(t0), 4.30);
    assert_eq!(a.at(t0 + 1199.0), 4.38);
    assert_eq!(a.at(t1 - 1.0), 0.54);
    let (lo, hi) = a.range(t0, t1);
    assert!(lo < -5.0 && hi > 25.0 && lo < hi, "{lo} {hi}");
    // The thermal factor follows the file.
    let m = TorqueFaultModel::new(&s.torque, 1e4, t0);
    assert!((m.factor(t0).0 - (1.0 - 0.001 * (4.30 - 20.0))).abs() < 1e-12);
    // The data must lie within the file.
    let e = s
        .validate(t0 - 600.0, t1, &Turbine::paper(), &[1.0])
        .unwrap_err()
        .to_string();
    assert!(e.contains(":3: torque[0].ambient: "), "{e}");
    assert!(e.contains("not all of the wind data"), "{e}");
}

#[test]
fn ambient_relative_to_scenario_then_missing() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("amb.csv"),
        "time,temp\n2014-01-01T00:00:00Z,\n2014-01-01T00:10:00Z,5\n2014-01-01T00:20:00Z,\n2014-01-01T00:30:00Z,7\n",
    )
    .unwrap();
    let file = dir.path().join("s.yaml");
    std::fs::write(
        &file,
        "torque:\n  - temperature_coefficient_per_k: 0.01\n    ambient: amb.csv\n",
    )
    .unwrap();
    let s = FaultScenario::load(&file).unwrap();
    let Ambient::Series(a) = &s.thermal().unwrap().ambient else {
        panic!()
    };
    let t0 = span().0;
    // Before the first valid value: the first valid one; missing ones hold the last.
    assert_eq!(
        [0.0, 600.0, 1200.0, 1800.0].map(|d| a.at(t0 + d)),
        [5.0, 5.0, 5.0, 7.0]
    );
    let e = FaultScenario::parse(
        "torque:\n  - temperature_coefficient_per_k: 0.01\n    ambient: no/such.csv\n",
        "x.yaml",
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.starts_with("x.yaml:3: torque[0].ambient: ambient temperature: no/such.csv: cannot read"),
        "{e}"
    );
    let e = FaultScenario::load(Path::new("/nonexistent/f.yaml")).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("/nonexistent/f.yaml: cannot read fault scenario"),
        "{e}"
    );
}

#[test]
fn unknown_keys_at_every_level() {
    for (text, expected) in [
        ("sede: 1\n", "faults.yaml:1: sede: unknown key"),
        (
            "torque:\n  - scale: 0.9\n    ramp: 5\n",
            "faults.yaml:3: torque[0].ramp: unknown key",
        ),
        (
            "sensors:\n  wind_speed:\n    gian: 1\n",
            "faults.yaml:3: sensors.wind_speed.gian: unknown key",
        ),
        (
            "sensors:\n  rotor_speed: {}\n",
            "faults.yaml:2: sensors.rotor_speed: unknown key",
        ),
        (
            "sensors:\n  wind_speed:\n    dropouts:\n      - {at: 2014-02-01, length: 5}\n",
            "faults.yaml:4: sensors.wind_speed.dropouts[0].length: unknown key",
        ),
        (
            "commands:\n  delay: 1\n",
            "faults.yaml:2: commands.delay: unknown key",
        ),
    ] {
        let e = message(parse(text));
        assert!(e.starts_with(expected), "{e}");
    }
}

#[test]
fn values_out_of_range() {
    for (text, expected) in [
        (
            "torque:\n  - scale: 0.9\n  - at: 2014-02-01\n    scale: -0.5\n",
            "faults.yaml:4: torque[1].scale: must be finite and > 0, got -0.5",
        ),
        (
            "torque:\n  - scale: .nan\n",
            "faults.yaml:2: torque[0].scale: must be finite and > 0, got NaN",
        ),
        (
            "torque:\n  - offset_nm: .inf\n",
            "faults.yaml:2: torque[0].offset_nm: must be finite, got inf",
        ),
        (
            "torque:\n  - scale: 1\n    ramp_s: -1\n",
            "faults.yaml:3: torque[0].ramp_s: must be finite and >= 0",
        ),
        (
            "torque:\n  - temperature_coefficient_per_k: 0\n    ambient_c: 10\n    time_constant_s: 0\n",
            "faults.yaml:4: torque[0].time_constant_s: must be finite and > 0, got 0",
        ),
        (
            "sensors:\n  generator_speed: {gain: 0}\n",
            "faults.yaml:2: sensors.generator_speed.gain: must be finite and > 0, got 0",
        ),
        (
            "sensors:\n  wind_speed:\n    noise_std: -.inf\n",
            "faults.yaml:3: sensors.wind_speed.noise_std: must be finite and >= 0, got -inf",
        ),
        (
            "sensors:\n  electrical_power:\n    bias_w: .NaN\n",
            "faults.yaml:3: sensors.electrical_power.bias_w: must be finite, got NaN",
        ),
        (
            "commands:\n  loss_probability: 1\n",
            "faults.yaml:2: commands.loss_probability: must be >= 0 and < 1, got 1",
        ),
        (
            "commands:\n  delay_steps: 1.5\n",
            "faults.yaml:2: commands.delay_steps: must be an integer >= 0, got 1.5",
        ),
        (
            "commands:\n  delay_steps: -1\n",
            "faults.yaml:2: commands.delay_steps: must be an integer >= 0, got -1",
        ),
        (
            "seed: -3\n",
            "faults.yaml:1: seed: must be an integer >= 0, got -3",
        ),
        (
            "torque:\n  - scale: fast\n",
            "faults.yaml:2: torque[0].scale: must be a number, got 'fast'",
        ),
        (
            "torque:\n  - at: monday\n    scale: 1\n",
            "faults.yaml:2: torque[0].at: must be a time",
        ),
        (
            "torque: 3\n",
            "faults.yaml:1: torque: must be a list, got 3",
        ),
        (
            "sensors: [1]\n",
            "faults.yaml:1: sensors: must be a map, got a list",
        ),
    ] {
        let e = message(parse(text));
        assert!(e.starts_with(expected), "{text}\n{e}");
    }
}

#[test]
fn entry_kinds() {
    let e = message(parse("torque:\n  - scale: 0.9\n    offset_nm: 5\n"));
    assert!(
        e.starts_with("faults.yaml:3: torque[0].offset_nm: cannot be mixed with `scale`"),
        "{e}"
    );
    let e = message(parse("torque:\n  - scale: 0.9\n    ambient_c: 5\n"));
    assert!(
        e.starts_with("faults.yaml:3: torque[0].ambient_c: not a key of a scale entry"),
        "{e}"
    );
    let e = message(parse(
        "torque:\n  - temperature_coefficient_per_k: 0.1\n    at: 2014-02-01\n    ambient_c: 3\n",
    ));
    assert!(
        e.starts_with("faults.yaml:3: torque[0].at: not a key of a thermal entry"),
        "{e}"
    );
    let e = message(parse("torque:\n  - at: 2014-02-01\n"));
    assert!(
        e.starts_with("faults.yaml:2: torque[0]: an entry needs one of"),
        "{e}"
    );
    let e = message(parse("torque:\n  - temperature_coefficient_per_k: 0.1\n"));
    assert!(
        e.starts_with("faults.yaml:2: torque[0]: a thermal entry needs `ambient`"),
        "{e}"
    );
    let e = message(parse(
        "torque:\n  - temperature_coefficient_per_k: 0.1\n    ambient_c: 3\n    ambient: a.csv\n",
    ));
    assert!(
        e.starts_with("faults.yaml:4: torque[0].ambient: give either"),
        "{e}"
    );
    let e = message(parse(
        "torque:\n  - {temperature_coefficient_per_k: 0.1, ambient_c: 3}\n  - {temperature_coefficient_per_k: 0.1, ambient_c: 3}\n",
    ));
    assert!(
        e.starts_with(
            "faults.yaml:3: torque[1].temperature_coefficient_per_k: a second thermal entry"
        ),
        "{e}"
    );
}

#[test]
fn time_order_and_span() {
    let e = message(parse(
        "torque:\n  - at: 2014-06-01\n    scale: 0.9\n  - offset_nm: 3\n  - at: 2014-05-01\n    scale: 0.8\n",
    ));
    assert!(
        e.starts_with("faults.yaml:5: torque[2].at: 2014-05-01T00:00:00Z is before torque[0].at"),
        "{e}"
    );
    // Kinds are ordered separately: an offset may come before a later scale.
    parse("torque:\n  - at: 2014-06-01\n    offset_nm: 1\n  - at: 2014-05-01\n    scale: 0.8\n")
        .unwrap();
    let e = message(validate(
        "torque:\n  - at: 2017-05-01T00:00:00Z\n    scale: 0.9\n",
        &[1.0],
    ));
    assert!(
        e.starts_with("faults.yaml:2: torque[0].at: 2017-05-01T00:00:00Z is outside the wind data (2014-01-01T00:00:00Z to 2015-01-01T00:00:00Z)"),
        "{e}"
    );
    let e = message(validate(
        "sensors:\n  wind_speed:\n    stuck_from: 2013-12-31T23:00:00Z\n",
        &[1.0],
    ));
    assert!(
        e.starts_with("faults.yaml:3: sensors.wind_speed.stuck_from: "),
        "{e}"
    );
    let e = message(validate(
        "sensors:\n  generator_speed:\n    dropouts:\n      - at: 1000\n        duration_s: 5\n",
        &[1.0],
    ));
    assert!(
        e.starts_with(
            "faults.yaml:4: sensors.generator_speed.dropouts[0].at: 1970-01-01T00:16:40Z is outside"
        ),
        "{e}"
    );
}

#[test]
fn scale_without_equilibrium() {
    let e = message(validate("torque:\n  - scale: 5\n", &[1.0]));
    assert!(
        e.starts_with("faults.yaml:2: torque[0].scale: the scale 5 with gamma = 1"),
        "{e}"
    );
    assert!(e.contains("no stable regime-II equilibrium"), "{e}");
    // Fine alone, too much for the largest γ of the study.
    validate("torque:\n  - scale: 1.5\n", &[1.0]).unwrap();
    let e = message(validate("torque:\n  - scale: 1.5\n", &[0.9, 1.6]));
    assert!(
        e.contains("torque[0].scale: the scale 1.5 with gamma = 1.6"),
        "{e}"
    );
    // The thermal drift pushes a fine step over γ_max: the thermal entry is blamed.
    let e = message(validate(
        "torque:\n  - scale: 2.0\n  - temperature_coefficient_per_k: 0.01\n    ambient_c: 40\n",
        &[1.0],
    ));
    assert!(
        e.starts_with("faults.yaml:3: torque[1].temperature_coefficient_per_k: the scale 2.4"),
        "{e}"
    );
    // The rise counts: with rise_at_rated_k the hot generator is checked.
    let thermal = "torque:\n  - temperature_coefficient_per_k: 0.01\n    ambient_c: 20\n    rise_at_rated_k: RISE\n";
    validate(&thermal.replace("RISE", "100"), &[1.0]).unwrap();
    let e = message(validate(&thermal.replace("RISE", "150"), &[1.0]));
    assert!(
        e.contains("torque[0].temperature_coefficient_per_k: the scale 2.5"),
        "{e}"
    );
}

#[test]
fn malformed_yaml() {
    let e = parse("torque:\n  - scale: [0.9\n").unwrap_err();
    assert!(
        matches!(&e, ScenarioError::Syntax { path, .. } if path == "faults.yaml"),
        "{e}"
    );
    assert!(e.to_string().starts_with("faults.yaml:3:"), "{e}");
    let e = message(parse("seed: 1\nseed: 2\n"));
    assert!(
        e.starts_with("faults.yaml:2:1: invalid YAML: duplicate key `seed`"),
        "{e}"
    );
    let e = message(parse("- 1\n"));
    assert!(
        e.starts_with("faults.yaml:1: (top level): must be a map, got a list"),
        "{e}"
    );
}

fn sequences(s: &FaultScenario, n: usize) -> Vec<f64> {
    let mut f = s.instantiate(1e4, span().0);
    let mut out = Vec::new();
    for i in 0..n {
        let t = span().0 + i as f64;
        out.push(f.generator_speed.read(100.0, t));
        out.push(f.wind_speed.read(8.0, t));
        out.push(f.power_meter.read(1e6));
        let cmd = crate::TorqueCommand {
            regime: crate::Regime::II,
            torque_ref: -(i as f64),
            pitch: crate::model::signals::PitchMode::Optimal,
        };
        out.push(f.commands.deliver(cmd).torque_ref);
        let m = f.torque.machine_torque(0.9, -5e3, t);
        f.torque.advance(m, 1.0);
        out.push(m);
    }
    out
}

#[test]
fn determinism_and_independent_streams() {
    let s = parse(FULL).unwrap();
    let a = sequences(&s, 500);
    assert_eq!(a, sequences(&s, 500));
    // Another seed gives other numbers.
    let other = FaultScenario {
        seed: 2,
        ..s.clone()
    };
    assert_ne!(a, sequences(&other, 500));
    // A source's numbers do not depend on the other sources being noisy.
    let mut quiet = s.clone();
    quiet.sensors.wind_speed = SensorError::default();
    quiet.commands = CommandFaults::default();
    let b = sequences(&quiet, 500);
    let speed = |v: &[f64]| v.iter().step_by(5).copied().collect::<Vec<_>>();
    assert_eq!(speed(&a), speed(&b));
}

#[test]
fn no_torque_faults_is_gamma_times_ref() {
    let f = FaultScenario::default().instantiate(1e4, 0.0);
    assert!(!f.torque.is_active());
    assert_eq!(f.torque.machine_torque(0.8, -1234.5, 99.0), 0.8 * -1234.5);
}

proptest! {
    #[test]
    fn thermal_step_splitting_agrees(m in -2e4f64..0.0, dt in 1.0f64..3600.0, n in 1usize..200, tau in 60.0f64..1e4) {
        let e = [TorqueEntry::Thermal(ThermalDrift {
            coefficient_per_k: -0.001,
            reference_c: 20.0,
            ambient: Ambient::Constant(15.0),
            rise_at_rated_k: 60.0,
            time_constant_s: tau,
        })];
        let mut one = TorqueFaultModel::new(&e, 1e4, 0.0);
        let mut many = one.clone();
        one.advance(m, dt);
        for _ in 0..n {
            many.advance(m, dt / n as f64);
        }
        prop_assert!((one.rise() - many.rise()).abs() < 1e-9);
        prop_assert!(one.rise() <= 60.0 * (m / 1e4).powi(2) + 1e-12);
    }

    #[test]
    fn scale_stays_between_its_values(t in 0.0f64..1000.0, a in 0.5f64..1.5, b in 0.5f64..1.5, r in 0.0f64..500.0) {
        let e = [
            TorqueEntry::Scale(Step { at: Some(100.0), value: a, ramp_s: r }),
            TorqueEntry::Scale(Step { at: Some(300.0), value: b, ramp_s: r }),
        ];
        let m = TorqueFaultModel::new(&e, 1.0, 0.0);
        let (s, o) = m.factor(t);
        let lo = a.min(b).min(1.0) - 1e-12;
        let hi = a.max(b).max(1.0) + 1e-12;
        prop_assert!(s >= lo && s <= hi);
        prop_assert_eq!(o, 0.0);
    }
}
