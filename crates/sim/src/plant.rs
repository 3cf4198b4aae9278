//! The coupled plant: ballbot (ball rolling on the floor, body yaw and lean), both 7-DoF arms,
//! the two grasps, and the wheelchair. Derivation in `docs/simulator.md`.
//!
//! The robot is one 19-DoF multibody tree built from the project URDF with two prismatic joints
//! prepended for the ball's rolling translation: `q = [x_ball, y_ball, yaw, lean_x, lean_y,
//! left j1…j7, right j1…j7]`. Rolling without slip adds the ball's rolling inertia `I_b/r²` to
//! the translation DoFs; the ball drive's torque acts between body and ball, so its generalized
//! force is `J_ballᵀ T − J_bodyᵀ T`. Because the arms are part of the tree, their reaction on the
//! body and their effect on the CoM come out of the dynamics (CRBA/RNEA), not from a side model.
//!
//! Each hand holds its wheelchair handle through a stiff translational spring–damper (the grasp
//! is not rigid in reality and a penalty spring keeps the coupled ODE explicit; no moment is
//! transmitted: the paper's rotational stiffness is zero, so the hands pass forces only). The
//! handle keeps the chair's planar motion: the horizontal part of the grasp force drives the
//! wheelchair model (Sec. III-A), the vertical part goes to the floor through the chair.

use attendant_interface::{ARM_JOINTS, ActuatorCommand};
use attendant_model::multibody::{MultibodyData, MultibodyModel};
use attendant_model::robot::{BODY_JOINTS, BODY_LINK, RobotDescription, Side};
use attendant_model::wheelchair::{
    HandleWrench, WheelchairDerivative, WheelchairModel, WheelchairSpeed, WheelchairState,
};
use nalgebra::{Matrix3, Matrix6xX, SMatrix, SVector, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::SimError;

/// Degrees of freedom of the robot tree in the simulator.
pub const NV: usize = 19;
type MatN = SMatrix<f64, NV, NV>;
type VecN = SVector<f64, NV>;

/// Fixed-step integrator of the plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Classical 4th-order Runge–Kutta.
    Rk4,
    /// Semi-implicit (symplectic) Euler: velocities first, then positions with the new velocities.
    SemiImplicitEuler,
}

/// Plant parameters that are not in the robot or wheelchair descriptions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlantConfig {
    /// Integrator.
    pub integrator: Integrator,
    /// Grasp spring stiffness per axis, N/m. Typical 5e3–5e4.
    pub grasp_stiffness_n_per_m: f64,
    /// Grasp damping per axis, N·s/m.
    pub grasp_damping_n_s_per_m: f64,
    /// Stiffness of the joint-limit stops, N·m/rad.
    pub joint_limit_stiffness_n_m_per_rad: f64,
    /// Damping of the joint-limit stops, N·m·s/rad.
    pub joint_limit_damping_n_m_s_per_rad: f64,
    /// Test rig: weld the ball and the body to the world (the arms move on a fixed base).
    pub lock_body: bool,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            integrator: Integrator::SemiImplicitEuler,
            grasp_stiffness_n_per_m: 20_000.0,
            grasp_damping_n_s_per_m: 300.0,
            joint_limit_stiffness_n_m_per_rad: 500.0,
            joint_limit_damping_n_m_s_per_rad: 10.0,
            lock_body: false,
        }
    }
}

/// Indices of the plant's DoFs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlantIndex {
    /// Ball translation x in {I}.
    pub ball_x: usize,
    /// Ball translation y in {I}.
    pub ball_y: usize,
    /// Body yaw.
    pub yaw: usize,
    /// Lean toward +x_H.
    pub lean_x: usize,
    /// Lean toward +y_H.
    pub lean_y: usize,
    /// Arm joints, [left, right] × 7.
    pub arm: [[usize; ARM_JOINTS]; 2],
}

