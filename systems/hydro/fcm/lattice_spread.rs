//! Fourier-space spreading and reading of particles that fill a lattice (docs/fcm.md
//! section 2, "Held pillars on a lattice"). For particles of one radius at
//! x_p = x_0 + c_p . (L / n), every mode k = 2 pi m / L carries the phase
//! exp(-i k.(x_p - x_0)) = exp(-2 pi i (m mod n).c_p / n), so the spectrum of all of them,
//! sum_p s_p Delta_hat_p(k), is Delta_hat_0(k) times the lattice DFT of their sources at the
//! class m mod n: one particle's modes and a DFT over the cells, instead of every
//! particle's modes. Reading is the adjoint: each class sums its modes against
//! particle 0's factors, and the inverse lattice DFT gives every particle's moments.

use super::held_lattice::{Lattice, LatticeFft};
use super::spread::{FourierStencil, Moments, Source};
use crate::Vec3;
use rustfft::num_complex::Complex64;

/// Channels of a source or a read: 3 force (velocity) and 9 dipole (gradient) entries.
const CHANNELS: usize = 12;

/// Particles of one Fourier stencil shape filling a lattice, in storage axes.
pub(super) struct FourierLattice {
    /// The lattice, its particles in the order of `held`.
    lattice: Lattice,
    /// The Fourier stencil index of each of the lattice's particles.
    held: Vec<usize>,
    /// The Fourier stencil index of the particle in each flat cell (cell 0 first).
    members: Vec<usize>,
    /// The cell of each Fourier stencil index, if it is a member.
    cell_of: Vec<Option<usize>>,
    /// Per storage axis, the lattice class (m mod n) of each mode of a member's stencil.
    classes: [Vec<usize>; 3],
    fft: LatticeFft,
    /// Whether the members' current positions are on the lattice; when not, they are
    /// spread and read one by one.
    on_lattice: bool,
}

impl FourierLattice {
    /// The particles of Fourier stencils `held[h]` (among `fourier_count`) on `lattice`
    /// (storage axes), whose stencils share the shape of `stencil`.
    pub fn new(
        lattice: Lattice,
        held: Vec<usize>,
        fourier_count: usize,
        stencil: &FourierStencil,
    ) -> Self {
        let mut members = vec![0; held.len()];
        let mut cell_of = vec![None; fourier_count];
        for (h, &f) in held.iter().enumerate() {
            members[lattice.cell(h)] = f;
            cell_of[f] = Some(lattice.cell(h));
        }
        let counts = lattice.counts;
        let classes = [0, 1, 2].map(|d| {
            let modes = &stencil.axes[d].modes;
            // Modes -M..=M, or 0..=M on the half-spectrum axis (z).
            let low = if d == 2 {
                0
            } else {
                -((modes.len() as i64 - 1) / 2)
            };
            (0..modes.len())
                .map(|i| (low + i as i64).rem_euclid(counts[d] as i64) as usize)
                .collect()
        });
        Self {
            lattice,
            held,
            members,
            cell_of,
            classes,
            fft: LatticeFft::new(counts),
            on_lattice: true,
        }
    }

    /// Check that the members, at storage positions `position(f)` in a box of
    /// `lengths`, still fill the lattice as they did; they are spread as the lattice
    /// only then.
    pub fn place(&mut self, position: impl Fn(usize) -> [f64; 3], lengths: [f64; 3]) {
        let positions: Vec<Vec3> = self.held.iter().map(|&f| position(f).into()).collect();
        self.on_lattice = Lattice::detect(&positions, lengths).as_ref() == Some(&self.lattice);
    }

    /// This lattice, when its members are on it (spread and read as one).
    pub fn placed(&self) -> Option<&Self> {
        self.on_lattice.then_some(self)
    }

    /// The cell of Fourier stencil `f`, if it is a member.
    pub fn cell(&self, f: usize) -> Option<usize> {
        self.cell_of[f]
    }

    /// Members in cell order.
    pub fn members(&self) -> &[usize] {
        &self.members
    }

    fn class(&self, ix: usize, iy: usize, iz: usize) -> usize {
        let [_, n1, n2] = self.lattice.counts;
        (self.classes[0][ix] * n1 + self.classes[1][iy]) * n2 + self.classes[2][iz]
    }

