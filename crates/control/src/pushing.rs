//! The wheelchair-pushing controller (Sec. IV): at 100 Hz, from the chair's tracked motion, the
//! shaped velocity command and the identified parameters, it computes the CoM lean command Φ
//! (a formulation from `attendant-problems`, solved by the closed form or Clarabel) and the
//! end-effector targets and heading (steering, Sec. IV-B) for the low-level loops.

use attendant_interface::{ChairTracking, Sample};
use attendant_model::FieldError;
use attendant_model::validate::{non_negative, positive};
use attendant_model::wheelchair::{InertialParameters, WheelchairGeometry, WheelchairSpeed};
use attendant_problems::mpc::{LeanResponse, Mpc, MpcConfig, PredictionState, SteeringLimits};
use attendant_problems::pushing::{
    Baseline, Constrained, PushingConfig, PushingDecision, PushingFormulation, PushingInput,
    demand_with_accel,
};
use serde::{Deserialize, Serialize};

use crate::balance::BalanceCommand;
use crate::command::ShapedCommand;
use crate::error::ControlError;
use crate::impedance::{EeTarget, ImpedanceConfig};
use crate::solver::{ClarabelConfig, ClarabelQp, ClosedForm, QpSolver, SolveResult, SolveStatus};
use crate::steering::{Steering, SteeringConfig, SteeringOutput, ee_targets_t_m};

/// Which formulation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FormulationKind {
    /// The paper's law with only its errata corrected and nothing added: the steady-state
    /// demand (Eq. 16, no acceleration term), the unconstrained least squares (Eq. 20) and the
    /// steering law (Eq. 21–22); every addition of this controller must be off in its config
    /// ([`PushingControllerConfig::validate`] refuses one that is on). The row that shows what
    /// the additions buy.
    Paper,
    /// The paper's unconstrained quasi-static least squares (Eq. 20) with this controller's
    /// additions (velocity feedback, governors, feed-forwards; docs/pushing.md).
    Baseline,
    /// Lean, lean-rate, acceleration, arm-force and workspace constraints, acceleration term.
    Constrained,
    /// Linearized MPC over a horizon: lean response and chair dynamics, lean and steering
    /// commands as decisions, comfort costs (`docs/mpc.md`).
    Mpc,
}

impl FormulationKind {
    /// Every formulation, in the order benchmarks and the suite report them.
    pub const ALL: [FormulationKind; 4] = [
        FormulationKind::Paper,
        FormulationKind::Baseline,
        FormulationKind::Constrained,
        FormulationKind::Mpc,
    ];

    /// Short name (as in the config files).
    pub fn name(self) -> &'static str {
        match self {
            FormulationKind::Paper => "paper",
            FormulationKind::Baseline => "baseline",
            FormulationKind::Constrained => "constrained",
            FormulationKind::Mpc => "mpc",
        }
    }

    /// Whether `solver` solves this formulation exactly (the closed form ignores inequality
    /// rows, so it is exact only for the unconstrained baseline).
    pub fn solved_exactly_by(self, solver: SolverKind) -> bool {
        solver != SolverKind::ClosedForm
            || matches!(self, FormulationKind::Paper | FormulationKind::Baseline)
    }
}

/// Which solver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SolverKind {
    /// `z = −P⁻¹q` (ignores inequality rows; the status says if one is violated).
    ClosedForm,
    /// Clarabel, updated in place.
    Clarabel,
    /// OSQP, updated in place and warm-started (needs the `osqp` feature).
    Osqp,
}

impl SolverKind {
    /// Every solver this build has (OSQP only with the `osqp` feature).
    pub const AVAILABLE: &'static [SolverKind] = &[
        SolverKind::ClosedForm,
        SolverKind::Clarabel,
        #[cfg(feature = "osqp")]
        SolverKind::Osqp,
    ];

    /// Short name (as in the config files).
    pub fn name(self) -> &'static str {
        match self {
            SolverKind::ClosedForm => "closed_form",
            SolverKind::Clarabel => "clarabel",
            SolverKind::Osqp => "osqp",
        }
    }
}

pub use attendant_problems::pushing::PushingTuning;

