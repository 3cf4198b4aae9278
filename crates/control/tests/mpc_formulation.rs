//! Formulation 3 (MPC): its model rows against an independent simulation of the nonlinear
//! model, its Jacobian and discretization against finite differences and a fine RK4, and its
//! solutions (Clarabel, OSQP) against the bounds and the quasi-static baseline.
#![allow(missing_docs)]

use attendant_control::solver::{ClarabelConfig, ClarabelQp, ClosedForm, QpSolver, SolveStatus};
use attendant_model::wheelchair::{
    HandleWrench, WheelchairConfig, WheelchairModel, WheelchairSpeed, coriolis, viscous_friction,
};
use attendant_problems::mpc::{
    LeanResponse, Mpc, MpcConfig, MpcWeights, PredictionState, SteeringLimits, demand_jacobian,
};
use attendant_problems::pushing::{
    Baseline, PushingConfig, PushingFormulation, PushingInput, PushingTuning,
};
use nalgebra::Vector2;

fn chair() -> WheelchairModel {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../config/wheelchair/occupied.toml");
    WheelchairModel::new(WheelchairConfig::load(&p).expect("preset"), 9.81).expect("model")
}

fn cfg() -> PushingConfig {
    PushingConfig {
        robot_mass_kg: 64.86,
        com_distance_m: 0.7025,
        handle_height_above_ball_m: 0.809,
        gravity_m_s2: 9.81,
        impedance_stiffness_n_per_m: [600.0, 600.0],
        tuning: PushingTuning {
            wrench_weight: [1.0, 10.0],
            lean_weight: [10.0, 10.0],
            accel_weight: [1e4, 1e3],
            lean_change_weight: [0.0, 0.0],
            lean_limit_rad: 0.12,
            lateral_lean_limit_rad: 0.008,
            lean_rate_limit_rad_s: 0.5,
            accel_limit_m_s2: 0.35,
            yaw_accel_limit_rad_s2: 0.6,
            arm_force_limit_n: 80.0,
            workspace_margin_m: 0.12,
        },
    }
}

fn mpc_cfg(n: usize) -> MpcConfig {
    MpcConfig {
        horizon_steps: n,
        step_s: 0.075,
        lean_response: LeanResponse {
            natural_frequency_rad_s: 15.96,
            damping_ratio: 0.36,
            gain: 1.28,
        },
        weights: MpcWeights {
            velocity: [300.0, 300.0],
            lean: [1e4, 1e4],
            lean_rate: [100.0, 100.0],
            steering_rate: 10.0,
            accel: [10.0, 10.0],
            jerk: [0.1, 0.1],
            slack_linear: 1e4,
            slack_quadratic: 1e4,
        },
        robot_added_mass_kg: 56.3,
        reference_jerk: [1.0, 1.0],
    }
}

fn steer() -> SteeringLimits {
    SteeringLimits {
        beta_limit_rad: 35f64.to_radians(),
        beta_rate_limit_rad_s: 0.1,
    }
}

fn input(w: &WheelchairModel, v: f64, omega: f64, goal: [f64; 2]) -> PushingInput {
    PushingInput {
        params: w.parameters(),
        rear_track_m: w.config().geometry.rear_track_m,
        handle_offset_m: w.config().geometry.handle_offset_m,
        speed_des: WheelchairSpeed {
            forward_m_s: v,
            yaw_rate_rad_s: omega,
        },
        accel_des: [0.0, 0.0],
        beta_rad: 0.0,
        lean_prev_rad: [0.0, 0.0],
        dt_s: 0.01,
        prediction: PredictionState {
            speed: [v, omega],
            lean_state: [0.0; 4],
            speed_goal: goal,
            speed_rate: [0.0, 0.0],
            accel_offset: [0.0; 2],
        },
    }
}

