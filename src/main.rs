//! The `wormsim` command line: `run` a scene into Parquet with a progress bar and a
//! closing summary, `resume` a stopped or killed run from its checkpoint, `check` a scene
//! and print its resolved settings (`--set FIELD=VALUE` overrides a field of the scene),
//! `sweep` a scene over combinations of field values. Exit codes: 0 ok (also a resume of a finished run),
//! 1 a failed run, 2 bad input (the scene, the options, an occupied, unwritable or
//! too-small output location, an unusable checkpoint), 130 and 143 a run stopped by
//! SIGINT or SIGTERM (128 + the signal's number) with its checkpoint written, 3 the work is
//! done (the run's data closed on disk) but standard output could not take the result.
//! The codes and the sweep's child processes are this binary's own ([`cli`]).

mod cli;

use clap::{Parser, Subcommand};
use cli::{BAD_INPUT, RUN_FAILED};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use wormsim::render::RenderOptions;
use wormsim::render::movie::MovieOptions;
use wormsim::run::{self, Existing, Run, RunError, RunOutcome, RunSummary, Start, run_to_end};
use wormsim::scene::ResolvedScene;
use wormsim::scene::overrides::{self, Override};
use wormsim::signals::Stop;
use wormsim::{hydrodynamics, memory};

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
        #[arg(long, conflicts_with = "resume")]
        overwrite: bool,
        /// Continue a run already in the output directory from its checkpoint (with the
        /// scene stored there); start afresh if the directory holds none.
        #[arg(long)]
        resume: bool,
        /// Start even if the scene's memory estimate exceeds the available memory.
        #[arg(long)]
        force: bool,
        /// Override a field of the scene, e.g. `worms[0].gait.frequency=2.0` (VALUE is
        /// RON; `worms[0].bending.WormNumber=15.1` writes a variant). Repeatable.
        #[arg(long = "set", value_name = "FIELD=VALUE")]
        set: Vec<String>,
    },
    /// Continue a stopped or killed run from the checkpoint in its output directory.
    Resume {
        /// The run's output directory.
        out: PathBuf,
        /// Worker threads for the heavy stages (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Start even if the scene's memory estimate exceeds the available memory.
        #[arg(long)]
        force: bool,
    },
    /// Run the FCM solver's validation cases (Hasimoto, rotation, pair mobility,
    /// symmetry) and print reference, measured and relative error for each.
    Validate {
        /// All cases at full size (more random positions, the largest box).
        #[arg(long)]
        full: bool,
    },
    /// Validate a scene and print its resolved settings and derived numbers.
    Check {
        /// The scene file (RON).
        scene: PathBuf,
        /// Override a field of the scene (as for `run`). Repeatable.
        #[arg(long = "set", value_name = "FIELD=VALUE")]
        set: Vec<String>,
    },
    /// Run every combination of the values of swept fields (the scene's `sweep` block and
    /// `--set`), each into OUT/<field>=<value>/..; finished variants are skipped, stopped
    /// ones resumed.
    Sweep {
        /// The scene file (RON).
        scene: PathBuf,
        /// A swept field and its values, e.g. `worms[0].bending.WormNumber=11.3,15.1`
        /// (split at top-level commas). Repeatable.
        #[arg(long = "set", value_name = "FIELD=V1,V2,..")]
        set: Vec<String>,
        /// The sweep's root directory (default: the scene's output directory).
        #[arg(long)]
        out: Option<PathBuf>,
        #[command(flatten)]
        runs: RunsArgs,
        #[command(flatten)]
        slurm: SlurmArgs,
    },
    /// Where the classified gait changes along one numeric field (--along FIELD=LOW,HIGH),
    /// for every combination of the swept fields (the scene's sweep block and --set), by
    /// bisection to --tolerance; each probe is a run in ROOT/<field>=<value>/..,
    /// finished probes are reused, and the table goes to ROOT/boundary.parquet.
    Boundary {
        /// The scene file (RON).
        scene: PathBuf,
        /// The field bisected along and its range, e.g.
        /// `pillars[0].spacing_over_length=0.45,0.55`.
        #[arg(long, value_name = "FIELD=LOW,HIGH")]
        along: String,
        /// The width of the final bracket, in the field's units (e.g. 0.005).
        #[arg(long)]
        tolerance: f64,
        /// A swept field and its values, one line per combination (as for `sweep`).
        /// Repeatable.
        #[arg(long = "set", value_name = "FIELD=V1,V2,..")]
        set: Vec<String>,
        /// The root directory (default: the scene's output directory with `_boundary`).
        #[arg(long)]
        out: Option<PathBuf>,
        #[command(flatten)]
        runs: RunsArgs,
        /// Run only line K's probes (0-based, in the order of the table; what each task
        /// of the Slurm array runs).
        #[arg(long)]
        line: Option<usize>,
        #[command(flatten)]
        slurm: SlurmArgs,
    },
    /// What each run of a sweep root (or one run directory) is doing: finished, running,
    /// stopped (resumable), failed (with its error), interrupted or not started; read
    /// from the directories alone.
    Status {
        /// A sweep root or a run directory.
        out: PathBuf,
    },
    /// Per-run speed, heading, lattice locking and efficiency of a run or a sweep root;
    /// printed and written to OUT/analysis.parquet.
    Analyze {
        /// A run directory, or a sweep root with runs in `field=value/` folders below it.
        out: PathBuf,
        /// The free-swimming speed V0/(f L) that V/V0 divides by.
        #[arg(long, conflicts_with = "free_run")]
        free_speed: Option<f64>,
        /// A free swimmer's run directory whose speed is V0.
        #[arg(long)]
        free_run: Option<PathBuf>,
        /// Whole periods at the end of each run to average over (default: the second half).
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
        periods: Option<u32>,
        /// Analyse runs with missing frames or steps, with a warning and the counts in
        /// the table's missing_frames and missing_steps columns, instead of refusing them.
        #[arg(long)]
        allow_gaps: bool,
    },
    /// Draw each run's outline, trajectory and speed (and a sweep's speed plots) as PNG
    /// and SVG, and with --movie an animated GIF of each run.
    Render {
        /// A run directory or a sweep root.
        out: PathBuf,
        /// Also write each run's movie, render/movie.gif.
        #[arg(long)]
        movie: bool,
        /// Movie frames per second.
        #[arg(long, default_value_t = 20, requires = "movie")]
        fps: u32,
        /// Movie frame width and height in pixels (even).
        #[arg(long, default_value_t = 600, requires = "movie")]
        size: u32,
        /// Also write render/movie.mp4 with `ffmpeg` (which must be on the PATH).
        #[arg(long, requires = "movie")]
        mp4: bool,
        /// The worm number W0 at the reference frequency f0: a swept W is also plotted
        /// as f/f0 = W / W0 (render/speed_vs_frequency.png).
        #[arg(long)]
        frequency_reference: Option<f64>,
        /// A root of `wormsim boundary` whose boundary to draw on the phase diagrams
        /// (repeatable: several in one picture, each in its own colour).
        #[arg(long, value_name = "DIR")]
        boundary: Vec<PathBuf>,
    },
}

