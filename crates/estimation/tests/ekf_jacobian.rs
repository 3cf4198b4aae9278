//! The EKF's transition Jacobian F = ∂x_{k+1}/∂x_k (analytic) against central finite
//! differences of the discrete map, at random states, for both integrators.
#![allow(missing_docs)]

mod support;

use attendant_estimation::Integrator;
use attendant_estimation::ekf::{
    COULOMB_INDEX, EKF_STATE_DIM, EkfMatrix, EkfVector, ProcessModel, transition,
};
use nalgebra::Vector2;
use support::Gauss;

/// A random state with physical parameters (m 5–200 kg, |p| ≤ 0.4 m, I_c 0.2–10 kg·m²,
/// Coulomb c_rr 0–0.03), a quarter of them creeping (|v| ≤ 2 ε, where tanh(v/ε) bends).
fn random_state(g: &mut Gauss) -> EkfVector {
    let m = g.uniform(5.0, 200.0);
    let px = g.uniform(-0.4, 0.4);
    let py = g.uniform(-0.3, 0.3);
    let ic = g.uniform(0.2, 10.0);
    let sigma = g.uniform(0.0, 3.0);
    let mut x = EkfVector::zeros();
    x[0] = g.uniform(-50.0, 50.0);
    x[1] = g.uniform(-50.0, 50.0);
    x[2] = g.uniform(-std::f64::consts::PI, std::f64::consts::PI);
    x[3] = g.uniform(-1.5, 1.5);
    x[4] = g.uniform(-1.5, 1.5);
    x[5] = m;
    x[6] = m * px;
    x[7] = m * py;
    x[8] = ic + m * (px * px + py * py);
    x[9] = sigma;
    x[COULOMB_INDEX] = g.uniform(0.0, 0.03) * m;
    if g.uniform(0.0, 1.0) < 0.25 {
        x[3] = g.uniform(-0.04, 0.04);
    }
    x
}

fn finite_difference(
    x: &EkfVector,
    u: &Vector2<f64>,
    dt: f64,
    model: &ProcessModel,
    integrator: Integrator,
) -> EkfMatrix {
    let mut fd = EkfMatrix::zeros();
    for j in 0..EKF_STATE_DIM {
        // v: a step well inside the Coulomb smoothing (tanh(v/ε) is stiff there)
        let h = if j == 3 {
            1e-3 * model.coulomb_smoothing_m_s
        } else {
            1e-5 * x[j].abs().max(1.0)
        };
        let mut xp = *x;
        let mut xm = *x;
        xp[j] += h;
        xm[j] -= h;
        let (yp, _) = transition(&xp, u, dt, model, integrator);
        let (ym, _) = transition(&xm, u, dt, model, integrator);
        let col = (yp - ym) / (2.0 * h);
        fd.set_column(j, &col);
    }
    fd
}

#[test]
fn analytic_jacobian_matches_central_differences() {
    let mut g = Gauss::new(2024);
    let model = ProcessModel {
        rear_track_m: 0.56,
        gravity_m_s2: 9.80665,
        coulomb_smoothing_m_s: 0.02,
    };
    for integrator in [Integrator::Midpoint, Integrator::Euler] {
        let mut worst = 0.0f64;
        let mut worst_strict = 0.0f64;
        let states = 40;
        for _ in 0..states {
            let x = random_state(&mut g);
            let u = Vector2::new(g.uniform(-80.0, 80.0), g.uniform(-20.0, 20.0));
            let dt = g.uniform(0.002, 0.05);
            let (_, f) = transition(&x, &u, dt, &model, integrator);
            let fd = finite_difference(&x, &u, dt, &model, integrator);
            for r in 0..EKF_STATE_DIM {
                for c in 0..EKF_STATE_DIM {
                    // relative to the entry, with a floor of 1 (F = I + O(dt) has O(1) entries)
                    let rel = (f[(r, c)] - fd[(r, c)]).abs() / fd[(r, c)].abs().max(1.0);
                    worst = worst.max(rel);
                    // the off-identity part alone, purely relative where it is not tiny
                    let d = fd[(r, c)] - if r == c { 1.0 } else { 0.0 };
                    if d.abs() > 1e-4 {
                        let strict = (f[(r, c)] - fd[(r, c)]).abs() / d.abs();
                        worst_strict = worst_strict.max(strict);
                    }
                    assert!(
                        rel <= 1e-6,
                        "{integrator:?}: F[{r},{c}] = {} vs FD {} (rel {rel:.2e}) at x = {x:?}",
                        f[(r, c)],
                        fd[(r, c)]
                    );
                }
            }
        }
        eprintln!(
            "{integrator:?}: {states} random states, worst |F − F_fd| / max(|F_fd|, 1) = {worst:.2e}; \
             worst |F − F_fd| / |F_fd − I| over entries with |F_fd − I| > 1e-4: {worst_strict:.2e}"
        );
        assert!(
            worst_strict < 1e-5,
            "{integrator:?}: strict relative error {worst_strict:.2e}"
        );
    }
}
