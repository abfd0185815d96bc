//! Fig. 8: (a) the torque monitor over the run — the true torque factor γ(t), the estimate γ̂(t)
//! with its ±2σ band and the alarms — and (b) the energy lost per γ without and with the
//! compensating controller, labelled with the share recovered.
//!
//! The long series (52 560 samples a year per γ) are thinned by [`monitor_traces`] before
//! drawing: per pixel column the first, lowest, highest and last sample, plus — whatever the
//! thinning — the sample of every alarm. What it returns is exactly what is drawn.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};
use turbine_core::monitor::{Alarm, AlarmLevel};
use turbine_core::study::books::MonitorResult;
use turbine_core::study::closed_loop::ExtendedStudy;
use turbine_core::study::report::Report;

use crate::Paint;
use crate::draw::{
    self, DResult, GammaPalette, LineKind, Theme, axis_range, fmt_gamma, si_short, si_unit,
    tick_formatter,
};

/// One γ's monitor as Fig. 8 draws it; times in Unix seconds (a sample's end, as the monitor's
/// series has them).
#[derive(Clone, Debug, PartialEq)]
pub struct MonitorTrace {
    /// γ of the run (the report's row; NaN when the report has no row for it).
    pub gamma: f64,
    /// Points of the monitor's series (valid samples).
    pub samples: usize,
    /// Pieces of the true torque factor γ(t) = mean m_M/m_M,ref (samples without torque left
    /// out): (time, γ).
    pub truth: Vec<Vec<(f64, f64)>>,
    /// Pieces of the estimate γ̂(t): (time, γ̂). Each alarm's sample is among them.
    pub estimate: Vec<Vec<(f64, f64)>>,
    /// The ±2σ band along `estimate`: (time, γ̂ − 2σ, γ̂ + 2σ), per pixel column its envelope.
    pub band: Vec<Vec<(f64, f64, f64)>>,
    /// Every alarm with a finite time and γ̂, in time order: each one is drawn as a marker.
    pub alarms: Vec<Alarm>,
    /// Alarms that cannot be placed (time or γ̂ not finite); counted in the legend.
    pub unplaced_alarms: usize,
    /// The last estimate and its standard deviation.
    pub gamma_hat: f64,
    /// Standard deviation of the last estimate.
    pub gamma_std: f64,
    /// RMS of γ̂ − γ over the samples that updated the estimate.
    pub rms_error: Option<f64>,
}

impl MonitorTrace {
    /// Whether there is nothing to draw.
    pub fn is_empty(&self) -> bool {
        self.estimate.is_empty() && self.truth.is_empty() && self.alarms.is_empty()
    }

    /// The alarms of `level`.
    pub fn count(&self, level: AlarmLevel) -> usize {
        self.alarms.iter().filter(|a| a.level == level).count()
    }

    fn times(&self) -> impl Iterator<Item = f64> + '_ {
        self.estimate
            .iter()
            .chain(&self.truth)
            .flatten()
            .map(|p| p.0)
            .chain(self.alarms.iter().map(|a| a.at))
    }

    fn values(&self) -> impl Iterator<Item = f64> + '_ {
        self.estimate
            .iter()
            .chain(&self.truth)
            .flatten()
            .map(|p| p.1)
            .chain(self.alarms.iter().map(|a| a.gamma_hat))
    }
}

/// The monitors Fig. 8 draws: per row of `report.results` the monitor of one run (`None`: no
/// monitor ran), and whether those runs were compensated.
#[derive(Clone, Debug, Default)]
pub struct MonitorRuns<'a> {
    /// The runs' monitor findings, in the order of `report.results`.
    pub monitors: Vec<Option<&'a MonitorResult>>,
    /// Whether these are the compensated runs (the controller divided by γ̂).
    pub compensated: bool,
}

impl<'a> MonitorRuns<'a> {
    /// The runs as operated: the compensated ones when the study compensated (their monitors
    /// raise the ERROR alarms at the torque limit), else the uncompensated ones.
    pub fn of(study: &'a ExtendedStudy) -> Self {
        match &study.compensated {
            Some(runs) => MonitorRuns {
                monitors: runs.iter().map(|r| r.monitor.as_ref()).collect(),
                compensated: true,
            },
            None => MonitorRuns::uncompensated(&study.monitors),
        }
    }

