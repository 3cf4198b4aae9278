//! Formulation 3: a linearized model-predictive controller over a horizon (derivation and the
//! lean-response fit in `docs/mpc.md`).
//!
//! Stages `k = 0 … N−1`; stage 0 lasts one controller tick `dt` (the command applied now),
//! the others `h` each (≈ 1–2 s horizon). Variables, in this order (the first stage's inputs
//! first, so the decision applied now is `z[0..3]`):
//! ```text
//!  u_k = [φc_x, φc_y, β]_k                  k = 0 … N−1   lean command (rad), steering (rad)
//!  x_k = [v, ω, φ_x, φ̇_x, φ_y, φ̇_y]_k      k = 1 … N     chair speeds, achieved CoM lean
//!  s   = 4 slacks of the soft state bounds (chair acceleration v/ω, achieved lean x/y)
//! ```
//! Dynamics (equality rows):
//! * the balanced body's lean response, per axis, `φ̈ = ω_n²(g φc − φ) − 2ζω_n φ̇` (fitted to the
//!   simulator's closed loop), discretized exactly with a zero-order hold;
//! * the chair, body frame (Eq. 9 with the corrected M_w and Coriolis term):
//!   `M(q̇_{k+1} − q̇_k)/h_k = A(β_k) Φ_{k+1} − C(q̇_k)q̇_k − N(q̇_k) + M d̂`, linearized about
//!   the previous plan (`A(β)Φ ≈ A(β̄)Φ + A′(β̄)Φ̄(β − β̄)`, `f(q̇) ≈ f(q̄) + J_f(q̄)(q̇ − q̄)`);
//!   `d̂` is the disturbance acceleration the controller's velocity integral has learned
//!   (unmodelled rolling resistance), which makes the tracking offset-free.
//!
//! Cost: velocity tracking of a reference that ramps from the shaped command to its goal at
//! the comfort acceleration; lean-command effort; lean rate; steering rate; chair acceleration
//! and jerk (passenger comfort); slack penalties. Hard bounds: lean command, lean rate, |β|,
//! β rate. Soft bounds (slack, exact L1 penalty): chair acceleration, per-arm force and the
//! end-effector workspace on the achieved lean — soft because the achieved lean and the chair
//! speed at the first stages are already committed, and a disturbance could otherwise make the
//! QP infeasible.

use attendant_model::FieldError;
use attendant_model::validate::{non_negative, positive};
use attendant_model::wheelchair::{InertialParameters, WheelchairSpeed, coriolis, mass_matrix};
use nalgebra::{Matrix2, Matrix3, Vector2};
use serde::{Deserialize, Serialize};

use crate::ProblemError;
use crate::pushing::{PushingConfig, PushingDecision, PushingFormulation, PushingInput};
use crate::qp::{ConeBlock, CscMatrix, QpData};
use crate::reference::jerk_limited;

/// The fitted closed-loop response of the balanced body from commanded to achieved CoM lean,
/// per axis: `φ̈ = ω_n²(g φc − φ) − 2ζω_n φ̇` (fit: `docs/mpc.md`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LeanResponse {
    /// Natural frequency ω_n, rad/s (typical 3–15).
    pub natural_frequency_rad_s: f64,
    /// Damping ratio ζ (typical 0.5–1.5).
    pub damping_ratio: f64,
    /// Steady-state gain g (achieved / commanded lean; ≈ 1).
    pub gain: f64,
}

impl LeanResponse {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), FieldError> {
        positive("natural_frequency_rad_s", self.natural_frequency_rad_s)?;
        positive("damping_ratio", self.damping_ratio)?;
        positive("gain", self.gain)
    }

    /// Exact zero-order-hold discretization over `h_s`: `[φ, φ̇]⁺ = Ad [φ, φ̇] + Bd φc`.
    pub fn discretize(&self, h_s: f64) -> (Matrix2<f64>, Vector2<f64>) {
        let w = self.natural_frequency_rad_s;
        let z = self.damping_ratio;
        // exp of the augmented [[A, B], [0, 0]] h gives Ad and Bd together
        let m = Matrix3::new(
            0.0,
            1.0,
            0.0,
            -w * w,
            -2.0 * z * w,
            self.gain * w * w,
            0.0,
            0.0,
            0.0,
        ) * h_s;
        let e = m.exp();
        (
            Matrix2::new(e[(0, 0)], e[(0, 1)], e[(1, 0)], e[(1, 1)]),
            Vector2::new(e[(0, 2)], e[(1, 2)]),
        )
    }
}

/// Weights of the MPC cost (units make each term dimensionless).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpcWeights {
    /// Velocity tracking [v (s²/m²), ω (s²/rad²)], per stage.
    pub velocity: [f64; 2],
    /// Lean-command effort [x, y], 1/rad².
    pub lean: [f64; 2],
    /// Lean rate [x, y], s²/rad².
    pub lean_rate: [f64; 2],
    /// Steering rate β̇, s²/rad².
    pub steering_rate: f64,
    /// Chair acceleration [v̇ (s⁴/m²), ω̇ (s⁴/rad²)].
    pub accel: [f64; 2],
    /// Chair jerk [v⃛ (s⁶/m²), ω⃛ (s⁶/rad²)].
    pub jerk: [f64; 2],
    /// Linear penalty of a soft-bound slack (per unit of the bound's quantity); large enough
    /// to make the penalty exact (typical 1e3–1e5).
    pub slack_linear: f64,
    /// Quadratic penalty of a slack.
    pub slack_quadratic: f64,
}

