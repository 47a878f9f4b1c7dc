//! The unknowns of the static system and the products on the LP arrays: which free blocks are
//! supported (connected components of the contact graph holding a fixed block), the 6×6
//! stiffness blocks of a contact, the matrix-free product K·x, and the contact forces of the
//! kernel's force law at the current state.

use super::super::model::Model;
use super::super::par::chunk_bounds;
use super::super::v3::{add, dot, mat_vec, scale, sub};
use super::{cross, StaticLoads};
use rayon::prelude::*;

/// The turn of a block that has not turned.
const IDENTITY: [f64; 9] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
/// No unknowns (fixed or unsupported block).
pub(crate) const NONE: u32 = u32::MAX;
/// Contacts per parallel task (fixed, so sums never depend on the thread count).
const CHUNK: usize = 512;

/// An LP bonded and linear: kn·Ai and ks·Ai (the contract's equilibrium).
pub(crate) const BONDED: u8 = 0;
/// An LP opened beyond its tensile strength: no spring, no force.
pub(crate) const OPEN: u8 = 1;
/// An LP that has reached its Mohr–Coulomb limit: its springs, and its stored shear returned
/// to the limit after every move (elastic below it).
pub(crate) const SLIP: u8 = 2;
/// Shear tangent of a slipping LP in the corrections' matrix, as a share of ks: the full
/// elastic one (the initial-stiffness method of plasticity: linear but sure convergence, and
/// a matrix as well conditioned as the linear system's; the converged state does not depend
/// on it).
pub(crate) const SLIP_TANGENT: f64 = 1.0;

/// The unknowns: 6 per supported free block, in model order.
pub(crate) struct System {
    /// Slot of each free block's unknowns (`6·slot..6·slot+6`), or [`NONE`].
    pub dof: Vec<u32>,
    /// Model index of each slot.
    pub block: Vec<u32>,
    /// Free blocks with no chain of contacts to a fixed block (model indices, ascending).
    pub unsupported: Vec<usize>,
    /// Whether each contact touches a supported block.
    pub active: Vec<bool>,
    /// Contact chunk boundaries.
    chunks: Vec<usize>,
    /// State of each LP ([`BONDED`], [`OPEN`], [`SLIP`]); empty: every LP bonded.
    pub mode: Vec<u8>,
}

/// Normal and shear spring factors (1 or 0, [`SLIP_TANGENT`]) of LP `l` in `mode`.
#[inline(always)]
fn spring_factors(mode: &[u8], l: usize) -> Option<(f64, f64)> {
    match mode.get(l).copied().unwrap_or(BONDED) {
        BONDED => Some((1.0, 1.0)),
        SLIP => Some((1.0, SLIP_TANGENT)),
        _ => None,
    }
}

/// The current frame of contact `c`: turn of a, turn of b, normal, b's arm offset turned.
#[inline(always)]
pub(crate) fn frame(m: &Model, c: usize) -> ([f64; 9], [f64; 9], [f64; 3], [f64; 3]) {
    let (a, b) = (m.contacts.a[c] as usize, m.contacts.b[c] as usize);
    let (ta, tb) = (m.blocks.turn[a], m.blocks.turn[b]);
    (ta, tb, m.normal(c), mat_vec(&tb, m.contacts.arm_b[c]))
}

/// Arms of LP `l` from a's and b's centroids in the frame of [`frame`].
#[inline(always)]
pub(crate) fn arms(
    m: &Model,
    l: usize,
    ta: &[f64; 9],
    tb: &[f64; 9],
    db: [f64; 3],
) -> ([f64; 3], [f64; 3]) {
    let r = m.lps.arm(l);
    (mat_vec(ta, r), add(mat_vec(tb, r), db))
}

/// A contact's frame at the model's current state, to read its LPs' gaps and shear from
/// (the kernel's own geometry: turned normals and arms).
pub(crate) struct ContactState {
    ta: [f64; 9],
    tb: [f64; 9],
    /// Current contact normal, out of a.
    pub n: [f64; 3],
    db: [f64; 3],
    dx0: [f64; 3],
}

/// One LP at the current state.
pub(crate) struct LpState {
    /// Arm on a, from a's centroid, m.
    pub ra: [f64; 3],
    /// Arm on b, from b's centroid, m.
    pub rb: [f64; 3],
    /// The kernel's gap δ less the LP's bonded set-up gap (overlap positive), m.
    pub delta: f64,
    /// The stored shear force projected on the current contact plane, N.
    pub shear: [f64; 3],
}

