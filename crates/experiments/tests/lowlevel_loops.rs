//! The balancing and impedance loops on the simulated plant (issue 3's "tests that must hold").
#![allow(missing_docs)]

use attendant_experiments::{Runner, Scenario};

fn scenario(name: &str) -> Scenario {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    Scenario::load(&root.join(format!("config/scenarios/{name}.toml"))).expect("scenario loads")
}

#[test]
fn balancing_alone_settles_from_3_degrees_and_holds_position_against_a_20_n_push() {
    let sc = scenario("balance_alone");
    assert_eq!(sc.file.initial.lean_x_deg, 3.0);
    let lean_limit = sc.lowlevel.balance.lean_limit_rad;
    let mut r = Runner::new(&sc).expect("runner");
    let ix = r.sim().plant().index();
    let (mut last_above, mut max_body, mut max_com) = (0.0_f64, 0.0_f64, 0.0_f64);
    let (mut ball_before_push, mut max_push_excursion) = ([0.0; 2], 0.0_f64);
    let initial_com = {
        let st = *r.sim().state();
        r.sim().plant().com_lean_rad(&st)
    };
    assert!(
        initial_com[0].to_degrees() > 2.5,
        "starts leaning ~3°: {:?}",
        initial_com
    );
    while r.step() {
        let st = *r.sim().state();
        let com = r.sim().plant().com_lean_rad(&st);
        let c = com[0].abs().max(com[1].abs());
        max_com = max_com.max(c);
        max_body = max_body.max(st.q[ix.lean_x].abs().max(st.q[ix.lean_y].abs()));
        if st.time_s < 5.0 && c > 0.2_f64.to_radians() {
            last_above = st.time_s;
        }
        if (st.time_s - 5.0).abs() < 0.5e-3 {
            ball_before_push = [st.q[ix.ball_x], st.q[ix.ball_y]];
        }
        if st.time_s >= 5.0 {
            let d = (st.q[ix.ball_x] - ball_before_push[0])
                .hypot(st.q[ix.ball_y] - ball_before_push[1]);
            max_push_excursion = max_push_excursion.max(d);
        }
    }
    let s = r.summary();
    let st = *r.sim().state();
    let back = (st.q[ix.ball_x] - ball_before_push[0]).hypot(st.q[ix.ball_y] - ball_before_push[1]);
    println!(
        "settled below 0.2° at {last_above:.2} s; peak body lean {:.2}°, peak CoM lean {:.2}°; push excursion {max_push_excursion:.3} m, 5 s later {back:.3} m",
        max_body.to_degrees(),
        max_com.to_degrees()
    );
    assert!(!s.fallen && s.non_finite_commands == 0);
    assert!(
        last_above <= 3.0,
        "CoM lean still above 0.2° at {last_above} s"
    );
    assert!(
        max_body < lean_limit,
        "body lean {max_body} rad exceeded the limit {lean_limit} rad"
    );
    assert!(
        max_push_excursion > 0.02,
        "the push must move the robot ({max_push_excursion} m)"
    );
    assert!(
        max_push_excursion < 0.25,
        "pushed {max_push_excursion} m away"
    );
    assert!(back < 0.05, "did not return: {back} m from where it stood");
}