/// Configuration of the MPC formulation (`[mpc]` of `config/controller/pushing_mpc.toml`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpcConfig {
    /// Number of stages N (typical 10–40).
    pub horizon_steps: usize,
    /// Length of every stage after the first, s (the first is one controller tick).
    pub step_s: f64,
    /// Lean response of the balanced body.
    pub lean_response: LeanResponse,
    /// Cost weights.
    pub weights: MpcWeights,
    /// The robot's inertia added to the chair's forward inertia in the prediction, kg (typical
    /// 0 … `m_r l / r_z` ≈ 56). The moment balance about the ball centre with the robot
    /// accelerating with the chair gives `m_r g l φ = F r_z + m_r l a`, i.e. `m_r l / r_z`; in
    /// closed loop on the simulator 0 tracks better (no step overshoot against 29–221 %), as the
    /// fitted lean gain already absorbs part of it — both measured in docs/mpc.md.
    pub robot_added_mass_kg: f64,
    /// Jerk limits of the command shaper [m/s³, rad/s³] (`CommandLimits::max_jerk_m_s3`,
    /// `max_yaw_jerk_rad_s3`; typical 0.5–4): the reference over the horizon is the shaped
    /// command's own future — from its speed and rate now toward its goal, jerk-limited by these
    /// and acceleration-limited by the tuning's comfort bounds (`reference::jerk_limited`). An
    /// acceleration-only ramp here expected the jerk-limited command ahead of where it would be;
    /// matching it lowered the harness's MPC peak chair jerk by 6–34 %, the t90s within 0.03 s
    /// (`compare --quick`, measured before the integral change; docs/command-shaping.md).
    pub reference_jerk: [f64; 2],
}

/// Largest horizon accepted.
pub const MAX_HORIZON: usize = 100;

impl MpcConfig {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), FieldError> {
        if !(2..=MAX_HORIZON).contains(&self.horizon_steps) {
            return Err(FieldError::new(
                "horizon_steps",
                format!("must be 2…{MAX_HORIZON}, got {}", self.horizon_steps),
            ));
        }
        positive("step_s", self.step_s)?;
        non_negative("robot_added_mass_kg", self.robot_added_mass_kg)?;
        positive("reference_jerk[0]", self.reference_jerk[0])?;
        positive("reference_jerk[1]", self.reference_jerk[1])?;
        self.lean_response
            .validate()
            .map_err(|e| e.within("lean_response"))?;
        let w = &self.weights;
        for k in 0..2 {
            positive(&format!("weights.velocity[{k}]"), w.velocity[k])?;
            non_negative(&format!("weights.lean[{k}]"), w.lean[k])?;
            non_negative(&format!("weights.lean_rate[{k}]"), w.lean_rate[k])?;
            non_negative(&format!("weights.accel[{k}]"), w.accel[k])?;
            non_negative(&format!("weights.jerk[{k}]"), w.jerk[k])?;
        }
        non_negative("weights.steering_rate", w.steering_rate)?;
        positive("weights.slack_linear", w.slack_linear)?;
        positive("weights.slack_quadratic", w.slack_quadratic)
    }
}

/// The steering limits (from the steering controller's configuration).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteeringLimits {
    /// |β| bound, rad.
    pub beta_limit_rad: f64,
    /// |β̇| bound, rad/s.
    pub beta_rate_limit_rad_s: f64,
}

/// Row labels of one stage's inequality rows, in order.
/// Rows 16–19 bound the achieved lean by the tighter of the arm-force limit `|k φ| ≤ F_max`
/// and the workspace `|k φ / K| ≤ δ` (both bound the same quantity, so only the tighter can
/// bind); they carry that constraint's name, see [`Mpc::new`].
pub const MPC_STAGE_ROWS: [&str; 16] = [
    "lean_x_max",
    "lean_x_min",
    "lean_y_max",
    "lean_y_min",
    "lean_rate_x_max",
    "lean_rate_x_min",
    "lean_rate_y_max",
    "lean_rate_y_min",
    "beta_max",
    "beta_min",
    "beta_rate_max",
    "beta_rate_min",
    "chair_accel_max",
    "chair_accel_min",
    "chair_yaw_accel_max",
    "chair_yaw_accel_min",
];
const ARM_FORCE_ROWS: [[&str; 2]; 2] = [
    ["arm_force_x_max", "arm_force_x_min"],
    ["arm_force_y_max", "arm_force_y_min"],
];
const WORKSPACE_ROWS: [[&str; 2]; 2] = [
    ["workspace_x_max", "workspace_x_min"],
    ["workspace_y_max", "workspace_y_min"],
];
/// Inequality rows per stage.
const STAGE_ROWS: usize = 20;
/// Slack variables.
const SLACKS: usize = 4;

const DYNAMICS_ROWS: [&str; 6] = [
    "dynamics_v",
    "dynamics_omega",
    "dynamics_lean_x",
    "dynamics_lean_rate_x",
    "dynamics_lean_y",
    "dynamics_lean_rate_y",
];
const SLACK_ROWS: [&str; SLACKS] = [
    "slack_accel_nonneg",
    "slack_yaw_accel_nonneg",
    "slack_lean_x_nonneg",
    "slack_lean_y_nonneg",
];
const INPUT_VARS: [&str; 3] = ["lean_cmd_x_rad", "lean_cmd_y_rad", "beta_rad"];
const STATE_VARS: [&str; 6] = [
    "chair_v_m_s",
    "chair_omega_rad_s",
    "lean_x_rad",
    "lean_rate_x_rad_s",
    "lean_y_rad",
    "lean_rate_y_rad_s",
];
const SLACK_VARS: [&str; SLACKS] = [
    "slack_accel_m_s2",
    "slack_yaw_accel_rad_s2",
    "slack_lean_x_rad",
    "slack_lean_y_rad",
];