/// Full plant state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantState {
    /// Simulation time, s.
    pub time_s: f64,
    /// Robot configuration (see [`PlantIndex`]); prismatic entries in m, others in rad.
    pub q: [f64; NV],
    /// Robot velocities.
    pub v: [f64; NV],
    /// Ball rotation relative to the body, integrated per plane [x, y], rad (what the encoders see).
    pub encoder_rad: [f64; 2],
    /// Wheelchair state.
    pub chair: WheelchairState,
}

/// External loads on the plant during one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantLoads {
    /// Force on the robot body, {I}, N.
    pub body_force_i_n: Vector3<f64>,
    /// Height above the ball centre (along the body axis) where it acts, m.
    pub body_force_height_m: f64,
    /// Force on the wheelchair at its CoM, frame {W}, N.
    pub chair_force_w_n: Vector2<f64>,
    /// Force on each end effector [left, right], {I}, N.
    pub hand_force_i_n: [Vector3<f64>; 2],
}

/// Quantities of the last evaluation, for sensors and logs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantDiagnostics {
    /// Grasp force on each end effector, {I}, N.
    pub grasp_force_i_n: [Vector3<f64>; 2],
    /// End-effector positions, {I} (z from the floor), m.
    pub ee_position_i_m: [Vector3<f64>; 2],
    /// Handle positions, {I} (z from the floor), m.
    pub handle_position_i_m: [Vector3<f64>; 2],
    /// Joint torques actually applied by the actuators (after limits), N·m.
    pub joint_torque_n_m: [[f64; ARM_JOINTS]; 2],
    /// Ball drive torques actually applied [x, y] (after limit, before friction), N·m.
    pub ball_torque_n_m: [f64; 2],
    /// Yaw torque applied, N·m.
    pub yaw_torque_n_m: f64,
    /// Relative ball rates per plane [x, y], rad/s.
    pub encoder_rate_rad_s: [f64; 2],
    /// Kinetic energy of the robot (tree plus ball rolling), J.
    pub robot_kinetic_energy_j: f64,
    /// Generalized wrench on the wheelchair from the handles, [F_x, τ_z].
    pub chair_wrench: Vector2<f64>,
}

#[derive(Debug, Clone, Copy)]
struct Deriv {
    qd: [f64; NV],
    vd: [f64; NV],
    enc: [f64; 2],
    chair: WheelchairDerivative,
}

/// The plant.
#[derive(Debug, Clone)]
pub struct Plant {
    cfg: PlantConfig,
    model: MultibodyModel,
    data: MultibodyData,
    jac: Matrix6xX<f64>,
    jac_body: Matrix6xX<f64>,
    index: PlantIndex,
    ee_frame: [usize; 2],
    body_frame: usize,
    ball_radius_m: f64,
    ball_rolling_mass_kg: f64,
    drive: attendant_model::robot::DriveConfig,
    effort_limit_n_m: [[f64; ARM_JOINTS]; 2],
    limits: [(f64, f64); NV],
    chair: Option<WheelchairModel>,
    grasped: bool,
    last: PlantDiagnostics,
}

/// The URDF of the robot with the ball's rolling translation added as two prismatic joints.
fn rolling_urdf(robot: &RobotDescription) -> urdf_rs::Robot {
    let mut u = robot.urdf.clone();
    let root = u
        .links
        .iter()
        .find(|l| !robot.urdf.joints.iter().any(|j| j.child.link == l.name))
        .map(|l| l.name.clone())
        .unwrap_or_else(|| "base_link".to_string());
    let link = |name: &str| urdf_rs::Link {
        name: name.to_string(),
        inertial: urdf_rs::Inertial::default(),
        visual: Vec::new(),
        collision: Vec::new(),
    };
    let joint = |name: &str, parent: &str, child: &str, axis: [f64; 3]| urdf_rs::Joint {
        name: name.to_string(),
        joint_type: urdf_rs::JointType::Prismatic,
        origin: urdf_rs::Pose::default(),
        parent: urdf_rs::LinkName {
            link: parent.to_string(),
        },
        child: urdf_rs::LinkName {
            link: child.to_string(),
        },
        axis: urdf_rs::Axis {
            xyz: urdf_rs::Vec3(axis),
        },
        limit: urdf_rs::JointLimit {
            lower: -1e6,
            upper: 1e6,
            effort: 1e9,
            velocity: 1e9,
            ..robot
                .urdf
                .joints
                .first()
                .map(|j| j.limit.clone())
                .unwrap_or_else(default_limit)
        },
        calibration: None,
        dynamics: None,
        mimic: None,
        safety_controller: None,
    };
    u.links.push(link("world"));
    u.links.push(link("ball_x_link"));
    u.joints
        .push(joint("ball_x", "world", "ball_x_link", [1.0, 0.0, 0.0]));
    u.joints
        .push(joint("ball_y", "ball_x_link", &root, [0.0, 1.0, 0.0]));
    u
}

