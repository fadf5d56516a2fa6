//! The complete dynamical state of a simulation, everything needed to continue a run
//! exactly as if it had never stopped: clock, bead configuration, the multipliers with
//! the history their extrapolation reads, and the multistep schemes' history.
//! Vectors are plain `[f64; 3]` so the snapshot serialises with serde to any format; RON
//! writes f64 in shortest round-trip form, so a written snapshot restores bit for bit.

use crate::Vec3;
use crate::arrays::{History, SolverArrays};
use crate::components::{AngularVelocity, Multipliers, ParticleIndex, Position, Tangent, Velocity};
use crate::engine::Simulation;
use crate::hydrodynamics::PillarHold;
use crate::mobility::{Motion, WarmState};
use crate::resources::Hydrodynamics;
use crate::resources::SimClock;
use crate::systems::broyden::{Factored, covered};
use crate::systems::implicit::JacobianCache;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use thiserror::Error;

/// The multistep history of the last accepted step, per bead in particle order (see
/// [`crate::arrays::History`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HistoryState {
    /// Y^{n-1}.
    pub positions: Vec<[f64; 3]>,
    /// Rotation vectors of the last step.
    pub rotations: Vec<[f64; 3]>,
    /// V of the last step.
    pub velocities: Vec<[f64; 3]>,
    /// Omega of the last step.
    pub angular_velocities: Vec<[f64; 3]>,
}

/// The implicit scheme's reusable inverse Jacobian (see
/// [`crate::systems::implicit::JacobianCache`]), so a resumed run iterates exactly as the
/// uninterrupted one would.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JacobianState {
    /// The (weight c, dt) it was built for.
    pub built_for: (f64, f64),
    /// Steps it has served.
    pub age: usize,
    /// Residual evaluations of the last accepted step.
    pub last_evaluations: usize,
    /// The contact clusters it models (worm indices).
    pub clusters: Vec<Vec<usize>>,
    /// Each block, factored.
    pub blocks: Vec<StoredBlock>,
}

/// One block of a stored initial Jacobian: the index ranges it covers (first index,
/// length), in order, its row order P and its LU factors' entries in column-major order
/// (`broyden::Factored`).
pub type StoredBlock = (Vec<(usize, usize)>, Vec<usize>, Vec<f64>);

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
    /// Bead motion (V, Omega) of the last accepted step, as written to the output.
    pub velocities: Vec<[f64; 3]>,
    /// Angular velocities of the last accepted step.
    pub angular_velocities: Vec<[f64; 3]>,
    /// The multistep history, if valid.
    pub history: Option<HistoryState>,
    /// Multipliers of the last accepted step, all links in order.
    pub multipliers: Vec<[f64; 3]>,
    /// Per worm, the multipliers of the last three steps, newest first.
    pub multiplier_history: Vec<Vec<Vec<[f64; 3]>>>,
    /// The implicit scheme's cached inverse Jacobian, if any.
    pub jacobian: Option<JacobianState>,
    /// What the next mobility solve starts from (absent in older snapshots).
    #[serde(default)]
    pub hydrodynamics: Option<HydrodynamicsState>,
}

