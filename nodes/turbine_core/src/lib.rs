//! Pure core of the turbine-gamma project: the wind turbine model of Hackl & Schechner,
//! "Non-ideal torque control of wind turbine systems: Impacts on annual energy production", its
//! regime controller, the generator plant with torque deviation factor γ, wind data, and the
//! energy accounting. No DDS here: the ROS 2 nodes are thin wrappers around these objects, and the
//! in-process study uses the very same ones.
//!
//! - [`cp`]: c_P(λ, β) surfaces (Slootweg 2003, tables) and the maximum power point.
//! - [`turbine`]: parameters, power and torque (3)–(5), γ-shifted equilibria (10).
//! - [`control`]: regimes (16)–(19) and the torque laws (7), (14), Remark III.2.
//! - [`plant`]: drive train (6) with m_M = γ m_M,ref and ideal pitch, RK4.
//! - [`wind`]: measured series (wind speed, power) from delimited text.
//! - [`accounting`]: energy per regime, each sample once.
//! - [`study`]: the steady-state and the dynamic method over a series.
//! - [`report`]: Table II and the JSON report.
//! - [`params`], [`params_file`]: typed ROS 2 parameters and parameter YAML files.

pub mod accounting;
pub mod books;
pub mod control;
pub mod cp;
pub mod params;
pub mod params_file;
pub mod plant;
pub mod report;
pub mod study;
pub mod turbine;
pub mod wind;

#[cfg(test)]
mod proptests;

pub use control::{Measurement, Regime, RegimeController, TorqueCommand};
pub use plant::{GammaPlant, PlantState};
pub use study::{Method, Study, run_study};
pub use turbine::{Turbine, TurbineParams};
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
    /// The same turbine's measured active power, 2014, 10-min means [kW].
    pub const DEFAULT_POWER: &str =
        include_str!("../../../data/la_haute_borne_R80711_2014_power_kw.csv");
}

/// Parameters every ROS 2 node has that are not the model's (skipped when a parameters file
/// is applied to a model parameter set).
pub const ROS_STANDARD_PARAMS: &[&str] = &["use_sim_time"];
