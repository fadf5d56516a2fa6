//! `FcmUnbounded`: the FCM mobility of Gaussian particles in unbounded fluid, pair by
//! pair in closed form (derivation in docs/fcm.md). Two Gaussian envelopes of widths
//! sigma_i and sigma_j convolve into one of variance s^2 = sigma_i^2 + sigma_j^2, so every
//! block is a derivative of the Stokeslet regularised by a Gaussian of width s: the
//! translational block G_s (MODEL.md section 6 for equal radii), the couplings
//! (1/(2 eta)) Phi_s'(r) (r_hat x .) with Phi_s = erf(r / (sqrt2 s)) / (4 pi r), and the
//! rotational block (1/(4 eta)) [grad grad Phi_s + g_s I]. Self terms are exactly
//! 1/(6 pi eta a) and 1/(8 pi eta a^3). It is the independent unbounded-fluid limit that
//! the periodic `Fcm` approaches as the box grows; the cost is O(N^2).

use super::fcm::special::erf;
use super::fcm::{sigma_dipole, sigma_monopole};
use crate::Vec3;
use crate::mobility::{Loads, Mobility, MobilityError, Motion, check_loads};
use nalgebra::Matrix3;
use rayon::prelude::*;
use std::f64::consts::PI;

/// Below this rho = r / (sqrt2 s) the kernels are summed from their Taylor series, which
/// has no cancellation there.
const SERIES_BELOW: f64 = 1.5;

/// The four 3x3 blocks coupling particle j's loads to particle i's motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairMobility {
    /// V_i per F_j.
    pub translation: Matrix3<f64>,
    /// V_i per tau_j.
    pub translation_from_torque: Matrix3<f64>,
    /// Omega_i per F_j.
    pub rotation_from_force: Matrix3<f64>,
    /// Omega_i per tau_j.
    pub rotation: Matrix3<f64>,
}

/// Pairwise closed-form FCM mobility in unbounded fluid of viscosity eta.
#[derive(Debug, Clone)]
pub struct FcmUnbounded {
    viscosity: f64,
}

impl FcmUnbounded {
    /// The unbounded FCM mobility in a fluid of viscosity eta.
    pub fn new(viscosity: f64) -> Self {
        Self { viscosity }
    }

    /// Blocks for receiver i of radius `a_i` at separation `r = Y_i - Y_j` from source j
    /// of radius `a_j` (distinct particles; r may be zero or overlapping).
    pub fn pair(&self, r: Vec3, a_i: f64, a_j: f64) -> PairMobility {
        let eta = self.viscosity;
        let (di, xi) = (sigma_monopole(a_i), sigma_dipole(a_i));
        let (dj, xj) = (sigma_monopole(a_j), sigma_dipole(a_j));
        let dist = r.norm();
        let rhat = if dist > 0.0 { r / dist } else { Vec3::zeros() };
        let rr = rhat * rhat.transpose();
        let cross = cross_matrix(rhat);
        let rr_k = rotation_kernel(dist, (xi * xi + xj * xj).sqrt());
        PairMobility {
            translation: regularised_stokeslet(r, (di * di + dj * dj).sqrt(), eta),
            translation_from_torque: cross
                * (potential_slope(dist, (di * di + xj * xj).sqrt()) / (2.0 * eta)),
            rotation_from_force: cross
                * (potential_slope(dist, (xi * xi + dj * dj).sqrt()) / (2.0 * eta)),
            rotation: (Matrix3::identity() * rr_k[0] + rr * rr_k[1]) / (4.0 * eta),
        }
    }

    /// Translational and rotational self-mobility, 1/(6 pi eta a) and 1/(8 pi eta a^3).
    pub fn self_mobility(&self, a: f64) -> (f64, f64) {
        let eta = self.viscosity;
        (
            1.0 / (6.0 * PI * eta * a),
            1.0 / (8.0 * PI * eta * a.powi(3)),
        )
    }
}

impl Mobility for FcmUnbounded {
    fn name(&self) -> &'static str {
        "FcmUnbounded"
    }

    fn apply(&mut self, loads: &Loads<'_>, motion: &mut Motion) -> Result<(), MobilityError> {
        check_loads(loads)?;
        let n = loads.len();
        motion.reset(n);
        let this = &*self;
        motion
            .velocities
            .par_iter_mut()
            .zip(motion.angular_velocities.par_iter_mut())
            .enumerate()
            .for_each(|(i, (v, w))| {
                let a_i = loads.radii[i];
                let (mt, mr) = this.self_mobility(a_i);
                *v = loads.forces[i] * mt;
                *w = loads.torques[i] * mr;
                for j in (0..n).filter(|&j| j != i) {
                    let m = this.pair(loads.positions[i] - loads.positions[j], a_i, loads.radii[j]);
                    *v += m.translation * loads.forces[j]
                        + m.translation_from_torque * loads.torques[j];
                    *w += m.rotation_from_force * loads.forces[j] + m.rotation * loads.torques[j];
                }
            });
        Ok(())
    }
}

