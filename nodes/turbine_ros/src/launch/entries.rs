//! The action tree of a launch file: `arg`, `let`, `node`, `node_container` with its
//! `composable_node`s, `load_composable_node`, `executable`, `include`, `group`, `push-ros-namespace`, and the `if` /
//! `unless` conditions, turned into the processes of a [`LaunchPlan`].

use std::collections::BTreeMap;
use std::path::PathBuf;

use yaml_rust2::Yaml;

use turbine_core::params::ParamValue;

use super::subst::Context;
use super::{ComposableSpec, Executable, LaunchError, LaunchPlan, NodeRos, ProcessSpec, load_into};

pub(super) fn text_of(y: &Yaml) -> Option<String> {
    match y {
        Yaml::String(s) => Some(s.clone()),
        Yaml::Integer(i) => Some(i.to_string()),
        Yaml::Real(r) => Some(r.clone()),
        Yaml::Boolean(b) => Some(b.to_string()),
        _ => None,
    }
}

pub(super) fn get<'y>(map: &'y Yaml, key: &str) -> Option<&'y Yaml> {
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

pub(super) fn run_entries(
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
                // launch's `choice: [{value: …}]`: the values the argument may take.
                let choices: Vec<String> = list(get(body, "choice"))
                    .into_iter()
                    .filter_map(|c| get(c, "value").and_then(text_of))
                    .collect();
                if !choices.is_empty() && !choices.contains(&value) {
                    return Err(ctx.err(format!(
                        "argument `{name}`: `{value}` is not one of its choices ({})",
                        choices.join(", ")
                    )));
                }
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
            "node_container" => {
                let spec = container_entry(body, ctx)?;
                plan.containers.push(spec.label.clone());
                plan.processes.push(spec);
            }
            "load_composable_node" => load_entry(body, ctx, plan)?,
            "composable_node" => {
                return Err(ctx.err(
                    "`composable_node` belongs in a `node_container`'s `composable_node:` list \
                     or a `load_composable_node`'s",
                ));
            }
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
                    composable_nodes: Vec::new(),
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
            "for_each" => {
                let values = get(body, "values").and_then(text_of).ok_or_else(|| {
                    ctx.err("`for_each` needs `values` (`;`-separated YAML mappings)")
                })?;
                let children = get(body, "children")
                    .and_then(Yaml::as_vec)
                    .ok_or_else(|| ctx.err("`for_each` needs `children:` (a list of entries)"))?;
                let values = ctx.subst(&values)?;
                for vars in for_each_iterations(&values).map_err(|e| ctx.err(e))? {
                    let saved = ctx.for_vars.clone();
                    ctx.for_vars.extend(vars);
                    run_entries(children, ctx, given, plan)?;
                    ctx.for_vars = saved;
                }
            }
            "for" => {
                let name = get(body, "name")
                    .and_then(text_of)
                    .ok_or_else(|| ctx.err("`for` needs a `name` (its index)"))?;
                let len = get(body, "len")
                    .and_then(text_of)
                    .ok_or_else(|| ctx.err(format!("`for {name}` needs a `len`")))?;
                let len = ctx.subst(&len)?;
                let len: usize = len.trim().parse().map_err(|_| {
                    ctx.err(format!(
                        "`for {name}`: len `{len}` is not a whole number >= 0"
                    ))
                })?;
                let children = get(body, "children")
                    .and_then(Yaml::as_vec)
                    .ok_or_else(|| ctx.err(format!("`for {name}` needs `children:`")))?;
                for i in 0..len {
                    let saved = ctx.for_vars.clone();
                    ctx.for_vars.insert(name.clone(), i.to_string());
                    run_entries(children, ctx, given, plan)?;
                    ctx.for_vars = saved;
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
                    "unsupported launch entry `{other}` (supported: arg, let, node, node_container, load_composable_node, executable, include, group, push-ros-namespace, for_each, for)"
                )));
            }
        }
    }
    Ok(())
}

