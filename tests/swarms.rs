//! Swarms (`swarms: [..]` in a scene): placement through the real `wormsim check`
//! (good swarms pass and report their count; too many worms, an overlap, a worm longer
//! than the box, a layout without its lattice are errors naming the field, the value and
//! file:line:col, and the random placer gives up instead of hanging), and the resolved
//! members through the library: no two members overlap each other or a pillar, a seed
//! reproduces its swarm, and list variations cycle over the members; a lattice swarm
//! steps at the full dt where the prediction of a step would enter a pillar.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use wormsim::scene::{self, ResolvedScene};

/// The exit code of `wormsim` for bad input.
const BAD_INPUT: i32 = 2;

/// A scene file with one swarm of `count` members in `layout`, optionally `vary`, among a
/// paper-geometry square lattice of `cells` x `cells` pillars (or in `periodic_box`).
fn scene_text(count: usize, layout: &str, vary: &str, pillars_or_box: &str) -> String {
    format!(
        "Scene(\n    swarms: [(\n        count: {count},\n        worm: (beads: 15, bending: WormNumber(11.3),\n            gait: Wave((amplitude_times_length: 8.25, wavelengths_per_body: 0.75))),\n        layout: {layout},\n        seed: 5,\n        vary: ({vary}),\n    )],\n    {pillars_or_box},\n    planar_motion: true,\n    time: (step: StepsPerPeriod(300), duration: Periods(0.01)),\n)\n"
    )
}

fn lattice(cells: usize) -> String {
    format!(
        "pillars: [Lattice(spacing_over_length: 0.47, radius_over_length: 0.177, cells: ({cells}, {cells}))]"
    )
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn scratch(test: &str) -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("swarms")
        .join(test)
}

/// `wormsim check PATH`: exit code and the text of stdout and stderr.
fn check(path: &Path) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_wormsim"))
        .args(["check", &path.display().to_string()])
        .output()
        .expect("wormsim runs");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `check` refuses the file with exit code 2 and one problem at `line` that contains
