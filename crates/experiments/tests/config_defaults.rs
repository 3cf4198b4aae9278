//! A config file that leaves out a key with a default gets the shipped value: each such key
//! (or table) removed from the shipped `config/controller/identification.toml` and
//! `config/controller/lowlevel.toml` — alone and all together — parses to the shipped config.
//! The exceptions are the switches TOML can only express by absence (it has no null): an absent
//! `publish_lighter_mass_relative_std` or `[ekf.load_change]` is off (checked below).
//! (The pushing configs' defaults are the paper's law, the row without additions; each
//! formulation's file sets its additions, so there is no one shipped value to default to.)
#![allow(missing_docs)]

use std::path::{Path, PathBuf};

use attendant_control::lowlevel::LowLevelConfig;
use attendant_estimation::identification::{ChairEstimatorKind, IdentificationConfig};
use attendant_experiments::scenario::parse_identification;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Removes `path` (table keys, the last one the entry) from `table`; false if it was not there.
fn remove(table: &mut toml::Table, path: &[&str]) -> bool {
    let (last, parents) = path.split_last().expect("non-empty path");
    let mut t = table;
    for p in parents {
        match t.get_mut(*p).and_then(|v| v.as_table_mut()) {
            Some(next) => t = next,
            None => return false,
        }
    }
    t.remove(*last).is_some()
}

/// Whether a switch of the identification config is on.
type Switch = fn(&IdentificationConfig) -> bool;

fn try_identification(text: &str) -> Result<IdentificationConfig, String> {
    parse_identification(
        text,
        Path::new("identification.toml"),
        ChairEstimatorKind::Ekf,
        0.56,
        9.80665,
    )
    .map_err(|e| e.to_string())
}

fn identification(text: &str) -> IdentificationConfig {
    try_identification(text).expect("parse")
}

#[test]
fn identification_keys_left_out_get_the_shipped_values() {
    let text = std::fs::read_to_string(root().join("config/controller/identification.toml"))
        .expect("read");
    let shipped = identification(&text);
    let defaulted: [&[&str]; 10] = [
        &["align_wrench_to_tracker"],
        &["ekf", "degraded_wrench_force_noise_n"],
        &["ekf", "degraded_wrench_moment_noise_n_m"],
        &["ekf", "jacobian_wrench_time_constant_s"],
        &["ekf", "jacobian_wrench_low_pass_below_mass_relative_std"],
        &["ekf", "parameter_update_fraction"],
        &["ekf", "coulomb"],
        &["ekf", "coulomb_fields"],
        &["rls", "coulomb"],
        &["rls", "coulomb_fields"],
    ];
    let mut all: toml::Table = toml::from_str(&text).expect("toml");
    for path in defaulted {
        let mut one: toml::Table = toml::from_str(&text).expect("toml");
        // `<section>.coulomb_fields`: every field of the table but the required `enabled`
        let paths: Vec<Vec<&str>> = if path[1..] == ["coulomb_fields"] {
            [
                "smoothing_m_s",
                "initial_kg",
                "initial_std_kg",
                "random_walk_per_kg_per_sqrt_s",
                "max_coefficient",
            ]
            .iter()
            .map(|f| vec![path[0], "coulomb", *f])
            .collect()
        } else {
            vec![path.to_vec()]
        };
        for p in &paths {
            assert!(remove(&mut one, p), "{p:?} is not in the shipped file");
            remove(&mut all, p);
        }
        let parsed = identification(&toml::to_string(&one).expect("toml"));
        assert_eq!(parsed, shipped, "{path:?} left out");
    }
    assert_eq!(
        identification(&toml::to_string(&all).expect("toml")),
        shipped
    );
    // the switches an absent key turns off (shipped on)
    let switches: [(&[&str], Switch); 2] = [
        (&["publish_lighter_mass_relative_std"], |c| {
            c.publish_lighter_mass_relative_std.is_some()
        }),
        (&["ekf", "load_change"], |c| c.ekf.load_change.is_some()),
    ];
    for (path, on) in switches {
        assert!(on(&shipped), "{path:?}: shipped on");
        let mut one: toml::Table = toml::from_str(&text).expect("toml");
        assert!(
            remove(&mut one, path),
            "{path:?} is not in the shipped file"
        );
        assert!(
            !on(&identification(&toml::to_string(&one).expect("toml"))),
            "{path:?} left out is off"
        );
    }
    // a Coulomb table must say whether it is on: the two estimators ship different answers
    let mut no_enabled: toml::Table = toml::from_str(&text).expect("toml");
    assert!(remove(&mut no_enabled, &["ekf", "coulomb", "enabled"]));
    let e = try_identification(&toml::to_string(&no_enabled).expect("toml"))
        .expect_err("enabled is required");
    assert!(e.contains("enabled"), "{e}");
}

#[test]
fn lowlevel_keys_left_out_get_the_shipped_values() {
    let text =
        std::fs::read_to_string(root().join("config/controller/lowlevel.toml")).expect("read");
    let shipped: LowLevelConfig = toml::from_str(&text).expect("parse");
    let defaulted: [&[&str]; 4] = [
        &["balance", "dead_reckon_filter_hz"],
        &["impedance", "relative_stiffness_n_per_m"],
        &["impedance", "relative_damping_n_s_per_m"],
        &["impedance", "inertia_shaping"],
    ];
    let mut all: toml::Table = toml::from_str(&text).expect("toml");
    for path in defaulted {
        let mut one: toml::Table = toml::from_str(&text).expect("toml");
        assert!(
            remove(&mut one, path),
            "{path:?} is not in the shipped file"
        );
        remove(&mut all, path);
        let parsed: LowLevelConfig =
            toml::from_str(&toml::to_string(&one).expect("toml")).expect("parse");
        assert_eq!(parsed, shipped, "{path:?} left out");
    }
    let parsed: LowLevelConfig =
        toml::from_str(&toml::to_string(&all).expect("toml")).expect("parse");
    assert_eq!(parsed, shipped);
}
