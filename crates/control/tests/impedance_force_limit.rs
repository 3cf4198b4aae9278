//! The impedance law's grasp force limit (`ImpedanceConfig::horizontal_force_limit_n`): beyond
//! it the horizontal task force is clamped per axis of {T}, the clamped force is what the joint
//! torques apply (checked against a finite-difference Jacobian), the vertical axis is left
//! alone, and below it the limit changes nothing. Why it exists: in the constraint suite the
//! arms' impedance pushed the handles with up to 3–6× the formulations' 80 N
//! (docs/impedance.md, docs/constraint-suite.md).
#![allow(missing_docs)]

use attendant_control::impedance::{
    BodyState, ImpedanceConfig, ImpedanceController, ImpedanceOutput, ImpedanceStatus,
};
use attendant_model::robot::Side;

mod common;
use common::GRASP_Q;

fn setup(limit_n: f64) -> (ImpedanceController, ImpedanceConfig) {
    let mut cfg = common::lowlevel_config();
    cfg.impedance.horizontal_force_limit_n = limit_n;
    let c = ImpedanceController::new(cfg.impedance, &common::robot(), Side::Left, &GRASP_Q)
        .expect("arm");
    (c, cfg.impedance)
}

/// The limited law's horizontal task force is the unlimited one's clamped per axis of {T} to
/// ±80 N, its vertical one the same.
fn assert_clamped(limited: &ImpedanceOutput, free: &ImpedanceOutput) {
    for k in 0..2 {
        let want = free.task_force_h_n[k].clamp(-80.0, 80.0);
        assert!(
            (limited.task_force_h_n[k] - want).abs() < 1e-9,
            "axis {k}: {} vs {want}",
            limited.task_force_h_n[k]
        );
    }
    assert!((limited.task_force_h_n[2] - free.task_force_h_n[2]).abs() < 1e-9);
}

/// ∂x/∂q of the end-effector position in {H}, central differences (independent of the law's
/// analytic Jacobian).
fn fd_jacobian(c: &mut ImpedanceController, q: [f64; 7]) -> [[f64; 7]; 3] {
    let body = BodyState::default();
    let h = 1e-6;
    let mut j = [[0.0; 7]; 3];
    for k in 0..7 {
        let (mut qp, mut qm) = (q, q);
        qp[k] += h;
        qm[k] -= h;
        let (xp, xm) = (c.ee_position_h_m(&body, &qp), c.ee_position_h_m(&body, &qm));
        for r in 0..3 {
            j[r][k] = (xp[r] - xm[r]) / (2.0 * h);
        }
    }
    j
}

#[test]
fn beyond_the_limit_the_horizontal_task_force_is_clamped_and_applied_by_the_joints() {
    // a hand 25 cm / 8 cm off its target: the raw task force is well beyond 80 N in x
    let offset = [0.25, -0.08, 0.02];
    let (mut limited, cfg) = setup(80.0);
    let (mut free, _) = setup(1e12);
    let i = common::resting_input(&mut limited, GRASP_Q, offset, 0.0);
    let a = limited.step(&i, 1e-3);
    let b = free.step(&i, 1e-3);
    println!(
        "raw F* {:.1?} N ({:?}); limited F* {:.1?} N ({:?})",
        b.task_force_h_n, b.status, a.task_force_h_n, a.status
    );
    assert_eq!(
        b.status,
        ImpedanceStatus::Ok,
        "the unlimited law saturated a joint: pick a smaller offset"
    );
    assert!(
        b.task_force_h_n[0].abs() > 1.5 * cfg.horizontal_force_limit_n,
        "fixture does not exceed the limit: {:?}",
        b.task_force_h_n
    );
    assert_eq!(a.status, ImpedanceStatus::ForceLimited);
    // clamped per axis, each keeping its sign; an axis inside the limit and z untouched
    assert_clamped(&a, &b);
    // the torques differ by exactly Jᵀ ΔF: the clamped force is what the arm applies
    let j = fd_jacobian(&mut limited, GRASP_Q);
    for k in 0..7 {
        let jt_df: f64 = (0..3)
            .map(|r| j[r][k] * (a.task_force_h_n[r] - b.task_force_h_n[r]))
            .sum();
        let d_tau = a.tau_n_m[k] - b.tau_n_m[k];
        assert!(
            (d_tau - jt_df).abs() < 1e-4 * (1.0 + jt_df.abs()),
            "joint {k}: Δτ {d_tau} vs Jᵀ ΔF {jt_df}"
        );
    }
}

/// The clamp acts on the axes of the target frame {T}, not on the body heading's: with {T}
/// yawed 0.7 rad the clamped components are those of {T}.
#[test]
fn the_force_limit_acts_in_the_target_frame() {
    let offset = [0.25, -0.08, 0.02];
    let (mut limited, _) = setup(80.0);
    let (mut free, _) = setup(1e12);
    let i = common::resting_input(&mut limited, GRASP_Q, offset, 0.7);
    let a = limited.step(&i, 1e-3);
    let b = free.step(&i, 1e-3);
    println!(
        "{{T}} yawed 0.7 rad: raw F* {:.1?} N, limited {:.1?} N",
        b.task_force_h_n, a.task_force_h_n
    );
    let raw = b.task_force_h_n;
    assert!(raw[0].abs().max(raw[1].abs()) > 96.0, "{raw:?}");
    assert!(a.force_limited && a.status == ImpedanceStatus::ForceLimited);
    assert_clamped(&a, &b);
}

#[test]
fn within_the_limit_the_force_limit_changes_nothing() {
    let offset = [0.02, -0.01, 0.01];
    let (mut limited, _) = setup(80.0);
    let (mut free, _) = setup(1e12);
    let i = common::resting_input(&mut limited, GRASP_Q, offset, 0.0);
    let a = limited.step(&i, 1e-3);
    let b = free.step(&i, 1e-3);
    assert!(b.task_force_h_n[0].abs() < 80.0 && b.task_force_h_n[1].abs() < 80.0);
    assert_eq!(a.status, ImpedanceStatus::Ok);
    assert_eq!(a.tau_n_m, b.tau_n_m);
}

#[test]
fn a_non_positive_force_limit_is_rejected_with_its_name() {
    let (_, mut cfg) = setup(80.0);
    for bad in [0.0, -5.0, f64::NAN] {
        cfg.horizontal_force_limit_n = bad;
        let e = cfg.validate().expect_err("accepted");
        assert!(format!("{e}").contains("horizontal_force_limit_n"), "{e}");
    }
}
