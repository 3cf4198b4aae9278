//! Planar nonholonomic wheelchair model (paper Sec. III-A, corrected; derivation in
//! `docs/wheelchair-dynamics.md`).
//!
//! Frame {W}: origin at the midpoint of the two rear (fixed) wheels, x forward along the
//! heading, y to the left, z up. Generalized speeds `q̇_w = [v, ω]`: forward speed of the
//! axle midpoint (m/s) and yaw rate (rad/s). The rear wheels forbid lateral motion of the
//! axle midpoint. The handles are behind the axle at `(−d, ±l_h/2)`.
//!
//! Body-frame dynamics (Kane's method):
//! ```text
//!  M q̈ + C(q̇) q̇ + N_w(q̇) + R(q̇) = Γ_w
//!  M = [[m, −m p_y], [−m p_y, I_c + m(p_x²+p_y²)]]          (Eq. 8, corrected: no θ)
//!  C(q̇) q̇ = [−m p_x ω², m p_x v ω]                          (Eq. 8, corrected)
//!  N_w = [2σ v, σ l_w²/2 ω],  σ = μ m g / 4                   (Eq. 10, corrected)
//! ```
//! `R` is the Coulomb rolling resistance at the four wheel contacts (not in the paper;
//! present in the truth model so that a controller using the paper's viscous-only model is
//! honestly mismatched).

use nalgebra::{Matrix2, SMatrix, SVector, Vector2};
use serde::{Deserialize, Serialize};

use crate::error::{FieldError, ModelError};
use crate::validate::{finite, non_negative, positive};

/// The largest rolling-resistance coefficient a wheelchair model accepts: 0.2 is a wheel in soft
/// sand's (a manual chair on hard floors 0.005–0.015, on carpet up to ≈ 0.05).
pub const MAX_ROLLING_RESISTANCE_COEFF: f64 = 0.2;

/// A wheelchair preset as stored in `config/wheelchair/*.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelchairConfig {
    /// Short name, e.g. `occupied`.
    pub name: String,
    /// One line on what this preset stands for.
    pub description: String,
    /// Mass properties of the whole system (chair, load, passenger).
    pub mass: WheelchairMass,
    /// Geometry of wheels and handles.
    pub geometry: WheelchairGeometry,
    /// Friction parameters.
    pub friction: WheelchairFriction,
}

/// Mass properties of the wheelchair system, including load and passenger.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelchairMass {
    /// Total mass m_w, kg. Typical 11–150 (empty chair to heavy passenger).
    pub total_mass_kg: f64,
    /// CoM x in {W} (forward of the rear axle), m. Must lie between the rear axle and the casters.
    pub com_x_m: f64,
    /// CoM y in {W} (left of the axle midpoint), m. Must lie between the wheels.
    pub com_y_m: f64,
    /// Yaw inertia about the CoM, kg·m². Typical 1–8.
    pub yaw_inertia_com_kg_m2: f64,
}

impl WheelchairMass {
    /// The chair with a payload (a seated person, luggage) of `payload_kg` whose CoM sits at
    /// `at_m` = (x, y) in {W}, m, and whose own yaw inertia about its CoM is
    /// `own_yaw_inertia_per_kg_m2` per kilogram (a seated adult ≈ 0.02–0.03 m²): masses add, the
    /// CoM is the mass-weighted mean, the yaw inertias add about the loaded CoM by the
    /// parallel-axis theorem.
    pub fn with_payload(
        &self,
        payload_kg: f64,
        at_m: [f64; 2],
        own_yaw_inertia_per_kg_m2: f64,
    ) -> Self {
        let total = self.total_mass_kg + payload_kg;
        let com = |e: f64, p: f64| (self.total_mass_kg * e + payload_kg * p) / total;
        let (cx, cy) = (com(self.com_x_m, at_m[0]), com(self.com_y_m, at_m[1]));
        let d2 = |x: f64, y: f64| (x - cx).powi(2) + (y - cy).powi(2);
        Self {
            total_mass_kg: total,
            com_x_m: cx,
            com_y_m: cy,
            yaw_inertia_com_kg_m2: self.yaw_inertia_com_kg_m2
                + self.total_mass_kg * d2(self.com_x_m, self.com_y_m)
                + payload_kg * (own_yaw_inertia_per_kg_m2 + d2(at_m[0], at_m[1])),
        }
    }
}

