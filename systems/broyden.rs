//! Broyden's method for the multipliers (MODEL.md section 4; the seed's eq. 15 solved
//! quasi-Newton): "good" Broyden on the inverse Jacobian, H_{k+1} = H_k +
//! (s - H_k y)(s^T H_k)/(s^T H_k y), with H_0 = J_0^{-1} from a block-diagonal initial
//! Jacobian (one dense inverse per block: a worm, or worms in contact, whose unknowns
//! may lie in several index ranges) and the rank-one updates stored as vector pairs, so
//! applying H costs O(k n) beyond the blocks and is never formed densely.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use std::ops::Range;
use std::sync::Arc;

/// H_0 = J_0^{-1}, block diagonal.
enum InitialInverse {
    /// One inverse per block of indices (shared: it may be reused across steps).
    Blocks(InverseBlocks),
    /// A scaled identity.
    Scaled(f64),
}

/// One block of a block-diagonal J_0 or H_0: the unknowns it couples (index ranges,
/// taken in order) and its matrix over them.
pub type Block = (Vec<Range<usize>>, DMatrix<f64>);

/// Block-diagonal H_0: each block's index ranges and its inverse Jacobian.
pub type InverseBlocks = Arc<Vec<Block>>;

/// A block over one contiguous index range.
pub fn contiguous_block(range: Range<usize>, matrix: DMatrix<f64>) -> Block {
    (std::iter::once(range).collect(), matrix)
}

/// The number of unknowns that `ranges` cover.
pub fn covered(ranges: &[Range<usize>]) -> usize {
    ranges.iter().map(|r| r.len()).sum()
}

/// The inverse of one block of J_0, if it has one with finite entries.
pub fn invert_block(matrix: DMatrix<f64>) -> Option<DMatrix<f64>> {
    matrix
        .lu()
        .try_inverse()
        .filter(|inverse| inverse.iter().all(|x| x.is_finite()))
}

/// Invert each block of a block-diagonal J_0 (the blocks side by side).
pub fn invert_blocks(blocks: Vec<Block>) -> Result<InverseBlocks, SingularJacobian> {
    blocks
        .into_par_iter()
        .enumerate()
        .map(|(block, (range, matrix))| {
            invert_block(matrix)
                .map(|inverse| (range, inverse))
                .ok_or(SingularJacobian { block })
        })
        .collect::<Result<Vec<_>, _>>()
        .map(Arc::new)
}

/// The Broyden state of one step.
pub struct Broyden {
    initial: InitialInverse,
    /// Rank-one updates: H = H_0 + sum_k u_k w_k^T.
    updates: Vec<(DVector<f64>, DVector<f64>)>,
}

/// A block of the initial Jacobian was singular.
#[derive(Debug, Clone, PartialEq)]
pub struct SingularJacobian {
    /// The block (worm) whose Jacobian failed.
    pub block: usize,
}

impl Broyden {
    /// Start from a block-diagonal J_0 given as (index ranges, block).
    pub fn from_blocks(blocks: Vec<Block>) -> Result<Self, SingularJacobian> {
        Ok(Self::from_inverses(invert_blocks(blocks)?))
    }

    /// Start from H_0 given as inverted blocks.
    pub fn from_inverses(inverses: InverseBlocks) -> Self {
        Self {
            initial: InitialInverse::Blocks(inverses),
            updates: Vec::new(),
        }
    }

    /// Start from J_0 = `scale` I.
    pub fn scaled_identity(scale: f64) -> Self {
        Self {
            initial: InitialInverse::Scaled(1.0 / scale),
            updates: Vec::new(),
        }
    }

