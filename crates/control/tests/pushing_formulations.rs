//! The pushing formulations: the lean → wrench map A(β) against a finite difference of the
//! nonlinear force model through the wheelchair's own handle-wrench mapping (Eq. 9), Clarabel
//! against the closed form over random states, and the steering geometry.
#![allow(missing_docs)]

use attendant_control::solver::{ClarabelConfig, ClarabelQp, ClosedForm, QpSolver, SolveStatus};
use attendant_control::steering::{
    Steering, SteeringConfig, ee_targets_t_m, ideal_beta_rad, paper_beta_rad,
};
use attendant_model::wheelchair::{
    HandleWrench, WheelchairConfig, WheelchairModel, WheelchairSpeed,
};
use attendant_problems::pushing::{
    Baseline, Constrained, PushingConfig, PushingFormulation, PushingInput, PushingTuning,
    lean_to_wrench, steady_state_demand,
};
use nalgebra::Vector2;

fn chair() -> WheelchairModel {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../config/wheelchair/occupied.toml");
    WheelchairModel::new(WheelchairConfig::load(&p).expect("preset"), 9.81).expect("model")
}

fn cfg() -> PushingConfig {
    PushingConfig {
        robot_mass_kg: 94.3,
        com_distance_m: 0.834,
        handle_height_above_ball_m: 0.809,
        gravity_m_s2: 9.81,
        impedance_stiffness_n_per_m: [600.0, 600.0],
        tuning: PushingTuning {
            wrench_weight: [1.0, 4.0],
            lean_weight: [50.0, 200.0],
            accel_weight: [400.0, 400.0],
            lean_change_weight: [0.0, 0.0],
            lean_limit_rad: 0.15,
            lateral_lean_limit_rad: 0.15,
            lean_rate_limit_rad_s: 10.0,
            accel_limit_m_s2: 5.0,
            yaw_accel_limit_rad_s2: 5.0,
            arm_force_limit_n: 500.0,
            workspace_margin_m: 1.0,
        },
    }
}

/// The nonlinear force model, independently: each arm pushes with F^b = m g l sin(Φ)/(2 r_z)
/// (Eq. 14, not linearized) in the robot's frame; rotated into {W} by β and applied at the
/// handles through `WheelchairModel::generalized_wrench` (Eq. 9).
fn wrench_of_lean(c: &PushingConfig, w: &WheelchairModel, beta: f64, lean: [f64; 2]) -> [f64; 2] {
    let k =
        c.robot_mass_kg * c.gravity_m_s2 * c.com_distance_m / (2.0 * c.handle_height_above_ball_m);
    let fb = Vector2::new(k * lean[0].sin(), k * lean[1].sin());
    let (s, co) = beta.sin_cos();
    let fw = Vector2::new(co * fb.x - s * fb.y, s * fb.x + co * fb.y);
    let g = w.generalized_wrench(&HandleWrench {
        left_force_w_n: fw,
        right_force_w_n: fw,
        moment_n_m: 0.0,
    });
    [g[0], g[1]]
}

#[test]
fn lean_to_wrench_matches_finite_differences_of_the_force_model() {
    let c = cfg();
    let w = chair();
    let d = w.config().geometry.handle_offset_m;
    for beta_deg in [-35.0_f64, -10.0, 0.0, 20.0, 35.0] {
        let beta = beta_deg.to_radians();
        let a = lean_to_wrench(&c, d, beta);
        let h = 1e-6;
        for j in 0..2 {
            let mut lp = [0.0; 2];
            let mut lm = [0.0; 2];
            lp[j] = h;
            lm[j] = -h;
            let (gp, gm) = (
                wrench_of_lean(&c, &w, beta, lp),
                wrench_of_lean(&c, &w, beta, lm),
            );
            for i in 0..2 {
                let fd = (gp[i] - gm[i]) / (2.0 * h);
                assert!(
                    (fd - a[i][j]).abs() < 1e-6 * (1.0 + fd.abs()),
                    "β {beta_deg}°: A[{i}][{j}] {} vs fd {fd}",
                    a[i][j]
                );
            }
        }
    }
    // dimensions: A[0][·] is N/rad = m g l / r_z (kg·m/s²·m/m); A[1][·] carries one more metre (d)
    let a0 = lean_to_wrench(&c, d, 0.0);
    let expect = c.robot_mass_kg * c.gravity_m_s2 * c.com_distance_m / c.handle_height_above_ball_m;
    assert!((a0[0][0] - expect).abs() < 1e-9 && (a0[1][1] + d * expect).abs() < 1e-9);
    // the paper's Eq. 18 (without 1/(2 r_z)) would be 2 r_z = 1.6 times larger
    assert!(
        (2.0 * c.robot_mass_kg * c.gravity_m_s2 * c.com_distance_m / a0[0][0]
            - 2.0 * c.handle_height_above_ball_m)
            .abs()
            < 1e-9
    );
}

