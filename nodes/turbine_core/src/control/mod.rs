//! The regime controller: classification by measured wind speed and the torque laws of each
//! regime, as small functions over an explicit controller record.
//!
//! Sign convention (the paper's): a generating machine torque is negative, `m_M < 0`.

pub mod compensation;

pub use compensation::Compensation;

use crate::model::regime::{Regime, Regime3Law};
use crate::model::signals::{Measurement, PitchMode, TorqueCommand};
use crate::model::turbine::Turbine;

/// The regime controller's parameters, fixed at start-up (the controller has no other state).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RegimeController {
    cut_in: f64,
    rated: f64,
    cut_out: f64,
    k_opt: f64,
    rated_torque: f64,
    rated_power: f64,
    rated_speed: f64,
    idle_speed: f64,
    /// λ below which the generator is off: argmax c_P/λ³, the left end of the stable branch.
    stall_lambda: f64,
    /// r_T / g_r: λ = (r_T / g_r) ω_M / v.
    radius_over_gear: f64,
    law: Regime3Law,
}

/// Above this fraction of ω_M,nom the regime-III law applies; below it the rotor is run up on
/// the MPPT curve (7) first, so that rated torque never brakes a slow rotor into stall.
pub const RATED_SPEED_FRACTION: f64 = 0.99;

/// MPPT law (7): `m_M,ref = −k*_P ω_M²`.
#[inline]
pub fn mppt_torque(k_opt: f64, generator_speed: f64) -> f64 {
    -k_opt * generator_speed * generator_speed
}

/// Constant-power law of Remark III.2: `m_M,ref = −p_T,nom / (g_r ω_T,meas)`, with
/// `g_r ω_T = ω_M`, limited to the rated torque at low speed so it stays finite.
#[inline]
pub fn constant_power_torque(rated_power: f64, generator_speed: f64, torque_limit: f64) -> f64 {
    if generator_speed > 0.0 {
        -(rated_power / generator_speed).min(torque_limit)
    } else {
        -torque_limit
    }
}

impl RegimeController {
    /// The controller for a turbine (its thresholds, k*, rated torque and law).
    pub fn new(turbine: &Turbine) -> Self {
        let p = turbine.params();
        RegimeController {
            cut_in: p.cut_in_wind_speed,
            rated: p.rated_wind_speed,
            cut_out: p.cut_out_wind_speed,
            k_opt: turbine.k_opt(),
            rated_torque: turbine.rated_generator_torque(),
            rated_power: turbine.rated_power(),
            rated_speed: turbine.rated_generator_speed(),
            idle_speed: turbine.idle_generator_speed(),
            stall_lambda: turbine.stable_branch_start(),
            radius_over_gear: p.rotor_radius / p.gear_ratio,
            law: turbine.regime3_law(),
        }
    }

    /// One control step: classify the measured wind, apply the regime's torque law.
    pub fn command(&self, m: &Measurement) -> TorqueCommand {
        let regime = Regime::classify(m.wind_speed, self.cut_in, self.rated, self.cut_out);
        let w = m.generator_speed;
        let (torque_ref, pitch) = match regime {
            Regime::I => (0.0, PitchMode::Hold(self.idle_speed)),
            Regime::IV => (0.0, PitchMode::Hold(self.rated_speed)),
            Regime::II => (self.run_up_torque(m), PitchMode::Optimal),
            Regime::III if w >= RATED_SPEED_FRACTION * self.rated_speed => {
                let t = match self.law {
                    Regime3Law::ConstantTorque => -self.rated_torque,
                    // Remark III.2 is written with ω_T,meas; g_r ω_T = ω_M.
                    Regime3Law::ConstantPower => {
                        constant_power_torque(self.rated_power, w, 2.0 * self.rated_torque)
                    }
                };
                (t, PitchMode::LimitRatedSpeed)
            }
            Regime::III => (self.run_up_torque(m), PitchMode::LimitRatedSpeed),
        };
        TorqueCommand {
            regime,
            torque_ref,
            pitch,
        }
    }

