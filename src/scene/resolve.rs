//! Semantic validation of a parsed scene and its resolution into dimensional numbers:
//! bending moduli from worm numbers, gaits in 1/length, dt and step counts, initial bead
//! positions and tangents, barrier scales, frame cadence. Every problem found is
//! reported at once, in file order, each naming its field, value and file:line:col. Size
//! limits ([`MAX_BEADS_PER_WORM`], [`MAX_PARTICLES`], [`MAX_STEPS`], [`MAX_ITERATIONS`])
//! are checked before any bead array is built, so an absurd size is an error, not an
//! allocation or a run that cannot finish.

use super::locate::{Position, SourceMap};
use super::overlap::{check_geometry, check_spheres};
use super::overrides::Edits;
use super::schema::*;
use super::swarm::{Surroundings, add_swarms};
use super::{Problem, SceneError, SceneSource};
use crate::Vec3;
use crate::components::{Envelope, Gait};
pub use crate::geometry::separation;
use crate::hydrodynamics::check_grid_plan;
use serde::Serialize;
use std::f64::consts::PI;
use std::path::PathBuf;

/// A worm ready to spawn.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResolvedWorm {
    /// Number of beads N.
    pub beads: usize,
    /// Bead radius a.
    pub bead_radius: f64,
    /// Link length dL.
    pub link_length: f64,
    /// L = N dL.
    pub length: f64,
    /// K_b.
    pub bending_modulus: f64,
    /// W = f eta L^4 / K_b, when the gait has a frequency.
    pub worm_number: Option<f64>,
    /// F_ref = strength K_b / L^2.
    pub barrier_force: f64,
    /// The gait in dimensional form.
    #[serde(skip)]
    pub gait: Gait,
    /// Initial bead centres, head first.
    #[serde(skip)]
    pub positions: Vec<Vec3>,
    /// Initial unit tangents.
    #[serde(skip)]
    pub tangents: Vec<Vec3>,
    /// How problems name the worm and where they point.
    #[serde(skip)]
    pub names: WormNames,
}

/// How a worm is named in problems: listed in `worms`, or a member of a swarm.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WormNames {
    /// The worm as a reader finds it: `worms[3]`, or `worms[12] (swarms[0] member 9)`.
    pub label: String,
    /// The field path of its spec: `worms[3]`, or `swarms[0].worm`.
    pub spec: String,
    /// Where its placement is written: `worms[3].placement`, or `swarms[0].layout`.
    pub placement: String,
    /// Its index in its swarm, if it is a swarm's.
    pub member: Option<usize>,
}

impl WormNames {
    /// The names of `worms[index]`.
    pub fn listed(index: usize) -> Self {
        Self {
            label: format!("worms[{index}]"),
            spec: format!("worms[{index}]"),
            placement: format!("worms[{index}].placement"),
            member: None,
        }
    }

    /// The names of member `member` of `swarms[swarm]`, which is worm `index` of the scene.
    pub fn member(swarm: usize, member: usize, index: usize) -> Self {
        Self {
            label: format!("worms[{index}] (swarms[{swarm}] member {member})"),
            spec: format!("swarms[{swarm}].worm"),
            placement: format!("swarms[{swarm}].layout"),
            member: Some(member),
        }
    }

    /// A bead of this worm as a problem's value: `bead 3 at (x, y, z)`, for a swarm's
    /// member `member 9, bead 3 at (x, y, z)`.
    pub fn bead(&self, n: usize, at: &str) -> String {
        match self.member {
            Some(member) => format!("member {member}, bead {n} at {at}"),
            None => format!("bead {n} at {at}"),
        }
    }
}

/// A pillar ready to spawn.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ResolvedPillar {
    /// Centre.
    pub center: [f64; 3],
    /// Radius R.
    pub radius: f64,
}

/// The pillar lattice, dimensional.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ResolvedLattice {
    /// Square or hexagonal.
    pub kind: LatticeKind,
    /// Centre-to-centre spacing q.
    pub spacing: f64,
    /// Pillar radius R.
    pub radius: f64,
    /// Pillars along x and y.
    pub cells: [usize; 2],
    /// Centre of pillar (0, 0).
    pub origin: [f64; 3],
}

impl ResolvedLattice {
    /// The lattice vectors a1, a2 (in the x-y plane).
    pub fn vectors(&self) -> (Vec3, Vec3) {
        let q = self.spacing;
        match self.kind {
            LatticeKind::Square => (Vec3::new(q, 0.0, 0.0), Vec3::new(0.0, q, 0.0)),
            LatticeKind::Hexagonal => (
                Vec3::new(q, 0.0, 0.0),
                Vec3::new(0.5 * q, 0.5 * 3f64.sqrt() * q, 0.0),
            ),
        }
    }

    /// The point origin + u a1 + v a2.
    pub fn point(&self, u: f64, v: f64) -> Vec3 {
        let (a1, a2) = self.vectors();
        Vec3::from(self.origin) + u * a1 + v * a2
    }

    /// The pillar centres, row by row (j outer, i inner). Hexagonal rows shift back by
    /// a1 every second row so that the pillars fill the rectangular box.
    pub fn centres(&self) -> Vec<Vec3> {
        let [columns, rows] = self.cells;
        (0..rows)
            .flat_map(|j| {
                (0..columns).map(move |i| {
                    let shift = match self.kind {
                        LatticeKind::Square => 0.0,
                        LatticeKind::Hexagonal => (j / 2) as f64,
                    };
                    self.point(i as f64 - shift, j as f64)
                })
            })
            .collect()
    }
}

/// A passive sphere ready to spawn.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ResolvedSphere {
    /// Centre at the start.
    pub center: [f64; 3],
    /// Radius.
    pub radius: f64,
    /// Constant external force.
    pub force: [f64; 3],
    /// Constant external torque.
    pub torque: [f64; 3],
    /// Barrier F_ref against pillars and other spheres.
    pub barrier_force: f64,
}

