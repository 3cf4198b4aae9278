//! EKF for the wheelchair's kinematic state and inertial/friction parameters (Sec. III-B,
//! Eq. 11–12, corrected). Derivation in `docs/estimation.md` §2.
//!
//! State (Eq. 11): `x = [X, Y, θ, v, ω, φ₁…φ₅, φ_c]`, φ as [`crate::physical`], and
//! `φ_c = c_rr m` (kg) the Coulomb rolling resistance — our extension, off by default (then φ_c
//! stays 0 with zero variance: exactly the paper's model). Process model (Eq. 12 with the
//! missing `M⁻¹` restored, `docs/wheelchair-dynamics.md`):
//! ```text
//!  Ẋ = v cos θ,  Ẏ = v sin θ,  θ̇ = ω
//!  [v̇, ω̇] = M(φ)⁻¹ (Γ − C(φ, q̇) q̇ − N_w(φ, q̇) − N_c(φ_c, v))      (Eq. 12, corrected)
//!  N_c = [g φ_c tanh(v/ε), 0]     (Coulomb: c_rr × the normal force m g, all four wheels)
//!  φ̇ = 0, φ̇_c = 0  (random walks)
//! ```
//! discretized by the explicit midpoint rule (default) or explicit Euler over the tick, with
//! the wrench held at the interval average `½(Γ_{k−1} + Γ_k)` (first-order hold: holding Γ_k
//! alone shifts the input by half a tick, an apparent damping `m Ω² dt/2` on the oscillating
//! part of v), or at the caller's interval mean ([`WrenchSampling::IntervalMean`]).
//! The Jacobian `F = ∂x_{k+1}/∂x_k` is the exact derivative of that discrete map, using
//! `∂q̈/∂φ = −M⁻¹ Y(q̇, q̈)` (the regressor of `attendant_model::wheelchair::regressor`).
//! Measurement: a tracker sample `z = [X, Y, θ, v, ω]` (H = [I₅ 0]), θ residual wrapped,
//! rejected by a Mahalanobis gate `νᵀ S⁻¹ ν > innovation_gate`. While the mass 1σ is large the
//! φ rows of the gain may be scaled by `parameter_update_fraction` (a partial update; the
//! covariance by the Joseph form, exact for any gain). After every update φ is
//! projected onto the physical set ([`crate::physical::project`]).

use attendant_interface::ChairTracking;
use attendant_model::FieldError;
use attendant_model::validate::{non_negative, positive};
use attendant_model::wheelchair::{
    InertialParameters, WheelchairSpeed, coriolis, regressor, solve_mass, viscous_friction,
};
use nalgebra::{Matrix2, SMatrix, SVector, Vector2};
use serde::{Deserialize, Serialize};

pub use crate::chair::CoulombConfig;
use crate::chair::{
    ChairInput, InputLimits, TrackerNoise, TrackingCheck, WrenchCheck, WrenchSampling,
    check_tracking, check_wrench, interval_wrench, valid_dt,
};
use crate::error::EstimationError;
use crate::physical::{
    PAPER_INITIAL_PHI, ParameterEstimate, Phi, PhysicalBounds, ProjectionFlags, project,
    validate_initial_phi, validate_non_negative5, validate_std5, wrap_angle_rad,
};

/// Dimension of the EKF state.
pub const EKF_STATE_DIM: usize = 11;
/// Index of φ_c in the state.
pub const COULOMB_INDEX: usize = 10;
/// The EKF state `[X, Y, θ, v, ω, φ₁…φ₅, φ_c]`.
pub type EkfVector = SVector<f64, EKF_STATE_DIM>;
/// An 11 × 11 matrix (covariance, Jacobian).
pub type EkfMatrix = SMatrix<f64, EKF_STATE_DIM, EKF_STATE_DIM>;
type Vec5 = SVector<f64, 5>;
type Mat5 = SMatrix<f64, 5, 5>;

/// What the process model needs besides the state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProcessModel {
    /// l_w, m.
    pub rear_track_m: f64,
    /// g, m/s².
    pub gravity_m_s2: f64,
    /// ε of the Coulomb term, m/s.
    pub coulomb_smoothing_m_s: f64,
}

/// Discretization of the process model over one tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// `x⁺ = x + h f(x)`.
    Euler,
    /// Explicit midpoint (RK2): `x⁺ = x + h f(x + h/2 f(x))`. Second order.
    Midpoint,
}

