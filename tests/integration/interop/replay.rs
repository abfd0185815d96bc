//! Cyclone DDS replays the wind to the other nodes: faithfully, with a sample dropped, with a
//! sample repeated.

use super::*;

/// (b) Cyclone replays the wind; our controller, plant and accountant must give the in-process
/// study's result on the same 300 rows (4 of them missing). With `peer_first` the peer starts
/// alone and publishes its first window before any node exists (our readers must take it from
/// the foreign writer's TRANSIENT_LOCAL history); otherwise the nodes are up first and the
/// samples arrive live (or part each way, as discovery goes).
fn cyclone_replays_the_wind(domain: u16, method: &str, peer_first: bool) {
    let started = Instant::now();
    let (start, n) = (5200, 300);
    let py = python();
    let bins = bin_dir();
    assert!(py.exists() && bins.exists());
    let tmp = tempfile::tempdir().expect("a temp dir");
    let wind = write_rows(tmp.path(), start, n);
    let wind_s = wind.to_string_lossy().into_owned();
    let report = tmp.path().join("report.json");
    let inproc = tmp.path().join("in_process.json");

    // The nodes started here have no torque monitor: nor has the in-process study.
    let o = turbine_tests::turbine(&[
        "study",
        "--no-monitor",
        "--wind",
        &wind_s,
        "--gamma",
        "0.9",
        "--method",
        method,
        "--json",
        &inproc.to_string_lossy(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", turbine_tests::stderr(&o));

    let mut procs = Procs::new(tmp.path(), domain);
    let shared = [
        ("max_samples", n.to_string()),
        ("method", method.to_string()),
        ("wind_file", wind_s.clone()),
    ];
    let mut acc = shared.to_vec();
    acc.push(("report", report.to_string_lossy().into_owned()));
    let start_nodes = |procs: &mut Procs| {
        procs.node("energy_accountant", &acc);
        procs.node(
            "generator_plant",
            &[("method", method.to_string()), ("gamma", "0.9".into())],
        );
        procs.node("regime_controller", &[("method", method.to_string())]);
    };
    if !peer_first {
        start_nodes(&mut procs);
    }
    let mut peer = procs.peer(&[
        "replay".into(),
        "--csv".into(),
        wind_s,
        "--samples".into(),
        n.to_string(),
        "--window".into(),
        "16".into(),
    ]);
    peer.wait_until(&mut procs, "the peer to be ready", READY_TIMEOUT, |l| {
        l.iter().any(|l| l == "EVENT ready")
    });
    if peer_first {
        // The peer publishes its window right after `ready`; let it be history.
        peer.wait_until(&mut procs, "the first window", READY_TIMEOUT, |l| {
            l.iter().any(|l| l == "EVENT published 16")
        });
        start_nodes(&mut procs);
    }
    // Proof of the link both ways before the end: our readers took the foreign writer, the
    // accountant's progress reached the foreign reader.
    peer.wait_matched(&mut procs, &["rt/t/wind", "rt/t/study_progress"]);
    let st = procs.wait_exit("cyclone_peer", PEER_EXIT_TIMEOUT);
    let summary = peer.summary(&mut procs);
    if !st.success() {
        procs.fail(&format!(
            "the Cyclone replay failed ({st}): {}",
            serde_json::to_string_pretty(&summary).unwrap()
        ));
    }
    procs.wait_nodes(NODES_EXIT_TIMEOUT);
    assert_eq!(summary["published"], n);
    assert_eq!(summary["complete"], true);

    let nodes = read_json(&report);
    let expected = read_json(&inproc);
    assert_eq!(nodes["method"], method);
    assert_eq!(nodes["wind"]["samples"], n);
    assert_eq!(nodes["wind"]["missing"], 4);
    assert_json_close(&nodes, &expected, 1e-9, "report");
    eprintln!(
        "replay ({method}): {n} samples in {:.1} s (peer {} s), {} Wh",
        started.elapsed().as_secs_f64(),
        summary["wall_s"],
        nodes["results"][0]["energy_wh"]
    );
}

#[test]
fn cyclone_replays_the_wind_steady_state() {
    cyclone_replays_the_wind(62, "steady-state", true);
}

#[test]
fn cyclone_replays_the_wind_dynamic() {
    cyclone_replays_the_wind(63, "dynamic", false);
}

/// (c) Cyclone replays 100 rows (steady-state) with one wind sample dropped (`--drop`) or
/// published twice (`--repeat`): the plant and the controller must stop within seconds with exit
/// code 1, naming the sample (`wind sample {got} arrived where {want} was expected`); the
/// accountant, short of that sample's energy, must go on waiting and write no report. The peer
/// itself ends once every wind reader has left (exit 0), or fails if the study completes anyway.
fn cyclone_replay_fault(domain: u16, fault: &str, seq: u64, got: u64, want: u64) {
    let started = Instant::now();
    let (start, n, method) = (5200, 100, "steady-state");
    let py = python();
    let bins = bin_dir();
    assert!(py.exists() && bins.exists());
    let tmp = tempfile::tempdir().expect("a temp dir");
    let wind = write_rows(tmp.path(), start, n);
    let wind_s = wind.to_string_lossy().into_owned();
    let report = tmp.path().join("report.json");

    let mut procs = Procs::new(tmp.path(), domain);
    let mut acc = vec![
        ("max_samples", n.to_string()),
        ("method", method.to_string()),
        ("wind_file", wind_s.clone()),
    ];
    acc.push(("report", report.to_string_lossy().into_owned()));
    procs.node("energy_accountant", &acc);
    procs.node(
        "generator_plant",
        &[("method", method.to_string()), ("gamma", "0.9".into())],
    );
    procs.node("regime_controller", &[("method", method.to_string())]);
    let mut peer = procs.peer(&[
        "replay".into(),
        "--csv".into(),
        wind_s,
        "--samples".into(),
        n.to_string(),
        "--window".into(),
        "16".into(),
        fault.into(),
        seq.to_string(),
    ]);
    // The peer's word for the fault, in its events and its summary.
    let kind = if fault == "--drop" {
        "dropped"
    } else {
        "repeated"
    };
    let event = format!("EVENT {kind} {seq}");
    let failing = ["generator_plant", "regime_controller"];
    let deadline = Instant::now() + READY_TIMEOUT + MATCH_TIMEOUT + FAULT_TIMEOUT;
    let mut fault_at: Option<Instant> = None;
    let mut exits: Vec<(&str, ExitStatus, Duration)> = Vec::new();
    while exits.len() < failing.len() {
        if fault_at.is_none() && peer.drain().contains(&event) {
            fault_at = Some(Instant::now());
        }
        for name in failing {
            if exits.iter().all(|(n, _, _)| *n != name)
                && let Some(st) = procs.status(name)
            {
                let Some(t) = fault_at else {
                    procs.fail(&format!("{name} exited ({st}) before `{event}`"));
                };
                exits.push((name, st, t.elapsed()));
            }
        }
        if let Some(st) = procs.status("energy_accountant") {
            procs.fail(&format!("the accountant exited ({st}) instead of waiting"));
        }
        if let Some(st) = procs.status("cyclone_peer").filter(|st| !st.success()) {
            procs.fail(&format!("the peer failed ({st}) before the nodes stopped"));
        }
        let now = Instant::now();
        if now > deadline || fault_at.is_some_and(|t| now > t + FAULT_TIMEOUT) {
            procs.fail(&format!(
                "{fault} {seq}: after {:?}, only {:?} of {failing:?} stopped; peer said:\n{}",
                fault_at.map(|t| t.elapsed()),
                exits.iter().map(|e| e.0).collect::<Vec<_>>(),
                peer.lines.join("\n")
            ));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let message = format!("wind sample {got} arrived where {want} was expected");
    for (name, st, _) in &exits {
        if st.code() != Some(1) {
            procs.fail(&format!("{name} exited with {st}, expected code 1"));
        }
        let log = std::fs::read_to_string(procs.log_path(name)).unwrap_or_default();
        if !log.contains(&message) {
            procs.fail(&format!("{name}'s stderr does not say `{message}`"));
        }
    }
    // The accountant has booked the samples before the fault and waits for the next one.
    std::thread::sleep(STUCK_FOR);
    if let Some(st) = procs.status("energy_accountant") {
        procs.fail(&format!("the accountant exited ({st}) instead of waiting"));
    }
    procs.kill("energy_accountant");
    assert!(
        !report.exists(),
        "the accountant wrote a report although sample {seq} was {kind}"
    );
    let acc_log = std::fs::read_to_string(procs.log_path("energy_accountant")).unwrap_or_default();
    assert!(
        !acc_log.contains("error"),
        "the accountant reported an error:\n{acc_log}"
    );

    let st = procs.wait_exit_watching("cyclone_peer", FAULT_TIMEOUT, false);
    let summary = peer.summary(&mut procs);
    if !st.success() {
        procs.fail(&format!(
            "the Cyclone replay failed ({st}): {}",
            serde_json::to_string_pretty(&summary).unwrap()
        ));
    }
    assert_eq!(summary["complete"], false);
    assert_eq!(summary["readers_left"], true);
    assert_eq!(summary[kind], serde_json::json!([seq]));
    assert!(num(&summary["published"]) > (seq + 1) as f64, "{summary}");
    let secs = |name: &str| {
        exits
            .iter()
            .find(|e| e.0 == name)
            .map_or(f64::NAN, |e| e.2.as_secs_f64())
    };
    eprintln!(
        "{fault} {seq}: plant stopped {:.3} s and controller {:.3} s after the fault; peer \
         published {}, accounted {}; {:.1} s in all",
        secs("generator_plant"),
        secs("regime_controller"),
        summary["published"],
        summary["samples_done"],
        started.elapsed().as_secs_f64()
    );
}

#[test]
fn cyclone_drops_a_wind_sample() {
    cyclone_replay_fault(64, "--drop", 40, 41, 40);
}

#[test]
fn cyclone_repeats_a_wind_sample() {
    cyclone_replay_fault(65, "--repeat", 40, 40, 41);
}
