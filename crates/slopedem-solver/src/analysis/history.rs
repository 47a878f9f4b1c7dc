//! Block histories (contract 1.1 §4, `control.history`): which blocks a run records, at which
//! steps, and each block's state there, measured exactly as the result's `blocks` are (one
//! `pose` serves both), so the last record of a block equals its final state.

use super::{Observer, RunError};
use crate::dynamics::{v3, Built, Simulation};
use crate::result::HistoryRecord;
use crate::scene::{Analysis, HistoryBlocks, Scene, SceneError};

/// One step of a run's history, handed to [`Observer::on_history`].
#[derive(Debug, Clone, Copy)]
pub struct HistoryFrame<'a> {
    /// Strength-reduction trial (0 for a dynamic run and the equilibrium stage).
    pub trial: u32,
    /// Scene indices of the recorded blocks, in scene order.
    pub blocks: &'a [usize],
    /// Their ids.
    pub ids: &'a [String],
    /// Whether each is a fixed block.
    pub fixed: &'a [bool],
    /// One record per recorded block, all at the same step.
    pub records: &'a [HistoryRecord],
}

/// What a run records, resolved against its blocks.
#[derive(Debug, Clone)]
pub(crate) struct HistoryPlan {
    /// Steps between records (the first and last step are always recorded).
    pub every: u64,
    /// Scene indices, in scene order.
    pub blocks: Vec<usize>,
    /// Their ids.
    pub ids: Vec<String>,
    /// Whether each is fixed.
    pub fixed: Vec<bool>,
}

impl HistoryPlan {
    /// The plan of `scene`'s `control.history` over the blocks of `built` (None when the scene
    /// asks for none). An id that names no block is an error at its JSON path.
    pub fn of(scene: &Scene, built: &Built) -> Result<Option<HistoryPlan>, SceneError> {
        let Some(h) = &scene.control.history else {
            return Ok(None);
        };
        let blocks: Vec<usize> = match &h.blocks {
            HistoryBlocks::All => (0..built.ids.len()).collect(),
            HistoryBlocks::Free => (0..built.ids.len()).filter(|&s| !built.fixed[s]).collect(),
            HistoryBlocks::List(ids) => {
                crate::scene::check_history_ids(ids, &built.ids)?;
                let index: std::collections::HashMap<&str, usize> = built
                    .ids
                    .iter()
                    .enumerate()
                    .map(|(s, id)| (id.as_str(), s))
                    .collect();
                let mut b: Vec<usize> = ids.iter().map(|id| index[id.as_str()]).collect();
                b.sort_unstable();
                b
            }
        };
        Ok(Some(HistoryPlan {
            every: h.interval(scene.control.record_every),
            ids: blocks.iter().map(|&s| built.ids[s].clone()).collect(),
            fixed: blocks.iter().map(|&s| built.fixed[s]).collect(),
            blocks,
        }))
    }

    /// Whether step `n` is a record step (besides the last, which always is).
    pub fn due(&self, n: u64) -> bool {
        n.is_multiple_of(self.every)
    }

    /// Records of one run of at most `n_steps` steps: ceil(n/every) + 2 per block.
    pub fn records_per_run(&self, n_steps: u64) -> u64 {
        (self.blocks.len() as u64).saturating_mul(n_steps.div_ceil(self.every) + 2)
    }

    /// Every recorded block's state at the simulation's current step, into `out`.
    pub fn sample(&self, sim: &Simulation, out: &mut Vec<HistoryRecord>) {
        out.clear();
        let built = sim.built();
        let (step, time) = (sim.step(), sim.time());
        out.extend(self.blocks.iter().map(|&s| {
            let p = pose(built, s, Velocities::AtLookedStep { first: step == 0 });
            // A diverged state is recorded as zeros (the result warns about the block).
            let finite = |x: [f64; 3]| {
                if x.iter().all(|c| c.is_finite()) {
                    x
                } else {
                    [0.0; 3]
                }
            };
            HistoryRecord {
                step,
                time,
                displacement: finite(p.displacement),
                rotation: finite(p.rotation),
                velocity: finite(p.velocity),
                angular_velocity: finite(p.angular_velocity),
            }
        }));
    }
}

/// Refuses, before the first step, a history larger than `limit` records
/// ([`super::RunOptions::max_history_records`]): the recorded blocks × (ceil(steps/every) + 2)
/// for one run of `n_steps`, times `fos.max_trials` + 1 runs for a factor-of-safety search.
pub(crate) fn check_budget(
    scene: &Scene,
    plan: &HistoryPlan,
    n_steps: u64,
    limit: Option<u64>,
) -> Result<(), RunError> {
    let Some(limit) = limit else { return Ok(()) };
    let runs = match scene.control.analysis {
        Analysis::Dynamic => 1,
        Analysis::Fos => u64::from(scene.control.fos.unwrap_or_default().max_trials) + 1,
    };
    let records = plan.records_per_run(n_steps).saturating_mul(runs);
    if records <= limit {
        return Ok(());
    }
    Err(RunError::Scene(SceneError::invalid(
        "control.history",
        format!(
            "would store up to {records} records ({} blocks × (ceil({n_steps} steps / every {}) + 2){}), over the limit of {limit}; record fewer blocks or raise control.history.every",
            plan.blocks.len(),
            plan.every,
            if runs > 1 { format!(" × {runs} runs of the search") } else { String::new() },
        ),
    )))
}

