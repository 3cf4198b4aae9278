//! Where the MPC's tick goes: the LDLᵀ factorization of its KKT matrix, as Clarabel's default
//! direct solver (QDLDL, AMD ordering) does it once per interior-point iteration, on the QP the MPC
//! builds in closed loop (`push_steps_occupied`, 200 states from the 0.2 m/s step at 1 s, the
//! MPC on Clarabel, its own config). Variants of the same QP:
//! - `full`: `[P + εI, Aᵀ; A, −I]` with every row (the diagonal of the constraint block stands
//!   in for Clarabel's scaling `−W²`: the pattern, and so the fill and the work, are the same);
//! - `dynamics_only`: the equality rows (the prediction) alone;
//! - `rows_at_8_stages`: the inequality rows kept at stages 0, 1, 2, 3, 5, 8, 12, 19 only.
//!
//! It also prints each variant's size, nnz(KKT), nnz(L), and the Clarabel solve of the full and
//! the thinned QP (iterations). `cargo bench --bench mpc_kkt`; measured: docs/mpc.md "Where a
//! tick goes".
#![allow(missing_docs)]

use std::hint::black_box;
use std::path::Path;

use attendant_control::pushing::{FormulationKind, SolverKind};
use attendant_control::solver::{ClarabelConfig, ClarabelQp, QpSolver};
use attendant_experiments::Scenario;
use attendant_experiments::compare;
use attendant_problems::QpData;
use attendant_problems::qp::ConeBlock;
use clarabel::qdldl::{QDLDLFactorisation, QDLDLSettingsBuilder};
use criterion::{Criterion, criterion_group, criterion_main};

/// The MPC's QP at the end of the recording.
fn mpc_qp() -> QpData {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let sc =
        Scenario::load(&root.join("config/scenarios/push_steps_occupied.toml")).expect("scenario");
    let (setup, inputs) = compare::record_inputs(&sc, 1.0, 200).expect("recorded states");
    let combo = compare::combinations()
        .into_iter()
        .find(|c| c.formulation == FormulationKind::Mpc && c.solver == SolverKind::Clarabel)
        .expect("mpc on clarabel");
    let s = setup.for_combination(&sc, combo).expect("setup");
    let mut ctl = s.build().expect("controller");
    for i in &inputs {
        ctl.step(i, s.dt_s());
    }
    ctl.qp().clone()
}

/// The QP with only the rows `keep` says (equality rows first, as the MPC orders them).
fn rows(d: &QpData, keep: impl Fn(usize) -> bool) -> QpData {
    let index: Vec<Option<usize>> = {
        let mut next = 0;
        (0..d.m())
            .map(|r| {
                keep(r).then(|| {
                    next += 1;
                    next - 1
                })
            })
            .collect()
    };
    let m = index.iter().flatten().count();
    let mut a = attendant_problems::CscMatrix {
        nrows: m,
        ncols: d.n(),
        colptr: vec![0],
        rowval: Vec::new(),
        nzval: Vec::new(),
    };
    for c in 0..d.n() {
        for k in d.a.colptr[c]..d.a.colptr[c + 1] {
            if let Some(r) = index[d.a.rowval[k]] {
                a.rowval.push(r);
                a.nzval.push(d.a.nzval[k]);
            }
        }
        a.colptr.push(a.rowval.len());
    }
    let equalities = (0..d.m())
        .filter(|&r| keep(r) && d.row_is_equality(r))
        .count();
    QpData {
        p: d.p.clone(),
        q: d.q.clone(),
        a,
        b: (0..d.m()).filter(|&r| keep(r)).map(|r| d.b[r]).collect(),
        cones: vec![
            ConeBlock::Zero(equalities),
            ConeBlock::NonNeg(m - equalities),
        ],
        row_labels: (0..d.m())
            .filter(|&r| keep(r))
            .map(|r| d.row_labels[r])
            .collect(),
        var_labels: d.var_labels.clone(),
    }
}

