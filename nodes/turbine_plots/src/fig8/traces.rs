//! Fig. 8's data: each γ's monitor series thinned to the figure's pixel columns, alarms kept.

use turbine_core::monitor::{Alarm, AlarmLevel};
use turbine_core::study::books::MonitorResult;
use turbine_core::study::closed_loop::ExtendedStudy;
use turbine_core::study::report::Report;

use crate::draw;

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

    pub(super) fn times(&self) -> impl Iterator<Item = f64> + '_ {
        self.estimate
            .iter()
            .chain(&self.truth)
            .flatten()
            .map(|p| p.0)
            .chain(self.alarms.iter().map(|a| a.at))
    }

    pub(super) fn values(&self) -> impl Iterator<Item = f64> + '_ {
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
