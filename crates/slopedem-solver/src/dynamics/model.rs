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
    /// Turn of the block since set-up: R(quat)·R(quat0)ᵀ, row-major, refreshed after every
    /// drift (identity for fixed blocks). It maps the set-up frame, in which the contacts'
    /// normals and the lumped points' arms are stored, to the current one.
    pub turn: Vec<[f64; 9]>,
    /// Angular momentum at the half step, world frame, kg·m²/s.
    pub ang_mom: Vec<[f64; 3]>,
    /// Angular velocity at the half step, world frame, rad/s.
    pub omega: Vec<[f64; 3]>,
    /// Centroid at the start of the run (for displacements and the gravity work): the
    /// set-up position, or the equilibrium position of an equilibrium start.
    pub pos0: Vec<[f64; 3]>,
    /// Orientation at set-up: the frame the contacts' normals and the lumped points' arms
    /// are stored in (and the reference of result rotations unless the run started from an
    /// equilibrium, `Built::start`).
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
    /// Outward normal of a's face at set-up (world frame then); the current normal is
    /// `turn[a]·normal`.
    pub normal: Vec<[f64; 3]>,
    /// Offset from a lumped point's arm on a to its arm on b, set-up frame:
    /// x_a0 − x_b0 + normal·gap0, so the LP's material point on b is `arm + arm_b` from b's
    /// centroid. Stored once per contact, so an LP keeps one arm instead of two and the gap
    /// δ = n·((x_a − x_b) + turn_a·arm − turn_b·(arm + arm_b)) cancels exactly at set-up.
    pub arm_b: Vec<[f64; 3]>,
    /// Normal stiffness per unit area of the contact's joint, Pa/m (kn·Ai is the LP's spring).
    pub kn: Vec<f64>,
    /// Shear stiffness per unit area, Pa/m.
    pub ks: Vec<f64>,
    /// tan φ of the contact's joint.
    pub tan_phi: Vec<f64>,
    /// The round-off floor of an LP's gap, m: the rounding error of δ from the contact's
    /// coordinates and arms (64·ε·(|x_a| + |x_b| + |arm_b| + √A)). An LP opens only beyond
    /// it, and counts as loaded for the sliding rule only beyond it; nothing physical is this
    /// small, so no verdict depends on a fixed length (issue 12).
    pub roundoff_gap: Vec<f64>,
    /// LP ranges, length n_contacts + 1.
    pub lp_start: Vec<u32>,
    /// Output of the contact pass: total force on b, N.
    pub force: Vec<[f64; 3]>,
    /// Output: moment on a about a's centroid, N·m.
    pub moment_a: Vec<[f64; 3]>,
    /// Output: moment on b about b's centroid, N·m.
    pub moment_b: Vec<[f64; 3]>,
    /// Output on tracking steps, nonzero when every loaded LP of the face is at its
    /// Mohr–Coulomb limit and at least one is loaded (the face is slipping): bit 0 flags
    /// block a, bit 1 block b, each when it moves at least half the slip speed (the slider,
    /// not the block it slides on; neither without relative motion).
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
        self.arm_b.reserve_exact(n);
        self.kn.reserve_exact(n);
        self.ks.reserve_exact(n);
        self.tan_phi.reserve_exact(n);
        self.roundoff_gap.reserve_exact(n);
        self.lp_start.reserve_exact(n + 1);
        self.joint.reserve_exact(n);
    }
}

/// Per-lumped-point data, one array per component (structure of arrays), each contact's LPs
/// starting at a multiple of [`LANES`]. Padding LPs have area 0 and carry no force. An LP
/// keeps 56 bytes: its arm (24), its area (8) and its shear force (24); the springs are
/// kn·Ai and ks·Ai with the contact's kn and ks.
#[derive(Debug, Clone, Default)]
pub struct LumpedPoints {
    /// Number of real (not padding) LPs.
    pub n_real: usize,
    /// LP material point on a, relative to a's centroid, set-up frame (x, y, z arrays), m;
    /// on b it is `arm + Contacts::arm_b` relative to b's centroid.
    pub arm: [Vec<f64>; 3],
    /// Area Ai the LP stands for, m² (0 for padding).
    pub area: Vec<f64>,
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
    /// Arm of LP `l` on block a (set-up frame).
    pub fn arm(&self, l: usize) -> [f64; 3] {
        [self.arm[0][l], self.arm[1][l], self.arm[2][l]]
    }
    /// Whether LP `l` is a real point (not lane padding).
    pub fn is_real(&self, l: usize) -> bool {
        self.area[l] > 0.0
    }
    /// Stored length (real and padding).
    pub fn len(&self) -> usize {
        self.area.len()
    }
    /// True when there are no LPs.
    pub fn is_empty(&self) -> bool {
        self.area.is_empty()
    }
    /// Reserves room for `n` more LPs (with strength and dashpot arrays when asked).
    pub(crate) fn reserve(&mut self, n: usize, strength: bool, dashpots: bool) {
        for k in 0..3 {
            self.arm[k].reserve_exact(n);
            self.shear[k].reserve_exact(n);
        }
        self.area.reserve_exact(n);
        if strength {
            self.cohesion.reserve_exact(n);
            self.tension.reserve_exact(n);
        }
        if dashpots {
            self.cn.reserve_exact(n);
            self.cs.reserve_exact(n);
        }
    }

