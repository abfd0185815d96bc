//! Renders the figures from a real study of the bundled wind data and checks the files.
//!
//! Set `TURBINE_PLOTS_KEEP=DIR` to keep the rendered files (one sub-folder per test) for a look.
//! Figures 4–7 here, Fig. 8 (the torque monitor and the energy recovered) in `fig8.rs`.

mod fig8;

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use turbine_core::study::report::Report;
use turbine_core::wind::{ReadOptions, Series};
use turbine_core::{Method, Turbine, run_study};
use turbine_plots::{
    DEFAULT_SIZE, FIG4, FIG6A, FIG6B, FIG6C, FIG7, Format, PlotError, RunSeries, TurbineSeries,
    render_all, render_fig6b, render_figures,
};

const GAMMAS: [f64; 4] = [1.0, 0.9, 0.8, 0.7];

struct Fixture {
    turbine: Turbine,
    wind: Series,
    report: Report,
    year: RunSeries,
}

/// The steady-state study of the bundled year, built once.
fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let turbine = Turbine::paper();
        let wind = Series::parse(
            turbine_core::data::DEFAULT_WIND,
            turbine_core::data::DEFAULT_WIND_NAME,
            &ReadOptions::wind(),
        )
        .unwrap();
        let study = run_study(&turbine, &wind, &GAMMAS, Method::SteadyState).unwrap();
        let report = Report::new(&turbine, &wind, &study);
        let year = RunSeries::steady_state(&turbine, &wind, &GAMMAS).unwrap();
        Fixture {
            turbine,
            wind,
            report,
            year,
        }
    })
}

/// A month of the run (January).
fn month() -> RunSeries {
    fixture().year.slice(0, 31 * 144)
}

/// Where a test writes: a temporary folder, or `$TURBINE_PLOTS_KEEP/<test>`.
struct Out {
    _tmp: Option<tempfile::TempDir>,
    path: PathBuf,
}

fn out_dir(test: &str) -> Out {
    match std::env::var_os("TURBINE_PLOTS_KEEP") {
        Some(base) => {
            let path = PathBuf::from(base).join(test);
            std::fs::create_dir_all(&path).unwrap();
            Out { _tmp: None, path }
        }
        None => {
            let tmp = tempfile::tempdir().unwrap();
            let path = tmp.path().to_path_buf();
            Out {
                _tmp: Some(tmp),
                path,
            }
        }
    }
}

/// Decodes a PNG: (width, height, RGB pixels).
fn decode_png(path: &Path) -> (u32, u32, Vec<[u8; 3]>) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.bit_depth, png::BitDepth::Eight, "{}", path.display());
    let channels = info.color_type.samples();
    assert!(channels >= 3, "{}: {:?}", path.display(), info.color_type);
    let pixels = buf[..info.buffer_size()]
        .chunks_exact(channels)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    (info.width, info.height, pixels)
}

/// The PNG has the size asked for and is a drawing: enough ink, several colours.
fn check_png(path: &Path, size: (u32, u32), min_ink: f64, min_colours: usize) {
    let (w, h, px) = decode_png(path);
    assert_eq!((w, h), size, "{}", path.display());
    let background = [255u8, 255, 255];
    let ink = px.iter().filter(|p| **p != background).count() as f64 / px.len() as f64;
    assert!(
        ink >= min_ink,
        "{}: only {:.2} % of the pixels are not background",
        path.display(),
        100.0 * ink
    );
    let colours: HashSet<[u8; 3]> = px
        .iter()
        .map(|p| [p[0] >> 4, p[1] >> 4, p[2] >> 4])
        .collect();
    assert!(
        colours.len() >= min_colours,
        "{}: {} colours",
        path.display(),
        colours.len()
    );
}

