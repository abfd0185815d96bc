//! Fault scenarios: the causes of torque deviation of Hackl & Schechner, Section II, seeded and
//! deterministic.
//!
//! The study's γ is one constant deviation factor, m_M = γ m_M,ref. A scenario adds what makes a
//! real drive train deviate in time: steps, ramps and offsets of the machine torque, the drift
//! of the permanent-magnet flux with the generator temperature, measurement errors of the
//! controller's inputs, and a lossy, delayed communication of the torque reference.
//!
//! # Scenario file
//!
//! ```yaml
//! seed: 1
//! torque:                          # m_M = γ · scale(t) · m_M,ref + offset(t), on top of the study's γ
//!   - at: 2014-05-01T00:00:00Z     # from this time on (default: the start of the data)
//!     scale: 0.9                   # a step of the scaling (ramp_s: N makes it a linear ramp over N s)
//!   - at: 2014-06-01T00:00:00Z
//!     offset_nm: -20000            # a torque offset [N m] (ramp_s allowed too)
//!   - temperature_coefficient_per_k: -0.001   # PM flux drift: factor 1 + c (T_gen − reference_c)
//!     reference_c: 20
//!     ambient: data/la_haute_borne_R80711_2014_ambient_c.csv   # or ambient_c: 15 (constant)
//!     rise_at_rated_k: 60          # generator temperature: first-order model driven by (m/m_nom)²
//!     time_constant_s: 3600
//! sensors:                         # measurement errors of the controller's inputs
//!   generator_speed: {gain: 1.0, bias: 0.0, noise_std: 0.0}
//!   wind_speed:      {gain: 1.0, bias: 0.0, noise_std: 0.0}
//!   electrical_power: {gain: 1.0, noise_std_pct: 1.0, bias_w: 0.0}
//! commands:                        # communication of the torque reference
//!   delay_steps: 0
//!   loss_probability: 0.0
//! ```
//!
//! Every section and every key is optional; what is left out is not faulty, except the power
//! meter, whose default is `noise_std_pct: 1.0` so that an estimate from measured power is never
//! trivially exact. [`FaultScenario::default`] is that "no scenario" case (seed 0). Unknown keys,
//! at any level, are errors. Times are ISO-8601 as in the wind files (`2014-05-01T00:00:00Z`,
//! no offset = UTC; a date alone is its midnight UTC) or Unix seconds; inside the program they are Unix seconds (`f64`). Every
//! time must lie within the wind data. Numbers must be finite (`.nan` and `.inf` are errors).
//!
//! ## Keys
//!
//! - `seed` (integer ≥ 0, default 0): seeds every random draw of the scenario.
//! - `torque`: a list; each entry is exactly one of three kinds (mixing their keys is an error):
//!   - a **scale** entry: `scale` (> 0), `at` (time, default the start of the data), `ramp_s`
//!     (≥ 0 s, default 0 = a step). The scaling starts at 1; from `at` on it is `scale`, reached
//!     linearly over `ramp_s` from the value it had at `at`.
//!   - an **offset** entry: `offset_nm` [N m], `at`, `ramp_s`: the same for an additive torque
//!     offset starting at 0. The offset acts only while the converter is active
//!     (m_M,ref ≠ 0: not in regimes I and IV). It is not clamped: a positive offset on a small
//!     generating torque makes the machine motor, as a real offset would.
//!   - a **thermal** entry (at most one): `temperature_coefficient_per_k` c [1/K],
//!     `reference_c` (default 20 °C), exactly one of `ambient` (a CSV file of ambient temperature
//!     [°C], 10-min, read like the wind files; a relative path is looked up next to the scenario
//!     file first, then in the current directory) and `ambient_c` (a constant [°C]),
//!     `rise_at_rated_k` (≥ 0 K, default 0), `time_constant_s` (> 0 s, default 3600). The
//!     scaling is multiplied by 1 + c (T_gen − reference_c) with T_gen = T_ambient(t) + rise,
//!     and d(rise)/dt = (rise_at_rated_k (m_M/m_M,nom)² − rise)/time_constant_s from rise = 0 at
//!     the start of the run. The ambient at t is the sample covering t (the last one at or
//!     before t); missing values hold the last valid one (before the first: the first valid).
//!
//!   Entries of one kind must be in time order of `at`.
//! - `sensors.generator_speed`, `sensors.wind_speed`: `gain` (> 0, default 1), `bias` (default 0),
//!   `noise_std` (≥ 0, default 0): reading = gain · true + bias + noise_std · N(0, 1);
//!   `stuck_from` (time): from then on the reading freezes at the last reading before it;
//!   `dropouts` (a list of `{at: TIME, duration_s: N}`): during [at, at + duration_s) the
//!   sensor holds its last reading, as a PLC holds the last value of a lost signal.
//! - `sensors.electrical_power` (the power meter): `gain` (> 0, default 1), `noise_std_pct`
//!   (≥ 0 % of the reading, 1σ, default 1.0), `bias_w` (default 0):
//!   reading = gain · true · (1 + noise_std_pct/100 · N(0, 1)) + bias_w.
//! - `commands.delay_steps` (integer ≥ 0, default 0): the converter applies the command sent
//!   that many control steps earlier (until that many have been sent, the oldest one it has);
//!   `commands.loss_probability` p (0 ≤ p < 1, default 0): each arriving command is lost with
//!   probability p and the converter keeps applying the last one it applied. Commands faults
//!   act in the dynamic method only: the steady-state method has no communication time scale.
//!
//! # Validation
//!
//! [`FaultScenario::validate`] checks the scenario against the data span, the turbine and the
//! study's γ values: every time within the data, the ambient file covering the data, and every
//! scaling the scenario can reach (the scale values, times the extremes of the thermal factor
//! over the ambient range and rise ∈ [0, rise_at_rated_k]) leaving γ · scale a stable
//! regime-II equilibrium of (10). Errors name the file, the key and the line:
//! `faults.yaml:7: torque[1].scale: must be finite and > 0, got -0.5` (list indices from 0).
//!
//! # Randomness
//!
//! Each noise source draws from its own [`rand_chacha::ChaCha8Rng`] stream, seeded from
//! `seed` alone: the speed sensor, the wind sensor, the power meter and the command loss (see
//! [`Stream`]). A draw is taken only when a reading is taken with noise (or a command arrives
//! with p > 0), so the numbers depend only on the scenario and the sequence of reads: the
//! in-process study and the ROS node graph get the same ones, and every turbine of a study sees
//! the same noise (common random numbers, so that γ differences are not masked by noise).

