//! `Fcm`: the force-coupling method in a triply periodic box (MODEL.md section 3). Every
//! particle is a Gaussian force monopole (sigma_D = a / sqrt(pi)) and a Gaussian dipole
//! (sigma_X = a / (6 sqrt(pi))^(1/3)) carrying its torque and, optionally, the stresslet
//! that makes it rigid; the Stokes equations are solved spectrally on a grid chosen from
//! the smallest radius, and velocities and angular velocities are read back with the same
//! envelopes, so the mobility is symmetric positive definite. The modules: `grid` (cell
//! counts and wave numbers), `kernel` (the envelopes, sampled or as Fourier factors),
//! `spread` (spreading and interpolation), `transform` (the FFT passes and the Stokes
//! projection), `stresslet` (the rigidity iteration), `fast` (the fast split: wide
//! Gaussians on a coarse grid plus closed-form pair corrections), `settings`, `report` and
//! `special` (erf).

pub mod fast;
mod fast_grand;
pub mod fast_sigma;
mod grid;
mod held;
mod held_lattice;
mod kernel;
mod lattice_spread;
mod report;
mod settings;
pub mod special;
mod spread;
pub(crate) mod stresslet;
mod transform;

pub use fast::{FastPlan, SigmaChoice};
pub use grid::{fft_friendly_at_least, is_fft_friendly};
pub use kernel::{sigma_dipole, sigma_monopole};
pub use report::{FastReport, FcmReport, HeldReport, RadiusReport};
pub use settings::{
    ACCURACY_RANGE, FcmError, FcmMethod, FcmSettings, STRESSLET_TOLERANCE_PER_KINEMATIC,
};
pub use transform::RealFft3d;

use crate::Vec3;
use crate::mobility::{
    FlowField, Loads, MemoryEstimate, Mobility, MobilityError, Motion, SolveStats, WarmState,
    check_loads,
};
use crate::scene::schema::InitialJacobianSpec;
use fast_grand::GrandCorrections;
use grid::{AxisOrder, Grid};
use held::{HeldBlock, slot};
use held_lattice::Lattice;
use kernel::AxisMode;
use kernel::{cutoff_in_sigmas, window_len};
use lattice_spread::FourierLattice;
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use rustfft::num_complex::Complex64;
use spread::{FourierStencil, Moments, RealStencil, SlabIncidence, Source};
use std::f64::consts::PI;
use std::mem::size_of;
use stresslet::{PER_PARTICLE, Pcg};
use transform::SpectralStokes;

/// Counters of the last mobility solve.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FcmSolveStats {
    /// Stokes solves (three forward and three inverse FFTs each) the call took.
    pub stokes_solves: usize,
    /// Conjugate-gradient iterations of the stresslet solve (0 without stresslets).
    pub stresslet_iterations: usize,
    /// Final preconditioned residual of the stresslet solve, relative to the larger of
    /// its first value and the strain-rate scale of the motion (see `FcmSettings`).
    pub stresslet_residual: f64,
    /// Whether the stresslet solve met its tolerance within the iteration limit.
    pub stresslet_converged: bool,
    /// Whether the stresslet solve started from the previous solve's stresslets.
    pub stresslet_warm_start: bool,
}

/// What one block of the slab pass back reads into: the moments of each (particle,
/// slab) incidence of its slabs, and the column scratch of `interpolate_slab`.
struct SlabPartials {
    moments: Vec<Moments>,
    columns: Vec<f64>,
}

/// How one particle is spread and read back.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Route {
    /// Sampled on the grid; index into the real-space stencils.
    Grid(usize),
    /// As Fourier factors on the spectrum; index into the Fourier stencils.
    Fourier(usize),
}

/// Per-particle stencils for one set of radii.
struct Particles {
    radii: Vec<f64>,
    routes: Vec<Route>,
    grid_members: Vec<usize>,
    fourier_members: Vec<usize>,
    grid_stencils: Vec<RealStencil>,
    fourier_stencils: Vec<FourierStencil>,
    incidence: SlabIncidence,
    report: Vec<RadiusReport>,
    /// The fast split's pair cutoffs and kept correction blocks (empty when exact).
    corrections: fast::Corrections,
    /// The held particles spread in Fourier space as a lattice, if they fill one.
    lattice: Option<FourierLattice>,
}

/// Held particles that fill a lattice (`hold_in_solve`): the last `lattice.len()`
/// particles of every held solve, of one radius, on `lattice` (storage axes).
#[derive(Debug, Clone)]
struct HeldLatticeSpec {
    radius: f64,
    lattice: Lattice,
}

impl HeldLatticeSpec {
    /// The first of `radii` that is one of the lattice's, when `radii` end with them.
    fn first_member(&self, radii: &[f64]) -> Option<usize> {
        let first = radii.len().checked_sub(self.lattice.len())?;
        radii[first..]
            .iter()
            .all(|&r| r == self.radius)
            .then_some(first)
    }
}

impl Particles {
    fn new(
        grid: &Grid,
        settings: &FcmSettings,
        fast: Option<&FastPlan>,
        radii: &[f64],
        held: Option<&HeldLatticeSpec>,
    ) -> Self {
        let cut = cutoff_in_sigmas(truncation(settings, fast));
        let mut parts = Self {
            radii: radii.to_vec(),
            routes: Vec::with_capacity(radii.len()),
            grid_members: Vec::new(),
            fourier_members: Vec::new(),
            grid_stencils: Vec::new(),
            fourier_stencils: Vec::new(),
            incidence: SlabIncidence::default(),
            report: Vec::new(),
            corrections: fast.map_or_else(fast::Corrections::default, |plan| {
                fast::Corrections::new(plan, radii)
            }),
            lattice: None,
        };
        let first_member = held.and_then(|spec| spec.first_member(radii));
        let on_lattice = |p: usize| first_member.is_some_and(|first| p >= first);
        let mut lattice_members = Vec::new();
        for (p, &a) in radii.iter().enumerate() {
            let sigmas = envelope_widths(fast, a);
            let plan = StencilPlan::new(grid, settings, cut, sigmas, on_lattice(p));
            if on_lattice(p) && plan.fourier_modes.is_some() {
                lattice_members.push(parts.fourier_stencils.len());
            }
            match plan.fourier_modes {
                Some(modes) => {
                    parts
                        .routes
                        .push(Route::Fourier(parts.fourier_stencils.len()));
                    parts.fourier_members.push(p);
                    parts
                        .fourier_stencils
                        .push(FourierStencil::new(grid, modes, sigmas));
                }
                None => {
                    parts.routes.push(Route::Grid(parts.grid_stencils.len()));
                    parts.grid_members.push(p);
                    parts
                        .grid_stencils
                        .push(RealStencil::new(grid, plan.half_width, sigmas));
                }
            }
            match parts.report.iter_mut().find(|r| r.radius == a) {
                Some(r) => r.count += 1,
                None => parts.report.push(RadiusReport {
                    radius: a,
                    count: 1,
                    sigma_monopole: sigmas[0],
                    sigma_dipole: sigmas[1],
                    half_width_cells: plan.half_width,
                    fourier_modes: plan.fourier_modes,
                }),
            }
        }
        parts.incidence = SlabIncidence::new(&parts.grid_stencils, grid.cells[0]);
        if let Some(spec) = held
            && lattice_members.len() == spec.lattice.len()
        {
            let shape = &parts.fourier_stencils[lattice_members[0]];
            parts.lattice = Some(FourierLattice::new(
                spec.lattice.clone(),
                lattice_members,
                parts.fourier_stencils.len(),
                shape,
            ));
        }
        parts
    }

    fn memory_bytes(&self) -> usize {
        // Three f64 weights per window point; one AxisMode per retained mode.
        let grid: usize = self
            .grid_stencils
            .iter()
            .map(|s| 3 * size_of::<f64>() * s.axes.iter().map(|a| a.len()).sum::<usize>())
            .sum();
        let fourier: usize = self
            .fourier_stencils
            .iter()
            .map(|s| size_of::<AxisMode>() * s.axes.iter().map(|a| a.modes.len()).sum::<usize>())
            .sum();
        let inc = &self.incidence;
        grid + fourier
            + size_of::<usize>()
                * (inc.slab_start.len() + inc.particle_start.len() + inc.entry_of.len())
            + size_of::<(usize, usize)>() * inc.entries.len()
    }
}

