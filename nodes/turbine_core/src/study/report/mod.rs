//! The study report: the JSON document later tools rely on (here), and a text table like
//! Table II (`table.rs`).

mod table;

use std::collections::HashMap;

use serde::{Deserialize, Serialize};

use crate::model::turbine::Turbine;
use crate::study::books::MonitorResult;
use crate::study::{DynamicStats, GammaRun, Method, Study, run_gamma};
use crate::wind::Series;

/// Energy per regime \[Wh\].
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ByRegime {
    /// Regime I.
    #[serde(rename = "I")]
    pub i: f64,
    /// Regime II.
    #[serde(rename = "II")]
    pub ii: f64,
    /// Regime III.
    #[serde(rename = "III")]
    pub iii: f64,
    /// Regime IV.
    #[serde(rename = "IV")]
    pub iv: f64,
}

impl From<[f64; 4]> for ByRegime {
    fn from(v: [f64; 4]) -> Self {
        ByRegime {
            i: v[0],
            ii: v[1],
            iii: v[2],
            iv: v[3],
        }
    }
}

/// Loss per regime where γ acts \[Wh\].
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LossByRegime {
    /// Regime II: c*_P,γ below c*_P,opt.
    #[serde(rename = "II")]
    pub ii: f64,
    /// Regime III: γ p_nom below p_nom.
    #[serde(rename = "III")]
    pub iii: f64,
}

/// The wind data used.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WindInfo {
    /// The file.
    pub path: String,
    /// Rows.
    pub samples: u64,
    /// Rows with a value.
    pub valid: u64,
    /// Rows without (missing, or invalid counted as missing).
    pub missing: u64,
    /// Duration of each sample \[s\].
    pub step_s: f64,
    /// Invalid values counted as missing.
    #[serde(default)]
    pub invalid: u64,
    /// Periods without a valid value (missing rows or absent time stamps).
    #[serde(default)]
    pub gaps: u64,
    /// Regular steps absent from the time stamps (rows not in the file at all).
    #[serde(default)]
    pub absent_steps: u64,
    /// The longest gaps (up to 5), longest first.
    #[serde(default)]
    pub longest_gaps: Vec<crate::wind::Gap>,
    /// valid / (rows + absent steps).
    #[serde(default)]
    pub availability: f64,
    /// First time stamp (RFC 3339).
    #[serde(default)]
    pub start: String,
    /// Last time stamp (RFC 3339).
    #[serde(default)]
    pub end: String,
}

impl WindInfo {
    /// Summarises a series.
    pub fn of(series: &Series) -> Self {
        let data_gaps = series.data_gaps();
        WindInfo {
            path: series.path.clone(),
            samples: series.len() as u64,
            valid: series.valid() as u64,
            missing: series.missing as u64,
            step_s: series.step_s,
            invalid: series.invalid as u64,
            gaps: data_gaps.len() as u64,
            absent_steps: series.gaps.iter().map(|g| g.absent_steps).sum(),
            longest_gaps: data_gaps.into_iter().take(5).collect(),
            availability: series.availability(),
            start: series
                .samples
                .first()
                .map_or(String::new(), |s| crate::wind::format_time(s.time_ms)),
            end: series
                .samples
                .last()
                .map_or(String::new(), |s| crate::wind::format_time(s.time_ms)),
        }
    }
}

/// The turbine and its derived constants.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TurbineInfo {
    /// λ*_opt.
    pub lambda_opt: f64,
    /// c*_P,opt.
    pub cp_opt: f64,
    /// β_opt [°].
    pub beta_opt_deg: f64,
    /// p_T,nom \[W\].
    pub p_nom_w: f64,
    /// ω_M,nom [rad/s].
    pub omega_nom_rad_s: f64,
    /// m_M,nom [N m].
    pub m_nom_nm: f64,
    /// k*_P [N m s²].
    pub k_opt: f64,
    /// Largest γ with a stable regime-II equilibrium.
    pub gamma_max: f64,
    /// r_T \[m\].
    pub rotor_radius_m: f64,
    /// ρ [kg/m³].
    pub air_density_kg_m3: f64,
    /// g_r.
    pub gear_ratio: f64,
    /// Θ [kg m²].
    pub inertia_kg_m2: f64,
    /// Thresholds [m/s]: cut-in, nominal, cut-out.
    pub wind_thresholds_mps: [f64; 3],
    /// Tariff [€/kWh].
    pub tariff_eur_per_kwh: f64,
    /// The c_P surface.
    pub cp_surface: String,
    /// Regime-III law.
    pub regime3_law: String,
}

