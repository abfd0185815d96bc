//! ROS 2 YAML launch files (`*.launch.yaml`), the subset this project uses, read without ROS:
//! `arg` (with `choice: [{value}]`), `let`, `node`, `node_container` (with `composable_node` entries: `pkg`, `plugin`,
//! `name`, `namespace`, `param`, `remap`, `extra_arg`), `load_composable_node` (`target`: a
//! `node_container` declared before it; its `composable_node` entries join it), `executable`, `include`, `group` (with
//! `push-ros-namespace`), `param`, `remap`, `env`, `if`/`unless`, and the substitutions
//! `$(var x)`, `$(env X [default])`, `$(dirname)`, `$(find-pkg-share pkg)`.
//!
//! The result is a [`LaunchPlan`]: the processes to start, with the command lines `ros2 launch`
//! would give them (`--ros-args -r __node:= -r __ns:= --params-file … -r from:=to`); a container
//! gets its composable nodes on its command line ([`ProcessSpec::load_arguments`]).
//!
//! Split by responsibility: this module holds the plan and the command lines, `subst` the launch
//! context and the `$(…)` substitutions, `entries` the action tree.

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
    /// A `node_container`'s `composable_node:` list (empty for other processes).
    pub composable_nodes: Vec<ComposableSpec>,
}

/// A `composable_node` of a `node_container`: a node the container process hosts.
#[derive(Clone, Debug, PartialEq)]
pub struct ComposableSpec {
    /// The node's fully qualified name, for messages.
    pub label: String,
    /// `pkg:`.
    pub pkg: String,
    /// `plugin:` (`turbine_nodes::GeneratorPlant`).
    pub plugin: String,
    /// Name, namespace (the pushed namespaces joined with `namespace:`), `param`, `remap`.
    pub ros: NodeRos,
    /// `extra_arg: [{name, value}]`: load options such as `use_intra_process_comms`, passed to
    /// the container as `--extra-arg NAME:=VALUE` before the node's ROS arguments.
    pub extra_args: Vec<(String, ParamValue)>,
}

/// The processes of a launch file with its arguments resolved.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LaunchPlan {
    /// In file order.
    pub processes: Vec<ProcessSpec>,
    /// The launch arguments' final values.
    pub args: BTreeMap<String, String>,
    /// The labels of the `node_container` processes, which `load_composable_node` targets.
    pub containers: Vec<String>,
}

impl NodeRos {
    /// The `--ros-args` part `ros2 launch` would give the node; `params_file` is where its
    /// `param: {name, value}` entries were written (see [`NodeRos::params_yaml`]).
    pub fn ros_arguments(&self, params_file: Option<&Path>) -> Vec<String> {
        let mut a = vec!["--ros-args".to_string()];
        if let Some(n) = &self.name {
            a.extend(["-r".into(), format!("__node:={n}")]);
        }
        if let Some(ns) = &self.namespace {
            a.extend(["-r".into(), format!("__ns:={ns}")]);
        }
        for f in &self.param_files {
            a.extend(["--params-file".into(), f.display().to_string()]);
        }
        if let Some(f) = params_file {
            a.extend(["--params-file".into(), f.display().to_string()]);
        }
        for (from, to) in &self.remaps {
            a.extend(["-r".into(), format!("{from}:={to}")]);
        }
        a.extend(self.ros_args.iter().cloned());
        a
    }

    /// The node's `param: {name, value}` entries as a parameters file keyed by the node's fully
    /// qualified name (or `/**` when it has no name), as launch_ros writes it.
    pub fn params_yaml(&self) -> Option<String> {
        if self.params.is_empty() {
            return None;
        }
        let key = match &self.name {
            Some(n) => {
                let ns = self
                    .namespace
                    .as_deref()
                    .unwrap_or("/")
                    .trim_end_matches('/');
                format!("{ns}/{n}")
            }
            None => "/**".to_string(),
        };
        let mut s = format!("{key}:\n  ros__parameters:\n");
        for (name, value) in &self.params {
            s.push_str(&format!("    {name}: {}\n", yaml_value(value)));
        }
        Some(s)
    }
}

impl ProcessSpec {
    /// The `--ros-args` part `ros2 launch` would add; `params_file` is where the node's
    /// `param: {name, value}` entries were written (see [`ProcessSpec::params_yaml`]).
    pub fn ros_arguments(&self, params_file: Option<&Path>) -> Vec<String> {
        self.ros
            .as_ref()
            .map(|r| r.ros_arguments(params_file))
            .unwrap_or_default()
    }

    /// The node's `param: {name, value}` entries as a parameters file (see
    /// [`NodeRos::params_yaml`]).
    pub fn params_yaml(&self) -> Option<String> {
        self.ros.as_ref()?.params_yaml()
    }

    /// Whether this is a `node_container`.
    pub fn is_container(&self) -> bool {
        !self.composable_nodes.is_empty()
    }

