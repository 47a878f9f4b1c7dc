//! Contact faces found once at set-up (the face-to-face model keeps its topology fixed):
//! pairs of coplanar, opposed, overlapping faces of two blocks, with their contact polygon
//! (convex clipping in the common plane), and the lumped points placed on it ([`lumped`]).

pub mod lumped;
pub mod overlap;
pub mod support;

use crate::geometry::{ConvexPolyhedron, Vec3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// How lumped points are placed on a contact polygon (contract, "Lumped points").
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum LpRule {
    /// LP i at the centroid of triangle (C, Pi, Pi+1), carrying its area (NURBM, the default).
    #[default]
    TriangleCentroid,
    /// LP i at the midpoint of C–Pi, carrying the polygon's share nearest to Pi (BPEC).
    CornerMidpoint,
}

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
///
/// Details:
/// - Orientation: `a` is the lower index, except that when exactly one block is fixed, `a` is
///   the fixed one (the reference face is on the block that never moves).
/// - The polygon is face b projected along `normal` onto face a's plane and clipped by face a
///   (Sutherland–Hodgman), with duplicate and collinear corners removed.
/// - Coplanarity is tested where the faces overlap: at every corner of the contact polygon the
///   separation of face b's plane from face a's along `normal` lies in
///   [−tolerance, max_gap + tolerance], and the faces are parallel within tolerance over the
///   polygon (|n_a × n_b| · diameter ≤ 2·tolerance). For parallel faces this is the same as
///   every vertex of face b lying in that band.
/// - An overlap narrower than `tolerance` (area ≤ tolerance × polygon diameter), such as
///   faces touching along an edge or at a point, is not a contact.
/// - `gap` is the separation averaged over the polygon (its value at the area centroid).
/// - Broad phase: AABBs grown by max_gap + tolerance, binned into a uniform grid whose cell is
///   the median block extent; each pair is examined in exactly one cell. Narrow phase in
///   parallel (rayon).
///
/// Panics if `fixed.len() != blocks.len()` or there are more than `u32::MAX` blocks.
pub fn find_contacts(
    blocks: &[ConvexPolyhedron],
    fixed: &[bool],
    tolerance: f64,
    max_gap: f64,
) -> Vec<ContactFace> {
    assert_eq!(
        fixed.len(),
        blocks.len(),
        "find_contacts: one fixed flag per block"
    );
    assert!(
        blocks.len() <= u32::MAX as usize,
        "find_contacts: too many blocks"
    );
    let n = blocks.len();
    if n < 2 {
        return Vec::new();
    }
    let params = Params::new(tolerance, max_gap);
    let margin = params.max_gap + params.tolerance;

    let boxes: Vec<(Vec3, Vec3)> = blocks
        .par_iter()
        .map(|b| {
            let (lo, hi) = b.aabb();
            (lo - Vec3::repeat(margin), hi + Vec3::repeat(margin))
        })
        .collect();
    let grid = Grid::new(&boxes);
    let ranges: Vec<[[u32; 3]; 2]> = boxes.par_iter().map(|b| grid.range(b)).collect();

    // (cell key, block) for every cell a block's box covers, sorted by cell.
    let mut entries: Vec<(u64, u32)> = ranges
        .par_iter()
        .enumerate()
        .flat_map_iter(|(i, r)| {
            let [lo, hi] = *r;
            (lo[2]..=hi[2]).flat_map(move |z| {
                (lo[1]..=hi[1]).flat_map(move |y| {
                    (lo[0]..=hi[0]).map(move |x| (Grid::key([x, y, z]), i as u32))
                })
            })
        })
        .collect();
    entries.par_sort_unstable();
    let mut starts: Vec<usize> = Vec::with_capacity(entries.len() / 4 + 2);
    for (k, e) in entries.iter().enumerate() {
        if k == 0 || e.0 != entries[k - 1].0 {
            starts.push(k);
        }
    }
    starts.push(entries.len());

    let overlap = |i: usize, j: usize| {
        let (a, b) = (&boxes[i], &boxes[j]);
        (0..3).all(|k| a.0[k] <= b.1[k] && b.0[k] <= a.1[k])
    };
    let mut out: Vec<ContactFace> = starts
        .par_windows(2)
        .map_init(Scratch::default, |scratch, w| {
            let cell = &entries[w[0]..w[1]];
            let here = Grid::unkey(cell[0].0);
            let mut found = Vec::new();
            for (p, &(_, i)) in cell.iter().enumerate() {
                // A stop request ends the search early (a crowded cell is quadratic in its
                // blocks); the caller does not use what it returns then.
                if p % 64 == 0 && crate::interrupt::requested() {
                    break;
                }
                for &(_, j) in &cell[p + 1..] {
                    let (i, j) = (i as usize, j as usize);
                    if (fixed[i] && fixed[j]) || !overlap(i, j) {
                        continue;
                    }
                    // Examine the pair only in the cell holding the low corner of the overlap.
                    let owner = [0, 1, 2].map(|k| ranges[i][0][k].max(ranges[j][0][k]));
                    if owner != here {
                        continue;
                    }
                    let (a, b) = if fixed[i] != fixed[j] {
                        if fixed[i] {
                            (i, j)
                        } else {
                            (j, i)
                        }
                    } else {
                        (i.min(j), i.max(j))
                    };
                    pair_contacts(blocks, a, b, &params, scratch, &mut found);
                }
            }
            found
        })
        .flatten_iter()
        .collect();
    out.par_sort_unstable_by_key(|c| (c.a, c.b, c.face_a, c.face_b));
    out
}

/// Reusable buffers of the narrow phase (one per worker task), to keep it allocation-free.
#[derive(Default)]
struct Scratch {
    clip: Vec<P2>,
    poly: Vec<P2>,
    next: Vec<P2>,
}

/// Coplanarity and gap settings of one search.
struct Params {
    tolerance: f64,
    max_gap: f64,
}

impl Params {
    /// Non-finite or negative settings count as 0.
    fn new(tolerance: f64, max_gap: f64) -> Params {
        let clean = |x: f64| if x.is_finite() { x.max(0.0) } else { 0.0 };
        Params {
            tolerance: clean(tolerance),
            max_gap: clean(max_gap),
        }
    }
}

/// The contact faces [`find_contacts`] would return with the fixed flags `fixed`, from the
/// faces `all` it returned with every block free (`fixed` all false, same tolerance and gap):
/// pairs of two fixed blocks are left out, and a pair whose fixed block has the higher index
/// is examined again from the fixed block's side (its reference faces), so the slope form
/// searches its blocks once and still gives set-up exactly the faces of a search with the
/// fixed flags. Sorted by (a, b, face_a, face_b).
pub fn orient_to_fixed(
    blocks: &[ConvexPolyhedron],
    all: &[ContactFace],
    fixed: &[bool],
    tolerance: f64,
    max_gap: f64,
) -> Vec<ContactFace> {
    let params = Params::new(tolerance, max_gap);
    let mut scratch = Scratch::default();
    let mut out = Vec::with_capacity(all.len());
    let mut k = 0;
    while k < all.len() {
        let (a, b) = (all[k].a, all[k].b);
        let end = k + all[k..].iter().take_while(|c| c.a == a && c.b == b).count();
        if fixed[a] && fixed[b] {
            // Never built.
        } else if fixed[b] && !fixed[a] {
            pair_contacts(blocks, b, a, &params, &mut scratch, &mut out);
        } else {
            out.extend_from_slice(&all[k..end]);
        }
        k = end;
    }
    out.par_sort_unstable_by_key(|c| (c.a, c.b, c.face_a, c.face_b));
    out
}

/// A uniform grid over the bounding boxes of all blocks.
struct Grid {
    origin: Vec3,
    cell: f64,
}

impl Grid {
    const BITS: u32 = 21;
    const MAX: u32 = (1 << Self::BITS) - 1;

    /// Cell size: the median box extent, grown until the boxes cover a moderate number of
    /// cells in total (so one huge block cannot blow up memory) and the grid fits the key.
    fn new(boxes: &[(Vec3, Vec3)]) -> Grid {
        let mut lo = Vec3::repeat(f64::INFINITY);
        let mut hi = Vec3::repeat(f64::NEG_INFINITY);
        for b in boxes {
            lo = lo.inf(&b.0);
            hi = hi.sup(&b.1);
        }
        let span = (hi - lo).max();
        let mut ext: Vec<f64> = boxes.par_iter().map(|b| (b.1 - b.0).max()).collect();
        let mid = ext.len() / 2;
        let (_, median, _) = ext.select_nth_unstable_by(mid, f64::total_cmp);
        let mut cell = median.max(span * 1e-6).max(f64::MIN_POSITIVE);
        cell = cell.max(span / (Self::MAX - 2) as f64);
        let limit = 32.0 * boxes.len() as f64 + 4096.0;
        loop {
            let grid = Grid { origin: lo, cell };
            let total: f64 = boxes
                .par_iter()
                .map(|b| {
                    let [l, h] = grid.range(b);
                    (0..3).map(|k| (h[k] - l[k] + 1) as f64).product::<f64>()
                })
                .sum();
            if total <= limit {
                return grid;
            }
            cell *= 2.0;
        }
    }

    fn index(&self, x: f64, k: usize) -> u32 {
        let i = ((x - self.origin[k]) / self.cell).floor();
        i.clamp(0.0, Self::MAX as f64) as u32
    }

    /// Inclusive cell range [lo, hi] covered by a box.
    fn range(&self, b: &(Vec3, Vec3)) -> [[u32; 3]; 2] {
        [
            [0, 1, 2].map(|k| self.index(b.0[k], k)),
            [0, 1, 2].map(|k| self.index(b.1[k], k)),
        ]
    }

    fn key(c: [u32; 3]) -> u64 {
        c[0] as u64 | (c[1] as u64) << Self::BITS | (c[2] as u64) << (2 * Self::BITS)
    }

    fn unkey(k: u64) -> [u32; 3] {
        let m = Self::MAX as u64;
        [
            (k & m) as u32,
            ((k >> Self::BITS) & m) as u32,
            ((k >> (2 * Self::BITS)) & m) as u32,
        ]
    }
}

pub(super) type P2 = nalgebra::Vector2<f64>;

fn cross2(a: &P2, b: &P2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Diameter (largest corner distance) of a point set.
fn diameter<'a, T>(pts: &'a [T], dist: impl Fn(&'a T, &'a T) -> f64) -> f64 {
    let mut d: f64 = 0.0;
    for (i, p) in pts.iter().enumerate() {
        for q in &pts[i + 1..] {
            d = d.max(dist(p, q));
        }
    }
    d
}

/// All contact faces between blocks `a` (reference faces) and `b`.
fn pair_contacts(
    blocks: &[ConvexPolyhedron],
    a: usize,
    b: usize,
    p: &Params,
    scratch: &mut Scratch,
    out: &mut Vec<ContactFace>,
) {
    let (pa, pb) = (&blocks[a], &blocks[b]);
    for (fa, face_a) in pa.faces.iter().enumerate() {
        for (fb, face_b) in pb.faces.iter().enumerate() {
            if face_a.normal.dot(&face_b.normal) > -0.5 {
                continue;
            }
            // Necessary: face b reaches the band [−tol, max_gap + tol] above face a's plane.
            let (mut smin, mut smax) = (f64::INFINITY, f64::NEG_INFINITY);
            for &v in &face_b.vertices {
                let s = face_a.normal.dot(&pb.vertices[v]) - face_a.offset;
                smin = smin.min(s);
                smax = smax.max(s);
            }
            if smax < -p.tolerance || smin > p.max_gap + p.tolerance {
                continue;
            }
            if !boxes_may_overlap(pa, fa, pb, fb, p) {
                continue;
            }
            if let Some(c) = face_pair(pa, fa, pb, fb, p, scratch) {
                out.push(ContactFace {
                    a,
                    b,
                    face_a: fa,
                    face_b: fb,
                    ..c
                });
            }
        }
    }
}

/// Necessary condition for an overlap wider than the tolerance, from the faces' AABBs: the
/// contact polygon lies in face a's box and in face b's box moved by at most
/// (max_gap + tolerance)·|n_k| along axis k, and its extent along axis k is at least
/// √(1 − n_k²) × its width, which must exceed the tolerance.
fn boxes_may_overlap(
    pa: &ConvexPolyhedron,
    fa: usize,
    pb: &ConvexPolyhedron,
    fb: usize,
    p: &Params,
) -> bool {
    let face_box = |poly: &ConvexPolyhedron, f: usize| {
        let mut lo = Vec3::repeat(f64::INFINITY);
        let mut hi = Vec3::repeat(f64::NEG_INFINITY);
        for &i in &poly.faces[f].vertices {
            lo = lo.inf(&poly.vertices[i]);
            hi = hi.sup(&poly.vertices[i]);
        }
        (lo, hi)
    };
    let (la, ha) = face_box(pa, fa);
    let (lb, hb) = face_box(pb, fb);
    let n = pa.faces[fa].normal;
    let round = 1e-9 * (ha - la).max().max((hb - lb).max());
    (0..3).all(|k| {
        let overlap = ha[k].min(hb[k]) - la[k].max(lb[k]);
        let slack = (p.max_gap + p.tolerance) * n[k].abs() + round;
        overlap + slack >= (1.0 - n[k] * n[k]).max(0.0).sqrt() * p.tolerance
    })
}

/// The contact of face `fa` of `pa` with face `fb` of `pb`, if any (block indices left 0).
fn face_pair(
    pa: &ConvexPolyhedron,
    fa: usize,
    pb: &ConvexPolyhedron,
    fb: usize,
    p: &Params,
    scratch: &mut Scratch,
) -> Option<ContactFace> {
    let (face_a, face_b) = (&pa.faces[fa], &pb.faces[fb]);
    let n = face_a.normal;
    let v0 = pa.vertices[face_a.vertices[0]];
    let o = v0 - n * (n.dot(&v0) - face_a.offset);
    let e = pa.vertices[face_a.vertices[1]] - v0;
    let u = (e - n * n.dot(&e)).normalize();
    let w = n.cross(&u);
    let to2 = |x: &Vec3| {
        let d = x - o;
        P2::new(u.dot(&d), w.dot(&d))
    };
    let Scratch { clip, poly, next } = scratch;
    clip.clear();
    clip.extend(face_a.vertices.iter().map(|&i| to2(&pa.vertices[i])));
    // Face b is counter-clockwise about n_b ≈ −n: reversed, it is counter-clockwise about n.
    poly.clear();
    poly.extend(face_b.vertices.iter().rev().map(|&i| to2(&pb.vertices[i])));
    let scale = diameter(clip, |a, b| (a - b).norm()).max(diameter(poly, |a, b| (a - b).norm()));
    if scale.is_nan() || scale <= 0.0 {
        return None;
    }
    let eps = 1e-10 * scale;
    clip_convex(poly, clip, next, eps);
    let merge = (1e-9 * scale).max(p.tolerance.min(1e-3 * scale));
    clean_polygon(poly, merge);
    let poly = &*poly;
    if poly.len() < 3 {
        return None;
    }
    let mut area = 0.0;
    let mut moment = P2::zeros();
    let c0 = poly[0];
    for k in 1..poly.len() - 1 {
        let (q, r) = (poly[k] - c0, poly[k + 1] - c0);
        let t = 0.5 * cross2(&q, &r);
        area += t;
        moment += (q + r) * (t / 3.0);
    }
    let diam = diameter(poly, |a, b| (a - b).norm());
    if area.is_nan() || area <= diam * p.tolerance.max(1e-9 * diam) {
        return None;
    }
    // Parallel within tolerance over the polygon, and inside the gap band at every corner.
    let nb = face_b.normal;
    if n.cross(&nb).norm() * diam > 2.0 * p.tolerance + 8.0 * f64::EPSILON * diam {
        return None;
    }
    let denom = nb.dot(&n); // ≈ −1
    let to3 = |q: &P2| o + u * q.x + w * q.y;
    let sep = |x: &Vec3| (face_b.offset - nb.dot(x)) / denom;
    let polygon: Vec<Vec3> = poly.iter().map(to3).collect();
    let band = -p.tolerance..=p.max_gap + p.tolerance;
    if !polygon.iter().all(|x| band.contains(&sep(x))) {
        return None;
    }
    let centroid = to3(&(c0 + moment / area));
    Some(ContactFace {
        a: 0,
        b: 0,
        face_a: fa,
        face_b: fb,
        normal: n,
        polygon,
        area,
        gap: sep(&centroid),
    })
}

/// Sutherland–Hodgman: replaces convex `cur` by its part inside convex `clip` (both
/// counter-clockwise; empty if less than a triangle is left). Points within `eps` of a clip
/// edge count as inside. `next` is a scratch buffer.
pub(super) fn clip_convex(cur: &mut Vec<P2>, clip: &[P2], next: &mut Vec<P2>, eps: f64) {
    for k in 0..clip.len() {
        let a = clip[k];
        let e = clip[(k + 1) % clip.len()] - a;
        let len = e.norm();
        if len == 0.0 {
            continue;
        }
        next.clear();
        let m = cur.len();
        for i in 0..m {
            let (s, t) = (cur[i], cur[(i + 1) % m]);
            let ds = cross2(&e, &(s - a)) / len;
            let dt = cross2(&e, &(t - a)) / len;
            if ds >= -eps {
                next.push(s);
            }
            if (ds > eps && dt < -eps) || (ds < -eps && dt > eps) {
                next.push(s + (t - s) * (ds / (ds - dt)));
            }
        }
        std::mem::swap(cur, next);
        if cur.len() < 3 {
            cur.clear();
            return;
        }
    }
}

/// Removes corners closer than `merge` to their predecessor, then corners within `merge` of
/// the line through their neighbours, until none is left to remove.
fn clean_polygon(poly: &mut Vec<P2>, merge: f64) {
    loop {
        let before = poly.len();
        let mut k = 0;
        while poly.len() > 1 && k < poly.len() {
            let prev = poly[(k + poly.len() - 1) % poly.len()];
            if (poly[k] - prev).norm() <= merge {
                poly.remove(k);
            } else {
                k += 1;
            }
        }
        let mut k = 0;
        while poly.len() >= 3 && k < poly.len() {
            let m = poly.len();
            let (prev, next) = (poly[(k + m - 1) % m], poly[(k + 1) % m]);
            let base = next - prev;
            let len = base.norm();
            let off = if len > 0.0 {
                cross2(&base, &(poly[k] - prev)).abs() / len
            } else {
                0.0
            };
            if off <= merge {
                poly.remove(k);
            } else {
                k += 1;
            }
        }
        if poly.len() == before || poly.len() < 3 {
            return;
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use nalgebra::{Unit, UnitQuaternion};

    fn cube(x: f64, y: f64, z: f64, s: f64) -> ConvexPolyhedron {
        ConvexPolyhedron::cuboid(
            Vec3::new(x, y, z),
            Vec3::repeat(s),
            UnitQuaternion::identity(),
        )
    }

    fn base(lo: Vec3, hi: Vec3) -> ConvexPolyhedron {
        ConvexPolyhedron::cuboid((lo + hi) / 2.0, hi - lo, UnitQuaternion::identity())
    }

    /// A grid of nx×ny×nz unit cubes on one fixed base; the base is the last block.
    pub(crate) fn grid(nx: usize, ny: usize, nz: usize) -> (Vec<ConvexPolyhedron>, Vec<bool>) {
        let mut blocks = Vec::with_capacity(nx * ny * nz + 1);
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    blocks.push(cube(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5, 1.0));
                }
            }
        }
        blocks.push(base(
            Vec3::new(-1.0, -1.0, -1.0),
            Vec3::new(nx as f64 + 1.0, ny as f64 + 1.0, 0.0),
        ));
        let mut fixed = vec![false; blocks.len()];
        *fixed.last_mut().unwrap() = true;
        (blocks, fixed)
    }

    /// Checks the invariants of every contact: polygon in face a's plane, counter-clockwise
    /// about the normal, area matching, normal = face a's.
    fn check(blocks: &[ConvexPolyhedron], cs: &[ContactFace]) {
        for c in cs {
            let fa = &blocks[c.a].faces[c.face_a];
            assert!((c.normal - fa.normal).norm() < 1e-12);
            for p in &c.polygon {
                assert!((fa.normal.dot(p) - fa.offset).abs() < 1e-9);
            }
            let (area, _, n) = crate::geometry::polygon_area_centroid(&c.polygon);
            assert!((area - c.area).abs() < 1e-9 * c.area.max(1.0));
            assert!(
                (n - c.normal).norm() < 1e-9,
                "polygon not counter-clockwise about the normal"
            );
        }
        for w in cs.windows(2) {
            assert!(
                (w[0].a, w[0].b, w[0].face_a, w[0].face_b)
                    < (w[1].a, w[1].b, w[1].face_a, w[1].face_b)
            );
        }
    }

    #[test]
    fn stacked_cubes_one_contact() {
        let blocks = vec![cube(0.5, 0.5, 0.5, 1.0), cube(0.5, 0.5, 1.5, 1.0)];
        let cs = find_contacts(&blocks, &[false, false], 1e-6, 0.0);
        check(&blocks, &cs);
        assert_eq!(cs.len(), 1);
        let c = &cs[0];
        assert_eq!((c.a, c.b, c.face_a, c.face_b), (0, 1, 5, 4));
        assert!((c.area - 1.0).abs() < 1e-12);
        assert!((c.normal - Vec3::z()).norm() < 1e-12);
        assert_eq!(c.polygon.len(), 4);
        assert!(c.gap.abs() < 1e-12);
    }

    #[test]
    fn offset_cubes_half_overlap() {
        let blocks = vec![cube(0.5, 0.5, 0.5, 1.0), cube(1.0, 0.5, 1.5, 1.0)];
        let cs = find_contacts(&blocks, &[false, false], 1e-6, 0.0);
        check(&blocks, &cs);
        assert_eq!(cs.len(), 1);
        assert!((cs[0].area - 0.5).abs() < 1e-12);
        assert_eq!(cs[0].polygon.len(), 4);
    }

    #[test]
    fn small_cube_on_large_fixed_base_refers_to_the_base() {
        // The base comes second: a is still the fixed base.
        let blocks = vec![
            cube(3.0, -2.0, 0.25, 0.5),
            base(Vec3::new(-10.0, -10.0, -1.0), Vec3::new(10.0, 10.0, 0.0)),
        ];
        let cs = find_contacts(&blocks, &[false, true], 1e-6, 0.0);
        check(&blocks, &cs);
        assert_eq!(cs.len(), 1);
        assert_eq!((cs[0].a, cs[0].b, cs[0].face_a, cs[0].face_b), (1, 0, 5, 4));
        assert!((cs[0].area - 0.25).abs() < 1e-12);
        assert!((cs[0].normal - Vec3::z()).norm() < 1e-12);
    }

    #[test]
    fn edge_or_point_contact_is_none() {
        let edge = vec![cube(0.5, 0.5, 0.5, 1.0), cube(1.5, 0.5, 1.5, 1.0)];
        assert!(find_contacts(&edge, &[false, false], 1e-6, 0.0).is_empty());
        let corner = vec![cube(0.5, 0.5, 0.5, 1.0), cube(1.5, 1.5, 1.5, 1.0)];
        assert!(find_contacts(&corner, &[false, false], 1e-6, 0.0).is_empty());
        // A sliver narrower than the tolerance is no contact either.
        let sliver = vec![cube(0.5, 0.5, 0.5, 1.0), cube(1.5 - 1e-7, 0.5, 1.5, 1.0)];
        assert!(find_contacts(&sliver, &[false, false], 1e-6, 0.0).is_empty());
    }

    #[test]
    fn gaps_up_to_max_gap() {
        let max_gap = 0.01;
        let blocks = vec![
            cube(0.5, 0.5, 0.5, 1.0),
            cube(0.5, 0.5, 1.5 + 0.5 * max_gap, 1.0),
        ];
        let cs = find_contacts(&blocks, &[false, false], 1e-6, max_gap);
        assert_eq!(cs.len(), 1);
        assert!((cs[0].gap - 0.5 * max_gap).abs() < 1e-12);
        assert!((cs[0].area - 1.0).abs() < 1e-12);
        let far = vec![
            cube(0.5, 0.5, 0.5, 1.0),
            cube(0.5, 0.5, 1.5 + 2.0 * max_gap, 1.0),
        ];
        assert!(find_contacts(&far, &[false, false], 1e-6, max_gap).is_empty());
        // Without max_gap the half gap is too wide; an overlap within tolerance is accepted.
        assert!(find_contacts(&blocks, &[false, false], 1e-6, 0.0).is_empty());
        let pressed = vec![cube(0.5, 0.5, 0.5, 1.0), cube(0.5, 0.5, 1.5 - 5e-7, 1.0)];
        let cs = find_contacts(&pressed, &[false, false], 1e-6, 0.0);
        assert_eq!(cs.len(), 1);
        assert!((cs[0].gap + 5e-7).abs() < 1e-12);
    }

    #[test]
    fn tilted_faces_are_not_coplanar() {
        let q = UnitQuaternion::from_axis_angle(&Unit::new_normalize(Vec3::x()), 1e-3);
        let top = ConvexPolyhedron::cuboid(Vec3::new(0.5, 0.5, 1.5), Vec3::repeat(1.0), q);
        let blocks = vec![cube(0.5, 0.5, 0.5, 1.0), top];
        assert!(find_contacts(&blocks, &[false, false], 1e-6, 0.0).is_empty());
    }

    #[test]
    fn fixed_pairs_are_skipped() {
        let blocks = vec![
            cube(0.5, 0.5, 0.5, 1.0),
            cube(0.5, 0.5, 1.5, 1.0),
            cube(0.5, 0.5, 2.5, 1.0),
        ];
        let cs = find_contacts(&blocks, &[true, true, false], 1e-6, 0.0);
        assert_eq!(cs.len(), 1);
        assert_eq!((cs[0].a, cs[0].b), (1, 2));
        // Exactly one fixed, at the higher index: it becomes a.
        let cs = find_contacts(&blocks, &[false, true, false], 1e-6, 0.0);
        assert_eq!(
            cs.iter().map(|c| (c.a, c.b)).collect::<Vec<_>>(),
            vec![(1, 0), (1, 2)]
        );
        assert!((cs[0].normal + Vec3::z()).norm() < 1e-12);
    }

    #[test]
    fn grid_of_27_on_a_base_gives_63_contacts() {
        let (blocks, fixed) = grid(3, 3, 3);
        let cs = find_contacts(&blocks, &fixed, 1e-6, 0.0);
        check(&blocks, &cs);
        assert_eq!(cs.len(), 3 * 9 * 2 + 9);
        assert!(cs
            .iter()
            .all(|c| (c.area - 1.0).abs() < 1e-12 && c.polygon.len() == 4));
        assert_eq!(cs.iter().filter(|c| c.a == 27).count(), 9);
    }

    #[test]
    fn result_is_independent_of_thread_count() {
        let (blocks, fixed) = grid(6, 5, 4);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let three = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let a = one.install(|| find_contacts(&blocks, &fixed, 1e-6, 0.0));
        let b = three.install(|| find_contacts(&blocks, &fixed, 1e-6, 0.0));
        assert_eq!(a, b);
        assert_eq!(a.len(), 3 * 6 * 5 * 4 - 5 * 4 - 6 * 4 - 6 * 5 + 30);
    }

    #[test]
    fn rotated_cube_on_base_and_on_cube() {
        let q = UnitQuaternion::from_axis_angle(
            &Unit::new_normalize(Vec3::z()),
            std::f64::consts::FRAC_PI_4,
        );
        let top = ConvexPolyhedron::cuboid(Vec3::new(0.0, 0.0, 1.5), Vec3::repeat(1.0), q);
        // On a large fixed base: the whole rotated face.
        let blocks = vec![
            base(Vec3::new(-5.0, -5.0, 0.0), Vec3::new(5.0, 5.0, 1.0)),
            top.clone(),
        ];
        let cs = find_contacts(&blocks, &[true, false], 1e-6, 0.0);
        check(&blocks, &cs);
        assert_eq!(cs.len(), 1);
        assert!((cs[0].area - 1.0).abs() < 1e-12);
        assert_eq!(cs[0].polygon.len(), 4);
        // On an unrotated unit cube: a regular octagon of area 2√2 − 2.
        let blocks = vec![cube(0.0, 0.0, 0.5, 1.0), top];
        let cs = find_contacts(&blocks, &[false, false], 1e-6, 0.0);
        check(&blocks, &cs);
        assert_eq!(cs.len(), 1);
        assert_eq!(cs[0].polygon.len(), 8);
        assert!((cs[0].area - (2.0 * 2f64.sqrt() - 2.0)).abs() < 1e-12);
        // At 30 degrees: compare with the area from the closed form of two squares' overlap.
        let t = std::f64::consts::PI / 6.0;
        let q = UnitQuaternion::from_axis_angle(&Unit::new_normalize(Vec3::z()), t);
        let top = ConvexPolyhedron::cuboid(Vec3::new(0.0, 0.0, 1.5), Vec3::repeat(1.0), q);
        let blocks = vec![cube(0.0, 0.0, 0.5, 1.0), top];
        let cs = find_contacts(&blocks, &[false, false], 1e-6, 0.0);
        // Each of the 4 corners the rotated square cuts off is a right triangle with legs
        // l and l·tan t and hypotenuse l/cos t; by symmetry the octagon's sides are all equal
        // to that hypotenuse, so l·(1 + tan t + 1/cos t) = 1 along every unit edge.
        let l = 1.0 / (1.0 + t.tan() + 1.0 / t.cos());
        let expect = 1.0 - 2.0 * l * l * t.tan();
        assert_eq!(cs.len(), 1);
        assert_eq!(cs[0].polygon.len(), 8);
        assert!(
            (cs[0].area - expect).abs() < 1e-9,
            "{} vs {}",
            cs[0].area,
            expect
        );
    }

    pub(crate) fn peak_rss_mb() -> f64 {
        let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
        s.lines()
            .find(|l| l.starts_with("VmHWM:"))
            .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
            .map(|kb| kb / 1024.0)
            .unwrap_or(f64::NAN)
    }

    /// User + system CPU seconds of this process so far (Linux).
    pub(crate) fn cpu_seconds() -> f64 {
        let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
        let f: Vec<&str> = s
            .rsplit(')')
            .next()
            .unwrap_or("")
            .split_whitespace()
            .collect();
        let ticks = |i: usize| {
            f.get(i)
                .and_then(|x| x.parse::<f64>().ok())
                .unwrap_or(f64::NAN)
        };
        (ticks(11) + ticks(12)) / 100.0
    }

    fn timed_grid(n: usize) {
        let t0 = std::time::Instant::now();
        let (blocks, fixed) = grid(n, n, n);
        let t1 = std::time::Instant::now();
        println!("after building blocks: peak RSS {:.0} MB", peak_rss_mb());
        let c1 = cpu_seconds();
        let cs = find_contacts(&blocks, &fixed, 1e-6, 0.0);
        let t2 = std::time::Instant::now();
        let cpu = cpu_seconds() - c1;
        let expect = 3 * n * n * (n - 1) + n * n;
        println!(
            "grid {n}^3: {} blocks, {} contacts, build {:.2} s, find_contacts {:.2} s (cpu {:.2} s), peak RSS {:.0} MB, threads {}",
            blocks.len(),
            cs.len(),
            (t1 - t0).as_secs_f64(),
            (t2 - t1).as_secs_f64(),
            cpu,
            peak_rss_mb(),
            rayon::current_num_threads()
        );
        assert_eq!(cs.len(), expect);
    }

    #[test]
    #[ignore = "timing: cargo test --release --lib -- --ignored --nocapture grid_50"]
    fn timing_grid_50() {
        timed_grid(50);
    }

    #[test]
    #[ignore = "timing: cargo test --release --lib -- --ignored --nocapture grid_100"]
    fn timing_grid_100() {
        timed_grid(100);
    }
}