fn default_limit() -> urdf_rs::JointLimit {
    urdf_rs::JointLimit {
        lower: 0.0,
        upper: 0.0,
        effort: 0.0,
        velocity: 0.0,
        acceleration: f64::INFINITY,
        deceleration: f64::INFINITY,
        jerk: f64::INFINITY,
    }
}

/// Distance of each arm joint in `q` from the nearer of its position stops (the URDF's
/// `lower`/`upper`), rad, [left, right]; negative past a stop.
pub fn arm_stop_margins_rad(
    model: &MultibodyModel,
    ix: &PlantIndex,
    q: &[f64; NV],
) -> [[f64; ARM_JOINTS]; 2] {
    let bodies = model.bodies();
    ix.arm.map(|arm| {
        arm.map(|i| {
            let b = &bodies[i];
            (q[i] - b.lower_rad).min(b.upper_rad - q[i])
        })
    })
}

/// Per arm [left, right]: the joint (1-based) nearest its position stop and its distance from
/// it, rad (negative past the stop) — the smallest of [`arm_stop_margins_rad`].
pub fn nearest_arm_stops(
    model: &MultibodyModel,
    ix: &PlantIndex,
    q: &[f64; NV],
) -> [(usize, f64); 2] {
    arm_stop_margins_rad(model, ix, q).map(|arm| {
        arm.iter().enumerate().fold(
            (0, f64::INFINITY),
            |(j, m), (k, &d)| {
                if d < m { (k + 1, d) } else { (j, m) }
            },
        )
    })
}

impl Plant {
    /// Builds the plant; `chair` is `None` for a robot alone.
    pub fn new(
        robot: &RobotDescription,
        chair: Option<WheelchairModel>,
        cfg: PlantConfig,
    ) -> Result<Self, SimError> {
        let urdf = rolling_urdf(robot);
        let gravity = Vector3::new(0.0, 0.0, -robot.config.gravity_m_s2);
        let model = MultibodyModel::from_urdf(&urdf, &[], gravity)
            .map_err(|e| SimError::Model(attendant_model::ModelError::in_memory(e)))?;
        if model.nv() != NV {
            return Err(SimError::Config(format!(
                "the robot tree has {} DoF, the simulator expects {NV}",
                model.nv()
            )));
        }
        let find = |n: &str| {
            model
                .joint_index(n)
                .ok_or_else(|| SimError::Config(format!("joint `{n}` missing")))
        };
        let mut arm = [[0usize; ARM_JOINTS]; 2];
        let mut effort_limit_n_m = [[0.0; ARM_JOINTS]; 2];
        for (s, side) in Side::BOTH.iter().enumerate() {
            for (j, name) in side.joint_names().iter().enumerate() {
                arm[s][j] = find(name)?;
                effort_limit_n_m[s][j] = model.bodies()[arm[s][j]].effort_limit_n_m;
            }
        }
        let index = PlantIndex {
            ball_x: find("ball_x")?,
            ball_y: find("ball_y")?,
            yaw: find(BODY_JOINTS[0])?,
            lean_x: find(BODY_JOINTS[1])?,
            lean_y: find(BODY_JOINTS[2])?,
            arm,
        };
        let frame = |n: &str| {
            model
                .frame_index(n)
                .ok_or_else(|| SimError::Config(format!("frame `{n}` missing")))
        };
        let ee_frame = [
            frame(&Side::Left.ee_frame())?,
            frame(&Side::Right.ee_frame())?,
        ];
        let body_frame = frame(BODY_LINK)?;
        let mut limits = [(f64::NEG_INFINITY, f64::INFINITY); NV];
        for (i, b) in model.bodies().iter().enumerate() {
            limits[i] = (b.lower_rad, b.upper_rad);
        }
        // the lean joints' URDF limits are a modelling range, not a hard stop: a falling robot
        // is detected by the runner; the tree must not bounce off ±0.35 rad
        limits[index.lean_x] = (f64::NEG_INFINITY, f64::INFINITY);
        limits[index.lean_y] = (f64::NEG_INFINITY, f64::INFINITY);
        limits[index.yaw] = (f64::NEG_INFINITY, f64::INFINITY);
        let data = model.data();
        let r = robot.ball.radius_m;
        Ok(Self {
            cfg,
            jac: Matrix6xX::zeros(NV),
            jac_body: Matrix6xX::zeros(NV),
            data,
            model,
            index,
            ee_frame,
            body_frame,
            ball_radius_m: r,
            ball_rolling_mass_kg: robot.ball.inertia_kg_m2 / (r * r),
            drive: robot.config.drive,
            effort_limit_n_m,
            limits,
            grasped: chair.is_some(),
            chair,
            last: PlantDiagnostics::default(),
        })
    }

