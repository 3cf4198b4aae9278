//! End-effector force estimator from the joint torque sensors (Sec. III-B: "estimate the
//! end-effector wrench Γ based on joint torque sensor readings", then "a simple moving
//! average filter"). Derivation in `docs/estimation.md` §1.
//!
//! The arm rows of the 10-DoF model `q = [q_b; q_a]` of Eq. 1–4, with an external force `F`
//! (frame {O}: world-aligned axes at the ball centre) acting on the end-effector frame origin:
//! ```text
//!  [M q̈ + h(q, q̇)]_a = τ_m + J_aᵀ F        J_a: linear rows, arm columns of the
//!                                            LOCAL_WORLD_ALIGNED Jacobian of {side}_ee_link
//!  F = (J_a J_aᵀ + λ I)⁻¹ J_a ([M q̈]_a + h_a − τ_m)        (damped least squares)
//! ```
//! `λ = 0` away from singularities (so the estimate is exact for an exact model), rising to
//! `λ_max (1 − (s_min/ε)²)` when the smallest singular value `s_min` of `J_a` falls below `ε`.
//! `[M q̈]_a` is optional (default off: quasi-static, `q̈ = 0`); when on, q̈ of all ten joints
//! (body and arm) comes from differentiating q̇ through a first-order low-pass.
//! The model is rooted at the ball centre, which accelerates with the robot: with
//! `base_acceleration_compensation` the ball-centre acceleration `a_O` (differentiated from the
//! ball odometry through the same kind of low-pass) enters the bias forces as a base
//! acceleration, `h(q, q̇; a_O − g)`. Without it the arms' own inertia (≈ 9 kg at the hands in
//! the pushing posture) is read as a handle force `−m_arm a_O`, and an identified wheelchair
//! mass is biased by that much (`docs/estimation.md` §1).
//! `F` is the force exerted ON the end effector by the environment (the handle); the force the
//! robot applies to the wheelchair is `−F`.

use attendant_interface::{ARM_JOINTS, ImuReading, Sample, SensorFrame};
use attendant_model::FieldError;
use attendant_model::multibody::MultibodyModel;
use attendant_model::robot::{ArmChain, RobotDescription, Side};
use attendant_model::validate::{non_negative, positive};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::EstimationError;
use crate::moving_average::{MAX_WINDOW_SAMPLES, MovingAverage3};

/// Degrees of freedom of the arm model (body 3 + arm 7).
pub const ARM_MODEL_DOF: usize = 3 + ARM_JOINTS;

type Vec7 = SVector<f64, ARM_JOINTS>;
type Mat3x7 = SMatrix<f64, 3, ARM_JOINTS>;

/// Configuration of the [`WrenchEstimator`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WrenchEstimatorConfig {
    /// Moving-average window, samples (1…1000). Default 20 (20 ms at 1 kHz, 0.2 s at 100 Hz).
    pub window_samples: usize,
    /// Include `[M q̈]_a` with q̈ from filtered differentiation of q̇. Default false (quasi-static,
    /// as the paper; the arms move slowly while pushing).
    pub acceleration_compensation: bool,
    /// Cut-off of the first-order low-pass on the differentiated q̇, Hz. Default 10.
    pub acceleration_cutoff_hz: f64,
    /// Include the ball centre's acceleration (differentiated from
    /// [`WrenchInput::ball_velocity_o_m_s`]) as a base acceleration of the arm model. Default
    /// false (the paper's quasi-static estimator).
    pub base_acceleration_compensation: bool,
    /// Cut-off of the first-order low-pass on the differentiated ball velocity, Hz (typically
    /// 2–10: the chair's accelerations are below 2 Hz, odometry noise is amplified by 2π f_c / h).
    /// Default 5.
    pub base_acceleration_cutoff_hz: f64,
    /// ε: below this smallest singular value of J_a the damping turns on, m. Default 0.05.
    pub singular_value_threshold_m: f64,
    /// λ_max: damping at an exact singularity, m². Default 0.0025 (= ε²).
    pub max_damping_m2: f64,
    /// Estimates with |F| above this are rejected as implausible (the last good one is kept), N.
    /// Default 500.
    pub max_force_n: f64,
}

