//! Cutting the rock under the profile: the faces' origins ([`Tag`]), and the cuts by joint
//! sets and single planes.

use super::profile::{dip_normal, Frame};
use crate::geometry::cut::{Plane, TaggedPolyhedron};
use crate::geometry::Vec3;
use crate::scene::{SceneError, SlopeSpec};
use rayon::prelude::*;

/// Where a face of a generated block comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub(super) enum Tag {
    /// Domain x = min.
    XMin,
    /// Domain x = max.
    XMax,
    /// Domain y = min.
    YMin,
    /// Domain y = max.
    YMax,
    /// Domain z = min.
    Bottom,
    /// Domain z = max (ground above the domain).
    Top,
    /// The ground surface.
    Surface,
    /// A construction cut (convex decomposition of the profile).
    Intact,
    /// Plane `k` of joint set `set`.
    Set(u32, i64),
    /// Single plane `i`.
    Plane(u32),
    /// A face of the scratch box used while merging; never survives.
    Scratch,
}

impl Tag {
    /// Which tag names a shared face when two coincide: joints over construction cuts.
    pub(super) fn priority(self) -> u8 {
        match self {
            Tag::Plane(_) => 3,
            Tag::Set(..) => 2,
            Tag::Intact => 1,
            _ => 0,
        }
    }
}

pub(super) type Piece = TaggedPolyhedron<Tag>;

/// Planes k of a set (offsets d0 + k·s along n) that pass strictly through the piece.
pub(super) fn plane_range(p: &Piece, n: &Vec3, d0: f64, s: f64, eps: f64) -> (i64, i64) {
    let (mut smin, mut smax) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in &p.solid.vertices {
        let d = n.dot(v);
        smin = smin.min(d);
        smax = smax.max(d);
    }
    let k0 = ((smin + eps - d0) / s).ceil();
    let k1 = ((smax - eps - d0) / s).floor();
    let clamp = |x: f64| x.clamp(-(1i64 << 52) as f64, (1i64 << 52) as f64) as i64;
    (clamp(k0), clamp(k1))
}

/// Cuts a piece by planes k0..=k1 of a set, in order.
#[allow(clippy::too_many_arguments)]
pub(super) fn slice(
    p: &Piece,
    n: &Vec3,
    d0: f64,
    s: f64,
    k0: i64,
    k1: i64,
    set: u32,
    eps: f64,
) -> Vec<Piece> {
    let mut rem = p.clone();
    // A plane of the set lying on a face of the piece (just outside the range) names it.
    for k in [k0 - 1, k1 + 1] {
        let plane = Plane {
            normal: *n,
            offset: d0 + k as f64 * s,
        };
        retag_coincident(&mut rem, &plane, eps, Tag::Set(set, k));
    }
    let mut out = Vec::with_capacity((k1 - k0 + 2).max(1) as usize);
    for k in k0..=k1 {
        let plane = Plane {
            normal: *n,
            offset: d0 + k as f64 * s,
        };
        let tag = Tag::Set(set, k);
        let (below, above) = rem.split(&plane, eps, tag, tag);
        out.extend(below);
        match above {
            Some(a) => rem = a,
            None => return out,
        }
    }
    out.push(rem);
    out
}

/// Gives `tag` to a face of `p` that lies on `plane` (either orientation) if its own tag is a
/// lower-priority one (a construction cut coinciding with a joint is a joint).
pub(super) fn retag_coincident(p: &mut Piece, plane: &Plane, eps: f64, tag: Tag) {
    for (f, face) in p.solid.faces.iter().enumerate() {
        if p.tags[f].priority() >= tag.priority()
            || face.normal.dot(&plane.normal).abs() < 1.0 - 1e-12
        {
            continue;
        }
        if face
            .vertices
            .iter()
            .all(|&i| plane.distance(&p.solid.vertices[i]).abs() <= eps)
        {
            p.tags[f] = tag;
        }
    }
}

/// What every cutting step needs: the slope's frame, the domain (slope frame, m), the
/// geometric tolerance (m) and the block limit.
pub(super) struct Cutting {
    /// The slope's frame.
    pub(super) frame: Frame,
    /// Domain corners, m.
    pub(super) lo: Vec3,
    /// Domain corners, m.
    pub(super) hi: Vec3,
    /// Distance under which points count as on a plane, m.
    pub(super) eps: f64,
    /// `slope.max_blocks`, resolved.
    pub(super) max_blocks: usize,
}

