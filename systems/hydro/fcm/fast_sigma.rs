//! How the fast split chooses its wide width Sigma when the scene does not give it
//! (docs/fcm.md section 7, "Sigma"). Every Sigma meets the accuracy target of the force
//! and torque blocks (with stresslets, of every grand block): the grid resolves it
//! (Sigma / dx is fixed by the error model) and every pair is corrected over all of its
//! periodic images within its cutoff. What Sigma changes is the cost: a wider Sigma
//! allows a coarser grid but widens every cutoff, and so adds image pairs to correct in
//! closed form. The choice is the Sigma of the
//! cheapest modelled solve, `grid points + PAIR_COST_IN_GRID_POINTS x image pairs`, the
//! pairs counted for particles spread uniformly through the box, from sigma_D of the
//! smallest particle up to the width whose smallest pair's cutoff reaches the box's
//! longest edge, while the caller's `admissible` holds (`FastPlan::new`: every radius
//! whose Fourier modes fit on the finest grid still fits). Each candidate is the
//! narrowest Sigma of one grid, since a wider Sigma on the same grid only adds pairs.
//! With stresslets a pair counts `GRAND_PAIR_COST_RATIO` times dearer.

use super::fast::FastPlan;
use std::f64::consts::PI;

/// The cost of one image pair's closed-form correction in units of one grid point's
/// share of a Stokes solve (spreading excluded: its cost in cells does not depend on
/// Sigma, as the windows span a fixed number of cells). Measured with
/// `examples/fcm_fast_sigma.rs` on the lattice case, 1 thread: 1.7 - 2.9 us per image
/// pair against 45 ns per grid point (BENCHMARKS.md, "Choosing Sigma").
pub const PAIR_COST_IN_GRID_POINTS: f64 = 55.0;

/// With stresslets each image pair's correction is an 11 x 11 grand block
/// (`fast_grand::grand_correction`) instead of four 3 x 3 blocks: measured 5.8 - 6.1 times
/// the time of one without (3.9 against 0.68 us, and 5.5 against 0.90 us).
pub const GRAND_PAIR_COST_RATIO: f64 = 6.0;

/// Ratio between consecutive widths of the sweep that finds the candidate grids: fine
/// enough that no grid between two of them is missed in practice (one cell more or less
/// on a 100-cell edge is a ratio of 1.01).
const SWEEP_RATIO: f64 = 1.002;

/// Bisection steps that narrow a candidate's Sigma to the narrowest of its grid.
const NARROWING_STEPS: usize = 40;

/// Most candidate grids compared, and most sweep steps taken in all: the sweep ends
/// within a few dozen grids wherever the pairs cost anything, and these bound it where
/// they do not (a box so large that no pair is expected within any cutoff).
const MAX_CANDIDATES: usize = 64;
const MAX_SWEEP_STEPS: usize = 20_000;

/// How many particles have each distinct radius.
#[derive(Debug, Clone, PartialEq)]
pub struct Population(Vec<(f64, usize)>);

impl Population {
    /// The distinct radii of `radii`, in their first order, with their counts.
    pub fn of(radii: &[f64]) -> Self {
        let mut counts: Vec<(f64, usize)> = Vec::new();
        for &a in radii {
            match counts.iter_mut().find(|(r, _)| *r == a) {
                Some((_, n)) => *n += 1,
                None => counts.push((a, 1)),
            }
        }
        Self(counts)
    }

    /// The distinct radii.
    pub fn radii(&self) -> impl Iterator<Item = f64> + '_ {
        self.0.iter().map(|&(a, _)| a)
    }

    /// The smallest radius (infinite for no particles).
    pub fn smallest_radius(&self) -> f64 {
        self.0.iter().map(|&(a, _)| a).fold(f64::INFINITY, f64::min)
    }
}

/// The modelled cost of one solve with a plan: its grid and its expected image pairs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SolveCost {
    /// Grid points, as a float so that an absurd box cannot overflow the count.
    pub grid_points: f64,
    /// Expected pairs (i <= j, periodic images counted, self terms left out) within the
    /// pair's cutoff for particles spread uniformly: n_i n_j (4/3) pi r_ij^3 / V, and
    /// n_i^2 / 2 times that for pairs of one radius.
    pub image_pairs: f64,
    /// The cost of one image pair in grid points: `PAIR_COST_IN_GRID_POINTS`, times
    /// `GRAND_PAIR_COST_RATIO` with stresslets.
    pub pair_cost: f64,
}