/// The stencil sizes of one radius and which route is cheaper.
struct StencilPlan {
    half_width: [usize; 3],
    fourier_modes: Option<[usize; 3]>,
}

impl StencilPlan {
    /// The stencils of envelopes `sigmas`; `lattice` when the particle is one of a
    /// lattice spread together (`lattice_spread`), whose modes are those of one particle
    /// whatever the count, so the Fourier route is taken whenever it fits.
    fn new(grid: &Grid, settings: &FcmSettings, cut: f64, sigmas: [f64; 2], lattice: bool) -> Self {
        // Real space: the wider monopole envelope sets the window; Xi shares it.
        let half_width = [0, 1, 2].map(|d| (cut * sigmas[0] / grid.spacing[d]).ceil() as usize);
        let grid_cost: usize = (0..3)
            .map(|d| window_len(half_width[d], grid.cells[d]))
            .product();
        // Fourier space: the narrower dipole envelope has the wider spectrum, |k| <= cut / sigma_X.
        let k_cut = cut / sigmas[1];
        let modes = [0, 1, 2].map(|d| (k_cut * grid.lengths[d] / (2.0 * PI)).ceil() as usize);
        // Modes must stay strictly below Nyquist so the spectrum is unaliased.
        let fits = (0..3).all(|d| 2 * modes[d] < grid.cells[d]);
        // A Fourier mode costs about two grid points' worth of arithmetic.
        let fourier_cost = 2 * (2 * modes[0] + 1) * (2 * modes[1] + 1) * (modes[2] + 1);
        let fourier = settings.fourier_spreading && fits && (lattice || fourier_cost < grid_cost);
        Self {
            half_width,
            fourier_modes: fourier.then_some(modes),
        }
    }
}

/// The FCM mobility in a triply periodic box (MODEL.md section 3). Build it once per
/// scene with `Fcm::new` and call `apply` every constraint iteration: it wraps unwrapped
/// positions into the box itself, allocates nothing per call once warm, and returns
/// bit-identical results whatever the rayon thread count.
pub struct Fcm {
    settings: FcmSettings,
    viscosity: f64,
    /// The fast split's widths and cutoffs (method Fast), None for the exact solve.
    fast: Option<FastPlan>,
    /// The fast split's grand-mobility corrections of the current positions (method Fast
    /// with stresslets), applied after every Stokes solve.
    grand: Option<GrandCorrections>,
    /// The grid in storage axis order (see `AxisOrder`).
    grid: Grid,
    order: AxisOrder,
    solver: SpectralStokes,
    particles: Particles,
    wrapped: Vec<[f64; 3]>,
    sources: Vec<Source>,
    moments: Vec<Moments>,
    grid_moments: Vec<Moments>,
    fourier_moments: Vec<Moments>,
    slab_partials: Vec<SlabPartials>,
    plane_partials: Vec<Vec<Moments>>,
    cg: Pcg,
    cg_products: Vec<f64>,
    /// Whether `cg` holds the stresslets of a previous solve of the current particles.
    cg_has_solution: bool,
    /// A looser stresslet tolerance for the solves that follow (early constraint
    /// iterates), if any.
    relaxed_tolerance: Option<f64>,
    /// The stresslet coordinates of the moving particles the caller gives for the solves
    /// that follow (`Mobility::give_inner_unknowns`): no rigidity iteration then.
    given: Option<Vec<f64>>,
    /// The strain-rate coordinates W_p of every particle after the last solve with given
    /// stresslets (`Mobility::inner_residuals`); None after any other solve.
    strain_residuals: Option<Vec<f64>>,
    stats: FcmSolveStats,
    /// Stresslet iterations since `take_solve_stats` last took them.
    pending: SolveStats,
    /// The particles held still inside each solve (`Mobility::hold_in_solve`), if any.
    held: Option<HeldBlock>,
    /// The held particles' lattice, when they fill one (spread as one: `lattice_spread`).
    held_lattice: Option<HeldLatticeSpec>,
}

/// The lattice cells (along x, y, z) that held particles at `centres` of `radii` fill
/// in a box of edges `box_lengths`, when they do (`held_lattice`): FCM then holds them
/// with one particle's unit solves and a block-circulant inverse.
pub fn held_lattice_cells(
    centres: &[Vec3],
    radii: &[f64],
    box_lengths: [f64; 3],
) -> Option<[usize; 3]> {
    held_lattice(centres, radii, box_lengths).map(|lattice| lattice.counts)
}

/// The lattice of `held_lattice_cells`.
fn held_lattice(centres: &[Vec3], radii: &[f64], box_lengths: [f64; 3]) -> Option<Lattice> {
    let one_radius = radii.len() == centres.len() && radii.iter().all(|&r| r == radii[0]);
    one_radius
        .then(|| Lattice::detect(centres, box_lengths))
        .flatten()
}

/// FCM buffers per grid point (fields, spectra, scratch), measured from `Fcm::report`
/// (57.8 MiB for 160 x 160 x 45 points).
const BYTES_PER_CELL: u64 = 56;

/// What `Fcm::new` would allocate for this box and these particle radii, from the grid
/// it would choose, without building anything: for the memory check before a run.
/// Settings that `Fcm::new` rejects (reported by `check`) are estimated with the exact
/// method's grid.
pub fn estimated_memory(
    settings: &FcmSettings,
    box_lengths: [f64; 3],
    radii: &[f64],
) -> MemoryEstimate {
    let a_min = radii.iter().copied().fold(f64::INFINITY, f64::min);
    let fast = fast_plan(settings, box_lengths, radii).ok().flatten();
    let cells = physical_grid(settings, fast.as_ref(), box_lengths, a_min)
        .cells
        .map(|c| c as u64);
    // Saturating: a huge box must give a huge estimate, not a wrapped small one.
    let grid_points = cells.iter().fold(1u64, |n, &c| n.saturating_mul(c));
    MemoryEstimate {
        bytes: grid_points.saturating_mul(BYTES_PER_CELL),
        grid: Some(cells),
    }
}

/// Whether `Fcm::new` would accept these settings for this box and these particle radii
/// (the fast split's Sigma, cutoff and grid resolution), without building anything: for
/// `wormsim check`.
pub fn check_grid_plan(
    settings: &FcmSettings,
    box_lengths: [f64; 3],
    radii: &[f64],
) -> Result<(), FcmError> {
    settings.validate()?;
    fast_plan(settings, box_lengths, radii).map(|_| ())
}

/// The fast split's plan when the method is Fast.
fn fast_plan(
    settings: &FcmSettings,
    box_lengths: [f64; 3],
    radii: &[f64],
) -> Result<Option<FastPlan>, FcmError> {
    match settings.method {
        FcmMethod::Exact => Ok(None),
        FcmMethod::Fast => FastPlan::new(settings, box_lengths, radii).map(Some),
    }
}

/// The grid in physical axis order: explicit cells, or the coarsest FFT-friendly grid with
/// dx <= grid_spacing_factor sigma_X(a_min) (exact), or the coarsest with an odd part of
/// 1, 3, 5 or 9 per edge and dx <= Sigma / (Sigma / dx) (fast).
fn physical_grid(
    settings: &FcmSettings,
    fast: Option<&FastPlan>,
    box_lengths: [f64; 3],
    a_min: f64,
) -> Grid {
    match (settings.cells, fast) {
        (Some(cells), _) => Grid::with_cells(box_lengths, cells),
        (None, Some(plan)) => plan.grid(box_lengths),
        (None, None) => Grid::with_max_spacing(
            box_lengths,
            settings.grid_spacing_factor * sigma_dipole(a_min),
        ),
    }
}

/// The axis order of a grid given in physical axes, and the grid in storage order.
fn storage_grid(physical: &Grid) -> (AxisOrder, Grid) {
    let order = AxisOrder::for_cells(physical.cells);
    let grid = Grid::with_cells(
        order.to_storage(physical.lengths),
        order.to_storage(physical.cells),
    );
    (order, grid)
}

