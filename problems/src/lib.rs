//! Optimization formulations, apart from any solver (the OCS2 cut: problem ≠ solver ≠ robot).
//! A formulation fills preallocated [`qp::QpData`] in place each tick:
//!
//! ```text
//!  minimize ½ zᵀ P z + qᵀ z   subject to   A z + s = b,  s ∈ K
//! ```
//! (Clarabel's standard form; K is a product of zero cones — equalities — and non-negative
//! cones — `A z ≤ b`), with every constraint row labelled so a violation can be named.

pub mod mpc;
pub mod pushing;
pub mod qp;
pub mod reference;
pub mod test_problems;

pub use qp::{ConeBlock, CscMatrix, QpData};

/// Why a formulation could not be built or updated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProblemError {
    /// A configuration value is invalid.
    #[error("formulation config: {0}")]
    Config(#[from] attendant_model::FieldError),
    /// An input value is not finite.
    #[error("non-finite input `{0}`")]
    NonFinite(&'static str),
}
