//! Set-up: from a validated scene to the [`Model`] the step loop runs on. Geometry and mass
//! properties, contact detection, lumped points, joint laws, the block order (free first),
//! the contact order, the gather lists and the per-block damping matrices are all built here,
//! once.

use super::damping::DampingMatrices;
use super::model::{BlockState, Contacts, LumpedPoints, Model, LANES};
use super::plan::{StepPlan, StrengthLoss};
use super::v3;
use crate::contact::{find_contacts, lumped::lumped_points};
use crate::geometry::ConvexPolyhedron;
use crate::joint::JointLaw;
use crate::scene::{block_polyhedron, BlockSpec, PairSpec, Scene, SceneError};
use nalgebra::{Matrix3, Rotation3, SymmetricEigen, UnitQuaternion, Vector3};
use rayon::prelude::*;
use std::borrow::Cow;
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
    /// Elastic energy stored in initial overlaps, J.
    pub initial_elastic_energy: f64,
    /// A length scale of the blocks (cube root of the mean free-block volume), m.
    pub length_scale: f64,
    /// Warnings found during set-up.
    pub warnings: Vec<String>,
    /// What the slope form generated (`diagnostics.generated`), when the scene used one.
    pub generated: Option<serde_json::Value>,
    /// Scene index of each model index (the inverse of `model_index`).
    pub order: Vec<usize>,
}

/// Builds the model of a validated scene (blocks given explicitly).
pub fn build_model(scene: &Scene, mass_damping_dt: Option<f64>) -> Result<Built, SceneError> {
    match (&scene.blocks, &scene.slope) {
        (Some(b), _) => build_from_blocks(
            scene,
            Cow::Borrowed(b),
            &scene.contacts.pairs,
            mass_damping_dt,
        ),
        (None, Some(_)) => {
            let (specs, mut pairs, generated, warnings) = crate::scene::slope::expand_slope(scene)?;
            // The scene's own pairs (naming generated ids) override the generated joints.
            pairs.extend(scene.contacts.pairs.iter().cloned());
            let mut built = build_from_blocks(scene, Cow::Owned(specs), &pairs, mass_damping_dt)?;
            let mut all = warnings;
            all.append(&mut built.warnings);
            built.warnings = all;
            built.generated = Some(generated);
            Ok(built)
        }
        (None, None) => Err(SceneError::invalid(
            "blocks",
            "missing: give blocks or slope",
        )),
    }
}

/// Builds the model of a validated scene whose block list the caller hands over: the list is
/// taken out of `scene` (which keeps everything else) and released as soon as the polyhedra
/// are built, so that it is not resident through contact detection and the run. For callers
/// that own their scene (`slopedem bench grid`, [`crate::analysis::run_owned`]); the model is
/// the same as [`build_model`]'s.
pub fn build_model_taking_blocks(
    scene: &mut Scene,
    mass_damping_dt: Option<f64>,
) -> Result<Built, SceneError> {
    match scene.blocks.take() {
        Some(b) => build_from_blocks(scene, Cow::Owned(b), &scene.contacts.pairs, mass_damping_dt),
        None => build_model(scene, mass_damping_dt),
    }
}

