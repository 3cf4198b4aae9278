//! The suite's machinery as `attendant suite` runs it: seed ranges, the wide draws (what they
//! cover, reproducibly), and a small development-range sample through the same `run_suite`.
#![allow(missing_docs)]

use std::path::Path;

use attendant_experiments::Runner;
use attendant_experiments::paper::Variant;
use attendant_experiments::scenario::Scenario;
use attendant_experiments::suite::{
    DEV_SEEDS, Draws, HELD_OUT_SEEDS, SeedRange, SuiteOptions, Tolerances, draw_wide, run_suite,
};
use attendant_sim::Disturbance;

fn template() -> Scenario {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    Scenario::load(&root.join(attendant_experiments::suite::TEMPLATE)).expect("template")
}

#[test]
fn seed_ranges_parse_inclusive_half_open_named_and_single() {
    let p = |s: &str| s.parse::<SeedRange>();
    assert_eq!(p("dev"), Ok(DEV_SEEDS));
    assert_eq!(p("held-out"), Ok(HELD_OUT_SEEDS));
    assert_eq!(HELD_OUT_SEEDS.len(), 1000);
    assert_eq!(DEV_SEEDS.len(), 1000);
    // the two ranges do not overlap
    const { assert!(DEV_SEEDS.last < HELD_OUT_SEEDS.first) };
    assert_eq!(p("5..=9").map(|r| r.len()), Ok(5));
    assert_eq!(p("5..9").map(|r| r.len()), Ok(4));
    assert_eq!(p("1_000_001..=1_000_010").map(|r| r.first), Ok(1_000_001));
    assert_eq!(p("7"), Ok(SeedRange { first: 7, last: 7 }));
    for bad in ["9..5", "5..5", "x", "0..0", "-3..4", ""] {
        assert!(p(bad).is_err(), "accepted `{bad}`");
    }
}

#[test]
fn wide_draws_cover_loads_floors_events_and_commands_beyond_the_envelope() {
    let template = template();
    let (mut masses, mut events) = (Vec::new(), [0_u32; 4]);
    let (mut limited, mut scales) = (0, Vec::new());
    for seed in 1..=120 {
        let case = draw_wide(&template, Variant::ALL[1], seed, false).expect("draw");
        let sc = &case.scenario;
        let chair = sc.wheelchair.as_ref().expect("chair").config();
        let mut mass = chair.mass.total_mass_kg;
        let kind = match sc.file.disturbances.as_slice() {
            [] => 0,
            [
                Disturbance::FloorChange {
                    rolling_resistance_scale,
                    ..
                },
            ] => {
                scales.push(*rolling_resistance_scale);
                1
            }
            [Disturbance::LoadChange { mass: m, .. }] if m.total_mass_kg > mass => {
                mass = m.total_mass_kg;
                2
            }
            [Disturbance::LoadChange { .. }] => 3,
            _ => 4,
        };
        assert!(
            kind < 4,
            "seed {seed}: unexpected events {:?}",
            sc.file.disturbances
        );
        events[kind] += 1;
        masses.push(mass);
        // every drawn case is a scenario the runner accepts, its limits lowered where needed
        let r = Runner::new(sc).expect("runner");
        limited += u32::from(r.command_limits() != &sc.file.command_limits);
        assert!(
            sc.file.faults.is_empty(),
            "unperturbed draws have no faults"
        );
    }
    let (lo, hi) = masses
        .iter()
        .fold((f64::MAX, 0.0_f64), |(a, b), m| (a.min(*m), b.max(*m)));
    println!("loaded mass {lo:.1}–{hi:.1} kg; events {events:?}; {limited} of 120 limited");
    assert!(lo < 30.0 && hi > 140.0, "loaded mass {lo}–{hi} kg");
    assert!(events.iter().all(|n| *n >= 15), "events {events:?}");
    assert!(scales.iter().any(|s| *s < 1.0) && scales.iter().any(|s| *s > 3.0));
    assert!(limited >= 20, "{limited} cases beyond the envelope");
    // the same seed draws the same case, and the perturbation does not change the rest
    let a = draw_wide(&template, Variant::ALL[0], 77, false).expect("draw");
    let b = draw_wide(&template, Variant::ALL[0], 77, true).expect("draw");
    assert!(b.description.starts_with(&a.description));
    assert_eq!(
        a.scenario.wheelchair.as_ref().map(|c| c.config().clone()),
        b.scenario.wheelchair.as_ref().map(|c| c.config().clone())
    );
    assert_eq!(b.scenario.file.faults.len(), 1);
}

#[test]
fn a_dev_sample_through_run_suite_is_the_same_on_one_thread_and_two() {
    let template = template();
    let seeds = SeedRange { first: 1, last: 4 };
    let mut options = SuiteOptions {
        draws: Draws::Wide,
        perturb: true,
        threads: 1,
        tolerances: Tolerances::default(),
        parameters: attendant_experiments::scenario::ParameterSource::Truth,
    };
    let one = run_suite(&template, &[Variant::ALL[1]], seeds, &options, &|| ()).expect("suite");
    options.threads = 2;
    let two = run_suite(&template, &[Variant::ALL[1]], seeds, &options, &|| ()).expect("suite");
    println!("{}", one.table());
    let j1 = serde_json::to_string(&one).expect("json");
    assert_eq!(j1, serde_json::to_string(&two).expect("json"));
    let f = &one.formulations[0];
    assert_eq!(f.runs, 4);
    assert!(f.passed <= f.runs && f.achieved_passed <= f.passed);
    assert_eq!(f.failures.len() as u64, f.runs - f.achieved_passed);
    assert!(one.table().contains("constrained"));
}

/// A payload standing up mid-run under the starting chair's parameters toppled the robot in
/// the development range (baseline seed 781; MPC seeds 770 and 895: a 94–146 kg payload leaving
/// the moving chair, the controller pushing, braking and turning the empty chair as if it still
/// carried it). With the EKF in the loop the change is detected and the chair re-identified
/// (docs/estimation.md §2.11): none of them falls, and every commanded limit holds.
#[test]
fn regression_a_payload_standing_up_under_stale_parameters_toppled_the_robot() {
    use attendant_experiments::scenario::ParameterSource;
    use attendant_experiments::suite::run;
    let template = template();
    for (v, seed) in [
        (Variant::ALL[0], 781),
        (Variant::ALL[2], 770),
        (Variant::ALL[2], 895),
    ] {
        let mut stale = draw_wide(&template, v, seed, false).expect("case");
        assert!(
            stale.description.contains("stands up"),
            "{seed}: {}",
            stale.description
        );
        let fell_stale = run(&stale, Tolerances::default()).expect("run").fallen;
        stale
            .scenario
            .set_parameters(ParameterSource::Ekf)
            .expect("ekf");
        let r = run(&stale, Tolerances::default()).expect("run");
        println!(
            "{} seed {seed}: fell with the starting parameters {fell_stale}; with the EKF fell {}, passed {}",
            v.name(),
            r.fallen,
            r.passed()
        );
        assert!(
            fell_stale,
            "{} seed {seed} no longer shows the mechanism",
            v.name()
        );
        assert!(!r.fallen && r.passed(), "{} seed {seed}: {r:?}", v.name());
    }
}
