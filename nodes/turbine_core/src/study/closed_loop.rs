//! The study with what the paper leaves out — a fault scenario, the torque monitor, the
//! compensating controller, turbulence — run in-process through the node graph's own objects
//! ([`crate::study::graph`]) in the order the node set runs them in lockstep.

use std::ops::Range;

use crate::faults::FaultScenario;
use crate::model::signals::Measurement;
use crate::model::turbine::Turbine;
use crate::monitor::MonitorParams;
use crate::study::books::{MonitorBooks, MonitorResult, SampleRecord, TurbineBooks};
use crate::study::graph::{
    ControllerCore, EnergyOut, GraphError, MonitorCore, PeriodReading, PlantCore, SettledSample,
    WindInput,
};
use crate::study::report::{MonitorReport, Report, ScenarioInfo, compensation_result};
use crate::study::{GammaRun, Method, Study, StudyError};
use crate::wind::Series;
use crate::wind::turbulence::KaimalTurbulence;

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
    let mut lanes = [Lane::new(turbine, gamma, method, ext, series.len())?];
    run_lanes(turbine, series, method, ext, &mut lanes)?;
    let [lane] = lanes;
    lane.finish(turbine, series.len() as u64)
}

/// One turbine of a study: its plant, controller, monitor and books, fed one wind sample at a
/// time in the node set's lockstep order.
// Aligned so that no two lanes share a cache line: neighbours run on different threads, and
// a lane's hot fields next to another's (its pending block's length, its books) cost the
// steady-state study nearly half its time in false sharing (criterion: 9.2 → 4.9 ms).
#[repr(align(128))]
struct Lane {
    gamma: f64,
    method: Method,
    plant: PlantCore,
    controller: ControllerCore,
    monitor: Option<MonitorCore>,
    books: TurbineBooks,
    monitor_books: MonitorBooks,
    /// Steady-state: the compensation uses the estimate after the previous sample.
    sample_gamma_hat: f64,
    /// The first error (the lane stops there).
    failed: Option<StudyError>,
    /// Steady-state without compensation: the plant's side of the block of samples under way,
    /// waiting for the monitor's and the books' side (see [`Lane::steady_plant_pass`]).
    pending: Vec<(Option<SettledSample>, EnergyOut)>,
    /// Dynamic: the torque reference sent for the control period under way (what the monitor
    /// pairs the state that ends it with; carried from one sample to the next).
    last_sent: f64,
}

fn graph_error(e: GraphError) -> StudyError {
    StudyError::Graph(e.to_string())
}

