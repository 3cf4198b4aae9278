//! Steady tracking across floors and loads (issue goal: steady speed within 2 % of the command
//! and yaw rate within 3 % on floors from ×0.5 to ×4 rolling resistance and loads of 0–150 kg).
//! A measurement, run by hand — it prints the table docs/pushing.md "Floors and loads" quotes and
//! checks what that section states of it (no fall; the oracle within 3 % up to ×1):
//! `cargo test --release -p attendant-experiments --test floors_and_loads -- --ignored --nocapture`.
#![allow(missing_docs)]

use std::path::Path;

use attendant_experiments::Runner;
use attendant_experiments::command::Segment;
use attendant_experiments::paper::{Variant, pushing_scenario};
use attendant_experiments::scenario::{ParameterSource, Scenario};
use attendant_model::wheelchair::WheelchairModel;

fn template() -> Scenario {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    Scenario::load(&root.join("config/scenarios/push_step_occupied.toml")).expect("template")
}

/// 0.3 m/s from 1 s, a 0.2 rad/s turn added at 9 s; returns the mean speed over 6–9 s and the
/// mean yaw rate over 12–15 s (truth), and whether the run fell.
fn run(v: Variant, payload_kg: f64, floor: f64, parameters: ParameterSource) -> (f64, f64, bool) {
    let segments = vec![
        Segment {
            from_s: 1.0,
            v_m_s: 0.3,
            omega_rad_s: 0.0,
            ramp_s: 0.0,
        },
        Segment {
            from_s: 9.0,
            v_m_s: 0.3,
            omega_rad_s: 0.2,
            ramp_s: 0.0,
        },
    ];
    let mut sc = pushing_scenario(
        &template(),
        "floors_and_loads",
        "empty",
        v,
        segments,
        15.0,
        ParameterSource::Truth,
    )
    .expect("scenario");
    let chair = sc.wheelchair.as_ref().expect("chair");
    let mut cfg = chair.config().clone();
    // the payload sits 0.15 m ahead of the axle (a seated person), its own yaw inertia a
    // 0.40 × 0.45 m block's
    cfg.mass = cfg
        .mass
        .with_payload(payload_kg, [0.15, 0.0], (0.16 + 0.2025) / 12.0);
    cfg.friction.rolling_resistance_coeff *= floor;
    sc.wheelchair =
        Some(WheelchairModel::new(cfg, sc.robot.config.gravity_m_s2).expect("chair model"));
    if parameters != ParameterSource::Truth {
        sc.set_parameters(parameters).expect("ekf");
    }
    let mut r = Runner::new(&sc).expect("runner");
    let (mut v_sum, mut v_n, mut w_sum, mut w_n) = (0.0, 0, 0.0, 0);
    while r.step() {
        let st = r.sim().state();
        let t = st.time_s;
        if (6.0..9.0).contains(&t) {
            v_sum += st.chair.speed.forward_m_s;
            v_n += 1;
        }
        if (12.0..15.0).contains(&t) {
            w_sum += st.chair.speed.yaw_rate_rad_s;
            w_n += 1;
        }
    }
    let n = |k: usize| (k.max(1)) as f64;
    (v_sum / n(v_n), w_sum / n(w_n), r.summary().fallen)
}

#[test]
#[ignore = "a measurement (≈ 3 min): prints the floors × loads table"]
fn steady_speed_and_yaw_rate_across_floors_and_loads() {
    println!("formulation  parameters  payload kg  floor ×  speed err %  yaw err %  fell");
    for v in Variant::ALL {
        for parameters in [ParameterSource::Truth, ParameterSource::Ekf] {
            for payload in [0.0, 67.6, 150.0] {
                for floor in [0.5, 1.0, 2.0, 4.0] {
                    let (speed, yaw, fell) = run(v, payload, floor, parameters);
                    let speed_err = 100.0 * (speed / 0.3 - 1.0);
                    // what docs/pushing.md states of the table: no run falls; with the oracle,
                    // floors up to ×1 hold the speed within 2.6 % (3 % here: the table rounds)
                    assert!(!fell, "{} {payload} kg ×{floor} fell", v.name());
                    if parameters == ParameterSource::Truth && floor <= 1.0 {
                        assert!(
                            speed_err.abs() <= 3.0,
                            "{} {payload} kg ×{floor}: {speed_err:.1} %",
                            v.name()
                        );
                    }
                    println!(
                        "{:<12} {:<10} {payload:>10.1} {floor:>8.1} {:>12.1} {:>10.1}  {fell}",
                        v.name(),
                        format!("{parameters:?}"),
                        speed_err,
                        100.0 * (yaw / 0.2 - 1.0),
                    );
                }
            }
        }
    }
}
