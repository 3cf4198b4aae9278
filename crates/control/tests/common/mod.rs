//! Fixtures shared by the arm and balancer tests of this crate.
#![allow(dead_code)]

use attendant_control::lowlevel::LowLevelConfig;
use attendant_model::robot::RobotDescription;

/// A grasp posture the simulator's IK gave for the occupied chair (before its posture rule
/// changed; j2 0.195 rad above its stop).
pub const GRASP_Q: [f64; 7] = [0.19, 0.16, -0.19, 1.15, -0.30, 0.43, 0.20];

fn root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The shipped robot description.
pub fn robot() -> RobotDescription {
    RobotDescription::load(&root().join("config/robot/ballbot.toml")).expect("robot")
}

/// The shipped low-level config (`config/controller/lowlevel.toml`).
pub fn lowlevel_config() -> LowLevelConfig {
    toml::from_str(
        &std::fs::read_to_string(root().join("config/controller/lowlevel.toml")).expect("cfg"),
    )
    .expect("parse")
}