/// Builds the model from an explicit block list (the scene's, or one generated from a slope).
/// An owned list is released once the polyhedra are built (only the ids are kept).
/// `mass_damping_dt`: the time step, when known, for the mass-damping matrices (they are
/// rebuilt by [`Built::set_time_step`] otherwise).
pub fn build_from_blocks(
    scene: &Scene,
    specs: Cow<'_, [BlockSpec]>,
    pairs: &[PairSpec],
    mass_damping_dt: Option<f64>,
) -> Result<Built, SceneError> {
    let n = specs.len();
    crate::memory::memtrace("set-up start");
    let polys: Vec<ConvexPolyhedron> = specs
        .par_iter()
        .enumerate()
        .map(|(i, b)| block_polyhedron(&format!("blocks[{i}]"), b))
        .collect::<Result<_, _>>()?;
    let fixed: Vec<bool> = specs.iter().map(|b| b.fixed).collect();
    let density: Vec<f64> = specs
        .iter()
        .map(|b| scene.materials[&b.material].density)
        .collect();
    // Initial motion of the few blocks that have one, by scene index.
    let motion: HashMap<usize, ([f64; 3], [f64; 3])> = specs
        .iter()
        .enumerate()
        .filter(|(_, b)| b.velocity.is_some() || b.angular_velocity.is_some())
        .map(|(i, b)| {
            (
                i,
                (
                    b.velocity.unwrap_or([0.0; 3]),
                    b.angular_velocity.unwrap_or([0.0; 3]),
                ),
            )
        })
        .collect();
    let ids: Vec<String> = match specs {
        Cow::Borrowed(s) => s.iter().map(|b| b.id.clone()).collect(),
        Cow::Owned(v) => {
            let mut ids: Vec<String> = v.into_iter().map(|b| b.id).collect();
            ids.shrink_to_fit();
            release_freed_memory();
            ids
        }
    };
    crate::memory::memtrace("polyhedra built");

    // Contact faces (scene indices), then LPs.
    let mut faces = find_contacts(
        &polys,
        &fixed,
        scene.contacts.tolerance,
        scene.contacts.max_gap,
    );
    crate::memory::memtrace("contact faces found");
    // After the search, so that the search's own buffers and the mass properties are never
    // resident together.
    let props: Vec<_> = polys.par_iter().map(|p| p.mass_properties()).collect();
    let rule = scene.contacts.lp_rule;
    let refine = scene.contacts.lp_refine;
    drop(polys);
    release_freed_memory();
    crate::memory::memtrace("polyhedra dropped");

    // Model order: free blocks first, each group in scene order.
    let mut order: Vec<usize> = (0..n).filter(|&i| !fixed[i]).collect();
    let n_free = order.len();
    order.extend((0..n).filter(|&i| fixed[i]));
    let mut model_index = vec![0usize; n];
    for (m, &s) in order.iter().enumerate() {
        model_index[s] = m;
    }

    let mut warnings = Vec::new();
    let mut blocks = BlockState {
        n_free,
        ..Default::default()
    };
    for &s in &order {
        let p = &props[s];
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

    // Joints, by name, in a fixed order.
    let joint_names: Vec<String> = scene.joints.keys().cloned().collect();
    let joint_of: HashMap<&str, u32> = joint_names
        .iter()
        .enumerate()
        .map(|(i, s)| (s.as_str(), i as u32))
        .collect();
    let default_joint = joint_of[scene.contacts.joint.as_str()];
    let id_index: HashMap<&str, usize> = if pairs.is_empty() {
        HashMap::new()
    } else {
        ids.iter()
            .enumerate()
            .map(|(i, id)| (id.as_str(), i))
            .collect()
    };
    let mut pair_joint: HashMap<(usize, usize), u32> = HashMap::new();
    for (k, p) in pairs.iter().enumerate() {
        let (Some(&a), Some(&b)) = (id_index.get(p.a.as_str()), id_index.get(p.b.as_str())) else {
            return Err(SceneError::invalid(
                format!("contacts.pairs[{k}]"),
                "names a block that does not exist",
            ));
        };
        pair_joint.insert((a.min(b), a.max(b)), joint_of[p.joint.as_str()]);
    }

    drop(id_index);
    support_warnings(&faces, &props, &fixed, &ids, scene, &mut warnings);
    let free_vol: f64 = order[..n_free].iter().map(|&s| props[s].volume).sum();
    let length_scale = if n_free > 0 {
        (free_vol / n_free as f64).cbrt()
    } else {
        1.0
    };
    drop(props);

    // Contact order for locality: by the smaller model index of the two blocks, then the
    // other, then the faces (find_contacts gives each pair one orientation, so this is its
    // order within a pair). Sorted in place and reversed, so that the faces are consumed
    // from the end and their memory handed back while the model grows.
    faces.par_sort_unstable_by_key(|f| {
        let (ma, mb) = (model_index[f.a], model_index[f.b]);
        (ma.min(mb), ma.max(mb), f.face_a, f.face_b)
    });
    faces.reverse();

    let zc = scene.control.damping.contact;
    let mut contacts = Contacts::default();
    let mut lps = LumpedPoints::default();
    let mut joint_contacts = vec![0usize; joint_names.len()];
    let mut joint_laws: Vec<Option<JointLaw>> = vec![None; joint_names.len()];
    let mut elastic0 = 0.0;
    let mut any_strength = false;
    contacts.lp_start.push(0);
    // Reserve exactly (growth by doubling would hold up to twice the LP arrays at once).
    let per_triangle = if rule == crate::scene::LpRule::TriangleCentroid {
        4usize.pow(refine)
    } else {
        1
    };
    let total: usize = faces
        .iter()
        .map(|f| (f.polygon.len() * per_triangle).div_ceil(LANES) * LANES)
        .sum();
    let strength = any_strength_possible(scene);
    lps.reserve(total, strength, zc > 0.0);
    let nc_total = faces.len();
    contacts.reserve(nc_total);
    let mut consumed = 0usize;
    while let Some(f) = faces.pop() {
        consumed += 1;
        if consumed.is_multiple_of(FACE_BATCH) {
            faces.shrink_to_fit();
            release_freed_memory();
        }
        let (sa, sb) = (f.a, f.b);
        let (ma, mb) = (model_index[sa], model_index[sb]);
        let j = *pair_joint
            .get(&(sa.min(sb), sa.max(sb)))
            .unwrap_or(&default_joint);
        let spec = &scene.joints[&joint_names[j as usize]];
        let law = JointLaw::resolve(spec, 0.5 * (density[sa] + density[sb]));
        if joint_laws[j as usize].is_none() {
            joint_laws[j as usize] = Some(law);
        }
        joint_contacts[j as usize] += 1;
        any_strength |= law.cohesion > 0.0 || law.tensile_strength > 0.0;
        let n = [f.normal.x, f.normal.y, f.normal.z];
        contacts.a.push(ma as u32);
        contacts.b.push(mb as u32);
        contacts.normal.push(n);
        // b's material point of an LP at p (on a's face) is p + n·gap for an open gap beyond
        // the coplanarity tolerance (it carries nothing until it closes); faces coplanar
        // within the tolerance touch: their springs start unloaded, δ = 0 exactly, whatever
        // the set-up round-off or a gap or overlap inside the tolerance (contract "Contacts").
        let offset = v3::sub(blocks.pos[ma], blocks.pos[mb]);
        let arm_b = if f.gap > scene.contacts.tolerance {
            v3::add(offset, v3::scale(n, f.gap))
        } else {
            offset
        };
        contacts.arm_b.push(arm_b);
        contacts.kn.push(law.kn);
        contacts.ks.push(law.ks);
        contacts.tan_phi.push(law.tan_phi);
        contacts
            .roundoff_gap
            .push(roundoff_gap(blocks.pos[ma], blocks.pos[mb], arm_b, f.area));
        contacts.joint.push(j);
        let m_eff = match (ma < n_free, mb < n_free) {
            (true, true) => {
                let (m1, m2) = (blocks.mass[ma], blocks.mass[mb]);
                m1 * m2 / (m1 + m2)
            }
            (true, false) => blocks.mass[ma],
            (false, true) => blocks.mass[mb],
            (false, false) => unreachable!("fixed-fixed contacts are never built"),
        };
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
            if f.gap < 0.0 {
                elastic0 += 0.5 * kn * f.gap * f.gap;
            }
        }
        // Pad to whole lane groups with inert points.
        while lps.len() % LANES != 0 {
            lps.push([0.0; 3], 0.0);
            if strength {
                lps.cohesion.push(0.0);
                lps.tension.push(0.0);
            }
            if zc > 0.0 {
                lps.cn.push(0.0);
                lps.cs.push(0.0);
            }
        }
        contacts.lp_start.push(lps.len() as u32);
    }
    crate::memory::memtrace("lumped points built, faces released");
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

    // Gather lists: each free block's contacts in contact order.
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
    blocks.gather_start = counts;
    blocks.gather = gather;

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

    crate::memory::memtrace("gather lists built");
    let plan = StepPlan {
        rotation: scene.control.rotation,
        cohesion: any_strength,
        contact_damping: zc > 0.0,
        mass_damping: scene.control.damping.mass > 0.0,
        sliding_flags: true,
        strength_loss: StrengthLoss::SlipOrOpen,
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
        },
        plan,
        ids,
        fixed,
        model_index,
        joint_names,
        joint_contacts,
        joint_laws,
        initial_elastic_energy: elastic0,
        length_scale,
        warnings,
        order,
        generated: None,
    };
    if let Some(dt) = mass_damping_dt {
        built.set_time_step(scene.control.damping.mass, dt);
    }
    Ok(built)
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
        if self.model.mass_damping.is_empty() {
            self.build_damping(0.0, dt);
        }
        self.plan = StepPlan::full();
    }

    /// Builds the mass-damping matrices for damping ratio `zeta` and step `dt` (no-op when
    /// `zeta` is 0).
    pub fn set_time_step(&mut self, zeta: f64, dt: f64) {
        if zeta <= 0.0 {
            self.model.mass_damping.clear();
            return;
        }
        self.build_damping(zeta, dt);
    }

    fn build_damping(&mut self, zeta: f64, dt: f64) {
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
        let mats = (0..n_free)
            .map(|s| {
                DampingMatrices::new(
                    m.blocks.mass[s],
                    &set_up_inertia(&m.blocks, s),
                    &kt[s],
                    &kr[s],
                    zeta,
                    dt,
                )
            })
            .collect();
        self.model.mass_damping = mats;
    }
}