    /// Uncompensated runs' monitors (as `ExtendedStudy::monitors`).
    pub fn uncompensated(monitors: &'a [Option<MonitorResult>]) -> Self {
        MonitorRuns {
            monitors: monitors.iter().map(Option::as_ref).collect(),
            compensated: false,
        }
    }

    /// Compensated runs' monitors.
    pub fn compensated(monitors: &'a [Option<MonitorResult>]) -> Self {
        MonitorRuns {
            compensated: true,
            ..MonitorRuns::uncompensated(monitors)
        }
    }

    /// Whether any run had a monitor.
    pub fn any(&self) -> bool {
        self.monitors.iter().any(Option::is_some)
    }
}

/// Pixel columns of the time axis of a figure `width` px wide (the plot's share of it).
pub(crate) fn buckets_for(width: u32) -> usize {
    (width as usize * 3 / 4).max(64)
}

/// The duration of a sample [s]: the report's step, else the series' typical spacing.
fn step_of(report: &Report, monitors: &[Option<&MonitorResult>]) -> f64 {
    let s = report.wind.step_s;
    if s.is_finite() && s > 0.0 {
        return s;
    }
    let mut diffs: Vec<f64> = monitors
        .iter()
        .flatten()
        .flat_map(|m| m.series.windows(2).map(|w| w[1].time - w[0].time))
        .filter(|d| d.is_finite() && *d > 0.0)
        .collect();
    if diffs.is_empty() {
        return 600.0;
    }
    diffs.sort_by(f64::total_cmp);
    diffs[diffs.len() / 2]
}

/// What Fig. 8 draws of each run's monitor (the runs in the order of `report.results`; `None`:
/// no monitor ran), thinned to `buckets` columns over the common time axis. Runs without a
/// monitor are left out.
pub fn monitor_traces(
    report: &Report,
    monitors: &[Option<&MonitorResult>],
    buckets: usize,
) -> Vec<MonitorTrace> {
    let buckets = buckets.max(1);
    let step = step_of(report, monitors);
    let range = draw::finite_range(monitors.iter().flatten().flat_map(|m| {
        m.series
            .iter()
            .map(|p| p.time)
            .chain(m.alarms.iter().map(|a| a.at))
    }));
    let (t0, t1) = range.unwrap_or((0.0, 1.0));
    let t0 = t0 - step;
    let width = (t1 - t0).max(step);
    // Points closer than a column or a sample apart are joined; wider gaps break the line.
    let gap = (1.5 * step).max(width / buckets as f64);
    let column = |t: f64| ((t - t0) / width * buckets as f64).floor().max(0.0) as usize;
    monitors
        .iter()
        .enumerate()
        .filter_map(|(i, m)| Some((i, (*m)?)))
        .map(|(i, m)| {
            let gamma = report.results.get(i).map_or(f64::NAN, |r| r.gamma);
            trace(gamma, m, gap, &column)
        })
        .collect()
}

fn trace(gamma: f64, m: &MonitorResult, gap: f64, column: &dyn Fn(f64) -> usize) -> MonitorTrace {
    let mut alarms: Vec<Alarm> = m
        .alarms
        .iter()
        .filter(|a| a.at.is_finite() && a.gamma_hat.is_finite())
        .copied()
        .collect();
    alarms.sort_by(|a, b| a.at.total_cmp(&b.at));
    let unplaced_alarms = m.alarms.len() - alarms.len();

    // The estimate: (time, γ̂, σ) of the samples with a finite time and γ̂, in time order.
    let mut est: Vec<(f64, f64, f64)> = m
        .series
        .iter()
        .filter(|p| p.time.is_finite() && p.gamma_hat.is_finite())
        .map(|p| (p.time, p.gamma_hat, p.gamma_std))
        .collect();
    est.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Each alarm's sample: the first ending at or after it (else the last).
    let mut forced: Vec<usize> = alarms
        .iter()
        .filter(|_| !est.is_empty())
        .map(|a| est.partition_point(|p| p.0 < a.at).min(est.len() - 1))
        .collect();
    forced.sort_unstable();
    forced.dedup();
    let mut estimate = Vec::new();
    let mut band = Vec::new();
    for piece in pieces(&est, |p| p.0, gap) {
        let keep = thin(&est, piece.clone(), |p| (p.0, p.1), column, &forced);
        estimate.push(keep.iter().map(|&k| (est[k].0, est[k].1)).collect());
        let b = envelope(&est[piece], column);
        if !b.is_empty() {
            band.push(b);
        }
    }

    // The truth, without the samples without torque; flat runs reduced to their ends.
    let mut truth_pts: Vec<(f64, f64)> = m
        .series
        .iter()
        .filter(|p| p.time.is_finite() && p.torque_factor.is_finite() && p.torque_factor != 0.0)
        .map(|p| (p.time, p.torque_factor))
        .collect();
    truth_pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut truth = Vec::new();
    for piece in pieces(&truth_pts, |p| p.0, gap) {
        let flat: Vec<(f64, f64)> = drop_flat(&truth_pts[piece]);
        let keep = thin(&flat, 0..flat.len(), |p| *p, column, &[]);
        truth.push(keep.iter().map(|&k| flat[k]).collect());
    }
    MonitorTrace {
        gamma,
        samples: m.series.len(),
        truth,
        estimate,
        band,
        alarms,
        unplaced_alarms,
        gamma_hat: m.gamma_hat,
        gamma_std: m.gamma_std,
        rms_error: m.gamma_hat_rms_error,
    }
}

