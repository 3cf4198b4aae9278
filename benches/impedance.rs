//! criterion benchmark of one arm's impedance step (Eq. 3–4, 1 kHz on the robot), at the grasp
//! posture (the task-inertia cap inactive) and at a near-singular posture (active; the 3×3
//! eigen-decomposition runs in both). `cargo bench --bench impedance`.
#![allow(missing_docs)]

use std::hint::black_box;
use std::path::Path;

use attendant_control::impedance::{BodyState, EeTarget, ImpedanceController, ImpedanceInput};
use attendant_control::lowlevel::LowLevelConfig;
use attendant_model::robot::{RobotDescription, Side};
use criterion::{Criterion, criterion_group, criterion_main};

fn impedance(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let robot = RobotDescription::load(&root.join("config/robot/ballbot.toml")).expect("robot");
    let cfg: LowLevelConfig = toml::from_str(
        &std::fs::read_to_string(root.join("config/controller/lowlevel.toml")).expect("cfg"),
    )
    .expect("parse");
    let grasp = [0.19, 0.16, -0.19, 1.15, -0.30, 0.43, 0.20];
    let singular = [0.74, -0.09, -0.07, 0.33, 0.06, 0.33, -0.004];
    for (name, q) in [("grasp", grasp), ("near_singular", singular)] {
        let mut arm =
            ImpedanceController::new(cfg.impedance, &robot, Side::Left, &grasp).expect("arm");
        let body = BodyState {
            lean_x_rad: 0.01,
            yaw_rate_rad_s: 0.05,
            ..Default::default()
        };
        let x = arm.ee_position_h_m(&body, &q);
        let input = ImpedanceInput {
            q_rad: q,
            qd_rad_s: [0.05, -0.02, 0.01, 0.03, 0.0, -0.01, 0.02],
            joints_valid: true,
            body,
            target: EeTarget {
                position_h_m: [x[0] + 0.03, x[1] - 0.01, x[2]],
                ..Default::default()
            },
            posture_rad: grasp,
            partner: None,
        };
        c.bench_function(&format!("impedance_step_one_arm_{name}"), |b| {
            b.iter(|| black_box(arm.step(black_box(&input), 1e-3)))
        });
        // what the relative impedance adds per arm and tick: the error it shares
        c.bench_function(&format!("impedance_tracking_error_one_arm_{name}"), |b| {
            b.iter(|| black_box(arm.tracking_error(black_box(&input))))
        });
    }
}

criterion_group!(benches, impedance);
criterion_main!(benches);
