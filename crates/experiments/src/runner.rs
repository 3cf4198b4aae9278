//! The runner: one loop on the simulation clock. Each 1 ms step it reads the sensor frame,
//! runs whichever controllers are due (balancing 500 Hz, impedance 500–1000 Hz; the pushing
//! controller, command shaping and identification at the pushing rate), writes the actuator
//! command and advances the plant.

use attendant_control::command::{CommandShaper, ShapedCommand};
use attendant_control::lowlevel::{LowLevel, LowLevelReport, LowLevelSetpoint};
use attendant_interface::{ActuatorCommand, RobotInterface, SensorFrame};
use attendant_sim::Simulator;
use serde::Serialize;

use crate::command::CommandSource;
use crate::scenario::{Scenario, ScenarioError};

/// A joint closer than this to its position stop counts as at it in
/// [`RunSummary::near_joint_stop_s`], rad (≈ 3°).
pub const NEAR_JOINT_STOP_RAD: f64 = 0.05;

/// Figures of a finished run.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct RunSummary {
    /// Simulated time, s.
    pub duration_s: f64,
    /// Largest |body lean| over the run (either plane), rad.
    pub max_lean_rad: f64,
    /// |body lean| at the end, rad.
    pub final_lean_rad: f64,
    /// Last time |body lean| was above 0.2°, s (0 if never).
    pub lean_settled_at_s: f64,
    /// Largest horizontal distance of the ball from its start, m.
    pub max_ball_excursion_m: f64,
    /// Ball distance from its start at the end, m.
    pub final_ball_offset_m: f64,
    /// Wheelchair axle displacement at the end, m.
    pub chair_drift_m: f64,
    /// Largest lateral speed of the wheelchair axle, m/s (nonholonomic constraint).
    pub max_chair_lateral_speed_m_s: f64,
    /// Largest grasp force magnitude, N.
    pub max_grasp_force_n: f64,
    /// Closest approach of any arm joint to its position stop over the run (the plant's joint
    /// limits; negative: pressed past it into the plant's stop), rad. At the grasp 0.20 rad (the
    /// shoulder's j2); in a turn's stop at the 0.38 m standoff the forward arm reaches its stop
    /// (docs/pushing.md, "the forward arm at a joint limit"). 0 before the first step.
    pub min_joint_stop_margin_rad: f64,
    /// Time with some arm joint within [`NEAR_JOINT_STOP_RAD`] of its stop, s.
    pub near_joint_stop_s: f64,
    /// Whether the robot fell: the balancer declared it, or the true body lean passed the
    /// balancer's `fall_lean_rad` (the balancer cannot see it during an IMU gap), or the plant's
    /// state stopped being finite. The run ends at the fall ([`Runner::step`] returns false).
    pub fallen: bool,
    /// Simulated time of the fall, s (None: no fall).
    pub fell_at_s: Option<f64>,
    /// Whether the scenario's command limits were lowered to the balance envelope
    /// ([`limit_to_envelope`]).
    pub envelope_limited: bool,
    /// The command's speed limit applied (the scenario's, lowered to the envelope), m/s.
    pub applied_max_speed_m_s: f64,
    /// The command's yaw-rate limit applied, rad/s.
    pub applied_max_yaw_rate_rad_s: f64,
    /// The command's acceleration limit applied, m/s².
    pub applied_max_accel_m_s2: f64,
    /// Ticks whose actuator command contained a non-finite value (must be 0).
    pub non_finite_commands: u64,
    /// Load changes the EKF detected (docs/estimation.md §2.11; 0 without the EKF).
    pub load_changes_detected: u32,
}

