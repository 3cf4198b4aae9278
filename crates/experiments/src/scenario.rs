//! Scenario files (`config/scenarios/*.toml`): what to simulate, for how long, with which seed,
//! disturbances and faults. Paths inside are relative to the repository root (the directory
//! holding `config/`).

use std::path::{Path, PathBuf};

use attendant_control::lowlevel::LowLevelConfig;
use attendant_model::robot::RobotDescription;
use attendant_model::wheelchair::{WheelchairConfig, WheelchairModel};
use attendant_sim::{Disturbance, Fault, SimConfig};
use serde::{Deserialize, Serialize};

/// Why a scenario could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// File could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// TOML did not parse (missing/unknown field, wrong type).
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// A value is out of range.
    #[error("{path}: field `{field}`: {reason}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The field.
        field: String,
        /// Why.
        reason: String,
    },
    /// A referenced model failed to load.
    #[error(transparent)]
    Model(#[from] attendant_model::ModelError),
    /// The simulator rejected the setup.
    #[error(transparent)]
    Sim(#[from] attendant_sim::SimError),
    /// The controllers rejected the setup.
    #[error(transparent)]
    Control(#[from] attendant_control::ControlError),
}

/// Initial conditions beyond the default upright start.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Initial {
    /// Initial lean toward +x away from equilibrium (CoM over the ball), degrees.
    #[serde(default)]
    pub lean_x_deg: f64,
    /// Initial lean toward +y away from equilibrium, degrees.
    #[serde(default)]
    pub lean_y_deg: f64,
}

/// Log settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogSettings {
    /// Rate of the plant-state and 3D-scene messages, Hz.
    pub state_rate_hz: f64,
    /// Output directory (the log is `DIR/NAME.mcap`).
    pub dir: String,
}

impl Default for LogSettings {
    fn default() -> Self {
        Self {
            state_rate_hz: 100.0,
            dir: "out".to_string(),
        }
    }
}

/// A scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Name (used for the log file).
    pub name: String,
    /// What the scenario shows.
    pub description: String,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Seed of every random number (sensor noise).
    pub seed: u64,
    /// Robot description TOML.
    pub robot: String,
    /// Wheelchair preset TOML; absent = the robot alone.
    #[serde(default)]
    pub wheelchair: Option<String>,
    /// Low-level controller config TOML.
    pub lowlevel: String,
    /// Simulator settings (defaults: 1 kHz semi-implicit Euler, default sensors).
    #[serde(default)]
    pub sim: Option<SimConfig>,
    /// Initial conditions.
    #[serde(default)]
    pub initial: Initial,
    /// Disturbances.
    #[serde(default)]
    pub disturbances: Vec<Disturbance>,
    /// Sensor faults.
    #[serde(default)]
    pub faults: Vec<Fault>,
    /// Logging.
    #[serde(default)]
    pub log: LogSettings,
    /// Velocity command source (absent: no command, the robot holds its place).
    #[serde(default)]
    pub command: Option<crate::command::CommandProfile>,
    /// Limits of the shaped command.
    #[serde(default = "default_limits")]
    pub command_limits: attendant_control::command::CommandLimits,
    /// Windows in which the command stream is lost.
    #[serde(default)]
    pub command_dropouts: Vec<crate::command::Dropout>,
    /// Wheelchair-pushing controller config TOML (absent: the command drives the balancer's
    /// station keeping).
    #[serde(default)]
    pub pushing: Option<String>,
    /// Where the pushing controller's wheelchair parameters come from.
    #[serde(default)]
    pub parameters: ParameterSource,
    /// Online-identification config TOML, read when `parameters` is `ekf` or `rls` (absent:
    /// [`DEFAULT_IDENTIFICATION`]).
    #[serde(default)]
    pub identification: Option<String>,
}

/// The identification config a scenario with `parameters = "ekf"` or `"rls"` reads unless it
/// names another.
pub const DEFAULT_IDENTIFICATION: &str = "config/controller/identification.toml";

/// Keys an identification file must not set: the scenario, the wheelchair and the robot files
/// own them (a second copy could disagree), as `(table, key, owner)`.
const IDENTIFICATION_OWNED_KEYS: [(&str, &str, &str); 5] = [
    ("", "estimator", "the scenario's `parameters`"),
    (
        "ekf",
        "rear_track_m",
        "the wheelchair file's geometry.rear_track_m",
    ),
    ("ekf", "gravity_m_s2", "the robot file's gravity_m_s2"),
    (
        "rls",
        "rear_track_m",
        "the wheelchair file's geometry.rear_track_m",
    ),
    ("rls", "gravity_m_s2", "the robot file's gravity_m_s2"),
];

