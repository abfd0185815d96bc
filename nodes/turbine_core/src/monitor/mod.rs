//! Online estimate of the torque deviation factor γ and detection of deviations, from what a
//! real turbine controller has: the measured generator speed ω_meas, the torque reference
//! m_M,ref it applied, and the power meter's reading P_meas — never γ itself.
//!
//! Model, per observation: `P_meas = γ x + v`, `x = −ω_meas m_M,ref` (the power the reference
//! should give), `v ~ N(0, (σ_rel P)²)` (the meter's error is relative to its reading). All
//! powers are divided by rated power first (per-unit), for conditioning.
//!
//! # Estimator: a scalar Kalman filter ([`GammaEstimator`])
//!
//! γ is a random-walk state, `Var(γ_k − γ_{k−1}) = q dt`, observed through the linear
//! measurement above (so the EKF is the plain Kalman filter). Chosen over recursive least
//! squares with a forgetting factor because
//! - it gives γ̂'s standard deviation directly (RLS's "covariance" is only one up to an unknown
//!   noise scale);
//! - it takes a noise variance per measurement, `R_k = (σ_rel P_k)²`, which the relative meter
//!   error needs (RLS weighs all samples alike, or needs ad-hoc weights); `P_k` is the predicted
//!   reading `γ̂ x`, not `P_meas` itself, which would bias γ̂ (see [`estimator`]);
//! - its forgetting is a physical parameter: how fast γ may drift per unit of time, `Q = q dt`.
//!   One value then serves the dynamic method's 1 s observations and the steady-state method's
//!   600 s ones; an RLS forgetting factor is per sample and would have to be re-tuned per cadence.
//!
//! γ̂ starts at the nominal 1 with standard deviation `monitor_initial_std`; the variance never
//! exceeds that prior. Drift accrues over production time only (held observations do not age the
//! estimate): γ is the converter's tracking under load.
//!
//! # Detector: a two-sided CUSUM ([`CusumDetector`])
//!
//! Page's CUSUM on the residuals against the *nominal* γ0 = 1,
//! `z_k = (P_meas − x) / (σ_rel max(|P_meas|, |x|))` (see [`normalised_residual`]).
//!
//! # Alarm level ([`AlarmLevel`], the `diagnostic_msgs` levels)
//!
//! STALE before the first used measurement; then OK, WARN while the alarm is raised, ERROR while
//! raised and the torque reference is at the converter's limit (the controller cannot compensate
//! any further). Every upward transition is recorded as an [`Alarm`].
//!
//! # Holding
//!
//! Observations outside production (regimes I and IV, or m_M,ref = 0), with `|x|` below
//! `monitor_min_power_pu`, or with a non-finite x or reading, leave everything unchanged: γ̂, its
//! standard deviation, the CUSUM sums and the level.
//!
//! # Tuning (the defaults)
//!
//! | parameter | default | why |
//! |---|---|---|
//! | `monitor_meter_accuracy_pct` | 1.0 | the meter's 1 % of reading |
//! | `monitor_drift_per_sqrt_day` | 0.01 | q = 1e-4 / 86 400 s⁻¹; time constants ≈ 294 s at 1 s, ≈ 2.0 h (12 observations) at 600 s; steady σ ≈ 0.06 % and 0.28 % |
//! | `monitor_initial_std` | 0.1 | a converter within ±10 % (1σ) of nominal |
//! | `monitor_min_power_pu` | 0.02 | below 2 % of rated the reading is mostly the meter's offset and losses |
//! | `cusum_drift` | 0.5 | k: half the smallest shift of interest in σ units (0.5 % at 1 %) |
//! | `cusum_threshold` | 20 | h: fault-free ARL0 ≈ 1.6·10⁹ observations two-sided (Siegmund), ≈ 50 dynamic years of 31.5 M; a 10 % deviation (z ≈ −10) is raised after 3 |
//!
//! Siegmund's approximation for one side, `Δ = μ − k`, `b = h + 1.166`:
//! `ARL ≈ (e^{−2Δb} + 2Δb − 1) / (2Δ²)` ([`siegmund_arl`]). Fault-free `μ = 0`:
//! `ARL0 ≈ (e^{2k b} − 2k b − 1) / (2k²) = (e^{21.166} − 22.2) / 0.5 ≈ 3.1·10⁹` per side. At
//! `μ = −10`, `Δ = 9.5`: `(2·9.5·21.166 − 1) / (2·9.5²) ≈ 2.2` — in exact arithmetic 9.5, 19,
//! 28.5 > 20, the third observation.

pub mod detector;
pub mod estimator;

#[cfg(test)]
mod tests;

use serde::Serialize;

pub use detector::{CusumDetector, CusumState, normalised_residual, siegmund_arl};
pub use estimator::{GammaEstimator, GammaState};

use crate::params::{ParamError, require_non_negative, require_positive};