/// The closed loop of one scenario.
#[derive(Debug)]
pub struct Runner {
    sim: Simulator,
    low: LowLevel,
    setpoint: LowLevelSetpoint,
    steps: u64,
    step: u64,
    summary: RunSummary,
    start_ball: [f64; 2],
    start_chair: [f64; 2],
    prev_chair: [f64; 3],
    frame: SensorFrame,
    command: ActuatorCommand,
    report: LowLevelReport,
    source: Option<CommandSource>,
    shaper: CommandShaper,
    shaped: ShapedCommand,
    next_command_s: f64,
    /// Command/pushing tick rate (Hz): the pushing config's `rate_hz`, else [`COMMAND_RATE_HZ`].
    command_rate_hz: f64,
    pushing: Option<attendant_control::pushing::PushingController>,
    /// The robot's numbers the pushing controller was built with (grasping posture).
    pushing_robot: Option<attendant_control::pushing::RobotPushParams>,
    pushing_out: attendant_control::pushing::PushingControllerOutput,
    /// The pushing controller's input, when it ran in the last step.
    pushing_in: Option<attendant_control::pushing::PushingControllerInput>,
    params: attendant_model::wheelchair::InertialParameters,
    identification: Option<attendant_estimation::identification::ChairIdentification>,
    command_limits: attendant_control::command::CommandLimits,
    envelope: attendant_model::lean_force::BalanceEnvelope,
}

/// The command limits lowered to the balance envelope. Speed and yaw rate share the ball-speed
/// bound, `√(v² + (s ω)²) ≤ v_b` (the ball swings on the radius `s` about the chair's axle while
/// it turns): the yaw rate keeps the scenario's limit up to `v_b / (s √2)` — half of the bound's
/// square, so that neither axis can starve the other — and the speed gets what is left,
/// `√(v_b² − (s ω)²)`, and no more than the chair's viscous push bound. The acceleration is
/// lowered to the envelope's. Returns the limits and whether any was lowered.
pub fn limit_to_envelope(
    limits: &attendant_control::command::CommandLimits,
    envelope: &attendant_model::lean_force::BalanceEnvelope,
    turn_radius_m: f64,
) -> (attendant_control::command::CommandLimits, bool) {
    let mut out = *limits;
    let ball_m_s = envelope.max_ball_speed_m_s;
    let mut speed_bound_m_s = envelope.max_speed_m_s;
    if turn_radius_m > 0.0 {
        out.max_yaw_rate_rad_s = limits
            .max_yaw_rate_rad_s
            .min(ball_m_s / (turn_radius_m * std::f64::consts::SQRT_2));
        let swing_m_s = turn_radius_m * out.max_yaw_rate_rad_s;
        speed_bound_m_s = speed_bound_m_s.min((ball_m_s.powi(2) - swing_m_s.powi(2)).sqrt());
    }
    out.max_speed_m_s = limits.max_speed_m_s.min(speed_bound_m_s);
    out.max_accel_m_s2 = limits.max_accel_m_s2.min(envelope.max_accel_m_s2);
    (out, out != *limits)
}

/// The paper's initial parameter guess φ₀ = [60, 0, 0, 30, 0.001] (Sec. III-B).
pub const PAPER_PHI0: attendant_model::wheelchair::InertialParameters =
    attendant_model::wheelchair::InertialParameters {
        mass_kg: 60.0,
        first_moment_x_kg_m: 0.0,
        first_moment_y_kg_m: 0.0,
        yaw_inertia_axle_kg_m2: 30.0,
        bearing_viscous_n_s_per_m: 0.001,
    };

/// Rate at which the velocity command is shaped and applied when the scenario has no pushing
/// controller (with one, its `rate_hz` sets the command period).
pub const COMMAND_RATE_HZ: f64 = 100.0;

