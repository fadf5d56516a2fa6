//! The hydrodynamics interface every backend implements (MODEL.md section 3): given the
//! particles' positions, radii, forces and torques, return their velocities and angular
//! velocities. The grand mobility is linear in the loads, so a backend is a linear map
//! that may depend nonlinearly on positions. Backends own their workspace (FFT plans,
//! grids, scratch) and reuse it on every call; the constraint solve calls `apply` once
//! per iteration, so this is the hot path of a run.

use crate::Vec3;
pub use crate::scene::schema::InitialJacobianSpec;
use nalgebra::DMatrix;
use thiserror::Error;

/// The fluid velocity at grid nodes.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowField {
    /// Cells per axis (x, y, z).
    pub cells: [usize; 3],
    /// Grid spacing per axis: node (i, j, k) sits at (i dx, j dy, k dz).
    pub spacing: [f64; 3],
    /// Each sampled node's indices and velocity, in (i, j, k) order.
    pub nodes: Vec<([usize; 3], [f64; 3])>,
}

/// What a backend will allocate for a scene, known before it is built (for the memory
/// check that runs before any allocation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MemoryEstimate {
    /// Bytes of the backend's own workspace (grids, spectra, scratch), saturating.
    pub bytes: u64,
    /// Nodes per axis of the grid its flow field is sampled on, for a backend with one.
    pub grid: Option<[u64; 3]>,
}

/// Loads on every particle of one mobility solve, in the engine's fixed particle order.
#[derive(Debug, Clone, Copy)]
pub struct Loads<'a> {
    /// Particle centres, unwrapped (backends with a periodic box wrap them themselves).
    pub positions: &'a [Vec3],
    /// Particle radii a_p.
    pub radii: &'a [f64],
    /// Total external force on each particle (everything but the hydrodynamic drag).
    pub forces: &'a [Vec3],
    /// Total external torque on each particle.
    pub torques: &'a [Vec3],
}

impl Loads<'_> {
    /// Number of particles in the solve.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether the solve has no particles.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }
}

/// Rigid-body motion of every particle: the result of one mobility solve.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Motion {
    /// Translational velocity V_p.
    pub velocities: Vec<Vec3>,
    /// Angular velocity Omega_p.
    pub angular_velocities: Vec<Vec3>,
}

impl Motion {
    /// Zeroed motion for `n` particles.
    pub fn zeros(n: usize) -> Self {
        Self {
            velocities: vec![Vec3::zeros(); n],
            angular_velocities: vec![Vec3::zeros(); n],
        }
    }

    /// Resize to `n` particles and zero every entry, keeping the allocation.
    pub fn reset(&mut self, n: usize) {
        self.velocities.clear();
        self.velocities.resize(n, Vec3::zeros());
        self.angular_velocities.clear();
        self.angular_velocities.resize(n, Vec3::zeros());
    }
}

/// Why a mobility solve could not be carried out.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MobilityError {
    /// Two particles overlap in a way the backend has no formula for.
    #[error(
        "particles {first} and {second} overlap (separation {separation:.6} < {contact:.6}) \
         and the {backend} backend has no overlap form for unequal radii"
    )]
    UnsupportedOverlap {
        backend: &'static str,
        first: usize,
        second: usize,
        separation: f64,
        contact: f64,
    },
    /// A particle's position or load is not finite.
    #[error("particle {particle} has a non-finite {what} ({value})")]
    NonFinite {
        particle: usize,
        what: &'static str,
        value: String,
    },
    /// A particle is smaller than the backend's grid was sized for.
    #[error(
        "particle {particle} has radius {radius}, below the smallest radius {smallest} the \
         {backend} grid was built for"
    )]
    RadiusBelowGrid {
        backend: &'static str,
        particle: usize,
        radius: f64,
        smallest: f64,
    },
    /// The pillar-pillar block of the mobility is not positive definite.
    #[error("the {backend} pillar-pillar mobility is not positive definite (pillars too close?)")]
    PillarMobility { backend: &'static str },
    /// The held-pillar corrections did not stop the pillars.
    #[error(
        "held pillars still slip at {relative_slip:.3e} of the fastest particle's speed after \
         {solves} solves"
    )]
    PillarsNotHeld { relative_slip: f64, solves: usize },
    /// The backend has no grid to sample a flow field on.
    #[error("the {backend} backend has no grid to sample the flow on (flow output needs Fcm)")]
    NoFlowField { backend: &'static str },
    /// A backend's own iterative solve stopped at its iteration limit above tolerance.
    #[error(
        "the {backend} {solve} solve did not converge in {iterations} iterations (relative \
         residual {residual:.3e} > tolerance {tolerance:.1e}); raise its iteration limit or \
         tolerance in the scene's hydrodynamics settings"
    )]
    NotConverged {
        backend: &'static str,
        solve: &'static str,
        iterations: usize,
        residual: f64,
        tolerance: f64,
    },
    /// The loads' slices disagree in length.
    #[error("mobility solve got {positions} positions but {other} {what}")]
    LengthMismatch {
        positions: usize,
        other: usize,
        what: &'static str,
    },
}

