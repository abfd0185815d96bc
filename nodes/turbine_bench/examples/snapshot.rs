//! Writes the `Debug` form of `run_extended_study` for fixed cases, to check that an
//! optimisation keeps the results bit-identical: `cargo run --release -p turbine_bench
//! --example snapshot -- OUT_DIR`, then `diff -r` against a saved directory.

use std::path::Path;

use turbine_core::faults::FaultScenario;
use turbine_core::monitor::MonitorParams;
use turbine_core::study::closed_loop::{Extensions, run_extended_study};
use turbine_core::wind::{ReadOptions, Series};
use turbine_core::{Method, Turbine, data};

const GAMMAS: [f64; 4] = [1.0, 0.9, 0.8, 0.7];

const FAULTS: &str = "\
seed: 1
torque:
  - at: 2014-01-05T00:00:00Z
    scale: 0.9
  - at: 2014-01-10T00:00:00Z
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
    dropouts: [{at: 2014-01-03T00:00:00Z, duration_s: 3600}]
  electrical_power: {gain: 1.0, noise_std_pct: 0.5, bias_w: 10}
commands:
  delay_steps: 2
  loss_probability: 0.01
";

fn main() {
    let out = std::env::args().nth(1).expect("usage: snapshot OUT_DIR");
    let only = std::env::args().nth(2);
    std::fs::create_dir_all(&out).unwrap();
    let turbine = Turbine::paper();
    let year = Series::parse(
        data::DEFAULT_WIND,
        data::DEFAULT_WIND_NAME,
        &ReadOptions::wind(),
    )
    .unwrap();
    let head = |n: usize| {
        let mut s = year.clone();
        s.samples.truncate(n);
        s
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let faults = FaultScenario::parse_in(FAULTS, "faults.yaml", Some(&root)).unwrap();
    let monitored = Extensions {
        monitor: Some(MonitorParams::default()),
        ..Extensions::default()
    };
    let turbulent = Extensions {
        turbulence_intensity: 0.1,
        turbulence_seed: 7,
        ..monitored.clone()
    };
    let faulted = Extensions {
        scenario: faults.clone(),
        compensate: true,
        ..monitored.clone()
    };
    let faulted_turbulent = Extensions {
        turbulence_intensity: 0.15,
        ..faulted.clone()
    };
    let plain = Extensions::default();
    let cases: Vec<(&str, Series, Method, &Extensions)> = vec![
        ("steady", year.clone(), Method::SteadyState, &monitored),
        ("steady-plain", year.clone(), Method::SteadyState, &plain),
        ("dynamic", year.clone(), Method::Dynamic, &monitored),
        ("dynamic-plain", head(5000), Method::Dynamic, &plain),
        ("turbulent", head(2000), Method::Dynamic, &turbulent),
        (
            "steady-faulted",
            year.clone(),
            Method::SteadyState,
            &faulted,
        ),
        ("dynamic-faulted", head(3000), Method::Dynamic, &faulted),
        (
            "turbulent-faulted",
            head(1500),
            Method::Dynamic,
            &faulted_turbulent,
        ),
        // Only when asked for by name (the benchmark's case, one shot).
        ("turbulent-year", year.clone(), Method::Dynamic, &turbulent),
    ];
    for (name, series, method, ext) in cases {
        if only.as_deref().is_some_and(|o| o != name)
            || (only.is_none() && name == "turbulent-year")
        {
            continue;
        }
        let t = std::time::Instant::now();
        let r = run_extended_study(&turbine, &series, &GAMMAS, method, ext).unwrap();
        eprintln!("{name}: {:.3} s", t.elapsed().as_secs_f64());
        std::fs::write(
            Path::new(&out).join(format!("{name}.txt")),
            format!("{r:#?}"),
        )
        .unwrap();
    }
}
