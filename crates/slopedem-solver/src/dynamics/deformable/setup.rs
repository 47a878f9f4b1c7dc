//! Set-up of deformable blocks: their 25 point bodies, the point-to-point and point-to-block
//! contacts of their faces, and the springs of those contacts (the joint's, or with
//! indentation the rock layer between the indented LPs, seed Fig. 7).

use super::{DeformableBlock, Deformables};
use crate::assembly::Motion;
use crate::contact::overlap::overlap_area;
use crate::contact::ContactFace;
use crate::deformable::{face_axis, face_point, lp_index, BoxPoints, DeformableBox};
use crate::dynamics::model::BlockState;
use crate::dynamics::v3::{add, cross, dot, mat_t_vec, mat_vec, q_to_mat, scale, sub};
use crate::geometry::Vec3;
use crate::joint::JointLaw;
use crate::scene::SceneError;

impl Deformables {
    /// The index (into `blocks`) of the deformable block whose points include model index
    /// `i`, if any.
    pub fn owner_of(&self, i: usize) -> Option<usize> {
        let k = self
            .blocks
            .partition_point(|b| b.first as usize <= i)
            .checked_sub(1)?;
        self.blocks[k].range().contains(&i).then_some(k)
    }
}

impl DeformableBlock {
    /// The block's own stiffness against its centroid's translation, world frame, N/m: half
    /// the block in compression on each axis, 2·E·A_a/L_a (what the centroid sees of the
    /// rock when its face is held).
    pub(crate) fn body_stiffness(&self) -> nalgebra::Matrix3<f64> {
        let e = self.spec.spec.young;
        let d =
            nalgebra::Vector3::from_fn(|a, _| 2.0 * e * self.points.area[a] / self.spec.size[a]);
        let r = nalgebra::Matrix3::from_row_slice(&self.rest);
        r * nalgebra::Matrix3::from_diagonal(&d) * r.transpose()
    }
}

/// Two springs in series, K_a·(K_a + K_b)⁻¹·K_b (symmetrised; K_a may be singular), N/m.
pub(crate) fn in_series(
    ka: &nalgebra::Matrix3<f64>,
    kb: &nalgebra::Matrix3<f64>,
) -> nalgebra::Matrix3<f64> {
    match (ka + kb).try_inverse() {
        Some(inv) => {
            let k = ka * inv * kb;
            (k + k.transpose()) * 0.5
        }
        None => nalgebra::Matrix3::zeros(),
    }
}

/// The deformable block of scene block `scene` (model index of its centroid point `first`),
/// whose box is centred at `centre`.
pub(crate) fn deformable_block(
    scene: usize,
    first: usize,
    spec: &DeformableBox,
    density: f64,
    centre: [f64; 3],
) -> DeformableBlock {
    let points = BoxPoints::new(spec.size, density, &spec.spec);
    DeformableBlock {
        first: first as u32,
        centre,
        scene: scene as u32,
        row_bounds: points.row_bounds(),
        points,
        spec: *spec,
        rest: q_to_mat(spec.rotation),
        quat: spec.rotation,
    }
}

