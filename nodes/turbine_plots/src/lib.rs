//! The paper's figures (Hackl & Schechner, "Non-ideal torque control of wind turbine systems:
//! Impacts on annual energy production") as PNG and SVG, from a study [`Report`] and, for Fig. 6a,
//! the time series of a run ([`RunSeries`]).
//!
//! | name | figure |
//! |---|---|
//! | [`FIG4`] `fig4_cp_lambda3` | c_P(λ, β_opt) with the γ-scaled MPPT curves, and c_P/λ³ against the levels γ c*_P,opt/λ*³ of (10), with each λ*_γ marked |
//! | [`FIG6A`] `fig6a_time_series` | wind speed with the regime thresholds, turbine power and cumulative energy per γ over the run's time |
//! | [`FIG6B`] `fig6b_energy` | energy per γ (bars), the loss against γ = 1 annotated |
//! | [`FIG6C`] `fig6c_earnings` | earnings per γ at the tariff, the loss in EUR annotated |
//! | [`FIG7`] `fig7_loss_by_regime` | the loss against γ = 1 split into regimes II and III, in energy and as shares |
//! | [`FIG8`] `fig8_monitor` | the torque monitor over the run (true γ(t), γ̂(t) ± 2σ, WARN/ERROR alarms) and the loss per γ without and with compensation, with the share recovered |
//!
//! Rendering is pure Rust (plotters' bitmap and SVG backends); the font is the bundled DejaVu Sans
//! (`fonts/`, Bitstream Vera licence), registered once as `sans-serif`.
//!
//! ```no_run
//! use turbine_core::{Method, Turbine, study::report::Report, run_study, wind::{ReadOptions, Series}};
//! let turbine = Turbine::paper();
//! let wind = Series::parse(turbine_core::data::DEFAULT_WIND, "bundled", &ReadOptions::wind())?;
//! let study = run_study(&turbine, &wind, &[1.0, 0.9, 0.8, 0.7], Method::SteadyState)?;
//! let report = Report::new(&turbine, &wind, &study);
//! let series = turbine_plots::RunSeries::steady_state(&turbine, &wind, &[1.0, 0.9, 0.8, 0.7])?;
//! let files = turbine_plots::render_all(
//!     &report,
//!     &turbine,
//!     Some(&series),
//!     std::path::Path::new("plots"),
//!     turbine_plots::DEFAULT_SIZE,
//! )?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::path::{Path, PathBuf};
use std::sync::Once;
use std::sync::atomic::{AtomicBool, Ordering};

use plotters::coord::Shift;
use plotters::prelude::*;
use thiserror::Error;
use turbine_core::Turbine;
use turbine_core::model::turbine::ModelError;
use turbine_core::study::report::Report;
use turbine_core::wind::Series;

mod draw;
mod fig4;
mod fig6;
mod fig7;
mod fig8;

pub use fig8::{MonitorRuns, MonitorTrace, monitor_traces};

use draw::{DResult, GammaPalette};

/// A sensible figure size \[px\]: 1200 × 800.
pub const DEFAULT_SIZE: (u32, u32) = (1200, 800);
/// The smallest accepted figure size \[px\].
pub const MIN_SIZE: (u32, u32) = (320, 240);
/// The largest accepted figure size \[px\].
pub const MAX_SIZE: (u32, u32) = (10_000, 10_000);

/// Name of Fig. 4: c_P(λ, β_opt)/λ³ and the γ-shifted equilibria of (10).
pub const FIG4: &str = "fig4_cp_lambda3";
/// Name of Fig. 6a: wind speed, turbine power and energy over time.
pub const FIG6A: &str = "fig6a_time_series";
/// Name of Fig. 6b: energy per γ and the loss against γ = 1.
pub const FIG6B: &str = "fig6b_energy";
/// Name of Fig. 6c: earnings per γ and the loss in EUR.
pub const FIG6C: &str = "fig6c_earnings";
/// Name of Fig. 7: losses split by regime.
pub const FIG7: &str = "fig7_loss_by_regime";
/// Name of Fig. 8: the torque monitor over the run and the energy recovered by compensation.
pub const FIG8: &str = "fig8_monitor";

