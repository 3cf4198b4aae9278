//! The lean → force model (`attendant_model::lean_force`, docs/pushing.md "Lean → force, about
//! the floor contact") against an independent formulation: the planar ball–body Lagrangian
//! (`PlanarBallbotParams::acceleration`, equations in (α, φ)) with a horizontal force on the
//! body. For a held lean (φ̇ = 0) the torque that makes φ̈ = 0 is found from the Lagrangian,
//! and the ball acceleration it gives must be the moment balance's `a = (m g l sin ψ − F h) / J`.
#![allow(missing_docs)]

use attendant_model::ballbot::{BodyForce, PlanarBallbotParams, PlanarBallbotState};
use attendant_model::lean_force::{EnvelopeInput, LeanForceModel};
use attendant_model::robot::RobotDescription;

fn plane() -> PlanarBallbotParams {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robot/ballbot.toml");
    let r = RobotDescription::load(&path).expect("robot loads");
    let q0 = vec![0.0; r.full.nv()];
    let above = r.above_ball_mass_properties(&q0).expect("mass properties");
    let mut p = r.planar_params(&above, true);
    // the moment balance is about a held lean with the CoM on the body axis
    p.com_offset_m = 0.0;
    p.drive_viscous_n_m_s_per_rad = 0.0;
    p.drive_coulomb_n_m = 0.0;
    p.torque_limit_n_m = 1e6;
    p
}

/// The Lagrangian's answer at lean ψ with a push-back −F at `height_above_ball_m`: the torque
/// with φ̈ = 0 and the ball acceleration r α̈ it gives.
fn lagrangian_held_lean(
    p: &PlanarBallbotParams,
    psi: f64,
    force_n: f64,
    height_m: f64,
) -> (f64, f64) {
    let s = PlanarBallbotState {
        lean_rad: psi,
        ..Default::default()
    };
    let ext = BodyForce {
        horizontal_n: -force_n,
        height_m,
        ..Default::default()
    };
    // φ̈ is affine in τ
    let f0 = p.acceleration(&s, 0.0, &ext);
    let f1 = p.acceleration(&s, 1.0, &ext);
    let tau = -f0.lean_rad_s2 / (f1.lean_rad_s2 - f0.lean_rad_s2);
    let acc = p.acceleration(&s, tau, &ext);
    assert!(acc.lean_rad_s2.abs() < 1e-9);
    let a = p.ball_radius_m * (acc.ball_rel_rad_s2 + acc.lean_rad_s2);
    (tau, a)
}

#[test]
fn the_moment_balance_about_the_floor_contact_matches_the_planar_lagrangian() {
    let p = plane();
    // the push acts at a body-fixed point r_z along the body axis, so at lean ψ its height
    // above the floor is r + r_z cos ψ (on the robot the arms keep the hands at the handles'
    // height instead; the model takes whatever height the force acts at)
    let r_z = 0.809;
    let mut worst = (0.0_f64, 0.0_f64);
    for &psi in &[-0.15_f64, -0.05, 0.0, 0.02, 0.08, 0.15] {
        let m = LeanForceModel::new(&p, p.ball_radius_m + r_z * psi.cos());
        m.validate().expect("valid");
        for &f in &[-80.0, 0.0, 25.0, 120.0] {
            let (tau, a) = lagrangian_held_lean(&p, psi, f, r_z);
            // the model's force for this lean and acceleration must be the applied one
            let f_model = m.hand_force_n(psi, a);
            let tau_model = m.drive_torque_n_m(f, a);
            worst.0 = worst.0.max((f_model - f).abs());
            worst.1 = worst.1.max((tau_model - tau).abs());
            // and its lean for that force and acceleration must be ψ
            let psi_model = m.lean_for_rad(f, a);
            assert!((psi_model - psi).abs() < 1e-9, "ψ {psi}: model {psi_model}");
        }
    }
    println!(
        "worst force error {:.2e} N, worst torque error {:.2e} N·m",
        worst.0, worst.1
    );
    assert!(worst.0 < 1e-9 && worst.1 < 1e-9, "{worst:?}");
}

#[test]
fn the_paper_lever_about_the_ball_centre_is_wrong_by_the_ball_radius() {
    // what the paper's Eq. 14 would give (moments about the ball centre, no inertia) against the
    // Lagrangian at rest: the lean per newton is short by r / (r_z + r), 12 % here
    let p = plane();
    let r_z = 0.809;
    let (_, a) = lagrangian_held_lean(&p, 0.05, 0.0, r_z);
    // at F = 0 the held lean accelerates the robot: find the force that holds it still instead
    let m = LeanForceModel::new(&p, r_z * 0.05_f64.cos() + p.ball_radius_m);
    let f_still = m.hand_force_n(0.05, 0.0);
    let (_, a_still) = lagrangian_held_lean(&p, 0.05, f_still, r_z);
    assert!(a > 0.1 && a_still.abs() < 1e-9, "{a} {a_still}");
    let mgl = m.gravity_moment_n_m;
    let h = r_z * 0.05_f64.cos();
    let f_paper = mgl * 0.05_f64.sin() / h;
    let ratio = f_paper / f_still;
    assert!(
        (ratio - (h + p.ball_radius_m) / h).abs() < 1e-12,
        "paper/true {ratio}"
    );
}

