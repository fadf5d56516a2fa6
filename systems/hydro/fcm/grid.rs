//! The periodic grid of the FCM solve (MODEL.md section 3, "Grid"): how many cells each
//! box edge gets, the spacing per axis and the wave numbers of the discrete spectrum. The
//! rule is dx <= factor * sigma_X(a_min) on every axis, with each cell count the smallest
//! FFT-friendly size (2^i 3^j 5^k) that satisfies it, so every box edge is a whole number
//! of cells and the spacing may differ slightly between axes.

use std::f64::consts::PI;

/// Cell counts, spacings and box edges of the periodic grid. Storage is C order with the
/// z index fastest: point (i, j, k) sits at (i dx_0, j dx_1, k dx_2).
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Cells per axis (x, y, z).
    pub cells: [usize; 3],
    /// Grid spacing per axis, box edge / cells.
    pub spacing: [f64; 3],
    /// Box edges.
    pub lengths: [f64; 3],
}

impl Grid {
    /// The grid with the given cell counts on a box with the given edges.
    pub fn with_cells(lengths: [f64; 3], cells: [usize; 3]) -> Self {
        let spacing = [0, 1, 2].map(|d| lengths[d] / cells[d] as f64);
        Self {
            cells,
            spacing,
            lengths,
        }
    }

    /// The coarsest FFT-friendly grid whose spacing is at most `max_spacing` on every axis.
    pub fn with_max_spacing(lengths: [f64; 3], max_spacing: f64) -> Self {
        Self::with_max_spacing_sized(lengths, max_spacing, fft_friendly_at_least)
    }

    /// The coarsest grid whose spacing is at most `max_spacing` on every axis, with each
    /// cell count rounded up by `size`.
    pub fn with_max_spacing_sized(
        lengths: [f64; 3],
        max_spacing: f64,
        size: fn(usize) -> usize,
    ) -> Self {
        let cells = lengths.map(|length| size(required_cells(length, max_spacing)));
        Self::with_cells(lengths, cells)
    }

    /// Total number of grid points.
    pub fn points(&self) -> usize {
        self.cells.iter().product()
    }

    /// Volume of one cell, dV = dx_0 dx_1 dx_2.
    pub fn cell_volume(&self) -> f64 {
        self.spacing.iter().product()
    }

    /// Number of complex modes kept along the z (real-to-complex) axis, nz/2 + 1.
    pub fn half_modes(&self) -> usize {
        self.cells[2] / 2 + 1
    }

    /// Angular wave number of discrete mode `index` on `axis`, folded to the signed range
    /// (-n/2, n/2], and whether it is the unpaired Nyquist mode of an even axis.
    pub fn wave_number(&self, axis: usize, index: usize) -> (f64, bool) {
        let n = self.cells[axis];
        let signed = signed_mode(index, n);
        let nyquist = n.is_multiple_of(2) && index == n / 2;
        (2.0 * PI * signed as f64 / self.lengths[axis], nyquist)
    }
}

/// Which physical axis each storage axis of the grid holds. The last storage axis is
/// contiguous and carries the real-to-complex transform, one call per grid line. That
/// transform is much cheaper on an even length (an odd one becomes a full complex FFT),
/// and a long axis makes fewer, longer lines (on the fast lattice grid, y last instead of
/// z took the fast solve from 0.139-0.155 of the exact one to 0.111-0.118; BENCHMARKS.md).
/// So the longest even axis is stored last.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AxisOrder(pub [usize; 3]);

impl AxisOrder {
    /// The order for a grid of `cells` (physical x, y, z).
    pub fn for_cells(cells: [usize; 3]) -> Self {
        // The largest even axis (the later one on a tie), others kept in order.
        match (0..3)
            .filter(|&d| cells[d].is_multiple_of(2))
            .max_by_key(|&d| (cells[d], d))
        {
            Some(last) => {
                let mut order = [0, 1, 2];
                order[last..].rotate_left(1);
                Self(order)
            }
            None => Self([0, 1, 2]),
        }
    }

    /// A physical triple in storage order.
    pub fn to_storage<T: Copy>(self, v: [T; 3]) -> [T; 3] {
        self.0.map(|axis| v[axis])
    }

    /// A storage triple in physical order.
    pub fn to_physical<T: Copy>(self, v: [T; 3]) -> [T; 3] {
        let mut out = v;
        for (s, &axis) in self.0.iter().enumerate() {
            out[axis] = v[s];
        }
        out
    }

    /// A physical second-rank tensor in storage axes.
    pub fn tensor_to_storage(self, m: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
        self.0.map(|a| self.0.map(|b| m[a][b]))
    }

    /// A storage second-rank tensor in physical axes.
    pub fn tensor_to_physical(self, m: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
        let mut out = m;
        for (a, &pa) in self.0.iter().enumerate() {
            for (b, &pb) in self.0.iter().enumerate() {
                out[pa][pb] = m[a][b];
            }
        }
        out
    }
}

/// Mode `index` of an `n`-point DFT as a signed integer in (-n/2, n/2].
pub fn signed_mode(index: usize, n: usize) -> i64 {
    if index <= n / 2 {
        index as i64
    } else {
        index as i64 - n as i64
    }
}

/// Cells needed on an edge of `length` for a spacing of at most `max_spacing` (at least
/// one cell; a relative slack of 1e-12 keeps an exact fit from rounding up).
fn required_cells(length: f64, max_spacing: f64) -> usize {
    ((length / max_spacing) * (1.0 - 1e-12)).ceil().max(1.0) as usize
}