/// Everything the engine needs, validated and dimensional.
#[derive(Debug, Clone, Serialize)]
pub struct ResolvedScene {
    /// Label for the output metadata.
    pub name: String,
    /// The scene file.
    pub source_path: PathBuf,
    /// The scene text as read.
    #[serde(skip)]
    pub source_text: String,
    /// The scene as parsed (defaults filled in).
    #[serde(skip)]
    pub scene: Scene,
    /// eta.
    pub viscosity: f64,
    /// Box edges, if periodic.
    pub periodic_box: Option<[f64; 3]>,
    /// Worms in output order.
    pub worms: Vec<ResolvedWorm>,
    /// Pillars in output order (a lattice's first, row by row, then single pillars).
    pub pillars: Vec<ResolvedPillar>,
    /// The pillar lattice, if any.
    pub lattice: Option<ResolvedLattice>,
    /// Passive spheres in output order.
    pub spheres: Vec<ResolvedSphere>,
    /// Flow output, if any.
    pub flow: Option<FlowOutputSpec>,
    /// Reference period 1/f (first `Wave` worm), if any worm beats.
    pub period: Option<f64>,
    /// Time step.
    pub dt: f64,
    /// Steps to run.
    pub steps: u64,
    /// A frame every this many steps.
    pub frame_every: u64,
    /// Frames per Parquet part.
    pub frames_per_part: usize,
    /// The run directory (before any `--out` override).
    pub output_directory: PathBuf,
    /// Estimated largest stable dt of the scheme (bending under self-drag).
    pub stable_dt_estimate: f64,
}

impl ResolvedScene {
    /// The resolved numbers as RON, for `wormsim check` and the output metadata.
    pub fn settings_ron(&self) -> String {
        ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default())
            .unwrap_or_else(|e| format!("(unserialisable settings: {e})"))
    }

    /// Total number of beads.
    pub fn bead_count(&self) -> usize {
        self.worms.iter().map(|w| w.beads).sum()
    }
}

/// Collects problems with their source positions.
pub(super) struct Checker<'a> {
    map: SourceMap,
    file: &'a str,
    /// Maps positions in edited text back to the file or a `--set` argument.
    edits: &'a Edits,
    /// Each problem with the position it points at, for reporting in file order.
    problems: Vec<(Option<Position>, Problem)>,
}

/// A number as a user reads it: as written for ordinary magnitudes, in scientific
/// notation (`1e308`, `5e-324`) for huge and tiny ones.
pub(super) struct Number(pub f64);

impl std::fmt::Display for Number {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let magnitude = self.0.abs();
        if self.0.is_finite() && self.0 != 0.0 && !(1e-4..1e15).contains(&magnitude) {
            write!(f, "{:e}", self.0)
        } else {
            write!(f, "{}", self.0)
        }
    }
}

/// Whether `value` is a finite number greater than zero.
fn is_positive(value: f64) -> bool {
    value.is_finite() && value > 0.0
}

impl Checker<'_> {
    pub(super) fn fail(
        &mut self,
        field: &str,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
    ) {
        let position = self.map.find(field);
        let location = match position {
            Some(p) => self.edits.describe(self.file, p),
            None => self.file.to_string(),
        };
        let problem = Problem {
            field: field.to_string(),
            value: value.to_string(),
            reason: reason.into(),
            location,
        };
        self.problems.push((position, problem));
    }

    /// The problems found, in the order they appear in the file.
    fn into_problems(mut self) -> Vec<Problem> {
        self.problems.sort_by_key(|(position, _)| *position);
        self.problems
            .into_iter()
            .map(|(_, problem)| problem)
            .collect()
    }

    /// How many problems have been found so far.
    pub(super) fn problem_count(&self) -> usize {
        self.problems.len()
    }

    /// Require a finite, strictly positive number.
    fn positive(&mut self, field: &str, value: f64) -> bool {
        let ok = is_positive(value);
        if !ok {
            self.fail(
                field,
                Number(value),
                "must be a finite number greater than zero",
            );
        }
        ok
    }

    /// Require a number derived from `field` (`what`, e.g. "dt") to be finite and greater
    /// than zero; returns it if so.
    fn derived(&mut self, field: &str, what: &str, value: f64) -> Option<f64> {
        let ok = is_positive(value);
        if !ok {
            self.fail(
                field,
                format!("{what} = {}", Number(value)),
                "must come out as a finite number greater than zero",
            );
        }
        ok.then_some(value)
    }

    /// Require a finite number.
    pub(super) fn finite(&mut self, field: &str, value: f64) -> bool {
        let ok = value.is_finite();
        if !ok {
            self.fail(field, Number(value), "must be finite");
        }
        ok
    }

    /// Require a whole number of at least `min`.
    pub(super) fn at_least(&mut self, field: &str, value: usize, min: usize) -> bool {
        let ok = value >= min;
        if !ok {
            self.fail(field, value, format!("must be at least {min}"));
        }
        ok
    }

    /// Require a whole number of at most `max`; `why` says what the limit protects.
    fn at_most(&mut self, field: &str, value: usize, max: usize, why: &str) -> bool {
        let ok = value <= max;
        if !ok {
            self.fail(field, value, format!("must be at most {max} ({why})"));
        }
        ok
    }
}

/// Beads in one worm at most: the constraint solve factors a dense 3(N-1) x 3(N-1)
/// initial Jacobian per worm every step, 72 MB and about 10^10 operations at this size.
pub const MAX_BEADS_PER_WORM: usize = 1000;

/// Beads, pillars and spheres in a scene at most: the barrier, the placement checks and
/// the fast FCM split find near pairs through cell lists, but the pairwise backends
/// (`Rpy`, `FcmUnbounded`) cost a pair evaluation per pair of particles per solve.
pub const MAX_PARTICLES: usize = 50_000;

/// Time steps in a run at most (10^9 steps of a millisecond each take eleven days).
pub const MAX_STEPS: u64 = 1_000_000_000;

