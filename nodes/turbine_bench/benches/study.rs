//! Benchmarks of the in-process study on the bundled La Haute Borne 2014 year.
//!
//! `cargo bench -p turbine_bench --bench study`

use criterion::{Criterion, criterion_main};
use turbine_core::monitor::MonitorParams;
use turbine_core::study::closed_loop::{Extensions, run_extended_study};
use turbine_core::wind::{ReadOptions, Series};
use turbine_core::{Method, Turbine, data, run_study};

const GAMMAS: [f64; 4] = [1.0, 0.9, 0.8, 0.7];

fn year() -> Series {
    Series::parse(
        data::DEFAULT_WIND,
        data::DEFAULT_WIND_NAME,
        &ReadOptions::wind(),
    )
    .expect("bundled data parse")
}

/// Reading the year, the steady-state and the dynamic study.
fn benches(c: &mut Criterion) {
    let turbine = Turbine::paper();
    let wind = year();
    c.bench_function("read wind year (52 560 rows)", |b| b.iter(year));
    c.bench_function("steady-state year x 4 gamma", |b| {
        b.iter(|| run_study(&turbine, &wind, &GAMMAS, Method::SteadyState).unwrap())
    });
    let mut group = c.benchmark_group("dynamic");
    group.sample_size(10);
    group.bench_function("dynamic year x 4 gamma (Ts = 1 s, fast-forward)", |b| {
        b.iter(|| run_study(&turbine, &wind, &GAMMAS, Method::Dynamic).unwrap())
    });
    group.finish();
    // The lanes of the monitored runs below without the monitor (what `turbine study
    // --no-monitor` runs with a fault scenario or turbulence): the monitor's share is the
    // difference. (Without either, `--no-monitor` takes the paper's path above.)
    let unmonitored = Extensions::default();
    c.bench_function("steady-state year x 4 gamma, lanes without monitor", |b| {
        b.iter(|| {
            run_extended_study(&turbine, &wind, &GAMMAS, Method::SteadyState, &unmonitored).unwrap()
        })
    });
    let mut group = c.benchmark_group("dynamic");
    group.sample_size(10);
    group.bench_function(
        "dynamic year x 4 gamma (fast-forward), lanes without monitor",
        |b| {
            b.iter(|| {
                run_extended_study(&turbine, &wind, &GAMMAS, Method::Dynamic, &unmonitored).unwrap()
            })
        },
    );
    group.finish();
    // The same with the torque monitor (the default of `turbine study` and the node set).
    let monitored = Extensions {
        monitor: Some(MonitorParams::default()),
        ..Extensions::default()
    };
    c.bench_function("steady-state year x 4 gamma, monitor", |b| {
        b.iter(|| {
            run_extended_study(&turbine, &wind, &GAMMAS, Method::SteadyState, &monitored).unwrap()
        })
    });
    let mut group = c.benchmark_group("dynamic");
    group.sample_size(10);
    group.bench_function("dynamic year x 4 gamma (fast-forward), monitor", |b| {
        b.iter(|| {
            run_extended_study(&turbine, &wind, &GAMMAS, Method::Dynamic, &monitored).unwrap()
        })
    });
    // Turbulence: nothing settles, every one of the 31.5 M control periods per γ is integrated.
    let turbulent = Extensions {
        turbulence_intensity: 0.1,
        ..monitored.clone()
    };
    group.bench_function("turbulent dynamic year x 4 gamma (TI 0.1), monitor", |b| {
        b.iter(|| {
            run_extended_study(&turbine, &wind, &GAMMAS, Method::Dynamic, &turbulent).unwrap()
        })
    });
    group.finish();
}

// criterion_group! generates an undocumented function.
#[allow(missing_docs)]
mod group {
    criterion::criterion_group!(study, super::benches);
}
criterion_main!(group::study);
