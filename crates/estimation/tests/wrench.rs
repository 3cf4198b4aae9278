//! The end-effector force estimator against ground truth: a known force F on the end effector
//! gives the joint torques the sensors would read, `τ_m = [M q̈ + h]_a − J_aᵀ F` (computed here
//! with an independent instance of the model by RNEA), and the estimator must recover F.
#![allow(missing_docs)]

mod support;

use attendant_estimation::{
    BodyMotion, WrenchEstimator, WrenchEstimatorConfig, WrenchInput, WrenchStatus,
};
use attendant_interface::{ArmReadings, BallEncoders, ImuReading, Sample, SensorFrame};
use attendant_model::multibody::{MultibodyData, MultibodyModel};
use attendant_model::robot::{BODY_JOINTS, RobotDescription, Side};
use nalgebra::{Matrix6xX, Vector3};

const POSTURE: [f64; 7] = [0.06, 0.18, -0.37, 1.32, -0.04, 0.32, 0.11];

fn robot() -> RobotDescription {
    RobotDescription::load(&support::repo_root().join("config/robot/ballbot.toml")).expect("robot")
}

/// Independent ground truth: τ_m for a given motion and end-effector force.
struct Truth {
    model: MultibodyModel,
    data: MultibodyData,
    jac: Matrix6xX<f64>,
    body: [usize; 3],
    arm: [usize; 7],
    ee: usize,
}

/// A motion sample in "body then arm" order: [yaw, lean_x, lean_y, j1…j7].
#[derive(Clone, Copy, Debug)]
struct Motion {
    q: [f64; 10],
    qd: [f64; 10],
    qdd: [f64; 10],
}

impl Truth {
    fn new(robot: &RobotDescription, side: Side) -> Self {
        let model = robot.arm_model(side, &POSTURE).expect("arm model");
        let body = BODY_JOINTS.map(|n| model.joint_index(n).expect("body joint"));
        let names = side.joint_names();
        let arm = std::array::from_fn(|k| model.joint_index(&names[k]).expect("arm joint"));
        let ee = model.frame_index(&side.ee_frame()).expect("ee");
        let data = model.data();
        let jac = Matrix6xX::zeros(model.nv());
        Self {
            model,
            data,
            jac,
            body,
            arm,
            ee,
        }
    }

    fn to_model_order(&self, x: &[f64; 10]) -> Vec<f64> {
        let mut out = vec![0.0; self.model.nv()];
        for k in 0..3 {
            out[self.body[k]] = x[k];
        }
        for k in 0..7 {
            out[self.arm[k]] = x[3 + k];
        }
        out
    }

    fn measured_torque(&mut self, m: &Motion, force_o_n: &Vector3<f64>) -> [f64; 7] {
        let (q, v, a) = (
            self.to_model_order(&m.q),
            self.to_model_order(&m.qd),
            self.to_model_order(&m.qdd),
        );
        self.model.rnea(&mut self.data, &q, &v, &a).expect("rnea");
        self.model
            .frame_jacobian(&self.data, self.ee, &mut self.jac);
        std::array::from_fn(|k| {
            let c = self.arm[k];
            let jt_f: f64 = (0..3).map(|r| self.jac[(r, c)] * force_o_n[r]).sum();
            self.data.tau[c] - jt_f
        })
    }
}

fn input(m: &Motion, tau: [f64; 7]) -> WrenchInput {
    WrenchInput {
        body: BodyMotion {
            yaw_rad: m.q[0],
            lean_x_rad: m.q[1],
            lean_y_rad: m.q[2],
            yaw_rate_rad_s: m.qd[0],
            lean_x_rate_rad_s: m.qd[1],
            lean_y_rate_rad_s: m.qd[2],
        },
        q_rad: std::array::from_fn(|k| m.q[3 + k]),
        qd_rad_s: std::array::from_fn(|k| m.qd[3 + k]),
        tau_measured_n_m: tau,
        valid: true,
        ..Default::default()
    }
}

fn static_motion(yaw: f64) -> Motion {
    let mut q = [0.0; 10];
    q[0] = yaw;
    q[1] = 0.02;
    q[2] = -0.01;
    q[3..].copy_from_slice(&POSTURE);
    Motion {
        q,
        qd: [0.0; 10],
        qdd: [0.0; 10],
    }
}

