//! The contact pass: forces of every lumped point (LP) at the current positions, summed per
//! contact into one force on b and a moment on each block.
//!
//! Per LP (contract "Lumped points"; seed section 3.1.2):
//! - normal: total form from the current gap, δ = n·(p_a − p_b) (> 0 compression), Fn = kn·Ai·δ,
//!   so nothing drifts; n is the fixed face's normal, or between two free blocks the bisector of their faces' rotated normals (order-free, [`super::v3::contact_normal`]);
//! - shear: incremental, F_s ← (F_s projected on the current contact plane) − ks·Ai·Δu_s, with
//!   Δu_s = v_rel,t·Δt from the half-step velocities;
//! - no tension beyond t·Ai: an LP whose normal spring would pull harder opens, carries
//!   nothing and loses its shear force; Mohr–Coulomb |F_s| ≤ c·Ai + tan φ·Fn; cohesion and
//!   tensile strength are lost for good once the LP slips or opens;
//! - contact damping (optional): −cn·v_n·n − cs·v_t on closed LPs, within the strength.
//!
//! The LPs of a contact are processed [`LANES`] at a time, branch-free (lane selects), by one
//! body written once ([`lane_group!`]) and instantiated for portable lanes and, where the CPU
//! has it, AVX2 registers ([`super::lanes`]); lane sums are taken in a fixed order, so the
//! results do not depend on the chunking, the thread count or the instruction set.
//!
//! The const parameters are the [`super::StepPlan`]'s choices: ROT (rotation), COH
//! (cohesion/tension), CD (contact damping), TRACK (slip flags and elastic energy, on check
//! steps only).

#[cfg(target_arch = "x86_64")]
use super::lanes::{F4, MF4};
use super::lanes::{M4, P4};
use super::model::{BlockState, Contacts, LumpedPoints, LANES};
use super::par::SharedMut;
use super::plan::StrengthLoss;
use super::v3::*;
use rayon::prelude::*;

/// Everything one parallel task of the contact pass reads or writes (disjoint ranges).
#[derive(Clone, Copy)]
struct Ctx<'a> {
    force: SharedMut<[f64; 3]>,
    moment_a: SharedMut<[f64; 3]>,
    moment_b: SharedMut<[f64; 3]>,
    slipping: SharedMut<u8>,
    elastic: SharedMut<f64>,
    dissipated: SharedMut<f64>,
    sx: SharedMut<f64>,
    sy: SharedMut<f64>,
    sz: SharedMut<f64>,
    cohesion: SharedMut<f64>,
    tension: SharedMut<f64>,
    ca: &'a [u32],
    cb: &'a [u32],
    normal: &'a [[f64; 3]],
    arm_b: &'a [[f64; 3]],
    c_kn: &'a [f64],
    c_ks: &'a [f64],
    tan_phi: &'a [f64],
    lp_start: &'a [u32],
    roundoff_gap: &'a [f64],
    arm: &'a [Vec<f64>; 3],
    area: &'a [f64],
    cn: &'a [f64],
    cs: &'a [f64],
    pos: &'a [[f64; 3]],
    turn: &'a [[f64; 9]],
    vel: &'a [[f64; 3]],
    omega: &'a [[f64; 3]],
    chunks: &'a [usize],
    /// Free blocks come first in model order: a block index ≥ this is fixed.
    n_free: usize,
    dt_shear: f64,
    loss: StrengthLoss,
}

