//! Ballbot balancing dynamics (paper Sec. II; derivation in `docs/ballbot-dynamics.md`).
//!
//! Two decoupled planar ball–body systems (Nagarajan, Kantor & Hollis) plus body yaw. In each
//! plane the coordinates are `θ`, the ball's rotation relative to the body, and `φ`, the body
//! lean from vertical; the ball's absolute rotation is `α = θ + φ` and its centre moves by
//! `x = r α` (rolling without slip). The drive torque acts between body and ball, so the
//! generalized force is `[τ, 0]` in `(θ, φ)`:
//! ```text
//!  M(φ) q̈ + C(φ, φ̇) + G(φ) = [τ − τ_fric(θ̇), 0] + Q_ext
//! ```
//! Plane "x" (sagittal): lean toward +x, rotation about +y. Plane "y" (frontal): lean toward
//! +y, rotation about −x. The body CoM may sit off the body axis (arms moved): `δ` is its
//! angle from the body axis, so the CoM lean is `φ + δ`.

use nalgebra::{Matrix2, Vector2};

use crate::error::FieldError;
use crate::validate::{finite, non_negative, positive};

/// Parameters of one planar ball–body system.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarBallbotParams {
    /// Ball radius r, m (CMU ballbot 0.105838).
    pub ball_radius_m: f64,
    /// Ball mass, kg (2.72).
    pub ball_mass_kg: f64,
    /// Ball inertia about its centre, kg·m².
    pub ball_inertia_kg_m2: f64,
    /// Mass of everything above the ball (body and arms), kg.
    pub body_mass_kg: f64,
    /// CoM of the body above the ball centre along the body axis, m (≈0.7 upright).
    pub com_height_m: f64,
    /// CoM offset from the body axis within this plane (toward the lean direction), m.
    pub com_offset_m: f64,
    /// Body inertia about its CoM, about the axis normal to this plane, kg·m².
    pub body_inertia_kg_m2: f64,
    /// Viscous friction of the drive on θ̇, N·m·s/rad.
    pub drive_viscous_n_m_s_per_rad: f64,
    /// Coulomb friction of the drive, N·m (smoothed with tanh(θ̇/ε)).
    pub drive_coulomb_n_m: f64,
    /// Smoothing rate ε of the Coulomb friction, rad/s.
    pub coulomb_smoothing_rad_s: f64,
    /// Drive torque limit |τ| ≤ this, N·m.
    pub torque_limit_n_m: f64,
    /// Gravity, m/s².
    pub gravity_m_s2: f64,
}

