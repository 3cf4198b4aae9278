//! Balancing controller (Sec. II-C): per balancing plane, a PID on the CoM lean angle cascaded
//! with a PD on the ball velocity, plus a PD on body yaw. Design and tuning in
//! `docs/balancing.md`.
//!
//! ```text
//!  ψ_d = clamp(ψ_cmd + k_v (v_cmd − v) + k_x (x_ref − x), ±lean_limit)    (station keeping, optional)
//!  e   = ψ − ψ_d,  ψ = φ + δ(q_arms)                                       (CoM lean, CoM compensation)
//!  v_d = clamp(K_p e + K_i ∫e + K_d φ̇, ±v_max)                            (outer PID → ball velocity)
//!  τ   = clamp(B_p (v_d − v) + B_d d/dt(v_d − v), ±τ_max)                  (inner PD → drive torque)
//! ```
//! The integral stops while the torque saturates in the direction that would grow it
//! (conditional-integration anti-windup). Leaning the body forward makes the ball chase it:
//! with the inner loop fast, `ẍ ≈ K_i e + K_p ė`, which is stable when
//! `K_i (a + b)/r > m g l` (see the doc).

use attendant_interface::{BallEncoders, ImuReading};
use serde::{Deserialize, Serialize};

use attendant_model::FieldError;
use attendant_model::validate::{non_negative, positive};

/// Gains and limits of the balancing controller.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BalanceConfig {
    /// Outer PID proportional gain, (m/s)/rad. Typical 5–12.
    pub lean_kp_m_s_per_rad: f64,
    /// Outer PID integral gain, (m/s²)/rad. Must exceed m g l r/(a + b) ≈ 8.7 for our robot; typical 15–30.
    pub lean_ki_m_s2_per_rad: f64,
    /// Outer PID derivative gain on the measured lean rate, m/rad. Typical 0–1.
    pub lean_kd_m_per_rad: f64,
    /// The same gain while the layer above commands the lean (`release_position`, i.e. while
    /// pushing), m/rad: with a chair on the arms the lean loop needs more damping than alone.
    /// Typical 0.3–0.8; docs/balancing.md.
    pub pushing_lean_kd_m_per_rad: f64,
    /// Inner PD proportional gain on the ball-velocity error, N·m/(m/s). Typical 50–150.
    pub velocity_kp_n_m_s_per_m: f64,
    /// Inner PD derivative gain, N·m/(m/s²). Typical 0–2.
    pub velocity_kd_n_m_s2_per_m: f64,
    /// Cut-off of the first-order filter on the inner derivative, Hz.
    pub derivative_filter_hz: f64,
    /// Station keeping: lean per metre of position error, rad/m (0 disables). Typical 0.03–0.1.
    pub station_kx_rad_per_m: f64,
    /// Station keeping: lean per m/s of ball-velocity error, rad/(m/s) (0 disables). Typical 0.05–0.2.
    pub station_kv_rad_s_per_m: f64,
    /// Station keeping: lean per m·s of integrated position error, rad/(m·s) (0 disables); it
    /// removes the offset a constant IMU bias would leave. Typical 0.01–0.05.
    pub station_ki_rad_per_m_s: f64,
    /// Largest lean the position integral may contribute, rad.
    pub station_integral_limit_rad: f64,
    /// Drive Coulomb friction compensated feed-forward, N·m (≤ the drive's; 0 disables).
    pub friction_compensation_n_m: f64,
    /// Relative ball rate over which the compensation fades in (tanh), rad/s.
    pub friction_compensation_smoothing_rad_s: f64,
    /// Largest CoM lean the balancer will track, rad. Typical 0.15–0.3.
    pub lean_limit_rad: f64,
    /// Largest ball-velocity command of the outer loop, m/s.
    pub ball_speed_limit_m_s: f64,
    /// Ball drive torque limit, N·m (≤ the drive's).
    pub torque_limit_n_m: f64,
    /// Yaw PD proportional gain, N·m/rad.
    pub yaw_kp_n_m_per_rad: f64,
    /// Yaw PD derivative gain, N·m·s/rad.
    pub yaw_kd_n_m_s_per_rad: f64,
    /// Yaw drive torque limit, N·m.
    pub yaw_torque_limit_n_m: f64,
    /// Beyond this body lean the robot is falling: torques go to zero and `fallen` is set, rad.
    pub fall_lean_rad: f64,
    /// Ball radius, m (from the robot description).
    pub ball_radius_m: f64,
    /// Across an IMU gap, dead-reckon the lean through the body's linear lean response to the
    /// balancer's own torque and to gravity ([`LeanResponseModel`]) instead of at the last
    /// measured rates alone. The model comes from the robot description (`LowLevel` builds
    /// it); without one (a bare [`Balancer::new`]) the flag changes nothing.
    pub dead_reckon_with_model: bool,
    /// Cut-off of the filters that give an IMU gap its starting point, Hz (with the model on):
    /// the lean (gyro-propagated, pulled towards the attitude reading) where the belief starts,
    /// and low-passes of the lean, the lean acceleration (differenced gyro rates) and the
    /// balancer's torque, from which the model's increments run — not from the last raw sample
    /// at rest, whose noise the balancer would otherwise answer with a torque offset held
    /// through the gap (3–4 N·m from a 2.5σ sample at sensor noise ×2.3–2.9, the true lean rate
    /// past its limit; docs/balancing.md). 0 starts from the last sample at zero acceleration
    /// (no filter). Typical 2–10; a file without the key gets the shipped 3 (the lag is
    /// ≈ 1/(2π f), the noise passed ∝ α = 1 − exp(−2π f dt)).
    #[serde(default = "shipped_dead_reckon_filter_hz")]
    pub dead_reckon_filter_hz: f64,
}