/// Whether this CPU runs the AVX2 instantiation of the kernel. `SLOPEDEM_PORTABLE_KERNEL=1`
/// forces the portable one (used to check that both give the same bits).
pub(crate) fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        static DETECTED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
        *DETECTED.get_or_init(|| {
            is_x86_feature_detected!("avx2")
                && std::env::var_os("SLOPEDEM_PORTABLE_KERNEL").is_none()
        })
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// One group of [`LANES`] lumped points of the current contact: reads their state at `l`
/// (global) / `j` (chunk-local), writes their new state, and adds their force and moments to
/// the contact's sums. `$V`/`$M` are the lane and mask types.
macro_rules! lane_group {
    ($V:ident, $M:ident, $x:ident, $g:ident, $l:ident, $j:ident, $sums:ident,
     $sx:ident, $sy:ident, $sz:ident, $cohesion:ident, $tension:ident) => {{
        let ctx = $x;
        let g = &$g;
        let (l, j) = ($l, $j);
        let s = |x: f64| $V::splat(x);
        let (rx, ry, rz) = (
            $V::load(&ctx.arm[0], l),
            $V::load(&ctx.arm[1], l),
            $V::load(&ctx.arm[2], l),
        );
        let area = $V::load(ctx.area, l);
        let knl = s(g.kn).mul(area);
        let ksl = s(g.ks).mul(area);
        let (mut fsx, mut fsy, mut fsz) = ($V::load($sx, j), $V::load($sy, j), $V::load($sz, j));
        let zero = s(0.0);
        let one = s(1.0);
        let (coh, ten) = if COH {
            ($V::load($cohesion, j), $V::load($tension, j))
        } else {
            (zero, zero)
        };
        // Current arms from a's and b's centroids: the stored set-up arm turned with each
        // block, b's shifted by the contact's offset (turned with b, `g.db`).
        let (aax, aay, aaz, abx, aby, abz);
        let db = g.db;
        if ROT {
            let (r, t) = (&g.ta, &g.tb);
            aax = s(r[0]).mul(rx).add(s(r[1]).mul(ry)).add(s(r[2]).mul(rz));
            aay = s(r[3]).mul(rx).add(s(r[4]).mul(ry)).add(s(r[5]).mul(rz));
            aaz = s(r[6]).mul(rx).add(s(r[7]).mul(ry)).add(s(r[8]).mul(rz));
            abx = s(t[0])
                .mul(rx)
                .add(s(t[1]).mul(ry))
                .add(s(t[2]).mul(rz))
                .add(s(db[0]));
            aby = s(t[3])
                .mul(rx)
                .add(s(t[4]).mul(ry))
                .add(s(t[5]).mul(rz))
                .add(s(db[1]));
            abz = s(t[6])
                .mul(rx)
                .add(s(t[7]).mul(ry))
                .add(s(t[8]).mul(rz))
                .add(s(db[2]));
        } else {
            (aax, aay, aaz) = (rx, ry, rz);
            (abx, aby, abz) = (rx.add(s(db[0])), ry.add(s(db[1])), rz.add(s(db[2])));
        }
        let n = g.n;
        let (nx, ny, nz) = (s(n[0]), s(n[1]), s(n[2]));
        let dx = s(g.dx0[0]).add(aax).sub(abx);
        let dy = s(g.dx0[1]).add(aay).sub(aby);
        let dz = s(g.dx0[2]).add(aaz).sub(abz);
        let delta = nx.mul(dx).add(ny.mul(dy)).add(nz.mul(dz));
        let fn_el = knl.mul(delta);
        // An LP opens when its spring would pull harder than its tensile strength (zero
        // without tension) and its gap is beyond the round-off floor of the geometry: a
        // rounding error of δ neither opens a touching LP nor breaks a bond (contract: faces
        // that touch are closed and bonded). Both kernels use the same rule.
        let open: $M = if COH {
            fn_el.lt(zero.sub(ten)).and(delta.lt(s(-g.roundoff)))
        } else {
            delta.lt(s(-g.roundoff))
        };
        // Relative velocity of b's material point with respect to a's.
        let (vx, vy, vz) = if ROT {
            let (va, vb, wa, wb) = (g.va, g.vb, g.wa, g.wb);
            (
                s(vb[0])
                    .add(s(wb[1]).mul(abz))
                    .sub(s(wb[2]).mul(aby))
                    .sub(s(va[0]).add(s(wa[1]).mul(aaz)).sub(s(wa[2]).mul(aay))),
                s(vb[1])
                    .add(s(wb[2]).mul(abx))
                    .sub(s(wb[0]).mul(abz))
                    .sub(s(va[1]).add(s(wa[2]).mul(aax)).sub(s(wa[0]).mul(aaz))),
                s(vb[2])
                    .add(s(wb[0]).mul(aby))
                    .sub(s(wb[1]).mul(abx))
                    .sub(s(va[2]).add(s(wa[0]).mul(aay)).sub(s(wa[1]).mul(aax))),
            )
        } else {
            (
                s(g.vb[0] - g.va[0]),
                s(g.vb[1] - g.va[1]),
                s(g.vb[2] - g.va[2]),
            )
        };
        let vn = nx.mul(vx).add(ny.mul(vy)).add(nz.mul(vz));
        let (tx, ty, tz) = (vx.sub(nx.mul(vn)), vy.sub(ny.mul(vn)), vz.sub(nz.mul(vn)));
        if ROT {
            // Keep the stored shear force in the current contact plane.
            let sn = nx.mul(fsx).add(ny.mul(fsy)).add(nz.mul(fsz));
            fsx = fsx.sub(nx.mul(sn));
            fsy = fsy.sub(ny.mul(sn));
            fsz = fsz.sub(nz.mul(sn));
        }
        let kdt = ksl.mul(s(ctx.dt_shear));
        fsx = fsx.sub(tx.mul(kdt));
        fsy = fsy.sub(ty.mul(kdt));
        fsz = fsz.sub(tz.mul(kdt));
        // Mohr–Coulomb with the spring's normal force, tension negative down to −t·Ai
        // (contract; as 3DEC and UDEC): c·Ai + tan φ·Fn, never below zero.
        let limit = if COH {
            coh.add(s(g.mu).mul(fn_el.max(zero.sub(ten)))).max(zero)
        } else {
            s(g.mu).mul(fn_el.max(zero))
        };
        let s2 = fsx.mul(fsx).add(fsy.mul(fsy)).add(fsz.mul(fsz));
        let slip: $M = s2.gt(limit.mul(limit));
        let keep = $V::select(open, zero, one);
        // The return to the Mohr–Coulomb limit and its work (|F_trial| − limit)/ks at the
        // limit force; the square root and the divisions (the longest latencies of the group)
        // only when a lane slips. Without slip the values are exactly `keep` and 0.
        let (sc, dw) = if slip.any() {
            let mag = s2.sqrt();
            (
                $V::select(slip, limit.div(mag), one).mul(keep),
                $V::select(slip.and_not(open), limit.mul(mag.sub(limit)).div(ksl), zero),
            )
        } else {
            (keep, zero)
        };
        fsx = fsx.mul(sc);
        fsy = fsy.mul(sc);
        fsz = fsz.mul(sc);
        // A closed LP never pulls harder than its tensile strength (round-off gaps included).
        let fn_eff = if COH {
            fn_el.max(zero.sub(ten)).mul(keep)
        } else {
            fn_el.max(zero).mul(keep)
        };
        let (mut fx, mut fy, mut fz) = (
            nx.mul(fn_eff).add(fsx),
            ny.mul(fn_eff).add(fsy),
            nz.mul(fn_eff).add(fsz),
        );
        let lost = match ctx.loss {
            StrengthLoss::SlipOrOpen => slip.or(open),
            StrengthLoss::Open => open,
            StrengthLoss::Never => zero.lt(zero),
        };
        let ten_out = if COH {
            $V::select(lost, zero, ten)
        } else {
            zero
        };
        if COH {
            $V::select(lost, zero, coh).store($cohesion, j);
            ten_out.store($tension, j);
        }
        if CD {
            // Dashpots act within the strength: the normal total never pulls beyond the
            // remaining tensile strength, and a slipping LP carries exactly its Mohr–Coulomb
            // limit, so sliding stays frictional.
            let (cnl, csl) = ($V::load(ctx.cn, l), $V::load(ctx.cs, l));
            let fn_d = fn_el.sub(cnl.mul(vn)).max(zero.sub(ten_out)).mul(keep);
            let (ddx, ddy, ddz) = (
                fsx.sub(csl.mul(tx)),
                fsy.sub(csl.mul(ty)),
                fsz.sub(csl.mul(tz)),
            );
            let d2 = ddx.mul(ddx).add(ddy.mul(ddy)).add(ddz.mul(ddz));
            let capped = $V::select(d2.gt(limit.mul(limit)), limit.div(d2.sqrt()), one);
            let cap = $V::select(slip.or(open), zero, capped);
            let own = $V::select(slip, one, zero);
            fx = nx.mul(fn_d).add(fsx.mul(own)).add(ddx.mul(cap));
            fy = ny.mul(fn_d).add(fsy.mul(own)).add(ddy.mul(cap));
            fz = nz.mul(fn_d).add(fsz.mul(own)).add(ddz.mul(cap));
        }
        fsx.store($sx, j);
        fsy.store($sy, j);
        fsz.store($sz, j);
        // Moments of the lane forces about the two centroids.
        let (mbx, mby, mbz) = (
            aby.mul(fz).sub(abz.mul(fy)),
            abz.mul(fx).sub(abx.mul(fz)),
            abx.mul(fy).sub(aby.mul(fx)),
        );
        let (max_, may, maz) = (
            aay.mul(fz).sub(aaz.mul(fy)),
            aaz.mul(fx).sub(aax.mul(fz)),
            aax.mul(fy).sub(aay.mul(fx)),
        );
        // The group's lane sums, four at a time (hadd/permute), added to the contact's.
        let r = $V::reduce4(fx, fy, fz, dw);
        $sums.f = add($sums.f, [r[0], r[1], r[2]]);
        $sums.diss += r[3];
        if ROT {
            let r1 = $V::reduce4(mbx, mby, mbz, max_);
            let r2 = $V::reduce4(may, maz, zero, zero);
            $sums.mb = add($sums.mb, [r1[0], r1[1], r1[2]]);
            $sums.ma = sub($sums.ma, [r1[3], r2[0], r2[1]]);
        }
        if TRACK {
            let (knl, ksl, delta, fn_eff) = (
                knl.to_array(),
                ksl.to_array(),
                delta.to_array(),
                fn_eff.to_array(),
            );
            let (sxa, sya, sza) = (fsx.to_array(), fsy.to_array(), fsz.to_array());
            let (open, slip) = (open.to_array(), slip.to_array());
            for q in 0..LANES {
                let real = knl[q] > 0.0;
                let ks_inv = if ksl[q] > 0.0 { 1.0 / ksl[q] } else { 0.0 };
                let ss = sxa[q] * sxa[q] + sya[q] * sya[q] + sza[q] * sza[q];
                if real {
                    $sums.elastic += 0.5 * fn_eff[q] * delta[q] + 0.5 * ss * ks_inv;
                }
                let loaded = real && !open[q] && delta[q].abs() > g.roundoff;
                $sums.loaded += loaded as u32;
                $sums.slipping += (loaded && slip[q]) as u32;
            }
        }
    }};
}

