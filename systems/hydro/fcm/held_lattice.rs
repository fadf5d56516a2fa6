//! Held particles on a lattice (docs/fcm.md section 2, "Held pillars on a lattice"). When
//! the held particles, all of one radius, fill every cell of a lattice whose periods
//! divide the periodic box, the held block G_hh is block circulant: the block from one
//! held particle to another depends only on their cell offset, because the Fourier-space
//! spreading and reading are exact under translation and the fast split's corrections
//! are functions of the nearest-image separation. The block is then known from the unit
//! solves of one particle (6, or 11 when rigid, instead of 6H or 11H), and it is
//! inverted by a discrete Fourier transform over the lattice cells: one small inverse
//! per lattice wave vector, G_hh^{-1} applied in O(H log H) per held solve instead of
//! the dense O(H^2), and O(H) memory instead of O(H^2).

use crate::Vec3;
use nalgebra::{DMatrix, DVector};
use rustfft::num_complex::Complex64;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

/// How far from a lattice site a position may be, relative to the box edge, and still be
/// on it: round-off of positions computed as multiples of the lattice period.
const ON_SITE: f64 = 1e-12;

/// A lattice of cells filled by the held particles, one particle per cell.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Lattice {
    /// Cells along each box axis (1 along an axis where every particle has the same
    /// coordinate).
    pub counts: [usize; 3],
    /// The cell coordinates of each particle along each axis, offsets from particle 0's.
    coordinates: Vec<[usize; 3]>,
}

impl Lattice {
    /// The lattice that `positions` fill in a box of edges `lengths`, with particle 0 in
    /// cell 0; None unless every cell of a lattice whose periods divide the box edges
    /// holds exactly one particle (to `ON_SITE`), and there are at least two.
    pub fn detect(positions: &[Vec3], lengths: [f64; 3]) -> Option<Self> {
        let origin = *positions.first()?;
        if positions.len() < 2 {
            return None;
        }
        let mut counts = [1usize; 3];
        let mut coordinates = vec![[0usize; 3]; positions.len()];
        for d in 0..3 {
            let length = lengths[d];
            let tolerance = ON_SITE * length;
            // Offsets from particle 0, wrapped into [-tolerance, length - tolerance).
            let offsets: Vec<f64> = positions
                .iter()
                .map(|p| {
                    let offset = (p[d] - origin[d]).rem_euclid(length);
                    if offset >= length - tolerance {
                        offset - length
                    } else {
                        offset
                    }
                })
                .collect();
            let period = offsets
                .iter()
                .copied()
                .filter(|&o| o > tolerance)
                .fold(f64::INFINITY, f64::min);
            if !period.is_finite() {
                continue;
            }
            let cells = (length / period).round();
            if !(2.0..=positions.len() as f64).contains(&cells) {
                return None;
            }
            let period = length / cells;
            for (coordinate, offset) in coordinates.iter_mut().zip(&offsets) {
                let site = (offset / period).round();
                if (offset - site * period).abs() > tolerance {
                    return None;
                }
                coordinate[d] = site as usize % cells as usize;
            }
            counts[d] = cells as usize;
        }
        if counts.iter().product::<usize>() != positions.len() {
            return None;
        }
        let lattice = Self {
            counts,
            coordinates,
        };
        let mut seen = vec![false; positions.len()];
        for h in 0..lattice.len() {
            if std::mem::replace(&mut seen[lattice.cell(h)], true) {
                return None;
            }
        }
        Some(lattice)
    }

    /// The same lattice with its axes permuted: axis d of the result is axis
    /// `permute([0, 1, 2])[d]` of this one.
    pub fn permuted(&self, permute: impl Fn([usize; 3]) -> [usize; 3]) -> Self {
        Self {
            counts: permute(self.counts),
            coordinates: self.coordinates.iter().map(|&c| permute(c)).collect(),
        }
    }

    /// Number of cells (and of particles).
    pub fn len(&self) -> usize {
        self.coordinates.len()
    }

    /// The flat cell (row-major over `counts`) of particle `h`, as an offset from
    /// particle 0's.
    pub fn cell(&self, h: usize) -> usize {
        let [c0, c1, c2] = self.coordinates[h];
        let [_, n1, n2] = self.counts;
        (c0 * n1 + c1) * n2 + c2
    }
}

/// The 3-D discrete Fourier transform over the lattice cells, in place on one channel
/// (row-major over the counts), unnormalized.
#[derive(Clone)]
pub(super) struct LatticeFft {
    counts: [usize; 3],
    forward: [Arc<dyn Fft<f64>>; 3],
    inverse: [Arc<dyn Fft<f64>>; 3],
}

impl LatticeFft {
    pub fn new(counts: [usize; 3]) -> Self {
        let mut planner = FftPlanner::new();
        Self {
            counts,
            forward: counts.map(|n| planner.plan_fft_forward(n)),
            inverse: counts.map(|n| planner.plan_fft_inverse(n)),
        }
    }

