//! Seeded turbulent longitudinal wind inside each 10-min sample: the Kaimal spectrum of
//! IEC 61400-1 (ed. 3, Annex C) synthesised by an inverse FFT.
//!
//! The paper holds each 10-min mean wind constant for its 600 s. Here, sample `index` with mean
//! `V` becomes `N = T/dt` values at the control period `dt` (default 1 s, `T` = 600 s):
//!
//! ```text
//! u(t_n) = V + Σ_{k=1}^{⌊N/2⌋} a_k cos(2π f_k t_n + φ_k),   f_k = k/T,   t_n = n·dt,
//! a_k = sqrt(2 S_u(f_k) Δf),   Δf = 1/T,   φ_k uniform over a 2π interval,
//! S_u(f) = 4 σ² (L/V) / (1 + 6 f L/V)^(5/3),   σ = TI·V,   L = 8.1 Λ₁,   Λ₁ = 0.7 min(z_hub, 60 m).
//! ```
//!
//! There is no `k = 0` term, and every harmonic completes whole periods in `T`: the mean of the
//! `N` values is `V` exactly (to rounding; the rounding residue is removed).
//!
//! **Captured variance.** `∫₀^∞ S_u df = σ²`, but the discrete spectrum from `1/T` to the Nyquist
//! frequency `1/(2 dt)` holds less: the part below `1/T` is the variation of the 10-min means
//! themselves (already in the data), and the part above Nyquist is not seen at the control period.
//! The spectrum is *not* rescaled; [`KaimalTurbulence::captured_variance_fraction`] gives
//! `Σ_k S_u(f_k) Δf / σ²` (0.85 at 10 m/s, 0.78 at 5 m/s, 0.87 at 15 m/s for `L` = 340.2 m,
//! `dt` = 1 s, `T` = 600 s; the harmonic at `f_k` stands for the band `(k ± ½)/T`).
//!
//! **Fixed amplitudes.** The amplitudes are the spectrum's, only the phases are random: by
//! Parseval every segment has the same variance `Σ_k a_k²/2` (up to the Nyquist term's share), and
//! the values are close to, not exactly, Gaussian. The spread of the variance between real 10-min
//! periods is not modelled.
//!
//! **Negative wind.** Values below 0 are clamped at 0 (a turbine sees no negative longitudinal
//! wind); the mean of a clamped sample is then slightly *higher* than `V`.
//! [`KaimalTurbulence::last_clamped`] counts the clamped points of the last sample. With
//! `TI` ≤ 0.3 this happens only for means of a few m/s, where the turbine is below cut-in anyway.
//!
//! **Determinism.** The phases of sample `index` come from a `ChaCha8Rng` seeded with
//! `seed_from_u64(seed)` on stream `index`: the winds depend only on (seed, index, mean, TI, dt,
//! T, L), not on which samples were drawn before. A node that processes samples one by one and an
//! in-process loop produce bit-identical winds. Per sample, the amplitudes and phases use plain
//! arithmetic only (no `sin`, `cos`, `cbrt` of the platform's math library); across machines the
//! bits can still differ in the last place, as rustfft chooses its SIMD code at run time and the
//! FFT twiddles come from the math library.
//!
//! `TI` = 0 is the paper's method: the sample is the mean, unchanged, and no random numbers are
//! drawn.

use std::sync::Arc;

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use thiserror::Error;

/// Largest number of points per sample accepted (`sample_duration / control_period`).
pub const MAX_POINTS: usize = 1 << 24;

