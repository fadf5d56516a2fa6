//! Closed-form FCM grand-mobility pair blocks in unbounded fluid, stresslets included
//! (derivation in docs/fcm.md section 7, "Stresslets in the fast split"). A particle's
//! sources are its force F and dipole G (G = S + (1/2) eps . tau, MODEL.md section 3)
//! and its moments are V_a = int u_a Delta and
//! W_ab = int u_a d_b Xi (Omega = (1/2) eps : W, int E(u) Xi = -sym W). Between envelopes
//! whose variances add up to s^2 every block is a derivative of the Gaussian-regularised
//! Stokeslet G_s = (1/eta)(I lap - grad grad) chi_s, where lap^2 chi_s = -g_s:
//!   chi_s = (1/(8 pi)) [(r + s^2/r) erf(r/(sqrt2 s)) + sqrt(2/pi) s exp(-r^2/(2 s^2))],
//! with lap chi_s = Phi_s = erf(r/(sqrt2 s)) / (4 pi r). For r = Y_i - Y_j,
//!   V <- F:  G_ak,   V <- G: d_l G_ak,   W <- F: -d_b G_ak,   W <- G: -d_b d_l G_ak.
//! The radial functions are carried as D^k f with D = (1/r) d/dr: exactly, term by term,
//! from their erf/exp closed forms (closed under D), and from their Taylor series in r^2
//! near r = 0, where the closed forms cancel.

use super::fcm::special::erf;
use super::fcm::stresslet;
use super::fcm::{sigma_dipole, sigma_monopole};
use crate::Vec3;
use nalgebra::{DMatrix, SMatrix, SVector};
use std::f64::consts::PI;
use std::sync::OnceLock;

/// Source components of one particle: F_0..F_2, then G_kl at 3 + 3k + l.
pub const SOURCE_LEN: usize = 12;

/// A 12 x 12 block: the moments [V_a, W_ab at 3 + 3a + b] of receiver i per source
/// component of particle j.
pub type GrandBlock = SMatrix<f64, SOURCE_LEN, SOURCE_LEN>;

/// A source or moment vector in the layout of [`GrandBlock`].
pub type GrandVector = SVector<f64, SOURCE_LEN>;

/// D^0 f .. D^4 f of a radial function f at one distance, D = (1/r) d/dr.
pub type Radial = [f64; 5];

/// Below this t = r / s the radial functions are summed from their Taylor series.
const SERIES_BELOW: f64 = 2.0;

/// Taylor terms kept (t^2 / 2 <= 2 there; the terms fall below 1e-17 well before this).
const SERIES_TERMS: usize = 48;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Factor {
    /// erf(t / sqrt2)
    Erf,
    /// exp(-t^2 / 2)
    Exp,
}

/// coefficient * t^power * factor.
#[derive(Debug, Clone, Copy)]
struct Term {
    coefficient: f64,
    power: i32,
    factor: Factor,
}

/// One radial function of unit width, F(t), as closed-form terms of D^0..D^4 and as Taylor
/// coefficients of D^0..D^4 in powers of t^2; f_s(r) = s^scaling F(r / s).
struct UnitRadial {
    terms: [Vec<Term>; 5],
    series: [Vec<f64>; 5],
    scaling: i32,
}

impl UnitRadial {
    fn new(closed: Vec<Term>, taylor: Vec<f64>, scaling: i32) -> Self {
        let mut terms: [Vec<Term>; 5] = Default::default();
        terms[0] = closed;
        let mut series: [Vec<f64>; 5] = Default::default();
        series[0] = taylor;
        for k in 1..5 {
            terms[k] = derivative(&terms[k - 1]);
            // D t^(2m) = 2m t^(2m - 2).
            series[k] = (1..series[k - 1].len())
                .map(|m| 2.0 * m as f64 * series[k - 1][m])
                .collect();
        }
        Self {
            terms,
            series,
            scaling,
        }
    }

