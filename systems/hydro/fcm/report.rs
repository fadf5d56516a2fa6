//! What an FCM backend resolved its settings to, for `wormsim check` and for output
//! metadata: grid, spacings, the stencil of every distinct radius and the memory held.

use super::fast::SigmaChoice;
use super::fast_sigma::SolveCost;
use std::fmt;

/// How one distinct particle radius is spread and read back.
#[derive(Debug, Clone, PartialEq)]
pub struct RadiusReport {
    pub radius: f64,
    /// Particles with this radius.
    pub count: usize,
    /// Widths of the monopole and dipole envelopes on the grid: sigma_D = a / sqrt(pi) and
    /// sigma_X = a / (6 sqrt(pi))^(1/3) (exact), or the wide Sigma_p for both (fast).
    pub sigma_monopole: f64,
    pub sigma_dipole: f64,
    /// Real-space window half-width in cells per axis (the window is clipped to the box).
    pub half_width_cells: [usize; 3],
    /// Fourier-space half-width in modes per axis, when this radius is spread on the
    /// spectrum; None when it is spread on the grid.
    pub fourier_modes: Option<[usize; 3]>,
}

/// The fast split's resolved widths and cutoff (method Fast).
#[derive(Debug, Clone, PartialEq)]
pub struct FastReport {
    pub accuracy: f64,
    /// Wide width Sigma of the smallest particle and c = (Sigma^2 - sigma_D^2) / 2.
    pub sigma: f64,
    pub laplacian: f64,
    /// Required Sigma / dx.
    pub sigma_over_spacing: f64,
    /// Pair cutoff of two smallest particles.
    pub smallest_cutoff: f64,
    /// How Sigma was chosen, and the modelled cost of one solve.
    pub choice: SigmaChoice,
    pub modelled: SolveCost,
}

/// The resolved numerical setup of an FCM backend.
#[derive(Debug, Clone, PartialEq)]
pub struct FcmReport {
    pub cells: [usize; 3],
    pub spacing: [f64; 3],
    pub box_lengths: [f64; 3],
    pub gaussian_tolerance: f64,
    /// The fast split, None for the exact method.
    pub fast: Option<FastReport>,
    pub radii: Vec<RadiusReport>,
    /// The stresslet tolerance in force, None without stresslets.
    pub stresslets: Option<f64>,
    /// Whether a `Bdf2` step carries the stresslets as its own unknowns.
    pub stresslets_in_step: bool,
    /// Grid points and Fourier modes touched when every particle is spread once (the
    /// same count again is read back).
    pub spread_points: usize,
    pub spread_modes: usize,
    /// Work blocks of the slab and plane passes (fixed; results do not depend on threads).
    pub blocks: [usize; 2],
    pub memory_bytes: usize,
    /// The particles held inside each solve, if any (`Mobility::hold_in_solve`).
    pub held: Option<HeldReport>,
}

/// How the held particles are held inside each solve.
#[derive(Debug, Clone, PartialEq)]
pub struct HeldReport {
    pub count: usize,
    /// The lattice they fill (cells along x, y, z), if they do.
    pub lattice: Option<[usize; 3]>,
    /// Unit solves that build G_hh (once per run; 6 per particle, 11 when rigid).
    pub unit_solves: usize,
}

