//! The time integrator's kinematics (MODEL.md section 4): dY/dt = V and
//! dt_n/dt = Omega_n x t_n, advanced from the accepted configuration with the motion of
//! the current iterate. `Euler` is first order; `Ab2` is second-order Adams-Bashforth,
//! Y^{n+1} = Y^n + dt (3/2 V^n - 1/2 V^{n-1}), with the tangent rotated by the same
//! combination of angular velocities (a Lie-group step: tangents stay unit length to
//! round-off, and are renormalised), starting with one Euler step.

use crate::Vec3;
use crate::mobility::Motion;
use crate::resources::SchemeSpec;

/// Weights (on V^n, on V^{n-1}) of the scheme, given whether a previous step exists.
/// (For the implicit scheme: the weight c of dt V^{n+1}, 2/3 for BDF2, 1 for its
/// implicit-Euler start.)
pub fn velocity_weights(scheme: SchemeSpec, has_history: bool) -> (f64, f64) {
    match (scheme, has_history) {
        (SchemeSpec::Ab2, true) => (1.5, -0.5),
        (SchemeSpec::Bdf2, true) => (2.0 / 3.0, 0.0),
        _ => (1.0, 0.0),
    }
}

/// Rotate unit vector `t` by the rotation vector `angle` (axis * angle, Rodrigues).
pub fn rotate(t: Vec3, angle: Vec3) -> Vec3 {
    let theta = angle.norm();
    if theta < 1e-300 {
        return t;
    }
    let axis = angle / theta;
    let (sin, cos) = theta.sin_cos();
    let rotated = t * cos + axis.cross(&t) * sin + axis * axis.dot(&t) * (1.0 - cos);
    rotated.normalize()
}

/// Everything one tentative step reads.
pub struct StepInput<'a> {
    /// The scheme.
    pub scheme: SchemeSpec,
    /// dt.
    pub dt: f64,
    /// Accepted Y^n.
    pub positions: &'a [Vec3],
    /// Accepted t^n.
    pub tangents: &'a [Vec3],
    /// The current iterate's motion (V^n, Omega^n).
    pub motion: &'a Motion,
    /// The last accepted step's motion (V^{n-1}, Omega^{n-1}), if any.
    pub previous: Option<&'a Motion>,
}

/// The tentative configuration Y^{n+1}, t^{n+1}, and the rotation vectors applied.
pub fn advance(
    input: &StepInput<'_>,
    positions: &mut [Vec3],
    tangents: &mut [Vec3],
    rotations: &mut [Vec3],
) {
    let (now, before) = velocity_weights(input.scheme, input.previous.is_some());
    for p in 0..input.positions.len() {
        let mut velocity = now * input.motion.velocities[p];
        let mut angular = now * input.motion.angular_velocities[p];
        if let Some(previous) = input.previous {
            velocity += before * previous.velocities[p];
            angular += before * previous.angular_velocities[p];
        }
        positions[p] = input.positions[p] + input.dt * velocity;
        rotations[p] = input.dt * angular;
        tangents[p] = rotate(input.tangents[p], rotations[p]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_keeps_unit_length_and_turns_by_the_angle() {
        let t = Vec3::new(1.0, 0.0, 0.0);
        let turned = rotate(t, Vec3::new(0.0, 0.0, 0.3));
        assert!((turned.norm() - 1.0).abs() < 1e-15);
        assert!((turned.y.atan2(turned.x) - 0.3).abs() < 1e-15);
    }
}