impl PlanarBallbotParams {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), FieldError> {
        positive("ball_radius_m", self.ball_radius_m)?;
        positive("ball_mass_kg", self.ball_mass_kg)?;
        positive("ball_inertia_kg_m2", self.ball_inertia_kg_m2)?;
        positive("body_mass_kg", self.body_mass_kg)?;
        positive("com_height_m", self.com_height_m)?;
        finite("com_offset_m", self.com_offset_m)?;
        positive("body_inertia_kg_m2", self.body_inertia_kg_m2)?;
        non_negative(
            "drive_viscous_n_m_s_per_rad",
            self.drive_viscous_n_m_s_per_rad,
        )?;
        non_negative("drive_coulomb_n_m", self.drive_coulomb_n_m)?;
        positive("coulomb_smoothing_rad_s", self.coulomb_smoothing_rad_s)?;
        positive("torque_limit_n_m", self.torque_limit_n_m)?;
        positive("gravity_m_s2", self.gravity_m_s2)
    }

    /// Distance of the body CoM from the ball centre, m.
    pub fn com_distance_m(&self) -> f64 {
        self.com_height_m.hypot(self.com_offset_m)
    }

    /// Angle δ of the CoM from the body axis, rad.
    pub fn com_angle_rad(&self) -> f64 {
        self.com_offset_m.atan2(self.com_height_m)
    }

    /// `a = I_ball + (m_ball + m_body) r²`: inertia of the rolling ball and the carried mass.
    fn a(&self) -> f64 {
        self.ball_inertia_kg_m2
            + (self.ball_mass_kg + self.body_mass_kg) * self.ball_radius_m.powi(2)
    }
    /// `b = m_body r l`.
    fn b(&self) -> f64 {
        self.body_mass_kg * self.ball_radius_m * self.com_distance_m()
    }
    /// `c = I_body + m_body l²`.
    fn c(&self) -> f64 {
        self.body_inertia_kg_m2 + self.body_mass_kg * self.com_distance_m().powi(2)
    }

    /// The open-loop unstable pole of the frictionless system linearized at the upright
    /// (CoM over the ball) with the drive free (τ = 0): `λ = √(m g l a / (a c − b²))`, 1/s.
    pub fn unstable_pole_analytic(&self) -> f64 {
        let (a, b, c) = (self.a(), self.b(), self.c());
        (self.body_mass_kg * self.gravity_m_s2 * self.com_distance_m() * a / (a * c - b * b)).sqrt()
    }

    /// The body's lean response linearized at the upright, frictionless, from `M q̈ = [τ, m g l ψ]`
    /// in `(θ, φ)` (M⁻¹'s second row; docs/ballbot-dynamics.md "Lean response"):
    /// `φ̈ = k_g ψ − k_τ τ` with `k_g = a m g l/(a c − b²)` (1/s², the square of
    /// [`PlanarBallbotParams::unstable_pole_analytic`]) and `k_τ = (a + b)/(a c − b²)`
    /// (rad/s² per N·m). Returns `(k_g, k_τ)`.
    pub fn linear_lean_response(&self) -> (f64, f64) {
        let (a, b, c) = (self.a(), self.b(), self.c());
        let det = a * c - b * b;
        let mgl = self.body_mass_kg * self.gravity_m_s2 * self.com_distance_m();
        (a * mgl / det, (a + b) / det)
    }

    /// The CoM lean that makes the ball accelerate at `accel_m_s2` at steady state (inverse of
    /// [`PlanarBallbotParams::ball_accel_for_constant_lean_m_s2`], by fixed-point iteration on
    /// `sin ψ = ẍ (a + b cos ψ) / (r m g l)`), rad. Saturates at ±60°.
    pub fn lean_for_ball_accel_rad(&self, accel_m_s2: f64) -> f64 {
        if !accel_m_s2.is_finite() {
            return 0.0;
        }
        let (a, b) = (self.a(), self.b());
        let k = self.ball_radius_m * self.body_mass_kg * self.gravity_m_s2 * self.com_distance_m();
        let mut psi = 0.0_f64;
        for _ in 0..8 {
            let s = (accel_m_s2 * (a + b * psi.cos()) / k).clamp(-0.866, 0.866);
            psi = s.asin();
        }
        psi
    }

    /// Ball-centre acceleration that holds a constant CoM lean `ψ` (φ̇ = φ̈ = 0):
    /// `ẍ = r m g l sin ψ / (a + b cos ψ)`, m/s².
    pub fn ball_accel_for_constant_lean_m_s2(&self, com_lean_rad: f64) -> f64 {
        let (a, b) = (self.a(), self.b());
        let mgl = self.body_mass_kg * self.gravity_m_s2 * self.com_distance_m();
        self.ball_radius_m * mgl * com_lean_rad.sin() / (a + b * com_lean_rad.cos())
    }
}

/// State of one plane.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlanarBallbotState {
    /// Ball rotation relative to the body, θ, rad.
    pub ball_rel_rad: f64,
    /// Body lean from vertical, φ, rad.
    pub lean_rad: f64,
    /// θ̇, rad/s.
    pub ball_rel_rate_rad_s: f64,
    /// φ̇, rad/s.
    pub lean_rate_rad_s: f64,
}

impl PlanarBallbotState {
    /// Ball-centre position along this plane's axis, m: `r (θ + φ)`.
    pub fn ball_position_m(&self, p: &PlanarBallbotParams) -> f64 {
        p.ball_radius_m * (self.ball_rel_rad + self.lean_rad)
    }
    /// Ball-centre velocity, m/s.
    pub fn ball_velocity_m_s(&self, p: &PlanarBallbotParams) -> f64 {
        p.ball_radius_m * (self.ball_rel_rate_rad_s + self.lean_rate_rad_s)
    }
}

