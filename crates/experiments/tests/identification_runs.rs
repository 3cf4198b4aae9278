//! Online identification in the closed loop: the handle wrench the identification sees (from
//! the joint-torque sensors) against the plant's true one, on the occupied step run.
#![allow(missing_docs)]

use attendant_experiments::paper::{
    Variant, mass_band_entry_s, mass_band_metrics, pushing_scenario, seg, step_metrics,
    steps_segments,
};
use attendant_experiments::runner::Runner;
use attendant_experiments::scenario::{ParameterSource, Scenario};
use std::path::Path;

struct Sample {
    t: f64,
    err_fx_n: f64,
    err_tau_n_m: f64,
    chair_accel_m_s2: f64,
    mass_kg: f64,
}

/// The occupied 0.2 m/s step and 0.18 rad/s turn (Sec. V-A) with EKF parameters, sampled at the
/// pushing rate between 2 s and 19.5 s (before the stop): the estimated wrench minus the
/// plant's wrench averaged over the same tick, and the chair's acceleration (0.1 s mean).
fn occupied_run(variant: Variant) -> Vec<Sample> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let template =
        Scenario::load(&root.join("config/scenarios/push_step_occupied.toml")).expect("template");
    let sc = pushing_scenario(
        &template,
        "identification",
        "occupied",
        variant,
        vec![seg(1.0, 0.2, 0.0), seg(10.0, 0.2, 0.18)],
        19.5,
        ParameterSource::Ekf,
    )
    .expect("scenario");
    let mut r = Runner::new(&sc).expect("runner");
    let mut raw = Vec::new();
    let mut acc = [0.0f64; 2];
    let mut n = 0usize;
    let mut last_stamp = f64::NEG_INFINITY;
    while r.step() {
        let st = *r.sim().state();
        let truth = r.sim().plant().diagnostics().chair_wrench;
        acc[0] += truth[0];
        acc[1] += truth[1];
        n += 1;
        // a new estimate is formed at each pushing tick
        let Some(est) = r.estimated_chair_wrench() else {
            continue;
        };
        if st.time_s - last_stamp < 0.0099 {
            continue;
        }
        last_stamp = st.time_s;
        raw.push((
            st.time_s,
            est[0] - acc[0] / n as f64,
            est[1] - acc[1] / n as f64,
            st.chair.speed.forward_m_s,
            r.parameters().mass_kg,
        ));
        acc = [0.0; 2];
        n = 0;
    }
    let w = 5;
    (w..raw.len() - w)
        .filter(|&i| raw[i].0 > 2.0)
        .map(|i| Sample {
            t: raw[i].0,
            err_fx_n: raw[i].1,
            err_tau_n_m: raw[i].2,
            chair_accel_m_s2: (raw[i + w].3 - raw[i - w].3) / (raw[i + w].0 - raw[i - w].0),
            mass_kg: raw[i].4,
        })
        .collect()
}

fn rms(x: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = x.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    (s / n as f64).sqrt()
}

