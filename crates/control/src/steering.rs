//! Steering controller (Sec. IV-B), derived in `docs/pushing.md`.
//!
//! The robot stands so that the rear-axle midpoint of the chair lies on its x axis, at the
//! stand-off D, and turns its heading by β relative to the chair's. Both hands push along the
//! robot's x: in {W} the per-arm force is `F^w = R(β) k Φ`, and the two handles (at `(−d, ±l_h/2)`)
//! give `Γ = [2k cos β φ_x, −2 k d sin β φ_x]` for a forward lean alone. Matching the demand
//! `f = [f_v, f_ω]` with φ_y = 0:
//! ```text
//!  tan β = −f_ω / (d f_v)
//! ```
//! With the viscous model and a centred CoM, `f_ω/f_v = (σ l_w²/2 ω)/(2σ v)`, so
//! `tan β = −ω l_w² / (4 d v)`: the paper's Eq. 21, `sin β = ω l_w/(4 v d)`, has l_w where
//! l_w² belongs (it is not dimensionless) and sin for tan, and its Eq. 22 uses l_w where the
//! handle spacing l_h belongs. Turning in place (f_v → 0) asks for |β| → 90°: β is clamped to
//! ±35° (arm workspace) and the lateral lean φ_y supplies the rest (the QP sees the clamped β).
//!
//! End-effector targets in the target frame {T} (commanded robot heading, origin at the ball
//! centre): `r_{L,R} = (D, 0) + R(−β) (−d, ±l_h/2)` at height `h_handle − r_ball`.

use crate::command::ShapedCommand;
use attendant_model::FieldError;
use attendant_model::validate::{non_negative, positive};
use serde::{Deserialize, Serialize};

/// Steering parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SteeringConfig {
    /// |β| limit from the arm workspace, degrees (paper: 35).
    pub beta_limit_deg: f64,
    /// |β̇| limit, rad/s (the hands move the targets; keep it gentle).
    pub beta_rate_limit_rad_s: f64,
    /// Demand magnitude below which β is held (no direction to steer toward), N.
    pub min_demand_n: f64,
    /// β is held where it is (instead of following the demand) while the commanded forward
    /// speed is below this, m/s, and whenever the command is at rest (speed, yaw rate, their
    /// accelerations and goals zero); 0 = only at rest. Quasi-static formulations only (the
    /// MPC chooses β itself). With no forward force β cannot steer, but its motion still turns
    /// the chair (the chair's yaw relative to the robot is −β): at a standstill the velocity
    /// integral's residue over f_v ≈ 0 has an atan of ±90° and wound β to the 35° clamp,
    /// twisting the stopped chair; turning in place from rest β wound at its rate bound and the
    /// yaw rate overshot (38 % with the orbit feed-forward, held 6.8 %); entering a turn in
    /// place from a turn at speed, β unwinding at 0.1 rad/s took 0.1 rad/s off the chair's yaw
    /// rate (docs/pushing.md, "steering at low speed"). Typical 0.05–0.15.
    pub hold_below_m_s: f64,
    /// Largest lead of β over the chair's measured relative heading (−heading from the hands,
    /// when the pushing controller has them), degrees: β moves no further from the measured
    /// angle than this, follows (at its rate bound) a chair that unwinds ahead of it, and
    /// neither chases nor leaves a chair that swung out beyond it (the targets' couple then
    /// holds it back) — so the hands' targets never run ahead of a chair its casters hold.
    /// The hands' x mismatch is then about l_h × the lead (Fig. 5). Chasing a chair that swung
    /// out too let it swing past the ±35° limit (achieved β 40–45° in the constraint suite).
    /// Shipped 1 (0.5 left the steady curve of Fig. 6 to the lateral lean); typical 0.5–2.
    /// Absent = no limit.
    #[serde(default)]
    pub lead_limit_deg: Option<f64>,
}

impl SteeringConfig {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), FieldError> {
        positive("beta_limit_deg", self.beta_limit_deg)?;
        if self.beta_limit_deg >= 89.0 {
            return Err(FieldError::new("beta_limit_deg", "must be below 89°"));
        }
        positive("beta_rate_limit_rad_s", self.beta_rate_limit_rad_s)?;
        positive("min_demand_n", self.min_demand_n)?;
        // 0 holds β only at rest
        non_negative("hold_below_m_s", self.hold_below_m_s)?;
        if let Some(l) = self.lead_limit_deg {
            positive("lead_limit_deg", l)?;
        }
        Ok(())
    }
}

/// The β the geometry asks for, before limits: `atan(−f_ω / (d f_v))`, continuous through
/// f_v = 0 (±90°), rad.
pub fn ideal_beta_rad(demand: [f64; 2], handle_offset_m: f64) -> f64 {
    let [fv, fw] = demand;
    let sign = if fv < 0.0 { -1.0 } else { 1.0 };
    (-fw * sign).atan2(handle_offset_m * fv.abs())
}

