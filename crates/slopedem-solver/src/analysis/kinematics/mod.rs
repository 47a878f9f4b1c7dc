//! Kinematic and limit-equilibrium check of a slope scene (issue 7, part 3): Markland's tests
//! of the joint orientations against the slope faces, and the Hoek–Bray factor of safety
//! (cohesion and friction, dry) of every removable planar block and wedge that the generated
//! slope actually contains. Pure: no I/O, no dynamics; the lead puts the value into the result
//! as `kinematics`, beside `fos`.
//!
//! [`kinematics`] returns `None` for a scene without `slope`, else a JSON object:
//!
//! - `faces`: the segments of the ground profile inside the domain (see
//!   [`crate::slope::profile_segments`]) that are not level: `{"index", "from", "to",
//!   "dip_deg", "dip_direction_deg"}`. `index` counts segments along the clipped profile;
//!   `from`/`to` are (x, z) in the slope's frame; the dip direction is that of the outward
//!   normal, degrees clockwise from north (world).
//! - `planes`: every joint orientation of the slope form, `{"source", "joint", "dip_deg",
//!   "dip_direction_deg", "friction_deg", "cohesion"}`; `source` is `joint_sets[i]` or
//!   `planes[i]`, strength from the named joint. Persistence is not considered here.
//! - `lateral_limits_deg`: `{"planar": 20, "toppling": 30}`, the limits used below.
//! - `planar`, `wedge`, `toppling`: Markland's tests, one entry per distinct face orientation
//!   (`faces` lists the indices of the faces that share it, `face_dip_deg`,
//!   `face_dip_direction_deg` its orientation) and plane (or pair of planes). Gravity is taken
//!   along −z for these (dips are from the horizontal).
//!   - `planar` (`plane`: a source): `daylights` (plane dip < face dip), `steeper_than_friction`
//!     (plane dip > φ), `lateral_deg` (angle between the dip directions) and
//!     `within_lateral_limit` (≤ 20°); `possible` when all three hold.
//!   - `wedge` (`planes`: two sources of different orientation): `trend_deg`, `plunge_deg` of
//!     the line of intersection (downward); `apparent_face_dip_deg`, the face's dip in the
//!     line's trend (null when the line trends away from the face); `daylights` (0 < plunge <
//!     apparent face dip); `friction_deg` = the smaller φ of the two planes and
//!     `steeper_than_friction` (plunge > it); `possible` when both hold. Beyond Markland:
//!     `sliding_on`, from the normal reactions of a block sliding along the line (Hocking's
//!     test): `"both"`, or the source of the one plane that stays in contact (the wedge then
//!     slides on that plane alone); and `friction_only_factor`, the Hoek–Bray wedge factor
//!     (N_A·tan φ_A + N_B·tan φ_B)/(W·sin ψ_i) when both planes are in contact, else null.
//!   - `toppling` (`plane`: a source; flexural and block toppling): `into_face_deg`, the angle
//!     between the plane's dip direction and the direction opposite the face's;
//!     `dips_into_face` (≤ 30°); `goodman_bray` = (90° − dip) + φ and `steep_enough`
//!     (goodman_bray < face dip); `possible` when both hold.
//! - `possible`: `{"planar", "wedge", "toppling"}`, each the list of sources (pairs for
//!   wedges) for which some face's test is possible.
//! - `blocks`: limit equilibrium of the removable bodies of the generated slope, lowest factor
//!   first, at most [`MAX_LISTED`]. A body is a free generated block, or several glued by
//!   `intact` faces when the `intact` joint has cohesion or tensile strength (a bonded
//!   construction cut or rock bridge is not a release surface); a body glued to a fixed block
//!   is fixed. Its neighbours are held fixed (single-block limit equilibrium, as RocPlane,
//!   SWedge and key-block theory). A direction s is admissible when no contact face of the body
//!   has its outward normal n with s·n > 0 (moving along s penetrates nothing); candidates are
//!   the down-dip direction of each face orientation the body bears on, the downward line of
//!   intersection of each pair, and free fall. Along s the normal reactions of the bearing
//!   orientations balance the weight's part normal to s (all ≥ 0 required); the resistance is
//!   Σ c·A over every face parallel to s plus Σ N·tan φ over the bearing faces (N shared in
//!   proportion to area: uniform normal stress); the factor is resistance / (W·s·ĝ). The mode
//!   with the lowest factor governs. Each entry: `blocks` (ids), `mode` (`planar`: one bearing
//!   orientation, FS = (cA + W cos ψ tan φ)/(W sin ψ); `wedge`: two, the Hoek–Bray wedge with
//!   cohesion; `falling`: unsupported, factor 0), `surfaces` (per bearing orientation:
//!   `sources`, `joints`, `dip_deg`, `dip_direction_deg`, `area`, `normal_force`),
//!   `volume`, `weight`, `direction` (`trend_deg`, `plunge_deg` of s), `driving_force`,
//!   `cohesive_force`, `frictional_force`, `factor`, `friction_only_factor`
//!   (frictional_force / driving_force). Forces in N, areas in m², volumes in m³.
//! - `summary`: `free_blocks`, `bodies` (free bodies), `removable`, `planar`, `wedge`,
//!   `falling`, `listed`, and `min_factor`: `{"factor", "blocks", "mode"}` of the lowest
//!   factor, or null when no body is removable.
//! - `error`: present only when the slope could not be generated (then `blocks` is empty).