impl TurbineInfo {
    /// Describes a turbine.
    pub fn of(t: &Turbine) -> Self {
        let p = t.params();
        TurbineInfo {
            lambda_opt: t.mpp().lambda_opt,
            cp_opt: t.mpp().cp_opt,
            beta_opt_deg: t.mpp().beta_opt_deg,
            p_nom_w: t.rated_power(),
            omega_nom_rad_s: t.rated_generator_speed(),
            m_nom_nm: t.rated_generator_torque(),
            k_opt: t.k_opt(),
            gamma_max: t.gamma_max(),
            rotor_radius_m: p.rotor_radius,
            air_density_kg_m3: p.air_density,
            gear_ratio: p.gear_ratio,
            inertia_kg_m2: p.inertia,
            wind_thresholds_mps: [
                p.cut_in_wind_speed,
                p.rated_wind_speed,
                p.cut_out_wind_speed,
            ],
            tariff_eur_per_kwh: p.tariff_eur_per_kwh,
            cp_surface: t.surface().name(),
            regime3_law: t.regime3_law().as_str().to_string(),
        }
    }
}

/// The result for one γ.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GammaResult {
    /// γ.
    pub gamma: f64,
    /// c*_P,γ.
    pub cp_star: f64,
    /// λ*_γ.
    pub lambda_star: f64,
    /// Total energy \[Wh\].
    pub energy_wh: f64,
    /// Energy per regime \[Wh\].
    pub energy_by_regime_wh: ByRegime,
    /// Earnings at the tariff [€].
    pub earnings_eur: f64,
    /// Energy lost against γ = 1 \[Wh\] (negative: a gain).
    pub loss_wh: f64,
    /// Loss in % of the γ = 1 energy.
    pub loss_pct: f64,
    /// Loss per regime \[Wh\].
    pub loss_by_regime_wh: LossByRegime,
    /// What the torque monitor found, when it ran.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub monitor: Option<MonitorReport>,
    /// The same turbine with the compensating controller, when asked for.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compensation: Option<CompensationReport>,
}

/// One alarm of the torque monitor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AlarmReport {
    /// Simulated time, ISO-8601 UTC.
    pub at: String,
    /// `WARN` or `ERROR`.
    pub level: String,
    /// The estimate then.
    pub gamma_hat: f64,
}

/// The torque monitor's findings for one turbine.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MonitorReport {
    /// The last estimate γ̂.
    pub gamma_hat: f64,
    /// Its standard deviation.
    pub gamma_hat_std: f64,
    /// RMS of γ̂ − the true torque factor over the samples that updated it (null: none did).
    pub gamma_hat_rms_error: Option<f64>,
    /// Every alarm, in time order.
    pub alarms: Vec<AlarmReport>,
}

impl MonitorReport {
    /// From the monitor's books.
    pub fn of(m: &MonitorResult) -> Self {
        MonitorReport {
            gamma_hat: m.gamma_hat,
            gamma_hat_std: m.gamma_std,
            gamma_hat_rms_error: m.gamma_hat_rms_error,
            alarms: m
                .alarms
                .iter()
                .map(|a| AlarmReport {
                    at: crate::wind::format_time((a.at * 1000.0).round() as i64),
                    level: a.level.name().to_string(),
                    gamma_hat: a.gamma_hat,
                })
                .collect(),
        }
    }
}

/// What the compensation won back for one turbine.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CompensationReport {
    /// Energy with compensation \[Wh\].
    pub energy_wh: f64,
    /// Earnings with compensation [€].
    pub earnings_eur: f64,
    /// Energy still lost against ideal control \[Wh\].
    pub residual_loss_wh: f64,
    /// That loss in % of the ideal energy.
    pub residual_loss_pct: f64,
    /// Share of the uncompensated loss won back [%]; null when there was no loss.
    pub recovered_pct: Option<f64>,
    /// The converter's limit the compensation worked within [× m_M,nom].
    pub max_torque_pu: f64,
    /// The monitor in the compensated run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub monitor: Option<MonitorReport>,
}

/// The fault scenario and turbulence a study ran with.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScenarioInfo {
    /// The scenario file; null: none (ideal torque, the power meter's default noise).
    pub faults: Option<String>,
    /// Its seed.
    pub seed: u64,
    /// Whether the controller compensated.
    pub compensate: bool,
    /// The wind at the rotor: `10-min means held` (the paper's) or `Kaimal turbulence
    /// (IEC 61400-1)`.
    pub wind_model: String,
    /// Turbulence intensity σ/mean (0: none).
    pub turbulence_intensity: f64,
    /// Turbulence seed.
    pub turbulence_seed: u64,
}