/// A backend's warm start: the inner unknowns of its last solve and the radii of the
/// particles they belong to.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct WarmState {
    /// Radii of the particles of the solve, in order.
    pub radii: Vec<f64>,
    /// The inner unknowns (FCM: 5 stresslet coordinates per particle).
    pub unknowns: Vec<f64>,
}

/// Work a backend's own iterative solves took (FCM's stresslet conjugate gradients),
/// summed over the solves since it was last taken; zero for direct backends.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SolveStats {
    /// Inner iterations (stresslet conjugate-gradient steps).
    pub iterations: usize,
}

/// A hydrodynamic mobility: (F, T) -> (V, Omega) for a set of particles. Besides the
/// solve, a backend answers for its own defaults (the Jacobian model and how long an
/// inverted Jacobian is reused), its `wormsim check` report and its solve statistics.
pub trait Mobility: Send + Sync {
    /// Short name used in reports and errors ("LocalDrag", "Rpy", "Fcm").
    fn name(&self) -> &'static str;

    /// The mobility the `Auto` initial Jacobian models each worm with.
    fn default_jacobian_model(&self) -> InitialJacobianSpec {
        InitialJacobianSpec::Rpy
    }

    /// Whether a particle feels every periodic image of the others (a periodic kernel,
    /// as FCM's) rather than only the nearest one; the Jacobian model holds the pillar
    /// images the same way.
    fn every_periodic_image(&self) -> bool {
        false
    }

    /// Steps an inverted initial Jacobian may serve when the scene does not say.
    fn default_jacobian_reuse_steps(&self) -> usize {
        20
    }

    /// What the backend resolved its settings to, for `wormsim check` (none for
    /// backends without settings).
    fn report(&self) -> Option<String> {
        None
    }

    /// The inner-solve work since the last call (for the `steps/` table).
    fn take_solve_stats(&mut self) -> SolveStats {
        SolveStats::default()
    }

    /// Relative accuracy of one solve's motion: 0 for a backend whose solve is a fixed
    /// linear map of the loads to round-off, the inner tolerance for one that iterates
    /// (FCM's stresslets). The held-pillar iteration stops at a slip tied to it.
    fn solve_tolerance(&self) -> f64 {
        0.0
    }

    /// Let the inner solves that follow stop at `tolerance` where it is looser than the
    /// backend's own (`None`: the backend's own again), for early constraint iterates
    /// whose residual is far above what that accuracy matters for. A backend without
    /// inner solves ignores it.
    fn relax_solve_tolerance(&mut self, _tolerance: Option<f64>) {}

    /// What the next solve starts from besides the loads (FCM's stresslets of the last
    /// solve, its warm start), so that a restored run continues exactly; None when the
    /// backend keeps nothing between solves.
    fn warm_state(&self) -> Option<WarmState> {
        None
    }

    /// Restore what `warm_state` returned (a state of other particles is ignored).
    fn set_warm_state(&mut self, _state: &WarmState) {}

    /// Hold particles of `held_radii`, at `held_centres`, still inside every later solve
    /// whose loads end with more particles than these and the last of them of these
    /// radii (held pillars): the backend finds their forces and torques within the solve
    /// itself, so that V = Omega = 0 for them costs no further solve. False when the
    /// backend cannot; the caller then holds them with extra solves.
    fn hold_in_solve(&mut self, _held_radii: &[f64], _held_centres: &[Vec3]) -> bool {
        false
    }

    /// Inner unknowns per particle (FCM's five stresslet coordinates) that a caller may
    /// carry in its own nonlinear iteration instead of the backend's inner solve
    /// (`give_inner_unknowns`); 0 when the backend has none or keeps them to itself.
    fn inner_unknowns_per_particle(&self) -> usize {
        0
    }

