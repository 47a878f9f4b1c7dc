//! Moving a model to its equilibrium state, and the kernel-consistent corrections.
//!
//! The state is stored the way the step loop keeps it ([`crate::dynamics::BlockState`]): the
//! centroid moves by u; the orientation quaternion (principal frame → world) turns by the
//! unit quaternion of the rotation vector θ on the world side, q ← exp(θ)⊗q, and the turn
//! since set-up is R(q⊗q0*); velocity, angular velocity and angular momentum are zero. Each
//! lumped point's stored shear force (the force on b, world frame, as the kernel keeps it)
//! gains ks·Ai times the relative displacement of its two material points, (Δp_a − Δp_b), and
//! is projected onto the new contact plane, which is exactly what the kernel's incremental
//! rule −ks·Ai·v_rel,t·Δt adds up to over the same motion.

use super::super::model::Model;
use super::super::v3::{
    add, dot, mat_vec, q_conj, q_normalize, q_to_mat, q_to_rotation_vector, qmul, scale, sub,
};
use super::system::System;
use super::{
    block_size, check_loads, len3, max_displacement, Equilibrium, EquilibriumError,
    EquilibriumOptions, Prepared, StaticLoads,
};
use std::time::Instant;

/// Unit quaternion (w, x, y, z) of the rotation vector `th`.
fn q_exp(th: [f64; 3]) -> [f64; 4] {
    let a = len3(th);
    if a == 0.0 {
        return [1.0, 0.0, 0.0, 0.0];
    }
    let (s, c) = (0.5 * a).sin_cos();
    let k = s / a;
    q_normalize([c, th[0] * k, th[1] * k, th[2] * k])
}

/// Moves every block with unknowns by (u, θ) given per slot in `x`, zeroes its velocities,
/// and adds the motion's shear increments to the LPs of every contact that moved.
pub(super) fn move_by(m: &mut Model, sys: &System, x: &[f64]) {
    let old_pos = m.blocks.pos.clone();
    let old_turn = m.blocks.turn.clone();
    let b = &mut m.blocks;
    for (s, &i) in sys.block.iter().enumerate() {
        let i = i as usize;
        b.pos[i] = add(b.pos[i], [x[6 * s], x[6 * s + 1], x[6 * s + 2]]);
        let q = q_normalize(qmul(
            q_exp([x[6 * s + 3], x[6 * s + 4], x[6 * s + 5]]),
            b.quat[i],
        ));
        b.quat[i] = q;
        b.turn[i] = q_to_mat(qmul(q, q_conj(b.quat0[i])));
        b.vel[i] = [0.0; 3];
        b.omega[i] = [0.0; 3];
        if let Some(l) = b.ang_mom.get_mut(i) {
            *l = [0.0; 3];
        }
    }
    for c in 0..m.n_contacts() {
        if !sys.active[c] {
            continue;
        }
        let (ia, ib) = (m.contacts.a[c] as usize, m.contacts.b[c] as usize);
        let n = m.normal(c);
        let ks = m.contacts.ks[c];
        let ab = m.contacts.arm_b[c];
        for l in m.contacts.lp_start[c] as usize..m.contacts.lp_start[c + 1] as usize {
            let area = m.lps.area[l];
            if area <= 0.0 {
                continue;
            }
            let r = m.lps.arm(l);
            let rb = add(r, ab);
            let dpa = sub(
                add(m.blocks.pos[ia], mat_vec(&m.blocks.turn[ia], r)),
                add(old_pos[ia], mat_vec(&old_turn[ia], r)),
            );
            let dpb = sub(
                add(m.blocks.pos[ib], mat_vec(&m.blocks.turn[ib], rb)),
                add(old_pos[ib], mat_vec(&old_turn[ib], rb)),
            );
            let d = sub(dpa, dpb);
            let s = [m.lps.shear[0][l], m.lps.shear[1][l], m.lps.shear[2][l]];
            let s = add(s, scale(d, ks * area));
            let s = sub(s, scale(n, dot(n, s)));
            for k in 0..3 {
                m.lps.shear[k][l] = s[k];
            }
        }
    }
}

