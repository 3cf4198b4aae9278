//! Scenarios and the runner that closes the controllers and the simulated plant through the
//! robot interface, with metrics and logs.

pub mod command;
pub mod compare;
pub mod lean_fit;
pub mod log;
pub mod paper;
pub mod plots;
pub mod runner;
pub mod scenario;
pub mod suite;

pub use runner::{RunSummary, Runner};
pub use scenario::{Scenario, ScenarioError};
