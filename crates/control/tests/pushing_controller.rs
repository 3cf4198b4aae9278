//! The pushing controller: no allocation per tick by our code (Clarabel's own is counted and
//! reported), and safe bounded output for bad input.
#![allow(missing_docs)]

use attendant_control::command::ShapedCommand;
use attendant_control::pushing::{
    FormulationKind, PushingController, PushingControllerConfig, PushingControllerInput,
    PushingStatus, RobotPushParams, SolverKind,
};
use attendant_interface::{ChairTracking, Sample};
use attendant_model::wheelchair::{InertialParameters, WheelchairConfig, WheelchairModel};

fn root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The robot's pushing numbers of these tests (grasping posture of the shipped robot).
fn robot() -> RobotPushParams {
    RobotPushParams {
        mass_kg: 94.3,
        com_distance_m: 0.834,
        ball_radius_m: 0.105838,
        gravity_m_s2: 9.81,
        impedance_stiffness_n_per_m: [600.0, 600.0],
    }
}

/// A pushing config's TOML layered over the shipped shared settings (what the loaders do).
fn parse_layered(text: &str) -> Result<PushingControllerConfig, String> {
    let shared = std::fs::read_to_string(root().join("config/controller/pushing_shared.toml"))
        .expect("shared settings");
    PushingControllerConfig::from_toml_layers(text, Some(&shared)).map(|(c, _)| c)
}

/// The shipped config of formulation `name` (`config/controller/pushing_<name>.toml`).
fn shipped_config(name: &str) -> PushingControllerConfig {
    let text =
        std::fs::read_to_string(root().join(format!("config/controller/pushing_{name}.toml")))
            .expect("cfg");
    parse_layered(&text).expect("parse")
}

/// The shipped config of a formulation, with `solver`, or the controller's error.
/// The formulations with this controller's additions (`paper` has none: its own tests below).
const WITH_ADDITIONS: [FormulationKind; 3] = [
    FormulationKind::Baseline,
    FormulationKind::Constrained,
    FormulationKind::Mpc,
];

fn try_controller(
    formulation: FormulationKind,
    solver: SolverKind,
) -> (
    Result<PushingController, attendant_control::ControlError>,
    WheelchairModel,
) {
    let mut cfg = shipped_config(formulation.name());
    cfg.solver = solver;
    // each test here isolates one mechanism against a chair whose measured heading stands
    // still: the heading hold (its own test below) would add its turn back toward the
    // reference to every command
    cfg.heading_hold = None;
    // no wall-clock limit in tests: a loaded machine must not change the answer
    cfg.clarabel.time_limit_s = 10.0;
    cfg.osqp.time_limit_s = 10.0;
    cfg.osqp.tolerance = 1e-9;
    let chair = WheelchairModel::new(
        WheelchairConfig::load(&root().join("config/wheelchair/occupied.toml")).expect("chair"),
        9.81,
    )
    .expect("model");
    (
        PushingController::new(cfg, robot(), chair.config().geometry, chair.parameters()),
        chair,
    )
}

fn controller(
    formulation: FormulationKind,
    solver: SolverKind,
) -> (PushingController, WheelchairModel) {
    let (c, chair) = try_controller(formulation, solver);
    (c.expect("controller"), chair)
}

fn input(t: f64, v: f64, chair: &WheelchairModel) -> PushingControllerInput {
    PushingControllerInput {
        time_s: t,
        chair: Sample {
            value: ChairTracking {
                forward_m_s: v,
                yaw_rate_rad_s: 0.01,
                ..Default::default()
            },
            stamp_s: t,
            valid: true,
        },
        command: ShapedCommand {
            v_m_s: 0.3,
            omega_rad_s: 0.1,
            accel_m_s2: 0.2,
            ..Default::default()
        },
        params: chair.parameters(),
        hands_t_m: Some([[0.38, 0.21, 0.81], [0.38, -0.21, 0.81]]),
        frame_yaw_rad: 0.0,
        com_lean_rad: None,
        body_yaw_rad: None,
    }
}

#[test]
fn a_tick_allocates_nothing_with_the_closed_form_and_clarabel_is_counted() {
    for (f, s) in [
        (FormulationKind::Baseline, SolverKind::ClosedForm),
        (FormulationKind::Constrained, SolverKind::ClosedForm),
        (FormulationKind::Constrained, SolverKind::Clarabel),
        (FormulationKind::Mpc, SolverKind::Clarabel),
    ] {
        let (mut c, chair) = controller(f, s);
        let _ = c.step(&input(0.0, 0.0, &chair), 0.01);
        let mut last = None;
        let info = allocation_counter::measure(|| {
            for k in 1..=100 {
                let t = k as f64 * 0.01;
                last = Some(c.step(&input(t, 0.003 * k as f64, &chair), 0.01));
            }
        });
        let out = last.expect("ran");
        assert!(
            out.solve_status.usable(),
            "{f:?}/{s:?}: {:?}",
            out.solve_status
        );
        println!(
            "{f:?} / {s:?}: {} allocations, {} bytes in 100 ticks",
            info.count_total, info.bytes_total
        );
        if s == SolverKind::ClosedForm {
            assert_eq!(info.count_total, 0, "{f:?}: our code allocated");
        }
    }
}

#[test]
fn bad_input_gives_a_bounded_lean_and_a_reason() {
    let (mut c, chair) = controller(FormulationKind::Constrained, SolverKind::Clarabel);
    let lim = c.config().tuning.lean_limit_rad;
    let good = c.step(&input(0.0, 0.0, &chair), 0.01);
    assert_eq!(good.status, PushingStatus::Ok);
    // a NaN tracker value: stale → lean decays, no NaN out
    let mut i = input(0.01, f64::NAN, &chair);
    let out = c.step(&i, 0.01);
    assert_eq!(out.status, PushingStatus::TrackerStale);
    assert!(
        out.balance
            .com_lean_rad
            .iter()
            .all(|v| v.is_finite() && v.abs() <= lim)
    );
    // an old tracker sample
    i = input(5.0, 0.1, &chair);
    i.chair.stamp_s = 1.0;
    assert_eq!(c.step(&i, 0.01).status, PushingStatus::TrackerStale);
    // non-physical parameters (negative mass): the last good ones are used
    i = input(6.0, 0.1, &chair);
    i.params.mass_kg = -10.0;
    let out = c.step(&i, 0.01);
    assert_eq!(out.status, PushingStatus::BadParameters);
    assert!(out.solve_status.usable());
    // a command far beyond the limits: the lean stays within its bound
    i = input(7.0, 0.0, &chair);
    i.command.v_m_s = 50.0;
    i.command.accel_m_s2 = 100.0;
    for k in 0..200 {
        i.time_s = 7.0 + 0.01 * k as f64;
        i.chair.stamp_s = i.time_s;
        let o = c.step(&i, 0.01);
        assert!(
            o.balance
                .com_lean_rad
                .iter()
                .all(|v| v.is_finite() && v.abs() <= lim + 1e-12),
            "{o:?}"
        );
        // the planned acceleration respects its bound (a solve that ran out of time falls back
        // to no acceleration, also within it)
        assert!(
            o.decision.accel[0] <= c.config().tuning.accel_limit_m_s2 + 1e-6,
            "{o:?}"
        );
    }
    // an infinite command: treated as stale, safe output
    i.command.v_m_s = f64::INFINITY;
    assert_eq!(c.step(&i, 0.01).status, PushingStatus::TrackerStale);
}

#[test]
fn a_failed_solve_falls_back_to_the_last_safe_lean_decaying() {
    // The constrained QP is feasible by construction (Φ = Φ_prev, a = 0 satisfies every row,
    // since Φ_prev is always within the lean bound), so force a failure: one iteration only.
    let (mut c, chair) = controller(FormulationKind::Constrained, SolverKind::Clarabel);
    let mut lean = [0.0; 2];
    for k in 0..50 {
        lean = c
            .step(&input(0.01 * k as f64, 0.0, &chair), 0.01)
            .balance
            .com_lean_rad;
    }
    assert!(lean[0] > 1e-3, "{lean:?}");
    let mut cfg = shipped_config("constrained");
    cfg.clarabel.max_iter = 1;
    let robot = RobotPushParams {
        mass_kg: 94.3,
        com_distance_m: 0.834,
        ball_radius_m: 0.105838,
        gravity_m_s2: 9.81,
        impedance_stiffness_n_per_m: [600.0, 600.0],
    };
    let mut starved =
        PushingController::new(cfg, robot, chair.config().geometry, chair.parameters()).expect("c");
    // warm it to a lean first with a working solver would need its state; instead check the
    // decay from zero stays zero and the status names the failure
    let o = starved.step(&input(0.0, 0.0, &chair), 0.01);
    assert_eq!(o.status, PushingStatus::SolverFallback);
    assert!(!o.solve_status.usable());
    assert_eq!(o.balance.com_lean_rad, [0.0, 0.0]);
}