/// How far the dynamic energies are from the steady-state ones.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DynamicComparison {
    /// γ.
    pub gamma: f64,
    /// Steady-state energy \[Wh\].
    pub steady_state_wh: f64,
    /// Dynamic energy \[Wh\].
    pub dynamic_wh: f64,
    /// (dynamic − steady) / steady [%].
    pub difference_pct: f64,
    /// dynamic − steady per regime \[Wh\].
    pub difference_by_regime_wh: ByRegime,
    /// Loop counters.
    pub stats: DynamicStats,
}

/// The model against the turbine's measured output.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MeasuredComparison {
    /// The power file.
    pub path: String,
    /// Its power column.
    pub column: String,
    /// Factor to W from the column's unit.
    pub unit_to_w: f64,
    /// Rows with a value.
    pub valid: u64,
    /// Measured net energy over its valid rows \[Wh\] (consumption while idle subtracted).
    pub measured_energy_wh: f64,
    /// Measured exported energy over its valid rows \[Wh\]: positive power only, as SCADA energy
    /// counters report production (the model has no idle consumption).
    pub measured_export_wh: f64,
    /// Samples with both a wind and a power value.
    pub common_samples: u64,
    /// Measured exported energy on those \[Wh\].
    pub measured_common_wh: f64,
    /// Model energy (γ = 1, this method's steady state) on those \[Wh\].
    pub model_common_wh: f64,
    /// model / measured export on the common samples.
    pub model_over_measured: f64,
}

/// How a run was executed, for reports written by the node set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Execution {
    /// `dds` for the node set.
    pub transport: String,
    /// `lockstep` (deterministic) or `paced` (real communication delay).
    pub mode: String,
    /// Simulated time per wall time (0 in lockstep).
    pub speedup: f64,
    /// The turbines' namespaces, in the order of `results`.
    pub turbines: Vec<String>,
    /// Where the γ = 1 reference came from: `graph` (a turbine of the run) or `in-process`.
    pub reference: String,
    /// Wall-clock duration of the run \[s\].
    pub wall_s: f64,
    /// Paced dynamic runs: the fraction of the valid samples' simulated time the plant
    /// integrated (a sample ends when the next one arrives; below 1 when the plant could not keep
    /// up with the pace). 1 in lockstep.
    #[serde(default = "one")]
    pub time_coverage: f64,
    /// Samples from the network that did not decode and were dropped, per node and topic, as
    /// the nodes had reported them when the report was written (none: absent).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub undecodable: Vec<UndecodableInput>,
}

/// A count of dropped undecodable samples: see [`Execution::undecodable`].
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct UndecodableInput {
    /// The node that dropped them (fully qualified).
    pub node: String,
    /// The topic they came on.
    pub topic: String,
    /// How many.
    pub samples: u64,
}

fn one() -> f64 {
    1.0
}

/// The JSON report.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// `steady-state` or `dynamic`.
    pub method: Method,
    /// The wind data.
    pub wind: WindInfo,
    /// The turbine.
    pub turbine: TurbineInfo,
    /// One entry per γ.
    pub results: Vec<GammaResult>,
    /// The totals of all turbines (two or more): a fleet's energy, earnings and loss.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub farm: Option<super::farm::FarmTotals>,
    /// For the dynamic method: the same γ by the steady-state method, and the difference.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dynamic_vs_steady_state: Option<Vec<DynamicComparison>>,
    /// Against measured power, when given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub measured: Option<MeasuredComparison>,
    /// For runs of the node set: how it ran.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub execution: Option<Execution>,
    /// Faults, compensation and turbulence, when the study had any of them or a monitor.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenario: Option<ScenarioInfo>,
}

/// Turns a run into a result line against the reference.
pub fn gamma_result(turbine: &Turbine, run: &GammaRun, reference: &GammaRun) -> GammaResult {
    let e = run.energy_wh();
    let e_ref = reference.energy_wh();
    let loss = e_ref - e;
    GammaResult {
        gamma: run.operating_point.gamma,
        cp_star: run.operating_point.cp_star,
        lambda_star: run.operating_point.lambda_star,
        energy_wh: e,
        energy_by_regime_wh: run.energy_by_regime_wh.into(),
        earnings_eur: e / 1000.0 * turbine.params().tariff_eur_per_kwh,
        loss_wh: loss,
        loss_pct: if e_ref > 0.0 {
            100.0 * loss / e_ref
        } else {
            0.0
        },
        loss_by_regime_wh: LossByRegime {
            ii: reference.energy_by_regime_wh[1] - run.energy_by_regime_wh[1],
            iii: reference.energy_by_regime_wh[2] - run.energy_by_regime_wh[2],
        },
        monitor: None,
        compensation: None,
    }
}

