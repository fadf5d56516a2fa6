//! The extension API: the `head_pull` example adds a component and a system through the
//! library; a straight worm with no gait under a constant axial head pull F drifts at the
//! velocity the backend's mobility predicts, F / (N 6 pi eta a) with `LocalDrag`.

mod common;

#[path = "../examples/head_pull.rs"]
#[allow(dead_code)]
mod head_pull;

use common::*;
use std::f64::consts::PI;
use wormsim::{Simulation, Vec3};

#[test]
fn head_pull_drifts_at_the_local_drag_velocity() {
    let resolved = scene(
        r#"Scene(
            fluid: (viscosity: 1.7),
            worms: [(beads: 12, bead_radius: 0.8, link_length: 2.0, bending: Modulus(300.0),
                     placement: (heading_degrees: 40.0))],
            hydrodynamics: LocalDrag,
            time: (step: Dt(0.002), duration: Time(2.0)),
            output: (frame_interval: Steps(100)),
        )"#,
    );
    let mut simulation = Simulation::new(&resolved).unwrap();
    let heading = 40f64.to_radians();
    let force = 25.0 * Vec3::new(heading.cos(), heading.sin(), 0.0);
    head_pull::add_head_pull(&mut simulation, force).unwrap();
    let start = com(&simulation, 0);
    run(&mut simulation, resolved.steps);
    let velocity = (com(&simulation, 0) - start) / simulation.clock().time;
    let expected = force / (12.0 * 6.0 * PI * 1.7 * 0.8);
    let error = (velocity - expected).norm() / expected.norm();
    println!("drift {velocity:?}, expected {expected:?}, relative error {error:.3e}");
    assert!(error < 1e-6, "relative error {error:.3e}");
    // The worm stays straight and keeps its heading: it is towed, not bent.
    let tangents = &simulation.worm_tangents()[0];
    for t in tangents {
        assert!((t + force.normalize()).norm() < 1e-6, "tangent {t:?}");
    }
}