/// Parses an identification config (`path` only for messages) and completes it with the values
/// other files own: the estimator `kind`, the chair's rear track and the robot's gravity.
pub fn parse_identification(
    text: &str,
    path: &Path,
    kind: attendant_estimation::identification::ChairEstimatorKind,
    rear_track_m: f64,
    gravity_m_s2: f64,
) -> Result<attendant_estimation::identification::IdentificationConfig, ScenarioError> {
    let parse = |message: String| ScenarioError::Parse {
        path: path.to_path_buf(),
        message,
    };
    let mut table: toml::Table = toml::from_str(text).map_err(|e| parse(e.to_string()))?;
    for (section, key, owner) in IDENTIFICATION_OWNED_KEYS {
        let present = if section.is_empty() {
            table.contains_key(key)
        } else {
            table
                .get(section)
                .and_then(|v| v.as_table())
                .is_some_and(|t| t.contains_key(key))
        };
        if present {
            let field = if section.is_empty() {
                key.to_string()
            } else {
                format!("{section}.{key}")
            };
            return Err(ScenarioError::Invalid {
                path: path.to_path_buf(),
                field,
                reason: format!("is set by {owner}, not here"),
            });
        }
    }
    let kind_name = match kind {
        attendant_estimation::identification::ChairEstimatorKind::Ekf => "ekf",
        attendant_estimation::identification::ChairEstimatorKind::Rls => "rls",
    };
    table.insert("estimator".into(), toml::Value::String(kind_name.into()));
    for section in ["ekf", "rls"] {
        // a missing section is left missing: the parser names it
        if let Some(t) = table.get_mut(section).and_then(|v| v.as_table_mut()) {
            t.insert("rear_track_m".into(), toml::Value::Float(rear_track_m));
            t.insert("gravity_m_s2".into(), toml::Value::Float(gravity_m_s2));
        }
    }
    let cfg: attendant_estimation::identification::IdentificationConfig = table
        .try_into()
        .map_err(|e: toml::de::Error| parse(e.to_string()))?;
    cfg.validate().map_err(|e| ScenarioError::Invalid {
        path: path.to_path_buf(),
        field: e.field,
        reason: e.reason,
    })?;
    Ok(cfg)
}

/// Source of the wheelchair parameters φ̂ the pushing controller uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ParameterSource {
    /// The truth model's parameters (an oracle, for comparisons).
    #[default]
    Truth,
    /// The paper's initial guess φ₀ = [60, 0, 0, 30, 0.001], never updated.
    Initial,
    /// Identified online by the EKF.
    Ekf,
    /// Identified online by recursive least squares.
    Rls,
}

/// Paper's top speeds (0.45 m/s, 0.3 rad/s), comfort acceleration 0.35 m/s², 0.3 s timeout.
pub fn default_limits() -> attendant_control::command::CommandLimits {
    attendant_control::command::CommandLimits {
        max_speed_m_s: 0.45,
        max_yaw_rate_rad_s: 0.3,
        max_accel_m_s2: 0.35,
        max_yaw_accel_rad_s2: 0.3,
        max_jerk_m_s3: 1.0,
        max_yaw_jerk_rad_s3: 1.0,
        timeout_s: 0.3,
    }
}

impl ScenarioFile {
    /// `name — description`, cut to 100 characters (plot titles).
    pub fn description_short(&self) -> String {
        let full = format!("{} — {}", self.name, self.description);
        if full.chars().count() > 100 {
            let cut: String = full.chars().take(97).collect();
            format!("{cut}...")
        } else {
            full
        }
    }
}