/// Configuration of the [`WheelchairEkf`]. Process noises are continuous-time: the variance
/// added per tick is `q² dt`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelchairEkfConfig {
    /// l_w: rear track (distance between the rear-wheel contacts), m. Presets: 0.56.
    pub rear_track_m: f64,
    /// g for μ = 4σ/(m g), m/s². Default 9.80665.
    pub gravity_m_s2: f64,
    /// φ₀. Default the paper's [60, 0, 0, 30, 0.001].
    pub initial_parameters: [f64; 5],
    /// 1σ of φ₀ (units of each φ entry). Default [60, 15, 15, 30, 1].
    pub initial_parameter_std: [f64; 5],
    /// Physical set φ is projected onto.
    pub bounds: PhysicalBounds,
    /// Discretization. Default midpoint.
    pub integrator: Integrator,
    /// What the input wrench stands for. Default instantaneous (first-order hold).
    pub wrench_sampling: WrenchSampling,
    /// Tracker noise (measurement covariance R).
    pub tracker_noise: TrackerNoise,
    /// Position process noise, m/√s. Default 0.002.
    pub position_process_noise_m_per_sqrt_s: f64,
    /// Heading process noise, rad/√s. Default 0.002.
    pub heading_process_noise_rad_per_sqrt_s: f64,
    /// Unmodelled forward acceleration (slope, bumps), m/s per √s. Default 0.002.
    pub forward_process_noise_m_s_per_sqrt_s: f64,
    /// Unmodelled yaw acceleration, rad/s per √s. Default 0.004.
    pub yaw_rate_process_noise_rad_s_per_sqrt_s: f64,
    /// 1σ noise of the measured Γ_x per tick sample, N; enters as `dt² M⁻¹ R_Γ M⁻ᵀ`. Default 1.
    pub wrench_force_noise_n: f64,
    /// 1σ noise of the measured Γ_τ per tick sample, N·m. Default 0.3.
    pub wrench_moment_noise_n_m: f64,
    /// 1σ of Γ_x on a tick whose wrench is flagged degraded ([`ChairInput::wrench_degraded`]:
    /// an arm's force solve was damped near a singularity), N. Such a wrench is biased, not
    /// noisy (traced: a braking arm's 18 N read as 4 N for 0.25 s); the large noise lets the
    /// tracker carry the speeds through it and keeps the bias out of φ. Default 50.
    #[serde(default = "default_degraded_force_noise_n")]
    pub degraded_wrench_force_noise_n: f64,
    /// 1σ of Γ_τ on a degraded tick, N·m. Default 10.
    #[serde(default = "default_degraded_moment_noise_n_m")]
    pub degraded_wrench_moment_noise_n_m: f64,
    /// Time constant of the wrench the parameter Jacobian `∂q̈/∂φ = −M⁻¹ Y(q̇, q̈)` is evaluated
    /// with, s; 0 = this tick's wrench (the exact derivative of the discrete map). With this
    /// tick's noisy wrench in both the prediction and the gain, the gain correlates with the
    /// innovation (errors in variables) and m̂ is pumped up by `∝ σ_Γ² / m³` per tick whether
    /// or not the chair accelerates; a first-order low-pass of the earlier ticks' wrenches
    /// (this tick's enters after the prediction) leaves this tick's noise out. It must exceed
    /// the wrench noise's correlation time (the estimator's 10 Hz differentiators: 16 ms; one
    /// tick of lag did not help) and stay short against the chair's accelerations (0.2 s
    /// stalled the first push). 0: this tick's wrench (no low-pass: the exact derivative; the
    /// `Default`, the plain EKF). A file without the key gets the shipped 0.04 s
    /// (docs/estimation.md §2).
    #[serde(default = "shipped_jacobian_wrench_time_constant_s")]
    pub jacobian_wrench_time_constant_s: f64,
    /// The low-pass Jacobian applies only while the mass 1σ is at most this fraction of m̂
    /// (before, the exact one). The bias it removes builds up over seconds of little
    /// excitation; while φ₀ is still far off, the first push's large accelerations identify
    /// the chair, and a lagged Jacobian delays that (measured: the empty chair's first step
    /// published 0.2 s later and overshot 70–110 % instead of 0–10 %, pushed with φ₀'s 60 kg
    /// meanwhile). `Default` 1 (always); a file without the key gets the shipped 0.05 (the
    /// publication gate).
    #[serde(default = "shipped_low_pass_below")]
    pub jacobian_wrench_low_pass_below_mass_relative_std: f64,
    /// Random walk of φ per √s, per kg of the current mass estimate m̂: the variance added per
    /// tick is `(w_i m̂)² dt`. Every entry of φ is proportional to m for a given geometry, so one
    /// set of rates fits chairs from 10 to 150 kg. It also lets φ follow a change of load and
    /// recover from the over-confidence the linearization builds up while φ is far from the
    /// truth. Default [0.01, 0.001, 0.001, 0.001, 0.0001] (1 %/√s of m).
    pub parameter_random_walk_per_kg_per_sqrt_s: [f64; 5],
    /// Mahalanobis² threshold of the innovation gate (5 DoF: χ²₅ 99.999 % = 30.9). Default 30.
    pub innovation_gate: f64,
    /// After this many consecutive rejected samples the pose and speeds are re-initialized
    /// from the tracker and the covariance of φ is inflated (φ itself is kept): a run of
    /// rejections means the filter, not the tracker, is wrong. Default 10.
    pub max_consecutive_rejections: u32,
    /// Factor on the covariance of φ at such a re-initialization (capped so that no variance
    /// exceeds its initial value), ≥ 1. Default 10.
    pub reinit_parameter_covariance_inflation: f64,
    /// Fraction γ ∈ (0, 1] of the Kalman update applied to φ and φ_c while the mass 1σ is above
    /// `partial_update_above_mass_relative_std` of m̂ (a partial-update filter: the φ rows of
    /// the gain scaled by γ, the covariance by the Joseph form, which is exact for any gain).
    /// Far from φ₀'s linearization point one full update can move m̂ by tens of kilograms on
    /// a sensitivity `∂q̈/∂m = −q̈/m` evaluated at the old m̂ and collapse its variance with it;
    /// a fraction lets the next ticks re-linearize on the way. `Default` 1 (the full EKF); a
    /// file without the key gets the shipped 0.5.
    #[serde(default = "shipped_parameter_update_fraction")]
    pub parameter_update_fraction: f64,
    /// The partial update applies while `√P_mm / m̂` exceeds this. Default 0.05.
    #[serde(default = "default_partial_update_above")]
    pub partial_update_above_mass_relative_std: f64,
    /// Coulomb rolling resistance (our extension; off in `Default`, the paper's model; a file
    /// without the table gets the shipped one, on).
    #[serde(default = "shipped_coulomb")]
    pub coulomb: CoulombConfig,
    /// Detection of a sudden load change (our extension; `None`: off). A file without the
    /// table gets it off: TOML has no null, so an absent table is the only way a file can say
    /// "off" (the shipped file has it on).
    #[serde(default)]
    pub load_change: Option<LoadChangeConfig>,

    /// Input plausibility limits.
    pub limits: InputLimits,
}