    /// D^0..D^4 of f_s at distance r.
    fn at(&self, r: f64, s: f64) -> Radial {
        let t = r / s;
        // erf and exp once for all five derivatives.
        let factors = (t >= SERIES_BELOW).then(|| closed_factors(t));
        let mut out = [0.0; 5];
        for (k, v) in out.iter_mut().enumerate() {
            let unit = match factors {
                None => self.series_value(k, t),
                Some(factors) => self.closed_with(k, t, factors),
            };
            // D_r^k f_s = s^(scaling - 2k) D_t^k F.
            *v = unit * s.powi(self.scaling - 2 * k as i32);
        }
        out
    }

    /// D^k F(t) from the Taylor series in t^2.
    fn series_value(&self, k: usize, t: f64) -> f64 {
        let u = t * t;
        self.series[k].iter().rev().fold(0.0, |acc, c| acc * u + c)
    }

    /// D^k F(t) from the closed-form terms.
    #[cfg(test)]
    fn closed_value(&self, k: usize, t: f64) -> f64 {
        self.closed_with(k, t, closed_factors(t))
    }

    /// D^k F(t) from the closed-form terms, given `closed_factors(t)`.
    fn closed_with(&self, k: usize, t: f64, (e, g): (f64, f64)) -> f64 {
        self.terms[k]
            .iter()
            .map(|term| {
                let f = match term.factor {
                    Factor::Erf => e,
                    Factor::Exp => g,
                };
                term.coefficient * t.powi(term.power) * f
            })
            .sum()
    }
}

/// The factors of the closed forms at t: erf(t / sqrt2) and exp(-t^2 / 2).
fn closed_factors(t: f64) -> (f64, f64) {
    (erf(t / 2f64.sqrt()), (-0.5 * t * t).exp())
}

/// D of a sum of terms: D(t^p erf) = p t^(p-2) erf + sqrt(2/pi) t^(p-1) exp,
/// D(t^p exp) = p t^(p-2) exp - t^p exp; like terms are merged.
fn derivative(terms: &[Term]) -> Vec<Term> {
    let mut out: Vec<Term> = Vec::new();
    let mut add = |coefficient: f64, power: i32, factor: Factor| {
        if coefficient == 0.0 {
            return;
        }
        match out
            .iter_mut()
            .find(|t| t.power == power && t.factor == factor)
        {
            Some(t) => t.coefficient += coefficient,
            None => out.push(Term {
                coefficient,
                power,
                factor,
            }),
        }
    };
    for t in terms {
        let p = t.power;
        add(t.coefficient * p as f64, p - 2, t.factor);
        match t.factor {
            Factor::Erf => add(t.coefficient * (2.0 / PI).sqrt(), p - 1, Factor::Exp),
            Factor::Exp => add(-t.coefficient, p, Factor::Exp),
        }
    }
    out
}

/// The three radial functions of unit width: [chi, Phi, g].
fn unit_radials() -> &'static [UnitRadial; 3] {
    static RADIALS: OnceLock<[UnitRadial; 3]> = OnceLock::new();
    RADIALS.get_or_init(|| {
        let term = |coefficient, power, factor| Term {
            coefficient,
            power,
            factor,
        };
        let root = (2.0 / PI).sqrt();
        // Phi = erf(t/sqrt2) / (4 pi t) = (1/(4 pi)) sqrt(2/pi) sum_m (-1/2)^m t^(2m) / (m! (2m+1)).
        let mut phi = Vec::with_capacity(SERIES_TERMS);
        let mut power = 1.0; // (-1/2)^m / m!
        for m in 0..SERIES_TERMS {
            phi.push(root / (4.0 * PI) * power / (2 * m + 1) as f64);
            power *= -0.5 / (m + 1) as f64;
        }
        // chi with lap chi = Phi: lap t^(2m) = 2m (2m+1) t^(2m-2); chi(0) = sqrt(2/pi) / (4 pi).
        let chi: Vec<f64> = std::iter::once(root / (4.0 * PI))
            .chain((1..SERIES_TERMS).map(|m| phi[m - 1] / (2.0 * m as f64 * (2 * m + 1) as f64)))
            .collect();
        // g = (2 pi)^(-3/2) exp(-t^2/2).
        let norm = (2.0 * PI).powf(-1.5);
        let mut gauss = Vec::with_capacity(SERIES_TERMS);
        let mut power = 1.0;
        for m in 0..SERIES_TERMS {
            gauss.push(norm * power);
            power *= -0.5 / (m + 1) as f64;
        }
        let eight = 1.0 / (8.0 * PI);
        [
            UnitRadial::new(
                vec![
                    term(eight, 1, Factor::Erf),
                    term(eight, -1, Factor::Erf),
                    term(eight * root, 0, Factor::Exp),
                ],
                chi,
                1,
            ),
            UnitRadial::new(vec![term(1.0 / (4.0 * PI), -1, Factor::Erf)], phi, -1),
            UnitRadial::new(vec![term(norm, 0, Factor::Exp)], gauss, -3),
        ]
    })
}

