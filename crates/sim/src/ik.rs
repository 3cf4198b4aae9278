//! Inverse kinematics for the initial grasp: damped least squares on the arm joints only (body
//! upright), from several seeds; of the solutions that reach the target, the one farthest from
//! its joint stops wins.

use attendant_interface::ARM_JOINTS;
use attendant_model::multibody::MultibodyModel;
use attendant_model::robot::Side;
use nalgebra::{Matrix3, Matrix6xX, SMatrix, Vector3};

use crate::SimError;
use crate::plant::{NV, PlantIndex, nearest_arm_stops};

/// A relaxed posture for an arm holding nothing (elbows bent, hands in front of the body).
pub fn default_posture(_model: &MultibodyModel, _ix: &PlantIndex) -> [[f64; ARM_JOINTS]; 2] {
    let q = [0.0, 0.6, 0.0, 1.4, 0.0, 0.3, 0.0];
    [q, q]
}

/// Joint angles that put the `side` end effector at `target` (tree frame: ball-centre origin),
/// with the rest of the robot at `base_q` (body pose, other arm), within the joint limits.
pub fn reach(
    model: &MultibodyModel,
    ix: &PlantIndex,
    side: Side,
    target: &Vector3<f64>,
    base_q: &[f64; NV],
) -> Result<[f64; ARM_JOINTS], SimError> {
    let s = match side {
        Side::Left => 0,
        Side::Right => 1,
    };
    let frame = model
        .frame_index(&side.ee_frame())
        .ok_or_else(|| SimError::Config("no end-effector frame".into()))?;
    let mut data = model.data();
    let mut jac = Matrix6xX::zeros(model.nv());
    let seeds: [[f64; ARM_JOINTS]; 4] = [
        [0.0, 0.6, 0.0, 1.4, 0.0, 0.3, 0.0],
        [0.0, 0.3, 0.0, 1.0, 0.0, 0.0, 0.0],
        [0.3, 0.8, 0.2, 1.2, -0.2, 0.4, 0.0],
        [-0.3, 0.8, -0.2, 1.2, 0.2, 0.4, 0.0],
    ];
    let mut best: Option<([f64; ARM_JOINTS], f64, f64)> = None;
    for seed in seeds {
        let mut q = *base_q;
        for j in 0..ARM_JOINTS {
            q[ix.arm[s][j]] = seed[j];
        }
        let mut residual = f64::INFINITY;
        for _ in 0..300 {
            if model.forward_kinematics(&mut data, &q).is_err() {
                break;
            }
            let p = model.frame_pose(&data, frame).translation.vector;
            let e = target - p;
            residual = e.norm();
            if residual < 1e-7 {
                break;
            }
            model.frame_jacobian(&data, frame, &mut jac);
            let mut ja = SMatrix::<f64, 3, ARM_JOINTS>::zeros();
            for r in 0..3 {
                for c in 0..ARM_JOINTS {
                    ja[(r, c)] = jac[(r, ix.arm[s][c])];
                }
            }
            let lambda2 = 1e-3;
            let Some(inv) = (ja * ja.transpose() + Matrix3::identity() * lambda2).try_inverse()
            else {
                break;
            };
            let dq = ja.transpose() * inv * e;
            for j in 0..ARM_JOINTS {
                let i = ix.arm[s][j];
                let b = &model.bodies()[i];
                // stay a little inside the limits
                let margin = 0.05;
                q[i] = (q[i] + dq[j].clamp(-0.2, 0.2))
                    .clamp(b.lower_rad + margin, b.upper_rad - margin);
            }
        }
        let sol: [f64; ARM_JOINTS] = ix.arm[s].map(|i| q[i]);
        let stop_margin = nearest_arm_stops(model, ix, &q)[s].1;
        // among the seeds that reach the target, the posture farthest from a joint stop wins
        // (with the closest-residual rule the grasp sat 0.167 rad above the shoulder's −2° stop,
        // 0.201 with this one, and the stop's force reached the handles whenever the chair
        // pulled an arm out; docs/impedance.md); if none reaches it, the closest
        const REACHED_M: f64 = 1e-6;
        let better = match best {
            None => true,
            Some((_, r, m)) => match (residual < REACHED_M, r < REACHED_M) {
                (true, true) => stop_margin > m,
                (true, false) => true,
                (false, true) => false,
                (false, false) => residual < r,
            },
        };
        if better {
            best = Some((sol, residual, stop_margin));
        }
    }
    match best {
        Some((q, r, _)) if r < 1e-4 => Ok(q),
        Some((_, r, _)) => Err(SimError::Unreachable {
            side: side.prefix(),
            residual_m: r,
        }),
        None => Err(SimError::Unreachable {
            side: side.prefix(),
            residual_m: f64::INFINITY,
        }),
    }
}
