//! The sparse Cholesky path: K assembled once from the contacts' 6×6 blocks (block triplets
//! scattered into a block pattern, expanded to a scalar upper-triangular CSC matrix), a fill-
//! reducing approximate minimum degree ordering of the block graph (each block's six unknowns
//! kept together, which also gives faer's supernodal factorisation dense 6-wide columns), and
//! faer's supernodal LLᵀ.

use super::system::System;
use super::EquilibriumError;
use crate::dynamics::model::Model;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{LltError, LltRegularization};
use faer::perm::PermRef;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, LltRef, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::{FaerError, SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

/// The upper block pattern (diagonal included, rows sorted, the diagonal last in a column).
struct Pattern {
    col_ptr: Vec<usize>,
    row: Vec<usize>,
}

fn oom(e: FaerError) -> EquilibriumError {
    EquilibriumError::OutOfMemory(format!("{e:?}"))
}

impl Pattern {
    fn new(sys: &System, m: &Model) -> Self {
        let nb = sys.block.len();
        let mut pairs: Vec<(u32, u32)> = (0..m.n_contacts())
            .filter_map(|c| {
                let (a, b) = (
                    sys.slot(m.contacts.a[c] as usize)?,
                    sys.slot(m.contacts.b[c] as usize)?,
                );
                Some(((a.max(b)) as u32, (a.min(b)) as u32))
            })
            .collect();
        pairs.extend((0..nb as u32).map(|s| (s, s)));
        pairs.sort_unstable();
        pairs.dedup();
        let mut col_ptr = vec![0usize; nb + 1];
        for &(c, _) in &pairs {
            col_ptr[c as usize + 1] += 1;
        }
        for j in 0..nb {
            col_ptr[j + 1] += col_ptr[j];
        }
        let row = pairs.iter().map(|&(_, r)| r as usize).collect();
        Pattern { col_ptr, row }
    }

    fn n(&self) -> usize {
        self.col_ptr.len() - 1
    }

    fn symbolic(&self) -> SymbolicSparseColMatRef<'_, usize> {
        SymbolicSparseColMatRef::new_checked(self.n(), self.n(), &self.col_ptr, None, &self.row)
    }

    /// Position of block (i, j), i ≤ j.
    fn pos(&self, i: usize, j: usize) -> usize {
        let (s, e) = (self.col_ptr[j], self.col_ptr[j + 1]);
        s + self.row[s..e]
            .binary_search(&i)
            .expect("block in the pattern")
    }
}

/// The AMD ordering and symbolic factor of the block graph.
fn block_symbolic(p: &Pattern) -> Result<SymbolicCholesky<usize>, EquilibriumError> {
    factorize_symbolic_cholesky(
        p.symbolic(),
        Side::Upper,
        SymmetricOrdering::Amd,
        Default::default(),
    )
    .map_err(oom)
}

/// Estimated bytes of the scalar Cholesky factor: the block factor's stored values, 36 per
/// off-diagonal 6×6 block and 21 per diagonal block, 8 bytes each.
pub(crate) fn estimate_factor_bytes(sys: &System, m: &Model) -> Result<usize, EquilibriumError> {
    let p = Pattern::new(sys, m);
    let nb = p.n();
    let s = block_symbolic(&p)?;
    let len = s.len_val();
    Ok(8 * (36 * len.saturating_sub(nb) + 21 * nb))
}

/// The numeric factor.
pub(crate) struct Factor {
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f64>,
}

