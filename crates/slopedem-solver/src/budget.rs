//! Resource budgets of a scene, estimated from the document alone (before any polyhedron is
//! built or any contact searched), so the service can refuse a scene that would exhaust the
//! machine before accepting it, and `slopedem run` can warn about one (issue 19, items 5 and 7).
//!
//! One estimator, [`estimate`], and one judgement, [`Limits::check`], shared by the service
//! (which rejects, 422 naming the JSON path that drives the estimate) and the CLI (which
//! warns). [`parse_scene_within`] is [`crate::scene::parse_scene`] with the cheap size limits
//! checked *before* validation builds the polyhedra (whose checks cost O(V·F) per block) and
//! the budget checked after it.
//!
//! What is estimated, and how:
//! - **blocks**: the explicit block count; for the slope form an upper bound on the cells of
//!   the cut (profile intervals × Π over joint sets of (planes crossing the domain + 1) ×
//!   2^single planes), capped at `slope.max_blocks` (generation refuses beyond it).
//! - **vertices**: 8 per box, the listed vertices of each polyhedron; 8 per generated block.
//! - **contacts**: half the faces of all blocks (each face against one other face), at least
//!   the number of `contacts.pairs`. This is an estimate, not a bound: a block whose face
//!   carries many smaller neighbours has more contacts than faces.
//! - **lumped points**: contacts × corners of a contact polygon (the scene's mean face corner
//!   count; 6 for generated blocks) × 4^`contacts.lp_refine` for `triangle_centroid`.
//! - **energy records of one run** (a dynamic run, or one factor-of-safety trial):
//!   ceil(min(max_steps, duration/dt) / record_every) + 2 (the first and last step are always
//!   recorded). The automatic time step is known only after set-up (it needs the contact
//!   stiffness), so without `control.dt` the bound is max_steps / record_every. A factor-of-safety
//!   search stores at most `fos.max_trials` + 1 such runs.
//! - **deformable blocks**: [`DEFORMABLE_BLOCK_BYTES`] more each (their 25 bodies and LP
//!   contacts).
//! - **memory**: per block, vertex, contact, LP and record held in memory, the constants below
//!   (measured on the 100³ grid and issue 19's runs, rounded up); plus, for a run started from
//!   equilibrium (`control.initial`), the model state the start copies and its solve: the
//!   Cholesky factor (at most 128 MiB, then PCG) or PCG's vectors, whichever is larger.

use crate::contact::LpRule;
use crate::scene::{Analysis, Scene, SceneError};

/// Bytes per block through set-up and run: the model's 421 plus the polyhedron, its id and the
/// scene's block spec while set-up holds them (measured 1.8 GB peak for the 100³ grid in all).
pub const BLOCK_BYTES: u64 = 1_000;
/// Bytes per deformable block beyond a rigid one (contract 1.1 §7), from its layout: 24 more
/// bodies of about 1,100 bytes each (the model's block state, mass-damping matrices and
/// internal force), its 25-point system and stiffness bounds (about 1,600), and its three
/// faces' share of LP contacts, four contacts of four lanes per face instead of one
/// (3 × 4 × (CONTACT_BYTES + 4·LP_BYTES) ≈ 7,900), rounded up; measured 29.6 KB a block
/// (`slopedem run` of 30 × 30 × 2 cubes on a base for 20 steps: peak RSS 66.6 MB deformable,
/// 13.3 MB rigid).
pub const DEFORMABLE_BLOCK_BYTES: u64 = 40_000;
/// Bytes per listed polyhedron vertex beyond a box's (the spec, the solid and its faces).
pub const VERTEX_BYTES: u64 = 100;
/// Bytes per contact: the model's 185 plus the contact face found at set-up.
pub const CONTACT_BYTES: u64 = 400;
/// Bytes per lumped point: the model's 56 plus its set-up geometry (issue 19: 14³ with
/// `lp_refine` 5, 31 M LPs, took 1.65 GB).
pub const LP_BYTES: u64 = 64;
/// Bytes per energy record held in memory by `slopedem run`: its result holds one run's
/// series, and a factor-of-safety round's trials' records wait to be replayed in trial order.
/// The service streams every run's and trial's records to its store and holds none of them
/// (issue 19, item 1: it held the whole document, 2 KB a record, and peaked at 7.9 GB for 4 M).
pub const RECORD_BYTES: u64 = 48;
/// Bytes per block of the state the equilibrium start copies (the model's block state, 421
/// bytes, kept to restore it if the solve fails, and the linear system's own per-block data).
pub const EQ_STATE_BLOCK_BYTES: u64 = 2 * 421;
/// Bytes per lumped point of the same copies (its shear, cohesion and tension state).
pub const EQ_STATE_LP_BYTES: u64 = 2 * 32;
/// Bytes per block of the PCG path of the equilibrium solve: eight vectors of the six
/// unknowns (x, r, z, q, p, the load, the scratch of the matrix-free product) and the
/// block-Jacobi preconditioner's inverted 6×6 block.
pub const EQ_PCG_BLOCK_BYTES: u64 = 8 * 6 * 8 + 36 * 8;
/// Bytes of the Cholesky path at most: the factor, capped at
/// [`crate::dynamics::equilibrium::EquilibriumOptions::max_factor_bytes`] (128 MiB) before
/// the solver falls back to PCG, and as much again for the assembled matrix and faer's
/// symbolic analysis and workspace.
pub const EQ_FACTOR_BYTES: u64 = 2 * (128 << 20);
/// Corners assumed per contact polygon of a generated (slope-form) block.
const GENERATED_FACE_CORNERS: f64 = 6.0;
/// Faces assumed per generated block.
const GENERATED_BLOCK_FACES: u64 = 6;