/// The paper's Eq. 21, for comparison: `asin(ω l_w / (4 v d))` (NaN where |argument| > 1).
pub fn paper_beta_rad(
    v_m_s: f64,
    omega_rad_s: f64,
    rear_track_m: f64,
    handle_offset_m: f64,
) -> f64 {
    (omega_rad_s * rear_track_m / (4.0 * v_m_s * handle_offset_m)).asin()
}

/// End-effector targets [left, right] in {T}, m.
pub fn ee_targets_t_m(
    beta_rad: f64,
    standoff_axle_m: f64,
    handle_offset_m: f64,
    handle_spacing_m: f64,
    height_above_ball_m: f64,
) -> [[f64; 3]; 2] {
    let (s, c) = (-beta_rad).sin_cos();
    let rot = |x: f64, y: f64| (c * x - s * y, s * x + c * y);
    let (lx, ly) = rot(-handle_offset_m, 0.5 * handle_spacing_m);
    let (rx, ry) = rot(-handle_offset_m, -0.5 * handle_spacing_m);
    [
        [standoff_axle_m + lx, ly, height_above_ball_m],
        [standoff_axle_m + rx, ry, height_above_ball_m],
    ]
}

/// Rate-limited, clamped β.
#[derive(Debug, Clone)]
pub struct Steering {
    cfg: SteeringConfig,
    beta_rad: f64,
    measured_rad: Option<f64>,
}

/// Steering output.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct SteeringOutput {
    /// β used this tick, rad.
    pub beta_rad: f64,
    /// β the geometry asked for, rad.
    pub ideal_beta_rad: f64,
    /// Whether the ±limit clamped it.
    pub clamped: bool,
}

impl Steering {
    /// Starts at β = 0.
    pub fn new(cfg: SteeringConfig) -> Result<Self, FieldError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            beta_rad: 0.0,
            measured_rad: None,
        })
    }

    /// The limit, rad.
    pub fn limit_rad(&self) -> f64 {
        self.cfg.beta_limit_deg.to_radians()
    }

    /// One tick: the demand `f` (N, N·m) and the handle offset d (m).
    pub fn step(&mut self, demand: [f64; 2], handle_offset_m: f64, dt_s: f64) -> SteeringOutput {
        let ok = demand.iter().all(|v| v.is_finite())
            && handle_offset_m.is_finite()
            && handle_offset_m > 0.0;
        let big = demand[0].hypot(demand[1] / handle_offset_m.max(1e-3)) > self.cfg.min_demand_n;
        let ideal = if ok && big {
            ideal_beta_rad(demand, handle_offset_m)
        } else {
            self.beta_rad
        };
        self.follow(ideal, dt_s)
    }

    /// One tick of the steering law under the tracked command: β is held while the command is
    /// at rest or its speed is below `hold_below_m_s` (no forward force to steer with), and
    /// follows [`Self::step`] otherwise.
    pub fn step_commanded(
        &mut self,
        demand: [f64; 2],
        handle_offset_m: f64,
        command: &ShapedCommand,
        dt_s: f64,
    ) -> SteeringOutput {
        if command.at_rest() || command.v_m_s.abs() < self.cfg.hold_below_m_s {
            self.follow(self.beta_rad, dt_s)
        } else {
            self.step(demand, handle_offset_m, dt_s)
        }
    }

    /// The chair's measured β this tick (the negative of its heading in {T} from the hands),
    /// rad; `None` (or non-finite) if unknown. Used by `lead_limit_deg`.
    pub fn set_measured(&mut self, measured_rad: Option<f64>) {
        self.measured_rad = measured_rad.filter(|m| m.is_finite());
    }

    /// The steering angle now, rad.
    pub fn beta_rad(&self) -> f64 {
        self.beta_rad
    }

    /// Moves β toward `wanted_rad` (e.g. the MPC's choice) within the limit and the rate bound;
    /// a non-finite wanted angle holds β.
    pub fn follow(&mut self, wanted_rad: f64, dt_s: f64) -> SteeringOutput {
        let ideal = if wanted_rad.is_finite() {
            wanted_rad
        } else {
            self.beta_rad
        };
        let lim = self.limit_rad();
        let limited = ideal.clamp(-lim, lim);
        let mut target = limited;
        if let (Some(lead_deg), Some(m)) = (self.cfg.lead_limit_deg, self.measured_rad) {
            // β goes no further from the chair than the lead; a chair that has swung out beyond
            // β is not chased (the targets' couple holds it back), one that unwound ahead of β is
            let lead = lead_deg.to_radians();
            let gap = (self.beta_rad - m).abs();
            let inside = m.abs() < self.beta_rad.abs() || m * self.beta_rad < 0.0;
            let allowed = if inside { lead } else { lead.max(gap) };
            target = target.clamp(m - allowed, m + allowed).clamp(-lim, lim);
        }
        let dt = if dt_s.is_finite() && dt_s > 0.0 {
            dt_s
        } else {
            0.0
        };
        let step = self.cfg.beta_rate_limit_rad_s * dt;
        self.beta_rad += (target - self.beta_rad).clamp(-step, step);
        SteeringOutput {
            beta_rad: self.beta_rad,
            ideal_beta_rad: ideal,
            clamped: limited != ideal,
        }
    }
}
