//! The Gaussian envelopes of FCM (MODEL.md section 3): the monopole envelope Delta with
//! sigma_D = a / sqrt(pi) and the dipole envelope Xi with sigma_X = a / (6 sqrt(pi))^(1/3),
//! in the two separable forms the solver evaluates. In real space each envelope is a
//! product of 1-D Gaussians sampled on the grid (`AxisWeights`, folded periodically when
//! the support is wider than the box); in Fourier space it is a product of 1-D factors
//! exp(-k^2 sigma^2 / 2 - i k y) (`AxisFactors`), which is how large particles such as
//! pillars are spread and read back at a cost set by their narrow spectrum.

use super::grid::{Grid, signed_mode};
use rustfft::num_complex::Complex64;
use std::f64::consts::PI;

/// Width of the monopole envelope Delta, sigma_D = a / sqrt(pi).
pub fn sigma_monopole(radius: f64) -> f64 {
    radius / PI.sqrt()
}

/// Width of the dipole envelope Xi, sigma_X = a / (6 sqrt(pi))^(1/3).
pub fn sigma_dipole(radius: f64) -> f64 {
    radius / (6.0 * PI.sqrt()).cbrt()
}

/// Distance, in units of sigma, beyond which a 1-D Gaussian factor exp(-x^2 / (2 sigma^2))
/// falls below `tolerance` of its peak: sqrt(2 ln(1 / tolerance)).
pub fn cutoff_in_sigmas(tolerance: f64) -> f64 {
    (2.0 * (1.0 / tolerance).ln()).sqrt()
}

/// The 1-D window (start, length) of consecutive grid indices, wrapping modulo the cell
/// count, that a particle's real-space weights cover: a run of `2 half_width + 1` points,
/// or the whole axis once the support is wider than the box.
pub fn window_len(half_width: usize, cells: usize) -> usize {
    (2 * half_width + 1).min(cells)
}

/// Real-space weights of one particle along one axis: the 1-D factors of Delta, Xi and
/// dXi/dx at the grid indices `start, start + 1, ...` (modulo the cell count).
#[derive(Debug, Clone)]
pub struct AxisWeights {
    /// First grid index of the window.
    pub start: usize,
    /// 1-D factor of Delta, exp(-d^2 / (2 sigma_D^2)) / (sqrt(2 pi) sigma_D).
    pub monopole: Vec<f64>,
    /// 1-D factor of Xi.
    pub dipole: Vec<f64>,
    /// Derivative of the 1-D factor of Xi along this axis, -d / sigma_X^2 times it.
    pub dipole_slope: Vec<f64>,
}

/// A run of grid indices `grid..grid + len` matching weights `weight..weight + len`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    pub grid: usize,
    pub weight: usize,
    pub len: usize,
}

impl AxisWeights {
    /// Storage for a window of `len` points.
    pub fn with_len(len: usize) -> Self {
        Self {
            start: 0,
            monopole: vec![0.0; len],
            dipole: vec![0.0; len],
            dipole_slope: vec![0.0; len],
        }
    }

    /// Number of grid points in the window.
    pub fn len(&self) -> usize {
        self.monopole.len()
    }

    /// Sample the envelopes of a particle at coordinate `y` (already in [0, L)) on `axis`,
    /// `half_width` cells either side of the nearest grid point. When the window is the
    /// whole axis (support wider than the box) every image is folded in, so the weights
    /// are the periodic sum of the Gaussian over its images.
    pub fn fill(&mut self, grid: &Grid, axis: usize, y: f64, half_width: usize, sigmas: [f64; 2]) {
        let n = grid.cells[axis];
        let dx = grid.spacing[axis];
        let [sigma_d, sigma_x] = sigmas;
        let norm_d = 1.0 / ((2.0 * PI).sqrt() * sigma_d);
        let norm_x = 1.0 / ((2.0 * PI).sqrt() * sigma_x);
        let nearest = (y / dx).round() as i64;
        let w = half_width as i64;
        let folded = self.len() < 2 * half_width + 1;
        if folded {
            self.start = 0;
            self.monopole.fill(0.0);
            self.dipole.fill(0.0);
            self.dipole_slope.fill(0.0);
        } else {
            self.start = (nearest - w).rem_euclid(n as i64) as usize;
        }
        for (t, m) in (-w..=w).enumerate() {
            let d = (nearest + m) as f64 * dx - y;
            let delta = norm_d * (-0.5 * d * d / (sigma_d * sigma_d)).exp();
            let xi = norm_x * (-0.5 * d * d / (sigma_x * sigma_x)).exp();
            let slope = -d / (sigma_x * sigma_x) * xi;
            let slot = if folded {
                (nearest + m).rem_euclid(n as i64) as usize
            } else {
                t
            };
            if folded {
                self.monopole[slot] += delta;
                self.dipole[slot] += xi;
                self.dipole_slope[slot] += slope;
            } else {
                self.monopole[slot] = delta;
                self.dipole[slot] = xi;
                self.dipole_slope[slot] = slope;
            }
        }
    }