/// What a predictive formulation needs beyond the common fields of [`PushingInput`]
/// (`PushingInput::prediction`; the quasi-static formulations ignore it).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PredictionState {
    /// Measured chair speeds q̇_0.
    pub speed: [f64; 2],
    /// Estimated achieved CoM lean [φ_x, φ̇_x, φ_y, φ̇_y], rad, rad/s.
    pub lean_state: [f64; 4],
    /// Where the shaped command is going [v (m/s), ω (rad/s)].
    pub speed_goal: [f64; 2],
    /// The shaped command's rate now [m/s², rad/s²] (its acceleration feed-forward).
    pub speed_rate: [f64; 2],
    /// Disturbance acceleration d̂ [m/s², rad/s²] (the controller's velocity integral).
    pub accel_offset: [f64; 2],
}

/// One squared residual `w (cᵀz − d)²` of the cost; `d` is computed each tick from `konst`.
#[derive(Debug, Clone, Copy)]
struct Term {
    w: f64,
    vars: [(usize, f64); 3],
    nvars: usize,
    konst: Konst,
}

/// The constant of a residual.
#[derive(Debug, Clone, Copy)]
enum Konst {
    Zero,
    /// The reference speed j at the end of stage k.
    Reference {
        k: usize,
        j: usize,
    },
    /// The quasi-static lean j that holds the reference speed at the end of stage k.
    LeanReference {
        k: usize,
        j: usize,
    },
    /// `u_{−1}` (the lean command or β now) times a factor.
    Prev {
        j: usize,
        f: f64,
    },
}

/// Formulation 3 (see the module docs).
#[derive(Debug, Clone)]
pub struct Mpc {
    cfg: PushingConfig,
    mpc: MpcConfig,
    steer: SteeringLimits,
    qp: QpData,
    /// dt the P matrix and the constant rows were built for.
    dt_built_s: f64,
    terms: Vec<Term>,
    /// `nzval` index of each P triplet in term order (P is rebuilt only when dt changes).
    lean_d: [(Matrix2<f64>, Vector2<f64>); 2],
    /// The last accepted solution (linearization trajectory); empty until the first.
    plan: Vec<f64>,
    have_plan: bool,
    /// q̇_0 and h_0 of the last update (to decode the planned acceleration).
    speed0: [f64; 2],
    /// The reference speeds at the stage ends 1…N of this update (index k), [v, ω].
    reference: [[f64; 2]; MAX_HORIZON + 1],
}

impl Mpc {
    /// Builds the QP with its fixed sparsity for a controller tick of `dt_s`.
    pub fn new(
        cfg: PushingConfig,
        mpc: MpcConfig,
        steer: SteeringLimits,
        dt_s: f64,
    ) -> Result<Self, ProblemError> {
        cfg.validate()?;
        mpc.validate().map_err(|e| e.within("mpc"))?;
        positive("beta_limit_rad", steer.beta_limit_rad)?;
        positive("beta_rate_limit_rad_s", steer.beta_rate_limit_rad_s)?;
        positive("dt_s", dt_s)?;
        let n_st = mpc.horizon_steps;
        let n = 9 * n_st + SLACKS;
        let m_eq = 6 * n_st;
        let m = m_eq + STAGE_ROWS * n_st + SLACKS;
        let mut me = Self {
            cfg,
            mpc,
            steer,
            qp: QpData {
                p: CscMatrix::with_pattern(n, n, |_, _| false),
                q: vec![0.0; n],
                a: CscMatrix::with_pattern(m, n, |_, _| false),
                b: vec![0.0; m],
                cones: vec![ConeBlock::Zero(m_eq), ConeBlock::NonNeg(m - m_eq)],
                row_labels: Vec::with_capacity(m),
                var_labels: Vec::with_capacity(n),
            },
            dt_built_s: f64::NAN,
            terms: Vec::new(),
            lean_d: [(Matrix2::zeros(), Vector2::zeros()); 2],
            plan: vec![0.0; n],
            have_plan: false,
            speed0: [0.0; 2],
            reference: [[0.0; 2]; MAX_HORIZON + 1],
        };
        for _ in 0..n_st {
            me.qp.var_labels.extend_from_slice(&INPUT_VARS);
        }
        for _ in 0..n_st {
            me.qp.var_labels.extend_from_slice(&STATE_VARS);
        }
        me.qp.var_labels.extend_from_slice(&SLACK_VARS);
        for _ in 0..n_st {
            me.qp.row_labels.extend_from_slice(&DYNAMICS_ROWS);
        }
        let (force_bound, ws_bound) =
            (me.arm_force_lean_bound_rad(), me.workspace_lean_bound_rad());
        for _ in 0..n_st {
            me.qp.row_labels.extend_from_slice(&MPC_STAGE_ROWS);
            for axis in 0..2 {
                let names = if force_bound[axis] <= ws_bound[axis] {
                    ARM_FORCE_ROWS[axis]
                } else {
                    WORKSPACE_ROWS[axis]
                };
                me.qp.row_labels.extend_from_slice(&names);
            }
        }
        me.qp.row_labels.extend_from_slice(&SLACK_ROWS);
        // sparsity: every entry any tick may write, found by writing a generic tick with all
        // couplings non-zero
        let pattern_a = me.a_entries();
        me.qp.a = CscMatrix::with_pattern(m, n, |r, c| pattern_a.contains(&(r, c)));
        me.build_cost(dt_s);
        let mut pattern_p = std::collections::BTreeSet::new();
        for t in &me.terms {
            for i in 0..t.nvars {
                for j in 0..t.nvars {
                    let (a, b) = (t.vars[i].0, t.vars[j].0);
                    pattern_p.insert((a.min(b), a.max(b)));
                }
            }
        }
        for s in 0..SLACKS {
            let v = me.slack(s);
            pattern_p.insert((v, v));
        }
        me.qp.p = CscMatrix::with_pattern(n, n, |r, c| pattern_p.contains(&(r, c)));
        me.rebuild_for_dt(dt_s);
        debug_assert!(me.qp.check().is_ok());
        Ok(me)
    }

