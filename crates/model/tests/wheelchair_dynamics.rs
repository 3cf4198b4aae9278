//! The wheelchair model (Sec. III-A, corrected) against an independent world-frame
//! formulation, plus energy, constraint and regressor checks.
#![allow(missing_docs)]

#[path = "support/world_frame_wheelchair.rs"]
mod world_frame_wheelchair;

use attendant_model::wheelchair::{
    HandleWrench, WheelchairConfig, WheelchairModel, WheelchairSpeed, WheelchairState, regressor,
};
use nalgebra::Vector2;
use world_frame_wheelchair::{RefInput, RefParams, simulate};

const G: f64 = 9.81;

fn preset(name: &str) -> WheelchairConfig {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../config/wheelchair")
        .join(format!("{name}.toml"));
    WheelchairConfig::load(&path).expect("preset loads")
}

/// A chair with an off-centre CoM, so that every coupling term is exercised.
fn asymmetric(mut cfg: WheelchairConfig) -> WheelchairConfig {
    cfg.mass.com_x_m = 0.17;
    cfg.mass.com_y_m = 0.04;
    cfg
}

/// Arbitrary, smooth, time-varying handle wrenches (several incommensurate frequencies).
fn wrench(t: f64) -> HandleWrench {
    HandleWrench {
        left_force_w_n: Vector2::new(
            25.0 + 18.0 * (1.3 * t).sin() + 6.0 * (4.1 * t).cos(),
            7.0 * (0.7 * t + 0.3).sin(),
        ),
        right_force_w_n: Vector2::new(
            22.0 - 15.0 * (0.9 * t + 1.0).sin(),
            -5.0 * (2.3 * t).cos() + 2.0,
        ),
        moment_n_m: 1.5 * (0.5 * t).sin(),
    }
}

fn reference_params(model: &WheelchairModel, baumgarte_tau_s: f64) -> RefParams {
    let c = model.config();
    let sigma = model.parameters().bearing_viscous_n_s_per_m;
    RefParams {
        mass_kg: c.mass.total_mass_kg,
        yaw_inertia_com_kg_m2: c.mass.yaw_inertia_com_kg_m2,
        com_x_m: c.mass.com_x_m,
        com_y_m: c.mass.com_y_m,
        handle_offset_m: c.geometry.handle_offset_m,
        handle_spacing_m: c.geometry.handle_spacing_m,
        rear_track_m: c.geometry.rear_track_m,
        caster_x_m: c.geometry.wheelbase_m,
        caster_track_m: c.geometry.caster_track_m,
        rear_viscous_n_s_per_m: [sigma, sigma],
        rolling_coeff: c.friction.rolling_resistance_coeff,
        normal_load_n: model.wheel_loads_n(),
        v_eps_m_s: c.friction.rolling_smoothing_m_s,
        baumgarte_tau_s,
    }
}

fn to_ref(w: &HandleWrench) -> RefInput {
    RefInput {
        left_force_w_n: [w.left_force_w_n.x, w.left_force_w_n.y],
        right_force_w_n: [w.right_force_w_n.x, w.right_force_w_n.y],
        moment_n_m: w.moment_n_m,
    }
}

fn run_ours(
    model: &WheelchairModel,
    s0: WheelchairState,
    dt: f64,
    steps: usize,
) -> Vec<WheelchairState> {
    let mut out = Vec::with_capacity(steps + 1);
    let mut s = s0;
    out.push(s);
    for k in 0..steps {
        let t0 = k as f64 * dt;
        s = model.step_rk4(&s, dt, |tau, _| wrench(t0 + tau));
        out.push(s);
    }
    out
}

