//! Command shaping: the velocity command `(v_x, ω)` from a gamepad, a planner or a scenario is
//! clamped to its limits, rate- and acceleration-limited, and — when the stream goes quiet for
//! longer than the timeout — brought smoothly to a stop.

use attendant_model::FieldError;
use attendant_model::validate::positive;
use serde::{Deserialize, Serialize};

pub use attendant_problems::reference::jerk_limited;

/// Limits of the velocity command.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommandLimits {
    /// |v_x| limit, m/s (paper: up to 0.45).
    pub max_speed_m_s: f64,
    /// |ω| limit, rad/s (paper: up to 0.3).
    pub max_yaw_rate_rad_s: f64,
    /// |dv_x/dt| limit, m/s² (passenger comfort: ≤ 0.35).
    pub max_accel_m_s2: f64,
    /// |dω/dt| limit, rad/s².
    pub max_yaw_accel_rad_s2: f64,
    /// |d²v_x/dt²| limit, m/s³ (passenger comfort; typical 0.5–2). A step of the goal then
    /// ramps the acceleration instead of switching it: every change of the commanded
    /// acceleration is a change of the lean the pushing controller asks for, and a balancing
    /// robot changes its lean by first rolling its ball the other way — a switched deceleration
    /// pushed a 34.6 kg chair from 0.29 to 0.43 m/s before it slowed (docs/command-shaping.md).
    pub max_jerk_m_s3: f64,
    /// |d²ω/dt²| limit, rad/s³ (typical 1–4).
    pub max_yaw_jerk_rad_s3: f64,
    /// A command older than this is stale: the shaper decelerates to a stop, s.
    pub timeout_s: f64,
}

impl CommandLimits {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), FieldError> {
        positive("max_speed_m_s", self.max_speed_m_s)?;
        positive("max_yaw_rate_rad_s", self.max_yaw_rate_rad_s)?;
        positive("max_accel_m_s2", self.max_accel_m_s2)?;
        positive("max_yaw_accel_rad_s2", self.max_yaw_accel_rad_s2)?;
        positive("max_jerk_m_s3", self.max_jerk_m_s3)?;
        positive("max_yaw_jerk_rad_s3", self.max_yaw_jerk_rad_s3)?;
        positive("timeout_s", self.timeout_s)
    }
}

/// A velocity command with the time it was issued.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct VelocityCommand {
    /// Forward speed, m/s.
    pub v_m_s: f64,
    /// Yaw rate, rad/s.
    pub omega_rad_s: f64,
    /// When it was issued, s (robot clock).
    pub stamp_s: f64,
}

/// Why the shaped command differs from the raw one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum CommandStatus {
    /// Tracking the command (possibly acceleration-limited).
    #[default]
    Tracking,
    /// The command exceeded a limit and was clamped.
    Clamped,
    /// The command was not finite and was ignored.
    Rejected,
    /// No fresh command: stopping.
    TimedOut,
}

/// Shaped command and why.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ShapedCommand {
    /// Forward speed, m/s.
    pub v_m_s: f64,
    /// Yaw rate, rad/s.
    pub omega_rad_s: f64,
    /// Forward acceleration of the shaped command, m/s².
    pub accel_m_s2: f64,
    /// Yaw acceleration, rad/s².
    pub yaw_accel_rad_s2: f64,
    /// The speed the shaped command is ramping to (the clamped goal), m/s.
    pub goal_v_m_s: f64,
    /// The yaw rate it is ramping to, rad/s.
    pub goal_omega_rad_s: f64,
    /// Status.
    pub status: CommandStatus,
}

impl ShapedCommand {
    /// Whether the command is at rest: speed, yaw rate, their accelerations and their goals all
    /// below 1e-4 (m/s, rad/s, m/s², rad/s²). The jerk-limited shaper reaches exactly zero, so
    /// the threshold only absorbs rounding.
    pub fn at_rest(&self) -> bool {
        const EPS: f64 = 1e-4;
        [
            self.v_m_s,
            self.omega_rad_s,
            self.accel_m_s2,
            self.yaw_accel_rad_s2,
            self.goal_v_m_s,
            self.goal_omega_rad_s,
        ]
        .iter()
        .all(|x| x.abs() < EPS)
    }
}

/// The shaper (pure; the clock comes in with the input).
#[derive(Debug, Clone)]
pub struct CommandShaper {
    limits: CommandLimits,
    last: Option<VelocityCommand>,
    out: ShapedCommand,
}

impl CommandShaper {
    /// A shaper at rest.
    pub fn new(limits: CommandLimits) -> Result<Self, FieldError> {
        limits.validate()?;
        Ok(Self {
            limits,
            last: None,
            out: ShapedCommand::default(),
        })
    }

    /// The limits.
    pub fn limits(&self) -> &CommandLimits {
        &self.limits
    }

    /// One tick at time `now_s` of length `dt_s`; `incoming` is a new command if one arrived.
    pub fn step(
        &mut self,
        now_s: f64,
        incoming: Option<VelocityCommand>,
        dt_s: f64,
    ) -> ShapedCommand {
        let l = self.limits;
        let dt = if dt_s.is_finite() && dt_s > 0.0 {
            dt_s
        } else {
            0.0
        };
        let mut status = CommandStatus::Tracking;
        if let Some(c) = incoming {
            if c.v_m_s.is_finite() && c.omega_rad_s.is_finite() && c.stamp_s.is_finite() {
                self.last = Some(c);
            } else {
                status = CommandStatus::Rejected;
            }
        }
        let (mut v_goal, mut w_goal) = (0.0, 0.0);
        match self.last {
            Some(c) if now_s - c.stamp_s <= l.timeout_s => {
                v_goal = c.v_m_s.clamp(-l.max_speed_m_s, l.max_speed_m_s);
                w_goal = c
                    .omega_rad_s
                    .clamp(-l.max_yaw_rate_rad_s, l.max_yaw_rate_rad_s);
                if (v_goal != c.v_m_s || w_goal != c.omega_rad_s)
                    && status == CommandStatus::Tracking
                {
                    status = CommandStatus::Clamped;
                }
            }
            Some(_) | None => {
                if status == CommandStatus::Tracking && self.last.is_some() {
                    status = CommandStatus::TimedOut;
                }
            }
        }
        let (v, a) = jerk_limited(
            self.out.v_m_s,
            self.out.accel_m_s2,
            v_goal,
            l.max_accel_m_s2,
            l.max_jerk_m_s3,
            dt,
        );
        let (w, wa) = jerk_limited(
            self.out.omega_rad_s,
            self.out.yaw_accel_rad_s2,
            w_goal,
            l.max_yaw_accel_rad_s2,
            l.max_yaw_jerk_rad_s3,
            dt,
        );
        self.out = ShapedCommand {
            v_m_s: v,
            omega_rad_s: w,
            accel_m_s2: a,
            yaw_accel_rad_s2: wa,
            goal_v_m_s: v_goal,
            goal_omega_rad_s: w_goal,
            status,
        };
        self.out
    }
}