impl ContactState {
    /// The frame of contact `c`.
    #[inline(always)]
    pub fn new(m: &Model, c: usize) -> Self {
        let (a, b) = (m.contacts.a[c] as usize, m.contacts.b[c] as usize);
        let (ta, tb, n, db) = frame(m, c);
        ContactState {
            ta,
            tb,
            n,
            db,
            dx0: sub(m.blocks.pos[a], m.blocks.pos[b]),
        }
    }

    /// LP `l` of the contact; `shift` the LPs' bonded set-up gaps (empty: none).
    #[inline(always)]
    pub fn lp(&self, m: &Model, l: usize, shift: &[f64]) -> LpState {
        let n = self.n;
        let (ra, rb) = arms(m, l, &self.ta, &self.tb, self.db);
        let delta = dot(n, add(self.dx0, sub(ra, rb))) - shift.get(l).copied().unwrap_or(0.0);
        let s = [m.lps.shear[0][l], m.lps.shear[1][l], m.lps.shear[2][l]];
        LpState {
            ra,
            rb,
            delta,
            shear: sub(s, scale(n, dot(n, s))),
        }
    }
}

/// K_l·d for an LP spring (kn·Ai along n, ks·Ai across).
#[inline(always)]
fn spring(kn: f64, ks: f64, n: [f64; 3], d: [f64; 3]) -> [f64; 3] {
    add(scale(d, ks), scale(n, (kn - ks) * dot(n, d)))
}

impl System {
    /// Finds the supported free blocks of `m` and numbers their unknowns.
    pub fn new(m: &Model) -> Self {
        let nf = m.blocks.n_free;
        let nc = m.n_contacts();
        let mut parent: Vec<u32> = (0..nf as u32).collect();
        fn find(p: &mut [u32], mut x: u32) -> u32 {
            while p[x as usize] != x {
                let g = p[p[x as usize] as usize];
                p[x as usize] = g;
                x = g;
            }
            x
        }
        for c in 0..nc {
            let (a, b) = (m.contacts.a[c], m.contacts.b[c]);
            if (a as usize) < nf && (b as usize) < nf {
                let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
                if ra != rb {
                    parent[ra.max(rb) as usize] = ra.min(rb);
                }
            }
        }
        let mut grounded = vec![false; nf];
        for c in 0..nc {
            let (a, b) = (m.contacts.a[c] as usize, m.contacts.b[c] as usize);
            for (s, o) in [(a, b), (b, a)] {
                if s < nf && o >= nf {
                    let r = find(&mut parent, s as u32) as usize;
                    grounded[r] = true;
                }
            }
        }
        let mut dof = vec![NONE; nf];
        let mut block = Vec::new();
        let mut unsupported = Vec::new();
        for i in 0..nf {
            if grounded[find(&mut parent, i as u32) as usize] {
                dof[i] = block.len() as u32;
                block.push(i as u32);
            } else {
                unsupported.push(i);
            }
        }
        let active = (0..nc)
            .map(|c| {
                let (a, b) = (m.contacts.a[c] as usize, m.contacts.b[c] as usize);
                (a < nf && dof[a] != NONE) || (b < nf && dof[b] != NONE)
            })
            .collect();
        System {
            dof,
            block,
            unsupported,
            active,
            chunks: chunk_bounds(nc, CHUNK),
            mode: Vec::new(),
        }
    }

    /// Takes the unknowns away from the free blocks `drop` (model indices): they stay where
    /// they are and act on their neighbours as given.
    pub fn drop_blocks(&mut self, m: &Model, drop: &[usize]) {
        for &i in drop {
            self.dof[i] = NONE;
        }
        self.block.clear();
        for i in 0..self.dof.len() {
            if self.dof[i] != NONE {
                self.dof[i] = self.block.len() as u32;
                self.block.push(i as u32);
            }
        }
        let nf = m.blocks.n_free;
        for c in 0..m.n_contacts() {
            let (a, b) = (m.contacts.a[c] as usize, m.contacts.b[c] as usize);
            self.active[c] = (a < nf && self.dof[a] != NONE) || (b < nf && self.dof[b] != NONE);
        }
    }

    /// Number of unknowns.
    pub fn n_dof(&self) -> usize {
        6 * self.block.len()
    }