/// Regression: with the paper's quasi-static estimator the arms' own inertia (they accelerate
/// with the chair, the torque sensors feel it) was read as a handle force — the error regressed
/// on the chair's acceleration with 15.5 kg, RMS 3.1 N, and the identified mass carried it.
/// With the joint and ball-centre accelerations in the estimator (and the EKF's Coulomb term and
/// publication gate, which change the run): RMS 0.92–1.13 N, slope −0.96 … 0.25 kg.
#[test]
fn regression_arm_inertia_was_read_as_handle_force() {
    for v in Variant::ALL {
        let s = occupied_run(v);
        let mean_a = s.iter().map(|x| x.chair_accel_m_s2).sum::<f64>() / s.len() as f64;
        let mean_e = s.iter().map(|x| x.err_fx_n).sum::<f64>() / s.len() as f64;
        let sxy: f64 = s
            .iter()
            .map(|x| (x.chair_accel_m_s2 - mean_a) * (x.err_fx_n - mean_e))
            .sum();
        let sxx: f64 = s
            .iter()
            .map(|x| (x.chair_accel_m_s2 - mean_a).powi(2))
            .sum();
        let slope = sxy / sxx;
        let rms_fx = rms(s.iter().map(|x| x.err_fx_n));
        let rms_tau = rms(s.iter().map(|x| x.err_tau_n_m));
        let peak_a = s
            .iter()
            .map(|x| x.chair_accel_m_s2.abs())
            .fold(0.0, f64::max);
        let m = 79.4;
        let worst_mass = s
            .iter()
            .filter(|x| x.t >= 5.0)
            .map(|x| ((x.mass_kg - m) / m).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "{}: handle force error RMS {rms_fx:.3} N (mean {mean_e:.3}), moment RMS {rms_tau:.3} N·m, \
             slope on chair acceleration {slope:.2} kg (peak |a| {peak_a:.2} m/s²), worst mass error from 5 s {:.1} %",
            v.name(),
            100.0 * worst_mass
        );
        assert!(rms_fx < 1.5, "{}: RMS {rms_fx}", v.name());
        assert!(slope.abs() < 3.0, "{}: slope {slope} kg", v.name());
        assert!(rms_tau < 0.5, "{}: moment RMS {rms_tau}", v.name());
        assert!(worst_mass < 0.1, "{}: mass error {worst_mass}", v.name());
    }
}

/// Sensor-noise seeds of the multi-seed checks: 1–6 and 11, or with `ATTENDANT_ID_SEEDS=all`
/// the 13 of docs/estimation.md §2 (1–12 and the experiments' 21).
fn seeds() -> Vec<u64> {
    if std::env::var("ATTENDANT_ID_SEEDS").is_ok_and(|v| v == "all") {
        (1..=12).chain([21]).collect()
    } else {
        vec![1, 2, 3, 4, 5, 6, 11]
    }
}

/// The Sec. V-A step profile (0.2 m/s, then 0.18 rad/s, stop, reverse turn) with the occupied
/// chair and EKF parameters, for each of [`seeds`]: whether the robot fell, and the mean
/// |m̂ − m| over the last 5 s.
fn occupied_mass_over_seeds(v: Variant) -> Vec<(u64, bool, f64)> {
    seeds()
        .into_iter()
        .map(|seed| {
            let (_, err, fallen) = steps_mass(v, "occupied", seed);
            (seed, fallen, err)
        })
        .collect()
}

/// Regression: with the paper's viscous friction model alone the chair's Coulomb rolling
/// resistance (7.8 N occupied) is read as inertia — steady mass errors 4.4 / 5.9 / 4.8 kg mean
/// over 13 seeds (baseline / constrained / MPC) — and the baseline falls with seed 11. The EKF's
/// Coulomb term carries it; with the shipped controller and EKF (among them the publication gate
/// `IdentificationConfig::publish_mass_relative_std`, the bearing coefficient's prior 1σ at
/// 0.01 s/m, the steering's β lead limit, the low-pass parameter Jacobian and the degraded wrench
/// noise) the mean error over these 7 seeds measured 0.66 / 0.72 / 0.55 kg (docs/estimation.md
/// §2). The bound (5 kg, 6 %) is loose: single runs spread from 0.5 to 7.6 kg.
fn check_occupied_mass_over_seeds(v: Variant) {
    let runs = occupied_mass_over_seeds(v);
    let mean = runs.iter().map(|r| r.2).sum::<f64>() / runs.len() as f64;
    eprintln!(
        "{}: steady mass error per seed {:?}; mean {mean:.2} kg",
        v.name(),
        runs.iter()
            .map(|r| (r.0, r.1, (r.2 * 100.0).round() / 100.0))
            .collect::<Vec<_>>()
    );
    assert!(
        runs.iter().all(|r| !r.1),
        "{}: a run fell: {runs:?}",
        v.name()
    );
    assert!(mean < 5.0, "{}: mean steady mass error {mean} kg", v.name());
}

#[test]
fn regression_coulomb_resistance_was_read_as_mass_baseline() {
    check_occupied_mass_over_seeds(Variant::ALL[0]);
}

