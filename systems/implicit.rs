//! The implicit scheme (`Bdf2`, MODEL.md section 4): second-order backward
//! differentiation with the elastic, drive and constraint loads and the mobility all at
//! the new time level, implicit Euler for the first step after a start or a restart.
//! Per bead,
//!   R_Y = Y^{n+1} - Y* - c dt V^{n+1},   R_theta = theta^{n+1} - theta* - c dt Omega^{n+1},
//! with Y* = Y^n + (Y^n - Y^{n-1})/3, theta* = theta^n/3 and c = 2/3 (BDF2; Y* = Y^n,
//! theta* = 0, c = 1 for implicit Euler), t^{n+1} = exp(theta^{n+1}) t^n (the Lie-group
//! form of BDF2 on the tangents), and per link g_j(Y^{n+1}, t^{n+1}) = 0. The unknowns
//! (Y, theta, lambda) of all worms are solved together by Broyden's method, starting
//! from extrapolation and from a Jacobian of the same equations with each worm's own
//! RPY (or self-drag) mobility at Y^n, the RPY one reduced by the held pillars near the
//! worm (`held_model`), built by finite differences and inverted per worm, or per
//! cluster of worms near each other (`clusters`: their barrier and their mutual
//! mobility in one model; the blocks built and inverted in parallel; a cluster whose
//! residual lags far behind the rest has its model rebuilt at a later iterate,
//! `LAGGING_FACTOR`). Every load stage (elastic, drive, barrier, user loads in `External`) runs at
//! every iterate, inside the constraint iteration, at the iterate's configuration and
//! t^{n+1}, so a stiff user force is as implicit as the barrier. The Jacobian model
//! holds the engine's own loads (bending, drive, constraints, barrier), not user loads.
//! Passive spheres add their (Y / a, theta) to the unknowns with the same R_Y and
//! R_theta; their block of the initial Jacobian is the identity (a sphere's own
//! velocity hardly depends on its position). A backend with inner unknowns that it lets
//! the step carry (FCM's stresslets, `FcmSettings::stresslets_in_step`) adds them to
//! every bead's and sphere's unknowns, scaled as u = c dt S / R(a) with R(a) the
//! isolated particle's inner resistance, with residual R_S = c dt W (W: the backend's
//! inner residual, FCM's Xi-weighted strain rate), so that each iterate costs one
//! backend solve; the step then ends when these residuals too are below the kinematic
//! tolerance, and the Jacobian model keeps the stresslets with the worm's unbounded
//! grand mobility, reduced by the rigid held pillars near it (`held_grand_mobility`,
//! `rigid_model::split_grand`). This module packs and unpacks the
//! unknowns and evaluates the residuals; `implicit_model` builds the Jacobian model.

use crate::Vec3;
use crate::arrays::{History, PillarContacts, PillarView, SolverArrays, WormLayout};
use crate::failure::StepFailure;
use crate::resources::{
    Failure, Fluid, Hydrodynamics, PeriodicBox, SimClock, SolverConfig, StepDiagnostics,
};
use crate::systems::acceptance::Acceptance;
use crate::systems::barrier::BarrierBodies;
use crate::systems::broyden::{Broyden, Factored, FactoredBlocks, covered};
use crate::systems::clusters::{CLUSTER_REACH, MAX_CLUSTER_WORMS, contact_clusters};
use crate::systems::constraint::{add_constraint_loads, link_residuals};
use crate::systems::drive::add_drive_torques;
use crate::systems::elastic::add_bending_torques;
use crate::systems::held_model::HeldPillars;
use crate::systems::hydro::local::LocalDrag;
use crate::systems::hydro::pillars::PillarHold;
use crate::systems::implicit_model::ModelContext;
use crate::systems::inexact::{ERROR_PER_TOLERANCE, InnerAccuracy};
use crate::systems::integrate::{rotate, velocity_weights};
use crate::systems::solve::{ConstraintProgress, broyden_iterate, record_evaluation};
use bevy_ecs::prelude::*;
use nalgebra::DVector;
use rayon::prelude::*;
use std::ops::Range;
use std::sync::Arc;

