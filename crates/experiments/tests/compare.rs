//! The benchmark harness (`attendant compare`) on a quick subset: every row finite, the baseline
//! gives the same trajectory by its closed form and by Clarabel, the constrained formulation
//! keeps its own rows, the report round-trips through JSON, the runs are deterministic.
#![allow(missing_docs)]

use std::path::{Path, PathBuf};

use attendant_control::pushing::{FormulationKind, SolverKind};
use attendant_experiments::Scenario;
use attendant_experiments::compare::{
    self, Combination, CompareError, CompareOptions, CompareReport, CompareRow,
};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn scenario_dir() -> PathBuf {
    root().join("config/scenarios")
}

const BASELINE_CLOSED_FORM: Combination = Combination {
    formulation: FormulationKind::Baseline,
    solver: SolverKind::ClosedForm,
};
const BASELINE_CLARABEL: Combination = Combination {
    formulation: FormulationKind::Baseline,
    solver: SolverKind::Clarabel,
};
const CONSTRAINED_CLARABEL: Combination = Combination {
    formulation: FormulationKind::Constrained,
    solver: SolverKind::Clarabel,
};

/// The quick subset: the occupied steps (its constraints bind), the body pushes, the turn in
/// place and the 34.6 kg chair at top speed, 8 s each, with every combination of this build
/// but OSQP's (with `--features osqp` the MPC on OSQP alone takes ≈ 30 s here, 12 ms per tick
/// turning in place; the OSQP backend has its own tests in attendant-control).
fn quick_combinations() -> Vec<Combination> {
    compare::combinations()
        .into_iter()
        .filter(|c| c.solver != SolverKind::Osqp)
        .collect()
}

fn quick_report() -> CompareReport {
    let wanted = [
        "push_steps_occupied",
        "push_body_disturbance",
        "push_turn_in_place",
        "push_loaded_top_speed",
    ];
    let all = compare::load_scenarios(&scenario_dir()).expect("scenarios");
    let subset: Vec<Scenario> = all
        .into_iter()
        .filter(|s| wanted.contains(&s.file.name.as_str()))
        .collect();
    assert_eq!(
        subset.len(),
        wanted.len(),
        "every scenario of the subset is found"
    );
    let options = CompareOptions {
        quick: true,
        ..Default::default()
    };
    let mut last = 0;
    let report = compare::run(&subset, &quick_combinations(), options, |p| {
        assert!(p.steps_done >= last && p.steps_done <= p.steps_total);
        last = p.steps_done;
    })
    .expect("comparison runs");
    assert!(last > 0, "progress was reported");
    report
}

fn row<'a>(r: &'a CompareReport, scenario: &str, c: Combination) -> &'a CompareRow {
    r.rows
        .iter()
        .find(|x| x.scenario == scenario && x.combination == c)
        .expect("a row for every scenario and combination")
}

/// The figures of a row that describe the trajectory (everything but the solver's bookkeeping).
fn trajectory_figures(r: &CompareRow) -> Vec<(&'static str, f64)> {
    let mut v = vec![
        ("rms_forward_error_m_s", r.rms_forward_error_m_s),
        ("rms_yaw_error_rad_s", r.rms_yaw_error_rad_s),
        ("chair_accel_peak_m_s2", r.chair_accel_peak_m_s2),
        ("chair_accel_rms_m_s2", r.chair_accel_rms_m_s2),
        ("chair_jerk_peak_m_s3", r.chair_jerk_peak_m_s3),
        ("chair_jerk_rms_m_s3", r.chair_jerk_rms_m_s3),
        ("lean_commanded_peak_rad", r.lean_commanded_peak_rad),
        ("lean_achieved_peak_rad", r.lean_achieved_peak_rad),
        (
            "lean_rate_commanded_peak_rad_s",
            r.lean_rate_commanded_peak_rad_s,
        ),
        (
            "lean_rate_achieved_peak_rad_s",
            r.lean_rate_achieved_peak_rad_s,
        ),
    ];
    for (t90, overshoot, s) in [
        ("forward_t90_s", "forward_overshoot_pct", r.forward_step),
        ("yaw_t90_s", "yaw_overshoot_pct", r.yaw_step),
    ] {
        if let Some(s) = s {
            v.push((t90, s.t90_s.unwrap_or(-1.0)));
            v.push((overshoot, s.overshoot_pct));
        }
    }
    v
}

