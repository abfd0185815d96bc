//! Fig. 8: (a) the torque monitor over the run — the true torque factor γ(t), the estimate γ̂(t)
//! with its ±2σ band and the alarms — and (b) the energy lost per γ without and with the
//! compensating controller, labelled with the share recovered.
//!
//! The long series (52 560 samples a year per γ) are thinned by [`monitor_traces`] before
//! drawing: per pixel column the first, lowest, highest and last sample, plus — whatever the
//! thinning — the sample of every alarm. What it returns is exactly what is drawn. The traces are
//! made in `traces.rs`, drawn here.

mod traces;

pub(crate) use traces::buckets_for;
pub use traces::{MonitorRuns, MonitorTrace, monitor_traces};

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};
use turbine_core::monitor::AlarmLevel;
use turbine_core::study::report::Report;

use crate::Paint;
use crate::draw::{
    self, DResult, GammaPalette, LineKind, Theme, axis_range, fmt_gamma, si_short, si_unit,
    tick_formatter,
};

pub(crate) struct Fig8<'a> {
    report: &'a Report,
    traces: &'a [MonitorTrace],
    /// Whether any run had a monitor.
    monitored: bool,
    /// Whether the runs drawn were compensated.
    compensated: bool,
    pal: &'a GammaPalette,
}

impl<'a> Fig8<'a> {
    pub(crate) fn new(
        report: &'a Report,
        traces: &'a [MonitorTrace],
        runs: &MonitorRuns<'_>,
        pal: &'a GammaPalette,
    ) -> Self {
        Fig8 {
            report,
            traces,
            monitored: runs.any(),
            compensated: runs.compensated,
            pal,
        }
    }
}

/// The true torque factor's line.
const TRUTH: RGBColor = RGBColor(35, 35, 35);
/// WARN markers: amber triangles.
const WARN_FILL: RGBColor = RGBColor(255, 200, 0);
/// ERROR markers: crimson diamonds.
const ERROR_FILL: RGBColor = RGBColor(200, 0, 60);
/// Other levels (not expected among alarms): grey circles.
const OTHER_FILL: RGBColor = RGBColor(160, 160, 160);
/// Residual loss with compensation.
const RESIDUAL: RGBColor = RGBColor(70, 110, 160);
/// The recovered share.
const RECOVERED: RGBColor = RGBColor(0, 125, 60);
/// Stroke of the dense γ̂ traces (see Fig. 6a: thick bitmap polylines spike at sharp turns).
const DENSE_STROKE: u32 = 1;

/// A legend sample of Fig. 8.
enum Sample {
    Line(RGBColor, LineKind, f64),
    Band(RGBColor),
    Box(RGBColor, RGBColor),
    Alarm(AlarmLevel),
    None,
}

/// The polygon (pixel offsets) and fill of an alarm marker.
fn marker_shape(level: AlarmLevel, th: &Theme) -> (Vec<(i32, i32)>, RGBColor) {
    let s = th.px(7.0).max(4);
    match level {
        AlarmLevel::Warn => (
            vec![
                (0, -s - s / 3),
                (s + s / 6, s * 2 / 3),
                (-s - s / 6, s * 2 / 3),
            ],
            WARN_FILL,
        ),
        AlarmLevel::Error => (
            vec![(0, -s - 1), (s + 1, 0), (0, s + 1), (-s - 1, 0)],
            ERROR_FILL,
        ),
        AlarmLevel::Ok | AlarmLevel::Stale => {
            let r = f64::from(s) * 0.8;
            (
                (0..12)
                    .map(|k| {
                        let a = f64::from(k) * std::f64::consts::TAU / 12.0;
                        ((r * a.cos()).round() as i32, (r * a.sin()).round() as i32)
                    })
                    .collect(),
                OTHER_FILL,
            )
        }
    }
}

/// Draws a marker at a data point of a chart or a pixel of a plain area, `dx` px to the right.
fn draw_marker<DB: DrawingBackend, CT: CoordTranslate>(
    area: &DrawingArea<DB, CT>,
    at: CT::From,
    level: AlarmLevel,
    dx: i32,
    th: &Theme,
) -> DResult<DB>
where
    CT::From: Clone,
{
    let (shape, fill) = marker_shape(level, th);
    let shape: Vec<(i32, i32)> = shape.into_iter().map(|(x, y)| (x + dx, y)).collect();
    let mut closed = shape.clone();
    closed.push(shape[0]);
    area.draw(
        &(EmptyElement::at(at)
            + Polygon::new(shape, fill.filled())
            + PathElement::new(closed, BLACK.stroke_width(th.stroke(1.0)))),
    )
}

