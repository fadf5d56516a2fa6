//! The spectral Stokes solve of FCM (MODEL.md section 3): three real force-density
//! components go to Fourier space with real-to-complex FFTs, are projected with
//! u_hat = (I - k k^T / |k|^2) f_hat / (eta |k|^2) (the k = 0 mode and the unpaired Nyquist
//! modes set to zero), and come back with complex-to-real FFTs. The 3-D transforms are
//! built from 1-D FFTs on contiguous lines: a *slab pass* over x-planes (r2c along z, then
//! y after a slab-local transpose), a *plane pass* over kz-planes (x after a plane-local
//! transpose, the projection, the inverse along x and then y), and a slab pass back
//! (gather, c2r along z), so each pass works on data that fits in cache. Callers hook into both passes: spreading fills each real slab just
//! before its transform, interpolation reads each velocity slab just after it, and
//! Fourier-space particles touch each plane around the projection. Plans and every buffer
//! are built once; the work is split into a fixed number of blocks with their own
//! scratch, so the arithmetic of every line, and thus the result, is the same bit for bit
//! whatever the thread count.

use super::grid::Grid;
use rayon::prelude::*;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::num_complex::Complex64;
use rustfft::{Fft, FftPlanner};
use std::ops::Range;
use std::sync::Arc;

const ZERO: Complex64 = Complex64::new(0.0, 0.0);

/// Scratch of one block of the slab passes.
struct SlabWork {
    /// Three real components of one x-slab, [c][j][k].
    real: Vec<f64>,
    /// One component's half spectrum along z, [j][kz].
    lines: Vec<Complex64>,
    real_scratch: Vec<Complex64>,
    fft_scratch: Vec<Complex64>,
}

/// Scratch of one block of the plane pass: three components of one kz-plane, [c][ky][kx].
struct PlaneWork {
    planes: Vec<Complex64>,
    fft_scratch: Vec<Complex64>,
}

/// Wave numbers and scale of the Stokes projection.
#[derive(Debug, Clone)]
pub struct StokesProjection {
    /// Angular wave number of every DFT index per axis (z: the half spectrum only).
    wave_numbers: [Vec<f64>; 3],
    /// Per axis, whether the index is an unpaired Nyquist mode (zeroed).
    nyquist: [Vec<bool>; 3],
    /// 1 / (eta N): the viscosity and the normalisation of the unscaled inverse FFTs.
    scale: f64,
    /// c of the fast split's Laplacian correction: the operator is multiplied by
    /// (1 + c k^2)^2 (0 for the exact solve).
    laplacian: f64,
}

impl StokesProjection {
    fn new(grid: &Grid, viscosity: f64, laplacian: f64) -> Self {
        let lens = [grid.cells[0], grid.cells[1], grid.half_modes()];
        let modes = |axis: usize| (0..lens[axis]).map(move |i| grid.wave_number(axis, i));
        Self {
            wave_numbers: [0, 1, 2].map(|d| modes(d).map(|(k, _)| k).collect()),
            nyquist: [0, 1, 2].map(|d| modes(d).map(|(_, q)| q).collect()),
            scale: 1.0 / (viscosity * grid.points() as f64),
            laplacian,
        }
    }