/// Whether the Fourier modes of a particle of `radius` stay below Nyquist on the grid of
/// `plan` (so that it can be spread in Fourier space, where held particles are held
/// inside the solve).
fn fourier_modes_fit(
    settings: &FcmSettings,
    box_lengths: [f64; 3],
    plan: &FastPlan,
    radius: f64,
) -> bool {
    let (_, grid) = storage_grid(&plan.grid(box_lengths));
    let cut = cutoff_in_sigmas(plan.accuracy);
    StencilPlan::new(&grid, settings, cut, plan.envelope_widths(radius), true)
        .fourier_modes
        .is_some()
}

/// Envelope widths [monopole, dipole] of a particle of radius a: its own sigma_D and
/// sigma_X (exact), or the fast split's wide widths.
fn envelope_widths(fast: Option<&FastPlan>, radius: f64) -> [f64; 2] {
    match fast {
        Some(plan) => plan.envelope_widths(radius),
        None => [sigma_monopole(radius), sigma_dipole(radius)],
    }
}

/// Relative level at which envelopes are truncated: gaussian_tolerance (exact) or the
/// accuracy target (fast).
fn truncation(settings: &FcmSettings, fast: Option<&FastPlan>) -> f64 {
    fast.map_or(settings.gaussian_tolerance, |plan| plan.accuracy)
}

impl Fcm {
    /// Build the grid, FFT plans, stencils and every buffer for particles of the given
    /// radii in a box of edges `box_lengths` with fluid viscosity eta. The grid passes
    /// are split into blocks for `threads` workers (the pool its solves run in); the
    /// results do not depend on the split.
    pub fn new(
        settings: &FcmSettings,
        viscosity: f64,
        box_lengths: [f64; 3],
        radii: &[f64],
        threads: usize,
    ) -> Result<Self, FcmError> {
        settings.validate()?;
        if !(viscosity.is_finite() && viscosity > 0.0) {
            return Err(FcmError::Viscosity(viscosity));
        }
        for (axis, &length) in box_lengths.iter().enumerate() {
            if !(length.is_finite() && length > 0.0) {
                return Err(FcmError::BoxLength { axis, length });
            }
        }
        if radii.is_empty() {
            return Err(FcmError::NoParticles);
        }
        check_radii(radii).map_err(|(index, radius)| FcmError::Radius { index, radius })?;
        let a_min = radii.iter().cloned().fold(f64::INFINITY, f64::min);
        let fast = fast_plan(settings, box_lengths, radii)?;
        let physical = physical_grid(settings, fast.as_ref(), box_lengths, a_min);
        let (order, grid) = storage_grid(&physical);
        let blocks = (4 * threads).max(8);
        let laplacian = fast.as_ref().map_or(0.0, |plan| plan.laplacian);
        let solver = SpectralStokes::new(&grid, viscosity, laplacian, blocks);
        let particles = Particles::new(&grid, settings, fast.as_ref(), radii, None);
        let mut fcm = Self {
            settings: settings.clone(),
            viscosity,
            grand: fast
                .as_ref()
                .filter(|plan| plan.stresslets)
                .map(|_| GrandCorrections::default()),
            fast,
            solver,
            particles,
            wrapped: Vec::new(),
            sources: Vec::new(),
            moments: Vec::new(),
            grid_moments: Vec::new(),
            fourier_moments: Vec::new(),
            slab_partials: Vec::new(),
            plane_partials: Vec::new(),
            cg: Pcg::default(),
            cg_products: Vec::new(),
            cg_has_solution: false,
            relaxed_tolerance: None,
            given: None,
            strain_residuals: None,
            stats: FcmSolveStats::default(),
            pending: SolveStats::default(),
            held: None,
            held_lattice: None,
            grid,
            order,
        };
        fcm.size_buffers();
        Ok(fcm)
    }

    /// The resolved grid, stencils and memory, for `wormsim check`.
    pub fn report(&self) -> FcmReport {
        // Per-particle buffers: wrapped positions, sources, the five CG vectors and the
        // operator products, and every moment accumulator.
        let buffers = size_of::<[f64; 3]>() * self.wrapped.len()
            + size_of::<Source>() * self.sources.len()
            + size_of::<f64>() * 6 * self.cg_products.len()
            + size_of::<Moments>()
                * (self.moments.len()
                    + self.grid_moments.len()
                    + self.fourier_moments.len()
                    + self
                        .slab_partials
                        .iter()
                        .map(|s| s.moments.capacity())
                        .sum::<usize>()
                    + self.plane_partials.iter().map(Vec::len).sum::<usize>());
        FcmReport {
            cells: self.cells(),
            spacing: self.spacing(),
            box_lengths: self.order.to_physical(self.grid.lengths),
            gaussian_tolerance: truncation(&self.settings, self.fast.as_ref()),
            fast: self.fast.as_ref().map(|plan| FastReport {
                accuracy: plan.accuracy,
                sigma: plan.sigma,
                laplacian: plan.laplacian,
                sigma_over_spacing: plan.sigma_over_spacing,
                smallest_cutoff: plan.cutoff(plan.smallest_radius, plan.smallest_radius),
                choice: plan.choice,
                modelled: plan.modelled,
            }),
            radii: self
                .particles
                .report
                .iter()
                .map(|r| RadiusReport {
                    half_width_cells: self.order.to_physical(r.half_width_cells),
                    fourier_modes: r.fourier_modes.map(|m| self.order.to_physical(m)),
                    ..r.clone()
                })
                .collect(),
            stresslets: self
                .settings
                .stresslets
                .then(|| self.settings.effective_stresslet_tolerance()),
            stresslets_in_step: self.inner_unknowns_per_particle() > 0,
            spread_points: self
                .particles
                .grid_stencils
                .iter()
                .map(RealStencil::points)
                .sum(),
            // A lattice's members are spread with the modes of one of them.
            spread_modes: self
                .particles
                .fourier_stencils
                .iter()
                .enumerate()
                .filter(|&(f, _)| {
                    self.particles
                        .lattice
                        .as_ref()
                        .is_none_or(|lattice| lattice.cell(f).is_none_or(|cell| cell == 0))
                })
                .map(|(_, stencil)| stencil.modes())
                .sum(),
            blocks: [self.solver.slab_blocks().0, self.solver.plane_blocks().0],
            memory_bytes: self.solver.memory_bytes() + self.particles.memory_bytes() + buffers,
            held: self.held.as_ref().map(|held| {
                let per = 6 + self.inner_unknowns_per_particle();
                let lattice = self
                    .held_lattice
                    .as_ref()
                    .map(|spec| self.order.to_physical(spec.lattice.counts));
                HeldReport {
                    count: held.len(),
                    lattice,
                    unit_solves: if lattice.is_some() {
                        per
                    } else {
                        per * held.len()
                    },
                }
            }),
        }
    }

    /// Counters of the last call to `apply`.
    pub fn last_solve(&self) -> FcmSolveStats {
        self.stats
    }

    /// Cell counts of the grid.
    pub fn cells(&self) -> [usize; 3] {
        self.order.to_physical(self.grid.cells)
    }

    /// Cell counts of the grid in the order it is stored, the contiguous axis last (see
    /// `AxisOrder`): the layout its FFTs run on.
    pub fn storage_cells(&self) -> [usize; 3] {
        self.grid.cells
    }

    /// Grid spacing per axis.
    pub fn spacing(&self) -> [f64; 3] {
        self.order.to_physical(self.grid.spacing)
    }

    /// The fast split's plan (method Fast), None for the exact method.
    pub fn fast_plan(&self) -> Option<&FastPlan> {
        self.fast.as_ref()
    }

    /// The settings the backend was built with.
    pub fn settings(&self) -> &FcmSettings {
        &self.settings
    }

    /// The stresslet solve's tolerance now: the settings' one, or a looser one a
    /// constraint iterate asked for.
    fn stresslet_tolerance(&self) -> f64 {
        let own = self.settings.effective_stresslet_tolerance();
        self.relaxed_tolerance
            .map_or(own, |relaxed| relaxed.max(own))
    }

