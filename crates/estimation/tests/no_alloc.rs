//! The per-tick path of every estimator allocates nothing (counted with `allocation-counter`).
#![allow(missing_docs)]

mod support;

use attendant_estimation::{
    ChairInput, WheelchairEkf, WheelchairEkfConfig, WheelchairRls, WheelchairRlsConfig,
    WrenchEstimator, WrenchEstimatorConfig, WrenchInput,
};
use attendant_model::robot::{RobotDescription, Side};
use support::{ChairSim, SimNoise, chair_config};

const POSTURE: [f64; 7] = [0.06, 0.18, -0.37, 1.32, -0.04, 0.32, 0.11];

#[test]
fn wrench_estimator_step_does_not_allocate() {
    let robot = RobotDescription::load(&support::repo_root().join("config/robot/ballbot.toml"))
        .expect("robot");
    for acceleration_compensation in [false, true] {
        let cfg = WrenchEstimatorConfig {
            acceleration_compensation,
            window_samples: 100,
            ..Default::default()
        };
        let mut est = WrenchEstimator::new(cfg, &robot, Side::Right, &POSTURE).expect("est");
        let mut input = WrenchInput {
            q_rad: POSTURE,
            tau_measured_n_m: [0.5, 8.0, 0.3, 3.0, 0.1, 0.2, 0.0],
            valid: true,
            ..Default::default()
        };
        let _ = est.step(&input, 1e-3);
        let mut last = None;
        let info = allocation_counter::measure(|| {
            for k in 0..1000 {
                let t = k as f64 * 1e-3;
                input.q_rad[1] = POSTURE[1] + 0.1 * (3.0 * t).sin();
                input.qd_rad_s[1] = 0.3 * (3.0 * t).cos();
                input.body.lean_x_rad = 0.01 * t;
                input.valid = k % 50 != 0; // the held path too
                input.tau_measured_n_m[0] = if k % 97 == 0 { f64::NAN } else { 0.5 };
                last = Some(est.step(&input, 1e-3));
            }
        });
        assert!(last.expect("ran").force_o_n.iter().all(|v| v.is_finite()));
        assert_eq!(
            info.count_total, 0,
            "acceleration_compensation {acceleration_compensation}: {info:?}"
        );
    }
}

fn inputs(n: usize) -> Vec<ChairInput> {
    let mut sim = ChairSim::new(chair_config("occupied", 0.0), SimNoise::TRACKER, 3);
    (0..n)
        .map(|k| {
            let mut i = sim.input();
            if k % 3 == 1 {
                i.tracking = None; // prediction-only ticks
            }
            if k % 211 == 5 {
                i.force_x_w_n = f64::NAN; // held ticks
            }
            if k % 307 == 7 {
                if let Some(t) = i.tracking.as_mut() {
                    t.x_i_m += 10.0; // gated ticks
                }
            }
            sim.advance(0.01, 2);
            i
        })
        .collect()
}

/// Steps `ekf` once outside the count (first-tick set-up), then over the rest of `data`:
/// the allocations those ticks made and the last output.
fn ekf_allocations(
    ekf: &mut WheelchairEkf,
    data: &[ChairInput],
) -> (u64, attendant_estimation::ekf::EkfOutput) {
    let _ = ekf.step(&data[0], 0.01);
    let mut last = None;
    let info = allocation_counter::measure(|| {
        for i in &data[1..] {
            last = Some(ekf.step(i, 0.01));
        }
    });
    (info.count_total, last.expect("ran"))
}

#[test]
fn ekf_step_does_not_allocate() {
    let data = inputs(2000);
    for coulomb in [false, true] {
        let mut ekf = WheelchairEkf::new(WheelchairEkfConfig {
            coulomb: attendant_estimation::ekf::CoulombConfig {
                enabled: coulomb,
                ..Default::default()
            },
            ..Default::default()
        })
        .expect("ekf");
        let (allocations, last) = ekf_allocations(&mut ekf, &data);
        assert!(last.parameters.mass_kg.is_finite());
        assert_eq!(allocations, 0, "coulomb {coulomb}");
    }
}

/// The load-change detector and its reset, with a threshold so low that it fires again and
/// again once the mass has converged.
#[test]
fn ekf_step_with_load_change_resets_does_not_allocate() {
    let data = inputs(6000);
    let mut ekf = WheelchairEkf::new(WheelchairEkfConfig {
        coulomb: attendant_estimation::ekf::CoulombConfig {
            enabled: true,
            ..Default::default()
        },
        load_change: Some(attendant_estimation::LoadChangeConfig {
            drift_sigma: 0.01,
            threshold_sigma: 0.5,
        }),
        ..Default::default()
    })
    .expect("ekf");
    let (allocations, last) = ekf_allocations(&mut ekf, &data);
    assert!(last.load_changes > 0, "the reset path never ran");
    assert!(last.parameters.mass_kg.is_finite());
    assert_eq!(allocations, 0);
}

#[test]
fn rls_step_does_not_allocate() {
    let data = inputs(2000);
    let mut rls = WheelchairRls::new(WheelchairRlsConfig::default()).expect("rls");
    let _ = rls.step(&data[0], 0.01);
    let mut last = None;
    let info = allocation_counter::measure(|| {
        for i in &data[1..] {
            last = Some(rls.step(i, 0.01));
        }
    });
    assert!(last.expect("ran").parameters.mass_kg.is_finite());
    assert_eq!(info.count_total, 0, "{info:?}");
}

/// The whole identification pipeline (both arms' compensated wrench estimators per frame, the
/// EKF with its Coulomb state or the RLS per tick, the gate) allocates nothing after `new`.
#[test]
fn identification_pipeline_does_not_allocate() {
    use attendant_estimation::ChairEstimatorKind;
    for kind in [ChairEstimatorKind::Ekf, ChairEstimatorKind::Rls] {
        let mut id = support::identification("occupied", kind);
        let mut frame = support::valid_frame();
        frame.arms.value.tau_n_m = [[0.5, 8.0, 0.3, 3.0, 0.1, 0.2, 0.0]; 2];
        id.step_arms(&frame, 1e-3);
        let _ = id.tick(&frame, 0.01);
        let mut last = None;
        let info = allocation_counter::measure(|| {
            for k in 0..2000u32 {
                let t = f64::from(k) * 1e-3;
                frame.time_s = t;
                frame.ball.value.ball_rel_x_rate_rad_s = 0.5 * t;
                frame.arms.value.tau_n_m[0][1] = 8.0 + (3.0 * t).sin();
                frame.arms.valid = k % 97 != 0;
                id.step_arms(&frame, 1e-3);
                if k % 10 == 0 {
                    frame.chair.stamp_s = t;
                    frame.chair.value.forward_m_s = 0.1 * t;
                    frame.chair.value.x_i_m = 0.05 * t * t;
                    last = Some(id.tick(&frame, 0.01));
                }
            }
        });
        assert!(last.expect("ran").wrench_w.iter().all(|v| v.is_finite()));
        assert_eq!(info.count_total, 0, "{kind:?}: {info:?}");
    }
}
