//! The command shaper's jerk- and acceleration-limited ramp (`command::jerk_limited`): the
//! limits hold on every tick, the ramp is as fast as the limits allow (against the closed-form
//! minimum time of a jerk- and acceleration-limited rest-to-rest move), it lands on the goal
//! without overshoot, and a stale stream stops as smoothly.
#![allow(missing_docs)]

use attendant_control::command::{
    CommandLimits, CommandShaper, CommandStatus, VelocityCommand, jerk_limited,
};
use proptest::prelude::*;

const DT: f64 = 0.01;

fn limits() -> CommandLimits {
    CommandLimits {
        max_speed_m_s: 0.45,
        max_yaw_rate_rad_s: 0.3,
        max_accel_m_s2: 0.35,
        max_yaw_accel_rad_s2: 0.3,
        max_jerk_m_s3: 1.0,
        max_yaw_jerk_rad_s3: 1.0,
        timeout_s: 0.3,
    }
}

/// Closed-form minimum time of a rest-to-rest speed change `dv` under `|a| ≤ a_max` and
/// `|j| ≤ j_max`: a trapezoidal acceleration profile if `dv ≥ a_max² / j_max`, else a
/// triangular one.
fn minimum_time_s(dv: f64, a_max: f64, j_max: f64) -> f64 {
    if dv >= a_max * a_max / j_max {
        a_max / j_max + dv / a_max
    } else {
        2.0 * (dv / j_max).sqrt()
    }
}

/// Runs the shaper on a constant command from t = 0 and returns (t, v, a) per tick until it
/// has held the goal with zero acceleration for 1 s (or 10 s passed).
fn step_response(v_goal: f64, omega_goal: f64) -> Vec<(f64, f64, f64, f64, f64)> {
    let mut s = CommandShaper::new(limits()).expect("limits");
    let mut out = Vec::new();
    for k in 0..1000 {
        let t = k as f64 * DT;
        let c = VelocityCommand {
            v_m_s: v_goal,
            omega_rad_s: omega_goal,
            stamp_s: t,
        };
        let o = s.step(t, Some(c), DT);
        out.push((t, o.v_m_s, o.accel_m_s2, o.omega_rad_s, o.yaw_accel_rad_s2));
    }
    out
}

/// Checks one axis of a response: bounds, jerk, monotone approach, landing time.
fn check_axis(r: &[(f64, f64, f64)], goal: f64, a_max: f64, j_max: f64) {
    let mut prev_a = 0.0;
    let mut prev_v = 0.0;
    let mut landed_at = None;
    for &(t, v, a) in r {
        assert!(a.abs() <= a_max + 1e-12, "|a| {a} > {a_max} at {t}");
        let jerk = (a - prev_a).abs() / DT;
        let landing = v == goal && landed_at.is_none();
        // the landing tick sets the rate that lands exactly: at most 2 J dt of change
        let allowed = if landing { 2.0 * j_max } else { j_max };
        assert!(
            jerk <= allowed * (1.0 + 1e-9),
            "jerk {jerk} > {allowed} at {t} (landing {landing})"
        );
        // a static goal is approached monotonically and never passed
        assert!((v - prev_v) * goal.signum() >= -1e-15, "reversed at {t}");
        assert!(v.abs() <= goal.abs() + 1e-15, "overshoot {v} at {t}");
        if landed_at.is_some() {
            assert_eq!(v, goal, "left the goal at {t}");
            assert_eq!(a, 0.0, "rate after the landing tick at {t}");
        }
        if landing {
            landed_at = Some(t);
        }
        prev_a = a;
        prev_v = v;
    }
    let t_land = landed_at.expect("never landed");
    let t_min = minimum_time_s(goal.abs(), a_max, j_max);
    // the move lasts t_land + dt (the tick at t = 0 already moves); the discrete ramp applies
    // each tick's rate for the whole tick, so it can finish up to one tick before the
    // continuous minimum, and the landing may take two more
    let duration = t_land + DT;
    assert!(
        duration >= t_min - DT - 1e-9 && duration <= t_min + 3.0 * DT,
        "landed at {t_land} s, minimum time {t_min} s"
    );
}

#[test]
fn a_goal_step_ramps_the_acceleration_at_the_jerk_limit_and_lands_on_the_goal_in_minimum_time() {
    // 0.2 m/s ≥ a²/j = 0.1225: trapezoid, 0.921 s; 0.3 rad/s ≥ 0.09: trapezoid, 1.3 s
    let r = step_response(0.2, 0.3);
    let l = limits();
    let v: Vec<_> = r.iter().map(|x| (x.0, x.1, x.2)).collect();
    let w: Vec<_> = r.iter().map(|x| (x.0, x.3, x.4)).collect();
    check_axis(&v, 0.2, l.max_accel_m_s2, l.max_jerk_m_s3);
    check_axis(&w, 0.3, l.max_yaw_accel_rad_s2, l.max_yaw_jerk_rad_s3);
    // the acceleration reaches its limit (the trapezoid's plateau)
    let peak = v.iter().map(|x| x.2).fold(0.0, f64::max);
    assert!((peak - 0.35).abs() < 1e-12, "peak {peak}");
}

