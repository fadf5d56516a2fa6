//! Spreading and interpolation of FCM (MODEL.md section 3): the force density
//! f = F Delta + G . grad Xi of each particle, with the dipole G = S + (1/2) eps . tau
//! (so G . grad Xi = (1/2) curl(tau Xi) + S . grad Xi), and the read-back of the moments
//! V_i = int u_i Delta and W_ij = int u_i d_j Xi, from which Omega = (1/2) eps : W and
//! int E(u) Xi = -sym(W). Both use one separable stencil per particle, either sampled on
//! the grid and applied x-slab by x-slab (small particles), or as Fourier factors applied
//! kz-plane by kz-plane (large particles). Every slab or plane is written by exactly one
//! task and each particle's moments are summed over slabs and planes in a fixed order.

use super::grid::{AxisOrder, Grid};
use super::kernel::{AxisFactors, AxisWeights, window_len};
use rustfft::num_complex::Complex64;
use std::ops::AddAssign;

/// The sources of one particle: force F_p and dipole G_p (G_ij = S_ij + (1/2) eps_ijk tau_k).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Source {
    pub force: [f64; 3],
    pub dipole: [[f64; 3]; 3],
}

impl Source {
    /// A force and a torque: the dipole is the antisymmetric (1/2) eps_ijk tau_k.
    pub fn force_torque(force: [f64; 3], torque: [f64; 3]) -> Self {
        let [tx, ty, tz] = torque.map(|t| 0.5 * t);
        Self {
            force,
            dipole: [[0.0, tz, -ty], [-tz, 0.0, tx], [ty, -tx, 0.0]],
        }
    }

    /// A pure symmetric stresslet S.
    pub fn stresslet(stresslet: [[f64; 3]; 3]) -> Self {
        Self {
            force: [0.0; 3],
            dipole: stresslet,
        }
    }

    /// The same source with vector and tensor in storage axes.
    pub fn to_storage(self, order: AxisOrder) -> Self {
        Self {
            force: order.to_storage(self.force),
            dipole: order.tensor_to_storage(self.dipole),
        }
    }

    fn has_dipole(&self) -> bool {
        self.dipole.iter().flatten().any(|&g| g != 0.0)
    }
}

impl AddAssign for Source {
    fn add_assign(&mut self, rhs: Self) {
        add_vector_and_tensor(
            (&mut self.force, &mut self.dipole),
            (&rhs.force, &rhs.dipole),
        );
    }
}

/// (v, t) += (dv, dt) for a 3-vector and a 3 x 3 tensor (sources and moments alike).
fn add_vector_and_tensor(
    (v, t): (&mut [f64; 3], &mut [[f64; 3]; 3]),
    (dv, dt): (&[f64; 3], &[[f64; 3]; 3]),
) {
    for c in 0..3 {
        v[c] += dv[c];
        for d in 0..3 {
            t[c][d] += dt[c][d];
        }
    }
}

/// The moments read back for one particle: V_i = int u_i Delta, W_ij = int u_i d_j Xi.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Moments {
    pub velocity: [f64; 3],
    pub gradient: [[f64; 3]; 3],
}

impl Moments {
    /// Angular velocity Omega_k = (1/2) eps_kij W_ij = (1/2) int (u x grad Xi)_k.
    pub fn angular_velocity(&self) -> [f64; 3] {
        let w = &self.gradient;
        [
            0.5 * (w[1][2] - w[2][1]),
            0.5 * (w[2][0] - w[0][2]),
            0.5 * (w[0][1] - w[1][0]),
        ]
    }

    /// The same moments with vector and tensor back in physical axes.
    pub fn to_physical(self, order: AxisOrder) -> Self {
        Self {
            velocity: order.to_physical(self.velocity),
            gradient: order.tensor_to_physical(self.gradient),
        }
    }

    fn scale(&mut self, s: f64) {
        self.velocity.iter_mut().for_each(|v| *v *= s);
        self.gradient.iter_mut().flatten().for_each(|v| *v *= s);
    }
}