/// A minimal XML check: one root `<svg>`, every tag closed in order, attribute quotes balanced.
fn check_svg(path: &Path, size: (u32, u32), texts: &[&str]) -> String {
    let svg = std::fs::read_to_string(path).unwrap();
    let body = svg.trim();
    let start = body.find("<svg").expect("an <svg> element");
    assert!(body[..start].trim().is_empty() || body.starts_with("<?xml"));
    assert!(body.ends_with("</svg>"), "{}", path.display());
    let head = &body[start..body[start..].find('>').unwrap() + start];
    assert!(
        head.contains(&format!("width=\"{}\"", size.0))
            && head.contains(&format!("height=\"{}\"", size.1)),
        "{}: {head}",
        path.display()
    );
    let mut stack: Vec<String> = Vec::new();
    let mut rest = &body[start..];
    while let Some(i) = rest.find('<') {
        let j = rest[i..].find('>').expect("an unclosed tag") + i;
        let tag = &rest[i + 1..j];
        assert!(
            !tag.contains('<'),
            "{}: `<` inside a tag: {tag}",
            path.display()
        );
        assert_eq!(tag.matches('"').count() % 2, 0, "{}: {tag}", path.display());
        if let Some(name) = tag.strip_prefix('/') {
            assert_eq!(
                stack.pop().as_deref(),
                Some(name.trim()),
                "{}",
                path.display()
            );
        } else if !tag.ends_with('/') && !tag.starts_with('?') && !tag.starts_with('!') {
            let name = tag
                .split_whitespace()
                .next()
                .unwrap_or_default()
                .to_string();
            stack.push(name);
        }
        let text = &rest[j + 1..rest[j + 1..].find('<').map_or(rest.len(), |k| k + j + 1)];
        assert!(
            !text.contains('>') && !text.contains("& "),
            "{}: {text}",
            path.display()
        );
        rest = &rest[j + 1..];
    }
    assert!(stack.is_empty(), "{}: unclosed {stack:?}", path.display());
    for t in texts {
        assert!(svg.contains(t), "{} lacks the text {t:?}", path.display());
    }
    svg
}

/// The axis labels (and a few other texts) each figure must carry.
fn labels(name: &str, energy_unit: &str) -> Vec<String> {
    let v: Vec<&str> = match name {
        FIG4 => vec![
            "Fig. 4",
            "tip-speed ratio λ [1]",
            "power coefficient c_P [1]",
            "c_P(λ, β_opt)/λ³ [10⁻³]",
            "γ = 0.7: λ*_γ = 7.6697",
        ],
        FIG6A => vec![
            "Fig. 6a",
            "wind v_W [m/s]",
            "power p_T [MW]",
            "date (UTC)",
            "v_cut-in = 4 m/s",
            "v_nom = 11 m/s",
            "v_cut-out = 25 m/s",
            "γ = 0.9",
        ],
        FIG6B => vec!["Fig. 6b", "torque deviation factor γ", "γ = 0.8", "loss"],
        FIG6C => vec!["Fig. 6c", "torque deviation factor γ", "€", "loss"],
        FIG7 => vec![
            "Fig. 7",
            "torque deviation factor γ",
            "share of the loss [%]",
            "regime II",
            "regime III",
        ],
        _ => panic!("unknown figure {name}"),
    };
    let mut v: Vec<String> = v.into_iter().map(String::from).collect();
    if name == FIG6A {
        v.push(format!("energy E_T [{energy_unit}]"));
    }
    v
}

#[test]
fn renders_every_figure_of_the_bundled_year_and_a_month() {
    let f = fixture();
    let out = out_dir("year_report_month_series");
    let series = month();
    let files = render_all(
        &f.report,
        &f.turbine,
        Some(&series),
        &out.path,
        DEFAULT_SIZE,
    )
    .unwrap();
    let names: Vec<String> = files
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    let expect: Vec<String> = [FIG4, FIG6A, FIG6B, FIG6C, FIG7]
        .iter()
        .flat_map(|n| [format!("{n}.png"), format!("{n}.svg")])
        .collect();
    assert_eq!(names, expect);
    for p in &files {
        assert!(p.starts_with(&out.path) && p.is_file(), "{}", p.display());
        let name = p.file_stem().unwrap().to_str().unwrap();
        match p.extension().unwrap().to_str().unwrap() {
            "png" => check_png(p, DEFAULT_SIZE, 0.04, 8),
            "svg" => {
                let texts = labels(name, "MWh");
                let texts: Vec<&str> = texts.iter().map(String::as_str).collect();
                check_svg(p, DEFAULT_SIZE, &texts);
            }
            e => panic!("unexpected extension {e}"),
        }
    }
    // January: daily ticks on the date axis; the report's annual values on the bars.
    let svg = std::fs::read_to_string(out.path.join("fig6a_time_series.svg")).unwrap();
    assert!(svg.contains("1 Jan 2014"), "no date tick");
    let svg = std::fs::read_to_string(out.path.join("fig6b_energy.svg")).unwrap();
    assert!(svg.contains("annual energy E_T [GWh]"));
    assert!(svg.contains("3.221 GWh"), "γ = 1 energy");
    assert!(svg.contains("loss 220.6 MWh (6.85 %)"), "γ = 0.7 loss");
    let svg = std::fs::read_to_string(out.path.join("fig6c_earnings.svg")).unwrap();
    assert!(svg.contains("annual earnings [k€]"));
    assert!(svg.contains("257 641 €"));
    let svg = std::fs::read_to_string(out.path.join("fig7_loss_by_regime.svg")).unwrap();
    assert!(
        svg.contains("II: 54.8 %") && svg.contains("III: 45.2 %"),
        "γ = 0.7 split"
    );
}

