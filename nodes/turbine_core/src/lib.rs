//! Pure core of the turbine-gamma project: the wind turbine model of Hackl & Schechner,
//! "Non-ideal torque control of wind turbine systems: Impacts on annual energy production", its
//! regime controller, the generator plant with torque deviation factor γ, wind data, and the
//! energy accounting. No DDS here: the ROS 2 nodes are thin wrappers around these objects, and the
//! in-process study uses the very same ones.
//!
//! The modules name the model's parts:
//! - [`model`]: the c_P surface, the turbine (3)–(5) and its γ-shifted equilibria (10), the
//!   regimes (16)–(19), the controller ↔ plant signals, the drive train (6) with m_M = γ m_M,ref.
//! - [`control`]: the regime controller and its torque laws (7), (14), Remark III.2.
//! - [`wind`]: measured series (wind speed, power) from delimited text.
//! - [`accounting`]: energy per regime, each sample once.
//! - [`study`]: the steady-state and the dynamic method over a series, a turbine's books, the
//!   report (Table II, JSON).
//! - [`monitor`]: online estimate of γ from speed, torque reference and metered power (Kalman
//!   filter), and deviation alarms (CUSUM).
//! - [`params`]: typed ROS 2 parameters and parameter YAML files.
//! - [`faults`]: seeded fault scenarios (Section II's causes of torque deviation): torque steps,
//!   ramps, offsets and thermal drift, sensor errors, command delay and loss.

pub mod accounting;
pub mod control;
pub mod faults;
pub mod model;
pub mod monitor;
pub mod params;
pub mod study;
pub mod wind;

#[cfg(test)]
mod proptests;

pub use control::RegimeController;
pub use model::plant::{GammaPlant, PlantState};
pub use model::regime::Regime;
pub use model::signals::{Measurement, TorqueCommand};
pub use model::turbine::{Turbine, TurbineParams};
pub use study::{Method, Study, run_study};
pub use wind::{ReadOptions, Series};

/// Wind and power data shipped with the project (see `data/PROVENANCE.md`).
pub mod data {
    /// Name of the default wind file, as shown in reports.
    pub const DEFAULT_WIND_NAME: &str = "data/la_haute_borne_R80711_2014_10min.csv";
    /// La Haute Borne (ENGIE) turbine R80711, 2014, 10-min nacelle wind speed.
    pub const DEFAULT_WIND: &str =
        include_str!("../../../data/la_haute_borne_R80711_2014_10min.csv");
    /// Name of the measured power file, as shown in reports.
    pub const DEFAULT_POWER_NAME: &str = "data/la_haute_borne_R80711_2014_power_kw.csv";
    /// The same turbine's measured active power, 2014, 10-min means \[kW\].
    pub const DEFAULT_POWER: &str =
        include_str!("../../../data/la_haute_borne_R80711_2014_power_kw.csv");
}

/// Parameters every ROS 2 node has that are not the model's (skipped when a parameters file
/// is applied to a model parameter set).
pub const ROS_STANDARD_PARAMS: &[&str] = &["use_sim_time"];
