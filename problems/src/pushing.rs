//! The wheelchair-pushing formulations (Sec. IV-A), derived in `docs/pushing.md`.
//!
//! Quasi-static map from the CoM lean `Φ = [φ_x, φ_y]` (heading frame of the robot) to the
//! generalized wrench on the wheelchair `Γ = [F_x, τ_z]` (frame {W}):
//! ```text
//!  per-arm force  F^b = k Φ,   k = m g l / (2 r_z)                    (Eq. 14–15, linearized)
//!  Γ = A(β) Φ,   A(β) = 2k [[cos β, −sin β], [−d sin β, −d cos β]]    (Eq. 17–18, corrected)
//! ```
//! with β the robot's heading relative to the chair's, d the handle offset behind the rear axle
//! (the two handles' mean position is (−d, 0) in {W}). The paper's Eq. 18 drops the 1/(2 r_z).
//! The steady-state demand is `f = C_w(q̇_d) q̇_d + N_w(q̇_d)` (Eq. 16) from the identified φ.

use attendant_model::FieldError;
use attendant_model::validate::{non_negative, positive};
use attendant_model::wheelchair::{
    InertialParameters, WheelchairSpeed, coriolis, mass_matrix, viscous_friction,
};
use serde::{Deserialize, Serialize};

use crate::ProblemError;
use crate::qp::{ConeBlock, CscMatrix, QpData};

/// Weights and limits of the pushing problem (a controller's tuning; the robot's own numbers
/// are in [`PushingConfig`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PushingTuning {
    /// Q: weight of the wrench residual [force (1/N²), torque (1/(N·m)²)].
    pub wrench_weight: [f64; 2],
    /// R: weight of the lean [x, y], 1/rad².
    pub lean_weight: [f64; 2],
    /// W (constrained only): weight of the chair-acceleration error [v̇ (s⁴/m²), ω̇ (s⁴/rad²)].
    pub accel_weight: [f64; 2],
    /// S (constrained only): weight of the lean change per tick [x, y], 1/rad².
    pub lean_change_weight: [f64; 2],
    /// |φ_x| bound, rad.
    pub lean_limit_rad: f64,
    /// |φ_y| bound, rad (the lateral lean only trims the steering; keep it small).
    pub lateral_lean_limit_rad: f64,
    /// |φ̇| bound, rad/s (applied per tick as |Φ − Φ_prev| ≤ rate·dt).
    pub lean_rate_limit_rad_s: f64,
    /// |v̇| bound of the wheelchair (passenger comfort), m/s².
    pub accel_limit_m_s2: f64,
    /// |ω̇| bound of the wheelchair, rad/s².
    pub yaw_accel_limit_rad_s2: f64,
    /// Per-arm horizontal force bound, per axis, N.
    pub arm_force_limit_n: f64,
    /// Largest end-effector displacement from its target the workspace allows, per axis, m.
    pub workspace_margin_m: f64,
}

impl PushingTuning {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), FieldError> {
        for k in 0..2 {
            positive(&format!("wrench_weight[{k}]"), self.wrench_weight[k])?;
            positive(&format!("lean_weight[{k}]"), self.lean_weight[k])?;
            positive(&format!("accel_weight[{k}]"), self.accel_weight[k])?;
            non_negative(
                &format!("lean_change_weight[{k}]"),
                self.lean_change_weight[k],
            )?;
        }
        positive("lean_limit_rad", self.lean_limit_rad)?;
        positive("lateral_lean_limit_rad", self.lateral_lean_limit_rad)?;
        positive("lean_rate_limit_rad_s", self.lean_rate_limit_rad_s)?;
        positive("accel_limit_m_s2", self.accel_limit_m_s2)?;
        positive("yaw_accel_limit_rad_s2", self.yaw_accel_limit_rad_s2)?;
        positive("arm_force_limit_n", self.arm_force_limit_n)?;
        positive("workspace_margin_m", self.workspace_margin_m)
    }
}

/// The pushing problem: the robot's numbers and the tuning.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PushingConfig {
    /// Mass of the robot above the ball, kg (from the robot description).
    pub robot_mass_kg: f64,
    /// Distance of its CoM from the ball centre, m.
    pub com_distance_m: f64,
    /// Height of the handles above the ball centre, r_z, m.
    pub handle_height_above_ball_m: f64,
    /// Gravity, m/s².
    pub gravity_m_s2: f64,
    /// Impedance stiffness of the arms [x, y], N/m (force → displacement).
    pub impedance_stiffness_n_per_m: [f64; 2],
    /// Weights and limits.
    pub tuning: PushingTuning,
}