    /// DoF indices.
    pub fn index(&self) -> PlantIndex {
        self.index
    }

    /// The robot tree used by the simulator.
    pub fn model(&self) -> &MultibodyModel {
        &self.model
    }

    /// The wheelchair model, if any.
    pub fn chair(&self) -> Option<&WheelchairModel> {
        self.chair.as_ref()
    }

    /// Replaces the wheelchair's parameters mid-run (a person sits down); the state carries over.
    pub fn set_chair(&mut self, chair: WheelchairModel) {
        self.chair = Some(chair);
    }

    /// Lets go of (or grabs) the handles.
    pub fn set_grasped(&mut self, grasped: bool) {
        self.grasped = grasped && self.chair.is_some();
    }

    /// [`nearest_arm_stops`] of this plant's model.
    pub fn nearest_arm_stops(&self, q: &[f64; NV]) -> [(usize, f64); 2] {
        nearest_arm_stops(&self.model, &self.index, q)
    }

    /// Angle of the CoM of everything above the ball from the body axis, per plane [x, y], rad,
    /// for the arm configuration in `q` (body pose ignored).
    pub fn com_offset_upright_rad(&self, q: &[f64; NV]) -> [f64; 2] {
        let mut qq = *q;
        for i in [
            self.index.ball_x,
            self.index.ball_y,
            self.index.yaw,
            self.index.lean_x,
            self.index.lean_y,
        ] {
            qq[i] = 0.0;
        }
        let mut data = self.model.data();
        if self.model.forward_kinematics(&mut data, &qq).is_err() {
            return [0.0; 2];
        }
        let c = self.above_ball_com(&data);
        [c.x.atan2(c.z), c.y.atan2(c.z)]
    }

    /// CoM of everything above the ball (the ball's own body excluded), tree frame, m.
    fn above_ball_com(&self, data: &MultibodyData) -> Vector3<f64> {
        let ball = self.index.ball_y;
        let mp = self.model.mass_properties(data, |i| i != ball);
        mp.com_m - data.body_pose[ball].translation.vector
    }

    /// The true CoM lean of the robot in {H} per plane [x, y], rad (angle of the line from the
    /// ball centre to the CoM above it). Valid after a step or [`Plant::evaluate`].
    pub fn com_lean_rad(&self, s: &PlantState) -> [f64; 2] {
        let c = self.above_ball_com(&self.data);
        let (sn, cs) = s.q[self.index.yaw].sin_cos();
        let ch = Vector3::new(cs * c.x + sn * c.y, -sn * c.x + cs * c.y, c.z);
        [ch.x.atan2(ch.z), ch.y.atan2(ch.z)]
    }

