//! The paper's experiments (Sec. V-A, Fig. 5, 6, 8) on the simulator, each with both
//! formulations, with our figure beside the paper's.

use std::path::Path;

use attendant_control::pushing::{FormulationKind, SolverKind};
use serde::Serialize;

use crate::command::{CommandProfile, Segment};
use crate::runner::Runner;
use crate::scenario::{ParameterSource, Scenario, ScenarioError};

/// Step-response figures.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct StepMetrics {
    /// Time from the step to 90 % of it, s (`None`: never reached).
    pub t90_s: Option<f64>,
    /// Time after which the response stays within ±2 % of the step around the target, s
    /// (`None`: not settled within the window).
    pub settling_2pct_s: Option<f64>,
    /// Overshoot beyond the target, % of the step.
    pub overshoot_pct: f64,
    /// Mean of the response over the last 2 s of the window (steady state).
    pub final_value: f64,
}

/// Computes [`StepMetrics`] of samples `(t, y)` for a step from `y0` to `y1` at `t0`.
pub fn step_metrics(samples: &[(f64, f64)], t0: f64, y0: f64, y1: f64) -> StepMetrics {
    let span = y1 - y0;
    let after: Vec<(f64, f64)> = samples.iter().copied().filter(|(t, _)| *t >= t0).collect();
    let mut m = StepMetrics::default();
    if after.is_empty() || span == 0.0 {
        return m;
    }
    m.t90_s = after
        .iter()
        .find(|(_, y)| (y - y0) / span >= 0.9)
        .map(|(t, _)| t - t0);
    m.overshoot_pct = after
        .iter()
        .map(|(_, y)| (y - y1) / span * 100.0)
        .fold(0.0, f64::max);
    let last_out = after
        .iter()
        .rev()
        .find(|(_, y)| ((y - y1) / span).abs() > 0.02)
        .map(|(t, _)| *t);
    let t_end = after.last().map_or(t0, |s| s.0);
    m.settling_2pct_s = match last_out {
        None => Some(0.0),
        Some(t) if t_end - t > 1.0 => Some(t - t0),
        Some(_) => None,
    };
    let tail: Vec<f64> = after
        .iter()
        .filter(|(t, _)| *t >= t_end - 2.0)
        .map(|s| s.1)
        .collect();
    m.final_value = tail.iter().sum::<f64>() / tail.len().max(1) as f64;
    m
}

/// One formulation/solver pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Variant {
    /// Formulation.
    pub formulation: FormulationKind,
    /// Solver.
    pub solver: SolverKind,
}

impl Variant {
    /// Both formulations of issue 4: the baseline by its closed form, the constrained by Clarabel.
    pub const BOTH: [Variant; 2] = [
        Variant {
            formulation: FormulationKind::Baseline,
            solver: SolverKind::ClosedForm,
        },
        Variant {
            formulation: FormulationKind::Constrained,
            solver: SolverKind::Clarabel,
        },
    ];

    /// Every formulation: the two of issue 4 and the MPC (Clarabel).
    pub const ALL: [Variant; 3] = [
        Variant::BOTH[0],
        Variant::BOTH[1],
        Variant {
            formulation: FormulationKind::Mpc,
            solver: SolverKind::Clarabel,
        },
    ];

    /// The paper's law with its errata and nothing added, by its closed form: the row that
    /// shows what the additions buy (not in [`Variant::ALL`], whose formulations the suite holds
    /// to every limit).
    pub const PAPER: Variant = Variant {
        formulation: FormulationKind::Paper,
        solver: SolverKind::ClosedForm,
    };

    /// The paper's row and every formulation, in table order.
    pub const WITH_PAPER: [Variant; 4] = [
        Variant::PAPER,
        Variant::ALL[0],
        Variant::ALL[1],
        Variant::ALL[2],
    ];

    /// `paper` / `baseline` / `constrained` / `mpc`.
    pub fn name(&self) -> &'static str {
        self.formulation.name()
    }
}