mod commands;
mod parse;
mod scenario;
mod sensors;
mod torque;
mod yaml;

#[cfg(test)]
mod tests;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use thiserror::Error;

pub use commands::CommandChannel;
pub use scenario::data_span;
pub use sensors::{PowerMeter, SensorModel};
pub use torque::{AmbientSeries, TorqueFaultModel};

/// Errors reading or validating a scenario.
#[derive(Debug, Error, PartialEq)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{path}: cannot read fault scenario: {message}")]
    Io {
        /// The file.
        path: String,
        /// The system's message.
        message: String,
    },
    /// The text is not valid YAML.
    #[error("{path}:{line}:{column}: invalid YAML: {message}")]
    Syntax {
        /// The file.
        path: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The parser's message.
        message: String,
    },
    /// A key or its value is wrong.
    #[error("{path}:{line}: {key}: {message}")]
    Key {
        /// The file.
        path: String,
        /// 1-based line (0 for a scenario not read from a file).
        line: usize,
        /// The key's path, e.g. `torque[1].scale` or `sensors.wind_speed.gain`.
        key: String,
        /// What is wrong, with the value.
        message: String,
    },
}

/// A time step or ramp of the torque scaling or offset.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    /// From this time on [Unix s]; `None` = the start of the data.
    pub at: Option<f64>,
    /// The value reached (a scale \[1\] or an offset [N m]).
    pub value: f64,
    /// Duration of the linear ramp to it \[s\]; 0 = a step.
    pub ramp_s: f64,
}

