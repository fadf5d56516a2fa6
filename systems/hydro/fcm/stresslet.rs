//! The rigid-particle stresslets of FCM (MODEL.md section 3): the symmetric traceless
//! S_p of every particle such that int E(u) Xi_p = 0. In the orthonormal basis B_1..B_5
//! of symmetric traceless 3x3 matrices (Frobenius product) the unknowns are 5 numbers
//! per particle and the operator s -> <B_m, -int E(u[S]) Xi> is symmetric positive
//! definite (it is J^T G J for the dipole spreading J and the positive Stokes operator G),
//! so conjugate gradients apply. The preconditioner is the exact inverse of an isolated
//! particle's self-response, S = (20/3) pi eta a^3 E, which makes pillars and beads of
//! very different size converge together. Each iteration costs one Stokes solve.

const R2: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// Number of stresslet unknowns per particle.
pub const PER_PARTICLE: usize = 5;

/// Coordinates of a symmetric traceless matrix in the orthonormal basis:
/// B1 = (xx - yy)/sqrt2, B2 = (xx + yy - 2 zz)/sqrt6, B3 = (xy + yx)/sqrt2,
/// B4 = (xz + zx)/sqrt2, B5 = (yz + zy)/sqrt2. Applied to any matrix it is the
/// projection onto symmetric traceless matrices.
pub fn coordinates(m: &[[f64; 3]; 3]) -> [f64; PER_PARTICLE] {
    let r6 = 1.0 / 6f64.sqrt();
    [
        R2 * (m[0][0] - m[1][1]),
        r6 * (m[0][0] + m[1][1] - 2.0 * m[2][2]),
        R2 * (m[0][1] + m[1][0]),
        R2 * (m[0][2] + m[2][0]),
        R2 * (m[1][2] + m[2][1]),
    ]
}

/// The symmetric traceless matrix with the given basis coordinates.
pub fn matrix(s: &[f64]) -> [[f64; 3]; 3] {
    let r6 = 1.0 / 6f64.sqrt();
    let xx = R2 * s[0] + r6 * s[1];
    let yy = -R2 * s[0] + r6 * s[1];
    let zz = -2.0 * r6 * s[1];
    let (xy, xz, yz) = (R2 * s[2], R2 * s[3], R2 * s[4]);
    [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]
}

/// Inverse self-response of an isolated particle of radius a, 20 pi eta a^3 / 3: the
/// Jacobi preconditioner of the stresslet iteration.
pub fn self_resistance(viscosity: f64, radius: f64) -> f64 {
    20.0 * std::f64::consts::PI * viscosity * radius.powi(3) / 3.0
}

/// Preconditioned conjugate gradients driven one operator application at a time, so the
/// caller can run each Stokes solve itself and fold every step into the motion.
#[derive(Debug, Clone, Default)]
pub struct Pcg {
    x: Vec<f64>,
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    preconditioner: Vec<f64>,
    rz: f64,
    rz_reference: f64,
    tolerance: f64,
    iterations: usize,
}

impl Pcg {
    /// Workspace for `n` unknowns.
    pub fn new(n: usize) -> Self {
        Self {
            x: vec![0.0; n],
            r: vec![0.0; n],
            z: vec![0.0; n],
            p: vec![0.0; n],
            preconditioner: vec![0.0; n],
            ..Self::default()
        }
    }

    /// The preconditioner (diagonal of the approximate inverse) to fill before `begin`.
    pub fn preconditioner_mut(&mut self) -> &mut [f64] {
        &mut self.preconditioner
    }

    /// The right-hand side to fill before `begin` (it becomes the residual).
    pub fn rhs_mut(&mut self) -> &mut [f64] {
        &mut self.r
    }

    /// Start with the residual written through `rhs_mut`: from x = 0 (`warm` false, the
    /// residual is the right-hand side) or from the current iterate (`warm` true, the
    /// caller wrote b - A x). The iteration stops when the preconditioned residual norm
    /// sqrt(r . M r) falls below `tolerance` times the larger of its first value and
    /// `scale` (a natural size of the residual, so that a right-hand side that is only
    /// round-off, or a warm start that is already good enough, is not iterated on).
    pub fn begin(&mut self, tolerance: f64, scale: f64, warm: bool) {
        if !warm {
            self.x.fill(0.0);
        }
        for i in 0..self.r.len() {
            self.z[i] = self.preconditioner[i] * self.r[i];
        }
        self.p.copy_from_slice(&self.z);
        self.rz = dot(&self.r, &self.z);
        self.rz_reference = self.rz.max(scale * scale);
        self.tolerance = tolerance;
        self.iterations = 0;
    }

