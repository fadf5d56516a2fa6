//! The fast FCM split (docs/fcm.md section 7). Every particle p is spread and read back
//! with one wide Gaussian of variance Sigma_p^2 = sigma_D,p^2 + 2c on a coarse grid, and
//! the Stokes operator on that grid is multiplied by (1 + c k^2)^2, the Fourier form of the
//! monopole's Laplacian correction (1 - c lap)^2 with c = (Sigma^2 - sigma_D^2) / 2 for the
//! smallest particle. The grid pair kernel then agrees with the exact FCM kernel
//! (MODEL.md section 3) through order k^2 for every block, so their difference decays like
//! a Gaussian; it is added back in closed form (`pair_correction`, built from the
//! `FcmUnbounded` kernels) for every pair and periodic image within a cutoff and for every
//! self term. `FastPlan` turns the user's accuracy target into Sigma / dx, the Gaussian
//! window, the pair cutoffs (from the closed form, block by block) and (unless given)
//! Sigma itself; `Corrections` applies the near field and keeps the blocks of pairs that
//! did not move since the last solve. With stresslets the dipole envelopes are widened
//! from sigma_X,p instead, and `fast_grand` corrects every block.

use super::fast_sigma::{Population, SolveCost, bisect, cheapest_sigma};
use super::grid::{Grid, small_odd_part_at_least};
use super::kernel::{cutoff_in_sigmas, sigma_dipole, sigma_monopole};
use super::settings::{FcmError, FcmSettings};
use crate::Vec3;
use crate::geometry::CellList;
use crate::mobility::{Loads, Motion};
use crate::systems::hydro::fcm_unbounded::{
    PairMobility, cross_matrix, potential_slope, rotation_kernel, translation_kernel,
};
use nalgebra::Matrix3;
use rayon::prelude::*;
use std::f64::consts::PI;

/// Grid, widths and cutoff of the fast split for one accuracy target.
#[derive(Debug, Clone, PartialEq)]
pub struct FastPlan {
    /// Relative mobility error the plan is sized for.
    pub accuracy: f64,
    /// The smallest radius the plan was made for (no particle may be smaller).
    pub smallest_radius: f64,
    /// Wide width Sigma of the smallest particle.
    pub sigma: f64,
    /// c = (Sigma^2 - sigma_D,min^2) / 2 of the Laplacian correction.
    pub laplacian: f64,
    /// Required Sigma / dx (the grid's resolution of the narrowest wide Gaussian).
    pub sigma_over_spacing: f64,
    /// Whether the dipoles carry stresslets: then each dipole envelope is widened from
    /// the particle's own sigma_X (`dipole_sigma`), so that the stresslet's grid kernel
    /// also agrees with the exact one through order k^2.
    pub stresslets: bool,
    /// How Sigma was chosen.
    pub choice: SigmaChoice,
    /// The modelled cost of one solve for the particles the plan was made for.
    pub modelled: SolveCost,
}

/// Where the fast split's Sigma came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SigmaChoice {
    /// The scene's `fast_sigma`.
    Given,
    /// The narrowest Sigma the scene's explicit `cells` resolve.
    FromCells,
    /// The cheapest modelled solve (`fast_sigma::cheapest_sigma`).
    Cheapest,
}

/// Where the search for a pair's cutoff starts, in units of the pair's combined wide
/// width S: the corrections are Gaussians of width S times polynomials, far below any
/// accepted accuracy there (exp(-72)).
const CUTOFF_SEARCH_WIDTHS: f64 = 12.0;

/// Step of that search, in units of S: much finer than the width of the Gaussians.
const CUTOFF_SEARCH_STEP: f64 = 0.05;

