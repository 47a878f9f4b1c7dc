//! The assembly: the blocks of a scene as solids, their contact faces found once and the joint
//! of every contact face. Both forms of scene become one ([`assemble`]): explicit blocks
//! ([`from_blocks`]) and the slope form ([`crate::slope::generate`]). Set-up
//! ([`crate::dynamics::build_model`]) and the kinematic check
//! ([`crate::analysis::kinematics`]) both read it, so a run cuts and searches once.

use crate::contact::{find_contacts, ContactFace};
use crate::deformable::DeformableBox;
use crate::geometry::ConvexPolyhedron;
use crate::scene::{block_polyhedron, box_rotation, BlockSpec, PairSpec, Scene, SceneError};
use crate::slope::SlopeAssembly;
use rayon::prelude::*;
use std::borrow::Cow;
use std::collections::HashMap;

/// Initial motion of a block: velocity (m/s) and angular velocity (rad/s, world frame).
pub type Motion = ([f64; 3], [f64; 3]);

/// The blocks of a scene and their contact faces, ready for set-up. Block `i` is the scene's
/// block `i` (or the slope form's generated block `s{i}`).
#[derive(Debug, Clone, Default)]
pub struct Assembly {
    /// Block solids, world coordinates, m.
    pub polyhedra: Vec<ConvexPolyhedron>,
    /// Block ids.
    pub ids: Vec<String>,
    /// Whether each block is fixed.
    pub fixed: Vec<bool>,
    /// Density of each block's material, kg/m³.
    pub density: Vec<f64>,
    /// Initial motion of the blocks that have one, by block index.
    pub motion: HashMap<usize, Motion>,
    /// Contact faces, as [`find_contacts`] returns them with the fixed flags (no pair of two
    /// fixed blocks).
    pub contacts: Vec<ContactFace>,
    /// Joint of each contact face: an index into the scene's joints in name order.
    pub joints: Vec<u32>,
    /// What the slope form generated, when the scene used it.
    pub slope: Option<SlopeAssembly>,
    /// Warnings found while assembling (slope generation).
    pub warnings: Vec<String>,
    /// The deformable blocks (`blocks[].deformable`), by block index.
    pub deformable: HashMap<usize, DeformableBox>,
}

/// Assembles a validated scene: its explicit blocks, or the blocks its slope form cuts. The
/// block list is taken out of `scene` (which keeps everything else) and released as soon as
/// the polyhedra are built, so that it is not resident through contact detection and the run.
pub fn assemble(scene: &mut Scene) -> Result<Assembly, SceneError> {
    match (scene.blocks.take(), &scene.slope) {
        (Some(b), _) => from_blocks(scene, Cow::Owned(b)),
        (None, Some(_)) => crate::slope::generate(scene),
        (None, None) => Err(SceneError::invalid(
            "blocks",
            "missing: give blocks or slope",
        )),
    }
}

/// The assembly of an explicit block list (the scene's own): polyhedra, then the contact
/// faces, then each face's joint (`contacts.pairs`, else `contacts.joint`). An owned list is
/// released once the polyhedra are built (only the ids are kept).
pub fn from_blocks(scene: &Scene, specs: Cow<'_, [BlockSpec]>) -> Result<Assembly, SceneError> {
    crate::memory::memtrace("set-up start");
    let polyhedra: Vec<ConvexPolyhedron> = specs
        .par_iter()
        .enumerate()
        .map(|(i, b)| {
            // Stopped early on request: the run ends before anything reads the assembly.
            if i % 256 == 0 && crate::interrupt::requested() {
                return Err(SceneError::invalid("blocks", "set-up interrupted"));
            }
            block_polyhedron(&format!("blocks[{i}]"), b)
        })
        .collect::<Result<_, _>>()?;
    let fixed: Vec<bool> = specs.iter().map(|b| b.fixed).collect();
    let density: Vec<f64> = specs
        .iter()
        .map(|b| scene.materials[&b.material].density)
        .collect();
    let motion = initial_motion(&specs);
    let deformable = deformable_boxes(&specs)?;
    let ids = block_ids(specs);
    crate::memory::memtrace("polyhedra built");
    let contacts = find_contacts(
        &polyhedra,
        &fixed,
        scene.contacts.tolerance,
        scene.contacts.max_gap,
    );
    crate::memory::memtrace("contact faces found");
    let joints = JointTable::new(scene, &ids, &scene.contacts.pairs, &[])?;
    let joints = contacts.iter().map(|c| joints.of(c.a, c.b)).collect();
    Ok(Assembly {
        polyhedra,
        ids,
        fixed,
        density,
        motion,
        contacts,
        joints,
        slope: None,
        warnings: Vec::new(),
        deformable,
    })
}

