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
//! the barrier from that step on. Near pairs are found with cell lists (the pillars' built
//! once, the moving bodies' at each evaluation), so an evaluation costs time linear in the
//! body count; each particle's pair forces are still summed in the all-pairs order (by
//! partner index), so the sums are those of the all-pairs loop.

use crate::Vec3;
use crate::arrays::{PillarView, SolverArrays};
use crate::components::{BarrierStrength, BeadOf, ParticleIndex, Radius, Sphere};
use crate::geometry::CellList;
use crate::geometry::separation;
use bevy_ecs::prelude::*;
use std::collections::HashMap;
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
    /// The pillars binned for pairs with moving bodies no larger than `pillar_cells.1`.
    pillar_cells: (CellList, f64),
    /// The barrier's reaction on each pillar (pillar order) at the last evaluation.
    pub pillar_reactions: Vec<Vec3>,
}

impl BarrierBodies {
    /// The bodies of `world`: beads and spheres by `ParticleIndex`, pillars from the
    /// world's `PillarView`.
    pub fn from_world(world: &mut World, range: f64, periodic_box: Option<[f64; 3]>) -> Self {
        let mut beads = world.query::<(&ParticleIndex, &BeadOf, &Radius)>();
        let mut largest_moving = 0.0f64;
        let mut moving: Vec<(usize, Kind, Entity)> = beads
            .iter(world)
            .map(|(p, of, radius)| {
                largest_moving = largest_moving.max(radius.0);
                let force = world.get::<BarrierStrength>(of.worm).map_or(0.0, |s| s.0);
                (p.0, Kind::Bead(of.worm_index, of.index, force), of.worm)
            })
            .collect();
        let mut spheres = world
            .query_filtered::<(Entity, &ParticleIndex, &BarrierStrength, &Radius), With<Sphere>>();
        moving.extend(spheres.iter(world).map(|(e, p, s, radius)| {
            largest_moving = largest_moving.max(radius.0);
            (p.0, Kind::Sphere(s.0), e)
        }));
        moving.sort_by_key(|(p, _, _)| *p);
        let pillars = world.resource::<PillarView>().clone();
        let strength_holders = moving.iter().map(|(_, _, holder)| *holder).collect();
        let kinds: Vec<Kind> = moving.into_iter().map(|(_, kind, _)| kind).collect();
        Self::new(
            kinds,
            strength_holders,
            pillars,
            largest_moving,
            range,
            periodic_box,
        )
    }

    /// The bodies `moving` (with their F_ref holders) and the `pillars`, the
    /// pillars binned for moving bodies up to radius `largest_moving`.
    fn new(
        mut kinds: Vec<Kind>,
        strength_holders: Vec<Entity>,
        pillars: PillarView,
        largest_moving: f64,
        range: f64,
        periodic_box: Option<[f64; 3]>,
    ) -> Self {
        kinds.extend((0..pillars.len()).map(|_| Kind::Pillar));
        let pillar_cells = (
            CellList::of(
                pillars.centres(),
                pair_reach(range, largest_moving, pillars.radii()),
                periodic_box,
            ),
            largest_moving,
        );
        Self {
            kinds,
            strength_holders,
            pillar_reactions: vec![Vec3::zeros(); pillars.len()],
            pillars,
            range,
            periodic_box,
            pillar_cells,
        }
    }

    /// Add F^B at `positions` (the moving particles, in particle order, with `radii`)
    /// to `forces`, and record the pillars' reactions.
    pub fn add_forces(&mut self, positions: &[Vec3], radii: &[f64], forces: &mut [Vec3]) {
        let mut reactions = std::mem::take(&mut self.pillar_reactions);
        reactions.fill(Vec3::zeros());
        let reach = pair_reach(self.range, largest(radii), radii);
        let moving = Partners::Near(CellList::of(positions, reach, self.periodic_box));
        self.accumulate(
            &self.kinds[..positions.len()],
            positions,
            radii,
            forces,
            &moving,
            Some(&mut reactions),
        );
        self.pillar_reactions = reactions;
    }

    /// Add to `forces` the F^B that the particles `particles` (the beads of a worm, or
    /// of worms in contact: index ranges taken in order, at `positions` with `radii` in
    /// that order) exert on each other and receive from the pillars: the barrier as a
    /// Jacobian model of those worms sees it.
    pub fn add_forces_among(
        &self,
        particles: &[Range<usize>],
        positions: &[Vec3],
        radii: &[f64],
        forces: &mut [Vec3],
    ) {
        let kinds: Vec<Kind> = particles
            .iter()
            .flat_map(|range| self.kinds[range.clone()].iter().copied())
            .collect();
        self.accumulate(&kinds, positions, radii, forces, &Partners::All, None);
    }