#[test]
fn impedance_step_gives_the_mass_spring_damper_of_eq_3() {
    // An underdamped target impedance, so that frequency and damping are both observable.
    let mut sc = scenario("balance_alone");
    sc.file.initial.lean_x_deg = 0.0;
    sc.file.disturbances.clear();
    let imp = &mut sc.lowlevel.impedance;
    imp.stiffness_n_per_m = [400.0; 3];
    imp.inertia_kg = [4.0; 3];
    imp.damping_n_s_per_m = [24.0; 3]; // ζ = 24 / (2√(400·4)) = 0.3
    // Eq. 4 as the paper writes it: the law shapes the hand's inertia to M̄_d
    imp.inertia_shaping = true;
    let (wn, zeta) = (imp.natural_frequency_rad_s()[0], imp.damping_ratio()[0]);
    assert!((wn - 10.0).abs() < 1e-12 && (zeta - 0.3).abs() < 1e-12);
    for axis in [0usize, 2] {
        let mut r = Runner::new(&sc).expect("runner");
        let ix = r.sim().plant().index();
        let dt = sc.sim.dt_s;
        // settle, then step the left hand's target by 3 cm
        while r.sim().state().time_s < 3.0 {
            r.step();
        }
        let step = 0.03;
        let target = r.setpoint_mut().ee[0].position_h_m[axis] + step;
        r.setpoint_mut().ee[0].position_h_m[axis] = target;
        let mut e = Vec::new();
        let r_yaw = 0.0_f64; // the commanded heading of this scenario
        while r.sim().state().time_s < 4.5 && r.step() {
            let st = r.sim().state();
            let d = r.sim().plant().diagnostics();
            // end effector relative to the ball centre, in the target frame (commanded heading)
            let (sn, cs) = r_yaw.sin_cos();
            let rel = [
                d.ee_position_i_m[0].x - st.q[ix.ball_x],
                d.ee_position_i_m[0].y - st.q[ix.ball_y],
                d.ee_position_i_m[0].z - r.sim().plant().ball_radius_m(),
            ];
            let h = [
                cs * rel[0] + sn * rel[1],
                -sn * rel[0] + cs * rel[1],
                rel[2],
            ];
            e.push(h[axis] - target);
        }
        // least squares on ë = −(B/M) ė − (K/M) e, with central differences
        let (mut see, mut sed, mut sdd, mut sea, mut sda) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for k in 1..e.len() - 1 {
            let ed = (e[k + 1] - e[k - 1]) / (2.0 * dt);
            let edd = (e[k + 1] - 2.0 * e[k] + e[k - 1]) / (dt * dt);
            see += e[k] * e[k];
            sed += e[k] * ed;
            sdd += ed * ed;
            sea += e[k] * edd;
            sda += ed * edd;
        }
        let det = see * sdd - sed * sed;
        let k_over_m = -(sdd * sea - sed * sda) / det;
        let b_over_m = -(see * sda - sed * sea) / det;
        let wn_fit = k_over_m.sqrt();
        let zeta_fit = b_over_m / (2.0 * wn_fit);
        // the step starts at e = −3 cm; an MSD with ζ = 0.3 overshoots by exp(−ζπ/√(1−ζ²)) = 37 %
        let overshoot = e.iter().cloned().fold(f64::NEG_INFINITY, f64::max) / step;
        let expected = (-zeta * std::f64::consts::PI / (1.0 - zeta * zeta).sqrt()).exp();
        println!(
            "axis {axis}: ω_n {wn_fit:.3} rad/s (target {wn}), ζ {zeta_fit:.3} (target {zeta}); overshoot {:.1} % (MSD {:.1} %)",
            100.0 * overshoot,
            100.0 * expected
        );
        assert!(
            (overshoot - expected).abs() < 0.1 * expected,
            "overshoot {overshoot} vs {expected}"
        );
        assert!(
            (wn_fit - wn).abs() / wn < 0.1,
            "axis {axis}: ω_n {wn_fit} vs {wn}"
        );
        assert!(
            (zeta_fit - zeta).abs() / zeta < 0.1,
            "axis {axis}: ζ {zeta_fit} vs {zeta}"
        );
        assert!(!r.summary().fallen);
    }
}

