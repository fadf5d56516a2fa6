//! Validation of the FCM backends against analytic results (MODEL.md section 6), as a
//! table that `wormsim validate` prints: Hasimoto's self-mobility in a cubic periodic
//! box, the rotational self-mobility, the FCM pair mobility against the closed form of
//! `FcmUnbounded` plus the exact periodic correction (an Ewald sum of the point
//! Stokeslet, see docs/fcm.md), Rotne-Prager-Yamakawa beyond 6a, symmetry and
//! positivity of the assembled grand mobility, and translation invariance; then the same
//! cases for the fast split (method Fast at its default accuracy) and its grand mobility
//! against the exact solve for particles of four radii, pillars included, with and
//! without stresslets. The reference formulas and the dense assemblies are public so
//! that the tests use the same ones.
//! The cases run in the worker pool they are given, each backend built for its size.

use crate::Vec3;
use crate::hydrodynamics::{Fcm, FcmMethod, FcmSettings, FcmUnbounded, erf, erfc, sigma_monopole};
pub use crate::mobility::assemble_mobility;
use crate::mobility::{Loads, Mobility, MobilityError, Motion};
use crate::systems::hydro::fcm_grand_pair::stresslet_basis;
use crate::threads::WorkerPool;
use nalgebra::{DMatrix, Matrix3};
use std::f64::consts::PI;
use std::fmt;

/// Hasimoto's constant of the cubic lattice (MODEL.md quotes 2.837297).
pub const HASIMOTO_CONSTANT: f64 = 2.837_297_479_480_62;

/// One line of the validation table.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidationRow {
    pub case: String,
    pub reference: f64,
    pub measured: f64,
    pub tolerance: f64,
}

impl ValidationRow {
    /// |measured - reference| / |reference|, or |measured| when the reference is zero.
    pub fn relative_error(&self) -> f64 {
        let diff = (self.measured - self.reference).abs();
        if self.reference == 0.0 {
            diff
        } else {
            diff / self.reference.abs()
        }
    }

    /// Whether the relative error is within tolerance (false for a non-finite value).
    pub fn passed(&self) -> bool {
        self.relative_error() <= self.tolerance
    }
}

impl fmt::Display for ValidationRow {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{:<66} {:>14.8e} {:>14.8e} {:>10.2e} {:>9.1e}  {}",
            self.case,
            self.reference,
            self.measured,
            self.relative_error(),
            self.tolerance,
            if self.passed() { "pass" } else { "FAIL" }
        )
    }
}

/// The rows as a table with a header and a closing count.
pub struct ValidationTable<'a>(pub &'a [ValidationRow]);

impl fmt::Display for ValidationTable<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{:<66} {:>14} {:>14} {:>10} {:>9}  result",
            "case", "reference", "measured", "rel.error", "tolerance"
        )?;
        for row in self.0 {
            writeln!(f, "{row}")?;
        }
        let passed = self.0.iter().filter(|r| r.passed()).count();
        write!(f, "{} passed, {} failed", passed, self.0.len() - passed)
    }
}

/// Hasimoto's translational self-mobility in a cubic periodic box relative to
/// 1/(6 pi eta a): 1 - 2.837297 x + (4 pi/3) x^3 - 27.4 x^6, x = a / L (MODEL.md section 6).
pub fn hasimoto_translation(x: f64) -> f64 {
    1.0 - 2.837297 * x + 4.0 * PI / 3.0 * x.powi(3) - 27.4 * x.powi(6)
}

/// The exact FCM translational self-mobility in a cubic periodic box relative to
/// 1/(6 pi eta a): 1 - 2.8372975 x + 4 x^3 (docs/fcm.md: the Gaussian-smoothed regular
/// part of the periodic Stokeslet; exact up to exponentially small terms).
pub fn fcm_periodic_translation(x: f64) -> f64 {
    1.0 - HASIMOTO_CONSTANT * x + 4.0 * x.powi(3)
}

/// Rotational self-mobility in a cubic periodic box relative to 1/(8 pi eta a^3):
/// 1 - (4 pi / 3) x^3 (leading order for a sphere; exact for FCM, docs/fcm.md).
pub fn periodic_rotation(x: f64) -> f64 {
    1.0 - 4.0 * PI / 3.0 * x.powi(3)
}

/// Rotne-Prager-Yamakawa pair mobility of equal spheres beyond contact:
/// 1/(8 pi eta r) [(1 + 2a^2/(3r^2)) I + (1 - 2a^2/r^2) r_hat r_hat^T].
pub fn rpy_pair(r: Vec3, a: f64, viscosity: f64) -> Matrix3<f64> {
    let d = r.norm();
    let rr = r * r.transpose() / (d * d);
    let s = a * a / (d * d);
    (Matrix3::identity() * (1.0 + 2.0 * s / 3.0) + rr * (1.0 - 2.0 * s))
        / (8.0 * PI * viscosity * d)
}

