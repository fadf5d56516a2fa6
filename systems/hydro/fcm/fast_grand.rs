//! The fast split's pair corrections with stresslets (docs/fcm.md section 7, "Stresslets
//! in the fast split"): every block of the grand mobility, force and dipole sources to
//! velocity and gradient moments, as the exact FCM block minus the coarse grid's block,
//! for every pair and periodic image within the cutoff and for every self term. The grid
//! sees each block family through (1 - c lap)^2 G_S of the wide widths S, whose potential
//! is (1 - c lap)^2 chi_S = chi_S - 2c Phi_S - c^2 g_S (lap chi = Phi, lap Phi = -g), so
//! every correction is `fcm_grand_pair::grand_block` of chi_s - chi_S + 2c Phi_S + c^2 g_S
//! with s the family's exact width. The blocks of one set of positions are computed once
//! and applied to the force-torque solve and to every stresslet iteration.

use super::fast::{FastPlan, KeptPairBlocks, for_each_image};
use super::grid::AxisOrder;
use super::spread::{Moments, Source};
use crate::Vec3;
use crate::systems::hydro::fcm_grand_pair::{
    FamilyPotentials, GrandBlock, GrandVector, Radial, family_widths, fcm_widths, gaussian,
    gaussian_potential, grand_block, stokeslet_potential,
};
use rayon::prelude::*;

/// Exact FCM grand block minus the fast grid's, for receiver i of radius `a_i` at
/// separation `r = Y_i - Y_j` from source j (r = 0 with i = j is the self term).
pub fn grand_correction(plan: &FastPlan, r: Vec3, a_i: f64, a_j: f64, eta: f64) -> GrandBlock {
    let c = plan.laplacian;
    let dist = r.norm();
    let exact = family_widths(fcm_widths(a_i), fcm_widths(a_j));
    let wide = family_widths(plan.envelope_widths(a_i), plan.envelope_widths(a_j));
    let potentials: FamilyPotentials = [0, 1, 2, 3].map(|f| {
        let (s, w) = (exact[f], wide[f]);
        let (chi, chi_wide) = (stokeslet_potential(dist, s), stokeslet_potential(dist, w));
        let (phi_wide, g_wide) = (gaussian_potential(dist, w), gaussian(dist, w));
        let mut out: Radial = [0.0; 5];
        for k in 0..5 {
            out[k] = chi[k] - chi_wide[k] + 2.0 * c * phi_wide[k] + c * c * g_wide[k];
        }
        out
    });
    grand_block(r, &potentials, eta)
}

/// The corrections of one set of positions: for each receiver, its sources and blocks.
#[derive(Debug, Clone, Default)]
pub struct GrandCorrections {
    /// One block per pair and periodic image within the cutoff, kept for pairs that did
    /// not move.
    blocks: KeptPairBlocks<GrandBlock>,
    sources: Vec<GrandVector>,
}

impl GrandCorrections {
    /// Compute the blocks of every pair (i, j) and image within the pair's cutoff, self
    /// terms included, for `positions` (physical axes, may be unwrapped) in a periodic box
    /// of physical edges `lengths` (see `KeptPairBlocks`).
    pub fn rebuild(
        &mut self,
        plan: &FastPlan,
        eta: f64,
        lengths: [f64; 3],
        positions: &[Vec3],
        radii: &[f64],
    ) {
        if self.blocks.cutoffs.update(plan, radii) {
            self.blocks.forget();
        }
        // Pair (j, i) at -r is the transpose of (i, j) at r.
        self.blocks.rebuild_mirrored(
            lengths,
            positions,
            |i, j, separation, cutoff, out| {
                for_each_image(separation, cutoff, lengths, |r| {
                    out.push((j, grand_correction(plan, r, radii[i], radii[j], eta)));
                });
            },
            |block| block.transpose(),
        );
    }

    /// Add the corrections for `sources` (storage axes of `order`) to `moments` (physical
    /// axes).
    pub(super) fn add(&mut self, sources: &[Source], order: AxisOrder, moments: &mut [Moments]) {
        self.add_rows(sources, order, moments, 0);
    }

    /// Add the corrections for `sources` to the moments of receivers `first..` only, in
    /// `moments` (one per receiver from `first` on).
    pub(super) fn add_rows(
        &mut self,
        sources: &[Source],
        order: AxisOrder,
        moments: &mut [Moments],
        first: usize,
    ) {
        self.sources.clear();
        self.sources
            .extend(sources.iter().map(|s| source_vector(s, order)));
        let vectors = &self.sources;
        moments
            .par_iter_mut()
            .zip(self.blocks.receivers[first..].par_iter())
            .for_each(|(m, blocks)| {
                let mut sum = GrandVector::zeros();
                for (j, block) in blocks {
                    sum += block * vectors[*j];
                }
                for a in 0..3 {
                    m.velocity[a] += sum[a];
                    for b in 0..3 {
                        m.gradient[a][b] += sum[3 + 3 * a + b];
                    }
                }
            });
    }
}

