//! Cyclone DDS observes the node set: every topic of the four nodes, and the ROS graph.

use super::*;

/// (a) Our four nodes, watched by Cyclone on every topic over 500 rows (including 4 missing
/// ones and regimes II and III), steady-state.
#[test]
fn cyclone_observes_the_four_nodes() {
    let started = Instant::now();
    let (domain, start, n, method) = (61, 5000, 500, "steady-state");
    let py = python();
    let bins = bin_dir();
    assert!(py.exists() && bins.exists());
    let tmp = tempfile::tempdir().expect("a temp dir");
    let wind = write_rows(tmp.path(), start, n);
    let report = tmp.path().join("report.json");
    let mut procs = Procs::new(tmp.path(), domain);
    let wind_s = wind.to_string_lossy().into_owned();
    let shared = [
        ("max_samples", n.to_string()),
        ("method", method.to_string()),
        ("wind_file", wind_s.clone()),
    ];

    let mut peer = procs.peer(&[
        "observe".into(),
        "--csv".into(),
        wind_s.clone(),
        "--samples".into(),
        n.to_string(),
        "--method".into(),
        method.into(),
    ]);
    peer.wait_until(&mut procs, "the peer to be ready", READY_TIMEOUT, |l| {
        l.iter().any(|l| l == "EVENT ready")
    });
    // The nodes are started one by one, each once the peer has matched the previous one's
    // writers: the volatile /clock and the bounded TRANSIENT_LOCAL histories (KEEP_LAST 48) mean
    // that a sample published before the match may never reach the peer.
    procs.node("wind_replay", &shared);
    peer.wait_matched(&mut procs, &["rt/t/wind", "rt/clock"]);
    procs.node("regime_controller", &[("method", method.to_string())]);
    procs.node(
        "generator_plant",
        &[("method", method.to_string()), ("gamma", "0.9".into())],
    );
    peer.wait_matched(
        &mut procs,
        &[
            "rt/t/generator_state",
            "rt/t/torque_command",
            "rt/t/sample_energy",
        ],
    );
    let mut acc = shared.to_vec();
    acc.push(("report", report.to_string_lossy().into_owned()));
    procs.node("energy_accountant", &acc);

    let st = procs.wait_exit("cyclone_peer", PEER_EXIT_TIMEOUT);
    let summary = peer.summary(&mut procs);
    if !st.success() {
        procs.fail(&format!(
            "the Cyclone observer failed ({st}): {}",
            serde_json::to_string_pretty(&summary["errors"]).unwrap()
        ));
    }
    procs.wait_nodes(NODES_EXIT_TIMEOUT);

    assert_eq!(summary["wind_unique"], n);
    assert_eq!(summary["sample_energies"], n);
    assert_eq!(summary["valid"], 496);
    // Steady-state without a monitor: each valid sample's starting state only.
    assert_eq!(summary["states"], 496);
    assert_eq!(summary["commands"], 496);
    assert_eq!(summary["complete"], true);
    let r = read_json(&report);
    assert_eq!(r["wind"]["samples"], n);
    let res = &r["results"][0];
    assert_eq!(num(&res["gamma"]), 0.9);
    let seen = num(&summary["energy_wh"]);
    assert!(
        close(seen, num(&res["energy_wh"]), 1e-12),
        "observed {seen} Wh, report {}",
        res["energy_wh"]
    );
    let by: Vec<f64> = ["I", "II", "III", "IV"]
        .iter()
        .map(|k| num(&res["energy_by_regime_wh"][k]))
        .collect();
    for (i, b) in by.iter().enumerate() {
        assert!(close(num(&summary["energy_by_regime_wh"][i]), *b, 1e-12));
    }
    eprintln!(
        "observe: {n} samples in {:.1} s (peer {} s): {}",
        started.elapsed().as_secs_f64(),
        summary["wall_s"],
        summary["received"]
    );
}

