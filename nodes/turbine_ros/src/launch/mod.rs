//! ROS 2 YAML launch files (`*.launch.yaml`), the subset this project uses, read without ROS:
//! `arg`, `let`, `node`, `executable`, `include`, `group` (with `push-ros-namespace`), `param`,
//! `remap`, `env`, `if`/`unless`, and the substitutions `$(var x)`, `$(env X [default])`,
//! `$(dirname)`, `$(find-pkg-share pkg)`.
//!
//! The result is a [`LaunchPlan`]: the processes to start, with the command lines `ros2 launch`
//! would give them (`--ros-args -r __node:= -r __ns:= --params-file … -r from:=to`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use thiserror::Error;
use yaml_rust2::{Yaml, YamlLoader};

use turbine_core::params::ParamValue;

/// Errors reading a launch file.
#[derive(Debug, Error, PartialEq)]
pub enum LaunchError {
    /// The file could not be read.
    #[error("{path}: cannot read launch file: {message}")]
    Io {
        /// The file.
        path: String,
        /// The system's message.
        message: String,
    },
    /// Not valid YAML.
    #[error("{path}:{line}:{column}: invalid YAML: {message}")]
    Syntax {
        /// The file.
        path: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// Parser message.
        message: String,
    },
    /// Valid YAML, but not a launch description this reader understands.
    #[error("{path}: {message}")]
    Structure {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// A launch argument given on the command line is not declared.
    #[error("{path}: unknown launch argument `{name}` (declared: {declared})")]
    UnknownArg {
        /// The file.
        path: String,
        /// The argument.
        name: String,
        /// The declared ones.
        declared: String,
    },
    /// An argument without default was not given.
    #[error("{path}: launch argument `{name}` has no default and was not given (`{name}:=VALUE`)")]
    MissingArg {
        /// The file.
        path: String,
        /// The argument.
        name: String,
    },
}

/// What to run for one entry.
#[derive(Clone, Debug, PartialEq)]
pub enum Executable {
    /// A ROS node: `exec` of package `pkg` (or a path / PATH name without `pkg`).
    Node {
        /// Package.
        pkg: Option<String>,
        /// Executable name or path.
        exec: String,
    },
    /// A plain command line (`executable: {cmd: …}`), split on white space.
    Command(Vec<String>),
}

/// The ROS side of a node entry.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NodeRos {
    /// `name:` → `-r __node:=`.
    pub name: Option<String>,
    /// Namespace (the group's pushed namespaces joined with `namespace:`).
    pub namespace: Option<String>,
    /// `param: [{name, value}]`, flattened.
    pub params: Vec<(String, ParamValue)>,
    /// `param: [{from: file}]`.
    pub param_files: Vec<PathBuf>,
    /// `remap: [{from, to}]`.
    pub remaps: Vec<(String, String)>,
    /// `ros_args:` split on white space.
    pub ros_args: Vec<String>,
}

/// One process to start.
#[derive(Clone, Debug, PartialEq)]
pub struct ProcessSpec {
    /// A label for output prefixes and messages: the node's fully qualified name, or the
    /// executable's `name`.
    pub label: String,
    /// What to run.
    pub executable: Executable,
    /// `args:` split on white space (before `--ros-args`).
    pub args: Vec<String>,
    /// ROS node settings (None for `executable`).
    pub ros: Option<NodeRos>,
    /// `env:` entries.
    pub env: Vec<(String, String)>,
}

/// The processes of a launch file with its arguments resolved.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LaunchPlan {
    /// In file order.
    pub processes: Vec<ProcessSpec>,
    /// The launch arguments' final values.
    pub args: BTreeMap<String, String>,
}

