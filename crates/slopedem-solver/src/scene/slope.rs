//! The slope form (contract "Slope form", issue 6): cuts the rock under a ground profile into
//! convex blocks by joint sets and single joint planes, fixes the blocks on the named domain
//! boundaries, and assigns a joint to every contact face.
//!
//! Steps, all pure:
//! 1. The profile is clipped to the domain's x range (extended level beyond its ends) and
//!    split at its concave vertices (valleys, where the slope steepens upward) into convex
//!    x-intervals; each interval is the domain box under its surface segments, a convex
//!    prism. The vertical faces between intervals are construction cuts (`intact`).
//! 2. Every piece is cut by every plane of every joint set (planes `spacing` apart through
//!    `origin`), then by every single plane. Each face remembers the plane it came from.
//! 3. Slivers (volume below `min_block_volume` or aspect ratio above `max_aspect_ratio`) are
//!    merged into a neighbour across a shared face where the union is convex, else dropped.
//! 4. Blocks with a face on z = min (`fixed.bottom`), on the x end under the higher ground
//!    (`fixed.back`; both ends when level) or on y = min/max (`fixed.sides`) are fixed.
//! 5. Contacts are found as at set-up ([`find_contacts`]) and each gets the joint of its
//!    plane: a single plane's joint; a set's joint, or with persistence p < 1 that joint with
//!    probability p and `intact` otherwise (ChaCha8 seeded by `seed`, one stream per set,
//!    drawn in contact order); `intact` for construction cuts. They are returned as `pairs`.
//!
//! Two convex blocks touch on one plane only, so one joint per block pair is exact; should a
//! pair ever carry two contact faces of different joints, the first (in contact order) wins
//! and a warning says so.

use super::{BlockSpec, PairSpec, PolyhedronSpec, Scene, SceneError, SlopeSpec};
use crate::contact::{find_contacts, ContactFace};
use crate::geometry::cut::{Plane, TaggedPolyhedron};
use crate::geometry::{ConvexPolyhedron, Vec3};
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use serde_json::{json, Value};
use std::collections::BTreeMap;

/// Default `max_aspect_ratio`.
pub const DEFAULT_MAX_ASPECT_RATIO: f64 = 100.0;
/// Default `max_blocks`.
pub const DEFAULT_MAX_BLOCKS: usize = 1_000_000;

/// Where a face of a generated block comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
enum Tag {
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
    fn priority(self) -> u8 {
        match self {
            Tag::Plane(_) => 3,
            Tag::Set(..) => 2,
            Tag::Intact => 1,
            _ => 0,
        }
    }
}

type Piece = TaggedPolyhedron<Tag>;

/// Generated blocks with everything the tests and the diagnostics need.
struct Generated {
    solids: Vec<ConvexPolyhedron>,
    tags: Vec<Vec<Tag>>,
    fixed: Vec<bool>,
    ids: Vec<String>,
    contacts: Vec<ContactFace>,
    /// Joint name per contact.
    joints: Vec<String>,
    pairs: Vec<PairSpec>,
    generated: Value,
    warnings: Vec<String>,
}

/// Which plane of the slope form a contact face lies on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaceSource {
    /// A plane of `slope.joint_sets[i]`.
    Set(usize),
    /// `slope.planes[i]`.
    Plane(usize),
    /// A construction cut (convex decomposition of the profile).
    Construction,
}

impl FaceSource {
    /// The JSON path of the plane's definition: `joint_sets[0]`, `planes[1]` or `intact`.
    pub fn label(self) -> String {
        match self {
            FaceSource::Set(i) => format!("joint_sets[{i}]"),
            FaceSource::Plane(i) => format!("planes[{i}]"),
            FaceSource::Construction => "intact".to_string(),
        }
    }
}

/// The generated blocks of a slope with their contact faces, for analyses that need the
/// geometry (the kinematic and limit-equilibrium check, [`crate::analysis::kinematics`]).
#[derive(Debug, Clone)]
pub struct SlopeBlocks {
    /// Block solids, world coordinates; block `i` has id `ids[i]`.
    pub solids: Vec<ConvexPolyhedron>,
    /// Fixed flag per block.
    pub fixed: Vec<bool>,
    /// Block ids (`s0`, `s1`, ...), as in the expanded scene.
    pub ids: Vec<String>,
    /// Every contact face between two generated blocks (fixed pairs included), as
    /// [`find_contacts`] returns them.
    pub contacts: Vec<ContactFace>,
    /// Joint name per contact (after the persistence draw).
    pub joints: Vec<String>,
    /// Plane of origin per contact.
    pub sources: Vec<FaceSource>,
    /// Generation warnings.
    pub warnings: Vec<String>,
}

/// Generates the blocks of `scene.slope` exactly as [`expand_slope`] does, keeping the
/// contact faces and the plane each lies on.
pub fn generate_blocks(scene: &Scene) -> Result<SlopeBlocks, SceneError> {
    let g = generate(scene)?;
    let sources = g
        .contacts
        .iter()
        .map(|c| {
            let (ta, tb) = (g.tags[c.a][c.face_a], g.tags[c.b][c.face_b]);
            match if tb.priority() > ta.priority() {
                tb
            } else {
                ta
            } {
                Tag::Set(si, _) => FaceSource::Set(si as usize),
                Tag::Plane(i) => FaceSource::Plane(i as usize),
                _ => FaceSource::Construction,
            }
        })
        .collect();
    Ok(SlopeBlocks {
        solids: g.solids,
        fixed: g.fixed,
        ids: g.ids,
        contacts: g.contacts,
        joints: g.joints,
        sources,
        warnings: g.warnings,
    })
}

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

/// What [`expand_slope`] returns: the blocks, the contact pairs with their joints, the
/// `diagnostics.generated` object and the warnings.
pub type ExpandedSlope = (Vec<BlockSpec>, Vec<PairSpec>, Value, Vec<String>);