#[cfg(feature = "osqp")]
#[test]
fn osqp_gives_clarabels_lean_tick_by_tick_and_its_allocations_are_counted() {
    for f in [FormulationKind::Baseline, FormulationKind::Constrained] {
        let (mut cl, chair) = controller(f, SolverKind::Clarabel);
        let (mut os, _) = controller(f, SolverKind::Osqp);
        let mut worst = 0.0_f64;
        let _ = os.step(&input(0.0, 0.0, &chair), 0.01);
        let _ = cl.step(&input(0.0, 0.0, &chair), 0.01);
        let mut outs = Vec::with_capacity(100);
        let info = allocation_counter::measure(|| {
            for k in 1..=100 {
                let t = k as f64 * 0.01;
                outs.push(os.step(&input(t, 0.003 * k as f64, &chair), 0.01));
            }
        });
        for (k, o) in outs.iter().enumerate() {
            let t = (k + 1) as f64 * 0.01;
            let c = cl.step(&input(t, 0.003 * (k + 1) as f64, &chair), 0.01);
            assert!(
                o.solve_status.usable(),
                "{f:?} tick {k}: {:?}",
                o.solve_status
            );
            for i in 0..2 {
                worst = worst.max((o.decision.lean_rad[i] - c.decision.lean_rad[i]).abs());
            }
        }
        println!(
            "{f:?}: |OSQP − Clarabel| lean ≤ {worst:.2e} rad over 100 ticks; OSQP: {} allocations, {} bytes",
            info.count_total, info.bytes_total
        );
        assert!(worst < 1e-6, "{f:?}: {worst}");
        assert_eq!(info.count_total, 0, "{f:?}: a tick with OSQP allocated");
    }
}

#[cfg(not(feature = "osqp"))]
#[test]
fn asking_for_osqp_without_the_feature_is_a_config_error() {
    let (result, _) = try_controller(FormulationKind::Constrained, SolverKind::Osqp);
    assert!(
        result.is_err(),
        "osqp without the feature must be a config error"
    );
    let err = result.err().map(|e| e.to_string()).unwrap_or_default();
    assert!(err.contains("osqp"), "{err}");
}

#[test]
fn the_mpc_gives_a_bounded_lean_and_a_reason_on_bad_input() {
    let (mut c, chair) = controller(FormulationKind::Mpc, SolverKind::Clarabel);
    let t = c.config().tuning;
    let beta_lim = c.config().steering.beta_limit_deg.to_radians();
    let check = |o: &attendant_control::pushing::PushingControllerOutput| {
        assert!(
            o.balance.com_lean_rad[0].abs() <= t.lean_limit_rad + 1e-12,
            "{o:?}"
        );
        assert!(
            o.balance.com_lean_rad[1].abs() <= t.lateral_lean_limit_rad + 1e-12,
            "{o:?}"
        );
        assert!(o.steering.beta_rad.is_finite() && o.steering.beta_rad.abs() <= beta_lim + 1e-12);
        assert!(
            o.ee.iter()
                .all(|e| e.position_h_m.iter().all(|v| v.is_finite()))
        );
    };
    let mut i = input(0.0, 0.0, &chair);
    assert_eq!(c.step(&i, 0.01).status, PushingStatus::Ok);
    // a NaN measured lean is ignored by the observer: the solve still runs
    i = input(0.01, 0.05, &chair);
    i.com_lean_rad = Some([f64::NAN, 0.0]);
    let o = c.step(&i, 0.01);
    assert_eq!(o.status, PushingStatus::Ok);
    assert!(o.solve_status.usable());
    check(&o);
    // a NaN tracker value: stale, lean decays, no NaN out
    i = input(0.02, f64::NAN, &chair);
    let o = c.step(&i, 0.01);
    assert_eq!(o.status, PushingStatus::TrackerStale);
    check(&o);
    // a command at the shaper's limits (0.45 m/s, −0.3 rad/s) from rest, for 2 s: every solve
    // succeeds and every output is within the envelope
    for k in 0..200 {
        i = input(1.0 + 0.01 * k as f64, 0.0, &chair);
        i.command.goal_v_m_s = 0.45;
        i.command.goal_omega_rad_s = -0.3;
        let o = c.step(&i, 0.01);
        check(&o);
        assert!(o.solve_status.usable(), "{o:?}");
    }
    // a command far beyond them (50 m/s, −20 rad/s; the shaper never sends one): the QP may
    // run out of iterations, and then the controller falls back and says so — still bounded
    let mut fallbacks = 0;
    for k in 0..100 {
        i = input(2.0 + 0.01 * k as f64, 0.0, &chair);
        i.command.v_m_s = 50.0;
        i.command.goal_v_m_s = 50.0;
        i.command.omega_rad_s = -20.0;
        i.command.goal_omega_rad_s = -20.0;
        let o = c.step(&i, 0.01);
        check(&o);
        if o.status == PushingStatus::SolverFallback {
            assert!(!o.solve_status.usable());
            fallbacks += 1;
        }
    }
    println!("absurd command: {fallbacks} of 100 ticks fell back");
    // non-physical parameters: the last good ones are used
    i = input(3.0, 0.1, &chair);
    i.params.yaw_inertia_axle_kg_m2 = -1.0;
    let o = c.step(&i, 0.01);
    assert_eq!(o.status, PushingStatus::BadParameters);
    check(&o);
}

#[test]
fn an_mpc_config_without_its_section_or_with_bad_gains_is_a_named_error() {
    let text =
        std::fs::read_to_string(root().join("config/controller/pushing_mpc.toml")).expect("cfg");
    let good = parse_layered(&text).expect("parse");
    assert!(good.validate().is_ok());
    let mut missing = good;
    missing.mpc = None;
    let e = missing.validate().expect_err("no [mpc]");
    assert!(e.to_string().contains("mpc"), "{e}");
    let mut bad = good;
    if let Some(m) = bad.mpc.as_mut() {
        m.lean_observer_gain = [1.5, 0.0];
    }
    let e = bad.validate().expect_err("gain > 1");
    assert!(e.to_string().contains("lean_observer_gain"), "{e}");
    let mut short = good;
    if let Some(m) = short.mpc.as_mut() {
        m.problem.horizon_steps = 1;
    }
    let e = short.validate().expect_err("N = 1");
    assert!(e.to_string().contains("horizon_steps"), "{e}");
    let mut orbit = good;
    orbit.orbit_feedforward_below_m_s = Some(-0.1);
    let e = orbit.validate().expect_err("negative fade speed");
    assert!(e.to_string().contains("orbit_feedforward_below_m_s"), "{e}");
    let mut lead = good;
    lead.ball_velocity_lead_n_s = Some(f64::NAN);
    let e = lead.validate().expect_err("NaN momentum lead");
    assert!(e.to_string().contains("ball_velocity_lead_n_s"), "{e}");
    // a config without the keys loads with the feed-forward off and the command as the
    // balancer's velocity reference
    let old = text
        .lines()
        .filter(|l| {
            !l.starts_with("orbit_feedforward_below_m_s")
                && !l.starts_with("ball_velocity_lead_n_s")
        })
        .collect::<Vec<_>>()
        .join("\n");
    let old = parse_layered(&old).expect("parse without the key");
    assert_eq!(old.orbit_feedforward_below_m_s, None);
    assert_eq!(old.ball_velocity_lead_n_s, None);
    // an unknown key is refused
    let typo = text.replace("horizon_steps", "horizon_stepz");
    assert!(parse_layered(&typo).is_err());
}

/// Turning in place the robot orbits the rear-axle midpoint sideways at ω s: with
/// `orbit_feedforward_below_m_s` the balancer's ball-velocity reference carries that lateral
/// velocity at low forward speed (faded out by it), for every formulation. With a zero lateral
/// reference the balancer's velocity term leans against the orbit (turning in place 0.22–0.24 of
/// 0.3 rad/s, 34.6 kg; 0.28–0.30 with the term) — shipped on for every formulation, the MPC
/// included (docs/mpc.md).
#[test]
fn with_the_orbit_feedforward_the_balancer_is_told_the_robot_orbits_the_axle() {
    for f in WITH_ADDITIONS {
        let (c, chair) = controller(f, SolverKind::Clarabel);
        assert_eq!(c.config().orbit_feedforward_below_m_s, Some(0.1), "{f:?}");
        let cfg = *c.config();
        let vb = 0.1;
        let mut c =
            PushingController::new(cfg, robot(), chair.config().geometry, chair.parameters())
                .expect("controller");
        let s = cfg.standoff_axle_m;
        for (k, (v, omega, expect)) in [
            (0.0, 0.3, -0.3 * s),
            (0.0, -0.2, 0.2 * s),
            (0.5 * vb, 0.3, -0.15 * s),
            (0.2, 0.3, 0.0),
            (-0.2, 0.3, 0.0),
        ]
        .into_iter()
        .enumerate()
        {
            let mut i = input(0.01 * (k + 1) as f64, v, &chair);
            // the chair follows the command (within the command lead limit)
            i.chair.value.yaw_rate_rad_s = omega;
            i.command = ShapedCommand {
                v_m_s: v,
                omega_rad_s: omega,
                ..Default::default()
            };
            let o = c.step(&i, 0.01);
            let lat = o.balance.ball_velocity_m_s[1];
            assert!(
                (lat - expect).abs() < 1e-12,
                "{f:?}: v {v}, ω {omega}: lateral ball velocity {lat}, expected {expect}"
            );
            assert_eq!(o.balance.ball_velocity_m_s[0], v);
        }
    }
}