#[test]
fn body_frame_model_matches_world_frame_lagrange_multiplier_integration() {
    for name in ["empty", "occupied"] {
        let model = WheelchairModel::new(asymmetric(preset(name)), G).expect("model");
        let (dt, duration): (f64, f64) = (1e-3, 10.0);
        let steps = (duration / dt).round() as usize;
        let s0 = WheelchairState {
            x_i_m: 1.0,
            y_i_m: -0.5,
            heading_rad: 0.4,
            speed: WheelchairSpeed {
                forward_m_s: 0.2,
                yaw_rate_rad_s: 0.1,
            },
        };
        let ours = run_ours(&model, s0, dt, steps);
        let reference = simulate(
            &reference_params(&model, 0.0),
            s0.x_i_m,
            s0.y_i_m,
            s0.heading_rad,
            s0.speed.forward_m_s,
            s0.speed.yaw_rate_rad_s,
            &|t| to_ref(&wrench(t)),
            dt,
            duration,
        );
        assert_eq!(reference.len(), ours.len());
        let (mut pos_err, mut ang_err, mut travel, mut turn) = (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
        for (a, b) in ours.iter().zip(&reference) {
            pos_err = pos_err.max((a.x_i_m - b.axle_x_m).hypot(a.y_i_m - b.axle_y_m));
            ang_err = ang_err.max((a.heading_rad - b.theta_rad).abs());
            travel = travel.max((a.x_i_m - s0.x_i_m).hypot(a.y_i_m - s0.y_i_m));
            turn = turn.max((a.heading_rad - s0.heading_rad).abs());
        }
        // the run must actually go somewhere and turn, or the comparison says nothing
        assert!(travel > 3.0, "{name}: travelled only {travel} m");
        assert!(turn > 0.3, "{name}: turned only {turn} rad");
        println!(
            "{name}: travel {travel:.2} m, turn {turn:.2} rad, position error {pos_err:.2e} m, heading error {ang_err:.2e} rad"
        );
        assert!(pos_err <= 1e-6, "{name}: position error {pos_err:e} m");
        assert!(ang_err <= 1e-6, "{name}: heading error {ang_err:e} rad");
    }
}

#[test]
fn without_friction_kinetic_energy_change_equals_input_work() {
    let mut cfg = asymmetric(preset("occupied"));
    cfg.friction.bearing_mu_s_per_m = 0.0;
    cfg.friction.rolling_resistance_coeff = 0.0;
    let model = WheelchairModel::new(cfg, G).expect("model");
    let (dt, steps) = (1e-3, 8000);
    let s0 = WheelchairState::default();
    let states = run_ours(&model, s0, dt, steps);
    // power of the handle wrench: Γ_w · q̇ (generalized force times generalized speed)
    let power = |k: usize| {
        let s = &states[k];
        model
            .generalized_wrench(&wrench(k as f64 * dt))
            .dot(&s.speed.to_vector())
    };
    // Simpson's rule over the samples
    let mut work = power(0) + power(steps);
    for k in 1..steps {
        work += if k % 2 == 1 { 4.0 } else { 2.0 } * power(k);
    }
    work *= dt / 3.0;
    let de = model.kinetic_energy_j(states[steps].speed) - model.kinetic_energy_j(s0.speed);
    assert!(de > 10.0, "the test must inject real energy, got {de} J");
    assert!(
        ((de - work) / de).abs() < 1e-8,
        "ΔKE {de} J vs work {work} J"
    );
}

#[test]
fn axle_never_moves_sideways() {
    let model = WheelchairModel::new(asymmetric(preset("loaded")), G).expect("model");
    let dt = 1e-3;
    let states = run_ours(&model, WheelchairState::default(), dt, 6000);
    let mut worst = 0.0_f64;
    for pair in states.windows(2) {
        // world displacement over one step, projected on the mid-step lateral axis
        let (a, b) = (pair[0], pair[1]);
        let th = 0.5 * (a.heading_rad + b.heading_rad);
        let lateral = -(b.x_i_m - a.x_i_m) * th.sin() + (b.y_i_m - a.y_i_m) * th.cos();
        worst = worst.max((lateral / dt).abs());
    }
    let turned = (states.last().expect("samples").heading_rad).abs();
    assert!(
        turned > 0.2,
        "the chair must turn for this to test anything ({turned} rad)"
    );
    assert!(worst < 1e-6, "lateral axle speed {worst:e} m/s");
}

#[test]
fn regressor_reproduces_the_dynamics_to_round_off() {
    let model = WheelchairModel::new(asymmetric(preset("occupied")), G).expect("model");
    let phi = model.parameters().to_vector();
    let l_w = model.config().geometry.rear_track_m;
    for k in 0..50 {
        let t = k as f64 * 0.37;
        let speed = WheelchairSpeed {
            forward_m_s: 0.5 * (1.1 * t).sin(),
            yaw_rate_rad_s: 0.4 * (0.7 * t + 0.2).cos(),
        };
        let gamma = model.generalized_wrench(&wrench(t));
        let acc = model.acceleration(speed, &gamma);
        let lhs = regressor(speed, &acc, l_w) * phi + model.rolling_resistance(speed);
        let err = (lhs - gamma).norm();
        assert!(err < 1e-9 * (1.0 + gamma.norm()), "Yφ + R − Γ = {err:e}");
    }
}

#[test]
fn mass_matrix_does_not_depend_on_heading_and_matches_kinetic_energy() {
    // Regression against the paper's Eq. 5/8, whose M_w depends on θ: the body-frame
    // dynamics of a cart cannot depend on its absolute heading.
    let model = WheelchairModel::new(asymmetric(preset("occupied")), G).expect("model");
    let c = model.config().mass;
    let speed = WheelchairSpeed {
        forward_m_s: 0.3,
        yaw_rate_rad_s: -0.2,
    };
    // kinetic energy from the CoM velocity directly: v_c = (v − ω p_y, ω p_x)
    let (v, w) = (speed.forward_m_s, speed.yaw_rate_rad_s);
    let vc = Vector2::new(v - w * c.com_y_m, w * c.com_x_m);
    let t_direct =
        0.5 * c.total_mass_kg * vc.norm_squared() + 0.5 * c.yaw_inertia_com_kg_m2 * w * w;
    assert!((model.kinetic_energy_j(speed) - t_direct).abs() < 1e-12);
    // the acceleration is the same whatever the heading
    let gamma = Vector2::new(30.0, 4.0);
    let a0 = model.derivative(
        &WheelchairState {
            speed,
            ..Default::default()
        },
        &gamma,
    );
    for heading in [0.5, 1.7, -2.9] {
        let a = model.derivative(
            &WheelchairState {
                speed,
                heading_rad: heading,
                ..Default::default()
            },
            &gamma,
        );
        assert_eq!(a.forward_accel_m_s2, a0.forward_accel_m_s2);
        assert_eq!(a.yaw_accel_rad_s2, a0.yaw_accel_rad_s2);
    }
}

#[test]
fn coriolis_term_is_energy_neutral_and_has_both_rows() {
    // Regression against the paper's Eq. 8, whose C_w has one non-zero entry: the correct
    // term [−m p_x ω², m p_x v ω] does no work (q̇ᵀ C q̇ = 0) but is non-zero in both rows.
    let model = WheelchairModel::new(asymmetric(preset("occupied")), G).expect("model");
    let speed = WheelchairSpeed {
        forward_m_s: 0.4,
        yaw_rate_rad_s: 0.3,
    };
    let c = model.coriolis(speed);
    assert!(c.dot(&speed.to_vector()).abs() < 1e-12);
    assert!(c[0].abs() > 0.1 && c[1].abs() > 0.1, "{c:?}");
}

/// `WheelchairMass::with_payload` against an independent composition: both bodies' yaw inertias
/// taken about the axle midpoint (the origin of {W}), summed, and moved back to the loaded CoM —
/// `I_c = Σ (I_i + m_i |r_i|²) − M |c|²` — instead of about the loaded CoM directly.
#[test]
fn a_payload_adds_its_mass_moment_and_inertia_about_the_loaded_com() {
    use attendant_model::wheelchair::WheelchairMass;
    let empty = WheelchairMass {
        total_mass_kg: 11.8,
        com_x_m: 0.05,
        com_y_m: 0.01,
        yaw_inertia_com_kg_m2: 0.9,
    };
    let (m_p, r_p, own_per_kg) = (67.6, [0.15, -0.04], 0.03);
    let loaded = empty.with_payload(m_p, r_p, own_per_kg);
    let m = empty.total_mass_kg + m_p;
    let c = [
        (empty.total_mass_kg * empty.com_x_m + m_p * r_p[0]) / m,
        (empty.total_mass_kg * empty.com_y_m + m_p * r_p[1]) / m,
    ];
    let about_origin = empty.yaw_inertia_com_kg_m2
        + empty.total_mass_kg * (empty.com_x_m.powi(2) + empty.com_y_m.powi(2))
        + m_p * own_per_kg
        + m_p * (r_p[0].powi(2) + r_p[1].powi(2));
    let want = about_origin - m * (c[0].powi(2) + c[1].powi(2));
    assert!((loaded.total_mass_kg - m).abs() < 1e-12);
    assert!((loaded.com_x_m - c[0]).abs() < 1e-12 && (loaded.com_y_m - c[1]).abs() < 1e-12);
    assert!(
        (loaded.yaw_inertia_com_kg_m2 - want).abs() < 1e-9,
        "{} vs {want}",
        loaded.yaw_inertia_com_kg_m2
    );
    // no payload: the chair unchanged
    let same = empty.with_payload(0.0, r_p, own_per_kg);
    assert!((same.com_x_m - empty.com_x_m).abs() < 1e-15);
    assert!((same.yaw_inertia_com_kg_m2 - empty.yaw_inertia_com_kg_m2).abs() < 1e-15);
}
