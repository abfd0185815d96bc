//! The generator plant: drive train (6) with the non-ideal torque m_M = γ m_M,ref (1) and an
//! ideal pitch (A.2), integrated with fixed-step RK4 over nalgebra vectors.

use nalgebra::Vector2;

use crate::model::signals::{PitchMode, TorqueCommand};
use crate::model::turbine::Turbine;

crate::parameter_struct! {
    /// Parameters of the generator plant alone: the controller never sees γ.
    pub struct PlantParams {
        /// Torque deviation factor γ [1] of the generator: m_M = γ m_M,ref (1). γ < 1: the
        /// generator delivers less torque than asked for; γ > 1: more.
        gamma: f64 = 1.0,
    }
}

impl PlantParams {
    /// Checks γ: finite, > 0 and with a stable regime-II equilibrium on this turbine.
    pub fn validate(
        &self,
        turbine: &Turbine,
    ) -> Result<crate::model::turbine::OperatingPoint, crate::model::turbine::ModelError> {
        crate::params::require_positive("gamma", self.gamma)?;
        turbine.operating_point(self.gamma)
    }
}

/// The plant's state: generator speed and the electrical energy delivered so far.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantState {
    /// ω_M [rad/s].
    pub generator_speed: f64,
    /// ∫ −ω_M m_M dt \[J\] (electrical = mechanical, A.3).
    pub energy_j: f64,
}

/// What the plant reports after a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantOutput {
    /// m_M = γ m_M,ref [N m] applied during the step.
    pub machine_torque: f64,
    /// Electrical power −ω_M m_M at the end of the step \[W\].
    pub power: f64,
    /// Energy delivered during the step \[J\].
    pub energy_j: f64,
}

/// The right-hand side of (6) over one control period: wind, machine torque and pitch request
/// held, so that everything but ω_M is computed once per period (RK4 evaluates it four times).
#[derive(Clone, Copy, Debug)]
struct DriveTrainRhs<'a> {
    cp: crate::model::cp::CpAtPitch<'a>,
    /// λ / ω_M = r / (g_r v) (0 without wind).
    lambda_per_speed: f64,
    /// m_T / g_r per unit c_P/λ: ½ρπr³v² / g_r (0 without wind).
    torque_scale: f64,
    inv_inertia: f64,
    m_m: f64,
    pitch: PitchMode,
    rated_speed: f64,
}

impl DriveTrainRhs<'_> {
    /// d/dt of (ω_M, E) at `x`.
    #[inline]
    fn derivative(&self, x: &Vector2<f64>) -> Vector2<f64> {
        let w = x[0].max(0.0);
        if let PitchMode::Hold(_) = self.pitch {
            return Vector2::new(0.0, -w * self.m_m);
        }
        // λ is floored at 10⁻³ as in `Turbine::aero_torque`.
        let aero = if self.torque_scale > 0.0 {
            self.torque_scale
                * self
                    .cp
                    .cp_over_lambda((w * self.lambda_per_speed).max(1e-3))
        } else {
            0.0
        };
        let net = aero + self.m_m;
        let pinned = self.pitch == PitchMode::LimitRatedSpeed && w >= self.rated_speed && net > 0.0;
        let dw = if pinned { 0.0 } else { net * self.inv_inertia };
        Vector2::new(dw, -w * self.m_m)
    }
}

/// The drive train of one turbine with deviation factor γ.
#[derive(Clone, Debug)]
pub struct GammaPlant {
    turbine: Turbine,
    gamma: f64,
    substeps: usize,
}

impl GammaPlant {
    /// A plant with the turbine's parameters and deviation factor `gamma` (validated by the
    /// caller through [`crate::model::turbine::TurbineParams::validate`] or here: γ must be > 0).
    pub fn new(turbine: Turbine, gamma: f64) -> Self {
        let substeps = turbine.params().plant_substeps.max(1) as usize;
        GammaPlant {
            turbine,
            gamma,
            substeps,
        }
    }

    /// γ.
    pub fn gamma(&self) -> f64 {
        self.gamma
    }

    /// The turbine.
    pub fn turbine(&self) -> &Turbine {
        &self.turbine
    }

    /// m_M = γ m_M,ref, (1).
    #[inline]
    pub fn machine_torque(&self, torque_ref: f64) -> f64 {
        self.gamma * torque_ref
    }

