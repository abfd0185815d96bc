//! DDS Security as SROS2 sets it up: a keystore and enclaves from `turbine security`, the
//! `ROS_SECURITY_*` environment, a secured publisher that only secured participants see,
//! Enforce refusing a participant without its enclave, per-node permissions, and a secured
//! lockstep study (`turbine launch … keystore:=DIR`) that equals the unsecured one while
//! participants without certificates get nothing of it and reach none of its nodes. ROS
//! domains 57–59, one per test that starts nodes.
//!
//! The tests under `cfg(feature = "security")` need the binaries built with DDS Security (feature
//! `turbine/security`): `scripts/test-security` runs them. The others run in every build.

use std::path::Path;
#[cfg(feature = "security")]
use std::process::Stdio;
#[cfg(feature = "security")]
use std::time::Duration;
use turbine_tests::BoundedOutput;

#[cfg(feature = "security")]
use turbine_tests::{
    CyclonePeer, KillOnDrop, assert_results_match, launch_file, stdout, wait_timeout,
};
use turbine_tests::{command, stderr, turbine};

const DOMAIN: &str = "57";
/// The secured study's own domain: `cargo test` runs this file's tests side by side.
#[cfg(feature = "security")]
const STUDY_DOMAIN: &str = "58";
/// The secured paper study's own domain.
#[cfg(feature = "security")]
const PAPER_DOMAIN: &str = "59";

fn secured(bin: &str, keystore: &Path) -> std::process::Command {
    let mut c = command(bin);
    c.env("ROS_DOMAIN_ID", DOMAIN)
        .env("ROS_SECURITY_ENABLE", "true")
        .env("ROS_SECURITY_STRATEGY", "Enforce")
        .env("ROS_SECURITY_KEYSTORE", keystore);
    c
}

