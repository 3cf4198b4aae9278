//! The arms' joint-limited reach at the handles, against the standoff (ball centre to handle
//! line), the steering angle β (the handles rotated about the rear-axle midpoint, Fig. 7) and
//! the body's lean back while braking (a ballbot decelerating at a leans back by ≈ a/g: 2° at
//! the 0.35 m/s² comfort limit, which takes the shoulders ≈ 3 cm back).
//!
//! For each case the hand target is reached by damped least squares with, in its null space, a
//! gradient step away from the joint stops (barrier `Σ 1/d²` over the distances `d` to both
//! stops of each joint), each step projected onto the joint ranges, from the grasping posture
//! the simulator starts in: a posture far from the stops that reaches the target, or the
//! closest reach within the ranges if none does (a local method: "out of reach" is what it
//! finds from the grasp, not a proof). This is
//! what any posture controller could at best achieve; docs/pushing.md ("Open: the right arm at a
//! joint limit") reads the figures. `cargo test --release -p attendant-sim --test arm_reach -- --nocapture`
//! (the table: add `--ignored`).
#![allow(missing_docs)]

use attendant_model::robot::{RobotDescription, Side};
use attendant_model::wheelchair::{WheelchairConfig, WheelchairModel};
use attendant_sim::{SimConfig, Simulator};
use nalgebra::{Matrix3, Matrix6xX, SMatrix, Vector3};

fn root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The best reach of one hand.
#[derive(Debug, Clone, Copy)]
struct Reach {
    /// Distance left between the hand and its target, m.
    residual_m: f64,
    /// Smallest distance of any arm joint from a stop, rad.
    stop_margin_rad: f64,
    /// Which joint (1-based) that is.
    nearest_joint: usize,
    /// Smallest singular value of the arm's 3×7 position Jacobian, m.
    s_min_m: f64,
}

/// The robot grasping the empty chair's handles from `standoff_m`; the chair then turned by
/// `beta_rad` about its rear-axle midpoint and the body leaned back by `lean_back_rad` (about
/// the y axis, from its equilibrium lean): the best reach of each arm [left, right].
fn best_reach(standoff_m: f64, beta_rad: f64, lean_back_rad: f64) -> [Reach; 2] {
    let robot = RobotDescription::load(&root().join("config/robot/ballbot.toml")).expect("robot");
    let cfg =
        WheelchairConfig::load(&root().join("config/wheelchair/empty.toml")).expect("wheelchair");
    let chair = WheelchairModel::new(cfg, 9.81).expect("chair model");
    let sim_cfg = SimConfig {
        handle_standoff_m: standoff_m,
        ..SimConfig::default()
    };
    let sim = Simulator::new(&robot, Some(chair), sim_cfg, Vec::new(), Vec::new(), 1).expect("sim");
    let plant = sim.plant();
    let ix = plant.index();
    let model = plant.model();
    let mut q0 = sim.state().q;
    // lean_x is the body's rotation about y (pitch): negative leans back (docs/ballbot-dynamics.md)
    q0[ix.lean_x] -= lean_back_rad;
    let mut chair_state = sim.state().chair;
    chair_state.heading_rad = beta_rad;
    let handles = plant.handle_positions_i_m(&chair_state).expect("handles");
    let mut data = model.data();
    let mut jac = Matrix6xX::zeros(model.nv());
    std::array::from_fn(|s| {
        let side = Side::BOTH[s];
        let frame = model.frame_index(&side.ee_frame()).expect("frame");
        let target = handles[s] - Vector3::new(0.0, 0.0, plant.ball_radius_m());
        let mut q = q0;
        let mut residual = f64::INFINITY;
        let mut ja = SMatrix::<f64, 3, 7>::zeros();
        for _ in 0..3000 {
            model.forward_kinematics(&mut data, &q).expect("kinematics");
            let e = target - model.frame_pose(&data, frame).translation.vector;
            residual = e.norm();
            model.frame_jacobian(&data, frame, &mut jac);
            for r in 0..3 {
                for c in 0..7 {
                    ja[(r, c)] = jac[(r, ix.arm[s][c])];
                }
            }
            let inv = (ja * ja.transpose() + Matrix3::identity() * 1e-4)
                .try_inverse()
                .expect("damped inverse");
            let pinv = ja.transpose() * inv;
            let mut grad = SMatrix::<f64, 7, 1>::zeros();
            for j in 0..7 {
                let b = &model.bodies()[ix.arm[s][j]];
                let lo = q[ix.arm[s][j]] - b.lower_rad;
                let hi = b.upper_rad - q[ix.arm[s][j]];
                grad[j] = 1.0 / (lo * lo).max(1e-4) - 1.0 / (hi * hi).max(1e-4);
            }
            let null = SMatrix::<f64, 7, 7>::identity() - pinv * ja;
            let dq = pinv * e + null * grad * 1e-5;
            // projected onto the joint ranges: a residual left is a target out of their reach
            for j in 0..7 {
                let i = ix.arm[s][j];
                let b = &model.bodies()[i];
                q[i] = (q[i] + dq[j].clamp(-0.02, 0.02)).clamp(b.lower_rad, b.upper_rad);
            }
        }
        let (nearest_joint, stop_margin_rad) = plant.nearest_arm_stops(&q)[s];
        Reach {
            residual_m: residual,
            stop_margin_rad,
            nearest_joint,
            s_min_m: ja.singular_values().min(),
        }
    })
}