    /// Whether composed nodes of this container hear each other over DDS: it holds two or more,
    /// and not all of them set `use_intra_process_comms` (those that do hand each other their
    /// samples within the process, `turbine_ros::intra_process`).
    pub fn composed_over_dds(&self) -> bool {
        self.composable_nodes.len() > 1
            && !self
                .composable_nodes
                .iter()
                .all(ComposableSpec::intra_process)
    }

    /// A container's nodes on its command line, after its own `--ros-args`: for each
    /// composable node `-- --load PLUGIN --ros-args -r __node:= -r __ns:= --params-file … -r
    /// from:=to` (the `turbine_container` form); `params_files[i]` is where node `i`'s
    /// `param: {name, value}` entries were written. Empty for other processes.
    pub fn load_arguments(&self, params_files: &[Option<PathBuf>]) -> Vec<String> {
        let mut a = Vec::new();
        for (i, c) in self.composable_nodes.iter().enumerate() {
            a.extend(["--".to_string(), "--load".to_string(), c.plugin.clone()]);
            for (name, value) in &c.extra_args {
                a.extend([
                    "--extra-arg".to_string(),
                    format!("{name}:={}", option_text(value)),
                ]);
            }
            a.extend(
                c.ros
                    .ros_arguments(params_files.get(i).and_then(|f| f.as_deref())),
            );
        }
        a
    }
}

impl ComposableSpec {
    /// Whether it opts in to intra-process delivery (the last `use_intra_process_comms` given,
    /// as the container reads them).
    pub fn intra_process(&self) -> bool {
        self.extra_args
            .iter()
            .rev()
            .find(|(k, _)| k == crate::intra_process::OPTION)
            .is_some_and(|(_, v)| option_text(v) == "true")
    }
}

/// A load option's value as the container reads it (a string without the quotes a parameter's
/// display gives it).
pub(crate) fn option_text(v: &ParamValue) -> String {
    match v {
        ParamValue::String(s) => s.clone(),
        v => v.to_string(),
    }
}

/// The enclave one process of a secured launch uses (`keystore:=DIR`, see
/// [`LaunchPlan::use_keystore`]).
#[derive(Clone, Debug, PartialEq)]
pub struct EnclaveUse {
    /// The process's label.
    pub label: String,
    /// Its enclave: its `-e` if `ros_args` names one, else its fully qualified name.
    pub enclave: String,
    /// The executable (its file name).
    pub executable: String,
    /// A container's composable nodes' `plugin:`s (empty for a node).
    pub plugins: Vec<String>,
}

impl NodeRos {
    /// The enclave `-e`/`--enclave` of `ros_args`, if any.
    fn enclave_arg(&self) -> Option<&str> {
        self.ros_args
            .windows(2)
            .find(|w| w[0] == "-e" || w[0] == "--enclave")
            .map(|w| w[1].as_str())
    }
}

impl LaunchPlan {
    /// Secures every ROS process with the SROS2 keystore `keystore` (absolute), as
    /// `turbine launch FILE keystore:=DIR` asks: each gets `ROS_SECURITY_KEYSTORE`,
    /// `ROS_SECURITY_ENABLE=true`, `ROS_SECURITY_STRATEGY=Enforce` and, unless its `ros_args`
    /// name one, `--ros-args -e <its fully qualified name>` (a node without `name:` is named
    /// after its executable). Returns the enclaves, in process order, for the caller to check
    /// before anything starts. Plain `executable:` entries are no ROS participants and are left
    /// alone.
    pub fn use_keystore(&mut self, keystore: &Path) -> Vec<EnclaveUse> {
        let mut used = Vec::new();
        for p in &mut self.processes {
            let executable = match &p.executable {
                Executable::Node { exec, .. } => exec.clone(),
                Executable::Command(cmd) => cmd[0].clone(),
            };
            let executable = Path::new(&executable)
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or(executable);
            let Some(ros) = &mut p.ros else { continue };
            let enclave = match ros.enclave_arg() {
                Some(e) => e.to_string(),
                None => {
                    let name = ros.name.clone().unwrap_or_else(|| executable.clone());
                    let ns = ros.namespace.as_deref().unwrap_or("").trim_end_matches('/');
                    let fqn = format!("{ns}/{name}");
                    ros.ros_args.extend(["-e".to_string(), fqn.clone()]);
                    fqn
                }
            };
            p.env.extend([
                (
                    "ROS_SECURITY_KEYSTORE".to_string(),
                    keystore.display().to_string(),
                ),
                ("ROS_SECURITY_ENABLE".to_string(), "true".to_string()),
                ("ROS_SECURITY_STRATEGY".to_string(), "Enforce".to_string()),
            ]);
            used.push(EnclaveUse {
                label: p.label.clone(),
                enclave,
                executable,
                plugins: p
                    .composable_nodes
                    .iter()
                    .map(|c| c.plugin.clone())
                    .collect(),
            });
        }
        used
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

mod entries;
mod eval;
mod subst;
#[cfg(test)]
mod tests;

use entries::{get, run_entries, text_of};
use subst::Context;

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

pub(super) fn load_into(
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
        for_vars: BTreeMap::new(),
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
        entries::check_containers(plan, &ctx)?;
        plan.args = ctx.vars.clone();
    }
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