impl Cutting {
    /// The settings of a (checked) slope form.
    pub(super) fn new(slope: &SlopeSpec) -> Cutting {
        let lo = Vec3::from(slope.domain.min);
        let hi = Vec3::from(slope.domain.max);
        let diag = (hi - lo).norm();
        let max_abs = lo.amax().max(hi.amax());
        Cutting {
            frame: Frame::new(slope.x_azimuth_deg.unwrap_or(90.0)),
            lo,
            hi,
            eps: (1e-12 * diag).max(64.0 * f64::EPSILON * max_abs),
            max_blocks: slope.max_blocks.unwrap_or(super::DEFAULT_MAX_BLOCKS),
        }
    }
}

/// Step 2a: cuts every piece by every plane of every joint set, in set order; also returns
/// the number of planes of each set that cut some piece.
pub(super) fn by_joint_sets(
    mut pieces: Vec<Piece>,
    slope: &SlopeSpec,
    c: &Cutting,
) -> Result<(Vec<Piece>, Vec<usize>), SceneError> {
    let (eps, max_blocks) = (c.eps, c.max_blocks);
    let mut planes_per_set = Vec::new();
    for (si, set) in slope.joint_sets.iter().enumerate() {
        let n = c
            .frame
            .to_local_dir(dip_normal(set.dip_deg, set.dip_direction_deg));
        let d0 = n.dot(&c.frame.to_local(Vec3::from(set.origin)));
        let s = set.spacing;
        let ranges: Vec<(i64, i64)> = pieces
            .par_iter()
            .map(|p| plane_range(p, &n, d0, s, eps))
            .collect();
        let count: f64 = ranges.iter().map(|&(a, b)| (b - a + 2).max(1) as f64).sum();
        if count > max_blocks as f64 {
            return Err(SceneError::invalid(
                format!("slope.joint_sets[{si}].spacing"),
                format!(
                    "cutting by this set would make up to {count:.0} blocks, more than slope.max_blocks = {max_blocks}; \
                     use a larger spacing or raise slope.max_blocks"
                ),
            ));
        }
        let used: std::collections::BTreeSet<i64> = ranges
            .iter()
            .filter(|r| r.0 <= r.1)
            .flat_map(|&(a, b)| a..=b)
            .collect();
        planes_per_set.push(used.len());
        // A stop request drops the rest (the run ends before the pieces are read).
        pieces = pieces
            .par_iter()
            .zip(ranges.par_iter())
            .filter(|_| !crate::interrupt::requested())
            .flat_map_iter(|(p, &(k0, k1))| slice(p, &n, d0, s, k0, k1, si as u32, eps))
            .collect();
    }
    Ok((pieces, planes_per_set))
}

/// Step 2b: cuts every piece by every single plane, in order.
pub(super) fn by_planes(
    mut pieces: Vec<Piece>,
    slope: &SlopeSpec,
    c: &Cutting,
) -> Result<Vec<Piece>, SceneError> {
    for (pi, pl) in slope.planes.iter().enumerate() {
        let n = c
            .frame
            .to_local_dir(dip_normal(pl.dip_deg, pl.dip_direction_deg));
        let plane = Plane {
            normal: n,
            offset: n.dot(&c.frame.to_local(Vec3::from(pl.through))),
        };
        let tag = Tag::Plane(pi as u32);
        pieces = pieces
            .par_iter()
            .filter(|_| !crate::interrupt::requested())
            .flat_map_iter(|p| {
                let mut p = p.clone();
                retag_coincident(&mut p, &plane, c.eps, tag);
                let (a, b) = p.split(&plane, c.eps, tag, tag);
                a.into_iter().chain(b)
            })
            .collect();
        if pieces.len() > c.max_blocks {
            return Err(SceneError::invalid(
                format!("slope.planes[{pi}]"),
                format!(
                    "the slope would be cut into more than slope.max_blocks = {} blocks",
                    c.max_blocks
                ),
            ));
        }
    }
    Ok(pieces)
}