/// Appends point `k` of `blk` to `blocks` as a free body that translates only: its mass, no
/// inertia of its own (it never turns), its rest position and the block's initial motion at
/// that point.
pub(crate) fn push_point(blocks: &mut BlockState, blk: &DeformableBlock, k: usize, motion: Motion) {
    let m = blk.points.mass[k];
    let r = mat_vec(&blk.rest, blk.points.rest[k]);
    let x = add(blk.centre, r);
    blocks.mass.push(m);
    blocks.inv_mass.push(1.0 / m);
    blocks.inertia.push([f64::INFINITY; 3]);
    blocks.inv_inertia.push([0.0; 3]);
    blocks.rotor_ref.push(0);
    blocks.pos.push(x);
    blocks.pos0.push(x);
    blocks.quat.push([1.0, 0.0, 0.0, 0.0]);
    blocks.quat0.push([1.0, 0.0, 0.0, 0.0]);
    blocks
        .turn
        .push([1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
    let (v0, w0) = motion;
    blocks.vel.push(add(v0, cross(w0, r)));
    blocks.omega.push([0.0; 3]);
    blocks.ang_mom.push([0.0; 3]);
}

/// One lumped point of a deformable face as a contact of its own.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PointContact {
    /// Model index of the reference body (a rigid block, or the LP of the face's first block).
    pub a: usize,
    /// Model index of the other body (an LP).
    pub b: usize,
    /// Normal out of a, set-up frame.
    pub normal: [f64; 3],
    /// The LP's material point on a, from a's position, m.
    pub arm: [f64; 3],
    /// Offset to b's material point (see `Contacts::arm_b`), m.
    pub arm_b: [f64; 3],
    /// Area the LP stands for: its face quadrant inside the contact face, m².
    pub area: f64,
    /// Normal and shear stiffness per unit area, Pa/m.
    pub kn: f64,
    /// See `kn`.
    pub ks: f64,
    /// π1 = E/(L·Kn) of the deformable block the LP belongs to.
    pub pi1: f64,
}

/// A deformable side of a contact face: the block and the box face (0..6) it touches with.
type Side<'a> = (&'a DeformableBlock, usize);

/// The point contacts of contact face `f` between scene blocks of model indices `(ma, mb)`
/// (for a deformable block, its centroid point), `sides` the deformable ones. `tolerance`:
/// `contacts.tolerance`, m. Errors name the block whose face cannot be joined.
#[allow(clippy::too_many_arguments)]
pub(crate) fn point_contacts(
    f: &ContactFace,
    sides: [Option<&DeformableBlock>; 2],
    (ma, mb): (usize, usize),
    law: &JointLaw,
    tolerance: f64,
    pos: &[[f64; 3]],
    ids: &[String],
) -> Result<Vec<PointContact>, SceneError> {
    let lead = if sides[0].is_some() { 0 } else { 1 };
    let d = sides[lead].expect("a point contact has a deformable side");
    let n_out = if lead == 0 { f.normal } else { -f.normal };
    let face = box_face(d, n_out, ids)?;
    let other = match sides[1 - lead] {
        Some(d2) => Some((d2, box_face(d2, -n_out, ids)?)),
        None => None,
    };
    let gap = if f.gap > tolerance { f.gap } else { 0.0 };
    let (kn, ks) = layer_springs(law, (d, face), other);
    let pi1 = d.spec.spec.young / (d.spec.size[face_axis(face).0] * kn);
    let mut out = Vec::with_capacity(4);
    for k in 0..4 {
        let area = overlap_area(&f.polygon, &quadrant(d, face, k), n_out);
        if area <= 1e-9 * quadrant_area(d, face) {
            continue;
        }
        let p_face = world_point(d, face_point(d.spec.size, face, k));
        let pt = d.first as usize + lp_index(face, k);
        let n = [n_out.x, n_out.y, n_out.z];
        // (a, b, the normal out of a, the LP's material point on a's face).
        let (a, b, normal, on_a) = match other {
            None => {
                // a: the rigid block, whose face point lies `gap` from the LP's face point.
                let rigid = if lead == 0 { mb } else { ma };
                let nr = scale(n, -1.0);
                (rigid, pt, nr, sub(p_face, scale(nr, gap)))
            }
            Some((d2, face2)) => {
                let pt2 = opposite_lp(d, p_face, n_out, (d2, face2), ids)?;
                (pt, pt2, n, p_face)
            }
        };
        let c = PointContact {
            a,
            b,
            normal,
            arm: sub(on_a, pos[a]),
            arm_b: add(sub(pos[a], pos[b]), scale(normal, gap)),
            area,
            kn,
            ks,
            pi1,
        };
        out.push(c);
    }
    Ok(out)
}

