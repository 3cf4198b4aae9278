//! Both wheelchair estimators on data simulated by the truth model
//! (`attendant_model::wheelchair::WheelchairModel`), driven by a smooth persistently exciting
//! wrench (the inverse dynamics of a sum-of-sinusoids speed profile: 0.22–0.48 m/s forward,
//! ±0.29 rad/s yaw), with the simulator's tracker noise, both starting from the paper's φ₀.
//! Run with `--nocapture` for the numbers.
#![allow(missing_docs)]

mod support;

use attendant_estimation::{
    ParameterEstimate, WheelchairEkf, WheelchairEkfConfig, WheelchairRls, WheelchairRlsConfig,
    WrenchSampling,
};
use support::{ChairSim, SimNoise, chair_config, desired_motion};

const DT_S: f64 = 0.01; // the paper's 100 Hz
const DURATION_S: f64 = 120.0;
const SEEDS: [u64; 3] = [1, 2, 3];

#[derive(Debug, Clone, Copy)]
struct Truth {
    mass_kg: f64,
    com_x_m: f64,
    yaw_inertia_com_kg_m2: f64,
    sigma_n_s_per_m: f64,
}

#[derive(Debug, Clone, Copy)]
struct Options {
    rolling: f64,
    noise: SimNoise,
    wrench_delay_s: f64,
    /// hand over the mean of 10 noisy 1 kHz samples, flagged as an interval mean
    interval_mean: bool,
    /// both estimators identify a Coulomb term (our extension)
    coulomb: bool,
    seed: u64,
}

impl Options {
    fn clean(seed: u64) -> Self {
        Self {
            rolling: 0.0,
            noise: SimNoise::TRACKER,
            wrench_delay_s: 0.0,
            interval_mean: false,
            coulomb: false,
            seed,
        }
    }
}

struct Run {
    truth: Truth,
    times: Vec<f64>,
    ekf: Vec<ParameterEstimate>,
    /// the EKF's c_rr
    ekf_crr: Vec<f64>,
    rls: Vec<ParameterEstimate>,
    /// the RLS's c_rr
    rls_crr: Vec<f64>,
}

fn simulate(preset: &str, o: Options) -> Run {
    let mut sim = ChairSim::new(chair_config(preset, o.rolling), o.noise, o.seed);
    sim.wrench_delay_s = o.wrench_delay_s;
    let sampling = if o.interval_mean {
        sim.wrench_mean_of = Some((10, 0.001));
        WrenchSampling::IntervalMean
    } else {
        WrenchSampling::Instantaneous
    };
    let p = sim.model.parameters();
    let (px, _) = p.com_m().expect("mass > 0");
    let truth = Truth {
        mass_kg: p.mass_kg,
        com_x_m: px,
        yaw_inertia_com_kg_m2: p.yaw_inertia_com_kg_m2().expect("mass > 0"),
        sigma_n_s_per_m: p.bearing_viscous_n_s_per_m,
    };
    let rear_track_m = sim.model.config().geometry.rear_track_m;
    let mut ekf = WheelchairEkf::new(WheelchairEkfConfig {
        rear_track_m,
        wrench_sampling: sampling,
        coulomb: attendant_estimation::ekf::CoulombConfig {
            enabled: o.coulomb,
            ..Default::default()
        },
        ..Default::default()
    })
    .expect("ekf");
    let mut rls = WheelchairRls::new(WheelchairRlsConfig {
        rear_track_m,
        wrench_sampling: sampling,
        coulomb: attendant_estimation::ekf::CoulombConfig {
            enabled: o.coulomb,
            ..Default::default()
        },
        ..Default::default()
    })
    .expect("rls");
    let n = (DURATION_S / DT_S).round() as usize;
    let mut run = Run {
        truth,
        times: Vec::with_capacity(n),
        ekf: Vec::with_capacity(n),
        ekf_crr: Vec::with_capacity(n),
        rls: Vec::with_capacity(n),
        rls_crr: Vec::with_capacity(n),
    };
    for _ in 0..n {
        let input = sim.input();
        let e = ekf.step(&input, DT_S);
        let r = rls.step(&input, DT_S);
        run.times.push(sim.t);
        run.ekf.push(e.parameters);
        run.ekf_crr.push(e.rolling_resistance_coeff);
        run.rls.push(r.parameters);
        run.rls_crr.push(r.rolling_resistance_coeff);
        sim.advance(DT_S, 5);
    }
    run
}

