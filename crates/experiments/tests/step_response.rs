//! The 0.2 m/s and 0.18 rad/s step responses across chair loads (issue goals: t90 ≤ 0.8 s,
//! overshoot ≤ 10 %, peak chair acceleration ≤ 0.35 m/s²). A measurement, run by hand: it prints
//! one row per formulation × load × parameter source. Two load ranges: a development range
//! (payloads 8, 28, 58 kg on the empty chair, sensor seed 3) that tuning may look at, and the
//! judged presets (11.8, 34.6, 79.4 kg totals, the experiments' seed), which it must not:
//! `cargo test --release -p attendant-experiments --test step_response -- --ignored --nocapture`
//! (`STEP_RANGE=dev|judged|both`, `STEP_PUSHING=<config>` replaces the formulation's config,
//! `STEP_FORMULATIONS=baseline,mpc`).
#![allow(missing_docs)]

use std::path::{Path, PathBuf};

use attendant_experiments::Runner;
use attendant_experiments::command::Segment;
use attendant_experiments::paper::{Variant, pushing_scenario};
use attendant_experiments::scenario::{ParameterSource, Scenario, load_pushing_config};
use attendant_model::wheelchair::WheelchairModel;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn template() -> Scenario {
    Scenario::load(&root().join("config/scenarios/push_step_occupied.toml")).expect("template")
}

/// What one step run measured.
#[derive(Debug, Clone, Copy)]
struct Step {
    t90_s: Option<f64>,
    overshoot_pct: f64,
    peak_accel: f64,
    fell: bool,
}

/// A step of `size` on one axis (0 forward, 1 yaw) at 1 s; the chair's response over 1–6 s.
fn run(v: Variant, payload_kg: f64, seed: u64, axis: usize, parameters: ParameterSource) -> Step {
    let size = if axis == 0 { 0.2 } else { 0.18 };
    let segments = vec![Segment {
        from_s: 1.0,
        v_m_s: if axis == 0 { size } else { 0.0 },
        omega_rad_s: if axis == 1 { size } else { 0.0 },
        ramp_s: 0.0,
    }];
    let mut sc = pushing_scenario(
        &template(),
        "step_response",
        "empty",
        v,
        segments,
        6.0,
        ParameterSource::Truth,
    )
    .expect("scenario");
    sc.file.seed = seed;
    if let Ok(p) = std::env::var("STEP_PUSHING") {
        let mut cfg = load_pushing_config(&root(), &root().join(p)).expect("pushing config");
        cfg.formulation = v.formulation;
        cfg.solver = v.solver;
        sc.pushing = Some(cfg);
    }
    let chair = sc.wheelchair.as_ref().expect("chair");
    let mut cfg = chair.config().clone();
    // the payload sits 0.15 m ahead of the axle (a seated person), its own yaw inertia a
    // 0.40 × 0.45 m block's
    cfg.mass = cfg
        .mass
        .with_payload(payload_kg, [0.15, 0.0], (0.16 + 0.2025) / 12.0);
    sc.wheelchair =
        Some(WheelchairModel::new(cfg, sc.robot.config.gravity_m_s2).expect("chair model"));
    if parameters != ParameterSource::Truth {
        sc.set_parameters(parameters).expect("ekf");
    }
    let mut r = Runner::new(&sc).expect("runner");
    let mut t90 = None;
    let mut peak: f64 = 0.0;
    let mut peak_accel: f64 = 0.0;
    let mut history: Vec<f64> = Vec::new();
    let dt = sc.sim.dt_s;
    let lag = (0.02 / dt).round().max(1.0) as usize;
    while r.step() {
        let st = r.sim().state();
        let t = st.time_s;
        let s = if axis == 0 {
            st.chair.speed.forward_m_s
        } else {
            st.chair.speed.yaw_rate_rad_s
        };
        history.push(s);
        if t < 1.0 {
            continue;
        }
        if t90.is_none() && s >= 0.9 * size {
            t90 = Some(t - 1.0);
        }
        peak = peak.max(s);
        if axis == 0 && history.len() > lag {
            let a = (s - history[history.len() - 1 - lag]) / (lag as f64 * dt);
            peak_accel = peak_accel.max(a.abs());
        }
    }
    Step {
        t90_s: t90,
        overshoot_pct: 100.0 * (peak - size).max(0.0) / size,
        peak_accel,
        fell: r.summary().fallen,
    }
}

#[test]
#[ignore = "a measurement (≈ 2 min per formulation and range): prints the step responses"]
fn step_responses_across_loads() {
    let range = std::env::var("STEP_RANGE").unwrap_or_else(|_| "both".into());
    let wanted =
        std::env::var("STEP_FORMULATIONS").unwrap_or_else(|_| "baseline,constrained,mpc".into());
    let seed_judged = template().file.seed;
    let empty_kg = 11.8;
    let mut sets: Vec<(&str, Vec<f64>, u64)> = Vec::new();
    if range == "dev" || range == "both" {
        sets.push(("dev", vec![8.0, 28.0, 58.0], 3));
    }
    if range == "judged" || range == "both" {
        sets.push((
            "judged",
            vec![0.0, 34.6 - empty_kg, 79.4 - empty_kg],
            seed_judged,
        ));
    }
    let params = match std::env::var("STEP_PARAMETERS").as_deref() {
        Ok("ekf") => ParameterSource::Ekf,
        _ => ParameterSource::Truth,
    };
    println!("range   formulation  total kg  axis  t90 s  overshoot %  peak accel m/s²  fell");
    for v in &Variant::ALL {
        if !wanted.split(',').any(|w| w == v.name()) {
            continue;
        }
        for (name, payloads, seed) in &sets {
            for &p in payloads {
                for axis in 0..2 {
                    let s = run(*v, p, *seed, axis, params);
                    println!(
                        "{name:7} {:12} {:8.1}  {:4}  {:5}  {:11.1}  {:15.3}  {}",
                        v.name(),
                        empty_kg + p,
                        if axis == 0 { "v" } else { "ω" },
                        s.t90_s.map_or("—".into(), |t| format!("{t:.2}")),
                        s.overshoot_pct,
                        s.peak_accel,
                        s.fell
                    );
                }
            }
        }
    }
}