impl AddAssign for Moments {
    fn add_assign(&mut self, rhs: Self) {
        add_vector_and_tensor(
            (&mut self.velocity, &mut self.gradient),
            (&rhs.velocity, &rhs.gradient),
        );
    }
}

/// Sampled real-space stencil of one particle: the window half-width per axis and the
/// 1-D weights of Delta, Xi and dXi along each axis.
#[derive(Debug, Clone)]
pub struct RealStencil {
    pub half_width: [usize; 3],
    pub sigmas: [f64; 2],
    pub axes: [AxisWeights; 3],
}

impl RealStencil {
    /// Storage for a particle with envelope widths `sigmas` and the given half-widths.
    pub fn new(grid: &Grid, half_width: [usize; 3], sigmas: [f64; 2]) -> Self {
        Self {
            half_width,
            sigmas,
            axes: [0, 1, 2]
                .map(|d| AxisWeights::with_len(window_len(half_width[d], grid.cells[d]))),
        }
    }

    /// Sample the weights at `position` (wrapped into the box).
    pub fn fill(&mut self, grid: &Grid, position: [f64; 3]) {
        for (d, axis) in self.axes.iter_mut().enumerate() {
            axis.fill(grid, d, position[d], self.half_width[d], self.sigmas);
        }
    }

    /// Grid points written per particle: the product of the window lengths.
    pub fn points(&self) -> usize {
        self.axes.iter().map(AxisWeights::len).product()
    }
}

/// Fourier-space stencil of one particle: the retained modes per axis and their factors.
#[derive(Debug, Clone)]
pub struct FourierStencil {
    pub sigmas: [f64; 2],
    pub axes: [AxisFactors; 3],
}

impl FourierStencil {
    /// Storage for modes |m_d| <= max_mode[d] (z: 0..=max_mode[2]).
    pub fn new(grid: &Grid, max_mode: [usize; 3], sigmas: [f64; 2]) -> Self {
        Self {
            sigmas,
            axes: [0, 1, 2].map(|d| AxisFactors::new(grid, d, max_mode[d], d == 2)),
        }
    }

    /// Evaluate the factors at `position` (wrapped into the box).
    pub fn fill(&mut self, position: [f64; 3]) {
        for (axis, &y) in self.axes.iter_mut().zip(&position) {
            axis.fill(y, self.sigmas);
        }
    }

    /// Modes touched per particle.
    pub fn modes(&self) -> usize {
        self.axes.iter().map(|a| a.modes.len()).product()
    }
}

/// Which real-space particles touch each x-slab, in particle order: a compressed list
/// rebuilt every solve from the stencils' windows, with fixed capacity.
#[derive(Debug, Clone, Default)]
pub struct SlabIncidence {
    /// Entries of slab i are `slab_start[i]..slab_start[i + 1]`.
    pub slab_start: Vec<usize>,
    /// (particle, index into its x weights) per entry.
    pub entries: Vec<(usize, usize)>,
    /// Entry of (particle, x-weight index t) at `particle_start[particle] + t`.
    pub entry_of: Vec<usize>,
    pub particle_start: Vec<usize>,
}

impl SlabIncidence {
    /// Capacity for the given stencils on `cells_x` slabs.
    pub fn new(stencils: &[RealStencil], cells_x: usize) -> Self {
        let mut particle_start = Vec::with_capacity(stencils.len() + 1);
        let mut total = 0;
        for s in stencils {
            particle_start.push(total);
            total += s.axes[0].len();
        }
        particle_start.push(total);
        Self {
            slab_start: vec![0; cells_x + 1],
            entries: vec![(0, 0); total],
            entry_of: vec![0; total],
            particle_start,
        }
    }

