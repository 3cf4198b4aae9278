//! The lean-response model of the MPC (Formulation 3), fitted to the simulator's closed loop:
//! the balanced body's achieved CoM lean against the commanded one, per pushing tick.
//!
//! Model (per axis): `φ̈ = ω_n²(g φc − φ) − 2ζω_n φ̇`. Fit: output error — the model is driven
//! by the recorded command from the recorded initial lean (at rest) and its output compared
//! with the achieved lean; the gain g enters the output linearly, so for each (ω_n, ζ) on a
//! grid the best g is a least-squares ratio; the grid's best point is refined on a finer grid.
//! Written by hand: a two-parameter grid search needs no optimization crate, and it cannot
//! stop at a local minimum the way a gradient method could. Derivation and figures:
//! `docs/mpc.md`.

use attendant_problems::mpc::LeanResponse;
use serde::Serialize;

use crate::runner::Runner;
use crate::scenario::{Scenario, ScenarioError};

/// Commanded and achieved CoM lean, sampled at the pushing rate.
#[derive(Debug, Clone, Default, Serialize)]
pub struct LeanRecord {
    /// Sample interval, s.
    pub dt_s: f64,
    /// Commanded CoM lean [x, y] per tick, rad (held over the tick).
    pub command_rad: Vec<[f64; 2]>,
    /// Achieved (true) CoM lean [x, y] at the start of each tick, rad.
    pub achieved_rad: Vec<[f64; 2]>,
}

/// Runs a pushing scenario and records the lean at every pushing tick.
pub fn record(sc: &Scenario) -> Result<LeanRecord, ScenarioError> {
    let mut r = Runner::new(sc)?;
    let rate = sc.pushing.as_ref().map_or(100.0, |p| p.rate_hz);
    let mut rec = LeanRecord {
        dt_s: 1.0 / rate,
        ..Default::default()
    };
    let mut next = 0.0;
    while r.step() {
        let st = *r.sim().state();
        if st.time_s + 1e-9 >= next {
            next += rec.dt_s;
            rec.achieved_rad.push(r.sim().plant().com_lean_rad(&st));
            rec.command_rad
                .push(r.pushing_output().balance.com_lean_rad);
        }
    }
    Ok(rec)
}

/// A fitted lean response and how well it reproduces the record.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LeanFit {
    /// The model.
    pub response: LeanResponse,
    /// RMS of (model − achieved), rad.
    pub rms_error_rad: f64,
    /// RMS of the achieved lean about its mean, rad (the error's scale).
    pub rms_signal_rad: f64,
}

/// One axis of a record as deviations from the initial achieved lean (the model starts at rest
/// there, so the gain scales only the response): `(command − y0, achieved − y0)`.
fn deviations(rec: &LeanRecord, axis: usize) -> Option<(Vec<f64>, Vec<f64>)> {
    let n = rec.command_rad.len().min(rec.achieved_rad.len());
    if n == 0 || axis > 1 {
        return None;
    }
    let y0 = rec.achieved_rad[0][axis];
    Some((
        rec.command_rad[..n].iter().map(|c| c[axis] - y0).collect(),
        rec.achieved_rad[..n].iter().map(|c| c[axis] - y0).collect(),
    ))
}

/// The unit-gain response of `(ω_n, ζ)` to `cmd`, from rest, into `out`.
fn unit_response(w: f64, z: f64, dt_s: f64, cmd: &[f64], out: &mut Vec<f64>) {
    let resp = LeanResponse {
        natural_frequency_rad_s: w,
        damping_ratio: z,
        gain: 1.0,
    };
    let (ad, bd) = resp.discretize(dt_s);
    out.clear();
    let mut x = nalgebra::Vector2::zeros();
    for &u in cmd {
        out.push(x[0]);
        x = ad * x + bd * u;
    }
}

/// Sum of squared errors of `g × response` against `achieved`.
fn sse(response: &[f64], achieved: &[f64], g: f64) -> f64 {
    response
        .iter()
        .zip(achieved)
        .map(|(m, a)| (g * m - a).powi(2))
        .sum()
}

/// Fits the model to one axis (`axis` 0 = x, 1 = y) of a record.
pub fn fit(rec: &LeanRecord, axis: usize) -> Option<LeanFit> {
    let (cmd, ach) = deviations(rec, axis)?;
    let n = cmd.len();
    if n < 20 {
        return None;
    }
    let mut buf = Vec::with_capacity(n);
    let mut best = (f64::INFINITY, 0.0, 0.0, 1.0);
    let mut search = |ws: &[f64], zs: &[f64], best: &mut (f64, f64, f64, f64)| {
        for &w in ws {
            for &z in zs {
                unit_response(w, z, rec.dt_s, &cmd, &mut buf);
                // the gain enters the output linearly: its least-squares value
                let (num, den) = buf
                    .iter()
                    .zip(&ach)
                    .fold((0.0, 0.0), |(n, d), (m, a)| (n + m * a, d + m * m));
                let g = if den > 0.0 { num / den } else { 1.0 };
                let e = sse(&buf, &ach, g);
                if e < best.0 {
                    *best = (e, w, z, g);
                }
            }
        }
    };
    let coarse_w: Vec<f64> = (0..60).map(|i| 1.0 + 0.5 * i as f64).collect();
    let coarse_z: Vec<f64> = (0..40).map(|i| 0.1 + 0.05 * i as f64).collect();
    search(&coarse_w, &coarse_z, &mut best);
    let (w0, z0) = (best.1, best.2);
    let fine_w: Vec<f64> = (-25..=25)
        .map(|i| w0 + 0.02 * i as f64)
        .filter(|w| *w > 0.0)
        .collect();
    let fine_z: Vec<f64> = (-25..=25)
        .map(|i| z0 + 0.002 * i as f64)
        .filter(|z| *z > 0.0)
        .collect();
    search(&fine_w, &fine_z, &mut best);
    let (e, w, z, g) = best;
    let mean = ach.iter().sum::<f64>() / n as f64;
    let var = ach.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / n as f64;
    Some(LeanFit {
        response: LeanResponse {
            natural_frequency_rad_s: w,
            damping_ratio: z,
            gain: g,
        },
        rms_error_rad: (e / n as f64).sqrt(),
        rms_signal_rad: var.sqrt(),
    })
}

/// RMS output error of a given model on one axis of a record (hold-out validation).
pub fn validate(rec: &LeanRecord, axis: usize, resp: &LeanResponse) -> Option<f64> {
    let (cmd, ach) = deviations(rec, axis)?;
    let mut buf = Vec::with_capacity(cmd.len());
    unit_response(
        resp.natural_frequency_rad_s,
        resp.damping_ratio,
        rec.dt_s,
        &cmd,
        &mut buf,
    );
    Some((sse(&buf, &ach, resp.gain) / cmd.len() as f64).sqrt())
}