    /// Stresslet S_p of particle `p` from the last solve (zero without stresslets).
    pub fn stresslet(&self, p: usize) -> [[f64; 3]; 3] {
        let s = self.cg.solution();
        if self.settings.stresslets && s.len() >= (p + 1) * PER_PARTICLE {
            stresslet::matrix(&s[p * PER_PARTICLE..(p + 1) * PER_PARTICLE])
        } else {
            [[0.0; 3]; 3]
        }
    }

    /// Size every per-particle and per-block buffer for the current particles.
    fn size_buffers(&mut self) {
        let n = self.particles.radii.len();
        self.wrapped = vec![[0.0; 3]; n];
        self.sources = vec![Source::default(); n];
        self.moments = vec![Moments::default(); n];
        self.grid_moments = vec![Moments::default(); self.particles.grid_members.len()];
        self.fourier_moments = vec![Moments::default(); self.particles.fourier_members.len()];
        let (slab_blocks, slabs_per_block) = self.solver.slab_blocks();
        let (plane_blocks, planes_per_block) = self.solver.plane_blocks();
        // A particle meets at most min(window, slabs in the block) slabs of a block, so
        // this capacity holds any configuration and a solve never reallocates.
        let windows: Vec<usize> = self
            .particles
            .grid_stencils
            .iter()
            .map(|s| s.axes[0].len())
            .collect();
        let cells_x = self.grid.cells[0];
        let block_capacity = |b: usize| {
            let slabs = ((b + 1) * slabs_per_block).min(cells_x) - b * slabs_per_block;
            windows.iter().map(|&w| w.min(slabs)).sum::<usize>()
        };
        let widest_z = self
            .particles
            .grid_stencils
            .iter()
            .map(|s| s.axes[2].len())
            .max()
            .unwrap_or(0);
        self.slab_partials = (0..slab_blocks)
            .map(|b| SlabPartials {
                moments: Vec::with_capacity(block_capacity(b)),
                columns: vec![0.0; spread::interpolation_scratch_len(widest_z)],
            })
            .collect();
        let nf = self.particles.fourier_members.len();
        self.plane_partials = vec![vec![Moments::default(); planes_per_block * nf]; plane_blocks];
        self.cg_has_solution = false;
        self.cg = if self.settings.stresslets {
            Pcg::new(PER_PARTICLE * n)
        } else {
            Pcg::default()
        };
        self.cg_products = vec![
            0.0;
            if self.settings.stresslets {
                PER_PARTICLE * n
            } else {
                0
            }
        ];
    }

    /// Rebuild the stencils when the radii of the loads differ from the current ones
    /// (the grid stays as built).
    fn match_radii(&mut self, radii: &[f64]) -> Result<(), MobilityError> {
        if radii == self.particles.radii.as_slice() {
            return Ok(());
        }
        check_radii(radii).map_err(|(particle, radius)| MobilityError::NonFinite {
            particle,
            what: "radius (radii must be positive and finite)",
            value: radius.to_string(),
        })?;
        if let Some(plan) = &self.fast
            && let Some(particle) = radii.iter().position(|&a| a < plan.smallest_radius)
        {
            // The grid and the Laplacian correction were sized for the smallest radius.
            return Err(MobilityError::RadiusBelowGrid {
                backend: "fast FCM",
                particle,
                radius: radii[particle],
                smallest: plan.smallest_radius,
            });
        }
        self.particles = Particles::new(
            &self.grid,
            &self.settings,
            self.fast.as_ref(),
            radii,
            self.held_lattice.as_ref(),
        );
        self.size_buffers();
        Ok(())
    }

    /// Check `loads`, place the particles and set each one's force and torque source.
    fn load_sources(&mut self, loads: &Loads<'_>) -> Result<(), MobilityError> {
        check_loads(loads)?;
        self.match_radii(loads.radii)?;
        self.place(loads.positions);
        self.set_sources(loads);
        Ok(())
    }

    /// Set each particle's force and torque source from `loads`.
    fn set_sources(&mut self, loads: &Loads<'_>) {
        for (p, s) in self.sources.iter_mut().enumerate() {
            *s = Source::force_torque(loads.forces[p].into(), loads.torques[p].into())
                .to_storage(self.order);
        }
    }

    /// Wrap positions into the box and evaluate every stencil there.
    fn place(&mut self, positions: &[Vec3]) {
        let lengths = self.grid.lengths;
        for (w, p) in self.wrapped.iter_mut().zip(positions) {
            let storage = self.order.to_storage([p.x, p.y, p.z]);
            *w = [0, 1, 2].map(|s| wrap(storage[s], lengths[s]));
        }
        let grid = &self.grid;
        let wrapped = &self.wrapped;
        let parts = &mut self.particles;
        parts
            .grid_stencils
            .par_iter_mut()
            .zip(parts.grid_members.par_iter())
            .for_each(|(s, &p)| s.fill(grid, wrapped[p]));
        parts
            .fourier_stencils
            .par_iter_mut()
            .zip(parts.fourier_members.par_iter())
            .for_each(|(s, &p)| s.fill(wrapped[p]));
        if let Some(lattice) = &mut parts.lattice {
            let members = &parts.fourier_members;
            lattice.place(|f| wrapped[members[f]], lengths);
        }
        parts.incidence.rebuild(&parts.grid_stencils, grid.cells[0]);
    }

    /// One Stokes solve from `self.sources` to `self.moments`.
    fn solve_sources(&mut self) {
        let [nx, ny, nz] = self.grid.cells;
        let dv = self.grid.cell_volume();
        let (_, slabs_per_block) = self.solver.slab_blocks();
        let (_, planes_per_block) = self.solver.plane_blocks();
        let parts = &self.particles;
        let inc = &parts.incidence;
        for (b, partial) in self.slab_partials.iter_mut().enumerate() {
            let first = inc.slab_start[(b * slabs_per_block).min(nx)];
            let last = inc.slab_start[((b + 1) * slabs_per_block).min(nx)];
            partial.moments.clear();
            partial.moments.resize(last - first, Moments::default());
        }
        let nf = parts.fourier_members.len();
        let spread = slab_spreader(parts, &self.sources, &self.grid);
        let spread_spectral = plane_spreader(parts, &self.sources, &self.grid);
        let read_spectral = |kz: usize, planes: &[Complex64], acc: &mut Vec<Moments>| {
            let local = kz % planes_per_block;
            read_fourier(planes, kz, parts, &self.grid, |f, m| {
                acc[local * nf + f] = m
            });
        };
        let read = |i: usize, slab: &[f64], acc: &mut SlabPartials| {
            let first = inc.slab_start[(i / slabs_per_block) * slabs_per_block];
            for e in inc.slab_start[i]..inc.slab_start[i + 1] {
                let (p, t) = inc.entries[e];
                let stencil = &parts.grid_stencils[p];
                acc.moments[e - first] =
                    spread::interpolate_slab(slab, ny, nz, t, stencil, dv, &mut acc.columns);
            }
        };
        let nzc = self.grid.half_modes();
        match self.held.as_mut().filter(|held| held.active) {
            None => self.solver.solve(
                &spread,
                &spread_spectral,
                &read_spectral,
                &mut self.plane_partials,
                &read,
                &mut self.slab_partials,
            ),
            Some(held) => {
                let deferred = held.planes.min(nzc);
                self.solver.begin_deferred(
                    &spread,
                    &spread_spectral,
                    &read_spectral,
                    &mut self.plane_partials,
                    deferred,
                );
                for (h, &f) in held.fourier.iter().enumerate() {
                    let m = fourier_sum(&self.plane_partials, parts, f, planes_per_block, nzc)
                        .to_physical(self.order);
                    held.velocities[h] = Vec3::from(m.velocity);
                    held.angular_velocities[h] = Vec3::from(m.angular_velocity());
                    held.strains[h] = stresslet::coordinates(&m.gradient);
                }
                add_held_corrections(
                    held,
                    &self.sources,
                    self.order,
                    self.fast.is_some(),
                    self.grand.as_mut(),
                    &parts.corrections,
                );
                held.cancel(self.order);
                let held = &*held;
                let grid = &self.grid;
                let spread_held = |kz: usize, planes: &mut [Complex64]| {
                    let pairs = held.fourier.iter().copied().zip(&held.sources);
                    spread_fourier(planes, kz, parts, grid, pairs);
                };
                let read_held = |kz: usize, planes: &[Complex64], acc: &mut Vec<Moments>| {
                    let local = kz % planes_per_block;
                    read_fourier(planes, kz, parts, grid, |f, m| acc[local * nf + f] += m);
                };
                self.solver.finish_deferred(
                    &spread_held,
                    &read_held,
                    &mut self.plane_partials,
                    deferred,
                );
                self.solver.finish(&read, &mut self.slab_partials);
                // The spreaders borrow the sources; the hold's loads join them now.
                drop((spread, spread_spectral));
                for (h, source) in held.sources.iter().enumerate() {
                    self.sources[held.first + h] += *source;
                }
            }
        }
        // Sum each particle's partial moments in a fixed order (window order, plane order).
        let slab_partials = &self.slab_partials;
        self.grid_moments
            .par_iter_mut()
            .enumerate()
            .for_each(|(p, m)| {
                let stencil = &parts.grid_stencils[p];
                *m = Moments::default();
                for t in 0..stencil.axes[0].len() {
                    let e = inc.entry_of[inc.particle_start[p] + t];
                    let slab = (stencil.axes[0].start + t) % nx;
                    let block = slab / slabs_per_block;
                    *m += slab_partials[block].moments[e - inc.slab_start[block * slabs_per_block]];
                }
            });
        let plane_partials = &self.plane_partials;
        self.fourier_moments
            .par_iter_mut()
            .enumerate()
            .for_each(|(f, m)| {
                *m = fourier_sum(plane_partials, parts, f, planes_per_block, nzc);
            });
        for (p, route) in parts.routes.iter().enumerate() {
            self.moments[p] = match *route {
                Route::Grid(g) => self.grid_moments[g],
                Route::Fourier(f) => self.fourier_moments[f],
            }
            .to_physical(self.order);
        }
        if let Some(grand) = &mut self.grand {
            grand.add(&self.sources, self.order, &mut self.moments);
        }
        self.stats.stokes_solves += 1;
    }

