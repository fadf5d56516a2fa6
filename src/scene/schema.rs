//! The scene file's schema: the serde types a RON scene deserialises into, each field
//! documented with its meaning, units and default. This is the user-facing DSL; the
//! validated, dimensional form the engine runs on is [`super::resolve::ResolvedScene`].
//!
//! Units are the user's: lengths, times and viscosity in any consistent system. Gait
//! parameters are given per worm length (K0 L, wavelengths per body) as in the paper.

pub use crate::hydrodynamics::FcmSettings;
use serde::{Deserialize, Serialize};

/// A whole scene: fluid, box, bodies, hydrodynamics, solver, time and output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// A label carried into the output metadata; without `output.directory` it names the
    /// run directory `out/<name>`, so it must then be a plain directory name (no `/`).
    /// Default: the scene file's stem.
    #[serde(default)]
    pub name: Option<String>,
    /// The fluid. Default: `(viscosity: 1.0)`.
    #[serde(default)]
    pub fluid: FluidSpec,
    /// Edges (x, y, z) of the triply periodic box. Required by `Fcm`; with `LocalDrag` and
    /// `Rpy` it makes the barrier use the nearest periodic image. Default: none (free space).
    #[serde(default)]
    pub periodic_box: Option<[f64; 3]>,
    /// The worms written one by one, in output order (worm index 0, 1, ...); the
    /// swarms' worms follow them. At most [`MAX_PARTICLES`](super::resolve::MAX_PARTICLES)
    /// beads and pillars in all. Default: none (then give a swarm or a sphere).
    #[serde(default)]
    pub worms: Vec<WormSpec>,
    /// Many worms from one declaration each, placed by a layout (a grid, or at random
    /// without overlaps in the box or in the lattice's channels), in output order after
    /// `worms`. Default: none.
    #[serde(default)]
    pub swarms: Vec<SwarmSpec>,
    /// Fixed pillars: single pillars and at most one lattice, which also sets the
    /// periodic box. Default: none.
    #[serde(default)]
    pub pillars: Vec<PillarSpec>,
    /// Passive rigid spheres (colloids, tracers), free to move under the flow and an
    /// optional constant force and torque. Default: none.
    #[serde(default)]
    pub spheres: Vec<SphereSpec>,
    /// Keep the motion planar: after each mobility solve the velocities' z components and
    /// the angular velocities' x and y components are removed, so every bead and sphere
    /// stays in the plane z = const it starts in and tangents stay in the x-y plane (the
    /// paper's motion is planar). With spherical pillars the plane is an unstable
    /// equilibrium: round-off grows into out-of-plane motion unless it is removed.
    /// Default: false.
    #[serde(default)]
    pub planar_motion: bool,
    /// The hydrodynamics backend. Default: `Rpy`.
    #[serde(default)]
    pub hydrodynamics: HydrodynamicsSpec,
    /// The steric barrier (MODEL.md section 2). Default: the paper's law.
    #[serde(default)]
    pub barrier: BarrierSpec,
    /// The constraint solver and time integrator. Default: the paper's tolerance.
    #[serde(default)]
    pub solver: SolverSpec,
    /// Time step and duration.
    pub time: TimeSpec,
    /// Where and how often to write. Default: see [`OutputSpec`].
    #[serde(default)]
    pub output: OutputSpec,
    /// A parameter sweep for `wormsim sweep` (`wormsim run` runs the scene as written and
    /// says it ignores this): every combination of the entries' values runs into
    /// `OUT/<field>=<value>/...`, fields in this order. Default: none.
    #[serde(default)]
    pub sweep: Vec<SweepSpec>,
}

/// The Newtonian fluid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FluidSpec {
    /// Dynamic viscosity eta. Default: 1.0.
    pub viscosity: f64,
}

impl Default for FluidSpec {
    fn default() -> Self {
        Self { viscosity: 1.0 }
    }
}