#[test]
fn grasped_wheelchair_without_a_command_stands_still() {
    let sc = scenario("hold_wheelchair");
    assert!(sc.wheelchair.is_some() && sc.file.duration_s >= 10.0);
    let mut r = Runner::new(&sc).expect("runner");
    let s = r.run(|_| {});
    println!(
        "chair drift {:.4} m, ball offset {:.4} m, peak grasp force {:.1} N, peak lean {:.2}°, lateral axle speed {:.2e} m/s",
        s.chair_drift_m,
        s.final_ball_offset_m,
        s.max_grasp_force_n,
        s.max_lean_rad.to_degrees(),
        s.max_chair_lateral_speed_m_s
    );
    assert!(s.duration_s >= 10.0 - 1e-9);
    assert!(
        s.chair_drift_m < 0.01,
        "chair drifted {} m",
        s.chair_drift_m
    );
    assert!(
        s.final_ball_offset_m < 0.02,
        "robot drifted {} m",
        s.final_ball_offset_m
    );
    assert!(
        s.max_chair_lateral_speed_m_s < 1e-9,
        "axle slid sideways at {} m/s",
        s.max_chair_lateral_speed_m_s
    );
    // the hands really hold the chair: grasp forces are non-zero but moderate
    assert!(
        s.max_grasp_force_n > 0.5 && s.max_grasp_force_n < 100.0,
        "{}",
        s.max_grasp_force_n
    );
    // the arms stay at their grasp: its nearest stop (j2) is 0.201 rad away
    // (crates/sim/tests/grasp_posture.rs), and standing still moves no joint by more than a
    // few hundredths of a radian
    println!(
        "closest arm joint to a stop {:.4} rad, near a stop for {} s",
        s.min_joint_stop_margin_rad, s.near_joint_stop_s
    );
    assert!(
        (s.min_joint_stop_margin_rad - 0.201).abs() < 0.02,
        "{}",
        s.min_joint_stop_margin_rad
    );
    assert!(s.near_joint_stop_s == 0.0);
    assert!(!s.fallen && s.non_finite_commands == 0);
}

#[test]
fn velocity_profile_is_tracked_and_a_lost_command_stream_stops_smoothly() {
    use attendant_control::command::CommandStatus;
    let sc = scenario("drive_alone");
    let mut r = Runner::new(&sc).expect("runner");
    let ix = r.sim().plant().index();
    let (mut v_at_4, mut yaw_rate_at_14, mut v_at_14) = (f64::NAN, f64::NAN, f64::NAN);
    let (mut timed_out, mut max_decel, mut prev_v) = (false, 0.0_f64, 0.0_f64);
    while r.step() {
        let st = *r.sim().state();
        let t = st.time_s;
        let (sn, cs) = st.q[ix.yaw].sin_cos();
        let v_fwd = cs * st.v[ix.ball_x] + sn * st.v[ix.ball_y];
        let sh = *r.shaped_command();
        if (t - 4.0).abs() < 0.5e-3 {
            v_at_4 = v_fwd;
        }
        if (t - 14.0).abs() < 0.5e-3 {
            yaw_rate_at_14 = st.v[ix.yaw];
            v_at_14 = st.v[ix.ball_x].hypot(st.v[ix.ball_y]);
        }
        if (17.0..17.6).contains(&t) {
            timed_out |= sh.status == CommandStatus::TimedOut;
            max_decel = max_decel.max((prev_v - sh.v_m_s) / sc.sim.dt_s);
        }
        prev_v = sh.v_m_s;
    }
    println!(
        "v(4 s) {v_at_4:.3} m/s (command 0.2); turning in place at 14 s: ω {yaw_rate_at_14:.3} rad/s (0.3), speed {v_at_14:.3} m/s"
    );
    assert!((v_at_4 - 0.2).abs() < 0.03, "{v_at_4}");
    assert!(
        (yaw_rate_at_14 - 0.3).abs() < 0.03 && v_at_14 < 0.05,
        "{yaw_rate_at_14} {v_at_14}"
    );
    assert!(
        timed_out,
        "the 0.5 s loss of the stream must time the command out"
    );
    assert!(
        max_decel <= sc.file.command_limits.max_accel_m_s2 * 10.0 + 1e-9,
        "the stop is rate-limited"
    );
    assert!(!r.summary().fallen);
}

/// The left hand's error from its target in {H} (the commanded heading is 0 and the body is
/// welded upright, so {H} has the axes of {I} and its origin at the ball centre), m.
fn left_hand_error(r: &mut Runner) -> [f64; 3] {
    let target = r.setpoint_mut().ee[0].position_h_m;
    let ix = r.sim().plant().index();
    let st = *r.sim().state();
    let p = r.sim().plant().diagnostics().ee_position_i_m[0];
    let rel = [
        p.x - st.q[ix.ball_x],
        p.y - st.q[ix.ball_y],
        p.z - r.sim().plant().ball_radius_m(),
    ];
    [rel[0] - target[0], rel[1] - target[1], rel[2] - target[2]]
}