    fn apply_initial(&self, v: &DVector<f64>, transpose: bool) -> DVector<f64> {
        match &self.initial {
            InitialInverse::Scaled(inverse) => v * *inverse,
            InitialInverse::Blocks(inverses) => {
                let mut out = v.clone();
                for (ranges, inverse) in inverses.iter() {
                    let block = DVector::from_iterator(
                        covered(ranges),
                        ranges
                            .iter()
                            .flat_map(|r| v.as_slice()[r.clone()].iter().copied()),
                    );
                    let mut target = DVector::zeros(block.len());
                    if transpose {
                        target.gemv_tr(1.0, inverse, &block, 0.0);
                    } else {
                        target.gemv(1.0, inverse, &block, 0.0);
                    }
                    let mut values = target.iter();
                    for range in ranges {
                        for (o, t) in out.as_mut_slice()[range.clone()]
                            .iter_mut()
                            .zip(&mut values)
                        {
                            *o = *t;
                        }
                    }
                }
                out
            }
        }
    }

    /// H v.
    pub fn apply(&self, v: &DVector<f64>) -> DVector<f64> {
        let mut out = self.apply_initial(v, false);
        for (u, w) in &self.updates {
            out.axpy(w.dot(v), u, 1.0);
        }
        out
    }

    /// H^T v.
    fn apply_transpose(&self, v: &DVector<f64>) -> DVector<f64> {
        let mut out = self.apply_initial(v, true);
        for (u, w) in &self.updates {
            out.axpy(u.dot(v), w, 1.0);
        }
        out
    }

    /// The quasi-Newton step -H g.
    pub fn step(&self, residual: &DVector<f64>) -> DVector<f64> {
        -self.apply(residual)
    }

    /// Update H with the secant pair: step `s` taken, residual change `y`.
    /// Skips the update when s^T H y vanishes (it would divide by zero).
    pub fn update(&mut self, s: &DVector<f64>, y: &DVector<f64>) {
        let hy = self.apply(y);
        let denominator = s.dot(&hy);
        if denominator.abs() <= f64::EPSILON * s.norm() * hy.norm() {
            return;
        }
        let u = (s - &hy) / denominator;
        let w = self.apply_transpose(s);
        self.updates.push((u, w));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a linear problem g = A x - b, Broyden from a rough J_0 converges.
    #[test]
    fn solves_a_linear_system_from_a_rough_start() {
        let a = DMatrix::from_row_slice(3, 3, &[4.0, 1.0, 0.0, 1.0, 3.0, 0.5, 0.0, 0.5, 2.0]);
        let b = DVector::from_column_slice(&[1.0, -2.0, 0.5]);
        let mut broyden = Broyden::scaled_identity(3.0);
        let mut x = DVector::zeros(3);
        let mut g = &a * &x - &b;
        for _ in 0..20 {
            if g.norm() < 1e-12 {
                break;
            }
            let s = broyden.step(&g);
            x += &s;
            let g_new = &a * &x - &b;
            broyden.update(&s, &(&g_new - &g));
            g = g_new;
        }
        assert!(g.norm() < 1e-12, "residual {}", g.norm());
    }

    /// A block over two index ranges (unknowns 0-1 and 3) acts as the inverse of the
    /// assembled block-diagonal J_0, with the unknown between them in a block of its own.
    #[test]
    fn a_block_over_several_ranges_is_the_assembled_inverse() {
        let coupled = DMatrix::from_row_slice(3, 3, &[4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0]);
        let alone = DMatrix::from_element(1, 1, 5.0);
        let broyden = Broyden::from_blocks(vec![
            (vec![0..2, 3..4], coupled.clone()),
            contiguous_block(2..3, alone),
        ])
        .expect("invertible");
        let mut assembled = DMatrix::zeros(4, 4);
        let order = [0, 1, 3];
        for (i, &p) in order.iter().enumerate() {
            for (j, &q) in order.iter().enumerate() {
                assembled[(p, q)] = coupled[(i, j)];
            }
        }
        assembled[(2, 2)] = 5.0;
        let v = DVector::from_column_slice(&[1.0, -2.0, 0.5, 3.0]);
        let expected = assembled.clone().try_inverse().expect("invertible") * &v;
        assert!((broyden.apply(&v) - &expected).amax() < 1e-14);
        let expected_transpose = assembled.try_inverse().expect("invertible").transpose() * &v;
        assert!((broyden.apply_transpose(&v) - expected_transpose).amax() < 1e-14);
    }
}
