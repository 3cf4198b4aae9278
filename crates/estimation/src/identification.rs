//! Online identification as the pushing controller consumes it (Sec. III-B): both arms' wrench
//! estimators at the joint-sensor rate, the handle wrench in {W}, the chair estimator (EKF or
//! RLS) at the pushing rate, and the gate that keeps an unconverged estimate from the controller.
//! The simulation runner and the onboard binary share this, so both identify the same way.
//!
//! Per sensor frame call [`ChairIdentification::step_arms`]; per pushing tick
//! [`ChairIdentification::tick`], which returns the parameters the controller should use (or
//! `None`: keep the last ones, initially φ₀). Pure: no I/O, no clock, no heap allocation after
//! `new` (counted in `tests/no_alloc.rs`), no panic on any input.

use attendant_interface::{ARM_JOINTS, SensorFrame};
use attendant_model::FieldError;
use attendant_model::robot::{RobotDescription, Side};
use attendant_model::wheelchair::{HandleWrench, InertialParameters, WheelchairModel};
use nalgebra::{Vector2, Vector5};
use serde::{Deserialize, Serialize};

use crate::chair::ChairInput;
use crate::ekf::{WheelchairEkf, WheelchairEkfConfig};
use crate::error::EstimationError;
use crate::rls::{WheelchairRls, WheelchairRlsConfig};
use crate::wrench::{WrenchEstimator, WrenchEstimatorConfig, WrenchInput};

/// Which estimator identifies the chair.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChairEstimatorKind {
    /// [`WheelchairEkf`].
    Ekf,
    /// [`WheelchairRls`].
    Rls,
}

/// Configuration of [`ChairIdentification`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdentificationConfig {
    /// Both arms' wrench estimators (`window_samples` typically one pushing tick of frames).
    pub wrench: WrenchEstimatorConfig,
    /// Which chair estimator runs.
    pub estimator: ChairEstimatorKind,
    /// The EKF's configuration (used when `estimator = ekf`).
    pub ekf: WheelchairEkfConfig,
    /// The RLS's configuration (used when `estimator = rls`).
    pub rls: WheelchairRlsConfig,
    /// The estimate reaches the controller only while the EKF's mass 1σ is at most this
    /// fraction of the estimate (the RLS is not gated: its 5τ priming holds φ₀ anyway).
    /// Typical 0.03–0.2; `inf` disables the gate. Default 0.05 (0.1 until the command was
    /// jerk-limited: the slower ramp let the EKF pass 10 % while 40 % off, docs/estimation.md §2).
    pub publish_mass_relative_std: f64,
    /// Feed the estimator the handle wrench of the tick the tracker sample describes: the
    /// tracker reports a pose and speeds `t − stamp` old (the simulator's 10 ms latency, a
    /// camera's on the robot), while the joint-torque wrench is current, so without this the
    /// EKF relates the force of now to the speed of a tick ago — during a 3.4 m/s² transient
    /// a 0.034 m/s mismatch against a 5 mm/s speed noise. The wrench is buffered in {O} for up
    /// to [`WRENCH_DELAY_CAPACITY`] ticks and rotated into {W} with the sample's own heading.
    /// Default true (no effect when the samples carry the current time).
    #[serde(default = "yes")]
    pub align_wrench_to_tracker: bool,
    /// A looser gate for an estimate *lighter* than the mass the controller has now (the last
    /// published, φ₀'s 60 kg at the start): publishing it can only lower the force the
    /// controller pushes with, while a heavier one must pass `publish_mass_relative_std`.
    /// Measured: with the partial update of docs/estimation.md §2 the 11.8 kg chair's estimate
    /// is within 10 % at a 1σ of 6–10 % while the strict gate still holds φ₀, and a 0.2 m/s
    /// step pushed with 60 kg meanwhile peaked at 0.33–0.41 m/s. Must be ≥
    /// `publish_mass_relative_std`. `None`: one gate for both; a file without the key gets
    /// that (TOML has no null: an absent key is the only way a file can say "off"; the shipped
    /// file sets 0.15).
    #[serde(default)]
    pub publish_lighter_mass_relative_std: Option<f64>,
}

