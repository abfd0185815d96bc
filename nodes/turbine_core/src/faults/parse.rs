//! The scenario file's structure: its sections, keys, types and lines.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use yaml_rust2::Yaml;

use crate::faults::yaml::{self, Node, TreeError, Value};
use crate::faults::{
    Ambient, AmbientSeries, CommandFaults, Dropout, FaultScenario, ScenarioError, SensorError,
    SensorFaults, Step, ThermalDrift, TorqueEntry,
};
use crate::wind::{ReadOptions, Series, parse_time};

use super::show_time;

type Entries = [(String, usize, Node)];

const SCALE_KEYS: &[&str] = &["scale", "at", "ramp_s"];
const OFFSET_KEYS: &[&str] = &["offset_nm", "at", "ramp_s"];
const THERMAL_KEYS: &[&str] = &[
    "temperature_coefficient_per_k",
    "reference_c",
    "ambient",
    "ambient_c",
    "rise_at_rated_k",
    "time_constant_s",
];

/// The parse in progress: where messages point and where relative paths start.
struct Ctx<'a> {
    path: &'a str,
    base_dir: Option<&'a Path>,
    lines: BTreeMap<String, usize>,
}

impl Ctx<'_> {
    fn err(&self, line: usize, key: &str, message: impl Into<String>) -> ScenarioError {
        ScenarioError::Key {
            path: self.path.to_string(),
            line,
            key: key.to_string(),
            message: message.into(),
        }
    }

    /// The entries of a map node (a null node is an empty map), all keys known, lines recorded.
    fn map<'n>(
        &mut self,
        node: &'n Node,
        key: &str,
        allowed: &[&str],
    ) -> Result<&'n Entries, ScenarioError> {
        let entries: &Entries = match &node.value {
            Value::Map(e) => e,
            Value::Scalar(Yaml::Null) => &[],
            _ => {
                // The root has no key of its own.
                let shown = if key.is_empty() { "(top level)" } else { key };
                return Err(self.err(
                    node.line,
                    shown,
                    format!("must be a map, got {}", yaml::show(node)),
                ));
            }
        };
        for (k, line, _) in entries {
            let path = join(key, k);
            if !allowed.contains(&k.as_str()) {
                return Err(self.err(
                    *line,
                    &path,
                    format!("unknown key (known here: {})", allowed.join(", ")),
                ));
            }
            self.lines.insert(path, *line);
        }
        Ok(entries)
    }

    fn number(&self, node: &Node, key: &str) -> Result<f64, ScenarioError> {
        match &node.value {
            Value::Scalar(Yaml::Integer(i)) => Ok(*i as f64),
            Value::Scalar(Yaml::Real(r)) => yaml::parse_real(r)
                .ok_or_else(|| self.err(node.line, key, format!("`{r}` is not a number"))),
            _ => Err(self.err(
                node.line,
                key,
                format!("must be a number, got {}", yaml::show(node)),
            )),
        }
    }

    fn integer(&self, node: &Node, key: &str) -> Result<u64, ScenarioError> {
        match &node.value {
            Value::Scalar(Yaml::Integer(i)) if *i >= 0 => Ok(*i as u64),
            _ => Err(self.err(
                node.line,
                key,
                format!("must be an integer >= 0, got {}", yaml::show(node)),
            )),
        }
    }

    /// A time: ISO-8601 text (as in the wind files, or a date alone = its midnight UTC) or Unix
    /// seconds, as Unix seconds.
    fn time(&self, node: &Node, key: &str) -> Result<f64, ScenarioError> {
        let ms = match &node.value {
            Value::Scalar(Yaml::String(s)) => parse_time(s).or_else(|| {
                chrono::NaiveDate::parse_from_str(s.trim(), "%Y-%m-%d")
                    .ok()
                    .and_then(|d| d.and_hms_opt(0, 0, 0))
                    .map(|t| t.and_utc().timestamp_millis())
            }),
            Value::Scalar(Yaml::Integer(i)) => i.checked_mul(1000),
            Value::Scalar(Yaml::Real(r)) => parse_time(r),
            _ => None,
        };
        ms.map(|ms| ms as f64 / 1000.0).ok_or_else(|| {
            self.err(
                node.line,
                key,
                format!(
                    "must be a time (ISO-8601 such as 2014-05-01T00:00:00Z, or Unix seconds), got {}",
                    yaml::show(node)
                ),
            )
        })
    }

    fn text(&self, node: &Node, key: &str) -> Result<String, ScenarioError> {
        match &node.value {
            Value::Scalar(Yaml::String(s)) => Ok(s.clone()),
            _ => Err(self.err(
                node.line,
                key,
                format!("must be a file path, got {}", yaml::show(node)),
            )),
        }
    }

    fn seq<'n>(&self, node: &'n Node, key: &str) -> Result<&'n [Node], ScenarioError> {
        match &node.value {
            Value::Seq(items) => Ok(items),
            Value::Scalar(Yaml::Null) => Ok(&[]),
            _ => Err(self.err(
                node.line,
                key,
                format!("must be a list, got {}", yaml::show(node)),
            )),
        }
    }
}

