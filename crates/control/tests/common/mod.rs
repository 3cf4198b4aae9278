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

/// A resting arm (q̇ = 0, body upright) whose hand is `offset_t` from its target in the target
/// frame {T}, yawed `frame_yaw_rad` from the body's heading; no partner.
pub fn resting_input(
    c: &mut attendant_control::impedance::ImpedanceController,
    q: [f64; 7],
    offset_t: [f64; 3],
    frame_yaw_rad: f64,
) -> attendant_control::impedance::ImpedanceInput {
    let body = attendant_control::impedance::BodyState::default();
    let x = c.ee_position_h_m(&body, &q);
    // the hand in {T}: rotated by −frame_yaw
    let (s, co) = frame_yaw_rad.sin_cos();
    let xt = [co * x[0] + s * x[1], -s * x[0] + co * x[1], x[2]];
    attendant_control::impedance::ImpedanceInput {
        q_rad: q,
        qd_rad_s: [0.0; 7],
        joints_valid: true,
        body,
        target: attendant_control::impedance::EeTarget {
            position_h_m: [
                xt[0] - offset_t[0],
                xt[1] - offset_t[1],
                xt[2] - offset_t[2],
            ],
            frame_yaw_rad,
            ..Default::default()
        },
        posture_rad: q,
        partner: None,
    }
}