    /// Transform `data` in place: forward (exp(-2 pi i k.c / n)) or inverse (exp(+...)).
    pub fn run(&self, data: &mut [Complex64], inverse: bool) {
        let [n0, n1, n2] = self.counts;
        let strides = [n1 * n2, n2, 1];
        let plans = if inverse {
            &self.inverse
        } else {
            &self.forward
        };
        let mut line = Vec::new();
        for d in 0..3 {
            let n = self.counts[d];
            if n == 1 {
                continue;
            }
            let stride = strides[d];
            // Every line along d starts at a cell whose coordinate d is 0.
            for start in (0..n0 * n1 * n2).filter(|s| (s / stride) % n == 0) {
                line.clear();
                line.extend((0..n).map(|i| data[start + i * stride]));
                plans[d].process(&mut line);
                for (i, value) in line.iter().enumerate() {
                    data[start + i * stride] = *value;
                }
            }
        }
    }
}

/// G_hh^{-1} of held particles on a lattice, as the inverse of each lattice wave
/// vector's block of G_hh's Fourier transform.
#[derive(Clone)]
pub(super) struct CirculantInverse {
    lattice: Lattice,
    fft: LatticeFft,
    /// Unknowns per particle.
    per: usize,
    /// For each lattice wave vector (flat, row-major), the inverse of
    /// sum_D B(D) exp(-2 pi i k.D / n), with B(D) the block from a particle to the one
    /// D cells on.
    spectrum: Vec<DMatrix<Complex64>>,
}

impl std::fmt::Debug for CirculantInverse {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CirculantInverse")
            .field("lattice", &self.lattice)
            .field("per", &self.per)
            .finish_non_exhaustive()
    }
}

impl CirculantInverse {
    /// Invert the block-circulant G_hh whose block from particle 0 to the particle in
    /// cell D is `kernel[D]` (per x per: rows the receiver's motion, columns particle 0's
    /// unit loads). With `symmetric`, each wave vector's block is replaced by its
    /// Hermitian part (the kernel's symmetrization, as the dense block is symmetrized)
    /// and must be positive definite; otherwise it must be invertible. None when not.
    pub fn new(lattice: Lattice, kernel: &[DMatrix<f64>], symmetric: bool) -> Option<Self> {
        let cells = lattice.len();
        let per = kernel.first()?.nrows();
        let fft = LatticeFft::new(lattice.counts);
        let mut spectrum = vec![DMatrix::<Complex64>::zeros(per, per); cells];
        let mut channel = vec![Complex64::default(); cells];
        for r in 0..per {
            for c in 0..per {
                for (value, block) in channel.iter_mut().zip(kernel) {
                    *value = Complex64::new(block[(r, c)], 0.0);
                }
                fft.run(&mut channel, false);
                for (block, value) in spectrum.iter_mut().zip(&channel) {
                    block[(r, c)] = *value;
                }
            }
        }
        for block in &mut spectrum {
            let inverse = if symmetric {
                let hermitian = (&*block + block.adjoint()) * Complex64::new(0.5, 0.0);
                hermitian.cholesky()?.inverse()
            } else {
                block.clone().lu().try_inverse()?
            };
            if !inverse.iter().all(|x| x.re.is_finite() && x.im.is_finite()) {
                return None;
            }
            *block = inverse;
        }
        Some(Self {
            lattice,
            fft,
            per,
            spectrum,
        })
    }

