//! The static loads of the step loop (contract 1.1 §2), laid out for it: water pressure per
//! wet contact, point loads and bolts on the blocks that hold them. The pseudo-static seismic
//! coefficient is a constant body acceleration and joins gravity's term ([`Model::body`]).
//!
//! - **Water** ([`Water`]): the pressure does not change while the contact topology is fixed,
//!   so set-up integrates it over each contact polygon (`crate::loads::Phreatic::resultant`):
//!   U = ∫u dA, N, and its first moment Q = ∫u·(p − x_a) dA, N·m, about a's centroid in the
//!   set-up frame. The water pass, after the contact pass, adds per wet contact n·U on b (it
//!   pushes the blocks apart, as the spring's compression does) and the moments
//!   −(R_a·Q)×n on a and (R_b·Q + U·d_b)×n on b (`water_forces`): the pressure turned with the
//!   face, for the cost of one contact and exactly the integral the limit-equilibrium check
//!   uses. The springs' Mohr–Coulomb limit is unchanged: it uses the spring's (effective)
//!   force.
//! - **Anchors** ([`Anchors`]): point loads (a fixed force at a material point) and bolts
//!   (an elastic–perfectly plastic bar between two material points, with an optional dowel).
//!   Their pass runs once per step, serially in a fixed order, and writes the force and
//!   moment of every touched free block into a buffer that [`Anchored`] adds in the block
//!   pass.
//!
//! Work: the water (per contact, [`Water::work`]) and the anchor pass ([`Loads::work`]) add
//! the power of their forces at the half-step velocities times Δt; the divergence guard
//! counts [`Loads::work`]`()` as energy put in.

mod setup;

pub(crate) use setup::{build_loads, BoltSites, LoadSite};

use super::model::Model;
use super::terms::BlockTerm;
use super::v3::{add, cross, dot, mat_vec, scale, sub};

/// The loads of a model besides gravity (empty: none).
#[derive(Debug, Clone, Default)]
pub struct Loads {
    /// Seismic body acceleration |g|·(k_h·d + k_v·u), m/s² (zero without `loads.seismic`).
    pub seismic: [f64; 3],
    /// Water pressure on the wet contacts.
    pub water: Water,
    /// Point loads and bolts.
    pub anchors: Anchors,
    /// Work done by point loads, bolts and the base motion's inertial force since the start
    /// (the water's is per contact, [`Water::work`]), J.
    pub work: f64,
    /// The base-motion record (`loads.base_motion`), when the scene has one.
    pub base: Option<crate::loads::BaseRecord>,
    /// The base's acceleration at the current step, m/s² (the free blocks feel −m·a).
    pub base_now: [f64; 3],
}

/// The pore-pressure resultants of every contact (module docs); empty without water.
#[derive(Debug, Clone, Default)]
pub struct Water {
    /// U = ∫u dA over the contact's polygon, N, per contact (0 for a dry one).
    pub uplift: Vec<f64>,
    /// Q = ∫u·(p − x_a) dA, set-up frame, N·m, per contact.
    pub moment: Vec<[f64; 3]>,
    /// Running total of the water's work at each contact, J.
    pub work: Vec<f64>,
    /// Number of wet contacts (U > 0).
    pub wet: usize,
}

/// A constant force at a material point of a free block.
#[derive(Debug, Clone)]
pub struct PointLoad {
    /// Model index of the block.
    pub block: u32,
    /// Force, N, world frame.
    pub force: [f64; 3],
    /// Point of application from the block's centroid, set-up frame, m.
    pub arm: [f64; 3],
}

/// A bolt's dowel: a shear spring at the point where the bar crosses the joint.
#[derive(Debug, Clone, Default)]
pub struct Dowel {
    /// The crossing point's arm in the head's and in the anchor's block, set-up frame, m.
    pub arms: [[f64; 3]; 2],
    /// Shear stiffness, N/m.
    pub stiffness: f64,
    /// Shear capacity, N.
    pub capacity: f64,
    /// The crossing point's material points at installation, world frame, m.
    pub installed: [[f64; 3]; 2],
    /// Plastic slip (relative shear displacement carried without force), world frame, m.
    pub slip: [f64; 3],
    /// Current dowel force on the head's block, N.
    pub force: [f64; 3],
}