fn yes() -> bool {
    true
}

/// Ticks of handle-force history kept for [`IdentificationConfig::align_wrench_to_tracker`]
/// (an older tracker sample uses the oldest).
pub const WRENCH_DELAY_CAPACITY: usize = 8;

impl Default for IdentificationConfig {
    fn default() -> Self {
        Self {
            wrench: WrenchEstimatorConfig::default(),
            estimator: ChairEstimatorKind::Ekf,
            ekf: WheelchairEkfConfig::default(),
            rls: WheelchairRlsConfig::default(),
            publish_mass_relative_std: 0.05,
            align_wrench_to_tracker: true,
            publish_lighter_mass_relative_std: None,
        }
    }
}

impl IdentificationConfig {
    /// Whether an estimate of mass `estimate_mass_kg` with the mass 1σ `rel_std` × m̂ reaches a
    /// controller that has `controller_mass_kg` now: within `publish_mass_relative_std`, or
    /// lighter and within `publish_lighter_mass_relative_std`. NaN never passes.
    pub fn publication_open(
        &self,
        rel_std: f64,
        estimate_mass_kg: f64,
        controller_mass_kg: f64,
    ) -> bool {
        let passes = |gate: f64| !rel_std.is_nan() && rel_std <= gate;
        passes(self.publish_mass_relative_std)
            || (estimate_mass_kg < controller_mass_kg
                && self.publish_lighter_mass_relative_std.is_some_and(passes))
    }

    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), FieldError> {
        self.wrench.validate()?;
        self.ekf.validate()?;
        self.rls.validate()?;
        if self.publish_mass_relative_std.is_nan() || self.publish_mass_relative_std <= 0.0 {
            return Err(FieldError::new(
                "publish_mass_relative_std",
                format!("must be > 0, got {}", self.publish_mass_relative_std),
            ));
        }
        if let Some(lighter) = self.publish_lighter_mass_relative_std {
            if lighter.is_nan() || lighter < self.publish_mass_relative_std {
                return Err(FieldError::new(
                    "publish_lighter_mass_relative_std",
                    format!(
                        "must be ≥ publish_mass_relative_std ({}), got {lighter}",
                        self.publish_mass_relative_std
                    ),
                ));
            }
        }
        Ok(())
    }
}

#[derive(Debug, Clone)]
enum Estimator {
    Ekf(Box<WheelchairEkf>),
    Rls(Box<WheelchairRls>),
}

/// One pushing tick's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdentificationOutput {
    /// The handle wrench Γ = [F_x, τ_z] in {W} the estimator was given, [N, N·m].
    pub wrench_w: [f64; 2],
    /// Whether that wrench was flagged degraded (an arm's averaging window held a solve damped
    /// near a singularity, [`crate::WrenchOutput::window_damped`]).
    pub wrench_degraded: bool,
    /// The estimator's current parameters (published or not).
    pub estimate: InertialParameters,
    /// √P_mm / m̂ of the EKF (0 for the RLS).
    pub mass_relative_std: f64,
    /// The parameters for the controller: `Some` when the estimate is physical and passed the
    /// gate (the looser one of [`IdentificationConfig::publish_lighter_mass_relative_std`] if it
    /// is lighter than the controller's current mass), `None` to keep the last ones.
    pub published: Option<InertialParameters>,
}

/// The identification pipeline of one robot pushing one chair.
#[derive(Debug, Clone)]
pub struct ChairIdentification {
    cfg: IdentificationConfig,
    wrench: [WrenchEstimator; 2],
    estimator: Estimator,
    chair: WheelchairModel,
    ball_radius_m: f64,
    last_stamp_s: f64,
    last: IdentificationOutput,
    /// Filtered hand forces in {O} [left, right] of the last ticks, newest at `history_head`.
    history: [[[f64; 3]; 2]; WRENCH_DELAY_CAPACITY],
    /// Whether either arm's filtered force of that tick held a damped solve.
    history_degraded: [bool; WRENCH_DELAY_CAPACITY],
    history_head: usize,
    history_len: usize,
    /// The mass the controller has: the last published, φ₀'s before, kg.
    controller_mass_kg: f64,
    /// Load changes the EKF had detected by the last tick.
    seen_load_changes: u32,
    /// A load change was detected and the regular gate has not published since: the
    /// controller's parameters describe the old load.
    stale: bool,
}

