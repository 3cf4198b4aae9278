//! `attendant`: the command-line entry point of the wheelchair-pushing stack.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use attendant_model::STANDARD_GRAVITY_M_S2;
use attendant_model::robot::{RobotDescription, Side};
use attendant_model::wheelchair::{WheelchairConfig, WheelchairModel};
use clap::{Parser, Subcommand};

#[cfg(feature = "gamepad")]
mod gamepad;

#[derive(Parser)]
#[command(
    name = "attendant",
    version,
    about = "Wheelchair pushing with the CMU ballbot"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the velocity commands a connected gamepad produces (feature `gamepad`), 20 Hz.
    #[cfg(feature = "gamepad")]
    Gamepad {
        /// Seconds to run.
        #[arg(long, default_value_t = 30.0)]
        seconds: f64,
    },
    /// Run the paper's experiments (Sec. V-A, Fig. 5) with both formulations; print our figures
    /// beside the paper's; write metrics JSON and plots.
    Experiments {
        /// Output directory.
        #[arg(long, default_value = "out/experiments")]
        out: PathBuf,
        /// Where the pushing controller's wheelchair parameters come from.
        #[arg(long, value_enum, default_value = "truth")]
        parameters: Params,
    },
    /// Run every formulation × solver on the pushing scenarios of config/scenarios/; print one
    /// table of what each costs and buys; write it as JSON and a plot (docs/benchmark.md).
    Compare {
        /// Output directory (table.txt, compare.json, compare.png).
        #[arg(long, default_value = "out/compare")]
        out: PathBuf,
        /// Only the first 8 s of each scenario.
        #[arg(long)]
        quick: bool,
        /// Cut-off of the low-pass applied to the simulated chair velocity and CoM lean before
        /// each differentiation (acceleration, jerk, lean rate), Hz.
        #[arg(long, default_value_t = attendant_experiments::compare::MOTION_FILTER_CUTOFF_HZ)]
        filter_hz: f64,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Run a scenario on the simulator: prints the results, writes the MCAP log and a JSON summary.
    Run {
        /// Scenario file, e.g. config/scenarios/hold_wheelchair.toml.
        scenario: PathBuf,
        /// Output directory (default: the scenario's `log.dir`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override the scenario's seed.
        #[arg(long)]
        seed: Option<u64>,
        /// Override the scenario's duration, s.
        #[arg(long)]
        duration: Option<f64>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Run the constraint-violation suite: seeded random chairs, floors, events and commands,
    /// every formulation, checked tick by tick against the controller's limits; print a table,
    /// write suite.json (docs/constraint-suite.md).
    Suite {
        /// Seeds: `dev` (1..=1000, the range changes may be tuned on), `held-out`
        /// (1000001..=1001000, reported only), `A..=B`, `A..B` or one seed.
        #[arg(long, default_value = "dev")]
        seeds: attendant_experiments::suite::SeedRange,
        /// Add sensor noise, shoves on body and chair and a sensor drop-out to every case.
        #[arg(long)]
        perturb: bool,
        /// Worker threads (default: every core; the report does not depend on it).
        #[arg(long)]
        threads: Option<usize>,
        /// The case distribution: `wide` (the conditions of use) or `narrow` (the one the
        /// regression tests' seeds refer to).
        #[arg(long, value_enum, default_value = "wide")]
        draws: DrawsArg,
        /// Only these formulations (comma-separated: paper, baseline, constrained, mpc; default
        /// every one but `paper`, the paper's law without additions).
        #[arg(long, value_delimiter = ',')]
        only: Vec<String>,
        /// The controllers' chair parameters: `truth` (the starting chair's, kept through load
        /// and floor changes) or `ekf` (identified online from φ₀, load changes detected).
        #[arg(long, value_enum, default_value = "truth")]
        parameters: SuiteParametersArg,
        /// Output directory (suite.json, table.txt).
        #[arg(long, default_value = "out/suite")]
        out: PathBuf,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Load, validate and summarise the robot and the wheelchair presets.
    Describe {
        /// Robot description (TOML naming the URDF).
        #[arg(long, default_value = "config/robot/ballbot.toml")]
        robot: PathBuf,
        /// Wheelchair presets to load (default: every file in config/wheelchair/).
        #[arg(long)]
        wheelchair: Vec<PathBuf>,
    },
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum DrawsArg {
    Wide,
    Narrow,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum SuiteParametersArg {
    Truth,
    Ekf,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum Params {
    Truth,
    Initial,
    Ekf,
    Rls,
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Describe { robot, wheelchair } => describe(&robot, &wheelchair),
        Command::Experiments { out, parameters } => experiments(&out, parameters),
        Command::Suite {
            seeds,
            perturb,
            threads,
            draws,
            only,
            parameters,
            out,
            quiet,
        } => suite(
            seeds,
            SuiteCli {
                perturb,
                threads,
                draws,
                parameters,
            },
            &only,
            &out,
            quiet,
        ),
        Command::Compare {
            out,
            quick,
            filter_hz,
            quiet,
        } => compare(&out, quick, filter_hz, quiet),
        #[cfg(feature = "gamepad")]
        Command::Gamepad { seconds } => {
            let mut pad = gamepad::GilrsSource::new(attendant_control::gamepad::GamepadConfig {
                deadzone: 0.08,
                expo: 0.4,
                max_speed_m_s: 0.45,
                max_yaw_rate_rad_s: 0.3,
                deadman_required: true,
            })?;
            let t0 = std::time::Instant::now();
            while t0.elapsed().as_secs_f64() < seconds {
                let now = t0.elapsed().as_secs_f64();
                println!("{now:7.2} s  {:?}", pad.poll(now));
                std::thread::sleep(std::time::Duration::from_millis(50));
            }
            Ok(())
        }
        Command::Run {
            scenario,
            out,
            seed,
            duration,
            quiet,
        } => run(&scenario, out.as_deref(), seed, duration, quiet),
    }
}

fn run(
    path: &Path,
    out: Option<&Path>,
    seed: Option<u64>,
    duration: Option<f64>,
    quiet: bool,
) -> Result<()> {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};

    let mut sc = attendant_experiments::Scenario::load(path)
        .with_context(|| format!("loading scenario {}", path.display()))?;
    if let Some(s) = seed {
        sc.file.seed = s;
    }
    if let Some(d) = duration {
        anyhow::ensure!(
            d > 0.0 && d <= 3600.0,
            "--duration must be in (0, 3600] s, got {d}"
        );
        sc.file.duration_s = d;
    }
    let dir = out.map_or_else(|| sc.root.join(&sc.file.log.dir), Path::to_path_buf);
    let log_path = dir.join(format!("{}.mcap", sc.file.name));
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        // a second Ctrl-C while the first is handled falls through to the default (kill)
        let _ = ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst));
    }
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new((sc.file.duration_s / sc.sim.dt_s).round() as u64)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix} [{bar:40}] {pos}/{len} ms simulated ({per_sec}, eta {eta})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar.set_prefix(sc.file.name.clone());
    println!("scenario {}: {}", sc.file.name, sc.file.description);
    let wall = std::time::Instant::now();
    let (summary, logged, trace) = attendant_experiments::log::run_logged(
        &sc,
        &log_path,
        || {
            let s = stop.load(Ordering::SeqCst);
            if s {
                bar.println("interrupted: finishing the log");
            }
            s
        },
        |done, _| bar.set_position(done),
    )
    .with_context(|| format!("running {} (log {})", sc.file.name, log_path.display()))?;
    bar.finish_and_clear();
    let elapsed = wall.elapsed().as_secs_f64();
    let plot_path = dir.join(format!("{}.png", sc.file.name));
    attendant_experiments::plots::plot_run(&trace, &sc.file.description_short(), &plot_path)?;
    let summary_path = dir.join(format!("{}.summary.json", sc.file.name));
    std::fs::write(&summary_path, serde_json::to_string_pretty(&summary)?)
        .with_context(|| format!("writing {}", summary_path.display()))?;
    println!(
        "simulated {:.2} s in {:.2} s wall ({:.0}x real time), seed {}",
        summary.duration_s,
        elapsed,
        summary.duration_s / elapsed.max(1e-9),
        sc.file.seed
    );
    println!(
        "  peak body lean {:.2} deg, final {:.2} deg; ball excursion {:.3} m, final offset {:.3} m",
        summary.max_lean_rad.to_degrees(),
        summary.final_lean_rad.to_degrees(),
        summary.max_ball_excursion_m,
        summary.final_ball_offset_m
    );
    if sc.wheelchair.is_some() {
        println!(
            "  wheelchair drift {:.4} m, peak grasp force {:.1} N, max lateral axle speed {:.1e} m/s",
            summary.chair_drift_m, summary.max_grasp_force_n, summary.max_chair_lateral_speed_m_s
        );
        println!(
            "  arm joints: closest to a stop {:.3} rad, within {:.2} rad of one for {:.2} s",
            summary.min_joint_stop_margin_rad,
            attendant_experiments::runner::NEAR_JOINT_STOP_RAD,
            summary.near_joint_stop_s
        );
    }
    if summary.envelope_limited {
        println!(
            "  command limits lowered to the balance envelope: {:.3} m/s, {:.3} rad/s, {:.3} m/s² \
             (docs/pushing.md \"Balance envelope\")",
            summary.applied_max_speed_m_s,
            summary.applied_max_yaw_rate_rad_s,
            summary.applied_max_accel_m_s2
        );
    }
    if summary.load_changes_detected > 0 {
        println!(
            "  load changes detected by the EKF: {} (docs/estimation.md §2.11)",
            summary.load_changes_detected
        );
    }
    match summary.fell_at_s {
        Some(t) => println!(
            "  FELL at {t:.3} s (run stopped there), non-finite commands: {}",
            summary.non_finite_commands
        ),
        None => println!(
            "  fallen: false, non-finite commands: {}",
            summary.non_finite_commands
        ),
    }
    println!(
        "log: {} ({} messages; open it in Foxglove: File > Open local file)",
        logged.path.display(),
        logged.message_count
    );
    println!("summary: {}", summary_path.display());
    println!("plot: {}", plot_path.display());
    if summary.fallen {
        anyhow::bail!("the robot fell");
    }
    Ok(())
}

