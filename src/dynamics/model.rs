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
/// `lp_start[c]..lp_start[c+1]` in [`LumpedPoints`].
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

/// Per-lumped-point data (structure of arrays).
#[derive(Debug, Clone, Default)]
pub struct LumpedPoints {
    /// LP material point on a, relative to a's centroid, a's body frame, m.
    pub ra: Vec<[f64; 3]>,
    /// LP material point on b, relative to b's centroid, b's body frame, m.
    pub rb: Vec<[f64; 3]>,
    /// Normal spring kn·Ai, N/m.
    pub kn: Vec<f64>,
    /// Shear spring ks·Ai, N/m.
    pub ks: Vec<f64>,
    /// Remaining peak cohesion force c·Ai, N (0 once the LP slipped or opened).
    pub cohesion: Vec<f64>,
    /// Remaining peak tensile force t·Ai, N (0 once the LP slipped or opened).
    pub tension: Vec<f64>,
    /// Normal dashpot 2ζc·sqrt(m_eff·kn·Ai), N·s/m (contact damping only).
    pub cn: Vec<f64>,
    /// Shear dashpot 2ζc·sqrt(m_eff·ks·Ai), N·s/m (contact damping only).
    pub cs: Vec<f64>,
    /// Shear force on b, world frame, N (updated incrementally).
    pub shear: Vec<[f64; 3]>,
    /// Area, m² (kept for reports).
    pub area: Vec<f64>,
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
    /// Number of lumped points.
    pub fn n_lps(&self) -> usize {
        self.lps.kn.len()
    }
}
