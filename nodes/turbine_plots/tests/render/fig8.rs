//! Fig. 8: the torque monitor and the energy recovered.

use super::*;
use turbine_core::faults::FaultScenario;
use turbine_core::monitor::{Alarm, AlarmLevel};
use turbine_core::study::books::{MonitorPoint, MonitorResult};
use turbine_core::study::closed_loop::{ExtendedStudy, Extensions, run_extended_study};
use turbine_core::study::report::ScenarioInfo;
use turbine_plots::{
    FIG8, MonitorRuns, MonitorTrace, monitor_traces, render_fig8, render_figure_set,
};

struct MonitorFixture {
    report: Report,
    study: ExtendedStudy,
}

/// The first 40 days of the bundled year with a torque step to 0.9 on 20 January, monitored
/// and compensated (steady-state), built once.
fn monitored() -> &'static MonitorFixture {
    static F: OnceLock<MonitorFixture> = OnceLock::new();
    F.get_or_init(|| {
        let f = fixture();
        let wind = f.wind.truncated(40 * 144);
        let scenario = FaultScenario::parse(
            "torque:\n  - at: 2014-01-20T00:00:00Z\n    scale: 0.9\n",
            "step.yaml",
        )
        .unwrap();
        let ext = Extensions {
            scenario,
            monitor: Some(Default::default()),
            compensate: true,
            ..Default::default()
        };
        let study =
            run_extended_study(&f.turbine, &wind, &GAMMAS, Method::SteadyState, &ext).unwrap();
        let report = study.report(
            &f.turbine,
            &wind,
            ScenarioInfo {
                faults: Some("scenarios/step.yaml".into()),
                seed: 0,
                compensate: true,
                wind_model: "10-min means held (the paper's)".into(),
                turbulence_intensity: 0.0,
                turbulence_seed: 1,
            },
        );
        MonitorFixture { report, study }
    })
}

/// Every placeable alarm of `m` is in the trace, and the trace passes through its sample.
fn assert_alarms_kept(m: &MonitorResult, t: &MonitorTrace) {
    let placeable: Vec<&Alarm> = m
        .alarms
        .iter()
        .filter(|a| a.at.is_finite() && a.gamma_hat.is_finite())
        .collect();
    assert_eq!(t.alarms.len(), placeable.len(), "γ = {}", t.gamma);
    assert_eq!(t.unplaced_alarms, m.alarms.len() - placeable.len());
    let mut series: Vec<&MonitorPoint> = m
        .series
        .iter()
        .filter(|p| p.time.is_finite() && p.gamma_hat.is_finite())
        .collect();
    series.sort_by(|a, b| a.time.total_cmp(&b.time));
    for a in placeable {
        assert!(t.alarms.contains(a), "alarm {a:?} not drawn");
        if series.is_empty() {
            continue;
        }
        let k = series
            .partition_point(|p| p.time < a.at)
            .min(series.len() - 1);
        let p = (series[k].time, series[k].gamma_hat);
        assert!(
            t.estimate.iter().flatten().any(|q| *q == p),
            "the sample {p:?} of alarm {a:?} was thinned away"
        );
    }
}

