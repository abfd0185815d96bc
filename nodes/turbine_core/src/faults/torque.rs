//! The machine torque under torque faults: m_M = γ · scale(t) · m_M,ref + offset(t).

use crate::faults::{Ambient, Step, TorqueEntry};
use crate::wind::Series;

/// An ambient temperature series, ready for look-up: missing values filled.
#[derive(Clone, Debug, PartialEq)]
pub struct AmbientSeries {
    /// The file it came from.
    pub path: String,
    /// Sample start times [Unix s], increasing.
    times_s: Vec<f64>,
    /// The values [°C], missing ones filled with the last valid one (before the first valid
    /// one: the first valid one).
    values: Vec<f64>,
    /// The regular step [s].
    step_s: f64,
}

impl AmbientSeries {
    /// From a read series; `None` if it has no valid value.
    pub fn from_series(series: &Series) -> Option<Self> {
        let first = series.samples.iter().find_map(|s| s.value)?;
        let mut last = first;
        let values = series
            .samples
            .iter()
            .map(|s| {
                if let Some(v) = s.value {
                    last = v;
                }
                last
            })
            .collect();
        Some(AmbientSeries {
            path: series.path.clone(),
            times_s: series
                .samples
                .iter()
                .map(|s| s.time_ms as f64 / 1000.0)
                .collect(),
            values,
            step_s: series.step_s,
        })
    }

    /// The temperature at `t` [Unix s]: the sample covering it (the last one starting at or
    /// before t). Outside the file's span the nearest end's value (validation rejects that).
    pub fn at(&self, t: f64) -> f64 {
        let i = self.times_s.partition_point(|&s| s <= t);
        self.values[i.saturating_sub(1)]
    }

    /// Start of the first sample [Unix s].
    pub fn start_s(&self) -> f64 {
        self.times_s[0]
    }

    /// End of the last sample [Unix s] (its start plus the step).
    pub fn end_s(&self) -> f64 {
        self.times_s[self.times_s.len() - 1] + self.step_s
    }

    /// Lowest and highest value of the samples covering [from, to] [°C].
    pub fn range(&self, from: f64, to: f64) -> (f64, f64) {
        let i0 = self
            .times_s
            .partition_point(|&s| s <= from)
            .saturating_sub(1);
        let i1 = self.times_s.partition_point(|&s| s < to).max(i0 + 1);
        self.values[i0..i1]
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            })
    }
}

impl Ambient {
    /// The ambient temperature at `t` [°C].
    #[inline]
    pub fn at(&self, t: f64) -> f64 {
        match self {
            Ambient::Constant(c) => *c,
            Ambient::Series(s) => s.at(t),
        }
    }
}

/// A step or ramp with its start resolved and its starting value known.
#[derive(Clone, Debug, PartialEq)]
struct Piece {
    at: f64,
    ramp_s: f64,
    from: f64,
    to: f64,
}

/// Piecewise-linear in time: `initial` before the first piece, each piece ramps from the value
/// in force at its start, so the curve is continuous even where ramps overlap.
fn pieces(steps: &[&Step], initial: f64, start_s: f64) -> Vec<Piece> {
    let mut out: Vec<Piece> = Vec::with_capacity(steps.len());
    for s in steps {
        let at = s.at.unwrap_or(start_s);
        let from = eval(&out, initial, at);
        out.push(Piece {
            at,
            ramp_s: s.ramp_s,
            from,
            to: s.value,
        });
    }
    out
}

#[inline]
fn eval(pieces: &[Piece], initial: f64, t: f64) -> f64 {
    // Few entries: a linear scan from the end is cheapest.
    match pieces.iter().rev().find(|p| p.at <= t) {
        None => initial,
        Some(p) if p.ramp_s > 0.0 && t < p.at + p.ramp_s => {
            p.from + (p.to - p.from) * (t - p.at) / p.ramp_s
        }
        Some(p) => p.to,
    }
}

/// The generator temperature model of the thermal entry.
#[derive(Clone, Debug, PartialEq)]
struct Thermal {
    coefficient_per_k: f64,
    reference_c: f64,
    ambient: Ambient,
    rise_at_rated_k: f64,
    time_constant_s: f64,
    /// The current temperature rise over ambient [K].
    rise: f64,
}