fn rel_err(a: &[f64; 3], b: &Vector3<f64>) -> f64 {
    (Vector3::from(*a) - b).norm() / b.norm().max(1.0)
}

fn heading(f: &Vector3<f64>, yaw: f64) -> Vector3<f64> {
    let (s, c) = yaw.sin_cos();
    Vector3::new(c * f.x + s * f.y, -s * f.x + c * f.y, f.z)
}

#[test]
fn static_force_is_recovered_exactly_for_both_arms() {
    let robot = robot();
    for side in Side::BOTH {
        let mut truth = Truth::new(&robot, side);
        let mut est =
            WrenchEstimator::new(WrenchEstimatorConfig::default(), &robot, side, &POSTURE)
                .expect("estimator");
        let yaw = 0.7;
        let m = static_motion(yaw);
        for f in [
            Vector3::new(12.0, -5.0, 30.0),
            Vector3::new(-40.0, 8.0, -3.0),
            Vector3::zeros(),
        ] {
            est.reset();
            let out = est.step(&input(&m, truth.measured_torque(&m, &f)), 1e-3);
            assert_eq!(
                out.status,
                WrenchStatus::Ok,
                "{side:?}: s_min {}",
                out.min_singular_value_m
            );
            let e = rel_err(&out.force_o_n, &f);
            let eh = rel_err(&out.force_h_n, &heading(&f, yaw));
            eprintln!(
                "{side:?} static F = {f:?}: error {e:.1e} ({{O}}), {eh:.1e} ({{H}}); s_min(J_a) = {:.3} m; unexplained torque {:.1e} N·m",
                out.min_singular_value_m, out.unexplained_torque_n_m
            );
            assert!(
                e <= 1e-9 && eh <= 1e-9,
                "{side:?}: {:?} vs {f:?}",
                out.force_o_n
            );
            assert!(out.unexplained_torque_n_m < 1e-9);
            // first sample: the moving average equals the raw value
            assert!(rel_err(&out.force_filtered_o_n, &f) <= 1e-9);
        }
    }
}

#[test]
fn moving_arm_quasi_static_force_is_recovered_exactly() {
    // q̇ ≠ 0 with q̈ = 0: the Coriolis and centrifugal part of h (body rates included) is modelled
    let robot = robot();
    let side = Side::Left;
    let mut truth = Truth::new(&robot, side);
    let mut est = WrenchEstimator::new(WrenchEstimatorConfig::default(), &robot, side, &POSTURE)
        .expect("est");
    let mut m = static_motion(-2.0);
    m.qd = [0.3, 0.1, -0.15, 0.4, -0.3, 0.5, 0.6, -0.7, 0.8, -0.5];
    let f = Vector3::new(25.0, 10.0, -15.0);
    let out = est.step(&input(&m, truth.measured_torque(&m, &f)), 1e-3);
    let e = rel_err(&out.force_o_n, &f);
    eprintln!("moving arm, quasi-static: error {e:.1e}");
    assert!(e <= 1e-9, "{:?} vs {f:?}", out.force_o_n);
    // and the velocity terms matter: ignoring them (q̇ = 0 in the input) is visibly wrong
    let mut blind = input(&m, truth.measured_torque(&m, &f));
    blind.qd_rad_s = [0.0; 7];
    blind.body.yaw_rate_rad_s = 0.0;
    blind.body.lean_x_rate_rad_s = 0.0;
    blind.body.lean_y_rate_rad_s = 0.0;
    let wrong = est.step(&blind, 1e-3);
    let ew = (Vector3::from(wrong.force_o_n) - f).norm();
    eprintln!("  the same torques read with q̇ = 0: error {ew:.3} N");
    assert!(ew > 0.05);
}