impl fmt::Display for FcmReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let [nx, ny, nz] = self.cells;
        let [lx, ly, lz] = self.box_lengths;
        match &self.fast {
            None => writeln!(
                f,
                "FCM (triply periodic, spectral Stokes solve; exact method)"
            )?,
            Some(fast) => {
                writeln!(
                    f,
                    "FCM (triply periodic, spectral Stokes solve; fast split for accuracy {:e})",
                    fast.accuracy
                )?;
                writeln!(
                    f,
                    "  fast split   Sigma {:.5} (Sigma/dx >= {:.4}), Laplacian c {:.5}, pair cutoff {:.4} (smallest pair)",
                    fast.sigma, fast.sigma_over_spacing, fast.laplacian, fast.smallest_cutoff
                )?;
                let choice = match fast.choice {
                    SigmaChoice::Given => "given (fast_sigma)",
                    SigmaChoice::FromCells => "the narrowest the given cells resolve",
                    SigmaChoice::Cheapest => "the cheapest modelled solve",
                };
                writeln!(
                    f,
                    "  Sigma        {choice}: {:.0} grid points + {} x {:.0} image pairs",
                    fast.modelled.grid_points, fast.modelled.pair_cost, fast.modelled.image_pairs
                )?;
            }
        }
        writeln!(f, "  box          {lx} x {ly} x {lz}")?;
        writeln!(
            f,
            "  grid         {nx} x {ny} x {nz} cells ({} points)",
            nx * ny * nz
        )?;
        writeln!(
            f,
            "  spacing      dx = {:.6}, dy = {:.6}, dz = {:.6}",
            self.spacing[0], self.spacing[1], self.spacing[2]
        )?;
        writeln!(
            f,
            "  truncation   Gaussians cut below {:e} of peak",
            self.gaussian_tolerance
        )?;
        for r in &self.radii {
            let [hx, hy, hz] = r.half_width_cells;
            write!(
                f,
                "  radius {:<8} x{:<5} envelopes {:.5} and {:.5}, ",
                concise(r.radius),
                r.count,
                r.sigma_monopole,
                r.sigma_dipole
            )?;
            match r.fourier_modes {
                Some([mx, my, mz]) => writeln!(
                    f,
                    "spread in Fourier space, |k| half-width ({mx}, {my}, {mz}) modes"
                )?,
                None => writeln!(f, "spread on the grid, half-width ({hx}, {hy}, {hz}) cells")?,
            }
        }
        writeln!(
            f,
            "  spreading    {} grid points and {} Fourier modes per spread",
            self.spread_points, self.spread_modes
        )?;
        match self.stresslets {
            Some(tolerance) if self.stresslets_in_step => writeln!(
                f,
                "  stresslets   on, tolerance {tolerance:.3e} of the fastest speed: unknowns \
                 of a Bdf2 step, else iterated"
            )?,
            Some(tolerance) => writeln!(f, "  stresslets   on, tolerance {tolerance:.3e}")?,
            None => writeln!(f, "  stresslets   off")?,
        }
        if let Some(held) = &self.held {
            match held.lattice {
                Some([cx, cy, cz]) => writeln!(
                    f,
                    "  held         {} particles in each solve, filling a {cx} x {cy} x {cz} \
                     lattice: spread as one, G_hh from {} unit solves, inverted by a DFT over \
                     the cells",
                    held.count, held.unit_solves
                )?,
                None => writeln!(
                    f,
                    "  held         {} particles in each solve: G_hh from {} unit solves, \
                     inverted as a dense matrix",
                    held.count, held.unit_solves
                )?,
            }
        }
        writeln!(
            f,
            "  blocks       {} slab, {} plane",
            self.blocks[0], self.blocks[1]
        )?;
        write!(
            f,
            "  memory       {:.1} MiB",
            self.memory_bytes as f64 / (1024.0 * 1024.0)
        )
    }
}

/// `x` to 12 significant digits, as short as that allows: a radius computed as 0.177 L
/// prints as 5.841, not as its round-off 5.840999999999999, while radii that differ in
/// any of those digits still print apart.
fn concise(x: f64) -> String {
    let rounded: f64 = format!("{x:.11e}").parse().unwrap_or(x);
    rounded.to_string()
}

#[cfg(test)]
mod tests {
    use super::concise;

    #[test]
    fn radii_print_without_their_round_off() {
        assert_eq!(concise(5.840999999999999), "5.841");
        assert_eq!(concise(1.0), "1");
        assert_eq!(concise(1.0000001), "1.0000001");
        assert_eq!(concise(0.25), "0.25");
    }
}