fn default_parameter_update_fraction() -> f64 {
    1.0
}

// What a file without the key gets: the shipped value (config/controller/identification.toml;
// test `config_defaults.rs`), where `Default` is the plain EKF the estimation tests start from.
fn shipped_jacobian_wrench_time_constant_s() -> f64 {
    0.04
}

fn shipped_low_pass_below() -> f64 {
    0.05
}

fn shipped_parameter_update_fraction() -> f64 {
    0.5
}

fn shipped_coulomb() -> CoulombConfig {
    CoulombConfig {
        enabled: true,
        ..CoulombConfig::default()
    }
}

fn default_partial_update_above() -> f64 {
    0.05
}

fn default_low_pass_below() -> f64 {
    1.0
}

fn default_degraded_force_noise_n() -> f64 {
    50.0
}

fn default_degraded_moment_noise_n_m() -> f64 {
    10.0
}

impl Default for WheelchairEkfConfig {
    fn default() -> Self {
        Self {
            rear_track_m: 0.56,
            gravity_m_s2: attendant_model::STANDARD_GRAVITY_M_S2,
            initial_parameters: PAPER_INITIAL_PHI,
            initial_parameter_std: [60.0, 15.0, 15.0, 30.0, 1.0],
            bounds: PhysicalBounds::default(),
            integrator: Integrator::Midpoint,
            wrench_sampling: WrenchSampling::Instantaneous,
            tracker_noise: TrackerNoise::default(),
            position_process_noise_m_per_sqrt_s: 0.002,
            heading_process_noise_rad_per_sqrt_s: 0.002,
            forward_process_noise_m_s_per_sqrt_s: 0.002,
            yaw_rate_process_noise_rad_s_per_sqrt_s: 0.004,
            wrench_force_noise_n: 1.0,
            wrench_moment_noise_n_m: 0.3,
            jacobian_wrench_time_constant_s: 0.0,
            jacobian_wrench_low_pass_below_mass_relative_std: default_low_pass_below(),
            degraded_wrench_force_noise_n: default_degraded_force_noise_n(),
            degraded_wrench_moment_noise_n_m: default_degraded_moment_noise_n_m(),
            parameter_random_walk_per_kg_per_sqrt_s: [0.01, 0.001, 0.001, 0.001, 0.0001],
            innovation_gate: 30.0,
            max_consecutive_rejections: 10,
            reinit_parameter_covariance_inflation: 10.0,
            parameter_update_fraction: default_parameter_update_fraction(),
            partial_update_above_mass_relative_std: default_partial_update_above(),
            coulomb: CoulombConfig::default(),
            load_change: None,
            limits: InputLimits::default(),
        }
    }
}

impl WheelchairEkfConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), FieldError> {
        positive("rear_track_m", self.rear_track_m)?;
        attendant_model::validate::in_range("gravity_m_s2", self.gravity_m_s2, 1.0, 30.0)?;
        self.bounds.validate()?;
        validate_initial_phi("initial_parameters", &self.initial_parameters, &self.bounds)?;
        validate_std5("initial_parameter_std", &self.initial_parameter_std)?;
        self.tracker_noise.validate("tracker_noise")?;
        non_negative(
            "position_process_noise_m_per_sqrt_s",
            self.position_process_noise_m_per_sqrt_s,
        )?;
        non_negative(
            "heading_process_noise_rad_per_sqrt_s",
            self.heading_process_noise_rad_per_sqrt_s,
        )?;
        non_negative(
            "forward_process_noise_m_s_per_sqrt_s",
            self.forward_process_noise_m_s_per_sqrt_s,
        )?;
        non_negative(
            "yaw_rate_process_noise_rad_s_per_sqrt_s",
            self.yaw_rate_process_noise_rad_s_per_sqrt_s,
        )?;
        non_negative("wrench_force_noise_n", self.wrench_force_noise_n)?;
        non_negative("wrench_moment_noise_n_m", self.wrench_moment_noise_n_m)?;
        non_negative(
            "jacobian_wrench_time_constant_s",
            self.jacobian_wrench_time_constant_s,
        )?;
        non_negative(
            "jacobian_wrench_low_pass_below_mass_relative_std",
            self.jacobian_wrench_low_pass_below_mass_relative_std,
        )?;
        non_negative(
            "degraded_wrench_force_noise_n",
            self.degraded_wrench_force_noise_n,
        )?;
        non_negative(
            "degraded_wrench_moment_noise_n_m",
            self.degraded_wrench_moment_noise_n_m,
        )?;
        validate_non_negative5(
            "parameter_random_walk_per_kg_per_sqrt_s",
            &self.parameter_random_walk_per_kg_per_sqrt_s,
        )?;
        positive("innovation_gate", self.innovation_gate)?;
        if !(self.parameter_update_fraction > 0.0 && self.parameter_update_fraction <= 1.0) {
            return Err(FieldError::new(
                "parameter_update_fraction",
                format!("must be in (0, 1], got {}", self.parameter_update_fraction),
            ));
        }
        non_negative(
            "partial_update_above_mass_relative_std",
            self.partial_update_above_mass_relative_std,
        )?;
        self.coulomb.validate()?;
        if let Some(l) = &self.load_change {
            l.validate()?;
        }