fn shipped_dead_reckon_filter_hz() -> f64 {
    3.0
}

impl BalanceConfig {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), FieldError> {
        positive("lean_kp_m_s_per_rad", self.lean_kp_m_s_per_rad)?;
        positive("lean_ki_m_s2_per_rad", self.lean_ki_m_s2_per_rad)?;
        non_negative("lean_kd_m_per_rad", self.lean_kd_m_per_rad)?;
        non_negative("pushing_lean_kd_m_per_rad", self.pushing_lean_kd_m_per_rad)?;
        positive("velocity_kp_n_m_s_per_m", self.velocity_kp_n_m_s_per_m)?;
        non_negative("velocity_kd_n_m_s2_per_m", self.velocity_kd_n_m_s2_per_m)?;
        positive("derivative_filter_hz", self.derivative_filter_hz)?;
        non_negative("station_kx_rad_per_m", self.station_kx_rad_per_m)?;
        non_negative("station_kv_rad_s_per_m", self.station_kv_rad_s_per_m)?;
        non_negative("station_ki_rad_per_m_s", self.station_ki_rad_per_m_s)?;
        non_negative(
            "station_integral_limit_rad",
            self.station_integral_limit_rad,
        )?;
        non_negative("friction_compensation_n_m", self.friction_compensation_n_m)?;
        positive(
            "friction_compensation_smoothing_rad_s",
            self.friction_compensation_smoothing_rad_s,
        )?;
        positive("lean_limit_rad", self.lean_limit_rad)?;
        positive("ball_speed_limit_m_s", self.ball_speed_limit_m_s)?;
        positive("torque_limit_n_m", self.torque_limit_n_m)?;
        non_negative("yaw_kp_n_m_per_rad", self.yaw_kp_n_m_per_rad)?;
        non_negative("yaw_kd_n_m_s_per_rad", self.yaw_kd_n_m_s_per_rad)?;
        positive("yaw_torque_limit_n_m", self.yaw_torque_limit_n_m)?;
        positive("fall_lean_rad", self.fall_lean_rad)?;
        positive("ball_radius_m", self.ball_radius_m)?;
        non_negative("dead_reckon_filter_hz", self.dead_reckon_filter_hz)?;
        if self.fall_lean_rad <= self.lean_limit_rad {
            return Err(FieldError::new(
                "fall_lean_rad",
                format!(
                    "must exceed lean_limit_rad = {} rad, got {}",
                    self.lean_limit_rad, self.fall_lean_rad
                ),
            ));
        }
        Ok(())
    }
}

/// What the layer above asks of the balancer, in the heading frame {H}.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BalanceCommand {
    /// Desired CoM lean [x, y], rad (the pushing controller's Φ).
    pub com_lean_rad: [f64; 2],
    /// Desired ball velocity [x, y] in {H}, m/s (used by station keeping).
    pub ball_velocity_m_s: [f64; 2],
    /// Desired body yaw, rad.
    pub yaw_rad: f64,
    /// Desired yaw rate, rad/s.
    pub yaw_rate_rad_s: f64,
    /// True when the layer above commands the lean (pushing): the position terms of station
    /// keeping are off (the odometry reference follows the robot); the velocity term stays.
    pub release_position: bool,
}