    /// The configuration.
    pub fn config(&self) -> &MpcConfig {
        &self.mpc
    }

    /// The achieved-lean bound the arm-force limit implies per axis, `g F_max / k`, rad.
    pub fn arm_force_lean_bound_rad(&self) -> [f64; 2] {
        let g = self.mpc.lean_response.gain;
        let b = g * self.cfg.tuning.arm_force_limit_n / self.cfg.force_per_lean_n_per_rad();
        [b, b]
    }

    /// The achieved-lean bound the workspace implies per axis, `g δ K / k`, rad.
    pub fn workspace_lean_bound_rad(&self) -> [f64; 2] {
        let k = self.cfg.force_per_lean_n_per_rad();
        let imp = self.cfg.impedance_stiffness_n_per_m;
        let d = self.cfg.tuning.workspace_margin_m;
        let g = self.mpc.lean_response.gain;
        [g * d * imp[0] / k, g * d * imp[1] / k]
    }

    /// Index of input j of stage k.
    pub fn input(&self, k: usize, j: usize) -> usize {
        3 * k + j
    }

    /// Index of state j at the end of stage k−1 (`k = 1 … N`).
    pub fn state(&self, k: usize, j: usize) -> usize {
        3 * self.mpc.horizon_steps + 6 * (k - 1) + j
    }

    /// Index of slack j.
    pub fn slack(&self, j: usize) -> usize {
        9 * self.mpc.horizon_steps + j
    }

    fn stage_len(&self, k: usize, dt_s: f64) -> f64 {
        if k == 0 { dt_s } else { self.mpc.step_s }
    }

    /// Start times of the stages' ends: `t_k` of state k (k = 1 … N).
    fn state_time(&self, k: usize, dt_s: f64) -> f64 {
        dt_s + (k - 1) as f64 * self.mpc.step_s
    }

    /// Every (row, col) the constraint matrix may hold.
    fn a_entries(&self) -> std::collections::BTreeSet<(usize, usize)> {
        let n_st = self.mpc.horizon_steps;
        let mut e = std::collections::BTreeSet::new();
        for k in 0..n_st {
            let r = 6 * k;
            // chair rows: q̇_{k+1} (2×2 for the identity and later updates), q̇_k, Φ_{k+1}, β_k
            for i in 0..2 {
                for j in 0..2 {
                    e.insert((r + i, self.state(k + 1, j)));
                    if k > 0 {
                        e.insert((r + i, self.state(k, j)));
                    }
                }
                e.insert((r + i, self.state(k + 1, 2)));
                e.insert((r + i, self.state(k + 1, 4)));
                e.insert((r + i, self.input(k, 2)));
            }
            // lean rows
            for (axis, (sp, sr)) in [(2, 3), (4, 5)].into_iter().enumerate() {
                for (row, _) in [(r + sp, sp), (r + sr, sr)] {
                    e.insert((row, self.state(k + 1, sp)));
                    e.insert((row, self.state(k + 1, sr)));
                    if k > 0 {
                        e.insert((row, self.state(k, sp)));
                        e.insert((row, self.state(k, sr)));
                    }
                    e.insert((row, self.input(k, axis)));
                }
            }
            let ri = 6 * n_st + STAGE_ROWS * k;
            for j in 0..2 {
                e.insert((ri + 2 * j, self.input(k, j)));
                e.insert((ri + 2 * j + 1, self.input(k, j)));
                for s in 0..2 {
                    e.insert((ri + 4 + 2 * j + s, self.input(k, j)));
                    if k > 0 {
                        e.insert((ri + 4 + 2 * j + s, self.input(k - 1, j)));
                    }
                }
            }
            for s in 0..2 {
                e.insert((ri + 8 + s, self.input(k, 2)));
                e.insert((ri + 10 + s, self.input(k, 2)));
                if k > 0 {
                    e.insert((ri + 10 + s, self.input(k - 1, 2)));
                }
            }
            for j in 0..2 {
                for s in 0..2 {
                    let row = ri + 12 + 2 * j + s;
                    e.insert((row, self.state(k + 1, j)));
                    if k > 0 {
                        e.insert((row, self.state(k, j)));
                    }
                    e.insert((row, self.slack(j)));
                }
            }
            for (axis, sv) in [(0, 2), (1, 4)] {
                for s in 0..2 {
                    let row = ri + 16 + 2 * axis + s;
                    e.insert((row, self.state(k + 1, sv)));
                    e.insert((row, self.slack(2 + axis)));
                }
            }
        }
        let rs = (6 + STAGE_ROWS) * n_st;
        for j in 0..SLACKS {
            e.insert((rs + j, self.slack(j)));
        }
        e
    }

