//! Interrupts: SIGINT and SIGTERM to `turbine launch` and to `turbine record` during a recorded
//! study stop every node within 2 s and close a bag that `rosbags` and `mcap` read, holding what
//! was received, which `turbine report` names as an interrupted study; SIGKILL of the recorder
//! leaves a bag that `turbine bag reindex` makes readable again; SIGKILL of the launcher takes
//! its nodes with it. ROS domains 41–44.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use turbine_tests::BoundedOutput;

use turbine_tests::{
    KillOnDrop, command, head_of, launch_file, lines_of, processes_with_env, python_readers,
    send_signal, wait_for_line, wait_for_size, wait_timeout,
};

const WIND: &str = "la_haute_borne_R80711_2014_10min.csv";
/// A month of 10-min samples.
const MONTH: usize = 4464;
/// Bytes of MCAP file that prove the recorder has written its first chunk (768 KiB).
const FIRST_CHUNK: u64 = 800_000;

/// Message count per topic, as `turbine bag info` prints it from metadata.yaml.
fn metadata_counts(bag: &Path) -> BTreeMap<String, u64> {
    let o = command("turbine")
        .arg("bag")
        .arg("info")
        .arg(bag)
        .bounded_output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .filter_map(|l| {
            let l = l.trim().strip_prefix("Topic: ")?;
            let mut parts = l.split(" | ");
            let topic = parts.next()?.to_string();
            let count = parts
                .find_map(|p| p.strip_prefix("Count: "))?
                .parse()
                .ok()?;
            Some((topic, count))
        })
        .collect()
}

/// The closed bag holds what was received: both foreign readers decode every message, their
/// counts are the metadata's, and the wind samples are 0, 1, …, n−1 with 0 < n < MONTH.
/// Returns n.
fn assert_readable_prefix(bag: &Path) -> u64 {
    let readers = python_readers(bag);
    let meta = metadata_counts(bag);
    assert!(!meta.is_empty(), "no topic in {}", bag.display());
    for reader in ["rosbags", "mcap"] {
        let counts: BTreeMap<String, u64> = readers[reader]["counts"]
            .as_object()
            .unwrap()
            .iter()
            .map(|(k, v)| (k.clone(), v.as_u64().unwrap()))
            .collect();
        let nonzero: BTreeMap<String, u64> = meta
            .iter()
            .filter(|(_, n)| **n > 0)
            .map(|(k, n)| (k.clone(), *n))
            .collect();
        assert_eq!(
            counts,
            nonzero,
            "{reader} against metadata.yaml of {}",
            bag.display()
        );
    }
    let wind = &readers["rosbags"]["wind"];
    let n = wind[0].as_u64().unwrap();
    assert!(n > 0 && n < MONTH as u64, "{n} wind samples");
    assert_eq!(
        wind[1].as_u64().unwrap(),
        n * (n - 1) / 2,
        "wind samples 0..{n}"
    );
    n
}

/// `turbine report BAG` fails, naming the interruption `how`.
fn assert_report_says_interrupted(bag: &Path, how: &str) {
    let o = command("turbine")
        .arg("report")
        .arg(bag)
        .arg("--json")
        .arg(bag.with_extension("json"))
        .bounded_output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!(
            "the study was interrupted (the recording ended: {how}"
        )),
        "{err}"
    );
    assert!(
        !bag.with_extension("json").exists(),
        "no report of an incomplete study"
    );
}

/// No process of `domain` is left after `within`, and no file in `tmp`.
fn assert_nothing_left(domain: u32, tmp: Option<&Path>, within: Duration) {
    let deadline = Instant::now() + within;
    loop {
        let left = processes_with_env("ROS_DOMAIN_ID", &domain.to_string());
        if left.is_empty() {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "left running after {within:?}: {left:#?}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    if let Some(tmp) = tmp {
        let files: Vec<_> = std::fs::read_dir(tmp)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert!(files.is_empty(), "temporary files left: {files:?}");
    }
}

/// A paced month of the paper study (100 samples/s, so that it is still running when the test
/// interrupts it), its temporary files in `tmp`.
fn paced_study(wind: &Path, domain: u32, tmp: &Path, extra: &[String]) -> Command {
    let mut cmd = command("turbine");
    cmd.arg("launch")
        .arg(launch_file("paper_study.launch.yaml"))
        .arg(format!("wind:={}", wind.display()))
        .arg("speedup:=60000")
        .arg("monitor:=false")
        .args(extra)
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("TMPDIR", tmp)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    cmd
}

#[test]
fn signals_to_turbine_launch_stop_every_node_and_close_a_readable_bag() {
    let dir = tempfile::tempdir().unwrap();
    let wind = head_of(WIND, MONTH, dir.path());
    for (signal, domain) in [("INT", 41), ("TERM", 42), ("KILL", 44)] {
        let tmp = dir.path().join(format!("tmp_{signal}"));
        std::fs::create_dir(&tmp).unwrap();
        let bag = dir.path().join(format!("bag_{signal}"));
        let mut launch = KillOnDrop(
            paced_study(&wind, domain, &tmp, &[format!("record:={}", bag.display())])
                .spawn()
                .unwrap(),
        );
        let lines = lines_of(&mut launch.0);
        let file = bag.join(format!("bag_{signal}_0.mcap"));
        wait_for_size(&file, FIRST_CHUNK, Duration::from_secs(60));
        let sent = Instant::now();
        send_signal(launch.0.id(), signal);
        let status = wait_timeout(&mut launch.0, Duration::from_secs(5))
            .unwrap_or_else(|| panic!("SIG{signal}: turbine launch still runs after 5 s"));
        assert!(!status.success(), "an interrupted launch fails");
        if signal == "KILL" {
            // The launcher had no say: its nodes get SIGTERM from the kernel as it dies (the
            // recorder finishes its bag); its parameter files stay behind.
            assert_nothing_left(domain, None, Duration::from_secs(2));
            assert_readable_prefix(&bag);
            assert_report_says_interrupted(&bag, "interrupted by SIGTERM");
            continue;
        }
        let took = sent.elapsed();
        let mut seen = Vec::new();
        wait_for_line(
            &lines,
            &mut seen,
            "every process stopped",
            Duration::from_secs(2),
        );
        let text = seen.join("\n");
        assert!(
            took < Duration::from_millis(2500) && !text.contains("did not stop within"),
            "SIG{signal}: stopped in {took:?}: {text}"
        );
        // Its own account: every node exited within 2 s of the launcher's SIGINT.
        let stopped: f64 = text
            .split("every process stopped (")
            .nth(1)
            .and_then(|s| s.split(' ').next())
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| panic!("{text}"));
        assert!(stopped < 2.0, "SIG{signal}: {stopped} s: {text}");
        assert_nothing_left(domain, Some(&tmp), Duration::from_millis(200));
        assert!(bag.join("metadata.yaml").exists());
        assert_readable_prefix(&bag);
        assert_report_says_interrupted(&bag, "interrupted by SIGINT");
    }
}