fn random_input(seed: u64, w: &WheelchairModel) -> PushingInput {
    let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut u = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let mut params = w.parameters();
    params.mass_kg *= 1.0 + 0.5 * u();
    params.first_moment_x_kg_m *= 1.0 + 0.5 * u();
    params.bearing_viscous_n_s_per_m *= 1.0 + 0.9 * u();
    PushingInput {
        params,
        rear_track_m: w.config().geometry.rear_track_m,
        handle_offset_m: w.config().geometry.handle_offset_m,
        speed_des: WheelchairSpeed {
            forward_m_s: 0.4 * u(),
            yaw_rate_rad_s: 0.3 * u(),
        },
        accel_des: [0.2 * u(), 0.2 * u()],
        beta_rad: 0.5 * u(),
        lean_prev_rad: [0.02 * u(), 0.02 * u()],
        dt_s: 0.01,
        prediction: Default::default(),
    }
}

#[test]
fn clarabel_equals_the_closed_form_when_no_constraint_is_active() {
    let w = chair();
    let mut worst = 0.0_f64;
    for (name, mut f) in [
        (
            "baseline",
            Box::new(Baseline::new(cfg()).expect("f")) as Box<dyn PushingFormulation>,
        ),
        (
            "constrained",
            Box::new(Constrained::new(cfg()).expect("f")) as Box<dyn PushingFormulation>,
        ),
    ] {
        let mut clarabel = ClarabelQp::new(unhurried()).expect("solver");
        let mut closed = ClosedForm::default();
        for seed in 1..=200 {
            f.update(&random_input(seed, &w)).expect("update");
            let cf = closed.solve(f.data());
            let cl = clarabel.solve(f.data());
            assert_eq!(cf.status, SolveStatus::Solved);
            assert_eq!(cl.status, SolveStatus::Solved, "{name} seed {seed}");
            // the generous limits of cfg() are inactive at the unconstrained optimum
            if let Some(v) = f.data().worst_row(closed.solution()) {
                assert!(v.amount < 0.0, "{name} seed {seed}: {} active", v.label);
            }
            for i in 0..f.data().n() {
                worst = worst.max((closed.solution()[i] - clarabel.solution()[i]).abs());
            }
        }
    }
    println!("largest |Clarabel − closed form| over 400 random problems: {worst:.2e}");
    assert!(worst <= 1e-8, "{worst}");
}

#[test]
fn baseline_closed_form_is_eq_20() {
    // Φ = (AᵀQA + R)⁻¹ AᵀQ f, computed by hand for one state
    let w = chair();
    let input = PushingInput {
        accel_des: [0.0, 0.0],
        ..random_input(7, &w)
    };
    let c = cfg();
    let mut f = Baseline::new(c).expect("f");
    f.update(&input).expect("update");
    let mut closed = ClosedForm::default();
    assert_eq!(closed.solve(f.data()).status, SolveStatus::Solved);
    let z = closed.solution();
    let a = lean_to_wrench(&c, input.handle_offset_m, input.beta_rad);
    let d = steady_state_demand(&input.params, input.rear_track_m, input.speed_des);
    let am = nalgebra::Matrix2::new(a[0][0], a[0][1], a[1][0], a[1][1]);
    let q = nalgebra::Matrix2::from_diagonal(&nalgebra::Vector2::from(c.tuning.wrench_weight));
    let r = nalgebra::Matrix2::from_diagonal(&nalgebra::Vector2::from(c.tuning.lean_weight));
    let phi = (am.transpose() * q * am + r).try_inverse().expect("inv")
        * am.transpose()
        * q
        * nalgebra::Vector2::from(d);
    assert!(
        (phi[0] - z[0]).abs() < 1e-12 && (phi[1] - z[1]).abs() < 1e-12,
        "{phi:?} vs {:?}",
        &z[..2]
    );
}

