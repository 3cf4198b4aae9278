//! The benchmark harness of issue 5: every formulation × solver on the same pushing scenarios,
//! one table of what each costs (solve time, failures) and what each buys (tracking, ride,
//! lean, constraints).
//!
//! The closed loop is the [`Runner`]'s, unchanged. Beside it the harness runs a second pushing
//! controller (the twin) built from the same configuration and fed, at every pushing tick, the
//! input the runner's controller got (`Runner::pushing_input_this_step`); the wall time of
//! the twin's `step` is the solve time. Each tick the two outputs are compared: with a
//! deterministic solver they are equal (the same computation on the same input), so the timed
//! computation is the one that drove the plant. With a solver that is not deterministic (OSQP
//! was one while it chose its rho-update interval from measured time) the twin can drift from
//! the runner's controller; the row counts the ticks where they differed. The figures are the
//! runner's; the controller itself never reads a clock.
//!
//! With deterministic solvers every figure but the solve times is reproducible (seeded sensor
//! noise, no wall-clock limits in simulation); the solve times depend on the machine and its
//! load.

use std::path::{Path, PathBuf};
use std::time::Instant;

use attendant_control::pushing::{
    FormulationKind, PushingController, PushingControllerConfig, PushingControllerInput,
    PushingControllerOutput, PushingStatus, RobotPushParams, SolverKind,
};
use attendant_control::solver::SolveStatus;
use attendant_model::wheelchair::{InertialParameters, WheelchairGeometry};
use plotters::prelude::*;
use serde::{Deserialize, Serialize};

use crate::command::CommandProfile;
use crate::paper::step_metrics;
use crate::plots::PlotError;
use crate::runner::Runner;
use crate::scenario::{Scenario, ScenarioError};

/// A constraint row counts as violated when `A z − b` exceeds this (the pushing controller's own
/// threshold for [`PushingStatus::ConstraintViolated`]); in the row's unit (rad, m/s², N, m).
pub const VIOLATION_TOLERANCE: f64 = 1e-6;

/// `--quick` runs only the first this many seconds of each scenario, s.
pub const QUICK_DURATION_S: f64 = 8.0;

/// Default cut-off of the zero-phase low-pass (2nd-order Butterworth run forward and backward)
/// applied to the simulated truth before each numerical differentiation (chair velocity →
/// acceleration → jerk, CoM lean → lean rate), Hz: above the ≈ 1.1 Hz robot–chair mode, below
/// the grasp-spring and 1 kHz content. Peaks of acceleration and jerk depend strongly on it
/// (docs/benchmark.md); compare formulations at one cut-off.
pub const MOTION_FILTER_CUTOFF_HZ: f64 = 5.0;

/// OSQP's wall-clock limit in the harness, s: in effect none (its config must be finite). The
/// scenario loader lifts Clarabel's limit so that a run does not depend on the machine's load;
/// the harness does the same for OSQP, whose 5 ms the MPC's solves exceed.
pub const OSQP_TIME_LIMIT_S: f64 = 3600.0;

/// Sampling period of the step responses (as `attendant experiments`), s.
pub const STEP_SAMPLE_PERIOD_S: f64 = 0.01;

/// Why the comparison could not run.
#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    /// A scenario did not load or a run could not be set up.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A controller rejected its configuration.
    #[error(transparent)]
    Control(#[from] attendant_control::ControlError),
    /// The scenario directory could not be listed.
    #[error("{dir}: cannot list scenarios: {source}")]
    ListDir {
        /// The directory.
        dir: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// No scenario in the directory has a pushing controller.
    #[error("{dir}: no scenario with a pushing controller")]
    NoScenarios {
        /// The directory.
        dir: PathBuf,
    },
    /// A scenario given to the harness has no pushing controller (or no wheelchair).
    #[error("scenario {scenario}: no pushing controller to compare")]
    NotPushing {
        /// The scenario's name.
        scenario: String,
    },
    /// An option is out of range.
    #[error("option `{option}`: {reason}")]
    InvalidOption {
        /// The option.
        option: &'static str,
        /// Why.
        reason: String,
    },
    /// A recording asked for more pushing ticks than the scenario has after its start time.
    #[error("scenario {scenario}: {found} pushing ticks from t = {from_s} s, {wanted} wanted")]
    TooFewTicks {
        /// The scenario's name.
        scenario: String,
        /// Start of the recording, s.
        from_s: f64,
        /// Ticks asked for.
        wanted: usize,
        /// Ticks there were.
        found: usize,
    },
}

/// One formulation solved by one solver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Combination {
    /// Formulation.
    pub formulation: FormulationKind,
    /// Solver.
    pub solver: SolverKind,
}

impl Combination {
    /// `formulation / solver`.
    pub fn label(&self) -> String {
        format!("{} / {}", self.formulation.name(), self.solver.name())
    }
}

/// Every formulation of [`FormulationKind::ALL`] with every solver of
/// [`SolverKind::AVAILABLE`] that solves it exactly (no closed form on a constrained problem),
/// formulation-major.
pub fn combinations() -> Vec<Combination> {
    FormulationKind::ALL
        .iter()
        .flat_map(|&formulation| {
            SolverKind::AVAILABLE
                .iter()
                .filter(move |&&solver| formulation.solved_exactly_by(solver))
                .map(move |&solver| Combination {
                    formulation,
                    solver,
                })
        })
        .collect()
}

/// The comparison's scenarios: every `*.toml` directly in `dir` that has a pushing controller,
/// in file-name order. A file that fails to load is an error (it is not skipped silently).
pub fn load_scenarios(dir: &Path) -> Result<Vec<Scenario>, CompareError> {
    let list_err = |source| CompareError::ListDir {
        dir: dir.to_path_buf(),
        source,
    };
    let mut paths = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(list_err)? {
        let path = entry.map_err(list_err)?.path();
        if path.is_file() && path.extension().is_some_and(|e| e == "toml") {
            paths.push(path);
        }
    }
    paths.sort();
    let mut out = Vec::new();
    for p in paths {
        let sc = Scenario::load(&p)?;
        if sc.pushing.is_some() && sc.wheelchair.is_some() {
            out.push(sc);
        }
    }
    if out.is_empty() {
        return Err(CompareError::NoScenarios {
            dir: dir.to_path_buf(),
        });
    }
    Ok(out)
}

