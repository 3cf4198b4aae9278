//! The lean → hand-force relation of a balancing ballbot that pushes while it accelerates, and
//! the balance envelope it implies (derivation: `docs/pushing.md`, "Lean → force, about the floor
//! contact"; the paper's Eq. 13–15 corrected).
//!
//! Per balancing plane, with the CoM lean ψ held (ψ̇ = ψ̈ = 0), the ball rolling without slip and
//! the robot's ball centre accelerating at `a`, the moment balance of robot and ball about the
//! floor contact — where the floor's force acts and has no moment — is
//! ```text
//!  m g l sin ψ = F h + J(ψ) a,     h = r_z + r,     J(ψ) = m (r + l cos ψ) + m_b r + I_b / r
//! ```
//! with `F` the total horizontal force the hands exert on what they push (the reaction −F acts
//! on the hands at the handle height `h` above the floor), m and l the mass above the ball and
//! its CoM distance from the ball centre, m_b and I_b the ball's mass and inertia, r its radius.
//! The paper's Eq. 14 balances moments about the ball centre (`2 F r_z = m g l sin ψ`), which
//! leaves out the drive's reaction on the body and the robot's own inertia: `J/h ≈ 98 kg` of the
//! CMU ballbot adds to the chair's mass in the lean the push needs.
//!
//! The drive torque that holds this motion follows from the ball's rotation: the floor pushes the
//! ball forward with `f = F + (m + m_b) a` and `I_b a / r = τ − r f`.

use crate::ballbot::PlanarBallbotParams;
use crate::error::FieldError;
use crate::validate::positive;

/// The lean ↔ force ↔ acceleration relation of one balancing plane (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeanForceModel {
    /// `m g l`: gravity moment per unit sin of the CoM lean, N·m (CMU ballbot at the grasp
    /// posture ≈ 770–790).
    pub gravity_moment_n_m: f64,
    /// Mass above the ball m, kg (≈ 94).
    pub body_mass_kg: f64,
    /// CoM distance from the ball centre l, m (≈ 0.83).
    pub com_distance_m: f64,
    /// Ball radius r, m (0.106).
    pub ball_radius_m: f64,
    /// Ball mass m_b, kg.
    pub ball_mass_kg: f64,
    /// Ball inertia about its centre I_b, kg·m².
    pub ball_inertia_kg_m2: f64,
    /// Height of the pushing point (the handles) above the floor, h = r_z + r, m (0.915 for
    /// ADA-height handles).
    pub lever_m: f64,
    /// Drive torque limit, N·m.
    pub torque_limit_n_m: f64,
}

impl LeanForceModel {
    /// From one plane's ballbot parameters and the handle height above the floor.
    pub fn new(plane: &PlanarBallbotParams, handle_height_above_floor_m: f64) -> Self {
        Self {
            gravity_moment_n_m: plane.body_mass_kg * plane.gravity_m_s2 * plane.com_distance_m(),
            body_mass_kg: plane.body_mass_kg,
            com_distance_m: plane.com_distance_m(),
            ball_radius_m: plane.ball_radius_m,
            ball_mass_kg: plane.ball_mass_kg,
            ball_inertia_kg_m2: plane.ball_inertia_kg_m2,
            lever_m: handle_height_above_floor_m,
            torque_limit_n_m: plane.torque_limit_n_m,
        }
    }

    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), FieldError> {
        positive("gravity_moment_n_m", self.gravity_moment_n_m)?;
        positive("body_mass_kg", self.body_mass_kg)?;
        positive("com_distance_m", self.com_distance_m)?;
        positive("ball_radius_m", self.ball_radius_m)?;
        positive("ball_mass_kg", self.ball_mass_kg)?;
        positive("ball_inertia_kg_m2", self.ball_inertia_kg_m2)?;
        positive("lever_m", self.lever_m)?;
        positive("torque_limit_n_m", self.torque_limit_n_m)
    }

    /// `J(ψ) = m (r + l cos ψ) + m_b r + I_b / r`: the robot's forward momentum moment about
    /// the floor contact per unit speed, kg·m.
    pub fn inertia_moment_kg_m(&self, lean_rad: f64) -> f64 {
        let r = self.ball_radius_m;
        self.body_mass_kg * (r + self.com_distance_m * lean_rad.cos())
            + self.ball_mass_kg * r
            + self.ball_inertia_kg_m2 / r
    }

    /// The robot's own inertia in the push's units, `J(0) / h`, kg: the mass a chair would have
    /// to have to need the same lean per m/s² as the robot itself (CMU ballbot ≈ 98 kg).
    pub fn robot_equivalent_mass_kg(&self) -> f64 {
        self.inertia_moment_kg_m(0.0) / self.lever_m
    }

    /// Total horizontal hand force at CoM lean ψ while the ball accelerates at `a`,
    /// `F = (m g l sin ψ − J(ψ) a) / h`, N.
    pub fn hand_force_n(&self, lean_rad: f64, accel_m_s2: f64) -> f64 {
        (self.gravity_moment_n_m * lean_rad.sin() - self.inertia_moment_kg_m(lean_rad) * accel_m_s2)
            / self.lever_m
    }

    /// The CoM lean that pushes with total force `F` while accelerating at `a`: the root of
    /// `m g l sin ψ − J(ψ) a = F h` (fixed-point iteration; the cos ψ term is a 0.5 % correction
    /// at 0.1 rad), rad. Saturates at ±60°; 0 for non-finite input.
    pub fn lean_for_rad(&self, force_n: f64, accel_m_s2: f64) -> f64 {
        if !(force_n.is_finite() && accel_m_s2.is_finite()) {
            return 0.0;
        }
        let mut psi = 0.0_f64;
        for _ in 0..6 {
            let s = (force_n * self.lever_m + self.inertia_moment_kg_m(psi) * accel_m_s2)
                / self.gravity_moment_n_m;
            psi = s.clamp(-0.866, 0.866).asin();
        }
        psi
    }

    /// The linearized map at the upright: `ψ ≈ (h F + J(0) a) / (m g l)`; returns
    /// `(∂ψ/∂F in rad/N, ∂ψ/∂a in rad/(m/s²))`.
    pub fn lean_sensitivities(&self) -> (f64, f64) {
        (
            self.lever_m / self.gravity_moment_n_m,
            self.inertia_moment_kg_m(0.0) / self.gravity_moment_n_m,
        )
    }

    /// Drive torque on the ball that holds the motion: `τ = I_b a / r + r (F + (m + m_b) a)`,
    /// N·m.
    pub fn drive_torque_n_m(&self, force_n: f64, accel_m_s2: f64) -> f64 {
        let r = self.ball_radius_m;
        self.ball_inertia_kg_m2 * accel_m_s2 / r
            + r * (force_n + (self.body_mass_kg + self.ball_mass_kg) * accel_m_s2)
    }
}

