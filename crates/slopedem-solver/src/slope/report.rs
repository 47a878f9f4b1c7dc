//! `diagnostics.generated`: what the slope form made (counts, volume range, shapes, slivers,
//! realised persistence per set).

use super::cut::Cutting;
use super::joints::{pairs_by_joint, SetFaces};
use super::profile::{clamped_area, fmt_point};
use super::sliver::{shape, Slivers};
use crate::geometry::ConvexPolyhedron;
use crate::scene::{Scene, SlopeSpec};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Length of the shortest edge of a solid.
pub(super) fn smallest_edge(s: &ConvexPolyhedron) -> f64 {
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

/// `diagnostics.generated`: what the slope form generated. Fields in name order, as the
/// result document has always listed them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GeneratedReport {
    /// Total volume of the generated blocks, m³.
    pub block_volume_total: f64,
    /// Generated blocks.
    pub blocks: usize,
    /// Contact faces between generated blocks, fixed pairs included.
    pub contact_faces: usize,
    /// Convex x-intervals of the profile.
    pub convex_regions: usize,
    /// Degenerate blocks dropped.
    pub degenerate_dropped: usize,
    /// Fixed blocks.
    pub fixed_blocks: usize,
    /// Free blocks.
    pub free_blocks: usize,
    /// Planes of each joint set that cut the rock.
    pub joint_set_planes: Vec<usize>,
    /// The largest block.
    pub largest_block: BlockVolume,
    /// Block pairs in contact, not both fixed.
    pub pairs: usize,
    /// Pairs per joint name.
    pub pairs_by_joint: BTreeMap<String, usize>,
    /// Realised persistence per joint set.
    pub persistence: Vec<SetPersistence>,
    /// Rock volume under the profile within the domain, m³.
    pub rock_volume: f64,
    /// Single planes.
    pub single_planes: usize,
    /// The sliver rule and what it did.
    pub slivers: SliverReport,
    /// The smallest block.
    pub smallest_block: BlockVolume,
    /// The block with the shortest edge.
    pub smallest_edge: BlockEdge,
    /// The thinnest block.
    pub thinnest_block: BlockThickness,
    /// Block volumes, m³.
    pub volume: VolumeRange,
    /// The block with the largest aspect ratio.
    pub worst_aspect_ratio: BlockAspect,
}

/// A block and its volume.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlockVolume {
    /// Block id.
    pub id: String,
    /// Volume, m³.
    pub volume: f64,
}

/// A block and its shortest edge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlockEdge {
    /// Block id.
    pub id: String,
    /// Edge length, m.
    pub length: f64,
}

/// A block and its thickness (smallest edge of its equivalent box).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlockThickness {
    /// Block id.
    pub id: String,
    /// Thickness, m.
    pub thickness: f64,
}

/// A block and its aspect ratio.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlockAspect {
    /// Aspect ratio (longest over shortest edge of the equivalent box).
    pub aspect_ratio: f64,
    /// Block id.
    pub id: String,
}

/// Smallest, largest and mean block volume, m³.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VolumeRange {
    /// Largest, m³.
    pub max: f64,
    /// Mean, m³.
    pub mean: f64,
    /// Smallest, m³.
    pub min: f64,
}

/// The sliver rule and what it did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SliverReport {
    /// Slivers dropped.
    pub dropped: usize,
    /// Their volume, m³.
    pub dropped_volume: f64,
    /// Aspect ratio above which a block is a sliver.
    pub max_aspect_ratio: f64,
    /// Slivers merged into a neighbour.
    pub merged: usize,
    /// Volume under which a block is a sliver, m³.
    pub min_block_volume: f64,
}

/// Realised persistence of one joint set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SetPersistence {
    /// Contact faces on the set's planes.
    pub faces: u64,
    /// The set's joint.
    pub joint: String,
    /// Of those faces, the joints.
    pub joint_faces: u64,
    /// The persistence asked for.
    pub persistence: f64,
    /// Planes of the set that cut the rock.
    pub planes: usize,
    /// joint_faces / faces (null without faces).
    pub realised: Option<f64>,
    /// By area (null without faces).
    pub realised_by_area: Option<f64>,
    /// Index of the set.
    pub set: usize,
}

/// What the report is made of.
pub(super) struct Inputs<'a> {
    pub(super) scene: &'a Scene,
    pub(super) slope: &'a SlopeSpec,
    pub(super) solids: &'a [ConvexPolyhedron],
    pub(super) fixed: &'a [bool],
    pub(super) ids: &'a [String],
    pub(super) profile: &'a [(f64, f64)],
    pub(super) cutting: &'a Cutting,
    pub(super) regions: usize,
    pub(super) planes_per_set: &'a [usize],
    pub(super) slivers: &'a Slivers,
    pub(super) degenerate: usize,
    pub(super) contact_faces: usize,
    pub(super) pairs: &'a [((usize, usize), u32)],
    pub(super) set_faces: &'a [SetFaces],
}

/// Volumes, aspect ratios, thicknesses and smallest edges of the blocks.
struct Shapes {
    volumes: Vec<f64>,
    aspects: Vec<f64>,
    thickness: Vec<f64>,
    edges: Vec<f64>,
}