/// One worm: a chain of beads (MODEL.md section 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WormSpec {
    /// Number of beads N, from 2 to [`MAX_BEADS_PER_WORM`](super::resolve::MAX_BEADS_PER_WORM).
    /// The worm length is L = N dL.
    pub beads: usize,
    /// Bead radius a. Default: 1.0.
    #[serde(default = "one")]
    pub bead_radius: f64,
    /// Rest link length dL (at least 2a). Default: 2.2 (the paper's 2.2 a at a = 1).
    #[serde(default = "paper_link_length")]
    pub link_length: f64,
    /// Bending stiffness, as K_b or as the worm number W = f eta L^4 / K_b.
    pub bending: BendingSpec,
    /// The muscles: preferred curvature kappa(s, t). Default: `Passive`.
    #[serde(default)]
    pub gait: GaitSpec,
    /// Initial placement and shape. Default: head at the origin, heading +x, straight.
    #[serde(default)]
    pub placement: PlacementSpec,
}

fn one() -> f64 {
    1.0
}

fn paper_link_length() -> f64 {
    2.2
}

/// Bending stiffness of a worm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum BendingSpec {
    /// The bending modulus K_b directly.
    Modulus(f64),
    /// The worm number W = f eta L^4 / K_b (the paper's Sp^4); needs a `Wave` gait for f.
    WormNumber(f64),
}

/// Preferred curvature of a worm, kappa(s, t), about the plane normal z.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub enum GaitSpec {
    /// No preferred curvature: a passive elastic filament.
    #[default]
    Passive,
    /// A constant preferred curvature kappa (1/length) along the whole body.
    Static {
        /// The preferred curvature kappa.
        curvature: f64,
    },
    /// The travelling wave kappa(s, t) = -kappa0(s) sin(k s - 2 pi f t + phase), head to tail.
    Wave(WaveSpec),
}

/// The travelling curvature wave of the paper (MODEL.md section 2, "Gait").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaveSpec {
    /// K0 L, the curvature amplitude in units of 1/L. The paper: 8.25.
    pub amplitude_times_length: f64,
    /// k L / (2 pi), wavelengths along the body. The paper: 0.75 (k = 1.5 pi / L).
    pub wavelengths_per_body: f64,
    /// Beat frequency f. Default: 1.0.
    #[serde(default = "one")]
    pub frequency: f64,
    /// Phase offset added to the wave's argument, in radians. Default: 0.0.
    #[serde(default)]
    pub phase: f64,
    /// How the amplitude varies along the body. Default: `HeadToTail` (the paper's).
    #[serde(default)]
    pub envelope: EnvelopeSpec,
}

/// Amplitude profile kappa0(s) of the wave.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum EnvelopeSpec {
    /// kappa0 = K0 for s <= L/2 and 2 K0 (L - s) / L beyond (the paper's eq. 17).
    #[default]
    HeadToTail,
    /// kappa0 = K0 along the whole body.
    Constant,
}

/// Where a worm starts and in what shape.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlacementSpec {
    /// Centre of the head bead (bead 0). Default: (0, 0, 0).
    pub head: [f64; 3],
    /// Swimming direction (tail to head) in the x-y plane, degrees from +x. Default: 0.0.
    pub heading_degrees: f64,
    /// Initial centreline shape. Default: `Straight`.
    pub shape: ShapeSpec,
    /// Place the worm relative to the scene's pillar lattice instead of by `head`: its
    /// centre (the mean of its bead centres) goes to lattice coordinates (u, v), the
    /// point origin + u a1 + v a2 with lattice vectors a1 = (q, 0), a2 = (0, q) (square)
    /// or (q/2, q sqrt(3)/2) (hexagonal), at the lattice's height. (0.5, 0.5) is the
    /// centre of a square cell, between four pillars. Default: none (use `head`).
    pub lattice_position: Option<[f64; 2]>,
}

impl Default for PlacementSpec {
    fn default() -> Self {
        Self {
            head: [0.0; 3],
            heading_degrees: 0.0,
            shape: ShapeSpec::Straight,
            lattice_position: None,
        }
    }
}

