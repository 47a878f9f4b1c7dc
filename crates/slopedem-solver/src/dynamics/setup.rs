//! Set-up: from an [`Assembly`] (the blocks and their contact faces, found once) to the
//! [`Model`] the step loop runs on. Mass properties, lumped points, joint laws, the block
//! order (free first), the contact order, the gather lists and the per-block damping matrices
//! are all built here, once.

use super::damping::DampingMatrices;
use super::deformable::setup::{deformable_block, point_contacts, push_point, PointContact};
use super::deformable::Deformables;
use super::loads::{build_loads, BoltSites, LoadSite};
use super::model::{BlockState, Contacts, LumpedPoints, Model, LANES};
use super::plan::{StepPlan, StrengthLoss};
use super::v3;
use crate::assembly::{release_freed_memory, Assembly, Motion};
use crate::contact::{lumped::lumped_points, ContactFace, LpRule};
use crate::deformable::{DeformableBox, POINTS};
use crate::geometry::{MassProperties, Vec3};
use crate::joint::JointLaw;
use crate::scene::{Scene, SceneError};
use crate::slope::GeneratedReport;
use nalgebra::{Matrix3, Rotation3, SymmetricEigen, UnitQuaternion, Vector3};
use rayon::prelude::*;
use std::collections::HashMap;

/// A built model and what the driver needs to report on it.
#[derive(Debug, Clone)]
pub struct Built {
    /// The model, free blocks first.
    pub model: Model,
    /// The step plan this scene needs.
    pub plan: StepPlan,
    /// Block ids in scene order.
    pub ids: Vec<String>,
    /// Whether each block (scene order) is fixed.
    pub fixed: Vec<bool>,
    /// Model index of each block in scene order.
    pub model_index: Vec<usize>,
    /// Joint names in the order `Contacts::joint` indexes them.
    pub joint_names: Vec<String>,
    /// Contact faces per joint.
    pub joint_contacts: Vec<usize>,
    /// Resolved laws per joint (for the wave form: at the density of its first contact).
    pub joint_laws: Vec<JointLaw>,
    /// Elastic energy stored in the springs at the start, J (the divergence guard's starting
    /// budget): zero after set-up, since touching faces start unloaded and open gaps carry
    /// nothing; the equilibrium start ([`super::start`]) sets it to the energy of its
    /// preloaded springs (gravity's work is then counted from the equilibrium state).
    pub initial_elastic_energy: f64,
    /// A length scale of the blocks (cube root of the mean free-block volume), m.
    pub length_scale: f64,
    /// Warnings found during set-up.
    pub warnings: Vec<String>,
    /// What the slope form generated (`diagnostics.generated`), when the scene used one.
    pub generated: Option<GeneratedReport>,
    /// Scene index of each model index (the inverse of `model_index`).
    pub order: Vec<usize>,
    /// The equilibrium start, when the run starts from one ([`super::start`]).
    pub start: Option<super::start::Start>,
    /// Per joint, the mean effective π1 = E/(L·Kn) of its contacts with deformable blocks
    /// (contract 1.1 §7), when it has any.
    pub deformable_pi1: Vec<Option<f64>>,
}