#[test]
fn full_year_series_has_monthly_ticks_and_annual_energies() {
    let f = fixture();
    let out = out_dir("year_series");
    let figs = render_figures(
        &f.report,
        &f.turbine,
        Some(&f.year),
        &out.path,
        DEFAULT_SIZE,
        &[Format::Svg, Format::Png],
    )
    .unwrap();
    let fig6a: Vec<_> = figs.iter().filter(|f| f.name == FIG6A).collect();
    assert_eq!(fig6a.len(), 2);
    assert_eq!(fig6a[0].path.extension().unwrap(), "svg");
    let svg = check_svg(
        &fig6a[0].path,
        DEFAULT_SIZE,
        &["energy E_T [GWh]", "Jan 2014", "Feb", "Dec"],
    );
    // The legend's final energies are the report's.
    for r in &f.report.results {
        let e = format!("{:.3} GWh", r.energy_wh / 1e9);
        assert!(svg.contains(&e), "{e}");
    }
    // Min/max decimation keeps the SVG small.
    assert!(svg.len() < 3_000_000, "{} bytes", svg.len());
    check_png(&fig6a[1].path, DEFAULT_SIZE, 0.10, 8);
}

#[test]
fn steady_state_series_integrates_to_the_report() {
    let f = fixture();
    let s = &f.year;
    assert_eq!(s.len(), f.wind.len());
    assert_eq!(s.step_s, 600.0);
    assert_eq!(s.start_unix_s, 1_388_534_400.0);
    assert_eq!(s.wind_speed.iter().flatten().count(), f.wind.valid());
    for (t, r) in s.turbines.iter().zip(&f.report.results) {
        assert_eq!(t.gamma, r.gamma);
        let e: f64 = t
            .power_w
            .iter()
            .flatten()
            .map(|p| p * s.step_s / 3600.0)
            .sum();
        assert!(
            (e - r.energy_wh).abs() < 1e-6 * r.energy_wh,
            "γ = {}",
            t.gamma
        );
    }
    let m = month();
    assert_eq!(m.len(), 31 * 144);
    assert_eq!(m.turbines.len(), 4);
    let later = s.slice(144, 10);
    assert_eq!(later.start_unix_s, s.start_unix_s + 86_400.0);
    assert_eq!(later.wind_speed[..], s.wind_speed[144..154]);
    assert!(s.slice(usize::MAX / 2, 10).is_empty());
}

#[test]
fn sizes_are_honoured() {
    let f = fixture();
    let out = out_dir("sizes");
    for size in [(640, 480), (1600, 900), (320, 240), (2400, 1600)] {
        let p = out.path.join(format!("fig6b_{}x{}.png", size.0, size.1));
        render_fig6b(&f.report, &p, Format::Png, size).unwrap();
        check_png(&p, size, 0.04, 6);
        let files = render_all(
            &f.report,
            &f.turbine,
            Some(&month()),
            &out.path.join(format!("{}x{}", size.0, size.1)),
            size,
        )
        .unwrap();
        for p in files.iter().filter(|p| p.extension().unwrap() == "png") {
            check_png(p, size, 0.02, 6);
        }
    }
    for bad in [(0, 0), (100, 800), (1200, 100), (20_000, 800)] {
        let p = out.path.join("bad.png");
        let e = render_fig6b(&f.report, &p, Format::Png, bad).unwrap_err();
        assert!(matches!(e, PlotError::Size { .. }), "{e}");
        assert!(!p.exists());
    }
}

/// A report on a few samples of constant wind, with the given γ.
fn small_report(turbine: &Turbine, gammas: &[f64], wind: f64) -> (Series, Report) {
    let mut text = String::from("time,ws\n");
    for i in 0..6 {
        text.push_str(&format!("{},{wind}\n", 1_400_000_000 + i * 600));
    }
    let series = Series::parse(&text, "const.csv", &ReadOptions::wind()).unwrap();
    let study = run_study(turbine, &series, gammas, Method::SteadyState).unwrap();
    (series.clone(), Report::new(turbine, &series, &study))
}