impl ProcessSpec {
    /// The `--ros-args` part `ros2 launch` would add; `params_file` is where the node's
    /// `param: {name, value}` entries were written (see [`ProcessSpec::params_yaml`]).
    pub fn ros_arguments(&self, params_file: Option<&Path>) -> Vec<String> {
        let Some(ros) = &self.ros else {
            return Vec::new();
        };
        let mut a = vec!["--ros-args".to_string()];
        if let Some(n) = &ros.name {
            a.extend(["-r".into(), format!("__node:={n}")]);
        }
        if let Some(ns) = &ros.namespace {
            a.extend(["-r".into(), format!("__ns:={ns}")]);
        }
        for f in &ros.param_files {
            a.extend(["--params-file".into(), f.display().to_string()]);
        }
        if let Some(f) = params_file {
            a.extend(["--params-file".into(), f.display().to_string()]);
        }
        for (from, to) in &ros.remaps {
            a.extend(["-r".into(), format!("{from}:={to}")]);
        }
        a.extend(ros.ros_args.iter().cloned());
        a
    }

    /// The node's `param: {name, value}` entries as a parameters file keyed by the node's fully
    /// qualified name (or `/**` when it has no name), as launch_ros writes it.
    pub fn params_yaml(&self) -> Option<String> {
        let ros = self.ros.as_ref()?;
        if ros.params.is_empty() {
            return None;
        }
        let key = match &ros.name {
            Some(n) => {
                let ns = ros
                    .namespace
                    .as_deref()
                    .unwrap_or("/")
                    .trim_end_matches('/');
                format!("{ns}/{n}")
            }
            None => "/**".to_string(),
        };
        let mut s = format!("{key}:\n  ros__parameters:\n");
        for (name, value) in &ros.params {
            s.push_str(&format!("    {name}: {}\n", yaml_value(value)));
        }
        Some(s)
    }
}

fn yaml_value(v: &ParamValue) -> String {
    fn quote(s: &str) -> String {
        format!("'{}'", s.replace('\'', "''"))
    }
    match v {
        ParamValue::String(s) => quote(s),
        ParamValue::Double(d) => format!("{d:?}"),
        ParamValue::StringArray(v) => {
            format!(
                "[{}]",
                v.iter().map(|s| quote(s)).collect::<Vec<_>>().join(", ")
            )
        }
        other => other.to_string(),
    }
}

/// Where `$(find-pkg-share pkg)` points when there is no ROS install: a function of the package
/// name.
pub type ShareResolver<'a> = &'a dyn Fn(&str) -> Option<PathBuf>;

struct Context<'a> {
    path: String,
    dir: PathBuf,
    vars: BTreeMap<String, String>,
    namespace: Vec<String>,
    share: ShareResolver<'a>,
}

impl Context<'_> {
    fn err(&self, message: impl Into<String>) -> LaunchError {
        LaunchError::Structure {
            path: self.path.clone(),
            message: message.into(),
        }
    }

    /// Applies `$(…)` substitutions.
    fn subst(&self, text: &str) -> Result<String, LaunchError> {
        let mut out = String::new();
        let mut rest = text;
        while let Some(start) = rest.find("$(") {
            out.push_str(&rest[..start]);
            let after = &rest[start + 2..];
            // The matching parenthesis: substitutions nest, `$(eval "'$(var x)' != ''")`.
            let mut depth = 0usize;
            let end = after
                .char_indices()
                .find(|&(_, c)| match c {
                    '(' => {
                        depth += 1;
                        false
                    }
                    ')' if depth == 0 => true,
                    ')' => {
                        depth -= 1;
                        false
                    }
                    _ => false,
                })
                .map(|(i, _)| i)
                .ok_or_else(|| self.err(format!("unclosed substitution in `{text}`")))?;
            let inner = self.subst(&after[..end])?;
            let mut words = inner.split_whitespace();
            let kind = words.next().unwrap_or("");
            let args: Vec<&str> = words.collect();
            let value = match (kind, args.as_slice()) {
                ("eval", _) => {
                    let expr = inner.trim_start()["eval".len()..].trim();
                    eval_comparison(expr).ok_or_else(|| {
                        self.err(format!(
                            "$(eval {expr}): this launcher evaluates only string comparisons \
                             ('a' == 'b', 'a' != 'b') and true/false"
                        ))
                    })?
                }
                ("var", [name]) => self.vars.get(*name).cloned().ok_or_else(|| {
                    self.err(format!("$(var {name}): no launch argument `{name}`"))
                })?,
                ("env", [name]) => std::env::var(name).map_err(|_| {
                    self.err(format!("$(env {name}): environment variable not set"))
                })?,
                ("env", [name, default @ ..]) => {
                    std::env::var(name).unwrap_or_else(|_| default.join(" "))
                }
                ("dirname", []) => self.dir.display().to_string(),
                ("find-pkg-share", [pkg]) => (self.share)(pkg)
                    .ok_or_else(|| self.err(format!("$(find-pkg-share {pkg}): package not found")))?
                    .display()
                    .to_string(),
                _ => return Err(self.err(format!("unsupported substitution `$({inner})`"))),
            };
            out.push_str(&value);
            rest = &after[end + 1..];
        }
        out.push_str(rest);
        Ok(out)
    }

    fn current_namespace(&self) -> Option<String> {
        if self.namespace.is_empty() {
            None
        } else {
            Some(format!("/{}", self.namespace.join("/")))
        }
    }
}