    /// The cost's residual terms for a tick of `dt_s` (refilled in place: after the first
    /// call the vector has its capacity, so a later dt change does not allocate).
    fn build_cost(&mut self, dt_s: f64) {
        let n_st = self.mpc.horizon_steps;
        let w = self.mpc.weights;
        let mut terms = std::mem::take(&mut self.terms);
        terms.clear();
        terms.reserve(16 * n_st);
        let term = |w: f64, vars: &[(usize, f64)], konst: Konst| {
            let mut t = Term {
                w,
                vars: [(0, 0.0); 3],
                nvars: vars.len(),
                konst,
            };
            t.vars[..vars.len()].copy_from_slice(vars);
            t
        };
        for k in 0..n_st {
            let h = self.stage_len(k, dt_s);
            for j in 0..2 {
                // velocity tracking at the end of stage k, weighted by the stage length so the
                // short first stage does not count as much as a long one
                terms.push(term(
                    w.velocity[j] * h / self.mpc.step_s,
                    &[(self.state(k + 1, j), 1.0)],
                    Konst::Reference { k: k + 1, j },
                ));
                // lean effort about the quasi-static lean of the reference (the baseline's answer
                // at that speed): a plain ‖φc‖² would trade a steady speed error for less lean
                terms.push(term(
                    w.lean[j] * h / self.mpc.step_s,
                    &[(self.input(k, j), 1.0)],
                    Konst::LeanReference { k, j },
                ));
                // lean rate (u_k − u_{k−1}) / h_k, weighted by the stage's share of time
                let share = h / self.mpc.step_s;
                if k == 0 {
                    terms.push(term(
                        w.lean_rate[j] * share,
                        &[(self.input(0, j), 1.0 / h)],
                        Konst::Prev { j, f: 1.0 / h },
                    ));
                } else {
                    terms.push(term(
                        w.lean_rate[j],
                        &[
                            (self.input(k, j), 1.0 / h),
                            (self.input(k - 1, j), -1.0 / h),
                        ],
                        Konst::Zero,
                    ));
                }
                // acceleration (q̇_{k+1} − q̇_k)/h and jerk (a_k − a_{k−1})/h from stage 1 on:
                // the first stage's chair acceleration is committed (the lean that drives it is
                // already there) and, over one 10 ms tick, a difference quotient of the
                // measured speed is mostly sensor noise
                if k >= 1 {
                    terms.push(term(
                        w.accel[j],
                        &[
                            (self.state(k + 1, j), 1.0 / h),
                            (self.state(k, j), -1.0 / h),
                        ],
                        Konst::Zero,
                    ));
                }
                if k >= 2 {
                    terms.push(term(
                        w.jerk[j],
                        &[
                            (self.state(k + 1, j), 1.0 / (h * h)),
                            (self.state(k, j), -2.0 / (h * h)),
                            (self.state(k - 1, j), 1.0 / (h * h)),
                        ],
                        Konst::Zero,
                    ));
                }
            }
            // steering rate
            let b = self.input(k, 2);
            if k == 0 {
                terms.push(term(
                    w.steering_rate * h / self.mpc.step_s,
                    &[(b, 1.0 / h)],
                    Konst::Prev { j: 2, f: 1.0 / h },
                ));
            } else {
                terms.push(term(
                    w.steering_rate,
                    &[(b, 1.0 / h), (self.input(k - 1, 2), -1.0 / h)],
                    Konst::Zero,
                ));
            }
        }
        self.terms = terms;
    }

    /// Refills everything that depends only on dt: P, the lean model, the constant rows.
    fn rebuild_for_dt(&mut self, dt_s: f64) {
        if self.dt_built_s == dt_s {
            return;
        }
        // the term list's coefficients depend on dt; its length and order do not
        self.build_cost(dt_s);
        self.qp.p.nzval.iter_mut().for_each(|v| *v = 0.0);
        for ti in 0..self.terms.len() {
            let t = self.terms[ti];
            for i in 0..t.nvars {
                for j in 0..t.nvars {
                    let (a, ca) = t.vars[i];
                    let (b, cb) = t.vars[j];
                    if a <= b {
                        // P = 2 Σ w c cᵀ (upper triangle; off-diagonal pairs appear twice in
                        // the double loop, once per order, and only a ≤ b is stored)
                        if let Some(idx) = self.qp.p.index(a, b) {
                            self.qp.p.nzval[idx] += 2.0 * t.w * ca * cb;
                        }
                    }
                }
            }
        }
        let ws = self.mpc.weights.slack_quadratic;
        for s in 0..SLACKS {
            let v = self.slack(s);
            if let Some(idx) = self.qp.p.index(v, v) {
                self.qp.p.nzval[idx] += 2.0 * ws;
            }
        }
        let lr = self.mpc.lean_response;
        self.lean_d = [lr.discretize(dt_s), lr.discretize(self.mpc.step_s)];
        self.fill_constant_rows(dt_s);
        self.dt_built_s = dt_s;
    }