        if self.max_consecutive_rejections == 0 {
            return Err(FieldError::new(
                "max_consecutive_rejections",
                "must be ≥ 1 (0 would disable the gate)",
            ));
        }
        if !(self.reinit_parameter_covariance_inflation.is_finite()
            && self.reinit_parameter_covariance_inflation >= 1.0)
        {
            return Err(FieldError::new(
                "reinit_parameter_covariance_inflation",
                format!(
                    "must be finite and >= 1, got {}",
                    self.reinit_parameter_covariance_inflation
                ),
            ));
        }
        self.limits.validate("limits")
    }
}

/// Detection of a sudden load change — a person sitting down in the chair or standing up from
/// it — by a two-sided CUSUM (Page's test) on the forward-speed innovation normalized by its
/// predicted standard deviation, `z = ν_v / √S_vv`:
/// `g⁺ ← max(0, g⁺ + z − k)`, `g⁻ ← max(0, g⁻ − z − k)`, alarm when either exceeds h. With the
/// parameters right, z is zero-mean with unit variance; a wrong mass biases it whenever the
/// chair is pushed (the model expects the old load's acceleration). On the alarm the covariance
/// of φ and φ_c returns to the prior (their cross-covariances with the pose and speeds are
/// cleared), so the filter identifies the new load from the next pushes, and the publication
/// gate holds the last published parameters until it has (docs/estimation.md "Load changes").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadChangeConfig {
    /// k: the bias of z, in its standard deviations, that accumulates nothing (Page's test is
    /// quickest for a shift of 2k; typical 0.25–1).
    pub drift_sigma: f64,
    /// h: the alarm threshold of the cumulative sums, in standard deviations of z (typical
    /// 10–50: larger is fewer false alarms, later detection).
    pub threshold_sigma: f64,
}

impl LoadChangeConfig {
    fn validate(&self) -> Result<(), FieldError> {
        positive("load_change.drift_sigma", self.drift_sigma)?;
        positive("load_change.threshold_sigma", self.threshold_sigma)
    }
}

/// What the last tick did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum EkfStatus {
    /// No tracker sample yet: nothing is estimated, φ₀ is published.
    #[default]
    WaitingForTracking,
    /// Pose and speeds initialized from the tracker (first sample, after a gap, after a
    /// numerical failure, or after `max_consecutive_rejections` gated samples); φ kept.
    Initialized,
    /// Predicted and corrected with the tracker sample.
    Updated,
    /// Predicted only (no tracker sample this tick).
    Predicted,
    /// Predicted; the tracker sample failed the innovation gate and was ignored.
    MeasurementRejected,
    /// Predicted; the tracker sample held NaN or ∞ and was ignored.
    TrackingNotFinite,
    /// Predicted; the tracker sample exceeded the plausibility limits and was ignored.
    TrackingOutOfRange,
    /// The wrench held NaN or ∞: the estimate is kept (the tick's time is carried over).
    WrenchNotFinite,
    /// The wrench exceeded the limits: the estimate is kept (time carried over).
    WrenchOutOfRange,
    /// `dt_s` was not finite and positive: the estimate is kept.
    InvalidTimeStep,
    /// A prediction or update produced a non-finite or non-factorable quantity (absurd but
    /// finite inputs): the estimate is kept and the pose re-initialized at the next sample.
    NumericalFailure,
}

/// One tick's output of the [`WheelchairEkf`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct EkfOutput {
    /// Recovered parameters (m, p, I_c, σ, μ, φ).
    pub parameters: ParameterEstimate,
    /// Filtered pose and speeds of the chair (heading wrapped to (−π, π]).
    pub state: ChairTracking,
    /// Diagonal of the covariance P, in the units of x.
    pub covariance_diagonal: [f64; EKF_STATE_DIM],
    /// νᵀ S⁻¹ ν of this tick's tracker sample (0 if none).
    pub innovation_mahalanobis_sq: f64,
    /// Which physical constraints the projection enforced this tick.
    pub projection: ProjectionFlags,
    /// Identified Coulomb rolling-resistance coefficient c_rr = φ_c/m (0 unless
    /// `coulomb.enabled`), dimensionless.
    pub rolling_resistance_coeff: f64,
    /// Load changes detected since the filter was built ([`LoadChangeConfig`]).
    pub load_changes: u32,
    /// The larger of the load-change detector's cumulative sums [g⁺, g⁻] now, σ (0 when off).
    pub load_change_statistic: f64,
    /// What happened.
    pub status: EkfStatus,
}

impl EkfOutput {
    /// 1σ of the mass estimate over the estimate, `√P_mm / m̂` (∞ for a non-positive or
    /// non-finite estimate): how far a consumer should trust the published parameters.
    pub fn mass_relative_std(&self) -> f64 {
        mass_relative_std(self.parameters.mass_kg, self.covariance_diagonal[5])
    }
}

/// `√var / m` (∞ for a non-positive or non-finite mass or variance): the mass 1σ over the
/// estimate, shared by the output, the publication gate and the low-pass Jacobian's switch.
fn mass_relative_std(mass_kg: f64, variance_kg2: f64) -> f64 {
    if mass_kg > 0.0 && variance_kg2.is_finite() && mass_kg.is_finite() {
        variance_kg2.max(0.0).sqrt() / mass_kg
    } else {
        f64::INFINITY
    }
}

/// The EKF of Sec. III-B.
#[derive(Debug, Clone)]
pub struct WheelchairEkf {
    cfg: WheelchairEkfConfig,
    x: EkfVector,
    p: EkfMatrix,
    r: Mat5,
    gamma_prev: Vector2<f64>,
    /// Low-pass of the interval wrenches up to the previous tick (the parameter Jacobian's
    /// wrench when `jacobian_wrench_time_constant_s` > 0).
    gamma_jac: Vector2<f64>,
    initialized: bool,
    pending_dt_s: f64,
    rejections: u32,
    /// The load-change detector's cumulative sums [g⁺, g⁻], σ.
    cusum: [f64; 2],
    /// Load changes detected.
    load_changes: u32,
    last: EkfOutput,
}

