//! The contiguous arrays the constraint iteration runs on (DESIGN.md, "hot loops run on
//! contiguous arrays"). `Prepare` gathers them from the components once per step (bead
//! configuration, and each worm's gait, K_b and dL into its layout), every Broyden
//! iteration works on them (loads, mobility solve, tentative kinematics, residuals) and
//! `Commit` scatters the accepted step back. Beads are ordered worm by worm, head first,
//! then the passive spheres; links likewise, so worm w's links are `layout.links` and its
//! beads `layout.beads`. The load stages read the configuration the scheme evaluates its
//! loads at through [`SolverArrays::load_positions`] and [`SolverArrays::load_tangents`]
//! and add to [`SolverArrays::applied_forces`] and [`SolverArrays::applied_torques`].
//! The held pillars, which never move, have their own one view, [`PillarView`]: their
//! centres and radii in `Fixed::pillar_index` order, gathered once from the pillar
//! entities and shared (not copied) by the held-pillar solve, the barrier, the flow
//! sampling and the contact checks.

use crate::Vec3;
use crate::components::{Fixed, Gait, Position, Radius};
use crate::failure::StepFailure;
use crate::geometry::{CellList, separation};
use crate::mobility::Motion;
use bevy_ecs::prelude::*;
use std::ops::Range;
use std::sync::Arc;

/// Where one worm sits in the arrays.
#[derive(Debug, Clone, PartialEq)]
pub struct WormLayout {
    /// The worm entity.
    pub entity: Entity,
    /// Its beads' indices in the particle arrays.
    pub beads: Range<usize>,
    /// Its links' indices in the multiplier and residual arrays (beads - 1 of them).
    pub links: Range<usize>,
    /// Rest link length dL.
    pub link_length: f64,
    /// Bending modulus K_b.
    pub bending_modulus: f64,
    /// The worm's gait.
    pub gait: Gait,
}

impl WormLayout {
    /// Worm length L = N dL.
    pub fn length(&self) -> f64 {
        self.beads.len() as f64 * self.link_length
    }
}

/// The configuration the load stages evaluate at and the loads they add to (see
/// [`SolverArrays::load_point`]); every slice is in particle order.
pub struct LoadPoint<'a> {
    /// Worm layouts (each worm's beads, links, dL, K_b and gait).
    pub worms: &'a [WormLayout],
    /// Bead and sphere centres.
    pub positions: &'a [Vec3],
    /// Bead tangents.
    pub tangents: &'a [Vec3],
    /// Radii.
    pub radii: &'a [f64],
    /// The time of the configuration.
    pub time: f64,
    /// Applied forces to add to.
    pub forces: &'a mut [Vec3],
    /// Applied torques to add to.
    pub torques: &'a mut [Vec3],
}

/// The iterate's copy when the loads are evaluated at the iterate, else the accepted one.
pub fn pick<'a>(at_iterate: bool, accepted: &'a [Vec3], iterate: &'a [Vec3]) -> &'a [Vec3] {
    if at_iterate { iterate } else { accepted }
}

/// What the multistep schemes remember of the last accepted step.
#[derive(Debug, Clone, PartialEq)]
pub struct History {
    /// Y^{n-1}: bead centres before the last step.
    pub positions: Vec<Vec3>,
    /// The rotation vector that took t^{n-1} to t^n, per bead.
    pub rotations: Vec<Vec3>,
    /// The motion (V, Omega) the last step used.
    pub motion: Motion,
}