/// chi_s, the biharmonic potential of the regularised Stokeslet (lap^2 chi_s = -g_s).
pub fn stokeslet_potential(r: f64, s: f64) -> Radial {
    unit_radials()[0].at(r, s)
}

/// Phi_s = lap chi_s = erf(r / (sqrt2 s)) / (4 pi r).
pub fn gaussian_potential(r: f64, s: f64) -> Radial {
    unit_radials()[1].at(r, s)
}

/// g_s = (2 pi s^2)^(-3/2) exp(-r^2 / (2 s^2)), the unit Gaussian.
pub fn gaussian(r: f64, s: f64) -> Radial {
    unit_radials()[2].at(r, s)
}

/// The Stokes-potential chi of each block family, for receiver i and source j:
/// [V <- F (monopole, monopole), V <- G (monopole, dipole), W <- F (dipole, monopole),
/// W <- G (dipole, dipole)].
pub type FamilyPotentials = [Radial; 4];

/// The grand block at separation r from the potentials of the four families, in a fluid
/// of viscosity eta. With L = lap f = r^2 D^2 f + 3 D f (so D L = 5 D^2 f + r^2 D^3 f,
/// D^2 L = 7 D^3 f + r^2 D^4 f) and f_ab.., L_b.. the Cartesian derivatives:
///   V_a <- F_k: (delta_ak L - f_ak) / eta,  V_a <- G_kl: (delta_ak L_l - f_akl) / eta,
///   W_ab <- F_k: -(delta_ak L_b - f_akb) / eta,  W_ab <- G_kl: -(delta_ak L_bl - f_akbl) / eta.
pub fn grand_block(r: Vec3, potentials: &FamilyPotentials, viscosity: f64) -> GrandBlock {
    let x = [r.x, r.y, r.z];
    let r2 = r.norm_squared();
    let delta = |a: usize, b: usize| if a == b { 1.0 } else { 0.0 };
    let laplacian = |d: &Radial| {
        [
            r2 * d[2] + 3.0 * d[1],
            5.0 * d[2] + r2 * d[3],
            7.0 * d[3] + r2 * d[4],
        ]
    };
    let second = |d: &Radial, a: usize, b: usize| delta(a, b) * d[1] + x[a] * x[b] * d[2];
    let third = |d: &Radial, a: usize, b: usize, c: usize| {
        (delta(a, b) * x[c] + delta(a, c) * x[b] + delta(b, c) * x[a]) * d[2]
            + x[a] * x[b] * x[c] * d[3]
    };
    let fourth = |d: &Radial, a: usize, b: usize, c: usize, e: usize| {
        (delta(a, b) * delta(c, e) + delta(a, c) * delta(b, e) + delta(a, e) * delta(b, c)) * d[2]
            + (delta(a, b) * x[c] * x[e]
                + delta(a, c) * x[b] * x[e]
                + delta(a, e) * x[b] * x[c]
                + delta(b, c) * x[a] * x[e]
                + delta(b, e) * x[a] * x[c]
                + delta(c, e) * x[a] * x[b])
                * d[3]
            + x[a] * x[b] * x[c] * x[e] * d[4]
    };
    let [mm, md, dm, dd] = potentials;
    let (l_mm, l_md, l_dm, l_dd) = (laplacian(mm), laplacian(md), laplacian(dm), laplacian(dd));
    let mut block = GrandBlock::zeros();
    for a in 0..3 {
        for k in 0..3 {
            block[(a, k)] = delta(a, k) * l_mm[0] - second(mm, a, k);
            for l in 0..3 {
                block[(a, 3 + 3 * k + l)] = delta(a, k) * x[l] * l_md[1] - third(md, a, k, l);
            }
            for b in 0..3 {
                block[(3 + 3 * a + b, k)] = -(delta(a, k) * x[b] * l_dm[1] - third(dm, a, k, b));
                for l in 0..3 {
                    let l_bl = delta(b, l) * l_dd[1] + x[b] * x[l] * l_dd[2];
                    block[(3 + 3 * a + b, 3 + 3 * k + l)] =
                        -(delta(a, k) * l_bl - fourth(dd, a, k, b, l));
                }
            }
        }
    }
    block / viscosity
}

