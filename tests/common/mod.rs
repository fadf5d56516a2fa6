//! Helpers shared by the integration tests: scenes from inline RON, runs without output,
//! centre-of-mass bookkeeping, the Python interpreter that reads Parquet back.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;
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

/// The Python interpreter with pyarrow and polars: `$WORMSIM_PYTHON` if set, else a
/// virtual environment made once under `target/py-venv` with the pinned packages of
/// tests/python/requirements.txt.
pub fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("WORMSIM_PYTHON") {
        return PathBuf::from(p);
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let venv = root.join("target/py-venv");
    let interpreter = venv.join("bin/python");
    let ready = Command::new(&interpreter)
        .args(["-c", "import pyarrow, polars"])
        .status()
        .is_ok_and(|s| s.success());
    if !ready {
        let made = Command::new("python3")
            .arg("-m")
            .arg("venv")
            .arg(&venv)
            .status();
        assert!(
            made.is_ok_and(|s| s.success()),
            "python3 -m venv {} failed",
            venv.display()
        );
        let installed = Command::new(&interpreter)
            .args(["-m", "pip", "install", "--quiet", "-r"])
            .arg(root.join("tests/python/requirements.txt"))
            .status();
        assert!(
            installed.is_ok_and(|s| s.success()),
            "installing pyarrow and polars into {} failed (set WORMSIM_PYTHON to an \
             interpreter that has them)",
            venv.display()
        );
    }
    interpreter
}

/// [`python`], with the pinned packages installed again when `import MODULE` fails in
/// the made environment (one made before MODULE was pinned in requirements.txt).
pub fn python_with(module: &str) -> PathBuf {
    let interpreter = python();
    let has_module = || {
        Command::new(&interpreter)
            .args(["-c", &format!("import {module}")])
            .status()
            .is_ok_and(|s| s.success())
    };
    if !has_module() {
        assert!(
            std::env::var_os("WORMSIM_PYTHON").is_none(),
            "WORMSIM_PYTHON = {} has no `{module}` (tests/python/requirements.txt pins it)",
            interpreter.display()
        );
        let installed = Command::new(&interpreter)
            .args(["-m", "pip", "install", "--quiet", "-r"])
            .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/requirements.txt"))
            .status();
        assert!(
            installed.is_ok_and(|s| s.success()) && has_module(),
            "installing `{module}` into {} failed",
            interpreter.display()
        );
    }
    interpreter
}