/// every one of `needles`.
fn refused_at(path: &Path, line: usize, needles: &[&str]) {
    let (code, stdout, stderr) = check(path);
    assert_eq!(
        code,
        Some(BAD_INPUT),
        "stdout:\n{stdout}\nstderr:\n{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    let problems: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(problems.len(), 1, "one problem expected:\n{stderr}");
    let at = format!("error: {}:{line}:", path.display());
    assert!(problems[0].starts_with(&at), "not at {at}: {}", problems[0]);
    for needle in needles {
        assert!(
            problems[0].contains(needle),
            "{needle:?} missing from {}",
            problems[0]
        );
    }
}

fn resolve(text: &str) -> ResolvedScene {
    scene::resolve::resolve(&scene::parse(text, Path::new("<swarm>")).unwrap()).unwrap()
}

/// The smallest gap between beads of different worms and between beads and pillars, in
/// units of contact (a + a' or a + R), by brute force over every pair (nearest image).
fn smallest_gaps(scene: &ResolvedScene) -> (f64, f64) {
    let sep = |a, b| wormsim::geometry::separation(a, b, scene.periodic_box).norm();
    let mut between_worms = f64::INFINITY;
    let mut to_pillars = f64::INFINITY;
    for (w, worm) in scene.worms.iter().enumerate() {
        for y in &worm.positions {
            for other in &scene.worms[..w] {
                for z in &other.positions {
                    let contact = worm.bead_radius + other.bead_radius;
                    between_worms = between_worms.min(sep(*y, *z) / contact);
                }
            }
            for p in &scene.pillars {
                let contact = worm.bead_radius + p.radius;
                to_pillars = to_pillars.min(sep(*y, p.center.into()) / contact);
            }
        }
    }
    (between_worms, to_pillars)
}

/// A channel swarm passes `check`, which reports the count; its members overlap nothing,
/// lie along the channels (every tangent along x or y), and the same seed gives the same
/// swarm while another seed gives another.
#[test]
fn a_channel_swarm_is_placed_without_overlaps() {
    let text = scene_text(24, "Channels", "", &lattice(9));
    let path = write(&scratch("channels"), "channels.ron", &text);
    let (code, stdout, stderr) = check(&path);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(
        stdout.contains("worms: 24 (360 beads); overlaps: none"),
        "{stdout}"
    );
    assert!(
        stdout.contains("swarms[0]: 24 worms (Channels, seed 5)"),
        "{stdout}"
    );

    let scene = resolve(&text);
    assert_eq!(scene.worms.len(), 24);
    let (between_worms, to_pillars) = smallest_gaps(&scene);
    assert!(between_worms >= 1.0, "members overlap: {between_worms}");
    assert!(
        to_pillars >= 1.0,
        "a member is inside a pillar: {to_pillars}"
    );
    for worm in &scene.worms {
        let t = worm.tangents[0];
        assert!(
            t.x.abs().max(t.y.abs()) > 1.0 - 1e-12,
            "not along a channel: {t}"
        );
    }
    let again = resolve(&text);
    assert_eq!(again.worms[23].positions, scene.worms[23].positions);
    let other = resolve(&text.replace("seed: 5", "seed: 6"));
    assert_ne!(other.worms[0].positions, scene.worms[0].positions);
}

/// Random placement in a box without pillars: no overlaps, headings spread over the
/// circle; a listed phase cycles over the members and W draws stay in their range.
#[test]
fn random_placement_and_variations() {
    let text = scene_text(
        40,
        "Random()",
        "phase: List([0.0, 1.0, 2.0]), worm_number: Uniform(10.0, 20.0)",
        "periodic_box: (150.0, 150.0, 12.0)",
    );
    let scene = resolve(&text);
    let (between_worms, _) = smallest_gaps(&scene);
    assert!(between_worms >= 1.0, "members overlap: {between_worms}");
    for (k, worm) in scene.worms.iter().enumerate() {
        let wormsim::components::Gait::Wave { phase, .. } = &worm.gait else {
            panic!("member {k} lost its wave");
        };
        assert_eq!(*phase, (k % 3) as f64, "member {k}");
        let w = worm.worm_number.unwrap();
        assert!((10.0..20.0).contains(&w), "member {k}: W = {w}");
    }
    let headings: Vec<f64> = scene
        .worms
        .iter()
        .map(|w| (-w.tangents[0].y).atan2(-w.tangents[0].x))
        .collect();
    assert!(headings.iter().any(|h| *h > 1.0) && headings.iter().any(|h| *h < -1.0));
}

/// More worms than the channels can hold end to end: refused before any draw, naming
/// swarms[0].count and its value.
#[test]
fn more_worms_than_fit_is_an_error() {
    let path = write(
        &scratch("too_many"),
        "too_many.ron",
        &scene_text(200, "Channels", "", &lattice(9)),
    );
    refused_at(
        &path,
        3,
        &["swarms[0].count = 200", "more worms than fit", "at most"],
    );
}

/// A count the area allows but the pillars do not: the random placer gives up after its
/// bounded number of draws and says so.
#[test]
fn the_random_placer_gives_up_instead_of_hanging() {
    let path = write(
        &scratch("crowded"),
        "crowded.ron",
        &scene_text(60, "Random()", "", &lattice(6)),
    );
    refused_at(
        &path,
        3,
        &["swarms[0].count = 60", "in each of 10000 random placements"],
    );
}

/// A worm longer than the box it is drawn in: the error names worm.beads and the length.
#[test]
fn a_worm_longer_than_the_box_is_an_error() {
    let path = write(
        &scratch("long"),
        "long.ron",
        &scene_text(2, "Random()", "", "periodic_box: (30.0, 200.0, 12.0)"),
    );
    refused_at(
        &path,
        4,
        &[
            "swarms[0].worm.beads = 15",
            "length (N - 1) dL + 2a = 32.8",
            "(30)",
        ],
    );
}

/// A grid whose rows are closer than a bead diameter: the overlap names both members.
#[test]
fn an_overlapping_grid_names_the_pair() {
    let path = write(
        &scratch("grid"),
        "grid.ron",
        &scene_text(
            4,
            "Grid(columns: 1, spacing: (0.0, 1.5), origin: (60.0, 60.0, 0.0))",
            "",
            "periodic_box: (150.0, 150.0, 12.0)",
        ),
    );
    let (code, _, stderr) = check(&path);
    assert_eq!(code, Some(BAD_INPUT), "{stderr}");
    let first = stderr.lines().next().unwrap_or_default();
    assert!(
        first.starts_with(&format!("error: {}:6:", path.display())),
        "{first}"
    );
    for needle in [
        "swarms[0].layout = member 1, bead 0",
        "overlaps bead 0 of worms[0] (swarms[0] member 0)",
    ] {
        assert!(first.contains(needle), "{needle:?} missing from {first}");
    }
}

/// Channels without a lattice, and a list variation with no entries.
#[test]
fn layouts_and_variations_need_what_they_use() {
    let path = write(
        &scratch("no_lattice"),
        "no_lattice.ron",
        &scene_text(3, "Channels", "", "periodic_box: (150.0, 150.0, 12.0)"),
    );
    refused_at(
        &path,
        6,
        &["swarms[0].layout = Channels", "square pillar Lattice"],
    );
    let path = write(
        &scratch("empty_list"),
        "empty_list.ron",
        &scene_text(
            3,
            "Random()",
            "phase: List([])",
            "periodic_box: (150.0, 150.0, 12.0)",
        ),
    );
    refused_at(
        &path,
        8,
        &["swarms[0].vary.phase = List([])", "at least one value"],
    );
}

/// `check` states the pairwise backend's O(P^2) cost with the pair count, and beyond
/// 2000 particles suggests the fast FCM split.
#[test]
fn check_states_the_pairwise_cost_and_suggests_fcm() {
    for (count, advised) in [(100, false), (150, true)] {
        let text = scene_text(count, "Random()", "", "periodic_box: (500.0, 500.0, 12.0)").replace(
            "planar_motion: true,",
            "planar_motion: true, hydrodynamics: Rpy,",
        );
        let path = write(&scratch("pairwise"), &format!("rpy_{count}.ron"), &text);
        let (code, stdout, stderr) = check(&path);
        assert_eq!(code, Some(0), "{stderr}");
        let beads = 15 * count;
        let pairs = format!(
            "P = {beads} particles, {:.3e} pair evaluations",
            (beads * beads) as f64
        );
        assert!(
            stdout.contains("Rpy: sums over every pair, O(P^2)"),
            "{stdout}"
        );
        assert!(stdout.contains(&pairs), "{pairs} missing:\n{stdout}");
        assert_eq!(
            stdout.contains("use Fcm((method: Fast, accuracy: 1e-6))"),
            advised,
            "{stdout}"
        );
    }
}

/// The 10-worm lattice swarm's third step used to be retried in 2 substeps: the
/// extrapolated start carried a bead approaching a pillar 0.05 a into it, where the
/// hydrodynamics stage refuses the iterate. That worm now starts from its last position,
/// and every step of the scene is taken at the full dt.
#[test]
fn a_swarm_whose_prediction_enters_a_pillar_steps_at_the_full_dt() {
    let resolved = common::scene_file("scaling/lattice_10.ron", |_| {});
    let mut simulation = wormsim::Simulation::new(&resolved).expect("scene");
    for step in 1..=resolved.steps {
        simulation.step().expect("step");
        let substeps = simulation.diagnostics().substeps;
        assert_eq!(
            substeps, 1,
            "step {step} was retried in {substeps} substeps"
        );
    }
}

/// Two worms side by side within the barrier's range: their Jacobian model is one
/// (`clusters`), with the barrier and the hydrodynamics between them, so a step takes
/// about as many Broyden iterations as a lone worm's. Modelled apart, as before, the
/// same 15 steps took 13.67 iterations per step; together 5.67.
#[test]
fn worms_in_contact_share_a_jacobian_model() {
    let worm = |y: f64| {
        format!(
            "(beads: 15, bending: WormNumber(11.3),\n gait: Wave((amplitude_times_length: 8.25, wavelengths_per_body: 0.75)),\n placement: (head: (0.0, {y}, 0.0), heading_degrees: 0.0))"
        )
    };
    let text = format!(
        "Scene(\n    worms: [{}, {}],\n    planar_motion: true,\n    hydrodynamics: Rpy,\n    time: (step: StepsPerPeriod(300), duration: Periods(0.05)),\n)\n",
        worm(0.0),
        worm(2.1)
    );
    let resolved = resolve(&text);
    let mut simulation = wormsim::Simulation::new(&resolved).expect("scene");
    let mut iterations = 0;
    for _ in 0..resolved.steps {
        simulation.step().expect("step");
        iterations += simulation.diagnostics().iterations;
    }
    let per_step = iterations as f64 / resolved.steps as f64;
    assert_eq!(resolved.steps, 15);
    assert!(per_step <= 8.0, "{per_step} Broyden iterations per step");
}

/// Thirty worms at twice the scaling scenes' density (600 a^2 each) in the fast FCM box,
/// where pairs press together within the barrier's range: their clusters' residuals lag
/// far behind the rest, and their models are rebuilt at a later iterate
/// (`implicit::LAGGING_FACTOR`). Over these 30 steps the previous solver (models built
/// once per step) took 7.6 iterations per step, 33 at the most (its second step
/// diverged for a while); with the rebuilds 6.23, 14 at the most.
#[test]
fn lagging_clusters_get_their_model_rebuilt() {
    let text = "Scene(\n    periodic_box: (134.16, 134.16, 24.3),\n    swarms: [(\n        count: 30,\n        worm: (beads: 15, bending: WormNumber(11.3),\n            gait: Wave((amplitude_times_length: 8.25, wavelengths_per_body: 0.75))),\n        layout: Random(),\n        seed: 1,\n        vary: (phase: Uniform(0.0, 6.283185307179586)),\n    )],\n    planar_motion: true,\n    hydrodynamics: Fcm((method: Fast, accuracy: 1e-6)),\n    time: (step: StepsPerPeriod(300), duration: Time(0.1)),\n)\n";
    let resolved = resolve(text);
    let mut simulation = wormsim::Simulation::new(&resolved).expect("scene");
    let (mut iterations, mut most, mut rebuilds) = (0, 0, 0);
    for _ in 0..resolved.steps {
        simulation.step().expect("step");
        let diagnostics = simulation.diagnostics();
        iterations += diagnostics.iterations;
        most = most.max(diagnostics.iterations);
        rebuilds += diagnostics.model_rebuilds;
    }
    assert_eq!(resolved.steps, 30);
    let per_step = iterations as f64 / resolved.steps as f64;
    assert!(rebuilds > 0, "no cluster lagged");
    assert!(per_step <= 7.0, "{per_step} Broyden iterations per step");
    assert!(most <= 20, "a step took {most} iterations");
}