fn experiments(out: &Path, parameters: Params) -> Result<()> {
    use attendant_experiments::scenario::ParameterSource;
    let source = match parameters {
        Params::Truth => ParameterSource::Truth,
        Params::Initial => ParameterSource::Initial,
        Params::Ekf => ParameterSource::Ekf,
        Params::Rls => ParameterSource::Rls,
    };
    let root = attendant_experiments::scenario::find_root(&std::env::current_dir()?);
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let wall = std::time::Instant::now();
    let (rows, series) = attendant_experiments::paper::run_all(&root, source, Some(out), |name| {
        eprintln!("running {name}")
    })?;
    let table = attendant_experiments::paper::format_table(&rows);
    println!("{table}");
    std::fs::write(out.join("table.txt"), &table)?;
    std::fs::write(
        out.join("metrics.json"),
        serde_json::to_string_pretty(&rows)?,
    )?;
    for (name, s) in &series {
        let png = out.join(format!("{name}.png"));
        attendant_experiments::plots::plot_series(s, name, &png)?;
    }
    println!(
        "{} experiments in {:.1} s; metrics: {}, plots and MCAP logs (20 Hz): {}/*.png, *.mcap",
        series.len(),
        wall.elapsed().as_secs_f64(),
        out.join("metrics.json").display(),
        out.display()
    );
    Ok(())
}