    /// Hold the held particles in this call's solves when the loads end with them,
    /// building G_hh^{-1} first when they are new or moved (see `held`).
    fn begin_hold(&mut self, loads: &Loads<'_>) -> Result<(), MobilityError> {
        let Some(held) = &mut self.held else {
            return Ok(());
        };
        if !held.matches(loads.radii) {
            return Ok(());
        }
        held.first = loads.len() - held.len();
        held.rigid = self.given.is_some();
        held.fourier.clear();
        for route in &self.particles.routes[held.first..] {
            match *route {
                Route::Fourier(f) => held.fourier.push(f),
                Route::Grid(_) => return Ok(()),
            }
        }
        if !held.built_for(&loads.positions[held.first..]) {
            self.build_held_block(loads)?;
        }
        if let Some(held) = &mut self.held {
            held.active = true;
        }
        Ok(())
    }

    /// G_hh from 6H unit solves of the held particles (11H when they are rigid: unit
    /// stresslets too, and their strain rates as rows), one Stokes solve each with the
    /// fast split's corrections, inverted; the sources of `loads` are set again after.
    /// Held particles of one radius that fill a lattice (`held_lattice`) take the 6 (11)
    /// unit solves of one of them, and a block-circulant inverse.
    fn build_held_block(&mut self, loads: &Loads<'_>) -> Result<(), MobilityError> {
        let Some(held) = &self.held else {
            return Ok(());
        };
        let (count, first, per) = (held.len(), held.first, held.per_particle());
        let positions = &loads.positions[first..];
        let lattice = held_lattice(
            positions,
            &held.radii,
            self.order.to_physical(self.grid.lengths),
        );
        let stokes_solves = self.stats.stokes_solves;
        // The unit responses: one particle's, as a kernel by cell offset, or everyone's.
        enum Responses {
            Lattice(Lattice, Vec<DMatrix<f64>>),
            Dense(DMatrix<f64>),
        }
        let responses = match lattice {
            Some(lattice) => {
                let mut kernel = vec![DMatrix::zeros(per, per); count];
                for c in 0..per {
                    let response = self.held_unit_response(loads.len(), 0, c);
                    for (g, block) in (0..count).map(|g| (g, lattice.cell(g))) {
                        for r in 0..per {
                            kernel[block][(r, c)] = response[slot(g, r, count)];
                        }
                    }
                }
                Responses::Lattice(lattice, kernel)
            }
            None => {
                let mut block = DMatrix::zeros(per * count, per * count);
                for h in 0..count {
                    for c in 0..per {
                        let response = self.held_unit_response(loads.len(), h, c);
                        block.set_column(slot(h, c, count), &response);
                    }
                }
                Responses::Dense(block)
            }
        };
        self.stats.stokes_solves = stokes_solves;
        self.set_sources(loads);
        let held = self.held.as_mut().expect("held block checked above");
        let built = match responses {
            Responses::Lattice(lattice, kernel) => {
                held.set_lattice_block(lattice, &kernel, positions)
            }
            Responses::Dense(block) => held.set_block(block, positions),
        };
        if built {
            Ok(())
        } else {
            Err(MobilityError::PillarMobility { backend: "Fcm" })
        }
    }

    /// The held motion (rows in `held::slot` order) of one Stokes solve, with the fast
    /// split's corrections, of held particle `h`'s unit load `c` alone among
    /// `particles` particles.
    fn held_unit_response(&mut self, particles: usize, h: usize, c: usize) -> DVector<f64> {
        let held = self.held.as_ref().expect("held particles");
        let (count, first, rigid) = (held.len(), held.first, held.rigid);
        let mut unit = Vec3::zeros();
        let (force, torque) = match c {
            0..3 => {
                unit[c] = 1.0;
                (unit, Vec3::zeros())
            }
            3..6 => {
                unit[c - 3] = 1.0;
                (Vec3::zeros(), unit)
            }
            _ => (Vec3::zeros(), Vec3::zeros()),
        };
        self.sources.fill(Source::default());
        self.sources[first + h] =
            Source::force_torque(force.into(), torque.into()).to_storage(self.order);
        if c >= 6 {
            let mut coordinates = [0.0; PER_PARTICLE];
            coordinates[c - 6] = 1.0;
            add_stresslet(
                &mut self.sources[first + h],
                self.order,
                stresslet::matrix(&coordinates),
            );
        }
        self.solve_sources();
        let mut forces = vec![Vec3::zeros(); particles];
        let mut torques = vec![Vec3::zeros(); particles];
        forces[first + h] = force;
        torques[first + h] = torque;
        let per = if rigid { 6 + PER_PARTICLE } else { 6 };
        let mut response = DVector::zeros(per * count);
        for g in 0..count {
            let m = &self.moments[first + g];
            let (mut v, mut w) = (Vec3::from(m.velocity), Vec3::from(m.angular_velocity()));
            if let (Some(_), None) = (&self.fast, &self.grand) {
                let (dv, dw) = self
                    .particles
                    .corrections
                    .receiver(first + g, &forces, &torques);
                v += dv;
                w += dw;
            }
            for i in 0..3 {
                response[slot(g, i, count)] = v[i];
                response[slot(g, 3 + i, count)] = w[i];
            }
            if rigid {
                let strain = stresslet::coordinates(&m.gradient);
                for (i, value) in strain.into_iter().enumerate() {
                    response[slot(g, 6 + i, count)] = value;
                }
            }
        }
        response
    }

    /// Add the stresslets of the last solve to the sources (the flow field and the warm
    /// start of the stresslet iteration).
    fn add_last_stresslets(&mut self) {
        for p in 0..self.sources.len() {
            let stresslet = self.stresslet(p);
            add_stresslet(&mut self.sources[p], self.order, stresslet);
        }
    }

