//! The monitor against a simulated meter: convergence, bias, tracking, detection, false alarms,
//! holding and levels. Figures are printed (`--nocapture`) for the module's documentation.

use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use super::*;
use crate::params::Parameters;

const RATED: f64 = 2.05e6;
const DAY: f64 = 86_400.0;
const YEAR_START: f64 = 1_388_534_400.0; // 2014-01-01T00:00:00Z

/// A producing turbine on its MPPT curve (P ∝ ω³) with reference powers 0.05–1 pu, and a meter
/// with 1 % Gaussian error of reading.
struct Sim {
    rng: ChaCha8Rng,
    dt: f64,
    k: usize,
}

impl Sim {
    fn new(seed: u64, dt: f64) -> Self {
        Sim {
            rng: ChaCha8Rng::seed_from_u64(seed),
            dt,
            k: 0,
        }
    }

    fn next(&mut self, gamma: f64) -> Observation {
        let x_pu: f64 = self.rng.random_range(0.05..1.0);
        let speed = 120.0 * x_pu.cbrt();
        let torque_ref = -x_pu * RATED / speed;
        let noise: f64 = self.rng.sample(StandardNormal);
        let power = gamma * (-speed * torque_ref);
        self.k += 1;
        Observation {
            time: YEAR_START + self.k as f64 * self.dt,
            dt: self.dt,
            generator_speed: speed,
            torque_ref,
            measured_power: power * (1.0 + 0.01 * noise),
            producing: true,
        }
    }
}

fn monitor() -> TorqueMonitor {
    TorqueMonitor::new(&MonitorParams::default(), RATED, None).unwrap()
}

/// Runs `n` observations with γ(k); returns the monitor.
fn run(
    seed: u64,
    dt: f64,
    n: usize,
    gamma: impl Fn(usize) -> f64,
    mut each: impl FnMut(usize, &Estimate),
) -> TorqueMonitor {
    let mut m = monitor();
    let mut sim = Sim::new(seed, dt);
    for k in 0..n {
        let e = m.observe(&sim.next(gamma(k)));
        each(k, &e);
    }
    m
}

const CADENCES: [(f64, usize); 2] = [(600.0, 144), (1.0, 86_400)];

#[test]
fn converges_within_one_percent_in_a_day() {
    for (dt, n) in CADENCES {
        for gamma in [1.0, 0.9, 0.8, 0.7] {
            for seed in 0..5 {
                let m = run(seed, dt, n, |_| gamma, |_, _| ());
                let e = m.estimate();
                let err = (e.gamma_hat - gamma) / gamma;
                assert!(err.abs() < 0.01, "dt {dt} γ {gamma} seed {seed}: {e:?}");
                if seed == 0 {
                    eprintln!(
                        "dt {dt:>3} γ {gamma}: error after a day {:+.4} %, σ {:.4} %",
                        100.0 * err,
                        100.0 * e.gamma_std
                    );
                }
            }
        }
    }
}

#[test]
fn reported_std_is_consistent() {
    for (dt, n) in [(600.0, 52_560), (1.0, 1_000_000)] {
        for gamma in [1.0, 0.8] {
            let mut inside = 0usize;
            let mut z2 = 0.0;
            run(
                7,
                dt,
                n,
                |_| gamma,
                |_, e| {
                    let z = (e.gamma_hat - gamma) / e.gamma_std;
                    inside += usize::from(z.abs() <= 4.0);
                    z2 += z * z;
                },
            );
            let share = inside as f64 / n as f64;
            eprintln!(
                "dt {dt:>3} γ {gamma}: |error| ≤ 4σ in {:.4} %, rms error/σ {:.2}",
                100.0 * share,
                (z2 / n as f64).sqrt()
            );
            assert!(share >= 0.99, "dt {dt} γ {gamma}: {share}");
        }
    }
}

/// Mean and standard error of the time-averaged error over the second half of a day, over seeds.
fn mean_error(dt: f64, n: usize, gamma: f64, seeds: u64) -> (f64, f64) {
    let per_seed: Vec<f64> = (0..seeds)
        .map(|seed| {
            let mut sum = 0.0;
            run(
                1000 + seed,
                dt,
                n,
                |_| gamma,
                |k, e| {
                    if k >= n / 2 {
                        sum += e.gamma_hat - gamma;
                    }
                },
            );
            sum / (n - n / 2) as f64
        })
        .collect();
    let mean = per_seed.iter().sum::<f64>() / seeds as f64;
    let var = per_seed.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (seeds - 1) as f64;
    (mean, (var / seeds as f64).sqrt())
}