/// Initial centreline of a worm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub enum ShapeSpec {
    /// All tangents along the heading.
    #[default]
    Straight,
    /// A circular arc of the given curvature (1/length, positive bends towards +z x heading),
    /// laid so that every link satisfies the constraint exactly.
    Arc {
        /// The arc's curvature.
        curvature: f64,
    },
}

/// `count` copies of one worm, placed by `layout` and varied member by member.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SwarmSpec {
    /// Number of worms, at least 1.
    pub count: usize,
    /// The worm each member copies. The layout places it: leave its `placement.head`
    /// and `lattice_position` out (its `shape` is kept, and `heading_degrees` is the
    /// `Grid` layout's heading).
    pub worm: WormSpec,
    /// Where the members go.
    pub layout: LayoutSpec,
    /// Seed of the random layouts and of the `Uniform` variations: the same seed gives
    /// the same swarm. Default: 1.
    #[serde(default = "one_seed")]
    pub seed: u64,
    /// Per-member variation of the copied worm. Default: none.
    #[serde(default)]
    pub vary: VariationSpec,
}

fn one_seed() -> u64 {
    1
}

/// How a swarm's members are placed. Each member's centre is the mean of its bead centres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum LayoutSpec {
    /// Rows of `columns` members: member k's centre is origin + (k mod columns) spacing.x
    /// + (k div columns) spacing.y, heading `worm.placement.heading_degrees` (or varied).
    Grid {
        /// Members per row, at least 1.
        columns: usize,
        /// Centre-to-centre distances along x (within a row) and y (between rows).
        spacing: [f64; 2],
        /// The first member's centre. Default: (0, 0, 0).
        #[serde(default)]
        origin: [f64; 3],
    },
    /// Uniformly random centres in the periodic box's x-y extent (in the plane
    /// z = `height`) and headings (unless varied), each member redrawn until it overlaps
    /// nothing placed before it (earlier worms, pillars); at most
    /// [`MAX_PLACEMENT_TRIES`](super::swarm::MAX_PLACEMENT_TRIES) draws per member.
    Random {
        /// The plane of the centres. Default: 0.
        #[serde(default)]
        height: f64,
    },
    /// Straight members along the channels of a square pillar lattice (midway between
    /// two rows or two columns of pillars), at random channels, positions along them
    /// and directions (+x, -x, +y, -y), redrawn like `Random` until they overlap nothing.
    Channels,
}

/// Per-member values replacing the copied worm's; each a list (member k takes entry
/// k mod len) or a distribution drawn with the swarm's seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct VariationSpec {
    /// The wave's phase offset, radians (the worm's gait must be a `Wave`).
    pub phase: Option<DistributionSpec>,
    /// Heading, degrees from +x (`Grid` and `Random` layouts).
    pub heading_degrees: Option<DistributionSpec>,
    /// Worm number W, giving `bending: WormNumber(W)` (the gait must be a `Wave`).
    pub worm_number: Option<DistributionSpec>,
    /// Gaits, member k taking entry k mod len (a varied phase then replaces its phase).
    pub gait: Option<Vec<GaitSpec>>,
}

/// Values for the members of a swarm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum DistributionSpec {
    /// Member k takes entry k mod len.
    List(Vec<f64>),
    /// Uniform on [low, high).
    Uniform(f64, f64),
}

