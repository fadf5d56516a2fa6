//! The pillar lattice of a run, inferred from the pillar centres: in the plane of motion
//! (pillars act as columns, MODEL.md section 1, so z is ignored), the nearest-neighbour
//! spacing q under the periodic box's minimum image, and the kind from the number of
//! nearest neighbours of each pillar (4: square, 6: hexagonal), and its orientation (a
//! nearest-neighbour bond of the first pillar, which is the origin of lattice
//! coordinates). Headings are folded by the lattice's symmetry, so that 45 degrees is a
//! square lattice's diagonal.

/// The kind of a pillar lattice.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LatticeKind {
    /// Four nearest neighbours; headings fold into [0, 45] degrees.
    Square,
    /// Six nearest neighbours; headings fold into [0, 30] degrees.
    Hexagonal,
}

impl LatticeKind {
    /// The name written to the output.
    pub fn name(self) -> &'static str {
        match self {
            Self::Square => "square",
            Self::Hexagonal => "hexagonal",
        }
    }

    /// The angle between equivalent lattice directions (90 or 60 degrees).
    fn symmetry_degrees(self) -> f64 {
        match self {
            Self::Square => 90.0,
            Self::Hexagonal => 60.0,
        }
    }

    /// A heading (degrees from +x) folded into [0, half the symmetry angle].
    pub fn fold(self, heading_degrees: f64) -> f64 {
        let period = self.symmetry_degrees();
        let reduced = heading_degrees.rem_euclid(period);
        reduced.min(period - reduced)
    }
}

/// A pillar lattice: its kind and nearest-neighbour spacing q.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lattice {
    /// Square or hexagonal.
    pub kind: LatticeKind,
    /// Centre-to-centre spacing q.
    pub spacing: f64,
    /// The first pillar's centre (x, y).
    pub origin: [f64; 2],
    /// Unit vector along a nearest-neighbour bond from it (the lattice axis a1 / q).
    pub axis: [f64; 2],
}

/// Relative tolerance for two distances to count as the same neighbour shell.
const SHELL_TOLERANCE: f64 = 1e-3;

/// In-plane vectors from pillar `i` to every other pillar and to every periodic image
/// (its own included) in the neighbouring cells.
fn bonds_from(i: usize, centres: &[[f64; 2]], box_xy: Option<[f64; 2]>) -> Vec<[f64; 2]> {
    let shifts: Vec<[f64; 2]> = match box_xy {
        Some([lx, ly]) => (-1..=1)
            .flat_map(|a| (-1..=1).map(move |b| [f64::from(a) * lx, f64::from(b) * ly]))
            .collect(),
        None => vec![[0.0, 0.0]],
    };
    let [xi, yi] = centres[i];
    let mut out = Vec::new();
    for (j, &[xj, yj]) in centres.iter().enumerate() {
        for &[sx, sy] in &shifts {
            let bond = [xj + sx - xi, yj + sy - yi];
            if j != i || bond != [0.0, 0.0] {
                out.push(bond);
            }
        }
    }
    out
}

/// The lattice of pillars at `centres` (x, y) in a box with in-plane edges `box_xy`
/// (none: free space, where edge pillars have fewer neighbours and the best-surrounded
/// pillar decides). `None` for no pillars or a count that is neither 4 nor 6.
pub fn infer(centres: &[[f64; 2]], box_xy: Option<[f64; 2]>) -> Option<Lattice> {
    let length = |b: &[f64; 2]| b[0].hypot(b[1]);
    let per_pillar: Vec<Vec<f64>> = (0..centres.len())
        .map(|i| bonds_from(i, centres, box_xy).iter().map(length).collect())
        .collect();
    let spacing = per_pillar
        .iter()
        .flatten()
        .copied()
        .filter(|d| *d > 0.0)
        .fold(f64::INFINITY, f64::min);
    if !spacing.is_finite() {
        return None;
    }
    let neighbours = per_pillar
        .iter()
        .map(|ds| {
            ds.iter()
                .filter(|d| (**d - spacing).abs() <= SHELL_TOLERANCE * spacing)
                .count()
        })
        .max()?;
    let kind = match neighbours {
        4 => LatticeKind::Square,
        6 => LatticeKind::Hexagonal,
        _ => return None,
    };
    let nearest = bonds_from(0, centres, box_xy)
        .into_iter()
        .find(|b| (length(b) - spacing).abs() <= SHELL_TOLERANCE * spacing)?;
    let axis = nearest.map(|c| c / length(&nearest));
    Some(Lattice {
        kind,
        spacing,
        origin: centres[0],
        axis,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_and_hexagonal_lattices_and_folding() {
        let square = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]];
        let found = infer(&square, Some([2.0, 2.0])).unwrap();
        assert_eq!(found.kind, LatticeKind::Square);
        assert!((found.spacing - 1.0).abs() < 1e-12);
        assert_eq!(found.origin, [0.0, 0.0]);
        assert!(
            found.axis[0].abs() + found.axis[1].abs() == 1.0,
            "{:?}",
            found.axis
        );
        // A square lattice turned by 30 degrees: the axis is a bond, at 30 + k 90 degrees.
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let turned: Vec<[f64; 2]> = (-2..=2)
            .flat_map(|i| (-2..=2).map(move |j| (f64::from(i), f64::from(j))))
            .map(|(i, j)| [5.0 + c * i - s * j, 1.0 + s * i + c * j])
            .collect();
        let found = infer(&turned, None).unwrap();
        assert_eq!(found.kind, LatticeKind::Square);
        let angle = found.axis[1].atan2(found.axis[0]).to_degrees();
        assert!(
            (angle - 30.0)
                .rem_euclid(90.0)
                .min((30.0 - angle).rem_euclid(90.0))
                < 1e-9,
            "{angle}"
        );
        let h = 3f64.sqrt() / 2.0;
        let hex = [[0.0, 0.0], [0.5, h]];
        let found = infer(&hex, Some([1.0, 2.0 * h])).unwrap();
        assert_eq!(found.kind, LatticeKind::Hexagonal);
        assert_eq!(LatticeKind::Square.fold(-135.0), 45.0);
        assert_eq!(LatticeKind::Square.fold(100.0), 10.0);
        assert_eq!(LatticeKind::Hexagonal.fold(50.0), 10.0);
        assert!(infer(&[], None).is_none());
    }
}
