//! Passive spheres and the flow output (issue: FCM in scenes): a sphere sedimenting in a
//! periodic box against Hasimoto, two spheres falling side by side against the RPY pair
//! mobility, a sphere pushed onto a pillar against the barrier's force balance, and the
//! sampled FCM flow against the sphere's own velocity and against the regularised
//! periodic Stokeslet away from it.

mod common;

use common::*;
use nalgebra::Matrix3;
use std::f64::consts::PI;
use wormsim::arrays::SolverArrays;
use wormsim::components::{Fixed, Holding};
use wormsim::output::flow;
use wormsim::scene::schema::{FlowOutputSpec, FlowRegionSpec};
use wormsim::validate::PeriodicStokeslet;
use wormsim::{Simulation, Vec3};

/// Sphere centres and velocities after the last step.
fn spheres(simulation: &Simulation) -> Vec<(Vec3, Vec3)> {
    let arrays = simulation.world().resource::<SolverArrays>();
    let particles = simulation.particles();
    arrays
        .spheres
        .clone()
        .map(|p| (particles.positions[p], particles.velocities[p]))
        .collect()
}

const SEDIMENTING: &str = r#"Scene(
    periodic_box: (10.0, 10.0, 10.0),
    worms: [],
    spheres: [(center: (5.0, 5.0, 5.0), force: (0.0, 0.0, -1.0))],
    hydrodynamics: Fcm(()),
    time: (step: Dt(0.5), duration: Time(2.0)),
)"#;

#[test]
fn a_sedimenting_sphere_falls_at_the_hasimoto_speed() {
    let resolved = scene(SEDIMENTING);
    let mut simulation = Simulation::new(&resolved).unwrap();
    run(&mut simulation, resolved.steps);
    let (position, velocity) = spheres(&simulation)[0];
    // a / L = 0.1: 1 - 2.837297 (a/L) + (4 pi/3)(a/L)^3 - 27.4 (a/L)^6 (MODEL.md section 6).
    let hasimoto = 0.720433;
    let measured = -velocity.z * 6.0 * PI;
    let error = (measured - hasimoto).abs() / hasimoto;
    println!("V 6 pi eta a / F = {measured:.6} vs {hasimoto} ({error:.2e})");
    assert!(error < 5e-4, "relative error {error:.2e}");
    assert!(velocity.x.abs() + velocity.y.abs() < 1e-12);
    // It moved by V t (the velocity does not change in a periodic box).
    let drop = 5.0 - position.z;
    assert!(
        (drop - measured / (6.0 * PI) * 2.0).abs() < 1e-6 * drop,
        "drop {drop}"
    );
}

#[test]
fn two_spheres_falling_side_by_side_drag_each_other_along_as_rpy_predicts() {
    let resolved = scene(
        r#"Scene(
            worms: [],
            spheres: [
                (center: (0.0, 0.0, 0.0), force: (0.0, 0.0, -1.0)),
                (center: (4.0, 0.0, 0.0), force: (0.0, 0.0, -1.0)),
            ],
            hydrodynamics: Rpy,
            time: (step: Dt(0.1), duration: Time(0.3)),
        )"#,
    );
    let mut simulation = Simulation::new(&resolved).unwrap();
    run(&mut simulation, resolved.steps);
    let state = spheres(&simulation);
    // Force perpendicular to the line of centres: V = F [1/(6 pi eta a)
    // + (1 + 2 a^2 / (3 r^2)) / (8 pi eta r)] (the RPY pair block, equal radii).
    let r: f64 = 4.0;
    let expected = 1.0 / (6.0 * PI) + (1.0 + 2.0 / (3.0 * r * r)) / (8.0 * PI * r);
    for (position, velocity) in &state {
        assert!(
            (-velocity.z - expected).abs() < 1e-9 * expected,
            "{velocity} vs {expected}"
        );
        assert!(velocity.x.abs() < 1e-12 && position.x.is_finite());
    }
    assert!(((state[1].0 - state[0].0).norm() - r).abs() < 1e-9);
}

#[test]
fn a_sphere_pushed_onto_a_pillar_comes_to_rest_held_by_the_barrier() {
    let resolved = scene(
        r#"Scene(
            worms: [],
            pillars: [At(center: (0.0, 0.0, 0.0), radius: 3.0)],
            spheres: [(center: (4.5, 0.0, 0.0), force: (-2.0, 0.0, 0.0), barrier_force: 50.0)],
            hydrodynamics: LocalDrag,
            time: (step: Dt(0.05), duration: Time(50.0)),
        )"#,
    );
    let mut simulation = Simulation::new(&resolved).unwrap();
    run(&mut simulation, resolved.steps);
    let (position, velocity) = spheres(&simulation)[0];
    assert!(velocity.norm() < 1e-6, "still moving at {velocity:?}");
    // Outside contact, inside the barrier's range 1.1 (a + R).
    assert!(position.x > 4.0 && position.x < 4.4, "at {position:?}");
    // The support holds the pillar against the push it passes on: -F.
    let world = simulation.world_mut();
    let mut query = world.query::<(&Fixed, &Holding)>();
    let (_, holding) = query.single(world).unwrap();
    assert!(
        (holding.force - Vec3::new(2.0, 0.0, 0.0)).norm() < 1e-4,
        "holding {}",
        holding.force
    );
}