/// The exact FCM widths [monopole sigma_D, dipole sigma_X] of radius a.
pub fn fcm_widths(radius: f64) -> [f64; 2] {
    [sigma_monopole(radius), sigma_dipole(radius)]
}

/// The pair widths sqrt(sigma_i^2 + sigma_j^2) of the four families for envelope widths
/// [monopole, dipole] of receiver i and source j.
pub fn family_widths(receiver: [f64; 2], source: [f64; 2]) -> [f64; 4] {
    let w = |a: f64, b: f64| (a * a + b * b).sqrt();
    [
        w(receiver[0], source[0]),
        w(receiver[0], source[1]),
        w(receiver[1], source[0]),
        w(receiver[1], source[1]),
    ]
}

/// The unbounded-fluid FCM grand block of receiver i (radius `a_i`) at separation
/// `r = Y_i - Y_j` from source j (radius `a_j`); r = 0 with a_i = a_j is the self block.
pub fn unbounded_block(r: Vec3, a_i: f64, a_j: f64, viscosity: f64) -> GrandBlock {
    let dist = r.norm();
    let widths = family_widths(fcm_widths(a_i), fcm_widths(a_j));
    grand_block(r, &widths.map(|s| stokeslet_potential(dist, s)), viscosity)
}

/// The 11 x 11 map from [F, tau, S coordinates] to [V, Omega, E coordinates] that a grand
/// block stands for, with E = int E(u) Xi = -sym W and the stresslet coordinates of the
/// orthonormal basis of symmetric traceless matrices (`stresslet_basis`).
pub fn physical_block(block: &GrandBlock) -> SMatrix<f64, 11, 11> {
    let sources = source_map();
    let moments = moment_map();
    moments * block * sources
}

/// The orthonormal basis B_1..B_5 of symmetric traceless 3x3 matrices of the stresslet
/// iteration (`stresslet::matrix` of the unit coordinates).
pub fn stresslet_basis() -> [[[f64; 3]; 3]; 5] {
    std::array::from_fn(|n| {
        let mut unit = [0.0; 5];
        unit[n] = 1.0;
        stresslet::matrix(&unit)
    })
}

/// [F, tau, S coordinates] -> source vector [F, G = S + (1/2) eps . tau].
fn source_map() -> SMatrix<f64, SOURCE_LEN, 11> {
    let mut m = SMatrix::<f64, SOURCE_LEN, 11>::zeros();
    for a in 0..3 {
        m[(a, a)] = 1.0;
    }
    for (k, l, t, sign) in LEVI_CIVITA {
        m[(3 + 3 * k + l, 3 + t)] = 0.5 * sign;
    }
    for (n, b) in stresslet_basis().iter().enumerate() {
        for k in 0..3 {
            for l in 0..3 {
                m[(3 + 3 * k + l, 6 + n)] = b[k][l];
            }
        }
    }
    m
}

/// Moment vector [V, W] -> [V, Omega = (1/2) eps : W, E coordinates = -<B_n, W>].
fn moment_map() -> SMatrix<f64, 11, SOURCE_LEN> {
    let mut m = SMatrix::<f64, 11, SOURCE_LEN>::zeros();
    for a in 0..3 {
        m[(a, a)] = 1.0;
    }
    for (a, b, t, sign) in LEVI_CIVITA {
        m[(3 + t, 3 + 3 * a + b)] = 0.5 * sign;
    }
    for (n, basis) in stresslet_basis().iter().enumerate() {
        for a in 0..3 {
            for b in 0..3 {
                m[(6 + n, 3 + 3 * a + b)] = -basis[a][b];
            }
        }
    }
    m
}