/// Deterministic pseudo-random numbers (splitmix64) for reproducible configurations.
#[derive(Debug, Clone)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// Next raw 64-bit value.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A vector with each component uniform in [-1/2, 1/2), drawn x, y, z.
    pub fn centred_vector(&mut self) -> Vec3 {
        Vec3::new(
            self.uniform() - 0.5,
            self.uniform() - 0.5,
            self.uniform() - 0.5,
        )
    }

    /// Uniform point in the box [0, L0) x [0, L1) x [0, L2).
    pub fn point_in(&mut self, lengths: [f64; 3]) -> Vec3 {
        Vec3::new(
            self.uniform() * lengths[0],
            self.uniform() * lengths[1],
            self.uniform() * lengths[2],
        )
    }
}

/// The four pair blocks coupling source j's loads to receiver i's motion in one
/// periodic (or any) mobility, from six solves: (V_i per F_j, V_i per tau_j, Omega_i per
/// F_j, Omega_i per tau_j).
pub fn pair_blocks(
    mobility: &mut dyn Mobility,
    positions: &[Vec3],
    radii: &[f64],
    i: usize,
    j: usize,
) -> Result<[Matrix3<f64>; 4], MobilityError> {
    let n = positions.len();
    let mut blocks = [Matrix3::zeros(); 4];
    let mut motion = Motion::default();
    for col in 0..6 {
        let mut forces = vec![Vec3::zeros(); n];
        let mut torques = vec![Vec3::zeros(); n];
        if col < 3 {
            forces[j][col] = 1.0;
        } else {
            torques[j][col - 3] = 1.0;
        }
        mobility.apply(
            &Loads {
                positions,
                radii,
                forces: &forces,
                torques: &torques,
            },
            &mut motion,
        )?;
        let (v, w) = (motion.velocities[i], motion.angular_velocities[i]);
        let (tb, rb) = if col < 3 { (0, 2) } else { (1, 3) };
        for e in 0..3 {
            blocks[tb][(e, col % 3)] = v[e];
            blocks[rb][(e, col % 3)] = w[e];
        }
    }
    Ok(blocks)
}

/// The periodic Stokeslet of a cubic box of edge L (zero-mean flow, Hasimoto 1959) by
/// Ewald summation with the Hasimoto splitting, and the corrections it implies for FCM
/// pair mobilities: M_periodic = M_unbounded + correction (docs/fcm.md).
#[derive(Debug, Clone)]
pub struct PeriodicStokeslet {
    box_edge: f64,
    viscosity: f64,
    xi: f64,
    /// Reciprocal vectors k != 0 with (1 + k^2/(4 xi^2)) exp(-k^2/(4 xi^2)) / (eta V k^2).
    modes: Vec<(Vec3, f64)>,
}

impl PeriodicStokeslet {
    /// The Ewald sum for a cubic box with splitting parameter xi (the result does not
    /// depend on it; sqrt(pi)/L balances the two sums).
    pub fn with_splitting(box_edge: f64, viscosity: f64, xi: f64) -> Self {
        let kmax = 2.0 * xi * 38f64.sqrt(); // exp(-k^2 / (4 xi^2)) < 1e-16
        let m = (kmax * box_edge / (2.0 * PI)).ceil() as i64;
        let volume = box_edge.powi(3);
        let mut modes = Vec::new();
        for (a, b, c) in cube(m) {
            if (a, b, c) == (0, 0, 0) {
                continue;
            }
            let k = Vec3::new(a as f64, b as f64, c as f64) * (2.0 * PI / box_edge);
            let k2 = k.norm_squared();
            let q = k2 / (4.0 * xi * xi);
            if k2 <= kmax * kmax {
                modes.push((k, (1.0 + q) * (-q).exp() / (viscosity * volume * k2)));
            }
        }
        Self {
            box_edge,
            viscosity,
            xi,
            modes,
        }
    }

    /// The Ewald sum with xi = sqrt(pi) / L.
    pub fn new(box_edge: f64, viscosity: f64) -> Self {
        Self::with_splitting(box_edge, viscosity, PI.sqrt() / box_edge)
    }

    /// The regular part H(r) = G_periodic(r) - G_free(r) at separation r (|r| < L).
    pub fn regular_part(&self, r: Vec3) -> Matrix3<f64> {
        let (l, xi, eta) = (self.box_edge, self.xi, self.viscosity);
        let images = (6.0 / (xi * l)).ceil() as i64; // erfc(xi |r + nL|) < 1e-16 beyond
        let mut h = Matrix3::zeros();
        for (a, b, c) in cube(images) {
            let x = r + Vec3::new(a as f64, b as f64, c as f64) * l;
            let d = x.norm();
            if (a, b, c) == (0, 0, 0) {
                h += regular_real_space(x, xi, eta);
            } else if xi * d < 6.0 {
                let g = 2.0 * xi * d / PI.sqrt() * (-xi * xi * d * d).exp();
                let rr = x * x.transpose() / (d * d);
                let e = erfc(xi * d);
                h += (Matrix3::identity() * (e - g) + rr * (e + g)) / (8.0 * PI * eta * d);
            }
        }
        for (k, coefficient) in &self.modes {
            let kk = k * k.transpose() / k.norm_squared();
            h += (Matrix3::identity() - kk) * (coefficient * k.dot(&r).cos());
        }
        h
    }

