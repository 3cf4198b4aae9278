//! The MPC formulation (Formulation 3) in closed loop on the simulator, and the fit of its
//! lean-response model (docs/mpc.md).
#![allow(missing_docs)]

use attendant_control::pushing::FormulationKind;
use attendant_experiments::Scenario;
use attendant_experiments::lean_fit;

fn root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scenario(name: &str) -> Scenario {
    Scenario::load(&root().join(format!("config/scenarios/{name}.toml"))).expect("scenario loads")
}

fn mpc_config() -> attendant_control::pushing::MpcSection {
    let cfg = attendant_experiments::scenario::load_pushing_config(
        &root(),
        &root().join("config/controller/pushing_mpc.toml"),
    )
    .expect("cfg");
    assert_eq!(cfg.formulation, FormulationKind::Mpc);
    cfg.mpc.expect("[mpc]")
}

/// The lean response in `config/controller/pushing_mpc.toml` is the fit to the closed loop: a
/// fresh fit on the occupied step (constrained formulation) agrees with it, and the model
/// reproduces a run it was not fitted on (the empty chair, baseline formulation).
#[test]
fn lean_response_fit() {
    let mut fit_on = scenario("push_step_occupied");
    // the lean response depends on how the arms couple the body to the chair: fit it with the
    // MPC's own hand-target setting
    // and its own arm impedance (its `[arms]`)
    let (mpc_targets, mpc_arms) = {
        let cfg = attendant_experiments::scenario::load_pushing_config(
            &root(),
            &root().join("config/controller/pushing_mpc.toml"),
        )
        .expect("cfg");
        (cfg.targets_lean_with_body, cfg.arms)
    };
    fit_on.lowlevel.impedance = mpc_arms.applied_to(&fit_on.lowlevel.impedance);
    // the fit's excitation is the constrained formulation's closed loop with the velocity gains
    // the config was fitted with (feedback 1.0 /s, forward integral 0.5 /s²): the outer loop
    // shapes the lean command's spectrum and a second-order lag does not explain the chair's
    // reaction, so the fit moves with them — with the constrained formulation's shipped gains
    // (1.1 /s, 1.5 /s²) it gives ω_n 12.40 rad/s, ζ 0.410, g 1.180 (RMS error 0.189° of
    // 0.468°), printed below (docs/mpc.md)
    let shipped_gains = fit_on
        .pushing
        .as_ref()
        .map(|p| (p.velocity_feedback_per_s, p.velocity_integral_per_s2));
    if let Some(p) = fit_on.pushing.as_mut() {
        p.targets_lean_with_body = mpc_targets;
        p.velocity_feedback_per_s = [1.0, 1.0];
        p.velocity_integral_per_s2[0] = 0.5;
    }
    if let (Some((k, ki)), Some(p)) = (shipped_gains, fit_on.pushing) {
        let mut shipped = fit_on.clone();
        if let Some(q) = shipped.pushing.as_mut() {
            q.velocity_feedback_per_s = k;
            q.velocity_integral_per_s2 = ki;
        }
        let fit = lean_fit::fit(&lean_fit::record(&shipped).expect("run"), 0).expect("fit");
        let r = fit.response;
        println!(
            "fit with the constrained formulation's shipped gains {k:?} / {ki:?} (fitted with {:?} / {:?}): ω_n = {:.2} rad/s, ζ = {:.3}, g = {:.3}; RMS error {:.4}° of {:.4}°",
            p.velocity_feedback_per_s,
            p.velocity_integral_per_s2,
            r.natural_frequency_rad_s,
            r.damping_ratio,
            r.gain,
            fit.rms_error_rad.to_degrees(),
            fit.rms_signal_rad.to_degrees()
        );
    }
    let rec = lean_fit::record(&fit_on).expect("run");
    let fit = lean_fit::fit(&rec, 0).expect("fit");
    let r = fit.response;
    println!(
        "fit (x axis, {} samples): ω_n = {:.2} rad/s, ζ = {:.3}, g = {:.3}; RMS error {:.4}° of {:.4}° signal",
        rec.command_rad.len(),
        r.natural_frequency_rad_s,
        r.damping_ratio,
        r.gain,
        fit.rms_error_rad.to_degrees(),
        fit.rms_signal_rad.to_degrees()
    );
    let cfg = mpc_config().problem.lean_response;
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    assert!(
        rel(cfg.natural_frequency_rad_s, r.natural_frequency_rad_s) < 0.1
            && rel(cfg.damping_ratio, r.damping_ratio) < 0.1
            && rel(cfg.gain, r.gain) < 0.05,
        "config {cfg:?} is not the fit {r:?}: refit and update config/controller/pushing_mpc.toml"
    );
    // a second-order lag explains ~80 % of the variance: the achieved lean also answers the
    // chair's reaction, which the model leaves to the feedback (docs/mpc.md)
    assert!(
        fit.rms_error_rad < 0.5 * fit.rms_signal_rad,
        "the model explains too little: {fit:?}"
    );
    // hold-out: the same chair pushed by another formulation's commands
    let mut other = fit_on.clone();
    if let Some(p) = other.pushing.as_mut() {
        p.formulation = FormulationKind::Baseline;
    }
    let held = lean_fit::record(&other).expect("run");
    let err = lean_fit::validate(&held, 0, &cfg).expect("validate");
    let sig = lean_fit::fit(&held, 0).expect("fit").rms_signal_rad;
    println!(
        "hold-out (baseline formulation's run): RMS error {:.4}° of {:.4}° signal",
        err.to_degrees(),
        sig.to_degrees()
    );
    assert!(err < 0.6 * sig, "hold-out error {err} of {sig}");
}