/// The forward hand of a turn is the one the handles' rotation moves away from the body.
fn forward_hand(beta_rad: f64, r: [Reach; 2]) -> Reach {
    // a positive chair heading (turning left) moves the right handle forward
    if beta_rad > 0.0 { r[1] } else { r[0] }
}

/// At the 0.38 m the controllers stand at, β = 17° (the 0.15 rad/s turn at 0.2 m/s) leaves the
/// forward arm reachable only 0.17 rad from its shoulder stop (j2, −2°) with σ_min(J) 6 cm; with
/// the 2° lean back of a stop from that turn no posture within the joint limits reaches the
/// handle (the margin-seeking reach ends 2.6 cm short). 4 cm closer, the same braking turn is reached 0.18 rad from
/// every stop with σ_min(J) 6.6 cm.
#[test]
fn the_forward_arm_runs_out_of_reach_in_a_braking_turn_at_0_38_m_and_not_at_0_34_m() {
    let beta = 17f64.to_radians();
    let brake = 2f64.to_radians();
    let turn = forward_hand(beta, best_reach(0.38, beta, 0.0));
    eprintln!("0.38 m, 17°, upright: {turn:?}");
    assert!(turn.residual_m < 1e-5, "{turn:?}");
    assert!(
        turn.stop_margin_rad < 0.2 && turn.nearest_joint == 2,
        "{turn:?}"
    );
    let braking = forward_hand(beta, best_reach(0.38, beta, brake));
    eprintln!("0.38 m, 17°, 2° back: {braking:?}");
    assert!(braking.residual_m > 0.01, "{braking:?}");
    let closer = best_reach(0.34, beta, brake);
    eprintln!("0.34 m, 17°, 2° back: {closer:?}");
    for r in closer {
        assert!(r.residual_m < 1e-5, "{r:?}");
        assert!(r.stop_margin_rad > 0.15, "{r:?}");
        assert!(r.s_min_m > 0.05, "{r:?}");
    }
}

#[test]
#[ignore = "prints the reach table of docs/pushing.md (≈ 10 s)"]
fn reach_table() {
    println!(
        "standoff  β(°)  lean back(°)  forward hand: residual (m), stop margin (rad, joint), σ_min (m); rear hand: residual, stop margin"
    );
    for standoff in [0.30, 0.34, 0.36, 0.38] {
        for beta_deg in [0.0f64, 10.0, 14.0, 17.0, 20.0, 25.0] {
            for lean_deg in [0.0f64, 2.0] {
                let beta = beta_deg.to_radians();
                let both = best_reach(standoff, beta, lean_deg.to_radians());
                let r = forward_hand(beta, both);
                let rear = if beta > 0.0 { both[0] } else { both[1] };
                println!(
                    "{standoff:.2}  {beta_deg:4.0}  {lean_deg:3.0}   {:.4}  {:.3} (j{})  {:.3}   rear hand: {:.4}  {:.3}",
                    r.residual_m,
                    r.stop_margin_rad,
                    r.nearest_joint,
                    r.s_min_m,
                    rear.residual_m,
                    rear.stop_margin_rad
                );
            }
        }
    }
}
