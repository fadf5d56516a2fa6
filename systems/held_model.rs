//! Held pillars in the `Bdf2` Jacobian model (MODEL.md section 4, "Initial Jacobian"):
//! a worm's model mobility is its beads' RPY mobility reduced by the pillars that hold
//! still near it, M_ww - M_wp M_pp^{-1} M_pw, with RPY blocks between the beads and the
//! pillar images whose surface lies within `MODEL_REACH` worm lengths of a bead: every
//! such periodic image for a backend with a periodic kernel (FCM, where the thin box
//! makes columns of the pillars), and only the image nearest to each bead for one that
//! pairs nearest images (RPY), so that the model holds what the backend holds. Without this reduction the model lets a bead beside a pillar
//! move as in open fluid, and Broyden spends its iterations learning the pillars'
//! slowing. The reduction only shapes the initial Jacobian: the step's equations use
//! the backend's own mobility with the pillars held exactly.

use crate::Vec3;
use crate::arrays::PillarView;
use crate::geometry::separation;
use crate::systems::hydro::fcm_grand_pair::unbounded_grand_mobility;
use crate::systems::hydro::local::LocalDrag;
use crate::systems::hydro::rpy::Rpy;
use nalgebra::DMatrix;

/// Pillar images whose surface is within this many worm lengths of a bead enter the
/// model.
pub const MODEL_REACH: f64 = 0.5;

/// The reach of the held pillars in the model that keeps the stresslets
/// (`held_grand_mobility`): 11 unknowns an image make a wider reach costly, and the
/// stresslets' coupling is short-ranged. On the paper's lattice (0.6 periods, full model)
/// reaches of 0.5, 0.2, 0.1 and 0.05 worm lengths took 3.21, 3.38, 3.53 and 3.82
/// constraint iterations per step, and 0.2 the least time.
pub const RIGID_MODEL_REACH: f64 = 0.2;

/// The held pillars as a backend sees them.
#[derive(Debug, Clone, Copy)]
pub struct HeldPillars<'a> {
    /// The pillars.
    pub pillars: &'a PillarView,
    /// The periodic box, if any.
    pub periodic_box: Option<[f64; 3]>,
    /// Whether the backend couples every periodic image (else the nearest ones).
    pub every_image: bool,
}

/// The pillar images (centre, radius) whose surface is within `reach` of a bead: all of
/// them when the backend couples every image, else those nearest to some bead.
fn nearby_images(positions: &[Vec3], held: &HeldPillars, reach: f64) -> Vec<(Vec3, f64)> {
    let HeldPillars {
        pillars,
        periodic_box,
        every_image,
    } = *held;
    if !every_image {
        let mut images: Vec<(Vec3, f64)> = Vec::new();
        for (c, radius) in pillars.centres().iter().zip(pillars.radii()) {
            for y in positions {
                let image = y + separation(*c, *y, periodic_box);
                let gap = positions
                    .iter()
                    .map(|x| (x - image).norm() - radius)
                    .fold(f64::INFINITY, f64::min);
                let known = images
                    .iter()
                    .any(|(other, _)| (other - image).norm() < 1e-9 * radius);
                if gap <= reach && !known {
                    images.push((image, *radius));
                }
            }
        }
        return images;
    }
    let Some(centre) = positions.first() else {
        return Vec::new();
    };
    // Every bead lies within `span` of the first one.
    let span = positions
        .iter()
        .map(|y| separation(*y, *centre, periodic_box).norm())
        .fold(0.0, f64::max);
    let mut images = Vec::new();
    for (c, radius) in pillars.centres().iter().zip(pillars.radii()) {
        let offset = separation(*c, *centre, periodic_box);
        // The nearest image is nearest along every axis: a pillar farther than
        // span + reach + R along one axis has no image within reach of any bead.
        if offset.iter().any(|d| d.abs() > span + reach + radius) {
            continue;
        }
        let nearest = *centre + offset;
        let counts = periodic_box.map_or([0; 3], |lengths| {
            lengths.map(|l| ((span + reach + radius) / l).ceil() as i64)
        });
        for i in -counts[0]..=counts[0] {
            for j in -counts[1]..=counts[1] {
                for k in -counts[2]..=counts[2] {
                    let shift = periodic_box.map_or(Vec3::zeros(), |l| {
                        Vec3::new(i as f64 * l[0], j as f64 * l[1], k as f64 * l[2])
                    });
                    let image = nearest + shift;
                    let gap = positions
                        .iter()
                        .map(|y| (y - image).norm() - radius)
                        .fold(f64::INFINITY, f64::min);
                    if gap <= reach {
                        images.push((image, *radius));
                    }
                }
            }
        }
    }
    images
}

