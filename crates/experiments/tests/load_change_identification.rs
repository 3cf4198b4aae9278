//! Online identification across a sudden load change, on the multibody simulator with the EKF
//! in the loop (`parameters = "ekf"`): a person of 67.6 kg sits down in the empty chair
//! (11.8 → 79.4 kg) or stands up from the occupied one (79.4 → 11.8 kg). In the stopped chair
//! (the usual case) the new load must be identified — the published mass within 5 % of the
//! truth — within 5 s of pushing again; in the moving chair the change must be detected within
//! 1 s and the old load's parameters replaced by better ones (docs/estimation.md "Load
//! changes"). The shipped scenarios without a load change must detect none.
#![allow(missing_docs)]

use attendant_experiments::{Runner, Scenario};
use attendant_model::wheelchair::WheelchairMass;
use attendant_sim::Disturbance;

const EMPTY: WheelchairMass = WheelchairMass {
    total_mass_kg: 11.8,
    com_x_m: 0.12,
    com_y_m: 0.0,
    yaw_inertia_com_kg_m2: 1.32,
};
const OCCUPIED: WheelchairMass = WheelchairMass {
    total_mass_kg: 79.4,
    com_x_m: 0.145,
    com_y_m: 0.0,
    yaw_inertia_com_kg_m2: 3.37,
};

/// What a run shows of the identification after the load change.
#[derive(Debug)]
struct Outcome {
    /// Time from `from_s` to the published mass staying within 5 % of the truth, s.
    within_5pct_s: Option<f64>,
    /// Worst relative error of the published mass over the last 2 s.
    worst_end: f64,
    /// Relative error of the published mass just before the change (the old load's).
    stale_error: f64,
    /// Load changes the EKF detected.
    detected: u32,
    /// When the first was detected, s after the change.
    detected_after_s: Option<f64>,
}

/// Pushes the `start` chair preset (EKF in the loop) with `segments`, the load becoming
/// `after` at `change_s`; the 5 % time counts from `from_s`.
fn run(
    start: &str,
    after: WheelchairMass,
    change_s: f64,
    from_s: f64,
    segments: Vec<attendant_experiments::command::Segment>,
    duration_s: f64,
) -> Outcome {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut sc =
        Scenario::load(&root.join("config/scenarios/push_load_change.toml")).expect("scenario");
    sc.file.wheelchair = Some(format!("config/wheelchair/{start}.toml"));
    sc.file.parameters = attendant_experiments::scenario::ParameterSource::Ekf;
    sc.file.duration_s = duration_s;
    sc.file.disturbances = vec![Disturbance::LoadChange {
        at_s: change_s,
        mass: after,
    }];
    if let Some(attendant_experiments::command::CommandProfile::Segments { segments: s, .. }) =
        sc.file.command.as_mut()
    {
        *s = segments;
    }
    let sc = Scenario::from_file(sc.file.clone(), &sc.path, &sc.root).expect("rebuilt");
    let mut r = Runner::new(&sc).expect("runner");
    let truth = after.total_mass_kg;
    let mut out = Outcome {
        within_5pct_s: None,
        worst_end: 0.0,
        stale_error: 0.0,
        detected: 0,
        detected_after_s: None,
    };
    let mut inside_since: Option<f64> = None;
    while r.step() {
        let t = r.sim().state().time_s;
        let detected = r
            .identification()
            .and_then(|id| id.ekf_output())
            .map_or(0, |o| o.load_changes);
        let err = (r.parameters().mass_kg - truth).abs() / truth;
        if t < change_s {
            out.stale_error = err;
            continue;
        }
        if detected > out.detected && out.detected_after_s.is_none() {
            out.detected_after_s = Some(t - change_s);
        }
        out.detected = detected;
        if t >= from_s {
            if err <= 0.05 {
                inside_since.get_or_insert(t);
            } else {
                inside_since = None;
            }
        }
        if t > duration_s - 2.0 {
            out.worst_end = out.worst_end.max(err);
        }
    }
    assert!(!r.summary().fallen, "fell");
    out.within_5pct_s = inside_since.map(|t| t - from_s);
    out
}