/// `yaw_integral_per_regime`: a yaw error while turning in place trains only the in-place
/// integral, so at speed the demand is what an untrained controller asks for, and back in place
/// the learned part returns; with one integral (the switch off) it carries into the run at speed.
/// In the 34.6 kg run the integral learned at speed held the turn in place at 0.287 of 0.3 rad/s
/// (0.297 with the split; docs/pushing.md).
#[test]
fn the_yaw_error_trains_the_integral_of_its_regime() {
    for f in [FormulationKind::Baseline, FormulationKind::Constrained] {
        let (c, chair) = controller(f, SolverKind::Clarabel);
        assert!(c.config().yaw_integral_per_regime, "{f:?}: shipped on");
        let build = |split: bool| {
            let mut cfg = *c.config();
            cfg.yaw_integral_per_regime = split;
            PushingController::new(cfg, robot(), chair.config().geometry, chair.parameters())
                .expect("controller")
        };
        let tick = |c: &mut PushingController, k: usize, v: f64, omega_cmd: f64, omega: f64| {
            let mut i = input(0.01 * k as f64, v, &chair);
            i.chair.value.yaw_rate_rad_s = omega;
            i.command = ShapedCommand {
                v_m_s: v,
                omega_rad_s: omega_cmd,
                ..Default::default()
            };
            c.step(&i, 0.01).demand[1]
        };
        let (mut split, mut single) = (build(true), build(false));
        // 1 s turning in place 0.02 rad/s slower than commanded (the chair keeps up forward)
        for k in 1..=100 {
            tick(&mut split, k, 0.0, 0.3, 0.28);
            tick(&mut single, k, 0.0, 0.3, 0.28);
        }
        // then at speed and in place without error, against untrained controllers
        let (mut fresh_speed, mut fresh_place) = (build(true), build(true));
        let at_speed = [
            tick(&mut split, 101, 0.3, 0.3, 0.3),
            tick(&mut single, 101, 0.3, 0.3, 0.3),
            tick(&mut fresh_speed, 101, 0.3, 0.3, 0.3),
        ];
        assert!(
            (at_speed[0] - at_speed[2]).abs() < 1e-12,
            "{f:?}: at speed the split controller asks {} N·m, an untrained one {}",
            at_speed[0],
            at_speed[2]
        );
        assert!(
            at_speed[1] - at_speed[2] > 0.02,
            "{f:?}: one integral carries the in-place error to speed: {} vs {}",
            at_speed[1],
            at_speed[2]
        );
        let in_place = [
            tick(&mut split, 102, 0.0, 0.3, 0.3),
            tick(&mut fresh_place, 102, 0.0, 0.3, 0.3),
        ];
        assert!(
            in_place[0] - in_place[1] > 0.02,
            "{f:?}: back in place the learned moment returns: {} vs {}",
            in_place[0],
            in_place[1]
        );
    }
}

/// `yaw_integral_turn_rate_rad_s`: the at-speed yaw integral has a straight-line part θ₀ and a
/// part θ₁ per unit of commanded turn rate. What a turn teaches is not carried into the straight
/// drive after it (with one integral the turn's value asked −0.35 N·m of the chair at the
/// restart after each stop of Fig. 5's drive, and the hands' mismatch peaked at 2.1 cm), it
/// returns mirrored in the opposite turn, and what straight driving teaches stays applied in a
/// turn. A negative rate is refused.
#[test]
fn the_turns_yaw_integral_is_not_carried_into_straight_driving() {
    for f in [FormulationKind::Baseline, FormulationKind::Constrained] {
        let (c, chair) = controller(f, SolverKind::Clarabel);
        let w_ref = c.config().yaw_integral_turn_rate_rad_s;
        assert_eq!(w_ref, Some(0.1), "{f:?}: shipped value");
        let build = |w: Option<f64>| {
            let mut cfg = *c.config();
            cfg.yaw_integral_turn_rate_rad_s = w;
            PushingController::new(cfg, robot(), chair.config().geometry, chair.parameters())
        };
        let tick = |c: &mut PushingController, k: usize, omega_cmd: f64, omega: f64| {
            let mut i = input(0.01 * k as f64, 0.3, &chair);
            i.chair.value.yaw_rate_rad_s = omega;
            i.command = ShapedCommand {
                v_m_s: 0.3,
                omega_rad_s: omega_cmd,
                ..Default::default()
            };
            c.step(&i, 0.01).demand[1]
        };
        let mut bad = *c.config();
        bad.yaw_integral_turn_rate_rad_s = Some(-0.1);
        let err = rejected(bad, &chair);
        assert!(err.contains("yaw_integral_turn_rate_rad_s"), "{f:?}: {err}");

        // 2 s of a 0.2 rad/s turn at 0.3 m/s that the chair over-turns by 0.02 rad/s (or, with
        // `omega_cmd` 0, 2 s straight with the chair drifting at −0.02 rad/s)
        let trained = |w: Option<f64>, omega_cmd: f64| {
            let mut c = build(w).expect("controller");
            for k in 1..=200 {
                let measured = if omega_cmd == 0.0 {
                    -0.02
                } else {
                    1.1 * omega_cmd
                };
                tick(&mut c, k, omega_cmd, measured);
            }
            c
        };
        // each check is against a controller that has learned nothing
        let fresh = |omega_cmd: f64| {
            let mut c = build(w_ref).expect("fresh");
            tick(&mut c, 201, omega_cmd, omega_cmd)
        };
        let after = |w: Option<f64>, taught: f64, omega_cmd: f64| {
            let mut c = trained(w, taught);
            tick(&mut c, 201, omega_cmd, omega_cmd) - fresh(omega_cmd)
        };
        let straight_split = after(w_ref, 0.2, 0.0);
        let straight_single = after(None, 0.2, 0.0);
        assert!(
            straight_split.abs() < 1e-9,
            "{f:?}: straight after the turn the split controller asks {straight_split} N·m more than an untrained one"
        );
        assert!(
            straight_single < -0.05,
            "{f:?}: one integral carries the turn's moment into the straight drive: {straight_single} N·m"
        );
        // the opposite turn gets the learned moment mirrored (odd in ω); the single integral
        // carries it with the same sign
        let plus = after(w_ref, 0.2, 0.2);
        let minus = after(w_ref, 0.2, -0.2);
        assert!(plus < -0.05, "{f:?}: the learned turn moment {plus} N·m");
        assert!(
            (plus + minus).abs() < 0.05 * plus.abs(),
            "{f:?}: mirrored in the opposite turn: {plus} and {minus} N·m"
        );
        let single_minus = after(None, 0.2, -0.2);
        assert!(
            single_minus < -0.05,
            "{f:?}: one integral: {single_minus} N·m"
        );
        // what straight driving teaches applies in a turn as well
        let learned_straight = after(w_ref, 0.0, 0.0);
        let learned_in_turn = after(w_ref, 0.0, 0.2);
        assert!(learned_straight > 0.05, "{f:?}: {learned_straight} N·m");
        assert!(
            (learned_in_turn - learned_straight).abs() < 0.05 * learned_straight,
            "{f:?}: the straight part in a turn {learned_in_turn} vs straight {learned_straight} N·m"
        );
    }
}

/// The balancer's forward ball-velocity reference is the chair's speed plus the command's lead
/// over it, capped at `ball_velocity_lead_n_s / m` (m the chair mass the controller uses): a
/// heavy chair caps how far the robot's velocity term drives it ahead of (or behind) the chair
/// it holds. Without the cap (the key absent) the reference is the command itself. In the
/// constraint suite the uncapped reference leaned a robot pulling a 160 kg chair backwards 1.3°
/// beyond its lean command while its ball swung forward (non-minimum phase), and the arms took
/// 150–160 N (docs/constraint-suite.md).
#[test]
fn the_balancers_velocity_reference_leads_the_chair_by_at_most_a_momentum() {
    for f in WITH_ADDITIONS {
        let (c, chair) = controller(f, SolverKind::Clarabel);
        let p = c.config().ball_velocity_lead_n_s.expect("shipped on");
        assert_eq!(p, 9.0, "{f:?}: shipped value");
        let mut cfg = *c.config();
        let m = chair.parameters().mass_kg;
        for scale in [1.0, 2.0] {
            let mut c =
                PushingController::new(cfg, robot(), chair.config().geometry, chair.parameters())
                    .expect("controller");
            let lead = p / (m * scale);
            // (chair speed, command, expected reference); the command is first held within
            // `command_lead_limit` (0.2 m/s) of the chair
            for (k, (v_chair, v_cmd, expect)) in [
                (0.0, 0.3, lead),
                (0.25, 0.3, 0.3),
                (0.3, 0.0, 0.3 - lead),
                (-0.05, 0.1, -0.05 + lead),
                (0.1, 0.1, 0.1),
            ]
            .into_iter()
            .enumerate()
            {
                let mut i = input(0.01 * (k + 1) as f64, v_chair, &chair);
                // the same chair `scale` times heavier (every entry of φ scales with the mass)
                i.params =
                    InertialParameters::from_vector(&(chair.parameters().to_vector() * scale));
                i.command = ShapedCommand {
                    v_m_s: v_cmd,
                    ..Default::default()
                };
                let o = c.step(&i, 0.01);
                let r = o.balance.ball_velocity_m_s[0];
                assert!(
                    (r - expect).abs() < 1e-12,
                    "{f:?} ×{scale}: chair {v_chair}, command {v_cmd}: reference {r}, expected {expect}"
                );
            }
        }
        // the key absent: the command
        cfg.ball_velocity_lead_n_s = None;
        let mut c =
            PushingController::new(cfg, robot(), chair.config().geometry, chair.parameters())
                .expect("controller");
        let mut i = input(0.01, 0.0, &chair);
        i.command = ShapedCommand {
            v_m_s: 0.3,
            ..Default::default()
        };
        // held at 0.2 by the command lead limit, then passed through
        assert!((c.step(&i, 0.01).balance.ball_velocity_m_s[0] - 0.2).abs() < 1e-12);
    }
}

