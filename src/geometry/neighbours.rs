//! Cell lists: points binned into cubic-ish cells at least `reach` wide, so that every
//! point within `reach` of a query point (through the nearest periodic image when there
//! is a box, MODEL.md section 3) lies in the query's cell or one of its 26 neighbours.
//! The barrier, the fast FCM pair corrections and the scene's placement checks use it to
//! find near pairs in time linear in the particle count. Cells are kept in a hash map
//! keyed by integer cell coordinates, so free space (no box) costs nothing for the empty
//! space between distant bodies. In a box, an axis too short for three cells of width
//! `reach` has fewer, all of which neighbour every cell, so no pair is missed and none is
//! offered twice.

use crate::Vec3;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// A cell's integer coordinates (wrapped into the box along periodic axes).
type CellKey = [i64; 3];

/// Points binned by cell; each point is known by the index it was inserted with.
#[derive(Debug, Clone)]
pub struct CellList {
    /// The cells' widths.
    widths: [f64; 3],
    /// Cells per axis in a periodic box; `None` in free space.
    counts: Option<[i64; 3]>,
    lengths: Option<[f64; 3]>,
    cells: HashMap<CellKey, Vec<usize>, BuildHasherDefault<KeyHasher>>,
}

impl CellList {
    /// An empty list for neighbours within `reach`, in `periodic_box` or in free space.
    pub fn new(reach: f64, periodic_box: Option<[f64; 3]>) -> Self {
        // An infinite reach makes one cell; zero or NaN the narrowest cells.
        let reach = reach.max(f64::MIN_POSITIVE);
        let (widths, counts) = match periodic_box {
            Some(lengths) => {
                let counts = lengths.map(|l| ((l / reach).floor() as i64).max(1));
                (
                    [0, 1, 2].map(|d| lengths[d] / counts[d] as f64),
                    Some(counts),
                )
            }
            None => ([reach; 3], None),
        };
        Self {
            widths,
            counts,
            lengths: periodic_box,
            cells: HashMap::default(),
        }
    }

    /// A list holding `points`, each known by its index in the slice.
    pub fn of(points: &[Vec3], reach: f64, periodic_box: Option<[f64; 3]>) -> Self {
        let mut list = Self::new(reach, periodic_box);
        for (index, point) in points.iter().enumerate() {
            list.insert(index, *point);
        }
        list
    }

    /// Add the point `point`, known as `index`.
    pub fn insert(&mut self, index: usize, point: Vec3) {
        let key = self.key(point);
        self.cells.entry(key).or_default().push(index);
    }

    /// The cell holding `point` (positions may be unwrapped: they are wrapped here).
    fn key(&self, point: Vec3) -> CellKey {
        [0, 1, 2].map(|d| {
            let x = match self.lengths {
                Some(lengths) => point[d].rem_euclid(lengths[d]),
                None => point[d],
            };
            // `as` saturates, so a far or non-finite coordinate still names a cell.
            let cell = (x / self.widths[d]).floor() as i64;
            match self.counts {
                Some(counts) => cell.clamp(0, counts[d] - 1),
                None => cell,
            }
        })
    }

    /// Append to `found` the index of every point in the cells around `point`: a superset
    /// of the points within `reach` of it (nearest image), each once, in no set order.
    pub fn candidates(&self, point: Vec3, found: &mut Vec<usize>) {
        let centre = self.key(point);
        let [(xs, nx), (ys, ny), (zs, nz)] = [0, 1, 2].map(|d| self.neighbour_cells(d, centre[d]));
        for &x in &xs[..nx] {
            for &y in &ys[..ny] {
                for &z in &zs[..nz] {
                    if let Some(members) = self.cells.get(&[x, y, z]) {
                        found.extend_from_slice(members);
                    }
                }
            }
        }
    }

    /// Like [`Self::candidates`], sorted by index: the order of an all-pairs loop.
    pub fn sorted_candidates(&self, point: Vec3, found: &mut Vec<usize>) {
        found.clear();
        self.candidates(point, found);
        found.sort_unstable();
    }

    /// The cell coordinates along axis `d` that neighbour coordinate `c`, each once: the
    /// first `count` of the array.
    fn neighbour_cells(&self, d: usize, c: i64) -> ([i64; 3], usize) {
        match self.counts {
            Some(counts) if counts[d] < 3 => ([0, 1, 2], counts[d] as usize),
            Some(counts) => ([(c - 1).rem_euclid(counts[d]), c, (c + 1) % counts[d]], 3),
            None => ([c.saturating_sub(1), c, c.saturating_add(1)], 3),
        }
    }
}

/// A multiply-rotate hash of the three cell coordinates (the standard hasher's flood
/// protection is not needed for keys the engine computes itself).
#[derive(Debug, Default, Clone, Copy)]
pub struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }

    fn write_u64(&mut self, value: u64) {
        self.0 = (self.0.rotate_left(5) ^ value).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }

    fn write_i64(&mut self, value: i64) {
        self.write_u64(value as u64);
    }

    fn write_usize(&mut self, value: usize) {
        self.write_u64(value as u64);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::separation;

    /// A reproducible stream of numbers in [0, 1) (xorshift).
    fn uniform(state: &mut u64) -> f64 {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Every point within reach (nearest image) is a candidate, and none is offered twice,
    /// in boxes with one, two, three and many cells per axis, with unwrapped positions,
    /// and in free space.
    #[test]
    fn candidates_hold_every_near_point_once() {
        let mut state = 0x9e37_79b9_7f4a_7c15;
        for (lengths, reach) in [
            (Some([10.0, 10.0, 10.0]), 1.3),
            (Some([10.0, 4.0, 2.5]), 1.9),
            (Some([7.0, 3.1, 30.0]), 2.2),
            (None, 1.5),
        ] {
            let span = lengths.unwrap_or([12.0; 3]);
            let points: Vec<Vec3> = (0..400)
                .map(|_| {
                    // Up to two box lengths either side: unwrapped.
                    Vec3::from_fn(|d, _| (uniform(&mut state) * 5.0 - 2.0) * span[d])
                })
                .collect();
            let list = CellList::of(&points, reach, lengths);
            let mut found = Vec::new();
            for (i, p) in points.iter().enumerate() {
                list.sorted_candidates(*p, &mut found);
                let mut unique = found.clone();
                unique.dedup();
                assert_eq!(
                    unique.len(),
                    found.len(),
                    "{lengths:?}: a point offered twice"
                );
                for (j, q) in points.iter().enumerate() {
                    if separation(*p, *q, lengths).norm() < reach {
                        assert!(
                            found.binary_search(&j).is_ok(),
                            "{lengths:?}: {i}-{j} missed"
                        );
                    }
                }
            }
        }
    }
}
