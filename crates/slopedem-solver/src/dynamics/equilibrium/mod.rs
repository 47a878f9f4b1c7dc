//! Static elastic equilibrium of the free blocks (contract 1.1 §1, `control.initial:
//! "equilibrium"`): the state the explicit loop starts from.
//!
//! Every lumped point (LP) is taken as closed and bonded, with linear springs kn·Ai along its
//! normal and ks·Ai in the two tangential directions, no strength limit and tension allowed.
//! The unknowns are 6 per supported free block: a translation u and a small rotation θ about
//! its centroid, world frame. An LP's relative displacement is
//! d = (u_a + θ_a × r_a) − (u_b + θ_b × r_b) at its two material points, the force it puts on
//! b is K_l·d with K_l = kn·Ai·n·nᵀ + ks·Ai·(I − n·nᵀ), and the stiffness K is assembled from the
//! model's LP arrays. The right-hand side is the per-block external force and
//! moment ([`StaticLoads`]; gravity m·g today, every later static load through the same
//! vectors) plus the contact forces already present in the given state (initial overlaps,
//! stored shear).
//!
//! Solvers ([`Method`]): a sparse Cholesky factor (faer, LLᵀ, supernodal, with an approximate
//! minimum degree ordering computed on the block graph and expanded to the 6 unknowns of each
//! block) when its estimated size fits [`EquilibriumOptions::max_factor_bytes`]; otherwise a
//! conjugate gradient preconditioned by the inverse 6×6 diagonal block of each free block,
//! matrix-free on the LP arrays (nothing but a few vectors of 6 per block is stored).
//!
//! Free blocks that no chain of contacts ties to a fixed block have no static equilibrium:
//! they get no unknowns, stay as given, and are listed in [`Equilibrium::unsupported`].
//!
//! [`apply_equilibrium`] moves a model to the equilibrium state (positions, orientations,
//! zero velocities, the equilibrium shear force of every LP); [`settle_equilibrium`] solves,
//! applies, and then corrects the state with the same factor (modified Newton) until the
//! kernel's own geometrically exact force law balances the loads to round-off, so that the
//! first step of the explicit loop sees no out-of-balance force.

// Small dense kernels (6×6, 3×6) read as the formulas with explicit indices, and the
// negated comparisons are there to reject NaN along with the out-of-range values.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

mod admissible;
mod apply;
mod cholesky;
mod pcg;
mod system;
#[cfg(test)]
mod tests;

pub use admissible::{settle_admissible, Admissible, StrengthRule};
pub use apply::{apply_equilibrium, net_forces, settle_equilibrium};

use super::model::Model;
use std::time::Instant;
use system::System;

/// Static external loads on the free blocks: a force through the centroid and a moment about
/// the centroid, per free block (model order, `0..n_free`), world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticLoads {
    /// Force on each free block, N.
    pub force: Vec<[f64; 3]>,
    /// Moment on each free block about its centroid, N·m.
    pub moment: Vec<[f64; 3]>,
}

impl StaticLoads {
    /// No load on any of `n_free` blocks.
    pub fn zero(n_free: usize) -> Self {
        StaticLoads {
            force: vec![[0.0; 3]; n_free],
            moment: vec![[0.0; 3]; n_free],
        }
    }

    /// The weight m·g of every free block of `model`.
    pub fn gravity(model: &Model) -> Self {
        Self::of(model, &super::Gravity(model.gravity))
    }

    /// The loads of `term` (its [`super::BlockTerm::load`], the step loop's own force law) on
    /// every free block of `model`: the static right-hand side of the terms that do not
    /// depend on time or velocity.
    pub fn of(model: &Model, term: &impl super::BlockTerm) -> Self {
        let n = model.blocks.n_free;
        let mut loads = Self::zero(n);
        for i in 0..n {
            term.load(
                i,
                model.blocks.mass[i],
                &mut loads.force[i],
                &mut loads.moment[i],
            );
        }
        loads
    }

