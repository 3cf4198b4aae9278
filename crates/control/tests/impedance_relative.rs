//! The relative (object-level) impedance between the two hands
//! (`ImpedanceConfig::relative_stiffness_n_per_m`, `relative_damping_n_s_per_m`): each arm adds
//! `K̄_r (e − e_partner) + B̄_r (ė − ė_partner)` in the horizontal plane to its own spring-damper,
//! so hands displaced alike feel K̄_d and hands displaced against each other K̄_d + 2 K̄_r. Checked
//! on the law's task force (linear in the spring term at rest), against the uncoupled law, and
//! `tracking_error` against the error the law itself reports.
#![allow(missing_docs)]

use attendant_control::impedance::{ImpedanceController, ImpedanceInput, TrackingError};
use attendant_model::robot::Side;

mod common;
use common::GRASP_Q;

const K_R: f64 = 450.0;
const B_R: f64 = 60.0;

fn arm(kr: f64, br: f64) -> ImpedanceController {
    let mut cfg = common::lowlevel_config();
    cfg.impedance.relative_stiffness_n_per_m = kr;
    cfg.impedance.relative_damping_n_s_per_m = br;
    cfg.impedance.horizontal_force_limit_n = 1e9; // the spring law alone
    ImpedanceController::new(cfg.impedance, &common::robot(), Side::Left, &GRASP_Q).expect("arm")
}

fn rot(yaw: f64, v: [f64; 3]) -> [f64; 3] {
    let (s, c) = yaw.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]]
}

fn partner(error_t: [f64; 3], rate_t: [f64; 3], frame_yaw_rad: f64) -> TrackingError {
    TrackingError {
        error_o_m: rot(frame_yaw_rad, error_t),
        error_rate_o_m_s: rot(frame_yaw_rad, rate_t),
    }
}

#[test]
fn hands_displaced_against_each_other_feel_k_plus_2_kr_and_alike_feel_k() {
    let k = common::lowlevel_config().impedance.stiffness_n_per_m;
    for yaw in [0.0, 0.7, -2.1] {
        let e = [0.012, -0.008, 0.0];
        let mut coupled = arm(K_R, B_R);
        let mut free = arm(0.0, 0.0);
        let i = common::resting_input(&mut coupled, GRASP_Q, e, yaw);
        let alone = free.step(&i, 1e-3);
        // partner displaced alike: the coupling term vanishes
        let alike = coupled.step(
            &ImpedanceInput {
                partner: Some(partner(e, [0.0; 3], yaw)),
                ..i
            },
            1e-3,
        );
        // partner displaced against: e − e_p = 2e, the spring is K + 2 K_r per axis
        let against = coupled.step(
            &ImpedanceInput {
                partner: Some(partner([-e[0], -e[1], 0.0], [0.0; 3], yaw)),
                ..i
            },
            1e-3,
        );
        // no partner: uncoupled
        let none = coupled.step(&i, 1e-3);
        for ax in 0..3 {
            assert!((alike.task_force_h_n[ax] - alone.task_force_h_n[ax]).abs() < 1e-9);
            assert!((none.task_force_h_n[ax] - alone.task_force_h_n[ax]).abs() < 1e-9);
        }
        // F* = −Λ M̄⁻¹ (K e + K_r (e − e_p)) at rest: the coupled force minus the uncoupled is
        // the uncoupled law's response to a displacement K_r 2e / K (Λ M̄⁻¹ is the same matrix);
        // checked through a second uncoupled solve at that displacement
        let scaled: [f64; 3] = std::array::from_fn(|ax| {
            if ax < 2 {
                e[ax] * (k[ax] + 2.0 * K_R) / k[ax]
            } else {
                e[ax]
            }
        });
        let mut free2 = arm(0.0, 0.0);
        let i2 = common::resting_input(&mut free2, GRASP_Q, scaled, yaw);
        let want = free2.step(&i2, 1e-3);
        for ax in 0..3 {
            assert!(
                (against.task_force_h_n[ax] - want.task_force_h_n[ax]).abs()
                    < 1e-7 * want.task_force_h_n[ax].abs().max(1.0),
                "yaw {yaw} axis {ax}: {} vs {}",
                against.task_force_h_n[ax],
                want.task_force_h_n[ax]
            );
        }
        // and the vertical axis is not coupled
        let vertical = coupled.step(
            &ImpedanceInput {
                partner: Some(partner([e[0], e[1], 0.05], [0.0; 3], yaw)),
                ..i
            },
            1e-3,
        );
        for ax in 0..3 {
            assert!((vertical.task_force_h_n[ax] - alone.task_force_h_n[ax]).abs() < 1e-9);
        }
    }
}

fn with_rate(c: &mut ImpedanceController, i: &ImpedanceInput, rate: [f64; 3]) -> [f64; 3] {
    let mut input = *i;
    input.partner = Some(partner([0.0; 3], rate, 0.3));
    c.step(&input, 1e-3).task_force_h_n
}