/// Halvings of a step at most: a step retried as 2^16 = 65536 substeps has failed, and
/// the substep count 2^k must fit its integer.
pub const MAX_HALVINGS: u32 = 16;

/// Broyden iterations per step at most: each one keeps a pair of update vectors, and a
/// step that has not converged after this many will not.
pub const MAX_ITERATIONS: usize = 10_000;

/// Validate a parsed scene and resolve it.
pub fn resolve(source: &SceneSource) -> Result<ResolvedScene, SceneError> {
    let file = source.path.display().to_string();
    let mut check = Checker {
        map: SourceMap::scan(&source.text),
        file: &file,
        edits: &source.edits,
        problems: Vec::new(),
    };
    let scene = &source.scene;
    let viscosity = scene.fluid.viscosity;
    let viscosity_ok = check.positive("fluid.viscosity", viscosity);
    let reference_length = first_worm(scene).map(|w| w.beads as f64 * w.link_length);
    let (pillars, lattice) = resolve_pillars(&mut check, &scene.pillars, reference_length);
    let periodic_box = resolve_box(&mut check, scene, lattice.as_ref());
    let box_ok = check_box(&mut check, periodic_box);
    check_barrier_solver_output(&mut check, scene, periodic_box);

    // The reference frequency: the first worm that beats.
    let frequency = worm_gaits(scene).find_map(|gait| match gait {
        GaitSpec::Wave(wave) => Some(wave.frequency),
        _ => None,
    });
    let period = frequency.map(|f| 1.0 / f).filter(|p| is_positive(*p));

    let lay_out = check_particle_count(&mut check, scene);
    let mut worms: Vec<ResolvedWorm> = scene
        .worms
        .iter()
        .enumerate()
        .filter_map(|(index, spec)| {
            let names = WormNames::listed(index);
            let path = |name: &str| format!("{}.{name}", names.spec);
            let worm = resolve_worm(&mut check, &path, spec, scene, lattice.as_ref(), lay_out)?;
            Some(ResolvedWorm { names, ..worm })
        })
        .collect();
    if box_ok && lay_out && worms.len() == scene.worms.len() {
        let around = Surroundings {
            scene,
            lattice: lattice.as_ref(),
            periodic_box,
            pillars: &pillars,
        };
        add_swarms(&mut check, &around, &mut worms);
    }
    let spheres = resolve_spheres(&mut check, &scene.spheres, &worms);
    let mut scale_ok = true;
    if box_ok && let Some(edges) = periodic_box {
        let smallest_radius = worms
            .iter()
            .map(|w| w.bead_radius)
            .chain(spheres.iter().map(|s| s.radius))
            .chain(pillars.iter().map(|p| p.radius))
            .fold(f64::INFINITY, f64::min);
        scale_ok = check_box_scale(&mut check, edges, smallest_radius);
    }
    if box_ok {
        check_geometry(&mut check, &worms, &pillars, periodic_box);
        check_spheres(&mut check, &spheres, &worms, &pillars, periodic_box);
        // A grid planned for a box its radii cannot span is not planned at all.
        if scale_ok {
            check_fcm_grid(&mut check, scene, periodic_box, &worms, &spheres, &pillars);
        }
    }
    check_flow(&mut check, scene);

    // A beating worm whose frequency failed its check has no period, and the settings
    // counted in periods are not at fault for that.
    let time = if frequency.is_some() && period.is_none() {
        ResolvedTime {
            dt: None,
            steps: 1,
            frame_every: 1,
        }
    } else {
        resolve_time(
            &mut check,
            &scene.time,
            &scene.output.frame_interval,
            period,
        )
    };
    let stable_dt_estimate = stable_dt(&worms, viscosity, scene.solver.scheme);
    if viscosity_ok && let Some(dt) = time.dt {
        check_stability(
            &mut check,
            dt,
            stable_dt_estimate,
            period,
            scene.solver.scheme,
        );
    }

    if !check.problems.is_empty() {
        return Err(SceneError::Invalid(check.into_problems()));
    }
    let name = scene.name.clone().unwrap_or_else(|| {
        source
            .path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scene".into())
    });
    let output_directory = scene
        .output
        .directory
        .as_ref()
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("out").join(&name));
    Ok(ResolvedScene {
        name,
        source_path: source.path.clone(),
        source_text: source.text.clone(),
        scene: scene.clone(),
        viscosity,
        periodic_box,
        worms,
        pillars,
        lattice,
        spheres,
        flow: scene.output.flow.clone(),
        period,
        dt: time.dt.unwrap_or(0.0),
        steps: time.steps,
        frame_every: time.frame_every,
        frames_per_part: scene.output.frames_per_part,
        output_directory,
        stable_dt_estimate,
    })
}

/// The FCM grid the settings imply for this box and these radii (the fast split's
/// Sigma, cutoff and resolution; explicit cells), once the settings themselves are valid.
fn check_fcm_grid(
    check: &mut Checker<'_>,
    scene: &Scene,
    periodic_box: Option<[f64; 3]>,
    worms: &[ResolvedWorm],
    spheres: &[ResolvedSphere],
    pillars: &[ResolvedPillar],
) {
    let (HydrodynamicsSpec::Fcm(settings), Some(edges)) = (&scene.hydrodynamics, periodic_box)
    else {
        return;
    };
    let radii: Vec<f64> = worms
        .iter()
        .flat_map(|w| std::iter::repeat_n(w.bead_radius, w.beads))
        .chain(spheres.iter().map(|s| s.radius))
        .chain(pillars.iter().map(|p| p.radius))
        .collect();
    let a_min = radii.iter().copied().fold(f64::INFINITY, f64::min);
    // Judge the grid only with every particle resolved (a rejected worm has no radius).
    let all_resolved = worms.len() == declared_worms(scene) && spheres.len() == scene.spheres.len();
    if all_resolved
        && settings.validate().is_ok()
        && a_min.is_finite()
        && let Err(e) = check_grid_plan(settings, edges, &radii)
    {
        check.fail(
            &format!("hydrodynamics.{}", e.field()),
            e.value(),
            e.to_string(),
        );
    }
}