    /// Adds a force on free block `block`, acting at the world point `point` (its centroid
    /// when `None`): the force and its moment about the current centroid.
    pub fn add_force(
        &mut self,
        model: &Model,
        block: usize,
        force: [f64; 3],
        point: Option<[f64; 3]>,
    ) {
        use super::v3::{add, sub};
        self.force[block] = add(self.force[block], force);
        if let Some(p) = point {
            let r = sub(p, model.blocks.pos[block]);
            self.moment[block] = add(self.moment[block], cross(r, force));
        }
    }

    /// Adds a moment (about the centroid) on free block `block`.
    pub fn add_moment(&mut self, block: usize, moment: [f64; 3]) {
        self.moment[block] = super::v3::add(self.moment[block], moment);
    }
}

/// The linear solver that produced an equilibrium.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Sparse Cholesky factor LLᵀ (faer, supernodal, block AMD ordering).
    Cholesky,
    /// Conjugate gradient with the block-Jacobi (6×6) preconditioner, matrix-free.
    Pcg,
}

impl Method {
    /// The name reported in the result (`initial.method`): `"cholesky"` or `"pcg"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Cholesky => "cholesky",
            Method::Pcg => "pcg",
        }
    }
}

/// Which solver to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MethodChoice {
    /// Cholesky when the estimated factor fits [`EquilibriumOptions::max_factor_bytes`], PCG
    /// otherwise.
    #[default]
    Auto,
    /// Always the sparse Cholesky factor.
    Cholesky,
    /// Always PCG.
    Pcg,
}

/// Settings of the equilibrium solve. Every tolerance is relative (to the load, the scene's
/// own stiffness, weight and block size), never in metres or newtons.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EquilibriumOptions {
    /// Solver selection.
    pub method: MethodChoice,
    /// Largest Cholesky factor `Auto` accepts, bytes (8 per stored value of L, as estimated
    /// from the symbolic factorisation of the block graph, 36 values per off-diagonal 6×6
    /// block). Default 128 MiB. The factor's fill and flops grow faster than PCG's cost on
    /// three-dimensional block assemblies: measured on cube grids on this project's 2-core
    /// machines, 10³ blocks factor to 13 MB in 0.2 s, but 22³ (10⁴) to 0.5 GB in ~16 s
    /// wall under load, where PCG takes ~250 iterations and a few seconds; so the factor is
    /// kept for models up to a few thousand blocks (and for any model whose graph is thin:
    /// slopes, columns), and large blocky volumes go to PCG.
    pub max_factor_bytes: usize,
    /// PCG stops when ‖f − K·u‖ ≤ `tolerance`·‖f‖ (recursive residual). Default 1e-12.
    pub tolerance: f64,
    /// PCG iteration cap (then [`EquilibriumError::NotConverged`]). Default 100 000.
    pub max_iterations: usize,
    /// Largest accepted relative residual ‖K·u − f‖/‖f‖ of the final solution, from an
    /// independent matrix-free product; above it the system is reported ill-conditioned.
    /// Default 1e-8.
    pub accept_residual: f64,
    /// Largest number of modified-Newton corrections [`settle_equilibrium`] makes to balance
    /// the kernel's geometrically exact forces. Default 5.
    pub corrections: usize,
    /// [`settle_equilibrium`] stops correcting when every free block's out-of-balance force is
    /// below `balance`·W and its moment below `balance`·W·L (W the largest block load, L
    /// the block's size), or when a correction no longer halves that (the round-off floor of
    /// the kernel's gap, a difference of stored coordinates: about kn·A·ε·|x|/W, ~1e-11 for
    /// unit blocks near the origin). Default 1e-12.
    pub balance: f64,
}

impl Default for EquilibriumOptions {
    fn default() -> Self {
        EquilibriumOptions {
            method: MethodChoice::Auto,
            max_factor_bytes: 128 << 20,
            tolerance: 1e-12,
            max_iterations: 100_000,
            accept_residual: 1e-8,
            corrections: 5,
            balance: 1e-12,
        }
    }
}

