#![allow(missing_docs)]
use attendant_experiments::paper::Variant;
use attendant_experiments::scenario::Scenario;
use attendant_experiments::suite::{Tolerances, draw, run};
#[test]
fn gap() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let t = Scenario::load(&root.join("config/scenarios/push_step_occupied.toml")).unwrap();
    for (v, seeds) in [(Variant::ALL[0], &[48u64, 60, 153, 254, 260, 280, 284, 351, 360, 379, 391, 393, 396, 496, 552, 604, 708, 918][..]), (Variant::ALL[1], &[2u64, 60, 315, 396, 436, 604, 954][..])] {
        let mut fell = 0;
        for &s in seeds {
            let c = draw(&t, v, s, true).unwrap();
            let r = run(&c, Tolerances::default()).unwrap();
            if r.fallen { fell += 1; }
            println!("{} {s}: fallen {} lean {:.1}", v.name(), r.fallen, r.max_body_lean_rad.to_degrees());
        }
        println!("{}: {fell} of {} still fall", v.name(), seeds.len());
    }
}
