//! Tests of the launch file reader.

use std::path::{Path, PathBuf};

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

const CONTAINER: &str = r#"
launch:
- arg: {name: turbine, default: gamma_0_9}
- arg: {name: gamma, default: "0.9"}
- arg: {name: composition, default: "true"}
- node_container:
    pkg: turbine_nodes
    exec: turbine_container
    name: "$(var turbine)_container"
    namespace: ''
    if: "$(var composition)"
    composable_node:
    - pkg: turbine_nodes
      plugin: turbine_nodes::RegimeController
      name: regime_controller
      namespace: "$(var turbine)"
      remap: [{from: wind, to: /wind}]
      extra_arg: [{name: use_intra_process_comms, value: true}]
    - pkg: turbine_nodes
      plugin: turbine_nodes::GeneratorPlant
      name: generator_plant
      namespace: "$(var turbine)"
      param:
      - {from: "$(dirname)/params.yaml"}
      - {name: gamma, value: "$(var gamma)"}
      - {name: limits, param: [{name: max, value: 2}]}
- node: {pkg: turbine_nodes, exec: wind_replay, name: wind_replay, unless: "$(var composition)"}
"#;

#[test]
fn containers_hold_their_composable_nodes() {
    let d = tempfile::tempdir().unwrap();
    let f = write(d.path(), "c.launch.yaml", CONTAINER);
    let plan = load(&f, &[], &no_share).unwrap();
    assert_eq!(plan.processes.len(), 1);
    let c = &plan.processes[0];
    assert!(c.is_container());
    assert_eq!(c.label, "/gamma_0_9_container");
    assert_eq!(
        c.executable,
        Executable::Node {
            pkg: Some("turbine_nodes".into()),
            exec: "turbine_container".into()
        }
    );
    // `namespace: ''` is no namespace.
    assert_eq!(c.ros.as_ref().unwrap().namespace, None);
    let labels: Vec<&str> = c
        .composable_nodes
        .iter()
        .map(|n| n.label.as_str())
        .collect();
    assert_eq!(
        labels,
        ["/gamma_0_9/regime_controller", "/gamma_0_9/generator_plant"]
    );
    // Only the controller opts in to intra-process delivery: the plant hears it over DDS.
    assert!(c.composed_over_dds());
    let mut both = c.clone();
    both.composable_nodes[1].extra_args = vec![(
        "use_intra_process_comms".into(),
        ParamValue::String("true".into()),
    )];
    assert!(!both.composed_over_dds());
    // The last of repeated options counts, as in the container.
    both.composable_nodes[0]
        .extra_args
        .push(("use_intra_process_comms".into(), ParamValue::Bool(false)));
    assert!(!both.composable_nodes[0].intra_process() && both.composed_over_dds());
    both.composable_nodes.truncate(1);
    both.composable_nodes[0].extra_args.clear();
    assert!(!both.composed_over_dds());
    let (ctl, plant) = (&c.composable_nodes[0], &c.composable_nodes[1]);
    assert_eq!(ctl.plugin, "turbine_nodes::RegimeController");
    assert_eq!(ctl.pkg, "turbine_nodes");
    assert_eq!(ctl.ros.remaps, vec![("wind".into(), "/wind".into())]);
    assert_eq!(
        ctl.extra_args,
        vec![("use_intra_process_comms".into(), ParamValue::Bool(true))]
    );
    assert_eq!(
        plant.ros.params,
        vec![
            ("gamma".into(), ParamValue::Double(0.9)),
            ("limits.max".into(), ParamValue::Integer(2)),
        ]
    );
    let dir = std::fs::canonicalize(d.path()).unwrap();
    assert_eq!(plant.ros.param_files, vec![dir.join("params.yaml")]);
    assert_eq!(ctl.ros.params_yaml(), None);
    assert_eq!(
        plant.ros.params_yaml().unwrap(),
        "/gamma_0_9/generator_plant:\n  ros__parameters:\n    gamma: 0.9\n    limits.max: 2\n"
    );
    // The container's command line: its own ROS arguments, then one block per node.
    let mut argv = c.ros_arguments(None);
    argv.extend(c.load_arguments(&[None, Some(PathBuf::from("/tmp/p1"))]));
    assert_eq!(
        argv.join(" "),
        format!(
            "--ros-args -r __node:=gamma_0_9_container \
             -- --load turbine_nodes::RegimeController --extra-arg use_intra_process_comms:=true --ros-args -r __node:=regime_controller -r __ns:=/gamma_0_9 -r wind:=/wind \
             -- --load turbine_nodes::GeneratorPlant --ros-args -r __node:=generator_plant -r __ns:=/gamma_0_9 --params-file {} --params-file /tmp/p1",
            dir.join("params.yaml").display()
        )
    );
    // `unless` on the alternative.
    let plan = load(&f, &[("composition".into(), "false".into())], &no_share).unwrap();
    assert_eq!(plan.processes.len(), 1);
    assert_eq!(plan.processes[0].label, "/wind_replay");
    assert!(!plan.processes[0].is_container());
    assert!(plan.processes[0].load_arguments(&[]).is_empty());
}

