//! Recursive least squares on the wheelchair regressor, an alternative to the EKF of
//! Sec. III-B with the same parameter vector φ and the same physical projection. Derivation
//! in `docs/estimation.md` §3.
//!
//! The identification model `Y(q̇, q̈) φ = Γ` (`attendant_model::wheelchair::regressor`) needs
//! q̈, which is differentiated from consecutive tracker speeds. Between two tracker samples
//! (interval Δ) the regressor is formed at the interval midpoint:
//! ```text
//!  q̈ = (q̇_k − q̇_{k−1})/Δ,  q̇ = ½(q̇_k + q̇_{k−1}),  Γ̄ = (1/Δ)∫Γ dt (trapezoid over the ticks)
//! ```
//! and every entry of `Y` and of `Γ̄` passes through the SAME first-order low-pass
//! `L: y ← y + α(u − y)`, `α = Δ/(τ + Δ)`. Since φ is constant, `L[Y] φ = L[Γ̄]` holds exactly
//! (the filtered-regressor method): the low-pass smooths the differentiated q̈ without delaying
//! it relative to Γ (a delay δ adds an apparent damping `m Ω² δ` on the oscillating part of v,
//! i.e. biases σ). RLS with forgetting λ on the
//! filtered pair, rows weighted by `R⁻¹`:
//! ```text
//!  S = λR + Y P Yᵀ,  K = P Yᵀ S⁻¹,  φ ← φ + K(Γ − Yφ),  P ← (P − K Y P)/λ
//! ```
//! Forgetting is suspended while any `P_ii` exceeds its initial value (no wind-up when the
//! chair stands still). After each update φ is projected onto the physical set.
//! With [`CoulombConfig::enabled`] (our extension, as the EKF's) the regressor gains the column
//! `[g tanh(v/ε), 0]ᵀ` of `φ_c = c_rr m`, filtered like the others.

use attendant_model::FieldError;
use attendant_model::validate::positive;
use attendant_model::wheelchair::{WheelchairSpeed, regressor};
use nalgebra::{SMatrix, SVector, Vector2};
use serde::{Deserialize, Serialize};

use crate::chair::{
    ChairInput, CoulombConfig, InputLimits, TrackerNoise, TrackingCheck, WrenchCheck,
    WrenchSampling, check_tracking, check_wrench, interval_wrench, valid_dt,
};
use crate::error::EstimationError;
use crate::physical::{
    PAPER_INITIAL_PHI, ParameterEstimate, Phi, PhysicalBounds, ProjectionFlags, project,
    validate_initial_phi, validate_std5,
};

/// Parameters of the RLS: φ₁…φ₅ and φ_c.
const N: usize = 6;
type Mat6 = SMatrix<f64, N, N>;
type Mat2x6 = SMatrix<f64, 2, N>;

/// Configuration of the [`WheelchairRls`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelchairRlsConfig {
    /// l_w: rear track, m. Presets: 0.56.
    pub rear_track_m: f64,
    /// g for μ = 4σ/(m g), m/s². Default 9.80665.
    pub gravity_m_s2: f64,
    /// φ₀. Default the paper's [60, 0, 0, 30, 0.001].
    pub initial_parameters: [f64; 5],
    /// 1σ of φ₀; P₀ = diag(std²) and the cap of P under forgetting. Default [60, 15, 15, 30, 1].
    pub initial_parameter_std: [f64; 5],
    /// Physical set φ is projected onto.
    pub bounds: PhysicalBounds,
    /// What the input wrench stands for. Default instantaneous (trapezoid between ticks).
    pub wrench_sampling: WrenchSampling,
    /// Forgetting factor λ per regression sample, (0, 1]. Memory ≈ Δ/(1 − λ): at 100 Hz the
    /// default 0.9995 remembers ≈ 20 s.
    pub forgetting_factor: f64,
    /// Cut-off of the first-order low-pass on q̈ (and, for time alignment, on every regressor
    /// entry and on Γ), Hz. Default 0.15: a lower cut-off shrinks the errors-in-variables bias
    /// of m (noise in the differentiated speed, ≈ −1.3 % here) but lengthens the 5τ warm-up.
    pub filter_cutoff_hz: f64,
    /// 1σ of the force row's residual (wrench noise plus m × filtered q̈ noise), N. Default 1.
    pub residual_force_std_n: f64,
    /// 1σ of the moment row's residual, N·m. Default 0.3.
    pub residual_moment_std_n_m: f64,
    /// Tracker noise (only the speed entries are used: tolerance of the jump check).
    pub tracker_noise: TrackerNoise,
    /// A tracker speed change faster than this (plus 6√2 σ of noise) is rejected, m/s². Default 3.
    pub max_forward_accel_m_s2: f64,
    /// Same for the yaw rate, rad/s². Default 6.
    pub max_yaw_accel_rad_s2: f64,
    /// Mahalanobis² gate on the filtered residual `eᵀ(R + YPYᵀ)⁻¹e` (2 DoF: χ²₂ 99.999 % = 23).
    /// Default 25.
    pub innovation_gate: f64,
    /// After this many consecutive rejections the sample is accepted anyway (jump check:
    /// the differentiator restarts from it). Default 25.
    pub max_consecutive_rejections: u32,
    /// Coulomb rolling resistance (our extension; off by default). `initial_std_kg` is P₀ of
    /// φ_c, `random_walk_per_kg_per_sqrt_s` is unused (the RLS forgets instead).
    #[serde(default)]
    pub coulomb: CoulombConfig,
    /// Input plausibility limits (a gap longer than `max_gap_s` restarts the differentiator).
    pub limits: InputLimits,
}