/// Configuration of the pushing controller (`config/controller/pushing_*.toml`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PushingControllerConfig {
    /// Formulation.
    pub formulation: FormulationKind,
    /// Solver.
    pub solver: SolverKind,
    /// Rate, Hz (paper: 100).
    pub rate_hz: f64,
    /// Weights and limits.
    pub tuning: PushingTuning,
    /// Steering.
    pub steering: SteeringConfig,
    /// Velocity feedback into the demanded acceleration `a_d = q̈_cmd + K (q̇_cmd − q̇)`,
    /// [1/s for v, 1/s for ω].
    pub velocity_feedback_per_s: [f64; 2],
    /// Integral of the velocity error into the demanded acceleration, [1/s², 1/s²]; removes
    /// the steady-state error that unmodelled friction (Coulomb rolling resistance) leaves.
    pub velocity_integral_per_s2: [f64; 2],
    /// Largest acceleration the integral may contribute [m/s², rad/s²].
    pub velocity_integral_limit: [f64; 2],
    /// Distance from the ball centre to the chair's rear-axle midpoint along the robot's x, m.
    pub standoff_axle_m: f64,
    /// Move the hand targets with the commanded lean: each target is shifted by
    /// `z sin φ` per axis (z its height above the ball centre, φ the commanded CoM lean), i.e.
    /// it stays where the leaning body carries the shoulders, so leaning back to brake does not
    /// stretch the arms (which pulled an arm onto its shoulder stop and its force onto the
    /// handle) and leaning in to push does not fold them. docs/pushing.md.
    pub targets_lean_with_body: bool,
    /// Share (0 … 1) of the force the plan expects each hand to deliver that is given to it as
    /// a feed-forward ([`EeTarget::force_h_n`]): `s k φc` per arm in {T} (Eq. 15, k =
    /// `force_per_lean_n_per_rad`, φc the commanded CoM lean). With 1 a hand carrying the
    /// planned force stays at its target instead of `F / K` from it, so the arm's posture does
    /// not stretch toward its shoulder stop when the robot pulls or brakes a heavy chair. 0 (the
    /// default): the paper's impedance (Eq. 3–4) alone. docs/pushing.md "Force feed-forward".
    #[serde(default)]
    pub hand_force_feedforward: f64,
    /// Below this commanded forward speed v_b the balancer's ball-velocity reference gains the
    /// lateral velocity of the robot's orbit about the rear-axle midpoint,
    /// `−ω s (1 − |v|/v_b)` (s = `standoff_axle_m`), m/s. ω is the chair's measured yaw rate
    /// capped at the command's magnitude (0 when they disagree in sign): turning in place the
    /// robot must move sideways at ω s, and without it the balancer's velocity term leans
    /// against that motion; faded out with speed, where the chair's own forward motion carries
    /// the turn (docs/pushing.md "Orbit feed-forward"). Typical 0.05–0.2. Absent: off.
    #[serde(default)]
    pub orbit_feedforward_below_m_s: Option<f64>,
    /// Two yaw velocity integrals, one learned while turning in place and one at speed,
    /// blended by the orbit's fade `1 − |v|/v_b` (v_b = `orbit_feedforward_below_m_s`): each
    /// regime misses a different yaw moment (at speed the model's `m p_x v ω` asks for more than
    /// the chair needs; in place the casters' scrub for more than the model has), and one
    /// integral learned at speed wound the in-place turn down (docs/pushing.md). Default off.
    #[serde(default)]
    pub yaw_integral_per_regime: bool,
    /// Splits the at-speed yaw integral into a straight-line part θ₀ and a part θ₁ per unit of
    /// commanded turn rate, ω_ref (rad/s) being that unit: the yaw term becomes
    /// `K_i (θ₀ + θ₁ ω_cmd/ω_ref)`; θ₀ learns `(1 − min(|ω_cmd|/ω_ref, 1)) e` (driving
    /// straight), θ₁ learns `(ω_cmd/ω_ref) e` (e the yaw-rate error). A turn misses moments odd
    /// in ω (the model's `m p_x v ω`, bearing friction), straight driving others (a lateral CoM
    /// offset, uneven rolling resistance): one integral carried a turn's value into the straight
    /// drive after it (docs/pushing.md "Split yaw integral"). Typical 0.1–0.3. Absent: one
    /// at-speed integral.
    #[serde(default)]
    pub yaw_integral_turn_rate_rad_s: Option<f64>,
    /// Conditional integration of the velocity integral per axis [forward, yaw] (shipped for the
    /// quasi-static formulations; off for the MPC, whose integral is its disturbance estimate):
    /// an error is not integrated while the last tick's planned wrench fell
    /// short of its demand by more than `anti_windup_shortfall` in the error's direction (a
    /// bound held the lean). On for yaw: turning the occupied chair in place from rest the
    /// lateral lean sat on its bound while the casters swivelled, the integral wound, and the
    /// chair overshot (20 % → 6.8 %). Off forward: there the constrained formulation's
    /// acceleration bound holds the wrench short by design, and gating its integral slowed the
    /// last 10 % of a step (load change t90 1.56 → 2.29 s). docs/pushing.md.
    pub anti_windup: [bool; 2],
    /// Shortfall [N, N·m] of the planned wrench below the demand that counts as saturated.
    pub anti_windup_shortfall: [f64; 2],
    /// Largest lead of the tracked command over the measured chair speeds [m/s, rad/s]: the
    /// shaped command may ask for at most `lead` more speed than the chair has in the commanded
    /// direction (its acceleration dropped while held; [`lead_limited`]) — a reference
    /// governor. A chair that cannot follow (heavy, stuck on its casters, or beyond what the
    /// lean can push) otherwise lets the command run away from it, and the velocity feedback, its integral and the balancer's
    /// command-referenced velocity term wind up together; in the constraint suite that toppled
    /// the robot with 93–148 kg payloads (docs/constraint-suite.md). Typical 0.1–0.3 m/s,
    /// 0.15–0.4 rad/s. Absent: no governor.
    #[serde(default)]
    pub command_lead_limit: Option<[f64; 2]>,
    /// The balancer's forward ball-velocity reference is the tracked chair's speed plus the
    /// command's lead over it clamped to ± `p / m` (m the chair mass the controller uses), N·s:
    /// the chair momentum by which the robot may lead it; within the lead the reference is the
    /// command exactly. With the command as reference a heavy chair's lag — or the ball's
    /// non-minimum-phase swing against it — let the balancer's velocity term lean the robot
    /// beyond the pushing lean, into the arms (150–163 N per arm pulling a 160 kg chair; 80 N
    /// limit). Shipped 9 (0.11 m/s for the 79 kg chair, the command for chairs under 45 kg);
    /// 6 slowed the identified runs' occupied step; typical 5–15. Absent: the command.
    /// docs/pushing.md.
    #[serde(default)]
    pub ball_velocity_lead_n_s: Option<f64>,
    /// Time constant with which the robot's heading reference turns to face the chair's
    /// rear-axle midpoint, s; 0 = at once (each tick the reference jumps to the measured
    /// bearing, the balancer's yaw loop doing the smoothing). With τ > 0 the reference advances
    /// by the commanded yaw rate and closes `dt/τ` of the bearing (within
    /// `heading_bearing_band_rad`) each tick, so the robot's own lateral sway — the ball's
    /// non-minimum-phase swing when the lateral lean changes, which at once turned the body
    /// the wrong way and then 35 % past the command — is not turned into body yaw, and the
    /// hand targets, which turn with the reference, stop swinging the chair. The chair's
    /// measured yaw rate as the feed-forward instead made the robot chase the chair (empty yaw
    /// overshoot 28 → 46 %). docs/pushing.md "Heading reference". Typical 0.2–1 when on.
    /// Default 0.
    #[serde(default)]
    pub heading_bearing_time_constant_s: f64,
    /// The part of the bearing within ± this band is closed with
    /// `heading_bearing_time_constant_s`, the part beyond it at once, rad: the filter is for
    /// the robot's own sway of a few degrees, not for a chair that has turned away (closing
    /// 20–40° with τ lets a heavy chair spin under the hands, the grasp force many times its
    /// limit). Typical 0.015–0.1. Default 0.0524 (3°).
    #[serde(default = "default_heading_bearing_band")]
    pub heading_bearing_band_rad: f64,
    /// How far the chair's heading in {T} may lie beyond the one the steering asks (−β) before
    /// the robot stops turning further away from it, rad (the heading guard). Beyond it the
    /// heading reference's increment — the commanded yaw rate and the bearing's closure — and
    /// the balancer's yaw-rate feed-forward are dropped when they would widen the gap, and a turn
    /// that would take the chair's heading in {T} beyond the β limit (or this band, if wider) is
    /// held as well: a heavy chair that does not turn (rolling resistance on an off-centre load)
    /// is not left behind by a robot turning at the command, its hands dragged from their
    /// targets. A normal turn holds the chair some 0.05–0.1 rad behind the hands, so the band
    /// must lie above that (docs/pushing.md "Heading guard and veer governor"). Typical
    /// 0.15–0.3. Absent: off.
    #[serde(default)]
    pub relative_heading_band_rad: Option<f64>,
    /// The part of the axle's bearing beyond ± this is closed even while the heading guard
    /// (`relative_heading_band_rad`) holds the rest, rad: the guard keeps the robot from
    /// turning away from a lagging chair, not from facing it. Typical 0.05–0.2; default 0.1.
    #[serde(default = "default_guard_bearing_limit")]
    pub guard_bearing_limit_rad: f64,
    /// How far the heading reference may lead the measured body yaw, rad. The yaw drive's PD
    /// saturates at `yaw_torque_limit / yaw_kp` (20 / 200 = 0.1 rad), and the arms, whose
    /// targets turn with the reference, can out-pull it (two hands at the 80 N limit 0.4 m ahead
    /// of the yaw axis: ≈ 64 N·m against 20 N·m); a reference that runs on past a body that
    /// cannot follow stores the difference in the arms' springs, and the body is then whipped
    /// round with the chair (docs/pushing.md "Heading lead limit"). Typical 0.1–0.3. Absent:
    /// off.
    #[serde(default)]
    pub heading_lead_limit_rad: Option<f64>,
    /// The forward command slows down while the chair veers: with the chair's heading in {T}
    /// `gap` beyond −β, the tracked forward command (and its acceleration feed-forward) is
    /// scaled by `s`, which moves at `veer_slowdown_rate_per_s` toward
    /// `clamp((b₁ − |gap|)/(b₁ − b₀), 0, 1)` for this `[b₀, b₁]`, rad. A heavy chair on an
    /// off-centre load yaws against the command while it is pushed (the rolling resistance of
    /// its more loaded wheel), and neither the lateral lean (bounded) nor β (held by
    /// `steering.lead_limit_deg`) turns it back; stopping the push removes that moment and the
    /// hands' couple realigns the chair (docs/pushing.md "Heading guard and veer governor").
    /// Typical [0.1, 0.3]. Absent: off.
    #[serde(default)]
    pub veer_slowdown_rad: Option<[f64; 2]>,
    /// How fast the veer scale `s` moves, 1/s (1: from full command to a stop in 1 s).
    #[serde(default = "default_veer_rate")]
    pub veer_slowdown_rate_per_s: f64,
    /// Holds the chair's heading while the command asks for no turn: the command gains
    /// `clamp(K e, ±ω_max)` for the error e between the heading held and the chair's measured
    /// one ([`HeadingHold`]). Without it only the yaw *rate* is tracked, and a shove that turns
    /// the chair leaves it turned. Absent: off.
    #[serde(default)]
    pub heading_hold: Option<HeadingHold>,
    /// The arms' impedance settings this formulation is tuned with (each set field replaces
    /// the low-level configuration's for runs of this formulation); empty: the low-level
    /// configuration as it is.
    #[serde(default)]
    pub arms: ArmImpedanceOverride,
    /// A tracker sample older than this is stale, s.
    pub tracker_timeout_s: f64,
    /// When the optimizer fails, the lean decays toward zero at this rate, rad/s (never faster
    /// than `tuning.lean_rate_limit_rad_s`).
    pub fallback_lean_decay_rad_s: f64,
    /// Clarabel settings.
    pub clarabel: ClarabelConfig,
    /// OSQP settings (defaults if absent; used with `solver = "osqp"`).
    #[serde(default)]
    pub osqp: crate::solver::OsqpConfig,
    /// The predictive formulation (required with `formulation = "mpc"`).
    #[serde(default)]
    pub mpc: Option<MpcSection>,
}

