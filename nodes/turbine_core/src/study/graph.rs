//! The node graph's logic for one turbine, one object per node kind: what the generator plant,
//! the regime controller and the torque monitor do with each message. The nodes are thin DDS
//! wrappers around these objects, and the in-process study drives the very same ones in the
//! same order, so that both give the same numbers (to the last bit in lockstep).
//!
//! The protocol, per wind sample `n`:
//! - steady-state: the plant publishes the state `(n, 0)` it starts from (the equilibrium of
//!   its own torque, before any command), the controller answers it, the plant books the
//!   settled state of the commanded law and publishes it as `(n, 1)` — the 10-min record a
//!   SCADA system keeps — and the sample's energy;
//! - dynamic: the plant publishes `(n, 0)` and, after each command, the state that ends the
//!   control period, until the sample's time is up; the state that ends the last period is the
//!   next sample's `(n + 1, 0)` (not published when the next sample is missing).
//!
//! Every state says whether it ends a commanded period and which state that period began at,
//! so that the monitor pairs it with the command sent for it.

use crate::control::{Compensation, RegimeController};
use crate::faults::{FaultScenario, TurbineFaults};
use crate::model::plant::{GammaPlant, PlantState};
use crate::model::regime::Regime;
use crate::model::signals::{Measurement, PitchMode, TorqueCommand};
use crate::model::turbine::{ModelError, OperatingPoint, Turbine};
use crate::monitor::{Alarm, AlarmLevel, Estimate, MonitorParams, Observation, TorqueMonitor};
use crate::study::{LoopSettings, Method, SampleRun};
use crate::wind::turbulence::{KaimalTurbulence, TurbulenceError};

/// A state's key: wind sample and control step.
pub type StateKey = (u64, u32);

/// A wind sample as the plant receives it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WindInput {
    /// Row of the series.
    pub sequence: u64,
    /// Simulated time at the start of the sample [Unix s].
    pub time: f64,
    /// Duration [s].
    pub duration: f64,
    /// False for a missing value.
    pub valid: bool,
    /// The 10-min mean wind at the rotor [m/s].
    pub true_speed: f64,
    /// Turbulence intensity of the synthesised wind (0: none).
    pub turbulence_intensity: f64,
    /// Seed of the turbulence.
    pub turbulence_seed: u64,
}

/// A state the plant publishes (a `GeneratorState`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateOut {
    /// Wind sample and control step.
    pub key: StateKey,
    /// Simulated time [Unix s].
    pub time: f64,
    /// Whether the state ends a commanded control period.
    pub commanded: bool,
    /// The state that period began at (meaningful when `commanded`).
    pub period: StateKey,
    /// ω_M as the speed sensor measures it [rad/s].
    pub generator_speed: f64,
    /// ω_M, true [rad/s].
    pub true_generator_speed: f64,
    /// The anemometer's reading for the controller [m/s].
    pub measured_wind_speed: f64,
    /// The sample's mean wind at the rotor [m/s].
    pub rotor_wind_speed: f64,
    /// m_M over the period that ended here [N m].
    pub machine_torque: f64,
    /// The reference in effect over that period [N m].
    pub torque_setpoint: f64,
    /// The pitch request of that period.
    pub pitch_mode: PitchMode,
    /// −ω_M m_M [W].
    pub power: f64,
    /// The power meter's reading [W].
    pub measured_power: f64,
}

/// What the plant books for one wind sample (a `SampleEnergy`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnergyOut {
    /// Row of the series.
    pub sequence: u64,
    /// Simulated time at the end of the sample [Unix s].
    pub end_time: f64,
    /// False for a missing sample.
    pub valid: bool,
    /// The regime of the last command (None: missing).
    pub regime: Option<Regime>,
    /// ∫ −ω_M m_M dt [J].
    pub energy_j: f64,
    /// Duration [s].
    pub duration: f64,
    /// Control periods integrated (0 in steady-state).
    pub control_steps: u64,
    /// Simulated time skipped by fast-forward [s].
    pub fast_forwarded_s: f64,
    /// Whether the loop had settled at the end.
    pub settled: bool,
    /// Mean m_M / m_M,ref over the periods with torque (0: none).
    pub torque_factor: f64,
}

/// What the plant does after a command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlantStep {
    /// The next state of the sample under way.
    State(StateOut),
    /// The sample's energy (steady-state: after its settled state).
    Energy(Option<StateOut>, EnergyOut),
    /// A missing sample whose (empty) energy waits for the samples before it:
    /// [`PlantCore::released`] gives it once they are done.
    Held,
}

