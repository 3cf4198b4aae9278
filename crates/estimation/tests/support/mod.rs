//! Shared test fixtures: the repository root, a seeded Gaussian source, and a wheelchair
//! simulation driven by a smooth persistently exciting wrench.
#![allow(dead_code)]

use std::path::PathBuf;

use attendant_estimation::ChairInput;
use attendant_interface::ChairTracking;
use attendant_model::wheelchair::{
    HandleWrench, WheelchairConfig, WheelchairModel, WheelchairSpeed, WheelchairState,
};
use nalgebra::Vector2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Seeded N(0, 1) samples.
pub struct Gauss(ChaCha8Rng);

impl Gauss {
    pub fn new(seed: u64) -> Self {
        Self(ChaCha8Rng::seed_from_u64(seed))
    }
    pub fn sample(&mut self) -> f64 {
        StandardNormal.sample(&mut self.0)
    }
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        use rand::Rng;
        self.0.random_range(lo..hi)
    }
}

/// Loads `config/wheelchair/{name}.toml`; `rolling` overrides the Coulomb coefficient c_rr.
pub fn chair_config(name: &str, rolling: f64) -> WheelchairConfig {
    let mut cfg =
        WheelchairConfig::load(&repo_root().join(format!("config/wheelchair/{name}.toml")))
            .expect("preset");
    cfg.friction.rolling_resistance_coeff = rolling;
    cfg
}

/// Desired speeds: the chair moves forward at 0.2–0.5 m/s and turns ±0.3 rad/s, each a sum
/// of sinusoids at incommensurate frequencies. Returns (q̇_d, q̈_d).
pub fn desired_motion(t: f64) -> (Vector2<f64>, Vector2<f64>) {
    use std::f64::consts::TAU;
    // (amplitude, frequency Hz, phase rad)
    const V: [(f64, f64, f64); 3] = [(0.07, 0.13, 0.0), (0.045, 0.31, 1.0), (0.02, 0.57, 2.0)];
    const W: [(f64, f64, f64); 3] = [(0.16, 0.09, 0.5), (0.09, 0.23, 0.0), (0.04, 0.47, 1.3)];
    let mut v = 0.35;
    let mut dv = 0.0;
    for (a, f, p) in V {
        v += a * (TAU * f * t + p).sin();
        dv += a * TAU * f * (TAU * f * t + p).cos();
    }
    let mut w = 0.0;
    let mut dw = 0.0;
    for (a, f, p) in W {
        w += a * (TAU * f * t + p).sin();
        dw += a * TAU * f * (TAU * f * t + p).cos();
    }
    (Vector2::new(v, w), Vector2::new(dv, dw))
}

/// The generalized wrench that makes the truth model follow [`desired_motion`] exactly:
/// its inverse dynamics `M q̈_d + C q̇_d + N_w + R` (a smooth function of time only).
pub fn excitation_wrench(model: &WheelchairModel, t: f64) -> Vector2<f64> {
    let (qd, qdd) = desired_motion(t);
    let s = WheelchairSpeed::from_vector(&qd);
    model.mass_matrix() * qdd
        + model.coriolis(s)
        + model.viscous_friction(s)
        + model.rolling_resistance(s)
}

/// Handle forces realising a generalized wrench Γ = [F_x, τ_z] (equal x forces, pure moment).
pub fn handle_wrench(gamma: &Vector2<f64>) -> HandleWrench {
    HandleWrench {
        left_force_w_n: Vector2::new(0.5 * gamma[0], 0.0),
        right_force_w_n: Vector2::new(0.5 * gamma[0], 0.0),
        moment_n_m: gamma[1],
    }
}

/// Noise levels of the simulated sensors.
#[derive(Clone, Copy, Debug)]
pub struct SimNoise {
    pub position_m: f64,
    pub heading_rad: f64,
    pub forward_m_s: f64,
    pub yaw_rate_rad_s: f64,
    /// Added to the Γ handed to the estimator (N, N·m); zero in the main runs.
    pub wrench: [f64; 2],
}

impl SimNoise {
    /// The simulator's T265-like tracker noise (crates/sim/src/sensors.rs defaults).
    pub const TRACKER: SimNoise = SimNoise {
        position_m: 0.002,
        heading_rad: 0.002,
        forward_m_s: 0.005,
        yaw_rate_rad_s: 0.005,
        wrench: [0.0, 0.0],
    };
}

