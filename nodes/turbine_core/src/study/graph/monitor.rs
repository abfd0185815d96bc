//! The torque monitor's object.

use crate::control::Compensation;
use crate::model::turbine::Turbine;
use crate::monitor::{Alarm, AlarmLevel, Estimate, MonitorParams, Observation, TorqueMonitor};
use crate::study::Method;
use crate::study::graph::{GraphError, PeriodReading, SettledSample, StateKey, StateOut};

/// The monitor's summary of one wind sample (a `MonitorSample`).
#[derive(Clone, Debug, PartialEq)]
pub struct SampleSummary {
    /// Row of the series.
    pub sequence: u64,
    /// The estimate after the sample's measurements.
    pub estimate: Estimate,
    /// Measurements of the sample that updated it.
    pub updates: u32,
    /// Alarms raised during the sample.
    pub alarms: Vec<Alarm>,
}

/// The torque monitor of one turbine: pairs each state with the torque reference sent for the
/// period it ends and feeds the estimator and detector. Sees no γ.
#[derive(Clone, Debug)]
pub struct MonitorCore {
    monitor: TorqueMonitor,
    method: Method,
    /// Torque references sent, by the state they answered (dynamic), until their period ends.
    sent: std::collections::VecDeque<(StateKey, f64)>,
    /// Paced runs: states are paired with the latest command (real delays, nothing waits).
    paced: bool,
    latest: Option<f64>,
    updates: u32,
    last_time: Option<f64>,
}

impl MonitorCore {
    /// A monitor for `turbine` by `method`; `compensated`: the controller compensates, so a
    /// reference at the converter's limit means the compensation is at its limit (ERROR).
    pub fn new(
        turbine: &Turbine,
        method: Method,
        params: &MonitorParams,
        compensated: bool,
    ) -> Result<Self, crate::params::ParamError> {
        let limit = compensated.then(|| Compensation::new(turbine).torque_limit());
        Ok(MonitorCore {
            monitor: TorqueMonitor::new(params, turbine.rated_power(), limit)?,
            method,
            sent: std::collections::VecDeque::new(),
            paced: false,
            latest: None,
            updates: 0,
            last_time: None,
        })
    }

    /// For paced runs (simulated time on the wall clock): states lost to a slow reader are
    /// not waited for; each is paired with the latest command.
    pub fn paced(mut self) -> Self {
        self.paced = true;
        self
    }

    /// The controller sent `torque_ref` in answer to state `key`.
    pub fn command(&mut self, key: StateKey, torque_ref: f64) {
        self.latest = Some(torque_ref);
        if self.method == Method::Dynamic && !self.paced {
            self.sent.push_back((key, torque_ref));
        }
    }

    /// Whether the monitor has what it needs to take `state` (the command for its period).
    pub fn ready(&self, state: &StateOut) -> bool {
        self.method == Method::SteadyState
            || self.paced
            || !state.commanded
            || self.sent.iter().any(|(k, _)| *k == state.period)
    }

    /// Takes a state (in the order published): the estimate after it.
    pub fn state(&mut self, state: &StateOut) -> Result<Estimate, GraphError> {
        self.take(state)?;
        Ok(self.monitor.estimate())
    }

    /// As [`MonitorCore::state`], without forming the estimate (the in-process study's path
    /// when nothing needs it before the sample's end).
    #[inline]
    pub fn take(&mut self, state: &StateOut) -> Result<(), GraphError> {
        let torque_ref = match (self.method, state.commanded) {
            (_, false) => None,
            // Paced: the plant applies the latest command on its own clock; so does the pairing.
            (Method::Dynamic, true) if self.paced => self.latest,
            (Method::SteadyState, true) => Some(state.torque_setpoint),
            (Method::Dynamic, true) => {
                // Commands older than this period's are done with.
                while self.sent.front().is_some_and(|(k, _)| *k != state.period) {
                    self.sent.pop_front();
                }
                let Some((_, m)) = self.sent.pop_front() else {
                    return Err(self.no_command(state));
                };
                Some(m)
            }
        };
        if let Some(m_ref) = torque_ref {
            self.update(
                state.time,
                state.generator_speed,
                m_ref,
                state.measured_power,
            );
        }
        Ok(())
    }

    #[cold]
    fn no_command(&self, state: &StateOut) -> GraphError {
        GraphError::Monitor(format!(
            "state {:?} ends the period of state {:?}, whose command never came",
            state.key, state.period
        ))
    }

    /// Takes a settled steady-state sample (as [`MonitorCore::state`] takes its `(n, 1)`
    /// state): the in-process study's path. The settled state carries the reference it was
    /// settled under, so no command needs pairing.
    #[inline]
    pub fn settled(&mut self, s: &SettledSample) {
        self.update(
            s.time,
            s.generator_speed,
            s.torque_setpoint,
            s.measured_power,
        );
    }

    /// A dynamic state that ends a commanded period whose reference was `torque_ref`, read
    /// as `r` (as [`MonitorCore::take`] takes its state, paired): the in-process study's path.
    #[inline]
    pub fn period_ended(&mut self, r: &PeriodReading, torque_ref: f64) {
        self.update(r.time, r.generator_speed, torque_ref, r.measured_power);
    }

    /// One measurement of a commanded period.
    #[inline(always)]
    fn update(&mut self, time: f64, generator_speed: f64, torque_ref: f64, measured_power: f64) {
        // Time since the last measurement: the random walk of γ spreads over it (also over gaps
        // and fast-forwarded spans).
        let dt = self.last_time.map_or(0.0, |t| (time - t).max(0.0));
        self.last_time = Some(time);
        let used = self.monitor.update(&Observation {
            time,
            dt,
            generator_speed,
            torque_ref,
            measured_power,
            producing: torque_ref != 0.0,
        });
        self.updates += u32::from(used);
    }

    /// Sample `sequence` is complete: every state of it has been taken.
    pub fn sample_done(&mut self, sequence: u64) -> SampleSummary {
        let (estimate, updates, alarms) = self.close_sample();
        SampleSummary {
            sequence,
            estimate,
            updates,
            alarms: alarms.to_vec(),
        }
    }

    /// As [`MonitorCore::sample_done`], without copying the sample's alarms into a summary:
    /// the estimate after the sample, the measurements that updated it, the alarms raised.
    #[inline]
    pub fn close_sample(&mut self) -> (Estimate, u32, &[Alarm]) {
        let updates = std::mem::take(&mut self.updates);
        let estimate = self.monitor.estimate();
        (estimate, updates, self.monitor.take_new_alarms())
    }

    /// The current estimate.
    pub fn estimate(&self) -> Estimate {
        self.monitor.estimate()
    }

    /// Every alarm so far.
    pub fn alarms(&self) -> &[Alarm] {
        self.monitor.alarms()
    }

    /// The alarm level now.
    pub fn level(&self) -> AlarmLevel {
        self.monitor.estimate().level
    }
}