#[test]
fn the_sampled_flow_averaged_over_the_sphere_is_its_velocity() {
    let resolved = scene(SEDIMENTING);
    let mut simulation = Simulation::new(&resolved).unwrap();
    run(&mut simulation, 1);
    let (centre, velocity) = spheres(&simulation)[0];
    let spec = FlowOutputSpec {
        every_frames: 1,
        region: FlowRegionSpec::Grid,
    };
    let field = flow::sample(simulation.world_mut(), &spec).unwrap();
    let [nx, ny, nz] = field.cells;
    assert_eq!(field.nodes.len(), nx * ny * nz);
    // V = integral u Delta dx with the monopole Gaussian, sigma_D = a / sqrt(pi)
    // (MODEL.md section 3): the grid sum of the sampled nodes must give the solve's V.
    let sigma2 = 1.0 / PI;
    let cell_volume: f64 = field.spacing.iter().product();
    let norm = (2.0 * PI * sigma2).powf(-1.5);
    let mut average = Vec3::zeros();
    let mut mean = Vec3::zeros();
    for (node, u) in &field.nodes {
        let at = Vec3::from([0, 1, 2].map(|d| node[d] as f64 * field.spacing[d]));
        let mut r = at - centre;
        r.iter_mut().for_each(|c| *c -= 10.0 * (*c / 10.0).round());
        let weight = norm * (-r.norm_squared() / (2.0 * sigma2)).exp() * cell_volume;
        average += weight * Vec3::from(*u);
        mean += Vec3::from(*u);
    }
    let error = (average - velocity).norm() / velocity.norm();
    println!("Gaussian average {average} vs V {velocity} ({error:.2e})");
    assert!(error < 1e-6, "relative error {error:.2e}");
    // The k = 0 mode is zero: no mean flow.
    assert!(mean.norm() / ((nx * ny * nz) as f64) < 1e-12 * velocity.norm());
    // A plane holds the same nodes' values as the whole grid.
    let plane = flow::sample(
        simulation.world_mut(),
        &FlowOutputSpec {
            every_frames: 1,
            region: FlowRegionSpec::PlaneZ(centre.z),
        },
    )
    .unwrap();
    assert_eq!(plane.nodes.len(), nx * ny);
    let k = plane.nodes[0].0[2];
    let from_grid: Vec<_> = field.nodes.iter().filter(|(n, _)| n[2] == k).collect();
    assert!(plane.nodes.iter().zip(from_grid).all(|(a, b)| a == b));
}

/// Away from the sphere the sampled flow is the periodic Stokeslet G F smoothed by the
/// force's Gaussian envelope, (1 + (sigma_D^2 / 2) lap) G F: the free-space part in closed
/// form, the periodic part H + (sigma_D^2 / 2) lap H from Hasimoto's Ewald sum
/// (`validate::PeriodicStokeslet`; lap H carries the uniform back-flow of the mean
/// pressure gradient).
#[test]
fn the_sampled_flow_is_the_regularised_periodic_stokeslet_away_from_the_sphere() {
    let resolved = scene(SEDIMENTING);
    let mut simulation = Simulation::new(&resolved).unwrap();
    run(&mut simulation, 1);
    let (centre, _) = spheres(&simulation)[0];
    let spec = FlowOutputSpec {
        every_frames: 1,
        region: FlowRegionSpec::PlaneZ(centre.z),
    };
    let field = flow::sample(simulation.world_mut(), &spec).unwrap();
    let stokeslet = PeriodicStokeslet::new(10.0, 1.0);
    let force = Vec3::new(0.0, 0.0, -1.0);
    let sigma2 = 1.0 / PI;
    let identity = Matrix3::identity();
    // Every third node keeps the Ewald sums (and their finite differences) quick.
    let compared: Vec<(Vec3, Vec3)> = field
        .nodes
        .iter()
        .step_by(3)
        .filter_map(|(node, u)| {
            let at = Vec3::from([0, 1, 2].map(|d| node[d] as f64 * field.spacing[d]));
            let mut r = at - centre;
            r.iter_mut().for_each(|c| *c -= 10.0 * (*c / 10.0).round());
            let d = r.norm();
            (d >= 3.5).then(|| {
                let rr = r * r.transpose() / (d * d);
                let free = (identity + rr) / (8.0 * PI * d);
                let envelope = (identity - 3.0 * rr) * (sigma2 / (8.0 * PI * d.powi(3)));
                let periodic = stokeslet.pair_correction(r, sigma2)[0];
                let expected = (free + envelope + periodic) * force;
                (Vec3::from(*u), expected)
            })
        })
        .collect();
    let worst = compared
        .iter()
        .map(|(u, e)| (u - e).norm())
        .fold(0.0, f64::max);
    let scale = compared.iter().map(|(_, e)| e.norm()).fold(0.0, f64::max);
    println!("{} nodes: worst {worst:.3e} of {scale:.3e}", compared.len());
    assert!(compared.len() > 200);
    assert!(worst < 1e-4 * scale, "worst {worst:.3e} of {scale:.3e}");
}

#[test]
fn planar_motion_removes_the_out_of_plane_velocity_and_keeps_the_rest() {
    let text = |planar: bool| {
        format!(
            r#"Scene(
                worms: [],
                planar_motion: {planar},
                spheres: [(center: (0.0, 0.0, 0.0), force: (1.0, 0.0, -1.0))],
                hydrodynamics: Rpy,
                time: (step: Dt(0.1), duration: Time(1.0)),
            )"#
        )
    };
    let final_state = |planar: bool| {
        let resolved = scene(&text(planar));
        let mut simulation = Simulation::new(&resolved).unwrap();
        run(&mut simulation, resolved.steps);
        spheres(&simulation)[0]
    };
    let (free, _) = final_state(false);
    let (planar, velocity) = final_state(true);
    let drift = 1.0 / (6.0 * PI);
    assert!((free.z + drift).abs() < 1e-12, "free sphere at {free:?}");
    assert_eq!(planar.z, 0.0);
    assert_eq!(velocity.z, 0.0);
    assert!((planar.x - drift).abs() < 1e-12 && (velocity.x - drift).abs() < 1e-12);
}
