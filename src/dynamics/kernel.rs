//! The contact pass: forces of every lumped point (LP) at the current positions, summed per
//! contact into one force on b and a moment on each block.
//!
//! Per LP (contract "Lumped points"; seed section 3.1.2):
//! - normal: total form from the current gap, δ = n·(p_a − p_b) (> 0 compression), Fn = kn·Ai·δ,
//!   so nothing drifts; n is a's face normal rotated with a;
//! - shear: incremental, F_s ← (F_s projected on the current contact plane) − ks·Ai·Δu_s, with
//!   Δu_s = v_rel,t·Δt from the half-step velocities;
//! - no tension beyond t·Ai: an LP whose normal spring would pull harder opens, carries
//!   nothing and loses its shear force; Mohr–Coulomb |F_s| ≤ c·Ai + tan φ·Fn; cohesion and
//!   tensile strength are lost for good once the LP slips or opens;
//! - contact damping (optional): −cn·v_n·n − cs·v_t on closed LPs, within the strength.
//!
//! The LPs of a contact are processed [`LANES`] at a time, branch-free (selects instead of
//! branches), so that the compiler maps the lanes onto SIMD registers; lane sums are taken
//! in a fixed order, so results do not depend on the chunking or the thread count.
//!
//! The const parameters are the [`super::StepPlan`]'s choices: ROT (rotation), COH
//! (cohesion/tension), CD (contact damping), TRACK (slip flags and elastic energy, on check
//! steps only).

use super::model::{BlockState, Contacts, LumpedPoints, LANES};
use super::par::SharedMut;
use super::v3::*;
use rayon::prelude::*;

type L = [f64; LANES];

#[inline(always)]
fn ld(v: &[f64], i: usize) -> L {
    v[i..i + LANES].try_into().expect("lane group in bounds")
}

/// A lane array from a per-lane expression.
#[inline(always)]
fn lmap(f: impl Fn(usize) -> f64) -> L {
    std::array::from_fn(f)
}

