//! When an implicit step's iterate may end the step (MODEL.md section 4; docs/fcm.md
//! section 2, "What a step's written motion satisfies"). A scaled kinematic row
//! (R_Y / l, with l = dL for a worm's bead and a for a sphere, or R_theta) bounds the
//! position error the step commits, and the kinematic tolerance bounds it absolutely.
//! Alone that lets a short step end without solving anything: when c dt |V| / l is
//! below the tolerance the first iterate passes, a sphere started at rest never moves,
//! and the stresslets carried by the step (R_S = c dt W) stay at their first guess, so
//! the written velocities lose the rigid-particle condition (seed eq. 24) by about
//! tolerance / (c dt). So every row is also held to the size of the step's motion,
//! V_max = max_p max(|V_p|, a_p |Omega_p|) over the moving particles:
//! - a kinematic row to [`DISPLACEMENT_TOLERANCE_PER_KINEMATIC`] times the kinematic
//!   tolerance of the step's largest displacement c dt V_max (the step's increment solved
//!   to that relative accuracy), but never below the round-off of the positions;
//! - an inner row to the backend's own inner tolerance (FCM's `stresslet_tolerance`) of
//!   c dt V_max / a_p, so that the strain rate left, in velocity units a_p |W_p|, is at
//!   most that tolerance times V_max, whatever dt is.
//!
//! At the paper's steps (300 per period) the kinematic tolerance is the tighter bound,
//! and the steps are those of the position test alone.

use crate::Vec3;
use crate::mobility::Motion;

/// The relative accuracy of a step's increment per unit kinematic tolerance (1e-5 at
/// the default kinematic tolerance 1e-7, the same tie as the stresslet tolerance's).
pub const DISPLACEMENT_TOLERANCE_PER_KINEMATIC: f64 = 100.0;

/// Round-off of a position, in units of its magnitude: a row below this many machine
/// epsilons of the largest |Y| cannot be resolved further.
const POSITION_ROUND_OFF: f64 = 16.0 * f64::EPSILON;

/// The smallest inner tolerance the rows are held to: the strain rates of one Stokes
/// solve carry round-off of about 1e-13 of |V| / a.
const INNER_ROUND_OFF: f64 = 1e-12;

/// The thresholds of one iterate's rows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Acceptance {
    /// The solver's kinematic tolerance (scaled rows).
    kinematic_tolerance: f64,
    /// The backend's inner tolerance (relative, in velocity units).
    inner_tolerance: f64,
    /// c dt V_max: the largest displacement of the step.
    displacement: f64,
    /// The round-off of the largest position.
    round_off: f64,
}

impl Acceptance {
    /// The thresholds for an iterate whose moving particles (the first
    /// `positions.len()` of `motion`) have radii `radii` and positions `positions`, in
    /// a step of weight c and length dt (`step_weight` = c dt).
    pub fn new(
        kinematic_tolerance: f64,
        inner_tolerance: f64,
        step_weight: f64,
        motion: &Motion,
        radii: &[f64],
        positions: &[Vec3],
    ) -> Self {
        let fastest = motion
            .velocities
            .iter()
            .zip(&motion.angular_velocities)
            .zip(radii)
            .take(positions.len())
            .map(|((v, w), a)| v.norm().max(a * w.norm()))
            .fold(0.0f64, f64::max);
        let farthest = positions.iter().map(|y| y.norm()).fold(0.0f64, f64::max);
        Self {
            kinematic_tolerance,
            inner_tolerance: inner_tolerance.max(INNER_ROUND_OFF),
            displacement: step_weight * fastest,
            round_off: POSITION_ROUND_OFF * farthest,
        }
    }

    /// The bound on a scaled kinematic row of a body whose rows are scaled by `length`
    /// (dL or a).
    pub fn kinematic_row(&self, length: f64) -> f64 {
        let relative = DISPLACEMENT_TOLERANCE_PER_KINEMATIC * self.kinematic_tolerance;
        if self.displacement == 0.0 {
            // Nothing moves: the position test alone (an increment of zero has no
            // relative accuracy to meet).
            return self.kinematic_tolerance;
        }
        (relative * self.displacement)
            .min(self.kinematic_tolerance * length)
            .max(self.round_off)
            / length
    }

    /// The bound on an inner row (c dt W) of a particle of radius `radius`.
    pub fn inner_row(&self, radius: f64) -> f64 {
        if self.displacement == 0.0 {
            return self.kinematic_tolerance;
        }
        (self.inner_tolerance * self.displacement / radius).min(self.kinematic_tolerance)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn acceptance(dt: f64, speed: f64) -> Acceptance {
        let motion = Motion {
            velocities: vec![Vec3::new(speed, 0.0, 0.0), Vec3::zeros()],
            angular_velocities: vec![Vec3::zeros(), Vec3::new(0.0, 0.0, speed / 4.0)],
        };
        Acceptance::new(1e-7, 1e-5, dt, &motion, &[1.0, 2.0], &[Vec3::zeros(); 2])
    }

    /// At a long step the kinematic tolerance binds; at a short one the rows follow the
    /// step's displacement, so that the relative accuracy of the increment and of the
    /// written strain rates does not depend on dt.
    #[test]
    fn short_steps_are_held_to_their_own_displacement() {
        let long = acceptance(1e-2, 30.0);
        assert_eq!(long.kinematic_row(2.2), 1e-7);
        assert_eq!(long.inner_row(1.0), 1e-7);
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b;
        for dt in [1e-4, 1e-6, 1e-8] {
            let short = acceptance(dt, 0.05);
            let displacement = dt * 0.05;
            assert!(close(short.kinematic_row(1.0), 1e-5 * displacement));
            assert!(close(short.kinematic_row(2.2), 1e-5 * displacement / 2.2));
            assert!(close(short.inner_row(1.0), 1e-5 * displacement));
            assert!(close(short.inner_row(2.0), 0.5e-5 * displacement));
        }
    }

    /// a |Omega| counts as a speed; a still scene keeps the position test; the rows are
    /// never held below the positions' round-off.
    #[test]
    fn rotation_counts_nothing_moving_falls_back_and_round_off_is_a_floor() {
        let still = acceptance(1e-3, 0.0);
        assert_eq!(still.kinematic_row(1.0), 1e-7);
        assert_eq!(still.inner_row(1.0), 1e-7);
        let motion = Motion {
            velocities: vec![Vec3::zeros()],
            angular_velocities: vec![Vec3::new(0.0, 0.0, 1e-3)],
        };
        let turning = Acceptance::new(1e-7, 1e-5, 1e-3, &motion, &[2.0], &[Vec3::zeros()]);
        assert!((turning.kinematic_row(1.0) - 1e-5 * 2e-6).abs() <= 1e-12 * 2e-11);
        let far = Acceptance::new(
            1e-7,
            1e-5,
            1e-12,
            &motion,
            &[2.0],
            &[Vec3::new(1e3, 0.0, 0.0)],
        );
        assert_eq!(far.kinematic_row(1.0), POSITION_ROUND_OFF * 1e3);
    }
}