/// Wheel and handle geometry, all in metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelchairGeometry {
    /// l_w: distance between the rear-wheel contact points, m. Typical 0.50–0.62.
    pub rear_track_m: f64,
    /// l_h: distance between the two push handles, m. Typical 0.38–0.48.
    pub handle_spacing_m: f64,
    /// d: how far the handles are behind the rear axle (along −x of {W}), m. Typical 0.05–0.25.
    pub handle_offset_m: f64,
    /// Height of the handles above the floor, m. ADA reference ≈ 0.915.
    pub handle_height_m: f64,
    /// Distance from the rear axle forward to the caster contact points, m. Typical 0.35–0.50.
    pub wheelbase_m: f64,
    /// Distance between the two caster contact points, m. Typical 0.40–0.55.
    pub caster_track_m: f64,
}

/// Friction parameters of the wheelchair.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelchairFriction {
    /// μ of Eq. 10: rear-wheel bearing viscous coefficient per newton of wheel load, s/m.
    /// The viscous coefficient of one rear wheel is σ = μ·m·g/4 (N·s/m).
    pub bearing_mu_s_per_m: f64,
    /// Coulomb rolling-resistance coefficient c_rr (dimensionless). 0.005–0.015 on hard floors.
    pub rolling_resistance_coeff: f64,
    /// Speed below which the Coulomb force is smoothed, m/s (force = c_rr N s/√(s²+ε²)). Typical 0.005–0.02.
    pub rolling_smoothing_m_s: f64,
}

impl WheelchairConfig {
    /// Checks every value; the error names the offending field.
    pub fn validate(&self) -> Result<(), FieldError> {
        let m = &self.mass;
        let g = &self.geometry;
        let f = &self.friction;
        positive("mass.total_mass_kg", m.total_mass_kg)?;
        positive("mass.yaw_inertia_com_kg_m2", m.yaw_inertia_com_kg_m2)?;
        finite("mass.com_x_m", m.com_x_m)?;
        finite("mass.com_y_m", m.com_y_m)?;
        positive("geometry.rear_track_m", g.rear_track_m)?;
        positive("geometry.handle_spacing_m", g.handle_spacing_m)?;
        finite("geometry.handle_offset_m", g.handle_offset_m)?;
        positive("geometry.handle_height_m", g.handle_height_m)?;
        positive("geometry.wheelbase_m", g.wheelbase_m)?;
        positive("geometry.caster_track_m", g.caster_track_m)?;
        non_negative("friction.bearing_mu_s_per_m", f.bearing_mu_s_per_m)?;
        non_negative(
            "friction.rolling_resistance_coeff",
            f.rolling_resistance_coeff,
        )?;
        positive("friction.rolling_smoothing_m_s", f.rolling_smoothing_m_s)?;
        if !(m.com_x_m > 0.0 && m.com_x_m < g.wheelbase_m) {
            return Err(FieldError::new(
                "mass.com_x_m",
                format!(
                    "CoM is outside the wheelbase: must be in (0, wheelbase_m = {}) m, got {}",
                    g.wheelbase_m, m.com_x_m
                ),
            ));
        }
        let half_track = 0.5 * g.rear_track_m.min(g.caster_track_m);
        if m.com_y_m.abs() >= half_track {
            return Err(FieldError::new(
                "mass.com_y_m",
                format!(
                    "CoM is outside the wheel track: |com_y_m| must be < {half_track} m, got {}",
                    m.com_y_m
                ),
            ));
        }
        if f.rolling_resistance_coeff > MAX_ROLLING_RESISTANCE_COEFF {
            return Err(FieldError::new(
                "friction.rolling_resistance_coeff",
                format!(
                    "{} is not a rolling-resistance coefficient (hard floors 0.005–0.015, carpet ≤ 0.05)",
                    f.rolling_resistance_coeff
                ),
            ));
        }
        Ok(())
    }