/// Index ranges of runs of points no more than `gap` apart in time.
fn pieces<T>(pts: &[T], time: impl Fn(&T) -> f64, gap: f64) -> Vec<std::ops::Range<usize>> {
    let mut out = Vec::new();
    let mut start = 0;
    for i in 1..=pts.len() {
        if i == pts.len() || time(&pts[i]) - time(&pts[i - 1]) > gap {
            if i > start {
                out.push(start..i);
            }
            start = i;
        }
    }
    out
}

/// The indices of `range` kept for drawing: per column the first, lowest, highest and last point,
/// and every index of `forced` (sorted) in the range.
fn thin<T>(
    pts: &[T],
    range: std::ops::Range<usize>,
    xy: impl Fn(&T) -> (f64, f64),
    column: &dyn Fn(f64) -> usize,
    forced: &[usize],
) -> Vec<usize> {
    let mut keep: Vec<usize> = Vec::new();
    let mut i = range.start;
    while i < range.end {
        let c = column(xy(&pts[i]).0);
        let (mut lo, mut hi, mut j) = (i, i, i);
        while j < range.end && column(xy(&pts[j]).0) == c {
            let y = xy(&pts[j]).1;
            if y < xy(&pts[lo]).1 {
                lo = j;
            }
            if y > xy(&pts[hi]).1 {
                hi = j;
            }
            j += 1;
        }
        keep.extend([i, lo, hi, j - 1]);
        i = j;
    }
    keep.extend(forced.iter().filter(|k| range.contains(k)));
    keep.sort_unstable();
    keep.dedup();
    keep
}

/// The ±2σ envelope per column: (first time, min γ̂ − 2σ, max γ̂ + 2σ) and the same at the
/// column's last time; samples without a finite, non-negative σ add nothing.
fn envelope(pts: &[(f64, f64, f64)], column: &dyn Fn(f64) -> usize) -> Vec<(f64, f64, f64)> {
    let mut out: Vec<(f64, f64, f64)> = Vec::new();
    let mut i = 0;
    while i < pts.len() {
        let c = column(pts[i].0);
        let mut j = i;
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        while j < pts.len() && column(pts[j].0) == c {
            let (_, g, s) = pts[j];
            if s.is_finite() && s >= 0.0 {
                lo = lo.min(g - 2.0 * s);
                hi = hi.max(g + 2.0 * s);
            }
            j += 1;
        }
        if lo.is_finite() && hi.is_finite() {
            out.push((pts[i].0, lo, hi));
            if j - 1 > i {
                out.push((pts[j - 1].0, lo, hi));
            }
        }
        i = j;
    }
    out
}

/// A polyline without the inner points of its flat runs.
fn drop_flat(pts: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let same = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(b.abs());
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(pts.len().min(1024));
    for (i, &p) in pts.iter().enumerate() {
        let flat_before = i > 0 && same(pts[i - 1].1, p.1);
        let flat_after = i + 1 < pts.len() && same(pts[i + 1].1, p.1);
        if !(flat_before && flat_after) {
            out.push(p);
        }
    }
    out
}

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