/// Box edges must be positive; returns whether the box (or its absence) is usable.
fn check_box(check: &mut Checker<'_>, periodic_box: Option<[f64; 3]>) -> bool {
    let mut ok = true;
    if let Some(edges) = periodic_box {
        for (axis, edge) in edges.iter().enumerate() {
            ok &= check.positive(&format!("periodic_box[{axis}]"), *edge);
        }
    }
    ok
}

/// Box edges over the smallest particle radius at most: a grid resolving the particles
/// across a wider box has more cells per axis than its integers can count.
pub const MAX_BOX_OVER_RADIUS: f64 = 1e6;

/// Refuse box edges more than [`MAX_BOX_OVER_RADIUS`] times the smallest radius; whether
/// every edge is within it.
fn check_box_scale(check: &mut Checker<'_>, edges: [f64; 3], smallest_radius: f64) -> bool {
    let mut ok = true;
    for (axis, edge) in edges.iter().enumerate() {
        if edge / smallest_radius > MAX_BOX_OVER_RADIUS {
            ok = false;
            check.fail(
                &format!("periodic_box[{axis}]"),
                Number(*edge),
                format!(
                    "must be at most {MAX_BOX_OVER_RADIUS:e} times the smallest particle \
                     radius ({})",
                    Number(smallest_radius)
                ),
            );
        }
    }
    ok
}

/// The periodic box: the scene's, or the one its lattice defines (which a box given
/// as well must equal).
fn resolve_box(
    check: &mut Checker<'_>,
    scene: &Scene,
    lattice: Option<&ResolvedLattice>,
) -> Option<[f64; 3]> {
    let Some((index, spec)) = scene
        .pillars
        .iter()
        .enumerate()
        .find(|(_, p)| matches!(p, PillarSpec::Lattice { .. }))
    else {
        return scene.periodic_box;
    };
    let derived = lattice_box(check, index, spec, lattice?)?;
    if let Some(given) = scene.periodic_box {
        let tolerance = 1e-9 * derived.iter().fold(0.0f64, |m, e| m.max(e.abs()));
        if given
            .iter()
            .zip(&derived)
            .any(|(g, d)| (g - d).abs() > tolerance)
        {
            check.fail(
                "periodic_box",
                format!("{given:?}"),
                format!(
                    "pillars[{index}] is a lattice, which defines the box ({}, {}, {}); leave \
                     periodic_box out",
                    Number(derived[0]),
                    Number(derived[1]),
                    Number((derived[2] * 1e9).round() / 1e9)
                ),
            );
        }
    }
    Some(derived)
}

/// Flow output needs the FCM grid and a positive cadence.
fn check_flow(check: &mut Checker<'_>, scene: &Scene) {
    let Some(flow) = &scene.output.flow else {
        return;
    };
    if !matches!(scene.hydrodynamics, HydrodynamicsSpec::Fcm(_)) {
        check.fail(
            "output.flow",
            "Some(..)",
            "the flow field is the FCM grid's velocity: it needs hydrodynamics: Fcm(..)",
        );
    }
    check.at_least("output.flow.every_frames", flow.every_frames, 1);
    if let FlowRegionSpec::PlaneZ(z) = flow.region {
        check.finite("output.flow.region", z);
    }
}

/// Validate the passive spheres; F_ref defaults to the largest of the worms'.
fn resolve_spheres(
    check: &mut Checker<'_>,
    specs: &[SphereSpec],
    worms: &[ResolvedWorm],
) -> Vec<ResolvedSphere> {
    let largest_worm_force = worms.iter().map(|w| w.barrier_force).fold(0.0, f64::max);
    let mut spheres = Vec::new();
    for (index, spec) in specs.iter().enumerate() {
        let field = |name: &str| format!("spheres[{index}].{name}");
        let mut ok = check.positive(&field("radius"), spec.radius);
        for (name, vector) in [
            ("center", spec.center),
            ("force", spec.force),
            ("torque", spec.torque),
        ] {
            for (axis, c) in vector.iter().enumerate() {
                ok &= check.finite(&field(&format!("{name}[{axis}]")), *c);
            }
        }
        let barrier_force = match spec.barrier_force {
            Some(force) => {
                ok &= check.positive(&field("barrier_force"), force);
                force
            }
            None => largest_worm_force,
        };
        if ok {
            spheres.push(ResolvedSphere {
                center: spec.center,
                radius: spec.radius,
                force: spec.force,
                torque: spec.torque,
                barrier_force,
            });
        }
    }
    spheres
}

