//! The hot path allocates nothing: once an `Fcm` has solved one configuration, further
//! solves (moved particles, new loads, with and without stresslets) make no heap
//! allocation. Counted with a global allocator wrapper, on a one-thread pool so that
//! rayon's own bookkeeping stays out of the count.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use wormsim::Vec3;
use wormsim::mobility::{Loads, Mobility, Motion};
use wormsim::systems::hydro::fcm::{Fcm, FcmSettings};

/// Workers the backends' grid passes are split for (the results do not depend on it).
const THREADS: usize = 1;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn repeated_solves_do_not_allocate() {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    pool.install(|| {
        for stresslets in [false, true] {
            let radii = [1.0, 1.0, 1.0, 3.0];
            let settings = FcmSettings {
                stresslets,
                ..FcmSettings::default()
            };
            let mut fcm =
                Fcm::new(&settings, 1.0, [12.0, 12.0, 15.0], &radii, THREADS).expect("setup");
            assert!(fcm.report().radii.iter().any(|r| r.fourier_modes.is_some()));
            let mut positions = [
                Vec3::new(1.0, 2.0, 3.0),
                Vec3::new(3.2, 2.0, 3.0),
                Vec3::new(5.4, 2.5, 3.0),
                Vec3::new(6.0, 8.0, 9.0),
            ];
            let forces = [Vec3::x(), Vec3::y(), Vec3::z(), Vec3::new(1.0, 1.0, 0.0)];
            let torques = [Vec3::z(), Vec3::x(), Vec3::y(), Vec3::zeros()];
            let mut motion = Motion::default();
            let mut solve = |positions: &[Vec3]| {
                let loads = Loads {
                    positions,
                    radii: &radii,
                    forces: &forces,
                    torques: &torques,
                };
                fcm.apply(&loads, &mut motion).expect("solve");
            };
            solve(&positions);
            let before = ALLOCATIONS.load(Ordering::Relaxed);
            for step in 0..5 {
                for p in positions.iter_mut() {
                    // Small moves, as in a time step (the slab incidence keeps its size).
                    *p += Vec3::new(0.01, -0.02, 0.015) * (step as f64 + 1.0);
                }
                solve(&positions);
            }
            let allocations = ALLOCATIONS.load(Ordering::Relaxed) - before;
            assert_eq!(
                allocations, 0,
                "stresslets {stresslets}: {allocations} allocations in 5 solves"
            );
        }
    });
}