/// Time series recorded during an experiment (100 Hz).
#[derive(Debug, Clone, Default, Serialize)]
pub struct Series {
    /// (t, chair forward speed m/s).
    pub speed: Vec<(f64, f64)>,
    /// (t, chair yaw rate rad/s).
    pub yaw_rate: Vec<(f64, f64)>,
    /// (t, identified mass kg).
    pub mass: Vec<(f64, f64)>,
    /// (t, lean command x, y rad).
    pub lean: Vec<(f64, f64, f64)>,
    /// (t, impedance error left − right, x and y in {T}, m).
    pub hand_mismatch: Vec<(f64, f64, f64)>,
    /// (t, |β| rad).
    pub beta: Vec<(f64, f64)>,
}

/// Runs a scenario and records the series.
pub fn record(sc: &Scenario) -> Result<(Series, crate::runner::RunSummary), ScenarioError> {
    record_logged(sc, None)
}

/// As [`record`], also writing a decimated MCAP log (20 Hz) to `log` if given.
pub fn record_logged(
    sc: &Scenario,
    log: Option<&Path>,
) -> Result<(Series, crate::runner::RunSummary), ScenarioError> {
    let mut r = Runner::new(sc)?;
    let mut logger = match log {
        Some(p) => crate::log::RunLog::create_with(p, 20.0, false).ok(),
        None => None,
    };
    let mut s = Series::default();
    let every = (0.01 / sc.sim.dt_s).round().max(1.0) as u64;
    while r.step() {
        if let Some(l) = logger.as_mut() {
            let (frame, cmd, rep) = r.last();
            let pushing = crate::log::PushingReport::of(&r);
            if l.record(
                r.sim(),
                frame,
                cmd,
                rep,
                r.shaped_command(),
                pushing.as_ref(),
            )
            .is_err()
            {
                logger = None;
            }
        }
        if r.steps_done() % every != 0 {
            continue;
        }
        let st = r.sim().state();
        let t = st.time_s;
        s.speed.push((t, st.chair.speed.forward_m_s));
        s.yaw_rate.push((t, st.chair.speed.yaw_rate_rad_s));
        s.mass.push((t, r.parameters().mass_kg));
        let p = r.pushing_output();
        s.lean
            .push((t, p.balance.com_lean_rad[0], p.balance.com_lean_rad[1]));
        s.beta.push((t, p.steering.beta_rad.abs()));
        let rep = r.last().2;
        let (el, er) = (rep.impedance[0].error_h_m, rep.impedance[1].error_h_m);
        s.hand_mismatch.push((t, el[0] - er[0], el[1] - er[1]));
    }
    if let Some(l) = logger {
        let _ = l.finish(&r.summary());
    }
    Ok((s, r.summary()))
}

/// A pushing scenario built from the occupied-step template with another chair and profile.
pub fn pushing_scenario(
    template: &Scenario,
    name: &str,
    chair_preset: &str,
    variant: Variant,
    segments: Vec<Segment>,
    duration_s: f64,
    parameters: ParameterSource,
) -> Result<Scenario, ScenarioError> {
    let mut file = template.file.clone();
    file.name = format!("{name}_{}", variant.name());
    file.wheelchair = Some(format!("config/wheelchair/{chair_preset}.toml"));
    file.pushing = Some(format!("config/controller/pushing_{}.toml", variant.name()));
    file.duration_s = duration_s;
    file.parameters = parameters;
    file.command = Some(CommandProfile::Segments {
        rate_hz: 20.0,
        segments,
    });
    let mut sc = Scenario::from_file(file, &template.path, &template.root)?;
    if let Some(p) = sc.pushing.as_mut() {
        p.formulation = variant.formulation;
        p.solver = variant.solver;
    }
    Ok(sc)
}

