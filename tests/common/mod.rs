//! Helpers shared by the integration tests: scenes from inline RON, runs without output,
//! centre-of-mass bookkeeping, the Python interpreter that reads Parquet back, and the
//! small held-pillar and rigid-sphere cases of the FCM tests.

#![allow(dead_code)]

pub mod python_env;

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use wormsim::arrays::PillarView;
use wormsim::mobility::{Loads, Mobility, Motion};
use wormsim::scene::{self, ResolvedScene};
use wormsim::systems::hydro::pillars::PillarHold;
use wormsim::{Simulation, Vec3};

/// Run the real binary from the crate's folder: its exit code (-1 when killed) and its
/// standard output followed by its standard error.
pub fn wormsim(args: &[&str]) -> (i32, String) {
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_wormsim"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&output.stdout).into_owned()
        + &String::from_utf8_lossy(&output.stderr);
    (output.status.code().unwrap_or(-1), text)
}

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

/// Part of the paper's lattice box, holding `lattice_pillars`.
pub const LATTICE_PART_BOX: [f64; 3] = [46.53, 46.53, 12.14928];

/// Two pillars of the paper's lattice (R = 5.841), spread in Fourier space by FCM.
pub fn lattice_pillars() -> PillarView {
    PillarView::new(
        vec![Vec3::new(15.51, 15.51, 6.0), Vec3::new(31.02, 15.51, 6.0)],
        vec![5.841, 5.841],
    )
}

/// The paper's lattice of 3 x 3 pillars filling `LATTICE_PART_BOX`, one row of them
/// where `lattice_pillars` are: the held block of a lattice (`held_lattice`).
pub fn full_lattice_pillars() -> PillarView {
    let sites =
        (0..9).map(|s| Vec3::new(15.51 * (s / 3) as f64, 15.51 * (s % 3) as f64 + 15.51, 6.0));
    PillarView::new(sites.collect(), vec![5.841; 9])
}

/// A six-bead chain passing between `lattice_pillars` from height `y` (its beads 2.2 a
/// apart, rising 0.3 a each), with forces and torques of every direction: positions,
/// forces, torques.
pub fn chain_between_pillars(y: f64) -> (Vec<Vec3>, Vec<Vec3>, Vec<Vec3>) {
    let positions = (0..6)
        .map(|k| Vec3::new(17.0 + 2.2 * k as f64, y + 0.3 * k as f64, 6.0))
        .collect();
    let forces = (0..6)
        .map(|k| {
            let k = k as f64;
            Vec3::new((0.7 * k).sin(), (1.3 * k).cos(), 0.4 - 0.1 * k)
        })
        .collect();
    let torques = (0..6)
        .map(|k| Vec3::new(0.2, -0.1 * k as f64, 0.3))
        .collect();
    (positions, forces, torques)
}

/// One solve of `chain_between_pillars(y)` (beads of radius 1) by `backend` with
/// `pillars` held: the motion, the backend solves it took, and the hold (its slip and
/// holding loads).
pub fn hold_chain(
    backend: &mut dyn Mobility,
    y: f64,
    pillars: PillarView,
) -> (Motion, usize, PillarHold) {
    let (positions, forces, torques) = chain_between_pillars(y);
    let radii = vec![1.0; positions.len()];
    let loads = Loads {
        positions: &positions,
        radii: &radii,
        forces: &forces,
        torques: &torques,
    };
    let mut hold = PillarHold::new(pillars);
    let mut motion = Motion::default();
    let solves = hold
        .solve(backend, &loads, &mut motion)
        .expect("held solve");
    (motion, solves, hold)
}

/// A six-bead worm between `lattice_pillars` in their box, the seed's full model by the
/// fast split, with `extra` FCM settings (", name: value" pairs).
pub fn worm_between_pillars(extra: &str) -> Simulation {
    let text = format!(
        r#"Scene(
    worms: [(beads: 6, bending: WormNumber(20.0),
             gait: Wave((amplitude_times_length: 8.0, wavelengths_per_body: 0.75)),
             placement: (head: (30.0, 23.3, 6.07), heading_degrees: 180.0))],
    periodic_box: (46.53, 46.53, 12.14928),
    pillars: [
        At(center: (15.51, 15.51, 6.07), radius: 5.841),
        At(center: (31.02, 15.51, 6.07), radius: 5.841),
    ],
    planar_motion: true,
    hydrodynamics: Fcm((method: Fast, stresslets: true{extra})),
    time: (step: StepsPerPeriod(200), duration: Periods(1.0)),
)"#
    );
    Simulation::new(&scene(&text)).expect("simulation builds")
}

/// Three unequal rigid spheres about 0.2 a apart, pushed and twisted, in a periodic box
/// of edge 10, with the FCM settings `fcm` (inside `Fcm((stresslets: true, ...))`) and
/// the time step `step` (RON).
pub fn rigid_spheres(fcm: &str, step: &str) -> ResolvedScene {
    scene(&format!(
        r#"Scene(
    periodic_box: (10.0, 10.0, 10.0),
    worms: [],
    spheres: [
        (center: (3.9, 5.0, 5.0), radius: 1.0, force: (0.3, 0.0, -1.0)),
        (center: (6.1, 5.3, 5.0), radius: 1.2, force: (0.0, 0.5, -1.0)),
        (center: (5.0, 7.2, 5.6), radius: 0.9, torque: (0.0, 0.0, 1.0)),
    ],
    hydrodynamics: Fcm((stresslets: true, {fcm})),
    time: (step: {step}, duration: Time(1.0)),
)"#
    ))
}