/// The pushing config a formulation is tuned with, relative to the repository root.
pub fn formulation_config_path(formulation: FormulationKind) -> String {
    format!("config/controller/pushing_{}.toml", formulation.name())
}

/// The scenario as a combination runs it: the pushing controller from the formulation's own
/// config ([`formulation_config_path`]) if the repository has one, else the scenario's with the
/// formulation replaced; then the solver replaced, and OSQP's wall-clock limit lifted
/// ([`OSQP_TIME_LIMIT_S`]). The scenario's plant, command, seed and duration are kept.
pub fn with_combination(sc: &Scenario, c: Combination) -> Result<Scenario, CompareError> {
    if sc.pushing.is_none() {
        return Err(CompareError::NotPushing {
            scenario: sc.file.name.clone(),
        });
    }
    let own = formulation_config_path(c.formulation);
    let mut sc = if sc.root.join(&own).is_file() {
        // through the scenario loader, so that the config is validated and adjusted for
        // simulation as the scenario's own is
        let mut file = sc.file.clone();
        file.pushing = Some(own);
        Scenario::from_file(file, &sc.path, &sc.root)?
    } else {
        sc.clone()
    };
    let Some(p) = sc.pushing.as_mut() else {
        return Err(CompareError::NotPushing {
            scenario: sc.file.name.clone(),
        });
    };
    p.formulation = c.formulation;
    p.solver = c.solver;
    p.osqp.time_limit_s = OSQP_TIME_LIMIT_S;
    Ok(sc)
}

/// How the comparison runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CompareOptions {
    /// Cut every scenario to its first [`QUICK_DURATION_S`] seconds.
    pub quick: bool,
    /// Cut-off of the low-pass before each differentiation, Hz (default
    /// [`MOTION_FILTER_CUTOFF_HZ`]).
    pub motion_filter_cutoff_hz: f64,
}

impl Default for CompareOptions {
    fn default() -> Self {
        Self {
            quick: false,
            motion_filter_cutoff_hz: MOTION_FILTER_CUTOFF_HZ,
        }
    }
}

impl CompareOptions {
    /// Checks the options against a scenario's sampling rate.
    fn validate(&self, sc: &Scenario) -> Result<(), CompareError> {
        let nyquist_hz = 0.5 / sc.sim.dt_s;
        let f = self.motion_filter_cutoff_hz;
        if !(f.is_finite() && f > 0.0 && f < nyquist_hz) {
            return Err(CompareError::InvalidOption {
                option: "motion_filter_cutoff_hz",
                reason: format!(
                    "must be in (0, {nyquist_hz}) Hz (below the Nyquist frequency of {}), got {f}",
                    sc.file.name
                ),
            });
        }
        Ok(())
    }
}

/// The scenario cut to its first [`QUICK_DURATION_S`] seconds.
pub fn quick(sc: &Scenario) -> Scenario {
    let mut sc = sc.clone();
    sc.file.duration_s = sc.file.duration_s.min(QUICK_DURATION_S);
    sc
}

/// Everything a pushing controller is built from, as the [`Runner`] builds its own.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerSetup {
    /// The pushing configuration (formulation and solver included).
    pub config: PushingControllerConfig,
    /// The robot's numbers (mass above the ball in the grasping posture, CoM distance, …).
    pub robot: RobotPushParams,
    /// The wheelchair's geometry.
    pub geometry: WheelchairGeometry,
    /// The wheelchair parameters at the start of the run.
    pub initial_params: InertialParameters,
}

impl ControllerSetup {
    /// The setup of the scenario's pushing controller: the runner's robot numbers (grasping
    /// posture) and initial parameters.
    pub fn of(sc: &Scenario, runner: &Runner) -> Result<Self, CompareError> {
        let not_pushing = || CompareError::NotPushing {
            scenario: sc.file.name.clone(),
        };
        let config = sc.pushing.ok_or_else(not_pushing)?;
        let chair = sc.wheelchair.as_ref().ok_or_else(not_pushing)?;
        let robot = runner.pushing_robot().ok_or_else(not_pushing)?;
        Ok(Self {
            config,
            robot,
            geometry: chair.config().geometry,
            initial_params: runner.parameters(),
        })
    }

    /// The same robot, chair and initial parameters with the pushing config a combination runs
    /// with on `sc` (see [`with_combination`]).
    pub fn for_combination(&self, sc: &Scenario, c: Combination) -> Result<Self, CompareError> {
        let sc = with_combination(sc, c)?;
        let config = sc.pushing.ok_or_else(|| CompareError::NotPushing {
            scenario: sc.file.name.clone(),
        })?;
        Ok(Self { config, ..*self })
    }

    /// A fresh controller (sets its solver up).
    pub fn build(&self) -> Result<PushingController, attendant_control::ControlError> {
        PushingController::new(self.config, self.robot, self.geometry, self.initial_params)
    }

    /// The pushing tick length, s.
    pub fn dt_s(&self) -> f64 {
        1.0 / self.config.rate_hz
    }
}

/// One pushing tick seen by the harness.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick {
    /// The input the runner's controller got.
    pub input: PushingControllerInput,
    /// The runner's controller's output (what drove the plant).
    pub output: PushingControllerOutput,
    /// Whether the twin's output on the same input was equal to it.
    pub twin_matches: bool,
    /// Wall time of the twin's `step`, s.
    pub step_time_s: f64,
}

/// What one simulation step of a [`Probe`] did.
// returned once per step and consumed at once: boxing the tick would allocate every tick
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ProbeStep {
    /// The scenario is over; nothing was stepped.
    Finished,
    /// One simulation step, with the pushing tick if the controller ran in it.
    Stepped(Option<Tick>),
}

/// A scenario run by the [`Runner`], with the timed twin of its pushing controller.
#[derive(Debug)]
pub struct Probe {
    runner: Runner,
    controller: PushingController,
    setup: ControllerSetup,
}