    /// Add to kz-plane `kz` of `[c][ky][kx]` the spectrum of the members whose sources
    /// are `sources[cell]` (storage axes), with the stencils of `stencils` (member 0's
    /// factors), in DFT units as `spread::spread_plane`.
    pub fn spread_plane(
        &self,
        planes: &mut [Complex64],
        [nx, ny]: [usize; 2],
        kz: usize,
        stencils: &[FourierStencil],
        sources: &[Source],
        inv_dv: f64,
    ) {
        let stencil = &stencils[self.members[0]];
        let [ax, ay, az] = &stencil.axes;
        let Some(zm) = az.modes.get(kz) else {
            return;
        };
        let cells = self.members.len();
        let mut channels = vec![Complex64::default(); CHANNELS * cells];
        for (cell, source) in sources.iter().enumerate() {
            for c in 0..3 {
                channels[c * cells + cell].re = source.force[c];
                for j in 0..3 {
                    channels[(3 + 3 * c + j) * cells + cell].re = source.dipole[c][j];
                }
            }
        }
        for channel in channels.chunks_mut(cells) {
            self.fft.run(channel, false);
        }
        let at = |channel: usize, class: usize| channels[channel * cells + class];
        for (iy, ym) in ay.modes.iter().enumerate() {
            let d_yz = ym.monopole * zm.monopole * inv_dv;
            let x_yz = ym.dipole * zm.dipole * inv_dv;
            let row = ym.index * nx;
            for (ix, xm) in ax.modes.iter().enumerate() {
                let class = self.class(ix, iy, kz);
                let d = xm.monopole * d_yz;
                let x = xm.dipole * x_yz;
                let i_x = Complex64::new(-x.im, x.re);
                for c in 0..3 {
                    let gk = at(3 + 3 * c, class) * xm.wave_number
                        + at(4 + 3 * c, class) * ym.wave_number
                        + at(5 + 3 * c, class) * zm.wave_number;
                    planes[c * nx * ny + row + xm.index] += d * at(c, class) + i_x * gk;
                }
            }
        }
    }

    /// The moments of every member (`emit(f, moments)`, f its Fourier stencil index)
    /// from the velocity spectrum of kz-plane `kz`, times `weight`, as
    /// `spread::read_plane` gives them one by one.
    pub fn read_plane(
        &self,
        planes: &[Complex64],
        [nx, ny]: [usize; 2],
        kz: usize,
        stencils: &[FourierStencil],
        weight: f64,
        mut emit: impl FnMut(usize, Moments),
    ) {
        let stencil = &stencils[self.members[0]];
        let [ax, ay, az] = &stencil.axes;
        let Some(zm) = az.modes.get(kz) else {
            for &f in &self.members {
                emit(f, Moments::default());
            }
            return;
        };
        let cells = self.members.len();
        // Per class: sum u_c conj(Delta_hat_0) and sum (-i k_j) u_c conj(Xi_hat_0).
        let mut channels = vec![Complex64::default(); CHANNELS * cells];
        for (iy, ym) in ay.modes.iter().enumerate() {
            let d_yz = (ym.monopole * zm.monopole).conj();
            let x_yz = (ym.dipole * zm.dipole).conj();
            let row = ym.index * nx;
            for (ix, xm) in ax.modes.iter().enumerate() {
                let class = self.class(ix, iy, kz);
                let d = xm.monopole.conj() * d_yz;
                let x = xm.dipole.conj() * x_yz;
                let k = [xm.wave_number, ym.wave_number, zm.wave_number];
                for c in 0..3 {
                    let u = planes[c * nx * ny + row + xm.index];
                    channels[c * cells + class] += u * d;
                    let minus_i_q = u * x * Complex64::new(0.0, -1.0);
                    for (j, &k_j) in k.iter().enumerate() {
                        channels[(3 + 3 * c + j) * cells + class] += minus_i_q * k_j;
                    }
                }
            }
        }
        for channel in channels.chunks_mut(cells) {
            self.fft.run(channel, true);
        }
        for (cell, &f) in self.members.iter().enumerate() {
            let mut m = Moments::default();
            for c in 0..3 {
                m.velocity[c] = weight * channels[c * cells + cell].re;
                for j in 0..3 {
                    m.gradient[c][j] = weight * channels[(3 + 3 * c + j) * cells + cell].re;
                }
            }
            emit(f, m);
        }
    }
}
