//! Conjugate gradient with the block-Jacobi preconditioner: the inverse of each free block's
//! own 6×6 stiffness, applied to its six residual components. The product K·p is
//! matrix-free on the LP arrays ([`System::apply`]), so the memory is a few vectors of 6 per
//! block besides the model.

use super::system::System;
use super::{dot, norm, EquilibriumError, EquilibriumOptions};
use crate::dynamics::model::Model;
use rayon::prelude::*;

/// The inverse 6×6 diagonal blocks, row-major.
pub(crate) struct BlockJacobi {
    inv: Vec<[f64; 36]>,
}

impl BlockJacobi {
    /// Inverts every diagonal block; a block that is singular relative to its own diagonal
    /// (Jacobi-scaled pivot below 1e-12) is reported with its model index.
    pub fn new(sys: &System, diag: &[[f64; 36]]) -> Result<Self, EquilibriumError> {
        let inv: Vec<Result<[f64; 36], EquilibriumError>> = diag
            .par_iter()
            .enumerate()
            .map(|(s, d)| {
                let block = sys.block[s] as usize;
                if !d.iter().all(|v| v.is_finite()) {
                    return Err(EquilibriumError::NotFinite { block });
                }
                invert_spd6(d).ok_or(EquilibriumError::SingularBlock { block })
            })
            .collect();
        Ok(BlockJacobi {
            inv: inv.into_iter().collect::<Result<_, _>>()?,
        })
    }

    /// z = M⁻¹·r
    fn apply(&self, r: &[f64], z: &mut [f64]) {
        z.par_chunks_mut(6)
            .zip(r.par_chunks(6))
            .zip(self.inv.par_iter())
            .for_each(|((zs, rs), m)| {
                for p in 0..6 {
                    zs[p] = (0..6).map(|q| m[6 * p + q] * rs[q]).sum();
                }
            });
    }
}

/// Inverse of a symmetric positive definite 6×6 matrix by Cholesky of its Jacobi-scaled form
/// (unit diagonal, so the pivot test is scale-free); `None` when it is not positive definite
/// to 1e-12.
pub(crate) fn invert_spd6(a: &[f64; 36]) -> Option<[f64; 36]> {
    let mut s = [0.0; 6];
    for i in 0..6 {
        let d = a[7 * i];
        if !(d > 0.0) {
            return None;
        }
        s[i] = 1.0 / d.sqrt();
    }
    let mut l = [[0.0f64; 6]; 6];
    for j in 0..6 {
        let mut d = a[7 * j] * s[j] * s[j];
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        if !(d > 1e-12) {
            return None;
        }
        let dj = d.sqrt();
        l[j][j] = dj;
        for i in j + 1..6 {
            let mut v = 0.5 * (a[6 * i + j] + a[6 * j + i]) * s[i] * s[j];
            for k in 0..j {
                v -= l[i][k] * l[j][k];
            }
            l[i][j] = v / dj;
        }
    }
    // Inverse of the scaled matrix column by column, then unscale.
    let mut inv = [0.0; 36];
    for c in 0..6 {
        let mut y = [0.0; 6];
        for i in 0..6 {
            let mut v = if i == c { 1.0 } else { 0.0 };
            for k in 0..i {
                v -= l[i][k] * y[k];
            }
            y[i] = v / l[i][i];
        }
        let mut x = [0.0; 6];
        for i in (0..6).rev() {
            let mut v = y[i];
            for k in i + 1..6 {
                v -= l[k][i] * x[k];
            }
            x[i] = v / l[i][i];
        }
        for i in 0..6 {
            inv[6 * i + c] = x[i] * s[i] * s[c];
        }
    }
    Some(inv)
}

/// Solves K·x = f by PCG from x = 0 until ‖f − K·x‖ ≤ `target`: the solution and the
/// iterations made.
pub(crate) fn solve(
    sys: &System,
    m: &Model,
    pre: &BlockJacobi,
    f: &[f64],
    target: f64,
    opts: &EquilibriumOptions,
) -> Result<(Vec<f64>, usize), EquilibriumError> {
    let n = f.len();
    let nf = norm(f);
    let mut x = vec![0.0; n];
    if nf <= target {
        return Ok((x, 0));
    }
    let mut r = f.to_vec();
    let mut z = vec![0.0; n];
    let mut q = vec![0.0; n];
    pre.apply(&r, &mut z);
    let mut p = z.clone();
    let mut rz = dot(&r, &z);
    let mut rn = nf;
    let mut scratch = Vec::new();
    for it in 1..=opts.max_iterations {
        if it % 16 == 0 && crate::interrupt::requested() {
            return Err(EquilibriumError::Interrupted);
        }
        sys.apply_with(m, &p, &mut q, &mut scratch);
        let pq = dot(&p, &q);
        // A direction of zero or negative energy: a mechanism, relative to the preconditioned
        // norm of the same direction.
        if !(pq > 1e-14 * rz.abs()) || !pq.is_finite() {
            return Err(EquilibriumError::IllConditioned { residual: rn / nf });
        }
        let alpha = rz / pq;
        x.par_iter_mut()
            .zip(p.par_iter())
            .for_each(|(xi, pi)| *xi += alpha * pi);
        r.par_iter_mut()
            .zip(q.par_iter())
            .for_each(|(ri, qi)| *ri -= alpha * qi);
        rn = norm(&r);
        if rn <= target {
            return Ok((x, it));
        }
        // A residual a million times the load's: round-off has taken over a nearly singular
        // system (CG on an SPD one never gets there).
        if !(rn <= 1e6 * nf) {
            return Err(EquilibriumError::IllConditioned { residual: rn / nf });
        }
        pre.apply(&r, &mut z);
        let rz_new = dot(&r, &z);
        let beta = rz_new / rz;
        rz = rz_new;
        p.par_iter_mut()
            .zip(z.par_iter())
            .for_each(|(pi, zi)| *pi = zi + beta * *pi);
    }
    Err(EquilibriumError::NotConverged {
        iterations: opts.max_iterations,
        residual: rn / nf,
    })
}