/// The subset of Python that launch files here use in `$(eval …)`: a comparison of two quoted
/// strings with `==` or `!=`, or a literal `True`/`False`; gives `true`/`false`.
fn eval_comparison(expr: &str) -> Option<String> {
    let expr = expr.trim();
    let expr = expr
        .strip_prefix('"')
        .and_then(|e| e.strip_suffix('"'))
        .unwrap_or(expr)
        .trim();
    match expr {
        "True" | "true" => return Some("true".into()),
        "False" | "false" => return Some("false".into()),
        _ => {}
    }
    let unquote = |s: &str| -> Option<String> {
        let s = s.trim();
        let q = s.chars().next()?;
        if (q == '\'' || q == '"') && s.len() >= 2 && s.ends_with(q) {
            Some(s[1..s.len() - 1].to_string())
        } else {
            None
        }
    };
    let (op, (a, b)) = if let Some(p) = expr.split_once("!=") {
        ("!=", p)
    } else {
        ("==", expr.split_once("==")?)
    };
    let (a, b) = (unquote(a)?, unquote(b)?);
    Some(((a == b) == (op == "==")).to_string())
}

fn text_of(y: &Yaml) -> Option<String> {
    match y {
        Yaml::String(s) => Some(s.clone()),
        Yaml::Integer(i) => Some(i.to_string()),
        Yaml::Real(r) => Some(r.clone()),
        Yaml::Boolean(b) => Some(b.to_string()),
        _ => None,
    }
}

fn get<'y>(map: &'y Yaml, key: &str) -> Option<&'y Yaml> {
    match map {
        Yaml::Hash(h) => h.get(&Yaml::String(key.to_string())),
        _ => None,
    }
}

fn list(y: Option<&Yaml>) -> Vec<&Yaml> {
    match y {
        Some(Yaml::Array(a)) => a.iter().collect(),
        Some(other @ Yaml::Hash(_)) => vec![other],
        _ => Vec::new(),
    }
}

/// Reads a launch file with `name:=value` arguments.
pub fn load(
    path: &Path,
    args: &[(String, String)],
    share: ShareResolver<'_>,
) -> Result<LaunchPlan, LaunchError> {
    let mut plan = LaunchPlan::default();
    let mut given: BTreeMap<String, String> = args.iter().cloned().collect();
    load_into(path, &mut given, &[], share, &mut plan, true)?;
    Ok(plan)
}

