//! Limit equilibrium of the removable bodies (module docs of [`super`], `blocks` and
//! `summary`), with the scene's loads (contract 1.1 §2): the applied force on a body is its
//! weight, plus its mass times the seismic acceleration, minus ∫u dA·n over its contact faces
//! (water pushes it away from each neighbour), plus the tension of every bolt that ties it to
//! another body (its pretension along the bar: an active bolt, as Hoek–Bray's T), plus the
//! applied forces on its blocks. Each factor is also given for the weight alone.

use super::report::{AppliedLoads, BodyReport, Direction, MinFactor, Summary, Surface};
use super::{dip_of, governing_mode, trend_plunge, MAX_LISTED};
use crate::assembly::Assembly;
use crate::geometry::Vec3;
use crate::loads::{bolt_blocks, seismic_acceleration, JointWater};
use crate::scene::Scene;
use crate::slope::FaceSource;
use std::collections::BTreeMap;

/// One contact face of a body, seen from the body.
#[derive(Clone, Copy)]
pub(super) struct BodyFace {
    /// Outward unit normal (from the body into the neighbour).
    pub(super) n: Vec3,
    pub(super) area: f64,
    pub(super) tan_phi: f64,
    pub(super) cohesion: f64,
    pub(super) source: FaceSource,
    pub(super) joint: usize,
}

/// The governing mode of a removable body.
pub(super) struct Mode {
    pub(super) factor: f64,
    pub(super) s: Vec3,
    /// (orientation group, normal force) of the bearing orientations.
    pub(super) bearing: Vec<(usize, f64)>,
    pub(super) drive: f64,
    pub(super) cohesive: f64,
    pub(super) frictional: f64,
}

/// A contact face between blocks `a` and `b` (normal from a into b), with its water force.
struct LeFace {
    a: usize,
    b: usize,
    normal: Vec3,
    area: f64,
    joint: usize,
    source: FaceSource,
    water: f64,
}

/// The faces of the assembly: the slope form's joint faces (fixed pairs included), or the
/// contact faces of explicit blocks with the water integrated over their polygons.
fn le_faces(scene: &Scene, g: &Assembly) -> Vec<LeFace> {
    if let Some(s) = &g.slope {
        return s
            .faces
            .iter()
            .map(|f| LeFace {
                a: f.a,
                b: f.b,
                normal: f.normal,
                area: f.area,
                joint: f.joint as usize,
                source: f.source,
                water: f.water,
            })
            .collect();
    }
    let water = JointWater::of(scene);
    g.contacts
        .iter()
        .zip(&g.joints)
        .map(|(c, &j)| LeFace {
            a: c.a,
            b: c.b,
            normal: c.normal,
            area: c.area,
            joint: j as usize,
            source: FaceSource::Contact,
            water: water.as_ref().map_or(0.0, |w| w.force_on(j, &c.polygon)),
        })
        .collect()
}

fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

/// The body (root block) of every block: blocks joined by bonded `intact` faces in the slope
/// form (when the intact joint has cohesion or tensile strength), each block its own body
/// otherwise.
fn body_roots(scene: &Scene, g: &Assembly, faces: &[LeFace]) -> Vec<usize> {
    let n = g.polyhedra.len();
    let glue_joint = scene.slope.as_ref().and_then(|slope| {
        let j = scene.joints.get(&slope.intact)?;
        (j.cohesion > 0.0 || j.tensile_strength > 0.0)
            .then(|| scene.joints.keys().position(|k| *k == slope.intact))
            .flatten()
    });
    let mut parent: Vec<usize> = (0..n).collect();
    for f in faces {
        if Some(f.joint) == glue_joint {
            let (ra, rb) = (find(&mut parent, f.a), find(&mut parent, f.b));
            if ra != rb {
                parent[ra.max(rb)] = ra.min(rb);
            }
        }
    }
    (0..n).map(|i| find(&mut parent, i)).collect()
}

/// The loads on the bodies besides their weight, found once for the assembly.
struct SceneLoads {
    seismic: Vec3,
    /// (block, force) of each applied force.
    forces: Vec<(usize, Vec3)>,
    /// (head block, anchor block, pretension along the bar from head to anchor) of each bolt.
    bolts: Vec<(usize, usize, Vec3)>,
    any: bool,
}

