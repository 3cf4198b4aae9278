//! Scenario files: every shipped scenario loads; unknown fields and impossible values are
//! rejected with a message naming the file and the field.
#![allow(missing_docs)]

use std::path::{Path, PathBuf};

use attendant_experiments::Scenario;
use attendant_experiments::scenario::ScenarioFile;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn every_shipped_scenario_loads() {
    let mut n = 0;
    for entry in std::fs::read_dir(root().join("config/scenarios")).expect("dir") {
        let p = entry.expect("entry").path();
        if p.extension().is_some_and(|e| e == "toml") {
            if let Err(e) = Scenario::load(&p) {
                unreachable!("{}: {e}", p.display());
            }
            n += 1;
        }
    }
    assert!(n >= 5, "{n} scenarios");
}

fn rejected(text: &str, needles: &[&str]) {
    let path = root().join("config/scenarios/bad.toml");
    let msg = match toml::from_str::<ScenarioFile>(text) {
        Err(e) => e.to_string(),
        Ok(f) => Scenario::from_file(f, &path, &root())
            .expect_err("must be rejected")
            .to_string(),
    };
    for n in needles {
        assert!(msg.contains(n), "`{n}` not in: {msg}");
    }
}

fn base() -> String {
    std::fs::read_to_string(root().join("config/scenarios/disturbed_hold.toml")).expect("scenario")
}

#[test]
fn unknown_fields_are_named() {
    rejected(&base().replace("seed = 11", "seed = 11\nsed = 3"), &["sed"]);
    rejected(
        &base().replace("kind = \"body_push\"", "kind = \"body_push\"\nforce_n = 3"),
        &["force_n"],
    );
    rejected(
        &base().replace("kind = \"chair_push\"", "kind = \"chair_shove\""),
        &["chair_shove"],
    );
}

#[test]
fn impossible_values_are_rejected() {
    let bad = |from: &str, to: &str, needles: &[&str]| {
        let text = base();
        assert!(text.contains(from), "{from}");
        rejected(&text.replace(from, to), needles);
    };
    bad(
        "duration_s = 14.0",
        "duration_s = -1.0",
        &["bad.toml", "duration_s"],
    );
    bad(
        "force_i_n = [20.0, 0.0, 0.0]",
        "force_i_n = [2000.0, 0.0, 0.0]",
        &["disturbances[1]"],
    );
    bad(
        "total_mass_kg = 79.4",
        "total_mass_kg = -79.4",
        &["disturbances[0]"],
    );
    bad("duration_s = 0.01", "duration_s = 0.0", &["faults[0]"]);
    bad("sensor = \"imu\"", "sensor = \"gps\"", &["gps"]);
    let with_cmd = format!(
        "{}\n[command]\nkind = \"segments\"\nrate_hz = 20.0\nsegments = [{{ from_s = 2.0, v_m_s = 0.2, omega_rad_s = 0.0 }}, {{ from_s = 1.0, v_m_s = 0.0, omega_rad_s = 0.0 }}]\n",
        base()
    );
    rejected(&with_cmd, &["command", "segments[1]"]);
    let limits = format!(
        "{}\n[command_limits]\nmax_speed_m_s = 0.0\nmax_yaw_rate_rad_s = 0.3\nmax_accel_m_s2 = 0.35\nmax_yaw_accel_rad_s2 = 0.6\nmax_jerk_m_s3 = 1.0\nmax_yaw_jerk_rad_s3 = 1.0\ntimeout_s = 0.3\n",
        base()
    );
    rejected(&limits, &["command_limits.max_speed_m_s"]);
    bad(
        "wheelchair = \"config/wheelchair/empty.toml\"",
        "wheelchair = \"config/wheelchair/none.toml\"",
        &["none.toml"],
    );
}

#[test]
fn a_malformed_recorded_stream_is_reported_with_its_line() {
    let path = Path::new("recorded.csv");
    let err = attendant_experiments::command::parse_recorded(
        "t_s,v_m_s,omega_rad_s\n0.0,0.1,0.0\n0.02,abc,0.0\n",
        path,
    )
    .expect_err("bad number");
    assert!(err.contains("line 3"), "{err}");
    let err = attendant_experiments::command::parse_recorded(
        "t_s,v_m_s,omega_rad_s\n0.1,0.1,0.0\n0.05,0.1,0.0\n",
        path,
    )
    .expect_err("time goes back");
    assert!(err.contains("line 3"), "{err}");
    assert!(attendant_experiments::command::parse_recorded("time,v\n", path).is_err());
}

fn shipped_identification() -> String {
    std::fs::read_to_string(root().join(attendant_experiments::scenario::DEFAULT_IDENTIFICATION))
        .expect("identification config")
}

