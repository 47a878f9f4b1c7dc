//! The slope's frame and its ground profile: clipping, convex x-intervals and the rock's
//! cross-section.

use super::cut::{Cutting, Piece, Tag};
use crate::geometry::cut::Plane;
use crate::geometry::Vec3;
use crate::scene::SceneError;
use crate::scene::SlopeSpec;

/// One straight segment of the ground profile inside the domain, in the slope's frame
/// ((x, z) of its ends, x increasing), with the world orientation of its outward surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileSegment {
    /// Index of the segment along the clipped profile.
    pub index: usize,
    /// Start (x, z), slope frame.
    pub from: [f64; 2],
    /// End (x, z), slope frame.
    pub to: [f64; 2],
    /// Dip of the segment, degrees (0 for a bench or crest).
    pub dip_deg: f64,
    /// Dip direction of its outward (upward) normal, degrees clockwise from north, world.
    pub dip_direction_deg: f64,
}

/// The segments of the ground profile clipped to the domain's x range (level beyond the
/// given points, collinear points merged) and to its z range (segments wholly above the
/// domain top or below its bottom are left out; the others are clipped to it).
pub fn profile_segments(slope: &SlopeSpec) -> Vec<ProfileSegment> {
    let (lo, hi) = (slope.domain.min, slope.domain.max);
    let p = clip_profile(&slope.surface, lo[0], hi[0]);
    let az = slope.x_azimuth_deg.unwrap_or(90.0);
    let mut out = Vec::new();
    for (k, w) in p.windows(2).enumerate() {
        let ((x0, z0), (x1, z1)) = (w[0], w[1]);
        if (z0 >= hi[2] && z1 >= hi[2]) || (z0 <= lo[2] && z1 <= lo[2]) {
            continue;
        }
        // Clip to the z range along the segment.
        let at = |z: f64| x0 + (z - z0) / (z1 - z0) * (x1 - x0);
        let clip = |x: f64, z: f64| {
            if z > hi[2] {
                (at(hi[2]), hi[2])
            } else if z < lo[2] {
                (at(lo[2]), lo[2])
            } else {
                (x, z)
            }
        };
        let (a, b) = (clip(x0, z0), clip(x1, z1));
        let dip = ((z1 - z0).abs() / (x1 - x0)).atan().to_degrees();
        let dd = if z1 < z0 { az } else { az + 180.0 };
        out.push(ProfileSegment {
            index: k,
            from: [a.0, a.1],
            to: [b.0, b.1],
            dip_deg: dip,
            dip_direction_deg: if dip == 0.0 {
                0.0
            } else {
                dd.rem_euclid(360.0)
            },
        });
    }
    out
}

/// The slope's frame: x along the azimuth, y 90° counter-clockwise from it, z up.
pub(super) struct Frame {
    /// World directions of the local x and y axes; None for the identity (azimuth 90).
    axes: Option<(Vec3, Vec3)>,
}

impl Frame {
    pub(super) fn new(azimuth_deg: f64) -> Frame {
        if azimuth_deg.rem_euclid(360.0) == 90.0 {
            return Frame { axes: None };
        }
        let a = azimuth_deg.to_radians();
        let x = Vec3::new(a.sin(), a.cos(), 0.0);
        let y = Vec3::new(-a.cos(), a.sin(), 0.0);
        Frame { axes: Some((x, y)) }
    }
    pub(super) fn to_local_dir(&self, v: Vec3) -> Vec3 {
        match self.axes {
            None => v,
            Some((x, y)) => Vec3::new(x.dot(&v), y.dot(&v), v.z),
        }
    }
    pub(super) fn to_local(&self, p: Vec3) -> Vec3 {
        self.to_local_dir(p)
    }
    pub(super) fn to_world(&self, p: Vec3) -> Vec3 {
        match self.axes {
            None => p,
            Some((x, y)) => x * p.x + y * p.y + Vec3::new(0.0, 0.0, p.z),
        }
    }
}

/// Upward unit normal of a plane of dip `dip` and dip direction `dd` (degrees clockwise from
/// north; x east, y north, z up).
pub fn dip_normal(dip: f64, dd: f64) -> Vec3 {
    let (d, a) = (dip.to_radians(), dd.to_radians());
    Vec3::new(a.sin() * d.sin(), a.cos() * d.sin(), d.cos())
}

/// A point as `(x, y, z)` with two decimals, for warnings.
pub(super) fn fmt_point(p: Vec3) -> String {
    format!("({:.2}, {:.2}, {:.2})", p.x, p.y, p.z)
}