    /// The MPPT law (7), with the generator off while the measured tip-speed ratio is left of
    /// the stable branch (after a strong gust the law would otherwise brake the rotor to a
    /// standstill it cannot leave: c_P,2 gives no torque at λ → 0).
    fn run_up_torque(&self, m: &Measurement) -> f64 {
        let lambda = self.radius_over_gear * m.generator_speed / m.wind_speed;
        if lambda < self.stall_lambda {
            0.0
        } else {
            mppt_torque(self.k_opt, m.generator_speed)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::plant::{GammaPlant, PlantState};
    use crate::model::turbine::TurbineParams;

    #[test]
    fn half_open_intervals() {
        let c = |v| Regime::classify(v, 4.0, 11.0, 25.0);
        assert_eq!(c(0.0), Regime::I);
        assert_eq!(c(3.999), Regime::I);
        assert_eq!(c(4.0), Regime::II);
        assert_eq!(c(10.999), Regime::II);
        assert_eq!(c(11.0), Regime::III);
        assert_eq!(c(24.999), Regime::III);
        assert_eq!(c(25.0), Regime::IV);
        assert_eq!(c(60.0), Regime::IV);
    }

    #[test]
    fn torque_laws() {
        let t = Turbine::paper();
        let ctl = RegimeController::new(&t);
        let w = 1.2;
        let cmd = ctl.command(&Measurement {
            wind_speed: 8.0,
            generator_speed: w,
        });
        assert_eq!(cmd.regime, Regime::II);
        assert!((cmd.torque_ref + t.k_opt() * w * w).abs() < 1e-9);
        let cmd = ctl.command(&Measurement {
            wind_speed: 15.0,
            generator_speed: t.rated_generator_speed(),
        });
        assert_eq!(cmd.regime, Regime::III);
        assert_eq!(cmd.torque_ref, -t.rated_generator_torque());
        assert_eq!(cmd.pitch, PitchMode::LimitRatedSpeed);
        for (v, hold) in [
            (2.0, t.idle_generator_speed()),
            (30.0, t.rated_generator_speed()),
        ] {
            let cmd = ctl.command(&Measurement {
                wind_speed: v,
                generator_speed: 1.0,
            });
            assert_eq!(cmd.torque_ref, 0.0);
            assert_eq!(cmd.pitch, PitchMode::Hold(hold));
        }
        // Generator off left of the stable branch (λ = 40 · 0.5 / 8 = 2.5 < 4.02).
        let cmd = ctl.command(&Measurement {
            wind_speed: 8.0,
            generator_speed: 0.5,
        });
        assert_eq!(cmd.torque_ref, 0.0);
        // Regime III below rated speed: run up on the MPPT curve.
        let w = 0.9 * t.rated_generator_speed();
        let cmd = ctl.command(&Measurement {
            wind_speed: 12.0,
            generator_speed: w,
        });
        assert!((cmd.torque_ref + t.k_opt() * w * w).abs() < 1e-9);

        let p = TurbineParams {
            regime3_law: "constant-power".into(),
            ..Default::default()
        };
        let t = Turbine::new(p).unwrap();
        let ctl = RegimeController::new(&t);
        let w = t.rated_generator_speed() * 0.995;
        let cmd = ctl.command(&Measurement {
            wind_speed: 15.0,
            generator_speed: w,
        });
        assert!((cmd.torque_ref * w + t.rated_power()).abs() < 1e-6);
    }

    // The controller driving the drive train (here, not in `model::plant`, so that the model
    // never imports the control that builds on it).

    #[test]
    fn energy_is_integral_of_power_at_constant_speed() {
        // Pinned at rated speed in regime III: power is exactly γ p_nom.
        let t = Turbine::paper();
        let plant = GammaPlant::new(t.clone(), 0.8);
        let ctl = RegimeController::new(&t);
        let mut s = PlantState {
            generator_speed: t.rated_generator_speed(),
            energy_j: 0.0,
        };
        let cmd = ctl.command(&Measurement {
            wind_speed: 15.0,
            generator_speed: s.generator_speed,
        });
        assert_eq!(cmd.regime, Regime::III);
        let out = plant.step(&mut s, &cmd, 15.0, 1.0);
        assert!((out.power - 0.8 * t.rated_power()).abs() < 1e-6 * t.rated_power());
        assert!((out.energy_j - 0.8 * t.rated_power()).abs() < 1e-6 * t.rated_power());
        let beta = plant.pitch_angle(&s, &cmd, 15.0);
        assert!(beta > 0.0 && beta < 45.0, "{beta}");
        // The pitch angle balances the torques.
        let g = t.params().gear_ratio;
        let net = t.aero_torque(s.generator_speed / g, 15.0, beta) / g + out.machine_torque;
        assert!(net.abs() < 1e-3 * t.rated_generator_torque(), "{net}");
    }

    #[test]
    fn steady_energy_through_the_controller_equals_the_paper_formula() {
        let t = Turbine::paper();
        let ctl = RegimeController::new(&t);
        for g in [1.0, 0.9, 0.7, 1.2] {
            let plant = GammaPlant::new(t.clone(), g);
            let op = t.operating_point(g).unwrap();
            for i in 0..300 {
                let v = i as f64 * 0.1;
                let s = plant.initial_state(v, op.lambda_star);
                let cmd = ctl.command(&Measurement {
                    wind_speed: v,
                    generator_speed: s.generator_speed,
                });
                let e = plant.steady_energy(&s, &cmd, 600.0);
                let paper = t.steady_power(v, &op) * 600.0;
                assert!(
                    (e - paper).abs() <= 1e-12 * paper.abs().max(1.0),
                    "γ = {g}, v = {v}: {e} vs {paper}"
                );
            }
        }
    }

    #[test]
    fn zero_wind_and_standstill_give_no_nan() {
        let t = Turbine::paper();
        let plant = GammaPlant::new(t.clone(), 1.0);
        let ctl = RegimeController::new(&t);
        let mut s = PlantState {
            generator_speed: 0.0,
            energy_j: 0.0,
        };
        for v in [0.0, 5.0, 30.0] {
            let cmd = ctl.command(&Measurement {
                wind_speed: v,
                generator_speed: s.generator_speed,
            });
            plant.step(&mut s, &cmd, v, 1.0);
            assert!(s.generator_speed.is_finite() && s.energy_j.is_finite());
        }
    }
}