use crate::assembly::Assembly;
use crate::geometry::Vec3;
use crate::scene::Scene;
use crate::slope::{dip_normal, profile_segments, FaceSource, ProfileSegment};

mod report;
pub use report::{
    AppliedLoads, BodyReport, Direction, FaceReport, KinematicsReport, LateralLimits, MinFactor,
    PlanarEntry, PlaneReport, Possible, Summary, Surface, TopplingEntry, WedgeEntry,
};

/// Planar sliding: the plane's dip direction within this of the face's, degrees.
pub const PLANAR_LATERAL_LIMIT_DEG: f64 = 20.0;
/// Toppling: the plane's dip direction within this of the direction opposite the face's.
pub const TOPPLING_LATERAL_LIMIT_DEG: f64 = 30.0;
/// At most this many bodies are listed in `blocks` (the lowest factors).
pub const MAX_LISTED: usize = 100;
/// A direction s is parallel to a face when |s·n| is below this (and penetrates it above).
const PARALLEL: f64 = 1e-7;
/// Faces whose dips and dip directions agree within this (degrees) share their tests; a line
/// of intersection plunging less than this is level (it cannot daylight or drive a wedge).
const ORIENTATION_TOLERANCE_DEG: f64 = 1e-6;

/// The kinematic and limit-equilibrium report of a slope scene (module doc), or `None` when
/// the scene has no `slope`. Cuts the slope itself; a run uses [`report`] on the assembly
/// it already has.
pub fn kinematics(scene: &Scene) -> Option<KinematicsReport> {
    scene.slope.as_ref()?;
    match crate::slope::generate(scene) {
        Ok(assembly) => report(scene, &assembly),
        Err(e) => Some(with_limit_equilibrium(markland(scene)?, Err(e.to_string()))),
    }
}

/// The kinematic and limit-equilibrium report (module doc) of a slope scene's assembly (as
/// [`crate::slope::generate`] made it), or `None` when the assembly is not of a slope form.
pub fn report(scene: &Scene, assembly: &Assembly) -> Option<KinematicsReport> {
    let m = match &assembly.slope {
        Some(_) => markland(scene)?,
        None => Markland::default(),
    };
    Some(with_limit_equilibrium(
        m,
        limit_equilibrium(scene, assembly),
    ))
}

/// Markland's tests: the report without its limit equilibrium (empty, the default, for a
/// scene of explicit blocks: no slope faces or joint sets to test).
#[derive(Default)]
struct Markland {
    faces: Vec<FaceReport>,
    planes: Vec<PlaneReport>,
    planar: Vec<PlanarEntry>,
    wedge: Vec<WedgeEntry>,
    toppling: Vec<TopplingEntry>,
    possible: Possible,
}

/// The whole report: Markland's tests and the limit equilibrium's `blocks` and `summary`, or
/// its `error`.
fn with_limit_equilibrium(
    m: Markland,
    le: Result<(Vec<BodyReport>, Summary), String>,
) -> KinematicsReport {
    let (blocks, summary, error) = match le {
        Ok((blocks, summary)) => (blocks, Some(summary), None),
        Err(e) => (Vec::new(), None, Some(e)),
    };
    KinematicsReport {
        blocks,
        error,
        faces: m.faces,
        lateral_limits_deg: LateralLimits {
            planar: PLANAR_LATERAL_LIMIT_DEG,
            toppling: TOPPLING_LATERAL_LIMIT_DEG,
        },
        planar: m.planar,
        planes: m.planes,
        possible: m.possible,
        summary,
        toppling: m.toppling,
        wedge: m.wedge,
    }
}

/// A face orientation shared by one or more profile segments (benches are tested once).
struct FaceOrientation {
    dip_deg: f64,
    dip_direction_deg: f64,
    faces: Vec<usize>,
}

/// The distinct orientations of the non-level profile segments.
fn face_orientations(faces: &[ProfileSegment]) -> Vec<FaceOrientation> {
    let mut orientations: Vec<FaceOrientation> = Vec::new();
    for f in faces {
        match orientations.iter_mut().find(|o| {
            (o.dip_deg - f.dip_deg).abs() < ORIENTATION_TOLERANCE_DEG
                && angle_diff(o.dip_direction_deg, f.dip_direction_deg) < ORIENTATION_TOLERANCE_DEG
        }) {
            Some(o) => o.faces.push(f.index),
            None => orientations.push(FaceOrientation {
                dip_deg: f.dip_deg,
                dip_direction_deg: f.dip_direction_deg,
                faces: vec![f.index],
            }),
        }
    }
    orientations
}