/// The suite's case options from the command line.
struct SuiteCli {
    perturb: bool,
    threads: Option<usize>,
    draws: DrawsArg,
    parameters: SuiteParametersArg,
}

fn suite(
    seeds: attendant_experiments::suite::SeedRange,
    cli: SuiteCli,
    only: &[String],
    out: &Path,
    quiet: bool,
) -> Result<()> {
    let SuiteCli {
        perturb,
        threads,
        draws,
        parameters,
    } = cli;
    use attendant_experiments::paper::Variant;
    use attendant_experiments::suite::{self, Draws, SuiteOptions, Tolerances};
    let root = attendant_experiments::scenario::find_root(&std::env::current_dir()?);
    let template_path = root.join(suite::TEMPLATE);
    let template = attendant_experiments::Scenario::load(&template_path)
        .with_context(|| format!("loading the suite's template {}", template_path.display()))?;
    let variants: Vec<Variant> = Variant::WITH_PAPER
        .into_iter()
        .filter(|v| !only.is_empty() || *v != Variant::PAPER)
        .filter(|v| only.is_empty() || only.iter().any(|n| n.trim() == v.name()))
        .collect();
    anyhow::ensure!(
        !variants.is_empty(),
        "--only {only:?} names no formulation (paper, baseline, constrained, mpc)"
    );
    let threads = threads.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    anyhow::ensure!(
        (1..=64).contains(&threads),
        "--threads must be 1..=64, got {threads}"
    );
    let options = SuiteOptions {
        draws: match draws {
            DrawsArg::Wide => Draws::Wide,
            DrawsArg::Narrow => Draws::Narrow,
        },
        perturb,
        threads,
        tolerances: Tolerances::default(),
        parameters: match parameters {
            SuiteParametersArg::Truth => attendant_experiments::scenario::ParameterSource::Truth,
            SuiteParametersArg::Ekf => attendant_experiments::scenario::ParameterSource::Ekf,
        },
    };
    let total = seeds.len() * variants.len() as u64;
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(total)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "suite [{bar:40}] {pos}/{len} runs ({per_sec}, eta {eta})",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let wall = std::time::Instant::now();
    let report = suite::run_suite(&template, &variants, seeds, &options, &|| bar.inc(1))?;
    bar.finish_and_clear();
    let table = report.table();
    println!("{table}");
    for f in &report.formulations {
        for (seed, drew, what) in f.failures.iter().take(10) {
            println!("  {} seed {seed}: {what} — {drew}", f.formulation);
        }
        if f.failures.len() > 10 {
            println!(
                "  {} … {} more in suite.json",
                f.formulation,
                f.failures.len() - 10
            );
        }
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let json_path = out.join("suite.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("writing {}", json_path.display()))?;
    let table_path = out.join("table.txt");
    std::fs::write(&table_path, &table)
        .with_context(|| format!("writing {}", table_path.display()))?;
    println!(
        "{total} runs in {:.0} s on {threads} threads; report: {}",
        wall.elapsed().as_secs_f64(),
        json_path.display()
    );
    Ok(())
}

fn compare(out: &Path, quick: bool, filter_hz: f64, quiet: bool) -> Result<()> {
    use attendant_experiments::compare;
    let root = attendant_experiments::scenario::find_root(&std::env::current_dir()?);
    let dir = root.join("config/scenarios");
    let scenarios = compare::load_scenarios(&dir)
        .with_context(|| format!("loading the pushing scenarios of {}", dir.display()))?;
    let combinations = compare::combinations();
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    println!(
        "{} scenarios × {} formulation/solver combinations{}: {}",
        scenarios.len(),
        combinations.len(),
        if quick { " (--quick)" } else { "" },
        combinations
            .iter()
            .map(|c| c.label())
            .collect::<Vec<_>>()
            .join(", ")
    );
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(1)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix} [{bar:40}] {pos}/{len} ms simulated ({per_sec}, eta {eta}) {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let wall = std::time::Instant::now();
    let options = compare::CompareOptions {
        quick,
        motion_filter_cutoff_hz: filter_hz,
    };
    let report = compare::run(&scenarios, &combinations, options, |p| {
        bar.set_length(p.steps_total);
        bar.set_position(p.steps_done);
        bar.set_prefix(format!("run {}/{}", p.run + 1, p.runs));
        bar.set_message(format!("{} {}", p.scenario, p.combination.label()));
    })?;
    bar.finish_and_clear();
    let table = compare::format_table(&report);
    println!("{table}");
    let table_path = out.join("table.txt");
    std::fs::write(&table_path, &table)
        .with_context(|| format!("writing {}", table_path.display()))?;
    let json_path = out.join("compare.json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&report)?)
        .with_context(|| format!("writing {}", json_path.display()))?;
    let png_path = out.join("compare.png");
    compare::plot_report(&report, &png_path)?;
    if let Some(r) = report.rows.iter().find(|r| !r.is_finite()) {
        eprintln!(
            "warning: {} {} has a non-finite figure",
            r.scenario,
            r.combination.label()
        );
    }
    println!(
        "{} runs in {:.1} s wall; table: {}, JSON: {}, plot: {}",
        report.rows.len(),
        wall.elapsed().as_secs_f64(),
        table_path.display(),
        json_path.display(),
        png_path.display()
    );
    Ok(())
}

fn describe(robot_path: &Path, wheelchairs: &[PathBuf]) -> Result<()> {
    let robot = RobotDescription::load(robot_path)
        .with_context(|| format!("loading {}", robot_path.display()))?;
    let q0 = vec![0.0; robot.full.nv()];
    let above = robot.above_ball_mass_properties(&q0)?;
    println!("robot: {} ({})", robot.urdf.name, robot.urdf_path.display());
    println!(
        "  ball: radius {:.6} m, mass {:.3} kg, inertia {:.5} kg·m²",
        robot.ball.radius_m, robot.ball.mass_kg, robot.ball.inertia_kg_m2
    );
    println!(
        "  above the ball (arms at zero): {:.3} kg, CoM ({:.4}, {:.4}, {:.4}) m from the ball centre",
        above.mass_kg, above.com_m.x, above.com_m.y, above.com_m.z
    );
    for side in Side::BOTH {
        let mass: f64 = robot
            .full
            .bodies()
            .iter()
            .filter(|b| b.joint_name.starts_with(side.prefix()))
            .map(|b| b.mass_kg)
            .sum();
        println!(
            "  {} arm: {:.3} kg in its 7 moving links",
            side.prefix(),
            mass
        );
    }
    for plane_x in [true, false] {
        let p = robot.planar_params(&above, plane_x);
        println!(
            "  balancing plane {}: CoM distance {:.4} m, open-loop unstable pole {:.3} 1/s",
            if plane_x { "x" } else { "y" },
            p.com_distance_m(),
            p.unstable_pole_analytic()
        );
    }
    let paths: Vec<PathBuf> = if wheelchairs.is_empty() {
        let mut v: Vec<PathBuf> = std::fs::read_dir("config/wheelchair")
            .context("listing config/wheelchair")?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        v.sort();
        v
    } else {
        wheelchairs.to_vec()
    };
    for path in paths {
        let cfg = WheelchairConfig::load(&path)?;
        let model = WheelchairModel::new(cfg, STANDARD_GRAVITY_M_S2)?;
        let p = model.parameters();
        let loads = model.wheel_loads_n();
        println!(
            "wheelchair {:<9} m {:5.1} kg, CoM ({:.3}, {:.3}) m, I_axle {:.2} kg·m², σ {:.3} N·s/m, wheel loads [{:.0} {:.0} {:.0} {:.0}] N",
            model.config().name,
            p.mass_kg,
            model.config().mass.com_x_m,
            model.config().mass.com_y_m,
            p.yaw_inertia_axle_kg_m2,
            p.bearing_viscous_n_s_per_m,
            loads[0],
            loads[1],
            loads[2],
            loads[3]
        );
    }
    Ok(())
}
