//! Checks of each step's outcome before it is committed: the converged iterate's bead
//! positions and tangents must be finite, and no bead centre may enter a pillar
//! (`arrays::entry_distance`: the bead has escaped the barrier into the pillar). A
//! failed check sets the run's [`Failure`], so `Commit` and `Output` do not run and the
//! output ends with the last sound step.

use crate::Vec3;
use crate::arrays::{PillarView, SolverArrays};
use crate::failure::StepFailure;
use crate::resources::{Failure, PeriodicBox};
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

/// End of `Constraint`: check the converged iterate (the configuration `Commit` would
/// accept).
pub fn check_converged_iterate(
    arrays: Res<SolverArrays>,
    periodic_box: Res<PeriodicBox>,
    pillars: Res<PillarView>,
    mut failure: ResMut<Failure>,
) {
    let found = first_non_finite(&arrays.trial_positions, &arrays.trial_tangents).or_else(|| {
        pillars.deepest_entry(
            "Commit",
            &arrays.trial_positions,
            &arrays.radii,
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

    /// Of two beads whose centres are inside the pillar the deeper one is reported; a
    /// bead overlapping the pillar with its centre outside has not entered it.
    #[test]
    fn the_deepest_pillar_overlap_is_reported() {
        let pillars = PillarView::new(vec![Vec3::zeros()], vec![2.0]);
        let radii = [1.0; 3];
        let positions = [
            Vec3::new(2.5, 0.0, 0.0),
            Vec3::new(0.0, 1.8, 0.0),
            Vec3::new(0.0, 0.0, -1.5),
        ];
        let failure = pillars.deepest_entry("Commit", &positions, &radii, None);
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
            pillars.deepest_entry("Commit", &positions[..1], &radii, None),
            None
        );
    }
}