/// Expands `scene.slope` into explicit blocks: polyhedron blocks with ids `s0`, `s1`, ... and
/// fixed flags per `slope.fixed`; contact `pairs` naming the joint of every contact face
/// between two blocks that are not both fixed; the `diagnostics.generated` object (counts,
/// volume range, worst aspect ratio, smallest edge, slivers, realised persistence per set);
/// and warnings (slivers merged or dropped, blocks tiny enough to shrink the time step).
///
/// Errors name the offending field (`slope.surface[2]`, `slope.joint_sets[0].spacing`...):
/// no slope, bad values, unknown joint or material names, no rock under the profile, or more
/// blocks than `slope.max_blocks`.
pub fn expand_slope(scene: &Scene) -> Result<ExpandedSlope, SceneError> {
    let g = generate(scene)?;
    let slope = scene.slope.as_ref().expect("checked by generate");
    let blocks = g
        .solids
        .iter()
        .zip(&g.ids)
        .zip(&g.fixed)
        .map(|((s, id), &fixed)| BlockSpec {
            id: id.clone(),
            material: slope.material.clone(),
            fixed,
            box_: None,
            polyhedron: Some(PolyhedronSpec {
                vertices: s.vertices.iter().map(|v| [v.x, v.y, v.z]).collect(),
                faces: s.faces.iter().map(|f| f.vertices.to_vec()).collect(),
            }),
            velocity: None,
            angular_velocity: None,
        })
        .collect();
    Ok((blocks, g.pairs, g.generated, g.warnings))
}