/// M <- M - M_wp M_pp^{-1} M_pw for the worm's `positions` (beads of radius `radius`,
/// `mobility` ordered [F_0..F_{N-1}, T_0..T_{N-1}]), with the pillar images within
/// `reach` held (every image, or the nearest ones: see the module doc). Positions must
/// be unwrapped along the worm (as the solver keeps them).
/// Leaves `mobility` unchanged when no image is near or the pillar block is singular.
pub fn reduce_by_held_pillars(
    mobility: &mut DMatrix<f64>,
    viscosity: f64,
    positions: &[Vec3],
    radius: f64,
    held: &HeldPillars,
    reach: f64,
) {
    let images = nearby_images(positions, held, reach);
    let rpy = Rpy::new(viscosity);
    let drag = LocalDrag::new(viscosity);
    if images.is_empty() {
        return;
    }
    let n = positions.len();
    let p = images.len();
    // Generalized pillar order [F_0..F_{P-1}, T_0..T_{P-1}].
    let mut coupling = DMatrix::zeros(6 * n, 6 * p);
    for (b, y) in positions.iter().enumerate() {
        for (q, (c, big)) in images.iter().enumerate() {
            let Some(blocks) = rpy.pair(y - c, radius, *big) else {
                return;
            };
            blocks.place(&mut coupling, [3 * b, 3 * (n + b)], [3 * q, 3 * (p + q)]);
        }
    }
    let mut held = DMatrix::zeros(6 * p, 6 * p);
    for (q, (c, big)) in images.iter().enumerate() {
        for d in 0..3 {
            held[(3 * q + d, 3 * q + d)] = drag.translational(*big);
            held[(3 * (p + q) + d, 3 * (p + q) + d)] = drag.rotational(*big);
        }
        for (s, (other, small)) in images.iter().enumerate().filter(|(s, _)| *s != q) {
            let Some(blocks) = rpy.pair(c - other, *big, *small) else {
                return;
            };
            blocks.place(&mut held, [3 * q, 3 * (p + q)], [3 * s, 3 * (p + s)]);
        }
    }
    let Some(cholesky) = held.cholesky() else {
        return;
    };
    let solved = cholesky.solve(&coupling.transpose());
    *mobility -= &coupling * solved;
}

