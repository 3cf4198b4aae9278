//! One pushing-controller tick (steering + formulation update + solve) per formulation and
//! solver, updated in place; plus the percentile spread of the Clarabel tick (criterion reports
//! means; the p99 is printed from 20 000 timed ticks). `cargo bench --bench pushing`.
#![allow(missing_docs)]

use std::hint::black_box;
use std::path::Path;

use attendant_control::command::ShapedCommand;
use attendant_control::pushing::{
    FormulationKind, PushingController, PushingControllerConfig, PushingControllerInput,
    RobotPushParams, SolverKind,
};
use attendant_interface::{ChairTracking, Sample};
use attendant_model::wheelchair::{WheelchairConfig, WheelchairModel};
use criterion::{Criterion, criterion_group, criterion_main};

fn make(f: FormulationKind, s: SolverKind) -> (PushingController, WheelchairModel) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let name = f.name();
    let mut cfg: PushingControllerConfig = attendant_experiments::scenario::load_pushing_config(
        root,
        &root.join(format!("config/controller/pushing_{name}.toml")),
    )
    .expect("cfg");
    cfg.solver = s;
    let chair = WheelchairModel::new(
        WheelchairConfig::load(&root.join("config/wheelchair/occupied.toml")).expect("chair"),
        9.81,
    )
    .expect("model");
    let robot = RobotPushParams {
        mass_kg: 94.3,
        com_distance_m: 0.834,
        ball_radius_m: 0.105838,
        gravity_m_s2: 9.81,
        impedance_stiffness_n_per_m: [600.0, 600.0],
    };
    (
        PushingController::new(cfg, robot, chair.config().geometry, chair.parameters()).expect("c"),
        chair,
    )
}

fn input(k: u64, chair: &WheelchairModel) -> PushingControllerInput {
    let t = k as f64 * 0.01;
    PushingControllerInput {
        time_s: t,
        chair: Sample {
            value: ChairTracking {
                forward_m_s: 0.2 + 0.05 * (0.7 * t).sin(),
                yaw_rate_rad_s: 0.1 * (0.3 * t).cos(),
                ..Default::default()
            },
            stamp_s: t,
            valid: true,
        },
        command: ShapedCommand {
            v_m_s: 0.3,
            omega_rad_s: 0.1,
            accel_m_s2: 0.1 * (t).sin(),
            ..Default::default()
        },
        params: chair.parameters(),
        hands_t_m: Some([[0.38, 0.21, 0.81], [0.38, -0.21, 0.81]]),
        frame_yaw_rad: 0.0,
        com_lean_rad: None,
        body_yaw_rad: None,
    }
}

fn pushing(c: &mut Criterion) {
    #[allow(unused_mut)]
    let mut cases = vec![
        (
            FormulationKind::Baseline,
            SolverKind::ClosedForm,
            "baseline_closed_form",
        ),
        (
            FormulationKind::Baseline,
            SolverKind::Clarabel,
            "baseline_clarabel",
        ),
        (
            FormulationKind::Constrained,
            SolverKind::ClosedForm,
            "constrained_closed_form",
        ),
        (
            FormulationKind::Constrained,
            SolverKind::Clarabel,
            "constrained_clarabel",
        ),
        (FormulationKind::Mpc, SolverKind::Clarabel, "mpc_clarabel"),
    ];
    // `cargo bench --bench pushing --features osqp`
    #[cfg(feature = "osqp")]
    cases.extend([
        (FormulationKind::Baseline, SolverKind::Osqp, "baseline_osqp"),
        (
            FormulationKind::Constrained,
            SolverKind::Osqp,
            "constrained_osqp",
        ),
        (FormulationKind::Mpc, SolverKind::Osqp, "mpc_osqp"),
    ]);
    for (f, s, label) in cases {
        let (mut ctl, chair) = make(f, s);
        let mut k = 0u64;
        c.bench_function(&format!("pushing_tick_{label}"), |b| {
            b.iter(|| {
                k += 1;
                black_box(ctl.step(&input(k, &chair), 0.01))
            })
        });
        // percentiles
        let reps = if f == FormulationKind::Mpc {
            2_000
        } else {
            20_000
        };
        let mut times = Vec::with_capacity(reps);
        for _ in 0..reps {
            k += 1;
            let i = input(k, &chair);
            let t0 = std::time::Instant::now();
            black_box(ctl.step(&i, 0.01));
            times.push(t0.elapsed().as_secs_f64() * 1e6);
        }
        times.sort_by(f64::total_cmp);
        let p = |q: f64| times[((times.len() - 1) as f64 * q) as usize];
        println!(
            "{label}: p50 {:.2} µs, p99 {:.2} µs, max {:.2} µs",
            p(0.5),
            p(0.99),
            p(1.0)
        );
    }
}