#[test]
fn fig8_of_a_monitored_compensated_study() {
    let m = monitored();
    let f = fixture();
    let out = out_dir("fig8_study");
    // The runs as operated: the compensated ones.
    let runs = MonitorRuns::of(&m.study);
    assert!(runs.compensated);
    let figs = render_figure_set(
        &m.report,
        &f.turbine,
        None,
        Some(&runs),
        &out.path,
        DEFAULT_SIZE,
        &Format::ALL,
    )
    .unwrap();
    let names: Vec<&str> = figs.iter().map(|f| f.name).collect();
    assert_eq!(
        names,
        [
            FIG4, FIG4, FIG6B, FIG6B, FIG6C, FIG6C, FIG7, FIG7, FIG8, FIG8
        ]
    );
    let png = out.path.join(format!("{FIG8}.png"));
    check_png(&png, DEFAULT_SIZE, 0.05, 10);
    let svg = check_svg(
        &out.path.join(format!("{FIG8}.svg")),
        DEFAULT_SIZE,
        &[
            "Fig. 8",
            "date (UTC)",
            "torque factor γ, γ_est [1]",
            "torque deviation factor γ",
            "energy loss [",
            "WARN",
            "ERROR",
            "lost without compensation",
            "residual loss, compensated",
            "recovered ",
            "22 Jan",
            "faults step.yaml",
            "compensated runs",
        ],
    );
    // The step is seen: alarms were raised, and each one is drawn at its sample.
    let traces = monitor_traces(&m.report, &runs.monitors, 900);
    assert_eq!(traces.len(), GAMMAS.len());
    let mut alarms = 0;
    for (t, mon) in traces.iter().zip(&runs.monitors) {
        let mon = mon.unwrap();
        assert_alarms_kept(mon, t);
        alarms += t.alarms.len();
        // Compensating, the torque reference reaches the converter's limit: ERROR.
        assert!(
            t.count(AlarmLevel::Error) >= 1,
            "γ = {}: {:?}",
            t.gamma,
            t.alarms
        );
        // Thinned: at most 4 points a column and the alarms' samples.
        let n: usize = t.estimate.iter().map(Vec::len).sum();
        assert!(n <= 4 * 900 + t.alarms.len(), "{n} points");
        // The truth is the study's γ, then 0.9 γ after the step.
        let truth: Vec<f64> = t.truth.iter().flatten().map(|p| p.1).collect();
        assert!(
            truth.iter().any(|g| (g - t.gamma).abs() < 1e-6),
            "γ = {}",
            t.gamma
        );
        assert!(truth.iter().any(|g| (g - 0.9 * t.gamma).abs() < 1e-6));
    }
    assert!(alarms >= 2 * GAMMAS.len(), "a WARN and an ERROR per γ");
    // Uncompensated, the same study shows the WARN of the deviation only.
    let plain = MonitorRuns::uncompensated(&m.study.monitors);
    for (t, mon) in monitor_traces(&m.report, &plain.monitors, 900)
        .iter()
        .zip(&plain.monitors)
    {
        assert_alarms_kept(mon.unwrap(), t);
        assert!(t.count(AlarmLevel::Warn) >= 1, "γ = {}", t.gamma);
    }
    let p = out.path.join("uncompensated.svg");
    render_fig8(&m.report, &plain, &p, Format::Svg, DEFAULT_SIZE).unwrap();
    check_svg(&p, DEFAULT_SIZE, &["uncompensated runs", "recovered "]);
    // The recovered shares of the report are on the bars.
    for r in &m.report.results {
        if let Some(p) = r.compensation.as_ref().and_then(|c| c.recovered_pct) {
            let text = format!("recovered {p:.1} %");
            assert!(svg.contains(&text), "{text}");
        }
    }
    // The figure's own return value is the same thinning at its size.
    let p = out.path.join("direct.svg");
    let drawn = render_fig8(&m.report, &runs, &p, Format::Svg, DEFAULT_SIZE).unwrap();
    assert_eq!(drawn, monitor_traces(&m.report, &runs.monitors, 900));
}

/// A year of 10-min samples of one γ: noisy γ̂ around the truth, a step, calm samples without
/// torque, and alarms at arbitrary (not extreme) samples.
fn synthetic_year(gamma: f64, alarms_every: usize) -> MonitorResult {
    let t0 = 1_388_534_400.0;
    let n = 52_560;
    let mut series = Vec::with_capacity(n);
    let mut alarms = Vec::new();
    for i in 0..n {
        let truth = if i < n / 2 { gamma } else { 0.9 * gamma };
        // Deterministic noise, ±0.01.
        let noise = (((i * 7919) % 1000) as f64 / 1000.0 - 0.5) * 0.02;
        let time = t0 + (i + 1) as f64 * 600.0;
        let gamma_hat = truth + noise;
        series.push(MonitorPoint {
            time,
            gamma_hat,
            gamma_std: 0.004,
            torque_factor: if i % 9 == 4 { 0.0 } else { truth },
        });
        if i % alarms_every == 17 {
            alarms.push(Alarm {
                at: time - 300.0,
                level: if i % (2 * alarms_every) == 17 {
                    AlarmLevel::Warn
                } else {
                    AlarmLevel::Error
                },
                gamma_hat,
            });
        }
    }
    MonitorResult {
        gamma_hat: series.last().unwrap().gamma_hat,
        gamma_std: 0.004,
        gamma_hat_rms_error: Some(0.006),
        alarms,
        series,
    }
}

