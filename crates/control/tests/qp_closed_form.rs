//! The shared QP test problems (attendant_problems::test_problems) against the closed form.
#![allow(missing_docs)]

use attendant_control::solver::{ClosedForm, QpSolver, SolveStatus};

#[test]
fn closed_form_solves_every_problem_whose_unconstrained_optimum_is_feasible() {
    let mut solver = ClosedForm::default();
    let mut checked = 0;
    for p in attendant_problems::test_problems::all() {
        let r = solver.solve(&p.qp);
        if p.qp
            .cones
            .iter()
            .any(|c| matches!(c, attendant_problems::ConeBlock::Zero(k) if *k > 0))
        {
            // equality constraints are outside the closed form: it must say so, not guess
            assert_eq!(r.status, SolveStatus::NumericalError, "{}", p.name);
            continue;
        }
        assert_eq!(r.status, SolveStatus::Solved, "{}", p.name);
        let err = p.max_error(solver.solution());
        if p.unconstrained_optimum_is_feasible {
            assert!(err < 1e-12, "{}: error {err}", p.name);
            checked += 1;
        } else {
            // the closed form ignores inequalities: its answer must then violate a row
            let w = p.qp.worst_row(solver.solution()).expect("has rows");
            assert!(w.amount > 1e-6, "{}: {w:?}", p.name);
        }
    }
    assert!(checked >= 2);
}

#[test]
fn closed_form_rejects_non_finite_and_indefinite_data() {
    let mut p = attendant_problems::test_problems::all().remove(0).qp;
    p.q[0] = f64::NAN;
    assert_eq!(ClosedForm::default().solve(&p).status, SolveStatus::BadData);
    p.q[0] = 1.0;
    p.p.set(0, 0, -1.0);
    assert_eq!(
        ClosedForm::default().solve(&p).status,
        SolveStatus::NumericalError
    );
}
