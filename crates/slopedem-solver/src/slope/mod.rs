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
//! 5. Contacts are found once ([`find_contacts`], every block free) and each gets the joint of
//!    its plane: a single plane's joint; a set's joint, or with persistence p < 1 that joint
//!    with probability p and `intact` otherwise (ChaCha8 seeded by `seed`, one stream per set,
//!    drawn in contact order); `intact` for construction cuts. Set-up gets the same faces
//!    seen from the fixed blocks ([`crate::contact::orient_to_fixed`]) and the joint of each
//!    block pair.
//!
//! The result is an [`Assembly`] ([`generate`]): the blocks as solids, with no scene-document
//! round trip and no second validation.
//!
//! Two convex blocks touch on one plane only, so one joint per block pair is exact; should a
//! pair ever carry two contact faces of different joints, the first (in contact order) wins
//! and a warning says so.

mod check;
mod cut;
mod joints;
mod profile;
mod report;
mod sliver;
#[cfg(test)]
mod tests;

pub(crate) use check::check as check_slope;
pub use profile::{dip_normal, profile_segments, ProfileSegment};
pub use report::{
    BlockAspect, BlockEdge, BlockThickness, BlockVolume, GeneratedReport, SetPersistence,
    SliverReport, VolumeRange,
};

use crate::assembly::{Assembly, JointTable};
use crate::contact::{find_contacts, orient_to_fixed, ContactFace};
use crate::geometry::{ConvexPolyhedron, Vec3};
use crate::scene::{Scene, SceneError, SlopeSpec};
use cut::{Cutting, Piece, Tag};
use profile::fmt_point;
use rayon::prelude::*;

/// Default `max_aspect_ratio`.
pub const DEFAULT_MAX_ASPECT_RATIO: f64 = 100.0;
/// Default `max_blocks`.
pub const DEFAULT_MAX_BLOCKS: usize = 1_000_000;

/// Which plane of the slope form a contact face lies on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaceSource {
    /// A plane of `slope.joint_sets[i]`.
    Set(usize),
    /// `slope.planes[i]`.
    Plane(usize),
    /// A construction cut (convex decomposition of the profile).
    Construction,
    /// A contact face between explicit blocks (`blocks`, not the slope form).
    Contact,
}

impl FaceSource {
    /// The JSON path of the plane's definition: `joint_sets[0]`, `planes[1]` or `intact`.
    pub fn label(self) -> String {
        match self {
            FaceSource::Set(i) => format!("joint_sets[{i}]"),
            FaceSource::Plane(i) => format!("planes[{i}]"),
            FaceSource::Construction => "intact".to_string(),
            FaceSource::Contact => "contact".to_string(),
        }
    }

    fn of(tag: Tag) -> FaceSource {
        match tag {
            Tag::Set(si, _) => FaceSource::Set(si as usize),
            Tag::Plane(i) => FaceSource::Plane(i as usize),
            _ => FaceSource::Construction,
        }
    }
}

/// What the slope form adds to an [`Assembly`]: its report and its joint faces as the
/// generator saw them (for the kinematic check, [`crate::analysis::kinematics`]).
#[derive(Debug, Clone)]
pub struct SlopeAssembly {
    /// `diagnostics.generated`.
    pub generated: GeneratedReport,
    /// Every contact face between generated blocks (fixed pairs included), in the order of a
    /// search with every block free (a is the lower index).
    pub faces: Vec<JointFace>,
}

/// A contact face of the generated blocks with its plane and its drawn joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointFace {
    /// Lower block index.
    pub a: usize,
    /// Higher block index.
    pub b: usize,
    /// Unit normal, from a into b.
    pub normal: Vec3,
    /// Area, m².
    pub area: f64,
    /// Water force ∫u dA on the face (`loads.water`; 0 when dry or drained), N.
    pub water: f64,
    /// Joint of the face (after the persistence draw), an index into the scene's joints in
    /// name order.
    pub joint: u32,
    /// Plane of origin.
    pub source: FaceSource,
}

/// The generated blocks with everything the tests and the report need.
struct Generated {
    solids: Vec<ConvexPolyhedron>,
    tags: Vec<Vec<Tag>>,
    fixed: Vec<bool>,
    ids: Vec<String>,
    /// Every contact face, every block free.
    contacts: Vec<ContactFace>,
    /// Joint index per contact.
    joints: Vec<u32>,
    /// Joint index per block pair that is not two fixed blocks.
    pairs: Vec<((usize, usize), u32)>,
    generated: GeneratedReport,
    warnings: Vec<String>,
}

