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
    let text =
        std::fs::read_to_string(root().join("config/controller/pushing_mpc.toml")).expect("read");
    let cfg: attendant_control::pushing::PushingControllerConfig =
        toml::from_str(&text).expect("parse");
    assert_eq!(cfg.formulation, FormulationKind::Mpc);
    cfg.mpc.expect("[mpc]")
}

/// The lean response in `config/controller/pushing_mpc.toml` is the fit to the closed loop: a
/// fresh fit on the occupied step (constrained formulation) agrees with it, and the model
/// reproduces a run it was not fitted on (the empty chair, baseline formulation).
#[test]
fn lean_response_fit() {
    let fit_on = scenario("push_step_occupied");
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
