//! The study with what the paper leaves out — a fault scenario, the torque monitor, the
//! compensating controller, turbulence — run in-process through the node graph's own objects
//! ([`crate::study::graph`]) in the order the node set runs them in lockstep.

use crate::faults::FaultScenario;
use crate::model::turbine::Turbine;
use crate::monitor::MonitorParams;
use crate::study::books::{MonitorBooks, MonitorResult, SampleRecord, TurbineBooks};
use crate::study::graph::{
    ControllerCore, EnergyOut, GraphError, MonitorCore, PlantCore, PlantStep, WindInput,
};
use crate::study::report::{MonitorReport, Report, ScenarioInfo, compensation_result};
use crate::study::{GammaRun, Method, Study, StudyError};
use crate::wind::Series;

/// What a study adds to the paper's.
#[derive(Clone, Debug, Default)]
pub struct Extensions {
    /// Causes of non-ideal torque (default: none, the power meter's 1 % noise).
    pub scenario: FaultScenario,
    /// The torque monitor, when it runs.
    pub monitor: Option<MonitorParams>,
    /// Whether the controller compensates with the monitor's γ̂.
    pub compensate: bool,
    /// Turbulence intensity of the wind at the control period (dynamic method; 0: none).
    pub turbulence_intensity: f64,
    /// Seed of the turbulence.
    pub turbulence_seed: u64,
}

impl Extensions {
    /// Nothing beyond the paper: the fast loops of [`crate::study`] give the same energies.
    pub fn is_paper(&self) -> bool {
        self.scenario.is_static()
            && self.monitor.is_none()
            && !self.compensate
            && self.turbulence_intensity == 0.0
    }
}

/// How the report names the wind at the rotor.
pub fn wind_model_name(turbulence_intensity: f64) -> &'static str {
    if turbulence_intensity > 0.0 {
        "Kaimal turbulence (IEC 61400-1) at the control period"
    } else {
        "10-min means held (the paper's)"
    }
}

/// One turbine's run with the extensions.
#[derive(Clone, Debug, PartialEq)]
pub struct ExtendedRun {
    /// The energies, as the paper's runs give them.
    pub run: GammaRun,
    /// The monitor's findings, when it ran.
    pub monitor: Option<MonitorResult>,
}

/// The wind sample `i` of a series as the replay publishes it.
pub fn wind_input(series: &Series, i: usize, ext: &Extensions) -> WindInput {
    let s = &series.samples[i];
    WindInput {
        sequence: i as u64,
        time: s.time_ms as f64 / 1000.0,
        duration: series.step_s,
        valid: s.value.is_some(),
        true_speed: s.value.unwrap_or(0.0),
        turbulence_intensity: ext.turbulence_intensity,
        turbulence_seed: ext.turbulence_seed,
    }
}

/// The record the accountant books of a sample's energy.
pub fn sample_record(e: &EnergyOut, gamma: f64) -> SampleRecord {
    SampleRecord {
        sequence: e.sequence,
        valid: e.valid,
        regime: e.regime,
        energy_j: e.energy_j,
        gamma,
        control_steps: e.control_steps,
        fast_forwarded_s: e.fast_forwarded_s,
        settled: e.settled,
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
    let graph = |e: GraphError| StudyError::Graph(e.to_string());
    let mut plant = PlantCore::new(turbine, gamma, method, &ext.scenario)?;
    let controller = ControllerCore::new(turbine, ext.compensate);
    let mut monitor = match &ext.monitor {
        Some(p) => Some(
            MonitorCore::new(turbine, method, p, ext.compensate)
                .map_err(|e| StudyError::Graph(e.to_string()))?,
        ),
        None if ext.compensate => {
            return Err(StudyError::Graph(
                "compensation needs the torque monitor's estimate".into(),
            ));
        }
        None => None,
    };
    let mut books = TurbineBooks::new("in-process", method);
    let mut monitor_books = MonitorBooks::default();
    // Steady-state: the compensation uses the estimate after the previous sample.
    let mut sample_gamma_hat = 1.0;
    for i in 0..series.len() {
        let w = wind_input(series, i, ext);
        let mut step = plant.start(&w).map_err(graph)?;
        let energy = loop {
            match step {
                PlantStep::Energy(settled, e) => {
                    if let (Some(s), Some(m)) = (settled, monitor.as_mut()) {
                        m.state(&s).map_err(graph)?;
                    }
                    break e;
                }
                PlantStep::State(s) => {
                    let gamma_hat = match (method, monitor.as_mut()) {
                        (Method::Dynamic, Some(m)) => m.state(&s).map_err(graph)?.gamma_hat,
                        _ => sample_gamma_hat,
                    };
                    let (cmd, scale) = controller.answer(&s, gamma_hat);
                    if let Some(m) = monitor.as_mut() {
                        m.command(s.key, cmd.torque_ref);
                    }
                    step = plant.command(s.key, &cmd, scale).map_err(graph)?;
                }
            }
        };
        books
            .record(&sample_record(&energy, gamma))
            .map_err(|e| StudyError::Graph(e.to_string()))?;
        if let Some(m) = monitor.as_mut() {
            let summary = m.sample_done(energy.sequence);
            sample_gamma_hat = summary.estimate.gamma_hat;
            monitor_books.record(&energy_summary(&energy), &summary);
        }
    }
    let run = books
        .run(turbine, series.len() as u64)
        .map_err(|e| StudyError::Graph(e.to_string()))?;
    Ok(ExtendedRun {
        run,
        monitor: monitor.map(|_| monitor_books.result()),
    })
}

/// What the monitor's books need of a sample's energy message.
pub fn energy_summary(e: &EnergyOut) -> crate::study::books::SampleTruth {
    crate::study::books::SampleTruth {
        sequence: e.sequence,
        end_time: e.end_time,
        valid: e.valid,
        torque_factor: e.torque_factor,
    }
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
    let results: Vec<Result<ExtendedRun, StudyError>> =
        parallel(&jobs, |&(g, e)| run_extended(turbine, series, g, method, e));
    let mut results = results.into_iter().collect::<Result<Vec<_>, _>>()?;
    let compensated = ext.compensate.then(|| results.split_off(gammas.len()));
    // Ideal control: the paper's γ = 1 turbine, no faults.
    let reference = match results.iter().find(|r| r.run.operating_point.gamma == 1.0) {
        Some(r) if ext.scenario.is_static() => r.run.clone(),
        _ => crate::study::run_gamma(turbine, series, 1.0, method)?,
    };
    Ok(ExtendedStudy {
        study: Study {
            method,
            runs: results.iter().map(|r| r.run.clone()).collect(),
            reference,
        },
        monitors: results.iter().map(|r| r.monitor.clone()).collect(),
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

/// Runs `f` over `jobs` in scoped threads, at most as many at a time as the machine has cores.
fn parallel<J: Sync, R: Send>(jobs: &[J], f: impl Fn(&J) -> R + Sync) -> Vec<R> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut out = Vec::with_capacity(jobs.len());
    for chunk in jobs.chunks(cores.max(1)) {
        if chunk.len() == 1 {
            out.push(f(&chunk[0]));
            continue;
        }
        std::thread::scope(|scope| {
            let handles: Vec<_> = chunk.iter().map(|j| scope.spawn(|| f(j))).collect();
            for h in handles {
                out.push(h.join().expect("a study thread panicked"));
            }
        });
    }
    out
}
