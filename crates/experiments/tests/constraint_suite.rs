//! The constraint-violation suite's CI sample: seeded random wheelchairs and commands, every
//! formulation (baseline, constrained, MPC); every run keeps the commanded lean, lean rate and β
//! within their limits, never falls and never sends a non-finite command, and keeps the achieved
//! quantities — true CoM lean and rate, β at the hands, end-effector displacement, grasp force —
//! within theirs plus the stated tolerances (docs/constraint-suite.md). Over more seeds the test
//! fails while any run breaks either, after printing its report. `ATTENDANT_SUITE_RUNS=n` runs n
//! seeds per formulation instead of the CI sample (printing the pass count and the worst case's
//! seed); `ATTENDANT_SUITE_PERTURB=1` adds sensor noise ×1–3, body and chair pushes up to 100 N and
//! a sensor drop-out to every case; `ATTENDANT_SUITE_ONLY=baseline,mpc` limits the formulations;
//! `ATTENDANT_SUITE_THREADS=2` runs the seeds on two threads (same report).
#![allow(missing_docs)]

use std::path::Path;

use attendant_experiments::paper::Variant;
use attendant_experiments::scenario::Scenario;
use attendant_experiments::suite::{self, Draws, SeedRange, SuiteOptions, Tolerances, draw, run};