#[test]
fn constraints_bind_and_are_named() {
    let w = chair();
    let mut c = cfg();
    c.tuning.lean_limit_rad = 0.01;
    c.tuning.accel_limit_m_s2 = 0.05;
    let mut f = Constrained::new(c).expect("f");
    let mut input = random_input(3, &w);
    input.accel_des = [1.0, 0.0];
    input.speed_des.forward_m_s = 0.4;
    input.lean_prev_rad = [0.0, 0.0];
    f.update(&input).expect("update");
    let mut clarabel = ClarabelQp::new(unhurried()).expect("s");
    assert_eq!(clarabel.solve(f.data()).status, SolveStatus::Solved);
    let z = clarabel.solution();
    assert!(
        (z[2] - 0.05).abs() < 1e-6,
        "acceleration bound binds: {}",
        z[2]
    );
    let mut closed = ClosedForm::default();
    let _ = closed.solve(f.data());
    let v = f.data().worst_row(closed.solution()).expect("rows");
    assert!(
        v.amount > 0.0 && v.label.starts_with("chair_accel") || v.label.starts_with("lean"),
        "{v:?}"
    );
    // Clarabel's answer respects every row
    let vw = f.data().worst_row(z).expect("rows");
    assert!(vw.amount < 1e-7, "{vw:?}");
}

#[test]
fn steering_angle_follows_the_geometry_and_agrees_with_the_paper_where_it_can() {
    let w = chair();
    let g = w.config().geometry;
    let mut p = w.parameters();
    // centred CoM: the paper's kinematic relation should then match ours up to its typos
    p.first_moment_x_kg_m = 0.0;
    for (v, om) in [(0.3, 0.05), (0.4, -0.1), (0.2, 0.02)] {
        let f = steady_state_demand(
            &p,
            g.rear_track_m,
            WheelchairSpeed {
                forward_m_s: v,
                yaw_rate_rad_s: om,
            },
        );
        let ours = ideal_beta_rad(f, g.handle_offset_m);
        // tan β = −ω l_w² / (4 v d): the paper's Eq. 21 with l_w² and tan (and our sign)
        let corrected =
            (-om * g.rear_track_m * g.rear_track_m / (4.0 * v * g.handle_offset_m)).atan();
        assert!((ours - corrected).abs() < 1e-12, "{ours} vs {corrected}");
        // the paper's own expression is off by its l_w/l_w² slip: a different number
        let paper = paper_beta_rad(v, om, g.rear_track_m, g.handle_offset_m);
        assert!(paper.is_nan() || (paper.abs() - ours.abs()).abs() > 1e-3);
    }
    // turning in place with the CoM over the axle: f_v = 0, the geometry asks for 90°; the
    // controller clamps to 35° and never NaNs
    let mut s = Steering::new(SteeringConfig {
        beta_limit_deg: 35.0,
        beta_rate_limit_rad_s: 100.0,
        min_demand_n: 0.01,
        hold_below_m_s: 0.0,
        lead_limit_deg: None,
    })
    .expect("s");
    let f = steady_state_demand(
        &p,
        g.rear_track_m,
        WheelchairSpeed {
            forward_m_s: 0.0,
            yaw_rate_rad_s: 0.3,
        },
    );
    assert_eq!(f[0], 0.0);
    let out = s.step(f, g.handle_offset_m, 0.01);
    assert!(
        out.clamped && (out.beta_rad.abs() - 35f64.to_radians()).abs() < 1e-12,
        "{out:?}"
    );
    assert!(
        paper_beta_rad(0.0, 0.3, g.rear_track_m, g.handle_offset_m).is_nan(),
        "the paper's Eq. 21 divides by v"
    );
    // with the CoM ahead of the axle the pivoting chair needs a centripetal pull (f_v < 0):
    // then β is finite and the robot pulls back at an angle
    let f = steady_state_demand(
        &w.parameters(),
        g.rear_track_m,
        WheelchairSpeed {
            forward_m_s: 0.0,
            yaw_rate_rad_s: 0.3,
        },
    );
    assert!(f[0] < 0.0 && ideal_beta_rad(f, g.handle_offset_m).abs() < 35f64.to_radians());
    // garbage in: β held
    let held = s.step([f64::NAN, 1.0], g.handle_offset_m, 0.01);
    assert_eq!(held.beta_rad, out.beta_rad);
}

