//! Garbage in, no panic out: NaN, ∞, huge values, bad time steps and tracker outliers keep the
//! last estimate and say why in the status; configs reject bad values naming the field.
#![allow(missing_docs)]

mod support;

use attendant_estimation::physical::ParameterEstimate;
use attendant_estimation::{
    ChairInput, EkfStatus, PhysicalBounds, RlsStatus, WheelchairEkf, WheelchairEkfConfig,
    WheelchairRls, WheelchairRlsConfig, WrenchEstimator, WrenchEstimatorConfig, WrenchInput,
    WrenchStatus,
};
use attendant_interface::ChairTracking;
use attendant_model::robot::{RobotDescription, Side};
use support::{ChairSim, Gauss, SimNoise, chair_config};

const DT: f64 = 0.01;
const POSTURE: [f64; 7] = [0.06, 0.18, -0.37, 1.32, -0.04, 0.32, 0.11];

fn warmed_up(ticks: usize) -> (ChairSim, WheelchairEkf, WheelchairRls) {
    let mut sim = ChairSim::new(chair_config("occupied", 0.0), SimNoise::TRACKER, 11);
    let mut ekf = WheelchairEkf::new(WheelchairEkfConfig::default()).expect("ekf");
    let mut rls = WheelchairRls::new(WheelchairRlsConfig::default()).expect("rls");
    for _ in 0..ticks {
        let i = sim.input();
        ekf.step(&i, DT);
        rls.step(&i, DT);
        sim.advance(DT, 2);
    }
    (sim, ekf, rls)
}

fn physical(p: &ParameterEstimate) -> bool {
    let phi = nalgebra::SVector::<f64, 5>::from_column_slice(&p.phi);
    phi.iter().all(|v| v.is_finite()) && PhysicalBounds::default().contains(&phi)
}

#[test]
fn ekf_keeps_its_estimate_on_non_finite_and_out_of_range_inputs() {
    let (mut sim, mut ekf, _) = warmed_up(1500);
    let before = *ekf.last_output();
    assert_eq!(before.status, EkfStatus::Updated);
    // wrench glitches: the tick's time still passes (the truth moves on), and is carried over
    type Corrupt = fn(ChairInput) -> ChairInput;
    let wrench_cases: [(Corrupt, EkfStatus); 3] = [
        (
            |i| ChairInput {
                force_x_w_n: f64::NAN,
                ..i
            },
            EkfStatus::WrenchNotFinite,
        ),
        (
            |i| ChairInput {
                moment_z_n_m: f64::INFINITY,
                ..i
            },
            EkfStatus::WrenchNotFinite,
        ),
        (
            |i| ChairInput {
                force_x_w_n: 1e12,
                ..i
            },
            EkfStatus::WrenchOutOfRange,
        ),
    ];
    for (corrupt, status) in wrench_cases {
        sim.advance(DT, 2);
        let out = ekf.step(&corrupt(sim.input()), DT);
        assert_eq!(out.status, status);
        assert_eq!(out.parameters, before.parameters, "the estimate is kept");
        assert_eq!(out.state, before.state);
    }
    // unusable time steps (e.g. a duplicated call): nothing happens
    let good = sim.input();
    for dt in [f64::NAN, 0.0, -1.0, f64::INFINITY] {
        let out = ekf.step(&good, dt);
        assert_eq!(out.status, EkfStatus::InvalidTimeStep, "dt {dt}");
        assert_eq!(out.parameters, before.parameters);
        assert_eq!(out.state, before.state);
    }
    sim.advance(DT, 2);
    let good = sim.input();
    // a non-finite tracker sample: predicted only, parameters unchanged (φ̇ = 0)
    let mut bad_track = good;
    bad_track.tracking = Some(ChairTracking {
        x_i_m: f64::NAN,
        ..good.tracking.expect("tracking")
    });
    let out = ekf.step(&bad_track, DT);
    assert_eq!(out.status, EkfStatus::TrackingNotFinite);
    assert_eq!(out.parameters, before.parameters);
    // finite but absurd: implausible, ignored
    sim.advance(DT, 2);
    let mut absurd = sim.input();
    if let Some(t) = absurd.tracking.as_mut() {
        t.y_i_m = 1e308;
    }
    let out = ekf.step(&absurd, DT);
    assert_eq!(out.status, EkfStatus::TrackingOutOfRange);
    assert_eq!(out.parameters, before.parameters);
    // and it carries on
    sim.advance(DT, 2);
    let out = ekf.step(&sim.input(), DT);
    assert_eq!(out.status, EkfStatus::Updated);
}

