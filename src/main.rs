//! The `wormsim` command line: `run` a scene into Parquet with a progress bar and a
//! closing summary, `check` a scene and print its resolved settings. Exit codes: 0 ok,
//! 2 bad input (the scene, the options, an occupied output directory), 1 a failed run.

use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use wormsim::Simulation;
use wormsim::run::{RunError, RunSummary, prepare_output, run_to_end};
use wormsim::scene::{self, ResolvedScene};

#[derive(Parser)]
#[command(
    name = "wormsim",
    version,
    about = "Mechanical worms swimming at low Reynolds number"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene and write its Parquet output.
    Run {
        /// The scene file (RON).
        scene: PathBuf,
        /// Output directory (default: the scene's `output.directory`, else out/<name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads for the heavy stages (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Replace a run already in the output directory.
        #[arg(long)]
        overwrite: bool,
    },
    /// Validate a scene and print its resolved settings and derived numbers.
    Check {
        /// The scene file (RON).
        scene: PathBuf,
    },
}

/// Exit code for bad input.
const BAD_INPUT: u8 = 2;
/// Exit code for a run that failed.
const RUN_FAILED: u8 = 1;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Check { scene } => check(&scene),
        Command::Run {
            scene,
            out,
            threads,
            overwrite,
        } => run(&scene, out, threads, overwrite),
    }
}

fn load(path: &Path) -> Result<ResolvedScene, ExitCode> {
    scene::load(path).map_err(|e| {
        eprintln!("error: {e}");
        ExitCode::from(BAD_INPUT)
    })
}

/// The derived numbers a user checks before a run.
fn describe(scene: &ResolvedScene) -> String {
    let mut lines = vec![format!(
        "scene {} ({})",
        scene.name,
        scene.source_path.display()
    )];
    for (i, w) in scene.worms.iter().enumerate() {
        let worm_number = w
            .worm_number
            .map(|x| format!("{x:.4}"))
            .unwrap_or_else(|| "-".into());
        lines.push(format!(
            "worm {i}: N = {}, a = {}, dL = {} ({:.3} a), L = {}, K_b = {:.6e}, W = {worm_number}, F_ref = {:.6e}",
            w.beads,
            w.bead_radius,
            w.link_length,
            w.link_length / w.bead_radius,
            w.length,
            w.bending_modulus,
            w.barrier_force
        ));
    }
    let per_period = scene
        .period
        .map(|p| format!(", {:.1} steps per period", p / scene.dt))
        .unwrap_or_default();
    lines.push(format!(
        "time: dt = {:.6e}{per_period}, {} steps, frame every {} steps, {} frames per part",
        scene.dt, scene.steps, scene.frame_every, scene.frames_per_part
    ));
    if scene.stable_dt_estimate.is_finite() {
        let margin = scene.dt / scene.stable_dt_estimate;
        let warning = if margin > 1.0 {
            "; the run may go unstable"
        } else {
            ""
        };
        lines.push(format!(
            "stability: estimated largest stable dt {:.3e} (dt is {margin:.2}x of it{warning})",
            scene.stable_dt_estimate
        ));
    } else {
        lines.push("stability: bending is implicit, no step limit from it".into());
    }
    lines.push(format!("output: {}", scene.output_directory.display()));
    lines.join("\n")
}

fn check(path: &Path) -> ExitCode {
    let scene = match load(path) {
        Ok(s) => s,
        Err(code) => return code,
    };
    println!("{}", describe(&scene));
    println!("resolved settings:\n{}", scene.settings_ron());
    ExitCode::SUCCESS
}

fn progress_bar(scene: &ResolvedScene) -> ProgressBar {
    let bar = ProgressBar::new(scene.steps);
    if !std::io::stderr().is_terminal() {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    let style =
        ProgressStyle::with_template("{bar:30} {pos}/{len} steps  {msg}  {per_sec}  ETA {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style);
    bar
}

fn print_summary(scene: &ResolvedScene, summary: &RunSummary, out: &Path) {
    println!(
        "done: {} steps, t = {:.4}{} in {:.2} s",
        summary.steps,
        summary.time,
        scene
            .period
            .map(|p| format!(" ({:.3} periods)", summary.time / p))
            .unwrap_or_default(),
        summary.wall.as_secs_f64()
    );
    for (i, speed) in summary.speeds_over_fl.iter().enumerate() {
        if let Some(v) = speed {
            println!("worm {i}: V/(f L) over the last period = {v:.5}");
        }
    }
    println!(
        "constraints: max |g_j|/dL = {:.3e}; {:.2} iterations and {:.2} mobility solves per step",
        summary.max_residual_over_dl, summary.mean_iterations, summary.mean_mobility_solves
    );
    if summary.retried_steps > 0 {
        println!(
            "{} steps did not converge at the full dt and were retried in substeps (see the \
             substeps column of steps/)",
            summary.retried_steps
        );
    }
    println!("output: {}", out.display());
}

fn run(path: &Path, out: Option<PathBuf>, threads: Option<usize>, overwrite: bool) -> ExitCode {
    let scene = match load(path) {
        Ok(s) => s,
        Err(code) => return code,
    };
    if let Some(n) = threads {
        if n == 0 {
            eprintln!("error: --threads = 0: must be at least 1");
            return ExitCode::from(BAD_INPUT);
        }
        if let Err(e) = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
        {
            eprintln!("error: --threads = {n}: {e}");
            return ExitCode::from(BAD_INPUT);
        }
    }
    let out = out.unwrap_or_else(|| scene.output_directory.clone());
    let failed = |e: RunError| {
        eprintln!("error: {e}");
        ExitCode::from(if e.is_bad_input() {
            BAD_INPUT
        } else {
            RUN_FAILED
        })
    };
    if let Err(e) = prepare_output(&out, overwrite) {
        return failed(e);
    }
    let mut simulation = match Simulation::new(&scene) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(BAD_INPUT);
        }
    };
    if let Err(e) = simulation.attach_output(&out, &scene) {
        return failed(RunError::Output(e));
    }
    let bar = progress_bar(&scene);
    let period = scene.period;
    let result = run_to_end(&scene, &mut simulation, |sim| {
        let clock = sim.clock();
        bar.set_position(clock.step);
        if clock.step % 50 == 0 {
            bar.set_message(match period {
                Some(p) => format!("{:.3} periods", clock.time / p),
                None => format!("t = {:.4}", clock.time),
            });
        }
    });
    bar.finish_and_clear();
    match result {
        Ok(summary) => {
            print_summary(&scene, &summary, &out);
            ExitCode::SUCCESS
        }
        Err(e) => {
            let code = failed(e);
            eprintln!("output up to the failure is in {}", out.display());
            code
        }
    }
}