/// Builds the model of an assembled scene: mass properties, the block order (free blocks
/// first), the block states, the contacts in model order with their lumped points and joint
/// laws, and the gather lists. The assembly is consumed: its polyhedra are dropped once the
/// mass properties are known and its contact faces handed back while the lumped points are
/// built, so set-up's peak memory is about the model itself. `mass_damping_dt`: the time
/// step, when known, for the mass-damping matrices (they are rebuilt by
/// [`Built::set_time_step`] otherwise).
pub fn build_model(
    scene: &Scene,
    assembly: Assembly,
    mass_damping_dt: Option<f64>,
) -> Result<Built, SceneError> {
    let Assembly {
        polyhedra,
        ids,
        fixed,
        density,
        motion,
        contacts: mut faces,
        joints: mut face_joints,
        slope,
        mut warnings,
        deformable,
    } = assembly;
    // After the search, so that the search's own buffers and the mass properties are never
    // resident together.
    let props: Vec<MassProperties> = polyhedra.par_iter().map(|p| p.mass_properties()).collect();
    let bolt_sites = BoltSites::find(scene, &polyhedra, &ids)?;
    if let Some((k, s)) = bolt_sites
        .blocks()
        .iter()
        .enumerate()
        .find_map(|(k, ends)| {
            ends.iter()
                .find(|s| deformable.contains_key(s))
                .map(|&s| (k, s))
        })
    {
        return Err(SceneError::invalid(
            format!("loads.bolts[{k}]"),
            format!("an end lies in deformable block \"{}\": bolts in deformable blocks are not modelled yet", ids[s]),
        ));
    }
    drop(polyhedra);
    release_freed_memory();
    crate::memory::memtrace("polyhedra dropped");

    let order = ModelOrder::new(&fixed, &deformable);
    let (blocks, deformables) =
        block_states(&order, &props, &density, &fixed, &motion, &deformable);
    support_warnings(
        &faces,
        &face_joints,
        (&props, &density, &fixed, &deformable),
        &ids,
        scene,
        &mut warnings,
    );
    let length_scale = length_scale(&fixed, &props);
    drop(props);

    sort_for_locality(&mut faces, &mut face_joints, &order.model_index);
    let joint_names: Vec<String> = scene.joints.keys().cloned().collect();
    let mut lp = LpBuilder::new(scene, &faces, joint_names.len());
    lp.build(
        scene,
        &joint_names,
        &mut faces,
        &mut face_joints,
        &blocks,
        &order.model_index,
        &density,
        (&deformables, &ids),
    )?;
    crate::memory::memtrace("lumped points built, faces released");
    let LpBuilder {
        mut contacts,
        mut lps,
        joint_contacts,
        joint_laws,
        any_strength,
        water,
        deformable_pi1,
        ..
    } = lp;
    let nc = contacts.a.len();
    contacts.force = vec![[0.0; 3]; nc];
    contacts.moment_a = vec![[0.0; 3]; nc];
    contacts.moment_b = vec![[0.0; 3]; nc];
    contacts.slipping = vec![0; nc];
    contacts.elastic = vec![0.0; nc];
    contacts.dissipated = vec![0.0; nc];
    if !any_strength {
        lps.cohesion.clear();
        lps.tension.clear();
    }
    let mut blocks = blocks;
    (blocks.gather_start, blocks.gather) = gather_lists(&contacts, blocks.n_free);
    unused_joint_warnings(scene, &joint_names, &joint_contacts, nc, &mut warnings);
    soft_joint_warning(
        &blocks,
        &contacts,
        &lps,
        scene.gravity,
        &ids,
        &order.order,
        &mut warnings,
    );
    crate::memory::memtrace("gather lists built");

    let loads = build_loads(
        &LoadSite {
            scene,
            ids: &ids,
            fixed: &fixed,
            model_index: &order.model_index,
        },
        &bolt_sites,
        &blocks,
        water,
        nc,
    )?;
    let zc = scene.control.damping.contact;
    let plan = StepPlan {
        rotation: scene.control.rotation,
        cohesion: any_strength,
        contact_damping: zc > 0.0,
        mass_damping: scene.control.damping.mass > 0.0,
        sliding_flags: true,
        strength_loss: StrengthLoss::SlipOrOpen,
        water: loads.has_water(),
        anchors: loads.has_anchors(),
        deformable: !deformables.is_empty(),
    };
    let joint_laws = joint_laws
        .into_iter()
        .enumerate()
        .map(|(j, l)| {
            l.unwrap_or_else(|| JointLaw::resolve(&scene.joints[&joint_names[j]], density[0]))
        })
        .collect();
    let mut built = Built {
        model: Model {
            blocks,
            contacts,
            lps,
            gravity: scene.gravity,
            mass_damping: Vec::new(),
            loads,
            deformable: deformables,
        },
        plan,
        ids,
        fixed,
        model_index: order.model_index,
        joint_names,
        joint_contacts,
        joint_laws,
        initial_elastic_energy: 0.0,
        length_scale,
        warnings,
        order: order.order,
        generated: slope.map(|s| s.generated),
        start: None,
        deformable_pi1: deformable_pi1
            .into_iter()
            .map(|(sum, n)| (n > 0).then(|| sum / n as f64))
            .collect(),
    };
    super::loads::install_bolts(&mut built.model);
    if let Some(dt) = mass_damping_dt {
        built.set_time_step(scene.control.damping.mass, dt)?;
    }
    Ok(built)
}

/// The model's block order: free blocks first, each group in scene order. A deformable block
/// is its 25 points ([`POINTS`]), at consecutive model indices, its centroid first.
struct ModelOrder {
    /// Scene index of each model index.
    order: Vec<usize>,
    /// Model index of each scene index (a deformable block's centroid point).
    model_index: Vec<usize>,
    /// Free bodies.
    n_free: usize,
}

impl ModelOrder {
    fn new(fixed: &[bool], deformable: &HashMap<usize, DeformableBox>) -> ModelOrder {
        let n = fixed.len();
        let mut order = Vec::with_capacity(n + (POINTS - 1) * deformable.len());
        let mut model_index = vec![0usize; n];
        for s in (0..n).filter(|&i| !fixed[i]) {
            model_index[s] = order.len();
            let bodies = if deformable.contains_key(&s) {
                POINTS
            } else {
                1
            };
            order.extend(std::iter::repeat_n(s, bodies));
        }
        let n_free = order.len();
        for s in (0..n).filter(|&i| fixed[i]) {
            model_index[s] = order.len();
            order.push(s);
        }
        ModelOrder {
            order,
            model_index,
            n_free,
        }
    }
}

