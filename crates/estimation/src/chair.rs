//! What the two wheelchair-parameter estimators share: their per-tick input, the tracker
//! noise model, and the input checks.

use attendant_interface::ChairTracking;
use attendant_model::FieldError;
use attendant_model::validate::{non_negative, positive};
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// One tick's input of [`crate::WheelchairEkf`] and [`crate::WheelchairRls`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ChairInput {
    /// Γ_x: generalized force along x of {W} from the handles (Eq. 9), N, sampled at this tick.
    pub force_x_w_n: f64,
    /// Γ_τ: generalized yaw moment about the rear-axle midpoint (Eq. 9), N·m, at this tick.
    pub moment_z_n_m: f64,
    /// A tracker sample taken at this tick, if one arrived.
    pub tracking: Option<ChairTracking>,
    /// The wrench is known to be degraded (an arm's force solve was damped near a singularity
    /// within the averaging window, [`crate::WrenchOutput::window_damped`]): the EKF then takes
    /// its degraded wrench noise for the tick. The RLS does not use the flag (its regressor
    /// filter would have to re-prime for 5τ after each such tick).
    #[serde(default)]
    pub wrench_degraded: bool,
}

impl ChairInput {
    /// Γ = [F_x, τ_z].
    pub fn wrench(&self) -> Vector2<f64> {
        Vector2::new(self.force_x_w_n, self.moment_z_n_m)
    }
}

/// What the wrench of a [`ChairInput`] stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WrenchSampling {
    /// Γ sampled at the tick: the interval since the previous tick uses `½(Γ_{k−1} + Γ_k)`
    /// (first-order hold; holding Γ_k alone would shift the input by half a tick).
    Instantaneous,
    /// Γ already averaged over the interval since the previous tick (e.g. the moving average
    /// of a 1 kHz wrench estimate with the window equal to the decimation ratio): used as is.
    /// This both removes the hold's half-tick shift and averages the wrench noise down.
    IntervalMean,
}

/// Tracker noise, one standard deviation each (the sim's T265-like defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackerNoise {
    /// Position noise, m. Default 0.002.
    pub position_m: f64,
    /// Heading noise, rad. Default 0.002.
    pub heading_rad: f64,
    /// Forward-speed noise, m/s. Default 0.005.
    pub forward_m_s: f64,
    /// Yaw-rate noise, rad/s. Default 0.005.
    pub yaw_rate_rad_s: f64,
}

impl Default for TrackerNoise {
    fn default() -> Self {
        Self {
            position_m: 0.002,
            heading_rad: 0.002,
            forward_m_s: 0.005,
            yaw_rate_rad_s: 0.005,
        }
    }
}

impl TrackerNoise {
    /// Checks every value; `prefix` is the field path of this struct.
    pub fn validate(&self, prefix: &str) -> Result<(), FieldError> {
        positive(&format!("{prefix}.position_m"), self.position_m)?;
        positive(&format!("{prefix}.heading_rad"), self.heading_rad)?;
        positive(&format!("{prefix}.forward_m_s"), self.forward_m_s)?;
        positive(&format!("{prefix}.yaw_rate_rad_s"), self.yaw_rate_rad_s)
    }
}

/// Plausibility limits on the inputs (checked before anything is used).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputLimits {
    /// |Γ_x| above this is rejected as implausible, N. Default 500.
    pub max_force_n: f64,
    /// |Γ_τ| above this is rejected, N·m. Default 300.
    pub max_moment_n_m: f64,
    /// A tick longer than this (or an accumulated gap of rejected ticks) restarts the
    /// kinematic part of the estimate from the next tracker sample, s. Default 0.25.
    pub max_gap_s: f64,
    /// Tracker samples with |x| or |y| above this are implausible, m. Default 1e5.
    pub max_position_m: f64,
    /// Tracker samples with |v| above this are implausible, m/s. Default 5.
    pub max_forward_m_s: f64,
    /// Tracker samples with |ω| above this are implausible, rad/s. Default 10.
    pub max_yaw_rate_rad_s: f64,
}

impl Default for InputLimits {
    fn default() -> Self {
        Self {
            max_force_n: 500.0,
            max_moment_n_m: 300.0,
            max_gap_s: 0.25,
            max_position_m: 1e5,
            max_forward_m_s: 5.0,
            max_yaw_rate_rad_s: 10.0,
        }
    }
}

impl InputLimits {
    /// Checks every value; `prefix` is the field path of this struct.
    pub fn validate(&self, prefix: &str) -> Result<(), FieldError> {
        positive(&format!("{prefix}.max_force_n"), self.max_force_n)?;
        positive(&format!("{prefix}.max_moment_n_m"), self.max_moment_n_m)?;
        positive(&format!("{prefix}.max_gap_s"), self.max_gap_s)?;
        positive(&format!("{prefix}.max_position_m"), self.max_position_m)?;
        positive(&format!("{prefix}.max_forward_m_s"), self.max_forward_m_s)?;
        positive(
            &format!("{prefix}.max_yaw_rate_rad_s"),
            self.max_yaw_rate_rad_s,
        )
    }
}

/// Result of checking the wrench of an input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum WrenchCheck {
    Ok,
    NotFinite,
    OutOfRange,
}

/// The wrench over the interval ending at this tick.
pub(crate) fn interval_wrench(
    sampling: WrenchSampling,
    previous: Option<Vector2<f64>>,
    current: Vector2<f64>,
) -> Vector2<f64> {
    match (sampling, previous) {
        (WrenchSampling::Instantaneous, Some(p)) => 0.5 * (p + current),
        _ => current,
    }
}

