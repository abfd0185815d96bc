//! Property tests of the invariants the paper's model must keep.

use proptest::prelude::*;

use crate::control::RegimeController;
use crate::model::plant::GammaPlant;
use crate::model::regime::Regime;
use crate::model::signals::Measurement;
use crate::model::turbine::Turbine;
use crate::study::report::{gamma_result, split_loss};
use crate::study::{LoopSettings, Method, SampleRun, dynamic_run, run_study, steady_state_run};
use crate::wind::{ReadOptions, Series};

fn series(speeds: &[Option<f64>]) -> Series {
    let mut text = String::from("time,ws\n");
    for (i, v) in speeds.iter().enumerate() {
        match v {
            Some(v) => text.push_str(&format!("{},{v}\n", i * 600)),
            None => text.push_str(&format!("{},\n", i * 600)),
        }
    }
    Series::parse(&text, "prop.csv", &ReadOptions::wind()).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn turbine_power_never_exceeds_betz(lambda in 0.0f64..25.0, beta in 0.0f64..45.0, v in 0.1f64..40.0) {
        let t = Turbine::paper();
        let w_t = lambda * v / t.params().rotor_radius;
        let p = t.aero_power(w_t, v, beta);
        prop_assert!(p <= 16.0 / 27.0 * t.wind_power(v) + 1e-9);
        prop_assert!(t.aero_torque(w_t, v, beta).is_finite());
    }

    #[test]
    fn cp_gamma_never_exceeds_cp_opt(gamma in 0.05f64..2.18) {
        let t = Turbine::paper();
        let op = t.operating_point(gamma).unwrap();
        prop_assert!(op.cp_star <= t.mpp().cp_opt + 1e-12);
        // (10) holds at the returned λ*, and the root is on the stable (falling) branch.
        let g = |l: f64| t.cp(l, 0.0) / l.powi(3);
        let target = gamma * g(t.mpp().lambda_opt);
        prop_assert!((g(op.lambda_star) - target).abs() <= 1e-9 * target);
        prop_assert!(g(op.lambda_star + 1e-4) < g(op.lambda_star - 1e-4));
        prop_assert!((gamma < 1.0) == (op.lambda_star > t.mpp().lambda_opt) || gamma == 1.0);
    }

    #[test]
    fn energy_falls_as_gamma_falls_below_one(
        speeds in prop::collection::vec(prop::option::weighted(0.9, 0.0f64..30.0), 2..60),
        g_hi in 0.3f64..1.0,
        dg in 0.01f64..0.3,
    ) {
        let t = Turbine::paper();
        let w = series(&speeds);
        let g_lo = (g_hi - dg).max(0.05);
        let hi = steady_state_run(&t, &w, g_hi).unwrap();
        let lo = steady_state_run(&t, &w, g_lo).unwrap();
        let one = steady_state_run(&t, &w, 1.0).unwrap();
        prop_assert!(lo.energy_wh() <= hi.energy_wh() + 1e-9);
        prop_assert!(hi.energy_wh() <= one.energy_wh() + 1e-9);
        // The losses follow the regime split exactly (the rule behind Table II).
        let r = gamma_result(&t, &lo, &one);
        let rule = split_loss(
            one.energy_by_regime_wh[1],
            one.energy_by_regime_wh[2],
            lo.operating_point.cp_star,
            one.operating_point.cp_star,
            g_lo,
        );
        prop_assert!((r.loss_by_regime_wh.ii - rule.ii).abs() <= 1e-9 * one.energy_wh().max(1.0));
        prop_assert!((r.loss_by_regime_wh.iii - rule.iii).abs() <= 1e-9 * one.energy_wh().max(1.0));
        // Regimes sum to the total; I and IV produce nothing.
        prop_assert_eq!(lo.energy_by_regime_wh[0], 0.0);
        prop_assert_eq!(lo.energy_by_regime_wh[3], 0.0);
    }

    #[test]
    fn dynamic_loop_settles_at_the_equilibria(v in 4.5f64..24.5, gamma in 0.6f64..1.2) {
        let t = Turbine::paper();
        let op = t.operating_point(gamma).unwrap();
        let ctl = RegimeController::new(&t);
        let plant = GammaPlant::new(t.clone(), gamma);
        // Start away from equilibrium, integrate two samples without fast-forward.
        let settings = LoopSettings { fast_forward: false, ..LoopSettings::of(&t) };
        let mut state = plant.initial_state(v, op.lambda_star);
        state.generator_speed *= 0.85;
        let mut last_power = 0.0;
        for _ in 0..2 {
            let mut run = SampleRun::new(v, 600.0, settings);
            while !run.finished() {
                let cmd = ctl.command(&Measurement { wind_speed: v, generator_speed: state.generator_speed });
                run.apply(&plant, &mut state, &cmd);
                last_power = -state.generator_speed * plant.machine_torque(cmd.torque_ref);
            }
        }
        let r = t.params().rotor_radius;
        match t.regime(v) {
            Regime::II => {
                let lambda = r * state.generator_speed / v;
                prop_assert!((lambda - op.lambda_star).abs() < 1e-4, "λ = {lambda}, λ* = {}", op.lambda_star);
                prop_assert!((last_power - op.cp_star * t.wind_power(v)).abs() < 1e-4 * t.rated_power());
            }
            // Rated speed is held where the wind can give γ p_nom there (not just above v_nom,
            // nor for γ > 1 at moderate winds).
            Regime::III if t.aero_power(t.rated_rotor_speed(), v, 0.0) >= 1.02 * gamma * t.rated_power() => {
                prop_assert!((state.generator_speed - t.rated_generator_speed()).abs() < 1e-9);
                prop_assert!((last_power - gamma * t.rated_power()).abs() < 1e-6 * t.rated_power());
            }
            _ => {}
        }
    }

    #[test]
    fn dynamic_energy_is_finite_and_counts_every_sample(
        speeds in prop::collection::vec(prop::option::weighted(0.9, 0.0f64..35.0), 2..25),
        gamma in 0.5f64..1.1,
    ) {
        let t = Turbine::paper();
        let w = series(&speeds);
        let d = dynamic_run(&t, &w, gamma).unwrap();
        prop_assert!(d.energy_wh().is_finite() && d.energy_wh() >= 0.0);
        // No more than the wind gives at the c_P maximum (capped at rated power in III), plus
        // the kinetic energy the rotor can hand back at each sample (it is set to an
        // equilibrium speed at restarts and held in I and IV).
        let p = t.params();
        let op = t.operating_point(gamma).unwrap();
        let w_max = t
            .rated_generator_speed()
            .max(p.gear_ratio * op.lambda_star * p.rated_wind_speed / p.rotor_radius);
        let kinetic_wh = 0.5 * p.inertia * w_max * w_max / 3600.0;
        let best_wh: f64 = w
            .samples
            .iter()
            .filter_map(|s| s.value)
            .map(|v| match t.regime(v) {
                Regime::II | Regime::III => t.mpp().cp_opt * t.wind_power(v) * w.step_s / 3600.0,
                _ => 0.0,
            })
            .sum();
        prop_assert!(
            d.energy_wh() <= best_wh + w.len() as f64 * kinetic_wh,
            "{} > {best_wh} + kinetic",
            d.energy_wh()
        );
        let study = run_study(&t, &w, &[gamma], Method::Dynamic).unwrap();
        prop_assert_eq!(study.runs[0].energy_wh(), d.energy_wh());
    }
}