/// After a detected load change the controller's parameters describe the old load; an estimate
/// that puts the controller's mass outside its 2σ (95 %) band is published although it has
/// not passed the regular gate: it is the better of the two, and pushing the new load with it
/// gives the motion that identifies it.
const STALE_REJECTION_SIGMA: f64 = 2.0;

impl ChairIdentification {
    /// Builds the pipeline: `posture_rad` is the arms' grasping posture [left, right] (each
    /// arm's model locks the other arm there), `chair` supplies the handle geometry of Eq. 9.
    pub fn new(
        cfg: IdentificationConfig,
        robot: &RobotDescription,
        posture_rad: &[[f64; ARM_JOINTS]; 2],
        chair: &WheelchairModel,
    ) -> Result<Self, EstimationError> {
        cfg.validate()?;
        let wrench = [
            WrenchEstimator::new(cfg.wrench, robot, Side::Left, &posture_rad[1])?,
            WrenchEstimator::new(cfg.wrench, robot, Side::Right, &posture_rad[0])?,
        ];
        let estimator = match cfg.estimator {
            ChairEstimatorKind::Ekf => Estimator::Ekf(Box::new(WheelchairEkf::new(cfg.ekf)?)),
            ChairEstimatorKind::Rls => Estimator::Rls(Box::new(WheelchairRls::new(cfg.rls)?)),
        };
        let initial = match cfg.estimator {
            ChairEstimatorKind::Ekf => cfg.ekf.initial_parameters,
            ChairEstimatorKind::Rls => cfg.rls.initial_parameters,
        };
        Ok(Self {
            cfg,
            wrench,
            estimator,
            chair: chair.clone(),
            ball_radius_m: robot.ball.radius_m,
            last_stamp_s: f64::NEG_INFINITY,
            history: [[[0.0; 3]; 2]; WRENCH_DELAY_CAPACITY],
            history_degraded: [false; WRENCH_DELAY_CAPACITY],
            history_head: 0,
            history_len: 0,
            controller_mass_kg: initial[0],
            seen_load_changes: 0,
            stale: false,
            last: IdentificationOutput {
                wrench_w: [0.0; 2],
                wrench_degraded: false,
                estimate: InertialParameters::from_vector(&Vector5::from(initial)),
                mass_relative_std: f64::INFINITY,
                published: None,
            },
        })
    }

    /// The configuration.
    pub fn config(&self) -> &IdentificationConfig {
        &self.cfg
    }

    /// The last tick's output.
    pub fn last_output(&self) -> &IdentificationOutput {
        &self.last
    }

    /// The EKF's last output (None when the RLS runs): its status, covariance, innovation.
    pub fn ekf_output(&self) -> Option<&crate::ekf::EkfOutput> {
        match &self.estimator {
            Estimator::Ekf(e) => Some(e.last_output()),
            Estimator::Rls(_) => None,
        }
    }

    /// The wrench estimators [left, right].
    pub fn wrench_estimators(&self) -> &[WrenchEstimator; 2] {
        &self.wrench
    }

    /// One sensor frame (the joint-sensor rate): both arms' wrench estimators.
    pub fn step_arms(&mut self, frame: &SensorFrame, dt_s: f64) {
        for (s, side) in Side::BOTH.iter().enumerate() {
            let input = WrenchInput::from_sensor_frame(frame, *side, self.ball_radius_m);
            self.wrench[s].step(&input, dt_s);
        }
    }

