//! A floor change (`Disturbance::FloorChange`) multiplies the chair's rolling resistance at its
//! time, once, and leaves everything else of the chair as it was.
#![allow(missing_docs)]

use attendant_model::robot::RobotDescription;
use attendant_model::wheelchair::{WheelchairConfig, WheelchairModel, WheelchairSpeed};
use attendant_sim::{Disturbance, SimConfig, Simulator};

fn root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn resistance_n(sim: &Simulator) -> f64 {
    let chair = sim.plant().chair().expect("chair");
    chair
        .rolling_resistance(WheelchairSpeed {
            forward_m_s: 0.3,
            yaw_rate_rad_s: 0.0,
        })
        .x
}

#[test]
fn the_chairs_rolling_resistance_changes_at_the_floor_change() {
    let robot = RobotDescription::load(&root().join("config/robot/ballbot.toml")).expect("robot");
    let chair =
        WheelchairConfig::load(&root().join("config/wheelchair/occupied.toml")).expect("chair");
    let chair = WheelchairModel::new(chair, robot.config.gravity_m_s2).expect("chair model");
    let floor = vec![Disturbance::FloorChange {
        at_s: 0.02,
        rolling_resistance_scale: 3.0,
    }];
    let mut sim = Simulator::new(
        &robot,
        Some(chair.clone()),
        SimConfig::default(),
        floor,
        Vec::new(),
        1,
    )
    .expect("sim");
    let before = resistance_n(&sim);
    assert!(before > 1.0, "{before}");
    let mut changed_at = None;
    for _ in 0..50 {
        let t = sim.state().time_s;
        sim.advance();
        let now = resistance_n(&sim);
        if t < 0.02 - 1e-9 {
            assert_eq!(now, before, "changed early, at {t} s");
        } else {
            changed_at.get_or_insert(t);
            assert!(
                (now - 3.0 * before).abs() < 1e-9 * before,
                "{now} vs 3 × {before}"
            );
        }
    }
    let changed_at = changed_at.expect("the floor changed");
    assert!((changed_at - 0.02).abs() < 1e-9, "{changed_at}");
    // only the friction changed
    let after = sim.plant().chair().expect("chair").config();
    assert_eq!(after.mass, chair.config().mass);
    assert_eq!(after.geometry, chair.config().geometry);
    assert_eq!(
        after.friction.bearing_mu_s_per_m,
        chair.config().friction.bearing_mu_s_per_m
    );
}