/// The simulator settings a scenario runs with: its `[sim]` table, except that with a pushing
/// controller the robot starts where that controller is configured to stand — the handle line
/// `standoff_axle_m − handle_offset_m` ahead of the ball centre. (The two were separate numbers,
/// 0.38 m and 0.50 − 0.12 m, equal by convention only: a controller configured to stand
/// elsewhere would have started with its hand targets off the handles.)
pub fn sim_config_for(sc: &Scenario) -> attendant_sim::SimConfig {
    let mut cfg = sc.sim;
    if let (Some(p), Some(chair)) = (&sc.pushing, &sc.wheelchair) {
        cfg.handle_standoff_m = p.standoff_axle_m - chair.config().geometry.handle_offset_m;
    }
    cfg
}

/// The balance envelope of a scenario's robot with its chair at the arm posture `posture_rad`
/// (`attendant_model::lean_force`, docs/pushing.md "Balance envelope"): the lean and lean-rate
/// limits are the pushing controller's when there is one; driving alone, the balancer's lean
/// limit and the lean rate the command's jerk limit asks for (`ψ̇ = J j / (m g l)`). The load is
/// the scenario's chair: its mass, its Coulomb rolling resistance `c_rr m g` and its bearings'
/// viscous coefficient; the turn centre is the rear axle at the pushing standoff.
pub fn balance_envelope(
    sc: &Scenario,
    posture_rad: &[[f64; 7]; 2],
) -> Result<attendant_model::lean_force::BalanceEnvelope, ScenarioError> {
    use attendant_model::lean_force::{EnvelopeInput, LeanForceModel};
    let above = sc.robot.above_ball_mass_properties_at_arms(posture_rad)?;
    let plane = sc.robot.planar_params(&above, true);
    let lever_m = sc
        .wheelchair
        .as_ref()
        .map_or(1.0, |c| c.config().geometry.handle_height_m);
    let model = LeanForceModel::new(&plane, lever_m);
    let g = sc.robot.config.gravity_m_s2;
    let (load_mass_kg, load_coulomb_n, load_viscous_n_s_per_m) = match &sc.wheelchair {
        Some(c) => {
            let m = c.config().mass.total_mass_kg;
            let viscous = attendant_model::wheelchair::viscous_friction(
                &c.parameters(),
                c.config().geometry.rear_track_m,
                attendant_model::wheelchair::WheelchairSpeed {
                    forward_m_s: 1.0,
                    yaw_rate_rad_s: 0.0,
                },
            )[0];
            (
                m,
                c.config().friction.rolling_resistance_coeff * m * g,
                viscous,
            )
        }
        None => (0.0, 0.0, 0.0),
    };
    let (lean_limit_rad, lean_rate_limit_rad_s) = match &sc.pushing {
        Some(p) if sc.wheelchair.is_some() => {
            (p.tuning.lean_limit_rad, p.tuning.lean_rate_limit_rad_s)
        }
        _ => {
            let (_, per_accel) = model.lean_sensitivities();
            (
                sc.lowlevel.balance.lean_limit_rad,
                per_accel * sc.file.command_limits.max_jerk_m_s3,
            )
        }
    };
    Ok(model.envelope(&EnvelopeInput {
        lean_limit_rad,
        lean_rate_limit_rad_s,
        ball_speed_limit_m_s: sc.lowlevel.balance.ball_speed_limit_m_s,
        load_mass_kg,
        load_coulomb_n,
        load_viscous_n_s_per_m,
        turn_radius_m: turn_radius_m(sc),
    }))
}

/// The radius the ball swings on while the chair turns: the pushing standoff behind the rear
/// axle when the robot pushes a chair, 0 (turning on the spot) otherwise, m.
fn turn_radius_m(sc: &Scenario) -> f64 {
    match (&sc.pushing, &sc.wheelchair) {
        (Some(p), Some(_)) => p.standoff_axle_m,
        _ => 0.0,
    }
}

