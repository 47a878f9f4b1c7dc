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

/// A load applied at once deflects an elastic system up to twice its static deflection, so
/// [`rocking`] asks for the rocking equilibrium under twice the block's weight (a scene that
/// starts at rest loads its springs that way; from the equilibrium start it is a margin).
pub const ROCKING_DYNAMIC: f64 = 2.0;

/// Samples of the tilt between the rest position and the toe in [`rocking`].
const ROCKING_SAMPLES: usize = 256;

/// Rounds of [`rocking`]'s fixed-point iteration before it samples instead.
const ROCKING_ROUNDS: usize = 32;

/// How a block rocks on the springs of its (single) supporting face.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rocking {
    /// Distance, along the tipping direction, from the LPs' centroid to where the weight line
    /// meets the face (e), m.
    pub eccentricity: f64,
    /// Distance from the LPs' centroid to the outermost LP in that direction (the LP model's
    /// toe, d), m.
    pub toe: f64,
    /// Height of the block's centroid above the face (h), m.
    pub height: f64,
    /// The rigid block's toppling margin, the tilt that takes its weight line to the toe,
    /// (d − e)/h, rad.
    pub margin: f64,
    /// The elastic tilt of the tensionless LP springs under [`ROCKING_DYNAMIC`] × the weight,
    /// without the overturning the tilt itself adds, rad.
    pub tilt: f64,
    /// Whether an equilibrium tilt short of the toe exists once that overturning is added
    /// (the weight line moves h per radian of tilt).
    pub stands: bool,
}