#[test]
fn accelerating_arm_is_recovered_with_acceleration_compensation() {
    let robot = robot();
    let side = Side::Right;
    let mut truth = Truth::new(&robot, side);
    let cfg = WrenchEstimatorConfig {
        acceleration_compensation: true,
        acceleration_cutoff_hz: 20.0,
        ..Default::default()
    };
    let mut est = WrenchEstimator::new(cfg, &robot, side, &POSTURE).expect("est");
    let mut plain = WrenchEstimator::new(WrenchEstimatorConfig::default(), &robot, side, &POSTURE)
        .expect("est");
    // constant joint accelerations: q̇ is linear in t, so its finite difference is exact and the
    // low-pass converges geometrically to q̈
    let m0 = static_motion(0.3);
    let qd0 = [0.1, 0.05, -0.05, 0.2, -0.1, 0.15, 0.25, -0.2, 0.3, -0.1];
    let qdd = [0.4, 0.3, -0.2, 1.0, -0.8, 0.9, 1.2, -1.1, 1.5, -0.7];
    let f = Vector3::new(-20.0, 15.0, 35.0);
    let dt = 1e-3;
    let mut last = (0.0, 0.0);
    for k in 0..500 {
        let t = k as f64 * dt;
        let m = Motion {
            q: std::array::from_fn(|i| m0.q[i] + qd0[i] * t + 0.5 * qdd[i] * t * t),
            qd: std::array::from_fn(|i| qd0[i] + qdd[i] * t),
            qdd,
        };
        let tau = truth.measured_torque(&m, &f);
        let out = est.step(&input(&m, tau), dt);
        let quasi = plain.step(&input(&m, tau), dt);
        last = (
            rel_err(&out.force_o_n, &f),
            (Vector3::from(quasi.force_o_n) - f).norm(),
        );
        if k == 10 || k == 50 {
            eprintln!("accelerating arm, tick {k}: relative error {:.1e}", last.0);
        }
    }
    eprintln!(
        "accelerating arm after 0.5 s: relative error {:.1e} with compensation; quasi-static estimate off by {:.3} N",
        last.0, last.1
    );
    assert!(last.0 <= 1e-9, "error {}", last.0);
    assert!(last.1 > 0.1, "the test should exercise the inertial term");
}

#[test]
fn moving_average_has_the_expected_values_and_lag() {
    let robot = robot();
    let side = Side::Left;
    let mut truth = Truth::new(&robot, side);
    let n = 10;
    let cfg = WrenchEstimatorConfig {
        window_samples: n,
        ..Default::default()
    };
    let mut est = WrenchEstimator::new(cfg, &robot, side, &POSTURE).expect("est");
    let m = static_motion(0.0);
    let f1 = Vector3::new(10.0, 0.0, 5.0);
    let f2 = Vector3::new(-30.0, 20.0, 5.0);
    let tau1 = truth.measured_torque(&m, &f1);
    let tau2 = truth.measured_torque(&m, &f2);
    for _ in 0..2 * n {
        est.step(&input(&m, tau1), 1e-3);
    }
    // a step: after j new samples the mean is f1 + (j/N)(f2 − f1), reaching f2 at j = N
    for j in 1..=n + 3 {
        let out = est.step(&input(&m, tau2), 1e-3);
        let w = (j.min(n)) as f64 / n as f64;
        let expect = f1 + (f2 - f1) * w;
        assert!(
            rel_err(&out.force_filtered_o_n, &expect) <= 1e-9,
            "j {j}: {:?}",
            out.force_filtered_o_n
        );
        assert!(rel_err(&out.force_o_n, &f2) <= 1e-9);
    }
    // a ramp F(k) = F0 + r k: once the window is full the mean lags by (N − 1)/2 samples
    est.reset();
    let (f0, r) = (Vector3::new(5.0, -5.0, 10.0), Vector3::new(0.5, 0.25, -0.1));
    let mut lag = 0.0;
    for k in 0..3 * n {
        let fk = f0 + r * k as f64;
        let out = est.step(&input(&m, truth.measured_torque(&m, &fk)), 1e-3);
        if k >= n {
            let expect = f0 + r * (k as f64 - (n as f64 - 1.0) / 2.0);
            assert!(rel_err(&out.force_filtered_o_n, &expect) <= 1e-9, "k {k}");
            lag = (fk.x - out.force_filtered_o_n[0]) / r.x;
        }
    }
    eprintln!(
        "moving average, N = {n}: ramp lag {lag:.6} samples (expected {})",
        (n - 1) as f64 / 2.0
    );
    assert!((lag - (n as f64 - 1.0) / 2.0).abs() < 1e-6);
}

