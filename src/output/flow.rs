//! The `flow/` table (README, "Output schema"): the fluid velocity on the FCM grid at
//! every `output.flow.every_frames`-th frame, all nodes or one z-plane of them, for
//! streamlines and flow maps. The velocity is recomputed by one extra Stokes solve of
//! the loads of the step's accepted solve (the held pillars' included), at the positions
//! that solve used: the frame's configuration for the implicit scheme, the step's start
//! for the explicit ones. The solve runs in the simulation's worker pool.

use super::tables::Cell;
use crate::Vec3;
use crate::arrays::{PillarView, SolverArrays};
use crate::hydrodynamics::PillarHold;
use crate::mobility::{FlowField, Loads, MobilityError};
use crate::resources::{Hydrodynamics, Workers};
use crate::scene::schema::{FlowOutputSpec, FlowRegionSpec};
use bevy_ecs::prelude::*;

/// The flow field of the world's last accepted solve, sampled as `spec` asks.
pub fn sample(world: &mut World, spec: &FlowOutputSpec) -> Result<FlowField, MobilityError> {
    let arrays = world.resource::<SolverArrays>();
    let mut positions: Vec<Vec3> = arrays.load_positions().to_vec();
    let mut radii = arrays.radii.clone();
    let mut forces = arrays.forces.clone();
    let mut torques = arrays.torques.clone();
    if let Some(hold) = world.get_resource::<PillarHold>() {
        let pillars = world.resource::<PillarView>();
        positions.extend_from_slice(pillars.centres());
        radii.extend_from_slice(pillars.radii());
        forces.extend_from_slice(&hold.forces);
        torques.extend_from_slice(&hold.torques);
    }
    let plane = match spec.region {
        FlowRegionSpec::Grid => None,
        FlowRegionSpec::PlaneZ(z) => Some(z),
    };
    let loads = Loads {
        positions: &positions,
        radii: &radii,
        forces: &forces,
        torques: &torques,
    };
    let workers = world.resource::<Workers>().0.clone();
    let backend = &mut world.resource_mut::<Hydrodynamics>().into_inner().0;
    let name = backend.name();
    workers
        .install(|| backend.flow_field(&loads, plane))
        .unwrap_or(Err(MobilityError::NoFlowField { backend: name }))
}

/// The rows of one flow frame: frame, step, time, node indices, node position, velocity.
pub fn rows(head: &[Cell], field: &FlowField) -> impl Iterator<Item = Vec<Cell>> {
    field.nodes.iter().map(move |(node, u)| {
        let mut cells = head.to_vec();
        cells.extend(node.iter().map(|&n| Cell::U32(n as u32)));
        cells.extend((0..3).map(|d| Cell::F64(node[d] as f64 * field.spacing[d])));
        cells.extend(u.iter().map(|&c| Cell::F64(c)));
        cells
    })
}