/// One turbine's torque faults: m_M from m_M,ref, and the generator temperature state.
#[derive(Clone, Debug, PartialEq)]
pub struct TorqueFaultModel {
    /// Any torque entry at all; without one, m_M = γ m_M,ref exactly (the fast path).
    active: bool,
    scale: Vec<Piece>,
    offset: Vec<Piece>,
    thermal: Option<Thermal>,
    rated_torque: f64,
}

impl TorqueFaultModel {
    /// The model of `entries` for a generator of rated torque `rated_torque` [N m] (a magnitude;
    /// it scales the thermal load (m_M/m_M,nom)²); entries without `at` start at `start_s`.
    pub fn new(entries: &[TorqueEntry], rated_torque: f64, start_s: f64) -> Self {
        let of = |pick: fn(&TorqueEntry) -> Option<&Step>| -> Vec<&Step> {
            entries.iter().filter_map(pick).collect()
        };
        let scale = of(|e| match e {
            TorqueEntry::Scale(s) => Some(s),
            _ => None,
        });
        let offset = of(|e| match e {
            TorqueEntry::Offset(s) => Some(s),
            _ => None,
        });
        let thermal = entries.iter().find_map(|e| match e {
            TorqueEntry::Thermal(t) => Some(Thermal {
                coefficient_per_k: t.coefficient_per_k,
                reference_c: t.reference_c,
                ambient: t.ambient.clone(),
                rise_at_rated_k: t.rise_at_rated_k,
                time_constant_s: t.time_constant_s,
                rise: 0.0,
            }),
            _ => None,
        });
        TorqueFaultModel {
            active: !entries.is_empty(),
            scale: pieces(&scale, 1.0, start_s),
            offset: pieces(&offset, 0.0, start_s),
            thermal,
            rated_torque,
        }
    }

    /// No torque faults: m_M = γ m_M,ref.
    pub fn ideal() -> Self {
        Self::new(&[], 1.0, 0.0)
    }

    /// Whether there are torque faults at all.
    pub fn is_active(&self) -> bool {
        self.active
    }

    /// The total scale factor and the offset [N m] at `t` [Unix s], with the current generator
    /// temperature: (scale_steps(t) · (1 + c (T_gen − T_ref)), offset(t)).
    #[inline]
    pub fn factor(&self, t: f64) -> (f64, f64) {
        if !self.active {
            return (1.0, 0.0);
        }
        let mut scale = eval(&self.scale, 1.0, t);
        if let Some(th) = &self.thermal {
            let t_gen = th.ambient.at(t) + th.rise;
            scale *= 1.0 + th.coefficient_per_k * (t_gen - th.reference_c);
        }
        (scale, eval(&self.offset, 0.0, t))
    }

    /// The scale of the steps and ramps alone at `t` (no thermal drift): a function of time
    /// only.
    pub fn step_scale(&self, t: f64) -> f64 {
        if self.active {
            eval(&self.scale, 1.0, t)
        } else {
            1.0
        }
    }

    /// The machine torque [N m] for the control period starting at `t` [Unix s] (the faults
    /// are evaluated at the period's start, as the torque reference is held over the period):
    /// γ · scale · m_M,ref + offset, the offset only while the converter is active
    /// (m_M,ref ≠ 0).
    #[inline]
    pub fn machine_torque(&self, gamma: f64, torque_ref: f64, t: f64) -> f64 {
        if !self.active {
            return gamma * torque_ref;
        }
        let (scale, offset) = self.factor(t);
        let m = gamma * scale * torque_ref;
        if torque_ref != 0.0 { m + offset } else { m }
    }

    /// Advances the generator temperature over a period of `dt` \[s\] in which the machine
    /// torque was `machine_torque` [N m]: the first-order model, discretised exactly for a
    /// constant input, so one long step and many short ones of the same input agree.
    #[inline]
    pub fn advance(&mut self, machine_torque: f64, dt: f64) {
        if let Some(th) = &mut self.thermal {
            let load = machine_torque / self.rated_torque;
            let target = th.rise_at_rated_k * load * load;
            th.rise += (target - th.rise) * -(-dt / th.time_constant_s).exp_m1();
        }
    }

    /// The generator temperature rise over ambient \[K\] (0 without a thermal entry).
    pub fn rise(&self) -> f64 {
        self.thermal.as_ref().map_or(0.0, |th| th.rise)
    }