    /// Appends one LP (padding when `area` = 0).
    pub(crate) fn push(&mut self, arm: [f64; 3], area: f64) {
        for (k, &a) in arm.iter().enumerate() {
            self.arm[k].push(a);
            self.shear[k].push(0.0);
        }
        self.area.push(area);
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
    /// Loads besides gravity (water, seismic coefficient, point loads, bolts).
    pub loads: super::loads::Loads,
    /// Deformable blocks (empty for a rigid scene).
    pub deformable: super::deformable::Deformables,
}

impl Model {
    /// The constant body acceleration of the free blocks, m/s²: gravity plus the seismic
    /// coefficient's acceleration (`loads.seismic`).
    pub fn static_body(&self) -> [f64; 3] {
        let s = self.loads.seismic;
        if s == [0.0; 3] {
            return self.gravity;
        }
        super::v3::add(self.gravity, s)
    }

    /// The body acceleration of the free blocks at the current step, m/s²: the static one
    /// minus the base's acceleration (`loads.base_motion`: the base's frame is accelerated).
    pub fn body(&self) -> [f64; 3] {
        match &self.loads.base {
            None => self.static_body(),
            Some(_) => super::v3::sub(self.static_body(), self.loads.base_now),
        }
    }

    /// Number of contacts.
    pub fn n_contacts(&self) -> usize {
        self.contacts.a.len()
    }
    /// Number of (real) lumped points.
    pub fn n_lps(&self) -> usize {
        self.lps.n_real
    }

    /// Normal spring kn·Ai of LP `l` of contact `c`, N/m.
    pub fn lp_kn(&self, c: usize, l: usize) -> f64 {
        self.contacts.kn[c] * self.lps.area[l]
    }
    /// Shear spring ks·Ai of LP `l` of contact `c`, N/m.
    pub fn lp_ks(&self, c: usize, l: usize) -> f64 {
        self.contacts.ks[c] * self.lps.area[l]
    }
    /// Current normal of contact `c`, pointing out of a, world frame: the bisector of the two
    /// faces' rotated normals ([`super::v3::contact_normal`]).
    pub fn normal(&self, c: usize) -> [f64; 3] {
        let (a, b) = (self.contacts.a[c] as usize, self.contacts.b[c] as usize);
        let t = &self.blocks.turn;
        let fixed = a.max(b) >= self.blocks.n_free;
        super::v3::contact_normal(&t[a], &t[b], self.contacts.normal[c], fixed)
    }
    /// Current arms of LP `l` of contact `c` from a's and from b's centroid, world frame, m.
    pub fn arms(&self, c: usize, l: usize) -> ([f64; 3], [f64; 3]) {
        use super::v3::{add, mat_vec};
        let (a, b) = (self.contacts.a[c] as usize, self.contacts.b[c] as usize);
        let r = self.lps.arm(l);
        (
            mat_vec(&self.blocks.turn[a], r),
            mat_vec(&self.blocks.turn[b], add(r, self.contacts.arm_b[c])),
        )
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
            + v(&b.turn)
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
            + v(&c.arm_b)
            + v(&c.kn)
            + v(&c.ks)
            + v(&c.tan_phi)
            + v(&c.roundoff_gap)
            + v(&c.lp_start)
            + v(&c.force)
            + v(&c.moment_a)
            + v(&c.moment_b)
            + v(&c.slipping)
            + v(&c.joint)
            + v(&c.elastic)
            + v(&c.dissipated);
        let l = &self.lps;
        let lps = (0..3).map(|k| v(&l.arm[k]) + v(&l.shear[k])).sum::<usize>()
            + v(&l.area)
            + v(&l.cohesion)
            + v(&l.tension)
            + v(&l.cn)
            + v(&l.cs);
        (blocks, contacts, lps)
    }
}
