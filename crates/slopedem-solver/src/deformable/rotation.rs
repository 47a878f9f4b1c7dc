//! The best-fit rotation of a deformable block's 25 points: the rotation part R of the
//! deformation gradient F = R·U (polar decomposition). The internal springs act in the frame
//! it turns (co-rotation), so a block that turns without deforming stores no energy, and the
//! result's `rotation` of a deformable block is this R.
//!
//! F is the mass-weighted least-squares fit x_i − x_0 ≈ F·X_i of the current positions x to
//! the rest positions X (box frame); R is found by the iteration of Müller, Bender, Chentanez
//! and Macklin ("A robust method to extract the rotational part of deformations", 2016),
//! warm-started from the last step's rotation: it converges in one or two sweeps per step and
//! never inverts F, so a flattened block still has a rotation.

use super::{BoxPoints, POINTS};
use crate::dynamics::v3::{add, cross, dot, q_normalize, q_to_mat, qmul, scale, sub};

/// Sweeps of the iteration at most.
const MAX_SWEEPS: usize = 32;
/// Angle of the last correction below which the rotation has converged, rad.
const CONVERGED: f64 = 1e-14;

/// F = Σ m_i·(x_i − x_0)·X_iᵀ · diag(1/Σ m·X_a²), row-major (box frame → world), for the
/// points' world positions `x` (index 0 the centroid).
pub fn deformation_gradient(bp: &BoxPoints, x: &[[f64; 3]]) -> [f64; 9] {
    debug_assert_eq!(x.len(), POINTS);
    let mut f = [0.0; 9];
    for i in 1..POINTS {
        let d = sub(x[i], x[0]);
        let (xr, m) = (bp.rest[i], bp.mass[i]);
        for r in 0..3 {
            for c in 0..3 {
                f[3 * r + c] += m * d[r] * xr[c];
            }
        }
    }
    for r in 0..3 {
        for c in 0..3 {
            f[3 * r + c] *= bp.inv_second[c];
        }
    }
    f
}

/// The rotation part of `f` (row-major) as a unit quaternion, starting from `q`.
pub fn polar_rotation(f: &[f64; 9], q: [f64; 4]) -> [f64; 4] {
    let mut q = q;
    let col = |m: &[f64; 9], k: usize| [m[k], m[3 + k], m[6 + k]];
    for _ in 0..MAX_SWEEPS {
        let r = q_to_mat(q);
        let (mut num, mut den) = ([0.0; 3], 0.0);
        for k in 0..3 {
            num = add(num, cross(col(&r, k), col(f, k)));
            den += dot(col(&r, k), col(f, k));
        }
        let w = scale(num, 1.0 / (den.abs() + 1e-300));
        let angle = dot(w, w).sqrt();
        if angle.is_nan() || angle <= CONVERGED {
            break;
        }
        let (s, c) = (0.5 * angle).sin_cos();
        let axis = scale(w, s / angle);
        q = q_normalize(qmul([c, axis[0], axis[1], axis[2]], q));
    }
    q
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::v3::mat_vec;
    use crate::scene::DeformableSpec;

    #[test]
    fn a_turned_and_stretched_block_gives_back_its_turn() {
        let spec = DeformableSpec {
            young: 1e9,
            poisson: 0.2,
            indent: 0.0,
        };
        let bp = BoxPoints::new([2.0, 1.0, 0.5], 2600.0, &spec);
        // 0.7 rad about (1, 2, 2)/3, then a stretch of 1% along the box's x.
        let (s, c) = (0.35f64).sin_cos();
        let turn = [c, s / 3.0, 2.0 * s / 3.0, 2.0 * s / 3.0];
        let r = q_to_mat(turn);
        let x: Vec<[f64; 3]> = bp
            .rest
            .iter()
            .map(|p| add([5.0, -1.0, 2.0], mat_vec(&r, [1.01 * p[0], p[1], p[2]])))
            .collect();
        let q = polar_rotation(&deformation_gradient(&bp, &x), [1.0, 0.0, 0.0, 0.0]);
        let dq = qmul(q, crate::dynamics::v3::q_conj(turn));
        let miss = crate::dynamics::v3::q_to_rotation_vector(dq);
        assert!(dot(miss, miss).sqrt() < 1e-12, "{miss:?}");
    }
}
