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

/// The shipped balancer with the model on or off; the gap starts from the last sample at rest
/// (`dead_reckon_filter_hz = 0`: the rule these tests check exactly).
fn config(with_model: bool) -> BalanceConfig {
    BalanceConfig {
        dead_reckon_with_model: with_model,
        dead_reckon_filter_hz: 0.0,
        ..common::lowlevel_config().balance
    }
}

/// The shipped balancer, model and gap-start filters on.
fn filtered_config() -> BalanceConfig {
    let c = common::lowlevel_config().balance;
    assert!(c.dead_reckon_with_model && c.dead_reckon_filter_hz > 0.0);
    c
}

/// `measured` ticks of the IMU reading `imu(k)`, then one tick without it; the body the
/// balancer believes in at the end. Zero command, encoders at rest.
fn believed_after_gap_start(
    b: &mut Balancer,
    measured: usize,
    imu: impl Fn(usize) -> ImuReading,
) -> ImuReading {
    for k in 0..=measured {
        let input = BalanceInput {
            imu: imu(k),
            imu_valid: k < measured,
            ball_valid: true,
            command: BalanceCommand {
                release_position: true,
                ..Default::default()
            },
            ..Default::default()
        };
        let _ = b.step(&input, DT);
    }
    b.body_estimate()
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

#[test]
fn a_gap_carries_the_lean_acceleration_measured_before_it() {
    // a body tipping at 1 rad/s² and measured without noise; zero model gains, so that the
    // carried acceleration is all that moves the belief across the gap
    let a = 1.0;
    let imu = |k: usize| {
        let t = k as f64 * DT;
        ImuReading {
            lean_x_rad: 0.02 + 0.5 * a * t * t,
            lean_x_rate_rad_s: a * t,
            ..Default::default()
        }
    };
    let gap_ticks = 50;
    // 0.5 s measured: the filter (3 Hz shipped, α = 0.037 per tick) converges to 1e-4
    const MEASURED: usize = 250;
    let run = |cfg: BalanceConfig| {
        let mut b = Balancer::with_lean_model(cfg, LeanResponseModel::default()).expect("ok");
        let _ = believed_after_gap_start(&mut b, MEASURED, imu);
        for _ in 1..gap_ticks {
            let _ = b.step(
                &BalanceInput {
                    imu_valid: false,
                    ball_valid: true,
                    ..Default::default()
                },
                DT,
            );
        }
        b.body_estimate()
    };
    let filtered = run(filtered_config());
    let at_rest = run(config(true));
    // the filter has converged to 1 rad/s² within the 0.5 s measured: the belief's rate grows
    // on at a through the gap, as the body's does
    let end_t = (MEASURED + gap_ticks - 1) as f64 * DT;
    let true_rate = a * end_t;
    assert!(
        (filtered.lean_x_rate_rad_s - true_rate).abs() < 0.01 * true_rate,
        "rate {} vs {true_rate}",
        filtered.lean_x_rate_rad_s
    );
    // from rest the rate stays at the last sample's
    assert!((at_rest.lean_x_rate_rad_s - a * (MEASURED - 1) as f64 * DT).abs() < 1e-12);
    let true_lean = 0.02 + 0.5 * a * end_t * end_t;
    assert!(
        (filtered.lean_x_rad - true_lean).abs() < 0.2 * (at_rest.lean_x_rad - true_lean).abs(),
        "lean {} / {} vs {true_lean}",
        filtered.lean_x_rad,
        at_rest.lean_x_rad
    );
}

#[test]
fn a_gap_starts_from_the_filtered_lean_not_the_last_noisy_sample() {
    // a body at rest at 0.02 rad, read with 0.0015 rad and 0.006 rad/s of white noise (the
    // shipped IMU's ×3); over 300 noise draws, the believed lean one tick into the gap
    let (sigma_lean, sigma_rate) = (0.0015, 0.006);
    let mut gauss = gaussian(7);
    let (mut sq_filtered, mut sq_raw) = (0.0, 0.0);
    let trials = 300;
    // 0.5 s measured: the complementary filter forgets its first sample
    const MEASURED: usize = 250;
    for _ in 0..trials {
        let noise: Vec<(f64, f64)> = (0..=MEASURED).map(|_| (gauss(), gauss())).collect();
        let imu = |k: usize| ImuReading {
            lean_x_rad: 0.02 + sigma_lean * noise[k].0,
            lean_x_rate_rad_s: sigma_rate * noise[k].1,
            ..Default::default()
        };
        let m = model();
        let f = believed_after_gap_start(
            &mut Balancer::with_lean_model(filtered_config(), m).expect("ok"),
            MEASURED,
            imu,
        );
        let r = believed_after_gap_start(
            &mut Balancer::with_lean_model(config(true), m).expect("ok"),
            MEASURED,
            imu,
        );
        sq_filtered += (f.lean_x_rad - 0.02).powi(2);
        sq_raw += (r.lean_x_rad - 0.02).powi(2);
    }
    let (rms_f, rms_r) = (
        (sq_filtered / trials as f64).sqrt(),
        (sq_raw / trials as f64).sqrt(),
    );
    // expected: the raw start ≈ sqrt(σ_l² + (σ_r dt)²) ≈ 1.5 mrad; the complementary filter
    // with α = 1 − exp(−2π f dt) passes sqrt(α/(2 − α)) σ_l of the attitude noise (the gyro's
    // share, σ_r dt / sqrt(α (2 − α)), is a tenth of it): 0.21 mrad at the shipped 3 Hz
    assert!(
        (rms_r - sigma_lean).abs() < 0.15 * sigma_lean,
        "raw start {rms_r}"
    );
    let f_hz = filtered_config().dead_reckon_filter_hz;
    let alpha = 1.0 - (-2.0 * std::f64::consts::PI * f_hz * DT).exp();
    let predicted = (alpha / (2.0 - alpha)).sqrt() * sigma_lean;
    assert!(
        (rms_f - predicted).abs() < 0.2 * predicted,
        "filtered {rms_f} vs predicted {predicted} (raw {rms_r})"
    );
    println!(
        "start of the gap, RMS lean error: {rms_f:.5} rad filtered, {rms_r:.5} from the last sample"
    );
}

/// One plane of the balancer's own linear lean model as the plant, closed through the balancer
/// (`φ̈ = k_g φ − k_τ τ + d`, semi-implicit Euler at the balancer's tick; the ball encoders at
/// rest), a constant push `d` the balancer's mean torque holds, IMU noise of ×3 the shipped
/// (0.0015 rad, 0.006 rad/s), a 0.01 rad lean-command step at 0.8 s and an IMU gap of 90 ticks
/// (0.18 s) from 0.85 s, while the body still answers the step. Returns |believed − true| lean
/// at the gap's end, rad.
fn closed_loop_gap_error(cfg: BalanceConfig, seed: u8) -> f64 {
    let m = model();
    let mut gauss = gaussian(seed);
    let (kg, kt) = (m.gravity_gain_1_s2[0], m.torque_gain_rad_s2_per_n_m[0]);
    let d = 2.0; // rad/s²: ≈ 4.4 N·m of mean torque
    let mut b = Balancer::with_lean_model(cfg, m).expect("balancer");
    let (mut phi, mut phid) = (0.0_f64, 0.0_f64);
    let gap = 425..515;
    for k in 0..515 {
        let t = k as f64 * DT;
        let input = BalanceInput {
            imu: ImuReading {
                lean_x_rad: phi + 0.0015 * gauss(),
                lean_x_rate_rad_s: phid + 0.006 * gauss(),
                ..Default::default()
            },
            imu_valid: !gap.contains(&k),
            ball_valid: true,
            command: BalanceCommand {
                com_lean_rad: [if t >= 0.8 { 0.01 } else { 0.0 }, 0.0],
                release_position: true,
                ..Default::default()
            },
            ..Default::default()
        };
        let tau = b.step(&input, DT).ball_torque_n_m[0];
        phid += (kg * phi - kt * tau + d) * DT;
        phi += phid * DT;
    }
    // the belief after the last gap tick against the body after that tick's torque
    (b.body_estimate().lean_x_rad + b.body_estimate().lean_x_rate_rad_s * DT - phi).abs()
}

#[test]
fn across_a_gap_in_closed_loop_the_filtered_start_stays_nearer_the_body() {
    let rms = |cfg: BalanceConfig| {
        let n = 60;
        ((1..=n)
            .map(|s| closed_loop_gap_error(cfg, s as u8).powi(2))
            .sum::<f64>()
            / n as f64)
            .sqrt()
    };
    let filtered = rms(filtered_config());
    let at_rest = rms(config(true));
    println!(
        "closed loop, lean error at the gap's end (RMS of 60 noise draws): {filtered:.5} rad filtered, {at_rest:.5} from the last sample at rest"
    );
    // measured: 0.0040 rad filtered at 3 Hz (0.0056 at 5 Hz, 0.0094 at 10),
    // 0.0185 from the last sample at rest
    assert!(filtered < 0.3 * at_rest, "{filtered} vs {at_rest}");
}

/// Standard normal draws from a seeded ChaCha stream (the simulator's noise source).
fn gaussian(seed: u8) -> impl FnMut() -> f64 {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::from_seed([seed; 32]);
    move || rng.sample(rand_distr::StandardNormal)
}