/// A group of fixed pillars.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum PillarSpec {
    /// One pillar of radius `radius` centred at `center`.
    At {
        /// Pillar centre.
        center: [f64; 3],
        /// Pillar radius R.
        radius: f64,
    },
    /// A lattice of pillars filling the periodic box, which it defines: cells[0] q by
    /// cells[1] q (square) or cells[1] q sqrt(3)/2 (hexagonal) by the height. Lengths
    /// may be given as the paper's ratios to the first worm's length L = N dL. The
    /// paper's: `Lattice(spacing_over_length: 0.47, radius_over_length: 0.177)`.
    Lattice {
        /// `Square` or `Hexagonal`. Default: `Square`.
        #[serde(default)]
        kind: LatticeKind,
        /// Centre-to-centre spacing q. Give this or `spacing_over_length`.
        #[serde(default)]
        spacing: Option<f64>,
        /// q / L.
        #[serde(default)]
        spacing_over_length: Option<f64>,
        /// Pillar radius R. Give this or `radius_over_length`.
        #[serde(default)]
        radius: Option<f64>,
        /// R / L.
        #[serde(default)]
        radius_over_length: Option<f64>,
        /// Pillars along x and along y (even for a hexagonal lattice, so that it is
        /// periodic). Default: (3, 3), the paper's box.
        #[serde(default = "paper_cells")]
        cells: [usize; 2],
        /// The box height (z edge). Give this or `height_over_radius`; default:
        /// height_over_radius 2.08 (the paper's: each pillar nearly meets its images and
        /// acts as a column).
        #[serde(default)]
        height: Option<f64>,
        /// Box height / R.
        #[serde(default)]
        height_over_radius: Option<f64>,
        /// Centre of pillar (0, 0); pillar (i, j) sits at origin + i a1 + j a2 (see
        /// `PlacementSpec::lattice_position`). Default: (0, 0, 0).
        #[serde(default)]
        origin: [f64; 3],
    },
}

fn paper_cells() -> [usize; 2] {
    [3, 3]
}

/// The lattice's geometry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum LatticeKind {
    /// Pillars at i (q, 0) + j (0, q).
    #[default]
    Square,
    /// Pillars at i (q, 0) + j (q/2, q sqrt(3)/2): six nearest neighbours.
    Hexagonal,
}

/// A passive rigid sphere.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereSpec {
    /// Centre at the start.
    pub center: [f64; 3],
    /// Radius a_s. Default: 1.0.
    #[serde(default = "one")]
    pub radius: f64,
    /// Constant external force on the sphere (e.g. buoyancy-corrected gravity).
    /// Default: (0, 0, 0).
    #[serde(default)]
    pub force: [f64; 3],
    /// Constant external torque. Default: (0, 0, 0).
    #[serde(default)]
    pub torque: [f64; 3],
    /// F_ref of the barrier between this sphere and pillars or other spheres (against a
    /// bead the bead's worm's F_ref applies, or the larger of the two). Default: the
    /// largest F_ref of the worms.
    #[serde(default)]
    pub barrier_force: Option<f64>,
}

/// The hydrodynamics backend.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub enum HydrodynamicsSpec {
    /// Isotropic self-drag only, no interactions.
    LocalDrag,
    /// Free-space Rotne-Prager-Yamakawa with translation-rotation couplings.
    #[default]
    Rpy,
    /// The force-coupling method in the triply periodic `periodic_box` (MODEL.md
    /// section 3), the paper's hydrodynamics; `Fcm(())` takes the default settings.
    Fcm(FcmSettings),
    /// The closed-form FCM mobility of Gaussian particles in unbounded fluid (pairwise):
    /// the limit `Fcm` approaches as the box grows.
    FcmUnbounded,
}

/// The steric barrier between beads and pillars and between non-adjacent beads.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BarrierSpec {
    /// F_ref L^2 / K_b, the barrier strength in bending units. Default: 114.0 (the paper's).
    pub strength: f64,
    /// R_ref / (a_n + a_m), the range of the barrier, finite and above 1. Default: 1.1
    /// (the paper's).
    pub range: f64,
}

impl Default for BarrierSpec {
    fn default() -> Self {
        Self {
            strength: 114.0,
            range: 1.1,
        }
    }
}

/// The constraint solve and the time integrator (MODEL.md section 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverSpec {
    /// Accept a step when every |g_j| < tolerance * dL. Default: 3.1e-4 (the paper's).
    pub tolerance: f64,
    /// `Bdf2` only: also require every position-update residual below
    /// kinematic_tolerance * dL and every rotation-update residual below
    /// kinematic_tolerance (radians). These residuals are errors in V dt itself, so they
    /// must be far below a step's displacement. Default: 1e-7.
    pub kinematic_tolerance: f64,
    /// Broyden iterations allowed per step before the step is retried in halves, from 1
    /// to [`MAX_ITERATIONS`](super::resolve::MAX_ITERATIONS). Default: 100.
    pub max_iterations: usize,
    /// How many times a step that does not converge may be halved (into 2, 4, ... 2^k
    /// substeps) before the run fails, at most
    /// [`MAX_HALVINGS`](super::resolve::MAX_HALVINGS). Default: 4.
    pub max_halvings: u32,
    /// The time integrator. Default: `Bdf2`.
    pub scheme: SchemeSpec,
    /// Broyden's method options.
    pub broyden: BroydenSpec,
}