/// A legend of Fig. 8's samples, one entry a row.
fn legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    th: &Theme,
    entries: &[(Sample, String)],
    font_size: f64,
) -> DResult<DB> {
    let row_h = th.px(font_size * 1.7);
    let sample_w = th.px(34.0);
    for (r, (sample, text)) in entries.iter().enumerate() {
        let x = th.px(6.0);
        let y = th.px(4.0) + r as i32 * row_h + row_h / 2;
        let text_x = x + sample_w + th.px(8.0);
        match *sample {
            Sample::Line(c, kind, w) => draw::line_px(
                area,
                (x, y),
                (x + sample_w, y),
                kind,
                c.stroke_width(th.stroke(w)),
                th,
            )?,
            Sample::Band(c) => {
                let h = th.px(7.0);
                area.draw(&Rectangle::new(
                    [(x, y - h), (x + sample_w, y + h)],
                    c.mix(0.22).filled(),
                ))?;
                area.draw(&PathElement::new(
                    vec![(x, y), (x + sample_w, y)],
                    c.stroke_width(th.stroke(1.5)),
                ))?;
            }
            Sample::Box(fill, border) => {
                let h = th.px(8.0);
                area.draw(&Rectangle::new(
                    [(x, y - h), (x + sample_w, y + h)],
                    fill.filled(),
                ))?;
                area.draw(&Rectangle::new(
                    [(x, y - h), (x + sample_w, y + h)],
                    border.stroke_width(th.stroke(1.0)),
                ))?;
            }
            Sample::Alarm(level) => draw_marker(area, (x + sample_w / 2, y), level, 0, th)?,
            Sample::None => {}
        }
        let color = if matches!(sample, Sample::None) {
            draw::GREY_TEXT
        } else {
            draw::INK
        };
        area.draw(&Text::new(
            text.clone(),
            (text_x, y),
            th.text(font_size, color, HPos::Left, VPos::Center),
        ))?;
    }
    Ok(())
}

impl Paint for Fig8<'_> {
    fn paint<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DResult<DB> {
        let th = Theme::new(root.dim_in_pixel());
        let mut subtitle = crate::describe(self.report);
        if let Some(s) = &self.report.scenario {
            let faults = s.faults.as_deref().map_or("no faults".to_string(), |f| {
                format!("faults {}", draw::file_name(f))
            });
            let comp = if s.compensate {
                "compensated"
            } else {
                "uncompensated"
            };
            subtitle = format!("{subtitle} · {faults} · {comp}");
        }
        let body = draw::title(
            root,
            &th,
            "Fig. 8 — Torque monitor: γ(t), its estimate γ_est(t) and alarms; energy recovered per γ",
            &subtitle,
        )?;
        let (bw, bh) = body.dim_in_pixel();
        let legend_w = th.px(300.0).min(bw as i32 / 3);
        let (plots, legends) = body.split_horizontally(bw as i32 - legend_w);
        let split = (f64::from(bh) * 0.57).round() as i32;
        let (top, bottom) = plots.split_vertically(split);
        let (legend_top, legend_bottom) = legends.split_vertically(split);
        self.panel_a(&top, &legend_top, &th)?;
        self.panel_b(&bottom, &legend_bottom, &th)
    }
}