impl FastPlan {
    /// The plan for particles of `radii` (every particle's radius: the smallest sets the
    /// widths, the counts the choice of Sigma) in a box of `box_lengths` (physical axes).
    /// Sigma is `fast_sigma` when given; else, with explicit `cells`, the narrowest the
    /// cells resolve; else the cheapest modelled solve (`fast_sigma::cheapest_sigma`).
    /// Either way the smallest pair's cutoff may not exceed the box's longest edge.
    pub fn new(
        settings: &FcmSettings,
        box_lengths: [f64; 3],
        radii: &[f64],
    ) -> Result<Self, FcmError> {
        let accuracy = settings.accuracy;
        let population = Population::of(radii);
        let a_min = population.smallest_radius();
        let sigma_min = sigma_monopole(a_min);
        let longest_edge = box_lengths.iter().cloned().fold(0.0, f64::max);
        let with_sigma = |sigma: f64| Self {
            accuracy,
            smallest_radius: a_min,
            sigma,
            laplacian: 0.5 * (sigma * sigma - sigma_min * sigma_min),
            sigma_over_spacing: grid_resolution(accuracy),
            stresslets: settings.stresslets,
            choice: SigmaChoice::Cheapest,
            modelled: SolveCost::default(),
        };
        let smallest_cutoff = |sigma: f64| with_sigma(sigma).cutoff(a_min, a_min);
        // The widest Sigma whose smallest pair's cutoff stays within the longest edge
        // (the cutoff grows with Sigma): bisection between sigma_D and that edge.
        let widest = if smallest_cutoff(sigma_min) >= longest_edge {
            sigma_min
        } else {
            bisect(sigma_min, longest_edge, 40, |mid| {
                smallest_cutoff(mid) <= longest_edge
            })[0]
        };
        let (sigma, choice) = match (settings.fast_sigma, settings.cells) {
            (Some(sigma), _) => {
                if sigma < sigma_min {
                    return Err(FcmError::FastSigmaBelowParticle {
                        sigma,
                        radius: a_min,
                        sigma_monopole: sigma_min,
                    });
                }
                let cutoff = smallest_cutoff(sigma);
                if cutoff > longest_edge {
                    return Err(FcmError::FastCutoff {
                        cutoff,
                        sigma,
                        accuracy,
                        longest_edge,
                    });
                }
                (sigma, SigmaChoice::Given)
            }
            (None, Some(cells)) => {
                let spacing = (0..3)
                    .map(|d| box_lengths[d] / cells[d] as f64)
                    .fold(0.0, f64::max);
                // max_spacing grows with Sigma: the narrowest Sigma it reaches `spacing`.
                let resolved = |sigma: f64| with_sigma(sigma).max_spacing() >= spacing;
                let sigma = if resolved(sigma_min) {
                    sigma_min
                } else {
                    bisect(widest, sigma_min, 60, resolved)[0]
                };
                (sigma, SigmaChoice::FromCells)
            }
            (None, None) => {
                // Only particles spread in Fourier space can be held inside the solve:
                // a wider Sigma must keep below Nyquist the modes of every radius whose
                // modes fit on the finest grid.
                let fits = |plan: &FastPlan, a: f64| {
                    super::fourier_modes_fit(settings, box_lengths, plan, a)
                };
                let narrowest = with_sigma(sigma_min);
                let fitting: Vec<f64> = population
                    .radii()
                    .filter(|&a| fits(&narrowest, a))
                    .collect();
                let keeps_routes = |plan: &FastPlan| fitting.iter().all(|&a| fits(plan, a));
                let sigma = cheapest_sigma(
                    with_sigma,
                    [sigma_min, widest],
                    box_lengths,
                    &population,
                    keeps_routes,
                );
                (sigma, SigmaChoice::Cheapest)
            }
        };
        let mut plan = with_sigma(sigma);
        plan.choice = choice;
        plan.modelled = SolveCost::of(&plan, box_lengths, &population);
        if let Some(cells) = settings.cells {
            let max_spacing = plan.max_spacing();
            if (0..3).any(|d| box_lengths[d] / cells[d] as f64 > max_spacing) {
                return Err(FcmError::FastUnresolved {
                    cells,
                    sigma: plan.dipole_sigma(a_min).min(sigma),
                    max_spacing,
                    accuracy,
                });
            }
        }
        Ok(plan)
    }

    /// The plan's grid in physical axis order: the coarsest whose spacing is at most
    /// `max_spacing` on every axis, each count 2^i, 3 2^i, 5 2^i or 9 2^i.
    pub fn grid(&self, box_lengths: [f64; 3]) -> Grid {
        Grid::with_max_spacing_sized(box_lengths, self.max_spacing(), small_odd_part_at_least)
    }

    /// Largest grid spacing: the narrowest wide envelope (Sigma, or with stresslets the
    /// smallest particle's dipole width) over Sigma / dx.
    pub fn max_spacing(&self) -> f64 {
        self.dipole_sigma(self.smallest_radius).min(self.sigma) / self.sigma_over_spacing
    }

    /// Wide dipole width of a particle of radius a: Sigma_p (torques only), or with
    /// stresslets sqrt(sigma_X,p^2 + 2c), the particle's own dipole width widened by the
    /// same c (a stresslet's far field depends on its envelope's second moment, unlike
    /// a torque's).
    pub fn dipole_sigma(&self, radius: f64) -> f64 {
        if self.stresslets {
            (sigma_dipole(radius).powi(2) + 2.0 * self.laplacian).sqrt()
        } else {
            self.wide_sigma(radius)
        }
    }

    /// Wide envelope widths [monopole, dipole] of a particle of radius a.
    pub fn envelope_widths(&self, radius: f64) -> [f64; 2] {
        [self.wide_sigma(radius), self.dipole_sigma(radius)]
    }