/// One row of the comparison table.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// Experiment.
    pub experiment: String,
    /// Formulation.
    pub formulation: &'static str,
    /// Figure name.
    pub figure: String,
    /// Ours.
    pub ours: Option<f64>,
    /// The paper's, if it reports one.
    pub paper: Option<f64>,
    /// Unit.
    pub unit: &'static str,
}

fn row(
    exp: &str,
    v: Variant,
    figure: &str,
    ours: Option<f64>,
    paper: Option<f64>,
    unit: &'static str,
) -> Row {
    Row {
        experiment: exp.into(),
        formulation: v.name(),
        figure: figure.into(),
        ours,
        paper,
        unit,
    }
}

/// A constant-command segment from `from_s` (s): forward speed (m/s) and yaw rate (rad/s).
pub fn seg(from_s: f64, v_m_s: f64, omega_rad_s: f64) -> Segment {
    Segment {
        from_s,
        v_m_s,
        omega_rad_s,
        ramp_s: 0.0,
    }
}

/// The Fig. 5 drive's command: `cycles` of 12 s from 1 s on — 0.3 m/s straight for 4 s, a turn at
/// 0.25 m/s and ±0.2 rad/s (alternating) for 4 s, a stop for 4 s.
pub fn two_minute_drive_segments(cycles: usize) -> Vec<Segment> {
    let mut segs = Vec::with_capacity(3 * cycles);
    for k in 0..cycles {
        let t = 1.0 + 12.0 * k as f64;
        segs.push(seg(t, 0.3, 0.0));
        segs.push(seg(t + 4.0, 0.25, if k % 2 == 0 { 0.2 } else { -0.2 }));
        segs.push(seg(t + 8.0, 0.0, 0.0));
    }
    segs
}

/// The steps experiments' command (Sec. V-A): a 0.2 m/s step at 1 s, a turn at `omega_rad_s`
/// while moving from 10 s, a stop at 20 s, a reverse turn at 0.3 m/s from 24 s (30 s runs).
pub fn steps_segments(omega_rad_s: f64) -> Vec<Segment> {
    vec![
        seg(1.0, 0.2, 0.0),
        seg(10.0, 0.2, omega_rad_s),
        seg(20.0, 0.0, 0.0),
        seg(24.0, 0.3, -omega_rad_s),
    ]
}

/// The time from which the estimate of a 30 s steps run stays within `band` (a fraction) of the
/// true mass `mass_kg`, s; `None` if it still leaves the band after 29 s.
pub fn mass_band_entry_s(mass: &[(f64, f64)], mass_kg: f64, band: f64) -> Option<f64> {
    let out = mass
        .iter()
        .rev()
        .find(|(_, m)| ((m - mass_kg) / mass_kg).abs() > band)
        .map(|x| x.0);
    match out {
        None => Some(0.0),
        Some(t) if t < 29.0 => Some(t),
        Some(_) => None,
    }
}

/// The online-mass figures of a 30 s steps run against the true mass `mass_kg`: the time from
/// which the estimate stays within 10 % (`None` if it still leaves the band after 29 s) and the
/// mean |m̂ − m| from 25 s (the steady-state error), s and kg.
pub fn mass_band_metrics(mass: &[(f64, f64)], mass_kg: f64) -> (Option<f64>, f64) {
    let within = mass_band_entry_s(mass, mass_kg, 0.1);
    let tail: Vec<f64> = mass
        .iter()
        .filter(|x| x.0 >= 25.0)
        .map(|x| (x.1 - mass_kg).abs())
        .collect();
    (within, tail.iter().sum::<f64>() / tail.len().max(1) as f64)
}

/// A run's name and its series.
pub type NamedSeries = (String, Series);