    /// Slot of model block `i`, if it has unknowns.
    #[inline(always)]
    pub fn slot(&self, i: usize) -> Option<usize> {
        match self.dof.get(i) {
            Some(&s) if s != NONE => Some(s as usize),
            _ => None,
        }
    }

    /// The contact's three 6×6 stiffness blocks (row-major, unknowns [u; θ]): K_aa, K_ab,
    /// K_bb, summed over its LPs. `d = G_a·x_a + G_b·x_b` with G_a = [I, −[r_a]×],
    /// G_b = [−I, [r_b]×], so K_aa = Σ G_aᵀ·K_l·G_a and so on.
    pub fn contact_blocks(m: &Model, c: usize, mode: &[u8]) -> [[f64; 36]; 3] {
        let (ta, tb, n, db) = frame(m, c);
        let (kn, ks) = (m.contacts.kn[c], m.contacts.ks[c]);
        let mut out = [[0.0; 36]; 3];
        let nn = [
            n[0] * n[0],
            n[0] * n[1],
            n[0] * n[2],
            n[1] * n[1],
            n[1] * n[2],
            n[2] * n[2],
        ];
        for l in m.contacts.lp_start[c] as usize..m.contacts.lp_start[c + 1] as usize {
            let area = m.lps.area[l];
            let Some((fkn, fks)) = spring_factors(mode, l).filter(|_| area > 0.0) else {
                continue;
            };
            let (kna, ksa) = (kn * area * fkn, ks * area * fks);
            let dk = kna - ksa;
            let k = [
                [ksa + dk * nn[0], dk * nn[1], dk * nn[2]],
                [dk * nn[1], ksa + dk * nn[3], dk * nn[4]],
                [dk * nn[2], dk * nn[4], ksa + dk * nn[5]],
            ];
            let (ra, rb) = arms(m, l, &ta, &tb, db);
            let ga = g_matrix(ra, 1.0);
            let gb = g_matrix(rb, -1.0);
            // K·G (3×6) for both sides.
            let mut kga = [[0.0; 6]; 3];
            let mut kgb = [[0.0; 6]; 3];
            for i in 0..3 {
                for j in 0..6 {
                    kga[i][j] = k[i][0] * ga[0][j] + k[i][1] * ga[1][j] + k[i][2] * ga[2][j];
                    kgb[i][j] = k[i][0] * gb[0][j] + k[i][1] * gb[1][j] + k[i][2] * gb[2][j];
                }
            }
            for p in 0..6 {
                for q in 0..6 {
                    let (mut aa, mut ab, mut bb) = (0.0, 0.0, 0.0);
                    for i in 0..3 {
                        aa += ga[i][p] * kga[i][q];
                        ab += ga[i][p] * kgb[i][q];
                        bb += gb[i][p] * kgb[i][q];
                    }
                    out[0][6 * p + q] += aa;
                    out[1][6 * p + q] += ab;
                    out[2][6 * p + q] += bb;
                }
            }
        }
        out
    }

    /// The 6×6 diagonal stiffness block of every slot (row-major), from the LP arrays.
    pub fn diagonal_blocks(&self, m: &Model) -> Vec<[f64; 36]> {
        let b = &m.blocks;
        self.block
            .par_iter()
            .map(|&i| {
                let i = i as usize;
                let mut d = [0.0; 36];
                for &e in &b.gather[b.gather_start[i] as usize..b.gather_start[i + 1] as usize] {
                    let c = (e >> 1) as usize;
                    let k = Self::contact_blocks(m, c, &self.mode);
                    let kk = if e & 1 == 0 { &k[0] } else { &k[2] };
                    for (x, y) in d.iter_mut().zip(kk) {
                        *x += y;
                    }
                }
                d
            })
            .collect()
    }

    /// y = K·x, matrix-free over the LP arrays at `m`'s current state.
    pub fn apply(&self, m: &Model, x: &[f64], y: &mut [f64]) {
        self.apply_with(m, x, y, &mut Vec::new());
    }

