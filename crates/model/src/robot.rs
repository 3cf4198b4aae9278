//! The robot description: the project's URDF of the CMU ballbot (`config/robot/ballbot.urdf`)
//! plus a TOML file for what a URDF cannot hold (drive limits and friction, sensor noise).
//! See `docs/robot-description.md` for the sources of every number.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::ballbot::{PlanarBallbotParams, YawParams};
use crate::error::{FieldError, ModelError};
use crate::multibody::{MassProperties, MultibodyModel};
use crate::validate::{non_negative, positive};

/// Names of the body pose joints `q_b = [φ_z, φ_x, φ_y]` in the URDF.
pub const BODY_JOINTS: [&str; 3] = ["body_yaw", "body_lean_x", "body_lean_y"];
/// Link of the ball.
pub const BALL_LINK: &str = "ball_link";
/// Link of the body.
pub const BODY_LINK: &str = "body_link";
/// Frame {B}: the shoulder centre.
pub const SHOULDER_CENTER_FRAME: &str = "shoulder_center";

/// Which arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    /// The arm on +y.
    Left,
    /// The arm on −y.
    Right,
}

impl Side {
    /// Both sides, left first.
    pub const BOTH: [Side; 2] = [Side::Left, Side::Right];

    /// `left` / `right`, the prefix of the arm's URDF names.
    pub fn prefix(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
    /// Names of the arm's joints j1…j7.
    pub fn joint_names(self) -> [String; 7] {
        std::array::from_fn(|i| format!("{}_j{}", self.prefix(), i + 1))
    }
    /// Names of the arm's links link0…link7 (all must have mass).
    pub fn link_names(self) -> [String; 8] {
        std::array::from_fn(|i| format!("{}_link{}", self.prefix(), i))
    }
    /// The end-effector (grasp) frame.
    pub fn ee_frame(self) -> String {
        format!("{}_ee_link", self.prefix())
    }
    /// The other arm.
    pub fn other(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }
}

/// `config/robot/*.toml`: what the URDF cannot hold.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// Path of the URDF, relative to this TOML file.
    pub urdf: String,
    /// Gravity, m/s² (9.80665 standard; 9.81 matches Pinocchio's default).
    pub gravity_m_s2: f64,
    /// Ball and yaw drive.
    pub drive: DriveConfig,
    /// Sensor noise (1σ) used by the simulator and the estimators.
    pub sensors: SensorConfig,
}

/// Ball (inverse mouse-ball) and yaw drive.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveConfig {
    /// Drive torque limit between body and ball, per plane, N·m.
    pub ball_torque_limit_n_m: f64,
    /// Yaw drive torque limit, N·m.
    pub yaw_torque_limit_n_m: f64,
    /// Viscous friction of the ball drive on the relative ball rate, N·m·s/rad.
    pub ball_viscous_n_m_s_per_rad: f64,
    /// Coulomb friction of the ball drive, N·m.
    pub ball_coulomb_n_m: f64,
    /// Viscous friction of the yaw drive, N·m·s/rad.
    pub yaw_viscous_n_m_s_per_rad: f64,
    /// Coulomb friction of the yaw drive, N·m.
    pub yaw_coulomb_n_m: f64,
    /// Rate below which Coulomb friction is smoothed (tanh), rad/s.
    pub coulomb_smoothing_rad_s: f64,
}

/// Sensor noise, one standard deviation each.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    /// IMU lean-angle noise, rad.
    pub imu_lean_noise_rad: f64,
    /// IMU angular-rate noise, rad/s.
    pub imu_rate_noise_rad_s: f64,
    /// Largest constant IMU lean bias the simulator may draw, rad.
    pub imu_lean_bias_rad: f64,
    /// Ball encoder noise, rad.
    pub ball_encoder_noise_rad: f64,
    /// Arm joint encoder noise, rad.
    pub joint_encoder_noise_rad: f64,
    /// Arm joint torque sensor noise, N·m.
    pub joint_torque_noise_n_m: f64,
}

