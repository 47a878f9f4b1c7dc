//! The statically admissible equilibrium: the contract's linear equilibrium (every LP bonded,
//! tension allowed, no strength limit), then the joints' strength applied to it until no LP
//! carries more than it can.
//!
//! The linear state can ask an LP for tension it does not have, or for more shear than
//! c·Ai + tan φ·Fn (a cube on a 30° plane asks its uphill LP for tension: the weight's line
//! falls outside the kern of its four LPs). Started from there, such an LP opens or slips at
//! step 1 and the block rings and walks (contract 1.1 §1: "slips or opens at once"). This
//! module goes on from the linear state instead, in rounds:
//! 1. every LP whose normal force is below −t·Ai opens (no spring, no force); every LP whose
//!    shear exceeds its Mohr–Coulomb limit slips (its stored shear returned to the limit, its
//!    shear tangent [`super::system::SLIP_TANGENT`]·ks·Ai), with the strength it keeps by the
//!    run's [`StrengthRule`]; an opened LP that is pressed again closes;
//! 2. the stiffness of those modes is factored and the kernel's force law balanced with it
//!    (modified Newton, the stored shear of slipping LPs returned to the limit after every
//!    move);
//! 3. until a round changes no LP. The state is then in equilibrium with every LP within its
//!    strength: the kernel's first step sees no out-of-balance force and nothing to slip.
//!
//! Where the strength cannot carry the loads (a block that slides), no such state exists: the
//! stiffness of the remaining modes is singular, or the out-of-balance force does not fall.
//! The model then goes back to the linear equilibrium and the report says so.

use super::super::model::Model;
use super::apply::{balance, gap_shift, imbalance};
use super::system::{ContactState, System, BONDED, OPEN, SLIP};
use super::{
    len3, max_displacement, Equilibrium, EquilibriumError, EquilibriumOptions, Prepared,
    StaticLoads,
};
use crate::dynamics::v3::{q_conj, q_to_rotation_vector, qmul, scale, sub};
use std::time::Instant;

/// Largest out-of-balance force, relative to the largest block load, that an admissible
/// state may keep (its corrections stop at the round-off floor, far below this).
const ADMISSIBLE_BALANCE: f64 = 1e-7;
/// Corrections per round of the admissible search at most.
const ADMISSIBLE_CORRECTIONS: usize = 200;
/// The force, relative to the largest block load, below which a lumped point's excess over
/// its strength counts as the solve's residual, not as a demand (the linear solve is accurate
/// to ~1e-12 of the load; an LP's force to a few orders less).
const FORCE_RESOLUTION: f64 = 1e-9;
/// PCG iterations the search may spend, in multiples of the linear solve's (plus 50).
const PCG_BUDGET: usize = 4;
/// Rounds of mode changes before the search gives up.
const MAX_ROUNDS: usize = 50;

/// What an LP keeps of its peak strength when the admissible search opens or slips it: the
/// run's `StrengthLoss` rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StrengthRule {
    /// Cohesion and tensile strength are lost when it slips or opens (dynamic analysis).
    LostOnSlipOrOpen,
    /// Lost only when it opens (factor-of-safety trials: perfectly plastic).
    LostOnOpen,
}

/// The outcome of the admissible search.
#[derive(Debug, Clone, PartialEq)]
pub struct Admissible {
    /// Whether every LP is within its strength at the returned state (false: the model is at
    /// the linear equilibrium, see `reason`).
    pub admissible: bool,
    /// LPs open at the returned state.
    pub open: usize,
    /// LPs at their Mohr–Coulomb limit at the returned state.
    pub slipping: usize,
    /// Rounds of mode changes made.
    pub rounds: usize,
    /// Free blocks (model indices) with no bonded LP left: the joints cannot hold them, and
    /// the state is balanced but for their acceleration along the directions their normal
    /// springs leave free (the d'Alembert force through the centroid, which has no moment).
    pub sliding: Vec<usize>,
    /// Why no admissible state was found.
    pub reason: Option<String>,
    /// Free blocks (model indices) whose springs within the strength no longer hold all six
    /// rigid motions (every LP open, or those left in a line): no admissible state, they
    /// keep the linear equilibrium's and move from step 1 (also listed in `sliding`).
    pub loose: Vec<usize>,
}

