//! The simulation: a bevy_ecs `World` built from a resolved scene (bead, worm and pillar
//! entities; clock, fluid, solver and backend resources) and the step schedule that
//! advances it. This is the library's entry point for running, inspecting and extending
//! a scene: `Simulation::add_systems` puts a user's system into a named stage. A
//! simulation owns its worker pool (the [`Workers`] resource), sized by the thread count
//! it is built with (`Simulation::with_threads`; one per core by default): the backend
//! is built for that count and its solves run inside that pool, never on rayon's global
//! one.

use crate::Vec3;
use crate::arrays::PillarView;
use crate::arrays::SolverArrays;
use crate::arrays::WormLayout;
use crate::components::*;
use crate::hydrodynamics::build_backend;
use crate::mobility::{Mobility, MobilityError};
use crate::output::{OutputCounters, OutputError, Recorder, record_frame};
use crate::resources::*;
use crate::scene::ResolvedScene;
use crate::scene::schema::InitialJacobianSpec;
use crate::schedule::{
    ConstraintIteration, StepSchedule, StepSystems, iteration_schedule, load_stage_schedule,
    step_schedule,
};
use crate::systems::barrier::BarrierBodies;
use crate::systems::hydro::pillars::PillarHold;
use crate::systems::implicit::{ImplicitStep, JacobianCache};
use crate::systems::prepare::gather_configuration;
use crate::systems::solve::ConstraintProgress;
use crate::threads::{WorkerPool, default_threads};
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::ScheduleLabel;
use bevy_ecs::system::ScheduleSystem;
use thiserror::Error;

pub use crate::failure::{StepError, StepFailure};

/// Why a simulation could not be built.
#[derive(Debug, Error)]
pub enum BuildError {
    /// The backend needs something the scene lacks.
    #[error("hydrodynamics: {0}")]
    Hydrodynamics(String),
    /// The schedule cannot be built (for example two systems of one set that write the
    /// same data in no defined order).
    #[error("schedule: {0}")]
    Schedule(String),
    /// The worker pool cannot be built with this many threads.
    #[error("threads = {threads}: {reason}")]
    Threads {
        /// The count asked for.
        threads: usize,
        /// Why it cannot be used.
        reason: String,
    },
}

/// The accepted state of the beads and spheres in particle order (worms' beads head
/// first, then spheres), as their components hold it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ParticleState {
    /// Y.
    pub positions: Vec<Vec3>,
    /// t.
    pub tangents: Vec<Vec3>,
    /// V of the last accepted step.
    pub velocities: Vec<Vec3>,
    /// Omega of the last accepted step.
    pub angular_velocities: Vec<Vec3>,
}

/// A scene's world and its schedules.
pub struct Simulation {
    world: World,
}

impl Simulation {
    /// Build the world for `scene` with its hydrodynamics backend, on
    /// [`default_threads`] workers (one per core this process may use).
    pub fn new(scene: &ResolvedScene) -> Result<Self, BuildError> {
        Self::with_threads(scene, default_threads())
    }

    /// Build the world for `scene` with its hydrodynamics backend, on `threads` workers
    /// (between 1 and [`crate::threads::max_threads`]). The results do not depend on
    /// the count.
    pub fn with_threads(scene: &ResolvedScene, threads: usize) -> Result<Self, BuildError> {
        let pool = worker_pool(threads)?;
        let backend = pool
            .install(|| build_backend(scene, threads))
            .map_err(BuildError::Hydrodynamics)?;
        Self::build(scene, backend, pool)
    }

    /// Build the world for `scene` with a backend of the caller's choosing, on `threads`
    /// workers.
    pub fn with_backend(
        scene: &ResolvedScene,
        backend: Box<dyn Mobility>,
        threads: usize,
    ) -> Result<Self, BuildError> {
        Self::build(scene, backend, worker_pool(threads)?)
    }