/// An external force on the body in this plane, applied at a body-fixed point.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyForce {
    /// Horizontal component (along the plane's axis, world-aligned), N.
    pub horizontal_n: f64,
    /// Vertical component (up), N.
    pub vertical_n: f64,
    /// Point: distance along the body axis above the ball centre, m.
    pub height_m: f64,
    /// Point: offset from the body axis toward +lean, m.
    pub offset_m: f64,
}

/// Generalized accelerations and the quantities a test or a logger needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarAccel {
    /// θ̈, rad/s².
    pub ball_rel_rad_s2: f64,
    /// φ̈, rad/s².
    pub lean_rad_s2: f64,
    /// The drive torque actually applied after saturation, N·m.
    pub applied_torque_n_m: f64,
}

impl PlanarBallbotParams {
    /// Mass matrix in `(θ, φ)`.
    pub fn mass_matrix(&self, lean_rad: f64) -> Matrix2<f64> {
        // In (α, φ): [[a, b cosψ], [b cosψ, c]]; with α = θ + φ: M_θ = Tᵀ M_α T, T = [[1,1],[0,1]].
        let (a, b, c) = (self.a(), self.b(), self.c());
        let bc = b * (lean_rad + self.com_angle_rad()).cos();
        Matrix2::new(a, a + bc, a + bc, a + 2.0 * bc + c)
    }

    /// Total mechanical energy T + V, J (V = 0 with the CoM at the ball-centre height).
    pub fn energy_j(&self, s: &PlanarBallbotState) -> f64 {
        let q̇ = Vector2::new(s.ball_rel_rate_rad_s, s.lean_rate_rad_s);
        let t = 0.5 * q̇.dot(&(self.mass_matrix(s.lean_rad) * q̇));
        let v = self.body_mass_kg
            * self.gravity_m_s2
            * self.com_distance_m()
            * (s.lean_rad + self.com_angle_rad()).cos();
        t + v
    }

    /// Forward dynamics with drive torque `torque_n_m` (saturated at the limit) and an
    /// external body force.
    pub fn acceleration(
        &self,
        s: &PlanarBallbotState,
        torque_n_m: f64,
        ext: &BodyForce,
    ) -> PlanarAccel {
        let (a, b, c) = (self.a(), self.b(), self.c());
        let psi = s.lean_rad + self.com_angle_rad();
        let (sp, cp) = psi.sin_cos();
        let (sl, cl) = s.lean_rad.sin_cos();
        let tau = if torque_n_m.is_nan() {
            0.0
        } else {
            torque_n_m.clamp(-self.torque_limit_n_m, self.torque_limit_n_m)
        };
        let fric = self.drive_viscous_n_m_s_per_rad * s.ball_rel_rate_rad_s
            + self.drive_coulomb_n_m
                * (s.ball_rel_rate_rad_s / self.coulomb_smoothing_rad_s).tanh();
        let drive = tau - fric;
        // Equations in (α, φ):
        //  a α̈ + b cosψ φ̈ − b sinψ φ̇² = drive + F_x r
        //  b cosψ α̈ + c φ̈ − m g l sinψ = −drive + F_x (h cosφ − e sinφ) − F_z (h sinφ + e cosφ)
        let q_alpha =
            drive + ext.horizontal_n * self.ball_radius_m + b * sp * s.lean_rate_rad_s.powi(2);
        let q_phi = -drive
            + self.body_mass_kg * self.gravity_m_s2 * self.com_distance_m() * sp
            + ext.horizontal_n * (ext.height_m * cl - ext.offset_m * sl)
            - ext.vertical_n * (ext.height_m * sl + ext.offset_m * cl);
        let m12 = b * cp;
        let det = a * c - m12 * m12;
        let alpha_dd = (c * q_alpha - m12 * q_phi) / det;
        let phi_dd = (a * q_phi - m12 * q_alpha) / det;
        PlanarAccel {
            ball_rel_rad_s2: alpha_dd - phi_dd,
            lean_rad_s2: phi_dd,
            applied_torque_n_m: tau,
        }
    }

