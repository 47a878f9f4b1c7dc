//! Lumped points (LPs) on a contact polygon (contract "Lumped points"; seed paper 3.1.2, 3.2).

use crate::geometry::Vec3;
use crate::scene::LpRule;

/// One lumped point: where its springs act and the area they represent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LumpedPointGeom {
    /// Position on the contact polygon, m.
    pub position: Vec3,
    /// Tributary area, m² (the LP's springs are k·area).
    pub area: f64,
}

/// Places the lumped points of a convex contact polygon (corners P1..Pn, area centroid C):
/// - `TriangleCentroid`: LP i at the centroid of triangle (C, Pi, Pi+1) with its area; with
///   `refine` r each triangle is split r times into four by its edge midpoints and every small
///   triangle gives an LP at its centroid with its area (4^r per triangle).
/// - `CornerMidpoint` (BPEC): LP i at the midpoint of C–Pi, carrying the median-dual share
///   of Pi: half of triangle (C, Pi−1, Pi) plus half of triangle (C, Pi, Pi+1). `refine` must
///   be 0 for this rule (the scene validator enforces it).
///
/// The areas always sum to the polygon's area.
pub fn lumped_points(polygon: &[Vec3], rule: LpRule, refine: u32) -> Vec<LumpedPointGeom> {
    let _ = (polygon, rule, refine);
    todo!("contact helper")
}
