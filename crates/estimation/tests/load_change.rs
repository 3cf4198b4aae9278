//! The shipped EKF's load-change detector (`LoadChangeConfig`) in open loop on the truth model: the
//! chair follows the persistently exciting speed profile of `support::desired_motion`, pushed
//! by the truth model's inverse dynamics; at 40 s the load changes (the truth model is swapped)
//! and the same motion then needs another wrench. The detector must fire within 2 s of the
//! change and the estimate be within 5 % of the new mass within 5 s; without a change it must
//! stay silent over 120 s (three noise seeds each).
#![allow(missing_docs)]

mod support;

use attendant_estimation::{WheelchairEkf, WheelchairEkfConfig};
use attendant_model::wheelchair::WheelchairModel;
use support::{ChairSim, SimNoise, chair_config};

const DT_S: f64 = 0.01;
const CHANGE_S: f64 = 40.0;

/// The shipped EKF (`config/controller/identification.toml`'s `[ekf]`, its load-change detector
/// included) for a chair with this rear track.
fn ekf(rear_track_m: f64) -> WheelchairEkf {
    let text =
        std::fs::read_to_string(support::repo_root().join("config/controller/identification.toml"))
            .expect("identification.toml");
    let mut table: toml::Table = toml::from_str(&text).expect("toml");
    let mut ekf = table.remove("ekf").expect("[ekf]");
    let t = ekf.as_table_mut().expect("table");
    t.insert("rear_track_m".into(), toml::Value::Float(rear_track_m));
    t.insert(
        "gravity_m_s2".into(),
        toml::Value::Float(attendant_model::STANDARD_GRAVITY_M_S2),
    );
    let cfg: WheelchairEkfConfig = ekf.try_into().expect("[ekf]");
    assert!(
        cfg.load_change.is_some(),
        "the shipped EKF detects load changes"
    );
    WheelchairEkf::new(cfg).expect("ekf")
}

/// Runs `from` (then `to` from [`CHANGE_S`], if given) for `duration_s`; returns the detection
/// times and the first time after the change from which the mass stays within 5 %.
fn run(from: &str, to: Option<&str>, duration_s: f64, seed: u64) -> (Vec<f64>, Option<f64>, f64) {
    let mut sim = ChairSim::new(chair_config(from, 0.01), SimNoise::TRACKER, seed);
    let mut f = ekf(sim.model.config().geometry.rear_track_m);
    let after = to.map(|p| {
        WheelchairModel::new(
            chair_config(p, 0.01),
            attendant_model::STANDARD_GRAVITY_M_S2,
        )
        .expect("model")
    });
    let truth_after = after
        .as_ref()
        .map_or(sim.model.parameters().mass_kg, |m| m.parameters().mass_kg);
    let mut detections = Vec::new();
    let mut seen = 0;
    let mut inside_since: Option<f64> = None;
    let mut last_mass = 0.0;
    let n = (duration_s / DT_S).round() as usize;
    for _ in 0..n {
        if let (Some(m), true) = (&after, (sim.t - CHANGE_S).abs() < 0.5 * DT_S) {
            sim.model = m.clone();
        }
        let input = sim.input();
        let o = f.step(&input, DT_S);
        if o.load_changes > seen {
            seen = o.load_changes;
            detections.push(sim.t);
        }
        last_mass = o.parameters.phi[0];
        if sim.t >= CHANGE_S {
            if (last_mass / truth_after - 1.0).abs() <= 0.05 {
                inside_since.get_or_insert(sim.t - CHANGE_S);
            } else {
                inside_since = None;
            }
        }
        sim.advance(DT_S, 5);
    }
    (detections, inside_since, last_mass)
}

#[test]
fn a_load_change_is_detected_within_2_s_and_identified_within_5_s() {
    let mut failed = Vec::new();
    for (from, to) in [
        ("empty", "occupied"),
        ("occupied", "empty"),
        ("loaded", "occupied"),
    ] {
        for seed in [1, 2, 3] {
            let (det, within, m) = run(from, Some(to), 60.0, seed);
            println!(
                "{from} → {to}, seed {seed}: detected at {det:?} s, mass within 5 % {within:?} s after the change, end {m:.1} kg"
            );
            let first_after = det.iter().find(|&&t| t >= CHANGE_S).copied();
            let ok = det.iter().all(|&t| t >= CHANGE_S)
                && first_after.is_some_and(|t| t - CHANGE_S < 2.0)
                && within.is_some_and(|t| t <= 5.0);
            if !ok {
                failed.push((from, to, seed));
            }
        }
    }
    assert!(failed.is_empty(), "{failed:?}");
}

#[test]
fn no_load_change_is_detected_without_one() {
    for preset in ["empty", "loaded", "occupied"] {
        for seed in [1, 2, 3] {
            let (det, _, m) = run(preset, None, 120.0, seed);
            println!("{preset}, seed {seed}: detections {det:?}, end mass {m:.1} kg");
            assert!(det.is_empty(), "{preset} seed {seed}: {det:?}");
        }
    }
}