    /// World poses (tree frame: origin at the floor point below the start, z from the ball
    /// centre) of every body of the tree after the last evaluation.
    pub fn body_poses(&self) -> &[nalgebra::Isometry3<f64>] {
        &self.data.body_pose
    }

    /// Ball radius, m.
    pub fn ball_radius_m(&self) -> f64 {
        self.ball_radius_m
    }

    /// Diagnostics of the last derivative evaluation at the start of a step.
    pub fn diagnostics(&self) -> &PlantDiagnostics {
        &self.last
    }

    /// World positions (floor-referenced z) of the two handles for a chair state.
    pub fn handle_positions_i_m(&self, chair: &WheelchairState) -> Option<[Vector3<f64>; 2]> {
        let c = self.chair.as_ref()?;
        let g = &c.config().geometry;
        let (s, co) = chair.heading_rad.sin_cos();
        let pts = [
            Vector2::new(-g.handle_offset_m, 0.5 * g.handle_spacing_m),
            Vector2::new(-g.handle_offset_m, -0.5 * g.handle_spacing_m),
        ];
        Some(pts.map(|r| {
            Vector3::new(
                chair.x_i_m + co * r.x - s * r.y,
                chair.y_i_m + s * r.x + co * r.y,
                g.handle_height_m,
            )
        }))
    }

