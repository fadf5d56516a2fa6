//! The Jacobian model of the implicit step (`Bdf2`, MODEL.md section 4): Broyden's
//! initial Jacobian of the step's equations for one worm or one contact cluster of worms,
//! built by finite differences with each worm's own model mobility (RPY, or self-drag,
//! reduced by the held pillars near it; with the stresslets in the step the worm's
//! unbounded grand mobility with the rigid held pillars eliminated) and the engine's own
//! loads (bending, drive, constraints, the barrier among the cluster and against the
//! pillars), and factored for Broyden's H_0. `systems/implicit.rs` packs the unknowns and
//! runs the step; this module is what it factors.

use crate::Vec3;
use crate::arrays::{SolverArrays, WormLayout};
use crate::geometry::separation;
use crate::resources::InitialJacobianSpec;
use crate::systems::barrier::BarrierBodies;
use crate::systems::broyden::{Factored, gather};
use crate::systems::held_model::{
    HeldPillars, MODEL_REACH, RIGID_MODEL_REACH, held_grand_mobility, reduce_by_held_pillars,
};
use crate::systems::hydro::local::LocalDrag;
use crate::systems::hydro::rpy::Rpy;
use crate::systems::rigid_model::{
    STRESSLET_COORDINATES, StressletCoupling, rigid_bead_mobility, split_grand,
};
use crate::systems::solve::vector_at;
use nalgebra::{DMatrix, DVector};
use std::borrow::Cow;
use std::ops::Range;

use super::implicit::{ImplicitStep, Scales, block_len, residual_block, unpack, worm_loads};
/// The 6N x 6N mobility of the beads at `positions` (one worm's, or a contact
/// cluster's, all of `radius`) used by the Jacobian model: generalized vectors ordered
/// [F_0..F_{N-1}, T_0..T_{N-1}]; with `stresslets` (the step carries them and the model
/// is `RigidFcm`) G_AA of the grand mobility with the rigid held pillars near the beads
/// eliminated, returned with the blocks that couple the stresslets. The held pillars
/// are those within the model's reach, a multiple of `length` (a worm's), of a bead.
fn worm_mobility(
    kind: InitialJacobianSpec,
    viscosity: f64,
    positions: &[Vec3],
    radius: f64,
    length: f64,
    held: &HeldPillars,
    stresslets: bool,
) -> (DMatrix<f64>, Option<StressletCoupling>) {
    let n = positions.len();
    let mut m = DMatrix::zeros(6 * n, 6 * n);
    let drag = LocalDrag::new(viscosity);
    for p in 0..n {
        for d in 0..3 {
            m[(3 * p + d, 3 * p + d)] = drag.translational(radius);
            m[(3 * (n + p) + d, 3 * (n + p) + d)] = drag.rotational(radius);
        }
    }
    if kind == InitialJacobianSpec::LocalDrag {
        return (m, None);
    }
    let rigid_kind = kind == InitialJacobianSpec::RigidFcm;
    if rigid_kind && stresslets {
        // With the stresslets kept, the pillars near the worm are held rigid in the
        // grand mobility itself (their stresslets strain the beads' too).
        let grand = held_grand_mobility(
            viscosity,
            positions,
            radius,
            held,
            RIGID_MODEL_REACH * length,
        );
        let (loads, coupling) = split_grand(&grand);
        return (loads, Some(coupling));
    }
    let rigid = rigid_kind
        .then(|| rigid_bead_mobility(positions, radius, viscosity))
        .flatten();
    match rigid {
        Some(rigid) => m = rigid,
        None => {
            let rpy = Rpy::new(viscosity);
            for p in 0..n {
                for q in (0..n).filter(|&q| q != p) {
                    let Some(blocks) = rpy.pair(positions[p] - positions[q], radius, radius) else {
                        continue;
                    };
                    blocks.place(&mut m, [3 * p, 3 * (n + p)], [3 * q, 3 * (n + q)]);
                }
            }
        }
    }
    reduce_by_held_pillars(
        &mut m,
        viscosity,
        positions,
        radius,
        held,
        MODEL_REACH * length,
    );
    (m, None)
}

/// One worm's part of a Jacobian model: its unknowns' layout and the fixed parts of
/// its equations.
struct WormModel<'a> {
    worm: &'a WormLayout,
    tangents_now: &'a [Vec3],
    target_positions: &'a [Vec3],
    target_rotations: &'a [Vec3],
    scales: Scales<'a>,
}

impl WormModel<'_> {
    /// The length of the worm's block of unknowns.
    fn len(&self) -> usize {
        block_len(self.worm.beads.len(), self.scales.inner)
    }
}