/// Moves `model` to the equilibrium `eq` (from [`super::solve_equilibrium`] on this model in
/// its present state): supported free blocks displaced and turned, their velocities zero,
/// every LP's shear force at its equilibrium value. Unsupported blocks stay as given.
pub fn apply_equilibrium(model: &mut Model, eq: &Equilibrium) {
    let sys = System::new(model);
    let mut x = vec![0.0; sys.n_dof()];
    for (s, &i) in sys.block.iter().enumerate() {
        let i = i as usize;
        x[6 * s..6 * s + 3].copy_from_slice(&eq.displacement[i]);
        x[6 * s + 3..6 * s + 6].copy_from_slice(&eq.rotation[i]);
    }
    move_by(model, &sys, &x);
}

/// Net force and moment (about the centroid) on every free block: `loads` plus the contact
/// forces of the kernel's force law at the current state with no strength limit and tension
/// allowed (normal kn·Ai·δ from the current gap, the stored shear projected on the current
/// contact plane). Zero at a settled equilibrium.
pub fn net_forces(model: &Model, loads: &StaticLoads) -> Vec<[f64; 6]> {
    let mut sys = System::new(model);
    sys.active.iter_mut().for_each(|a| *a = true);
    let cf = sys.contact_forces(model, &[]);
    (0..model.blocks.n_free)
        .map(|i| System::net(model, loads, &cf, i))
        .collect()
}

/// Solves the static equilibrium of `model` under `loads`, moves the model there
/// ([`apply_equilibrium`]) and then corrects it: the out-of-balance force of the kernel's
/// own force law (geometrically exact: normals and arms turn with the blocks) is solved for
/// with the same factor or preconditioner until it is below
/// [`EquilibriumOptions::balance`] (modified Newton; the linear state is off by about the
/// strain, displacement/size, and each correction gains that factor again). The returned
/// displacements and rotations are from the given state to the final one.
///
/// An LP whose set-up gap is open (beyond the contact's round-off floor) is bonded at that
/// gap: its spring is linear about the given separation. The kernel's first step sees it
/// open, as the v1 rules say ("an LP whose equilibrium force exceeds its strength opens").
pub fn settle_equilibrium(
    model: &mut Model,
    loads: &StaticLoads,
    opts: &EquilibriumOptions,
) -> Result<Equilibrium, EquilibriumError> {
    let t0 = Instant::now();
    check_loads(model, loads)?;
    let prep = Prepared::new(model, opts)?;
    let sys = &prep.sys;
    let shift = gap_shift(model, sys);
    let rhs = sys.rhs(model, loads, &shift);
    let (x, residual, mut iterations) = prep.solve(model, &rhs, opts)?;
    let nf = model.blocks.n_free;
    let pos0: Vec<[f64; 3]> = model.blocks.pos[..nf].to_vec();
    let quat0: Vec<[f64; 4]> = model.blocks.quat[..nf].to_vec();
    move_by(model, sys, &x);
    // Scale of the out-of-balance test: the largest block load.
    let w = (0..nf)
        .map(|i| len3(loads.force[i]))
        .chain(rhs.chunks(6).map(|f| len3([f[0], f[1], f[2]])))
        .fold(0.0, f64::max);
    let norm_f = super::norm(&rhs);
    let (imbalance, corrections, it) = balance(
        model,
        loads,
        &prep,
        &shift,
        opts,
        w,
        opts.tolerance * norm_f,
        0.5,
        |_| {},
        |_| {},
    )?;
    iterations += it;
    let mut eq = Equilibrium {
        method: prep.method(),
        displacement: vec![[0.0; 3]; nf],
        rotation: vec![[0.0; 3]; nf],
        unsupported: sys.unsupported.clone(),
        residual,
        seconds: 0.0,
        max_displacement: 0.0,
        unknowns: sys.n_dof(),
        iterations,
        factor_values: match &prep.solver {
            super::Solver::Cholesky(f) => f.values(),
            super::Solver::Pcg(_) => 0,
        },
        estimated_factor_bytes: prep.estimated_factor_bytes,
        corrections,
        imbalance,
        elastic_energy: sys.elastic_energy(model, &shift),
    };
    for &i in &sys.block {
        let i = i as usize;
        eq.displacement[i] = sub(model.blocks.pos[i], pos0[i]);
        eq.rotation[i] = q_to_rotation_vector(qmul(model.blocks.quat[i], q_conj(quat0[i])));
    }
    eq.max_displacement = max_displacement(model, &eq.displacement, &eq.rotation);
    eq.seconds = t0.elapsed().as_secs_f64();
    Ok(eq)
}

