//! The deviation detector: a two-sided CUSUM (Page) on the residuals against the nominal γ0 = 1.
//!
//! `S⁺ = max(0, S⁺ + z − k)`, `S⁻ = max(0, S⁻ − z − k)`, statistic `max(S⁺, S⁻)`. The alarm is
//! raised when the statistic exceeds `h`; while raised both sums are clamped at `h`, so that a
//! persisting deviation keeps it raised without growing, and it clears when the statistic is
//! back at 0 (a hysteresis of `h`: about `h / k` fault-free observations).
//!
//! It tests against the nominal γ0, not against γ̂: the filter follows a deviation within a few
//! time constants, after which its own residuals would say nothing.

use serde::Serialize;

/// Siegmund's offset for the normal CUSUM: the threshold `h` acts like `h + 1.166`.
pub const SIEGMUND_OFFSET: f64 = 1.166;

/// The residual of a reading `y` against the nominal reading `x` \[pu\], in units of the meter's
/// standard error: `z = (y − x) / (σ_rel max(|y|, |x|))`.
///
/// Under γ0 the error's scale is `σ_rel |x|`; the `max` keeps the scale from collapsing when the
/// reading is 0 (a dead generator then gives `z = −1/σ_rel`, not ∞), bounds `|z|` by `2/σ_rel`
/// for any reading, and only makes the positive tail a little narrower under γ0 (conservative).
/// Both terms are scaled first (by `1 / (σ_rel max(|y|, |x|))`, one division: the monitor runs
/// at every control period), so that no difference of large numbers overflows: each scaled term
/// is at most `1/σ_rel`. `x` must be non-zero (the monitor's gate).
#[inline]
pub fn normalised_residual(reference: f64, measured: f64, meter_accuracy: f64) -> f64 {
    let inv = 1.0 / (meter_accuracy * measured.abs().max(reference.abs()));
    measured * inv - reference * inv
}

/// Siegmund's approximation of a one-sided CUSUM's average run length for residuals
/// `N(shift, 1)`: `ARL ≈ (e^{−2Δb} + 2Δb − 1) / (2Δ²)`, `Δ = shift − k`, `b = h + 1.166`
/// (`b²` when `Δ = 0`). With `shift = 0` this is the fault-free ARL0 of one side; the two-sided
/// detector's is half of it (the sides' alarm rates add).
pub fn siegmund_arl(shift: f64, drift: f64, threshold: f64) -> f64 {
    let delta = shift - drift;
    let b = threshold + SIEGMUND_OFFSET;
    if delta.abs() < 1e-12 {
        return b * b;
    }
    ((-2.0 * delta * b).exp() + 2.0 * delta * b - 1.0) / (2.0 * delta * delta)
}

/// The detector's state record.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct CusumState {
    /// S⁺, evidence of a reading above nominal.
    pub upper: f64,
    /// S⁻, evidence of a reading below nominal (γ < 1).
    pub lower: f64,
    /// Whether the alarm is raised.
    pub raised: bool,
}

/// Two-sided CUSUM with reference value `k` and threshold `h`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CusumDetector {
    drift: f64,
    threshold: f64,
    state: CusumState,
}

impl CusumDetector {
    /// A detector with both sums at 0, the alarm cleared. `drift` = k ≥ 0, `threshold` = h > 0
    /// (assumed valid, see [`MonitorParams::validate`](super::MonitorParams::validate)).
    pub fn new(drift: f64, threshold: f64) -> Self {
        CusumDetector {
            drift,
            threshold,
            state: CusumState::default(),
        }
    }

    /// The state record.
    pub fn state(&self) -> CusumState {
        self.state
    }

    /// `max(S⁺, S⁻)`.
    pub fn statistic(&self) -> f64 {
        self.state.upper.max(self.state.lower)
    }

    /// Whether the alarm is raised.
    pub fn raised(&self) -> bool {
        self.state.raised
    }

    /// One normalised residual; returns whether the alarm is raised after it. A non-finite
    /// residual is ignored.
    #[inline]
    pub fn step(&mut self, z: f64) -> bool {
        if !z.is_finite() {
            return self.state.raised;
        }
        let s = &mut self.state;
        s.upper = (s.upper + z - self.drift).max(0.0);
        s.lower = (s.lower - z - self.drift).max(0.0);
        if s.upper.max(s.lower) > self.threshold {
            s.raised = true;
        }
        if s.raised {
            s.upper = s.upper.min(self.threshold);
            s.lower = s.lower.min(self.threshold);
            if s.upper == 0.0 && s.lower == 0.0 {
                s.raised = false;
            }
        }
        s.raised
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn residual_scale() {
        // 10 % low at 1 %: −10 standard errors.
        assert!((normalised_residual(0.5, 0.45, 0.01) + 10.0).abs() < 1e-9);
        // Against the larger of the two: 10 % high is 0.1/1.1 of the reading.
        assert!((normalised_residual(0.5, 0.55, 0.01) - 10.0 / 1.1).abs() < 1e-9);
        assert_eq!(normalised_residual(0.5, 0.0, 0.01), -100.0);
        assert_eq!(normalised_residual(0.5, -0.5, 0.01), -200.0);
        let huge = normalised_residual(-1e308, 1e308, 0.01);
        assert!(huge.is_finite() && huge == 200.0);
    }

    #[test]
    fn raises_clamps_and_clears() {
        let mut d = CusumDetector::new(0.5, 20.0);
        // 9.5 per step: 9.5, 19, 28.5 > 20 on the third.
        assert!(!d.step(-10.0));
        assert!(!d.step(-10.0));
        assert!(d.step(-10.0));
        assert_eq!(d.statistic(), 20.0);
        for _ in 0..1000 {
            assert!(d.step(-10.0));
            assert_eq!(d.statistic(), 20.0);
        }
        // Back to nominal: −0.5 per step, 40 steps to 0.
        let mut steps = 0;
        while d.step(0.0) {
            steps += 1;
            assert!(steps < 100);
        }
        assert_eq!(steps, 39);
        assert_eq!(d.state(), CusumState::default());
    }

    #[test]
    fn two_sided() {
        let mut d = CusumDetector::new(0.5, 20.0);
        for _ in 0..2 {
            d.step(10.0);
        }
        assert!(!d.raised());
        assert_eq!(d.state().upper, 19.0);
        assert!(d.step(10.0));
        // A NaN residual changes nothing.
        assert!(d.step(f64::NAN));
        assert_eq!(d.statistic(), 20.0);
    }

    #[test]
    fn small_residuals_never_accumulate() {
        let mut d = CusumDetector::new(0.5, 20.0);
        for i in 0..10_000 {
            d.step(if i % 2 == 0 { 0.49 } else { -0.49 });
        }
        assert_eq!(d.statistic(), 0.0);
    }

    #[test]
    fn arl_figures() {
        // Fault-free, k = 0.5, h = 20: ≈ 3.1e9 per side, ≈ 1.6e9 two-sided, ≫ 31.5 M per year.
        let one_side = siegmund_arl(0.0, 0.5, 20.0);
        assert!((one_side / 3.11e9 - 1.0).abs() < 0.01, "{one_side:e}");
        assert!(one_side / 2.0 > 40.0 * 31.536e6);
        // 10 % deviation at 1 %: Δ = 9.5, ≈ 2.2 observations.
        let delay = siegmund_arl(10.0, 0.5, 20.0);
        assert!((delay - 2.22).abs() < 0.01, "{delay}");
        assert_eq!(siegmund_arl(0.5, 0.5, 20.0), 21.166 * 21.166);
    }
}