/// The scalar settings outside the worms, pillars and time.
fn check_barrier_solver_output(
    check: &mut Checker<'_>,
    scene: &Scene,
    periodic_box: Option<[f64; 3]>,
) {
    check.positive("barrier.strength", scene.barrier.strength);
    let range = scene.barrier.range;
    if !(range.is_finite() && range > 1.0) {
        check.fail(
            "barrier.range",
            Number(range),
            "must be a finite number greater than 1 (R_ref = range (a_n + a_m) lies beyond contact)",
        );
    }
    check.positive("solver.tolerance", scene.solver.tolerance);
    check.positive(
        "solver.kinematic_tolerance",
        scene.solver.kinematic_tolerance,
    );
    if let Some(steps) = scene.solver.broyden.jacobian_reuse_steps {
        check.at_least("solver.broyden.jacobian_reuse_steps", steps, 1);
    }
    if let HydrodynamicsSpec::Fcm(settings) = &scene.hydrodynamics {
        if periodic_box.is_none() {
            check.fail(
                "hydrodynamics",
                "Fcm",
                "FCM solves in a triply periodic box: give periodic_box: (Lx, Ly, Lz) or a \
                 pillar Lattice, or use FcmUnbounded or Rpy for unbounded fluid",
            );
        }
        if let Err(e) = settings.validate() {
            check.fail(
                &format!("hydrodynamics.{}", e.field()),
                e.value(),
                e.to_string(),
            );
        }
    }
    if check.at_least("solver.max_iterations", scene.solver.max_iterations, 1) {
        check.at_most(
            "solver.max_iterations",
            scene.solver.max_iterations,
            MAX_ITERATIONS,
            "Broyden keeps every update of a step; a step this far from converging has failed",
        );
    }
    if scene.solver.max_halvings > MAX_HALVINGS {
        check.fail(
            "solver.max_halvings",
            scene.solver.max_halvings,
            format!(
                "must be at most {MAX_HALVINGS} (a step is retried as up to 2^k substeps; \
                 2^{MAX_HALVINGS} = {} substeps)",
                1u32 << MAX_HALVINGS
            ),
        );
    }
    check.at_least("output.frames_per_part", scene.output.frames_per_part, 1);
    if scene.worms.is_empty() && scene.swarms.is_empty() && scene.spheres.is_empty() {
        check.fail(
            "worms",
            "[]",
            "a scene needs at least one worm, swarm or passive sphere",
        );
    }
    // Names and directories reach paths, logs and the Slurm script: no control
    // characters (a newline there would start a new script line).
    for (field, value) in [
        ("name", scene.name.as_deref()),
        ("output.directory", scene.output.directory.as_deref()),
    ] {
        if let Some(value) = value.filter(|v| v.chars().any(char::is_control)) {
            check.fail(
                field,
                format!("{value:?}"),
                "must not contain control characters (newlines, tabs, escapes): it goes \
                 into paths, logs and scripts",
            );
        }
    }
    match &scene.output.directory {
        Some(directory) if directory.trim().is_empty() => check.fail(
            "output.directory",
            format!("{directory:?}"),
            "must name a directory; leave it out to write to out/<name>",
        ),
        Some(_) => {}
        None => {
            if let Some(name) = &scene.name
                && !is_plain_directory_name(name)
            {
                check.fail(
                    "name",
                    format!("{name:?}"),
                    "without output.directory the run is written to out/<name>, so the name \
                     must be a plain directory name (not empty, no `/` or `\\`, not `.` or \
                     `..`); rename the scene or set output.directory",
                );
            }
        }
    }
}

/// Whether `name` is one ordinary path component.
fn is_plain_directory_name(name: &str) -> bool {
    !name.trim().is_empty() && !name.contains(['/', '\\', '\0']) && name != "." && name != ".."
}

/// Check the scene's size before any bead array is built; returns whether the worms may
/// be laid out. Worms over [`MAX_BEADS_PER_WORM`] are reported (and skipped) on their own.
fn check_particle_count(check: &mut Checker<'_>, scene: &Scene) -> bool {
    let beads = scene
        .worms
        .iter()
        .map(|w| w.beads)
        .filter(|&n| n <= MAX_BEADS_PER_WORM)
        .chain(
            scene
                .swarms
                .iter()
                .filter(|s| s.worm.beads <= MAX_BEADS_PER_WORM)
                .map(|s| s.count.saturating_mul(s.worm.beads)),
        )
        .fold(0usize, usize::saturating_add);
    let pillars = scene
        .pillars
        .iter()
        .map(|p| match p {
            PillarSpec::At { .. } => 1,
            PillarSpec::Lattice { cells, .. } => cells[0].saturating_mul(cells[1]),
        })
        .fold(0usize, usize::saturating_add)
        .saturating_add(scene.spheres.len());
    let total = beads.saturating_add(pillars);
    if total <= MAX_PARTICLES {
        return true;
    }
    check.fail(
        "worms",
        format!("{beads} beads and {pillars} pillars and spheres"),
        format!("a scene may hold at most {MAX_PARTICLES} beads, pillars and spheres together"),
    );
    false
}

/// The resolved time step, step count and frame cadence.
struct ResolvedTime {
    /// dt, when the step and its period are valid.
    dt: Option<f64>,
    steps: u64,
    frame_every: u64,
}

/// dt from the step (and the period), the step count from the duration, and the frame
/// cadence.
fn resolve_time(
    check: &mut Checker<'_>,
    time: &TimeSpec,
    frame_interval: &Option<FrameIntervalSpec>,
    period: Option<f64>,
) -> ResolvedTime {
    let frame_interval = frame_interval.clone().unwrap_or(match period {
        Some(_) => FrameIntervalSpec::PerPeriod(20),
        None => FrameIntervalSpec::Steps(100),
    });
    let dt = match time.step {
        StepSpec::Dt(dt) => check.positive("time.step", dt).then_some(dt),
        StepSpec::StepsPerPeriod(n) => {
            if !check.at_least("time.step", n, 1) {
                None
            } else if let Some(period) = period {
                check.derived("time.step", "dt", period / n as f64)
            } else {
                check.fail(
                    "time.step",
                    format!("StepsPerPeriod({n})"),
                    "a period needs a worm with a Wave gait; give Dt(..) instead",
                );
                None
            }
        }
    };
    let duration = match time.duration {
        DurationSpec::Time(t) => check.positive("time.duration", t).then_some(t),
        DurationSpec::Periods(p) => {
            if !check.positive("time.duration", p) {
                None
            } else if let Some(period) = period {
                check.derived("time.duration", "the duration", p * period)
            } else {
                check.fail(
                    "time.duration",
                    format!("Periods({})", Number(p)),
                    "a period needs a worm with a Wave gait; give Time(..) instead",
                );
                None
            }
        }
    };
    let steps = match (dt, duration) {
        (Some(dt), Some(duration)) => {
            let steps = (duration / dt).round().max(1.0);
            if steps > MAX_STEPS as f64 {
                check.fail(
                    "time.duration",
                    format!("{} over dt = {dt:e} is {steps:.3e} steps", Number(duration)),
                    format!(
                        "a run may take at most {MAX_STEPS:.0e} steps; shorten the duration \
                         or lengthen the step"
                    ),
                );
            }
            steps as u64
        }
        _ => 1,
    };
    let frame_every = match frame_interval {
        FrameIntervalSpec::Steps(n) => {
            check.at_least("output.frame_interval", n, 1);
            n.max(1) as u64
        }
        FrameIntervalSpec::PerPeriod(n) => {
            check.at_least("output.frame_interval", n, 1);
            match (period, dt) {
                (Some(period), Some(dt)) => ((period / dt / n.max(1) as f64).round() as u64).max(1),
                (None, _) => {
                    check.fail(
                        "output.frame_interval",
                        format!("PerPeriod({n})"),
                        "a period needs a worm with a Wave gait; give Steps(..) instead",
                    );
                    1
                }
                _ => 1,
            }
        }
    };
    ResolvedTime {
        dt,
        steps,
        frame_every,
    }
}

