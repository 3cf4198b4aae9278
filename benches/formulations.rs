//! One pushing-controller tick per formulation × solver on states recorded from the experiments:
//! 200 consecutive inputs of the occupied-chair Sec. V-A run (`push_steps_occupied`, constrained
//! formulation on Clarabel, from the 0.2 m/s step at 1 s: the chair-acceleration bound binds
//! there), stepped in turn, cycling. Two variants:
//! - `in_place`: one controller steps through the states (its solver set up once, then updated
//!   in place and, for OSQP, warm-started) — what the robot runs;
//! - `cold`: a controller built afresh for each state (formulation, steering and a freshly set
//!   up solver; its previous lean, β and velocity integral at rest), then one step — what a
//!   solver without in-place updates would pay. The drop of the controller is not timed.
//!
//! The combinations are `compare::combinations()` (every formulation with every solver of this
//! build that solves it exactly; `--features osqp` adds OSQP), each with the pushing config
//! `compare` runs it with (its formulation's own `config/controller/pushing_<name>.toml`). `benches/pushing.rs` has the
//! in-place tick on synthetic inputs and its percentile spread; this bench does not repeat it.
//! `cargo bench --bench formulations [--features osqp]`.
#![allow(missing_docs)]

use std::hint::black_box;
use std::path::Path;

use attendant_experiments::Scenario;
use attendant_experiments::compare;
use criterion::{Criterion, criterion_group, criterion_main};

/// Recorded states per cycle.
const STATES: usize = 200;
/// Start of the recording, s (the forward step of the profile).
const FROM_S: f64 = 1.0;

fn formulations(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let sc =
        Scenario::load(&root.join("config/scenarios/push_steps_occupied.toml")).expect("scenario");
    let (setup, inputs) = compare::record_inputs(&sc, FROM_S, STATES).expect("recorded states");
    let dt = setup.dt_s();
    let mut group = c.benchmark_group("formulation_tick");
    for combo in compare::combinations() {
        let s = setup.for_combination(&sc, combo).expect("setup");
        let name = format!("{}_{}", combo.formulation.name(), combo.solver.name());
        let mut ctl = s.build().expect("controller");
        let mut k = 0usize;
        group.bench_function(format!("{name}/in_place"), |b| {
            b.iter(|| {
                let input = &inputs[k % STATES];
                k += 1;
                black_box(ctl.step(black_box(input), dt))
            })
        });
        let mut k = 0usize;
        group.bench_function(format!("{name}/cold"), |b| {
            b.iter_with_large_drop(|| {
                let input = &inputs[k % STATES];
                k += 1;
                let mut fresh = s.build().expect("controller");
                let out = fresh.step(black_box(input), dt);
                (black_box(out), fresh)
            })
        });
    }
    group.finish();
}

criterion_group!(benches, formulations);
criterion_main!(benches);