/// Whether `n` has no prime factors other than 2, 3 and 5.
pub fn is_fft_friendly(mut n: usize) -> bool {
    if n == 0 {
        return false;
    }
    for p in [2, 3, 5] {
        while n.is_multiple_of(p) {
            n /= p;
        }
    }
    n == 1
}

/// The smallest FFT-friendly size that is at least `n`.
pub fn fft_friendly_at_least(n: usize) -> usize {
    (n.max(1)..).find(|&m| is_fft_friendly(m)).unwrap_or(n)
}

/// The smallest size of the form 2^i, 3 2^i, 5 2^i or 9 2^i that is at least `n`: FFT
/// lengths whose odd part is one radix-3, radix-5 or radix-9 pass beside the power-of-two
/// passes. The FFT pair on 75 x 75 x 24 (3 x 5^2 per edge) took 9.7 ns per point against
/// 7.5 ns on 80 x 80 x 24, and 72 x 72 x 24 (9 x 8 per edge) 0.934 ms against 1.214 ms
/// for 80 x 80 x 24 (BENCHMARKS.md, the fast split). A factor 5 was slow on a short
/// contiguous axis (80 x 80 x 20 with z contiguous), but the longest even axis is the one
/// stored contiguous (`AxisOrder`): the fast lattice grid 80 x 80 x 20 is stored as
/// 80 x 20 x 80.
pub fn small_odd_part_at_least(n: usize) -> usize {
    let n = n.max(1);
    [1, 3, 5, 9]
        .into_iter()
        .map(|odd| odd << n.div_ceil(odd).next_power_of_two().trailing_zeros())
        .fold(usize::MAX, usize::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fft_friendly_sizes() {
        let friendly: Vec<usize> = (1..=30).filter(|&n| is_fft_friendly(n)).collect();
        assert_eq!(
            friendly,
            vec![
                1, 2, 3, 4, 5, 6, 8, 9, 10, 12, 15, 16, 18, 20, 24, 25, 27, 30
            ]
        );
        assert_eq!(fft_friendly_at_least(154), 160);
        assert_eq!(fft_friendly_at_least(41), 45);
        assert!(!is_fft_friendly(0));
        let one_odd: Vec<usize> = (1..=100).map(small_odd_part_at_least).collect();
        for (n, &m) in (1..=100).zip(&one_odd) {
            assert!(m >= n && is_fft_friendly(m));
            let odd = m >> m.trailing_zeros();
            assert!([1, 3, 5, 9].contains(&odd), "{n} -> {m}");
        }
        assert_eq!(small_odd_part_at_least(75), 80);
        assert_eq!(small_odd_part_at_least(66), 72);
        assert_eq!(small_odd_part_at_least(19), 20);
        assert_eq!(small_odd_part_at_least(25), 32);
        assert_eq!(small_odd_part_at_least(1090), 1152);
    }

    #[test]
    fn spacing_rule_is_met_with_whole_cells() {
        let grid = Grid::with_max_spacing([46.53, 46.53, 12.1472], 0.30311);
        assert_eq!(grid.cells, [160, 160, 45]);
        for d in 0..3 {
            assert!(grid.spacing[d] <= 0.30311);
            assert!((grid.spacing[d] * grid.cells[d] as f64 - grid.lengths[d]).abs() < 1e-12);
        }
        // An exact fit does not round up.
        assert_eq!(
            Grid::with_max_spacing([9.0, 9.0, 9.0], 0.3).cells,
            [30, 30, 30]
        );
    }

    #[test]
    fn axis_order_puts_the_longest_even_axis_last() {
        assert_eq!(AxisOrder::for_cells([160, 160, 48]).0, [0, 2, 1]);
        assert_eq!(AxisOrder::for_cells([80, 80, 24]).0, [0, 2, 1]);
        assert_eq!(AxisOrder::for_cells([48, 48, 160]).0, [0, 1, 2]);
        assert_eq!(AxisOrder::for_cells([64, 64, 64]).0, [0, 1, 2]);
        assert_eq!(AxisOrder::for_cells([160, 160, 45]).0, [0, 2, 1]);
        assert_eq!(AxisOrder::for_cells([160, 45, 45]).0, [1, 2, 0]);
        assert_eq!(AxisOrder::for_cells([45, 45, 45]).0, [0, 1, 2]);
        let order = AxisOrder::for_cells([9, 10, 27]);
        let v = [1.0, 2.0, 3.0];
        assert_eq!(order.to_storage(v), [1.0, 3.0, 2.0]);
        assert_eq!(order.to_physical(order.to_storage(v)), v);
        let m = [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]];
        let s = order.tensor_to_storage(m);
        assert_eq!(s[1][2], m[2][1]);
        assert_eq!(order.tensor_to_physical(s), m);
    }

    #[test]
    fn wave_numbers_fold_and_flag_nyquist() {
        let grid = Grid::with_cells([2.0 * PI, 2.0 * PI, 2.0 * PI], [8, 8, 9]);
        assert_eq!(grid.wave_number(0, 3), (3.0, false));
        assert_eq!(grid.wave_number(0, 4), (4.0, true));
        assert_eq!(grid.wave_number(0, 5), (-3.0, false));
        assert_eq!(grid.wave_number(2, 4), (4.0, false));
        assert_eq!(grid.wave_number(2, 5), (-4.0, false));
        assert_eq!(grid.half_modes(), 5);
    }
}