    /// Parses and validates a preset from TOML text; `path` is only used in messages.
    pub fn from_toml_str(text: &str, path: &std::path::Path) -> Result<Self, ModelError> {
        let cfg: Self = toml::from_str(text).map_err(|e| ModelError::Toml {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        cfg.validate().map_err(|error| ModelError::Invalid {
            path: path.to_path_buf(),
            error,
        })?;
        Ok(cfg)
    }

    /// Reads, parses and validates a preset file.
    pub fn load(path: &std::path::Path) -> Result<Self, ModelError> {
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml_str(&text, path)
    }
}

/// The identification parameters φ of Sec. III-B, linear in the dynamics:
/// `φ = [m, m·p_x, m·p_y, I_c + m(p_x²+p_y²), σ]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InertialParameters {
    /// m, kg.
    pub mass_kg: f64,
    /// m·p_x, kg·m.
    pub first_moment_x_kg_m: f64,
    /// m·p_y, kg·m.
    pub first_moment_y_kg_m: f64,
    /// I_O = I_c + m(p_x²+p_y²): yaw inertia about the axle midpoint, kg·m².
    pub yaw_inertia_axle_kg_m2: f64,
    /// σ: viscous coefficient of one rear-wheel bearing, N·s/m.
    pub bearing_viscous_n_s_per_m: f64,
}

impl InertialParameters {
    /// As the vector φ.
    pub fn to_vector(&self) -> SVector<f64, 5> {
        SVector::<f64, 5>::new(
            self.mass_kg,
            self.first_moment_x_kg_m,
            self.first_moment_y_kg_m,
            self.yaw_inertia_axle_kg_m2,
            self.bearing_viscous_n_s_per_m,
        )
    }

    /// From the vector φ (no check: see [`InertialParameters::is_physical`]).
    pub fn from_vector(phi: &SVector<f64, 5>) -> Self {
        Self {
            mass_kg: phi[0],
            first_moment_x_kg_m: phi[1],
            first_moment_y_kg_m: phi[2],
            yaw_inertia_axle_kg_m2: phi[3],
            bearing_viscous_n_s_per_m: phi[4],
        }
    }

    /// CoM (p_x, p_y) in {W}, m; `None` if the mass is not positive.
    pub fn com_m(&self) -> Option<(f64, f64)> {
        (self.mass_kg > 0.0).then(|| {
            (
                self.first_moment_x_kg_m / self.mass_kg,
                self.first_moment_y_kg_m / self.mass_kg,
            )
        })
    }

    /// Yaw inertia about the CoM, I_c = I_O − (m p_x)² + (m p_y)²)/m, kg·m².
    pub fn yaw_inertia_com_kg_m2(&self) -> Option<f64> {
        self.com_m()
            .map(|(px, py)| self.yaw_inertia_axle_kg_m2 - self.mass_kg * (px * px + py * py))
    }

    /// Bearing coefficient μ of Eq. 10 recovered from σ = μ m g / 4, s/m.
    pub fn bearing_mu_s_per_m(&self, gravity_m_s2: f64) -> Option<f64> {
        (self.mass_kg > 0.0)
            .then(|| 4.0 * self.bearing_viscous_n_s_per_m / (self.mass_kg * gravity_m_s2))
    }

    /// m > 0, I_c > 0 and σ ≥ 0: the parameters describe a real body.
    pub fn is_physical(&self) -> bool {
        self.to_vector().iter().all(|v| v.is_finite())
            && self.mass_kg > 0.0
            && self.yaw_inertia_com_kg_m2().is_some_and(|i| i > 0.0)
            && self.bearing_viscous_n_s_per_m >= 0.0
    }
}

/// Generalized speeds of the wheelchair, `q̇_w = [v, ω]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelchairSpeed {
    /// Forward speed of the rear-axle midpoint along x of {W}, m/s.
    pub forward_m_s: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate_rad_s: f64,
}