/// `[heading_hold]`: the chair's heading held to the integral of the commanded yaw rate.
///
/// A sideways shove on the robot drags the handles sideways, and the chair, which cannot slide
/// at its axle, yaws about it by the shift over the handle offset (0.1 m at d = 0.12 m is
/// 0.8 rad); a yaw-rate loop sees only the rate while it happens and leaves the heading where
/// the shove put it. The hold closes the heading while the command asks for no turn (its yaw
/// rate and goal zero): the reference θ_ref is the heading at the end of the last commanded turn,
/// and the command gains `clamp(K wrap(θ_ref − θ), ±ω_max)`. During a commanded turn θ_ref
/// follows the chair: the turn's rate is what the command asks, and making up its lag once the
/// stick is released would keep the chair turning after the operator stopped it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeadingHold {
    /// K: the heading error's return rate, 1/s (1/K its time constant; typical 0.5–2).
    pub gain_per_s: f64,
    /// ω_max: the largest yaw rate the correction adds to the command, rad/s (passenger
    /// comfort and the arms' reach; typical 0.1–0.3).
    pub max_rate_rad_s: f64,
    /// Largest heading error held, rad: beyond it the reference is drawn along with the chair,
    /// so a turn the chair could not make (stuck, or turned by hand further than this) is not
    /// made up later. Typical 0.5–1.5.
    pub max_error_rad: f64,
}

impl HeadingHold {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), FieldError> {
        positive("heading_hold.gain_per_s", self.gain_per_s)?;
        positive("heading_hold.max_rate_rad_s", self.max_rate_rad_s)?;
        positive("heading_hold.max_error_rad", self.max_error_rad)
    }
}

/// `[mpc]`: the predictive formulation and how the controller feeds it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpcSection {
    /// The formulation (horizon, lean-response model, weights).
    pub problem: MpcConfig,
    /// Gains of the lean observer that gives the MPC its initial lean state: each tick the
    /// fitted lean response predicts [φ, φ̇] from the applied command, then the measured CoM
    /// lean corrects it, `φ += L₀ e`, `φ̇ += L₁ e / dt` (e = measured − predicted; 0 … 1).
    pub lean_observer_gain: [f64; 2],
}

impl PushingControllerConfig {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), FieldError> {
        positive("rate_hz", self.rate_hz)?;
        self.tuning.validate().map_err(|e| e.within("tuning"))?;
        self.steering.validate().map_err(|e| e.within("steering"))?;
        for k in 0..2 {
            non_negative(
                &format!("velocity_feedback_per_s[{k}]"),
                self.velocity_feedback_per_s[k],
            )?;
        }
        positive("standoff_axle_m", self.standoff_axle_m)?;
        if let Some(vb) = self.orbit_feedforward_below_m_s {
            positive("orbit_feedforward_below_m_s", vb)?;
        }
        non_negative(
            "heading_bearing_time_constant_s",
            self.heading_bearing_time_constant_s,
        )?;
        non_negative("heading_bearing_band_rad", self.heading_bearing_band_rad)?;
        if let Some(b) = self.relative_heading_band_rad {
            positive("relative_heading_band_rad", b)?;
        }
        non_negative("guard_bearing_limit_rad", self.guard_bearing_limit_rad)?;
        if let Some(l) = self.heading_lead_limit_rad {
            positive("heading_lead_limit_rad", l)?;
        }
        let ff = self.hand_force_feedforward;
        if !(0.0..=1.0).contains(&ff) {
            return Err(FieldError::new(
                "hand_force_feedforward",
                format!("is a share of the planned force, 0 … 1, got {ff}"),
            ));
        }
        if let Some([b0, b1]) = self.veer_slowdown_rad {
            non_negative("veer_slowdown_rad[0]", b0)?;
            positive("veer_slowdown_rad[1]", b1)?;
            if b1 <= b0 {
                return Err(FieldError::new(
                    "veer_slowdown_rad",
                    format!("needs b0 < b1, got [{b0}, {b1}]"),
                ));
            }
            positive("veer_slowdown_rate_per_s", self.veer_slowdown_rate_per_s)?;
        }
        if let Some(w) = self.yaw_integral_turn_rate_rad_s {
            positive("yaw_integral_turn_rate_rad_s", w)?;
        }
        for k in 0..2 {
            non_negative(
                &format!("anti_windup_shortfall[{k}]"),
                self.anti_windup_shortfall[k],
            )?;
        }
        if let Some(lead) = self.command_lead_limit {
            for (k, l) in lead.iter().enumerate() {
                positive(&format!("command_lead_limit[{k}]"), *l)?;
            }
        }
        if let Some(p) = self.ball_velocity_lead_n_s {
            non_negative("ball_velocity_lead_n_s", p)?;
        }
        if let Some(h) = &self.heading_hold {
            h.validate()?;
        }
        if self.formulation == FormulationKind::Paper {
            self.validate_paper()?;
        }
        positive("tracker_timeout_s", self.tracker_timeout_s)?;
        positive("fallback_lean_decay_rad_s", self.fallback_lean_decay_rad_s)?;
        self.osqp
            .validate()
            .map_err(|e| FieldError::new("osqp", e.to_string()))?;
        match (&self.mpc, self.formulation) {
            (None, FormulationKind::Mpc) => Err(FieldError::new(
                "mpc",
                "formulation = \"mpc\" needs an [mpc] section",
            )),
            (Some(m), _) => {
                m.problem.validate().map_err(|e| e.within("mpc.problem"))?;
                for (k, g) in m.lean_observer_gain.iter().enumerate() {
                    if !(g.is_finite() && (0.0..=1.0).contains(g)) {
                        return Err(FieldError::new(
                            format!("mpc.lean_observer_gain[{k}]"),
                            format!("must be in [0, 1], got {g}"),
                        ));
                    }
                }
                Ok(())
            }
            (None, _) => Ok(()),
        }
    }
}

/// The key of a pushing config that names the file of settings it is layered over.
pub const SHARED_KEY: &str = "shared";

impl PushingControllerConfig {
    /// The settings file a pushing config's TOML is layered over (its `shared` key: a path from
    /// the repository root), if it names one; an error if `own` is not TOML or the key is not a
    /// string.
    pub fn shared_settings_path(own: &str) -> Result<Option<String>, String> {
        let table: toml::Table = toml::from_str(own).map_err(|e| e.to_string())?;
        match table.get(SHARED_KEY) {
            None => Ok(None),
            Some(toml::Value::String(p)) => Ok(Some(p.clone())),
            Some(other) => Err(format!("`{SHARED_KEY}` must be a path, got {other}")),
        }
    }

    /// Parses a pushing config: the TOML `own` layered over `shared` (the settings every
    /// formulation shares, `config/controller/pushing_shared.toml`) — a key in `own` replaces the
    /// same key of `shared`, tables merge key by key. The merged table is parsed with every
    /// field checked (an unknown key in either file is an error); `validate` is the caller's.
    /// Returns the config and the shared keys `own` replaced (dotted; the shipped files replace
    /// none, `pushing_controller.rs::the_shared_settings_are_layered_under_each_formulations_file`).
    pub fn from_toml_layers(
        own: &str,
        shared: Option<&str>,
    ) -> Result<(Self, Vec<String>), String> {
        fn merge(base: &mut toml::Table, top: toml::Table, prefix: &str, over: &mut Vec<String>) {
            for (k, v) in top {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                match (base.get_mut(&k), v) {
                    (Some(toml::Value::Table(b)), toml::Value::Table(t)) => {
                        merge(b, t, &key, over);
                    }
                    (Some(_), v) => {
                        over.push(key);
                        base.insert(k, v);
                    }
                    (None, v) => {
                        base.insert(k, v);
                    }
                }
            }
        }
        let mut top: toml::Table = toml::from_str(own).map_err(|e| e.to_string())?;
        top.remove(SHARED_KEY);
        let mut merged = match shared {
            Some(text) => {
                let base: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
                if base.contains_key(SHARED_KEY) {
                    return Err(format!(
                        "the shared settings cannot name settings of their own (`{SHARED_KEY}`)"
                    ));
                }
                base
            }
            None => toml::Table::new(),
        };
        let mut overridden = Vec::new();
        merge(&mut merged, top, "", &mut overridden);
        let cfg: Self = toml::Value::Table(merged)
            .try_into()
            .map_err(|e: toml::de::Error| e.to_string())?;
        Ok((cfg, overridden))
    }