/// Errors of the graph's objects: a message out of protocol.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum GraphError {
    /// A command arrived with no sample waiting for one.
    #[error("torque command {0}/{1} with no sample waiting for one")]
    NoSample(u64, u32),
    /// A command that does not answer the state waiting for it.
    #[error("torque command {got:?} arrived where {expected:?} was expected")]
    WrongCommand {
        /// The command's key.
        got: StateKey,
        /// The key of the state waiting for a command.
        expected: StateKey,
    },
    /// The model rejected an equilibrium.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// Bad turbulence settings.
    #[error(transparent)]
    Turbulence(#[from] TurbulenceError),
    /// The monitor's input broke its sequence.
    #[error("torque monitor: {0}")]
    Monitor(String),
}

/// A sample under way (dynamic) or waiting for its command (steady-state).
#[derive(Clone, Debug)]
struct Active {
    wind: WindInput,
    run: SampleRun,
    step: u32,
    regime: Option<Regime>,
    /// Steady-state: the state published before the command.
    start: PlantState,
    torque_factor_sum: f64,
    torque_periods: u32,
}

/// The generator plant of one turbine: the drive train with γ and the scenario's faults
/// (torque, sensors, power meter, command channel), the turbulent wind at the rotor.
#[derive(Debug)]
pub struct PlantCore {
    plant: GammaPlant,
    op: OperatingPoint,
    method: Method,
    settings: LoopSettings,
    scenario: FaultScenario,
    /// The scenario's fault models, made at the first sample (entries without `at` begin at
    /// the start of the data).
    faults: Option<TurbineFaults>,
    rated_torque: f64,
    turbulence: Option<KaimalTurbulence>,
    winds: Vec<f64>,
    carried: Option<PlantState>,
    /// Dynamic: the sample under way; steady-state: the samples waiting for their commands.
    active: std::collections::VecDeque<Active>,
    /// The last published state (where the next commanded period begins).
    last_key: Option<StateKey>,
    /// m_M, reference and pitch of the last period (for the state that ends it).
    last_period: (f64, f64, PitchMode),
    /// Whether the faults leave the steady-state method's closed form (10) exact.
    plain: bool,
    /// Missing samples' energies held behind a waiting sample (its sequence).
    held: std::collections::VecDeque<(u64, EnergyOut)>,
}

impl PlantCore {
    /// The plant of a turbine with deviation factor `gamma` under `scenario`.
    pub fn new(
        turbine: &Turbine,
        gamma: f64,
        method: Method,
        scenario: &FaultScenario,
    ) -> Result<Self, ModelError> {
        let op = turbine.operating_point(gamma)?;
        let mut settings = LoopSettings::of(turbine);
        // Fast-forward books a settled power for the rest of a sample: only sound while nothing
        // changes within it.
        if !scenario.is_static() {
            settings.fast_forward = false;
        }
        Ok(PlantCore {
            plant: GammaPlant::new(turbine.clone(), gamma),
            op,
            method,
            settings,
            scenario: scenario.clone(),
            faults: None,
            rated_torque: turbine.rated_generator_torque(),
            turbulence: None,
            winds: Vec::new(),
            carried: None,
            active: std::collections::VecDeque::new(),
            last_key: None,
            last_period: (0.0, 0.0, PitchMode::Optimal),
            plain: scenario.is_static(),
            held: std::collections::VecDeque::new(),
        })
    }

    /// No fast-forward (paced runs: simulated time follows the wall clock).
    pub fn without_fast_forward(mut self) -> Self {
        self.settings.fast_forward = false;
        self
    }

    /// The drive train.
    pub fn plant(&self) -> &GammaPlant {
        &self.plant
    }

    /// Whether a sample is under way (dynamic) or waiting for its command.
    pub fn busy(&self) -> bool {
        !self.active.is_empty()
    }

    /// The next held energy of a missing sample, once every sample before it is done.
    pub fn released(&mut self) -> Option<EnergyOut> {
        let &(behind, _) = self.held.front()?;
        if self.active.iter().any(|a| a.wind.sequence == behind) {
            return None;
        }
        self.held.pop_front().map(|(_, e)| e)
    }

    /// The key of the state the next command must answer.
    pub fn awaiting(&self) -> Option<StateKey> {
        let a = self.active.front()?;
        Some((a.wind.sequence, a.step))
    }