    /// Whether the preconditioned residual is below tolerance (or exactly zero).
    pub fn converged(&self) -> bool {
        self.rz <= 0.0 || self.relative_residual() <= self.tolerance
    }

    /// Preconditioned residual norm relative to the reference set by `begin`.
    pub fn relative_residual(&self) -> f64 {
        if self.rz_reference > 0.0 {
            (self.rz.max(0.0) / self.rz_reference).sqrt()
        } else {
            0.0
        }
    }

    /// Iterations taken since `begin`.
    pub fn iterations(&self) -> usize {
        self.iterations
    }

    /// The current search direction, to which the operator is applied next.
    pub fn direction(&self) -> &[f64] {
        &self.p
    }

    /// The current iterate.
    pub fn solution(&self) -> &[f64] {
        &self.x
    }

    /// Replace the current iterate (a restored warm start); `x` must have the
    /// workspace's length.
    pub fn set_solution(&mut self, x: &[f64]) {
        self.x.copy_from_slice(x);
    }

    /// Take one step given `ap`, the operator applied to `direction()`. Returns the step
    /// length alpha: the iterate moved by alpha times the direction.
    pub fn advance(&mut self, ap: &[f64]) -> f64 {
        let p_ap = dot(&self.p, ap);
        let alpha = if p_ap > 0.0 { self.rz / p_ap } else { 0.0 };
        for (((x, r), z), (&p, (&q, &m))) in self
            .x
            .iter_mut()
            .zip(self.r.iter_mut())
            .zip(self.z.iter_mut())
            .zip(self.p.iter().zip(ap.iter().zip(&self.preconditioner)))
        {
            *x += alpha * p;
            *r -= alpha * q;
            *z = m * *r;
        }
        let rz_new = dot(&self.r, &self.z);
        let beta = if self.rz > 0.0 { rz_new / self.rz } else { 0.0 };
        for i in 0..self.p.len() {
            self.p[i] = self.z[i] + beta * self.p[i];
        }
        self.rz = if p_ap > 0.0 { rz_new } else { 0.0 };
        self.iterations += 1;
        alpha
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basis_is_orthonormal_and_projects() {
        for m in 0..PER_PARTICLE {
            let mut e = [0.0; PER_PARTICLE];
            e[m] = 1.0;
            let b = matrix(&e);
            let trace = b[0][0] + b[1][1] + b[2][2];
            assert!(trace.abs() < 1e-15);
            let norm2: f64 = b.iter().flatten().map(|v| v * v).sum();
            assert!((norm2 - 1.0).abs() < 1e-15);
            let back = coordinates(&b);
            for (n, v) in back.iter().enumerate() {
                assert!((v - if n == m { 1.0 } else { 0.0 }).abs() < 1e-15);
            }
        }
        // The projection drops trace and antisymmetric parts.
        let c = coordinates(&[[1.0, 2.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        assert!((c[0]).abs() < 1e-15 && c[1].abs() < 1e-15);
        assert!((c[2] - R2 * 2.0).abs() < 1e-15);
    }

    #[test]
    fn pcg_solves_a_small_spd_system() {
        // A = [[4, 1, 0], [1, 3, 1], [0, 1, 2]], b = (1, 2, 3).
        let a = [[4.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 2.0]];
        let mut cg = Pcg::new(3);
        cg.preconditioner_mut()
            .copy_from_slice(&[0.25, 1.0 / 3.0, 0.5]);
        cg.rhs_mut().copy_from_slice(&[1.0, 2.0, 3.0]);
        cg.begin(1e-12, 0.0, false);
        while !cg.converged() && cg.iterations() < 10 {
            let p = cg.direction().to_vec();
            let ap: Vec<f64> = (0..3)
                .map(|i| (0..3).map(|j| a[i][j] * p[j]).sum())
                .collect();
            cg.advance(&ap);
        }
        assert!(cg.iterations() <= 3);
        let x = cg.solution();
        for i in 0..3 {
            let ax: f64 = (0..3).map(|j| a[i][j] * x[j]).sum();
            assert!((ax - [1.0, 2.0, 3.0][i]).abs() < 1e-10);
        }
    }
}
