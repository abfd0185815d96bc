//! Renders every figure of the steady-state study on the bundled year (γ = 1.0, 0.9, 0.8, 0.7):
//! `cargo run -p turbine_plots --example preview -- [OUT_DIR] [DAYS] [WIDTHxHEIGHT]` (default
//! `plots-preview`, the whole year, 1200x800; DAYS limits Fig. 6a to the first days of the run,
//! 0 for all). Fig. 8 comes from the same year with the torque monitor, a torque step to 0.9 on
//! 1 July and the compensating controller.

use std::path::PathBuf;

use turbine_core::faults::FaultScenario;
use turbine_core::study::closed_loop::{Extensions, run_extended_study, wind_model_name};
use turbine_core::study::report::{Report, ScenarioInfo};
use turbine_core::wind::{ReadOptions, Series};
use turbine_core::{Method, Turbine, run_study};
use turbine_plots::{DEFAULT_SIZE, FIG8, Format, MonitorRuns, RunSeries, render_all, render_fig8};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out = PathBuf::from(args.next().unwrap_or_else(|| "plots-preview".into()));
    let days: f64 = args.next().map(|d| d.parse()).transpose()?.unwrap_or(0.0);
    let size = match args.next() {
        Some(s) => {
            let (w, h) = s.split_once('x').ok_or("size: WIDTHxHEIGHT")?;
            (w.parse()?, h.parse()?)
        }
        None => DEFAULT_SIZE,
    };
    let turbine = Turbine::paper();
    let wind = Series::parse(
        turbine_core::data::DEFAULT_WIND,
        turbine_core::data::DEFAULT_WIND_NAME,
        &ReadOptions::wind(),
    )?;
    let gammas = [1.0, 0.9, 0.8, 0.7];
    let study = run_study(&turbine, &wind, &gammas, Method::SteadyState)?;
    let report = Report::new(&turbine, &wind, &study);
    let mut series = RunSeries::steady_state(&turbine, &wind, &gammas)?;
    if days > 0.0 {
        series = series.slice(0, (days * 86_400.0 / series.step_s).round() as usize);
    }
    for f in render_all(&report, &turbine, Some(&series), &out, size)? {
        println!("{}", f.display());
    }
    let step = "torque:\n  - at: 2014-07-01T00:00:00Z\n    scale: 0.9\n";
    let ext = Extensions {
        scenario: FaultScenario::parse(step, "step.yaml")?,
        monitor: Some(Default::default()),
        compensate: true,
        ..Default::default()
    };
    let extended = run_extended_study(&turbine, &wind, &gammas, Method::SteadyState, &ext)?;
    let info = ScenarioInfo {
        faults: Some("step.yaml".into()),
        seed: ext.scenario.seed,
        compensate: true,
        wind_model: wind_model_name(0.0).to_string(),
        turbulence_intensity: 0.0,
        turbulence_seed: 1,
    };
    let monitored = extended.report(&turbine, &wind, info);
    for format in Format::ALL {
        let path = out.join(format!("{FIG8}.{}", format.extension()));
        let runs = MonitorRuns::of(&extended);
        let traces = render_fig8(&monitored, &runs, &path, format, size)?;
        let alarms: usize = traces.iter().map(|t| t.alarms.len()).sum();
        println!("{} ({alarms} alarms)", path.display());
    }
    Ok(())
}
