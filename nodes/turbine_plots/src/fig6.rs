//! Fig. 6: (a) the run over time, (b) energy and (c) earnings per γ.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};
use turbine_core::Turbine;
use turbine_core::study::report::{GammaResult, Report};

use crate::draw::{
    self, DResult, Entry, GammaPalette, LineKind, Mark, Theme, axis_range, decimate, fmt_gamma,
    legend, segments, si, si_unit, tick_formatter,
};
use crate::{Paint, PlotError, RunSeries};

/// Rejects series that cannot be put on a time axis.
pub(crate) fn check_series(s: &RunSeries) -> Result<(), PlotError> {
    if !(s.step_s > 0.0) || !s.step_s.is_finite() {
        return Err(PlotError::Series(format!(
            "step_s must be finite and > 0, got {}",
            s.step_s
        )));
    }
    if !s.start_unix_s.is_finite() {
        return Err(PlotError::Series(format!(
            "start_unix_s must be finite, got {}",
            s.start_unix_s
        )));
    }
    Ok(())
}

pub(crate) struct Fig6a<'a> {
    report: &'a Report,
    turbine: &'a Turbine,
    series: &'a RunSeries,
    pal: &'a GammaPalette,
}

impl<'a> Fig6a<'a> {
    pub(crate) fn new(
        report: &'a Report,
        turbine: &'a Turbine,
        series: &'a RunSeries,
        pal: &'a GammaPalette,
    ) -> Self {
        Fig6a {
            report,
            turbine,
            series,
            pal,
        }
    }
}

/// The threshold lines of the wind panel, styled as in the paper.
const CUT_IN: RGBColor = RGBColor(0, 130, 60);
const RATED: RGBColor = RGBColor(190, 20, 30);
const CUT_OUT: RGBColor = RGBColor(110, 30, 160);
const WIND: RGBColor = RGBColor(60, 110, 160);

/// Stroke of the dense 10-min traces, whatever the size: the bitmap backend joins thick
/// polylines with unlimited miters, which spike out of the panel at the traces' sharp turns.
const DENSE_STROKE: u32 = 1;