/// The MPC in closed loop on the occupied chair's step (config/scenarios/push_step_occupied_mpc):
/// it beats the paper's 1.1 s without overshoot, every solve succeeds and the commanded lean
/// stays inside its bounds.
#[test]
fn mpc_tracks_the_occupied_step_without_overshoot() {
    let sc = scenario("push_step_occupied_mpc");
    let tuning = sc.pushing.as_ref().expect("pushing").tuning;
    let mut r = attendant_experiments::Runner::new(&sc).expect("runner");
    let (mut speed, mut failures, mut ticks, mut peak) = (Vec::new(), 0, 0, [0.0_f64; 2]);
    let mut next = 0.0;
    while r.step() {
        let t = r.sim().state().time_s;
        if t + 1e-9 >= next {
            next += 0.01;
            ticks += 1;
            let o = r.pushing_output();
            if !o.solve_status.usable() {
                failures += 1;
            }
            for j in 0..2 {
                peak[j] = peak[j].max(o.balance.com_lean_rad[j].abs());
            }
            speed.push((t, r.last().0.chair.value.forward_m_s));
        }
    }
    let lin: Vec<_> = speed.iter().copied().filter(|(t, _)| *t < 8.0).collect();
    let m = attendant_experiments::paper::step_metrics(&lin, 1.0, 0.0, 0.2);
    println!(
        "MPC occupied step: t90 {:?} s, overshoot {:.1} %, final {:.3} m/s; {failures} failed solves of {ticks}; peak lean command {:.2}° / {:.2}°",
        m.t90_s,
        m.overshoot_pct,
        m.final_value,
        peak[0].to_degrees(),
        peak[1].to_degrees()
    );
    assert!(!r.summary().fallen);
    assert_eq!(failures, 0);
    assert!(m.t90_s.is_some_and(|t| t <= 1.1), "{m:?}");
    assert!(m.overshoot_pct < 10.0, "{m:?}");
    assert!((m.final_value - 0.2).abs() < 0.01, "{m:?}");
    assert!(peak[0] <= tuning.lean_limit_rad + 1e-9);
    assert!(peak[1] <= tuning.lateral_lean_limit_rad + 1e-9);
}

/// The MPC turning the occupied chair in place from rest (config/scenarios/push_turn_in_place, a
/// 0.3 rad/s step): without an orbit term it never comes within 90 % of the command in the 8 s
/// window and holds 0.268 rad/s in the 34.6 kg run (`compare --quick`), its lateral lean at the
/// 0.006 rad bound the whole turn. With the orbit feed-forward the quasi-static formulations run
/// (`orbit_feedforward_below_m_s = 0.1`: the ball orbits the rear axle at the chair's measured yaw
/// rate, capped at the command) it turns the chair (docs/mpc.md). Measured here, the true chair
/// yaw rate: without the orbit no t90 and 0.257 rad/s held over 6–9 s; with it t90 2.11 s,
/// overshoot 4.1 %, 0.311 rad/s.
#[test]
fn the_mpc_turns_the_occupied_chair_in_place_from_rest() {
    let path = root().join("config/scenarios/push_turn_in_place.toml");
    let text = std::fs::read_to_string(&path).expect("scenario");
    let mut file: attendant_experiments::scenario::ScenarioFile =
        toml::from_str(&text).expect("parses");
    file.pushing = Some("config/controller/pushing_mpc.toml".to_string());
    let sc = Scenario::from_file(file, &path, &root()).expect("scenario loads");
    let mut r = attendant_experiments::Runner::new(&sc).expect("runner");
    let (mut yaw, mut failures, mut next) = (Vec::new(), 0, 0.0);
    while r.step() {
        let t = r.sim().state().time_s;
        if t + 1e-9 >= next {
            next += 0.01;
            if !r.pushing_output().solve_status.usable() {
                failures += 1;
            }
            yaw.push((t, r.sim().state().chair.speed.yaw_rate_rad_s));
        }
    }
    let turn: Vec<_> = yaw.iter().copied().filter(|(t, _)| *t < 9.0).collect();
    let m = attendant_experiments::paper::step_metrics(&turn, 1.0, 0.0, 0.3);
    let held: Vec<f64> = turn
        .iter()
        .filter(|(t, _)| *t >= 6.0)
        .map(|(_, w)| *w)
        .collect();
    let mean = held.iter().sum::<f64>() / held.len() as f64;
    println!(
        "MPC turning in place: yaw t90 {:?} s, overshoot {:.1} %, mean 6–9 s {mean:.3} rad/s; {failures} failed solves",
        m.t90_s, m.overshoot_pct
    );
    assert!(!r.summary().fallen);
    assert_eq!(failures, 0);
    assert!(m.t90_s.is_some_and(|t| t <= 3.0), "{m:?}");
    assert!(m.overshoot_pct < 10.0, "{m:?}");
    assert!((mean - 0.3).abs() < 0.015, "held {mean} rad/s");
}