impl Runner {
    /// Sets up plant and controllers for a scenario ([`sim_config_for`] places the robot).
    /// Command limits outside the robot's [`balance_envelope`] with this chair are lowered to
    /// it ([`limit_to_envelope`]; [`RunSummary::envelope_limited`] says so and
    /// [`Runner::command_limits`] gives what is applied): a robot commanded beyond it falls. A
    /// load the lean limit cannot move at all is refused.
    pub fn new(sc: &Scenario) -> Result<Self, ScenarioError> {
        let command_rate_hz = sc.pushing.as_ref().map_or(COMMAND_RATE_HZ, |p| p.rate_hz);
        let sim_cfg = sim_config_for(sc);
        let mut sim = Simulator::new(
            &sc.robot,
            sc.wheelchair.clone(),
            sim_cfg,
            sc.file.disturbances.clone(),
            sc.file.faults.clone(),
            sc.file.seed,
        )?;
        let ix = sim.plant().index();
        {
            let st = sim.state_mut();
            st.q[ix.lean_x] += sc.file.initial.lean_x_deg.to_radians();
            st.q[ix.lean_y] += sc.file.initial.lean_y_deg.to_radians();
        }
        sim.refresh();
        let posture = sim.initial_arm_q_rad();
        let mut low = LowLevel::new(sc.lowlevel, &sc.robot, &posture)?;
        // end-effector targets: where the hands are at the start, upright, in {H}
        let mut setpoint = LowLevelSetpoint {
            posture_rad: posture,
            ..Default::default()
        };
        let st0 = *sim.state();
        let body0 = attendant_control::impedance::BodyState {
            yaw_rad: st0.q[ix.yaw],
            lean_x_rad: st0.q[ix.lean_x],
            lean_y_rad: st0.q[ix.lean_y],
            ..Default::default()
        };
        for s in 0..2 {
            setpoint.ee[s].position_h_m = low.arms_mut()[s].ee_position_h_m(&body0, &posture[s]);
        }
        let envelope = balance_envelope(sc, &posture)?;
        let (command_limits, envelope_limited) =
            limit_to_envelope(&sc.file.command_limits, &envelope, turn_radius_m(sc));
        if envelope.max_accel_m_s2 <= 0.0 || envelope.max_speed_m_s <= 0.0 {
            return Err(ScenarioError::Invalid {
                path: sc.path.clone(),
                field: "wheelchair".into(),
                reason: format!(
                    "the robot cannot move this load within its lean limit (balance envelope \
                     {envelope:?})"
                ),
            });
        }
        let steps = (sc.file.duration_s / sc.sim.dt_s).round() as u64;
        let mut identification = None;
        let (pushing, params) = match (&sc.pushing, &sc.wheelchair) {
            (Some(cfg), Some(chair)) => {
                // the robot's mass distribution in the grasping posture
                let above = sc.robot.above_ball_mass_properties_at_arms(&posture)?;
                let k = sc.lowlevel.impedance.stiffness_n_per_m;
                let robot = attendant_control::pushing::RobotPushParams {
                    mass_kg: above.mass_kg,
                    com_distance_m: above.com_m.norm(),
                    ball_radius_m: sc.robot.ball.radius_m,
                    gravity_m_s2: sc.robot.config.gravity_m_s2,
                    impedance_stiffness_n_per_m: [k[0], k[1]],
                };
                let params = match sc.file.parameters {
                    crate::scenario::ParameterSource::Truth => chair.parameters(),
                    _ => PAPER_PHI0,
                };
                // config/controller/identification.toml (the scenario loader completed it);
                // the rear track and g again from the chair and the robot, which the caller may
                // have replaced
                identification = match sc.identification {
                    Some(mut cfg) => {
                        let rear = chair.config().geometry.rear_track_m;
                        let g = sc.robot.config.gravity_m_s2;
                        cfg.ekf.rear_track_m = rear;
                        cfg.rls.rear_track_m = rear;
                        cfg.ekf.gravity_m_s2 = g;
                        cfg.rls.gravity_m_s2 = g;
                        Some(
                            attendant_estimation::identification::ChairIdentification::new(
                                cfg, &sc.robot, &posture, chair,
                            )
                            .map_err(|e| ScenarioError::Invalid {
                                path: sc.path.clone(),
                                field: "identification".into(),
                                reason: e.to_string(),
                            })?,
                        )
                    }
                    None => None,
                };
                let ctl = attendant_control::pushing::PushingController::new(
                    *cfg,
                    robot,
                    chair.config().geometry,
                    params,
                )?;
                (Some((ctl, robot)), params)
            }
            _ => (None, PAPER_PHI0),
        };
        let (pushing, pushing_robot) = match pushing {
            Some((ctl, robot)) => (Some(ctl), Some(robot)),
            None => (None, None),
        };
        let source = match &sc.file.command {
            Some(p) => Some(
                CommandSource::new(
                    p,
                    &sc.root,
                    sc.file.duration_s,
                    sc.file.command_dropouts.clone(),
                )
                .map_err(|reason| ScenarioError::Invalid {
                    path: sc.path.clone(),
                    field: "command".into(),
                    reason,
                })?,
            ),
            None => None,
        };
        let shaper = CommandShaper::new(command_limits).map_err(|e| ScenarioError::Invalid {
            path: sc.path.clone(),
            field: format!("command_limits.{}", e.field),
            reason: e.reason,
        })?;
        let st = *sim.state();
        let frame = sim.read().unwrap_or_default();
        Ok(Self {
            start_ball: [st.q[ix.ball_x], st.q[ix.ball_y]],
            start_chair: [st.chair.x_i_m, st.chair.y_i_m],
            prev_chair: [st.chair.x_i_m, st.chair.y_i_m, st.chair.heading_rad],
            sim,
            low,
            setpoint,
            steps,
            step: 0,
            summary: RunSummary {
                envelope_limited,
                applied_max_speed_m_s: command_limits.max_speed_m_s,
                applied_max_yaw_rate_rad_s: command_limits.max_yaw_rate_rad_s,
                applied_max_accel_m_s2: command_limits.max_accel_m_s2,
                ..Default::default()
            },
            command_limits,
            envelope,
            frame,
            command: ActuatorCommand::ZERO,
            report: LowLevelReport::default(),
            source,
            shaper,
            shaped: ShapedCommand::default(),
            next_command_s: 0.0,
            command_rate_hz,
            pushing,
            pushing_robot,
            pushing_out: Default::default(),
            pushing_in: None,
            params,
            identification,
        })
    }