/// The fixed parts of this step's equations.
#[derive(Resource, Debug, Default, Clone)]
pub struct ImplicitStep {
    /// c, the weight of dt V^{n+1}.
    pub weight: f64,
    /// The step's dt.
    pub dt: f64,
    /// t^{n+1}, where the drive is evaluated.
    pub time: f64,
    /// Y* per bead.
    pub target_positions: Vec<Vec3>,
    /// theta* per bead.
    pub target_rotations: Vec<Vec3>,
    /// Start of each worm's block in the unknown vector.
    pub offsets: Vec<usize>,
    /// Multiplier scale per worm: lambda = lambda_scale * unknown.
    pub multiplier_scales: Vec<f64>,
    /// Start of the spheres' unknowns (6 + `inner` per sphere, after every worm's block).
    pub sphere_offset: usize,
    /// Inner unknowns per bead and sphere carried by the step (0, or FCM's 5 stresslet
    /// coordinates).
    pub inner: usize,
    /// Per bead and sphere: S = scale * unknown for its inner unknowns, R(a) / (c dt).
    pub inner_scales: Vec<f64>,
    /// The backend's own inner tolerance, which the inner rows meet in velocity units
    /// (`acceptance`); 0 without inner unknowns.
    pub inner_tolerance: f64,
}

impl ImplicitStep {
    /// The scales of worm `w`'s unknowns, whose beads are `beads`.
    pub(crate) fn scales(&self, w: usize, beads: std::ops::Range<usize>) -> Scales<'_> {
        Scales {
            multiplier: self.multiplier_scales[w],
            inner: self.inner,
            inner_scales: self.inner_scales.get(beads).unwrap_or(&[]),
        }
    }
}

/// The factored initial Jacobian, kept across steps while it stays good.
#[derive(Resource, Debug, Default, Clone, PartialEq)]
pub struct JacobianCache {
    /// The factored blocks, if built.
    pub blocks: Option<FactoredBlocks>,
    /// The (weight c, dt) it was built for.
    pub built_for: (f64, f64),
    /// The contact clusters it models (`clusters::contact_clusters`).
    pub clusters: Vec<Vec<usize>>,
    /// Steps it has been used for.
    pub age: usize,
    /// Residual evaluations the last accepted step needed.
    pub last_evaluations: usize,
}

/// A reused Jacobian model serves the next step while the last one needed at most this
/// many residual evaluations.
const REUSE_EVALUATIONS: usize = 3;

/// The same with the backend's inner unknowns in the step, whose steps take about two
/// evaluations more (on the paper's lattice with the full model, 0.6 periods: 4.5
/// evaluations per step with a fresh model, and limits of 5 and 6 with 3 steps of reuse
/// took the same time).
const REUSE_EVALUATIONS_WITH_INNER: usize = 5;

impl JacobianCache {
    /// Whether the cached model may serve a step with weight c and `dt` and this many
    /// unknowns, `inner` of them per particle, whose worms' contact clusters are
    /// `clusters`.
    fn serves(
        &self,
        weight: f64,
        dt: f64,
        reuse_steps: usize,
        unknowns: usize,
        clusters: &[Vec<usize>],
        inner: usize,
    ) -> bool {
        // The blocks cover exactly the unknowns (a restored cache may be of another scene).
        let fits = |blocks: &FactoredBlocks| {
            blocks.iter().map(|(r, _)| covered(r)).sum::<usize>() == unknowns
                && blocks
                    .iter()
                    .flat_map(|(r, _)| r)
                    .all(|r| r.end <= unknowns)
        };
        let limit = match inner {
            0 => REUSE_EVALUATIONS,
            _ => REUSE_EVALUATIONS_WITH_INNER,
        };
        self.blocks.as_ref().is_some_and(fits)
            && self.built_for == (weight, dt)
            && self.clusters == clusters
            && self.age < reuse_steps
            && self.last_evaluations <= limit
    }
}

/// Length of a worm's block of unknowns: 3N positions, 3N rotations, 3(N-1)
/// multipliers and `inner` N inner unknowns.
pub(crate) fn block_len(beads: usize, inner: usize) -> usize {
    (9 + inner) * beads - 3
}

/// Where a worm's unknowns sit within its block.
pub(crate) struct BlockLayout {
    pub(crate) beads: usize,
    pub(crate) inner: usize,
}

impl BlockLayout {
    fn position(&self, n: usize) -> usize {
        3 * n
    }
    fn rotation(&self, n: usize) -> usize {
        3 * (self.beads + n)
    }
    fn multiplier(&self, j: usize) -> usize {
        3 * (2 * self.beads + j)
    }
    fn inner(&self, n: usize) -> usize {
        9 * self.beads - 3 + self.inner * n
    }
}

pub(crate) fn read(x: &[f64], at: usize) -> Vec3 {
    Vec3::new(x[at], x[at + 1], x[at + 2])
}

