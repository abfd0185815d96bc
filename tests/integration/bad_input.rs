//! Bad input: a clear message naming the file, line or parameter, exit code 1, never a panic.

use turbine_tests::{assert_fails_with, turbine};

fn write(dir: &tempfile::TempDir, name: &str, text: &str) -> String {
    let p = dir.path().join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

#[test]
fn malformed_wind_files() {
    let d = tempfile::tempdir().unwrap();
    let cases = [
        (
            "neg.csv",
            "time,ws\n0,5\n600,-2\n",
            "neg.csv:3: column `ws`: wind speed `-2` is outside",
        ),
        ("big.csv", "time,ws\n0,5\n600,150\n", "big.csv:3:"),
        (
            "text.csv",
            "time,ws\n0,5\n600,calm\n",
            "text.csv:3: column `ws`: `calm` is not a number",
        ),
        (
            "dup.csv",
            "time,ws\n0,5\n600,6\n600,7\n",
            "dup.csv:4: duplicate time stamp `600` (also on line 3)",
        ),
        (
            "order.csv",
            "time,ws\n600,5\n0,6\n",
            "order.csv:3: time stamp `0` is earlier",
        ),
        (
            "time.csv",
            "time,ws\nnoon,5\n600,6\n",
            "time.csv:2: column `time`: `noon` is not a time stamp",
        ),
        (
            "cols.csv",
            "when,a,b\n0,1,2\n600,1,2\n",
            "cannot tell which column holds the time",
        ),
        ("one.csv", "ws\n1\n2\n", "the header has one column"),
        ("empty.csv", "", "empty file"),
        (
            "nan.csv",
            "time,ws\n0,5\n600,inf\n",
            "nan.csv:3: column `ws`: `inf` is not a finite wind speed",
        ),
    ];
    for (name, text, expected) in cases {
        let p = write(&d, name, text);
        assert_fails_with(&turbine(&["study", "--wind", &p]), expected);
    }
    assert_fails_with(
        &turbine(&["study", "--wind", "/nonexistent/wind.csv"]),
        "/nonexistent/wind.csv: cannot read",
    );
    let p = write(&d, "ok.csv", "time,ws\n0,5\n600,-2\n1200,8\n");
    assert_fails_with(
        &turbine(&["study", "--wind", &p, "--speed-column", "speed"]),
        "no column `speed` for the wind speed; columns are: time, ws",
    );
    // The same file is accepted when invalid values count as missing.
    let o = turbine(&[
        "study",
        "--wind",
        &p,
        "--invalid-as-missing",
        "--json",
        "-",
        "-q",
    ]);
    assert!(o.status.success());
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["wind"]["missing"], 1);
    assert_eq!(r["wind"]["invalid"], 1);
}

#[test]
fn bad_parameters() {
    let cases: [(&[&str], &str); 9] = [
        (&["--gamma=-1"], "--gamma: every γ must be finite and > 0"),
        (
            &["-p", "rotor_radius:=0"],
            "parameter `rotor_radius` must be finite and > 0, got 0",
        ),
        (
            &["-p", "rated_wind_speed:=30"],
            "parameter `cut_out_wind_speed` must be greater than rated_wind_speed (30)",
        ),
        (
            &["-p", "inertia:=.nan"],
            "parameter `inertia` must be finite and > 0, got NaN",
        ),
        (
            &["-p", "control_period:=0"],
            "parameter `control_period` must be finite and > 0",
        ),
        (
            &["-p", "rotor_radius:=big"],
            "parameter `rotor_radius` must be of type double, got string `'big'`",
        ),
        (
            &["-p", "rotor_diameter:=80"],
            "unknown parameter `rotor_diameter`",
        ),
        (
            &["--gamma", "0.9,0"],
            "--gamma: every γ must be finite and > 0",
        ),
        (
            &["--gamma", "3"],
            "gamma = 3 has no stable regime-II equilibrium",
        ),
    ];
    for (args, expected) in cases {
        let mut all = vec!["study"];
        all.extend_from_slice(args);
        assert_fails_with(&turbine(&all), expected);
    }
    assert_fails_with(&turbine(&["study", "--p-nom", "lots"]), "--p-nom `lots`");
    assert_fails_with(
        &turbine(&["study", "-p", "cp_table:=/nonexistent/cp.txt"]),
        "/nonexistent/cp.txt: cannot read c_P table",
    );
}

#[test]
fn bad_parameter_files() {
    let d = tempfile::tempdir().unwrap();
    let cases = [
        (
            "syntax.yaml",
            "/**:\n  ros__parameters: [1\n",
            "syntax.yaml:",
        ),
        (
            "unknown.yaml",
            "/**:\n  ros__parameters:\n    rotor_radus: 40.0\n",
            "unknown.yaml: unknown parameter `rotor_radus`",
        ),
        (
            "type.yaml",
            "/**:\n  ros__parameters:\n    fast_forward: 3\n",
            "type.yaml: parameter `fast_forward` must be of type bool, got integer `3`",
        ),
        ("top.yaml", "- 1\n", "top.yaml: the top level must be a map"),
        (
            "range.yaml",
            "/turbine_study:\n  ros__parameters:\n    inertia: 0.0\n",
            "parameter `inertia` must be finite and > 0, got 0",
        ),
    ];
    for (name, text, expected) in cases {
        let p = write(&d, name, text);
        assert_fails_with(&turbine(&["study", "--params", &p]), expected);
    }
    let p = write(&d, "cp.csv", "l, 0\n2, 0.1\n3, x\n");
    assert_fails_with(
        &turbine(&["study", "-p", &format!("cp_table:={p}")]),
        "cp.csv:3: `x` is not a number",
    );
}

#[test]
fn bad_command_line() {
    let o = turbine(&["study", "--method", "fast"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(turbine_tests::stderr(&o).contains("invalid value 'fast'"));
}
