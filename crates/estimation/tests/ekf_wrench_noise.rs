//! What the EKF does with an imperfect wrench: the parameter Jacobian evaluated with a low-pass
//! of the earlier ticks' wrenches (errors in variables), a wrench flagged degraded, and the
//! first identification far from φ₀ (the partial update). The truth
//! here is written out by hand (a chair going straight with p_y = 0: m v̇ = Γ_x − 2σv), not the
//! model crate's dynamics.
#![allow(missing_docs)]

mod support;

use attendant_estimation::ekf::{
    COULOMB_INDEX, EKF_STATE_DIM, EkfVector, ProcessModel, dynamics, dynamics_with, transition,
    transition_with,
};
use attendant_estimation::{
    ChairInput, Integrator, WheelchairEkf, WheelchairEkfConfig, WrenchSampling,
};
use attendant_interface::ChairTracking;
use nalgebra::Vector2;
use support::Gauss;

const DT: f64 = 0.01;
/// The empty chair (config/wheelchair/empty.toml): m, m p_x, I_O = I_c + m p_x², σ = μ m g / 4.
const MASS_KG: f64 = 11.8;
const PX_M: f64 = 0.12;
const IC_KG_M2: f64 = 1.32;
const SIGMA_N_S_PER_M: f64 = 0.004 * MASS_KG * 9.80665 / 4.0;

fn truth_phi() -> [f64; 5] {
    [
        MASS_KG,
        MASS_KG * PX_M,
        0.0,
        IC_KG_M2 + MASS_KG * PX_M * PX_M,
        SIGMA_N_S_PER_M,
    ]
}

/// An EKF started at the true parameters with a converged covariance, the paper's model (no
/// Coulomb term), interval-mean wrenches, parameter Jacobian low-pass `tau_j_s`.
fn ekf(tau_j_s: f64) -> WheelchairEkf {
    let cfg = WheelchairEkfConfig {
        initial_parameters: truth_phi(),
        initial_parameter_std: [0.4, 0.05, 0.05, 0.05, 0.01],
        wrench_sampling: WrenchSampling::IntervalMean,
        jacobian_wrench_time_constant_s: tau_j_s,
        ..Default::default()
    };
    WheelchairEkf::new(cfg).expect("ekf")
}

/// Straight-line truth: forward speed under the force `force_n(t)`, 10 Euler substeps a tick.
struct Straight {
    t: f64,
    x_m: f64,
    v_m_s: f64,
}

impl Straight {
    fn advance(&mut self, force_n: impl Fn(f64) -> f64) {
        let h = DT / 10.0;
        for _ in 0..10 {
            let a = (force_n(self.t) - 2.0 * SIGMA_N_S_PER_M * self.v_m_s) / MASS_KG;
            self.x_m += self.v_m_s * h;
            self.v_m_s += a * h;
            self.t += h;
        }
    }

    fn sample(&self, g: &mut Gauss) -> ChairTracking {
        ChairTracking {
            x_i_m: self.x_m + 0.002 * g.sample(),
            y_i_m: 0.002 * g.sample(),
            heading_rad: 0.002 * g.sample(),
            forward_m_s: self.v_m_s + 0.005 * g.sample(),
            yaw_rate_rad_s: 0.005 * g.sample(),
        }
    }
}