    /// The command limits applied (the scenario's, lowered to the balance envelope).
    pub fn command_limits(&self) -> &attendant_control::command::CommandLimits {
        &self.command_limits
    }

    /// The balance envelope of this robot with this chair.
    pub fn envelope(&self) -> &attendant_model::lean_force::BalanceEnvelope {
        &self.envelope
    }

    /// The simulator.
    pub fn sim(&self) -> &Simulator {
        &self.sim
    }

    /// The low-level loops.
    pub fn low(&self) -> &LowLevel {
        &self.low
    }

    /// The current setpoint of the low-level loops.
    pub fn setpoint_mut(&mut self) -> &mut LowLevelSetpoint {
        &mut self.setpoint
    }

    /// The last sensor frame, command and controller report.
    pub fn last(&self) -> (&SensorFrame, &ActuatorCommand, &LowLevelReport) {
        (&self.frame, &self.command, &self.report)
    }

    /// The identification's last handle wrench Γ = [F_x, τ_z] in {W} from the estimated
    /// end-effector forces (None without identification).
    pub fn estimated_chair_wrench(&self) -> Option<[f64; 2]> {
        self.identification
            .as_ref()
            .map(|id| id.last_output().wrench_w)
    }

    /// The online identification pipeline (None without identification).
    pub fn identification(
        &self,
    ) -> Option<&attendant_estimation::identification::ChairIdentification> {
        self.identification.as_ref()
    }

    /// Whether the parameters are identified online (EKF or RLS).
    pub fn identifies(&self) -> bool {
        self.identification.is_some()
    }