/// How many child runs `sweep` and `boundary` run at once, and with how many threads.
#[derive(clap::Args, Debug)]
struct RunsArgs {
    /// Runs at once (default: the number of cores, at most the number of runs).
    #[arg(long)]
    jobs: Option<usize>,
    /// Worker threads of each run (default: cores / jobs, at least 1).
    #[arg(long)]
    threads: Option<usize>,
}

/// `wormsim sweep --slurm` (and `boundary --slurm`) and the sbatch options it maps to
/// (see docs/cluster.md).
#[derive(clap::Args, Debug)]
struct SlurmArgs {
    /// Write a Slurm job array (one task per unfinished variant, or boundary line) instead
    /// of running here.
    #[arg(long)]
    slurm: bool,
    /// Submit the array with sbatch and print its job id.
    #[arg(long, requires = "slurm")]
    submit: bool,
    /// sbatch --partition.
    #[arg(long, requires = "slurm")]
    partition: Option<String>,
    /// sbatch --time (e.g. 2:00:00).
    #[arg(long, requires = "slurm")]
    time: Option<String>,
    /// sbatch --cpus-per-task, also each run's --threads (default 1).
    #[arg(long, requires = "slurm")]
    cpus_per_task: Option<usize>,
    /// At most this many tasks at once (sbatch --array=..%K).
    #[arg(long, requires = "slurm")]
    array_limit: Option<usize>,
    /// sbatch --account.
    #[arg(long, requires = "slurm")]
    account: Option<String>,
    /// Seconds before the time limit at which a task checkpoints and requeues itself
    /// (sbatch --signal=B:USR1@S; default 120).
    #[arg(long, requires = "slurm")]
    signal_seconds: Option<u32>,
    /// Another sbatch option, passed through (e.g. --sbatch-arg=--mem=4G). Repeatable.
    #[arg(long = "sbatch-arg", requires = "slurm", allow_hyphen_values = true)]
    sbatch_args: Vec<String>,
}

