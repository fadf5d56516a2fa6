//! The fast FCM split against the exact solve on the paper's lattice case (15 beads, 9
//! pillars, box 3q x 3q x 2.08 R; BENCHMARKS.md, the fast split), measured interleaved in
//! one process so that both see the same load on a shared machine: every round times one
//! exact solve, then fast solves, the fast solve's pair corrections alone and the three
//! FFT pairs of its grid, each as the median over the rounds of wall time and, on one
//! thread, of the thread's CPU time (which leaves out the time other processes hold the
//! core). The beads alternate between two positions with the pillars still, as in a run.
//! Run it with
//!
//!     cargo run --release --example fcm_fast_ratio -- [threads] [rounds] [stresslets]
//!
//! (defaults 1 and 31); it prints one line per quantity. With `stresslets` both backends
//! carry them and every solve is given every particle's stresslets
//! (`Mobility::give_inner_unknowns`): the one Stokes solve per evaluation of the full
//! model's implicit step, timed whole (its parts are not split out).

use std::time::Instant;
use wormsim::mobility::{Mobility, Motion};
use wormsim::systems::hydro::fcm::{Fcm, FcmMethod, FcmSettings, RealFft3d, fast};
use wormsim::validate::AlternatingLatticeLoads;

/// Fast solves per round (each round's fast time is their mean).
const FAST_PER_ROUND: usize = 8;

/// Seconds of CPU time this thread has used.
fn thread_cpu_seconds() -> f64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec through the valid pointer it is given.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
}

/// Wall and thread-CPU milliseconds of `work` run `times` times, per run.
fn timed(times: usize, mut work: impl FnMut(usize)) -> [f64; 2] {
    let (wall, cpu) = (Instant::now(), thread_cpu_seconds());
    for k in 0..times {
        work(k);
    }
    [
        wall.elapsed().as_secs_f64() * 1e3 / times as f64,
        (thread_cpu_seconds() - cpu) * 1e3 / times as f64,
    ]
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let mut args = std::env::args().skip(1);
    let threads: usize = args.next().map_or(1, |a| a.parse().expect("threads"));
    let rounds: usize = args.next().map_or(31, |a| a.parse().expect("rounds"));
    let stresslets = args.next().is_some_and(|a| a == "stresslets");
    // The lattice of benches/fcm.rs.
    let case = AlternatingLatticeLoads::new();
    let (lengths, radii) = (case.lengths, &case.radii);
    let exact_settings = FcmSettings {
        stresslets,
        ..FcmSettings::default()
    };
    let fast_settings = FcmSettings {
        method: FcmMethod::Fast,
        ..exact_settings.clone()
    };
    // Stresslet coordinates of the order of a strain rate's (given to every solve).
    let given: Vec<f64> = (0..5 * radii.len())
        .map(|k| 0.05 * ((0.37 * k as f64).sin()) * radii[k / 5].powi(3))
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    pool.install(|| {
        let mut exact =
            Fcm::new(&exact_settings, 1.0, lengths, radii, threads).expect("exact backend");
        let mut fcm = Fcm::new(&fast_settings, 1.0, lengths, radii, threads).expect("fast");
        let plan = fcm.fast_plan().expect("the fast split's plan").clone();
        let mut corrections = fast::Corrections::new(&plan, radii);
        let cells = fcm.cells();
        let mut fft = RealFft3d::new(fcm.storage_cells(), (4 * threads).max(8));
        let field: Vec<f64> = (0..cells.iter().product::<usize>())
            .map(|i| (i as f64 * 0.618).fract() - 0.5)
            .collect();
        let mut sink = vec![0.0; fft.blocks()];
        let read = |_: usize, slab: &[f64], acc: &mut f64| *acc += slab[0];
        println!(
            "lattice, {threads} thread(s), {rounds} rounds: exact grid {:?}, fast grid {cells:?} (stored as {:?})",
            exact.cells(),
            fcm.storage_cells()
        );
        let mut motion = Motion::default();
        let mut samples: [Vec<[f64; 2]>; 4] = Default::default();
        for round in 0..rounds + 1 {
            let parts = [
                timed(1, |k| {
                    exact.give_inner_unknowns(stresslets.then_some(&given[..]));
                    exact
                        .apply(&case.of(round + k), &mut motion)
                        .expect("exact")
                }),
                timed(FAST_PER_ROUND, |k| {
                    fcm.give_inner_unknowns(stresslets.then_some(&given[..]));
                    fcm.apply(&case.of(k), &mut motion).expect("fast")
                }),
                timed(FAST_PER_ROUND, |k| {
                    corrections.add(&plan, 1.0, lengths, &case.of(k), &mut motion)
                }),
                // Three field components: three forward and three inverse transforms.
                timed(FAST_PER_ROUND, |_| {
                    for _ in 0..3 {
                        fft.round_trip(&field, &read, &mut sink);
                    }
                }),
            ];
            // Round 0 warms the caches and the kept correction blocks.
            if round > 0 {
                for (s, p) in samples.iter_mut().zip(parts) {
                    s.push(p);
                }
            }
        }
        let [exact_ms, fast_ms, corrections_ms, fft_ms] =
            samples.map(|s| [0, 1].map(|c| median(s.iter().map(|p| p[c]).collect())));
        for (clock, c) in [("wall", 0), ("thread CPU", 1)] {
            if c == 1 && threads > 1 {
                continue;
            }
            if stresslets {
                println!(
                    "{clock}: one Stokes solve with given stresslets: exact {:.2} ms, fast \
                     {:.3} ms, ratio fast / exact {:.4}",
                    exact_ms[c],
                    fast_ms[c],
                    fast_ms[c] / exact_ms[c]
                );
                continue;
            }
            println!(
                "{clock}: exact {:.2} ms, fast {:.3} ms, ratio fast / exact {:.4}; fast parts: \
                 FFTs (3 pairs) {:.3} ms, pair corrections {:.3} ms, spreading, projection \
                 and read-back (the rest) {:.3} ms",
                exact_ms[c],
                fast_ms[c],
                fast_ms[c] / exact_ms[c],
                fft_ms[c],
                corrections_ms[c],
                fast_ms[c] - fft_ms[c] - corrections_ms[c]
            );
        }
    });
}
