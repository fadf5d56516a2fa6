//! Broyden's method for the multipliers (MODEL.md section 4; the seed's eq. 15 solved
//! quasi-Newton): "good" Broyden on the inverse Jacobian, H_{k+1} = H_k +
//! (s - H_k y)(s^T H_k)/(s^T H_k y), with H_0 = J_0^{-1} from a block-diagonal initial
//! Jacobian (one dense block per worm, or per cluster of worms in contact, whose
//! unknowns may lie in several index ranges), each block kept as its LU factors (a third
//! of the cost of its inverse, and applied at the same cost), and the rank-one updates
//! stored as vector pairs, so applying H costs O(k n) beyond the blocks and is never
//! formed densely. A block may be replaced during a step by one rebuilt at a later
//! iterate (`replace_block`), which drops what the updates learnt about its unknowns.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use std::collections::HashMap;
use std::ops::Range;
use std::sync::Arc;

/// H_0 = J_0^{-1}, block diagonal.
enum InitialInverse {
    /// One factored block per set of indices (shared: it may be reused across steps).
    Blocks(FactoredBlocks),
    /// A scaled identity.
    Scaled(f64),
}

/// One block of a block-diagonal J_0: the unknowns it couples (index ranges, taken in
/// order) and its matrix over them.
pub type Block = (Vec<Range<usize>>, DMatrix<f64>);

/// Block-diagonal H_0: each block's index ranges and its factored J_0 block.
pub type FactoredBlocks = Arc<Vec<(Vec<Range<usize>>, Factored)>>;

/// A block over one contiguous index range.
pub fn contiguous_block(range: Range<usize>, matrix: DMatrix<f64>) -> Block {
    (std::iter::once(range).collect(), matrix)
}

/// The number of unknowns that `ranges` cover.
pub fn covered(ranges: &[Range<usize>]) -> usize {
    ranges.iter().map(|r| r.len()).sum()
}

/// The entries of `values` at `ranges`, in order (a block's unknowns).
pub fn gather(values: &[f64], ranges: &[Range<usize>]) -> Vec<f64> {
    ranges
        .iter()
        .flat_map(|r| values[r.clone()].iter().copied())
        .collect()
}

/// A block J of J_0 as its LU factors with partial pivoting, P J = L U.
#[derive(Debug, Clone, PartialEq)]
pub struct Factored {
    /// L strictly below the diagonal (its unit diagonal implied), U on and above it.
    pub factors: DMatrix<f64>,
    /// P as a row order: (P b)_i = b[order_i].
    pub order: Vec<usize>,
}

impl Factored {
    /// Factor `matrix`; `None` if it is singular or its factors are not finite.
    pub fn of(matrix: DMatrix<f64>) -> Option<Self> {
        let n = matrix.nrows();
        let lu = matrix.lu();
        if !lu.is_invertible() {
            return None;
        }
        let mut order = DVector::from_iterator(n, (0..n).map(|i| i as f64));
        lu.p().permute_rows(&mut order);
        let (_, lower, mut factors) = lu.unpack();
        for j in 0..n {
            for i in j + 1..n {
                factors[(i, j)] = lower[(i, j)];
            }
        }
        if !factors.iter().all(|x| x.is_finite()) {
            return None;
        }
        Some(Self {
            factors,
            order: order.iter().map(|&i| i as usize).collect(),
        })
    }

    /// The factors of the n x n identity.
    pub fn identity(n: usize) -> Self {
        Self {
            factors: DMatrix::identity(n, n),
            order: (0..n).collect(),
        }
    }

    /// Factors given as stored (`factors`, `order`), if they have the shape of one
    /// block: square, `order` a permutation of its rows, U's diagonal nonzero.
    pub fn from_parts(factors: DMatrix<f64>, order: Vec<usize>) -> Option<Self> {
        let n = factors.nrows();
        let mut seen = vec![false; n];
        let permutation = order.len() == n
            && order
                .iter()
                .all(|&i| i < n && !std::mem::replace(&mut seen[i], true));
        let diagonal = (0..n).all(|i| factors[(i, i)] != 0.0);
        (factors.is_square() && permutation && diagonal).then_some(Self { factors, order })
    }

