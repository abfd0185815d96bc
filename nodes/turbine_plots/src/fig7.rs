//! Fig. 7: the loss against ideal control split into regimes II and III.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};
use turbine_core::study::report::{GammaResult, Report, loss_shares};

use crate::Paint;
use crate::draw::{
    self, DResult, Entry, Mark, Theme, axis_range, legend, si_short, si_unit, tick_formatter,
};

pub(crate) struct Fig7<'a> {
    report: &'a Report,
}

impl<'a> Fig7<'a> {
    pub(crate) fn new(report: &'a Report) -> Self {
        Fig7 { report }
    }
}

/// Minimum segment height [design px] for a label inside it.
const INSIDE_MIN_PX: f64 = 22.0;

impl Paint for Fig7<'_> {
    fn paint<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DResult<DB> {
        let th = Theme::new(root.dim_in_pixel());
        let rows: Vec<&GammaResult> = self
            .report
            .results
            .iter()
            .filter(|r| r.gamma != 1.0)
            .collect();
        let body = draw::title(
            root,
            &th,
            "Fig. 7 — Losses against ideal control (γ = 1) split by regime",
            &crate::describe(self.report),
        )?;
        let (_, bh) = body.dim_in_pixel();
        let legend_h = th.px(44.0);
        let (panels, legend_area) = body.split_vertically(bh as i32 - legend_h);
        let halves = panels.split_evenly((1, 2));
        let n = rows.len().max(1);
        let x_range = -0.6..(n as f64 - 0.4);
        let keys: Vec<f64> = (0..rows.len()).map(|i| i as f64).collect();
        let fx = draw::gamma_labels(rows.iter().map(|r| r.gamma));
        let e_ref = |r: &GammaResult| r.energy_wh + r.loss_wh;
        let half = 0.3;
        // Panel `i` over the γ: its caption, y label area [design px], y range and description.
        let panel = |i: usize,
                     caption: &str,
                     y_label_w: f64,
                     y_range: std::ops::Range<f64>,
                     y_desc: &str|
         -> Result<_, DrawingAreaErrorKind<DB::ErrorType>> {
            let fy = tick_formatter(&y_range);
            let mut chart = draw::captioned_chart(
                &halves[i],
                &th,
                (caption, 17.0),
                [12.0, 24.0, 56.0, y_label_w],
                draw::Ticked::new(x_range.clone(), keys.clone()),
                y_range,
            )?;
            draw::styled_mesh(
                &mut chart,
                &th,
                ("torque deviation factor γ", y_desc),
                (&fx, &fy),
                (15.0, 16.0),
            )
            .disable_x_mesh()
            .draw()?;
            Ok(chart)
        };

        // (a) Loss by regime in energy, stacked (positive up, negative down).
        {
            let parts: Vec<(f64, f64)> = rows
                .iter()
                .map(|r| (r.loss_by_regime_wh.ii, r.loss_by_regime_wh.iii))
                .collect();
            let (mut lo, mut hi) = (0.0f64, 0.0f64);
            for &(a, b) in &parts {
                let pos = a.max(0.0) + b.max(0.0);
                let neg = a.min(0.0) + b.min(0.0);
                if pos.is_finite() {
                    hi = hi.max(pos);
                }
                if neg.is_finite() {
                    lo = lo.min(neg);
                }
            }
            let (f, unit) = si_unit(hi.abs().max(lo.abs()), "Wh");
            let y_range = axis_range(lo / f * 1.15, hi / f * 1.25);
            let y_desc = format!("energy loss against γ = 1 [{unit}]");
            let chart = panel(0, "(a) loss ΔE by regime", 84.0, y_range, &y_desc)?;
            let area = chart.plotting_area();
            let px_per_unit = draw::y_px_per_unit(area);
            if rows.is_empty() {
                draw::note_in(area, &th, "no γ ≠ 1 in the report: nothing lost")?;
            }
            for (i, (r, &(a, b))) in rows.iter().zip(&parts).enumerate() {
                let x = i as f64;
                let (mut up, mut down) = (0.0, 0.0);
                for (v, c, name) in [(a, draw::REGIME_II, "II"), (b, draw::REGIME_III, "III")] {
                    if !v.is_finite() || v == 0.0 {
                        continue;
                    }
                    let (y0, y1) = if v > 0.0 {
                        let y0 = up;
                        up += v / f;
                        (y0, up)
                    } else {
                        let y0 = down;
                        down += v / f;
                        (y0, down)
                    };
                    draw::outlined_box(
                        area,
                        [(x - half, y0), (x + half, y1)],
                        c,
                        WHITE.stroke_width(th.stroke(1.0)),
                    )?;
                    if (y1 - y0).abs() * px_per_unit >= th.px(INSIDE_MIN_PX) as f64 {
                        area.draw(&Text::new(
                            format!("{name}: {}", si_short(v, "Wh")),
                            (x, (y0 + y1) / 2.0),
                            th.text(14.0, draw::INK, HPos::Center, VPos::Center),
                        ))?;
                    }
                }
                let total = a + b;
                let pct = 100.0 * total / e_ref(r);
                let first = if total.is_finite() {
                    format!("ΔE = {}", si_short(total, "Wh"))
                } else {
                    "n/a".to_string()
                };
                let second = if total.is_finite() && pct.is_finite() {
                    format!("{pct:.2} % of E(γ = 1)")
                } else {
                    String::new()
                };
                draw::texts_above(
                    area,
                    &th,
                    (x, up),
                    [
                        (
                            first,
                            28.0,
                            th.text(15.0, draw::INK, HPos::Center, VPos::Bottom),
                        ),
                        (
                            second,
                            8.0,
                            th.text(14.0, draw::GREY_TEXT, HPos::Center, VPos::Bottom),
                        ),
                    ],
                )?;
            }
        }

        // (b) The regimes' shares of the loss [%].
        {
            let chart = panel(
                1,
                "(b) share of the loss by regime",
                70.0,
                0.0..112.0,
                "share of the loss [%]",
            )?;
            let area = chart.plotting_area();
            let px_per_unit = draw::y_px_per_unit(area);
            if rows.is_empty() {
                draw::note_in(area, &th, "no γ ≠ 1 in the report")?;
            }
            for (i, r) in rows.iter().enumerate() {
                let x = i as f64;
                let note = |text: String| {
                    EmptyElement::at((x, 0.0))
                        + Text::new(
                            text,
                            (0, -th.px(10.0)),
                            th.text(14.0, draw::GREY_TEXT, HPos::Center, VPos::Bottom),
                        )
                };
                let total = r.loss_by_regime_wh.ii + r.loss_by_regime_wh.iii;
                if total.is_finite() && total < 0.0 {
                    area.draw(&note(format!(
                        "gain of {}: no loss",
                        si_short(-total, "Wh")
                    )))?;
                    continue;
                }
                match loss_shares(r) {
                    (Some(a), Some(b))
                        if a.is_finite() && b.is_finite() && a >= 0.0 && b >= 0.0 =>
                    {
                        let mut y0 = 0.0;
                        for (v, c, name) in
                            [(a, draw::REGIME_II, "II"), (b, draw::REGIME_III, "III")]
                        {
                            if v < 0.05 {
                                continue;
                            }
                            let y1 = y0 + v;
                            draw::outlined_box(
                                area,
                                [(x - half, y0), (x + half, y1)],
                                c,
                                WHITE.stroke_width(th.stroke(1.0)),
                            )?;
                            let text = format!("{name}: {v:.1} %");
                            if v * px_per_unit >= th.px(INSIDE_MIN_PX) as f64 {
                                area.draw(&Text::new(
                                    text,
                                    (x, (y0 + y1) / 2.0),
                                    th.text(15.0, draw::INK, HPos::Center, VPos::Center),
                                ))?;
                            } else {
                                // Too thin: label beside the bar.
                                area.draw(
                                    &(EmptyElement::at((x + half, (y0 + y1) / 2.0))
                                        + Text::new(
                                            text,
                                            (th.px(6.0), 0),
                                            th.text(14.0, draw::INK, HPos::Left, VPos::Center),
                                        )),
                                )?;
                            }
                            y0 = y1;
                        }
                    }
                    (Some(a), Some(b)) => {
                        area.draw(&note(format!("mixed: II {a:.0} %, III {b:.0} %")))?;
                    }
                    _ if !total.is_finite() => {
                        area.draw(&note("n/a".to_string()))?;
                    }
                    _ => {
                        area.draw(&note("no loss".to_string()))?;
                    }
                }
            }
        }

        let t = &self.report.turbine;
        let [vi, vn, vo] = t.wind_thresholds_mps;
        let entries = vec![
            Entry::new(
                Mark::Box(draw::REGIME_II, draw::REGIME_II),
                format!(
                    "regime II ({} ≤ v_W < {} m/s): c*_P,γ < c*_P,opt",
                    draw::num(vi),
                    draw::num(vn)
                ),
            ),
            Entry::new(
                Mark::Box(draw::REGIME_III, draw::REGIME_III),
                format!(
                    "regime III ({} ≤ v_W < {} m/s): γ·p_T,nom < p_T,nom",
                    draw::num(vn),
                    draw::num(vo)
                ),
            ),
        ];
        legend(
            &legend_area.margin(0, 0, th.px(60.0), 0),
            &th,
            &entries,
            2,
            15.0,
        )?;
        Ok(())
    }
}