impl RobotConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), FieldError> {
        if self.urdf.trim().is_empty() {
            return Err(FieldError::new("urdf", "must name the URDF file"));
        }
        crate::validate::in_range("gravity_m_s2", self.gravity_m_s2, 9.7, 9.9)?;
        let d = &self.drive;
        positive("drive.ball_torque_limit_n_m", d.ball_torque_limit_n_m)?;
        positive("drive.yaw_torque_limit_n_m", d.yaw_torque_limit_n_m)?;
        non_negative(
            "drive.ball_viscous_n_m_s_per_rad",
            d.ball_viscous_n_m_s_per_rad,
        )?;
        non_negative("drive.ball_coulomb_n_m", d.ball_coulomb_n_m)?;
        non_negative(
            "drive.yaw_viscous_n_m_s_per_rad",
            d.yaw_viscous_n_m_s_per_rad,
        )?;
        non_negative("drive.yaw_coulomb_n_m", d.yaw_coulomb_n_m)?;
        positive("drive.coulomb_smoothing_rad_s", d.coulomb_smoothing_rad_s)?;
        let s = &self.sensors;
        non_negative("sensors.imu_lean_noise_rad", s.imu_lean_noise_rad)?;
        non_negative("sensors.imu_rate_noise_rad_s", s.imu_rate_noise_rad_s)?;
        non_negative("sensors.imu_lean_bias_rad", s.imu_lean_bias_rad)?;
        non_negative("sensors.ball_encoder_noise_rad", s.ball_encoder_noise_rad)?;
        non_negative("sensors.joint_encoder_noise_rad", s.joint_encoder_noise_rad)?;
        non_negative("sensors.joint_torque_noise_n_m", s.joint_torque_noise_n_m)
    }
}

/// Ball properties read from the URDF's `ball_link`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallProperties {
    /// Radius from the link's sphere collision geometry, m.
    pub radius_m: f64,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Inertia about its centre (mean of the principal moments), kg·m².
    pub inertia_kg_m2: f64,
}

/// The loaded, validated robot.
#[derive(Debug, Clone)]
pub struct RobotDescription {
    /// The TOML part.
    pub config: RobotConfig,
    /// Where the URDF was read from.
    pub urdf_path: PathBuf,
    /// The parsed URDF.
    pub urdf: urdf_rs::Robot,
    /// The full tree: body pose (3) and both arms (7 + 7).
    pub full: MultibodyModel,
    /// The ball.
    pub ball: BallProperties,
}