/// What the balance envelope is computed for: the robot's limits and the load it pushes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvelopeInput {
    /// Largest CoM lean the pushing controller may command, rad.
    pub lean_limit_rad: f64,
    /// Largest lean rate the pushing controller may command, rad/s.
    pub lean_rate_limit_rad_s: f64,
    /// Largest ball-velocity command of the balancer's outer loop, m/s.
    pub ball_speed_limit_m_s: f64,
    /// Mass the hands accelerate with the robot, kg (0 without a chair).
    pub load_mass_kg: f64,
    /// Resistance force of the load that does not grow with speed (Coulomb rolling
    /// resistance, c_rr m g), N.
    pub load_coulomb_n: f64,
    /// Resistance of the load per m/s (viscous bearings), N·s/m.
    pub load_viscous_n_s_per_m: f64,
    /// Distance from the ball centre to the point the chair turns about (rear axle), m (0
    /// without a chair): turning at ω swings the ball sideways at `s ω`.
    pub turn_radius_m: f64,
}

/// Speeds and accelerations the balancer and the drive can hold (see
/// [`LeanForceModel::envelope`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BalanceEnvelope {
    /// Largest forward acceleration from rest, m/s² (0 if the load cannot be moved at all).
    pub max_accel_m_s2: f64,
    /// Largest ball speed that leaves the balancer room to change the lean at its rate limit,
    /// m/s.
    pub max_ball_speed_m_s: f64,
    /// Largest speed the lean limit can push the load at, m/s (infinite without viscous load).
    pub max_push_speed_m_s: f64,
    /// Largest forward speed of the command: the smaller of the two above, m/s.
    pub max_speed_m_s: f64,
    /// Largest yaw rate at which the ball, swinging about the turn centre, stays within
    /// `max_ball_speed_m_s` while standing (infinite with `turn_radius_m` = 0), rad/s.
    pub max_yaw_rate_rad_s: f64,
    /// The drive torque the largest acceleration needs at the largest lean, N·m.
    pub drive_torque_at_max_accel_n_m: f64,
}

/// Why a command limit is outside the envelope.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field} = {value} is outside the balance envelope ({limit:.3}): {reason}")]
pub struct EnvelopeError {
    /// Which limit.
    pub field: &'static str,
    /// The requested value.
    pub value: f64,
    /// The envelope's bound.
    pub limit: f64,
    /// Why the envelope stops there.
    pub reason: String,
}