    /// Project one kz-plane of the three force components, [c][ky][kx], into velocity:
    /// u_hat = (f_hat - k (k . f_hat) / |k|^2) (1 + c k^2)^2 / (eta |k|^2 N), with the k = 0 mode and
    /// the unpaired Nyquist modes set to zero.
    fn apply(&self, kz_index: usize, planes: &mut [Complex64]) {
        let [kxs, kys, kzs] = &self.wave_numbers;
        let (nx, ny) = (kxs.len(), kys.len());
        if self.nyquist[2][kz_index] {
            planes.fill(ZERO);
            return;
        }
        let kz = kzs[kz_index];
        let nyquist_x = self.nyquist[0].iter().position(|&q| q);
        let (p0, rest) = planes.split_at_mut(nx * ny);
        let (p1, p2) = rest.split_at_mut(nx * ny);
        for (ky_index, &ky) in kys.iter().enumerate() {
            let row = ky_index * nx..(ky_index + 1) * nx;
            let (r0, r1, r2) = (&mut p0[row.clone()], &mut p1[row.clone()], &mut p2[row]);
            if self.nyquist[1][ky_index] {
                r0.fill(ZERO);
                r1.fill(ZERO);
                r2.fill(ZERO);
                continue;
            }
            let k2_yz = ky * ky + kz * kz;
            let (c, scale) = (self.laplacian, self.scale);
            // Branch-free over kx so the loop vectorises: 1 / max(k^2, MIN_POSITIVE) is
            // finite everywhere, and the origin (index 0 on every axis, the one mode with
            // k = 0) is zeroed after.
            for (((f0, f1), f2), &kx) in
                r0.iter_mut().zip(r1.iter_mut()).zip(r2.iter_mut()).zip(kxs)
            {
                let k2 = kx * kx + k2_yz;
                let inv_k2 = 1.0 / k2.max(f64::MIN_POSITIVE);
                let correction = 1.0 + c * k2;
                let s = scale * inv_k2 * correction * correction;
                let d_re = (f0.re * kx + f1.re * ky + f2.re * kz) * inv_k2;
                let d_im = (f0.im * kx + f1.im * ky + f2.im * kz) * inv_k2;
                *f0 = Complex64::new((f0.re - d_re * kx) * s, (f0.im - d_im * kx) * s);
                *f1 = Complex64::new((f1.re - d_re * ky) * s, (f1.im - d_im * ky) * s);
                *f2 = Complex64::new((f2.re - d_re * kz) * s, (f2.im - d_im * kz) * s);
            }
            if k2_yz == 0.0 {
                r0[0] = ZERO;
                r1[0] = ZERO;
                r2[0] = ZERO;
            }
            if let Some(i) = nyquist_x {
                r0[i] = ZERO;
                r1[i] = ZERO;
                r2[i] = ZERO;
            }
        }
    }
}

/// FFT plans, spectra and scratch of the spectral Stokes solve on one grid: three field
/// components with the Stokes projection, or one component and none (`RealFft3d`).
pub struct SpectralStokes {
    grid: Grid,
    components: usize,
    projection: Option<StokesProjection>,
    r2c: Arc<dyn RealToComplex<f64>>,
    c2r: Arc<dyn ComplexToReal<f64>>,
    fft_y: Arc<dyn Fft<f64>>,
    ifft_y: Arc<dyn Fft<f64>>,
    fft_x: Arc<dyn Fft<f64>>,
    ifft_x: Arc<dyn Fft<f64>>,
    /// Spectra after the slab pass, [i][c][kz][ky] (x not yet transformed).
    slab_store: Vec<Complex64>,
    /// Spectra after the plane pass, [kz][c][i][ky] (x transformed back).
    plane_store: Vec<Complex64>,
    slab_work: Vec<SlabWork>,
    plane_work: Vec<PlaneWork>,
    slabs_per_block: usize,
    planes_per_block: usize,
}

impl SpectralStokes {
    /// Plan the transforms and allocate every buffer for `grid`, split into about
    /// `blocks` blocks per pass.
    pub fn new(grid: &Grid, viscosity: f64, laplacian: f64, blocks: usize) -> Self {
        Self::with_components(
            grid,
            3,
            Some(StokesProjection::new(grid, viscosity, laplacian)),
            blocks,
        )
    }

