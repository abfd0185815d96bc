//! The generator plant's object: the drive train, the scenario's faults and the protocol of
//! states and commands (see the module above).

use crate::faults::{FaultScenario, TurbineFaults};
use crate::model::plant::{GammaPlant, PlantState};
use crate::model::regime::Regime;
use crate::model::signals::{PitchMode, TorqueCommand};
use crate::model::turbine::{ModelError, OperatingPoint, Turbine};
use crate::study::graph::{
    EnergyOut, GraphError, PeriodReading, PlantStep, StateKey, StateOut, WindInput,
};
use crate::study::{LoopSettings, Method, SampleRun};
use crate::wind::turbulence::KaimalTurbulence;

mod steady;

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

impl Active {
    /// Sample `w` begins at `start`.
    fn new(w: &WindInput, start: PlantState, settings: LoopSettings) -> Self {
        Active {
            wind: *w,
            run: SampleRun::new(w.true_speed, w.duration, settings),
            step: 0,
            regime: None,
            start,
            torque_factor_sum: 0.0,
            torque_periods: 0,
        }
    }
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
    last_period: PeriodTorque,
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

    /// The wind \[m/s\] of the sample under way if its rotor stands still although that wind is
    /// above cut-in: braked to a standstill (in a paced run, by torque commands that came
    /// periods late). With Slootweg's c_P, whose torque vanishes as λ → 0, it never starts again.
    pub fn stopped_in_wind(&self) -> Option<f64> {
        let a = self.active.front()?;
        let state = self.carried?;
        let cut_in = self.plant.turbine().params().cut_in_wind_speed;
        (state.generator_speed <= 0.0 && a.wind.valid && a.wind.true_speed > cut_in)
            .then_some(a.wind.true_speed)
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

    /// A whole sample in one call needs the plant idle: no sample waiting for a command.
    fn nothing_waiting(&self, w: &WindInput) -> Result<(), GraphError> {
        match self.awaiting() {
            Some(expected) => Err(GraphError::WrongCommand {
                got: (w.sequence, 0),
                expected,
            }),
            None => Ok(()),
        }
    }

    /// The scenario's fault models, at the first sample.
    #[inline]
    fn instantiate_faults(&mut self, w: &WindInput) {
        if self.faults.is_none() {
            // The series starts `sequence` steps before this sample (a regular grid).
            let start_s = w.time - w.sequence as f64 * w.duration;
            self.faults = Some(self.scenario.instantiate(self.rated_torque, start_s));
        }
    }

    fn start_inner(
        &mut self,
        w: &WindInput,
        winds: Option<&[f64]>,
    ) -> Result<PlantStep, GraphError> {
        self.instantiate_faults(w);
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
        if self.method == Method::SteadyState {
            let (out, active) = self.steady_start(w);
            self.active.push_back(active);
            return Ok(PlantStep::State(out));
        }
        let key = (w.sequence, 0);
        let period = self.last_key.unwrap_or(key);
        let (state, commanded, torque) = self.dynamic_start(w, winds)?;
        let out = self.state_out(
            key,
            w.time,
            commanded,
            period,
            &state,
            torque,
            w.true_speed,
            true,
        );
        self.last_key = Some(key);
        Ok(PlantStep::State(out))
    }

    /// Dynamic: a valid sample begins — its rotor winds, the state it starts from (carried
    /// over, or the regime's equilibrium after a gap), whether a commanded period ended there,
    /// and the torque of that period.
    #[inline]
    fn dynamic_start(
        &mut self,
        w: &WindInput,
        winds: Option<&[f64]>,
    ) -> Result<(PlantState, bool, PeriodTorque), GraphError> {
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
        let (state, commanded) = match self.carried {
            Some(s) => (s, true),
            None => (
                self.plant.initial_state(w.true_speed, self.op.lambda_star),
                false,
            ),
        };
        let torque = if commanded {
            self.last_period
        } else {
            (0.0, 0.0, PitchMode::Optimal)
        };
        self.carried = Some(state);
        self.active.push_back(Active::new(w, state, self.settings));
        Ok((state, commanded, torque))
    }

    /// Dynamic, all of one sample in one call — what [`PlantCore::start`] and
    /// [`PlantCore::command`] compute for it, with `answer` giving the command for what the
    /// sensors read at the start of each control period: the sample's energy. The in-process
    /// study's path: no state messages are built and no command is matched to its state by key
    /// (in lockstep each answers the state just read); the numbers are the same to the last bit
    /// (tested).
    #[inline]
    pub fn dynamic_sample(
        &mut self,
        w: &WindInput,
        winds: Option<&[f64]>,
        mut answer: impl FnMut(&PeriodReading) -> TorqueCommand,
    ) -> Result<EnergyOut, GraphError> {
        if self.method != Method::Dynamic {
            return Err(GraphError::NotDynamic("a whole sample in one call"));
        }
        self.nothing_waiting(w)?;
        self.instantiate_faults(w);
        if !w.valid {
            self.carried = None;
            self.last_key = None;
            return Ok(self.missing(w));
        }
        let (state, commanded, torque) = self.dynamic_start(w, winds)?;
        self.last_key = Some((w.sequence, 0));
        let r = self.readings(&state, torque.0, w.true_speed, w.time, true);
        let mut cmd = answer(&r.at(w.time, commanded));
        loop {
            match self.period_core(&cmd)? {
                PeriodEnd::Finished(energy) => return Ok(energy),
                PeriodEnd::Next {
                    key,
                    time,
                    state,
                    torque,
                    mean_wind,
                } => {
                    self.last_key = Some(key);
                    let r = self.readings(&state, torque.0, mean_wind, time, true);
                    cmd = answer(&r.at(time, true));
                }
            }
        }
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
    #[inline]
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
        mean_wind: f64,
        noisy: bool,
    ) -> StateOut {
        let r = self.readings(s, m_m, mean_wind, time, noisy);
        StateOut {
            key,
            time,
            commanded,
            period,
            generator_speed: r.speed,
            true_generator_speed: s.generator_speed,
            measured_wind_speed: r.wind,
            rotor_wind_speed: mean_wind,
            machine_torque: m_m,
            torque_setpoint: m_ref,
            pitch_mode: pitch,
            power: r.power,
            measured_power: r.power_meas,
        }
    }

    /// What the sensors and the power meter read of state `s` with machine torque `m_m` at
    /// `time` (`noisy`: with their noise, drawn now).
    #[inline(always)]
    fn readings(
        &mut self,
        s: &PlantState,
        m_m: f64,
        mean_wind: f64,
        time: f64,
        noisy: bool,
    ) -> Readings {
        let power = -s.generator_speed * m_m;
        let faults = self.faults();
        // The controller's anemometer reads the sample's 10-min mean (the regime is classified
        // on it, as in the paper); turbulence acts on the rotor.
        if noisy {
            Readings {
                speed: faults.generator_speed.read(s.generator_speed, time),
                wind: faults.wind_speed.read(mean_wind, time),
                power,
                power_meas: faults.power_meter.read(power),
            }
        } else {
            Readings {
                speed: faults.generator_speed.expected(s.generator_speed, time),
                wind: faults.wind_speed.expected(mean_wind, time),
                power,
                power_meas: faults.power_meter.expected(power),
            }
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
        match self.period_core(sent)? {
            PeriodEnd::Finished(energy) => Ok(PlantStep::Energy(None, energy)),
            PeriodEnd::Next {
                key,
                time,
                state,
                torque,
                mean_wind,
            } => {
                let period = self.last_key.unwrap_or(key);
                let out = self.state_out(key, time, true, period, &state, torque, mean_wind, true);
                self.last_key = Some(key);
                Ok(PlantStep::State(out))
            }
        }
    }

    /// Dynamic: integrates one control period of the sample under way under `sent`.
    #[inline(always)]
    fn period_core(&mut self, sent: &TorqueCommand) -> Result<PeriodEnd, GraphError> {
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
            return Ok(PeriodEnd::Finished(energy));
        }
        Ok(PeriodEnd::Next {
            key: (a.wind.sequence, a.step),
            time: a.wind.time + a.run.elapsed(),
            state,
            torque: (m_m, applied.torque_ref, applied.pitch),
            mean_wind: a.wind.true_speed,
        })
    }
}

/// m_M, the torque reference applied and the pitch request over a control period.
type PeriodTorque = (f64, f64, PitchMode);

/// Where a control period ends (dynamic).
enum PeriodEnd {
    /// The sample's time is up: its energy.
    Finished(EnergyOut),
    /// The state that ends the period, within the sample.
    Next {
        key: StateKey,
        time: f64,
        state: PlantState,
        torque: PeriodTorque,
        /// The sample's mean wind (what the anemometer reads).
        mean_wind: f64,
    },
}

/// What the sensors and the power meter read of a state.
#[derive(Clone, Copy, Debug)]
struct Readings {
    /// ω_M as the speed sensor reads it [rad/s].
    speed: f64,
    /// The anemometer's reading [m/s].
    wind: f64,
    /// −ω_M m_M, true [W].
    power: f64,
    /// The power meter's reading [W].
    power_meas: f64,
}

impl Readings {
    /// What the controller and the monitor take of these readings at `time`.
    #[inline(always)]
    fn at(&self, time: f64, commanded: bool) -> PeriodReading {
        PeriodReading {
            time,
            commanded,
            generator_speed: self.speed,
            measured_wind_speed: self.wind,
            measured_power: self.power_meas,
        }
    }
}

/// The scenario's fault models for a plant that got a command before any sample (out of
/// protocol; kept out of line so that the per-period paths stay small).
#[cold]
#[inline(never)]
fn instantiate_cold(scenario: &FaultScenario, rated_torque: f64) -> TurbineFaults {
    scenario.instantiate(rated_torque, 0.0)
}