#[test]
fn the_parameter_jacobian_is_evaluated_with_the_jacobian_wrench() {
    let mut g = Gauss::new(7);
    let model = ProcessModel {
        rear_track_m: 0.56,
        gravity_m_s2: 9.80665,
        coulomb_smoothing_m_s: 0.01,
    };
    for _ in 0..20 {
        let m = g.uniform(5.0, 150.0);
        let px = g.uniform(-0.3, 0.3);
        let mut x = EkfVector::zeros();
        x[2] = g.uniform(-3.0, 3.0);
        x[3] = g.uniform(-1.0, 1.0);
        x[4] = g.uniform(-1.0, 1.0);
        x[5] = m;
        x[6] = m * px;
        x[7] = m * g.uniform(-0.1, 0.1);
        x[8] = g.uniform(0.5, 5.0) + m * px * px;
        x[9] = g.uniform(0.0, 1.0);
        x[COULOMB_INDEX] = 0.01 * m;
        let u = Vector2::new(g.uniform(-60.0, 60.0), g.uniform(-10.0, 10.0));
        let uj = Vector2::new(g.uniform(-60.0, 60.0), g.uniform(-10.0, 10.0));
        let (f, j) = dynamics_with(&x, &u, &uj, &model);
        let (f_u, j_u) = dynamics(&x, &u, &model);
        let (_, j_uj) = dynamics(&x, &uj, &model);
        // the prediction is the wrench's own; only ∂q̈/∂φ (columns 5…9) takes q̈ at Γ_J
        assert_eq!(f, f_u);
        for r in 0..EKF_STATE_DIM {
            for c in 0..EKF_STATE_DIM {
                let want = if (5..10).contains(&c) {
                    j_uj[(r, c)]
                } else {
                    j_u[(r, c)]
                };
                assert!(
                    (j[(r, c)] - want).abs() <= 1e-12 * want.abs().max(1.0),
                    "J[{r},{c}] = {} want {want}",
                    j[(r, c)]
                );
            }
        }
        // with Γ_J = Γ it is the exact derivative of the discrete map
        for integrator in [Integrator::Euler, Integrator::Midpoint] {
            assert_eq!(
                transition_with(&x, &u, &u, DT, &model, integrator),
                transition(&x, &u, DT, &model, integrator)
            );
        }
    }
}

/// Mean m̂ − m over `seeds` runs after a 20 s cruise at 0.2 m/s (the force balancing the
/// bearings), the wrench with a noise of 1σ `sigma_n` N per tick, first-order correlated over
/// `corr_s` (0: white).
fn cruise_drift_kg(tau_j_s: f64, seeds: u64, sigma_n: f64, corr_s: f64) -> f64 {
    let mut sum = 0.0;
    for seed in 0..seeds {
        let mut g = Gauss::new(100 + seed);
        let mut e = ekf(tau_j_s);
        let mut truth = Straight {
            t: 0.0,
            x_m: 0.0,
            v_m_s: 0.2,
        };
        let force = 2.0 * SIGMA_N_S_PER_M * 0.2;
        let rho = if corr_s > 0.0 {
            (-DT / corr_s).exp()
        } else {
            0.0
        };
        let mut n = 0.0;
        for _ in 0..2000 {
            n = rho * n + (1.0 - rho * rho).sqrt() * g.sample();
            let input = ChairInput {
                force_x_w_n: force + sigma_n * n,
                moment_z_n_m: 0.0,
                tracking: Some(truth.sample(&mut g)),
                wrench_degraded: false,
            };
            e.step(&input, DT);
            truth.advance(|_| force);
        }
        sum += e.last_output().parameters.mass_kg - MASS_KG;
    }
    sum / seeds as f64
}

#[test]
fn regression_wrench_noise_pumped_the_empty_chairs_mass_up_while_cruising() {
    // Closed loop (the steps run, empty chair): m̂ rose 12.6 → 14.5 kg over 18 s of cruising,
    // out of the 10 % band, in every seed. The gain of m carries the noise of the wrenches the
    // Jacobian was evaluated with, and the innovation the noise the prediction integrated: for
    // the same wrenches, E[gain · innovation] ∝ σ_Γ²/m³ > 0 whether or not the chair
    // accelerates. The low-pass leaves this tick's noise out of the Jacobian and weights the
    // earlier ticks' down; it does not remove the bias (the speed error the innovation sees
    // remembers older noise too) — measured here, and in the closed loop (docs/estimation.md §2).
    for (sigma_n, corr_s) in [(1.0, 0.0), (1.0, 0.016), (0.3, 0.016)] {
        let exact = cruise_drift_kg(0.0, 4, sigma_n, corr_s);
        let low_pass = cruise_drift_kg(0.04, 4, sigma_n, corr_s);
        eprintln!(
            "20 s cruise, wrench noise {sigma_n} N correlated over {corr_s} s: mean m̂ − m exact Jacobian {exact:+.3} kg, 40 ms low-pass {low_pass:+.3} kg"
        );
        assert!(exact > 0.3, "the exact Jacobian's drift {exact} kg");
        assert!(
            low_pass > 0.0 && low_pass < 0.75 * exact,
            "the low-pass Jacobian's drift {low_pass} kg against {exact}"
        );
    }
}