/// The limits a scene is judged against. [`Limits::default`] gives `slopedem serve`'s
/// defaults (for a 2-core, 24 GiB machine).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Estimated memory of one job, bytes (`--max-job-memory-mb`, default 8 GiB).
    pub max_job_memory_bytes: u64,
    /// Energy records of one run or one factor-of-safety trial (`--max-job-records`, default
    /// 2,000,000: the default `max_steps` with the default `record_every` needs 1,000,002).
    pub max_job_records: u64,
    /// Block-history records of one job, every run of a search together
    /// (`--max-job-history-records`, default 20,000,000: about 3 GB on disk).
    pub max_job_history_records: u64,
    /// Vertices of one polyhedron block (`--max-block-vertices`, default 1024); its faces may
    /// number at most twice that and list at most six times that many vertex indices in all
    /// (a closed polyhedron lists each edge twice, and has at most 3V - 6 edges).
    pub max_block_vertices: u64,
    /// Vertices of all blocks, 8 per box (`--max-vertices`, default 16,000,000: twice the
    /// 100³ grid of boxes).
    pub max_vertices: u64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_job_memory_bytes: 8192 << 20,
            max_job_records: 2_000_000,
            max_job_history_records: 20_000_000,
            max_block_vertices: 1024,
            max_vertices: 16_000_000,
        }
    }
}

/// What a scene is estimated to need ([`estimate`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Estimate {
    /// Blocks (explicit, or an upper bound of the slope form's cut).
    pub blocks: u64,
    /// Vertices of all blocks (8 per box).
    pub vertices: u64,
    /// Contact faces (an estimate, see the module doc).
    pub contacts: u64,
    /// Lumped points.
    pub lps: u64,
    /// Energy records of one run (or one trial).
    pub records_per_run: u64,
    /// Runs whose records are stored: 1, or `fos.max_trials` + 1.
    pub runs: u64,
    /// Whether `records_per_run` used `control.dt` (else `max_steps` alone bounds it).
    pub dt_known: bool,
    /// Block-history records of one run (`control.history`; 0 without one): the recorded
    /// blocks (all of them for `"free"`) × (ceil(steps / every) + 2).
    pub history_per_run: u64,
    /// Memory of the job, bytes.
    pub memory_bytes: u64,
    /// The memory of the lumped points alone, bytes.
    pub lp_bytes: u64,
    /// The memory of the records alone, bytes.
    pub record_bytes: u64,
    /// The memory of the equilibrium start alone (0 for a start at rest), bytes.
    pub equilibrium_bytes: u64,
}

impl Estimate {
    /// Energy records stored for the whole job (every trial of a search).
    pub fn stored_records(&self) -> u64 {
        self.records_per_run.saturating_mul(self.runs)
    }

    /// Block-history records stored for the whole job (every trial of a search).
    pub fn stored_history(&self) -> u64 {
        self.history_per_run.saturating_mul(self.runs)
    }
}