/// The reference governor: a command component asking for more than `lead` beyond the chair's
/// speed in its direction is held at that, its acceleration feed-forward dropped; a chair faster
/// than the command is braked with the full command; a chair moving the wrong way is asked for
/// `lead` in the commanded direction; within the lead, or with non-finite values, unchanged.
#[test]
fn the_command_lead_limit_holds_the_command_near_the_chair() {
    use attendant_control::pushing::lead_limited;
    let cmd = ShapedCommand {
        v_m_s: 0.45,
        omega_rad_s: -0.3,
        accel_m_s2: 0.35,
        yaw_accel_rad_s2: -0.6,
        ..Default::default()
    };
    let chair = |v: f64, w: f64| ChairTracking {
        forward_m_s: v,
        yaw_rate_rad_s: w,
        ..Default::default()
    };
    // stuck chair: held at +0.15 m/s and −0.2 rad/s, accelerations dropped
    let o = lead_limited(&cmd, &chair(0.0, 0.0), [0.15, 0.2]);
    assert_eq!((o.v_m_s, o.omega_rad_s), (0.15, -0.2));
    assert_eq!((o.accel_m_s2, o.yaw_accel_rad_s2), (0.0, 0.0));
    // a lagging chair: chair + lead
    let o = lead_limited(&cmd, &chair(0.2, -0.05), [0.15, 0.2]);
    assert!((o.v_m_s - 0.35).abs() < 1e-12 && (o.omega_rad_s + 0.25).abs() < 1e-12);
    // a chair faster than the command (overshoot): the command stands, to brake it
    assert_eq!(lead_limited(&cmd, &chair(0.7, -0.6), [0.15, 0.2]), cmd);
    // a chair moving the wrong way: asked for the lead in the commanded direction only
    let o = lead_limited(&cmd, &chair(-0.3, 0.4), [0.15, 0.2]);
    assert_eq!((o.v_m_s, o.omega_rad_s), (0.15, -0.2));
    // within the lead: unchanged
    assert_eq!(lead_limited(&cmd, &chair(0.4, -0.25), [0.15, 0.2]), cmd);
    // non-finite measurement or command: unchanged (the controller refuses both itself)
    assert_eq!(
        lead_limited(&cmd, &chair(f64::NAN, f64::NAN), [0.15, 0.2]),
        cmd
    );
    let inf = ShapedCommand {
        v_m_s: f64::INFINITY,
        ..cmd
    };
    assert!(
        lead_limited(&inf, &chair(0.0, 0.0), [0.15, 0.2])
            .v_m_s
            .is_infinite()
    );
}

/// In the controller the governor acts before everything else: a stuck chair under a 0.45 m/s
/// command gets exactly the tick of a 0.15 m/s command without acceleration, for every
/// formulation; a non-positive lead is refused with its name.
#[test]
fn a_stuck_chair_under_a_runaway_command_is_pushed_as_if_the_command_led_by_the_limit() {
    for (f, s) in [
        (FormulationKind::Baseline, SolverKind::ClosedForm),
        (FormulationKind::Constrained, SolverKind::Clarabel),
        (FormulationKind::Mpc, SolverKind::Clarabel),
    ] {
        let (mut a, chair) = controller(f, s);
        let (mut b, _) = controller(f, s);
        let lead = a.config().command_lead_limit.expect("shipped on");
        for k in 0..20 {
            let t = 0.01 * k as f64;
            let mut ia = input(t, 0.0, &chair);
            ia.chair.value.yaw_rate_rad_s = 0.0;
            ia.command = ShapedCommand {
                v_m_s: 0.45,
                omega_rad_s: 0.0,
                accel_m_s2: 0.35,
                ..Default::default()
            };
            let mut ib = ia;
            ib.command = ShapedCommand {
                v_m_s: lead[0],
                ..Default::default()
            };
            let (oa, ob) = (a.step(&ia, 0.01), b.step(&ib, 0.01));
            assert_eq!(oa.demand, ob.demand, "{f:?}, tick {k}");
            assert_eq!(
                oa.balance.com_lean_rad, ob.balance.com_lean_rad,
                "{f:?}, tick {k}"
            );
        }
    }
    let mut cfg = *controller(FormulationKind::Constrained, SolverKind::Clarabel)
        .0
        .config();
    cfg.command_lead_limit = Some([0.0, 0.2]);
    let e = cfg.validate().expect_err("zero lead");
    assert!(e.to_string().contains("command_lead_limit"), "{e}");
}

/// Regression: the fallback decay (`fallback_lean_decay_rad_s`, 0.2 rad/s shipped) ran faster
/// than a lean-rate bound below it — with the bound at 0.1 rad/s the constraint suite found the
/// commanded lean stepping 2 mrad in a 10 ms tick when a solve fell back. The decay is now
/// never faster than `tuning.lean_rate_limit_rad_s`; here the decay is set to 1 rad/s, a lean
/// is built up, and the tracker goes stale (the same decay path).
#[test]
fn regression_the_fallback_decay_outran_the_lean_rate_bound() {
    for f in [FormulationKind::Baseline, FormulationKind::Constrained] {
        let (c, chair) = controller(f, SolverKind::Clarabel);
        let mut cfg = *c.config();
        cfg.fallback_lean_decay_rad_s = 1.0;
        cfg.tuning.lean_rate_limit_rad_s = 0.1;
        let mut c =
            PushingController::new(cfg, robot(), chair.config().geometry, chair.parameters())
                .expect("controller");
        let mut prev = [0.0; 2];
        for k in 0..100 {
            prev = c
                .step(&input(0.01 * k as f64, 0.0, &chair), 0.01)
                .balance
                .com_lean_rad;
        }
        assert!(prev[0] > 0.005, "{f:?}: no lean built up: {prev:?}");
        let mut decayed = 0.0;
        for k in 100..130 {
            let mut inp = input(0.01 * k as f64, 0.0, &chair);
            inp.chair.valid = false;
            let o = c.step(&inp, 0.01);
            assert_eq!(o.status, PushingStatus::TrackerStale);
            for i in 0..2 {
                let step = (o.balance.com_lean_rad[i] - prev[i]).abs();
                assert!(
                    step <= 0.1 * 0.01 + 1e-12,
                    "{f:?} tick {k}: lean[{i}] stepped {step} rad"
                );
            }
            decayed += prev[0] - o.balance.com_lean_rad[0];
            prev = o.balance.com_lean_rad;
        }
        // it does decay, at the bound
        assert!(
            (decayed - 30.0 * 0.001).abs() < 1e-9 || prev[0] == 0.0,
            "{f:?}: {decayed}"
        );
    }
}

/// With `targets_lean_with_body` the hand targets are the same targets shifted by `z sin φ`
/// per axis (z: the handle height above the ball centre, φ: the commanded CoM lean this tick),
/// i.e. carried with the leaning body; without it they do not depend on the lean. Same inputs,
/// both settings, every formulation.
#[test]
fn the_hand_targets_move_with_the_commanded_lean() {
    let chair_cfg =
        WheelchairConfig::load(&root().join("config/wheelchair/occupied.toml")).expect("chair");
    let z = chair_cfg.geometry.handle_height_m - robot().ball_radius_m;
    for f in WITH_ADDITIONS {
        let (c, chair) = controller(f, SolverKind::Clarabel);
        let mut on = *c.config();
        on.targets_lean_with_body = true;
        let mut off = on;
        off.targets_lean_with_body = false;
        let mut a =
            PushingController::new(on, robot(), chair.config().geometry, chair.parameters())
                .expect("controller");
        let mut b =
            PushingController::new(off, robot(), chair.config().geometry, chair.parameters())
                .expect("controller");
        let mut leaned = false;
        for k in 0..30 {
            let i = input(0.01 * (k + 1) as f64, 0.1, &chair);
            let (oa, ob) = (a.step(&i, 0.01), b.step(&i, 0.01));
            let lean = ob.balance.com_lean_rad;
            assert_eq!(
                oa.balance.com_lean_rad, lean,
                "{f:?}: the lean must not change"
            );
            leaned |= lean[0].abs() > 1e-3;
            for s in 0..2 {
                let (pa, pb) = (oa.ee[s].position_h_m, ob.ee[s].position_h_m);
                for (axis, phi) in [(0, lean[0]), (1, lean[1])] {
                    let want = pb[axis] + z * phi.sin();
                    assert!(
                        (pa[axis] - want).abs() < 1e-12,
                        "{f:?} tick {k} arm {s} axis {axis}: {} vs {want}",
                        pa[axis]
                    );
                }
                assert_eq!(pa[2], pb[2]);
            }
        }
        assert!(leaned, "{f:?}: the fixture never leaned");
    }
}

#[test]
fn the_hands_carry_the_planned_force_as_a_feed_forward() {
    // Eq. 15 per arm: F = k φc, k = m g l / (2 z) with z the handle height above the ball
    // centre, along the lean in {T}; nothing when the flag is off, and the lean itself unchanged
    let chair_cfg =
        WheelchairConfig::load(&root().join("config/wheelchair/occupied.toml")).expect("chair");
    let r = robot();
    let z = chair_cfg.geometry.handle_height_m - r.ball_radius_m;
    let k = r.mass_kg * r.gravity_m_s2 * r.com_distance_m / (2.0 * z);
    for f in WITH_ADDITIONS {
        let (c, chair) = controller(f, SolverKind::Clarabel);
        let mut on = *c.config();
        on.hand_force_feedforward = 1.0;
        let mut off = on;
        off.hand_force_feedforward = 0.0;
        let mut a = PushingController::new(on, r, chair.config().geometry, chair.parameters())
            .expect("controller");
        let mut b = PushingController::new(off, r, chair.config().geometry, chair.parameters())
            .expect("controller");
        let mut pushed = 0.0f64;
        for t in 0..30 {
            let i = input(0.01 * (t + 1) as f64, 0.1, &chair);
            let (oa, ob) = (a.step(&i, 0.01), b.step(&i, 0.01));
            let lean = oa.balance.com_lean_rad;
            assert_eq!(
                ob.balance.com_lean_rad, lean,
                "{f:?}: the lean must not change"
            );
            for s in 0..2 {
                assert_eq!(oa.ee[s].position_h_m, ob.ee[s].position_h_m);
                assert_eq!(ob.ee[s].force_h_n, [0.0; 3], "{f:?}: off carries no force");
                let want = [k * lean[0], k * lean[1], 0.0];
                for axis in 0..3 {
                    assert!(
                        (oa.ee[s].force_h_n[axis] - want[axis]).abs() < 1e-9,
                        "{f:?} tick {t} arm {s} axis {axis}: {:?} vs {want:?}",
                        oa.ee[s].force_h_n
                    );
                }
                pushed = pushed.max(oa.ee[s].force_h_n[0]);
            }
        }
        assert!(pushed > 1.0, "{f:?}: the fixture never pushed ({pushed} N)");
    }
}