/// Largest out-of-balance force of a block with unknowns in the residual `r` (per slot),
/// relative to `w`, and moment relative to `w`·L (L the block's size).
pub(super) fn imbalance(model: &Model, sys: &System, r: &[f64], w: f64) -> f64 {
    r.chunks(6)
        .enumerate()
        .map(|(s, f)| {
            let l = block_size(model, sys.block[s] as usize);
            (len3([f[0], f[1], f[2]]) / w).max(len3([f[3], f[4], f[5]]) / (w * l))
        })
        .fold(0.0, f64::max)
}

/// Modified-Newton corrections with the factor or preconditioner of `prep` until the
/// out-of-balance force of the kernel's force law ([`imbalance`], scale `w`) is below
/// [`EquilibriumOptions::balance`], the cap is reached, or a correction no longer reduces
/// it by the factor `stall` (the round-off floor of the kernel's gap, a difference of stored
/// coordinates).
/// `after_move` runs after every move (the return to the strength limit of an admissible
/// state); `relieve` takes out of the residual what is not to be balanced (the accelerating
/// force of a block that slides). Returns the final imbalance, the corrections made and the PCG iterations.
#[allow(clippy::too_many_arguments)]
pub(super) fn balance(
    model: &mut Model,
    loads: &StaticLoads,
    prep: &Prepared,
    shift: &[f64],
    opts: &EquilibriumOptions,
    w: f64,
    target: f64,
    stall: f64,
    after_move: impl Fn(&mut Model),
    relieve: impl Fn(&mut [f64]),
) -> Result<(f64, usize, usize), EquilibriumError> {
    let sys = &prep.sys;
    let (mut corrections, mut iterations) = (0, 0);
    let mut previous = f64::INFINITY;
    if !(w > 0.0) {
        return Ok((0.0, 0, 0));
    }
    loop {
        let mut r = sys.rhs(model, loads, shift);
        relieve(&mut r);
        let imb = imbalance(model, sys, &r, w);
        if imb <= opts.balance || corrections >= opts.corrections || imb > stall * previous {
            return Ok((imb, corrections, iterations));
        }
        previous = imb;
        let (dx, it) = prep.correction(model, &r, target, opts)?;
        iterations += it;
        move_by(model, sys, &dx);
        after_move(model);
        corrections += 1;
    }
}

/// Per-LP bonded gap: δ0 for LPs open at the given state beyond the contact's round-off
/// floor (`Contacts::roundoff_gap`), 0 otherwise; empty when no LP is open.
pub(super) fn gap_shift(m: &Model, sys: &System) -> Vec<f64> {
    let mut shift: Vec<f64> = Vec::new();
    for c in 0..m.n_contacts() {
        if !sys.active[c] {
            continue;
        }
        let cs = super::system::ContactState::new(m, c);
        for l in m.contacts.lp_start[c] as usize..m.contacts.lp_start[c + 1] as usize {
            if m.lps.area[l] <= 0.0 {
                continue;
            }
            let d0 = cs.lp(m, l, &[]).delta;
            if d0 < -m.contacts.roundoff_gap[c] {
                if shift.is_empty() {
                    shift = vec![0.0; m.lps.len()];
                }
                shift[l] = d0;
            }
        }
    }
    shift
}
