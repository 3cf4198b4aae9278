//! The identification feeds its chair estimator the handle wrench of the tick the tracker
//! sample describes: a sample one pushing tick old gets the previous tick's wrench, a current
//! one this tick's, and with the alignment off every sample gets this tick's.
#![allow(missing_docs)]

mod support;

use attendant_estimation::{ChairEstimatorKind, ChairIdentification, IdentificationOutput};
use attendant_interface::SensorFrame;

const TICK_S: f64 = 0.01;

/// Runs `ticks` pushing ticks of 10 joint-sensor frames each, the tracker sample `age_ticks`
/// old, the right arm stretched (all joints 0: near-singular, its force solve damped) during the
/// ticks in `stretched`, and returns each tick's output.
fn run(
    mut id: ChairIdentification,
    age_ticks: f64,
    ticks: u32,
    stretched: std::ops::Range<u32>,
) -> Vec<IdentificationOutput> {
    let mut frame: SensorFrame = support::valid_frame();
    let mut out = Vec::new();
    for k in 0..ticks {
        frame.arms.value.q_rad[1] = if stretched.contains(&k) {
            [0.0; 7]
        } else {
            support::PUSHING_POSTURE
        };
        for j in 0..10u32 {
            let t = f64::from(k) * TICK_S + f64::from(j) * 1e-3;
            frame.time_s = t;
            frame.arms.stamp_s = t;
            frame.imu.stamp_s = t;
            frame.ball.stamp_s = t;
            // torques that change every frame: a different handle force every tick
            for arm in 0..2 {
                frame.arms.value.tau_n_m[arm][3] = 3.0 * (0.37 * t * 100.0 + arm as f64).sin();
                frame.arms.value.tau_n_m[arm][1] = 2.0 * (0.23 * t * 100.0).cos();
            }
            id.step_arms(&frame, 1e-3);
        }
        frame.chair.stamp_s = frame.time_s - age_ticks * TICK_S;
        frame.chair.value.heading_rad = 0.3;
        frame.chair.value.forward_m_s = 0.1;
        out.push(id.tick(&frame, TICK_S));
    }
    out
}

/// The wrench each tick handed to the estimator (no arm stretched).
fn wrenches(id: ChairIdentification, age_ticks: f64, ticks: u32) -> Vec<[f64; 2]> {
    run(id, age_ticks, ticks, 0..0)
        .iter()
        .map(|o| o.wrench_w)
        .collect()
}

fn pipeline(align: bool) -> ChairIdentification {
    let id = support::identification("occupied", ChairEstimatorKind::Ekf);
    let mut cfg = *id.config();
    cfg.align_wrench_to_tracker = align;
    let robot = attendant_model::robot::RobotDescription::load(
        &support::repo_root().join("config/robot/ballbot.toml"),
    )
    .expect("robot");
    let chair = attendant_model::wheelchair::WheelchairModel::new(
        support::chair_config("occupied", 0.01),
        attendant_model::STANDARD_GRAVITY_M_S2,
    )
    .expect("chair");
    ChairIdentification::new(cfg, &robot, &[support::PUSHING_POSTURE; 2], &chair)
        .expect("identification")
}

#[test]
fn a_tracker_sample_one_tick_old_gets_the_previous_ticks_wrench() {
    let now = wrenches(pipeline(true), 0.0, 40);
    let old = wrenches(pipeline(true), 1.0, 40);
    let unaligned = wrenches(pipeline(false), 1.0, 40);
    let mut moved = 0.0f64;
    for k in 1..now.len() {
        assert_eq!(old[k], now[k - 1], "tick {k}: aligned wrench");
        assert_eq!(unaligned[k], now[k], "tick {k}: unaligned wrench");
        moved = moved.max((now[k][0] - now[k - 1][0]).abs());
    }
    // the fixture's wrench changes tick to tick, so the equalities above can fail
    assert!(moved > 0.5, "the wrench moved only {moved} N between ticks");
    // the first tick has no history: it uses its own wrench
    assert_eq!(old[0], now[0]);
}

#[test]
fn an_older_sample_than_the_history_uses_the_oldest_wrench_kept() {
    let cap = attendant_estimation::identification::WRENCH_DELAY_CAPACITY;
    let now = wrenches(pipeline(true), 0.0, 30);
    let ancient = wrenches(pipeline(true), 100.0, 30);
    for k in cap..now.len() {
        assert_eq!(ancient[k], now[k + 1 - cap], "tick {k}");
    }
}

/// Each tick's degraded flag with the right arm stretched during `stretched`.
fn degraded_flags(
    id: ChairIdentification,
    age_ticks: f64,
    ticks: u32,
    stretched: std::ops::Range<u32>,
) -> Vec<bool> {
    run(id, age_ticks, ticks, stretched)
        .iter()
        .map(|o| o.wrench_degraded)
        .collect()
}

#[test]
fn a_damped_arm_flags_the_wrench_of_its_ticks_with_the_trackers_delay() {
    // the window is one tick of frames: exactly the stretched ticks are degraded, handed to
    // the estimator when the tracker sample describing them arrives
    let now = degraded_flags(pipeline(true), 0.0, 20, 10..13);
    let old = degraded_flags(pipeline(true), 1.0, 20, 10..13);
    let unaligned = degraded_flags(pipeline(false), 1.0, 20, 10..13);
    for k in 0..20u32 {
        let i = k as usize;
        assert_eq!(now[i], (10..13).contains(&k), "tick {k}: current sample");
        assert_eq!(
            old[i],
            (11..14).contains(&k),
            "tick {k}: sample one tick old"
        );
        assert_eq!(unaligned[i], now[i], "tick {k}: unaligned");
    }
}