criterion_group!(benches, pushing, identification);
criterion_main!(benches);

/// The identification half of the tick: both arms' wrench estimators (run at 1 kHz, so ten per
/// pushing tick) and one EKF step.
fn identification(c: &mut Criterion) {
    use attendant_estimation::chair::WrenchSampling;
    use attendant_estimation::ekf::{WheelchairEkf, WheelchairEkfConfig};
    use attendant_estimation::wrench::{WrenchEstimator, WrenchEstimatorConfig, WrenchInput};
    use attendant_model::robot::{RobotDescription, Side};
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let robot = RobotDescription::load(&root.join("config/robot/ballbot.toml")).expect("robot");
    let posture = [0.06, 0.18, -0.37, 1.32, -0.04, 0.32, 0.11];
    let mut frame = attendant_interface::SensorFrame::default();
    frame.arms.valid = true;
    frame.imu.valid = true;
    frame.arms.value.q_rad = [posture; 2];
    frame.arms.value.tau_n_m = [[1.0, 20.0, 0.5, 8.0, 0.1, 1.0, 0.0]; 2];
    frame.ball.valid = true;
    let input = WrenchInput::from_sensor_frame(&frame, Side::Left, robot.ball.radius_m);
    // the paper's quasi-static estimator, and the runner's (joint + ball-centre accelerations)
    for (label, compensated) in [("quasi_static", false), ("compensated", true)] {
        let mut wrench = WrenchEstimator::new(
            WrenchEstimatorConfig {
                window_samples: 10,
                acceleration_compensation: compensated,
                base_acceleration_compensation: compensated,
                ..Default::default()
            },
            &robot,
            Side::Left,
            &posture,
        )
        .expect("wrench");
        c.bench_function(&format!("wrench_estimator_step_one_arm_{label}"), |b| {
            b.iter(|| black_box(wrench.step(black_box(&input), 0.001)))
        });
    }
    for (label, coulomb) in [("paper", false), ("coulomb", true)] {
        let mut ekf = WheelchairEkf::new(WheelchairEkfConfig {
            wrench_sampling: WrenchSampling::IntervalMean,
            coulomb: attendant_estimation::ekf::CoulombConfig {
                enabled: coulomb,
                ..Default::default()
            },
            ..Default::default()
        })
        .expect("ekf");
        ekf_bench(c, &format!("ekf_step_with_measurement_{label}"), &mut ekf);
    }
}

fn ekf_bench(c: &mut Criterion, name: &str, ekf: &mut attendant_estimation::ekf::WheelchairEkf) {
    use attendant_estimation::chair::ChairInput;
    use attendant_interface::ChairTracking;
    let mut k = 0u64;
    c.bench_function(name, |b| {
        b.iter(|| {
            k += 1;
            let t = k as f64 * 0.01;
            let input = ChairInput {
                force_x_w_n: 10.0 + (t).sin(),
                moment_z_n_m: 0.5 * (0.5 * t).cos(),
                wrench_degraded: false,
                tracking: Some(ChairTracking {
                    x_i_m: 0.2 * t,
                    forward_m_s: 0.2,
                    yaw_rate_rad_s: 0.05,
                    ..Default::default()
                }),
            };
            black_box(ekf.step(&input, 0.01))
        })
    });
}