    fn build(
        scene: &ResolvedScene,
        backend: Box<dyn Mobility>,
        pool: WorkerPool,
    ) -> Result<Self, BuildError> {
        let mut world = World::new();
        let solver = &scene.scene.solver;
        world.insert_resource(SimClock::new(scene.dt));
        world.insert_resource(Fluid {
            viscosity: scene.viscosity,
        });
        world.insert_resource(PeriodicBox(scene.periodic_box));
        world.insert_resource(PlanarMotion(scene.scene.planar_motion));
        world.insert_resource(SolverConfig {
            tolerance: solver.tolerance,
            kinematic_tolerance: solver.kinematic_tolerance,
            max_iterations: solver.max_iterations,
            max_halvings: solver.max_halvings,
            scheme: solver.scheme,
            initial_jacobian: match solver.broyden.initial_jacobian {
                InitialJacobianSpec::Auto => backend.default_jacobian_model(),
                chosen => chosen,
            },
            extrapolate: solver.broyden.extrapolate,
            jacobian_reuse_steps: solver
                .broyden
                .jacobian_reuse_steps
                .unwrap_or_else(|| backend.default_jacobian_reuse_steps()),
        });
        world.insert_resource(Hydrodynamics(backend));
        world.insert_resource(Workers(pool));
        world.insert_resource(StepDiagnostics::default());
        world.insert_resource(Failure::default());
        world.insert_resource(ConstraintProgress::default());
        world.insert_resource(ImplicitStep::default());
        world.insert_resource(JacobianCache::default());

        let mut layouts = Vec::new();
        let mut particle = 0;
        for (index, worm) in scene.worms.iter().enumerate() {
            let worm_entity = world
                .spawn((
                    WormIndex(index),
                    worm.gait,
                    BendingModulus(worm.bending_modulus),
                    LinkLength(worm.link_length),
                    BarrierStrength(worm.barrier_force),
                    Multipliers::default(),
                ))
                .id();
            let beads: Vec<Entity> = (0..worm.beads)
                .map(|n| {
                    let entity = world
                        .spawn((
                            Position(worm.positions[n]),
                            Tangent(worm.tangents[n]),
                            Radius(worm.bead_radius),
                            Velocity::default(),
                            AngularVelocity::default(),
                            BeadOf {
                                worm: worm_entity,
                                worm_index: index,
                                index: n,
                            },
                            ParticleIndex(particle),
                        ))
                        .id();
                    particle += 1;
                    entity
                })
                .collect();
            world.entity_mut(worm_entity).insert(Beads(beads.clone()));
            let layout = WormLayout {
                entity: worm_entity,
                beads: 0..0,
                links: 0..0,
                link_length: worm.link_length,
                bending_modulus: worm.bending_modulus,
                gait: worm.gait,
            };
            layouts.push((layout, beads));
        }
        let spheres: Vec<Entity> = scene
            .spheres
            .iter()
            .enumerate()
            .map(|(index, sphere)| {
                let entity = world
                    .spawn((
                        Position(Vec3::from(sphere.center)),
                        Tangent(Vec3::x()),
                        Radius(sphere.radius),
                        Velocity::default(),
                        AngularVelocity::default(),
                        ConstantLoad {
                            force: Vec3::from(sphere.force),
                            torque: Vec3::from(sphere.torque),
                        },
                        BarrierStrength(sphere.barrier_force),
                        Sphere {
                            sphere_index: index,
                        },
                        ParticleIndex(particle),
                    ))
                    .id();
                particle += 1;
                entity
            })
            .collect();
        for (index, pillar) in scene.pillars.iter().enumerate() {
            world.spawn((
                Position(Vec3::from(pillar.center)),
                Radius(pillar.radius),
                Holding::default(),
                Fixed {
                    pillar_index: index,
                },
            ));
        }
        let pillars = PillarView::from_world(&mut world);
        if !pillars.is_empty() {
            let mut hold = PillarHold::new(pillars.clone());
            // Asked now rather than at the first solve, so that the backend is built, and
            // reports itself, as it will solve.
            hold.holds_in_solve(world.resource_mut::<Hydrodynamics>().0.as_mut());
            world.insert_resource(hold);
        }
        world.insert_resource(pillars);
        world.insert_resource(SolverArrays::new(&layouts, &spheres));
        world
            .run_system_cached(gather_configuration)
            .map_err(|e| BuildError::Schedule(e.to_string()))?;
        let barrier =
            BarrierBodies::from_world(&mut world, scene.scene.barrier.range, scene.periodic_box);
        world.insert_resource(barrier);
        world.add_schedule(step_schedule(solver.scheme));
        world.add_schedule(iteration_schedule(solver.scheme));
        let mut simulation = Self { world };
        simulation.initialize_schedule(ConstraintIteration)?;
        simulation.initialize_schedule(StepSchedule)?;
        Ok(simulation)
    }

    fn initialize_schedule(&mut self, label: impl ScheduleLabel + Clone) -> Result<(), BuildError> {
        self.world.schedule_scope(label, |world, schedule| {
            schedule
                .initialize(world)
                .map(|_| ())
                .map_err(|e| BuildError::Schedule(e.to_string(schedule.graph(), world)))
        })
    }