/// One tick's input.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BalanceInput {
    /// IMU reading (last good one if `imu_valid` is false).
    pub imu: ImuReading,
    /// False if the IMU sample was dropped or is stale.
    pub imu_valid: bool,
    /// Ball encoders.
    pub ball: BallEncoders,
    /// False if the encoder sample was dropped or is stale.
    pub ball_valid: bool,
    /// CoM offset angle δ per plane from the CoM compensator, rad.
    pub com_offset_rad: [f64; 2],
    /// The command.
    pub command: BalanceCommand,
}

/// Why the output is not a plain tracking output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum BalanceStatus {
    /// Normal tracking.
    #[default]
    Ok,
    /// A non-finite input was replaced by the last good value.
    HeldLastGoodInput,
    /// The commanded lean was clamped to the lean limit.
    LeanCommandClamped,
    /// The body lean exceeded the fall threshold: torques are zero.
    Fallen,
}

/// One tick's output, with internals for logging.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BalanceOutput {
    /// Ball drive torques [x, y], N·m.
    pub ball_torque_n_m: [f64; 2],
    /// Yaw torque, N·m.
    pub yaw_torque_n_m: f64,
    /// The CoM lean being tracked [x, y], rad.
    pub com_lean_target_rad: [f64; 2],
    /// The measured CoM lean [x, y], rad.
    pub com_lean_rad: [f64; 2],
    /// Ball velocity estimate in {H} [x, y], m/s.
    pub ball_velocity_m_s: [f64; 2],
    /// Ball position estimate (odometry) in {I} [x, y], m.
    pub ball_position_i_m: [f64; 2],
    /// Outer-loop ball-velocity command [x, y], m/s.
    pub ball_velocity_command_m_s: [f64; 2],
    /// Status.
    pub status: BalanceStatus,
}

/// The balanced body's lean response linearized at the upright, per plane [x, y]:
/// `φ̈ = k_g ψ − k_τ τ` (docs/ballbot-dynamics.md "Lean response";
/// `PlanarBallbotParams::linear_lean_response`). Used only across an IMU gap, in increments
/// from the gap's start: `φ̈ = k_g (φ − φ₀) − k_τ (τ − τ₀)`, i.e. whatever held the body's
/// acceleration at zero at the last sample (the chair, a push, friction) is held with it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LeanResponseModel {
    /// `k_g = a m g l/(a c − b²)`, 1/s² (≈ 38–42 for our robot: the square of its 6.2–6.5 1/s pole).
    pub gravity_gain_1_s2: [f64; 2],
    /// `k_τ = (a + b)/(a c − b²)`, rad/s² per N·m (≈ 0.43–0.47 for our robot).
    pub torque_gain_rad_s2_per_n_m: [f64; 2],
}

impl LeanResponseModel {
    /// From the two planes' parameters [x, y].
    pub fn from_planes(planes: &[attendant_model::ballbot::PlanarBallbotParams; 2]) -> Self {
        let (gx, tx) = planes[0].linear_lean_response();
        let (gy, ty) = planes[1].linear_lean_response();
        Self {
            gravity_gain_1_s2: [gx, gy],
            torque_gain_rad_s2_per_n_m: [tx, ty],
        }
    }

    fn validate(&self) -> Result<(), FieldError> {
        for p in 0..2 {
            non_negative("gravity_gain_1_s2", self.gravity_gain_1_s2[p])?;
            non_negative(
                "torque_gain_rad_s2_per_n_m",
                self.torque_gain_rad_s2_per_n_m[p],
            )?;
        }
        Ok(())
    }
}

/// The state an IMU gap is dead-reckoned from: the lean and the torque it started from and the
/// lean acceleration at that moment (filtered, or the last sample at rest: see
/// [`BalanceConfig::dead_reckon_filter_hz`]).
#[derive(Debug, Clone, Copy, PartialEq)]
struct GapAnchor {
    lean_rad: [f64; 2],
    torque_n_m: [f64; 2],
    accel_rad_s2: [f64; 2],
}

