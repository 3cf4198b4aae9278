//! The simulator of the ballbot pushing a wheelchair: the coupled plant ([`plant`]), sensors
//! ([`sensors`]), disturbances and faults. It contains no controller: controllers reach it only
//! through [`attendant_interface::RobotInterface`], exactly as they reach the hardware.

pub mod ik;
pub mod plant;
pub mod sensors;

use attendant_interface::{ARM_JOINTS, ActuatorCommand, RobotInterface, SensorFrame};
use attendant_model::robot::{RobotDescription, Side};
use attendant_model::wheelchair::{WheelchairMass, WheelchairModel, WheelchairState};
use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use plant::{NV, Plant, PlantConfig, PlantLoads, PlantState};
use sensors::{SensorConfig, SensorKind, Sensors};

/// Errors of the simulator crate.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A model could not be built.
    #[error(transparent)]
    Model(#[from] attendant_model::ModelError),
    /// The simulator configuration is inconsistent.
    #[error("simulator config: {0}")]
    Config(String),
    /// The arms cannot reach the handles from the requested stand-off.
    #[error("cannot reach the {side} handle: residual {residual_m:.3} m")]
    Unreachable {
        /// Which arm.
        side: &'static str,
        /// Remaining position error of the best inverse-kinematics solution, m.
        residual_m: f64,
    },
}

/// A disturbance acting on the plant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Disturbance {
    /// A push on the robot body (Sec. V-C).
    BodyPush {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
        /// Force in {I}, N.
        force_i_n: [f64; 3],
        /// Height above the ball centre along the body axis, m.
        height_m: f64,
    },
    /// A push on the wheelchair at its CoM.
    ChairPush {
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
        /// Force in {W}, N.
        force_w_n: [f64; 2],
    },
    /// A force on one hand (end effector), e.g. someone pulling an arm, or a test of the arm's
    /// stiffness.
    HandPush {
        /// Which hand: 0 left, 1 right.
        side: usize,
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
        /// Force in {I}, N.
        force_i_n: [f64; 3],
    },
    /// The wheelchair's mass properties change (a person sits down or stands up).
    LoadChange {
        /// When, s.
        at_s: f64,
        /// The new mass properties.
        mass: WheelchairMass,
    },
    /// The floor under the wheelchair changes (from a hard floor onto carpet or back): from
    /// `at_s` on, the chair's Coulomb rolling-resistance coefficient is the one it had then
    /// times `rolling_resistance_scale`, clamped to what the wheelchair model accepts (0.2).
    FloorChange {
        /// When, s.
        at_s: f64,
        /// Factor on the rolling-resistance coefficient (> 0).
        rolling_resistance_scale: f64,
    },
}

use attendant_model::wheelchair::MAX_ROLLING_RESISTANCE_COEFF;

/// A sensor fault.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Fault {
    /// The sensor delivers nothing during the window (its samples are marked invalid).
    Dropout {
        /// Which sensor.
        sensor: SensorKind,
        /// Start, s.
        start_s: f64,
        /// Duration, s.
        duration_s: f64,
    },
    /// An extra IMU lean bias from `start_s` on.
    ImuBias {
        /// Start, s.
        start_s: f64,
        /// Bias [x, y], rad.
        bias_rad: [f64; 2],
    },
}

fn active(t: f64, start: f64, duration: f64) -> bool {
    t >= start && t < start + duration
}

/// Simulator settings (every field optional in a file; defaults as [`SimConfig::default`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// Integration step, s (≤ 1 ms).
    pub dt_s: f64,
    /// Plant settings.
    pub plant: PlantConfig,
    /// Sensor settings.
    pub sensors: SensorConfig,
    /// Horizontal distance from the ball centre to the handle line at the start, m. (The
    /// experiments runner sets it from the pushing controller's `standoff_axle_m` when there is one.)
    pub handle_standoff_m: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            dt_s: 0.001,
            plant: PlantConfig::default(),
            sensors: SensorConfig::default(),
            handle_standoff_m: 0.38,
        }
    }
}