#[inline(always)]
fn st(v: &mut [f64], i: usize, x: L) {
    v[i..i + LANES].copy_from_slice(&x);
}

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
    let [sx, sy, sz] = &mut lp.shear;
    let (sx, sy, sz) = (SharedMut::new(sx), SharedMut::new(sy), SharedMut::new(sz));
    let cohesion = SharedMut::new(&mut lp.cohesion);
    let tension = SharedMut::new(&mut lp.tension);
    let (ca, cb, normal, tan_phi, lp_start, loaded_gap) = (
        &c.a,
        &c.b,
        &c.normal,
        &c.tan_phi,
        &c.lp_start,
        &c.loaded_gap,
    );
    let (ra, rb, kn, ks, cn, cs) = (&lp.ra, &lp.rb, &lp.kn, &lp.ks, &lp.cn, &lp.cs);
    let (pos, rot, vel, omega) = (&blocks.pos, &blocks.rot, &blocks.vel, &blocks.omega);

    (0..chunks.len() - 1).into_par_iter().for_each(|k| {
        let (c0, c1) = (chunks[k], chunks[k + 1]);
        let (l0, l1) = (lp_start[c0] as usize, lp_start[c1] as usize);
        // SAFETY: chunks are disjoint contact ranges, and their LP ranges are disjoint too
        // (lp_start is increasing); each task touches only its own ranges.
        let (force, moment_a, moment_b, slipping, elastic, dissipated) = unsafe {
            (
                force.range(c0, c1),
                moment_a.range(c0, c1),
                moment_b.range(c0, c1),
                slipping.range(c0, c1),
                elastic.range(c0, c1),
                dissipated.range(c0, c1),
            )
        };
        let (sx, sy, sz) = unsafe { (sx.range(l0, l1), sy.range(l0, l1), sz.range(l0, l1)) };
        let (cohesion, tension) = if COH {
            unsafe { (cohesion.range(l0, l1), tension.range(l0, l1)) }
        } else {
            (&mut [][..], &mut [][..])
        };
        for ci in c0..c1 {
            let (ia, ib) = (ca[ci] as usize, cb[ci] as usize);
            let (xa, xb) = (pos[ia], pos[ib]);
            let (va, vb) = (vel[ia], vel[ib]);
            let (wa, wb) = if ROT {
                (omega[ia], omega[ib])
            } else {
                ([0.0; 3], [0.0; 3])
            };
            let (rma, rmb) = (&rot[ia], &rot[ib]);
            let n = if ROT {
                mat_vec(rma, normal[ci])
            } else {
                normal[ci]
            };
            let mu = tan_phi[ci];
            let gap_min = loaded_gap[ci];
            let dx0 = sub(xa, xb);
            let mut f_tot = [0.0; 3];
            let mut m_a = [0.0; 3];
            let mut m_b = [0.0; 3];
            let (mut n_loaded, mut n_slip) = (0u32, 0u32);
            let mut e_el = 0.0;
            let mut diss = 0.0;
            let mut l = lp_start[ci] as usize;
            while l < lp_start[ci + 1] as usize {
                let j = l - l0;
                let (rax, ray, raz) = (ld(&ra[0], l), ld(&ra[1], l), ld(&ra[2], l));
                let (rbx, rby, rbz) = (ld(&rb[0], l), ld(&rb[1], l), ld(&rb[2], l));
                let (knl, ksl) = (ld(kn, l), ld(ks, l));
                let (mut fsx, mut fsy, mut fsz) = (ld(sx, j), ld(sy, j), ld(sz, j));
                let (coh, ten) = if COH {
                    (ld(cohesion, j), ld(tension, j))
                } else {
                    ([0.0; LANES], [0.0; LANES])
                };
                let (cnl, csl) = if CD {
                    (ld(cn, l), ld(cs, l))
                } else {
                    ([0.0; LANES], [0.0; LANES])
                };
                // Every quantity below is a lane array; each line is one vectorisable loop.
                let (aax, aay, aaz, abx, aby, abz);
                if ROT {
                    let (r, t) = (rma, rmb);
                    aax = lmap(|q| r[0] * rax[q] + r[1] * ray[q] + r[2] * raz[q]);
                    aay = lmap(|q| r[3] * rax[q] + r[4] * ray[q] + r[5] * raz[q]);
                    aaz = lmap(|q| r[6] * rax[q] + r[7] * ray[q] + r[8] * raz[q]);
                    abx = lmap(|q| t[0] * rbx[q] + t[1] * rby[q] + t[2] * rbz[q]);
                    aby = lmap(|q| t[3] * rbx[q] + t[4] * rby[q] + t[5] * rbz[q]);
                    abz = lmap(|q| t[6] * rbx[q] + t[7] * rby[q] + t[8] * rbz[q]);
                } else {
                    (aax, aay, aaz, abx, aby, abz) = (rax, ray, raz, rbx, rby, rbz);
                }
                let delta = lmap(|q| {
                    n[0] * (dx0[0] + aax[q] - abx[q])
                        + n[1] * (dx0[1] + aay[q] - aby[q])
                        + n[2] * (dx0[2] + aaz[q] - abz[q])
                });
                let fn_el = lmap(|q| knl[q] * delta[q]);
                let open: [bool; LANES] = std::array::from_fn(|q| {
                    if COH {
                        fn_el[q] < -ten[q]
                    } else {
                        delta[q] < 0.0
                    }
                });
                // Relative velocity of b's material point with respect to a's.
                let (vx, vy, vz) = if ROT {
                    (
                        lmap(|q| {
                            (vb[0] + wb[1] * abz[q] - wb[2] * aby[q])
                                - (va[0] + wa[1] * aaz[q] - wa[2] * aay[q])
                        }),
                        lmap(|q| {
                            (vb[1] + wb[2] * abx[q] - wb[0] * abz[q])
                                - (va[1] + wa[2] * aax[q] - wa[0] * aaz[q])
                        }),
                        lmap(|q| {
                            (vb[2] + wb[0] * aby[q] - wb[1] * abx[q])
                                - (va[2] + wa[0] * aay[q] - wa[1] * aax[q])
                        }),
                    )
                } else {
                    (
                        [vb[0] - va[0]; LANES],
                        [vb[1] - va[1]; LANES],
                        [vb[2] - va[2]; LANES],
                    )
                };
                let vn = lmap(|q| n[0] * vx[q] + n[1] * vy[q] + n[2] * vz[q]);
                let (tx, ty, tz) = (
                    lmap(|q| vx[q] - n[0] * vn[q]),
                    lmap(|q| vy[q] - n[1] * vn[q]),
                    lmap(|q| vz[q] - n[2] * vn[q]),
                );
                if ROT {
                    // Keep the stored shear force in the current contact plane.
                    let sn = lmap(|q| n[0] * fsx[q] + n[1] * fsy[q] + n[2] * fsz[q]);
                    fsx = lmap(|q| fsx[q] - n[0] * sn[q]);
                    fsy = lmap(|q| fsy[q] - n[1] * sn[q]);
                    fsz = lmap(|q| fsz[q] - n[2] * sn[q]);
                }
                let kdt = lmap(|q| ksl[q] * dt_shear);
                fsx = lmap(|q| fsx[q] - tx[q] * kdt[q]);
                fsy = lmap(|q| fsy[q] - ty[q] * kdt[q]);
                fsz = lmap(|q| fsz[q] - tz[q] * kdt[q]);
                let limit = lmap(|q| coh[q] + mu * fn_el[q].max(0.0));
                let s2 = lmap(|q| fsx[q] * fsx[q] + fsy[q] * fsy[q] + fsz[q] * fsz[q]);
                let slip: [bool; LANES] = std::array::from_fn(|q| s2[q] > limit[q] * limit[q]);
                let mag = lmap(|q| s2[q].sqrt());
                let keep = lmap(|q| if open[q] { 0.0 } else { 1.0 });
                let sc = lmap(|q| if slip[q] { limit[q] / mag[q] } else { 1.0 } * keep[q]);
                // Work of the plastic slip (|F_trial| − limit)/ks at the limit force.
                let dw = lmap(|q| {
                    if slip[q] && !open[q] {
                        limit[q] * (mag[q] - limit[q]) / ksl[q]
                    } else {
                        0.0
                    }
                });
                fsx = lmap(|q| fsx[q] * sc[q]);
                fsy = lmap(|q| fsy[q] * sc[q]);
                fsz = lmap(|q| fsz[q] * sc[q]);
                let fn_eff = lmap(|q| fn_el[q] * keep[q]);
                let (mut fx, mut fy, mut fz) = (
                    lmap(|q| n[0] * fn_eff[q] + fsx[q]),
                    lmap(|q| n[1] * fn_eff[q] + fsy[q]),
                    lmap(|q| n[2] * fn_eff[q] + fsz[q]),
                );
                let mut out_coh = coh;
                let mut out_ten = ten;
                if COH {
                    out_coh = lmap(|q| if slip[q] || open[q] { 0.0 } else { coh[q] });
                    out_ten = lmap(|q| if slip[q] || open[q] { 0.0 } else { ten[q] });
                }
                if CD {
                    // Dashpots act within the strength: the normal total never pulls beyond the
                    // remaining tensile strength, and a slipping LP carries exactly its
                    // Mohr–Coulomb limit, so sliding stays frictional.
                    let fn_d = lmap(|q| {
                        (fn_el[q] - cnl[q] * vn[q]).max(if COH { -out_ten[q] } else { 0.0 })
                            * keep[q]
                    });
                    let (dx, dy, dz) = (
                        lmap(|q| fsx[q] - csl[q] * tx[q]),
                        lmap(|q| fsy[q] - csl[q] * ty[q]),
                        lmap(|q| fsz[q] - csl[q] * tz[q]),
                    );
                    let d2 = lmap(|q| dx[q] * dx[q] + dy[q] * dy[q] + dz[q] * dz[q]);
                    let cap = lmap(|q| {
                        if slip[q] || open[q] {
                            0.0
                        } else if d2[q] > limit[q] * limit[q] {
                            limit[q] / d2[q].sqrt()
                        } else {
                            1.0
                        }
                    });
                    let own = lmap(|q| if slip[q] { 1.0 } else { 0.0 });
                    fx = lmap(|q| n[0] * fn_d[q] + fsx[q] * own[q] + dx[q] * cap[q]);
                    fy = lmap(|q| n[1] * fn_d[q] + fsy[q] * own[q] + dy[q] * cap[q]);
                    fz = lmap(|q| n[2] * fn_d[q] + fsz[q] * own[q] + dz[q] * cap[q]);
                }
                let (mut lane_el, mut lane_loaded, mut lane_slip) =
                    ([0.0; LANES], [false; LANES], [false; LANES]);
                if TRACK {
                    for q in 0..LANES {
                        let real = knl[q] > 0.0;
                        let ks_inv = if ksl[q] > 0.0 { 1.0 / ksl[q] } else { 0.0 };
                        let ss = fsx[q] * fsx[q] + fsy[q] * fsy[q] + fsz[q] * fsz[q];
                        lane_el[q] = if real {
                            0.5 * fn_eff[q] * delta[q] + 0.5 * ss * ks_inv
                        } else {
                            0.0
                        };
                        lane_loaded[q] = real && !open[q] && delta[q].abs() > gap_min;
                        lane_slip[q] = lane_loaded[q] && slip[q];
                    }
                }
                let f = [fx, fy, fz];
                let arm_a = [aax, aay, aaz];
                let arm_b = [abx, aby, abz];
                let lane_diss = dw;
                st(sx, j, fsx);
                st(sy, j, fsy);
                st(sz, j, fsz);
                if COH {
                    st(cohesion, j, out_coh);
                    st(tension, j, out_ten);
                }
                for q in 0..LANES {
                    let fl = [f[0][q], f[1][q], f[2][q]];
                    f_tot = add(f_tot, fl);
                    if ROT {
                        m_b = add(m_b, cross([arm_b[0][q], arm_b[1][q], arm_b[2][q]], fl));
                        m_a = sub(m_a, cross([arm_a[0][q], arm_a[1][q], arm_a[2][q]], fl));
                    }
                    diss += lane_diss[q];
                    if TRACK {
                        e_el += lane_el[q];
                        n_loaded += lane_loaded[q] as u32;
                        n_slip += lane_slip[q] as u32;
                    }
                }
                l += LANES;
            }
            let o = ci - c0;
            force[o] = f_tot;
            if ROT {
                moment_a[o] = m_a;
                moment_b[o] = m_b;
            }
            dissipated[o] += diss;
            if TRACK {
                slipping[o] = (n_loaded > 0 && n_slip == n_loaded) as u8;
                elastic[o] = e_el;
            }
        }
    });
}