#[derive(Debug, Clone, Copy, Default)]
struct PlaneState {
    integral: f64,
    prev_error_v: f64,
    derivative: f64,
    primed: bool,
}

/// The balancing controller.
#[derive(Debug, Clone)]
pub struct Balancer {
    cfg: BalanceConfig,
    planes: [PlaneState; 2],
    position_i_m: [f64; 2],
    reference_i_m: [f64; 2],
    station_integral_h: [f64; 2],
    last_imu: ImuReading,
    last_ball: BallEncoders,
    fallen: bool,
    model: Option<LeanResponseModel>,
    gap: Option<GapAnchor>,
    last_torque_n_m: [f64; 2],
    /// The filtered starting point of a gap (`dead_reckon_filter_hz`); `None` at the start and
    /// after a gap until a fresh IMU sample primes it again.
    gap_start: Option<GapStartFilter>,
}

/// Bound on one sample's differenced lean acceleration, rad/s². A glitching gyro sample (finite,
/// so accepted) must not become a carried acceleration that topples the belief in the next gap;
/// a balanced body cannot approach this: our robot's gravity and drive together give
/// `k_g φ_fall + k_τ τ_max` ≈ 40 · 0.35 + 0.45 · 60 ≈ 41 rad/s², a 100 N push 1.3 m up a few
/// rad/s² more, while gyro noise differenced at 500 Hz is ≈ 1.4–4 rad/s² (1σ, ×1–3).
const MAX_LEAN_ACCEL_RAD_S2: f64 = 100.0;

/// Filters of what an IMU gap starts from (see [`BalanceConfig::dead_reckon_filter_hz`]).
#[derive(Debug, Clone, Copy, PartialEq)]
struct GapStartFilter {
    /// Gyro-propagated lean pulled towards the attitude reading [x, y], rad: where the belief
    /// starts (no lag).
    lean_rad: [f64; 2],
    /// Low-passed lean [x, y], rad: the gravity term's reference, lagged as the acceleration and
    /// the torque are, so that the three describe the same (filtered) instant — the linear
    /// model holds between filtered signals as between raw ones.
    lean_lp_rad: [f64; 2],
    /// Low-passed lean acceleration from the differentiated gyro rates, rad/s².
    accel_rad_s2: [f64; 2],
    /// Low-passed ball torque the balancer applied, N·m.
    torque_n_m: [f64; 2],
    /// The last sample's lean rates, rad/s.
    rate_rad_s: [f64; 2],
}