/// A static equilibrium: the displacement of every free block from the given state.
#[derive(Debug, Clone, PartialEq)]
pub struct Equilibrium {
    /// The solver used.
    pub method: Method,
    /// Centroid displacement of each free block (model order), m; zero for unsupported ones.
    pub displacement: Vec<[f64; 3]>,
    /// Small rotation (axis × angle) of each free block about its centroid, world frame, rad.
    pub rotation: Vec<[f64; 3]>,
    /// Model indices of the free blocks that no chain of contacts ties to a fixed block:
    /// they have no equilibrium and stay as given (the caller warns, naming them).
    pub unsupported: Vec<usize>,
    /// ‖K·u − f‖/‖f‖ of the linear system, from an independent matrix-free product over the
    /// LP arrays (0 when there is no load).
    pub residual: f64,
    /// Wall time of the solve (and, for [`settle_equilibrium`], of the corrections), s.
    pub seconds: f64,
    /// Largest equilibrium displacement of a block: |u| + |θ|·L, L the block's size
    /// (sqrt(2·tr I/m): the edge of a cube), m.
    pub max_displacement: f64,
    /// Unknowns solved for (6 per supported free block).
    pub unknowns: usize,
    /// PCG iterations (summed over the corrections), 0 for Cholesky.
    pub iterations: usize,
    /// Values stored in the Cholesky factor (0 for PCG).
    pub factor_values: usize,
    /// Estimated Cholesky factor size that decided the method, bytes (0 when not estimated).
    pub estimated_factor_bytes: usize,
    /// Modified-Newton corrections made by [`settle_equilibrium`] (0 from
    /// [`solve_equilibrium`]).
    pub corrections: usize,
    /// Largest out-of-balance force of a free block after [`settle_equilibrium`], relative to
    /// the largest block load (NaN-free; 0 from [`solve_equilibrium`]).
    pub imbalance: f64,
    /// Elastic energy of the springs at the equilibrium, J: the kernel's account at the
    /// settled state from [`settle_equilibrium`], ½·uᵀ·K·u (= ½·uᵀ·f) from
    /// [`solve_equilibrium`].
    pub elastic_energy: f64,
}

/// Why an equilibrium could not be found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EquilibriumError {
    /// The model has deformable blocks, whose internal springs the static system does not
    /// model (contract 1.1 §7: such a scene starts at rest).
    #[error("the equilibrium start does not model the internal springs of deformable blocks")]
    Deformable,
    /// The loads do not have one entry per free block.
    #[error("static loads give {got} blocks, the model has {expected} free blocks")]
    LoadsLength {
        /// Free blocks of the model.
        expected: usize,
        /// Entries in the loads.
        got: usize,
    },
    /// A load or a stiffness is not finite.
    #[error("free block {block}: its load or contact stiffness is not finite")]
    NotFinite {
        /// Model index of the block.
        block: usize,
    },
    /// A supported block's own springs do not restrain all six of its rigid motions (its 6×6
    /// diagonal stiffness block is singular, e.g. zero ks or collinear LPs).
    #[error("free block {block}: its contacts do not restrain all six rigid-body motions (singular 6x6 stiffness)")]
    SingularBlock {
        /// Model index of the block.
        block: usize,
    },
    /// The assembled stiffness is not positive definite (a mechanism).
    #[error("the stiffness matrix is singular: a mechanism (non-positive pivot at unknown {unknown} of free block {block})")]
    Singular {
        /// Model index of the block whose unknown had the pivot.
        block: usize,
        /// Unknown (0..6: ux, uy, uz, θx, θy, θz) of that block.
        unknown: usize,
    },
    /// The solution does not satisfy the system to [`EquilibriumOptions::accept_residual`].
    #[error(
        "the stiffness matrix is ill-conditioned: relative residual {residual:e} after refinement"
    )]
    IllConditioned {
        /// ‖K·u − f‖/‖f‖ reached.
        residual: f64,
    },
    /// The run was asked to stop ([`crate::interrupt`]) while the solve ran.
    #[error("interrupted: the run was asked to stop")]
    Interrupted,
    /// PCG hit its iteration cap.
    #[error("PCG did not converge in {iterations} iterations (relative residual {residual:e})")]
    NotConverged {
        /// Iterations made.
        iterations: usize,
        /// Relative residual reached.
        residual: f64,
    },
    /// faer could not allocate the factor or its workspace.
    #[error("out of memory in the sparse factorisation: {0}")]
    OutOfMemory(String),
}

