//! The planar ball–body model (Sec. II, Nagarajan et al.) against its analytic properties.
#![allow(missing_docs)]

use attendant_model::ballbot::{BodyForce, PlanarBallbotParams, PlanarBallbotState, YawState};
use attendant_model::robot::RobotDescription;
use nalgebra::Matrix4;

fn robot() -> RobotDescription {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robot/ballbot.toml");
    RobotDescription::load(&path).expect("robot loads")
}

fn plane(frictionless: bool) -> PlanarBallbotParams {
    let r = robot();
    let q0 = vec![0.0; r.full.nv()];
    let above = r.above_ball_mass_properties(&q0).expect("mass properties");
    let mut p = r.planar_params(&above, true);
    if frictionless {
        p.drive_viscous_n_m_s_per_rad = 0.0;
        p.drive_coulomb_n_m = 0.0;
    }
    p
}

fn deriv(p: &PlanarBallbotParams, x: &[f64; 4], tau: f64) -> [f64; 4] {
    let s = PlanarBallbotState {
        ball_rel_rad: x[0],
        lean_rad: x[1],
        ball_rel_rate_rad_s: x[2],
        lean_rate_rad_s: x[3],
    };
    let a = p.acceleration(&s, tau, &BodyForce::default());
    [x[2], x[3], a.ball_rel_rad_s2, a.lean_rad_s2]
}

