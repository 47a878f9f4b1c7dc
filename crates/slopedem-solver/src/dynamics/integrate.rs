//! The block pass: central differences (seed eq. 2, 3), with the scene's [`BlockTerm`]s
//! (gravity, mass damping, and any load added later: see `terms.rs`).
//!
//! Kick: v(n+½) = v(n−½) + F(n)·Δt/m and L(n+½) = L(n−½) + M(n)·Δt (angular momentum,
//! world frame), centred when mass damping is on (see [`super::damping`]). The first kick is a
//! half step, v(½) = v0 + a0·Δt/2, so that leapfrog is exact under a constant force.
//! Drift: x(n+1) = x(n) + v(n+½)·Δt, and the orientation advanced by the exact flow of the
//! free rigid rotor with angular momentum L(n+½) over Δt ([`free_rotor`]): gyroscopic terms
//! are included exactly, |L| is kept exactly when no moment acts, and a symmetric top (two
//! equal principal moments) precesses exactly.

use super::model::{BlockState, Contacts};
use super::par::SharedMut;
use super::terms::{BlockTerm, ZERO_FORCE};
use super::v3::*;
use rayon::prelude::*;

/// What the block pass computes besides the velocity update.
#[derive(Debug, Clone, Copy)]
pub(crate) struct KickMode {
    /// The first kick (a half step).
    pub first: bool,
    /// Save v⁻, L⁻ (check steps: the step may turn out to be the last).
    pub save: bool,
    /// Compute each block's kinetic energy at the step (v_n = (v⁻ + v⁺)/2).
    pub energy: bool,
    /// Gather the sliding flags from the contacts' slip bits.
    pub track: bool,
    /// Drift in the same pass (steps that cannot be the last one).
    pub drift: bool,
}

/// The block pass: gather, kick, and (when `mode.drift`) drift every free block, in parallel
/// over the fixed `chunks` of block indices.
pub(crate) fn block_pass<const ROT: bool, T: BlockTerm>(
    b: &mut BlockState,
    c: &Contacts,
    terms: &T,
    dt: f64,
    chunks: &[usize],
    mode: KickMode,
) {
    let h = if mode.first { 0.5 * dt } else { dt };
    let vel = SharedMut::new(&mut b.vel);
    let ang = SharedMut::new(&mut b.ang_mom);
    let vel_prev = SharedMut::new(&mut b.vel_prev);
    let ang_prev = SharedMut::new(&mut b.ang_mom_prev);
    let kin = SharedMut::new(&mut b.kinetic);
    let sliding = SharedMut::new(&mut b.sliding);
    let pos = SharedMut::new(&mut b.pos);
    let quat = SharedMut::new(&mut b.quat);
    let turn = SharedMut::new(&mut b.turn);
    let omega = SharedMut::new(&mut b.omega);
    let (mass, inv_mass, inv_inertia, rotor_ref, gather_start, gather, quat0) = (
        &b.mass,
        &b.inv_mass,
        &b.inv_inertia,
        &b.rotor_ref,
        &b.gather_start,
        &b.gather,
        &b.quat0,
    );
    (0..chunks.len() - 1).into_par_iter().for_each(|k| {
        let (i0, i1) = (chunks[k], chunks[k + 1]);
        // SAFETY: block chunks are disjoint index ranges; each task touches only its own.
        let (vel, ang, vel_prev, ang_prev, kin, sliding) = unsafe {
            (
                vel.range(i0, i1),
                ang.range(i0, i1),
                vel_prev.range(i0, i1),
                ang_prev.range(i0, i1),
                kin.range(i0, i1),
                sliding.range(i0, i1),
            )
        };
        // SAFETY: as above, this task's block range only.
        let (pos, quat, turn, omega) = unsafe {
            (
                pos.range(i0, i1),
                quat.range(i0, i1),
                turn.range(i0, i1),
                omega.range(i0, i1),
            )
        };
        for i in i0..i1 {
            let o = i - i0;
            let m = mass[i];
            let mut f = ZERO_FORCE;
            let mut mom = [0.0; 3];
            terms.load(i, m, &mut f, &mut mom);
            let mut slide = false;
            for &e in &gather[gather_start[i] as usize..gather_start[i + 1] as usize] {
                let ci = (e >> 1) as usize;
                if e & 1 == 1 {
                    f = add(f, c.force[ci]);
                    if ROT {
                        mom = add(mom, c.moment_b[ci]);
                    }
                } else {
                    f = sub(f, c.force[ci]);
                    if ROT {
                        mom = add(mom, c.moment_a[ci]);
                    }
                }
                if mode.track {
                    // Bit 0 flags the contact's a, bit 1 its b (kernel `slip_sides`).
                    slide |= c.slipping[ci] & (1 + (e & 1) as u8) != 0;
                }
            }
            if mode.track {
                sliding[o] = slide;
            }
            let v_old = vel[o];
            let v_new = match terms.kick_velocity(i, mode.first, v_old, f) {
                Some(v) => v,
                None => add(v_old, scale(f, h * inv_mass[i])),
            };
            vel[o] = v_new;
            let mut l_old = [0.0; 3];
            let mut l_new = [0.0; 3];
            if ROT {
                l_old = ang[o];
                l_new = match terms.kick_momentum(i, mode.first, l_old, mom) {
                    Some(l) => l,
                    None => add(l_old, scale(mom, h)),
                };
                ang[o] = l_new;
            }
            if mode.save {
                vel_prev[o] = v_old;
                if ROT {
                    ang_prev[o] = l_old;
                }
            }
            if mode.energy {
                let (vn, ln) = if mode.first {
                    (v_old, l_old)
                } else {
                    (scale(add(v_old, v_new), 0.5), scale(add(l_old, l_new), 0.5))
                };
                let mut e = 0.5 * m * dot(vn, vn);
                if ROT {
                    let w = world_omega(&q_to_mat(quat[o]), inv_inertia[i], ln);
                    e += 0.5 * dot(ln, w);
                }
                kin[o] = e;
            }
            if mode.drift {
                drift_one::<ROT>(
                    &mut pos[o],
                    &mut quat[o],
                    &mut turn[o],
                    &mut omega[o],
                    v_new,
                    l_new,
                    inv_inertia[i],
                    rotor_ref[i],
                    quat0[i],
                    dt,
                );
            }
        }
    });
}