impl Default for WheelchairRlsConfig {
    fn default() -> Self {
        Self {
            rear_track_m: 0.56,
            gravity_m_s2: attendant_model::STANDARD_GRAVITY_M_S2,
            initial_parameters: PAPER_INITIAL_PHI,
            initial_parameter_std: [60.0, 15.0, 15.0, 30.0, 1.0],
            bounds: PhysicalBounds::default(),
            wrench_sampling: WrenchSampling::Instantaneous,
            forgetting_factor: 0.9995,
            filter_cutoff_hz: 0.15,
            residual_force_std_n: 1.0,
            residual_moment_std_n_m: 0.3,
            tracker_noise: TrackerNoise::default(),
            max_forward_accel_m_s2: 3.0,
            max_yaw_accel_rad_s2: 6.0,
            innovation_gate: 25.0,
            max_consecutive_rejections: 25,
            coulomb: CoulombConfig::default(),
            limits: InputLimits::default(),
        }
    }
}

impl WheelchairRlsConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), FieldError> {
        positive("rear_track_m", self.rear_track_m)?;
        attendant_model::validate::in_range("gravity_m_s2", self.gravity_m_s2, 1.0, 30.0)?;
        self.bounds.validate()?;
        validate_initial_phi("initial_parameters", &self.initial_parameters, &self.bounds)?;
        validate_std5("initial_parameter_std", &self.initial_parameter_std)?;
        if !(self.forgetting_factor.is_finite()
            && self.forgetting_factor > 0.0
            && self.forgetting_factor <= 1.0)
        {
            return Err(FieldError::new(
                "forgetting_factor",
                format!("must be in (0, 1], got {}", self.forgetting_factor),
            ));
        }
        positive("filter_cutoff_hz", self.filter_cutoff_hz)?;
        positive("residual_force_std_n", self.residual_force_std_n)?;
        positive("residual_moment_std_n_m", self.residual_moment_std_n_m)?;
        self.tracker_noise.validate("tracker_noise")?;
        positive("max_forward_accel_m_s2", self.max_forward_accel_m_s2)?;
        positive("max_yaw_accel_rad_s2", self.max_yaw_accel_rad_s2)?;
        positive("innovation_gate", self.innovation_gate)?;
        if self.max_consecutive_rejections == 0 {
            return Err(FieldError::new(
                "max_consecutive_rejections",
                "must be ≥ 1 (0 would disable the gates)",
            ));
        }
        self.coulomb.validate()?;
        self.limits.validate("limits")
    }

    /// τ = 1/(2π f_c) of the low-pass, s.
    pub fn filter_time_constant_s(&self) -> f64 {
        1.0 / (std::f64::consts::TAU * self.filter_cutoff_hz)
    }
}