#[test]
fn the_harness_compares_formulations_on_the_same_scenarios() {
    let report = quick_report();
    assert_eq!(report.rows.len(), 4 * quick_combinations().len());
    for r in &report.rows {
        let what = format!("{} {}", r.scenario, r.combination.label());
        assert!(r.is_finite(), "{what}: non-finite figure in {r:?}");
        // the twin got the input the runner's controller got, and these solvers are
        // deterministic: the timed computation is the one that drove the plant
        assert_eq!(
            r.twin_mismatch_ticks, 0,
            "{what}: from {:?}",
            r.twin_first_mismatch_s
        );
        assert!(!r.fell, "{what}: fell");
        // 100 Hz pushing ticks over the 8 s window (the first tick at t = 1 ms)
        assert_eq!(r.ticks, 800, "{what}");
        assert!(
            (r.duration_s - compare::QUICK_DURATION_S).abs() < 1e-9,
            "{what}"
        );
        let by_status: u64 = r.failure_statuses.iter().map(|(_, n)| n).sum();
        assert_eq!(r.solver_failures, by_status, "{what}");
        assert!(r.solver_failures <= r.ticks, "{what}");
        assert!(r.solve_time_p50_s > 0.0 && r.solve_time_p50_s <= r.solve_time_p99_s);
        assert!(r.solve_time_p99_s <= r.solve_time_max_s);
        // the lean-rate bound of the combination's config holds for every formulation (the
        // controller's output envelope clamps each component to it)
        let sc =
            Scenario::load(&scenario_dir().join(format!("{}.toml", r.scenario))).expect("scenario");
        let cfg = compare::with_combination(&sc, r.combination)
            .expect("combination")
            .pushing
            .expect("pushing");
        let limit = cfg.tuning.lean_rate_limit_rad_s;
        assert!(r.lean_rate_commanded_peak_rad_s <= limit + 1e-9, "{what}");
        assert!(r.lean_rate_commanded_peak_rad_s > 0.0, "{what}");
    }

    // the same unconstrained problem by two solvers: the same closed loop, up to the solvers'
    // round-off, which every switch of the loop on a measured quantity (command lead limit,
    // grasp force limit, heading band, veer governor, heading hold's clamps) can move by a tick.
    // The RMS yaw error, a small figure (≈ 3e-3 rad/s) summed over every such tick, differs by
    // up to a few per cent: 0.1 for it in every scenario; an overshoot near zero is compared to
    // 0.01 points. The tick-by-tick agreement of the solvers themselves is
    // `the_baseline_solvers_agree_tick_by_tick`.
    for (sc, rel) in [
        ("push_steps_occupied", 1e-4),
        ("push_body_disturbance", 1e-4),
        ("push_turn_in_place", 1e-6),
        ("push_loaded_top_speed", 1e-3),
    ] {
        let a = trajectory_figures(row(&report, sc, BASELINE_CLOSED_FORM));
        let b = trajectory_figures(row(&report, sc, BASELINE_CLARABEL));
        assert_eq!(a.len(), b.len());
        let worst = a
            .iter()
            .zip(&b)
            .map(|((n, x), (_, y))| ((x - y).abs() / x.abs().max(y.abs()).max(1e-300), *n))
            .fold((0.0, ""), |m, v| if v.0 > m.0 { v } else { m });
        println!(
            "{sc}: closed form vs Clarabel, worst relative difference {:.1e} ({})",
            worst.0, worst.1
        );
        for ((name, x), (_, y)) in a.iter().zip(&b) {
            let rel = if *name == "rms_yaw_error_rad_s" {
                1e-1
            } else {
                rel
            };
            let floor = if name.ends_with("_overshoot_pct") {
                0.01
            } else {
                1e-12
            };
            assert!(
                (x - y).abs() <= rel * x.abs().max(y.abs()) + floor,
                "{sc}: {name} closed form {x} vs Clarabel {y}"
            );
        }
        let (a, b) = (
            row(&report, sc, BASELINE_CLOSED_FORM),
            row(&report, sc, BASELINE_CLARABEL),
        );
        assert_eq!(a.fell, b.fell);
        // the baseline has no constraint rows of its own, and its solves never fail
        for r in [a, b] {
            assert_eq!(r.solver_failures, 0);
            assert_eq!(r.violation_ticks, 0);
            assert_eq!(r.worst_margin, None);
            assert_eq!(r.worst_row, None);
        }
    }

    // the constrained formulation keeps every one of its rows, and they do bind (so that "no
    // violation" is not vacuous): on the occupied steps the chair-acceleration bound is reached
    let sc = Scenario::load(&scenario_dir().join("push_steps_occupied.toml")).expect("scenario");
    let (setup, _) = compare::record_inputs(&sc, 0.0, 1).expect("setup");
    let constrained = setup
        .for_combination(&sc, CONSTRAINED_CLARABEL)
        .expect("setup")
        .build()
        .expect("controller");
    let labels = &constrained.qp().row_labels;
    assert!(!labels.is_empty());
    for r in report
        .rows
        .iter()
        .filter(|r| r.combination == CONSTRAINED_CLARABEL)
    {
        let what = &r.scenario;
        assert_eq!(r.violation_ticks, 0, "{what}");
        let margin = r
            .worst_margin
            .expect("the constrained formulation has rows");
        assert!(margin >= -compare::VIOLATION_TOLERANCE, "{what}: {margin}");
        let label = r.worst_row.as_deref().expect("a labelled row");
        assert!(labels.contains(&label), "{what}: {label} not in {labels:?}");
    }
    let occ = row(&report, "push_steps_occupied", CONSTRAINED_CLARABEL);
    assert!(occ.bound_active_ticks > 10, "{occ:?}");
    // …and what the bounds buy on the occupied step: less overshoot and a gentler ride
    let base = row(&report, "push_steps_occupied", BASELINE_CLOSED_FORM);
    let overshoot = |r: &CompareRow| r.forward_step.expect("a forward step").overshoot_pct;
    assert!(overshoot(occ) < overshoot(base));
    assert!(occ.chair_accel_peak_m_s2 < base.chair_accel_peak_m_s2);
    assert!(occ.lean_commanded_peak_rad < base.lean_commanded_peak_rad);

    // JSON round trip
    let json = serde_json::to_string_pretty(&report).expect("serialize");
    let back: CompareReport = serde_json::from_str(&json).expect("deserialize");
    assert_eq!(back, report);

    // the table names every run; the plot is a PNG
    let table = compare::format_table(&report);
    let settings_lines = if report.setting_differences.is_empty() {
        0
    } else {
        1 + report.setting_differences.len()
    };
    assert_eq!(
        table.lines().count(),
        1 + report.rows.len() + 4 + settings_lines
    );
    // the settings the rows do not share are named, and only those
    for d in &report.setting_differences {
        assert!(table.contains(&format!("  {}: ", d.key)), "{}", d.key);
        let first = &d.values[0].1;
        assert!(d.values.iter().any(|(_, v)| v != first), "{d:?}");
    }
    for r in &report.rows {
        assert!(table.lines().any(|l| l.starts_with(&r.scenario)
            && l.contains(r.combination.formulation.name())
            && l.contains(r.combination.solver.name())));
    }
    let png = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("compare.png");
    compare::plot_report(&report, &png).expect("plot");
    let bytes = std::fs::read(&png).expect("png written");
    assert!(bytes.starts_with(b"\x89PNG"), "{} bytes", bytes.len());
}