/// `lead_limit_deg`: β goes no further than the lead from the chair's measured angle; it
/// follows a chair that unwinds ahead of it at the rate bound (never jumps); it neither chases
/// nor leaves a chair that has swung out beyond it (the targets' couple holds it back); without
/// a measurement only the rate bound and the clamp apply. Fig. 5: the hands' x mismatch is
/// ≈ l_h × the lead.
#[test]
fn beta_never_leads_the_measured_chair_by_more_than_its_limit() {
    let cfg = SteeringConfig {
        beta_limit_deg: 35.0,
        beta_rate_limit_rad_s: 0.1,
        min_demand_n: 0.01,
        hold_below_m_s: 0.0,
        lead_limit_deg: Some(1.5),
    };
    let (lead, dt, deg) = (1.5f64.to_radians(), 0.01, 1f64.to_radians());
    let run = |s: &mut Steering, chair: f64, wanted: f64, ticks: usize| {
        for _ in 0..ticks {
            s.set_measured(Some(chair));
            s.follow(wanted, dt);
        }
        s.beta_rad()
    };
    // the steering wants 20°, the chair is held at 5°: β climbs to 6.5° and stays there
    let mut s = Steering::new(cfg).expect("s");
    let b = run(&mut s, 5.0 * deg, 20.0 * deg, 400);
    assert!((b - (5.0 * deg + lead)).abs() < 1e-12, "{b}");
    // `clamped` reports the ±35° clamp only, not the lead
    assert!(!s.follow(20.0 * deg, dt).clamped);
    // the chair unwinds to 2°: β follows at the rate bound, not in one tick, to 3.5°
    let one = run(&mut s, 2.0 * deg, 20.0 * deg, 1);
    assert!((b - one - 0.1 * dt).abs() < 1e-12, "{b} → {one}");
    let b = run(&mut s, 2.0 * deg, 20.0 * deg, 400);
    assert!((b - (2.0 * deg + lead)).abs() < 1e-12, "{b}");
    // the chair swings out to 15° while the steering wants 0: β is held where it is
    let held = run(&mut s, 15.0 * deg, 0.0, 400);
    assert!((held - b).abs() < 1e-12, "{b} → {held}");
    // no (or a non-finite) measurement: only the rate bound and the ±35° clamp apply
    let mut free = Steering::new(cfg).expect("s");
    free.set_measured(Some(f64::NAN));
    for _ in 0..400 {
        free.follow(20.0 * deg, dt);
    }
    assert!((free.beta_rad() - 20.0 * deg).abs() < 1e-12);
    // a non-positive lead is a configuration error
    for bad in [0.0, -1.0, f64::NAN] {
        assert!(
            Steering::new(SteeringConfig {
                lead_limit_deg: Some(bad),
                ..cfg
            })
            .is_err()
        );
    }
}

#[test]
fn end_effector_targets_are_the_handles_of_the_chair_turned_by_minus_beta() {
    let (d, lh, standoff, z) = (0.12, 0.42, 0.5, 0.809);
    for beta in [-0.6_f64, 0.0, 0.3] {
        let t = ee_targets_t_m(beta, standoff, d, lh, z);
        // the handles are l_h apart, at distance √(d² + (l_h/2)²) from the axle midpoint (standoff, 0)
        let sep = (t[0][0] - t[1][0]).hypot(t[0][1] - t[1][1]);
        assert!((sep - lh).abs() < 1e-12);
        for h in &t {
            assert!(((h[0] - standoff).hypot(h[1]) - d.hypot(lh / 2.0)).abs() < 1e-12);
            assert_eq!(h[2], z);
        }
        // their midpoint lies at distance d behind the axle along the chair's heading (−β)
        let mid = [(t[0][0] + t[1][0]) / 2.0, (t[0][1] + t[1][1]) / 2.0];
        assert!((mid[0] - (standoff - d * beta.cos())).abs() < 1e-12);
        assert!((mid[1] - d * beta.sin()).abs() < 1e-12);
    }
}

/// Solver settings for tests: no wall-clock limit that a loaded machine could hit (the time
/// limit is a run-time safety net, not part of the answer).
fn unhurried() -> ClarabelConfig {
    ClarabelConfig {
        time_limit_s: 10.0,
        ..ClarabelConfig::default()
    }
}