/// Estimates what `scene` needs, from the document alone (cheap: no polyhedron is built). The
/// scene should have passed deserialisation; values validation rejects give a meaningless but
/// finite estimate.
pub fn estimate(scene: &Scene) -> Estimate {
    let c = &scene.control;
    let mut deformable = 0u64;
    let (blocks, vertices, faces, face_corners, polyhedron_vertices) =
        match (&scene.blocks, &scene.slope) {
            (Some(blocks), _) => {
                let mut vertices = 0u64;
                let mut poly_vertices = 0u64;
                let mut faces = 0u64;
                let mut corners = 0u64;
                deformable = blocks.iter().filter(|b| b.deformable.is_some()).count() as u64;
                for b in blocks {
                    match &b.polyhedron {
                        Some(p) if b.box_.is_none() => {
                            vertices += p.vertices.len() as u64;
                            poly_vertices += p.vertices.len() as u64;
                            faces += p.faces.len() as u64;
                            corners += p.faces.iter().map(|f| f.len() as u64).sum::<u64>();
                        }
                        _ => {
                            vertices += 8;
                            faces += 6;
                            corners += 24;
                        }
                    }
                }
                let mean = if faces > 0 {
                    corners as f64 / faces as f64
                } else {
                    4.0
                };
                (blocks.len() as u64, vertices, faces, mean, poly_vertices)
            }
            (None, Some(_)) => {
                let n = slope_blocks_bound(scene);
                (
                    n,
                    n.saturating_mul(8),
                    n.saturating_mul(GENERATED_BLOCK_FACES),
                    GENERATED_FACE_CORNERS,
                    0,
                )
            }
            (None, None) => (0, 0, 0, 4.0, 0),
        };
    let contacts = (faces / 2).max(scene.contacts.pairs.len() as u64);
    let per_contact = match scene.contacts.lp_rule {
        LpRule::TriangleCentroid => {
            face_corners * 4f64.powi(scene.contacts.lp_refine.min(16) as i32)
        }
        LpRule::CornerMidpoint => face_corners,
    };
    let lps = saturating_f64(contacts as f64 * per_contact);
    let record_every = c.record_every.max(1);
    let steps = match c.dt {
        Some(dt) if dt > 0.0 && dt.is_finite() && c.duration.is_finite() => {
            let n = (c.duration / dt).ceil();
            c.max_steps.min(saturating_f64(n))
        }
        _ => c.max_steps,
    };
    let records_per_run = steps.div_ceil(record_every).saturating_add(2);
    let history_per_run = c.history.as_ref().map_or(0, |h| {
        let listed = match &h.blocks {
            crate::scene::HistoryBlocks::List(ids) => ids.len() as u64,
            _ => blocks,
        };
        let every = h.interval(c.record_every).max(1);
        listed.saturating_mul(steps.div_ceil(every).saturating_add(2))
    });
    let runs = match c.analysis {
        Analysis::Dynamic => 1,
        Analysis::Fos => u64::from(c.fos.unwrap_or_default().max_trials).saturating_add(1),
    };
    let lp_bytes = lps.saturating_mul(LP_BYTES);
    // One run's records (the CLI's result), or a search round's trials' until replayed.
    let held_runs = match c.analysis {
        Analysis::Dynamic => 1,
        Analysis::Fos => crate::analysis::fos::FOS_ROUND_WIDTH as u64,
    };
    let record_bytes = records_per_run
        .saturating_mul(RECORD_BYTES)
        .saturating_mul(held_runs);
    let equilibrium_bytes = equilibrium_bytes(scene, blocks, lps);
    let memory_bytes = blocks
        .saturating_mul(BLOCK_BYTES)
        .saturating_add(polyhedron_vertices.saturating_mul(VERTEX_BYTES))
        .saturating_add(contacts.saturating_mul(CONTACT_BYTES))
        .saturating_add(lp_bytes)
        .saturating_add(record_bytes)
        .saturating_add(equilibrium_bytes)
        .saturating_add(deformable.saturating_mul(DEFORMABLE_BLOCK_BYTES));
    Estimate {
        blocks,
        vertices,
        contacts,
        lps,
        records_per_run,
        runs,
        dt_known: c.dt.is_some(),
        history_per_run,
        memory_bytes,
        lp_bytes,
        record_bytes,
        equilibrium_bytes,
    }
}

/// The equilibrium start's memory on top of the model (`control.initial`): the model state
/// it copies, and the larger of its two solvers' needs (the Cholesky factor is used only
/// under its cap; beyond it, PCG), since which one runs is known only once the block graph is.
fn equilibrium_bytes(scene: &Scene, blocks: u64, lps: u64) -> u64 {
    if scene.initial() != crate::scene::Initial::Equilibrium {
        return 0;
    }
    let state = blocks
        .saturating_mul(EQ_STATE_BLOCK_BYTES)
        .saturating_add(lps.saturating_mul(EQ_STATE_LP_BYTES));
    let solve = EQ_FACTOR_BYTES.max(blocks.saturating_mul(EQ_PCG_BLOCK_BYTES));
    state.saturating_add(solve)
}