const FONT_BYTES: &[u8] = include_bytes!("../fonts/DejaVuSans.ttf");

/// Time series of one recorded or simulated run (one entry per 10-min wind sample).
#[derive(Clone, Debug, PartialEq)]
pub struct RunSeries {
    /// Start of the first sample [s since 1970-01-01 UTC].
    pub start_unix_s: f64,
    /// Duration of each sample \[s\].
    pub step_s: f64,
    /// Mean wind speed per sample [m/s] (None: missing sample).
    pub wind_speed: Vec<Option<f64>>,
    /// The turbines of the run.
    pub turbines: Vec<TurbineSeries>,
}

/// One turbine's mean electrical power per sample \[W\] (None: missing sample), aligned with
/// wind_speed.
#[derive(Clone, Debug, PartialEq)]
pub struct TurbineSeries {
    /// Its name (a namespace, or a label; may be empty).
    pub name: String,
    /// Its torque deviation factor γ.
    pub gamma: f64,
    /// Mean electrical power per sample \[W\].
    pub power_w: Vec<Option<f64>>,
}

impl RunSeries {
    /// The steady-state powers (11), (15) of each γ on a wind series, one entry per regular step
    /// from the first to the last time stamp (absent time stamps become missing samples).
    pub fn steady_state(
        turbine: &Turbine,
        wind: &Series,
        gammas: &[f64],
    ) -> Result<RunSeries, ModelError> {
        let ops = gammas
            .iter()
            .map(|&g| turbine.operating_point(g))
            .collect::<Result<Vec<_>, _>>()?;
        let step_s = wind.step_s;
        let step_ms = (step_s * 1000.0).round() as i64;
        let t0 = wind.samples.first().map_or(0, |s| s.time_ms);
        let mut speed: Vec<Option<f64>> = Vec::with_capacity(wind.len());
        for s in &wind.samples {
            let idx = if step_ms > 0 {
                ((s.time_ms - t0) as f64 / step_ms as f64).round().max(0.0) as usize
            } else {
                speed.len()
            };
            if idx >= speed.len() {
                // Bounded by the file: a time stamp far in the future cannot allocate without end.
                if idx - speed.len() > 10_000_000 {
                    continue;
                }
                speed.resize(idx + 1, None);
            }
            speed[idx] = s.value;
        }
        let turbines = ops
            .iter()
            .map(|op| TurbineSeries {
                name: String::new(),
                gamma: op.gamma,
                power_w: speed
                    .iter()
                    .map(|v| v.map(|v| turbine.steady_power(v, op)))
                    .collect(),
            })
            .collect();
        Ok(RunSeries {
            start_unix_s: t0 as f64 / 1000.0,
            step_s,
            wind_speed: speed,
            turbines,
        })
    }

    /// Number of time steps: the longest of the wind and power series.
    pub fn len(&self) -> usize {
        self.turbines
            .iter()
            .map(|t| t.power_w.len())
            .chain(std::iter::once(self.wind_speed.len()))
            .max()
            .unwrap_or(0)
    }

    /// Whether there is no sample at all.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The steps `start..start + len` only (clamped to the series).
    pub fn slice(&self, start: usize, len: usize) -> RunSeries {
        let cut = |v: &[Option<f64>]| -> Vec<Option<f64>> {
            v.iter().skip(start).take(len).copied().collect()
        };
        RunSeries {
            start_unix_s: self.start_unix_s + start as f64 * self.step_s,
            step_s: self.step_s,
            wind_speed: cut(&self.wind_speed),
            turbines: self
                .turbines
                .iter()
                .map(|t| TurbineSeries {
                    name: t.name.clone(),
                    gamma: t.gamma,
                    power_w: cut(&t.power_w),
                })
                .collect(),
        }
    }
}

/// An output format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Format {
    /// Portable Network Graphics (bitmap).
    Png,
    /// Scalable Vector Graphics (text as `<text>` elements).
    Svg,
}

