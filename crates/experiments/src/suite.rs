//! Constraint-violation suite: randomized closed-loop pushing runs, each reproducible from its
//! seed (ChaCha8). A case draws a wheelchair (payload 0–150 kg on the empty chair, CoM offsets
//! ±0.15 m from the chair's own CoM where its support allows, friction ×0.3–3, geometry ±20 %) and a
//! command (steps and ramps up to 1.5× the 0.45 m/s and 0.3 rad/s limits, forward and back);
//! the run is checked tick by tick against the controller's own limits.
//!
//! Perturbations: sensor noise ×1–3, a push of 0–100 N on the body and one on the chair, a
//! drop-out of one sensor.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::command::Segment;
use crate::paper::{Variant, pushing_scenario};
use crate::scenario::{ParameterSource, Scenario, ScenarioError};

/// The scenario every suite case is drawn on (its robot, controllers and sensors; the chair,
/// the command and the events are drawn), relative to the repository root.
pub const TEMPLATE: &str = "config/scenarios/push_step_occupied.toml";

/// One drawn case.
#[derive(Debug, Clone)]
pub struct Case {
    /// The seed it was drawn from.
    pub seed: u64,
    /// The scenario (wheelchair and command replaced).
    pub scenario: Scenario,
    /// What was drawn, for the report.
    pub description: String,
}

/// Tolerances of the checks (the limits themselves come from the pushing config). The
/// commanded quantities are the controller's own output and must hold to round-off; the achieved
/// ones are the plant's answer through the balancer and the arms, so each gets the margin a
/// tracking loop needs (reasons in `docs/constraint-suite.md`).
#[derive(Debug, Clone, Copy)]
pub struct Tolerances {
    /// On the commanded lean bounds, rad.
    pub lean_rad: f64,
    /// On the commanded lean change per tick, rad.
    pub lean_step_rad: f64,
    /// On the commanded |β|, rad.
    pub beta_rad: f64,
    /// On the achieved (true) CoM lean, either axis, over the forward lean bound, rad.
    pub achieved_lean_rad: f64,
    /// On the achieved CoM lean rate, over the commanded lean-rate bound, rad/s: the body's
    /// lean rate also carries the balancer's own response to the chair's reaction and its
    /// tracking overshoot, which the command cannot bound.
    pub achieved_lean_rate_rad_s: f64,
    /// On the achieved β (the chair's heading from the hand positions), rad.
    pub achieved_beta_rad: f64,
    /// On the end-effector displacement from its target (workspace margin), per axis, m.
    pub workspace_m: f64,
    /// On the per-arm horizontal grasp force, per axis, N.
    pub arm_force_n: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Self {
            lean_rad: 1e-6,
            lean_step_rad: 1e-6,
            beta_rad: 1e-9,
            achieved_lean_rad: 2f64.to_radians(),
            achieved_lean_rate_rad_s: 0.2,
            achieved_beta_rad: 5f64.to_radians(),
            workspace_m: 0.03,
            arm_force_n: 20.0,
        }
    }
}

/// What one run did against its limits.
#[derive(Debug, Clone, Default)]
pub struct CaseResult {
    /// Seed.
    pub seed: u64,
    /// Violations of the commanded limits (the controller's own output), each as
    /// "what (by how much) at t".
    pub violations: Vec<String>,
    /// Violations of the achieved limits (the plant's answer), same form, at most 20.
    pub achieved_violations: Vec<String>,
    /// Largest |commanded forward lean| / its limit.
    pub worst_lean_ratio: f64,
    /// Largest |β| / its limit.
    pub worst_beta_ratio: f64,
    /// Largest measured body lean, rad.
    pub max_body_lean_rad: f64,
    /// Largest achieved CoM lean (either axis) / the forward lean bound.
    pub worst_achieved_lean_ratio: f64,
    /// Largest achieved CoM lean rate / the lean-rate bound.
    pub worst_achieved_lean_rate_ratio: f64,
    /// Largest achieved |β| / its limit.
    pub worst_achieved_beta_ratio: f64,
    /// Largest end-effector displacement (per axis) / the workspace margin.
    pub worst_workspace_ratio: f64,
    /// Largest per-arm horizontal grasp force (per axis) / the arm force limit.
    pub worst_arm_force_ratio: f64,
    /// Whether the robot fell.
    pub fallen: bool,
    /// When it fell, s.
    pub fell_at_s: Option<f64>,
    /// Whether its command limits were lowered to the balance envelope.
    pub envelope_limited: bool,
    /// Non-finite actuator commands.
    pub non_finite_commands: u64,
}

