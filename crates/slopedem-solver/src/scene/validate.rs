//! Value checks of a deserialised scene. Each failure names the JSON path and says what is
//! wrong; the first failure is returned.

use super::{BlockSpec, ContactsSpec, Control, JointSpec, LpRule, Scene, SceneError, StopMode};
use crate::geometry::{ConvexPolyhedron, PolyhedronError, Vec3};
use std::collections::{BTreeSet, HashSet};

type R = Result<(), SceneError>;

fn err(path: impl Into<String>, msg: impl Into<String>) -> SceneError {
    SceneError::invalid(path, msg)
}

pub(super) fn finite(path: &str, x: f64) -> R {
    if x.is_finite() {
        Ok(())
    } else {
        Err(err(path, "must be a finite number"))
    }
}

pub(super) fn positive(path: &str, x: f64) -> R {
    finite(path, x)?;
    if x > 0.0 {
        Ok(())
    } else {
        Err(err(path, format!("must be > 0, got {x}")))
    }
}

pub(super) fn non_negative(path: &str, x: f64) -> R {
    finite(path, x)?;
    if x >= 0.0 {
        Ok(())
    } else {
        Err(err(path, format!("must be >= 0, got {x}")))
    }
}

pub(super) fn finite3(path: &str, v: &[f64; 3]) -> R {
    for (i, x) in v.iter().enumerate() {
        finite(&format!("{path}[{i}]"), *x)?;
    }
    Ok(())
}

/// Largest `lp_refine` accepted: 4^5 = 1024 LPs per triangle is already far past useful.
pub const MAX_LP_REFINE: u32 = 5;

pub(super) fn validate(scene: &Scene) -> R {
    if scene.version != 1 {
        return Err(err(
            "version",
            format!("only version 1 is supported, got {}", scene.version),
        ));
    }
    finite3("gravity", &scene.gravity)?;
    if scene.materials.is_empty() {
        return Err(err("materials", "at least one material is needed"));
    }
    for (name, m) in &scene.materials {
        let p = format!("materials.{name}.density");
        positive(&p, m.density)?;
        if !m.density.is_normal() {
            return Err(err(
                p,
                format!("{:e} is subnormal: block masses would vanish and the solver's mass matrices become singular", m.density),
            ));
        }
    }
    if scene.joints.is_empty() {
        return Err(err("joints", "at least one joint is needed"));
    }
    for (name, j) in &scene.joints {
        validate_joint(&format!("joints.{name}"), j)?;
    }
    match (&scene.blocks, &scene.slope) {
        (Some(_), Some(_)) => {
            return Err(err("slope", "give either blocks or slope, not both"));
        }
        (None, None) => return Err(err("blocks", "missing: give blocks or slope")),
        (Some(blocks), None) => validate_blocks(scene, blocks)?,
        (None, Some(slope)) => {
            if !scene.materials.contains_key(&slope.material) {
                return Err(err(
                    "slope.material",
                    format!("unknown material \"{}\"", slope.material),
                ));
            }
            if !scene.joints.contains_key(&slope.intact) {
                return Err(err(
                    "slope.intact",
                    format!("unknown joint \"{}\"", slope.intact),
                ));
            }
            for (i, s) in slope.joint_sets.iter().enumerate() {
                if !scene.joints.contains_key(&s.joint) {
                    return Err(err(
                        format!("slope.joint_sets[{i}].joint"),
                        format!("unknown joint \"{}\"", s.joint),
                    ));
                }
            }
            for (i, p) in slope.planes.iter().enumerate() {
                if !scene.joints.contains_key(&p.joint) {
                    return Err(err(
                        format!("slope.planes[{i}].joint"),
                        format!("unknown joint \"{}\"", p.joint),
                    ));
                }
            }
            // The slope form's static checks (domain, profile, orientations, spacings) run here,
            // at submit, not only when the worker cuts the slope (issue 19, item 10).
            crate::slope::check_slope(scene, slope)?;
        }
    }
    validate_contacts(scene, &scene.contacts)?;
    validate_control(&scene.control)?;
    if let Some(loads) = &scene.loads {
        super::loads::validate(scene, loads)?;
    }
    Ok(())
}