#[test]
fn the_low_pass_jacobian_waits_for_a_converged_mass() {
    // from the paper's φ₀ (60 kg, 1σ 60 kg) the filter runs exactly as with the exact Jacobian
    // until the mass 1σ is within the threshold, and differs after
    let run = |tau_j_s: f64| {
        let cfg = WheelchairEkfConfig {
            wrench_sampling: WrenchSampling::IntervalMean,
            jacobian_wrench_time_constant_s: tau_j_s,
            jacobian_wrench_low_pass_below_mass_relative_std: 0.05,
            ..Default::default()
        };
        let mut e = WheelchairEkf::new(cfg).expect("ekf");
        let mut g = Gauss::new(3);
        let mut truth = Straight {
            t: 0.0,
            x_m: 0.0,
            v_m_s: 0.0,
        };
        // a push and a release: 6 N for 1 s, then the bearings' share
        let force = |t: f64| if t < 1.0 { 6.0 } else { 0.2 };
        let mut out = Vec::new();
        for _ in 0..400 {
            let input = ChairInput {
                force_x_w_n: force(truth.t + 0.5 * DT) + 0.5 * g.sample(),
                moment_z_n_m: 0.0,
                tracking: Some(truth.sample(&mut g)),
                wrench_degraded: false,
            };
            let o = e.step(&input, DT);
            out.push((o.parameters.mass_kg, o.mass_relative_std()));
            truth.advance(force);
        }
        out
    };
    let exact = run(0.0);
    let low_pass = run(0.04);
    let first = exact
        .iter()
        .position(|(_, rel)| *rel <= 0.05)
        .expect("the mass converges within 4 s");
    eprintln!(
        "mass 1σ within 5 % after {} ticks (m̂ {:.2} kg, truth {MASS_KG})",
        first, exact[first].0
    );
    // the prediction after the first converged tick is the first that takes the low-pass
    assert_eq!(exact[..=first], low_pass[..=first]);
    assert_ne!(exact[first + 1], low_pass[first + 1]);
}

/// m̂ after a stop from 0.2 m/s at 0.4 m/s² whose wrench reads 30 % of the braking force for
/// the middle 0.25 s (a damped arm near a singularity), flagged or not.
fn mass_after_a_misread_stop_kg(flagged: bool) -> f64 {
    let mut g = Gauss::new(5);
    let mut e = ekf(0.04);
    let mut truth = Straight {
        t: 0.0,
        x_m: 0.0,
        v_m_s: 0.2,
    };
    let cruise = 2.0 * SIGMA_N_S_PER_M * 0.2;
    // brake from 2 s for 0.5 s: m a plus the bearings' share, then hold at rest
    let force = move |t: f64| {
        if t < 2.0 {
            cruise
        } else if t < 2.5 {
            -MASS_KG * 0.4 + cruise
        } else {
            0.0
        }
    };
    for _ in 0..400 {
        let t = truth.t;
        let misread = (2.125..2.375).contains(&t);
        let gamma = force(t + 0.5 * DT);
        let input = ChairInput {
            force_x_w_n: if misread { 0.3 * gamma } else { gamma },
            moment_z_n_m: 0.0,
            tracking: Some(truth.sample(&mut g)),
            wrench_degraded: flagged && misread,
        };
        e.step(&input, DT);
        truth.advance(force);
    }
    e.last_output().parameters.mass_kg
}

#[test]
fn a_wrench_flagged_degraded_keeps_its_bias_out_of_the_mass() {
    let unflagged = mass_after_a_misread_stop_kg(false);
    let flagged = mass_after_a_misread_stop_kg(true);
    eprintln!(
        "braking force read at 30 % for 0.25 s: m̂ {unflagged:.2} kg unflagged, {flagged:.2} kg flagged (truth {MASS_KG})"
    );
    // unflagged, the chair decelerates more than the wrench explains: a lighter chair
    assert!(
        unflagged < MASS_KG - 1.0,
        "unflagged m̂ {unflagged} kg (truth {MASS_KG})"
    );
    assert!(
        (flagged - MASS_KG).abs() < 0.25 * (unflagged - MASS_KG).abs(),
        "flagged m̂ {flagged} kg, unflagged {unflagged} kg (truth {MASS_KG})"
    );
}