impl SceneLoads {
    fn of(scene: &Scene, g: &Assembly) -> Result<SceneLoads, String> {
        let mut out = SceneLoads {
            seismic: Vec3::from(seismic_acceleration(scene)),
            forces: Vec::new(),
            bolts: Vec::new(),
            any: false,
        };
        let Some(loads) = &scene.loads else {
            return Ok(out);
        };
        out.any = !loads.is_empty();
        let index: BTreeMap<&str, usize> = g
            .ids
            .iter()
            .enumerate()
            .map(|(i, s)| (s.as_str(), i))
            .collect();
        for f in &loads.forces {
            if let Some(&i) = index.get(f.block.as_str()) {
                out.forces.push((i, Vec3::from(f.force)));
            }
        }
        let ends = bolt_blocks(loads, &g.polyhedra, &g.ids).map_err(|e| e.to_string())?;
        for (b, [h, a]) in loads.bolts.iter().zip(ends) {
            let d = Vec3::from(b.anchor) - Vec3::from(b.head);
            out.bolts.push((h, a, d.normalize() * b.pretension));
        }
        Ok(out)
    }

    /// The loads on body `r` of mass `mass` with faces `faces` (`roots`: every block's body).
    fn on(&self, r: usize, mass: f64, faces: &[(Vec3, f64)], roots: &[usize]) -> AppliedLoads {
        let water: Vec3 = faces.iter().map(|(n, u)| -n * *u).sum();
        let forces: Vec3 = self
            .forces
            .iter()
            .filter(|(i, _)| roots[*i] == r)
            .map(|(_, f)| *f)
            .sum();
        let mut bolts = Vec3::zeros();
        for &(h, a, t) in &self.bolts {
            match (roots[h] == r, roots[a] == r) {
                (true, false) => bolts += t,
                (false, true) => bolts -= t,
                _ => {}
            }
        }
        AppliedLoads {
            water: water.into(),
            seismic: (self.seismic * mass).into(),
            bolts: bolts.into(),
            forces: forces.into(),
        }
    }
}

/// Limit equilibrium of every removable body: the `blocks` list and the `summary`.
pub(super) fn limit_equilibrium(
    scene: &Scene,
    g: &Assembly,
) -> Result<(Vec<BodyReport>, Summary), String> {
    let faces = le_faces(scene, g);
    let root = body_roots(scene, g, &faces);
    let loads = SceneLoads::of(scene, g)?;
    let n = g.polyhedra.len();
    let mut members: BTreeMap<usize, Vec<usize>> = Default::default();
    for (i, &r) in root.iter().enumerate() {
        members.entry(r).or_default().push(i);
    }
    let mut fixed_body = vec![false; n];
    for (i, &r) in root.iter().enumerate() {
        fixed_body[r] |= g.fixed[i];
    }
    let mut faces_of: BTreeMap<usize, Vec<usize>> = Default::default();
    for (k, f) in faces.iter().enumerate() {
        let (ra, rb) = (root[f.a], root[f.b]);
        if ra != rb {
            faces_of.entry(ra).or_default().push(k);
            faces_of.entry(rb).or_default().push(k);
        }
    }
    let free_blocks = g.fixed.iter().filter(|f| !**f).count();
    let mut bodies = 0usize;
    let mut found: Vec<BodyReport> = Vec::new();
    for (&r, blocks) in &members {
        if fixed_body[r] {
            continue;
        }
        bodies += 1;
        let body_faces: Vec<(BodyFace, f64)> = faces_of
            .get(&r)
            .map(|ks| {
                ks.iter()
                    .map(|&k| body_face(scene, &faces[k], root[faces[k].a] == r))
                    .collect()
            })
            .unwrap_or_default();
        if let Some(b) = body_report(scene, g, &loads, r, blocks, &body_faces, &root) {
            found.push(b);
        }
    }
    found.sort_by(|a, b| a.factor.total_cmp(&b.factor));
    let count = |m: &str| found.iter().filter(|b| b.mode == m).count();
    let (planar, wedge, falling) = (count("planar"), count("wedge"), count("falling"));
    let removable = found.len();
    let min_factor = found.first().map(|v| MinFactor {
        blocks: v.blocks.clone(),
        factor: v.factor,
        factor_without_loads: v.factor_without_loads,
        mode: v.mode.clone(),
    });
    found.truncate(MAX_LISTED);
    let summary = Summary {
        bodies,
        falling,
        free_blocks,
        listed: found.len(),
        min_factor,
        planar,
        removable,
        wedge,
    };
    Ok((found, summary))
}