/// An axial bar between material points of two blocks (contract `loads.bolts[]`).
#[derive(Debug, Clone, Default)]
pub struct Bolt {
    /// Model indices of the head's and the anchor's block.
    pub blocks: [u32; 2],
    /// The ends' arms from those blocks' centroids, set-up frame, m.
    pub arms: [[f64; 3]; 2],
    /// Axial stiffness, N/m.
    pub stiffness: f64,
    /// Axial capacity, N.
    pub capacity: f64,
    /// Pretension, N.
    pub pretension: f64,
    /// Length at installation (the run's start state), m.
    pub length0: f64,
    /// Plastic elongation, m.
    pub plastic: f64,
    /// Current axial force, N (≥ 0).
    pub force: f64,
    /// Current elongation since installation, m.
    pub elongation: f64,
    /// Whether the bar has reached its capacity at some step.
    pub yielded: bool,
    /// The dowel, when it has one.
    pub dowel: Option<Dowel>,
}

/// Point loads and bolts, and the per-block buffer their pass writes.
#[derive(Debug, Clone, Default)]
pub struct Anchors {
    /// Point loads.
    pub points: Vec<PointLoad>,
    /// Bolts.
    pub bolts: Vec<Bolt>,
    /// Free blocks touched by a point load or a bolt end, increasing.
    pub touched: Vec<u32>,
    /// Force on each free block, N (zero but for `touched`); empty without anchors.
    pub force: Vec<[f64; 3]>,
    /// Moment on each free block about its centroid, N·m.
    pub moment: Vec<[f64; 3]>,
}

impl Loads {
    /// Whether the contact pass adds water forces.
    pub fn has_water(&self) -> bool {
        self.water.wet > 0
    }
    /// Work done by water, point loads and bolts since the start, J.
    pub fn work(&self) -> f64 {
        self.work + self.water.work.iter().sum::<f64>()
    }
    /// Whether the step loop needs the anchor pass and [`Anchored`].
    pub fn has_anchors(&self) -> bool {
        !self.anchors.points.is_empty() || !self.anchors.bolts.is_empty()
    }
}

/// A material point of block `i`: its position and velocity now (half-step velocity).
fn material_point(m: &Model, i: usize, arm: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let b = &m.blocks;
    let r = mat_vec(&b.turn[i], arm);
    let x = add(b.pos[i], r);
    if i >= b.n_free {
        return (x, [0.0; 3]);
    }
    (x, add(b.vel[i], cross(b.omega[i], r)))
}

/// The water force on b (N) and its moments on a and b (N·m, added as the block pass adds a
/// contact's) of a contact with uplift `u`, set-up moment `q`, current normal `n`, the turns
/// of a and b (`None`: no rotation) and b's arm offset `db` (turned with b). The same law in
/// the contact pass and in the equilibrium start's loads.
#[inline(always)]
pub(crate) fn water_forces(
    u: f64,
    q: [f64; 3],
    n: [f64; 3],
    turns: Option<(&[f64; 9], &[f64; 9])>,
    db: [f64; 3],
) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let (qa, qb) = match turns {
        Some((ta, tb)) => (mat_vec(ta, q), mat_vec(tb, q)),
        None => (q, q),
    };
    let qb = add(qb, scale(db, u));
    (scale(n, u), scale(cross(qa, n), -1.0), cross(qb, n))
}

/// Adds the water forces of every wet contact to the contact pass's sums (module docs) and
/// their work over `dt`, in parallel over the contact pass's fixed `chunks` (each contact's
/// sums and work are its own, so the result does not depend on the thread count). A separate
/// pass, so that the contact kernel of a dry scene is exactly as before.
pub(crate) fn water_pass<const ROT: bool>(m: &mut Model, chunks: &[usize], dt: f64) {
    use super::par::SharedMut;
    use rayon::prelude::*;
    let b = &m.blocks;
    let w = &mut m.loads.water;
    let super::model::Contacts {
        a,
        b: cb,
        normal,
        arm_b,
        force,
        moment_a,
        moment_b,
        ..
    } = &mut m.contacts;
    let (force, moment_a, moment_b) = (
        SharedMut::new(force),
        SharedMut::new(moment_a),
        SharedMut::new(moment_b),
    );
    let (uplift, moment, work) = (&w.uplift, &w.moment, SharedMut::new(&mut w.work));
    let motion = |i: usize| {
        if i < b.n_free {
            (b.vel[i], b.omega[i])
        } else {
            ([0.0; 3], [0.0; 3])
        }
    };
    (0..chunks.len() - 1).into_par_iter().for_each(|k| {
        let (c0, c1) = (chunks[k], chunks[k + 1]);
        // SAFETY: the chunks are disjoint contact ranges; each task touches only its own.
        let (f_out, ma_out, mb_out, w_out) = unsafe {
            (
                force.range(c0, c1),
                moment_a.range(c0, c1),
                moment_b.range(c0, c1),
                work.range(c0, c1),
            )
        };
        for ci in c0..c1 {
            let u = uplift[ci];
            if u == 0.0 {
                continue;
            }
            let (ia, ib) = (a[ci] as usize, cb[ci] as usize);
            let (n, turns, db) = if ROT {
                let (ta, tb) = (&b.turn[ia], &b.turn[ib]);
                let n = super::v3::contact_normal(ta, tb, normal[ci], ia.max(ib) >= b.n_free);
                (n, Some((ta, tb)), mat_vec(tb, arm_b[ci]))
            } else {
                (normal[ci], None, arm_b[ci])
            };
            let (f, ma, mb) = water_forces(u, moment[ci], n, turns, db);
            let o = ci - c0;
            f_out[o] = add(f_out[o], f);
            let ((va, wa), (vb, wb)) = (motion(ia), motion(ib));
            let mut power = dot(f, sub(vb, va));
            if ROT {
                ma_out[o] = add(ma_out[o], ma);
                mb_out[o] = add(mb_out[o], mb);
                power += dot(wb, mb) + dot(wa, ma);
            }
            w_out[o] += power * dt;
        }
    });
}