/// A prepared linear solver for the stiffness of one model (the given state).
enum Solver {
    Cholesky(Box<cholesky::Factor>),
    Pcg(pcg::BlockJacobi),
}

/// The linear system of a model: its unknowns and the solver ready to use.
struct Prepared {
    sys: System,
    solver: Solver,
    estimated_factor_bytes: usize,
}

impl Prepared {
    fn new(model: &Model, opts: &EquilibriumOptions) -> Result<Self, EquilibriumError> {
        Self::build(System::new(model), model, opts)
    }

    /// The solver for the unknowns of `sys` (with its LP modes) at `model`'s state.
    fn build(
        sys: System,
        model: &Model,
        opts: &EquilibriumOptions,
    ) -> Result<Self, EquilibriumError> {
        let diag = sys.diagonal_blocks(model);
        let inv = pcg::BlockJacobi::new(&sys, &diag)?;
        let (method, est) = match opts.method {
            MethodChoice::Pcg => (Method::Pcg, 0),
            MethodChoice::Cholesky => (Method::Cholesky, 0),
            MethodChoice::Auto => {
                if sys.n_dof() == 0 {
                    (Method::Cholesky, 0)
                } else {
                    let est = cholesky::estimate_factor_bytes(&sys, model)?;
                    if est <= opts.max_factor_bytes {
                        (Method::Cholesky, est)
                    } else {
                        (Method::Pcg, est)
                    }
                }
            }
        };
        let solver = match method {
            Method::Cholesky => Solver::Cholesky(Box::new(cholesky::Factor::new(&sys, model)?)),
            Method::Pcg => Solver::Pcg(inv),
        };
        Ok(Prepared {
            sys,
            solver,
            estimated_factor_bytes: est,
        })
    }

    fn method(&self) -> Method {
        match self.solver {
            Solver::Cholesky(_) => Method::Cholesky,
            Solver::Pcg(_) => Method::Pcg,
        }
    }

    /// Solves K·x = rhs (K at `model`'s state for the matrix-free products): the solution,
    /// its relative residual from an independent matrix-free product, and PCG iterations.
    fn solve(
        &self,
        model: &Model,
        rhs: &[f64],
        opts: &EquilibriumOptions,
    ) -> Result<(Vec<f64>, f64, usize), EquilibriumError> {
        let norm_f = norm(rhs);
        if norm_f == 0.0 {
            return Ok((vec![0.0; rhs.len()], 0.0, 0));
        }
        match &self.solver {
            Solver::Cholesky(f) => {
                let mut x = f.solve(rhs);
                let mut res = self.residual(model, &x, rhs);
                // Iterative refinement against the matrix-free product: one or two steps
                // recover round-off; a system they cannot fix is ill-conditioned.
                let mut k = 0;
                while res.1 > 1e-3 * opts.accept_residual.min(1e-10) && k < 2 {
                    let dx = f.solve(&res.0);
                    for (a, b) in x.iter_mut().zip(&dx) {
                        *a += b;
                    }
                    res = self.residual(model, &x, rhs);
                    k += 1;
                }
                if !(res.1 <= opts.accept_residual) {
                    return Err(EquilibriumError::IllConditioned { residual: res.1 });
                }
                Ok((x, res.1, 0))
            }
            Solver::Pcg(m) => {
                let (x, it) = pcg::solve(&self.sys, model, m, rhs, opts.tolerance * norm_f, opts)?;
                let res = self.residual(model, &x, rhs).1;
                if !(res <= opts.accept_residual) {
                    return Err(EquilibriumError::IllConditioned { residual: res });
                }
                Ok((x, res, it))
            }
        }
    }

    /// A correction solve K·dx = r with the factor or preconditioner of the given state (the
    /// model may have moved since): no refinement against the moved model, PCG down to the
    /// absolute `target`.
    fn correction(
        &self,
        model: &Model,
        r: &[f64],
        target: f64,
        opts: &EquilibriumOptions,
    ) -> Result<(Vec<f64>, usize), EquilibriumError> {
        match &self.solver {
            Solver::Cholesky(f) => Ok((f.solve(r), 0)),
            Solver::Pcg(m) => pcg::solve(&self.sys, model, m, r, target, opts),
        }
    }