/// The first identification far from φ₀ (60 ± 30 kg, the runner's prior) of the 11.8 kg chair:
/// at rest 1 s, pulled back with 8 N for 0.3 s (the ballbot's non-minimum-phase start), pushed
/// with 30 N for 0.25 s, then held at its rolling speed. Returns per tick (t, m̂, 1σ) and the
/// largest |m̂ − m| / σ after the pull begins.
fn first_identification(fraction: f64, seed: u64) -> (Vec<(f64, f64, f64)>, f64) {
    let cfg = WheelchairEkfConfig {
        initial_parameter_std: [30.0, 15.0, 15.0, 30.0, 1.0],
        wrench_sampling: WrenchSampling::IntervalMean,
        parameter_update_fraction: fraction,
        ..Default::default()
    };
    let mut e = WheelchairEkf::new(cfg).expect("ekf");
    let mut g = Gauss::new(500 + seed);
    let mut truth = Straight {
        t: 0.0,
        x_m: 0.0,
        v_m_s: 0.0,
    };
    let force = |t: f64| match t {
        t if t < 1.0 => 0.0,
        t if t < 1.3 => -8.0,
        t if t < 1.55 => 30.0,
        _ => 2.0 * SIGMA_N_S_PER_M * 0.2,
    };
    let mut trace = Vec::new();
    let mut worst: f64 = 0.0;
    for _ in 0..320 {
        let t = truth.t;
        let input = ChairInput {
            force_x_w_n: force(t) + 0.3 * g.sample(),
            moment_z_n_m: 0.0,
            tracking: Some(truth.sample(&mut g)),
            wrench_degraded: false,
        };
        let o = e.step(&input, DT);
        truth.advance(force);
        let (m, sd) = (o.parameters.mass_kg, o.covariance_diagonal[5].sqrt());
        trace.push((truth.t, m, sd));
        if truth.t > 1.0 {
            worst = worst.max((m - MASS_KG).abs() / sd);
        }
    }
    (trace, worst)
}

/// The full EKF linearizes `∂q̈/∂m = −q̈/m` at the old m̂: starting 48 kg off, the pull moves
/// m̂ by tens of kilograms in a few ticks and the variance collapses with it (measured: 9.4 ±
/// 0.28 kg at 1.3 s, 8.5σ off; the closed loop's seed 21 published 7.3 kg at a 1σ of 4.6 % and
/// then gated the push out). Half the update per tick (`parameter_update_fraction` 0.5, the
/// Joseph form keeping P the covariance of that gain) re-linearizes on the way: within 2.3σ
/// throughout, and within 0.1 kg at 3 s where the full filter is still 0.1–0.3 kg low.
#[test]
fn a_partial_update_keeps_the_first_identification_consistent() {
    for seed in 0..3 {
        let (full, worst_full) = first_identification(1.0, seed);
        let (part, worst_part) = first_identification(0.5, seed);
        let at = |tr: &[(f64, f64, f64)], t: f64| *tr.iter().find(|r| r.0 >= t).expect("t");
        let (end_full, end_part) = (at(&full, 3.0), at(&part, 3.0));
        eprintln!(
            "seed {seed}: full EKF worst |m̂ − m|/σ {worst_full:.1}, (t, m̂, σ) at 1.3 s {:.3?}, 3 s {end_full:.3?}; γ 0.5: {worst_part:.1}, {:.3?}, {end_part:.3?}",
            at(&full, 1.3),
            at(&part, 1.3),
        );
        assert!(
            worst_full > 4.0,
            "seed {seed}: the full EKF stayed within {worst_full:.1}σ (the mechanism is gone?)"
        );
        assert!(
            worst_part < 3.0,
            "seed {seed}: partial update {worst_part:.1}σ off at worst"
        );
        assert!(
            (end_part.1 - MASS_KG).abs() < 0.1,
            "seed {seed}: m̂ {:.3} kg at 3 s",
            end_part.1
        );
    }
}