pub(crate) fn write(x: &mut [f64], at: usize, v: Vec3) {
    x[at..at + 3].copy_from_slice(v.as_slice());
}

/// A worm's unknowns unpacked into physical quantities, in local bead order.
pub(crate) struct WormIterate {
    pub(crate) positions: Vec<Vec3>,
    pub(crate) rotations: Vec<Vec3>,
    pub(crate) tangents: Vec<Vec3>,
    pub(crate) multipliers: Vec<Vec3>,
    /// Inner unknowns in physical units (`inner` per bead), empty when none.
    pub(crate) inner: Vec<f64>,
}

/// How a worm's unknowns are scaled: multipliers and, per bead, inner unknowns.
#[derive(Clone, Copy)]
pub(crate) struct Scales<'a> {
    pub(crate) multiplier: f64,
    pub(crate) inner: usize,
    pub(crate) inner_scales: &'a [f64],
}

pub(crate) fn unpack(
    x: &[f64],
    worm: &WormLayout,
    tangents_now: &[Vec3],
    scales: Scales<'_>,
) -> WormIterate {
    let beads = worm.beads.len();
    let layout = BlockLayout {
        beads,
        inner: scales.inner,
    };
    let positions: Vec<Vec3> = (0..beads)
        .map(|n| worm.link_length * read(x, layout.position(n)))
        .collect();
    let rotations: Vec<Vec3> = (0..beads).map(|n| read(x, layout.rotation(n))).collect();
    let tangents = (0..beads)
        .map(|n| rotate(tangents_now[n], rotations[n]))
        .collect();
    let multipliers = (0..beads - 1)
        .map(|j| scales.multiplier * read(x, layout.multiplier(j)))
        .collect();
    let inner = (0..beads)
        .flat_map(|n| {
            let at = layout.inner(n);
            x[at..at + scales.inner]
                .iter()
                .map(move |u| scales.inner_scales[n] * u)
        })
        .collect();
    WormIterate {
        positions,
        rotations,
        tangents,
        multipliers,
        inner,
    }
}

/// A copy of `worm` whose beads and links are numbered from zero (for per-worm arrays).
pub(crate) fn local(worm: &WormLayout) -> WormLayout {
    WormLayout {
        beads: 0..worm.beads.len(),
        links: 0..worm.links.len(),
        ..worm.clone()
    }
}

/// The Jacobian model's loads (F, T) of one worm's iterate: bending and drive at `time`
/// and the constraint loads with the iterate's tangents.
pub(crate) fn worm_loads(
    worm: &WormLayout,
    iterate: &WormIterate,
    time: f64,
) -> (Vec<Vec3>, Vec<Vec3>) {
    let beads = worm.beads.len();
    let mut forces = vec![Vec3::zeros(); beads];
    let mut torques = vec![Vec3::zeros(); beads];
    let worm = local(worm);
    add_bending_torques(&worm, &iterate.tangents, &mut torques);
    add_drive_torques(&worm, time, &mut torques);
    add_constraint_loads(
        std::slice::from_ref(&worm),
        &iterate.tangents,
        &iterate.multipliers,
        &mut forces,
        &mut torques,
    );
    (forces, torques)
}

/// Scaled residual block of one worm given its iterate, motion and inner residuals
/// (`inner` per bead: R_S = c dt W).
#[allow(clippy::too_many_arguments)]
pub(crate) fn residual_block(
    worm: &WormLayout,
    iterate: &WormIterate,
    velocities: &[Vec3],
    angular_velocities: &[Vec3],
    inner_residuals: &[f64],
    target_positions: &[Vec3],
    target_rotations: &[Vec3],
    step_weight: f64,
    out: &mut [f64],
) {
    let beads = worm.beads.len();
    let inner = inner_residuals.len() / beads;
    let layout = BlockLayout { beads, inner };
    for n in 0..beads {
        let at = layout.inner(n);
        for (r, w) in out[at..at + inner]
            .iter_mut()
            .zip(&inner_residuals[inner * n..inner * (n + 1)])
        {
            *r = step_weight * w;
        }
    }
    let dl = worm.link_length;
    for n in 0..beads {
        let r_y = iterate.positions[n] - target_positions[n] - step_weight * velocities[n];
        let r_theta =
            iterate.rotations[n] - target_rotations[n] - step_weight * angular_velocities[n];
        write(out, layout.position(n), r_y / dl);
        write(out, layout.rotation(n), r_theta);
    }
    let mut g = vec![Vec3::zeros(); beads - 1];
    link_residuals(
        std::slice::from_ref(&local(worm)),
        &iterate.positions,
        &iterate.tangents,
        &mut g,
    );
    for (j, g_j) in g.iter().enumerate() {
        write(out, layout.multiplier(j), g_j / dl);
    }
}