    /// (rhs − K·x, ‖rhs − K·x‖/‖rhs‖) by the matrix-free product.
    fn residual(&self, model: &Model, x: &[f64], rhs: &[f64]) -> (Vec<f64>, f64) {
        let mut kx = vec![0.0; x.len()];
        self.sys.apply(model, x, &mut kx);
        let r: Vec<f64> = rhs.iter().zip(&kx).map(|(f, k)| f - k).collect();
        let rel = norm(&r) / norm(rhs);
        (r, if rel.is_finite() { rel } else { f64::INFINITY })
    }
}

/// Solves the linear static equilibrium of `model`'s free blocks under `loads` (plus the
/// contact forces already in the given state), without changing the model.
pub fn solve_equilibrium(
    model: &Model,
    loads: &StaticLoads,
    opts: &EquilibriumOptions,
) -> Result<Equilibrium, EquilibriumError> {
    let t0 = Instant::now();
    if !model.deformable.is_empty() {
        return Err(EquilibriumError::Deformable);
    }
    check_loads(model, loads)?;
    let prep = Prepared::new(model, opts)?;
    let rhs = prep.sys.rhs(model, loads, &[]);
    let (x, residual, iterations) = prep.solve(model, &rhs, opts)?;
    let mut eq = Equilibrium {
        method: prep.method(),
        displacement: vec![[0.0; 3]; model.blocks.n_free],
        rotation: vec![[0.0; 3]; model.blocks.n_free],
        unsupported: prep.sys.unsupported.clone(),
        residual,
        seconds: 0.0,
        max_displacement: 0.0,
        unknowns: prep.sys.n_dof(),
        iterations,
        factor_values: match &prep.solver {
            Solver::Cholesky(f) => f.values(),
            Solver::Pcg(_) => 0,
        },
        estimated_factor_bytes: prep.estimated_factor_bytes,
        corrections: 0,
        imbalance: 0.0,
        elastic_energy: 0.5 * dot(&x, &rhs),
    };
    prep.sys.scatter(&x, &mut eq.displacement, &mut eq.rotation);
    eq.max_displacement = max_displacement(model, &eq.displacement, &eq.rotation);
    eq.seconds = t0.elapsed().as_secs_f64();
    Ok(eq)
}

fn check_loads(model: &Model, loads: &StaticLoads) -> Result<(), EquilibriumError> {
    let n = model.blocks.n_free;
    if loads.force.len() != n || loads.moment.len() != n {
        return Err(EquilibriumError::LoadsLength {
            expected: n,
            got: loads.force.len().min(loads.moment.len()),
        });
    }
    for i in 0..n {
        if !loads.force[i]
            .iter()
            .chain(&loads.moment[i])
            .all(|v| v.is_finite())
        {
            return Err(EquilibriumError::NotFinite { block: i });
        }
    }
    Ok(())
}

/// Size of free block `i`: sqrt(2·tr I/m), the edge of a cube of the same inertia.
pub(crate) fn block_size(model: &Model, i: usize) -> f64 {
    let b = &model.blocks;
    let tr: f64 = b.inertia[i].iter().sum();
    (2.0 * tr / b.mass[i]).sqrt()
}

/// max over free blocks of |u| + |θ|·L.
fn max_displacement(model: &Model, u: &[[f64; 3]], th: &[[f64; 3]]) -> f64 {
    (0..u.len())
        .map(|i| len3(u[i]) + len3(th[i]) * block_size(model, i))
        .fold(0.0, f64::max)
}

fn len3(a: [f64; 3]) -> f64 {
    super::v3::dot(a, a).sqrt()
}

fn norm(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum::<f64>().sqrt()
}

fn dot(x: &[f64], y: &[f64]) -> f64 {
    x.iter().zip(y).map(|(a, b)| a * b).sum()
}

pub(crate) use super::v3::cross;