    /// The pairs of worms (w < v) with beads within `reach` times the barrier's R_ref of
    /// each other at `positions` (the moving bodies in particle order, with `radii`):
    /// each pair once, with its closest beads' separation over their R_ref, closest
    /// first (ties in worm order).
    pub fn worms_in_reach(&self, positions: &[Vec3], radii: &[f64], reach: f64) -> Vec<WormPair> {
        let cells = CellList::of(
            positions,
            reach * pair_reach(self.range, largest(radii), radii),
            self.periodic_box,
        );
        let mut closest: HashMap<(usize, usize), f64> = HashMap::new();
        let mut near = Vec::new();
        for (n, &kind) in self.kinds.iter().enumerate().take(positions.len()) {
            let Kind::Bead(w, _, _) = kind else { continue };
            cells.sorted_candidates(positions[n], &mut near);
            for &m in near.iter().filter(|&&m| m > n) {
                let Kind::Bead(v, _, _) = self.kinds[m] else {
                    continue;
                };
                if v == w {
                    continue;
                }
                let r_ref = self.range * (radii[n] + radii[m]);
                let ratio =
                    separation(positions[n], positions[m], self.periodic_box).norm() / r_ref;
                if ratio < reach {
                    let key = (w.min(v), w.max(v));
                    let entry = closest.entry(key).or_insert(ratio);
                    *entry = entry.min(ratio);
                }
            }
        }
        let mut pairs: Vec<WormPair> = closest
            .into_iter()
            .map(|((w, v), separation_over_reach)| WormPair {
                worms: (w, v),
                separation_over_reach,
            })
            .collect();
        pairs.sort_by(|a, b| {
            a.separation_over_reach
                .total_cmp(&b.separation_over_reach)
                .then(a.worms.cmp(&b.worms))
        });
        pairs
    }