impl Default for WrenchEstimatorConfig {
    fn default() -> Self {
        Self {
            window_samples: 20,
            acceleration_compensation: false,
            acceleration_cutoff_hz: 10.0,
            base_acceleration_compensation: false,
            base_acceleration_cutoff_hz: 5.0,
            singular_value_threshold_m: 0.05,
            max_damping_m2: 0.0025,
            max_force_n: 500.0,
        }
    }
}

impl WrenchEstimatorConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), FieldError> {
        if !(1..=MAX_WINDOW_SAMPLES).contains(&self.window_samples) {
            return Err(FieldError::new(
                "window_samples",
                format!(
                    "must be in 1..={MAX_WINDOW_SAMPLES}, got {}",
                    self.window_samples
                ),
            ));
        }
        positive("acceleration_cutoff_hz", self.acceleration_cutoff_hz)?;
        positive(
            "base_acceleration_cutoff_hz",
            self.base_acceleration_cutoff_hz,
        )?;
        non_negative(
            "singular_value_threshold_m",
            self.singular_value_threshold_m,
        )?;
        non_negative("max_damping_m2", self.max_damping_m2)?;
        positive("max_force_n", self.max_force_n)
    }
}

/// Body pose and rates (the body joints of the arm model), e.g. from the IMU.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BodyMotion {
    /// Yaw in {I}, rad.
    pub yaw_rad: f64,
    /// Lean toward +x_H, rad.
    pub lean_x_rad: f64,
    /// Lean toward +y_H, rad.
    pub lean_y_rad: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate_rad_s: f64,
    /// d/dt lean_x, rad/s.
    pub lean_x_rate_rad_s: f64,
    /// d/dt lean_y, rad/s.
    pub lean_y_rate_rad_s: f64,
}

impl From<&ImuReading> for BodyMotion {
    fn from(i: &ImuReading) -> Self {
        Self {
            yaw_rad: i.yaw_rad,
            lean_x_rad: i.lean_x_rad,
            lean_y_rad: i.lean_y_rad,
            yaw_rate_rad_s: i.yaw_rate_rad_s,
            lean_x_rate_rad_s: i.lean_x_rate_rad_s,
            lean_y_rate_rad_s: i.lean_y_rate_rad_s,
        }
    }
}

/// One tick's input of the [`WrenchEstimator`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct WrenchInput {
    /// Body pose and rates.
    pub body: BodyMotion,
    /// Joint angles j1…j7 of this arm, rad.
    pub q_rad: [f64; ARM_JOINTS],
    /// Joint rates, rad/s.
    pub qd_rad_s: [f64; ARM_JOINTS],
    /// Measured joint torques τ_m (torque sensors), N·m.
    pub tau_measured_n_m: [f64; ARM_JOINTS],
    /// False if the sample was dropped or is stale.
    pub valid: bool,
    /// Ball-centre velocity in {I} axes (= the axes of {O}), m/s; used only with
    /// `base_acceleration_compensation`.
    pub ball_velocity_o_m_s: [f64; 2],
    /// False if the ball velocity is stale (a dropped encoder or IMU sample): the last base
    /// acceleration is held and the differentiator restarts.
    pub ball_velocity_valid: bool,
}

impl WrenchInput {
    /// The input of arm `side` from a sensor frame (valid iff both the IMU and the arm samples
    /// are); the ball velocity from the encoders and the IMU for a ball of radius
    /// `ball_radius_m` ([`attendant_interface::BallEncoders::ball_velocity_i_m_s`]).
    pub fn from_sensor_frame(frame: &SensorFrame, side: Side, ball_radius_m: f64) -> Self {
        let k = match side {
            Side::Left => 0,
            Side::Right => 1,
        };
        let imu: &Sample<ImuReading> = &frame.imu;
        Self {
            body: BodyMotion::from(&imu.value),
            q_rad: frame.arms.value.q_rad[k],
            qd_rad_s: frame.arms.value.qd_rad_s[k],
            tau_measured_n_m: frame.arms.value.tau_n_m[k],
            valid: imu.valid && frame.arms.valid,
            ball_velocity_o_m_s: frame
                .ball
                .value
                .ball_velocity_i_m_s(&imu.value, ball_radius_m),
            ball_velocity_valid: imu.valid && frame.ball.valid,
        }
    }