    /// [`System::apply`] with a caller-kept per-contact buffer (reused across PCG
    /// iterations, so that no iteration allocates).
    pub fn apply_with(&self, m: &Model, x: &[f64], y: &mut [f64], out: &mut Vec<[f64; 9]>) {
        let nc = m.n_contacts();
        out.resize(nc, [0.0; 9]);
        let get = |i: usize| -> ([f64; 3], [f64; 3]) {
            match self.slot(i) {
                Some(s) => (
                    [x[6 * s], x[6 * s + 1], x[6 * s + 2]],
                    [x[6 * s + 3], x[6 * s + 4], x[6 * s + 5]],
                ),
                None => ([0.0; 3], [0.0; 3]),
            }
        };
        let chunks = &self.chunks;
        let mut rest: &mut [[f64; 9]] = out;
        let mut parts = Vec::with_capacity(chunks.len());
        for k in 0..chunks.len() - 1 {
            let (h, t) = rest.split_at_mut(chunks[k + 1] - chunks[k]);
            parts.push((chunks[k], h));
            rest = t;
        }
        parts.into_par_iter().for_each(|(c0, part)| {
            for (o, slot) in part.iter_mut().enumerate() {
                let c = c0 + o;
                if !self.active[c] {
                    *slot = [0.0; 9];
                    continue;
                }
                let (ia, ib) = (m.contacts.a[c] as usize, m.contacts.b[c] as usize);
                let (ua, wa) = get(ia);
                let (ub, wb) = get(ib);
                let (ta, tb, n, db) = frame(m, c);
                let (kn, ks) = (m.contacts.kn[c], m.contacts.ks[c]);
                let du = sub(ua, ub);
                // At set-up (the usual case) neither block has turned: the arms are the
                // stored ones, without the two matrix products.
                let unturned = ta == IDENTITY && tb == IDENTITY;
                let (mut f, mut ma, mut mb) = ([0.0; 3], [0.0; 3], [0.0; 3]);
                for l in m.contacts.lp_start[c] as usize..m.contacts.lp_start[c + 1] as usize {
                    let area = m.lps.area[l];
                    let Some((fkn, fks)) = spring_factors(&self.mode, l).filter(|_| area > 0.0)
                    else {
                        continue;
                    };
                    let (ra, rb) = if unturned {
                        let r = m.lps.arm(l);
                        (r, add(r, db))
                    } else {
                        arms(m, l, &ta, &tb, db)
                    };
                    let d = add(du, sub(cross(wa, ra), cross(wb, rb)));
                    let fl = spring(kn * area * fkn, ks * area * fks, n, d);
                    f = add(f, fl);
                    ma = add(ma, cross(ra, fl));
                    mb = add(mb, cross(rb, fl));
                }
                *slot = [f[0], f[1], f[2], ma[0], ma[1], ma[2], mb[0], mb[1], mb[2]];
            }
        });
        // (K·x)_a = [F; M_a], (K·x)_b = [−F; −M_b], gathered in each block's fixed order.
        let b = &m.blocks;
        y.par_chunks_mut(6).enumerate().for_each(|(s, ys)| {
            let i = self.block[s] as usize;
            let mut acc = [0.0; 6];
            for &e in &b.gather[b.gather_start[i] as usize..b.gather_start[i + 1] as usize] {
                let o = &out[(e >> 1) as usize];
                if e & 1 == 0 {
                    for q in 0..6 {
                        acc[q] += o[q];
                    }
                } else {
                    for q in 0..3 {
                        acc[q] -= o[q];
                        acc[3 + q] -= o[6 + q];
                    }
                }
            }
            ys.copy_from_slice(&acc);
        });
    }

    /// The kernel's contact forces at `m`'s current state, per contact: force on b, moment on
    /// a, moment on b (each about its centroid). Normal: total form kn·Ai·(δ − shift), δ the
    /// kernel's gap (tension allowed, no strength limit), `shift` the LP's bonded set-up gap
    /// (empty: none); shear: the stored force projected on the current contact plane.
    pub fn contact_forces(&self, m: &Model, shift: &[f64]) -> Vec<[f64; 9]> {
        let nc = m.n_contacts();
        (0..nc)
            .into_par_iter()
            .with_min_len(CHUNK)
            .map(|c| {
                if !self.active[c] {
                    return [0.0; 9];
                }
                let cs = ContactState::new(m, c);
                let kn = m.contacts.kn[c];
                let (mut f, mut ma, mut mb) = ([0.0; 3], [0.0; 3], [0.0; 3]);
                for l in m.contacts.lp_start[c] as usize..m.contacts.lp_start[c + 1] as usize {
                    let area = m.lps.area[l];
                    if area <= 0.0 || self.mode.get(l) == Some(&OPEN) {
                        continue;
                    }
                    let lp = cs.lp(m, l, shift);
                    let fl = add(scale(cs.n, kn * area * lp.delta), lp.shear);
                    f = add(f, fl);
                    ma = sub(ma, cross(lp.ra, fl));
                    mb = add(mb, cross(lp.rb, fl));
                }
                [f[0], f[1], f[2], ma[0], ma[1], ma[2], mb[0], mb[1], mb[2]]
            })
            .collect()
    }