/// Appends `v` unless the list has it already.
fn push_unique<T: PartialEq>(list: &mut Vec<T>, v: T) {
    if !list.contains(&v) {
        list.push(v);
    }
}

/// Markland's tests of every joint orientation against every face orientation.
fn markland(scene: &Scene) -> Option<Markland> {
    let slope = scene.slope.as_ref()?;
    let faces: Vec<ProfileSegment> = profile_segments(slope)
        .into_iter()
        .filter(|s| s.dip_deg > 0.0)
        .collect();
    let planes = plane_list(scene);
    let mut m = Markland {
        faces: faces
            .iter()
            .map(|f| FaceReport {
                dip_deg: f.dip_deg,
                dip_direction_deg: f.dip_direction_deg,
                from: f.from,
                index: f.index,
                to: f.to,
            })
            .collect(),
        planes: planes.iter().map(PlaneInfo::report).collect(),
        ..Default::default()
    };
    for face in &face_orientations(&faces) {
        let (fdip, fdd) = (face.dip_deg, face.dip_direction_deg);
        for p in &planes {
            let t = planar_test(fdip, fdd, p);
            if t.possible {
                push_unique(&mut m.possible.planar, p.source.clone());
            }
            m.planar.push(t.entry(face, p));
            let t = toppling_test(fdip, fdd, p);
            if t.possible {
                push_unique(&mut m.possible.toppling, p.source.clone());
            }
            m.toppling.push(t.entry(face, p));
        }
        for (i, a) in planes.iter().enumerate() {
            for b in &planes[i + 1..] {
                if let Some(t) = wedge_test(fdip, fdd, a, b) {
                    if t.possible {
                        push_unique(&mut m.possible.wedge, [a.source.clone(), b.source.clone()]);
                    }
                    m.wedge.push(t.entry(face, a, b));
                }
            }
        }
    }
    Some(m)
}

/// A joint orientation of the slope form with the strength of its joint.
struct PlaneInfo {
    source: String,
    joint: String,
    dip_deg: f64,
    dip_direction_deg: f64,
    friction_deg: f64,
    cohesion: f64,
    /// Upward unit normal.
    normal: Vec3,
}

impl PlaneInfo {
    fn report(&self) -> PlaneReport {
        PlaneReport {
            cohesion: self.cohesion,
            dip_deg: self.dip_deg,
            dip_direction_deg: self.dip_direction_deg,
            friction_deg: self.friction_deg,
            joint: self.joint.clone(),
            source: self.source.clone(),
        }
    }
}

fn plane_list(scene: &Scene) -> Vec<PlaneInfo> {
    let slope = scene.slope.as_ref().expect("slope scene");
    let strength = |joint: &str| {
        scene
            .joints
            .get(joint)
            .map(|j| (j.friction_deg, j.cohesion))
            .unwrap_or((0.0, 0.0))
    };
    let mut out = Vec::new();
    for (i, s) in slope.joint_sets.iter().enumerate() {
        let (phi, c) = strength(&s.joint);
        out.push(PlaneInfo {
            source: FaceSource::Set(i).label(),
            joint: s.joint.clone(),
            dip_deg: s.dip_deg,
            dip_direction_deg: s.dip_direction_deg.rem_euclid(360.0),
            friction_deg: phi,
            cohesion: c,
            normal: dip_normal(s.dip_deg, s.dip_direction_deg),
        });
    }
    for (i, p) in slope.planes.iter().enumerate() {
        let (phi, c) = strength(&p.joint);
        out.push(PlaneInfo {
            source: FaceSource::Plane(i).label(),
            joint: p.joint.clone(),
            dip_deg: p.dip_deg,
            dip_direction_deg: p.dip_direction_deg.rem_euclid(360.0),
            friction_deg: phi,
            cohesion: c,
            normal: dip_normal(p.dip_deg, p.dip_direction_deg),
        });
    }
    out
}

/// |a − b| as angles, in [0, 180], degrees.
fn angle_diff(a: f64, b: f64) -> f64 {
    ((a - b + 180.0).rem_euclid(360.0) - 180.0).abs()
}

/// Trend (degrees clockwise from north) and plunge (degrees below horizontal) of `v`.
fn trend_plunge(v: &Vec3) -> (f64, f64) {
    let n = v.norm();
    let trend = v.x.atan2(v.y).to_degrees().rem_euclid(360.0);
    let plunge = (-v.z / n).clamp(-1.0, 1.0).asin().to_degrees();
    (trend, plunge)
}

/// Dip and dip direction (degrees) of a plane with unit normal `u` pointing up (a dip over
/// 90° is an overhanging surface).
fn dip_of(u: &Vec3) -> (f64, f64) {
    let dip = u.z.clamp(-1.0, 1.0).acos().to_degrees();
    let dd = u.x.atan2(u.y).to_degrees().rem_euclid(360.0);
    (dip, dd)
}