#[test]
fn a_small_step_never_reaches_the_acceleration_limit() {
    // 0.05 m/s < a²/j: triangular profile, peak acceleration √(dv j) = 0.224 m/s², 0.447 s
    let r = step_response(-0.05, 0.0);
    let v: Vec<_> = r.iter().map(|x| (x.0, x.1, x.2)).collect();
    check_axis(&v, -0.05, 0.35, 1.0);
    let peak = v.iter().map(|x| x.2.abs()).fold(0.0, f64::max);
    assert!(
        peak < 0.35 && (peak - (0.05f64).sqrt()).abs() < 0.02,
        "peak {peak}"
    );
}

#[test]
fn a_stale_command_stream_stops_with_the_same_jerk_limit() {
    let l = limits();
    let mut s = CommandShaper::new(l).expect("limits");
    let mut prev_a = 0.0;
    let mut t = 0.0;
    let mut stopped = None;
    for k in 0..800 {
        t = k as f64 * DT;
        // commands only for the first 2 s: then the stream goes quiet
        let c = (t < 2.0).then_some(VelocityCommand {
            v_m_s: 0.45,
            omega_rad_s: 0.0,
            stamp_s: t,
        });
        let o = s.step(t, c, DT);
        let jerk = (o.accel_m_s2 - prev_a).abs() / DT;
        assert!(jerk <= 2.0 * l.max_jerk_m_s3 + 1e-9, "jerk {jerk} at {t}");
        if t > 2.0 + l.timeout_s + DT {
            assert_eq!(o.status, CommandStatus::TimedOut, "at {t}");
            assert!(o.accel_m_s2 <= 1e-12, "accelerating while stopping at {t}");
        }
        if o.v_m_s == 0.0 && t > 2.0 && stopped.is_none() {
            stopped = Some(t);
        }
        prev_a = o.accel_m_s2;
    }
    let t_stop = stopped.expect("never stopped");
    // the last command is stamped 1.99 s, stale after the timeout; from 0.45 m/s at rest the
    // stop takes the minimum time of the ramp (the shaper had reached 0.45 m/s by 1.64 s)
    let t_min = 1.99 + l.timeout_s + minimum_time_s(0.45, l.max_accel_m_s2, l.max_jerk_m_s3);
    assert!(
        (t_stop - t_min).abs() <= 3.0 * DT,
        "stopped at {t_stop} s, expected {t_min} s (t = {t})"
    );
}

#[test]
fn non_finite_inputs_hold_the_value_with_zero_rate() {
    assert_eq!(jerk_limited(0.1, 0.2, f64::NAN, 0.35, 1.0, DT), (0.1, 0.0));
    assert_eq!(
        jerk_limited(0.1, f64::INFINITY, 0.3, 0.35, 1.0, DT),
        (0.1, 0.0)
    );
    assert_eq!(jerk_limited(f64::NAN, 0.0, 0.3, 0.35, 1.0, DT), (0.0, 0.0));
    assert_eq!(jerk_limited(0.1, 0.2, 0.3, 0.35, 1.0, 0.0), (0.1, 0.0));
}

#[test]
fn jerk_limits_that_are_not_positive_are_refused_by_name() {
    for (field, set) in [
        ("max_jerk_m_s3", 0.0),
        ("max_yaw_jerk_rad_s3", -1.0),
        ("max_jerk_m_s3", f64::NAN),
    ] {
        let mut l = limits();
        if field == "max_jerk_m_s3" {
            l.max_jerk_m_s3 = set;
        } else {
            l.max_yaw_jerk_rad_s3 = set;
        }
        let e = CommandShaper::new(l).expect_err("bad jerk");
        assert_eq!(e.field, field, "{e}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// Any goal sequence: the rate stays within its bound, the rate changes by at most J dt per
    /// tick (2 J dt on a landing tick), and a goal held long enough is reached and held at rest.
    #[test]
    fn any_goal_sequence_keeps_the_limits_and_settles(
        goals in prop::collection::vec((-0.6f64..0.6, 1usize..120), 1..8),
        dt in 0.005f64..0.02,
        j in 0.3f64..4.0,
        a_max in 0.1f64..1.0,
    ) {
        let (mut v, mut r) = (0.0, 0.0);
        let mut schedule: Vec<f64> = Vec::new();
        for (g, n) in &goals {
            schedule.extend(std::iter::repeat_n(*g, *n));
        }
        let last = *schedule.last().expect("at least one goal");
        // the slowest return: from an overshoot of up to a²/(2j) past ±0.6 at the lowest rate
        let settle = ((1.2 + a_max * a_max / j) / a_max / dt + 4.0 * a_max / (j * dt)) as usize + 10;
        schedule.extend(std::iter::repeat_n(last, settle));
        for (k, g) in schedule.iter().enumerate() {
            let (v1, r1) = jerk_limited(v, r, *g, a_max, j, dt);
            prop_assert!(r1.abs() <= a_max * (1.0 + 1e-12), "rate {} at {}", r1, k);
            let landing = v1 == *g;
            let allowed = if landing { 2.0 * j * dt } else { j * dt };
            prop_assert!((r1 - r).abs() <= allowed * (1.0 + 1e-9) + 1e-15,
                "rate step {} > {} at {}", (r1 - r).abs(), allowed, k);
            prop_assert!(v1.is_finite() && r1.is_finite());
            v = v1;
            r = r1;
        }
        prop_assert_eq!(v, last);
        prop_assert_eq!(r, 0.0);
    }
}