/// The predicted positions of the particles `range` (one body: a worm's beads or a
/// sphere), Y^n + (Y^n - Y^{n-1}), or Y^n without history. A body approaching a pillar
/// can be carried into it by the prediction, where its mobility is not defined (the
/// hydrodynamics stage refuses the iterate): that body starts from Y^n instead, which
/// the last commit found clear of every pillar.
fn predicted_positions(
    arrays: &SolverArrays,
    history: Option<&History>,
    contacts: &PillarContacts<'_>,
    range: Range<usize>,
) -> Vec<Vec3> {
    let current = &arrays.positions[range.clone()];
    let Some(h) = history else {
        return current.to_vec();
    };
    let predicted: Vec<Vec3> = current
        .iter()
        .zip(&h.positions[range.clone()])
        .map(|(now, before)| 2.0 * now - before)
        .collect();
    match contacts.deepest("Constraint", &predicted, &arrays.radii[range]) {
        Some(_) => current.to_vec(),
        None => predicted,
    }
}

/// `Constraint` (implicit): fix this step's targets, start the unknowns from
/// extrapolation, build (or reuse) Broyden's initial inverse Jacobian, and move the
/// load stages to the iterate at t^{n+1}.
#[allow(clippy::too_many_arguments)]
pub fn start_implicit_solve(
    config: Res<SolverConfig>,
    mut backend: ResMut<Hydrodynamics>,
    hold: Option<ResMut<PillarHold>>,
    pillars: Res<PillarView>,
    periodic_box: Res<PeriodicBox>,
    barrier: Res<BarrierBodies>,
    mut cache: ResMut<JacobianCache>,
    clock: Res<SimClock>,
    fluid: Res<Fluid>,
    mut arrays: ResMut<SolverArrays>,
    mut step: ResMut<ImplicitStep>,
    mut progress: ResMut<ConstraintProgress>,
    mut failure: ResMut<Failure>,
) {
    let history = arrays.history.as_ref();
    let (weight, _) = velocity_weights(config.scheme, history.is_some());
    let dt = clock.step_dt();
    let count = arrays.positions.len();
    // The step carries the backend's inner unknowns only where the backend also holds
    // the pillars inside its solve (their inner unknowns are then its own).
    let held_in_solve = hold.is_none_or(|mut hold| hold.holds_in_solve(backend.0.as_mut()));
    let inner = if held_in_solve {
        backend.0.inner_unknowns_per_particle()
    } else {
        0
    };
    let inner_tolerance = match inner {
        0 => 0.0,
        _ => {
            backend.0.relax_solve_tolerance(None);
            backend.0.solve_tolerance()
        }
    };
    let inner_scales: Vec<f64> = match inner {
        0 => Vec::new(),
        _ => arrays
            .radii
            .iter()
            .map(|&a| backend.0.inner_resistance(a) / (weight * dt))
            .collect(),
    };
    let mut targets = ImplicitStep {
        weight,
        dt,
        time: clock.time + dt,
        target_positions: arrays.positions.clone(),
        target_rotations: vec![Vec3::zeros(); count],
        offsets: Vec::new(),
        multiplier_scales: Vec::new(),
        sphere_offset: 0,
        inner,
        inner_scales,
        inner_tolerance,
    };
    if let Some(h) = history {
        for p in 0..count {
            targets.target_positions[p] += (arrays.positions[p] - h.positions[p]) / 3.0;
            targets.target_rotations[p] = h.rotations[p] / 3.0;
        }
    }
    let drag = LocalDrag::new(fluid.viscosity);
    let total: usize = arrays
        .worms
        .iter()
        .map(|w| block_len(w.beads.len(), inner))
        .sum::<usize>()
        + (6 + inner) * arrays.spheres.len();
    // Inner unknowns start from the backend's last solve (the last step's, or the
    // snapshot's) when it was of these particles.
    let warm = backend.0.warm_state().filter(|warm| {
        inner > 0
            && warm.radii.len() >= count
            && warm.radii[..count] == arrays.radii[..]
            && warm.unknowns.len() >= inner * count
    });
    let inner_guess = |p: usize, c: usize| {
        warm.as_ref().map_or(0.0, |warm| {
            warm.unknowns[inner * p + c] / targets.inner_scales[p]
        })
    };
    // The pillars binned once for every body's prediction.
    let contacts = pillars.contacts(&arrays.radii, periodic_box.0);
    let mut unknowns = DVector::zeros(total);
    let mut offset = 0;
    // Every particle where the iteration starts, for the contact clusters.
    let mut starts = arrays.positions.clone();
    for worm in &arrays.worms {
        let beads = worm.beads.len();
        let layout = BlockLayout { beads, inner };
        let a = arrays.radii[worm.beads.start];
        // A multiplier change of one unit moves a bead by about one link length.
        let scale = worm.link_length / (weight * dt * drag.translational(a));
        let x = &mut unknowns.as_mut_slice()[offset..offset + block_len(beads, inner)];
        let guess_positions = predicted_positions(&arrays, history, &contacts, worm.beads.clone());
        starts[worm.beads.clone()].copy_from_slice(&guess_positions);
        for (n, p) in worm.beads.clone().enumerate() {
            let guess_rotation = history.map_or(Vec3::zeros(), |h| h.rotations[p]);
            write(x, layout.position(n), guess_positions[n] / worm.link_length);
            write(x, layout.rotation(n), guess_rotation);
        }
        for (j, link) in worm.links.clone().enumerate() {
            write(x, layout.multiplier(j), arrays.multipliers[link] / scale);
        }
        for (n, p) in worm.beads.clone().enumerate() {
            for c in 0..inner {
                x[layout.inner(n) + c] = inner_guess(p, c);
            }
        }
        targets.offsets.push(offset);
        targets.multiplier_scales.push(scale);
        offset += block_len(beads, inner);
    }
    targets.sphere_offset = offset;
    for (k, p) in arrays.spheres.clone().enumerate() {
        let guess_position = predicted_positions(&arrays, history, &contacts, p..p + 1)[0];
        let guess_rotation = history.map_or(Vec3::zeros(), |h| h.rotations[p]);
        let at = offset + (6 + inner) * k;
        let x = unknowns.as_mut_slice();
        write(x, at, guess_position / arrays.radii[p]);
        write(x, at + 3, guess_rotation);
        for c in 0..inner {
            x[at + 6 + c] = inner_guess(p, c);
        }
    }
    let bead_radius = |w: usize| arrays.radii[arrays.worms[w].beads.start];
    let mut pairs = barrier.worms_in_reach(&starts, &arrays.radii, CLUSTER_REACH);
    pairs.retain(|pair| bead_radius(pair.worms.0) == bead_radius(pair.worms.1));
    let clusters = contact_clusters(arrays.worms.len(), &pairs, MAX_CLUSTER_WORMS);
    if !cache.serves(
        weight,
        dt,
        config.jacobian_reuse_steps,
        total,
        &clusters,
        inner,
    ) {
        // The last step's solve and the stale model go before the new model is built
        // (at 1000 worms each holds hundreds of MiB).
        *progress = ConstraintProgress::default();
        cache.blocks = None;
        let context = ModelContext {
            kind: config.initial_jacobian,
            viscosity: fluid.viscosity,
            arrays: &arrays,
            step: &targets,
            held: HeldPillars {
                pillars: &pillars,
                periodic_box: periodic_box.0,
                every_image: backend.0.every_periodic_image(),
            },
            barrier: &barrier,
        };
        let sphere_unknowns = (6 + inner) * arrays.spheres.len();
        // Each cluster's model is its own: built and factored side by side, so that only
        // the factors are kept.
        let factored: Result<Vec<_>, usize> = clusters
            .par_iter()
            .enumerate()
            .map(|(k, cluster)| {
                let (ranges, factored) = context.factor(cluster, unknowns.as_slice());
                Ok((ranges, factored.ok_or(k)?))
            })
            .collect();
        match factored {
            Ok(mut blocks) => {
                if sphere_unknowns > 0 {
                    let spheres = std::iter::once(offset..offset + sphere_unknowns).collect();
                    blocks.push((spheres, Factored::identity(sphere_unknowns)));
                }
                *cache = JacobianCache {
                    blocks: Some(Arc::new(blocks)),
                    built_for: (weight, dt),
                    clusters,
                    age: 0,
                    last_evaluations: 0,
                };
            }
            Err(k) => {
                // A cluster's failure is reported as its first worm's.
                failure.0 = Some(StepFailure::Jacobian {
                    worm: clusters[k][0],
                });
                return;
            }
        }
    }
    cache.age += 1;
    arrays.loads_at_iterate = true;
    arrays.load_time = targets.time;
    arrays.inner_unknowns = vec![0.0; inner * count];
    arrays.inner_residuals.clear();
    *progress = ConstraintProgress {
        unknowns,
        broyden: cache.blocks.clone().map(Broyden::from_factored),
        // Inner unknowns carried by the step leave the backend no inner solve to relax.
        inner: match inner {
            0 => InnerAccuracy::start(backend.0.as_mut()),
            _ => InnerAccuracy::default(),
        },
        ..Default::default()
    };
    *step = targets;
}