/// A face of body `r` (`on_a`: the body holds the face's block a), with its water force.
fn body_face(scene: &Scene, f: &LeFace, on_a: bool) -> (BodyFace, f64) {
    let j = scene.joints.values().nth(f.joint).expect("joint index");
    let face = BodyFace {
        n: if on_a { f.normal } else { -f.normal },
        area: f.area,
        tan_phi: j.friction_deg.to_radians().tan(),
        cohesion: j.cohesion,
        source: f.source,
        joint: f.joint,
    };
    (face, f.water)
}

/// The report of body `r` (blocks `blocks`), or `None` when it is locked or weightless.
fn body_report(
    scene: &Scene,
    g: &Assembly,
    loads: &SceneLoads,
    r: usize,
    blocks: &[usize],
    faces: &[(BodyFace, f64)],
    roots: &[usize],
) -> Option<BodyReport> {
    let volume: f64 = blocks
        .iter()
        .map(|&i| g.polyhedra[i].mass_properties().volume)
        .sum();
    let mass: f64 = blocks
        .iter()
        .map(|&i| g.density[i] * g.polyhedra[i].mass_properties().volume)
        .sum();
    let weight = Vec3::from(scene.gravity) * mass;
    if weight.norm() == 0.0 {
        return None;
    }
    let water: Vec<(Vec3, f64)> = faces.iter().map(|(f, u)| (f.n, *u)).collect();
    let applied = loads.on(r, mass, &water, roots);
    let total = weight
        + Vec3::from(applied.water)
        + Vec3::from(applied.seismic)
        + Vec3::from(applied.bolts)
        + Vec3::from(applied.forces);
    let body_faces: Vec<BodyFace> = faces
        .iter()
        .map(|(f, _)| BodyFace {
            n: f.n,
            area: f.area,
            tan_phi: f.tan_phi,
            cohesion: f.cohesion,
            source: f.source,
            joint: f.joint,
        })
        .collect();
    let (mode, groups) = governing_mode(&body_faces, &total)?;
    let without = loads
        .any
        .then(|| governing_mode(&body_faces, &weight).map(|(m, _)| m.factor))
        .flatten();
    let kind = match mode.bearing.len() {
        0 => "falling",
        1 => "planar",
        _ => "wedge",
    };
    let joint_names: Vec<&String> = scene.joints.keys().collect();
    let surfaces = mode
        .bearing
        .iter()
        .map(|&(gi, force)| surface(&groups[gi], &body_faces, &joint_names, force))
        .collect();
    let (trend, plunge) = trend_plunge(&mode.s);
    Some(BodyReport {
        blocks: blocks.iter().map(|&i| g.ids[i].clone()).collect(),
        cohesive_force: mode.cohesive,
        direction: Direction {
            plunge_deg: plunge,
            trend_deg: trend,
        },
        driving_force: mode.drive,
        factor: mode.factor,
        factor_without_loads: without,
        friction_only_factor: (mode.drive > 0.0).then(|| mode.frictional / mode.drive),
        frictional_force: mode.frictional,
        loads: loads.any.then_some(applied),
        mode: kind.to_string(),
        surfaces,
        volume,
        weight: weight.norm(),
    })
}

/// One bearing orientation of a body's mode.
fn surface(group: &[usize], faces: &[BodyFace], joint_names: &[&String], force: f64) -> Surface {
    let members: Vec<&BodyFace> = group.iter().map(|&f| &faces[f]).collect();
    let mut sources: Vec<String> = members.iter().map(|f| f.source.label()).collect();
    sources.sort();
    sources.dedup();
    let mut joints: Vec<String> = members
        .iter()
        .map(|f| joint_names[f.joint].clone())
        .collect();
    joints.sort();
    joints.dedup();
    // The bearing surface's own upward normal is the body's −n.
    let (dip, dd) = dip_of(&-members[0].n);
    Surface {
        area: members.iter().map(|f| f.area).sum(),
        dip_deg: dip,
        dip_direction_deg: dd,
        joints,
        normal_force: force,
        sources,
    }
}