#[test]
fn odd_inputs_give_labelled_plots_not_panics() {
    let f = fixture();
    let t = &f.turbine;
    let out = out_dir("odd");
    let check_all = |files: &[PathBuf], size| {
        for p in files {
            if p.extension().unwrap() == "png" {
                check_png(p, size, 0.01, 3);
            } else {
                check_svg(p, size, &["Fig."]);
            }
        }
    };
    // An empty series; one without turbines and all wind missing; one whose power is all NaN.
    let empty = RunSeries {
        start_unix_s: 0.0,
        step_s: 600.0,
        wind_speed: vec![],
        turbines: vec![],
    };
    let files = render_all(
        &f.report,
        t,
        Some(&empty),
        &out.path.join("empty"),
        DEFAULT_SIZE,
    )
    .unwrap();
    check_all(&files, DEFAULT_SIZE);
    let svg = std::fs::read_to_string(out.path.join("empty/fig6a_time_series.svg")).unwrap();
    assert!(svg.contains("no valid wind samples") && svg.contains("no turbines in the series"));
    let missing = RunSeries {
        start_unix_s: 1_388_534_400.0,
        step_s: 600.0,
        wind_speed: vec![None; 500],
        turbines: vec![TurbineSeries {
            name: "/turbine_g07".into(),
            gamma: 0.7,
            power_w: vec![Some(f64::NAN); 400],
        }],
    };
    let files = render_all(
        &f.report,
        t,
        Some(&missing),
        &out.path.join("missing"),
        DEFAULT_SIZE,
    )
    .unwrap();
    check_all(&files, DEFAULT_SIZE);
    let svg = std::fs::read_to_string(out.path.join("missing/fig6a_time_series.svg")).unwrap();
    assert!(svg.contains("no valid wind samples") && svg.contains("no power samples"));
    assert!(svg.contains("γ = 0.7 (/turbine_g07)"));
    // One sample, and a series of a γ the report does not have.
    let one = RunSeries {
        start_unix_s: 1_388_534_400.0,
        step_s: 600.0,
        wind_speed: vec![Some(30.0)],
        turbines: vec![TurbineSeries {
            name: String::new(),
            gamma: 1.3,
            power_w: vec![Some(-5e3)],
        }],
    };
    let files = render_all(
        &f.report,
        t,
        Some(&one),
        &out.path.join("one"),
        DEFAULT_SIZE,
    )
    .unwrap();
    check_all(&files, DEFAULT_SIZE);

    // A report with γ = 1 only: nothing lost.
    let (_, only_one) = small_report(t, &[1.0], 8.0);
    let files = render_all(&only_one, t, None, &out.path.join("gamma1"), DEFAULT_SIZE).unwrap();
    assert_eq!(files.len(), 8, "no Fig. 6a without a series");
    check_all(&files, DEFAULT_SIZE);
    let svg = std::fs::read_to_string(out.path.join("gamma1/fig7_loss_by_regime.svg")).unwrap();
    assert!(svg.contains("nothing lost"));
    let svg = std::fs::read_to_string(out.path.join("gamma1/fig6b_energy.svg")).unwrap();
    assert!(
        svg.contains("energy E_T [kWh]") || svg.contains("energy E_T [MWh]"),
        "short run, no 'annual'"
    );

    // γ without γ = 1 in the results, γ above 1, no wind in regimes II/III.
    let (_, gains) = small_report(t, &[1.2, 0.8], 14.0);
    let files = render_all(&gains, t, None, &out.path.join("gains"), DEFAULT_SIZE).unwrap();
    check_all(&files, DEFAULT_SIZE);
    let svg = std::fs::read_to_string(out.path.join("gains/fig6b_energy.svg")).unwrap();
    assert!(svg.contains("gain"), "γ = 1.2 gains in regime III");
    assert!(
        svg.contains("γ = 1 (ideal)"),
        "the reference is derived from the losses"
    );
    let (_, calm) = small_report(t, &[1.0, 0.9], 2.0);
    let files = render_all(&calm, t, None, &out.path.join("calm"), DEFAULT_SIZE).unwrap();
    check_all(&files, DEFAULT_SIZE);
    assert!(
        std::fs::read_to_string(out.path.join("calm/fig7_loss_by_regime.svg"))
            .unwrap()
            .contains("no loss")
    );

    // NaN and infinities in the report, no results at all.
    let mut nan = f.report.clone();
    nan.results[1].energy_wh = f64::NAN;
    nan.results[1].earnings_eur = f64::INFINITY;
    nan.results[2].loss_wh = f64::NAN;
    nan.results[2].loss_by_regime_wh.ii = f64::NAN;
    nan.results[3].loss_pct = f64::NEG_INFINITY;
    nan.results[3].gamma = f64::NAN;
    nan.wind.availability = f64::NAN;
    let files = render_all(&nan, t, Some(&month()), &out.path.join("nan"), DEFAULT_SIZE).unwrap();
    check_all(&files, DEFAULT_SIZE);
    let mut none = f.report.clone();
    none.results.clear();
    none.wind.start.clear();
    let files = render_all(&none, t, None, &out.path.join("none"), DEFAULT_SIZE).unwrap();
    check_all(&files, DEFAULT_SIZE);
    assert!(
        std::fs::read_to_string(out.path.join("none/fig6b_energy.svg"))
            .unwrap()
            .contains("no γ in the report")
    );
}