fn validate_joint(path: &str, j: &JointSpec) -> R {
    let p = format!("{path}.friction_deg");
    finite(&p, j.friction_deg)?;
    if !(0.0..90.0).contains(&j.friction_deg) {
        return Err(err(
            p,
            format!(
                "friction angle must be in [0, 90) degrees, got {}",
                j.friction_deg
            ),
        ));
    }
    non_negative(&format!("{path}.cohesion"), j.cohesion)?;
    non_negative(&format!("{path}.tensile_strength"), j.tensile_strength)?;
    let forms = [
        j.kn.is_some() || j.ks.is_some(),
        j.wave.is_some(),
        j.rock.is_some(),
        j.infill.is_some(),
    ];
    let n = forms.iter().filter(|x| **x).count();
    if n == 0 {
        return Err(err(
            path,
            "no stiffness given: give kn and ks, or one of wave, rock, infill",
        ));
    }
    if n > 1 {
        return Err(err(
            path,
            "give exactly one stiffness form: kn/ks, wave, rock or infill",
        ));
    }
    if j.kn.is_some() || j.ks.is_some() {
        let kn =
            j.kn.ok_or_else(|| err(format!("{path}.kn"), "missing (ks is given)"))?;
        let ks =
            j.ks.ok_or_else(|| err(format!("{path}.ks"), "missing (kn is given)"))?;
        positive(&format!("{path}.kn"), kn)?;
        non_negative(&format!("{path}.ks"), ks)?;
    }
    if let Some(w) = &j.wave {
        positive(&format!("{path}.wave.vp"), w.vp)?;
        non_negative(&format!("{path}.wave.vs"), w.vs)?;
        positive(&format!("{path}.wave.block_size"), w.block_size)?;
    }
    if let Some(r) = &j.rock {
        positive(&format!("{path}.rock.young"), r.young)?;
        positive(&format!("{path}.rock.block_size"), r.block_size)?;
        positive(&format!("{path}.rock.joint_kn"), r.joint_kn)?;
        non_negative(&format!("{path}.rock.ks_ratio"), r.ks_ratio)?;
    }
    if let Some(f) = &j.infill {
        positive(&format!("{path}.infill.young"), f.young)?;
        positive(&format!("{path}.infill.infill_young"), f.infill_young)?;
        positive(
            &format!("{path}.infill.infill_thickness"),
            f.infill_thickness,
        )?;
        positive(&format!("{path}.infill.block_size"), f.block_size)?;
        non_negative(&format!("{path}.infill.ks_ratio"), f.ks_ratio)?;
    }
    Ok(())
}

fn validate_blocks(scene: &Scene, blocks: &[BlockSpec]) -> R {
    if blocks.is_empty() {
        return Err(err("blocks", "at least one block is needed"));
    }
    let mut ids = HashSet::new();
    let mut centroids = Vec::with_capacity(blocks.len());
    for (i, b) in blocks.iter().enumerate() {
        let path = format!("blocks[{i}]");
        if b.id.is_empty() {
            return Err(err(format!("{path}.id"), "must not be empty"));
        }
        if !ids.insert(b.id.as_str()) {
            return Err(err(
                format!("{path}.id"),
                format!("duplicate block id \"{}\"", b.id),
            ));
        }
        if !scene.materials.contains_key(&b.material) {
            return Err(err(
                format!("{path}.material"),
                format!("unknown material \"{}\"", b.material),
            ));
        }
        let solid = block_polyhedron(&path, b)?;
        let props = massive_enough(&path, &solid, scene.materials[&b.material].density)?;
        centroids.push((props.centroid, props.volume.cbrt()));
        for (name, v) in [
            ("velocity", &b.velocity),
            ("angular_velocity", &b.angular_velocity),
        ] {
            if let Some(v) = v {
                let p = format!("{path}.{name}");
                finite3(&p, v)?;
                if b.fixed && v.iter().any(|x| *x != 0.0) {
                    return Err(err(p, "a fixed block cannot be given a velocity"));
                }
            }
        }
    }
    if blocks.iter().all(|b| b.fixed) {
        return Err(err("blocks", "every block is fixed: nothing would move"));
    }
    reject_coincident(blocks, &centroids)
}