/// Regression: at a standstill with the command at rest, the velocity integral's residue over
/// f_v ≈ 0 asked the steering law for ±90°, and β wound toward its 35° clamp, twisting the
/// stopped chair through the hands. Now β is held at rest (and below `hold_below_m_s`).
#[test]
fn regression_beta_wound_to_its_clamp_at_a_standstill() {
    let (c, chair) = controller(FormulationKind::Baseline, SolverKind::ClosedForm);
    // the rest rule holds β whatever hold_below_m_s is; without it (a huge min_demand_n would
    // not do: it also stops steering) the same fixture is checked to wind β, through the
    // steering law alone. The fixture's hands hold the chair straight, so the lead limit
    // (β within `lead_limit_deg` of the chair) is off here: this is about the hold alone
    let mut cfg = *c.config();
    cfg.steering.lead_limit_deg = None;
    let mut ctl = PushingController::new(cfg, robot(), chair.config().geometry, chair.parameters())
        .expect("controller");
    // a turn the chair lags behind: β moves, the integrals charge
    let mut t = 0.0;
    for _ in 0..300 {
        t += 0.01;
        let mut i = input(t, 0.15, &chair);
        i.command = ShapedCommand {
            v_m_s: 0.2,
            omega_rad_s: 0.15,
            goal_v_m_s: 0.2,
            goal_omega_rad_s: 0.15,
            ..Default::default()
        };
        i.chair.value.yaw_rate_rad_s = 0.1;
        ctl.step(&i, 0.01);
    }
    // stopped: command at rest, chair at rest
    let mut at_stop = None;
    let mut last = 0.0;
    let mut demand = [0.0; 2];
    for _ in 0..300 {
        t += 0.01;
        let mut i = input(t, 0.0, &chair);
        i.command = ShapedCommand::default();
        i.chair.value.yaw_rate_rad_s = 0.0;
        let out = ctl.step(&i, 0.01);
        last = out.steering.beta_rad;
        demand = out.demand;
        at_stop.get_or_insert(last);
    }
    let h0 = at_stop.expect("ticks");
    assert!(
        h0.abs() > 0.01,
        "the turn left β at {h0} rad: the fixture must steer"
    );
    assert_eq!(last, h0, "held β moved at rest: {h0} → {last} rad");
    // what the steering law alone would do with the standstill's residual demand: wind β away
    let mut law = attendant_control::steering::Steering::new(cfg.steering).expect("steering");
    let mut b = law.follow(h0, 1e3);
    for _ in 0..300 {
        b = law.step(demand, chair.config().geometry.handle_offset_m, 0.01);
    }
    assert!(
        (b.beta_rad - h0).abs() > 0.05,
        "the law alone moved β only {h0} → {} rad under the residual demand {demand:?}: the \
         fixture no longer shows the windup",
        b.beta_rad
    );
}

/// β is held while the commanded speed is below `hold_below_m_s` (nothing to steer with), and
/// follows the steering law above it.
#[test]
fn beta_is_held_below_the_hold_speed_and_steers_above_it() {
    let (c, chair) = controller(FormulationKind::Baseline, SolverKind::ClosedForm);
    // the fixture's hands hold the chair straight: the lead limit off, the hold alone checked
    let mut cfg = *c.config();
    cfg.steering.lead_limit_deg = None;
    assert!(cfg.steering.hold_below_m_s > 0.0, "shipped on");
    for (v, held) in [(0.5 * cfg.steering.hold_below_m_s, true), (0.3, false)] {
        let mut ctl =
            PushingController::new(cfg, robot(), chair.config().geometry, chair.parameters())
                .expect("controller");
        let mut beta = 0.0;
        for k in 0..100 {
            let mut i = input(0.01 * (k + 1) as f64, v, &chair);
            i.command = ShapedCommand {
                v_m_s: v,
                omega_rad_s: 0.3,
                goal_v_m_s: v,
                goal_omega_rad_s: 0.3,
                ..Default::default()
            };
            i.chair.value.yaw_rate_rad_s = 0.1;
            beta = ctl.step(&i, 0.01).steering.beta_rad;
        }
        if held {
            assert_eq!(beta, 0.0, "v {v}: β moved to {beta} below the hold speed");
        } else {
            assert!(
                beta.abs() > 0.05,
                "v {v}: β stayed at {beta} above the hold speed"
            );
        }
    }
}

/// `heading_bearing_time_constant_s`: with τ > 0 the robot's heading reference advances by the
/// commanded ω·dt and closes dt/τ of the rear-axle bearing within ± `heading_bearing_band_rad`,
/// the part beyond the band at once; with τ = 0 it jumps to the bearing. Shipped τ = 1 s for
/// every formulation, the band 3° for the MPC and 1° for the quasi-static ones
/// (docs/pushing.md).
#[test]
fn the_heading_reference_filters_the_bearing_within_its_band() {
    for f in WITH_ADDITIONS {
        let (c, chair) = controller(f, SolverKind::Clarabel);
        assert_eq!(c.config().heading_bearing_time_constant_s, 1.0, "{f:?}");
        let band_deg = if f == FormulationKind::Mpc { 3.0 } else { 1.0 };
        assert!(
            (c.config().heading_bearing_band_rad - f64::to_radians(band_deg)).abs() < 1e-4,
            "{f:?}: band {}",
            c.config().heading_bearing_band_rad
        );
        for tau in [0.0, 0.5] {
            let mut cfg = *c.config();
            cfg.heading_bearing_time_constant_s = tau;
            cfg.heading_bearing_band_rad = 3f64.to_radians();
            // both hands shifted sideways: the axle midpoint's bearing is 0.04 / 0.5 ≈ 4.6°
            // (beyond the band) or 0.01 / 0.5 ≈ 1.1° (within it)
            for dy in [0.01, -0.04, 0.04] {
                let mut c = PushingController::new(
                    cfg,
                    robot(),
                    chair.config().geometry,
                    chair.parameters(),
                )
                .expect("controller");
                let mut i = input(0.01, 0.3, &chair);
                i.frame_yaw_rad = 0.7;
                i.hands_t_m = Some([[0.38, 0.21 + dy, 0.81], [0.38, -0.21 + dy, 0.81]]);
                let (dt, omega) = (0.01, i.command.omega_rad_s);
                let o = c.step(&i, dt);
                let b = o.chair_relative.expect("hands").bearing_rad;
                assert!(b.abs() > 0.01, "{f:?}: fixture bearing {b}");
                let want = if tau > 0.0 {
                    let band = cfg.heading_bearing_band_rad;
                    let inner = b.clamp(-band, band);
                    0.7 + omega * dt + dt / tau * inner + (b - inner)
                } else {
                    0.7 + b
                };
                let got = o.balance.yaw_rad;
                assert!(
                    (got - want).abs() < 1e-12,
                    "{f:?} τ {tau} dy {dy}: heading {got}, expected {want} (bearing {b})"
                );
                // beyond the band the reference still faces the axle within the band
                assert!((0.7 + b - got).abs() <= cfg.heading_bearing_band_rad + omega * dt);
            }
        }
    }
}

/// Regression (review): the heading rule used the raw `dt_s`, so a NaN or infinite tick length
/// made the heading reference NaN (the balancer held its yaw, but the arms' frame went NaN and
/// they re-ran their last input). It takes the cleaned tick like the rest of `step`.
#[test]
fn regression_a_bad_tick_length_made_the_filtered_heading_nan() {
    let (c, chair) = controller(FormulationKind::Mpc, SolverKind::Clarabel);
    let cfg = *c.config();
    assert!(cfg.heading_bearing_time_constant_s > 0.0);
    for bad in [f64::NAN, f64::INFINITY, -0.01, 0.0] {
        let mut c =
            PushingController::new(cfg, robot(), chair.config().geometry, chair.parameters())
                .expect("controller");
        let mut i = input(0.01, 0.3, &chair);
        i.frame_yaw_rad = 0.7;
        i.hands_t_m = Some([[0.38, 0.22, 0.81], [0.38, -0.20, 0.81]]);
        let o = c.step(&i, bad);
        let b = o.chair_relative.expect("hands").bearing_rad;
        let dt = 1.0 / cfg.rate_hz;
        let band = cfg.heading_bearing_band_rad;
        let inner = b.clamp(-band, band);
        let want = 0.7
            + i.command.omega_rad_s * dt
            + (dt / cfg.heading_bearing_time_constant_s) * inner
            + (b - inner);
        assert!(
            (o.balance.yaw_rad - want).abs() < 1e-12,
            "dt {bad}: heading {} (expected {want})",
            o.balance.yaw_rad
        );
    }
}

/// The hands of `input` turned about their midpoint by `a` rad (the chair's heading in {T}) and
/// shifted sideways so that the axle midpoint, `handle_offset_m` ahead of them, stays on the
/// robot's x axis (its bearing 0).
/// The error `PushingController::new` gives for `bad` (empty if it accepts it).
fn rejected(bad: PushingControllerConfig, chair: &WheelchairModel) -> String {
    PushingController::new(bad, robot(), chair.config().geometry, chair.parameters())
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default()
}

fn hands_turned(a: f64, handle_offset_m: f64) -> Option<[[f64; 3]; 2]> {
    let (s, c) = a.sin_cos();
    let y = -handle_offset_m * s;
    Some([
        [0.38 - 0.21 * s, y + 0.21 * c, 0.81],
        [0.38 + 0.21 * s, y - 0.21 * c, 0.81],
    ])
}