    /// Add systems to a stage of the step (the extension point). A load stage's systems
    /// go where the scheme evaluates its loads: into the constraint iteration under
    /// `Bdf2` (they run at every iterate), into the step otherwise (once per step). The
    /// schedule is rebuilt at once, so a conflict with another system of the stage is
    /// reported here.
    pub fn add_systems<M>(
        &mut self,
        set: StepSystems,
        systems: impl IntoScheduleConfigs<ScheduleSystem, M>,
    ) -> Result<&mut Self, BuildError> {
        let label = if set.is_load_stage() {
            load_stage_schedule(self.world.resource::<SolverConfig>().scheme)
        } else {
            StepSchedule.intern()
        };
        self.world.schedule_scope(label, |_, schedule| {
            schedule.add_systems(systems.in_set(set));
        });
        self.initialize_schedule(label)?;
        Ok(self)
    }

    /// Advance one time step. A step whose solve does not converge, or whose iterate
    /// still brings a bead into a pillar after the constraint solve has halved the
    /// Broyden step that led there (`solve::CONTACT_STEP_HALVINGS`; a step too long for
    /// the barrier to act), is taken again from the same state as 2, 4, ... substeps
    /// (up to `max_halvings` times), restarting the multistep history; the next step
    /// returns to the full dt.
    pub fn step(&mut self) -> Result<(), StepError> {
        let clock = self.clock();
        let max_halvings = self.world.resource::<SolverConfig>().max_halvings;
        *self.world.resource_mut::<StepDiagnostics>() = StepDiagnostics::starting_now();
        let mut before = None;
        let mut halvings = 0;
        loop {
            let outcome = self.attempt_step();
            let failure = match outcome {
                Ok(()) => break,
                Err(failure) => failure,
            };
            let retry = matches!(
                failure,
                StepFailure::NotConverged { .. }
                    | StepFailure::PillarContact { .. }
                    | StepFailure::Hydrodynamics(MobilityError::UnsupportedOverlap { .. })
            ) && halvings < max_halvings;
            if !retry {
                self.world.resource_mut::<SimClock>().substeps = 1;
                let mut error = self.step_error(clock, failure);
                if halvings > 0 {
                    error.location += &format!(", also as {} substeps", 1u32 << halvings);
                }
                return Err(error);
            }
            // The first attempt commits nothing before it fails (one substep), so the
            // state now is the accepted state before the step: keep it for every retry.
            let saved = before.get_or_insert_with(|| self.snapshot()).clone();
            self.restore(&saved).map_err(|e| StepError {
                step: clock.step + 1,
                time: clock.time,
                failure: StepFailure::Output(e.to_string()),
                location: String::new(),
            })?;
            halvings += 1;
            self.world.resource_mut::<StepDiagnostics>().substeps = 1 << halvings;
            self.world.resource_mut::<SolverArrays>().history = None;
            let mut clock_now = self.world.resource_mut::<SimClock>();
            clock_now.substeps = 1 << halvings;
            clock_now.substep = 0;
        }
        if halvings > 0 {
            self.world.resource_mut::<SimClock>().substeps = 1;
            // The history is at the substep's dt: restart the multistep scheme.
            self.world.resource_mut::<SolverArrays>().history = None;
        }
        Ok(())
    }

    /// Run the step schedule until the step completes (all its substeps) or fails.
    fn attempt_step(&mut self) -> Result<(), StepFailure> {
        let target = self.clock().step + 1;
        while self.clock().step < target {
            self.world.run_schedule(StepSchedule);
            if let Some(failure) = self.world.resource_mut::<Failure>().0.take() {
                return Err(failure);
            }
        }
        Ok(())
    }

    fn step_error(&mut self, clock: SimClock, failure: StepFailure) -> StepError {
        let location = match &failure {
            StepFailure::Hydrodynamics(MobilityError::NonFinite { particle, .. })
            | StepFailure::NonFinite { particle, .. }
            | StepFailure::PillarContact { particle, .. } => self.describe_particle(*particle),
            StepFailure::NotConverged { .. } => self.describe_worst_link(),
            _ => String::new(),
        };
        StepError {
            step: clock.step + 1,
            time: clock.time,
            failure,
            location,
        }
    }

    fn describe_particle(&mut self, particle: usize) -> String {
        let mut beads = self.world.query::<(&ParticleIndex, &BeadOf)>();
        let mut spheres = self.world.query::<(&ParticleIndex, &Sphere)>();
        beads
            .iter(&self.world)
            .find(|(index, _)| index.0 == particle)
            .map(|(_, of)| format!(", worm {} bead {}", of.worm_index, of.index))
            .or_else(|| {
                spheres
                    .iter(&self.world)
                    .find(|(index, _)| index.0 == particle)
                    .map(|(_, sphere)| format!(", sphere {}", sphere.sphere_index))
            })
            .unwrap_or_default()
    }