/// Markland's planar-sliding test of one plane against one face orientation.
struct PlanarTest {
    daylights: bool,
    steeper_than_friction: bool,
    lateral_deg: f64,
    within_lateral_limit: bool,
    possible: bool,
}

impl PlanarTest {
    fn entry(&self, face: &FaceOrientation, p: &PlaneInfo) -> PlanarEntry {
        PlanarEntry {
            daylights: self.daylights,
            face_dip_deg: face.dip_deg,
            face_dip_direction_deg: face.dip_direction_deg,
            faces: face.faces.clone(),
            lateral_deg: self.lateral_deg,
            plane: p.source.clone(),
            possible: self.possible,
            steeper_than_friction: self.steeper_than_friction,
            within_lateral_limit: self.within_lateral_limit,
        }
    }
}

fn planar_test(face_dip: f64, face_dd: f64, p: &PlaneInfo) -> PlanarTest {
    let daylights = p.dip_deg > 0.0 && p.dip_deg < face_dip;
    let steeper_than_friction = p.dip_deg > p.friction_deg;
    let lateral_deg = angle_diff(p.dip_direction_deg, face_dd);
    let within_lateral_limit = lateral_deg <= PLANAR_LATERAL_LIMIT_DEG;
    PlanarTest {
        daylights,
        steeper_than_friction,
        lateral_deg,
        within_lateral_limit,
        possible: daylights && steeper_than_friction && within_lateral_limit,
    }
}

/// Markland's toppling test (Goodman–Bray) of one plane against one face orientation.
struct TopplingTest {
    into_face_deg: f64,
    dips_into_face: bool,
    goodman_bray: f64,
    steep_enough: bool,
    possible: bool,
}

impl TopplingTest {
    fn entry(&self, face: &FaceOrientation, p: &PlaneInfo) -> TopplingEntry {
        TopplingEntry {
            dips_into_face: self.dips_into_face,
            face_dip_deg: face.dip_deg,
            face_dip_direction_deg: face.dip_direction_deg,
            faces: face.faces.clone(),
            goodman_bray: self.goodman_bray,
            into_face_deg: self.into_face_deg,
            plane: p.source.clone(),
            possible: self.possible,
            steep_enough: self.steep_enough,
        }
    }
}

fn toppling_test(face_dip: f64, face_dd: f64, p: &PlaneInfo) -> TopplingTest {
    let into_face_deg = angle_diff(p.dip_direction_deg, face_dd + 180.0);
    let dips_into_face = p.dip_deg > 0.0 && into_face_deg <= TOPPLING_LATERAL_LIMIT_DEG;
    let goodman_bray = (90.0 - p.dip_deg) + p.friction_deg;
    let steep_enough = goodman_bray < face_dip;
    TopplingTest {
        into_face_deg,
        dips_into_face,
        goodman_bray,
        steep_enough,
        possible: dips_into_face && steep_enough,
    }
}

/// Markland's wedge test of two planes against one face orientation.
struct WedgeTest {
    trend_deg: f64,
    plunge_deg: f64,
    apparent_face_dip_deg: Option<f64>,
    daylights: bool,
    friction_deg: f64,
    steeper_than_friction: bool,
    /// None: both planes in contact; Some(0 or 1): only plane a (0) or b (1).
    sliding_on: Option<usize>,
    friction_only_factor: Option<f64>,
    possible: bool,
}

impl WedgeTest {
    fn entry(&self, face: &FaceOrientation, a: &PlaneInfo, b: &PlaneInfo) -> WedgeEntry {
        let on = match self.sliding_on {
            None => "both".to_string(),
            Some(0) => a.source.clone(),
            Some(_) => b.source.clone(),
        };
        WedgeEntry {
            apparent_face_dip_deg: self.apparent_face_dip_deg,
            daylights: self.daylights,
            face_dip_deg: face.dip_deg,
            face_dip_direction_deg: face.dip_direction_deg,
            faces: face.faces.clone(),
            friction_deg: self.friction_deg,
            friction_only_factor: self.friction_only_factor,
            planes: [a.source.clone(), b.source.clone()],
            plunge_deg: self.plunge_deg,
            possible: self.possible,
            sliding_on: on,
            steeper_than_friction: self.steeper_than_friction,
            trend_deg: self.trend_deg,
        }
    }
}

/// Normal reactions (per unit weight) of planes with outward normals `na`, `nb` (pointing
/// from the block into each support) holding a block of weight direction `g` (unit) that
/// slides along `s` (unit, ⟂ both normals): N_a·na + N_b·nb = g − (g·s)·s.
fn wedge_reactions(na: &Vec3, nb: &Vec3, g: &Vec3, s: &Vec3) -> (f64, f64) {
    let gp = g - s * g.dot(s);
    let b = na.dot(nb);
    let det = 1.0 - b * b;
    let (ra, rb) = (gp.dot(na), gp.dot(nb));
    ((ra - b * rb) / det, (rb - b * ra) / det)
}