impl Balancer {
    /// A balancer holding the origin of its odometry.
    pub fn new(cfg: BalanceConfig) -> Result<Self, FieldError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            planes: [PlaneState::default(); 2],
            position_i_m: [0.0; 2],
            reference_i_m: [0.0; 2],
            station_integral_h: [0.0; 2],
            last_imu: ImuReading::default(),
            last_ball: BallEncoders::default(),
            fallen: false,
            model: None,
            gap: None,
            last_torque_n_m: [0.0; 2],
            gap_start: None,
        })
    }

    /// A balancer that dead-reckons an IMU gap through `model` when
    /// `cfg.dead_reckon_with_model` is set.
    pub fn with_lean_model(
        cfg: BalanceConfig,
        model: LeanResponseModel,
    ) -> Result<Self, FieldError> {
        model.validate().map_err(|e| e.within("lean_model"))?;
        let mut me = Self::new(cfg)?;
        if cfg.dead_reckon_with_model {
            me.model = Some(model);
        }
        Ok(me)
    }

    /// The configuration.
    pub fn config(&self) -> &BalanceConfig {
        &self.cfg
    }

    /// The body orientation and rates the balancer used on its last tick: the IMU's reading, or
    /// across an IMU gap the dead-reckoned body — from the filtered lean or the last reading
    /// (see [`BalanceConfig::dead_reckon_filter_hz`]), carried forward at its rates and the
    /// model's accelerations.
    pub fn body_estimate(&self) -> ImuReading {
        self.last_imu
    }

    /// Resets the station-keeping reference to the current odometry position.
    pub fn hold_here(&mut self) {
        self.reference_i_m = self.position_i_m;
        self.station_integral_h = [0.0; 2];
    }

    /// One tick of length `dt_s` (s).
    pub fn step(&mut self, input: &BalanceInput, dt_s: f64) -> BalanceOutput {
        let mut status = BalanceStatus::Ok;
        let dt = if dt_s.is_finite() && dt_s > 0.0 {
            // at least 0.1 ms: a vanishing tick would blow up every difference quotient
            dt_s.clamp(1e-4, 0.05)
        } else {
            0.002
        };
        let imu_ok = input.imu_valid && finite_imu(&input.imu);
        let ball_ok = input.ball_valid && finite_ball(&input.ball);
        if imu_ok {
            self.track_gap_start(&input.imu, dt);
            self.last_imu = input.imu;
            self.gap = None;
        } else {
            // across an IMU gap the angles are carried forward at the last measured rates
            // (dead reckoning) instead of frozen: a frozen lean under a 0.2 s drop-out with
            // noise ×2.3 topples the robot pushing a heavy chair (docs/constraint-suite.md).
            // With a lean model the rates follow what the balancer's own torque and gravity do
            // to the body since the gap began: at constant rates the balancer does not see its
            // torque act, and the body's lean rate runs past its limit 120–180 ms into
            // 160–197 ms gaps (docs/balancing.md "Across an IMU gap").
            let m = &mut self.last_imu;
            if let Some(model) = &self.model {
                let anchor = match (self.gap, self.gap_start) {
                    (Some(a), _) => a,
                    (None, Some(f)) => {
                        // the gap starts from the filtered lean
                        m.lean_x_rad = f.lean_rad[0];
                        m.lean_y_rad = f.lean_rad[1];
                        GapAnchor {
                            lean_rad: f.lean_lp_rad,
                            torque_n_m: f.torque_n_m,
                            accel_rad_s2: f.accel_rad_s2,
                        }
                    }
                    (None, None) => GapAnchor {
                        lean_rad: [m.lean_x_rad, m.lean_y_rad],
                        torque_n_m: self.last_torque_n_m,
                        accel_rad_s2: [0.0; 2],
                    },
                };
                self.gap = Some(anchor);
                let lean = [m.lean_x_rad, m.lean_y_rad];
                let accel: [f64; 2] = std::array::from_fn(|p| {
                    anchor.accel_rad_s2[p]
                        + model.gravity_gain_1_s2[p] * (lean[p] - anchor.lean_rad[p])
                        - model.torque_gain_rad_s2_per_n_m[p]
                            * (self.last_torque_n_m[p] - anchor.torque_n_m[p])
                });
                // semi-implicit Euler: the rate first, the angle on the new rate
                m.lean_x_rate_rad_s += accel[0] * dt;
                m.lean_y_rate_rad_s += accel[1] * dt;
            }
            m.lean_x_rad += m.lean_x_rate_rad_s * dt;
            m.lean_y_rad += m.lean_y_rate_rad_s * dt;
            m.yaw_rad += m.yaw_rate_rad_s * dt;
            // the filters start again after the gap
            self.gap_start = None;
            status = BalanceStatus::HeldLastGoodInput;
        }
        if ball_ok {
            self.last_ball = input.ball;
        } else {
            status = BalanceStatus::HeldLastGoodInput;
        }
        let imu = self.last_imu;
        let ball = self.last_ball;
        let c = self.cfg;
        let cmd = sanitize_command(&input.command, imu.yaw_rad);
        if cmd != input.command && status == BalanceStatus::Ok {
            status = BalanceStatus::HeldLastGoodInput;
        }
        let offset = [
            finite_or(input.com_offset_rad[0], 0.0),
            finite_or(input.com_offset_rad[1], 0.0),
        ];

        let lean = [imu.lean_x_rad, imu.lean_y_rad];
        let lean_rate = [imu.lean_x_rate_rad_s, imu.lean_y_rate_rad_s];
        let ball_rate = [ball.ball_rel_x_rate_rad_s, ball.ball_rel_y_rate_rad_s];
        let v = ball.ball_velocity_h_m_s(&imu, c.ball_radius_m);
        // odometry in {I}, and the station-keeping reference moving with the commanded velocity
        let (sy, cy) = imu.yaw_rad.sin_cos();
        let v_i = ball.ball_velocity_i_m_s(&imu, c.ball_radius_m);
        let vc_i = [
            cy * cmd.ball_velocity_m_s[0] - sy * cmd.ball_velocity_m_s[1],
            sy * cmd.ball_velocity_m_s[0] + cy * cmd.ball_velocity_m_s[1],
        ];
        for k in 0..2 {
            self.position_i_m[k] += v_i[k] * dt;
            self.reference_i_m[k] += vc_i[k] * dt;
        }
        let err_i = [
            self.reference_i_m[0] - self.position_i_m[0],
            self.reference_i_m[1] - self.position_i_m[1],
        ];
        let err_h = [
            cy * err_i[0] + sy * err_i[1],
            -sy * err_i[0] + cy * err_i[1],
        ];

        if lean[0].abs().max(lean[1].abs()) > c.fall_lean_rad {
            self.fallen = true;
        }
        let mut out = BalanceOutput {
            ball_velocity_m_s: v,
            ball_position_i_m: self.position_i_m,
            ..Default::default()
        };
        if self.fallen {
            out.status = BalanceStatus::Fallen;
            self.last_torque_n_m = [0.0; 2];
            return out;
        }
        if cmd.release_position {
            self.reference_i_m = self.position_i_m;
            self.station_integral_h = [0.0; 2];
        }
        let station = if cmd.release_position { 0.0 } else { 1.0 };
        let lean_kd = if cmd.release_position {
            c.pushing_lean_kd_m_per_rad
        } else {
            c.lean_kd_m_per_rad
        };
        for p in 0..2 {
            let psi = lean[p] + offset[p];
            if c.station_ki_rad_per_m_s > 0.0 && !cmd.release_position {
                let lim = c.station_integral_limit_rad / c.station_ki_rad_per_m_s;
                self.station_integral_h[p] =
                    (self.station_integral_h[p] + err_h[p] * dt).clamp(-lim, lim);
            }
            // the velocity term stays on when the position is released: the robot keeps moving
            // with the commanded speed while the layer above sets the lean offset
            let raw_target = cmd.com_lean_rad[p]
                + c.station_kv_rad_s_per_m * (cmd.ball_velocity_m_s[p] - v[p])
                + station
                    * (c.station_kx_rad_per_m * err_h[p]
                        + c.station_ki_rad_per_m_s * self.station_integral_h[p]);
            let target = raw_target.clamp(-c.lean_limit_rad, c.lean_limit_rad);
            if target != raw_target && status == BalanceStatus::Ok {
                status = BalanceStatus::LeanCommandClamped;
            }
            let e = psi - target;
            let st = &mut self.planes[p];
            let v_d = (c.lean_kp_m_s_per_rad * e
                + c.lean_ki_m_s2_per_rad * st.integral
                + lean_kd * lean_rate[p])
                .clamp(-c.ball_speed_limit_m_s, c.ball_speed_limit_m_s);
            let ev = v_d - v[p];
            if !st.primed {
                st.prev_error_v = ev;
                st.primed = true;
            }
            let alpha = 1.0 - (-2.0 * std::f64::consts::PI * c.derivative_filter_hz * dt).exp();
            st.derivative += alpha * ((ev - st.prev_error_v) / dt - st.derivative);
            st.prev_error_v = ev;
            let friction_ff = c.friction_compensation_n_m
                * (ball_rate[p] / c.friction_compensation_smoothing_rad_s).tanh();
            let tau = c.velocity_kp_n_m_s_per_m * ev
                + c.velocity_kd_n_m_s2_per_m * st.derivative
                + friction_ff;
            let tau_sat = tau.clamp(-c.torque_limit_n_m, c.torque_limit_n_m);
            // anti-windup: integrate unless saturated and the error would push further into it
            let saturated = tau != tau_sat;
            if !(saturated && (e * tau) > 0.0) {
                st.integral += e * dt;
            }
            out.ball_torque_n_m[p] = tau_sat;
            out.com_lean_target_rad[p] = target;
            out.com_lean_rad[p] = psi;
            out.ball_velocity_command_m_s[p] = v_d;
        }
        let yaw_err = wrap_angle(cmd.yaw_rad - imu.yaw_rad);
        out.yaw_torque_n_m = (c.yaw_kp_n_m_per_rad * yaw_err
            + c.yaw_kd_n_m_s_per_rad * (cmd.yaw_rate_rad_s - imu.yaw_rate_rad_s))
            .clamp(-c.yaw_torque_limit_n_m, c.yaw_torque_limit_n_m);
        out.status = status;
        self.last_torque_n_m = out.ball_torque_n_m;
        out
    }

    /// Updates the filtered starting point of a gap from a fresh IMU sample and the torque
    /// applied since the last one (`dead_reckon_filter_hz`; off at 0 or without a model).
    fn track_gap_start(&mut self, imu: &ImuReading, dt: f64) {
        let f = self.cfg.dead_reckon_filter_hz;
        if f <= 0.0 || self.model.is_none() {
            return;
        }
        let lean = [imu.lean_x_rad, imu.lean_y_rad];
        let rate = [imu.lean_x_rate_rad_s, imu.lean_y_rate_rad_s];
        let alpha = 1.0 - (-2.0 * std::f64::consts::PI * f * dt).exp();
        let next = match self.gap_start {
            None => GapStartFilter {
                lean_rad: lean,
                lean_lp_rad: lean,
                accel_rad_s2: [0.0; 2],
                torque_n_m: self.last_torque_n_m,
                rate_rad_s: rate,
            },
            Some(g) => GapStartFilter {
                lean_rad: std::array::from_fn(|p| {
                    // propagate on the mean of the two rates, then pull towards the reading
                    let predicted = g.lean_rad[p] + 0.5 * (g.rate_rad_s[p] + rate[p]) * dt;
                    predicted + alpha * (lean[p] - predicted)
                }),
                lean_lp_rad: std::array::from_fn(|p| {
                    g.lean_lp_rad[p] + alpha * (lean[p] - g.lean_lp_rad[p])
                }),
                accel_rad_s2: std::array::from_fn(|p| {
                    let raw = ((rate[p] - g.rate_rad_s[p]) / dt)
                        .clamp(-MAX_LEAN_ACCEL_RAD_S2, MAX_LEAN_ACCEL_RAD_S2);
                    g.accel_rad_s2[p] + alpha * (raw - g.accel_rad_s2[p])
                }),
                // the torque applied since the last sample: the interval the rates' difference
                // spans
                torque_n_m: std::array::from_fn(|p| {
                    g.torque_n_m[p] + alpha * (self.last_torque_n_m[p] - g.torque_n_m[p])
                }),
                rate_rad_s: rate,
            },
        };
        let finite = next
            .lean_rad
            .iter()
            .chain(&next.lean_lp_rad)
            .chain(&next.accel_rad_s2)
            .chain(&next.torque_n_m)
            .chain(&next.rate_rad_s)
            .all(|v| v.is_finite());
        // a non-finite state (overflowing readings) starts the filters again
        self.gap_start = finite.then_some(next);
    }

    /// Whether the fall threshold was ever crossed.
    pub fn fallen(&self) -> bool {
        self.fallen
    }
}