impl Probe {
    /// Sets up the run; the scenario must have a pushing controller.
    pub fn new(sc: &Scenario) -> Result<Self, CompareError> {
        let runner = Runner::new(sc)?;
        let setup = ControllerSetup::of(sc, &runner)?;
        Ok(Self {
            controller: setup.build()?,
            runner,
            setup,
        })
    }

    /// The closed loop.
    pub fn runner(&self) -> &Runner {
        &self.runner
    }

    /// The harness's controller (labels of its constraint rows, its QP).
    pub fn controller(&self) -> &PushingController {
        &self.controller
    }

    /// What the controllers were built from.
    pub fn setup(&self) -> &ControllerSetup {
        &self.setup
    }

    /// One simulation step of the closed loop; on a pushing tick, the twin controller steps on
    /// the same input, timed, and its output is compared with the runner's.
    pub fn step(&mut self) -> ProbeStep {
        if !self.runner.step() {
            return ProbeStep::Finished;
        }
        // the exact input the runner's controller got this step, if it ran
        let Some(&input) = self.runner.pushing_input_this_step() else {
            return ProbeStep::Stepped(None);
        };
        let dt = self.setup.dt_s();
        let start = Instant::now();
        let twin = self.controller.step(std::hint::black_box(&input), dt);
        let step_time_s = start.elapsed().as_secs_f64();
        let output = *self.runner.pushing_output();
        ProbeStep::Stepped(Some(Tick {
            input,
            output,
            twin_matches: twin == output,
            step_time_s,
        }))
    }
}

/// `count` consecutive pushing-controller inputs of a closed-loop run of `sc`, from the first
/// tick at or after `from_s` (for benchmarks), with the setup of the run's controller.
pub fn record_inputs(
    sc: &Scenario,
    from_s: f64,
    count: usize,
) -> Result<(ControllerSetup, Vec<PushingControllerInput>), CompareError> {
    let mut probe = Probe::new(sc)?;
    let mut inputs = Vec::with_capacity(count);
    while inputs.len() < count {
        match probe.step() {
            ProbeStep::Finished => break,
            ProbeStep::Stepped(Some(tick)) if tick.input.time_s + 1e-9 >= from_s => {
                inputs.push(tick.input)
            }
            ProbeStep::Stepped(_) => {}
        }
    }
    if inputs.len() < count {
        return Err(CompareError::TooFewTicks {
            scenario: sc.file.name.clone(),
            from_s,
            wanted: count,
            found: inputs.len(),
        });
    }
    Ok((*probe.setup(), inputs))
}

/// A step of the command profile and the response to it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepResponse {
    /// When the step is commanded, s.
    pub at_s: f64,
    /// Commanded value before the step (m/s or rad/s).
    pub from: f64,
    /// Commanded value after the step.
    pub to: f64,
    /// Time from the step to 90 % of it, s (`None`: not reached before the next segment).
    pub t90_s: Option<f64>,
    /// Overshoot beyond the target, % of the step.
    pub overshoot_pct: f64,
}

/// One row of the table: one scenario run with one formulation and solver.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CompareRow {
    /// Scenario name.
    pub scenario: String,
    /// Formulation and solver.
    pub combination: Combination,
    /// Simulated time, s.
    pub duration_s: f64,
    /// The first forward-speed step of the command (a segment without a ramp that changes v
    /// and not ω), if the profile has one.
    pub forward_step: Option<StepResponse>,
    /// The first yaw-rate step (changes ω and not v), if the profile has one.
    pub yaw_step: Option<StepResponse>,
    /// RMS of shaped command − chair forward speed over the run, m/s.
    pub rms_forward_error_m_s: f64,
    /// RMS of shaped command − chair yaw rate over the run, rad/s.
    pub rms_yaw_error_rad_s: f64,
    /// Peak horizontal acceleration of the chair's rear-axle midpoint, m/s².
    pub chair_accel_peak_m_s2: f64,
    /// RMS of it, m/s².
    pub chair_accel_rms_m_s2: f64,
    /// Peak horizontal jerk of the chair's rear-axle midpoint, m/s³.
    pub chair_jerk_peak_m_s3: f64,
    /// RMS of it, m/s³.
    pub chair_jerk_rms_m_s3: f64,
    /// Peak CoM lean commanded by the pushing controller (largest |component| of Φ, as the
    /// bounds are per axis), rad.
    pub lean_commanded_peak_rad: f64,
    /// Peak CoM lean of the simulated robot (largest |component|), rad.
    pub lean_achieved_peak_rad: f64,
    /// Peak commanded lean rate, largest |component| of ΔΦ/Δt between pushing ticks, rad/s.
    pub lean_rate_commanded_peak_rad_s: f64,
    /// Peak CoM lean rate of the simulated robot (largest |component|, filtered), rad/s.
    pub lean_rate_achieved_peak_rad_s: f64,
    /// Pushing ticks.
    pub ticks: u64,
    /// Ticks on which the formulation's worst constraint row exceeded [`VIOLATION_TOLERANCE`].
    pub violation_ticks: u64,
    /// Ticks on which the worst row was an inequality at or beyond its bound (margin ≤
    /// tolerance). The controller reports one row per tick: when an equality row has the larger
    /// residual (the MPC's dynamics), an active inequality on that tick is not counted.
    pub bound_active_ticks: u64,
    /// Smallest margin `b − A z` of any constraint row over the run (negative: violated; for an
    /// equality row, minus its residual), in the row's unit; `None` for a formulation without
    /// constraint rows.
    pub worst_margin: Option<f64>,
    /// Label of the row with that margin.
    pub worst_row: Option<String>,
    /// Median wall time of the pushing controller's step, s.
    pub solve_time_p50_s: f64,
    /// 99th percentile of it, s.
    pub solve_time_p99_s: f64,
    /// Largest, s.
    pub solve_time_max_s: f64,
    /// Ticks on which the solver failed (status `SolverFallback` or a non-usable solve status).
    pub solver_failures: u64,
    /// The solve statuses of those ticks and how often each occurred.
    pub failure_statuses: Vec<(SolveStatus, u64)>,
    /// Whether the balancer declared a fall.
    pub fell: bool,
    /// Pushing ticks on which the timed twin's output differed from the runner's controller's
    /// (0 for a deterministic solver; otherwise the timing from then on is of a near copy).
    pub twin_mismatch_ticks: u64,
    /// Simulated time of the first such tick, s.
    pub twin_first_mismatch_s: Option<f64>,
}