    fn with_components(
        grid: &Grid,
        components: usize,
        projection: Option<StokesProjection>,
        blocks: usize,
    ) -> Self {
        let [nx, ny, nz] = grid.cells;
        let nzc = grid.half_modes();
        let mut real_planner = RealFftPlanner::<f64>::new();
        let r2c = real_planner.plan_fft_forward(nz);
        let c2r = real_planner.plan_fft_inverse(nz);
        let mut planner = FftPlanner::<f64>::new();
        let fft_y = planner.plan_fft_forward(ny);
        let ifft_y = planner.plan_fft_inverse(ny);
        let fft_x = planner.plan_fft_forward(nx);
        let ifft_x = planner.plan_fft_inverse(nx);
        let slabs_per_block = nx.div_ceil(blocks.clamp(1, nx));
        let planes_per_block = nzc.div_ceil(blocks.clamp(1, nzc));
        let real_scratch_len = r2c.get_scratch_len().max(c2r.get_scratch_len());
        let slab_fft_scratch = fft_y.get_inplace_scratch_len();
        let plane_fft_scratch = fft_x
            .get_inplace_scratch_len()
            .max(ifft_x.get_inplace_scratch_len())
            .max(ifft_y.get_inplace_scratch_len());
        let slab_work = (0..nx.div_ceil(slabs_per_block))
            .map(|_| SlabWork {
                real: vec![0.0; components * ny * nz],
                lines: vec![ZERO; ny * nzc],
                real_scratch: vec![ZERO; real_scratch_len],
                fft_scratch: vec![ZERO; slab_fft_scratch],
            })
            .collect();
        let plane_work = (0..nzc.div_ceil(planes_per_block))
            .map(|_| PlaneWork {
                planes: vec![ZERO; components * nx * ny],
                fft_scratch: vec![ZERO; plane_fft_scratch],
            })
            .collect();
        Self {
            grid: grid.clone(),
            components,
            projection,
            r2c,
            c2r,
            fft_y,
            ifft_y,
            fft_x,
            ifft_x,
            slab_store: vec![ZERO; components * nx * nzc * ny],
            plane_store: vec![ZERO; components * nx * nzc * ny],
            slab_work,
            plane_work,
            slabs_per_block,
            planes_per_block,
        }
    }

    /// Number of blocks of the slab passes and the x-slabs in each (the last may be short).
    pub fn slab_blocks(&self) -> (usize, usize) {
        (self.slab_work.len(), self.slabs_per_block)
    }

    /// Number of blocks of the plane pass and the kz-planes in each.
    pub fn plane_blocks(&self) -> (usize, usize) {
        (self.plane_work.len(), self.planes_per_block)
    }

    /// Bytes held in spectra and scratch.
    pub fn memory_bytes(&self) -> usize {
        let c = std::mem::size_of::<Complex64>();
        let slab: usize = self
            .slab_work
            .iter()
            .map(|w| {
                8 * w.real.len() + c * (w.lines.len() + w.real_scratch.len() + w.fft_scratch.len())
            })
            .sum();
        let plane: usize = self
            .plane_work
            .iter()
            .map(|w| c * (w.planes.len() + w.fft_scratch.len()))
            .sum();
        c * (self.slab_store.len() + self.plane_store.len()) + slab + plane
    }

    /// One Stokes solve. `spread(i, slab)` adds the force density of x-slab `i` into the
    /// zeroed real slab `[c][j][k]`; `spread_spectral(kz, planes)` adds Fourier-space
    /// sources to the plane `[c][ky][kx]` (DFT scaling: sum over grid points);
    /// `read_spectral(kz, planes, out)` reads the velocity spectrum of the plane (scaled so
    /// that the inverse is the plain sum over modes divided by nothing further);
    /// `read(i, slab, out)` reads the real velocity slab `[c][j][k]`. The `out` of each
    /// reader is the caller's accumulator for the block that holds the slab or plane:
    /// `plane_out.len()` and `slab_out.len()` must equal the block counts.
    #[allow(clippy::too_many_arguments)]
    pub fn solve<SP, PS, PR, SR, OP, OS>(
        &mut self,
        spread: &SP,
        spread_spectral: &PS,
        read_spectral: &PR,
        plane_out: &mut [OP],
        read: &SR,
        slab_out: &mut [OS],
    ) where
        SP: Fn(usize, &mut [f64]) + Sync,
        PS: Fn(usize, &mut [Complex64]) + Sync,
        PR: Fn(usize, &[Complex64], &mut OP) + Sync,
        SR: Fn(usize, &[f64], &mut OS) + Sync,
        OP: Send,
        OS: Send,
    {
        self.forward_slabs(spread);
        self.plane_pass(spread_spectral, read_spectral, plane_out, 0);
        self.inverse_slabs(read, slab_out);
    }

