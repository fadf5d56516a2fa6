//! The one seam between a scene and its hydrodynamics backend: the scene's particles in
//! the engine's particle order (every worm's beads head first, then the passive
//! spheres, then the held pillars) and the backend the scene's `hydrodynamics` names,
//! built for exactly those particles. `Simulation::new` and `wormsim check` both build
//! through here, so the report `check` prints is the backend the run solves with; the
//! backend's own estimate of what it will allocate ([`backend_memory`]) comes through
//! here too, before anything is built.
//! A new scene-selectable backend is its own file, its schema variant and one arm here.
//! It is also the one place in `src/` that names the backend modules: the scene schema,
//! the resolver, the validations and the diagnostics reach the backends' types only
//! through the re-exports below, so `systems/` depends on `src/` and not the reverse.

use crate::Vec3;
use crate::arrays::PillarView;
use crate::mobility::{MemoryEstimate, Mobility};
use crate::scene::ResolvedScene;
use crate::scene::schema::HydrodynamicsSpec;
use crate::systems::hydro::{local::LocalDrag, rpy::Rpy};

pub use crate::systems::hydro::fcm::special::{erf, erfc};
pub use crate::systems::hydro::fcm::{
    Fcm, FcmMethod, FcmSettings, check_grid_plan, sigma_monopole,
};
pub use crate::systems::hydro::fcm_unbounded::FcmUnbounded;
pub use crate::systems::hydro::pillars::PillarHold;

/// Every particle's radius in particle order: beads, spheres, pillars.
pub fn particle_radii(scene: &ResolvedScene) -> Vec<f64> {
    scene
        .worms
        .iter()
        .flat_map(|w| std::iter::repeat_n(w.bead_radius, w.beads))
        .chain(scene.spheres.iter().map(|s| s.radius))
        .chain(scene.pillars.iter().map(|p| p.radius))
        .collect()
}

/// What the backend `scene.hydrodynamics` names would allocate for the scene's particles,
/// from its static estimate: nothing is built. Backends without a workspace that grows
/// beyond the particle arrays estimate nothing.
pub fn backend_memory(scene: &ResolvedScene) -> MemoryEstimate {
    match (&scene.scene.hydrodynamics, scene.periodic_box) {
        (HydrodynamicsSpec::Fcm(settings), Some(edges)) => {
            crate::systems::hydro::fcm::estimated_memory(settings, edges, &particle_radii(scene))
        }
        _ => MemoryEstimate::default(),
    }
}

/// Particles beyond which a pairwise backend's solve (every pair, O(P^2)) costs more than
/// the fast FCM split's (linear in P) at the paper's densities.
pub const PAIRWISE_PARTICLE_LIMIT: usize = 2000;

/// For the pairwise backends (`Rpy`, `FcmUnbounded`), what a solve costs: P^2 pair
/// evaluations over the P beads, spheres and pillars, with the advice to use the fast FCM
/// split beyond [`PAIRWISE_PARTICLE_LIMIT`]. `None` for the other backends.
pub fn pairwise_cost_note(scene: &ResolvedScene) -> Option<String> {
    let name = match scene.scene.hydrodynamics {
        HydrodynamicsSpec::Rpy => "Rpy",
        HydrodynamicsSpec::FcmUnbounded => "FcmUnbounded",
        _ => return None,
    };
    let particles = particle_radii(scene).len();
    let advice = if particles > PAIRWISE_PARTICLE_LIMIT {
        "; beyond about 2000 particles use Fcm((method: Fast, accuracy: 1e-6)) in a periodic \
         box (cost linear in P)"
    } else {
        ""
    };
    Some(format!(
        "{name}: sums over every pair, O(P^2): P = {particles} particles, {:.3e} pair \
         evaluations per solve{advice}",
        (particles as f64).powi(2)
    ))
}

/// The scene's pillars, centres and radii, as the engine holds them.
pub fn scene_pillars(scene: &ResolvedScene) -> PillarView {
    PillarView::new(
        scene.pillars.iter().map(|p| Vec3::from(p.center)).collect(),
        scene.pillars.iter().map(|p| p.radius).collect(),
    )
}

/// Ask `backend` to hold the scene's pillars inside its solves, as the engine does when
/// it builds a simulation (`PillarHold::holds_in_solve`); whether it does.
pub fn hold_scene_pillars(scene: &ResolvedScene, backend: &mut dyn Mobility) -> bool {
    !scene.pillars.is_empty() && PillarHold::new(scene_pillars(scene)).holds_in_solve(backend)
}

/// The backend `scene.hydrodynamics` names, for the scene's particles, its parallel work
/// sized for `threads` workers (the pool it will solve in); the error says what the
/// scene lacks.
pub fn build_backend(scene: &ResolvedScene, threads: usize) -> Result<Box<dyn Mobility>, String> {
    Ok(match &scene.scene.hydrodynamics {
        HydrodynamicsSpec::LocalDrag => Box::new(LocalDrag::new(scene.viscosity)),
        HydrodynamicsSpec::Rpy => {
            Box::new(Rpy::new(scene.viscosity).with_nearest_image(scene.periodic_box))
        }
        HydrodynamicsSpec::FcmUnbounded => Box::new(FcmUnbounded::new(scene.viscosity)),
        HydrodynamicsSpec::Fcm(settings) => {
            let edges = scene
                .periodic_box
                .ok_or_else(|| "Fcm needs a periodic_box".to_string())?;
            Box::new(
                Fcm::new(
                    &settings.tied_to(scene.scene.solver.kinematic_tolerance),
                    scene.viscosity,
                    edges,
                    &particle_radii(scene),
                    threads,
                )
                .map_err(|e| e.to_string())?,
            )
        }
    })
}
