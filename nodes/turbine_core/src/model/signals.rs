//! The signals between the regime controller and the plant: what the controller measures and
//! the command it gives for one control period.
//!
//! Sign convention (the paper's): a generating machine torque is negative, `m_M < 0`.

use serde::Serialize;

use crate::model::regime::Regime;

/// What the pitch system is asked to do. The pitch itself is ideal (A.2) and lives in the plant.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum PitchMode {
    /// Hold β_opt (regime II).
    Optimal,
    /// Pitch so that ω_M does not exceed ω_M,nom (regime III).
    LimitRatedSpeed,
    /// Standstill or idling (regimes I and IV): no torque, the rotor held at this generator
    /// speed [rad/s].
    Hold(f64),
}

/// What the controller measures.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement {
    /// Measured wind speed v_W,meas [m/s].
    pub wind_speed: f64,
    /// Measured generator speed ω_M,meas [rad/s].
    pub generator_speed: f64,
}

/// The controller's output for one control period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TorqueCommand {
    /// The regime the measured wind speed falls in.
    pub regime: Regime,
    /// m_M,ref [N m], negative while generating.
    pub torque_ref: f64,
    /// The pitch request.
    pub pitch: PitchMode,
}
