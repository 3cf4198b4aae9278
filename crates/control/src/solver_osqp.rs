//! OSQP backend (feature `osqp`): the same [`QpData`] solved by ADMM through the `osqp` crate
//! (0.6.x, which builds the bundled C library with cmake and needs no network).
//!
//! The conic form `Az + s = b, s ∈ K` maps onto OSQP's `l ≤ Az ≤ u`: a zero-cone row is
//! `l = u = b`, a non-negative row is `−∞ < Az ≤ b`. Set up once from the first data; every
//! later call with the same sparsity updates P, q, A and the bounds in place (the bound buffers
//! are allocated at setup, so a tick allocates nothing on our side) and warm-starts from the
//! previous solution. The `osqp` crate asserts on a sparsity change; we compare the pattern
//! first and set up again instead, so no input reaches that panic.

use std::borrow::Cow;

pub use crate::solver::OsqpConfig;
use crate::solver::{QpSolver, SolveResult, SolveStatus, SolverError};
use attendant_problems::qp::{ConeBlock, QpData};

/// A bound OSQP treats as infinite (its `OSQP_INFTY` is 1e30).
const OSQP_INFINITY: f64 = 1e30;

/// The sparsity pattern a set-up solver was built for.
#[derive(Debug, Clone, Default, PartialEq)]
struct Pattern {
    n: usize,
    m: usize,
    p_colptr: Vec<usize>,
    p_rowval: Vec<usize>,
    a_colptr: Vec<usize>,
    a_rowval: Vec<usize>,
    cones: Vec<ConeBlock>,
}

impl Pattern {
    fn matches(&self, d: &QpData) -> bool {
        self.n == d.n()
            && self.m == d.m()
            && self.p_colptr == d.p.colptr
            && self.p_rowval == d.p.rowval
            && self.a_colptr == d.a.colptr
            && self.a_rowval == d.a.rowval
            && self.cones == d.cones
    }
}

/// OSQP, set up on the first call and updated in place afterwards, warm-started.
pub struct OsqpQp {
    cfg: OsqpConfig,
    problem: Option<osqp::Problem>,
    pattern: Pattern,
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// The last solution (allocated at setup).
    x: Vec<f64>,
}

impl std::fmt::Debug for OsqpQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OsqpQp")
            .field("cfg", &self.cfg)
            .field("set_up", &self.problem.is_some())
            .finish()
    }
}

fn borrowed(m: &attendant_problems::CscMatrix) -> osqp::CscMatrix<'_> {
    osqp::CscMatrix {
        nrows: m.nrows,
        ncols: m.ncols,
        indptr: Cow::Borrowed(&m.colptr),
        indices: Cow::Borrowed(&m.rowval),
        data: Cow::Borrowed(&m.nzval),
    }
}

/// Fills `l ≤ Az ≤ u` from `b` and the cones; false if the cones do not cover the rows.
fn fill_bounds(d: &QpData, lower: &mut [f64], upper: &mut [f64]) -> bool {
    let mut row = 0;
    for c in &d.cones {
        let (k, equality) = match *c {
            ConeBlock::Zero(k) => (k, true),
            ConeBlock::NonNeg(k) => (k, false),
        };
        if row + k > d.b.len() || row + k > lower.len() {
            return false;
        }
        for r in row..row + k {
            upper[r] = d.b[r];
            lower[r] = if equality { d.b[r] } else { -OSQP_INFINITY };
        }
        row += k;
    }
    row == d.b.len() && row == lower.len()
}

