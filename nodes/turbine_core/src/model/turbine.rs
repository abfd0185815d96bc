//! The turbine model: parameters, wind and turbine power and torque (3)–(5), the maximum power
//! point and the γ-shifted equilibria of (10).

use std::path::Path;

use thiserror::Error;

use crate::model::cp::{CpError, CpSurface, CpTable, Mpp, bisect, find_mpp, golden_max};
use crate::model::regime::{Regime, Regime3Law};
use crate::params::{ParamError, require_non_negative, require_positive};

crate::parameter_struct! {
    /// Turbine, controller, plant and tariff parameters: one struct that is the defaults, the
    /// ROS 2 parameters of every node and their documentation. The defaults reproduce the paper
    /// (Table I; `model.md`).
    pub struct TurbineParams {
        /// Rotor radius r_T [m] (Table I).
        rotor_radius: f64 = 40.0,
        /// Air density ρ [kg/m³] (Table I).
        air_density: f64 = 1.293,
        /// Gear ratio g_r [1], ω_M = g_r ω_T (Table I).
        gear_ratio: f64 = 1.0,
        /// Total drive-train inertia Θ [kg m²], machine side. Not given by the paper: the NREL
        /// 5-MW rotor and generator inertia scaled by r⁵ to r = 40 m. Only transients depend on it.
        inertia: f64 = 4.5e6,
        /// Cut-in wind speed [m/s]: regime II starts here, (16)–(17).
        cut_in_wind_speed: f64 = 4.0,
        /// Nominal wind speed v_nom [m/s]: regime III starts here, (17)–(18).
        rated_wind_speed: f64 = 11.0,
        /// Cut-out wind speed [m/s]: regime IV starts here, (18)–(19).
        cut_out_wind_speed: f64 = 25.0,
        /// Nominal turbine power p_T,nom [W] (the paper's "2 MW WTS").
        rated_power: f64 = 2.0e6,
        /// If true, p_T,nom = c*_P,opt · p_W(v_nom) (1.9083 MW by default: no power jump at
        /// v_nom) instead of `rated_power`.
        rated_power_from_cp: bool = false,
        /// Feed-in tariff [€/kWh] (Table I).
        tariff_eur_per_kwh: f64 = 0.08,
        /// c_P(λ, β) surface: empty for the paper's c_P,2 (Slootweg 2003), else the path of a
        /// table (ROSCO Cp_Ct_Cq.txt, or a matrix with rows λ and columns β).
        cp_table: String = String::new(),
        /// Lowest pitch angle [°], where the search for β_opt starts.
        pitch_min_deg: f64 = 0.0,
        /// Highest pitch angle [°] the search for β_opt and the ideal pitch may use.
        pitch_max_deg: f64 = 45.0,
        /// Regime-III torque law: `constant-torque` (14) or `constant-power` (Remark III.2).
        regime3_law: String = "constant-torque".to_string(),
        /// Controller period T_s [s] (dynamic method); the reference is held in between.
        control_period: f64 = 1.0,
        /// RK4 sub-steps of the plant per control period (dynamic method). One is enough at
        /// T_s = 1 s: the drive train's time constant is 8 s or more (two change the year's
        /// energy by less than 10⁻⁶).
        plant_substeps: i64 = 1,
        /// Skip to the next wind change once the loop has settled (dynamic method).
        fast_forward: bool = true,
        /// Settling tolerance of the fast-forward: relative change of ω_M over one control
        /// period, and relative torque imbalance.
        fast_forward_tolerance: f64 = 1e-6,
        /// The converter's current limit as a torque [1, relative to the rated generator
        /// torque]: a compensating controller (`compensate`) never asks for more than
        /// `max_torque_pu · m_M,nom`.
        max_torque_pu: f64 = 1.1,
    }
}