#[test]
fn fig8_thinning_keeps_every_alarm() {
    let f = fixture();
    let monitors: Vec<Option<MonitorResult>> = GAMMAS
        .iter()
        .map(|&g| Some(synthetic_year(g, 997)))
        .collect();
    let runs = MonitorRuns::uncompensated(&monitors);
    for buckets in [64, 900, 3000] {
        let traces = monitor_traces(&f.report, &runs.monitors, buckets);
        assert_eq!(traces.len(), 4);
        for (t, m) in traces.iter().zip(&monitors) {
            let m = m.as_ref().unwrap();
            assert_eq!(t.samples, 52_560);
            assert!(m.alarms.len() > 50);
            assert_alarms_kept(m, t);
            let n: usize = t.estimate.iter().map(Vec::len).sum();
            assert!(
                n <= 4 * buckets + m.alarms.len(),
                "{n} points for {buckets}"
            );
            assert!(n < 52_560 / 4, "thinned: {n}");
            // Min/max per column: the extremes of the noise survive.
            let (lo, hi) = t
                .estimate
                .iter()
                .flatten()
                .fold((f64::MAX, f64::MIN), |(l, h), p| (l.min(p.1), h.max(p.1)));
            let (mlo, mhi) = m.series.iter().fold((f64::MAX, f64::MIN), |(l, h), p| {
                (l.min(p.gamma_hat), h.max(p.gamma_hat))
            });
            assert_eq!((lo, hi), (mlo, mhi));
            // No-torque samples are not on the truth line; it is the two levels only.
            assert!(t.truth.iter().flatten().all(|p| p.1 != 0.0));
            assert!(
                t.band
                    .iter()
                    .flatten()
                    .all(|b| b.1 <= b.2 && (b.2 - b.1) >= 4.0 * 0.004 - 1e-12)
            );
        }
    }
    // The figure says how many alarms there are of each level.
    let out = out_dir("fig8_synthetic");
    let p = out.path.join("fig8.svg");
    let drawn = render_fig8(&f.report, &runs, &p, Format::Svg, DEFAULT_SIZE).unwrap();
    let svg = check_svg(&p, DEFAULT_SIZE, &["Fig. 8", "no compensated runs"]);
    let t = &drawn[0];
    let text = format!(
        "{} WARN, {} ERROR",
        t.count(AlarmLevel::Warn),
        t.count(AlarmLevel::Error)
    );
    assert!(svg.contains(&text), "{text}");
    let png = out.path.join("fig8.png");
    render_fig8(&f.report, &runs, &png, Format::Png, DEFAULT_SIZE).unwrap();
    check_png(&png, DEFAULT_SIZE, 0.05, 10);
}

#[test]
fn fig8_sizes_are_honoured() {
    let m = monitored();
    let runs = MonitorRuns::of(&m.study);
    let out = out_dir("fig8_sizes");
    for size in [(320, 240), (640, 480), (1600, 900), (2400, 1600)] {
        let p = out.path.join(format!("fig8_{}x{}.png", size.0, size.1));
        render_fig8(&m.report, &runs, &p, Format::Png, size).unwrap();
        check_png(&p, size, 0.03, 6);
        let p = p.with_extension("svg");
        render_fig8(&m.report, &runs, &p, Format::Svg, size).unwrap();
        check_svg(&p, size, &["Fig. 8"]);
    }
    for bad in [(0, 0), (100, 800), (20_000, 800)] {
        let p = out.path.join("bad.png");
        let e = render_fig8(&m.report, &runs, &p, Format::Png, bad).unwrap_err();
        assert!(matches!(e, PlotError::Size { .. }), "{e}");
        assert!(!p.exists());
    }
}

