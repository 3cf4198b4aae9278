//! The balance envelope in closed loop (docs/pushing.md "Balance envelope"): a command beyond
//! what the lean limit and the ball-speed bound can carry is lowered to the envelope before it
//! reaches the shaper, and a robot that falls anyway ends its run at the fall with a finite
//! state and the time recorded.
#![allow(missing_docs)]

use std::path::Path;

use attendant_experiments::command::{CommandProfile, Segment};
use attendant_experiments::{Runner, Scenario};
use attendant_sim::Disturbance;

fn root() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn seg(from_s: f64, v_m_s: f64, omega_rad_s: f64) -> Segment {
    Segment {
        from_s,
        v_m_s,
        omega_rad_s,
        ramp_s: 0.0,
    }
}

/// The occupied chair commanded at 1 m/s and 1 m/s² with limits that allow it: beyond the
/// envelope (0.58 m/s, 0.53 m/s² for this chair at the lean limit 0.12 rad).
fn fast_occupied_push(duration_s: f64) -> Scenario {
    let sc =
        Scenario::load(&root().join("config/scenarios/push_step_occupied.toml")).expect("template");
    let mut file = sc.file.clone();
    file.duration_s = duration_s;
    file.command = Some(CommandProfile::Segments {
        rate_hz: 20.0,
        segments: vec![seg(1.0, 1.0, 0.0), seg(8.0, 0.0, 0.0)],
    });
    file.command_limits.max_speed_m_s = 1.0;
    file.command_limits.max_accel_m_s2 = 1.0;
    file.command_limits.max_jerk_m_s3 = 2.0;
    Scenario::from_file(file, &sc.path, &sc.root).expect("scenario")
}

#[test]
fn a_command_beyond_the_balance_envelope_is_lowered_to_it_and_the_robot_stays_up() {
    let sc = fast_occupied_push(12.0);
    let mut r = Runner::new(&sc).expect("runner");
    let env = *r.envelope();
    let applied = *r.command_limits();
    println!("envelope {env:?}\napplied {applied:?}");
    // the occupied chair (79.4 kg) bounds both speed and acceleration below the request
    assert!(env.max_speed_m_s < 1.0 && env.max_accel_m_s2 < 1.0);
    assert!(applied.max_speed_m_s <= env.max_speed_m_s + 1e-12);
    assert!(applied.max_accel_m_s2 <= env.max_accel_m_s2 + 1e-12);
    assert!(applied.max_yaw_rate_rad_s > 0.0);
    // the speed and the yaw rate together keep the ball within its bound
    let swing = sc.pushing.as_ref().expect("pushing").standoff_axle_m * applied.max_yaw_rate_rad_s;
    assert!(applied.max_speed_m_s.hypot(swing) <= env.max_ball_speed_m_s + 1e-9);
    env.check(
        applied.max_speed_m_s,
        applied.max_yaw_rate_rad_s,
        applied.max_accel_m_s2,
        sc.pushing.as_ref().expect("pushing").standoff_axle_m,
    )
    .expect("the applied limits are inside the envelope");
    let summary = r.run(|_| ());
    println!("{summary:?}");
    assert!(summary.envelope_limited);
    assert!(!summary.fallen, "fell at {:?}", summary.fell_at_s);
    assert_eq!(summary.non_finite_commands, 0);
    // it still moved the chair: ~0.58 m/s for most of 7 s
    assert!(
        summary.chair_drift_m > 2.5,
        "drift {}",
        summary.chair_drift_m
    );
}

#[test]
fn the_shipped_limits_lie_inside_the_envelope_so_shipped_runs_are_not_lowered() {
    for name in ["push_step_occupied", "push_loaded_top_speed", "drive_alone"] {
        let sc = Scenario::load(&root().join(format!("config/scenarios/{name}.toml")))
            .expect("scenario");
        let r = Runner::new(&sc).expect("runner");
        assert_eq!(
            r.command_limits(),
            &sc.file.command_limits,
            "{name}: lowered to {:?}",
            r.envelope()
        );
    }
}

#[test]
fn a_fall_ends_the_run_at_the_fall_with_a_finite_state() {
    // a 400 N shove at the shoulder for 1 s: no lean limit holds that
    let sc = Scenario::load(&root().join("config/scenarios/balance_alone.toml")).expect("sc");
    let mut file = sc.file.clone();
    file.duration_s = 10.0;
    file.disturbances = vec![Disturbance::BodyPush {
        start_s: 1.0,
        duration_s: 1.0,
        force_i_n: [400.0, 0.0, 0.0],
        height_m: 1.2,
    }];
    let sc = Scenario::from_file(file, &sc.path, &sc.root).expect("scenario");
    let mut r = Runner::new(&sc).expect("runner");
    let summary = r.run(|_| ());
    println!("{summary:?}");
    assert!(summary.fallen);
    let t = summary.fell_at_s.expect("fall time");
    assert!((1.0..3.0).contains(&t), "fell at {t} s");
    // the run stopped at the fall, not at the scenario's end
    assert!(r.steps_done() < r.total_steps());
    assert!((r.sim().state().time_s - t).abs() < 0.01);
    let st = r.sim().state();
    assert!(st.q.iter().chain(st.v.iter()).all(|x| x.is_finite()));
    assert!(!r.step(), "no step after a fall");
}

#[test]
fn a_floor_change_beyond_the_models_range_is_refused() {
    let sc = Scenario::load(&root().join("config/scenarios/push_step_occupied.toml")).expect("sc");
    for (at_s, scale) in [(2.0, 20.0), (2.0, 0.0), (f64::NAN, 2.0), (-1.0, 2.0)] {
        let mut file = sc.file.clone();
        file.disturbances = vec![Disturbance::FloorChange {
            at_s,
            rolling_resistance_scale: scale,
        }];
        let err = Scenario::from_file(file, &sc.path, &sc.root)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            err.contains("disturbances[0]"),
            "at {at_s} s ×{scale}: accepted, or another error: {err}"
        );
    }
    // a plausible one (carpet: ×3) loads
    let mut file = sc.file.clone();
    file.disturbances = vec![Disturbance::FloorChange {
        at_s: 2.0,
        rolling_resistance_scale: 3.0,
    }];
    Scenario::from_file(file, &sc.path, &sc.root).expect("carpet");
}
