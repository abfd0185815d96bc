//! DDS Security as SROS2 sets it up: a keystore and enclaves from `turbine security`, the
//! `ROS_SECURITY_*` environment, a secured publisher that only secured participants see, and
//! Enforce refusing a participant without its enclave. ROS domain 183.
//!
//! The tests under `cfg(feature = "security")` need the binaries built with DDS Security (feature
//! `turbine/security`): `scripts/test-security` runs them. The others run in every build.

use std::path::Path;
#[cfg(feature = "security")]
use std::process::Stdio;
#[cfg(feature = "security")]
use std::time::Duration;

#[cfg(feature = "security")]
use turbine_tests::{KillOnDrop, stdout, wait_timeout};
use turbine_tests::{command, stderr, turbine};

const DOMAIN: &str = "183";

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
            .output()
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
        .output()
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
        .output()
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
            .output()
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
        .output()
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