/// Where the ambient temperature comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum Ambient {
    /// A constant [°C].
    Constant(f64),
    /// A measured series.
    Series(std::sync::Arc<AmbientSeries>),
}

/// The PM flux drift with the generator temperature.
#[derive(Clone, Debug, PartialEq)]
pub struct ThermalDrift {
    /// c [1/K] of the factor 1 + c (T_gen − reference_c).
    pub coefficient_per_k: f64,
    /// The temperature at which the factor is 1 [°C].
    pub reference_c: f64,
    /// The ambient temperature.
    pub ambient: Ambient,
    /// Steady temperature rise at rated torque \[K\].
    pub rise_at_rated_k: f64,
    /// Thermal time constant \[s\].
    pub time_constant_s: f64,
}

/// One entry of the `torque` list.
#[derive(Clone, Debug, PartialEq)]
pub enum TorqueEntry {
    /// A step or ramp of the scaling.
    Scale(Step),
    /// A step or ramp of the offset [N m].
    Offset(Step),
    /// The thermal drift.
    Thermal(ThermalDrift),
}

/// A time interval during which a sensor holds its last reading.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dropout {
    /// Start [Unix s].
    pub at: f64,
    /// Duration \[s\].
    pub duration_s: f64,
}

/// The errors of a speed or wind sensor.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorError {
    /// Gain \[1\].
    pub gain: f64,
    /// Bias, in the measured unit.
    pub bias: f64,
    /// Standard deviation of white Gaussian noise, in the measured unit.
    pub noise_std: f64,
    /// From this time on [Unix s] the reading freezes.
    pub stuck_from: Option<f64>,
    /// Intervals of hold-last-value.
    pub dropouts: Vec<Dropout>,
}

impl Default for SensorError {
    fn default() -> Self {
        SensorError {
            gain: 1.0,
            bias: 0.0,
            noise_std: 0.0,
            stuck_from: None,
            dropouts: Vec::new(),
        }
    }
}

impl SensorError {
    /// Whether this sensor reads the true value.
    pub fn is_ideal(&self) -> bool {
        self.gain == 1.0
            && self.bias == 0.0
            && self.noise_std == 0.0
            && self.stuck_from.is_none()
            && self.dropouts.is_empty()
    }
}

/// The errors of the electrical power meter.
#[derive(Clone, Debug, PartialEq)]
pub struct PowerMeterError {
    /// Gain \[1\].
    pub gain: f64,
    /// Standard deviation of the relative noise [% of the reading].
    pub noise_std_pct: f64,
    /// Bias \[W\].
    pub bias_w: f64,
}

impl Default for PowerMeterError {
    /// 1 % noise: a power meter is never exact.
    fn default() -> Self {
        PowerMeterError {
            gain: 1.0,
            noise_std_pct: 1.0,
            bias_w: 0.0,
        }
    }
}

/// The `sensors` section.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SensorFaults {
    /// The generator speed sensor [rad/s].
    pub generator_speed: SensorError,
    /// The nacelle anemometer [m/s].
    pub wind_speed: SensorError,
    /// The power meter \[W\].
    pub electrical_power: PowerMeterError,
}

/// The `commands` section.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CommandFaults {
    /// Delay of the torque reference [control steps].
    pub delay_steps: usize,
    /// Probability that a command is lost.
    pub loss_probability: f64,
}

/// A fault scenario: what the file says, with the lines its keys came from.
#[derive(Clone, Debug, PartialEq)]
pub struct FaultScenario {
    /// The file it came from, as shown in messages.
    pub name: String,
    /// The seed of every random draw.
    pub seed: u64,
    /// The `torque` entries, in file order.
    pub torque: Vec<TorqueEntry>,
    /// The `sensors` section.
    pub sensors: SensorFaults,
    /// The `commands` section.
    pub commands: CommandFaults,
    /// Key path → 1-based line, for messages.
    lines: std::collections::BTreeMap<String, usize>,
}