/// Reject a dt that the explicit scheme cannot be stable with, and say what would do.
fn check_stability(
    check: &mut Checker<'_>,
    dt: f64,
    stable_dt_estimate: f64,
    period: Option<f64>,
    scheme: SchemeSpec,
) {
    if dt <= UNSTABLE_FACTOR * stable_dt_estimate {
        return;
    }
    let advice = match period {
        Some(period) => format!(
            "at least {} steps per period",
            (period / stable_dt_estimate).ceil()
        ),
        None => format!("dt <= {stable_dt_estimate:.3e}"),
    };
    check.fail(
        "time.step",
        format!("dt = {dt:.3e}"),
        format!(
            "the {scheme:?} scheme with explicit bending is unstable beyond dt ~ \
             {stable_dt_estimate:.3e} (estimated from the stiffest bending mode under \
             self-drag); use {advice}"
        ),
    );
}

/// dt beyond this multiple of the estimate is rejected as certainly unstable. Measured on
/// the free swimmer (W = 22.6, N = 15, Rpy, Ab2): stable at 1.05x the estimate (4000
/// steps per period), unstable at 1.39x (3000 steps per period).
const UNSTABLE_FACTOR: f64 = 1.5;

/// Largest stable dt of the explicit schemes, estimated from the stiffest bending mode
/// of each worm under self-drag: the zig-zag mode relaxes at a rate of about
/// rate = 16 K_b / (6 pi eta a dL^3) (the fourth difference of the beam equation at
/// wavenumber pi/dL). On the negative real axis Adams-Bashforth 2 is stable for
/// dt * rate < 1 and Euler for dt * rate < 2.
pub fn stable_dt(worms: &[ResolvedWorm], viscosity: f64, scheme: SchemeSpec) -> f64 {
    let stability_interval = match scheme {
        SchemeSpec::Euler => 2.0,
        SchemeSpec::Ab2 => 1.0,
        // Bending is implicit: no step limit from it.
        SchemeSpec::Bdf2 => return f64::INFINITY,
    };
    worms
        .iter()
        .map(|w| {
            let rate = STIFF_MODE_FACTOR * w.bending_modulus
                / (6.0 * PI * viscosity * w.bead_radius * w.link_length.powi(3));
            stability_interval / rate
        })
        .fold(f64::INFINITY, f64::min)
}

/// Prefactor of the stiff-mode rate (see [`stable_dt`]).
const STIFF_MODE_FACTOR: f64 = 16.0;