fn load_into(
    path: &Path,
    given: &mut BTreeMap<String, String>,
    namespace: &[String],
    share: ShareResolver<'_>,
    plan: &mut LaunchPlan,
    top: bool,
) -> Result<(), LaunchError> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| LaunchError::Io {
        path: shown.clone(),
        message: e.to_string(),
    })?;
    let docs = YamlLoader::load_from_str(&text).map_err(|e| LaunchError::Syntax {
        path: shown.clone(),
        line: e.marker().line(),
        column: e.marker().col() + 1,
        message: e.info().to_string(),
    })?;
    let dir = path
        .parent()
        .map(|p| {
            if p.as_os_str().is_empty() {
                PathBuf::from(".")
            } else {
                p.to_path_buf()
            }
        })
        .unwrap_or_else(|| PathBuf::from("."));
    let dir = std::fs::canonicalize(&dir).unwrap_or(dir);
    let mut ctx = Context {
        path: shown.clone(),
        dir,
        vars: BTreeMap::new(),
        namespace: namespace.to_vec(),
        share,
    };
    let root = docs.first().ok_or_else(|| ctx.err("empty launch file"))?;
    let entries = get(root, "launch")
        .and_then(Yaml::as_vec)
        .ok_or_else(|| ctx.err("the top level must be `launch:` with a list of entries"))?;
    // Arguments first, so that an unknown `name:=value` is reported before anything runs.
    let declared: Vec<String> = entries
        .iter()
        .filter_map(|e| get(e, "arg"))
        .filter_map(|a| get(a, "name").and_then(text_of))
        .collect();
    if top {
        for name in given.keys() {
            if !declared.contains(name) {
                return Err(LaunchError::UnknownArg {
                    path: shown.clone(),
                    name: name.clone(),
                    declared: declared.join(", "),
                });
            }
        }
    }
    run_entries(entries, &mut ctx, given, plan)?;
    if top {
        plan.args = ctx.vars.clone();
    }
    Ok(())
}

fn run_entries(
    entries: &[Yaml],
    ctx: &mut Context<'_>,
    given: &mut BTreeMap<String, String>,
    plan: &mut LaunchPlan,
) -> Result<(), LaunchError> {
    for entry in entries {
        let Yaml::Hash(h) = entry else {
            return Err(ctx.err("each launch entry must be a map such as `- node: {…}`"));
        };
        let Some((kind, body)) = h.iter().next() else {
            continue;
        };
        let kind = text_of(kind).unwrap_or_default();
        if !condition_holds(body, ctx)? {
            continue;
        }
        match kind.as_str() {
            "arg" => {
                let name = get(body, "name")
                    .and_then(text_of)
                    .ok_or_else(|| ctx.err("`arg` needs a `name`"))?;
                let value = match given.get(&name) {
                    Some(v) => v.clone(),
                    None => match get(body, "default").and_then(text_of) {
                        Some(d) => ctx.subst(&d)?,
                        None => {
                            return Err(LaunchError::MissingArg {
                                path: ctx.path.clone(),
                                name,
                            });
                        }
                    },
                };
                ctx.vars.insert(name, value);
            }
            "let" => {
                let name = get(body, "name")
                    .and_then(text_of)
                    .ok_or_else(|| ctx.err("`let` needs a `name`"))?;
                let value = get(body, "value")
                    .and_then(text_of)
                    .ok_or_else(|| ctx.err(format!("`let {name}` needs a `value`")))?;
                let value = ctx.subst(&value)?;
                ctx.vars.insert(name, value);
            }
            "node" => plan.processes.push(node_entry(body, ctx)?),
            "executable" => {
                let cmd = get(body, "cmd")
                    .and_then(text_of)
                    .ok_or_else(|| ctx.err("`executable` needs a `cmd`"))?;
                let cmd: Vec<String> = ctx
                    .subst(&cmd)?
                    .split_whitespace()
                    .map(String::from)
                    .collect();
                if cmd.is_empty() {
                    return Err(ctx.err("`executable` has an empty `cmd`"));
                }
                let label = match get(body, "name").and_then(text_of) {
                    Some(n) => ctx.subst(&n)?,
                    None => cmd[0].clone(),
                };
                plan.processes.push(ProcessSpec {
                    label,
                    executable: Executable::Command(cmd),
                    args: Vec::new(),
                    ros: None,
                    env: env_entries(body, ctx)?,
                });
            }
            "include" => {
                let file = get(body, "file")
                    .and_then(text_of)
                    .ok_or_else(|| ctx.err("`include` needs a `file`"))?;
                let file = PathBuf::from(ctx.subst(&file)?);
                let file = if file.is_relative() {
                    ctx.dir.join(file)
                } else {
                    file
                };
                let mut inner_args = BTreeMap::new();
                for a in list(get(body, "arg")) {
                    let name = get(a, "name")
                        .and_then(text_of)
                        .ok_or_else(|| ctx.err("an include `arg` needs a `name`"))?;
                    let value = get(a, "value")
                        .and_then(text_of)
                        .ok_or_else(|| ctx.err(format!("include arg `{name}` needs a `value`")))?;
                    inner_args.insert(name, ctx.subst(&value)?);
                }
                let ns = ctx.namespace.clone();
                load_into(&file, &mut inner_args, &ns, ctx.share, plan, false)?;
            }
            "group" => {
                let children = get(body, "children")
                    .and_then(Yaml::as_vec)
                    .ok_or_else(|| ctx.err("`group` needs `children:` (a list of entries)"))?;
                let saved_ns = ctx.namespace.clone();
                let saved_vars = ctx.vars.clone();
                if let Some(ns) = get(body, "namespace").and_then(text_of) {
                    push_namespace(ctx, &ns)?;
                }
                run_entries(children, ctx, given, plan)?;
                ctx.namespace = saved_ns;
                let scoped = get(body, "scoped").and_then(Yaml::as_bool).unwrap_or(true);
                if scoped {
                    ctx.vars = saved_vars;
                }
            }
            "push-ros-namespace" | "push_ros_namespace" => {
                let ns = get(body, "namespace")
                    .and_then(text_of)
                    .ok_or_else(|| ctx.err("`push-ros-namespace` needs a `namespace`"))?;
                push_namespace(ctx, &ns)?;
            }
            other => {
                return Err(ctx.err(format!(
                    "unsupported launch entry `{other}` (supported: arg, let, node, executable, include, group, push-ros-namespace)"
                )));
            }
        }
    }
    Ok(())
}