fn identification_rejected(text: &str, needles: &[&str]) {
    let msg = attendant_experiments::scenario::parse_identification(
        text,
        Path::new("identification.toml"),
        attendant_estimation::identification::ChairEstimatorKind::Ekf,
        0.56,
        9.81,
    )
    .expect_err("must be rejected")
    .to_string();
    for n in needles {
        assert!(msg.contains(n), "`{n}` not in: {msg}");
    }
}

#[test]
fn the_identification_config_takes_the_estimator_the_track_and_g_from_their_owners() {
    let ekf = root().join("config/scenarios/push_steps_occupied_ekf.toml");
    let sc = Scenario::load(&ekf).expect("scenario");
    let cfg = sc
        .identification
        .expect("parameters = ekf reads the identification file");
    let chair = sc.wheelchair.as_ref().expect("chair").config();
    assert_eq!(
        cfg.estimator,
        attendant_estimation::identification::ChairEstimatorKind::Ekf
    );
    assert_eq!(cfg.ekf.rear_track_m, chair.geometry.rear_track_m);
    assert_eq!(cfg.rls.rear_track_m, chair.geometry.rear_track_m);
    assert_eq!(cfg.ekf.gravity_m_s2, sc.robot.config.gravity_m_s2);
    assert_eq!(cfg.rls.gravity_m_s2, sc.robot.config.gravity_m_s2);
    // the file's own values arrive (the Coulomb term and the narrow bearing prior of
    // docs/estimation.md §2 are not the estimator's defaults)
    let defaults = attendant_estimation::ekf::WheelchairEkfConfig::default();
    assert!(cfg.ekf.coulomb.enabled && !defaults.coulomb.enabled);
    assert_eq!(cfg.ekf.initial_parameter_std[4], 0.01);
    assert_ne!(defaults.initial_parameter_std[4], 0.01);

    let mut file = sc.file.clone();
    file.parameters = attendant_experiments::scenario::ParameterSource::Rls;
    let rls = Scenario::from_file(file, &ekf, &root()).expect("rls");
    assert_eq!(
        rls.identification.expect("rls").estimator,
        attendant_estimation::identification::ChairEstimatorKind::Rls
    );

    // an oracle run reads no identification file, and naming one there is a mistake
    let mut file = sc.file.clone();
    file.parameters = attendant_experiments::scenario::ParameterSource::Truth;
    file.identification = None;
    let truth = Scenario::from_file(file.clone(), &ekf, &root()).expect("truth");
    assert!(truth.identification.is_none());
    file.identification = Some("config/controller/identification.toml".into());
    let msg = Scenario::from_file(file, &ekf, &root())
        .expect_err("identification without ekf/rls")
        .to_string();
    assert!(msg.contains("identification"), "{msg}");
}

#[test]
fn identification_values_owned_by_other_files_are_refused() {
    let text = shipped_identification();
    identification_rejected(
        &format!("estimator = \"rls\"\n{text}"),
        &["identification.toml", "estimator", "parameters"],
    );
    identification_rejected(
        &text.replace("[ekf]\n", "[ekf]\nrear_track_m = 0.6\n"),
        &["ekf.rear_track_m", "wheelchair"],
    );
    identification_rejected(
        &text.replace("[rls]\n", "[rls]\ngravity_m_s2 = 9.8\n"),
        &["rls.gravity_m_s2", "robot"],
    );
}

#[test]
fn identification_unknown_and_impossible_values_are_named() {
    let text = shipped_identification();
    identification_rejected(
        &text.replace(
            "innovation_gate = 30.0",
            "innovation_gate = 30.0\ninovation = 1",
        ),
        &["inovation"],
    );
    identification_rejected(
        &text.replace("innovation_gate = 30.0", "innovation_gate = -1.0"),
        &["innovation_gate"],
    );
    identification_rejected(
        &text.replace("window_samples = 10", "window_samples = 0"),
        &["window_samples"],
    );
    identification_rejected(
        &text.replace(
            "publish_mass_relative_std = 0.05",
            "publish_mass_relative_std = nan",
        ),
        &["publish_mass_relative_std"],
    );
    // a missing table is named, not filled with defaults
    let no_rls = &text[..text.find("[rls]").expect("rls table")];
    identification_rejected(no_rls, &["rls"]);
}

#[test]
fn an_interval_mean_wrench_window_must_span_one_pushing_tick() {
    // the shipped window is 10 frames: one 100 Hz tick at the simulator's 1 kHz; at 2 kHz
    // frames the same window would average over half a tick
    let ekf = root().join("config/scenarios/push_steps_occupied_ekf.toml");
    let sc = Scenario::load(&ekf).expect("scenario");
    let mut file = sc.file.clone();
    file.sim = Some(attendant_sim::SimConfig {
        dt_s: 0.0005,
        ..sc.sim
    });
    let msg = Scenario::from_file(file, &ekf, &root())
        .expect_err("a 10-frame window at 2 kHz frames")
        .to_string();
    for n in [
        "identification.toml",
        "wrench.window_samples",
        "20 sensor frames",
    ] {
        assert!(msg.contains(n), "`{n}` not in: {msg}");
    }
}