    #[inline]
    fn faults(&mut self) -> &mut TurbineFaults {
        let (scenario, rated_torque) = (&self.scenario, self.rated_torque);
        self.faults
            .get_or_insert_with(|| instantiate_cold(scenario, rated_torque))
    }

    /// A wind sample arrives (in order; in the dynamic method only when none is under way).
    /// A missing sample gives its (empty) energy; a valid one the state it starts from.
    pub fn start(&mut self, w: &WindInput) -> Result<PlantStep, GraphError> {
        self.start_inner(w, None)
    }

    /// As [`PlantCore::start`], with the rotor's wind at each control period of the sample
    /// given: exactly what [`KaimalTurbulence::sample`] gives for the sample's settings (the
    /// in-process study synthesises each sample once for all its plants). Ignored in the
    /// steady-state method and without turbulence.
    pub fn start_with_winds(
        &mut self,
        w: &WindInput,
        winds: &[f64],
    ) -> Result<PlantStep, GraphError> {
        self.start_inner(w, Some(winds))
    }

    fn start_inner(
        &mut self,
        w: &WindInput,
        winds: Option<&[f64]>,
    ) -> Result<PlantStep, GraphError> {
        if self.faults.is_none() {
            // The series starts `sequence` steps before this sample (a regular grid).
            let start_s = w.time - w.sequence as f64 * w.duration;
            self.faults = Some(self.scenario.instantiate(self.rated_torque, start_s));
        }
        if !w.valid {
            if self.method == Method::Dynamic {
                self.carried = None;
                self.last_key = None;
            }
            let e = self.missing(w);
            // Steady-state samples arrive ahead of their commands: a missing one waits behind
            // the last one waiting, so that the energies leave in sample order.
            if let Some(behind) = self.active.back().map(|a| a.wind.sequence) {
                self.held.push_back((behind, e));
                return Ok(PlantStep::Held);
            }
            return Ok(PlantStep::Energy(None, e));
        }
        let (state, commanded) = match self.method {
            Method::SteadyState => (self.provisional_state(w), false),
            Method::Dynamic => {
                match winds {
                    Some(given) if w.turbulence_intensity > 0.0 => {
                        self.winds.clear();
                        self.winds.extend_from_slice(given);
                    }
                    _ => self.prepare_winds(w)?,
                }
                if w.turbulence_intensity > 0.0 {
                    // Nothing settles in turbulence.
                    self.settings.fast_forward = false;
                }
                match self.carried {
                    Some(s) => (s, true),
                    None => (
                        self.plant.initial_state(w.true_speed, self.op.lambda_star),
                        false,
                    ),
                }
            }
        };
        let period = self.last_key.unwrap_or((w.sequence, 0));
        let key = (w.sequence, 0);
        let torque = if commanded {
            self.last_period
        } else {
            (0.0, 0.0, PitchMode::Optimal)
        };
        // The steady-state method's starting state is a function of the sample alone (its
        // readings take no noise): samples arrive ahead of their commands, and each noise stream
        // must be drawn in one order however far ahead they arrive.
        let noisy = self.method == Method::Dynamic;
        let out = self.state_out(key, w.time, commanded, period, &state, torque, w, noisy);
        if self.method == Method::Dynamic {
            self.carried = Some(state);
            self.last_key = Some(key);
        }
        self.active.push_back(Active {
            wind: *w,
            run: SampleRun::new(w.true_speed, w.duration, self.settings),
            step: 0,
            regime: None,
            start: state,
            torque_factor_sum: 0.0,
            torque_periods: 0,
        });
        Ok(PlantStep::State(out))
    }

    /// The command sent for the state [`PlantCore::awaiting`] names.
    pub fn command(
        &mut self,
        key: StateKey,
        sent: &TorqueCommand,
        scale: f64,
    ) -> Result<PlantStep, GraphError> {
        let expected = self.awaiting().ok_or(GraphError::NoSample(key.0, key.1))?;
        if key != expected {
            return Err(GraphError::WrongCommand { got: key, expected });
        }
        match self.method {
            Method::SteadyState => self.settle(sent, scale),
            Method::Dynamic => self.period(sent),
        }
    }

    /// Paced runs: applies the latest command to the sample under way (whatever state it
    /// answered), as a converter does on its own clock.
    pub fn tick(&mut self, latest: &TorqueCommand) -> Result<Option<PlantStep>, GraphError> {
        if self.active.is_empty() {
            return Ok(None);
        }
        self.period(latest).map(Some)
    }