fn join(prefix: &str, key: &str) -> String {
    if prefix.is_empty() {
        key.to_string()
    } else {
        format!("{prefix}.{key}")
    }
}

/// Parses scenario text into a scenario, its key lines recorded (values not yet range-checked).
pub(super) fn read(
    text: &str,
    name: &str,
    base_dir: Option<&Path>,
) -> Result<FaultScenario, ScenarioError> {
    let root = yaml::parse(text).map_err(|e| match e {
        TreeError::Syntax(e) => ScenarioError::Syntax {
            path: name.to_string(),
            line: e.marker().line(),
            column: e.marker().col() + 1,
            message: e.info().to_string(),
        },
        TreeError::Structure(line, message) => ScenarioError::Syntax {
            path: name.to_string(),
            line,
            column: 1,
            message,
        },
    })?;
    let mut ctx = Ctx {
        path: name,
        base_dir,
        lines: BTreeMap::new(),
    };
    let mut s = FaultScenario {
        name: name.to_string(),
        ..FaultScenario::default()
    };
    if let Some(root) = &root {
        let top = ctx.map(root, "", &["seed", "torque", "sensors", "commands"])?;
        for (k, _, v) in top {
            match k.as_str() {
                "seed" => s.seed = ctx.integer(v, "seed")?,
                "torque" => s.torque = parse_torque(&mut ctx, v)?,
                "sensors" => s.sensors = parse_sensors(&mut ctx, v)?,
                _ => s.commands = parse_commands(&mut ctx, v)?,
            }
        }
    }
    s.lines = ctx.lines;
    Ok(s)
}

