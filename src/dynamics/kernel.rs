//! The contact pass: forces of every lumped point (LP) at the current positions, summed per
//! contact into one force on b and a moment on each block.
//!
//! Per LP (contract "Lumped points"; seed section 3.1.2):
//! - normal: total form from the current gap, δ = n·(p_a − p_b) (> 0 compression), Fn = kn·Ai·δ,
//!   so nothing drifts; n is a's face normal rotated with a;
//! - shear: incremental, F_s ← rotate(F_s into the current plane) − ks·Ai·Δu_s, with
//!   Δu_s = v_rel,t·Δt from the half-step velocities;
//! - no tension beyond t·Ai: an LP whose normal spring would pull harder opens, carries
//!   nothing and loses its shear force; Mohr–Coulomb |F_s| ≤ c·Ai + tan φ·Fn; cohesion and
//!   tensile strength are lost for good once the LP slips or opens;
//! - contact damping (optional): −cn·v_n·n − cs·v_t on closed LPs, the total normal force
//!   never pulling beyond the remaining tensile strength.
//!
//! The const parameters are the [`super::StepPlan`]'s choices: ROT (rotation), COH
//! (cohesion/tension), CD (contact damping), TRACK (slip bookkeeping for sliding flags).

use super::model::{BlockState, Contacts, LumpedPoints};
use super::par::SharedMut;
use super::v3::*;
use rayon::prelude::*;