#[test]
fn the_robot_adds_about_98_kg_to_the_chair_in_the_lean_the_push_needs() {
    let p = plane();
    let m = LeanForceModel::new(&p, 0.915);
    let kg = m.robot_equivalent_mass_kg();
    // J/h = (m (r + l) + m_b r + I_b / r) / h with the description's numbers
    let expect = (p.body_mass_kg * (p.ball_radius_m + p.com_distance_m())
        + p.ball_mass_kg * p.ball_radius_m
        + p.ball_inertia_kg_m2 / p.ball_radius_m)
        / 0.915;
    assert!((kg - expect).abs() < 1e-12);
    assert!((90.0..105.0).contains(&kg), "{kg} kg");
    // the same number from the planar model's own constant-lean acceleration (no push):
    // a = r m g l sin ψ / (a + b cos ψ)  ⇒  J = m g l sin ψ / a
    let psi = 0.03;
    let a = p.ball_accel_for_constant_lean_m_s2(psi);
    let j = m.gravity_moment_n_m * psi.sin() / a;
    assert!((j - m.inertia_moment_kg_m(psi)).abs() < 1e-9 * j);
}

fn envelope_input() -> EnvelopeInput {
    EnvelopeInput {
        lean_limit_rad: 0.12,
        lean_rate_limit_rad_s: 0.5,
        ball_speed_limit_m_s: 1.0,
        load_mass_kg: 79.4,
        load_coulomb_n: 0.01 * 79.4 * 9.81,
        load_viscous_n_s_per_m: 1.6,
        turn_radius_m: 0.44,
    }
}

#[test]
fn the_envelope_acceleration_is_where_the_lean_limit_holds_robot_and_load_together() {
    let p = plane();
    let m = LeanForceModel::new(&p, 0.915);
    let inp = envelope_input();
    let e = m.envelope(&inp);
    // at a_max and the lean limit, the force that lean leaves after accelerating the robot is
    // exactly what the load needs to accelerate at a_max
    let f = m.hand_force_n(inp.lean_limit_rad, e.max_accel_m_s2);
    let need = inp.load_coulomb_n + inp.load_mass_kg * e.max_accel_m_s2;
    assert!((f - need).abs() < 1e-9, "{f} vs {need}");
    println!("{e:?}");
    // the occupied chair on a hard floor: above the comfort limit 0.35 m/s² (the paper's runs)
    assert!(e.max_accel_m_s2 > 0.35 && e.max_accel_m_s2 < 1.0);
    // a heavier chair on a softer floor needs more of the lean for its resistance: less left
    let heavy = EnvelopeInput {
        load_mass_kg: 160.0,
        load_coulomb_n: 0.04 * 160.0 * 9.81,
        ..inp
    };
    let eh = m.envelope(&heavy);
    // closed form at the lean limit (cos ψ in J kept): a = (m g l sin ψ − C h) / (J(ψ) + M h)
    let psi = inp.lean_limit_rad;
    let expect = (m.gravity_moment_n_m * psi.sin() - heavy.load_coulomb_n * m.lever_m)
        / (m.inertia_moment_kg_m(psi) + heavy.load_mass_kg * m.lever_m);
    assert!(
        (eh.max_accel_m_s2 - expect).abs() < 1e-9,
        "{} vs {expect}",
        eh.max_accel_m_s2
    );
    assert!(eh.max_accel_m_s2 < 0.3 * e.max_accel_m_s2, "{eh:?}");
    // a load the lean limit cannot move at all
    let stuck = EnvelopeInput {
        load_coulomb_n: 200.0,
        ..inp
    };
    let es = m.envelope(&stuck);
    assert_eq!(es.max_accel_m_s2, 0.0);
    assert_eq!(es.max_push_speed_m_s, 0.0);
}

#[test]
fn the_envelope_speed_leaves_the_ball_room_to_change_the_lean() {
    let p = plane();
    let m = LeanForceModel::new(&p, 0.915);
    let e = m.envelope(&envelope_input());
    let room = p.com_distance_m() * 0.5;
    assert!((e.max_ball_speed_m_s - (1.0 - room)).abs() < 1e-12);
    // the paper's top speed fits, a 1 m/s command does not
    assert!(e.check(0.45, 0.3, 0.35, 0.44).is_ok());
    let err = e.check(1.0, 0.3, 0.35, 0.44).expect_err("1 m/s is outside");
    assert_eq!(err.field, "max_speed_m_s");
    assert!(err.to_string().contains("balance envelope"), "{err}");
    // turning fast at speed: the ball's swing about the axle is what breaks it
    let err = e.check(0.45, 1.0, 0.35, 0.44).expect_err("1 rad/s swing");
    assert_eq!(err.field, "max_yaw_rate_rad_s");
    let err = e.check(0.45, 0.3, 2.0, 0.44).expect_err("2 m/s²");
    assert_eq!(err.field, "max_accel_m_s2");
}

#[test]
fn the_envelope_acceleration_respects_the_drive_torque() {
    let mut p = plane();
    p.torque_limit_n_m = 5.0;
    let m = LeanForceModel::new(&p, 0.915);
    let e = m.envelope(&envelope_input());
    assert!(
        (e.drive_torque_at_max_accel_n_m - 5.0).abs() < 1e-9,
        "{e:?}"
    );
    let free = LeanForceModel::new(&plane(), 0.915).envelope(&envelope_input());
    assert!(e.max_accel_m_s2 < free.max_accel_m_s2);
}

#[test]
fn non_finite_requests_give_no_lean() {
    let m = LeanForceModel::new(&plane(), 0.915);
    assert_eq!(m.lean_for_rad(f64::NAN, 0.0), 0.0);
    assert_eq!(m.lean_for_rad(1.0, f64::INFINITY), 0.0);
    // a huge request saturates instead of going non-finite
    assert!((m.lean_for_rad(1e9, 0.0) - 0.866_f64.asin()).abs() < 1e-12);
}
