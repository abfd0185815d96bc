//! Fault compensation (the paper's Section V counter-measure, issue §3): the controller divides
//! its torque reference by the torque monitor's estimate γ̂, so that m_M = γ m_M,ref/γ̂ ≈ the
//! torque it meant, within the converter's current limit `max_torque_pu · m_M,nom`. The
//! controller still never knows γ: only the estimate.

use crate::model::signals::TorqueCommand;
use crate::model::turbine::Turbine;

/// Below this an estimate is not believed (a monitor that has lost its way must not make the
/// controller ask for the limit everywhere).
pub const MIN_BELIEVED_GAMMA_HAT: f64 = 0.2;

/// The compensation's parameters: the torque limit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Compensation {
    torque_limit: f64,
}

impl Compensation {
    /// The compensation of a turbine: its limit is `max_torque_pu · m_M,nom`.
    pub fn new(turbine: &Turbine) -> Self {
        Compensation {
            torque_limit: turbine.params().max_torque_pu * turbine.rated_generator_torque(),
        }
    }

    /// The converter's limit [N m].
    pub fn torque_limit(&self) -> f64 {
        self.torque_limit
    }

    /// The compensated command and the factor applied to the law (1/γ̂; 1 for an estimate
    /// that is not finite or below [`MIN_BELIEVED_GAMMA_HAT`]). The reference is limited to
    /// the converter's limit (its sign kept).
    pub fn apply(&self, cmd: TorqueCommand, gamma_hat: f64) -> (TorqueCommand, f64) {
        let scale = if gamma_hat.is_finite() && gamma_hat >= MIN_BELIEVED_GAMMA_HAT {
            1.0 / gamma_hat
        } else {
            1.0
        };
        let torque_ref = (cmd.torque_ref * scale).clamp(-self.torque_limit, self.torque_limit);
        (TorqueCommand { torque_ref, ..cmd }, scale)
    }

    /// Whether a reference is at the limit.
    pub fn at_limit(&self, torque_ref: f64) -> bool {
        torque_ref.abs() >= self.torque_limit * (1.0 - 1e-9)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::regime::Regime;
    use crate::model::signals::PitchMode;

    #[test]
    fn divides_by_the_estimate_within_the_limit() {
        let t = Turbine::paper();
        let c = Compensation::new(&t);
        let m_nom = t.rated_generator_torque();
        let cmd = TorqueCommand {
            regime: Regime::II,
            torque_ref: -0.5 * m_nom,
            pitch: PitchMode::Optimal,
        };
        let (out, scale) = c.apply(cmd, 0.8);
        assert!((out.torque_ref + 0.625 * m_nom).abs() < 1e-9 * m_nom);
        assert_eq!(scale, 1.25);
        assert!(!c.at_limit(out.torque_ref));
        // Rated torque at γ̂ = 0.8 asks 1.25 m_nom: limited to 1.1 m_nom.
        let (out, _) = c.apply(
            TorqueCommand {
                torque_ref: -m_nom,
                ..cmd
            },
            0.8,
        );
        assert!((out.torque_ref + 1.1 * m_nom).abs() < 1e-6);
        assert!(c.at_limit(out.torque_ref));
        // Unbelievable estimates change nothing.
        for g in [f64::NAN, 0.0, -1.0, 0.1] {
            assert_eq!(c.apply(cmd, g), (cmd, 1.0));
        }
    }
}