/// Continuous dynamics `f(x, Γ)` and its Jacobian `∂f/∂x`.
pub fn dynamics(
    x: &EkfVector,
    wrench_w: &Vector2<f64>,
    model: &ProcessModel,
) -> (EkfVector, EkfMatrix) {
    dynamics_with(x, wrench_w, wrench_w, model)
}

/// As [`dynamics`], with the parameter Jacobian `∂q̈/∂φ = −M⁻¹ Y(q̇, q̈_J)` evaluated at the
/// acceleration `q̈_J` that `jacobian_wrench_w` gives (the exact derivative when it equals
/// `wrench_w`).
pub fn dynamics_with(
    x: &EkfVector,
    wrench_w: &Vector2<f64>,
    jacobian_wrench_w: &Vector2<f64>,
    model: &ProcessModel,
) -> (EkfVector, EkfMatrix) {
    let rear_track_m = model.rear_track_m;
    let phi = Phi::new(x[5], x[6], x[7], x[8], x[9]);
    let params = InertialParameters::from_vector(&phi);
    let (theta, v, w) = (x[2], x[3], x[4]);
    let speed = WheelchairSpeed {
        forward_m_s: v,
        yaw_rate_rad_s: w,
    };
    // N_c = [g φ_c tanh(v/ε), 0]
    let eps = model.coulomb_smoothing_m_s;
    let th = (v / eps).tanh();
    let coulomb = Vector2::new(model.gravity_m_s2 * x[COULOMB_INDEX] * th, 0.0);
    let rhs = wrench_w
        - coriolis(&params, speed)
        - viscous_friction(&params, rear_track_m, speed)
        - coulomb;
    let acc = solve_mass(&params, &rhs);
    let acc_j = if jacobian_wrench_w == wrench_w {
        acc
    } else {
        solve_mass(&params, &(rhs + (jacobian_wrench_w - wrench_w)))
    };
    // M⁻¹ in closed form: M = [[φ₁, −φ₃], [−φ₃, φ₄]]
    let det = phi[0] * phi[3] - phi[2] * phi[2];
    let m_inv = Matrix2::new(phi[3], phi[2], phi[2], phi[0]) / det;
    // ∂(C q̇ + N_w)/∂q̇
    let half_l2 = 0.5 * rear_track_m * rear_track_m;
    let d_cn = Matrix2::new(
        2.0 * phi[4] + model.gravity_m_s2 * x[COULOMB_INDEX] * (1.0 - th * th) / eps,
        -2.0 * phi[1] * w,
        phi[1] * w,
        phi[1] * v + phi[4] * half_l2,
    );
    let da_dqd = -(m_inv * d_cn);
    // M q̈ + C q̇ + N_w = Y(q̇, q̈) φ = Γ  ⇒  ∂q̈/∂φ = −M⁻¹ Y(q̇, q̈)
    let da_dphi = -(m_inv * regressor(speed, &acc_j, rear_track_m));
    let da_dc = -(m_inv * Vector2::new(model.gravity_m_s2 * th, 0.0));
    let (s, c) = theta.sin_cos();
    let mut f = EkfVector::zeros();
    f[0] = v * c;
    f[1] = v * s;
    f[2] = w;
    f[3] = acc[0];
    f[4] = acc[1];
    let mut j = EkfMatrix::zeros();
    j[(0, 2)] = -v * s;
    j[(0, 3)] = c;
    j[(1, 2)] = v * c;
    j[(1, 3)] = s;
    j[(2, 4)] = 1.0;
    for r in 0..2 {
        j[(3 + r, 3)] = da_dqd[(r, 0)];
        j[(3 + r, 4)] = da_dqd[(r, 1)];
        for k in 0..5 {
            j[(3 + r, 5 + k)] = da_dphi[(r, k)];
        }
        j[(3 + r, COULOMB_INDEX)] = da_dc[r];
    }
    (f, j)
}

/// One discrete step `x_{k+1} = Φ(x_k, Γ, h)` and its exact Jacobian `F = ∂x_{k+1}/∂x_k`.
/// `wrench_w` is the wrench held over the step (the EKF passes `½(Γ_{k−1} + Γ_k)`).
pub fn transition(
    x: &EkfVector,
    wrench_w: &Vector2<f64>,
    dt_s: f64,
    model: &ProcessModel,
    integrator: Integrator,
) -> (EkfVector, EkfMatrix) {
    transition_with(x, wrench_w, wrench_w, dt_s, model, integrator)
}

/// As [`transition`], the parameter Jacobian evaluated with `jacobian_wrench_w` (see
/// [`dynamics_with`]).
pub fn transition_with(
    x: &EkfVector,
    wrench_w: &Vector2<f64>,
    jacobian_wrench_w: &Vector2<f64>,
    dt_s: f64,
    model: &ProcessModel,
    integrator: Integrator,
) -> (EkfVector, EkfMatrix) {
    let (f1, j1) = dynamics_with(x, wrench_w, jacobian_wrench_w, model);
    match integrator {
        Integrator::Euler => (x + f1 * dt_s, EkfMatrix::identity() + j1 * dt_s),
        Integrator::Midpoint => {
            let xm = x + f1 * (0.5 * dt_s);
            let (fm, jm) = dynamics_with(&xm, wrench_w, jacobian_wrench_w, model);
            let dxm = EkfMatrix::identity() + j1 * (0.5 * dt_s);
            (x + fm * dt_s, EkfMatrix::identity() + (jm * dxm) * dt_s)
        }
    }
}