    /// The first part of a Stokes solve with held particles (see `Fcm`'s held block):
    /// the slab pass and the plane pass of `solve`, except that the first `deferred`
    /// kz-planes stop after their Fourier-space reads, projected but not transformed
    /// back, so that sources computed from those reads can still be added by
    /// `finish_deferred` before `finish`.
    pub fn begin_deferred<SP, PS, PR, OP>(
        &mut self,
        spread: &SP,
        spread_spectral: &PS,
        read_spectral: &PR,
        plane_out: &mut [OP],
        deferred: usize,
    ) where
        SP: Fn(usize, &mut [f64]) + Sync,
        PS: Fn(usize, &mut [Complex64]) + Sync,
        PR: Fn(usize, &[Complex64], &mut OP) + Sync,
        OP: Send,
    {
        self.forward_slabs(spread);
        self.plane_pass(spread_spectral, read_spectral, plane_out, deferred);
    }

    /// Add further Fourier-space sources to the first `deferred` kz-planes left by
    /// `begin_deferred`: `spread_more(kz, planes)` fills a zeroed plane, which is projected,
    /// read by `read_more(kz, planes, out)` (the velocity of the added sources alone: the
    /// reader adds to what the first reads left) and added to the stored plane, which is
    /// then transformed back along x and y.
    pub fn finish_deferred<PS, PR, OP>(
        &mut self,
        spread_more: &PS,
        read_more: &PR,
        plane_out: &mut [OP],
        deferred: usize,
    ) where
        PS: Fn(usize, &mut [Complex64]) + Sync,
        PR: Fn(usize, &[Complex64], &mut OP) + Sync,
        OP: Send,
    {
        let [nx, ny, _] = self.grid.cells;
        let plane_len = self.components * nx * ny;
        let (ifft_x, ifft_y) = (&self.ifft_x, &self.ifft_y);
        let projection = &self.projection;
        let per_block = self.planes_per_block;
        self.plane_store
            .par_chunks_mut(per_block * plane_len)
            .zip(self.plane_work.par_iter_mut())
            .zip(plane_out.par_iter_mut())
            .enumerate()
            .for_each(|(block, ((chunk, work), acc))| {
                for (local, stored) in chunk.chunks_mut(plane_len).enumerate() {
                    let kz = block * per_block + local;
                    if kz >= deferred {
                        break;
                    }
                    work.planes.fill(ZERO);
                    spread_more(kz, &mut work.planes);
                    if let Some(projection) = projection {
                        projection.apply(kz, &mut work.planes);
                    }
                    read_more(kz, &work.planes, acc);
                    for (plane, first) in work.planes.iter_mut().zip(stored.iter()) {
                        *plane += first;
                    }
                    transform_back(work, stored, [nx, ny], ifft_x.as_ref(), ifft_y.as_ref());
                }
            });
    }

    /// The slab pass back that ends a solve begun by `begin_deferred`.
    pub fn finish<SR, OS>(&mut self, read: &SR, slab_out: &mut [OS])
    where
        SR: Fn(usize, &[f64], &mut OS) + Sync,
        OS: Send,
    {
        self.inverse_slabs(read, slab_out);
    }

    /// Slab pass forward: spread, r2c along z, transpose, FFT along y.
    fn forward_slabs<SP: Fn(usize, &mut [f64]) + Sync>(&mut self, spread: &SP) {
        let [_, ny, nz] = self.grid.cells;
        let nzc = self.grid.half_modes();
        let slab_len = self.components * nzc * ny;
        let (r2c, fft_y) = (&self.r2c, &self.fft_y);
        self.slab_store
            .par_chunks_mut(self.slabs_per_block * slab_len)
            .zip(self.slab_work.par_iter_mut())
            .enumerate()
            .for_each(|(block, (chunk, work))| {
                for (local, slab) in chunk.chunks_mut(slab_len).enumerate() {
                    let i = block * self.slabs_per_block + local;
                    work.real.fill(0.0);
                    spread(i, &mut work.real);
                    for (c, spectrum) in slab.chunks_mut(nzc * ny).enumerate() {
                        let real = &mut work.real[c * ny * nz..(c + 1) * ny * nz];
                        for (line_in, line_out) in
                            real.chunks_mut(nz).zip(work.lines.chunks_mut(nzc))
                        {
                            r2c.process_with_scratch(line_in, line_out, &mut work.real_scratch)
                                .expect("r2c buffers are sized from the plan");
                        }
                        transpose(&work.lines, nzc, spectrum, ny, nzc);
                        fft_y.process_with_scratch(spectrum, &mut work.fft_scratch);
                    }
                }
            });
    }