impl Paint for Fig6a<'_> {
    fn paint<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DResult<DB> {
        let th = Theme::new(root.dim_in_pixel());
        let s = self.series;
        let p = self.turbine.params();
        let n = s.len();
        let day = |i: usize| i as f64 * s.step_s / 86_400.0;
        let span = day(n).max(s.step_s / 86_400.0);
        let x_range = 0.0..span;
        let ticks = draw::time_ticks(s.start_unix_s, span);
        let end_s = s.start_unix_s + n as f64 * s.step_s;
        let valid_wind = s
            .wind_speed
            .iter()
            .flatten()
            .filter(|v| v.is_finite())
            .count();
        let subtitle = format!(
            "{} · {} to {} (UTC) · {n} samples of {} min, {valid_wind} with wind · {} method",
            draw::file_name(&self.report.wind.path),
            draw::iso_date(s.start_unix_s),
            draw::iso_date((end_s - 1.0).max(s.start_unix_s)),
            draw::num(s.step_s / 60.0),
            self.report.method.as_str(),
        );
        let body = draw::title(
            root,
            &th,
            "Fig. 6a — Wind profile, turbine power and energy production",
            &subtitle,
        )?;

        // Columns: plots | legends. Rows: wind, power, energy (the last with the date axis).
        let (bw, bh) = body.dim_in_pixel();
        let legend_w = th.px(250.0).min(bw as i32 / 3);
        let (plots, legends) = body.split_horizontally(bw as i32 - legend_w);
        let axis_h = th.px(56.0);
        let row = ((bh as i32 - axis_h) / 3).max(1);
        let plot_rows = plots.split_by_breakpoints([] as [i32; 0], [row, 2 * row]);
        let legend_rows = legends.split_by_breakpoints([] as [i32; 0], [row, 2 * row]);
        let y_label_w = th.px(84.0);
        let buckets = (bw as usize).max(100);
        let tick_values: Vec<f64> = ticks.iter().map(|t| t.0).collect();
        let tick_label = |x: &f64| -> String {
            ticks
                .iter()
                .find(|t| (t.0 - *x).abs() < 1e-9)
                .map_or(String::new(), |t| t.1.clone())
        };
        let no_label = |_: &f64| String::new();

        // Turbines in the order of decreasing γ: the larger powers first, the smaller on top.
        let mut turbines: Vec<_> = s.turbines.iter().filter(|t| t.gamma.is_finite()).collect();
        turbines.sort_by(|a, b| b.gamma.total_cmp(&a.gamma));
        let label = |t: &crate::TurbineSeries| {
            if t.name.is_empty() {
                format!("γ = {}", fmt_gamma(t.gamma))
            } else {
                format!("γ = {} ({})", fmt_gamma(t.gamma), t.name)
            }
        };

        // The chart of panel `i` over the run's days, with `x_label_h` px for the date labels.
        let panel_chart = |i: usize, x_label_h: i32, y_range: &std::ops::Range<f64>| {
            ChartBuilder::on(&plot_rows[i])
                .margin_top(th.px(8.0))
                .margin_left(th.px(12.0))
                .margin_right(th.px(12.0))
                .x_label_area_size(x_label_h)
                .y_label_area_size(y_label_w)
                .build_cartesian_2d(
                    draw::Ticked::new(x_range.clone(), tick_values.clone()),
                    y_range.clone(),
                )
        };
        // Panel 1: wind speed.
        {
            let thresholds = [
                (p.cut_in_wind_speed, "v_cut-in", CUT_IN, LineKind::DashDot),
                (p.rated_wind_speed, "v_nom", RATED, LineKind::Solid),
                (p.cut_out_wind_speed, "v_cut-out", CUT_OUT, LineKind::Dashed),
            ];
            let vmax = draw::finite_range(
                s.wind_speed
                    .iter()
                    .flatten()
                    .copied()
                    .chain(thresholds.iter().map(|t| t.0)),
            )
            .map_or(1.0, |r| r.1);
            let y_range = axis_range(0.0, vmax * 1.06);
            let fy = tick_formatter(&y_range);
            let mut chart = panel_chart(0, th.px(6.0), &y_range)?;
            mesh(&mut chart, &th, "wind v_W [m/s]", None, &no_label, &fy)?;
            let area = chart.plotting_area();
            let segs = segments(s.wind_speed.iter().copied(), day);
            for seg in &segs {
                area.draw(&PathElement::new(
                    decimate(seg, (0.0, span), buckets),
                    WIND.stroke_width(DENSE_STROKE),
                ))?;
            }
            for &(v, _, c, kind) in &thresholds {
                draw::data_line(
                    area,
                    (0.0, v),
                    (span, v),
                    kind,
                    c.stroke_width(th.stroke(2.0)),
                    &th,
                )?;
            }
            if segs.is_empty() {
                draw::note_in(area, &th, "no valid wind samples")?;
            }
            let mut entries = vec![Entry::new(
                Mark::Line(WIND, LineKind::Solid, 2.0),
                format!("v_W ({} min mean)", draw::num(s.step_s / 60.0)),
            )];
            for &(v, name, c, kind) in &thresholds {
                entries.push(Entry::new(
                    Mark::Line(c, kind, 2.0),
                    format!("{name} = {} m/s", draw::num(v)),
                ));
            }
            legend(
                &legend_rows[0].margin(th.px(10.0), 0, 0, 0),
                &th,
                &entries,
                1,
                14.0,
            )?;
        }

        // Panel 2: turbine power.
        let pmax = draw::finite_range(
            turbines
                .iter()
                .flat_map(|t| t.power_w.iter().flatten().copied())
                .chain([self.turbine.rated_power(), 0.0]),
        )
        .unwrap_or((0.0, 1.0));
        let (pf, punit) = si_unit(pmax.0.abs().max(pmax.1.abs()), "W");
        {
            let y_range = axis_range(pmax.0.min(0.0) / pf, pmax.1 / pf * 1.08);
            let fy = tick_formatter(&y_range);
            let mut chart = panel_chart(1, th.px(6.0), &y_range)?;
            let desc = format!("power p_T [{punit}]");
            mesh(&mut chart, &th, &desc, None, &no_label, &fy)?;
            let area = chart.plotting_area();
            let pnom = self.turbine.rated_power() / pf;
            draw::data_line(
                area,
                (0.0, pnom),
                (span, pnom),
                LineKind::Dotted,
                RGBColor(80, 80, 80).stroke_width(th.stroke(1.5)),
                &th,
            )?;
            let mut any = false;
            for t in &turbines {
                let c = self.pal.color(t.gamma);
                for seg in segments(t.power_w.iter().map(|v| v.map(|v| v / pf)), day) {
                    any = true;
                    area.draw(&PathElement::new(
                        decimate(&seg, (0.0, span), buckets),
                        c.stroke_width(DENSE_STROKE),
                    ))?;
                }
            }
            if !any {
                draw::note_in(area, &th, "no power samples")?;
            }
            let mut entries: Vec<Entry> = turbines
                .iter()
                .map(|t| {
                    Entry::new(
                        Mark::Line(self.pal.color(t.gamma), LineKind::Solid, 2.5),
                        label(t),
                    )
                })
                .collect();
            entries.push(Entry::new(
                Mark::Line(RGBColor(80, 80, 80), LineKind::Dotted, 1.5),
                format!(
                    "p_T,nom = {}",
                    draw::si_short(self.turbine.rated_power(), "W")
                ),
            ));
            legend(
                &legend_rows[1].margin(th.px(10.0), 0, 0, 0),
                &th,
                &entries,
                1,
                14.0,
            )?;
        }

        // Panel 3: cumulative energy (a missing sample adds nothing).
        {
            let hours = s.step_s / 3600.0;
            let cumulative: Vec<(f64, Vec<(f64, f64)>)> = turbines
                .iter()
                .map(|t| {
                    let mut e = 0.0;
                    let mut pts = Vec::with_capacity(t.power_w.len() + 1);
                    pts.push((0.0, 0.0));
                    for (i, v) in t.power_w.iter().enumerate() {
                        if let Some(v) = v.filter(|v| v.is_finite()) {
                            e += v * hours;
                        }
                        pts.push((day(i + 1), e));
                    }
                    (e, pts)
                })
                .collect();
            let emax = draw::finite_range(
                cumulative
                    .iter()
                    .flat_map(|c| c.1.iter().map(|p| p.1))
                    .chain([0.0]),
            )
            .unwrap_or((0.0, 1.0));
            let (ef, eunit) = si_unit(emax.0.abs().max(emax.1.abs()), "Wh");
            let y_range = axis_range(emax.0.min(0.0) / ef, emax.1 / ef * 1.08);
            let fy = tick_formatter(&y_range);
            let mut chart = panel_chart(2, axis_h, &y_range)?;
            let desc = format!("energy E_T [{eunit}]");
            mesh(&mut chart, &th, &desc, Some("date (UTC)"), &tick_label, &fy)?;
            let area = chart.plotting_area();
            for (t, (_, pts)) in turbines.iter().zip(&cumulative) {
                let scaled: Vec<(f64, f64)> = pts.iter().map(|&(x, e)| (x, e / ef)).collect();
                area.draw(&PathElement::new(
                    decimate(&scaled, (0.0, span), buckets),
                    self.pal.color(t.gamma).stroke_width(th.stroke(2.2)),
                ))?;
            }
            if turbines.is_empty() {
                draw::note_in(area, &th, "no turbines in the series")?;
            }
            let entries: Vec<Entry> = turbines
                .iter()
                .zip(&cumulative)
                .map(|(t, (e, _))| {
                    Entry::new(
                        Mark::Line(self.pal.color(t.gamma), LineKind::Solid, 2.5),
                        format!("γ = {}: {}", fmt_gamma(t.gamma), si(*e, "Wh")),
                    )
                })
                .collect();
            legend(
                &legend_rows[2].margin(th.px(10.0), 0, 0, 0),
                &th,
                &entries,
                1,
                14.0,
            )?;
        }
        Ok(())
    }
}