impl SimConfig {
    /// Checks the values.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |what: &str| Err(SimError::Config(what.to_string()));
        if !(self.dt_s > 0.0 && self.dt_s <= 0.001) {
            return bad("dt_s must be in (0, 0.001] s (the simulation runs at ≥ 1 kHz)");
        }
        let s = &self.sensors;
        for (name, hz) in [
            ("sensors.imu_rate_hz", s.imu_rate_hz),
            ("sensors.joint_rate_hz", s.joint_rate_hz),
            ("sensors.tracker_rate_hz", s.tracker_rate_hz),
        ] {
            if !(hz > 0.0 && hz <= 1.0 / self.dt_s + 1e-9) {
                return Err(SimError::Config(format!(
                    "{name} must be in (0, {}] Hz, got {hz}",
                    1.0 / self.dt_s
                )));
            }
        }
        if !(s.tracker_latency_s >= 0.0 && s.tracker_latency_s < 0.2) {
            return bad("sensors.tracker_latency_s must be in [0, 0.2) s");
        }
        if !(s.noise_scale >= 0.0 && s.noise_scale.is_finite()) {
            return bad("sensors.noise_scale must be finite and >= 0");
        }
        let p = &self.plant;
        if !(p.grasp_stiffness_n_per_m > 0.0 && p.grasp_damping_n_s_per_m >= 0.0) {
            return bad("plant grasp stiffness must be > 0 and damping >= 0");
        }
        if !(self.handle_standoff_m > 0.2 && self.handle_standoff_m < 0.8) {
            return bad("handle_standoff_m must be in (0.2, 0.8) m");
        }
        Ok(())
    }
}

/// The simulated robot (and wheelchair), implementing the robot interface.
#[derive(Debug, Clone)]
pub struct Simulator {
    cfg: SimConfig,
    plant: Plant,
    state: PlantState,
    sensors: Sensors,
    command: ActuatorCommand,
    disturbances: Vec<Disturbance>,
    faults: Vec<Fault>,
    applied_load_changes: Vec<bool>,
    frame: SensorFrame,
    initial_arm_q_rad: [[f64; ARM_JOINTS]; 2],
    loads: PlantLoads,
}

impl Simulator {
    /// A robot standing upright at the origin, heading +x, arms reaching the handles of the
    /// chair (if any) placed `handle_standoff_m` ahead; everything at rest.
    pub fn new(
        robot: &RobotDescription,
        chair: Option<WheelchairModel>,
        cfg: SimConfig,
        disturbances: Vec<Disturbance>,
        faults: Vec<Fault>,
        seed: u64,
    ) -> Result<Self, SimError> {
        cfg.validate()?;
        let plant = Plant::new(robot, chair, cfg.plant)?;
        let mut state = PlantState {
            time_s: 0.0,
            q: [0.0; NV],
            v: [0.0; NV],
            encoder_rad: [0.0; 2],
            chair: WheelchairState::default(),
        };
        let ix = plant.index();
        let mut arms = [[0.0; ARM_JOINTS]; 2];
        if let Some(c) = plant.chair() {
            let g = c.config().geometry;
            state.chair.x_i_m = cfg.handle_standoff_m + g.handle_offset_m;
            let handles = plant
                .handle_positions_i_m(&state.chair)
                .ok_or_else(|| SimError::Config("no wheelchair".into()))?;
            // start in equilibrium: reach the handles, lean the body so that the CoM of
            // everything above the ball is over it, and reach again (twice converges to < 0.01°)
            for _ in 0..3 {
                for (s, side) in Side::BOTH.iter().enumerate() {
                    let target = handles[s] - Vector3::new(0.0, 0.0, plant.ball_radius_m());
                    arms[s] = ik::reach(plant.model(), &ix, *side, &target, &state.q)?;
                    for j in 0..ARM_JOINTS {
                        state.q[ix.arm[s][j]] = arms[s][j];
                    }
                }
                let lean = plant.com_offset_upright_rad(&state.q);
                state.q[ix.lean_x] = -lean[0];
                state.q[ix.lean_y] = -lean[1];
            }
        } else {
            arms = ik::default_posture(plant.model(), &ix);
        }
        for s in 0..2 {
            for j in 0..ARM_JOINTS {
                state.q[ix.arm[s][j]] = arms[s][j];
            }
        }
        if plant.chair().is_none() {
            // upright means the CoM over the ball
            let lean = plant.com_offset_upright_rad(&state.q);
            state.q[ix.lean_x] = -lean[0];
            state.q[ix.lean_y] = -lean[1];
        }
        let sensors = Sensors::new(robot.config.sensors, cfg.sensors, seed);
        let n = disturbances.len();
        let mut me = Self {
            cfg,
            plant,
            state,
            sensors,
            command: ActuatorCommand::ZERO,
            disturbances,
            faults,
            applied_load_changes: vec![false; n],
            frame: SensorFrame::default(),
            initial_arm_q_rad: arms,
            loads: PlantLoads::default(),
        };
        me.plant.evaluate(&me.state, &me.command, &me.loads);
        me.sample();
        Ok(me)
    }

    /// Arm joint angles at the start (the grasping posture), [left, right], rad.
    pub fn initial_arm_q_rad(&self) -> [[f64; ARM_JOINTS]; 2] {
        self.initial_arm_q_rad
    }