    /// The `paper` formulation has no additions: every one must be off (named in the error).
    fn validate_paper(&self) -> Result<(), FieldError> {
        let on = |field: &str, what: &str| {
            Err(FieldError::new(
                field,
                format!(
                    "formulation = \"paper\" is the paper's law without additions: {what} \
                     must be off"
                ),
            ))
        };
        if self.velocity_feedback_per_s != [0.0; 2] {
            return on("velocity_feedback_per_s", "velocity feedback ([0, 0])");
        }
        if self.velocity_integral_per_s2 != [0.0; 2] {
            return on("velocity_integral_per_s2", "the velocity integral ([0, 0])");
        }
        if self.targets_lean_with_body {
            return on(
                "targets_lean_with_body",
                "carrying the targets with the lean",
            );
        }
        if self.hand_force_feedforward != 0.0 {
            return on(
                "hand_force_feedforward",
                "the hands' force feed-forward (0)",
            );
        }
        if self.orbit_feedforward_below_m_s.is_some() {
            return on(
                "orbit_feedforward_below_m_s",
                "the orbit feed-forward (absent)",
            );
        }
        if self.yaw_integral_per_regime || self.yaw_integral_turn_rate_rad_s.is_some() {
            return on("yaw_integral_per_regime", "the split yaw integral");
        }
        if self.command_lead_limit.is_some() {
            return on("command_lead_limit", "the command governor (absent)");
        }
        if self.ball_velocity_lead_n_s.is_some() {
            return on(
                "ball_velocity_lead_n_s",
                "the velocity-reference lead (absent)",
            );
        }
        if self.heading_bearing_time_constant_s != 0.0 {
            return on(
                "heading_bearing_time_constant_s",
                "the heading reference's filter (0)",
            );
        }
        if self.relative_heading_band_rad.is_some() {
            return on("relative_heading_band_rad", "the heading guard (absent)");
        }
        if self.heading_lead_limit_rad.is_some() {
            return on("heading_lead_limit_rad", "the heading lead limit (absent)");
        }
        if self.veer_slowdown_rad.is_some() {
            return on("veer_slowdown_rad", "the veer governor (absent)");
        }
        if self.steering.lead_limit_deg.is_some() {
            return on("steering.lead_limit_deg", "β's lead limit (absent)");
        }
        if self.steering.hold_below_m_s != 0.0 {
            return on("steering.hold_below_m_s", "holding β at low speed (0)");
        }
        if self.heading_hold.is_some() {
            return on("heading_hold", "the heading hold (absent)");
        }
        if self.mpc.is_some() {
            return on("mpc", "the [mpc] section");
        }
        Ok(())
    }
}

fn default_guard_bearing_limit() -> f64 {
    0.1
}

fn default_veer_rate() -> f64 {
    1.0
}

fn default_heading_bearing_band() -> f64 {
    3f64.to_radians()
}

/// Low-level arm impedance settings a formulation is tuned with: each field set replaces the
/// low-level configuration's [`ImpedanceConfig`] field for runs of that formulation.
///
/// Why a formulation would: Eq. 4's inertia shaping also scales the hands' static stiffness to
/// `Λ M̄_d⁻¹ K̄_d` (≈ 120–1150 N/m at the grasp posture for the configured 600, and not diagonal
/// in {H}); without it the hands hold `K̄_d` itself (docs/impedance.md "Static stiffness"). The
/// MPC's arm-force and workspace rows plan with `K̄_d`; it runs the unshaped law with its own
/// stiffness and damping (config/controller/pushing_mpc.toml). The quasi-static formulations
/// keep the low-level configuration.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmImpedanceOverride {
    /// [`ImpedanceConfig::inertia_shaping`].
    #[serde(default)]
    pub inertia_shaping: Option<bool>,
    /// [`ImpedanceConfig::stiffness_n_per_m`], N/m per axis [x, y, z] of {H}.
    #[serde(default)]
    pub stiffness_n_per_m: Option<[f64; 3]>,
    /// [`ImpedanceConfig::damping_n_s_per_m`], N·s/m per axis.
    #[serde(default)]
    pub damping_n_s_per_m: Option<[f64; 3]>,
}

impl ArmImpedanceOverride {
    /// `cfg` with every set field replaced (validate the result with
    /// [`ImpedanceConfig::validate`]).
    pub fn applied_to(&self, cfg: &ImpedanceConfig) -> ImpedanceConfig {
        let mut out = *cfg;
        if let Some(v) = self.inertia_shaping {
            out.inertia_shaping = v;
        }
        if let Some(v) = self.stiffness_n_per_m {
            out.stiffness_n_per_m = v;
        }
        if let Some(v) = self.damping_n_s_per_m {
            out.damping_n_s_per_m = v;
        }
        out
    }
}

/// The robot's numbers the controller needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotPushParams {
    /// Mass above the ball, kg.
    pub mass_kg: f64,
    /// CoM distance from the ball centre, m.
    pub com_distance_m: f64,
    /// Ball radius, m.
    pub ball_radius_m: f64,
    /// Gravity, m/s².
    pub gravity_m_s2: f64,
    /// Arm impedance stiffness [x, y], N/m.
    pub impedance_stiffness_n_per_m: [f64; 2],
}

/// One tick's input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushingControllerInput {
    /// Robot clock, s.
    pub time_s: f64,
    /// Wheelchair tracker.
    pub chair: Sample<ChairTracking>,
    /// Shaped velocity command.
    pub command: ShapedCommand,
    /// Identified parameters.
    pub params: InertialParameters,
    /// Measured hand positions [left, right] in the current target frame {T} (from the arms'
    /// forward kinematics), m; `None` if unknown.
    pub hands_t_m: Option<[[f64; 3]; 2]>,
    /// Heading of the current target frame {T} in {I} (the last commanded body yaw), rad.
    pub frame_yaw_rad: f64,
    /// Measured body yaw in {I} (the IMU's, fresh), rad; `None` if unknown (the heading
    /// reference is then not held to it, `heading_lead_limit_rad`).
    pub body_yaw_rad: Option<f64>,
    /// Measured CoM lean [x, y] in the heading frame (the balancer's estimate), rad; `None` if
    /// unknown (the MPC's lean observer then runs on its model alone).
    pub com_lean_rad: Option<[f64; 2]>,
}

/// Where the chair is relative to the robot, from where the hands hold its handles.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ChairRelative {
    /// Rear-axle midpoint in {T}, m.
    pub axle_t_m: [f64; 2],
    /// Bearing of the axle midpoint from the ball centre in {T}, rad.
    pub bearing_rad: f64,
    /// Chair heading in {T}, rad (so the measured β is its negative).
    pub heading_t_rad: f64,
}

/// The chair's pose relative to the robot from the hand positions: the handles are at
/// `(−d, ±l_h/2)` in {W}, so the chair's x axis is the left→right hand vector turned +90°, and
/// the axle midpoint is d ahead of the hands' midpoint.
pub fn chair_from_hands(hands_t_m: &[[f64; 3]; 2], handle_offset_m: f64) -> Option<ChairRelative> {
    let (l, r) = (hands_t_m[0], hands_t_m[1]);
    let u = [r[0] - l[0], r[1] - l[1]];
    let n = u[0].hypot(u[1]);
    if !(n.is_finite() && n > 0.05) {
        return None;
    }
    let fwd = [-u[1] / n, u[0] / n];
    let mid = [(l[0] + r[0]) / 2.0, (l[1] + r[1]) / 2.0];
    let axle = [
        mid[0] + handle_offset_m * fwd[0],
        mid[1] + handle_offset_m * fwd[1],
    ];
    Some(ChairRelative {
        axle_t_m: axle,
        bearing_rad: axle[1].atan2(axle[0]),
        heading_t_rad: fwd[1].atan2(fwd[0]),
    })
}

