//! Measurement errors: the speed and wind sensors and the power meter.

use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::faults::{Dropout, PowerMeterError, SensorError};

/// One sensor of the controller's inputs (generator speed or wind speed), with its own random
/// stream.
#[derive(Clone, Debug)]
pub struct SensorModel {
    gain: f64,
    bias: f64,
    noise_std: f64,
    stuck_from: Option<f64>,
    dropouts: Vec<Dropout>,
    /// Nothing to model: the reading is the true value.
    ideal: bool,
    last: Option<f64>,
    rng: ChaCha8Rng,
}

impl SensorModel {
    /// A sensor with the errors `e`, drawing its noise from `rng`.
    pub fn new(e: &SensorError, rng: ChaCha8Rng) -> Self {
        SensorModel {
            gain: e.gain,
            bias: e.bias,
            noise_std: e.noise_std,
            stuck_from: e.stuck_from,
            dropouts: e.dropouts.clone(),
            ideal: e.is_ideal(),
            last: None,
            rng,
        }
    }

    /// The reading of `true_value` at `t` [Unix s]: gain · true + bias + noise_std · N(0, 1);
    /// from `stuck_from` on and during a dropout, the last reading (if there was none yet, one is
    /// taken and then held). A random number is drawn only when a reading is taken with noise.
    #[inline]
    pub fn read(&mut self, true_value: f64, t: f64) -> f64 {
        if self.ideal {
            return true_value;
        }
        if let Some(last) = self.last {
            let stuck = self.stuck_from.is_some_and(|s| t >= s);
            let dropped = self
                .dropouts
                .iter()
                .any(|d| t >= d.at && t < d.at + d.duration_s);
            if stuck || dropped {
                return last;
            }
        }
        let mut r = self.gain * true_value + self.bias;
        if self.noise_std > 0.0 {
            let z: f64 = StandardNormal.sample(&mut self.rng);
            r += self.noise_std * z;
        }
        self.last = Some(r);
        r
    }

    /// The last reading, if any.
    pub fn last(&self) -> Option<f64> {
        self.last
    }

    /// The systematic part of a reading, `gain · true + bias`: no noise drawn, no state changed
    /// (the steady-state method's equilibria are found with it).
    pub fn expected(&self, true_value: f64, _t: f64) -> f64 {
        if self.ideal {
            true_value
        } else {
            self.gain * true_value + self.bias
        }
    }
}

/// The electrical power meter, with its own random stream.
#[derive(Clone, Debug)]
pub struct PowerMeter {
    gain: f64,
    noise_rel: f64,
    bias_w: f64,
    rng: ChaCha8Rng,
}

impl PowerMeter {
    /// A meter with the errors `e`, drawing its noise from `rng`.
    pub fn new(e: &PowerMeterError, rng: ChaCha8Rng) -> Self {
        PowerMeter {
            gain: e.gain,
            noise_rel: e.noise_std_pct / 100.0,
            bias_w: e.bias_w,
            rng,
        }
    }

    /// The reading \[W\] of `true_power` \[W\]: gain · true · (1 + noise_std_pct/100 · N(0, 1)) +
    /// bias_w. A random number is drawn only with noise.
    #[inline]
    pub fn read(&mut self, true_power: f64) -> f64 {
        let mut r = self.gain * true_power;
        if self.noise_rel > 0.0 {
            let z: f64 = StandardNormal.sample(&mut self.rng);
            r *= 1.0 + self.noise_rel * z;
        }
        r + self.bias_w
    }

    /// The reading without noise: `gain · true + bias` (no random number drawn).
    pub fn expected(&self, true_power: f64) -> f64 {
        self.gain * true_power + self.bias_w
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::faults::{Stream, stream_rng};

    fn stats(x: &[f64]) -> (f64, f64) {
        let n = x.len() as f64;
        let mean = x.iter().sum::<f64>() / n;
        let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, var.sqrt())
    }

    fn sensor(e: SensorError) -> SensorModel {
        SensorModel::new(&e, stream_rng(7, Stream::WindSpeed))
    }

    #[test]
    fn gain_bias_noise_statistics() {
        let mut s = sensor(SensorError {
            gain: 1.1,
            bias: -0.3,
            noise_std: 0.5,
            ..Default::default()
        });
        let r: Vec<f64> = (0..10_000).map(|i| s.read(8.0, i as f64)).collect();
        let (mean, std) = stats(&r);
        // 4σ of the mean estimate: 0.5/√10⁴ = 0.005.
        assert!((mean - (1.1 * 8.0 - 0.3)).abs() < 0.02, "{mean}");
        assert!((std - 0.5).abs() < 0.02, "{std}");
        let mut exact = sensor(SensorError {
            gain: 2.0,
            bias: 1.0,
            ..Default::default()
        });
        assert_eq!(exact.read(3.0, 0.0), 7.0);
        let mut ideal = sensor(SensorError::default());
        assert_eq!(ideal.read(3.25, 0.0), 3.25);
    }

    #[test]
    fn stuck_and_dropout_hold_the_last_reading() {
        let mut s = sensor(SensorError {
            stuck_from: Some(100.0),
            dropouts: vec![Dropout {
                at: 10.0,
                duration_s: 5.0,
            }],
            bias: 0.5,
            ..Default::default()
        });
        assert_eq!(s.read(1.0, 9.0), 1.5);
        assert_eq!(s.read(2.0, 10.0), 1.5);
        assert_eq!(s.read(3.0, 14.9), 1.5);
        assert_eq!(s.read(4.0, 15.0), 4.5);
        assert_eq!(s.read(5.0, 99.0), 5.5);
        assert_eq!(s.read(6.0, 100.0), 5.5);
        assert_eq!(s.read(7.0, 1e6), 5.5);
        // Stuck before any reading: the first reading is taken, then held.
        let mut s = sensor(SensorError {
            stuck_from: Some(0.0),
            ..Default::default()
        });
        assert_eq!(s.read(1.0, 5.0), 1.0);
        assert_eq!(s.read(2.0, 6.0), 1.0);
    }

    #[test]
    fn held_readings_draw_nothing() {
        let noisy = SensorError {
            noise_std: 1.0,
            dropouts: vec![Dropout {
                at: 1.0,
                duration_s: 3.0,
            }],
            ..Default::default()
        };
        let mut a = sensor(noisy.clone());
        let mut b = sensor(SensorError {
            dropouts: vec![],
            ..noisy
        });
        let ra: Vec<f64> = [0.0, 1.0, 2.0, 3.0, 4.0].map(|t| a.read(0.0, t)).to_vec();
        let rb: Vec<f64> = [0.0, 4.0].map(|t| b.read(0.0, t)).to_vec();
        assert_eq!(ra[0], rb[0]);
        assert_eq!(ra[1], ra[0]);
        assert_eq!(ra[4], rb[1]);
    }

    #[test]
    fn power_meter() {
        let mut m = PowerMeter::new(
            &PowerMeterError::default(),
            stream_rng(1, Stream::ElectricalPower),
        );
        let r: Vec<f64> = (0..10_000).map(|_| m.read(1e6)).collect();
        let (mean, std) = stats(&r);
        assert!((mean - 1e6).abs() < 4e2, "{mean}");
        assert!((std - 1e4).abs() < 4e2, "{std}");
        let mut m = PowerMeter::new(
            &PowerMeterError {
                gain: 0.9,
                noise_std_pct: 0.0,
                bias_w: -100.0,
            },
            stream_rng(1, Stream::ElectricalPower),
        );
        assert_eq!(m.read(1000.0), 800.0);
    }
}