    /// Recount from the stencils' current x windows (counting sort, no allocation).
    pub fn rebuild(&mut self, stencils: &[RealStencil], cells_x: usize) {
        self.slab_start.fill(0);
        for s in stencils {
            let x = &s.axes[0];
            for t in 0..x.len() {
                self.slab_start[(x.start + t) % cells_x + 1] += 1;
            }
        }
        for i in 0..cells_x {
            self.slab_start[i + 1] += self.slab_start[i];
        }
        // slab_start[i] now doubles as the fill cursor of slab i; shift back afterwards.
        for (p, s) in stencils.iter().enumerate() {
            let x = &s.axes[0];
            for t in 0..x.len() {
                let slab = (x.start + t) % cells_x;
                let e = self.slab_start[slab];
                self.entries[e] = (p, t);
                self.entry_of[self.particle_start[p] + t] = e;
                self.slab_start[slab] += 1;
            }
        }
        for i in (1..=cells_x).rev() {
            self.slab_start[i] = self.slab_start[i - 1];
        }
        self.slab_start[0] = 0;
    }

    /// Entries of slab `i`.
    pub fn slab(&self, i: usize) -> &[(usize, usize)] {
        &self.entries[self.slab_start[i]..self.slab_start[i + 1]]
    }
}

/// Add the force density of one particle to x-slab `[c][j][k]` (ny * nz per component),
/// using x weight `t` of its stencil.
pub fn spread_slab(
    slab: &mut [f64],
    ny: usize,
    nz: usize,
    t: usize,
    stencil: &RealStencil,
    source: &Source,
) {
    let [wx, wy, wz] = &stencil.axes;
    let (delta_x, xi_x, slope_x) = (wx.monopole[t], wx.dipole[t], wx.dipole_slope[t]);
    let f = source.force;
    let g = source.dipole;
    let with_dipole = source.has_dipole();
    let (s0, rest) = slab.split_at_mut(ny * nz);
    let (s1, s2) = rest.split_at_mut(ny * nz);
    let z_segments = wz.segments(nz);
    for yseg in wy.segments(ny).iter().flatten() {
        for q in 0..yseg.len {
            let (j, ty) = (yseg.grid + q, yseg.weight + q);
            let (delta_y, xi_y, slope_y) = (wy.monopole[ty], wy.dipole[ty], wy.dipole_slope[ty]);
            // f_c = F_c Dx Dy Dz + (G_cx Xx' Xy + G_cy Xx Xy') Xz + G_cz Xx Xy Xz'
            let dxy = delta_x * delta_y;
            let a: [f64; 3] = std::array::from_fn(|c| f[c] * dxy);
            let b: [f64; 3] =
                std::array::from_fn(|c| g[c][0] * slope_x * xi_y + g[c][1] * xi_x * slope_y);
            let e: [f64; 3] = std::array::from_fn(|c| g[c][2] * xi_x * xi_y);
            for zseg in z_segments.iter().flatten() {
                let row = j * nz + zseg.grid..j * nz + zseg.grid + zseg.len;
                let w = zseg.weight..zseg.weight + zseg.len;
                let weights = wz.monopole[w.clone()]
                    .iter()
                    .zip(&wz.dipole[w.clone()])
                    .zip(&wz.dipole_slope[w]);
                let outs = s0[row.clone()]
                    .iter_mut()
                    .zip(s1[row.clone()].iter_mut())
                    .zip(s2[row].iter_mut());
                if with_dipole {
                    for (((o0, o1), o2), ((&d, &x), &s)) in outs.zip(weights) {
                        *o0 += a[0] * d + b[0] * x + e[0] * s;
                        *o1 += a[1] * d + b[1] * x + e[1] * s;
                        *o2 += a[2] * d + b[2] * x + e[2] * s;
                    }
                } else {
                    for (((o0, o1), o2), ((&d, _), _)) in outs.zip(weights) {
                        *o0 += a[0] * d;
                        *o1 += a[1] * d;
                        *o2 += a[2] * d;
                    }
                }
            }
        }
    }
}