/// Mass, inertia in the principal frame, position and initial motion of every block, in
/// model order, and the deformable blocks' 25-point systems.
fn block_states(
    order: &ModelOrder,
    props: &[MassProperties],
    density: &[f64],
    fixed: &[bool],
    motion: &HashMap<usize, Motion>,
    deformable: &HashMap<usize, DeformableBox>,
) -> (BlockState, Deformables) {
    let n_free = order.n_free;
    let mut blocks = BlockState {
        n_free,
        ..Default::default()
    };
    let mut deformables = Deformables::default();
    for (mi, &s) in order.order.iter().enumerate() {
        let p = &props[s];
        if let Some(d) = deformable.get(&s) {
            let k = mi - order.model_index[s];
            if k == 0 {
                let c = [p.centroid.x, p.centroid.y, p.centroid.z];
                deformables
                    .blocks
                    .push(deformable_block(s, mi, d, density[s], c));
            }
            let blk = deformables.blocks.last().expect("pushed at its centroid");
            push_point(
                &mut blocks,
                blk,
                k,
                motion.get(&s).copied().unwrap_or_default(),
            );
            continue;
        }
        let rho = density[s];
        let m = rho * p.volume;
        let c = p.centroid;
        blocks.mass.push(m);
        blocks.inv_mass.push(1.0 / m);
        blocks.pos.push([c.x, c.y, c.z]);
        blocks.pos0.push([c.x, c.y, c.z]);
        if fixed[s] {
            blocks.quat.push([1.0, 0.0, 0.0, 0.0]);
            blocks.quat0.push([1.0, 0.0, 0.0, 0.0]);
            blocks.turn.push(IDENTITY);
            blocks.vel.push([0.0; 3]);
            blocks.omega.push([0.0; 3]);
            continue;
        }
        let iw: Matrix3<f64> = p.inertia * rho;
        let (moments, q) = principal_frame(&iw);
        blocks.inertia.push(moments);
        blocks
            .inv_inertia
            .push([1.0 / moments[0], 1.0 / moments[1], 1.0 / moments[2]]);
        blocks.rotor_ref.push(middle_axis(moments));
        blocks.quat.push(q);
        blocks.quat0.push(q);
        blocks.turn.push(IDENTITY);
        let (v0, w0) = motion.get(&s).copied().unwrap_or_default();
        blocks.vel.push(v0);
        blocks.omega.push(w0);
        let l0 = iw * Vector3::from(w0);
        blocks.ang_mom.push([l0.x, l0.y, l0.z]);
    }
    blocks.vel_prev = vec![[0.0; 3]; n_free];
    blocks.ang_mom_prev = vec![[0.0; 3]; n_free];
    blocks.kinetic = vec![0.0; n_free];
    blocks.sliding = vec![false; n_free];
    if !deformables.is_empty() {
        deformables.force = vec![[0.0; 3]; n_free];
        deformables.energy = vec![0.0; deformables.blocks.len()];
    }
    (blocks, deformables)
}

/// A length scale of the blocks: the cube root of the mean free-block volume, m (1 without
/// free blocks).
fn length_scale(fixed: &[bool], props: &[MassProperties]) -> f64 {
    let free = || props.iter().zip(fixed).filter(|(_, &f)| !f);
    let n_free = free().count();
    let free_vol: f64 = free().map(|(p, _)| p.volume).sum();
    if n_free > 0 {
        (free_vol / n_free as f64).cbrt()
    } else {
        1.0
    }
}

/// Contact order for locality: by the smaller model index of the two blocks, then the other,
/// then the faces (find_contacts gives each pair one orientation, so this is its order
/// within a pair), with each face's joint kept beside it. Reversed, so that the faces are
/// consumed from the end and their memory handed back while the model grows.
fn sort_for_locality(faces: &mut [ContactFace], joints: &mut [u32], model_index: &[usize]) {
    let key = |f: &ContactFace| {
        let (ma, mb) = (model_index[f.a], model_index[f.b]);
        (ma.min(mb), ma.max(mb), f.face_a, f.face_b)
    };
    if joints.windows(2).all(|w| w[0] == w[1]) {
        // One joint for every face (a scene without pairs): nothing to carry along.
        faces.par_sort_unstable_by_key(key);
        faces.reverse();
        return;
    }
    let mut perm: Vec<u32> = (0..faces.len() as u32).collect();
    perm.par_sort_unstable_by_key(|&k| key(&faces[k as usize]));
    perm.reverse();
    // Apply the permutation in place (position i takes face perm[i]), cycle by cycle.
    for start in 0..perm.len() {
        if perm[start] as usize == start {
            continue;
        }
        let mut i = start;
        loop {
            let from = perm[i] as usize;
            perm[i] = i as u32;
            if from == start {
                break;
            }
            faces.swap(i, from);
            joints.swap(i, from);
            i = from;
        }
    }
}