    /// Plane pass: gather a kz-plane, FFT along x, Fourier-space sources, projection,
    /// Fourier-space reads, inverse FFT along x, store. The first `deferred` planes are
    /// stored after the reads, [c][ky][kx], for `finish_deferred`.
    fn plane_pass<PS, PR, OP>(
        &mut self,
        spread_spectral: &PS,
        read_spectral: &PR,
        out: &mut [OP],
        deferred: usize,
    ) where
        PS: Fn(usize, &mut [Complex64]) + Sync,
        PR: Fn(usize, &[Complex64], &mut OP) + Sync,
        OP: Send,
    {
        assert_eq!(
            out.len(),
            self.plane_work.len(),
            "one accumulator per plane block"
        );
        let [nx, ny, _] = self.grid.cells;
        let nzc = self.grid.half_modes();
        let components = self.components;
        let plane_len = components * nx * ny;
        let slab_store = &self.slab_store;
        let (fft_x, ifft_x, ifft_y) = (&self.fft_x, &self.ifft_x, &self.ifft_y);
        let projection = &self.projection;
        self.plane_store
            .par_chunks_mut(self.planes_per_block * plane_len)
            .zip(self.plane_work.par_iter_mut())
            .zip(out.par_iter_mut())
            .enumerate()
            .for_each(|(block, ((chunk, work), acc))| {
                for (local, stored) in chunk.chunks_mut(plane_len).enumerate() {
                    let kz = block * self.planes_per_block + local;
                    for c in 0..components {
                        let plane = &mut work.planes[c * nx * ny..(c + 1) * nx * ny];
                        // plane[ky][i] = slab_store[i][c][kz][ky]
                        let first = (c * nzc + kz) * ny;
                        transpose(&slab_store[first..], components * nzc * ny, plane, nx, ny);
                        fft_x.process_with_scratch(plane, &mut work.fft_scratch);
                    }
                    spread_spectral(kz, &mut work.planes);
                    if let Some(projection) = projection {
                        projection.apply(kz, &mut work.planes);
                    }
                    read_spectral(kz, &work.planes, acc);
                    if kz < deferred {
                        stored.copy_from_slice(&work.planes);
                        continue;
                    }
                    transform_back(work, stored, [nx, ny], ifft_x.as_ref(), ifft_y.as_ref());
                }
            });
    }

    /// Slab pass back: gather rows, inverse FFT along y, transpose, c2r along z, read.
    fn inverse_slabs<SR, OS>(&mut self, read: &SR, out: &mut [OS])
    where
        SR: Fn(usize, &[f64], &mut OS) + Sync,
        OS: Send,
    {
        assert_eq!(
            out.len(),
            self.slab_work.len(),
            "one accumulator per slab block"
        );
        let [nx, ny, nz] = self.grid.cells;
        let nzc = self.grid.half_modes();
        let plane_store = &self.plane_store;
        let c2r = &self.c2r;
        let spb = self.slabs_per_block;
        let nz_even = nz % 2 == 0;
        self.slab_work
            .par_iter_mut()
            .zip(out.par_iter_mut())
            .enumerate()
            .for_each(|(block, (work, acc))| {
                for i in block * spb..((block + 1) * spb).min(nx) {
                    for c in 0..self.components {
                        // lines[j][kz] = plane_store[kz][c][i][j]
                        let first = (c * nx + i) * ny;
                        transpose(
                            &plane_store[first..],
                            self.components * nx * ny,
                            &mut work.lines,
                            nzc,
                            ny,
                        );
                        let real = &mut work.real[c * ny * nz..(c + 1) * ny * nz];
                        for (line_in, line_out) in
                            work.lines.chunks_mut(nzc).zip(real.chunks_mut(nz))
                        {
                            // The DC (and even-length Nyquist) entries of a real line's
                            // spectrum are real; clear the round-off in their imaginary part.
                            line_in[0].im = 0.0;
                            if nz_even {
                                line_in[nzc - 1].im = 0.0;
                            }
                            c2r.process_with_scratch(line_in, line_out, &mut work.real_scratch)
                                .expect("c2r buffers are sized from the plan");
                        }
                    }
                    read(i, &work.real, acc);
                }
            });
    }
}