/// [`super::settle_equilibrium`], then the admissible search of the module docs under
/// `rule`. The returned displacements are from the given state to the returned one.
pub fn settle_admissible(
    model: &mut Model,
    loads: &StaticLoads,
    opts: &EquilibriumOptions,
    rule: StrengthRule,
) -> Result<(Equilibrium, Admissible), EquilibriumError> {
    let t0 = Instant::now();
    let nf = model.blocks.n_free;
    let given = (
        model.blocks.pos[..nf].to_vec(),
        model.blocks.quat[..nf].to_vec(),
    );
    let shift = gap_shift(model, &System::new(model));
    let mut eq = super::settle_equilibrium(model, loads, opts)?;
    let linear = (
        model.blocks.clone(),
        model.lps.shear.clone(),
        model.lps.cohesion.clone(),
        model.lps.tension.clone(),
    );
    let w = (0..nf).map(|i| len3(loads.force[i])).fold(0.0, f64::max);
    let mut adm = Admissible {
        admissible: true,
        open: 0,
        slipping: 0,
        rounds: 0,
        reason: None,
        sliding: Vec::new(),
        loose: Vec::new(),
    };
    let mut mode = vec![BONDED; model.lps.len()];
    let outcome = search(
        model, loads, opts, rule, &shift, w, &mut mode, &mut adm, &mut eq,
    );
    if let Err(reason) = outcome {
        (
            model.blocks,
            model.lps.shear,
            model.lps.cohesion,
            model.lps.tension,
        ) = linear;
        adm.admissible = false;
        adm.reason = Some(reason);
        eq.seconds = t0.elapsed().as_secs_f64();
        return Ok((eq, adm));
    }
    adm.sliding.extend(adm.loose.iter().copied());
    adm.sliding.sort_unstable();
    adm.sliding.dedup();
    adm.open = mode.iter().filter(|&&m| m == OPEN).count();
    adm.slipping = mode.iter().filter(|&&m| m == SLIP).count();
    let mut sys = System::new(model);
    sys.mode = mode;
    eq.elastic_energy = sys.elastic_energy(model, &shift);
    for &i in &sys.block {
        let i = i as usize;
        eq.displacement[i] = sub(model.blocks.pos[i], given.0[i]);
        eq.rotation[i] = q_to_rotation_vector(qmul(model.blocks.quat[i], q_conj(given.1[i])));
    }
    eq.max_displacement = max_displacement(model, &eq.displacement, &eq.rotation);
    eq.seconds = t0.elapsed().as_secs_f64();
    Ok((eq, adm))
}

