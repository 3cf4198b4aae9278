//! Models of the attendant system: the wheelchair (Sec. III-A), the ballbot's balancing
//! dynamics (Sec. II), the arms' kinematics and dynamics (Eq. 1–4), and the robot description
//! (URDF + TOML) they are built from.
//!
//! Conventions: SI units, named in identifiers (`mass_kg`, `force_w_n`: frame {W}, newtons).
//! Frames: {I} inertial, {O} ball centre aligned with {I}, {B} body (shoulder centre),
//! {W} wheelchair rear-axle midpoint. x forward, y left, z up.

pub mod ballbot;
pub mod error;
pub mod lean_force;
pub mod multibody;
pub mod robot;
pub mod validate;
pub mod wheelchair;

pub use error::{FieldError, ModelError};

/// Standard gravity used by default, m/s².
pub const STANDARD_GRAVITY_M_S2: f64 = 9.80665;
