//! Closed-loop pushing on the simulator: Fig. 6 (steering reduces the lateral lean) and the
//! paper's experiments never make the robot fall.
#![allow(missing_docs)]

use std::path::Path;

use attendant_experiments::command::Segment;
use attendant_experiments::paper::{Variant, pushing_scenario, record, two_minute_drive_segments};
use attendant_experiments::scenario::{ParameterSource, Scenario};

fn template() -> Scenario {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    Scenario::load(&root.join("config/scenarios/push_step_occupied.toml")).expect("template")
}

fn seg(from_s: f64, v_m_s: f64, omega_rad_s: f64) -> Segment {
    Segment {
        from_s,
        v_m_s,
        omega_rad_s,
        ramp_s: 0.0,
    }
}

#[test]
fn fig6_steering_makes_the_lateral_lean_smaller() {
    // a curve at 0.3 m/s and 0.2 rad/s with the loaded chair, steering on and off
    let segments = vec![seg(1.0, 0.3, 0.0), seg(5.0, 0.3, 0.2)];
    let mut peak = [0.0_f64; 2];
    let mut mean = [0.0_f64; 2];
    let mut yaw = [0.0_f64; 2];
    for (k, steering) in [true, false].into_iter().enumerate() {
        let mut sc = pushing_scenario(
            &template(),
            "fig6",
            "loaded",
            Variant::BOTH[1],
            segments.clone(),
            12.0,
            ParameterSource::Truth,
        )
        .expect("scenario");
        let p = sc.pushing.as_mut().expect("pushing");
        // a wide lateral bound, so that the comparison shows the demand and not the bound
        p.tuning.lateral_lean_limit_rad = 0.05;
        if !steering {
            p.steering.beta_limit_deg = 0.01;
        }
        let (s, summary) = record(&sc).expect("run");
        assert!(!summary.fallen);
        peak[k] = s
            .lean
            .iter()
            .filter(|l| l.0 > 5.0)
            .map(|l| l.2.abs())
            .fold(0.0, f64::max);
        let turning: Vec<f64> = s
            .lean
            .iter()
            .filter(|l| l.0 > 7.0)
            .map(|l| l.2.abs())
            .collect();
        mean[k] = turning.iter().sum::<f64>() / turning.len() as f64;
        let w: Vec<f64> = s
            .yaw_rate
            .iter()
            .filter(|x| x.0 > 9.0)
            .map(|x| x.1)
            .collect();
        yaw[k] = w.iter().sum::<f64>() / w.len() as f64;
    }
    println!(
        "|φ_y| during the curve: peak with steering {:.2}°, without {:.2}°; mean in the steady curve {:.3}° / {:.3}°; yaw rate reached {:.3} / {:.3} rad/s",
        peak[0].to_degrees(),
        peak[1].to_degrees(),
        mean[0].to_degrees(),
        mean[1].to_degrees(),
        yaw[0],
        yaw[1]
    );
    assert!(
        peak[0] <= peak[1] + 1e-3,
        "steering must not raise the peak lateral lean: {peak:?}"
    );
    // in the steady curve steering carries most of the turn: 0.198° of lateral lean against
    // 0.347° without (the filtered heading reference trails the bearing in a steady curve and the
    // lateral lean takes up the misalignment: 0.044° / 0.368° with a reference jumping to the
    // axle's bearing each tick; docs/pushing.md)
    assert!(
        mean[0] < 0.7 * mean[1],
        "steering must reduce the lateral lean in the curve: {mean:?}"
    );
    // both still turn the chair
    assert!(yaw[0] > 0.1 && yaw[1] > 0.1, "{yaw:?}");
}