/// The rocking of a block of `mass` with centroid `centroid` under gravity `g` on the LPs
/// `lps` of a face with unit `normal` pointing into the block, joint normal stiffness `kn`
/// (Pa/m). Each LP is a tensionless spring kn·Ai; the block tilts by ϑ about the axis normal to
/// the tipping direction t (from the LPs' centroid towards where the weight line meets the
/// face): LP i at x_i = (p_i − c)·t compresses by δ0 + ϑ·x_i where that is positive. For a
/// normal load N at eccentricity e' the springs in contact (x_i > s) carry
/// kn·ϑ·Σ Ai·(x_i − s) = N with moment N·e', which fixes the neutral axis s and ϑ(e'). Tilting
/// moves the weight line by h·ϑ, so the block stands elastically where ϑ = ϑ(e + h·ϑ) has a
/// root with e + h·ϑ < d. For a rectangle b wide with the weight beyond its kern this is when
/// ϑ(e) < 4/27 of the margin (d − e)/h; for a centred block, when N·h < kn·I.
///
/// None when the weight line misses the LPs' extent (e ≥ d: the rigid LP block topples too),
/// when gravity is parallel to the face, or for a face with fewer than two LPs.
pub fn rocking(
    lps: &[LumpedPointGeom],
    normal: Vec3,
    centroid: Vec3,
    g: Vec3,
    mass: f64,
    kn: f64,
) -> Option<Rocking> {
    let area: f64 = lps.iter().map(|l| l.area).sum();
    let gn = -g.dot(&normal);
    // Every scale positive (and not NaN).
    let positive = |x: f64| x > 0.0;
    if lps.len() < 2 || ![area, gn, kn, mass].into_iter().all(positive) {
        return None;
    }
    let c = lps.iter().map(|l| l.position * l.area).sum::<Vec3>() / area;
    let height = normal.dot(&(centroid - c));
    if !positive(height) {
        return None;
    }
    // The weight line x = centroid + τ·g meets the face's plane at p.
    let p = centroid + g * (height / gn);
    let off = p - c;
    let off = off - normal * normal.dot(&off);
    let e = off.norm();
    let extent = lps
        .iter()
        .map(|l| (l.position - c).norm())
        .fold(0.0, f64::max);
    // The tipping direction: towards the weight line, or for a centred weight the direction
    // of the face's smallest second moment (its weakest rocking axis).
    let t = if e > 1e-9 * extent {
        off / e
    } else {
        let (u, w) = basis(normal);
        let (mut iuu, mut iww, mut iuw) = (0.0, 0.0, 0.0);
        for l in lps {
            let r = l.position - c;
            let (a, b) = (r.dot(&u), r.dot(&w));
            iuu += l.area * a * a;
            iww += l.area * b * b;
            iuw += l.area * a * b;
        }
        // The principal direction of the smaller moment of [[iuu, iuw], [iuw, iww]].
        let ang = 0.5 * (2.0 * iuw).atan2(iuu - iww) + std::f64::consts::FRAC_PI_2;
        u * ang.cos() + w * ang.sin()
    };
    let xs: Vec<(f64, f64)> = lps
        .iter()
        .map(|l| ((l.position - c).dot(&t), l.area))
        .collect();
    let toe = xs.iter().map(|x| x.0).fold(f64::NEG_INFINITY, f64::max);
    let back = xs.iter().map(|x| x.0).fold(f64::INFINITY, f64::min);
    if !positive(toe - e) {
        return None;
    }
    let n = ROCKING_DYNAMIC * mass * gn;
    // The LPs' second moment about the tipping axis through their centroid.
    let i: f64 = xs.iter().map(|&(x, a)| a * x * x).sum();
    // ϑ(e'): the neutral axis s by bisection on the resultant's position e'(s), which rises
    // from the centroid (s → −∞, every LP in contact) to the toe (s → d).
    let tilt_at = |ecc: f64| -> Option<f64> {
        if ecc >= toe {
            return None;
        }
        let moments = |s: f64| {
            let (mut a0, mut a1) = (0.0, 0.0);
            for &(x, a) in &xs {
                if x > s {
                    a0 += a * (x - s);
                    a1 += a * (x - s) * x;
                }
            }
            (a0, a1)
        };
        // Below `back` every LP is in contact: e'(s) = I/(A·(−s)) (the centroid is at 0), so
        // the neutral axis of a small eccentricity is s = −I/(A·e').
        let s_full = if ecc > 0.0 {
            -i / (area * ecc)
        } else {
            f64::NEG_INFINITY
        };
        let s = if s_full <= back {
            s_full
        } else {
            let (mut lo, mut hi) = (back, toe);
            for _ in 0..64 {
                let mid = 0.5 * (lo + hi);
                let (a0, a1) = moments(mid);
                if a1 < ecc * a0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            0.5 * (lo + hi)
        };
        if s == f64::NEG_INFINITY {
            return Some(0.0);
        }
        let (a0, _) = moments(s);
        Some(n / (kn * a0))
    };
    let tilt = tilt_at(e)?;
    let margin = (toe - e) / height;
    // An equilibrium at ϑ: the springs' tilt for the weight line moved by h·ϑ is at most ϑ.
    let holds = |th: f64| tilt_at(e + height * th).is_some_and(|t| th >= t);
    // Stiff joints settle at once near twice the tilt without the overturning (one try).
    // Otherwise ϑ ← ϑ(e + h·ϑ) from a small tilt: it rises to the first equilibrium above it,
    // or past the toe where there is none (a few rounds either way, unless near the limit,
    // where the tilts from the rest position to the toe are sampled).
    let step = margin / ROCKING_SAMPLES as f64;
    let first = (2.0 * tilt).max(step);
    let stands = (first < margin && holds(first)) || {
        let mut x = step;
        let mut known = None;
        for _ in 0..ROCKING_ROUNDS {
            match tilt_at(e + height * x) {
                Some(t) if t < margin => {
                    if t <= x + 1e-12 * margin {
                        known = Some(true);
                        break;
                    }
                    x = t;
                }
                _ => {
                    known = Some(false);
                    break;
                }
            }
        }
        known.unwrap_or_else(|| {
            (1..ROCKING_SAMPLES).any(|j| holds(margin * j as f64 / ROCKING_SAMPLES as f64))
        })
    };
    Some(Rocking {
        eccentricity: e,
        toe,
        height,
        margin,
        tilt,
        stands,
    })
}
