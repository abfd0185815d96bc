//! The γ estimator: a scalar Kalman filter with γ as a random-walk state.
//!
//! Measurement, in per-unit of rated power: `y = γ x + v`, with `x = −ω_meas m_M,ref / p_nom`
//! the power the reference should give and `v` the meter's error, relative to its reading.
//! Dividing by `x` (which the gate keeps away from 0) gives the equivalent scalar measurement
//! `r = y / x = γ + v / x`, whose noise is `σ_rel · max(|γ̂|, x_min / |x|)`: the meter's error at
//! the predicted reading `γ̂ x`, floored at its error at the smallest power used. In this form
//! the update needs no `x²` (no overflow) and the gain does not depend on the operating point.
//!
//! The noise is scaled with the *predicted* reading `γ̂ x`, not with the reading `y` itself: a
//! weight that depends on the current noise sample favours the readings that happen to be low
//! and biases γ̂ by about `−2 σ_rel²` (−0.02 % at 1 %; −0.019 % measured over 2000 seeds); the
//! prediction is independent of it.

use serde::Serialize;

/// Seconds per day, the time unit of the drift parameter.
pub const SECONDS_PER_DAY: f64 = 86_400.0;

/// Largest `|y / x|` taken as a reading of γ: a meter reading ten times what the reference should
/// give is a fault of the meter, not a torque factor. Clamping keeps one corrupt sample from
/// throwing γ̂ arbitrarily far (and keeps every quantity finite).
pub const RATIO_LIMIT: f64 = 10.0;

/// The filter's state record: estimate and its variance.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct GammaState {
    /// γ̂ \[1\].
    pub gamma: f64,
    /// Variance of γ̂ \[1\].
    pub variance: f64,
}

/// Scalar Kalman filter for γ (random walk `γ_k = γ_{k−1} + w`, `Var w = q dt`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GammaEstimator {
    /// σ_rel: the meter's standard error as a fraction of its reading.
    meter_accuracy: f64,
    /// q [1/s]: variance of γ's random walk per second of production.
    drift_rate: f64,
    /// Largest variance: the prior's. A long run of large `dt` cannot make γ̂ less certain than
    /// knowing only the nominal prior.
    max_variance: f64,
    /// x_min [pu]: smaller reference powers are not used.
    min_power: f64,
    state: GammaState,
}

impl GammaEstimator {
    /// A filter at the nominal γ̂ = 1 with standard deviation `initial_std`.
    ///
    /// `meter_accuracy` is σ_rel (0.01 for 1 %), `drift_per_sqrt_day` the random walk's standard
    /// deviation after one day of production, `min_power` x_min in per-unit. The arguments are
    /// assumed valid (see [`MonitorParams::validate`](super::MonitorParams::validate)).
    pub fn new(
        meter_accuracy: f64,
        drift_per_sqrt_day: f64,
        initial_std: f64,
        min_power: f64,
    ) -> Self {
        let max_variance = initial_std * initial_std;
        GammaEstimator {
            meter_accuracy,
            drift_rate: drift_per_sqrt_day * drift_per_sqrt_day / SECONDS_PER_DAY,
            max_variance,
            min_power,
            state: GammaState {
                gamma: 1.0,
                variance: max_variance,
            },
        }
    }

    /// The state record.
    pub fn state(&self) -> GammaState {
        self.state
    }

    /// γ̂.
    pub fn gamma(&self) -> f64 {
        self.state.gamma
    }

    /// Standard deviation of γ̂.
    pub fn std(&self) -> f64 {
        self.state.variance.sqrt()
    }

    /// q [1/s], the random walk's variance per second.
    pub fn drift_rate(&self) -> f64 {
        self.drift_rate
    }

    /// Whether a reference power `x` and reading `y` \[pu\] carry information on γ: both finite
    /// and `|x| ≥ x_min`.
    #[inline]
    pub fn usable(&self, reference: f64, measured: f64) -> bool {
        reference.is_finite() && measured.is_finite() && reference.abs() >= self.min_power
    }

    /// One observation over `dt` seconds of production: reference power `reference` = x and
    /// reading `measured` = y, both in per-unit. Returns whether it was used; an unusable one
    /// (see [`usable`](Self::usable)) leaves the state unchanged.
    #[inline]
    pub fn update(&mut self, dt: f64, reference: f64, measured: f64) -> bool {
        if !self.usable(reference, measured) {
            return false;
        }
        // `max` also maps a NaN or negative period to no drift.
        let predicted =
            (self.state.variance + self.drift_rate * dt.max(0.0)).min(self.max_variance);
        let inv_reference = 1.0 / reference;
        let ratio = (measured * inv_reference).clamp(-RATIO_LIMIT, RATIO_LIMIT);
        let scale = self
            .state
            .gamma
            .abs()
            .max(self.min_power * inv_reference.abs());
        let noise = (self.meter_accuracy * scale).powi(2);
        let total = predicted + noise;
        if !(total > 0.0) {
            // Only reachable with a zero variance and an x so large that the noise underflows.
            return false;
        }
        let gain = predicted / total;
        self.state.gamma += gain * (ratio - self.state.gamma);
        // K R = P⁻ R / (P⁻ + R): the same as (1 − K) P⁻, in a form that stays positive.
        self.state.variance = gain * noise;
        true
    }

