//! Across an IMU gap the balancer dead-reckons the body lean. At the last measured rates alone
//! it did not see what its own torque did to the body, and in the perturbed constraint suite
//! the true lean rate ran past its limit 120–180 ms into 160–197 ms gaps (constrained seeds
//! 231, 372, 396, 438, 837). With `dead_reckon_with_model` the lean follows the body's linear
//! response to that torque (docs/balancing.md "Across an IMU gap"). Checked here on the
//! simulator (the full multibody plant, not the planar model the balancer uses): the
//! dead-reckoned CoM lean against the plant's true one, with the model and without.
#![allow(missing_docs)]

use std::path::Path;

use attendant_experiments::runner::Runner;
use attendant_experiments::scenario::Scenario;
use attendant_sim::Fault;
use attendant_sim::sensors::SensorKind;

const GAP_S: f64 = 0.2;

/// Worst |dead-reckoned − true| CoM lean over the gap, rad, and the worst true lean rate, rad/s.
fn gap_errors(start_s: f64, with_model: bool) -> (f64, f64) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut sc =
        Scenario::load(&root.join("config/scenarios/push_step_occupied.toml")).expect("scenario");
    sc.file.duration_s = start_s + GAP_S + 0.1;
    sc.lowlevel.balance.dead_reckon_with_model = with_model;
    sc.file.faults = vec![Fault::Dropout {
        sensor: SensorKind::Imu,
        start_s,
        duration_s: GAP_S,
    }];
    let mut runner = Runner::new(&sc).expect("runner");
    let mut worst_err: f64 = 0.0;
    let mut worst_rate: f64 = 0.0;
    let mut prev: Option<(f64, [f64; 2])> = None;
    while runner.step() {
        let st = *runner.sim().state();
        let truth = runner.sim().plant().com_lean_rad(&st);
        if let Some((t0, l0)) = prev {
            if st.time_s >= start_s && st.time_s < start_s + GAP_S && st.time_s > t0 {
                let r = (truth[0] - l0[0]).abs().max((truth[1] - l0[1]).abs()) / (st.time_s - t0);
                worst_rate = worst_rate.max(r);
            }
        }
        prev = Some((st.time_s, truth));
        let (_, _, report) = runner.last();
        if report.balance_ran
            && report.balance.status == attendant_control::balance::BalanceStatus::HeldLastGoodInput
            && st.time_s >= start_s
            && st.time_s < start_s + GAP_S
        {
            let est = report.balance.com_lean_rad;
            worst_err = worst_err
                .max((est[0] - truth[0]).abs())
                .max((est[1] - truth[1]).abs());
        }
    }
    (worst_err, worst_rate)
}

#[test]
fn the_dead_reckoned_lean_follows_the_body_across_an_imu_gap() {
    // the gap over the speed step (1 s), at cruise, and over the turn step (8 s)
    for start_s in [0.95, 4.0, 7.95] {
        let (err_model, rate_model) = gap_errors(start_s, true);
        let (err_rates, rate_rates) = gap_errors(start_s, false);
        println!(
            "gap at {start_s:.2} s: worst lean error {err_model:.5} rad with the model, {err_rates:.5} at the last rates; \
             worst true lean rate {rate_model:.3} / {rate_rates:.3} rad/s"
        );
        // measured (sixteenth session): 0.0019 / 0.0033 / 0.0103 rad with the model; at cruise
        // there is little torque change to follow and the two are alike (0.0022 at the last
        // rates), at the turn step the frontal lean changes under the gap (0.0120)
        assert!(
            err_model < 0.012,
            "gap at {start_s} s: the dead-reckoned lean is {err_model} rad off"
        );
        if start_s < 1.0 {
            // over the speed step the balancer's torque swings: the last rates lose it
            // (0.018 rad off, 0.39 rad/s true lean rate), the model follows (0.002, 0.12)
            assert!(
                err_model < 0.25 * err_rates,
                "speed step: {err_model} rad with the model vs {err_rates} without"
            );
            assert!(
                rate_model < 0.5 * rate_rates && rate_model < 0.2,
                "speed step: true lean rate {rate_model} rad/s with the model vs {rate_rates} without"
            );
        }
    }
}