    /// Constraint entries that depend only on dt (lean dynamics, bounds, slack rows).
    fn fill_constant_rows(&mut self, dt_s: f64) {
        let n_st = self.mpc.horizon_steps;
        for k in 0..n_st {
            let h = self.stage_len(k, dt_s);
            let (ad, bd) = self.lean_d[usize::from(k > 0)];
            let r = 6 * k;
            for (axis, (sp, sr)) in [(2, 3), (4, 5)].into_iter().enumerate() {
                for (i, row) in [(0, r + sp), (1, r + sr)] {
                    for c in [sp, sr] {
                        let col = self.state(k + 1, c);
                        let one = if c == [sp, sr][i] { 1.0 } else { 0.0 };
                        self.qp.a.set(row, col, one);
                    }
                    if k > 0 {
                        let (c0, c1) = (self.state(k, sp), self.state(k, sr));
                        self.qp.a.set(row, c0, -ad[(i, 0)]);
                        self.qp.a.set(row, c1, -ad[(i, 1)]);
                    }
                    self.qp.a.set(row, 3 * k + axis, -bd[i]);
                }
            }
            let ri = 6 * n_st + STAGE_ROWS * k;
            let t = self.cfg.tuning;
            let lims = [t.lean_limit_rad, t.lateral_lean_limit_rad];
            for j in 0..2 {
                for s in 0..2 {
                    let sign = if s == 0 { 1.0 } else { -1.0 };
                    self.qp.a.set(ri + 2 * j + s, 3 * k + j, sign);
                    self.qp.b[ri + 2 * j + s] = lims[j];
                    self.qp.a.set(ri + 4 + 2 * j + s, 3 * k + j, sign);
                    if k > 0 {
                        self.qp.a.set(ri + 4 + 2 * j + s, 3 * (k - 1) + j, -sign);
                        self.qp.b[ri + 4 + 2 * j + s] = t.lean_rate_limit_rad_s * h;
                    }
                }
            }
            for s in 0..2 {
                let sign = if s == 0 { 1.0 } else { -1.0 };
                self.qp.a.set(ri + 8 + s, 3 * k + 2, sign);
                self.qp.b[ri + 8 + s] = self.steer.beta_limit_rad;
                self.qp.a.set(ri + 10 + s, 3 * k + 2, sign);
                if k > 0 {
                    self.qp.a.set(ri + 10 + s, 3 * (k - 1) + 2, -sign);
                    self.qp.b[ri + 10 + s] = self.steer.beta_rate_limit_rad_s * h;
                }
            }
            // the first stage's acceleration rows stay in the pattern but empty (`0 ≤ a_max h`):
            // that acceleration is committed, and bounding a 10 ms difference of the measured
            // speed would bound its noise
            let acc = [t.accel_limit_m_s2, t.yaw_accel_limit_rad_s2];
            let on = if k > 0 { 1.0 } else { 0.0 };
            for j in 0..2 {
                for s in 0..2 {
                    let sign = if s == 0 { 1.0 } else { -1.0 };
                    let row = ri + 12 + 2 * j + s;
                    self.qp.a.set(row, self.state(k + 1, j), on * sign);
                    if k > 0 {
                        self.qp.a.set(row, self.state(k, j), -sign);
                    }
                    self.qp.a.set(row, self.slack(j), -on * h);
                    self.qp.b[row] = acc[j] * h;
                }
            }
            let (fb, wb) = (
                self.arm_force_lean_bound_rad(),
                self.workspace_lean_bound_rad(),
            );
            for (axis, sv) in [(0, 2), (1, 4)] {
                for s in 0..2 {
                    let sign = if s == 0 { 1.0 } else { -1.0 };
                    let row = ri + 16 + 2 * axis + s;
                    self.qp.a.set(row, self.state(k + 1, sv), sign);
                    self.qp.a.set(row, self.slack(2 + axis), -1.0);
                    self.qp.b[row] = fb[axis].min(wb[axis]);
                }
            }
        }
        let rs = (6 + STAGE_ROWS) * n_st;
        for j in 0..SLACKS {
            self.qp.a.set(rs + j, self.slack(j), -1.0);
            self.qp.b[rs + j] = 0.0;
        }
    }

    /// Predicts the shaped command over the horizon: from its speed and rate now toward its
    /// goal, one controller tick at a time with the shaper's ramp ([`jerk_limited`], the tuning's
    /// acceleration bounds and [`MpcConfig::reference_jerk`]), sampled (linearly between ticks)
    /// at every state time.
    fn predict_reference(&mut self, input: &PushingInput) {
        let dt = input.dt_s;
        let st = input.prediction;
        let acc = [
            self.cfg.tuning.accel_limit_m_s2,
            self.cfg.tuning.yaw_accel_limit_rad_s2,
        ];
        let now = [input.speed_des.forward_m_s, input.speed_des.yaw_rate_rad_s];
        let n_st = self.mpc.horizon_steps;
        for j in 0..2 {
            let (mut v, mut r) = (now[j], st.speed_rate[j].clamp(-acc[j], acc[j]));
            let mut t = 0.0;
            let mut k = 1;
            // at most horizon / dt + 1 ticks (the horizon is bounded by MAX_HORIZON stages)
            while k <= n_st {
                let (v1, r1) = jerk_limited(
                    v,
                    r,
                    st.speed_goal[j],
                    acc[j],
                    self.mpc.reference_jerk[j],
                    dt,
                );
                while k <= n_st && self.state_time(k, dt) <= t + dt + 1e-12 {
                    let f = ((self.state_time(k, dt) - t) / dt).clamp(0.0, 1.0);
                    self.reference[k][j] = v + f * (v1 - v);
                    k += 1;
                }
                (v, r, t) = (v1, r1, t + dt);
            }
        }
    }