impl Lane {
    /// A lane for a series of `samples` wind samples.
    fn new(
        turbine: &Turbine,
        gamma: f64,
        method: Method,
        ext: &Extensions,
        samples: usize,
    ) -> Result<Self, StudyError> {
        let plant = PlantCore::new(turbine, gamma, method, &ext.scenario)?;
        let controller = ControllerCore::new(turbine, ext.compensate);
        let monitor = match &ext.monitor {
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
        Ok(Lane {
            gamma,
            method,
            plant,
            controller,
            monitor,
            books: TurbineBooks::new("in-process", method),
            monitor_books: MonitorBooks::with_capacity(samples),
            sample_gamma_hat: 1.0,
            failed: None,
            pending: Vec::new(),
            last_sent: 0.0,
        })
    }

    /// One wind sample, start to energy; `winds`: the rotor's winds of its control periods
    /// when already synthesised (turbulence).
    fn sample(&mut self, w: &WindInput, winds: Option<&[f64]>) -> Result<(), StudyError> {
        let energy = match self.method {
            Method::SteadyState => self.steady_sample(w)?,
            Method::Dynamic => self.dynamic_sample(w, winds)?,
        };
        self.book(&energy)
    }

    /// Books a sample's energy, and the monitor's estimate after it.
    #[inline]
    fn book(&mut self, energy: &EnergyOut) -> Result<(), StudyError> {
        self.books
            .record(&sample_record(energy, self.gamma))
            .map_err(|e| StudyError::Graph(e.to_string()))?;
        if let Some(m) = self.monitor.as_mut() {
            let (estimate, updates, alarms) = m.close_sample();
            self.sample_gamma_hat = estimate.gamma_hat;
            self.monitor_books
                .book(&energy_summary(energy), &estimate, updates, alarms);
        }
        Ok(())
    }

    /// Steady-state, samples `range`, the plant's side: without compensation the controller
    /// needs no estimate, so the plant runs through the block on its own and the monitor
    /// follows ([`Lane::steady_book`]) — the monitor's update is a chain from one sample to the
    /// next, and a thread's lanes then interleave their chains. With compensation, each
    /// sample start to end.
    fn steady_plant_pass(&mut self, series: &Series, ext: &Extensions, range: Range<usize>) {
        self.pending.clear();
        if self.failed.is_some() {
            return;
        }
        if self.controller.compensates() {
            for i in range {
                self.sample_or_stop(&wind_input(series, i, ext), None);
            }
            return;
        }
        let controller = &self.controller;
        for i in range {
            let w = wind_input(series, i, ext);
            match self
                .plant
                .steady_sample(&w, |m| controller.answer_measurement(m, 1.0))
            {
                Ok(done) => self.pending.push(done),
                Err(e) => {
                    self.failed = Some(graph_error(e));
                    break;
                }
            }
        }
    }

    /// Steady-state: the monitor's and the books' side of the block's `j`-th sample.
    #[inline]
    fn steady_book(&mut self, j: usize) {
        let Some(&(settled, energy)) = self.pending.get(j) else {
            return;
        };
        if let (Some(s), Some(m)) = (settled, self.monitor.as_mut()) {
            m.settled(&s);
        }
        if let Err(e) = self.book(&energy) {
            // Earlier than any error of the plant's pass: that one came after the block's
            // last pending sample.
            self.failed = Some(e);
            self.pending.truncate(j);
        }
    }

    /// Steady-state: the plant's state, the controller's answer (with the estimate after the
    /// previous sample) and the settled state the monitor takes, in one call of the plant.
    fn steady_sample(&mut self, w: &WindInput) -> Result<EnergyOut, StudyError> {
        let controller = &self.controller;
        let gamma_hat = self.sample_gamma_hat;
        let (settled, energy) = self
            .plant
            .steady_sample(w, |m| controller.answer_measurement(m, gamma_hat))
            .map_err(graph_error)?;
        if let (Some(s), Some(m)) = (settled, self.monitor.as_mut()) {
            m.settled(&s);
        }
        Ok(energy)
    }

    /// Dynamic: the plant's states and the controller's commands until the sample's time is
    /// up, the monitor taking each state (paired with the command sent for the period it ends)
    /// in the order published — before the controller answers it when the controller needs
    /// its estimate (compensation), else one period later.
    fn dynamic_sample(
        &mut self,
        w: &WindInput,
        winds: Option<&[f64]>,
    ) -> Result<EnergyOut, StudyError> {
        let compensates = self.controller.compensates();
        let sample_gamma_hat = self.sample_gamma_hat;
        let (plant, controller, monitor, last_sent) = (
            &mut self.plant,
            &self.controller,
            &mut self.monitor,
            &mut self.last_sent,
        );
        let mut deferred: Option<(PeriodReading, f64)> = None;
        let energy = plant
            .dynamic_sample(w, winds, |r| {
                let measured = Measurement {
                    wind_speed: r.measured_wind_speed,
                    generator_speed: r.generator_speed,
                };
                let cmd = match monitor.as_mut() {
                    // The compensation needs the estimate after this state at once.
                    Some(m) if compensates => {
                        if r.commanded {
                            m.period_ended(r, *last_sent);
                        }
                        controller
                            .answer_measurement(&measured, m.estimate().gamma_hat)
                            .0
                    }
                    // Otherwise the monitor takes each state one period late: its update (a
                    // chain of divisions from the state) then finds its inputs ready and runs
                    // beside the next integration instead of holding up the controller's
                    // answer (dynamic × 4 γ: +14 % → +9 % for the monitor; BENCHMARKS.md).
                    Some(m) => {
                        if let Some((prev, t)) = deferred.take() {
                            m.period_ended(&prev, t);
                        }
                        let cmd = controller.answer_measurement(&measured, sample_gamma_hat).0;
                        if r.commanded {
                            deferred = Some((*r, *last_sent));
                        }
                        cmd
                    }
                    None => controller.answer_measurement(&measured, sample_gamma_hat).0,
                };
                *last_sent = cmd.torque_ref;
                cmd
            })
            .map_err(graph_error)?;
        if let (Some(m), Some((prev, t))) = (monitor.as_mut(), deferred) {
            m.period_ended(&prev, t);
        }
        Ok(energy)
    }

    /// As [`Lane::sample`], keeping the first error and doing nothing after it.
    fn sample_or_stop(&mut self, w: &WindInput, winds: Option<&[f64]>) {
        if self.failed.is_none()
            && let Err(e) = self.sample(w, winds)
        {
            self.failed = Some(e);
        }
    }

    fn finish(self, turbine: &Turbine, total: u64) -> Result<ExtendedRun, StudyError> {
        if let Some(e) = self.failed {
            return Err(e);
        }
        let run = self
            .books
            .run(turbine, total)
            .map_err(|e| StudyError::Graph(e.to_string()))?;
        Ok(ExtendedRun {
            run,
            monitor: self.monitor.map(|_| self.monitor_books.into_result()),
        })
    }
}

/// Wind samples per block of the steady-state driver: a lane's pending block (≈ 15 kB) stays in
/// the core's cache until the monitor's pass.
const STEADY_BLOCK: usize = 128;

/// Wind samples per block of the turbulent driver: the winds of a block are synthesised (by all
/// cores) before the lanes run through it.
const TURBULENCE_BLOCK: usize = 512;

/// Runs the lanes through the series side by side: without turbulence each lane on its own
/// (spread over the cores); with it block by block, each sample's turbulent wind synthesised
/// once for all lanes (it depends only on the sample and the settings, not on the plant).
fn run_lanes(
    turbine: &Turbine,
    series: &Series,
    method: Method,
    ext: &Extensions,
    lanes: &mut [Lane],
) -> Result<(), StudyError> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = cores.clamp(1, lanes.len().max(1));
    let per_thread = lanes.len().div_ceil(threads).max(1);
    let turbulent = method == Method::Dynamic
        && ext.turbulence_intensity > 0.0
        && series.samples.iter().any(|s| s.value.is_some());
    if !turbulent && method == Method::Dynamic {
        parallel_mut(lanes, |lane| {
            for i in 0..series.len() {
                lane.sample_or_stop(&wind_input(series, i, ext), None);
            }
        });
        return Ok(());
    }
    if !turbulent {
        // Steady-state: block by block, the plant's side of each lane, then the monitor's side
        // of the thread's lanes sample by sample (their chains interleaved).
        std::thread::scope(|scope| {
            let mut chunks = lanes.chunks_mut(per_thread).peekable();
            while let Some(chunk) = chunks.next() {
                let mut job = move || {
                    for first in (0..series.len()).step_by(STEADY_BLOCK) {
                        let range = first..(first + STEADY_BLOCK).min(series.len());
                        for lane in chunk.iter_mut() {
                            lane.steady_plant_pass(series, ext, range.clone());
                        }
                        for j in 0..range.len() {
                            for lane in chunk.iter_mut() {
                                lane.steady_book(j);
                            }
                        }
                    }
                };
                if chunks.peek().is_none() {
                    job();
                } else {
                    scope.spawn(job);
                }
            }
        });
        return Ok(());
    }
    let settings = crate::study::LoopSettings::of(turbine);
    let make = || {
        KaimalTurbulence::new(
            ext.turbulence_intensity,
            ext.turbulence_seed,
            settings.control_period,
            series.step_s,
            KaimalTurbulence::IEC_LENGTH_SCALE_M,
        )
        .map_err(|e| graph_error(GraphError::Turbulence(e)))
    };
    let mut synths = (0..threads)
        .map(|_| make())
        .collect::<Result<Vec<_>, _>>()?;
    let points = synths[0].points();
    let mut winds = vec![0.0; TURBULENCE_BLOCK.min(series.len()) * points];
    for first in (0..series.len()).step_by(TURBULENCE_BLOCK) {
        let n = TURBULENCE_BLOCK.min(series.len() - first);
        let block = &mut winds[..n * points];
        // The winds of the block's valid samples, split over the cores.
        let per_synth = n.div_ceil(synths.len());
        let last = synths.len();
        std::thread::scope(|scope| {
            for (k, (part, synth)) in block
                .chunks_mut(per_synth * points)
                .zip(synths.iter_mut())
                .enumerate()
            {
                let mut job = move || {
                    for (j, out) in part.chunks_exact_mut(points).enumerate() {
                        let i = first + k * per_synth + j;
                        if let Some(v) = series.samples[i].value {
                            out.copy_from_slice(synth.sample(i as u64, v));
                        }
                    }
                };
                if k + 1 == last {
                    job();
                } else {
                    scope.spawn(job);
                }
            }
        });
        let block = &winds[..n * points];
        std::thread::scope(|scope| {
            let mut chunks = lanes.chunks_mut(per_thread).peekable();
            while let Some(chunk) = chunks.next() {
                let mut job = move || {
                    for lane in chunk.iter_mut() {
                        for j in 0..n {
                            let i = first + j;
                            let w = &block[j * points..(j + 1) * points];
                            lane.sample_or_stop(&wind_input(series, i, ext), Some(w));
                        }
                    }
                };
                if chunks.peek().is_none() {
                    job();
                } else {
                    scope.spawn(job);
                }
            }
        });
    }
    Ok(())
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

/// Runs `f` on every item in scoped threads, at most as many at a time as the machine has cores
/// (each thread takes the next item left).
fn parallel_mut<J: Send>(items: &mut [J], f: impl Fn(&mut J) + Sync) {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = cores.clamp(1, items.len().max(1));
    if threads == 1 {
        items.iter_mut().for_each(f);
        return;
    }
    let queue = std::sync::Mutex::new(items.iter_mut());
    let work = || {
        loop {
            let next = queue.lock().expect("a study thread panicked").next();
            match next {
                Some(item) => f(item),
                None => break,
            }
        }
    };
    std::thread::scope(|scope| {
        for _ in 1..threads {
            scope.spawn(work);
        }
        work();
    });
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
    use crate::study::books::MonitorBooks;
    use crate::study::graph::PlantStep;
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