#[test]
fn pushed_namespaces_and_includes_apply_to_composable_nodes() {
    let d = tempfile::tempdir().unwrap();
    write(d.path(), "c.launch.yaml", CONTAINER);
    let f = write(
        d.path(),
        "fleet.launch.yaml",
        r#"
launch:
- group:
    children:
    - push-ros-namespace: {namespace: fleet}
    - include: {file: c.launch.yaml, arg: [{name: turbine, value: t1}, {name: gamma, value: "0.8"}]}
    - node_container:
        exec: turbine_container
        name: c2
        composable_node:
        - {pkg: turbine_nodes, plugin: turbine_nodes::WindReplay, name: replay}
        - {pkg: turbine_nodes, plugin: turbine_nodes::EnergyAccountant, name: acc, namespace: /abs}
"#,
    );
    let plan = load(&f, &[], &no_share).unwrap();
    let labels: Vec<&str> = plan.processes.iter().map(|p| p.label.as_str()).collect();
    assert_eq!(labels, ["/fleet/t1_container", "/fleet/c2"]);
    let nodes: Vec<&str> = plan
        .processes
        .iter()
        .flat_map(|p| p.composable_nodes.iter().map(|c| c.label.as_str()))
        .collect();
    assert_eq!(
        nodes,
        [
            "/fleet/t1/regime_controller",
            "/fleet/t1/generator_plant",
            "/fleet/replay",
            "/abs/acc"
        ]
    );
    assert_eq!(
        plan.processes[0].composable_nodes[1].ros.params[0],
        ("gamma".into(), ParamValue::Double(0.8))
    );
    assert_eq!(
        plan.processes[1].ros.as_ref().unwrap().namespace.as_deref(),
        Some("/fleet")
    );
}

#[test]
fn load_composable_node_joins_a_declared_container() {
    let d = tempfile::tempdir().unwrap();
    let f = write(
        d.path(),
        "host.launch.yaml",
        r#"
launch:
- arg: {name: monitor, default: "false"}
- node_container: {exec: turbine_container, name: host, namespace: ''}
- group:
    children:
    - push-ros-namespace: {namespace: t1}
    - load_composable_node:
        target: /host
        composable_node:
        - {pkg: turbine_nodes, plugin: turbine_nodes::GeneratorPlant, name: generator_plant}
    - load_composable_node:
        if: "$(var monitor)"
        target: /host
        composable_node:
        - {pkg: turbine_nodes, plugin: turbine_nodes::TorqueMonitor, name: torque_monitor}
- node: {pkg: turbine_nodes, exec: wind_replay, name: wind_replay}
- load_composable_node:
    target: host
    composable_node:
    - {pkg: turbine_nodes, plugin: turbine_nodes::EnergyAccountant, name: energy_accountant}
"#,
    );
    let nodes = |plan: &LaunchPlan| -> Vec<String> {
        plan.processes[0]
            .composable_nodes
            .iter()
            .map(|c| c.label.clone())
            .collect()
    };
    let plan = load(&f, &[], &no_share).unwrap();
    assert_eq!(plan.processes.len(), 2);
    assert_eq!(plan.containers, ["/host"]);
    assert!(plan.processes[0].is_container());
    assert_eq!(nodes(&plan), ["/t1/generator_plant", "/energy_accountant"]);
    let plan = load(&f, &[("monitor".into(), "true".into())], &no_share).unwrap();
    assert_eq!(
        nodes(&plan),
        [
            "/t1/generator_plant",
            "/t1/torque_monitor",
            "/energy_accountant"
        ]
    );
}

