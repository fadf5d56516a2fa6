//! The ECS components of beads, worms and pillars (DESIGN.md, "Data model"). Beads and
//! pillars are particles: they carry a position, a radius and, for beads, a tangent and
//! motion. Worms carry what is shared along the chain: gait, stiffness, link
//! length, the ordered bead list and the constraint multipliers with their history.

use crate::Vec3;
use bevy_ecs::prelude::*;

/// Particle centre Y (unwrapped: periodic worms keep continuous coordinates).
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct Position(pub Vec3);

/// Unit tangent t of a bead, pointing from head to tail (increasing arclength).
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct Tangent(pub Vec3);

/// Particle radius (a for beads, R for pillars).
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct Radius(pub f64);

/// Velocity V of the last accepted step.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default)]
pub struct Velocity(pub Vec3);

/// Angular velocity Omega of the last accepted step.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default)]
pub struct AngularVelocity(pub Vec3);

/// Marks a bead and says where it sits: which worm (entity and output index) and which
/// bead along it (0 = head).
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq)]
pub struct BeadOf {
    /// The worm entity.
    pub worm: Entity,
    /// The worm's output index.
    pub worm_index: usize,
    /// Bead index n along the worm, 0 at the head.
    pub index: usize,
}

/// The index of a particle in the contiguous solver arrays (fixed for the whole run).
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq)]
pub struct ParticleIndex(pub usize);

/// A worm's output index (0, 1, ... in scene order).
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq)]
pub struct WormIndex(pub usize);

/// The ordered beads of a worm, head first.
#[derive(Component, Debug, Clone, PartialEq, Eq)]
pub struct Beads(pub Vec<Entity>);

/// Bending modulus K_b.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct BendingModulus(pub f64);

/// Rest link length dL.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct LinkLength(pub f64);

/// Barrier force scale F_ref of a worm (114 K_b / L^2 by default) or of a sphere.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct BarrierStrength(pub f64);

/// A passive rigid sphere (its output index is the field).
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sphere {
    /// The sphere's output index.
    pub sphere_index: usize,
}

/// A constant external force and torque, added to the applied loads at every load
/// evaluation.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct ConstantLoad {
    /// The force.
    pub force: Vec3,
    /// The torque.
    pub torque: Vec3,
}

/// The force a pillar's support exerts to hold it still, and its torque: the force the
/// pillar exerts on the fluid less the barrier reactions it receives from beads and
/// spheres.
#[derive(Component, Debug, Clone, Copy, PartialEq, Default)]
pub struct Holding {
    /// Holding force.
    pub force: Vec3,
    /// Holding torque.
    pub torque: Vec3,
}

/// A pillar: a fixed sphere (held still; its output index is the field).
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fixed {
    /// The pillar's output index.
    pub pillar_index: usize,
}

/// Amplitude profile kappa0(s) of a curvature wave.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Envelope {
    /// K0 for s <= L/2, 2 K0 (L - s)/L beyond (MODEL.md section 2, the paper's eq. 17).
    HeadToTail,
    /// K0 everywhere.
    Constant,
}

/// A worm's preferred curvature kappa(s, t) about the plane normal z (MODEL.md, "Gait").
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub enum Gait {
    /// kappa = 0.
    Passive,
    /// kappa = constant.
    Static {
        /// The preferred curvature.
        curvature: f64,
    },
    /// kappa(s, t) = -kappa0(s) sin(k s - 2 pi f t + phase).
    Wave {
        /// K0 (1/length).
        amplitude: f64,
        /// k (1/length).
        wavenumber: f64,
        /// f.
        frequency: f64,
        /// Phase offset (radians).
        phase: f64,
        /// kappa0(s) profile.
        envelope: Envelope,
    },
}

impl Gait {
    /// kappa(s, t) for a worm of length `length`.
    pub fn curvature(&self, s: f64, time: f64, length: f64) -> f64 {
        match *self {
            Gait::Passive => 0.0,
            Gait::Static { curvature } => curvature,
            Gait::Wave {
                amplitude,
                wavenumber,
                frequency,
                phase,
                envelope,
            } => {
                let kappa0 = match envelope {
                    Envelope::Constant => amplitude,
                    Envelope::HeadToTail if s <= 0.5 * length => amplitude,
                    Envelope::HeadToTail => 2.0 * amplitude * (length - s) / length,
                };
                let argument = wavenumber * s - 2.0 * std::f64::consts::PI * frequency * time;
                -kappa0 * (argument + phase).sin()
            }
        }
    }

    /// The beat frequency, if the gait has one.
    pub fn frequency(&self) -> Option<f64> {
        match *self {
            Gait::Wave { frequency, .. } => Some(frequency),
            _ => None,
        }
    }
}

/// The constraint multipliers lambda_j of a worm's links (j = 0..N-2), with the values of
/// the last three accepted steps for the seed's extrapolation (eq. 14).
#[derive(Component, Debug, Clone, PartialEq, Default)]
pub struct Multipliers {
    /// History, newest first: lambda at steps n-1, n-2, n-3 (fewer at the start).
    pub history: Vec<Vec<Vec3>>,
}