#[test]
fn ekf_gates_a_ten_metre_tracker_jump() {
    let (mut sim, mut ekf, _) = warmed_up(1500);
    let mut input = sim.input();
    let true_x = sim.state.x_i_m;
    if let Some(t) = input.tracking.as_mut() {
        t.x_i_m += 10.0;
    }
    let out = ekf.step(&input, DT);
    eprintln!(
        "10 m jump: Mahalanobis² {:.3e} > gate {}: {:?}",
        out.innovation_mahalanobis_sq,
        ekf.config().innovation_gate,
        out.status
    );
    assert_eq!(out.status, EkfStatus::MeasurementRejected);
    assert!(
        (out.state.x_i_m - true_x).abs() < 0.02,
        "the jump did not enter the state"
    );
    sim.advance(DT, 2);
    assert_eq!(ekf.step(&sim.input(), DT).status, EkfStatus::Updated);
    // a persistent jump (the tracker re-localised): after max_consecutive_rejections samples
    // the pose is re-initialised from the tracker, φ is kept
    let phi_before = ekf.last_output().parameters.phi;
    let n = ekf.config().max_consecutive_rejections;
    let mut last = None;
    for _ in 0..n {
        sim.advance(DT, 2);
        let mut i = sim.input();
        if let Some(t) = i.tracking.as_mut() {
            t.x_i_m += 10.0;
        }
        last = Some(ekf.step(&i, DT));
    }
    let last = last.expect("ran");
    assert_eq!(last.status, EkfStatus::Initialized);
    assert!((last.state.x_i_m - (sim.state.x_i_m + 10.0)).abs() < 0.02);
    assert_eq!(last.parameters.phi, phi_before);
}

#[test]
fn rls_keeps_its_estimate_and_rejects_speed_jumps() {
    let (mut sim, _, mut rls) = warmed_up(1500);
    let before = *rls.last_output();
    assert_eq!(before.status, RlsStatus::Updated);
    let good = sim.input();
    for (input, dt, status) in [
        (
            ChairInput {
                force_x_w_n: f64::NAN,
                ..good
            },
            DT,
            RlsStatus::WrenchNotFinite,
        ),
        (
            ChairInput {
                moment_z_n_m: -1e9,
                ..good
            },
            DT,
            RlsStatus::WrenchOutOfRange,
        ),
        (good, f64::NAN, RlsStatus::InvalidTimeStep),
    ] {
        let out = rls.step(&input, dt);
        assert_eq!(out.status, status);
        assert_eq!(out.parameters, before.parameters);
    }
    // after a discarded interval the differentiator restarts (priming), then updates again
    let mut statuses = Vec::new();
    for _ in 0..5 {
        sim.advance(DT, 2);
        statuses.push(rls.step(&sim.input(), DT).status);
    }
    assert_eq!(statuses[0], RlsStatus::Priming);
    assert_eq!(*statuses.last().expect("ran"), RlsStatus::Updated);
    // a 1 m/s speed glitch is rejected before it reaches the filters
    sim.advance(DT, 2);
    let mut i = sim.input();
    if let Some(t) = i.tracking.as_mut() {
        t.forward_m_s += 1.0;
    }
    let phi = rls.last_output().parameters.phi;
    let out = rls.step(&i, DT);
    assert_eq!(out.status, RlsStatus::TrackingRejected);
    assert_eq!(out.parameters.phi, phi);
    sim.advance(DT, 2);
    assert_eq!(rls.step(&sim.input(), DT).status, RlsStatus::Updated);
    // NaN in the tracker
    let mut i = sim.input();
    if let Some(t) = i.tracking.as_mut() {
        t.yaw_rate_rad_s = f64::NEG_INFINITY;
    }
    assert_eq!(rls.step(&i, DT).status, RlsStatus::TrackingNotFinite);
    let mut i = sim.input();
    if let Some(t) = i.tracking.as_mut() {
        t.forward_m_s = 1e300;
    }
    assert_eq!(rls.step(&i, DT).status, RlsStatus::TrackingOutOfRange);
}