    /// Elastic energy of the springs of the active contacts at `m`'s current state, J:
    /// Σ ½·kn·Ai·(δ − shift)² + ½·|s_t|²/(ks·Ai) over their LPs (the kernel's account,
    /// tension allowed), `shift` as in [`System::contact_forces`].
    pub fn elastic_energy(&self, m: &Model, shift: &[f64]) -> f64 {
        let per: Vec<f64> = (0..m.n_contacts())
            .into_par_iter()
            .with_min_len(CHUNK)
            .map(|c| {
                if !self.active[c] {
                    return 0.0;
                }
                let cs = ContactState::new(m, c);
                let (kn, ks) = (m.contacts.kn[c], m.contacts.ks[c]);
                let mut e = 0.0;
                for l in m.contacts.lp_start[c] as usize..m.contacts.lp_start[c + 1] as usize {
                    let area = m.lps.area[l];
                    if area <= 0.0 || self.mode.get(l) == Some(&OPEN) {
                        continue;
                    }
                    let lp = cs.lp(m, l, shift);
                    e += 0.5 * kn * area * lp.delta * lp.delta;
                    if ks > 0.0 {
                        e += 0.5 * dot(lp.shear, lp.shear) / (ks * area);
                    }
                }
                e
            })
            .collect();
        // Summed in contact order, so the total does not depend on the thread count.
        per.iter().sum()
    }

    /// Net force and moment on free block `i` (model index): `loads` plus the contact forces
    /// `cf` ([`System::contact_forces`]).
    pub fn net(m: &Model, loads: &StaticLoads, cf: &[[f64; 9]], i: usize) -> [f64; 6] {
        let b = &m.blocks;
        let mut acc = [
            loads.force[i][0],
            loads.force[i][1],
            loads.force[i][2],
            loads.moment[i][0],
            loads.moment[i][1],
            loads.moment[i][2],
        ];
        for &e in &b.gather[b.gather_start[i] as usize..b.gather_start[i + 1] as usize] {
            let o = &cf[(e >> 1) as usize];
            if e & 1 == 1 {
                for q in 0..3 {
                    acc[q] += o[q];
                    acc[3 + q] += o[6 + q];
                }
            } else {
                for q in 0..3 {
                    acc[q] -= o[q];
                    acc[3 + q] += o[3 + q];
                }
            }
        }
        acc
    }

    /// The right-hand side f = loads + contact forces of the current state, per slot.
    pub fn rhs(&self, m: &Model, loads: &StaticLoads, shift: &[f64]) -> Vec<f64> {
        let cf = self.contact_forces(m, shift);
        let mut f = vec![0.0; self.n_dof()];
        f.par_chunks_mut(6).enumerate().for_each(|(s, fs)| {
            fs.copy_from_slice(&Self::net(m, loads, &cf, self.block[s] as usize));
        });
        f
    }

    /// Copies a solution into per-free-block displacement and rotation (zero elsewhere).
    pub fn scatter(&self, x: &[f64], u: &mut [[f64; 3]], th: &mut [[f64; 3]]) {
        for (s, &i) in self.block.iter().enumerate() {
            let i = i as usize;
            u[i] = [x[6 * s], x[6 * s + 1], x[6 * s + 2]];
            th[i] = [x[6 * s + 3], x[6 * s + 4], x[6 * s + 5]];
        }
    }
}

/// G = sign·[I, −[r]×] (3×6): d contribution of [u; θ] at arm r.
#[inline(always)]
fn g_matrix(r: [f64; 3], sign: f64) -> [[f64; 6]; 3] {
    let s = sign;
    // −[r]× = [[0, r_z, −r_y], [−r_z, 0, r_x], [r_y, −r_x, 0]]
    [
        [s, 0.0, 0.0, 0.0, s * r[2], -s * r[1]],
        [0.0, s, 0.0, -s * r[2], 0.0, s * r[0]],
        [0.0, 0.0, s, s * r[1], -s * r[0], 0.0],
    ]
}