    fn eval(&mut self, s: &PlantState, cmd: &ActuatorCommand, loads: &PlantLoads) -> Deriv {
        let ix = self.index;
        let r = self.ball_radius_m;
        // the tree's origin is the ball centre at height r: floor z = tree z + r
        // q and v are [f64; NV] and the model has NV joints (checked in new): this cannot fail
        let _ = self.model.bias_forces(&mut self.data, &s.q, &s.v);
        let mut qf = VecN::zeros();
        for i in 0..NV {
            qf[i] = -self.data.tau[i];
        }
        self.model.crba(&mut self.data);
        let mut m = MatN::zeros();
        for i in 0..NV {
            for j in 0..NV {
                m[(i, j)] = self.data.mass_matrix[(i, j)];
            }
        }
        m[(ix.ball_x, ix.ball_x)] += self.ball_rolling_mass_kg;
        m[(ix.ball_y, ix.ball_y)] += self.ball_rolling_mass_kg;
        let mut diag = PlantDiagnostics::default();

        // body angular velocity and orientation
        self.model
            .frame_jacobian(&self.data, self.body_frame, &mut self.jac_body);
        let body_pose = self.model.frame_pose(&self.data, self.body_frame);
        let rb: Matrix3<f64> = *body_pose.rotation.to_rotation_matrix().matrix();
        let mut w_body = Vector3::zeros();
        for c in 0..NV {
            for k in 0..3 {
                w_body[k] += self.jac_body[(3 + k, c)] * s.v[c];
            }
        }
        let w_ball = Vector3::new(-s.v[ix.ball_y] / r, s.v[ix.ball_x] / r, 0.0);
        let rel = rb.transpose() * (w_ball - w_body);
        let enc_rate = [rel.y, -rel.x];
        diag.encoder_rate_rad_s = enc_rate;

        // ball drive: torque on the ball about the body's +y (plane x) and −x (plane y)
        let d = &self.drive;
        let mut drive = [0.0; 2];
        for p in 0..2 {
            let cmd_t = finite_or_zero(cmd.ball_torque_n_m[p])
                .clamp(-d.ball_torque_limit_n_m, d.ball_torque_limit_n_m);
            diag.ball_torque_n_m[p] = cmd_t;
            drive[p] = cmd_t
                - d.ball_viscous_n_m_s_per_rad * enc_rate[p]
                - d.ball_coulomb_n_m * (enc_rate[p] / d.coulomb_smoothing_rad_s).tanh();
        }
        let t_ball = rb * Vector3::new(-drive[1], drive[0], 0.0);
        qf[ix.ball_x] += t_ball.y / r;
        qf[ix.ball_y] += -t_ball.x / r;
        // reaction on the body, and the yaw drive (reacting on the floor through the ball)
        let yaw_cmd = finite_or_zero(cmd.yaw_torque_n_m)
            .clamp(-d.yaw_torque_limit_n_m, d.yaw_torque_limit_n_m);
        diag.yaw_torque_n_m = yaw_cmd;
        let yaw_t = yaw_cmd
            - d.yaw_viscous_n_m_s_per_rad * w_body.z
            - d.yaw_coulomb_n_m * (w_body.z / d.coulomb_smoothing_rad_s).tanh();
        let t_body = -t_ball + Vector3::new(0.0, 0.0, yaw_t);
        // body force disturbance at a point on the body axis
        let p_force =
            body_pose.translation.vector + rb * Vector3::new(0.0, 0.0, loads.body_force_height_m);
        let lever = p_force - body_pose.translation.vector;
        for c in 0..NV {
            let w = Vector3::new(
                self.jac_body[(3, c)],
                self.jac_body[(4, c)],
                self.jac_body[(5, c)],
            );
            let v0 = Vector3::new(
                self.jac_body[(0, c)],
                self.jac_body[(1, c)],
                self.jac_body[(2, c)],
            );
            let vp = v0 + w.cross(&lever);
            qf[c] += w.dot(&t_body) + vp.dot(&loads.body_force_i_n);
        }

        // arm actuators and joint-limit stops
        for side in 0..2 {
            for j in 0..ARM_JOINTS {
                let i = ix.arm[side][j];
                let lim = self.effort_limit_n_m[side][j];
                let t = finite_or_zero(cmd.joint_torque_n_m[side][j]).clamp(-lim, lim);
                diag.joint_torque_n_m[side][j] = t;
                qf[i] += t;
            }
        }
        for i in 0..NV {
            let (lo, hi) = self.limits[i];
            let stop = if s.q[i] < lo {
                lo - s.q[i]
            } else if s.q[i] > hi {
                hi - s.q[i]
            } else {
                continue;
            };
            qf[i] += self.cfg.joint_limit_stiffness_n_m_per_rad * stop
                - self.cfg.joint_limit_damping_n_m_s_per_rad * s.v[i];
        }

        // grasps
        let mut ee_i = [Vector3::zeros(); 2];
        for side in 0..2 {
            ee_i[side] = self
                .model
                .frame_pose(&self.data, self.ee_frame[side])
                .translation
                .vector
                + Vector3::new(0.0, 0.0, r);
        }
        diag.ee_position_i_m = ee_i;
        // external forces on the hands (disturbances), through each end effector's Jacobian
        for side in 0..2 {
            let f = loads.hand_force_i_n[side];
            if f == Vector3::zeros() {
                continue;
            }
            self.model
                .frame_jacobian(&self.data, self.ee_frame[side], &mut self.jac);
            for c in 0..NV {
                qf[c] += self.jac[(0, c)] * f.x + self.jac[(1, c)] * f.y + self.jac[(2, c)] * f.z;
            }
        }
        let mut handle_wrench = HandleWrench::default();
        let mut chair_d = WheelchairDerivative::default();
        if let Some(chair) = self.chair.as_ref() {
            let g = &chair.config().geometry;
            let (sn, cs) = s.chair.heading_rad.sin_cos();
            let pts = [
                Vector2::new(-g.handle_offset_m, 0.5 * g.handle_spacing_m),
                Vector2::new(-g.handle_offset_m, -0.5 * g.handle_spacing_m),
            ];
            for (side, rh) in pts.iter().enumerate() {
                let hp = Vector3::new(
                    s.chair.x_i_m + cs * rh.x - sn * rh.y,
                    s.chair.y_i_m + sn * rh.x + cs * rh.y,
                    g.handle_height_m,
                );
                let spd = s.chair.speed;
                let vw = Vector2::new(
                    spd.forward_m_s - spd.yaw_rate_rad_s * rh.y,
                    spd.yaw_rate_rad_s * rh.x,
                );
                let hv = Vector3::new(cs * vw.x - sn * vw.y, sn * vw.x + cs * vw.y, 0.0);
                self.model
                    .frame_jacobian(&self.data, self.ee_frame[side], &mut self.jac);
                let mut ev = Vector3::zeros();
                for c in 0..NV {
                    for k in 0..3 {
                        ev[k] += self.jac[(k, c)] * s.v[c];
                    }
                }
                let ep = ee_i[side];
                diag.handle_position_i_m[side] = hp;
                if !self.grasped {
                    continue;
                }
                let f = self.cfg.grasp_stiffness_n_per_m * (hp - ep)
                    + self.cfg.grasp_damping_n_s_per_m * (hv - ev);
                diag.grasp_force_i_n[side] = f;
                for c in 0..NV {
                    qf[c] +=
                        self.jac[(0, c)] * f.x + self.jac[(1, c)] * f.y + self.jac[(2, c)] * f.z;
                }
                // the handle receives −f; its horizontal part, in {W}
                let fw = Vector2::new(cs * (-f.x) + sn * (-f.y), -sn * (-f.x) + cs * (-f.y));
                if side == 0 {
                    handle_wrench.left_force_w_n = fw;
                } else {
                    handle_wrench.right_force_w_n = fw;
                }
            }
            let mut wrench = chair.generalized_wrench(&handle_wrench);
            let mc = chair.config().mass;
            let fcm = loads.chair_force_w_n;
            wrench += Vector2::new(fcm.x, mc.com_x_m * fcm.y - mc.com_y_m * fcm.x);
            diag.chair_wrench = wrench;
            chair_d = chair.derivative(&s.chair, &wrench);
        }

        if self.cfg.lock_body {
            for b in [ix.ball_x, ix.ball_y, ix.yaw, ix.lean_x, ix.lean_y] {
                for j in 0..NV {
                    m[(b, j)] = 0.0;
                    m[(j, b)] = 0.0;
                }
                m[(b, b)] = 1.0;
                qf[b] = 0.0;
            }
        }
        // solve M v̇ = Q − h
        let vd = match m.cholesky() {
            Some(ch) => ch.solve(&qf),
            None => VecN::zeros(),
        };
        let vv = VecN::from_column_slice(&s.v);
        diag.robot_kinetic_energy_j = 0.5 * vv.dot(&(m * vv));
        self.last = diag;
        let mut out = Deriv {
            qd: s.v,
            vd: [0.0; NV],
            enc: enc_rate,
            chair: chair_d,
        };
        for i in 0..NV {
            out.vd[i] = if vd[i].is_finite() { vd[i] } else { 0.0 };
        }
        out
    }