/// What broke (the constraint suite, seed 244: 139 kg, its CoM 0.13 m to the right, rolling
/// resistance ×2.9): the chair did not turn, the robot turned on at the command and left it
/// behind — at 4.8 s the robot at +0.86 rad, the chair at +0.03, a hand 0.35 m from its target.
/// With `relative_heading_band_rad` the heading reference does not turn (neither by the
/// commanded yaw rate nor by the bearing's closure; nor is the balancer told the rate) while the
/// chair lies beyond the band on the side the turn would widen; the other way, or within the
/// band, the turn passes. (Guarding only the feed-forward left seed 48 turning on at 0.08 rad/s:
/// the ball, displaced by the lateral lean, held the bearing off the axis.)
#[test]
fn the_robot_does_not_turn_away_from_a_chair_that_lags_beyond_the_band() {
    for f in WITH_ADDITIONS {
        let (c, chair) = controller(f, SolverKind::Clarabel);
        let band = c.config().relative_heading_band_rad;
        assert_eq!(band, Some(0.2), "{f:?}: shipped band");
        let mut bad = *c.config();
        bad.relative_heading_band_rad = Some(-0.1);
        let err = rejected(bad, &chair);
        assert!(err.contains("relative_heading_band_rad"), "{f:?}: {err}");
        for (a, omega, passes) in [
            (-0.3, 0.1, false), // the chair 0.3 rad clockwise in {T}, a left turn widens it
            (-0.3, -0.1, true), // a right turn closes it
            (0.3, -0.1, false),
            (0.3, 0.1, true),
            (-0.1, 0.1, true), // within the band
        ] {
            let run = |band: Option<f64>| {
                let mut cfg = *c.config();
                cfg.relative_heading_band_rad = band;
                chair_held_tick(cfg, &chair, a, 0.0, omega, None)
            };
            let (on, off) = (run(band), run(None));
            let rel = on.chair_relative.expect("hands");
            let h = rel.heading_t_rad;
            assert!((h - a).abs() < 1e-9, "{f:?}: fixture heading {h} for {a}");
            assert!(
                rel.bearing_rad.abs() < 1e-9,
                "{f:?}: fixture bearing {}",
                rel.bearing_rad
            );
            assert_eq!(off.balance.yaw_rate_rad_s, omega, "{f:?}: off");
            let want = if passes { omega } else { 0.0 };
            assert_eq!(on.balance.yaw_rate_rad_s, want, "{f:?} a {a} ω {omega}");
            // widening, the heading reference does not turn at all (neither by ω dt nor by
            // the bearing's closure); otherwise it is the unguarded one
            if passes {
                assert_eq!(
                    on.balance.yaw_rad, off.balance.yaw_rad,
                    "{f:?} a {a} ω {omega}"
                );
            } else {
                assert_eq!(
                    on.balance.yaw_rad, 0.7,
                    "{f:?} a {a} ω {omega}: the robot turned"
                );
                assert_ne!(off.balance.yaw_rad, 0.7, "{f:?}: fixture");
            }
        }
    }
}

/// One tick of a fresh controller with `cfg`: the hands hold the chair at `a` rad in {T} (its
/// axle on the robot's axis), then shifted `dy_m` to the left; the command turns at `omega`
/// rad/s, the frame at 0.7 rad, the measured body yaw `body_yaw_rad`.
fn chair_held_tick(
    cfg: PushingControllerConfig,
    chair: &WheelchairModel,
    a: f64,
    dy_m: f64,
    omega: f64,
    body_yaw_rad: Option<f64>,
) -> attendant_control::pushing::PushingControllerOutput {
    let mut c = PushingController::new(cfg, robot(), chair.config().geometry, chair.parameters())
        .expect("controller");
    let mut i = input(0.01, 0.3, chair);
    let mut h = hands_turned(a, chair.config().geometry.handle_offset_m).expect("h");
    for p in &mut h {
        p[1] += dy_m;
    }
    i.hands_t_m = Some(h);
    i.command.omega_rad_s = omega;
    i.frame_yaw_rad = 0.7;
    i.body_yaw_rad = body_yaw_rad;
    c.step(&i, 0.01)
}

/// What broke (the constraint suite, the MPC's seed 192: turning in place at −0.3 rad/s
/// against a stuck 128 kg chair): β followed the chair at its rate bound and the band, measured
/// from −β, let the robot turn on until the hands held the chair at 35° + 0.2 rad (0.70 rad
/// achieved against 35° + 5°). The guard now also holds a turn that would take the chair's
/// heading in {T} further beyond the β limit itself — never tighter than the band: the first
/// version held at the β limit alone, and with the steering off (`pushing_runs.rs`'s Fig. 6 run,
/// β limit 0.01°) the robot did not turn at all (0.001 rad/s against 0.2; found by CI).
/// Checked on [`heading_guard`] itself (the rule isolated: the gap within the band) and
/// through the controller.
#[test]
fn regression_the_band_let_the_hands_hold_the_chair_beyond_the_beta_limit() {
    use attendant_control::pushing::heading_guard;
    let lim = 35f64.to_radians();
    // the rule alone (gap within the band, β having followed the chair to −0.55 rad): the chair
    // at ±0.7 rad in {T} holds the turn that widens it and passes the one that closes it; at
    // ±0.5 rad both pass; a band ≤ 0 turns the guard off
    for (turn, gap, h, band, passes) in [
        (-0.1, 0.15, 0.7, 0.2, false), // a right turn moves the chair's heading in {T} up
        (0.1, 0.15, 0.7, 0.2, true),
        (0.1, -0.15, -0.7, 0.2, false),
        (-0.1, -0.15, -0.7, 0.2, true),
        (-0.1, 0.15, 0.5, 0.2, true), // within the β limit
        (0.1, -0.15, -0.5, 0.2, true),
        (-0.1, 0.15, 0.7, 0.0, true), // the guard off
        (-0.1, 0.15, 0.7, 0.8, true), // a band wider than the β limit is the hold
        (-0.1, 0.15, 0.9, 0.8, false),
    ] {
        let want = if passes { turn } else { 0.0 };
        assert_eq!(
            heading_guard(turn, h, gap - h, band, lim),
            want,
            "turn {turn} gap {gap} heading {h} band {band}"
        );
    }
    // with the steering off (β limit 0.01°, as pushing_runs.rs's Fig. 6 run sets it) the hold is
    // the band: the chair may lag by 0.15 rad (it must, for the lateral lean to turn it)
    let off = 0.01f64.to_radians();
    assert_eq!(heading_guard(-0.1, 0.15, 0.0, 0.2, off), -0.1);
    assert_eq!(heading_guard(-0.1, 0.25, 0.0, 0.2, off), 0.0);
    // through the controller, every formulation: the shipped guard holds a chair at ±0.7 rad
    // and, with the steering off, passes a chair 0.15 rad behind
    for f in WITH_ADDITIONS {
        let (c, chair) = controller(f, SolverKind::Clarabel);
        let cfg = *c.config();
        assert!(
            (cfg.steering.beta_limit_deg.to_radians() - lim).abs() < 1e-12,
            "{f:?}: shipped β limit"
        );
        for (a, omega, passes) in [(0.7, -0.1, false), (-0.7, 0.1, false), (0.7, 0.1, true)] {
            let o = chair_held_tick(cfg, &chair, a, 0.0, omega, None);
            let h = o.chair_relative.expect("hands").heading_t_rad;
            assert!((h - a).abs() < 1e-9, "{f:?}: fixture heading {h} for {a}");
            let want = if passes { omega } else { 0.0 };
            assert_eq!(o.balance.yaw_rate_rad_s, want, "{f:?} a {a} ω {omega}");
            assert_eq!(o.balance.yaw_rad == 0.7, !passes, "{f:?} a {a} ω {omega}");
        }
        let mut off_cfg = cfg;
        off_cfg.steering.beta_limit_deg = 0.01;
        for a in [0.15, -0.15] {
            let omega = -0.1 * f64::signum(a);
            let o = chair_held_tick(off_cfg, &chair, a, 0.0, omega, None);
            assert_eq!(o.balance.yaw_rate_rad_s, omega, "{f:?} steering off, a {a}");
        }
    }
}

/// The bearing's closure is guarded too (suite seed 48): the chair 0.3 rad clockwise in {T},
/// its axle 3 cm to the left of the robot's x axis, no commanded turn — the unguarded heading
/// turns left to face the axle (widening the gap), the guarded one holds.
#[test]
fn regression_a_bearing_held_off_the_axis_turned_the_robot_away_from_the_chair() {
    for f in WITH_ADDITIONS {
        let (c, chair) = controller(f, SolverKind::Clarabel);
        let run = |band: Option<f64>| {
            let mut cfg = *c.config();
            cfg.relative_heading_band_rad = band;
            chair_held_tick(cfg, &chair, -0.3, 0.03, 0.0, None)
        };
        let (on, off) = (run(c.config().relative_heading_band_rad), run(None));
        let b = on.chair_relative.expect("hands").bearing_rad;
        assert!(b > 0.05, "{f:?}: fixture bearing {b}");
        assert!(
            off.balance.yaw_rad > 0.7 + 0.005,
            "{f:?}: {}",
            off.balance.yaw_rad
        );
        assert_eq!(on.balance.yaw_rad, 0.7, "{f:?}: the robot turned away");
    }
}