    /// The barrier among the moving bodies `moving` (at `positions`; each one's partners
    /// among them from `partners`) and between them and every pillar near them.
    fn accumulate(
        &self,
        moving: &[Kind],
        positions: &[Vec3],
        radii: &[f64],
        forces: &mut [Vec3],
        partners: &Partners,
        mut reactions: Option<&mut [Vec3]>,
    ) {
        let largest_moving = largest(radii);
        let rebinned;
        let pillar_cells = if largest_moving <= self.pillar_cells.1 {
            &self.pillar_cells.0
        } else {
            let reach = pair_reach(self.range, largest_moving, self.pillars.radii());
            rebinned = CellList::of(self.pillars.centres(), reach, self.periodic_box);
            &rebinned
        };
        let mut near = Vec::new();
        let mut near_pillars = Vec::new();
        for (n, force_on_n) in forces.iter_mut().enumerate().take(moving.len()) {
            let (kind, position, radius) = (moving[n], positions[n], radii[n]);
            match partners {
                Partners::Near(cells) => cells.sorted_candidates(position, &mut near),
                Partners::All => {
                    near.clear();
                    near.extend(0..moving.len());
                }
            }
            pillar_cells.sorted_candidates(position, &mut near_pillars);
            let mut total = Vec3::zeros();
            let others = near
                .iter()
                .filter(|&&m| m != n)
                .map(|&m| (m, moving[m], positions[m], radii[m]));
            let pillars = near_pillars.iter().map(|&p| {
                (
                    moving.len() + p,
                    Kind::Pillar,
                    self.pillars.centres()[p],
                    self.pillars.radii()[p],
                )
            });
            for (m, other, other_position, other_radius) in others.chain(pillars) {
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

/// Two worms whose beads come near each other (`BarrierBodies::worms_in_reach`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WormPair {
    /// The worms' indices, the smaller first.
    pub worms: (usize, usize),
    /// Their closest beads' separation over the barrier's R_ref for those beads.
    pub separation_over_reach: f64,
}

/// Where a moving body's partners among the moving bodies are looked for.
enum Partners {
    /// Every moving body (one worm's few beads).
    All,
    /// The moving bodies binned in these cells.
    Near(CellList),
}

/// The largest of `radii` (0 for none).
fn largest(radii: &[f64]) -> f64 {
    radii.iter().copied().fold(0.0, f64::max)
}

/// The barrier's reach R_ref = range (a_n + a_m) for a body of radius `radius` against
/// the largest of `others`.
fn pair_reach(range: f64, radius: f64, others: &[f64]) -> f64 {
    range * (radius + largest(others))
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A reproducible stream of numbers in [0, 1) (xorshift).
    fn uniform(state: &mut u64) -> f64 {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    /// The all-pairs barrier: every ordered pair of bodies, nearest image.
    fn all_pairs(
        bodies: &BarrierBodies,
        positions: &[Vec3],
        radii: &[f64],
    ) -> (Vec<Vec3>, Vec<Vec3>) {
        let moving = positions.len();
        let body = |k: usize| match k < moving {
            true => (bodies.kinds[k], positions[k], radii[k]),
            false => (
                Kind::Pillar,
                bodies.pillars.centres()[k - moving],
                bodies.pillars.radii()[k - moving],
            ),
        };
        let mut forces = vec![Vec3::zeros(); moving];
        let mut reactions = vec![Vec3::zeros(); bodies.pillars.len()];
        for (n, force) in forces.iter_mut().enumerate() {
            for m in (0..bodies.kinds.len()).filter(|&m| m != n) {
                let ((a, y, r), (b, z, s)) = (body(n), body(m));
                if let Some(force_ref) = pair_force_ref(a, b) {
                    let f =
                        barrier_force(separation(y, z, bodies.periodic_box), r + s, 1.1, force_ref);
                    *force += f;
                    if m >= moving {
                        reactions[m - moving] -= f;
                    }
                }
            }
        }
        (forces, reactions)
    }

    /// Random dense configurations in periodic boxes (one short axis of one or two cells,
    /// positions unwrapped up to a box length away, worms straddling the box edges) and in
    /// free space: the cell-listed barrier equals the all-pairs sum to 1e-12 of the
    /// largest force, pillars' reactions included, and pairs across the box edge act.
    #[test]
    fn cell_lists_give_the_all_pairs_barrier() {
        let mut state = 0x2545_f491_4f6c_dd1d;
        for periodic_box in [Some([24.0, 21.0, 2.5]), Some([18.0, 18.0, 9.0]), None] {
            let edges = periodic_box.unwrap_or([20.0; 3]);
            let mut kinds = Vec::new();
            let mut positions = Vec::new();
            let mut radii = Vec::new();
            // 40 worms of 6 beads: a random start, links of 2.2 in random directions.
            for w in 0..40 {
                let mut y = Vec3::from_fn(|d, _| (uniform(&mut state) * 3.0 - 1.0) * edges[d]);
                if w < 4 {
                    // Heads just inside the lower x edge, swimming out of the box.
                    y.x = 0.3;
                }
                for i in 0..6 {
                    kinds.push(Kind::Bead(w, i, 50.0 + w as f64));
                    positions.push(y);
                    radii.push(1.0);
                    let step = Vec3::from_fn(|_, _| uniform(&mut state) - 0.5).normalize();
                    y += 2.2 * if w < 4 { -Vec3::x() } else { step };
                }
            }
            for _ in 0..10 {
                kinds.push(Kind::Sphere(80.0));
                positions.push(Vec3::from_fn(|d, _| uniform(&mut state) * edges[d]));
                radii.push(1.7);
            }
            let pillars = PillarView::new(
                (0..6)
                    .map(|_| Vec3::from_fn(|d, _| uniform(&mut state) * edges[d]))
                    .collect(),
                vec![3.0; 6],
            );
            let holders = vec![Entity::PLACEHOLDER; kinds.len()];
            let mut bodies = BarrierBodies::new(kinds, holders, pillars, 1.7, 1.1, periodic_box);
            let mut forces = vec![Vec3::zeros(); positions.len()];
            bodies.add_forces(&positions, &radii, &mut forces);
            let (expected, reactions) = all_pairs(&bodies, &positions, &radii);
            let scale = expected.iter().map(|f| f.norm()).fold(0.0, f64::max);
            assert!(scale > 0.0);
            for (n, (got, want)) in forces.iter().zip(&expected).enumerate() {
                assert!(
                    (got - want).norm() <= 1e-12 * scale,
                    "{periodic_box:?} {n}: {got} vs {want}"
                );
            }
            for (got, want) in bodies.pillar_reactions.iter().zip(&reactions) {
                assert!((got - want).norm() <= 1e-12 * scale, "{got} vs {want}");
            }
            if let Some(edges) = periodic_box {
                // Some interacting pair meets only through a periodic image: its raw
                // separation is more than half a box in x.
                let across = (0..positions.len()).any(|n| {
                    (0..positions.len()).any(|m| {
                        let direct = positions[n] - positions[m];
                        let image = separation(positions[n], positions[m], periodic_box);
                        (direct.x - image.x).abs() > 0.5 * edges[0]
                            && pair_force_ref(bodies.kinds[n], bodies.kinds[m]).is_some()
                            && image.norm() < 1.1 * (radii[n] + radii[m])
                    })
                });
                assert!(
                    across,
                    "{periodic_box:?}: no interacting pair across the box edge"
                );
            }
        }
    }
}