fn all_finite<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> bool {
    m.iter().all(|v| v.is_finite())
}

impl WheelchairEkf {
    /// Builds the filter (validates the config).
    pub fn new(cfg: WheelchairEkfConfig) -> Result<Self, EstimationError> {
        cfg.validate()?;
        let mut x = EkfVector::zeros();
        let mut p = EkfMatrix::zeros();
        for k in 0..5 {
            x[5 + k] = cfg.initial_parameters[k];
            p[(5 + k, 5 + k)] = cfg.initial_parameter_std[k].powi(2);
        }
        if cfg.coulomb.enabled {
            x[COULOMB_INDEX] = cfg.coulomb.initial_kg;
            p[(COULOMB_INDEX, COULOMB_INDEX)] = cfg.coulomb.initial_std_kg.powi(2);
        }
        let n = &cfg.tracker_noise;
        let r = Mat5::from_diagonal(&Vec5::new(
            n.position_m.powi(2),
            n.position_m.powi(2),
            n.heading_rad.powi(2),
            n.forward_m_s.powi(2),
            n.yaw_rate_rad_s.powi(2),
        ));
        let mut ekf = Self {
            cfg,
            x,
            p,
            r,
            gamma_prev: Vector2::zeros(),
            gamma_jac: Vector2::zeros(),
            initialized: false,
            pending_dt_s: 0.0,
            rejections: 0,
            cusum: [0.0; 2],
            load_changes: 0,
            last: EkfOutput::default(),
        };
        ekf.last = ekf.output(
            EkfStatus::WaitingForTracking,
            ProjectionFlags::default(),
            0.0,
        );
        Ok(ekf)
    }

    /// The configuration.
    pub fn config(&self) -> &WheelchairEkfConfig {
        &self.cfg
    }

    /// The process model of this configuration.
    pub fn process_model(&self) -> ProcessModel {
        ProcessModel {
            rear_track_m: self.cfg.rear_track_m,
            gravity_m_s2: self.cfg.gravity_m_s2,
            coulomb_smoothing_m_s: self.cfg.coulomb.smoothing_m_s,
        }
    }

    /// The state `[X, Y, θ, v, ω, φ, φ_c]`.
    pub fn state(&self) -> &EkfVector {
        &self.x
    }

    /// The covariance P.
    pub fn covariance(&self) -> &EkfMatrix {
        &self.p
    }

    /// The last output.
    pub fn last_output(&self) -> &EkfOutput {
        &self.last
    }

    fn output(&self, status: EkfStatus, projection: ProjectionFlags, d2: f64) -> EkfOutput {
        let phi = Phi::new(self.x[5], self.x[6], self.x[7], self.x[8], self.x[9]);
        let mut diag = [0.0; EKF_STATE_DIM];
        for (k, d) in diag.iter_mut().enumerate() {
            *d = self.p[(k, k)];
        }
        EkfOutput {
            parameters: ParameterEstimate::from_phi(&phi, self.cfg.gravity_m_s2),
            state: ChairTracking {
                x_i_m: self.x[0],
                y_i_m: self.x[1],
                heading_rad: wrap_angle_rad(self.x[2]),
                forward_m_s: self.x[3],
                yaw_rate_rad_s: self.x[4],
            },
            covariance_diagonal: diag,
            innovation_mahalanobis_sq: d2,
            projection,
            rolling_resistance_coeff: if self.x[5] > 0.0 {
                self.x[COULOMB_INDEX] / self.x[5]
            } else {
                0.0
            },
            load_changes: self.load_changes,
            load_change_statistic: self.cusum[0].max(self.cusum[1]),
            status,
        }
    }

    fn finish(&mut self, status: EkfStatus, projection: ProjectionFlags, d2: f64) -> EkfOutput {
        self.last = self.output(status, projection, d2);
        self.last
    }

    /// Keeps the estimate; the tick's time is carried into the next prediction.
    fn held(&mut self, status: EkfStatus, dt_s: f64) -> EkfOutput {
        if valid_dt(dt_s) {
            self.pending_dt_s += dt_s;
        }
        let mut out = self.last;
        out.status = status;
        out.projection = ProjectionFlags::default();
        out.innovation_mahalanobis_sq = 0.0;
        self.last = out;
        out
    }

    /// Pose and speeds from the tracker; their covariance from R; cross-covariances zeroed.
    fn initialize_kinematics(&mut self, z: &ChairTracking) {
        let zs = [
            z.x_i_m,
            z.y_i_m,
            wrap_angle_rad(z.heading_rad),
            z.forward_m_s,
            z.yaw_rate_rad_s,
        ];
        for k in 0..5 {
            self.x[k] = zs[k];
            for c in 0..EKF_STATE_DIM {
                self.p[(k, c)] = 0.0;
                self.p[(c, k)] = 0.0;
            }
            self.p[(k, k)] = self.r[(k, k)];
        }
        self.initialized = true;
        self.pending_dt_s = 0.0;
        self.rejections = 0;
    }

    /// `P_φφ ← c P_φφ`, `c = min(inflation, min_i P₀,ii / P_ii)` (≥ 1; keeps P positive definite).
    fn inflate_parameter_covariance(&mut self) {
        let mut c = self.cfg.reinit_parameter_covariance_inflation;
        for k in 0..5 {
            let p0 = self.cfg.initial_parameter_std[k].powi(2);
            let pk = self.p[(5 + k, 5 + k)];
            if pk > 0.0 {
                c = c.min(p0 / pk);
            }
        }
        let pc = self.p[(COULOMB_INDEX, COULOMB_INDEX)];
        if pc > 0.0 {
            c = c.min(self.cfg.coulomb.initial_std_kg.powi(2) / pc);
        }
        let c = c.max(1.0);
        for r in 5..EKF_STATE_DIM {
            for k in 5..EKF_STATE_DIM {
                self.p[(r, k)] *= c;
            }
        }
    }