    /// One pushing tick: the handle wrench from the filtered end-effector forces (Eq. 9, in the
    /// tracked chair's frame), the estimator, the gate.
    pub fn tick(&mut self, frame: &SensorFrame, dt_s: f64) -> IdentificationOutput {
        let (sn, cs) = frame.chair.value.heading_rad.sin_cos();
        // this tick's filtered hand forces enter the history; the estimator gets the tick the
        // tracker sample describes (its age in pushing ticks), or this one
        self.history_head = (self.history_head + 1) % WRENCH_DELAY_CAPACITY;
        self.history[self.history_head] = [
            self.wrench[0].last_output().force_filtered_o_n,
            self.wrench[1].last_output().force_filtered_o_n,
        ];
        self.history_degraded[self.history_head] =
            self.wrench.iter().any(|w| w.last_output().window_damped);
        self.history_len = (self.history_len + 1).min(WRENCH_DELAY_CAPACITY);
        let age_s = frame.time_s - frame.chair.stamp_s;
        let delay = if self.cfg.align_wrench_to_tracker
            && age_s.is_finite()
            && age_s > 0.0
            && dt_s.is_finite()
            && dt_s > 0.0
        {
            ((age_s / dt_s).round() as usize).min(self.history_len - 1)
        } else {
            0
        };
        let slot = (self.history_head + WRENCH_DELAY_CAPACITY - delay) % WRENCH_DELAY_CAPACITY;
        let forces = self.history[slot];
        let degraded = self.history_degraded[slot];
        // the force the robot applies on a handle is minus the force the handle applies on the
        // hand, rotated from {O} (world axes) into {W}
        let to_w = |f: [f64; 3]| Vector2::new(-(cs * f[0] + sn * f[1]), -(-sn * f[0] + cs * f[1]));
        let g = self.chair.generalized_wrench(&HandleWrench {
            left_force_w_n: to_w(forces[0]),
            right_force_w_n: to_w(forces[1]),
            moment_n_m: 0.0,
        });
        let fresh = frame.chair.valid && frame.chair.stamp_s > self.last_stamp_s;
        if fresh {
            self.last_stamp_s = frame.chair.stamp_s;
        }
        let input = ChairInput {
            force_x_w_n: g[0],
            moment_z_n_m: g[1],
            tracking: fresh.then_some(frame.chair.value),
            wrench_degraded: degraded,
        };
        let (phi, rel_std) = match &mut self.estimator {
            Estimator::Ekf(e) => {
                let o = e.step(&input, dt_s);
                if o.load_changes > self.seen_load_changes {
                    self.seen_load_changes = o.load_changes;
                    self.stale = true;
                }
                (o.parameters.phi, o.mass_relative_std())
            }
            Estimator::Rls(r) => (r.step(&input, dt_s).parameters.phi, 0.0),
        };
        let estimate = InertialParameters::from_vector(&Vector5::from(phi));
        let regular = self
            .cfg
            .publication_open(rel_std, estimate.mass_kg, self.controller_mass_kg);
        let rejects_stale = self.stale
            && (estimate.mass_kg - self.controller_mass_kg).abs()
                > STALE_REJECTION_SIGMA * rel_std * estimate.mass_kg;
        let published = ((regular || rejects_stale) && estimate.is_physical()).then_some(estimate);
        if let Some(p) = published {
            self.controller_mass_kg = p.mass_kg;
            if regular {
                self.stale = false;
            }
        }
        self.last = IdentificationOutput {
            wrench_w: [g[0], g[1]],
            wrench_degraded: degraded,
            estimate,
            mass_relative_std: rel_std,
            published,
        };
        self.last
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lighter_estimate_passes_the_looser_gate_and_a_heavier_one_does_not() {
        let cfg = IdentificationConfig {
            publish_mass_relative_std: 0.05,
            publish_lighter_mass_relative_std: Some(0.15),
            ..Default::default()
        };
        // the empty chair at 1.4 s: 12 ± 1.2 kg against φ₀'s 60 kg
        assert!(cfg.publication_open(0.10, 12.0, 60.0));
        // the occupied chair during the pull: 104 ± 10 kg, heavier than 60: strict gate
        assert!(!cfg.publication_open(0.10, 104.0, 60.0));
        assert!(cfg.publication_open(0.05, 104.0, 60.0));
        assert!(!cfg.publication_open(0.16, 12.0, 60.0));
        assert!(!cfg.publication_open(f64::NAN, 12.0, 60.0));
        // none: one gate
        let strict = IdentificationConfig::default();
        assert!(!strict.publication_open(0.10, 12.0, 60.0));
        assert!(strict.publication_open(0.05, 12.0, 60.0));
    }
}
