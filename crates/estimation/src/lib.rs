//! Estimators of attendant (paper Sec. III-B; derivations in `docs/estimation.md`):
//!
//! - [`WrenchEstimator`]: the force on one end effector from the joint torque sensors, by
//!   damped least squares on the arm rows of the 10-DoF model (Eq. 1–4), then a moving average.
//! - [`WheelchairEkf`]: the EKF of Eq. 11–12 (with Eq. 12's missing `M⁻¹` restored) on the
//!   chair's pose, speeds and parameters `φ = [m, m p_x, m p_y, I_O, σ]`.
//! - [`WheelchairRls`]: recursive least squares on the regressor `Y(q̇, q̈) φ = Γ`.
//! - [`ChairIdentification`]: the three composed as the pushing controller consumes them (both
//!   arms' wrenches → the handle wrench → EKF or RLS → a gate on the EKF's confidence).
//!
//! Every estimator is pure: `new(config) -> Result<Self, EstimationError>`,
//! `step(&mut self, &input, dt_s) -> output`; no I/O, no clock, no heap allocation in `step`,
//! and no panic on any input (a status enum in the output says why an estimate was kept).
//! SI units, named in identifiers.

pub mod chair;
pub mod ekf;
pub mod error;
pub mod identification;
pub mod moving_average;
pub mod physical;
pub mod rls;
pub mod wrench;

pub use chair::{ChairInput, InputLimits, TrackerNoise, WrenchSampling};
pub use ekf::{
    EkfOutput, EkfStatus, Integrator, LoadChangeConfig, WheelchairEkf, WheelchairEkfConfig,
};
pub use error::EstimationError;
pub use identification::{
    ChairEstimatorKind, ChairIdentification, IdentificationConfig, IdentificationOutput,
};
pub use physical::{ParameterEstimate, PhysicalBounds, ProjectionFlags};
pub use rls::{RlsOutput, RlsStatus, WheelchairRls, WheelchairRlsConfig};
pub use wrench::{
    BodyMotion, WrenchEstimator, WrenchEstimatorConfig, WrenchInput, WrenchOutput, WrenchStatus,
};
