//! The two costs behind the fast split's choice of Sigma (`fast_sigma`, docs/fcm.md
//! section 7), measured on the paper's lattice case (15 beads, 9 pillars, box
//! 3q x 3q x 2.08 R; BENCHMARKS.md, "Choosing Sigma"): for a range of Sigma, the fast
//! solve's time, its grid points and the image pairs its closed-form corrections sum
//! (counted), and the corrections' time alone. A least-squares fit of
//! `solve = per point x grid points + per pair x image pairs + the rest` over the rows
//! gives the two costs and their ratio, `PAIR_COST_IN_GRID_POINTS` of the model. The
//! beads alternate between two positions with the pillars still, as in a run. Run it with
//!
//!     cargo run --release --example fcm_fast_sigma -- [threads] [solves]
//!
//! (defaults 1 and 200); it prints one line per Sigma, then the fit.

use nalgebra::{Matrix3, Vector3};
use std::time::Instant;
use wormsim::Vec3;
use wormsim::mobility::{Mobility, Motion};
use wormsim::systems::hydro::fcm::fast_sigma::PAIR_COST_IN_GRID_POINTS;
use wormsim::systems::hydro::fcm::{FastPlan, Fcm, FcmMethod, FcmSettings, fast};
use wormsim::validate::AlternatingLatticeLoads;

/// The widths compared: from near the narrowest the thin box allows with no image
/// beyond the nearest (0.787) to several times wider.
const SIGMAS: [f64; 9] = [0.787, 0.85, 0.923, 1.0, 1.231, 1.4, 1.65, 2.0, 2.5];

/// Pairs i <= j (self terms included) and periodic images within the pair's cutoff.
fn image_pairs(plan: &FastPlan, lengths: [f64; 3], positions: &[Vec3], radii: &[f64]) -> usize {
    let mut count = 0;
    for i in 0..positions.len() {
        for j in i..positions.len() {
            let cutoff = plan.cutoff(radii[i], radii[j]);
            let mut nearest = positions[i] - positions[j];
            for d in 0..3 {
                nearest[d] -= lengths[d] * (nearest[d] / lengths[d]).round();
            }
            let reach = lengths.map(|l| (cutoff / l + 0.5).ceil() as i64);
            for nx in -reach[0]..=reach[0] {
                for ny in -reach[1]..=reach[1] {
                    for nz in -reach[2]..=reach[2] {
                        let n = Vec3::new(nx as f64, ny as f64, nz as f64);
                        if (nearest + n.component_mul(&Vec3::from(lengths))).norm() < cutoff {
                            count += 1;
                        }
                    }
                }
            }
        }
    }
    count
}

fn main() {
    let mut args = std::env::args().skip(1);
    let threads: usize = args.next().map_or(1, |a| a.parse().expect("threads"));
    let solves: usize = args.next().map_or(200, |a| a.parse().expect("solves"));
    let case = AlternatingLatticeLoads::new();
    let (lengths, radii) = (case.lengths, &case.radii);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    println!("lattice case, {threads} thread(s), {solves} solves per Sigma");
    // Rows (grid points, image pairs of moving particles, solve ms).
    let mut rows: Vec<[f64; 3]> = Vec::new();
    pool.install(|| {
        for sigma in SIGMAS {
            let settings = FcmSettings {
                method: FcmMethod::Fast,
                fast_sigma: Some(sigma),
                ..FcmSettings::default()
            };
            let mut fcm = Fcm::new(&settings, 1.0, lengths, radii, threads).expect("fast");
            let plan = fcm.fast_plan().expect("the fast split's plan").clone();
            // The pillar pairs are kept between solves: count the pairs with a bead.
            let positions = &case.positions[0];
            let all = image_pairs(&plan, lengths, positions, radii);
            let pillars: Vec<Vec3> = positions[15..].to_vec();
            let still = image_pairs(&plan, lengths, &pillars, &radii[15..]);
            let moving = all - still;
            let mut corrections = fast::Corrections::new(&plan, radii);
            let mut motion = Motion::default();
            for k in 0..10 {
                fcm.apply(&case.of(k), &mut motion).expect("solve");
                corrections.add(&plan, 1.0, lengths, &case.of(k), &mut motion);
            }
            let timed = |work: &mut dyn FnMut(usize)| {
                let start = Instant::now();
                for k in 0..solves {
                    work(k);
                }
                start.elapsed().as_secs_f64() * 1e3 / solves as f64
            };
            let solve = timed(&mut |k| {
                fcm.apply(&case.of(k), &mut motion).expect("solve");
            });
            let pairs_ms = timed(&mut |k| {
                corrections.add(&plan, 1.0, lengths, &case.of(k), &mut motion);
            });
            let cells = fcm.cells();
            let points = cells.iter().product::<usize>();
            println!(
                "Sigma {sigma:.3}: grid {cells:?} ({points} points), image pairs {moving} with a \
                 bead ({all} in all); solve {solve:.3} ms, corrections alone {pairs_ms:.3} ms \
                 ({:.2} us per pair)",
                pairs_ms * 1e3 / moving as f64
            );
            rows.push([points as f64, moving as f64, solve]);
        }
    });
    // Least squares: solve = per_point x points + per_pair x pairs + rest.
    let (mut normal, mut rhs) = (Matrix3::zeros(), Vector3::zeros());
    for &[points, pairs, solve] in &rows {
        let x = Vector3::new(points, pairs, 1.0);
        normal += x * x.transpose();
        rhs += x * solve;
    }
    let fit = normal.lu().solve(&rhs).expect("the rows span the fit");
    println!(
        "fit: {:.1} ns per grid point, {:.2} us per image pair, {:.3} ms the rest; \
         pair / point = {:.1} (the model uses {PAIR_COST_IN_GRID_POINTS})",
        fit[0] * 1e6,
        fit[1] * 1e3,
        fit[2],
        fit[1] / fit[0]
    );
}