/// Random garbage for many ticks: never a panic, the published parameters are always finite
/// and physical.
#[test]
fn chair_estimators_survive_random_garbage() {
    let (mut sim, mut ekf, mut rls) = warmed_up(500);
    let mut g = Gauss::new(99);
    let specials = [
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        1e308,
        -1e308,
        1e-308,
        0.0,
    ];
    let pick = |g: &mut Gauss, normal: f64| {
        let u = g.uniform(0.0, 1.0);
        if u < 0.1 {
            specials[(g.uniform(0.0, specials.len() as f64) as usize).min(specials.len() - 1)]
        } else if u < 0.15 {
            normal * 1e6
        } else {
            normal
        }
    };
    for _ in 0..20_000 {
        let mut i = sim.input();
        i.force_x_w_n = pick(&mut g, i.force_x_w_n);
        i.moment_z_n_m = pick(&mut g, i.moment_z_n_m);
        if let Some(t) = i.tracking.as_mut() {
            t.x_i_m = pick(&mut g, t.x_i_m);
            t.heading_rad = pick(&mut g, t.heading_rad);
            t.forward_m_s = pick(&mut g, t.forward_m_s);
            t.yaw_rate_rad_s = pick(&mut g, t.yaw_rate_rad_s);
        }
        if g.uniform(0.0, 1.0) < 0.2 {
            i.tracking = None;
        }
        let dt = pick(&mut g, DT);
        let e = ekf.step(&i, dt);
        let r = rls.step(&i, dt);
        assert!(physical(&e.parameters), "EKF {e:?}");
        assert!(physical(&r.parameters), "RLS {r:?}");
        assert!(
            e.covariance_diagonal
                .iter()
                .all(|v| v.is_finite() && *v >= 0.0),
            "{e:?}"
        );
        assert!(r.covariance_diagonal.iter().all(|v| v.is_finite()), "{r:?}");
        sim.advance(DT, 1);
    }
    // and both recover on clean data
    let (mut ok_e, mut ok_r) = (false, false);
    for _ in 0..3000 {
        let i = sim.input();
        ok_e |= ekf.step(&i, DT).status == EkfStatus::Updated;
        ok_r |= rls.step(&i, DT).status == RlsStatus::Updated;
        sim.advance(DT, 1);
    }
    assert!(ok_e && ok_r);
}

