//! The contiguous arrays the constraint iteration runs on (DESIGN.md, "hot loops run on
//! contiguous arrays"). Gathered from the bead components once per step, worked on by
//! every Broyden iteration (loads, mobility solve, tentative kinematics, residuals) and
//! scattered back when the step is accepted. Beads are ordered worm by worm, head first;
//! links likewise, so worm w's links are `layout.links` and its beads `layout.beads`.

use crate::Vec3;
use crate::mobility::Motion;
use bevy_ecs::prelude::*;
use std::ops::Range;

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
}

/// The solver's working state for one step.
#[derive(Resource, Debug, Default)]
pub struct SolverArrays {
    /// Worm layouts in output order.
    pub worms: Vec<WormLayout>,
    /// Bead entities in particle order.
    pub entities: Vec<Entity>,
    /// Y^n of every bead (the accepted configuration).
    pub positions: Vec<Vec3>,
    /// t^n of every bead.
    pub tangents: Vec<Vec3>,
    /// Bead radii.
    pub radii: Vec<f64>,
    /// External forces (barrier, user) gathered from `Force`.
    pub external_forces: Vec<Vec3>,
    /// External torques (elastic, drive, user) gathered from `Torque`.
    pub external_torques: Vec<Vec3>,
    /// Total force of the current iterate: external plus F^C(lambda).
    pub forces: Vec<Vec3>,
    /// Total torque of the current iterate: external plus tau^C(lambda).
    pub torques: Vec<Vec3>,
    /// Motion of the current iterate.
    pub motion: Motion,
    /// Motion of the last accepted step (the multistep history), if any.
    pub previous_motion: Option<Motion>,
    /// Tentative Y^{n+1} of the current iterate.
    pub trial_positions: Vec<Vec3>,
    /// Tentative t^{n+1} of the current iterate.
    pub trial_tangents: Vec<Vec3>,
    /// lambda_j of the current iterate.
    pub multipliers: Vec<Vec3>,
    /// g_j of the current iterate's tentative configuration.
    pub residuals: Vec<Vec3>,
}

impl SolverArrays {
    /// Lay out arrays for worms with the given entities, bead counts and link lengths.
    pub fn new(worms: &[(Entity, Vec<Entity>, f64)]) -> Self {
        let mut arrays = SolverArrays::default();
        let (mut bead, mut link) = (0, 0);
        for (entity, beads, link_length) in worms {
            let n = beads.len();
            arrays.worms.push(WormLayout {
                entity: *entity,
                beads: bead..bead + n,
                links: link..link + n - 1,
                link_length: *link_length,
            });
            arrays.entities.extend(beads.iter().copied());
            bead += n;
            link += n - 1;
        }
        let zeros = vec![Vec3::zeros(); bead];
        arrays.positions = zeros.clone();
        arrays.tangents = zeros.clone();
        arrays.radii = vec![0.0; bead];
        arrays.external_forces = zeros.clone();
        arrays.external_torques = zeros.clone();
        arrays.forces = zeros.clone();
        arrays.torques = zeros.clone();
        arrays.trial_positions = zeros.clone();
        arrays.trial_tangents = zeros;
        arrays.motion = Motion::zeros(bead);
        arrays.multipliers = vec![Vec3::zeros(); link];
        arrays.residuals = vec![Vec3::zeros(); link];
        arrays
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
