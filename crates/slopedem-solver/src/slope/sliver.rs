//! Slivers: blocks under `min_block_volume` or over `max_aspect_ratio`, merged into a
//! neighbour across a shared face where the union is convex, else dropped.

use super::cut::{Cutting, Piece, Tag};
use super::profile::fmt_point;
use super::DEFAULT_MAX_ASPECT_RATIO;
use crate::contact::find_contacts;
use crate::geometry::cut::Plane;
use crate::geometry::{ConvexPolyhedron, Vec3};
use crate::scene::SlopeSpec;
use rayon::prelude::*;
use std::collections::BTreeMap;

/// Merges piece `a` into `b` across their shared faces `fa`, `fb` if the union is convex:
/// every vertex of each inside every other face plane of the other. The union is rebuilt by
/// clipping a scratch box by those planes, keeping their tags.
pub(super) fn try_merge(a: &Piece, fa: usize, b: &Piece, fb: usize, eps: f64) -> Option<Piece> {
    let (sa, sb) = (&a.solid, &b.solid);
    let (lo_a, hi_a) = sa.aabb();
    let (lo_b, hi_b) = sb.aabb();
    let (lo, hi) = (lo_a.inf(&lo_b), hi_a.sup(&hi_b));
    let tol = (1e-9 * (hi - lo).norm()).max(eps);
    let inside = |faces: &ConvexPolyhedron, skip: usize, pts: &ConvexPolyhedron| {
        faces
            .faces
            .iter()
            .enumerate()
            .filter(|(f, _)| *f != skip)
            .all(|(_, face)| {
                pts.vertices
                    .iter()
                    .all(|v| face.normal.dot(v) - face.offset <= tol)
            })
    };
    if !inside(sa, fa, sb) || !inside(sb, fb, sa) {
        return None;
    }
    let pad = Vec3::repeat(0.1 * (hi - lo).norm());
    let mut m = Piece::from_box(lo - pad, hi + pad, [Tag::Scratch; 6]);
    let planes = sa
        .faces
        .iter()
        .zip(&a.tags)
        .enumerate()
        .filter(|(f, _)| *f != fa)
        .chain(
            sb.faces
                .iter()
                .zip(&b.tags)
                .enumerate()
                .filter(|(f, _)| *f != fb),
        )
        .map(|(_, (face, tag))| {
            (
                Plane {
                    normal: face.normal,
                    offset: face.offset,
                },
                *tag,
            )
        });
    for (plane, tag) in planes {
        m = m.clip(&plane, eps, tag)?;
    }
    if m.tags.contains(&Tag::Scratch) {
        return None;
    }
    let (va, vb, vm) = (
        sa.mass_properties().volume,
        sb.mass_properties().volume,
        m.solid.mass_properties().volume,
    );
    ((vm - va - vb).abs() <= 1e-9 * (va + vb)).then_some(m)
}

/// Volume, aspect ratio and thickness of a solid, from the box with the same principal second
/// moments (edges sqrt(12·λ/V) for the eigenvalues λ of the central second-moment tensor).
pub(super) fn shape(s: &ConvexPolyhedron) -> (f64, f64, f64) {
    let mp = s.mass_properties();
    let v = mp.volume;
    if v.is_nan() || v <= 0.0 {
        return (0.0, f64::INFINITY, 0.0);
    }
    let i = mp.inertia;
    let c = nalgebra::Matrix3::identity() * (i.trace() / 2.0) - i;
    let ev = c.symmetric_eigenvalues();
    let edge = |l: f64| (12.0 * l.max(0.0) / v).sqrt();
    let (mn, mx) = (edge(ev.min()), edge(ev.max()));
    let aspect = if mn > 0.0 { mx / mn } else { f64::INFINITY };
    (v, aspect, mn)
}

/// The sliver rule of a slope form and what applying it did.
pub(super) struct Slivers {
    /// Smallest volume of a block that is not a sliver, m³.
    pub(super) min_volume: f64,
    /// Largest aspect ratio of a block that is not a sliver.
    pub(super) max_aspect: f64,
    /// Slivers merged into a neighbour.
    pub(super) merged: usize,
    /// Slivers dropped.
    pub(super) dropped: usize,
    /// Their volume, m³.
    pub(super) dropped_volume: f64,
}