/// The mesh of a time panel: grid at the date ticks, labels only where asked.
fn mesh<DB: DrawingBackend, X>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, plotters::coord::types::RangedCoordf64>>,
    th: &Theme,
    y_desc: &str,
    x_desc: Option<&str>,
    x_fmt: &dyn Fn(&f64) -> String,
    y_fmt: &dyn Fn(&f64) -> String,
) -> DResult<DB>
where
    X: plotters::coord::ranged1d::Ranged<
            ValueType = f64,
            FormatOption = plotters::coord::ranged1d::DefaultFormatting,
        >,
{
    let mut m = chart.configure_mesh();
    m.y_desc(y_desc)
        .x_label_formatter(x_fmt)
        .y_label_formatter(y_fmt)
        .y_labels(6)
        .label_style(th.font(14.0))
        .axis_desc_style(th.font(15.0))
        .bold_line_style(draw::GRID_BOLD)
        .light_line_style(draw::GRID_LIGHT)
        .max_light_lines(1)
        .set_all_tick_mark_size(th.upx(5.0).max(3));
    if let Some(d) = x_desc {
        m.x_desc(d);
    }
    m.draw()
}

/// Which quantity the bars show.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum BarKind {
    Energy,
    Earnings,
}

pub(crate) struct Bars<'a> {
    report: &'a Report,
    pal: &'a GammaPalette,
    kind: BarKind,
}