fn push_namespace(ctx: &mut Context<'_>, ns: &str) -> Result<(), LaunchError> {
    let ns = ctx.subst(ns)?;
    if ns.starts_with('/') {
        ctx.namespace.clear();
    }
    ctx.namespace
        .extend(ns.split('/').filter(|s| !s.is_empty()).map(String::from));
    Ok(())
}

fn condition_holds(body: &Yaml, ctx: &Context<'_>) -> Result<bool, LaunchError> {
    let truth = |key: &str| -> Result<Option<bool>, LaunchError> {
        let Some(v) = get(body, key).and_then(text_of) else {
            return Ok(None);
        };
        let v = ctx.subst(&v)?;
        match v.to_ascii_lowercase().as_str() {
            "true" | "1" => Ok(Some(true)),
            "false" | "0" => Ok(Some(false)),
            _ => Err(ctx.err(format!("`{key}: {v}` is not true or false"))),
        }
    };
    Ok(truth("if")?.unwrap_or(true) && !truth("unless")?.unwrap_or(false))
}

fn env_entries(body: &Yaml, ctx: &Context<'_>) -> Result<Vec<(String, String)>, LaunchError> {
    list(get(body, "env"))
        .into_iter()
        .map(|e| {
            let name = get(e, "name")
                .and_then(text_of)
                .ok_or_else(|| ctx.err("an `env` entry needs a `name`"))?;
            let value = get(e, "value").and_then(text_of).unwrap_or_default();
            Ok((name, ctx.subst(&value)?))
        })
        .collect()
}