/// The solver's working state for one step.
#[derive(Resource, Debug, Default)]
pub struct SolverArrays {
    /// Worm layouts in output order.
    pub worms: Vec<WormLayout>,
    /// Passive spheres' indices in the particle arrays (after every worm's beads).
    pub spheres: Range<usize>,
    /// Bead and sphere entities in particle order.
    pub entities: Vec<Entity>,
    /// Y^n of every bead, as `Prepare` gathered it from the `Position` components (the
    /// state itself lives there: after `Commit` this is the step's start).
    pub positions: Vec<Vec3>,
    /// t^n of every bead.
    pub tangents: Vec<Vec3>,
    /// Bead radii.
    pub radii: Vec<f64>,
    /// Every force but the constraints' at the load configuration: barrier F^B, the
    /// spheres' constant loads and user forces (filled by the load stages).
    pub applied_forces: Vec<Vec3>,
    /// Every torque but the constraints': bending tau^E, drive tau^D, constant and user
    /// torques (filled by the load stages).
    pub applied_torques: Vec<Vec3>,
    /// The time the load stages evaluate at: t^n (explicit schemes) or t^{n+1} (`Bdf2`).
    pub load_time: f64,
    /// Whether the loads are evaluated at the iterate (`Bdf2`) rather than at the
    /// accepted configuration (explicit schemes).
    pub loads_at_iterate: bool,
    /// Total force of the current iterate: applied plus F^C(lambda).
    pub forces: Vec<Vec3>,
    /// Total torque of the current iterate: applied plus tau^C(lambda).
    pub torques: Vec<Vec3>,
    /// Motion of the current iterate.
    pub motion: Motion,
    /// The last accepted step, if the multistep history is valid (it is not at the start
    /// or after a step was subdivided).
    pub history: Option<History>,
    /// Tentative Y^{n+1} of the current iterate.
    pub trial_positions: Vec<Vec3>,
    /// Tentative t^{n+1} of the current iterate.
    pub trial_tangents: Vec<Vec3>,
    /// Rotation vectors taking t^n to the iterate's t^{n+1}.
    pub trial_rotations: Vec<Vec3>,
    /// Implicit scheme: residual of the position update of each bead.
    pub position_residuals: Vec<Vec3>,
    /// Implicit scheme: residual of the rotation update of each bead.
    pub rotation_residuals: Vec<Vec3>,
    /// lambda_j of the current iterate.
    pub multipliers: Vec<Vec3>,
    /// g_j of the current iterate's tentative configuration.
    pub residuals: Vec<Vec3>,
    /// Implicit scheme with the stresslets in the step: the stresslet coordinates of every
    /// bead and sphere (five each) the current iterate's mobility solve is given; empty
    /// otherwise.
    pub inner_unknowns: Vec<f64>,
    /// The backend's residuals of the inner conditions after that solve (FCM: W_p of
    /// every particle of the solve, five each); empty when no inner unknowns were given.
    pub inner_residuals: Vec<f64>,
}

impl SolverArrays {
    /// Lay out arrays for worms, each given by its layout fields and bead entities
    /// (the ranges of `layout` are assigned here, in the given order), then spheres.
    pub fn new(worms: &[(WormLayout, Vec<Entity>)], spheres: &[Entity]) -> Self {
        let mut arrays = SolverArrays::default();
        let (mut bead, mut link) = (0, 0);
        for (layout, beads) in worms {
            let n = beads.len();
            arrays.worms.push(WormLayout {
                beads: bead..bead + n,
                links: link..link + n.saturating_sub(1),
                ..layout.clone()
            });
            arrays.entities.extend(beads.iter().copied());
            bead += n;
            link += n.saturating_sub(1);
        }
        arrays.entities.extend_from_slice(spheres);
        arrays.spheres = bead..bead + spheres.len();
        let bead = arrays.spheres.end;
        let zeros = vec![Vec3::zeros(); bead];
        arrays.positions = zeros.clone();
        arrays.tangents = zeros.clone();
        arrays.radii = vec![0.0; bead];
        arrays.applied_forces = zeros.clone();
        arrays.applied_torques = zeros.clone();
        arrays.forces = zeros.clone();
        arrays.torques = zeros.clone();
        arrays.trial_positions = zeros.clone();
        arrays.trial_tangents = zeros.clone();
        arrays.trial_rotations = zeros.clone();
        arrays.position_residuals = zeros.clone();
        arrays.rotation_residuals = zeros;
        arrays.motion = Motion::zeros(bead);
        arrays.multipliers = vec![Vec3::zeros(); link];
        arrays.residuals = vec![Vec3::zeros(); link];
        arrays
    }

    /// Arrays for one passive worm of `beads` beads (K_b = 1), for tests and tools that
    /// work on a configuration without a world.
    pub fn single_worm(beads: usize, link_length: f64) -> Self {
        let layout = WormLayout {
            entity: Entity::PLACEHOLDER,
            beads: 0..0,
            links: 0..0,
            link_length,
            bending_modulus: 1.0,
            gait: Gait::Passive,
        };
        Self::new(&[(layout, vec![Entity::PLACEHOLDER; beads])], &[])
    }

    /// Bead and sphere centres where the load stages evaluate, and where the mobility is
    /// solved: the iterate's tentative Y^{n+1} under `Bdf2`, the accepted Y^n under the
    /// explicit schemes.
    pub fn load_positions(&self) -> &[Vec3] {
        pick(
            self.loads_at_iterate,
            &self.positions,
            &self.trial_positions,
        )
    }