impl SlurmArgs {
    fn options(self) -> Option<wormsim::slurm::SlurmOptions> {
        self.slurm.then_some(wormsim::slurm::SlurmOptions {
            submit: self.submit,
            partition: self.partition,
            time: self.time,
            cpus_per_task: self.cpus_per_task,
            array_limit: self.array_limit,
            account: self.account,
            signal_seconds: self.signal_seconds,
            extra: self.sbatch_args,
        })
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Check { scene, set } => check(&scene, &set),
        Command::Sweep {
            scene,
            set,
            out,
            runs: RunsArgs { jobs, threads },
            slurm,
        } => ExitCode::from(cli::sweep::sweep(&wormsim::sweep::SweepOptions {
            scene,
            set,
            out,
            jobs,
            threads,
            slurm: slurm.options(),
        })),
        Command::Boundary {
            scene,
            along,
            tolerance,
            set,
            out,
            runs: RunsArgs { jobs, threads },
            line,
            slurm,
        } => ExitCode::from(cli::boundary::boundary(
            &wormsim::boundary::BoundaryOptions {
                scene,
                along,
                tolerance,
                set,
                out,
                jobs,
                threads,
                line,
                slurm: slurm.options(),
            },
        )),
        Command::Status { out } => finish_report(wormsim::status::report(&out)),
        Command::Validate { full } => validate(full),
        Command::Analyze {
            out,
            free_speed,
            free_run,
            periods,
            allow_gaps,
        } => analyze(&out, free_speed, free_run, periods, allow_gaps),
        Command::Render {
            out,
            movie,
            fps,
            size,
            mp4,
            frequency_reference,
            boundary,
        } => render(
            &out,
            &RenderOptions {
                movie: movie.then_some(MovieOptions { fps, size, mp4 }),
                frequency_reference,
                boundaries: boundary,
            },
        ),
        Command::Run {
            scene,
            out,
            threads,
            overwrite,
            resume,
            force,
            set,
        } => {
            let existing = match (overwrite, resume) {
                (true, _) => Existing::Overwrite,
                (_, true) => Existing::Resume,
                _ => Existing::Refuse,
            };
            run_scene(&scene, &set, out, threads, existing, force)
        }
        Command::Resume {
            out,
            threads,
            force,
        } => match thread_count(threads) {
            Ok(threads) => execute(run::resume(&out, force, threads, None), &out),
            Err(code) => code,
        },
    }
}

/// Load a scene with `--set` overrides.
fn load(path: &Path, set: &[String]) -> Result<ResolvedScene, ExitCode> {
    let overrides: Result<Vec<Override>, _> = set.iter().map(|a| Override::parse(a)).collect();
    overrides
        .and_then(|o| overrides::load(path, &o))
        .map_err(|e| {
            wormsim::note!("error: {e}");
            ExitCode::from(BAD_INPUT)
        })
}

/// One worm's derived numbers.
fn describe_worm(w: &wormsim::scene::ResolvedWorm) -> String {
    let worm_number = w
        .worm_number
        .map(|x| format!("{x:.4}"))
        .unwrap_or_else(|| "-".into());
    format!(
        "N = {}, a = {}, dL = {} ({:.3} a), L = {}, K_b = {:.6e}, W = {worm_number}, F_ref = {:.6e}",
        w.beads,
        w.bead_radius,
        w.link_length,
        w.link_length / w.bead_radius,
        w.length,
        w.bending_modulus,
        w.barrier_force
    )
}