    /// J^{-1} b.
    fn solve(&self, b: &DVector<f64>) -> DVector<f64> {
        let mut x = DVector::from_iterator(b.len(), self.order.iter().map(|&i| b[i]));
        // The diagonals are nonzero (checked when factored), so both solves succeed.
        let _ = self
            .factors
            .solve_lower_triangular_with_diag_mut(&mut x, 1.0);
        let _ = self.factors.solve_upper_triangular_mut(&mut x);
        x
    }

    /// J^{-T} b: U^T w = b, L^T v = w, P x = v.
    fn solve_transpose(&self, b: &DVector<f64>) -> DVector<f64> {
        let mut v = b.clone();
        let _ = self.factors.tr_solve_upper_triangular_mut(&mut v);
        let n = v.len();
        for i in (0..n).rev() {
            let below = self.factors.view((i + 1, i), (n - i - 1, 1));
            v[i] -= below.dot(&v.rows(i + 1, n - i - 1));
        }
        let mut x = DVector::zeros(n);
        for (i, &row) in self.order.iter().enumerate() {
            x[row] = v[i];
        }
        x
    }
}

/// Factor each block of a block-diagonal J_0 (the blocks side by side).
pub fn factor_blocks(blocks: Vec<Block>) -> Result<FactoredBlocks, SingularJacobian> {
    blocks
        .into_par_iter()
        .enumerate()
        .map(|(block, (ranges, matrix))| {
            Factored::of(matrix)
                .map(|factored| (ranges, factored))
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
    /// Blocks of J_0 rebuilt during this step (`replace_block`), by block index: they
    /// stand in for the shared ones.
    replaced: HashMap<usize, Factored>,
}

/// A block of the initial Jacobian was singular.
#[derive(Debug, Clone, PartialEq)]
pub struct SingularJacobian {
    /// The block (a worm's, or a contact cluster's) whose Jacobian failed.
    pub block: usize,
}

impl Broyden {
    /// Start from a block-diagonal J_0 given as (index ranges, block).
    pub fn from_blocks(blocks: Vec<Block>) -> Result<Self, SingularJacobian> {
        Ok(Self::from_factored(factor_blocks(blocks)?))
    }

    /// Start from H_0 given as factored blocks of J_0.
    pub fn from_factored(blocks: FactoredBlocks) -> Self {
        Self {
            initial: InitialInverse::Blocks(blocks),
            updates: Vec::new(),
            replaced: HashMap::new(),
        }
    }

    /// Start from J_0 = `scale` I.
    pub fn scaled_identity(scale: f64) -> Self {
        Self {
            initial: InitialInverse::Scaled(1.0 / scale),
            updates: Vec::new(),
            replaced: HashMap::new(),
        }
    }

    fn apply_initial(&self, v: &DVector<f64>, transpose: bool) -> DVector<f64> {
        match &self.initial {
            InitialInverse::Scaled(inverse) => v * *inverse,
            InitialInverse::Blocks(blocks) => {
                let mut out = v.clone();
                for (k, (ranges, factored)) in blocks.iter().enumerate() {
                    let factored = self.replaced.get(&k).unwrap_or(factored);
                    let block = DVector::from_vec(gather(v.as_slice(), ranges));
                    let solved = match transpose {
                        true => factored.solve_transpose(&block),
                        false => factored.solve(&block),
                    };
                    let mut values = solved.iter();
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

    /// Replace block `block` of J_0 by `factored` (its Jacobian rebuilt at a later
    /// iterate), and forget what the updates learnt about its unknowns: their rows and
    /// columns of sum_k u_k w_k^T are dropped, so that H's block there is the new
    /// J_0 block's inverse and the other blocks keep their updates. Does nothing when
    /// H_0 is a scaled identity or the block does not exist or has another size.
    pub fn replace_block(&mut self, block: usize, factored: Factored) {
        let InitialInverse::Blocks(blocks) = &self.initial else {
            return;
        };
        let Some((ranges, _)) = blocks.get(block) else {
            return;
        };
        if covered(ranges) != factored.order.len() {
            return;
        }
        for (u, w) in &mut self.updates {
            for range in ranges {
                u.rows_mut(range.start, range.len()).fill(0.0);
                w.rows_mut(range.start, range.len()).fill(0.0);
            }
        }
        self.replaced.insert(block, factored);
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

    /// Replacing a block after updates: H's block there is the new factors' inverse
    /// alone (what the updates learnt about it is dropped), the other block keeps its
    /// updates, and a block of another size is refused.
    #[test]
    fn a_replaced_block_forgets_its_updates_and_keeps_the_others() {
        let first = DMatrix::from_row_slice(2, 2, &[3.0, 1.0, 0.5, 2.0]);
        let second = DMatrix::from_row_slice(2, 2, &[4.0, -1.0, 1.0, 3.0]);
        let mut broyden = Broyden::from_blocks(vec![
            contiguous_block(0..2, DMatrix::identity(2, 2)),
            contiguous_block(2..4, DMatrix::identity(2, 2)),
        ])
        .expect("invertible");
        let s = DVector::from_column_slice(&[1.0, -0.5, 0.25, 2.0]);
        let mut y = DVector::zeros(4);
        y.rows_mut(0, 2).copy_from(&(&first * s.rows(0, 2)));
        y.rows_mut(2, 2).copy_from(&(&second * s.rows(2, 2)));
        broyden.update(&s, &y);
        let learnt = broyden.apply(&y);
        assert!((&learnt - &s).amax() < 1e-14, "the secant condition holds");
        let before: Vec<DVector<f64>> = (0..4).map(|i| broyden.apply(&unit(i))).collect();
        let wrong_size = Factored::identity(3);
        broyden.replace_block(1, wrong_size);
        for (i, column) in before.iter().enumerate() {
            assert_eq!(
                &broyden.apply(&unit(i)),
                column,
                "a wrong size changes nothing"
            );
        }
        broyden.replace_block(0, Factored::of(first.clone()).expect("invertible"));
        let inverse = first.try_inverse().expect("invertible");
        for i in 0..2 {
            let column = broyden.apply(&unit(i));
            assert!((column.rows(0, 2) - inverse.column(i)).amax() < 1e-14);
            assert!(column.rows(2, 2).amax() < 1e-14, "no coupling is left");
        }
        for (i, column_before) in before.iter().enumerate().skip(2) {
            let column = broyden.apply(&unit(i));
            assert!(column.rows(0, 2).amax() < 1e-14);
            assert!((column.rows(2, 2) - column_before.rows(2, 2)).amax() < 1e-14);
        }
        let untouched = DVector::from_column_slice(&[1.0, 0.0]);
        assert!(
            (before[2].rows(2, 2) - untouched).amax() > 1e-3,
            "block 1 had learnt"
        );
    }

    fn unit(i: usize) -> DVector<f64> {
        let mut e = DVector::zeros(4);
        e[i] = 1.0;
        e
    }

    /// Factors with row exchanges (a zero leading entry) solve J x = b and J^T x = b as
    /// the dense inverse does; stored parts that are not a block's factors are refused.
    #[test]
    fn factors_with_pivoting_solve_both_ways() {
        let j = DMatrix::from_row_slice(
            4,
            4,
            &[
                0.0, 2.0, 1.0, -1.0, 3.0, 1.0, 0.5, 2.0, 1.0, -1.0, 4.0, 0.0, 2.0, 0.5, 1.0, 3.0,
            ],
        );
        let factored = Factored::of(j.clone()).expect("invertible");
        assert_ne!(factored.order, vec![0, 1, 2, 3]);
        let inverse = j.try_inverse().expect("invertible");
        let b = DVector::from_column_slice(&[1.0, -2.0, 0.5, 3.0]);
        assert!((factored.solve(&b) - &inverse * &b).amax() < 1e-14);
        assert!((factored.solve_transpose(&b) - inverse.transpose() * &b).amax() < 1e-14);
        let parts = |order: Vec<usize>| Factored::from_parts(factored.factors.clone(), order);
        assert_eq!(parts(factored.order.clone()), Some(factored.clone()));
        assert_eq!(parts(vec![0, 0, 1, 2]), None);
        assert_eq!(parts(vec![0, 1, 2]), None);
        assert_eq!(parts(vec![0, 1, 2, 4]), None);
        assert_eq!(Factored::of(DMatrix::zeros(2, 2)), None);
    }
}
