//! The overlap of two convex polygons in parallel planes: the area of a deformable block's
//! face quadrant (the part of its face an LP stands for) inside a contact face.

use super::{clip_convex, P2};
use crate::geometry::Vec3;

/// Area of the part of convex polygon `q` inside convex polygon `poly`, both projected along
/// the unit normal `n` (their planes are parallel), m².
pub fn overlap_area(poly: &[Vec3], q: &[Vec3], n: Vec3) -> f64 {
    let u = if n.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let u = (u - n * n.dot(&u)).normalize();
    let w = n.cross(&u);
    let flat = |pts: &[Vec3]| -> Vec<P2> {
        let mut v: Vec<P2> = pts.iter().map(|p| P2::new(p.dot(&u), p.dot(&w))).collect();
        if signed_area(&v) < 0.0 {
            v.reverse();
        }
        v
    };
    let clip = flat(poly);
    let mut cur = flat(q);
    let mut scratch = Vec::with_capacity(cur.len() + clip.len());
    clip_convex(&mut cur, &clip, &mut scratch, 0.0);
    signed_area(&cur).max(0.0)
}

/// Shoelace area of a 2-D polygon, positive when counter-clockwise.
fn signed_area(p: &[P2]) -> f64 {
    let n = p.len();
    (0..n)
        .map(|i| {
            let (a, b) = (p[i], p[(i + 1) % n]);
            a.x * b.y - a.y * b.x
        })
        .sum::<f64>()
        * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_quadrant_half_over_the_edge_keeps_half_its_area() {
        let sq = |x0: f64, y0: f64, s: f64, z: f64| {
            vec![
                Vec3::new(x0, y0, z),
                Vec3::new(x0 + s, y0, z),
                Vec3::new(x0 + s, y0 + s, z),
                Vec3::new(x0, y0 + s, z),
            ]
        };
        let face = sq(0.0, 0.0, 2.0, 0.0);
        let n = Vec3::z();
        assert!((overlap_area(&face, &sq(0.5, 0.5, 1.0, 0.01), n) - 1.0).abs() < 1e-12);
        assert!((overlap_area(&face, &sq(1.5, 0.5, 1.0, 0.0), n) - 0.5).abs() < 1e-12);
        let mut reversed = sq(1.5, 1.5, 1.0, 0.0);
        reversed.reverse();
        assert!((overlap_area(&face, &reversed, -n) - 0.25).abs() < 1e-12);
        assert_eq!(overlap_area(&face, &sq(3.0, 0.0, 1.0, 0.0), n), 0.0);
    }
}