impl CaseResult {
    /// No violation of a commanded limit, no fall, no non-finite command.
    pub fn passed(&self) -> bool {
        self.violations.is_empty() && !self.fallen && self.non_finite_commands == 0
    }

    /// Also no violation of an achieved limit.
    pub fn achieved_passed(&self) -> bool {
        self.passed() && self.achieved_violations.is_empty()
    }
}

/// Draws case `seed` for a formulation, on `template` (a pushing scenario file); with
/// `perturb`, also noise, pushes and a drop-out (drawn after the chair and the command, so a
/// seed's chair and command are the same either way).
pub fn draw(
    template: &Scenario,
    variant: Variant,
    seed: u64,
    perturb: bool,
) -> Result<Case, ScenarioError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let duration_s = 8.0;
    // command: three segments, steps or ramps, up to 1.5× the limits
    let mut segments: Vec<Segment> = Vec::new();
    for k in 0..3 {
        segments.push(Segment {
            from_s: 1.0 + 2.5 * k as f64,
            v_m_s: rng.random_range(-0.3..0.675),
            omega_rad_s: rng.random_range(-0.45..0.45),
            ramp_s: if rng.random_bool(0.5) {
                0.0
            } else {
                rng.random_range(0.2..1.5)
            },
        });
    }
    let mut sc = pushing_scenario(
        template,
        &format!("suite_{seed}"),
        "empty",
        variant,
        segments.clone(),
        duration_s,
        ParameterSource::Truth,
    )?;
    let Some(chair) = sc.wheelchair.as_ref() else {
        return Err(ScenarioError::Invalid {
            path: template.path.clone(),
            field: "wheelchair".into(),
            reason: "the suite needs a wheelchair".into(),
        });
    };
    let mut cfg = chair.config().clone();
    scale_geometry(&mut cfg.geometry, &mut rng);
    // payload on the empty chair, offset ±0.15 m from the chair's own CoM (x is measured forward
    // from the rear axle and must stay inside the wheelbase; y inside the rear track)
    let empty_kg = cfg.mass.total_mass_kg;
    let payload_kg = rng.random_range(0.0..150.0);
    let wb = cfg.geometry.wheelbase_m;
    let px = (cfg.mass.com_x_m + rng.random_range(-0.15..0.15)).clamp(0.05 * wb, 0.9 * wb);
    let max_y = (0.15_f64).min(0.3 * cfg.geometry.rear_track_m);
    let py = rng.random_range(-max_y..max_y);
    let total = empty_kg + payload_kg;
    cfg.mass.com_x_m = (empty_kg * cfg.mass.com_x_m + payload_kg * px) / total;
    cfg.mass.com_y_m = (empty_kg * cfg.mass.com_y_m + payload_kg * py) / total;
    // a seated person about their own CoM: ≈ 0.02 kg·m² per kg (assumption, order of magnitude)
    cfg.mass.yaw_inertia_com_kg_m2 += 0.02 * payload_kg;
    cfg.mass.total_mass_kg = total;
    let (fb, fr) = (rng.random_range(0.3..3.0), rng.random_range(0.3..3.0));
    cfg.friction.bearing_mu_s_per_m *= fb;
    cfg.friction.rolling_resistance_coeff *= fr;
    let description = format!(
        "payload {payload_kg:.1} kg at ({px:.3}, {py:.3}) m, friction ×{fb:.2} bearing ×{fr:.2} rolling, \
         track {:.3} m, handle offset {:.3} m, wheelbase {:.3} m; commands {}",
        cfg.geometry.rear_track_m,
        cfg.geometry.handle_offset_m,
        cfg.geometry.wheelbase_m,
        describe_segments(&segments)
    );
    cfg.name = format!("suite_{seed}");
    let model =
        attendant_model::wheelchair::WheelchairModel::new(cfg, sc.robot.config.gravity_m_s2)
            .map_err(|e| ScenarioError::Invalid {
                path: template.path.clone(),
                field: "wheelchair".into(),
                reason: format!("seed {seed}: {e}"),
            })?;
    sc.wheelchair = Some(model);
    if !perturb {
        return Ok(Case {
            seed,
            scenario: sc,
            description,
        });
    }
    let perturbations = add_perturbations(&mut sc, &mut rng, 7.0);
    let description = format!("{description}; {perturbations}");
    Ok(Case {
        seed,
        scenario: sc,
        description,
    })
}