    /// Steady-state gain and variance at nominal γ for observations every `dt` seconds (the
    /// Riccati equation's fixed point: `P⁻² − Q P⁻ − Q R = 0`, `Q = q dt`, `R = σ_rel²`).
    pub fn steady_state(&self, dt: f64) -> (f64, f64) {
        let q = self.drift_rate * dt;
        let r = self.meter_accuracy * self.meter_accuracy;
        let predicted = (0.5 * (q + (q * q + 4.0 * q * r).sqrt())).min(self.max_variance);
        let gain = predicted / (predicted + r);
        (gain, predicted * r / (predicted + r))
    }

    /// Tracking time constant \[s\] at steady state for observations every `dt` seconds: an
    /// error decays as `e^{−t/τ}`. About `σ_rel · sqrt(dt / q)` while the gain is small.
    pub fn time_constant(&self, dt: f64) -> f64 {
        let (gain, _) = self.steady_state(dt);
        -dt / (1.0 - gain).ln()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn filter() -> GammaEstimator {
        GammaEstimator::new(0.01, 0.01, 0.1, 0.02)
    }

    #[test]
    fn starts_nominal() {
        let f = filter();
        assert_eq!(f.gamma(), 1.0);
        assert!((f.std() - 0.1).abs() < 1e-15);
        assert!((f.drift_rate() - 1e-4 / 86_400.0).abs() < 1e-20);
    }

    #[test]
    fn one_exact_reading_moves_nearly_all_the_way() {
        let mut f = filter();
        assert!(f.update(1.0, 0.5, 0.45));
        // K = 0.01 / (0.01 + 1e-4) ≈ 0.990.
        assert!((f.gamma() - 0.9).abs() < 0.002, "{}", f.gamma());
        assert!(f.std() < 0.01);
    }

    #[test]
    fn equals_the_textbook_update() {
        let mut f = filter();
        f.update(600.0, 0.3, 0.29);
        let s0 = f.state();
        let (x, y, dt) = (0.7, 0.66, 600.0);
        let p = s0.variance + f.drift_rate() * dt;
        let r = (0.01 * s0.gamma * x).powi(2);
        let k = p * x / (x * x * p + r);
        let gamma = s0.gamma + k * (y - s0.gamma * x);
        let var = (1.0 - k * x) * p;
        f.update(dt, x, y);
        assert!((f.gamma() - gamma).abs() < 1e-14);
        assert!((f.state().variance - var).abs() < 1e-18);
    }

    #[test]
    fn holds_unusable_readings() {
        let mut f = filter();
        f.update(1.0, 0.5, 0.45);
        let s = f.state();
        for (x, y) in [
            (0.0, 0.0),
            (0.019, 0.5),
            (-0.01, 0.3),
            (f64::NAN, 0.5),
            (0.5, f64::INFINITY),
        ] {
            assert!(!f.update(600.0, x, y));
            assert_eq!(f.state(), s);
        }
        // The threshold itself is used, on either sign.
        assert!(f.update(1.0, -0.02, -0.018));
    }

    #[test]
    fn variance_never_exceeds_the_prior() {
        let mut f = filter();
        f.update(1.0, 0.5, 0.5);
        f.update(1e12, 0.5, 0.5);
        assert!(f.std() <= 0.1);
    }

    #[test]
    fn steady_state_figures() {
        let f = filter();
        let (k1, p1) = f.steady_state(1.0);
        let (k600, p600) = f.steady_state(600.0);
        // Small-gain approximations: K ≈ sqrt(q dt) / σ_rel, P ≈ σ_rel sqrt(q dt).
        assert!((k1 - 3.4e-3).abs() < 1e-4, "{k1}");
        assert!((p1.sqrt() - 5.8e-4).abs() < 1e-5, "{}", p1.sqrt());
        assert!((k600 - 0.080).abs() < 1e-3, "{k600}");
        assert!((p600.sqrt() - 2.83e-3).abs() < 2e-5, "{}", p600.sqrt());
        let t1 = f.time_constant(1.0);
        let t600 = f.time_constant(600.0);
        assert!((t1 - 294.0).abs() < 2.0, "{t1}");
        assert!((t600 - 7200.0).abs() < 200.0, "{t600}");
    }
}