/// Per-contact values shared by its LP groups.
struct ContactFrame {
    ta: [f64; 9],
    tb: [f64; 9],
    n: [f64; 3],
    dx0: [f64; 3],
    /// The contact's arm offset on b, turned with b (see `Contacts::arm_b`).
    db: [f64; 3],
    kn: f64,
    ks: f64,
    va: [f64; 3],
    vb: [f64; 3],
    wa: [f64; 3],
    wb: [f64; 3],
    mu: f64,
    roundoff: f64,
}

/// Per-contact sums over its LPs.
#[derive(Default)]
struct Sums {
    f: [f64; 3],
    ma: [f64; 3],
    mb: [f64; 3],
    diss: f64,
    elastic: f64,
    loaded: u32,
    slipping: u32,
}

macro_rules! chunk_body {
    ($V:ident, $M:ident, $x:ident, $k:ident) => {{
        let x = $x;
        let (c0, c1) = (x.chunks[$k], x.chunks[$k + 1]);
        let (l0, l1) = (x.lp_start[c0] as usize, x.lp_start[c1] as usize);
        // SAFETY: chunks are disjoint contact ranges, and their LP ranges are disjoint too
        // (lp_start is increasing); each task touches only its own ranges.
        let (force, moment_a, moment_b, slipping, elastic, dissipated) = unsafe {
            (
                x.force.range(c0, c1),
                x.moment_a.range(c0, c1),
                x.moment_b.range(c0, c1),
                x.slipping.range(c0, c1),
                x.elastic.range(c0, c1),
                x.dissipated.range(c0, c1),
            )
        };
        // SAFETY: this chunk's own LP range, as above.
        // SAFETY: this chunk's own LP range, as above.
        let (sx, sy, sz) = unsafe { (x.sx.range(l0, l1), x.sy.range(l0, l1), x.sz.range(l0, l1)) };
        let (cohesion, tension) = if COH {
            // SAFETY: this chunk's own LP range, as above.
            unsafe { (x.cohesion.range(l0, l1), x.tension.range(l0, l1)) }
        } else {
            (&mut [][..], &mut [][..])
        };
        for ci in c0..c1 {
            let (ia, ib) = (x.ca[ci] as usize, x.cb[ci] as usize);
            let (ta, tb) = (x.turn[ia], x.turn[ib]);
            let db = if ROT {
                mat_vec(&tb, x.arm_b[ci])
            } else {
                x.arm_b[ci]
            };
            let wb = if ROT { x.omega[ib] } else { [0.0; 3] };
            let g = ContactFrame {
                ta,
                tb,
                n: if ROT {
                    contact_normal(&ta, &tb, x.normal[ci], ia.max(ib) >= x.n_free)
                } else {
                    x.normal[ci]
                },
                dx0: sub(x.pos[ia], x.pos[ib]),
                db,
                kn: x.c_kn[ci],
                ks: x.c_ks[ci],
                va: x.vel[ia],
                vb: x.vel[ib],
                wa: if ROT { x.omega[ia] } else { [0.0; 3] },
                wb,
                mu: x.tan_phi[ci],
                roundoff: x.roundoff_gap[ci],
            };
            let mut sums = Sums::default();
            let mut l = x.lp_start[ci] as usize;
            while l < x.lp_start[ci + 1] as usize {
                let j = l - l0;
                lane_group!($V, $M, x, g, l, j, sums, sx, sy, sz, cohesion, tension);
                l += LANES;
            }
            let o = ci - c0;
            force[o] = sums.f;
            if ROT {
                moment_a[o] = sums.ma;
                moment_b[o] = sums.mb;
            }
            dissipated[o] += sums.diss;
            if TRACK {
                slipping[o] = if sums.loaded > 0 && sums.slipping == sums.loaded {
                    slip_sides(g.va, g.vb)
                } else {
                    0
                };
                elastic[o] = sums.elastic;
            }
        }
    }};
}