/// The Stokeslet regularised by a Gaussian of variance s^2 per axis, G_s(r), including
/// 1/eta: the velocity at separation r from a unit force spread and read back with
/// envelopes whose variances add up to s^2.
pub fn regularised_stokeslet(r: Vec3, s: f64, viscosity: f64) -> Matrix3<f64> {
    let dist = r.norm();
    let rhat = if dist > 0.0 { r / dist } else { Vec3::zeros() };
    let [c_i, c_rr] = translation_kernel(dist, s);
    (Matrix3::identity() * c_i + rhat * rhat.transpose() * c_rr) / viscosity
}

/// [c]_x with [c]_x v = c x v.
pub(crate) fn cross_matrix(c: Vec3) -> Matrix3<f64> {
    Matrix3::new(0.0, -c.z, c.y, c.z, 0.0, -c.x, -c.y, c.x, 0.0)
}

/// Sum of sum_m (-1)^m rho^(2m) / m! * coefficient(m), stopped when the terms vanish.
fn alternating_series(rho: f64, coefficient: impl Fn(f64) -> f64) -> f64 {
    let x2 = rho * rho;
    let mut power = 1.0; // (-1)^m rho^(2m) / m!
    let mut sum = 0.0;
    for m in 0..200 {
        let mf = m as f64;
        let term = power * coefficient(mf);
        sum += term;
        if m > 2 && term.abs() < 1e-17 * sum.abs().max(1e-300) {
            break;
        }
        power *= -x2 / (mf + 1.0);
    }
    sum
}

/// eta times the Gaussian-regularised Stokeslet G_s = c_I I + c_rr r_hat r_hat^T:
/// G_s = (1 / (8 pi r)) [A I + B r_hat r_hat^T] with rho = r / (sqrt2 s).
pub(crate) fn translation_kernel(r: f64, s: f64) -> [f64; 2] {
    let rho = r / (2f64.sqrt() * s);
    // 1 / (8 pi r) = 1 / (8 pi sqrt2 s rho)
    let pre = 1.0 / (8.0 * PI * 2f64.sqrt() * s);
    stokeslet_factors(rho, rho < SERIES_BELOW).map(|f| pre * f)
}

/// [A / rho, B / rho] with
/// A = (1 + 1/(2 rho^2)) erf(rho) - exp(-rho^2) / (sqrt(pi) rho),
/// B = (1 - 3/(2 rho^2)) erf(rho) + 3 exp(-rho^2) / (sqrt(pi) rho);
/// as series: (2/sqrt(pi)) sum_m (-1)^m rho^(2m)/m! times 4(m+1) / ((2m+1)(2m+3)) and
/// -4m / ((2m+1)(2m+3)).
fn stokeslet_factors(rho: f64, series: bool) -> [f64; 2] {
    let sp = PI.sqrt();
    if series {
        let a = alternating_series(rho, |m| {
            4.0 * (m + 1.0) / ((2.0 * m + 1.0) * (2.0 * m + 3.0))
        });
        let b = alternating_series(rho, |m| -4.0 * m / ((2.0 * m + 1.0) * (2.0 * m + 3.0)));
        [2.0 / sp * a, 2.0 / sp * b]
    } else {
        let (e, g) = (erf(rho), (-rho * rho).exp());
        let a = (1.0 + 0.5 / (rho * rho)) * e - g / (sp * rho);
        let b = (1.0 - 1.5 / (rho * rho)) * e + 3.0 * g / (sp * rho);
        [a / rho, b / rho]
    }
}

/// Phi_s'(r), the radial slope of the potential of a unit Gaussian of width s,
/// Phi_s = erf(r / (sqrt2 s)) / (4 pi r): with xi = 1 / (sqrt2 s) and rho = xi r,
/// Phi_s' = xi^2 / (2 pi^(3/2)) P1(rho).
pub(crate) fn potential_slope(r: f64, s: f64) -> f64 {
    let xi = 1.0 / (2f64.sqrt() * s);
    let rho = xi * r;
    xi * xi / (2.0 * PI.powf(1.5)) * slope_factor(rho, rho < SERIES_BELOW)
}

/// P1 = exp(-rho^2) / rho - (sqrt(pi)/2) erf(rho) / rho^2
///    = sum_{n>=1} (-1)^n 2n rho^(2n-1) / (n! (2n+1)) = -rho sum_m (-1)^m rho^(2m)/m! 2/(2m+3).
fn slope_factor(rho: f64, series: bool) -> f64 {
    if series {
        -rho * alternating_series(rho, |m| 2.0 / (2.0 * m + 3.0))
    } else {
        (-rho * rho).exp() / rho - 0.5 * PI.sqrt() * erf(rho) / (rho * rho)
    }
}

