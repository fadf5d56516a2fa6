//! Checks of each step's outcome before it is committed: the converged iterate's bead
//! positions and tangents must be finite, and no bead centre may come closer to a pillar
//! centre than contact (a + R: the bead has escaped the barrier into the pillar). A
//! failed check sets the run's [`Failure`], so `Commit` and `Output` do not run and the
//! output ends with the last sound step.

use crate::Vec3;
use crate::arrays::SolverArrays;
use crate::components::{Fixed, Position, Radius};
use crate::engine::StepFailure;
use crate::resources::{Failure, PeriodicBox};
use crate::scene::resolve::separation;
use bevy_ecs::prelude::*;

/// The first bead (in particle order) whose new position or tangent is not finite.
fn first_non_finite(positions: &[Vec3], tangents: &[Vec3]) -> Option<StepFailure> {
    positions
        .iter()
        .zip(tangents)
        .enumerate()
        .find_map(|(particle, (y, t))| {
            [(y, "position"), (t, "tangent")]
                .into_iter()
                .find(|(v, _)| !v.iter().all(|c| c.is_finite()))
                .map(|(v, what)| StepFailure::NonFinite {
                    particle,
                    what,
                    value: format!("{:?}", v.as_slice()),
                })
        })
}

/// The deepest overlap of a particle with a pillar (centre distance below a + R), if
/// any, reported as found by `stage`.
pub fn deepest_pillar_contact(
    stage: &'static str,
    positions: &[Vec3],
    radii: &[f64],
    pillars: &[(usize, Vec3, f64)],
    periodic_box: Option<[f64; 3]>,
) -> Option<StepFailure> {
    let mut deepest: Option<StepFailure> = None;
    let mut depth = 0.0;
    for (particle, (y, a)) in positions.iter().zip(radii).enumerate() {
        for &(pillar, centre, radius) in pillars {
            let distance = separation(*y, centre, periodic_box).norm();
            let contact = a + radius;
            if contact - distance > depth {
                depth = contact - distance;
                deepest = Some(StepFailure::PillarContact {
                    stage,
                    particle,
                    pillar,
                    distance,
                    contact,
                });
            }
        }
    }
    deepest
}

/// End of `Constraint`: check the converged iterate (the configuration `Commit` would
/// accept).
pub fn check_converged_iterate(
    arrays: Res<SolverArrays>,
    periodic_box: Res<PeriodicBox>,
    pillars: Query<(&Fixed, &Position, &Radius)>,
    mut failure: ResMut<Failure>,
) {
    let pillars: Vec<(usize, Vec3, f64)> = pillars
        .iter()
        .map(|(fixed, position, radius)| (fixed.pillar_index, position.0, radius.0))
        .collect();
    let found = first_non_finite(&arrays.trial_positions, &arrays.trial_tangents).or_else(|| {
        deepest_pillar_contact(
            "Commit",
            &arrays.trial_positions,
            &arrays.radii,
            &pillars,
            periodic_box.0,
        )
    });
    if found.is_some() {
        failure.0 = found;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_nan_tangent_is_named_with_its_bead() {
        let positions = vec![Vec3::zeros(); 3];
        let mut tangents = vec![Vec3::x(); 3];
        tangents[2].y = f64::NAN;
        let failure = first_non_finite(&positions, &tangents);
        assert!(
            matches!(
                failure,
                Some(StepFailure::NonFinite {
                    particle: 2,
                    what: "tangent",
                    ..
                })
            ),
            "{failure:?}"
        );
        assert_eq!(first_non_finite(&positions, &[Vec3::x(); 3]), None);
    }

    /// Of two overlapping beads the deeper one is reported; touching is not an overlap.
    #[test]
    fn the_deepest_pillar_overlap_is_reported() {
        let pillars = [(0, Vec3::zeros(), 2.0)];
        let radii = [1.0; 3];
        let positions = [
            Vec3::new(3.0, 0.0, 0.0),
            Vec3::new(0.0, 2.9, 0.0),
            Vec3::new(0.0, 0.0, -2.5),
        ];
        let failure = deepest_pillar_contact("Commit", &positions, &radii, &pillars, None);
        assert!(
            matches!(
                failure,
                Some(StepFailure::PillarContact {
                    stage: "Commit",
                    particle: 2,
                    pillar: 0,
                    ..
                })
            ),
            "{failure:?}"
        );
        assert_eq!(
            deepest_pillar_contact("Commit", &positions[..1], &radii, &pillars, None),
            None
        );
    }
}