#[test]
fn damping_near_a_singularity_is_reported() {
    let robot = robot();
    let side = Side::Left;
    let mut truth = Truth::new(&robot, side);
    // a threshold above any singular value of this arm forces the damped branch
    let cfg = WrenchEstimatorConfig {
        singular_value_threshold_m: 5.0,
        max_damping_m2: 0.05,
        ..Default::default()
    };
    let mut est = WrenchEstimator::new(cfg, &robot, side, &POSTURE).expect("est");
    let m = static_motion(0.0);
    let f = Vector3::new(10.0, 10.0, 10.0);
    let out = est.step(&input(&m, truth.measured_torque(&m, &f)), 1e-3);
    assert_eq!(out.status, WrenchStatus::NearSingular);
    assert!(out.damping_m2 > 0.0 && out.force_o_n.iter().all(|v| v.is_finite()));
    // damped least squares shrinks the estimate
    assert!(Vector3::from(out.force_o_n).norm() < f.norm());
    // a stretched arm (elbow straight) is close to singular
    let mut stretched = static_motion(0.0);
    stretched.q[3..].copy_from_slice(&[0.0; 7]);
    let mut plain = WrenchEstimator::new(WrenchEstimatorConfig::default(), &robot, side, &POSTURE)
        .expect("est");
    let o = plain.step(
        &input(&stretched, truth.measured_torque(&stretched, &f)),
        1e-3,
    );
    eprintln!(
        "posture s_min(J_a) = {:.3} m; all joints at 0: s_min = {:.4} m, status {:?}, |F̂| = {:.2} N",
        out.min_singular_value_m,
        o.min_singular_value_m,
        o.status,
        Vector3::from(o.force_o_n).norm()
    );
    assert!(o.force_o_n.iter().all(|v| v.is_finite()));
}

#[test]
fn input_from_a_sensor_frame() {
    let mut frame = SensorFrame {
        imu: Sample {
            value: ImuReading {
                yaw_rad: 0.5,
                lean_x_rate_rad_s: 0.1,
                ..Default::default()
            },
            stamp_s: 0.0,
            valid: true,
        },
        arms: Sample {
            value: ArmReadings {
                q_rad: [[1.0; 7], [2.0; 7]],
                qd_rad_s: [[3.0; 7], [4.0; 7]],
                tau_n_m: [[5.0; 7], [6.0; 7]],
            },
            stamp_s: 0.0,
            valid: true,
        },
        ..Default::default()
    };
    let right = WrenchInput::from_sensor_frame(&frame, Side::Right, 0.1);
    assert!(right.valid && right.q_rad[0] == 2.0 && right.tau_measured_n_m[6] == 6.0);
    assert!(right.body.yaw_rad == 0.5 && right.body.lean_x_rate_rad_s == 0.1);
    // no ball sample in this frame: the ball velocity is stale
    assert!(!right.ball_velocity_valid);
    frame.ball = Sample {
        value: BallEncoders {
            ball_rel_x_rate_rad_s: 2.0,
            ball_rel_y_rate_rad_s: -1.0,
            ..Default::default()
        },
        stamp_s: 0.0,
        valid: true,
    };
    let right = WrenchInput::from_sensor_frame(&frame, Side::Right, 0.1);
    assert!(right.ball_velocity_valid);
    // {H}: r (ψ̇ + φ̇) = 0.1 (2.0 + 0.1) = 0.21 along x_H, 0.1 (−1.0 + 0) = −0.1 along y_H;
    // rotated by the yaw 0.5 into {I}
    let (s, c) = 0.5f64.sin_cos();
    let expect = [c * 0.21 + s * 0.1, s * 0.21 - c * 0.1];
    for k in 0..2 {
        assert!((right.ball_velocity_o_m_s[k] - expect[k]).abs() < 1e-15);
    }
    frame.imu.valid = false;
    let left = WrenchInput::from_sensor_frame(&frame, Side::Left, 0.1);
    assert!(!left.valid && !left.ball_velocity_valid);
}