    /// Paced runs: the next sample has come before this one's time was up; its energy so far.
    pub fn cut_short(&mut self) -> Option<EnergyOut> {
        let a = self.active.pop_front()?;
        Some(Self::energy_of(&a))
    }

    fn missing(&self, w: &WindInput) -> EnergyOut {
        EnergyOut {
            sequence: w.sequence,
            end_time: w.time + w.duration,
            valid: false,
            regime: None,
            energy_j: 0.0,
            duration: w.duration,
            control_steps: 0,
            fast_forwarded_s: 0.0,
            settled: true,
            torque_factor: 0.0,
        }
    }

    fn energy_of(a: &Active) -> EnergyOut {
        EnergyOut {
            sequence: a.wind.sequence,
            end_time: a.wind.time + a.wind.duration,
            valid: true,
            regime: a.regime,
            energy_j: a.run.energy_j(),
            duration: a.wind.duration,
            control_steps: a.run.steps(),
            fast_forwarded_s: a.run.skipped_s(),
            settled: a.run.settled(),
            torque_factor: if a.torque_periods > 0 {
                a.torque_factor_sum / a.torque_periods as f64
            } else {
                0.0
            },
        }
    }

    fn prepare_winds(&mut self, w: &WindInput) -> Result<(), GraphError> {
        self.winds.clear();
        if w.turbulence_intensity > 0.0 {
            let period = self.settings.control_period;
            let rebuild = self.turbulence.as_ref().is_none_or(|t| {
                t.turbulence_intensity() != w.turbulence_intensity
                    || t.seed() != w.turbulence_seed
                    || t.control_period() != period
                    || t.sample_duration() != w.duration
            });
            if rebuild {
                self.turbulence = Some(KaimalTurbulence::new(
                    w.turbulence_intensity,
                    w.turbulence_seed,
                    period,
                    w.duration,
                    KaimalTurbulence::IEC_LENGTH_SCALE_M,
                )?);
            }
            if let Some(t) = self.turbulence.as_mut() {
                self.winds
                    .extend_from_slice(t.sample(w.sequence, w.true_speed));
            }
        }
        Ok(())
    }

    /// The steady-state method's starting state: the equilibrium of the plant's own torque
    /// deviation at the sample's start (time-dependent scale steps and ramps, no thermal state).
    fn provisional_state(&self, w: &WindInput) -> PlantState {
        let scale = self
            .faults
            .as_ref()
            .map_or(1.0, |f| f.torque.step_scale(w.time));
        let lambda = if scale == 1.0 {
            self.op.lambda_star
        } else {
            self.plant
                .turbine()
                .operating_point(self.plant.gamma() * scale)
                .map_or(self.op.lambda_star, |op| op.lambda_star)
        };
        self.plant.initial_state(w.true_speed, lambda)
    }

    /// The state to publish: the readings of the sensors and the power meter (`noisy`: with
    /// their noise, drawn now), and the torque of the period that ended here.
    #[allow(clippy::too_many_arguments)]
    fn state_out(
        &mut self,
        key: StateKey,
        time: f64,
        commanded: bool,
        period: StateKey,
        s: &PlantState,
        (m_m, m_ref, pitch): (f64, f64, PitchMode),
        w: &WindInput,
        noisy: bool,
    ) -> StateOut {
        let power = -s.generator_speed * m_m;
        // The controller's anemometer reads the sample's 10-min mean (the regime is classified
        // on it, as in the paper); turbulence acts on the rotor.
        let (speed, wind_meas, power_meas) = if noisy {
            (
                self.faults().generator_speed.read(s.generator_speed, time),
                self.faults().wind_speed.read(w.true_speed, time),
                self.faults().power_meter.read(power),
            )
        } else {
            (
                self.faults()
                    .generator_speed
                    .expected(s.generator_speed, time),
                self.faults().wind_speed.expected(w.true_speed, time),
                self.faults().power_meter.expected(power),
            )
        };
        StateOut {
            key,
            time,
            commanded,
            period,
            generator_speed: speed,
            true_generator_speed: s.generator_speed,
            measured_wind_speed: wind_meas,
            rotor_wind_speed: w.true_speed,
            machine_torque: m_m,
            torque_setpoint: m_ref,
            pitch_mode: pitch,
            power,
            measured_power: power_meas,
        }
    }