/// Which blocks a contact at its strength limit flags sliding (bit 0: a, bit 1: b): each
/// one whose centroid moves at least half the slip speed |va − vb|, so a block resting under
/// a slider is not flagged and the slider is; none while the two do not move relative to
/// each other (a face at its limit with no motion yet: nothing slides). A fixed block is
/// never flagged by the block pass.
#[inline(always)]
fn slip_sides(va: [f64; 3], vb: [f64; 3]) -> u8 {
    let d = sub(va, vb);
    let quarter = 0.25 * dot(d, d);
    if quarter.is_nan() || quarter <= 0.0 {
        return 0;
    }
    (dot(va, va) >= quarter) as u8 | (((dot(vb, vb) >= quarter) as u8) << 1)
}

/// One parallel task on portable lanes.
#[allow(unused_unsafe)]
fn chunk<const ROT: bool, const COH: bool, const CD: bool, const TRACK: bool>(x: &Ctx, k: usize) {
    // SAFETY: P4's methods have no preconditions beyond their bounds checks.
    unsafe { chunk_body!(P4, M4, x, k) }
}

/// One parallel task on AVX2 lanes.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(unused_unsafe)]
unsafe fn chunk_avx2<const ROT: bool, const COH: bool, const CD: bool, const TRACK: bool>(
    x: &Ctx,
    k: usize,
) {
    // SAFETY: this function only runs on CPUs with AVX2 (the caller checked).
    unsafe { chunk_body!(F4, MF4, x, k) }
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
    loss: StrengthLoss,
) {
    let [sx, sy, sz] = &mut lp.shear;
    let ctx = Ctx {
        force: SharedMut::new(&mut c.force),
        moment_a: SharedMut::new(&mut c.moment_a),
        moment_b: SharedMut::new(&mut c.moment_b),
        slipping: SharedMut::new(&mut c.slipping),
        elastic: SharedMut::new(&mut c.elastic),
        dissipated: SharedMut::new(&mut c.dissipated),
        sx: SharedMut::new(sx),
        sy: SharedMut::new(sy),
        sz: SharedMut::new(sz),
        cohesion: SharedMut::new(&mut lp.cohesion),
        tension: SharedMut::new(&mut lp.tension),
        ca: &c.a,
        cb: &c.b,
        normal: &c.normal,
        arm_b: &c.arm_b,
        c_kn: &c.kn,
        c_ks: &c.ks,
        tan_phi: &c.tan_phi,
        lp_start: &c.lp_start,
        roundoff_gap: &c.roundoff_gap,
        arm: &lp.arm,
        area: &lp.area,
        cn: &lp.cn,
        cs: &lp.cs,
        pos: &blocks.pos,
        turn: &blocks.turn,
        vel: &blocks.vel,
        omega: &blocks.omega,
        chunks,
        n_free: blocks.n_free,
        dt_shear,
        loss,
    };
    let avx2 = has_avx2();
    (0..chunks.len() - 1).into_par_iter().for_each(|k| {
        #[cfg(target_arch = "x86_64")]
        if avx2 {
            // SAFETY: the CPU has AVX2 (checked at run time).
            unsafe { chunk_avx2::<ROT, COH, CD, TRACK>(&ctx, k) };
            return;
        }
        let _ = avx2;
        chunk::<ROT, COH, CD, TRACK>(&ctx, k)
    });
}