/// A 3-D real-to-complex FFT and its inverse on one field, through the same slab and
/// plane passes as the Stokes solve (without the projection): the FFT pair the solver is
/// made of, for benchmarks against FFTW and for diagnostics.
pub struct RealFft3d {
    inner: SpectralStokes,
}

impl RealFft3d {
    /// Plans and buffers for a grid of `cells` (C order, z fastest), in about `blocks`
    /// blocks per pass.
    pub fn new(cells: [usize; 3], blocks: usize) -> Self {
        let grid = Grid::with_cells([1.0; 3], cells);
        Self {
            inner: SpectralStokes::with_components(&grid, 1, None, blocks),
        }
    }

    /// Number of x-slab blocks, the length `round_trip` expects of `out`.
    pub fn blocks(&self) -> usize {
        self.inner.slab_blocks().0
    }

    /// Forward r2c then inverse c2r of `input` (nx * ny * nz values), unnormalised:
    /// `read(i, slab, out)` receives x-slab i of N * input, [j][k], with the accumulator
    /// of its block.
    pub fn round_trip<O, R>(&mut self, input: &[f64], read: &R, out: &mut [O])
    where
        O: Send,
        R: Fn(usize, &[f64], &mut O) + Sync,
    {
        let [_, ny, nz] = self.inner.grid.cells;
        let slab = ny * nz;
        let mut none = vec![(); self.inner.plane_blocks().0];
        self.inner.solve(
            &|i, real: &mut [f64]| real.copy_from_slice(&input[i * slab..(i + 1) * slab]),
            &|_, _| {},
            &|_, _, _: &mut ()| {},
            &mut none,
            read,
            out,
        );
    }
}

/// The inverse x transform of a projected plane, [c][ky][kx] in `work`, transposed into
/// `stored`, [c][i][ky], and the inverse y transform of its rows there while they are in
/// cache (the slab pass back then only gathers them).
fn transform_back(
    work: &mut PlaneWork,
    stored: &mut [Complex64],
    [nx, ny]: [usize; 2],
    ifft_x: &dyn Fft<f64>,
    ifft_y: &dyn Fft<f64>,
) {
    for (c, dst) in stored.chunks_mut(nx * ny).enumerate() {
        let plane = &mut work.planes[c * nx * ny..(c + 1) * nx * ny];
        ifft_x.process_with_scratch(plane, &mut work.fft_scratch);
        transpose(plane, nx, dst, ny, nx);
        ifft_y.process_with_scratch(dst, &mut work.fft_scratch);
    }
}