    /// What a load stage reads and fills: the configuration the loads are evaluated at
    /// and the applied-load accumulators (a user force in `StepSystems::External` adds
    /// to `forces[p]` for the particle with `ParticleIndex(p)`).
    pub fn load_point(&mut self) -> LoadPoint<'_> {
        LoadPoint {
            worms: &self.worms,
            positions: pick(
                self.loads_at_iterate,
                &self.positions,
                &self.trial_positions,
            ),
            tangents: pick(self.loads_at_iterate, &self.tangents, &self.trial_tangents),
            radii: &self.radii,
            time: self.load_time,
            forces: &mut self.applied_forces,
            torques: &mut self.applied_torques,
        }
    }

    /// Zero the applied loads before the load stages fill them.
    pub fn clear_applied_loads(&mut self) {
        self.applied_forces.fill(Vec3::zeros());
        self.applied_torques.fill(Vec3::zeros());
    }

    /// Number of links (multiplier vectors) over all worms.
    pub fn link_count(&self) -> usize {
        self.multipliers.len()
    }

    /// max_j |g_j| / dL over every worm's links.
    pub fn max_residual_over_dl(&self) -> f64 {
        self.worms
            .iter()
            .flat_map(|w| {
                self.residuals[w.links.clone()]
                    .iter()
                    .map(move |g| g.norm() / w.link_length)
            })
            .fold(0.0, f64::max)
    }
}

/// Centres and radii of the pillars, in pillar order.
#[derive(Debug, Default, PartialEq)]
pub struct PillarGeometry {
    /// Pillar centres.
    pub centres: Vec<Vec3>,
    /// Pillar radii R_p.
    pub radii: Vec<f64>,
}

/// The pillars' geometry as a resource, shared by everything that reads it.
#[derive(Resource, Debug, Clone, Default)]
pub struct PillarView(pub Arc<PillarGeometry>);

impl PillarView {
    /// Gather the pillar entities of `world` (`Fixed`, `Position`, `Radius`).
    pub fn from_world(world: &mut World) -> Self {
        let mut pillars: Vec<(usize, Vec3, f64)> = world
            .query::<(&Fixed, &Position, &Radius)>()
            .iter(world)
            .map(|(f, y, r)| (f.pillar_index, y.0, r.0))
            .collect();
        pillars.sort_by_key(|(index, _, _)| *index);
        Self(Arc::new(PillarGeometry {
            centres: pillars.iter().map(|(_, y, _)| *y).collect(),
            radii: pillars.iter().map(|(_, _, r)| *r).collect(),
        }))
    }

    /// Pillars with these centres and radii (for tests and tools outside a world).
    pub fn new(centres: Vec<Vec3>, radii: Vec<f64>) -> Self {
        Self(Arc::new(PillarGeometry { centres, radii }))
    }

    /// The pillar centres.
    pub fn centres(&self) -> &[Vec3] {
        &self.0.centres
    }

    /// The pillar radii.
    pub fn radii(&self) -> &[f64] {
        &self.0.radii
    }

    /// Number of pillars.
    pub fn len(&self) -> usize {
        self.0.centres.len()
    }

    /// Whether there are no pillars.
    pub fn is_empty(&self) -> bool {
        self.0.centres.is_empty()
    }

    /// The deepest entry of a particle at `positions` (radii `radii`, nearest images in
    /// `periodic_box`) into a pillar, centre distance below [`entry_distance`], reported
    /// as found by `stage`.
    pub fn deepest_entry(
        &self,
        stage: &'static str,
        positions: &[Vec3],
        radii: &[f64],
        periodic_box: Option<[f64; 3]>,
    ) -> Option<StepFailure> {
        self.contacts(radii, periodic_box)
            .deepest(stage, positions, radii)
    }

    /// The pillars binned for the contact checks of particles no larger than the
    /// largest of `radii`, to query body by body.
    pub fn contacts(&self, radii: &[f64], periodic_box: Option<[f64; 3]>) -> PillarContacts<'_> {
        // Only pillars within the widest contact distance can overlap: a cell list finds
        // them in time linear in the particles.
        let largest = |radii: &[f64]| radii.iter().cloned().fold(0.0, f64::max);
        let widest = largest(radii) + largest(self.radii());
        PillarContacts {
            pillars: self,
            near: CellList::of(self.centres(), widest, periodic_box),
            periodic_box,
        }
    }
}

