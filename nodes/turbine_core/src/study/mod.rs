//! The paper's annual-energy study: the steady-state method (16)–(19) and the dynamic closed loop
//! (6)+(7) through the whole wind series, for a list of γ.

pub mod books;
pub mod closed_loop;
pub mod farm;
pub mod graph;
mod lanes;
pub mod report;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::accounting::{EnergyLedger, LedgerError};
use crate::control::RegimeController;
use crate::model::plant::{GammaPlant, PlantState};
use crate::model::signals::{Measurement, TorqueCommand};
use crate::model::turbine::{ModelError, OperatingPoint, Turbine};
use crate::wind::Series;

/// How energy is computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// The paper's: each valid sample's steady-state power × its duration.
    SteadyState,
    /// The closed loop integrated through the series, state carried from sample to sample.
    Dynamic,
}

impl Method {
    /// Parses `steady-state` or `dynamic`.
    pub fn parse(text: &str) -> Option<Method> {
        match text {
            "steady-state" => Some(Method::SteadyState),
            "dynamic" => Some(Method::Dynamic),
            _ => None,
        }
    }

    /// The name used on the command line and in reports.
    pub fn as_str(self) -> &'static str {
        match self {
            Method::SteadyState => "steady-state",
            Method::Dynamic => "dynamic",
        }
    }
}

/// Errors of a study run.
#[derive(Debug, Error, PartialEq)]
pub enum StudyError {
    /// The model rejected a γ.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The accounting found a lost or doubled sample.
    #[error(transparent)]
    Ledger(#[from] LedgerError),
    /// No γ given.
    #[error("no gamma values given")]
    NoGamma,
    /// The node graph's objects refused a step (an inconsistent scenario or settings).
    #[error("{0}")]
    Graph(String),
}

/// Counters of a dynamic run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DynamicStats {
    /// Controller steps integrated.
    pub control_steps: u64,
    /// Simulated time skipped by fast-forward \[s\].
    pub fast_forwarded_s: f64,
    /// Valid samples that ended before the loop settled.
    pub unsettled_samples: u64,
    /// Times the state was re-initialised at a steady state (series start and after gaps).
    pub restarts: u64,
}

/// The result for one γ.
#[derive(Clone, Debug, PartialEq)]
pub struct GammaRun {
    /// γ and its regime-II operating point.
    pub operating_point: OperatingPoint,
    /// Energy per regime I–IV \[Wh\].
    pub energy_by_regime_wh: [f64; 4],
    /// Counters, for the dynamic method.
    pub dynamic: Option<DynamicStats>,
}

impl GammaRun {
    /// Total energy \[Wh\].
    pub fn energy_wh(&self) -> f64 {
        self.energy_by_regime_wh.iter().sum()
    }
}

/// Settings of the dynamic loop, from the parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopSettings {
    /// T_s \[s\].
    pub control_period: f64,
    /// Whether a settled loop skips to the next wind change.
    pub fast_forward: bool,
    /// Settling tolerance.
    pub tolerance: f64,
}

impl LoopSettings {
    /// From a turbine's parameters.
    pub fn of(turbine: &Turbine) -> Self {
        let p = turbine.params();
        LoopSettings {
            control_period: p.control_period,
            fast_forward: p.fast_forward,
            tolerance: p.fast_forward_tolerance,
        }
    }
}

/// One wind sample integrated control period by control period. The same object drives the
/// in-process loop and the plant node: feed it one command per period until it is finished.
#[derive(Clone, Debug, PartialEq)]
pub struct SampleRun {
    wind: f64,
    duration: f64,
    elapsed: f64,
    energy_j: f64,
    steps: u64,
    skipped_s: f64,
    settled: bool,
    settings: LoopSettings,
}

impl SampleRun {
    /// Starts a sample of constant (10-min mean) wind `wind` lasting `duration` \[s\].
    pub fn new(wind: f64, duration: f64, settings: LoopSettings) -> Self {
        SampleRun {
            wind,
            duration,
            elapsed: 0.0,
            energy_j: 0.0,
            steps: 0,
            skipped_s: 0.0,
            settled: false,
            settings,
        }
    }

    /// A sample already booked whole, at `energy_j` \[J\] (the steady-state method).
    pub fn finished_at(wind: f64, duration: f64, energy_j: f64, settings: LoopSettings) -> Self {
        SampleRun {
            elapsed: duration,
            energy_j,
            settled: true,
            ..SampleRun::new(wind, duration, settings)
        }
    }

    /// Whether the sample is complete.
    pub fn finished(&self) -> bool {
        self.elapsed >= self.duration
    }

    /// Simulated time into the sample \[s\].
    pub fn elapsed(&self) -> f64 {
        self.elapsed
    }

    /// The wind speed of the sample.
    pub fn wind(&self) -> f64 {
        self.wind
    }