/// The rounds of the module docs; `Err` names why no admissible state exists.
#[allow(clippy::too_many_arguments)]
fn search(
    model: &mut Model,
    loads: &StaticLoads,
    opts: &EquilibriumOptions,
    rule: StrengthRule,
    shift: &[f64],
    w: f64,
    mode: &mut [u8],
    adm: &mut Admissible,
    eq: &mut Equilibrium,
) -> Result<(), String> {
    let mut relief = Relief::none();
    // The search's PCG iterations are bounded by a multiple of the linear solve's, so it
    // costs at most about that many linear solves (deterministically: a count, not a clock).
    let mut budget = PCG_BUDGET * (eq.iterations + 50);
    for round in 0..MAX_ROUNDS {
        if crate::interrupt::requested() {
            return Err("interrupted: the run was asked to stop".to_string());
        }
        let changed = classify(model, mode, shift, rule, FORCE_RESOLUTION * w);
        if changed == 0 {
            let mut sys = System::new(model);
            sys.mode = mode.to_vec();
            sys.drop_blocks(model, &adm.loose);
            let mut r = sys.rhs(model, loads, shift);
            relief.apply(&mut r);
            adm.sliding = relief.blocks();
            eq.imbalance = if w > 0.0 {
                imbalance(model, &sys, &r, w)
            } else {
                0.0
            };
            return Ok(());
        }
        adm.rounds = round + 1;
        let mut sys = System::new(model);
        sys.mode = mode.to_vec();
        // Blocks whose remaining springs no longer hold all six motions (every LP open, or
        // those left in a line) have no state within the strength: they keep the linear
        // equilibrium's and move from step 1.
        let mut loose = ungrounded(model, &sys, mode);
        sys.drop_blocks(model, &loose);
        loose.extend(
            sys.diagonal_blocks(model)
                .iter()
                .enumerate()
                .filter(|(_, d)| super::pcg::invert_spd6(d).is_none())
                .map(|(s, _)| sys.block[s] as usize),
        );
        if !loose.is_empty() {
            sys.drop_blocks(model, &loose);
            for i in loose {
                if !adm.loose.contains(&i) {
                    adm.loose.push(i);
                }
            }
        }
        let prep = Prepared::build(sys, model, opts).map_err(|e| {
            format!("with the LPs that exceed their strength opened or slipping, {e}")
        })?;
        // Within the strength first; only blocks that cannot be balanced so, with every LP
        // open or slipping, are relieved of their accelerating force.
        relief = Relief::none();
        let mut imb = settle_round(
            model,
            loads,
            opts,
            shift,
            w,
            mode,
            &prep,
            &relief,
            eq,
            &mut budget,
        )?;
        if !(imb <= ADMISSIBLE_BALANCE) {
            relief = Relief::new(model, &prep.sys, mode);
            if !relief.free.is_empty() {
                imb = settle_round(
                    model,
                    loads,
                    opts,
                    shift,
                    w,
                    mode,
                    &prep,
                    &relief,
                    eq,
                    &mut budget,
                )?;
            }
        }
        if !(imb <= ADMISSIBLE_BALANCE) {
            return Err(format!(
                "the joints' strength cannot carry the static loads: an out-of-balance force of {imb:.2e} x the largest block load remains with {} LP(s) open and {} slipping",
                mode.iter().filter(|&&m| m == OPEN).count(),
                mode.iter().filter(|&&m| m == SLIP).count()
            ));
        }
    }
    Err(format!(
        "the LPs' open and slipping states did not settle in {MAX_ROUNDS} rounds"
    ))
}

/// One balance of a round: corrections with the round's factor, slipping LPs returned to
/// their limit after every move (exactly to it on a relieved block's contacts), `relief`'s
/// accelerating forces left out. The final imbalance.
#[allow(clippy::too_many_arguments)]
fn settle_round(
    model: &mut Model,
    loads: &StaticLoads,
    opts: &EquilibriumOptions,
    shift: &[f64],
    w: f64,
    mode: &[u8],
    prep: &Prepared,
    relief: &Relief,
    eq: &mut Equilibrium,
    budget: &mut usize,
) -> Result<f64, String> {
    if *budget == 0 {
        return Err("the search's PCG iteration budget is spent".into());
    }
    let target = opts.tolerance * w.max(f64::MIN_POSITIVE);
    let exact = relief.contacts(model);
    // The return to the limit makes the corrections converge linearly (the initial-stiffness
    // method), not quadratically.
    let slow = EquilibriumOptions {
        corrections: ADMISSIBLE_CORRECTIONS,
        max_iterations: *budget,
        ..*opts
    };
    let (imb, corrections, it) = balance(
        model,
        loads,
        prep,
        shift,
        &slow,
        w,
        target,
        0.99,
        |m| return_to_limit(m, mode, shift, &exact),
        |r| relief.apply(r),
    )
    .map_err(|e| e.to_string())?;
    eq.corrections += corrections;
    eq.iterations += it;
    *budget = budget.saturating_sub(it);
    Ok(imb)
}

/// Free blocks with unknowns in `sys` that no chain of contacts with a closed LP ties to a
/// fixed block (model indices).
fn ungrounded(m: &Model, sys: &System, mode: &[u8]) -> Vec<usize> {
    let nf = m.blocks.n_free;
    let mut parent: Vec<u32> = (0..nf as u32).collect();
    fn find(p: &mut [u32], mut x: u32) -> u32 {
        while p[x as usize] != x {
            let g = p[p[x as usize] as usize];
            p[x as usize] = g;
            x = g;
        }
        x
    }
    let closed = |c: usize| {
        (m.contacts.lp_start[c] as usize..m.contacts.lp_start[c + 1] as usize)
            .any(|l| m.lps.area[l] > 0.0 && mode[l] != OPEN)
    };
    let mut grounded = vec![false; nf];
    let mut ground_links = Vec::new();
    for c in 0..m.n_contacts() {
        if !closed(c) {
            continue;
        }
        let (a, b) = (m.contacts.a[c] as usize, m.contacts.b[c] as usize);
        if a < nf && b < nf {
            let (ra, rb) = (find(&mut parent, a as u32), find(&mut parent, b as u32));
            if ra != rb {
                parent[ra.max(rb) as usize] = ra.min(rb);
            }
        } else if a < nf || b < nf {
            ground_links.push(a.min(b));
        }
    }
    for i in ground_links {
        let r = find(&mut parent, i as u32) as usize;
        grounded[r] = true;
    }
    sys.block
        .iter()
        .map(|&i| i as usize)
        .filter(|&i| !grounded[find(&mut parent, i as u32) as usize])
        .collect()
}