    /// A detected load change: φ and φ_c back to the prior φ₀ (nothing is known of the new
    /// load), their covariance to the prior's, uncorrelated with the pose and speeds.
    fn reset_parameters(&mut self) {
        for k in 0..5 {
            self.x[5 + k] = self.cfg.initial_parameters[k];
        }
        if self.cfg.coulomb.enabled {
            self.x[COULOMB_INDEX] = self.cfg.coulomb.initial_kg;
        }
        for r in 5..EKF_STATE_DIM {
            for k in 0..EKF_STATE_DIM {
                self.p[(r, k)] = 0.0;
                self.p[(k, r)] = 0.0;
            }
        }
        for k in 0..5 {
            self.p[(5 + k, 5 + k)] = self.cfg.initial_parameter_std[k].powi(2);
        }
        if self.cfg.coulomb.enabled {
            self.p[(COULOMB_INDEX, COULOMB_INDEX)] = self.cfg.coulomb.initial_std_kg.powi(2);
        }
    }

    fn process_noise(&self, dt_s: f64, wrench_degraded: bool) -> EkfMatrix {
        let c = &self.cfg;
        let mut q = EkfMatrix::zeros();
        q[(0, 0)] = c.position_process_noise_m_per_sqrt_s.powi(2) * dt_s;
        q[(1, 1)] = q[(0, 0)];
        q[(2, 2)] = c.heading_process_noise_rad_per_sqrt_s.powi(2) * dt_s;
        q[(3, 3)] = c.forward_process_noise_m_s_per_sqrt_s.powi(2) * dt_s;
        q[(4, 4)] = c.yaw_rate_process_noise_rad_s_per_sqrt_s.powi(2) * dt_s;
        let phi = &self.x;
        let det = phi[5] * phi[8] - phi[7] * phi[7];
        let m_inv = Matrix2::new(phi[8], phi[7], phi[7], phi[5]) / det;
        let (sigma_f, sigma_tau) = if wrench_degraded {
            (
                c.degraded_wrench_force_noise_n,
                c.degraded_wrench_moment_noise_n_m,
            )
        } else {
            (c.wrench_force_noise_n, c.wrench_moment_noise_n_m)
        };
        let r_gamma = Matrix2::new(sigma_f.powi(2), 0.0, 0.0, sigma_tau.powi(2));
        let qv = m_inv * r_gamma * m_inv.transpose() * (dt_s * dt_s);
        for r in 0..2 {
            for k in 0..2 {
                q[(3 + r, 3 + k)] += qv[(r, k)];
            }
        }
        let m = phi[5].abs();
        for k in 0..5 {
            q[(5 + k, 5 + k)] = (c.parameter_random_walk_per_kg_per_sqrt_s[k] * m).powi(2) * dt_s;
        }
        if c.coulomb.enabled {
            q[(COULOMB_INDEX, COULOMB_INDEX)] =
                (c.coulomb.random_walk_per_kg_per_sqrt_s * m).powi(2) * dt_s;
        }
        q
    }