    /// Stresslets by conjugate gradients, folding each step's motion into `motion`. With
    /// `warm`, the first solve already carried the previous stresslets, so its moments give
    /// the residual b - A S_previous and the iteration continues from S_previous.
    fn solve_stresslets(&mut self, motion: &mut Motion, warm: bool) {
        let n = self.particles.radii.len();
        // Residual scale: the strain rates |V|/a and |Omega| of the motion itself, in the
        // preconditioned norm (sum of self-resistance times squared strain).
        let mut scale2 = 0.0;
        for p in 0..n {
            let a = self.particles.radii[p];
            let resistance = stresslet::self_resistance(self.viscosity, a);
            let m = &self.moments[p];
            let v2: f64 = m.velocity.iter().map(|v| v * v).sum();
            let w2: f64 = m.angular_velocity().iter().map(|w| w * w).sum();
            scale2 += resistance * (v2 / (a * a) + w2);
            self.cg.preconditioner_mut()[p * PER_PARTICLE..(p + 1) * PER_PARTICLE].fill(resistance);
            // rhs b = <B, int E(u_FT) Xi> = -<B, W_FT>.
            let c = stresslet::coordinates(&self.moments[p].gradient);
            for (rhs, v) in self.cg.rhs_mut()[p * PER_PARTICLE..(p + 1) * PER_PARTICLE]
                .iter_mut()
                .zip(c)
            {
                *rhs = -v;
            }
        }
        self.cg
            .begin(self.stresslet_tolerance(), scale2.sqrt(), warm);
        while !self.cg.converged() && self.cg.iterations() < self.settings.stresslet_max_iterations
        {
            for p in 0..n {
                let d = &self.cg.direction()[p * PER_PARTICLE..(p + 1) * PER_PARTICLE];
                self.sources[p] = Source::stresslet(stresslet::matrix(d)).to_storage(self.order);
            }
            self.solve_sources();
            for p in 0..n {
                let c = stresslet::coordinates(&self.moments[p].gradient);
                self.cg_products[p * PER_PARTICLE..(p + 1) * PER_PARTICLE].copy_from_slice(&c);
            }
            let alpha = self.cg.advance(&self.cg_products);
            for p in 0..n {
                let m = &self.moments[p];
                motion.velocities[p] += Vec3::from(m.velocity) * alpha;
                motion.angular_velocities[p] += Vec3::from(m.angular_velocity()) * alpha;
            }
            if let Some(held) = self.held.as_mut().filter(|held| held.active) {
                for h in 0..held.len() {
                    held.forces[h] += held.solve_forces[h] * alpha;
                    held.torques[h] += held.solve_torques[h] * alpha;
                }
            }
        }
        self.stats.stresslet_iterations = self.cg.iterations();
        self.stats.stresslet_residual = self.cg.relative_residual();
        self.stats.stresslet_converged = self.cg.converged();
        self.stats.stresslet_warm_start = warm;
        self.cg_has_solution = true;
    }
}

impl Fcm {
    /// One Stokes solve of forces, torques and the given stresslets together, without the
    /// rigidity iteration: a column set of the grand mobility. Writes V and Omega into
    /// `motion` and returns each particle's int E(u) Xi = -sym W (MODEL.md section 3).
    /// None for method Fast built without stresslets, whose dipole envelopes are sized for
    /// torques only.
    pub fn grand_apply(
        &mut self,
        loads: &Loads<'_>,
        stresslets: &[[[f64; 3]; 3]],
        motion: &mut Motion,
    ) -> Option<Result<Vec<[[f64; 3]; 3]>, MobilityError>> {
        if self.fast.is_some() && self.grand.is_none() {
            return None;
        }
        Some(self.grand_solve(loads, stresslets, motion))
    }

    fn grand_solve(
        &mut self,
        loads: &Loads<'_>,
        stresslets: &[[[f64; 3]; 3]],
        motion: &mut Motion,
    ) -> Result<Vec<[[f64; 3]; 3]>, MobilityError> {
        if stresslets.len() != loads.len() {
            return Err(MobilityError::LengthMismatch {
                positions: loads.len(),
                other: stresslets.len(),
                what: "stresslets",
            });
        }
        self.load_sources(loads)?;
        if let (Some(plan), Some(grand)) = (&self.fast, &mut self.grand) {
            let lengths = self.order.to_physical(self.grid.lengths);
            grand.rebuild(plan, self.viscosity, lengths, loads.positions, loads.radii);
        }
        for (source, s) in self.sources.iter_mut().zip(stresslets) {
            add_stresslet(source, self.order, *s);
        }
        self.solve_sources();
        motion.reset(loads.len());
        let mut strains = Vec::with_capacity(loads.len());
        for (p, m) in self.moments.iter().enumerate() {
            motion.velocities[p] = Vec3::from(m.velocity);
            motion.angular_velocities[p] = Vec3::from(m.angular_velocity());
            let w = &m.gradient;
            strains.push([0, 1, 2].map(|a| [0, 1, 2].map(|b| -0.5 * (w[a][b] + w[b][a]))));
        }
        Ok(strains)
    }
}

impl Fcm {
    /// The fluid velocity on the grid nodes for `loads` (with the stresslets of the last
    /// solve, which must have been of the same loads): every node, or the node plane
    /// nearest `plane_z`. One Stokes solve, whose real-space velocity is read slab by slab
    /// instead of being interpolated at the particles.
    pub fn flow_field(
        &mut self,
        loads: &Loads<'_>,
        plane_z: Option<f64>,
    ) -> Result<FlowField, MobilityError> {
        self.load_sources(loads)?;
        // Add the stresslets of the last solve of these loads (zero without them).
        self.add_last_stresslets();
        let cells = self.cells();
        let spacing = self.spacing();
        let plane = plane_z.map(|z| {
            let cell = (wrap(z, cells[2] as f64 * spacing[2]) / spacing[2]).round() as usize;
            cell % cells[2]
        });
        let [_, ny, nz] = self.grid.cells;
        let order = self.order;
        let spread = slab_spreader(&self.particles, &self.sources, &self.grid);
        let spread_spectral = plane_spreader(&self.particles, &self.sources, &self.grid);
        let (blocks, _) = self.solver.slab_blocks();
        let (plane_blocks, _) = self.solver.plane_blocks();
        let mut nodes: Vec<Vec<([usize; 3], [f64; 3])>> = vec![Vec::new(); blocks];
        let read = |i: usize, slab: &[f64], out: &mut Vec<([usize; 3], [f64; 3])>| {
            for j in 0..ny {
                for k in 0..nz {
                    let node = order.to_physical([i, j, k]);
                    if plane.is_some_and(|z| node[2] != z) {
                        continue;
                    }
                    let at = j * nz + k;
                    let u = [0, 1, 2].map(|c| slab[c * ny * nz + at]);
                    out.push((node, order.to_physical(u)));
                }
            }
        };
        self.solver.solve(
            &spread,
            &spread_spectral,
            &|_, _, _: &mut ()| {},
            &mut vec![(); plane_blocks],
            &read,
            &mut nodes,
        );
        self.stats.stokes_solves += 1;
        let mut nodes: Vec<_> = nodes.into_iter().flatten().collect();
        nodes.sort_by_key(|(node, _)| *node);
        Ok(FlowField {
            cells,
            spacing,
            nodes,
        })
    }
}