/// The joint's springs, or with indentation on a deformable side the rock layers between the
/// indented LPs and the face: η·L/2 of rock on each such side, in series, so that two blocks
/// of one rock give K_n = E/(η·L) and K_s = G/(η·L) (seed Fig. 7), Pa/m.
fn layer_springs(law: &JointLaw, lead: Side, other: Option<Side>) -> (f64, f64) {
    let (mut cn, mut cs) = (0.0, 0.0);
    for (d, face) in std::iter::once(lead).chain(other) {
        let eta = d.spec.spec.indent;
        if eta > 0.0 {
            let l = d.spec.size[face_axis(face).0];
            cn += 0.5 * eta * l / d.spec.spec.young;
            cs += 0.5 * eta * l / d.points.mu;
        }
    }
    if cn > 0.0 {
        (1.0 / cn, 1.0 / cs)
    } else {
        (law.kn, law.ks)
    }
}

/// The face (0..6) of `d` whose outward normal is `n` (world).
fn box_face(d: &DeformableBlock, n: Vec3, ids: &[String]) -> Result<usize, SceneError> {
    let nb = mat_t_vec(&d.rest, [n.x, n.y, n.z]);
    let a = (0..3)
        .max_by(|&i, &j| nb[i].abs().total_cmp(&nb[j].abs()))
        .expect("three axes");
    if nb[a].abs() < 1.0 - 1e-6 {
        return Err(SceneError::invalid(
            format!("blocks[{}].deformable", d.scene),
            format!(
                "block \"{}\" touches another block off its box faces",
                ids[d.scene as usize]
            ),
        ));
    }
    Ok(2 * a + usize::from(nb[a] < 0.0))
}

/// The LP of `other` opposite `d`'s face point `p` (world): the one at the same place in the
/// contact plane.
fn opposite_lp(
    d: &DeformableBlock,
    p: [f64; 3],
    n: Vec3,
    (d2, face2): Side,
    ids: &[String],
) -> Result<usize, SceneError> {
    let n = [n.x, n.y, n.z];
    let tol = 1e-6
        * d.spec
            .size
            .iter()
            .chain(&d2.spec.size)
            .fold(0.0f64, |a, &b| a.max(b));
    for k in 0..4 {
        let v = sub(world_point(d2, face_point(d2.spec.size, face2, k)), p);
        let t = sub(v, scale(n, dot(v, n)));
        if dot(t, t).sqrt() <= tol {
            return Ok(d2.first as usize + lp_index(face2, k));
        }
    }
    Err(SceneError::invalid(
        format!("blocks[{}].deformable", d.scene),
        format!(
            "block \"{}\" touches deformable block \"{}\" on a face whose lumped points are not opposite its own: deformable blocks in contact must share whole faces (contract 1.1 §7)",
            ids[d.scene as usize], ids[d2.scene as usize]
        ),
    ))
}

/// World position of box-frame point `x` of `d` at set-up.
fn world_point(d: &DeformableBlock, x: [f64; 3]) -> [f64; 3] {
    add(centre(d), mat_vec(&d.rest, x))
}

/// The box centre at set-up.
fn centre(d: &DeformableBlock) -> [f64; 3] {
    d.centre
}

/// The quadrant of face `face` that LP `k` stands for (face centre to corner), world frame.
fn quadrant(d: &DeformableBlock, face: usize, k: usize) -> Vec<Vec3> {
    let (a, side) = face_axis(face);
    let (t, u) = ((a + 1) % 3, (a + 2) % 3);
    let lp = face_point(d.spec.size, face, k);
    let (st, su) = (lp[t].signum(), lp[u].signum());
    let (ht, hu) = (0.5 * d.spec.size[t], 0.5 * d.spec.size[u]);
    [
        (0.0, 0.0),
        (st * ht, 0.0),
        (st * ht, su * hu),
        (0.0, su * hu),
    ]
    .iter()
    .map(|&(x, y)| {
        let mut p = [0.0; 3];
        p[a] = side * 0.5 * d.spec.size[a];
        p[t] = x;
        p[u] = y;
        Vec3::from(world_point(d, p))
    })
    .collect()
}

/// Area of one face quadrant of `face`, m².
fn quadrant_area(d: &DeformableBlock, face: usize) -> f64 {
    0.25 * d.points.area[face_axis(face).0]
}