/// The upper triangle of `[P + εI, Aᵀ; A, −I]` and the signs of its LDLᵀ pivots.
fn kkt(d: &QpData) -> (clarabel::algebra::CscMatrix<f64>, Vec<i8>) {
    let (n, m) = (d.n(), d.m());
    let mut cols: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n + m];
    for c in 0..n {
        for k in d.p.colptr[c]..d.p.colptr[c + 1] {
            let r = d.p.rowval[k];
            if r < c {
                cols[c].push((r, d.p.nzval[k]));
            }
        }
        cols[c].push((c, d.p.get(c, c) + 1e-8));
        for k in d.a.colptr[c]..d.a.colptr[c + 1] {
            cols[n + d.a.rowval[k]].push((c, d.a.nzval[k]));
        }
    }
    for r in 0..m {
        cols[n + r].push((n + r, -1.0));
    }
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for col in &mut cols {
        col.sort_by_key(|e| e.0);
        for &(r, v) in col.iter() {
            rowval.push(r);
            nzval.push(v);
        }
        colptr.push(rowval.len());
    }
    let signs = (0..n + m).map(|i| if i < n { 1 } else { -1 }).collect();
    (
        clarabel::algebra::CscMatrix::new(n + m, n + m, colptr, rowval, nzval),
        signs,
    )
}

fn factor(d: &QpData) -> QDLDLFactorisation<f64> {
    let (k, signs) = kkt(d);
    let opts = QDLDLSettingsBuilder::default()
        .Dsigns(signs)
        .build()
        .expect("settings");
    QDLDLFactorisation::new(&k, Some(opts)).expect("factorization")
}

/// Clarabel at the MPC's shipped settings (1e-6, no refinement; `ClarabelQp`, set up once) on each
/// QP, solved in turn (alternating, so that both see the same machine): iterations and the median
/// solve time, µs.
fn clarabel_solves(qps: &[&QpData], reps: usize) -> Vec<(u32, f64)> {
    let cfg = ClarabelConfig {
        tolerance: 1e-6,
        iterative_refinement: false,
        ..ClarabelConfig::default()
    };
    let mut solvers: Vec<ClarabelQp> = qps
        .iter()
        .map(|_| ClarabelQp::new(cfg).expect("settings"))
        .collect();
    let mut iterations = vec![0; qps.len()];
    let mut times = vec![Vec::with_capacity(reps); qps.len()];
    for rep in 0..=reps {
        for (k, s) in solvers.iter_mut().enumerate() {
            let t0 = std::time::Instant::now();
            let r = s.solve(qps[k]);
            // the first solve sets the solver up: not timed
            if rep > 0 {
                times[k].push(t0.elapsed().as_secs_f64() * 1e6);
            }
            iterations[k] = r.iterations;
        }
    }
    times
        .iter_mut()
        .zip(iterations)
        .map(|(t, it)| {
            t.sort_by(f64::total_cmp);
            (it, t[t.len() / 2])
        })
        .collect()
}

fn mpc_kkt(c: &mut Criterion) {
    let full = mpc_qp();
    let eq = (0..full.m()).filter(|&r| full.row_is_equality(r)).count();
    let n_st = full
        .row_labels
        .iter()
        .filter(|l| **l == full.row_labels[0])
        .count();
    // the MPC's inequality rows come stage by stage, the same count per stage, then the slacks'
    let per_stage = full
        .row_labels
        .iter()
        .skip(eq)
        .filter(|l| !l.starts_with("slack"))
        .count()
        / n_st;
    let stages = [0, 1, 2, 3, 5, 8, 12, 19];
    let variants = [
        ("full", full.clone()),
        ("dynamics_only", rows(&full, |r| full.row_is_equality(r))),
        (
            "rows_at_8_stages",
            rows(&full, |r| {
                r < eq || r >= eq + per_stage * n_st || stages.contains(&((r - eq) / per_stage))
            }),
        ),
    ];
    let with_rows: Vec<&QpData> = [&variants[0].1, &variants[2].1].into();
    let solves = clarabel_solves(&with_rows, 300);
    for (k, (it, us)) in [0, 2].iter().zip(&solves) {
        println!(
            "{}: Clarabel {it} iterations, median {us:.0} µs per solve (300 solves, alternating)",
            variants[*k].0
        );
    }
    let mut group = c.benchmark_group("mpc_kkt_refactor");
    for (name, d) in &variants {
        let mut f = factor(d);
        println!(
            "{name}: {} variables, {} rows, KKT {} (nnz {}), nnz(L) {}",
            d.n(),
            d.m(),
            d.n() + d.m(),
            f.nnzA(),
            f.nnzL()
        );
        group.bench_function(*name, |b| {
            b.iter(|| {
                f.refactor().expect("refactor");
                black_box(f.D[0])
            })
        });
        let mut rhs = vec![1.0; d.n() + d.m()];
        group.bench_function(format!("{name}_solve"), |b| {
            b.iter(|| {
                f.solve(&mut rhs);
                black_box(rhs[0])
            })
        });
    }
    group.finish();
}

criterion_group!(benches, mpc_kkt);
criterion_main!(benches);