impl LeanForceModel {
    /// The balance envelope for `input`:
    /// - acceleration: at the lean limit with the load at rest,
    ///   `m g l sin ψ_max = h (F_c + M a) + J(ψ_max) a`, so `a_max = (m g l sin ψ_max − h F_c) / (J(ψ_max) + h M)`, and the drive
    ///   must supply the torque for it (checked: if it cannot, a_max is reduced to what it can);
    /// - ball speed: changing the CoM lean at rate ψ̇ needs the ball to move relative to the CoM
    ///   at `l ψ̇`; with the balancer's ball-speed command limited to v_b, the robot can travel at
    ///   most `v_b − l ψ̇_max` and still brake or recover;
    /// - push speed: the viscous and Coulomb load at speed v must stay within the lean limit,
    ///   `h (F_c + σ v) ≤ m g l sin ψ_max`;
    /// - yaw rate: standing behind the turn centre at distance s, the ball swings at `s ω`.
    pub fn envelope(&self, input: &EnvelopeInput) -> BalanceEnvelope {
        let s_max = input.lean_limit_rad.sin();
        let j = self.inertia_moment_kg_m(input.lean_limit_rad);
        let h = self.lever_m;
        let push_moment = self.gravity_moment_n_m * s_max - h * input.load_coulomb_n;
        let mut a_max = (push_moment / (j + h * input.load_mass_kg)).max(0.0);
        let load_force = |a: f64| input.load_coulomb_n + input.load_mass_kg * a;
        let mut torque = self.drive_torque_n_m(load_force(a_max), a_max);
        if torque > self.torque_limit_n_m {
            // τ is affine in a: τ(a) = τ(0) + a dτ/da
            let t0 = self.drive_torque_n_m(load_force(0.0), 0.0);
            let slope = self.drive_torque_n_m(load_force(1.0), 1.0) - t0;
            a_max = ((self.torque_limit_n_m - t0) / slope).clamp(0.0, a_max);
            torque = self.drive_torque_n_m(load_force(a_max), a_max);
        }
        let max_ball_speed_m_s = (input.ball_speed_limit_m_s
            - self.com_distance_m * input.lean_rate_limit_rad_s)
            .max(0.0);
        let max_push_speed_m_s = if input.load_viscous_n_s_per_m > 0.0 {
            (push_moment / h / input.load_viscous_n_s_per_m).max(0.0)
        } else if push_moment > 0.0 {
            f64::INFINITY
        } else {
            0.0
        };
        let max_yaw_rate_rad_s = if input.turn_radius_m > 0.0 {
            max_ball_speed_m_s / input.turn_radius_m
        } else {
            f64::INFINITY
        };
        BalanceEnvelope {
            max_accel_m_s2: a_max,
            max_ball_speed_m_s,
            max_push_speed_m_s,
            max_speed_m_s: max_ball_speed_m_s.min(max_push_speed_m_s),
            max_yaw_rate_rad_s,
            drive_torque_at_max_accel_n_m: torque,
        }
    }
}

/// Tolerance of [`BalanceEnvelope::check`]'s ball-speed comparison, m/s.
const BOUND_ROUNDING_M_S: f64 = 1e-9;

impl BalanceEnvelope {
    /// Checks a command's speed, yaw-rate and acceleration limits against the envelope; the
    /// error names the limit and says which bound it crossed. The ball of a robot driving at v
    /// while the chair turns at ω moves at `√(v² + (s ω)²)`, so speed and yaw rate are checked
    /// together against the ball-speed bound.
    pub fn check(
        &self,
        max_speed_m_s: f64,
        max_yaw_rate_rad_s: f64,
        max_accel_m_s2: f64,
        turn_radius_m: f64,
    ) -> Result<(), EnvelopeError> {
        if max_speed_m_s > self.max_push_speed_m_s {
            return Err(EnvelopeError {
                field: "max_speed_m_s",
                value: max_speed_m_s,
                limit: self.max_push_speed_m_s,
                reason: "the load's resistance at that speed needs more than the lean limit".into(),
            });
        }
        let swing = turn_radius_m * max_yaw_rate_rad_s;
        let ball = max_speed_m_s.hypot(swing);
        // limits computed to lie on the bound (`√(v_b² − (s ω)²)`) come back from `hypot`
        // a few ulps above it; 1 nm/s is far below anything the drive resolves
        if ball > self.max_ball_speed_m_s + BOUND_ROUNDING_M_S {
            let (field, value, limit) = if swing > 0.0 && max_speed_m_s < self.max_ball_speed_m_s {
                (
                    "max_yaw_rate_rad_s",
                    max_yaw_rate_rad_s,
                    (self.max_ball_speed_m_s.powi(2) - max_speed_m_s.powi(2)).sqrt()
                        / turn_radius_m,
                )
            } else {
                ("max_speed_m_s", max_speed_m_s, self.max_ball_speed_m_s)
            };
            return Err(EnvelopeError {
                field,
                value,
                limit,
                reason: format!(
                    "the ball would move at {ball:.3} m/s, leaving the balancer less than the \
                     l·ψ̇ it needs under its ball-speed limit to change the lean"
                ),
            });
        }
        if max_accel_m_s2 > self.max_accel_m_s2 {
            return Err(EnvelopeError {
                field: "max_accel_m_s2",
                value: max_accel_m_s2,
                limit: self.max_accel_m_s2,
                reason: "robot and load accelerated together need more than the lean limit (or \
                         the drive torque)"
                    .into(),
            });
        }
        Ok(())
    }
}