fn finite_or(v: f64, fallback: f64) -> f64 {
    if v.is_finite() { v } else { fallback }
}

fn finite_imu(i: &ImuReading) -> bool {
    [
        i.lean_x_rad,
        i.lean_y_rad,
        i.yaw_rad,
        i.lean_x_rate_rad_s,
        i.lean_y_rate_rad_s,
        i.yaw_rate_rad_s,
    ]
    .iter()
    .all(|v| v.is_finite())
}

fn finite_ball(b: &BallEncoders) -> bool {
    [
        b.ball_rel_x_rad,
        b.ball_rel_y_rad,
        b.ball_rel_x_rate_rad_s,
        b.ball_rel_y_rate_rad_s,
    ]
    .iter()
    .all(|v| v.is_finite())
}

/// Non-finite command entries become safe values: zero lean and velocity, hold the current yaw.
fn sanitize_command(c: &BalanceCommand, current_yaw_rad: f64) -> BalanceCommand {
    BalanceCommand {
        com_lean_rad: [
            finite_or(c.com_lean_rad[0], 0.0),
            finite_or(c.com_lean_rad[1], 0.0),
        ],
        ball_velocity_m_s: [
            finite_or(c.ball_velocity_m_s[0], 0.0),
            finite_or(c.ball_velocity_m_s[1], 0.0),
        ],
        yaw_rad: finite_or(c.yaw_rad, current_yaw_rad),
        yaw_rate_rad_s: finite_or(c.yaw_rate_rad_s, 0.0),
        release_position: c.release_position,
    }
}

/// Wraps an angle to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let w = (a + std::f64::consts::PI).rem_euclid(two_pi) - std::f64::consts::PI;
    if w <= -std::f64::consts::PI {
        w + two_pi
    } else {
        w
    }
}