/// `Iterate`: the iterate's configuration (Y^{n+1}, theta^{n+1}, t^{n+1}) and
/// multipliers from the unknowns, where the load stages then evaluate.
pub fn unpack_iterate(
    step: Res<ImplicitStep>,
    progress: Res<ConstraintProgress>,
    mut arrays: ResMut<SolverArrays>,
) {
    let arrays = &mut *arrays;
    for (w, worm) in arrays.worms.iter().enumerate() {
        let range = worm.beads.clone();
        let start = step.offsets[w];
        let x = &progress.unknowns.as_slice()[start..start + block_len(range.len(), step.inner)];
        let iterate = unpack(
            x,
            worm,
            &arrays.tangents[range.clone()],
            step.scales(w, range.clone()),
        );
        arrays.trial_positions[range.clone()].copy_from_slice(&iterate.positions);
        arrays.trial_rotations[range.clone()].copy_from_slice(&iterate.rotations);
        arrays.trial_tangents[range.clone()].copy_from_slice(&iterate.tangents);
        arrays.multipliers[worm.links.clone()].copy_from_slice(&iterate.multipliers);
        arrays.inner_unknowns[step.inner * range.start..step.inner * range.end]
            .copy_from_slice(&iterate.inner);
    }
    let x = progress.unknowns.as_slice();
    let inner = step.inner;
    for (k, p) in arrays.spheres.clone().enumerate() {
        let at = step.sphere_offset + (6 + inner) * k;
        arrays.trial_positions[p] = arrays.radii[p] * read(x, at);
        arrays.trial_rotations[p] = read(x, at + 3);
        arrays.trial_tangents[p] = rotate(arrays.tangents[p], arrays.trial_rotations[p]);
        for c in 0..inner {
            arrays.inner_unknowns[inner * p + c] = step.inner_scales[p] * x[at + 6 + c];
        }
    }
}

