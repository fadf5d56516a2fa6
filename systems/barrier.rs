//! The `Barrier` stage: steric repulsion (MODEL.md section 2, "Barrier", the seed's
//! eq. 19 with the sign that repels) between beads and pillars, between beads of
//! different worms, between non-adjacent beads of one worm, and between passive spheres
//! and everything else. With a periodic box the nearest image is used. F_ref is the
//! bead's worm's (or the sphere's) against a pillar; between two moving bodies the
//! larger of the two, so that every pair force is equal and opposite. Pillars receive
//! the reactions, which their holding forces carry. `Barrier` evaluates it at the load
//! configuration: once per step for the explicit schemes, at every iterate under `Bdf2`
//! (with the other loads of the new time level, so a step cannot overrun the barrier's
//! stiffness). Each step's `Prepare` reads every F_ref from its `BarrierStrength`
//! component ([`gather_barrier_strengths`]), so a `Control` system that edits one changes
//! the barrier from that step on.

use crate::Vec3;
use crate::arrays::{PillarView, SolverArrays};
use crate::components::{BarrierStrength, BeadOf, ParticleIndex, Sphere};
use crate::geometry::separation;
use bevy_ecs::prelude::*;
use std::ops::Range;

/// The barrier force on particle n from particle m, for separation `r_nm = Y_n - Y_m`,
/// radii sum `contact = a_n + a_m`, range factor `range` (R_ref = range * contact) and
/// force scale `force_ref`. Zero beyond R_ref.
pub fn barrier_force(r_nm: Vec3, contact: f64, range: f64, force_ref: f64) -> Vec3 {
    let r_ref = range * contact;
    let r2 = r_nm.norm_squared();
    if r2 > r_ref * r_ref {
        return Vec3::zeros();
    }
    let ratio = (r_ref * r_ref - r2) / (r_ref * r_ref - contact * contact);
    force_ref / contact * ratio.powi(4) * r_nm
}

/// What a particle is to the barrier.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    /// A bead: its worm's index, its index along the worm and the worm's F_ref.
    Bead(usize, usize, f64),
    /// A passive sphere and its F_ref.
    Sphere(f64),
    /// A fixed pillar.
    Pillar,
}

/// F_ref of the pair (n, m), or `None` when the pair does not interact (neighbouring
/// beads of one worm, or two pillars).
fn pair_force_ref(n: Kind, m: Kind) -> Option<f64> {
    match (n, m) {
        (Kind::Pillar, Kind::Pillar) => None,
        (Kind::Bead(w, i, own), Kind::Bead(v, j, _)) if w == v => {
            (i.abs_diff(j) > 1).then_some(own)
        }
        (Kind::Bead(_, _, a) | Kind::Sphere(a), Kind::Bead(_, _, b) | Kind::Sphere(b)) => {
            Some(a.max(b))
        }
        (Kind::Bead(_, _, f) | Kind::Sphere(f), Kind::Pillar)
        | (Kind::Pillar, Kind::Bead(_, _, f) | Kind::Sphere(f)) => Some(f),
    }
}

/// Every body the barrier acts between: the moving particles in the solver's particle
/// order (beads, then spheres), then the pillars, which never move. Built once per run
/// from the components, with the F_ref of each moving body refreshed every step from its
/// `BarrierStrength`; evaluated by the `Barrier` stage, and per worm by the implicit
/// scheme's Jacobian model.
#[derive(Resource, Debug, Clone)]
pub struct BarrierBodies {
    kinds: Vec<Kind>,
    /// The entity whose `BarrierStrength` is F_ref of each moving body (particle order):
    /// a bead's worm, or the sphere itself.
    strength_holders: Vec<Entity>,
    pillars: PillarView,
    range: f64,
    periodic_box: Option<[f64; 3]>,
    /// The barrier's reaction on each pillar (pillar order) at the last evaluation.
    pub pillar_reactions: Vec<Vec3>,
}