#[test]
fn bad_containers() {
    let d = tempfile::tempdir().unwrap();
    let cases = [
        (
            "a.yaml",
            "launch:\n- node_container: {exec: turbine_container, name: c}\n",
            "`node_container` /c has no composable nodes: give it a `composable_node:` list or load nodes into it with `load_composable_node` (target: /c)",
        ),
        (
            "a1.yaml",
            "launch:\n- arg: {name: composition, default: yes, choice: [{value: 'true'}, {value: 'false'}, {value: host}]}\n",
            "argument `composition`: `yes` is not one of its choices (true, false, host)",
        ),
        (
            "a2.yaml",
            "launch:\n- node_container: {exec: turbine_container, name: c}\n- load_composable_node: {target: /d, composable_node: [{pkg: p, plugin: q, name: n}]}\n",
            "`load_composable_node`: no `node_container` /d is declared before it in this launch (declared: /c;",
        ),
        (
            "a3.yaml",
            "launch:\n- load_composable_node: {target: c, composable_node: [{pkg: p, plugin: q, name: n}]}\n- node_container: {exec: turbine_container, name: c}\n",
            "no `node_container` /c is declared before it in this launch (declared: none;",
        ),
        (
            "a4.yaml",
            "launch:\n- node_container: {exec: turbine_container, name: c}\n- load_composable_node: {target: /c}\n",
            "`load_composable_node` into /c has no `composable_node:` entries",
        ),
        (
            "a5.yaml",
            "launch:\n- node_container: {exec: turbine_container, name: c, composable_node: [{pkg: p, plugin: q, name: n}]}\n- load_composable_node: {target: /c, composable_node: [{pkg: p, plugin: r, name: n}]}\n",
            "`node_container` /c: two composable nodes are named /n",
        ),
        (
            "a6.yaml",
            "launch:\n- node_container: {exec: turbine_container, name: c}\n- load_composable_node: {composable_node: [{pkg: p, plugin: q, name: n}]}\n",
            "`load_composable_node` needs a `target`",
        ),
        (
            "b.yaml",
            "launch:\n- node_container: {exec: turbine_container, composable_node: [{pkg: p, plugin: q, name: n}]}\n",
            "`node_container` turbine_container needs a `name`",
        ),
        (
            "c.yaml",
            "launch:\n- node_container: {exec: turbine_container, name: c, composable_node: [{pkg: p, name: n}]}\n",
            "a `composable_node` of /c needs a `plugin`",
        ),
        (
            "d.yaml",
            "launch:\n- node_container: {exec: turbine_container, name: c, composable_node: [{pkg: p, plugin: q, name: n, if: 'true'}]}\n",
            "composable node n of /c: launch_ros has no `if` on a `composable_node`",
        ),
        (
            "e.yaml",
            "launch:\n- composable_node: {pkg: p, plugin: q, name: n}\n",
            "`composable_node` belongs in a `node_container`",
        ),
        (
            "f.yaml",
            "launch:\n- node_container: {exec: turbine_container, name: c, composable_node: [{pkg: p, plugin: q, name: n, remap: [{from: a}]}]}\n",
            "a `remap` needs `from` and `to`",
        ),
        (
            "g.yaml",
            "launch:\n- node_container: {exec: turbine_container, name: c, composable_node: [{pkg: p, plugin: \"$(var x)\", name: n}]}\n",
            "$(var x): no launch argument `x`",
        ),
        (
            "h.yaml",
            "launch:\n- node_container: {exec: turbine_container, name: c, composable_node: [{pkg: p, plugin: q, name: n, extra_arg: [{name: enable_rosout, value: true}]}]}\n",
            "composable node n of /c: `extra_arg` unknown load option `enable_rosout` (known: use_intra_process_comms)",
        ),
        (
            "i.yaml",
            "launch:\n- node_container: {exec: turbine_container, name: c, composable_node: [{pkg: p, plugin: q, name: n, extra_arg: [{name: use_intra_process_comms, value: 1}]}]}\n",
            "use_intra_process_comms must be true or false, not `1`",
        ),
    ];
    for (name, text, expected) in cases {
        let f = write(d.path(), name, text);
        let e = load(&f, &[], &no_share).unwrap_err();
        assert!(e.to_string().contains(expected), "{name}: {e}");
    }
}