impl WheelchairSpeed {
    /// As `[v, ω]`.
    pub fn to_vector(self) -> Vector2<f64> {
        Vector2::new(self.forward_m_s, self.yaw_rate_rad_s)
    }
    /// From `[v, ω]`.
    pub fn from_vector(v: &Vector2<f64>) -> Self {
        Self {
            forward_m_s: v[0],
            yaw_rate_rad_s: v[1],
        }
    }
}

/// Full state of the wheelchair: pose of {W} in the world frame {I} and generalized speeds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelchairState {
    /// x of the axle midpoint in {I}, m.
    pub x_i_m: f64,
    /// y of the axle midpoint in {I}, m.
    pub y_i_m: f64,
    /// Heading θ of {W} in {I}, rad.
    pub heading_rad: f64,
    /// Generalized speeds.
    pub speed: WheelchairSpeed,
}

/// Forces the robot applies at the two handles, in frame {W}, plus a pure yaw moment.
/// Vertical force components do no work on the planar model and are not represented.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HandleWrench {
    /// Force at the left handle (−d, +l_h/2), frame {W}, N.
    pub left_force_w_n: Vector2<f64>,
    /// Force at the right handle (−d, −l_h/2), frame {W}, N.
    pub right_force_w_n: Vector2<f64>,
    /// Pure moment about z (e.g. from wrist torques), N·m.
    pub moment_n_m: f64,
}

/// Static normal loads on the four wheels, N: `[rear left, rear right, caster left, caster right]`.
pub type WheelLoads = [f64; 4];

/// The wheelchair model with its derived constants. Built once from a validated config.
#[derive(Debug, Clone, PartialEq)]
pub struct WheelchairModel {
    config: WheelchairConfig,
    gravity_m_s2: f64,
    params: InertialParameters,
    loads_n: WheelLoads,
}

/// Contact points of the wheels in {W}: `[rear left, rear right, caster left, caster right]`.
fn wheel_points_w(g: &WheelchairGeometry) -> [Vector2<f64>; 4] {
    [
        Vector2::new(0.0, 0.5 * g.rear_track_m),
        Vector2::new(0.0, -0.5 * g.rear_track_m),
        Vector2::new(g.wheelbase_m, 0.5 * g.caster_track_m),
        Vector2::new(g.wheelbase_m, -0.5 * g.caster_track_m),
    ]
}

/// z-component of the planar cross product r × f.
fn cross2(r: &Vector2<f64>, f: &Vector2<f64>) -> f64 {
    r.x * f.y - r.y * f.x
}

impl WheelchairModel {
    /// Builds the model; fails if the config is invalid or gravity is not positive.
    pub fn new(config: WheelchairConfig, gravity_m_s2: f64) -> Result<Self, ModelError> {
        config.validate().map_err(ModelError::in_memory)?;
        positive("gravity_m_s2", gravity_m_s2).map_err(ModelError::in_memory)?;
        let m = config.mass;
        let params = InertialParameters {
            mass_kg: m.total_mass_kg,
            first_moment_x_kg_m: m.total_mass_kg * m.com_x_m,
            first_moment_y_kg_m: m.total_mass_kg * m.com_y_m,
            yaw_inertia_axle_kg_m2: m.yaw_inertia_com_kg_m2
                + m.total_mass_kg * (m.com_x_m * m.com_x_m + m.com_y_m * m.com_y_m),
            // Eq. 10 with N = m g / 4 per wheel (the paper's even-load assumption).
            bearing_viscous_n_s_per_m: config.friction.bearing_mu_s_per_m
                * m.total_mass_kg
                * gravity_m_s2
                / 4.0,
        };
        let loads_n = static_wheel_loads(&config, gravity_m_s2);
        Ok(Self {
            config,
            gravity_m_s2,
            params,
            loads_n,
        })
    }