    /// What a user watching the state sees besides the readings: β [°], λ and c_P.
    pub fn display(&self, s: &StateOut) -> (f64, f64, f64) {
        let turbine = self.plant.turbine();
        let state = PlantState {
            generator_speed: s.true_generator_speed,
            energy_j: 0.0,
        };
        let beta = if s.commanded {
            self.plant
                .pitch_angle_for(&state, s.machine_torque, s.pitch_mode, s.rotor_wind_speed)
        } else {
            turbine.mpp().beta_opt_deg
        };
        let lambda = turbine.tip_speed_ratio(
            s.true_generator_speed / turbine.params().gear_ratio,
            s.rotor_wind_speed,
        );
        (beta, lambda, turbine.cp(lambda, beta))
    }

    /// Dynamic: one control period under the command as the converter receives it. The sample
    /// under way stays where it is (it is the front of `active`).
    fn period(&mut self, sent: &TorqueCommand) -> Result<PlantStep, GraphError> {
        let (scenario, rated_torque) = (&self.scenario, self.rated_torque);
        let faults = self
            .faults
            .get_or_insert_with(|| instantiate_cold(scenario, rated_torque));
        let applied = faults.commands.deliver(*sent);
        let Some(a) = self.active.front_mut() else {
            return Err(GraphError::NoSample(0, 0));
        };
        let mut state = self.carried.unwrap_or(a.start);
        let t = a.wind.time + a.run.elapsed();
        let dt = a.run.next_period();
        let wind = self
            .winds
            .get(a.step as usize)
            .copied()
            .unwrap_or(a.wind.true_speed);
        let gamma = self.plant.gamma();
        let m_m = faults.torque.machine_torque(gamma, applied.torque_ref, t);
        a.run
            .apply_torque(&self.plant, &mut state, m_m, applied.pitch, wind);
        faults.torque.advance(m_m, dt);
        if sent.torque_ref != 0.0 {
            a.torque_factor_sum += m_m / sent.torque_ref;
            a.torque_periods += 1;
        }
        a.step += 1;
        a.regime = Some(sent.regime);
        self.carried = Some(state);
        self.last_period = (m_m, applied.torque_ref, applied.pitch);
        if a.run.finished() {
            let energy = Self::energy_of(a);
            self.active.pop_front();
            return Ok(PlantStep::Energy(None, energy));
        }
        let key = (a.wind.sequence, a.step);
        let time = a.wind.time + a.run.elapsed();
        let w = a.wind;
        let period = self.last_key.unwrap_or(key);
        let out = self.state_out(
            key,
            time,
            true,
            period,
            &state,
            (m_m, applied.torque_ref, applied.pitch),
            &w,
            true,
        );
        self.last_key = Some(key);
        Ok(PlantStep::State(out))
    }

    /// Steady-state: the settled state of the commanded law, its energy.
    fn settle(&mut self, sent: &TorqueCommand, scale: f64) -> Result<PlantStep, GraphError> {
        let Some(mut a) = self.active.pop_front() else {
            return Err(GraphError::NoSample(0, 0));
        };
        let w = a.wind;
        let gamma = self.plant.gamma();
        let (state, m_ref) = if self.plain && scale == 1.0 {
            // The paper's closed form: the controller answered the equilibrium of (10).
            (a.start, sent.torque_ref)
        } else {
            self.equilibrium(&a, sent, scale)
        };
        let m_m = self.faults().torque.machine_torque(gamma, m_ref, w.time);
        let energy = -state.generator_speed * m_m * w.duration;
        self.faults().torque.advance(m_m, w.duration);
        a.run = SampleRun::finished_at(w.true_speed, w.duration, energy, self.settings);
        a.regime = Some(sent.regime);
        if m_ref != 0.0 {
            a.torque_factor_sum = m_m / m_ref;
            a.torque_periods = 1;
        }
        let out = self.state_out(
            (w.sequence, 1),
            w.time + w.duration,
            true,
            (w.sequence, 0),
            &state,
            (m_m, m_ref, sent.pitch),
            &w,
            true,
        );
        let mut e = Self::energy_of(&a);
        e.control_steps = 0;
        Ok(PlantStep::Energy(Some(out), e))
    }