/// First time after which |value/truth − 1| ≤ tol for the rest of the run (None: never).
fn settle_time(times: &[f64], values: &[f64], truth: f64, tol: f64) -> Option<f64> {
    let last_out = values
        .iter()
        .rposition(|v| (v / truth - 1.0).abs() > tol || v.is_nan());
    match last_out {
        None => Some(times[0]),
        Some(i) if i + 1 < times.len() => Some(times[i + 1]),
        Some(_) => None,
    }
}

#[derive(Debug, Clone, Copy)]
struct Summary {
    mass_settle_10_s: Option<f64>,
    mass_settle_5_s: Option<f64>,
    /// relative errors of the mean over the last 10 s
    mass_err: f64,
    com_x_err_m: f64,
    ic_err: f64,
    sigma_err: f64,
    /// largest relative mass error over the last 10 s
    mass_err_worst_tail: f64,
    final_sigma: f64,
}

fn summarize(label: &str, run: &Run, est: &[ParameterEstimate]) -> Summary {
    let truth = &run.truth;
    let masses: Vec<f64> = est.iter().map(|e| e.mass_kg).collect();
    let tail = est.len() - (10.0 / DT_S) as usize;
    let mean = |f: &dyn Fn(&ParameterEstimate) -> f64| {
        est[tail..].iter().map(f).sum::<f64>() / (est.len() - tail) as f64
    };
    let s = Summary {
        mass_settle_10_s: settle_time(&run.times, &masses, truth.mass_kg, 0.10),
        mass_settle_5_s: settle_time(&run.times, &masses, truth.mass_kg, 0.05),
        mass_err: mean(&|e| e.mass_kg) / truth.mass_kg - 1.0,
        com_x_err_m: mean(&|e| e.com_x_m) - truth.com_x_m,
        ic_err: mean(&|e| e.yaw_inertia_com_kg_m2) / truth.yaw_inertia_com_kg_m2 - 1.0,
        sigma_err: mean(&|e| e.bearing_viscous_n_s_per_m) / truth.sigma_n_s_per_m - 1.0,
        mass_err_worst_tail: masses[tail..]
            .iter()
            .map(|m| (m / truth.mass_kg - 1.0).abs())
            .fold(0.0, f64::max),
        final_sigma: mean(&|e| e.bearing_viscous_n_s_per_m),
    };
    let last = est[est.len() - 1];
    let t = |o: Option<f64>| o.map_or("never".to_string(), |v| format!("{v:5.2} s"));
    eprintln!(
        "{label:>22}: m {:6.2} kg ({:+5.2} %, worst {:4.2} %; within 10 % from {}, 5 % from {}) | p_x {:.4} m ({:+.4}) | p_y {:+.4} m | I_c {:.3} ({:+5.1} %) | σ {:.4} ({:+5.1} %) | μ {:.5}",
        last.mass_kg,
        100.0 * s.mass_err,
        100.0 * s.mass_err_worst_tail,
        t(s.mass_settle_10_s),
        t(s.mass_settle_5_s),
        last.com_x_m,
        s.com_x_err_m,
        last.com_y_m,
        last.yaw_inertia_com_kg_m2,
        100.0 * s.ic_err,
        last.bearing_viscous_n_s_per_m,
        100.0 * s.sigma_err,
        last.bearing_mu_s_per_m,
    );
    s
}

fn print_truth(preset: &str, t: &Truth) {
    eprintln!(
        "{preset}: truth m {:.2} kg, p_x {:.3} m, I_c {:.3} kg·m², σ {:.4} N·s/m; start φ₀ = [60, 0, 0, 30, 0.001]",
        t.mass_kg, t.com_x_m, t.yaw_inertia_com_kg_m2, t.sigma_n_s_per_m
    );
}