    fn fill(&mut self, input: &PushingInput) -> Result<(), ProblemError> {
        input.check()?;
        let st = input.prediction;
        let finite = st
            .speed
            .iter()
            .chain(&st.lean_state)
            .chain(&st.speed_goal)
            .chain(&st.speed_rate)
            .chain(&st.accel_offset)
            .all(|v| v.is_finite());
        if !finite {
            return Err(ProblemError::NonFinite("mpc_state"));
        }
        let dt = input.dt_s;
        self.rebuild_for_dt(dt);
        self.predict_reference(input);
        let n_st = self.mpc.horizon_steps;
        let p = &input.params;
        let mut m = mass_matrix(p);
        // the lean may also accelerate the robot (MpcConfig::robot_added_mass_kg)
        m[(0, 0)] += self.mpc.robot_added_mass_kg;
        let Some(m_inv) = m.try_inverse() else {
            return Err(ProblemError::NonFinite("mass_matrix"));
        };
        // ---- cost: q = −2 Σ w d c, plus the slack's linear penalty
        self.qp.q.iter_mut().for_each(|v| *v = 0.0);
        for t in &self.terms {
            let d = match t.konst {
                Konst::Zero => 0.0,
                Konst::Reference { k, j } => self.reference_speed(k)[j],
                Konst::LeanReference { k, j } => {
                    self.quasi_static_lean(input, self.reference_speed(k + 1))[j]
                }
                Konst::Prev { j, f } => {
                    f * if j < 2 {
                        input.lean_prev_rad[j]
                    } else {
                        input.beta_rad
                    }
                }
            };
            if d != 0.0 {
                for i in 0..t.nvars {
                    let (v, c) = t.vars[i];
                    self.qp.q[v] -= 2.0 * t.w * d * c;
                }
            }
        }
        for s in 0..SLACKS {
            let v = self.slack(s);
            self.qp.q[v] = self.mpc.weights.slack_linear;
        }
        // ---- chair dynamics, linearized about the last plan (or the present, at start). The
        // handle force follows the *commanded* lean's response: at steady state the body leans
        // g times the command (g: the fitted gain) while the chair feels Eq. 15's k φc, so the
        // achieved-lean state pushes with k/g per radian
        let k2 = 2.0 * self.cfg.force_per_lean_n_per_rad() / self.mpc.lean_response.gain;
        let d_off = input.handle_offset_m;
        let lw = input.rear_track_m;
        for k in 0..n_st {
            let h = self.stage_len(k, dt);
            let (qbar, beta_bar, phi_bar) = if self.have_plan {
                let q = if k == 0 {
                    st.speed
                } else {
                    [self.plan[self.state(k, 0)], self.plan[self.state(k, 1)]]
                };
                (
                    q,
                    self.plan[self.input(k, 2)],
                    [
                        self.plan[self.state(k + 1, 2)],
                        self.plan[self.state(k + 1, 4)],
                    ],
                )
            } else {
                (
                    st.speed,
                    input.beta_rad,
                    [st.lean_state[0], st.lean_state[2]],
                )
            };
            let (sb, cb) = beta_bar.sin_cos();
            // A(β) and ∂A/∂β
            let a = Matrix2::new(k2 * cb, -k2 * sb, -k2 * d_off * sb, -k2 * d_off * cb);
            let da = Matrix2::new(-k2 * sb, -k2 * cb, -k2 * d_off * cb, k2 * d_off * sb);
            let sbar = WheelchairSpeed {
                forward_m_s: qbar[0],
                yaw_rate_rad_s: qbar[1],
            };
            let f = coriolis(p, sbar) + attendant_model::wheelchair::viscous_friction(p, lw, sbar);
            let jf = demand_jacobian(p, lw, qbar);
            let g = m_inv * h;
            let ga = g * a;
            let gda = g * (da * Vector2::new(phi_bar[0], phi_bar[1]));
            let stay = Matrix2::identity() - g * jf;
            let qbar_v = Vector2::new(qbar[0], qbar[1]);
            let mut rhs = g
                * (jf * qbar_v - f - da * Vector2::new(phi_bar[0], phi_bar[1]) * beta_bar)
                + Vector2::new(st.accel_offset[0], st.accel_offset[1]) * h;
            if k == 0 {
                rhs += stay * Vector2::new(st.speed[0], st.speed[1]);
            }
            let r = 6 * k;
            for i in 0..2 {
                for j in 0..2 {
                    let s = self.state(k + 1, j);
                    self.qp.a.set(r + i, s, if i == j { 1.0 } else { 0.0 });
                    if k > 0 {
                        let s0 = self.state(k, j);
                        self.qp.a.set(r + i, s0, -stay[(i, j)]);
                    }
                }
                self.qp.a.set(r + i, self.state(k + 1, 2), -ga[(i, 0)]);
                self.qp.a.set(r + i, self.state(k + 1, 4), -ga[(i, 1)]);
                self.qp.a.set(r + i, self.input(k, 2), -gda[i]);
                self.qp.b[r + i] = rhs[i];
            }
            // lean rows: constant matrix, the first stage starts from the estimate
            for (sp, sr, ax) in [(2usize, 3usize, 0usize), (4, 5, 1)] {
                if k == 0 {
                    let (ad, _) = self.lean_d[0];
                    let x0 = Vector2::new(st.lean_state[2 * ax], st.lean_state[2 * ax + 1]);
                    let v0 = ad * x0;
                    self.qp.b[r + sp] = v0[0];
                    self.qp.b[r + sr] = v0[1];
                } else {
                    self.qp.b[r + sp] = 0.0;
                    self.qp.b[r + sr] = 0.0;
                }
            }
        }
        // ---- first-stage bounds that involve the present
        let ri = 6 * n_st;
        let t = self.cfg.tuning;
        for j in 0..2 {
            let prev = input.lean_prev_rad[j];
            self.qp.b[ri + 4 + 2 * j] = t.lean_rate_limit_rad_s * dt + prev;
            self.qp.b[ri + 4 + 2 * j + 1] = t.lean_rate_limit_rad_s * dt - prev;
        }
        let bstep = self.steer.beta_rate_limit_rad_s * dt;
        self.qp.b[ri + 10] = bstep + input.beta_rad;
        self.qp.b[ri + 11] = bstep - input.beta_rad;
        self.speed0 = st.speed;
        Ok(())
    }

