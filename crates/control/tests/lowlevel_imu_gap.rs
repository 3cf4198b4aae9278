//! Regression: across an IMU gap the impedance loops held their whole last input, joint
//! readings included, so the arm torques froze for the gap (a frozen 80 N pair pushed on while
//! the chair and the ball moved: constrained suite seed 837 with perturbations fell after a
//! 0.2 s IMU drop-out). Now the arms run on their fresh joint readings with the balancer's
//! dead-reckoned body, and the report says so.
#![allow(missing_docs)]

mod common;

use attendant_control::lowlevel::{LowLevel, LowLevelSetpoint};
use attendant_interface::{ArmReadings, ImuReading, Sample, SensorFrame};

const LEAN_RATE_RAD_S: f64 = 0.05;

fn frame(t: f64, imu_stamp_s: f64, imu_lean_x_rad: f64, q: [[f64; 7]; 2]) -> SensorFrame {
    SensorFrame {
        time_s: t,
        imu: Sample {
            value: ImuReading {
                lean_x_rad: imu_lean_x_rad,
                lean_x_rate_rad_s: LEAN_RATE_RAD_S,
                ..Default::default()
            },
            stamp_s: imu_stamp_s,
            valid: true,
        },
        ball: Sample {
            stamp_s: t,
            valid: true,
            ..Default::default()
        },
        arms: Sample {
            value: ArmReadings {
                q_rad: q,
                ..Default::default()
            },
            stamp_s: t,
            valid: true,
        },
        ..Default::default()
    }
}

fn setpoint() -> LowLevelSetpoint {
    let mut sp = LowLevelSetpoint {
        posture_rad: [common::GRASP_Q; 2],
        ..Default::default()
    };
    sp.ee[0].position_h_m = [0.38, 0.21, 0.8];
    sp.ee[1].position_h_m = [0.38, -0.21, 0.8];
    sp
}

/// The joints of both arms at tick k of the gap: the elbow swings 0.1 rad over 0.2 s.
fn joints(k: usize) -> [[f64; 7]; 2] {
    let mut q = [common::GRASP_Q; 2];
    for arm in &mut q {
        arm[3] += 0.1 * (k as f64 / 200.0);
    }
    q
}

#[test]
fn regression_the_arm_torques_froze_across_an_imu_gap() {
    let robot = common::robot();
    // the reference below extrapolates the IMU at its last rate: the balancer's model-based
    // dead reckoning (which lets its own torque move the lean; tests/balance_imu_gap.rs) is
    // off here, the arms are what this checks
    let mut cfg = common::lowlevel_config();
    cfg.balance.dead_reckon_with_model = false;
    let sp = setpoint();
    // `gap`: the IMU stops at 0.1 s (its last sample stays in the frame, ageing);
    // `truth`: the same run with an IMU that goes on reporting what dead reckoning should give:
    // the last sample while it still counts as fresh (`stale_after_s`), then that lean carried
    // forward at its rate from the moment the sample went stale
    let mut gap = LowLevel::new(cfg, &robot, &[common::GRASP_Q; 2]).expect("low level");
    let mut truth = LowLevel::new(cfg, &robot, &[common::GRASP_Q; 2]).expect("low level");
    let dt = 1e-3;
    let t_stop = 0.1;
    let mut frozen = None;
    let mut worst_vs_truth: f64 = 0.0;
    let mut moved: f64 = 0.0;
    let mut flagged = 0;
    for k in 0..=300 {
        let t = k as f64 * dt;
        let lean = LEAN_RATE_RAD_S * t;
        let (q, imu_stamp, imu_lean) = if t <= t_stop + 1e-12 {
            (joints(0), t, lean)
        } else {
            let j = k - (t_stop / dt).round() as usize;
            (joints(j), t_stop, LEAN_RATE_RAD_S * t_stop)
        };
        let (cmd_gap, rep) = gap.step(&frame(t, imu_stamp, imu_lean, q), &sp);
        let truth_lean = if t <= t_stop + 1e-12 {
            lean
        } else {
            LEAN_RATE_RAD_S * (t_stop + (t - t_stop - cfg.stale_after_s).max(0.0))
        };
        let (cmd_truth, _) = truth.step(&frame(t, t, truth_lean, q), &sp);
        assert!(cmd_gap.is_finite(), "tick {k}: non-finite command");
        if t <= t_stop + 1e-12 {
            frozen = Some(cmd_gap.joint_torque_n_m);
            assert!(
                !rep.body_dead_reckoned,
                "tick {k}: fresh IMU reported as missing"
            );
            continue;
        }
        // past the staleness limit the arms run on the dead-reckoned body
        if t - t_stop > cfg.stale_after_s + 1e-9 {
            assert!(rep.body_dead_reckoned, "tick {k}: the gap is not reported");
            flagged += 1;
            let f = frozen.expect("ran");
            for s in 0..2 {
                for j in 0..7 {
                    moved = moved.max((cmd_gap.joint_torque_n_m[s][j] - f[s][j]).abs());
                    // the balancer dead-reckons at 500 Hz, the arms run at 1 kHz: up to one
                    // balance tick (2 ms × 0.05 rad/s = 1e-4 rad) behind the ideal IMU
                    worst_vs_truth = worst_vs_truth.max(
                        (cmd_gap.joint_torque_n_m[s][j] - cmd_truth.joint_torque_n_m[s][j]).abs(),
                    );
                }
            }
        }
    }
    println!(
        "flagged {flagged} ticks, torques moved {moved:.3} N·m, worst vs extrapolated IMU {worst_vs_truth:.2e} N·m"
    );
    assert!(flagged > 150, "only {flagged} ticks flagged");
    // the elbow swing changes the torques by newtons-metres: they must follow it…
    assert!(
        moved > 1.0,
        "torques moved only {moved} N·m: frozen across the gap"
    );
    // …as an IMU that kept reporting the extrapolated lean would make them
    assert!(
        worst_vs_truth < 0.05,
        "dead-reckoned torques differ by {worst_vs_truth} N·m from the extrapolated IMU's"
    );
}
