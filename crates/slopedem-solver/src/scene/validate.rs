//! Value checks of a deserialised scene. Each failure names the JSON path and says what is
//! wrong; the first failure is returned.

use super::{
    BlockSpec, BoxSpec, ContactsSpec, Control, JointSpec, LpRule, Scene, SceneError, StopMode,
};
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
    if let Some(h) = &scene.control.history {
        let ids: Option<Vec<String>> = scene
            .blocks
            .as_ref()
            .map(|b| b.iter().map(|b| b.id.clone()).collect());
        super::history::validate(h, ids.as_deref())?;
    }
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
        if let Some(d) = &b.deformable {
            validate_deformable(&format!("{path}.deformable"), b, d)?;
        }
        centroids.push((props.centroid, solid.aabb()));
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
    deformable_limits(scene, blocks)?;
    reject_coincident(blocks, &centroids, scene.contacts.tolerance)
}

/// A deformable block (contract 1.1 §7): a free box with rock moduli and an indentation the
/// 25-point masses can match ([`crate::deformable::MAX_INDENT`]).
fn validate_deformable(path: &str, b: &BlockSpec, d: &super::DeformableSpec) -> R {
    if b.box_.is_none() {
        return Err(err(
            path,
            "only a box block can be deformable (the seed's 25-point system is a parallelepiped)",
        ));
    }
    if b.fixed {
        return Err(err(
            path,
            "a fixed block never moves, so it cannot deform: drop deformable or fixed",
        ));
    }
    positive(&format!("{path}.young"), d.young)?;
    let nu = d.poisson;
    finite(&format!("{path}.poisson"), nu)?;
    if !(0.0..0.5).contains(&nu) {
        return Err(err(
            format!("{path}.poisson"),
            format!("must be in [0, 0.5), got {nu}"),
        ));
    }
    let eta = d.indent;
    let max = crate::deformable::MAX_INDENT;
    finite(&format!("{path}.indent"), eta)?;
    if !(0.0..=max).contains(&eta) {
        return Err(err(
            format!("{path}.indent"),
            format!("must be in [0, {max}], got {eta}: further in, no point masses match the block's moment of inertia"),
        ));
    }
    Ok(())
}

/// What deformable blocks cannot be combined with yet, named at its path: the equilibrium
/// start, water pressure, and point loads on a deformable block (bolts are checked at set-up,
/// where their blocks are found).
fn deformable_limits(scene: &Scene, blocks: &[BlockSpec]) -> R {
    let deformable: HashSet<&str> = blocks
        .iter()
        .filter(|b| b.deformable.is_some())
        .map(|b| b.id.as_str())
        .collect();
    if deformable.is_empty() {
        return Ok(());
    }
    if scene.control.initial == Some(super::Initial::Equilibrium) {
        return Err(err(
            "control.initial",
            "the equilibrium start does not model the internal springs of deformable blocks yet: use \"at_rest\" (the default for a scene with deformable blocks)",
        ));
    }
    let Some(loads) = &scene.loads else {
        return Ok(());
    };
    if loads.water.is_some() {
        return Err(err(
            "loads.water",
            "water pressure on deformable blocks is not modelled yet",
        ));
    }
    for (i, f) in loads.forces.iter().enumerate() {
        if deformable.contains(f.block.as_str()) {
            return Err(err(
                format!("loads.forces[{i}].block"),
                format!(
                    "\"{}\" is deformable: point loads on deformable blocks are not modelled yet",
                    f.block
                ),
            ));
        }
    }
    Ok(())
}

/// Rejects two blocks where the centroid of one lies inside the other (deeper than
/// `tolerance`): coincident, nested or heavily (partly) overlapping blocks, which make the
/// set-up's contact search quadratic (issue 19, item 4) and the run meaningless. It never
/// rejects blocks that do not overlap (a convex block's centroid is interior to it).
///
/// The blocks' bounding boxes are binned into a uniform grid (cells the median box extent,
/// grown until the boxes cover at most 32 cells per block, as the contact search's broad
/// phase); each block's centroid is tested against the blocks whose boxes cover its cell, at
/// most [`OVERLAP_CANDIDATES`] of them. So it costs O(n log n), and finds every such overlap
/// but where more than that many boxes crowd one cell (where the first candidates overlap
/// anyway). Shallow overlaps (neither centroid inside the other) pass; they crowd no cell.
fn reject_coincident(blocks: &[BlockSpec], info: &[(Vec3, (Vec3, Vec3))], tolerance: f64) -> R {
    let Some(grid) = CentroidGrid::new(info) else {
        return Ok(());
    };
    for (i, (c, _)) in info.iter().enumerate() {
        let key = grid.key(grid.cell(c));
        let start = grid.entries.partition_point(|e| e.0 < key);
        let candidates = grid.entries[start..]
            .iter()
            .take_while(|e| e.0 == key)
            .map(|e| e.1 as usize)
            .filter(|&j| j != i && contains(&info[j].1, c))
            .take(OVERLAP_CANDIDATES);
        for j in candidates {
            let other = block_polyhedron(&format!("blocks[{j}]"), &blocks[j])?;
            if depth_inside(&other, c) > tolerance.max(0.0) {
                let (hi, lo) = (i.max(j), i.min(j));
                return Err(err(
                    format!("blocks[{hi}]"),
                    format!(
                        "block \"{}\" coincides with or heavily overlaps blocks[{lo}] (\"{}\"): the centroid of \"{}\" lies inside \"{}\", {:.3e} m from its centroid",
                        blocks[hi].id,
                        blocks[lo].id,
                        blocks[i].id,
                        blocks[j].id,
                        (c - info[j].0).norm()
                    ),
                ));
            }
        }
    }
    Ok(())
}