fn generate(scene: &Scene) -> Result<Generated, SceneError> {
    let slope = scene
        .slope
        .as_ref()
        .ok_or_else(|| SceneError::invalid("slope", "the scene has no slope"))?;
    check(scene, slope)?;
    let frame = Frame::new(slope.x_azimuth_deg.unwrap_or(90.0));
    let lo = Vec3::from(slope.domain.min);
    let hi = Vec3::from(slope.domain.max);
    let diag = (hi - lo).norm();
    let max_abs = lo.amax().max(hi.amax());
    let eps = (1e-12 * diag).max(64.0 * f64::EPSILON * max_abs);
    let max_blocks = slope.max_blocks.unwrap_or(DEFAULT_MAX_BLOCKS);
    let mut warnings = Vec::new();

    // 1. Convex regions under the profile.
    let profile = clip_profile(&slope.surface, lo.x, hi.x);
    let runs = concave_runs(&profile);
    let (back_min, back_max) = {
        let (z0, z1) = (
            profile[0].1.clamp(lo.z, hi.z),
            profile[profile.len() - 1].1.clamp(lo.z, hi.z),
        );
        (z0 >= z1, z1 >= z0)
    };
    let mut pieces: Vec<Piece> = runs
        .iter()
        .filter_map(|&(a, b)| region(&profile, a, b, lo, hi, eps))
        .collect();
    let regions = pieces.len();
    if pieces.is_empty() {
        return Err(SceneError::invalid(
            "slope.surface",
            "the ground lies below the domain: there is no rock to cut",
        ));
    }

    // 2. Joint sets, then single planes (orientations into the slope's frame).
    let mut planes_per_set = Vec::new();
    for (si, set) in slope.joint_sets.iter().enumerate() {
        let n = frame.to_local_dir(dip_normal(set.dip_deg, set.dip_direction_deg));
        let d0 = n.dot(&frame.to_local(Vec3::from(set.origin)));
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
        pieces = pieces
            .par_iter()
            .zip(ranges.par_iter())
            .flat_map_iter(|(p, &(k0, k1))| slice(p, &n, d0, s, k0, k1, si as u32, eps))
            .collect();
    }
    for (pi, pl) in slope.planes.iter().enumerate() {
        let n = frame.to_local_dir(dip_normal(pl.dip_deg, pl.dip_direction_deg));
        let plane = Plane {
            normal: n,
            offset: n.dot(&frame.to_local(Vec3::from(pl.through))),
        };
        let tag = Tag::Plane(pi as u32);
        pieces = pieces
            .par_iter()
            .flat_map_iter(|p| {
                let mut p = p.clone();
                retag_coincident(&mut p, &plane, eps, tag);
                let (a, b) = p.split(&plane, eps, tag, tag);
                a.into_iter().chain(b)
            })
            .collect();
        if pieces.len() > max_blocks {
            return Err(SceneError::invalid(
                format!("slope.planes[{pi}]"),
                format!(
                    "the slope would be cut into more than slope.max_blocks = {max_blocks} blocks"
                ),
            ));
        }
    }

    // 3. Slivers.
    let min_volume = slope.min_block_volume.unwrap_or_else(|| {
        let smin = slope
            .joint_sets
            .iter()
            .map(|s| s.spacing)
            .fold(f64::INFINITY, f64::min);
        if smin.is_finite() {
            1e-3 * smin.powi(3)
        } else {
            let e = hi - lo;
            1e-6 * e.x * e.y * e.z
        }
    });
    let max_aspect = slope.max_aspect_ratio.unwrap_or(DEFAULT_MAX_ASPECT_RATIO);
    let tolerance = scene.contacts.tolerance;
    let is_sliver = |shape: &(f64, f64, f64)| shape.0 < min_volume || shape.1 > max_aspect;
    let mut shapes: Vec<(f64, f64, f64)> = pieces.par_iter().map(|p| shape(&p.solid)).collect();
    let mut alive = vec![true; pieces.len()];
    let mut merged = 0usize;
    let mut merged_at: Vec<Vec3> = Vec::new();
    for _pass in 0..4 {
        let index: Vec<usize> = (0..pieces.len()).filter(|&i| alive[i]).collect();
        let sliver: Vec<bool> = index.iter().map(|&i| is_sliver(&shapes[i])).collect();
        if !sliver.contains(&true) {
            break;
        }
        // Contacts of the slivers: find_contacts skips pairs of two "fixed" blocks, so
        // flagging the non-slivers as fixed leaves exactly the pairs with a sliver in them.
        let solids: Vec<ConvexPolyhedron> =
            index.iter().map(|&i| pieces[i].solid.clone()).collect();
        let not_sliver: Vec<bool> = sliver.iter().map(|s| !s).collect();
        let cs = find_contacts(&solids, &not_sliver, tolerance, 0.0);
        drop(solids);
        let mut neighbours: BTreeMap<usize, Vec<(usize, usize, usize, f64)>> = BTreeMap::new();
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
        let mut order: Vec<usize> = index
            .iter()
            .zip(&sliver)
            .filter(|(_, &s)| s)
            .map(|(&i, _)| i)
            .collect();
        order.sort_by(|&i, &j| shapes[i].0.total_cmp(&shapes[j].0).then(i.cmp(&j)));
        let mut modified = vec![false; pieces.len()];
        let mut any = false;
        for s in order {
            if !alive[s] || modified[s] {
                continue;
            }
            let mut cands = neighbours.get(&s).cloned().unwrap_or_default();
            cands.sort_by(|x, y| y.3.total_cmp(&x.3).then(x.0.cmp(&y.0)));
            for (nb, fs, fnb, _) in cands {
                if !alive[nb] || modified[nb] {
                    continue;
                }
                if let Some(m) = try_merge(&pieces[s], fs, &pieces[nb], fnb, eps) {
                    if merged_at.len() < 5 {
                        merged_at.push(pieces[s].solid.mass_properties().centroid);
                    }
                    shapes[nb] = shape(&m.solid);
                    pieces[nb] = m;
                    alive[s] = false;
                    modified[nb] = true;
                    merged += 1;
                    any = true;
                    break;
                }
            }
        }
        if !any {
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
    if merged > 0 || !dropped.is_empty() {
        let near = |pts: &[Vec3], more: bool| {
            let list: Vec<String> = pts.iter().map(|p| fmt_point(frame.to_world(*p))).collect();
            format!("{}{}", list.join(", "), if more { ", ..." } else { "" })
        };
        let mut w = format!(
            "slope: sliver blocks are those under {min_volume:.3e} m³ or with an aspect ratio over {max_aspect}; \
             {merged} merged into a neighbour"
        );
        if merged > 0 {
            w += &format!(" (near {})", near(&merged_at, merged > 5));
        }
        if !dropped.is_empty() {
            let at: Vec<Vec3> = dropped
                .iter()
                .take(5)
                .map(|&i| pieces[i].solid.mass_properties().centroid)
                .collect();
            w += &format!(
                "; {} could not be merged and were dropped (total {dropped_volume:.3e} m³) near {}",
                dropped.len(),
                near(&at, dropped.len() > 5)
            );
        }
        warnings.push(w);
    }
    let pieces: Vec<Piece> = pieces
        .into_iter()
        .zip(&alive)
        .filter(|(_, &a)| a)
        .map(|(p, _)| p)
        .collect();

    // Into world coordinates, validated as the run will validate them.
    let checked: Vec<Result<(ConvexPolyhedron, Vec<Tag>), String>> = pieces
        .par_iter()
        .map(|p| {
            let vertices: Vec<Vec3> = p
                .solid
                .vertices
                .iter()
                .map(|v| frame.to_world(*v))
                .collect();
            let faces = p.solid.faces.iter().map(|f| f.vertices.to_vec()).collect();
            ConvexPolyhedron::new(vertices, faces)
                .map(|s| (s, p.tags.clone()))
                .map_err(|e| {
                    format!(
                        "{e} (block near {})",
                        fmt_point(frame.to_world(p.solid.mass_properties().centroid))
                    )
                })
        })
        .collect();
    let mut solids = Vec::with_capacity(checked.len());
    let mut tags = Vec::with_capacity(checked.len());
    let mut invalid = Vec::new();
    for c in checked {
        match c {
            Ok((s, t)) => {
                solids.push(s);
                tags.push(t);
            }
            Err(e) => invalid.push(e),
        }
    }
    if !invalid.is_empty() {
        warnings.push(format!(
            "slope: {} degenerate block(s) dropped: {}{}",
            invalid.len(),
            invalid
                .iter()
                .take(3)
                .cloned()
                .collect::<Vec<_>>()
                .join("; "),
            if invalid.len() > 3 { "; ..." } else { "" }
        ));
    }
    if solids.is_empty() {
        return Err(SceneError::invalid("slope", "cutting left no usable block"));
    }

    // 4. Fixed blocks.
    let fixed: Vec<bool> = tags
        .iter()
        .map(|t| {
            t.iter().any(|&tag| match tag {
                Tag::Bottom => slope.fixed.bottom,
                Tag::XMin => slope.fixed.back && back_min,
                Tag::XMax => slope.fixed.back && back_max,
                Tag::YMin | Tag::YMax => slope.fixed.sides,
                _ => false,
            })
        })
        .collect();
    let ids: Vec<String> = (0..solids.len()).map(|i| format!("s{i}")).collect();

    // 5. Contacts and their joints.
    let contacts = find_contacts(
        &solids,
        &vec![false; solids.len()],
        tolerance,
        scene.contacts.max_gap,
    );
    let mut rngs: Vec<rand_chacha::ChaCha8Rng> = (0..slope.joint_sets.len())
        .map(|si| {
            let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(slope.seed);
            r.set_stream(si as u64);
            r
        })
        .collect();
    let mut stats: Vec<[f64; 4]> = vec![[0.0; 4]; slope.joint_sets.len()]; // faces, joints, area, joint area
    let mut mismatched = 0usize;
    let mut joints = Vec::with_capacity(contacts.len());
    for c in &contacts {
        let (ta, tb) = (tags[c.a][c.face_a], tags[c.b][c.face_b]);
        if ta != tb {
            mismatched += 1;
        }
        let tag = if tb.priority() > ta.priority() {
            tb
        } else {
            ta
        };
        let joint = match tag {
            Tag::Plane(i) => slope.planes[i as usize].joint.clone(),
            Tag::Set(si, _) => {
                let set = &slope.joint_sets[si as usize];
                let is_joint =
                    set.persistence >= 1.0 || rngs[si as usize].random::<f64>() < set.persistence;
                let st = &mut stats[si as usize];
                st[0] += 1.0;
                st[2] += c.area;
                if is_joint {
                    st[1] += 1.0;
                    st[3] += c.area;
                    set.joint.clone()
                } else {
                    slope.intact.clone()
                }
            }
            _ => slope.intact.clone(),
        };
        joints.push(joint);
    }
    if mismatched > 0 {
        warnings.push(format!(
            "slope: {mismatched} contact face(s) join faces of different origin (coincident planes); the joint plane was used"
        ));
    }
    let mut pairs = Vec::new();
    let mut seen: BTreeMap<(usize, usize), usize> = BTreeMap::new();
    let mut conflicts = 0usize;
    for (k, c) in contacts.iter().enumerate() {
        if fixed[c.a] && fixed[c.b] {
            continue;
        }
        let key = (c.a.min(c.b), c.a.max(c.b));
        if let Some(&first) = seen.get(&key) {
            if joints[first] != joints[k] {
                conflicts += 1;
            }
            continue;
        }
        seen.insert(key, k);
        pairs.push(PairSpec {
            a: ids[c.a].clone(),
            b: ids[c.b].clone(),
            joint: joints[k].clone(),
        });
    }
    if conflicts > 0 {
        warnings.push(format!(
            "slope: {conflicts} block pair(s) share contact faces of different joints; each pair uses the joint of its first face"
        ));
    }

    // Metrics.
    let shapes: Vec<(f64, f64, f64)> = solids.par_iter().map(shape).collect();
    let edges: Vec<f64> = solids.par_iter().map(smallest_edge).collect();
    let volumes: Vec<f64> = shapes.iter().map(|s| s.0).collect();
    let total: f64 = volumes.iter().sum();
    let argmin = |v: &[f64]| {
        (0..v.len())
            .min_by(|&i, &j| v[i].total_cmp(&v[j]))
            .unwrap_or(0)
    };
    let argmax = |v: &[f64]| {
        (0..v.len())
            .max_by(|&i, &j| v[i].total_cmp(&v[j]).then(j.cmp(&i)))
            .unwrap_or(0)
    };
    let imin = argmin(&volumes);
    let imax = argmax(&volumes);
    let aspects: Vec<f64> = shapes.iter().map(|s| s.1).collect();
    let iasp = argmax(&aspects);
    let iedge = argmin(&edges);
    let thickness: Vec<f64> = shapes.iter().map(|s| s.2).collect();
    let ithin = argmin(&thickness);
    // The time step is set by the free blocks (fixed ones never move).
    let free_t: Vec<(usize, f64)> = (0..solids.len())
        .filter(|&i| !fixed[i])
        .map(|i| (i, thickness[i]))
        .collect();
    if let Some(&(thin, t_min)) = free_t.iter().min_by(|a, b| a.1.total_cmp(&b.1)) {
        let mut sorted: Vec<f64> = free_t.iter().map(|x| x.1).collect();
        sorted.sort_by(f64::total_cmp);
        let median_t = sorted[sorted.len() / 2];
        let dt_ratio = (t_min / median_t).sqrt();
        if dt_ratio < 0.3 {
            warnings.push(format!(
                "slope: free block {} near {} is {:.3e} m thick against a median of {:.3e} m; the \
                 automatic time step (set by the thinnest free block, about sqrt(thickness)) will be \
                 about {:.2} of that of a typical block",
                ids[thin],
                fmt_point(solids[thin].mass_properties().centroid),
                t_min,
                median_t,
                dt_ratio
            ));
        }
    }
    let n_fixed = fixed.iter().filter(|&&f| f).count();
    if n_fixed == solids.len() {
        warnings.push("slope: every generated block is fixed; nothing can move".to_string());
    }
    let mut by_joint: BTreeMap<String, usize> = BTreeMap::new();
    for p in &pairs {
        *by_joint.entry(p.joint.clone()).or_insert(0) += 1;
    }
    let rock = clamped_area(&profile, lo.z, hi.z) * (hi.y - lo.y);
    let ratio = |a: f64, b: f64| if b > 0.0 { json!(a / b) } else { Value::Null };
    let persistence: Vec<Value> = slope
        .joint_sets
        .iter()
        .zip(&stats)
        .enumerate()
        .map(|(si, (set, st))| {
            json!({
                "set": si, "joint": set.joint, "persistence": set.persistence, "planes": planes_per_set[si],
                "faces": st[0] as u64, "joint_faces": st[1] as u64,
                "realised": ratio(st[1], st[0]), "realised_by_area": ratio(st[3], st[2]),
            })
        })
        .collect();
    let block_ref = |i: usize, key: &str, value: f64| json!({ "id": ids[i], key: value });
    let generated = json!({
        "blocks": solids.len(),
        "free_blocks": solids.len() - n_fixed,
        "fixed_blocks": n_fixed,
        "convex_regions": regions,
        "joint_set_planes": planes_per_set,
        "single_planes": slope.planes.len(),
        "rock_volume": rock,
        "block_volume_total": total,
        "volume": { "min": volumes[imin], "max": volumes[imax], "mean": total / volumes.len() as f64 },
        "smallest_block": block_ref(imin, "volume", volumes[imin]),
        "largest_block": block_ref(imax, "volume", volumes[imax]),
        "worst_aspect_ratio": block_ref(iasp, "aspect_ratio", aspects[iasp]),
        "thinnest_block": block_ref(ithin, "thickness", thickness[ithin]),
        "smallest_edge": block_ref(iedge, "length", edges[iedge]),
        "slivers": {
            "min_block_volume": min_volume, "max_aspect_ratio": max_aspect,
            "merged": merged, "dropped": dropped.len(), "dropped_volume": dropped_volume,
        },
        "degenerate_dropped": invalid.len(),
        "contact_faces": contacts.len(),
        "pairs": pairs.len(),
        "pairs_by_joint": by_joint,
        "persistence": persistence,
    });
    Ok(Generated {
        solids,
        tags,
        fixed,
        ids,
        contacts,
        joints,
        pairs,
        generated,
        warnings,
    })
}

/// Value checks of the slope form, each naming its JSON path.
fn check(scene: &Scene, s: &SlopeSpec) -> Result<(), SceneError> {
    let bad = |path: String, msg: String| Err(SceneError::invalid(path, msg));
    let finite3 = |v: &[f64; 3]| v.iter().all(|c| c.is_finite());
    if !finite3(&s.domain.min) {
        return bad("slope.domain.min".into(), "must be finite".into());
    }
    if !finite3(&s.domain.max) {
        return bad("slope.domain.max".into(), "must be finite".into());
    }
    for k in 0..3 {
        if s.domain.max[k] <= s.domain.min[k] {
            return bad(
                "slope.domain.max".into(),
                format!("must exceed slope.domain.min along {}", ["x", "y", "z"][k]),
            );
        }
    }
    if s.surface.len() < 2 {
        return bad(
            "slope.surface".into(),
            "needs at least 2 (x, z) points".into(),
        );
    }
    for (i, p) in s.surface.iter().enumerate() {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return bad(format!("slope.surface[{i}]"), "must be finite".into());
        }
        if i > 0 && p[0] <= s.surface[i - 1][0] {
            return bad(
                format!("slope.surface[{i}]"),
                format!(
                    "x must increase along the profile ({} after {})",
                    p[0],
                    s.surface[i - 1][0]
                ),
            );
        }
    }
    if !scene.materials.contains_key(&s.material) {
        return bad(
            "slope.material".into(),
            format!("unknown material '{}'", s.material),
        );
    }
    let joint = |path: String, name: &str| {
        if scene.joints.contains_key(name) {
            Ok(())
        } else {
            Err(SceneError::invalid(path, format!("unknown joint '{name}'")))
        }
    };
    joint("slope.intact".into(), &s.intact)?;
    let orientation = |path: &str, dip: f64, dd: f64| {
        if !(dip.is_finite() && (0.0..=90.0).contains(&dip)) {
            return Err(SceneError::invalid(
                format!("{path}.dip_deg"),
                "must be between 0 and 90",
            ));
        }
        if !dd.is_finite() {
            return Err(SceneError::invalid(
                format!("{path}.dip_direction_deg"),
                "must be finite",
            ));
        }
        Ok(())
    };
    for (i, js) in s.joint_sets.iter().enumerate() {
        let path = format!("slope.joint_sets[{i}]");
        orientation(&path, js.dip_deg, js.dip_direction_deg)?;
        if !(js.spacing.is_finite() && js.spacing > 0.0) {
            return bad(format!("{path}.spacing"), "must be > 0".into());
        }
        if !finite3(&js.origin) {
            return bad(format!("{path}.origin"), "must be finite".into());
        }
        if !(js.persistence.is_finite() && (0.0..=1.0).contains(&js.persistence)) {
            return bad(
                format!("{path}.persistence"),
                "must be between 0 and 1".into(),
            );
        }
        joint(format!("{path}.joint"), &js.joint)?;
    }
    for (i, pl) in s.planes.iter().enumerate() {
        let path = format!("slope.planes[{i}]");
        orientation(&path, pl.dip_deg, pl.dip_direction_deg)?;
        if !finite3(&pl.through) {
            return bad(format!("{path}.through"), "must be finite".into());
        }
        joint(format!("{path}.joint"), &pl.joint)?;
    }
    if let Some(v) = s.min_block_volume {
        if !(v.is_finite() && v >= 0.0) {
            return bad("slope.min_block_volume".into(), "must be ≥ 0".into());
        }
    }
    if let Some(v) = s.max_aspect_ratio {
        if !(v.is_finite() && v >= 1.0) {
            return bad("slope.max_aspect_ratio".into(), "must be ≥ 1".into());
        }
    }
    if s.max_blocks == Some(0) {
        return bad("slope.max_blocks".into(), "must be ≥ 1".into());
    }
    if let Some(a) = s.x_azimuth_deg {
        if !a.is_finite() {
            return bad("slope.x_azimuth_deg".into(), "must be finite".into());
        }
    }
    Ok(())
}

/// The slope's frame: x along the azimuth, y 90° counter-clockwise from it, z up.
struct Frame {
    /// World directions of the local x and y axes; None for the identity (azimuth 90).
    axes: Option<(Vec3, Vec3)>,
}

impl Frame {
    fn new(azimuth_deg: f64) -> Frame {
        if azimuth_deg.rem_euclid(360.0) == 90.0 {
            return Frame { axes: None };
        }
        let a = azimuth_deg.to_radians();
        let x = Vec3::new(a.sin(), a.cos(), 0.0);
        let y = Vec3::new(-a.cos(), a.sin(), 0.0);
        Frame { axes: Some((x, y)) }
    }
    fn to_local_dir(&self, v: Vec3) -> Vec3 {
        match self.axes {
            None => v,
            Some((x, y)) => Vec3::new(x.dot(&v), y.dot(&v), v.z),
        }
    }
    fn to_local(&self, p: Vec3) -> Vec3 {
        self.to_local_dir(p)
    }
    fn to_world(&self, p: Vec3) -> Vec3 {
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

fn fmt_point(p: Vec3) -> String {
    format!("({:.2}, {:.2}, {:.2})", p.x, p.y, p.z)
}

/// The profile over [x0, x1]: interpolated at the ends (level beyond the given points),
/// with collinear points removed.
fn clip_profile(surface: &[[f64; 2]], x0: f64, x1: f64) -> Vec<(f64, f64)> {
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
fn concave_runs(p: &[(f64, f64)]) -> Vec<(usize, usize)> {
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
fn region(p: &[(f64, f64)], a: usize, b: usize, lo: Vec3, hi: Vec3, eps: f64) -> Option<Piece> {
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

/// Planes k of a set (offsets d0 + k·s along n) that pass strictly through the piece.
fn plane_range(p: &Piece, n: &Vec3, d0: f64, s: f64, eps: f64) -> (i64, i64) {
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
fn slice(p: &Piece, n: &Vec3, d0: f64, s: f64, k0: i64, k1: i64, set: u32, eps: f64) -> Vec<Piece> {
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
fn retag_coincident(p: &mut Piece, plane: &Plane, eps: f64, tag: Tag) {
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

/// Merges piece `a` into `b` across their shared faces `fa`, `fb` if the union is convex:
/// every vertex of each inside every other face plane of the other. The union is rebuilt by
/// clipping a scratch box by those planes, keeping their tags.
fn try_merge(a: &Piece, fa: usize, b: &Piece, fb: usize, eps: f64) -> Option<Piece> {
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
fn shape(s: &ConvexPolyhedron) -> (f64, f64, f64) {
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

/// Length of the shortest edge of a solid.
fn smallest_edge(s: &ConvexPolyhedron) -> f64 {
    s.faces
        .iter()
        .flat_map(|f| {
            let k = f.vertices.len();
            (0..k).map(move |e| {
                (s.vertices[f.vertices[e]] - s.vertices[f.vertices[(e + 1) % k]]).norm()
            })
        })
        .fold(f64::INFINITY, f64::min)
}

/// ∫ (clamp(f, z0, z1) − z0) dx over the profile: the rock's cross-section area.
fn clamped_area(p: &[(f64, f64)], z0: f64, z1: f64) -> f64 {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(slope: Value) -> Scene {
        let j = |phi: f64| json!({ "kn": 1e10, "ks": 5e9, "friction_deg": phi });
        let doc = json!({
            "version": 1,
            "gravity": [0.0, 0.0, -9.81],
            "materials": { "rock": { "density": 2600.0 } },
            "joints": { "default": j(30.0), "intact": j(45.0), "bedding": j(20.0), "fault": j(15.0),
                        "j1": j(25.0), "j2": j(26.0), "cross": j(30.0) },
            "slope": slope,
            "control": { "duration": 1.0 }
        });
        serde_json::from_value(doc).expect("scene")
    }

    fn slope_face() -> Value {
        json!({
            "domain": { "min": [0, 0, 0], "max": [60, 20, 40] },
            "surface": [[0, 40], [20, 40], [40, 10], [60, 10]],
            "material": "rock",
            "intact": "intact",
        })
    }

    fn with(mut base: Value, extra: Value) -> Value {
        for (k, v) in extra.as_object().unwrap() {
            base[k] = v.clone();
        }
        base
    }

    /// Rock cross-section of [`slope_face`] times its width.
    const ROCK: f64 = (20.0 * 40.0 + 20.0 * 25.0 + 20.0 * 10.0) * 20.0;

    fn volumes(g: &Generated) -> Vec<f64> {
        g.solids
            .iter()
            .map(|s| s.mass_properties().volume)
            .collect()
    }

    #[test]
    fn single_daylighting_plane_gives_the_planar_sliding_block() {
        let t = 35f64.to_radians().tan();
        let xd = 20.0 + 20.0 / 1.5; // the plane daylights in the face at z = 20
                                    // The domain ends at x = 45, before the (infinite) plane would cut the toe too.
        let mut short = slope_face();
        short["domain"]["max"][0] = json!(45.0);
        let rock = (20.0 * 40.0 + 20.0 * 25.0 + 5.0 * 10.0) * 20.0;
        let slope = with(
            short,
            json!({
                "planes": [ { "dip_deg": 35, "dip_direction_deg": 90, "through": [xd, 10, 20], "joint": "fault" } ],
                "fixed": { "bottom": true, "back": true, "sides": false },
            }),
        );
        let g = generate(&scene(slope.clone())).expect("generates");
        assert_eq!(g.solids.len(), 3);
        let free: Vec<usize> = (0..3).filter(|&i| !g.fixed[i]).collect();
        assert_eq!(free.len(), 1);
        let b = free[0];
        let xt = xd - 20.0 / t; // where the plane meets the crest
        let expect = 10.0 * (20.0 - xt) * 20.0;
        let v = volumes(&g);
        assert!(
            (v[b] - expect).abs() < 1e-9 * expect,
            "{} vs {expect}",
            v[b]
        );
        assert!((v.iter().sum::<f64>() - rock).abs() < 1e-9 * rock);
        // A triangular prism: the plane, the crest, the face and the two sides.
        assert_eq!(g.solids[b].faces.len(), 5);
        assert!(g.tags[b].contains(&Tag::Plane(0)));
        // Its only pair is across the fault.
        let pairs: Vec<&PairSpec> = g
            .pairs
            .iter()
            .filter(|p| p.a == g.ids[b] || p.b == g.ids[b])
            .collect();
        assert_eq!(pairs.len(), 1);
        assert_eq!(pairs[0].joint, "fault");
        assert_eq!(g.pairs.len(), 1, "the two fixed blocks make no pair");
        // With the sides fixed, it touches y = 0 and y = 20 and is fixed too.
        let fixed_sides = with(
            slope,
            json!({ "fixed": { "bottom": true, "back": true, "sides": true } }),
        );
        let g = generate(&scene(fixed_sides)).unwrap();
        assert!(g.fixed.iter().all(|&f| f));
        assert!(g
            .warnings
            .iter()
            .any(|w| w.contains("every generated block is fixed")));
    }

    #[test]
    fn two_planes_and_a_slope_face_give_a_tetrahedral_wedge() {
        // 3DEC's sliding wedge: joints 40/130 and 60/220, their line of intersection trends
        // about 156°; the slope faces that way (x_azimuth_deg) so that the line daylights.
        let frame = Frame::new(160.0);
        let q = frame.to_world(Vec3::new(25.0, 0.0, 25.0)); // on the face, half way up
        let slope = json!({
            "domain": { "min": [0, -30, 0], "max": [60, 30, 40] },
            "surface": [[0, 40], [20, 40], [30, 10], [60, 10]],
            "material": "rock",
            "intact": "intact",
            "x_azimuth_deg": 160.0,
            "planes": [
                { "dip_deg": 40, "dip_direction_deg": 130, "through": [q.x, q.y, q.z], "joint": "j1" },
                { "dip_deg": 60, "dip_direction_deg": 220, "through": [q.x, q.y, q.z], "joint": "j2" }
            ],
        });
        let g = generate(&scene(slope)).expect("generates");
        let free: Vec<usize> = (0..g.solids.len()).filter(|&i| !g.fixed[i]).collect();
        assert_eq!(free.len(), 1, "one free block, the wedge");
        let w = &g.solids[free[0]];
        assert_eq!(w.vertices.len(), 4);
        assert_eq!(w.faces.len(), 4);
        // It rests on both joints, above both planes, with the line's daylight point a vertex.
        let mut joints: Vec<&str> = g
            .pairs
            .iter()
            .filter(|p| p.a == g.ids[free[0]] || p.b == g.ids[free[0]])
            .map(|p| p.joint.as_str())
            .collect();
        joints.sort();
        joints.dedup();
        assert_eq!(joints, vec!["j1", "j2"]);
        assert!(w.vertices.iter().any(|v| (v - q).norm() < 1e-9));
        let n1 = dip_normal(40.0, 130.0);
        let n2 = dip_normal(60.0, 220.0);
        for v in &w.vertices {
            assert!(n1.dot(&(v - q)) > -1e-9 && n2.dot(&(v - q)) > -1e-9);
        }
        let rock = (20.0 * 40.0 + 10.0 * 25.0 + 30.0 * 10.0) * 60.0;
        let total: f64 = volumes(&g).iter().sum();
        assert!((total - rock).abs() < 1e-9 * rock);
    }

    fn jointed() -> Value {
        with(
            slope_face(),
            json!({
                "joint_sets": [
                    { "dip_deg": 35, "dip_direction_deg": 90, "spacing": 5.0, "joint": "bedding" },
                    { "dip_deg": 80, "dip_direction_deg": 270, "spacing": 6.0, "origin": [1, 0, 0], "joint": "cross" },
                    { "dip_deg": 70, "dip_direction_deg": 10, "spacing": 7.0, "origin": [0, 2, 0], "joint": "j1" }
                ],
                "planes": [ { "dip_deg": 60, "dip_direction_deg": 100, "through": [30, 10, 15], "joint": "fault" } ],
            }),
        )
    }

    #[test]
    fn volumes_sum_to_the_rock_and_contacts_cover_every_internal_face() {
        let slope = with(
            jointed(),
            json!({ "min_block_volume": 0.0, "max_aspect_ratio": 1e12 }),
        );
        let g = generate(&scene(slope)).expect("generates");
        assert!(g.solids.len() > 300, "{} blocks", g.solids.len());
        assert_eq!(g.generated["slivers"]["dropped"], 0);
        assert_eq!(g.generated["degenerate_dropped"], 0);
        let total: f64 = volumes(&g).iter().sum();
        assert!((total - ROCK).abs() < 1e-9 * ROCK, "{total} vs {ROCK}");
        assert!((g.generated["rock_volume"].as_f64().unwrap() - ROCK).abs() < 1e-9 * ROCK);
        // Every face between two blocks is covered by contact polygons: their areas sum to it.
        let mut covered: BTreeMap<(usize, usize), f64> = BTreeMap::new();
        for c in &g.contacts {
            *covered.entry((c.a, c.face_a)).or_default() += c.area;
            *covered.entry((c.b, c.face_b)).or_default() += c.area;
            assert!(
                c.gap.abs() < 1e-9,
                "generated faces are coplanar: gap {}",
                c.gap
            );
        }
        let mut internal = 0;
        for (b, s) in g.solids.iter().enumerate() {
            for f in 0..s.faces.len() {
                if matches!(g.tags[b][f], Tag::Set(..) | Tag::Plane(_) | Tag::Intact) {
                    internal += 1;
                    let area = s.face_area(f);
                    let got = covered.get(&(b, f)).copied().unwrap_or(0.0);
                    assert!(
                        (got - area).abs() <= 1e-6 * area.max(1.0),
                        "block {b} face {f}: {got} of {area}"
                    );
                }
            }
        }
        assert!(internal > 1000);
        // Every contact has the joint of its plane.
        for (c, j) in g.contacts.iter().zip(&g.joints) {
            let want = match g.tags[c.a][c.face_a] {
                Tag::Set(0, _) => "bedding",
                Tag::Set(1, _) => "cross",
                Tag::Set(2, _) => "j1",
                Tag::Plane(0) => "fault",
                Tag::Intact => "intact",
                t => panic!("contact on a {t:?} face"),
            };
            assert_eq!(j, want);
        }
        // Fixed flags follow the boundaries (back is x = 0, under the crest).
        for (b, t) in g.tags.iter().enumerate() {
            let on = t
                .iter()
                .any(|t| matches!(t, Tag::Bottom | Tag::XMin | Tag::YMin | Tag::YMax));
            assert_eq!(g.fixed[b], on);
        }
        assert!(g.fixed.iter().any(|f| !f));
        // The generated blocks pass the scene's polyhedron checks (expand_slope output).
        let (blocks, pairs, gen, _) = expand_slope(&scene(jointed())).unwrap();
        assert_eq!(gen["blocks"].as_u64().unwrap() as usize, blocks.len());
        assert!(!pairs.is_empty());
        for b in &blocks {
            let p = b.polyhedron.as_ref().unwrap();
            let v = p
                .vertices
                .iter()
                .map(|v| Vec3::new(v[0], v[1], v[2]))
                .collect();
            ConvexPolyhedron::new(v, p.faces.clone()).expect("valid block");
        }
    }

    #[test]
    fn persistence_is_seeded_and_realised() {
        let make = |seed: u64| {
            with(
                slope_face(),
                json!({
                    "seed": seed,
                    "joint_sets": [
                        { "dip_deg": 35, "dip_direction_deg": 90, "spacing": 3.0, "persistence": 0.4, "joint": "bedding" },
                        { "dip_deg": 90, "dip_direction_deg": 0, "spacing": 4.0, "joint": "cross" }
                    ],
                }),
            )
        };
        let a = generate(&scene(make(7))).unwrap();
        let b = generate(&scene(make(7))).unwrap();
        let c = generate(&scene(make(8))).unwrap();
        assert_eq!(a.joints, b.joints);
        assert_eq!(a.pairs, b.pairs);
        assert_ne!(a.joints, c.joints);
        let p = &a.generated["persistence"][0];
        let faces = p["faces"].as_u64().unwrap();
        let joints = p["joint_faces"].as_u64().unwrap();
        assert!(faces > 100);
        let realised = p["realised"].as_f64().unwrap();
        assert!((realised - joints as f64 / faces as f64).abs() < 1e-12);
        assert!((realised - 0.4).abs() < 0.1, "realised {realised}");
        let counted = a
            .contacts
            .iter()
            .zip(&a.joints)
            .filter(|(c, _)| matches!(a.tags[c.a][c.face_a], Tag::Set(0, _)))
            .filter(|(_, j)| *j == "bedding")
            .count();
        assert_eq!(counted as u64, joints);
        assert_eq!(a.generated["persistence"][1]["realised"], 1.0);
    }

    #[test]
    fn thin_slabs_are_merged_into_their_neighbours() {
        // A horizontal set with a plane 1 cm above the bottom: 1 cm slabs, merged upward.
        let slope = with(
            slope_face(),
            json!({
                "joint_sets": [
                    { "dip_deg": 0, "dip_direction_deg": 0, "spacing": 10.0, "origin": [0, 0, 0.01], "joint": "bedding" },
                    { "dip_deg": 90, "dip_direction_deg": 90, "spacing": 10.0, "origin": [5, 0, 0], "joint": "cross" }
                ],
            }),
        );
        let g = generate(&scene(slope)).unwrap();
        let merged = g.generated["slivers"]["merged"].as_u64().unwrap();
        assert!(merged >= 6, "merged {merged}");
        assert_eq!(g.generated["slivers"]["dropped"], 0);
        assert!(g
            .warnings
            .iter()
            .any(|w| w.contains("merged into a neighbour")));
        let total: f64 = volumes(&g).iter().sum();
        assert!((total - ROCK).abs() < 1e-9 * ROCK);
        let thinnest = g.generated["thinnest_block"]["thickness"].as_f64().unwrap();
        assert!(thinnest > 1.0, "thinnest {thinnest}");
        // A sliver that cannot be merged (it would make the union non-convex) is dropped.
        let wedge = with(
            slope_face(),
            json!({
                "planes": [ { "dip_deg": 89.9, "dip_direction_deg": 90, "through": [0.01, 10, 0], "joint": "fault" } ],
                "min_block_volume": 1.0,
            }),
        );
        let g = generate(&scene(wedge)).unwrap();
        let s = &g.generated["slivers"];
        assert_eq!(
            s["merged"].as_u64().unwrap() + s["dropped"].as_u64().unwrap(),
            1
        );
    }

    #[test]
    fn errors_name_the_field() {
        let err = |slope: Value| generate(&scene(slope)).err().expect("rejected").path;
        let mut s = slope_face();
        s["surface"] = json!([[0, 40], [20, 40], [20, 10], [60, 10]]);
        assert_eq!(err(s), "slope.surface[2]");
        let s = with(
            slope_face(),
            json!({ "joint_sets": [ { "dip_deg": 35, "dip_direction_deg": 90, "spacing": 0.0, "joint": "bedding" } ] }),
        );
        assert_eq!(err(s), "slope.joint_sets[0].spacing");
        let s = with(
            slope_face(),
            json!({ "joint_sets": [ { "dip_deg": 35, "dip_direction_deg": 90, "spacing": 1.0, "joint": "nope" } ] }),
        );
        assert_eq!(err(s), "slope.joint_sets[0].joint");
        let s = with(
            slope_face(),
            json!({ "planes": [ { "dip_deg": 95, "dip_direction_deg": 90, "through": [0, 0, 0], "joint": "fault" } ] }),
        );
        assert_eq!(err(s), "slope.planes[0].dip_deg");
        let s = with(
            slope_face(),
            json!({ "max_blocks": 100, "joint_sets": [
            { "dip_deg": 0, "dip_direction_deg": 0, "spacing": 0.1, "joint": "bedding" } ] }),
        );
        assert_eq!(err(s), "slope.joint_sets[0].spacing");
        let mut s = slope_face();
        s["surface"] = json!([[0, -5], [60, -1]]);
        assert_eq!(err(s), "slope.surface");
        let mut s = slope_face();
        s["material"] = json!("granite");
        assert_eq!(err(s), "slope.material");
        let mut sc = scene(slope_face());
        sc.slope = None;
        assert_eq!(generate(&sc).err().unwrap().path, "slope");
    }

    fn timed(spacing: f64) {
        let slope = with(
            slope_face(),
            json!({
                "joint_sets": [
                    { "dip_deg": 35, "dip_direction_deg": 90, "spacing": spacing, "joint": "bedding" },
                    { "dip_deg": 80, "dip_direction_deg": 270, "spacing": spacing, "origin": [0.3, 0, 0], "joint": "cross" },
                    { "dip_deg": 75, "dip_direction_deg": 10, "spacing": spacing, "origin": [0, 0.2, 0], "joint": "j1" }
                ],
            }),
        );
        let sc = scene(slope);
        let t = std::time::Instant::now();
        let c0 = crate::contact::tests::cpu_seconds();
        let (blocks, pairs, gen, warnings) = expand_slope(&sc).unwrap();
        println!(
            "slope spacing {spacing}: {} blocks, {} pairs, {} merged, {} dropped, {:.2} s (cpu {:.2} s), \
             peak RSS {:.0} MB, threads {}; {:?}",
            blocks.len(),
            pairs.len(),
            gen["slivers"]["merged"],
            gen["slivers"]["dropped"],
            t.elapsed().as_secs_f64(),
            crate::contact::tests::cpu_seconds() - c0,
            crate::contact::tests::peak_rss_mb(),
            rayon::current_num_threads(),
            warnings
        );
    }

    #[test]
    #[ignore = "stress: cargo test --release --lib -- --ignored --nocapture slope_stress"]
    fn slope_stress_random_sets() {
        use rand::Rng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(42);
        let mut bad = 0;
        for trial in 0..300 {
            let mut sets = Vec::new();
            for _ in 0..rng.random_range(1..4) {
                sets.push(json!({
                    "dip_deg": rng.random_range(0.0..90.0), "dip_direction_deg": rng.random_range(0.0..360.0),
                    "spacing": rng.random_range(2.0..8.0),
                    "origin": [rng.random_range(0.0..10.0), rng.random_range(0.0..10.0), rng.random_range(0.0..10.0)],
                    "joint": "bedding" }));
            }
            let planes = vec![
                json!({ "dip_deg": rng.random_range(20.0..80.0), "dip_direction_deg": rng.random_range(0.0..360.0),
                "through": [rng.random_range(10.0..50.0), 10.0, rng.random_range(5.0..35.0)], "joint": "fault" }),
            ];
            let az = if trial % 2 == 0 {
                90.0
            } else {
                rng.random_range(0.0..360.0)
            };
            let slope = with(
                slope_face(),
                json!({ "joint_sets": sets, "planes": planes, "x_azimuth_deg": az }),
            );
            let g = generate(&scene(slope.clone())).unwrap();
            let total: f64 = volumes(&g).iter().sum();
            let dropped = g.generated["slivers"]["dropped_volume"].as_f64().unwrap();
            let degenerate = g.generated["degenerate_dropped"].as_u64().unwrap();
            let err = (total + dropped - ROCK).abs() / ROCK;
            // Internal faces are covered by contacts (where no sliver was dropped).
            let mut covered: BTreeMap<(usize, usize), f64> = BTreeMap::new();
            for c in &g.contacts {
                *covered.entry((c.a, c.face_a)).or_default() += c.area;
                *covered.entry((c.b, c.face_b)).or_default() += c.area;
            }
            let mut uncovered = 0;
            if dropped == 0.0 {
                for (b, s) in g.solids.iter().enumerate() {
                    for f in 0..s.faces.len() {
                        if matches!(g.tags[b][f], Tag::Set(..) | Tag::Plane(_) | Tag::Intact) {
                            let area = s.face_area(f);
                            let got = covered.get(&(b, f)).copied().unwrap_or(0.0);
                            if (got - area).abs() > 1e-6 * area.max(1.0) {
                                uncovered += 1;
                            }
                        }
                    }
                }
            }
            if degenerate > 0 || err > 1e-9 || uncovered > 0 {
                println!("trial {trial}: uncovered faces {uncovered}");
                bad += 1;
                println!("trial {trial}: {} blocks, degenerate {degenerate}, volume error {err:.2e}, {:?}", g.solids.len(), g.warnings);
            }
        }
        assert_eq!(bad, 0);
    }

    #[test]
    #[ignore = "timing: cargo test --release --lib -- --ignored --nocapture slope_10k"]
    fn timing_slope_10k() {
        timed(1.45);
    }

    #[test]
    #[ignore = "timing: cargo test --release --lib -- --ignored --nocapture slope_100k"]
    fn timing_slope_100k() {
        timed(0.67);
    }
}
