//! Online estimate of the torque deviation factor γ and detection of deviations, from what a
//! real turbine controller has: the measured generator speed, the torque reference and the power
//! meter's reading — never γ itself.
//!
//! - [`estimator`]: γ as the random-walk state of a scalar Kalman filter.
//! - [`detector`]: a two-sided CUSUM on the residuals against the nominal γ0 = 1.

pub mod detector;
pub mod estimator;

pub use detector::{CusumDetector, CusumState, normalised_residual, siegmund_arl};
pub use estimator::{GammaEstimator, GammaState};