#[test]
fn unbiased_over_seeds() {
    for (dt, n) in CADENCES {
        for gamma in [1.0, 0.8] {
            // Day-long runs at 1 s are 86 400 observations each: fewer seeds.
            let seeds = if dt < 10.0 { 100 } else { 2000 };
            let (mean, se) = mean_error(dt, n, gamma, seeds);
            eprintln!(
                "dt {dt:>3} γ {gamma}: mean error over {seeds} seeds {:+.4} % ± {:.4} % (standard error)",
                100.0 * mean,
                100.0 * se
            );
            assert!(mean.abs() < 2e-4, "dt {dt} γ {gamma}: {mean}");
            assert!(mean.abs() < 4.0 * se, "dt {dt} γ {gamma}: {mean} ± {se}");
        }
    }
}

#[test]
fn tracks_a_step() {
    for (dt, n) in CADENCES {
        let tau = monitor().estimator().time_constant(dt);
        // Within 1 % of 0.9 after four time constants (10 % → 1 % needs ln 10 ≈ 2.3 of them).
        let within = (4.0 * tau / dt).ceil() as usize;
        for seed in 0..5 {
            let mut first = None;
            let mut worst: f64 = 0.0;
            run(
                seed,
                dt,
                2 * n,
                |k| if k < n { 1.0 } else { 0.9 },
                |k, e| {
                    let err = (e.gamma_hat - 0.9).abs() / 0.9;
                    if k >= n && first.is_none() && err < 0.01 {
                        first = Some(k - n + 1);
                    }
                    if k >= n + within {
                        worst = worst.max(err);
                    }
                },
            );
            assert!(worst < 0.01, "dt {dt} seed {seed}: {worst}");
            if seed == 0 {
                eprintln!(
                    "dt {dt:>3}: τ {tau:.0} s; first within 1 % after {} observations, worst after {within}: {:.3} %",
                    first.unwrap(),
                    100.0 * worst
                );
            }
        }
    }
}

#[test]
fn detects_a_step_within_an_hour() {
    for (dt, n) in CADENCES {
        let hour = (3600.0 / dt) as usize;
        let mut delays = Vec::new();
        for seed in 0..10 {
            let m = run(
                seed,
                dt,
                n + 2 * hour,
                |k| if k < n { 1.0 } else { 0.9 },
                |_, _| (),
            );
            let first = m.alarms().first().expect("an alarm");
            let k = ((first.at - YEAR_START) / dt).round() as usize - 1;
            assert!(k >= n, "dt {dt} seed {seed}: before the step {first:?}");
            assert!(
                k - n < hour,
                "dt {dt} seed {seed}: {} observations",
                k - n + 1
            );
            assert_eq!(first.level, AlarmLevel::Warn);
            delays.push(k - n + 1);
        }
        eprintln!("dt {dt:>3}: alarm after {delays:?} observations of the deviation");
    }
}

#[test]
fn a_deviation_from_the_start_alarms_at_once() {
    for (dt, _) in CADENCES {
        let mut m = monitor();
        let mut sim = Sim::new(3, dt);
        let mut levels = Vec::new();
        for _ in 0..3 {
            levels.push(m.observe(&sim.next(0.9)).level);
        }
        // S⁻ ≈ 9.5, 19, 28.5: the second may already pass h with the noise, the third does.
        assert_eq!(levels[0], AlarmLevel::Ok);
        assert_eq!(levels[2], AlarmLevel::Warn);
        assert_eq!(m.alarms().len(), 1);
        assert!((m.alarms()[0].gamma_hat - 0.9).abs() < 0.01);
    }
}

#[test]
fn no_false_alarms_fault_free() {
    for (dt, n, seeds) in [(1.0, 5_000_000, 0..3u64), (600.0, 52_560, 0..10)] {
        for seed in seeds {
            let mut peak: f64 = 0.0;
            let m = run(
                500 + seed,
                dt,
                n,
                |_| 1.0,
                |_, e| peak = peak.max(e.statistic),
            );
            assert!(
                m.alarms().is_empty(),
                "dt {dt} seed {seed}: {:?}",
                m.alarms()
            );
            assert_eq!(m.level(), AlarmLevel::Ok);
            eprintln!("dt {dt:>3} seed {seed}: {n} observations, peak statistic {peak:.2}");
        }
    }
}