fn saturating_f64(x: f64) -> u64 {
    if x.is_nan() || x <= 0.0 {
        0
    } else if x >= u64::MAX as f64 {
        u64::MAX
    } else {
        x as u64
    }
}

/// An upper bound on the blocks the slope form cuts, capped at `slope.max_blocks`.
fn slope_blocks_bound(scene: &Scene) -> u64 {
    let Some(s) = &scene.slope else { return 0 };
    let cap = s.max_blocks.unwrap_or(crate::slope::DEFAULT_MAX_BLOCKS) as u64;
    let d: f64 = (0..3)
        .map(|k| (s.domain.max[k] - s.domain.min[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    // Profile intervals (convex pieces) at most one per surface segment.
    let mut bound = s.surface.len().saturating_sub(1).max(1) as f64;
    for js in &s.joint_sets {
        // Planes `spacing` apart crossing an extent of at most the domain's diagonal.
        let planes = (d / js.spacing).floor() + 2.0;
        bound *= planes + 1.0;
        if !bound.is_finite() || bound >= cap as f64 {
            return cap;
        }
    }
    for _ in &s.planes {
        bound *= 2.0;
        if bound >= cap as f64 {
            return cap;
        }
    }
    saturating_f64(bound.ceil()).min(cap)
}

fn mib(bytes: u64) -> String {
    format!("{:.0} MiB", bytes as f64 / (1u64 << 20) as f64)
}

impl Limits {
    /// The cheap size limits, checked before validation builds any polyhedron: the vertices
    /// (and faces) of each polyhedron block and the vertices of all blocks.
    pub fn check_sizes(&self, scene: &Scene) -> Result<(), SceneError> {
        let mut total = 0u64;
        for (i, b) in scene.blocks.iter().flatten().enumerate() {
            match &b.polyhedron {
                Some(p) => {
                    let v = p.vertices.len() as u64;
                    if v > self.max_block_vertices {
                        return Err(SceneError::invalid(
                            format!("blocks[{i}].polyhedron.vertices"),
                            format!(
                                "{v} vertices; a block may have at most {} (--max-block-vertices)",
                                self.max_block_vertices
                            ),
                        ));
                    }
                    let f = p.faces.len() as u64;
                    if f > 2 * self.max_block_vertices {
                        return Err(SceneError::invalid(
                            format!("blocks[{i}].polyhedron.faces"),
                            format!(
                                "{f} faces; a block may have at most {} (twice --max-block-vertices)",
                                2 * self.max_block_vertices
                            ),
                        ));
                    }
                    // A closed polyhedron lists each of its E <= 3V - 6 edges twice.
                    let corners: u64 = p.faces.iter().map(|f| f.len() as u64).sum();
                    if corners > 6 * self.max_block_vertices {
                        return Err(SceneError::invalid(
                            format!("blocks[{i}].polyhedron.faces"),
                            format!(
                                "the faces list {corners} vertex indices in all; a block may list at most {} (six times --max-block-vertices)",
                                6 * self.max_block_vertices
                            ),
                        ));
                    }
                    total += v;
                }
                None => total += 8,
            }
        }
        if total > self.max_vertices {
            return Err(SceneError::invalid(
                "blocks",
                format!(
                    "the blocks have {total} vertices in all (8 per box); at most {} are accepted (--max-vertices)",
                    self.max_vertices
                ),
            ));
        }
        Ok(())
    }

    /// Every limit the estimate is over, each as (JSON path that drives it, message), the
    /// first most specific: records, then lumped points, then blocks. Empty when within budget.
    pub fn over(&self, scene: &Scene, e: &Estimate) -> Vec<(String, String)> {
        let mut out = Vec::new();
        if e.records_per_run > self.max_job_records {
            let bound = if e.dt_known {
                "min(control.max_steps, control.duration / control.dt)"
            } else {
                "control.max_steps (the automatic time step is known only after set-up)"
            };
            out.push((
                "control.record_every".to_string(),
                format!(
                    "a run would store up to {} energy records ({bound} / record_every {}, plus the first and last step); \
                     at most {} are accepted (--max-job-records): raise control.record_every or lower control.max_steps",
                    e.records_per_run, scene.control.record_every, self.max_job_records
                ),
            ));
        }
        // With the automatic time step the step count is known only after set-up, where the
        // run checks the same limit (RunOptions::max_history_records) before its first step.
        if e.dt_known && e.stored_history() > self.max_job_history_records {
            out.push((
                "control.history".to_string(),
                format!(
                    "would store up to {} block-history records (blocks × (min(control.max_steps, control.duration / control.dt) / every + 2){}); \
                     at most {} are accepted (--max-job-history-records): record fewer blocks or raise control.history.every",
                    e.stored_history(),
                    if e.runs > 1 { format!(" × {} runs of the search", e.runs) } else { String::new() },
                    self.max_job_history_records
                ),
            ));
        }
        if e.memory_bytes > self.max_job_memory_bytes {
            // The path of the largest part of the estimate.
            let blocks_bytes = e.memory_bytes - e.lp_bytes - e.record_bytes - e.equilibrium_bytes;
            let largest = blocks_bytes.max(e.lp_bytes).max(e.record_bytes);
            let (path, what) = if e.equilibrium_bytes > largest {
                (
                    "control.initial",
                    format!(
                        "the equilibrium start's solve and its copy of the model state ({} of it; \"at_rest\" needs none)",
                        mib(e.equilibrium_bytes)
                    ),
                )
            } else if e.lp_bytes >= blocks_bytes && e.lp_bytes >= e.record_bytes {
                (
                    "contacts.lp_refine",
                    format!(
                        "{} lumped points on about {} contacts ({} of it) with lp_refine {}",
                        e.lps,
                        e.contacts,
                        mib(e.lp_bytes),
                        scene.contacts.lp_refine
                    ),
                )
            } else if e.record_bytes >= blocks_bytes {
                (
                    "control.record_every",
                    format!(
                        "{} energy records per run ({} of it)",
                        e.records_per_run,
                        mib(e.record_bytes)
                    ),
                )
            } else if scene.slope.is_some() {
                (
                    "slope.max_blocks",
                    format!(
                        "up to {} blocks and {} contacts ({} of it)",
                        e.blocks,
                        e.contacts,
                        mib(blocks_bytes)
                    ),
                )
            } else {
                (
                    "blocks",
                    format!(
                        "{} blocks and about {} contacts ({} of it)",
                        e.blocks,
                        e.contacts,
                        mib(blocks_bytes)
                    ),
                )
            };
            out.push((
                path.to_string(),
                format!(
                    "the job would need about {} of memory, mostly for {what}; at most {} are accepted (--max-job-memory-mb)",
                    mib(e.memory_bytes),
                    mib(self.max_job_memory_bytes)
                ),
            ));
        }
        out
    }

    /// Estimates `scene` and rejects it when over a limit, naming the JSON path that drives it.
    pub fn check(&self, scene: &Scene) -> Result<Estimate, SceneError> {
        let e = estimate(scene);
        match self.over(scene, &e).into_iter().next() {
            Some((path, message)) => Err(SceneError::invalid(path, message)),
            None => Ok(e),
        }
    }
}

/// [`crate::scene::parse_scene`] within `limits`: the size limits are checked before
/// validation (so an oversized polyhedron is refused before its O(V·F) checks run), the budget
/// after it. The error names the JSON path, as every scene error does.
pub fn parse_scene_within(json: &str, limits: &Limits) -> Result<Scene, SceneError> {
    use crate::scene::SceneErrorKind;
    let de = &mut serde_json::Deserializer::from_str(json);
    let scene: Scene =
        serde_path_to_error::deserialize(&mut *de).map_err(SceneError::from_serde)?;
    de.end().map_err(|e| SceneError {
        kind: SceneErrorKind::MalformedJson,
        path: String::new(),
        message: format!("trailing characters after the JSON document: {e}"),
    })?;
    limits.check_sizes(&scene)?;
    crate::scene::validate_scene(&scene)?;
    limits.check(&scene)?;
    Ok(scene)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(text: &str) -> Scene {
        crate::scene::parse_scene(text).expect("example parses")
    }

    #[test]
    fn a_deformable_block_counts_its_points_and_contacts() {
        let text = include_str!("../../../examples/stack-of-five.json");
        let rigid = scene(text);
        let mut v: serde_json::Value = serde_json::from_str(text).expect("example");
        let free = v["blocks"]
            .as_array_mut()
            .expect("blocks")
            .iter_mut()
            .filter(|b| b["fixed"] != serde_json::json!(true))
            .map(|b| b["deformable"] = serde_json::json!({"young": 1e9, "poisson": 0.2}))
            .count() as u64;
        let deformable = scene(&v.to_string());
        let (a, b) = (estimate(&rigid), estimate(&deformable));
        assert_eq!(
            b.memory_bytes - a.memory_bytes,
            free * DEFORMABLE_BLOCK_BYTES
        );
    }

    #[test]
    fn every_example_is_within_the_default_budget() {
        for text in [
            include_str!("../../../examples/sliding-block.json"),
            include_str!("../../../examples/stack-of-five.json"),
            include_str!("../../../examples/toppling-column.json"),
            include_str!("../../../examples/stuck-block.json"),
            include_str!("../../../examples/wedge-slope.json"),
            include_str!("../../../examples/planar-slope.json"),
            include_str!("../../../examples/open-pit.json"),
            include_str!("../../../examples/toppling-slope.json"),
        ] {
            let s = scene(text);
            let limits = Limits::default();
            assert_eq!(limits.over(&s, &estimate(&s)), Vec::new(), "{}", s.label);
            parse_scene_within(text, &limits).expect("within budget");
        }
    }

    #[test]
    fn records_follow_max_steps_or_the_fixed_dt() {
        let mut s = scene(include_str!("../../../examples/sliding-block.json"));
        s.control.max_steps = 1000;
        s.control.record_every = 10;
        s.control.dt = None;
        assert_eq!(estimate(&s).records_per_run, 102);
        s.control.dt = Some(s.control.duration / 95.0);
        assert_eq!(estimate(&s).records_per_run, 12);
        s.control.record_every = 1;
        s.control.max_steps = 10_000_000;
        s.control.dt = None;
        let over = Limits::default().over(&s, &estimate(&s));
        assert_eq!(over[0].0, "control.record_every", "{over:?}");
    }

    #[test]
    fn the_equilibrium_start_counts_its_solve_and_state() {
        let mut s = scene(include_str!("../../../examples/sliding-block.json"));
        s.control.initial = Some(crate::scene::Initial::AtRest);
        let rest = estimate(&s);
        assert_eq!(rest.equilibrium_bytes, 0);
        s.control.initial = Some(crate::scene::Initial::Equilibrium);
        let eq = estimate(&s);
        // Two blocks: the factor's cap dominates.
        assert!(eq.equilibrium_bytes >= EQ_FACTOR_BYTES, "{eq:?}");
        assert_eq!(eq.memory_bytes, rest.memory_bytes + eq.equilibrium_bytes);
        // Over a 200 MiB budget only because of the start: control.initial is named.
        let limits = Limits {
            max_job_memory_bytes: 200 << 20,
            ..Limits::default()
        };
        assert_eq!(limits.over(&s, &rest), Vec::new());
        let over = limits.over(&s, &eq);
        assert_eq!(over.len(), 1, "{over:?}");
        assert_eq!(over[0].0, "control.initial", "{over:?}");
        // A million blocks from equilibrium: PCG's vectors and the copied state per block.
        let proto = s.blocks.as_ref().unwrap()[1].clone();
        let mut blocks = vec![s.blocks.as_ref().unwrap()[0].clone()];
        for i in 0..1_000_000 {
            let mut b = proto.clone();
            b.id = format!("g{i}");
            blocks.push(b);
        }
        s.blocks = Some(blocks);
        let e = estimate(&s);
        assert!(e.equilibrium_bytes >= 1_000_001 * (EQ_STATE_BLOCK_BYTES + EQ_PCG_BLOCK_BYTES));
    }

    #[test]
    fn lp_refine_drives_the_memory_of_a_grid() {
        // A 30 x 30 x 30 grid of unit boxes: about 20 GB of lumped points at lp_refine 5.
        let mut s = scene(include_str!("../../../examples/sliding-block.json"));
        let proto = s.blocks.as_ref().unwrap()[1].clone();
        let mut blocks = Vec::new();
        for i in 0..27_000 {
            let mut b = proto.clone();
            b.id = format!("g{i}");
            blocks.push(b);
        }
        s.blocks = Some(blocks);
        s.contacts.lp_refine = 5;
        let e = estimate(&s);
        assert_eq!(e.contacts, 81_000);
        assert_eq!(e.lps, 81_000 * 4 * 1024);
        let over = Limits::default().over(&s, &e);
        assert_eq!(over.len(), 1, "{over:?}");
        assert_eq!(over[0].0, "contacts.lp_refine");
        s.contacts.lp_refine = 0;
        assert!(Limits::default().check(&s).is_ok());
    }
}