/// Contacts, lumped points and joint bookkeeping, built face by face.
struct LpBuilder {
    contacts: Contacts,
    lps: LumpedPoints,
    /// Contact faces per joint.
    joint_contacts: Vec<usize>,
    /// Law of each joint, at the density of its first contact.
    joint_laws: Vec<Option<JointLaw>>,
    /// Whether any contact has cohesion or tensile strength.
    any_strength: bool,
    /// Whether the LPs keep cohesion and tension (some joint may have strength).
    strength: bool,
    /// Contact damping ratio ζc.
    zc: f64,
    /// The joints' water, when the scene has water.
    phreatic: Option<crate::loads::JointWater>,
    /// (contact, U = ∫u dA, Q = ∫u·(p − x_a) dA) of every wet contact, in contact order.
    water: Vec<(u32, f64, [f64; 3])>,
    /// Per joint, the sum and count of its deformable contacts' effective π1.
    deformable_pi1: Vec<(f64, usize)>,
}

impl LpBuilder {
    /// Reserves exactly the model's contacts and LPs (growth by doubling would hold up to
    /// twice the LP arrays at once).
    fn new(scene: &Scene, faces: &[ContactFace], n_joints: usize) -> LpBuilder {
        let zc = scene.control.damping.contact;
        let (rule, refine) = (scene.contacts.lp_rule, scene.contacts.lp_refine);
        let per_triangle = if rule == LpRule::TriangleCentroid {
            4usize.pow(refine)
        } else {
            1
        };
        let total: usize = faces
            .iter()
            .map(|f| (f.polygon.len() * per_triangle).div_ceil(LANES) * LANES)
            .sum();
        let strength = any_strength_possible(scene);
        let mut contacts = Contacts::default();
        let mut lps = LumpedPoints::default();
        contacts.lp_start.push(0);
        lps.reserve(total, strength, zc > 0.0);
        contacts.reserve(faces.len());
        LpBuilder {
            contacts,
            lps,
            joint_contacts: vec![0; n_joints],
            joint_laws: vec![None; n_joints],
            any_strength: false,
            strength,
            zc,
            phreatic: crate::loads::JointWater::of(scene),
            water: Vec::new(),
            deformable_pi1: vec![(0.0, 0); n_joints],
        }
    }

    /// Turns every face (consumed from the end, its memory handed back in batches) into a
    /// contact and its lumped points.
    #[allow(clippy::too_many_arguments)]
    fn build(
        &mut self,
        scene: &Scene,
        joint_names: &[String],
        faces: &mut Vec<ContactFace>,
        joints: &mut Vec<u32>,
        blocks: &BlockState,
        model_index: &[usize],
        density: &[f64],
        (deformables, ids): (&Deformables, &[String]),
    ) -> Result<(), SceneError> {
        let mut consumed = 0usize;
        while let (Some(f), Some(j)) = (faces.pop(), joints.pop()) {
            consumed += 1;
            // Stopped early on request: the run ends before the model is used.
            if consumed.is_multiple_of(1024) && crate::interrupt::requested() {
                break;
            }
            if consumed.is_multiple_of(FACE_BATCH) {
                faces.shrink_to_fit();
                joints.shrink_to_fit();
                release_freed_memory();
            }
            let spec = &scene.joints[&joint_names[j as usize]];
            let law = JointLaw::resolve(spec, 0.5 * (density[f.a] + density[f.b]));
            if self.joint_laws[j as usize].is_none() {
                self.joint_laws[j as usize] = Some(law);
            }
            self.joint_contacts[j as usize] += 1;
            self.any_strength |= law.cohesion > 0.0 || law.tensile_strength > 0.0;
            let (ma, mb) = (model_index[f.a], model_index[f.b]);
            let sides = [deformables.of_scene(f.a), deformables.of_scene(f.b)];
            if sides.iter().any(Option::is_some) {
                let tol = scene.contacts.tolerance;
                for pc in point_contacts(&f, sides, (ma, mb), &law, tol, &blocks.pos, ids)? {
                    self.push_point_contact(&pc, j, &law, blocks);
                    let acc = &mut self.deformable_pi1[j as usize];
                    *acc = (acc.0 + pc.pi1, acc.1 + 1);
                }
                continue;
            }
            if let Some(w) = &self.phreatic {
                let (u, q) = w.resultant(j, &f.polygon, Vec3::from(blocks.pos[ma]));
                if u > 0.0 {
                    self.water.push((self.contacts.a.len() as u32, u, q));
                }
            }
            self.push_contact(&f, j, &law, (ma, mb), scene.contacts.tolerance, blocks);
            let m_eff = reduced_mass(blocks, ma, mb);
            self.push_lps(scene, &f, &law, ma, m_eff, blocks);
        }
        Ok(())
    }