/// The runner starts the robot where its controller stands: the chair's axle `standoff_axle_m`
/// ahead of the ball, and the targets of the first ticks on the hands. Regression: a simulator
/// that places the robot 0.38 m behind the handles whatever the pushing controller's
/// `standoff_axle_m` says (0.50 m = 0.38 + the chair's 0.12 m handle offset only by convention)
/// starts a controller configured to stand elsewhere with its hand targets off the handles.
#[test]
fn regression_the_robot_started_at_the_simulators_standoff_not_its_controllers() {
    use attendant_experiments::runner::{Runner, sim_config_for};
    for standoff in [0.50, 0.46] {
        let mut sc = Scenario::load(&root().join("config/scenarios/push_step_occupied.toml"))
            .expect("scenario");
        let p = sc.pushing.as_mut().expect("pushing");
        p.standoff_axle_m = standoff;
        let offset = sc
            .wheelchair
            .as_ref()
            .expect("chair")
            .config()
            .geometry
            .handle_offset_m;
        assert!((sim_config_for(&sc).handle_standoff_m - (standoff - offset)).abs() < 1e-12);
        let mut r = Runner::new(&sc).expect("runner");
        let st = *r.sim().state();
        let ix = r.sim().plant().index();
        let ball_x = st.q[ix.ball_x];
        assert!(
            (st.chair.x_i_m - ball_x - standoff).abs() < 1e-9,
            "standoff {standoff}: axle {} m ahead of the ball",
            st.chair.x_i_m - ball_x
        );
        // 0.5 s at rest (the step comes at 1 s): the hands stay on their targets
        let mut worst = 0.0_f64;
        while r.sim().state().time_s < 0.5 && r.step() {
            for o in &r.last().2.impedance {
                worst = worst.max(o.error_h_m[0].hypot(o.error_h_m[1]));
            }
        }
        assert!(
            worst < 0.005,
            "standoff {standoff}: hand {worst} m off its target"
        );
        eprintln!("standoff {standoff}: worst hand error at rest {worst:.4} m");
    }
}

fn occupied_step_with(pushing: &str) -> Result<Scenario, attendant_experiments::ScenarioError> {
    let text = std::fs::read_to_string(root().join("config/scenarios/push_step_occupied.toml"))
        .expect("scenario");
    let mut file: ScenarioFile = toml::from_str(&text).expect("parses");
    file.pushing = Some(pushing.to_string());
    Scenario::from_file(file, &root().join("config/scenarios/x.toml"), &root())
}

#[test]
fn a_formulation_runs_the_arm_impedance_its_config_names() {
    let ll = occupied_step_with("config/controller/pushing_baseline.toml").expect("baseline");
    let file: attendant_control::lowlevel::LowLevelConfig = toml::from_str(
        &std::fs::read_to_string(root().join("config/controller/lowlevel.toml")).expect("ll"),
    )
    .expect("parses");
    // the quasi-static formulations name no [arms]: the low-level configuration as it is
    assert_eq!(ll.lowlevel.impedance, file.impedance);
    let mpc = occupied_step_with("config/controller/pushing_mpc.toml").expect("mpc");
    let arms = mpc.pushing.as_ref().expect("pushing").arms;
    let imp = mpc.lowlevel.impedance;
    assert_eq!(Some(imp.inertia_shaping), arms.inertia_shaping);
    assert_eq!(Some(imp.stiffness_n_per_m), arms.stiffness_n_per_m);
    assert_eq!(Some(imp.damping_n_s_per_m), arms.damping_n_s_per_m);
    assert!(!imp.inertia_shaping);
    // what it does not name stays the low-level configuration's
    assert_eq!(imp.inertia_kg, file.impedance.inertia_kg);
    assert_eq!(
        imp.horizontal_force_limit_n,
        file.impedance.horizontal_force_limit_n
    );
}

#[test]
fn an_impossible_arm_impedance_in_a_pushing_config_is_named() {
    let text = std::fs::read_to_string(root().join("config/controller/pushing_mpc.toml"))
        .expect("mpc config");
    let dir = std::env::temp_dir().join(format!("attendant_arms_{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    for (from, to, needle) in [
        (
            "stiffness_n_per_m = [600.0, 150.0, 150.0]",
            "stiffness_n_per_m = [600.0, -150.0, 150.0]",
            "stiffness_n_per_m[1]",
        ),
        (
            "inertia_shaping = false",
            "inertia_shaping = false\nstiffnes = 3",
            "stiffnes",
        ),
    ] {
        assert!(text.contains(from), "{from}");
        let p = dir.join("pushing.toml");
        std::fs::write(&p, text.replace(from, to)).expect("write");
        let msg = occupied_step_with(p.to_str().expect("utf-8"))
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(msg.contains(needle), "`{needle}` not in: {msg}");
        assert!(msg.contains("pushing.toml"), "no path in: {msg}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
