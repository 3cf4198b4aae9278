//! The balancer's lean damping is `pushing_lean_kd_m_per_rad` while the layer above commands
//! the lean (`release_position`, i.e. pushing) and `lean_kd_m_per_rad` otherwise
//! (docs/balancing.md): on the first tick from rest with only a lean rate, the outer loop's
//! ball-velocity commands with and without pushing differ by exactly the gain difference times
//! the rate.
#![allow(missing_docs)]

use attendant_control::balance::{BalanceCommand, BalanceInput, Balancer};
use attendant_interface::{BallEncoders, ImuReading};

mod common;

fn config() -> attendant_control::balance::BalanceConfig {
    common::lowlevel_config().balance
}

fn first_tick(release_position: bool, lean_rate_rad_s: f64) -> f64 {
    let mut b = Balancer::new(config()).expect("balancer");
    let out = b.step(
        &BalanceInput {
            imu: ImuReading {
                lean_x_rate_rad_s: lean_rate_rad_s,
                ..Default::default()
            },
            imu_valid: true,
            ball: BallEncoders::default(),
            ball_valid: true,
            com_offset_rad: [0.0; 2],
            command: BalanceCommand {
                release_position,
                ..Default::default()
            },
        },
        0.002,
    );
    out.ball_velocity_command_m_s[0]
}

#[test]
fn the_lean_damping_is_the_pushing_gain_only_while_pushing() {
    let c = config();
    assert!(
        (c.pushing_lean_kd_m_per_rad - c.lean_kd_m_per_rad).abs() > 0.1,
        "the shipped gains are equal: nothing to tell apart"
    );
    let rate = 0.1;
    let pushing = first_tick(true, rate);
    let alone = first_tick(false, rate);
    println!("v_d pushing {pushing:.4} m/s, alone {alone:.4} m/s for a 0.1 rad/s lean rate");
    // the rest of the outer loop adds nearly the same to both (the lean rate moves the
    // measured ball velocity, 0.0085 m/s of v_d); what differs besides the gain is the station
    // position term, on only when not pushing: 1.7e-5 m/s after one tick
    let want = (c.pushing_lean_kd_m_per_rad - c.lean_kd_m_per_rad) * rate;
    assert!(
        (pushing - alone - want).abs() < 1e-4,
        "{pushing} − {alone} vs {want}"
    );
}

#[test]
fn a_negative_pushing_damping_is_rejected_with_its_name() {
    let mut c = config();
    for bad in [-0.1, f64::NAN] {
        c.pushing_lean_kd_m_per_rad = bad;
        let e = c.validate().expect_err("accepted");
        assert!(format!("{e}").contains("pushing_lean_kd_m_per_rad"), "{e}");
    }
}
