//! A wind farm's totals over its turbines' results: what a fleet study reports beside each
//! turbine's line.

use serde::{Deserialize, Serialize};

use super::report::GammaResult;

/// The farm's energy, earnings and loss: sums over the turbines, the loss against every turbine
/// under ideal torque control (each turbine's own reference).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FarmTotals {
    /// Number of turbines.
    pub turbines: usize,
    /// Energy of all turbines \[Wh\].
    pub energy_wh: f64,
    /// Their earnings at the tariff [€].
    pub earnings_eur: f64,
    /// Energy they lost against ideal torque control \[Wh\] (negative: a gain).
    pub loss_wh: f64,
    /// The loss in % of the farm's energy under ideal control.
    pub loss_pct: f64,
    /// What the loss costs at the tariff [€].
    pub loss_eur: f64,
}

impl FarmTotals {
    /// The totals of `results` (`None` for fewer than two turbines: no farm to sum).
    pub fn of(results: &[GammaResult], tariff_eur_per_kwh: f64) -> Option<FarmTotals> {
        if results.len() < 2 {
            return None;
        }
        let energy_wh: f64 = results.iter().map(|r| r.energy_wh).sum();
        let loss_wh: f64 = results.iter().map(|r| r.loss_wh).sum();
        // Each turbine's reference is its energy plus its loss.
        let ideal_wh = energy_wh + loss_wh;
        Some(FarmTotals {
            turbines: results.len(),
            energy_wh,
            earnings_eur: results.iter().map(|r| r.earnings_eur).sum(),
            loss_wh,
            loss_pct: if ideal_wh > 0.0 {
                100.0 * loss_wh / ideal_wh
            } else {
                0.0
            },
            loss_eur: loss_wh / 1000.0 * tariff_eur_per_kwh,
        })
    }
}

/// The namespaces of a fleet's turbines, one per γ of `gammas` (comma-separated, optionally in
/// brackets, as `launch_configs/fleet.launch.yaml` passes its `gammas` argument: `[1.0,0.99]`):
/// `/turbine_0`, `/turbine_1`, … in that order — the names that launch file gives them
/// (`turbine_$(for-var index)`).
pub fn fleet_namespaces(gammas: &str) -> Result<Vec<String>, String> {
    let gammas = gammas.trim();
    let gammas = gammas
        .strip_prefix('[')
        .and_then(|g| g.strip_suffix(']'))
        .unwrap_or(gammas);
    let items: Vec<&str> = gammas.split(',').map(str::trim).collect();
    if items.iter().all(|i| i.is_empty()) {
        return Err("no γ given: a comma-separated list such as `1.0,0.99,0.98`".into());
    }
    items
        .iter()
        .enumerate()
        .map(|(i, item)| match item.parse::<f64>() {
            Ok(g) if g.is_finite() && g > 0.0 => Ok(format!("/turbine_{i}")),
            _ => Err(format!(
                "γ number {} is `{item}`: every γ must be a finite number > 0",
                i + 1
            )),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::report::{ByRegime, LossByRegime};

    fn result(energy_wh: f64, loss_wh: f64) -> GammaResult {
        GammaResult {
            gamma: 1.0,
            cp_star: 0.4,
            lambda_star: 7.0,
            energy_wh,
            energy_by_regime_wh: ByRegime::default(),
            earnings_eur: energy_wh / 1000.0 * 0.1,
            loss_wh,
            loss_pct: 100.0 * loss_wh / (energy_wh + loss_wh),
            loss_by_regime_wh: LossByRegime::default(),
            monitor: None,
            compensation: None,
        }
    }

    #[test]
    fn fleet_namespaces_follow_the_list_and_name_a_bad_gamma() {
        assert_eq!(
            fleet_namespaces("1.0, 0.99,1.0").unwrap(),
            ["/turbine_0", "/turbine_1", "/turbine_2"]
        );
        let e = fleet_namespaces("1.0,,0.9").unwrap_err();
        assert!(e.contains("γ number 2 is ``"), "{e}");
        assert!(fleet_namespaces("0.9,-1").unwrap_err().contains("`-1`"));
        assert!(fleet_namespaces(" ").unwrap_err().contains("no γ given"));
        assert!(fleet_namespaces("[]").unwrap_err().contains("no γ given"));
        assert_eq!(fleet_namespaces("[0.9, 0.8]").unwrap().len(), 2);
    }

    #[test]
    fn totals_sum_the_turbines_and_weigh_the_loss_by_their_ideal_energy() {
        assert_eq!(FarmTotals::of(&[result(1.0, 0.0)], 0.1), None);
        let f = FarmTotals::of(
            &[result(100.0, 0.0), result(90.0, 10.0), result(60.0, 40.0)],
            0.1,
        )
        .unwrap();
        assert_eq!(f.turbines, 3);
        assert_eq!(f.energy_wh, 250.0);
        assert!((f.earnings_eur - 0.025).abs() < 1e-15);
        assert_eq!(f.loss_wh, 50.0);
        // 50 of the 300 Wh the three would have made under ideal control.
        assert!((f.loss_pct - 100.0 * 50.0 / 300.0).abs() < 1e-12);
        assert!((f.loss_eur - 0.005).abs() < 1e-15);
    }
}