    fn is_finite(&self) -> bool {
        let b = &self.body;
        [
            b.yaw_rad,
            b.lean_x_rad,
            b.lean_y_rad,
            b.yaw_rate_rad_s,
            b.lean_x_rate_rad_s,
            b.lean_y_rate_rad_s,
        ]
        .iter()
        .chain(&self.q_rad)
        .chain(&self.qd_rad_s)
        .chain(&self.tau_measured_n_m)
        .all(|v| v.is_finite())
    }
}

/// What the last tick did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum WrenchStatus {
    /// Fresh estimate.
    #[default]
    Ok,
    /// Fresh estimate, J_a near-singular: damping λ > 0 was applied (the estimate is biased
    /// toward smaller forces along the singular direction).
    NearSingular,
    /// No valid sample has arrived yet: the output is zero.
    NoValidInputYet,
    /// The sample was flagged invalid: the last estimate is kept.
    InputInvalid,
    /// The sample held NaN or ∞: the last estimate is kept.
    InputNotFinite,
    /// The estimate was not finite or exceeded `max_force_n` (e.g. absurd but finite torques):
    /// the last estimate is kept.
    EstimateOutOfRange,
    /// `J_a J_aᵀ + λI` could not be factored (exact singularity with `max_damping_m2 = 0`):
    /// the last estimate is kept.
    Singular,
    /// `dt_s` was not finite and positive: the last estimate is kept.
    InvalidTimeStep,
}

/// One tick's output of the [`WrenchEstimator`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct WrenchOutput {
    /// Raw force on the end effector in {O} (world-aligned axes at the ball centre), N.
    pub force_o_n: [f64; 3],
    /// Moving average of `force_o_n` over the window, N.
    pub force_filtered_o_n: [f64; 3],
    /// Raw force in the heading frame {H} (rotated by −yaw about z), N.
    pub force_h_n: [f64; 3],
    /// Moving average of `force_h_n` over the window (each sample rotated by its own yaw), N.
    pub force_filtered_h_n: [f64; 3],
    /// |r − J_aᵀF|: joint torque the end-effector force does not explain (wrist moments,
    /// model error, sensor noise), N·m.
    pub unexplained_torque_n_m: f64,
    /// Smallest singular value of J_a, m.
    pub min_singular_value_m: f64,
    /// Damping λ applied, m².
    pub damping_m2: f64,
    /// Whether the moving average holds a sample whose solve was damped (`damping_m2 > 0`):
    /// near a singularity the damped least squares drops the force along the weak direction
    /// (traced in the closed loop: a braking arm at s_min 0.014 m read 4 N of 18 N), so the
    /// filtered force is biased toward zero until the window has passed.
    pub window_damped: bool,
    /// What happened.
    pub status: WrenchStatus,
}

/// End-effector force estimator of one arm.
#[derive(Debug, Clone)]
pub struct WrenchEstimator {
    cfg: WrenchEstimatorConfig,
    chain: ArmChain,
    prev_v: [f64; ARM_MODEL_DOF],
    accel: [f64; ARM_MODEL_DOF],
    have_prev_v: bool,
    prev_ball_v: [f64; 2],
    ball_accel: [f64; 2],
    have_prev_ball_v: bool,
    avg_o: MovingAverage3,
    avg_h: MovingAverage3,
    last: WrenchOutput,
    have_estimate: bool,
    /// Samples pushed into the moving average since the last damped one (saturating).
    samples_since_damped: usize,
}