#[test]
fn the_baseline_solvers_agree_tick_by_tick() {
    // the same 300 recorded inputs (empty chair, around the step at 1 s) through both solvers:
    // the same lean to round-off. In the closed loop of this chair the differences grow (from
    // 1e-18 rad at the start to 1e-6 rad at 4.3 s, measured), so the closed-loop comparison
    // above uses the other scenarios.
    let sc = Scenario::load(&scenario_dir().join("push_steps_empty.toml")).expect("scenario");
    let (setup, inputs) = compare::record_inputs(&sc, 0.9, 300).expect("recorded");
    assert_eq!(inputs.len(), 300);
    let mut a = setup
        .for_combination(&sc, BASELINE_CLOSED_FORM)
        .expect("setup")
        .build()
        .expect("closed form");
    let mut b = setup
        .for_combination(&sc, BASELINE_CLARABEL)
        .expect("setup")
        .build()
        .expect("clarabel");
    let mut largest_lean = 0.0_f64;
    for (k, input) in inputs.iter().enumerate() {
        let (x, y) = (a.step(input, setup.dt_s()), b.step(input, setup.dt_s()));
        assert!(
            x.solve_status.usable() && y.solve_status.usable(),
            "tick {k}"
        );
        for j in 0..2 {
            let (p, q) = (x.decision.lean_rad[j], y.decision.lean_rad[j]);
            assert!((p - q).abs() < 1e-9, "tick {k}: lean[{j}] {p} vs {q}");
            largest_lean = largest_lean.max(p.abs());
        }
    }
    assert!(largest_lean > 1e-3, "the recorded window moves the chair");
}