    /// Advances the state by `dt_s` with the command and loads held over the step.
    pub fn step(
        &mut self,
        s: &mut PlantState,
        cmd: &ActuatorCommand,
        loads: &PlantLoads,
        dt_s: f64,
    ) {
        match self.cfg.integrator {
            Integrator::SemiImplicitEuler => {
                let k = self.eval(s, cmd, loads);
                for i in 0..NV {
                    s.v[i] += dt_s * k.vd[i];
                    s.q[i] += dt_s * s.v[i];
                }
                for p in 0..2 {
                    s.encoder_rad[p] += dt_s * k.enc[p];
                }
                let c = &mut s.chair;
                c.speed.forward_m_s += dt_s * k.chair.forward_accel_m_s2;
                c.speed.yaw_rate_rad_s += dt_s * k.chair.yaw_accel_rad_s2;
                let (sn, cs) = c.heading_rad.sin_cos();
                c.x_i_m += dt_s * c.speed.forward_m_s * cs;
                c.y_i_m += dt_s * c.speed.forward_m_s * sn;
                c.heading_rad += dt_s * c.speed.yaw_rate_rad_s;
            }
            Integrator::Rk4 => {
                let k1 = self.eval(s, cmd, loads);
                let diag_keep = self.last;
                let s2 = advance(s, &k1, 0.5 * dt_s);
                let k2 = self.eval(&s2, cmd, loads);
                let s3 = advance(s, &k2, 0.5 * dt_s);
                let k3 = self.eval(&s3, cmd, loads);
                let s4 = advance(s, &k3, dt_s);
                let k4 = self.eval(&s4, cmd, loads);
                let mut k = k1;
                for i in 0..NV {
                    k.qd[i] = (k1.qd[i] + 2.0 * k2.qd[i] + 2.0 * k3.qd[i] + k4.qd[i]) / 6.0;
                    k.vd[i] = (k1.vd[i] + 2.0 * k2.vd[i] + 2.0 * k3.vd[i] + k4.vd[i]) / 6.0;
                }
                for p in 0..2 {
                    k.enc[p] = (k1.enc[p] + 2.0 * k2.enc[p] + 2.0 * k3.enc[p] + k4.enc[p]) / 6.0;
                }
                let avg = |f: fn(&WheelchairDerivative) -> f64| {
                    (f(&k1.chair) + 2.0 * f(&k2.chair) + 2.0 * f(&k3.chair) + f(&k4.chair)) / 6.0
                };
                k.chair = WheelchairDerivative {
                    x_rate_m_s: avg(|d| d.x_rate_m_s),
                    y_rate_m_s: avg(|d| d.y_rate_m_s),
                    heading_rate_rad_s: avg(|d| d.heading_rate_rad_s),
                    forward_accel_m_s2: avg(|d| d.forward_accel_m_s2),
                    yaw_accel_rad_s2: avg(|d| d.yaw_accel_rad_s2),
                };
                *s = advance(s, &k, dt_s);
                self.last = diag_keep;
            }
        }
        s.time_s += dt_s;
    }