#[test]
fn the_relative_damper_acts_on_the_partners_error_rate() {
    // own hand at rest on its target (e = ė = 0), partner moving: F* = −Λ M̄⁻¹ B_r (0 − ė_p),
    // linear in ė_p and zero without the damper
    let mut coupled = arm(K_R, B_R);
    let mut springs_only = arm(K_R, 0.0);
    let i = common::resting_input(&mut coupled, GRASP_Q, [0.0; 3], 0.3);
    let base = coupled.step(&i, 1e-3).task_force_h_n;
    let f1 = with_rate(&mut coupled, &i, [0.05, 0.0, 0.0]);
    let f2 = with_rate(&mut coupled, &i, [0.10, 0.0, 0.0]);
    let f0 = with_rate(&mut springs_only, &i, [0.10, 0.0, 0.0]);
    let d1: Vec<f64> = (0..3).map(|k| f1[k] - base[k]).collect();
    let d2: Vec<f64> = (0..3).map(|k| f2[k] - base[k]).collect();
    assert!(
        d1[0] > 1.0,
        "a partner moving +x pulls this hand +x: {d1:?}"
    );
    for k in 0..3 {
        assert!(
            (d2[k] - 2.0 * d1[k]).abs() < 1e-7 * d2[k].abs().max(1.0),
            "{d1:?} {d2:?}"
        );
        assert!((f0[k] - base[k]).abs() < 1e-9, "no damper, no rate term");
    }
}

#[test]
fn tracking_error_is_the_error_the_law_reports() {
    let mut c = arm(K_R, B_R);
    for (offset, yaw) in [([0.02, -0.01, 0.005], 0.0), ([-0.03, 0.04, 0.0], 1.2)] {
        let mut i = common::resting_input(&mut c, GRASP_Q, offset, yaw);
        i.qd_rad_s = [0.1, -0.2, 0.05, 0.3, 0.0, -0.1, 0.2];
        let te = c.tracking_error(&i).expect("valid input");
        let out = c.step(&i, 1e-3);
        // {O} → {T}
        let e_t = rot(-yaw, te.error_o_m);
        let v_t = rot(-yaw, te.error_rate_o_m_s);
        for k in 0..3 {
            assert!(
                (e_t[k] - out.error_h_m[k]).abs() < 1e-12,
                "{e_t:?} {:?}",
                out.error_h_m
            );
            assert!((e_t[k] - offset[k]).abs() < 1e-9);
            // target at rest: ė is the hand's own velocity
            assert!((v_t[k] - out.ee_velocity_h_m_s[k]).abs() < 1e-12);
        }
        // an invalid sample has no error to share
        i.joints_valid = false;
        assert!(c.tracking_error(&i).is_none());
        i.joints_valid = true;
        i.q_rad[2] = f64::NAN;
        assert!(c.tracking_error(&i).is_none());
    }
}

#[test]
fn negative_relative_gains_are_refused() {
    let mut cfg = common::lowlevel_config();
    cfg.impedance.relative_stiffness_n_per_m = -1.0;
    let e = cfg.validate().expect_err("negative K_r");
    assert!(e.to_string().contains("relative_stiffness_n_per_m"), "{e}");
    let mut cfg = common::lowlevel_config();
    cfg.impedance.relative_damping_n_s_per_m = f64::NAN;
    let e = cfg.validate().expect_err("NaN B_r");
    assert!(e.to_string().contains("relative_damping_n_s_per_m"), "{e}");
}

/// Review findings: a partner error that is not finite is ignored (the arm runs uncoupled
/// instead of dropping to gravity compensation), and a held input (this arm's sample invalid)
/// does not carry the last tick's partner with it.
#[test]
fn a_bad_partner_or_a_held_input_runs_uncoupled() {
    let mut coupled = arm(K_R, B_R);
    let mut free = arm(0.0, 0.0);
    let i = common::resting_input(&mut coupled, GRASP_Q, [0.015, -0.005, 0.0], 0.4);
    let alone = free.step(&i, 1e-3).task_force_h_n;
    let mut bad = i;
    bad.partner = Some(TrackingError {
        error_o_m: [f64::NAN, 0.0, 0.0],
        error_rate_o_m_s: [0.0; 3],
    });
    let o = coupled.step(&bad, 1e-3);
    assert_eq!(o.status, attendant_control::impedance::ImpedanceStatus::Ok);
    for k in 0..3 {
        assert!(
            (o.task_force_h_n[k] - alone[k]).abs() < 1e-9,
            "{:?}",
            o.task_force_h_n
        );
    }
    // a coupled tick, then this arm's sample is lost: the held input runs without the partner
    let mut good = i;
    good.partner = Some(partner([-0.015, 0.005, 0.0], [0.0; 3], 0.4));
    let c = coupled.step(&good, 1e-3).task_force_h_n;
    assert!(
        (c[0] - alone[0]).abs() > 1.0,
        "the fixture couples: {c:?} vs {alone:?}"
    );
    let mut lost = good;
    lost.joints_valid = false;
    let h = coupled.step(&lost, 1e-3);
    assert_eq!(
        h.status,
        attendant_control::impedance::ImpedanceStatus::HeldLastGoodInput
    );
    for k in 0..3 {
        assert!(
            (h.task_force_h_n[k] - alone[k]).abs() < 1e-9,
            "{:?}",
            h.task_force_h_n
        );
    }
}