    /// The generator temperature at `t` [°C], if there is a thermal entry.
    pub fn generator_temperature(&self, t: f64) -> Option<f64> {
        self.thermal.as_ref().map(|th| th.ambient.at(t) + th.rise)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::faults::ThermalDrift;

    fn step(at: Option<f64>, value: f64, ramp_s: f64) -> Step {
        Step { at, value, ramp_s }
    }

    #[test]
    fn ideal_is_gamma_times_ref() {
        let m = TorqueFaultModel::ideal();
        assert!(!m.is_active());
        assert_eq!(m.machine_torque(0.9, -1000.0, 5.0), -900.0);
        assert_eq!(m.factor(1e9), (1.0, 0.0));
    }

    #[test]
    fn steps_and_ramps() {
        let e = [
            TorqueEntry::Scale(step(Some(100.0), 0.9, 0.0)),
            TorqueEntry::Scale(step(Some(200.0), 0.5, 100.0)),
            TorqueEntry::Offset(step(None, -20.0, 0.0)),
            TorqueEntry::Offset(step(Some(300.0), 20.0, 40.0)),
        ];
        let m = TorqueFaultModel::new(&e, 1e3, 0.0);
        assert_eq!(m.factor(99.9).0, 1.0);
        assert_eq!(m.factor(100.0).0, 0.9);
        assert_eq!(m.factor(200.0).0, 0.9);
        assert!((m.factor(250.0).0 - 0.7).abs() < 1e-12);
        assert_eq!(m.factor(300.0).0, 0.5);
        assert_eq!(m.factor(0.0).1, -20.0);
        assert!((m.factor(310.0).1 - -10.0).abs() < 1e-12);
        assert_eq!(m.factor(400.0).1, 20.0);
        // Offset only while the converter is active.
        assert_eq!(m.machine_torque(1.0, 0.0, 400.0), 0.0);
        assert!((m.machine_torque(2.0, -100.0, 400.0) - (2.0 * 0.5 * -100.0 + 20.0)).abs() < 1e-12);
    }

    #[test]
    fn overlapping_ramps_are_continuous() {
        let e = [
            TorqueEntry::Scale(step(Some(0.0), 0.0 + 0.5, 100.0)),
            TorqueEntry::Scale(step(Some(50.0), 1.5, 100.0)),
        ];
        let m = TorqueFaultModel::new(&e, 1.0, 0.0);
        let before = m.factor(50.0 - 1e-9).0;
        assert!((before - 0.75).abs() < 1e-9);
        assert!((m.factor(50.0).0 - 0.75).abs() < 1e-12);
        assert_eq!(m.factor(150.0).0, 1.5);
    }

    fn thermal(rise: f64, tau: f64) -> TorqueEntry {
        TorqueEntry::Thermal(ThermalDrift {
            coefficient_per_k: -0.001,
            reference_c: 20.0,
            ambient: Ambient::Constant(20.0),
            rise_at_rated_k: rise,
            time_constant_s: tau,
        })
    }

    #[test]
    fn thermal_exact_discretisation() {
        let e = [thermal(60.0, 3600.0)];
        let mut a = TorqueFaultModel::new(&e, 1e4, 0.0);
        let mut b = a.clone();
        a.advance(-8e3, 600.0);
        for _ in 0..600 {
            b.advance(-8e3, 1.0);
        }
        assert!(
            (a.rise() - b.rise()).abs() < 1e-9,
            "{} {}",
            a.rise(),
            b.rise()
        );
        let expected = 60.0 * 0.64 * (1.0 - (-600.0f64 / 3600.0).exp());
        assert!((a.rise() - expected).abs() < 1e-12);
        // Steady value rise_at_rated · (m/m_nom)².
        for _ in 0..200 {
            a.advance(-8e3, 3600.0);
        }
        assert!((a.rise() - 60.0 * 0.64).abs() < 1e-9);
        let (s, _) = a.factor(0.0);
        assert!((s - (1.0 - 0.001 * 38.4)).abs() < 1e-9);
        assert_eq!(a.generator_temperature(0.0), Some(20.0 + a.rise()));
    }

    #[test]
    fn thermal_times_steps() {
        let e = [
            TorqueEntry::Scale(step(None, 0.9, 0.0)),
            TorqueEntry::Thermal(ThermalDrift {
                coefficient_per_k: 0.002,
                reference_c: 20.0,
                ambient: Ambient::Constant(10.0),
                rise_at_rated_k: 0.0,
                time_constant_s: 1.0,
            }),
        ];
        let m = TorqueFaultModel::new(&e, 1.0, 0.0);
        assert!((m.factor(0.0).0 - 0.9 * 0.98).abs() < 1e-12);
    }
}