impl Default for FaultScenario {
    /// No scenario: no fault but the power meter's 1 % noise, seed 0.
    fn default() -> Self {
        FaultScenario {
            name: "(no fault scenario)".into(),
            seed: 0,
            torque: Vec::new(),
            sensors: SensorFaults::default(),
            commands: CommandFaults::default(),
            lines: Default::default(),
        }
    }
}

/// The random streams of a scenario, one per noise source.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stream {
    /// The generator speed sensor.
    GeneratorSpeed = 1,
    /// The wind speed sensor.
    WindSpeed = 2,
    /// The power meter.
    ElectricalPower = 3,
    /// The command loss.
    CommandLoss = 4,
}

/// The generator of one stream: ChaCha8 seeded from the scenario seed, on the stream's own
/// ChaCha stream (so the sources are independent and adding one does not shift the others).
pub fn stream_rng(seed: u64, stream: Stream) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream as u64);
    rng
}

/// One turbine's faults: its torque model, sensors, power meter and command channel.
#[derive(Clone, Debug)]
pub struct TurbineFaults {
    /// m_M from m_M,ref.
    pub torque: TorqueFaultModel,
    /// The generator speed sensor.
    pub generator_speed: SensorModel,
    /// The wind speed sensor.
    pub wind_speed: SensorModel,
    /// The power meter.
    pub power_meter: PowerMeter,
    /// The torque reference's way to the converter.
    pub commands: CommandChannel,
}

impl FaultScenario {
    /// Whether the machine torque is exactly γ m_M,ref (no `torque` entries).
    pub fn is_fault_free_torque(&self) -> bool {
        self.torque.is_empty()
    }

    /// Whether the speed and wind sensors read the true values (the power meter aside).
    pub fn is_fault_free_sensors(&self) -> bool {
        self.sensors.generator_speed.is_ideal() && self.sensors.wind_speed.is_ideal()
    }

    /// Whether every command arrives at once.
    pub fn is_fault_free_commands(&self) -> bool {
        self.commands.delay_steps == 0 && self.commands.loss_probability == 0.0
    }

    /// Whether nothing but the power meter deviates: m_M = γ m_M,ref, the controller reads
    /// the true speed and wind, every command arrives. Such a loop settles (fast-forward stays
    /// sound) and the steady-state method's closed form (10) holds.
    pub fn is_static(&self) -> bool {
        self.is_fault_free_torque() && self.is_fault_free_sensors() && self.is_fault_free_commands()
    }

    /// The thermal entry, if any.
    pub fn thermal(&self) -> Option<&ThermalDrift> {
        self.torque.iter().find_map(|e| match e {
            TorqueEntry::Thermal(t) => Some(t),
            _ => None,
        })
    }

    /// One turbine's fault models, fresh (thermal rise 0, empty command queue, random streams
    /// at their start). `rated_torque` is m_M,nom [N m] (a magnitude, see
    /// [`Turbine::rated_generator_torque`](crate::Turbine::rated_generator_torque)); `start_s`
    /// is the start of the data [Unix s], where entries without `at` begin.
    pub fn instantiate(&self, rated_torque: f64, start_s: f64) -> TurbineFaults {
        TurbineFaults {
            torque: TorqueFaultModel::new(&self.torque, rated_torque, start_s),
            generator_speed: SensorModel::new(
                &self.sensors.generator_speed,
                stream_rng(self.seed, Stream::GeneratorSpeed),
            ),
            wind_speed: SensorModel::new(
                &self.sensors.wind_speed,
                stream_rng(self.seed, Stream::WindSpeed),
            ),
            power_meter: PowerMeter::new(
                &self.sensors.electrical_power,
                stream_rng(self.seed, Stream::ElectricalPower),
            ),
            commands: CommandChannel::new(
                &self.commands,
                stream_rng(self.seed, Stream::CommandLoss),
            ),
        }
    }
}

/// A scenario time [Unix s] as messages show it (ISO-8601 UTC, to the millisecond).
fn show_time(t: f64) -> String {
    crate::wind::format_time((t * 1000.0).round() as i64)
}