#[test]
fn runs_are_deterministic_but_for_the_solve_times() {
    let sc = Scenario::load(&scenario_dir().join("push_turn_in_place.toml")).expect("scenario");
    let sc = compare::quick(&sc);
    let mut rows: Vec<CompareRow> = (0..2)
        .map(|_| {
            compare::run_case(&sc, CONSTRAINED_CLARABEL, CompareOptions::default(), |_| {})
                .expect("run")
        })
        .collect();
    for r in &mut rows {
        r.solve_time_p50_s = 0.0;
        r.solve_time_p99_s = 0.0;
        r.solve_time_max_s = 0.0;
    }
    assert_eq!(rows[0], rows[1]);
}

#[test]
fn scenarios_are_selected_by_their_pushing_controller() {
    let all = compare::load_scenarios(&scenario_dir()).expect("scenarios");
    let names: Vec<&str> = all.iter().map(|s| s.file.name.as_str()).collect();
    for n in [
        "push_steps_empty",
        "push_steps_occupied",
        "push_loaded_top_speed",
        "push_turn_in_place",
        "push_load_change",
        "push_body_disturbance",
        "push_step_occupied",
    ] {
        assert!(names.contains(&n), "{n} missing from {names:?}");
    }
    // scenarios without a pushing controller are not compared
    for n in ["hold_wheelchair", "disturbed_hold", "balance_alone"] {
        assert!(!names.contains(&n), "{n} selected");
    }
    assert!(all.iter().all(|s| s.pushing.is_some()));
    // a directory with none is an error, not an empty table
    let empty = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("compare-empty");
    std::fs::create_dir_all(&empty).expect("dir");
    assert!(matches!(
        compare::load_scenarios(&empty),
        Err(CompareError::NoScenarios { .. })
    ));
    assert!(matches!(
        compare::load_scenarios(&empty.join("absent")),
        Err(CompareError::ListDir { .. })
    ));
}

#[test]
fn combinations_cover_every_formulation_and_skip_inexact_solvers() {
    let c = compare::combinations();
    for f in FormulationKind::ALL {
        assert!(c.iter().any(|x| x.formulation == f), "{f:?}");
    }
    for x in &c {
        assert!(x.formulation.solved_exactly_by(x.solver), "{x:?}");
        assert!(SolverKind::AVAILABLE.contains(&x.solver));
    }
    assert!(c.contains(&BASELINE_CLOSED_FORM));
    assert!(c.contains(&BASELINE_CLARABEL));
    assert!(c.contains(&CONSTRAINED_CLARABEL));
    assert!(!c.contains(&Combination {
        formulation: FormulationKind::Constrained,
        solver: SolverKind::ClosedForm,
    }));
}

#[test]
fn a_bad_filter_cut_off_is_an_error() {
    let sc = Scenario::load(&scenario_dir().join("push_turn_in_place.toml")).expect("scenario");
    for hz in [0.0, -1.0, f64::NAN, 500.0, 1e6] {
        let options = CompareOptions {
            motion_filter_cutoff_hz: hz,
            ..Default::default()
        };
        assert!(
            matches!(
                compare::run(
                    std::slice::from_ref(&sc),
                    &[BASELINE_CLOSED_FORM],
                    options,
                    |_| {}
                ),
                Err(CompareError::InvalidOption { .. })
            ),
            "{hz}"
        );
    }
    // a scenario without a pushing controller is refused, not run
    let hold = Scenario::load(&scenario_dir().join("hold_wheelchair.toml")).expect("scenario");
    assert!(matches!(
        compare::run_case(
            &hold,
            BASELINE_CLOSED_FORM,
            CompareOptions::default(),
            |_| {}
        ),
        Err(CompareError::NotPushing { .. })
    ));
}

