//! ROS 2 parameter YAML files (`--params-file`), as `rcl_yaml_param_parser` reads them.
//!
//! ```yaml
//! /**:                      # all nodes
//!   ros__parameters:
//!     rotor_radius: 40.0
//! /turbine/generator_plant:  # one node, fully qualified
//!   ros__parameters:
//!     gamma: 0.9
//! turbine:                   # or the namespace as an outer key
//!   regime_controller:
//!     ros__parameters:
//!       control_period: 1.0
//! ```
//!
//! Node keys may use the wildcards `*` (one name segment) and `**` (any number of segments).
//! Nested maps under `ros__parameters` flatten to dotted names (`replay.file`).

use std::path::Path;

use thiserror::Error;
use yaml_rust2::{Yaml, YamlLoader};

use crate::params::ParamValue;

/// Errors reading a parameters file or a parameter value.
#[derive(Debug, Error, PartialEq)]
pub enum ParamFileError {
    /// The file could not be read.
    #[error("{path}: cannot read parameters file: {message}")]
    Io {
        /// The file.
        path: String,
        /// The system's message.
        message: String,
    },
    /// The file is not valid YAML.
    #[error("{path}:{line}:{column}: invalid YAML: {message}")]
    Syntax {
        /// The file.
        path: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// The parser's message.
        message: String,
    },
    /// The YAML is valid but not a ROS 2 parameters file.
    #[error("{path}: {message}")]
    Structure {
        /// The file.
        path: String,
        /// What is wrong, naming the key.
        message: String,
    },
    /// A `name:=value` text is not a parameter value.
    #[error("invalid value for parameter `{name}`: {message}")]
    Value {
        /// Parameter name.
        name: String,
        /// What is wrong.
        message: String,
    },
}

/// One `ros__parameters` block and the node pattern it applies to.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamSection {
    /// The node pattern, fully qualified (`/**`, `/turbine/generator_plant`, `/*/plant`).
    pub node_pattern: String,
    /// The parameters, flattened, in file order.
    pub params: Vec<(String, ParamValue)>,
}

/// A parsed parameters file.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamsFile {
    /// Where it came from.
    pub path: String,
    /// Its sections, in file order.
    pub sections: Vec<ParamSection>,
}

impl ParamsFile {
    /// Reads and parses a parameters file.
    pub fn read(path: &Path) -> Result<Self, ParamFileError> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ParamFileError::Io {
            path: shown.clone(),
            message: e.to_string(),
        })?;
        Self::parse(&text, &shown)
    }

    /// Parses parameters-file text; `path` is used in messages.
    pub fn parse(text: &str, path: &str) -> Result<Self, ParamFileError> {
        let docs = YamlLoader::load_from_str(text).map_err(|e| ParamFileError::Syntax {
            path: path.to_string(),
            line: e.marker().line(),
            column: e.marker().col() + 1,
            message: e.info().to_string(),
        })?;
        let mut sections = Vec::new();
        for doc in &docs {
            match doc {
                Yaml::Hash(_) => collect_sections(doc, &mut Vec::new(), path, &mut sections)?,
                Yaml::Null => {}
                _ => {
                    return Err(ParamFileError::Structure {
                        path: path.to_string(),
                        message: "the top level must be a map of node names".into(),
                    });
                }
            }
        }
        Ok(ParamsFile {
            path: path.to_string(),
            sections,
        })
    }

    /// The parameters that apply to the node `fq_node_name` (e.g. `/turbine/generator_plant`), in
    /// file order: a later value of the same name overrides an earlier one.
    pub fn params_for(&self, fq_node_name: &str) -> Vec<(String, ParamValue)> {
        self.sections
            .iter()
            .filter(|s| node_pattern_matches(&s.node_pattern, fq_node_name))
            .flat_map(|s| s.params.iter().cloned())
            .collect()
    }
}

/// Error applying a file's parameters to a parameter set.
#[derive(Debug, Error, PartialEq)]
// The parameter error is part of the message, not a `source`: chained error printers (anyhow's
// `{:#}`) would print it twice.
#[error("{path}: {error}")]
pub struct ApplyError {
    /// The file.
    pub path: String,
    /// The parameter error.
    pub error: crate::params::ParamError,
}

impl ParamsFile {
    /// Sets every parameter the file gives for `fq_node_name` on `target`. Names in `foreign`
    /// (parameters of other nodes, or ROS's own such as `use_sim_time`) are skipped; any other
    /// unknown name is an error naming the file and the parameter.
    pub fn apply(
        &self,
        target: &mut dyn crate::params::Parameters,
        fq_node_name: &str,
        foreign: &[&str],
    ) -> Result<(), ApplyError> {
        for (name, value) in self.params_for(fq_node_name) {
            let known = target.set(&name, &value).map_err(|error| ApplyError {
                path: self.path.clone(),
                error,
            })?;
            if !known && !foreign.contains(&name.as_str()) {
                return Err(ApplyError {
                    path: self.path.clone(),
                    error: crate::params::ParamError::Unknown {
                        name,
                        known: target.names().join(", "),
                    },
                });
            }
        }
        Ok(())
    }