    /// G_hh^{-1} `motion`, both laid out by `slot(h, c)`: the index of particle h's
    /// unknown c.
    pub fn apply(
        &self,
        motion: &DVector<f64>,
        slot: impl Fn(usize, usize) -> usize,
    ) -> DVector<f64> {
        let cells = self.lattice.len();
        let per = self.per;
        let mut channels = vec![Complex64::default(); per * cells];
        for h in 0..cells {
            let cell = self.lattice.cell(h);
            for c in 0..per {
                channels[c * cells + cell] = Complex64::new(motion[slot(h, c)], 0.0);
            }
        }
        for channel in channels.chunks_mut(cells) {
            self.fft.run(channel, false);
        }
        let mut products = vec![Complex64::default(); per * cells];
        for (k, block) in self.spectrum.iter().enumerate() {
            for r in 0..per {
                products[r * cells + k] = (0..per)
                    .map(|c| block[(r, c)] * channels[c * cells + k])
                    .sum();
            }
        }
        for channel in products.chunks_mut(cells) {
            self.fft.run(channel, true);
        }
        let scale = 1.0 / cells as f64;
        let mut loads = DVector::zeros(motion.len());
        for h in 0..cells {
            let cell = self.lattice.cell(h);
            for c in 0..per {
                loads[slot(h, c)] = products[c * cells + cell].re * scale;
            }
        }
        loads
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sites(counts: [usize; 3], period: [f64; 3], origin: Vec3) -> Vec<Vec3> {
        let mut positions = Vec::new();
        for i in 0..counts[0] {
            for j in 0..counts[1] {
                for k in 0..counts[2] {
                    positions.push(
                        origin
                            + Vec3::new(
                                i as f64 * period[0],
                                j as f64 * period[1],
                                k as f64 * period[2],
                            ),
                    );
                }
            }
        }
        positions
    }

    #[test]
    fn a_full_lattice_is_found_in_any_order_and_across_the_box_edge() {
        let lengths = [46.53, 31.02, 12.0];
        let mut positions = sites([3, 2, 1], [15.51, 15.51, 0.0], Vec3::new(40.0, 20.0, 6.0));
        positions.reverse();
        let lattice = Lattice::detect(&positions, lengths).expect("a 3 x 2 lattice");
        assert_eq!(lattice.counts, [3, 2, 1]);
        assert_eq!(lattice.cell(0), 0);
        let mut cells: Vec<usize> = (0..6).map(|h| lattice.cell(h)).collect();
        cells.sort_unstable();
        assert_eq!(cells, (0..6).collect::<Vec<_>>());
    }

    #[test]
    fn incomplete_or_displaced_lattices_are_not_lattices() {
        let lengths = [46.53, 46.53, 12.0];
        let full = sites([3, 3, 1], [15.51, 15.51, 0.0], Vec3::new(7.0, 7.0, 6.0));
        assert!(Lattice::detect(&full, lengths).is_some());
        assert!(
            Lattice::detect(&full[..8], lengths).is_none(),
            "one missing"
        );
        let mut displaced = full.clone();
        displaced[4].x += 1e-6;
        assert!(
            Lattice::detect(&displaced, lengths).is_none(),
            "one displaced"
        );
        let mut doubled = full.clone();
        doubled[8] = doubled[0];
        assert!(
            Lattice::detect(&doubled, lengths).is_none(),
            "two in one cell"
        );
        // Periods that do not divide the box.
        let off = sites([3, 3, 1], [15.0, 15.51, 0.0], Vec3::new(7.0, 7.0, 6.0));
        assert!(
            Lattice::detect(&off, lengths).is_none(),
            "period 15 in 46.53"
        );
        assert!(
            Lattice::detect(&full[..1], lengths).is_none(),
            "one particle"
        );
    }

    /// A random block-circulant matrix on a 3 x 2 x 2 lattice, dense and by its kernel:
    /// the circulant inverse applied equals the dense inverse applied, in a layout where
    /// the unknowns of one particle are not adjacent.
    #[test]
    fn the_circulant_inverse_is_the_dense_inverse() {
        let counts = [3, 2, 2];
        let lengths = [3.0, 2.0, 2.0];
        let positions = sites(counts, [1.0, 1.0, 1.0], Vec3::new(0.5, 0.25, 0.75));
        let lattice = Lattice::detect(&positions, lengths).expect("lattice");
        let cells = lattice.len();
        let per = 4;
        let slot = |h: usize, c: usize| c * cells + h;
        let mut seed = 12345u64;
        let mut random = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        // Kernel by cell offset; the zero offset dominant, so the matrix is invertible.
        let kernel: Vec<DMatrix<f64>> = (0..cells)
            .map(|d| {
                DMatrix::from_fn(per, per, |r, c| {
                    random() + if d == 0 && r == c { 20.0 } else { 0.0 }
                })
            })
            .collect();
        let coordinates = |cell: usize| [cell / 4, (cell / 2) % 2, cell % 2];
        let offset = |to: usize, from: usize| {
            let (a, b) = (
                coordinates(lattice.cell(to)),
                coordinates(lattice.cell(from)),
            );
            let d: [usize; 3] = std::array::from_fn(|i| (a[i] + counts[i] - b[i]) % counts[i]);
            (d[0] * counts[1] + d[1]) * counts[2] + d[2]
        };
        let n = per * cells;
        let mut dense = DMatrix::zeros(n, n);
        for g in 0..cells {
            for h in 0..cells {
                let block = &kernel[offset(g, h)];
                for r in 0..per {
                    for c in 0..per {
                        dense[(slot(g, r), slot(h, c))] = block[(r, c)];
                    }
                }
            }
        }
        let motion = DVector::from_fn(n, |_, _| random());
        let expected = dense.clone().lu().solve(&motion).expect("invertible");
        let inverse = CirculantInverse::new(lattice.clone(), &kernel, false).expect("inverts");
        let loads = inverse.apply(&motion, slot);
        assert!(
            (&loads - &expected).amax() < 1e-12 * expected.amax(),
            "circulant {loads} against dense {expected}"
        );
        // Symmetric: the Hermitian part's inverse is the symmetrized dense inverse.
        let symmetric = (&dense + dense.transpose()) * 0.5;
        let expected = symmetric.lu().solve(&motion).expect("invertible");
        let inverse = CirculantInverse::new(lattice, &kernel, true).expect("definite");
        let loads = inverse.apply(&motion, slot);
        assert!(
            (&loads - &expected).amax() < 1e-12 * expected.amax(),
            "symmetric circulant {loads} against dense {expected}"
        );
    }
}
