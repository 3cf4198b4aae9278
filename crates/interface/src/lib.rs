//! The robot interface: what a controller reads (a [`SensorFrame`]) and writes (an
//! [`ActuatorCommand`]). The simulator and the hardware link both implement [`RobotInterface`],
//! so a controller cannot tell them apart.
//!
//! Frames: {I} inertial; the heading frame {H} is {I} rotated by the body yaw about z (x
//! forward, y left); lean angles follow the URDF: `lean_x` tilts the body top toward +x_H
//! (rotation about +y_H), `lean_y` toward +y_H (rotation about −x_H).

use serde::{Deserialize, Serialize};

/// Joints per arm.
pub const ARM_JOINTS: usize = 7;

/// A reading with the time it was measured and whether it arrived at all.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Sample<T> {
    /// The value (the last good one if `valid` is false).
    pub value: T,
    /// Measurement time on the robot clock, s.
    pub stamp_s: f64,
    /// False when the sensor dropped this sample (the value is stale).
    pub valid: bool,
}

impl<T> Sample<T> {
    /// Age of the sample at time `now_s`, s.
    pub fn age_s(&self, now_s: f64) -> f64 {
        now_s - self.stamp_s
    }

    /// Whether the sample arrived and, at time `now_s`, is at most `max_age_s` old and not from
    /// the future (1 ns of clock jitter allowed).
    pub fn is_fresh(&self, now_s: f64, max_age_s: f64) -> bool {
        let age = self.age_s(now_s);
        self.valid && age <= max_age_s && age >= -1e-9
    }
}

/// Body attitude from the IMU.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ImuReading {
    /// Body lean toward +x_H, rad.
    pub lean_x_rad: f64,
    /// Body lean toward +y_H, rad.
    pub lean_y_rad: f64,
    /// Body yaw in {I}, rad.
    pub yaw_rad: f64,
    /// d/dt lean_x, rad/s.
    pub lean_x_rate_rad_s: f64,
    /// d/dt lean_y, rad/s.
    pub lean_y_rate_rad_s: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate_rad_s: f64,
}

/// Ball drive encoders: ball rotation relative to the body, per balancing plane.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BallEncoders {
    /// Relative ball rotation in the x plane (about +y of the body), rad.
    pub ball_rel_x_rad: f64,
    /// Relative ball rotation in the y plane (about −x of the body), rad.
    pub ball_rel_y_rad: f64,
    /// Its rate, rad/s.
    pub ball_rel_x_rate_rad_s: f64,
    /// Its rate, rad/s.
    pub ball_rel_y_rate_rad_s: f64,
}

impl BallEncoders {
    /// Ball-centre velocity in {H} for a ball of radius `ball_radius_m` rolling without slip,
    /// `v = r_ball (ψ̇_rel + φ̇)` per plane (the relative ball rate plus the body's lean rate,
    /// `docs/ballbot-dynamics.md`), m/s.
    pub fn ball_velocity_h_m_s(&self, imu: &ImuReading, ball_radius_m: f64) -> [f64; 2] {
        [
            ball_radius_m * (self.ball_rel_x_rate_rad_s + imu.lean_x_rate_rad_s),
            ball_radius_m * (self.ball_rel_y_rate_rad_s + imu.lean_y_rate_rad_s),
        ]
    }

    /// The same velocity in {I} (rotated by the IMU's yaw), m/s.
    pub fn ball_velocity_i_m_s(&self, imu: &ImuReading, ball_radius_m: f64) -> [f64; 2] {
        let v = self.ball_velocity_h_m_s(imu, ball_radius_m);
        let (sy, cy) = imu.yaw_rad.sin_cos();
        [cy * v[0] - sy * v[1], sy * v[0] + cy * v[1]]
    }
}

/// Both arms' joint encoders and torque sensors; index 0 = left, 1 = right.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ArmReadings {
    /// Joint angles, rad.
    pub q_rad: [[f64; ARM_JOINTS]; 2],
    /// Joint rates, rad/s.
    pub qd_rad_s: [[f64; ARM_JOINTS]; 2],
    /// Measured joint torques (torque sensors), N·m.
    pub tau_n_m: [[f64; ARM_JOINTS]; 2],
}

/// The wheelchair tracker (a T265-like camera on the chair): pose of the rear-axle midpoint.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ChairTracking {
    /// x in {I}, m.
    pub x_i_m: f64,
    /// y in {I}, m.
    pub y_i_m: f64,
    /// Heading in {I}, rad.
    pub heading_rad: f64,
    /// Forward speed, m/s.
    pub forward_m_s: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate_rad_s: f64,
}

/// Everything a controller can know, at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SensorFrame {
    /// Robot clock, s.
    pub time_s: f64,
    /// IMU.
    pub imu: Sample<ImuReading>,
    /// Ball encoders.
    pub ball: Sample<BallEncoders>,
    /// Arm encoders and torque sensors.
    pub arms: Sample<ArmReadings>,
    /// Wheelchair tracker.
    pub chair: Sample<ChairTracking>,
}

/// What the controllers command.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ActuatorCommand {
    /// Ball drive torques [x plane, y plane], N·m (body on ball; positive rolls the ball toward +x_H / +y_H).
    pub ball_torque_n_m: [f64; 2],
    /// Yaw drive torque, N·m.
    pub yaw_torque_n_m: f64,
    /// Joint torques, [left, right] × 7, N·m.
    pub joint_torque_n_m: [[f64; ARM_JOINTS]; 2],
}

impl ActuatorCommand {
    /// All zeros: what a driver applies when told to stop (torque off).
    pub const ZERO: ActuatorCommand = ActuatorCommand {
        ball_torque_n_m: [0.0; 2],
        yaw_torque_n_m: 0.0,
        joint_torque_n_m: [[0.0; ARM_JOINTS]; 2],
    };

    /// True if every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.ball_torque_n_m.iter().all(|v| v.is_finite())
            && self.yaw_torque_n_m.is_finite()
            && self
                .joint_torque_n_m
                .iter()
                .flatten()
                .all(|v| v.is_finite())
    }
}

/// The robot as controllers see it. The simulator advances its clock between `read`s; the
/// hardware link blocks in `read` until the next frame.
pub trait RobotInterface {
    /// Transport or device error.
    type Error: std::error::Error;
    /// The latest sensor frame.
    fn read(&mut self) -> Result<SensorFrame, Self::Error>;
    /// Sends the actuator command (applied until the next write).
    fn write(&mut self, command: &ActuatorCommand) -> Result<(), Self::Error>;
}