    /// The corrections to add to the unbounded FCM pair blocks to get the periodic ones,
    /// for receiver-minus-source separation r and the combined monopole variance
    /// s^2 = sigma_D,i^2 + sigma_D,j^2 of the translational block. Order as `pair_blocks`:
    /// H + (s^2/2) lap H, (1/2) eps_ecd d_c H_be, (1/2) eps_abc d_b H_cd,
    /// (1/4) eps_abc eps_gef d_b d_e H_cg. The other smoothing terms vanish identically.
    #[allow(clippy::needless_range_loop)] // tensor indices read best as indices
    pub fn pair_correction(&self, r: Vec3, monopole_variance: f64) -> [Matrix3<f64>; 4] {
        let h = self.box_edge / 40.0;
        let d = |f: &dyn Fn(Vec3) -> Matrix3<f64>, at: Vec3, axis: usize| -> Matrix3<f64> {
            let e = Vec3::ith(axis, h);
            (f(at - 2.0 * e) - f(at + 2.0 * e) + (f(at + e) - f(at - e)) * 8.0) / (12.0 * h)
        };
        let hf = |x: Vec3| self.regular_part(x);
        let grad: [Matrix3<f64>; 3] = std::array::from_fn(|b| d(&hf, r, b));
        let mut hess = [[Matrix3::zeros(); 3]; 3];
        for b in 0..3 {
            for e in b..3 {
                let db = |x: Vec3| d(&hf, x, b);
                hess[b][e] = d(&db, r, e);
                hess[e][b] = hess[b][e];
            }
        }
        let laplacian = hess[0][0] + hess[1][1] + hess[2][2];
        let translation = hf(r) + laplacian * (0.5 * monopole_variance);
        let mut tr = Matrix3::zeros();
        let mut rt = Matrix3::zeros();
        let mut rr = Matrix3::zeros();
        for a in 0..3 {
            for b in 0..3 {
                for c in 0..3 {
                    let eps_abc = levi_civita(a, b, c);
                    for dd in 0..3 {
                        // V_a per tau_dd: (1/2) eps_{b c dd} d_c H_{a b}
                        tr[(a, dd)] += 0.5 * levi_civita(b, c, dd) * grad[c][(a, b)];
                        if eps_abc == 0.0 {
                            continue;
                        }
                        // Omega_a per F_dd: (1/2) eps_abc d_b H_{c dd}
                        rt[(a, dd)] += 0.5 * eps_abc * grad[b][(c, dd)];
                        // Omega_a per tau_f: (1/4) eps_abc eps_{g e f} d_b d_e H_{c g}
                        for g in 0..3 {
                            for e in 0..3 {
                                rr[(a, dd)] +=
                                    0.25 * eps_abc * levi_civita(g, e, dd) * hess[b][e][(c, g)];
                            }
                        }
                    }
                }
            }
        }
        [translation, tr, rt, rr]
    }
}

/// The n = 0 real-space Ewald term minus the free Stokeslet, smooth at r = 0:
/// -(1/(8 pi eta r)) [(erf + g) I + (erf - g) r_hat r_hat], g = (2 xi r / sqrt(pi)) exp(-xi^2 r^2).
fn regular_real_space(x: Vec3, xi: f64, eta: f64) -> Matrix3<f64> {
    let d = x.norm();
    if xi * d < 1e-8 {
        return Matrix3::identity() * (-4.0 * xi / PI.sqrt() / (8.0 * PI * eta));
    }
    let g = 2.0 * xi * d / PI.sqrt() * (-xi * xi * d * d).exp();
    let e = erf(xi * d);
    let rr = x * x.transpose() / (d * d);
    -(Matrix3::identity() * (e + g) + rr * (e - g)) / (8.0 * PI * eta * d)
}

fn levi_civita(i: usize, j: usize, k: usize) -> f64 {
    match (i, j, k) {
        (0, 1, 2) | (1, 2, 0) | (2, 0, 1) => 1.0,
        (0, 2, 1) | (2, 1, 0) | (1, 0, 2) => -1.0,
        _ => 0.0,
    }
}

fn cube(m: i64) -> impl Iterator<Item = (i64, i64, i64)> {
    (-m..=m).flat_map(move |a| (-m..=m).flat_map(move |b| (-m..=m).map(move |c| (a, b, c))))
}

