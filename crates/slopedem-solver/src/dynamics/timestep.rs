//! The guaranteed time-step bound (contract "Control"; seed section 4.3).
//!
//! For a free block s, with LP springs k_i (the larger of kn·Ai and ks·Ai: the largest
//! eigenvalue of the LP's 3×3 spring tensor) at arms r_i from its centroid, Cauchy–Schwarz
//! gives |v + ω×r|² ≤ (m|v|² + I_min|ω|²)(1/m + r²/I_min), and a Gershgorin row sum over
//! the springs (each couples two blocks, neighbours moving in antiphase included) gives
//!
//!   ω_max² ≤ max_s 2·Σ_i k_i·(1/m_s + r_i²/I_min,s)
//!
//! (without the rotation term when rotation is off); a bolt's axial and dowel springs enter
//! the rows of its two blocks the same way, at the arms of its ends, and a deformable block's
//! internal springs add their own Gershgorin row to each of its points (seed section 4.3:
//! the stiffer of joints and blocks governs). This bounds every natural frequency of
//! the assembled system, translation and rotation coupled, so the central-difference scheme
//! is stable for Δt ≤ 2/ω_max. Contact dashpots are evaluated at the half step (lagged), which
//! lowers the limit: with η ≥ every modal damping rate (the same row sum over the dashpots),
//! Δt_crit = 2/(sqrt(ω_max² + η²/4) + η/2), equal to 2/ω_max without contact damping.
//! The automatic step is dt_factor·π·Δt_crit, which is dt_factor·T_min with T_min = 2π/ω_max.

use super::model::Model;

/// The bound and what follows from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeStepBound {
    /// Upper bound of the highest natural frequency, rad/s (0 when there are no springs).
    pub omega_max: f64,
    /// Upper bound of the modal damping rate of the contact dashpots, 1/s.
    pub damping_rate: f64,
    /// Stability limit of the step, s (None when nothing is elastic: no contacts).
    pub critical_dt: Option<f64>,
    /// The free block (model index) whose row gives ω_max.
    pub governing_block: Option<usize>,
}

/// Computes the bound for `model`; `rotation` says whether rotational DOFs are integrated.
pub fn frequency_bound(model: &Model, rotation: bool) -> TimeStepBound {
    let b = &model.blocks;
    let n_free = b.n_free;
    let mut kk = vec![0.0f64; n_free];
    let mut cc = vec![0.0f64; n_free];
    let c = &model.contacts;
    let lp = &model.lps;
    let has_damping = !lp.cn.is_empty();
    for ci in 0..c.a.len() {
        let (ia, ib) = (c.a[ci] as usize, c.b[ci] as usize);
        for l in c.lp_start[ci] as usize..c.lp_start[ci + 1] as usize {
            let k = model.lp_kn(ci, l).max(model.lp_ks(ci, l));
            let d = if has_damping {
                lp.cn[l].max(lp.cs[l])
            } else {
                0.0
            };
            let (arm_a, arm_b) = model.arms(ci, l);
            for (s, r) in [(ia, arm_a), (ib, arm_b)] {
                if s < n_free {
                    let r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
                    let i_min = b.inertia[s][0].min(b.inertia[s][1]).min(b.inertia[s][2]);
                    let w = b.inv_mass[s] + if rotation { r2 / i_min } else { 0.0 };
                    kk[s] += k * w;
                    cc[s] += d * w;
                }
            }
        }
    }
    // Bolts are springs between two material points too: the bar's axial stiffness and its
    // dowel's, at the arms of their ends.
    for bolt in &model.loads.anchors.bolts {
        let dowel = bolt.dowel.as_ref();
        for side in 0..2 {
            let s = bolt.blocks[side] as usize;
            if s >= n_free {
                continue;
            }
            let i_min = b.inertia[s][0].min(b.inertia[s][1]).min(b.inertia[s][2]);
            let w = |r: [f64; 3]| {
                let r = super::v3::mat_vec(&b.turn[s], r);
                b.inv_mass[s]
                    + if rotation {
                        super::v3::dot(r, r) / i_min
                    } else {
                        0.0
                    }
            };
            kk[s] += bolt.stiffness * w(bolt.arms[side]);
            if let Some(d) = dowel {
                kk[s] += d.stiffness * w(d.arms[side]);
            }
        }
    }
    // A deformable block's internal springs: each point's Gershgorin row of the stiffness,
    // Σ_j ‖K_ij‖/m_i, already the whole row (the contact rows above are doubled below).
    for blk in &model.deformable.blocks {
        for (s, row) in blk.range().zip(blk.row_bounds) {
            kk[s] += 0.5 * row;
        }
    }
    let (mut omega2, mut eta, mut gov) = (0.0f64, 0.0f64, None);
    for s in 0..n_free {
        if 2.0 * kk[s] > omega2 {
            omega2 = 2.0 * kk[s];
            gov = Some(s);
        }
        eta = eta.max(2.0 * cc[s]);
    }
    let omega_max = omega2.sqrt();
    let critical_dt = if omega_max > 0.0 {
        Some(2.0 / ((omega2 + eta * eta / 4.0).sqrt() + eta / 2.0))
    } else {
        None
    };
    TimeStepBound {
        omega_max,
        damping_rate: eta,
        critical_dt,
        governing_block: gov,
    }
}