impl Mobility for Fcm {
    fn name(&self) -> &'static str {
        "Fcm"
    }

    /// Rigid beads in the model when the solve makes them rigid (stresslets).
    fn default_jacobian_model(&self) -> InitialJacobianSpec {
        if self.settings.stresslets {
            InitialJacobianSpec::RigidFcm
        } else {
            InitialJacobianSpec::Rpy
        }
    }

    /// Each step's positions change the grid mobility enough that a fresh Jacobian pays,
    /// unless the step carries the stresslets: one Stokes solve per iterate then costs
    /// less than the larger model (on the paper's lattice, 0.6 periods: 5.70 s with a
    /// fresh model every step, 4.38, 4.25, 4.38 and 4.33 s with reuse over 2, 3, 4 and 6
    /// steps).
    fn default_jacobian_reuse_steps(&self) -> usize {
        if self.inner_unknowns_per_particle() > 0 {
            3
        } else {
            1
        }
    }

    fn report(&self) -> Option<String> {
        Some(Fcm::report(self).to_string().trim_end().to_string())
    }

    fn take_solve_stats(&mut self) -> SolveStats {
        std::mem::take(&mut self.pending)
    }

    fn solve_tolerance(&self) -> f64 {
        if self.settings.stresslets && self.given.is_none() {
            self.stresslet_tolerance()
        } else {
            0.0
        }
    }

    fn every_periodic_image(&self) -> bool {
        true
    }

    fn relax_solve_tolerance(&mut self, tolerance: Option<f64>) {
        if self.settings.stresslet_inexact_early_iterates {
            self.relaxed_tolerance = tolerance;
        }
    }

    fn warm_state(&self) -> Option<WarmState> {
        (self.settings.stresslets && self.cg_has_solution).then(|| WarmState {
            radii: self.particles.radii.clone(),
            unknowns: self.cg.solution().to_vec(),
        })
    }

    fn set_warm_state(&mut self, state: &WarmState) {
        if !self.settings.stresslets || state.unknowns.len() != PER_PARTICLE * state.radii.len() {
            return;
        }
        if self.match_radii(&state.radii).is_ok() {
            self.cg.set_solution(&state.unknowns);
            self.cg_has_solution = true;
        }
    }

    fn flow_field(
        &mut self,
        loads: &Loads<'_>,
        plane_z: Option<f64>,
    ) -> Option<Result<FlowField, MobilityError>> {
        Some(Fcm::flow_field(self, loads, plane_z))
    }

    fn hold_in_solve(&mut self, held_radii: &[f64], held_centres: &[Vec3]) -> bool {
        if held_radii.is_empty() {
            return false;
        }
        let lattice = held_lattice(
            held_centres,
            held_radii,
            self.order.to_physical(self.grid.lengths),
        );
        let cut = cutoff_in_sigmas(truncation(&self.settings, self.fast.as_ref()));
        let mut planes = 0;
        for &a in held_radii {
            let sigmas = envelope_widths(self.fast.as_ref(), a);
            let plan = StencilPlan::new(&self.grid, &self.settings, cut, sigmas, lattice.is_some());
            match plan.fourier_modes {
                Some(modes) => planes = planes.max(modes[2] + 1),
                None => return false,
            }
        }
        let order = self.order;
        let spec = lattice.map(|lattice| HeldLatticeSpec {
            radius: held_radii[0],
            lattice: lattice.permuted(|axes| order.to_storage(axes)),
        });
        if spec.is_some() || self.held_lattice.is_some() {
            self.held_lattice = spec;
            let radii = self.particles.radii.clone();
            self.particles = Particles::new(
                &self.grid,
                &self.settings,
                self.fast.as_ref(),
                &radii,
                self.held_lattice.as_ref(),
            );
            self.size_buffers();
        }
        self.held = Some(HeldBlock::new(held_radii, planes));
        true
    }

    fn inner_unknowns_per_particle(&self) -> usize {
        if self.settings.stresslets && self.settings.stresslets_in_step {
            PER_PARTICLE
        } else {
            0
        }
    }

    /// B4 = (xz + zx)/sqrt2 and B5 = (yz + zy)/sqrt2.
    fn out_of_plane_inner(&self) -> &'static [usize] {
        &[3, 4]
    }

    fn inner_resistance(&self, radius: f64) -> f64 {
        stresslet::self_resistance(self.viscosity, radius)
    }

    fn give_inner_unknowns(&mut self, unknowns: Option<&[f64]>) {
        match unknowns.filter(|_| self.settings.stresslets) {
            Some(unknowns) => {
                let given = self.given.get_or_insert_with(Vec::new);
                given.clear();
                given.extend_from_slice(unknowns);
            }
            None => self.given = None,
        }
    }

    fn inner_residuals(&self) -> Option<&[f64]> {
        self.strain_residuals.as_deref()
    }

    fn held_loads(&self) -> Option<(&[Vec3], &[Vec3])> {
        self.held
            .as_ref()
            .filter(|held| held.held_last)
            .map(|held| (&held.forces[..], &held.torques[..]))
    }

    fn apply(&mut self, loads: &Loads<'_>, motion: &mut Motion) -> Result<(), MobilityError> {
        let result = self.held_apply(loads, motion);
        if let Some(held) = &mut self.held {
            held.held_last = held.active && result.is_ok();
            held.active = false;
        }
        result
    }
}

impl Fcm {
    /// `Mobility::apply`, with the held particles (if any, and if the loads end with
    /// them) held inside every Stokes solve.
    fn held_apply(&mut self, loads: &Loads<'_>, motion: &mut Motion) -> Result<(), MobilityError> {
        self.stats = FcmSolveStats {
            stresslet_converged: true,
            ..FcmSolveStats::default()
        };
        self.strain_residuals = None;
        self.load_sources(loads)?;
        // The fast split's near-field blocks of these positions, before the solve reads
        // the held particles' rows of them.
        let lengths = self.order.to_physical(self.grid.lengths);
        match (&self.fast, &mut self.grand) {
            (Some(plan), Some(grand)) => {
                grand.rebuild(plan, self.viscosity, lengths, loads.positions, loads.radii)
            }
            (Some(plan), None) => self.particles.corrections.update(
                plan,
                self.viscosity,
                lengths,
                loads.positions,
                loads.radii,
            ),
            (None, _) => {}
        }
        self.begin_hold(loads)?;
        if let Some(given) = self.given.take() {
            let solved = self.given_solve(loads, &given, motion);
            self.given = Some(given);
            return solved;
        }
        let warm =
            self.settings.stresslets && self.settings.stresslet_warm_start && self.cg_has_solution;
        if warm {
            self.add_last_stresslets();
        }
        self.solve_sources();
        motion.reset(loads.len());
        for (p, m) in self.moments.iter().enumerate() {
            motion.velocities[p] = Vec3::from(m.velocity);
            motion.angular_velocities[p] = Vec3::from(m.angular_velocity());
        }
        let mut held = self.held.as_mut().filter(|held| held.active);
        if let Some(held) = held.as_mut() {
            held.forces.copy_from_slice(&held.solve_forces);
            held.torques.copy_from_slice(&held.solve_torques);
        }
        // Without stresslets the fast split corrects the motion; with them `solve_sources`
        // already corrected every moment.
        if let (Some(_), None) = (&self.fast, &self.grand) {
            let corrections = &self.particles.corrections;
            match held {
                None => corrections.apply(loads.forces, loads.torques, motion),
                Some(held) => {
                    // The held particles' loads are the given ones plus the hold's.
                    held.all_forces.clear();
                    held.all_forces.extend_from_slice(loads.forces);
                    held.all_torques.clear();
                    held.all_torques.extend_from_slice(loads.torques);
                    for h in 0..held.len() {
                        held.all_forces[held.first + h] += held.forces[h];
                        held.all_torques[held.first + h] += held.torques[h];
                    }
                    corrections.apply(&held.all_forces, &held.all_torques, motion);
                }
            }
        }
        if self.settings.stresslets {
            self.solve_stresslets(motion, warm);
            self.pending.iterations += self.stats.stresslet_iterations;
            if !self.stats.stresslet_converged {
                return Err(MobilityError::NotConverged {
                    backend: "Fcm",
                    solve: "stresslet",
                    iterations: self.stats.stresslet_iterations,
                    residual: self.stats.stresslet_residual,
                    tolerance: self.stresslet_tolerance(),
                });
            }
        }
        Ok(())
    }
}

