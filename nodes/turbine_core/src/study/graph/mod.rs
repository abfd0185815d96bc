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
//!
//! One file per node kind — `plant.rs` ([`PlantCore`]), `controller.rs` ([`ControllerCore`]),
//! `monitor.rs` ([`MonitorCore`]); the messages they exchange are here.

mod controller;
mod monitor;
mod plant;

pub use controller::ControllerCore;
pub use monitor::{MonitorCore, SampleSummary};
pub use plant::PlantCore;

use crate::model::regime::Regime;
use crate::model::signals::PitchMode;
use crate::model::turbine::ModelError;
use crate::wind::turbulence::TurbulenceError;

/// A state's key: wind sample and control step.
pub type StateKey = (u64, u32);

/// A wind sample as the plant receives it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WindInput {
    /// Row of the series.
    pub sequence: u64,
    /// Simulated time at the start of the sample [Unix s].
    pub time: f64,
    /// Duration \[s\].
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
    /// −ω_M m_M \[W\].
    pub power: f64,
    /// The power meter's reading \[W\].
    pub measured_power: f64,
}

/// What the monitor takes of a settled steady-state sample (the fields of its `(n, 1)` state
/// that [`MonitorCore::state`] reads): [`PlantCore::steady_sample`] gives it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SettledSample {
    /// Simulated time at the end of the sample [Unix s].
    pub time: f64,
    /// ω_M as the speed sensor measures it [rad/s].
    pub generator_speed: f64,
    /// The reference of the settled law [N m].
    pub torque_setpoint: f64,
    /// The power meter's reading \[W\].
    pub measured_power: f64,
}

/// What the controller and the monitor take of a dynamic state (the fields of its
/// `GeneratorState` that [`ControllerCore::answer`] and [`MonitorCore::state`] read):
/// [`PlantCore::dynamic_sample`] gives one per control period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeriodReading {
    /// Simulated time [Unix s].
    pub time: f64,
    /// Whether the state ends a commanded control period.
    pub commanded: bool,
    /// ω_M as the speed sensor measures it [rad/s].
    pub generator_speed: f64,
    /// The anemometer's reading [m/s].
    pub measured_wind_speed: f64,
    /// The power meter's reading \[W\].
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
    /// ∫ −ω_M m_M dt \[J\].
    pub energy_j: f64,
    /// Duration \[s\].
    pub duration: f64,
    /// Control periods integrated (0 in steady-state).
    pub control_steps: u64,
    /// Simulated time skipped by fast-forward \[s\].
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
    /// A call that only the dynamic method's protocol has.
    #[error("{0} is the dynamic method's; this plant runs the steady-state one")]
    NotDynamic(&'static str),
    /// A call that only the steady-state method's protocol has.
    #[error("{0} is the steady-state method's; this plant runs the dynamic one")]
    NotSteadyState(&'static str),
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