/// What the last tick did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum RlsStatus {
    /// φ updated.
    Updated,
    /// No tracker sample this tick: φ kept.
    NoTracking,
    /// Differentiator or filter still warming up (first samples, after a gap or a rejection
    /// streak; the warm-up is 5τ): φ kept.
    #[default]
    Priming,
    /// The tracker sample held NaN or ∞: ignored.
    TrackingNotFinite,
    /// The tracker sample exceeded the plausibility limits: ignored.
    TrackingOutOfRange,
    /// The tracker speed jumped faster than `max_*_accel` allows: ignored.
    TrackingRejected,
    /// The filtered residual failed the Mahalanobis gate: φ kept.
    ResidualRejected,
    /// The wrench held NaN or ∞: φ kept, the current interval discarded.
    WrenchNotFinite,
    /// The wrench exceeded the limits: φ kept, the interval discarded.
    WrenchOutOfRange,
    /// `dt_s` was not finite and positive: φ kept, the interval discarded.
    InvalidTimeStep,
    /// The update produced a non-finite or non-factorable quantity: φ kept.
    NumericalFailure,
}

/// One tick's output of the [`WheelchairRls`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RlsOutput {
    /// Recovered parameters (m, p, I_c, σ, μ, φ).
    pub parameters: ParameterEstimate,
    /// Diagonal of P, units of φ².
    pub covariance_diagonal: [f64; 5],
    /// Filtered residual `L[Γ] − L[Y] φ` before this tick's update, [N, N·m] (0 if none).
    pub residual: [f64; 2],
    /// `eᵀ(R + YPYᵀ)⁻¹e` of this tick's residual (0 if none).
    pub residual_mahalanobis_sq: f64,
    /// Which physical constraints the projection enforced this tick.
    pub projection: ProjectionFlags,
    /// Identified Coulomb rolling-resistance coefficient c_rr = φ_c/m (0 unless
    /// `coulomb.enabled`), dimensionless.
    pub rolling_resistance_coeff: f64,
    /// What happened.
    pub status: RlsStatus,
}

/// Recursive least squares with forgetting on `L[Y(q̇, q̈)] φ = L[Γ]`.
#[derive(Debug, Clone)]
pub struct WheelchairRls {
    cfg: WheelchairRlsConfig,
    phi: Phi,
    /// φ_c, kg.
    coulomb_kg: f64,
    p: Mat6,
    p_cap: [f64; N],
    r: SMatrix<f64, 2, 2>,
    prev_speed: Option<Vector2<f64>>,
    wrench_integral: Vector2<f64>,
    interval_s: f64,
    gamma_prev: Option<Vector2<f64>>,
    interval_valid: bool,
    y_f: Mat2x6,
    g_f: Vector2<f64>,
    filter_primed: bool,
    filter_age_s: f64,
    jump_rejections: u32,
    residual_rejections: u32,
    last: RlsOutput,
}

impl WheelchairRls {
    /// Builds the estimator (validates the config).
    pub fn new(cfg: WheelchairRlsConfig) -> Result<Self, EstimationError> {
        cfg.validate()?;
        let phi = Phi::from_column_slice(&cfg.initial_parameters);
        let mut p_cap = [0.0; N];
        for (k, s) in cfg.initial_parameter_std.iter().enumerate() {
            p_cap[k] = s * s;
        }
        if cfg.coulomb.enabled {
            p_cap[5] = cfg.coulomb.initial_std_kg.powi(2);
        }
        let p = Mat6::from_diagonal(&SVector::<f64, N>::from_column_slice(&p_cap));
        let r = SMatrix::<f64, 2, 2>::new(
            cfg.residual_force_std_n.powi(2),
            0.0,
            0.0,
            cfg.residual_moment_std_n_m.powi(2),
        );
        let mut rls = Self {
            cfg,
            phi,
            coulomb_kg: if cfg.coulomb.enabled {
                cfg.coulomb.initial_kg
            } else {
                0.0
            },
            p,
            p_cap,
            r,
            prev_speed: None,
            wrench_integral: Vector2::zeros(),
            interval_s: 0.0,
            gamma_prev: None,
            interval_valid: false,
            y_f: Mat2x6::zeros(),
            g_f: Vector2::zeros(),
            filter_primed: false,
            filter_age_s: 0.0,
            jump_rejections: 0,
            residual_rejections: 0,
            last: RlsOutput::default(),
        };
        rls.last = rls.output(RlsStatus::Priming, ProjectionFlags::default());
        Ok(rls)
    }