/// `Residual`: the residuals of the iterate; accept, or update.
#[allow(clippy::too_many_arguments)]
pub fn implicit_residual_and_update(
    config: Res<SolverConfig>,
    fluid: Res<Fluid>,
    pillars: Res<PillarView>,
    periodic_box: Res<PeriodicBox>,
    barrier: Res<BarrierBodies>,
    mut backend: ResMut<Hydrodynamics>,
    mut cache: ResMut<JacobianCache>,
    mut diagnostics: ResMut<StepDiagnostics>,
    step: Res<ImplicitStep>,
    mut arrays: ResMut<SolverArrays>,
    mut progress: ResMut<ConstraintProgress>,
) {
    let arrays = &mut *arrays;
    let mut residual = DVector::zeros(progress.unknowns.len());
    let step_weight = step.weight * step.dt;
    let inner = step.inner;
    for (w, worm) in arrays.worms.iter().enumerate() {
        let range = worm.beads.clone();
        let iterate = WormIterate {
            positions: arrays.trial_positions[range.clone()].to_vec(),
            rotations: arrays.trial_rotations[range.clone()].to_vec(),
            tangents: arrays.trial_tangents[range.clone()].to_vec(),
            multipliers: arrays.multipliers[worm.links.clone()].to_vec(),
            inner: Vec::new(),
        };
        let start = step.offsets[w];
        let out = &mut residual.as_mut_slice()[start..start + block_len(range.len(), inner)];
        residual_block(
            worm,
            &iterate,
            &arrays.motion.velocities[range.clone()],
            &arrays.motion.angular_velocities[range.clone()],
            &arrays.inner_residuals[inner * range.start..inner * range.end],
            &step.target_positions[range.clone()],
            &step.target_rotations[range.clone()],
            step_weight,
            out,
        );
        let layout = BlockLayout {
            beads: range.len(),
            inner,
        };
        for p in range.clone() {
            let n = p - range.start;
            arrays.position_residuals[p] = worm.link_length * read(out, layout.position(n));
            arrays.rotation_residuals[p] = read(out, layout.rotation(n));
        }
        for (j, link) in worm.links.clone().enumerate() {
            arrays.residuals[link] = worm.link_length * read(out, layout.multiplier(j));
        }
    }
    for (k, p) in arrays.spheres.clone().enumerate() {
        let r_y = arrays.trial_positions[p]
            - step.target_positions[p]
            - step_weight * arrays.motion.velocities[p];
        let r_theta = arrays.trial_rotations[p]
            - step.target_rotations[p]
            - step_weight * arrays.motion.angular_velocities[p];
        let at = step.sphere_offset + (6 + inner) * k;
        write(residual.as_mut_slice(), at, r_y / arrays.radii[p]);
        write(residual.as_mut_slice(), at + 3, r_theta);
        for c in 0..inner {
            residual[at + 6 + c] = step_weight * arrays.inner_residuals[inner * p + c];
        }
        arrays.position_residuals[p] = r_y;
        arrays.rotation_residuals[p] = r_theta;
    }
    // The kinematic rows, and the inner ones (c dt W is a strain over the step).
    let kinematic = (0..arrays.worms.len())
        .map(|w| worm_kinematic_residual(arrays, &step, &residual, w))
        .chain(
            residual.as_slice()[step.sphere_offset..]
                .iter()
                .map(|r| r.abs()),
        )
        .fold(0.0f64, f64::max);
    progress.max_residual_over_dl = arrays.max_residual_over_dl();
    progress.kinematic_residual = kinematic;
    record_evaluation(&mut progress, &mut diagnostics, residual.amax());
    // The inner solves' error in the scaled kinematic residual per unit tolerance.
    let fastest = arrays
        .motion
        .velocities
        .iter()
        .map(|v| v.norm())
        .fold(0.0, f64::max);
    let shortest = arrays
        .worms
        .iter()
        .map(|w| w.link_length)
        .chain(arrays.spheres.clone().map(|p| arrays.radii[p]))
        .fold(f64::INFINITY, f64::min);
    let error_per_tolerance = ERROR_PER_TOLERANCE * step_weight * fastest / shortest;
    let count = arrays.positions.len();
    let acceptance = Acceptance::new(
        config.kinematic_tolerance,
        step.inner_tolerance,
        step_weight,
        &arrays.motion,
        &arrays.radii[..count],
        &arrays.trial_positions[..count],
    );
    let within = progress.max_residual_over_dl < config.tolerance
        && rows_within(arrays, &step, &residual, &acceptance);
    progress.converged = within && progress.inner.settled();
    if progress.converged {
        cache.last_evaluations = progress.evaluations;
        arrays.inner_unknowns.clear();
        InnerAccuracy::finish(backend.0.as_mut());
    } else if within {
        progress.inner.tighten(backend.0.as_mut());
    } else {
        progress
            .inner
            .next(backend.0.as_mut(), kinematic, error_per_tolerance);
    }
    // The clusters far behind the rest get their model rebuilt at this iterate, unless
    // it was built here.
    let model_is_of_this_iterate = progress.last.is_none() && cache.age == 1;
    let residuals = cluster_residuals(arrays, &step, &residual, &cache.clusters, &config);
    let lagging = match progress.converged || model_is_of_this_iterate {
        true => Vec::new(),
        false => lagging_clusters(&residuals, &progress.cluster_residuals),
    };
    progress.cluster_residuals = residuals;
    let context = ModelContext {
        kind: config.initial_jacobian,
        viscosity: fluid.viscosity,
        arrays,
        step: &step,
        held: HeldPillars {
            pillars: &pillars,
            periodic_box: periodic_box.0,
            every_image: backend.0.every_periodic_image(),
        },
        barrier: &barrier,
    };
    // A rebuilt model that is singular leaves the cluster's block as it was.
    let rebuilt: Vec<(usize, Factored)> = lagging
        .par_iter()
        .filter_map(|&k| {
            let (_, factored) = context.factor(&cache.clusters[k], progress.unknowns.as_slice());
            factored.map(|f| (k, f))
        })
        .collect();
    diagnostics.model_rebuilds += rebuilt.len();
    broyden_iterate(&mut progress, residual, rebuilt);
}