/// The heading guard (`relative_heading_band_rad`): a turn of the robot (a heading increment,
/// rad, or a yaw rate, rad/s) passes, or is 0 while the chair's heading in {T}
/// (`heading_t_rad`) lies more than `band_rad` beyond −β (the gap heading_t + β, `beta_rad`
/// the steering's) and the turn would widen the gap (a robot
/// turning by +δ moves the chair's heading in {T} by −δ), or while that heading
/// (`heading_t_rad`) lies beyond `max(beta_limit_rad, band_rad)` and the turn would take it
/// further. The second rule keeps the hands from holding the chair at the β limit + the band
/// once β has followed a stuck chair to its limit; it is never tighter than the band, so that
/// with the steering off (a β limit near 0) the chair may still lag the robot by the band, as
/// it must for the lateral lean to turn it (a hold at the β limit alone stopped the Fig. 6 run
/// of `pushing_runs.rs` from turning at all). `band_rad` ≤ 0: every turn passes.
pub fn heading_guard(
    turn: f64,
    heading_t_rad: f64,
    beta_rad: f64,
    band_rad: f64,
    beta_limit_rad: f64,
) -> f64 {
    if band_rad <= 0.0 {
        return turn;
    }
    let gap_rad = heading_t_rad + beta_rad;
    let hold_rad = beta_limit_rad.max(band_rad);
    if (gap_rad.abs() > band_rad && turn * gap_rad < 0.0)
        || (heading_t_rad.abs() > hold_rad && turn * heading_t_rad < 0.0)
    {
        0.0
    } else {
        turn
    }
}

/// The shaped command limited to lead the measured chair speeds by at most `lead` (a reference
/// governor): per component, the command's magnitude is held to `max(0, chair·sign(cmd)) +
/// lead`, and its acceleration feed-forward is dropped while it is held and pushes further away.
/// So a chair that lags (or is stuck) is asked for at most `lead` more than it does, a chair
/// that is faster than the command is still braked with the full command, and a chair moving
/// the wrong way is asked for at most `lead` in the commanded direction. Non-finite chair speeds
/// or commands leave the command as it is (the caller checks both).
pub fn lead_limited(cmd: &ShapedCommand, chair: &ChairTracking, lead: [f64; 2]) -> ShapedCommand {
    let mut out = *cmd;
    let hold = |v: &mut f64, a: &mut f64, measured: f64, lim: f64| {
        if !(v.is_finite() && measured.is_finite()) {
            return;
        }
        let along = (measured * v.signum()).max(0.0);
        let cap = along + lim;
        if v.abs() > cap {
            *v = cap.copysign(*v);
            if *a * *v > 0.0 {
                *a = 0.0;
            }
        }
    };
    hold(
        &mut out.v_m_s,
        &mut out.accel_m_s2,
        chair.forward_m_s,
        lead[0],
    );
    hold(
        &mut out.omega_rad_s,
        &mut out.yaw_accel_rad_s2,
        chair.yaw_rate_rad_s,
        lead[1],
    );
    out
}

/// Why the output is what it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum PushingStatus {
    /// Optimal lean from the solver.
    #[default]
    Ok,
    /// The closed form's unconstrained optimum violates a constraint row (logged; used anyway
    /// only for the baseline, which has no constraints).
    ConstraintViolated,
    /// The solver failed: the last safe lean, decaying toward zero.
    SolverFallback,
    /// No fresh tracker sample: the last safe lean, decaying toward zero, targets held.
    TrackerStale,
    /// The identified parameters are not physical: the last good ones were used.
    BadParameters,
}

/// One tick's output.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PushingControllerOutput {
    /// Balancer command (CoM lean Φ, heading, no station keeping).
    pub balance: BalanceCommand,
    /// End-effector targets [left, right].
    pub ee: [EeTarget; 2],
    /// The decision (lean, planned acceleration).
    pub decision: PushingDecision,
    /// Steering.
    pub steering: SteeringOutput,
    /// Demanded wheelchair wrench [F_x (N), τ_z (N·m)].
    pub demand: [f64; 2],
    /// Wrench the decision produces by the model, A(β)Φ.
    pub planned_wrench: [f64; 2],
    /// Solver outcome.
    pub solve_status: SolveStatus,
    /// Solver iterations.
    pub iterations: u32,
    /// Worst constraint row (label index into the formulation's labels) and its amount.
    pub worst_row: Option<(usize, f64)>,
    /// The chair relative to the robot (from the hands), if known.
    pub chair_relative: Option<ChairRelative>,
    /// Status.
    pub status: PushingStatus,
    /// The veer governor's scale on the forward command (`veer_slowdown_rad`): 1 = the
    /// command as shaped, 0 = stopped because the chair veered.
    pub forward_scale: f64,
    /// The yaw rate the heading hold added to the command ([`HeadingHold`]), rad/s.
    #[serde(default)]
    pub heading_correction_rad_s: f64,
}

enum Solver {
    ClosedForm(ClosedForm),
    Clarabel(Box<ClarabelQp>),
    #[cfg(feature = "osqp")]
    Osqp(Box<crate::solver_osqp::OsqpQp>),
}

/// The pushing controller.
pub struct PushingController {
    cfg: PushingControllerConfig,
    robot: RobotPushParams,
    problem: PushingConfig,
    geometry: WheelchairGeometry,
    formulation: Box<dyn PushingFormulation + Send>,
    solver: Solver,
    steering: Steering,
    lean_rad: [f64; 2],
    params: InertialParameters,
    velocity_integral: [f64; 2],
    /// The yaw integral learned while turning in place (`yaw_integral_per_regime`).
    yaw_integral_in_place: f64,
    /// The at-speed yaw integral's part per unit turn rate θ₁ (`yaw_integral_turn_rate_rad_s`).
    yaw_integral_turn: f64,
    /// The veer governor's scale on the forward command (`veer_slowdown_rad`), 0 … 1.
    veer_scale: f64,
    /// The heading hold's reference θ_ref in {I}, rad (None until a fresh chair sample, and
    /// again after the tracker went stale).
    heading_ref_rad: Option<f64>,
    out: PushingControllerOutput,
    lean_observer: Option<LeanObserver>,
}

/// The MPC's lean-state estimate [φ_x, φ̇_x, φ_y, φ̇_y] (see [`MpcSection::lean_observer_gain`]).
#[derive(Debug, Clone, Copy)]
struct LeanObserver {
    response: LeanResponse,
    gain: [f64; 2],
    state: [f64; 4],
    dt_s: f64,
    ad: nalgebra::Matrix2<f64>,
    bd: nalgebra::Vector2<f64>,
}

impl LeanObserver {
    fn step(&mut self, command_rad: [f64; 2], measured_rad: Option<[f64; 2]>, dt_s: f64) {
        if dt_s != self.dt_s {
            (self.ad, self.bd) = self.response.discretize(dt_s);
            self.dt_s = dt_s;
        }
        for axis in 0..2 {
            let x = nalgebra::Vector2::new(self.state[2 * axis], self.state[2 * axis + 1]);
            let mut x = self.ad * x + self.bd * command_rad[axis];
            if let Some(m) = measured_rad {
                if m[axis].is_finite() {
                    let e = m[axis] - x[0];
                    x[0] += self.gain[0] * e;
                    x[1] += self.gain[1] * e / dt_s;
                }
            }
            if x.iter().all(|v| v.is_finite()) {
                self.state[2 * axis] = x[0];
                self.state[2 * axis + 1] = x[1];
            }
        }
    }
}

impl std::fmt::Debug for PushingController {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PushingController")
            .field("formulation", &self.formulation.name())
            .field("cfg", &self.cfg)
            .finish()
    }
}

