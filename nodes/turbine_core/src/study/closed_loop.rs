//! The study with what the paper leaves out — a fault scenario, the torque monitor, the
//! compensating controller, turbulence — run in-process through the node graph's own objects
//! ([`crate::study::graph`]) in the order the node set runs them in lockstep: one lane per
//! turbine (the private `study::lanes`), spread over the cores.

use crate::faults::FaultScenario;
use crate::model::turbine::Turbine;
use crate::study::books::MonitorResult;
use crate::study::lanes::{Lane, run_lanes};
use crate::study::report::{MonitorReport, Report, ScenarioInfo, compensation_result};
use crate::study::{GammaRun, Method, Study, StudyError};
use crate::wind::Series;

pub use crate::study::lanes::{ExtendedRun, Extensions, energy_summary, sample_record, wind_input};

/// How the report names the wind at the rotor.
pub fn wind_model_name(turbulence_intensity: f64) -> &'static str {
    if turbulence_intensity > 0.0 {
        "Kaimal turbulence (IEC 61400-1) at the control period"
    } else {
        "10-min means held (the paper's)"
    }
}

/// Runs one turbine with deviation factor `gamma` through the series: plant, controller and
/// (optionally) monitor exchanging exactly the messages of the node set, in lockstep order.
pub fn run_extended(
    turbine: &Turbine,
    series: &Series,
    gamma: f64,
    method: Method,
    ext: &Extensions,
) -> Result<ExtendedRun, StudyError> {
    let mut lanes = [Lane::new(turbine, gamma, method, ext, series.len())?];
    run_lanes(turbine, series, method, ext, &mut lanes)?;
    let [lane] = lanes;
    lane.finish(turbine, series.len() as u64)
}

/// A study with extensions: per γ the run under the scenario (with the monitor's findings),
/// the ideal γ = 1 reference, and with compensation the compensated runs.
#[derive(Clone, Debug, PartialEq)]
pub struct ExtendedStudy {
    /// Runs under the scenario, uncompensated; the reference is ideal control (γ = 1, no
    /// faults).
    pub study: Study,
    /// The monitor's findings per run.
    pub monitors: Vec<Option<MonitorResult>>,
    /// The compensated runs, one per γ, when compensation was asked for.
    pub compensated: Option<Vec<ExtendedRun>>,
}

/// Runs every γ with the extensions (in parallel threads, one per run up to the machine's
/// cores), the compensated runs when asked for, and the ideal reference.
pub fn run_extended_study(
    turbine: &Turbine,
    series: &Series,
    gammas: &[f64],
    method: Method,
    ext: &Extensions,
) -> Result<ExtendedStudy, StudyError> {
    if gammas.is_empty() {
        return Err(StudyError::NoGamma);
    }
    for &g in gammas {
        turbine.operating_point(g)?;
    }
    let uncompensated = Extensions {
        compensate: false,
        ..ext.clone()
    };
    let mut jobs: Vec<(f64, &Extensions)> = gammas.iter().map(|&g| (g, &uncompensated)).collect();
    if ext.compensate {
        jobs.extend(gammas.iter().map(|&g| (g, ext)));
    }
    let mut lanes = jobs
        .iter()
        .map(|&(g, e)| Lane::new(turbine, g, method, e, series.len()))
        .collect::<Result<Vec<_>, _>>()?;
    run_lanes(turbine, series, method, ext, &mut lanes)?;
    let mut results = lanes
        .into_iter()
        .map(|lane| lane.finish(turbine, series.len() as u64))
        .collect::<Result<Vec<_>, _>>()?;
    let compensated = ext.compensate.then(|| results.split_off(gammas.len()));
    // Ideal control: the γ = 1 turbine, no faults, in the same wind.
    let reference = match results.iter().find(|r| r.run.operating_point.gamma == 1.0) {
        Some(r) if ext.scenario.is_static() => r.run.clone(),
        _ => ideal_reference(turbine, series, method, ext)?,
    };
    let (runs, monitors) = results.into_iter().map(|r| (r.run, r.monitor)).unzip();
    Ok(ExtendedStudy {
        study: Study {
            method,
            runs,
            reference,
        },
        monitors,
        compensated,
    })
}

impl ExtendedStudy {
    /// The JSON report: the paper's, with each result's monitor and compensation sections.
    pub fn report(&self, turbine: &Turbine, series: &Series, scenario: ScenarioInfo) -> Report {
        let mut report = Report::new(turbine, series, &self.study);
        attach(
            &mut report,
            turbine,
            &self.study,
            &self.monitors,
            self.compensated.as_deref().map(|c| {
                c.iter()
                    .map(|r| (r.run.clone(), r.monitor.clone()))
                    .collect::<Vec<_>>()
            }),
        );
        report.scenario = Some(scenario);
        report
    }
}