    /// The validated configuration.
    pub fn config(&self) -> &WheelchairConfig {
        &self.config
    }

    /// Gravity used for loads and friction, m/s².
    pub fn gravity_m_s2(&self) -> f64 {
        self.gravity_m_s2
    }

    /// The true identification parameters φ.
    pub fn parameters(&self) -> InertialParameters {
        self.params
    }

    /// Static wheel loads, N (rear left, rear right, caster left, caster right).
    pub fn wheel_loads_n(&self) -> WheelLoads {
        self.loads_n
    }

    /// Mass matrix M_w (Eq. 8, corrected): independent of the heading.
    pub fn mass_matrix(&self) -> Matrix2<f64> {
        mass_matrix(&self.params)
    }

    /// Coriolis/centripetal generalized force C(q̇)q̇ = [−m p_x ω², m p_x v ω] (Eq. 8, corrected).
    pub fn coriolis(&self, speed: WheelchairSpeed) -> Vector2<f64> {
        coriolis(&self.params, speed)
    }

    /// Viscous bearing friction N_w(q̇) = [2σ v, σ l_w²/2 ω] (Eq. 10, corrected).
    pub fn viscous_friction(&self, speed: WheelchairSpeed) -> Vector2<f64> {
        viscous_friction(&self.params, self.config.geometry.rear_track_m, speed)
    }

    /// Coulomb rolling resistance at the four wheels as a generalized force (opposing motion).
    /// Rear wheels resist along their rolling direction (x of {W}); casters swivel, so they
    /// resist along their contact point's full planar velocity.
    pub fn rolling_resistance(&self, speed: WheelchairSpeed) -> Vector2<f64> {
        let f = &self.config.friction;
        let eps2 = f.rolling_smoothing_m_s * f.rolling_smoothing_m_s;
        let pts = wheel_points_w(&self.config.geometry);
        let mut generalized = Vector2::zeros();
        for (k, (r, load)) in pts.iter().zip(self.loads_n).enumerate() {
            // velocity of the contact point in {W}
            let s = Vector2::new(
                speed.forward_m_s - speed.yaw_rate_rad_s * r.y,
                speed.yaw_rate_rad_s * r.x,
            );
            let resisted = if k < 2 { Vector2::new(s.x, 0.0) } else { s };
            let scale = f.rolling_resistance_coeff * load / (resisted.norm_squared() + eps2).sqrt();
            // force opposes motion; generalized force of a point force: [f_x, r × f]
            let force = -scale * resisted;
            generalized += Vector2::new(force.x, cross2(r, &force));
        }
        // returned as a resistance (moved to the left-hand side like N_w)
        -generalized
    }

    /// Generalized input wrench Γ_w = [F_x, τ_z] from the handle forces (Eq. 9).
    pub fn generalized_wrench(&self, w: &HandleWrench) -> Vector2<f64> {
        let g = &self.config.geometry;
        let r_left = Vector2::new(-g.handle_offset_m, 0.5 * g.handle_spacing_m);
        let r_right = Vector2::new(-g.handle_offset_m, -0.5 * g.handle_spacing_m);
        Vector2::new(
            w.left_force_w_n.x + w.right_force_w_n.x,
            cross2(&r_left, &w.left_force_w_n)
                + cross2(&r_right, &w.right_force_w_n)
                + w.moment_n_m,
        )
    }

    /// Generalized accelerations q̈ = M⁻¹(Γ_w − C q̇ − N_w − R) of the truth model.
    pub fn acceleration(&self, speed: WheelchairSpeed, wrench_gen: &Vector2<f64>) -> Vector2<f64> {
        let rhs = wrench_gen
            - self.coriolis(speed)
            - self.viscous_friction(speed)
            - self.rolling_resistance(speed);
        solve_mass(&self.params, &rhs)
    }

