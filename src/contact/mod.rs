//! Contact faces found once at set-up (the face-to-face model keeps its topology fixed):
//! pairs of coplanar, opposed, overlapping faces of two blocks, with their contact polygon
//! (convex clipping in the common plane), and the lumped points placed on it ([`lumped`]).

pub mod lumped;
pub mod support;

use crate::geometry::{ConvexPolyhedron, Vec3};

/// A contact face between blocks `a` and `b` (indices into the block list, a < b unless `a`
/// is fixed and `b` free, see [`find_contacts`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ContactFace {
    /// First block.
    pub a: usize,
    /// Second block.
    pub b: usize,
    /// Face index on block a.
    pub face_a: usize,
    /// Face index on block b.
    pub face_b: usize,
    /// Unit outward normal of face a (points from a into b).
    pub normal: Vec3,
    /// Intersection polygon of the two faces, lying in face a's plane, counter-clockwise seen
    /// along −normal... i.e. counter-clockwise about `normal` (right-hand rule).
    pub polygon: Vec<Vec3>,
    /// Polygon area, m².
    pub area: f64,
    /// Initial separation of face b's plane from face a's along `normal`, m: > 0 an open gap
    /// (up to max_gap), < 0 an overlap (within tolerance), 0 touching.
    pub gap: f64,
}

/// Finds every contact face among `blocks` at set-up: faces of two different blocks whose
/// outward normals are opposed, whose planes coincide within `tolerance` (or are separated by
/// a gap of at most `max_gap`), and whose polygons overlap with positive area. Pairs where
/// both blocks are fixed (`fixed[i]`) are skipped. A broad phase (sorted/grid AABB overlap)
/// keeps this near n log n. The result is sorted by (a, b, face_a, face_b), so it is the same
/// on every run and thread count.
pub fn find_contacts(
    blocks: &[ConvexPolyhedron],
    fixed: &[bool],
    tolerance: f64,
    max_gap: f64,
) -> Vec<ContactFace> {
    let _ = (blocks, fixed, tolerance, max_gap);
    todo!("contact helper")
}
