//! The impedance law's singularity-robust task inertia (`ImpedanceConfig::max_task_inertia_kg`):
//! near a singular arm posture the task force stays bounded by the cap, and at the grasp posture
//! the cap changes nothing. The singular posture is one the left arm passed through in the
//! constraint suite's constrained seed 3 (a 47 kg chair turning), where `Λ`'s largest eigenvalue
//! reached 4.3 t and the uncapped task force 3.7 MN (docs/impedance.md).
#![allow(missing_docs)]

use attendant_control::impedance::{
    BodyState, EeTarget, ImpedanceConfig, ImpedanceController, ImpedanceInput,
};
use attendant_model::robot::Side;

mod common;
use common::GRASP_Q;

/// Left-arm posture near the singular region (j2 past its −2° limit, elbow nearly straight).
const SINGULAR_Q: [f64; 7] = [0.74, -0.09, -0.07, 0.33, 0.06, 0.33, -0.004];

fn setup(max_kg: f64) -> (ImpedanceController, ImpedanceConfig) {
    let mut cfg = common::lowlevel_config();
    cfg.impedance.max_task_inertia_kg = max_kg;
    // this file tests the inertia cap alone: the grasp force limit off
    cfg.impedance.horizontal_force_limit_n = 1e12;
    let c = ImpedanceController::new(cfg.impedance, &common::robot(), Side::Left, &GRASP_Q)
        .expect("arm");
    (c, cfg.impedance)
}

/// A resting arm whose hand is `offset` from its target: the law's desired acceleration is then
/// exactly `−M̄⁻¹ K̄ e` (no velocities, no body motion, target frame = heading frame).
fn input(c: &mut ImpedanceController, q: [f64; 7], offset: [f64; 3]) -> ImpedanceInput {
    let body = BodyState::default();
    let x = c.ee_position_h_m(&body, &q);
    ImpedanceInput {
        q_rad: q,
        qd_rad_s: [0.0; 7],
        joints_valid: true,
        body,
        target: EeTarget {
            position_h_m: [x[0] - offset[0], x[1] - offset[1], x[2] - offset[2]],
            ..Default::default()
        },
        posture_rad: q,
        partner: None,
    }
}

fn norm(v: [f64; 3]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

#[test]
fn near_a_singular_posture_the_task_force_is_bounded_by_the_inertia_cap() {
    let offset = [-0.06, 0.01, 0.0];
    let (mut capped, cfg) = setup(12.0);
    let (mut uncapped, _) = setup(1e12);
    // the fixture is singular: the arm's own Λ has an eigenvalue far above the cap
    let lam = capped
        .task_inertia_h_kg(&BodyState::default(), &SINGULAR_Q)
        .expect("Λ");
    let lam_max = lam.symmetric_eigenvalues().max();
    assert!(
        lam_max > 1000.0,
        "fixture not near-singular: λ_max {lam_max} kg"
    );
    // the desired acceleration −M̄⁻¹K̄e, from the config alone
    let a_des: [f64; 3] =
        std::array::from_fn(|k| -cfg.stiffness_n_per_m[k] / cfg.inertia_kg[k] * offset[k]);
    let i = input(&mut capped, SINGULAR_Q, offset);
    let f_cap = capped.step(&i, 1e-3).task_force_h_n;
    let f_raw = uncapped.step(&i, 1e-3).task_force_h_n;
    // ‖Λ_c a‖ ≤ λ_max(Λ_c) ‖a‖ = 12 kg ‖a‖; gravity-free J̇q̇ is zero at rest
    println!(
        "λ_max {lam_max:.0} kg; |a_des| {:.2} m/s²; |F*| capped {:.1} N, uncapped {:.1} N",
        norm(a_des),
        norm(f_cap),
        norm(f_raw)
    );
    assert!(norm(f_cap) <= 12.0 * norm(a_des) * (1.0 + 1e-9));
    assert!(norm(f_raw) > 50.0 * norm(f_cap), "the cap changed nothing");
    // and the joint torques stay within what the capped force needs: none saturates
    let out = capped.step(&i, 1e-3);
    assert_eq!(
        out.status,
        attendant_control::impedance::ImpedanceStatus::Ok
    );
}

#[test]
fn at_the_grasp_posture_the_inertia_cap_changes_nothing() {
    let offset = [0.03, -0.02, 0.01];
    let (mut capped, _) = setup(12.0);
    let (mut uncapped, _) = setup(1e12);
    let lam = capped
        .task_inertia_h_kg(&BodyState::default(), &GRASP_Q)
        .expect("Λ");
    assert!(lam.symmetric_eigenvalues().max() < 12.0);
    let i = input(&mut capped, GRASP_Q, offset);
    let a = capped.step(&i, 1e-3);
    let b = uncapped.step(&i, 1e-3);
    for k in 0..7 {
        assert!(
            (a.tau_n_m[k] - b.tau_n_m[k]).abs() < 1e-9 * (1.0 + b.tau_n_m[k].abs()),
            "joint {k}: {} vs {}",
            a.tau_n_m[k],
            b.tau_n_m[k]
        );
    }
}

#[test]
fn a_non_positive_inertia_cap_is_rejected_with_its_name() {
    let (_, mut cfg) = setup(12.0);
    for bad in [0.0, -1.0, f64::NAN] {
        cfg.max_task_inertia_kg = bad;
        let e = cfg.validate().expect_err("accepted");
        assert!(format!("{e}").contains("max_task_inertia_kg"), "{e}");
    }
}