    /// As [`ParamsFile::apply`] for several parameter sets: each value goes to the first set
    /// that knows its name; a name none knows (and not in `foreign`) is an error.
    pub fn apply_all(
        &self,
        targets: &mut [&mut dyn crate::params::Parameters],
        fq_node_name: &str,
        foreign: &[&str],
    ) -> Result<(), ApplyError> {
        for (name, value) in self.params_for(fq_node_name) {
            let mut known = false;
            for target in targets.iter_mut() {
                if target.set(&name, &value).map_err(|error| ApplyError {
                    path: self.path.clone(),
                    error,
                })? {
                    known = true;
                    break;
                }
            }
            if !known && !foreign.contains(&name.as_str()) {
                return Err(ApplyError {
                    path: self.path.clone(),
                    error: crate::params::ParamError::Unknown {
                        name,
                        known: targets
                            .iter()
                            .flat_map(|t| t.names())
                            .collect::<Vec<_>>()
                            .join(", "),
                    },
                });
            }
        }
        Ok(())
    }
}

fn key_text(key: &Yaml) -> Option<String> {
    match key {
        Yaml::String(s) => Some(s.clone()),
        Yaml::Integer(i) => Some(i.to_string()),
        Yaml::Real(r) => Some(r.clone()),
        Yaml::Boolean(b) => Some(b.to_string()),
        _ => None,
    }
}

fn collect_sections(
    node: &Yaml,
    prefix: &mut Vec<String>,
    path: &str,
    out: &mut Vec<ParamSection>,
) -> Result<(), ParamFileError> {
    let structure = |message: String| ParamFileError::Structure {
        path: path.to_string(),
        message,
    };
    let Yaml::Hash(map) = node else {
        return Err(structure(format!(
            "`{}` must be a map of node names or `ros__parameters`",
            display_prefix(prefix)
        )));
    };
    for (key, value) in map {
        let key = key_text(key).ok_or_else(|| {
            structure(format!(
                "a key under `{}` is not a name",
                display_prefix(prefix)
            ))
        })?;
        if key == "ros__parameters" {
            if prefix.is_empty() {
                return Err(structure(
                    "`ros__parameters` must be under a node name (use `/**:` for all nodes)".into(),
                ));
            }
            let mut params = Vec::new();
            flatten_params(value, &mut String::new(), path, &mut params)?;
            out.push(ParamSection {
                node_pattern: display_prefix(prefix),
                params,
            });
        } else {
            let segments: Vec<String> = key
                .split('/')
                .filter(|s| !s.is_empty())
                .map(str::to_string)
                .collect();
            if segments.is_empty() {
                return Err(structure(format!("empty node name key `{key}`")));
            }
            let n = segments.len();
            prefix.extend(segments);
            collect_sections(value, prefix, path, out)?;
            prefix.truncate(prefix.len() - n);
        }
    }
    Ok(())
}

fn display_prefix(prefix: &[String]) -> String {
    format!("/{}", prefix.join("/"))
}

fn flatten_params(
    value: &Yaml,
    name: &mut String,
    path: &str,
    out: &mut Vec<(String, ParamValue)>,
) -> Result<(), ParamFileError> {
    match value {
        Yaml::Hash(map) => {
            for (k, v) in map {
                let k = key_text(k).ok_or_else(|| ParamFileError::Structure {
                    path: path.to_string(),
                    message: format!("a parameter name under `{name}` is not a name"),
                })?;
                let len = name.len();
                if !name.is_empty() {
                    name.push('.');
                }
                name.push_str(&k);
                flatten_params(v, name, path, out)?;
                name.truncate(len);
            }
            Ok(())
        }
        Yaml::Null if name.is_empty() => Ok(()),
        _ => {
            let v = yaml_to_value(value).map_err(|message| ParamFileError::Structure {
                path: path.to_string(),
                message: format!("parameter `{name}`: {message}"),
            })?;
            out.push((name.clone(), v));
            Ok(())
        }
    }
}