#[test]
fn regression_coulomb_resistance_was_read_as_mass_constrained() {
    check_occupied_mass_over_seeds(Variant::ALL[1]);
}

#[test]
fn regression_coulomb_resistance_was_read_as_mass_mpc() {
    check_occupied_mass_over_seeds(Variant::ALL[2]);
}

/// The empty chair with EKF parameters, the experiments' seed 21: a 0.2 m/s step at 1 s and a
/// 0.15 rad/s turn from 10 s, for `duration_s`.
fn empty_step_and_turn(v: Variant, duration_s: f64) -> Scenario {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let template =
        Scenario::load(&root.join("config/scenarios/push_step_occupied.toml")).expect("template");
    let mut sc = pushing_scenario(
        &template,
        "identification",
        "empty",
        v,
        vec![seg(1.0, 0.2, 0.0), seg(10.0, 0.2, 0.15)],
        duration_s,
        ParameterSource::Ekf,
    )
    .expect("scenario");
    sc.file.seed = 21;
    sc
}

/// Regression: the controller used the EKF's estimate from the first tick; with seed 21 (the
/// experiments' seed) the empty chair's m̂ rose from φ₀'s 60 kg to 85 kg as the first step
/// began and the baseline drove the chair in a ±1.2 m/s oscillation for 4 s. The estimate now
/// reaches the controller once its mass 1σ is below 10 % (`IdentificationConfig::publish_mass_relative_std`).
#[test]
fn regression_unconverged_mass_estimate_drove_the_empty_chair_into_oscillation() {
    let sc = empty_step_and_turn(Variant::ALL[0], 12.0);
    let (s, summary) = attendant_experiments::paper::record(&sc).expect("run");
    let peak = s.speed.iter().map(|x| x.1.abs()).fold(0.0, f64::max);
    let first_mass = s.mass.iter().find(|x| x.0 > 1.5).map(|x| x.1);
    eprintln!("empty chair, seed 21: peak chair speed {peak:.3} m/s, m̂ at 1.5 s {first_mass:?}");
    assert!(!summary.fallen);
    assert!(
        peak < 0.4,
        "peak chair speed {peak} m/s for a 0.2 m/s command"
    );
}

/// Regression: the EKF's viscous bearing term took the empty chair's rolling resistance. With
/// μ's prior 1σ at 1 s/m (1000× the paper's φ₀ value) the constant speed of the first step let
/// σ carry it — 2.0–2.5 N·s/m for a true 0.12 and c_rr 0.001–0.004 for a true 0.010 at 9.5 and
/// 19.5 s (constrained, seeds 1, 2, 21) — and each speed change then handed part of it to the
/// mass. With the Coulomb term on, μ is the bearings' alone and its prior 1σ is 0.01 s/m: c_rr
/// 0.0076–0.0103 and σ 0.002–0.003 N·s/m at the same instants (docs/estimation.md §2).
#[test]
fn regression_viscous_term_absorbed_the_empty_chairs_rolling_resistance() {
    let sc = empty_step_and_turn(Variant::ALL[1], 19.6);
    let mut r = Runner::new(&sc).expect("runner");
    let mut seen = Vec::new();
    while r.step() {
        let t = r.sim().state().time_s;
        if seen.len() < 2 && t >= [9.5, 19.5][seen.len()] {
            let e = r
                .identification()
                .and_then(|id| id.ekf_output())
                .expect("the EKF identifies");
            seen.push((
                t,
                e.rolling_resistance_coeff,
                e.parameters.bearing_viscous_n_s_per_m,
            ));
        }
    }
    eprintln!("empty chair, constrained, seed 21: (t, c_rr, σ) {seen:?}");
    assert_eq!(seen.len(), 2);
    for (t, crr, sigma) in seen {
        assert!(
            (0.006..=0.014).contains(&crr),
            "c_rr {crr} at {t:.2} s (truth 0.010)"
        );
        assert!(sigma < 0.5, "σ {sigma} N·s/m at {t:.2} s (truth 0.12)");
    }
}