#[test]
fn the_filter_passes_slow_signals_and_the_derivative_is_exact_on_lines() {
    // a 0.5 Hz sine through the 5 Hz zero-phase filter: gain ≈ 1, no lag
    let fs = 1000.0;
    let x: Vec<f64> = (0..4000)
        .map(|i| (2.0 * std::f64::consts::PI * 0.5 * i as f64 / fs).sin())
        .collect();
    let y = compare::zero_phase_low_pass(&x, 5.0, fs);
    for i in 500..3500 {
        assert!((x[i] - y[i]).abs() < 1e-3, "{i}: {} vs {}", x[i], y[i]);
    }
    // a 50 Hz sine is removed (4th-order magnitude at 10× the cut-off: 1e-4)
    let z: Vec<f64> = (0..4000)
        .map(|i| (2.0 * std::f64::consts::PI * 50.0 * i as f64 / fs).sin())
        .collect();
    let w = compare::zero_phase_low_pass(&z, 5.0, fs);
    assert!(w[500..3500].iter().all(|v| v.abs() < 1e-3));
    let line: Vec<f64> = (0..10).map(|i| 3.0 * i as f64 * 0.01).collect();
    assert!(
        compare::derivative(&line, 0.01)
            .iter()
            .all(|d| (d - 3.0).abs() < 1e-9)
    );
}

#[test]
fn each_formulation_runs_with_its_own_pushing_config() {
    // the scenario names the constrained config; every combination gets its formulation's own
    // file (if the repository has one) with the solver replaced and no wall-clock limits
    let sc = Scenario::load(&scenario_dir().join("push_steps_occupied.toml")).expect("scenario");
    for c in compare::combinations() {
        let run = compare::with_combination(&sc, c).expect("combination");
        let cfg = run.pushing.expect("pushing");
        assert_eq!((cfg.formulation, cfg.solver), (c.formulation, c.solver));
        assert!(cfg.clarabel.time_limit_s.is_infinite(), "{}", c.label());
        assert_eq!(cfg.osqp.time_limit_s, compare::OSQP_TIME_LIMIT_S);
        // the plant and the command are the scenario's
        assert_eq!(run.file.command, sc.file.command);
        assert_eq!(run.file.seed, sc.file.seed);
        let path = root().join(compare::formulation_config_path(c.formulation));
        if path.is_file() {
            let mut own =
                attendant_experiments::scenario::load_pushing_config(&root(), &path).expect("cfg");
            own.solver = c.solver;
            own.clarabel.time_limit_s = f64::INFINITY;
            own.osqp.time_limit_s = compare::OSQP_TIME_LIMIT_S;
            assert_eq!(cfg, own, "{}", path.display());
        }
    }
}

/// `compare` names every setting the formulations' configs do not share — the standoff and the
/// lean-rate bound the MPC is tuned with, the additions the paper's row leaves out — and none
/// they share (the lean and force limits, the β limit).
#[test]
fn setting_differences_name_what_the_formulations_do_not_share() {
    let sc = Scenario::load(&scenario_dir().join("push_steps_occupied.toml")).expect("scenario");
    let mut configs = Vec::new();
    for c in compare::combinations() {
        if configs.iter().any(|(f, _)| *f == c.formulation) {
            continue;
        }
        let cfg = compare::with_combination(&sc, c)
            .expect("combination")
            .pushing
            .expect("pushing");
        configs.push((c.formulation, cfg));
    }
    let diffs = compare::setting_differences(&configs);
    let get = |key: &str| diffs.iter().find(|d| d.key == key);
    let value = |key: &str, f: &str| {
        get(key)
            .and_then(|d| d.values.iter().find(|(n, _)| n == f))
            .map(|(_, v)| v.clone())
    };
    for d in &diffs {
        println!("{}: {:?}", d.key, d.values);
    }
    assert_eq!(
        value("standoff_axle_m", "baseline").as_deref(),
        Some("0.44")
    );
    assert_eq!(value("standoff_axle_m", "mpc").as_deref(), Some("0.46"));
    assert_eq!(
        value("tuning.lean_rate_limit_rad_s", "mpc").as_deref(),
        Some("0.2")
    );
    assert_eq!(
        value("heading_hold.gain_per_s", "paper").as_deref(),
        Some("—")
    );
    for shared in [
        "tuning.lean_limit_rad",
        "tuning.arm_force_limit_n",
        "steering.beta_limit_deg",
        "rate_hz",
        "solver",
    ] {
        assert!(
            get(shared).is_none(),
            "{shared} is shared or the combination's"
        );
    }
}