    /// Applies one command for one control period (shorter at the end of the sample); if the
    /// loop then has settled and fast-forward is on, books the rest of the sample at the settled
    /// power and finishes.
    pub fn apply(&mut self, plant: &GammaPlant, state: &mut PlantState, cmd: &TorqueCommand) {
        self.apply_torque(
            plant,
            state,
            plant.machine_torque(cmd.torque_ref),
            cmd.pitch,
            self.wind,
        );
    }

    /// The length of the next control period \[s\] (shorter at the end of the sample).
    pub fn next_period(&self) -> f64 {
        self.settings
            .control_period
            .min(self.duration - self.elapsed)
    }

    /// As [`SampleRun::apply`], for a machine torque `m_m` [N m] and pitch request held over
    /// the period and the wind `wind` [m/s] of this period (turbulence: it changes from period
    /// to period; fast-forward is then off).
    pub fn apply_torque(
        &mut self,
        plant: &GammaPlant,
        state: &mut PlantState,
        m_m: f64,
        pitch: crate::model::signals::PitchMode,
        wind: f64,
    ) -> crate::model::plant::PlantOutput {
        let dt = self.next_period();
        let speed_before = state.generator_speed;
        let out = plant.integrate(state, m_m, pitch, wind, dt);
        // Settled: the last period changed ω_M by no more than the tolerance (so the command was
        // already the one the controller keeps giving) and ω_M is not moving now.
        let settled = |state: &PlantState| {
            let scale = state
                .generator_speed
                .max(1e-3 * plant.turbine().rated_generator_speed());
            (state.generator_speed - speed_before).abs() <= self.settings.tolerance * scale
                && plant.is_settled_for(
                    state,
                    m_m,
                    pitch,
                    wind,
                    self.settings.control_period,
                    self.settings.tolerance,
                )
        };
        self.energy_j += out.energy_j;
        self.elapsed += dt;
        self.steps += 1;
        if self.finished() {
            self.settled = settled(state);
            return out;
        }
        if self.settings.fast_forward && settled(state) {
            let rest = self.duration - self.elapsed;
            let e = out.power * rest;
            self.energy_j += e;
            state.energy_j += e;
            self.skipped_s += rest;
            self.elapsed = self.duration;
            self.settled = true;
        }
        out
    }

    /// Energy of the sample so far \[J\].
    pub fn energy_j(&self) -> f64 {
        self.energy_j
    }

    /// Control steps so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Time skipped by fast-forward \[s\].
    pub fn skipped_s(&self) -> f64 {
        self.skipped_s
    }

    /// Whether the loop had settled when the sample ended.
    pub fn settled(&self) -> bool {
        self.settled
    }
}

/// The steady-state method for one γ: (16)–(19).
pub fn steady_state_run(
    turbine: &Turbine,
    wind: &Series,
    gamma: f64,
) -> Result<GammaRun, StudyError> {
    let op = turbine.operating_point(gamma)?;
    let mut ledger = EnergyLedger::new();
    let hours = wind.step_s / 3600.0;
    for (i, s) in wind.samples.iter().enumerate() {
        match s.value {
            Some(v) => ledger.record(
                i as u64,
                turbine.regime(v),
                turbine.steady_power(v, &op) * hours,
            )?,
            None => ledger.record_missing(i as u64)?,
        }
    }
    ledger.finish(wind.len() as u64)?;
    Ok(GammaRun {
        operating_point: op,
        energy_by_regime_wh: ledger.by_regime_wh(),
        dynamic: None,
    })
}

/// The dynamic method for one γ: the closed loop through the series. A missing sample ends the
/// carried state (what the turbine did meanwhile is unknown); the next valid sample starts from
/// its regime's steady state.
pub fn dynamic_run(turbine: &Turbine, wind: &Series, gamma: f64) -> Result<GammaRun, StudyError> {
    let op = turbine.operating_point(gamma)?;
    let controller = RegimeController::new(turbine);
    let plant = GammaPlant::new(turbine.clone(), gamma);
    let settings = LoopSettings::of(turbine);
    let mut ledger = EnergyLedger::new();
    let mut stats = DynamicStats::default();
    let mut state: Option<PlantState> = None;
    for (i, s) in wind.samples.iter().enumerate() {
        let Some(v) = s.value else {
            state = None;
            ledger.record_missing(i as u64)?;
            continue;
        };
        let st = state.get_or_insert_with(|| {
            stats.restarts += 1;
            plant.initial_state(v, op.lambda_star)
        });
        let mut run = SampleRun::new(v, wind.step_s, settings);
        while !run.finished() {
            let cmd = controller.command(&Measurement {
                wind_speed: v,
                generator_speed: st.generator_speed,
            });
            run.apply(&plant, st, &cmd);
        }
        stats.control_steps += run.steps();
        stats.fast_forwarded_s += run.skipped_s();
        stats.unsettled_samples += u64::from(!run.settled());
        ledger.record(i as u64, turbine.regime(v), run.energy_j() / 3600.0)?;
    }
    ledger.finish(wind.len() as u64)?;
    Ok(GammaRun {
        operating_point: op,
        energy_by_regime_wh: ledger.by_regime_wh(),
        dynamic: Some(stats),
    })
}