#[test]
fn fig8_odd_inputs_give_labelled_plots_not_panics() {
    let f = fixture();
    let m = monitored();
    let out = out_dir("fig8_odd");
    let render = |name: &str, report: &Report, monitors: &[Option<MonitorResult>]| {
        let p = out.path.join(format!("{name}.svg"));
        let runs = MonitorRuns::uncompensated(monitors);
        let traces = render_fig8(report, &runs, &p, Format::Svg, DEFAULT_SIZE).unwrap();
        let png = p.with_extension("png");
        render_fig8(report, &runs, &png, Format::Png, DEFAULT_SIZE).unwrap();
        check_png(&png, DEFAULT_SIZE, 0.01, 3);
        (check_svg(&p, DEFAULT_SIZE, &["Fig. 8"]), traces)
    };
    // No monitor at all.
    for (name, monitors) in [("none", vec![]), ("no_monitor", vec![None; 4])] {
        let (svg, traces) = render(name, &f.report, &monitors);
        assert!(traces.is_empty());
        assert!(svg.contains("no torque monitor in this study"), "{name}");
        assert!(svg.contains("no compensated runs"), "{name}");
    }
    // Monitors without samples, and with nothing but NaN and no torque.
    let nan_point = MonitorPoint {
        time: f64::NAN,
        gamma_hat: f64::NAN,
        gamma_std: f64::NAN,
        torque_factor: f64::NAN,
    };
    let calm = MonitorPoint {
        time: 1_388_535_000.0,
        gamma_hat: f64::INFINITY,
        gamma_std: -1.0,
        torque_factor: 0.0,
    };
    let odd = MonitorResult {
        gamma_hat: f64::NAN,
        gamma_std: f64::NAN,
        gamma_hat_rms_error: Some(f64::NAN),
        alarms: vec![Alarm {
            at: f64::NAN,
            level: AlarmLevel::Error,
            gamma_hat: 0.9,
        }],
        series: vec![nan_point, calm],
    };
    let (svg, traces) = render(
        "empty_series",
        &f.report,
        &[Some(MonitorResult::default()), Some(odd)],
    );
    assert_eq!(traces.len(), 2);
    assert!(traces.iter().all(MonitorTrace::is_empty));
    assert_eq!(traces[1].unplaced_alarms, 1);
    assert!(svg.contains("no monitor samples"));
    assert!(svg.contains("(+1 n/a)"));
    // Alarms only; one sample; alarms outside the series' time; other levels.
    let lone = MonitorResult {
        gamma_hat: 0.8,
        gamma_std: 0.01,
        gamma_hat_rms_error: None,
        alarms: vec![
            Alarm {
                at: 1_388_534_400.0 - 86_400.0,
                level: AlarmLevel::Stale,
                gamma_hat: 1.5,
            },
            Alarm {
                at: 1_388_534_400.0 + 40.0 * 86_400.0,
                level: AlarmLevel::Warn,
                gamma_hat: 0.2,
            },
        ],
        series: vec![MonitorPoint {
            time: 1_388_535_000.0,
            gamma_hat: 0.8,
            gamma_std: 0.01,
            torque_factor: 0.8,
        }],
    };
    let alarms_only = MonitorResult {
        series: vec![],
        ..lone.clone()
    };
    let (svg, traces) = render("lone", &f.report, &[Some(lone), Some(alarms_only)]);
    assert_eq!(traces[0].alarms.len(), 2);
    assert_eq!(traces[1].alarms.len(), 2);
    assert!(svg.contains("other level"));
    // A report without results, with NaN losses, with a monitor longer than the results.
    let mut empty = m.report.clone();
    empty.results.clear();
    let (svg, traces) = render("no_results", &empty, &m.study.monitors);
    assert!(svg.contains("no γ in the report"));
    assert!(traces.iter().all(|t| t.gamma.is_nan()));
    let mut nan = m.report.clone();
    nan.results[1].loss_wh = f64::NAN;
    nan.results[2]
        .compensation
        .as_mut()
        .unwrap()
        .residual_loss_wh = f64::INFINITY;
    nan.results[3].compensation.as_mut().unwrap().recovered_pct = Some(f64::NAN);
    nan.results[0].compensation.as_mut().unwrap().recovered_pct = None;
    nan.wind.step_s = f64::NAN;
    let (svg, _) = render("nan", &nan, &m.study.monitors);
    assert!(svg.contains("n/a") && svg.contains("no loss to recover"));
    // No production: a calm run (no torque, no loss).
    let (_, calm_report) = small_report(&f.turbine, &[1.0, 0.9], 2.0);
    let calm_monitor = MonitorResult {
        series: (0..6)
            .map(|i| MonitorPoint {
                time: 1_400_000_600.0 + 600.0 * f64::from(i),
                gamma_hat: 1.0,
                gamma_std: 0.5,
                torque_factor: 0.0,
            })
            .collect(),
        ..Default::default()
    };
    let (svg, traces) = render(
        "calm",
        &calm_report,
        &[Some(calm_monitor.clone()), Some(calm_monitor)],
    );
    assert!(
        traces
            .iter()
            .all(|t| t.truth.is_empty() && !t.estimate.is_empty())
    );
    assert!(svg.contains("0 WARN, 0 ERROR"));
}

#[test]
fn fig8_unwritable_path_is_an_error_naming_it() {
    let m = monitored();
    let runs = MonitorRuns::of(&m.study);
    let f = fixture();
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("not_a_dir");
    std::fs::write(&file, "x").unwrap();
    for format in Format::ALL {
        let path = file.join(format!("{FIG8}.{}", format.extension()));
        let e = render_fig8(&m.report, &runs, &path, format, DEFAULT_SIZE).unwrap_err();
        assert!(
            matches!(e, PlotError::Write { path: ref p, .. } if *p == path),
            "{e:?}"
        );
        assert!(e.to_string().contains(&path.display().to_string()), "{e}");
        // In a set: the figures before it are written.
        let dir = tmp.path().join(format.extension());
        let blocked = dir.join(format!("{FIG8}.{}", format.extension()));
        std::fs::create_dir_all(&blocked).unwrap();
        let e = render_figure_set(
            &m.report,
            &f.turbine,
            None,
            Some(&runs),
            &dir,
            DEFAULT_SIZE,
            &[format],
        )
        .unwrap_err();
        assert!(
            matches!(e, PlotError::Write { path: ref p, .. } if *p == blocked),
            "{e:?}"
        );
        assert!(dir.join(format!("{FIG7}.{}", format.extension())).is_file());
    }
}
