//! Step 5: the joint of every contact face of the generated blocks (its plane's, with
//! persistence drawn per set) and of every block pair.

use super::cut::Tag;
use crate::contact::ContactFace;
use crate::scene::{Scene, SlopeSpec};
use rand::{Rng, SeedableRng};
use std::collections::{BTreeMap, HashMap};

/// Per joint set: faces on its planes, those drawn as joints, and their areas (m²).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct SetFaces {
    /// Contact faces on the set's planes.
    pub(super) faces: u64,
    /// Of those, faces that are joints (the rest are `intact`).
    pub(super) joint_faces: u64,
    /// Area of the faces, m².
    pub(super) area: f64,
    /// Area of the joint faces, m².
    pub(super) joint_area: f64,
}

/// The joint of every contact face (an index into the scene's joints in name order): a single
/// plane's joint; a set's joint, or with persistence p < 1 that joint with probability p and
/// `intact` otherwise (ChaCha8 seeded by `seed`, one stream per set, drawn in contact order);
/// `intact` for construction cuts. Also the faces per set, and a warning where faces of
/// different origin meet.
pub(super) fn draw(
    contacts: &[ContactFace],
    tags: &[Vec<Tag>],
    scene: &Scene,
    slope: &SlopeSpec,
    warnings: &mut Vec<String>,
) -> (Vec<u32>, Vec<SetFaces>) {
    let index = crate::assembly::joint_index(scene);
    let intact = index[slope.intact.as_str()];
    let mut rngs: Vec<rand_chacha::ChaCha8Rng> = (0..slope.joint_sets.len())
        .map(|si| {
            let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(slope.seed);
            r.set_stream(si as u64);
            r
        })
        .collect();
    let mut stats = vec![SetFaces::default(); slope.joint_sets.len()];
    let mut mismatched = 0usize;
    let mut joints = Vec::with_capacity(contacts.len());
    for c in contacts {
        let (ta, tb) = (tags[c.a][c.face_a], tags[c.b][c.face_b]);
        if ta != tb {
            mismatched += 1;
        }
        let joint = match governing_tag(ta, tb) {
            Tag::Plane(i) => index[slope.planes[i as usize].joint.as_str()],
            Tag::Set(si, _) => {
                let set = &slope.joint_sets[si as usize];
                let is_joint =
                    set.persistence >= 1.0 || rngs[si as usize].random::<f64>() < set.persistence;
                let st = &mut stats[si as usize];
                st.faces += 1;
                st.area += c.area;
                if is_joint {
                    st.joint_faces += 1;
                    st.joint_area += c.area;
                    index[set.joint.as_str()]
                } else {
                    intact
                }
            }
            _ => intact,
        };
        joints.push(joint);
    }
    if mismatched > 0 {
        warnings.push(format!(
            "slope: {mismatched} contact face(s) join faces of different origin (coincident planes); the joint plane was used"
        ));
    }
    (joints, stats)
}

/// Which of the two faces' tags names a contact face: joints over construction cuts.
pub(super) fn governing_tag(ta: Tag, tb: Tag) -> Tag {
    if tb.priority() > ta.priority() {
        tb
    } else {
        ta
    }
}

/// The joint of every block pair that is not two fixed blocks, ((lower, higher) block index,
/// joint index), in contact order: that of the pair's first contact face, with a warning
/// where a pair's faces have different joints.
pub(super) fn pairs(
    contacts: &[ContactFace],
    fixed: &[bool],
    joints: &[u32],
    warnings: &mut Vec<String>,
) -> Vec<((usize, usize), u32)> {
    let mut pairs = Vec::new();
    let mut seen: HashMap<(usize, usize), usize> = HashMap::new();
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
        pairs.push((key, joints[k]));
    }
    if conflicts > 0 {
        warnings.push(format!(
            "slope: {conflicts} block pair(s) share contact faces of different joints; each pair uses the joint of its first face"
        ));
    }
    pairs
}

/// Pairs per joint name.
pub(super) fn pairs_by_joint(
    scene: &Scene,
    pairs: &[((usize, usize), u32)],
) -> BTreeMap<String, usize> {
    let names: Vec<&String> = scene.joints.keys().collect();
    let mut by_joint: BTreeMap<String, usize> = BTreeMap::new();
    for &(_, j) in pairs {
        *by_joint.entry(names[j as usize].clone()).or_insert(0) += 1;
    }
    by_joint
}