/// The Sec. V-A steps run (30 s, EKF parameters; a 0.15 rad/s turn for the empty chair, 0.18 for
/// the occupied one) of `chair` with formulation `v` and `seed`: the time from which m̂ stays
/// within 10 % (`None`: still leaving it after 29 s), the steady mass error (mean |m̂ − m| from
/// 25 s, kg) and whether the robot fell.
fn steps_mass(v: Variant, chair: &str, seed: u64) -> (Option<f64>, f64, bool) {
    let r = steps_run(v, chair, seed);
    (r.within_s, r.steady_error_kg, r.fallen)
}

/// One steps run's identification figures.
#[derive(Debug, Clone, Copy)]
struct StepsRun {
    /// From when m̂ stays within 10 % of the truth, s (`None`: still leaving after 29 s).
    within_s: Option<f64>,
    /// The same for 5 % (the aim: within 5 % in at most 5 s).
    within_5_s: Option<f64>,
    /// Mean |m̂ − m| from 25 s, kg.
    steady_error_kg: f64,
    fallen: bool,
    /// The chair's peak forward speed over the first step, m/s.
    first_peak_m_s: f64,
}

/// The steps run of [`steps_mass`] with all its figures: also the 5 % band and the chair's peak
/// forward speed over the first step (1–10 s; the command is 0.2 m/s), what pushing with φ₀
/// until the first publication costs.
fn steps_run(v: Variant, chair: &str, seed: u64) -> StepsRun {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let template =
        Scenario::load(&root.join("config/scenarios/push_step_occupied.toml")).expect("template");
    let (omega, m) = if chair == "empty" {
        (0.15, 11.8)
    } else {
        (0.18, 79.4)
    };
    let mut sc = pushing_scenario(
        &template,
        "identification",
        chair,
        v,
        steps_segments(omega),
        30.0,
        ParameterSource::Ekf,
    )
    .expect("scenario");
    sc.file.seed = seed;
    let (s, summary) = attendant_experiments::paper::record(&sc).expect("run");
    let (within, err) = mass_band_metrics(&s.mass, m);
    let peak = s
        .speed
        .iter()
        .filter(|(t, _)| (1.0..10.0).contains(t))
        .map(|&(_, v)| v)
        .fold(f64::NEG_INFINITY, f64::max);
    StepsRun {
        within_s: within,
        within_5_s: mass_band_entry_s(&s.mass, m, 0.05),
        steady_error_kg: err,
        fallen: summary.fallen,
        first_peak_m_s: peak,
    }
}

/// Regression: with the robot 0.46 m behind the axle, the experiments' seed 21 read the empty
/// chair's backward pull as 7.3 kg at a 1σ of 4.6 % (truth 11.8), the push that followed was
/// gated out as implausible, and the estimate stayed low until the stop: within 10 % only from
/// 24.9 s (baseline) and 20.9 s (constrained), against the paper's 13.4 s. Far from φ₀ the EKF's
/// parameters take half of each update (`WheelchairEkfConfig::parameter_update_fraction`), and an
/// estimate lighter than what the controller has is published at a 15 % 1σ
/// (`publish_lighter_mass_relative_std`).
#[test]
fn regression_the_empty_chairs_first_push_was_read_light_and_held() {
    for v in &Variant::ALL[..2] {
        let StepsRun {
            within_s: within,
            steady_error_kg: err,
            fallen,
            first_peak_m_s: peak,
            ..
        } = steps_run(*v, "empty", 21);
        eprintln!(
            "{}, empty, seed 21: within 10 % from {within:?} s, steady error {err:.2} kg, first-step peak {peak:.3} m/s",
            v.name()
        );
        assert!(!fallen);
        assert!(
            within.is_some_and(|t| t <= 13.4),
            "{}: within 10 % from {within:?} s (paper 13.4 s)",
            v.name()
        );
        // the earlier publication must not buy that with an overshoot (0.2 m/s commanded)
        assert!(peak < 0.23, "{}: first-step peak {peak:.3} m/s", v.name());
    }
}