/// `(sin φ, cos φ)` of a phase uniform over a 2π interval, from 64 random bits: bits 63–62 choose
/// the quadrant `q`, bits 51–0 a fraction `r` in `[0, 1)`, and `φ = q π/2 + (r − ½) π/2`.
/// The fdlibm minimax kernels on `|α| ≤ π/4` (about 1 ulp), branch-free plain arithmetic: the loop
/// vectorises and its bits do not depend on the platform's math library.
#[inline(always)]
fn phasor(bits: u64) -> (f64, f64) {
    const S: [f64; 6] = [
        -0.16666666666666632,
        0.00833333333332249,
        -0.0001984126982985795,
        2.7557313707070068e-06,
        -2.5050760253406863e-08,
        1.58969099521155e-10,
    ];
    const C: [f64; 6] = [
        0.0416666666666666,
        -0.001388888888887411,
        2.480158728947673e-05,
        -2.7557314351390663e-07,
        2.087572321298175e-09,
        -1.1359647557788195e-11,
    ];
    let r = f64::from_bits(0x3FF0_0000_0000_0000 | (bits & ((1 << 52) - 1))) - 1.0;
    let x = (r - 0.5) * std::f64::consts::FRAC_PI_2;
    let z = x * x;
    let sin = x + x * z * (S[0] + z * (S[1] + z * (S[2] + z * (S[3] + z * (S[4] + z * S[5])))));
    let cos = 1.0 - 0.5 * z
        + z * z * (C[0] + z * (C[1] + z * (C[2] + z * (C[3] + z * (C[4] + z * C[5])))));
    // Times i^q: q = 1 swaps to (cos, −sin); bit 63 (q = 2, 3) negates both.
    let odd = bits & (1 << 62) != 0;
    let (s, c) = if odd { (cos, -sin) } else { (sin, cos) };
    let negate = bits & (1 << 63);
    (
        f64::from_bits(s.to_bits() ^ negate),
        f64::from_bits(c.to_bits() ^ negate),
    )
}

/// `u^(-1/3)` for `u` in `[1, 1e200]`, to about 1 ulp, without division: a bit-level first guess
/// (within 3.5 %) and four Newton steps `v ← v (4 − u v³)/3` (quadratic convergence).
#[inline(always)]
fn inverse_cbrt(u: f64) -> f64 {
    let mut v = f64::from_bits(0x553E_F0FF_289D_D796 - u.to_bits() / 3);
    for _ in 0..4 {
        v *= (4.0 - u * v * v * v) * (1.0 / 3.0);
    }
    v
}

/// Errors constructing a [`KaimalTurbulence`]; each names the parameter.
#[derive(Debug, Error, PartialEq)]
pub enum TurbulenceError {
    /// The turbulence intensity is negative, NaN or above 1.
    #[error("turbulence_intensity must be in 0..=1 (0 = constant 10-min mean), got {0}")]
    TurbulenceIntensity(f64),
    /// The control period is not finite and positive.
    #[error("control_period must be finite and > 0 s, got {0}")]
    ControlPeriod(f64),
    /// The sample duration is not finite and positive.
    #[error("sample_duration must be finite and > 0 s, got {0}")]
    SampleDuration(f64),
    /// The sample duration is not a whole number of control periods.
    #[error(
        "sample_duration / control_period must be a whole number of steps, got {sample_duration} s / {control_period} s = {ratio}"
    )]
    NotIntegral {
        /// The sample duration \[s\].
        sample_duration: f64,
        /// The control period \[s\].
        control_period: f64,
        /// Their ratio.
        ratio: f64,
    },
    /// Too many (or no) points per sample.
    #[error(
        "sample_duration / control_period = {points} points per sample; must be in 1..={max}",
        max = MAX_POINTS
    )]
    Points {
        /// The number of points asked for.
        points: f64,
    },
    /// The integral length scale is not finite and positive.
    #[error("length_scale_m must be finite and > 0 m, got {0}")]
    LengthScale(f64),
}

/// The IEC 61400-1 (ed. 3) Kaimal integral scale of the longitudinal component \[m\]:
/// `L = 8.1 Λ₁`, `Λ₁ = 0.7 min(z_hub, 60 m)`. Hub heights of 60 m and above give 340.2 m.
pub fn iec_length_scale(hub_height_m: f64) -> f64 {
    8.1 * 0.7 * hub_height_m.min(60.0)
}

/// The Kaimal one-sided power spectral density of the longitudinal wind \[m²/s² per Hz\]:
/// `S_u(f) = 4 σ² (L/V) / (1 + 6 f L/V)^(5/3)` with `σ = TI·V`. Zero for `V` ≤ 0.
pub fn kaimal_spectrum(
    frequency_hz: f64,
    mean: f64,
    turbulence_intensity: f64,
    length_scale_m: f64,
) -> f64 {
    if !(mean > 0.0) {
        return 0.0;
    }
    let sigma = turbulence_intensity * mean;
    let l_over_v = length_scale_m / mean;
    4.0 * sigma * sigma * l_over_v / (1.0 + 6.0 * frequency_hz * l_over_v).powf(5.0 / 3.0)
}