/// Validate one worm and, when it is valid and `lay_out` allows (the scene is within
/// its particle limit), build it with its initial shape.
pub(super) fn resolve_worm(
    check: &mut Checker<'_>,
    field: &dyn Fn(&str) -> String,
    spec: &WormSpec,
    scene: &Scene,
    lattice: Option<&ResolvedLattice>,
    lay_out: bool,
) -> Option<ResolvedWorm> {
    let before = check.problems.len();
    if check.at_least(&field("beads"), spec.beads, 2) {
        check.at_most(
            &field("beads"),
            spec.beads,
            MAX_BEADS_PER_WORM,
            "the constraint solve factors a dense Jacobian of 3(N-1) rows per worm every step",
        );
    }
    let radius_ok = check.positive(&field("bead_radius"), spec.bead_radius);
    if check.positive(&field("link_length"), spec.link_length)
        && radius_ok
        && spec.link_length < 2.0 * spec.bead_radius
    {
        check.fail(
            &field("link_length"),
            Number(spec.link_length),
            format!(
                "links must be at least 2a = {} so neighbouring beads do not overlap",
                Number(2.0 * spec.bead_radius)
            ),
        );
    }
    let length = spec.beads as f64 * spec.link_length;
    let gait = match &spec.gait {
        GaitSpec::Passive => Gait::Passive,
        GaitSpec::Static { curvature } => {
            check.finite(&field("gait.curvature"), *curvature);
            Gait::Static {
                curvature: *curvature,
            }
        }
        GaitSpec::Wave(wave) => {
            check.finite(
                &field("gait.amplitude_times_length"),
                wave.amplitude_times_length,
            );
            check.finite(
                &field("gait.wavelengths_per_body"),
                wave.wavelengths_per_body,
            );
            if check.positive(&field("gait.frequency"), wave.frequency) {
                check.derived(
                    &field("gait.frequency"),
                    "the period 1/f",
                    1.0 / wave.frequency,
                );
            }
            check.finite(&field("gait.phase"), wave.phase);
            Gait::Wave {
                amplitude: wave.amplitude_times_length / length,
                wavenumber: 2.0 * PI * wave.wavelengths_per_body / length,
                frequency: wave.frequency,
                phase: wave.phase,
                envelope: match wave.envelope {
                    EnvelopeSpec::HeadToTail => Envelope::HeadToTail,
                    EnvelopeSpec::Constant => Envelope::Constant,
                },
            }
        }
    };
    let viscosity = scene.fluid.viscosity;
    let (bending_modulus, worm_number) = match spec.bending {
        BendingSpec::Modulus(kb) => {
            check.positive(&field("bending"), kb);
            (
                kb,
                gait.frequency()
                    .map(|f| f * viscosity * length.powi(4) / kb),
            )
        }
        BendingSpec::WormNumber(w) => {
            if check.positive(&field("bending"), w) {
                match gait.frequency() {
                    Some(f) => (f * viscosity * length.powi(4) / w, Some(w)),
                    None => {
                        check.fail(
                            &field("bending"),
                            format!("WormNumber({})", Number(w)),
                            "W = f eta L^4 / K_b needs a Wave gait for f; give Modulus(..)",
                        );
                        (1.0, None)
                    }
                }
            } else {
                (1.0, None)
            }
        }
    };
    let placement = &spec.placement;
    for (axis, c) in placement.head.iter().enumerate() {
        check.finite(&field(&format!("placement.head[{axis}]")), *c);
    }
    check.finite(
        &field("placement.heading_degrees"),
        placement.heading_degrees,
    );
    let curvature = match placement.shape {
        ShapeSpec::Straight => 0.0,
        ShapeSpec::Arc { curvature } => {
            if check.finite(&field("placement.shape.curvature"), curvature)
                && (curvature * spec.link_length).abs() >= 1.0
            {
                check.fail(
                    &field("placement.shape.curvature"),
                    Number(curvature),
                    format!(
                        "|curvature| dL must be below 1 (the links would fold); here {}",
                        (curvature * spec.link_length).abs()
                    ),
                );
            }
            curvature
        }
    };
    let barrier_force = scene.barrier.strength * bending_modulus / (length * length);
    if check.problems.len() == before && is_positive(scene.fluid.viscosity) {
        check_derived(check, field, bending_modulus, barrier_force);
    }
    let centre = placement.lattice_position.and_then(|[u, v]| {
        let field = field("placement.lattice_position");
        if !(u.is_finite() && v.is_finite()) {
            check.fail(&field, format!("({u}, {v})"), "must be finite");
            return None;
        }
        if placement.head != [0.0; 3] {
            check.fail(
                &field,
                format!("({u}, {v})"),
                "give placement.head or placement.lattice_position, not both",
            );
        }
        match lattice {
            Some(lattice) => Some(lattice.point(u, v)),
            None => {
                check.fail(
                    &field,
                    format!("({u}, {v})"),
                    "needs a Lattice(..) in pillars to place the worm in",
                );
                None
            }
        }
    });
    if check.problems.len() > before || !lay_out {
        return None;
    }
    let (mut positions, tangents) = initial_shape(
        spec.beads,
        spec.link_length,
        Vec3::from(placement.head),
        placement.heading_degrees.to_radians(),
        curvature,
    );
    if let Some(centre) = centre {
        let shift = centre - positions.iter().sum::<Vec3>() / positions.len() as f64;
        positions.iter_mut().for_each(|y| *y += shift);
    }
    if let Some(n) = positions
        .iter()
        .position(|y| !y.iter().all(|c| c.is_finite()))
    {
        check.fail(
            &field("placement.head"),
            format!("{:?}", placement.head),
            format!("bead {n} of the initial shape lies beyond the range of finite numbers"),
        );
        return None;
    }
    Some(ResolvedWorm {
        beads: spec.beads,
        bead_radius: spec.bead_radius,
        link_length: spec.link_length,
        length,
        bending_modulus,
        worm_number,
        barrier_force,
        gait,
        positions,
        tangents,
        names: WormNames::default(),
    })
}

/// The first worm of the scene: the first listed, else the first swarm's.
fn first_worm(scene: &Scene) -> Option<&WormSpec> {
    scene
        .worms
        .first()
        .or_else(|| scene.swarms.first().map(|s| &s.worm))
}

/// Every gait a worm of the scene may take, in output order of the worms that take them.
fn worm_gaits(scene: &Scene) -> impl Iterator<Item = &GaitSpec> {
    scene
        .worms
        .iter()
        .map(|w| &w.gait)
        .chain(scene.swarms.iter().flat_map(|s| match &s.vary.gait {
            Some(gaits) => gaits.iter().collect::<Vec<_>>(),
            None => vec![&s.worm.gait],
        }))
}

/// Worms listed and in swarms.
fn declared_worms(scene: &Scene) -> usize {
    scene
        .swarms
        .iter()
        .map(|s| s.count)
        .fold(scene.worms.len(), usize::saturating_add)
}

/// The numbers derived from valid inputs can still overflow (a huge L^4, a tiny W).
fn check_derived(
    check: &mut Checker<'_>,
    field: &dyn Fn(&str) -> String,
    bending_modulus: f64,
    barrier_force: f64,
) {
    if !is_positive(bending_modulus) {
        check.fail(
            &field("bending"),
            format!("K_b = {bending_modulus:e}"),
            "the bending modulus this gives must be a finite number greater than zero",
        );
    } else if !barrier_force.is_finite() {
        check.fail(
            "barrier.strength",
            format!("F_ref = {barrier_force:e} for {}", field("bending")),
            "the barrier force scale F_ref = strength K_b / L^2 must be finite",
        );
    }
}

/// Bead centres and tangents of a planar arc of curvature `curvature` (straight at 0)
/// whose head is at `head` and which swims towards `heading` (tangents point tail-wards).
/// Neighbouring tangents turn by asin(curvature dL) so that the discrete curvature
/// (t_j x t_{j+1}) . z / dL equals `curvature`, and positions satisfy g_j = 0 exactly.
pub fn initial_shape(
    beads: usize,
    link_length: f64,
    head: Vec3,
    heading: f64,
    curvature: f64,
) -> (Vec<Vec3>, Vec<Vec3>) {
    let turn = (curvature * link_length).asin();
    let tail_angle = heading + PI;
    let tangents: Vec<Vec3> = (0..beads)
        .map(|n| {
            let angle = tail_angle + turn * n as f64;
            Vec3::new(angle.cos(), angle.sin(), 0.0)
        })
        .collect();
    let mut positions = Vec::with_capacity(beads);
    positions.push(head);
    for n in 1..beads {
        let previous = positions[n - 1];
        positions.push(previous + 0.5 * link_length * (tangents[n - 1] + tangents[n]));
    }
    (positions, tangents)
}

