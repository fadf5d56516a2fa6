//! Helpers shared by the integration tests: scenes from inline RON, runs without output,
//! centre-of-mass bookkeeping, the Python interpreter that reads Parquet back.

#![allow(dead_code)]

pub mod python_env;

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use wormsim::scene::{self, ResolvedScene};
use wormsim::{Simulation, Vec3};

/// Resolve inline scene text (panics with the scene error: the test's own input).
pub fn scene(text: &str) -> ResolvedScene {
    let source = scene::parse(text, Path::new("<test>")).unwrap_or_else(|e| panic!("{e}"));
    scene::resolve::resolve(&source).unwrap_or_else(|e| panic!("{e}"))
}

/// Read a scene of `scenes/`, then let `edit` change it before resolving.
pub fn scene_file(name: &str, edit: impl FnOnce(&mut scene::Scene)) -> ResolvedScene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name);
    let mut source = scene::read(&path).unwrap_or_else(|e| panic!("{e}"));
    edit(&mut source.scene);
    scene::resolve::resolve(&source).unwrap_or_else(|e| panic!("{e}"))
}

/// Centre of mass of worm `w`.
pub fn com(simulation: &Simulation, w: usize) -> Vec3 {
    let ys = &simulation.worm_positions()[w];
    ys.iter().sum::<Vec3>() / ys.len() as f64
}

/// Step to the scene's end, panicking on a failed step.
pub fn run(simulation: &mut Simulation, steps: u64) {
    for _ in 0..steps {
        simulation.step().unwrap_or_else(|e| panic!("{e}"));
    }
}

/// The free swimmer's speed V/(f L) over its last period with `scheme`, its
/// displacement over that period, and the run's worst constraint residual.
pub fn free_swimmer_speed(
    scheme: scene::schema::SchemeSpec,
    steps_per_period: usize,
    periods: f64,
) -> (f64, Vec3, f64) {
    let resolved = scene_file("free_swimmer.ron", |s| {
        s.solver.scheme = scheme;
        s.time.step = scene::schema::StepSpec::StepsPerPeriod(steps_per_period);
        s.time.duration = scene::schema::DurationSpec::Periods(periods);
    });
    let mut simulation = Simulation::new(&resolved).unwrap();
    let window = steps_per_period as u64;
    let mut worst: f64 = 0.0;
    let mut start = com(&simulation, 0);
    for step in 1..=resolved.steps {
        simulation.step().unwrap_or_else(|e| panic!("{e}"));
        worst = worst.max(simulation.diagnostics().max_residual_over_dl);
        if step == resolved.steps - window {
            start = com(&simulation, 0);
        }
    }
    let displacement = com(&simulation, 0) - start;
    (displacement.norm() / 33.0, displacement, worst)
}

/// The Python interpreter with the pinned packages of tests/python/requirements.txt
/// (pyarrow, polars): `$WORMSIM_PYTHON` if set, else the virtual environment
/// `target/py-venv`, made once (see [`python_env`]) and reused while it is complete and
/// its requirements are unchanged. Panics with a one-line reason if it cannot be made.
pub fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("WORMSIM_PYTHON") {
        return PathBuf::from(p);
    }
    let target = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .expect("the target directory holds CARGO_TARGET_TMPDIR");
    let requirements = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/requirements.txt");
    match python_env::ensure(
        &target.join("py-venv"),
        &requirements,
        OsStr::new("python3"),
    ) {
        Ok((interpreter, _)) => interpreter,
        Err(reason) => panic!("{reason}"),
    }
}