/// Regression: while the empty chair cruised, m̂ rose steadily (seed 1, baseline: 12.6 kg at 2 s
/// → 14.5 kg at 20 s, out of the 10 % band from 13 s until the restart at 25 s; 0 of 13 seeds
/// within the band sooner than the paper's 13.4 s). The EKF's parameter Jacobian took this tick's
/// noisy wrench, which also drives the innovation (errors in variables); it takes a 40 ms
/// low-pass of the earlier ticks' (`WheelchairEkfConfig::jacobian_wrench_time_constant_s`;
/// docs/estimation.md §2).
#[test]
fn regression_wrench_noise_pumped_the_cruising_empty_chairs_mass_out_of_the_band() {
    for seed in [1, 3] {
        let (within, _, fallen) = steps_mass(Variant::ALL[0], "empty", seed);
        eprintln!("baseline, empty, seed {seed}: within 10 % from {within:?} s");
        assert!(!fallen);
        assert!(
            within.is_some_and(|t| t <= 13.4),
            "seed {seed}: within 10 % from {within:?} s (paper 13.4 s; 25.0 s before)"
        );
    }
}

/// Regression: with the low-pass Jacobian on from the first tick, the empty chair's first
/// identification (during the ballbot's backward pull before the push) came 0.2 s later, while the
/// controller still pushed with φ₀'s 60 kg: the 0.2 m/s step of the experiments' seed 21 overshot
/// 69 / 71 / 110 % (baseline / constrained / MPC; 10 / 0 / 2 % before). The low-pass waits for a
/// mass 1σ within 5 % (`WheelchairEkfConfig::jacobian_wrench_low_pass_below_mass_relative_std`).
#[test]
fn regression_a_lagged_jacobian_delayed_the_first_identification_and_the_empty_step_overshot() {
    for v in Variant::ALL {
        let sc = empty_step_and_turn(v, 9.5);
        let (s, summary) = attendant_experiments::paper::record(&sc).expect("run");
        let m = step_metrics(&s.speed, 1.0, 0.0, 0.2);
        eprintln!(
            "{}: empty 0.2 m/s step with EKF parameters, overshoot {:.1} %",
            v.name(),
            m.overshoot_pct
        );
        assert!(!summary.fallen);
        assert!(
            m.overshoot_pct < 25.0,
            "{}: overshoot {} % (69–110 % with the low-pass from the start)",
            v.name(),
            m.overshoot_pct
        );
    }
}

/// Regression: at the stop the right arm came within s_min 0.014 m of a singularity (shoulder j2
/// at its lower limit), the damped least squares read 4 of 18 N, and the EKF took the chair for
/// lighter (MPC, occupied, seed 2: m̂ out of the 10 % band from the stop at 20 s to 22.0 s; 9 of
/// 13 seeds within sooner than the paper). The wrench of such ticks is flagged
/// (`WrenchOutput::window_damped`) and the EKF takes its degraded wrench noise for them.
#[test]
fn regression_a_damped_arm_at_the_stop_read_as_a_lighter_occupied_chair() {
    let (within, _, fallen) = steps_mass(Variant::ALL[2], "occupied", 2);
    eprintln!("MPC, occupied, seed 2: within 10 % from {within:?} s");
    assert!(!fallen);
    assert!(
        within.is_some_and(|t| t <= 10.2),
        "within 10 % from {within:?} s (paper 10.2 s; 22.0 s before)"
    );
}