/// A cluster whose residual over its tolerance is more than this many times the median
/// cluster's lags: its model no longer describes it (in the fixed-density box, pairs of
/// worms pressed together, whose stiff barrier the model linearised at the step's
/// start), and left to Broyden's updates it takes several iterates more than the rest,
/// while its large steps spoil the updates for all (the other clusters' residuals
/// stall for an iterate). Its model is rebuilt at the current iterate instead.
const LAGGING_FACTOR: f64 = 30.0;

/// The clusters (indices) whose residual over its tolerance, `residuals`, is above 1
/// and `LAGGING_FACTOR` times the median cluster's, and has not grown since the last
/// iterate's, `before` (if known): a cluster diverging from where it was is not
/// linearised where it went.
fn lagging_clusters(residuals: &[f64], before: &[f64]) -> Vec<usize> {
    let mut sorted = residuals.to_vec();
    sorted.sort_by(f64::total_cmp);
    let Some(&median) = sorted.get(sorted.len() / 2) else {
        return Vec::new();
    };
    let growing = |k: usize| before.len() == residuals.len() && residuals[k] > before[k];
    (0..residuals.len())
        .filter(|&k| residuals[k] > 1.0 && residuals[k] > LAGGING_FACTOR * median && !growing(k))
        .collect()
}

