//! The in-process lanes: per turbine of a study its plant, controller and monitor — the node
//! graph's own objects ([`crate::study::graph`]) — and its books, fed one wind sample at a time
//! in the order the node set runs them in lockstep; what a lane takes (the study's
//! [`Extensions`]) and gives (an [`ExtendedRun`]). [`crate::study::closed_loop`] runs the study
//! on them.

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
use crate::study::{GammaRun, Method, StudyError};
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

/// What the monitor's books need of a sample's energy message.
pub fn energy_summary(e: &EnergyOut) -> crate::study::books::SampleTruth {
    crate::study::books::SampleTruth {
        sequence: e.sequence,
        end_time: e.end_time,
        valid: e.valid,
        torque_factor: e.torque_factor,
    }
}

/// One turbine of a study: its plant, controller, monitor and books, fed one wind sample at a
/// time in the node set's lockstep order.
// Aligned so that no two lanes share a cache line: neighbours run on different threads, and
// a lane's hot fields next to another's (its pending block's length, its books) cost the
// steady-state study nearly half its time in false sharing (criterion: 9.2 → 4.9 ms).
#[repr(align(128))]
pub(super) struct Lane {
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
    pub(super) fn new(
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
                    monitor => {
                        let cmd = controller.answer_measurement(&measured, sample_gamma_hat).0;
                        if let Some(m) = monitor {
                            if let Some((prev, t)) = deferred.take() {
                                m.period_ended(&prev, t);
                            }
                            if r.commanded {
                                deferred = Some((*r, *last_sent));
                            }
                        }
                        cmd
                    }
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

    pub(super) fn finish(self, turbine: &Turbine, total: u64) -> Result<ExtendedRun, StudyError> {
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
pub(super) fn run_lanes(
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
