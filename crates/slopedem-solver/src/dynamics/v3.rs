//! Small fixed-size vector, matrix and quaternion helpers on plain arrays, for the hot loops
//! (predictable code generation over structure-of-arrays data).

/// The current normal (out of a) of a contact whose set-up normal is `n0` (a's outward face
/// normal), for turns `turn_a`, `turn_b` since set-up; `fixed`: one of the two blocks is fixed.
/// - With a fixed block: that block's face normal, which never turns (the contact plane is
///   the fixed face, whichever block the contact lists first).
/// - Between two free blocks: the bisector of a's rotated normal and the reverse of b's,
///   (T_a·n0 + T_b·n0)/|…|, so that swapping a and b only flips its sign and the block order
///   does not change the result (issue 12); T_a·n0 once the two faces have turned more than
///   90° apart, where the bisector degenerates and the fixed contact topology no longer
///   describes the blocks anyway.
#[inline(always)]
pub fn contact_normal(turn_a: &[f64; 9], turn_b: &[f64; 9], n0: [f64; 3], fixed: bool) -> [f64; 3] {
    if fixed {
        return n0;
    }
    let (na, nb) = (mat_vec(turn_a, n0), mat_vec(turn_b, n0));
    if dot(na, nb) <= 0.0 {
        return na;
    }
    let s = add(na, nb);
    scale(s, 1.0 / dot(s, s).sqrt())
}

/// a + b
#[inline(always)]
pub fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
/// a − b
#[inline(always)]
pub fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
/// s·a
#[inline(always)]
pub fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}
/// a·b
#[inline(always)]
pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
/// a × b
#[inline(always)]
pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
/// M·v for a row-major 3×3 matrix.
#[inline(always)]
pub fn mat_vec(m: &[f64; 9], v: [f64; 3]) -> [f64; 3] {
    [
        m[0] * v[0] + m[1] * v[1] + m[2] * v[2],
        m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
        m[6] * v[0] + m[7] * v[1] + m[8] * v[2],
    ]
}
/// Mᵀ·v for a row-major 3×3 matrix.
#[inline(always)]
pub fn mat_t_vec(m: &[f64; 9], v: [f64; 3]) -> [f64; 3] {
    [
        m[0] * v[0] + m[3] * v[1] + m[6] * v[2],
        m[1] * v[0] + m[4] * v[1] + m[7] * v[2],
        m[2] * v[0] + m[5] * v[1] + m[8] * v[2],
    ]
}

/// Hamilton product p ⊗ q of quaternions stored (w, x, y, z).
#[inline(always)]
pub fn qmul(p: [f64; 4], q: [f64; 4]) -> [f64; 4] {
    [
        p[0] * q[0] - p[1] * q[1] - p[2] * q[2] - p[3] * q[3],
        p[0] * q[1] + p[1] * q[0] + p[2] * q[3] - p[3] * q[2],
        p[0] * q[2] - p[1] * q[3] + p[2] * q[0] + p[3] * q[1],
        p[0] * q[3] + p[1] * q[2] - p[2] * q[1] + p[3] * q[0],
    ]
}

/// Rescales a quaternion to unit length.
#[inline(always)]
pub fn q_normalize(q: [f64; 4]) -> [f64; 4] {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    [q[0] / n, q[1] / n, q[2] / n, q[3] / n]
}

/// Rotation matrix (row-major) of a unit quaternion.
#[inline(always)]
pub fn q_to_mat(q: [f64; 4]) -> [f64; 9] {
    let [w, x, y, z] = q;
    [
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - w * z),
        2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        1.0 - 2.0 * (x * x + y * y),
    ]
}

/// Rotation vector (axis × angle, angle in [0, π]) of a unit quaternion.
pub fn q_to_rotation_vector(q: [f64; 4]) -> [f64; 3] {
    let q = if q[0] < 0.0 {
        [-q[0], -q[1], -q[2], -q[3]]
    } else {
        q
    };
    let s = (q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if s < 1e-300 {
        return [0.0; 3];
    }
    let angle = 2.0 * s.atan2(q[0]);
    [q[1] / s * angle, q[2] / s * angle, q[3] / s * angle]
}

/// Conjugate (inverse of a unit quaternion).
#[inline(always)]
pub fn q_conj(q: [f64; 4]) -> [f64; 4] {
    [q[0], -q[1], -q[2], -q[3]]
}