/// Relative asymmetry max|M - M^T| / max|M| of a square matrix.
pub fn asymmetry(m: &DMatrix<f64>) -> f64 {
    (m - m.transpose()).amax() / m.amax()
}

/// Eigenvalues of the symmetric part of M, ascending.
pub fn symmetric_eigenvalues(m: &DMatrix<f64>) -> Vec<f64> {
    let sym = (m + m.transpose()) * 0.5;
    let mut ev: Vec<f64> = sym.symmetric_eigenvalues().iter().cloned().collect();
    ev.sort_by(f64::total_cmp);
    ev
}

/// Run the validation cases; `quick` keeps fewer random positions and drops the largest
/// box. Each row says what was compared; a row whose backend failed carries NaN. Every
/// case runs in `pool`.
pub fn run_validation(quick: bool, pool: &WorkerPool) -> Vec<ValidationRow> {
    pool.install(|| validation_rows(quick, pool.threads()))
}

/// The rows of [`run_validation`], the backends built for `threads` workers.
fn validation_rows(quick: bool, threads: usize) -> Vec<ValidationRow> {
    let mut rows = Vec::new();
    let eta = 1.0;
    let settings = FcmSettings::default();
    let mut rng = SplitMix64(0x5EED_F00D);
    let samples = if quick { 2 } else { 6 };
    for (x, tol) in [(0.1, 3e-4), (0.05, 5e-5)] {
        let l = 1.0 / x;
        let (worst, worst_rot) =
            self_mobility_extremes(&settings, eta, l, samples, &mut rng, threads);
        rows.push(row(
            format!("self-mobility vs Hasimoto, a/L = {x}"),
            hasimoto_translation(x),
            worst,
            tol,
        ));
        rows.push(row(
            format!("self-mobility vs exact FCM 1 - c x + 4 x^3, a/L = {x}"),
            fcm_periodic_translation(x),
            worst,
            1e-6,
        ));
        if x == 0.1 {
            rows.push(row(
                format!("rotational self-mobility 1 - (4 pi/3) x^3, a/L = {x}"),
                periodic_rotation(x),
                worst_rot,
                2e-4,
            ));
        }
    }
    pair_rows(&mut rows, &settings, "", 1e-3, eta, quick, threads);
    symmetry_rows(&mut rows, &settings, "", eta, quick, &mut rng, threads);
    fast_rows(&mut rows, eta, quick, &mut rng, threads);
    rows
}

/// Worst relative error of each block family of a grand mobility against a reference
/// (translation, V per tau, Omega per F, rotation): max |M - M_ref| over max |M_ref|
/// within the family.
pub fn family_errors(m: &DMatrix<f64>, reference: &DMatrix<f64>) -> [f64; 4] {
    let t = m.nrows() / 2;
    [(0, 0), (0, t), (t, 0), (t, t)].map(|(r, c)| {
        let e = reference.view((r, c), (t, t));
        (m.view((r, c), (t, t)) - e).amax() / e.amax()
    })
}

/// The FCM grand mobility with stresslets, 11N x 11N, one Stokes solve per column and no
/// rigidity iteration: per particle, columns [F, tau, S coordinates] and rows
/// [V, Omega, E coordinates] (E = int E(u) Xi in the stresslet basis of
/// `fcm_grand_pair::stresslet_basis`), the layout of
/// `fcm_grand_pair::unbounded_grand_mobility`. Only the columns of the particles in
/// `sources` are filled. None for method Fast built without stresslets.
pub fn assemble_grand_mobility(
    fcm: &mut Fcm,
    positions: &[Vec3],
    radii: &[f64],
    sources: &[usize],
) -> Option<Result<DMatrix<f64>, MobilityError>> {
    let n = positions.len();
    let basis = stresslet_basis();
    let mut m = DMatrix::zeros(11 * n, 11 * n);
    let mut motion = Motion::default();
    for &p in sources {
        for c in 0..11 {
            let mut forces = vec![Vec3::zeros(); n];
            let mut torques = vec![Vec3::zeros(); n];
            let mut stresslets = vec![[[0.0; 3]; 3]; n];
            match c {
                0..=2 => forces[p][c] = 1.0,
                3..=5 => torques[p][c - 3] = 1.0,
                _ => stresslets[p] = basis[c - 6],
            }
            let loads = Loads {
                positions,
                radii,
                forces: &forces,
                torques: &torques,
            };
            let strains = match fcm.grand_apply(&loads, &stresslets, &mut motion)? {
                Ok(strains) => strains,
                Err(e) => return Some(Err(e)),
            };
            for q in 0..n {
                for e in 0..3 {
                    m[(11 * q + e, 11 * p + c)] = motion.velocities[q][e];
                    m[(11 * q + 3 + e, 11 * p + c)] = motion.angular_velocities[q][e];
                }
                for (k, b) in basis.iter().enumerate() {
                    let coordinate: f64 = (0..9)
                        .map(|ab| b[ab / 3][ab % 3] * strains[q][ab / 3][ab % 3])
                        .sum();
                    m[(11 * q + 6 + k, 11 * p + c)] = coordinate;
                }
            }
        }
    }
    Some(Ok(m))
}