impl Fig8<'_> {
    fn panel_a<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        legend_area: &DrawingArea<DB, Shift>,
        th: &Theme,
    ) -> DResult<DB> {
        let mut traces: Vec<&MonitorTrace> = self.traces.iter().collect();
        traces.sort_by(|a, b| b.gamma.total_cmp(&a.gamma));
        let step = if self.report.wind.step_s.is_finite() && self.report.wind.step_s > 0.0 {
            self.report.wind.step_s
        } else {
            600.0
        };
        let times = draw::finite_range(traces.iter().flat_map(|t| t.times()));
        let (t0, span_days) = match times {
            Some((a, b)) => (a - step, ((b - a + step) / 86_400.0).max(step / 86_400.0)),
            None => (f64::NAN, 1.0),
        };
        let day = |t: f64| (t - t0) / 86_400.0;
        let ticks = draw::time_ticks(t0, span_days);
        let tick_values: Vec<f64> = ticks.iter().map(|t| t.0).collect();
        let tick_label = |x: &f64| -> String {
            ticks
                .iter()
                .find(|t| (t.0 - *x).abs() < 1e-9)
                .map_or(String::new(), |t| t.1.clone())
        };
        let (lo, hi) =
            draw::finite_range(traces.iter().flat_map(|t| t.values())).unwrap_or((0.0, 1.0));
        let pad = (hi - lo).max(0.05);
        let y_range = axis_range(lo - 0.08 * pad, hi + 0.14 * pad);
        let fy = tick_formatter(&y_range);
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!(
                    "(a) true torque factor γ(t), the monitor's estimate γ_est(t) ± 2σ and its alarms — {} runs",
                    if self.compensated {
                        "compensated"
                    } else {
                        "uncompensated"
                    }
                ),
                th.font(16.0),
            )
            .margin_top(th.px(6.0))
            .margin_left(th.px(12.0))
            .margin_right(th.px(12.0))
            .x_label_area_size(th.px(50.0))
            .y_label_area_size(th.px(76.0))
            .build_cartesian_2d(
                draw::Ticked::new(0.0..span_days, tick_values),
                y_range.clone(),
            )?;
        chart
            .configure_mesh()
            .x_desc("date (UTC)")
            .y_desc("torque factor γ, γ_est [1]")
            .x_label_formatter(&tick_label)
            .y_label_formatter(&fy)
            .y_labels(7)
            .label_style(th.font(14.0))
            .axis_desc_style(th.font(15.0))
            .bold_line_style(draw::GRID_BOLD)
            .light_line_style(draw::GRID_LIGHT)
            .max_light_lines(1)
            .set_all_tick_mark_size(th.upx(5.0).max(3))
            .draw()?;
        let plot = chart.plotting_area();
        let clamp = |y: f64| y.clamp(y_range.start, y_range.end);
        // Bands first, then the estimates, the truth and, on top, the alarms.
        for t in &traces {
            let c = self.pal.color(t.gamma);
            for b in &t.band {
                let mut poly: Vec<(f64, f64)> = b.iter().map(|p| (day(p.0), clamp(p.2))).collect();
                poly.extend(b.iter().rev().map(|p| (day(p.0), clamp(p.1))));
                if b.len() == 1 {
                    // A lone sample: a short bar.
                    let w = step / 86_400.0 / 2.0;
                    let (x, l, h) = (day(b[0].0), clamp(b[0].1), clamp(b[0].2));
                    poly = vec![(x - w, h), (x + w, h), (x + w, l), (x - w, l)];
                }
                plot.draw(&Polygon::new(poly, c.mix(0.22).filled()))?;
            }
        }
        for t in &traces {
            let c = self.pal.color(t.gamma);
            for piece in &t.estimate {
                let pts: Vec<(f64, f64)> = piece.iter().map(|p| (day(p.0), clamp(p.1))).collect();
                if pts.len() == 1 {
                    plot.draw(&Circle::new(pts[0], th.upx(2.5), c.filled()))?;
                } else {
                    plot.draw(&PathElement::new(pts, c.stroke_width(DENSE_STROKE)))?;
                }
            }
        }
        for t in &traces {
            for piece in &t.truth {
                if piece.len() == 1 {
                    let p = (day(piece[0].0), piece[0].1);
                    plot.draw(&Circle::new(p, th.upx(1.5), TRUTH.filled()))?;
                }
                for w in piece.windows(2) {
                    draw::data_line(
                        plot,
                        (day(w[0].0), w[0].1),
                        (day(w[1].0), w[1].1),
                        LineKind::Dashed,
                        TRUTH.stroke_width(th.stroke(1.5)),
                        th,
                    )?;
                }
            }
        }
        // No marker hides another: a trace's alarms in time order, each shifted right past the
        // markers of the trace it would cover (a WARN and the ERROR an hour later, a year wide).
        let size = 2 * th.px(7.0).max(4) + 2;
        let mut placed: Vec<(AlarmLevel, (f64, f64), i32)> = Vec::new();
        for t in &traces {
            let mut taken: Vec<(i32, i32)> = Vec::new();
            for a in &t.alarms {
                let at = (day(a.at), clamp(a.gamma_hat));
                let (px, py) = plot.map_coordinate(&at);
                let mut dx = 0;
                while dx < 64 * size
                    && taken
                        .iter()
                        .any(|&(x, y)| (px + dx - x).abs() < size && (py - y).abs() < size)
                {
                    dx += size;
                }
                taken.push((px + dx, py));
                placed.push((a.level, at, dx));
            }
        }
        // ERROR above WARN above anything else.
        for level in [
            AlarmLevel::Ok,
            AlarmLevel::Stale,
            AlarmLevel::Warn,
            AlarmLevel::Error,
        ] {
            for &(_, at, dx) in placed.iter().filter(|p| p.0 == level) {
                draw_marker(plot, at, level, dx, th)?;
            }
        }
        if !self.monitored {
            draw::note_in(
                plot,
                th,
                "no torque monitor in this study (run without --no-monitor)",
            )?;
        } else if traces.iter().all(|t| t.is_empty()) {
            draw::note_in(
                plot,
                th,
                "no monitor samples (no valid estimate or torque factor)",
            )?;
        }

        // Legend: per γ its colour and findings, then the line styles and the markers.
        let mut entries: Vec<(Sample, String)> = Vec::new();
        let detailed = traces.len() <= 4;
        for t in &traces {
            let c = self.pal.color(t.gamma);
            let est = if t.gamma_hat.is_finite() {
                format!(
                    "γ_est = {:.4} ± {}",
                    t.gamma_hat,
                    draw::sig(2.0 * t.gamma_std, 2)
                )
            } else {
                "γ_est n/a".to_string()
            };
            entries.push((
                Sample::Band(c),
                format!("γ = {}: {est}", fmt_gamma(t.gamma)),
            ));
            if detailed {
                let mut note = format!(
                    "{} WARN, {} ERROR",
                    t.count(AlarmLevel::Warn),
                    t.count(AlarmLevel::Error)
                );
                let other = t.alarms.len() - t.count(AlarmLevel::Warn) - t.count(AlarmLevel::Error);
                if other > 0 {
                    note.push_str(&format!(", {other} other"));
                }
                if t.unplaced_alarms > 0 {
                    note.push_str(&format!(" (+{} n/a)", t.unplaced_alarms));
                }
                if let Some(e) = t.rms_error.filter(|e| e.is_finite()) {
                    note.push_str(&format!(" · RMS {}", draw::sig(e, 2)));
                }
                entries.push((Sample::None, note));
            }
        }
        entries.push((
            Sample::Line(TRUTH, LineKind::Dashed, 1.5),
            "true γ(t) = m_M/m_M,ref".to_string(),
        ));
        entries.push((
            Sample::Alarm(AlarmLevel::Warn),
            "WARN: deviation detected".to_string(),
        ));
        entries.push((
            Sample::Alarm(AlarmLevel::Error),
            "ERROR: … at the torque limit".to_string(),
        ));
        if traces
            .iter()
            .flat_map(|t| &t.alarms)
            .any(|a| !matches!(a.level, AlarmLevel::Warn | AlarmLevel::Error))
        {
            entries.push((Sample::Alarm(AlarmLevel::Stale), "other level".to_string()));
        }
        entries.push((
            Sample::None,
            "band, ±: 2σ of γ_est (last above)".to_string(),
        ));
        legend(
            &legend_area.margin(th.px(30.0), 0, 0, 0),
            th,
            &entries,
            14.0,
        )
    }

    fn panel_b<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        legend_area: &DrawingArea<DB, Shift>,
        th: &Theme,
    ) -> DResult<DB> {
        let rows = &self.report.results;
        let compensated = rows.iter().any(|r| r.compensation.is_some());
        let bars: Vec<(f64, Option<f64>)> = rows
            .iter()
            .map(|r| {
                (
                    r.loss_wh,
                    r.compensation.as_ref().map(|c| c.residual_loss_wh),
                )
            })
            .collect();
        let (lo, hi) = draw::finite_range(
            bars.iter()
                .flat_map(|&(a, b)| [Some(a), b])
                .flatten()
                .chain([0.0]),
        )
        .unwrap_or((0.0, 1.0));
        let (f, unit) = si_unit(lo.abs().max(hi.abs()), "Wh");
        let y_range = axis_range(lo.min(0.0) / f * 1.15, hi / f * 1.38);
        let fy = tick_formatter(&y_range);
        let n = rows.len().max(1);
        let x_range = -0.6..(n as f64 - 0.4);
        let fx = draw::gamma_labels(rows.iter().map(|r| r.gamma));
        let caption = if compensated || rows.is_empty() {
            "(b) energy lost against ideal control (γ = 1), without and with compensation"
                .to_string()
        } else {
            "(b) energy lost against ideal control (γ = 1) — no compensated runs (study without --compensate)"
                .to_string()
        };
        let mut chart = draw::captioned_chart(
            area,
            th,
            (&caption, 16.0),
            [10.0, 12.0, 44.0, 76.0],
            draw::Ticked::new(x_range.clone(), (0..rows.len()).map(|i| i as f64).collect()),
            y_range.clone(),
        )?;
        draw::styled_mesh(
            &mut chart,
            th,
            (
                "torque deviation factor γ",
                &format!("energy loss [{unit}]"),
            ),
            (&fx, &fy),
            (14.0, 15.0),
        )
        .disable_x_mesh()
        .draw()?;
        let plot = chart.plotting_area();
        if rows.is_empty() {
            draw::note_in(plot, th, "no γ in the report")?;
        }
        let half = if compensated { 0.17 } else { 0.25 };
        let offset = if compensated { 0.19 } else { 0.0 };
        let value_style = th.text(13.0, draw::INK, HPos::Center, VPos::Bottom);
        let bar = |x: f64, v: f64, fill: RGBColor, border: RGBColor| -> DResult<DB> {
            if !v.is_finite() {
                return plot.draw(
                    &(EmptyElement::at((x, 0.0))
                        + Text::new(
                            "n/a",
                            (0, -th.px(4.0)),
                            th.text(13.0, draw::GREY_TEXT, HPos::Center, VPos::Bottom),
                        )),
                );
            }
            draw::outlined_box(
                plot,
                [(x - half, 0.0), (x + half, v / f)],
                fill,
                border.stroke_width(th.stroke(1.0)),
            )?;
            plot.draw(
                &(EmptyElement::at((x, (v / f).max(0.0)))
                    + Text::new(si_short(v, "Wh"), (0, -th.px(3.0)), value_style.clone())),
            )
        };
        for (i, (r, &(lost, residual))) in rows.iter().zip(&bars).enumerate() {
            let x = i as f64;
            bar(x - offset, lost, draw::LOSS_FILL, draw::LOSS)?;
            let Some(residual) = residual else {
                continue;
            };
            bar(x + offset, residual, RESIDUAL, RESIDUAL)?;
            let top = [lost, residual]
                .into_iter()
                .filter(|v| v.is_finite())
                .fold(0.0f64, f64::max);
            let (text, color) = match r.compensation.as_ref().and_then(|c| c.recovered_pct) {
                Some(p) if p.is_finite() => (format!("recovered {p:.1} %"), RECOVERED),
                Some(_) => ("recovered n/a".to_string(), draw::GREY_TEXT),
                None => ("no loss to recover".to_string(), draw::GREY_TEXT),
            };
            plot.draw(
                &(EmptyElement::at((x, top / f))
                    + Text::new(
                        text,
                        (0, -th.px(22.0)),
                        th.text(14.0, color, HPos::Center, VPos::Bottom),
                    )),
            )?;
        }
        let mut entries = vec![(
            Sample::Box(draw::LOSS_FILL, draw::LOSS),
            "lost without compensation".to_string(),
        )];
        if compensated {
            entries.push((
                Sample::Box(RESIDUAL, RESIDUAL),
                "residual loss, compensated".to_string(),
            ));
            let limit = rows
                .iter()
                .filter_map(|r| r.compensation.as_ref())
                .map(|c| c.max_torque_pu)
                .find(|v| v.is_finite());
            entries.push((
                Sample::None,
                "recovered: share of the loss won back".to_string(),
            ));
            if let Some(l) = limit {
                entries.push((
                    Sample::None,
                    format!("torque limit {} × m_M,nom", draw::num(l)),
                ));
            }
        } else {
            entries.push((Sample::None, "compensation: not run".to_string()));
        }
        legend(
            &legend_area.margin(th.px(40.0), 0, 0, 0),
            th,
            &entries,
            14.0,
        )
    }
}