/// Cuts `scene.slope` into blocks: polyhedra with ids `s0`, `s1`, ... and fixed flags per
/// `slope.fixed`; the contact faces once, each with the joint of its block pair (the scene's
/// `contacts.pairs` naming generated ids override them); `diagnostics.generated` (counts,
/// volume range, worst aspect ratio, smallest edge, slivers, realised persistence per set);
/// and warnings (slivers merged or dropped, blocks tiny enough to shrink the time step).
///
/// Errors name the offending field (`slope.surface[2]`, `slope.joint_sets[0].spacing`...):
/// no slope, bad values, unknown joint or material names, no rock under the profile, or more
/// blocks than `slope.max_blocks`.
pub fn generate(scene: &Scene) -> Result<Assembly, SceneError> {
    let g = cut_blocks(scene)?;
    let slope = scene.slope.as_ref().expect("checked by cut_blocks");
    let water = crate::loads::JointWater::of(scene);
    let faces = g
        .contacts
        .iter()
        .zip(&g.joints)
        .map(|(c, &joint)| JointFace {
            a: c.a,
            b: c.b,
            normal: c.normal,
            area: c.area,
            water: water
                .as_ref()
                .map_or(0.0, |w| w.force_on(joint, &c.polygon)),
            joint,
            source: FaceSource::of(joints::governing_tag(
                g.tags[c.a][c.face_a],
                g.tags[c.b][c.face_b],
            )),
        })
        .collect();
    let table = JointTable::new(scene, &g.ids, &scene.contacts.pairs, &g.pairs)?;
    let contacts = orient_to_fixed(
        &g.solids,
        &g.contacts,
        &g.fixed,
        scene.contacts.tolerance,
        scene.contacts.max_gap,
    );
    drop(g.contacts);
    let joints = contacts.iter().map(|c| table.of(c.a, c.b)).collect();
    let density = scene.materials[&slope.material].density;
    Ok(Assembly {
        density: vec![density; g.solids.len()],
        polyhedra: g.solids,
        ids: g.ids,
        fixed: g.fixed,
        motion: Default::default(),
        contacts,
        joints,
        slope: Some(SlopeAssembly {
            generated: g.generated,
            faces,
        }),
        warnings: g.warnings,
        deformable: Default::default(),
    })
}

/// Steps 1 to 5 of the module doc.
fn cut_blocks(scene: &Scene) -> Result<Generated, SceneError> {
    let slope = scene
        .slope
        .as_ref()
        .ok_or_else(|| SceneError::invalid("slope", "the scene has no slope"))?;
    check::check(scene, slope)?;
    let c = Cutting::new(slope);
    let mut warnings = Vec::new();
    let profile = profile::clip_profile(&slope.surface, c.lo.x, c.hi.x);
    let pieces = profile::regions(&profile, &c)?;
    let regions = pieces.len();
    let (pieces, planes_per_set) = cut::by_joint_sets(pieces, slope, &c)?;
    let pieces = cut::by_planes(pieces, slope, &c)?;
    let tolerance = scene.contacts.tolerance;
    let (pieces, slivers) = sliver::remove(pieces, slope, tolerance, &c, &mut warnings);
    let (solids, tags, degenerate) = to_world(&pieces, &c, &mut warnings)?;
    drop(pieces);
    let fixed = fixed_flags(&tags, slope, profile::back_ends(&profile, &c));
    let ids: Vec<String> = (0..solids.len()).map(|i| format!("s{i}")).collect();
    let contacts = find_contacts(
        &solids,
        &vec![false; solids.len()],
        tolerance,
        scene.contacts.max_gap,
    );
    let (joints, set_faces) = joints::draw(&contacts, &tags, scene, slope, &mut warnings);
    let pairs = joints::pairs(&contacts, &fixed, &joints, &mut warnings);
    let inputs = report::Inputs {
        scene,
        slope,
        solids: &solids,
        fixed: &fixed,
        ids: &ids,
        profile: &profile,
        cutting: &c,
        regions,
        planes_per_set: &planes_per_set,
        slivers: &slivers,
        degenerate,
        contact_faces: contacts.len(),
        pairs: &pairs,
        set_faces: &set_faces,
    };
    let generated = report::generated(&inputs, &mut warnings);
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

/// The pieces in world coordinates, validated as explicit polyhedron blocks are; a
/// degenerate one is dropped with a warning. Also the number dropped.
#[allow(clippy::type_complexity)]
fn to_world(
    pieces: &[Piece],
    c: &Cutting,
    warnings: &mut Vec<String>,
) -> Result<(Vec<ConvexPolyhedron>, Vec<Vec<Tag>>, usize), SceneError> {
    let checked: Vec<Result<(ConvexPolyhedron, Vec<Tag>), String>> = pieces
        .par_iter()
        .map(|p| {
            let vertices: Vec<Vec3> = p
                .solid
                .vertices
                .iter()
                .map(|v| c.frame.to_world(*v))
                .collect();
            let faces = p.solid.faces.iter().map(|f| f.vertices.to_vec()).collect();
            ConvexPolyhedron::new(vertices, faces)
                .map(|s| (s, p.tags.clone()))
                .map_err(|e| {
                    format!(
                        "{e} (block near {})",
                        fmt_point(c.frame.to_world(p.solid.mass_properties().centroid))
                    )
                })
        })
        .collect();
    let mut solids = Vec::with_capacity(checked.len());
    let mut tags = Vec::with_capacity(checked.len());
    let mut invalid = Vec::new();
    for r in checked {
        match r {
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
    Ok((solids, tags, invalid.len()))
}

/// Step 4: blocks with a face on a fixed boundary (`back`: the x ends under the higher
/// ground, `(x = min, x = max)`) are fixed.
fn fixed_flags(tags: &[Vec<Tag>], slope: &SlopeSpec, back: (bool, bool)) -> Vec<bool> {
    let (back_min, back_max) = back;
    tags.iter()
        .map(|t| {
            t.iter().any(|&tag| match tag {
                Tag::Bottom => slope.fixed.bottom,
                Tag::XMin => slope.fixed.back && back_min,
                Tag::XMax => slope.fixed.back && back_max,
                Tag::YMin | Tag::YMax => slope.fixed.sides,
                _ => false,
            })
        })
        .collect()
}
