//! The shared QP test problems against Clarabel, including in-place updates of the data.
#![allow(missing_docs)]

use attendant_control::solver::{ClarabelConfig, ClarabelQp, QpSolver, SolveStatus};

#[test]
fn clarabel_solves_every_shared_problem() {
    for p in attendant_problems::test_problems::all() {
        let mut solver = ClarabelQp::new(unhurried()).expect("solver");
        let r = solver.solve(&p.qp);
        assert_eq!(r.status, SolveStatus::Solved, "{}", p.name);
        let err = p.max_error(solver.solution());
        assert!(
            err < 1e-7,
            "{}: error {err} ({:?})",
            p.name,
            solver.solution()
        );
    }
}

#[test]
fn clarabel_updated_in_place_matches_a_fresh_solver() {
    let all = attendant_problems::test_problems::all();
    let mut qp = all
        .iter()
        .find(|p| p.name == "box_active")
        .expect("problem")
        .qp
        .clone();
    let mut warm = ClarabelQp::new(unhurried()).expect("solver");
    let _ = warm.solve(&qp);
    for k in 0..10 {
        // new data, same sparsity
        let s = 1.0 + 0.1 * k as f64;
        qp.q[0] = -2.0 * s;
        qp.b[0] = 0.5 + 0.2 * k as f64;
        let updated = warm.solve(&qp);
        let mut fresh = ClarabelQp::new(unhurried()).expect("solver");
        let _ = fresh.solve(&qp);
        assert_eq!(updated.status, SolveStatus::Solved);
        for i in 0..2 {
            assert!(
                (warm.solution()[i] - fresh.solution()[i]).abs() < 1e-8,
                "k {k}: {:?} vs {:?}",
                warm.solution(),
                fresh.solution()
            );
        }
    }
}

/// Regression: clarabel 0.11.1's time limit accumulated over in-place solves (its timers run on
/// across calls), so after ~17 000 solves every solve returned `MaxTime`; on the robot the
/// controller would have fallen back after about 12 minutes. 30 000 solves with a 1 ms limit
/// (a solve takes a few µs) must not reach it, but for a scattered few on a loaded machine:
/// measured 4–8 scattered with the fix under load, 13 524 (from solve ~700 on) without.
#[test]
fn clarabel_time_limit_does_not_accumulate_over_in_place_solves() {
    let mut qp = attendant_problems::test_problems::all()
        .into_iter()
        .find(|p| p.name == "box_active")
        .expect("p")
        .qp;
    let mut s = ClarabelQp::new(ClarabelConfig {
        time_limit_s: 1e-3,
        ..ClarabelConfig::default()
    })
    .expect("solver");
    let mut limited = 0;
    for k in 0..30_000 {
        qp.q[0] = -2.0 - 1e-4 * (k % 100) as f64;
        if s.solve(&qp).status == SolveStatus::LimitReached {
            limited += 1;
            if limited <= 5 {
                println!("solve {k} reached the limit");
            }
        }
    }
    println!("{limited} of 30 000 solves reached the 1 ms limit");
    assert!(limited < 300, "{limited} solves hit the time limit");
}

#[test]
fn infeasible_problem_is_a_status_not_an_error() {
    let mut qp = attendant_problems::test_problems::all()
        .into_iter()
        .find(|p| p.name == "box_active")
        .expect("p")
        .qp;
    // y ≤ −1 and −y ≤ −1 (y ≥ 1): empty
    qp.b = vec![-1.0, -1.0];
    let r = ClarabelQp::new(unhurried()).expect("solver").solve(&qp);
    assert_eq!(r.status, SolveStatus::Infeasible);
    assert!(!r.status.usable());
}

/// Solver settings for tests: no wall-clock limit that a loaded machine could hit (the time
/// limit is a run-time safety net, not part of the answer).
fn unhurried() -> ClarabelConfig {
    ClarabelConfig {
        time_limit_s: 10.0,
        ..ClarabelConfig::default()
    }
}