#[test]
fn wrench_estimator_keeps_its_estimate_on_garbage() {
    let robot = RobotDescription::load(&support::repo_root().join("config/robot/ballbot.toml"))
        .expect("robot");
    let mut est = WrenchEstimator::new(
        WrenchEstimatorConfig::default(),
        &robot,
        Side::Left,
        &POSTURE,
    )
    .expect("est");
    let good = WrenchInput {
        q_rad: POSTURE,
        tau_measured_n_m: [0.5, 8.0, 0.3, 3.0, 0.1, 0.2, 0.0],
        valid: true,
        ..Default::default()
    };
    // before any valid sample
    let out = est.step(
        &WrenchInput {
            valid: false,
            ..good
        },
        1e-3,
    );
    assert_eq!(out.status, WrenchStatus::NoValidInputYet);
    assert_eq!(out.force_o_n, [0.0; 3]);
    let first = est.step(&good, 1e-3);
    assert_eq!(first.status, WrenchStatus::Ok);
    let mut nan_tau = good;
    nan_tau.tau_measured_n_m[3] = f64::NAN;
    let mut inf_q = good;
    inf_q.q_rad[0] = f64::INFINITY;
    let mut inf_rate = good;
    inf_rate.body.lean_x_rate_rad_s = f64::NEG_INFINITY;
    let mut huge_tau = good;
    huge_tau.tau_measured_n_m[1] = 1e200;
    let mut huge_rate = good;
    huge_rate.qd_rad_s[2] = 1e200;
    for (input, dt, status) in [
        (
            WrenchInput {
                valid: false,
                ..good
            },
            1e-3,
            WrenchStatus::InputInvalid,
        ),
        (nan_tau, 1e-3, WrenchStatus::InputNotFinite),
        (inf_q, 1e-3, WrenchStatus::InputNotFinite),
        (inf_rate, 1e-3, WrenchStatus::InputNotFinite),
        (huge_tau, 1e-3, WrenchStatus::EstimateOutOfRange),
        (huge_rate, 1e-3, WrenchStatus::EstimateOutOfRange),
        (good, f64::NAN, WrenchStatus::InvalidTimeStep),
        (good, -1e-3, WrenchStatus::InvalidTimeStep),
    ] {
        let out = est.step(&input, dt);
        assert_eq!(out.status, status, "{input:?}");
        assert_eq!(out.force_o_n, first.force_o_n, "kept");
        assert_eq!(out.force_filtered_o_n, first.force_filtered_o_n, "kept");
    }
    // huge but finite joint angles are just angles
    let mut wound = good;
    wound.q_rad[6] = 1e6;
    let out = est.step(&wound, 1e-3);
    assert!(out.force_o_n.iter().all(|v| v.is_finite()));
    // with acceleration compensation, garbage between good samples does not poison q̈
    let cfg = WrenchEstimatorConfig {
        acceleration_compensation: true,
        ..Default::default()
    };
    let mut acc = WrenchEstimator::new(cfg, &robot, Side::Left, &POSTURE).expect("est");
    let mut g = Gauss::new(5);
    for k in 0..5000 {
        let mut i = good;
        if k % 7 == 3 {
            i.qd_rad_s[(k / 7) % 7] = [f64::NAN, 1e300, -1e300, f64::INFINITY][k % 4];
        }
        i.tau_measured_n_m[0] += 0.01 * g.sample();
        let out = acc.step(&i, 1e-3);
        assert!(out.force_o_n.iter().all(|v| v.is_finite()), "{out:?}");
        assert!(out.force_filtered_o_n.iter().all(|v| v.is_finite()));
    }
}