    /// One RK4 step with the torque and the external force held over the step.
    pub fn step_rk4(
        &self,
        s: &PlanarBallbotState,
        torque_n_m: f64,
        ext: &BodyForce,
        dt_s: f64,
    ) -> PlanarBallbotState {
        let f = |st: &PlanarBallbotState| {
            let acc = self.acceleration(st, torque_n_m, ext);
            [
                st.ball_rel_rate_rad_s,
                st.lean_rate_rad_s,
                acc.ball_rel_rad_s2,
                acc.lean_rad_s2,
            ]
        };
        let add = |st: &PlanarBallbotState, k: &[f64; 4], h: f64| PlanarBallbotState {
            ball_rel_rad: st.ball_rel_rad + h * k[0],
            lean_rad: st.lean_rad + h * k[1],
            ball_rel_rate_rad_s: st.ball_rel_rate_rad_s + h * k[2],
            lean_rate_rad_s: st.lean_rate_rad_s + h * k[3],
        };
        let k1 = f(s);
        let k2 = f(&add(s, &k1, 0.5 * dt_s));
        let k3 = f(&add(s, &k2, 0.5 * dt_s));
        let k4 = f(&add(s, &k3, dt_s));
        let mut k = [0.0; 4];
        for i in 0..4 {
            k[i] = (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) / 6.0;
        }
        add(s, &k, dt_s)
    }
}

/// Body yaw: `I_zz ψ̈ = τ_yaw − b ψ̇ − τ_c tanh(ψ̇/ε)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct YawParams {
    /// Yaw inertia of body and arms about the vertical through the ball centre, kg·m².
    pub inertia_kg_m2: f64,
    /// Viscous friction, N·m·s/rad.
    pub viscous_n_m_s_per_rad: f64,
    /// Coulomb friction, N·m.
    pub coulomb_n_m: f64,
    /// Coulomb smoothing rate ε, rad/s.
    pub coulomb_smoothing_rad_s: f64,
    /// Yaw drive torque limit, N·m.
    pub torque_limit_n_m: f64,
}

/// State of the yaw axis.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct YawState {
    /// Body yaw ψ in {I}, rad.
    pub yaw_rad: f64,
    /// ψ̇, rad/s.
    pub yaw_rate_rad_s: f64,
}

impl YawParams {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), FieldError> {
        positive("inertia_kg_m2", self.inertia_kg_m2)?;
        non_negative("viscous_n_m_s_per_rad", self.viscous_n_m_s_per_rad)?;
        non_negative("coulomb_n_m", self.coulomb_n_m)?;
        positive("coulomb_smoothing_rad_s", self.coulomb_smoothing_rad_s)?;
        positive("torque_limit_n_m", self.torque_limit_n_m)
    }

    /// ψ̈ for a commanded torque (saturated; NaN → 0) plus an external yaw moment.
    pub fn acceleration(&self, s: &YawState, torque_n_m: f64, ext_moment_n_m: f64) -> f64 {
        let tau = if torque_n_m.is_nan() {
            0.0
        } else {
            torque_n_m.clamp(-self.torque_limit_n_m, self.torque_limit_n_m)
        };
        (tau + ext_moment_n_m
            - self.viscous_n_m_s_per_rad * s.yaw_rate_rad_s
            - self.coulomb_n_m * (s.yaw_rate_rad_s / self.coulomb_smoothing_rad_s).tanh())
            / self.inertia_kg_m2
    }

    /// One RK4 step with inputs held over the step.
    pub fn step_rk4(
        &self,
        s: &YawState,
        torque_n_m: f64,
        ext_moment_n_m: f64,
        dt_s: f64,
    ) -> YawState {
        let f = |st: &YawState| {
            [
                st.yaw_rate_rad_s,
                self.acceleration(st, torque_n_m, ext_moment_n_m),
            ]
        };
        let add = |st: &YawState, k: &[f64; 2], h: f64| YawState {
            yaw_rad: st.yaw_rad + h * k[0],
            yaw_rate_rad_s: st.yaw_rate_rad_s + h * k[1],
        };
        let k1 = f(s);
        let k2 = f(&add(s, &k1, 0.5 * dt_s));
        let k3 = f(&add(s, &k2, 0.5 * dt_s));
        let k4 = f(&add(s, &k3, dt_s));
        let k = [
            (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]) / 6.0,
            (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]) / 6.0,
        ];
        add(s, &k, dt_s)
    }
}