/// The Jacobian model of a contact cluster (`clusters`; a cluster of one worm is that
/// worm's model): its worms' equations side by side, their unknowns in cluster order,
/// with the barrier among all of their beads (and with the pillars) and one model
/// mobility over all of their beads, so that both the barrier and the hydrodynamics
/// between worms in contact are in the model.
struct ClusterModel<'a> {
    members: Vec<WormModel<'a>>,
    /// The members' beads (particle index ranges) and their radii, in cluster order.
    particles: Vec<Range<usize>>,
    radii: Vec<f64>,
    step: &'a ImplicitStep,
    /// The model mobility over the cluster's beads (in cluster order).
    mobility: DMatrix<f64>,
    /// The grand blocks coupling the stresslets, when the model keeps them; else an
    /// inner unknown's model is its isolated self response.
    coupling: Option<StressletCoupling>,
    barrier: &'a BarrierBodies,
}

impl ClusterModel<'_> {
    /// The scaled residual at the cluster's unknowns `x` (its worms' blocks in order),
    /// with the model mobility in place of the backend, and the barrier forces on the
    /// cluster's beads there: those of `known` (bead positions, forces) when the beads
    /// are where it has them (a probe of a rotation, multiplier or inner unknown moves
    /// none, and `known` is lent back), else evaluated.
    fn residual<'k>(
        &self,
        x: &[f64],
        known: Option<&'k BarrierAt>,
    ) -> (DVector<f64>, Cow<'k, BarrierAt>) {
        let mut at = 0;
        let mut iterates = Vec::with_capacity(self.members.len());
        let (mut forces, mut torques) = (Vec::new(), Vec::new());
        for member in &self.members {
            let block = &x[at..at + member.len()];
            at += member.len();
            let iterate = unpack(block, member.worm, member.tangents_now, member.scales);
            let (f, t) = worm_loads(member.worm, &iterate, self.step.time);
            forces.extend(f);
            torques.extend(t);
            iterates.push(iterate);
        }
        let positions: Vec<Vec3> = iterates
            .iter()
            .flat_map(|i| i.positions.iter().copied())
            .collect();
        let barrier = match known {
            Some(known) if known.positions == positions => Cow::Borrowed(known),
            _ => {
                // The barrier's totals per bead, as add_forces_among adds them to loads.
                let mut barrier_forces = vec![Vec3::zeros(); positions.len()];
                self.barrier.add_forces_among(
                    &self.particles,
                    &positions,
                    &self.radii,
                    &mut barrier_forces,
                );
                Cow::Owned(BarrierAt {
                    positions,
                    forces: barrier_forces,
                })
            }
        };
        for (force, barrier_force) in forces.iter_mut().zip(&barrier.forces) {
            *force += barrier_force;
        }
        let beads = forces.len();
        let loads = DVector::from_iterator(
            6 * beads,
            forces
                .iter()
                .chain(&torques)
                .flat_map(|v| v.iter().copied()),
        );
        let step = self.step;
        let step_weight = step.weight * step.dt;
        let inner = DVector::from_iterator(
            step.inner * beads,
            iterates.iter().flat_map(|i| i.inner.iter().copied()),
        );
        let mut motion = &self.mobility * &loads;
        let strains = match &self.coupling {
            Some(coupling) => {
                motion += &coupling.loads_from_stresslets * &inner;
                // W = -E: the backend's residual is minus the grand strain rate.
                -(&coupling.strains_from_loads * &loads
                    + &coupling.strains_from_stresslets * &inner)
            }
            None => {
                let scales = self.members.iter().flat_map(|m| m.scales.inner_scales);
                let per_bead = scales.flat_map(|scale| std::iter::repeat_n(scale, step.inner));
                DVector::from_iterator(
                    inner.len(),
                    inner
                        .iter()
                        .zip(per_bead)
                        .map(|(s, scale)| s / (scale * step_weight)),
                )
            }
        };
        let mut out = DVector::zeros(x.len());
        let (mut bead, mut at) = (0, 0);
        for (member, iterate) in self.members.iter().zip(&iterates) {
            let n = member.worm.beads.len();
            let velocities: Vec<Vec3> = (bead..bead + n).map(|p| vector_at(&motion, p)).collect();
            let angular: Vec<Vec3> = (bead..bead + n)
                .map(|p| vector_at(&motion, beads + p))
                .collect();
            residual_block(
                member.worm,
                iterate,
                &velocities,
                &angular,
                &strains.as_slice()[step.inner * bead..step.inner * (bead + n)],
                member.target_positions,
                member.target_rotations,
                step_weight,
                &mut out.as_mut_slice()[at..at + member.len()],
            );
            bead += n;
            at += member.len();
        }
        (out, barrier)
    }

    /// dR/dx by forward differences at `x`.
    fn jacobian(&self, x: &[f64]) -> DMatrix<f64> {
        const STEP: f64 = 1e-7;
        let (base, barrier) = self.residual(x, None);
        let barrier = barrier.into_owned();
        let mut jacobian = DMatrix::zeros(x.len(), x.len());
        let mut probe = x.to_vec();
        for k in 0..x.len() {
            let h = STEP * x[k].abs().max(1.0);
            probe[k] = x[k] + h;
            let column = (self.residual(&probe, Some(&barrier)).0 - &base) / h;
            jacobian.set_column(k, &column);
            probe[k] = x[k];
        }
        jacobian
    }
}