#[test]
fn the_robot_never_falls_in_the_papers_experiments() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let (rows, series) =
        attendant_experiments::paper::run_all(&root, ParameterSource::Truth, None, |_| {})
            .expect("experiments");
    assert_eq!(series.len(), 4 * Variant::WITH_PAPER.len());
    for r in rows.iter().filter(|r| r.figure == "fell") {
        assert_eq!(
            r.ours,
            Some(0.0),
            "{} / {} fell",
            r.experiment,
            r.formulation
        );
    }
    // the top-speed rows reach the paper's 0.45 m/s within 5 % (the formulations with additions;
    // the paper's law alone, which has no velocity feedback, is a row to compare against)
    for r in rows
        .iter()
        .filter(|r| r.figure == "mean speed" && r.formulation != "paper")
    {
        let v = r.ours.expect("value");
        assert!((v - 0.45).abs() < 0.0225, "{}: {v}", r.formulation);
    }
    // regression: the quasi-static formulations' yaw loop (orbit feed-forward on the measured yaw
    // rate, β held below 0.1 m/s, yaw conditional integration, one yaw integral turning in place
    // and one at speed) with β kept within 1° of the chair (`steering.lead_limit_deg`) turns the
    // 34.6 kg chair in place above 0.29 of 0.3 rad/s, holds the 0.3 rad/s turn at 0.45 m/s within
    // 0.03 rad/s and keeps the occupied 0.18 rad/s step's overshoot below 20 % (measured in
    // docs/experiments.md); without the yaw loop they turned in place at 0.221 rad/s and overshot
    // the step by 73–74 %
    for r in rows
        .iter()
        .filter(|r| r.formulation == "baseline" || r.formulation == "constrained")
    {
        let v = r.ours;
        if r.experiment.starts_with("34.6 kg: turning in place") && r.figure == "mean yaw rate" {
            let w = v.expect("value");
            assert!(w > 0.29, "{}: turning in place at {w} rad/s", r.formulation);
        }
        if r.experiment
            .starts_with("34.6 kg: 0.3 rad/s held at 0.45 m/s")
        {
            let w = v.expect("value");
            assert!(
                (w - 0.3).abs() < 0.03,
                "{}: the 0.3 rad/s turn at 0.45 m/s at {w} rad/s",
                r.formulation
            );
        }
        if r.experiment.starts_with("occupied: 0.18 rad/s step") && r.figure == "overshoot" {
            let o = v.expect("value");
            assert!(
                o < 20.0,
                "{}: occupied yaw step overshoot {o} %",
                r.formulation
            );
        }
    }
    // regression: a heading reference that jumps each tick to the axle's bearing turns the MPC's
    // body with its own lateral sway — the ball's non-minimum-phase swing moves the bearing by
    // degrees when the lateral lean changes, and the hand targets turn with the reference (the
    // occupied yaw step overshot by 28 %, Fig. 5's x mismatch was 1.6 cm, turning in place ran at
    // 0.231 rad/s). With the bearing closed over τ = 1 s within ±3° the MPC keeps the bounds below
    // (docs/pushing.md; measured in docs/experiments.md)
    let mut checked = 0;
    for r in rows.iter().filter(|r| r.formulation == "mpc") {
        let v = r.ours;
        if r.experiment.starts_with("occupied: 0.18 rad/s step") && r.figure == "overshoot" {
            let o = v.expect("value");
            assert!(o < 15.0, "mpc: occupied yaw step overshoot {o} %");
            checked += 1;
        }
        if r.experiment.starts_with("Fig. 5") && r.figure == "max hand mismatch x" {
            let x = v.expect("value");
            assert!(x <= 0.011, "mpc: Fig. 5 x mismatch {x} m (paper 0.011)");
            checked += 1;
        }
        if r.experiment.starts_with("34.6 kg: turning in place") && r.figure == "mean yaw rate" {
            let w = v.expect("value");
            assert!(w > 0.25, "mpc: turning in place at {w} rad/s");
            checked += 1;
        }
    }
    assert_eq!(checked, 3, "a row the MPC checks name was renamed");
}

/// Regression: with EKF parameters the baseline made the robot fall (occupied steps, 34.6 kg
/// top speed). Root cause: the controller's output clamp applied the forward-lean bound to both
/// axes, so the baseline (which has no constraint rows) could command up to 6.9° of lateral lean
/// and jump the lean in one tick when the identified parameters jumped; the lateral bound
/// (1.7°) and the lean-rate bound now hold for every formulation.
#[test]
fn the_robot_never_falls_with_online_identification() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let (rows, _) =
        attendant_experiments::paper::run_all(&root, ParameterSource::Ekf, None, |_| {})
            .expect("experiments");
    for r in rows.iter().filter(|r| r.figure == "fell") {
        assert_eq!(
            r.ours,
            Some(0.0),
            "{} / {} fell",
            r.experiment,
            r.formulation
        );
    }
    // the identification produces a mass, and it is the right order of magnitude
    for r in rows.iter().filter(|r| r.figure == "steady-state error") {
        let e = r.ours.expect("value");
        assert!(e.is_finite() && e < 30.0, "{}: {e} kg", r.experiment);
    }
}