    /// The configuration.
    pub fn config(&self) -> &WheelchairRlsConfig {
        &self.cfg
    }

    /// φ̂.
    pub fn phi(&self) -> &Phi {
        &self.phi
    }

    /// The covariance P of [φ₁…φ₅, φ_c].
    pub fn covariance(&self) -> &Mat6 {
        &self.p
    }

    /// The last output.
    pub fn last_output(&self) -> &RlsOutput {
        &self.last
    }

    fn output(&self, status: RlsStatus, projection: ProjectionFlags) -> RlsOutput {
        let mut diag = [0.0; 5];
        for (k, d) in diag.iter_mut().enumerate() {
            *d = self.p[(k, k)];
        }
        RlsOutput {
            parameters: ParameterEstimate::from_phi(&self.phi, self.cfg.gravity_m_s2),
            covariance_diagonal: diag,
            residual: [0.0; 2],
            residual_mahalanobis_sq: 0.0,
            projection,
            rolling_resistance_coeff: if self.phi[0] > 0.0 {
                self.coulomb_kg / self.phi[0]
            } else {
                0.0
            },
            status,
        }
    }

    fn finish(&mut self, status: RlsStatus) -> RlsOutput {
        self.last = self.output(status, ProjectionFlags::default());
        self.last
    }

    /// Discards the current interval: the next tracker sample restarts the differentiator.
    fn discard(&mut self, status: RlsStatus) -> RlsOutput {
        self.interval_valid = false;
        self.gamma_prev = None;
        self.finish(status)
    }

    /// Restarts the differentiator from this speed sample (the filter is kept if primed).
    fn restart_interval(&mut self, speed: Vector2<f64>) {
        self.prev_speed = Some(speed);
        self.wrench_integral = Vector2::zeros();
        self.interval_s = 0.0;
        self.interval_valid = true;
        self.jump_rejections = 0;
    }

    /// One tick. The wrench is sampled every tick (integrated over the interval between
    /// tracker samples); φ is updated at each tracker sample.
    pub fn step(&mut self, input: &ChairInput, dt_s: f64) -> RlsOutput {
        if !valid_dt(dt_s) {
            return self.discard(RlsStatus::InvalidTimeStep);
        }
        match check_wrench(input, &self.cfg.limits) {
            WrenchCheck::Ok => {}
            WrenchCheck::NotFinite => return self.discard(RlsStatus::WrenchNotFinite),
            WrenchCheck::OutOfRange => return self.discard(RlsStatus::WrenchOutOfRange),
        }
        let gamma = input.wrench();
        // trapezoid between consecutive ticks (or the caller's interval mean)
        let tick_mean = interval_wrench(self.cfg.wrench_sampling, self.gamma_prev, gamma);
        self.gamma_prev = Some(gamma);
        self.wrench_integral += tick_mean * dt_s;
        self.interval_s += dt_s;
        if self.interval_s > self.cfg.limits.max_gap_s {
            // too long to differentiate across: restart, and re-prime the filter
            self.interval_valid = false;
            self.filter_primed = false;
        }
        let Some(z) = input.tracking else {
            return self.finish(RlsStatus::NoTracking);
        };
        match check_tracking(&z, &self.cfg.limits) {
            TrackingCheck::Ok => {}
            TrackingCheck::NotFinite => return self.finish(RlsStatus::TrackingNotFinite),
            TrackingCheck::OutOfRange => return self.finish(RlsStatus::TrackingOutOfRange),
        }
        let speed = Vector2::new(z.forward_m_s, z.yaw_rate_rad_s);
        let prev = match self.prev_speed {
            Some(p) if self.interval_valid => p,
            _ => {
                self.restart_interval(speed);
                return self.finish(RlsStatus::Priming);
            }
        };
        let delta = self.interval_s;
        let dq = speed - prev;
        let noise = &self.cfg.tracker_noise;
        let tol_v = self.cfg.max_forward_accel_m_s2 * delta
            + 6.0 * std::f64::consts::SQRT_2 * noise.forward_m_s;
        let tol_w = self.cfg.max_yaw_accel_rad_s2 * delta
            + 6.0 * std::f64::consts::SQRT_2 * noise.yaw_rate_rad_s;
        if dq[0].abs() > tol_v || dq[1].abs() > tol_w {
            self.jump_rejections += 1;
            if self.jump_rejections >= self.cfg.max_consecutive_rejections {
                self.restart_interval(speed);
                self.filter_primed = false;
                return self.finish(RlsStatus::Priming);
            }
            return self.finish(RlsStatus::TrackingRejected);
        }
        let mid = 0.5 * (speed + prev);
        let acc = dq / delta;
        let gbar = self.wrench_integral / delta;
        let y5 = regressor(
            WheelchairSpeed::from_vector(&mid),
            &acc,
            self.cfg.rear_track_m,
        );
        let mut y = Mat2x6::zeros();
        y.fixed_view_mut::<2, 5>(0, 0).copy_from(&y5);
        if self.cfg.coulomb.enabled {
            y[(0, 5)] = self.cfg.gravity_m_s2 * (mid[0] / self.cfg.coulomb.smoothing_m_s).tanh();
        }
        self.restart_interval(speed);
        if !self.filter_primed {
            self.y_f = y;
            self.g_f = gbar;
            self.filter_primed = true;
            self.filter_age_s = 0.0;
            return self.finish(RlsStatus::Priming);
        }
        let tau = self.cfg.filter_time_constant_s();
        let alpha = delta / (tau + delta);
        self.y_f += (y - self.y_f) * alpha;
        self.g_f += (gbar - self.g_f) * alpha;
        self.filter_age_s += delta;
        if self.filter_age_s < 5.0 * tau {
            return self.finish(RlsStatus::Priming);
        }
        self.update()
    }

