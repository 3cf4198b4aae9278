//! The quasi-static lean ↔ horizontal-force relation (Eq. 15) against the multibody simulator:
//! a balancing robot held still by its station keeping against a constant horizontal push at a
//! height h above the ball centre leans until `m g l sin φ = F (h + r)` — the torque balance
//! about the floor contact, where the floor force acts. The paper's balance about the ball
//! centre (`F h`) leaves out the drive's reaction torque `F_floor r` on the body. Two heights
//! give the lever's offset and `m g l` without assuming either (docs/pushing.md).
#![allow(missing_docs)]

use attendant_experiments::{Runner, Scenario};
use attendant_sim::Disturbance;

fn steady_lean_rad(force_n: f64, height_m: f64) -> f64 {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut sc =
        Scenario::load(&root.join("config/scenarios/balance_alone.toml")).expect("scenario");
    sc.file.initial.lean_x_deg = 0.0;
    sc.file.duration_s = 16.0;
    sc.file.disturbances = vec![Disturbance::BodyPush {
        start_s: 1.0,
        duration_s: 100.0,
        force_i_n: [force_n, 0.0, 0.0],
        height_m,
    }];
    let sc = Scenario::from_file(sc.file.clone(), &sc.path, &sc.root).expect("rebuilt");
    let mut r = Runner::new(&sc).expect("runner");
    let (mut sum, mut n) = (0.0, 0);
    while r.step() {
        let st = r.sim().state();
        if st.time_s > 12.0 {
            sum += r.sim().plant().com_lean_rad(st)[0].sin();
            n += 1;
        }
    }
    assert!(!r.summary().fallen);
    sum / n as f64
}

#[test]
fn a_horizontal_push_is_balanced_about_the_floor_contact_not_the_ball_centre() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let sc = Scenario::load(&root.join("config/scenarios/balance_alone.toml")).expect("scenario");
    let r_ball = sc.robot.ball.radius_m;
    let f = 20.0;
    let (h1, h2) = (0.5, 1.0);
    // the body leans against the push: sin φ < 0 for a push along +x
    let (s1, s2) = (-steady_lean_rad(f, h1), -steady_lean_rad(f, h2));
    // sin φ_i = F (h_i + e) / (m g l): two equations for e and m g l
    let mgl = f * (h2 - h1) / (s2 - s1);
    let e = s1 * mgl / f - h1;
    println!(
        "steady sin φ: {s1:.6} (h {h1} m), {s2:.6} (h {h2} m); fitted m g l {mgl:.1} N·m, lever offset {e:.4} m (ball radius {r_ball:.4} m)"
    );
    // the lever reaches to the floor: the offset is the ball radius (the paper's model: 0);
    // measured 0.095 m against r = 0.106 m (the ball's contact compliance and the lean's
    // second-order terms are not in the two-point fit)
    assert!(
        (e - r_ball).abs() < 0.2 * r_ball,
        "lever offset {e} m, ball radius {r_ball} m"
    );
}
