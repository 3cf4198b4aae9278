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
    let g = gap_run(start_s, |sc| {
        sc.lowlevel.balance.dead_reckon_with_model = with_model;
    });
    (g.worst_err_rad, g.worst_rate_rad_s)
}

/// What one gap did.
struct Gap {
    /// |dead-reckoned − true| CoM lean on the gap's first balancer tick, rad.
    start_err_rad: f64,
    /// Worst |dead-reckoned − true| CoM lean over the gap, rad.
    worst_err_rad: f64,
    /// Worst true lean rate over the gap, rad/s.
    worst_rate_rad_s: f64,
}

/// `push_step_occupied` with an IMU gap of `GAP_S` from `start_s`, the scenario changed by `edit`.
fn gap_run(start_s: f64, edit: impl FnOnce(&mut Scenario)) -> Gap {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut sc =
        Scenario::load(&root.join("config/scenarios/push_step_occupied.toml")).expect("scenario");
    sc.file.duration_s = start_s + GAP_S + 0.1;
    edit(&mut sc);
    sc.file.faults = vec![Fault::Dropout {
        sensor: SensorKind::Imu,
        start_s,
        duration_s: GAP_S,
    }];
    let mut runner = Runner::new(&sc).expect("runner");
    let mut worst_err: f64 = 0.0;
    let mut start_err: Option<f64> = None;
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
            let err = (est[0] - truth[0]).abs().max((est[1] - truth[1]).abs());
            worst_err = worst_err.max(err);
            start_err.get_or_insert(err);
        }
    }
    Gap {
        start_err_rad: start_err.expect("the gap was seen"),
        worst_err_rad: worst_err,
        worst_rate_rad_s: worst_rate,
    }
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
        // measured (the gap starting from the filtered lean, torque and acceleration at 3 Hz):
        // 0.0013 / 0.0006 / 0.0034 rad with the model (0.0019 / 0.0033 / 0.0103 with the gap
        // starting from the last sample at rest); at cruise there is little torque change to
        // follow and the two are alike (0.0022 at the last rates), at the turn step the frontal
        // lean changes under the gap (0.0120)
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

/// Regression (perturbed MPC seeds 396, 400, 461, sensor noise ×2.3–2.9): a gap started from the
/// last raw IMU sample, whose noise (2.5σ: 0.003 rad) the balancer answered with a 3–4 N·m
/// torque offset held through the gap — the body accelerated at 1.5–2 rad/s² the balancer did
/// not see, its true lean rate 0.40–0.42 rad/s at the gap's end. With
/// `dead_reckon_filter_hz` the gap starts from the filtered lean, torque and acceleration.
/// Here at noise ×3, 0.18 s gaps at twelve moments of the cruise, each with its own noise seed.
#[test]
fn regression_a_noisy_last_imu_sample_held_through_the_gap_tipped_the_body() {
    let starts: Vec<f64> = (0..12).map(|k| 2.0 + 0.23 * k as f64).collect();
    // `None`: as shipped
    let run = |filter_hz: Option<f64>| -> Vec<Gap> {
        starts
            .iter()
            .enumerate()
            .map(|(k, &s)| {
                gap_run(s, |sc| {
                    sc.sim.sensors.noise_scale *= 3.0;
                    sc.file.seed = 1000 + k as u64;
                    if let Some(f) = filter_hz {
                        sc.lowlevel.balance.dead_reckon_filter_hz = f;
                    }
                })
            })
            .collect()
    };
    let rms = |g: &[Gap], f: fn(&Gap) -> f64| {
        (g.iter().map(|x| f(x).powi(2)).sum::<f64>() / g.len() as f64).sqrt()
    };
    let worst = |g: &[Gap], f: fn(&Gap) -> f64| g.iter().map(f).fold(0.0, f64::max);
    let raw = run(Some(0.0));
    let filtered = run(None);
    for (name, g) in [("last sample", &raw), ("filtered", &filtered)] {
        println!(
            "{name}: start error RMS {:.5} rad, worst-over-gap RMS {:.5} rad (max {:.5}), worst true lean rate {:.3} rad/s",
            rms(g, |x| x.start_err_rad),
            rms(g, |x| x.worst_err_rad),
            worst(g, |x| x.worst_err_rad),
            worst(g, |x| x.worst_rate_rad_s),
        );
    }
    // measured (3 Hz as shipped): start error RMS 0.00231 → 0.00145 rad
    // (the IMU's bias is in both), worst error over the gap RMS 0.0235 → 0.0037 rad (max 0.042
    // → 0.0059; 0.0049 at 5 Hz, 0.0085 at 10), worst true lean rate 0.450 → 0.127 rad/s (the
    // suite's limit 0.2 + 0.2)
    assert!(rms(&filtered, |x| x.start_err_rad) < 0.8 * rms(&raw, |x| x.start_err_rad));
    assert!(rms(&filtered, |x| x.worst_err_rad) < 0.5 * rms(&raw, |x| x.worst_err_rad));
    let (rate_raw, rate_filtered) = (
        worst(&raw, |x| x.worst_rate_rad_s),
        worst(&filtered, |x| x.worst_rate_rad_s),
    );
    assert!(
        rate_filtered < 0.3 && rate_filtered < 0.6 * rate_raw,
        "worst true lean rate {rate_filtered} rad/s filtered, {rate_raw} from the last sample"
    );
}