fn check_preset(preset: &str) {
    let mut settle = [Vec::new(), Vec::new()];
    for seed in SEEDS {
        let run = simulate(preset, Options::clean(seed));
        if seed == SEEDS[0] {
            print_truth(preset, &run.truth);
        }
        let e = summarize(&format!("{preset} EKF seed {seed}"), &run, &run.ekf);
        let r = summarize(&format!("{preset} RLS seed {seed}"), &run, &run.rls);
        for (k, (name, s)) in [("EKF", &e), ("RLS", &r)].into_iter().enumerate() {
            assert!(
                s.mass_err.abs() < 0.05 && s.mass_err_worst_tail < 0.05,
                "{preset} {name} seed {seed}: mass error {:.4} (worst {:.4})",
                s.mass_err,
                s.mass_err_worst_tail
            );
            let t10 = s.mass_settle_10_s.unwrap_or(f64::INFINITY);
            assert!(
                t10 < 30.0,
                "{preset} {name} seed {seed}: settles within 10 % only at {t10} s"
            );
            settle[k].push(t10);
            assert!(
                s.com_x_err_m.abs() < 0.03,
                "{preset} {name} seed {seed}: p_x error {} m",
                s.com_x_err_m
            );
            assert!(
                s.ic_err.abs() < 0.20,
                "{preset} {name} seed {seed}: I_c error {}",
                s.ic_err
            );
            assert!(
                s.sigma_err.abs() < 0.20,
                "{preset} {name} seed {seed}: σ error {}",
                s.sigma_err
            );
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (te, tr) = (mean(&settle[0]), mean(&settle[1]));
    eprintln!(
        "{preset}: mean time to stay within 10 % of m: EKF {te:.2} s, RLS {tr:.2} s → {} is faster",
        if te < tr { "EKF" } else { "RLS" }
    );
}

#[test]
fn occupied_chair_parameters_converge() {
    check_preset("occupied");
}

#[test]
fn empty_chair_parameters_converge() {
    check_preset("empty");
}

/// The truth model's Coulomb rolling resistance (c_rr = 0.01, not in the estimators' model
/// class) is absorbed by σ: at forward speed v the Coulomb force c_rr m g looks like a viscous
/// force 2σ_eq v. The least-squares fit of a constant force onto 2v over the trajectory gives
/// σ_eq − σ = c_rr m g · E[v] / (2 E[v²]).
#[test]
fn coulomb_rolling_resistance_is_absorbed_by_sigma() {
    let c_rr = 0.01;
    // E[v], E[v²] of the commanded speed profile over the run
    let n = (DURATION_S / DT_S) as usize;
    let (mut s1, mut s2) = (0.0, 0.0);
    for k in 0..n {
        let v = desired_motion(k as f64 * DT_S).0[0];
        s1 += v;
        s2 += v * v;
    }
    let (ev, ev2) = (s1 / n as f64, s2 / n as f64);
    for preset in ["occupied", "empty"] {
        let run = simulate(
            preset,
            Options {
                rolling: c_rr,
                ..Options::clean(SEEDS[0])
            },
        );
        let t = run.truth;
        print_truth(&format!("{preset} with c_rr = {c_rr}"), &t);
        let predicted = t.sigma_n_s_per_m
            + c_rr * t.mass_kg * attendant_model::STANDARD_GRAVITY_M_S2 * ev / (2.0 * ev2);
        let e = summarize(&format!("{preset} EKF (Coulomb on)"), &run, &run.ekf);
        let r = summarize(&format!("{preset} RLS (Coulomb on)"), &run, &run.rls);
        eprintln!(
            "{preset}: σ true viscous {:.4}, predicted equivalent {predicted:.4}, EKF {:.4}, RLS {:.4} N·s/m",
            t.sigma_n_s_per_m, e.final_sigma, r.final_sigma
        );
        for (name, s) in [("EKF", e), ("RLS", r)] {
            assert!(
                s.final_sigma > t.sigma_n_s_per_m,
                "{preset} {name}: σ {} must exceed the true viscous σ {} (it absorbs the Coulomb force)",
                s.final_sigma,
                t.sigma_n_s_per_m
            );
        }
    }
}

/// With the Coulomb term in their model (`CoulombConfig::enabled`) both estimators separate the
/// truth model's Coulomb rolling resistance (c_rr = 0.01) from the viscous bearing friction:
/// c_rr is recovered and the mass no longer carries the mismatch. Without it (the paper's
/// model) the same data bias the mass (printed for comparison).
#[test]
fn coulomb_rolling_resistance_is_identified_when_modelled() {
    let c_rr = 0.01;
    for preset in ["occupied", "empty"] {
        for seed in SEEDS {
            let o = Options {
                rolling: c_rr,
                ..Options::clean(seed)
            };
            let with = simulate(preset, Options { coulomb: true, ..o });
            let without = simulate(preset, o);
            let tail_mean = |x: &[f64]| {
                let tail = x.len() - (10.0 / DT_S) as usize;
                x[tail..].iter().sum::<f64>() / (x.len() - tail) as f64
            };
            for (name, est, crr, paper) in [
                ("EKF", &with.ekf, &with.ekf_crr, &without.ekf),
                ("RLS", &with.rls, &with.rls_crr, &without.rls),
            ] {
                let e = summarize(&format!("{preset} {name}+Coulomb s{seed}"), &with, est);
                let p = summarize(&format!("{preset} {name} paper s{seed}"), &without, paper);
                let crr = tail_mean(crr);
                eprintln!(
                    "{preset} seed {seed} {name}: c_rr {crr:.5} (truth {c_rr}); |mass error| {:.2} % with the Coulomb term, {:.2} % without; within 5 % from {:?} s",
                    100.0 * e.mass_err.abs(),
                    100.0 * p.mass_err.abs(),
                    e.mass_settle_5_s
                );
                assert!(
                    (crr / c_rr - 1.0).abs() < 0.15,
                    "{preset} seed {seed} {name}: c_rr {crr}"
                );
                assert!(
                    e.mass_err.abs() < 0.02 && e.mass_err_worst_tail < 0.03,
                    "{preset} seed {seed} {name}: mass error {} (worst {})",
                    e.mass_err,
                    e.mass_err_worst_tail
                );
                // the RLS low-passes its regressor (0.15 Hz) and is slower: within 5 % from
                // 6–62 s here
                let settle_limit = if name == "EKF" { 30.0 } else { 90.0 };
                assert!(
                    e.mass_settle_5_s.unwrap_or(f64::INFINITY) < settle_limit,
                    "{preset} seed {seed} {name}: within 5 % only from {:?}",
                    e.mass_settle_5_s
                );
            }
        }
    }
}

/// Imperfect wrench input (reported, loosely asserted): a 1 kHz wrench estimate with white
/// noise (1 N, 0.3 N·m per sample) either sampled every 10th tick (what the EKF config assumes)
/// or handed over as the mean of the last 10 samples ([`WrenchSampling::IntervalMean`]); and a
/// noiseless wrench delayed by 9.5 ms (what a 20-sample moving average at 1 kHz does).
#[test]
fn sensitivity_to_wrench_noise_and_delay() {
    for preset in ["occupied", "empty"] {
        let mut noisy = SimNoise::TRACKER;
        noisy.wrench = [1.0, 0.3];
        let cases = [
            (
                "Γ noise, sampled",
                Options {
                    noise: noisy,
                    ..Options::clean(SEEDS[0])
                },
            ),
            (
                "Γ noise, 10-sample mean",
                Options {
                    noise: noisy,
                    interval_mean: true,
                    ..Options::clean(SEEDS[0])
                },
            ),
            (
                "Γ delayed 9.5 ms",
                Options {
                    wrench_delay_s: 0.0095,
                    ..Options::clean(SEEDS[0])
                },
            ),
        ];
        for (what, o) in cases {
            let run = simulate(preset, o);
            for (name, est) in [("EKF", &run.ekf), ("RLS", &run.rls)] {
                let s = summarize(&format!("{preset} {name} {what}"), &run, est);
                assert!(
                    s.mass_err.abs() < 0.15,
                    "{preset} {name} {what}: mass error {}",
                    s.mass_err
                );
            }
        }
    }
}
