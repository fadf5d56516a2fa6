//! The `Barrier` stage: steric repulsion (MODEL.md section 2, "Barrier", the seed's
//! eq. 19 with the sign that repels) between beads and pillars, between beads of
//! different worms, between non-adjacent beads of one worm, and between passive spheres
//! and everything else. With a periodic box the nearest image is used. F_ref is the
//! bead's worm's (or the sphere's) against a pillar; between two moving bodies the
//! larger of the two, so that every pair force is equal and opposite. Pillars receive
//! the reactions, which their holding forces carry.

use crate::Vec3;
use crate::components::{BarrierStrength, BeadOf, Fixed, Force, Position, Radius, Sphere};
use crate::resources::{BarrierRange, PeriodicBox};
use crate::scene::resolve::separation;
use bevy_ecs::prelude::*;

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
#[derive(Clone, Copy)]
enum Kind {
    /// A bead: its worm, its index along the worm and the worm's F_ref.
    Bead(Entity, usize, f64),
    /// A passive sphere and its F_ref.
    Sphere(f64),
    /// A fixed pillar.
    Pillar,
}

/// One particle as the barrier sees it.
struct Body {
    entity: Entity,
    position: Vec3,
    radius: f64,
    kind: Kind,
}

/// F_ref of the pair (n, m), or `None` when the pair does not interact (the same body,
/// neighbouring beads of one worm, or two pillars).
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

/// Add F^B to every bead's and sphere's `Force`, and the reactions to the pillars'
/// `Force` (their holding forces carry them, see `Holding`).
pub fn barrier_forces(
    range: Res<BarrierRange>,
    periodic_box: Res<PeriodicBox>,
    beads: Query<(Entity, &Position, &Radius, &BeadOf)>,
    spheres: Query<(Entity, &Position, &Radius, &BarrierStrength), With<Sphere>>,
    pillars: Query<(Entity, &Position, &Radius), With<Fixed>>,
    strengths: Query<&BarrierStrength>,
    mut forces: Query<&mut Force>,
) {
    let mut bodies: Vec<Body> = beads
        .iter()
        .map(|(entity, position, radius, of)| Body {
            entity,
            position: position.0,
            radius: radius.0,
            kind: Kind::Bead(
                of.worm,
                of.index,
                strengths.get(of.worm).map(|s| s.0).unwrap_or(0.0),
            ),
        })
        .collect();
    bodies.extend(
        spheres
            .iter()
            .map(|(entity, position, radius, strength)| Body {
                entity,
                position: position.0,
                radius: radius.0,
                kind: Kind::Sphere(strength.0),
            }),
    );
    bodies.extend(pillars.iter().map(|(entity, position, radius)| Body {
        entity,
        position: position.0,
        radius: radius.0,
        kind: Kind::Pillar,
    }));
    let mut totals = vec![Vec3::zeros(); bodies.len()];
    for (n, body) in bodies.iter().enumerate() {
        if matches!(body.kind, Kind::Pillar) {
            continue;
        }
        for (m, other) in bodies.iter().enumerate() {
            if m == n {
                continue;
            }
            let Some(force_ref) = pair_force_ref(body.kind, other.kind) else {
                continue;
            };
            let r_nm = separation(body.position, other.position, periodic_box.0);
            let force = barrier_force(r_nm, body.radius + other.radius, range.0, force_ref);
            totals[n] += force;
            if matches!(other.kind, Kind::Pillar) {
                totals[m] -= force;
            }
        }
    }
    for (body, total) in bodies.iter().zip(totals) {
        if let Ok(mut force) = forces.get_mut(body.entity) {
            force.0 += total;
        }
    }
}