/// The hydrodynamics' warm start: the backend's inner unknowns of its last solve (FCM's
/// stresslets) and the held pillars' last loads, which seed the next held solve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HydrodynamicsState {
    /// The backend's warm start, if it keeps one.
    pub warm: Option<WarmState>,
    /// The force each held pillar exerted on the fluid in the last solve.
    pub pillar_forces: Vec<[f64; 3]>,
    /// The torque each held pillar exerted on the fluid in the last solve.
    pub pillar_torques: Vec<[f64; 3]>,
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
        let particles = self.particles();
        Snapshot {
            time: clock.time,
            dt: clock.dt,
            step: clock.step,
            positions: plain(&particles.positions),
            tangents: plain(&particles.tangents),
            velocities: plain(&particles.velocities),
            angular_velocities: plain(&particles.angular_velocities),
            history: arrays.history.as_ref().map(|h| HistoryState {
                positions: plain(&h.positions),
                rotations: plain(&h.rotations),
                velocities: plain(&h.motion.velocities),
                angular_velocities: plain(&h.motion.angular_velocities),
            }),
            multipliers: plain(&arrays.multipliers),
            multiplier_history,
            jacobian: {
                let cache = world.resource::<JacobianCache>();
                cache.blocks.as_ref().map(|blocks| JacobianState {
                    built_for: cache.built_for,
                    age: cache.age,
                    last_evaluations: cache.last_evaluations,
                    clusters: cache.clusters.clone(),
                    blocks: blocks
                        .iter()
                        .map(|(ranges, factored)| {
                            let ranges = ranges.iter().map(|r| (r.start, r.len())).collect();
                            let entries = factored.factors.as_slice().to_vec();
                            (ranges, factored.order.clone(), entries)
                        })
                        .collect(),
                })
            },
            hydrodynamics: {
                let warm = world.resource::<Hydrodynamics>().0.warm_state();
                let hold = world.get_resource::<PillarHold>();
                (warm.is_some() || hold.is_some()).then(|| HydrodynamicsState {
                    warm,
                    pillar_forces: hold.map(|h| plain(&h.forces)).unwrap_or_default(),
                    pillar_torques: hold.map(|h| plain(&h.torques)).unwrap_or_default(),
                })
            },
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
            // The held pillars' loads are checked with the rest, before anything is written.
            if let (Some(hold), Some(state)) =
                (world.get_resource::<PillarHold>(), &snapshot.hydrodynamics)
            {
                let found = state.pillar_forces.len().min(state.pillar_torques.len());
                if state.pillar_forces.len() != hold.len()
                    || state.pillar_torques.len() != hold.len()
                {
                    return Err(SnapshotMismatch {
                        what: "held pillar loads",
                        expected: hold.len(),
                        found,
                    });
                }
            }
        }
        let cache = match &snapshot.jacobian {
            None => JacobianCache::default(),
            Some(state) => {
                let mut blocks = Vec::with_capacity(state.blocks.len());
                for (ranges, order, entries) in &state.blocks {
                    let ranges: Vec<_> = ranges
                        .iter()
                        .map(|&(start, len)| start..start + len)
                        .collect();
                    let size = covered(&ranges);
                    if entries.len() != size * size {
                        return Err(SnapshotMismatch {
                            what: "Jacobian block entries",
                            expected: size * size,
                            found: entries.len(),
                        });
                    }
                    let factors = DMatrix::from_column_slice(size, size, entries);
                    let Some(factored) = Factored::from_parts(factors, order.clone()) else {
                        return Err(SnapshotMismatch {
                            what: "Jacobian block row order (a permutation of its rows)",
                            expected: size,
                            found: order.len(),
                        });
                    };
                    blocks.push((ranges, factored));
                }
                JacobianCache {
                    blocks: Some(Arc::new(blocks)),
                    built_for: state.built_for,
                    clusters: state.clusters.clone(),
                    age: state.age,
                    last_evaluations: state.last_evaluations,
                }
            }
        };
        *world.resource_mut::<SimClock>() = SimClock {
            time: snapshot.time,
            ..SimClock::new(snapshot.dt)
        };
        world.resource_mut::<SimClock>().step = snapshot.step;
        let motion = Motion {
            velocities: vectors(&snapshot.velocities),
            angular_velocities: vectors(&snapshot.angular_velocities),
        };
        let history = snapshot.history.as_ref().map(|h| History {
            positions: vectors(&h.positions),
            rotations: vectors(&h.rotations),
            motion: Motion {
                velocities: vectors(&h.velocities),
                angular_velocities: vectors(&h.angular_velocities),
            },
        });
        let worms = {
            let mut arrays = world.resource_mut::<SolverArrays>();
            arrays.multipliers = vectors(&snapshot.multipliers);
            arrays.history = history;
            arrays.worms.clone()
        };
        *world.resource_mut::<JacobianCache>() = cache;
        if let Some(state) = &snapshot.hydrodynamics {
            if let Some(warm) = &state.warm {
                world.resource_mut::<Hydrodynamics>().0.set_warm_state(warm);
            }
            if let Some(mut hold) = world.get_resource_mut::<PillarHold>() {
                hold.forces = vectors(&state.pillar_forces);
                hold.torques = vectors(&state.pillar_torques);
            }
        }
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
            velocity.0 = motion.velocities.get(p).copied().unwrap_or_default();
            angular.0 = motion
                .angular_velocities
                .get(p)
                .copied()
                .unwrap_or_default();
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