/// Scratch length `interpolate_slab` needs for a z window of `window` points.
pub fn interpolation_scratch_len(window: usize) -> usize {
    9 * window
}

/// The moments of one particle from velocity x-slab `[c][j][k]`, x weight `t` of its
/// stencil, scaled by the cell volume `dv`. The y sums are taken first, as z-columns
/// T_c(z) = sum_y u_c(y, z) w(y) for the three y weights (a vectorisable update with no
/// loop-carried sum), then the short z sums: V_c = Dx sum_z Dz T^D_c,
/// W_cx = Xx' sum_z Xz T^X_c, W_cy = Xx sum_z Xz T^S_c, W_cz = Xx sum_z Xz' T^X_c.
/// `columns` holds at least `interpolation_scratch_len(window)` values.
pub fn interpolate_slab(
    slab: &[f64],
    ny: usize,
    nz: usize,
    t: usize,
    stencil: &RealStencil,
    dv: f64,
    columns: &mut [f64],
) -> Moments {
    let [wx, wy, wz] = &stencil.axes;
    let (delta_x, xi_x, slope_x) = (wx.monopole[t], wx.dipole[t], wx.dipole_slope[t]);
    let lz = wz.len();
    let columns = &mut columns[..interpolation_scratch_len(lz)];
    columns.fill(0.0);
    let (t_delta, rest) = columns.split_at_mut(3 * lz);
    let (t_xi, t_slope) = rest.split_at_mut(3 * lz);
    let z_segments = wz.segments(nz);
    for yseg in wy.segments(ny).iter().flatten() {
        for q in 0..yseg.len {
            let (j, ty) = (yseg.grid + q, yseg.weight + q);
            let (delta_y, xi_y, slope_y) = (wy.monopole[ty], wy.dipole[ty], wy.dipole_slope[ty]);
            for zseg in z_segments.iter().flatten() {
                for c in 0..3 {
                    let start = c * ny * nz + j * nz + zseg.grid;
                    let u = &slab[start..start + zseg.len];
                    let w = c * lz + zseg.weight..c * lz + zseg.weight + zseg.len;
                    let cols = t_delta[w.clone()]
                        .iter_mut()
                        .zip(t_xi[w.clone()].iter_mut())
                        .zip(t_slope[w].iter_mut());
                    for (((td, tx), ts), &v) in cols.zip(u) {
                        *td += v * delta_y;
                        *tx += v * xi_y;
                        *ts += v * slope_y;
                    }
                }
            }
        }
    }
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let mut m = Moments::default();
    for c in 0..3 {
        let w = c * lz..(c + 1) * lz;
        m.velocity[c] = delta_x * dot(&t_delta[w.clone()], &wz.monopole);
        m.gradient[c][0] = slope_x * dot(&t_xi[w.clone()], &wz.dipole);
        m.gradient[c][1] = xi_x * dot(&t_slope[w.clone()], &wz.dipole);
        m.gradient[c][2] = xi_x * dot(&t_xi[w], &wz.dipole_slope);
    }
    m.scale(dv);
    m
}

/// Add the spectrum of one Fourier-space particle to kz-plane `kz` of `[c][ky][kx]`
/// (nx * ny per component), in DFT units (the continuous transform divided by dV):
/// f_hat_c += (F_c Delta_hat + i (G_c . k) Xi_hat) / dV.
pub fn spread_plane(
    planes: &mut [Complex64],
    nx: usize,
    ny: usize,
    kz: usize,
    stencil: &FourierStencil,
    source: &Source,
    inv_dv: f64,
) {
    let [ax, ay, az] = &stencil.axes;
    let Some(zm) = az.modes.get(kz) else {
        return;
    };
    let (f, g) = (source.force, source.dipole);
    for ym in &ay.modes {
        let d_yz = ym.monopole * zm.monopole * inv_dv;
        let x_yz = ym.dipole * zm.dipole * inv_dv;
        let gk: [f64; 3] =
            std::array::from_fn(|c| g[c][1] * ym.wave_number + g[c][2] * zm.wave_number);
        let row = ym.index * nx;
        for xm in &ax.modes {
            let d = xm.monopole * d_yz;
            let x = xm.dipole * x_yz;
            let ix = Complex64::new(-x.im, x.re);
            for c in 0..3 {
                planes[c * nx * ny + row + xm.index] +=
                    d * f[c] + ix * (g[c][0] * xm.wave_number + gk[c]);
            }
        }
    }
}