/// The index ranges of the families of an 11 x 11 particle block: force/velocity,
/// torque/angular velocity, stresslet/strain rate.
const GRAND_FAMILIES: [std::ops::Range<usize>; 3] = [0..3, 3..6, 6..11];

/// Error of each of the 9 families (rows V, Omega, E by columns F, tau, S) of a grand
/// mobility of `assemble_grand_mobility`'s layout against `reference`, every entry
/// relative to the geometric mean of the two self-mobilities it couples: the largest
/// |M_pa,qb - reference_pa,qb| / sqrt(s_a(a_p) s_b(a_q)) with the isolated sphere's
/// s = 1/(6 pi eta a), 1/(8 pi eta a^3) and 3/(20 pi eta a^3) for the force, torque and
/// stresslet families. The grand mobility is positive definite in the form
/// [F, tau, S] -> [V, Omega, -E], so no entry exceeds that mean by more than the periodic
/// images add, and the scale is one of the accuracy target's (docs/fcm.md section 7).
/// Unlike `grand_family_errors`, it does not depend on how close the nearest pair of the
/// configuration is, which sets the scale of the families that vanish for one particle
/// on its own (V <- tau, V <- S, Omega <- F, Omega <- S, and their transposes).
pub fn grand_scaled_errors(
    m: &DMatrix<f64>,
    reference: &DMatrix<f64>,
    radii: &[f64],
    eta: f64,
) -> [f64; 9] {
    let self_mobility = |family: usize, a: f64| match family {
        0 => 1.0 / (6.0 * PI * eta * a),
        1 => 1.0 / (8.0 * PI * eta * a.powi(3)),
        _ => 3.0 / (20.0 * PI * eta * a.powi(3)),
    };
    std::array::from_fn(|f| {
        let (rows, cols) = (&GRAND_FAMILIES[f / 3], &GRAND_FAMILIES[f % 3]);
        let mut worst = 0.0f64;
        for (p, &a_p) in radii.iter().enumerate() {
            for (q, &a_q) in radii.iter().enumerate() {
                let scale = (self_mobility(f / 3, a_p) * self_mobility(f % 3, a_q)).sqrt();
                for r in rows.clone() {
                    for c in cols.clone() {
                        let (i, j) = (11 * p + r, 11 * q + c);
                        let e = (m[(i, j)] - reference[(i, j)]).abs() / scale;
                        worst = nan_max(worst, e);
                    }
                }
            }
        }
        worst
    })
}

/// The larger of two errors, NaN if either is (a failed solve stays failed through a
/// maximum, so that a row built on it fails).
fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// Relative error of each of the 9 families (rows V, Omega, E by columns F, tau, S) of
/// a grand mobility of `assemble_grand_mobility`'s layout: the largest deviation over
/// all particle pairs over the largest reference entry of the family.
pub fn grand_family_errors(m: &DMatrix<f64>, reference: &DMatrix<f64>) -> [f64; 9] {
    let n = m.nrows() / 11;
    std::array::from_fn(|f| {
        let (rows, cols) = (&GRAND_FAMILIES[f / 3], &GRAND_FAMILIES[f % 3]);
        let (mut diff, mut scale) = (0.0f64, 0.0f64);
        for p in 0..n {
            for q in 0..n {
                for r in rows.clone() {
                    for c in cols.clone() {
                        let (a, b) = (
                            m[(11 * p + r, 11 * q + c)],
                            reference[(11 * p + r, 11 * q + c)],
                        );
                        diff = diff.max((a - b).abs());
                        scale = scale.max(b.abs());
                    }
                }
            }
        }
        diff / scale
    })
}

/// The grand mobility with its strain-rate rows negated: the map [F, tau, S] ->
/// [V, Omega, -E], symmetric and positive definite (J^T G J of the spreading J).
pub fn onsager_form(m: &DMatrix<f64>) -> DMatrix<f64> {
    let mut out = m.clone();
    for row in 0..m.nrows() {
        if row % 11 >= 6 {
            out.row_mut(row).neg_mut();
        }
    }
    out
}