/// The pillars of every group, the lattice (at most one) and the box it defines.
fn resolve_pillars(
    check: &mut Checker<'_>,
    specs: &[PillarSpec],
    reference_length: Option<f64>,
) -> (Vec<ResolvedPillar>, Option<ResolvedLattice>) {
    let mut singles = Vec::new();
    let mut lattice = None;
    for (index, spec) in specs.iter().enumerate() {
        match spec {
            PillarSpec::At { center, radius } => {
                let mut ok = check.positive(&format!("pillars[{index}].radius"), *radius);
                for (axis, c) in center.iter().enumerate() {
                    ok &= check.finite(&format!("pillars[{index}].center[{axis}]"), *c);
                }
                if ok {
                    singles.push(ResolvedPillar {
                        center: *center,
                        radius: *radius,
                    });
                }
            }
            PillarSpec::Lattice { .. } if lattice.is_some() => check.fail(
                &format!("pillars[{index}]"),
                "Lattice(..)",
                "a scene holds at most one lattice (it defines the periodic box)",
            ),
            PillarSpec::Lattice { .. } => {
                lattice = resolve_lattice(check, index, spec, reference_length);
            }
        }
    }
    let mut pillars: Vec<ResolvedPillar> = lattice
        .iter()
        .flat_map(|l| {
            l.centres().into_iter().map(|c| ResolvedPillar {
                center: c.into(),
                radius: l.radius,
            })
        })
        .collect();
    pillars.extend(singles);
    (pillars, lattice)
}

/// A length given directly or as a ratio to a reference: exactly one of the two.
fn length_or_ratio(
    check: &mut Checker<'_>,
    field: &str,
    direct: Option<f64>,
    ratio_field: &str,
    ratio: Option<f64>,
    reference: Option<f64>,
    reference_name: &str,
) -> Option<f64> {
    match (direct, ratio) {
        (Some(value), None) => check.positive(field, value).then_some(value),
        (None, Some(value)) => {
            let reference = reference.filter(|r| is_positive(*r));
            match reference {
                Some(reference) => check
                    .positive(ratio_field, value)
                    .then_some(value * reference),
                None => {
                    check.fail(
                        ratio_field,
                        Number(value),
                        format!("a ratio needs a valid {reference_name}"),
                    );
                    None
                }
            }
        }
        (Some(_), Some(_)) => {
            check.fail(
                ratio_field,
                "both given",
                format!("give {field} or {ratio_field}, not both"),
            );
            None
        }
        (None, None) => {
            check.fail(field, "missing", format!("give {field} or {ratio_field}"));
            None
        }
    }
}

fn resolve_lattice(
    check: &mut Checker<'_>,
    index: usize,
    spec: &PillarSpec,
    reference_length: Option<f64>,
) -> Option<ResolvedLattice> {
    let PillarSpec::Lattice {
        kind,
        spacing,
        spacing_over_length,
        radius,
        radius_over_length,
        cells,
        height: _,
        height_over_radius: _,
        origin,
    } = spec
    else {
        return None;
    };
    let field = |name: &str| format!("pillars[{index}].{name}");
    let worm_length = "worm length L (worms[0].beads * link_length)";
    let q = length_or_ratio(
        check,
        &field("spacing"),
        *spacing,
        &field("spacing_over_length"),
        *spacing_over_length,
        reference_length,
        worm_length,
    );
    let r = length_or_ratio(
        check,
        &field("radius"),
        *radius,
        &field("radius_over_length"),
        *radius_over_length,
        reference_length,
        worm_length,
    );
    let mut ok = q.is_some() && r.is_some();
    for (axis, n) in cells.iter().enumerate() {
        ok &= check.at_least(&field(&format!("cells[{axis}]")), *n, 1);
    }
    if *kind == LatticeKind::Hexagonal && cells[1] % 2 == 1 {
        check.fail(
            &field("cells[1]"),
            cells[1],
            "a hexagonal lattice is periodic only with an even number of rows",
        );
        ok = false;
    }
    for (axis, c) in origin.iter().enumerate() {
        ok &= check.finite(&field(&format!("origin[{axis}]")), *c);
    }
    let (q, r) = (q?, r?);
    if ok && q <= 2.0 * r {
        check.fail(
            &field("spacing"),
            format!("q = {}, R = {}", Number(q), Number(r)),
            "neighbouring pillars overlap: the spacing must exceed 2R",
        );
        ok = false;
    }
    ok.then_some(ResolvedLattice {
        kind: *kind,
        spacing: q,
        radius: r,
        cells: *cells,
        origin: *origin,
    })
}

/// The box a lattice defines: its x and y periods and its height.
fn lattice_box(
    check: &mut Checker<'_>,
    index: usize,
    spec: &PillarSpec,
    lattice: &ResolvedLattice,
) -> Option<[f64; 3]> {
    let PillarSpec::Lattice {
        height,
        height_over_radius,
        ..
    } = spec
    else {
        return None;
    };
    let field = |name: &str| format!("pillars[{index}].{name}");
    let height = match (height, height_over_radius) {
        (None, None) => Some(PAPER_HEIGHT_OVER_RADIUS * lattice.radius),
        (h, ratio) => length_or_ratio(
            check,
            &field("height"),
            *h,
            &field("height_over_radius"),
            *ratio,
            Some(lattice.radius),
            "pillar radius",
        ),
    }?;
    let (a1, a2) = lattice.vectors();
    Some([
        lattice.cells[0] as f64 * a1.x,
        lattice.cells[1] as f64 * a2.y,
        height,
    ])
}

/// The paper's box height over the pillar radius.
const PAPER_HEIGHT_OVER_RADIUS: f64 = 2.08;
