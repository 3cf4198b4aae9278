//! The shared QP test problems against OSQP (feature `osqp`), in-place updates, warm starts,
//! and the statuses for bad and infeasible data.
#![cfg(feature = "osqp")]
#![allow(missing_docs)]

use attendant_control::solver::{QpSolver, SolveStatus};
use attendant_control::solver_osqp::{OsqpConfig, OsqpQp};

/// No wall-clock limit a loaded machine could hit; tolerance tight enough to compare with the
/// hand-derived solutions (polishing makes active-set solutions exact).
fn unhurried() -> OsqpConfig {
    OsqpConfig {
        time_limit_s: 10.0,
        tolerance: 1e-9,
        ..OsqpConfig::default()
    }
}

fn problem(name: &str) -> attendant_problems::qp::QpData {
    attendant_problems::test_problems::all()
        .into_iter()
        .find(|p| p.name == name)
        .expect("problem")
        .qp
}

#[test]
fn osqp_solves_every_shared_problem() {
    for p in attendant_problems::test_problems::all() {
        let mut solver = OsqpQp::new(unhurried()).expect("solver");
        let r = solver.solve(&p.qp);
        assert_eq!(r.status, SolveStatus::Solved, "{}", p.name);
        let err = p.max_error(solver.solution());
        println!(
            "{}: |z − z*| = {err:.2e} in {} iterations",
            p.name, r.iterations
        );
        assert!(
            err < 1e-6,
            "{}: error {err} ({:?})",
            p.name,
            solver.solution()
        );
    }
}

#[test]
fn osqp_updated_in_place_and_warm_started_matches_a_fresh_solver() {
    let mut qp = problem("box_active");
    let mut warm = OsqpQp::new(unhurried()).expect("solver");
    let first = warm.solve(&qp);
    assert_eq!(first.status, SolveStatus::Solved);
    for k in 0..10 {
        let s = 1.0 + 0.1 * k as f64;
        qp.q[0] = -2.0 * s;
        qp.b[0] = 0.5 + 0.2 * k as f64;
        let updated = warm.solve(&qp);
        let mut fresh_solver = OsqpQp::new(unhurried()).expect("solver");
        let fresh = fresh_solver.solve(&qp);
        assert_eq!(updated.status, SolveStatus::Solved, "k {k}");
        assert_eq!(fresh.status, SolveStatus::Solved, "k {k}");
        let (zu, zf) = (warm.solution(), fresh_solver.solution());
        let diff = (0..qp.n())
            .map(|i| (zu[i] - zf[i]).abs())
            .fold(0.0, f64::max);
        println!("k {k}: |updated − fresh| = {diff:.2e}");
        assert!(diff < 1e-6, "k {k}: {zu:?} vs {zf:?}");
    }
    // the same data again: the warm start is the answer, so ADMM stops at once
    let again = warm.solve(&qp);
    let cold = OsqpQp::new(unhurried()).expect("solver").solve(&qp);
    assert!(
        again.iterations <= cold.iterations,
        "warm {} vs cold {} iterations",
        again.iterations,
        cold.iterations
    );
}

#[test]
fn a_changed_sparsity_pattern_sets_up_again_instead_of_panicking() {
    // the osqp crate asserts on a sparsity change in update_P/update_A; we must not get there
    let mut solver = OsqpQp::new(unhurried()).expect("solver");
    let a = problem("box_active");
    let b = problem("equality_and_bound");
    for qp in [&a, &b, &a] {
        let r = solver.solve(qp);
        assert_eq!(r.status, SolveStatus::Solved);
    }
}

#[test]
fn infeasible_and_bad_data_are_statuses_not_errors() {
    let mut qp = problem("box_active");
    // y ≤ −1 and −y ≤ −1 (y ≥ 1): empty
    qp.b = vec![-1.0, -1.0];
    let r = OsqpQp::new(unhurried()).expect("solver").solve(&qp);
    assert_eq!(r.status, SolveStatus::Infeasible);
    assert!(!r.status.usable());
    let mut nan = problem("box_active");
    nan.q[0] = f64::NAN;
    let r = OsqpQp::new(unhurried()).expect("solver").solve(&nan);
    assert_eq!(r.status, SolveStatus::BadData);
}

#[test]
fn invalid_settings_are_a_setup_error() {
    for cfg in [
        OsqpConfig {
            max_iter: 0,
            ..OsqpConfig::default()
        },
        OsqpConfig {
            tolerance: f64::NAN,
            ..OsqpConfig::default()
        },
        OsqpConfig {
            time_limit_s: -1.0,
            ..OsqpConfig::default()
        },
    ] {
        assert!(OsqpQp::new(cfg).is_err(), "{cfg:?}");
    }
}