    /// Wide width of a particle of radius a: Sigma_p = sqrt(sigma_D,p^2 + 2c), so that
    /// every particle's grid envelope differs from its own by the same c.
    pub fn wide_sigma(&self, radius: f64) -> f64 {
        (sigma_monopole(radius).powi(2) + 2.0 * self.laplacian).sqrt()
    }

    /// Distance beyond which the pair correction D of radii a_i, a_j stays below the
    /// accuracy, block by block, relative to the mobility that block is compared with:
    /// the self-mobilities 1/(6 pi eta a) and 1/(8 pi eta a^3) of the smaller particle for
    /// the translation and rotation blocks, and for the couplings (which vanish for a
    /// particle on its own) the far-field coupling of the pair itself, 1/(8 pi eta r^2).
    /// D is found from its closed form: the largest distance where a block exceeds its
    /// bound, searched inwards from 12 S in steps of S/20 and refined by bisection. With
    /// stresslets, whose blocks are not searched, the cutoff is at least the Gaussian
    /// rule's sqrt(2 ln(1/accuracy)) S (docs/fcm.md section 7 measures its errors).
    pub fn cutoff(&self, a_i: f64, a_j: f64) -> f64 {
        let blocks = self.block_cutoff(a_i, a_j);
        if self.stresslets {
            let width = (self.wide_sigma(a_i).powi(2) + self.wide_sigma(a_j).powi(2)).sqrt();
            blocks.max(cutoff_in_sigmas(self.accuracy) * width)
        } else {
            blocks
        }
    }

    /// The force and torque blocks' cutoff of `cutoff`.
    fn block_cutoff(&self, a_i: f64, a_j: f64) -> f64 {
        let eps = self.accuracy;
        let a_small = a_i.min(a_j);
        // eta = 1: D and the bounds both scale as 1/eta.
        let exceeds = |dist: f64| {
            let m = pair_correction(self, Vec3::new(dist, 0.0, 0.0), a_i, a_j, 1.0);
            let coupling = m
                .translation_from_torque
                .norm()
                .max(m.rotation_from_force.norm());
            m.translation.norm() * 6.0 * PI * a_small > eps
                || coupling * 8.0 * PI * dist * dist > eps
                || m.rotation.norm() * 8.0 * PI * a_small.powi(3) > eps
        };
        let width = (self.wide_sigma(a_i).powi(2) + self.wide_sigma(a_j).powi(2)).sqrt();
        let step = CUTOFF_SEARCH_STEP * width;
        let mut outer = CUTOFF_SEARCH_WIDTHS * width;
        while !exceeds(outer - step) {
            outer -= step;
            if outer <= step {
                // Below the bound everywhere: only the self term (r = 0) is kept.
                return step;
            }
        }
        let mut inner = outer - step;
        for _ in 0..30 {
            let mid = 0.5 * (inner + outer);
            if exceeds(mid) {
                inner = mid;
            } else {
                outer = mid;
            }
        }
        outer
    }
}