impl Default for SolverSpec {
    fn default() -> Self {
        Self {
            tolerance: 3.1e-4,
            kinematic_tolerance: 1e-7,
            max_iterations: 100,
            max_halvings: 4,
            scheme: SchemeSpec::default(),
            broyden: BroydenSpec::default(),
        }
    }
}

/// Time integrators.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum SchemeSpec {
    /// First-order explicit Euler (for comparisons and order tests).
    Euler,
    /// Second-order Adams-Bashforth on positions and on the rotation of tangents, Euler for
    /// the first step; forces explicit as in the paper's supplement. Needs small steps
    /// (about 4000 per period for the paper's free swimmer).
    Ab2,
    /// Second-order backward differentiation with elastic, drive, barrier and constraint
    /// loads and the mobility at the new time level (implicit Euler for the first step),
    /// solved for positions, tangent rotations and multipliers together; user loads
    /// extrapolated. Stable at a few hundred steps per period.
    #[default]
    Bdf2,
}

impl SchemeSpec {
    /// Whether the scheme solves for the new configuration implicitly.
    pub fn is_implicit(self) -> bool {
        matches!(self, SchemeSpec::Bdf2)
    }
}

/// Options of Broyden's method for the multipliers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BroydenSpec {
    /// The initial Jacobian of each step. Default: `Auto`.
    pub initial_jacobian: InitialJacobianSpec,
    /// Start each step from lambda = 3 l(n-1) - 3 l(n-2) + l(n-3) (the seed's eq. 14);
    /// otherwise from the last step's multipliers. Default: true.
    pub extrapolate: bool,
    /// `Bdf2` only: reuse the inverted initial Jacobian for up to this many steps (it is
    /// rebuilt sooner when a step needed more than two Broyden iterations, and whenever
    /// dt or the scheme's weights change); 1 rebuilds it every step, which pays when a
    /// mobility solve costs far more than building it. Default: 1 with `Fcm`, else 20.
    pub jacobian_reuse_steps: Option<usize>,
}

impl Default for BroydenSpec {
    fn default() -> Self {
        Self {
            initial_jacobian: InitialJacobianSpec::Auto,
            extrapolate: true,
            jacobian_reuse_steps: None,
        }
    }
}

/// How Broyden's initial Jacobian is built each step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum InitialJacobianSpec {
    /// `LocalDrag` with the `LocalDrag` backend (where it is exact), `Rpy` otherwise.
    #[default]
    Auto,
    /// The linearisation with each worm's own free-space RPY mobility (its beads'
    /// interactions included, other worms and pillars left out), one block per worm.
    /// Explicit schemes use `LocalDrag` in its place.
    Rpy,
    /// As `Rpy`, with each worm's beads rigid: their unbounded FCM mobility with the
    /// stresslets among them eliminated (the default of `Fcm` with stresslets). Explicit
    /// schemes use `LocalDrag` in its place.
    RigidFcm,
    /// The linearisation under isotropic self-drag, one block per worm.
    LocalDrag,
    /// A scaled identity (the plain secant method; explicit schemes only, for comparisons).
    Identity,
}

/// Time step and duration. A "period" is 1/f of the first worm with a `Wave` gait. A run
/// takes at most [`MAX_STEPS`](super::resolve::MAX_STEPS) steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    /// The time step.
    pub step: StepSpec,
    /// How long to run.
    pub duration: DurationSpec,
}

/// The time step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum StepSpec {
    /// dt directly.
    Dt(f64),
    /// dt = period / n.
    StepsPerPeriod(usize),
}