impl Format {
    /// Both formats, in the order files are written.
    pub const ALL: [Format; 2] = [Format::Png, Format::Svg];

    /// The file extension, without the dot.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Png => "png",
            Format::Svg => "svg",
        }
    }
}

/// A written figure.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Figure {
    /// The figure's name, e.g. `fig4_cp_lambda3` ([`FIG4`], …).
    pub name: &'static str,
    /// The file written.
    pub path: PathBuf,
}

/// Why a figure could not be rendered.
#[derive(Debug, Error)]
pub enum PlotError {
    /// The requested size is outside [`MIN_SIZE`]..=[`MAX_SIZE`].
    #[error(
        "figure size {width}x{height} px is outside {}x{}..={}x{} px",
        MIN_SIZE.0, MIN_SIZE.1, MAX_SIZE.0, MAX_SIZE.1
    )]
    Size {
        /// Requested width.
        width: u32,
        /// Requested height.
        height: u32,
    },
    /// The output directory could not be created.
    #[error("cannot create the output directory {}: {source}", path.display())]
    Dir {
        /// The directory.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A file could not be written.
    #[error("cannot write {}: {message}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The cause.
        message: String,
    },
    /// Drawing failed before the file was written.
    #[error("cannot render {}: {message}", path.display())]
    Render {
        /// The file.
        path: PathBuf,
        /// The cause.
        message: String,
    },
    /// The run series cannot be placed on a time axis.
    #[error("invalid run series: {0}")]
    Series(String),
    /// The bundled font could not be registered.
    #[error("the bundled font (DejaVu Sans) could not be registered")]
    Font,
}

static FONT_ONCE: Once = Once::new();
static FONT_OK: AtomicBool = AtomicBool::new(false);

/// Registers the bundled DejaVu Sans as `sans-serif` (once per process).
fn ensure_font() -> Result<(), PlotError> {
    FONT_ONCE.call_once(|| {
        let ok =
            plotters::style::register_font("sans-serif", FontStyle::Normal, FONT_BYTES).is_ok();
        FONT_OK.store(ok, Ordering::SeqCst);
    });
    if FONT_OK.load(Ordering::SeqCst) {
        Ok(())
    } else {
        Err(PlotError::Font)
    }
}

/// Something that draws itself on any backend.
trait Paint {
    fn paint<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DResult<DB>;
}

fn check_size((width, height): (u32, u32)) -> Result<(), PlotError> {
    if width < MIN_SIZE.0 || height < MIN_SIZE.1 || width > MAX_SIZE.0 || height > MAX_SIZE.1 {
        return Err(PlotError::Size { width, height });
    }
    Ok(())
}