#[test]
fn configs_name_the_offending_field() {
    let mut e = WheelchairEkfConfig::default();
    e.bounds.mass_max_kg = 1.0;
    assert_eq!(
        WheelchairEkf::new(e).err().map(field),
        Some("bounds.mass_max_kg".into())
    );
    let e = WheelchairEkfConfig {
        initial_parameters: [60.0, 0.0, 0.0, 0.0, 0.001], // I_c < 0
        ..Default::default()
    };
    assert_eq!(
        WheelchairEkf::new(e).err().map(field),
        Some("initial_parameters".into())
    );
    let mut e = WheelchairEkfConfig::default();
    e.tracker_noise.heading_rad = f64::NAN;
    assert_eq!(
        WheelchairEkf::new(e).err().map(field),
        Some("tracker_noise.heading_rad".into())
    );
    let mut e = WheelchairEkfConfig::default();
    e.initial_parameter_std[4] = 0.0;
    assert_eq!(
        WheelchairEkf::new(e).err().map(field),
        Some("initial_parameter_std[4]".into())
    );
    let mut e = WheelchairEkfConfig::default();
    e.coulomb.smoothing_m_s = 0.0;
    assert_eq!(
        WheelchairEkf::new(e).err().map(field),
        Some("coulomb.smoothing_m_s".into())
    );
    let mut e = WheelchairEkfConfig::default();
    e.coulomb.max_coefficient = f64::NAN;
    assert_eq!(
        WheelchairEkf::new(e).err().map(field),
        Some("coulomb.max_coefficient".into())
    );
    for bad in [0.0, -0.5, 1.5, f64::NAN] {
        let e = WheelchairEkfConfig {
            parameter_update_fraction: bad,
            ..Default::default()
        };
        assert_eq!(
            WheelchairEkf::new(e).err().map(field),
            Some("parameter_update_fraction".into()),
            "γ = {bad}"
        );
    }
    let e = WheelchairEkfConfig {
        partial_update_above_mass_relative_std: f64::NAN,
        ..Default::default()
    };
    assert_eq!(
        WheelchairEkf::new(e).err().map(field),
        Some("partial_update_above_mass_relative_std".into())
    );
    let r = WheelchairRlsConfig {
        forgetting_factor: 1.5,
        ..Default::default()
    };
    assert_eq!(
        WheelchairRls::new(r).err().map(field),
        Some("forgetting_factor".into())
    );
    let mut r = WheelchairRlsConfig::default();
    r.limits.max_gap_s = -1.0;
    assert_eq!(
        WheelchairRls::new(r).err().map(field),
        Some("limits.max_gap_s".into())
    );
    let id = attendant_estimation::IdentificationConfig {
        publish_mass_relative_std: 0.0,
        ..Default::default()
    };
    assert_eq!(
        id.validate().map_err(|e| e.field),
        Err("publish_mass_relative_std".into())
    );
    for bad in [0.04, f64::NAN] {
        let id = attendant_estimation::IdentificationConfig {
            publish_lighter_mass_relative_std: Some(bad),
            ..Default::default()
        };
        assert_eq!(
            id.validate().map_err(|e| e.field),
            Err("publish_lighter_mass_relative_std".into()),
            "{bad}"
        );
    }
    let mut id = attendant_estimation::IdentificationConfig::default();
    id.ekf.coulomb.smoothing_m_s = -1.0;
    assert_eq!(
        id.validate().map_err(|e| e.field),
        Err("coulomb.smoothing_m_s".into())
    );
    let w = WrenchEstimatorConfig {
        window_samples: 0,
        ..Default::default()
    };
    assert_eq!(
        w.validate().map_err(|e| e.field),
        Err("window_samples".into())
    );
}

fn field(e: attendant_estimation::EstimationError) -> String {
    match e {
        attendant_estimation::EstimationError::Config(f) => f.field,
        other => format!("not a field error: {other}"),
    }
}

#[test]
fn configs_round_trip_through_toml_and_reject_unknown_fields() {
    let e = WheelchairEkfConfig::default();
    let text = toml::to_string(&e).expect("ser");
    let back: WheelchairEkfConfig = toml::from_str(&text).expect("de");
    assert_eq!(back, e);
    let r = WheelchairRlsConfig::default();
    let back: WheelchairRlsConfig = toml::from_str(&toml::to_string(&r).expect("ser")).expect("de");
    assert_eq!(back, r);
    let w = WrenchEstimatorConfig::default();
    let back: WrenchEstimatorConfig =
        toml::from_str(&toml::to_string(&w).expect("ser")).expect("de");
    assert_eq!(back, w);
    let bad = format!("{}\nsurprise = 1\n", toml::to_string(&w).expect("ser"));
    let err = toml::from_str::<WrenchEstimatorConfig>(&bad).expect_err("unknown field");
    assert!(err.to_string().contains("surprise"), "{err}");
    let bad = text.replace("[bounds]", "[bounds]\nmass_kg = 3.0");
    assert!(toml::from_str::<WheelchairEkfConfig>(&bad).is_err());
    let bad = text.replace("[coulomb]", "[coulomb]\nc_rr = 0.01");
    assert!(text.contains("[coulomb]") && toml::from_str::<WheelchairEkfConfig>(&bad).is_err());
    // a config without the section loads with the shipped Coulomb term (on; the table's
    // other values are `Default`'s)
    let start = text.find("[coulomb]").expect("section");
    let end = text[start + 1..]
        .find("\n[")
        .map_or(text.len(), |i| start + 1 + i + 1);
    let without = format!("{}{}", &text[..start], &text[end..]);
    let old: WheelchairEkfConfig = toml::from_str(&without).expect("de without [coulomb]");
    assert!(old.coulomb.enabled);
    assert_eq!(old.coulomb.smoothing_m_s, e.coulomb.smoothing_m_s);
}