#[test]
fn random_pushing_runs_stay_within_their_limits() {
    let template = template();
    let runs: u64 = std::env::var("ATTENDANT_SUITE_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(8);
    // ATTENDANT_SUITE_PERTURB=1 adds noise, pushes and a drop-out; the CI sample runs without
    // (with them the suite found falls: `regression_perturbed_heavy_chairs_…`; the perturbed CI
    // sample is `ci_sample_with_perturbations_holds_every_limit`)
    let perturb = std::env::var("ATTENDANT_SUITE_PERTURB").is_ok_and(|v| v == "1");
    let mut failures = Vec::new();
    // ATTENDANT_SUITE_ONLY=baseline,mpc runs those formulations only
    let only = std::env::var("ATTENDANT_SUITE_ONLY").ok();
    // ATTENDANT_SUITE_THREADS=n spreads the seeds over n threads (the report is the same: the
    // results are gathered in seed order)
    let threads: usize = std::env::var("ATTENDANT_SUITE_THREADS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1)
        .clamp(1, 64);
    for v in Variant::ALL {
        if only
            .as_deref()
            .is_some_and(|o| !o.split(',').any(|n| n.trim() == v.name()))
        {
            continue;
        }
        let mut passed = 0;
        let mut worst = (0.0_f64, 0_u64);
        // worst achieved / limit per constraint and the seed it came from
        let mut ratios = [(0.0_f64, 0_u64); 5];
        let mut achieved_passed = 0;
        let mut achieved_failed = Vec::new();
        // per run that did not fall: worst arm force / limit, worst hand displacement / margin
        let (mut forces, mut displacements) = (Vec::new(), Vec::new());
        for (seed, r) in run_seeds(&template, v, runs, perturb, threads) {
            if r.passed() {
                passed += 1;
            } else {
                failures.push(format!(
                    "{} seed {seed}: {:?} fallen {}",
                    v.name(),
                    r.violations,
                    r.fallen
                ));
            }
            if r.achieved_passed() {
                achieved_passed += 1;
            } else if r.passed() {
                achieved_failed.push((seed, r.achieved_violations.first().cloned()));
                failures.push(format!(
                    "{} seed {seed}: achieved {:?}",
                    v.name(),
                    r.achieved_violations
                ));
            }
            if r.max_body_lean_rad > worst.0 {
                worst = (r.max_body_lean_rad, seed);
            }
            if !r.fallen {
                forces.push(r.worst_arm_force_ratio);
                displacements.push(r.worst_workspace_ratio);
                for (a, b) in ratios.iter_mut().zip([
                    r.worst_achieved_lean_ratio,
                    r.worst_achieved_lean_rate_ratio,
                    r.worst_achieved_beta_ratio,
                    r.worst_workspace_ratio,
                    r.worst_arm_force_ratio,
                ]) {
                    if b > a.0 {
                        *a = (b, seed);
                    }
                }
            }
        }
        println!(
            "{}: {passed}/{runs} passed; largest body lean {:.2}° (seed {}); achieved / limit, worst over the runs that did not fall (seed): lean {:.2} ({}), lean rate {:.2} ({}), β {:.2} ({}), end-effector displacement {:.2} ({}), arm force {:.2} ({})",
            v.name(),
            worst.0.to_degrees(),
            worst.1,
            ratios[0].0,
            ratios[0].1,
            ratios[1].0,
            ratios[1].1,
            ratios[2].0,
            ratios[2].1,
            ratios[3].0,
            ratios[3].1,
            ratios[4].0,
            ratios[4].1
        );
        let tol = Tolerances::default();
        let limits = template.pushing.as_ref().expect("pushing").tuning;
        let within =
            |v: &[f64], tol_ratio: f64| v.iter().filter(|x| **x <= 1.0 + tol_ratio).count();
        println!(
            "{}: arm force within limit + tolerance in {}/{} runs (median worst / limit {:.2}); hand displacement within margin + tolerance in {}/{} (median {:.2})",
            v.name(),
            within(&forces, tol.arm_force_n / limits.arm_force_limit_n),
            forces.len(),
            median(&mut forces),
            within(&displacements, tol.workspace_m / limits.workspace_margin_m),
            displacements.len(),
            median(&mut displacements),
        );
        println!(
            "{}: achieved limits held in {achieved_passed}/{runs}; first violation per seed: {achieved_failed:?}",
            v.name()
        );
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The CI sample with the perturbations (noise ×1–3, pushes on body and chair, a sensor
/// drop-out): seeds 1–8 per formulation hold every commanded and achieved limit; the random test
/// above keeps the unperturbed sample.
#[test]
fn ci_sample_with_perturbations_holds_every_limit() {
    let template = template();
    let mut bad = Vec::new();
    for v in Variant::ALL {
        for (seed, r) in run_seeds(&template, v, 8, true, 1) {
            if !(r.passed() && r.achieved_passed()) {
                bad.push((
                    v.name(),
                    seed,
                    r.fallen,
                    r.violations.first().cloned(),
                    r.achieved_violations.first().cloned(),
                ));
            }
        }
    }
    assert!(bad.is_empty(), "{bad:?}");
}

/// Seeds 1..=runs of formulation `v`, run on `threads` threads, in seed order.
fn run_seeds(
    template: &Scenario,
    v: Variant,
    runs: u64,
    perturb: bool,
    threads: usize,
) -> Vec<(u64, attendant_experiments::suite::CaseResult)> {
    let options = SuiteOptions {
        draws: Draws::Narrow,
        perturb,
        threads,
        tolerances: Tolerances::default(),
        parameters: attendant_experiments::scenario::ParameterSource::Truth,
    };
    let seeds = SeedRange {
        first: 1,
        last: runs,
    };
    suite::run_seeds(template, v, seeds, &options, &|| ())
        .expect("suite")
        .into_iter()
        .map(|(case, r)| (case.seed, r))
        .collect()
}

/// Heavy chairs (93–148 kg payloads, most commanded beyond 0.45 m/s) that cannot follow the
/// shaped command: a command that runs away from the chair winds the velocity feedback, its
/// integral and the balancer's command-referenced velocity term up together until the lean is
/// beyond recovery (MPC seed 695: 148 kg, rolling resistance ×3, the chair at 0.04 m/s against
/// 0.45 m/s, lean 6°, then a yaw breakaway at 1.4 rad/s and a lateral fall). `command_lead_limit`
/// (the tracked command asks at most 0.2 m/s and 0.3 rad/s beyond the chair) holds them: none of
/// the narrow draw's seeds listed below falls unperturbed (seed 431 falls with a 0.2 rad/s yaw
/// lead). Some stand on other parts as well: 411 and 796 on the IMU dead reckoning and the arm
/// task-inertia cap, the baseline's 678 on the jerk-limited command (docs/command-shaping.md).
/// `--nocapture` prints what each seed drew.
#[test]
fn regression_heavy_chairs_toppled_the_robot_while_the_command_ran_away() {
    rerun_known_falls(
        &[
            (
                Variant::BOTH[0],
                &[
                    263_u64, 289, 411, 431, 436, 527, 534, 548, 678, 695, 775, 795, 796, 841, 876,
                    971,
                ][..],
            ),
            (Variant::BOTH[1], &[614_u64][..]),
            (Variant::ALL[2], &[614_u64, 695][..]),
        ],
        false,
    );
}

/// The same with perturbations (`ATTENDANT_SUITE_PERTURB=1`, the lean dead-reckoned across IMU
/// gaps): with the command lead limit none of the seeds listed below falls (seed 240 falls with a
/// 0.2 rad/s yaw lead).
#[test]
fn regression_perturbed_heavy_chairs_toppled_the_robot_while_the_command_ran_away() {
    rerun_known_falls(
        &[
            (
                Variant::BOTH[0],
                &[
                    48_u64, 60, 153, 240, 263, 280, 360, 391, 393, 472, 496, 548, 552, 604, 695,
                    708, 795, 796, 841, 876, 918, 971,
                ][..],
            ),
            (Variant::BOTH[1], &[2_u64, 60, 436, 604, 614, 954][..]),
            (Variant::ALL[2], &[614_u64, 952][..]),
        ],
        true,
    );
}

/// The formulations bound the modelled quasi-static arm force `k φ` (80 N) and the end-effector
/// displacement it implies, not the grasp force itself: while a heavy chair accelerates or turns
/// the grasp force can pass the limit. The CI sample's seed 1 (148.7 kg payload, its CoM
/// (0.24, 0.13) m off the chair's) peaks at 1.25–3.75× the limit without the heading guard and the
/// veer governor (the baseline 100.1 N at 3.92 s against 80 + 20). With them (the robot stops
/// turning away from a chair that lags beyond −β and slows the push while it veers;
/// `the_robot_does_not_turn_away_…`, `a_veering_chair_slows_…`) every achieved limit holds:
/// baseline 0.90× the force limit, 0.57× the displacement margin; constrained 0.80×, 0.79×.
#[test]
fn regression_a_heavy_off_centre_chair_turning_broke_the_achieved_arm_force_and_workspace_limits() {
    check_achieved(&[
        (Variant::ALL[0], &[1_u64][..]),
        (Variant::ALL[1], &[1_u64][..]),
    ]);
}

/// A β that runs ahead of a heavy chair loads the baseline's arms: the CI sample's seed 2
/// (130.2 kg payload) reaches 1.79× the arm force limit (tolerance 1.25×) and 0.81× the hand
/// displacement margin when β is not bound to the chair. With β kept within 1° of the chair's
/// measured angle (`steering.lead_limit_deg`): 1.07× and 0.65×.
#[test]
fn regression_beta_ran_ahead_of_a_heavy_chair() {
    check_achieved(&[(Variant::ALL[0], &[2_u64][..])]);
}

/// Heavy chairs of the CI sample, seeds 2 (130.2 kg payload) and 4 (109.5 kg, friction ×0.34):
/// baseline seed 4 and constrained seeds 2 and 4 break achieved arm and workspace limits without
/// the yaw loop (orbit feed-forward on the measured yaw rate, β held below 0.1 m/s, yaw
/// conditional integration). With it every achieved limit holds: baseline seed 4 arm force 0.83×
/// the limit and hand displacement 0.97× the margin, constrained seed 2 1.15× (tolerance 1.25×) /
/// 0.72×, seed 4 0.72× / 0.92×.
#[test]
fn regression_heavy_chairs_broke_achieved_arm_limits_without_the_yaw_loop() {
    check_achieved(&[
        (Variant::ALL[0], &[4_u64][..]),
        (Variant::ALL[1], &[2_u64, 4][..]),
    ]);
}

/// A balancer whose forward velocity reference is the shaped command leans the robot beyond the
/// pushing controller's lean while a heavy chair lags the command (or the ball swings against
/// it, the non-minimum-phase start of a lean), and the arms take the difference: so baseline
/// seeds 59 and 75 and constrained 33 and 82 (111–145 kg payloads) break the achieved arm-force
/// limit (1.50 / 1.35 / 1.68 / 1.76× the limit; tolerance 1.25×). With the reference leading the
/// chair's speed by at most `ball_velocity_lead_n_s / m` = 9 N·s / m every achieved limit holds
/// (1.01 / 1.02 / 0.89 / 0.91×; docs/pushing.md).
#[test]
fn regression_velocity_reference_ran_ahead_of_heavy_chairs() {
    check_achieved(&[
        (Variant::ALL[0], &[59_u64, 75][..]),
        (Variant::ALL[1], &[33_u64, 82][..]),
    ]);
}

/// Heavy chairs with an off-centre load that do not turn the way the robot does are left behind
/// by a robot that turns on (traced without the guard and the governor below). Seed 244 (139 kg
/// payload, its CoM 0.13 m right, rolling resistance ×2.9) yawed clockwise against the command
/// and stuck while the robot turned on at the command (robot +0.86 rad, chair +0.03, a hand
/// 0.35 m from its target); seed 107 (133 kg, CoM 0.09 m left, ×2.6) yawed left against a right
/// turn and swung 0.66 rad across; seed 48 (143 kg, ×2.6, turning in place) stuck while a bearing
/// held off the axis by the lateral lean turned the robot away at 0.08 rad/s. Hand displacement
/// 0.150–0.35 m against 0.12 + 0.03 m for every formulation (the MPC's 48 and 75 too). With the
/// heading guard (`relative_heading_band_rad`) and the veer governor (`veer_slowdown_rad`) every
/// achieved limit holds.
#[test]
fn regression_stuck_off_centre_chairs_were_left_behind_by_the_turning_robot() {
    check_achieved(&[
        (Variant::ALL[0], &[48_u64, 107, 244][..]),
        (Variant::ALL[1], &[48_u64, 107, 244][..]),
        (Variant::ALL[2], &[48_u64, 75][..]),
    ]);
}

/// A heading reference that runs on while a push yaws the body, whose yaw drive (20 N·m) the arms
/// out-pull, stores the difference in the arms' springs, and the body swings about the reference
/// until it whips the chair round. Traced on perturbed seed 250 (94.5 kg, rolling resistance
/// ×2.75, an 88 N push on the body): the reference ran 0.66 rad ahead of the body at 6.55 s,
/// closing a bearing the hands' own tracking error held beyond the guard's limit, and the body
/// swung ±1 rad about it at 0.55 Hz until a grasp force of 707 N. Worst arm force / limit without
/// the lead limit, baseline / constrained / MPC: seed 250 8.92 / 9.39 / 7.45, seed 952 (126.8 kg,
/// a 64 N push) 3.85 / 3.53 / 9.10, the MPC's seed 222 9.03; with `heading_lead_limit_rad` = 0.1
/// 0.81–1.03, and every achieved limit holds.
#[test]
fn regression_a_heading_reference_run_ahead_of_the_body_whipped_the_chair_round() {
    check_achieved_perturbed(
        &[
            (Variant::ALL[0], &[250_u64, 952][..]),
            (Variant::ALL[1], &[250_u64, 952][..]),
            (Variant::ALL[2], &[250_u64, 952, 222][..]),
        ],
        true,
    );
}

/// At its last measured rates alone the lean dead-reckoned across an IMU drop-out does not see
/// the balancer's own torque act on the body: the constrained formulation's lean-rate failures in
/// the perturbed narrow draw — seeds 231, 372, 396, 438, 837 — come 120–180 ms into drop-outs of
/// 160–197 ms (true lean rate up to 0.78 rad/s against 0.5 + 0.2); the baseline's 231 is rerun
/// too. With the lean dead-reckoned through the body's linear response to that torque
/// (`dead_reckon_with_model`, docs/balancing.md), every achieved limit holds.
#[test]
fn regression_the_lean_rate_ran_past_its_limit_in_an_imu_gap() {
    check_achieved_perturbed(
        &[
            (Variant::ALL[0], &[231_u64][..]),
            (Variant::ALL[1], &[231_u64, 372, 396, 438, 837][..]),
        ],
        true,
    );
}

/// A gap started from the last raw IMU sample at rest: that sample's noise becomes a torque
/// offset held through the gap that the dead reckoning does not see, and an acceleration already
/// under way is dropped. So the MPC's perturbed seeds 396, 400, 461 (noise ×2.3–2.9) run the true
/// lean rate to 0.40–0.42 rad/s (0.2 + 0.2) at the end of a 0.18 s IMU drop-out (2.5σ of noise in
/// 461, an acceleration under way in 396), and seed 315 (a 0.09 s drop-out, noise ×2) breaks the
/// arm force limit for baseline and constrained (115 / 110 N). With the gap starting from the
/// filtered lean, torque and lean acceleration (`dead_reckon_filter_hz`, docs/balancing.md
/// "Where a gap starts") every achieved limit holds.
#[test]
fn regression_a_noisy_imu_sample_held_through_a_gap_ran_the_lean_rate_past_its_limit() {
    check_achieved_perturbed(
        &[
            (Variant::ALL[0], &[315_u64][..]),
            (Variant::ALL[1], &[315_u64][..]),
            (Variant::ALL[2], &[396_u64, 400, 461][..]),
        ],
        true,
    );
}

/// Braking or reversing a heavy chair, the body leans back beyond its target, the hands are
/// pulled ahead of their targets and an arm stretches onto its shoulder stop (j2 at or past −2°),
/// which then carries the handle's force while the impedance law's own task force is 30–60 N
/// (printed every 2 ms where a grasp force passed 95–100 N in the baseline's arm-force failures;
/// up to 114 N on the unperturbed seed 677, whose own test is
/// `regression_heavy_chairs_pulled_an_arm_onto_its_shoulder_stop_at_the_standoff`). With the
/// baseline standing nearer the axle (`standoff_axle_m`, docs/pushing.md "Standoff") the
/// perturbed seeds listed below hold every achieved limit.
#[test]
fn regression_the_baseline_stretched_an_arm_onto_its_shoulder_stop() {
    check_achieved_perturbed(&[(Variant::ALL[0], &[153_u64, 309, 362, 367][..])], true);
}

/// Pulling, braking or reversing a heavy chair (94–149 kg, friction up to ×3, mostly while
/// turning), the quasi-static formulations' hands stand `F / K` — 3–5 cm — ahead of their targets,
/// which stretches an arm onto its shoulder stop (j2), and the stop carries the handle's force
/// (100.4–124 N against 80 + 20 on the seeds listed below without a force feed-forward). With a
/// share of the planned force given to each hand as a feed-forward (`hand_force_feedforward`,
/// docs/pushing.md "Force feed-forward") the hands stay near their targets and every achieved
/// limit holds.
#[test]
fn regression_heavy_chairs_pulled_the_hands_off_their_targets_onto_the_shoulder_stop() {
    check_achieved(&[
        (Variant::ALL[0], &[552_u64, 553, 686, 962, 973, 983][..]),
        (Variant::ALL[1], &[423_u64, 686][..]),
    ]);
    check_achieved_perturbed(
        &[
            (Variant::ALL[0], &[18_u64, 423, 552, 553, 686, 797][..]),
            (
                Variant::ALL[1],
                &[280_u64, 421, 505, 686, 728, 897, 928][..],
            ),
        ],
        true,
    );
}

/// Turning in place against a chair that barely turns, β follows the chair at its rate bound,
/// and a heading guard whose band is measured from −β lets the robot turn on while β grows, until
/// the hands hold the chair past the β limit. Traced on the MPC's seed 192 (128 kg, turning in
/// place at the shaper's −0.3 rad/s, −0.39 asked): the chair at 0.70 rad in {T} against
/// 35° + 5° = 0.698 (seeds 677, 685, 929: 0.6982–0.7000). With the guard also holding any turn
/// that takes the chair beyond the β limit itself, every achieved limit holds. (Seed 526,
/// 0.7000 rad, is another case — a chair that yaws faster than the robot turns — and belongs to
/// `regression_the_mpcs_soft_grip_let_heavy_chairs_pull_the_hands_off_their_targets`.)
#[test]
fn regression_the_mpc_let_the_hands_hold_the_chair_beyond_the_beta_limit() {
    check_achieved(&[(Variant::ALL[2], &[192_u64, 677, 685, 929][..])]);
}

/// With Eq. 4's inertia shaping the hands' static stiffness is `Λ M̄⁻¹ K̄` — ≈ 120–250 N/m across
/// the push at the grasp posture for the configured 600 (docs/impedance.md "Static stiffness") —
/// while the MPC's force and workspace rows plan with K̄: heavy, draggy chairs swing or are shoved
/// 0.15–0.18 m from the MPC's hands while the task force is 10–80 N (traced on unperturbed 494:
/// 146 kg, rolling resistance ×2.5, the chair at 0.08–0.16 m/s under a 0.45 m/s command, the
/// robot 9 cm closer than its standoff and the chair 0.23–0.29 rad across the hands; 568;
/// perturbed 167, 328, 505, 600, 928: within a second of a 60–100 N push on the body or the
/// chair), or hold β past 35° + 5° (526; perturbed 788, 902). The MPC runs the unshaped law with
/// its own stiffness and damping (`[arms]` in config/controller/pushing_mpc.toml), and these
/// runs hold every achieved limit.
#[test]
fn regression_the_mpcs_soft_grip_let_heavy_chairs_pull_the_hands_off_their_targets() {
    check_achieved(&[(Variant::ALL[2], &[494_u64, 526, 568][..])]);
    check_achieved_perturbed(
        &[(
            Variant::ALL[2],
            &[167_u64, 328, 505, 600, 788, 902, 928][..],
        )],
        true,
    );
}

/// Heavy chairs with their load 0.12–0.15 m off-centre veering against the command (unperturbed
/// 464, 795, 809, 971: 106–147 kg, rolling resistance ×1.9–2.8) swing on across the baseline's
/// hands while a veer governor takes the forward command down at 1 /s — seed 464, traced:
/// 0.43–0.63 rad in {T} with β ≈ 0, the chair yawing at +0.67 rad/s against a −0.06 rad/s
/// command, a hand 0.150 m from its target. At the baseline's 2 /s (`veer_slowdown_rate_per_s`)
/// every achieved limit holds.
#[test]
fn regression_the_baseline_slowed_too_late_for_a_veering_chair() {
    check_achieved(&[(Variant::ALL[0], &[464_u64, 795, 809, 971][..])]);
}

/// A heavy chair braked, reversed or turned can pull an arm of the quasi-static formulations onto
/// its shoulder stop (j2) with the hand on its target, and the stop then carries the handle's
/// force (100.3–104.9 N against 80 + 20 with the baseline 0.45 m and the constrained formulation
/// 0.46 m behind the axle). Traced (constrained 821): the hand stays within 1 cm of its target —
/// the impedance task is position only, the handle sets the hand's orientation, and the handle's
/// pose relative to the shoulder puts j2 on its stop. With both formulations standing 0.44 m
/// behind the axle (`standoff_axle_m`, docs/pushing.md "Standoff") every achieved limit holds.
#[test]
fn regression_heavy_chairs_pulled_an_arm_onto_its_shoulder_stop_at_the_standoff() {
    check_achieved(&[
        (Variant::ALL[0], &[677_u64][..]),
        (Variant::ALL[1], &[821_u64][..]),
    ]);
    check_achieved_perturbed(
        &[
            (Variant::ALL[0], &[523_u64, 634, 677][..]),
            (Variant::ALL[1], &[634_u64, 821][..]),
        ],
        true,
    );
}

/// A body push can drive the robot into a heavy chair veering against the turn before a veer
/// governor starting at 0.15 rad slows it. Perturbed baseline 145: a 134.9 kg chair (rolling
/// resistance ×1.83) starts from rest into a 0.19 m/s, −0.27 rad/s ramp while an 81 N push
/// (71 N forward, 40 N sideways in {T}) drives the robot into it for 0.48 s. The chair breaks
/// away and veers against the turn (+0.5 rad/s against −0.27), its heading in {T} goes
/// 0.15 → 0.28 rad, both arms' task forces sit on their 80 N limit, and with the governor's band
/// at [0.15, 0.3] rad hand 0 is 0.153–0.157 m from its target against 0.12 + 0.03 (6.90–6.94 s;
/// worst displacement 1.31× the margin: the test fails with that band). The baseline's governor
/// starts at 0.12 rad (`veer_slowdown_rad` = [0.12, 0.27]): worst displacement 1.08× the margin.
#[test]
fn regression_a_body_push_drove_the_robot_into_a_heavy_chair_veering_against_the_turn() {
    check_achieved_perturbed(&[(Variant::ALL[0], &[145_u64][..])], true);
}

/// Runs the seeds unperturbed, printing the worst arm force and hand displacement of each; fails
/// while any breaks an achieved limit.
fn check_achieved(cases: &[(Variant, &[u64])]) {
    check_achieved_perturbed(cases, false)
}

/// [`check_achieved`], perturbed (pushes, noise, a drop-out) if `perturb`.
fn check_achieved_perturbed(cases: &[(Variant, &[u64])], perturb: bool) {
    let template = template();
    let mut failed = Vec::new();
    for &(v, seeds) in cases {
        for &seed in seeds {
            let case = draw(&template, v, seed, perturb).expect("case");
            let r = run(&case, Tolerances::default()).expect("run");
            println!(
                "{} seed {seed}: arm force {:.2}× limit, end-effector displacement {:.2}× margin; {}",
                v.name(),
                r.worst_arm_force_ratio,
                r.worst_workspace_ratio,
                case.description
            );
            if !r.achieved_passed() {
                failed.push((v.name(), seed));
            }
        }
    }
    assert!(failed.is_empty(), "{failed:?}");
}

/// The MPC on the CI sample's heaviest chairs, seeds 1 and 2 (148.7 / 130.2 kg payloads): with
/// the impedance law's grasp force limit, the grasp posture away from the joint stops and the
/// pushing lean damping the arm force stays within the 80 N limit plus its tolerance (1.25×):
/// 0.57 / 1.17× the limit (1.25 / 1.36× without the lean damping), every achieved limit held.
#[test]
fn regression_mpc_arm_force_broke_its_limit_on_heavy_chairs() {
    let template = template();
    let mut failed = Vec::new();
    for seed in [1_u64, 2] {
        let case = draw(&template, Variant::ALL[2], seed, false).expect("case");
        let r = run(&case, Tolerances::default()).expect("run");
        println!(
            "mpc seed {seed}: arm force {:.2}× limit, end-effector displacement {:.2}× margin",
            r.worst_arm_force_ratio, r.worst_workspace_ratio,
        );
        if !r.achieved_passed() {
            failed.push((seed, r.achieved_violations.first().cloned()));
        }
    }
    assert!(failed.is_empty(), "{failed:?}");
}

/// What broke: with a light chair turning (seed 3: 47 kg, bearing friction ×2.75) the left arm
/// passed through a singular posture (j2 past its −2° limit, elbow nearly straight) every
/// 0.3–0.4 s; `Λ = (J M⁻¹ Jᵀ)⁻¹` reached 4.3 t, the task force F* = Λ a 3.7 MN, the joint
/// torques saturated and the grasp force peaked at 2.9× the 80 N limit (430 N), yawing the chair
/// ±0.5 rad/s. With `max_task_inertia_kg` (12 kg) these runs keep every achieved limit.
#[test]
fn regression_singular_arm_task_force_broke_the_arm_force_limit() {
    let template = template();
    let mut failed = Vec::new();
    for (v, seeds) in [
        (Variant::ALL[0], &[3_u64, 6][..]),
        (Variant::ALL[1], &[3_u64, 6][..]),
        (Variant::ALL[2], &[3_u64, 4][..]),
    ] {
        for &seed in seeds {
            let case = draw(&template, v, seed, false).expect("case");
            let r = run(&case, Tolerances::default()).expect("run");
            println!(
                "{} seed {seed}: arm force {:.2}× limit, end-effector displacement {:.2}× margin",
                v.name(),
                r.worst_arm_force_ratio,
                r.worst_workspace_ratio,
            );
            if !r.achieved_passed() {
                failed.push((v.name(), seed, r.achieved_violations.first().cloned()));
            }
        }
    }
    assert!(failed.is_empty(), "{failed:?}");
}

/// Reversing a heavy chair while turning: baseline seed 280 unperturbed (146.8 kg payload,
/// bearing friction ×2.8). Reversing from −0.28 to 0.46 m/s while turning at −0.28 rad/s the
/// chair's yaw breaks away to −1.6 rad/s at 5.6 s, and braking it from 0.5 m/s the robot leans
/// back to the −6.9° lean bound and falls backwards at 7.1 s with the command lead limit
/// [0.2 m/s, 0.3 rad/s] and the jerk-limited command alone. It stands with the grasp force limit
/// of the impedance law and the grasp posture away from the joint stops (docs/impedance.md):
/// body lean 9.7° at most.
#[test]
fn regression_fall_left_with_the_command_lead_limit() {
    rerun_known_falls(&[(Variant::BOTH[0], &[280_u64][..])], false);
}

/// Braking into a reverse through an IMU drop-out: constrained seed 837 with perturbations
/// (132.8 kg payload; the command reverses from 0.33 to −0.30 m/s while turning at 0.23 rad/s,
/// and the IMU drops out for 0.2 s at 4.06 s, in the middle of the braking). With the
/// jerk-limited command alone one arm takes 345 N, the chair yaws at −1.6 rad/s and, still
/// rolling forward at 0.4 m/s against the reversed command, pushes the robot over backwards at
/// 5.3 s. It stands with the grasp force limit and the grasp posture away from the stops (body
/// lean 14.6° at most; 7.4° with the arms running on fresh joints with the dead-reckoned body
/// across the IMU gap). The case is fragile: a change to its first second alone can make it
/// fall.
#[test]
fn regression_perturbed_fall_left_with_the_jerk_limited_command() {
    rerun_known_falls(&[(Variant::BOTH[1], &[837_u64][..])], true);
}

/// A command the chair cannot follow: baseline seed 614 unperturbed (139.6 kg payload, rolling
/// resistance ×2.78; a 0.54 m/s, −0.29 rad/s command: β winds up to 28° while the chair barely
/// turns, then its yaw breaks away to −1.15 rad/s and the chair runs to 1.2 m/s). With the
/// balancer's pushing lean damping at 0.5 m/rad the robot falls sideways at 7.4 s unless the hand
/// targets are carried with the commanded lean (`targets_lean_with_body`, docs/pushing.md): with
/// them the body leans 16.1° at most. Baseline 614 and 837 with perturbations are the next test.
#[test]
fn regression_falls_left_with_the_lean_damping() {
    rerun_known_falls(&[(Variant::BOTH[0], &[614_u64][..])], false);
}

/// The perturbed half of the above: baseline seeds 614 and 837 with perturbations (standing
/// with the lean-carried hand targets: 11.4° and 16.9°).
#[test]
fn regression_perturbed_falls_left_with_the_lean_damping() {
    rerun_known_falls(&[(Variant::BOTH[0], &[614_u64, 837][..])], true);
}

/// Baseline seed 873 unperturbed: with the hand targets carried with the lean it stands on the
/// yaw loop (orbit feed-forward on the measured yaw rate, β held below 0.1 m/s, yaw conditional
/// integration) as well as on the IMU dead reckoning and the arm task-inertia cap; body lean 6.8°
/// at most.
#[test]
fn regression_fall_left_with_the_lean_carried_targets() {
    rerun_known_falls(&[(Variant::BOTH[0], &[873_u64][..])], false);
}

/// Reruns known-falling seeds, printing what each drew; fails while any still falls.
fn rerun_known_falls(cases: &[(Variant, &[u64])], perturb: bool) {
    let template = template();
    let mut fell = Vec::new();
    for &(v, seeds) in cases {
        for &seed in seeds {
            let case = draw(&template, v, seed, perturb).expect("case");
            let r = run(&case, Tolerances::default()).expect("run");
            println!(
                "{} seed {seed}: fallen {}, body lean {:.1}°; {}",
                v.name(),
                r.fallen,
                r.max_body_lean_rad.to_degrees(),
                case.description
            );
            if !r.passed() {
                fell.push((v.name(), seed));
            }
        }
    }
    assert!(fell.is_empty(), "{fell:?}");
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn template() -> Scenario {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    Scenario::load(&root.join("config/scenarios/push_step_occupied.toml")).expect("template")
}