impl BarrierBodies {
    /// The bodies of `world`: beads and spheres by `ParticleIndex`, pillars from the
    /// world's `PillarView`.
    pub fn from_world(world: &mut World, range: f64, periodic_box: Option<[f64; 3]>) -> Self {
        let mut beads = world.query::<(&ParticleIndex, &BeadOf)>();
        let mut moving: Vec<(usize, Kind, Entity)> = beads
            .iter(world)
            .map(|(p, of)| {
                let force = world.get::<BarrierStrength>(of.worm).map_or(0.0, |s| s.0);
                (p.0, Kind::Bead(of.worm_index, of.index, force), of.worm)
            })
            .collect();
        let mut spheres =
            world.query_filtered::<(Entity, &ParticleIndex, &BarrierStrength), With<Sphere>>();
        moving.extend(
            spheres
                .iter(world)
                .map(|(e, p, s)| (p.0, Kind::Sphere(s.0), e)),
        );
        moving.sort_by_key(|(p, _, _)| *p);
        let pillars = world.resource::<PillarView>().clone();
        let strength_holders = moving.iter().map(|(_, _, holder)| *holder).collect();
        let mut kinds: Vec<Kind> = moving.into_iter().map(|(_, kind, _)| kind).collect();
        kinds.extend((0..pillars.len()).map(|_| Kind::Pillar));
        Self {
            kinds,
            strength_holders,
            pillar_reactions: vec![Vec3::zeros(); pillars.len()],
            pillars,
            range,
            periodic_box,
        }
    }

    /// Add F^B at `positions` (the moving particles, in particle order, with `radii`)
    /// to `forces`, and record the pillars' reactions.
    pub fn add_forces(&mut self, positions: &[Vec3], radii: &[f64], forces: &mut [Vec3]) {
        let mut reactions = std::mem::take(&mut self.pillar_reactions);
        reactions.fill(Vec3::zeros());
        self.accumulate(
            &self.kinds[..positions.len()],
            positions,
            radii,
            forces,
            Some(&mut reactions),
        );
        self.pillar_reactions = reactions;
    }

    /// Add to `forces` the F^B that the particles `particles` (a worm's beads, at
    /// `positions` with `radii`, in order) exert on each other and receive from the
    /// pillars: the barrier as one worm's Jacobian model sees it.
    pub fn add_forces_within(
        &self,
        particles: Range<usize>,
        positions: &[Vec3],
        radii: &[f64],
        forces: &mut [Vec3],
    ) {
        self.accumulate(&self.kinds[particles], positions, radii, forces, None);
    }

    /// The barrier among the moving bodies `moving` (at `positions`) and between them
    /// and every pillar.
    fn accumulate(
        &self,
        moving: &[Kind],
        positions: &[Vec3],
        radii: &[f64],
        forces: &mut [Vec3],
        mut reactions: Option<&mut [Vec3]>,
    ) {
        let count = moving.len() + self.pillars.len();
        let body = |k: usize| -> (Kind, Vec3, f64) {
            match moving.get(k) {
                Some(kind) => (*kind, positions[k], radii[k]),
                None => {
                    let p = k - moving.len();
                    (
                        Kind::Pillar,
                        self.pillars.centres()[p],
                        self.pillars.radii()[p],
                    )
                }
            }
        };
        for (n, force_on_n) in forces.iter_mut().enumerate().take(moving.len()) {
            let (kind, position, radius) = body(n);
            let mut total = Vec3::zeros();
            for m in (0..count).filter(|&m| m != n) {
                let (other, other_position, other_radius) = body(m);
                let Some(force_ref) = pair_force_ref(kind, other) else {
                    continue;
                };
                let r_nm = separation(position, other_position, self.periodic_box);
                let force = barrier_force(r_nm, radius + other_radius, self.range, force_ref);
                total += force;
                if let Some(reactions) = reactions.as_deref_mut()
                    && m >= moving.len()
                {
                    reactions[m - moving.len()] -= force;
                }
            }
            *force_on_n += total;
        }
    }
}

/// `Prepare`: read each moving body's F_ref from its `BarrierStrength` (a body whose
/// holder has none keeps the F_ref it had).
pub fn gather_barrier_strengths(
    mut bodies: ResMut<BarrierBodies>,
    strengths: Query<&BarrierStrength>,
) {
    let bodies = &mut *bodies;
    for (kind, holder) in bodies.kinds.iter_mut().zip(&bodies.strength_holders) {
        if let (Kind::Bead(_, _, force) | Kind::Sphere(force), Ok(strength)) =
            (kind, strengths.get(*holder))
        {
            *force = strength.0;
        }
    }
}

/// `Barrier`: add F^B of the load configuration to the applied forces.
pub fn barrier_forces(mut bodies: ResMut<BarrierBodies>, mut arrays: ResMut<SolverArrays>) {
    let load = arrays.load_point();
    bodies.add_forces(load.positions, load.radii, load.forces);
}
