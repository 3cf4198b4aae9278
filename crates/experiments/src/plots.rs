//! Plots of a run (PNG, `plotters` with an embedded font so that no system font library is
//! needed): leans, speeds, positions, forces over time.

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;
use serde::Serialize;

use crate::runner::Runner;

/// One sample of the plotted quantities.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct TraceSample {
    /// Time, s.
    pub t_s: f64,
    /// Body lean [x, y], deg.
    pub body_lean_deg: [f64; 2],
    /// True CoM lean [x, y], deg.
    pub com_lean_deg: [f64; 2],
    /// Ball centre [x, y] in {I}, m.
    pub ball_m: [f64; 2],
    /// Wheelchair axle [x, y] in {I}, m.
    pub chair_m: [f64; 2],
    /// Ball speed along the body heading, m/s.
    pub ball_speed_m_s: f64,
    /// Wheelchair forward speed, m/s.
    pub chair_speed_m_s: f64,
    /// Shaped velocity command, m/s.
    pub command_m_s: f64,
    /// Grasp force magnitudes [left, right], N.
    pub grasp_n: [f64; 2],
    /// Ball drive torques [x, y], N·m.
    pub ball_torque_n_m: [f64; 2],
}

/// A run's samples at a fixed rate.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    /// The samples.
    pub samples: Vec<TraceSample>,
}

impl Trace {
    /// Appends the runner's current state.
    pub fn record(&mut self, r: &Runner) {
        let sim = r.sim();
        let st = sim.state();
        let ix = sim.plant().index();
        let d = sim.plant().diagnostics();
        let com = sim.plant().com_lean_rad(st);
        let (sn, cs) = st.q[ix.yaw].sin_cos();
        self.samples.push(TraceSample {
            t_s: st.time_s,
            body_lean_deg: [st.q[ix.lean_x].to_degrees(), st.q[ix.lean_y].to_degrees()],
            com_lean_deg: [com[0].to_degrees(), com[1].to_degrees()],
            ball_m: [st.q[ix.ball_x], st.q[ix.ball_y]],
            chair_m: [st.chair.x_i_m, st.chair.y_i_m],
            ball_speed_m_s: cs * st.v[ix.ball_x] + sn * st.v[ix.ball_y],
            chair_speed_m_s: st.chair.speed.forward_m_s,
            command_m_s: r.shaped_command().v_m_s,
            grasp_n: [d.grasp_force_i_n[0].norm(), d.grasp_force_i_n[1].norm()],
            ball_torque_n_m: d.ball_torque_n_m,
        });
    }
}

/// Why a plot could not be written.
#[derive(Debug, thiserror::Error)]
#[error("plot {path}: {message}")]
pub struct PlotError {
    /// The file.
    pub path: String,
    /// What went wrong.
    pub message: String,
}

static FONT: Once = Once::new();

/// Registers the embedded DejaVu Sans (assets/fonts, Bitstream Vera licence) as "sans-serif".
pub(crate) fn register_font() {
    FONT.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            include_bytes!("../../../assets/fonts/DejaVuSans.ttf"),
        );
    });
}

type Series<'a> = (&'a str, RGBColor, Box<dyn Fn(&TraceSample) -> f64 + 'a>);