/// What the compensated run of a turbine won back against its uncompensated run, both against
/// the ideal reference.
pub fn compensation_result(
    turbine: &Turbine,
    uncompensated: &GammaResult,
    compensated: &GammaRun,
    reference: &GammaRun,
    monitor: Option<&MonitorResult>,
) -> CompensationReport {
    let e = compensated.energy_wh();
    let e_ref = reference.energy_wh();
    let residual = e_ref - e;
    CompensationReport {
        energy_wh: e,
        earnings_eur: e / 1000.0 * turbine.params().tariff_eur_per_kwh,
        residual_loss_wh: residual,
        residual_loss_pct: if e_ref > 0.0 {
            100.0 * residual / e_ref
        } else {
            0.0
        },
        recovered_pct: (uncompensated.loss_wh > 0.0)
            .then(|| 100.0 * (uncompensated.loss_wh - residual) / uncompensated.loss_wh),
        max_torque_pu: turbine.params().max_torque_pu,
        monitor: monitor.map(MonitorReport::of),
    }
}

impl Report {
    /// Builds the report of a study. For the dynamic method the steady-state runs are computed
    /// too (they are cheap) for the comparison.
    pub fn new(turbine: &Turbine, wind: &Series, study: &Study) -> Self {
        let results: Vec<GammaResult> = study
            .runs
            .iter()
            .map(|r| gamma_result(turbine, r, &study.reference))
            .collect();
        let dynamic_vs_steady_state = (study.method == Method::Dynamic).then(|| {
            study
                .runs
                .iter()
                .map(|r| {
                    let g = r.operating_point.gamma;
                    let s = run_gamma(turbine, wind, g, Method::SteadyState)
                        .expect("γ was accepted by the dynamic run");
                    let diff: [f64; 4] = std::array::from_fn(|i| {
                        r.energy_by_regime_wh[i] - s.energy_by_regime_wh[i]
                    });
                    DynamicComparison {
                        gamma: g,
                        steady_state_wh: s.energy_wh(),
                        dynamic_wh: r.energy_wh(),
                        difference_pct: 100.0 * (r.energy_wh() - s.energy_wh()) / s.energy_wh(),
                        difference_by_regime_wh: diff.into(),
                        stats: r.dynamic.unwrap_or_default(),
                    }
                })
                .collect()
        });
        let farm = super::farm::FarmTotals::of(&results, turbine.params().tariff_eur_per_kwh);
        Report {
            method: study.method,
            wind: WindInfo::of(wind),
            turbine: TurbineInfo::of(turbine),
            results,
            farm,
            dynamic_vs_steady_state,
            measured: None,
            execution: None,
            scenario: None,
        }
    }
}

/// The rule Table II obeys for the steady-state method: from the γ = 1 energies of regimes II and
/// III, `ΔE_γ = E_II (1 − c*_P,γ / c*_P,opt) + E_III (1 − γ)`, split by regime.
pub fn split_loss(
    e_ii_wh: f64,
    e_iii_wh: f64,
    cp_gamma: f64,
    cp_opt: f64,
    gamma: f64,
) -> LossByRegime {
    LossByRegime {
        ii: e_ii_wh * (1.0 - cp_gamma / cp_opt),
        iii: e_iii_wh * (1.0 - gamma),
    }
}

/// Shares of the loss in regimes II and III [%], when there is a loss.
pub fn loss_shares(r: &GammaResult) -> (Option<f64>, Option<f64>) {
    let total = r.loss_by_regime_wh.ii + r.loss_by_regime_wh.iii;
    if total.abs() > 1e-9 * r.energy_wh.abs().max(1.0) {
        (
            Some(100.0 * r.loss_by_regime_wh.ii / total),
            Some(100.0 * r.loss_by_regime_wh.iii / total),
        )
    } else {
        (None, None)
    }
}