/// ω = R·I⁻¹·Rᵀ·L for principal inverse moments `inv_i`.
#[inline(always)]
pub(crate) fn world_omega(r: &[f64; 9], inv_i: [f64; 3], l: [f64; 3]) -> [f64; 3] {
    let lb = mat_t_vec(r, l);
    mat_vec(r, [lb[0] * inv_i[0], lb[1] * inv_i[1], lb[2] * inv_i[2]])
}

/// Drift every free block by Δt with its half-step velocities (the block pass's drift, for
/// steps whose kick had to finish first).
pub(crate) fn drift<const ROT: bool>(b: &mut BlockState, dt: f64, chunks: &[usize]) {
    let pos = SharedMut::new(&mut b.pos);
    let quat = SharedMut::new(&mut b.quat);
    let turn = SharedMut::new(&mut b.turn);
    let omega = SharedMut::new(&mut b.omega);
    let (vel, ang, inv_inertia, rotor_ref, quat0) =
        (&b.vel, &b.ang_mom, &b.inv_inertia, &b.rotor_ref, &b.quat0);
    (0..chunks.len() - 1).into_par_iter().for_each(|k| {
        let (i0, i1) = (chunks[k], chunks[k + 1]);
        // SAFETY: block chunks are disjoint index ranges.
        let (pos, quat, turn, omega) = unsafe {
            (
                pos.range(i0, i1),
                quat.range(i0, i1),
                turn.range(i0, i1),
                omega.range(i0, i1),
            )
        };
        for i in i0..i1 {
            let o = i - i0;
            drift_one::<ROT>(
                &mut pos[o],
                &mut quat[o],
                &mut turn[o],
                &mut omega[o],
                vel[i],
                ang[i],
                inv_inertia[i],
                rotor_ref[i],
                quat0[i],
                dt,
            );
        }
    });
}

/// Drifts one block: x += v·Δt and, with rotation, the free-rotor turn of its orientation
/// with angular momentum `l`, then ω and its turn since set-up R(q)·R(q0)ᵀ = R(q·q0*).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn drift_one<const ROT: bool>(
    pos: &mut [f64; 3],
    quat: &mut [f64; 4],
    turn: &mut [f64; 9],
    omega: &mut [f64; 3],
    v: [f64; 3],
    l: [f64; 3],
    inv_i: [f64; 3],
    rotor_ref: u8,
    q0: [f64; 4],
    dt: f64,
) {
    *pos = add(*pos, scale(v, dt));
    if ROT {
        let q = free_rotor(*quat, l, inv_i, rotor_ref as usize, dt);
        *quat = q;
        *omega = world_omega(&q_to_mat(q), inv_i, l);
        *turn = q_to_mat(qmul(q, q_conj(q0)));
    }
}

/// Ends a run on the step just kicked: velocities at the step itself, v_n = (v⁻ + v⁺)/2,
/// L_n likewise, ω_n from L_n (requires that the kick saved v⁻ and L⁻).
pub(crate) fn synchronise(b: &mut BlockState, rotation: bool) {
    for i in 0..b.n_free {
        b.vel[i] = scale(add(b.vel[i], b.vel_prev[i]), 0.5);
        if rotation {
            b.ang_mom[i] = scale(add(b.ang_mom[i], b.ang_mom_prev[i]), 0.5);
            b.omega[i] = world_omega(&q_to_mat(b.quat[i]), b.inv_inertia[i], b.ang_mom[i]);
        }
    }
}