#[test]
fn holds_outside_production_and_below_the_minimum() {
    let mut m = run(1, 600.0, 50, |_| 0.9, |_, _| ());
    let before = m.estimate();
    let (det, est) = (m.detector().state(), m.estimator().state());
    let mut sim = Sim::new(2, 600.0);
    for i in 0..100 {
        let mut o = sim.next(0.5);
        match i % 3 {
            0 => o.producing = false,
            1 => o.torque_ref *= 0.01, // ≤ 1 % of rated
            _ => {
                o.torque_ref = 0.0;
                o.measured_power = -3e3; // auxiliary consumption
            }
        }
        let e = m.observe(&o);
        assert!(!e.used);
        assert_eq!(Estimate { used: true, ..e }, before);
        assert_eq!((m.detector().state(), m.estimator().state()), (det, est));
    }
}

#[test]
fn stale_until_the_first_used_measurement() {
    let mut m = monitor();
    assert_eq!(m.level(), AlarmLevel::Stale);
    let mut sim = Sim::new(4, 1.0);
    let mut o = sim.next(1.0);
    o.producing = false;
    assert_eq!(m.observe(&o).level, AlarmLevel::Stale);
    assert_eq!(m.observe(&sim.next(1.0)).level, AlarmLevel::Ok);
    assert!(m.alarms().is_empty());
}

#[test]
fn error_while_raised_at_the_torque_limit() {
    let limit = 2.0e4;
    let mut m = TorqueMonitor::new(&MonitorParams::default(), RATED, Some(limit)).unwrap();
    let obs = |k: usize, torque: f64| Observation {
        time: YEAR_START + k as f64,
        dt: 1.0,
        generator_speed: 100.0,
        torque_ref: -torque,
        measured_power: 0.9 * 100.0 * torque,
        producing: true,
    };
    let levels: Vec<_> = [0.5, 0.5, 0.5, 1.0, 0.8, 1.0 - 1e-10, 1.0]
        .iter()
        .enumerate()
        .map(|(k, f)| m.observe(&obs(k, f * limit)).level)
        .collect();
    use AlarmLevel::*;
    assert_eq!(levels, [Ok, Ok, Warn, Error, Warn, Error, Error]);
    let recorded: Vec<_> = m
        .alarms()
        .iter()
        .map(|a| (a.at - YEAR_START, a.level))
        .collect();
    // One alarm per level and episode: ERROR again after WARN within the episode is none.
    assert_eq!(recorded, [(2.0, Warn), (3.0, Error)]);
    assert_eq!(m.take_new_alarms().len(), 2);
    assert!(m.take_new_alarms().is_empty());

    // STALE → ERROR directly: already at the limit when the third observation raises it.
    let mut m = TorqueMonitor::new(&MonitorParams::default(), RATED, Some(limit)).unwrap();
    for k in 0..3 {
        m.observe(&obs(k, limit));
    }
    assert_eq!(m.alarms()[0].level, Error);
    assert_eq!(m.alarms().len(), 1);
}

#[test]
fn clears_after_the_fault() {
    let n = 1000;
    let m = run(
        9,
        1.0,
        3 * n,
        |k| if (n..2 * n).contains(&k) { 0.9 } else { 1.0 },
        |_, _| (),
    );
    assert_eq!(m.level(), AlarmLevel::Ok);
    assert_eq!(m.alarms().len(), 1);
}

#[test]
fn parameters() {
    let p = MonitorParams::default();
    assert!(p.validate().is_ok());
    assert_eq!(p.meter_accuracy(), 0.01);
    assert_eq!(p.names()[0], "monitor_meter_accuracy_pct");
    let bad = |name: &str, value: f64| {
        let mut p = MonitorParams::default();
        p.set_known(name, &crate::params::ParamValue::Double(value))
            .unwrap();
        p.validate().unwrap_err().to_string()
    };
    assert_eq!(
        bad("monitor_meter_accuracy_pct", 0.0),
        "parameter `monitor_meter_accuracy_pct` must be finite and > 0, got 0"
    );
    assert_eq!(
        bad("monitor_meter_accuracy_pct", 150.0),
        "parameter `monitor_meter_accuracy_pct` must be at most 100 (percent of the reading), got 150"
    );
    assert!(bad("monitor_drift_per_sqrt_day", -1.0).contains("`monitor_drift_per_sqrt_day`"));
    assert!(bad("monitor_initial_std", f64::NAN).contains("`monitor_initial_std`"));
    assert!(bad("monitor_min_power_pu", 2.0).contains("at most 1"));
    assert!(bad("cusum_drift", -0.1).contains("`cusum_drift`"));
    assert!(bad("cusum_threshold", 0.0).contains("`cusum_threshold`"));
    let e = TorqueMonitor::new(&p, RATED, Some(-1.0)).unwrap_err();
    assert!(e.to_string().contains("`torque_limit`"));
    let e = TorqueMonitor::new(&p, 0.0, None).unwrap_err();
    assert!(e.to_string().contains("`rated_power`"));
}