    /// Whether a pushing controller runs.
    pub fn is_pushing(&self) -> bool {
        self.pushing.is_some()
    }

    /// The wheelchair parameters the pushing controller uses now.
    pub fn parameters(&self) -> attendant_model::wheelchair::InertialParameters {
        self.params
    }

    /// The pushing controller's last output (default if there is none).
    pub fn pushing_output(&self) -> &attendant_control::pushing::PushingControllerOutput {
        &self.pushing_out
    }

    /// The robot's numbers the pushing controller was built with (mass above the ball and CoM
    /// distance in the grasping posture, ball radius, gravity, arm stiffness), if it has one.
    pub fn pushing_robot(&self) -> Option<attendant_control::pushing::RobotPushParams> {
        self.pushing_robot
    }

    /// The input the pushing controller got, if it ran in the last step (for benchmarks and
    /// the comparison harness: the exact input, not a reconstruction).
    pub fn pushing_input_this_step(
        &self,
    ) -> Option<&attendant_control::pushing::PushingControllerInput> {
        self.pushing_in.as_ref()
    }

    /// The last shaped velocity command.
    pub fn shaped_command(&self) -> &ShapedCommand {
        &self.shaped
    }

    /// Total steps of the scenario.
    pub fn total_steps(&self) -> u64 {
        self.steps
    }

    /// Steps done.
    pub fn steps_done(&self) -> u64 {
        self.step
    }

    /// One simulation step; false once the scenario is over or the robot has fallen. After a
    /// fall the balancer has switched its torques off and nothing the controllers do changes the
    /// outcome; integrating the toppling tree on would only run its state away (a lean of 1e12°
    /// was seen with the run left going), so the run stops there with
    /// [`RunSummary::fell_at_s`] set.
    pub fn step(&mut self) -> bool {
        if self.step >= self.steps || self.summary.fallen {
            return false;
        }
        let Ok(frame) = self.sim.read();
        let t = frame.time_s;
        self.pushing_in = None;
        if let Some(id) = self.identification.as_mut() {
            id.step_arms(&frame, self.sim.config().dt_s);
        }
        if (self.source.is_some() || self.pushing.is_some()) && t + 1e-9 >= self.next_command_s {
            let dt = 1.0 / self.command_rate_hz;
            self.next_command_s = t + dt;
            let incoming = self.source.as_mut().and_then(|src| src.poll(t));
            self.shaped = self.shaper.step(t, incoming, dt);
            if let Some(id) = self.identification.as_mut() {
                if let Some(p) = id.tick(&frame, dt).published {
                    self.params = p;
                }
                if let Some(o) = id.ekf_output() {
                    self.summary.load_changes_detected = o.load_changes;
                }
            }
            if let Some(p) = self.pushing.as_mut() {
                let input = attendant_control::pushing::PushingControllerInput {
                    time_s: t,
                    chair: frame.chair,
                    command: self.shaped,
                    params: self.params,
                    hands_t_m: Some([
                        self.report.impedance[0].ee_position_h_m,
                        self.report.impedance[1].ee_position_h_m,
                    ]),
                    frame_yaw_rad: self.setpoint.balance.yaw_rad,
                    // a held (stale) or fallen balancer has no fresh lean to give
                    com_lean_rad: matches!(
                        self.report.balance.status,
                        attendant_control::balance::BalanceStatus::Ok
                            | attendant_control::balance::BalanceStatus::LeanCommandClamped
                    )
                    .then_some(self.report.balance.com_lean_rad),
                    body_yaw_rad: frame
                        .imu
                        .is_fresh(t, self.low.config().stale_after_s)
                        .then_some(frame.imu.value.yaw_rad),
                };
                let out = p.step(&input, dt);
                self.pushing_in = Some(input);
                self.setpoint.balance = out.balance;
                for s in 0..2 {
                    self.setpoint.ee[s].position_h_m = out.ee[s].position_h_m;
                    self.setpoint.ee[s].force_h_n = out.ee[s].force_h_n;
                }
                self.pushing_out = out;
            } else {
                // without a pushing controller the command drives the robot: ball velocity
                // along the commanded heading, which turns at ω
                let b = &mut self.setpoint.balance;
                b.ball_velocity_m_s = [self.shaped.v_m_s, 0.0];
                b.yaw_rate_rad_s = self.shaped.omega_rad_s;
                b.yaw_rad += self.shaped.omega_rad_s * dt;
            }
        }
        let (cmd, report) = self.low.step(&frame, &self.setpoint);
        if !cmd.is_finite() {
            self.summary.non_finite_commands += 1;
        }
        let _ = self.sim.write(&cmd);
        self.sim.advance();
        self.frame = frame;
        self.command = cmd;
        self.report = report;
        self.step += 1;
        self.record();
        true
    }