/// Smallest x = Sigma / dx at which the grid's error model is below `accuracy`:
/// the spectrum exp(-k^2 Sigma^2) (1 + c k^2)^2 of a pair at the Nyquist wave number
/// k = pi / dx, with c <= Sigma^2 / 2, i.e. (1 + pi^2 x^2 / 2)^2 exp(-pi^2 x^2) = accuracy.
pub fn grid_resolution(accuracy: f64) -> f64 {
    let model = |x: f64| {
        let p = PI * PI * x * x;
        (1.0 + 0.5 * p).powi(2) * (-p).exp()
    };
    // model decreases for x >= 0.5; bisect on [0.5, 5].
    let (mut lo, mut hi) = (0.5, 5.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if model(mid) > accuracy {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

/// Exact FCM pair blocks minus the fast grid's blocks, for receiver i of radius `a_i` at
/// separation `r = Y_i - Y_j` from source j (r = 0 with i = j gives the self term), in a
/// fluid of viscosity eta. With T, R the `FcmUnbounded` translation and rotation kernels
/// (eta G_s and grad grad Phi_s + g_s I), s the exact widths and S^2 = Sigma_i^2 + Sigma_j^2:
///   eta D_FF   = T(s) - T(S) - 2c R(S) + c^2 (I lap - grad grad) g_S,
///   2 eta D_FT = [Phi_s' - Phi_S' - 2c g_S' + c^2 (lap g_S)'] [r_hat]_x,
///   4 eta D_TT = R(s) - R(S) + 2c (I lap - grad grad) g_S + c^2 (grad grad - I lap) lap g_S.
pub fn pair_correction(plan: &FastPlan, r: Vec3, a_i: f64, a_j: f64, eta: f64) -> PairMobility {
    let c = plan.laplacian;
    let (di, xi) = (sigma_monopole(a_i), sigma_dipole(a_i));
    let (dj, xj) = (sigma_monopole(a_j), sigma_dipole(a_j));
    let s_wide = (plan.wide_sigma(a_i).powi(2) + plan.wide_sigma(a_j).powi(2)).sqrt();
    let dist = r.norm();
    let rhat = if dist > 0.0 { r / dist } else { Vec3::zeros() };
    let rr = rhat * rhat.transpose();
    let id = Matrix3::identity();
    let tensor = |[ci, crr]: [f64; 2]| id * ci + rr * crr;
    let g = GaussianTerms::new(dist, s_wide);
    // The wide kernels enter several blocks: evaluate each once.
    let wide_rotation = tensor(rotation_kernel(dist, s_wide));
    let wide_slope = potential_slope(dist, s_wide);
    let translation = tensor(translation_kernel(dist, (di * di + dj * dj).sqrt()))
        - tensor(translation_kernel(dist, s_wide))
        - wide_rotation * (2.0 * c)
        + tensor(g.laplacian_minus_hessian) * (c * c);
    let coupling = |s: f64| {
        cross_matrix(rhat)
            * ((potential_slope(dist, s) - wide_slope - 2.0 * c * g.slope
                + c * c * g.laplacian_slope)
                / (2.0 * eta))
    };
    let rotation = (tensor(rotation_kernel(dist, (xi * xi + xj * xj).sqrt())) - wide_rotation
        + tensor(g.laplacian_minus_hessian) * (2.0 * c)
        + tensor(g.hessian_minus_laplacian_of_laplacian) * (c * c))
        / (4.0 * eta);
    PairMobility {
        translation: translation / eta,
        translation_from_torque: coupling((di * di + xj * xj).sqrt()),
        rotation_from_force: coupling((xi * xi + dj * dj).sqrt()),
        rotation,
    }
}

/// Radial derivatives of the Gaussian g_S = (2 pi S^2)^(-3/2) exp(-r^2 / (2 S^2)) and of
/// h = lap g_S = g (r^2/S^4 - 3/S^2), as [I, r_hat r_hat] coefficients.
struct GaussianTerms {
    /// g' = -(r / S^2) g.
    slope: f64,
    /// h' = g r (5/S^4 - r^2/S^6).
    laplacian_slope: f64,
    /// (I lap - grad grad) g = g (r^2/S^4 - 2/S^2) I - g (r^2/S^4) r_hat r_hat.
    laplacian_minus_hessian: [f64; 2],
    /// (grad grad - I lap) h = -(h'' + h'/r) I + (h'' - h'/r) r_hat r_hat, with
    /// h'' + h'/r = g (r^4/S^8 - 9 r^2/S^6 + 10/S^4), h'' - h'/r = g (r^4/S^8 - 7 r^2/S^6).
    hessian_minus_laplacian_of_laplacian: [f64; 2],
}

impl GaussianTerms {
    fn new(r: f64, s: f64) -> Self {
        let s2 = s * s;
        let g = (2.0 * PI * s2).powf(-1.5) * (-0.5 * r * r / s2).exp();
        let (q, q2) = (r * r / s2, (r * r / s2).powi(2));
        Self {
            slope: -r / s2 * g,
            laplacian_slope: g * r * (5.0 - q) / (s2 * s2),
            laplacian_minus_hessian: [g * (q - 2.0) / s2, -g * q / s2],
            hessian_minus_laplacian_of_laplacian: [
                -g * (q2 - 9.0 * q + 10.0) / (s2 * s2),
                g * (q2 - 7.0 * q) / (s2 * s2),
            ],
        }
    }
}

/// The near-field corrections of the fast split for one set of particle radii: the
/// cutoff of every pair of distinct radii, and the correction blocks of the last
/// positions, each summed over the pair's periodic images within the cutoff. The blocks
/// of a pair whose two particles did not move are kept (`KeptPairBlocks`).
#[derive(Debug, Clone, Default)]
pub struct Corrections {
    blocks: KeptPairBlocks<PairMobility>,
}

impl Corrections {
    /// Cutoffs for particles of these radii; nothing kept yet.
    pub fn new(plan: &FastPlan, radii: &[f64]) -> Self {
        Self {
            blocks: KeptPairBlocks::new(PairCutoffs::new(plan, radii)),
        }
    }

    /// Cutoff of the pair of particles i and j.
    pub fn cutoff(&self, i: usize, j: usize) -> f64 {
        self.blocks.cutoffs.of(i, j)
    }

    /// The blocks of every pair (i, j) and periodic image within the pair's cutoff, self
    /// terms included, for `positions` (physical axes, may be unwrapped) of particles of
    /// the radii these corrections were made for, in a box of physical edges `lengths`.
    pub fn update(
        &mut self,
        plan: &FastPlan,
        eta: f64,
        lengths: [f64; 3],
        positions: &[Vec3],
        radii: &[f64],
    ) {
        self.blocks
            .rebuild(lengths, positions, |i, j, separation, cutoff, out| {
                let block = image_sum(plan, eta, lengths, separation, cutoff, radii[i], radii[j]);
                if let Some(block) = block {
                    out.push((j, block));
                }
            });
    }

    /// Add the corrections of the last `update` for these forces and torques to the
    /// grid's motion, each receiver's partners summed in increasing index.
    pub fn apply(&self, forces: &[Vec3], torques: &[Vec3], motion: &mut Motion) {
        self.blocks
            .receivers
            .par_iter()
            .zip(motion.velocities.par_iter_mut())
            .zip(motion.angular_velocities.par_iter_mut())
            .for_each(|((entries, v), w)| {
                for (j, m) in entries {
                    *v += m.translation * forces[*j] + m.translation_from_torque * torques[*j];
                    *w += m.rotation_from_force * forces[*j] + m.rotation * torques[*j];
                }
            });
    }

    /// Receiver `i`'s correction alone from the last `update`, for these forces and
    /// torques: the held particles' motion before their own loads are known (`Fcm`'s
    /// held block).
    pub fn receiver(&self, i: usize, forces: &[Vec3], torques: &[Vec3]) -> (Vec3, Vec3) {
        let (mut v, mut w) = (Vec3::zeros(), Vec3::zeros());
        for (j, m) in &self.blocks.receivers[i] {
            v += m.translation * forces[*j] + m.translation_from_torque * torques[*j];
            w += m.rotation_from_force * forces[*j] + m.rotation * torques[*j];
        }
        (v, w)
    }

    /// `update` for `loads`, then `apply` of their forces and torques. The partners j of
    /// each i come from a cell list as wide as the largest cutoff (so the cost is linear
    /// in the particle count).
    pub fn add(
        &mut self,
        plan: &FastPlan,
        eta: f64,
        lengths: [f64; 3],
        loads: &Loads<'_>,
        motion: &mut Motion,
    ) {
        self.update(plan, eta, lengths, loads.positions, loads.radii);
        self.apply(loads.forces, loads.torques, motion);
    }
}

/// Per receiving particle, the correction blocks of its partners within each pair's
/// cutoff, in increasing partner index. The blocks of a pair whose two particles are
/// where they were at the last rebuild (bit for bit: held pillars) are kept, in the same
/// order, so they are always those of a fresh rebuild.
#[derive(Debug, Clone)]
pub(super) struct KeptPairBlocks<B> {
    pub cutoffs: PairCutoffs,
    /// Positions of the last rebuild (unwrapped, as given).
    positions: Vec<Vec3>,
    /// Per particle, whether it is where it was at the last rebuild.
    pub still: Vec<bool>,
    /// Per receiver i, (source j, block) in increasing j.
    pub receivers: Vec<Vec<(usize, B)>>,
}

impl<B> Default for KeptPairBlocks<B> {
    fn default() -> Self {
        Self::new(PairCutoffs::default())
    }
}

impl<B> KeptPairBlocks<B> {
    /// No blocks yet, for pairs with these cutoffs.
    pub fn new(cutoffs: PairCutoffs) -> Self {
        Self {
            cutoffs,
            positions: Vec::new(),
            still: Vec::new(),
            receivers: Vec::new(),
        }
    }

    /// Keep nothing at the next rebuild (the cutoffs changed).
    pub fn forget(&mut self) {
        self.positions.clear();
    }
}

impl<B: Send> KeptPairBlocks<B> {
    /// The blocks of `positions` in a box of physical edges `lengths`:
    /// `pair(i, j, Y_i - Y_j, cutoff, out)` pushes pair (i, j)'s blocks (none when no
    /// image is within the cutoff) for every candidate j from a cell list as wide as the
    /// largest cutoff, except the pairs kept.
    pub fn rebuild<F>(&mut self, lengths: [f64; 3], positions: &[Vec3], pair: F)
    where
        F: Fn(usize, usize, Vec3, f64, &mut Vec<(usize, B)>) + Sync,
    {
        let cells = self.begin(lengths, positions);
        self.compute(&cells, positions, pair, false);
    }

    /// Each receiver's blocks of its candidate partners (only those j >= i with
    /// `upper_only`), kept for still pairs, computed by `pair` for the others.
    fn compute<F>(&mut self, cells: &CellList, positions: &[Vec3], pair: F, upper_only: bool)
    where
        F: Fn(usize, usize, Vec3, f64, &mut Vec<(usize, B)>) + Sync,
    {
        let (cutoffs, still) = (&self.cutoffs, &self.still);
        self.receivers.par_iter_mut().enumerate().for_each_init(
            Vec::new,
            |partners, (i, blocks)| {
                let first = if upper_only { i } else { 0 };
                if still[i] {
                    blocks.retain(|&(j, _)| j >= first && still[j]);
                } else {
                    blocks.clear();
                }
                let kept_blocks = blocks.len();
                cells.sorted_candidates(positions[i], partners);
                for &j in partners
                    .iter()
                    .filter(|&&j| j >= first && !(still[i] && still[j]))
                {
                    pair(i, j, positions[i] - positions[j], cutoffs.of(i, j), blocks);
                }
                // Kept and new pairs back in index order; a stable sort keeps each pair's
                // images in their order.
                if kept_blocks > 0 && kept_blocks < blocks.len() {
                    blocks.sort_by_key(|&(j, _)| j);
                }
            },
        );
    }
}

impl<B: Send + Sync> KeptPairBlocks<B> {
    /// `rebuild` for blocks with the symmetry B_ji(-r) = mirror(B_ij(r)) (the grand
    /// mobility's): only the partners j >= i are computed (or kept), and each receiver's
    /// partners j < i are mirrored from j's list, image by image, so a pair costs one
    /// evaluation instead of two. Kept blocks still give a fresh rebuild's result bit for
    /// bit.
    pub fn rebuild_mirrored<F, M>(
        &mut self,
        lengths: [f64; 3],
        positions: &[Vec3],
        pair: F,
        mirror: M,
    ) where
        F: Fn(usize, usize, Vec3, f64, &mut Vec<(usize, B)>) + Sync,
        M: Fn(&B) -> B + Sync,
    {
        let cells = self.begin(lengths, positions);
        self.compute(&cells, positions, pair, true);
        let upper = &self.receivers;
        let lower: Vec<Vec<(usize, B)>> = (0..positions.len())
            .into_par_iter()
            .map_init(Vec::new, |partners, i| {
                cells.sorted_candidates(positions[i], partners);
                let mut mirrored = Vec::new();
                for &j in partners.iter().filter(|&&j| j < i) {
                    let list = &upper[j];
                    let start = list.partition_point(|&(k, _)| k < i);
                    mirrored.extend(
                        list[start..]
                            .iter()
                            .take_while(|&&(k, _)| k == i)
                            .map(|(_, block)| (j, mirror(block))),
                    );
                }
                mirrored
            })
            .collect();
        for (blocks, mut mirrored) in self.receivers.iter_mut().zip(lower) {
            mirrored.append(blocks);
            *blocks = mirrored;
        }
    }
}

impl<B> KeptPairBlocks<B> {
    /// Mark the particles that did not move since the last rebuild, remember these
    /// positions, size the receivers, and list the candidate pairs.
    fn begin(&mut self, lengths: [f64; 3], positions: &[Vec3]) -> CellList {
        let kept = self.positions.len() == positions.len();
        self.still.clear();
        self.still
            .extend((0..positions.len()).map(|i| kept && self.positions[i] == positions[i]));
        self.positions.clear();
        self.positions.extend_from_slice(positions);
        self.receivers.resize_with(positions.len(), Vec::new);
        CellList::of(positions, self.cutoffs.widest, Some(lengths))
    }
}

/// Call `image` with every periodic image r = separation + n L of a pair closer than
/// `cutoff`, in a fixed order.
pub(super) fn for_each_image(
    separation: Vec3,
    cutoff: f64,
    lengths: [f64; 3],
    mut image: impl FnMut(Vec3),
) {
    let mut nearest = separation;
    for d in 0..3 {
        nearest[d] -= lengths[d] * (nearest[d] / lengths[d]).round();
    }
    // Images n with |nearest + n L| < cutoff; |nearest_d| <= L_d / 2.
    let reach = [0, 1, 2].map(|d| (cutoff / lengths[d] + 0.5).ceil() as i64);
    for nx in -reach[0]..=reach[0] {
        for ny in -reach[1]..=reach[1] {
            for nz in -reach[2]..=reach[2] {
                let n = [nx, ny, nz];
                let r = nearest + Vec3::from_fn(|d, _| n[d] as f64 * lengths[d]);
                if r.norm() < cutoff {
                    image(r);
                }
            }
        }
    }
}

/// `FastPlan::cutoff` (a search of the closed form) of every pair of distinct radii,
/// found once per set of radii.
#[derive(Debug, Clone, Default)]
pub(super) struct PairCutoffs {
    radii: Vec<f64>,
    /// Per particle, its index into the distinct radii.
    kind: Vec<usize>,
    kinds: usize,
    /// Cutoff of each pair of distinct radii, kinds x kinds.
    table: Vec<f64>,
    /// The largest cutoff (a cell list's reach).
    pub widest: f64,
}

impl PairCutoffs {
    /// The cutoffs of particles of these radii.
    pub fn new(plan: &FastPlan, radii: &[f64]) -> Self {
        let distinct: Vec<f64> = Population::of(radii).radii().collect();
        let kind = radii
            .iter()
            .map(|&a| {
                distinct
                    .iter()
                    .position(|&d| d == a)
                    .expect("every radius is among the distinct ones")
            })
            .collect();
        let kinds = distinct.len();
        let mut table = vec![0.0; kinds * kinds];
        for p in 0..kinds {
            for q in p..kinds {
                let cutoff = plan.cutoff(distinct[p], distinct[q]);
                table[p * kinds + q] = cutoff;
                table[q * kinds + p] = cutoff;
            }
        }
        Self {
            radii: radii.to_vec(),
            kind,
            kinds,
            widest: table.iter().copied().fold(0.0, f64::max),
            table,
        }
    }

    /// Find them again if the radii are not those they were found for; whether they were.
    pub fn update(&mut self, plan: &FastPlan, radii: &[f64]) -> bool {
        let changed = self.radii != radii;
        if changed {
            *self = Self::new(plan, radii);
        }
        changed
    }

    /// Cutoff of the pair of particles i and j.
    pub fn of(&self, i: usize, j: usize) -> f64 {
        self.table[self.kind[i] * self.kinds + self.kind[j]]
    }
}

/// The correction blocks of a pair at `separation` summed over every periodic image
/// closer than `cutoff`, or None when no image is.
fn image_sum(
    plan: &FastPlan,
    eta: f64,
    lengths: [f64; 3],
    separation: Vec3,
    cutoff: f64,
    a_i: f64,
    a_j: f64,
) -> Option<PairMobility> {
    let mut sum: Option<PairMobility> = None;
    for_each_image(separation, cutoff, lengths, |r| {
        let m = pair_correction(plan, r, a_i, a_j, eta);
        match &mut sum {
            None => sum = Some(m),
            Some(total) => {
                total.translation += m.translation;
                total.translation_from_torque += m.translation_from_torque;
                total.rotation_from_force += m.rotation_from_force;
                total.rotation += m.rotation;
            }
        }
    });
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The resolution model: (1 + pi^2 x^2 / 2)^2 exp(-pi^2 x^2) at the returned x is
    /// the accuracy, and a tighter accuracy needs a finer grid.
    #[test]
    fn grid_resolution_solves_the_error_model() {
        for eps in [1e-4, 1e-6, 1e-8] {
            let x = grid_resolution(eps);
            let p = PI * PI * x * x;
            let model = (1.0 + 0.5 * p).powi(2) * (-p).exp();
            assert!((model / eps - 1.0).abs() < 1e-9, "{eps}: {model}");
        }
        assert!(grid_resolution(1e-8) > grid_resolution(1e-6));
    }

    /// With Sigma = sigma_D (c = 0) for equal radii the translation correction at r = 0 is
    /// T(s) - T(S) with S = s, i.e. zero. Beyond the cutoff every block stays below the
    /// accuracy relative to its scale (self-mobilities of the smaller particle, the pair's
    /// far-field coupling 1/(8 pi eta r^2)), while just inside it one block does not; the
    /// couplings set the cutoff, which for the smallest pair is wider than where the
    /// Gaussian of width S alone falls to the accuracy.
    #[test]
    fn correction_vanishes_for_equal_widths_and_beyond_the_cutoff() {
        let settings = FcmSettings {
            fast_sigma: Some(1.2),
            ..FcmSettings::default()
        };
        let plan = FastPlan::new(&settings, [40.0; 3], &[1.0]).expect("plan");
        let same = FastPlan {
            laplacian: 0.0,
            sigma: sigma_monopole(1.0),
            ..plan.clone()
        };
        let m = pair_correction(&same, Vec3::zeros(), 1.0, 1.0, 1.0);
        assert!(m.translation.norm() < 1e-15);
        let eta = 0.7;
        let scaled = |r: Vec3, a_i: f64, a_j: f64| {
            let m = pair_correction(&plan, r, a_i, a_j, eta);
            let a = a_i.min(a_j);
            let d2 = r.norm_squared();
            [
                m.translation.norm() * 6.0 * PI * eta * a,
                m.translation_from_torque.norm() * 8.0 * PI * eta * d2,
                m.rotation_from_force.norm() * 8.0 * PI * eta * d2,
                m.rotation.norm() * 8.0 * PI * eta * a.powi(3),
            ]
        };
        for (a_i, a_j) in [(1.0, 1.0), (1.0, 5.84), (5.84, 5.84), (2.5, 1.6)] {
            let cutoff = plan.cutoff(a_i, a_j);
            let width = (plan.wide_sigma(a_i).powi(2) + plan.wide_sigma(a_j).powi(2)).sqrt();
            let gaussian_only = (2.0 * (1.0 / plan.accuracy).ln()).sqrt() * width;
            if a_i == a_j && a_i == 1.0 {
                assert!(cutoff > gaussian_only, "{cutoff} vs {gaussian_only}");
            }
            let direction = Vec3::new(0.3, -0.5, 0.8).normalize();
            for stretch in [1.0, 1.01, 1.1, 1.3, 2.0] {
                let blocks = scaled(direction * cutoff * stretch, a_i, a_j);
                assert!(
                    blocks.iter().all(|&b| b <= plan.accuracy),
                    "{a_i} {a_j} at {stretch} cutoffs: {blocks:?}"
                );
            }
            let inside = scaled(direction * cutoff * 0.99, a_i, a_j);
            assert!(
                inside.iter().any(|&b| b > plan.accuracy),
                "{a_i} {a_j}: {inside:?}"
            );
        }
    }

    /// The cell-listed corrections equal an all-pairs sum over every image within the
    /// cutoff on a random dense mix of beads and pillar-sized particles, unwrapped, in a
    /// box whose short axis holds a single cell (several images of one pair); blocks kept
    /// for pairs that did not move change nothing.
    #[test]
    fn cell_listed_corrections_equal_the_all_pairs_sum() {
        let mut state: u64 = 0x853c_49e6_748f_ea9b;
        let mut uniform = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let lengths = [60.0, 45.0, 12.0];
        let count = 300;
        let positions: Vec<Vec3> = (0..count)
            .map(|_| Vec3::from_fn(|d, _| (uniform() * 3.0 - 1.0) * lengths[d]))
            .collect();
        let radii: Vec<f64> = (0..count)
            .map(|p| if p % 50 == 0 { 5.84 } else { 1.0 })
            .collect();
        let plan = FastPlan::new(&FcmSettings::default(), lengths, &radii).expect("plan");
        let forces: Vec<Vec3> = (0..count)
            .map(|_| Vec3::from_fn(|_, _| uniform() - 0.5))
            .collect();
        let torques: Vec<Vec3> = (0..count)
            .map(|_| Vec3::from_fn(|_, _| uniform() - 0.5))
            .collect();
        let loads = Loads {
            positions: &positions,
            radii: &radii,
            forces: &forces,
            torques: &torques,
        };
        let mut corrections = Corrections::new(&plan, &radii);
        let mut motion = Motion::zeros(count);
        corrections.add(&plan, 1.0, lengths, &loads, &mut motion);
        let mut pairs = 0;
        for i in 0..count {
            let (mut v, mut w) = (Vec3::zeros(), Vec3::zeros());
            for j in 0..count {
                let cutoff = corrections.cutoff(i, j);
                assert_eq!(cutoff, plan.cutoff(radii[i], radii[j]));
                for image in (-3..=3)
                    .flat_map(|x| (-3..=3).flat_map(move |y| (-5..=5).map(move |z| [x, y, z])))
                {
                    let r = positions[i] - positions[j]
                        + Vec3::from_fn(|d, _| {
                            (image[d] as f64
                                - ((positions[i] - positions[j])[d] / lengths[d]).round())
                                * lengths[d]
                        });
                    if r.norm() < cutoff {
                        pairs += usize::from(i != j);
                        let m = pair_correction(&plan, r, radii[i], radii[j], 1.0);
                        v += m.translation * forces[j] + m.translation_from_torque * torques[j];
                        w += m.rotation_from_force * forces[j] + m.rotation * torques[j];
                    }
                }
            }
            let scale = v.norm().max(w.norm());
            assert!(
                (motion.velocities[i] - v).norm() <= 1e-12 * scale,
                "{i}: {} vs {v}",
                motion.velocities[i]
            );
            assert!(
                (motion.angular_velocities[i] - w).norm() <= 1e-12 * scale,
                "{i}"
            );
        }
        assert!(pairs > 10 * count, "only {pairs} pairs within the cutoff");
        // Move the beads and keep the pillar-sized particles where they were: the blocks
        // kept for still pairs give exactly what fresh corrections give.
        let moved: Vec<Vec3> = positions
            .iter()
            .zip(&radii)
            .map(|(&p, &a)| {
                if a == 1.0 {
                    p + Vec3::new(0.3, -0.2, 0.1)
                } else {
                    p
                }
            })
            .collect();
        let loads = Loads {
            positions: &moved,
            ..loads
        };
        let mut kept = Motion::zeros(count);
        corrections.add(&plan, 1.0, lengths, &loads, &mut kept);
        let mut fresh = Motion::zeros(count);
        Corrections::new(&plan, &radii).add(&plan, 1.0, lengths, &loads, &mut fresh);
        assert_eq!(kept.velocities, fresh.velocities);
        assert_eq!(kept.angular_velocities, fresh.angular_velocities);
        assert_ne!(kept.velocities, motion.velocities);
    }
}