/// The 13-seed statistics `docs/experiments.md` and docs/pushing.md quote (ignored: ≈ 1 min on
/// two cores). Per formulation and chair (empty 11.8 kg with a 0.15 rad/s turn, occupied 79.4 kg
/// with 0.18 rad/s; the `experiments` profile: a 0.2 m/s step at 1 s, the turn at 10 s, a stop at
/// 20 s, a reverse turn at 0.3 m/s from 24 s), seeds 1–12 and 21: how many runs stay within 10 %
/// of the true mass sooner than the paper (13.4 s empty, 10.2 s occupied), the median of that
/// time (a run still leaving the band after 29 s counts as never), and the mean steady error
/// (mean |m̂ − m| from 25 s), and the first step's peak speed (the cost of a late first
/// publication, pushed with φ₀'s 60 kg meanwhile). Asserts what holds for every formulation: no
/// fall, and a mean steady error below the paper's (1.1 kg empty, 3.2 kg occupied).
/// `cargo test --release -p attendant-experiments --test identification_runs identification_statistics -- --ignored --nocapture`
#[test]
#[ignore]
fn identification_statistics_over_13_seeds() {
    let seeds: Vec<u64> = (1..=12).chain([21]).collect();
    let mut jobs = Vec::new();
    for v in Variant::ALL {
        for chair in ["empty", "occupied"] {
            for &seed in &seeds {
                jobs.push((v, chair, seed));
            }
        }
    }
    let run = |(v, chair, seed): (Variant, &'static str, u64)| {
        (v.name(), chair, seed, steps_run(v, chair, seed))
    };
    let results: Vec<_> = std::thread::scope(|sc| {
        let run = &run;
        let handles: Vec<_> = (0..2)
            .map(|k| {
                let mine: Vec<_> = jobs
                    .iter()
                    .copied()
                    .enumerate()
                    .filter(|(i, _)| i % 2 == k)
                    .map(|(_, j)| j)
                    .collect();
                sc.spawn(move || mine.into_iter().map(run).collect::<Vec<_>>())
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("worker"))
            .collect()
    });
    for v in Variant::ALL {
        for (chair, paper_s, paper_kg) in [("empty", 13.4, 1.1), ("occupied", 10.2, 3.2)] {
            let mut rs: Vec<_> = results
                .iter()
                .filter(|r| r.0 == v.name() && r.1 == chair)
                .collect();
            rs.sort_by_key(|r| r.2);
            // still leaving the band after 29 s: never
            let within = |r: &StepsRun| r.within_s.unwrap_or(f64::INFINITY);
            let mut times: Vec<f64> = rs.iter().map(|r| within(&r.3)).collect();
            times.sort_by(f64::total_cmp);
            let beat = rs.iter().filter(|r| within(&r.3) <= paper_s).count();
            let mean = rs.iter().map(|r| r.3.steady_error_kg).sum::<f64>() / rs.len() as f64;
            let worst = rs.iter().map(|r| r.3.steady_error_kg).fold(0.0, f64::max);
            let mut peaks: Vec<f64> = rs.iter().map(|r| r.3.first_peak_m_s).collect();
            peaks.sort_by(f64::total_cmp);
            let mut within_5: Vec<f64> = rs
                .iter()
                .map(|r| r.3.within_5_s.unwrap_or(f64::INFINITY))
                .collect();
            within_5.sort_by(f64::total_cmp);
            eprintln!(
                "{} {chair}: first-step peak speed median {:.3} max {:.3} m/s (0.2 commanded); within 5 % by 5 s in {} / {} (median {:.2} s)",
                v.name(),
                peaks[peaks.len() / 2],
                peaks[peaks.len() - 1],
                within_5.iter().filter(|&&t| t <= 5.0).count(),
                rs.len(),
                within_5[within_5.len() / 2]
            );
            eprintln!(
                "{} {chair}: within 10 % sooner than the paper's {paper_s} s in {beat} / {}; median {:.2} s; mean steady error {mean:.2} kg (worst {worst:.2}); per seed (s, kg) {:?}",
                v.name(),
                rs.len(),
                times[times.len() / 2],
                rs.iter()
                    .map(|r| (
                        r.2,
                        (within(&r.3) * 10.0).round() / 10.0,
                        (r.3.steady_error_kg * 100.0).round() / 100.0
                    ))
                    .collect::<Vec<_>>()
            );
            assert!(
                rs.iter().all(|r| !r.3.fallen),
                "{} {chair}: a run fell",
                v.name()
            );
            assert!(
                mean < paper_kg,
                "{} {chair}: mean steady error {mean} kg (paper {paper_kg})",
                v.name()
            );
        }
    }
}