fn parse_torque(ctx: &mut Ctx, node: &Node) -> Result<Vec<TorqueEntry>, ScenarioError> {
    let items = ctx.seq(node, "torque")?;
    let mut out = Vec::new();
    let mut union: Vec<&str> = Vec::new();
    for k in [SCALE_KEYS, OFFSET_KEYS, THERMAL_KEYS].concat() {
        if !union.contains(&k) {
            union.push(k);
        }
    }
    // The last `at` of each kind, for the time order: (time or None = data start, its key).
    let mut last_at: [Option<(Option<f64>, String)>; 2] = [None, None];
    let mut thermal_at: Option<String> = None;
    for (i, item) in items.iter().enumerate() {
        let prefix = format!("torque[{i}]");
        ctx.lines.insert(prefix.clone(), item.line);
        let entries = ctx.map(item, &prefix, &union)?;
        let kinds: Vec<&(String, usize, Node)> = entries
            .iter()
            .filter(|(k, _, _)| {
                matches!(
                    k.as_str(),
                    "scale" | "offset_nm" | "temperature_coefficient_per_k"
                )
            })
            .collect();
        let (kind, allowed) = match kinds.as_slice() {
            [] => {
                return Err(ctx.err(
                    item.line,
                    &prefix,
                    "an entry needs one of `scale`, `offset_nm` or `temperature_coefficient_per_k`",
                ));
            }
            [one] => match one.0.as_str() {
                "scale" => ("scale", SCALE_KEYS),
                "offset_nm" => ("offset", OFFSET_KEYS),
                _ => ("thermal", THERMAL_KEYS),
            },
            [first, second, ..] => {
                return Err(ctx.err(
                    second.1,
                    &join(&prefix, &second.0),
                    format!(
                        "cannot be mixed with `{}` in one entry (one kind of fault per entry)",
                        first.0
                    ),
                ));
            }
        };
        if let Some((k, line, _)) = entries
            .iter()
            .find(|(k, _, _)| !allowed.contains(&k.as_str()))
        {
            return Err(ctx.err(
                *line,
                &join(&prefix, k),
                format!(
                    "not a key of a {kind} entry (its keys: {}; one kind of fault per entry)",
                    allowed.join(", ")
                ),
            ));
        }
        let get = |name: &str| entries.iter().find(|(k, _, _)| k == name);
        let key = |name: &str| join(&prefix, name);
        if kind == "thermal" {
            if let Some(first) = &thermal_at {
                let (_, line, _) = kinds[0];
                return Err(ctx.err(
                    *line,
                    &key("temperature_coefficient_per_k"),
                    format!("a second thermal entry (the first is {first}): the generator has one temperature"),
                ));
            }
            thermal_at = Some(prefix.clone());
            out.push(TorqueEntry::Thermal(parse_thermal(
                ctx, item, &prefix, entries,
            )?));
            continue;
        }
        let value_key = if kind == "scale" {
            "scale"
        } else {
            "offset_nm"
        };
        let (_, _, v) = get(value_key).expect("the kind's key is present");
        let value = ctx.number(v, &key(value_key))?;
        let at = match get("at") {
            Some((_, _, n)) => Some(ctx.time(n, &key("at"))?),
            None => None,
        };
        let ramp_s = match get("ramp_s") {
            Some((_, _, n)) => ctx.number(n, &key("ramp_s"))?,
            None => 0.0,
        };
        let slot = &mut last_at[usize::from(kind == "offset")];
        if let Some((prev, prev_key)) = slot.as_ref()
            && let Some(prev) = prev
            && at.is_none_or(|a| a < *prev)
        {
            let line = get("at").map_or(item.line, |(_, l, _)| *l);
            return Err(ctx.err(
                line,
                &key("at"),
                format!(
                    "{} is before {prev_key} = {}: {kind} entries must be in time order",
                    at.map_or("the start of the data".into(), show_time),
                    show_time(*prev)
                ),
            ));
        }
        *slot = Some((at, key("at")));
        let step = Step { at, value, ramp_s };
        out.push(if kind == "scale" {
            TorqueEntry::Scale(step)
        } else {
            TorqueEntry::Offset(step)
        });
    }
    Ok(out)
}

fn parse_thermal(
    ctx: &mut Ctx,
    item: &Node,
    prefix: &str,
    entries: &Entries,
) -> Result<ThermalDrift, ScenarioError> {
    let mut t = ThermalDrift {
        coefficient_per_k: 0.0,
        reference_c: 20.0,
        ambient: Ambient::Constant(f64::NAN),
        rise_at_rated_k: 0.0,
        time_constant_s: 3600.0,
    };
    let mut ambient_given = None;
    for (k, line, v) in entries {
        let key = join(prefix, k);
        match k.as_str() {
            "temperature_coefficient_per_k" => t.coefficient_per_k = ctx.number(v, &key)?,
            "reference_c" => t.reference_c = ctx.number(v, &key)?,
            "rise_at_rated_k" => t.rise_at_rated_k = ctx.number(v, &key)?,
            "time_constant_s" => t.time_constant_s = ctx.number(v, &key)?,
            "ambient" | "ambient_c" => {
                if let Some(other) = ambient_given.replace(k.as_str()) {
                    return Err(ctx.err(
                        *line,
                        &key,
                        format!("give either `ambient` (a file) or `ambient_c` (a constant), not both (`{other}` is given too)"),
                    ));
                }
                t.ambient = if k == "ambient_c" {
                    Ambient::Constant(ctx.number(v, &key)?)
                } else {
                    let file = ctx.text(v, &key)?;
                    Ambient::Series(Arc::new(read_ambient(ctx, &file, *line, &key)?))
                };
            }
            _ => unreachable!("keys were checked"),
        }
    }
    if ambient_given.is_none() {
        return Err(ctx.err(
            item.line,
            prefix,
            "a thermal entry needs `ambient` (a CSV file of ambient temperature) or `ambient_c` (a constant [°C])",
        ));
    }
    Ok(t)
}