/// Independent formulation of a translating ball: the simulator's rolling tree (ball x, y
/// prismatic joints under the body, 19 DoF, `attendant_sim::plant`) gives the torque sensors'
/// reading for a constant ball acceleration, body and arm accelerations and a known force; the
/// estimator's 10-DoF model rooted at the ball centre must recover the force once it is told
/// the ball velocity (base acceleration compensation) and the joint rates.
#[test]
fn accelerating_ball_is_recovered_with_base_acceleration_compensation() {
    use attendant_sim::plant::{Plant, PlantConfig};
    let robot = robot();
    let plant = Plant::new(&robot, None, PlantConfig::default()).expect("plant");
    let full = plant.model();
    let ix = plant.index();
    let mut data = full.data();
    let mut jac = Matrix6xX::zeros(full.nv());
    for side in Side::BOTH {
        let s = match side {
            Side::Left => 0,
            Side::Right => 1,
        };
        let ee = full.frame_index(&side.ee_frame()).expect("ee");
        let cfg = |base: bool| WrenchEstimatorConfig {
            acceleration_compensation: true,
            acceleration_cutoff_hz: 20.0,
            base_acceleration_compensation: base,
            base_acceleration_cutoff_hz: 20.0,
            ..Default::default()
        };
        let mut est = WrenchEstimator::new(cfg(true), &robot, side, &POSTURE).expect("est");
        let mut no_base = WrenchEstimator::new(cfg(false), &robot, side, &POSTURE).expect("est");
        // body then arm order, as `Motion`; the other arm rests at POSTURE
        let m0 = static_motion(0.4);
        let qd0 = [0.1, 0.05, -0.05, 0.2, -0.1, 0.15, 0.25, -0.2, 0.3, -0.1];
        let qdd = [0.3, 0.4, -0.3, 0.8, -0.6, 0.7, 1.0, -0.9, 1.1, -0.5];
        let ball_v0 = [0.15, -0.05];
        let ball_a = [0.6, -0.4];
        let f = Vector3::new(-25.0, 10.0, 30.0);
        let dt = 1e-3;
        let mut last = (0.0, 0.0);
        for k in 0..500 {
            let t = k as f64 * dt;
            let q: [f64; 10] = std::array::from_fn(|i| m0.q[i] + qd0[i] * t + 0.5 * qdd[i] * t * t);
            let qd: [f64; 10] = std::array::from_fn(|i| qd0[i] + qdd[i] * t);
            let bv = [ball_v0[0] + ball_a[0] * t, ball_v0[1] + ball_a[1] * t];
            let (mut fq, mut fv, mut fa) = (
                vec![0.0; full.nv()],
                vec![0.0; full.nv()],
                vec![0.0; full.nv()],
            );
            fq[ix.ball_x] = ball_v0[0] * t + 0.5 * ball_a[0] * t * t;
            fq[ix.ball_y] = ball_v0[1] * t + 0.5 * ball_a[1] * t * t;
            fv[ix.ball_x] = bv[0];
            fv[ix.ball_y] = bv[1];
            fa[ix.ball_x] = ball_a[0];
            fa[ix.ball_y] = ball_a[1];
            for (k, j) in [ix.yaw, ix.lean_x, ix.lean_y].into_iter().enumerate() {
                fq[j] = q[k];
                fv[j] = qd[k];
                fa[j] = qdd[k];
            }
            for j in 0..7 {
                fq[ix.arm[s][j]] = q[3 + j];
                fv[ix.arm[s][j]] = qd[3 + j];
                fa[ix.arm[s][j]] = qdd[3 + j];
                fq[ix.arm[1 - s][j]] = POSTURE[j];
            }
            full.rnea(&mut data, &fq, &fv, &fa).expect("rnea");
            full.frame_jacobian(&data, ee, &mut jac);
            let tau: [f64; 7] = std::array::from_fn(|j| {
                let c = ix.arm[s][j];
                let jt_f: f64 = (0..3).map(|r| jac[(r, c)] * f[r]).sum();
                data.tau[c] - jt_f
            });
            let m = Motion { q, qd, qdd };
            let mut inp = input(&m, tau);
            inp.ball_velocity_o_m_s = bv;
            inp.ball_velocity_valid = true;
            let out = est.step(&inp, dt);
            let plain = no_base.step(&inp, dt);
            last = (
                rel_err(&out.force_o_n, &f),
                (Vector3::from(plain.force_o_n) - f).norm(),
            );
        }
        let a = est.ball_acceleration_o_m_s2();
        eprintln!(
            "{side:?}: accelerating ball after 0.5 s: relative error {:.1e} with the base term \
             (a_O = [{:.6}, {:.6}]); without it off by {:.3} N",
            last.0, a[0], a[1], last.1
        );
        assert!(last.0 <= 1e-9, "error {}", last.0);
        assert!(
            (a[0] - ball_a[0]).abs() < 1e-9 && (a[1] - ball_a[1]).abs() < 1e-9,
            "ball acceleration {a:?}"
        );
        // the arm's own inertia at 0.72 m/s² is several newtons: the test exercises the term
        assert!(last.1 > 2.0, "without the base term off by only {}", last.1);
    }
}