fn panel(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    trace: &Trace,
    title: &str,
    y_label: &str,
    series: Vec<Series<'_>>,
) -> Result<(), Box<dyn std::error::Error>> {
    let s = &trace.samples;
    let t_end = s.last().map_or(1.0, |x| x.t_s).max(1e-3);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, _, f) in &series {
        for x in s {
            let v = f(x);
            if v.is_finite() {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
    }
    if !lo.is_finite() {
        (lo, hi) = (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.1).max(1e-6);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc(y_label)
        .label_style(("sans-serif", 12))
        .draw()?;
    for (name, color, f) in series {
        chart
            .draw_series(LineSeries::new(
                s.iter().map(|x| (x.t_s, f(x))),
                color.stroke_width(2),
            ))?
            .label(name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .draw()?;
    Ok(())
}

/// Writes a 2×2 PNG of the run: leans, speeds, positions, forces.
pub fn plot_run(trace: &Trace, title: &str, path: &Path) -> Result<(), PlotError> {
    register_font();
    let err = |e: Box<dyn std::error::Error>| PlotError {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    let draw = || -> Result<(), Box<dyn std::error::Error>> {
        let root = BitMapBackend::new(path, (1400, 900)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(title, ("sans-serif", 22))?;
        let areas = root.split_evenly((2, 2));
        let x0 = trace.samples.first().copied().unwrap_or_default();
        panel(
            &areas[0],
            trace,
            "lean",
            "deg",
            vec![
                ("body x", BLUE, Box::new(|s| s.body_lean_deg[0])),
                ("CoM x", RED, Box::new(|s| s.com_lean_deg[0])),
                ("CoM y", GREEN, Box::new(|s| s.com_lean_deg[1])),
            ],
        )?;
        panel(
            &areas[1],
            trace,
            "speed",
            "m/s",
            vec![
                ("command", BLACK, Box::new(|s| s.command_m_s)),
                ("ball", BLUE, Box::new(|s| s.ball_speed_m_s)),
                ("wheelchair", RED, Box::new(|s| s.chair_speed_m_s)),
            ],
        )?;
        panel(
            &areas[2],
            trace,
            "displacement from the start",
            "m",
            vec![
                (
                    "ball x",
                    BLUE,
                    Box::new(move |s| s.ball_m[0] - x0.ball_m[0]),
                ),
                (
                    "ball y",
                    CYAN,
                    Box::new(move |s| s.ball_m[1] - x0.ball_m[1]),
                ),
                (
                    "chair x",
                    RED,
                    Box::new(move |s| s.chair_m[0] - x0.chair_m[0]),
                ),
                (
                    "chair y",
                    MAGENTA,
                    Box::new(move |s| s.chair_m[1] - x0.chair_m[1]),
                ),
            ],
        )?;
        panel(
            &areas[3],
            trace,
            "forces and torques",
            "N, N·m",
            vec![
                ("grasp left (N)", BLUE, Box::new(|s| s.grasp_n[0])),
                ("grasp right (N)", CYAN, Box::new(|s| s.grasp_n[1])),
                (
                    "ball torque x (N·m)",
                    RED,
                    Box::new(|s| s.ball_torque_n_m[0]),
                ),
                (
                    "ball torque y (N·m)",
                    MAGENTA,
                    Box::new(|s| s.ball_torque_n_m[1]),
                ),
            ],
        )?;
        root.present()?;
        Ok(())
    };
    draw().map_err(err)
}

/// One panel: title, unit, and (label, colour, points) per line.
type Panel<'a> = (&'a str, &'a str, Vec<(&'a str, RGBColor, Vec<(f64, f64)>)>);

/// A 2×2 PNG of an experiment's series: speed, yaw rate, lean command, identified mass.
pub fn plot_series(s: &crate::paper::Series, title: &str, path: &Path) -> Result<(), PlotError> {
    register_font();
    let err = |e: Box<dyn std::error::Error>| PlotError {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    let draw = || -> Result<(), Box<dyn std::error::Error>> {
        let root = BitMapBackend::new(path, (1400, 900)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(title, ("sans-serif", 22))?;
        let areas = root.split_evenly((2, 2));
        let panels: [Panel<'_>; 4] = [
            (
                "wheelchair speed",
                "m/s",
                vec![("v", BLUE, s.speed.clone())],
            ),
            (
                "wheelchair yaw rate",
                "rad/s",
                vec![("ω", RED, s.yaw_rate.clone())],
            ),
            (
                "CoM lean command",
                "deg",
                vec![
                    (
                        "φ_x",
                        BLUE,
                        s.lean.iter().map(|l| (l.0, l.1.to_degrees())).collect(),
                    ),
                    (
                        "φ_y",
                        RED,
                        s.lean.iter().map(|l| (l.0, l.2.to_degrees())).collect(),
                    ),
                    (
                        "|β|",
                        GREEN,
                        s.beta.iter().map(|b| (b.0, b.1.to_degrees())).collect(),
                    ),
                ],
            ),
            (
                "identified mass",
                "kg",
                vec![("m̂", MAGENTA, s.mass.clone())],
            ),
        ];
        for (area, (name, unit, lines)) in areas.iter().zip(panels) {
            let t_end = lines
                .iter()
                .flat_map(|l| l.2.last().map(|p| p.0))
                .fold(1e-3, f64::max);
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for l in &lines {
                for p in &l.2 {
                    if p.1.is_finite() {
                        lo = lo.min(p.1);
                        hi = hi.max(p.1);
                    }
                }
            }
            if !lo.is_finite() {
                (lo, hi) = (-1.0, 1.0);
            }
            let pad = ((hi - lo) * 0.1).max(1e-6);
            let mut chart = ChartBuilder::on(area)
                .caption(name, ("sans-serif", 18))
                .margin(8)
                .x_label_area_size(30)
                .y_label_area_size(55)
                .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))?;
            chart
                .configure_mesh()
                .x_desc("t (s)")
                .y_desc(unit)
                .label_style(("sans-serif", 12))
                .draw()?;
            for (label, color, pts) in lines {
                chart
                    .draw_series(LineSeries::new(pts, color.stroke_width(2)))?
                    .label(label)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2))
                    });
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 12))
                .draw()?;
        }
        root.present()?;
        Ok(())
    };
    draw().map_err(err)
}