/// The deformable blocks of a block list, by block index.
fn deformable_boxes(specs: &[BlockSpec]) -> Result<HashMap<usize, DeformableBox>, SceneError> {
    let mut out = HashMap::new();
    for (i, b) in specs.iter().enumerate() {
        let (Some(spec), Some(bx)) = (b.deformable, &b.box_) else {
            continue;
        };
        let q = box_rotation(&format!("blocks[{i}].box"), bx)?;
        let q = q.quaternion();
        out.insert(
            i,
            DeformableBox {
                size: bx.size,
                rotation: [q.w, q.i, q.j, q.k],
                spec,
            },
        );
    }
    Ok(out)
}

/// Initial motion of the few blocks that have one, by block index.
fn initial_motion(specs: &[BlockSpec]) -> HashMap<usize, Motion> {
    specs
        .iter()
        .enumerate()
        .filter(|(_, b)| b.velocity.is_some() || b.angular_velocity.is_some())
        .map(|(i, b)| {
            let v = b.velocity.unwrap_or([0.0; 3]);
            (i, (v, b.angular_velocity.unwrap_or([0.0; 3])))
        })
        .collect()
}

/// The ids of a block list; an owned list is released on the way.
fn block_ids(specs: Cow<'_, [BlockSpec]>) -> Vec<String> {
    match specs {
        Cow::Borrowed(s) => s.iter().map(|b| b.id.clone()).collect(),
        Cow::Owned(v) => {
            let mut ids: Vec<String> = v.into_iter().map(|b| b.id).collect();
            ids.shrink_to_fit();
            release_freed_memory();
            ids
        }
    }
}

/// The joint of a block pair: a named pair's joint, else the default.
pub(crate) struct JointTable {
    default: u32,
    pairs: HashMap<(usize, usize), u32>,
}

impl JointTable {
    /// The table of `pairs` (block ids, scene's `contacts.pairs` paths) over `generated`
    /// pairs (block indices, joint indices; the scene's pairs override them).
    pub(crate) fn new(
        scene: &Scene,
        ids: &[String],
        pairs: &[PairSpec],
        generated: &[((usize, usize), u32)],
    ) -> Result<JointTable, SceneError> {
        let index = joint_index(scene);
        let mut table: HashMap<(usize, usize), u32> = generated.iter().copied().collect();
        if !pairs.is_empty() {
            let id_index: HashMap<&str, usize> = ids
                .iter()
                .enumerate()
                .map(|(i, id)| (id.as_str(), i))
                .collect();
            for (k, p) in pairs.iter().enumerate() {
                let (Some(&a), Some(&b)) = (id_index.get(p.a.as_str()), id_index.get(p.b.as_str()))
                else {
                    return Err(SceneError::invalid(
                        format!("contacts.pairs[{}]", k + generated.len()),
                        "names a block that does not exist",
                    ));
                };
                table.insert((a.min(b), a.max(b)), index[p.joint.as_str()]);
            }
        }
        Ok(JointTable {
            default: index[scene.contacts.joint.as_str()],
            pairs: table,
        })
    }

    /// Joint index of the contact between blocks `a` and `b`.
    pub(crate) fn of(&self, a: usize, b: usize) -> u32 {
        *self
            .pairs
            .get(&(a.min(b), a.max(b)))
            .unwrap_or(&self.default)
    }
}

/// Index of every joint name in the scene's joints (name order).
pub(crate) fn joint_index(scene: &Scene) -> HashMap<&str, u32> {
    scene
        .joints
        .keys()
        .enumerate()
        .map(|(i, s)| (s.as_str(), i as u32))
        .collect()
}

/// Hands the heap pages freed with a large list of small allocations back to the operating
/// system (glibc keeps freed small chunks resident otherwise; other allocators need nothing),
/// so that set-up's peak memory is what it holds, not plus that garbage.
pub(crate) fn release_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only returns free pages of the allocator's own heap.
    unsafe {
        libc::malloc_trim(0);
    }
}