    /// The net accelerating torque at β_opt, machine side: m_T/g_r + m_M.
    #[inline]
    fn net_torque_at_optimal_pitch(&self, generator_speed: f64, wind: f64, m_m: f64) -> f64 {
        let g = self.turbine.params().gear_ratio;
        let beta = self.turbine.mpp().beta_opt_deg;
        self.turbine.aero_torque(generator_speed / g, wind, beta) / g + m_m
    }

    /// The right-hand side of (6) for one control period's wind, torque and pitch request.
    #[inline]
    fn rhs(&self, m_m: f64, wind: f64, pitch: PitchMode) -> DriveTrainRhs<'_> {
        let t = &self.turbine;
        let p = t.params();
        let g = p.gear_ratio;
        let (lambda_per_speed, torque_scale) = if wind > 0.0 {
            // λ = r ω_M / (g_r v); m_T / g_r = ½ρπr³v² (c_P/λ) / g_r, as `Turbine::aero_torque`.
            (
                p.rotor_radius / (g * wind),
                t.half_rho_area() * p.rotor_radius * wind * wind / g,
            )
        } else {
            (0.0, 0.0)
        };
        DriveTrainRhs {
            cp: t.surface().at_pitch(t.mpp().beta_opt_deg),
            lambda_per_speed,
            torque_scale,
            inv_inertia: 1.0 / p.inertia,
            m_m,
            pitch,
            rated_speed: t.rated_generator_speed(),
        }
    }

    /// d/dt of (ω_M, E): (6), with the ideal pitch holding ω_M at ω_M,nom when asked and the
    /// wind would accelerate the rotor past it.
    #[inline]
    pub fn derivative(
        &self,
        x: &Vector2<f64>,
        m_m: f64,
        wind: f64,
        pitch: PitchMode,
    ) -> Vector2<f64> {
        self.rhs(m_m, wind, pitch).derivative(x)
    }

    /// Integrates one control period `dt` \[s\] with the command held (zero-order hold) and
    /// m_M = γ m_M,ref.
    pub fn step(
        &self,
        state: &mut PlantState,
        cmd: &TorqueCommand,
        wind: f64,
        dt: f64,
    ) -> PlantOutput {
        self.integrate(
            state,
            self.machine_torque(cmd.torque_ref),
            cmd.pitch,
            wind,
            dt,
        )
    }

    /// Integrates one control period `dt` \[s\] with the machine torque `m_m` [N m] held: the
    /// drive train alone, for a machine torque that deviates from γ m_M,ref in other ways too
    /// (the fault scenarios).
    pub fn integrate(
        &self,
        state: &mut PlantState,
        m_m: f64,
        pitch: PitchMode,
        wind: f64,
        dt: f64,
    ) -> PlantOutput {
        if let PitchMode::Hold(speed) = pitch {
            // The ideal pitch (and brake) holds the rotor; the torque reference is zero here.
            state.generator_speed = speed;
            let e = -speed * m_m * dt;
            state.energy_j += e;
            return PlantOutput {
                machine_torque: m_m,
                power: -speed * m_m,
                energy_j: e,
            };
        }
        let h = dt / self.substeps as f64;
        let w_nom = self.turbine.rated_generator_speed();
        let rhs = self.rhs(m_m, wind, pitch);
        let mut x = Vector2::new(state.generator_speed, 0.0);
        for _ in 0..self.substeps {
            let k1 = rhs.derivative(&x);
            let k2 = rhs.derivative(&(x + k1 * (h / 2.0)));
            let k3 = rhs.derivative(&(x + k2 * (h / 2.0)));
            let k4 = rhs.derivative(&(x + k3 * h));
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
            if pitch == PitchMode::LimitRatedSpeed && x[0] > w_nom {
                x[0] = w_nom;
            }
            // The rotor does not turn backwards.
            x[0] = x[0].max(0.0);
        }
        state.generator_speed = x[0];
        state.energy_j += x[1];
        PlantOutput {
            machine_torque: m_m,
            power: -x[0] * m_m,
            energy_j: x[1],
        }
    }

    /// Energy \[J\] of a sample held at a steady state for `duration` \[s\] under `cmd`: the
    /// steady-state method, −ω_M γ m_M,ref · duration. At the equilibria of
    /// [`GammaPlant::initial_state`] this is c*_P,γ p_W · duration in II and γ p_nom · duration in
    /// III, (11) and (15).
    pub fn steady_energy(&self, state: &PlantState, cmd: &TorqueCommand, duration: f64) -> f64 {
        -state.generator_speed * self.machine_torque(cmd.torque_ref) * duration
    }

    /// Whether the loop has settled: |dω_M/dt| · T_s ≤ tol · ω_M (with the command the
    /// controller will give at this state).
    pub fn is_settled(
        &self,
        state: &PlantState,
        cmd: &TorqueCommand,
        wind: f64,
        period: f64,
        tolerance: f64,
    ) -> bool {
        self.is_settled_for(
            state,
            self.machine_torque(cmd.torque_ref),
            cmd.pitch,
            wind,
            period,
            tolerance,
        )
    }

    /// As [`GammaPlant::is_settled`], for a machine torque `m_m` [N m] given directly.
    pub fn is_settled_for(
        &self,
        state: &PlantState,
        m_m: f64,
        pitch: PitchMode,
        wind: f64,
        period: f64,
        tolerance: f64,
    ) -> bool {
        let x = Vector2::new(state.generator_speed, 0.0);
        let d = self.derivative(&x, m_m, wind, pitch);
        let scale = state
            .generator_speed
            .max(1e-3 * self.turbine.rated_generator_speed());
        d[0].abs() * period <= tolerance * scale
    }

    /// The pitch angle β [°] the ideal pitch sets at this state: β_opt, or the angle that
    /// balances the torques at ω_M,nom when it holds the speed there.
    pub fn pitch_angle(&self, state: &PlantState, cmd: &TorqueCommand, wind: f64) -> f64 {
        self.pitch_angle_for(state, self.machine_torque(cmd.torque_ref), cmd.pitch, wind)
    }

    /// As [`GammaPlant::pitch_angle`], for a machine torque `m_m` [N m] given directly.
    pub fn pitch_angle_for(
        &self,
        state: &PlantState,
        m_m: f64,
        pitch: PitchMode,
        wind: f64,
    ) -> f64 {
        let t = &self.turbine;
        let beta_opt = t.mpp().beta_opt_deg;
        let w_nom = t.rated_generator_speed();
        if pitch != PitchMode::LimitRatedSpeed
            || state.generator_speed < w_nom * (1.0 - 1e-9)
            || self.net_torque_at_optimal_pitch(w_nom, wind, m_m) <= 0.0
        {
            return beta_opt;
        }
        let g = t.params().gear_ratio;
        let net = |beta: f64| t.aero_torque(w_nom / g, wind, beta) / g + m_m;
        let beta_max = t.params().pitch_max_deg;
        if net(beta_max) > 0.0 {
            return beta_max;
        }
        crate::model::cp::bisect(net, beta_opt, beta_max)
    }

    /// The steady state a sample starts from when no earlier state is known (at the start of a
    /// series and after a gap): the regime's equilibrium, ω_M = g_r λ*_γ v / r in II,
    /// ω_M,nom in III and IV, the MPPT speed in I.
    #[inline]
    pub fn initial_state(&self, wind: f64, lambda_star: f64) -> PlantState {
        use crate::model::regime::Regime;
        let t = &self.turbine;
        let p = t.params();
        let w = match t.regime(wind) {
            Regime::II => p.gear_ratio * lambda_star * wind / p.rotor_radius,
            Regime::III | Regime::IV => t.rated_generator_speed(),
            Regime::I => t.idle_generator_speed(),
        };
        PlantState {
            generator_speed: w,
            energy_j: 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_is_validated() {
        let t = Turbine::paper();
        for (g, msg) in [
            (0.0, "parameter `gamma` must be finite and > 0, got 0"),
            (
                f64::NAN,
                "parameter `gamma` must be finite and > 0, got NaN",
            ),
            (-1.0, "parameter `gamma` must be finite and > 0, got -1"),
        ] {
            let e = PlantParams { gamma: g }.validate(&t).unwrap_err();
            assert_eq!(e.to_string(), msg);
        }
        assert!(PlantParams { gamma: 3.0 }.validate(&t).is_err());
        assert!(PlantParams::default().validate(&t).is_ok());
    }
}