fn contains(b: &(Vec3, Vec3), p: &Vec3) -> bool {
    (0..3).all(|k| b.0[k] <= p[k] && p[k] <= b.1[k])
}

/// The bounding boxes of the blocks binned into a uniform grid: (cell key, block), sorted.
struct CentroidGrid {
    origin: Vec3,
    cell: f64,
    entries: Vec<(u64, u32)>,
}

impl CentroidGrid {
    const BITS: u32 = 21;
    const MAX: i64 = (1 << Self::BITS) - 1;

    fn new(info: &[(Vec3, (Vec3, Vec3))]) -> Option<CentroidGrid> {
        let mut lo = Vec3::repeat(f64::INFINITY);
        let mut hi = Vec3::repeat(f64::NEG_INFINITY);
        for (_, b) in info {
            lo = lo.inf(&b.0);
            hi = hi.sup(&b.1);
        }
        let span = (hi - lo).max();
        let mut ext: Vec<f64> = info.iter().map(|(_, b)| (b.1 - b.0).max()).collect();
        let mid = ext.len() / 2;
        let (_, median, _) = ext.select_nth_unstable_by(mid, f64::total_cmp);
        let mut g = CentroidGrid {
            origin: lo,
            cell: median.max(span / (Self::MAX - 2) as f64),
            entries: Vec::new(),
        };
        if !(g.cell.is_normal() && span.is_finite()) {
            return None;
        }
        let limit = 32.0 * info.len() as f64 + 4096.0;
        while info.iter().map(|(_, b)| g.cells_of(b)).sum::<f64>() > limit {
            g.cell *= 2.0;
        }
        for (i, (_, b)) in info.iter().enumerate() {
            let (l, h) = (g.cell(&b.0), g.cell(&b.1));
            for z in l[2]..=h[2] {
                for y in l[1]..=h[1] {
                    for x in l[0]..=h[0] {
                        g.entries.push((g.key([x, y, z]), i as u32));
                    }
                }
            }
        }
        g.entries.sort_unstable();
        Some(g)
    }

    fn cell(&self, p: &Vec3) -> [i64; 3] {
        [0, 1, 2]
            .map(|k| (((p[k] - self.origin[k]) / self.cell).floor() as i64).clamp(0, Self::MAX))
    }

    fn cells_of(&self, b: &(Vec3, Vec3)) -> f64 {
        let (l, h) = (self.cell(&b.0), self.cell(&b.1));
        (0..3).map(|k| (h[k] - l[k] + 1) as f64).product()
    }

    fn key(&self, c: [i64; 3]) -> u64 {
        c[0] as u64 | (c[1] as u64) << Self::BITS | (c[2] as u64) << (2 * Self::BITS)
    }
}

/// Candidates examined per block by [`reject_coincident`].
const OVERLAP_CANDIDATES: usize = 16;

/// How deep `p` lies inside `solid`, m (negative: outside).
fn depth_inside(solid: &ConvexPolyhedron, p: &Vec3) -> f64 {
    solid
        .faces
        .iter()
        .map(|f| f.offset - f.normal.dot(p))
        .fold(f64::INFINITY, f64::min)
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

/// The rotation of a box (box frame → world), with errors at `path` (the box's own path).
pub fn box_rotation(path: &str, bx: &BoxSpec) -> Result<nalgebra::UnitQuaternion<f64>, SceneError> {
    let Some(r) = &bx.rotation else {
        return Ok(nalgebra::UnitQuaternion::identity());
    };
    finite3(&format!("{path}.rotation.axis"), &r.axis)?;
    finite(&format!("{path}.rotation.angle_deg"), r.angle_deg)?;
    let axis = Vec3::from(r.axis);
    let norm = axis.norm();
    if norm == 0.0 || !norm.is_finite() {
        return Err(err(
            format!("{path}.rotation.axis"),
            "must not be the zero vector",
        ));
    }
    Ok(nalgebra::UnitQuaternion::from_axis_angle(
        &nalgebra::Unit::new_unchecked(axis / norm),
        r.angle_deg.to_radians(),
    ))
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
            let rot = box_rotation(&p, bx)?;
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