impl PushingConfig {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), FieldError> {
        positive("robot_mass_kg", self.robot_mass_kg)?;
        positive("com_distance_m", self.com_distance_m)?;
        positive(
            "handle_height_above_ball_m",
            self.handle_height_above_ball_m,
        )?;
        positive("gravity_m_s2", self.gravity_m_s2)?;
        for k in 0..2 {
            positive(
                &format!("impedance_stiffness_n_per_m[{k}]"),
                self.impedance_stiffness_n_per_m[k],
            )?;
        }
        self.tuning.validate().map_err(|e| e.within("tuning"))
    }

    /// Per-arm force per radian of CoM lean, `k = m g l / (2 r_z)`, N/rad (Eq. 15).
    pub fn force_per_lean_n_per_rad(&self) -> f64 {
        self.robot_mass_kg * self.gravity_m_s2 * self.com_distance_m
            / (2.0 * self.handle_height_above_ball_m)
    }
}

/// What a formulation needs each tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushingInput {
    /// Identified wheelchair parameters φ̂.
    pub params: InertialParameters,
    /// Rear-wheel track l_w, m.
    pub rear_track_m: f64,
    /// Handle offset d behind the rear axle, m.
    pub handle_offset_m: f64,
    /// Desired wheelchair speeds q̇_d.
    pub speed_des: WheelchairSpeed,
    /// Desired wheelchair accelerations [v̇, ω̇] (shaped command plus velocity feedback).
    pub accel_des: [f64; 2],
    /// Steering angle β: robot heading minus chair heading, rad.
    pub beta_rad: f64,
    /// The lean commanded last tick [x, y], rad.
    pub lean_prev_rad: [f64; 2],
    /// Tick length, s.
    pub dt_s: f64,
    /// The measured present the predictive formulation starts from (ignored by the
    /// quasi-static ones).
    pub prediction: crate::mpc::PredictionState,
}

impl PushingInput {
    pub(crate) fn check(&self) -> Result<(), ProblemError> {
        let p = self.params.to_vector();
        let vals = [
            ("params", p.iter().all(|v| v.is_finite())),
            ("rear_track_m", self.rear_track_m.is_finite()),
            ("handle_offset_m", self.handle_offset_m.is_finite()),
            (
                "speed_des",
                self.speed_des.forward_m_s.is_finite() && self.speed_des.yaw_rate_rad_s.is_finite(),
            ),
            ("accel_des", self.accel_des.iter().all(|v| v.is_finite())),
            ("beta_rad", self.beta_rad.is_finite()),
            (
                "lean_prev_rad",
                self.lean_prev_rad.iter().all(|v| v.is_finite()),
            ),
            ("dt_s", self.dt_s.is_finite() && self.dt_s > 0.0),
        ];
        match vals.iter().find(|(_, ok)| !ok) {
            Some((name, _)) => Err(ProblemError::NonFinite(name)),
            None => Ok(()),
        }
    }
}

/// The lean → wrench matrix A(β) (2×2, row-major): `Γ = A Φ`.
pub fn lean_to_wrench(cfg: &PushingConfig, handle_offset_m: f64, beta_rad: f64) -> [[f64; 2]; 2] {
    let k2 = 2.0 * cfg.force_per_lean_n_per_rad();
    let (s, c) = beta_rad.sin_cos();
    let d = handle_offset_m;
    [[k2 * c, -k2 * s], [-k2 * d * s, -k2 * d * c]]
}

/// Steady-state demand `f = C_w(q̇) q̇ + N_w(q̇)` (Eq. 16) at the speeds `q̇`.
pub fn steady_state_demand(
    p: &InertialParameters,
    rear_track_m: f64,
    speed: WheelchairSpeed,
) -> [f64; 2] {
    let f = coriolis(p, speed) + viscous_friction(p, rear_track_m, speed);
    [f[0], f[1]]
}

/// The demand the baseline matches: `f = C_w q̇_d + N_w(q̇_d) + M_w a_d` — the steady state of
/// Eq. 16 plus the inertia of the desired acceleration (zero a_d gives the paper's Eq. 16).
pub fn demand_with_accel(input: &PushingInput) -> [f64; 2] {
    let f = steady_state_demand(&input.params, input.rear_track_m, input.speed_des);
    let m = mass_matrix(&input.params);
    let [av, aw] = input.accel_des;
    [
        f[0] + m[(0, 0)] * av + m[(0, 1)] * aw,
        f[1] + m[(1, 0)] * av + m[(1, 1)] * aw,
    ]
}

/// What a formulation's solution means.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PushingDecision {
    /// CoM lean command [x, y], rad.
    pub lean_rad: [f64; 2],
    /// The chair acceleration the plan assumes [v̇, ω̇] (zero for the baseline).
    pub accel: [f64; 2],
    /// The steering angle β the plan chose, rad (`None`: the steering controller's, Sec. IV-B).
    pub beta_rad: Option<f64>,
}