/// A parameter set as a documented ROS 2 parameters file (`/**: ros__parameters:`), what
/// `turbine params` prints and what a recorded bag keeps of the model it ran.
pub fn to_params_file(params: &dyn crate::params::Parameters) -> String {
    let mut s = String::from(
        "# turbine-gamma model parameters (defaults reproduce the paper).\n/**:\n  ros__parameters:\n",
    );
    for d in params.descriptors() {
        for line in d.description.lines() {
            s.push_str(&format!("    # {}\n", line.trim()));
        }
        let value = match &d.value {
            crate::params::ParamValue::String(v) => format!("\"{v}\""),
            crate::params::ParamValue::Double(v) => format!("{v:?}"),
            other => other.to_string(),
        };
        s.push_str(&format!("    {}: {}\n", d.name, value));
    }
    s
}

/// Converts a YAML scalar or homogeneous list into a parameter value (the message says what is
/// wrong, without the parameter's name).
pub fn yaml_to_value(value: &Yaml) -> Result<ParamValue, String> {
    Ok(match value {
        Yaml::Boolean(b) => ParamValue::Bool(*b),
        Yaml::Integer(i) => ParamValue::Integer(*i),
        Yaml::Real(r) => {
            ParamValue::Double(parse_yaml_real(r).ok_or_else(|| format!("`{r}` is not a number"))?)
        }
        Yaml::String(s) => ParamValue::String(s.clone()),
        Yaml::Array(items) => array_value(items)?,
        Yaml::Null => return Err("has no value".into()),
        Yaml::Hash(_) => return Err("is a map".into()),
        _ => return Err("has an unsupported YAML value".into()),
    })
}

fn parse_yaml_real(r: &str) -> Option<f64> {
    match r {
        ".inf" | ".Inf" | ".INF" | "+.inf" => Some(f64::INFINITY),
        "-.inf" | "-.Inf" | "-.INF" => Some(f64::NEG_INFINITY),
        ".nan" | ".NaN" | ".NAN" => Some(f64::NAN),
        _ => r.parse().ok(),
    }
}

fn array_value(items: &[Yaml]) -> Result<ParamValue, String> {
    let values: Vec<ParamValue> = items.iter().map(yaml_to_value).collect::<Result<_, _>>()?;
    let all = |f: fn(&ParamValue) -> bool| values.iter().all(f);
    if values.is_empty() || all(|v| matches!(v, ParamValue::Double(_) | ParamValue::Integer(_))) {
        if all(|v| matches!(v, ParamValue::Integer(_))) && !values.is_empty() {
            return Ok(ParamValue::IntegerArray(
                values
                    .iter()
                    .map(|v| match v {
                        ParamValue::Integer(i) => *i,
                        _ => unreachable!("checked above"),
                    })
                    .collect(),
            ));
        }
        return Ok(ParamValue::DoubleArray(
            values
                .iter()
                .map(|v| match v {
                    ParamValue::Integer(i) => *i as f64,
                    ParamValue::Double(d) => *d,
                    _ => unreachable!("checked above"),
                })
                .collect(),
        ));
    }
    if all(|v| matches!(v, ParamValue::Bool(_))) {
        return Ok(ParamValue::BoolArray(
            values
                .iter()
                .filter_map(|v| match v {
                    ParamValue::Bool(b) => Some(*b),
                    _ => None,
                })
                .collect(),
        ));
    }
    if all(|v| matches!(v, ParamValue::String(_))) {
        return Ok(ParamValue::StringArray(
            values
                .into_iter()
                .filter_map(|v| match v {
                    ParamValue::String(s) => Some(s),
                    _ => None,
                })
                .collect(),
        ));
    }
    Err("arrays must be homogeneous (all bool, all numbers or all strings)".into())
}

/// Parses the value text of `-p name:=value` as YAML, as rcl does (`true`, `3`, `3.0`, `[1, 2]`,
/// `'text'`).
pub fn parse_value_text(name: &str, text: &str) -> Result<ParamValue, ParamFileError> {
    let err = |message: String| ParamFileError::Value {
        name: name.to_string(),
        message,
    };
    let docs = YamlLoader::load_from_str(text).map_err(|e| err(e.to_string()))?;
    match docs.as_slice() {
        [] => Ok(ParamValue::String(String::new())),
        [doc] => yaml_to_value(doc).map_err(|m| err(format!("`{text}` {m}"))),
        _ => Err(err(format!("`{text}` holds several YAML documents"))),
    }
}

/// Whether a node pattern (`/**`, `/*/plant`, `/turbine/generator_plant`) matches a fully
/// qualified node name.
pub fn node_pattern_matches(pattern: &str, fq_node_name: &str) -> bool {
    let pat: Vec<&str> = pattern.split('/').filter(|s| !s.is_empty()).collect();
    let name: Vec<&str> = fq_node_name.split('/').filter(|s| !s.is_empty()).collect();
    fn go(p: &[&str], n: &[&str]) -> bool {
        match (p.first(), n.first()) {
            (None, None) => true,
            (Some(&"**"), _) => go(&p[1..], n) || (!n.is_empty() && go(p, &n[1..])),
            (Some(&"*"), Some(_)) => go(&p[1..], &n[1..]),
            (Some(a), Some(b)) => a == b && go(&p[1..], &n[1..]),
            _ => false,
        }
    }
    go(&pat, &name)
}