impl PushingController {
    /// Builds the controller; the chair's geometry is known (its inertial parameters are not).
    pub fn new(
        cfg: PushingControllerConfig,
        robot: RobotPushParams,
        geometry: WheelchairGeometry,
        initial_params: InertialParameters,
    ) -> Result<Self, ControlError> {
        cfg.validate()?;
        let problem = PushingConfig {
            robot_mass_kg: robot.mass_kg,
            com_distance_m: robot.com_distance_m,
            handle_height_above_ball_m: geometry.handle_height_m - robot.ball_radius_m,
            gravity_m_s2: robot.gravity_m_s2,
            impedance_stiffness_n_per_m: robot.impedance_stiffness_n_per_m,
            tuning: cfg.tuning,
        };
        let map = |e: attendant_problems::ProblemError| match e {
            attendant_problems::ProblemError::Config(f) => ControlError::Config(f),
            other => ControlError::Config(FieldError::new("problem", other.to_string())),
        };
        let formulation: Box<dyn PushingFormulation + Send> = match cfg.formulation {
            FormulationKind::Paper | FormulationKind::Baseline => {
                Box::new(Baseline::new(problem).map_err(map)?)
            }
            FormulationKind::Constrained => Box::new(Constrained::new(problem).map_err(map)?),
            FormulationKind::Mpc => {
                let section = cfg
                    .mpc
                    .ok_or_else(|| FieldError::new("mpc", "missing [mpc] section"))?;
                Box::new(
                    Mpc::new(
                        problem,
                        section.problem,
                        SteeringLimits {
                            beta_limit_rad: cfg.steering.beta_limit_deg.to_radians(),
                            beta_rate_limit_rad_s: cfg.steering.beta_rate_limit_rad_s,
                        },
                        1.0 / cfg.rate_hz,
                    )
                    .map_err(map)?,
                )
            }
        };
        let lean_observer = match (cfg.formulation, cfg.mpc) {
            (FormulationKind::Mpc, Some(section)) => {
                let response = section.problem.lean_response;
                let dt = 1.0 / cfg.rate_hz;
                let (ad, bd) = response.discretize(dt);
                Some(LeanObserver {
                    response,
                    gain: section.lean_observer_gain,
                    state: [0.0; 4],
                    dt_s: dt,
                    ad,
                    bd,
                })
            }
            _ => None,
        };
        let solver = match cfg.solver {
            SolverKind::ClosedForm => Solver::ClosedForm(ClosedForm::default()),
            SolverKind::Clarabel => {
                let mut s = ClarabelQp::new(cfg.clarabel).map_err(|e| {
                    ControlError::Config(FieldError::new("clarabel", e.to_string()))
                })?;
                s.setup(formulation.data()).map_err(|e| {
                    ControlError::Config(FieldError::new("clarabel", e.to_string()))
                })?;
                Solver::Clarabel(Box::new(s))
            }
            #[cfg(feature = "osqp")]
            SolverKind::Osqp => {
                let osqp_err = |e: crate::solver::SolverError| {
                    ControlError::Config(FieldError::new("osqp", e.to_string()))
                };
                let mut s = crate::solver_osqp::OsqpQp::new(cfg.osqp).map_err(osqp_err)?;
                s.setup(formulation.data()).map_err(osqp_err)?;
                Solver::Osqp(Box::new(s))
            }
            #[cfg(not(feature = "osqp"))]
            SolverKind::Osqp => {
                return Err(ControlError::Config(FieldError::new(
                    "solver",
                    "\"osqp\" needs attendant built with the `osqp` feature",
                )));
            }
        };
        if !initial_params.is_physical() {
            return Err(ControlError::Config(FieldError::new(
                "initial_params",
                "not physical",
            )));
        }
        Ok(Self {
            steering: Steering::new(cfg.steering)?,
            cfg,
            robot,
            problem,
            geometry,
            formulation,
            solver,
            lean_rad: [0.0; 2],
            params: initial_params,
            velocity_integral: [0.0; 2],
            yaw_integral_in_place: 0.0,
            yaw_integral_turn: 0.0,
            veer_scale: 1.0,
            heading_ref_rad: None,
            out: PushingControllerOutput::default(),
            lean_observer,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &PushingControllerConfig {
        &self.cfg
    }

    /// Name of the formulation.
    pub fn formulation_name(&self) -> &'static str {
        self.formulation.name()
    }

    /// Label of a constraint row of the formulation.
    pub fn row_label(&self, row: usize) -> &'static str {
        self.formulation
            .data()
            .row_labels
            .get(row)
            .copied()
            .unwrap_or("?")
    }

    /// The formulation's current QP (for benchmarks and the violation suite).
    pub fn qp(&self) -> &attendant_problems::QpData {
        self.formulation.data()
    }

    /// One tick of length `dt_s`.
    pub fn step(&mut self, input: &PushingControllerInput, dt_s: f64) -> PushingControllerOutput {
        let dt = if dt_s.is_finite() && dt_s > 0.0 {
            dt_s
        } else {
            1.0 / self.cfg.rate_hz
        };
        if let Some(o) = self.lean_observer.as_mut() {
            // the command applied over the last tick drives the model; the measurement corrects
            o.step(self.lean_rad, input.com_lean_rad, dt);
        }
        let mut status = PushingStatus::Ok;
        if input.params.is_physical() {
            self.params = input.params;
        } else {
            status = PushingStatus::BadParameters;
        }
        let chair = input.chair.value;
        let fresh = input.chair.valid
            && input.time_s - input.chair.stamp_s <= self.cfg.tracker_timeout_s
            && [
                chair.x_i_m,
                chair.y_i_m,
                chair.heading_rad,
                chair.forward_m_s,
                chair.yaw_rate_rad_s,
            ]
            .iter()
            .all(|v| v.is_finite());
        let mut cmd = match self.cfg.command_lead_limit {
            Some(lead) => lead_limited(&input.command, &chair, lead),
            None => input.command,
        };
        let g = self.geometry;
        let relative = input
            .hands_t_m
            .and_then(|h| chair_from_hands(&h, g.handle_offset_m));
        self.veer_governor(&mut cmd, relative, dt);
        let cmd_ok = cmd.v_m_s.is_finite()
            && cmd.omega_rad_s.is_finite()
            && cmd.accel_m_s2.is_finite()
            && cmd.yaw_accel_rad_s2.is_finite();
        if !fresh || !cmd_ok {
            self.heading_ref_rad = None;
            self.decay(dt);
            let mut out = self.out;
            out.status = PushingStatus::TrackerStale;
            out.forward_scale = self.veer_scale;
            out.balance.com_lean_rad = self.lean_rad;
            out.decision.lean_rad = self.lean_rad;
            self.out = out;
            return out;
        }
        let heading_correction_rad_s = match self.cfg.heading_hold {
            Some(h) => {
                let turning = cmd.omega_rad_s != 0.0 || cmd.goal_omega_rad_s != 0.0;
                self.heading_correction(&h, turning, chair.heading_rad)
            }
            None => 0.0,
        };
        cmd.omega_rad_s += heading_correction_rad_s;
        cmd.goal_omega_rad_s += heading_correction_rad_s;
        let k = self.cfg.velocity_feedback_per_s;
        let ki = self.cfg.velocity_integral_per_s2;
        let err = [
            cmd.v_m_s - chair.forward_m_s,
            cmd.omega_rad_s - chair.yaw_rate_rad_s,
        ];
        let mut integral_term = [0.0; 2];
        // for the MPC the integral is the disturbance estimate. It used to learn only while the
        // command held still (integrating an acceleration-limited ramp's lag wound it up into a
        // 27 % overshoot); with the jerk-limited command (`CommandLimits::max_jerk_m_s3`) the lag
        // is small and gating it left the occupied step stalled below 90 % for 1 s (t90 0.95 →
        // 2.0 s), so it learns on every tick (docs/command-shaping.md)
        let predictive = self.lean_observer.is_some();
        for j in 0..2 {
            if ki[j] > 0.0 {
                let lim = self.cfg.velocity_integral_limit[j] / ki[j];
                // conditional integration (anti-windup): while last tick's planned wrench fell
                // short of its demand because a bound held the lean, an error pushing further
                // the same way is not integrated
                let (d, p) = (self.out.demand[j], self.out.planned_wrench[j]);
                let short = self.cfg.anti_windup[j]
                    && d * err[j] > 0.0
                    && p.abs() < d.abs() - self.cfg.anti_windup_shortfall[j];
                let e = if short { 0.0 } else { err[j] };
                // the in-place share f of the yaw error trains the in-place integral (f = 0:
                // one integral per axis)
                let f = if j == 1 && self.cfg.yaw_integral_per_regime {
                    self.in_place_share(&cmd)
                } else {
                    0.0
                };
                if f > 0.0 {
                    self.yaw_integral_in_place =
                        (self.yaw_integral_in_place + f * e * dt).clamp(-lim, lim);
                }
                // the at-speed yaw integral split by the commanded turn rate: θ₀ learns while
                // straight, θ₁ in proportion to ω_cmd/ω_ref (its regressor)
                let (straight, turn) =
                    if let (1, Some(w_ref)) = (j, self.cfg.yaw_integral_turn_rate_rad_s) {
                        let r = cmd.omega_rad_s / w_ref;
                        (1.0 - r.abs().min(1.0), r)
                    } else {
                        (1.0, 0.0)
                    };
                self.velocity_integral[j] =
                    (self.velocity_integral[j] + (1.0 - f) * straight * e * dt).clamp(-lim, lim);
                if j == 1 {
                    self.yaw_integral_turn =
                        (self.yaw_integral_turn + (1.0 - f) * turn * e * dt).clamp(-lim, lim);
                }
                let at_speed =
                    (self.velocity_integral[j] + turn * self.yaw_integral_turn).clamp(-lim, lim);
                integral_term[j] = ki[j] * (f * self.yaw_integral_in_place + (1.0 - f) * at_speed);
            }
        }
        // the paper's demand is the steady state of Eq. 16: no acceleration term
        let accel_des = if self.cfg.formulation == FormulationKind::Paper {
            [0.0; 2]
        } else {
            [
                cmd.accel_m_s2 + k[0] * err[0] + integral_term[0],
                cmd.yaw_accel_rad_s2 + k[1] * err[1] + integral_term[1],
            ]
        };
        let mut pin = PushingInput {
            params: self.params,
            rear_track_m: g.rear_track_m,
            handle_offset_m: g.handle_offset_m,
            speed_des: WheelchairSpeed {
                forward_m_s: cmd.v_m_s,
                yaw_rate_rad_s: cmd.omega_rad_s,
            },
            accel_des,
            beta_rad: 0.0,
            lean_prev_rad: self.lean_rad,
            dt_s: dt,
            prediction: PredictionState {
                speed: [chair.forward_m_s, chair.yaw_rate_rad_s],
                lean_state: self
                    .lean_observer
                    .as_ref()
                    .map_or([self.lean_rad[0], 0.0, self.lean_rad[1], 0.0], |o| o.state),
                speed_goal: [cmd.goal_v_m_s, cmd.goal_omega_rad_s],
                speed_rate: [cmd.accel_m_s2, cmd.yaw_accel_rad_s2],
                // the velocity integral has learned what the model misses (rolling
                // resistance): the MPC's disturbance estimate (a slower chair → a deceleration)
                accel_offset: [-integral_term[0], -integral_term[1]],
            },
        };
        let demand = demand_with_accel(&pin);
        // the quasi-static formulations take β from the steering law (Sec. IV-B); the MPC
        // chooses β itself and the steering only bounds it
        self.steering
            .set_measured(relative.map(|r| -r.heading_t_rad));
        let mut steer = if predictive {
            SteeringOutput {
                beta_rad: self.steering.beta_rad(),
                ideal_beta_rad: self.steering.beta_rad(),
                clamped: false,
            }
        } else {
            self.steering
                .step_commanded(demand, g.handle_offset_m, &cmd, dt)
        };
        pin.beta_rad = steer.beta_rad;
        let solver: &mut dyn QpSolver = match &mut self.solver {
            Solver::ClosedForm(s) => s,
            Solver::Clarabel(s) => s.as_mut(),
            #[cfg(feature = "osqp")]
            Solver::Osqp(s) => s.as_mut(),
        };
        let result = match self.formulation.update(&pin) {
            Ok(()) => solver.solve(self.formulation.data()),
            Err(_) => SolveResult {
                status: SolveStatus::BadData,
                ..Default::default()
            },
        };
        let z = solver.solution();
        let usable = result.status.usable() && z.len() == self.formulation.data().n();
        let (mut decision, worst) = if usable {
            (
                self.formulation.decode(z),
                self.formulation
                    .data()
                    .worst_row(z)
                    .map(|w| (w.row, w.amount)),
            )
        } else {
            (PushingDecision::default(), None)
        };
        if usable {
            self.formulation.accept(z);
        } else {
            self.formulation.reject();
        }
        if let (true, Some(b)) = (usable, decision.beta_rad) {
            steer = self.steering.follow(b, dt);
        }
        if usable && decision.lean_rad.iter().all(|v| v.is_finite()) {
            if worst.is_some_and(|(_, a)| a > 1e-6) && status == PushingStatus::Ok {
                status = PushingStatus::ConstraintViolated;
            }
            // the safety envelope of every formulation (the baseline has no constraints of its
            // own): never beyond the lean bounds, never faster than the lean-rate bound
            let t = &self.cfg.tuning;
            let (lim, lat, step) = (
                t.lean_limit_rad,
                t.lateral_lean_limit_rad,
                t.lean_rate_limit_rad_s * dt,
            );
            let prev = self.lean_rad;
            self.lean_rad = [
                decision.lean_rad[0]
                    .clamp(-lim, lim)
                    .clamp(prev[0] - step, prev[0] + step),
                decision.lean_rad[1]
                    .clamp(-lat, lat)
                    .clamp(prev[1] - step, prev[1] + step),
            ];
        } else {
            self.decay(dt);
            status = PushingStatus::SolverFallback;
            // a failed solve's vector means nothing: plan no acceleration
            decision.accel = [0.0, 0.0];
        }
        decision.lean_rad = self.lean_rad;
        let a = attendant_problems::pushing::lean_to_wrench(
            &self.problem,
            g.handle_offset_m,
            steer.beta_rad,
        );
        let planned = [
            a[0][0] * self.lean_rad[0] + a[0][1] * self.lean_rad[1],
            a[1][0] * self.lean_rad[0] + a[1][1] * self.lean_rad[1],
        ];
        // Heading: face the chair's rear-axle midpoint (the steering geometry puts it on the
        // robot's x axis); the arms then turn the chair to β relative to the robot. Following
        // the tracked chair heading instead made a positive feedback: the robot's yaw swung the
        // hands about the ball centre and turned the chair further (found in simulation).
        // the chair's heading in {T} beyond the one the steering asks (−β): beyond
        // `relative_heading_band_rad` the robot does not turn further away from it
        let yaw_rate_ff = match relative {
            Some(rel) => self.guarded_turn(cmd.omega_rad_s, rel.heading_t_rad, steer.beta_rad),
            None => cmd.omega_rad_s,
        };
        let heading = match relative {
            Some(rel) if input.frame_yaw_rad.is_finite() => {
                let tau = self.cfg.heading_bearing_time_constant_s;
                let turn = if tau > 0.0 {
                    // the bearing within the band is closed with τ, beyond it at once
                    let band = self.cfg.heading_bearing_band_rad;
                    let inner = rel.bearing_rad.clamp(-band, band);
                    cmd.omega_rad_s * dt + (dt / tau).min(1.0) * inner + (rel.bearing_rad - inner)
                } else {
                    rel.bearing_rad
                };
                // the whole turn is guarded, not only its feed-forward: a bearing held off the
                // axis (the ball displaced by the lateral lean against a chair that does not
                // turn) otherwise turns the robot on. But the bearing beyond
                // `guard_bearing_limit_rad` is always closed: the axle far off the robot's axis
                // stretches the arms sideways into a grasp-force spike
                let lim = self.cfg.guard_bearing_limit_rad;
                let far = rel.bearing_rad - rel.bearing_rad.clamp(-lim, lim);
                input.frame_yaw_rad
                    + far
                    + self.guarded_turn(turn - far, rel.heading_t_rad, steer.beta_rad)
            }
            _ => chair.heading_rad + steer.beta_rad,
        };
        // the reference held within `heading_lead_limit_rad` of the body that has to follow it;
        // the yaw-rate feed-forward is dropped while it is held and would lead further
        let (heading, yaw_rate_ff) = self.held_to_body(heading, yaw_rate_ff, input.body_yaw_rad);
        let targets = ee_targets_t_m(
            steer.beta_rad,
            self.cfg.standoff_axle_m,
            g.handle_offset_m,
            g.handle_spacing_m,
            g.handle_height_m - self.robot.ball_radius_m,
        );
        let mut ee = [EeTarget::default(); 2];
        let z = g.handle_height_m - self.robot.ball_radius_m;
        // the share of each arm's planned force (Eq. 15) the hands carry as a feed-forward
        let k = self.cfg.hand_force_feedforward * self.problem.force_per_lean_n_per_rad();
        for s in 0..2 {
            ee[s].position_h_m = targets[s];
            if self.cfg.targets_lean_with_body {
                ee[s].position_h_m[0] += z * self.lean_rad[0].sin();
                ee[s].position_h_m[1] += z * self.lean_rad[1].sin();
            }
            ee[s].force_h_n = [k * self.lean_rad[0], k * self.lean_rad[1], 0.0];
        }
        self.out = PushingControllerOutput {
            balance: BalanceCommand {
                com_lean_rad: self.lean_rad,
                ball_velocity_m_s: [
                    self.forward_velocity_reference_m_s(&cmd, chair.forward_m_s),
                    self.orbit_velocity_m_s(&cmd, chair.yaw_rate_rad_s),
                ],
                yaw_rad: heading,
                yaw_rate_rad_s: yaw_rate_ff,
                release_position: true,
            },
            ee,
            decision,
            steering: steer,
            demand,
            planned_wrench: planned,
            solve_status: result.status,
            iterations: result.iterations,
            worst_row: worst,
            chair_relative: relative,
            status,
            forward_scale: self.veer_scale,
            heading_correction_rad_s,
        };
        self.out
    }

    /// The heading hold's yaw-rate correction ([`HeadingHold`]): while a turn is commanded
    /// θ_ref follows the measured heading (the turn's rate is tracked, its lag is not made up
    /// afterwards); otherwise θ_ref holds, drawn to within `max_error_rad` of the measured
    /// heading, and the correction is `clamp(K e, ±ω_max)`, rad/s.
    fn heading_correction(&mut self, h: &HeadingHold, turning: bool, heading_rad: f64) -> f64 {
        if turning {
            self.heading_ref_rad = Some(heading_rad);
            return 0.0;
        }
        let reference = self.heading_ref_rad.unwrap_or(heading_rad);
        let e = crate::balance::wrap_angle(reference - heading_rad)
            .clamp(-h.max_error_rad, h.max_error_rad);
        self.heading_ref_rad = Some(heading_rad + e);
        (h.gain_per_s * e).clamp(-h.max_rate_rad_s, h.max_rate_rad_s)
    }

    /// The balancer's forward ball-velocity reference: the command while it leads the chair by
    /// at most `ball_velocity_lead_n_s / m̂`, else the chair's speed plus that lead, m/s.
    fn forward_velocity_reference_m_s(&self, cmd: &ShapedCommand, chair_m_s: f64) -> f64 {
        let Some(p) = self.cfg.ball_velocity_lead_n_s else {
            return cmd.v_m_s;
        };
        let lead = p / self.params.mass_kg;
        let ahead = cmd.v_m_s - chair_m_s;
        if ahead.abs() <= lead {
            cmd.v_m_s
        } else {
            chair_m_s + lead.copysign(ahead)
        }
    }

    /// How much of the command counts as turning in place: `1 − min(|v|/v_b, 1)` with
    /// v_b = `orbit_feedforward_below_m_s` (0 when that is off).
    fn in_place_share(&self, cmd: &ShapedCommand) -> f64 {
        match self.cfg.orbit_feedforward_below_m_s {
            Some(vb) => 1.0 - (cmd.v_m_s.abs() / vb).min(1.0),
            None => 0.0,
        }
    }

    /// The lateral ball velocity of the robot orbiting the rear-axle midpoint while turning at
    /// low forward speed (`orbit_feedforward_below_m_s`), {H}, m/s.
    fn orbit_velocity_m_s(&self, cmd: &ShapedCommand, measured: f64) -> f64 {
        let fade = self.in_place_share(cmd);
        if fade > 0.0 {
            let w = if measured * cmd.omega_rad_s > 0.0 {
                measured
                    .abs()
                    .min(cmd.omega_rad_s.abs())
                    .copysign(cmd.omega_rad_s)
            } else {
                0.0
            };
            -w * self.cfg.standoff_axle_m * fade
        } else {
            0.0
        }
    }

    /// Scales the tracked forward command by the veer scale (`veer_slowdown_rad`), which
    /// moves toward its target at `veer_slowdown_rate_per_s`; an unknown relative heading
    /// leaves the target at 1.
    fn veer_governor(&mut self, cmd: &mut ShapedCommand, relative: Option<ChairRelative>, dt: f64) {
        let Some([b0, b1]) = self.cfg.veer_slowdown_rad else {
            return;
        };
        let target = match relative {
            Some(rel) => {
                let gap = (rel.heading_t_rad + self.steering.beta_rad()).abs();
                if gap.is_finite() {
                    ((b1 - gap) / (b1 - b0)).clamp(0.0, 1.0)
                } else {
                    1.0
                }
            }
            None => 1.0,
        };
        let step = self.cfg.veer_slowdown_rate_per_s * dt;
        self.veer_scale += (target - self.veer_scale).clamp(-step, step);
        // the scale's own rate ṡ v is not fed forward: with it the lean followed each stop and
        // restart at its rate bound; the velocity feedback brakes more gently
        cmd.accel_m_s2 *= self.veer_scale;
        cmd.v_m_s *= self.veer_scale;
    }

    /// [`heading_guard`] with this controller's band and β limit.
    fn guarded_turn(&self, turn: f64, heading_t_rad: f64, beta_rad: f64) -> f64 {
        match self.cfg.relative_heading_band_rad {
            Some(band) => heading_guard(
                turn,
                heading_t_rad,
                beta_rad,
                band,
                self.cfg.steering.beta_limit_deg.to_radians(),
            ),
            None => turn,
        }
    }

    /// The heading reference (rad, {I}) and its yaw-rate feed-forward (rad/s), held within
    /// `heading_lead_limit_rad` of the measured body yaw (the difference taken on the circle,
    /// so a wrapped IMU yaw does not matter); unchanged when the limit is off or the yaw is
    /// unknown or not finite.
    fn held_to_body(&self, heading: f64, yaw_rate: f64, body_yaw_rad: Option<f64>) -> (f64, f64) {
        match (body_yaw_rad, self.cfg.heading_lead_limit_rad) {
            (Some(y), Some(lim)) if y.is_finite() && heading.is_finite() => {
                let lead = crate::balance::wrap_angle(heading - y);
                if lead.abs() <= lim {
                    return (heading, yaw_rate);
                }
                let held = heading - (lead - lead.clamp(-lim, lim));
                let rate = if yaw_rate * lead > 0.0 { 0.0 } else { yaw_rate };
                (held, rate)
            }
            _ => (heading, yaw_rate),
        }
    }

    fn decay(&mut self, dt: f64) {
        // never faster than the lean-rate bound the formulations keep
        let rate = self
            .cfg
            .fallback_lean_decay_rad_s
            .min(self.cfg.tuning.lean_rate_limit_rad_s);
        let step = rate * dt;
        for v in &mut self.lean_rad {
            *v -= v.clamp(-step, step);
        }
    }
}