    /// The settled state of the law the command describes: in regime II the MPPT law (7)
    /// scaled by the compensation and limited, on the plant's torque with its faults and the
    /// speed sensor's systematic error; in III the command's torque at rated speed.
    fn equilibrium(&self, a: &Active, sent: &TorqueCommand, scale: f64) -> (PlantState, f64) {
        let turbine = self.plant.turbine();
        let w = a.wind;
        if sent.regime != Regime::II || sent.torque_ref == 0.0 {
            return (a.start, sent.torque_ref);
        }
        let Some(faults) = self.faults.as_ref() else {
            return (a.start, sent.torque_ref);
        };
        let limit = turbine.params().max_torque_pu * turbine.rated_generator_torque();
        let k = turbine.k_opt() * scale;
        let gamma = self.plant.gamma();
        let law = |w_m: f64| {
            let meas = faults.generator_speed.expected(w_m, w.time);
            -(k * meas * meas).min(limit)
        };
        let g = turbine.params().gear_ratio;
        let net = |w_m: f64| {
            turbine.aero_torque(w_m / g, w.true_speed, turbine.mpp().beta_opt_deg) / g
                + faults.torque.machine_torque(gamma, law(w_m), w.time)
        };
        // The stable root: right of argmax c_P/λ³, where the net torque turns negative.
        let r = turbine.params().rotor_radius;
        let lo = turbine.stable_branch_start() * w.true_speed * g / r;
        let hi = turbine.surface().lambda_range().1 * w.true_speed * g / r;
        let speed = if net(lo) > 0.0 && net(hi) < 0.0 {
            crate::model::cp::bisect(net, lo, hi)
        } else {
            a.start.generator_speed
        };
        (
            PlantState {
                generator_speed: speed,
                energy_j: 0.0,
            },
            law(speed),
        )
    }
}

/// The scenario's fault models for a plant that got a command before any sample (out of
/// protocol; kept out of line so that the per-period paths stay small).
#[cold]
#[inline(never)]
fn instantiate_cold(scenario: &FaultScenario, rated_torque: f64) -> TurbineFaults {
    scenario.instantiate(rated_torque, 0.0)
}

/// The regime controller of one turbine, with the optional compensation of §3 (it divides its
/// torque reference by the monitor's γ̂, within the converter's limit). It never knows γ.
#[derive(Clone, Copy, Debug)]
pub struct ControllerCore {
    controller: RegimeController,
    compensation: Option<Compensation>,
}

impl ControllerCore {
    /// The controller of `turbine`; compensating when `compensate`.
    pub fn new(turbine: &Turbine, compensate: bool) -> Self {
        ControllerCore {
            controller: RegimeController::new(turbine),
            compensation: compensate.then(|| Compensation::new(turbine)),
        }
    }

    /// Whether it compensates.
    pub fn compensates(&self) -> bool {
        self.compensation.is_some()
    }

    /// The command for a state, with the estimate γ̂ to compensate for; and the factor applied.
    pub fn answer(&self, state: &StateOut, gamma_hat: f64) -> (TorqueCommand, f64) {
        let cmd = self.controller.command(&Measurement {
            wind_speed: state.measured_wind_speed,
            generator_speed: state.generator_speed,
        });
        match &self.compensation {
            Some(c) => c.apply(cmd, gamma_hat),
            None => (cmd, 1.0),
        }
    }
}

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
    alarms_before: usize,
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
            alarms_before: 0,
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
                let (_, m) = self.sent.pop_front().ok_or_else(|| {
                    GraphError::Monitor(format!(
                        "state {:?} ends the period of state {:?}, whose command never came",
                        state.key, state.period
                    ))
                })?;
                Some(m)
            }
        };
        let estimate = match torque_ref {
            Some(m_ref) => {
                // Time since the last measurement: the random walk of γ spreads over it (also
                // over gaps and fast-forwarded spans).
                let dt = self.last_time.map_or(0.0, |t| (state.time - t).max(0.0));
                self.last_time = Some(state.time);
                let e = self.monitor.observe(&Observation {
                    time: state.time,
                    dt,
                    generator_speed: state.generator_speed,
                    torque_ref: m_ref,
                    measured_power: state.measured_power,
                    producing: m_ref != 0.0,
                });
                self.updates += u32::from(e.used);
                e
            }
            None => self.monitor.estimate(),
        };
        Ok(estimate)
    }

    /// Sample `sequence` is complete: every state of it has been taken.
    pub fn sample_done(&mut self, sequence: u64) -> SampleSummary {
        let alarms = self.monitor.alarms()[self.alarms_before..].to_vec();
        self.alarms_before = self.monitor.alarms().len();
        let s = SampleSummary {
            sequence,
            estimate: self.monitor.estimate(),
            updates: self.updates,
            alarms,
        };
        self.updates = 0;
        s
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