#[cfg(test)]
mod tests {
    use super::*;

    const FILE: &str = r#"
/**:
  ros__parameters:
    use_sim_time: true
    rotor_radius: 40
/turbine/generator_plant:
  ros__parameters:
    gamma: 0.9
    gains: [1.0, 0.5]
    replay:
      file: wind.csv
turbine:
  regime_controller:
    ros__parameters:
      control_period: 2.0
      names: [a, b]
/*/generator_plant:
  ros__parameters:
    inertia: 1.0e6
"#;

    #[test]
    fn sections_and_matching() {
        let f = ParamsFile::parse(FILE, "p.yaml").unwrap();
        assert_eq!(f.sections.len(), 4);
        let plant = f.params_for("/turbine/generator_plant");
        assert_eq!(
            plant,
            vec![
                ("use_sim_time".into(), ParamValue::Bool(true)),
                ("rotor_radius".into(), ParamValue::Integer(40)),
                ("gamma".into(), ParamValue::Double(0.9)),
                ("gains".into(), ParamValue::DoubleArray(vec![1.0, 0.5])),
                ("replay.file".into(), ParamValue::String("wind.csv".into())),
                ("inertia".into(), ParamValue::Double(1.0e6)),
            ]
        );
        let ctl = f.params_for("/turbine/regime_controller");
        assert_eq!(ctl.len(), 4);
        assert_eq!(
            ctl[3],
            (
                "names".into(),
                ParamValue::StringArray(vec!["a".into(), "b".into()])
            )
        );
        assert_eq!(f.params_for("/other").len(), 2);
    }

    #[test]
    fn patterns() {
        assert!(node_pattern_matches("/**", "/a"));
        assert!(node_pattern_matches("/**", "/a/b/c"));
        assert!(node_pattern_matches("/a/**", "/a/b/c"));
        assert!(node_pattern_matches("/**/c", "/a/b/c"));
        assert!(!node_pattern_matches("/**/d", "/a/b/c"));
        assert!(node_pattern_matches("/*", "/x"));
        assert!(!node_pattern_matches("/*", "/a/x"));
        assert!(node_pattern_matches("/a/b", "/a/b"));
        assert!(!node_pattern_matches("/a/b", "/a/bb"));
    }

    #[test]
    fn bad_files() {
        let e = ParamsFile::parse("/**:\n  ros__parameters: [1", "bad.yaml").unwrap_err();
        assert!(
            matches!(e, ParamFileError::Syntax { ref path, .. } if path == "bad.yaml"),
            "{e}"
        );
        let e = ParamsFile::parse("- a\n- b\n", "list.yaml").unwrap_err();
        assert!(e.to_string().contains("top level must be a map"), "{e}");
        let e = ParamsFile::parse("ros__parameters:\n  a: 1\n", "x.yaml").unwrap_err();
        assert!(e.to_string().contains("must be under a node name"), "{e}");
        let e = ParamsFile::parse("/**:\n  ros__parameters:\n    a: [1, true]\n", "m.yaml")
            .unwrap_err();
        assert!(
            e.to_string()
                .contains("m.yaml: parameter `a`: arrays must be homogeneous"),
            "{e}"
        );
        let e = ParamsFile::parse("/**:\n  ros__parameters:\n    a:\n", "n.yaml");
        assert!(e.is_err());
        let e = ParamsFile::read(Path::new("/nonexistent/p.yaml")).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("/nonexistent/p.yaml: cannot read")
        );
    }

    #[test]
    fn value_text() {
        assert_eq!(
            parse_value_text("g", "0.9").unwrap(),
            ParamValue::Double(0.9)
        );
        assert_eq!(parse_value_text("g", "3").unwrap(), ParamValue::Integer(3));
        assert_eq!(
            parse_value_text("g", "true").unwrap(),
            ParamValue::Bool(true)
        );
        assert_eq!(
            parse_value_text("g", "'1.0'").unwrap(),
            ParamValue::String("1.0".into())
        );
        assert_eq!(
            parse_value_text("g", "[1, 2.5]").unwrap(),
            ParamValue::DoubleArray(vec![1.0, 2.5])
        );
        assert_eq!(
            parse_value_text("g", "steady-state").unwrap(),
            ParamValue::String("steady-state".into())
        );
        assert!(parse_value_text("g", "[1, a]").is_err());
        assert!(parse_value_text("g", "{a: 1}").is_err());
    }
}