    /// The link with the largest |g_j| / dL of the last constraint iterate.
    fn describe_worst_link(&self) -> String {
        let arrays = self.world.resource::<SolverArrays>();
        let mut worst: Option<(f64, usize, usize)> = None;
        for (w, layout) in arrays.worms.iter().enumerate() {
            for (j, g) in arrays.residuals[layout.links.clone()].iter().enumerate() {
                let value = g.norm() / layout.link_length;
                if worst.is_none_or(|(v, _, _)| value > v) {
                    worst = Some((value, w, j));
                }
            }
        }
        worst
            .map(|(_, w, j)| format!(", worm {w} link {j}"))
            .unwrap_or_default()
    }

    /// Write this run's Parquet output under `directory`, starting with the frame of the
    /// current state.
    pub fn attach_output(
        &mut self,
        directory: &std::path::Path,
        scene: &ResolvedScene,
    ) -> Result<(), OutputError> {
        self.world
            .insert_resource(Recorder::create(directory, scene)?);
        record_frame(&mut self.world)
    }

    /// Continue a run's Parquet output under `directory` from `counters` (taken from the
    /// checkpoint whose snapshot this simulation was restored from). No frame is written
    /// now: the checkpoint's state already has its frame, if it is due one.
    pub fn attach_resumed_output(
        &mut self,
        directory: &std::path::Path,
        scene: &ResolvedScene,
        counters: &OutputCounters,
    ) -> Result<(), OutputError> {
        self.world
            .insert_resource(Recorder::resume(directory, scene, counters)?);
        Ok(())
    }

    /// The output's counters, if output is attached (what a checkpoint records).
    pub fn output_counters(&self) -> Option<OutputCounters> {
        self.world
            .get_resource::<Recorder>()
            .map(Recorder::counters)
    }

    /// Whether the output closed its parts since the last call: everything written so
    /// far is in closed parts, so a checkpoint taken now covers the output exactly.
    pub fn take_part_boundary(&mut self) -> bool {
        self.world
            .get_resource_mut::<Recorder>()
            .is_some_and(|mut recorder| recorder.take_part_boundary())
    }

    /// Flush and close every open output part (call at the end of a run or after a
    /// failure, so that what was computed stays readable).
    pub fn close_output(&mut self) -> Result<(), OutputError> {
        match self.world.get_resource_mut::<Recorder>() {
            Some(mut recorder) => recorder.close(),
            None => Ok(()),
        }
    }

    /// The world, to read components and resources.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The world, mutably (to insert resources an extension needs).
    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    /// The number of workers its backend solves on.
    pub fn threads(&self) -> usize {
        self.world.resource::<Workers>().0.threads()
    }

    /// The clock.
    pub fn clock(&self) -> SimClock {
        *self.world.resource::<SimClock>()
    }

    /// Diagnostics of the last accepted step.
    pub fn diagnostics(&self) -> &StepDiagnostics {
        self.world.resource::<StepDiagnostics>()
    }

    /// Bead positions of every worm, head first, worms in output order.
    pub fn worm_positions(&self) -> Vec<Vec<Vec3>> {
        self.per_worm(&self.particles().positions)
    }

    /// Bead tangents of every worm, head first, worms in output order.
    pub fn worm_tangents(&self) -> Vec<Vec<Vec3>> {
        self.per_worm(&self.particles().tangents)
    }

    fn per_worm(&self, values: &[Vec3]) -> Vec<Vec<Vec3>> {
        let arrays = self.world.resource::<SolverArrays>();
        arrays
            .worms
            .iter()
            .map(|w| values[w.beads.clone()].to_vec())
            .collect()
    }

    /// The accepted state of every bead and sphere, read from its components, in
    /// particle order.
    pub fn particles(&self) -> ParticleState {
        let arrays = self.world.resource::<SolverArrays>();
        let mut state = ParticleState::default();
        for &entity in &arrays.entities {
            let read = |v: Option<Vec3>| v.unwrap_or_else(Vec3::zeros);
            state
                .positions
                .push(read(self.world.get::<Position>(entity).map(|c| c.0)));
            state
                .tangents
                .push(read(self.world.get::<Tangent>(entity).map(|c| c.0)));
            state
                .velocities
                .push(read(self.world.get::<Velocity>(entity).map(|c| c.0)));
            state
                .angular_velocities
                .push(read(self.world.get::<AngularVelocity>(entity).map(|c| c.0)));
        }
        state
    }
}

/// The pool of `threads` workers, or the error naming the count.
fn worker_pool(threads: usize) -> Result<WorkerPool, BuildError> {
    WorkerPool::new(threads).map_err(|reason| BuildError::Threads { threads, reason })
}