/// Normal force, shear force (projected on the contact plane) and its Mohr–Coulomb limit of
/// LP `l` of contact `c` at the model's state.
struct LpForce {
    fn_: f64,
    shear: [f64; 3],
    limit: f64,
}

fn lp_force(m: &Model, c: usize, l: usize, shift: &[f64]) -> LpForce {
    let lp = ContactState::new(m, c).lp(m, l, shift);
    let fn_ = m.contacts.kn[c] * m.lps.area[l] * lp.delta;
    let shear = lp.shear;
    let t = strength(&m.lps.tension, l);
    let limit = (strength(&m.lps.cohesion, l) + m.contacts.tan_phi[c] * fn_.max(-t)).max(0.0);
    LpForce { fn_, shear, limit }
}

/// An LP's cohesion or tensile strength, N (the arrays are empty when no joint has any).
fn strength(v: &[f64], l: usize) -> f64 {
    v.get(l).copied().unwrap_or(0.0)
}

/// Takes LP `l`'s cohesion and tensile strength away (when the scene has any).
fn lose_bond(m: &mut Model, l: usize) {
    if let Some(c) = m.lps.cohesion.get_mut(l) {
        *c = 0.0;
    }
    if let Some(t) = m.lps.tension.get_mut(l) {
        *t = 0.0;
    }
}

fn set_shear(m: &mut Model, l: usize, s: [f64; 3]) {
    for k in 0..3 {
        m.lps.shear[k][l] = s[k];
    }
}

/// Opens, closes and slips the LPs of the module docs at the model's state (returning
/// slipping LPs' shear to their limit); the number of LPs whose mode changed.
fn classify(
    m: &mut Model,
    mode: &mut [u8],
    shift: &[f64],
    rule: StrengthRule,
    resolution: f64,
) -> usize {
    let nf = m.blocks.n_free;
    let mut changed = 0;
    for c in 0..m.n_contacts() {
        let (a, b) = (m.contacts.a[c] as usize, m.contacts.b[c] as usize);
        if a >= nf && b >= nf {
            continue;
        }
        let floor = m.contacts.kn[c] * m.contacts.roundoff_gap[c];
        for l in m.contacts.lp_start[c] as usize..m.contacts.lp_start[c + 1] as usize {
            if m.lps.area[l] <= 0.0 {
                continue;
            }
            let f = lp_force(m, c, l, shift);
            // Forces within the solve's resolution of a limit do not change a mode: side
            // faces of a grid of cubes carry no force but the solver's residual.
            let tol = (floor * m.lps.area[l]).max(resolution);
            if mode[l] == OPEN {
                if f.fn_ > tol {
                    mode[l] = BONDED;
                    changed += 1;
                }
                continue;
            }
            if f.fn_ < -strength(&m.lps.tension, l) - tol {
                mode[l] = OPEN;
                changed += 1;
                set_shear(m, l, [0.0; 3]);
                lose_bond(m, l);
                continue;
            }
            let mag = len3(f.shear);
            if mag > f.limit * (1.0 + 1e-9) + tol {
                if mode[l] == BONDED {
                    mode[l] = SLIP;
                    changed += 1;
                    if rule == StrengthRule::LostOnSlipOrOpen {
                        lose_bond(m, l);
                    }
                }
                let limit = lp_force(m, c, l, shift).limit;
                set_shear(m, l, scale(f.shear, limit / mag));
            }
        }
    }
    changed
}

