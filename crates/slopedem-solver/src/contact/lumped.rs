//! Lumped points (LPs) on a contact polygon (contract "Lumped points"; seed paper 3.1.2, 3.2).

use super::LpRule;
use crate::geometry::{polygon_area_centroid, Vec3};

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
///   be 0 for this rule (the scene validator enforces it; it is ignored here).
///
/// The areas always sum to the polygon's area, and the area-weighted mean of the LP positions
/// is the polygon's centroid C under both rules. LPs come in corner order (for refined
/// triangles, triangle by triangle). A degenerate polygon (fewer than 3 corners or zero area)
/// gives no LPs.
pub fn lumped_points(polygon: &[Vec3], rule: LpRule, refine: u32) -> Vec<LumpedPointGeom> {
    let (area, c, normal) = polygon_area_centroid(polygon);
    if polygon.len() < 3 || area.is_nan() || area <= 0.0 {
        return Vec::new();
    }
    let n = polygon.len();
    let tri_area = |p: &Vec3, q: &Vec3, r: &Vec3| 0.5 * (q - p).cross(&(r - p)).dot(&normal);
    match rule {
        LpRule::TriangleCentroid => {
            let mut out = Vec::with_capacity(n * 4usize.saturating_pow(refine).min(1 << 16));
            for i in 0..n {
                subdivide(
                    [c, polygon[i], polygon[(i + 1) % n]],
                    refine,
                    &tri_area,
                    &mut out,
                );
            }
            out
        }
        LpRule::CornerMidpoint => {
            let shares: Vec<f64> = (0..n)
                .map(|i| tri_area(&c, &polygon[i], &polygon[(i + 1) % n]))
                .collect();
            (0..n)
                .map(|i| LumpedPointGeom {
                    position: (c + polygon[i]) * 0.5,
                    area: 0.5 * (shares[(i + n - 1) % n] + shares[i]),
                })
                .collect()
        }
    }
}

/// Splits a triangle `depth` times into four by its edge midpoints, pushing one LP per leaf.
fn subdivide(
    t: [Vec3; 3],
    depth: u32,
    area: &dyn Fn(&Vec3, &Vec3, &Vec3) -> f64,
    out: &mut Vec<LumpedPointGeom>,
) {
    if depth == 0 {
        out.push(LumpedPointGeom {
            position: (t[0] + t[1] + t[2]) / 3.0,
            area: area(&t[0], &t[1], &t[2]),
        });
        return;
    }
    let m01 = (t[0] + t[1]) * 0.5;
    let m12 = (t[1] + t[2]) * 0.5;
    let m20 = (t[2] + t[0]) * 0.5;
    subdivide([t[0], m01, m20], depth - 1, area, out);
    subdivide([m01, t[1], m12], depth - 1, area, out);
    subdivide([m20, m12, t[2]], depth - 1, area, out);
    subdivide([m01, m12, m20], depth - 1, area, out);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(a: f64) -> Vec<Vec3> {
        let h = a / 2.0;
        vec![
            Vec3::new(-h, -h, 0.0),
            Vec3::new(h, -h, 0.0),
            Vec3::new(h, h, 0.0),
            Vec3::new(-h, h, 0.0),
        ]
    }

    fn has_point(lps: &[LumpedPointGeom], p: Vec3, area: f64) -> bool {
        lps.iter()
            .any(|l| (l.position - p).norm() < 1e-12 && (l.area - area).abs() < 1e-12)
    }

    fn check_moments(poly: &[Vec3], lps: &[LumpedPointGeom]) {
        let (area, c, _) = polygon_area_centroid(poly);
        let sum: f64 = lps.iter().map(|l| l.area).sum();
        assert!((sum - area).abs() < 1e-12 * area, "areas {sum} vs {area}");
        let mean = lps.iter().map(|l| l.position * l.area).sum::<Vec3>() / sum;
        assert!(
            (mean - c).norm() < 1e-12,
            "LP mean {mean:?} vs centroid {c:?}"
        );
        assert!(lps.iter().all(|l| l.area > 0.0));
    }

    #[test]
    fn square_triangle_centroid_rule() {
        let a = 2.0;
        let lps = lumped_points(&square(a), LpRule::TriangleCentroid, 0);
        assert_eq!(lps.len(), 4);
        for p in [
            Vec3::new(a / 3.0, 0.0, 0.0),
            Vec3::new(-a / 3.0, 0.0, 0.0),
            Vec3::new(0.0, a / 3.0, 0.0),
            Vec3::new(0.0, -a / 3.0, 0.0),
        ] {
            assert!(has_point(&lps, p, a * a / 4.0), "{p:?} in {lps:?}");
        }
    }

    #[test]
    fn square_corner_midpoint_rule() {
        let a = 2.0;
        let lps = lumped_points(&square(a), LpRule::CornerMidpoint, 0);
        assert_eq!(lps.len(), 4);
        for (sx, sy) in [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)] {
            assert!(has_point(
                &lps,
                Vec3::new(sx * a / 4.0, sy * a / 4.0, 0.0),
                a * a / 4.0
            ));
        }
    }

    #[test]
    fn refinement_counts_areas_and_outermost_point() {
        let a = 3.0;
        let sq = square(a);
        for r in 0..=4u32 {
            let lps = lumped_points(&sq, LpRule::TriangleCentroid, r);
            assert_eq!(lps.len(), 4usize.pow(r) * 4);
            check_moments(&sq, &lps);
            // The farthest LP along +x (its distance from the centre measured along the axis).
            let outer = lps
                .iter()
                .map(|l| l.position.x)
                .fold(f64::NEG_INFINITY, f64::max);
            let expect = (1.0 - 1.0 / (3.0 * 2f64.powi(r as i32))) * a / 2.0;
            assert!((outer - expect).abs() < 1e-12, "r={r}: {outer} vs {expect}");
        }
    }

    #[test]
    fn triangle_and_pentagon_first_moment_exact() {
        let tri = vec![
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(4.0, 0.5, 1.0),
            Vec3::new(1.0, 3.0, 1.0),
        ];
        let pent: Vec<Vec3> = (0..5)
            .map(|k| {
                let t = 2.0 * std::f64::consts::PI * k as f64 / 5.0 + 0.3;
                let r = 1.0 + 0.3 * (k as f64); // irregular, still convex
                Vec3::new(r * t.cos() + 7.0, r * t.sin() - 2.0, 0.5 * r * t.cos())
            })
            .collect();
        for poly in [&tri, &pent] {
            for r in 0..=2 {
                let lps = lumped_points(poly, LpRule::TriangleCentroid, r);
                assert_eq!(lps.len(), poly.len() * 4usize.pow(r));
                check_moments(poly, &lps);
            }
            let lps = lumped_points(poly, LpRule::CornerMidpoint, 0);
            assert_eq!(lps.len(), poly.len());
            check_moments(poly, &lps);
        }
    }

    #[test]
    fn degenerate_polygon_gives_no_points() {
        let seg = vec![Vec3::zeros(), Vec3::x(), Vec3::x() * 2.0];
        assert!(lumped_points(&seg, LpRule::TriangleCentroid, 0).is_empty());
        assert!(lumped_points(&seg[..2], LpRule::CornerMidpoint, 0).is_empty());
    }
}
