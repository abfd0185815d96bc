//! The report as text: Table II's layout, the monitor's and the compensation's tables.

use std::fmt::Write as _;

use crate::study::report::{Report, group_thousands, loss_shares};

impl Report {
    /// The torque monitor's estimate and first alarm per γ (when it ran).
    fn monitor_table(&self, s: &mut String) {
        if self.results.iter().all(|r| r.monitor.is_none()) {
            return;
        }
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "Torque monitor (sees speed, torque reference and metered power, never γ)"
        );
        let _ = writeln!(
            s,
            "  {:>6} {:>9} {:>9} {:>10} {:>7}  first alarm",
            "γ", "γ̂", "σ(γ̂)", "RMS error", "alarms"
        );
        for r in &self.results {
            let Some(m) = &r.monitor else { continue };
            let first = m.alarms.first().map_or("none".to_string(), |a| {
                format!("{} {} (γ̂ = {:.4})", a.at, a.level, a.gamma_hat)
            });
            let _ = writeln!(
                s,
                "  {:>6} {:>9.4} {:>9.5} {:>10} {:>7}  {first}",
                r.gamma,
                m.gamma_hat,
                m.gamma_hat_std,
                m.gamma_hat_rms_error
                    .map_or("–".into(), |e| format!("{e:.5}")),
                m.alarms.len()
            );
        }
    }

    /// What the compensation won back per γ (when it ran).
    fn compensation_table(&self, s: &mut String) {
        if self.results.iter().all(|r| r.compensation.is_none()) {
            return;
        }
        let _ = writeln!(s);
        let limit = self
            .results
            .iter()
            .find_map(|r| r.compensation.as_ref().map(|c| c.max_torque_pu))
            .unwrap_or(f64::NAN);
        let _ = writeln!(
            s,
            "Compensation (m_M,ref / γ̂, limited to {limit} m_M,nom): what came back"
        );
        let _ = writeln!(
            s,
            "  {:>6} {:>10} {:>10} {:>12} {:>10} {:>11}",
            "γ", "E GWh", "loss %", "residual %", "earn k€", "recovered %"
        );
        for r in &self.results {
            let Some(c) = &r.compensation else { continue };
            let _ = writeln!(
                s,
                "  {:>6} {:>10.4} {:>10.2} {:>12.2} {:>10.1} {:>11}",
                r.gamma,
                c.energy_wh / 1e9,
                r.loss_pct,
                c.residual_loss_pct,
                c.earnings_eur / 1e3,
                c.recovered_pct.map_or("–".into(), |x| format!("{x:.1}"))
            );
        }
        let _ = writeln!(
            s,
            "  Why some loss remains: the converter's limit caps the compensated torque (regime III\n  \
             needs m_M,nom / γ; near v_nom regime II needs up to 0.95 m_M,nom / γ), and the\n  \
             estimate must first converge after the start and after each change."
        );
    }

    /// Table II and the regime split, as text.
    pub fn table(&self) -> String {
        let mut s = String::new();
        let w = &self.wind;
        let _ = writeln!(
            s,
            "Method: {}   Wind: {} ({} to {})",
            self.method.as_str(),
            w.path,
            w.start,
            w.end
        );
        let _ = writeln!(
            s,
            "Samples: {} rows, {} valid, {} missing ({} invalid), {} absent time stamp(s), step {} s; availability {:.2} %",
            w.samples,
            w.valid,
            w.missing,
            w.invalid,
            w.absent_steps,
            w.step_s,
            100.0 * w.availability
        );
        if let Some(g) = w.longest_gaps.first() {
            let _ = writeln!(
                s,
                "Gaps: {} without valid data; longest {} to {} ({} steps, {:.1} days)",
                w.gaps,
                g.after,
                g.before,
                g.absent_steps,
                g.absent_steps as f64 * w.step_s / 86_400.0
            );
        }
        let t = &self.turbine;
        let _ = writeln!(
            s,
            "Turbine: r = {} m, p_nom = {:.4} MW, λ*_opt = {:.4}, c*_P,opt = {:.5}, c_P: {}, regime III: {}",
            t.rotor_radius_m,
            t.p_nom_w / 1e6,
            t.lambda_opt,
            t.cp_opt,
            t.cp_surface,
            t.regime3_law
        );
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "Table II: earnings and losses (tariff {} €/kWh)",
            t.tariff_eur_per_kwh
        );
        let _ = writeln!(
            s,
            "  {:<22} {:>12} {:>14} {:>9}",
            "", "Energy", "Earnings", "%"
        );
        let reference = self.results.iter().find(|r| r.gamma == 1.0);
        if let Some(r) = reference {
            let _ = writeln!(
                s,
                "  {:<22} {:>8.4} GWh {:>12} € {:>7.1} %",
                "earnings (γ = 1.0)",
                r.energy_wh / 1e9,
                group_thousands(r.earnings_eur),
                100.0
            );
        }
        let tariff = t.tariff_eur_per_kwh;
        for r in self.results.iter().filter(|r| r.gamma != 1.0) {
            let label = if r.loss_wh >= 0.0 { "losses" } else { "gains" };
            let _ = writeln!(
                s,
                "  {:<22} {:>8.4} GWh {:>12} € {:>7.2} %",
                format!("{label} (γ = {})", r.gamma),
                r.loss_wh.abs() / 1e9,
                group_thousands(r.loss_wh.abs() / 1000.0 * tariff),
                r.loss_pct.abs()
            );
        }
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "Energy by regime [GWh] and losses split by regime (Fig. 7)"
        );
        let _ = writeln!(
            s,
            "  {:>6} {:>8} {:>9} {:>9} {:>9} {:>9} {:>8} {:>8} | {:>9} {:>9} {:>7} {:>7}",
            "γ",
            "c*_P,γ",
            "λ*_γ",
            "E_II",
            "E_III",
            "E",
            "earn k€",
            "loss %",
            "ΔE_II",
            "ΔE_III",
            "II %",
            "III %"
        );
        for r in &self.results {
            let (share_ii, share_iii) = loss_shares(r);
            let _ = writeln!(
                s,
                "  {:>6} {:>8.5} {:>9.4} {:>9.4} {:>9.4} {:>9.4} {:>8.1} {:>8.2} | {:>9.4} {:>9.4} {:>7} {:>7}",
                r.gamma,
                r.cp_star,
                r.lambda_star,
                r.energy_by_regime_wh.ii / 1e9,
                r.energy_by_regime_wh.iii / 1e9,
                r.energy_wh / 1e9,
                r.earnings_eur / 1e3,
                r.loss_pct,
                r.loss_by_regime_wh.ii / 1e9,
                r.loss_by_regime_wh.iii / 1e9,
                share_ii.map_or("–".into(), |x| format!("{x:.1}")),
                share_iii.map_or("–".into(), |x| format!("{x:.1}")),
            );
        }
        if let Some(f) = &self.farm {
            let _ = writeln!(
                s,
                "  farm of {} turbines: {:.4} GWh, {} €, loss {:.4} GWh = {} € = {:.2} % of ideal control",
                f.turbines,
                f.energy_wh / 1e9,
                group_thousands(f.earnings_eur),
                f.loss_wh / 1e9,
                group_thousands(f.loss_eur),
                f.loss_pct
            );
        }
        self.monitor_table(&mut s);
        self.compensation_table(&mut s);
        if let Some(cmp) = &self.dynamic_vs_steady_state {
            let _ = writeln!(s);
            let _ = writeln!(s, "Dynamic against steady-state energy");
            let _ = writeln!(
                s,
                "  {:>6} {:>10} {:>10} {:>9} {:>10} {:>10} {:>12} {:>10} {:>9}",
                "γ",
                "steady GWh",
                "dynamic GWh",
                "diff %",
                "ΔE_II MWh",
                "ΔE_III MWh",
                "steps",
                "skipped %",
                "unsettled"
            );
            for c in cmp {
                let total_s = (self.wind.valid as f64) * self.wind.step_s;
                let _ = writeln!(
                    s,
                    "  {:>6} {:>10.4} {:>11.4} {:>9.3} {:>10.2} {:>10.2} {:>12} {:>10.2} {:>9}",
                    c.gamma,
                    c.steady_state_wh / 1e9,
                    c.dynamic_wh / 1e9,
                    c.difference_pct,
                    c.difference_by_regime_wh.ii / 1e6,
                    c.difference_by_regime_wh.iii / 1e6,
                    c.stats.control_steps,
                    100.0 * c.stats.fast_forwarded_s / total_s.max(1.0),
                    c.stats.unsettled_samples
                );
            }
            let _ = writeln!(
                s,
                "  Why: after each wind change the rotor takes tens of seconds to reach the new\n  \
                 equilibrium (off the c_P maximum meanwhile: regime II); where the wind cannot\n  \
                 deliver rated power at rated speed (just above v_nom when p_nom > c*_opt p_W(v_nom))\n  \
                 the loop runs below it while the steady-state method books γ p_nom (regime III)."
            );
        }
        if let Some(x) = &self.execution {
            let _ = writeln!(s);
            let _ = writeln!(
                s,
                "Run: {} over {}, {} turbine(s), γ = 1 reference from the {}, {:.2} s wall{}",
                x.mode,
                x.transport,
                x.turbines.len(),
                if x.reference == "graph" {
                    "graph"
                } else {
                    "in-process core"
                },
                x.wall_s,
                if x.mode == "paced" {
                    format!(
                        " (speed-up {}; commands applied with their real delay)",
                        x.speedup
                    )
                } else {
                    String::new()
                }
            );
        }
        if let Some(m) = &self.measured {
            let _ = writeln!(s);
            let _ = writeln!(
                s,
                "Measured output ({}, column {}): exported {:.4} GWh (net {:.4} GWh) over {} valid rows;\n  on the {} samples with wind and power: exported {:.4} GWh, model (γ = 1) {:.4} GWh, model/measured = {:.3}",
                m.path,
                m.column,
                m.measured_export_wh / 1e9,
                m.measured_energy_wh / 1e9,
                m.valid,
                m.common_samples,
                m.measured_common_wh / 1e9,
                m.model_common_wh / 1e9,
                m.model_over_measured
            );
        }
        if self.wind.availability < 1.0
            && self.wind.valid > 0
            && let Some(r) = reference
        {
            {
                let scale = 8760.0 * 3600.0 / (self.wind.valid as f64 * self.wind.step_s);
                let _ = writeln!(
                    s,
                    "\nScaled to 8 760 h of valid data (not measured; assumes the missing time had the same wind): E(γ = 1) = {:.4} GWh/yr",
                    r.energy_wh * scale / 1e9
                );
            }
        }
        s
    }
}
