//! Heading that recovers: a sideways shove that turns the chair is corrected back to the heading
//! the command asked for (the integral of the commanded yaw rate). Issue goal: within 2° in at
//! most 3 s after a 100 N·s sideways impulse.
#![allow(missing_docs)]

use std::path::Path;

use attendant_experiments::Runner;
use attendant_experiments::command::Segment;
use attendant_experiments::paper::{Variant, pushing_scenario};
use attendant_experiments::scenario::{ParameterSource, Scenario};
use attendant_sim::Disturbance;

fn template() -> Scenario {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    Scenario::load(&root.join("config/scenarios/push_step_occupied.toml")).expect("template")
}

/// What the chair's heading did after a shove.
#[derive(Debug, Clone, Copy)]
struct Recovery {
    /// Largest |heading error|, rad.
    worst_rad: f64,
    /// Time from the end of the shove until the error stays within 2°, s (NaN: never).
    within_2deg_s: f64,
    /// Error at the end of the run, rad.
    final_rad: f64,
}

/// Drives the occupied chair straight at 0.2 m/s and shoves the robot's body (1 m up) or the
/// chair sideways with `impulse_n_s` over 1 s from 5 s; the heading error is the chair's
/// heading minus its start (the command asks for no turn).
fn shove(v: Variant, on_chair: bool, impulse_n_s: f64) -> Recovery {
    let mut sc = pushing_scenario(
        &template(),
        "heading_recovery",
        "occupied",
        v,
        vec![Segment {
            from_s: 1.0,
            v_m_s: 0.2,
            omega_rad_s: 0.0,
            ramp_s: 0.0,
        }],
        16.0,
        ParameterSource::Truth,
    )
    .expect("scenario");
    let force = impulse_n_s / 1.0;
    sc.file.disturbances = vec![if on_chair {
        Disturbance::ChairPush {
            start_s: 5.0,
            duration_s: 1.0,
            force_w_n: [0.0, force],
        }
    } else {
        Disturbance::BodyPush {
            start_s: 5.0,
            duration_s: 1.0,
            force_i_n: [0.0, force, 0.0],
            height_m: 1.0,
        }
    }];
    let mut r = Runner::new(&sc).expect("runner");
    let heading0 = r.sim().state().chair.heading_rad;
    let (mut worst, mut last_outside, mut last) = (0.0_f64, 6.0_f64, 0.0);
    while r.step() {
        let st = r.sim().state();
        let e = st.chair.heading_rad - heading0;
        worst = worst.max(e.abs());
        if e.abs() > 2f64.to_radians() {
            last_outside = st.time_s;
        }
        last = e;
    }
    assert!(!r.summary().fallen, "{} fell", v.name());
    let end_s = r.sim().state().time_s;
    Recovery {
        worst_rad: worst,
        within_2deg_s: if end_s - last_outside > 1.0 {
            (last_outside - 6.0).max(0.0)
        } else {
            f64::NAN
        },
        final_rad: last,
    }
}

fn report(v: Variant, on_chair: bool, impulse_n_s: f64) -> Recovery {
    let r = shove(v, on_chair, impulse_n_s);
    println!(
        "{} {impulse_n_s} N·s on the {}: worst {:.2}°, within 2° {:.2} s after, end {:.2}°",
        v.name(),
        if on_chair { "chair" } else { "robot" },
        r.worst_rad.to_degrees(),
        r.within_2deg_s,
        r.final_rad.to_degrees()
    );
    r
}

/// Measured: 100 N·s on the chair turns it 9–21°; back within 2° in 0.5–1.8 s.
#[test]
fn a_sideways_shove_on_the_chair_is_turned_back_within_2_degrees_in_3_s() {
    for v in Variant::ALL {
        let r = report(v, true, 100.0);
        assert!(r.within_2deg_s <= 3.0, "{}: {r:?}", v.name());
        assert!(
            r.final_rad.abs() < 0.5f64.to_radians(),
            "{}: {r:?}",
            v.name()
        );
    }
}

/// Measured: 100 N·s on the robot's upper body drags the handles sideways and turns the chair
/// 47–66° (the hold adds at most 0.2 rad/s): back within 2° in 5.0–7.2 s, within 0.4° at the end.
#[test]
fn a_sideways_shove_on_the_robot_is_turned_back() {
    for v in Variant::ALL {
        let r = report(v, false, 100.0);
        assert!(r.within_2deg_s <= 8.0, "{}: {r:?}", v.name());
        assert!(r.final_rad.abs() < 1f64.to_radians(), "{}: {r:?}", v.name());
    }
}

/// The mechanism the heading hold fixes: tracking the yaw *rate* alone, the heading the shove
/// left is kept (the paper's law: 57° after 100 N·s on the robot, 5° on the chair).
#[test]
fn without_a_heading_loop_a_shove_leaves_the_chair_turned() {
    let r = report(Variant::PAPER, false, 100.0);
    assert!(r.final_rad.abs() > 20f64.to_radians(), "{r:?}");
    assert!(r.within_2deg_s.is_nan(), "{r:?}");
}