#[test]
fn for_each_and_for_as_kilted_has_them_with_lists_as_this_launcher_adds() {
    let d = tempfile::tempdir().unwrap();
    let f = write(
        d.path(),
        "loops.launch.yaml",
        r#"
launch:
- arg: {name: robots, default: "{name: a, id: 1};{name: b, id: 2}"}
- arg: {name: gammas, default: "1.0,0.99"}
- for_each:
    values: $(var robots)
    children:
    - node: {pkg: p, exec: e, name: "r_$(for-var name)", param: [{name: id, value: "$(for-var id)"}, {name: x, value: "$(for-var x 7)"}]}
- for_each:
    values: "[$(var gammas)]"
    children:
    - group:
        namespace: "turbine_$(for-var index)"
        children:
        - node: {pkg: p, exec: plant, name: plant, param: [{name: gamma, value: "$(for-var value)"}]}
- for:
    len: 2
    name: i
    children:
    - node: {pkg: p, exec: e, name: "n_$(index i)"}
"#,
    );
    let plan = load(&f, &[], &no_share).unwrap();
    let labels: Vec<&str> = plan.processes.iter().map(|p| p.label.as_str()).collect();
    assert_eq!(
        labels,
        [
            "/r_a",
            "/r_b",
            "/turbine_0/plant",
            "/turbine_1/plant",
            "/n_0",
            "/n_1"
        ]
    );
    let params = |i: usize| plan.processes[i].ros.as_ref().unwrap().params.clone();
    assert_eq!(
        params(1),
        vec![
            ("id".into(), ParamValue::Integer(2)),
            ("x".into(), ParamValue::Integer(7))
        ]
    );
    assert_eq!(params(3), vec![("gamma".into(), ParamValue::Double(0.99))]);
    // The arguments decide the iterations; an empty list none.
    let plan = load(&f, &[("gammas".into(), "0.9,0.8,0.7".into())], &no_share).unwrap();
    assert_eq!(plan.processes.len(), 2 + 3 + 2);
    let plan = load(&f, &[("robots".into(), "".into())], &no_share).unwrap();
    assert_eq!(plan.processes.len(), 2 + 2);

    // Mistakes are named.
    let bad = |body: &str| {
        let f = write(d.path(), "bad.launch.yaml", &format!("launch:\n{body}"));
        load(&f, &[], &no_share).unwrap_err().to_string()
    };
    let e = bad("- node: {pkg: p, exec: e, name: \"$(for-var name)\"}\n");
    assert!(
        e.contains("$(for-var name): no for_each variable `name` here"),
        "{e}"
    );
    let e = bad("- for: {name: i, len: many, children: []}\n");
    assert!(e.contains("len `many` is not a whole number"), "{e}");
    let e = bad("- for_each: {values: \"1.0;2.0\", children: []}\n");
    assert!(e.contains("for_each value `1.0`: a YAML mapping"), "{e}");
    let e = bad("- node: {pkg: p, exec: e, name: \"n_$(index j)\"}\n");
    assert!(e.contains("not inside a `for` loop named `j`"), "{e}");
}

#[test]
fn a_keystore_gives_every_ros_process_its_enclave() {
    let d = tempfile::tempdir().unwrap();
    let f = write(d.path(), "c.launch.yaml", CONTAINER);
    let mut plan = load(&f, &[], &no_share).unwrap();
    let used = plan.use_keystore(Path::new("/ks"));
    assert_eq!(
        used,
        vec![EnclaveUse {
            label: "/gamma_0_9_container".into(),
            enclave: "/gamma_0_9_container".into(),
            executable: "turbine_container".into(),
            plugins: vec![
                "turbine_nodes::RegimeController".into(),
                "turbine_nodes::GeneratorPlant".into()
            ],
        }]
    );
    let c = &plan.processes[0];
    // The container's own arguments carry the enclave (one participant for its nodes).
    assert!(
        c.ros_arguments(None)
            .join(" ")
            .ends_with("-r __node:=gamma_0_9_container -e /gamma_0_9_container")
    );
    assert!(
        c.env
            .contains(&("ROS_SECURITY_KEYSTORE".into(), "/ks".into()))
    );
    assert!(
        c.env
            .contains(&("ROS_SECURITY_STRATEGY".into(), "Enforce".into()))
    );
    assert!(
        c.env
            .contains(&("ROS_SECURITY_ENABLE".into(), "true".into()))
    );

    // A named node in a namespace, an unnamed one, one with its own `-e`, a plain command.
    let f = write(
        d.path(),
        "n.launch.yaml",
        r#"
launch:
- node: {pkg: turbine_nodes, exec: generator_plant, namespace: turbine}
- node: {pkg: turbine_nodes, exec: regime_controller, name: ctl, namespace: /t/}
- node: {pkg: turbine_nodes, exec: wind_replay, ros_args: "-e /shared"}
- executable: {cmd: "true", name: plain}
"#,
    );
    let mut plan = load(&f, &[], &no_share).unwrap();
    let enclaves: Vec<String> = plan
        .use_keystore(Path::new("/ks"))
        .into_iter()
        .map(|u| u.enclave)
        .collect();
    assert_eq!(enclaves, ["/turbine/generator_plant", "/t/ctl", "/shared"]);
    assert_eq!(
        plan.processes[2].ros_arguments(None).join(" "),
        "--ros-args -e /shared"
    );
    assert!(plan.processes[3].env.is_empty());
}