/// The iterations of a `for_each`: its values split at `;`, each a YAML mapping whose keys become
/// `$(for-var key)` (as Kilted's launch does; an empty string: no iteration, `{}`: one without
/// variables). This launcher's extension for lists: an item that is a YAML sequence, e.g.
/// `[$(var gammas)]` with `gammas:=1.0,0.99`, gives one iteration per element with
/// `$(for-var value)` and `$(for-var index)` (0, 1, … over the whole `for_each`).
pub(super) fn for_each_iterations(values: &str) -> Result<Vec<BTreeMap<String, String>>, String> {
    let mut out = Vec::new();
    for item in values.split(';').map(str::trim).filter(|i| !i.is_empty()) {
        let docs = yaml_rust2::YamlLoader::load_from_str(item)
            .map_err(|e| format!("for_each value `{item}`: not YAML ({e})"))?;
        match docs.first() {
            None | Some(Yaml::Null) => {}
            Some(Yaml::Hash(h)) => {
                let mut vars = BTreeMap::new();
                for (k, v) in h {
                    let (Some(k), Some(v)) = (text_of(k), text_of(v)) else {
                        return Err(format!(
                            "for_each value `{item}`: keys and values must be scalars"
                        ));
                    };
                    vars.insert(k, v);
                }
                out.push(vars);
            }
            Some(Yaml::Array(elements)) => {
                for e in elements {
                    let v = text_of(e).ok_or_else(|| {
                        format!("for_each value `{item}`: list elements must be scalars")
                    })?;
                    let index = out.len().to_string();
                    out.push(BTreeMap::from([
                        ("value".to_string(), v),
                        ("index".to_string(), index),
                    ]));
                }
            }
            Some(_) => {
                return Err(format!(
                    "for_each value `{item}`: a YAML mapping such as `{{name: a, id: 1}}` (or, with this launcher, a list `[a, b]`)"
                ));
            }
        }
    }
    Ok(out)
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
    let namespace = node_namespace(ctx, s("namespace")?);
    let mut ros = NodeRos {
        name: name.clone(),
        namespace: namespace.clone(),
        ..Default::default()
    };
    for p in list(get(body, "param")) {
        param_entry(p, "", ctx, &mut ros)?;
    }
    remap_entries(body, ctx, &mut ros)?;
    if let Some(a) = s("ros_args")? {
        ros.ros_args = a.split_whitespace().map(String::from).collect();
    }
    let args = s("args")?
        .map(|a| a.split_whitespace().map(String::from).collect())
        .unwrap_or_default();
    let label = match &name {
        Some(n) => fully_qualified(namespace.as_deref(), n),
        None => exec.clone(),
    };
    Ok(ProcessSpec {
        label,
        executable: Executable::Node { pkg, exec },
        args,
        ros: Some(ros),
        env: env_entries(body, ctx)?,
        composable_nodes: Vec::new(),
    })
}

/// The namespace of a node or composable node: its `namespace:` (absolute, or relative to the
/// pushed namespace; empty as none), else the pushed namespace.
fn node_namespace(ctx: &Context<'_>, ns: Option<String>) -> Option<String> {
    match (ctx.current_namespace(), ns) {
        (_, Some(ns)) if ns.starts_with('/') => Some(ns),
        (base, Some(ns)) if ns.is_empty() => base,
        (Some(base), Some(ns)) => Some(format!("{base}/{ns}")),
        (None, Some(ns)) => Some(format!("/{ns}")),
        (base, None) => base,
    }
}

fn fully_qualified(namespace: Option<&str>, name: &str) -> String {
    format!("{}/{name}", namespace.unwrap_or("").trim_end_matches('/'))
}

fn remap_entries(body: &Yaml, ctx: &Context<'_>, ros: &mut NodeRos) -> Result<(), LaunchError> {
    for r in list(get(body, "remap")) {
        let from = get(r, "from").and_then(text_of);
        let to = get(r, "to").and_then(text_of);
        match (from, to) {
            (Some(f), Some(t)) => ros.remaps.push((ctx.subst(&f)?, ctx.subst(&t)?)),
            _ => return Err(ctx.err("a `remap` needs `from` and `to`")),
        }
    }
    Ok(())
}

/// A `node_container` (launch_ros' `ComposableNodeContainer`): a node process, the container,
/// with its `composable_node:` list (pkg, plugin, name, namespace, param, remap, extra_arg).
fn container_entry(body: &Yaml, ctx: &Context<'_>) -> Result<ProcessSpec, LaunchError> {
    let mut spec = node_entry(body, ctx)?;
    let container_name = spec.label.clone();
    if spec.ros.as_ref().is_none_or(|r| r.name.is_none()) {
        return Err(ctx.err(format!(
            "`node_container` {container_name} needs a `name` (launch_ros requires name and namespace)"
        )));
    }
    // Its nodes may also come from `load_composable_node` entries after it (see
    // `check_containers`).
    for c in list(get(body, "composable_node")) {
        spec.composable_nodes
            .push(composable_entry(c, ctx, &container_name)?);
    }
    Ok(spec)
}