impl TurbineParams {
    /// Checks every parameter once, with a message naming the first one that is wrong.
    pub fn validate(&self) -> Result<(), ParamError> {
        require_positive("rotor_radius", self.rotor_radius)?;
        require_positive("air_density", self.air_density)?;
        require_positive("gear_ratio", self.gear_ratio)?;
        require_positive("inertia", self.inertia)?;
        require_non_negative("cut_in_wind_speed", self.cut_in_wind_speed)?;
        require_positive("rated_wind_speed", self.rated_wind_speed)?;
        require_positive("cut_out_wind_speed", self.cut_out_wind_speed)?;
        if !(self.cut_in_wind_speed < self.rated_wind_speed) {
            return Err(ParamError::invalid(
                "rated_wind_speed",
                format!(
                    "must be greater than cut_in_wind_speed ({})",
                    self.cut_in_wind_speed
                ),
                self.rated_wind_speed,
            ));
        }
        if !(self.rated_wind_speed < self.cut_out_wind_speed) {
            return Err(ParamError::invalid(
                "cut_out_wind_speed",
                format!(
                    "must be greater than rated_wind_speed ({})",
                    self.rated_wind_speed
                ),
                self.cut_out_wind_speed,
            ));
        }
        require_positive("rated_power", self.rated_power)?;
        require_non_negative("tariff_eur_per_kwh", self.tariff_eur_per_kwh)?;
        crate::params::require_finite("pitch_min_deg", self.pitch_min_deg)?;
        crate::params::require_finite("pitch_max_deg", self.pitch_max_deg)?;
        if !(self.pitch_min_deg <= self.pitch_max_deg) {
            return Err(ParamError::invalid(
                "pitch_max_deg",
                format!("must be >= pitch_min_deg ({})", self.pitch_min_deg),
                self.pitch_max_deg,
            ));
        }
        Regime3Law::parse(&self.regime3_law)?;
        require_positive("control_period", self.control_period)?;
        if self.plant_substeps < 1 || self.plant_substeps > 10_000 {
            return Err(ParamError::invalid(
                "plant_substeps",
                "must be between 1 and 10000",
                self.plant_substeps,
            ));
        }
        require_positive("fast_forward_tolerance", self.fast_forward_tolerance)?;
        crate::params::require_finite("max_torque_pu", self.max_torque_pu)?;
        if !(self.max_torque_pu >= 1.0) {
            return Err(ParamError::invalid(
                "max_torque_pu",
                "must be >= 1 (below the rated torque regime III could not be held)",
                self.max_torque_pu,
            ));
        }
        Ok(())
    }
}

/// Errors building the model or asking it for an equilibrium.
#[derive(Debug, Error, PartialEq)]
pub enum ModelError {
    /// A parameter is invalid.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// The c_P table could not be loaded.
    #[error(transparent)]
    Cp(#[from] CpError),
    /// γ exceeds the largest value for which (10) has a stable equilibrium.
    #[error(
        "gamma = {gamma} has no stable regime-II equilibrium: (10) is solvable only for 0 < gamma <= gamma_max = {gamma_max:.4}"
    )]
    GammaAboveMax {
        /// The requested γ.
        gamma: f64,
        /// γ_max of this surface.
        gamma_max: f64,
    },
    /// (10) has no root on the surface's λ range (small γ on a short table).
    #[error(
        "gamma = {gamma}: c_P/λ³ stays above γ·c*/λ*³ up to λ = {lambda_max}; the c_P surface is too short for this gamma"
    )]
    NoEquilibrium {
        /// The requested γ.
        gamma: f64,
        /// End of the surface's λ range.
        lambda_max: f64,
    },
    /// The surface has no positive maximum.
    #[error("the c_P surface has no positive maximum (c*_opt = {cp_opt})")]
    NoMpp {
        /// The maximum found.
        cp_opt: f64,
    },
}

/// The steady operating point of the MPPT loop (6)+(7) with m_M = γ m_M,ref: the stable root of
/// (10).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct OperatingPoint {
    /// γ.
    pub gamma: f64,
    /// λ*_γ \[1\].
    pub lambda_star: f64,
    /// c*_P,γ = c_P(λ*_γ, β_opt) \[1\].
    pub cp_star: f64,
}

