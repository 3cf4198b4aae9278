//! Across an IMU gap the balancer dead-reckons the lean; with `dead_reckon_with_model` and a
//! [`LeanResponseModel`] it follows `φ̈ = k_g (φ − φ₀) − k_τ (τ − τ₀)` from the gap's start
//! (docs/balancing.md "Across an IMU gap"; checked against the multibody simulator in
//! `crates/experiments/tests/imu_gap_dead_reckoning.rs`). Here: the rule's limits and its
//! configuration errors.
#![allow(missing_docs)]

use attendant_control::balance::{
    BalanceCommand, BalanceConfig, BalanceInput, BalanceOutput, Balancer, LeanResponseModel,
};
use attendant_control::lowlevel::lean_model_at;
use attendant_interface::{BallEncoders, ImuReading};

mod common;

const DT: f64 = 0.002;

fn config(with_model: bool) -> BalanceConfig {
    BalanceConfig {
        dead_reckon_with_model: with_model,
        ..common::lowlevel_config().balance
    }
}

/// 50 ticks of a measured body leaning 0.02 rad forward at 0.05 rad/s, then 100 ticks (0.2 s)
/// without the IMU while the command steps to a 0.1 rad lean; per tick the balancer's output
/// and the body it believes in.
fn gap_run(b: &mut Balancer) -> Vec<(BalanceOutput, ImuReading)> {
    let mut out = Vec::new();
    for k in 0..150 {
        let measured = k < 50;
        let t = k as f64 * DT;
        let input = BalanceInput {
            imu: ImuReading {
                lean_x_rad: 0.02 + 0.05 * t,
                lean_x_rate_rad_s: 0.05,
                ..Default::default()
            },
            imu_valid: measured,
            ball: BallEncoders::default(),
            ball_valid: true,
            com_offset_rad: [0.0; 2],
            command: BalanceCommand {
                com_lean_rad: [if measured { 0.0 } else { 0.1 }, 0.0],
                release_position: true,
                ..Default::default()
            },
        };
        let o = b.step(&input, DT);
        out.push((o, b.body_estimate()));
    }
    out
}

fn model() -> LeanResponseModel {
    lean_model_at(&common::robot(), &[common::GRASP_Q; 2]).expect("lean model")
}

#[test]
fn without_a_model_or_with_the_flag_off_the_gap_is_carried_at_the_last_rates() {
    let plain = gap_run(&mut Balancer::new(config(false)).expect("balancer"));
    // the flag alone, without a model, changes nothing
    let flag_only = gap_run(&mut Balancer::new(config(true)).expect("balancer"));
    // a model with the flag off changes nothing
    let model_off =
        gap_run(&mut Balancer::with_lean_model(config(false), model()).expect("balancer"));
    // zero gains: the rule reduces to constant rates
    let zero = gap_run(
        &mut Balancer::with_lean_model(config(true), LeanResponseModel::default())
            .expect("balancer"),
    );
    for other in [&flag_only, &model_off, &zero] {
        assert_eq!(&plain, other);
    }
    // and the constant-rate rule is what it says: 0.05 rad/s on from the last sample
    let last = plain.last().expect("ran").1;
    assert_eq!(last.lean_x_rate_rad_s, 0.05);
    assert!((last.lean_x_rad - (0.02 + 0.05 * 149.0 * DT)).abs() < 1e-12);
}

#[test]
fn with_the_model_the_balancers_own_torque_moves_the_dead_reckoned_lean() {
    let m = model();
    let run = gap_run(&mut Balancer::with_lean_model(config(true), m).expect("balancer"));
    let plain = gap_run(&mut Balancer::new(config(false)).expect("balancer"));
    // identical while measured
    assert_eq!(run[..50], plain[..50]);
    let tau0 = run[49].0.ball_torque_n_m[0];
    // one tick into the gap the rate has not changed yet (the torque applied after the last
    // sample is the anchor), the next moves by −k_τ Δτ dt exactly (φ − φ₀ is one tick of rate)
    assert_eq!(run[50].1.lean_x_rate_rad_s, 0.05);
    let dtau = run[50].0.ball_torque_n_m[0] - tau0;
    let dphi = run[50].1.lean_x_rad - run[49].1.lean_x_rad;
    let expected =
        0.05 + (m.gravity_gain_1_s2[0] * dphi - m.torque_gain_rad_s2_per_n_m[0] * dtau) * DT;
    assert!(
        (run[51].1.lean_x_rate_rad_s - expected).abs() < 1e-12,
        "{} vs {expected}",
        run[51].1.lean_x_rate_rad_s
    );
    // the forward lean command makes the balancer roll the ball back from under the body (its
    // torque falls to the limit): the body tips forward, so 20 ms into the gap the believed
    // lean rate has grown tenfold — at the last rates it would stay at 0.05 rad/s
    assert_eq!(run[50].0.ball_torque_n_m[0], -60.0, "tau0 {tau0}");
    assert!(
        run[60].1.lean_x_rate_rad_s > 0.5,
        "rate {}",
        run[60].1.lean_x_rate_rad_s
    );
    let end = run.last().expect("ran");
    // the other plane saw no torque change and stays at rest
    assert_eq!(end.1.lean_y_rad, 0.0);
    assert_eq!(end.1.lean_y_rate_rad_s, 0.0);
    // the next measured sample replaces the belief and re-anchors the next gap
    let mut b = Balancer::with_lean_model(config(true), m).expect("balancer");
    let _ = gap_run(&mut b);
    let _ = b.step(
        &BalanceInput {
            imu: ImuReading::default(),
            imu_valid: true,
            ball_valid: true,
            ..Default::default()
        },
        DT,
    );
    assert_eq!(b.body_estimate(), ImuReading::default());
}

#[test]
fn a_negative_or_non_finite_model_gain_is_a_named_error() {
    for (bad, field) in [
        (
            LeanResponseModel {
                gravity_gain_1_s2: [40.0, -1.0],
                torque_gain_rad_s2_per_n_m: [0.4, 0.4],
            },
            "lean_model.gravity_gain_1_s2",
        ),
        (
            LeanResponseModel {
                gravity_gain_1_s2: [40.0, 40.0],
                torque_gain_rad_s2_per_n_m: [f64::NAN, 0.4],
            },
            "lean_model.torque_gain_rad_s2_per_n_m",
        ),
    ] {
        let e = Balancer::with_lean_model(config(true), bad).expect_err("rejected");
        assert_eq!(e.field, field, "{e:?}");
    }
}