crate::parameter_struct! {
    /// Parameters of the torque monitor (γ estimator and deviation detector).
    pub struct MonitorParams {
        /// Standard error of the power meter, in percent of its reading [%].
        monitor_meter_accuracy_pct: f64 = 1.0,
        /// How fast γ may drift: standard deviation of its random walk after one day of
        /// production [1/sqrt(day)]. Sets the estimator's forgetting; 0 = γ constant.
        monitor_drift_per_sqrt_day: f64 = 0.01,
        /// Standard deviation of the initial estimate γ̂ = 1, and the largest one ever reported [1].
        monitor_initial_std: f64 = 0.1,
        /// Smallest reference power used, as a fraction of rated power [pu]; smaller ones are held.
        monitor_min_power_pu: f64 = 0.02,
        /// CUSUM reference value k, in standard errors of the meter [1].
        cusum_drift: f64 = 0.5,
        /// CUSUM threshold h, in standard errors of the meter [1].
        cusum_threshold: f64 = 20.0,
    }
}

impl MonitorParams {
    /// Checks every parameter, with a message naming the first one that is wrong.
    pub fn validate(&self) -> Result<(), ParamError> {
        require_positive(
            "monitor_meter_accuracy_pct",
            self.monitor_meter_accuracy_pct,
        )?;
        if self.monitor_meter_accuracy_pct > 100.0 {
            return Err(ParamError::invalid(
                "monitor_meter_accuracy_pct",
                "must be at most 100 (percent of the reading)",
                self.monitor_meter_accuracy_pct,
            ));
        }
        require_non_negative(
            "monitor_drift_per_sqrt_day",
            self.monitor_drift_per_sqrt_day,
        )?;
        require_positive("monitor_initial_std", self.monitor_initial_std)?;
        require_positive("monitor_min_power_pu", self.monitor_min_power_pu)?;
        if self.monitor_min_power_pu > 1.0 {
            return Err(ParamError::invalid(
                "monitor_min_power_pu",
                "must be at most 1 (a fraction of rated power)",
                self.monitor_min_power_pu,
            ));
        }
        require_non_negative("cusum_drift", self.cusum_drift)?;
        require_positive("cusum_threshold", self.cusum_threshold)
    }

    /// σ_rel, the meter's standard error as a fraction of the reading.
    pub fn meter_accuracy(&self) -> f64 {
        self.monitor_meter_accuracy_pct / 100.0
    }
}

/// One observation: what the controller had over one period.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Observation {
    /// End of the period, simulated time [Unix s].
    pub time: f64,
    /// Length of the period \[s\]: 1 in the dynamic method, 600 in the steady-state one.
    pub dt: f64,
    /// Measured generator speed ω_meas [rad/s].
    pub generator_speed: f64,
    /// Torque reference m_M,ref applied during the period [N m] (negative while generating).
    pub torque_ref: f64,
    /// The power meter's reading P_meas \[W\] (positive while generating).
    pub measured_power: f64,
    /// Whether the turbine is producing: regime II or III with m_M,ref ≠ 0.
    pub producing: bool,
}

impl Observation {
    /// x = −ω_meas m_M,ref \[W\], the power the reference should give.
    #[inline]
    pub fn reference_power(&self) -> f64 {
        -self.generator_speed * self.torque_ref
    }
}

/// Alarm level, as the `diagnostic_msgs/DiagnosticStatus` levels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum AlarmLevel {
    /// No deviation detected.
    Ok,
    /// A deviation is detected.
    Warn,
    /// A deviation is detected and the torque reference is at the converter's limit.
    Error,
    /// No usable measurement yet.
    Stale,
}

impl AlarmLevel {
    /// The `diagnostic_msgs` byte: OK 0, WARN 1, ERROR 2, STALE 3.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The level of a `diagnostic_msgs` byte ([`AlarmLevel::code`]); any other byte is STALE.
    pub fn from_code(code: u8) -> Self {
        match code {
            0 => AlarmLevel::Ok,
            1 => AlarmLevel::Warn,
            2 => AlarmLevel::Error,
            _ => AlarmLevel::Stale,
        }
    }

    /// `OK`, `WARN`, `ERROR`, `STALE`.
    pub fn name(self) -> &'static str {
        ["OK", "WARN", "ERROR", "STALE"][self as usize]
    }

    /// Severity for transitions: STALE and OK 0, WARN 1, ERROR 2.
    fn severity(self) -> u8 {
        match self {
            AlarmLevel::Ok | AlarmLevel::Stale => 0,
            AlarmLevel::Warn => 1,
            AlarmLevel::Error => 2,
        }
    }
}

/// The monitor's output after an observation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Estimate {
    /// γ̂ \[1\].
    pub gamma_hat: f64,
    /// Standard deviation of γ̂ \[1\].
    pub gamma_std: f64,
    /// The CUSUM statistic `max(S⁺, S⁻)` [standard errors].
    pub statistic: f64,
    /// The alarm level.
    pub level: AlarmLevel,
    /// Whether the (last) observation updated the estimate.
    pub used: bool,
}