/// A number rounded to a whole and grouped by thousands with spaces, as Table II prints money:
/// `729 760`, `-1 234 567`.
pub fn group_thousands(x: f64) -> String {
    let n = x.round() as i64;
    let digits = n.unsigned_abs().to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(' ');
        }
        out.push(c);
    }
    if n < 0 { format!("-{out}") } else { out }
}

/// The power unit of a column name: factor to W (`kw` → 1000, `mw` → 10⁶, else 1).
pub fn power_unit_factor(column: &str) -> f64 {
    let c = column.to_ascii_lowercase();
    if c.contains("mw") {
        1e6
    } else if c.contains("kw") {
        1e3
    } else {
        1.0
    }
}

/// Compares measured power with the model (γ = 1, steady state) on the samples where both the
/// wind and the power are valid, matched by time stamp.
pub fn compare_measured(turbine: &Turbine, wind: &Series, power: &Series) -> MeasuredComparison {
    let unit = power_unit_factor(&power.value_column);
    let hours = power.step_s / 3600.0;
    let valid_power = || power.samples.iter().filter_map(|s| s.value);
    let measured_energy_wh: f64 = valid_power().map(|p| p * unit * hours).sum();
    let measured_export_wh: f64 = valid_power().map(|p| p.max(0.0) * unit * hours).sum();
    let op = turbine
        .operating_point(1.0)
        .expect("γ = 1 always has an operating point");
    let wind_at: HashMap<i64, f64> = wind
        .samples
        .iter()
        .filter_map(|s| s.value.map(|v| (s.time_ms, v)))
        .collect();
    let (mut n, mut measured, mut model) = (0u64, 0.0, 0.0);
    let wind_hours = wind.step_s / 3600.0;
    for s in &power.samples {
        if let (Some(p), Some(&v)) = (s.value, wind_at.get(&s.time_ms)) {
            n += 1;
            measured += p.max(0.0) * unit * hours;
            model += turbine.steady_power(v, &op) * wind_hours;
        }
    }
    MeasuredComparison {
        path: power.path.clone(),
        column: power.value_column.clone(),
        unit_to_w: unit,
        valid: power.valid() as u64,
        measured_energy_wh,
        measured_export_wh,
        common_samples: n,
        measured_common_wh: measured,
        model_common_wh: model,
        model_over_measured: if measured > 0.0 {
            model / measured
        } else {
            f64::NAN
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thousands() {
        assert_eq!(group_thousands(729760.0), "729 760");
        assert_eq!(group_thousands(48080.4), "48 080");
        assert_eq!(group_thousands(999.0), "999");
        assert_eq!(group_thousands(-1234567.0), "-1 234 567");
    }

    #[test]
    fn paper_table_two_from_its_regime_split() {
        // Table II: E_II = 3.262 GWh, E_III = 5.860 GWh at FINO1 give 6.6 / 13.5 / 20.7 % and
        // 93 % of the γ = 0.7 loss in regime III.
        let t = Turbine::paper();
        let cp1 = t.operating_point(1.0).unwrap().cp_star;
        let (e2, e3): (f64, f64) = (3.262e9, 5.860e9);
        let total = e2 + e3;
        assert!((total / 1e9 - 9.122).abs() < 1e-9);
        // The paper computed with Table I's three-decimal c*_P,γ (with the exact ones γ = 0.7
        // gives 20.75 % instead of 20.73 %).
        let r3 = |x: f64| (x * 1000.0).round() / 1000.0;
        for (g, pct, gwh) in [
            (0.9, "6.6", "0.601"),
            (0.8, "13.5", "1.231"),
            (0.7, "20.7", "1.891"),
        ] {
            let cp = t.operating_point(g).unwrap().cp_star;
            let l = split_loss(e2, e3, r3(cp), r3(cp1), g);
            let loss = l.ii + l.iii;
            assert_eq!(format!("{:.1}", 100.0 * loss / total), pct, "γ = {g}");
            assert_eq!(format!("{:.3}", loss / 1e9), gwh, "γ = {g}");
            let exact = split_loss(e2, e3, cp, cp1, g);
            assert!((exact.ii + exact.iii - loss).abs() / loss < 5e-3);
            if g == 0.7 {
                assert_eq!(format!("{:.0}", 100.0 * l.iii / loss), "93");
                assert_eq!(format!("{:.0}", 100.0 * l.ii / loss), "7");
            }
        }
    }

    #[test]
    fn units() {
        assert_eq!(power_unit_factor("active_power_kw"), 1e3);
        assert_eq!(power_unit_factor("P_MW"), 1e6);
        assert_eq!(power_unit_factor("power"), 1.0);
    }
}