/// The paper's lattice case of the FCM benchmarks and tests: the box 3q x 3q x 2.08 R with
/// q = 0.47 L (L = 33), a 15-bead chain (a = 1, spacing 2.2) between two pillar rows and
/// the 9 pillars R = 5.84 at the cell centres, in that order. `staggered` moves the beads
/// off the chain's line (y by 0.3 every other bead, z by 0.1 and 0.2 in turn), so that no
/// block vanishes by symmetry.
pub fn lattice_case(staggered: bool) -> ([f64; 3], Vec<Vec3>, Vec<f64>) {
    let q = 0.47 * 33.0;
    let lz = 2.08 * 5.84;
    let mut positions = Vec::new();
    let mut radii = Vec::new();
    for n in 0..15 {
        let (dy, dz) = if staggered {
            (0.3 * (n % 2) as f64, 0.1 * (n % 3) as f64)
        } else {
            (0.0, 0.0)
        };
        positions.push(Vec3::new(5.0 + 2.2 * n as f64, q + dy, lz / 2.0 + dz));
        radii.push(1.0);
    }
    for i in 0..3 {
        for j in 0..3 {
            let (x, y) = ((i as f64 + 0.5) * q, (j as f64 + 0.5) * q);
            positions.push(Vec3::new(x, y, lz / 2.0));
            radii.push(5.84);
        }
    }
    ([3.0 * q, 3.0 * q, lz], positions, radii)
}

/// The lattice case's loads for timing consecutive solves as in a run: forces and torques
/// on every particle, and the beads at two positions (moved by (0.01, -0.02, 0.015)) with
/// the pillars still, so that kept pillar blocks are kept and the rest recomputed.
pub struct AlternatingLatticeLoads {
    pub lengths: [f64; 3],
    pub positions: [Vec<Vec3>; 2],
    pub radii: Vec<f64>,
    pub forces: Vec<Vec3>,
    pub torques: Vec<Vec3>,
}

impl AlternatingLatticeLoads {
    /// The loads on `lattice_case(false)`.
    pub fn new() -> Self {
        let (lengths, positions, radii) = lattice_case(false);
        let moved = positions
            .iter()
            .zip(&radii)
            .map(|(&p, &a)| {
                if a == 1.0 {
                    p + Vec3::new(0.01, -0.02, 0.015)
                } else {
                    p
                }
            })
            .collect();
        let forces: Vec<Vec3> = (0..radii.len())
            .map(|p| Vec3::new(0.3 - 0.05 * p as f64, 0.2, -0.1))
            .collect();
        let torques = forces.iter().map(|f| f.yzx()).collect();
        Self {
            lengths,
            positions: [positions, moved],
            radii,
            forces,
            torques,
        }
    }

    /// The loads of solve `k`: the first bead positions for even k, the moved ones for odd.
    pub fn of(&self, k: usize) -> Loads<'_> {
        Loads {
            positions: &self.positions[k % 2],
            radii: &self.radii,
            forces: &self.forces,
            torques: &self.torques,
        }
    }
}

impl Default for AlternatingLatticeLoads {
    fn default() -> Self {
        Self::new()
    }
}

/// Beads, two sizes of sphere and pillars (radii 1, 1.6, 2.5, 5.84) at random in a box.
pub fn mixed_radii_configuration(
    n: usize,
    lengths: [f64; 3],
    rng: &mut SplitMix64,
) -> (Vec<Vec3>, Vec<f64>) {
    let radii = (0..n).map(|i| [1.0, 1.6, 2.5, 5.84][i % 4]).collect();
    let positions = (0..n).map(|_| rng.point_in(lengths)).collect();
    (positions, radii)
}

/// The fast split at its default accuracy: the exact-FCM self-mobilities, the pair
/// against the closed form, its grand mobility against the exact solve for mixed radii,
/// and its symmetry, positivity and translation invariance.
fn fast_rows(
    rows: &mut Vec<ValidationRow>,
    eta: f64,
    quick: bool,
    rng: &mut SplitMix64,
    threads: usize,
) {
    let fast = FcmSettings {
        method: FcmMethod::Fast,
        ..FcmSettings::default()
    };
    let samples = if quick { 2 } else { 6 };
    for x in [0.1, 0.05] {
        let (worst, worst_rot) = self_mobility_extremes(&fast, eta, 1.0 / x, samples, rng, threads);
        rows.push(row(
            format!("fast: self-mobility vs exact FCM 1 - c x + 4 x^3, a/L = {x}"),
            fcm_periodic_translation(x),
            worst,
            1e-5,
        ));
        rows.push(row(
            format!("fast: rotational self-mobility 1 - (4 pi/3) x^3, a/L = {x}"),
            periodic_rotation(x),
            worst_rot,
            1e-5,
        ));
    }
    pair_rows(rows, &fast, "fast: ", 1e-5, eta, quick, threads);
    let lengths = [16.0, 18.0, 13.0];
    let (positions, radii) = mixed_radii_configuration(if quick { 4 } else { 8 }, lengths, rng);
    let assembled = |settings: &FcmSettings| {
        Fcm::new(settings, eta, lengths, &radii, threads)
            .ok()
            .and_then(|mut fcm| assemble_mobility(&mut fcm, &positions, &radii).ok())
    };
    let worst = match (assembled(&fast), assembled(&FcmSettings::default())) {
        (Some(m), Some(reference)) => family_errors(&m, &reference)
            .into_iter()
            .fold(0.0, f64::max),
        _ => f64::NAN,
    };
    rows.push(row(
        format!(
            "fast vs exact grand mobility, {} particles of radii 1/1.6/2.5/5.84 (worst block)",
            radii.len()
        ),
        0.0,
        worst,
        1e-5,
    ));
    symmetry_rows(rows, &fast, "fast: ", eta, quick, rng, threads);
    fast_stresslet_rows(rows, eta, &positions, &radii, lengths, threads);
}