/// Advances orientation `q` (principal frame → world) by the free-rotor flow with constant
/// world angular momentum `l` over `h`, for principal inverse moments `inv_i`; `reference`
/// is the axis of the middle moment.
///
/// The kinetic energy splits as |L|²/(2·I_ref) + Σ_{j≠ref} ½·(1/I_j − 1/I_ref)·Lb_j². The first
/// term's flow (rotation about the fixed L at rate |L|/I_ref) commutes with the others and is
/// applied exactly; the two body-axis rotations are composed symmetrically (Strang), which is
/// exact when the body is a symmetric top and second order otherwise, with |L| kept exactly.
#[inline(always)]
pub fn free_rotor(q: [f64; 4], l: [f64; 3], inv_i: [f64; 3], reference: usize, h: f64) -> [f64; 4] {
    let l2 = dot(l, l);
    if l2 == 0.0 {
        return q;
    }
    let j = (reference + 1) % 3;
    let k = (reference + 2) % 3;
    let kj = inv_i[j] - inv_i[reference];
    let kk = inv_i[k] - inv_i[reference];
    let mut q = q;
    if kj != 0.0 || kk != 0.0 {
        // Body-frame momentum (only an asymmetric body needs it).
        let mut lb = mat_t_vec(&q_to_mat(q), l);
        let body_turn =
            |axis: usize, coeff: f64, step: f64, q: &mut [f64; 4], lb: &mut [f64; 3]| {
                if coeff == 0.0 {
                    return;
                }
                let theta = step * coeff * lb[axis];
                let (s, c) = sin_cos_half(theta);
                let mut e = [0.0; 4];
                e[0] = c;
                e[axis + 1] = s;
                *q = qmul(*q, e);
                // Lb ← rot(e_axis, −θ)·Lb: a plane rotation of the other two components.
                let (u, w) = ((axis + 1) % 3, (axis + 2) % 3);
                let (cs, sn) = (c * c - s * s, 2.0 * s * c);
                let (lu, lw) = (lb[u], lb[w]);
                lb[u] = cs * lu + sn * lw;
                lb[w] = -sn * lu + cs * lw;
            };
        body_turn(j, kj, 0.5 * h, &mut q, &mut lb);
        body_turn(k, kk, h, &mut q, &mut lb);
        body_turn(j, kj, 0.5 * h, &mut q, &mut lb);
    }
    let lm = l2.sqrt();
    let (s, c) = sin_cos_half(h * lm * inv_i[reference]);
    let a = s / lm;
    q = qmul([c, l[0] * a, l[1] * a, l[2] * a], q);
    q_normalize(q)
}

/// (sin θ/2, cos θ/2): a Taylor polynomial for the small angles of one step (|θ/2| < 0.05,
/// truncation below 1e-21), the library functions beyond.
#[inline(always)]
fn sin_cos_half(theta: f64) -> (f64, f64) {
    let x = 0.5 * theta;
    if x.abs() < 0.05 {
        let x2 = x * x;
        let s = x * (1.0 - x2 / 6.0 * (1.0 - x2 / 20.0 * (1.0 - x2 / 42.0 * (1.0 - x2 / 72.0))));
        let c = 1.0
            - x2 / 2.0
                * (1.0 - x2 / 12.0 * (1.0 - x2 / 30.0 * (1.0 - x2 / 56.0 * (1.0 - x2 / 90.0))));
        (s, c)
    } else {
        x.sin_cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_angle_sin_cos_matches_the_library() {
        for i in 0..=1000 {
            let th = -0.1 + 0.2 * i as f64 / 1000.0;
            let (s, c) = sin_cos_half(th);
            let (s0, c0) = (0.5 * th).sin_cos();
            assert!(
                (s - s0).abs() < 2e-17 && (c - c0).abs() < 2e-16,
                "{th}: {s} {s0} {c} {c0}"
            );
        }
    }

    #[test]
    fn body_turn_keeps_lb_consistent_with_the_orientation() {
        // After a free-rotor step, Rᵀ·L must equal the body momentum the flow predicts: check
        // |Lb| and that a symmetric top keeps Lb_3.
        let q = q_normalize([0.9, 0.1, -0.3, 0.2]);
        let l = [1.0, 2.0, -0.5];
        let inv_i = [1.0 / 2.0, 1.0 / 2.0, 1.0 / 1.2];
        let q1 = free_rotor(q, l, inv_i, 0, 0.01);
        let lb0 = mat_t_vec(&q_to_mat(q), l);
        let lb1 = mat_t_vec(&q_to_mat(q1), l);
        assert!((dot(lb0, lb0) - dot(lb1, lb1)).abs() < 1e-12);
        assert!(
            (lb0[2] - lb1[2]).abs() < 1e-12,
            "symmetric top keeps its axial momentum"
        );
    }
}