/// Runs the contact pass over all contacts, in parallel over the fixed `chunks`
/// (contact-index boundaries). `dt_shear` is the step over which the shear displacement
/// increments (0 on the very first evaluation, when nothing has moved yet).
pub(crate) fn contact_pass<const ROT: bool, const COH: bool, const CD: bool, const TRACK: bool>(
    blocks: &BlockState,
    c: &mut Contacts,
    lp: &mut LumpedPoints,
    chunks: &[usize],
    dt_shear: f64,
) {
    let force = SharedMut::new(&mut c.force);
    let moment_a = SharedMut::new(&mut c.moment_a);
    let moment_b = SharedMut::new(&mut c.moment_b);
    let slipping = SharedMut::new(&mut c.slipping);
    let elastic = SharedMut::new(&mut c.elastic);
    let dissipated = SharedMut::new(&mut c.dissipated);
    let shear = SharedMut::new(&mut lp.shear);
    let cohesion = SharedMut::new(&mut lp.cohesion);
    let tension = SharedMut::new(&mut lp.tension);
    let (ca, cb, normal, tan_phi, lp_start, loaded_gap) =
        (&c.a, &c.b, &c.normal, &c.tan_phi, &c.lp_start, &c.loaded_gap);
    let (ra, rb, kn, ks, cn, cs) = (&lp.ra, &lp.rb, &lp.kn, &lp.ks, &lp.cn, &lp.cs);
    let (pos, rot, vel, omega) = (&blocks.pos, &blocks.rot, &blocks.vel, &blocks.omega);

    (0..chunks.len() - 1).into_par_iter().for_each(|k| {
        let (c0, c1) = (chunks[k], chunks[k + 1]);
        let (l0, l1) = (lp_start[c0] as usize, lp_start[c1] as usize);
        // SAFETY: chunks are disjoint contact ranges, and their LP ranges are disjoint too
        // (lp_start is increasing); each task touches only its own ranges.
        let (force, moment_a, moment_b, slipping, elastic, dissipated) = unsafe {
            (
                moment_range(&force, c0, c1),
                moment_range(&moment_a, c0, c1),
                moment_range(&moment_b, c0, c1),
                slipping.range(c0, c1),
                elastic.range(c0, c1),
                dissipated.range(c0, c1),
            )
        };
        let shear = unsafe { shear.range(l0, l1) };
        let (cohesion, tension) = if COH {
            unsafe { (cohesion.range(l0, l1), tension.range(l0, l1)) }
        } else {
            (&mut [][..], &mut [][..])
        };
        for ci in c0..c1 {
            let (ia, ib) = (ca[ci] as usize, cb[ci] as usize);
            let (xa, xb) = (pos[ia], pos[ib]);
            let (va, vb) = (vel[ia], vel[ib]);
            let n = if ROT { mat_vec(&rot[ia], normal[ci]) } else { normal[ci] };
            let mu = tan_phi[ci];
            let mut f_tot = [0.0; 3];
            let mut m_a = [0.0; 3];
            let mut m_b = [0.0; 3];
            let (mut n_loaded, mut n_slip) = (0u32, 0u32);
            let mut e_el = 0.0;
            let mut diss = 0.0;
            for l in lp_start[ci] as usize..lp_start[ci + 1] as usize {
                let j = l - l0;
                let (arm_a, arm_b) = if ROT {
                    (mat_vec(&rot[ia], ra[l]), mat_vec(&rot[ib], rb[l]))
                } else {
                    (ra[l], rb[l])
                };
                let d = sub(add(xa, arm_a), add(xb, arm_b));
                let delta = dot(n, d);
                let fn_el = kn[l] * delta;
                let t_rem = if COH { tension[j] } else { 0.0 };
                if fn_el < -t_rem || (!COH && delta < 0.0) {
                    // Open: no force, shear lost, peak strength lost for good.
                    shear[j] = [0.0; 3];
                    if COH {
                        cohesion[j] = 0.0;
                        tension[j] = 0.0;
                    }
                    continue;
                }
                let vrel = if ROT {
                    sub(add(vb, cross(omega[ib], arm_b)), add(va, cross(omega[ia], arm_a)))
                } else {
                    sub(vb, va)
                };
                let vn = dot(vrel, n);
                let vt = sub(vrel, scale(n, vn));
                let mut fs = shear[j];
                if ROT {
                    // Rotate the stored shear force into the current contact plane, keeping
                    // its magnitude.
                    let mag2 = dot(fs, fs);
                    if mag2 > 0.0 {
                        let p = sub(fs, scale(n, dot(fs, n)));
                        let p2 = dot(p, p);
                        fs = if p2 > 0.0 { scale(p, (mag2 / p2).sqrt()) } else { [0.0; 3] };
                    }
                }
                fs = sub(fs, scale(vt, ks[l] * dt_shear));
                let coh = if COH { cohesion[j] } else { 0.0 };
                let limit = coh + mu * fn_el.max(0.0);
                let fs2 = dot(fs, fs);
                let slip = fs2 > limit * limit;
                if slip {
                    let mag = fs2.sqrt();
                    // Work of the plastic slip (|F_trial| − limit)/ks at the limit force.
                    if ks[l] > 0.0 {
                        diss += limit * (mag - limit) / ks[l];
                    }
                    fs = scale(fs, limit / mag);
                    if COH {
                        cohesion[j] = 0.0;
                        tension[j] = 0.0;
                    }
                }
                shear[j] = fs;
                let mut f = add(scale(n, fn_el), fs);
                if CD {
                    // Dashpots act within the strength: the normal total never pulls beyond
                    // the remaining tensile strength, and a slipping LP carries exactly its
                    // Mohr–Coulomb limit (no viscous shear on top), so sliding is frictional.
                    let fn_d = (fn_el - cn[l] * vn).max(-if COH { tension[j] } else { 0.0 });
                    let mut fs_d = fs;
                    if !slip {
                        fs_d = sub(fs, scale(vt, cs[l]));
                        let d2 = dot(fs_d, fs_d);
                        if d2 > limit * limit {
                            fs_d = scale(fs_d, limit / d2.sqrt());
                        }
                    }
                    f = add(scale(n, fn_d), fs_d);
                }
                if TRACK {
                    e_el += 0.5 * fn_el * delta;
                    if ks[l] > 0.0 {
                        e_el += 0.5 * dot(fs, fs) / ks[l];
                    }
                    let loaded = delta.abs() > loaded_gap[ci];
                    n_loaded += loaded as u32;
                    n_slip += (loaded && slip) as u32;
                }
                f_tot = add(f_tot, f);
                if ROT {
                    m_b = add(m_b, cross(arm_b, f));
                    m_a = sub(m_a, cross(arm_a, f));
                }
            }
            let o = ci - c0;
            force[o] = f_tot;
            if ROT {
                moment_a[o] = m_a;
                moment_b[o] = m_b;
            }
            if diss > 0.0 {
                dissipated[o] += diss;
            }
            if TRACK {
                slipping[o] = (n_loaded > 0 && n_slip == n_loaded) as u8;
                elastic[o] = e_el;
            }
        }
    });
}

/// # Safety
/// As [`SharedMut::range`].
#[inline(always)]
unsafe fn moment_range(s: &SharedMut<[f64; 3]>, a: usize, b: usize) -> &mut [[f64; 3]] {
    unsafe { s.range(a, b) }
}
