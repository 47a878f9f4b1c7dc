//! Deformable blocks in the step loop (contract 1.1 §7; the 25-point system is
//! [`crate::deformable`]). Each of a deformable block's 25 points is a free body of the model
//! that translates only (no inertia of its own: `inv_inertia` 0, so it never turns), at 25
//! consecutive model indices, the centroid first. Contacts join points to points or to rigid
//! blocks like any other bodies, so the contact pass, the kick, the damping, the energies and
//! the stop rules see them unchanged. What is theirs:
//! - the internal pass, before the contact pass: each block's best-fit rotation R
//!   ([`crate::deformable::rotation`]), the internal spring forces in the frame R turns, and R
//!   written as every point's turn, so that the lumped points' arms and normals (inset LPs,
//!   seed Fig. 7) turn with the block;
//! - [`Internal`], the block term that adds those forces in the kick;
//! - the group flags: a block slides when any of its points does, and then all of them do.

use super::model::{BlockState, Model};
use super::par::SharedMut;
use super::terms::BlockTerm;
use super::v3::{
    add, cross, dot, mat_t_vec, mat_vec, q_conj, q_to_mat, q_to_rotation_vector, qmul, sub,
};
use crate::deformable::rotation::{deformation_gradient, polar_rotation};
use crate::deformable::{world_strain, BoxPoints, DeformableBox, POINTS};
use rayon::prelude::*;

pub(crate) mod setup;

/// The deformable blocks of a model (empty for a rigid scene).
#[derive(Debug, Clone, Default)]
pub struct Deformables {
    /// The blocks, in model order.
    pub blocks: Vec<DeformableBlock>,
    /// Internal force on every free body at the last pass, N, world frame (zero for rigid
    /// blocks); empty without deformable blocks.
    pub force: Vec<[f64; 3]>,
    /// Elastic energy in each block's internal springs at the last pass, J.
    pub energy: Vec<f64>,
}

/// One deformable block of the model.
#[derive(Debug, Clone)]
pub struct DeformableBlock {
    /// Model index of its centroid point; its LPs follow (point k at `first + k`).
    pub first: u32,
    /// Scene index of the block.
    pub scene: u32,
    /// The box centre at set-up, m.
    pub centre: [f64; 3],
    /// The 25-point system (box frame).
    pub points: BoxPoints,
    /// The box and its rock.
    pub spec: DeformableBox,
    /// Box frame → world at set-up, row-major.
    pub rest: [f64; 9],
    /// Best-fit orientation now, box frame → world (w, i, j, k).
    pub quat: [f64; 4],
    /// Gershgorin row bound of each point's internal springs, 1/s² (set-up).
    pub row_bounds: [f64; POINTS],
}

impl Deformables {
    /// Whether the model has deformable blocks.
    pub fn is_empty(&self) -> bool {
        self.blocks.is_empty()
    }

    /// The block of scene index `s`, if it is deformable.
    pub fn of_scene(&self, s: usize) -> Option<&DeformableBlock> {
        // Few blocks are deformable, and they are in scene order.
        let k = self
            .blocks
            .binary_search_by_key(&(s as u32), |b| b.scene)
            .ok()?;
        Some(&self.blocks[k])
    }

    /// Total elastic energy of the internal springs at the last pass, J.
    pub fn elastic_energy(&self) -> f64 {
        self.energy.iter().sum()
    }
}

impl DeformableBlock {
    /// Model index range of its points.
    pub fn range(&self) -> std::ops::Range<usize> {
        self.first as usize..self.first as usize + POINTS
    }

    /// Displacements of its points in the frame of rotation `r` (box → world), m.
    fn local_displacements(&self, pos: &[[f64; 3]], r: &[f64; 9]) -> [[f64; 3]; POINTS] {
        let x = &pos[self.range()];
        let mut u = [[0.0; 3]; POINTS];
        for i in 1..POINTS {
            u[i] = sub(mat_t_vec(r, sub(x[i], x[0])), self.points.rest[i]);
        }
        u
    }

    /// Its rotation since set-up, as a rotation vector (axis × angle, rad).
    pub fn rotation(&self) -> [f64; 3] {
        q_to_rotation_vector(qmul(self.quat, q_conj(self.spec.rotation)))
    }

