//! Does a block's weight fall inside the support of its lumped points? With 4 LPs on a
//! b-wide face the outermost LP sits at b/3 from the centre, so the LP model topples when
//! tan θ > (2/3)(b/h), not b/h; `lp_refine` r moves it to (1 − 1/(3·2^r))·b/2. This module
//! tells, at set-up, when that difference decides a block's stability.

use super::lumped::{lumped_points, LumpedPointGeom};
use super::LpRule;
use crate::geometry::Vec3;

/// Where the line of action of a block's weight meets its (single) supporting face.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Support {
    /// Inside the hull of the LPs: both the LP model and the exact block stand (on moments).
    InsideLumpedPoints,
    /// Inside the face but outside the LP hull: the LP model topples, the exact block
    /// does not. Carries the smallest `lp_refine` (≤ 5) that brings it inside, if any.
    OnlyInsideFace(Option<u32>),
    /// Outside the face: both topple.
    OutsideFace,
}

/// Classifies the support of a block with centroid `centroid` under gravity `g` on a contact
/// polygon (counter-clockwise about `normal`) carrying `lps`.
pub fn classify(
    polygon: &[Vec3],
    normal: Vec3,
    lps: &[LumpedPointGeom],
    rule: LpRule,
    centroid: Vec3,
    g: Vec3,
) -> Option<Support> {
    let gn = g.dot(&normal);
    if gn.abs() < 1e-12 * g.norm() || polygon.len() < 3 {
        return None;
    }
    // Weight line x = centroid + t·g meets the plane normal·x = normal·polygon[0].
    let t = normal.dot(&(polygon[0] - centroid)) / gn;
    let p = centroid + g * t;
    let (u, w) = basis(normal);
    let to2 = |x: &Vec3| [(x - polygon[0]).dot(&u), (x - polygon[0]).dot(&w)];
    let p2 = to2(&p);
    let poly2: Vec<[f64; 2]> = polygon.iter().map(to2).collect();
    if !inside_convex(&poly2, p2) {
        return Some(Support::OutsideFace);
    }
    let inside_lps = |l: &[LumpedPointGeom]| {
        let pts: Vec<[f64; 2]> = l.iter().map(|g| to2(&g.position)).collect();
        inside_convex(&convex_hull(pts), p2)
    };
    if inside_lps(lps) {
        return Some(Support::InsideLumpedPoints);
    }
    let fix = if rule == LpRule::TriangleCentroid {
        (1..=crate::scene::MAX_LP_REFINE).find(|&r| inside_lps(&lumped_points(polygon, rule, r)))
    } else {
        None
    };
    Some(Support::OnlyInsideFace(fix))
}

fn basis(n: Vec3) -> (Vec3, Vec3) {
    let a = if n.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let u = n.cross(&a).normalize();
    (u, n.cross(&u))
}

fn cross2(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// Strictly inside a counter-clockwise convex polygon.
fn inside_convex(poly: &[[f64; 2]], p: [f64; 2]) -> bool {
    let n = poly.len();
    n >= 3 && (0..n).all(|i| cross2(poly[i], poly[(i + 1) % n], p) > 0.0)
}

/// Counter-clockwise convex hull (Andrew's monotone chain).
fn convex_hull(mut pts: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let mut lower: Vec<[f64; 2]> = Vec::new();
    for &p in &pts {
        while lower.len() >= 2 && cross2(lower[lower.len() - 2], lower[lower.len() - 1], p) <= 0.0 {
            lower.pop();
        }
        lower.push(p);
    }
    let mut upper: Vec<[f64; 2]> = Vec::new();
    for &p in pts.iter().rev() {
        while upper.len() >= 2 && cross2(upper[upper.len() - 2], upper[upper.len() - 1], p) <= 0.0 {
            upper.pop();
        }
        upper.push(p);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}