fn node_entry(body: &Yaml, ctx: &Context<'_>) -> Result<ProcessSpec, LaunchError> {
    let s = |key: &str| -> Result<Option<String>, LaunchError> {
        get(body, key)
            .and_then(text_of)
            .map(|v| ctx.subst(&v))
            .transpose()
    };
    let exec = s("exec")?.ok_or_else(|| ctx.err("`node` needs an `exec`"))?;
    let pkg = s("pkg")?;
    let name = s("name")?;
    let namespace = match (ctx.current_namespace(), s("namespace")?) {
        (_, Some(ns)) if ns.starts_with('/') => Some(ns),
        (Some(base), Some(ns)) => Some(format!("{base}/{ns}")),
        (None, Some(ns)) => Some(format!("/{ns}")),
        (base, None) => base,
    };
    let mut ros = NodeRos {
        name: name.clone(),
        namespace: namespace.clone(),
        ..Default::default()
    };
    for p in list(get(body, "param")) {
        param_entry(p, "", ctx, &mut ros)?;
    }
    for r in list(get(body, "remap")) {
        let from = get(r, "from").and_then(text_of);
        let to = get(r, "to").and_then(text_of);
        match (from, to) {
            (Some(f), Some(t)) => ros.remaps.push((ctx.subst(&f)?, ctx.subst(&t)?)),
            _ => return Err(ctx.err("a `remap` needs `from` and `to`")),
        }
    }
    if let Some(a) = s("ros_args")? {
        ros.ros_args = a.split_whitespace().map(String::from).collect();
    }
    let args = s("args")?
        .map(|a| a.split_whitespace().map(String::from).collect())
        .unwrap_or_default();
    let label = match (&name, &namespace) {
        (Some(n), Some(ns)) => format!("{}/{n}", ns.trim_end_matches('/')),
        (Some(n), None) => format!("/{n}"),
        (None, _) => exec.clone(),
    };
    Ok(ProcessSpec {
        label,
        executable: Executable::Node { pkg, exec },
        args,
        ros: Some(ros),
        env: env_entries(body, ctx)?,
    })
}

fn param_entry(
    p: &Yaml,
    prefix: &str,
    ctx: &Context<'_>,
    ros: &mut NodeRos,
) -> Result<(), LaunchError> {
    if let Some(from) = get(p, "from").and_then(text_of) {
        let f = PathBuf::from(ctx.subst(&from)?);
        ros.param_files
            .push(if f.is_relative() { ctx.dir.join(f) } else { f });
        return Ok(());
    }
    let name = get(p, "name")
        .and_then(text_of)
        .ok_or_else(|| ctx.err("a `param` needs `name` (with `value` or `param`) or `from`"))?;
    let full = if prefix.is_empty() {
        name.clone()
    } else {
        format!("{prefix}.{name}")
    };
    if let Some(nested) = get(p, "param") {
        for q in list(Some(nested)) {
            param_entry(q, &full, ctx, ros)?;
        }
        return Ok(());
    }
    let value =
        get(p, "value").ok_or_else(|| ctx.err(format!("param `{full}` needs a `value`")))?;
    let value = match value {
        Yaml::String(s) => {
            let text = ctx.subst(s)?;
            // launch_ros reads substituted values as YAML too (`"0.9"` becomes a double).
            turbine_core::params::file::parse_value_text(&full, &text)
                .unwrap_or(ParamValue::String(text))
        }
        Yaml::Array(items) => {
            let items = items
                .iter()
                .map(|y| match y {
                    Yaml::String(s) => ctx.subst(s).map(Yaml::String),
                    other => Ok(other.clone()),
                })
                .collect::<Result<Vec<_>, _>>()?;
            turbine_core::params::file::yaml_to_value(&Yaml::Array(items))
                .map_err(|e| ctx.err(format!("param `{full}`: {e}")))?
        }
        other => {
            let text = text_of(other)
                .ok_or_else(|| ctx.err(format!("param `{full}`: unsupported value")))?;
            turbine_core::params::file::parse_value_text(&full, &text)
                .map_err(|e| ctx.err(e.to_string()))?
        }
    };
    ros.params.push((full, value));
    Ok(())
}

