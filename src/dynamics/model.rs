//! The model as the step loop sees it: blocks, contacts and lumped points in structure-of-
//! arrays form, indices as u32. Free blocks come first (`0..n_free`), fixed blocks after, so
//! the block pass is a plain range and fixed blocks are never integrated.

/// Per-block state and constants (structure of arrays). Orientation maps the block's
/// principal body frame to the world; fixed blocks keep the identity.
#[derive(Debug, Clone, Default)]
pub struct BlockState {
    /// Number of free (integrated) blocks; they occupy indices `0..n_free`.
    pub n_free: usize,
    /// Mass, kg.
    pub mass: Vec<f64>,
    /// 1 / mass.
    pub inv_mass: Vec<f64>,
    /// Principal moments of inertia, kg·m².
    pub inertia: Vec<[f64; 3]>,
    /// 1 / principal moments.
    pub inv_inertia: Vec<[f64; 3]>,
    /// Index (0..3) of the middle principal moment: the free-rotor splitting's reference axis.
    pub rotor_ref: Vec<u8>,
    /// Centroid position, m.
    pub pos: Vec<[f64; 3]>,
    /// Centroid velocity at the half step, m/s.
    pub vel: Vec<[f64; 3]>,
    /// Orientation quaternion (w, i, j, k), principal frame → world.
    pub quat: Vec<[f64; 4]>,
    /// Rotation matrix of `quat`, row-major, refreshed after every drift.
    pub rot: Vec<[f64; 9]>,
    /// Angular momentum at the half step, world frame, kg·m²/s.
    pub ang_mom: Vec<[f64; 3]>,
    /// Angular velocity at the half step, world frame, rad/s.
    pub omega: Vec<[f64; 3]>,
    /// Initial centroid (for displacements and the gravity work).
    pub pos0: Vec<[f64; 3]>,
    /// Initial orientation (for the rotation vector).
    pub quat0: Vec<[f64; 4]>,
    /// Gather list of each free block: `gather[gather_start[i]..gather_start[i+1]]`, each
    /// entry `2·contact + side` (side 0: the block is contact's a, 1: b), in a fixed order.
    pub gather_start: Vec<u32>,
    /// See `gather_start`.
    pub gather: Vec<u32>,
    /// Scratch: velocity before the last kick (written on check steps only).
    pub vel_prev: Vec<[f64; 3]>,
    /// Scratch: angular momentum before the last kick (check steps only).
    pub ang_mom_prev: Vec<[f64; 3]>,
    /// Kinetic energy of each free block at the last check step, J.
    pub kinetic: Vec<f64>,
    /// Sliding flag of each free block at the last tracking step.
    pub sliding: Vec<bool>,
}

/// Per-contact data (structure of arrays). Contact c's lumped points are
/// `lp_start[c]..lp_start[c+1]` in [`LumpedPoints`] (a multiple of [`LANES`] long).
#[derive(Debug, Clone, Default)]
pub struct Contacts {
    /// Reference block (its face gives the normal).
    pub a: Vec<u32>,
    /// Other block.
    pub b: Vec<u32>,
    /// Outward normal of a's face in a's body frame.
    pub normal: Vec<[f64; 3]>,
    /// tan φ of the contact's joint.
    pub tan_phi: Vec<f64>,
    /// Penetration below which an LP does not count as loaded for the sliding rule, m.
    pub loaded_gap: Vec<f64>,
    /// LP ranges, length n_contacts + 1.
    pub lp_start: Vec<u32>,
    /// Output of the contact pass: total force on b, N.
    pub force: Vec<[f64; 3]>,
    /// Output: moment on a about a's centroid, N·m.
    pub moment_a: Vec<[f64; 3]>,
    /// Output: moment on b about b's centroid, N·m.
    pub moment_b: Vec<[f64; 3]>,
    /// Output on tracking steps: 1 when every loaded LP of the face is at its Mohr–Coulomb
    /// limit and at least one is loaded (the face is slipping).
    pub slipping: Vec<u8>,
    /// Joint index of each contact (into the model's joint names).
    pub joint: Vec<u32>,
    /// Output on tracking steps: elastic energy stored in the contact's springs, J.
    pub elastic: Vec<f64>,
    /// Running total of the work dissipated by Mohr–Coulomb slip at the contact, J.
    pub dissipated: Vec<f64>,
}

/// Lanes per LP group: a contact's lumped points are stored in groups of [`LANES`], padded
/// with inert points (zero stiffness), so that the contact kernel treats the LPs of a contact
/// as SIMD lanes.
pub const LANES: usize = 4;

impl Contacts {
    /// Reserves room for `n` more contacts.
    pub(crate) fn reserve(&mut self, n: usize) {
        self.a.reserve_exact(n);
        self.b.reserve_exact(n);
        self.normal.reserve_exact(n);
        self.tan_phi.reserve_exact(n);
        self.loaded_gap.reserve_exact(n);
        self.lp_start.reserve_exact(n + 1);
        self.joint.reserve_exact(n);
    }
}