    /// Which of a particle's inner unknowns belong to motion out of the xy-plane (FCM:
    /// the xz and yz stresslet coordinates), which planar motion keeps at zero.
    fn out_of_plane_inner(&self) -> &'static [usize] {
        &[]
    }

    /// The inner unknowns per unit of their own residual for an isolated particle of
    /// `radius` (FCM: S = 20 pi eta a^3 W / 3), the scale a caller gives them.
    fn inner_resistance(&self, _radius: f64) -> f64 {
        1.0
    }

    /// Solve the calls that follow with these inner unknowns given (those of the loads'
    /// particles that are not held inside the solve, `inner_unknowns_per_particle` each)
    /// instead of solving for them, or solve for them again (None). After such a solve
    /// `inner_residuals` gives the conditions they must meet. A backend without inner
    /// unknowns ignores it.
    fn give_inner_unknowns(&mut self, _unknowns: Option<&[f64]>) {}

    /// The residuals of the inner conditions after the last solve with given inner
    /// unknowns, per particle of its loads (FCM: the Xi-weighted strain-rate coordinates
    /// W_p, zero for rigid particles); None after any other solve.
    fn inner_residuals(&self) -> Option<&[f64]> {
        None
    }

    /// The forces and torques the hold added to the held particles (those the loads
    /// gave them not included) in the last solve, or None when it held none.
    fn held_loads(&self) -> Option<(&[Vec3], &[Vec3])> {
        None
    }

    /// Solve the mobility problem, overwriting `motion` (resized to the particle count).
    fn apply(&mut self, loads: &Loads<'_>, motion: &mut Motion) -> Result<(), MobilityError>;

    /// The fluid velocity on the backend's grid for `loads` (all nodes, or the plane of
    /// nodes nearest `plane_z`), for backends that solve on a grid; `None` otherwise.
    fn flow_field(
        &mut self,
        _loads: &Loads<'_>,
        _plane_z: Option<f64>,
    ) -> Option<Result<FlowField, MobilityError>> {
        None
    }
}

/// Check that the slices of `loads` agree in length and hold finite values.
pub fn check_loads(loads: &Loads<'_>) -> Result<(), MobilityError> {
    let n = loads.positions.len();
    for (other, what) in [
        (loads.radii.len(), "radii"),
        (loads.forces.len(), "forces"),
        (loads.torques.len(), "torques"),
    ] {
        if other != n {
            return Err(MobilityError::LengthMismatch {
                positions: n,
                other,
                what,
            });
        }
    }
    for p in 0..n {
        for (v, what) in [
            (loads.positions[p], "position"),
            (loads.forces[p], "force"),
            (loads.torques[p], "torque"),
        ] {
            if !v.iter().all(|c| c.is_finite()) {
                return Err(MobilityError::NonFinite {
                    particle: p,
                    what,
                    value: format!("{:?}", v.as_slice()),
                });
            }
        }
    }
    Ok(())
}

/// The grand mobility as a dense 6N x 6N matrix, column by column (one solve each).
/// Unknowns are ordered (F_0 .. F_{N-1}, tau_0 .. tau_{N-1}) and rows
/// (V_0 .. V_{N-1}, Omega_0 .. Omega_{N-1}).
pub fn assemble_mobility(
    mobility: &mut dyn Mobility,
    positions: &[Vec3],
    radii: &[f64],
) -> Result<DMatrix<f64>, MobilityError> {
    let n = positions.len();
    let mut m = DMatrix::zeros(6 * n, 6 * n);
    let mut forces = vec![Vec3::zeros(); n];
    let mut torques = vec![Vec3::zeros(); n];
    let mut motion = Motion::default();
    for col in 0..6 * n {
        forces
            .iter_mut()
            .chain(torques.iter_mut())
            .for_each(|v| *v = Vec3::zeros());
        let (p, d) = ((col % (3 * n)) / 3, col % 3);
        if col < 3 * n {
            forces[p][d] = 1.0;
        } else {
            torques[p][d] = 1.0;
        }
        let loads = Loads {
            positions,
            radii,
            forces: &forces,
            torques: &torques,
        };
        mobility.apply(&loads, &mut motion)?;
        for q in 0..n {
            for e in 0..3 {
                m[(3 * q + e, col)] = motion.velocities[q][e];
                m[(3 * n + 3 * q + e, col)] = motion.angular_velocities[q][e];
            }
        }
    }
    Ok(m)
}