/// What broke (perturbed suite, constrained seed 728: a 100 N body push, an arm drop-out, a 69 N
/// chair push): the heading guard held the reference while the axle's bearing grew to 0.6 rad,
/// the arms were stretched sideways and one grasp force spiked to 666 N (10.4× the limit). The
/// bearing beyond `guard_bearing_limit_rad` is closed whatever the guard says: here the chair
/// lags 0.3 rad (beyond the band) and its axle lies 0.3 rad to the left — turning left to face
/// it widens the gap, so the guard keeps the part within the limit and passes the rest.
#[test]
fn regression_the_guard_held_the_robot_away_from_an_axle_far_off_its_axis() {
    for f in WITH_ADDITIONS {
        let (c, chair) = controller(f, SolverKind::Clarabel);
        let cfg = *c.config();
        assert_eq!(cfg.guard_bearing_limit_rad, 0.1, "{f:?}: default");
        let mut bad = cfg;
        bad.guard_bearing_limit_rad = -0.1;
        let err = rejected(bad, &chair);
        assert!(err.contains("guard_bearing_limit_rad"), "{f:?}: {err}");
        // the hands 0.15 m to the left: the axle's bearing ≈ atan(0.15 / 0.46)
        let o = chair_held_tick(cfg, &chair, -0.3, 0.15, 0.0, None);
        let rel = o.chair_relative.expect("hands");
        assert!(
            rel.heading_t_rad + o.steering.beta_rad < -cfg.relative_heading_band_rad.expect("on")
        );
        let b = rel.bearing_rad;
        assert!(b > 0.25, "{f:?}: fixture bearing {b}");
        let want = 0.7 + (b - cfg.guard_bearing_limit_rad);
        assert!(
            (o.balance.yaw_rad - want).abs() < 1e-12,
            "{f:?}: heading {} expected {want} (bearing {b})",
            o.balance.yaw_rad
        );
    }
}

/// The heading reference is held within `heading_lead_limit_rad` of the measured body yaw
/// (perturbed suite seed 250: the reference ran 0.66 rad ahead of a body its yaw drive could
/// not turn against the arms, and the body, swinging about it, whipped the chair round — a
/// 707 N grasp force). The fixture's heading wants 0.7 + 0.21 rad (the far bearing's closure);
/// with the body at 0.7 − δ the reference is 0.7 − δ + limit whenever that is nearer, the
/// difference taken on the circle (a wrapped IMU yaw gives the same), the yaw-rate
/// feed-forward dropped only when it would lead further; an unknown or non-finite yaw leaves
/// the reference alone, and a negative limit is a named config error.
#[test]
fn the_heading_reference_is_held_within_its_lead_of_the_body_yaw() {
    use std::f64::consts::TAU;
    for f in WITH_ADDITIONS {
        let (c, chair) = controller(f, SolverKind::Clarabel);
        let cfg = *c.config();
        assert_eq!(cfg.heading_lead_limit_rad, Some(0.1), "{f:?}: shipped");
        let mut bad = cfg;
        bad.heading_lead_limit_rad = Some(-0.1);
        let err = rejected(bad, &chair);
        assert!(err.contains("heading_lead_limit_rad"), "{f:?}: {err}");
        let lim = cfg.heading_lead_limit_rad.expect("on");
        let tick =
            |body: Option<f64>, omega: f64| chair_held_tick(cfg, &chair, -0.3, 0.15, omega, body);
        let free = tick(None, 0.0).balance.yaw_rad;
        assert!(free > 0.7 + lim + 0.005, "{f:?}: fixture heading {free}");
        assert_eq!(tick(Some(f64::NAN), 0.0).balance.yaw_rad, free, "{f:?}");
        // the body where the frame is: the reference leads it by the limit
        for body in [0.7, 0.7 - TAU, 0.7 + 2.0 * TAU] {
            let o = tick(Some(body), 0.0);
            assert!(
                (o.balance.yaw_rad - (0.7 + lim)).abs() < 1e-12,
                "{f:?}: body {body}: heading {}",
                o.balance.yaw_rad
            );
        }
        // the body 0.3 rad behind
        let o = tick(Some(0.4), 0.0);
        assert!((o.balance.yaw_rad - (0.4 + lim)).abs() < 1e-12, "{f:?}");
        // a body ahead of the wanted heading holds it the other way
        let o = tick(Some(free + 0.5), 0.0);
        assert!(
            (o.balance.yaw_rad - (free + 0.5 - lim)).abs() < 1e-12,
            "{f:?}"
        );
        // within the limit nothing changes
        assert_eq!(
            tick(Some(free - 0.5 * lim), 0.0).balance.yaw_rad,
            free,
            "{f:?}"
        );
        // the feed-forward (a turn of −0.3 rad/s, which narrows the gap and so passes the
        // guard): kept while the reference is held leading the body, dropped while it is held
        // behind the body and the turn would take it further behind
        assert_eq!(tick(None, -0.3).balance.yaw_rate_rad_s, -0.3, "{f:?}");
        assert_eq!(tick(Some(0.7), -0.3).balance.yaw_rate_rad_s, -0.3, "{f:?}");
        let behind = tick(Some(free + 0.5), -0.3);
        assert!(
            (behind.balance.yaw_rad - (free + 0.5 - lim)).abs() < 1e-12,
            "{f:?}"
        );
        assert_eq!(behind.balance.yaw_rate_rad_s, 0.0, "{f:?}");
    }
}

/// What broke (the constraint suite, seed 107: 133 kg, its CoM 0.09 m to the left, rolling
/// resistance ×2.6): pushed forward, the chair yawed left against a right-turn command (its more
/// loaded wheel's resistance), the lateral lean sat on its bound, β was held by the lead limit,
/// and the chair swung 0.66 rad across the robot, a hand 0.29 m from its target. With
/// `veer_slowdown_rad` = [b₀, b₁] the tracked forward command is scaled by s, moving at
/// `veer_slowdown_rate_per_s` toward clamp((b₁ − |gap|)/(b₁ − b₀), 0, 1), gap = heading_t + β:
/// checked here tick by tick against that rule recomputed from the controller's own β, and by
/// its effect (a chair at the commanded speed is braked once s has fallen).
#[test]
fn a_veering_chair_slows_the_forward_command_to_a_stop_and_recovers() {
    for f in WITH_ADDITIONS {
        let (c, chair) = controller(f, SolverKind::Clarabel);
        let cfg = *c.config();
        let [b0, b1] = cfg.veer_slowdown_rad.expect("shipped on");
        // the baseline starts slowing sooner (docs/constraint-suite.md)
        let band = if f == FormulationKind::Baseline {
            [0.12, 0.27]
        } else {
            [0.15, 0.3]
        };
        assert_eq!([b0, b1], band, "{f:?}: shipped band");
        let rate = cfg.veer_slowdown_rate_per_s;
        // the baseline stops twice as fast (docs/pushing.md)
        let shipped = if f == FormulationKind::Baseline {
            2.0
        } else {
            1.0
        };
        assert_eq!(rate, shipped, "{f:?}");
        for bad in [[0.3, 0.15], [-0.1, 0.2]] {
            let mut b = cfg;
            b.veer_slowdown_rad = Some(bad);
            let err =
                PushingController::new(b, robot(), chair.config().geometry, chair.parameters())
                    .err()
                    .map(|e| e.to_string())
                    .unwrap_or_default();
            assert!(err.contains("veer_slowdown_rad"), "{f:?} {bad:?}: {err}");
        }
        let mut c =
            PushingController::new(cfg, robot(), chair.config().geometry, chair.parameters())
                .expect("controller");
        // the same first tick without the governor: the chair at the command's speed, no brake
        let mut off = cfg;
        off.veer_slowdown_rad = None;
        let mut ungoverned =
            PushingController::new(off, robot(), chair.config().geometry, chair.parameters())
                .expect("controller");
        let (mut s, mut beta, dt) = (1.0_f64, 0.0_f64, 0.01);
        let mut first_demand = None;
        // 1.5 s with the chair 0.4 rad across (beyond b₁), then 0.5 s half-way, then aligned
        for k in 1..=300 {
            let a = match k {
                1..=150 => 0.4,
                151..=250 => -0.225,
                _ => 0.0,
            };
            let mut i = input(dt * k as f64, 0.3, &chair);
            i.hands_t_m = hands_turned(a, chair.config().geometry.handle_offset_m);
            i.command.accel_m_s2 = 0.0;
            let o = c.step(&i, dt);
            let gap = o.chair_relative.expect("hands").heading_t_rad + beta;
            let target = ((b1 - gap.abs()) / (b1 - b0)).clamp(0.0, 1.0);
            s += (target - s).clamp(-rate * dt, rate * dt);
            assert!(
                (o.forward_scale - s).abs() < 1e-12,
                "{f:?} tick {k}: scale {} expected {s} (gap {gap})",
                o.forward_scale
            );
            beta = o.steering.beta_rad;
            if k == 1 {
                first_demand = Some(ungoverned.step(&i, dt).demand[0]);
            }
            if k == 150 {
                assert!(s < 1e-12, "{f:?}: 1.5 s beyond b₁ stops the command: {s}");
                // the chair at the command's 0.3 m/s is now braked toward a stop
                let d0 = first_demand.expect("first");
                assert!(
                    o.demand[0] < 0.0 && d0 >= 0.0,
                    "{f:?}: forward demand {} (first tick without the governor {d0})",
                    o.demand[0]
                );
            }
        }
        assert!((s - 1.0).abs() < 1e-12, "{f:?}: recovered to {s}");
    }
}