/// The barrier forces on a cluster's beads (in cluster order) at their positions.
#[derive(Clone)]
struct BarrierAt {
    positions: Vec<Vec3>,
    forces: Vec<Vec3>,
}

/// The beads of the worms `cluster` at Y^n, in cluster order, each worm after the first
/// moved by the box vector that brings its first bead nearest the first worm's (so that
/// a free-space model mobility sees worms in contact across the box's edge side by
/// side), and the longest of their lengths.
fn cluster_positions(
    arrays: &SolverArrays,
    cluster: &[usize],
    periodic_box: Option<[f64; 3]>,
) -> (Vec<Vec3>, f64) {
    let first = arrays.positions[arrays.worms[cluster[0]].beads.start];
    let mut positions = Vec::new();
    let mut length = 0.0f64;
    for &w in cluster {
        let beads = &arrays.positions[arrays.worms[w].beads.clone()];
        let shift = match w == cluster[0] {
            true => Vec3::zeros(),
            false => first + separation(beads[0], first, periodic_box) - beads[0],
        };
        positions.extend(beads.iter().map(|y| y + shift));
        length = length.max(beads.windows(2).map(|w| (w[1] - w[0]).norm()).sum::<f64>());
    }
    (positions, length)
}

/// What building a cluster's Jacobian model takes: the step's equations, the
/// configuration Y^n its model mobility is of, the held pillars and the barrier.
pub(crate) struct ModelContext<'a> {
    pub(crate) kind: InitialJacobianSpec,
    pub(crate) viscosity: f64,
    pub(crate) arrays: &'a SolverArrays,
    pub(crate) step: &'a ImplicitStep,
    pub(crate) held: HeldPillars<'a>,
    pub(crate) barrier: &'a BarrierBodies,
}

impl ModelContext<'_> {
    /// The index ranges of the unknowns of the worms `cluster` and the LU factors of
    /// their model's Jacobian at `unknowns` (the whole step's; `None` if singular).
    pub(crate) fn factor(
        &self,
        cluster: &[usize],
        unknowns: &[f64],
    ) -> (Vec<Range<usize>>, Option<Factored>) {
        let (arrays, step) = (self.arrays, self.step);
        let members: Vec<WormModel> = cluster
            .iter()
            .map(|&w| {
                let worm = &arrays.worms[w];
                let range = worm.beads.clone();
                WormModel {
                    worm,
                    tangents_now: &arrays.tangents[range.clone()],
                    target_positions: &step.target_positions[range.clone()],
                    target_rotations: &step.target_rotations[range.clone()],
                    scales: step.scales(w, range),
                }
            })
            .collect();
        let ranges: Vec<Range<usize>> = cluster
            .iter()
            .zip(&members)
            .map(|(&w, m)| step.offsets[w]..step.offsets[w] + m.len())
            .collect();
        let x = gather(unknowns, &ranges);
        let particles: Vec<Range<usize>> = cluster
            .iter()
            .map(|&w| arrays.worms[w].beads.clone())
            .collect();
        let radii = gather(&arrays.radii, &particles);
        let (positions, length) = cluster_positions(arrays, cluster, self.held.periodic_box);
        // A cluster's model mobility is of beads of one radius (`start_implicit_solve`
        // joins only those).
        let (mobility, coupling) = worm_mobility(
            self.kind,
            self.viscosity,
            &positions,
            radii[0],
            length,
            &self.held,
            step.inner == STRESSLET_COORDINATES,
        );
        let model = ClusterModel {
            members,
            particles,
            radii,
            step,
            mobility,
            coupling,
            barrier: self.barrier,
        };
        (ranges, Factored::of(model.jacobian(&x)))
    }
}