/// The moments of one Fourier-space particle from the velocity spectrum of kz-plane `kz`,
/// times `weight` (2 for planes that stand for their conjugate too, else 1), where the
/// plane holds the coefficients u_k of u(x) = sum_k u_k exp(i k x):
/// V_c = Re sum u_hat_c conj(Delta_hat), W_cj = Re sum u_hat_c conj(Xi_hat) (-i k_j).
pub fn read_plane(
    planes: &[Complex64],
    nx: usize,
    ny: usize,
    kz: usize,
    stencil: &FourierStencil,
    weight: f64,
) -> Moments {
    let [ax, ay, az] = &stencil.axes;
    let mut m = Moments::default();
    let Some(zm) = az.modes.get(kz) else {
        return m;
    };
    for ym in &ay.modes {
        let d_yz = (ym.monopole * zm.monopole).conj();
        let x_yz = (ym.dipole * zm.dipole).conj();
        let row = ym.index * nx;
        let mut q_sum = [Complex64::new(0.0, 0.0); 3];
        let mut qk_x = [0.0; 3];
        for xm in &ax.modes {
            let d = xm.monopole.conj() * d_yz;
            let x = xm.dipole.conj() * x_yz;
            for c in 0..3 {
                let u = planes[c * nx * ny + row + xm.index];
                m.velocity[c] += (u * d).re;
                let q = u * x;
                q_sum[c] += q;
                qk_x[c] += xm.wave_number * q.im;
            }
        }
        for c in 0..3 {
            m.gradient[c][0] += qk_x[c];
            m.gradient[c][1] += ym.wave_number * q_sum[c].im;
            m.gradient[c][2] += zm.wave_number * q_sum[c].im;
        }
    }
    m.scale(weight);
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn torque_dipole_is_half_the_antisymmetric_tensor() {
        let s = Source::force_torque([0.0; 3], [2.0, 4.0, 6.0]);
        let m = Moments {
            velocity: [0.0; 3],
            gradient: s.dipole,
        };
        // (1/2) eps : G recovers tau / 2.
        assert_eq!(m.angular_velocity(), [1.0, 2.0, 3.0]);
    }

    #[test]
    fn incidence_lists_every_window_point_once_in_particle_order() {
        let grid = Grid::with_cells([10.0, 10.0, 10.0], [20, 20, 20]);
        let sig = [0.5, 0.4];
        let mut stencils = vec![
            RealStencil::new(&grid, [3, 3, 3], sig),
            RealStencil::new(&grid, [12, 2, 2], sig),
        ];
        stencils[0].fill(&grid, [9.8, 1.0, 1.0]);
        stencils[1].fill(&grid, [3.0, 1.0, 1.0]);
        let mut inc = SlabIncidence::new(&stencils, 20);
        inc.rebuild(&stencils, 20);
        assert_eq!(inc.slab_start[20], 7 + 20);
        for (p, s) in stencils.iter().enumerate() {
            for t in 0..s.axes[0].len() {
                let e = inc.entry_of[inc.particle_start[p] + t];
                assert_eq!(inc.entries[e], (p, t));
                let slab = (s.axes[0].start + t) % 20;
                assert!(inc.slab_start[slab] <= e && e < inc.slab_start[slab + 1]);
            }
        }
        // Slab 0 holds particle 0 (window wraps) before particle 1.
        assert_eq!(
            inc.slab(0).iter().map(|e| e.0).collect::<Vec<_>>(),
            vec![0, 1]
        );
    }
}