/// Volume, aspect ratio and thickness of a piece (see [`shape`]).
type Shape = (f64, f64, f64);

/// Step 3: merges every sliver into a neighbour where the union is convex (up to four
/// passes, smallest first, each into the neighbour it shares the largest face with), drops
/// the rest, and warns where it did either.
pub(super) fn remove(
    mut pieces: Vec<Piece>,
    slope: &SlopeSpec,
    tolerance: f64,
    c: &Cutting,
    warnings: &mut Vec<String>,
) -> (Vec<Piece>, Slivers) {
    let min_volume = min_block_volume(slope, c);
    let max_aspect = slope.max_aspect_ratio.unwrap_or(DEFAULT_MAX_ASPECT_RATIO);
    let is_sliver = |shape: &Shape| shape.0 < min_volume || shape.1 > max_aspect;
    let mut shapes: Vec<Shape> = pieces.par_iter().map(|p| shape(&p.solid)).collect();
    let mut alive = vec![true; pieces.len()];
    let mut merged = 0usize;
    let mut merged_at: Vec<Vec3> = Vec::new();
    for _pass in 0..4 {
        let index: Vec<usize> = (0..pieces.len()).filter(|&i| alive[i]).collect();
        let sliver: Vec<bool> = index.iter().map(|&i| is_sliver(&shapes[i])).collect();
        if !sliver.contains(&true) {
            break;
        }
        let mut pass = Pass {
            pieces: &mut pieces,
            shapes: &mut shapes,
            alive: &mut alive,
            merged: &mut merged,
            merged_at: &mut merged_at,
        };
        if !pass.run(&index, &sliver, tolerance, c.eps) {
            break;
        }
    }
    let mut dropped = Vec::new();
    for i in 0..pieces.len() {
        if alive[i] && is_sliver(&shapes[i]) {
            alive[i] = false;
            dropped.push(i);
        }
    }
    // + 0.0: an empty f64 sum is −0.0.
    let dropped_volume: f64 = dropped.iter().map(|&i| shapes[i].0).sum::<f64>() + 0.0;
    let slivers = Slivers {
        min_volume,
        max_aspect,
        merged,
        dropped: dropped.len(),
        dropped_volume,
    };
    if merged > 0 || !dropped.is_empty() {
        warnings.push(sliver_warning(&slivers, &merged_at, &pieces, &dropped, c));
    }
    let pieces = pieces
        .into_iter()
        .zip(&alive)
        .filter(|(_, &a)| a)
        .map(|(p, _)| p)
        .collect();
    (pieces, slivers)
}

/// `slope.min_block_volume`, or by default 1e-3 × the smallest spacing cubed (1e-6 × the
/// domain's volume without joint sets), m³.
fn min_block_volume(slope: &SlopeSpec, c: &Cutting) -> f64 {
    slope.min_block_volume.unwrap_or_else(|| {
        let smin = slope
            .joint_sets
            .iter()
            .map(|s| s.spacing)
            .fold(f64::INFINITY, f64::min);
        if smin.is_finite() {
            1e-3 * smin.powi(3)
        } else {
            let e = c.hi - c.lo;
            1e-6 * e.x * e.y * e.z
        }
    })
}

/// One merge pass over the live pieces.
struct Pass<'a> {
    pieces: &'a mut Vec<Piece>,
    shapes: &'a mut Vec<Shape>,
    alive: &'a mut Vec<bool>,
    merged: &'a mut usize,
    /// Where the first five merged slivers were (slope frame).
    merged_at: &'a mut Vec<Vec3>,
}