/// A loaded scenario with its models.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The file's content.
    pub file: ScenarioFile,
    /// Where it was read from.
    pub path: PathBuf,
    /// Repository root the paths are relative to.
    pub root: PathBuf,
    /// The robot.
    pub robot: RobotDescription,
    /// The wheelchair, if any.
    pub wheelchair: Option<WheelchairModel>,
    /// Low-level controller config.
    pub lowlevel: LowLevelConfig,
    /// Simulator config.
    pub sim: SimConfig,
    /// Pushing controller config, if any.
    pub pushing: Option<attendant_control::pushing::PushingControllerConfig>,
    /// Online-identification config when `file.parameters` is `ekf` or `rls`, completed with
    /// the estimator kind, the loaded chair's rear track and the robot's gravity (the runner
    /// takes both again from [`Scenario::wheelchair`] and [`Scenario::robot`], which a caller
    /// may replace). Read whenever a chair is present; used only with a pushing controller.
    pub identification: Option<attendant_estimation::identification::IdentificationConfig>,
}

/// Reads a pushing config (`config/controller/pushing_<formulation>.toml`) layered over the
/// shared settings its `shared` key names (a path from the repository `root`;
/// `PushingControllerConfig::from_toml_layers`). Not validated here: the caller validates it
/// with what else it knows.
pub fn load_pushing_config(
    root: &Path,
    path: &Path,
) -> Result<attendant_control::pushing::PushingControllerConfig, ScenarioError> {
    use attendant_control::pushing::PushingControllerConfig;
    let parse = |p: &Path, message: String| ScenarioError::Parse {
        path: p.to_path_buf(),
        message,
    };
    let own = read(path)?;
    let shared =
        match PushingControllerConfig::shared_settings_path(&own).map_err(|m| parse(path, m))? {
            Some(rel) => Some(read(&root.join(rel))?),
            None => None,
        };
    PushingControllerConfig::from_toml_layers(&own, shared.as_deref())
        .map(|(cfg, _)| cfg)
        .map_err(|m| parse(path, m))
}

/// The estimator a parameter source runs (`None`: the parameters are given, not identified).
fn estimator_kind(
    parameters: ParameterSource,
) -> Option<attendant_estimation::identification::ChairEstimatorKind> {
    use attendant_estimation::identification::ChairEstimatorKind;
    match parameters {
        ParameterSource::Ekf => Some(ChairEstimatorKind::Ekf),
        ParameterSource::Rls => Some(ChairEstimatorKind::Rls),
        ParameterSource::Truth | ParameterSource::Initial => None,
    }
}

/// The identification config for `parameters` (`None` unless it is identified online): the
/// file `identification` (from `root`; [`DEFAULT_IDENTIFICATION`] if `None`) completed with the
/// chair's rear track and the robot's gravity, its interval-mean window checked against one
/// pushing tick at `rate_hz` of sensor frames `dt_s` apart.
fn identification_config(
    root: &Path,
    identification: Option<&str>,
    parameters: ParameterSource,
    chair: &attendant_model::wheelchair::WheelchairModel,
    robot: &RobotDescription,
    rate_hz: f64,
    dt_s: f64,
) -> Result<Option<attendant_estimation::identification::IdentificationConfig>, ScenarioError> {
    use attendant_estimation::identification::ChairEstimatorKind;
    let Some(kind) = estimator_kind(parameters) else {
        return Ok(None);
    };
    let ip = root.join(identification.unwrap_or(DEFAULT_IDENTIFICATION));
    let text = read(&ip)?;
    let cfg = parse_identification(
        &text,
        &ip,
        kind,
        chair.config().geometry.rear_track_m,
        robot.config.gravity_m_s2,
    )?;
    // an interval mean is one pushing tick of sensor frames: another window would average over
    // the wrong span without saying so
    let sampling = match kind {
        ChairEstimatorKind::Ekf => cfg.ekf.wrench_sampling,
        ChairEstimatorKind::Rls => cfg.rls.wrench_sampling,
    };
    let frames = (1.0 / (rate_hz * dt_s)).round().max(1.0) as usize;
    if sampling == attendant_estimation::chair::WrenchSampling::IntervalMean
        && cfg.wrench.window_samples != frames
    {
        return Err(ScenarioError::Invalid {
            path: ip,
            field: "wrench.window_samples".into(),
            reason: format!(
                "is {} but one pushing tick ({rate_hz} Hz) is {frames} sensor frames at dt {dt_s} \
                 s, which `wrench_sampling = \"interval_mean\"` needs",
                cfg.wrench.window_samples
            ),
        });
    }
    Ok(Some(cfg))
}