/// The report, and the warnings about the generated blocks (a free block thin enough to
/// shrink the time step, every block fixed).
pub(super) fn generated(x: &Inputs<'_>, warnings: &mut Vec<String>) -> GeneratedReport {
    let shapes: Vec<(f64, f64, f64)> = x.solids.par_iter().map(shape).collect();
    let s = Shapes {
        edges: x.solids.par_iter().map(smallest_edge).collect(),
        volumes: shapes.iter().map(|s| s.0).collect(),
        aspects: shapes.iter().map(|s| s.1).collect(),
        thickness: shapes.iter().map(|s| s.2).collect(),
    };
    let total: f64 = s.volumes.iter().sum();
    let (imin, imax) = (argmin(&s.volumes), argmax(&s.volumes));
    let (iasp, iedge, ithin) = (argmax(&s.aspects), argmin(&s.edges), argmin(&s.thickness));
    if let Some(w) = thin_block_warning(x, &s.thickness) {
        warnings.push(w);
    }
    let n_fixed = x.fixed.iter().filter(|&&f| f).count();
    if n_fixed == x.solids.len() {
        warnings.push("slope: every generated block is fixed; nothing can move".to_string());
    }
    let (lo, hi) = (x.cutting.lo, x.cutting.hi);
    let id = |i: usize| x.ids[i].clone();
    GeneratedReport {
        block_volume_total: total,
        blocks: x.solids.len(),
        contact_faces: x.contact_faces,
        convex_regions: x.regions,
        degenerate_dropped: x.degenerate,
        fixed_blocks: n_fixed,
        free_blocks: x.solids.len() - n_fixed,
        joint_set_planes: x.planes_per_set.to_vec(),
        largest_block: BlockVolume {
            id: id(imax),
            volume: s.volumes[imax],
        },
        pairs: x.pairs.len(),
        pairs_by_joint: pairs_by_joint(x.scene, x.pairs),
        persistence: persistence(x),
        rock_volume: clamped_area(x.profile, lo.z, hi.z) * (hi.y - lo.y),
        single_planes: x.slope.planes.len(),
        slivers: SliverReport {
            dropped: x.slivers.dropped,
            dropped_volume: x.slivers.dropped_volume,
            max_aspect_ratio: x.slivers.max_aspect,
            merged: x.slivers.merged,
            min_block_volume: x.slivers.min_volume,
        },
        smallest_block: BlockVolume {
            id: id(imin),
            volume: s.volumes[imin],
        },
        smallest_edge: BlockEdge {
            id: id(iedge),
            length: s.edges[iedge],
        },
        thinnest_block: BlockThickness {
            id: id(ithin),
            thickness: s.thickness[ithin],
        },
        volume: VolumeRange {
            max: s.volumes[imax],
            mean: total / s.volumes.len() as f64,
            min: s.volumes[imin],
        },
        worst_aspect_ratio: BlockAspect {
            aspect_ratio: s.aspects[iasp],
            id: id(iasp),
        },
    }
}

/// Index of the smallest value (the first of equals).
fn argmin(v: &[f64]) -> usize {
    (0..v.len())
        .min_by(|&i, &j| v[i].total_cmp(&v[j]))
        .unwrap_or(0)
}

/// Index of the largest value (the first of equals).
fn argmax(v: &[f64]) -> usize {
    (0..v.len())
        .max_by(|&i, &j| v[i].total_cmp(&v[j]).then(j.cmp(&i)))
        .unwrap_or(0)
}

/// Realised persistence of every joint set.
fn persistence(x: &Inputs<'_>) -> Vec<SetPersistence> {
    let ratio = |a: f64, b: f64| (b > 0.0).then(|| a / b);
    x.slope
        .joint_sets
        .iter()
        .zip(x.set_faces)
        .enumerate()
        .map(|(si, (set, st))| SetPersistence {
            faces: st.faces,
            joint: set.joint.clone(),
            joint_faces: st.joint_faces,
            persistence: set.persistence,
            planes: x.planes_per_set[si],
            realised: ratio(st.joint_faces as f64, st.faces as f64),
            realised_by_area: ratio(st.joint_area, st.area),
            set: si,
        })
        .collect()
}

/// A warning when the thinnest free block is much thinner than the median one: the time step
/// is set by the free blocks (fixed ones never move), about as sqrt(thickness).
fn thin_block_warning(x: &Inputs<'_>, thickness: &[f64]) -> Option<String> {
    let free_t: Vec<(usize, f64)> = (0..x.solids.len())
        .filter(|&i| !x.fixed[i])
        .map(|i| (i, thickness[i]))
        .collect();
    let &(thin, t_min) = free_t.iter().min_by(|a, b| a.1.total_cmp(&b.1))?;
    let mut sorted: Vec<f64> = free_t.iter().map(|x| x.1).collect();
    sorted.sort_by(f64::total_cmp);
    let median_t = sorted[sorted.len() / 2];
    let dt_ratio = (t_min / median_t).sqrt();
    (dt_ratio < 0.3).then(|| {
        format!(
            "slope: free block {} near {} is {:.3e} m thick against a median of {:.3e} m; the \
             automatic time step (set by the thinnest free block, about sqrt(thickness)) will be \
             about {:.2} of that of a typical block",
            x.ids[thin],
            fmt_point(x.solids[thin].mass_properties().centroid),
            t_min,
            median_t,
            dt_ratio
        )
    })
}
