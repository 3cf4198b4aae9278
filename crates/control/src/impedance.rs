//! Task-space impedance controller of one arm (Sec. II-B, Eq. 3–4). Derivation and the
//! deviations from the paper's Eq. 4 are in `docs/impedance.md`.
//!
//! ```text
//!  F* = Λ (ẍ_d − M̄_d⁻¹ (B̄_d ė + K̄_d e) − J̇ q̇),   Λ = (J M⁻¹ Jᵀ)⁻¹         (Eq. 4)
//!  τ  = Jᵀ F* + h + Nᵀ (K_n (q_0 − q) − D_n q̇),    Nᵀ = 1 − Jᵀ J̄ᵀ, J̄ = M⁻¹ Jᵀ Λ
//! ```
//! With no external force the end effector then obeys `M̄_d ë + B̄_d ė + K̄_d e = 0` (Eq. 3).
//! The task is the end-effector position in the heading frame {H} (rotational stiffness is
//! zero, as in the paper, so orientation is not a task: the redundant DoF and the wrist are held
//! by the null-space posture term). `M`, `h` and `J` are the arm's 7-joint block of the
//! 10-DoF model `q = [q_b; q_a]` of Eq. 1–2: the body pose enters through the kinematics and the
//! velocity terms, but the arm does not actuate it.

use attendant_interface::ARM_JOINTS;
use attendant_model::FieldError;
use attendant_model::robot::{ArmChain, RobotDescription, Side};
use attendant_model::validate::{non_negative, positive};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::ControlError;

type Mat7 = SMatrix<f64, 7, 7>;
type Vec7 = SVector<f64, 7>;
type Mat3x7 = SMatrix<f64, 3, 7>;

/// How the impedance law models the body the arm is mounted on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BodyCoupling {
    /// The body is held still by the balancer: `M`, `J` are the arm's own 7-joint block.
    Held,
    /// The body's lean and yaw are free (unactuated by the arm) over the impedance loop's time
    /// scale: the arm-space inertia and Jacobian are the generalized (Schur-complement) ones,
    /// `M* = M_aa − M_ab M_bb⁻¹ M_ba`, `J* = J_a − J_b M_bb⁻¹ M_ba` — which is what the paper's
    /// 10×10 `M` in Eq. 4 amounts to (`J* M*⁻¹ J*ᵀ = J M⁻¹ Jᵀ`).
    Free,
}