/// The validated turbine: parameters, c_P surface and the derived constants.
#[derive(Clone, Debug)]
pub struct Turbine {
    params: TurbineParams,
    surface: CpSurface,
    mpp: Mpp,
    regime3_law: Regime3Law,
    rated_power: f64,
    /// ω_T,nom [rad/s].
    omega_t_nom: f64,
    /// λ where c_P/λ³ is largest (left end of the stable branch).
    lambda_gmax: f64,
    /// ½ρπr².
    half_rho_area: f64,
}

impl Turbine {
    /// Validates the parameters, loads the c_P surface they name and derives the constants.
    pub fn new(params: TurbineParams) -> Result<Self, ModelError> {
        params.validate()?;
        let surface = if params.cp_table.is_empty() {
            CpSurface::Slootweg2003
        } else {
            CpSurface::Table(CpTable::read(Path::new(&params.cp_table))?)
        };
        Self::with_surface(params, surface)
    }

    /// As [`Turbine::new`], with a surface given directly (`cp_table` is ignored).
    pub fn with_surface(params: TurbineParams, surface: CpSurface) -> Result<Self, ModelError> {
        params.validate()?;
        let mpp = find_mpp(&surface, params.pitch_min_deg, params.pitch_max_deg);
        if !(mpp.cp_opt > 0.0) {
            return Err(ModelError::NoMpp { cp_opt: mpp.cp_opt });
        }
        let half_rho_area =
            0.5 * params.air_density * std::f64::consts::PI * params.rotor_radius.powi(2);
        let rated_power = if params.rated_power_from_cp {
            mpp.cp_opt * half_rho_area * params.rated_wind_speed.powi(3)
        } else {
            params.rated_power
        };
        let omega_t_nom = mpp.lambda_opt * params.rated_wind_speed / params.rotor_radius;
        let (l0, _) = surface.lambda_range();
        let beta = mpp.beta_opt_deg;
        let lambda_gmax = golden_max(|l| surface.cp(l, beta) / l.powi(3), l0, mpp.lambda_opt);
        Ok(Turbine {
            regime3_law: Regime3Law::parse(&params.regime3_law)?,
            params,
            surface,
            mpp,
            rated_power,
            omega_t_nom,
            lambda_gmax,
            half_rho_area,
        })
    }

    /// The paper's turbine with default parameters.
    pub fn paper() -> Self {
        Self::new(TurbineParams::default()).expect("the default parameters are valid")
    }

    /// The parameters.
    pub fn params(&self) -> &TurbineParams {
        &self.params
    }

    /// ½ρπr² [kg/m].
    #[inline]
    pub fn half_rho_area(&self) -> f64 {
        self.half_rho_area
    }

    /// The c_P surface.
    pub fn surface(&self) -> &CpSurface {
        &self.surface
    }

    /// The maximum power point.
    pub fn mpp(&self) -> Mpp {
        self.mpp
    }

    /// The regime-III torque law.
    pub fn regime3_law(&self) -> Regime3Law {
        self.regime3_law
    }

    /// p_T,nom \[W\].
    pub fn rated_power(&self) -> f64 {
        self.rated_power
    }

    /// ω_T,nom = λ*_opt v_nom / r_T [rad/s].
    pub fn rated_rotor_speed(&self) -> f64 {
        self.omega_t_nom
    }

    /// ω_M,nom = g_r ω_T,nom [rad/s].
    pub fn rated_generator_speed(&self) -> f64 {
        self.params.gear_ratio * self.omega_t_nom
    }

    /// Idle generator speed [rad/s] in regime I: the MPPT speed at cut-in, g_r λ*_opt v_cut-in / r.
    pub fn idle_generator_speed(&self) -> f64 {
        let p = &self.params;
        p.gear_ratio * self.mpp.lambda_opt * p.cut_in_wind_speed / p.rotor_radius
    }