impl CompareRow {
    /// Every number in the row is finite.
    pub fn is_finite(&self) -> bool {
        let steps = [self.forward_step, self.yaw_step]
            .into_iter()
            .flatten()
            .all(|s| {
                [s.at_s, s.from, s.to, s.overshoot_pct]
                    .iter()
                    .chain(s.t90_s.as_ref())
                    .all(|v| v.is_finite())
            });
        steps
            && [
                self.duration_s,
                self.rms_forward_error_m_s,
                self.rms_yaw_error_rad_s,
                self.chair_accel_peak_m_s2,
                self.chair_accel_rms_m_s2,
                self.chair_jerk_peak_m_s3,
                self.chair_jerk_rms_m_s3,
                self.lean_commanded_peak_rad,
                self.lean_achieved_peak_rad,
                self.lean_rate_commanded_peak_rad_s,
                self.lean_rate_achieved_peak_rad_s,
                self.solve_time_p50_s,
                self.solve_time_p99_s,
                self.solve_time_max_s,
            ]
            .iter()
            .chain(self.worst_margin.as_ref())
            .chain(self.twin_first_mismatch_s.as_ref())
            .all(|v| v.is_finite())
    }
}

/// The whole comparison.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CompareReport {
    /// Whether the scenarios were cut to [`QUICK_DURATION_S`].
    pub quick: bool,
    /// [`VIOLATION_TOLERANCE`].
    pub violation_tolerance: f64,
    /// Cut-off of the low-pass before each differentiation, Hz.
    pub motion_filter_cutoff_hz: f64,
    /// One row per scenario × combination, scenario-major.
    pub rows: Vec<CompareRow>,
    /// The settings in which the formulations' configs differ, as the first scenario runs
    /// them ([`setting_differences`]): what the rows do not share.
    pub setting_differences: Vec<SettingDifference>,
}

/// A configuration value that is not the same in every formulation's pushing config.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SettingDifference {
    /// The key, dotted for nested tables (`tuning.lean_rate_limit_rad_s`).
    pub key: String,
    /// Per formulation (in run order): its value, `—` where it has none (an addition that is
    /// off, or a section only one formulation has).
    pub values: Vec<(String, String)>,
}

/// The keys whose values differ between `configs` (each formulation once; the solver and its
/// settings excluded — the combination names them), in key order. The values are the loaded
/// configs' (serde defaults included), not the files' text.
pub fn setting_differences(
    configs: &[(FormulationKind, PushingControllerConfig)],
) -> Vec<SettingDifference> {
    fn flatten(
        prefix: &str,
        v: &toml::Value,
        out: &mut std::collections::BTreeMap<String, String>,
    ) {
        match v {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    let key = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    flatten(&key, v, out);
                }
            }
            other => {
                out.insert(prefix.to_string(), other.to_string());
            }
        }
    }
    let flat: Vec<(FormulationKind, std::collections::BTreeMap<String, String>)> = configs
        .iter()
        .map(|(f, c)| {
            let mut m = std::collections::BTreeMap::new();
            if let Ok(v) = toml::Value::try_from(c) {
                flatten("", &v, &mut m);
            }
            (*f, m)
        })
        .collect();
    let solver_key =
        |k: &str| k == "solver" || k.starts_with("clarabel.") || k.starts_with("osqp.");
    let keys: std::collections::BTreeSet<&String> =
        flat.iter().flat_map(|(_, m)| m.keys()).collect();
    keys.into_iter()
        .filter(|k| !solver_key(k))
        .filter_map(|k| {
            let values: Vec<(String, String)> = flat
                .iter()
                .map(|(f, m)| {
                    (
                        f.name().to_string(),
                        m.get(k).cloned().unwrap_or_else(|| "—".to_string()),
                    )
                })
                .collect();
            let first = &values[0].1;
            values
                .iter()
                .any(|(_, v)| v != first)
                .then(|| SettingDifference {
                    key: k.clone(),
                    values,
                })
        })
        .collect()
}

/// Where the comparison is, for a progress display.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress<'a> {
    /// Index of the current run (0-based).
    pub run: usize,
    /// Number of runs.
    pub runs: usize,
    /// The scenario of the current run.
    pub scenario: &'a str,
    /// Its formulation and solver.
    pub combination: Combination,
    /// Simulation steps done over all runs.
    pub steps_done: u64,
    /// Simulation steps of all runs.
    pub steps_total: u64,
}

fn steps_of(sc: &Scenario) -> u64 {
    (sc.file.duration_s / sc.sim.dt_s).round() as u64
}

