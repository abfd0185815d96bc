//! The study on the bundled data against the figures of model.md and the paper.

use serde_json::Value;
use turbine_tests::{data_file, rel, stdout, turbine};

fn study_json(extra: &[&str]) -> Value {
    let mut args = vec!["study", "--json", "-", "--quiet"];
    args.extend_from_slice(extra);
    let o = turbine(&args);
    assert!(o.status.success(), "{}", turbine_tests::stderr(&o));
    serde_json::from_str(&stdout(&o)).expect("the report is JSON")
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

#[test]
fn la_haute_borne_2014_steady_state_matches_model_md() {
    let r = study_json(&[]);
    assert_eq!(r["method"], "steady-state");
    assert_eq!(r["wind"]["samples"], 52_560);
    assert_eq!(r["wind"]["valid"], 52_407);
    assert_eq!(r["wind"]["missing"], 153);
    assert_eq!(f(&r["wind"]["step_s"]), 600.0);
    assert!(rel(f(&r["turbine"]["lambda_opt"]), 6.9077) < 1e-4);
    // (γ, E, E_II, E_III, earnings, loss %, loss share II %)
    let expected = [
        (1.0, 3.2205, 2.8882, 0.3323, 257_641.0, 0.0, None),
        (0.9, 3.1753, 2.8762, 0.2991, 254_026.0, 1.40, Some(26.5)),
        (0.8, 3.1035, 2.8376, 0.2659, 248_280.0, 3.63, Some(43.2)),
        (0.7, 2.9999, 2.7673, 0.2326, 239_995.0, 6.85, Some(54.8)),
    ];
    let results = r["results"].as_array().unwrap();
    assert_eq!(results.len(), 4);
    for (res, (g, e, e2, e3, earn, loss, share2)) in results.iter().zip(expected) {
        assert_eq!(f(&res["gamma"]), g);
        let gwh = |v: &Value| f(v) / 1e9;
        // model.md prints four decimals: the figures agree to 1e-4 relative.
        assert!(rel(gwh(&res["energy_wh"]), e) < 1e-4, "{g}: {res}");
        assert!(
            rel(gwh(&res["energy_by_regime_wh"]["II"]), e2) < 1e-4,
            "{g}"
        );
        assert!(
            rel(gwh(&res["energy_by_regime_wh"]["III"]), e3) < 2e-4,
            "{g}"
        );
        assert_eq!(f(&res["energy_by_regime_wh"]["I"]), 0.0);
        assert_eq!(f(&res["energy_by_regime_wh"]["IV"]), 0.0);
        assert!((f(&res["earnings_eur"]) - earn).abs() < 1.0, "{g}: {res}");
        assert!((f(&res["loss_pct"]) - loss).abs() < 0.005, "{g}: {res}");
        let by = &res["loss_by_regime_wh"];
        let total = f(&by["II"]) + f(&by["III"]);
        assert!((total - f(&res["loss_wh"])).abs() < 1e-3);
        if let Some(s) = share2 {
            assert!((100.0 * f(&by["II"]) / total - s).abs() < 0.05, "{g}");
        }
        let sum: f64 = ["I", "II", "III", "IV"]
            .iter()
            .map(|k| f(&res["energy_by_regime_wh"][k]))
            .sum();
        assert!((sum - f(&res["energy_wh"])).abs() < 1e-3);
    }
}

#[test]
fn table_text_and_measured_power() {
    let o = turbine(&["study", "--measured", "bundled"]);
    assert!(o.status.success());
    let text = stdout(&o);
    assert!(text.contains("earnings (γ = 1.0)"), "{text}");
    assert!(text.contains("257 641 €"), "{text}");
    assert!(text.contains("losses (γ = 0.7)"), "{text}");
    assert!(text.contains("exported 3.1530 GWh"), "{text}");

    let path = data_file("la_haute_borne_R80711_2014_power_kw.csv");
    let r = study_json(&["--measured", path.to_str().unwrap()]);
    let m = &r["measured"];
    assert_eq!(m["unit_to_w"], 1000.0);
    assert!(rel(f(&m["measured_export_wh"]) / 1e9, 3.153) < 2e-4, "{m}");
    let ratio = f(&m["model_over_measured"]);
    assert!(ratio > 1.0 && ratio < 1.05, "{ratio}");
}

#[test]
fn brightwind_year_matches_model_md() {
    let path = data_file("brightwind_demo_80m_2016-01-10_to_2017-01-09_10min.csv");
    let r = study_json(&["--wind", path.to_str().unwrap()]);
    let w = &r["wind"];
    let availability = f(&w["availability"]);
    assert!((availability - 0.9461).abs() < 1e-3, "{w}");
    let res = r["results"].as_array().unwrap();
    assert!(rel(f(&res[0]["energy_wh"]) / 1e9, 6.1730) < 1e-4);
    for (i, loss) in [(1, 5.19), (2, 10.84), (3, 17.04)] {
        assert!((f(&res[i]["loss_pct"]) - loss).abs() < 0.005, "{}", res[i]);
    }
    assert!(f(&res[0]["energy_by_regime_wh"]["IV"]) == 0.0);
}

#[test]
fn dynamic_method_stays_close_to_steady_state() {
    let r = study_json(&["--method", "dynamic", "--gamma", "1.0,0.8"]);
    assert_eq!(r["method"], "dynamic");
    let cmp = r["dynamic_vs_steady_state"].as_array().unwrap();
    assert_eq!(cmp.len(), 2);
    for c in cmp {
        let d = f(&c["difference_pct"]);
        // Transients after each wind change cost a little; the loop never gains.
        assert!(d < 0.0 && d > -0.2, "{c}");
        assert!(f(&c["stats"]["fast_forwarded_s"]) > 0.9 * 52_407.0 * 600.0);
    }
    let res = r["results"].as_array().unwrap();
    assert!(f(&res[1]["loss_pct"]) > 3.0 && f(&res[1]["loss_pct"]) < 4.0);
}

#[test]
fn params_file_and_overrides_apply() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("p.yaml");
    std::fs::write(
        &p,
        "/**:\n  ros__parameters:\n    use_sim_time: true\n    tariff_eur_per_kwh: 0.16\n\
         /turbine_study:\n  ros__parameters:\n    rated_power_from_cp: true\n",
    )
    .unwrap();
    let r = study_json(&["--params", p.to_str().unwrap(), "--gamma", "1"]);
    let res = &r["results"][0];
    assert!((f(&res["earnings_eur"]) - f(&res["energy_wh"]) * 0.16e-3).abs() < 1e-6);
    assert!(rel(f(&r["turbine"]["p_nom_w"]), 1.9083e6) < 1e-4);
    // -p comes after the file; --p-nom last.
    let r = study_json(&[
        "--params",
        p.to_str().unwrap(),
        "-p",
        "tariff_eur_per_kwh:=0.1",
        "--p-nom",
        "2500000",
        "--gamma",
        "1",
    ]);
    assert_eq!(f(&r["turbine"]["p_nom_w"]), 2.5e6);
    assert_eq!(f(&r["turbine"]["tariff_eur_per_kwh"]), 0.1);
}

#[test]
fn params_command_prints_a_loadable_file() {
    let o = turbine(&["params"]);
    assert!(o.status.success());
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("defaults.yaml");
    std::fs::write(&p, stdout(&o)).unwrap();
    assert!(stdout(&o).contains("# Rotor radius r_T [m] (Table I)."));
    let a = study_json(&["--params", p.to_str().unwrap()]);
    let b = study_json(&[]);
    assert_eq!(a["results"], b["results"]);
}

#[test]
fn shipped_params_file_is_the_documented_defaults() {
    let shipped = std::fs::read_to_string(
        turbine_tests::workspace_root().join("launch_configs/params/turbine.params.yaml"),
    )
    .unwrap();
    assert_eq!(
        shipped,
        stdout(&turbine(&["params"])),
        "regenerate with `turbine params > launch_configs/params/turbine.params.yaml`"
    );
}