    /// Evaluates the dynamics at a state without advancing it (fills the diagnostics).
    pub fn evaluate(&mut self, s: &PlantState, cmd: &ActuatorCommand, loads: &PlantLoads) {
        let _ = self.eval(s, cmd, loads);
    }

    /// Total mechanical energy of robot and chair (kinetic, gravitational, grasp springs and
    /// joint-limit stops), J.
    /// Valid right after [`Plant::evaluate`] at the same state.
    pub fn energy_j(&self, s: &PlantState) -> f64 {
        let d = &self.last;
        let mut e = d.robot_kinetic_energy_j;
        // gravity: Σ m g z of the tree's bodies at this state
        let g = -self.model.gravity_m_s2().z;
        let mp = self.model.mass_properties(&self.data, |_| true);
        e += mp.mass_kg * g * mp.com_m.z;
        // joint-limit stops are springs too
        for i in 0..NV {
            let (lo, hi) = self.limits[i];
            let over = if s.q[i] < lo {
                lo - s.q[i]
            } else if s.q[i] > hi {
                s.q[i] - hi
            } else {
                0.0
            };
            e += 0.5 * self.cfg.joint_limit_stiffness_n_m_per_rad * over * over;
        }
        if let Some(c) = self.chair.as_ref() {
            e += c.kinetic_energy_j(s.chair.speed);
            if self.grasped {
                for side in 0..2 {
                    let dx = d.handle_position_i_m[side] - d.ee_position_i_m[side];
                    e += 0.5 * self.cfg.grasp_stiffness_n_per_m * dx.norm_squared();
                }
            }
        }
        e
    }
}

fn finite_or_zero(v: f64) -> f64 {
    if v.is_finite() { v } else { 0.0 }
}

fn advance(s: &PlantState, k: &Deriv, h: f64) -> PlantState {
    let mut o = *s;
    for i in 0..NV {
        o.q[i] += h * k.qd[i];
        o.v[i] += h * k.vd[i];
    }
    for p in 0..2 {
        o.encoder_rad[p] += h * k.enc[p];
    }
    o.chair.x_i_m += h * k.chair.x_rate_m_s;
    o.chair.y_i_m += h * k.chair.y_rate_m_s;
    o.chair.heading_rad += h * k.chair.heading_rate_rad_s;
    o.chair.speed = WheelchairSpeed {
        forward_m_s: s.chair.speed.forward_m_s + h * k.chair.forward_accel_m_s2,
        yaw_rate_rad_s: s.chair.speed.yaw_rate_rad_s + h * k.chair.yaw_accel_rad_s2,
    };
    o
}