fn read_ambient(
    ctx: &Ctx,
    file: &str,
    line: usize,
    key: &str,
) -> Result<AmbientSeries, ScenarioError> {
    let given = PathBuf::from(file);
    let path = match ctx.base_dir {
        Some(dir) if given.is_relative() && dir.join(&given).exists() => dir.join(&given),
        _ => given,
    };
    let series = Series::read(&path, &ReadOptions::temperature())
        .map_err(|e| ctx.err(line, key, format!("ambient temperature: {e}")))?;
    AmbientSeries::from_series(&series).ok_or_else(|| {
        ctx.err(
            line,
            key,
            format!("{}: no valid temperature in the file", path.display()),
        )
    })
}

fn parse_sensors(ctx: &mut Ctx, node: &Node) -> Result<SensorFaults, ScenarioError> {
    let mut out = SensorFaults::default();
    let entries = ctx.map(
        node,
        "sensors",
        &["generator_speed", "wind_speed", "electrical_power"],
    )?;
    for (k, _, v) in entries {
        let prefix = join("sensors", k);
        match k.as_str() {
            "generator_speed" => out.generator_speed = parse_sensor(ctx, v, &prefix)?,
            "wind_speed" => out.wind_speed = parse_sensor(ctx, v, &prefix)?,
            _ => {
                let e = ctx.map(v, &prefix, &["gain", "noise_std_pct", "bias_w"])?;
                let p = &mut out.electrical_power;
                for (k, _, v) in e {
                    let key = join(&prefix, k);
                    let x = ctx.number(v, &key)?;
                    match k.as_str() {
                        "gain" => p.gain = x,
                        "noise_std_pct" => p.noise_std_pct = x,
                        _ => p.bias_w = x,
                    }
                }
            }
        }
    }
    Ok(out)
}

fn parse_sensor(ctx: &mut Ctx, node: &Node, prefix: &str) -> Result<SensorError, ScenarioError> {
    let mut s = SensorError::default();
    let entries = ctx.map(
        node,
        prefix,
        &["gain", "bias", "noise_std", "stuck_from", "dropouts"],
    )?;
    for (k, _, v) in entries {
        let key = join(prefix, k);
        match k.as_str() {
            "gain" => s.gain = ctx.number(v, &key)?,
            "bias" => s.bias = ctx.number(v, &key)?,
            "noise_std" => s.noise_std = ctx.number(v, &key)?,
            "stuck_from" => s.stuck_from = Some(ctx.time(v, &key)?),
            _ => {
                for (j, d) in ctx.seq(v, &key)?.iter().enumerate() {
                    let dk = format!("{key}[{j}]");
                    ctx.lines.insert(dk.clone(), d.line);
                    let e = ctx.map(d, &dk, &["at", "duration_s"])?;
                    let get = |name: &str| {
                        e.iter().find(|(k, _, _)| k == name).ok_or_else(|| {
                            ctx.err(d.line, &dk, format!("a dropout needs `{name}`"))
                        })
                    };
                    let (_, _, at) = get("at")?;
                    let (_, _, dur) = get("duration_s")?;
                    s.dropouts.push(Dropout {
                        at: ctx.time(at, &join(&dk, "at"))?,
                        duration_s: ctx.number(dur, &join(&dk, "duration_s"))?,
                    });
                }
            }
        }
    }
    Ok(s)
}

fn parse_commands(ctx: &mut Ctx, node: &Node) -> Result<CommandFaults, ScenarioError> {
    let mut c = CommandFaults::default();
    let entries = ctx.map(node, "commands", &["delay_steps", "loss_probability"])?;
    for (k, _, v) in entries {
        let key = join("commands", k);
        if k == "delay_steps" {
            let d = ctx.integer(v, &key)?;
            c.delay_steps = usize::try_from(d)
                .ok()
                .filter(|&d| d <= 1_000_000)
                .ok_or_else(|| {
                    ctx.err(v.line, &key, format!("must be at most 1000000, got {d}"))
                })?;
        } else {
            c.loss_probability = ctx.number(v, &key)?;
        }
    }
    Ok(c)
}