fn clarabel() -> ClarabelQp {
    ClarabelQp::new(ClarabelConfig {
        max_iter: 100,
        time_limit_s: 10.0,
        tolerance: 1e-9,
        iterative_refinement: true,
    })
    .expect("solver")
}

#[test]
fn demand_jacobian_matches_central_differences() {
    let w = chair();
    let p = w.parameters();
    let lw = w.config().geometry.rear_track_m;
    let f = |q: [f64; 2]| {
        let s = WheelchairSpeed {
            forward_m_s: q[0],
            yaw_rate_rad_s: q[1],
        };
        coriolis(&p, s) + viscous_friction(&p, lw, s)
    };
    let mut worst = 0.0_f64;
    for q in [[0.0, 0.0], [0.3, 0.2], [-0.2, 0.5], [0.45, -0.3]] {
        let j = demand_jacobian(&p, lw, q);
        let h = 1e-5;
        for c in 0..2 {
            let (mut qp, mut qm) = (q, q);
            qp[c] += h;
            qm[c] -= h;
            let d = (f(qp) - f(qm)) / (2.0 * h);
            for r in 0..2 {
                worst = worst.max((d[r] - j[(r, c)]).abs());
            }
        }
    }
    println!("|J_f − central difference| ≤ {worst:.2e}");
    assert!(worst < 1e-8, "{worst}");
}

/// One RK4 step of the continuous lean model `φ̈ = ω²(g u − φ) − 2ζω φ̇`.
fn lean_rk4(r: &LeanResponse, x: [f64; 2], u: f64, h: f64) -> [f64; 2] {
    let w = r.natural_frequency_rad_s;
    let z = r.damping_ratio;
    let f = |x: [f64; 2]| [x[1], w * w * (r.gain * u - x[0]) - 2.0 * z * w * x[1]];
    let add = |a: [f64; 2], b: [f64; 2], s: f64| [a[0] + s * b[0], a[1] + s * b[1]];
    let k1 = f(x);
    let k2 = f(add(x, k1, h / 2.0));
    let k3 = f(add(x, k2, h / 2.0));
    let k4 = f(add(x, k3, h));
    [
        x[0] + h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        x[1] + h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
    ]
}

#[test]
fn lean_discretization_is_the_exact_zero_order_hold() {
    for (w, z, h) in [(15.96, 0.36, 0.075), (6.0, 1.3, 0.01), (3.0, 0.7, 0.2)] {
        let r = LeanResponse {
            natural_frequency_rad_s: w,
            damping_ratio: z,
            gain: 1.2,
        };
        let (ad, bd) = r.discretize(h);
        for x0 in [[0.01, 0.0], [0.0, 0.1], [-0.02, 0.05]] {
            let u = 0.03;
            let mut x = x0;
            let sub = 20_000;
            for _ in 0..sub {
                x = lean_rk4(&r, x, u, h / sub as f64);
            }
            let d = ad * Vector2::from(x0) + bd * u;
            let err = (d[0] - x[0]).abs().max((d[1] - x[1]).abs());
            assert!(err < 1e-10, "ω {w} ζ {z} h {h}: {err:e}");
        }
    }
}