    /// Kinetic energy ½ q̇ᵀ M q̇, J.
    pub fn kinetic_energy_j(&self, speed: WheelchairSpeed) -> f64 {
        let v = speed.to_vector();
        0.5 * v.dot(&(self.mass_matrix() * v))
    }

    /// Time derivative of the full state under a generalized wrench.
    pub fn derivative(
        &self,
        s: &WheelchairState,
        wrench_gen: &Vector2<f64>,
    ) -> WheelchairDerivative {
        let acc = self.acceleration(s.speed, wrench_gen);
        let (sin, cos) = s.heading_rad.sin_cos();
        WheelchairDerivative {
            x_rate_m_s: s.speed.forward_m_s * cos,
            y_rate_m_s: s.speed.forward_m_s * sin,
            heading_rate_rad_s: s.speed.yaw_rate_rad_s,
            forward_accel_m_s2: acc[0],
            yaw_accel_rad_s2: acc[1],
        }
    }

    /// One classical RK4 step of length `dt_s`. `wrench_at(τ, state)` gives the handle wrench
    /// at time offset τ ∈ [0, dt] within the step (hold it constant for a zero-order hold).
    pub fn step_rk4(
        &self,
        s: &WheelchairState,
        dt_s: f64,
        mut wrench_at: impl FnMut(f64, &WheelchairState) -> HandleWrench,
    ) -> WheelchairState {
        let mut eval = |tau: f64, st: &WheelchairState| {
            let w = wrench_at(tau, st);
            self.derivative(st, &self.generalized_wrench(&w))
        };
        let k1 = eval(0.0, s);
        let k2 = eval(0.5 * dt_s, &k1.advance(s, 0.5 * dt_s));
        let k3 = eval(0.5 * dt_s, &k2.advance(s, 0.5 * dt_s));
        let k4 = eval(dt_s, &k3.advance(s, dt_s));
        let mut out = *s;
        let c = dt_s / 6.0;
        out.x_i_m +=
            c * (k1.x_rate_m_s + 2.0 * k2.x_rate_m_s + 2.0 * k3.x_rate_m_s + k4.x_rate_m_s);
        out.y_i_m +=
            c * (k1.y_rate_m_s + 2.0 * k2.y_rate_m_s + 2.0 * k3.y_rate_m_s + k4.y_rate_m_s);
        out.heading_rad += c
            * (k1.heading_rate_rad_s
                + 2.0 * k2.heading_rate_rad_s
                + 2.0 * k3.heading_rate_rad_s
                + k4.heading_rate_rad_s);
        out.speed.forward_m_s += c
            * (k1.forward_accel_m_s2
                + 2.0 * k2.forward_accel_m_s2
                + 2.0 * k3.forward_accel_m_s2
                + k4.forward_accel_m_s2);
        out.speed.yaw_rate_rad_s += c
            * (k1.yaw_accel_rad_s2
                + 2.0 * k2.yaw_accel_rad_s2
                + 2.0 * k3.yaw_accel_rad_s2
                + k4.yaw_accel_rad_s2);
        out
    }

    /// Velocity of the axle midpoint in {I}, m/s: `v·[cos θ, sin θ]` (lateral component zero
    /// by construction of the generalized speeds).
    pub fn axle_velocity_i_m_s(s: &WheelchairState) -> Vector2<f64> {
        let (sin, cos) = s.heading_rad.sin_cos();
        Vector2::new(s.speed.forward_m_s * cos, s.speed.forward_m_s * sin)
    }
}

/// Time derivative of [`WheelchairState`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelchairDerivative {
    /// ẋ in {I}, m/s.
    pub x_rate_m_s: f64,
    /// ẏ in {I}, m/s.
    pub y_rate_m_s: f64,
    /// θ̇, rad/s.
    pub heading_rate_rad_s: f64,
    /// v̇, m/s².
    pub forward_accel_m_s2: f64,
    /// ω̇, rad/s².
    pub yaw_accel_rad_s2: f64,
}

