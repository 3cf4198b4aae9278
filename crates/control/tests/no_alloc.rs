//! The per-tick path of the low-level loops allocates nothing (counted), and survives garbage
//! input with a finite command.
#![allow(missing_docs)]

use attendant_control::lowlevel::{LowLevel, LowLevelConfig, LowLevelSetpoint};
use attendant_interface::{ArmReadings, ImuReading, Sample, SensorFrame};
use attendant_model::robot::RobotDescription;

fn setup() -> (LowLevel, SensorFrame, LowLevelSetpoint) {
    setup_relative(0.0)
}

/// With `relative_stiffness_n_per_m` (and a matching damper) set: the coupled arms first share
/// their tracking errors, then step.
fn setup_relative(kr: f64) -> (LowLevel, SensorFrame, LowLevelSetpoint) {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let robot = RobotDescription::load(&root.join("config/robot/ballbot.toml")).expect("robot");
    let cfg: LowLevelConfig = toml::from_str(
        &std::fs::read_to_string(root.join("config/controller/lowlevel.toml")).expect("cfg"),
    )
    .expect("parse");
    let mut cfg = cfg;
    cfg.impedance.relative_stiffness_n_per_m = kr;
    cfg.impedance.relative_damping_n_s_per_m = 0.1 * kr;
    let posture = [[0.06, 0.18, -0.37, 1.32, -0.04, 0.32, 0.11]; 2];
    let low = LowLevel::new(cfg, &robot, &posture).expect("low level");
    let frame = SensorFrame {
        imu: Sample {
            value: ImuReading {
                lean_x_rad: 0.01,
                lean_y_rate_rad_s: 0.02,
                ..Default::default()
            },
            stamp_s: 0.0,
            valid: true,
        },
        ball: Sample {
            valid: true,
            ..Default::default()
        },
        arms: Sample {
            value: ArmReadings {
                q_rad: posture,
                ..Default::default()
            },
            stamp_s: 0.0,
            valid: true,
        },
        ..Default::default()
    };
    let mut sp = LowLevelSetpoint {
        posture_rad: posture,
        ..Default::default()
    };
    sp.ee[0].position_h_m = [0.38, 0.21, 0.8];
    sp.ee[1].position_h_m = [0.38, -0.21, 0.8];
    (low, frame, sp)
}

#[test]
fn low_level_tick_does_not_allocate() {
    let (low, frame, sp) = setup();
    assert_no_allocation(low, frame, sp);
}

#[test]
fn low_level_tick_with_coupled_arms_does_not_allocate() {
    let (low, frame, sp) = setup_relative(400.0);
    assert_no_allocation(low, frame, sp);
    // and the coupled path ran: the hands' errors differ here, so the torques do too
    let (mut coupled, frame, sp) = setup_relative(400.0);
    let (mut free, _, _) = setup();
    let (a, _) = coupled.step(&frame, &sp);
    let (b, _) = free.step(&frame, &sp);
    let diff = (0..2)
        .flat_map(|s| (0..7).map(move |k| (s, k)))
        .map(|(s, k)| (a.joint_torque_n_m[s][k] - b.joint_torque_n_m[s][k]).abs())
        .fold(0.0, f64::max);
    assert!(
        diff > 1e-3,
        "the relative impedance changed no torque: {diff}"
    );
}

fn assert_no_allocation(mut low: LowLevel, mut frame: SensorFrame, sp: LowLevelSetpoint) {
    // first tick outside the measurement (nothing is lazily allocated, but be fair)
    let _ = low.step(&frame, &sp);
    let mut last = None;
    let mut dead_reckoned = 0;
    let info = allocation_counter::measure(|| {
        for k in 1..=1000 {
            let t = k as f64 * 1e-3;
            frame.time_s = t;
            // a 0.2 s IMU gap (ticks 400–599: the sample ages past `stale_after_s`) runs the
            // balancer's dead reckoning through its lean model and the arms on its estimate
            if !(400..600).contains(&k) {
                frame.imu.stamp_s = t;
            }
            frame.ball.stamp_s = t;
            frame.arms.stamp_s = t;
            frame.imu.value.lean_x_rad = 0.01 * (3.0 * t).sin();
            last = Some(low.step(&frame, &sp));
            if last.is_some_and(|(_, r)| r.body_dead_reckoned) {
                dead_reckoned += 1;
            }
        }
    });
    assert!(dead_reckoned > 150, "the gap ran {dead_reckoned} ticks");
    let (cmd, report) = last.expect("ran");
    assert!(cmd.is_finite() && report.impedance_ran);
    assert!(
        cmd.joint_torque_n_m[0].iter().any(|t| t.abs() > 0.1),
        "the arms hold themselves up"
    );
    assert_eq!(info.count_total, 0, "allocations per 1000 ticks: {info:?}");
}

#[test]
fn garbage_input_gives_a_finite_command() {
    let (mut low, mut frame, mut sp) = setup();
    let _ = low.step(&frame, &sp);
    let nasty = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300, -1e300];
    for (k, v) in nasty.iter().enumerate() {
        let t = (k + 1) as f64 * 2e-3;
        frame.time_s = t;
        frame.imu.stamp_s = t;
        frame.arms.stamp_s = t;
        frame.ball.stamp_s = t;
        frame.imu.value.lean_x_rad = *v;
        frame.arms.value.q_rad[0][2] = *v;
        frame.ball.value.ball_rel_x_rate_rad_s = *v;
        sp.balance.com_lean_rad[1] = *v;
        sp.ee[0].position_h_m[0] = *v;
        let (cmd, _) = low.step(&frame, &sp);
        assert!(cmd.is_finite(), "input {v}: {cmd:?}");
        assert!(cmd.ball_torque_n_m.iter().all(|t| t.abs() <= 60.0));
    }
}