/// The independent model: continuous time, RK4 at 1 ms; the lean ODE per axis; the chair's
/// Eq. 9 dynamics with the handle forces of the *nonlinear* lean model (per arm
/// `(k/g) sin φ` along the robot's axes — φ the achieved lean, g its gain over the command —,
/// turned by β, through `generalized_wrench`) and the robot's inertia (56.3 kg, as configured)
/// added along the push.
fn simulate(
    c: &PushingConfig,
    w: &WheelchairModel,
    resp: &LeanResponse,
    x0: [f64; 6],
    inputs: &[[f64; 3]],
    lengths: &[f64],
) -> Vec<[f64; 6]> {
    let p = w.parameters();
    let lw = w.config().geometry.rear_track_m;
    // Eq. 15 per arm for the commanded lean; the achieved lean is g times it at steady state
    let k = c.robot_mass_kg * c.gravity_m_s2 * c.com_distance_m
        / (2.0 * c.handle_height_above_ball_m)
        / resp.gain;
    let m_add = 56.3;
    let mut m = attendant_model::wheelchair::mass_matrix(&p);
    m[(0, 0)] += m_add;
    let mi = m.try_inverse().expect("M");
    let deriv = |x: &[f64; 6], u: &[f64; 3]| -> [f64; 6] {
        let fb = Vector2::new(k * x[2].sin(), k * x[4].sin());
        let (s, co) = u[2].sin_cos();
        let fw = Vector2::new(co * fb.x - s * fb.y, s * fb.x + co * fb.y);
        let g = w.generalized_wrench(&HandleWrench {
            left_force_w_n: fw,
            right_force_w_n: fw,
            moment_n_m: 0.0,
        });
        let sp = WheelchairSpeed {
            forward_m_s: x[0],
            yaw_rate_rad_s: x[1],
        };
        let acc = mi * (g - coriolis(&p, sp) - viscous_friction(&p, lw, sp));
        let wn = resp.natural_frequency_rad_s;
        let z = resp.damping_ratio;
        let lean =
            |phi: f64, rate: f64, cmd: f64| wn * wn * (resp.gain * cmd - phi) - 2.0 * z * wn * rate;
        [
            acc[0],
            acc[1],
            x[3],
            lean(x[2], x[3], u[0]),
            x[5],
            lean(x[4], x[5], u[1]),
        ]
    };
    let mut out = Vec::new();
    let mut x = x0;
    for (u, &len) in inputs.iter().zip(lengths) {
        let n = (len / 1e-3).round() as usize;
        let h = len / n as f64;
        for _ in 0..n {
            let add = |a: &[f64; 6], b: &[f64; 6], s: f64| {
                let mut r = *a;
                for i in 0..6 {
                    r[i] += s * b[i];
                }
                r
            };
            let k1 = deriv(&x, u);
            let k2 = deriv(&add(&x, &k1, h / 2.0), u);
            let k3 = deriv(&add(&x, &k2, h / 2.0), u);
            let k4 = deriv(&add(&x, &k3, h), u);
            for i in 0..6 {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        out.push(x);
    }
    out
}

/// The states the MPC's equality rows give for fixed inputs: each stage's six rows have the new
/// state on their diagonal; the lean rows do not involve the chair, so they are solved first.
fn predict(mpc: &Mpc, inputs: &[[f64; 3]]) -> Vec<[f64; 6]> {
    let qp = mpc.data();
    let mut z = vec![0.0; qp.n()];
    for (k, u) in inputs.iter().enumerate() {
        z[mpc.input(k, 0)..mpc.input(k, 0) + 3].copy_from_slice(u);
    }
    for k in 0..inputs.len() {
        for j in [2, 3, 4, 5, 0, 1] {
            let r = 6 * k + j;
            let diag = mpc.state(k + 1, j);
            let mut s = qp.b[r];
            for c in 0..qp.n() {
                if c != diag {
                    s -= qp.a.get(r, c) * z[c];
                }
            }
            z[diag] = s / qp.a.get(r, diag);
        }
    }
    (1..=inputs.len())
        .map(|k| mpc.planned_state(&z, k))
        .collect()
}

#[test]
fn prediction_rows_match_an_independent_simulation_of_the_nonlinear_model() {
    let w = chair();
    let c = cfg();
    let n = 20;
    let mc = mpc_cfg(n);
    let mut mpc = Mpc::new(c, mc, steer(), 0.01).expect("mpc");
    let mut inp = input(&w, 0.1, 0.05, [0.3, 0.1]);
    inp.beta_rad = 0.05;
    inp.prediction.lean_state = [0.01, 0.0, 0.002, 0.0];
    let inputs: Vec<[f64; 3]> = (0..n)
        .map(|k| {
            let t = k as f64 * 0.075;
            [
                0.02 + 0.01 * (2.0 * t).sin(),
                0.003 * t.cos(),
                0.05 + 0.1 * t,
            ]
        })
        .collect();
    let lengths: Vec<f64> = (0..n).map(|k| if k == 0 { 0.01 } else { 0.075 }).collect();
    let x0 = [0.1, 0.05, 0.01, 0.0, 0.002, 0.0];
    let truth = simulate(&c, &w, &mc.lean_response, x0, &inputs, &lengths);
    // first pass: linearized about the present; second: about the first pass's trajectory
    let mut errs = Vec::new();
    for pass in 0..3 {
        mpc.update(&inp).expect("update");
        let pred = predict(&mpc, &inputs);
        let (mut ev, mut ew, mut el) = (0.0_f64, 0.0_f64, 0.0_f64);
        for (p, t) in pred.iter().zip(&truth) {
            ev = ev.max((p[0] - t[0]).abs());
            ew = ew.max((p[1] - t[1]).abs());
            el = el.max((p[2] - t[2]).abs()).max((p[4] - t[4]).abs());
        }
        println!(
            "pass {pass}: |Δv| ≤ {ev:.2e} m/s, |Δω| ≤ {ew:.2e} rad/s, |Δφ| ≤ {el:.2e} rad (v: {:.3} → {:.3} m/s)",
            x0[0],
            truth[n - 1][0]
        );
        errs.push((ev, ew, el));
        // linearize about this prediction next
        let mut z = vec![0.0; mpc.data().n()];
        for (k, u) in inputs.iter().enumerate() {
            z[mpc.input(k, 0)..mpc.input(k, 0) + 3].copy_from_slice(u);
            for j in 0..6 {
                z[mpc.state(k + 1, j)] = pred[k][j];
            }
        }
        mpc.accept(&z);
    }
    let dv = (truth[n - 1][0] - x0[0]).abs();
    assert!(dv > 0.05, "the test must move the chair: {dv}");
    // lean rows are exact (zero-order hold); the chair's explicit Euler over 75 ms stages and
    // the linearization leave a small error, which relinearizing about the plan reduces
    let (ev, ew, el) = errs[2];
    assert!(el < 1e-10, "lean {el:e}");
    assert!(ev < 0.05 * dv, "v {ev} of a change {dv}");
    assert!(ew < 0.01, "ω {ew}");
    assert!(
        errs[2].0 <= errs[0].0 + 1e-12,
        "relinearizing does not help: {errs:?}"
    );
}

fn solve_clarabel(mpc: &Mpc) -> Vec<f64> {
    let mut s = clarabel();
    let r = s.solve(mpc.data());
    assert_eq!(r.status, SolveStatus::Solved, "{r:?}");
    s.solution().to_vec()
}

#[test]
fn a_step_plan_respects_every_bound_and_reaches_the_goal() {
    let w = chair();
    let c = cfg();
    // as shipped: no robot inertia in the prediction
    let m = MpcConfig {
        robot_added_mass_kg: 0.0,
        reference_jerk: [1.0, 1.0],
        ..mpc_cfg(20)
    };
    let mut mpc = Mpc::new(c, m, steer(), 0.01).expect("mpc");
    let inp = input(&w, 0.0, 0.0, [0.3, 0.0]);
    mpc.update(&inp).expect("update");
    let z = solve_clarabel(&mpc);
    let worst = mpc.data().worst_row(&z).expect("rows");
    println!("worst row {worst:?}, max slack {:.2e}", mpc.max_slack(&z));
    assert!(worst.amount < 1e-6, "{worst:?}");
    let t = c.tuning;
    let mut prev_v = 0.0;
    for k in 0..20 {
        assert!(z[mpc.input(k, 0)].abs() <= t.lean_limit_rad + 1e-9);
        assert!(z[mpc.input(k, 1)].abs() <= t.lateral_lean_limit_rad + 1e-9);
        let x = mpc.planned_state(&z, k + 1);
        assert!(
            x[0] >= prev_v - 1e-6,
            "stage {k}: the plan slows down {x:?}"
        );
        if k >= 1 {
            let a = (x[0] - prev_v) / 0.075;
            assert!(
                a <= t.accel_limit_m_s2 + mpc.max_slack(&z) + 1e-6,
                "stage {k}: {a} m/s²"
            );
        }
        prev_v = x[0];
    }
    let end = mpc.planned_state(&z, 20)[0];
    // the lean effort about the quasi-static lean makes the plan slower than the 0.35 m/s²
    // ramp (4.9° of lean would be needed): it speeds up monotonically and never passes the goal
    println!("plan: v at the horizon's end {end:.3} m/s (goal 0.3)");
    assert!(end > 0.1 && end < 0.3, "{end}");
    let d = mpc.decode(&z);
    assert!(d.lean_rad[0] > 0.0 && d.beta_rad.is_some());
}

#[test]
fn at_a_steady_speed_the_plan_holds_the_quasi_static_lean_of_the_baseline() {
    let w = chair();
    let c = cfg();
    let mut inp = input(&w, 0.3, 0.0, [0.3, 0.0]);
    // the baseline's lean for this speed (closed form, no acceleration)
    let mut base = Baseline::new(c).expect("baseline");
    base.update(&inp).expect("update");
    let mut cf = ClosedForm::default();
    assert!(cf.solve(base.data()).status.usable());
    let phi_base = cf.solution()[0];
    let mut mpc = Mpc::new(c, mpc_cfg(20), steer(), 0.01).expect("mpc");
    let qs = mpc.quasi_static_lean(&inp, [0.3, 0.0]);
    inp.lean_prev_rad = [qs[0], 0.0];
    // the body already at the lean the model needs: φ = g φc at rest
    inp.prediction.lean_state = [1.28 * qs[0], 0.0, 0.0, 0.0];
    mpc.update(&inp).expect("update");
    let z = solve_clarabel(&mpc);
    let phi_mpc = z[0];
    println!(
        "lean: baseline {:.4}°, MPC first command {:.4}°, quasi-static {:.4}°",
        phi_base.to_degrees(),
        phi_mpc.to_degrees(),
        qs[0].to_degrees()
    );
    // the baseline's tiny lean weight biases it by < 0.1 %
    assert!((phi_base - qs[0]).abs() < 1e-3 * qs[0].abs());
    for k in 1..=20 {
        let v = mpc.planned_state(&z, k)[0];
        assert!((v - 0.3).abs() < 0.01, "stage {k}: v {v}");
    }
    assert!(phi_mpc > 0.0);
}

#[test]
fn non_finite_prediction_input_is_an_error_not_a_qp() {
    let w = chair();
    let mut mpc = Mpc::new(cfg(), mpc_cfg(10), steer(), 0.01).expect("mpc");
    let mut inp = input(&w, 0.1, 0.0, [0.2, 0.0]);
    inp.prediction.lean_state[1] = f64::NAN;
    assert!(mpc.update(&inp).is_err());
    inp.prediction.lean_state[1] = 0.0;
    assert!(mpc.update(&inp).is_ok());
}

#[test]
fn bad_mpc_config_is_a_named_error() {
    for (m, field) in [
        (
            MpcConfig {
                horizon_steps: 1,
                ..mpc_cfg(10)
            },
            "horizon_steps",
        ),
        (
            MpcConfig {
                step_s: -0.1,
                ..mpc_cfg(10)
            },
            "step_s",
        ),
        (
            MpcConfig {
                lean_response: LeanResponse {
                    damping_ratio: f64::NAN,
                    ..mpc_cfg(10).lean_response
                },
                ..mpc_cfg(10)
            },
            "damping_ratio",
        ),
    ] {
        let e = Mpc::new(cfg(), m, steer(), 0.01).expect_err("invalid");
        assert!(e.to_string().contains(field), "{e} should name {field}");
    }
}

#[test]
fn the_mpc_update_allocates_nothing() {
    let w = chair();
    let mut mpc = Mpc::new(cfg(), mpc_cfg(20), steer(), 0.01).expect("mpc");
    let inp = input(&w, 0.1, 0.05, [0.3, 0.0]);
    mpc.update(&inp).expect("update");
    let z = solve_clarabel(&mpc);
    let info = allocation_counter::measure(|| {
        for k in 0..50 {
            let mut i = inp;
            i.prediction.speed[0] = 0.1 + 0.001 * k as f64;
            mpc.update(&i).expect("update");
            mpc.accept(&z);
            let _ = mpc.data().worst_row(&z);
        }
    });
    assert_eq!(info.count_total, 0, "{} allocations", info.count_total);
}

#[cfg(feature = "osqp")]
#[test]
fn osqp_agrees_with_clarabel_on_the_mpc() {
    use attendant_control::solver_osqp::{OsqpConfig, OsqpQp};
    let w = chair();
    let mut mpc = Mpc::new(cfg(), mpc_cfg(20), steer(), 0.01).expect("mpc");
    mpc.update(&input(&w, 0.05, 0.02, [0.3, 0.15]))
        .expect("update");
    let zc = solve_clarabel(&mpc);
    let mut o = OsqpQp::new(OsqpConfig {
        max_iter: 20_000,
        time_limit_s: 10.0,
        tolerance: 1e-9,
        polish: true,
    })
    .expect("osqp");
    let r = o.solve(mpc.data());
    assert!(r.status.usable(), "{r:?}");
    let zo = o.solution();
    let diff = zc
        .iter()
        .zip(zo)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    println!(
        "|z_OSQP − z_Clarabel| ≤ {diff:.2e} ({} OSQP iterations)",
        r.iterations
    );
    assert!(diff < 1e-4, "{diff}");
}

/// A tick of another length rebuilds P, the lean model and the constant rows in place: after a
/// 20 ms tick and back, the QP equals a fresh formulation's (no stale coefficient survives).
#[test]
fn a_changed_tick_length_rebuilds_the_qp_in_place() {
    let w = chair();
    let mut mpc = Mpc::new(cfg(), mpc_cfg(12), steer(), 0.01).expect("mpc");
    let mut inp = input(&w, 0.1, 0.05, [0.3, 0.1]);
    inp.dt_s = 0.02;
    mpc.update(&inp).expect("update");
    let at_20ms = mpc.data().clone();
    inp.dt_s = 0.01;
    mpc.update(&inp).expect("update");
    let mut fresh = Mpc::new(cfg(), mpc_cfg(12), steer(), 0.01).expect("mpc");
    fresh.update(&inp).expect("update");
    assert_eq!(
        mpc.data(),
        fresh.data(),
        "in-place rebuild differs from a fresh build"
    );
    // and the 20 ms QP really was different (the test would otherwise prove nothing)
    assert_ne!(at_20ms.p.nzval, fresh.data().p.nzval);
    assert_ne!(at_20ms.a.nzval, fresh.data().a.nzval);
}

/// Determinism of OSQP on the MPC: two solvers updated in place through the same 30 problems
/// agree bit for bit. The harness found OSQP runs not replayable (its automatic rho-update
/// interval comes from measured time; fixed by setting the interval). This check does not
/// reproduce that bug without the fix — it passed 3 of 3 runs either way — so it guards the
/// property, not the cause; the harness's twin comparison is what caught it.
#[cfg(feature = "osqp")]
#[test]
fn two_osqp_solvers_fed_the_same_mpc_problems_agree_bit_for_bit() {
    use attendant_control::solver_osqp::{OsqpConfig, OsqpQp};
    let w = chair();
    let mut mpc = Mpc::new(cfg(), mpc_cfg(20), steer(), 0.01).expect("mpc");
    let osqp = || {
        OsqpQp::new(OsqpConfig {
            max_iter: 4000,
            time_limit_s: 10.0,
            tolerance: 1e-7,
            polish: false,
        })
        .expect("osqp")
    };
    let (mut a, mut b) = (osqp(), osqp());
    for k in 0..30 {
        mpc.update(&input(&w, 0.01 * k as f64, 0.05, [0.3, 0.15]))
            .expect("update");
        let (ra, rb) = (a.solve(mpc.data()), b.solve(mpc.data()));
        assert_eq!(ra.iterations, rb.iterations, "tick {k}");
        assert_eq!(a.solution(), b.solution(), "tick {k}");
    }
}

/// The reference over the horizon is the command shaper's own future: the shaper, run on tick by
/// tick with the command held, passes through the MPC's reference at every state time (from a
/// state mid-ramp, with the shaper's limits equal to the tuning's comfort bounds); and it is
/// not the acceleration-only ramp the MPC used before the shaper limited jerk.
#[test]
fn the_reference_is_the_command_shapers_future() {
    use attendant_control::command::{CommandLimits, CommandShaper, VelocityCommand};
    let w = chair();
    let c = cfg();
    let mut mpc = Mpc::new(c, mpc_cfg(20), steer(), 0.01).expect("mpc");
    let mut shaper = CommandShaper::new(CommandLimits {
        max_speed_m_s: 0.45,
        max_yaw_rate_rad_s: 0.3,
        max_accel_m_s2: c.tuning.accel_limit_m_s2,
        max_yaw_accel_rad_s2: c.tuning.yaw_accel_limit_rad_s2,
        max_jerk_m_s3: 1.0,
        max_yaw_jerk_rad_s3: 1.0,
        timeout_s: 10.0,
    })
    .expect("shaper");
    let cmd = VelocityCommand {
        v_m_s: 0.3,
        omega_rad_s: -0.25,
        stamp_s: 0.0,
    };
    let mut now = shaper.step(0.0, Some(cmd), 0.01);
    for k in 1..25 {
        now = shaper.step(k as f64 * 0.01, Some(cmd), 0.01);
    }
    assert!(
        now.accel_m_s2 > 0.2 && now.yaw_accel_rad_s2 < -0.2,
        "{now:?}"
    );
    let mut inp = input(&w, now.v_m_s, now.omega_rad_s, [0.3, -0.25]);
    inp.prediction.speed_rate = [now.accel_m_s2, now.yaw_accel_rad_s2];
    mpc.update(&inp).expect("update");
    let mut future = vec![[now.v_m_s, now.omega_rad_s]];
    for k in 25..300 {
        let o = shaper.step(k as f64 * 0.01, Some(cmd), 0.01);
        future.push([o.v_m_s, o.omega_rad_s]);
    }
    let mut gap_to_accel_only: f64 = 0.0;
    for k in 1..=20 {
        let t = 0.01 + (k - 1) as f64 * 0.075;
        let i = (t / 0.01 + 1e-9).floor() as usize;
        let f = t / 0.01 - i as f64;
        let r = mpc.reference_speed(k);
        for j in 0..2 {
            let shaped = future[i][j] + f * (future[i + 1][j] - future[i][j]);
            assert!(
                (r[j] - shaped).abs() < 1e-12,
                "state {k} axis {j}: MPC {} against the shaper's {shaped}",
                r[j]
            );
            let start = [now.v_m_s, now.omega_rad_s][j];
            let goal = [0.3, -0.25][j];
            let a = [c.tuning.accel_limit_m_s2, c.tuning.yaw_accel_limit_rad_s2][j];
            let accel_only = start + (goal - start).clamp(-a * t, a * t);
            gap_to_accel_only = gap_to_accel_only.max((r[j] - accel_only).abs());
        }
    }
    assert!(gap_to_accel_only > 0.01, "{gap_to_accel_only}");
}