    /// One tick: predict over `dt_s` (plus any time carried over from held ticks) with the
    /// wrench `½(Γ_prev + Γ)`, then correct with the tracker sample if there is one.
    pub fn step(&mut self, input: &ChairInput, dt_s: f64) -> EkfOutput {
        if !valid_dt(dt_s) {
            return self.held(EkfStatus::InvalidTimeStep, dt_s);
        }
        match check_wrench(input, &self.cfg.limits) {
            WrenchCheck::Ok => {}
            WrenchCheck::NotFinite => return self.held(EkfStatus::WrenchNotFinite, dt_s),
            WrenchCheck::OutOfRange => return self.held(EkfStatus::WrenchOutOfRange, dt_s),
        }
        let gamma = input.wrench();
        let h = self.pending_dt_s + dt_s;
        self.pending_dt_s = 0.0;
        let limits = self.cfg.limits;
        let tracking_check = input.tracking.map(|t| check_tracking(&t, &limits));
        let tracking_ok = input
            .tracking
            .filter(|_| tracking_check == Some(TrackingCheck::Ok));
        let tracking_status = match tracking_check {
            Some(TrackingCheck::NotFinite) => EkfStatus::TrackingNotFinite,
            Some(TrackingCheck::OutOfRange) => EkfStatus::TrackingOutOfRange,
            _ => EkfStatus::Predicted,
        };
        if h > self.cfg.limits.max_gap_s {
            self.initialized = false;
        }
        if !self.initialized {
            self.gamma_prev = gamma;
            self.gamma_jac = gamma;
            return match tracking_ok {
                Some(z) => {
                    self.initialize_kinematics(&z);
                    self.finish(EkfStatus::Initialized, ProjectionFlags::default(), 0.0)
                }
                None if input.tracking.is_some() => {
                    self.finish(tracking_status, ProjectionFlags::default(), 0.0)
                }
                None => self.finish(
                    EkfStatus::WaitingForTracking,
                    ProjectionFlags::default(),
                    0.0,
                ),
            };
        }
        // predict
        let g_mid = interval_wrench(self.cfg.wrench_sampling, Some(self.gamma_prev), gamma);
        self.gamma_prev = gamma;
        // the parameter Jacobian's wrench: this tick's (the exact derivative), or a low-pass of
        // the earlier ticks' that this tick's noise has not entered yet (errors in variables)
        let converged = mass_relative_std(self.x[5], self.p[(5, 5)])
            <= self.cfg.jacobian_wrench_low_pass_below_mass_relative_std;
        let tau_j = self.cfg.jacobian_wrench_time_constant_s;
        let g_jac = if tau_j > 0.0 && converged {
            self.gamma_jac
        } else {
            g_mid
        };
        if tau_j > 0.0 {
            self.gamma_jac += (g_mid - self.gamma_jac) * (h / (tau_j + h));
        }
        let (xp, f) = transition_with(
            &self.x,
            &g_mid,
            &g_jac,
            h,
            &self.process_model(),
            self.cfg.integrator,
        );
        let pp = f * self.p * f.transpose() + self.process_noise(h, input.wrench_degraded);
        if !(all_finite(&xp) && all_finite(&pp)) {
            self.initialized = false;
            return self.held(EkfStatus::NumericalFailure, 0.0);
        }
        self.x = xp;
        self.p = 0.5 * (pp + pp.transpose());
        self.x[2] = wrap_angle_rad(self.x[2]);
        let Some(z) = tracking_ok else {
            return self.finish(tracking_status, ProjectionFlags::default(), 0.0);
        };
        // update
        let nu = Vec5::new(
            z.x_i_m - self.x[0],
            z.y_i_m - self.x[1],
            wrap_angle_rad(z.heading_rad - self.x[2]),
            z.forward_m_s - self.x[3],
            z.yaw_rate_rad_s - self.x[4],
        );
        let s: Mat5 = self.p.fixed_view::<5, 5>(0, 0).into_owned() + self.r;
        let Some(chol) = s.cholesky() else {
            self.initialized = false;
            return self.held(EkfStatus::NumericalFailure, 0.0);
        };
        let d2 = nu.dot(&chol.solve(&nu));
        if !(d2.is_finite() && d2 <= self.cfg.innovation_gate) {
            self.rejections += 1;
            if self.rejections >= self.cfg.max_consecutive_rejections {
                self.initialize_kinematics(&z);
                self.inflate_parameter_covariance();
                return self.finish(EkfStatus::Initialized, ProjectionFlags::default(), d2);
            }
            return self.finish(
                EkfStatus::MeasurementRejected,
                ProjectionFlags::default(),
                d2,
            );
        }
        self.rejections = 0;
        // a change of load is a change from a known one: while φ is still being identified its
        // innovations are biased anyway, and the filter is learning the load already
        let converged_load = mass_relative_std(self.x[5], self.p[(5, 5)])
            <= self.cfg.partial_update_above_mass_relative_std;
        // ... and only while the chair rolls: near standstill the wheels stick and the casters
        // swivel, which the smoothed Coulomb sign does not describe (from 3ε on, tanh is
        // within 0.5 % of ±1)
        let rolling = self.x[3].abs() >= 3.0 * self.cfg.coulomb.smoothing_m_s;
        if !(converged_load && rolling) {
            self.cusum = [0.0; 2];
        } else if let Some(lc) = self.cfg.load_change {
            let z = nu[3] / s[(3, 3)].sqrt();
            self.cusum[0] = (self.cusum[0] + z - lc.drift_sigma).max(0.0);
            self.cusum[1] = (self.cusum[1] - z - lc.drift_sigma).max(0.0);
            if self.cusum[0].max(self.cusum[1]) > lc.threshold_sigma {
                self.cusum = [0.0; 2];
                self.load_changes = self.load_changes.saturating_add(1);
                self.reset_parameters();
            }
        }
        let pht: SMatrix<f64, EKF_STATE_DIM, 5> =
            self.p.fixed_view::<EKF_STATE_DIM, 5>(0, 0).into_owned();
        // K = P Hᵀ S⁻¹ = (S⁻¹ H P)ᵀ
        let mut k: SMatrix<f64, EKF_STATE_DIM, 5> = chol.solve(&pht.transpose()).transpose();
        let gamma_phi = self.cfg.parameter_update_fraction;
        if gamma_phi < 1.0
            && mass_relative_std(self.x[5], self.p[(5, 5)])
                > self.cfg.partial_update_above_mass_relative_std
        {
            for r in 5..EKF_STATE_DIM {
                for c in 0..5 {
                    k[(r, c)] *= gamma_phi;
                }
            }
        }
        let x_new = self.x + k * nu;
        let mut ikh = EkfMatrix::identity();
        for r in 0..EKF_STATE_DIM {
            for c in 0..5 {
                ikh[(r, c)] -= k[(r, c)];
            }
        }
        let p_new = ikh * self.p * ikh.transpose() + k * self.r * k.transpose();
        if !(all_finite(&x_new) && all_finite(&p_new)) {
            self.initialized = false;
            return self.held(EkfStatus::NumericalFailure, 0.0);
        }
        self.x = x_new;
        self.p = 0.5 * (p_new + p_new.transpose());
        self.x[2] = wrap_angle_rad(self.x[2]);
        let mut phi = Phi::new(self.x[5], self.x[6], self.x[7], self.x[8], self.x[9]);
        let projection = project(&mut phi, &self.cfg.bounds);
        for k in 0..5 {
            self.x[5 + k] = phi[k];
        }
        if self.cfg.coulomb.enabled {
            self.x[COULOMB_INDEX] = self.x[COULOMB_INDEX]
                .clamp(0.0, self.cfg.coulomb.max_coefficient * self.x[5].max(0.0));
        } else {
            self.x[COULOMB_INDEX] = 0.0;
        }
        self.finish(EkfStatus::Updated, projection, d2)
    }
}