/// Impedance parameters (diagonal in {H}).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImpedanceConfig {
    /// K̄_d, N/m per axis [x, y, z] of {H}. Typical 200–1500.
    pub stiffness_n_per_m: [f64; 3],
    /// B̄_d, N·s/m per axis. Typical 2ζ√(K̄ M̄).
    pub damping_n_s_per_m: [f64; 3],
    /// M̄_d, kg per axis. Typical 2–10.
    pub inertia_kg: [f64; 3],
    /// Null-space posture stiffness, N·m/rad. Typical 5–30.
    pub nullspace_stiffness_n_m_per_rad: f64,
    /// Null-space posture damping, N·m·s/rad. Typical 0.5–5.
    pub nullspace_damping_n_m_s_per_rad: f64,
    /// Regularisation added to J M⁻¹ Jᵀ before inverting it (near-singular arms), 1/kg; e.g. 1e-6.
    pub singularity_damping: f64,
    /// Largest task-space inertia the law renders, kg (singularity-robust Λ: the eigenvalues of
    /// `Λ = (J M⁻¹ Jᵀ)⁻¹` above it are clamped to it before `F* = Λ (…)`, so near a kinematic
    /// singularity — the arm stretched out, or a shoulder with two axes aligned — the task force
    /// stays bounded instead of growing with `1/σ_min(J)²`). Typical 1.5–3× the arm's largest
    /// eigenvalue in its working posture (this arm: 7.5 kg at the grasp; shipped 12).
    pub max_task_inertia_kg: f64,
    /// Largest horizontal task force per axis of {T}, N: F*'s x and y components in {T} are
    /// clamped to ±this before `τ = Jᵀ F*`, so whatever the tracking error the commanded task
    /// force stays bounded — the arm yields and its displacement grows. (What the handle feels
    /// also has the arm's inertia and, at a joint stop, the stop's force in it; neither is
    /// bounded by this.) Typical: the pushing formulation's `arm_force_limit_n` (80 N).
    pub horizontal_force_limit_n: f64,
    /// Body model used for the task-space inertia.
    pub body_coupling: BodyCoupling,
    /// Compensate the body's (balancer-driven) angular acceleration: `F* −= Λ J_b q̈_b`,
    /// `τ += M_ab q̈_b` (exact for [`BodyCoupling::Held`]). See `docs/impedance.md`.
    pub body_acceleration_feedforward: bool,
    /// K̄_r: a horizontal spring between the two hands' tracking errors, N/m (isotropic in the
    /// horizontal plane, so independent of the frame): each arm adds `K̄_r (e − e_partner)` to
    /// its `K̄_d e`. Both hands displaced alike (the push) feel K̄_d; displaced against each
    /// other (a couple on a rigidly held object — the chair's yaw) they feel K̄_d + 2 K̄_r. The
    /// relative (object-level) impedance of cooperative dual-arm control. Typical 0–1000;
    /// default 0 (the arms independent, as in the paper).
    #[serde(default)]
    pub relative_stiffness_n_per_m: f64,
    /// B̄_r: the matching damper on the hands' relative error rate, N·s/m. Default 0.
    #[serde(default)]
    pub relative_damping_n_s_per_m: f64,
    /// Whether the law shapes the hand's apparent inertia to M̄_d (Eq. 4 as the paper writes
    /// it, `F* = Λ(ẍ_d − M̄_d⁻¹(B̄_d ė + K̄_d e) − …)`). Without force feedback that also scales
    /// the static stiffness against an external force to `Λ M̄_d⁻¹ K̄_d`
    /// (`M̄_d ë + B̄_d ė + K̄_d e = M̄_d Λ⁻¹ F_ext`): with Λ's eigenvalues 7.66, 0.94 and 0.62 kg
    /// at the grasp posture and M̄_d = 4 kg, ≈ 1150, 140 and 93 N/m instead of 600. `false`: no
    /// inertia shaping, `F* = Λ(ẍ_d − J̇q̇ − J_b q̈_b) − (B̄_d ė + K̄_d e)`, so the hand holds
    /// `Λ ë + B̄_d ė + K̄_d e = F_ext` — the configured stiffness and damping whatever the
    /// posture, the arm's own inertia Λ (M̄_d is then unused). See `docs/impedance.md`.
    /// Default true.
    #[serde(default = "default_inertia_shaping")]
    pub inertia_shaping: bool,
}

fn default_inertia_shaping() -> bool {
    true
}

impl ImpedanceConfig {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), FieldError> {
        for k in 0..3 {
            positive(
                &format!("stiffness_n_per_m[{k}]"),
                self.stiffness_n_per_m[k],
            )?;
            non_negative(
                &format!("damping_n_s_per_m[{k}]"),
                self.damping_n_s_per_m[k],
            )?;
            positive(&format!("inertia_kg[{k}]"), self.inertia_kg[k])?;
        }
        non_negative(
            "nullspace_stiffness_n_m_per_rad",
            self.nullspace_stiffness_n_m_per_rad,
        )?;
        non_negative(
            "nullspace_damping_n_m_s_per_rad",
            self.nullspace_damping_n_m_s_per_rad,
        )?;
        non_negative("singularity_damping", self.singularity_damping)?;
        non_negative(
            "relative_stiffness_n_per_m",
            self.relative_stiffness_n_per_m,
        )?;
        non_negative(
            "relative_damping_n_s_per_m",
            self.relative_damping_n_s_per_m,
        )?;
        positive("max_task_inertia_kg", self.max_task_inertia_kg)?;
        positive("horizontal_force_limit_n", self.horizontal_force_limit_n)
    }

    /// Natural frequency ω_n = √(K/M) per axis, rad/s.
    pub fn natural_frequency_rad_s(&self) -> [f64; 3] {
        std::array::from_fn(|k| (self.stiffness_n_per_m[k] / self.inertia_kg[k]).sqrt())
    }

    /// Damping ratio ζ = B / (2√(K M)) per axis.
    pub fn damping_ratio(&self) -> [f64; 3] {
        std::array::from_fn(|k| {
            self.damping_n_s_per_m[k]
                / (2.0 * (self.stiffness_n_per_m[k] * self.inertia_kg[k]).sqrt())
        })
    }
}