#[test]
fn linearized_open_loop_unstable_pole_equals_the_analytic_value() {
    let p = plane(true);
    // equilibrium: CoM straight above the ball, φ = −δ
    let x0 = [0.0, -p.com_angle_rad(), 0.0, 0.0];
    let h = 1e-6;
    let mut a = Matrix4::zeros();
    for j in 0..4 {
        let (mut xp, mut xm) = (x0, x0);
        xp[j] += h;
        xm[j] -= h;
        let (fp, fm) = (deriv(&p, &xp, 0.0), deriv(&p, &xm, 0.0));
        for i in 0..4 {
            a[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    let eig = a.complex_eigenvalues();
    let unstable = eig.iter().map(|e| e.re).fold(f64::NEG_INFINITY, f64::max);
    let analytic = p.unstable_pole_analytic();
    assert!(
        analytic > 3.0 && analytic < 10.0,
        "a human-sized inverted pendulum: {analytic} 1/s"
    );
    assert!(
        (unstable - analytic).abs() < 1e-6 * analytic,
        "numeric {unstable} vs analytic {analytic}"
    );
    // a free-spinning ball lets the body fall faster than about a fixed pivot, whose pole is
    // √(m g l / (I + m l²)) (the textbook pendulum)
    let l = p.com_distance_m();
    let pivot = (p.body_mass_kg * p.gravity_m_s2 * l
        / (p.body_inertia_kg_m2 + p.body_mass_kg * l * l))
        .sqrt();
    assert!(analytic > pivot, "{analytic} vs fixed pivot {pivot}");
}

#[test]
fn the_linear_lean_response_is_the_nonlinear_models_derivative_at_the_upright() {
    // k_g = ∂φ̈/∂φ and k_τ = −∂φ̈/∂τ of the nonlinear forward dynamics (which solves the
    // equations in (α, φ), not M⁻¹ in (θ, φ)), by central differences at the upright, in both
    // planes and with the arms at zero and at a reaching posture
    let r = robot();
    let mut q = vec![0.0; r.full.nv()];
    for (s, side) in attendant_model::robot::Side::BOTH.iter().enumerate() {
        for (j, name) in side.joint_names().iter().enumerate() {
            let i = r.full.joint_index(name).expect("arm joint");
            q[i] = if s == 0 { 0.3 } else { -0.2 } * (j as f64 + 1.0) / 7.0;
        }
    }
    for q in [vec![0.0; r.full.nv()], q] {
        let above = r.above_ball_mass_properties(&q).expect("mass properties");
        for plane_x in [true, false] {
            let mut p = r.planar_params(&above, plane_x);
            p.drive_viscous_n_m_s_per_rad = 0.0;
            p.drive_coulomb_n_m = 0.0;
            let (k_g, k_tau) = p.linear_lean_response();
            let x0 = [0.0, -p.com_angle_rad(), 0.0, 0.0];
            let h = 1e-6;
            let (mut xp, mut xm) = (x0, x0);
            xp[1] += h;
            xm[1] -= h;
            let num_g = (deriv(&p, &xp, 0.0)[3] - deriv(&p, &xm, 0.0)[3]) / (2.0 * h);
            let ht = 1e-3;
            let num_tau = -(deriv(&p, &x0, ht)[3] - deriv(&p, &x0, -ht)[3]) / (2.0 * ht);
            assert!(
                (k_g - num_g).abs() < 1e-6 * k_g,
                "plane x {plane_x}: k_g {k_g} vs {num_g}"
            );
            assert!(
                (k_tau - num_tau).abs() < 1e-9 * k_tau,
                "plane x {plane_x}: k_tau {k_tau} vs {num_tau}"
            );
            // k_g is the square of the open-loop unstable pole
            let pole = p.unstable_pole_analytic();
            assert!((k_g - pole * pole).abs() < 1e-9 * k_g);
            // a torque that rolls the ball forward (+τ) tips the body back, and by more
            // than a fixed pivot would (1/(I + m l²)): the ball also rolls back under it
            let l = p.com_distance_m();
            let pivot = 1.0 / (p.body_inertia_kg_m2 + p.body_mass_kg * l * l);
            assert!(
                k_tau > pivot && k_tau < 3.0,
                "plane x {plane_x}: k_tau {k_tau} rad/s² per N·m (pivot {pivot})"
            );
            println!("plane x {plane_x}: k_g {k_g:.2} 1/s², k_tau {k_tau:.4} rad/s² per N·m");
        }
    }
}

#[test]
fn without_torque_or_friction_energy_is_conserved() {
    let p = plane(true);
    let mut s = PlanarBallbotState {
        ball_rel_rad: 0.0,
        lean_rad: 0.05,
        ball_rel_rate_rad_s: 0.3,
        lean_rate_rad_s: -0.1,
    };
    let e0 = p.energy_j(&s);
    let dt = 1e-4;
    let mut max_lean: f64 = 0.0;
    for _ in 0..8000 {
        s = p.step_rk4(&s, 0.0, &BodyForce::default(), dt);
        max_lean = max_lean.max(s.lean_rad.abs());
    }
    assert!(
        max_lean > 0.5,
        "the body must actually fall for this to test anything: {max_lean}"
    );
    let e1 = p.energy_j(&s);
    let scale = p.body_mass_kg * p.gravity_m_s2 * p.com_distance_m();
    assert!(
        ((e1 - e0) / scale).abs() < 1e-9,
        "energy drift {} J",
        e1 - e0
    );
}

#[test]
fn holding_a_constant_lean_gives_the_analytic_ball_acceleration() {
    let p = plane(true);
    for lean in [0.02, 0.08, -0.15] {
        // the torque that holds the lean, from the analytic acceleration: τ = a α̈
        let psi = lean + p.com_angle_rad();
        let x_dd = p.ball_accel_for_constant_lean_m_s2(psi);
        let alpha_dd = x_dd / p.ball_radius_m;
        let a = p.ball_inertia_kg_m2 + (p.ball_mass_kg + p.body_mass_kg) * p.ball_radius_m.powi(2);
        let tau = a * alpha_dd;
        let s = PlanarBallbotState {
            lean_rad: lean,
            ..Default::default()
        };
        let acc = p.acceleration(&s, tau, &BodyForce::default());
        assert!(
            acc.lean_rad_s2.abs() < 1e-9,
            "lean accel {}",
            acc.lean_rad_s2
        );
        let ball_acc = p.ball_radius_m * (acc.ball_rel_rad_s2 + acc.lean_rad_s2);
        assert!((ball_acc - x_dd).abs() < 1e-9 * x_dd.abs().max(1.0));
        // the inverse map gives the lean back
        assert!((p.lean_for_ball_accel_rad(x_dd) - psi).abs() < 1e-9);
        // and the point-mass limit: ẍ ≈ g tan ψ for a heavy body on a light small ball
        assert!((x_dd - p.gravity_m_s2 * psi.tan()).abs() < 0.5 * x_dd.abs());
        // held for 0.2 s by integration, the lean stays put (open-loop unstable, so short)
        let mut st = s;
        for _ in 0..200 {
            st = p.step_rk4(&st, tau, &BodyForce::default(), 1e-3);
        }
        assert!(
            (st.lean_rad - lean).abs() < 1e-8,
            "lean drifted to {}",
            st.lean_rad
        );
        let expected_v = x_dd * 0.2;
        assert!((st.ball_velocity_m_s(&p) - expected_v).abs() < 1e-8);
    }
}

#[test]
fn external_force_generalized_forces_match_virtual_work() {
    // A horizontal force at a body point: its power F·ṗ must equal Qᵀq̇. We check through the
    // dynamics: the acceleration difference with and without the force equals M⁻¹ Q.
    let p = plane(true);
    let s = PlanarBallbotState {
        ball_rel_rad: 0.1,
        lean_rad: 0.12,
        ball_rel_rate_rad_s: 0.4,
        lean_rate_rad_s: -0.2,
    };
    let f = BodyForce {
        horizontal_n: -30.0,
        vertical_n: 12.0,
        height_m: 1.1,
        offset_m: 0.2,
    };
    let a0 = p.acceleration(&s, 0.0, &BodyForce::default());
    let a1 = p.acceleration(&s, 0.0, &f);
    let dq = nalgebra::Vector2::new(
        a1.ball_rel_rad_s2 - a0.ball_rel_rad_s2,
        a1.lean_rad_s2 - a0.lean_rad_s2,
    );
    let q_gen = p.mass_matrix(s.lean_rad) * dq;
    // point position x = r(θ+φ) + h sinφ + e cosφ, z = r + h cosφ − e sinφ; Q = Jᵀ F by finite differences
    let point = |th: f64, ph: f64| {
        (
            p.ball_radius_m * (th + ph) + f.height_m * ph.sin() + f.offset_m * ph.cos(),
            f.height_m * ph.cos() - f.offset_m * ph.sin(),
        )
    };
    let h = 1e-7;
    let d_th = (point(s.ball_rel_rad + h, s.lean_rad).0 - point(s.ball_rel_rad - h, s.lean_rad).0)
        / (2.0 * h);
    let d_ph_x = (point(s.ball_rel_rad, s.lean_rad + h).0
        - point(s.ball_rel_rad, s.lean_rad - h).0)
        / (2.0 * h);
    let d_ph_z = (point(s.ball_rel_rad, s.lean_rad + h).1
        - point(s.ball_rel_rad, s.lean_rad - h).1)
        / (2.0 * h);
    let q_expected = nalgebra::Vector2::new(
        f.horizontal_n * d_th,
        f.horizontal_n * d_ph_x + f.vertical_n * d_ph_z,
    );
    assert!(
        (q_gen - q_expected).norm() < 1e-5,
        "{q_gen:?} vs {q_expected:?}"
    );
}

#[test]
fn drive_torque_saturates_and_nan_torque_is_zero() {
    let p = plane(false);
    let s = PlanarBallbotState::default();
    let a = p.acceleration(&s, 1e6, &BodyForce::default());
    assert_eq!(a.applied_torque_n_m, p.torque_limit_n_m);
    let a = p.acceleration(&s, -1e6, &BodyForce::default());
    assert_eq!(a.applied_torque_n_m, -p.torque_limit_n_m);
    let a = p.acceleration(&s, f64::NAN, &BodyForce::default());
    assert_eq!(a.applied_torque_n_m, 0.0);
    assert!(a.lean_rad_s2.is_finite() && a.ball_rel_rad_s2.is_finite());
}

#[test]
fn yaw_axis_follows_newton_with_friction_and_limit() {
    let r = robot();
    let above = r
        .above_ball_mass_properties(&vec![0.0; r.full.nv()])
        .expect("mass properties");
    let y = r.yaw_params(&above);
    y.validate().expect("valid");
    let s = YawState::default();
    let tau = 0.5 * y.torque_limit_n_m;
    // at rest the viscous term is zero and tanh(0) = 0
    assert!((y.acceleration(&s, tau, 0.0) - tau / y.inertia_kg_m2).abs() < 1e-12);
    // saturation
    assert!((y.acceleration(&s, 1e9, 0.0) - y.torque_limit_n_m / y.inertia_kg_m2).abs() < 1e-12);
    // friction opposes motion
    let moving = YawState {
        yaw_rad: 0.0,
        yaw_rate_rad_s: 1.0,
    };
    assert!(y.acceleration(&moving, 0.0, 0.0) < 0.0);
    // a plausible yaw inertia for a 94 kg, 1.7 m robot with arms out front
    assert!(
        y.inertia_kg_m2 > 0.5 && y.inertia_kg_m2 < 10.0,
        "{}",
        y.inertia_kg_m2
    );
}