impl Factor {
    /// Assembles K at `m`'s state and factors it.
    pub fn new(sys: &System, m: &Model) -> Result<Self, EquilibriumError> {
        let p = Pattern::new(sys, m);
        let nb = p.n();
        // Block values: every contact's blocks scattered into the pattern (the block
        // triplets (a, a, K_aa), (b, b, K_bb), (min, max, K_ab or K_abᵀ), duplicates summed).
        let mut bv = vec![[0.0f64; 36]; p.row.len()];
        for c in 0..m.n_contacts() {
            if !sys.active[c] {
                continue;
            }
            let sa = sys.slot(m.contacts.a[c] as usize);
            let sb = sys.slot(m.contacts.b[c] as usize);
            let k = System::contact_blocks(m, c, &sys.mode);
            let mut add = |pos: usize, blk: &[f64; 36], transpose: bool| {
                let t = &mut bv[pos];
                for r in 0..6 {
                    for q in 0..6 {
                        t[6 * r + q] += if transpose {
                            blk[6 * q + r]
                        } else {
                            blk[6 * r + q]
                        };
                    }
                }
            };
            if let Some(a) = sa {
                add(p.pos(a, a), &k[0], false);
            }
            if let Some(b) = sb {
                add(p.pos(b, b), &k[2], false);
            }
            if let (Some(a), Some(b)) = (sa, sb) {
                if a < b {
                    add(p.pos(a, b), &k[1], false);
                } else {
                    add(p.pos(b, a), &k[1], true);
                }
            }
        }
        // Scalar upper CSC: column 6J+q holds rows 6I..6I+6 of every block I < J in the
        // column, then rows 6J..=6J+q of the diagonal block.
        let n = 6 * nb;
        let mut col_ptr = Vec::with_capacity(n + 1);
        col_ptr.push(0usize);
        let mut nnz = 0usize;
        for j in 0..nb {
            let off = p.col_ptr[j + 1] - p.col_ptr[j] - 1;
            for q in 0..6 {
                nnz += 6 * off + q + 1;
                col_ptr.push(nnz);
            }
        }
        let mut row_idx = Vec::with_capacity(nnz);
        let mut val = Vec::with_capacity(nnz);
        for j in 0..nb {
            let (s, e) = (p.col_ptr[j], p.col_ptr[j + 1]);
            for q in 0..6 {
                for k in s..e - 1 {
                    let i = p.row[k];
                    for r in 0..6 {
                        row_idx.push(6 * i + r);
                        val.push(bv[k][6 * r + q]);
                    }
                }
                for r in 0..=q {
                    row_idx.push(6 * j + r);
                    val.push(bv[e - 1][6 * r + q]);
                }
            }
        }
        drop(bv);
        // The block ordering, expanded to six unknowns per block.
        let bs = block_symbolic(&p)?;
        let (mut fwd, mut inv) = (vec![0usize; n], vec![0usize; n]);
        match bs.perm() {
            Some(bp) => {
                let (bf, bi) = bp.arrays();
                for k in 0..nb {
                    for q in 0..6 {
                        fwd[6 * k + q] = 6 * bf[k] + q;
                        inv[6 * k + q] = 6 * bi[k] + q;
                    }
                }
            }
            None => {
                for (k, (f, i)) in fwd.iter_mut().zip(inv.iter_mut()).enumerate() {
                    *f = k;
                    *i = k;
                }
            }
        }
        drop(bs);
        drop(p);
        let a_sym = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
        let symbolic = factorize_symbolic_cholesky(
            a_sym,
            Side::Upper,
            SymmetricOrdering::Custom(PermRef::new_checked(&fwd, &inv, n)),
            Default::default(),
        )
        .map_err(oom)?;
        let mut values = Vec::new();
        values
            .try_reserve_exact(symbolic.len_val())
            .map_err(|_| oom(FaerError::OutOfMemory))?;
        values.resize(symbolic.len_val(), 0.0);
        let par = Par::rayon(0);
        let req = symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default());
        let mut mem = MemBuffer::try_new(req).map_err(|_| oom(FaerError::OutOfMemory))?;
        let a = SparseColMatRef::new(a_sym, &val);
        let r = symbolic.factorize_numeric_llt::<f64>(
            &mut values,
            a,
            Side::Upper,
            LltRegularization::default(),
            par,
            MemStack::new(&mut mem),
            Default::default(),
        );
        match r {
            Ok(_) => {}
            Err(LltError::NonPositivePivot { index }) => {
                let orig = fwd
                    .get(index)
                    .copied()
                    .unwrap_or(index.min(n.saturating_sub(1)));
                return Err(EquilibriumError::Singular {
                    block: sys.block[orig / 6] as usize,
                    unknown: orig % 6,
                });
            }
        }
        if !values.iter().all(|v| v.is_finite()) {
            return Err(EquilibriumError::IllConditioned {
                residual: f64::INFINITY,
            });
        }
        Ok(Factor { symbolic, values })
    }

    /// Values stored in L.
    pub fn values(&self) -> usize {
        self.values.len()
    }

    /// x = K⁻¹·f
    pub fn solve(&self, f: &[f64]) -> Vec<f64> {
        let mut x = f.to_vec();
        let n = x.len();
        let par = Par::rayon(0);
        let req = self.symbolic.solve_in_place_scratch::<f64>(1, par);
        let mut mem = MemBuffer::new(req);
        LltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut x, n, 1),
            par,
            MemStack::new(&mut mem),
        );
        x
    }
}