fn read(path: &Path) -> Result<String, ScenarioError> {
    std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Finds the repository root: the nearest ancestor of `start` containing `config/`.
pub fn find_root(start: &Path) -> PathBuf {
    let mut p = start.to_path_buf();
    loop {
        if p.join("config").is_dir() {
            return p;
        }
        if !p.pop() {
            return PathBuf::from(".");
        }
    }
}

impl Scenario {
    /// Loads a scenario file and everything it references; every error names its file and field.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = read(path)?;
        let file: ScenarioFile = toml::from_str(&text).map_err(|e| ScenarioError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let abs = path.canonicalize().unwrap_or_else(|_| path.to_path_buf());
        let root = find_root(abs.parent().unwrap_or(Path::new(".")));
        Self::from_file(file, path, &root)
    }

    /// Where the controller gets its chair parameters: `parameters` replaces the scenario's and
    /// the identification config is rebuilt for it (the scenario's `identification` file or
    /// [`DEFAULT_IDENTIFICATION`], for this scenario's chair, robot and rates), as the loader
    /// builds it.
    pub fn set_parameters(&mut self, parameters: ParameterSource) -> Result<(), ScenarioError> {
        let Some(chair) = self.wheelchair.as_ref() else {
            return Err(ScenarioError::Invalid {
                path: self.path.clone(),
                field: "parameters".into(),
                reason: "online identification needs a wheelchair".into(),
            });
        };
        let rate_hz = self
            .pushing
            .as_ref()
            .map_or(crate::runner::COMMAND_RATE_HZ, |p| p.rate_hz);
        self.identification = identification_config(
            &self.root,
            self.file.identification.as_deref(),
            parameters,
            chair,
            &self.robot,
            rate_hz,
            self.sim.dt_s,
        )?;
        self.file.parameters = parameters;
        Ok(())
    }

    /// Builds from an already-parsed file; `path` only for messages, `root` for relative paths.
    pub fn from_file(file: ScenarioFile, path: &Path, root: &Path) -> Result<Self, ScenarioError> {
        let invalid = |field: &str, reason: String| ScenarioError::Invalid {
            path: path.to_path_buf(),
            field: field.to_string(),
            reason,
        };
        if !(file.duration_s > 0.0 && file.duration_s <= 3600.0) {
            return Err(invalid(
                "duration_s",
                format!("must be in (0, 3600] s, got {}", file.duration_s),
            ));
        }
        if file.name.is_empty() || file.name.contains(['/', '\\']) {
            return Err(invalid(
                "name",
                "must be a non-empty file-name-safe string".into(),
            ));
        }
        for (k, v) in [
            ("initial.lean_x_deg", file.initial.lean_x_deg),
            ("initial.lean_y_deg", file.initial.lean_y_deg),
        ] {
            if !(v.is_finite() && v.abs() <= 15.0) {
                return Err(invalid(k, format!("must be within ±15°, got {v}")));
            }
        }
        if !(file.log.state_rate_hz > 0.0 && file.log.state_rate_hz <= 1000.0) {
            return Err(invalid(
                "log.state_rate_hz",
                format!("must be in (0, 1000] Hz, got {}", file.log.state_rate_hz),
            ));
        }
        // a push: a window that starts at or after 0 and lasts, forces finite and ≤ 500 N
        let push_ok = |start_s: f64, duration_s: f64, force_n: &[f64]| {
            start_s >= 0.0
                && duration_s > 0.0
                && force_n.iter().all(|f| f.is_finite() && f.abs() <= 500.0)
        };
        for (k, d) in file.disturbances.iter().enumerate() {
            let ok = match *d {
                Disturbance::BodyPush {
                    start_s,
                    duration_s,
                    force_i_n,
                    height_m,
                } => push_ok(start_s, duration_s, &force_i_n) && (0.0..=2.0).contains(&height_m),
                Disturbance::ChairPush {
                    start_s,
                    duration_s,
                    force_w_n,
                } => push_ok(start_s, duration_s, &force_w_n),
                Disturbance::HandPush {
                    side,
                    start_s,
                    duration_s,
                    force_i_n,
                } => side < 2 && push_ok(start_s, duration_s, &force_i_n),
                Disturbance::LoadChange { at_s, mass } => {
                    at_s >= 0.0
                        && mass.total_mass_kg > 0.0
                        && mass.total_mass_kg <= 250.0
                        && mass.yaw_inertia_com_kg_m2 > 0.0
                }
                Disturbance::FloorChange {
                    at_s,
                    rolling_resistance_scale,
                } => {
                    at_s >= 0.0
                        && at_s.is_finite()
                        && rolling_resistance_scale > 0.0
                        && rolling_resistance_scale <= 10.0
                }
            };
            if !ok {
                return Err(invalid(
                    &format!("disturbances[{k}]"),
                    format!("impossible values: {d:?}"),
                ));
            }
        }
        for (k, f) in file.faults.iter().enumerate() {
            let ok = match *f {
                Fault::Dropout {
                    start_s,
                    duration_s,
                    ..
                } => start_s >= 0.0 && duration_s > 0.0,
                Fault::ImuBias { start_s, bias_rad } => {
                    start_s >= 0.0 && bias_rad.iter().all(|b| b.is_finite() && b.abs() < 0.2)
                }
            };
            if !ok {
                return Err(invalid(
                    &format!("faults[{k}]"),
                    format!("impossible values: {f:?}"),
                ));
            }
        }
        if let Some(c) = &file.command {
            c.validate().map_err(|e| invalid("command", e))?;
        }
        file.command_limits
            .validate()
            .map_err(|e| invalid(&format!("command_limits.{}", e.field), e.reason))?;
        for (k, d) in file.command_dropouts.iter().enumerate() {
            if !(d.start_s >= 0.0 && d.duration_s > 0.0) {
                return Err(invalid(
                    &format!("command_dropouts[{k}]"),
                    format!("impossible window {d:?}"),
                ));
            }
        }
        let robot = RobotDescription::load(&root.join(&file.robot))?;
        let wheelchair = match &file.wheelchair {
            Some(p) => Some(WheelchairModel::new(
                WheelchairConfig::load(&root.join(p))?,
                robot.config.gravity_m_s2,
            )?),
            None => None,
        };
        let ll_path = root.join(&file.lowlevel);
        let ll_text = read(&ll_path)?;
        let mut lowlevel: LowLevelConfig =
            toml::from_str(&ll_text).map_err(|e| ScenarioError::Parse {
                path: ll_path.clone(),
                message: e.to_string(),
            })?;
        lowlevel.validate().map_err(|e| ScenarioError::Invalid {
            path: ll_path.clone(),
            field: e.field,
            reason: e.reason,
        })?;
        let sim = file.sim.unwrap_or_default();
        sim.validate()?;
        let pushing = match &file.pushing {
            Some(p) => {
                if wheelchair.is_none() {
                    return Err(invalid("pushing", "needs a wheelchair".into()));
                }
                let pp = root.join(p);
                let cfg = load_pushing_config(root, &pp)?;
                cfg.validate().map_err(|e| ScenarioError::Invalid {
                    path: pp.clone(),
                    field: e.field,
                    reason: e.reason,
                })?;
                // simulation is replayable: a wall-clock limit would make a run depend on the
                // machine's load (the iteration limit stays)
                let mut cfg = cfg;
                cfg.clarabel.time_limit_s = f64::INFINITY;
                // the arm impedance the formulation is tuned with
                lowlevel.impedance = cfg.arms.applied_to(&lowlevel.impedance);
                lowlevel.validate().map_err(|e| ScenarioError::Invalid {
                    path: pp.clone(),
                    field: format!("arms ({})", e.field),
                    reason: e.reason,
                })?;
                Some(cfg)
            }
            None => None,
        };
        let rate_hz = pushing
            .as_ref()
            .map_or(crate::runner::COMMAND_RATE_HZ, |p| p.rate_hz);
        let identification = match (estimator_kind(file.parameters), &wheelchair) {
            (Some(_), Some(chair)) => identification_config(
                root,
                file.identification.as_deref(),
                file.parameters,
                chair,
                &robot,
                rate_hz,
                sim.dt_s,
            )?,
            (Some(_), None) => {
                return Err(invalid(
                    "parameters",
                    "online identification needs a wheelchair".into(),
                ));
            }
            (None, _) => None,
        };
        if identification.is_none() && file.identification.is_some() {
            return Err(invalid(
                "identification",
                "is read only with parameters = \"ekf\" or \"rls\"".into(),
            ));
        }
        Ok(Self {
            file,
            path: path.to_path_buf(),
            root: root.to_path_buf(),
            robot,
            wheelchair,
            lowlevel,
            sim,
            pushing,
            identification,
        })
    }
}
