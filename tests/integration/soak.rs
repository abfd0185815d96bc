//! Soak: consecutive month-long recorded paper studies, steady-state and dynamic alternating.
//! Every run's bag holds every sample exactly once (the foreign readers' counts, our report of
//! the bag equal to the live one), no process or temporary file outlives a run, and each node's
//! peak memory stays flat (within 10 %) from the first run of a method to its last.
//!
//! `TURBINE_SOAK_RUNS` runs (default 2, as CI runs it; `scripts/soak` runs 20 with the release
//! build and keeps the table in `target/soak.txt`). ROS domain 45.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};
use turbine_tests::BoundedOutput;

use serde_json::Value;
use turbine_tests::{
    KillOnDrop, assert_same_study, command, drain_output, finish_drained, head_of, launch_file,
    processes_with_env, python_readers,
};

const WIND: &str = "la_haute_borne_R80711_2014_10min.csv";
const MONTH: u64 = 4464;
const DOMAIN: u32 = 45;

/// Peak memory per process label, from the `peak memory (VmHWM): X MiB` line each node prints
/// at its end (forwarded by the launcher as `[label] …`).
fn peaks(text: &str) -> BTreeMap<String, f64> {
    text.lines()
        .filter_map(|l| {
            let (label, rest) = l.strip_prefix('[')?.split_once("] ")?;
            let mib = rest
                .strip_prefix("peak memory (VmHWM): ")?
                .strip_suffix(" MiB")?
                .parse()
                .ok()?;
            Some((label.to_string(), mib))
        })
        .collect()
}

fn report_of(bag: &Path) -> Value {
    let json = bag.with_extension("json");
    let o = command("turbine")
        .arg("report")
        .arg(bag)
        .arg("--quiet")
        .arg("--json")
        .arg(&json)
        .bounded_output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap()
}

/// Every sample exactly once in the bag, as readers nobody here wrote count them.
fn assert_every_sample_once(bag: &Path) {
    let readers = python_readers(bag);
    for reader in ["rosbags", "mcap"] {
        let r = &readers[reader];
        assert_eq!(r["wind"][0], MONTH, "{reader}: wind samples");
        assert_eq!(
            r["wind"][1],
            MONTH * (MONTH - 1) / 2,
            "{reader}: wind 0..{MONTH}"
        );
        for ns in ["/gamma_1_0", "/gamma_0_9", "/gamma_0_8", "/gamma_0_7"] {
            assert_eq!(
                r["counts"][format!("{ns}/sample_energy")],
                MONTH,
                "{reader}: {ns}/sample_energy"
            );
        }
    }
}

#[test]
fn consecutive_recorded_studies_lose_nothing_and_leak_nothing() {
    let runs: usize = std::env::var("TURBINE_SOAK_RUNS")
        .ok()
        .map(|v| v.parse().expect("TURBINE_SOAK_RUNS: a number"))
        .unwrap_or(2);
    let dir = tempfile::tempdir().unwrap();
    let wind = head_of(WIND, MONTH as usize, dir.path());
    let tmp = dir.path().join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    let mut table: Vec<(String, f64, BTreeMap<String, f64>)> = Vec::new();
    println!(
        "soak: {runs} month-long recorded studies (run, method, wall s, peak MiB per process)"
    );
    for run in 0..runs {
        let method = if run % 2 == 0 {
            "steady-state"
        } else {
            "dynamic"
        };
        let bag = dir.path().join(format!("bag_{run}"));
        let live = dir.path().join(format!("live_{run}.json"));
        let started = Instant::now();
        let mut launch = KillOnDrop(
            command("turbine")
                .arg("launch")
                .arg(launch_file("paper_study.launch.yaml"))
                .arg(format!("wind:={}", wind.display()))
                .arg(format!("method:={method}"))
                .arg(format!("record:={}", bag.display()))
                .arg(format!("report:={}", live.display()))
                .arg("monitor:=false")
                .arg("--quiet")
                .env("ROS_DOMAIN_ID", DOMAIN.to_string())
                .env("TMPDIR", &tmp)
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap(),
        );
        let drained = drain_output(&mut launch.0);
        let (status, out, err) = finish_drained(&mut launch.0, drained, Duration::from_secs(900));
        let text = format!("{out}{err}");
        let status =
            status.unwrap_or_else(|| panic!("run {run} ({method}): not within 15 min\n{text}"));
        assert!(status.success(), "run {run} ({method}): {status}\n{text}");
        let wall = started.elapsed().as_secs_f64();

        let live: Value = serde_json::from_str(&std::fs::read_to_string(&live).unwrap()).unwrap();
        assert_same_study(&live, &report_of(&bag));
        assert_every_sample_once(&bag);
        let left = processes_with_env("ROS_DOMAIN_ID", &DOMAIN.to_string());
        assert!(left.is_empty(), "run {run}: left running: {left:#?}");
        let files: Vec<_> = std::fs::read_dir(&tmp)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert!(
            files.is_empty(),
            "run {run}: temporary files left: {files:?}"
        );
        let peak = peaks(&text);
        assert!(
            peak.len() >= 6,
            "run {run}: peak memory of every process: {peak:?}\n{text}"
        );
        println!(
            "soak run {run:>2} {method:<12} {wall:>7.1} s  {}",
            peak.iter()
                .map(|(l, m)| format!("{l} {m:.1}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
        // The bags are checked: only their size would accumulate.
        std::fs::remove_dir_all(&bag).unwrap();
        table.push((method.to_string(), wall, peak));
    }
    // Flat memory: each process's peak in the last run of a method within 10 % of the first.
    for method in ["steady-state", "dynamic"] {
        let of: Vec<&BTreeMap<String, f64>> = table
            .iter()
            .filter(|r| r.0 == method)
            .map(|r| &r.2)
            .collect();
        let (Some(first), Some(last)) = (of.first(), of.last()) else {
            continue;
        };
        for (label, &m0) in first.iter() {
            let m1 = last[label];
            assert!(
                (m1 - m0).abs() <= 0.1 * m0,
                "{method}: {label} peaked at {m0:.1} MiB in the first run, {m1:.1} MiB in the last"
            );
        }
    }
}