/// A pushing formulation: fills its QP in place and reads a solution back.
pub trait PushingFormulation {
    /// Short name (`baseline`, `constrained`).
    fn name(&self) -> &'static str;
    /// The current QP data.
    fn data(&self) -> &QpData;
    /// Refills P, q, A, b for this tick (same sparsity).
    fn update(&mut self, input: &PushingInput) -> Result<(), ProblemError>;
    /// Interprets a solution vector.
    fn decode(&self, z: &[f64]) -> PushingDecision;
    /// Told the solution the controller used (a predictive formulation linearizes the next
    /// tick about it); the quasi-static formulations keep no state.
    fn accept(&mut self, _z: &[f64]) {}
    /// Told the solve failed (a predictive formulation then linearizes about the present).
    fn reject(&mut self) {}
}

fn dense_upper(n: usize) -> CscMatrix {
    CscMatrix::with_pattern(n, n, |r, c| r <= c)
}

/// Formulation 1, the paper's baseline (Eq. 19–20, minimizing over Φ — the paper's Eq. 19 writes
/// `min_f`): `min_Φ (AΦ − f)ᵀ Q (AΦ − f) + Φᵀ R Φ`, no constraints; closed form
/// `Φ = (AᵀQA + R)⁻¹AᵀQ f` with f from [`demand_with_accel`].
#[derive(Debug, Clone)]
pub struct Baseline {
    cfg: PushingConfig,
    qp: QpData,
}

impl Baseline {
    /// Builds the (empty) QP.
    pub fn new(cfg: PushingConfig) -> Result<Self, ProblemError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            qp: QpData {
                p: dense_upper(2),
                q: vec![0.0; 2],
                a: CscMatrix::with_pattern(0, 2, |_, _| false),
                b: Vec::new(),
                cones: Vec::new(),
                row_labels: Vec::new(),
                var_labels: vec!["lean_x_rad", "lean_y_rad"],
            },
        })
    }
}

/// `P = 2(GᵀQG + D)`, `q = −2GᵀQ f − 2 e` for a 2-row residual `G z − f` (G: 2×n) plus a
/// diagonal `D` and a linear term `e`, written into `qp` (upper triangle).
fn fill_least_squares(
    qp: &mut QpData,
    g: &[[f64; 4]; 2],
    n: usize,
    w: [f64; 2],
    f: [f64; 2],
    diag: &[f64],
    lin: &[f64],
) {
    for c in 0..n {
        for r in 0..=c {
            let mut v = 0.0;
            for k in 0..2 {
                v += g[k][r] * w[k] * g[k][c];
            }
            if r == c {
                v += diag[r];
            }
            qp.p.set(r, c, 2.0 * v);
        }
        let mut v = 0.0;
        for k in 0..2 {
            v += g[k][c] * w[k] * f[k];
        }
        qp.q[c] = -2.0 * v - 2.0 * lin[c];
    }
}

impl PushingFormulation for Baseline {
    fn name(&self) -> &'static str {
        "baseline"
    }
    fn data(&self) -> &QpData {
        &self.qp
    }
    fn update(&mut self, input: &PushingInput) -> Result<(), ProblemError> {
        input.check()?;
        let a = lean_to_wrench(&self.cfg, input.handle_offset_m, input.beta_rad);
        let f = demand_with_accel(input);
        let g = [[a[0][0], a[0][1], 0.0, 0.0], [a[1][0], a[1][1], 0.0, 0.0]];
        fill_least_squares(
            &mut self.qp,
            &g,
            2,
            self.cfg.tuning.wrench_weight,
            f,
            &self.cfg.tuning.lean_weight,
            &[0.0, 0.0],
        );
        Ok(())
    }
    fn decode(&self, z: &[f64]) -> PushingDecision {
        PushingDecision {
            lean_rad: [z[0], z[1]],
            accel: [0.0, 0.0],
            beta_rad: None,
        }
    }
}

/// Formulation 2, constrained: variables `z = [φ_x, φ_y, v̇, ω̇]`,
/// ```text
///  min ‖AΦ − M a − f‖²_Q + ‖Φ‖²_R + ‖a − a_d‖²_W + ‖Φ − Φ_prev‖²_S
///  s.t. |φ| ≤ φ_max, |Φ − Φ_prev| ≤ φ̇_max dt, |v̇| ≤ a_max, |ω̇| ≤ α_max,
///       |k φ| ≤ F_max (per arm), |k φ / K_imp| ≤ δ_max (end-effector workspace)
/// ```
/// The acceleration term `M a` lets the plan track steps faster than the friction time constant
/// while the bounds keep the passenger comfortable.
#[derive(Debug, Clone)]
pub struct Constrained {
    cfg: PushingConfig,
    qp: QpData,
}