fn wedge_test(face_dip: f64, face_dd: f64, a: &PlaneInfo, b: &PlaneInfo) -> Option<WedgeTest> {
    let l = a.normal.cross(&b.normal);
    if l.norm() < 1e-9 {
        return None; // parallel planes make no wedge
    }
    let mut l = l.normalize();
    if l.z > 0.0 {
        l = -l;
    }
    let (trend_deg, plunge_deg) = trend_plunge(&l);
    let level = plunge_deg < ORIENTATION_TOLERANCE_DEG;
    let cos = (trend_deg - face_dd).to_radians().cos();
    let apparent =
        (!level && cos > 1e-9).then(|| (face_dip.to_radians().tan() * cos).atan().to_degrees());
    let daylights = apparent.is_some_and(|ap| plunge_deg < ap);
    let friction_deg = a.friction_deg.min(b.friction_deg);
    let steeper_than_friction = !level && plunge_deg > friction_deg;
    // The wedge lies above both planes: it bears on them along −normal (outward from it).
    let g = Vec3::new(0.0, 0.0, -1.0);
    let (na, nb) = (-a.normal, -b.normal);
    let (ra, rb) = wedge_reactions(&na, &nb, &g, &l);
    let sliding_on = match (ra >= 0.0, rb >= 0.0) {
        (true, true) => None,
        (true, false) => Some(0),
        _ => Some(1),
    };
    let drive = g.dot(&l);
    let friction_only_factor = (sliding_on.is_none() && !level).then(|| {
        (ra * a.friction_deg.to_radians().tan() + rb * b.friction_deg.to_radians().tan()) / drive
    });
    Some(WedgeTest {
        trend_deg,
        plunge_deg,
        apparent_face_dip_deg: apparent,
        daylights,
        friction_deg,
        steeper_than_friction,
        sliding_on,
        friction_only_factor,
        possible: daylights && steeper_than_friction,
    })
}

mod bodies;
use bodies::{limit_equilibrium, BodyFace, Mode};