/// One γ by the chosen method.
pub fn run_gamma(
    turbine: &Turbine,
    wind: &Series,
    gamma: f64,
    method: Method,
) -> Result<GammaRun, StudyError> {
    match method {
        Method::SteadyState => steady_state_run(turbine, wind, gamma),
        Method::Dynamic => dynamic_run(turbine, wind, gamma),
    }
}

/// The study: every γ, plus the γ = 1 reference the losses are taken against.
#[derive(Clone, Debug, PartialEq)]
pub struct Study {
    /// The method.
    pub method: Method,
    /// One run per requested γ, in the order given.
    pub runs: Vec<GammaRun>,
    /// The γ = 1 run (same method, data and parameters).
    pub reference: GammaRun,
}

/// Runs all γ (in parallel threads, one per γ up to the machine's cores) and the γ = 1
/// reference.
pub fn run_study(
    turbine: &Turbine,
    wind: &Series,
    gammas: &[f64],
    method: Method,
) -> Result<Study, StudyError> {
    if gammas.is_empty() {
        return Err(StudyError::NoGamma);
    }
    // Check every γ before spending time on any.
    for &g in gammas {
        turbine.operating_point(g)?;
    }
    let mut all: Vec<f64> = gammas.to_vec();
    let ref_index = match gammas.iter().position(|&g| g == 1.0) {
        Some(i) => i,
        None => {
            all.push(1.0);
            all.len() - 1
        }
    };
    let runs: Vec<Result<GammaRun, StudyError>> = if method == Method::Dynamic && all.len() > 1 {
        std::thread::scope(|scope| {
            let handles: Vec<_> = all
                .iter()
                .map(|&g| scope.spawn(move || run_gamma(turbine, wind, g, method)))
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().expect("a study thread panicked"))
                .collect()
        })
    } else {
        all.iter()
            .map(|&g| run_gamma(turbine, wind, g, method))
            .collect()
    };
    let mut runs: Vec<GammaRun> = runs.into_iter().collect::<Result<_, _>>()?;
    let reference = runs[ref_index].clone();
    runs.truncate(gammas.len());
    Ok(Study {
        method,
        runs,
        reference,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wind::{ReadOptions, Series};

    fn constant_wind(v: f64, n: usize) -> Series {
        let mut text = String::from("time,ws\n");
        for i in 0..n {
            text.push_str(&format!("{},{v}\n", i * 600));
        }
        Series::parse(&text, "const.csv", &ReadOptions::wind()).unwrap()
    }

    #[test]
    fn steady_state_regimes() {
        let t = Turbine::paper();
        let w = constant_wind(8.0, 6);
        let r = steady_state_run(&t, &w, 0.9).unwrap();
        let expect = 6.0 * t.operating_point(0.9).unwrap().cp_star * t.wind_power(8.0) / 6.0;
        assert!((r.energy_by_regime_wh[1] - expect).abs() < 1e-6 * expect);
        let w = constant_wind(14.0, 3);
        let r = steady_state_run(&t, &w, 0.7).unwrap();
        assert!((r.energy_wh() - 0.7 * 2e6 * 0.5).abs() < 1e-6);
    }

    #[test]
    fn dynamic_matches_steady_state_for_settled_constant_wind() {
        let t = Turbine::paper();
        for v in [6.0, 9.0, 14.0] {
            let w = constant_wind(v, 4);
            for g in [1.0, 0.8] {
                let s = steady_state_run(&t, &w, g).unwrap().energy_wh();
                let d = dynamic_run(&t, &w, g).unwrap();
                let rel = (d.energy_wh() - s).abs() / s;
                assert!(rel < 1e-6, "v = {v}, γ = {g}: {} vs {s}", d.energy_wh());
                assert_eq!(d.dynamic.unwrap().unsettled_samples, 0);
            }
        }
    }

    #[test]
    fn study_adds_reference_and_keeps_order() {
        let t = Turbine::paper();
        let w = constant_wind(8.0, 3);
        let s = run_study(&t, &w, &[0.8, 0.9], Method::SteadyState).unwrap();
        assert_eq!(s.runs.len(), 2);
        assert_eq!(s.runs[0].operating_point.gamma, 0.8);
        assert_eq!(s.reference.operating_point.gamma, 1.0);
        assert!(run_study(&t, &w, &[], Method::SteadyState).is_err());
        assert!(matches!(
            run_study(&t, &w, &[0.9, 5.0], Method::Dynamic),
            Err(StudyError::Model(ModelError::GammaAboveMax { .. }))
        ));
    }
}