/// After a move: open LPs carry nothing, slipping LPs at most their limit along their shear;
/// exactly their limit on the contacts of a sliding block (`exact`: friction fully
/// mobilised, a slipping LP whose normal force grew carries more).
fn return_to_limit(m: &mut Model, mode: &[u8], shift: &[f64], exact: &[bool]) {
    for c in 0..m.n_contacts() {
        for l in m.contacts.lp_start[c] as usize..m.contacts.lp_start[c + 1] as usize {
            match mode[l] {
                OPEN => set_shear(m, l, [0.0; 3]),
                SLIP => {
                    let f = lp_force(m, c, l, shift);
                    let mag = len3(f.shear);
                    if mag > 0.0 && (exact[c] || mag > f.limit) {
                        set_shear(m, l, scale(f.shear, f.limit / mag));
                    }
                }
                _ => {}
            }
        }
    }
}

/// The accelerating force of blocks that slide: for every block whose LPs are all open or
/// slipping, the projector onto the translations its normal springs do not restrain (the
/// eigenvectors of Σ kn·Ai·n·nᵀ with eigenvalue below 1e-6 of the largest: the contact plane
/// of a block on one face, the line of intersection of a wedge's two planes).
struct Relief {
    /// (slot, projector onto the free translations, row-major).
    free: Vec<(usize, [f64; 9])>,
    ids: Vec<usize>,
}

impl Relief {
    fn none() -> Self {
        Relief {
            free: Vec::new(),
            ids: Vec::new(),
        }
    }

    fn new(m: &Model, sys: &System, mode: &[u8]) -> Self {
        use nalgebra::{Matrix3, Vector3};
        let b = &m.blocks;
        let mut free = Vec::new();
        let mut ids = Vec::new();
        for (s, &i) in sys.block.iter().enumerate() {
            let i = i as usize;
            let mut nn = Matrix3::<f64>::zeros();
            let mut bonded = false;
            for &e in &b.gather[b.gather_start[i] as usize..b.gather_start[i + 1] as usize] {
                let c = (e >> 1) as usize;
                let n = Vector3::from(m.normal(c));
                for l in m.contacts.lp_start[c] as usize..m.contacts.lp_start[c + 1] as usize {
                    if m.lps.area[l] <= 0.0 {
                        continue;
                    }
                    match mode[l] {
                        BONDED => bonded = true,
                        SLIP => nn += n * n.transpose() * (m.contacts.kn[c] * m.lps.area[l]),
                        _ => {}
                    }
                }
            }
            if bonded {
                continue;
            }
            let eig = nn.symmetric_eigen();
            let top = eig.eigenvalues.max();
            let mut p = Matrix3::<f64>::zeros();
            for k in 0..3 {
                if eig.eigenvalues[k] <= 1e-6 * top {
                    let v = eig.eigenvectors.column(k);
                    p += v * v.transpose();
                }
            }
            if p != Matrix3::zeros() {
                let mut rows = [0.0; 9];
                for r in 0..3 {
                    for c in 0..3 {
                        rows[3 * r + c] = p[(r, c)];
                    }
                }
                free.push((s, rows));
                ids.push(i);
            }
        }
        Relief { free, ids }
    }

    /// Takes each sliding block's accelerating force out of the residual `r` (per slot).
    fn apply(&self, r: &mut [f64]) {
        for (s, p) in &self.free {
            let f = [r[6 * s], r[6 * s + 1], r[6 * s + 2]];
            let a = crate::dynamics::v3::mat_vec(p, f);
            for k in 0..3 {
                r[6 * s + k] -= a[k];
            }
        }
    }

    /// Whether each contact touches a sliding block.
    fn contacts(&self, m: &Model) -> Vec<bool> {
        let mut sliding = vec![false; m.blocks.n_free];
        for &i in &self.ids {
            sliding[i] = true;
        }
        (0..m.n_contacts())
            .map(|c| {
                let (a, b) = (m.contacts.a[c] as usize, m.contacts.b[c] as usize);
                sliding.get(a).copied().unwrap_or(false) || sliding.get(b).copied().unwrap_or(false)
            })
            .collect()
    }

    fn blocks(&self) -> Vec<usize> {
        self.ids.clone()
    }
}