/// Runs every scenario with every combination; `progress` is called every 100 simulation steps.
pub fn run(
    scenarios: &[Scenario],
    combinations: &[Combination],
    options: CompareOptions,
    mut progress: impl FnMut(Progress<'_>),
) -> Result<CompareReport, CompareError> {
    for sc in scenarios {
        options.validate(sc)?;
    }
    let scenarios: Vec<Scenario> = if options.quick {
        scenarios.iter().map(quick).collect()
    } else {
        scenarios.to_vec()
    };
    let runs = scenarios.len() * combinations.len();
    let steps_total: u64 = scenarios.iter().map(steps_of).sum::<u64>() * combinations.len() as u64;
    let mut steps_before = 0;
    let mut rows = Vec::with_capacity(runs);
    for (i, sc) in scenarios.iter().enumerate() {
        for (j, &combination) in combinations.iter().enumerate() {
            let run = i * combinations.len() + j;
            let row = run_case(sc, combination, options, |done| {
                progress(Progress {
                    run,
                    runs,
                    scenario: &sc.file.name,
                    combination,
                    steps_done: steps_before + done,
                    steps_total,
                })
            })?;
            steps_before += steps_of(sc);
            rows.push(row);
        }
    }
    let mut configs: Vec<(FormulationKind, PushingControllerConfig)> = Vec::new();
    if let Some(sc) = scenarios.first() {
        for &c in combinations {
            if configs.iter().any(|(f, _)| *f == c.formulation) {
                continue;
            }
            if let Some(p) = with_combination(sc, c)?.pushing {
                configs.push((c.formulation, p));
            }
        }
    }
    Ok(CompareReport {
        quick: options.quick,
        violation_tolerance: VIOLATION_TOLERANCE,
        motion_filter_cutoff_hz: options.motion_filter_cutoff_hz,
        rows,
        setting_differences: setting_differences(&configs),
    })
}

/// The first step of each channel of a segment profile: (forward, yaw).
fn command_steps(sc: &Scenario) -> [Option<(f64, f64, f64, f64)>; 2] {
    let mut found = [None, None];
    let Some(CommandProfile::Segments { segments, .. }) = &sc.file.command else {
        return found;
    };
    let mut prev = (0.0, 0.0);
    for (k, s) in segments.iter().enumerate() {
        let end = segments
            .get(k + 1)
            .map_or(sc.file.duration_s, |n| n.from_s.min(sc.file.duration_s));
        if s.ramp_s == 0.0 && s.from_s < sc.file.duration_s {
            let dv = s.v_m_s != prev.0;
            let dw = s.omega_rad_s != prev.1;
            if dv && !dw && found[0].is_none() {
                found[0] = Some((s.from_s, end, prev.0, s.v_m_s));
            }
            if dw && !dv && found[1].is_none() {
                found[1] = Some((s.from_s, end, prev.1, s.omega_rad_s));
            }
        }
        prev = (s.v_m_s, s.omega_rad_s);
    }
    found
}

fn response(samples: &[(f64, f64)], step: Option<(f64, f64, f64, f64)>) -> Option<StepResponse> {
    let (at_s, end_s, from, to) = step?;
    let window: Vec<(f64, f64)> = samples
        .iter()
        .copied()
        .filter(|(t, _)| *t < end_s)
        .collect();
    let m = step_metrics(&window, at_s, from, to);
    Some(StepResponse {
        at_s,
        from,
        to,
        t90_s: m.t90_s,
        overshoot_pct: m.overshoot_pct,
    })
}

/// A 2nd-order Butterworth low-pass run forward then backward (zero phase), each pass started
/// in steady state at its first sample.
pub fn zero_phase_low_pass(x: &[f64], cutoff_hz: f64, sample_rate_hz: f64) -> Vec<f64> {
    if x.is_empty() || !(cutoff_hz > 0.0 && cutoff_hz < sample_rate_hz / 2.0) {
        return x.to_vec();
    }
    let k = (std::f64::consts::PI * cutoff_hz / sample_rate_hz).tan();
    let norm = 1.0 / (1.0 + std::f64::consts::SQRT_2 * k + k * k);
    let b0 = k * k * norm;
    let (b1, b2) = (2.0 * b0, b0);
    let a1 = 2.0 * (k * k - 1.0) * norm;
    let a2 = (1.0 - std::f64::consts::SQRT_2 * k + k * k) * norm;
    let pass = |input: &mut dyn Iterator<Item = f64>, first: f64| -> Vec<f64> {
        let (mut x1, mut x2, mut y1, mut y2) = (first, first, first, first);
        input
            .map(|x0| {
                let y0 = b0 * x0 + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2;
                (x2, x1, y2, y1) = (x1, x0, y1, y0);
                y0
            })
            .collect()
    };
    let forward = pass(&mut x.iter().copied(), x[0]);
    let last = forward[forward.len() - 1];
    let mut backward = pass(&mut forward.iter().rev().copied(), last);
    backward.reverse();
    backward
}

/// Central differences (one-sided at the ends) of samples `dt_s` apart.
pub fn derivative(x: &[f64], dt_s: f64) -> Vec<f64> {
    let n = x.len();
    (0..n)
        .map(|i| match (i.checked_sub(1), (i + 1 < n).then_some(i + 1)) {
            (Some(a), Some(b)) => (x[b] - x[a]) / (2.0 * dt_s),
            (None, Some(b)) => (x[b] - x[i]) / dt_s,
            (Some(a), None) => (x[i] - x[a]) / dt_s,
            (None, None) => 0.0,
        })
        .collect()
}

fn peak_and_rms(magnitudes: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut peak, mut sum, mut n) = (0.0_f64, 0.0, 0usize);
    for m in magnitudes {
        peak = peak.max(m);
        sum += m * m;
        n += 1;
    }
    (peak, (sum / n.max(1) as f64).sqrt())
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// The filtered derivative of each of two channels.
fn filtered_rate(channels: [&[f64]; 2], dt_s: f64, cutoff_hz: f64) -> Vec<[f64; 2]> {
    let fs = 1.0 / dt_s;
    let d: Vec<Vec<f64>> = channels
        .iter()
        .map(|c| derivative(&zero_phase_low_pass(c, cutoff_hz, fs), dt_s))
        .collect();
    d[0].iter().zip(&d[1]).map(|(a, b)| [*a, *b]).collect()
}

/// Runs one scenario (as given: `options.quick` is applied by [`run`]) with one combination;
/// `progress(steps_done)` every 100 simulation steps.
pub fn run_case(
    sc: &Scenario,
    combination: Combination,
    options: CompareOptions,
    mut progress: impl FnMut(u64),
) -> Result<CompareRow, CompareError> {
    options.validate(sc)?;
    let cutoff_hz = options.motion_filter_cutoff_hz;
    let sc = with_combination(sc, combination)?;
    let mut probe = Probe::new(&sc)?;
    let dt = sc.sim.dt_s;
    let every = (STEP_SAMPLE_PERIOD_S / dt).round().max(1.0) as u64;
    let (mut speed, mut yaw_rate) = (Vec::new(), Vec::new());
    let (mut vel_x, mut vel_y) = (Vec::new(), Vec::new());
    let (mut lean_x, mut lean_y) = (Vec::new(), Vec::new());
    let (mut err_v2, mut err_w2, mut samples) = (0.0, 0.0, 0u64);
    let mut lean_achieved_peak_rad = 0.0_f64;
    let mut times = Vec::new();
    let (mut lean_cmd_peak, mut lean_rate_cmd_peak) = (0.0_f64, 0.0_f64);
    let mut prev_lean = [0.0; 2];
    let (mut violation_ticks, mut bound_active_ticks, mut solver_failures) = (0, 0, 0);
    let mut failure_statuses: Vec<(SolveStatus, u64)> = Vec::new();
    let (mut twin_mismatch_ticks, mut twin_first_mismatch_s) = (0, None);
    let mut worst: Option<(f64, usize)> = None;
    loop {
        let tick = match probe.step() {
            ProbeStep::Finished => break,
            ProbeStep::Stepped(tick) => tick,
        };
        let r = probe.runner();
        let st = r.sim().state();
        let chair = st.chair;
        let cmd = r.shaped_command();
        let ev = cmd.v_m_s - chair.speed.forward_m_s;
        let ew = cmd.omega_rad_s - chair.speed.yaw_rate_rad_s;
        err_v2 += ev * ev;
        err_w2 += ew * ew;
        samples += 1;
        let (sn, cs) = chair.heading_rad.sin_cos();
        vel_x.push(chair.speed.forward_m_s * cs);
        vel_y.push(chair.speed.forward_m_s * sn);
        let com = r.sim().plant().com_lean_rad(st);
        lean_x.push(com[0]);
        lean_y.push(com[1]);
        lean_achieved_peak_rad = lean_achieved_peak_rad.max(com[0].abs().max(com[1].abs()));
        if r.steps_done() % every == 0 {
            speed.push((st.time_s, chair.speed.forward_m_s));
            yaw_rate.push((st.time_s, chair.speed.yaw_rate_rad_s));
        }
        if r.steps_done() % 100 == 0 {
            progress(r.steps_done());
        }
        let Some(tick) = tick else { continue };
        times.push(tick.step_time_s);
        if !tick.twin_matches {
            twin_mismatch_ticks += 1;
            twin_first_mismatch_s.get_or_insert(tick.input.time_s);
        }
        let out = &tick.output;
        let lean = out.balance.com_lean_rad;
        lean_cmd_peak = lean_cmd_peak.max(lean[0].abs().max(lean[1].abs()));
        let rate = (lean[0] - prev_lean[0])
            .abs()
            .max((lean[1] - prev_lean[1]).abs())
            / probe.setup().dt_s();
        lean_rate_cmd_peak = lean_rate_cmd_peak.max(rate);
        prev_lean = lean;
        let failed = out.status == PushingStatus::SolverFallback || !out.solve_status.usable();
        if failed {
            solver_failures += 1;
            match failure_statuses
                .iter_mut()
                .find(|(s, _)| *s == out.solve_status)
            {
                Some((_, n)) => *n += 1,
                None => failure_statuses.push((out.solve_status, 1)),
            }
        } else if out.status != PushingStatus::TrackerStale {
            // a stale tick repeats the last output: its rows were counted on that tick
            if let Some((row, amount)) = out.worst_row {
                let margin = -amount;
                if amount > VIOLATION_TOLERANCE {
                    violation_ticks += 1;
                }
                // an equality row (the MPC's dynamics) is always "at its bound": only an
                // inequality row counts as an active bound
                let equality = probe.controller().qp().row_is_equality(row);
                if !equality && margin <= VIOLATION_TOLERANCE {
                    bound_active_ticks += 1;
                }
                if worst.is_none_or(|(m, _)| margin < m) {
                    worst = Some((margin, row));
                }
            }
        }
    }
    let r = probe.runner();
    let chair_accel = filtered_rate([&vel_x, &vel_y], dt, cutoff_hz);
    let ax: Vec<f64> = chair_accel.iter().map(|a| a[0]).collect();
    let ay: Vec<f64> = chair_accel.iter().map(|a| a[1]).collect();
    let chair_jerk = filtered_rate([&ax, &ay], dt, cutoff_hz);
    let (accel_peak, accel_rms) = peak_and_rms(chair_accel.iter().map(|a| a[0].hypot(a[1])));
    let (jerk_peak, jerk_rms) = peak_and_rms(chair_jerk.iter().map(|a| a[0].hypot(a[1])));
    let (lean_rate_peak, _) = peak_and_rms(
        filtered_rate([&lean_x, &lean_y], dt, cutoff_hz)
            .iter()
            .map(|a| a[0].abs().max(a[1].abs())),
    );
    times.sort_by(f64::total_cmp);
    let [fwd, yaw] = command_steps(&sc);
    let n = samples.max(1) as f64;
    Ok(CompareRow {
        scenario: sc.file.name.clone(),
        combination,
        duration_s: r.sim().state().time_s,
        forward_step: response(&speed, fwd),
        yaw_step: response(&yaw_rate, yaw),
        rms_forward_error_m_s: (err_v2 / n).sqrt(),
        rms_yaw_error_rad_s: (err_w2 / n).sqrt(),
        chair_accel_peak_m_s2: accel_peak,
        chair_accel_rms_m_s2: accel_rms,
        chair_jerk_peak_m_s3: jerk_peak,
        chair_jerk_rms_m_s3: jerk_rms,
        lean_commanded_peak_rad: lean_cmd_peak,
        lean_achieved_peak_rad,
        lean_rate_commanded_peak_rad_s: lean_rate_cmd_peak,
        lean_rate_achieved_peak_rad_s: lean_rate_peak,
        ticks: times.len() as u64,
        violation_ticks,
        bound_active_ticks,
        worst_margin: worst.map(|w| w.0),
        worst_row: worst.map(|w| probe.controller().row_label(w.1).to_string()),
        solve_time_p50_s: percentile(&times, 0.5),
        solve_time_p99_s: percentile(&times, 0.99),
        solve_time_max_s: times.last().copied().unwrap_or(0.0),
        solver_failures,
        failure_statuses,
        fell: r.summary().fallen,
        twin_mismatch_ticks,
        twin_first_mismatch_s,
    })
}

/// Column headers and units of [`format_table`].
const HEADERS: [&str; 25] = [
    "scenario",
    "formulation",
    "solver",
    "t90 v s",
    "ovs v %",
    "t90 ω s",
    "ovs ω %",
    "rms e_v m/s",
    "rms e_ω rad/s",
    "a pk m/s²",
    "a rms m/s²",
    "j pk m/s³",
    "j rms m/s³",
    "Φ cmd pk rad",
    "Φ pk rad",
    "Φ̇ cmd pk rad/s",
    "Φ̇ pk rad/s",
    "viol ticks",
    "active ticks",
    "worst margin",
    "worst row",
    "p50 µs",
    "p99 µs",
    "max µs",
    "fail",
];

/// The table as text: one line per row, then `fell` per run only if some run fell (no
/// column for a figure that is the same everywhere), then a legend.
pub fn format_table(report: &CompareReport) -> String {
    let step = |s: &Option<StepResponse>| match s {
        None => ("n/a".to_string(), "n/a".to_string()),
        Some(s) => (
            s.t90_s.map_or("never".into(), |t| format!("{t:.2}")),
            format!("{:.1}", s.overshoot_pct),
        ),
    };
    let mut cells: Vec<Vec<String>> = Vec::new();
    let any_fell = report.rows.iter().any(|r| r.fell);
    let any_mismatch = report.rows.iter().any(|r| r.twin_mismatch_ticks > 0);
    let mut headers: Vec<&str> = HEADERS.to_vec();
    if any_fell {
        headers.push("fell");
    }
    if any_mismatch {
        headers.push("twin≠ ticks");
    }
    cells.push(headers.iter().map(|h| h.to_string()).collect());
    for r in &report.rows {
        let (t90v, ovsv) = step(&r.forward_step);
        let (t90w, ovsw) = step(&r.yaw_step);
        let mut line = vec![
            r.scenario.clone(),
            r.combination.formulation.name().to_string(),
            r.combination.solver.name().to_string(),
            t90v,
            ovsv,
            t90w,
            ovsw,
            format!("{:.4}", r.rms_forward_error_m_s),
            format!("{:.4}", r.rms_yaw_error_rad_s),
            format!("{:.3}", r.chair_accel_peak_m_s2),
            format!("{:.3}", r.chair_accel_rms_m_s2),
            format!("{:.2}", r.chair_jerk_peak_m_s3),
            format!("{:.3}", r.chair_jerk_rms_m_s3),
            format!("{:.4}", r.lean_commanded_peak_rad),
            format!("{:.4}", r.lean_achieved_peak_rad),
            format!("{:.3}", r.lean_rate_commanded_peak_rad_s),
            format!("{:.3}", r.lean_rate_achieved_peak_rad_s),
            r.violation_ticks.to_string(),
            r.bound_active_ticks.to_string(),
            r.worst_margin.map_or("—".into(), |m| format!("{m:.1e}")),
            r.worst_row.clone().unwrap_or_else(|| "—".into()),
            format!("{:.1}", r.solve_time_p50_s * 1e6),
            format!("{:.1}", r.solve_time_p99_s * 1e6),
            format!("{:.1}", r.solve_time_max_s * 1e6),
            if r.failure_statuses.is_empty() {
                r.solver_failures.to_string()
            } else {
                let kinds: Vec<String> = r
                    .failure_statuses
                    .iter()
                    .map(|(s, n)| format!("{n} {s:?}"))
                    .collect();
                format!("{} ({})", r.solver_failures, kinds.join(", "))
            },
        ];
        if any_fell {
            line.push(if r.fell { "FELL" } else { "no" }.into());
        }
        if any_mismatch {
            line.push(match r.twin_first_mismatch_s {
                Some(t) => format!("{} (from {t:.2} s)", r.twin_mismatch_ticks),
                None => "0".into(),
            });
        }
        cells.push(line);
    }
    let cols = cells[0].len();
    let width: Vec<usize> = (0..cols)
        .map(|c| {
            cells
                .iter()
                .map(|l| l[c].chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut out = String::new();
    for line in &cells {
        let mut text = String::new();
        for (c, cell) in line.iter().enumerate() {
            let pad = " ".repeat(width[c] - cell.chars().count());
            // names left-aligned, numbers right-aligned
            if c < 3 || c == 20 || c == 24 {
                text.push_str(&format!("{cell}{pad}  "));
            } else {
                text.push_str(&format!("{pad}{cell}  "));
            }
        }
        out.push_str(text.trim_end());
        out.push('\n');
    }
    if !any_fell {
        out.push_str("no run fell\n");
    }
    if let Some(first) = report.setting_differences.first() {
        let names: Vec<&str> = first.values.iter().map(|(f, _)| f.as_str()).collect();
        out.push_str(&format!(
            "settings that differ between the formulations ({}; everything else is shared):\n",
            names.join(" / ")
        ));
        for d in &report.setting_differences {
            let vals: Vec<&str> = d.values.iter().map(|(_, v)| v.as_str()).collect();
            out.push_str(&format!("  {}: {}\n", d.key, vals.join(" / ")));
        }
    }
    if any_mismatch {
        out.push_str(
            "twin≠ ticks: ticks on which the timed twin's output differed from the runner's \
             controller's (a solver that is not deterministic: docs/benchmark.md); from then on the \
             timing is of a near copy\n",
        );
    }
    out.push_str(&format!(
        "t90/ovs: first forward (v) and yaw-rate (ω) step of the command, from the chair's truth at \
         100 Hz (n/a: no such step{}); rms e: shaped command − chair truth, 1 kHz;\n\
         a, j: horizontal acceleration and jerk of the chair's rear-axle midpoint (truth, zero-phase \
         2nd-order Butterworth at {} Hz before each differentiation); Φ: CoM lean, largest \
         |component| (cmd: the controller's command, else the simulated robot's; Φ̇ filtered the \
         same way);\n\
         viol ticks: ticks with a constraint row beyond its bound (an equality: residual) by more \
         than {:.0e}; active ticks: ticks whose worst row is an inequality at its bound; worst \
         margin: smallest b − Az over the run, in the row's unit (— : no rows); p50/p99/max: wall \
         time of the pushing controller's step (the only non-deterministic columns); fail: ticks \
         with a failed solve{}\n",
        if report.quick {
            " in the quick window"
        } else {
            ""
        },
        report.motion_filter_cutoff_hz,
        report.violation_tolerance,
        if report.quick {
            format!("; --quick: first {QUICK_DURATION_S} s of each scenario")
        } else {
            String::new()
        }
    ));
    out
}

/// A panel: title, the value of a row (`None`: nothing to draw), and whether its axis is
/// logarithmic.
type Metric = (&'static str, fn(&CompareRow) -> Option<f64>, bool);

const PLOTTED: [Metric; 6] = [
    (
        "t90 of the forward step (s)",
        |r| r.forward_step.and_then(|s| s.t90_s),
        false,
    ),
    (
        "RMS yaw-rate error (rad/s)",
        |r| Some(r.rms_yaw_error_rad_s),
        false,
    ),
    (
        "peak chair acceleration (m/s²)",
        |r| Some(r.chair_accel_peak_m_s2),
        false,
    ),
    (
        "peak chair jerk (m/s³)",
        |r| Some(r.chair_jerk_peak_m_s3),
        false,
    ),
    (
        "peak commanded CoM lean (rad)",
        |r| Some(r.lean_commanded_peak_rad),
        false,
    ),
    (
        "p99 solve time (µs, log scale)",
        |r| Some(r.solve_time_p99_s * 1e6),
        true,
    ),
];

/// One colour per combination (matplotlib's tab10; they repeat beyond ten combinations).
const COLORS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// A PNG of six figures of the table as grouped horizontal bars: one group per scenario, one
/// colour per formulation / solver.
pub fn plot_report(report: &CompareReport, path: &Path) -> Result<(), PlotError> {
    crate::plots::register_font();
    let err = |e: Box<dyn std::error::Error>| PlotError {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    let mut scenarios: Vec<&str> = Vec::new();
    let mut combos: Vec<Combination> = Vec::new();
    for r in &report.rows {
        if !scenarios.contains(&r.scenario.as_str()) {
            scenarios.push(&r.scenario);
        }
        if !combos.contains(&r.combination) {
            combos.push(r.combination);
        }
    }
    let draw = || -> Result<(), Box<dyn std::error::Error>> {
        let root = BitMapBackend::new(path, (1800, 1500)).into_drawing_area();
        root.fill(&WHITE)?;
        let title = if report.quick {
            format!("formulation × solver comparison (--quick: first {QUICK_DURATION_S} s)")
        } else {
            "formulation × solver comparison".to_string()
        };
        let root = root.titled(&title, ("sans-serif", 24))?;
        let areas = root.split_evenly((3, 2));
        let groups = scenarios.len().max(1) as f64;
        let bar_h = 0.7 / combos.len().max(1) as f64;
        for (p, (area, (name, value, log))) in areas.iter().zip(PLOTTED).enumerate() {
            // the plotted coordinate: the value, or its log10 on a log panel
            let coord = |r: &CompareRow| {
                value(r)
                    .filter(|v| v.is_finite() && (!log || *v > 0.0))
                    .map(|v| if log { v.log10() } else { v })
            };
            let (lo, hi) = if log {
                let (a, b) = report
                    .rows
                    .iter()
                    .filter_map(coord)
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                        (a.min(v), b.max(v))
                    });
                if a.is_finite() {
                    (a.floor(), b.ceil().max(a.floor() + 1.0))
                } else {
                    (0.0, 1.0)
                }
            } else {
                let b = report.rows.iter().filter_map(coord).fold(0.0, f64::max);
                (0.0, b.max(1e-9) * 1.1)
            };
            let mut chart = ChartBuilder::on(area)
                .caption(name, ("sans-serif", 18))
                .margin(10)
                .x_label_area_size(30)
                .y_label_area_size(10)
                .build_cartesian_2d(lo..hi, 0.0..groups)?;
            let tick_label = |x: &f64| {
                if log {
                    format!("{}", 10f64.powf(*x))
                } else {
                    format!("{x}")
                }
            };
            chart
                .configure_mesh()
                .disable_y_mesh()
                .y_labels(0)
                .x_label_formatter(&tick_label)
                .label_style(("sans-serif", 12))
                .draw()?;
            let text_x = lo + (hi - lo) * 0.005;
            for (g, sc) in scenarios.iter().enumerate() {
                // groups top to bottom in table order
                let top = groups - g as f64;
                chart.draw_series(std::iter::once(Text::new(
                    sc.to_string(),
                    (text_x, top - 0.04),
                    ("sans-serif", 13),
                )))?;
            }
            for (c, combo) in combos.iter().enumerate() {
                let color = COLORS[c % COLORS.len()];
                let bars: Vec<Rectangle<(f64, f64)>> = report
                    .rows
                    .iter()
                    .filter(|r| r.combination == *combo)
                    .filter_map(|r| {
                        let g = scenarios.iter().position(|s| *s == r.scenario)?;
                        let v = coord(r)?;
                        let y0 = groups - g as f64 - 0.22 - (c as f64 + 1.0) * bar_h;
                        Some(Rectangle::new(
                            [(lo, y0), (v, y0 + bar_h * 0.9)],
                            color.filled(),
                        ))
                    })
                    .collect();
                // a figure the run does not have (no such step, or never reached)
                let missing: Vec<Text<'_, (f64, f64), String>> = report
                    .rows
                    .iter()
                    .filter(|r| r.combination == *combo && coord(r).is_none())
                    .filter_map(|r| {
                        let g = scenarios.iter().position(|s| *s == r.scenario)?;
                        let y = groups - g as f64 - 0.22 - c as f64 * bar_h;
                        Some(Text::new(
                            "n/a".to_string(),
                            (text_x, y),
                            ("sans-serif", 11).into_font().color(&color),
                        ))
                    })
                    .collect();
                chart.draw_series(missing)?;
                let series = chart.draw_series(bars)?;
                if p == 0 {
                    series.label(combo.label()).legend(move |(x, y)| {
                        Rectangle::new([(x, y - 5), (x + 14, y + 5)], color.filled())
                    });
                }
            }
            if p == 0 {
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::LowerRight)
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 13))
                    .draw()?;
            }
        }
        root.present()?;
        Ok(())
    };
    draw().map_err(err)
}