/// The non-zero eps_ijk as (i, j, k, sign).
const LEVI_CIVITA: [(usize, usize, usize, f64); 6] = [
    (0, 1, 2, 1.0),
    (1, 2, 0, 1.0),
    (2, 0, 1, 1.0),
    (1, 0, 2, -1.0),
    (2, 1, 0, -1.0),
    (0, 2, 1, -1.0),
];

/// The unbounded FCM grand mobility of all particles, 11 N x 11 N, rows and columns
/// [F_p, tau_p, S_p coordinates] -> [V_p, Omega_p, E_p coordinates] particle by particle.
pub fn unbounded_grand_mobility(positions: &[Vec3], radii: &[f64], viscosity: f64) -> DMatrix<f64> {
    let n = positions.len();
    let mut m = DMatrix::zeros(11 * n, 11 * n);
    for i in 0..n {
        for j in 0..n {
            let block = physical_block(&unbounded_block(
                positions[i] - positions[j],
                radii[i],
                radii[j],
                viscosity,
            ));
            m.view_mut((11 * i, 11 * j), (11, 11)).copy_from(&block);
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::systems::hydro::fcm_unbounded::{FcmUnbounded, regularised_stokeslet};

    /// The Taylor series and the closed forms of D^0..D^4 agree where both are accurate.
    #[test]
    fn series_and_closed_forms_agree() {
        for (f, radial) in unit_radials().iter().enumerate() {
            for t in [1.2, 1.6, SERIES_BELOW, 2.5] {
                for k in 0..5 {
                    let series = radial.series_value(k, t);
                    let closed = radial.closed_value(k, t);
                    assert!(
                        (series - closed).abs() <= 1e-12 * series.abs(),
                        "function {f}, t {t}, D^{k}: series {series:e}, closed {closed:e}"
                    );
                }
            }
        }
    }

    /// lap chi = Phi (its closed form) and lap^2 chi = -g, on both sides of the series
    /// switch and for two widths: L = r^2 D^2 + 3 D and lap L = r^4 D^4 + 10 r^2 D^3 + 15 D^2.
    #[test]
    fn chi_is_the_biharmonic_potential_of_the_gaussian() {
        for s in [0.7, 2.3] {
            for r in [0.0, 0.3, 1.1, 2.9, 4.5, 9.0] {
                let d = stokeslet_potential(r, s);
                let phi = if r > 0.0 {
                    erf(r / (2f64.sqrt() * s)) / (4.0 * PI * r)
                } else {
                    (2.0 / PI).sqrt() / (4.0 * PI * s)
                };
                let g = (2.0 * PI * s * s).powf(-1.5) * (-0.5 * r * r / (s * s)).exp();
                let lap = r * r * d[2] + 3.0 * d[1];
                let bilap = r.powi(4) * d[4] + 10.0 * r * r * d[3] + 15.0 * d[2];
                assert!(
                    (lap / phi - 1.0).abs() < 1e-13,
                    "s {s} r {r}: {lap} vs {phi}"
                );
                assert!(
                    (bilap + g).abs() < 1e-11 * gaussian(0.0, s)[0],
                    "s {s} r {r}: {bilap} vs {}",
                    -g
                );
                assert!((gaussian_potential(r, s)[0] / phi - 1.0).abs() < 1e-13);
                assert!((gaussian(r, s)[0] / g - 1.0).abs() < 1e-13);
            }
        }
    }

    fn random_separations() -> Vec<Vec3> {
        vec![
            Vec3::new(0.3, -0.2, 0.1),
            Vec3::new(1.1, 0.4, -0.9),
            Vec3::new(-2.0, 3.1, 0.7),
            Vec3::new(4.2, -6.0, 5.5),
            Vec3::new(0.0, 0.0, 0.0),
        ]
    }

    /// The force and torque blocks are FcmUnbounded's kernels, for unequal radii.
    #[test]
    fn force_and_torque_blocks_are_the_unbounded_kernels() {
        let eta = 1.7;
        let reference = FcmUnbounded::new(eta);
        for (a_i, a_j) in [(1.0, 1.0), (1.0, 5.84), (2.5, 1.6)] {
            for r in random_separations() {
                let m = physical_block(&unbounded_block(r, a_i, a_j, eta));
                let p = reference.pair(r, a_i, a_j);
                let blocks = [
                    (p.translation, 0, 0),
                    (p.translation_from_torque, 0, 3),
                    (p.rotation_from_force, 3, 0),
                    (p.rotation, 3, 3),
                ];
                for (expected, row, col) in blocks {
                    let got = m.fixed_view::<3, 3>(row, col).into_owned();
                    let scale = expected.amax().max(p.translation.amax() * 1e-3);
                    assert!(
                        (got - expected).amax() <= 1e-12 * scale,
                        "{a_i} {a_j} {r:?} ({row}, {col}): {got} vs {expected}"
                    );
                }
            }
        }
    }

    /// Each derivative block is the finite-difference derivative of the independent
    /// regularised Stokeslet: V <- G = d_l G, W <- F = -d_b G, W <- G = -d_b (V <- G).
    #[test]
    fn derivative_blocks_are_derivatives_of_the_stokeslet() {
        let (eta, s) = (0.8, 1.3);
        let potentials = |r: Vec3| [stokeslet_potential(r.norm(), s); 4];
        for r in random_separations().into_iter().skip(1).take(3) {
            let block = grand_block(r, &potentials(r), eta);
            let h = 1e-4 * s;
            let scale = regularised_stokeslet(r, s, eta).amax() / r.norm().max(s).powi(2);
            for d in 0..3 {
                let step = Vec3::from_fn(|i, _| if i == d { h } else { 0.0 });
                let stokes_slope = (regularised_stokeslet(r + step, s, eta)
                    - regularised_stokeslet(r - step, s, eta))
                    / (2.0 * h);
                let forward = grand_block(r + step, &potentials(r + step), eta);
                let backward = grand_block(r - step, &potentials(r - step), eta);
                let block_slope = (forward - backward) / (2.0 * h);
                for a in 0..3 {
                    for k in 0..3 {
                        // V_a <- G_kd = d_d G_ak; W_ad <- F_k = -d_d G_ak.
                        let vg = block[(a, 3 + 3 * k + d)];
                        let wf = block[(3 + 3 * a + d, k)];
                        assert!((vg - stokes_slope[(a, k)]).abs() < 1e-7 * scale * s);
                        assert!((wf + stokes_slope[(a, k)]).abs() < 1e-7 * scale * s);
                        for l in 0..3 {
                            // W_ad <- G_kl = -d_d (V_a <- G_kl).
                            let wg = block[(3 + 3 * a + d, 3 + 3 * k + l)];
                            let fd = -block_slope[(a, 3 + 3 * k + l)];
                            assert!((wg - fd).abs() < 1e-7 * scale, "{r:?} {a}{d}{k}{l}");
                        }
                    }
                }
            }
        }
    }

    /// Far away a stresslet's velocity is the point stresslet -3 r (r.S.r) / (8 pi eta r^5)
    /// up to O(s^2 / r^2); a force's strain rate at the receiver is -sym grad of the far-field
    /// regularised Stokeslet (1/(8 pi eta r)) [(1 + s^2/r^2) I + (1 - 3 s^2/r^2) r_hat r_hat]
    /// (exact there up to exp(-r^2 / (2 s^2))), by finite differences.
    #[test]
    fn far_field_is_the_point_stresslet_and_the_stokeslet_gradient() {
        let (eta, a_i, a_j) = (1.3, 1.0, 2.5);
        let r = Vec3::new(30.0, -40.0, 20.0);
        let d = r.norm();
        let m = physical_block(&unbounded_block(r, a_i, a_j, eta));
        let [_, s_md, s_dm, _] = family_widths(fcm_widths(a_i), fcm_widths(a_j));
        for (n, basis) in stresslet_basis().iter().enumerate() {
            let s = nalgebra::Matrix3::from_fn(|a, b| basis[a][b]);
            let rsr = (r.transpose() * s * r)[(0, 0)];
            let point = -3.0 * r * rsr / (8.0 * PI * eta * d.powi(5));
            let got = Vec3::new(m[(0, 6 + n)], m[(1, 6 + n)], m[(2, 6 + n)]);
            let bound = 20.0 * (s_md / d).powi(2) / (8.0 * PI * eta * d * d);
            assert!((got - point).norm() < bound, "{n}: {got} vs {point}");
        }
        let far = |x: Vec3| {
            let (d, s2) = (x.norm(), s_dm * s_dm);
            let rr = x * x.transpose() / (d * d);
            (nalgebra::Matrix3::identity() * (1.0 + s2 / (d * d)) + rr * (1.0 - 3.0 * s2 / (d * d)))
                / (8.0 * PI * eta * d)
        };
        let h = 1e-3;
        let mut scale: f64 = 0.0;
        let mut worst: f64 = 0.0;
        for k in 0..3 {
            let mut grad = nalgebra::Matrix3::zeros();
            for b in 0..3 {
                let step = Vec3::from_fn(|i, _| if i == b { h } else { 0.0 });
                let du = (far(r + step) - far(r - step)) / (2.0 * h);
                for a in 0..3 {
                    grad[(a, b)] = du[(a, k)];
                }
            }
            for (n, basis) in stresslet_basis().iter().enumerate() {
                // E coordinates = <B_n, int E(u) Xi> = <B_n, grad u>.
                let point: f64 = (0..3)
                    .flat_map(|a| (0..3).map(move |b| (a, b)))
                    .map(|(a, b)| basis[a][b] * grad[(a, b)])
                    .sum();
                scale = scale.max(grad.amax());
                worst = worst.max((m[(6 + n, k)] - point).abs());
            }
        }
        assert!(worst < 1e-8 * scale, "E <- F: {worst:e} against {scale:e}");
    }

    /// An isolated particle: V = F / (6 pi eta a), Omega = tau / (8 pi eta a^3) and the
    /// rigid sphere's E = -S / ((20/3) pi eta a^3) (MODEL.md section 3), nothing coupled.
    #[test]
    fn self_blocks_are_the_isolated_particle_values() {
        let (eta, a) = (1.4, 2.3);
        let m = physical_block(&unbounded_block(Vec3::zeros(), a, a, eta));
        let translation = 1.0 / (6.0 * PI * eta * a);
        let rotation = 1.0 / (8.0 * PI * eta * a.powi(3));
        let strain = 3.0 / (20.0 * PI * eta * a.powi(3));
        for row in 0..11 {
            for col in 0..11 {
                let expected = match (row, col) {
                    _ if row != col => 0.0,
                    (0..=2, _) => translation,
                    (3..=5, _) => rotation,
                    _ => -strain,
                };
                assert!(
                    (m[(row, col)] - expected).abs() < 1e-13 * translation,
                    "({row}, {col}): {} vs {expected}",
                    m[(row, col)]
                );
            }
        }
    }

    /// Onsager: the block of j from i at -r is the transpose of i from j at r, once the
    /// strain rows are taken with the sign that pairs them with S (the grand mobility of
    /// [F, tau, S] -> [V, Omega, -E] is symmetric), and the whole matrix is then positive
    /// definite for well-separated and overlapping particles alike.
    #[test]
    fn grand_mobility_is_symmetric_and_positive_definite() {
        let positions = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.5, 0.3, -0.4),
            Vec3::new(-2.0, 4.0, 1.0),
            Vec3::new(6.0, -1.0, 2.0),
        ];
        let radii = [1.0, 1.0, 5.84, 1.6];
        let mut m = unbounded_grand_mobility(&positions, &radii, 0.9);
        for p in 0..radii.len() {
            for row in 6..11 {
                let row = 11 * p + row;
                let negated = -m.row(row).clone_owned();
                m.set_row(row, &negated);
            }
        }
        let asymmetry = (&m - m.transpose()).amax() / m.amax();
        assert!(asymmetry < 1e-12, "asymmetry {asymmetry:e}");
        assert!(m.clone().cholesky().is_some());
    }
}