    /// argmax c_P(λ, β_opt)/λ³: the left end of the stable branch of (10); left of it the MPPT
    /// loop is unstable.
    pub fn stable_branch_start(&self) -> f64 {
        self.lambda_gmax
    }

    /// m_M,nom = p_T,nom / ω_M,nom [N m] (a magnitude; the reference is −m_M,nom), (12).
    pub fn rated_generator_torque(&self) -> f64 {
        self.rated_power / self.rated_generator_speed()
    }

    /// k*_P = ½ ρ π r⁵ c*_opt / (g_r³ λ*³) of the MPPT law (7) [N m s²].
    pub fn k_opt(&self) -> f64 {
        let p = &self.params;
        self.half_rho_area * p.rotor_radius.powi(3) * self.mpp.cp_opt
            / (p.gear_ratio.powi(3) * self.mpp.lambda_opt.powi(3))
    }

    /// Wind power p_W = ½ ρ π r² v³ \[W\], (3).
    #[inline]
    pub fn wind_power(&self, wind_speed: f64) -> f64 {
        self.half_rho_area * wind_speed * wind_speed * wind_speed
    }

    /// c_P(λ, β).
    #[inline]
    pub fn cp(&self, lambda: f64, beta_deg: f64) -> f64 {
        self.surface.cp(lambda, beta_deg)
    }

    /// Tip-speed ratio λ = r ω_T / v; 0 for no wind.
    #[inline]
    pub fn tip_speed_ratio(&self, rotor_speed: f64, wind_speed: f64) -> f64 {
        if wind_speed > 0.0 {
            self.params.rotor_radius * rotor_speed / wind_speed
        } else {
            0.0
        }
    }

    /// Aerodynamic torque m_T [N m], (5), written as ½ρπr³v² c_P/λ so that it stays finite at
    /// ω_T = 0 (λ is floored at 10⁻³; (5) itself would give a meaningless zero there).
    #[inline]
    pub fn aero_torque(&self, rotor_speed: f64, wind_speed: f64, beta_deg: f64) -> f64 {
        if !(wind_speed > 0.0) {
            return 0.0;
        }
        let lambda = self.tip_speed_ratio(rotor_speed, wind_speed).max(1e-3);
        self.half_rho_area
            * self.params.rotor_radius
            * wind_speed
            * wind_speed
            * self.surface.cp(lambda, beta_deg)
            / lambda
    }

    /// Turbine power p_T = c_P p_W \[W\], (4).
    pub fn aero_power(&self, rotor_speed: f64, wind_speed: f64, beta_deg: f64) -> f64 {
        let lambda = self.tip_speed_ratio(rotor_speed, wind_speed);
        self.surface.cp(lambda, beta_deg) * self.wind_power(wind_speed)
    }

    /// The regime of a measured wind speed, half-open as in (16)–(19).
    #[inline]
    pub fn regime(&self, wind_speed: f64) -> Regime {
        Regime::classify(
            wind_speed,
            self.params.cut_in_wind_speed,
            self.params.rated_wind_speed,
            self.params.cut_out_wind_speed,
        )
    }

    /// c_P(λ, β_opt)/λ³, the quantity compared in (10).
    fn cp_over_lambda3(&self, lambda: f64) -> f64 {
        self.surface.cp(lambda, self.mpp.beta_opt_deg) / (lambda * lambda * lambda)
    }

    /// γ_max: the largest γ for which (10) has a stable root.
    pub fn gamma_max(&self) -> f64 {
        self.cp_over_lambda3(self.lambda_gmax) / self.cp_over_lambda3(self.mpp.lambda_opt)
    }