    /// The true plant state.
    pub fn state(&self) -> &PlantState {
        &self.state
    }

    /// Mutable plant state (to set initial conditions in tests and scenarios).
    pub fn state_mut(&mut self) -> &mut PlantState {
        &mut self.state
    }

    /// Re-evaluates the plant and re-samples the sensors after the state was changed through
    /// [`Simulator::state_mut`].
    pub fn refresh(&mut self) {
        self.plant.evaluate(&self.state, &self.command, &self.loads);
        self.sample();
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// Mutable plant (e.g. to release the grasp).
    pub fn plant_mut(&mut self) -> &mut Plant {
        &mut self.plant
    }

    /// The configuration.
    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }

    /// The command currently applied.
    pub fn command(&self) -> &ActuatorCommand {
        &self.command
    }

    /// The loads applied during the last step.
    pub fn loads(&self) -> &PlantLoads {
        &self.loads
    }

    /// The sensors' constant IMU bias, rad.
    pub fn imu_bias_rad(&self) -> [f64; 2] {
        self.sensors.imu_bias_rad()
    }

    fn loads_at(&mut self, t: f64) -> PlantLoads {
        let mut loads = PlantLoads::default();
        for (k, d) in self.disturbances.iter().enumerate() {
            match *d {
                Disturbance::BodyPush {
                    start_s,
                    duration_s,
                    force_i_n,
                    height_m,
                } => {
                    if active(t, start_s, duration_s) {
                        loads.body_force_i_n += Vector3::from(force_i_n);
                        loads.body_force_height_m = height_m;
                    }
                }
                Disturbance::ChairPush {
                    start_s,
                    duration_s,
                    force_w_n,
                } => {
                    if active(t, start_s, duration_s) {
                        loads.chair_force_w_n += Vector2::from(force_w_n);
                    }
                }
                Disturbance::HandPush {
                    side,
                    start_s,
                    duration_s,
                    force_i_n,
                } => {
                    if side < 2 && active(t, start_s, duration_s) {
                        loads.hand_force_i_n[side] += Vector3::from(force_i_n);
                    }
                }
                Disturbance::LoadChange { at_s, mass } => {
                    if t >= at_s && !self.applied_load_changes[k] {
                        self.applied_load_changes[k] = true;
                        if let Some(c) = self.plant.chair() {
                            let mut cfg = c.config().clone();
                            cfg.mass = mass;
                            if let Ok(m) = WheelchairModel::new(cfg, c.gravity_m_s2()) {
                                self.plant.set_chair(m);
                            }
                        }
                    }
                }
                Disturbance::FloorChange {
                    at_s,
                    rolling_resistance_scale,
                } => {
                    if t >= at_s && !self.applied_load_changes[k] {
                        self.applied_load_changes[k] = true;
                        if let Some(c) = self.plant.chair() {
                            let mut cfg = c.config().clone();
                            let r = &mut cfg.friction.rolling_resistance_coeff;
                            *r = (*r * rolling_resistance_scale).min(MAX_ROLLING_RESISTANCE_COEFF);
                            if let Ok(m) = WheelchairModel::new(cfg, c.gravity_m_s2()) {
                                self.plant.set_chair(m);
                            }
                        }
                    }
                }
            }
        }
        loads
    }

    /// Advances the simulation by one step with the last written command.
    pub fn advance(&mut self) {
        let t = self.state.time_s;
        self.loads = self.loads_at(t);
        let cmd = self.command;
        self.plant
            .step(&mut self.state, &cmd, &self.loads, self.cfg.dt_s);
        self.sample();
    }

    fn sample(&mut self) {
        let t = self.state.time_s;
        let faults = &self.faults;
        let dropped = |k: SensorKind| {
            faults.iter().any(|f| match *f {
                Fault::Dropout {
                    sensor,
                    start_s,
                    duration_s,
                } => sensor == k && active(t, start_s, duration_s),
                Fault::ImuBias { .. } => false,
            })
        };
        let mut bias = [0.0; 2];
        for f in faults {
            if let Fault::ImuBias { start_s, bias_rad } = *f {
                if t >= start_s {
                    bias[0] += bias_rad[0];
                    bias[1] += bias_rad[1];
                }
            }
        }
        let ix = self.plant.index();
        self.frame = self
            .sensors
            .sample(&self.state, &ix, self.plant.diagnostics(), dropped, bias);
    }
}

impl RobotInterface for Simulator {
    type Error = std::convert::Infallible;

    fn read(&mut self) -> Result<SensorFrame, Self::Error> {
        Ok(self.frame)
    }

    fn write(&mut self, command: &ActuatorCommand) -> Result<(), Self::Error> {
        self.command = *command;
        Ok(())
    }
}