/// Scales each of the chair's dimensions by ×0.8–1.2.
fn scale_geometry(g: &mut attendant_model::wheelchair::WheelchairGeometry, rng: &mut ChaCha8Rng) {
    for v in [
        &mut g.rear_track_m,
        &mut g.handle_spacing_m,
        &mut g.handle_offset_m,
        &mut g.wheelbase_m,
        &mut g.caster_track_m,
    ] {
        *v *= rng.random_range(0.8..1.2);
    }
}

/// The command segments as text, for a case's description.
fn describe_segments(segments: &[Segment]) -> String {
    segments
        .iter()
        .map(|s| {
            format!(
                "{:.1} s: {:.2} m/s {:.2} rad/s (ramp {:.1} s)",
                s.from_s, s.v_m_s, s.omega_rad_s, s.ramp_s
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The perturbations of a case: sensor noise ×1–3, a shove on the body (0.6–1.3 m up) and one
/// on the chair (0–100 N in any horizontal direction, 0.1–0.5 s, starting 1.5 s to
/// `latest_start_s`), and a 20–200 ms drop-out of one sensor in the same window; appended to the
/// scenario's disturbances, the drop-out replacing its faults. Returns their description.
fn add_perturbations(sc: &mut Scenario, rng: &mut ChaCha8Rng, latest_start_s: f64) -> String {
    let noise = rng.random_range(1.0..3.0);
    sc.sim.sensors.noise_scale *= noise;
    let shove = |rng: &mut ChaCha8Rng| {
        let f = rng.random_range(0.0..100.0);
        let a = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        (
            rng.random_range(1.5..latest_start_s),
            rng.random_range(0.1..0.5),
            [f * a.cos(), f * a.sin()],
        )
    };
    let (bs, bd, bf) = shove(rng);
    let (cs, cd, cf) = shove(rng);
    let body_height_m = rng.random_range(0.6..1.3);
    sc.file
        .disturbances
        .push(attendant_sim::Disturbance::BodyPush {
            start_s: bs,
            duration_s: bd,
            force_i_n: [bf[0], bf[1], 0.0],
            height_m: body_height_m,
        });
    sc.file
        .disturbances
        .push(attendant_sim::Disturbance::ChairPush {
            start_s: cs,
            duration_s: cd,
            force_w_n: cf,
        });
    let sensor = match rng.random_range(0..4) {
        0 => attendant_sim::sensors::SensorKind::Imu,
        1 => attendant_sim::sensors::SensorKind::BallEncoders,
        2 => attendant_sim::sensors::SensorKind::Arms,
        _ => attendant_sim::sensors::SensorKind::Tracker,
    };
    let (ds, dd) = (
        rng.random_range(1.5..latest_start_s),
        rng.random_range(0.02..0.2),
    );
    sc.file.faults = vec![attendant_sim::Fault::Dropout {
        sensor,
        start_s: ds,
        duration_s: dd,
    }];
    format!(
        "noise ×{noise:.2}; body shove {:.0} N for {bd:.2} s at {bs:.2} s, {body_height_m:.2} m \
         up; chair shove {:.0} N for {cd:.2} s at {cs:.2} s; {sensor:?} drop-out {dd:.3} s at \
         {ds:.2} s",
        bf[0].hypot(bf[1]),
        cf[0].hypot(cf[1]),
    )
}

/// Runs a case and checks every pushing tick against the configured limits.
pub fn run(case: &Case, tol: Tolerances) -> Result<CaseResult, ScenarioError> {
    let sc = &case.scenario;
    let Some(p) = sc.pushing.as_ref() else {
        return Err(ScenarioError::Invalid {
            path: sc.path.clone(),
            field: "pushing".into(),
            reason: "the suite needs a pushing controller".into(),
        });
    };
    let t = p.tuning;
    let beta_lim = p.steering.beta_limit_deg.to_radians();
    let tick_s = 1.0 / p.rate_hz;
    let mut runner = crate::runner::Runner::new(sc)?;
    let mut out = CaseResult {
        seed: case.seed,
        ..Default::default()
    };
    let mut last_lean: Option<[f64; 2]> = None;
    let mut last_t = f64::NEG_INFINITY;
    let mut last_achieved: Option<(f64, [f64; 2])> = None;
    let mut next_tick = 0.0;
    let yaw_index = runner.sim().plant().index().yaw;
    while runner.step() {
        let time = runner.sim().state().time_s;
        // the achieved quantities, once per pushing tick
        if time + 1e-9 >= next_tick {
            next_tick += tick_s;
            check_achieved(
                &runner,
                &t,
                beta_lim,
                &tol,
                yaw_index,
                &mut last_achieved,
                &mut out,
            );
        }
        let o = runner.pushing_output();
        let lean = o.balance.com_lean_rad;
        let beta = o.steering.beta_rad;
        if lean.iter().chain([&beta]).any(|v| !v.is_finite()) {
            out.violations
                .push(format!("non-finite lean/β at {time:.3} s"));
            break;
        }
        out.worst_lean_ratio = out.worst_lean_ratio.max(lean[0].abs() / t.lean_limit_rad);
        out.worst_beta_ratio = out.worst_beta_ratio.max(beta.abs() / beta_lim);
        if lean[0].abs() > t.lean_limit_rad + tol.lean_rad {
            out.violations
                .push(format!("forward lean {:.4} rad at {time:.3} s", lean[0]));
        }
        if lean[1].abs() > t.lateral_lean_limit_rad + tol.lean_rad {
            out.violations
                .push(format!("lateral lean {:.4} rad at {time:.3} s", lean[1]));
        }
        if beta.abs() > beta_lim + tol.beta_rad {
            out.violations
                .push(format!("β {beta:.4} rad at {time:.3} s"));
        }
        // the lean changes once per pushing tick: check the change between ticks
        if let Some(prev) = last_lean {
            if prev != lean {
                let ticks = ((time - last_t) / tick_s).round().max(1.0);
                for i in 0..2 {
                    let step = (lean[i] - prev[i]).abs();
                    if step > t.lean_rate_limit_rad_s * tick_s * ticks + tol.lean_step_rad {
                        out.violations
                            .push(format!("lean[{i}] step {step:.5} rad at {time:.3} s"));
                    }
                }
                last_t = time;
            }
        } else {
            last_t = time;
        }
        last_lean = Some(lean);
        if out.violations.len() > 20 {
            break;
        }
    }
    let s = runner.summary();
    out.max_body_lean_rad = s.max_lean_rad;
    if s.fallen {
        // after a fall the balancer is off and the achieved quantities say nothing more than
        // the fall itself: report the fall, not a cascade of violations
        out.achieved_violations.clear();
    }
    out.fallen = s.fallen;
    out.fell_at_s = s.fell_at_s;
    out.envelope_limited = s.envelope_limited;
    out.non_finite_commands = s.non_finite_commands;
    Ok(out)
}

/// Checks the plant's answer at one pushing tick: the true CoM lean and its rate, the β the hands
/// hold, the end-effector displacement and the grasp force of each arm.
fn check_achieved(
    runner: &crate::runner::Runner,
    t: &attendant_control::pushing::PushingTuning,
    beta_lim: f64,
    tol: &Tolerances,
    yaw_index: usize,
    last: &mut Option<(f64, [f64; 2])>,
    out: &mut CaseResult,
) {
    let st = *runner.sim().state();
    let time = st.time_s;
    let lean = runner.sim().plant().com_lean_rad(&st);
    let l = lean[0].abs().max(lean[1].abs());
    out.worst_achieved_lean_ratio = out.worst_achieved_lean_ratio.max(l / t.lean_limit_rad);
    if l > t.lean_limit_rad + tol.achieved_lean_rad {
        push_capped(
            &mut out.achieved_violations,
            format!("achieved lean {l:.4} rad at {time:.3} s"),
        );
    }
    if let Some((t0, prev)) = *last {
        let dt = time - t0;
        if dt > 0.0 {
            let rate = ((lean[0] - prev[0]).abs().max((lean[1] - prev[1]).abs())) / dt;
            out.worst_achieved_lean_rate_ratio = out
                .worst_achieved_lean_rate_ratio
                .max(rate / t.lean_rate_limit_rad_s);
            if rate > t.lean_rate_limit_rad_s + tol.achieved_lean_rate_rad_s {
                push_capped(
                    &mut out.achieved_violations,
                    format!("achieved lean rate {rate:.3} rad/s at {time:.3} s"),
                );
            }
        }
    }
    *last = Some((time, lean));
    let o = runner.pushing_output();
    if let Some(rel) = o.chair_relative {
        let beta = rel.heading_t_rad.abs();
        out.worst_achieved_beta_ratio = out.worst_achieved_beta_ratio.max(beta / beta_lim);
        if beta > beta_lim + tol.achieved_beta_rad {
            push_capped(
                &mut out.achieved_violations,
                format!("achieved β {beta:.4} rad at {time:.3} s"),
            );
        }
    }
    let (_, _, report) = runner.last();
    let (sy, cy) = st.q[yaw_index].sin_cos();
    let diag = runner.sim().plant().diagnostics();
    for side in 0..2 {
        let e = report.impedance[side].error_h_m;
        let d = e[0].abs().max(e[1].abs());
        out.worst_workspace_ratio = out.worst_workspace_ratio.max(d / t.workspace_margin_m);
        if d > t.workspace_margin_m + tol.workspace_m {
            push_capped(
                &mut out.achieved_violations,
                format!("achieved end-effector displacement {d:.3} m (arm {side}) at {time:.3} s"),
            );
        }
        // grasp force in the heading frame, horizontal axes
        let f = diag.grasp_force_i_n[side];
        let fx = cy * f.x + sy * f.y;
        let fy = -sy * f.x + cy * f.y;
        let fm = fx.abs().max(fy.abs());
        out.worst_arm_force_ratio = out.worst_arm_force_ratio.max(fm / t.arm_force_limit_n);
        if fm > t.arm_force_limit_n + tol.arm_force_n {
            push_capped(
                &mut out.achieved_violations,
                format!("achieved arm force {fm:.1} N (arm {side}) at {time:.3} s"),
            );
        }
    }
}

fn push_capped(list: &mut Vec<String>, what: String) {
    if list.len() < 20 {
        list.push(what);
    }
}

/// An inclusive range of suite seeds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct SeedRange {
    /// First seed.
    pub first: u64,
    /// Last seed (inclusive).
    pub last: u64,
}

/// The development range: the seeds a change may be looked at and tuned on.
pub const DEV_SEEDS: SeedRange = SeedRange {
    first: 1,
    last: 1000,
};

/// The held-out range: reported, never tuned on (docs/constraint-suite.md).
pub const HELD_OUT_SEEDS: SeedRange = SeedRange {
    first: 1_000_001,
    last: 1_001_000,
};

impl SeedRange {
    /// Number of seeds.
    pub fn len(&self) -> u64 {
        self.last.saturating_sub(self.first) + u64::from(self.last >= self.first)
    }

    /// Whether the range holds no seed.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The seeds in order.
    pub fn iter(&self) -> impl Iterator<Item = u64> + use<> {
        self.first..=self.last
    }
}

impl std::str::FromStr for SeedRange {
    type Err = String;

    /// `dev`, `held-out`, `A..=B` (inclusive), `A..B` (B excluded, as in Rust) or one seed `A`.
    fn from_str(s: &str) -> Result<Self, String> {
        let num = |t: &str| {
            t.trim()
                .replace('_', "")
                .parse::<u64>()
                .map_err(|e| format!("seed `{t}`: {e}"))
        };
        let range = match s.trim() {
            "dev" => DEV_SEEDS,
            "held-out" | "heldout" => HELD_OUT_SEEDS,
            t => {
                if let Some((a, b)) = t.split_once("..=") {
                    SeedRange {
                        first: num(a)?,
                        last: num(b)?,
                    }
                } else if let Some((a, b)) = t.split_once("..") {
                    let end = num(b)?;
                    if end == 0 {
                        return Err(format!("`{t}` holds no seed"));
                    }
                    SeedRange {
                        first: num(a)?,
                        last: end - 1,
                    }
                } else {
                    let a = num(t)?;
                    SeedRange { first: a, last: a }
                }
            }
        };
        if range.is_empty() {
            return Err(format!("`{s}` holds no seed"));
        }
        Ok(range)
    }
}

/// Which distribution a seed draws its case from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Draws {
    /// [`draw`]: the distribution the seeds of the regression tests in
    /// `crates/experiments/tests/constraint_suite.rs` refer to.
    Narrow,
    /// [`draw_wide`]: the conditions a chair meets in use (the suite's default).
    Wide,
}

/// Draws case `seed` from `draws`.
pub fn draw_from(
    draws: Draws,
    template: &Scenario,
    variant: Variant,
    seed: u64,
    perturb: bool,
) -> Result<Case, ScenarioError> {
    match draws {
        Draws::Narrow => draw(template, variant, seed, perturb),
        Draws::Wide => draw_wide(template, variant, seed, perturb),
    }
}

/// Draws case `seed` from the wide distribution, on `template` (a pushing scenario file):
/// - command limits up to and beyond the balance envelope (speed 0.3–1 m/s, yaw rate 0.2–0.6
///   rad/s, acceleration 0.2–1 m/s²; the runner lowers them to the envelope, `Runner::new`) and
///   three command segments of up to 1.2× them, forward and back, steps or ramps;
/// - the chair's geometry ±20 %, a payload of 0–150 kg with its CoM anywhere over the seat
///   (5–90 % of the wheelbase ahead of the axle, within ±30 % of the rear track sideways), rolling
///   resistance ×0.5–4 and bearing friction ×0.5–2;
/// - one event of four, equally likely: none, a floor change (rolling resistance ×0.5–4 from
///   2–8 s), the payload sitting down in the moving empty chair, or standing up from it (2–8 s).
///   The controller keeps the parameters of the chair it started with (truth at the start).
///
/// With `perturb`, also sensor noise ×1–3, a shove of 0–100 N in any horizontal direction on the
/// body (0.6–1.3 m up) and one on the chair (0.1–0.5 s each), and a 20–200 ms drop-out of one
/// sensor — drawn after the rest, so a seed's chair, command and event are the same either way.
pub fn draw_wide(
    template: &Scenario,
    variant: Variant,
    seed: u64,
    perturb: bool,
) -> Result<Case, ScenarioError> {
    use attendant_model::wheelchair::WheelchairModel;
    use attendant_sim::Disturbance;

    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let duration_s = 10.0;
    let mut limits = crate::scenario::default_limits();
    limits.max_speed_m_s = rng.random_range(0.3..1.0);
    limits.max_yaw_rate_rad_s = rng.random_range(0.2..0.6);
    limits.max_accel_m_s2 = rng.random_range(0.2..1.0);
    let mut segments: Vec<Segment> = Vec::new();
    for k in 0..3 {
        segments.push(Segment {
            from_s: 1.0 + 3.0 * k as f64,
            v_m_s: rng.random_range(-0.5..1.2) * limits.max_speed_m_s,
            omega_rad_s: rng.random_range(-1.2..1.2) * limits.max_yaw_rate_rad_s,
            ramp_s: if rng.random_bool(0.5) {
                0.0
            } else {
                rng.random_range(0.2..1.5)
            },
        });
    }
    let mut sc = pushing_scenario(
        template,
        &format!("wide_{seed}"),
        "empty",
        variant,
        segments.clone(),
        duration_s,
        ParameterSource::Truth,
    )?;
    sc.file.command_limits = limits;
    let invalid = |reason: String| ScenarioError::Invalid {
        path: template.path.clone(),
        field: "wheelchair".into(),
        reason: format!("seed {seed}: {reason}"),
    };
    let Some(chair) = sc.wheelchair.as_ref() else {
        return Err(invalid("the suite needs a wheelchair".into()));
    };
    let g_m_s2 = sc.robot.config.gravity_m_s2;
    let mut cfg = chair.config().clone();
    scale_geometry(&mut cfg.geometry, &mut rng);
    let empty = cfg.mass;
    let payload_kg = rng.random_range(0.0..150.0);
    let wb = cfg.geometry.wheelbase_m;
    let px = rng.random_range(0.05 * wb..0.9 * wb);
    let max_y = 0.3 * cfg.geometry.rear_track_m;
    let py = rng.random_range(-max_y..max_y);
    // a seated person's own yaw inertia ≈ 0.02 kg·m² per kg (an order-of-magnitude assumption)
    let loaded = empty.with_payload(payload_kg, [px, py], 0.02);
    let (fb, fr) = (rng.random_range(0.5..2.0), rng.random_range(0.5..4.0));
    cfg.friction.bearing_mu_s_per_m *= fb;
    cfg.friction.rolling_resistance_coeff *= fr;
    let event = rng.random_range(0..4_u32);
    let at_s = rng.random_range(2.0..8.0);
    let event_scale = rng.random_range(0.5..4.0);
    let (start_mass, event_text) = match event {
        1 => {
            sc.file.disturbances.push(Disturbance::FloorChange {
                at_s,
                rolling_resistance_scale: event_scale,
            });
            (
                loaded,
                format!("floor change ×{event_scale:.2} at {at_s:.2} s"),
            )
        }
        2 => {
            sc.file
                .disturbances
                .push(Disturbance::LoadChange { at_s, mass: loaded });
            (empty, format!("the payload sits down at {at_s:.2} s"))
        }
        3 => {
            sc.file
                .disturbances
                .push(Disturbance::LoadChange { at_s, mass: empty });
            (loaded, format!("the payload stands up at {at_s:.2} s"))
        }
        _ => (loaded, "no event".to_string()),
    };
    cfg.mass = start_mass;
    cfg.name = format!("wide_{seed}");
    // both chairs of a load change must be valid models
    let mut check = cfg.clone();
    check.mass = loaded;
    WheelchairModel::new(check, g_m_s2).map_err(|e| invalid(e.to_string()))?;
    sc.wheelchair = Some(WheelchairModel::new(cfg, g_m_s2).map_err(|e| invalid(e.to_string()))?);
    let mut description = format!(
        "limits {:.2} m/s {:.2} rad/s {:.2} m/s²; payload {payload_kg:.1} kg at ({px:.3}, {py:.3}) m, \
         rolling ×{fr:.2}, bearing ×{fb:.2}; {event_text}; commands {}",
        limits.max_speed_m_s,
        limits.max_yaw_rate_rad_s,
        limits.max_accel_m_s2,
        describe_segments(&segments)
    );
    if perturb {
        let perturbations = add_perturbations(&mut sc, &mut rng, 9.0);
        description = format!("{description}; {perturbations}");
    }
    Ok(Case {
        seed,
        scenario: sc,
        description,
    })
}

/// How a suite is run.
#[derive(Debug, Clone, Copy)]
pub struct SuiteOptions {
    /// Which distribution the cases come from.
    pub draws: Draws,
    /// Noise, shoves and a sensor drop-out on every case.
    pub perturb: bool,
    /// Worker threads (the results do not depend on it: they are gathered in seed order).
    pub threads: usize,
    /// The checks' tolerances.
    pub tolerances: Tolerances,
    /// Where the controller's chair parameters come from: `Truth` (the starting chair's, kept
    /// through a load change or a floor change) or `Ekf` / `Rls` (identified online from φ₀,
    /// `config/controller/identification.toml`).
    pub parameters: ParameterSource,
}

/// Runs the seeds of `seeds` for one formulation on `threads` threads; results in seed order.
/// `progress` is called once per finished case.
pub fn run_seeds(
    template: &Scenario,
    variant: Variant,
    seeds: SeedRange,
    options: &SuiteOptions,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<(Case, CaseResult)>, ScenarioError> {
    let threads = options.threads.clamp(1, 64) as u64;
    let one = |seed: u64| -> Result<(Case, CaseResult), ScenarioError> {
        let mut case = draw_from(options.draws, template, variant, seed, options.perturb)?;
        if options.parameters != ParameterSource::Truth {
            case.scenario.set_parameters(options.parameters)?;
        }
        let r = run(&case, options.tolerances)?;
        progress();
        Ok((case, r))
    };
    let mut out: Vec<(Case, CaseResult)> = std::thread::scope(|scope| {
        let one = &one;
        let handles: Vec<_> = (0..threads)
            .map(|k| {
                scope.spawn(move || {
                    seeds
                        .iter()
                        .filter(|s| s % threads == k)
                        .map(one)
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| match h.join() {
                Ok(v) => v,
                Err(_) => vec![Err(ScenarioError::Invalid {
                    path: template.path.clone(),
                    field: "suite".into(),
                    reason: "a suite worker panicked".into(),
                })],
            })
            .collect::<Result<Vec<_>, _>>()
    })?;
    out.sort_by_key(|r| r.0.seed);
    Ok(out)
}

/// The worst of one achieved quantity over the runs that did not fall, and where.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct Worst {
    /// Worst value / its limit.
    pub ratio: f64,
    /// The seed it came from.
    pub seed: u64,
}

/// One formulation's figures over a seed range.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct FormulationReport {
    /// Formulation name.
    pub formulation: String,
    /// Runs.
    pub runs: u64,
    /// Runs that held every commanded limit, did not fall and sent no non-finite command.
    pub passed: u64,
    /// Runs that also held every achieved limit.
    pub achieved_passed: u64,
    /// Runs that fell.
    pub falls: u64,
    /// Runs whose command limits were lowered to the balance envelope.
    pub envelope_limited: u64,
    /// Runs with a non-finite actuator command.
    pub non_finite_runs: u64,
    /// Largest body lean over every run, rad.
    pub max_body_lean_rad: f64,
    /// Achieved CoM lean / forward lean bound.
    pub worst_lean: Worst,
    /// Achieved CoM lean rate / lean-rate bound.
    pub worst_lean_rate: Worst,
    /// Achieved β / β limit.
    pub worst_beta: Worst,
    /// End-effector displacement / workspace margin.
    pub worst_workspace: Worst,
    /// Grasp force / arm force limit.
    pub worst_arm_force: Worst,
    /// Median over the runs that did not fall of the worst grasp force / limit.
    pub median_arm_force_ratio: f64,
    /// Every failed run: seed, what it drew, its first violation (or "fell").
    pub failures: Vec<(u64, String, String)>,
}

/// A suite's report: one row per formulation.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SuiteReport {
    /// Seeds run.
    pub seeds: SeedRange,
    /// The distribution.
    pub draws: Draws,
    /// Whether the cases were perturbed.
    pub perturb: bool,
    /// Where the controllers' chair parameters came from.
    pub parameters: ParameterSource,
    /// One per formulation.
    pub formulations: Vec<FormulationReport>,
}

/// Aggregates one formulation's results.
pub fn report(variant: Variant, results: &[(Case, CaseResult)]) -> FormulationReport {
    let mut rep = FormulationReport {
        formulation: variant.name().to_string(),
        runs: results.len() as u64,
        ..Default::default()
    };
    let mut forces = Vec::new();
    for (case, r) in results {
        rep.passed += u64::from(r.passed());
        rep.achieved_passed += u64::from(r.achieved_passed());
        rep.falls += u64::from(r.fallen);
        rep.envelope_limited += u64::from(r.envelope_limited);
        rep.non_finite_runs += u64::from(r.non_finite_commands > 0);
        rep.max_body_lean_rad = rep.max_body_lean_rad.max(r.max_body_lean_rad);
        if !r.fallen {
            forces.push(r.worst_arm_force_ratio);
            for (w, v) in [
                (&mut rep.worst_lean, r.worst_achieved_lean_ratio),
                (&mut rep.worst_lean_rate, r.worst_achieved_lean_rate_ratio),
                (&mut rep.worst_beta, r.worst_achieved_beta_ratio),
                (&mut rep.worst_workspace, r.worst_workspace_ratio),
                (&mut rep.worst_arm_force, r.worst_arm_force_ratio),
            ] {
                if v > w.ratio {
                    *w = Worst {
                        ratio: v,
                        seed: r.seed,
                    };
                }
            }
        }
        if !r.achieved_passed() {
            let what = if r.fallen {
                format!("fell at {:.2} s", r.fell_at_s.unwrap_or(f64::NAN))
            } else if r.non_finite_commands > 0 {
                format!("{} non-finite commands", r.non_finite_commands)
            } else {
                r.violations
                    .first()
                    .or(r.achieved_violations.first())
                    .cloned()
                    .unwrap_or_default()
            };
            rep.failures.push((r.seed, case.description.clone(), what));
        }
    }
    forces.sort_by(f64::total_cmp);
    rep.median_arm_force_ratio = forces.get(forces.len() / 2).copied().unwrap_or(0.0);
    rep
}

impl SuiteReport {
    /// The report as a plain-text table, one row per formulation.
    pub fn table(&self) -> String {
        use std::fmt::Write as _;
        let mut s = format!(
            "suite: seeds {}..={} ({} draws, {}, parameters {})\n",
            self.seeds.first,
            self.seeds.last,
            match self.draws {
                Draws::Narrow => "narrow",
                Draws::Wide => "wide",
            },
            if self.perturb {
                "perturbed"
            } else {
                "unperturbed"
            },
            match self.parameters {
                ParameterSource::Truth => "truth at the start",
                ParameterSource::Initial => "φ₀",
                ParameterSource::Ekf => "EKF",
                ParameterSource::Rls => "RLS",
            }
        );
        let _ = writeln!(
            s,
            "{:<12} {:>6} {:>7} {:>8} {:>6} {:>8} {:>9}  worst achieved / limit (seed): lean, lean rate, β, hand displacement, arm force",
            "formulation", "runs", "passed", "achieved", "falls", "limited", "lean max"
        );
        for f in &self.formulations {
            let w = |w: &Worst| format!("{:.2} ({})", w.ratio, w.seed);
            let _ = writeln!(
                s,
                "{:<12} {:>6} {:>7} {:>8} {:>6} {:>8} {:>8.2}°  {}, {}, {}, {}, {}",
                f.formulation,
                f.runs,
                f.passed,
                f.achieved_passed,
                f.falls,
                f.envelope_limited,
                f.max_body_lean_rad.to_degrees(),
                w(&f.worst_lean),
                w(&f.worst_lean_rate),
                w(&f.worst_beta),
                w(&f.worst_workspace),
                w(&f.worst_arm_force),
            );
        }
        s
    }
}

/// Runs `variants` over `seeds` and gathers the report.
pub fn run_suite(
    template: &Scenario,
    variants: &[Variant],
    seeds: SeedRange,
    options: &SuiteOptions,
    progress: &(dyn Fn() + Sync),
) -> Result<SuiteReport, ScenarioError> {
    let mut formulations = Vec::new();
    for &v in variants {
        let results = run_seeds(template, v, seeds, options, progress)?;
        formulations.push(report(v, &results));
    }
    Ok(SuiteReport {
        seeds,
        draws: options.draws,
        perturb: options.perturb,
        parameters: options.parameters,
        formulations,
    })
}