impl<'a> Bars<'a> {
    pub(crate) fn new(report: &'a Report, pal: &'a GammaPalette, kind: BarKind) -> Self {
        Bars { report, pal, kind }
    }

    /// The value of a row, and its loss against γ = 1, in Wh or €.
    fn value(&self, r: &GammaResult) -> (f64, f64) {
        let tariff = self.report.turbine.tariff_eur_per_kwh;
        match self.kind {
            BarKind::Energy => (r.energy_wh, r.loss_wh),
            BarKind::Earnings => (r.earnings_eur, r.loss_wh / 1000.0 * tariff),
        }
    }

    fn fmt(&self, v: f64) -> String {
        match self.kind {
            BarKind::Energy => si(v, "Wh"),
            BarKind::Earnings => draw::euros(v),
        }
    }

    fn fmt_loss(&self, v: f64) -> String {
        match self.kind {
            BarKind::Energy => draw::si_short(v, "Wh"),
            BarKind::Earnings => draw::euros(v),
        }
    }
}

impl Paint for Bars<'_> {
    fn paint<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DResult<DB> {
        let th = Theme::new(root.dim_in_pixel());
        let rows = &self.report.results;
        let values: Vec<(f64, f64)> = rows.iter().map(|r| self.value(r)).collect();
        // The γ = 1 value: its row, else any row's value plus its loss.
        let reference = rows
            .iter()
            .zip(&values)
            .find(|(r, v)| r.gamma == 1.0 && v.0.is_finite())
            .map(|(_, v)| v.0)
            .or_else(|| values.iter().map(|v| v.0 + v.1).find(|v| v.is_finite()));
        let full_year =
            self.report.wind.samples as f64 * self.report.wind.step_s >= 360.0 * 86_400.0;
        let (title, what, base) = match self.kind {
            BarKind::Energy => (
                "Fig. 6b — Electric energy production and losses against γ = 1",
                if full_year {
                    "annual energy E_T"
                } else {
                    "energy E_T"
                },
                "Wh",
            ),
            BarKind::Earnings => (
                "Fig. 6c — Gross earnings and losses against γ = 1",
                if full_year {
                    "annual earnings"
                } else {
                    "earnings"
                },
                "€",
            ),
        };
        let mut subtitle = crate::describe(self.report);
        if self.kind == BarKind::Earnings {
            subtitle = format!(
                "feed-in tariff {} €/kWh · {subtitle}",
                draw::num(self.report.turbine.tariff_eur_per_kwh)
            );
        }
        let body = draw::title(root, &th, title, &subtitle)?;
        let range = draw::finite_range(values.iter().map(|v| v.0).chain(reference).chain([0.0]))
            .unwrap_or((0.0, 1.0));
        let (f, unit) = match self.kind {
            BarKind::Energy => si_unit(range.0.abs().max(range.1.abs()), base),
            BarKind::Earnings => {
                if range.1.abs().max(range.0.abs()) >= 1e4 {
                    (1e3, "k€".to_string())
                } else {
                    (1.0, "€".to_string())
                }
            }
        };
        let n = rows.len().max(1);
        let x_range = -0.6..(n as f64 - 0.4);
        let y_range = axis_range(range.0.min(0.0) / f, range.1 / f * 1.22);
        let fy = tick_formatter(&y_range);
        let fx = draw::gamma_labels(rows.iter().map(|r| r.gamma));
        let (bw, bh) = body.dim_in_pixel();
        let legend_h = th.px(40.0);
        let (plot, legend_area) = body.split_vertically(bh as i32 - legend_h);
        let mut chart = ChartBuilder::on(&plot)
            .margin(th.px(12.0))
            .margin_right(th.px(30.0))
            .x_label_area_size(th.px(60.0))
            .y_label_area_size(th.px(90.0))
            .build_cartesian_2d(
                draw::Ticked::new(x_range.clone(), (0..rows.len()).map(|i| i as f64).collect()),
                y_range.clone(),
            )?;
        draw::styled_mesh(
            &mut chart,
            &th,
            ("torque deviation factor γ", &format!("{what} [{unit}]")),
            (&fx, &fy),
            (16.0, 17.0),
        )
        .disable_x_mesh()
        .draw()?;
        let area = chart.plotting_area();
        if rows.is_empty() {
            draw::note_in(area, &th, "no γ in the report")?;
        }
        let half = 0.3;
        if let Some(r) = reference {
            draw::data_line(
                area,
                (x_range.start, r / f),
                (x_range.end, r / f),
                LineKind::Dashed,
                RGBColor(60, 60, 60).stroke_width(th.stroke(1.2)),
                &th,
            )?;
        }
        for (i, (row, &(v, loss))) in rows.iter().zip(&values).enumerate() {
            let x = i as f64;
            let c = self.pal.color(row.gamma);
            if !v.is_finite() {
                area.draw(
                    &(EmptyElement::at((x, y_range.start))
                        + Text::new(
                            "n/a",
                            (0, -th.px(10.0)),
                            th.text(16.0, draw::GREY_TEXT, HPos::Center, VPos::Bottom),
                        )),
                )?;
                continue;
            }
            area.draw(&Rectangle::new(
                [(x - half, 0.0), (x + half, v / f)],
                c.filled(),
            ))?;
            let mut top = v / f;
            // The loss: the part of the γ = 1 bar this γ does not reach.
            if let Some(r) = reference
                && row.gamma != 1.0
                && loss.is_finite()
                && loss > 0.0
            {
                draw::outlined_box(
                    area,
                    [(x - half, v / f), (x + half, r / f)],
                    draw::LOSS_FILL,
                    draw::LOSS.stroke_width(th.stroke(1.0)),
                )?;
                top = top.max(r / f);
            }
            let value_text = self.fmt(v);
            let loss_text = if row.gamma == 1.0 {
                "ideal control (reference)".to_string()
            } else if loss.is_finite() && row.loss_pct.is_finite() {
                let (word, l, pct) = if loss >= 0.0 {
                    ("loss", loss, row.loss_pct)
                } else {
                    ("gain", -loss, -row.loss_pct)
                };
                format!("{word} {} ({pct:.2} %)", self.fmt_loss(l))
            } else {
                String::new()
            };
            let loss_color = if row.gamma == 1.0 {
                draw::GREY_TEXT
            } else {
                draw::LOSS
            };
            draw::texts_above(
                area,
                &th,
                (x, top),
                [
                    (
                        value_text,
                        34.0,
                        th.text(17.0, draw::INK, HPos::Center, VPos::Bottom),
                    ),
                    (
                        loss_text,
                        11.0,
                        th.text(15.0, loss_color, HPos::Center, VPos::Bottom),
                    ),
                ],
            )?;
        }
        let mut entries = Vec::new();
        if let Some(r) = reference {
            entries.push(Entry::new(
                Mark::Line(RGBColor(60, 60, 60), LineKind::Dashed, 1.2),
                format!("γ = 1 (ideal): {}", self.fmt(r)),
            ));
        }
        entries.push(Entry::new(
            Mark::Box(draw::LOSS_FILL, draw::LOSS),
            "loss against γ = 1",
        ));
        let _ = bw;
        legend(
            &legend_area.margin(0, 0, th.px(110.0), 0),
            &th,
            &entries,
            2,
            15.0,
        )?;
        Ok(())
    }
}
