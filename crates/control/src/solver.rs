//! QP solvers behind one interface: the closed form (unconstrained optimum, Eq. 20) and
//! Clarabel, set up once from the first data and updated in place every tick.
//! "The QP has no good answer" is a [`SolveStatus`], never an `Err`.

use attendant_problems::qp::{ConeBlock, QpData};
use serde::{Deserialize, Serialize};

/// Largest problem the closed form handles (it factorizes on the stack; the MPC's larger
/// problems go to Clarabel or OSQP).
pub const CLOSED_FORM_MAX_VARS: usize = 8;

/// Outcome of a solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum SolveStatus {
    /// Optimal to the solver's tolerance.
    #[default]
    Solved,
    /// Solved to reduced accuracy.
    AlmostSolved,
    /// The constraints cannot all hold.
    Infeasible,
    /// Iteration or time limit reached.
    LimitReached,
    /// Numerical trouble (e.g. P not positive definite for the closed form).
    NumericalError,
    /// The data contained non-finite values.
    BadData,
}

impl SolveStatus {
    /// Whether the solution may be used.
    pub fn usable(self) -> bool {
        matches!(self, SolveStatus::Solved | SolveStatus::AlmostSolved)
    }
}

/// The outcome of a solve; the solution vector itself is [`QpSolver::solution`].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SolveResult {
    /// Status.
    pub status: SolveStatus,
    /// Iterations used (0 for the closed form).
    pub iterations: u32,
}

/// Errors only at setup (dimensions, settings) — never per tick.
#[derive(Debug, thiserror::Error)]
pub enum SolverError {
    /// The problem does not fit this solver.
    #[error("solver setup: {0}")]
    Setup(String),
}

/// A QP solver.
pub trait QpSolver {
    /// Name (`closed_form`, `clarabel`).
    fn name(&self) -> &'static str;
    /// Solves the problem in `data` (same sparsity on every call after the first).
    fn solve(&mut self, data: &QpData) -> SolveResult;
    /// The last solve's solution, `n` entries (empty before the first solve; meaningful only
    /// when that solve's status is usable).
    fn solution(&self) -> &[f64];
}

/// The closed form: the unconstrained minimizer `z = −P⁻¹ q` (Eq. 20 for the baseline), by a
/// dense Cholesky factorization on the stack. Inequality rows are ignored — it is exact only
/// when none is active (the caller checks with `QpData::worst_row`).
#[derive(Debug, Clone, Default)]
pub struct ClosedForm {
    z: [f64; CLOSED_FORM_MAX_VARS],
    n: usize,
}

impl QpSolver for ClosedForm {
    fn name(&self) -> &'static str {
        "closed_form"
    }

    fn solve(&mut self, data: &QpData) -> SolveResult {
        let n = data.n();
        self.n = 0;
        let mut out = SolveResult::default();
        if n > CLOSED_FORM_MAX_VARS
            || data
                .cones
                .iter()
                .any(|c| matches!(c, ConeBlock::Zero(k) if *k > 0))
        {
            out.status = SolveStatus::NumericalError;
            return out;
        }
        let mut p = [[0.0; CLOSED_FORM_MAX_VARS]; CLOSED_FORM_MAX_VARS];
        for c in 0..n {
            for k in data.p.colptr[c]..data.p.colptr[c + 1] {
                let r = data.p.rowval[k];
                p[r][c] = data.p.nzval[k];
                p[c][r] = data.p.nzval[k];
            }
        }
        if p.iter().flatten().chain(&data.q).any(|v| !v.is_finite()) {
            out.status = SolveStatus::BadData;
            return out;
        }
        // Cholesky P = L Lᵀ
        let mut l = [[0.0; CLOSED_FORM_MAX_VARS]; CLOSED_FORM_MAX_VARS];
        for i in 0..n {
            for j in 0..=i {
                let mut s = p[i][j];
                for k in 0..j {
                    s -= l[i][k] * l[j][k];
                }
                if i == j {
                    if s <= 0.0 {
                        out.status = SolveStatus::NumericalError;
                        return out;
                    }
                    l[i][i] = s.sqrt();
                } else {
                    l[i][j] = s / l[j][j];
                }
            }
        }
        // L y = −q, Lᵀ z = y
        let mut y = [0.0; CLOSED_FORM_MAX_VARS];
        let z = &mut self.z;
        for i in 0..n {
            let mut s = -data.q[i];
            for k in 0..i {
                s -= l[i][k] * y[k];
            }
            y[i] = s / l[i][i];
        }
        for i in (0..n).rev() {
            let mut s = y[i];
            for k in i + 1..n {
                s -= l[k][i] * z[k];
            }
            z[i] = s / l[i][i];
        }
        self.n = n;
        out.status = SolveStatus::Solved;
        out
    }

    fn solution(&self) -> &[f64] {
        &self.z[..self.n]
    }
}