#[test]
fn a_stale_ball_velocity_holds_the_base_acceleration() {
    let robot = robot();
    let cfg = WrenchEstimatorConfig {
        base_acceleration_compensation: true,
        ..Default::default()
    };
    let mut est = WrenchEstimator::new(cfg, &robot, Side::Left, &POSTURE).expect("est");
    let m = static_motion(0.0);
    let mut inp = input(&m, [0.0; 7]);
    inp.ball_velocity_valid = true;
    for k in 0..300 {
        inp.ball_velocity_o_m_s = [0.5 * k as f64 * 1e-3, 0.0];
        let _ = est.step(&inp, 1e-3);
    }
    let held = est.ball_acceleration_o_m_s2();
    assert!((held[0] - 0.5).abs() < 1e-3, "{held:?}");
    // a dropped sample, then a NaN, then a jump after the gap: the jump is not differentiated
    inp.ball_velocity_valid = false;
    inp.ball_velocity_o_m_s = [9.0, 9.0];
    let out = est.step(&inp, 1e-3);
    assert_eq!(out.status, WrenchStatus::Ok);
    assert_eq!(est.ball_acceleration_o_m_s2(), held);
    inp.ball_velocity_valid = true;
    inp.ball_velocity_o_m_s = [f64::NAN, 0.0];
    let out = est.step(&inp, 1e-3);
    assert!(out.force_o_n.iter().all(|v| v.is_finite()));
    assert_eq!(est.ball_acceleration_o_m_s2(), held);
    inp.ball_velocity_o_m_s = [3.0, 0.0];
    let _ = est.step(&inp, 1e-3);
    assert_eq!(est.ball_acceleration_o_m_s2(), held);
    let _ = est.step(&inp, 1e-3);
    assert!(est.ball_acceleration_o_m_s2()[0] < held[0]);
}

#[test]
fn a_damped_solve_flags_the_window_until_it_has_passed() {
    // the flag must cover exactly the samples whose moving average holds a damped solve: set
    // by the damped sample, kept for the window's other N − 1 samples, cleared after
    let robot = robot();
    let side = Side::Right;
    let mut truth = Truth::new(&robot, side);
    let window = 10;
    let cfg = WrenchEstimatorConfig {
        window_samples: window,
        ..Default::default()
    };
    let mut est = WrenchEstimator::new(cfg, &robot, side, &POSTURE).expect("est");
    let f = Vector3::new(-5.0, 20.0, -15.0);
    let regular = static_motion(0.0);
    let mut stretched = static_motion(0.0);
    stretched.q[3..].copy_from_slice(&[0.0; 7]);
    for _ in 0..3 * window {
        let o = est.step(&input(&regular, truth.measured_torque(&regular, &f)), 1e-3);
        assert_eq!(o.status, WrenchStatus::Ok);
        assert!(!o.window_damped, "a regular posture never flags the window");
    }
    let o = est.step(
        &input(&stretched, truth.measured_torque(&stretched, &f)),
        1e-3,
    );
    assert_eq!(o.status, WrenchStatus::NearSingular);
    assert!(o.window_damped);
    // the damped estimate is short of the applied force
    assert!(Vector3::from(o.force_o_n).norm() < 0.9 * f.norm());
    for k in 1..=window {
        let o = est.step(&input(&regular, truth.measured_torque(&regular, &f)), 1e-3);
        assert_eq!(o.status, WrenchStatus::Ok);
        assert_eq!(
            o.window_damped,
            k < window,
            "sample {k} after the damped one (window {window})"
        );
    }
    // a reset forgets it
    est.step(
        &input(&stretched, truth.measured_torque(&stretched, &f)),
        1e-3,
    );
    est.reset();
    let o = est.step(&input(&regular, truth.measured_torque(&regular, &f)), 1e-3);
    assert!(!o.window_damped);
}