impl Pass<'_> {
    /// Merges each sliver (`sliver[k]` for live piece `index[k]`) into a neighbour not yet
    /// changed in this pass; whether any was merged.
    fn run(&mut self, index: &[usize], sliver: &[bool], tolerance: f64, eps: f64) -> bool {
        let neighbours = sliver_neighbours(self.pieces, index, sliver, tolerance);
        let mut order: Vec<usize> = index
            .iter()
            .zip(sliver)
            .filter(|(_, &s)| s)
            .map(|(&i, _)| i)
            .collect();
        let shapes = &*self.shapes;
        order.sort_by(|&i, &j| shapes[i].0.total_cmp(&shapes[j].0).then(i.cmp(&j)));
        let mut modified = vec![false; self.pieces.len()];
        let mut any = false;
        for s in order {
            if !self.alive[s] || modified[s] {
                continue;
            }
            let mut cands = neighbours.get(&s).cloned().unwrap_or_default();
            cands.sort_by(|x, y| y.3.total_cmp(&x.3).then(x.0.cmp(&y.0)));
            for (nb, fs, fnb, _) in cands {
                if !self.alive[nb] || modified[nb] {
                    continue;
                }
                if let Some(m) = try_merge(&self.pieces[s], fs, &self.pieces[nb], fnb, eps) {
                    if self.merged_at.len() < 5 {
                        self.merged_at
                            .push(self.pieces[s].solid.mass_properties().centroid);
                    }
                    self.shapes[nb] = shape(&m.solid);
                    self.pieces[nb] = m;
                    self.alive[s] = false;
                    modified[nb] = true;
                    *self.merged += 1;
                    any = true;
                    break;
                }
            }
        }
        any
    }
}

/// A neighbour of a sliver: (piece, the sliver's face, the neighbour's face, shared area m²).
type Neighbour = (usize, usize, usize, f64);

/// The neighbours of every sliver across a contact face.
fn sliver_neighbours(
    pieces: &[Piece],
    index: &[usize],
    sliver: &[bool],
    tolerance: f64,
) -> BTreeMap<usize, Vec<Neighbour>> {
    // Contacts of the slivers: find_contacts skips pairs of two "fixed" blocks, so
    // flagging the non-slivers as fixed leaves exactly the pairs with a sliver in them.
    let solids: Vec<ConvexPolyhedron> = index.iter().map(|&i| pieces[i].solid.clone()).collect();
    let not_sliver: Vec<bool> = sliver.iter().map(|s| !s).collect();
    let cs = find_contacts(&solids, &not_sliver, tolerance, 0.0);
    drop(solids);
    let mut neighbours: BTreeMap<usize, Vec<Neighbour>> = BTreeMap::new();
    for c in &cs {
        let (a, b) = (index[c.a], index[c.b]);
        if sliver[c.a] {
            neighbours
                .entry(a)
                .or_default()
                .push((b, c.face_a, c.face_b, c.area));
        }
        if sliver[c.b] {
            neighbours
                .entry(b)
                .or_default()
                .push((a, c.face_b, c.face_a, c.area));
        }
    }
    neighbours
}

/// The warning that slivers were merged or dropped, with where.
fn sliver_warning(
    s: &Slivers,
    merged_at: &[Vec3],
    pieces: &[Piece],
    dropped: &[usize],
    c: &Cutting,
) -> String {
    let near = |pts: &[Vec3], more: bool| {
        let list: Vec<String> = pts
            .iter()
            .map(|p| fmt_point(c.frame.to_world(*p)))
            .collect();
        format!("{}{}", list.join(", "), if more { ", ..." } else { "" })
    };
    let (min_volume, max_aspect, merged) = (s.min_volume, s.max_aspect, s.merged);
    let mut w = format!(
        "slope: sliver blocks are those under {min_volume:.3e} m³ or with an aspect ratio over {max_aspect}; \
         {merged} merged into a neighbour"
    );
    if merged > 0 {
        w += &format!(" (near {})", near(merged_at, merged > 5));
    }
    if !dropped.is_empty() {
        let at: Vec<Vec3> = dropped
            .iter()
            .take(5)
            .map(|&i| pieces[i].solid.mass_properties().centroid)
            .collect();
        w += &format!(
            "; {} could not be merged and were dropped (total {:.3e} m³) near {}",
            dropped.len(),
            s.dropped_volume,
            near(&at, dropped.len() > 5)
        );
    }
    w
}
