//! The loops below the pushing controller (Fig. 2 b, c), composed: balancing with CoM
//! compensation at its rate, both arms' impedance loops at theirs. Pure: the time comes from the
//! sensor frame, and the same code runs on the simulator and on the robot.

use attendant_interface::{ARM_JOINTS, ActuatorCommand, SensorFrame};
use attendant_model::FieldError;
use attendant_model::robot::{RobotDescription, Side};
use attendant_model::validate::positive;
use serde::{Deserialize, Serialize};

use crate::balance::{
    BalanceCommand, BalanceConfig, BalanceInput, BalanceOutput, Balancer, LeanResponseModel,
};
use crate::com::{ComCompensator, ComEstimate};
use crate::error::ControlError;
use crate::impedance::{
    BodyState, EeTarget, ImpedanceConfig, ImpedanceController, ImpedanceInput, ImpedanceOutput,
};

/// Rates and gains of the low-level loops.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LowLevelConfig {
    /// Balancing loop rate, Hz (paper: 500).
    pub balance_rate_hz: f64,
    /// Impedance loop rate, Hz (500–1000).
    pub impedance_rate_hz: f64,
    /// A sensor sample older than this is treated as missing, s.
    pub stale_after_s: f64,
    /// Cut-off of the low-pass filter on the body angular acceleration (differentiated IMU
    /// rates) fed to the impedance loops, Hz.
    pub body_acceleration_filter_hz: f64,
    /// Balancer gains and limits.
    pub balance: BalanceConfig,
    /// Impedance parameters (both arms).
    pub impedance: ImpedanceConfig,
}

impl LowLevelConfig {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), FieldError> {
        positive("balance_rate_hz", self.balance_rate_hz)?;
        positive("impedance_rate_hz", self.impedance_rate_hz)?;
        positive("stale_after_s", self.stale_after_s)?;
        positive(
            "body_acceleration_filter_hz",
            self.body_acceleration_filter_hz,
        )?;
        self.balance.validate().map_err(|e| e.within("balance"))?;
        self.impedance.validate().map_err(|e| e.within("impedance"))
    }
}

/// What the layer above asks for.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LowLevelSetpoint {
    /// Balancer command (lean, ball velocity, yaw).
    pub balance: BalanceCommand,
    /// End-effector targets [left, right] in {H}.
    pub ee: [EeTarget; 2],
    /// Null-space postures [left, right], rad.
    pub posture_rad: [[f64; ARM_JOINTS]; 2],
}

/// Internals of the last tick, for logs.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LowLevelReport {
    /// Last balancer output.
    pub balance: BalanceOutput,
    /// Last impedance outputs [left, right].
    pub impedance: [ImpedanceOutput; 2],
    /// CoM offset angles used, rad.
    pub com_offset_rad: [f64; 2],
    /// CoM above the ball in the body frame, m.
    pub com_b_m: [f64; 3],
    /// Whether the balancer ran this tick.
    pub balance_ran: bool,
    /// Whether the impedance loops ran this tick.
    pub impedance_ran: bool,
    /// Whether the impedance loops ran on the balancer's dead-reckoned body orientation (the
    /// IMU sample was stale or dropped) with fresh joint readings.
    pub body_dead_reckoned: bool,
}

/// The composed low-level loops.
#[derive(Debug, Clone)]
pub struct LowLevel {
    cfg: LowLevelConfig,
    balancer: Balancer,
    com: ComCompensator,
    arms: [ImpedanceController; 2],
    next_balance_s: f64,
    next_impedance_s: f64,
    last_balance_s: Option<f64>,
    last_impedance_s: Option<f64>,
    command: ActuatorCommand,
    report: LowLevelReport,
    body_rate_prev: Option<(f64, [f64; 3])>,
    body_accel: [f64; 3],
}