impl WheelchairDerivative {
    fn advance(&self, s: &WheelchairState, h: f64) -> WheelchairState {
        WheelchairState {
            x_i_m: s.x_i_m + h * self.x_rate_m_s,
            y_i_m: s.y_i_m + h * self.y_rate_m_s,
            heading_rad: s.heading_rad + h * self.heading_rate_rad_s,
            speed: WheelchairSpeed {
                forward_m_s: s.speed.forward_m_s + h * self.forward_accel_m_s2,
                yaw_rate_rad_s: s.speed.yaw_rate_rad_s + h * self.yaw_accel_rad_s2,
            },
        }
    }
}

/// Static loads: a rigid chair on four wheels is statically indeterminate; we split the
/// weight front/rear by the lever rule on p_x and left/right by the lever rule on p_y within
/// each axle (documented assumption, `docs/wheelchair-dynamics.md`).
fn static_wheel_loads(cfg: &WheelchairConfig, gravity_m_s2: f64) -> WheelLoads {
    let m = &cfg.mass;
    let g = &cfg.geometry;
    let weight = m.total_mass_kg * gravity_m_s2;
    let front = weight * m.com_x_m / g.wheelbase_m;
    let rear = weight - front;
    [
        rear * (0.5 + m.com_y_m / g.rear_track_m),
        rear * (0.5 - m.com_y_m / g.rear_track_m),
        front * (0.5 + m.com_y_m / g.caster_track_m),
        front * (0.5 - m.com_y_m / g.caster_track_m),
    ]
}

/// M_w from φ.
pub fn mass_matrix(p: &InertialParameters) -> Matrix2<f64> {
    Matrix2::new(
        p.mass_kg,
        -p.first_moment_y_kg_m,
        -p.first_moment_y_kg_m,
        p.yaw_inertia_axle_kg_m2,
    )
}

/// C(q̇)q̇ from φ.
pub fn coriolis(p: &InertialParameters, s: WheelchairSpeed) -> Vector2<f64> {
    let w = s.yaw_rate_rad_s;
    Vector2::new(
        -p.first_moment_x_kg_m * w * w,
        p.first_moment_x_kg_m * s.forward_m_s * w,
    )
}

/// N_w(q̇) from φ and the rear track l_w.
pub fn viscous_friction(
    p: &InertialParameters,
    rear_track_m: f64,
    s: WheelchairSpeed,
) -> Vector2<f64> {
    let sigma = p.bearing_viscous_n_s_per_m;
    Vector2::new(
        2.0 * sigma * s.forward_m_s,
        0.5 * sigma * rear_track_m * rear_track_m * s.yaw_rate_rad_s,
    )
}

/// Solves M_w x = rhs in closed form (2×2; M_w is positive definite when φ is physical).
pub fn solve_mass(p: &InertialParameters, rhs: &Vector2<f64>) -> Vector2<f64> {
    let m = p.mass_kg;
    let b = -p.first_moment_y_kg_m;
    let i = p.yaw_inertia_axle_kg_m2;
    let det = m * i - b * b;
    Vector2::new(
        (i * rhs[0] - b * rhs[1]) / det,
        (m * rhs[1] - b * rhs[0]) / det,
    )
}

/// Regressor Y(q̇, q̈) ∈ R^{2×5} with `Y φ = M q̈ + C q̇ + N_w` (the identification model:
/// everything but the Coulomb rolling resistance), used by the EKF/RLS.
pub fn regressor(
    speed: WheelchairSpeed,
    accel: &Vector2<f64>,
    rear_track_m: f64,
) -> SMatrix<f64, 2, 5> {
    let v = speed.forward_m_s;
    let w = speed.yaw_rate_rad_s;
    let (dv, dw) = (accel[0], accel[1]);
    SMatrix::<f64, 2, 5>::from_row_slice(&[
        dv,
        -w * w,
        -dw,
        0.0,
        2.0 * v, //
        0.0,
        v * w,
        -dv,
        dw,
        0.5 * rear_track_m * rear_track_m * w,
    ])
}
