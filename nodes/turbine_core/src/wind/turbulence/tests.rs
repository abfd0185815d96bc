//! Tests of the Kaimal turbulence synthesis.

use super::*;
use std::f64::consts::TAU;

fn iec(ti: f64, seed: u64) -> KaimalTurbulence {
    KaimalTurbulence::new(ti, seed, 1.0, 600.0, KaimalTurbulence::IEC_LENGTH_SCALE_M).unwrap()
}

/// The Kaimal spectrum written out independently of the module.
fn kaimal(f: f64, v: f64, ti: f64, l: f64) -> f64 {
    let s = ti * v;
    4.0 * s * s * (l / v) / (1.0 + 6.0 * f * l / v).powf(5.0 / 3.0)
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

fn variance(x: &[f64]) -> f64 {
    let m = mean(x);
    x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64
}

/// |X_k|² of a naive DFT of `x` minus its mean, at bin `k`.
fn dft_power(x: &[f64], k: usize) -> f64 {
    let n = x.len();
    let m = mean(x);
    let (mut re, mut im) = (0.0, 0.0);
    for (i, v) in x.iter().enumerate() {
        let a = TAU * (k * i % n) as f64 / n as f64;
        re += (v - m) * a.cos();
        im -= (v - m) * a.sin();
    }
    re * re + im * im
}

#[test]
fn inverse_cube_root() {
    let mut worst: f64 = 0.0;
    let mut u = 1.0;
    while u < 1e200 {
        for m in [1.0, 1.1, 1.37, 2.0, 2.9, 5.5, 7.77] {
            let x: f64 = u * m;
            worst = worst.max((inverse_cbrt(x) * x.cbrt() - 1.0).abs());
        }
        u *= 3.7;
    }
    assert!(worst < 1e-15, "{worst}");
}

#[test]
fn phasor_is_sin_cos() {
    let mut worst: f64 = 0.0;
    for i in 0..100_000u64 {
        let bits = i.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        let (s, c) = phasor(bits);
        let r = (bits & ((1 << 52) - 1)) as f64 / (1u64 << 52) as f64;
        let phi = (bits >> 62) as f64 * TAU / 4.0 + (r - 0.5) * TAU / 4.0;
        worst = worst.max((s - phi.sin()).abs()).max((c - phi.cos()).abs());
    }
    assert!(worst < 1e-15, "{worst}");
    assert_eq!(phasor(1 << 51), (0.0, 1.0));
}

#[test]
fn length_scales() {
    assert!((iec_length_scale(80.0) - 340.2).abs() < 1e-9);
    assert!((iec_length_scale(60.0) - KaimalTurbulence::IEC_LENGTH_SCALE_M).abs() < 1e-9);
    assert!((iec_length_scale(30.0) - 8.1 * 21.0).abs() < 1e-9);
    // The spectrum integrates to σ²: ∫ S df = σ² [1 - (1 + 6 f L/V)^(-2/3)] → σ².
    let (v, ti, l) = (10.0, 0.15, 340.2);
    let df = 1e-4;
    let integral: f64 = (0..2_000_000)
        .map(|i| kaimal_spectrum((i as f64 + 0.5) * df, v, ti, l) * df)
        .sum();
    let tail = (ti * v).powi(2) * (1.0 + 6.0 * 200.0 * l / v).powf(-2.0 / 3.0);
    assert!(((integral + tail) / (ti * v).powi(2) - 1.0).abs() < 1e-3);
    assert_eq!(kaimal_spectrum(0.1, 0.0, 0.1, l), 0.0);
}

#[test]
fn segment_mean_is_the_sample_mean() {
    let mut t = iec(0.15, 7);
    assert_eq!(t.points(), 600);
    for (index, v) in [(0, 8.0), (1, 12.3), (99, 25.0), (u64::MAX, 6.5), (4, 3.7)] {
        let x = t.sample(index, v).to_vec();
        assert_eq!(t.last_clamped(), 0, "index {index}, mean {v}");
        assert_eq!(x.len(), 600);
        assert!(
            (mean(&x) - v).abs() <= 1e-12 * v,
            "index {index}: {} vs {v}",
            mean(&x)
        );
        assert!(variance(&x) > 0.0);
    }
    // Another step: 0.5 s ⇒ 1200 points, odd counts work too.
    let mut t = KaimalTurbulence::new(0.1, 1, 0.5, 600.0, 340.2).unwrap();
    assert_eq!(t.points(), 1200);
    let x = t.sample(3, 9.0).to_vec();
    assert!((mean(&x) - 9.0).abs() <= 1e-12 * 9.0);
    let mut t = KaimalTurbulence::new(0.1, 1, 1.0, 601.0, 340.2).unwrap();
    let x = t.sample(3, 9.0).to_vec();
    assert_eq!(x.len(), 601);
    assert!((mean(&x) - 9.0).abs() <= 1e-12 * 9.0);
}

#[test]
fn standard_deviation_is_ti_v_times_the_captured_fraction() {
    for (ti, v) in [(0.15, 10.0), (0.1, 5.0), (0.2, 15.0)] {
        let mut t = iec(ti, 42);
        let fraction = t.captured_variance_fraction(v);
        // The analytic integral over the band the harmonics stand for, (k ± ½)/T.
        let band = |f: f64| (1.0 + 6.0 * f * 340.2 / v).powf(-2.0 / 3.0);
        let analytic = band(0.5 / 600.0) - band(300.5 / 600.0);
        println!(
            "V = {v} m/s, TI = {ti}: captured variance fraction {fraction:.4} \
             (∫ over (½/T, (N/2+½)/T): {analytic:.4}), std fraction {:.4}",
            fraction.sqrt()
        );
        assert!(fraction > 0.5 && fraction < 0.9, "{fraction}");
        assert!(
            (fraction / analytic - 1.0).abs() < 0.02,
            "{fraction} {analytic}"
        );
        let segments = 2000;
        let expected = ti * v * fraction.sqrt();
        let mut mean_var = 0.0;
        for i in 0..segments {
            let var = variance(t.sample(i, v));
            // Fixed amplitudes at whole periods: Parseval makes each segment's variance
            // Σ a_k²/2, whatever the phases (only the Nyquist term's share varies).
            assert!(
                (var.sqrt() / expected - 1.0).abs() < 0.01,
                "segment {i}: {var}"
            );
            mean_var += var / segments as f64;
        }
        let measured = mean_var.sqrt();
        println!("  std over {segments} segments: {measured:.4} m/s, expected {expected:.4}");
        assert!(
            (measured / expected - 1.0).abs() < 0.03,
            "{measured} vs {expected}"
        );
    }
}

#[test]
fn periodogram_follows_kaimal() {
    let (ti, v, l) = (0.12, 9.0, 340.2);
    let mut t = iec(ti, 3);
    let n = t.points();
    let bands = [(1usize, 10usize), (20, 60), (100, 299)];
    let mut power = [0.0; 3];
    let segments = 50;
    for i in 0..segments {
        let x = t.sample(i, v).to_vec();
        for (p, &(lo, hi)) in power.iter_mut().zip(&bands) {
            *p += (lo..=hi).map(|k| dft_power(&x, k)).sum::<f64>();
        }
        // Each bin holds its harmonic: |X_k| = N a_k / 2.
        for k in [1, 7, 50, 250] {
            let a = (2.0 * kaimal(k as f64 / 600.0, v, ti, l) / 600.0).sqrt();
            let got = dft_power(&x, k).sqrt() * 2.0 / n as f64;
            assert!((got / a - 1.0).abs() < 1e-9, "bin {k}: {got} vs {a}");
        }
    }
    let analytic: Vec<f64> = bands
        .iter()
        .map(|&(lo, hi)| (lo..=hi).map(|k| kaimal(k as f64 / 600.0, v, ti, l)).sum())
        .collect();
    for (j, k) in [(0, 1), (0, 2), (1, 2)] {
        let measured = power[j] / power[k];
        let expected = analytic[j] / analytic[k];
        assert!(
            (measured / expected - 1.0).abs() < 0.10,
            "bands {j}/{k}: {measured} vs {expected}"
        );
    }
    // The inertial sub-range: S ∝ f^(-5/3) well above V/(6L).
    let slope =
        (dft_power(t.sample(0, v), 240).ln() - dft_power(t.sample(0, v), 120).ln()) / 2f64.ln();
    assert!((slope + 5.0 / 3.0).abs() < 0.1, "{slope}");
}

#[test]
fn fft_is_the_harmonic_sum() {
    for (dt, t_len) in [
        (1.0, 600.0),
        (1.0, 601.0),
        (1.0, 2.0),
        (1.0, 1.0),
        (0.5, 7.5),
    ] {
        let mut t = KaimalTurbulence::new(0.2, 4, dt, t_len, 340.2).unwrap();
        let v = 7.0;
        let x = t.sample(2, v).to_vec();
        let n = x.len();
        for (j, &got) in x.iter().enumerate() {
            let sum: f64 = t
                .harmonics
                .iter()
                .enumerate()
                .map(|(i, c)| {
                    let arg = TAU * ((i + 1) * j % n) as f64 / n as f64;
                    c.re * arg.cos() - c.im * arg.sin()
                })
                .sum();
            assert!(
                (got - (v + sum)).abs() < 1e-12,
                "N = {n}, j = {j}: {got} vs {}",
                v + sum
            );
        }
    }
}

#[test]
fn phases_are_uniform() {
    let mut t = iec(0.1, 8);
    let n = t.points();
    let mut histogram = [0usize; 8];
    for i in 0..200 {
        let x = t.sample(i, 10.0).to_vec();
        for k in 1..=50 {
            let (mut re, mut im) = (0.0, 0.0);
            for (j, v) in x.iter().enumerate() {
                let a = TAU * (k * j % n) as f64 / n as f64;
                re += (v - 10.0) * a.cos();
                im += (v - 10.0) * a.sin();
            }
            // Σ a cos(2πkj/N + φ) e^{+2πikj/N}… the forward DFT's angle is φ.
            let phase = (-im).atan2(re).rem_euclid(TAU);
            histogram[((phase / TAU * 8.0) as usize).min(7)] += 1;
        }
    }
    for h in histogram {
        assert!((h as f64 / 1250.0 - 1.0).abs() < 0.1, "{histogram:?}");
    }
}

#[test]
fn deterministic_per_seed_and_index() {
    let mut a = iec(0.15, 11);
    let mut b = iec(0.15, 11);
    let in_order: Vec<Vec<f64>> = (0..5).map(|i| a.sample(i, 8.0).to_vec()).collect();
    // Drawn alone, out of order, after other samples: the same bits.
    assert_eq!(b.sample(3, 8.0), in_order[3].as_slice());
    assert_eq!(b.sample(0, 8.0), in_order[0].as_slice());
    assert_eq!(b.sample(3, 8.0), in_order[3].as_slice());
    assert_ne!(in_order[0], in_order[1]);
    assert_ne!(in_order[3], in_order[4]);
    let mut c = iec(0.15, 12);
    assert_ne!(c.sample(3, 8.0), in_order[3].as_slice());
}

#[test]
fn zero_intensity_is_the_paper_method() {
    let mut t = iec(0.0, 5);
    assert!(t.is_off());
    assert!(!iec(0.1, 5).is_off());
    for v in [0.0, 3.3, 12.345678901234567] {
        assert!(t.sample(9, v).iter().all(|&x| x == v));
    }
    assert_eq!(t.captured_variance_fraction(10.0), 0.0);
}

#[test]
fn calm_and_clamping() {
    let mut t = iec(1.0, 1);
    let x = t.sample(0, 0.0);
    assert!(x.iter().all(|&v| v == 0.0));
    assert_eq!(t.last_clamped(), 0);
    let mut clamped = 0;
    for i in 0..50 {
        let x = t.sample(i, 1.0).to_vec();
        assert!(x.iter().all(|v| v.is_finite() && *v >= 0.0));
        clamped += t.last_clamped();
        assert!(mean(&x) >= 1.0 - 1e-12);
        if t.last_clamped() > 0 {
            assert!(mean(&x) > 1.0);
        }
    }
    assert!(clamped > 0);
    assert!(t.sample(0, 1e-300).iter().all(|v| v.is_finite()));
}

#[test]
fn bad_parameters_name_themselves() {
    let l = 340.2;
    let cases = [
        (
            KaimalTurbulence::new(-0.1, 0, 1.0, 600.0, l),
            "turbulence_intensity",
        ),
        (
            KaimalTurbulence::new(f64::NAN, 0, 1.0, 600.0, l),
            "turbulence_intensity",
        ),
        (
            KaimalTurbulence::new(1.5, 0, 1.0, 600.0, l),
            "turbulence_intensity",
        ),
        (
            KaimalTurbulence::new(0.1, 0, 0.0, 600.0, l),
            "control_period",
        ),
        (
            KaimalTurbulence::new(0.1, 0, f64::INFINITY, 600.0, l),
            "control_period",
        ),
        (
            KaimalTurbulence::new(0.1, 0, -1.0, 600.0, l),
            "control_period",
        ),
        (
            KaimalTurbulence::new(0.1, 0, 1.0, 0.0, l),
            "sample_duration",
        ),
        (
            KaimalTurbulence::new(0.1, 0, 1.0, f64::NAN, l),
            "sample_duration",
        ),
        (KaimalTurbulence::new(0.1, 0, 0.7, 600.0, l), "whole number"),
        (
            KaimalTurbulence::new(0.1, 0, 1.0, 600.0, 0.0),
            "length_scale_m",
        ),
        (
            KaimalTurbulence::new(0.1, 0, 1.0, 600.0, -3.0),
            "length_scale_m",
        ),
        (
            KaimalTurbulence::new(0.1, 0, 1e-9, 600.0, l),
            "points per sample",
        ),
        (
            KaimalTurbulence::new(0.1, 0, 2.0, 0.5, l),
            "points per sample",
        ),
    ];
    for (result, name) in cases {
        let e = result.unwrap_err();
        assert!(e.to_string().contains(name), "{e} should name {name}");
    }
    assert!(KaimalTurbulence::new(1.0, 0, 0.1, 600.0, l).is_ok());
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
    #[test]
    fn finite_non_negative_and_mean_preserving(
        v in 0.0f64..40.0, ti in 0.0f64..0.5, index: u64, seed: u64
    ) {
        let mut t = iec(ti, seed);
        let x = t.sample(index, v).to_vec();
        proptest::prop_assert_eq!(x.len(), 600);
        proptest::prop_assert!(x.iter().all(|v| v.is_finite() && *v >= 0.0));
        if t.last_clamped() == 0 {
            proptest::prop_assert!((mean(&x) - v).abs() <= 1e-12 * v.max(1e-300));
        } else {
            proptest::prop_assert!(mean(&x) > v);
        }
    }
}