/// A `load_composable_node` (launch_ros' `LoadComposableNodes`): its `composable_node:` list
/// joins the container that `target` names (fully qualified, or relative to the pushed
/// namespace), which must be a `node_container` declared before it in this launch — the
/// launcher starts a container with all its nodes, so loading into one started elsewhere (what
/// `ros2 launch` does over the container's `_container/load_node` service) is not supported.
fn load_entry(body: &Yaml, ctx: &Context<'_>, plan: &mut LaunchPlan) -> Result<(), LaunchError> {
    let target = get(body, "target")
        .and_then(text_of)
        .ok_or_else(|| ctx.err("`load_composable_node` needs a `target` (the container's name)"))?;
    let target = ctx.subst(&target)?;
    let target = if target.starts_with('/') {
        target
    } else {
        fully_qualified(ctx.current_namespace().as_deref(), &target)
    };
    let Some(index) = plan
        .processes
        .iter()
        .position(|p| p.label == target && plan.containers.contains(&p.label))
    else {
        let known = if plan.containers.is_empty() {
            "none".to_string()
        } else {
            plan.containers.join(", ")
        };
        return Err(ctx.err(format!(
            "`load_composable_node`: no `node_container` {target} is declared before it in this \
             launch (declared: {known}; loading into a container started elsewhere is not \
             supported)"
        )));
    };
    let entries = list(get(body, "composable_node"));
    if entries.is_empty() {
        return Err(ctx.err(format!(
            "`load_composable_node` into {target} has no `composable_node:` entries"
        )));
    }
    for c in entries {
        let node = composable_entry(c, ctx, &target)?;
        plan.processes[index].composable_nodes.push(node);
    }
    Ok(())
}

/// Every `node_container` of the plan got nodes (from its own list or a
/// `load_composable_node`), and no two nodes of one container share a name.
pub(super) fn check_containers(plan: &LaunchPlan, ctx: &Context<'_>) -> Result<(), LaunchError> {
    for name in &plan.containers {
        let Some(spec) = plan.processes.iter().find(|p| &p.label == name) else {
            continue;
        };
        if spec.composable_nodes.is_empty() {
            return Err(ctx.err(format!(
                "`node_container` {name} has no composable nodes: give it a `composable_node:` \
                 list or load nodes into it with `load_composable_node` (target: {name})"
            )));
        }
        let mut seen = std::collections::BTreeSet::new();
        for c in &spec.composable_nodes {
            if !seen.insert(c.label.as_str()) {
                return Err(ctx.err(format!(
                    "`node_container` {name}: two composable nodes are named {}",
                    c.label
                )));
            }
        }
    }
    Ok(())
}

fn composable_entry(
    body: &Yaml,
    ctx: &Context<'_>,
    container: &str,
) -> Result<ComposableSpec, LaunchError> {
    let s = |key: &str| -> Result<Option<String>, LaunchError> {
        get(body, key)
            .and_then(text_of)
            .map(|v| ctx.subst(&v))
            .transpose()
    };
    let required = |key: &str| -> Result<String, LaunchError> {
        s(key)?.ok_or_else(|| {
            ctx.err(format!(
                "a `composable_node` of {container} needs a `{key}` (pkg, plugin and name are required)"
            ))
        })
    };
    let (pkg, plugin, name) = (required("pkg")?, required("plugin")?, required("name")?);
    for key in ["if", "unless"] {
        if get(body, key).is_some() {
            return Err(ctx.err(format!(
                "composable node {name} of {container}: launch_ros has no `{key}` on a \
                 `composable_node`; put the condition on the `node_container` (or a `group`)"
            )));
        }
    }
    let namespace = node_namespace(ctx, s("namespace")?);
    let mut ros = NodeRos {
        name: Some(name.clone()),
        namespace: namespace.clone(),
        ..Default::default()
    };
    for p in list(get(body, "param")) {
        param_entry(p, "", ctx, &mut ros)?;
    }
    remap_entries(body, ctx, &mut ros)?;
    // `extra_arg: [{name, value}]`, load options (`use_intra_process_comms`): read as
    // parameters are.
    let mut extra = NodeRos::default();
    for e in list(get(body, "extra_arg")) {
        param_entry(e, "", ctx, &mut extra)?;
    }
    if !extra.param_files.is_empty() {
        return Err(ctx.err(format!(
            "composable node {name} of {container}: an `extra_arg` needs `name` and `value`"
        )));
    }
    // Checked as the container will check them, before anything starts.
    for (option, value) in &extra.params {
        crate::intra_process::load_option(option, &super::option_text(value)).map_err(|e| {
            ctx.err(format!(
                "composable node {name} of {container}: `extra_arg` {e}"
            ))
        })?;
    }
    Ok(ComposableSpec {
        label: fully_qualified(namespace.as_deref(), &name),
        pkg,
        plugin,
        ros,
        extra_args: extra.params,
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