/// A block's state as the result reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Pose {
    /// Centroid displacement from the start, m.
    pub displacement: [f64; 3],
    /// Rotation vector from the start orientation, rad.
    pub rotation: [f64; 3],
    /// Centroid velocity, m/s.
    pub velocity: [f64; 3],
    /// Angular velocity, rad/s.
    pub angular_velocity: [f64; 3],
}

/// Which velocities the block state holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Velocities {
    /// The run has ended: they were synchronised to the last step.
    Synchronised,
    /// A looked step, before its drift: the half steps either side, v_n = (v⁻ + v⁺)/2 (the
    /// same sum the end of a run makes); at the first step, the start velocity v⁻.
    AtLookedStep {
        /// Step 0.
        first: bool,
    },
}

/// The state of scene block `s` (zeros for a fixed block), as computed: callers decide what
/// a non-finite value becomes.
pub(crate) fn pose(built: &Built, s: usize, v: Velocities) -> Pose {
    let zero = Pose {
        displacement: [0.0; 3],
        rotation: [0.0; 3],
        velocity: [0.0; 3],
        angular_velocity: [0.0; 3],
    };
    if built.fixed[s] {
        return zero;
    }
    let b = &built.model.blocks;
    let mi = built.model_index[s];
    if let Some(blk) = built.model.deformable.of_scene(s) {
        // Its centroid point, and the best-fit rotation and spin of its 25 points.
        let vel = |i: usize| match v {
            Velocities::Synchronised => b.vel[i],
            Velocities::AtLookedStep { first: true } => b.vel_prev[i],
            Velocities::AtLookedStep { first: false } => {
                v3::scale(v3::add(b.vel[i], b.vel_prev[i]), 0.5)
            }
        };
        return Pose {
            displacement: v3::sub(b.pos[mi], b.pos0[mi]),
            rotation: blk.rotation(),
            velocity: vel(mi),
            angular_velocity: blk.spin(b, vel),
        };
    }
    let rotation = match &built.start {
        Some(start) => start.rotation_from_start(mi, b.quat[mi]),
        None => v3::q_to_rotation_vector(v3::qmul(b.quat[mi], v3::q_conj(b.quat0[mi]))),
    };
    let (velocity, angular_velocity) = match v {
        Velocities::Synchronised => (b.vel[mi], b.omega[mi]),
        Velocities::AtLookedStep { first: true } => {
            (b.vel_prev[mi], omega_of(built, mi, b.ang_mom_prev[mi]))
        }
        Velocities::AtLookedStep { first: false } => {
            let l = v3::scale(v3::add(b.ang_mom[mi], b.ang_mom_prev[mi]), 0.5);
            (
                v3::scale(v3::add(b.vel[mi], b.vel_prev[mi]), 0.5),
                omega_of(built, mi, l),
            )
        }
    };
    Pose {
        displacement: v3::sub(b.pos[mi], b.pos0[mi]),
        rotation,
        velocity,
        angular_velocity,
    }
}

/// ω of model block `mi` with angular momentum `l` (world frame), as the integrator computes
/// it; the stored ω when the run keeps orientations fixed.
fn omega_of(built: &Built, mi: usize, l: [f64; 3]) -> [f64; 3] {
    let b = &built.model.blocks;
    if !built.plan.rotation {
        return b.omega[mi];
    }
    crate::dynamics::world_omega(&v3::q_to_mat(b.quat[mi]), b.inv_inertia[mi], l)
}

/// The history of one run as it goes: the plan, the frame being sampled, and (unless the run
/// streams) every record kept per block for the result.
pub(crate) struct HistoryRecorder {
    plan: HistoryPlan,
    frame: Vec<HistoryRecord>,
    kept: Option<Vec<Vec<HistoryRecord>>>,
    last_step: Option<u64>,
}

impl HistoryRecorder {
    /// A recorder for `plan`; `keep` keeps the records for the result.
    pub fn new(plan: HistoryPlan, keep: bool) -> Self {
        let n = plan.blocks.len();
        HistoryRecorder {
            frame: Vec::with_capacity(n),
            kept: keep.then(|| vec![Vec::new(); n]),
            plan,
            last_step: None,
        }
    }

    /// Whether step `n` must be looked at for the history.
    pub fn due(&self, n: u64) -> bool {
        self.plan.due(n)
    }

    /// Records the simulation's current step (once per step), and tells the observer.
    pub fn record(&mut self, sim: &Simulation, trial: u32, observer: &mut dyn Observer) {
        if self.last_step == Some(sim.step()) {
            return;
        }
        self.last_step = Some(sim.step());
        self.plan.sample(sim, &mut self.frame);
        observer.on_history(&HistoryFrame {
            trial,
            blocks: &self.plan.blocks,
            ids: &self.plan.ids,
            fixed: &self.plan.fixed,
            records: &self.frame,
        });
        if let Some(kept) = &mut self.kept {
            for (k, r) in kept.iter_mut().zip(&self.frame) {
                k.push(*r);
            }
        }
    }

    /// The kept records by block id (empty when streaming).
    pub fn into_histories(self) -> std::collections::BTreeMap<String, Vec<HistoryRecord>> {
        match self.kept {
            Some(kept) => self.plan.ids.into_iter().zip(kept).collect(),
            None => Default::default(),
        }
    }
}