impl LowLevel {
    /// Builds the loops; `grasp_posture_rad` is the arm posture the impedance models lock the
    /// other arm at (the grasping posture).
    pub fn new(
        cfg: LowLevelConfig,
        robot: &RobotDescription,
        grasp_posture_rad: &[[f64; ARM_JOINTS]; 2],
    ) -> Result<Self, ControlError> {
        cfg.validate()?;
        Ok(Self {
            balancer: Balancer::with_lean_model(
                cfg.balance,
                lean_model_at(robot, grasp_posture_rad)?,
            )?,
            com: ComCompensator::new(robot)?,
            arms: [
                ImpedanceController::new(cfg.impedance, robot, Side::Left, &grasp_posture_rad[1])?,
                ImpedanceController::new(cfg.impedance, robot, Side::Right, &grasp_posture_rad[0])?,
            ],
            cfg,
            next_balance_s: f64::NEG_INFINITY,
            next_impedance_s: f64::NEG_INFINITY,
            last_balance_s: None,
            last_impedance_s: None,
            command: ActuatorCommand::ZERO,
            report: LowLevelReport::default(),
            body_rate_prev: None,
            body_accel: [0.0; 3],
        })
    }

    /// The balancer (for its odometry and status).
    pub fn balancer(&self) -> &Balancer {
        &self.balancer
    }

    /// Mutable balancer (e.g. to re-anchor station keeping).
    pub fn balancer_mut(&mut self) -> &mut Balancer {
        &mut self.balancer
    }

    /// The impedance controllers [left, right].
    pub fn arms_mut(&mut self) -> &mut [ImpedanceController; 2] {
        &mut self.arms
    }

    /// The configuration.
    pub fn config(&self) -> &LowLevelConfig {
        &self.cfg
    }