    fn update(&mut self) -> RlsOutput {
        let yf = self.y_f;
        let theta =
            SVector::<f64, N>::from_fn(|k, _| if k < 5 { self.phi[k] } else { self.coulomb_kg });
        let e = self.g_f - yf * theta;
        let ypy = yf * self.p * yf.transpose();
        let Some(chol_gate) = (self.r + ypy).cholesky() else {
            return self.finish(RlsStatus::NumericalFailure);
        };
        let d2 = e.dot(&chol_gate.solve(&e));
        let mut out_residual = [e[0], e[1]];
        if !out_residual.iter().all(|v| v.is_finite()) {
            out_residual = [0.0; 2];
        }
        if !(d2.is_finite() && d2 <= self.cfg.innovation_gate) {
            self.residual_rejections += 1;
            if !d2.is_finite() || self.residual_rejections < self.cfg.max_consecutive_rejections {
                let mut out = self.finish(RlsStatus::ResidualRejected);
                out.residual = out_residual;
                out.residual_mahalanobis_sq = if d2.is_finite() { d2 } else { 0.0 };
                self.last = out;
                return out;
            }
        }
        self.residual_rejections = 0;
        let active = if self.cfg.coulomb.enabled { N } else { 5 };
        let lambda = if (0..active).all(|k| self.p[(k, k)] < self.p_cap[k]) {
            self.cfg.forgetting_factor
        } else {
            1.0
        };
        let s = self.r * lambda + ypy;
        let Some(chol) = s.cholesky() else {
            return self.finish(RlsStatus::NumericalFailure);
        };
        let pyt: SMatrix<f64, N, 2> = self.p * yf.transpose();
        let k: SMatrix<f64, N, 2> = chol.solve(&pyt.transpose()).transpose();
        let theta_new = theta + k * e;
        let p_new = (self.p - k * s * k.transpose()) / lambda;
        if !(theta_new.iter().all(|v| v.is_finite()) && p_new.iter().all(|v| v.is_finite())) {
            return self.finish(RlsStatus::NumericalFailure);
        }
        let mut phi = Phi::new(
            theta_new[0],
            theta_new[1],
            theta_new[2],
            theta_new[3],
            theta_new[4],
        );
        let projection = project(&mut phi, &self.cfg.bounds);
        self.phi = phi;
        self.coulomb_kg = if self.cfg.coulomb.enabled {
            theta_new[5].clamp(0.0, self.cfg.coulomb.max_coefficient * phi[0].max(0.0))
        } else {
            0.0
        };
        self.p = 0.5 * (p_new + p_new.transpose());
        let mut out = self.output(RlsStatus::Updated, projection);
        out.residual = out_residual;
        out.residual_mahalanobis_sq = d2;
        self.last = out;
        out
    }
}