/// Seeded synthesis of the turbulent longitudinal wind inside 10-min samples (see the
/// [module documentation](self)).
///
/// The FFT plan and all buffers are made once, in [`KaimalTurbulence::new`]; [`sample`] allocates
/// nothing.
///
/// [`sample`]: KaimalTurbulence::sample
pub struct KaimalTurbulence {
    turbulence_intensity: f64,
    seed: u64,
    control_period: f64,
    sample_duration: f64,
    length_scale_m: f64,
    /// `6 f_k L` for k = 1..=N/2 (divide by V for `6 f_k L/V`).
    six_f_l: Vec<f64>,
    /// a_k of the current sample.
    amplitudes: Vec<f64>,
    /// The random draws of the current sample, one per harmonic.
    draws: Vec<u64>,
    /// `c_k = a_k e^{iφ_k}` of the current sample, k = 1..=N/2.
    harmonics: Vec<Complex<f64>>,
    /// Even N: an inverse FFT of length N/2 of the packed spectrum (even samples in the real
    /// parts, odd ones in the imaginary parts); odd N: one of length N.
    fft: Arc<dyn Fft<f64>>,
    /// Even N: `e^{2πik/N}`, k = 0..N/2 (the odd samples' shift); odd N: empty.
    twiddles: Vec<Complex<f64>>,
    spectrum: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
    out: Vec<f64>,
    last_clamped: usize,
}

impl std::fmt::Debug for KaimalTurbulence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("KaimalTurbulence")
            .field("turbulence_intensity", &self.turbulence_intensity)
            .field("seed", &self.seed)
            .field("control_period", &self.control_period)
            .field("sample_duration", &self.sample_duration)
            .field("length_scale_m", &self.length_scale_m)
            .field("points", &self.out.len())
            .finish_non_exhaustive()
    }
}

impl KaimalTurbulence {
    /// The IEC 61400-1 (ed. 3) integral scale for hub heights ≥ 60 m (the paper's 80 m hub):
    /// `8.1 · 0.7 · 60 m` = 340.2 m. See [`iec_length_scale`] for lower hubs.
    pub const IEC_LENGTH_SCALE_M: f64 = 340.2;

    /// The default control period \[s\].
    pub const DEFAULT_CONTROL_PERIOD_S: f64 = 1.0;

    /// The default sample duration \[s\]: 10-min means.
    pub const DEFAULT_SAMPLE_DURATION_S: f64 = 600.0;