/// [F, G] in physical axes, in the grand blocks' layout.
fn source_vector(source: &Source, order: AxisOrder) -> GrandVector {
    let (force, dipole) = (
        order.to_physical(source.force),
        order.tensor_to_physical(source.dipole),
    );
    GrandVector::from_fn(|n, _| match n {
        0..=2 => force[n],
        _ => dipole[(n - 3) / 3][(n - 3) % 3],
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::systems::hydro::fcm::FcmSettings;

    /// The block of (j, i) at -r is the transpose of the block of (i, j) at r (the
    /// symmetry of the grand mobility), for equal and unequal radii.
    #[test]
    fn the_reverse_pair_block_is_the_transpose() {
        let plan = plan(true);
        for (r, a_i, a_j) in [
            (Vec3::new(1.3, -0.4, 0.7), 1.0, 1.0),
            (Vec3::new(4.1, 2.2, -0.9), 1.0, 5.84),
            (Vec3::new(-2.5, 0.3, 1.9), 1.6, 1.0),
        ] {
            let forward = grand_correction(&plan, r, a_i, a_j, 1.3);
            let reverse = grand_correction(&plan, -r, a_j, a_i, 1.3);
            let error = (reverse - forward.transpose()).amax();
            assert!(
                error <= 1e-13 * forward.amax(),
                "{r:?} {a_i} {a_j}: {error:e}"
            );
        }
    }

    /// Blocks kept for the pairs that did not move give the corrections of a fresh
    /// rebuild, bit for bit.
    #[test]
    fn kept_blocks_of_still_pairs_match_a_fresh_rebuild() {
        let plan = plan(true);
        let lengths = [40.0, 40.0, 24.0];
        let radii = [5.84, 5.84, 1.0, 1.0, 1.0];
        let mut positions = vec![
            Vec3::new(10.0, 10.0, 12.0),
            Vec3::new(24.0, 12.0, 12.0),
            Vec3::new(17.0, 18.0, 12.0),
            Vec3::new(19.2, 18.3, 12.1),
            Vec3::new(21.3, 19.0, 11.8),
        ];
        let order = AxisOrder::for_cells([40, 40, 24]);
        let sources: Vec<Source> = (0..radii.len())
            .map(|p| {
                let t = p as f64;
                let mut source = Source::force_torque([t.sin(), 0.3, -t.cos()], [0.1, t, -0.2]);
                source.dipole[0][1] += 0.05 * t;
                source.dipole[1][0] += 0.05 * t;
                source
            })
            .collect();
        let mut kept = GrandCorrections::default();
        kept.rebuild(&plan, 1.0, lengths, &positions, &radii);
        for (k, p) in positions.iter_mut().enumerate().skip(2) {
            p.x += 0.3 + 0.1 * k as f64;
            p.y -= 0.2;
        }
        kept.rebuild(&plan, 1.0, lengths, &positions, &radii);
        let still = &kept.blocks.still;
        assert!(still[..2].iter().all(|&s| s) && !still[2..].iter().any(|&s| s));
        let mut fresh = GrandCorrections::default();
        fresh.rebuild(&plan, 1.0, lengths, &positions, &radii);
        let mut a = vec![Moments::default(); radii.len()];
        let mut b = a.clone();
        kept.add(&sources, order, &mut a);
        fresh.add(&sources, order, &mut b);
        assert_eq!(a, b);
        assert!(a[0].velocity.iter().any(|v| *v != 0.0));
    }
    use crate::systems::hydro::fcm::fast::pair_correction;
    use crate::systems::hydro::fcm_grand_pair::physical_block;

    fn plan(stresslets: bool) -> FastPlan {
        let settings = FcmSettings {
            stresslets,
            fast_sigma: Some(1.5),
            ..FcmSettings::default()
        };
        FastPlan::new(&settings, [40.0, 40.0, 24.0], &[1.0]).expect("plan")
    }

    /// Without stresslets (one wide width per particle) the force and torque blocks are
    /// the fast split's own closed-form `pair_correction`.
    #[test]
    fn force_and_torque_blocks_are_the_fast_pair_correction() {
        let plan = plan(false);
        for (a_i, a_j) in [(1.0, 1.0), (1.0, 5.84), (5.84, 2.5)] {
            for r in [
                Vec3::zeros(),
                Vec3::new(0.4, -0.3, 0.2),
                Vec3::new(2.0, 1.0, -3.0),
                Vec3::new(-5.0, 7.0, 2.0),
            ] {
                let m = physical_block(&grand_correction(&plan, r, a_i, a_j, 1.3));
                let p = pair_correction(&plan, r, a_i, a_j, 1.3);
                let scale = p
                    .translation
                    .amax()
                    .max(1e-3 / (6.0 * std::f64::consts::PI));
                for (expected, row, col) in [
                    (p.translation, 0, 0),
                    (p.translation_from_torque, 0, 3),
                    (p.rotation_from_force, 3, 0),
                    (p.rotation, 3, 3),
                ] {
                    let got = m.fixed_view::<3, 3>(row, col).into_owned();
                    assert!(
                        (got - expected).amax() <= 1e-10 * scale,
                        "{a_i} {a_j} {r:?} ({row}, {col}): {got} vs {expected}"
                    );
                }
            }
        }
    }

    /// With the dipoles widened from sigma_X, every block (stresslet ones included) of the
    /// correction is below the accuracy at the pair's cutoff, relative to the block's
    /// isolated scale (1/(6 pi eta a) per a^k for k derivatives).
    #[test]
    fn every_block_vanishes_beyond_the_cutoff() {
        let plan = plan(true);
        for (a_i, a_j) in [(1.0, 1.0), (1.0, 5.84), (5.84, 5.84)] {
            let r = Vec3::new(0.3, -0.5, 0.8).normalize() * plan.cutoff(a_i, a_j);
            let m = physical_block(&grand_correction(&plan, r, a_i, a_j, 1.0));
            let a = a_i.min(a_j);
            let scale = |n: usize| if n < 3 { 1.0 } else { 1.0 / a };
            for row in 0..11 {
                for col in 0..11 {
                    let bound =
                        plan.accuracy * scale(row) * scale(col) / (6.0 * std::f64::consts::PI * a);
                    assert!(
                        m[(row, col)].abs() < bound,
                        "{a_i} {a_j} ({row}, {col}): {:e} vs {bound:e}",
                        m[(row, col)]
                    );
                }
            }
        }
    }
}