/// The fast split with stresslets against the exact solve on one configuration of mixed
/// radii: the grand mobility with every stresslet block, the rigid mobility after the
/// stresslets are eliminated (both solved cold to 1e-10), and the grand mobility's
/// symmetry.
fn fast_stresslet_rows(
    rows: &mut Vec<ValidationRow>,
    eta: f64,
    positions: &[Vec3],
    radii: &[f64],
    lengths: [f64; 3],
    threads: usize,
) {
    let rigid = |method| FcmSettings {
        method,
        stresslets: true,
        stresslet_tolerance: Some(1e-10),
        stresslet_warm_start: false,
        ..FcmSettings::default()
    };
    let all: Vec<usize> = (0..positions.len()).collect();
    let matrices = |method| {
        let mut fcm = Fcm::new(&rigid(method), eta, lengths, radii, threads).ok()?;
        let grand = assemble_grand_mobility(&mut fcm, positions, radii, &all)?.ok()?;
        let reduced = assemble_mobility(&mut fcm, positions, radii).ok()?;
        Some((grand, reduced))
    };
    let (grand, reduced, symmetry) = match (matrices(FcmMethod::Fast), matrices(FcmMethod::Exact)) {
        (Some((grand, reduced)), Some((grand_ref, reduced_ref))) => (
            grand_scaled_errors(&grand, &grand_ref, radii, eta)
                .into_iter()
                .fold(0.0, nan_max),
            family_errors(&reduced, &reduced_ref)
                .into_iter()
                .fold(0.0, f64::max),
            asymmetry(&onsager_form(&grand)),
        ),
        _ => (f64::NAN, f64::NAN, f64::NAN),
    };
    let n = radii.len();
    rows.push(row(
        format!(
            "fast vs exact grand mobility with stresslet blocks, {n} particles (worst entry \
             over its self-mobilities)"
        ),
        0.0,
        grand,
        1e-5,
    ));
    rows.push(row(
        format!(
            "fast vs exact rigid mobility (stresslets eliminated), {n} particles (worst block)"
        ),
        0.0,
        reduced,
        1e-5,
    ));
    rows.push(row(
        "fast: grand mobility [F, tau, S] -> [V, Omega, -E] asymmetry".into(),
        0.0,
        symmetry,
        1e-10,
    ));
}

fn row(case: String, reference: f64, measured: f64, tolerance: f64) -> ValidationRow {
    ValidationRow {
        case,
        reference,
        measured,
        tolerance,
    }
}

/// The self-mobilities (translational / (6 pi eta a), rotational / (8 pi eta a^3)) that
/// deviate most from their mean over random positions and the three directions.
fn self_mobility_extremes(
    settings: &FcmSettings,
    eta: f64,
    l: f64,
    samples: usize,
    rng: &mut SplitMix64,
    threads: usize,
) -> (f64, f64) {
    let Ok(mut fcm) = Fcm::new(settings, eta, [l; 3], &[1.0], threads) else {
        return (f64::NAN, f64::NAN);
    };
    let mut trans = Vec::new();
    let mut rot = Vec::new();
    for _ in 0..samples {
        let p = [rng.point_in([l; 3])];
        let Ok(m) = assemble_mobility(&mut fcm, &p, &[1.0]) else {
            return (f64::NAN, f64::NAN);
        };
        for d in 0..3 {
            trans.push(m[(d, d)] * 6.0 * PI * eta);
            rot.push(m[(3 + d, 3 + d)] * 8.0 * PI * eta);
        }
    }
    let extreme = |v: &[f64]| {
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        v.iter()
            .cloned()
            .max_by(|a, b| (a - mean).abs().total_cmp(&(b - mean).abs()))
            .unwrap_or(f64::NAN)
    };
    (extreme(&trans), extreme(&rot))
}

