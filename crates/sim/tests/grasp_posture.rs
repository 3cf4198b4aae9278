//! The initial grasp (`ik::reach`): both hands on their handles, and the posture chosen away
//! from the joint stops. Regression: with the closest-residual rule the IK returned a grasp
//! whose shoulder joint (j2, range −2°…90°) sat 0.167 rad above its stop (0.201 now); in the constraint suite
//! the chair then pulled the arm onto the stop, and the stop's force — not the impedance law's —
//! put up to 3× the 80 N grasp limit on the handles (docs/impedance.md).
#![allow(missing_docs)]

use attendant_model::robot::RobotDescription;
use attendant_model::wheelchair::{WheelchairConfig, WheelchairModel};
use attendant_sim::{SimConfig, Simulator};

fn root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn regression_the_grasp_posture_sat_next_to_the_shoulder_stop() {
    let robot = RobotDescription::load(&root().join("config/robot/ballbot.toml")).expect("robot");
    for chair in ["empty", "occupied", "loaded"] {
        let cfg = WheelchairConfig::load(&root().join(format!("config/wheelchair/{chair}.toml")))
            .expect("chair");
        let model = WheelchairModel::new(cfg, 9.81).expect("chair model");
        let sim = Simulator::new(
            &robot,
            Some(model),
            SimConfig::default(),
            Vec::new(),
            Vec::new(),
            1,
        )
        .expect("sim");
        let plant = sim.plant();
        let st = sim.state();
        let d = plant.diagnostics();
        for s in 0..2 {
            // on the handle (to the body's equilibrium lean, set after the last reach: 0.5 mm)
            let gap = (d.handle_position_i_m[s] - d.ee_position_i_m[s]).norm();
            assert!(gap < 2e-3, "{chair} arm {s}: hand {gap} m from its handle");
            let (worst, margin) = plant.nearest_arm_stops(&st.q)[s];
            println!("{chair} arm {s}: nearest stop j{worst}, {margin:.3} rad away");
            // measured 0.201 rad for every chair (j2); the closest-residual rule gave 0.166–0.167
            assert!(
                margin > 0.19,
                "{chair} arm {s}: j{worst} {margin} rad from its stop"
            );
        }
    }
}