/// Runs every experiment for every variant; `progress(name)` is called before each run.
pub fn run_all(
    root: &Path,
    parameters: ParameterSource,
    log_dir: Option<&Path>,
    mut progress: impl FnMut(&str),
) -> Result<(Vec<Row>, Vec<NamedSeries>), ScenarioError> {
    let log_of = |name: &str| log_dir.map(|d| d.join(format!("{name}.mcap")));
    let template = Scenario::load(&root.join("config/scenarios/push_step_occupied.toml"))?;
    let mut rows = Vec::new();
    let mut series = Vec::new();
    for v in Variant::WITH_PAPER {
        for (chair, paper_lin, paper_ang, omega, mass, paper_conv, paper_err) in [
            ("empty", 1.6, 1.7, 0.15, 11.8, 13.4, 1.1),
            ("occupied", 1.1, 1.8, 0.18, 79.4, 10.2, 3.2),
        ] {
            let name = format!("steps_{chair}");
            progress(&format!("{name}_{}", v.name()));
            let sc = pushing_scenario(
                &template,
                &name,
                chair,
                v,
                steps_segments(omega),
                30.0,
                parameters,
            )?;
            let (s, summary) = record_logged(&sc, log_of(&sc.file.name).as_deref())?;
            let lin: Vec<_> = s.speed.iter().copied().filter(|(t, _)| *t < 10.0).collect();
            let ml = step_metrics(&lin, 1.0, 0.0, 0.2);
            let yaw: Vec<_> = s
                .yaw_rate
                .iter()
                .copied()
                .filter(|(t, _)| *t < 20.0)
                .collect();
            let ma = step_metrics(&yaw, 10.0, 0.0, omega);
            let e = format!("{chair}: 0.2 m/s step");
            rows.push(row(&e, v, "t90", ml.t90_s, Some(paper_lin), "s"));
            rows.push(row(&e, v, "settling 2 %", ml.settling_2pct_s, None, "s"));
            rows.push(row(&e, v, "overshoot", Some(ml.overshoot_pct), None, "%"));
            let e = format!("{chair}: {omega} rad/s step");
            rows.push(row(&e, v, "t90", ma.t90_s, Some(paper_ang), "s"));
            rows.push(row(&e, v, "settling 2 %", ma.settling_2pct_s, None, "s"));
            rows.push(row(&e, v, "overshoot", Some(ma.overshoot_pct), None, "%"));
            let peak_lean = s
                .lean
                .iter()
                .map(|l| l.1.abs().max(l.2.abs()))
                .fold(0.0, f64::max);
            rows.push(row(
                &format!("{chair}: steps"),
                v,
                "peak lean command",
                Some(peak_lean.to_degrees()),
                None,
                "deg",
            ));
            rows.push(row(
                &format!("{chair}: steps"),
                v,
                "fell",
                Some(if summary.fallen { 1.0 } else { 0.0 }),
                None,
                "bool",
            ));
            // the plant's arm joints against their position stops (docs/pushing.md: the forward
            // arm at a joint limit in turns)
            rows.push(row(
                &format!("{chair}: steps"),
                v,
                "arm joint nearest its stop",
                Some(summary.min_joint_stop_margin_rad),
                None,
                "rad",
            ));
            if matches!(parameters, ParameterSource::Ekf | ParameterSource::Rls) {
                let e = format!("{chair}: online mass ({mass} kg)");
                let (conv, err) = mass_band_metrics(&s.mass, mass);
                rows.push(row(
                    &e,
                    v,
                    "time to stay within 10 %",
                    conv,
                    Some(paper_conv),
                    "s",
                ));
                // the aim: within 5 % in at most 5 s (the paper gives no such figure)
                rows.push(row(
                    &e,
                    v,
                    "time to stay within 5 %",
                    mass_band_entry_s(&s.mass, mass, 0.05),
                    None,
                    "s",
                ));
                rows.push(row(
                    &e,
                    v,
                    "steady-state error",
                    Some(err),
                    Some(paper_err),
                    "kg",
                ));
            }
            series.push((format!("{name}_{}", v.name()), s));
        }
        // 34.6 kg at top speed, top turn rate, then turning in place
        let name = "max_speed_loaded";
        progress(&format!("{name}_{}", v.name()));
        let sc = pushing_scenario(
            &template,
            name,
            "loaded",
            v,
            vec![
                seg(1.0, 0.45, 0.0),
                seg(9.0, 0.45, 0.3),
                seg(15.0, 0.0, 0.3),
                seg(23.0, 0.0, 0.0),
            ],
            26.0,
            parameters,
        )?;
        let (s, summary) = record_logged(&sc, log_of(&sc.file.name).as_deref())?;
        let mean = |xs: &[(f64, f64)], a: f64, b: f64| {
            let w: Vec<f64> = xs
                .iter()
                .filter(|(t, _)| *t >= a && *t < b)
                .map(|x| x.1)
                .collect();
            w.iter().sum::<f64>() / w.len().max(1) as f64
        };
        rows.push(row(
            "34.6 kg: 0.45 m/s held (6–9 s)",
            v,
            "mean speed",
            Some(mean(&s.speed, 6.0, 9.0)),
            Some(0.45),
            "m/s",
        ));
        rows.push(row(
            "34.6 kg: 0.3 rad/s held at 0.45 m/s (12–15 s)",
            v,
            "mean yaw rate",
            Some(mean(&s.yaw_rate, 12.0, 15.0)),
            Some(0.3),
            "rad/s",
        ));
        rows.push(row(
            "34.6 kg: turning in place (19–23 s)",
            v,
            "mean yaw rate",
            Some(mean(&s.yaw_rate, 19.0, 23.0)),
            Some(0.3),
            "rad/s",
        ));
        rows.push(row(
            "34.6 kg: turning in place (19–23 s)",
            v,
            "mean |speed|",
            Some(mean(
                &s.speed.iter().map(|x| (x.0, x.1.abs())).collect::<Vec<_>>(),
                19.0,
                23.0,
            )),
            Some(0.0),
            "m/s",
        ));
        rows.push(row(
            "34.6 kg",
            v,
            "fell",
            Some(if summary.fallen { 1.0 } else { 0.0 }),
            None,
            "bool",
        ));
        series.push((format!("{name}_{}", v.name()), s));
        // Fig. 5: hand displacement mismatch over a 2-minute drive
        let name = "two_minutes_loaded";
        progress(&format!("{name}_{}", v.name()));
        let segs = two_minute_drive_segments(10);
        let sc = pushing_scenario(&template, name, "loaded", v, segs, 120.0, parameters)?;
        let (s, _) = record_logged(&sc, log_of(&sc.file.name).as_deref())?;
        let mx = s
            .hand_mismatch
            .iter()
            .map(|m| m.1.abs())
            .fold(0.0, f64::max);
        let my = s
            .hand_mismatch
            .iter()
            .map(|m| m.2.abs())
            .fold(0.0, f64::max);
        rows.push(row(
            "Fig. 5: 2-minute drive, 34.6 kg",
            v,
            "max hand mismatch x",
            Some(mx),
            Some(0.011),
            "m",
        ));
        rows.push(row(
            "Fig. 5: 2-minute drive, 34.6 kg",
            v,
            "max hand mismatch y",
            Some(my),
            Some(0.052),
            "m",
        ));
        series.push((format!("{name}_{}", v.name()), s));
    }
    Ok((rows, series))
}

/// The table as text.
pub fn format_table(rows: &[Row]) -> String {
    let mut out = format!(
        "{:<48} {:<12} {:<22} {:>10} {:>8}  {}\n",
        "experiment", "formulation", "figure", "ours", "paper", "unit"
    );
    for r in rows {
        let f = |v: Option<f64>| v.map_or("—".to_string(), |x| format!("{x:.3}"));
        out.push_str(&format!(
            "{:<48} {:<12} {:<22} {:>10} {:>8}  {}\n",
            r.experiment,
            r.formulation,
            r.figure,
            f(r.ours),
            f(r.paper),
            r.unit
        ));
    }
    out
}