/// Body pose and rates as the impedance loop needs them (from the IMU).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BodyState {
    /// Yaw, rad.
    pub yaw_rad: f64,
    /// Lean toward +x_H, rad.
    pub lean_x_rad: f64,
    /// Lean toward +y_H, rad.
    pub lean_y_rad: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate_rad_s: f64,
    /// Lean rates, rad/s.
    pub lean_x_rate_rad_s: f64,
    /// Lean rates, rad/s.
    pub lean_y_rate_rad_s: f64,
    /// Estimated accelerations [yaw, lean x, lean y], rad/s² (0 if unknown).
    pub accel_rad_s2: [f64; 3],
}

/// Desired end-effector motion in the target frame {T}: origin at the ball centre, rotated
/// about z by the *commanded* heading (so that a body yaw error is rejected by the arms instead
/// of carrying the targets along with it).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct EeTarget {
    /// Heading of {T} in {I} (the commanded body yaw), rad.
    pub frame_yaw_rad: f64,
    /// Its rate, rad/s.
    pub frame_yaw_rate_rad_s: f64,
    /// Position x_d, m.
    pub position_h_m: [f64; 3],
    /// Velocity ẋ_d, m/s.
    pub velocity_h_m_s: [f64; 3],
    /// Acceleration ẍ_d, m/s².
    pub acceleration_h_m_s2: [f64; 3],
    /// Feed-forward force the hand applies to what it holds, axes of {T}, N (typically
    /// 0–80 N horizontally; zero: none). Added to the impedance law's task force, so that the
    /// hand stands at its target when the held object answers with exactly this force instead of
    /// being displaced by `force / stiffness` (docs/impedance.md "Force feed-forward"). A
    /// non-finite entry counts as zero.
    #[serde(default)]
    pub force_h_n: [f64; 3],
}

/// One tick's input.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImpedanceInput {
    /// Joint angles of this arm, rad.
    pub q_rad: [f64; ARM_JOINTS],
    /// Joint rates, rad/s.
    pub qd_rad_s: [f64; ARM_JOINTS],
    /// False if the joint sample was dropped or is stale.
    pub joints_valid: bool,
    /// Body pose.
    pub body: BodyState,
    /// The target.
    pub target: EeTarget,
    /// Null-space posture q_0, rad.
    pub posture_rad: [f64; ARM_JOINTS],
    /// The other arm's tracking error this tick, for the relative impedance
    /// ([`ImpedanceConfig::relative_stiffness_n_per_m`]); `None`: no coupling.
    pub partner: Option<TrackingError>,
}

/// One arm's tracking error in {O} (world-aligned axes at the ball centre), from
/// [`ImpedanceController::tracking_error`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TrackingError {
    /// e = x − x_d, m.
    pub error_o_m: [f64; 3],
    /// ė, m/s.
    pub error_rate_o_m_s: [f64; 3],
}

/// Why the output is not a plain tracking output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ImpedanceStatus {
    /// Normal.
    #[default]
    Ok,
    /// Input not finite or stale: the last good input was used.
    HeldLastGoodInput,
    /// At least one joint torque hit its limit.
    TorqueSaturated,
    /// J M⁻¹ Jᵀ was not invertible: gravity compensation only.
    Singular,
    /// The horizontal task force was clamped to `horizontal_force_limit_n` (a torque
    /// saturation on the same tick reports `TorqueSaturated`; `force_limited` says both).
    ForceLimited,
}

/// One tick's output, with internals for logging.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ImpedanceOutput {
    /// Joint torques, N·m.
    pub tau_n_m: [f64; ARM_JOINTS],
    /// End-effector position in the target frame {T}, m.
    pub ee_position_h_m: [f64; 3],
    /// End-effector velocity in {T}, m/s.
    pub ee_velocity_h_m_s: [f64; 3],
    /// Tracking error e = x − x_d in {T}, m.
    pub error_h_m: [f64; 3],
    /// Commanded task force F* in {T}, N (without the gravity/bias share), after the grasp
    /// force limit.
    pub task_force_h_n: [f64; 3],
    /// Whether the grasp force limit clamped F* this tick (also when the status reports the
    /// more severe `TorqueSaturated`).
    pub force_limited: bool,
    /// Status.
    pub status: ImpedanceStatus,
}

/// The controller of one arm.
#[derive(Debug, Clone)]
pub struct ImpedanceController {
    cfg: ImpedanceConfig,
    chain: ArmChain,
    effort_limit_n_m: [f64; ARM_JOINTS],
    last_input: ImpedanceInput,
    have_input: bool,
}