/// The worm's unbounded FCM grand mobility (11N x 11N, particle by particle
/// [F_p, tau_p, S_p] -> [V_p, Omega_p, E_p]) with the pillar images within `reach`
/// held still and rigid: the Schur complement G_ww - G_wp G_pp^{-1} G_pw of the grand
/// mobility of beads and images, with every image's force, torque and stresslet
/// eliminated (G_pp is symmetric and indefinite, so it is solved by LU). The grand
/// mobility alone when no image is near or G_pp is singular.
pub fn held_grand_mobility(
    viscosity: f64,
    positions: &[Vec3],
    radius: f64,
    held: &HeldPillars,
    reach: f64,
) -> DMatrix<f64> {
    let n = positions.len();
    let images = nearby_images(positions, held, reach);
    let all: Vec<Vec3> = positions
        .iter()
        .copied()
        .chain(images.iter().map(|(c, _)| *c))
        .collect();
    let radii: Vec<f64> = std::iter::repeat_n(radius, n)
        .chain(images.iter().map(|(_, r)| *r))
        .collect();
    let grand = unbounded_grand_mobility(&all, &radii, viscosity);
    let (w, p) = (11 * n, 11 * images.len());
    let worm = grand.view((0, 0), (w, w)).into_owned();
    if p == 0 {
        return worm;
    }
    let Some(solved) = grand
        .view((w, w), (p, p))
        .into_owned()
        .lu()
        .solve(&grand.view((w, 0), (p, w)).into_owned())
    else {
        return worm;
    };
    worm - grand.view((0, w), (w, p)) * solved
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mobility::assemble_mobility;

    /// In open fluid with every pillar in reach, the reduced model is the Schur
    /// complement of the RPY grand mobility of beads and pillars.
    #[test]
    fn the_reduction_is_the_schur_complement_of_the_rpy_grand_mobility() {
        let beads = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(2.2, 0.3, 0.0),
            Vec3::new(4.4, 0.1, 0.2),
        ];
        let pillar_centres = vec![Vec3::new(2.0, 7.5, 0.0), Vec3::new(-4.0, -6.0, 1.0)];
        let pillars = PillarView::new(pillar_centres.clone(), vec![5.84, 4.0]);
        let all: Vec<Vec3> = beads.iter().copied().chain(pillar_centres).collect();
        let radii = [1.0, 1.0, 1.0, 5.84, 4.0];
        let grand = assemble_mobility(&mut Rpy::new(1.0), &all, &radii).unwrap();
        // Generalized order [F_0..F_4, T_0..T_4]: beads are particles 0..3.
        let moving: Vec<usize> = (0..9).chain(15..24).collect();
        let held: Vec<usize> = (9..15).chain(24..30).collect();
        let pick = |rows: &[usize], cols: &[usize]| {
            DMatrix::from_fn(rows.len(), cols.len(), |i, j| grand[(rows[i], cols[j])])
        };
        let expected = pick(&moving, &moving)
            - pick(&moving, &held)
                * pick(&held, &held).try_inverse().unwrap()
                * pick(&held, &moving);
        let mut model = pick(&moving, &moving);
        for every_image in [true, false] {
            let mut model = model.clone();
            let held = HeldPillars {
                pillars: &pillars,
                periodic_box: None,
                every_image,
            };
            reduce_by_held_pillars(&mut model, 1.0, &beads, 1.0, &held, 100.0);
            let error = (&model - &expected).amax();
            assert!(error < 1e-12 * expected.amax(), "error {error:e}");
        }
        let held = HeldPillars {
            pillars: &pillars,
            periodic_box: None,
            every_image: true,
        };
        reduce_by_held_pillars(&mut model, 1.0, &beads, 1.0, &held, 100.0);
        let error = (&model - &expected).amax();
        assert!(error < 1e-12 * expected.amax(), "error {error:e}");
        // The pillars slow the beads: the model changed.
        assert!((&model - pick(&moving, &moving)).amax() > 1e-3 * expected.amax());
    }

    /// In a periodic box the images of a pillar within reach are held, the others not.
    #[test]
    fn the_pillar_images_within_reach_are_held() {
        let pillars = PillarView::new(vec![Vec3::new(53.0, 0.0, 0.0)], vec![5.0]);
        let beads = [Vec3::new(-5.0, 0.0, 0.0), Vec3::new(-3.0, 0.0, 0.0)];
        let periodic_box = Some([50.0, 50.0, 12.0]);
        // The pillar's nearest image is at x = 3, its surface 1 from the last bead; its
        // z-images are at gaps sqrt(36 + 144) - 5 = 8.42 and sqrt(36 + 576) - 5 = 19.74.
        let held = |every_image| HeldPillars {
            pillars: &pillars,
            periodic_box,
            every_image,
        };
        let within = |reach: f64| nearby_images(&beads, &held(true), reach);
        let nearest = |reach: f64| nearby_images(&beads, &held(false), reach);
        assert_eq!(nearest(0.5).len(), 0);
        assert_eq!(nearest(20.0).len(), 1);
        assert!((nearest(20.0)[0].0 - Vec3::new(3.0, 0.0, 0.0)).norm() < 1e-12);
        assert_eq!(within(0.5).len(), 0);
        assert_eq!(within(1.5).len(), 1);
        assert!((within(1.5)[0].0 - Vec3::new(3.0, 0.0, 0.0)).norm() < 1e-12);
        assert_eq!(within(8.0).len(), 1);
        assert_eq!(within(9.0).len(), 3);
        assert_eq!(within(20.0).len(), 5);
    }
}