    /// Its mean strain now, world frame, [exx, eyy, ezz, eyz, exz, exy].
    pub fn strain(&self, b: &BlockState) -> [f64; 6] {
        let r = q_to_mat(self.quat);
        let u = self.local_displacements(&b.pos, &r);
        world_strain(&r, &self.points.strain(&u))
    }

    /// The angular velocity of its points about the centroid point, ω = I⁻¹·Σ m·r × v (world
    /// frame, rad/s), for point velocities `vel(i)` (model index).
    pub fn spin(&self, b: &BlockState, vel: impl Fn(usize) -> [f64; 3]) -> [f64; 3] {
        let i0 = self.first as usize;
        let (x0, v0) = (b.pos[i0], vel(i0));
        let mut l = [0.0; 3];
        let mut inertia = nalgebra::Matrix3::<f64>::zeros();
        for i in self.range().skip(1) {
            let (r, v) = (sub(b.pos[i], x0), sub(vel(i), v0));
            let m = b.mass[i];
            l = add(l, cross(r, v).map(|c| c * m));
            let rv = nalgebra::Vector3::from(r);
            inertia +=
                (nalgebra::Matrix3::identity() * rv.norm_squared() - rv * rv.transpose()) * m;
        }
        let w = inertia
            .try_inverse()
            .map(|inv| inv * nalgebra::Vector3::from(l))
            .unwrap_or_default();
        [w.x, w.y, w.z]
    }
}

/// Internal forces of every deformable block at the current positions, and each point's
/// turn since set-up (with `ROT`; without rotation the blocks keep their set-up frame).
pub(crate) fn internal_pass<const ROT: bool>(m: &mut Model) {
    let d = &mut m.deformable;
    let (pos, turn) = (&m.blocks.pos, SharedMut::new(&mut m.blocks.turn));
    let force = SharedMut::new(&mut d.force);
    d.blocks
        .par_iter_mut()
        .zip(d.energy.par_iter_mut())
        .with_min_len(16)
        .for_each(|(blk, energy)| {
            let r = if ROT {
                let f = deformation_gradient(&blk.points, &pos[blk.range()]);
                blk.quat = polar_rotation(&f, blk.quat);
                q_to_mat(blk.quat)
            } else {
                blk.rest
            };
            let u = blk.local_displacements(pos, &r);
            let mut f = [[0.0; 3]; POINTS];
            *energy = blk.points.forces(&u, &mut f);
            let range = blk.range();
            // SAFETY: every block owns the disjoint model range of its own points.
            let (out, turns) = unsafe {
                (
                    force.range(range.start, range.end),
                    turn.range(range.start, range.end),
                )
            };
            for (o, fi) in out.iter_mut().zip(&f) {
                *o = mat_vec(&r, *fi);
            }
            if ROT {
                let t = mat_mul_t(&r, &blk.rest);
                turns.fill(t);
            }
        });
}

/// a·bᵀ of row-major 3×3 matrices.
fn mat_mul_t(a: &[f64; 9], b: &[f64; 9]) -> [f64; 9] {
    let mut c = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            c[3 * i + j] = dot(
                [a[3 * i], a[3 * i + 1], a[3 * i + 2]],
                [b[3 * j], b[3 * j + 1], b[3 * j + 2]],
            );
        }
    }
    c
}

/// A block slides when any of its points does (a point's flag comes from its contacts);
/// then all its points carry the flag, so the stop rule leaves the whole block out.
pub(crate) fn group_flags(m: &mut Model) {
    let s = &mut m.blocks.sliding;
    for blk in &m.deformable.blocks {
        let r = blk.range();
        let any = s[r.clone()].iter().any(|&x| x);
        s[r].fill(any);
    }
}

/// The internal springs' forces as a block term (zero on rigid blocks).
#[derive(Debug, Clone, Copy)]
pub struct Internal<'a>(pub &'a [[f64; 3]]);

impl BlockTerm for Internal<'_> {
    #[inline(always)]
    fn load(&self, i: usize, _mass: f64, force: &mut [f64; 3], _moment: &mut [f64; 3]) {
        *force = add(*force, self.0[i]);
    }
}