/// Clarabel settings we expose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClarabelConfig {
    /// Iteration limit.
    pub max_iter: u32,
    /// Time limit per solve, s (Clarabel reads the clock for it; our code does not).
    pub time_limit_s: f64,
    /// Feasibility and gap tolerance (Clarabel's `tol_feas`, `tol_gap_abs`, `tol_gap_rel`).
    pub tolerance: f64,
    /// Iterative refinement of each KKT solve (Clarabel's default, on). Off roughly halves the
    /// MPC's solve time at a 1e-6 tolerance (measured: docs/mpc.md); the status still says
    /// whether the tolerance was met.
    #[serde(default = "refinement_default")]
    pub iterative_refinement: bool,
}

fn refinement_default() -> bool {
    true
}

impl Default for ClarabelConfig {
    fn default() -> Self {
        Self {
            max_iter: 50,
            time_limit_s: 0.005,
            tolerance: 1e-9,
            iterative_refinement: true,
        }
    }
}

/// OSQP settings we expose (used with the `osqp` feature; parsed either way so that one
/// config file serves both builds).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OsqpConfig {
    /// ADMM iteration limit (typical 100–4000).
    pub max_iter: u32,
    /// Time limit per solve, s (OSQP reads the clock for it; our code does not).
    pub time_limit_s: f64,
    /// Absolute and relative convergence tolerance (OSQP's `eps_abs`, `eps_rel`; typical
    /// 1e-3 … 1e-8).
    pub tolerance: f64,
    /// Polish the ADMM solution by solving the active-set system (more accurate, slower).
    pub polish: bool,
}

impl Default for OsqpConfig {
    fn default() -> Self {
        Self {
            max_iter: 4000,
            time_limit_s: 0.005,
            tolerance: 1e-7,
            polish: true,
        }
    }
}

impl OsqpConfig {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), SolverError> {
        if !(self.max_iter > 0
            && self.time_limit_s.is_finite()
            && self.time_limit_s > 0.0
            && self.tolerance.is_finite()
            && self.tolerance > 0.0
            && self.tolerance < 1e-2)
        {
            return Err(SolverError::Setup(format!(
                "invalid OSQP settings {self:?}"
            )));
        }
        Ok(())
    }
}

/// Clarabel, set up on the first call and updated in place (`update_P/q/A/b`) afterwards.
/// Presolve, zero dropping and chordal decomposition are off so that updates are allowed.
pub struct ClarabelQp {
    cfg: ClarabelConfig,
    solver: Option<clarabel::solver::DefaultSolver<f64>>,
    shape: (usize, usize, usize, usize),
}

impl std::fmt::Debug for ClarabelQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClarabelQp")
            .field("cfg", &self.cfg)
            .field("set_up", &self.solver.is_some())
            .finish()
    }
}

fn csc(m: &attendant_problems::CscMatrix) -> clarabel::algebra::CscMatrix<f64> {
    clarabel::algebra::CscMatrix::new(
        m.nrows,
        m.ncols,
        m.colptr.clone(),
        m.rowval.clone(),
        m.nzval.clone(),
    )
}

impl ClarabelQp {
    /// A solver that sets itself up from the first problem it sees.
    pub fn new(cfg: ClarabelConfig) -> Result<Self, SolverError> {
        if !(cfg.max_iter > 0
            && cfg.time_limit_s > 0.0
            && cfg.tolerance > 0.0
            && cfg.tolerance < 1e-3)
        {
            return Err(SolverError::Setup(format!(
                "invalid Clarabel settings {cfg:?}"
            )));
        }
        Ok(Self {
            cfg,
            solver: None,
            shape: (0, 0, 0, 0),
        })
    }