/// The derived numbers a user checks before a run.
fn describe(scene: &ResolvedScene) -> String {
    let mut lines = vec![format!(
        "scene {} ({})",
        scene.name,
        scene.source_path.display()
    )];
    lines.push(format!(
        "worms: {} ({} beads); overlaps: none",
        scene.worms.len(),
        scene.bead_count()
    ));
    for (i, w) in scene.worms.iter().enumerate() {
        if w.names.member.is_some() {
            continue;
        }
        lines.push(format!("worm {i}: {}", describe_worm(w)));
    }
    for (s, swarm) in scene.scene.swarms.iter().enumerate() {
        let spec = format!("swarms[{s}].worm");
        let members: Vec<&wormsim::scene::ResolvedWorm> = scene
            .worms
            .iter()
            .filter(|w| w.names.spec == spec)
            .collect();
        let first = members
            .first()
            .map(|w| describe_worm(w))
            .unwrap_or_default();
        lines.push(format!(
            "swarms[{s}]: {} worms ({:?}, seed {}), the first: {first}",
            members.len(),
            swarm.layout,
            swarm.seed
        ));
    }
    if let Some(lattice) = &scene.lattice {
        let length = scene.worms.first().map(|w| w.length);
        let ratio = |x: f64| {
            length
                .map(|l| format!(" ({:.4} L)", x / l))
                .unwrap_or_default()
        };
        lines.push(format!(
            "lattice: {:?}, {} x {} pillars, q = {:.6}{}, R = {:.6}{}",
            lattice.kind,
            lattice.cells[0],
            lattice.cells[1],
            lattice.spacing,
            ratio(lattice.spacing),
            lattice.radius,
            ratio(lattice.radius)
        ));
    }
    if let Some(edges) = scene.periodic_box {
        lines.push(format!(
            "box: {:.6} x {:.6} x {:.6}",
            edges[0], edges[1], edges[2]
        ));
    }
    if !scene.pillars.is_empty() || !scene.spheres.is_empty() {
        lines.push(format!(
            "pillars: {} held; passive spheres: {}",
            scene.pillars.len(),
            scene.spheres.len()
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
    let available = memory::available_memory_bytes()
        .map(|b| format!(" ({} available)", memory::mebibytes(b)))
        .unwrap_or_default();
    lines.push(format!(
        "memory: about {} for the scene's arrays and output buffers{available}",
        memory::mebibytes(memory::estimated_memory_bytes(scene))
    ));
    // The backend (an FCM grid) is only built, for its report, once the estimate says
    // the scene fits.
    match memory::check_memory(scene, false) {
        Err(_) => lines.push("hydrodynamics: not built (the scene does not fit in memory)".into()),
        Ok(()) => match hydrodynamics::build_backend(scene, wormsim::threads::default_threads())
            .map(|mut backend| {
                // The report shows the routes a run takes, held pillars included.
                hydrodynamics::hold_scene_pillars(scene, backend.as_mut());
                backend
            }) {
            Ok(backend) if hydrodynamics::pairwise_cost_note(scene).is_some() => {
                lines.extend(backend.report());
                lines.extend(hydrodynamics::pairwise_cost_note(scene));
            }
            Ok(backend) => lines.extend(backend.report()),
            Err(e) => lines.push(format!("hydrodynamics: {e}")),
        },
    }
    lines.push(format!("output: {}", scene.output_directory.display()));
    lines.join("\n")
}

/// Print a block of text to stdout, returning `success` if it was written (a reader
/// that went away, `wormsim check .. | head`, is not an error) and
/// [`OUTPUT_FAILED`](wormsim::print::OUTPUT_FAILED) with a message if it was not.
fn emit(text: &str, success: ExitCode) -> ExitCode {
    match wormsim::print::stdout_line(text) {
        Ok(()) => success,
        Err(e) => {
            wormsim::note!("error: cannot write to standard output: {e}");
            ExitCode::from(wormsim::print::OUTPUT_FAILED)
        }
    }
}

fn validate(full: bool) -> ExitCode {
    let threads = wormsim::threads::default_threads();
    let pool = match wormsim::threads::WorkerPool::new(threads) {
        Ok(pool) => pool,
        Err(reason) => {
            wormsim::note!("error: {threads} worker threads: {reason}");
            return ExitCode::from(RUN_FAILED);
        }
    };
    let rows = wormsim::validate::run_validation(!full, &pool);
    let code = if rows.iter().all(|r| r.passed()) {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(RUN_FAILED)
    };
    emit(&wormsim::validate::ValidationTable(&rows).to_string(), code)
}

fn analyze(
    out: &Path,
    free_speed: Option<f64>,
    free_run: Option<PathBuf>,
    periods: Option<u32>,
    allow_gaps: bool,
) -> ExitCode {
    use wormsim::analysis::{AnalyzeOptions, FreeSpeed};
    let free_speed = match (free_speed, free_run) {
        (Some(v0), _) if !(v0.is_finite() && v0 > 0.0) => {
            wormsim::note!("error: --free-speed = {v0}: must be a positive number (V0/(f L))");
            return ExitCode::from(BAD_INPUT);
        }
        (Some(v0), _) => Some(FreeSpeed::Given(v0)),
        (None, run) => run.map(FreeSpeed::Run),
    };
    let options = AnalyzeOptions {
        free_speed,
        periods,
        allow_gaps,
    };
    let printed = wormsim::analysis::analyze_and_write(out, &options).map(|printed| {
        printed
            .notes
            .iter()
            .for_each(|note| wormsim::note!("{note}"));
        printed.text
    });
    finish_report(printed)
}

/// Print an analysis command's text, or its error with exit code 2.
fn finish_report(result: Result<String, impl std::fmt::Display>) -> ExitCode {
    match result {
        Ok(text) => emit(&text, ExitCode::SUCCESS),
        Err(e) => {
            wormsim::note!("error: {e}");
            ExitCode::from(BAD_INPUT)
        }
    }
}

/// `wormsim render`, with a progress bar over the movie frames on a terminal.
fn render(out: &Path, options: &RenderOptions) -> ExitCode {
    let bar = ProgressBar::new(0);
    if !std::io::stderr().is_terminal() {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    let style =
        ProgressStyle::with_template("{bar:30} {pos}/{len} movie frames  {per_sec}  ETA {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style);
    let mut progress = |done: u64, total: u64| {
        if done == 1 {
            bar.reset();
        }
        bar.set_length(total);
        bar.set_position(done);
    };
    let result = wormsim::render::render(out, options, &mut progress);
    bar.finish_and_clear();
    finish_report(result.map(|written| written.join("\n")))
}

fn check(path: &Path, set: &[String]) -> ExitCode {
    let scene = match load(path, set) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let code = match memory::check_memory(&scene, false) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            wormsim::note!("error: {e}");
            ExitCode::from(BAD_INPUT)
        }
    };
    let text = format!(
        "{}\nresolved settings:\n{}",
        describe(&scene),
        scene.settings_ron()
    );
    emit(&text, code)
}

fn progress_bar(scene: &ResolvedScene, position: u64) -> ProgressBar {
    let bar = ProgressBar::new(scene.steps);
    if !std::io::stderr().is_terminal() {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    let style =
        ProgressStyle::with_template("{bar:30} {pos}/{len} steps  {msg}  {per_sec}  ETA {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style);
    bar.set_position(position);
    // A resumed run starts part-way: estimate the rate from the steps taken from here.
    bar.reset_eta();
    bar
}

/// The closing summary of a finished run, as printed.
fn summary_text(scene: &ResolvedScene, summary: &RunSummary, out: &Path) -> String {
    let mut lines = vec![format!(
        "done: {} steps, t = {:.4}{} in {:.2} s",
        summary.steps,
        summary.time,
        scene
            .period
            .map(|p| format!(" ({:.3} periods)", summary.time / p))
            .unwrap_or_default(),
        summary.wall.as_secs_f64()
    )];
    lines.extend(summary.speed_lines());
    lines.push(format!(
        "constraints: max |g_j|/dL = {:.3e}; {:.2} iterations and {:.2} mobility solves per step",
        summary.max_residual_over_dl, summary.mean_iterations, summary.mean_mobility_solves
    ));
    if summary.retried_steps > 0 {
        lines.push(format!(
            "{} steps did not converge at the full dt and were retried in substeps (see the \
             substeps column of steps/)",
            summary.retried_steps
        ));
    }
    if let Some(peak) = memory::peak_resident_bytes() {
        lines.push(format!("memory: peak resident {}", memory::mebibytes(peak)));
    }
    lines.push(format!("output: {}", out.display()));
    lines.join("\n")
}

/// The worker-thread count `--threads` asks for (one per core if it names none), checked.
fn thread_count(threads: Option<usize>) -> Result<usize, ExitCode> {
    let n = threads.unwrap_or_else(wormsim::threads::default_threads);
    wormsim::threads::check(n).map_err(|reason| {
        wormsim::note!("error: --threads = {n}: {reason}");
        ExitCode::from(BAD_INPUT)
    })
}

fn run_scene(
    path: &Path,
    set: &[String],
    out: Option<PathBuf>,
    threads: Option<usize>,
    existing: Existing,
    force: bool,
) -> ExitCode {
    let scene = match load(path, set) {
        Ok(s) => s,
        Err(code) => return code,
    };
    if !scene.scene.sweep.is_empty() {
        wormsim::note!(
            "note: `wormsim run` ignores the scene's sweep block and runs the scene as \
             written; use `wormsim sweep` to run its variants"
        );
    }
    let threads = match thread_count(threads) {
        Ok(threads) => threads,
        Err(code) => return code,
    };
    let out = out.unwrap_or_else(|| scene.output_directory.clone());
    execute(run::start(scene, &out, existing, force, threads), &out)
}

fn report(e: &RunError) -> ExitCode {
    wormsim::note!("error: {e}");
    ExitCode::from(if e.is_bad_input() {
        BAD_INPUT
    } else {
        RUN_FAILED
    })
}

fn note_resume(run: &Run) {
    let Some(resumed) = &run.resumed else {
        return;
    };
    wormsim::note!(
        "resuming {} at step {} of {}",
        run.directory.display(),
        resumed.step,
        run.scene.steps
    );
    if !resumed.discarded.is_empty() {
        wormsim::note!(
            "removed {} file(s) written after the checkpoint",
            resumed.discarded.len()
        );
    }
    if resumed.scene_file_differs {
        wormsim::note!(
            "note: the scene file differs from the scene this run started with; \
             continuing with the stored scene"
        );
    }
}

/// Step a prepared run to its end and report how it ended.
fn execute(started: Result<Start, RunError>, out: &Path) -> ExitCode {
    let mut run = match started {
        Ok(Start::Ready(run)) => run,
        Ok(Start::Finished(saved)) => {
            let text = format!(
                "{}: the run is finished (step {}, t = {:.4}); nothing to resume",
                out.display(),
                saved.snapshot.step,
                saved.snapshot.time
            );
            return emit(&text, ExitCode::SUCCESS);
        }
        Err(e) => return report(&e),
    };
    note_resume(&run);
    let stop = Stop::on_signals().unwrap_or_else(|e| {
        wormsim::note!("warning: cannot handle SIGINT/SIGTERM ({e}); a signal will not checkpoint");
        Stop::never()
    });
    let bar = progress_bar(&run.scene, run.simulation.clock().step);
    let period = run.scene.period;
    let result = run_to_end(&mut run, stop, |sim| {
        let clock = sim.clock();
        bar.set_position(clock.step);
        if clock.step.is_multiple_of(50) {
            bar.set_message(match period {
                Some(p) => format!("{:.3} periods", clock.time / p),
                None => format!("t = {:.4}", clock.time),
            });
        }
    });
    bar.finish_and_clear();
    match result {
        // The output is closed and the final checkpoint written before this prints.
        Ok(RunOutcome::Finished(summary)) => {
            emit(&summary_text(&run.scene, &summary, out), ExitCode::SUCCESS)
        }
        Ok(RunOutcome::Stopped { signal, step, time }) => {
            wormsim::note!(
                "stopped by {} after step {step} (t = {time:.6}): every part is closed and \
                 the checkpoint written; continue with `wormsim resume {}`",
                signal.name(),
                out.display()
            );
            ExitCode::from(signal.exit_code())
        }
        Err(e) => {
            let code = report(&e);
            if !e.is_bad_input() {
                wormsim::note!("output up to the failure is in {}", out.display());
            }
            code
        }
    }
}