/// Adds the monitor and compensation sections to a report's results (in the order of
/// `study.runs`): the in-process study and the energy accountant share it.
pub fn attach(
    report: &mut Report,
    turbine: &Turbine,
    study: &Study,
    monitors: &[Option<MonitorResult>],
    compensated: Option<Vec<(GammaRun, Option<MonitorResult>)>>,
) {
    for (i, r) in report.results.iter_mut().enumerate() {
        r.monitor = monitors
            .get(i)
            .and_then(|m| m.as_ref())
            .map(MonitorReport::of);
        if let Some((run, monitor)) = compensated.as_ref().and_then(|c| c.get(i)) {
            r.compensation = Some(compensation_result(
                turbine,
                r,
                run,
                &study.reference,
                monitor.as_ref(),
            ));
        }
    }
}

/// Ideal control, the losses' reference: γ = 1, no faults, no compensation, in the same wind
/// (the same turbulence) by the same method.
pub fn ideal_reference(
    turbine: &Turbine,
    series: &Series,
    method: Method,
    ext: &Extensions,
) -> Result<GammaRun, StudyError> {
    if ext.turbulence_intensity == 0.0 {
        return crate::study::run_gamma(turbine, series, 1.0, method);
    }
    let ideal = Extensions {
        scenario: FaultScenario::default(),
        monitor: None,
        compensate: false,
        turbulence_intensity: ext.turbulence_intensity,
        turbulence_seed: ext.turbulence_seed,
    };
    Ok(run_extended(turbine, series, 1.0, method, &ideal)?.run)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::monitor::MonitorParams;
    use crate::study::books::{MonitorBooks, TurbineBooks};
    use crate::study::graph::{ControllerCore, GraphError, MonitorCore, PlantCore, PlantStep};
    use crate::wind::ReadOptions;

    /// Every kind of fault the steady-state method models (ambient temperature constant, so
    /// that no data file is needed).
    const FAULTS: &str = "\
seed: 3
torque:
  - at: 2014-01-02T00:00:00Z
    scale: 0.9
  - at: 2014-01-03T00:00:00Z
    offset_nm: -15000
    ramp_s: 1200
  - temperature_coefficient_per_k: -0.001
    reference_c: 20
    ambient_c: 12
    rise_at_rated_k: 60
    time_constant_s: 3600
sensors:
  generator_speed: {gain: 1.01, bias: 0.05, noise_std: 0.1, dropouts: [{at: 2014-01-04T00:00:00Z, duration_s: 7200}]}
  wind_speed: {gain: 0.98, noise_std: 0.2, stuck_from: 2014-01-05T00:00:00Z}
  electrical_power: {gain: 1.0, noise_std_pct: 1.0}
commands:
  delay_steps: 2
  loss_probability: 0.05
";

    fn days(n: usize) -> Series {
        let mut s = Series::parse(
            crate::data::DEFAULT_WIND,
            crate::data::DEFAULT_WIND_NAME,
            &ReadOptions::wind(),
        )
        .unwrap();
        s.samples.truncate(n * 144);
        // Gaps, as the replay gives them.
        for i in [100, 101, 102, 700] {
            if let Some(sample) = s.samples.get_mut(i) {
                sample.value = None;
            }
        }
        s
    }

    /// The node protocol in lockstep, as the plant, controller and monitor nodes and the
    /// accountant run it: the plant's states, each taken by the monitor and answered by the
    /// controller, the commands back to the plant (the in-process lanes' path before they took
    /// whole samples in one call).
    fn by_messages(
        turbine: &Turbine,
        series: &Series,
        gamma: f64,
        method: Method,
        ext: &Extensions,
    ) -> ExtendedRun {
        let mut plant = PlantCore::new(turbine, gamma, method, &ext.scenario).unwrap();
        let controller = ControllerCore::new(turbine, ext.compensate);
        let params = ext.monitor.clone().unwrap();
        let mut monitor = MonitorCore::new(turbine, method, &params, ext.compensate).unwrap();
        let mut books = TurbineBooks::new("messages", method);
        let mut monitor_books = MonitorBooks::default();
        let mut sample_gamma_hat = 1.0;
        for i in 0..series.len() {
            let w = wind_input(series, i, ext);
            let mut step = plant.start(&w).unwrap();
            let energy = loop {
                match step {
                    PlantStep::Energy(settled, e) => {
                        if let Some(s) = settled {
                            monitor.state(&s).unwrap();
                        }
                        break e;
                    }
                    PlantStep::State(s) => {
                        assert!(monitor.ready(&s), "sample {i}: {s:?}");
                        let estimate = monitor.state(&s).unwrap();
                        // Steady-state: the estimate after the previous sample.
                        let gamma_hat = match method {
                            Method::Dynamic => estimate.gamma_hat,
                            Method::SteadyState => sample_gamma_hat,
                        };
                        let (cmd, scale) = controller.answer(&s, gamma_hat);
                        monitor.command(s.key, cmd.torque_ref);
                        step = plant.command(s.key, &cmd, scale).unwrap();
                    }
                    PlantStep::Held => panic!("sample {i}: held"),
                }
            };
            books.record(&sample_record(&energy, gamma)).unwrap();
            let summary = monitor.sample_done(energy.sequence);
            sample_gamma_hat = summary.estimate.gamma_hat;
            monitor_books.record(&energy_summary(&energy), &summary);
        }
        ExtendedRun {
            run: books.run(turbine, series.len() as u64).unwrap(),
            monitor: Some(monitor_books.into_result()),
        }
    }

    /// Runs every case both ways and compares them with `==`.
    fn lanes_equal_messages(method: Method, series: &Series, turbulence_intensity: f64) {
        let turbine = Turbine::paper();
        assert!(series.samples.iter().any(|s| s.value.is_none()));
        let faults = FaultScenario::parse(FAULTS, "faults.yaml").unwrap();
        for (scenario, compensate) in [
            (FaultScenario::default(), false),
            (faults.clone(), false),
            (faults, true),
        ] {
            let ext = Extensions {
                scenario,
                monitor: Some(MonitorParams::default()),
                compensate,
                turbulence_intensity,
                turbulence_seed: 5,
            };
            for gamma in [1.0, 0.8] {
                let lane = run_extended(&turbine, series, gamma, method, &ext).unwrap();
                let messages = by_messages(&turbine, series, gamma, method, &ext);
                assert_eq!(lane, messages, "γ {gamma}, compensate {compensate}");
                let m = lane.monitor.unwrap();
                assert!(!m.series.is_empty() && m.gamma_hat != 1.0);
            }
        }
    }

    #[test]
    fn the_steady_state_lane_equals_the_node_protocol_to_the_last_bit() {
        lanes_equal_messages(Method::SteadyState, &days(14), 0.0);
    }

    #[test]
    fn the_dynamic_lane_equals_the_node_protocol_to_the_last_bit() {
        lanes_equal_messages(Method::Dynamic, &days(6), 0.0);
    }

    #[test]
    fn the_turbulent_lane_equals_the_node_protocol_to_the_last_bit() {
        lanes_equal_messages(Method::Dynamic, &days(6), 0.12);
    }

    #[test]
    fn a_rotor_braked_to_a_standstill_in_wind_is_seen_stopped() {
        use crate::model::regime::Regime;
        use crate::model::signals::{PitchMode, TorqueCommand};
        let turbine = Turbine::paper();
        let none = FaultScenario::default();
        let series = days(1);
        let cut_in = turbine.params().cut_in_wind_speed;
        let i = (0..series.len())
            .find(|&i| series.samples[i].value.is_some_and(|v| v > cut_in + 1.0))
            .expect("a producing sample");
        let w = wind_input(&series, i, &Extensions::default());
        let command = |torque_ref| TorqueCommand {
            regime: Regime::II,
            torque_ref,
            pitch: PitchMode::Optimal,
        };
        let mut plant = PlantCore::new(&turbine, 1.0, Method::Dynamic, &none)
            .unwrap()
            .without_fast_forward();
        plant.start(&w).unwrap();
        assert_eq!(plant.stopped_in_wind(), None, "nothing integrated yet");
        // Without torque the rotor turns on.
        for _ in 0..5 {
            plant.tick(&command(0.0)).unwrap();
            assert_eq!(plant.stopped_in_wind(), None);
        }
        // Rated torque held against it (a stale command for a faster rotor) brakes it to 0.
        let brake = command(-turbine.rated_generator_torque());
        let mut periods = 0;
        while plant.stopped_in_wind().is_none() {
            plant.tick(&brake).unwrap();
            periods += 1;
            assert!(periods < 100, "the rotor never stopped");
        }
        assert_eq!(plant.stopped_in_wind(), Some(w.true_speed));
        // And the surface's torque at λ → 0 does not start it again.
        for _ in 0..50 {
            plant.tick(&command(0.0)).unwrap();
        }
        assert_eq!(plant.stopped_in_wind(), Some(w.true_speed));
        // Calm wind: a rotor at rest is no finding.
        let mut calm = w;
        calm.true_speed = 0.5 * cut_in;
        let mut plant = PlantCore::new(&turbine, 1.0, Method::Dynamic, &none)
            .unwrap()
            .without_fast_forward();
        plant.start(&calm).unwrap();
        for _ in 0..50 {
            plant.tick(&brake).unwrap();
        }
        assert_eq!(plant.stopped_in_wind(), None);
    }

    #[test]
    fn a_plant_refuses_the_other_methods_whole_sample() {
        let turbine = Turbine::paper();
        let none = FaultScenario::default();
        let w = wind_input(&days(1), 0, &Extensions::default());
        let mut plant = PlantCore::new(&turbine, 0.9, Method::Dynamic, &none).unwrap();
        let e = plant
            .steady_sample(&w, |_| unreachable!("no command is asked for"))
            .unwrap_err();
        assert_eq!(e, GraphError::NotSteadyState("a whole sample in one call"));
        let mut plant = PlantCore::new(&turbine, 0.9, Method::SteadyState, &none).unwrap();
        let e = plant
            .dynamic_sample(&w, None, |_| unreachable!("no command is asked for"))
            .unwrap_err();
        assert_eq!(e, GraphError::NotDynamic("a whole sample in one call"));
    }
}