/// Rejects two blocks whose centroids (nearly) coincide with one inside the other: coincident or
/// heavily overlapping blocks, which make the set-up's contact search quadratic (issue 19,
/// item 4). A hash grid of the centroids, so it costs O(n), with a few candidates per block; it
/// never rejects blocks that do not overlap (the centroid of one lies inside the other), but it
/// does not find every overlap: only those whose centroids are within 1% of the smaller
/// block's size.
fn reject_coincident(blocks: &[BlockSpec], centroids: &[(Vec3, f64)]) -> R {
    use std::collections::HashMap;
    const SHARE: f64 = 0.01;
    const CANDIDATES: usize = 8;
    let smallest = centroids.iter().map(|c| c.1).fold(f64::INFINITY, f64::min);
    let h = SHARE * smallest;
    if !(h.is_normal() && h > 0.0) {
        return Ok(());
    }
    let cell = |p: &Vec3| -> Option<[i64; 3]> {
        let q = [p.x / h, p.y / h, p.z / h];
        q.iter().all(|x| x.abs() < 1e15).then(|| {
            [
                q[0].floor() as i64,
                q[1].floor() as i64,
                q[2].floor() as i64,
            ]
        })
    };
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::with_capacity(centroids.len());
    for (i, (c, size)) in centroids.iter().enumerate() {
        let Some(k) = cell(c) else { continue };
        let mut looked = 0;
        'cells: for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let Some(others) = grid.get(&[k[0] + dx, k[1] + dy, k[2] + dz]) else {
                        continue;
                    };
                    for &j in others {
                        looked += 1;
                        if looked > CANDIDATES {
                            break 'cells;
                        }
                        let (cj, sj) = centroids[j];
                        if (c - cj).norm() > SHARE * size.min(sj) {
                            continue;
                        }
                        let other = block_polyhedron(&format!("blocks[{j}]"), &blocks[j])?;
                        let depth = other
                            .faces
                            .iter()
                            .map(|f| f.offset - f.normal.dot(c))
                            .fold(f64::INFINITY, f64::min);
                        if depth > 0.0 {
                            return Err(err(
                                format!("blocks[{i}]"),
                                format!(
                                    "block \"{}\" coincides with or heavily overlaps blocks[{j}] (\"{}\"): its centroid lies inside it, {:.3e} m from its centroid",
                                    blocks[i].id,
                                    blocks[j].id,
                                    (c - cj).norm()
                                ),
                            ));
                        }
                    }
                }
            }
        }
        grid.entry(k).or_default().push(i);
    }
    Ok(())
}

/// The block's mass and every principal moment of inertia must be normal positive numbers:
/// a vanishing one makes the mass matrix M (and M + hC/2) singular.
fn massive_enough(
    path: &str,
    solid: &ConvexPolyhedron,
    density: f64,
) -> Result<crate::geometry::MassProperties, SceneError> {
    let props = solid.mass_properties();
    let mass = density * props.volume;
    let inertia = props.inertia * density;
    let smallest = inertia.symmetric_eigenvalues().min();
    if !mass.is_normal() || !smallest.is_normal() || smallest <= 0.0 {
        return Err(err(
            path,
            format!(
                "mass {mass:e} kg and smallest moment of inertia {smallest:e} kg·m² (density × size): \
                 both must be normal positive numbers, or the block's mass matrix is singular"
            ),
        ));
    }
    Ok(props)
}

/// Builds the polyhedron of a block spec (box or polyhedron), with errors at `path`.
pub fn block_polyhedron(path: &str, b: &BlockSpec) -> Result<ConvexPolyhedron, SceneError> {
    match (&b.box_, &b.polyhedron) {
        (Some(_), Some(_)) => Err(err(path, "give either box or polyhedron, not both")),
        (None, None) => Err(err(path, "missing shape: give box or polyhedron")),
        (Some(bx), None) => {
            let p = format!("{path}.box");
            finite3(&format!("{p}.center"), &bx.center)?;
            for (k, s) in bx.size.iter().enumerate() {
                positive(&format!("{p}.size[{k}]"), *s)?;
            }
            let rot = match &bx.rotation {
                None => nalgebra::UnitQuaternion::identity(),
                Some(r) => {
                    finite3(&format!("{p}.rotation.axis"), &r.axis)?;
                    finite(&format!("{p}.rotation.angle_deg"), r.angle_deg)?;
                    let axis = Vec3::from(r.axis);
                    let norm = axis.norm();
                    if norm == 0.0 || !norm.is_finite() {
                        return Err(err(
                            format!("{p}.rotation.axis"),
                            "must not be the zero vector",
                        ));
                    }
                    nalgebra::UnitQuaternion::from_axis_angle(
                        &nalgebra::Unit::new_unchecked(axis / norm),
                        r.angle_deg.to_radians(),
                    )
                }
            };
            Ok(ConvexPolyhedron::cuboid(
                Vec3::from(bx.center),
                Vec3::from(bx.size),
                rot,
            ))
        }
        (None, Some(ph)) => {
            let p = format!("{path}.polyhedron");
            for (k, v) in ph.vertices.iter().enumerate() {
                finite3(&format!("{p}.vertices[{k}]"), v)?;
            }
            let verts: Vec<Vec3> = ph.vertices.iter().map(|v| Vec3::from(*v)).collect();
            ConvexPolyhedron::new(verts, ph.faces.clone()).map_err(|e| match e {
                PolyhedronError::Vertex { index, message } => {
                    err(format!("{p}.vertices[{index}]"), message)
                }
                PolyhedronError::Face { index, message } => {
                    err(format!("{p}.faces[{index}]"), message)
                }
                PolyhedronError::Solid { message } => err(p.clone(), message),
            })
        }
    }
}

