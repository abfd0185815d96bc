//! The turbine model of the paper: the c_P surface, the turbine's power and torque (3)–(5) with
//! its γ-shifted equilibria (10), the regimes (16)–(19), the signals between controller and
//! plant, and the drive train (6) with m_M = γ m_M,ref.

pub mod cp;
pub mod plant;
pub mod regime;
pub mod signals;
pub mod turbine;