    /// One lumped point of a deformable block's face as a contact of its own (see
    /// [`super::deformable`]), padded to a lane group.
    fn push_point_contact(
        &mut self,
        pc: &PointContact,
        j: u32,
        law: &JointLaw,
        blocks: &BlockState,
    ) {
        let c = &mut self.contacts;
        c.a.push(pc.a as u32);
        c.b.push(pc.b as u32);
        c.normal.push(pc.normal);
        c.arm_b.push(pc.arm_b);
        c.kn.push(pc.kn);
        c.ks.push(pc.ks);
        c.tan_phi.push(law.tan_phi);
        c.roundoff_gap.push(roundoff_gap(
            blocks.pos[pc.a],
            blocks.pos[pc.b],
            pc.arm_b,
            pc.area,
        ));
        c.joint.push(j);
        let m_eff = reduced_mass(blocks, pc.a, pc.b);
        let lps = &mut self.lps;
        lps.push(pc.arm, pc.area);
        if self.strength {
            lps.cohesion.push(law.cohesion * pc.area);
            lps.tension.push(law.tensile_strength * pc.area);
        }
        if self.zc > 0.0 {
            let (kn, ks) = (pc.kn * pc.area, pc.ks * pc.area);
            lps.cn.push(2.0 * self.zc * (m_eff * kn).sqrt());
            lps.cs.push(2.0 * self.zc * (m_eff * ks).sqrt());
        }
        lps.n_real += 1;
        self.pad_lanes();
    }

    /// The contact of face `f` between model blocks `ma` and `mb`; `tolerance` is
    /// `contacts.tolerance`, m.
    fn push_contact(
        &mut self,
        f: &ContactFace,
        j: u32,
        law: &JointLaw,
        (ma, mb): (usize, usize),
        tolerance: f64,
        blocks: &BlockState,
    ) {
        let c = &mut self.contacts;
        let n = [f.normal.x, f.normal.y, f.normal.z];
        c.a.push(ma as u32);
        c.b.push(mb as u32);
        c.normal.push(n);
        // b's material point of an LP at p (on a's face) is p + n·gap for an open gap beyond
        // the coplanarity tolerance (it carries nothing until it closes); faces coplanar
        // within the tolerance touch: their springs start unloaded, δ = 0 exactly, whatever
        // the set-up round-off or a gap or overlap inside the tolerance (contract "Contacts").
        let offset = v3::sub(blocks.pos[ma], blocks.pos[mb]);
        let arm_b = if f.gap > tolerance {
            v3::add(offset, v3::scale(n, f.gap))
        } else {
            offset
        };
        c.arm_b.push(arm_b);
        c.kn.push(law.kn);
        c.ks.push(law.ks);
        c.tan_phi.push(law.tan_phi);
        c.roundoff_gap
            .push(roundoff_gap(blocks.pos[ma], blocks.pos[mb], arm_b, f.area));
        c.joint.push(j);
    }

    /// The lumped points of face `f` (on model block `ma`), padded to whole lane groups with
    /// inert points.
    fn push_lps(
        &mut self,
        scene: &Scene,
        f: &ContactFace,
        law: &JointLaw,
        ma: usize,
        m_eff: f64,
        blocks: &BlockState,
    ) {
        let (strength, zc) = (self.strength, self.zc);
        let lps = &mut self.lps;
        let (rule, refine) = (scene.contacts.lp_rule, scene.contacts.lp_refine);
        for g in &lumped_points(&f.polygon, rule, refine) {
            let p = [g.position.x, g.position.y, g.position.z];
            let (kn, ks) = (law.kn * g.area, law.ks * g.area);
            lps.push(v3::sub(p, blocks.pos[ma]), g.area);
            if strength {
                lps.cohesion.push(law.cohesion * g.area);
                lps.tension.push(law.tensile_strength * g.area);
            }
            if zc > 0.0 {
                // The reduced mass is shared among the face's LPs by area, so that the face
                // as a whole is damped at ζc: Σ 2ζc·sqrt(m·Ai/A · kn·Ai) = 2ζc·sqrt(m·kn·A).
                // With the whole mass at every LP a face of n LPs would damp √n times harder.
                let m_lp = m_eff * g.area / f.area;
                lps.cn.push(2.0 * zc * (m_lp * kn).sqrt());
                lps.cs.push(2.0 * zc * (m_lp * ks).sqrt());
            }
            lps.n_real += 1;
        }
        self.pad_lanes();
    }

    /// Pads the last contact's LPs to whole lane groups with inert points and closes its range.
    fn pad_lanes(&mut self) {
        let lps = &mut self.lps;
        while !lps.len().is_multiple_of(LANES) {
            lps.push([0.0; 3], 0.0);
            if self.strength {
                lps.cohesion.push(0.0);
                lps.tension.push(0.0);
            }
            if self.zc > 0.0 {
                lps.cn.push(0.0);
                lps.cs.push(0.0);
            }
        }
        self.contacts.lp_start.push(lps.len() as u32);
    }
}

/// The mass a contact between model blocks `ma` and `mb` damps: their reduced mass, or the
/// free one's, kg.
fn reduced_mass(blocks: &BlockState, ma: usize, mb: usize) -> f64 {
    let n_free = blocks.n_free;
    match (ma < n_free, mb < n_free) {
        (true, true) => {
            let (m1, m2) = (blocks.mass[ma], blocks.mass[mb]);
            m1 * m2 / (m1 + m2)
        }
        (true, false) => blocks.mass[ma],
        (false, true) => blocks.mass[mb],
        (false, false) => unreachable!("fixed-fixed contacts are never built"),
    }
}