#[test]
fn invalid_series_is_an_error() {
    let f = fixture();
    let out = out_dir("invalid_series");
    for (start, step) in [
        (0.0, 0.0),
        (0.0, f64::NAN),
        (f64::INFINITY, 600.0),
        (0.0, -600.0),
    ] {
        let s = RunSeries {
            start_unix_s: start,
            step_s: step,
            wind_speed: vec![Some(5.0)],
            turbines: vec![],
        };
        let e = render_all(&f.report, &f.turbine, Some(&s), &out.path, DEFAULT_SIZE).unwrap_err();
        assert!(matches!(e, PlotError::Series(_)), "{e}");
    }
}

#[test]
fn unwritable_out_dir_is_an_error_naming_it() {
    let f = fixture();
    let tmp = tempfile::tempdir().unwrap();
    // A path below a regular file cannot be a directory (also for root).
    let file = tmp.path().join("not_a_dir");
    std::fs::write(&file, "x").unwrap();
    let dir = file.join("plots");
    let e = render_all(&f.report, &f.turbine, None, &dir, DEFAULT_SIZE).unwrap_err();
    assert!(
        matches!(e, PlotError::Dir { ref path, .. } if *path == dir),
        "{e:?}"
    );
    assert!(e.to_string().contains(&dir.display().to_string()), "{e}");
}

#[test]
fn unwritable_file_is_an_error_naming_it() {
    let f = fixture();
    let tmp = tempfile::tempdir().unwrap();
    for ext in ["png", "svg"] {
        let dir = tmp.path().join(ext);
        // A directory where the figure's file should go.
        let blocked = dir.join(format!("{FIG6B}.{ext}"));
        std::fs::create_dir_all(&blocked).unwrap();
        let e = render_all(&f.report, &f.turbine, None, &dir, DEFAULT_SIZE).unwrap_err();
        assert!(
            matches!(e, PlotError::Write { ref path, .. } if *path == blocked),
            "{e:?}"
        );
        assert!(
            e.to_string().contains(&blocked.display().to_string()),
            "{e}"
        );
        // The figures before it were written.
        assert!(dir.join(format!("{FIG4}.png")).is_file());
    }
}

#[test]
fn dense_traces_stay_in_their_panel_at_large_sizes() {
    // Thick polylines get unlimited miter joins in the bitmap backend: the power trace of a year
    // once spiked up through the wind panel at 2400 x 1600. No γ = 0.7 pixel may reach it.
    let f = fixture();
    let out = out_dir("large");
    let size = (2400, 1600);
    let path = out.path.join("fig6a.png");
    turbine_plots::render_fig6a(&f.report, &f.turbine, &f.year, &path, Format::Png, size).unwrap();
    let (w, _, px) = decode_png(&path);
    // Layout at scale 2: title 144 px, then three rows of (1456 - 112) / 3 = 448 px.
    let red = [204u8, 50, 40];
    let wind_rows = 160..570;
    let plot_cols = 0..(2400 - 500);
    let leaks = wind_rows
        .flat_map(|y| plot_cols.clone().map(move |x| (x, y)))
        .filter(|&(x, y)| px[(y * w + x) as usize] == red)
        .count();
    assert_eq!(leaks, 0, "γ = 0.7 pixels in the wind panel");
    // ... while the power panel below does have them.
    let power = (600..1030)
        .flat_map(|y| plot_cols.clone().map(move |x| (x, y)))
        .filter(|&(x, y)| px[(y * w + x) as usize] == red)
        .count();
    assert!(power > 10_000, "{power}");
}