/// An upward transition of the alarm level.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Alarm {
    /// When: the observation's time [Unix s].
    pub at: f64,
    /// The new level (WARN or ERROR).
    pub level: AlarmLevel,
    /// γ̂ after that observation \[1\].
    pub gamma_hat: f64,
}

/// Relative tolerance of "at the torque limit".
pub const TORQUE_LIMIT_TOLERANCE: f64 = 1e-9;

/// The γ estimator and the deviation detector, with the alarm bookkeeping.
#[derive(Clone, Debug, PartialEq)]
pub struct TorqueMonitor {
    estimator: GammaEstimator,
    detector: CusumDetector,
    meter_accuracy: f64,
    /// 1 / rated power [1/W]: readings in per-unit.
    inv_rated_power: f64,
    /// |m_M,ref| from which the reference counts as at the limit [N m].
    limit_from: Option<f64>,
    level: AlarmLevel,
    /// The highest level of the current alarm episode (OK between episodes).
    episode: AlarmLevel,
    last_used: bool,
    alarms: Vec<Alarm>,
    /// Alarms before this index were returned by `take_new_alarms`.
    taken: usize,
}

impl TorqueMonitor {
    /// A monitor for a turbine of `rated_power` \[W\]; `torque_limit` [N m] is the converter's
    /// torque (current) limit, `None` if the reference never saturates.
    pub fn new(
        params: &MonitorParams,
        rated_power: f64,
        torque_limit: Option<f64>,
    ) -> Result<Self, ParamError> {
        params.validate()?;
        require_positive("rated_power", rated_power)?;
        if let Some(limit) = torque_limit {
            require_positive("torque_limit", limit)?;
        }
        let meter_accuracy = params.meter_accuracy();
        Ok(TorqueMonitor {
            estimator: GammaEstimator::new(
                meter_accuracy,
                params.monitor_drift_per_sqrt_day,
                params.monitor_initial_std,
                params.monitor_min_power_pu,
            ),
            detector: CusumDetector::new(params.cusum_drift, params.cusum_threshold),
            meter_accuracy,
            inv_rated_power: 1.0 / rated_power,
            limit_from: torque_limit.map(|l| l * (1.0 - TORQUE_LIMIT_TOLERANCE)),
            level: AlarmLevel::Stale,
            episode: AlarmLevel::Ok,
            last_used: false,
            alarms: Vec::new(),
            taken: 0,
        })
    }

    /// One observation: updates the estimate and the detector unless it is held (see the
    /// module docs), then the level; records an [`Alarm`] on an upward transition.
    pub fn observe(&mut self, o: &Observation) -> Estimate {
        self.update(o);
        self.estimate()
    }

    /// As [`TorqueMonitor::observe`], without forming the estimate: whether the observation
    /// was used.
    #[inline(always)]
    pub fn update(&mut self, o: &Observation) -> bool {
        let reference = o.reference_power() * self.inv_rated_power;
        let measured = o.measured_power * self.inv_rated_power;
        self.last_used = o.producing && self.estimator.update(o.dt, reference, measured);
        if self.last_used {
            let z = normalised_residual(reference, measured, self.meter_accuracy);
            let raised = self.detector.step(z);
            let at_limit = self.limit_from.is_some_and(|l| o.torque_ref.abs() >= l);
            let level = match (raised, at_limit) {
                (false, _) => AlarmLevel::Ok,
                (true, false) => AlarmLevel::Warn,
                (true, true) => AlarmLevel::Error,
            };
            // One alarm per episode and level: a level that falls back (ERROR → WARN while the
            // torque leaves the limit) and rises again raises nothing new until it clears.
            if level == AlarmLevel::Ok {
                self.episode = AlarmLevel::Ok;
            }
            if level.severity() > self.episode.severity() {
                self.episode = level;
                self.alarms.push(Alarm {
                    at: o.time,
                    level,
                    gamma_hat: self.estimator.gamma(),
                });
            }
            self.level = level;
        }
        self.last_used
    }

    /// The current estimate (`used` tells whether the last observation was used).
    pub fn estimate(&self) -> Estimate {
        Estimate {
            gamma_hat: self.estimator.gamma(),
            gamma_std: self.estimator.std(),
            statistic: self.detector.statistic(),
            level: self.level,
            used: self.last_used,
        }
    }

    /// The current level.
    pub fn level(&self) -> AlarmLevel {
        self.level
    }

    /// Every alarm so far, oldest first.
    pub fn alarms(&self) -> &[Alarm] {
        &self.alarms
    }

    /// The alarms since the last call (for publishing each once).
    pub fn take_new_alarms(&mut self) -> &[Alarm] {
        let new = &self.alarms[self.taken..];
        self.taken = self.alarms.len();
        new
    }

    /// The γ estimator.
    pub fn estimator(&self) -> &GammaEstimator {
        &self.estimator
    }

    /// The deviation detector.
    pub fn detector(&self) -> &CusumDetector {
        &self.detector
    }
}