/// Gather lists: each free block's contacts in contact order (`2·contact + side`), with the
/// start of each block's list.
fn gather_lists(contacts: &Contacts, n_free: usize) -> (Vec<u32>, Vec<u32>) {
    let nc = contacts.a.len();
    let mut counts = vec![0u32; n_free + 1];
    for c in 0..nc {
        for s in [contacts.a[c] as usize, contacts.b[c] as usize] {
            if s < n_free {
                counts[s + 1] += 1;
            }
        }
    }
    for i in 0..n_free {
        counts[i + 1] += counts[i];
    }
    let mut fill = counts.clone();
    let mut gather = vec![0u32; counts[n_free] as usize];
    for c in 0..nc {
        for (side, s) in [
            (0u32, contacts.a[c] as usize),
            (1u32, contacts.b[c] as usize),
        ] {
            if s < n_free {
                gather[fill[s] as usize] = 2 * c as u32 + side;
                fill[s] += 1;
            }
        }
    }
    (counts, gather)
}

/// Warns of named joints no contact uses, and of a scene without contacts.
fn unused_joint_warnings(
    scene: &Scene,
    joint_names: &[String],
    joint_contacts: &[usize],
    nc: usize,
    warnings: &mut Vec<String>,
) {
    for (j, name) in joint_names.iter().enumerate() {
        if joint_contacts[j] == 0
            && (name != &scene.contacts.joint || nc > 0)
            && scene.joints.len() > 1
        {
            // A named joint nobody uses is worth a word; the default with no contacts is
            // covered by the no-contact warning below.
            warnings.push(format!("joint \"{name}\" is used by no contact face"));
        }
    }
    if nc == 0 {
        warnings.push("no contact faces were found: every free block moves freely".into());
    }
}

impl Built {
    /// Scene index of model block `m`.
    pub fn scene_of(&self, m: usize) -> usize {
        self.order[m]
    }

    /// Forces every optional term of the step plan on, with zero coefficients where the scene
    /// has none (benchmarks: measures what the plan saves; results stay the same).
    pub fn force_full_plan(&mut self, dt: f64) {
        let lps = &mut self.model.lps;
        let n = lps.len();
        if lps.cohesion.is_empty() {
            lps.cohesion = vec![0.0; n];
            lps.tension = vec![0.0; n];
        }
        if lps.cn.is_empty() {
            lps.cn = vec![0.0; n];
            lps.cs = vec![0.0; n];
        }
        // Undamped (ζ = 0) the matrices exist for every validated block; if one could not
        // be built, the plan is left as it is.
        if self.model.mass_damping.is_empty() && self.build_damping(0.0, dt).is_err() {
            return;
        }
        self.plan = StepPlan::full();
    }

    /// Builds the mass-damping matrices for damping ratio `zeta` and step `dt` (no-op when
    /// `zeta` is 0).
    pub fn set_time_step(&mut self, zeta: f64, dt: f64) -> Result<(), SceneError> {
        if zeta <= 0.0 {
            self.model.mass_damping.clear();
            return Ok(());
        }
        self.build_damping(zeta, dt)
    }