    /// A synthesiser for samples of `sample_duration` \[s\] at `control_period` \[s\] with the
    /// Kaimal integral scale `length_scale_m` \[m\] (e.g. [`Self::IEC_LENGTH_SCALE_M`] or
    /// [`iec_length_scale`]`(hub_height)`). `turbulence_intensity` = σ/V in 0..=1; 0 = the
    /// paper's constant wind.
    pub fn new(
        turbulence_intensity: f64,
        seed: u64,
        control_period: f64,
        sample_duration: f64,
        length_scale_m: f64,
    ) -> Result<Self, TurbulenceError> {
        if !(0.0..=1.0).contains(&turbulence_intensity) {
            return Err(TurbulenceError::TurbulenceIntensity(turbulence_intensity));
        }
        if !(control_period.is_finite() && control_period > 0.0) {
            return Err(TurbulenceError::ControlPeriod(control_period));
        }
        if !(sample_duration.is_finite() && sample_duration > 0.0) {
            return Err(TurbulenceError::SampleDuration(sample_duration));
        }
        if !(length_scale_m.is_finite() && length_scale_m > 0.0) {
            return Err(TurbulenceError::LengthScale(length_scale_m));
        }
        let ratio = sample_duration / control_period;
        let rounded = ratio.round();
        if !(rounded >= 1.0 && rounded <= MAX_POINTS as f64) {
            return Err(TurbulenceError::Points { points: ratio });
        }
        if (ratio - rounded).abs() > 1e-9 * rounded.max(1.0) {
            return Err(TurbulenceError::NotIntegral {
                sample_duration,
                control_period,
                ratio,
            });
        }
        let n = rounded as usize;
        let six_f_l: Vec<f64> = (1..=n / 2)
            .map(|k| 6.0 * (k as f64 / sample_duration) * length_scale_m)
            .collect();
        let (fft_len, twiddles) = if n.is_multiple_of(2) {
            let twiddles = (0..n / 2)
                .map(|k| Complex::from_polar(1.0, std::f64::consts::TAU * k as f64 / n as f64))
                .collect();
            (n / 2, twiddles)
        } else {
            (n, Vec::new())
        };
        let fft = FftPlanner::new().plan_fft_inverse(fft_len);
        let scratch = vec![Complex::default(); fft.get_inplace_scratch_len()];
        Ok(KaimalTurbulence {
            turbulence_intensity,
            seed,
            control_period,
            sample_duration,
            length_scale_m,
            amplitudes: vec![0.0; six_f_l.len()],
            draws: vec![0; six_f_l.len()],
            harmonics: vec![Complex::default(); six_f_l.len()],
            six_f_l,
            fft,
            twiddles,
            spectrum: vec![Complex::default(); fft_len],
            scratch,
            out: vec![0.0; n],
            last_clamped: 0,
        })
    }

    /// `TI` = 0: every sample is its mean, unchanged (the paper's method).
    pub fn is_off(&self) -> bool {
        self.turbulence_intensity == 0.0
    }

    /// The turbulence intensity σ/V.
    pub fn turbulence_intensity(&self) -> f64 {
        self.turbulence_intensity
    }

    /// The seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The control period `dt` \[s\].
    pub fn control_period(&self) -> f64 {
        self.control_period
    }

    /// The sample duration `T` \[s\].
    pub fn sample_duration(&self) -> f64 {
        self.sample_duration
    }

    /// The Kaimal integral scale `L` \[m\].
    pub fn length_scale_m(&self) -> f64 {
        self.length_scale_m
    }

    /// Values per sample, `N = T/dt`.
    pub fn points(&self) -> usize {
        self.out.len()
    }

    /// Points of the last [`sample`](Self::sample) clamped at 0 m/s.
    pub fn last_clamped(&self) -> usize {
        self.last_clamped
    }

    /// The variance the discrete spectrum holds for a sample of mean `mean`, over σ²:
    /// `Σ_{k=1}^{⌊N/2⌋} S_u(k/T) / T / (TI·V)²`, below 1 (see the module documentation). Zero
    /// for `mean` ≤ 0 (and undefined, returned as 0, when [`is_off`](Self::is_off)).
    pub fn captured_variance_fraction(&self, mean: f64) -> f64 {
        if !(mean > 0.0) || self.is_off() {
            return 0.0;
        }
        let sigma2 = (self.turbulence_intensity * mean).powi(2);
        let sum: f64 = (1..=self.points() / 2)
            .map(|k| {
                kaimal_spectrum(
                    k as f64 / self.sample_duration,
                    mean,
                    self.turbulence_intensity,
                    self.length_scale_m,
                )
            })
            .sum();
        sum / self.sample_duration / sigma2
    }