#[test]
fn signals_to_turbine_record_close_the_bag_and_reindex_repairs_a_killed_one() {
    let dir = tempfile::tempdir().unwrap();
    let wind = head_of(WIND, MONTH, dir.path());
    let domain = 43;
    let tmp = dir.path().join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    // Three recorders of one study: stopped by SIGINT, by SIGTERM, and killed.
    let mut recorders: Vec<(&str, std::path::PathBuf, KillOnDrop)> = ["INT", "TERM", "KILL"]
        .into_iter()
        .map(|signal| {
            let bag = dir.path().join(format!("rec_{signal}"));
            let child = command("turbine")
                .args(["record", "--all", "-o"])
                .arg(&bag)
                .env("ROS_DOMAIN_ID", domain.to_string())
                .env("TMPDIR", &tmp)
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap();
            (signal, bag, KillOnDrop(child))
        })
        .collect();
    // Let the recorders discover the graph before the study starts, so each bag starts at the
    // first sample.
    std::thread::sleep(Duration::from_secs(2));
    let mut study = KillOnDrop(paced_study(&wind, domain, &tmp, &[]).spawn().unwrap());
    let _study_lines = lines_of(&mut study.0);
    for (signal, bag, _) in &recorders {
        let file = bag.join(format!("rec_{signal}_0.mcap"));
        wait_for_size(&file, FIRST_CHUNK, Duration::from_secs(60));
    }
    let sent = Instant::now();
    for (signal, _, r) in &recorders {
        send_signal(r.0.id(), signal);
    }
    // When each one exited, measured before any of them is checked.
    let mut exits = Vec::new();
    for (signal, _, r) in &mut recorders {
        let status = wait_timeout(&mut r.0, Duration::from_secs(5))
            .unwrap_or_else(|| panic!("SIG{signal}: turbine record still runs after 5 s"));
        exits.push((status, sent.elapsed()));
    }
    let mut recovered = Vec::new();
    for ((signal, bag, r), (status, took)) in recorders.iter_mut().zip(exits) {
        let mut err = String::new();
        std::io::Read::read_to_string(&mut r.0.stderr.take().unwrap(), &mut err).unwrap();
        if *signal == "KILL" {
            // Cut off: named as such, then repaired.
            let o = command("turbine")
                .arg("report")
                .arg(&*bag)
                .bounded_output()
                .unwrap();
            let e = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(1), "{e}");
            assert!(e.contains("its recording was interrupted"), "{e}");
            let o = command("turbine")
                .args(["bag", "reindex"])
                .arg(&*bag)
                .bounded_output()
                .unwrap();
            let out = String::from_utf8_lossy(&o.stdout);
            assert!(
                o.status.success(),
                "{out}{}",
                String::from_utf8_lossy(&o.stderr)
            );
            assert!(out.contains("had no summary; rewritten"), "{out}");
            recovered.push(assert_readable_prefix(bag));
            assert_report_says_interrupted(bag, "cut off before the recorder finished the bag");
        } else {
            // Like `ros2 bag record`: a recording stopped by a signal is a success.
            assert!(status.success(), "SIG{signal}: {err}");
            assert!(took < Duration::from_secs(2), "SIG{signal}: {took:?}");
            assert!(err.contains("finished:"), "{err}");
            recovered.push(assert_readable_prefix(bag));
            assert_report_says_interrupted(bag, &format!("interrupted by SIG{signal}"));
        }
    }
    // The killed recorder lost at most the chunk it was filling.
    assert!(recovered[2] > 0, "{recovered:?}");
    send_signal(study.0.id(), "INT");
    assert!(wait_timeout(&mut study.0, Duration::from_secs(5)).is_some());
    assert_nothing_left(domain, Some(&tmp), Duration::from_millis(500));
}