fn validate_contacts(scene: &Scene, c: &ContactsSpec) -> R {
    if !scene.joints.contains_key(&c.joint) {
        return Err(err(
            "contacts.joint",
            format!(
                "unknown joint \"{}\" (joints are: {})",
                c.joint,
                scene.joints.keys().cloned().collect::<Vec<_>>().join(", ")
            ),
        ));
    }
    non_negative("contacts.tolerance", c.tolerance)?;
    non_negative("contacts.max_gap", c.max_gap)?;
    if c.lp_refine > MAX_LP_REFINE {
        return Err(err(
            "contacts.lp_refine",
            format!("must be 0 to {MAX_LP_REFINE}, got {}", c.lp_refine),
        ));
    }
    if c.lp_rule == LpRule::CornerMidpoint && c.lp_refine > 0 {
        return Err(err(
            "contacts.lp_refine",
            "lp_refine applies to the triangle_centroid rule only; use 0 with corner_midpoint",
        ));
    }
    let ids: BTreeSet<&str> = scene
        .blocks
        .iter()
        .flatten()
        .map(|b| b.id.as_str())
        .collect();
    let mut seen = HashSet::new();
    for (i, p) in c.pairs.iter().enumerate() {
        let path = format!("contacts.pairs[{i}]");
        if scene.blocks.is_some() {
            for (k, id) in [("a", &p.a), ("b", &p.b)] {
                if !ids.contains(id.as_str()) {
                    return Err(err(
                        format!("{path}.{k}"),
                        format!("unknown block \"{id}\""),
                    ));
                }
            }
        }
        if p.a == p.b {
            return Err(err(
                format!("{path}.b"),
                "a block cannot be paired with itself",
            ));
        }
        if !scene.joints.contains_key(&p.joint) {
            return Err(err(
                format!("{path}.joint"),
                format!("unknown joint \"{}\"", p.joint),
            ));
        }
        let key = if p.a < p.b {
            (p.a.as_str(), p.b.as_str())
        } else {
            (p.b.as_str(), p.a.as_str())
        };
        if !seen.insert(key) {
            return Err(err(
                path,
                format!("pair \"{}\"–\"{}\" is listed twice", p.a, p.b),
            ));
        }
    }
    Ok(())
}

fn validate_control(c: &Control) -> R {
    positive("control.duration", c.duration)?;
    if c.max_steps == 0 {
        return Err(err("control.max_steps", "must be >= 1"));
    }
    if let Some(dt) = c.dt {
        positive("control.dt", dt)?;
    }
    finite("control.dt_factor", c.dt_factor)?;
    if !(c.dt_factor > 0.0 && c.dt_factor <= 0.3) {
        return Err(err(
            "control.dt_factor",
            format!("must be in (0, 0.3], got {}", c.dt_factor),
        ));
    }
    non_negative("control.damping.mass", c.damping.mass)?;
    non_negative("control.damping.contact", c.damping.contact)?;
    if c.damping.mass > 10.0 {
        return Err(err(
            "control.damping.mass",
            "must be at most 10 (a fraction of critical)",
        ));
    }
    if c.damping.contact > 1.0 {
        return Err(err(
            "control.damping.contact",
            "must be at most 1 (a fraction of critical; more makes the explicit scheme unstable)",
        ));
    }
    match c.stop.mode {
        StopMode::None => {}
        StopMode::NonslidingEnergy => positive("control.stop.tolerance", c.stop.tolerance)?,
        StopMode::RelativeChange => positive("control.stop.epsilon", c.stop.epsilon)?,
    }
    if c.record_every == 0 {
        return Err(err("control.record_every", "must be >= 1"));
    }
    if let Some(w) = c.max_wall_seconds {
        positive("control.max_wall_seconds", w)?;
    }
    if let Some(f) = &c.fos {
        positive("control.fos.tolerance", f.tolerance)?;
        positive("control.fos.min", f.min)?;
        positive("control.fos.max", f.max)?;
        if f.max <= f.min {
            return Err(err(
                "control.fos.max",
                "must be greater than control.fos.min",
            ));
        }
        if f.max_trials < 2 {
            return Err(err(
                "control.fos.max_trials",
                "must be >= 2 (the search starts by trying control.fos.min and control.fos.max)",
            ));
        }
        positive("control.fos.failure_displacement", f.failure_displacement)?;
    }
    Ok(())
}