    /// Runs whichever loops are due at `frame.time_s` and returns the command to apply.
    pub fn step(
        &mut self,
        frame: &SensorFrame,
        sp: &LowLevelSetpoint,
    ) -> (ActuatorCommand, LowLevelReport) {
        let t = frame.time_s;
        let stale = self.cfg.stale_after_s;
        let imu_ok = frame.imu.is_fresh(t, stale);
        let ball_ok = frame.ball.is_fresh(t, stale);
        let arms_ok = frame.arms.is_fresh(t, stale);
        self.report.balance_ran = false;
        self.report.impedance_ran = false;
        let imu = frame.imu.value;
        // body angular acceleration: differentiate each new IMU sample, low-pass filtered
        if imu_ok {
            let rates = [
                imu.yaw_rate_rad_s,
                imu.lean_x_rate_rad_s,
                imu.lean_y_rate_rad_s,
            ];
            let stamp = frame.imu.stamp_s;
            match self.body_rate_prev {
                Some((t0, r0)) if stamp > t0 + 1e-9 => {
                    let h = stamp - t0;
                    let alpha = 1.0
                        - (-2.0 * std::f64::consts::PI * self.cfg.body_acceleration_filter_hz * h)
                            .exp();
                    for k in 0..3 {
                        self.body_accel[k] += alpha * ((rates[k] - r0[k]) / h - self.body_accel[k]);
                    }
                    self.body_rate_prev = Some((stamp, rates));
                }
                Some(_) => {}
                None => self.body_rate_prev = Some((stamp, rates)),
            }
        }
        if t + 1e-9 >= self.next_balance_s {
            let dt = self
                .last_balance_s
                .map_or(1.0 / self.cfg.balance_rate_hz, |l| t - l);
            self.next_balance_s = t + 1.0 / self.cfg.balance_rate_hz;
            self.last_balance_s = Some(t);
            let com: ComEstimate = if arms_ok {
                self.com.step(&frame.arms.value.q_rad)
            } else {
                self.com.step(&[[f64::NAN; ARM_JOINTS]; 2])
            };
            let out = self.balancer.step(
                &BalanceInput {
                    imu,
                    imu_valid: imu_ok,
                    ball: frame.ball.value,
                    ball_valid: ball_ok,
                    com_offset_rad: com.offset_rad,
                    command: sp.balance,
                },
                dt,
            );
            self.command.ball_torque_n_m = out.ball_torque_n_m;
            self.command.yaw_torque_n_m = out.yaw_torque_n_m;
            self.report.balance = out;
            self.report.com_offset_rad = com.offset_rad;
            self.report.com_b_m = [com.com_b_m.x, com.com_b_m.y, com.com_b_m.z];
            self.report.balance_ran = true;
        }
        if t + 1e-9 >= self.next_impedance_s {
            let dt = self
                .last_impedance_s
                .map_or(1.0 / self.cfg.impedance_rate_hz, |l| t - l);
            self.next_impedance_s = t + 1.0 / self.cfg.impedance_rate_hz;
            self.last_impedance_s = Some(t);
            // across an IMU gap the arms keep running on their fresh joint readings with the
            // balancer's dead-reckoned body: holding the whole last input would freeze the joint
            // torques for the gap, and a frozen 80 N pair pushes on while the chair and the ball
            // move (a 133 kg chair braked into a reverse under a 0.2 s gap pushes the robot over
            // that way; docs/constraint-suite.md)
            let imu = if imu_ok {
                imu
            } else {
                self.balancer.body_estimate()
            };
            self.report.body_dead_reckoned = !imu_ok && arms_ok;
            let body = BodyState {
                yaw_rad: imu.yaw_rad,
                lean_x_rad: imu.lean_x_rad,
                lean_y_rad: imu.lean_y_rad,
                yaw_rate_rad_s: imu.yaw_rate_rad_s,
                lean_x_rate_rad_s: imu.lean_x_rate_rad_s,
                lean_y_rate_rad_s: imu.lean_y_rate_rad_s,
                accel_rad_s2: if imu_ok { self.body_accel } else { [0.0; 3] },
            };
            let inputs: [ImpedanceInput; 2] = std::array::from_fn(|s| ImpedanceInput {
                q_rad: frame.arms.value.q_rad[s],
                qd_rad_s: frame.arms.value.qd_rad_s[s],
                joints_valid: arms_ok,
                body,
                target: crate::impedance::EeTarget {
                    frame_yaw_rad: sp.balance.yaw_rad,
                    frame_yaw_rate_rad_s: sp.balance.yaw_rate_rad_s,
                    ..sp.ee[s]
                },
                posture_rad: sp.posture_rad[s],
                partner: None,
            });
            // the relative impedance needs both hands' errors of this tick first
            let coupled = self.cfg.impedance.relative_stiffness_n_per_m > 0.0
                || self.cfg.impedance.relative_damping_n_s_per_m > 0.0;
            let errors: [Option<crate::impedance::TrackingError>; 2] = if coupled {
                std::array::from_fn(|s| self.arms[s].tracking_error(&inputs[s]))
            } else {
                [None; 2]
            };
            for s in 0..2 {
                let mut input = inputs[s];
                // a hand without a valid error of its own couples to nothing either
                if errors[s].is_some() {
                    input.partner = errors[1 - s];
                }
                let out = self.arms[s].step(&input, dt);
                self.command.joint_torque_n_m[s] = out.tau_n_m;
                self.report.impedance[s] = out;
            }
            self.report.impedance_ran = true;
        }
        if self.balancer.fallen() {
            self.command = ActuatorCommand::ZERO;
        }
        (self.command, self.report)
    }
}

/// The body's linear lean response ([`LeanResponseModel`]) with the arms at `posture_rad`
/// [left, right] — the pushing posture, where IMU gaps matter — from the robot description's
/// mass properties above the ball.
pub fn lean_model_at(
    robot: &RobotDescription,
    posture_rad: &[[f64; ARM_JOINTS]; 2],
) -> Result<LeanResponseModel, ControlError> {
    let above = robot.above_ball_mass_properties_at_arms(posture_rad)?;
    Ok(LeanResponseModel::from_planes(&[
        robot.planar_params(&above, true),
        robot.planar_params(&above, false),
    ]))
}