/// Rotational kernel [d_I, d_rr] with grad grad Phi_s + g_s I = d_I I + d_rr r_hat r_hat^T:
/// d_I = Phi'/r + g_s and d_rr = Phi'' - Phi'/r.
pub(crate) fn rotation_kernel(r: f64, s: f64) -> [f64; 2] {
    let xi = 1.0 / (2f64.sqrt() * s);
    let rho = xi * r;
    let pre = xi.powi(3) / (2.0 * PI.powf(1.5));
    rotation_factors(rho, rho < SERIES_BELOW).map(|f| pre * f)
}

/// [P1/rho + 2 exp(-rho^2), Q] with Q = P1' - P1/rho
/// = -2 exp(-rho^2) - 3 exp(-rho^2)/rho^2 + (3 sqrt(pi)/2) erf(rho)/rho^3; as series
/// P1/rho = -sum_m (-1)^m rho^(2m)/m! 2/(2m+3) and Q = -sum_m (-1)^m rho^(2m)/m! 4m/(2m+3).
fn rotation_factors(rho: f64, series: bool) -> [f64; 2] {
    let g = (-rho * rho).exp();
    if series {
        let p1_over_rho = -alternating_series(rho, |m| 2.0 / (2.0 * m + 3.0));
        let q = -alternating_series(rho, |m| 4.0 * m / (2.0 * m + 3.0));
        [p1_over_rho + 2.0 * g, q]
    } else {
        let e = erf(rho);
        let q = -2.0 * g - 3.0 * g / (rho * rho) + 1.5 * PI.sqrt() * e / rho.powi(3);
        [slope_factor(rho, false) / rho + 2.0 * g, q]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The series and the closed forms agree over the range where both are accurate.
    #[test]
    fn series_and_closed_forms_agree() {
        for rho in [0.6, 1.0, SERIES_BELOW, 2.0] {
            let pairs = [
                (
                    stokeslet_factors(rho, true)[0],
                    stokeslet_factors(rho, false)[0],
                ),
                (
                    stokeslet_factors(rho, true)[1],
                    stokeslet_factors(rho, false)[1],
                ),
                (slope_factor(rho, true), slope_factor(rho, false)),
                (
                    rotation_factors(rho, true)[0],
                    rotation_factors(rho, false)[0],
                ),
                (
                    rotation_factors(rho, true)[1],
                    rotation_factors(rho, false)[1],
                ),
            ];
            for (k, (x, y)) in pairs.into_iter().enumerate() {
                assert!(
                    (x - y).abs() < 1e-13 * x.abs().max(y.abs()),
                    "rho {rho} kernel {k}: {x} vs {y}"
                );
            }
        }
    }

    /// Equal radii at zero separation give back the self-mobilities.
    #[test]
    fn zero_separation_limit_is_the_self_mobility() {
        let fcm = FcmUnbounded::new(2.0);
        let a = 1.3;
        let m = fcm.pair(Vec3::zeros(), a, a);
        let (mt, mr) = fcm.self_mobility(a);
        assert!((m.translation[(0, 0)] / mt - 1.0).abs() < 1e-14);
        assert!((m.rotation[(2, 2)] / mr - 1.0).abs() < 1e-14);
        assert_eq!(m.translation_from_torque, Matrix3::zeros());
    }

    /// Far apart the blocks are the point Stokeslet, rotlet and couplet.
    #[test]
    fn far_field_is_the_point_singularity() {
        let fcm = FcmUnbounded::new(1.0);
        let r = Vec3::new(0.0, 0.0, 40.0);
        let m = fcm.pair(r, 1.0, 2.0);
        let d = 40.0;
        // With erf = 1 and exp = 0: (1/(8 pi r)) [(1 + s^2/r^2) I + (1 - 3 s^2/r^2) r_hat r_hat].
        let s2 = sigma_monopole(1.0).powi(2) + sigma_monopole(2.0).powi(2);
        let perpendicular = (1.0 + s2 / (d * d)) / (8.0 * PI * d);
        let parallel = (2.0 - 2.0 * s2 / (d * d)) / (8.0 * PI * d);
        assert!((m.translation[(0, 0)] / perpendicular - 1.0).abs() < 1e-14);
        assert!((m.translation[(2, 2)] / parallel - 1.0).abs() < 1e-14);
        // V = tau x r / (8 pi eta r^3): torque along x, separation along z -> V along -y.
        let v = m.translation_from_torque * Vec3::x();
        assert!((v.y + 1.0 / (8.0 * PI * d * d)).abs() < 1e-16);
        let w = m.rotation * Vec3::z();
        assert!((w.z - 2.0 / (16.0 * PI * d.powi(3))).abs() < 1e-18);
    }
}
