//! Scenario files: every shipped scenario loads; unknown fields and impossible values are
//! rejected with a message naming the file and the field.
#![allow(missing_docs)]

use std::path::{Path, PathBuf};

use attendant_experiments::Scenario;
use attendant_experiments::scenario::ScenarioFile;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn every_shipped_scenario_loads() {
    let mut n = 0;
    for entry in std::fs::read_dir(root().join("config/scenarios")).expect("dir") {
        let p = entry.expect("entry").path();
        if p.extension().is_some_and(|e| e == "toml") {
            if let Err(e) = Scenario::load(&p) {
                unreachable!("{}: {e}", p.display());
            }
            n += 1;
        }
    }
    assert!(n >= 5, "{n} scenarios");
}

fn rejected(text: &str, needles: &[&str]) {
    let path = root().join("config/scenarios/bad.toml");
    let msg = match toml::from_str::<ScenarioFile>(text) {
        Err(e) => e.to_string(),
        Ok(f) => Scenario::from_file(f, &path, &root())
            .expect_err("must be rejected")
            .to_string(),
    };
    for n in needles {
        assert!(msg.contains(n), "`{n}` not in: {msg}");
    }
}

fn base() -> String {
    std::fs::read_to_string(root().join("config/scenarios/disturbed_hold.toml")).expect("scenario")
}

#[test]
fn unknown_fields_are_named() {
    rejected(&base().replace("seed = 11", "seed = 11\nsed = 3"), &["sed"]);
    rejected(
        &base().replace("kind = \"body_push\"", "kind = \"body_push\"\nforce_n = 3"),
        &["force_n"],
    );
    rejected(
        &base().replace("kind = \"chair_push\"", "kind = \"chair_shove\""),
        &["chair_shove"],
    );
}

#[test]
fn impossible_values_are_rejected() {
    let bad = |from: &str, to: &str, needles: &[&str]| {
        let text = base();
        assert!(text.contains(from), "{from}");
        rejected(&text.replace(from, to), needles);
    };
    bad(
        "duration_s = 14.0",
        "duration_s = -1.0",
        &["bad.toml", "duration_s"],
    );
    bad(
        "force_i_n = [20.0, 0.0, 0.0]",
        "force_i_n = [2000.0, 0.0, 0.0]",
        &["disturbances[1]"],
    );
    bad(
        "total_mass_kg = 79.4",
        "total_mass_kg = -79.4",
        &["disturbances[0]"],
    );
    bad("duration_s = 0.01", "duration_s = 0.0", &["faults[0]"]);
    bad("sensor = \"imu\"", "sensor = \"gps\"", &["gps"]);
    let with_cmd = format!(
        "{}\n[command]\nkind = \"segments\"\nrate_hz = 20.0\nsegments = [{{ from_s = 2.0, v_m_s = 0.2, omega_rad_s = 0.0 }}, {{ from_s = 1.0, v_m_s = 0.0, omega_rad_s = 0.0 }}]\n",
        base()
    );
    rejected(&with_cmd, &["command", "segments[1]"]);
    let limits = format!(
        "{}\n[command_limits]\nmax_speed_m_s = 0.0\nmax_yaw_rate_rad_s = 0.3\nmax_accel_m_s2 = 0.35\nmax_yaw_accel_rad_s2 = 0.6\nmax_jerk_m_s3 = 1.0\nmax_yaw_jerk_rad_s3 = 1.0\ntimeout_s = 0.3\n",
        base()
    );
    rejected(&limits, &["command_limits.max_speed_m_s"]);
    bad(
        "wheelchair = \"config/wheelchair/empty.toml\"",
        "wheelchair = \"config/wheelchair/none.toml\"",
        &["none.toml"],
    );
}

#[test]
fn a_malformed_recorded_stream_is_reported_with_its_line() {
    let path = Path::new("recorded.csv");
    let err = attendant_experiments::command::parse_recorded(
        "t_s,v_m_s,omega_rad_s\n0.0,0.1,0.0\n0.02,abc,0.0\n",
        path,
    )
    .expect_err("bad number");
    assert!(err.contains("line 3"), "{err}");
    let err = attendant_experiments::command::parse_recorded(
        "t_s,v_m_s,omega_rad_s\n0.1,0.1,0.0\n0.05,0.1,0.0\n",
        path,
    )
    .expect_err("time goes back");
    assert!(err.contains("line 3"), "{err}");
    assert!(attendant_experiments::command::parse_recorded("time,v\n", path).is_err());
}