/// The left arm's task inertia Λ = (J M⁻¹ Jᵀ)⁻¹ (position rows, body held) at the simulator's
/// current posture, from the simulator's own model (not the controller's code), kg.
fn left_task_inertia(r: &Runner) -> nalgebra::Matrix3<f64> {
    let ix = r.sim().plant().index();
    let model = r.sim().plant().model();
    let mut data = model.data();
    model
        .forward_kinematics(&mut data, &r.sim().state().q)
        .expect("q");
    model.crba(&mut data);
    let fr = model
        .frame_index(&attendant_model::robot::Side::Left.ee_frame())
        .expect("frame");
    let mut jac = nalgebra::Matrix6xX::zeros(model.nv());
    model.frame_jacobian(&data, fr, &mut jac);
    let arm = ix.arm[0];
    let maa = nalgebra::SMatrix::<f64, 7, 7>::from_fn(|i, j| data.mass_matrix[(arm[i], arm[j])]);
    let ja = nalgebra::SMatrix::<f64, 3, 7>::from_fn(|i, j| jac[(i, arm[j])]);
    let minv = maa.try_inverse().expect("M");
    (ja * minv * ja.transpose()).try_inverse().expect("Λ")
}

/// The left hand's steady displacement (from where it stood just before 1 s) when from 1 s on its
/// target carries the feed-forward force `ff_n` ({H}) and a push `push_n` ({I}) acts on the hand —
/// body welded to the world, so only the arm answers —, and Λ just before 1 s.
fn hand_displacement(
    inertia_shaping: bool,
    ff_n: [f64; 3],
    push_n: [f64; 3],
) -> ([f64; 3], nalgebra::Matrix3<f64>) {
    let mut sc = scenario("balance_alone");
    sc.file.initial.lean_x_deg = 0.0;
    sc.sim.plant.lock_body = true;
    sc.lowlevel.impedance.inertia_shaping = inertia_shaping;
    sc.file.disturbances = vec![attendant_sim::Disturbance::HandPush {
        side: 0,
        start_s: 1.0,
        duration_s: 10.0,
        force_i_n: push_n,
    }];
    let mut r = Runner::new(&sc).expect("runner");
    while r.sim().state().time_s < 0.99 && r.step() {}
    let before = left_hand_error(&mut r);
    let lambda = left_task_inertia(&r);
    r.setpoint_mut().ee[0].force_h_n = ff_n;
    while r.sim().state().time_s < 4.0 && r.step() {}
    let after = left_hand_error(&mut r);
    (std::array::from_fn(|k| after[k] - before[k]), lambda)
}

/// The left hand's steady displacement under a constant force `force_n` on it along each axis
/// of {H} in turn ([`hand_displacement`] without a feed-forward), and Λ before the last push.
fn hand_compliance(inertia_shaping: bool, force_n: f64) -> ([[f64; 3]; 3], nalgebra::Matrix3<f64>) {
    let mut e = [[0.0; 3]; 3];
    let mut lambda = nalgebra::Matrix3::zeros();
    for axis in 0..3 {
        let mut f = [0.0; 3];
        f[axis] = force_n;
        (e[axis], lambda) = hand_displacement(inertia_shaping, [0.0; 3], f);
    }
    (e, lambda)
}

