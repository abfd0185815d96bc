//! The regime controller's object.

use crate::control::{Compensation, RegimeController};
use crate::model::signals::{Measurement, TorqueCommand};
use crate::model::turbine::Turbine;
use crate::study::graph::StateOut;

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
        self.answer_measurement(
            &Measurement {
                wind_speed: state.measured_wind_speed,
                generator_speed: state.generator_speed,
            },
            gamma_hat,
        )
    }

    /// As [`ControllerCore::answer`], for what the sensors read.
    #[inline]
    pub fn answer_measurement(&self, m: &Measurement, gamma_hat: f64) -> (TorqueCommand, f64) {
        let cmd = self.controller.command(m);
        match &self.compensation {
            Some(c) => c.apply(cmd, gamma_hat),
            None => (cmd, 1.0),
        }
    }
}