fn urdf_error(path: &Path, e: impl std::fmt::Display) -> ModelError {
    ModelError::Urdf {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

impl RobotDescription {
    /// Loads `config/robot/NAME.toml` and the URDF it names; validates both.
    pub fn load(toml_path: &Path) -> Result<Self, ModelError> {
        let text = std::fs::read_to_string(toml_path).map_err(|source| ModelError::Io {
            path: toml_path.to_path_buf(),
            source,
        })?;
        let config: RobotConfig = toml::from_str(&text).map_err(|e| ModelError::Toml {
            path: toml_path.to_path_buf(),
            message: e.to_string(),
        })?;
        config.validate().map_err(|error| ModelError::Invalid {
            path: toml_path.to_path_buf(),
            error,
        })?;
        let urdf_path = toml_path
            .parent()
            .unwrap_or(Path::new("."))
            .join(&config.urdf);
        let urdf_text = std::fs::read_to_string(&urdf_path).map_err(|source| ModelError::Io {
            path: urdf_path.clone(),
            source,
        })?;
        Self::from_parts(config, &urdf_text, &urdf_path)
    }

    /// Builds from an already-read config and URDF text (`urdf_path` only for messages).
    pub fn from_parts(
        config: RobotConfig,
        urdf_text: &str,
        urdf_path: &Path,
    ) -> Result<Self, ModelError> {
        config.validate().map_err(ModelError::in_memory)?;
        let urdf = urdf_rs::read_from_string(urdf_text).map_err(|e| urdf_error(urdf_path, e))?;
        let gravity = Vector3::new(0.0, 0.0, -config.gravity_m_s2);
        let full =
            MultibodyModel::from_urdf(&urdf, &[], gravity).map_err(|e| urdf_error(urdf_path, e))?;
        let mut required: Vec<String> = BODY_JOINTS.iter().map(|s| s.to_string()).collect();
        for side in Side::BOTH {
            required.extend(side.joint_names());
        }
        for j in &required {
            if full.joint_index(j).is_none() {
                return Err(urdf_error(
                    urdf_path,
                    format!("joint `{j}` is missing or not revolute"),
                ));
            }
        }
        let mut massive: Vec<String> = vec![BALL_LINK.into(), BODY_LINK.into()];
        for side in Side::BOTH {
            massive.extend(side.link_names());
        }
        for name in &massive {
            let link = urdf
                .links
                .iter()
                .find(|l| &l.name == name)
                .ok_or_else(|| urdf_error(urdf_path, format!("link `{name}` is missing")))?;
            positive(
                &format!("link[{name}].inertial.mass"),
                link.inertial.mass.value,
            )
            .map_err(|e| urdf_error(urdf_path, e))?;
        }
        let mut frames: Vec<String> = vec![SHOULDER_CENTER_FRAME.into()];
        frames.extend(Side::BOTH.map(Side::ee_frame));
        for f in &frames {
            if full.frame_index(f).is_none() {
                return Err(urdf_error(urdf_path, format!("link `{f}` is missing")));
            }
        }
        let ball_link = urdf
            .links
            .iter()
            .find(|l| l.name == BALL_LINK)
            .ok_or_else(|| urdf_error(urdf_path, "link `ball_link` is missing"))?;
        let radius_m = ball_link
            .collision
            .iter()
            .find_map(|c| match c.geometry {
                urdf_rs::Geometry::Sphere { radius } => Some(radius),
                _ => None,
            })
            .ok_or_else(|| {
                urdf_error(
                    urdf_path,
                    "link[ball_link].collision: needs a <sphere radius>",
                )
            })?;
        positive("link[ball_link].collision.sphere.radius", radius_m)
            .map_err(|e| urdf_error(urdf_path, e))?;
        let i = &ball_link.inertial.inertia;
        let ball = BallProperties {
            radius_m,
            mass_kg: ball_link.inertial.mass.value,
            inertia_kg_m2: (i.ixx + i.iyy + i.izz) / 3.0,
        };
        Ok(Self {
            config,
            urdf_path: urdf_path.to_path_buf(),
            urdf,
            full,
            ball,
        })
    }

    /// The 10-DoF chain of Eq. 1–4 for one arm, `q = [q_b; q_a]` (body yaw, lean x, lean y,
    /// then j1…j7), with the other arm locked at `other_arm_q_rad` (rad).
    pub fn arm_model(
        &self,
        side: Side,
        other_arm_q_rad: &[f64; 7],
    ) -> Result<MultibodyModel, ModelError> {
        let names = side.other().joint_names();
        let locked: Vec<(&str, f64)> = names
            .iter()
            .map(String::as_str)
            .zip(other_arm_q_rad.iter().copied())
            .collect();
        MultibodyModel::from_urdf(&self.urdf, &locked, self.full.gravity_m_s2())
            .map_err(|e| urdf_error(&self.urdf_path, e))
    }

    /// Mass properties of everything above the ball (body and both arms) in the body frame at
    /// zero lean and yaw, origin at the ball centre, for a full configuration `q` of
    /// [`RobotDescription::full`] (the body entries are ignored).
    pub fn above_ball_mass_properties(&self, q_full: &[f64]) -> Result<MassProperties, ModelError> {
        let mut q = q_full.to_vec();
        for name in BODY_JOINTS {
            if let Some(i) = self.full.joint_index(name) {
                if let Some(v) = q.get_mut(i) {
                    *v = 0.0;
                }
            }
        }
        let mut data = self.full.data();
        self.full
            .forward_kinematics(&mut data, &q)
            .map_err(|e| ModelError::in_memory(FieldError::new("q_full", e.to_string())))?;
        Ok(self.full.mass_properties(&data, |_| true))
    }

    /// [`RobotDescription::above_ball_mass_properties`] with the arms at `arms_q_rad`
    /// [left, right] (rad, in [`Side::joint_names`] order) and every other joint at zero.
    pub fn above_ball_mass_properties_at_arms(
        &self,
        arms_q_rad: &[[f64; 7]; 2],
    ) -> Result<MassProperties, ModelError> {
        let mut q = vec![0.0; self.full.nv()];
        for (s, side) in Side::BOTH.iter().enumerate() {
            for (j, name) in side.joint_names().iter().enumerate() {
                let i = self.full.joint_index(name).ok_or_else(|| {
                    urdf_error(
                        &self.urdf_path,
                        format!("`{name}` is missing from the robot model"),
                    )
                })?;
                q[i] = arms_q_rad[s][j];
            }
        }
        self.above_ball_mass_properties(&q)
    }

    /// Parameters of one balancing plane for a given mass distribution above the ball.
    /// `plane_x`: the sagittal plane (lean toward +x); otherwise the frontal plane (toward +y).
    pub fn planar_params(&self, above: &MassProperties, plane_x: bool) -> PlanarBallbotParams {
        let d = &self.config.drive;
        let (offset, inertia) = if plane_x {
            (above.com_m.x, above.inertia_com_kg_m2[(1, 1)])
        } else {
            (above.com_m.y, above.inertia_com_kg_m2[(0, 0)])
        };
        PlanarBallbotParams {
            ball_radius_m: self.ball.radius_m,
            ball_mass_kg: self.ball.mass_kg,
            ball_inertia_kg_m2: self.ball.inertia_kg_m2,
            body_mass_kg: above.mass_kg,
            com_height_m: above.com_m.z,
            com_offset_m: offset,
            body_inertia_kg_m2: inertia,
            drive_viscous_n_m_s_per_rad: d.ball_viscous_n_m_s_per_rad,
            drive_coulomb_n_m: d.ball_coulomb_n_m,
            coulomb_smoothing_rad_s: d.coulomb_smoothing_rad_s,
            torque_limit_n_m: d.ball_torque_limit_n_m,
            gravity_m_s2: self.config.gravity_m_s2,
        }
    }

    /// Yaw-axis parameters for a given mass distribution above the ball.
    pub fn yaw_params(&self, above: &MassProperties) -> YawParams {
        let d = &self.config.drive;
        let c = above.com_m;
        YawParams {
            inertia_kg_m2: above.inertia_com_kg_m2[(2, 2)]
                + above.mass_kg * (c.x * c.x + c.y * c.y),
            viscous_n_m_s_per_rad: d.yaw_viscous_n_m_s_per_rad,
            coulomb_n_m: d.yaw_coulomb_n_m,
            coulomb_smoothing_rad_s: d.coulomb_smoothing_rad_s,
            torque_limit_n_m: d.yaw_torque_limit_n_m,
        }
    }
}

/// One arm's 10-DoF chain of Eq. 1–2 (`q = [q_b; q_a]`: body yaw, lean x, lean y, then j1…j7)
/// with its workspace, shared by everything that runs arm dynamics per tick (impedance control,
/// wrench estimation): the joint indices of the body and arm in the model's order, the
/// end-effector frame, and preallocated q, v, Jacobian and algorithm data.
#[derive(Debug, Clone)]
pub struct ArmChain {
    /// The 10-DoF model (the other arm locked).
    pub model: MultibodyModel,
    /// Its algorithm workspace.
    pub data: crate::multibody::MultibodyData,
    /// Frame Jacobian buffer (6 × 10).
    pub jac: nalgebra::Matrix6xX<f64>,
    /// Joint positions in model order.
    pub q: Vec<f64>,
    /// Joint velocities in model order.
    pub v: Vec<f64>,
    /// Model indices of [yaw, lean x, lean y].
    pub body_index: [usize; 3],
    /// Model indices of j1…j7.
    pub arm_index: [usize; 7],
    /// The end-effector frame.
    pub ee_frame: usize,
}

impl ArmChain {
    /// Builds the chain of `side` with the other arm locked at `other_arm_q_rad`.
    pub fn new(
        robot: &RobotDescription,
        side: Side,
        other_arm_q_rad: &[f64; 7],
    ) -> Result<Self, ModelError> {
        let model = robot.arm_model(side, other_arm_q_rad)?;
        let missing = |n: &str| {
            urdf_error(
                &robot.urdf_path,
                format!("`{n}` is missing from the arm model"),
            )
        };
        let mut body_index = [0usize; 3];
        for (k, name) in BODY_JOINTS.iter().enumerate() {
            body_index[k] = model.joint_index(name).ok_or_else(|| missing(name))?;
        }
        let mut arm_index = [0usize; 7];
        for (k, name) in side.joint_names().iter().enumerate() {
            arm_index[k] = model.joint_index(name).ok_or_else(|| missing(name))?;
        }
        let ee_name = side.ee_frame();
        let ee_frame = model
            .frame_index(&ee_name)
            .ok_or_else(|| missing(&ee_name))?;
        let n = model.nv();
        Ok(Self {
            data: model.data(),
            jac: nalgebra::Matrix6xX::zeros(n),
            q: vec![0.0; n],
            v: vec![0.0; n],
            model,
            body_index,
            arm_index,
            ee_frame,
        })
    }

    /// Writes the body pose/rates `[yaw, lean x, lean y]` and the arm's joint angles/rates into
    /// q and v (no allocation).
    pub fn load(&mut self, body_q: [f64; 3], body_v: [f64; 3], arm_q: &[f64; 7], arm_v: &[f64; 7]) {
        for k in 0..3 {
            self.q[self.body_index[k]] = body_q[k];
            self.v[self.body_index[k]] = body_v[k];
        }
        for k in 0..7 {
            self.q[self.arm_index[k]] = arm_q[k];
            self.v[self.arm_index[k]] = arm_v[k];
        }
    }
}