/// dst[c][r] = src[r * stride + c] for r < rows, c < cols: the transpose of a `rows x cols`
/// matrix whose rows start `stride` apart in `src` into the row-major `cols x rows` `dst`,
/// by 4 x 4 tiles (each tile's source rows are read while their cache lines are in flight
/// together, and its columns written as contiguous runs), then the edges.
fn transpose(src: &[Complex64], stride: usize, dst: &mut [Complex64], rows: usize, cols: usize) {
    const TILE: usize = 4;
    assert!(cols <= stride && dst.len() == rows * cols);
    assert!(rows == 0 || src.len() >= (rows - 1) * stride + cols);
    let (full_rows, full_cols) = (rows / TILE * TILE, cols / TILE * TILE);
    // The edges outside whole tiles, element by element.
    let by_element = |dst: &mut [Complex64], rows_in: Range<usize>, cols_in: Range<usize>| {
        for r in rows_in {
            for c in cols_in.clone() {
                dst[c * rows + r] = src[r * stride + c];
            }
        }
    };
    for r0 in (0..full_rows).step_by(TILE) {
        for c0 in (0..full_cols).step_by(TILE) {
            let mut tile = [[ZERO; TILE]; TILE];
            for r in 0..TILE {
                let row = &src[(r0 + r) * stride + c0..][..TILE];
                for c in 0..TILE {
                    tile[c][r] = row[c];
                }
            }
            for (c, column) in tile.iter().enumerate() {
                dst[(c0 + c) * rows + r0..][..TILE].copy_from_slice(column);
            }
        }
        by_element(dst, r0..r0 + TILE, full_cols..cols);
    }
    by_element(dst, full_rows..rows, 0..cols);
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// A single Fourier mode of force, f = e_x cos(2 pi y / L), is divergence-free and gets
    /// u = f / (eta k^2) back exactly.
    #[test]
    fn shear_wave_is_returned_with_the_stokes_factor() {
        let grid = Grid::with_cells([4.0, 5.0, 6.0], [8, 10, 9]);
        let eta = 0.7;
        let mut solver = SpectralStokes::new(&grid, eta, 0.0, 3);
        let k = 2.0 * PI / 5.0;
        let [_, ny, nz] = grid.cells;
        let spread = |_: usize, slab: &mut [f64]| {
            for j in 0..ny {
                let value = (k * j as f64 * grid.spacing[1]).cos();
                slab[j * nz..(j + 1) * nz].fill(value);
            }
        };
        let (blocks, spb) = solver.slab_blocks();
        let mut max_err = vec![0.0f64; blocks];
        let read = |i: usize, slab: &[f64], err: &mut f64| {
            let _ = i;
            for j in 0..ny {
                let expected = (k * j as f64 * grid.spacing[1]).cos() / (eta * k * k);
                for z in 0..nz {
                    *err = err.max((slab[j * nz + z] - expected).abs());
                    *err = err.max(slab[ny * nz + j * nz + z].abs());
                    *err = err.max(slab[2 * ny * nz + j * nz + z].abs());
                }
            }
        };
        let mut plane_out = vec![(); solver.plane_blocks().0];
        solver.solve(
            &spread,
            &|_, _| {},
            &|_, _, _: &mut ()| {},
            &mut plane_out,
            &read,
            &mut max_err,
        );
        assert!(spb >= 1);
        let worst = max_err.iter().cloned().fold(0.0, f64::max);
        assert!(worst < 1e-13, "max error {worst}");
    }

    #[test]
    fn real_fft_round_trip_scales_by_the_point_count() {
        let cells = [6, 10, 9];
        let n: usize = cells.iter().product();
        let input: Vec<f64> = (0..n).map(|v| ((v * 7919) % 113) as f64 - 56.0).collect();
        let mut fft = RealFft3d::new(cells, 4);
        let mut worst = vec![0.0f64; fft.blocks()];
        let slab = cells[1] * cells[2];
        let read = |i: usize, out: &[f64], err: &mut f64| {
            for (o, x) in out.iter().zip(&input[i * slab..(i + 1) * slab]) {
                *err = err.max((o / n as f64 - x).abs());
            }
        };
        fft.round_trip(&input, &read, &mut worst);
        assert!(worst.iter().cloned().fold(0.0, f64::max) < 1e-12);
    }

    #[test]
    fn transpose_round_trips() {
        // Shapes with and without whole 4 x 4 tiles.
        for (rows, cols) in [(5, 7), (8, 12), (3, 2), (20, 41)] {
            let src: Vec<Complex64> = (0..rows * cols)
                .map(|v| Complex64::new(v as f64, -(v as f64)))
                .collect();
            let mut t = vec![ZERO; rows * cols];
            let mut back = vec![ZERO; rows * cols];
            transpose(&src, cols, &mut t, rows, cols);
            // Element (row 2, column 1) of the source is (row 1, column 2) of the result.
            assert_eq!(t[rows + 2], src[2 * cols + 1]);
            transpose(&t, rows, &mut back, cols, rows);
            assert_eq!(src, back, "{rows} x {cols}");
        }
    }

    /// Rows `stride` apart: the matrix is read out of a wider one, as the gathers of the
    /// plane pass and the slab pass back read one component's plane out of a store.
    #[test]
    fn strided_transpose_reads_every_stride_th_row() {
        let (rows, cols, stride) = (9, 6, 10);
        let src: Vec<Complex64> = (0..rows * stride)
            .map(|v| Complex64::new(v as f64, 0.5 * v as f64))
            .collect();
        let mut t = vec![ZERO; rows * cols];
        transpose(
            &src[..(rows - 1) * stride + cols],
            stride,
            &mut t,
            rows,
            cols,
        );
        for r in 0..rows {
            for c in 0..cols {
                assert_eq!(t[c * rows + r], src[r * stride + c]);
            }
        }
    }
}
