//! Checking a scenario: value ranges, and against the data span, the turbine and the study's γ
//! in [`FaultScenario::validate`].

use std::path::Path;

use super::show_time;
use crate::faults::{Ambient, FaultScenario, ScenarioError, TorqueEntry};
use crate::model::turbine::Turbine;
use crate::wind::Series;

impl FaultScenario {
    /// Parses scenario text; `name` names it in messages. A relative `ambient` path is looked up
    /// in the current directory.
    pub fn parse(text: &str, name: &str) -> Result<Self, ScenarioError> {
        Self::parse_in(text, name, None)
    }

    /// Parses scenario text whose relative `ambient` paths are looked up in `base_dir` first,
    /// then in the current directory. The values are checked as far as they can be without
    /// the data and the turbine (see [`FaultScenario::validate`] for the rest).
    pub fn parse_in(
        text: &str,
        name: &str,
        base_dir: Option<&Path>,
    ) -> Result<Self, ScenarioError> {
        let s = super::parse::read(text, name, base_dir)?;
        s.check_values()?;
        Ok(s)
    }

    /// Reads and parses a scenario file (and the ambient file it names, looked up next to it
    /// first).
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Io {
            path: shown.clone(),
            message: e.to_string(),
        })?;
        Self::parse_in(&text, &shown, path.parent())
    }

    /// The 1-based line of a key path (`torque[1].scale`), or of the nearest enclosing key
    /// given; 0 if none.
    pub fn line_of(&self, key: &str) -> usize {
        let mut k = key;
        loop {
            if let Some(&l) = self.lines.get(k) {
                return l;
            }
            match k.rfind(['.', '[']) {
                Some(i) => k = &k[..i],
                None => return 0,
            }
        }
    }

    fn err(&self, key: &str, message: impl Into<String>) -> ScenarioError {
        ScenarioError::Key {
            path: self.name.clone(),
            line: self.line_of(key),
            key: key.to_string(),
            message: message.into(),
        }
    }

    /// Range checks that need neither the data nor the turbine.
    fn check_values(&self) -> Result<(), ScenarioError> {
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(self.err(key, format!("must be finite and > 0, got {v}")))
            }
        };
        let non_negative = |key: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(self.err(key, format!("must be finite and >= 0, got {v}")))
            }
        };
        let finite = |key: &str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(self.err(key, format!("must be finite, got {v}")))
            }
        };
        for (i, e) in self.torque.iter().enumerate() {
            let k = |name: &str| format!("torque[{i}].{name}");
            match e {
                TorqueEntry::Scale(s) | TorqueEntry::Offset(s) => {
                    if matches!(e, TorqueEntry::Scale(_)) {
                        positive(&k("scale"), s.value)?;
                    } else {
                        finite(&k("offset_nm"), s.value)?;
                    }
                    non_negative(&k("ramp_s"), s.ramp_s)?;
                    if let Some(at) = s.at {
                        finite(&k("at"), at)?;
                    }
                }
                TorqueEntry::Thermal(t) => {
                    finite(&k("temperature_coefficient_per_k"), t.coefficient_per_k)?;
                    finite(&k("reference_c"), t.reference_c)?;
                    if let Ambient::Constant(c) = t.ambient {
                        finite(&k("ambient_c"), c)?;
                    }
                    non_negative(&k("rise_at_rated_k"), t.rise_at_rated_k)?;
                    positive(&k("time_constant_s"), t.time_constant_s)?;
                }
            }
        }
        for (name, e) in [
            ("generator_speed", &self.sensors.generator_speed),
            ("wind_speed", &self.sensors.wind_speed),
        ] {
            let k = |key: &str| format!("sensors.{name}.{key}");
            positive(&k("gain"), e.gain)?;
            finite(&k("bias"), e.bias)?;
            non_negative(&k("noise_std"), e.noise_std)?;
            for (j, d) in e.dropouts.iter().enumerate() {
                positive(&k(&format!("dropouts[{j}].duration_s")), d.duration_s)?;
            }
        }
        let p = &self.sensors.electrical_power;
        positive("sensors.electrical_power.gain", p.gain)?;
        non_negative("sensors.electrical_power.noise_std_pct", p.noise_std_pct)?;
        finite("sensors.electrical_power.bias_w", p.bias_w)?;
        let q = self.commands.loss_probability;
        if !(0.0..1.0).contains(&q) {
            return Err(self.err(
                "commands.loss_probability",
                format!("must be >= 0 and < 1, got {q}"),
            ));
        }
        Ok(())
    }

    /// Checks the scenario against the data span [`start_s`, `end_s`] (Unix s; see
    /// [`data_span`]), the turbine and the study's γ values (γ = 1, the study's reference, is
    /// always checked too): the value ranges, every time within the data, the ambient file
    /// covering the data, and every scaling the scenario can reach leaving γ · scale a stable
    /// regime-II equilibrium. The reachable scalings are the scale values (and 1 before the
    /// first step), each times the extremes of the thermal factor 1 + c (T − T_ref) over the
    /// ambient range in the data and the rise in [0, rise_at_rated_k] (a rise beyond it, from
    /// a machine torque above rated, is not foreseen). Offsets are not checked: they are no γ.
    pub fn validate(
        &self,
        start_s: f64,
        end_s: f64,
        turbine: &Turbine,
        gammas: &[f64],
    ) -> Result<(), ScenarioError> {
        self.check_values()?;
        let in_span = |key: String, t: f64| {
            if t >= start_s && t <= end_s {
                Ok(())
            } else {
                Err(self.err(
                    &key,
                    format!(
                        "{} is outside the wind data ({} to {})",
                        show_time(t),
                        show_time(start_s),
                        show_time(end_s)
                    ),
                ))
            }
        };
        for (i, e) in self.torque.iter().enumerate() {
            match e {
                TorqueEntry::Scale(s) | TorqueEntry::Offset(s) => {
                    if let Some(at) = s.at {
                        in_span(format!("torque[{i}].at"), at)?;
                    }
                }
                TorqueEntry::Thermal(t) => {
                    if let Ambient::Series(a) = &t.ambient
                        && (a.start_s() > start_s || a.end_s() < end_s)
                    {
                        return Err(self.err(
                            &format!("torque[{i}].ambient"),
                            format!(
                                "{} covers {} to {}, not all of the wind data ({} to {})",
                                a.path,
                                show_time(a.start_s()),
                                show_time(a.end_s()),
                                show_time(start_s),
                                show_time(end_s)
                            ),
                        ));
                    }
                }
            }
        }
        for (name, e) in [
            ("generator_speed", &self.sensors.generator_speed),
            ("wind_speed", &self.sensors.wind_speed),
        ] {
            if let Some(t) = e.stuck_from {
                in_span(format!("sensors.{name}.stuck_from"), t)?;
            }
            for (j, d) in e.dropouts.iter().enumerate() {
                in_span(format!("sensors.{name}.dropouts[{j}].at"), d.at)?;
            }
        }
        self.check_equilibria(start_s, end_s, turbine, gammas)
    }

    /// [`FaultScenario::validate`] over the span of a wind series.
    pub fn validate_for(
        &self,
        wind: &Series,
        turbine: &Turbine,
        gammas: &[f64],
    ) -> Result<(), ScenarioError> {
        let (a, b) = data_span(wind);
        self.validate(a, b, turbine, gammas)
    }

    /// What can be checked without the wind data (a node that does not read it, such as the
    /// generator plant): every scaling the scenario can reach over all time leaves each γ a
    /// stable regime-II equilibrium. The times are checked by [`FaultScenario::validate`].
    pub fn validate_model(&self, turbine: &Turbine, gammas: &[f64]) -> Result<(), ScenarioError> {
        self.check_equilibria(f64::MIN, f64::MAX, turbine, gammas)
    }

    fn check_equilibria(
        &self,
        start_s: f64,
        end_s: f64,
        turbine: &Turbine,
        gammas: &[f64],
    ) -> Result<(), ScenarioError> {
        // (scale value, the key it comes from)
        let mut steps: Vec<(f64, Option<String>)> = Vec::new();
        let first_scale = self.torque.iter().find_map(|e| match e {
            TorqueEntry::Scale(s) => Some(s),
            _ => None,
        });
        // 1 is reached unless a step at the very start replaces it.
        if !first_scale.is_some_and(|s| s.at.is_none_or(|a| a <= start_s) && s.ramp_s == 0.0) {
            steps.push((1.0, None));
        }
        let mut thermal: Option<(String, [f64; 2])> = None;
        for (i, e) in self.torque.iter().enumerate() {
            match e {
                TorqueEntry::Scale(s) => steps.push((s.value, Some(format!("torque[{i}].scale")))),
                TorqueEntry::Offset(_) => {}
                TorqueEntry::Thermal(t) => {
                    let (lo, hi) = match &t.ambient {
                        Ambient::Constant(c) => (*c, *c),
                        Ambient::Series(a) => a.range(start_s, end_s),
                    };
                    let f = |temp: f64| 1.0 + t.coefficient_per_k * (temp - t.reference_c);
                    thermal = Some((
                        format!("torque[{i}].temperature_coefficient_per_k"),
                        [f(lo), f(hi + t.rise_at_rated_k)],
                    ));
                }
            }
        }
        let factors: &[f64] = match &thermal {
            Some((_, f)) => f,
            None => &[1.0],
        };
        let mut all = gammas.to_vec();
        all.push(1.0);
        for &gamma in &all {
            // A γ without an equilibrium of its own is the study's error, not the scenario's.
            if turbine.operating_point(gamma).is_err() {
                continue;
            }
            for (s, key) in &steps {
                // Blame the step itself if it fails alone, else the thermal drift.
                let alone = turbine.operating_point(gamma * s).is_ok();
                for &f in factors {
                    if let Err(e) = turbine.operating_point(gamma * s * f) {
                        let key = match (&thermal, key) {
                            (Some((tk, _)), _) if alone => tk.clone(),
                            (_, Some(k)) => k.clone(),
                            (Some((tk, _)), None) => tk.clone(),
                            (None, None) => "torque".into(),
                        };
                        return Err(self.err(
                            &key,
                            format!(
                                "the scale {} with gamma = {gamma} (gamma · scale = {}) leaves no stable regime-II equilibrium: {e}",
                                s * f,
                                gamma * s * f
                            ),
                        ));
                    }
                }
            }
        }
        Ok(())
    }
}

/// The span of a wind series [Unix s]: from the first sample's start to the last one's end.
pub fn data_span(wind: &Series) -> (f64, f64) {
    let first = wind.samples.first().map_or(0, |s| s.time_ms);
    let last = wind.samples.last().map_or(0, |s| s.time_ms);
    (first as f64 / 1000.0, last as f64 / 1000.0 + wind.step_s)
}