/// Per-lumped-point data, one array per component (structure of arrays), each contact's LPs
/// starting at a multiple of [`LANES`]. Padding LPs have kn = ks = 0 and carry no force.
#[derive(Debug, Clone, Default)]
pub struct LumpedPoints {
    /// Number of real (not padding) LPs.
    pub n_real: usize,
    /// LP material point on a, relative to a's centroid, a's body frame (x, y, z arrays), m.
    pub ra: [Vec<f64>; 3],
    /// LP material point on b, relative to b's centroid, b's body frame, m.
    pub rb: [Vec<f64>; 3],
    /// Normal spring kn·Ai, N/m (0 for padding).
    pub kn: Vec<f64>,
    /// Shear spring ks·Ai, N/m.
    pub ks: Vec<f64>,
    /// Remaining peak cohesion force c·Ai, N (0 once the LP slipped or opened); empty when no
    /// joint has cohesion or tensile strength.
    pub cohesion: Vec<f64>,
    /// Remaining peak tensile force t·Ai, N; empty like `cohesion`.
    pub tension: Vec<f64>,
    /// Normal dashpot 2ζc·sqrt(m_eff·(Ai/A)·kn·Ai), N·s/m: the reduced mass shared by area over
    /// the face (area A), so the face is damped at ζc; empty without contact damping.
    pub cn: Vec<f64>,
    /// Shear dashpot 2ζc·sqrt(m_eff·(Ai/A)·ks·Ai), N·s/m, shared like `cn`.
    pub cs: Vec<f64>,
    /// Shear force on b, world frame (x, y, z arrays), N, updated incrementally.
    pub shear: [Vec<f64>; 3],
}

impl LumpedPoints {
    /// Arm of LP `l` on block a (a's body frame).
    pub fn ra(&self, l: usize) -> [f64; 3] {
        [self.ra[0][l], self.ra[1][l], self.ra[2][l]]
    }
    /// Arm of LP `l` on block b (b's body frame).
    pub fn rb(&self, l: usize) -> [f64; 3] {
        [self.rb[0][l], self.rb[1][l], self.rb[2][l]]
    }
    /// Whether LP `l` is a real point (not lane padding).
    pub fn is_real(&self, l: usize) -> bool {
        self.kn[l] > 0.0
    }
    /// Stored length (real and padding).
    pub fn len(&self) -> usize {
        self.kn.len()
    }
    /// True when there are no LPs.
    pub fn is_empty(&self) -> bool {
        self.kn.is_empty()
    }
    /// Reserves room for `n` more LPs (with strength and dashpot arrays when asked).
    pub(crate) fn reserve(&mut self, n: usize, strength: bool, dashpots: bool) {
        for k in 0..3 {
            self.ra[k].reserve_exact(n);
            self.rb[k].reserve_exact(n);
            self.shear[k].reserve_exact(n);
        }
        self.kn.reserve_exact(n);
        self.ks.reserve_exact(n);
        if strength {
            self.cohesion.reserve_exact(n);
            self.tension.reserve_exact(n);
        }
        if dashpots {
            self.cn.reserve_exact(n);
            self.cs.reserve_exact(n);
        }
    }

    /// Appends one LP (padding when `kn` = `ks` = 0).
    pub(crate) fn push(&mut self, ra: [f64; 3], rb: [f64; 3], kn: f64, ks: f64) {
        for k in 0..3 {
            self.ra[k].push(ra[k]);
            self.rb[k].push(rb[k]);
            self.shear[k].push(0.0);
        }
        self.kn.push(kn);
        self.ks.push(ks);
    }
}

/// Everything the step loop needs.
#[derive(Debug, Clone, Default)]
pub struct Model {
    /// Blocks.
    pub blocks: BlockState,
    /// Contacts.
    pub contacts: Contacts,
    /// Lumped points.
    pub lps: LumpedPoints,
    /// Gravity, m/s².
    pub gravity: [f64; 3],
    /// Mass-damping update matrices per free block, when mass damping is on (else empty).
    pub mass_damping: Vec<super::damping::DampingMatrices>,
}

impl Model {
    /// Number of contacts.
    pub fn n_contacts(&self) -> usize {
        self.contacts.a.len()
    }
    /// Number of (real) lumped points.
    pub fn n_lps(&self) -> usize {
        self.lps.n_real
    }

    /// Heap bytes held by the model's arrays, as `(blocks, contacts, lumped points)`: what the
    /// step loop keeps resident (reported by `slopedem bench grid`).
    pub fn heap_bytes(&self) -> (usize, usize, usize) {
        fn v<T>(x: &Vec<T>) -> usize {
            x.capacity() * std::mem::size_of::<T>()
        }
        let b = &self.blocks;
        let blocks = v(&b.mass)
            + v(&b.inv_mass)
            + v(&b.inertia)
            + v(&b.inv_inertia)
            + v(&b.rotor_ref)
            + v(&b.pos)
            + v(&b.vel)
            + v(&b.quat)
            + v(&b.rot)
            + v(&b.ang_mom)
            + v(&b.omega)
            + v(&b.pos0)
            + v(&b.quat0)
            + v(&b.gather_start)
            + v(&b.gather)
            + v(&b.vel_prev)
            + v(&b.ang_mom_prev)
            + v(&b.kinetic)
            + v(&b.sliding)
            + v(&self.mass_damping);
        let c = &self.contacts;
        let contacts = v(&c.a)
            + v(&c.b)
            + v(&c.normal)
            + v(&c.tan_phi)
            + v(&c.loaded_gap)
            + v(&c.lp_start)
            + v(&c.force)
            + v(&c.moment_a)
            + v(&c.moment_b)
            + v(&c.slipping)
            + v(&c.joint)
            + v(&c.elastic)
            + v(&c.dissipated);
        let l = &self.lps;
        let lps = (0..3)
            .map(|k| v(&l.ra[k]) + v(&l.rb[k]) + v(&l.shear[k]))
            .sum::<usize>()
            + v(&l.kn)
            + v(&l.ks)
            + v(&l.cohesion)
            + v(&l.tension)
            + v(&l.cn)
            + v(&l.cs);
        (blocks, contacts, lps)
    }
}