fn write<P: Paint>(
    fig: &P,
    path: &Path,
    format: Format,
    size: (u32, u32),
) -> Result<(), PlotError> {
    check_size(size)?;
    ensure_font()?;
    let render_err = |e: &dyn std::fmt::Display| PlotError::Render {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    match format {
        Format::Png => {
            let root = BitMapBackend::new(path, size).into_drawing_area();
            root.fill(&WHITE).map_err(|e| render_err(&e))?;
            fig.paint(&root).map_err(|e| render_err(&e))?;
            root.present().map_err(|e| PlotError::Write {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
        }
        Format::Svg => {
            let mut text = String::new();
            {
                let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
                root.fill(&WHITE).map_err(|e| render_err(&e))?;
                fig.paint(&root).map_err(|e| render_err(&e))?;
                root.present().map_err(|e| render_err(&e))?;
            }
            std::fs::write(path, text).map_err(|e| PlotError::Write {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
        }
    }
    Ok(())
}

/// Writes the bar chart of `kind` (Fig. 6b or 6c) in the palette `pal`.
fn write_bars(
    report: &Report,
    pal: &GammaPalette,
    kind: fig6::BarKind,
    path: &Path,
    format: Format,
    size: (u32, u32),
) -> Result<(), PlotError> {
    write(&fig6::Bars::new(report, pal, kind), path, format, size)
}

/// The γ of a report and a series, for a shared palette.
fn palette(report: &Report, series: Option<&RunSeries>) -> GammaPalette {
    GammaPalette::new(
        report
            .results
            .iter()
            .map(|r| r.gamma)
            .chain(
                series
                    .into_iter()
                    .flat_map(|s| s.turbines.iter().map(|t| t.gamma)),
            )
            .chain(std::iter::once(1.0)),
    )
}

/// Fig. 4: c_P(λ, β_opt) with the γ-scaled MPPT curves γ c*_P,opt (λ/λ*_opt)³ (the paper's view)
/// and c_P(λ, β_opt)/λ³ against the levels γ c*_P,opt/λ*_opt³ of (10), with λ*_opt and the
/// shifted equilibria λ*_γ of the report's γ marked.
pub fn render_fig4(
    report: &Report,
    turbine: &Turbine,
    path: &Path,
    format: Format,
    size: (u32, u32),
) -> Result<(), PlotError> {
    let pal = palette(report, None);
    write(&fig4::Fig4::new(report, turbine, &pal), path, format, size)
}

/// Fig. 6a: over the run's time, in three panels sharing the date axis: the wind speed with the
/// cut-in, rated and cut-out wind speeds of `turbine`, the turbine power per γ and the
/// cumulative energy per γ. The report gives the palette and the data's description.
pub fn render_fig6a(
    report: &Report,
    turbine: &Turbine,
    series: &RunSeries,
    path: &Path,
    format: Format,
    size: (u32, u32),
) -> Result<(), PlotError> {
    fig6::check_series(series)?;
    let pal = palette(report, Some(series));
    write(
        &fig6::Fig6a::new(report, turbine, series, &pal),
        path,
        format,
        size,
    )
}

/// Fig. 6b: energy per γ (bars), the loss against γ = 1 stacked on top and annotated in energy
/// and percent.
pub fn render_fig6b(
    report: &Report,
    path: &Path,
    format: Format,
    size: (u32, u32),
) -> Result<(), PlotError> {
    let pal = palette(report, None);
    write_bars(report, &pal, fig6::BarKind::Energy, path, format, size)
}

/// Fig. 6c: earnings per γ at the report's tariff (bars), the loss against γ = 1 in EUR annotated.
pub fn render_fig6c(
    report: &Report,
    path: &Path,
    format: Format,
    size: (u32, u32),
) -> Result<(), PlotError> {
    let pal = palette(report, None);
    write_bars(report, &pal, fig6::BarKind::Earnings, path, format, size)
}

/// Fig. 7: the loss against ideal control (γ = 1) per γ, split into regime II (c*_P,γ below
/// c*_P,opt) and regime III (γ p_nom below p_nom): stacked bars in energy, and the regimes' shares
/// of the loss in percent.
pub fn render_fig7(
    report: &Report,
    path: &Path,
    format: Format,
    size: (u32, u32),
) -> Result<(), PlotError> {
    write(&fig7::Fig7::new(report), path, format, size)
}

/// Fig. 8: (a) over the run's time, per γ the true torque factor γ(t) (samples without torque
/// left out), the monitor's estimate γ̂(t) with its ±2σ band and every alarm as a marker (WARN
/// an amber triangle, ERROR a crimson diamond); (b) per γ the energy lost against ideal control
/// without compensation and the residual loss with it, labelled with the share recovered (when
/// the report has no compensation, panel (b) says so).
///
/// `runs` are the monitors of panel (a), in the order of `report.results` (see
/// [`MonitorRuns::of`]). Returns what panel (a) drew ([`monitor_traces`] at this size): every
/// alarm with a finite time and γ̂ is among it.
pub fn render_fig8(
    report: &Report,
    runs: &MonitorRuns<'_>,
    path: &Path,
    format: Format,
    size: (u32, u32),
) -> Result<Vec<MonitorTrace>, PlotError> {
    check_size(size)?;
    let traces = monitor_traces(report, &runs.monitors, fig8::buckets_for(size.0));
    let pal = palette(report, None);
    write(
        &fig8::Fig8::new(report, &traces, runs, &pal),
        path,
        format,
        size,
    )?;
    Ok(traces)
}

/// Renders the figures into `out_dir` (created if needed) as `<name>.<ext>` for each format;
/// Fig. 6a only when `series` is given. Returns the figures written, in order.
pub fn render_figures(
    report: &Report,
    turbine: &Turbine,
    series: Option<&RunSeries>,
    out_dir: &Path,
    size: (u32, u32),
    formats: &[Format],
) -> Result<Vec<Figure>, PlotError> {
    render_figure_set(report, turbine, series, None, out_dir, size, formats)
}

/// As [`render_figures`], and Fig. 8 last when `monitors` is given (see [`render_fig8`]).
pub fn render_figure_set(
    report: &Report,
    turbine: &Turbine,
    series: Option<&RunSeries>,
    monitors: Option<&MonitorRuns<'_>>,
    out_dir: &Path,
    size: (u32, u32),
    formats: &[Format],
) -> Result<Vec<Figure>, PlotError> {
    check_size(size)?;
    ensure_font()?;
    if let Some(s) = series {
        fig6::check_series(s)?;
    }
    std::fs::create_dir_all(out_dir).map_err(|source| PlotError::Dir {
        path: out_dir.to_path_buf(),
        source,
    })?;
    let pal = palette(report, series);
    let mut out = Vec::new();
    let mut emit = |name: &'static str, draw: &dyn Fn(&Path, Format) -> Result<(), PlotError>| {
        for &f in formats {
            let path = out_dir.join(format!("{name}.{}", f.extension()));
            draw(&path, f)?;
            out.push(Figure { name, path });
        }
        Ok::<(), PlotError>(())
    };
    emit(FIG4, &|p, f| {
        write(&fig4::Fig4::new(report, turbine, &pal), p, f, size)
    })?;
    if let Some(s) = series {
        emit(FIG6A, &|p, f| {
            write(&fig6::Fig6a::new(report, turbine, s, &pal), p, f, size)
        })?;
    }
    emit(FIG6B, &|p, f| {
        write_bars(report, &pal, fig6::BarKind::Energy, p, f, size)
    })?;
    emit(FIG6C, &|p, f| {
        write_bars(report, &pal, fig6::BarKind::Earnings, p, f, size)
    })?;
    emit(FIG7, &|p, f| write(&fig7::Fig7::new(report), p, f, size))?;
    if let Some(runs) = monitors {
        let traces = monitor_traces(report, &runs.monitors, fig8::buckets_for(size.0));
        emit(FIG8, &|p, f| {
            write(&fig8::Fig8::new(report, &traces, runs, &pal), p, f, size)
        })?;
    }
    Ok(out)
}

/// Renders every figure into out_dir as `<name>.png` and `<name>.svg` (Fig. 6a only when series
/// is Some); returns the files written.
pub fn render_all(
    report: &Report,
    turbine: &Turbine,
    series: Option<&RunSeries>,
    out_dir: &Path,
    size: (u32, u32),
) -> Result<Vec<PathBuf>, PlotError> {
    Ok(
        render_figures(report, turbine, series, out_dir, size, &Format::ALL)?
            .into_iter()
            .map(|f| f.path)
            .collect(),
    )
}

/// A short description of a report's data for subtitles: file, period, method, availability.
fn describe(report: &Report) -> String {
    let w = &report.wind;
    let period = match (w.start.get(..10), w.end.get(..10)) {
        (Some(a), Some(b)) => format!("{a} to {b}"),
        _ => "no samples".to_string(),
    };
    let availability = if w.availability.is_finite() {
        format!("{:.2} %", 100.0 * w.availability)
    } else {
        "n/a".to_string()
    };
    format!(
        "{} · {period} · {} method · availability {availability}",
        draw::file_name(&w.path),
        report.method.as_str(),
    )
}