    /// The window as at most two contiguous runs of grid indices (it may wrap once).
    pub fn segments(&self, cells: usize) -> [Option<Segment>; 2] {
        let len = self.len();
        let first = len.min(cells - self.start);
        let head = Segment {
            grid: self.start,
            weight: 0,
            len: first,
        };
        let tail = (len > first).then_some(Segment {
            grid: 0,
            weight: first,
            len: len - first,
        });
        [Some(head), tail]
    }
}

/// One retained Fourier mode of a particle's spectral stencil along one axis.
#[derive(Debug, Clone, Copy)]
pub struct AxisMode {
    /// Index of the mode in the DFT array along this axis.
    pub index: usize,
    /// Angular wave number k of the mode.
    pub wave_number: f64,
    /// exp(-k^2 sigma_D^2 / 2 - i k y): the 1-D factor of the transform of Delta.
    pub monopole: Complex64,
    /// exp(-k^2 sigma_X^2 / 2 - i k y): the 1-D factor of the transform of Xi.
    pub dipole: Complex64,
}

/// Fourier-space factors of one particle along one axis: modes -M..=M (or 0..=M along
/// the half-spectrum axis), in that fixed order.
#[derive(Debug, Clone)]
pub struct AxisFactors {
    pub modes: Vec<AxisMode>,
}

impl AxisFactors {
    /// The modes kept for a half-width of `max_mode`; `half` for the real-to-complex axis.
    pub fn new(grid: &Grid, axis: usize, max_mode: usize, half: bool) -> Self {
        let n = grid.cells[axis] as i64;
        let low = if half { 0 } else { -(max_mode as i64) };
        let modes = (low..=max_mode as i64)
            .map(|m| {
                let index = m.rem_euclid(n) as usize;
                debug_assert_eq!(signed_mode(index, n as usize), m);
                AxisMode {
                    index,
                    wave_number: grid.wave_number(axis, index).0,
                    monopole: Complex64::new(0.0, 0.0),
                    dipole: Complex64::new(0.0, 0.0),
                }
            })
            .collect();
        Self { modes }
    }

    /// Evaluate the factors for a particle at coordinate `y` with widths (sigma_D, sigma_X).
    pub fn fill(&mut self, y: f64, sigmas: [f64; 2]) {
        let [sigma_d, sigma_x] = sigmas;
        for mode in &mut self.modes {
            let k = mode.wave_number;
            let phase = Complex64::from_polar(1.0, -k * y);
            mode.monopole = phase * (-0.5 * k * k * sigma_d * sigma_d).exp();
            mode.dipole = phase * (-0.5 * k * k * sigma_x * sigma_x).exp();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn envelope_widths_match_the_model() {
        assert!((sigma_monopole(1.0) - 0.5641895835477563).abs() < 1e-15);
        assert!((sigma_dipole(1.0) - 0.454734534609443).abs() < 1e-15);
        assert!((cutoff_in_sigmas(1e-7) - 5.677).abs() < 1e-3);
    }

    #[test]
    fn sampled_weights_integrate_to_one_and_fold_periodically() {
        let grid = Grid::with_cells([10.0, 10.0, 3.0], [40, 40, 12]);
        let sigmas = [sigma_monopole(1.0), sigma_dipole(1.0)];
        let hw = (cutoff_in_sigmas(1e-12) * sigmas[0] / grid.spacing[0]).ceil() as usize;
        let mut w = AxisWeights::with_len(window_len(hw, 40));
        w.fill(&grid, 0, 9.9, hw, sigmas);
        let mass: f64 = w.monopole.iter().sum::<f64>() * grid.spacing[0];
        let first_moment: f64 = w.dipole_slope.iter().sum::<f64>();
        assert!((mass - 1.0).abs() < 1e-12, "mass {mass}");
        assert!(first_moment.abs() < 1e-12);
        // The window wraps past the end of the axis.
        let segs = w.segments(40);
        assert!(segs[1].is_some());
        assert_eq!(segs.iter().flatten().map(|s| s.len).sum::<usize>(), w.len());
        // Along z the support (about 28 cells) is wider than the 12-cell box: folded.
        let mut z = AxisWeights::with_len(window_len(hw * 4, 12));
        z.fill(&grid, 2, 2.9, hw * 4, sigmas);
        assert_eq!(z.len(), 12);
        let mass_z: f64 = z.monopole.iter().sum::<f64>() * grid.spacing[2];
        assert!((mass_z - 1.0).abs() < 1e-12, "folded mass {mass_z}");
    }
}