/// The chair starts at θ = 3.0 rad and turns across ±π: the wrapped innovation keeps the
/// filter locked (no rejection, heading error small) although the tracker's heading jumps by 2π.
#[test]
fn ekf_handles_the_heading_wrap() {
    let mut sim = ChairSim::new(chair_config("empty", 0.0), SimNoise::TRACKER, 4);
    let mut ekf = WheelchairEkf::new(WheelchairEkfConfig::default()).expect("ekf");
    let (mut crossed, mut worst) = (false, 0.0f64);
    let mut rejected = 0;
    for k in 0..6000 {
        let mut i = sim.input();
        // the tracker reports headings wrapped to (−π, π]
        if let Some(t) = i.tracking.as_mut() {
            t.heading_rad = attendant_estimation::physical::wrap_angle_rad(t.heading_rad);
        }
        crossed |= sim.state.heading_rad > std::f64::consts::PI;
        let out = ekf.step(&i, DT);
        if k > 1000 {
            let e = attendant_estimation::physical::wrap_angle_rad(
                out.state.heading_rad - sim.state.heading_rad,
            );
            worst = worst.max(e.abs());
            rejected += usize::from(out.status == EkfStatus::MeasurementRejected);
        }
        sim.advance(DT, 2);
    }
    eprintln!(
        "heading wrap: crossed ±π {crossed}, worst heading error {worst:.4} rad, {rejected} rejections"
    );
    assert!(crossed, "the test must cross ±π");
    assert!(worst < 0.01 && rejected == 0);
}

/// The identification pipeline on garbage: NaN torques, rates and tracker values, a dropped
/// chair tracker, absurd time steps. Nothing panics, the wrench it hands on stays finite, and
/// nothing is published to the controller before the EKF has converged.
#[test]
fn identification_pipeline_survives_bad_frames_and_publishes_nothing_unconverged() {
    let mut id = support::identification("empty", attendant_estimation::ChairEstimatorKind::Ekf);
    let mut frame = support::valid_frame();
    for k in 0..300u32 {
        let t = f64::from(k) * 0.01;
        frame.chair.stamp_s = t;
        frame.arms.value.tau_n_m[0][k as usize % 7] = match k % 4 {
            0 => f64::NAN,
            1 => 1e300,
            _ => 1.0,
        };
        frame.imu.value.lean_x_rate_rad_s = if k % 5 == 0 { f64::INFINITY } else { 0.0 };
        frame.chair.value.forward_m_s = if k % 7 == 0 { f64::NAN } else { 0.1 };
        frame.chair.valid = k % 11 != 0;
        let dt = if k % 13 == 0 { f64::NAN } else { 0.01 };
        id.step_arms(&frame, if k % 17 == 0 { -1.0 } else { 1e-3 });
        let out = id.tick(&frame, dt);
        assert!(
            out.wrench_w.iter().all(|v| v.is_finite()),
            "tick {k}: {out:?}"
        );
        assert!(out.published.is_none(), "tick {k}: published {out:?}");
    }
}