#[test]
fn without_inertia_shaping_a_force_on_the_hand_meets_the_configured_stiffness() {
    // M̄_d ë + B̄_d ė + K̄_d e = M̄_d Λ⁻¹ F_ext with Eq. 4's inertia shaping, Λ ë + B̄ ė + K̄ e =
    // F_ext without it (docs/impedance.md "Static stiffness"): the static displacement is
    // K̄⁻¹ M̄_d Λ⁻¹ F and K̄⁻¹ F. Measured on the multibody simulator with a 5 N hand push.
    let sc = scenario("balance_alone");
    let imp = sc.lowlevel.impedance;
    let k = imp.stiffness_n_per_m;
    let md = imp.inertia_kg;
    // small enough for the shaped arm to stay near the posture where Λ is taken
    let f = 5.0;
    let (plain, _) = hand_compliance(false, f);
    let (shaped, lambda) = hand_compliance(true, f);
    let lambda_inv = lambda.try_inverse().expect("Λ⁻¹");
    let eig = lambda.symmetric_eigen().eigenvalues;
    println!("Λ eigenvalues {:.3} {:.3} {:.3} kg", eig[0], eig[1], eig[2]);
    let mut worst = [0.0f64; 2];
    for axis in 0..3 {
        let want = f / k[axis];
        let pred: Vec<f64> = (0..3)
            .map(|c| md[c] / k[c] * lambda_inv[(c, axis)] * f)
            .collect();
        println!(
            "push along {axis}: without shaping e {:+.4} {:+.4} {:+.4} m (F/K {want:.4}); with shaping {:+.4} {:+.4} {:+.4} (K⁻¹ M̄ Λ⁻¹ F {:+.4} {:+.4} {:+.4})",
            plain[axis][0],
            plain[axis][1],
            plain[axis][2],
            shaped[axis][0],
            shaped[axis][1],
            shaped[axis][2],
            pred[0],
            pred[1],
            pred[2]
        );
        let (mut dev, mut norm) = (0.0f64, 0.0f64);
        for c in 0..3 {
            // without shaping: e = F/K along the push, nothing across it
            let expect = if c == axis { want } else { 0.0 };
            worst[0] = worst[0].max((plain[axis][c] - expect).abs() / want);
            // with shaping: e = K⁻¹ M̄_d Λ⁻¹ F (linearized at the posture before the push)
            dev += (shaped[axis][c] - pred[c]).powi(2);
            norm += pred[c].powi(2);
        }
        worst[1] = worst[1].max((dev / norm).sqrt());
    }
    println!(
        "without shaping: largest deviation from F/K {:.3} of F/K; with shaping: |e − K⁻¹M̄Λ⁻¹F| / |K⁻¹M̄Λ⁻¹F| ≤ {:.3}",
        worst[0], worst[1]
    );
    assert!(worst[0] < 0.05, "without shaping: {}", worst[0]);
    assert!(worst[1] < 0.15, "with shaping: {}", worst[1]);
    // with shaping the arm is several times softer than configured across x at this posture
    for axis in [1, 2] {
        assert!(
            shaped[axis][axis] > 3.0 * f / k[axis],
            "shaped, push {axis}: {}",
            shaped[axis][axis]
        );
    }
    // the shaped arm is softer than configured along some axis at this posture
    assert!(eig.min() < md.iter().cloned().fold(f64::INFINITY, f64::min));
}

#[test]
fn a_feed_forward_force_met_by_the_held_object_leaves_the_hand_at_its_target() {
    // the hand pushes with F (EeTarget::force_h_n) against a handle answering with −F: the
    // impedance terms carry nothing and the hand stays where it was. The same force with nothing
    // to push against moves the hand along F: by F/K̄ without inertia shaping; with it by the
    // shaped law's posture-dependent compliance (docs/impedance.md "Force feed-forward")
    let k = scenario("balance_alone")
        .lowlevel
        .impedance
        .stiffness_n_per_m;
    let norm = |e: [f64; 3]| e.iter().map(|v| v * v).sum::<f64>().sqrt();
    let f = 20.0;
    for shaping in [true, false] {
        for axis in [0, 1] {
            let along = |n: f64| {
                let mut v = [0.0; 3];
                v[axis] = n;
                v
            };
            let (met, _) = hand_displacement(shaping, along(f), along(-f));
            let (free, _) = hand_displacement(shaping, along(f), [0.0; 3]);
            println!(
                "shaping {shaping}, axis {axis}: {f} N met by −{f} N {:+.5} {:+.5} {:+.5} m; alone {:+.4} {:+.4} {:+.4} m (F/K̄ {:.4})",
                met[0],
                met[1],
                met[2],
                free[0],
                free[1],
                free[2],
                f / k[axis]
            );
            assert!(free[axis] > 0.01, "shaping {shaping} axis {axis}: {free:?}");
            if !shaping {
                for c in 0..3 {
                    let want = if c == axis { f / k[axis] } else { 0.0 };
                    assert!(
                        (free[c] - want).abs() < 0.05 * f / k[axis],
                        "axis {axis}: {free:?}, F/K̄ {}",
                        f / k[axis]
                    );
                }
            }
            // met: at most 2 % of the displacement the force alone causes
            assert!(
                norm(met) < 0.02 * norm(free),
                "shaping {shaping} axis {axis}: {met:?} against {free:?}"
            );
        }
    }
}