/// Regression: the runner ticked the command/pushing layer at a hard-coded 100 Hz and ignored
/// the pushing config's `rate_hz`. Counts the shaped command's updates during the speed ramp.
#[test]
fn the_pushing_rate_in_the_config_sets_the_command_tick() {
    let mut updates = Vec::new();
    for rate_hz in [100.0, 50.0] {
        let mut sc = pushing_scenario(
            &template(),
            "rate",
            "loaded",
            Variant::BOTH[0],
            vec![seg(0.5, 0.2, 0.0)],
            1.0,
            ParameterSource::Truth,
        )
        .expect("scenario");
        sc.pushing.as_mut().expect("pushing").rate_hz = rate_hz;
        let mut runner = attendant_experiments::runner::Runner::new(&sc).expect("runner");
        let mut last = *runner.shaped_command();
        let mut n = 0_u32;
        while runner.step() {
            let t = runner.sim().state().time_s;
            let now = *runner.shaped_command();
            if (0.5..0.8).contains(&t) && now != last {
                n += 1;
            }
            last = now;
        }
        updates.push(n);
    }
    // 0.3 s of ramp: 30 updates at 100 Hz, 15 at 50 Hz (±1 for the window's edges)
    assert!(
        (29..=31).contains(&updates[0]),
        "100 Hz: {} updates",
        updates[0]
    );
    assert!(
        (14..=16).contains(&updates[1]),
        "50 Hz: {} updates",
        updates[1]
    );
}

/// Regression: with an acceleration-only command ramp every deceleration of the command was a step
/// of the lean, and a balancing robot leans back by first rolling its ball forward — so the
/// 34.6 kg chair (baseline) sped *up* from 0.29 to 0.43 m/s when the command went from 0.30 to
/// 0.25 m/s, and from 0.24 to 0.39 m/s when it stopped (docs/command-shaping.md). With the
/// jerk-limited command: 0.285 → 0.352 and 0.237 → 0.320 m/s. The bound sits between the two.
#[test]
fn regression_a_switched_deceleration_pushed_the_chair_faster() {
    let sc = pushing_scenario(
        &template(),
        "decelerations",
        "loaded",
        Variant::BOTH[0],
        vec![seg(1.0, 0.3, 0.0), seg(5.0, 0.25, 0.2), seg(9.0, 0.0, 0.0)],
        11.0,
        ParameterSource::Truth,
    )
    .expect("scenario");
    let (s, summary) = record(&sc).expect("run");
    assert!(!summary.fallen);
    let speed_at = |t0: f64| {
        s.speed
            .iter()
            .find(|(t, _)| *t >= t0)
            .map(|x| x.1)
            .expect("sample")
    };
    let peak_in = |a: f64, b: f64| {
        s.speed
            .iter()
            .filter(|(t, _)| *t >= a && *t < b)
            .map(|x| x.1)
            .fold(f64::NEG_INFINITY, f64::max)
    };
    for (t0, t1) in [(5.0, 6.0), (9.0, 10.5)] {
        let before = speed_at(t0);
        let overspeed = peak_in(t0, t1) - before;
        eprintln!(
            "deceleration at {t0} s: {before:.3} m/s, peak {:.3} m/s",
            before + overspeed
        );
        assert!(
            overspeed < 0.11,
            "the chair sped up by {overspeed:.3} m/s after the command slowed at {t0} s"
        );
    }
}

/// Regression (Fig. 5): the hands' targets, turned by β, ran ahead of a chair its casters held.
/// Restarting straight after a stop that followed a turn, β ramped from 11° toward 0 while the
/// chair stayed at 12° for ≈ 1 s: the impedance errors' x difference reached 3.9 cm (baseline)
/// and 3.5 cm (constrained) at 26.2 s of the 2-minute drive (paper ≤ 1.1 cm). With β kept within
/// `lead_limit_deg` = 1° of the chair's measured angle: 1.85 cm here and over the whole drive
/// (0.5°: 1.2 cm, but it left the steady curve of Fig. 6 to the lateral lean).
#[test]
fn regression_hand_targets_ran_ahead_of_the_chair_after_a_turn() {
    // the drive's first two cycles and its third start
    let mut segments = two_minute_drive_segments(2);
    segments.push(seg(25.0, 0.3, 0.0));
    for v in Variant::BOTH {
        let sc = pushing_scenario(
            &template(),
            "fig5",
            "loaded",
            v,
            segments.clone(),
            28.0,
            ParameterSource::Truth,
        )
        .expect("scenario");
        let (s, summary) = record(&sc).expect("run");
        let worst = s
            .hand_mismatch
            .iter()
            .map(|m| m.1.abs())
            .fold(0.0, f64::max);
        eprintln!("{}: worst hand x mismatch {worst:.4} m", v.name());
        assert!(!summary.fallen);
        assert!(worst < 0.022, "{}: x mismatch {worst} m", v.name());
    }
}