/// The simulated chair: truth state, time, noise.
pub struct ChairSim {
    pub model: WheelchairModel,
    pub state: WheelchairState,
    pub t: f64,
    pub noise: SimNoise,
    /// The wrench handed to the estimator is Γ(t − delay) (e.g. a moving average's lag), s.
    pub wrench_delay_s: f64,
    /// If `Some((n, spacing_s))`: the wrench handed over is the mean of `n` noisy samples taken
    /// every `spacing_s` up to now (a moving average of a faster wrench estimate), each with
    /// the noise `noise.wrench`; if `None`, one noisy sample at the tick.
    pub wrench_mean_of: Option<(usize, f64)>,
    rng: Gauss,
}

impl ChairSim {
    pub fn new(cfg: WheelchairConfig, noise: SimNoise, seed: u64) -> Self {
        let model =
            WheelchairModel::new(cfg, attendant_model::STANDARD_GRAVITY_M_S2).expect("model");
        let (qd, _) = desired_motion(0.0);
        let state = WheelchairState {
            x_i_m: 1.0,
            y_i_m: -2.0,
            heading_rad: 3.0, // near ±π: exercises the wrap
            speed: WheelchairSpeed::from_vector(&qd),
        };
        Self {
            model,
            state,
            t: 0.0,
            noise,
            wrench_delay_s: 0.0,
            wrench_mean_of: None,
            rng: Gauss::new(seed),
        }
    }

    /// The estimator input at the current time (wrench and a noisy tracker sample).
    pub fn input(&mut self) -> ChairInput {
        let n = self.noise;
        let t = self.t - self.wrench_delay_s;
        let (count, spacing) = self.wrench_mean_of.unwrap_or((1, 0.0));
        let mut g = Vector2::zeros();
        for j in 0..count {
            let sample = excitation_wrench(&self.model, t - j as f64 * spacing);
            g[0] += sample[0] + n.wrench[0] * self.rng.sample();
            g[1] += sample[1] + n.wrench[1] * self.rng.sample();
        }
        g /= count as f64;
        let s = self.state;
        ChairInput {
            force_x_w_n: g[0],
            moment_z_n_m: g[1],
            wrench_degraded: false,
            tracking: Some(ChairTracking {
                x_i_m: s.x_i_m + n.position_m * self.rng.sample(),
                y_i_m: s.y_i_m + n.position_m * self.rng.sample(),
                heading_rad: s.heading_rad + n.heading_rad * self.rng.sample(),
                forward_m_s: s.speed.forward_m_s + n.forward_m_s * self.rng.sample(),
                yaw_rate_rad_s: s.speed.yaw_rate_rad_s + n.yaw_rate_rad_s * self.rng.sample(),
            }),
        }
    }

    /// Advances the truth by `dt` (RK4 in `substeps`, wrench evaluated at the stage times).
    pub fn advance(&mut self, dt: f64, substeps: usize) {
        let h = dt / substeps as f64;
        for _ in 0..substeps {
            let t0 = self.t;
            let model = &self.model;
            let next = model.step_rk4(&self.state, h, |tau, _| {
                handle_wrench(&excitation_wrench(model, t0 + tau))
            });
            self.state = next;
            self.t += h;
        }
    }
}

/// The pushing posture of both arms used by the estimator tests, rad.
pub const PUSHING_POSTURE: [f64; 7] = [0.06, 0.18, -0.37, 1.32, -0.04, 0.32, 0.11];

/// An identification pipeline as the runner builds it (compensated wrench estimators, the EKF
/// with its Coulomb state) for chair `preset` (c_rr 0.01) and estimator `kind`.
pub fn identification(
    preset: &str,
    kind: attendant_estimation::ChairEstimatorKind,
) -> attendant_estimation::ChairIdentification {
    let robot = attendant_model::robot::RobotDescription::load(
        &repo_root().join("config/robot/ballbot.toml"),
    )
    .expect("robot");
    let chair = WheelchairModel::new(
        chair_config(preset, 0.01),
        attendant_model::STANDARD_GRAVITY_M_S2,
    )
    .expect("chair");
    let mut cfg = attendant_estimation::IdentificationConfig {
        estimator: kind,
        ..Default::default()
    };
    cfg.wrench.acceleration_compensation = true;
    cfg.wrench.base_acceleration_compensation = true;
    cfg.wrench.window_samples = 10;
    cfg.ekf.coulomb.enabled = true;
    attendant_estimation::ChairIdentification::new(cfg, &robot, &[PUSHING_POSTURE; 2], &chair)
        .expect("identification")
}

/// A sensor frame with every sample valid and the arms in [`PUSHING_POSTURE`].
pub fn valid_frame() -> attendant_interface::SensorFrame {
    let mut frame = attendant_interface::SensorFrame::default();
    frame.imu.valid = true;
    frame.arms.valid = true;
    frame.ball.valid = true;
    frame.chair.valid = true;
    frame.arms.value.q_rad = [PUSHING_POSTURE; 2];
    frame
}