    fn record(&mut self) {
        let st = self.sim.state();
        let ix = self.sim.plant().index();
        let s = &mut self.summary;
        s.duration_s = st.time_s;
        let lean = st.q[ix.lean_x].abs().max(st.q[ix.lean_y].abs());
        s.max_lean_rad = s.max_lean_rad.max(lean);
        s.final_lean_rad = lean;
        if lean > 0.2_f64.to_radians() {
            s.lean_settled_at_s = st.time_s;
        }
        let db = (st.q[ix.ball_x] - self.start_ball[0]).hypot(st.q[ix.ball_y] - self.start_ball[1]);
        s.max_ball_excursion_m = s.max_ball_excursion_m.max(db);
        s.final_ball_offset_m = db;
        s.chair_drift_m =
            (st.chair.x_i_m - self.start_chair[0]).hypot(st.chair.y_i_m - self.start_chair[1]);
        // lateral speed of the axle midpoint from the pose change over the step (the
        // nonholonomic constraint says it is zero)
        let [px, py, ph] = self.prev_chair;
        let dt = self.sim.config().dt_s;
        let (sn, cs) = ph.sin_cos();
        let lateral = (-(st.chair.x_i_m - px) * sn + (st.chair.y_i_m - py) * cs) / dt;
        s.max_chair_lateral_speed_m_s = s.max_chair_lateral_speed_m_s.max(lateral.abs());
        self.prev_chair = [st.chair.x_i_m, st.chair.y_i_m, st.chair.heading_rad];
        let d = self.sim.plant().diagnostics();
        s.max_grasp_force_n = s
            .max_grasp_force_n
            .max(d.grasp_force_i_n[0].norm().max(d.grasp_force_i_n[1].norm()));
        let [(_, left), (_, right)] = self.sim.plant().nearest_arm_stops(&st.q);
        let margin = left.min(right);
        s.min_joint_stop_margin_rad = if self.step == 1 {
            margin
        } else {
            s.min_joint_stop_margin_rad.min(margin)
        };
        if margin < NEAR_JOINT_STOP_RAD {
            s.near_joint_stop_s += dt;
        }
        let state_finite = st.q.iter().chain(st.v.iter()).all(|x| x.is_finite());
        let fall_lean_rad = self.low.config().balance.fall_lean_rad;
        if !s.fallen && (self.low.balancer().fallen() || lean > fall_lean_rad || !state_finite) {
            s.fallen = true;
            s.fell_at_s = Some(st.time_s);
        }
    }

    /// Runs to the end, calling `progress(fraction)` every simulated 0.1 s.
    pub fn run(&mut self, mut progress: impl FnMut(f64)) -> RunSummary {
        while self.step() {
            if self.step % 100 == 0 {
                progress(self.step as f64 / self.steps.max(1) as f64);
            }
        }
        self.summary
    }

    /// Figures so far.
    pub fn summary(&self) -> RunSummary {
        self.summary
    }
}