impl SolveCost {
    /// The cost of `plan` in a box of `box_lengths` (physical axes) for `population`.
    pub fn of(plan: &FastPlan, box_lengths: [f64; 3], population: &Population) -> Self {
        Self {
            grid_points: plan
                .grid(box_lengths)
                .cells
                .iter()
                .map(|&n| n as f64)
                .product(),
            image_pairs: expected_image_pairs(plan, box_lengths, population),
            pair_cost: PAIR_COST_IN_GRID_POINTS
                * if plan.stresslets {
                    GRAND_PAIR_COST_RATIO
                } else {
                    1.0
                },
        }
    }

    /// The cost in grid points.
    pub fn total(&self) -> f64 {
        self.grid_points + self.pair_cost * self.image_pairs
    }
}

/// The image-pair count of `SolveCost`.
fn expected_image_pairs(plan: &FastPlan, box_lengths: [f64; 3], population: &Population) -> f64 {
    let volume: f64 = box_lengths.iter().product();
    let kinds = &population.0;
    let mut pairs = 0.0;
    for (p, &(a_p, n_p)) in kinds.iter().enumerate() {
        for (q, &(a_q, n_q)) in kinds.iter().enumerate().skip(p) {
            let cutoff = plan.cutoff(a_p, a_q);
            let per_pair = 4.0 / 3.0 * PI * cutoff.powi(3) / volume;
            let count = if p == q {
                0.5 * (n_p * n_p) as f64
            } else {
                (n_p * n_q) as f64
            };
            pairs += count * per_pair;
        }
    }
    pairs
}

/// The Sigma in [narrowest, widest] of the cheapest modelled solve for `population` in a
/// box of `box_lengths`; `plan_of(Sigma)` is the plan with that Sigma. The candidates
/// are the narrowest Sigma of each grid met from `narrowest` upward, as long as
/// `admissible` holds for their plan (it must hold for `narrowest`'s). The sweep stops
/// once the pairs alone cost more than the cheapest candidate so far (the pair count
/// only grows with Sigma).
pub fn cheapest_sigma(
    plan_of: impl Fn(f64) -> FastPlan,
    [narrowest, widest]: [f64; 2],
    box_lengths: [f64; 3],
    population: &Population,
    admissible: impl Fn(&FastPlan) -> bool,
) -> f64 {
    let cells = |sigma: f64| plan_of(sigma).grid(box_lengths).cells;
    let mut best = (narrowest, f64::INFINITY);
    let mut sigma = narrowest;
    let mut grid = cells(sigma);
    let mut steps = 0;
    for _ in 0..MAX_CANDIDATES {
        let plan = plan_of(sigma);
        if sigma > narrowest && !admissible(&plan) {
            break;
        }
        let cost = SolveCost::of(&plan, box_lengths, population);
        if cost.total() < best.1 {
            best = (sigma, cost.total());
        }
        if cost.pair_cost * cost.image_pairs >= best.1 {
            break;
        }
        // The next coarser grid, and the narrowest Sigma that gives it.
        let mut wider = sigma;
        while cells(wider) == grid {
            wider *= SWEEP_RATIO;
            steps += 1;
            if wider > widest || steps > MAX_SWEEP_STEPS {
                return best.0;
            }
        }
        sigma = bisect(wider / SWEEP_RATIO, wider, NARROWING_STEPS, |mid| {
            cells(mid) == grid
        })[1];
        grid = cells(sigma);
    }
    best.0
}

/// `steps` halvings of the interval between `holds`, where `test` holds, and `fails`,
/// where it does not (in either order): the two ends [holds, fails] at the end.
pub fn bisect(
    mut holds: f64,
    mut fails: f64,
    steps: usize,
    test: impl Fn(f64) -> bool,
) -> [f64; 2] {
    for _ in 0..steps {
        let mid = 0.5 * (holds + fails);
        if test(mid) {
            holds = mid;
        } else {
            fails = mid;
        }
    }
    [holds, fails]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn population_counts_each_distinct_radius() {
        let population = Population::of(&[1.0, 5.84, 1.0, 1.0, 2.5]);
        assert_eq!(population.0, vec![(1.0, 3), (5.84, 1), (2.5, 1)]);
        assert_eq!(population.smallest_radius(), 1.0);
    }
}
