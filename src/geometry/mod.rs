//! Geometry shared by scene checks and the physics stages: the separation of two points
//! under the periodic box's nearest-image convention (each pair interacts through its
//! nearest image, MODEL.md section 3) and the cell lists that find near pairs
//! (`neighbours`). It depends on nothing but the vector type, so both `scene` and
//! `systems` can use it without depending on each other.

pub mod neighbours;

pub use neighbours::CellList;

use crate::Vec3;

/// Separation vector a - b, with the nearest periodic image when there is a box.
pub fn separation(a: Vec3, b: Vec3, periodic_box: Option<[f64; 3]>) -> Vec3 {
    let mut d = a - b;
    if let Some(edges) = periodic_box {
        for axis in 0..3 {
            d[axis] -= edges[axis] * (d[axis] / edges[axis]).round();
        }
    }
    d
}