/// Computes the point-load and bolt forces at the current state into the per-block buffer,
/// and their work over `dt`.
pub(crate) fn anchor_pass(m: &mut Model, dt: f64) {
    let mut anchors = std::mem::take(&mut m.loads.anchors);
    let power = anchor_forces(m, &mut anchors);
    m.loads.anchors = anchors;
    m.loads.work += power * dt;
}

/// The anchor pass on `anchors` (taken out of `m`); returns the power of its forces, W.
fn anchor_forces(m: &Model, anchors: &mut Anchors) -> f64 {
    for &i in &anchors.touched {
        anchors.force[i as usize] = [0.0; 3];
        anchors.moment[i as usize] = [0.0; 3];
    }
    let mut power = 0.0;
    let mut out: Buffer = (&mut anchors.force, &mut anchors.moment);
    for p in &anchors.points {
        let i = p.block as usize;
        let (x, v) = material_point(m, i, p.arm);
        push(&mut out, m, i, x, p.force);
        power += dot(p.force, v);
    }
    for bolt in &mut anchors.bolts {
        power += bolt_forces(m, bolt, &mut out);
    }
    power
}

/// Adds force `f` at world point `x` on block `i` (nothing for a fixed block).
fn push(out: &mut Buffer, m: &Model, i: usize, x: [f64; 3], f: [f64; 3]) {
    if i >= m.blocks.n_free {
        return;
    }
    out.0[i] = add(out.0[i], f);
    let r = sub(x, m.blocks.pos[i]);
    out.1[i] = add(out.1[i], cross(r, f));
}

/// The per-block force and moment buffer of the anchor pass.
type Buffer<'a> = (&'a mut [[f64; 3]], &'a mut [[f64; 3]]);

/// One bolt's axial and dowel forces on its two blocks; returns their power, W.
fn bolt_forces(m: &Model, bolt: &mut Bolt, out: &mut Buffer) -> f64 {
    let [ih, ia] = bolt.blocks.map(|i| i as usize);
    let (xh, vh) = material_point(m, ih, bolt.arms[0]);
    let (xa, va) = material_point(m, ia, bolt.arms[1]);
    let d = sub(xa, xh);
    let len = dot(d, d).sqrt();
    let e = scale(d, 1.0 / len);
    bolt.elongation = len - bolt.length0;
    let mut t = bolt.pretension + bolt.stiffness * (bolt.elongation - bolt.plastic);
    if t > bolt.capacity {
        bolt.plastic = bolt.elongation - (bolt.capacity - bolt.pretension) / bolt.stiffness;
        bolt.yielded = true;
        t = bolt.capacity;
    }
    bolt.force = t.max(0.0);
    let f = scale(e, bolt.force);
    push(out, m, ih, xh, f);
    push(out, m, ia, xa, scale(f, -1.0));
    let mut power = dot(f, sub(vh, va));
    if let Some(dw) = bolt.dowel.as_mut() {
        power += dowel_forces(m, [ih, ia], dw, e, out);
    }
    power
}