impl WrenchEstimator {
    /// Builds the estimator of arm `side`; its 10-DoF model has the other arm locked at
    /// `other_arm_q_rad` (rad), as [`RobotDescription::arm_model`] does.
    pub fn new(
        cfg: WrenchEstimatorConfig,
        robot: &RobotDescription,
        side: Side,
        other_arm_q_rad: &[f64; ARM_JOINTS],
    ) -> Result<Self, EstimationError> {
        cfg.validate()?;
        let chain = ArmChain::new(robot, side, other_arm_q_rad)?;
        if chain.model.nv() != ARM_MODEL_DOF {
            return Err(EstimationError::ArmModel(format!(
                "expected {ARM_MODEL_DOF} joints (body 3 + arm 7), got {}",
                chain.model.nv()
            )));
        }
        Ok(Self {
            cfg,
            chain,
            prev_v: [0.0; ARM_MODEL_DOF],
            accel: [0.0; ARM_MODEL_DOF],
            have_prev_v: false,
            prev_ball_v: [0.0; 2],
            ball_accel: [0.0; 2],
            have_prev_ball_v: false,
            avg_o: MovingAverage3::new(cfg.window_samples),
            avg_h: MovingAverage3::new(cfg.window_samples),
            last: WrenchOutput {
                status: WrenchStatus::NoValidInputYet,
                ..Default::default()
            },
            have_estimate: false,
            samples_since_damped: usize::MAX,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &WrenchEstimatorConfig {
        &self.cfg
    }

    /// The arm model the estimator uses (q = [body yaw, lean x, lean y, j1…j7] in model order).
    pub fn model(&self) -> &MultibodyModel {
        &self.chain.model
    }

    /// The last output.
    pub fn last_output(&self) -> &WrenchOutput {
        &self.last
    }

    /// Forgets the filter history (moving average and differentiator); keeps the model.
    pub fn reset(&mut self) {
        self.avg_o.clear();
        self.avg_h.clear();
        self.have_prev_v = false;
        self.accel = [0.0; ARM_MODEL_DOF];
        self.have_prev_ball_v = false;
        self.ball_accel = [0.0; 2];
        self.have_estimate = false;
        self.samples_since_damped = usize::MAX;
        self.last = WrenchOutput {
            status: WrenchStatus::NoValidInputYet,
            ..Default::default()
        };
    }

    fn held(&mut self, status: WrenchStatus) -> WrenchOutput {
        let mut out = self.last;
        out.status = if self.have_estimate {
            status
        } else {
            WrenchStatus::NoValidInputYet
        };
        self.last.status = out.status;
        out
    }

    /// One tick: `dt_s` is the time since the previous call (used only by the differentiator).
    pub fn step(&mut self, input: &WrenchInput, dt_s: f64) -> WrenchOutput {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            self.have_prev_v = false;
            return self.held(WrenchStatus::InvalidTimeStep);
        }
        if !input.valid {
            self.have_prev_v = false;
            return self.held(WrenchStatus::InputInvalid);
        }
        if !input.is_finite() {
            self.have_prev_v = false;
            return self.held(WrenchStatus::InputNotFinite);
        }
        self.load(input);
        if self.cfg.acceleration_compensation {
            self.differentiate(dt_s);
        }
        let base_acceleration = if self.cfg.base_acceleration_compensation {
            self.differentiate_ball(input, dt_s);
            Vector3::new(self.ball_accel[0], self.ball_accel[1], 0.0)
        } else {
            Vector3::zeros()
        };
        // [M q̈ + h]_a in one RNEA pass (q̈ = 0 without acceleration compensation)
        let done = if self.cfg.acceleration_compensation {
            self.chain.model.rnea_on_accelerating_base(
                &mut self.chain.data,
                &self.chain.q,
                &self.chain.v,
                &self.accel,
                &base_acceleration,
            )
        } else {
            self.chain.model.bias_forces_on_accelerating_base(
                &mut self.chain.data,
                &self.chain.q,
                &self.chain.v,
                &base_acceleration,
            )
        };
        let Ok(()) = done else {
            return self.held(WrenchStatus::EstimateOutOfRange);
        };
        // r = [M q̈]_a + h_a − τ_m
        let mut r = Vec7::zeros();
        for k in 0..ARM_JOINTS {
            r[k] = self.chain.data.tau[self.chain.arm_index[k]] - input.tau_measured_n_m[k];
        }
        self.chain
            .model
            .frame_jacobian(&self.chain.data, self.chain.ee_frame, &mut self.chain.jac);
        let mut ja = Mat3x7::zeros();
        for row in 0..3 {
            for c in 0..ARM_JOINTS {
                ja[(row, c)] = self.chain.jac[(row, self.chain.arm_index[c])];
            }
        }
        let a = ja * ja.transpose();
        let eig = nalgebra::SymmetricEigen::new(a).eigenvalues;
        let s_min = eig.min().max(0.0).sqrt();
        let eps = self.cfg.singular_value_threshold_m;
        let damping = if s_min < eps && eps > 0.0 {
            self.cfg.max_damping_m2 * (1.0 - (s_min / eps).powi(2))
        } else {
            0.0
        };
        let Some(chol) = (a + Matrix3::identity() * damping).cholesky() else {
            return self.held(WrenchStatus::Singular);
        };
        let f: Vector3<f64> = chol.solve(&(ja * r));
        if !(f.iter().all(|v| v.is_finite()) && f.norm() <= self.cfg.max_force_n) {
            return self.held(WrenchStatus::EstimateOutOfRange);
        }
        let unexplained = (r - ja.transpose() * f).norm();
        let (sy, cy) = input.body.yaw_rad.sin_cos();
        // {H} = {O} rotated by yaw about z: F_H = R_z(yaw)ᵀ F_O
        let fh = [cy * f.x + sy * f.y, -sy * f.x + cy * f.y, f.z];
        let fo = [f.x, f.y, f.z];
        self.samples_since_damped = if damping > 0.0 {
            0
        } else {
            self.samples_since_damped.saturating_add(1)
        };
        let out = WrenchOutput {
            force_o_n: fo,
            force_filtered_o_n: self.avg_o.push(fo),
            force_h_n: fh,
            force_filtered_h_n: self.avg_h.push(fh),
            unexplained_torque_n_m: unexplained,
            min_singular_value_m: s_min,
            damping_m2: damping,
            window_damped: self.samples_since_damped < self.cfg.window_samples,
            status: if damping > 0.0 {
                WrenchStatus::NearSingular
            } else {
                WrenchStatus::Ok
            },
        };
        self.last = out;
        self.have_estimate = true;
        out
    }

    fn load(&mut self, input: &WrenchInput) {
        let b = &input.body;
        self.chain.load(
            [b.yaw_rad, b.lean_x_rad, b.lean_y_rad],
            [b.yaw_rate_rad_s, b.lean_x_rate_rad_s, b.lean_y_rate_rad_s],
            &input.q_rad,
            &input.qd_rad_s,
        );
    }

    /// a_O ← a_O + α((v_k − v_{k−1})/dt − a_O), α = dt/(τ + dt), τ = 1/(2π f_c), on the ball
    /// velocity; a stale or non-finite velocity holds a_O and restarts the differencing.
    fn differentiate_ball(&mut self, input: &WrenchInput, dt_s: f64) {
        let v = input.ball_velocity_o_m_s;
        if !(input.ball_velocity_valid && v.iter().all(|x| x.is_finite())) {
            self.have_prev_ball_v = false;
            return;
        }
        if self.have_prev_ball_v {
            let tau = 1.0 / (std::f64::consts::TAU * self.cfg.base_acceleration_cutoff_hz);
            let alpha = dt_s / (tau + dt_s);
            for (k, a) in self.ball_accel.iter_mut().enumerate() {
                let raw = (v[k] - self.prev_ball_v[k]) / dt_s;
                *a += alpha * (raw - *a);
                if !a.is_finite() {
                    *a = 0.0;
                }
            }
        }
        self.prev_ball_v = v;
        self.have_prev_ball_v = true;
    }

    /// The ball-centre acceleration the estimator uses, {O} axes, m/s² (zero unless
    /// `base_acceleration_compensation`).
    pub fn ball_acceleration_o_m_s2(&self) -> [f64; 2] {
        self.ball_accel
    }

    /// q̈ ← q̈ + α((q̇_k − q̇_{k−1})/dt − q̈), α = dt/(τ + dt), τ = 1/(2π f_c) (model order).
    fn differentiate(&mut self, dt_s: f64) {
        if self.have_prev_v {
            let tau = 1.0 / (std::f64::consts::TAU * self.cfg.acceleration_cutoff_hz);
            let alpha = dt_s / (tau + dt_s);
            for i in 0..ARM_MODEL_DOF {
                let raw = (self.chain.v[i] - self.prev_v[i]) / dt_s;
                self.accel[i] += alpha * (raw - self.accel[i]);
                if !self.accel[i].is_finite() {
                    self.accel[i] = 0.0;
                }
            }
        } else {
            self.accel = [0.0; ARM_MODEL_DOF];
        }
        self.prev_v.copy_from_slice(&self.chain.v[..ARM_MODEL_DOF]);
        self.have_prev_v = true;
    }
}