impl Fcm {
    /// One Stokes solve with the stresslet coordinates of the moving particles (the first
    /// `given.len() / 5` of the loads) given and the held ones made rigid inside it: the
    /// motion, and every particle's strain-rate coordinates W_p in `strain_residuals`
    /// (zero at the solution of the rigidity condition; the held ones are zero to
    /// round-off). The stresslets used become the warm state.
    fn given_solve(
        &mut self,
        loads: &Loads<'_>,
        given: &[f64],
        motion: &mut Motion,
    ) -> Result<(), MobilityError> {
        let n = loads.len();
        let held = self.held.as_ref().filter(|held| held.active);
        let moving = n - held.map_or(0, HeldBlock::len);
        if given.len() != PER_PARTICLE * moving {
            return Err(MobilityError::LengthMismatch {
                positions: moving,
                other: given.len() / PER_PARTICLE,
                what: "given stresslets (of the particles not held)",
            });
        }
        for (p, s) in given.chunks_exact(PER_PARTICLE).enumerate() {
            add_stresslet(&mut self.sources[p], self.order, stresslet::matrix(s));
        }
        self.solve_sources();
        motion.reset(n);
        let mut solution = vec![0.0; PER_PARTICLE * n];
        solution[..given.len()].copy_from_slice(given);
        let mut residuals = vec![0.0; PER_PARTICLE * n];
        for (p, m) in self.moments.iter().enumerate() {
            motion.velocities[p] = Vec3::from(m.velocity);
            motion.angular_velocities[p] = Vec3::from(m.angular_velocity());
            residuals[p * PER_PARTICLE..(p + 1) * PER_PARTICLE]
                .copy_from_slice(&stresslet::coordinates(&m.gradient));
        }
        if let Some(held) = self.held.as_mut().filter(|held| held.active) {
            held.forces.copy_from_slice(&held.solve_forces);
            held.torques.copy_from_slice(&held.solve_torques);
            for (h, s) in held.solve_stresslets.iter().enumerate() {
                let at = (held.first + h) * PER_PARTICLE;
                solution[at..at + PER_PARTICLE].copy_from_slice(s);
            }
        }
        self.cg.set_solution(&solution);
        self.cg_has_solution = true;
        self.strain_residuals = Some(residuals);
        Ok(())
    }
}

/// Add the stresslet S (physical axes) to a source's dipole (storage axes of `order`).
fn add_stresslet(source: &mut Source, order: AxisOrder, stresslet: [[f64; 3]; 3]) {
    *source += Source::stresslet(stresslet).to_storage(order);
}

/// The real-space spreading callback of a solve of `sources`: each slab's Gaussians.
fn slab_spreader<'a>(
    parts: &'a Particles,
    sources: &'a [Source],
    grid: &Grid,
) -> impl Fn(usize, &mut [f64]) + Sync + 'a {
    let [_, ny, nz] = grid.cells;
    move |i: usize, slab: &mut [f64]| {
        for &(p, t) in parts.incidence.slab(i) {
            spread::spread_slab(
                slab,
                ny,
                nz,
                t,
                &parts.grid_stencils[p],
                &sources[parts.grid_members[p]],
            );
        }
    }
}

/// The Fourier-space spreading callback of a solve of `sources`: each kz-plane's
/// factors of the particles spread spectrally.
fn plane_spreader<'a>(
    parts: &'a Particles,
    sources: &'a [Source],
    grid: &'a Grid,
) -> impl Fn(usize, &mut [Complex64]) + Sync + 'a {
    move |kz: usize, planes: &mut [Complex64]| {
        let pairs = parts
            .fourier_members
            .iter()
            .enumerate()
            .map(|(f, &p)| (f, &sources[p]));
        spread_fourier(planes, kz, parts, grid, pairs);
    }
}

/// Spread onto kz-plane `kz` the given (Fourier stencil index, source) pairs; members of
/// a lattice on it are spread together (`lattice_spread`).
fn spread_fourier<'s>(
    planes: &mut [Complex64],
    kz: usize,
    parts: &Particles,
    grid: &Grid,
    pairs: impl Iterator<Item = (usize, &'s Source)>,
) {
    let [nx, ny, _] = grid.cells;
    let inverse_volume = 1.0 / grid.cell_volume();
    let lattice = parts.lattice.as_ref().and_then(FourierLattice::placed);
    let mut lattice_sources = lattice.map(|l| vec![Source::default(); l.members().len()]);
    for (f, source) in pairs {
        if let (Some(cell), Some(by_cell)) =
            (lattice.and_then(|l| l.cell(f)), lattice_sources.as_mut())
        {
            by_cell[cell] = *source;
            continue;
        }
        spread::spread_plane(
            planes,
            nx,
            ny,
            kz,
            &parts.fourier_stencils[f],
            source,
            inverse_volume,
        );
    }
    if let (Some(lattice), Some(by_cell)) = (lattice, lattice_sources) {
        lattice.spread_plane(
            planes,
            [nx, ny],
            kz,
            &parts.fourier_stencils,
            &by_cell,
            inverse_volume,
        );
    }
}

/// The moments of every Fourier-space particle (`emit(f, moments)`) from kz-plane `kz`
/// of the velocity spectrum, weighted by `plane_weight`; members of a lattice on it
/// are read together (`lattice_spread`).
fn read_fourier(
    planes: &[Complex64],
    kz: usize,
    parts: &Particles,
    grid: &Grid,
    mut emit: impl FnMut(usize, Moments),
) {
    let [nx, ny, nz] = grid.cells;
    let weight = plane_weight(kz, nz);
    let lattice = parts.lattice.as_ref().and_then(FourierLattice::placed);
    for (f, stencil) in parts.fourier_stencils.iter().enumerate() {
        if lattice.and_then(|l| l.cell(f)).is_none() {
            emit(f, spread::read_plane(planes, nx, ny, kz, stencil, weight));
        }
    }
    if let Some(lattice) = lattice {
        lattice.read_plane(planes, [nx, ny], kz, &parts.fourier_stencils, weight, emit);
    }
}

/// The weight of kz-plane `kz` in a read of the half spectrum: the projection already
/// divided by N, so the plane holds the coefficients of u(x) = sum_k u_k exp(i k x), and
/// planes 0 < kz < nz/2 stand for -kz too.
fn plane_weight(kz: usize, nz: usize) -> f64 {
    let own_conjugate = kz == 0 || (nz.is_multiple_of(2) && kz == nz / 2);
    if own_conjugate { 1.0 } else { 2.0 }
}

/// The moments of Fourier-space particle `f` (storage axes): its partial moments summed
/// in plane order.
fn fourier_sum(
    plane_partials: &[Vec<Moments>],
    parts: &Particles,
    f: usize,
    planes_per_block: usize,
    half_modes: usize,
) -> Moments {
    let nf = parts.fourier_members.len();
    let mut m = Moments::default();
    for kz in 0..parts.fourier_stencils[f].axes[2]
        .modes
        .len()
        .min(half_modes)
    {
        m += plane_partials[kz / planes_per_block][(kz % planes_per_block) * nf + f];
    }
    m
}

/// Add the fast split's near-field corrections (`fast`) from `sources` to the held
/// particles' motion in `held`, from the blocks of the current positions.
fn add_held_corrections(
    held: &mut HeldBlock,
    sources: &[Source],
    order: AxisOrder,
    fast: bool,
    grand: Option<&mut GrandCorrections>,
    corrections: &fast::Corrections,
) {
    if !fast {
        return;
    }
    match grand {
        Some(grand) => {
            held.row_moments.fill(Moments::default());
            grand.add_rows(sources, order, &mut held.row_moments, held.first);
            for (h, m) in held.row_moments.iter().enumerate() {
                held.velocities[h] += Vec3::from(m.velocity);
                held.angular_velocities[h] += Vec3::from(m.angular_velocity());
                let w = stresslet::coordinates(&m.gradient);
                held.strains[h].iter_mut().zip(w).for_each(|(s, w)| *s += w);
            }
        }
        None => {
            held.all_forces.clear();
            held.all_torques.clear();
            for source in sources {
                let (force, torque) = held::force_and_torque(source, order);
                held.all_forces.push(force);
                held.all_torques.push(torque);
            }
            for h in 0..held.len() {
                let (v, w) =
                    corrections.receiver(held.first + h, &held.all_forces, &held.all_torques);
                held.velocities[h] += v;
                held.angular_velocities[h] += w;
            }
        }
    }
}

/// The first radius that is not positive and finite, with its index.
fn check_radii(radii: &[f64]) -> Result<(), (usize, f64)> {
    match radii.iter().position(|&a| !(a.is_finite() && a > 0.0)) {
        Some(i) => Err((i, radii[i])),
        None => Ok(()),
    }
}

/// Coordinate `y` wrapped into [0, length).
fn wrap(y: f64, length: f64) -> f64 {
    let w = y.rem_euclid(length);
    if w >= length { 0.0 } else { w }
}