/// The dowel's shear force (elastic–perfectly plastic, across the bar's current direction
/// `e`) on the two blocks; returns its power, W.
fn dowel_forces(
    m: &Model,
    blocks: [usize; 2],
    dw: &mut Dowel,
    e: [f64; 3],
    out: &mut Buffer,
) -> f64 {
    let (xh, vh) = material_point(m, blocks[0], dw.arms[0]);
    let (xa, va) = material_point(m, blocks[1], dw.arms[1]);
    // Relative displacement of the anchor side with respect to the head side since installation.
    let rel = sub(sub(xa, dw.installed[1]), sub(xh, dw.installed[0]));
    let shear = sub(rel, scale(e, dot(rel, e)));
    let elastic = sub(shear, dw.slip);
    let mut f = scale(elastic, dw.stiffness);
    let mag = dot(f, f).sqrt();
    if mag > dw.capacity {
        f = scale(f, dw.capacity / mag);
        dw.slip = sub(shear, scale(f, 1.0 / dw.stiffness));
    }
    dw.force = f;
    push(out, m, blocks[0], xh, f);
    push(out, m, blocks[1], xa, scale(f, -1.0));
    dot(f, sub(vh, va))
}

/// Installs the bolts at the model's current state (the run's start): each bar's length and
/// its dowel's material points are measured there, so the bar starts at its pretension and
/// the dowel unloaded.
pub fn install_bolts(m: &mut Model) {
    let mut bolts = std::mem::take(&mut m.loads.anchors.bolts);
    for b in &mut bolts {
        let [ih, ia] = b.blocks.map(|i| i as usize);
        let (xh, _) = material_point(m, ih, b.arms[0]);
        let (xa, _) = material_point(m, ia, b.arms[1]);
        let d = sub(xa, xh);
        b.length0 = dot(d, d).sqrt();
        b.plastic = 0.0;
        b.elongation = 0.0;
        b.force = b.pretension;
        b.yielded = b.pretension >= b.capacity;
        if let Some(dw) = b.dowel.as_mut() {
            dw.installed = [
                material_point(m, ih, dw.arms[0]).0,
                material_point(m, ia, dw.arms[1]).0,
            ];
            dw.slip = [0.0; 3];
            dw.force = [0.0; 3];
        }
    }
    m.loads.anchors.bolts = bolts;
}

/// The anchors' forces in the block pass: the buffer the anchor pass wrote.
#[derive(Debug, Clone, Copy)]
pub struct Anchored<'a> {
    force: &'a [[f64; 3]],
    moment: &'a [[f64; 3]],
}

impl<'a> Anchored<'a> {
    /// The term of `loads`' anchor buffer.
    pub fn of(loads: &'a Loads) -> Self {
        Anchored {
            force: &loads.anchors.force,
            moment: &loads.anchors.moment,
        }
    }
}

impl BlockTerm for Anchored<'_> {
    #[inline(always)]
    fn load(&self, i: usize, _mass: f64, force: &mut [f64; 3], moment: &mut [f64; 3]) {
        *force = add(*force, self.force[i]);
        *moment = add(*moment, self.moment[i]);
    }
}

/// Adds the static part of the loads at the model's current state to `out` (the equilibrium
/// start's right-hand side): the water resultants of every wet contact, the point loads, and
/// every bolt at its force there (its pretension at installation). The seismic acceleration
/// is in [`Model::body`], with gravity.
pub fn add_static(m: &Model, out: &mut super::equilibrium::StaticLoads) {
    let (nf, b, c, w) = (m.blocks.n_free, &m.blocks, &m.contacts, &m.loads.water);
    for ci in 0..w.uplift.len() {
        if w.uplift[ci] == 0.0 {
            continue;
        }
        let (ia, ib) = (c.a[ci] as usize, c.b[ci] as usize);
        let turns = (&b.turn[ia], &b.turn[ib]);
        let db = mat_vec(turns.1, c.arm_b[ci]);
        let (f, ma, mb) = water_forces(w.uplift[ci], w.moment[ci], m.normal(ci), Some(turns), db);
        if ia < nf {
            out.force[ia] = sub(out.force[ia], f);
            out.moment[ia] = add(out.moment[ia], ma);
        }
        if ib < nf {
            out.force[ib] = add(out.force[ib], f);
            out.moment[ib] = add(out.moment[ib], mb);
        }
    }
    if m.loads.has_anchors() {
        let mut anchors = m.loads.anchors.clone();
        anchor_forces(m, &mut anchors);
        for &i in &anchors.touched {
            let i = i as usize;
            out.force[i] = add(out.force[i], anchors.force[i]);
            out.moment[i] = add(out.moment[i], anchors.moment[i]);
        }
    }
}