/// Splits `name:=value` launch arguments.
pub fn parse_launch_args(items: &[String]) -> Result<Vec<(String, String)>, String> {
    items
        .iter()
        .map(|a| {
            a.split_once(":=")
                .map(|(n, v)| (n.to_string(), v.to_string()))
                .ok_or_else(|| format!("launch argument `{a}`: expected NAME:=VALUE"))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn no_share(_: &str) -> Option<PathBuf> {
        None
    }

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    const TURBINE: &str = r#"
launch:
- arg: {name: gamma, default: "1.0"}
- arg: {name: wind, default: ""}
- arg: {name: record, default: "false"}
- node:
    pkg: turbine_nodes
    exec: generator_plant
    name: plant
    namespace: turbine
    args: "--quiet"
    param:
    - {name: gamma, value: "$(var gamma)"}
    - {name: gains, param: [{name: kp, value: 2}]}
    - {name: turbines, value: ["/a", "$(var gamma)"]}
    - {from: "$(dirname)/params.yaml"}
    remap:
    - {from: wind, to: /wind}
- executable: {cmd: "recorder -o $(var wind)x", name: rec, if: "$(var record)"}
"#;

    #[test]
    fn node_with_params_remaps_and_args() {
        let d = tempfile::tempdir().unwrap();
        let f = write(d.path(), "t.launch.yaml", TURBINE);
        let plan = load(&f, &[("gamma".into(), "0.8".into())], &no_share).unwrap();
        assert_eq!(plan.processes.len(), 1);
        let p = &plan.processes[0];
        assert_eq!(p.label, "/turbine/plant");
        assert_eq!(p.args, vec!["--quiet"]);
        let ros = p.ros.as_ref().unwrap();
        assert_eq!(ros.namespace.as_deref(), Some("/turbine"));
        assert_eq!(
            ros.params,
            vec![
                ("gamma".into(), ParamValue::Double(0.8)),
                ("gains.kp".into(), ParamValue::Integer(2)),
                (
                    "turbines".into(),
                    ParamValue::StringArray(vec!["/a".into(), "0.8".into()])
                ),
            ]
        );
        let dir = std::fs::canonicalize(d.path()).unwrap();
        assert_eq!(ros.param_files, vec![dir.join("params.yaml")]);
        let yaml = p.params_yaml().unwrap();
        assert!(
            yaml.starts_with("/turbine/plant:\n  ros__parameters:\n    gamma: 0.8\n"),
            "{yaml}"
        );
        let a = p.ros_arguments(Some(Path::new("/tmp/lp")));
        assert_eq!(
            a.join(" "),
            format!(
                "--ros-args -r __node:=plant -r __ns:=/turbine --params-file {} --params-file /tmp/lp -r wind:=/wind",
                dir.join("params.yaml").display()
            )
        );
        // The conditional executable appears when asked for.
        let plan = load(
            &f,
            &[
                ("record".into(), "true".into()),
                ("wind".into(), "w".into()),
            ],
            &no_share,
        )
        .unwrap();
        assert_eq!(
            plan.processes[1].executable,
            Executable::Command(vec!["recorder".into(), "-o".into(), "wx".into()])
        );
        assert_eq!(plan.args["record"], "true");
    }

    #[test]
    fn eval_compares_strings_and_nests() {
        assert_eq!(
            eval_comparison("\"'/tmp/b' != ''\"").as_deref(),
            Some("true")
        );
        assert_eq!(eval_comparison("'' != ''").as_deref(), Some("false"));
        assert_eq!(eval_comparison("\"a\" == 'a'").as_deref(), Some("true"));
        assert_eq!(eval_comparison("True").as_deref(), Some("true"));
        assert_eq!(eval_comparison("1 + 2"), None);
        let d = tempfile::tempdir().unwrap();
        let f = write(
            d.path(),
            "r.launch.yaml",
            r#"
launch:
- arg: {name: record, default: ""}
- executable: {cmd: "rec $(var record)", name: rec, if: "$(eval \"'$(var record)' != ''\")"}
- executable: {cmd: "bad", name: bad, if: "$(eval '$(var record)' in ['x'])", unless: "true"}
"#,
        );
        assert!(
            load(&f, &[], &no_share).is_err(),
            "unsupported eval is an error"
        );
        let text = std::fs::read_to_string(&f).unwrap();
        let text: String = text
            .lines()
            .filter(|l| !l.contains("bad"))
            .map(|l| format!("{l}\n"))
            .collect();
        std::fs::write(&f, text).unwrap();
        assert!(load(&f, &[], &no_share).unwrap().processes.is_empty());
        let plan = load(&f, &[("record".into(), "/tmp/b".into())], &no_share).unwrap();
        assert_eq!(
            plan.processes[0].executable,
            Executable::Command(vec!["rec".into(), "/tmp/b".into()])
        );
    }

    #[test]
    fn include_and_groups_push_namespaces() {
        let d = tempfile::tempdir().unwrap();
        write(d.path(), "t.launch.yaml", TURBINE);
        let f = write(
            d.path(),
            "study.launch.yaml",
            r#"
launch:
- arg: {name: method, default: steady-state}
- node: {exec: wind_replay, name: replay, param: [{name: method, value: "$(var method)"}]}
- group:
    children:
    - push-ros-namespace: {namespace: gamma_0_9}
    - include:
        file: "$(dirname)/t.launch.yaml"
        arg: [{name: gamma, value: "0.9"}]
- group:
    namespace: gamma_0_8
    children:
    - include: {file: t.launch.yaml, arg: [{name: gamma, value: "0.8"}]}
"#,
        );
        let plan = load(&f, &[], &no_share).unwrap();
        let labels: Vec<&str> = plan.processes.iter().map(|p| p.label.as_str()).collect();
        assert_eq!(
            labels,
            vec![
                "/replay",
                "/gamma_0_9/turbine/plant",
                "/gamma_0_8/turbine/plant"
            ]
        );
        assert_eq!(
            plan.processes[1].ros.as_ref().unwrap().params[0],
            ("gamma".into(), ParamValue::Double(0.9))
        );
        assert_eq!(
            plan.processes[0].ros.as_ref().unwrap().params[0],
            ("method".into(), ParamValue::String("steady-state".into()))
        );
    }

    #[test]
    fn bad_launch_files() {
        let d = tempfile::tempdir().unwrap();
        let f = write(d.path(), "t.launch.yaml", TURBINE);
        let e = load(&f, &[("gama".into(), "1".into())], &no_share).unwrap_err();
        assert!(
            e.to_string()
                .contains("unknown launch argument `gama` (declared: gamma, wind, record)"),
            "{e}"
        );
        let cases = [
            ("a.yaml", "launch: [1", "invalid YAML"),
            ("b.yaml", "nodes: []", "the top level must be `launch:`"),
            (
                "c.yaml",
                "launch:\n- node: {name: x}\n",
                "`node` needs an `exec`",
            ),
            (
                "d.yaml",
                "launch:\n- timer: {period: 1}\n",
                "unsupported launch entry `timer`",
            ),
            (
                "e.yaml",
                "launch:\n- arg: {name: x}\n",
                "launch argument `x` has no default",
            ),
            (
                "f.yaml",
                "launch:\n- node: {exec: a, name: \"$(var nope)\"}\n",
                "$(var nope): no launch argument `nope`",
            ),
            (
                "g.yaml",
                "launch:\n- node: {exec: a, if: maybe}\n",
                "`if: maybe` is not true or false",
            ),
            (
                "h.yaml",
                "launch:\n- include: {file: missing.yaml}\n",
                "missing.yaml: cannot read launch file",
            ),
        ];
        for (name, text, expected) in cases {
            let f = write(d.path(), name, text);
            let e = load(&f, &[], &no_share).unwrap_err();
            assert!(e.to_string().contains(expected), "{name}: {e}");
        }
        assert!(parse_launch_args(&["a=b".into()]).is_err());
        assert_eq!(
            parse_launch_args(&["a:=b".into()]).unwrap(),
            vec![("a".into(), "b".into())]
        );
    }
}