/// The profile over [x0, x1]: interpolated at the ends (level beyond the given points),
/// with collinear points removed.
pub(super) fn clip_profile(surface: &[[f64; 2]], x0: f64, x1: f64) -> Vec<(f64, f64)> {
    let f = |x: f64| {
        if x <= surface[0][0] {
            return surface[0][1];
        }
        for w in surface.windows(2) {
            if x <= w[1][0] {
                let t = (x - w[0][0]) / (w[1][0] - w[0][0]);
                return w[0][1] + t * (w[1][1] - w[0][1]);
            }
        }
        surface[surface.len() - 1][1]
    };
    let mut pts = vec![(x0, f(x0))];
    pts.extend(
        surface
            .iter()
            .filter(|p| p[0] > x0 && p[0] < x1)
            .map(|p| (p[0], p[1])),
    );
    pts.push((x1, f(x1)));
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(pts.len());
    for p in pts {
        while out.len() >= 2 {
            let (a, b) = (out[out.len() - 2], out[out.len() - 1]);
            let s1 = (b.1 - a.1) / (b.0 - a.0);
            let s2 = (p.1 - b.1) / (p.0 - b.0);
            if (s2 - s1).abs() <= 1e-12 * (1.0 + s1.abs().max(s2.abs())) {
                out.pop();
            } else {
                break;
            }
        }
        out.push(p);
    }
    out
}

/// Index ranges [a, b] of the profile between its concave vertices (where the slope
/// increases), over which the rock region is convex.
pub(super) fn concave_runs(p: &[(f64, f64)]) -> Vec<(usize, usize)> {
    let slope = |k: usize| (p[k + 1].1 - p[k].1) / (p[k + 1].0 - p[k].0);
    let mut runs = Vec::new();
    let mut start = 0;
    for k in 1..p.len() - 1 {
        if slope(k) > slope(k - 1) {
            runs.push((start, k));
            start = k;
        }
    }
    runs.push((start, p.len() - 1));
    runs
}

/// The convex region of the domain under profile points a..=b.
pub(super) fn region(
    p: &[(f64, f64)],
    a: usize,
    b: usize,
    lo: Vec3,
    hi: Vec3,
    eps: f64,
) -> Option<Piece> {
    let last = p.len() - 1;
    let tags = [
        if a == 0 { Tag::XMin } else { Tag::Intact },
        if b == last { Tag::XMax } else { Tag::Intact },
        Tag::YMin,
        Tag::YMax,
        Tag::Bottom,
        Tag::Top,
    ];
    let mut piece = Piece::from_box(
        Vec3::new(p[a].0, lo.y, lo.z),
        Vec3::new(p[b].0, hi.y, hi.z),
        tags,
    );
    for k in a..b {
        let (x0, z0) = p[k];
        let (x1, z1) = p[k + 1];
        let plane = Plane::through(Vec3::new(-(z1 - z0), 0.0, x1 - x0), Vec3::new(x0, 0.0, z0));
        let (below, _) = piece.split(&plane, eps, Tag::Surface, Tag::Surface);
        piece = below?;
    }
    Some(piece)
}

/// ∫ (clamp(f, z0, z1) − z0) dx over the profile: the rock's cross-section area.
pub(super) fn clamped_area(p: &[(f64, f64)], z0: f64, z1: f64) -> f64 {
    let mut area = 0.0;
    for w in p.windows(2) {
        let ((xa, za), (xb, zb)) = (w[0], w[1]);
        // Split the segment where it crosses z0 or z1, then integrate each linear part.
        let mut ts = vec![0.0, 1.0];
        for z in [z0, z1] {
            if (za - z) * (zb - z) < 0.0 {
                ts.push((z - za) / (zb - za));
            }
        }
        ts.sort_by(f64::total_cmp);
        for t in ts.windows(2) {
            let h = |t: f64| (za + t * (zb - za)).clamp(z0, z1) - z0;
            area += 0.5 * (h(t[0]) + h(t[1])) * (t[1] - t[0]) * (xb - xa);
        }
    }
    area
}

/// Step 1: the convex regions of the domain under the clipped `profile`, one per run between
/// concave vertices.
pub(super) fn regions(profile: &[(f64, f64)], c: &Cutting) -> Result<Vec<Piece>, SceneError> {
    let pieces: Vec<Piece> = concave_runs(profile)
        .iter()
        .filter_map(|&(a, b)| region(profile, a, b, c.lo, c.hi, c.eps))
        .collect();
    if pieces.is_empty() {
        return Err(SceneError::invalid(
            "slope.surface",
            "the ground lies below the domain: there is no rock to cut",
        ));
    }
    Ok(pieces)
}

/// Which x ends of the domain are the back (under the higher ground; both when level).
pub(super) fn back_ends(profile: &[(f64, f64)], c: &Cutting) -> (bool, bool) {
    let (z0, z1) = (
        profile[0].1.clamp(c.lo.z, c.hi.z),
        profile[profile.len() - 1].1.clamp(c.lo.z, c.hi.z),
    );
    (z0 >= z1, z1 >= z0)
}