    /// Solves (10) on the stable branch (where c_P/λ³ falls with λ): right of λ*_opt for γ < 1,
    /// between argmax(c_P/λ³) and λ*_opt for γ > 1.
    pub fn operating_point(&self, gamma: f64) -> Result<OperatingPoint, ModelError> {
        require_positive("gamma", gamma)?;
        let lopt = self.mpp.lambda_opt;
        let target = gamma * self.cp_over_lambda3(lopt);
        let residual = |l: f64| self.cp_over_lambda3(l) - target;
        let lambda_star = if gamma == 1.0 {
            lopt
        } else if gamma < 1.0 {
            let (_, lmax) = self.surface.lambda_range();
            let step = 0.01;
            let mut a = lopt;
            loop {
                let b = (a + step).min(lmax);
                if residual(b) <= 0.0 {
                    break bisect(residual, a, b);
                }
                if b >= lmax {
                    return Err(ModelError::NoEquilibrium {
                        gamma,
                        lambda_max: lmax,
                    });
                }
                a = b;
            }
        } else {
            let gamma_max = self.gamma_max();
            if gamma > gamma_max {
                return Err(ModelError::GammaAboveMax { gamma, gamma_max });
            }
            // c_P/λ³ rises monotonically from λ*_opt down to its maximum on a smooth surface;
            // step down so that a bumpy table still gives the root nearest λ*_opt.
            let step = 0.01;
            let mut b = lopt;
            loop {
                let a = (b - step).max(self.lambda_gmax);
                if residual(a) >= 0.0 {
                    break bisect(residual, a, b);
                }
                if a <= self.lambda_gmax {
                    break self.lambda_gmax;
                }
                b = a;
            }
        };
        Ok(OperatingPoint {
            gamma,
            lambda_star,
            cp_star: self.surface.cp(lambda_star, self.mpp.beta_opt_deg),
        })
    }