pub(crate) fn check_wrench(input: &ChairInput, lim: &InputLimits) -> WrenchCheck {
    let (f, t) = (input.force_x_w_n, input.moment_z_n_m);
    if !(f.is_finite() && t.is_finite()) {
        WrenchCheck::NotFinite
    } else if f.abs() > lim.max_force_n || t.abs() > lim.max_moment_n_m {
        WrenchCheck::OutOfRange
    } else {
        WrenchCheck::Ok
    }
}

/// Result of checking a tracker sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum TrackingCheck {
    Ok,
    NotFinite,
    OutOfRange,
}

pub(crate) fn check_tracking(t: &ChairTracking, lim: &InputLimits) -> TrackingCheck {
    let all = [
        t.x_i_m,
        t.y_i_m,
        t.heading_rad,
        t.forward_m_s,
        t.yaw_rate_rad_s,
    ];
    if !all.iter().all(|v| v.is_finite()) {
        TrackingCheck::NotFinite
    } else if t.x_i_m.abs() > lim.max_position_m
        || t.y_i_m.abs() > lim.max_position_m
        || t.heading_rad.abs() > 1e6
        || t.forward_m_s.abs() > lim.max_forward_m_s
        || t.yaw_rate_rad_s.abs() > lim.max_yaw_rate_rad_s
    {
        TrackingCheck::OutOfRange
    } else {
        TrackingCheck::Ok
    }
}

pub(crate) fn valid_dt(dt_s: f64) -> bool {
    dt_s.is_finite() && dt_s > 0.0
}

/// The Coulomb rolling resistance the EKF and the RLS may identify beside φ (our extension of Eq. 8: the
/// paper's friction is viscous, a wheelchair's rolling resistance is mostly Coulomb,
/// `c_rr m g` with c_rr ≈ 0.005–0.015 on hard floors). Going straight, the four wheels' Coulomb
/// forces add to `c_rr m g` whatever the load distribution; their yaw moment depends on it
/// and is left to the viscous yaw term (`docs/estimation.md` §2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoulombConfig {
    /// Identify φ_c. Required in a file (the EKF ships it on, the RLS comparison off);
    /// `Default` false (the paper's model; φ_c ≡ 0).
    pub enabled: bool,
    /// ε of `tanh(v/ε)`, m/s (typical 0.005–0.05; smaller is closer to a sign but stiffer).
    /// Default 0.01.
    #[serde(default = "coulomb_default_smoothing_m_s")]
    pub smoothing_m_s: f64,
    /// φ_c at start, kg (c_rr × m). Default 0.
    #[serde(default = "coulomb_default_initial_kg")]
    pub initial_kg: f64,
    /// 1σ of that, kg. Default 0.3 (c_rr 0.005 at the paper's φ₀ mass of 60 kg). With 1 kg the
    /// empty chair's filter (11.8 kg, truth 0.12 kg) diverged in one of three test seeds during
    /// the first seconds, while m̂ is still far off.
    #[serde(default = "coulomb_default_initial_std_kg")]
    pub initial_std_kg: f64,
    /// Random walk of φ_c per √s per kg of m̂ (as φ's). Default 1e-4.
    #[serde(default = "coulomb_default_random_walk_per_kg_per_sqrt_s")]
    pub random_walk_per_kg_per_sqrt_s: f64,
    /// φ_c is projected onto `[0, max_coefficient m̂]`. Default 0.02 (above the 0.005–0.015 of
    /// manual wheelchairs on hard floors; a carpet may exceed it and is then clipped). In the
    /// closed loop (13 seeds, `docs/estimation.md` §2) 0.03 and 0.05 let the empty chair's
    /// estimate wander (worst steady error 12.7 and 21 kg against 6.3 kg).
    #[serde(default = "coulomb_default_max_coefficient")]
    pub max_coefficient: f64,
}

// The fields a file may leave out: `Default`'s values, which are the shipped ones
// (config/controller/identification.toml; test `config_defaults.rs`).
fn coulomb_default_smoothing_m_s() -> f64 {
    CoulombConfig::default().smoothing_m_s
}
fn coulomb_default_initial_kg() -> f64 {
    CoulombConfig::default().initial_kg
}
fn coulomb_default_initial_std_kg() -> f64 {
    CoulombConfig::default().initial_std_kg
}
fn coulomb_default_random_walk_per_kg_per_sqrt_s() -> f64 {
    CoulombConfig::default().random_walk_per_kg_per_sqrt_s
}
fn coulomb_default_max_coefficient() -> f64 {
    CoulombConfig::default().max_coefficient
}

impl Default for CoulombConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            smoothing_m_s: 0.01,
            initial_kg: 0.0,
            initial_std_kg: 0.3,
            random_walk_per_kg_per_sqrt_s: 1e-4,
            max_coefficient: 0.02,
        }
    }
}

impl CoulombConfig {
    pub(crate) fn validate(&self) -> Result<(), FieldError> {
        positive("coulomb.smoothing_m_s", self.smoothing_m_s)?;
        non_negative("coulomb.initial_kg", self.initial_kg)?;
        non_negative("coulomb.initial_std_kg", self.initial_std_kg)?;
        non_negative(
            "coulomb.random_walk_per_kg_per_sqrt_s",
            self.random_walk_per_kg_per_sqrt_s,
        )?;
        non_negative("coulomb.max_coefficient", self.max_coefficient)
    }
}