    fn build_damping(&mut self, zeta: f64, dt: f64) -> Result<(), SceneError> {
        let m = &self.model;
        let n_free = m.blocks.n_free;
        let mut kt = vec![Matrix3::<f64>::zeros(); n_free];
        let mut kr = vec![Matrix3::<f64>::zeros(); n_free];
        let c = &m.contacts;
        for ci in 0..c.a.len() {
            let (ia, ib) = (c.a[ci] as usize, c.b[ci] as usize);
            let n = Vector3::from(m.normal(ci));
            let nn = n * n.transpose();
            for l in c.lp_start[ci] as usize..c.lp_start[ci + 1] as usize {
                let k = nn * m.lp_kn(ci, l) + (Matrix3::identity() - nn) * m.lp_ks(ci, l);
                let (arm_a, arm_b) = m.arms(ci, l);
                for (s, r) in [(ia, arm_a), (ib, arm_b)] {
                    if s < n_free {
                        let arm = Vector3::from(r);
                        let x = arm.cross_matrix();
                        kt[s] += k;
                        kr[s] += x.transpose() * k * x;
                    }
                }
            }
        }
        // A deformable block's points are damped in proportion to their masses,
        // c_i = (m_i/M)·2ζ·sqrt(M)·K^½, K the block on its contacts in series with its own
        // stiffness: the rigid block's damping when the rock is stiff, and never far above
        // critical for the block's own first mode when the joints are stiffer than the rock.
        let kblock: Vec<Matrix3<f64>> = m
            .deformable
            .blocks
            .iter()
            .map(|blk| {
                let kc: Matrix3<f64> = blk.range().map(|s| kt[s]).sum();
                super::deformable::setup::in_series(&kc, &blk.body_stiffness())
            })
            .collect();
        let mats = (0..n_free)
            .map(|s| {
                let owner = m.deformable.owner_of(s).map(|k| {
                    let total = m.deformable.blocks[k].points.total_mass();
                    kblock[k] * (m.blocks.mass[s] / total)
                });
                let (inertia, kt, kr) = match owner {
                    Some(k) => (Matrix3::identity(), k, Matrix3::zeros()),
                    None => (set_up_inertia(&m.blocks, s), kt[s], kr[s]),
                };
                DampingMatrices::new(m.blocks.mass[s], &inertia, &kt, &kr, zeta, dt).map_err(|e| {
                    SceneError::invalid(
                        format!("blocks[{}]", self.order[s]),
                        format!("mass damping cannot be set up for this block: {e}"),
                    )
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        self.model.mass_damping = mats;
        Ok(())
    }
}

/// World inertia tensor of free block `s` at set-up, R0·diag(I)·R0ᵀ, kg·m² (not stored: a
/// million blocks would keep 72 MB for the damping matrices' set-up alone).
fn set_up_inertia(b: &BlockState, s: usize) -> Matrix3<f64> {
    let r = Matrix3::from_row_slice(&v3::q_to_mat(b.quat0[s]));
    r * Matrix3::from_diagonal(&Vector3::from(b.inertia[s])) * r.transpose()
}

/// Warns where a free block resting on a single face would stand on moments but its lumped
/// points put its weight outside their support (see [`crate::contact::support`]), and where
/// the joints are so soft that such a block's elastic rocking on the face's lumped points,
/// with the overturning its own tilt adds, has no equilibrium although the rigid block stands
/// ([`crate::contact::support::rocking`]): the rigid-block toppling verdict cannot be right
/// there, and the result says so (issue 12).
/// A deformable block's LPs are the seed's BPEC points (midpoints of face centre → corner,
/// [`LpRule::CornerMidpoint`]) whatever `contacts.lp_rule`, and cannot be refined.
type BlockInfo<'a> = (
    &'a [MassProperties],
    &'a [f64],
    &'a [bool],
    &'a HashMap<usize, DeformableBox>,
);

fn support_warnings(
    faces: &[ContactFace],
    face_joints: &[u32],
    (props, density, fixed, deformable): BlockInfo,
    ids: &[String],
    scene: &Scene,
    warnings: &mut Vec<String>,
) {
    use crate::contact::support::{classify, rocking, Rocking, Support, ROCKING_DYNAMIC};
    let joint_names: Vec<&String> = scene.joints.keys().collect();
    let mut rocking_worst: Option<(usize, usize, Rocking, f64)> = None;
    let mut rocking_count = 0usize;
    let g = Vector3::from(scene.gravity);
    let gl = g.norm();
    if gl == 0.0 {
        return;
    }
    let mut supports: Vec<Vec<usize>> = vec![Vec::new(); ids.len()];
    for (k, f) in faces.iter().enumerate() {
        for (s, sign) in [(f.b, 1.0), (f.a, -1.0)] {
            if !fixed[s] && (f.normal * sign).dot(&g) < -0.1 * gl {
                supports[s].push(k);
            }
        }
    }
    for (s, list) in supports.iter().enumerate() {
        if list.len() != 1 {
            continue;
        }
        let f = &faces[list[0]];
        let other = if f.a == s { f.b } else { f.a };
        let (rule, refine) = if deformable.contains_key(&s) {
            (LpRule::CornerMidpoint, 0)
        } else {
            (scene.contacts.lp_rule, scene.contacts.lp_refine)
        };
        let lps = lumped_points(&f.polygon, rule, refine);
        let verdict = classify(&f.polygon, f.normal, &lps, rule, props[s].centroid, g);
        let into = if f.b == s { f.normal } else { -f.normal };
        let kn = joint_names
            .get(face_joints[list[0]] as usize)
            .map(|j| JointLaw::resolve(&scene.joints[*j], 0.5 * (density[f.a] + density[f.b])).kn);
        let rock = kn.and_then(|kn| {
            rocking(
                &lps,
                into,
                props[s].centroid,
                g,
                props[s].volume * density[s],
                kn,
            )
            .map(|r| (r, kn))
        });
        if let Some((r, kn)) = rock.filter(|(r, _)| !r.stands) {
            // The block whose tilt is the largest share of its margin names the warning.
            let worse = rocking_worst
                .as_ref()
                .is_none_or(|w| r.tilt / r.margin > w.2.tilt / w.2.margin);
            if worse {
                rocking_worst = Some((s, other, r, kn));
            }
            rocking_count += 1;
        }
        if let Some(Support::OnlyInsideFace(fix)) = verdict {
            let cure = match fix {
                Some(r) => format!("contacts.lp_refine >= {r} resolves it"),
                None if deformable.contains_key(&s) => "a deformable block's lumped points are the seed's BPEC points at the midpoints of face centre → corner, which no lp_refine moves".to_string(),
                None => "no lp_refine up to 5 resolves it".to_string(),
            };
            warnings.push(format!(
                "block \"{}\": its weight acts inside its contact face with \"{}\" but outside the support of the face's lumped points, so the LP model topples where the exact block would stand on moments; {cure}",
                ids[s], ids[other]
            ));
        }
    }
    if let Some((s, other, r, kn)) = rocking_worst {
        let others = match rocking_count - 1 {
            0 => String::new(),
            n => format!(" ({n} other block(s) likewise)"),
        };
        warnings.push(format!(
            "block \"{}\" rocks on its contact face with \"{}\" (kn {kn:e} Pa/m){others}: its elastic tilt on the face's lumped points under {ROCKING_DYNAMIC} x its weight, {:.3e} rad, with the overturning the tilt adds (its centroid is {:.3e} m above the face) has no equilibrium short of the toe, though its weight line is {:.3e} rad of tilt inside it; on joints this soft the rigid-block toppling verdict (it stands) cannot be trusted",
            ids[s], ids[other], r.tilt, r.height, r.margin
        ));
    }
}

/// Elastic displacement under a block's own weight, as a share of its size, above which the
/// small-displacement contact model (faces fixed at set-up) no longer describes the scene.
pub const SOFT_JOINT_STRAIN: f64 = 1e-2;

/// Warns when the joints are so soft that a free block's elastic displacement under its own
/// weight, m·|g|/Σ kn·Ai over its contacts, exceeds [`SOFT_JOINT_STRAIN`] of its size
/// (sqrt(2·tr I/m)): the contact faces are fixed at set-up, so such a scene's rotations and
/// verdicts cannot be trusted (issue 12: a cell that cannot be right says so).
fn soft_joint_warning(
    blocks: &BlockState,
    contacts: &Contacts,
    lps: &LumpedPoints,
    gravity: [f64; 3],
    ids: &[String],
    scene_of: &[usize],
    warnings: &mut Vec<String>,
) {
    let g = v3::dot(gravity, gravity).sqrt();
    if g == 0.0 {
        return;
    }
    let mut stiffness = vec![0.0; blocks.n_free];
    for c in 0..contacts.a.len() {
        let k: f64 = lps.area[contacts.lp_start[c] as usize..contacts.lp_start[c + 1] as usize]
            .iter()
            .sum::<f64>()
            * contacts.kn[c];
        for s in [contacts.a[c] as usize, contacts.b[c] as usize] {
            if s < blocks.n_free {
                stiffness[s] += k;
            }
        }
    }
    let worst = (0..blocks.n_free)
        .filter(|&i| stiffness[i] > 0.0)
        .map(|i| {
            let size = (2.0 * blocks.inertia[i].iter().sum::<f64>() / blocks.mass[i]).sqrt();
            (blocks.mass[i] * g / stiffness[i] / size, i)
        })
        .fold((0.0, 0), |a, b| if b.0 > a.0 { b } else { a });
    if worst.0 > SOFT_JOINT_STRAIN {
        warnings.push(format!(
            "joints too soft for the small-displacement contact model: block \"{}\" settles {:.1}% of its size under its own weight (m·g/Σ kn·A); contact faces are fixed at set-up, so rotations and verdicts of this scene cannot be trusted above {}%",
            ids[scene_of[worst.1]],
            100.0 * worst.0,
            100.0 * SOFT_JOINT_STRAIN
        ));
    }
}

/// Whether any joint of the scene has cohesion or tensile strength.
fn any_strength_possible(scene: &Scene) -> bool {
    scene
        .joints
        .values()
        .any(|j| j.cohesion > 0.0 || j.tensile_strength > 0.0)
}

/// Contact faces turned into lumped points between two hand-backs of the faces' memory.
const FACE_BATCH: usize = 1 << 16;

/// The turn of every block at set-up.
const IDENTITY: [f64; 9] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];

/// Principal moments and the orientation quaternion (principal frame → world) of a world
/// inertia tensor; the frame is right-handed.
fn principal_frame(iw: &Matrix3<f64>) -> ([f64; 3], [f64; 4]) {
    let e = SymmetricEigen::new((iw + iw.transpose()) * 0.5);
    let mut v = e.eigenvectors;
    if v.determinant() < 0.0 {
        v.column_mut(2).neg_mut();
    }
    let rot = Rotation3::from_matrix_unchecked(v);
    let q = UnitQuaternion::from_rotation_matrix(&rot);
    let qq = q.quaternion();
    (
        [e.eigenvalues[0], e.eigenvalues[1], e.eigenvalues[2]],
        [qq.w, qq.i, qq.j, qq.k],
    )
}

/// Index of the middle of three principal moments.
fn middle_axis(m: [f64; 3]) -> u8 {
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| m[a].total_cmp(&m[b]));
    idx[1] as u8
}

/// The rounding error of an LP's gap (see `Contacts::roundoff_gap`), m: δ is a sum of
/// products of coordinates of these magnitudes, each rounded at ε relative.
fn roundoff_gap(pos_a: [f64; 3], pos_b: [f64; 3], arm_b: [f64; 3], area: f64) -> f64 {
    let norm = |v: [f64; 3]| v3::dot(v, v).sqrt();
    64.0 * f64::EPSILON * (norm(pos_a) + norm(pos_b) + norm(arm_b) + area.sqrt())
}
