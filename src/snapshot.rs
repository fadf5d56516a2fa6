//! The complete dynamical state of a simulation, everything needed to continue a run
//! exactly as if it had never stopped: clock, bead configuration and motion, the
//! multipliers with the history their extrapolation reads, and the integrator's history.
//! Vectors are plain `[f64; 3]` so the snapshot serialises with serde to any format; RON
//! writes f64 in shortest round-trip form, so a written snapshot restores bit for bit.

use crate::Vec3;
use crate::arrays::SolverArrays;
use crate::components::{AngularVelocity, Multipliers, ParticleIndex, Position, Tangent, Velocity};
use crate::engine::Simulation;
use crate::mobility::Motion;
use crate::resources::SimClock;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Motion of every bead, in particle order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MotionState {
    /// V.
    pub velocities: Vec<[f64; 3]>,
    /// Omega.
    pub angular_velocities: Vec<[f64; 3]>,
}

/// A simulation's state at the end of an accepted step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    /// Simulated time.
    pub time: f64,
    /// Time step.
    pub dt: f64,
    /// Accepted steps so far.
    pub step: u64,
    /// Bead centres in particle order.
    pub positions: Vec<[f64; 3]>,
    /// Bead tangents in particle order.
    pub tangents: Vec<[f64; 3]>,
    /// Bead motion of the last accepted step (also the multistep history).
    pub motion: Option<MotionState>,
    /// Multipliers of the last accepted step, all links in order.
    pub multipliers: Vec<[f64; 3]>,
    /// Per worm, the multipliers of the last three steps, newest first.
    pub multiplier_history: Vec<Vec<Vec<[f64; 3]>>>,
}

/// A snapshot does not fit the simulation it is restored into.
#[derive(Debug, Error, PartialEq)]
#[error("the snapshot holds {found} {what} but the scene has {expected}")]
pub struct SnapshotMismatch {
    /// What disagrees.
    pub what: &'static str,
    /// The scene's count.
    pub expected: usize,
    /// The snapshot's count.
    pub found: usize,
}

fn plain(v: &[Vec3]) -> Vec<[f64; 3]> {
    v.iter().map(|x| [x.x, x.y, x.z]).collect()
}

fn vectors(v: &[[f64; 3]]) -> Vec<Vec3> {
    v.iter().map(|x| Vec3::from(*x)).collect()
}

impl Simulation {
    /// The state after the last accepted step.
    pub fn snapshot(&self) -> Snapshot {
        let world = self.world();
        let clock = *world.resource::<SimClock>();
        let arrays = world.resource::<SolverArrays>();
        let multiplier_history = arrays
            .worms
            .iter()
            .map(|w| {
                world
                    .get::<Multipliers>(w.entity)
                    .map(|m| m.history.iter().map(|h| plain(h)).collect())
                    .unwrap_or_default()
            })
            .collect();
        Snapshot {
            time: clock.time,
            dt: clock.dt,
            step: clock.step,
            positions: plain(&arrays.positions),
            tangents: plain(&arrays.tangents),
            motion: arrays.previous_motion.as_ref().map(|m| MotionState {
                velocities: plain(&m.velocities),
                angular_velocities: plain(&m.angular_velocities),
            }),
            multipliers: plain(&arrays.multipliers),
            multiplier_history,
        }
    }

    /// Put the simulation into the state of `snapshot` (taken from the same scene).
    pub fn restore(&mut self, snapshot: &Snapshot) -> Result<(), SnapshotMismatch> {
        let world = self.world_mut();
        {
            let arrays = world.resource::<SolverArrays>();
            for (what, expected, found) in [
                (
                    "bead positions",
                    arrays.positions.len(),
                    snapshot.positions.len(),
                ),
                (
                    "bead tangents",
                    arrays.tangents.len(),
                    snapshot.tangents.len(),
                ),
                (
                    "link multipliers",
                    arrays.multipliers.len(),
                    snapshot.multipliers.len(),
                ),
                (
                    "worm histories",
                    arrays.worms.len(),
                    snapshot.multiplier_history.len(),
                ),
            ] {
                if expected != found {
                    return Err(SnapshotMismatch {
                        what,
                        expected,
                        found,
                    });
                }
            }
        }
        *world.resource_mut::<SimClock>() = SimClock {
            time: snapshot.time,
            dt: snapshot.dt,
            step: snapshot.step,
        };
        let motion = snapshot.motion.as_ref().map(|m| Motion {
            velocities: vectors(&m.velocities),
            angular_velocities: vectors(&m.angular_velocities),
        });
        let worms = {
            let mut arrays = world.resource_mut::<SolverArrays>();
            arrays.positions = vectors(&snapshot.positions);
            arrays.tangents = vectors(&snapshot.tangents);
            arrays.multipliers = vectors(&snapshot.multipliers);
            arrays.previous_motion = motion.clone();
            arrays.worms.clone()
        };
        for (layout, history) in worms.iter().zip(&snapshot.multiplier_history) {
            if let Some(mut multipliers) = world.get_mut::<Multipliers>(layout.entity) {
                multipliers.history = history.iter().map(|h| vectors(h)).collect();
            }
        }
        let mut beads = world.query::<(
            &ParticleIndex,
            &mut Position,
            &mut Tangent,
            &mut Velocity,
            &mut AngularVelocity,
        )>();
        for (index, mut position, mut tangent, mut velocity, mut angular) in beads.iter_mut(world) {
            let p = index.0;
            position.0 = Vec3::from(snapshot.positions[p]);
            tangent.0 = Vec3::from(snapshot.tangents[p]);
            let (v, w) = motion
                .as_ref()
                .map(|m| (m.velocities[p], m.angular_velocities[p]))
                .unwrap_or_default();
            velocity.0 = v;
            angular.0 = w;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::scene;
    use std::path::Path;

    /// Snapshot, keep stepping, restore, step again: the same trajectory bit for bit.
    #[test]
    fn restore_continues_bit_identically() {
        let text = r#"Scene(
            worms: [(beads: 6, bending: WormNumber(20.0),
                     gait: Wave((amplitude_times_length: 8.0, wavelengths_per_body: 0.75)))],
            hydrodynamics: Rpy,
            time: (step: StepsPerPeriod(4000), duration: Periods(0.1)),
        )"#;
        let source = scene::parse(text, Path::new("<test>")).unwrap();
        let resolved = scene::resolve::resolve(&source).unwrap();
        let mut simulation = crate::Simulation::new(&resolved).unwrap();
        for _ in 0..50 {
            simulation.step().unwrap();
        }
        let saved = simulation.snapshot();
        let text = ron::to_string(&saved).unwrap();
        for _ in 0..30 {
            simulation.step().unwrap();
        }
        let expected = simulation.snapshot();
        let mut resumed = crate::Simulation::new(&resolved).unwrap();
        resumed.restore(&ron::from_str(&text).unwrap()).unwrap();
        for _ in 0..30 {
            resumed.step().unwrap();
        }
        assert_eq!(resumed.snapshot(), expected);
    }
}
