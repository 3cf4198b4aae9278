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
    let g = &mut cfg.geometry;
    for v in [
        &mut g.rear_track_m,
        &mut g.handle_spacing_m,
        &mut g.handle_offset_m,
        &mut g.wheelbase_m,
        &mut g.caster_track_m,
    ] {
        *v *= rng.random_range(0.8..1.2);
    }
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
        segments
            .iter()
            .map(|s| format!(
                "{:.1} s: {:.2} m/s {:.2} rad/s (ramp {:.1} s)",
                s.from_s, s.v_m_s, s.omega_rad_s, s.ramp_s
            ))
            .collect::<Vec<_>>()
            .join(", ")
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
    // perturbations: sensor noise ×1–3, one push on the body and one on the chair (0–100 N,
    // 0.1–0.5 s, any horizontal direction), one drop-out of one sensor (20–200 ms)
    let noise = rng.random_range(1.0..3.0);
    sc.sim.sensors.noise_scale *= noise;
    let push = |rng: &mut ChaCha8Rng| {
        let f = rng.random_range(0.0..100.0);
        let a = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        (
            rng.random_range(1.5..7.0),
            rng.random_range(0.1..0.5),
            [f * a.cos(), f * a.sin()],
        )
    };
    let (bs, bd, bf) = push(&mut rng);
    let (cs, cd, cf) = push(&mut rng);
    let body_height_m = rng.random_range(0.6..1.3);
    sc.file.disturbances = vec![
        attendant_sim::Disturbance::BodyPush {
            start_s: bs,
            duration_s: bd,
            force_i_n: [bf[0], bf[1], 0.0],
            height_m: body_height_m,
        },
        attendant_sim::Disturbance::ChairPush {
            start_s: cs,
            duration_s: cd,
            force_w_n: cf,
        },
    ];
    let sensor = match rng.random_range(0..4) {
        0 => attendant_sim::sensors::SensorKind::Imu,
        1 => attendant_sim::sensors::SensorKind::BallEncoders,
        2 => attendant_sim::sensors::SensorKind::Arms,
        _ => attendant_sim::sensors::SensorKind::Tracker,
    };
    let (ds, dd) = (rng.random_range(1.5..7.0), rng.random_range(0.02..0.2));
    sc.file.faults = vec![attendant_sim::Fault::Dropout {
        sensor,
        start_s: ds,
        duration_s: dd,
    }];
    let description = format!(
        "{description}; noise ×{noise:.2}; body push {:.0} N for {bd:.2} s at {bs:.2} s, {body_height_m:.2} m up; \
         chair push {:.0} N for {cd:.2} s at {cs:.2} s; {sensor:?} drop-out {dd:.3} s at {ds:.2} s",
        bf[0].hypot(bf[1]),
        cf[0].hypot(cf[1]),
    );
    Ok(Case {
        seed,
        scenario: sc,
        description,
    })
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