impl ImpedanceController {
    /// Builds the controller of `side`, its model with the other arm locked at `other_arm_q_rad`.
    pub fn new(
        cfg: ImpedanceConfig,
        robot: &RobotDescription,
        side: Side,
        other_arm_q_rad: &[f64; ARM_JOINTS],
    ) -> Result<Self, ControlError> {
        cfg.validate()?;
        let chain = ArmChain::new(robot, side, other_arm_q_rad)?;
        let mut effort_limit_n_m = [0.0; ARM_JOINTS];
        for k in 0..ARM_JOINTS {
            effort_limit_n_m[k] = chain.model.bodies()[chain.arm_index[k]].effort_limit_n_m;
        }
        Ok(Self {
            cfg,
            chain,
            effort_limit_n_m,
            last_input: ImpedanceInput::default(),
            have_input: false,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ImpedanceConfig {
        &self.cfg
    }

    /// The joint effort limits, N·m.
    pub fn effort_limits_n_m(&self) -> [f64; ARM_JOINTS] {
        self.effort_limit_n_m
    }

    /// End-effector position in {H} for a body pose and joint angles (forward kinematics only).
    pub fn ee_position_h_m(&mut self, body: &BodyState, q_rad: &[f64; ARM_JOINTS]) -> [f64; 3] {
        self.load(body, q_rad, &[0.0; ARM_JOINTS]);
        if self
            .chain
            .model
            .forward_kinematics(&mut self.chain.data, &self.chain.q)
            .is_err()
        {
            return [f64::NAN; 3];
        }
        let p = self
            .chain
            .model
            .frame_pose(&self.chain.data, self.chain.ee_frame)
            .translation
            .vector;
        let rz = yaw_rotation(body.yaw_rad);
        let ph = rz.transpose() * p;
        [ph.x, ph.y, ph.z]
    }

    /// Task-space (end-effector) inertia Λ = (J_a M_aa⁻¹ J_aᵀ)⁻¹ of the arm at a posture, in
    /// {H} axes, kg: how heavy the hand feels to whatever it holds (the arm alone, body held).
    pub fn task_inertia_h_kg(
        &mut self,
        body: &BodyState,
        q_rad: &[f64; ARM_JOINTS],
    ) -> Option<Matrix3<f64>> {
        self.load(body, q_rad, &[0.0; ARM_JOINTS]);
        self.chain
            .model
            .forward_kinematics(&mut self.chain.data, &self.chain.q)
            .ok()?;
        self.chain.model.crba(&mut self.chain.data);
        self.chain
            .model
            .frame_jacobian(&self.chain.data, self.chain.ee_frame, &mut self.chain.jac);
        let mut m = Mat7::zeros();
        let mut ja = Mat3x7::zeros();
        for r in 0..ARM_JOINTS {
            for c in 0..ARM_JOINTS {
                m[(r, c)] =
                    self.chain.data.mass_matrix[(self.chain.arm_index[r], self.chain.arm_index[c])];
            }
        }
        for r in 0..3 {
            for c in 0..ARM_JOINTS {
                ja[(r, c)] = self.chain.jac[(r, self.chain.arm_index[c])];
            }
        }
        let lambda = (ja * m.cholesky()?.solve(&ja.transpose())).try_inverse()?;
        let rz = yaw_rotation(body.yaw_rad);
        Some(rz.transpose() * lambda * rz)
    }

    /// This tick's tracking error of `input` (forward kinematics and the Jacobian only), for
    /// the partner arm's relative impedance; `None` if the input is invalid or not finite (the
    /// partner then runs uncoupled).
    pub fn tracking_error(&mut self, input: &ImpedanceInput) -> Option<TrackingError> {
        if !(input.joints_valid && input_is_finite(input)) {
            return None;
        }
        self.load(&input.body, &input.q_rad, &input.qd_rad_s);
        self.chain
            .model
            .forward_kinematics(&mut self.chain.data, &self.chain.q)
            .ok()?;
        let (x, x_dot) = self.ee_position_velocity_o();
        let (xd, xd_dot, _) = target_in_o(&input.target);
        let (e, e_dot) = (x - xd, x_dot - xd_dot);
        if !(e.iter().chain(e_dot.iter()).all(|v| v.is_finite())) {
            return None;
        }
        Some(TrackingError {
            error_o_m: [e.x, e.y, e.z],
            error_rate_o_m_s: [e_dot.x, e_dot.y, e_dot.z],
        })
    }

    /// The end effector's position and velocity in {O} after forward kinematics of the loaded
    /// state; leaves the frame Jacobian in `chain.jac`.
    fn ee_position_velocity_o(&mut self) -> (Vector3<f64>, Vector3<f64>) {
        self.chain
            .model
            .frame_jacobian(&self.chain.data, self.chain.ee_frame, &mut self.chain.jac);
        let mut x_dot = Vector3::zeros();
        for r in 0..3 {
            for c in 0..self.chain.model.nv() {
                x_dot[r] += self.chain.jac[(r, c)] * self.chain.v[c];
            }
        }
        let x = self
            .chain
            .model
            .frame_pose(&self.chain.data, self.chain.ee_frame)
            .translation
            .vector;
        (x, x_dot)
    }

    fn load(&mut self, body: &BodyState, q: &[f64; ARM_JOINTS], qd: &[f64; ARM_JOINTS]) {
        self.chain.load(
            [body.yaw_rad, body.lean_x_rad, body.lean_y_rad],
            [
                body.yaw_rate_rad_s,
                body.lean_x_rate_rad_s,
                body.lean_y_rate_rad_s,
            ],
            q,
            qd,
        );
    }

    /// One tick (`dt_s` is not needed by the law itself; kept for the common controller shape).
    pub fn step(&mut self, input: &ImpedanceInput, _dt_s: f64) -> ImpedanceOutput {
        let mut status = ImpedanceStatus::Ok;
        let finite = input_is_finite(input);
        let inp = if input.joints_valid && finite {
            self.last_input = *input;
            self.have_input = true;
            *input
        } else {
            status = ImpedanceStatus::HeldLastGoodInput;
            if !self.have_input {
                return ImpedanceOutput {
                    status,
                    ..Default::default()
                };
            }
            // a held input couples to nothing: the partner's error was of another tick
            ImpedanceInput {
                partner: None,
                ..self.last_input
            }
        };
        self.load(&inp.body, &inp.q_rad, &inp.qd_rad_s);
        if self
            .chain
            .model
            .bias_forces(&mut self.chain.data, &self.chain.q, &self.chain.v)
            .is_err()
        {
            return ImpedanceOutput {
                status: ImpedanceStatus::Singular,
                ..Default::default()
            };
        }
        let mut h = Vec7::zeros();
        for k in 0..ARM_JOINTS {
            h[k] = self.chain.data.tau[self.chain.arm_index[k]];
        }
        self.chain.model.crba(&mut self.chain.data);
        let mut m = Mat7::zeros();
        for r in 0..ARM_JOINTS {
            for c in 0..ARM_JOINTS {
                m[(r, c)] =
                    self.chain.data.mass_matrix[(self.chain.arm_index[r], self.chain.arm_index[c])];
            }
        }
        let (x, x_dot) = self.ee_position_velocity_o();
        let mut ja = Mat3x7::zeros();
        for r in 0..3 {
            for c in 0..ARM_JOINTS {
                ja[(r, c)] = self.chain.jac[(r, self.chain.arm_index[c])];
            }
        }
        let jdot_qdot = match self.chain.model.frame_bias_acceleration(
            &mut self.chain.data,
            &self.chain.v,
            self.chain.ee_frame,
        ) {
            Ok(b) => Vector3::new(b[0], b[1], b[2]),
            Err(_) => Vector3::zeros(),
        };

        let rz = yaw_rotation(inp.target.frame_yaw_rad);
        let (xd, xd_dot, xd_ddot) = target_in_o(&inp.target);
        let e = x - xd;
        let e_dot = x_dot - xd_dot;
        // relative impedance: the horizontal spring-damper between the hands' errors
        let mut coupling = Vector3::zeros();
        // a partner error that is not finite is ignored (the arm runs uncoupled)
        if let Some(p) = inp.partner.filter(|p| {
            p.error_o_m
                .iter()
                .chain(&p.error_rate_o_m_s)
                .all(|v| v.is_finite())
        }) {
            let (kr, br) = (
                self.cfg.relative_stiffness_n_per_m,
                self.cfg.relative_damping_n_s_per_m,
            );
            for k in 0..2 {
                coupling[k] =
                    kr * (e[k] - p.error_o_m[k]) + br * (e_dot[k] - p.error_rate_o_m_s[k]);
            }
        }
        let kd = rz
            * Matrix3::from_diagonal(&Vector3::from(self.cfg.stiffness_n_per_m))
            * rz.transpose();
        let bd = rz
            * Matrix3::from_diagonal(&Vector3::from(self.cfg.damping_n_s_per_m))
            * rz.transpose();
        let md_inv = rz
            * Matrix3::from_diagonal(&Vector3::from(self.cfg.inertia_kg).map(|v| 1.0 / v))
            * rz.transpose();
        // J M⁻¹ Jᵀ not invertible (or a non-finite task force): gravity compensation only
        let singular = || {
            self.finish(
                h,
                status_or(status, ImpedanceStatus::Singular),
                &x,
                &x_dot,
                &e,
                &rz,
            )
        };

        if self.cfg.body_coupling == BodyCoupling::Free {
            let mut mbb = Matrix3::zeros();
            let mut mba = SMatrix::<f64, 3, 7>::zeros();
            let mut jb = Matrix3::zeros();
            for r in 0..3 {
                for c in 0..3 {
                    mbb[(r, c)] = self.chain.data.mass_matrix
                        [(self.chain.body_index[r], self.chain.body_index[c])];
                    jb[(r, c)] = self.chain.jac[(r, self.chain.body_index[c])];
                }
                for c in 0..ARM_JOINTS {
                    mba[(r, c)] = self.chain.data.mass_matrix
                        [(self.chain.body_index[r], self.chain.arm_index[c])];
                }
            }
            // the body's own inertia is part of the 10-DoF model (its link mass is in the tree)
            if let Some(mbb_inv) = mbb.try_inverse() {
                let k = mbb_inv * mba; // 3×7
                m -= mba.transpose() * k;
                ja -= jb * k;
            }
        }
        let Some(chol) = m.cholesky() else {
            return singular();
        };
        let m_inv_jt = chol.solve(&ja.transpose()); // 7×3
        let lambda_inv = ja * m_inv_jt + Matrix3::identity() * self.cfg.singularity_damping;
        let Some(lambda) = lambda_inv.try_inverse() else {
            return singular();
        };
        // body acceleration feed-forward (q̈_b from the IMU): J_b q̈_b and M_ab q̈_b
        let mut jb_qdd_b = Vector3::zeros();
        let mut mab_qdd_b = Vec7::zeros();
        if self.cfg.body_acceleration_feedforward {
            for k in 0..3 {
                let a = inp.body.accel_rad_s2[k];
                let bi = self.chain.body_index[k];
                for r in 0..3 {
                    jb_qdd_b[r] += self.chain.jac[(r, bi)] * a;
                }
                for c in 0..ARM_JOINTS {
                    mab_qdd_b[c] += self.chain.data.mass_matrix[(self.chain.arm_index[c], bi)] * a;
                }
            }
        }
        // singularity-robust Λ for the task force (the projector below keeps the exact one)
        let lambda_task = clamp_inertia(&lambda_inv, self.cfg.max_task_inertia_kg);
        let f_raw = if self.cfg.inertia_shaping {
            lambda_task
                * (xd_ddot - md_inv * (bd * e_dot + kd * e + coupling) - jdot_qdot - jb_qdd_b)
        } else {
            lambda_task * (xd_ddot - jdot_qdot - jb_qdd_b) - (bd * e_dot + kd * e + coupling)
        };
        if !f_raw.iter().all(|v| v.is_finite()) {
            return singular();
        }
        // the grasp force limit, per horizontal axis of {T}, on the feed-forward force and the
        // impedance terms together
        let mut fh = rz.transpose() * f_raw;
        for k in 0..3 {
            let f = inp.target.force_h_n[k];
            if f.is_finite() {
                fh[k] += f;
            }
        }
        let lim = self.cfg.horizontal_force_limit_n;
        let force_limited = fh.x.abs() > lim || fh.y.abs() > lim;
        if force_limited {
            fh.x = fh.x.clamp(-lim, lim);
            fh.y = fh.y.clamp(-lim, lim);
            if status == ImpedanceStatus::Ok {
                status = ImpedanceStatus::ForceLimited;
            }
        }
        let f_star = rz * fh;
        // null-space posture torque, projected with the dynamically consistent null space
        let mut posture = Vec7::zeros();
        for k in 0..ARM_JOINTS {
            posture[k] = self.cfg.nullspace_stiffness_n_m_per_rad
                * (inp.posture_rad[k] - inp.q_rad[k])
                - self.cfg.nullspace_damping_n_m_s_per_rad * inp.qd_rad_s[k];
        }
        let jbar = m_inv_jt * lambda; // 7×3
        let null_t = Mat7::identity() - ja.transpose() * jbar.transpose();
        let tau = ja.transpose() * f_star + h + mab_qdd_b + null_t * posture;
        let mut out = self.finish(tau, status, &x, &x_dot, &e, &rz);
        out.task_force_h_n = [fh.x, fh.y, fh.z];
        out.force_limited = force_limited;
        out
    }

    fn finish(
        &self,
        tau: Vec7,
        mut status: ImpedanceStatus,
        x: &Vector3<f64>,
        x_dot: &Vector3<f64>,
        e: &Vector3<f64>,
        rz: &Matrix3<f64>,
    ) -> ImpedanceOutput {
        let mut out = ImpedanceOutput::default();
        for k in 0..ARM_JOINTS {
            let lim = self.effort_limit_n_m[k];
            let t = if tau[k].is_finite() { tau[k] } else { 0.0 };
            out.tau_n_m[k] = t.clamp(-lim, lim);
            if out.tau_n_m[k] != t
                && matches!(status, ImpedanceStatus::Ok | ImpedanceStatus::ForceLimited)
            {
                status = ImpedanceStatus::TorqueSaturated;
            }
        }
        let (xh, vh, eh) = (
            rz.transpose() * x,
            rz.transpose() * x_dot,
            rz.transpose() * e,
        );
        out.ee_position_h_m = [xh.x, xh.y, xh.z];
        out.ee_velocity_h_m_s = [vh.x, vh.y, vh.z];
        out.error_h_m = [eh.x, eh.y, eh.z];
        out.status = status;
        out
    }
}

/// `(Λ⁻¹)⁻¹` with its eigenvalues clamped to at most `max_kg`: eigen-decomposition of the 3×3
/// symmetric `Λ⁻¹` (on the stack), each eigenvalue σ replaced by `max(σ, 1/max_kg)`.
fn clamp_inertia(lambda_inv: &Matrix3<f64>, max_kg: f64) -> Matrix3<f64> {
    let eig = lambda_inv.symmetric_eigen();
    let floor = 1.0 / max_kg;
    let mut out = Matrix3::zeros();
    for k in 0..3 {
        let v = eig.eigenvectors.column(k);
        out += v * v.transpose() / eig.eigenvalues[k].max(floor);
    }
    out
}

/// The target in {O}: `x_d^O = R_z x_d^H` and its rates, which include the yaw motion of {H}.
fn target_in_o(t: &EeTarget) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let rz = yaw_rotation(t.frame_yaw_rad);
    let wz = Vector3::new(0.0, 0.0, t.frame_yaw_rate_rad_s);
    let xd = rz * Vector3::from(t.position_h_m);
    let v = rz * Vector3::from(t.velocity_h_m_s);
    let xd_dot = v + wz.cross(&xd);
    let xd_ddot =
        rz * Vector3::from(t.acceleration_h_m_s2) + 2.0 * wz.cross(&v) + wz.cross(&wz.cross(&xd));
    (xd, xd_dot, xd_ddot)
}

fn status_or(current: ImpedanceStatus, new: ImpedanceStatus) -> ImpedanceStatus {
    if current == ImpedanceStatus::Ok {
        new
    } else {
        current
    }
}

fn yaw_rotation(yaw: f64) -> Matrix3<f64> {
    let (s, c) = yaw.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

fn input_is_finite(i: &ImpedanceInput) -> bool {
    let b = &i.body;
    let t = &i.target;
    i.q_rad
        .iter()
        .chain(&i.qd_rad_s)
        .chain(&i.posture_rad)
        .all(|v| v.is_finite())
        && [
            b.yaw_rad,
            b.lean_x_rad,
            b.lean_y_rad,
            b.yaw_rate_rad_s,
            b.lean_x_rate_rad_s,
            b.lean_y_rate_rad_s,
            b.accel_rad_s2[0],
            b.accel_rad_s2[1],
            b.accel_rad_s2[2],
        ]
        .iter()
        .chain(&[t.frame_yaw_rad, t.frame_yaw_rate_rad_s])
        .chain(&t.position_h_m)
        .chain(&t.velocity_h_m_s)
        .chain(&t.acceleration_h_m_s2)
        .all(|v| v.is_finite())
}