    /// The lean that holds the chair at speeds `r` against the model's resistance and the
    /// disturbance estimate, with β now: `A(β) Φ = C(r) r + N(r) − M_w d̂` (Eq. 16–17).
    pub fn quasi_static_lean(&self, input: &PushingInput, r: [f64; 2]) -> [f64; 2] {
        let p = &input.params;
        let speed = WheelchairSpeed {
            forward_m_s: r[0],
            yaw_rate_rad_s: r[1],
        };
        let f = coriolis(p, speed)
            + attendant_model::wheelchair::viscous_friction(p, input.rear_track_m, speed);
        let d = Vector2::from(input.prediction.accel_offset);
        let demand = f - mass_matrix(p) * d;
        let k2 = 2.0 * self.cfg.force_per_lean_n_per_rad();
        let (sb, cb) = input.beta_rad.sin_cos();
        let a = Matrix2::new(
            k2 * cb,
            -k2 * sb,
            -k2 * input.handle_offset_m * sb,
            -k2 * input.handle_offset_m * cb,
        );
        match a.try_inverse() {
            Some(ai) => {
                let phi = ai * demand;
                [phi[0], phi[1]]
            }
            None => [0.0, 0.0],
        }
    }

    /// The reference speeds [v (m/s), ω (rad/s)] at state k = 1 … N of the last update (the
    /// shaped command's predicted future, [`MpcConfig::reference_jerk`]).
    pub fn reference_speed(&self, k: usize) -> [f64; 2] {
        self.reference[k.min(MAX_HORIZON)]
    }

    /// The planned trajectory of a solution: per state stage k = 1 … N, `(t_k, x_k)`.
    pub fn planned_state(&self, z: &[f64], k: usize) -> [f64; 6] {
        let mut x = [0.0; 6];
        for (j, v) in x.iter_mut().enumerate() {
            *v = z[self.state(k, j)];
        }
        x
    }

    /// The largest slack of a solution (how far the plan needs a soft bound relaxed).
    pub fn max_slack(&self, z: &[f64]) -> f64 {
        (0..SLACKS).map(|j| z[self.slack(j)]).fold(0.0, f64::max)
    }
}

impl PushingFormulation for Mpc {
    fn name(&self) -> &'static str {
        "mpc"
    }
    fn data(&self) -> &QpData {
        &self.qp
    }
    fn update(&mut self, input: &PushingInput) -> Result<(), ProblemError> {
        self.fill(input)
    }
    fn decode(&self, z: &[f64]) -> PushingDecision {
        let h0 = if self.dt_built_s.is_finite() {
            self.dt_built_s
        } else {
            1.0
        };
        PushingDecision {
            lean_rad: [z[0], z[1]],
            accel: [
                (z[self.state(1, 0)] - self.speed0[0]) / h0,
                (z[self.state(1, 1)] - self.speed0[1]) / h0,
            ],
            beta_rad: Some(z[2]),
        }
    }
    /// Remembers the solution as the next tick's linearization trajectory.
    fn accept(&mut self, z: &[f64]) {
        if z.len() == self.plan.len() && z.iter().all(|v| v.is_finite()) {
            self.plan.copy_from_slice(z);
            self.have_plan = true;
        } else {
            self.have_plan = false;
        }
    }
    /// Forgets the plan: after a failed solve the next tick linearizes about the present.
    fn reject(&mut self) {
        self.have_plan = false;
    }
}

/// `J_f = ∂(C(q̇)q̇ + N(q̇))/∂q̇` of the identification model (Eq. 9's Coriolis term and the
/// viscous bearing friction), analytic; the linearization's Jacobian, checked against finite
/// differences of `coriolis + viscous_friction` in the tests.
pub fn demand_jacobian(p: &InertialParameters, rear_track_m: f64, speed: [f64; 2]) -> Matrix2<f64> {
    let sigma = p.bearing_viscous_n_s_per_m;
    let mpx = p.first_moment_x_kg_m;
    let (v, w) = (speed[0], speed[1]);
    Matrix2::new(
        2.0 * sigma,
        -2.0 * mpx * w,
        mpx * w,
        mpx * v + 0.5 * sigma * rear_track_m * rear_track_m,
    )
}
