//! Operating regimes by wind speed, Fig. 2 and (16)–(19), and the choice of regime-III law.

use serde::Serialize;

use crate::params::ParamError;

/// Operating regime, Fig. 2.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub enum Regime {
    /// Standstill, too little wind: `0 ≤ v < v_cut-in`.
    I,
    /// Variable power, MPPT: `v_cut-in ≤ v < v_nom`.
    II,
    /// Nominal power: `v_nom ≤ v < v_cut-out`.
    III,
    /// Standstill, too much wind: `v ≥ v_cut-out`.
    IV,
}

impl Regime {
    /// All regimes in order.
    pub const ALL: [Regime; 4] = [Regime::I, Regime::II, Regime::III, Regime::IV];

    /// Half-open intervals of (16)–(19).
    pub fn classify(wind_speed: f64, cut_in: f64, rated: f64, cut_out: f64) -> Regime {
        if wind_speed < cut_in {
            Regime::I
        } else if wind_speed < rated {
            Regime::II
        } else if wind_speed < cut_out {
            Regime::III
        } else {
            Regime::IV
        }
    }

    /// 0 for I … 3 for IV.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The regime of an index 0–3 (as carried in messages).
    pub fn from_index(i: usize) -> Option<Regime> {
        Regime::ALL.get(i).copied()
    }

    /// `I`, `II`, `III`, `IV`.
    pub fn name(self) -> &'static str {
        ["I", "II", "III", "IV"][self.index()]
    }
}

/// How the torque reference is formed in regime III.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Regime3Law {
    /// `m_M,ref = −m_M,nom`, (14).
    ConstantTorque,
    /// `m_M,ref = −p_T,nom / (g_r ω_T,meas)`, Remark III.2.
    ConstantPower,
}

impl Regime3Law {
    /// Parses the `regime3_law` parameter.
    pub fn parse(text: &str) -> Result<Self, ParamError> {
        match text {
            "constant-torque" => Ok(Regime3Law::ConstantTorque),
            "constant-power" => Ok(Regime3Law::ConstantPower),
            other => Err(ParamError::invalid(
                "regime3_law",
                "must be `constant-torque` or `constant-power`",
                other,
            )),
        }
    }

    /// The parameter text.
    pub fn as_str(self) -> &'static str {
        match self {
            Regime3Law::ConstantTorque => "constant-torque",
            Regime3Law::ConstantPower => "constant-power",
        }
    }
}