impl OsqpQp {
    /// A solver that sets itself up from the first problem it sees.
    pub fn new(cfg: OsqpConfig) -> Result<Self, SolverError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            problem: None,
            pattern: Pattern::default(),
            lower: Vec::new(),
            upper: Vec::new(),
            x: Vec::new(),
        })
    }

    fn settings(&self) -> osqp::Settings {
        osqp::Settings::default()
            .verbose(false)
            .max_iter(self.cfg.max_iter)
            .time_limit(Some(std::time::Duration::from_secs_f64(
                self.cfg.time_limit_s,
            )))
            .eps_abs(self.cfg.tolerance)
            .eps_rel(self.cfg.tolerance)
            .polish(self.cfg.polish)
            .warm_start(true)
            // a fixed rho-update interval: OSQP's automatic one is a fraction of the measured
            // setup time, which made two runs of the same inputs differ (found by the
            // benchmark harness's twin check; determinism check in tests/mpc_formulation.rs)
            .adaptive_rho_interval(Some(25))
    }

    /// Builds the solver (allocates; done once per sparsity pattern).
    pub fn setup(&mut self, data: &QpData) -> Result<(), SolverError> {
        data.check().map_err(SolverError::Setup)?;
        self.x = vec![0.0; data.n()];
        self.lower = vec![0.0; data.m()];
        self.upper = vec![0.0; data.m()];
        if !fill_bounds(data, &mut self.lower, &mut self.upper) {
            return Err(SolverError::Setup(
                "cones do not cover the rows of A".into(),
            ));
        }
        self.problem = None;
        let problem = osqp::Problem::new(
            borrowed(&data.p),
            &data.q,
            borrowed(&data.a),
            &self.lower,
            &self.upper,
            &self.settings(),
        )
        .map_err(|e| SolverError::Setup(format!("OSQP setup: {e:?}")))?;
        self.pattern = Pattern {
            n: data.n(),
            m: data.m(),
            p_colptr: data.p.colptr.clone(),
            p_rowval: data.p.rowval.clone(),
            a_colptr: data.a.colptr.clone(),
            a_rowval: data.a.rowval.clone(),
            cones: data.cones.clone(),
        };
        self.problem = Some(problem);
        Ok(())
    }
}

impl QpSolver for OsqpQp {
    fn name(&self) -> &'static str {
        "osqp"
    }

    fn solve(&mut self, data: &QpData) -> SolveResult {
        let mut out = SolveResult {
            status: SolveStatus::BadData,
            ..Default::default()
        };
        if !data.is_finite() {
            return out;
        }
        if self.problem.is_none() || !self.pattern.matches(data) {
            if self.setup(data).is_err() {
                out.status = SolveStatus::NumericalError;
                return out;
            }
        } else {
            if !fill_bounds(data, &mut self.lower, &mut self.upper) {
                out.status = SolveStatus::NumericalError;
                return out;
            }
            if let Some(p) = self.problem.as_mut() {
                // same pattern (checked above): the crate's sparsity assertion cannot fire
                p.update_P_A(borrowed(&data.p), borrowed(&data.a));
                p.update_lin_cost(&data.q);
                p.update_bounds(&self.lower, &self.upper);
            }
        }
        let Some(p) = self.problem.as_mut() else {
            out.status = SolveStatus::NumericalError;
            return out;
        };
        let status = p.solve();
        out.iterations = status.iter();
        use osqp::Status as S;
        out.status = match status {
            S::Solved(_) => SolveStatus::Solved,
            S::SolvedInaccurate(_) => SolveStatus::AlmostSolved,
            S::MaxIterationsReached(_) | S::TimeLimitReached(_) => SolveStatus::LimitReached,
            S::PrimalInfeasible(_)
            | S::PrimalInfeasibleInaccurate(_)
            | S::DualInfeasible(_)
            | S::DualInfeasibleInaccurate(_) => SolveStatus::Infeasible,
            _ => SolveStatus::NumericalError,
        };
        match status.x() {
            Some(x) if x.len() == self.x.len() => self.x.copy_from_slice(x),
            // infeasible or failed: no primal solution, the status says why
            _ if !out.status.usable() => {}
            _ => out.status = SolveStatus::NumericalError,
        }
        if out.status.usable() && self.x.iter().any(|v| !v.is_finite()) {
            out.status = SolveStatus::NumericalError;
        }
        out
    }

    fn solution(&self) -> &[f64] {
        &self.x
    }
}