    fn settings(&self) -> clarabel::solver::DefaultSettings<f64> {
        clarabel::solver::DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .max_iter(self.cfg.max_iter)
            .time_limit(self.cfg.time_limit_s)
            .tol_feas(self.cfg.tolerance)
            .tol_gap_abs(self.cfg.tolerance)
            .tol_gap_rel(self.cfg.tolerance)
            .iterative_refinement_enable(self.cfg.iterative_refinement)
            .build()
            .unwrap_or_default()
    }

    /// Builds the solver (allocates; done once).
    pub fn setup(&mut self, data: &QpData) -> Result<(), SolverError> {
        data.check().map_err(SolverError::Setup)?;
        let cones: Vec<clarabel::solver::SupportedConeT<f64>> = data
            .cones
            .iter()
            .map(|c| match *c {
                ConeBlock::Zero(k) => clarabel::solver::ZeroConeT(k),
                ConeBlock::NonNeg(k) => clarabel::solver::NonnegativeConeT(k),
            })
            .collect();
        let solver = clarabel::solver::DefaultSolver::new(
            &csc(&data.p),
            &data.q,
            &csc(&data.a),
            &data.b,
            &cones,
            self.settings(),
        )
        .map_err(|e| SolverError::Setup(e.to_string()))?;
        self.shape = (data.n(), data.m(), data.p.nzval.len(), data.a.nzval.len());
        self.solver = Some(solver);
        Ok(())
    }
}

impl QpSolver for ClarabelQp {
    fn name(&self) -> &'static str {
        "clarabel"
    }

    fn solve(&mut self, data: &QpData) -> SolveResult {
        let mut out = SolveResult {
            status: SolveStatus::BadData,
            ..Default::default()
        };
        if !data.is_finite() {
            return out;
        }
        let shape = (data.n(), data.m(), data.p.nzval.len(), data.a.nzval.len());
        if self.solver.is_none() || shape != self.shape {
            if self.setup(data).is_err() {
                out.status = SolveStatus::NumericalError;
                return out;
            }
        } else if let Some(s) = self.solver.as_mut() {
            let updated = s
                .update_P(&data.p.nzval)
                .and_then(|_| s.update_q(&data.q))
                .and_then(|_| s.update_A(&data.a.nzval))
                .and_then(|_| s.update_b(&data.b));
            if updated.is_err() {
                out.status = SolveStatus::NumericalError;
                return out;
            }
        }
        let Some(s) = self.solver.as_mut() else {
            out.status = SolveStatus::NumericalError;
            return out;
        };
        use clarabel::solver::IPSolver;
        // clarabel 0.11.1 compares its time limit with the sum of its root timers, and resets
        // only "solve" per call: "post-process" runs on across in-place solves (169 µs after
        // 3000 solves of a 2-variable QP) and every solve hit the limit after minutes at 100 Hz
        // (found by the benchmark harness, docs/benchmark.md); "setup" would count the one-off
        // setup in every solve. Resetting those two keeps the limit per solve, allocation-free
        // (regression test `clarabel_time_limit_does_not_accumulate_over_in_place_solves`).
        if let Some(t) = s.timers.as_mut() {
            t.reset_timer("post-process");
            t.reset_timer("setup");
        }
        s.solve();
        use clarabel::solver::SolverStatus as C;
        out.status = match s.solution.status {
            C::Solved => SolveStatus::Solved,
            C::AlmostSolved => SolveStatus::AlmostSolved,
            C::PrimalInfeasible
            | C::AlmostPrimalInfeasible
            | C::DualInfeasible
            | C::AlmostDualInfeasible => SolveStatus::Infeasible,
            C::MaxIterations | C::MaxTime => SolveStatus::LimitReached,
            _ => SolveStatus::NumericalError,
        };
        out.iterations = s.solution.iterations;
        if s.solution.x.iter().any(|v| !v.is_finite()) {
            out.status = SolveStatus::NumericalError;
        }
        out
    }

    fn solution(&self) -> &[f64] {
        self.solver.as_ref().map_or(&[], |s| &s.solution.x)
    }
}