/// World inertia tensor of free block `s` at set-up, R0·diag(I)·R0ᵀ, kg·m² (not stored: a
/// million blocks would keep 72 MB for the damping matrices' set-up alone).
fn set_up_inertia(b: &BlockState, s: usize) -> Matrix3<f64> {
    let r = Matrix3::from_row_slice(&v3::q_to_mat(b.quat0[s]));
    r * Matrix3::from_diagonal(&Vector3::from(b.inertia[s])) * r.transpose()
}

/// Warns where a free block resting on a single face would stand on moments but its lumped
/// points put its weight outside their support (see [`crate::contact::support`]).
fn support_warnings(
    faces: &[crate::contact::ContactFace],
    props: &[crate::geometry::MassProperties],
    fixed: &[bool],
    ids: &[String],
    scene: &Scene,
    warnings: &mut Vec<String>,
) {
    use crate::contact::support::{classify, Support};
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
        let verdict = classify(
            &f.polygon,
            f.normal,
            &lumped_points(&f.polygon, scene.contacts.lp_rule, scene.contacts.lp_refine),
            scene.contacts.lp_rule,
            props[s].centroid,
            g,
        );
        if let Some(Support::OnlyInsideFace(fix)) = verdict {
            let cure = match fix {
                Some(r) => format!("contacts.lp_refine >= {r} resolves it"),
                None => "no lp_refine up to 5 resolves it".to_string(),
            };
            warnings.push(format!(
                "block \"{}\": its weight acts inside its contact face with \"{}\" but outside the support of the face's lumped points, so the LP model topples where the exact block would stand on moments; {cure}",
                ids[s], ids[other]
            ));
        }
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

/// Hands the heap pages freed with the polyhedra (a million small allocations for a 100³
/// grid, ~1 GB) back to the operating system before the model's large arrays are touched, so
/// that the set-up's peak memory is the contact faces plus the model, not plus that garbage.
/// glibc keeps freed small chunks resident otherwise; other allocators need nothing.
fn release_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: malloc_trim only returns free pages of the allocator's own heap.
    unsafe {
        libc::malloc_trim(0);
    }
}