fn seg(from_s: f64, v_m_s: f64, omega_rad_s: f64) -> attendant_experiments::command::Segment {
    attendant_experiments::command::Segment {
        from_s,
        v_m_s,
        omega_rad_s,
        ramp_s: 0.0,
    }
}

/// The common case: the chair stops, the person sits down (or stands up), the pushing goes on.
/// At rest nothing shows the change; the first push does (the model expects the old load's
/// acceleration), and its acceleration identifies the new load.
fn at_rest(start: &str, after: WheelchairMass) -> Outcome {
    let segments = vec![
        seg(1.0, 0.3, 0.0),
        seg(4.0, 0.0, 0.0),
        seg(8.0, 0.3, 0.0),
        seg(13.0, 0.3, 0.15),
    ];
    run(start, after, 6.5, 8.0, segments, 17.0)
}

/// The load changing while the chair cruises at 0.3 m/s (a turn 3 s later).
fn moving(start: &str, after: WheelchairMass) -> Outcome {
    let segments = vec![seg(1.0, 0.3, 0.0), seg(9.0, 0.3, 0.15)];
    run(start, after, 6.0, 6.0, segments, 15.0)
}

#[test]
fn a_person_sitting_down_in_the_stopped_chair_is_identified_within_5_s_of_pushing() {
    let o = at_rest("empty", OCCUPIED);
    println!("sits down at rest (11.8 → 79.4 kg): {o:?}");
    assert!(o.detected >= 1, "{o:?}");
    assert!(o.within_5pct_s.is_some_and(|t| t <= 5.0), "{o:?}");
    assert!(o.worst_end <= 0.05, "{o:?}");
}

#[test]
fn a_person_standing_up_from_the_stopped_chair_is_identified_within_5_s_of_pushing() {
    let o = at_rest("occupied", EMPTY);
    println!("stands up at rest (79.4 → 11.8 kg): {o:?}");
    assert!(o.detected >= 1, "{o:?}");
    assert!(o.within_5pct_s.is_some_and(|t| t <= 5.0), "{o:?}");
    assert!(o.worst_end <= 0.05, "{o:?}");
}

#[test]
fn a_load_change_in_the_moving_chair_is_detected_and_the_old_load_replaced() {
    for (start, after) in [("empty", OCCUPIED), ("occupied", EMPTY)] {
        let o = moving(start, after);
        println!("{start} → {} kg while moving: {o:?}", after.total_mass_kg);
        assert!(o.detected_after_s.is_some_and(|t| t < 1.0), "{o:?}");
        assert!(o.worst_end < 0.5 * o.stale_error, "{o:?}");
    }
}

/// No false alarm: the shipped pushing scenarios with the EKF in the loop and no load change —
/// steps from rest, turns, stops, top speed, turning in place — detect none.
#[test]
fn no_load_change_is_detected_where_there_is_none() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    for name in [
        "push_steps_empty",
        "push_steps_occupied_ekf",
        "push_loaded_top_speed",
        "push_turn_in_place",
        "push_body_disturbance",
    ] {
        let mut sc =
            Scenario::load(&root.join(format!("config/scenarios/{name}.toml"))).expect("scenario");
        sc.file.parameters = attendant_experiments::scenario::ParameterSource::Ekf;
        let sc = Scenario::from_file(sc.file.clone(), &sc.path, &sc.root).expect("rebuilt");
        let mut r = Runner::new(&sc).expect("runner");
        let mut peak = 0.0_f64;
        while r.step() {
            if let Some(o) = r.identification().and_then(|id| id.ekf_output()) {
                peak = peak.max(o.load_change_statistic);
            }
        }
        let detected = r
            .identification()
            .and_then(|id| id.ekf_output())
            .map_or(0, |o| o.load_changes);
        println!("{name}: load changes detected {detected}, peak statistic {peak:.1} σ");
        assert_eq!(detected, 0, "{name}");
    }
}