    /// Steady-state turbine power \[W\] of a sample with wind speed `wind_speed` for the operating
    /// point `op`: 0 in I and IV, c*_P,γ p_W in II (11), γ p_T,nom in III (15).
    pub fn steady_power(&self, wind_speed: f64, op: &OperatingPoint) -> f64 {
        match self.regime(wind_speed) {
            Regime::I | Regime::IV => 0.0,
            Regime::II => op.cp_star * self.wind_power(wind_speed),
            Regime::III => op.gamma * self.rated_power,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_one() {
        let t = Turbine::paper();
        assert!((t.mpp().lambda_opt - 6.9077).abs() < 1e-3);
        for (g, cp, lam) in [
            (1.0, 0.441, 6.9077),
            (0.9, 0.439, 7.1448),
            (0.8, 0.433, 7.3975),
            (0.7, 0.423, 7.6697),
        ] {
            let op = t.operating_point(g).unwrap();
            assert_eq!(format!("{:.3}", op.cp_star), format!("{cp:.3}"), "γ = {g}");
            assert!((op.lambda_star - lam).abs() < 1e-3, "γ = {g}: {op:?}");
        }
    }

    #[test]
    fn derived_constants() {
        let t = Turbine::paper();
        assert!((t.rated_rotor_speed() - 1.8996).abs() < 1e-4);
        let p = TurbineParams {
            rated_power_from_cp: true,
            ..Default::default()
        };
        let t2 = Turbine::new(p).unwrap();
        assert!(
            (t2.rated_power() - 1.9083e6).abs() < 100.0,
            "{}",
            t2.rated_power()
        );
        // k* ω_nom² is the MPPT torque at rated speed: p = c* p_W(v_nom).
        let w = t.rated_generator_speed();
        assert!((t.k_opt() * w.powi(3) - t2.rated_power()).abs() < 1.0);
    }

    #[test]
    fn gamma_above_one_and_max() {
        let t = Turbine::paper();
        let gmax = t.gamma_max();
        assert!(gmax > 1.5 && gmax < 3.0, "{gmax}");
        let op = t.operating_point(1.1).unwrap();
        assert!(op.lambda_star < t.mpp().lambda_opt && op.lambda_star > 3.0);
        assert!(op.cp_star < t.mpp().cp_opt);
        let e = t.operating_point(gmax * 1.01).unwrap_err();
        assert!(matches!(e, ModelError::GammaAboveMax { .. }), "{e}");
        assert!(t.operating_point(0.0).is_err());
        assert!(t.operating_point(f64::NAN).is_err());
    }

    #[test]
    fn tabulated_surface_reproduces_the_analytic_one() {
        // Sample c_P,2 on a fine grid, write it as a matrix file, load it through the parameter.
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cp.csv");
        let betas: Vec<f64> = (0..=10).map(|j| j as f64 * 2.0).collect();
        let mut text = String::from("lambda");
        for b in &betas {
            text.push_str(&format!(",{b}"));
        }
        text.push('\n');
        for i in 0..=360 {
            let l = 2.0 + i as f64 * 0.05;
            text.push_str(&format!("{l}"));
            for b in &betas {
                text.push_str(&format!(",{}", crate::model::cp::slootweg_2003(l, *b)));
            }
            text.push('\n');
        }
        std::fs::write(&path, text).unwrap();
        let t = Turbine::new(TurbineParams {
            cp_table: path.to_str().unwrap().to_string(),
            ..Default::default()
        })
        .unwrap();
        assert!(t.surface().name().starts_with("table "));
        assert!((t.mpp().lambda_opt - 6.9077).abs() < 0.03, "{:?}", t.mpp());
        assert!((t.mpp().cp_opt - 0.441199).abs() < 1e-4);
        for (g, cp) in [(0.9, 0.439), (0.8, 0.433), (0.7, 0.423)] {
            let op = t.operating_point(g).unwrap();
            assert!((op.cp_star - cp).abs() < 1e-3, "γ = {g}: {op:?}");
        }
    }

    #[test]
    fn torque_guarded_at_standstill() {
        let t = Turbine::paper();
        let m0 = t.aero_torque(0.0, 10.0, 0.0);
        assert!(m0.is_finite() && m0 >= 0.0);
        assert_eq!(t.aero_torque(1.0, 0.0, 0.0), 0.0);
        // (5) and p_T/ω agree away from zero.
        let (w, v) = (1.5, 9.0);
        assert!((t.aero_torque(w, v, 0.0) * w - t.aero_power(w, v, 0.0)).abs() < 1e-6);
    }

    #[test]
    fn validation_messages() {
        let cases: Vec<(TurbineParams, &str)> = vec![
            (
                TurbineParams {
                    rotor_radius: -1.0,
                    ..Default::default()
                },
                "parameter `rotor_radius` must be finite and > 0, got -1",
            ),
            (
                TurbineParams {
                    rated_wind_speed: 3.0,
                    ..Default::default()
                },
                "parameter `rated_wind_speed` must be greater than cut_in_wind_speed (4), got 3",
            ),
            (
                TurbineParams {
                    cut_out_wind_speed: 11.0,
                    ..Default::default()
                },
                "parameter `cut_out_wind_speed` must be greater than rated_wind_speed (11), got 11",
            ),
            (
                TurbineParams {
                    inertia: 0.0,
                    ..Default::default()
                },
                "parameter `inertia` must be finite and > 0, got 0",
            ),
            (
                TurbineParams {
                    control_period: -1.0,
                    ..Default::default()
                },
                "parameter `control_period` must be finite and > 0, got -1",
            ),
            (
                TurbineParams {
                    plant_substeps: 0,
                    ..Default::default()
                },
                "parameter `plant_substeps` must be between 1 and 10000, got 0",
            ),
            (
                TurbineParams {
                    regime3_law: "pid".into(),
                    ..Default::default()
                },
                "parameter `regime3_law` must be `constant-torque` or `constant-power`, got pid",
            ),
        ];
        for (p, msg) in cases {
            assert_eq!(Turbine::new(p).unwrap_err().to_string(), msg);
        }
    }
}