    /// The wind at each control period of sample `index` whose 10-min mean is `mean` \[m/s\]
    /// (`N` = [`points`](Self::points) values, the first at the sample's start).
    ///
    /// Unclamped, the values average to `mean` (to rounding). Values below 0 are clamped at 0
    /// ([`last_clamped`](Self::last_clamped) counts them). When [`is_off`](Self::is_off), or for
    /// `mean` ≤ 0 or not finite, every value is `mean`, unchanged.
    pub fn sample(&mut self, index: u64, mean: f64) -> &[f64] {
        self.last_clamped = 0;
        if self.is_off() || !(mean > 0.0) || !mean.is_finite() {
            self.out.fill(mean);
            return &self.out;
        }
        // a_k = sqrt(2 S(f_k)/T) = TI sqrt(8 V L / T) (1 + 6 f_k L/V)^(-5/6). Pure arithmetic (no
        // libm): the loop vectorises and its bits do not depend on the platform's math library.
        // u is capped where a_k underflows anyway (tiny means), keeping the cube root finite.
        let gain = self.turbulence_intensity
            * (8.0 * mean * self.length_scale_m / self.sample_duration).sqrt();
        let inv_mean = 1.0 / mean;
        for (a, &six_f_l) in self.amplitudes.iter_mut().zip(&self.six_f_l) {
            // (1 + 6 f_k L/V)^(-5/6) = sqrt(v⁵), v = (1 + 6 f_k L/V)^(-1/3).
            let v = inverse_cbrt((1.0 + six_f_l * inv_mean).min(1e200));
            *a = gain * (v * v * v * v * v).sqrt();
        }
        // Uniform phases: one 64-bit draw per harmonic (the stream of sample `index`), then a
        // branch-free sine and cosine.
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(index);
        for d in &mut self.draws {
            *d = rng.random();
        }
        for ((c, &a), &d) in self
            .harmonics
            .iter_mut()
            .zip(&self.amplitudes)
            .zip(&self.draws)
        {
            let (sin, cos) = phasor(d);
            *c = Complex::new(a * cos, a * sin);
        }
        self.fluctuations();
        // The fluctuations sum to 0 up to rounding; remove that residue too.
        let mut sums = [0.0; 4];
        let mut chunks = self.out.chunks_exact(4);
        for chunk in &mut chunks {
            for (s, x) in sums.iter_mut().zip(chunk) {
                *s += x;
            }
        }
        let total =
            (sums[0] + sums[1]) + (sums[2] + sums[3]) + chunks.remainder().iter().sum::<f64>();
        let residue = total / self.out.len() as f64;
        let mut clamped = 0;
        for out in &mut self.out {
            let v = mean + (*out - residue);
            clamped += usize::from(v < 0.0);
            *out = v.max(0.0);
        }
        self.last_clamped = clamped;
        &self.out
    }

    /// `out[n] = Re Σ_{k=1}^{N/2} c_k e^{2πi kn/N} = Σ_k a_k cos(2π kn/N + φ_k)` by an inverse
    /// FFT (rustfft's inverse is `e^{+2πi kn/N}`, unnormalised).
    fn fluctuations(&mut self) {
        let n = self.out.len();
        if self.twiddles.is_empty() {
            // Odd N: the full complex transform, real part.
            self.spectrum.fill(Complex::default());
            self.spectrum[1..=self.harmonics.len()].copy_from_slice(&self.harmonics);
            self.fft
                .process_with_scratch(&mut self.spectrum, &mut self.scratch);
            for (out, z) in self.out.iter_mut().zip(&self.spectrum) {
                *out = z.re;
            }
            return;
        }
        // Even N = 2M: x[n] = Σ_k X_k e^{2πi kn/N} with the Hermitian X_k = c_k/2,
        // X_{N-k} = conj(c_k)/2 (0 < k < M), X_M = Re c_M, X_0 = 0. Then
        // z[m] = x[2m] + i x[2m+1] = Σ_{k<M} (E_k + i O_k) e^{2πi km/M} with
        // E_k = X_k + X_{k+M}, O_k = (X_k − X_{k+M}) e^{2πi k/N}.
        let m = n / 2;
        let c = &self.harmonics;
        let nyquist = c[m - 1].re;
        self.spectrum[0] = Complex::new(nyquist, -nyquist);
        for k in 1..m {
            let x_k = c[k - 1] * 0.5;
            let x_k_m = c[m - k - 1].conj() * 0.5;
            let odd = (x_k - x_k_m) * self.twiddles[k];
            self.spectrum[k] = x_k + x_k_m + Complex::new(-odd.im, odd.re);
        }
        self.fft
            .process_with_scratch(&mut self.spectrum, &mut self.scratch);
        for (pair, z) in self.out.chunks_exact_mut(2).zip(&self.spectrum) {
            pair[0] = z.re;
            pair[1] = z.im;
        }
    }
}

#[cfg(test)]
mod tests;