/// The centre distance below which a particle of radius `a` has entered a pillar of
/// radius `radius`: the smaller one's centre is inside the larger. Shallower overlaps
/// (down from contact at a + R) are the barrier's to push apart, as in the seed's model,
/// whose barrier (MODEL.md eq. 19) holds for r < a + R too and stiffens there; the
/// mobility of such a pair is defined (FCM's Gaussians, RPY's overlap forms).
pub fn entry_distance(a: f64, radius: f64) -> f64 {
    a.max(radius)
}

/// The pillars in a cell list as wide as the widest particle-pillar contact distance
/// (`PillarView::contacts`).
pub struct PillarContacts<'a> {
    pillars: &'a PillarView,
    near: CellList,
    periodic_box: Option<[f64; 3]>,
}

impl PillarContacts<'_> {
    /// `PillarView::deepest_entry` for particles no larger than the list was made for:
    /// the candidates of each particle in index order, as an all-pairs loop meets them.
    pub fn deepest(
        &self,
        stage: &'static str,
        positions: &[Vec3],
        radii: &[f64],
    ) -> Option<StepFailure> {
        let mut found = Vec::new();
        let mut deepest = None;
        let mut depth = 0.0;
        for (particle, (y, a)) in positions.iter().zip(radii).enumerate() {
            self.near.sorted_candidates(*y, &mut found);
            for &pillar in &found {
                let (centre, radius) =
                    (self.pillars.centres()[pillar], self.pillars.radii()[pillar]);
                let distance = separation(*y, centre, self.periodic_box).norm();
                let limit = entry_distance(*a, radius);
                if limit - distance > depth {
                    depth = limit - distance;
                    deepest = Some(StepFailure::PillarContact {
                        stage,
                        particle,
                        pillar,
                        distance,
                        limit,
                    });
                }
            }
        }
        deepest
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::validate::SplitMix64;

    /// The all-pairs search the cell list replaces.
    fn deepest_by_all_pairs(
        pillars: &PillarView,
        positions: &[Vec3],
        radii: &[f64],
        periodic_box: Option<[f64; 3]>,
    ) -> Option<(usize, usize, f64)> {
        let mut deepest = None;
        let mut depth = 0.0;
        for (particle, (y, a)) in positions.iter().zip(radii).enumerate() {
            for (pillar, (centre, radius)) in
                pillars.centres().iter().zip(pillars.radii()).enumerate()
            {
                let distance = separation(*y, *centre, periodic_box).norm();
                if entry_distance(*a, *radius) - distance > depth {
                    depth = entry_distance(*a, *radius) - distance;
                    deepest = Some((particle, pillar, distance));
                }
            }
        }
        deepest
    }

    /// Dense random beads among random pillars of two radii, in a periodic box (contacts
    /// across its edges included) and in free space: the cell-listed search names the
    /// contact the all-pairs loop names, bit for bit, or none when there is none.
    #[test]
    fn deepest_entry_is_the_all_pairs_one() {
        let lengths = [30.0, 24.0, 12.0];
        let mut rng = SplitMix64(41);
        let mut contacts = 0;
        for trial in 0..200 {
            let centres: Vec<Vec3> = (0..12).map(|_| rng.point_in(lengths)).collect();
            let radii: Vec<f64> = (0..12).map(|p| [5.84, 2.0][p % 2]).collect();
            let pillars = PillarView::new(centres, radii);
            let count = 1 + trial % 5;
            let positions: Vec<Vec3> = (0..count)
                .map(|_| rng.point_in(lengths) - Vec3::new(0.0, 0.0, 6.0))
                .collect();
            let bead_radii = vec![1.0; count];
            for periodic_box in [Some(lengths), None] {
                let expected =
                    deepest_by_all_pairs(&pillars, &positions, &bead_radii, periodic_box);
                let found = pillars
                    .deepest_entry("test", &positions, &bead_radii, periodic_box)
                    .map(|failure| match failure {
                        StepFailure::PillarContact {
                            particle,
                            pillar,
                            distance,
                            ..
                        } => (particle, pillar, distance),
                        other => panic!("{other:?}"),
                    });
                assert_eq!(found, expected, "trial {trial}, box {periodic_box:?}");
                contacts += usize::from(expected.is_some());
            }
        }
        assert!(contacts > 100, "only {contacts} cases with a contact");
    }
}