/// Row labels of [`Constrained`], in order.
pub const CONSTRAINED_ROWS: [&str; 20] = [
    "lean_x_max",
    "lean_x_min",
    "lean_y_max",
    "lean_y_min",
    "lean_rate_x_max",
    "lean_rate_x_min",
    "lean_rate_y_max",
    "lean_rate_y_min",
    "chair_accel_max",
    "chair_accel_min",
    "chair_yaw_accel_max",
    "chair_yaw_accel_min",
    "arm_force_x_max",
    "arm_force_x_min",
    "arm_force_y_max",
    "arm_force_y_min",
    "workspace_x_max",
    "workspace_x_min",
    "workspace_y_max",
    "workspace_y_min",
];

impl Constrained {
    /// Builds the QP with its fixed sparsity.
    pub fn new(cfg: PushingConfig) -> Result<Self, ProblemError> {
        cfg.validate()?;
        // row i bounds variable var_of_row(i) with sign ±
        let var_of_row = |r: usize| match r {
            0 | 1 | 4 | 5 | 12 | 13 | 16 | 17 => 0,
            2 | 3 | 6 | 7 | 14 | 15 | 18 | 19 => 1,
            8 | 9 => 2,
            _ => 3,
        };
        let mut a = CscMatrix::with_pattern(20, 4, |r, c| var_of_row(r) == c);
        let k = cfg.force_per_lean_n_per_rad();
        for r in 0..20 {
            let sign = if r % 2 == 0 { 1.0 } else { -1.0 };
            let scale = match r {
                12..=15 => k,
                16..=17 => k / cfg.impedance_stiffness_n_per_m[0],
                18..=19 => k / cfg.impedance_stiffness_n_per_m[1],
                _ => 1.0,
            };
            a.set(r, var_of_row(r), sign * scale);
        }
        let mut qp = QpData {
            p: dense_upper(4),
            q: vec![0.0; 4],
            a,
            b: vec![0.0; 20],
            cones: vec![ConeBlock::NonNeg(20)],
            row_labels: CONSTRAINED_ROWS.to_vec(),
            var_labels: vec![
                "lean_x_rad",
                "lean_y_rad",
                "chair_accel_m_s2",
                "chair_yaw_accel_rad_s2",
            ],
        };
        let c = cfg;
        for r in [0, 1] {
            qp.b[r] = c.tuning.lean_limit_rad;
        }
        for r in [2, 3] {
            qp.b[r] = c.tuning.lateral_lean_limit_rad;
        }
        for r in [8, 9] {
            qp.b[r] = c.tuning.accel_limit_m_s2;
        }
        for r in [10, 11] {
            qp.b[r] = c.tuning.yaw_accel_limit_rad_s2;
        }
        for r in 12..16 {
            qp.b[r] = c.tuning.arm_force_limit_n;
        }
        for r in 16..20 {
            qp.b[r] = c.tuning.workspace_margin_m;
        }
        Ok(Self { cfg, qp })
    }
}

impl PushingFormulation for Constrained {
    fn name(&self) -> &'static str {
        "constrained"
    }
    fn data(&self) -> &QpData {
        &self.qp
    }
    fn update(&mut self, input: &PushingInput) -> Result<(), ProblemError> {
        input.check()?;
        let a = lean_to_wrench(&self.cfg, input.handle_offset_m, input.beta_rad);
        let f = steady_state_demand(&input.params, input.rear_track_m, input.speed_des);
        let m = mass_matrix(&input.params);
        let g = [
            [a[0][0], a[0][1], -m[(0, 0)], -m[(0, 1)]],
            [a[1][0], a[1][1], -m[(1, 0)], -m[(1, 1)]],
        ];
        let c = &self.cfg;
        let diag = [
            c.tuning.lean_weight[0] + c.tuning.lean_change_weight[0],
            c.tuning.lean_weight[1] + c.tuning.lean_change_weight[1],
            c.tuning.accel_weight[0],
            c.tuning.accel_weight[1],
        ];
        let lin = [
            c.tuning.lean_change_weight[0] * input.lean_prev_rad[0],
            c.tuning.lean_change_weight[1] * input.lean_prev_rad[1],
            c.tuning.accel_weight[0] * input.accel_des[0],
            c.tuning.accel_weight[1] * input.accel_des[1],
        ];
        fill_least_squares(&mut self.qp, &g, 4, c.tuning.wrench_weight, f, &diag, &lin);
        let step = c.tuning.lean_rate_limit_rad_s * input.dt_s;
        let [px, py] = input.lean_prev_rad;
        self.qp.b[4] = step + px;
        self.qp.b[5] = step - px;
        self.qp.b[6] = step + py;
        self.qp.b[7] = step - py;
        Ok(())
    }
    fn decode(&self, z: &[f64]) -> PushingDecision {
        PushingDecision {
            lean_rad: [z[0], z[1]],
            accel: [z[2], z[3]],
            beta_rad: None,
        }
    }
}
