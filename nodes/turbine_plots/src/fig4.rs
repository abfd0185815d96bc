//! Fig. 4: the power coefficient and the γ-shifted equilibria of (10).

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};
use turbine_core::Turbine;
use turbine_core::study::report::Report;

use crate::Paint;
use crate::draw::{
    self, DResult, Entry, GammaPalette, LineKind, Mark, Theme, axis_range, fmt_gamma, legend,
    tick_formatter,
};

/// One γ and its equilibrium.
struct Equilibrium {
    gamma: f64,
    lambda: f64,
    cp: f64,
}

pub(crate) struct Fig4<'a> {
    report: &'a Report,
    turbine: &'a Turbine,
    pal: &'a GammaPalette,
}

impl<'a> Fig4<'a> {
    pub(crate) fn new(report: &'a Report, turbine: &'a Turbine, pal: &'a GammaPalette) -> Self {
        Fig4 {
            report,
            turbine,
            pal,
        }
    }
}

impl Paint for Fig4<'_> {
    fn paint<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DResult<DB> {
        let th = Theme::new(root.dim_in_pixel());
        let t = self.turbine;
        let mpp = t.mpp();
        let (lopt, cpopt, beta) = (mpp.lambda_opt, mpp.cp_opt, mpp.beta_opt_deg);
        // λ*_opt, then the report's γ (decreasing); those without a stable equilibrium noted.
        let mut gammas: Vec<f64> = self
            .report
            .results
            .iter()
            .map(|r| r.gamma)
            .filter(|g| g.is_finite() && *g > 0.0)
            .chain(std::iter::once(1.0))
            .collect();
        gammas.sort_by(|a, b| b.total_cmp(a));
        gammas.dedup();
        let mut eqs = Vec::new();
        let mut notes = Vec::new();
        for g in gammas {
            match t.operating_point(g) {
                Ok(op) if op.lambda_star.is_finite() && op.cp_star.is_finite() => {
                    eqs.push(Equilibrium {
                        gamma: g,
                        lambda: op.lambda_star,
                        cp: op.cp_star,
                    })
                }
                Ok(_) => notes.push(format!("γ = {}: no finite equilibrium", fmt_gamma(g))),
                Err(e) => notes.push(format!("γ = {}: {e}", fmt_gamma(g))),
            }
        }
        // λ range: around λ*_opt, wide enough for the stable-branch start and every λ*_γ.
        let (lmin, lmax) = t.surface().lambda_range();
        let lg = t.stable_branch_start();
        let mut lo = (0.3 * lopt).min(0.85 * lg);
        let mut hi = 1.7 * lopt;
        for e in &eqs {
            lo = lo.min(0.92 * e.lambda);
            hi = hi.max(1.08 * e.lambda);
        }
        let lo = lo.max(lmin);
        let hi = hi.min(lmax);
        let x_range = axis_range(lo, hi);
        let n = 800;
        let lam: Vec<f64> = (0..=n)
            .map(|i| x_range.start + (x_range.end - x_range.start) * i as f64 / n as f64)
            .collect();
        let cp: Vec<(f64, f64)> = lam
            .iter()
            .map(|&l| (l, t.cp(l, beta)))
            .filter(|p| p.1.is_finite())
            .collect();
        // c_P/λ³ in units of 10⁻³.
        let k = cpopt / lopt.powi(3);
        let cpl3: Vec<(f64, f64)> = cp
            .iter()
            .map(|&(l, c)| (l, 1e3 * c / l.powi(3)))
            .filter(|p| p.1.is_finite())
            .collect();

        let subtitle = format!(
            "c_P: {} · β_opt = {}° · λ*_opt = {:.4} · c*_P,opt = {:.4} · γ_max = {:.3}",
            t.surface().name(),
            draw::num(beta),
            lopt,
            cpopt,
            t.gamma_max()
        );
        let body = draw::title(
            root,
            &th,
            "Fig. 4 — Power coefficient and the γ-shifted equilibria λ*_γ of eq. (10)",
            &subtitle,
        )?;
        let (_, body_h) = body.dim_in_pixel();
        let rows = (eqs.len() + 2 + notes.len()).div_ceil(2) as f64;
        let legend_h = th.px(14.0 + 26.0 * rows);
        let (panels, legend_area) = body.split_vertically(body_h as i32 - legend_h);
        let halves = panels.split_evenly((1, 2));
        // Panel `i` over λ: its caption, y range and description.
        let panel = |i: usize,
                     caption: &str,
                     y_range: &std::ops::Range<f64>,
                     y_desc: &str|
         -> Result<_, DrawingAreaErrorKind<DB::ErrorType>> {
            let fy = tick_formatter(y_range);
            let fx = tick_formatter(&x_range);
            let mut chart = draw::captioned_chart(
                &halves[i],
                &th,
                (caption, 16.0),
                [10.0, 22.0, 52.0, 70.0],
                x_range.clone(),
                y_range.clone(),
            )?;
            draw::styled_mesh(
                &mut chart,
                &th,
                ("tip-speed ratio λ [1]", y_desc),
                (&fx, &fy),
                (14.0, 16.0),
            )
            .draw()?;
            Ok(chart)
        };

        // (a) c_P(λ, β_opt) and γ c*_P,opt (λ/λ*_opt)³.
        {
            let y_top = finite_max(cp.iter().map(|p| p.1)).max(cpopt) * 1.15;
            let y_range = axis_range(0.0, y_top);
            let chart = panel(
                0,
                "(a) c_P(λ, β_opt) and the MPPT curves γ·c*_P,opt·(λ/λ*_opt)³",
                &y_range,
                "power coefficient c_P [1]",
            )?;
            let area = chart.plotting_area();
            for e in &eqs {
                let c = self.pal.color(e.gamma);
                // γ c*/λ*³ λ³, up to where it leaves the plot.
                let l_top = (y_range.end / (e.gamma * k)).cbrt().min(x_range.end);
                let pts: Vec<(f64, f64)> = (0..=200)
                    .map(|i| {
                        let l = x_range.start.max(0.0)
                            + (l_top - x_range.start.max(0.0)) * i as f64 / 200.0;
                        (l, e.gamma * k * l.powi(3))
                    })
                    .filter(|p| p.1 >= y_range.start && p.1 <= y_range.end)
                    .collect();
                area.draw(&PathElement::new(pts, c.stroke_width(th.stroke(1.6))))?;
            }
            for seg in above(&cp, y_range.start) {
                area.draw(&PathElement::new(seg, BLACK.stroke_width(th.stroke(2.6))))?;
            }
            for e in &eqs {
                let c = self.pal.color(e.gamma);
                draw::data_line(
                    area,
                    (e.lambda, y_range.start),
                    (e.lambda, e.cp),
                    LineKind::Dotted,
                    c.stroke_width(th.stroke(1.5)),
                    &th,
                )?;
                area.draw(&Circle::new((e.lambda, e.cp), th.upx(5.5), c.filled()))?;
                area.draw(&Circle::new(
                    (e.lambda, e.cp),
                    th.upx(5.5),
                    BLACK.stroke_width(1),
                ))?;
            }
            // The maximum power point.
            area.draw(
                &(EmptyElement::at((lopt, cpopt))
                    + Text::new(
                        format!("MPP (λ*_opt, c*_P,opt) = ({lopt:.3}, {cpopt:.3})"),
                        (-th.px(8.0), -th.px(12.0)),
                        th.text(14.0, draw::INK, HPos::Right, VPos::Bottom),
                    )),
            )?;
        }

        // (b) c_P(λ, β_opt)/λ³ against γ c*_P,opt/λ*_opt³.
        {
            let y_top = finite_max(cpl3.iter().map(|p| p.1)).max(1e3 * k) * 1.15;
            let y_range = axis_range(0.0, y_top);
            let chart = panel(
                1,
                "(b) eq. (10): c_P(λ, β_opt)/λ³ = γ·c*_P,opt/λ*_opt³",
                &y_range,
                "c_P(λ, β_opt)/λ³ [10⁻³]",
            )?;
            let area = chart.plotting_area();
            // Left of argmax c_P/λ³ the MPPT loop is unstable.
            if lg > x_range.start && lg < x_range.end {
                area.draw(&Rectangle::new(
                    [(x_range.start, y_range.start), (lg, y_range.end)],
                    RGBColor(236, 236, 236).filled(),
                ))?;
                area.draw(
                    &(EmptyElement::at((x_range.start, y_range.end))
                        + Text::new(
                            "unstable",
                            (th.px(6.0), th.px(6.0)),
                            th.text(14.0, draw::GREY_TEXT, HPos::Left, VPos::Top),
                        )),
                )?;
            }
            for e in &eqs {
                let c = self.pal.color(e.gamma);
                let level = 1e3 * e.gamma * k;
                draw::data_line(
                    area,
                    (x_range.start, level),
                    (x_range.end, level),
                    LineKind::Solid,
                    c.stroke_width(th.stroke(1.6)),
                    &th,
                )?;
            }
            for seg in above(&cpl3, y_range.start) {
                area.draw(&PathElement::new(seg, BLACK.stroke_width(th.stroke(2.6))))?;
            }
            for e in &eqs {
                let c = self.pal.color(e.gamma);
                let level = 1e3 * e.gamma * k;
                draw::data_line(
                    area,
                    (e.lambda, y_range.start),
                    (e.lambda, level),
                    LineKind::Dotted,
                    c.stroke_width(th.stroke(1.5)),
                    &th,
                )?;
                area.draw(&Circle::new((e.lambda, level), th.upx(5.5), c.filled()))?;
                area.draw(&Circle::new(
                    (e.lambda, level),
                    th.upx(5.5),
                    BLACK.stroke_width(1),
                ))?;
            }
        }

        // Legend under both panels.
        let mut entries = vec![
            Entry::new(
                Mark::Line(BLACK, LineKind::Solid, 2.6),
                "c_P(λ, β_opt) in (a), c_P(λ, β_opt)/λ³ in (b)",
            ),
            Entry::new(
                Mark::Box(RGBColor(236, 236, 236), RGBColor(200, 200, 200)),
                format!("unstable: λ < argmax c_P/λ³ = {lg:.3}"),
            ),
        ];
        for e in &eqs {
            let drop = 100.0 * (1.0 - e.cp / cpopt);
            let what = if e.gamma == 1.0 {
                "ideal".to_string()
            } else {
                format!("c_P −{drop:.2} %")
            };
            entries.push(Entry::new(
                Mark::LineDot(self.pal.color(e.gamma), 1.6),
                format!(
                    "γ = {}: λ*_γ = {:.4}, c*_P,γ = {:.4} ({what})",
                    fmt_gamma(e.gamma),
                    e.lambda,
                    e.cp
                ),
            ));
        }
        for n in notes {
            entries.push(Entry::new(Mark::None, n));
        }
        let legend_area = legend_area.margin(0, 0, th.px(60.0), th.px(20.0));
        legend(&legend_area, &th, &entries, 2, 15.0)?;
        Ok(())
    }
}

fn finite_max(v: impl Iterator<Item = f64>) -> f64 {
    draw::finite_range(v).map_or(1.0, |r| r.1)
}

/// The runs of a curve at or above `floor` (where a c_P table or formula turns negative).
fn above(points: &[(f64, f64)], floor: f64) -> Vec<Vec<(f64, f64)>> {
    draw::segments(points.iter().map(|p| (p.1 >= floor).then_some(p.1)), |i| {
        points[i].0
    })
}