/// The lowest-factor admissible sliding mode of a body with contact faces `faces` and weight
/// vector `w`, and the face-orientation groups (indices into `faces`); None when the body is
/// locked (no admissible direction with non-negative reactions and a positive drive).
fn governing_mode(faces: &[BodyFace], w: &Vec3) -> Option<(Mode, Vec<Vec<usize>>)> {
    let wn = w.norm();
    let ghat = w / wn;
    // Orientation groups.
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for (i, f) in faces.iter().enumerate() {
        match groups
            .iter_mut()
            .find(|g| faces[g[0]].n.dot(&f.n) > 1.0 - 1e-12)
        {
            Some(g) => g.push(i),
            None => groups.push(vec![i]),
        }
    }
    let normal = |gi: usize| faces[groups[gi][0]].n;
    let admissible = |s: &Vec3| faces.iter().all(|f| s.dot(&f.n) <= PARALLEL);

    // Free fall: nothing in the way of gravity.
    if faces.iter().all(|f| ghat.dot(&f.n) < -PARALLEL) {
        let mode = Mode {
            factor: 0.0,
            s: ghat,
            bearing: vec![],
            drive: wn,
            cohesive: 0.0,
            frictional: 0.0,
        };
        return Some((mode, groups));
    }

    let evaluate = |s: Vec3, bearing: Vec<(usize, f64)>| -> Option<Mode> {
        if !admissible(&s) {
            return None;
        }
        let drive = w.dot(&s);
        if drive <= PARALLEL * wn {
            return None;
        }
        let cohesive: f64 = faces
            .iter()
            .filter(|f| s.dot(&f.n).abs() <= PARALLEL)
            .map(|f| f.cohesion * f.area)
            .sum();
        let frictional: f64 = bearing
            .iter()
            .map(|&(gi, force)| {
                let area: f64 = groups[gi].iter().map(|&f| faces[f].area).sum();
                let ta: f64 = groups[gi]
                    .iter()
                    .map(|&f| faces[f].area * faces[f].tan_phi)
                    .sum();
                force * ta / area
            })
            .sum();
        Some(Mode {
            factor: (cohesive + frictional) / drive,
            s,
            bearing,
            drive,
            cohesive,
            frictional,
        })
    };

    let mut best: Option<Mode> = None;
    let mut consider = |m: Option<Mode>| {
        // A degenerate candidate (zero area or drive) gives no factor; it must not block others.
        if let Some(m) = m.filter(|m| m.factor.is_finite()) {
            if best.as_ref().is_none_or(|b| m.factor < b.factor) {
                best = Some(m);
            }
        }
    };
    for gi in 0..groups.len() {
        let n = normal(gi);
        let load = w.dot(&n);
        if load <= PARALLEL * wn {
            continue;
        }
        let t = w - n * load;
        if t.norm() <= PARALLEL * wn {
            continue; // a level bearing surface: no drive
        }
        consider(evaluate(t.normalize(), vec![(gi, load)]));
    }
    for ga in 0..groups.len() {
        for gb in ga + 1..groups.len() {
            let (na, nb) = (normal(ga), normal(gb));
            let l = na.cross(&nb);
            if l.norm() < 1e-6 {
                continue;
            }
            let mut s = l.normalize();
            if w.dot(&s) < 0.0 {
                s = -s;
            }
            let (ra, rb) = wedge_reactions(&na, &nb, &ghat, &s);
            if ra < 0.0 || rb < 0.0 {
                continue; // one plane lifts off: the single-plane mode covers it
            }
            consider(evaluate(s, vec![(ga, ra * wn), (gb, rb * wn)]));
        }
    }
    best.map(|m| (m, groups))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::{json, Value};

    /// The report of `sc` as JSON.
    fn kin(sc: &Scene) -> Value {
        serde_json::to_value(kinematics(sc).expect("a slope scene")).expect("serialises")
    }
    use crate::scene::parse_scene;

    const G: f64 = 9.81;
    const RHO: f64 = 2600.0;

    fn joint(phi: f64, c: f64) -> Value {
        json!({ "kn": 1e10, "ks": 5e9, "friction_deg": phi, "cohesion": c })
    }

    fn scene(slope: Value, joints: Value) -> Scene {
        let doc = json!({
            "version": 1, "gravity": [0.0, 0.0, -G],
            "materials": { "rock": { "density": RHO } },
            "joints": joints, "slope": slope,
            "contacts": { "joint": "intact" },
            "control": { "duration": 1.0 }
        });
        parse_scene(&doc.to_string()).expect("scene")
    }

    fn tan(d: f64) -> f64 {
        d.to_radians().tan()
    }

    /// The planar block of the slope-form test: a 35° plane daylighting at z = 20 in a 1.5:1
    /// face from a crest at z = 40; the sides are free.
    fn planar(phi: f64, c: f64) -> Scene {
        let xd = 20.0 + 20.0 / 1.5;
        scene(
            json!({
                "domain": { "min": [0, 0, 0], "max": [45, 20, 40] },
                "surface": [[0, 40], [20, 40], [40, 10], [60, 10]],
                "material": "rock", "intact": "intact",
                "planes": [ { "dip_deg": 35, "dip_direction_deg": 90, "through": [xd, 10, 20], "joint": "bedding" } ],
                "fixed": { "bottom": true, "back": true, "sides": false },
            }),
            json!({ "bedding": joint(phi, c), "intact": { "kn": 1e10, "ks": 5e9, "friction_deg": 45, "cohesion": 1e6, "tensile_strength": 1e6 } }),
        )
    }

    #[test]
    fn planar_block_factor_is_the_rocplane_formula() {
        let psi = 35f64.to_radians();
        let xd = 20.0 + 20.0 / 1.5;
        let xt = xd - 20.0 / psi.tan();
        // Triangle (xt, 40), (20, 40), (xd, 20) extruded over 20 m; base from (xt, 40) to (xd, 20).
        let v = 0.5 * (20.0 - xt) * 20.0 * 20.0;
        let w = RHO * G * v;
        let a = ((xd - xt).powi(2) + 400.0f64).sqrt() * 20.0;
        for (phi, c) in [(30.0, 0.0), (30.0, 3e4), (40.0, 1e5)] {
            let k = kin(&planar(phi, c));
            let expect = (c * a + w * psi.cos() * tan(phi)) / (w * psi.sin());
            let b = &k["blocks"][0];
            assert_eq!(k["summary"]["removable"], 1, "{k:#}");
            assert_eq!(b["mode"], "planar");
            let got = b["factor"].as_f64().unwrap();
            assert!((got - expect).abs() < 1e-9 * expect, "{got} vs {expect}");
            assert!((b["volume"].as_f64().unwrap() - v).abs() < 1e-9 * v);
            let s = &b["surfaces"][0];
            assert!((s["area"].as_f64().unwrap() - a).abs() < 1e-9 * a);
            assert!((s["dip_deg"].as_f64().unwrap() - 35.0).abs() < 1e-9);
            assert!((s["dip_direction_deg"].as_f64().unwrap() - 90.0).abs() < 1e-9);
            assert_eq!(s["sources"][0], "planes[0]");
            assert!((b["direction"]["plunge_deg"].as_f64().unwrap() - 35.0).abs() < 1e-9);
            assert!((b["direction"]["trend_deg"].as_f64().unwrap() - 90.0).abs() < 1e-9);
            assert_eq!(k["summary"]["min_factor"]["factor"], b["factor"]);
            // Markland: the plane daylights in the 56.3° face; possible when φ < 35°.
            let t = &k["planar"][0];
            assert_eq!(t["daylights"], true);
            assert_eq!(t["possible"], phi < 35.0);
            assert_eq!(
                k["possible"]["planar"].as_array().unwrap().len(),
                usize::from(phi < 35.0)
            );
        }
    }

    /// Upward unit normal from dip and dip direction, written out again for the tests.
    fn up(dip: f64, dd: f64) -> Vec3 {
        let (d, a) = (dip.to_radians(), dd.to_radians());
        Vec3::new(a.sin() * d.sin(), a.cos() * d.sin(), d.cos())
    }

    /// Hoek & Bray's friction-only wedge factors A and B (Rock Slope Engineering, dry):
    /// FS = A·tan φ_A + B·tan φ_B with A = (cos ψ_a − cos ψ_b·cos θ)/(sin ψ_i·sin² θ),
    /// B = (cos ψ_b − cos ψ_a·cos θ)/(sin ψ_i·sin² θ), θ the angle between the normals.
    fn hoek_bray_ab(dip_a: f64, dd_a: f64, dip_b: f64, dd_b: f64) -> (f64, f64, f64, f64) {
        let (na, nb) = (up(dip_a, dd_a), up(dip_b, dd_b));
        let mut l = na.cross(&nb).normalize();
        if l.z > 0.0 {
            l = -l;
        }
        let plunge = (-l.z).asin();
        let trend = l.x.atan2(l.y).to_degrees().rem_euclid(360.0);
        let ct = na.dot(&nb);
        let s2 = 1.0 - ct * ct;
        let (ca, cb) = (dip_a.to_radians().cos(), dip_b.to_radians().cos());
        let a = (ca - cb * ct) / (plunge.sin() * s2);
        let b = (cb - ca * ct) / (plunge.sin() * s2);
        (a, b, trend, plunge.to_degrees())
    }

    /// 3DEC's sliding wedge: joints 40/130 and 60/220 through a point half way up a face that
    /// faces 160° (x_azimuth_deg), so that their line of intersection daylights.
    fn wedge(phi_a: f64, phi_b: f64, c_a: f64, c_b: f64) -> (Scene, Vec3) {
        let az = 160f64.to_radians();
        let xa = Vec3::new(az.sin(), az.cos(), 0.0);
        let q = xa * 25.0 + Vec3::new(0.0, 0.0, 25.0);
        let sc = scene(
            json!({
                "domain": { "min": [0, -30, 0], "max": [60, 30, 40] },
                "surface": [[0, 40], [20, 40], [30, 10], [60, 10]],
                "material": "rock", "intact": "intact", "x_azimuth_deg": 160.0,
                "planes": [
                    { "dip_deg": 40, "dip_direction_deg": 130, "through": [q.x, q.y, q.z], "joint": "ja" },
                    { "dip_deg": 60, "dip_direction_deg": 220, "through": [q.x, q.y, q.z], "joint": "jb" }
                ],
            }),
            json!({ "ja": joint(phi_a, c_a), "jb": joint(phi_b, c_b),
                    "intact": { "kn": 1e10, "ks": 5e9, "friction_deg": 45, "cohesion": 1e6, "tensile_strength": 1e6 } }),
        );
        (sc, q)
    }

    /// The point where three planes n·x = d meet.
    fn meet(p: [(Vec3, f64); 3]) -> Vec3 {
        let m = nalgebra::Matrix3::from_rows(&[
            p[0].0.transpose(),
            p[1].0.transpose(),
            p[2].0.transpose(),
        ]);
        m.try_inverse().unwrap() * Vec3::new(p[0].1, p[1].1, p[2].1)
    }

    #[test]
    fn wedge_factor_is_hoek_bray_with_and_without_cohesion() {
        let (a_, b_, trend, plunge) = hoek_bray_ab(40.0, 130.0, 60.0, 220.0);
        // The wedge tetrahedron, from the four planes that bound it: joint A, joint B, the
        // face (through local (20, 40) and (30, 10)) and the crest z = 40.
        let az = 160f64.to_radians();
        let xa = Vec3::new(az.sin(), az.cos(), 0.0);
        let (_, q) = wedge(30.0, 30.0, 0.0, 0.0);
        let (na, nb) = (up(40.0, 130.0), up(60.0, 220.0));
        let nf = (xa * 30.0 + Vec3::new(0.0, 0.0, 10.0)).normalize();
        let pf = xa * 20.0 + Vec3::new(0.0, 0.0, 40.0);
        let (pa, pb, pfc, pc) = (
            (na, na.dot(&q)),
            (nb, nb.dot(&q)),
            (nf, nf.dot(&pf)),
            (Vec3::z(), 40.0),
        );
        let v_af = meet([pa, pfc, pc]);
        let v_bf = meet([pb, pfc, pc]);
        let v_ab = meet([pa, pb, pc]);
        let tri = |p: Vec3, r: Vec3, s: Vec3| 0.5 * (r - p).cross(&(s - p)).norm();
        let area_a = tri(q, v_af, v_ab);
        let area_b = tri(q, v_bf, v_ab);
        let vol = ((v_af - q).cross(&(v_bf - q)).dot(&(v_ab - q))).abs() / 6.0;
        let w = RHO * G * vol;
        let psi_i = plunge.to_radians();
        for (phi_a, phi_b, c_a, c_b) in [
            (30.0, 30.0, 0.0, 0.0),
            (35.0, 25.0, 0.0, 0.0),
            (30.0, 28.0, 2e4, 5e4),
        ] {
            let (sc, _) = wedge(phi_a, phi_b, c_a, c_b);
            let k = kin(&sc);
            assert_eq!(k["summary"]["removable"], 1, "{:#}", k["summary"]);
            let b = &k["blocks"][0];
            assert_eq!(b["mode"], "wedge");
            assert!((b["volume"].as_f64().unwrap() - vol).abs() < 1e-9 * vol);
            // Hoek–Bray with cohesion: (c_A·A_A + c_B·A_B)/(W sin ψ_i) + A tan φ_A + B tan φ_B.
            let expect = (c_a * area_a + c_b * area_b) / (w * psi_i.sin())
                + a_ * tan(phi_a)
                + b_ * tan(phi_b);
            let got = b["factor"].as_f64().unwrap();
            assert!((got - expect).abs() < 1e-9 * expect, "{got} vs {expect}");
            let d = &b["direction"];
            assert!((d["trend_deg"].as_f64().unwrap() - trend).abs() < 1e-6);
            assert!((d["plunge_deg"].as_f64().unwrap() - plunge).abs() < 1e-6);
            // Markland on the 71.6° face: the line daylights; the friction-only factor is A + B
            // scaled as above.
            let t = &k["wedge"][0];
            assert_eq!(t["daylights"], true);
            assert_eq!(t["sliding_on"], "both");
            let fo = a_ * tan(phi_a) + b_ * tan(phi_b);
            assert!((t["friction_only_factor"].as_f64().unwrap() - fo).abs() < 1e-9 * fo);
            assert_eq!(t["possible"], plunge > phi_a.min(phi_b));
        }
        // Trend and plunge of the 3DEC wedge's line of intersection.
        assert!(
            (trend - 155.85).abs() < 0.01 && (plunge - 37.06).abs() < 0.01,
            "{trend} {plunge}"
        );
    }

    #[test]
    fn toppling_test_is_goodman_bray() {
        // A 80° face dipping east; joints 75/270 (into the face) with φ 30: (90 − 75) + 30 = 45
        // < 80, possible; 50/270: 40 + 30 = 70 < 80 possible; 30/270: 60 + 30 = 90 > 80, not.
        // 75/200 dips 70° off the direction opposite the face: outside the lateral limit.
        let sets = [(75.0, 270.0), (50.0, 270.0), (30.0, 270.0), (75.0, 200.0)];
        let js: Vec<Value> = sets
            .iter()
            .map(|&(d, dd)| json!({ "dip_deg": d, "dip_direction_deg": dd, "spacing": 5.0, "joint": "j" }))
            .collect();
        let sc = scene(
            json!({
                "domain": { "min": [0, 0, 0], "max": [40, 10, 30] },
                "surface": [[0, 30], [15, 30], [15.0 + 20.0 / tan(80.0), 10], [40, 10]],
                "material": "rock", "intact": "intact", "joint_sets": js,
            }),
            json!({ "j": joint(30.0, 0.0), "intact": joint(45.0, 1e6) }),
        );
        let k = kin(&sc);
        let faces = k["faces"].as_array().unwrap();
        assert_eq!(faces.len(), 1);
        assert!((faces[0]["dip_deg"].as_f64().unwrap() - 80.0).abs() < 1e-9);
        assert_eq!(faces[0]["dip_direction_deg"], 90.0);
        let t = k["toppling"].as_array().unwrap();
        let expect = [true, true, false, false];
        for (i, (&(dip, _), e)) in sets.iter().zip(expect).enumerate() {
            assert_eq!(t[i]["possible"], e, "set {i}: {}", t[i]);
            let gb = t[i]["goodman_bray"].as_f64().unwrap();
            assert!((gb - (90.0 - dip + 30.0)).abs() < 1e-12);
        }
        assert!((t[3]["into_face_deg"].as_f64().unwrap() - 70.0).abs() < 1e-9);
        assert_eq!(
            k["possible"]["toppling"],
            json!(["joint_sets[0]", "joint_sets[1]"])
        );
        // None of them dips out of the face: no planar sliding.
        assert_eq!(k["possible"]["planar"], json!([]));
    }

    #[test]
    fn planar_lateral_limit_and_no_slope_gives_none() {
        // A plane striking 25° off the face's strike: dip direction 115 vs face 90.
        let mut sc = planar(20.0, 0.0);
        sc.slope.as_mut().unwrap().planes[0].dip_direction_deg = 115.0;
        let k = kin(&sc);
        let t = &k["planar"][0];
        assert!((t["lateral_deg"].as_f64().unwrap() - 25.0).abs() < 1e-9);
        assert_eq!(t["within_lateral_limit"], false);
        assert_eq!(t["possible"], false);
        sc.slope = None;
        assert!(kinematics(&sc).is_none());
    }
}