/// Pair mobility in a periodic box against FcmUnbounded plus the periodic correction,
/// and FcmUnbounded against RPY beyond 6a.
fn pair_rows(
    rows: &mut Vec<ValidationRow>,
    settings: &FcmSettings,
    prefix: &str,
    tolerance: f64,
    eta: f64,
    quick: bool,
    threads: usize,
) {
    let l = 16.0;
    let radii = [1.0, 1.0];
    let unbounded = FcmUnbounded::new(eta);
    let ewald = PeriodicStokeslet::new(l, eta);
    let s2 = 2.0 * sigma_monopole(1.0).powi(2);
    let mut fcm = Fcm::new(settings, eta, [l; 3], &radii, threads).ok();
    let separations: &[f64] = if quick {
        &[2.2, 4.0]
    } else {
        &[2.2, 3.0, 4.0, 6.0]
    };
    for &r in separations {
        let dir = Vec3::new(1.0, 2.0, 2.0) / 3.0;
        let positions = [Vec3::new(3.1, 4.2, 5.3), Vec3::new(3.1, 4.2, 5.3) + dir * r];
        let sep = positions[0] - positions[1];
        let expected =
            unbounded.pair(sep, 1.0, 1.0).translation + ewald.pair_correction(sep, s2)[0];
        let measured = fcm
            .as_mut()
            .and_then(|f| pair_blocks(f, &positions, &radii, 0, 1).ok())
            .map_or(Matrix3::from_element(f64::NAN), |b| b[0]);
        let perp = Vec3::new(2.0, -2.0, 1.0) / 3.0;
        for (name, e) in [("parallel", dir), ("perpendicular", perp)] {
            let reference = e.dot(&(expected * e));
            let value = e.dot(&(measured * e));
            rows.push(row(
                format!("{prefix}pair mobility r/a = {r} {name} vs closed form + periodic"),
                reference,
                value,
                tolerance,
            ));
        }
    }
    if !prefix.is_empty() {
        return;
    }
    for r in [6.0, 8.0] {
        let sep = Vec3::new(0.0, 0.0, r);
        let m = unbounded.pair(sep, 1.0, 1.0).translation;
        let rpy = rpy_pair(sep, 1.0, eta);
        rows.push(row(
            format!("unbounded FCM pair r/a = {r} parallel vs RPY"),
            rpy[(2, 2)],
            m[(2, 2)],
            1e-3,
        ));
        rows.push(row(
            format!("unbounded FCM pair r/a = {r} perpendicular vs RPY"),
            rpy[(0, 0)],
            m[(0, 0)],
            1e-3,
        ));
    }
}

/// Symmetry, positivity and translation invariance of the assembled grand mobility of
/// particles of mixed radii in a non-cubic box.
fn symmetry_rows(
    rows: &mut Vec<ValidationRow>,
    settings: &FcmSettings,
    prefix: &str,
    eta: f64,
    quick: bool,
    rng: &mut SplitMix64,
    threads: usize,
) {
    let lengths = [12.0, 13.5, 15.0];
    let n = if quick { 8 } else { 20 };
    let radii: Vec<f64> = (0..n).map(|i| [1.0, 1.4, 2.0][i % 3]).collect();
    let positions: Vec<Vec3> = (0..n).map(|_| rng.point_in(lengths)).collect();
    let Ok(mut fcm) = Fcm::new(settings, eta, lengths, &radii, threads) else {
        rows.push(row(
            format!("{prefix}grand mobility M = M^T (max |M - M^T| / max |M|)"),
            0.0,
            f64::NAN,
            1e-10,
        ));
        return;
    };
    let spacing = fcm.spacing();
    let assembled = |fcm: &mut Fcm, shift: Vec3| {
        let moved: Vec<Vec3> = positions.iter().map(|p| p + shift).collect();
        assemble_mobility(fcm, &moved, &radii)
            .unwrap_or_else(|_| DMatrix::from_element(6 * n, 6 * n, f64::NAN))
    };
    let m = assembled(&mut fcm, Vec3::zeros());
    rows.push(row(
        format!("{prefix}grand mobility M = M^T, {n} particles (max |M - M^T| / max |M|)"),
        0.0,
        asymmetry(&m),
        1e-10,
    ));
    let ev = symmetric_eigenvalues(&m);
    let non_positive = ev.iter().filter(|&&e| e <= 0.0 || e.is_nan()).count();
    rows.push(row(
        format!(
            "{prefix}grand mobility eigenvalues <= 0 (count; smallest/largest {:.2e})",
            ev.first().unwrap_or(&f64::NAN) / ev.last().unwrap_or(&f64::NAN)
        ),
        0.0,
        non_positive as f64,
        0.0,
    ));
    let cells = Vec3::new(3.0 * spacing[0], -5.0 * spacing[1], 7.0 * spacing[2]);
    let shifted = assembled(&mut fcm, cells);
    rows.push(row(
        format!("{prefix}translation by whole cells (max |dM| / max |M|)"),
        0.0,
        (&shifted - &m).amax() / m.amax(),
        1e-12,
    ));
    let random = Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 7.3;
    let moved = assembled(&mut fcm, random);
    rows.push(row(
        format!("{prefix}translation by a random vector (max |dM| / max |M|)"),
        0.0,
        (&moved - &m).amax() / m.amax(),
        1e-5,
    ));
}