#[test]
fn level_codes() {
    use AlarmLevel::*;
    let all = [Ok, Warn, Error, Stale];
    assert_eq!(all.map(AlarmLevel::code), [0, 1, 2, 3]);
    assert_eq!(all.map(AlarmLevel::name), ["OK", "WARN", "ERROR", "STALE"]);
    assert_eq!(all.map(|l| AlarmLevel::from_code(l.code())), all);
    assert_eq!(AlarmLevel::from_code(200), Stale);
}

#[test]
fn zero_readings_at_absurd_references_stay_finite() {
    // A case proptest found: readings of 0 drive γ̂ and its noise towards 0 together, and at a
    // huge x the noise floor underflows; the variance may reach 0, never NaN.
    let mut m = monitor();
    for (dt, speed, torque) in [
        (0.0, 3.57e6, 1.59e6),
        (1e7, -5.86e6, 7.68e6),
        (5.9e6, 8.81e6, 4.44e6),
        (0.0, 2.75e241, -9.78e6),
        (0.0, 2.75e241, -9.78e6),
    ] {
        let e = m.observe(&Observation {
            time: 0.0,
            dt,
            generator_speed: speed,
            torque_ref: torque,
            measured_power: 0.0,
            producing: true,
        });
        assert!(e.gamma_hat.is_finite() && e.gamma_std >= 0.0 && e.statistic.is_finite());
    }
}

fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(0.0),
        -1e7..1e7f64,
        prop::num::f64::NORMAL | prop::num::f64::SUBNORMAL | prop::num::f64::ZERO,
    ]
}

fn observation() -> impl Strategy<Value = Observation> {
    (
        finite(),
        finite(),
        finite(),
        finite(),
        finite(),
        any::<bool>(),
    )
        .prop_map(
            |(time, dt, generator_speed, torque_ref, measured_power, producing)| Observation {
                time,
                dt,
                generator_speed,
                torque_ref,
                measured_power,
                producing,
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn observe_stays_finite(obs in prop::collection::vec(observation(), 1..40)) {
        let mut m = TorqueMonitor::new(&MonitorParams::default(), RATED, Some(2e4)).unwrap();
        for o in &obs {
            let e = m.observe(o);
            prop_assert!(e.gamma_hat.is_finite() && e.gamma_std.is_finite() && e.statistic.is_finite());
            prop_assert!(e.gamma_hat.abs() <= estimator::RATIO_LIMIT);
            prop_assert!(e.gamma_std >= 0.0 && e.gamma_std <= 0.1);
            prop_assert!(e.statistic >= 0.0);
        }
    }

    #[test]
    fn non_producing_is_held(obs in prop::collection::vec(observation(), 0..20), held in observation()) {
        let mut m = monitor();
        for o in &obs {
            m.observe(o);
        }
        let before = (m.estimator().state(), m.detector().state(), m.level(), m.alarms().len());
        let e = m.observe(&Observation { producing: false, ..held });
        prop_assert!(!e.used);
        prop_assert_eq!(before, (m.estimator().state(), m.detector().state(), m.level(), m.alarms().len()));
    }
}

/// The same filter with the noise scaled by the reading itself, R = (σ_rel y)²: the alternative
/// the estimator's docs reject.
fn reading_weighted_error(seed: u64, dt: f64, n: usize, gamma: f64) -> f64 {
    let mut sim = Sim::new(1000 + seed, dt);
    let q = 1e-4 / DAY * dt;
    let (mut g, mut p, mut sum) = (1.0f64, 0.01f64, 0.0);
    for k in 0..n {
        let o = sim.next(gamma);
        let r = o.measured_power / o.reference_power();
        let (pp, noise) = (p + q, (0.01 * r).powi(2));
        g += pp / (pp + noise) * (r - g);
        p = pp * noise / (pp + noise);
        if k >= n / 2 {
            sum += g - gamma;
        }
    }
    sum / (n - n / 2) as f64
}

#[test]
fn weighting_by_the_reading_would_bias() {
    let seeds = 2000;
    let (dt, n) = CADENCES[0];
    let (ours, _) = mean_error(dt, n, 1.0, seeds);
    let theirs = (0..seeds)
        .map(|s| reading_weighted_error(s, dt, n, 1.0))
        .sum::<f64>()
        / seeds as f64;
    // Same seeds, so the difference is the bias: ≈ −2 σ_rel² = −0.02 %.
    let bias = theirs - ours;
    eprintln!("weights from the reading: bias {:+.4} %", 100.0 * bias);
    assert!((-3e-4..-1e-4).contains(&bias), "{bias}");
}