/// (d) The ROS graph as `ros2 node list` / `ros2 node info` and `/rosout` show it: Cyclone reads
/// `ros_discovery_info` (rmw_dds_common `ParticipantEntitiesInfo`, Jazzy's 16-byte Gid) and
/// `rt/rosout` (rcl_interfaces `Log`) while the four nodes run a 100-row study. Each node must
/// appear with namespace `/t` and its name, its participant's GUID as gid and at least one
/// writer gid, every writer the peer discovered on its topics (and `rosout`) listed among them;
/// each must log its start line at INFO (20) as logger `t.<name>`; each must leave the graph at
/// the end. The nodes start one at a time, the accountant first and the replay last, each once
/// the peer has its start line: nothing flows before the replay exists, and the node's
/// `/rosout` writer keeps rcl's history (KEEP_LAST 1000), so Cyclone gets the start line
/// whenever it matches.
#[test]
fn cyclone_sees_the_ros_graph() {
    let started = Instant::now();
    let (domain, start, n, method) = (66, 5000, 100, "steady-state");
    let py = python();
    let bins = bin_dir();
    assert!(py.exists() && bins.exists());
    let tmp = tempfile::tempdir().expect("a temp dir");
    let wind = write_rows(tmp.path(), start, n);
    let wind_s = wind.to_string_lossy().into_owned();
    let report = tmp.path().join("report.json");
    let mut procs = Procs::new(tmp.path(), domain);
    let shared = vec![
        ("max_samples", n.to_string()),
        ("method", method.to_string()),
        ("wind_file", wind_s.clone()),
    ];
    let mut acc = shared.clone();
    acc.push(("report", report.to_string_lossy().into_owned()));
    // (binary, parameters, start line)
    type NodeSpec<'a> = (&'a str, Vec<(&'a str, String)>, &'a str);
    let nodes: [NodeSpec; 4] = [
        ("energy_accountant", acc, "accounting "),
        (
            "generator_plant",
            vec![("method", method.to_string()), ("gamma", "0.9".into())],
            "plant ready",
        ),
        (
            "regime_controller",
            vec![("method", method.to_string())],
            "controller ready",
        ),
        ("wind_replay", shared, "replaying "),
    ];

    let mut peer = procs.peer(&["graph".into(), "--until-left".into()]);
    peer.wait_until(&mut procs, "the peer to be ready", READY_TIMEOUT, |l| {
        l.iter().any(|l| l == "EVENT ready")
    });
    for (bin, params, _) in &nodes {
        procs.node(bin, params);
        let event = format!("EVENT started {NS}/{bin}");
        peer.wait_until(
            &mut procs,
            &format!("{bin} in ros_discovery_info and its start line on /rosout"),
            MATCH_TIMEOUT,
            |l| l.contains(&event),
        );
    }
    let st = procs.wait_exit("cyclone_peer", PEER_EXIT_TIMEOUT);
    let summary = peer.summary(&mut procs);
    if !st.success() {
        procs.fail(&format!(
            "the Cyclone graph watcher failed ({st}): {}",
            serde_json::to_string_pretty(&summary).unwrap()
        ));
    }
    procs.wait_nodes(NODES_EXIT_TIMEOUT);
    assert_eq!(read_json(&report)["wind"]["samples"], n, "the study ran");

    let g = &summary["graph"];
    assert_eq!(g["gid_bytes"], 16, "Jazzy's Gid");
    let mut participants = Vec::new();
    let mut left = Vec::new();
    for (bin, _, line) in &nodes {
        let fq = format!("{NS}/{bin}");
        let node = &g["nodes"][&fq];
        assert!(node.is_object(), "{fq} not in the graph: {g}");
        assert_eq!(node["namespace"], NS, "{fq}");
        assert_eq!(node["name"], *bin, "{fq}");
        let p = node["participant"].as_str().unwrap_or_default();
        assert!(
            p.len() == 32 && p.ends_with("000001c1"),
            "{fq}: participant gid {p} is not a 16-byte participant GUID"
        );
        participants.push(p.to_string());
        assert!(num(&node["max_writers"]) >= 1.0, "{fq}: no writer gid");
        assert_eq!(
            node["logger"],
            format!("{}.{bin}", NS.trim_start_matches('/'))
        );
        assert_eq!(node["level"], 20, "{fq}: start line not at INFO");
        let got = node["start_line"].as_str().unwrap_or_default();
        assert!(got.starts_with(line), "{fq}: start line `{got}`");
        let how = node["left"].as_str().unwrap_or_default();
        assert!(
            how == "withdrawn" || how == "gone",
            "{fq} did not leave the graph: {node}"
        );
        left.push(format!("{bin} {how}"));
    }
    participants.sort();
    participants.dedup();
    assert_eq!(participants.len(), nodes.len(), "one participant per node");
    eprintln!(
        "graph: 4 nodes seen, logged and left in {:.1} s (peer {} s, {} ros_discovery_info \
         updates): {}",
        started.elapsed().as_secs_f64(),
        summary["wall_s"],
        g["updates"],
        left.join(", ")
    );
}