/// The length of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum DurationSpec {
    /// Simulated time.
    Time(f64),
    /// Simulated periods.
    Periods(f64),
}

/// Output location and cadence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSpec {
    /// The run directory (not empty). Default: `out/<scene name>`; `wormsim run --out`
    /// overrides it.
    pub directory: Option<String>,
    /// How often a frame (bead and worm rows) is written. Default: `PerPeriod(20)` when a
    /// worm beats, else `Steps(100)`.
    pub frame_interval: Option<FrameIntervalSpec>,
    /// Frames per Parquet part before it is closed and a new one begun. Default: 100.
    pub frames_per_part: usize,
    /// Write the fluid velocity on the FCM grid to `flow/` (`Fcm` only). Default: none.
    pub flow: Option<FlowOutputSpec>,
}

/// Which flow fields to write and where.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlowOutputSpec {
    /// Write the flow at every this many frames (frame numbers divisible by it; frame 0,
    /// before the first solve, has none). Default: 1.
    #[serde(default = "one_frame")]
    pub every_frames: usize,
    /// The grid nodes to write.
    pub region: FlowRegionSpec,
}

fn one_frame() -> usize {
    1
}

/// A part of the FCM grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum FlowRegionSpec {
    /// Every grid node (Nx Ny Nz rows per flow frame).
    Grid,
    /// The plane of grid nodes nearest to z (wrapped into the box): Nx Ny rows.
    PlaneZ(f64),
}

impl Default for OutputSpec {
    fn default() -> Self {
        Self {
            directory: None,
            frame_interval: None,
            frames_per_part: 100,
            flow: None,
        }
    }
}

/// Frame cadence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum FrameIntervalSpec {
    /// A frame every n steps.
    Steps(usize),
    /// n frames per period (rounded to whole steps).
    PerPeriod(usize),
}

/// One swept field of a [`Scene::sweep`], e.g.
/// `(field: "worms[0].bending.WormNumber", values: [11.3, 15.1])`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// The field path, as error messages write it (`worms[0].gait.frequency`) or dotted
    /// (`worms.0.gait.frequency`); a last step naming a variant writes it as a newtype
    /// (`worms[0].bending.WormNumber` with 15.1 gives `bending: WormNumber(15.1)`), so
    /// that the swept column is numeric. `wormsim sweep --set` on the same field replaces
    /// the values.
    pub field: String,
    /// The values, at least one: numbers, or strings of RON text (`"Wave((..))"`).
    pub values: Vec<SweepValue>,
}

/// A value of a swept field.
#[derive(Debug, Clone, PartialEq)]
pub enum SweepValue {
    /// A number, written into the scene as Rust formats it (`15.1`, `20`).
    Number(f64),
    /// RON text, written into the scene as it is.
    Text(String),
}

impl SweepValue {
    /// The value as RON text.
    pub fn ron(&self) -> String {
        match self {
            SweepValue::Number(x) => x.to_string(),
            SweepValue::Text(text) => text.clone(),
        }
    }
}

impl Serialize for SweepValue {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match self {
            SweepValue::Number(x) => serializer.serialize_f64(*x),
            SweepValue::Text(text) => serializer.serialize_str(text),
        }
    }
}

impl<'de> Deserialize<'de> for SweepValue {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Visitor;
        impl serde::de::Visitor<'_> for Visitor {
            type Value = SweepValue;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a number or a string of RON text")
            }
            fn visit_f64<E>(self, x: f64) -> Result<SweepValue, E> {
                Ok(SweepValue::Number(x))
            }
            fn visit_i64<E>(self, x: i64) -> Result<SweepValue, E> {
                Ok(SweepValue::Number(x as f64))
            }
            fn visit_u64<E>(self, x: u64) -> Result<SweepValue, E> {
                Ok(SweepValue::Number(x as f64))
            }
            fn visit_str<E>(self, text: &str) -> Result<SweepValue, E> {
                Ok(SweepValue::Text(text.to_string()))
            }
        }
        deserializer.deserialize_any(Visitor)
    }
}