#[cfg(feature = "security")]
#[test]
fn a_secured_publisher_is_seen_by_its_keystore_only() {
    let dir = tempfile::tempdir().unwrap();
    let ks = dir.path().join("keystore");
    let ks_arg = ks.to_str().unwrap();
    let o = turbine(&["security", "create-keystore", ks_arg]);
    assert!(o.status.success(), "{}", stderr(&o));
    for enclave in ["/wind_replay", "/echo"] {
        let o = turbine(&["security", "create-enclave", ks_arg, enclave]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    // The SROS2 layout.
    for f in [
        "public/ca.cert.pem",
        "private/ca.key.pem",
        "enclaves/governance.p7s",
        "enclaves/wind_replay/permissions.p7s",
        "enclaves/echo/cert.pem",
    ] {
        assert!(ks.join(f).is_file(), "{f}");
    }

    // A secured replay (paced, so that it lasts) with its enclave from `-e`.
    let replay = secured("wind_replay", &ks)
        .args(["--ros-args", "-e", "/wind_replay"])
        .args(["-p", "max_samples:=200", "-p", "speedup:=6000"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut replay = KillOnDrop(replay);
    let echo = |c: &mut std::process::Command| {
        c.args(["echo", "/wind", "--count", "2", "--timeout", "10"])
            .bounded_output()
            .unwrap()
    };
    // A participant of the same keystore receives the wind...
    let o = echo(secured("turbine", &ks).env("ROS_SECURITY_ENCLAVE_OVERRIDE", "/echo"));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stdout(&o).matches("sequence:").count(), 2, "{}", stdout(&o));
    // ...one without security does not even see the topic.
    let o = echo(command("turbine").env("ROS_DOMAIN_ID", DOMAIN));
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    assert!(stderr(&o).contains("no publisher found"), "{}", stderr(&o));
    // Without an accountant the replay would wait for the study's end: it is stopped here.
    assert!(
        wait_timeout(&mut replay.0, Duration::from_millis(10)).is_none(),
        "the replay ran all along"
    );
    drop(replay);

    // Enforce: a node without its enclave refuses to start, naming the missing file.
    let o = secured("generator_plant", &ks)
        .args(["--ros-args", "-e", "/turbine/generator_plant"])
        .bounded_output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("enclave `/turbine/generator_plant` is incomplete")
            && e.contains("enclaves/turbine/generator_plant/identity_ca.cert.pem")
            && e.contains("turbine security create-enclave"),
        "{e}"
    );
    // Permissive runs unsecured and says so.
    let o = secured("turbine", &ks)
        .env("ROS_SECURITY_STRATEGY", "Permissive")
        .args(["echo", "/nothing", "--timeout", "1"])
        .bounded_output()
        .unwrap();
    assert!(stderr(&o).contains("running unsecured"), "{}", stderr(&o));
}

#[test]
fn bad_security_settings_are_named() {
    let cases: [(&[(&str, &str)], &str); 3] = [
        (
            &[("ROS_SECURITY_ENABLE", "yes")],
            "ROS_SECURITY_ENABLE=`yes`",
        ),
        (
            &[
                ("ROS_SECURITY_ENABLE", "true"),
                ("ROS_SECURITY_STRATEGY", "strict"),
            ],
            "ROS_SECURITY_STRATEGY=`strict`",
        ),
        (
            &[
                ("ROS_SECURITY_ENABLE", "true"),
                ("ROS_SECURITY_STRATEGY", "Enforce"),
            ],
            "needs ROS_SECURITY_KEYSTORE",
        ),
    ];
    for (vars, expected) in cases {
        let o = command("wind_replay")
            .envs(vars.iter().copied())
            .env("ROS_DOMAIN_ID", DOMAIN)
            .env_remove("ROS_SECURITY_KEYSTORE")
            .bounded_output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{vars:?}");
        assert!(stderr(&o).contains(expected), "{vars:?}: {}", stderr(&o));
    }
}

/// A build without DDS Security refuses to run a participant that is asked to be secured.
#[cfg(not(feature = "security"))]
#[test]
fn a_build_without_security_refuses_security_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let enclave = dir.path().join("enclaves/wind_replay");
    std::fs::create_dir_all(&enclave).unwrap();
    for f in [
        "identity_ca.cert.pem",
        "cert.pem",
        "key.pem",
        "permissions_ca.cert.pem",
        "governance.p7s",
        "permissions.p7s",
    ] {
        std::fs::write(enclave.join(f), "").unwrap();
    }
    let o = secured("wind_replay", dir.path())
        .args(["--ros-args", "-e", "/wind_replay"])
        .bounded_output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("this build has no DDS Security"),
        "{}",
        stderr(&o)
    );
    let o = turbine(&[
        "security",
        "create-keystore",
        dir.path().join("ks").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("this build has no DDS Security"),
        "{}",
        stderr(&o)
    );
    // A secured launch is refused before anything starts.
    let launch_file = turbine_tests::launch_file("turbine.launch.yaml");
    let keystore = format!("keystore:={}", dir.path().display());
    let o = turbine(&["launch", &launch_file, &keystore]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("keystore:=") && e.contains("this build has no DDS Security"),
        "{e}"
    );
    assert!(!e.contains("[launch] started"), "{e}");
}

#[cfg(feature = "security")]
#[test]
fn the_keystore_tools_name_their_misuse() {
    let dir = tempfile::tempdir().unwrap();
    let ks = dir.path().join("ks");
    let o = turbine(&["security", "create-enclave", ks.to_str().unwrap(), "/a"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("is not a keystore"), "{}", stderr(&o));
    assert!(
        turbine(&["security", "create-keystore", ks.to_str().unwrap()])
            .status
            .success()
    );
    let o = turbine(&["security", "create-keystore", ks.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("already holds a keystore"),
        "{}",
        stderr(&o)
    );
    let o = turbine(&["security", "create-enclave", ks.to_str().unwrap(), "a/../b"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("must be an absolute name"),
        "{}",
        stderr(&o)
    );
}

/// A keystore in `dir/keystore` made by `turbine security create-keystore`, with the enclaves
/// `turbine launch FILE keystore:=DIR` asks for: it names `expected` missing enclaves, each with
/// the command that creates it; running those commands makes the keystore complete.
#[cfg(feature = "security")]
fn keystore_for_launch(dir: &Path, file: &str, expected: usize) -> std::path::PathBuf {
    let keystore = dir.join("keystore");
    let o = turbine(&["security", "create-keystore", keystore.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = command("turbine")
        .arg("launch")
        .arg(launch_file(file))
        .arg(format!("keystore:={}", keystore.display()))
        .env("ROS_DOMAIN_ID", DOMAIN)
        .bounded_output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    let e = stderr(&o);
    assert!(
        e.contains(&format!(
            "{expected} of the launch's enclaves are missing or incomplete"
        )),
        "{e}"
    );
    let commands: Vec<Vec<&str>> = e
        .lines()
        .map(str::trim)
        .filter(|l| l.starts_with("turbine security create-enclave"))
        .map(|l| {
            l.split_whitespace()
                .skip(1)
                .take_while(|w| *w != "#")
                .collect()
        })
        .collect();
    assert_eq!(commands.len(), expected, "{e}");
    for argv in commands {
        let o = turbine(&argv);
        assert!(o.status.success(), "{argv:?}: {}", stderr(&o));
    }
    keystore
}

#[cfg(feature = "security")]
#[test]
fn a_secured_study_equals_the_unsecured_one_and_strangers_get_nothing_of_it() {
    let dir = tempfile::tempdir().unwrap();
    let ks = keystore_for_launch(dir.path(), "turbine.launch.yaml", 5);
    // Every node gets its enclave and the security environment.
    let keystore = format!("keystore:={}", ks.display());
    let o = turbine(&[
        "launch",
        "--dry-run",
        &launch_file("turbine.launch.yaml"),
        &keystore,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let plan = stdout(&o);
    for node in [
        "wind_replay",
        "regime_controller",
        "generator_plant",
        "torque_monitor",
        "energy_accountant",
    ] {
        assert!(plan.contains(&format!("-e /turbine/{node}\n")), "{plan}");
    }
    assert_eq!(
        plan.matches(&format!(
            "ROS_SECURITY_KEYSTORE={} ROS_SECURITY_ENABLE=true ROS_SECURITY_STRATEGY=Enforce",
            ks.display()
        ))
        .count(),
        5,
        "{plan}"
    );

    // Exact permissions. With the plant's enclave a controller may not even read the state
    // (the plant publishes it); with the recorder's (it reads every topic) it reads all it
    // needs and is refused exactly its torque command writer.
    let o = turbine(&[
        "security",
        "create-enclave",
        ks.to_str().unwrap(),
        "/turbine/bag_recorder",
    ]);
    assert!(
        stdout(&o).contains("the topics of bag_recorder"),
        "{}",
        stdout(&o)
    );
    for (enclave, refused) in [
        (
            "/turbine/generator_plant",
            "create a DataReader to topic rt/turbine/generator_state",
        ),
        (
            "/turbine/bag_recorder",
            "create a DataWriter to topic rt/turbine/torque_command",
        ),
    ] {
        let o = secured("regime_controller", &ks)
            .args(["--ros-args", "-r", "__ns:=/turbine", "-e", enclave])
            .bounded_output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{enclave}");
        let e = stderr(&o);
        assert!(
            e.contains(&format!(
                "not allowed by security: Not allowed to {refused}"
            )),
            "{enclave}: {e}"
        );
    }

    // Strangers without certificates: the Cyclone DDS peer, publishing undecodable samples at
    // 50 Hz on wind, generator_state and torque_command (an unsecured study drops and counts
    // them: hostile.rs), and our own `turbine echo` of the plant's sample_energy.
    let mut peer = CyclonePeer::start(
        STUDY_DOMAIN,
        &[
            "garbage",
            "--ns",
            "/turbine",
            "--rate",
            "50",
            "--timeout",
            "120",
        ],
    );
    // A second Cyclone peer reads every topic of the study (the `observe` mode of the interop
    // tests) until its timeout, well after the study's end.
    let samples = 288;
    let wind = turbine_tests::data_file("la_haute_borne_R80711_2014_10min.csv");
    let mut observer = CyclonePeer::start(
        STUDY_DOMAIN,
        &[
            "observe",
            "--csv",
            wind.to_str().unwrap(),
            "--samples",
            &samples.to_string(),
            "--ns",
            "/turbine",
            "--method",
            "dynamic",
            "--timeout",
            "30",
        ],
    );
    let echo = std::thread::spawn(|| {
        // Once the study runs (its nodes start within about 2 s).
        std::thread::sleep(Duration::from_secs(2));
        command("turbine")
            .args([
                "echo",
                "/turbine/sample_energy",
                "--count",
                "1",
                "--timeout",
                "5",
            ])
            .env("ROS_DOMAIN_ID", STUDY_DOMAIN)
            .bounded_output()
            .unwrap()
    });

    let r = crate::nodes::launch(
        "turbine.launch.yaml",
        STUDY_DOMAIN.parse().unwrap(),
        &[
            format!("max_samples:={samples}"),
            "gamma:=0.9".into(),
            "method:=dynamic".into(),
            format!("keystore:={}", ks.display()),
        ],
        Duration::from_secs(300),
    );
    crate::nodes::check_execution(&r, 1, "in-process");
    let expected = crate::nodes::in_process(samples, &["--gamma", "0.9", "--method", "dynamic"]);
    assert_results_match(&r, &expected, 1e-9);
    // Nothing the peer sent reached a node: no undecodable sample was counted anywhere.
    let undecodable = &r["execution"]["undecodable"];
    assert!(
        undecodable.as_array().is_none_or(|a| a.is_empty()),
        "the stranger's samples reached the study: {undecodable}"
    );
    // The echo found no writer of the plant's energy samples.
    let o = echo.join().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    assert!(stdout(&o).is_empty(), "{}", stdout(&o));
    assert!(stderr(&o).contains("no publisher found"), "{}", stderr(&o));
    // The peer's writers never matched a reader of the study.
    peer.lines.extend(peer.rx.try_iter());
    let matched: Vec<&String> = peer
        .lines
        .iter()
        .filter(|l| l.starts_with("EVENT matched") && !l.ends_with(" 0"))
        .collect();
    assert!(matched.is_empty(), "{matched:?}");
    // The observer timed out having received nothing on any topic.
    let status =
        wait_timeout(&mut observer.child.0, Duration::from_secs(60)).expect("the observer ends");
    while let Ok(l) = observer.rx.recv_timeout(Duration::from_millis(200)) {
        observer.lines.push(l);
    }
    let observer_lines = observer.lines;
    assert_eq!(status.code(), Some(3), "{observer_lines:#?}");
    let summary: serde_json::Value = observer_lines
        .iter()
        .find_map(|l| l.strip_prefix("SUMMARY "))
        .map(|j| serde_json::from_str(j).unwrap())
        .unwrap_or_else(|| panic!("no summary: {observer_lines:#?}"));
    let received = summary["received"].as_object().unwrap();
    assert!(
        received.values().all(|n| n.as_u64() == Some(0)),
        "the observer received the study's data: {summary}"
    );
    for what in ["wind_unique", "states", "commands", "sample_energies"] {
        assert_eq!(summary[what], 0, "{what}: {summary}");
    }
}

/// The paper study as it runs by default, a `turbine_container` per turbine (its controller,
/// plant and monitor share one participant, hence one enclave granted with `--nodes`), secured:
/// it completes and equals the in-process study. (With per-endpoint protection in the
/// governance it stalls: RELIABILITY.md, "A secured graph".)
#[cfg(feature = "security")]
#[test]
fn a_secured_paper_study_with_containers_equals_the_in_process_one() {
    let dir = tempfile::tempdir().unwrap();
    // The replay, the accountant and four containers.
    let ks = keystore_for_launch(dir.path(), "paper_study.launch.yaml", 6);
    let granted =
        std::fs::read_to_string(ks.join("enclaves/gamma_0_9_container/permissions.xml")).unwrap();
    assert!(
        granted.contains("<topic>rt/*/torque_command</topic>"),
        "{granted}"
    );
    let samples = 144;
    let r = crate::nodes::launch(
        "paper_study.launch.yaml",
        PAPER_DOMAIN.parse().unwrap(),
        &[
            format!("max_samples:={samples}"),
            format!("keystore:={}", ks.display()),
        ],
        Duration::from_secs(300),
    );
    crate::nodes::check_execution(&r, 4, "graph");
    assert_results_match(&r, &crate::nodes::in_process(samples, &[]), 1e-9);
}
