//! The state a run starts from (contract 1.1 §1, `control.initial`).
//!
//! `at_rest` is set-up's own state: the given geometry, unloaded springs, the body forces
//! switched on at once. `equilibrium` moves the built model to the static elastic equilibrium
//! of its free blocks under the scene's static loads ([`static_loads`], the one place a new
//! static load joins the right-hand side) with [`super::equilibrium::settle_equilibrium`], and
//! then makes that state the reference of the run: displacements, rotations and gravity's
//! work are measured from it, and the divergence guard's budget is the elastic energy stored
//! in it.

use super::equilibrium::{settle_admissible, EquilibriumOptions, StaticLoads, StrengthRule};
use super::setup::Built;
use super::terms::Gravity;
use super::v3::{q_conj, q_to_rotation_vector, qmul};
use crate::result::InitialReport;

/// The equilibrium start of a run, kept with its model (a factor-of-safety search clones it
/// into every trial).
#[derive(Debug, Clone)]
pub struct Start {
    /// Orientation of each free block at the start (model order): the reference of result
    /// rotations.
    pub quat: Vec<[f64; 4]>,
    /// Centroid displacement from the given geometry to the start, per free block (model
    /// order), m.
    pub displacement: Vec<[f64; 3]>,
    /// Rotation vector from the given orientation to the start, per free block, rad.
    pub rotation: Vec<[f64; 3]>,
    /// What the result reports as `initial`.
    pub report: InitialReport,
}

/// The static loads on the free blocks of `built`: every time-independent load of the scene
/// summed through the same [`super::BlockTerm::load`] the step loop uses (gravity and the
/// seismic coefficient), plus water, applied forces and bolt pretension at the given state
/// ([`super::loads::add_static`]).
pub fn static_loads(built: &Built) -> StaticLoads {
    let m = &built.model;
    let mut loads = StaticLoads::of(m, &Gravity(m.static_body()));
    super::loads::add_static(m, &mut loads);
    loads
}

/// Most unsupported blocks a warning names.
const NAMED: usize = 20;

/// Moves `built` to the static equilibrium of its free blocks (see the module docs) and
/// records it in `built.start`. A failed solve (singular or ill-conditioned stiffness, PCG
/// without convergence) leaves the model exactly as given: the report carries the error and
/// the returned warnings say so. Returns the warnings for the result (the unsupported blocks,
/// named, and any failure).
pub fn start_from_equilibrium(
    built: &mut Built,
    opts: &EquilibriumOptions,
    rule: StrengthRule,
) -> Vec<String> {
    let mut warnings = Vec::new();
    let loads = static_loads(built);
    let saved = (
        built.model.blocks.clone(),
        built.model.lps.shear.clone(),
        built.model.lps.cohesion.clone(),
        built.model.lps.tension.clone(),
    );
    let nf = built.model.blocks.n_free;
    let err = match settle_admissible(&mut built.model, &loads, opts, rule) {
        Ok((eq, adm)) => {
            let b = &mut built.model.blocks;
            b.pos0[..nf].copy_from_slice(&b.pos[..nf]);
            // Bolts are installed on the settled slope: their length is measured here, so they
            // start at their pretension (which the equilibrium carried as a load).
            super::loads::install_bolts(&mut built.model);
            built.initial_elastic_energy = eq.elastic_energy;
            let unsupported = named(built, &eq.unsupported);
            if !eq.unsupported.is_empty() {
                warnings.push(unsupported_warning(&unsupported, eq.unsupported.len()));
            }
            if !adm.sliding.is_empty() {
                let ids = named(built, &adm.sliding);
                let shown: Vec<String> =
                    ids.iter().take(NAMED).map(|s| format!("\"{s}\"")).collect();
                warnings.push(format!(
                    "control.initial: the joints cannot hold {} block(s) under the static loads (every lumped point open or at its limit): they start sliding from a state balanced but for their acceleration: {}{}",
                    ids.len(),
                    shown.join(", "),
                    if ids.len() > NAMED { format!(" and {} more", ids.len() - NAMED) } else { String::new() }
                ));
            }
            if let Some(why) = &adm.reason {
                warnings.push(format!(
                    "control.initial: no equilibrium within the joints' strength ({why}); the run starts from the linear elastic equilibrium (every LP bonded), and the LPs beyond their strength slip or open at step 1"
                ));
            }
            built.start = Some(Start {
                quat: built.model.blocks.quat[..nf].to_vec(),
                displacement: eq.displacement.clone(),
                rotation: eq.rotation.clone(),
                report: InitialReport {
                    method: if eq.unknowns == 0 {
                        "none".into()
                    } else {
                        eq.method.as_str().into()
                    },
                    residual: eq.residual,
                    seconds: eq.seconds,
                    max_displacement: eq.max_displacement,
                    unknowns: eq.unknowns,
                    iterations: eq.iterations,
                    corrections: eq.corrections,
                    imbalance: eq.imbalance,
                    elastic_energy: eq.elastic_energy,
                    unsupported,
                    admissible: adm.admissible,
                    open_lps: adm.open,
                    slipping_lps: adm.slipping,
                    rounds: adm.rounds,
                    sliding_blocks: named(built, &adm.sliding),
                    error: None,
                },
            });
            return warnings;
        }
        Err(e) => e,
    };
    // Restore the given state: a failure may come after the model was moved.
    (
        built.model.blocks,
        built.model.lps.shear,
        built.model.lps.cohesion,
        built.model.lps.tension,
    ) = saved;
    warnings.push(format!(
        "control.initial: no static equilibrium ({err}); the run starts at rest from the given geometry"
    ));
    built.start = Some(Start {
        quat: built.model.blocks.quat[..nf].to_vec(),
        displacement: vec![[0.0; 3]; nf],
        rotation: vec![[0.0; 3]; nf],
        report: InitialReport {
            method: "none".into(),
            residual: 0.0,
            seconds: 0.0,
            max_displacement: 0.0,
            unknowns: 0,
            iterations: 0,
            corrections: 0,
            imbalance: 0.0,
            elastic_energy: 0.0,
            unsupported: Vec::new(),
            admissible: false,
            open_lps: 0,
            slipping_lps: 0,
            rounds: 0,
            sliding_blocks: Vec::new(),
            error: Some(err.to_string()),
        },
    });
    warnings
}

/// Ids of the free blocks at model indices `idx`.
fn named(built: &Built, idx: &[usize]) -> Vec<String> {
    idx.iter()
        .map(|&i| built.ids[built.scene_of(i)].clone())
        .collect()
}

fn unsupported_warning(ids: &[String], n: usize) -> String {
    let shown: Vec<String> = ids.iter().take(NAMED).map(|s| format!("\"{s}\"")).collect();
    let more = if n > NAMED {
        format!(" and {} more", n - NAMED)
    } else {
        String::new()
    };
    format!(
        "control.initial: {n} free block(s) with no chain of contacts to a fixed block have no static equilibrium and start as given: {}{more}",
        shown.join(", ")
    )
}

impl Start {
    /// Rotation of free block `i` (model order) from its start orientation, given its
    /// current orientation `q`, rad.
    pub fn rotation_from_start(&self, i: usize, q: [f64; 4]) -> [f64; 3] {
        q_to_rotation_vector(qmul(q, q_conj(self.quat[i])))
    }
}