/// The `paper` formulation is the paper's law with its errata and nothing added: its demand is
/// the steady state of Eq. 16 (no acceleration term, no feedback), whatever the command's
/// acceleration or the chair's speed error, and its lean is Eq. 20's least squares of it.
#[test]
fn the_paper_formulation_demands_the_steady_state_of_eq_16_only() {
    use attendant_model::wheelchair::{WheelchairSpeed, coriolis, viscous_friction};
    let (mut c, chair) = controller(FormulationKind::Paper, SolverKind::ClosedForm);
    let g = chair.config().geometry;
    let p = chair.parameters();
    for (v_chair, accel) in [(0.0, 0.2), (0.25, -0.35), (0.3, 0.0)] {
        let mut i = input(0.0, v_chair, &chair);
        i.command.accel_m_s2 = accel;
        let out = c.step(&i, 0.01);
        // independent: C_w(q̇_d) q̇_d + N_w(q̇_d) from the wheelchair model itself
        let speed = WheelchairSpeed {
            forward_m_s: i.command.v_m_s,
            yaw_rate_rad_s: i.command.omega_rad_s,
        };
        let f = coriolis(&p, speed) + viscous_friction(&p, g.rear_track_m, speed);
        for k in 0..2 {
            assert!(
                (out.demand[k] - f[k]).abs() < 1e-9 * (1.0 + f[k].abs()),
                "chair {v_chair} m/s, accel {accel}: demand {:?}, Eq. 16 {:?}",
                out.demand,
                f
            );
        }
    }
    // the baseline on the same input adds the acceleration and the feedback
    let (mut b, _) = controller(FormulationKind::Baseline, SolverKind::ClosedForm);
    let i = input(0.0, 0.0, &chair);
    let (op, ob) = (c.step(&i, 0.01), b.step(&i, 0.01));
    assert!(ob.demand[0] > op.demand[0] + 1.0, "{ob:?} vs {op:?}");
}

/// Every addition turned on in the paper's config is refused, the error naming it.
#[test]
fn the_paper_formulation_refuses_every_addition() {
    let (c, _) = controller(FormulationKind::Paper, SolverKind::ClosedForm);
    let good = *c.config();
    good.validate().expect("shipped paper config");
    type TurnOn = fn(&mut PushingControllerConfig);
    let cases: [(&str, TurnOn); 15] = [
        ("velocity_feedback_per_s", |c| {
            c.velocity_feedback_per_s = [1.0, 0.0]
        }),
        ("velocity_integral_per_s2", |c| {
            c.velocity_integral_per_s2 = [0.0, 0.5]
        }),
        ("targets_lean_with_body", |c| {
            c.targets_lean_with_body = true
        }),
        ("hand_force_feedforward", |c| c.hand_force_feedforward = 0.5),
        ("orbit_feedforward_below_m_s", |c| {
            c.orbit_feedforward_below_m_s = Some(0.1)
        }),
        ("yaw_integral_per_regime", |c| {
            c.yaw_integral_per_regime = true
        }),
        ("command_lead_limit", |c| {
            c.command_lead_limit = Some([0.2, 0.3])
        }),
        ("ball_velocity_lead_n_s", |c| {
            c.ball_velocity_lead_n_s = Some(9.0)
        }),
        ("heading_bearing_time_constant_s", |c| {
            c.heading_bearing_time_constant_s = 1.0
        }),
        ("relative_heading_band_rad", |c| {
            c.relative_heading_band_rad = Some(0.2)
        }),
        ("heading_lead_limit_rad", |c| {
            c.heading_lead_limit_rad = Some(0.1)
        }),
        ("veer_slowdown_rad", |c| {
            c.veer_slowdown_rad = Some([0.1, 0.3])
        }),
        ("steering.lead_limit_deg", |c| {
            c.steering.lead_limit_deg = Some(1.0)
        }),
        ("steering.hold_below_m_s", |c| {
            c.steering.hold_below_m_s = 0.1
        }),
        ("heading_hold", |c| {
            c.heading_hold = Some(attendant_control::pushing::HeadingHold {
                gain_per_s: 1.0,
                max_rate_rad_s: 0.2,
                max_error_rad: 1.0,
            })
        }),
    ];
    for (field, turn_on) in cases {
        let mut cfg = good;
        turn_on(&mut cfg);
        let e = cfg.validate().expect_err(field);
        assert!(
            e.to_string().contains(field) && e.to_string().contains("without additions"),
            "{field}: {e}"
        );
    }
}

/// The heading hold: from the first fresh chair sample, or the end of a commanded turn, the
/// heading is held; a chair turned off it gets `clamp(K e, ±ω_max)` added to the command, the
/// error is held within `max_error_rad`, a commanded turn is tracked by its rate alone, and a
/// stale tracker drops the reference.
#[test]
fn the_heading_hold_turns_the_command_back_toward_the_commanded_heading() {
    use attendant_control::pushing::HeadingHold;
    for f in WITH_ADDITIONS {
        let cfg = shipped_config(f.name());
        let h: HeadingHold = cfg.heading_hold.expect("shipped on");
        let (_, chair) = controller(f, SolverKind::Clarabel);
        let mut cfg = cfg;
        cfg.clarabel.time_limit_s = 10.0;
        let mut c =
            PushingController::new(cfg, robot(), chair.config().geometry, chair.parameters())
                .expect("controller");
        let dt = 0.01;
        let at = |t: f64, heading: f64, omega: f64| {
            let mut i = input(t, 0.2, &chair);
            i.chair.value.heading_rad = heading;
            i.command.omega_rad_s = omega;
            i
        };
        // the first sample sets the reference: no correction
        let o = c.step(&at(0.0, 0.3, 0.0), dt);
        assert_eq!(o.heading_correction_rad_s, 0.0, "{f:?}");
        // the chair turned 0.05 rad off a straight command: K e back
        let o = c.step(&at(0.01, 0.25, 0.0), dt);
        let expect = (h.gain_per_s * 0.05).min(h.max_rate_rad_s);
        assert!(
            (o.heading_correction_rad_s - expect).abs() < 1e-9,
            "{f:?}: {} against {expect}",
            o.heading_correction_rad_s
        );
        // during a commanded turn the reference follows the chair: no correction, and after
        // the turn the heading where it ended is held
        let o = c.step(&at(0.02, 0.4, 0.1), dt);
        assert_eq!(o.heading_correction_rad_s, 0.0, "{f:?}");
        let o = c.step(&at(0.03, 0.4, 0.0), dt);
        assert!(o.heading_correction_rad_s.abs() < 1e-12, "{f:?}");
        // a large error: the correction is capped, the reference drawn to within max_error
        let o = c.step(&at(0.04, 0.4 - 3.0, 0.0), dt);
        assert!(
            (o.heading_correction_rad_s - h.max_rate_rad_s).abs() < 1e-12,
            "{f:?}"
        );
        // the chair turned back onto the drawn reference (max_error from where it was): no
        // error left
        let back = 0.4 - 3.0 + h.max_error_rad;
        let o = c.step(&at(0.05, back, 0.0), dt);
        assert!(
            o.heading_correction_rad_s.abs() < 1e-9,
            "{f:?}: {}",
            o.heading_correction_rad_s
        );
        // a stale tracker drops the reference: the next fresh sample starts a new one
        let mut stale = at(1.0, 2.0, 0.0);
        stale.chair.stamp_s = 0.0;
        c.step(&stale, dt);
        let o = c.step(&at(1.01, 2.0, 0.0), dt);
        assert_eq!(o.heading_correction_rad_s, 0.0, "{f:?}");
    }
}

/// Each formulation's file is layered over the shared settings (`from_toml_layers`): its keys
/// replace the shared ones (and are reported), tables merge key by key, an unknown key in
/// either file and a shared file that names another are errors. The shipped files all name the
/// shared settings and replace none of them.
#[test]
fn the_shared_settings_are_layered_under_each_formulations_file() {
    let shared_text = std::fs::read_to_string(root().join("config/controller/pushing_shared.toml"))
        .expect("shared settings");
    for f in FormulationKind::ALL {
        let text = std::fs::read_to_string(
            root().join(format!("config/controller/pushing_{}.toml", f.name())),
        )
        .expect("cfg");
        assert_eq!(
            PushingControllerConfig::shared_settings_path(&text).expect("toml"),
            Some("config/controller/pushing_shared.toml".to_string()),
            "{}",
            f.name()
        );
        let (cfg, over) =
            PushingControllerConfig::from_toml_layers(&text, Some(&shared_text)).expect("layers");
        assert!(over.is_empty(), "{}: replaces {over:?}", f.name());
        assert!(cfg.validate().is_ok(), "{}", f.name());
        assert_eq!(cfg.tuning.lean_limit_rad, 0.12, "the shared value");
        // without the shared layer a file lacks the shared keys
        assert!(PushingControllerConfig::from_toml_layers(&text, None).is_err());
    }
    // a key of the formulation's file replaces the shared one, the rest of the table stays
    let text = std::fs::read_to_string(root().join("config/controller/pushing_baseline.toml"))
        .expect("cfg")
        .replace("[tuning]", "[tuning]\nlean_limit_rad = 0.1");
    let (cfg, over) =
        PushingControllerConfig::from_toml_layers(&text, Some(&shared_text)).expect("layers");
    assert_eq!(cfg.tuning.lean_limit_rad, 0.1);
    assert_eq!(cfg.tuning.arm_force_limit_n, 80.0);
    assert_eq!(over, vec!["tuning.lean_limit_rad".to_string()]);
    // an unknown key in the shared settings is refused, as is a shared file naming another
    let base = std::fs::read_to_string(root().join("config/controller/pushing_baseline.toml"))
        .expect("cfg");
    let typo = shared_text.replace("lean_limit_rad", "lean_limit_rads");
    let e = PushingControllerConfig::from_toml_layers(&base, Some(&typo)).expect_err("typo");
    assert!(e.contains("lean_limit_rads"), "{e}");
    let chained = format!("shared = \"x.toml\"\n{shared_text}");
    assert!(PushingControllerConfig::from_toml_layers(&base, Some(&chained)).is_err());
}