/// Whether every kinematic and inner row of the scaled residual is below its bound.
fn rows_within(
    arrays: &SolverArrays,
    step: &ImplicitStep,
    residual: &DVector<f64>,
    acceptance: &Acceptance,
) -> bool {
    let x = residual.as_slice();
    let inner = step.inner;
    let below = |rows: &[f64], bound: f64| rows.iter().all(|r| r.abs() < bound);
    let worms = arrays.worms.iter().enumerate().all(|(w, worm)| {
        let beads = worm.beads.len();
        let layout = BlockLayout { beads, inner };
        let block = &x[step.offsets[w]..step.offsets[w] + block_len(beads, inner)];
        below(
            &block[..6 * beads],
            acceptance.kinematic_row(worm.link_length),
        ) && worm.beads.clone().enumerate().all(|(n, p)| {
            let at = layout.inner(n);
            below(
                &block[at..at + inner],
                acceptance.inner_row(arrays.radii[p]),
            )
        })
    });
    let spheres = arrays.spheres.clone().enumerate().all(|(k, p)| {
        let at = step.sphere_offset + (6 + inner) * k;
        let a = arrays.radii[p];
        below(&x[at..at + 6], acceptance.kinematic_row(a))
            && below(&x[at + 6..at + 6 + inner], acceptance.inner_row(a))
    });
    worms && spheres
}

/// The largest kinematic (and inner) row of worm `w`'s block of the scaled residual.
fn worm_kinematic_residual(
    arrays: &SolverArrays,
    step: &ImplicitStep,
    residual: &DVector<f64>,
    w: usize,
) -> f64 {
    let beads = arrays.worms[w].beads.len();
    let layout = BlockLayout {
        beads,
        inner: step.inner,
    };
    let x = &residual.as_slice()[step.offsets[w]..step.offsets[w] + block_len(beads, step.inner)];
    x[..6 * beads]
        .iter()
        .chain(&x[layout.inner(0)..])
        .fold(0.0f64, |m, r| m.max(r.abs()))
}

/// Each contact cluster's residual over its tolerance: the largest over its worms of
/// the kinematic (and inner) rows over the kinematic tolerance and the link residuals
/// over dL over the link tolerance.
fn cluster_residuals(
    arrays: &SolverArrays,
    step: &ImplicitStep,
    residual: &DVector<f64>,
    clusters: &[Vec<usize>],
    config: &SolverConfig,
) -> Vec<f64> {
    let worm_residual = |w: usize| {
        let worm = &arrays.worms[w];
        let kinematic = worm_kinematic_residual(arrays, step, residual, w);
        let links = arrays.residuals[worm.links.clone()]
            .iter()
            .map(|g| g.norm() / worm.link_length)
            .fold(0.0f64, f64::max);
        (kinematic / config.kinematic_tolerance).max(links / config.tolerance)
    };
    clusters
        .iter()
        .map(|cluster| {
            cluster
                .iter()
                .map(|&w| worm_residual(w))
                .fold(0.0, f64::max)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Lagging: above 1, more than LAGGING_FACTOR times the median cluster's residual,
    /// and not growing; nothing lags among converged clusters, and a lone cluster is its
    /// own median.
    #[test]
    fn clusters_far_behind_the_median_lag_unless_diverging() {
        let residuals = [0.5, 2.0, 100.0, 3.0, 2000.0];
        assert_eq!(lagging_clusters(&residuals, &[]), vec![2, 4]);
        let before = [1.0, 4.0, 150.0, 6.0, 1000.0];
        assert_eq!(lagging_clusters(&residuals, &before), vec![2]);
        assert!(lagging_clusters(&[0.01, 0.5, 0.02], &[]).is_empty());
        assert!(lagging_clusters(&[1e6], &[]).is_empty());
        assert!(lagging_clusters(&[], &[]).is_empty());
    }
}
