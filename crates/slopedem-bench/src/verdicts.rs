//! The verdict sweep of `slopedem bench stability --verdicts` (issue 12): every
//! verdict-bearing case at kn = 1e6 … 1e15 Pa/m (ks = kn/2) and block sizes 0.1, 1, 10 and
//! 100 m, each verdict checked against its formula, written to docs/stability-verdicts.md.
//!
//! Cases (a cube of edge L unless said; g 9.81, ρ 2600; time scaled with sqrt(L/g)):
//! - `sliding`: on 30°, φ 20°, from equilibrium, 0.5·sqrt(L) s: flagged, and the distance
//!   within 1% of ½·g·(sin θ − tan φ·cos θ)·t²;
//! - `sticking`: on 30°, φ 35°, from equilibrium, undamped, 0.5·sqrt(L) s: never flagged,
//!   moved less than 1e-6·L;
//! - `toppling`: an L×L×2L column on φ 80°, lp_refine 3 (the LP model's threshold is
//!   atan((1 − 1/24)·b/h)), 10% below and above it, 2·sqrt(L) s: stands (turns less than
//!   0.02 rad, 1.1°), topples (turns more than 0.5 rad); the cell carries either run's
//!   warnings (below kn 1e9 the standing column's elastic rocking has no equilibrium, and the
//!   result says so);
//! - `planar_fos`: a L×L×L/50 slab on 30°, φ 20°, cohesion for a limit-equilibrium factor of
//!   1.3: the strength-reduction factor within 1%;
//! - `wedge_fos`: a tetrahedral wedge of edge L along the line of intersection of two fixed
//!   joint planes, 40/130 and 60/220 (3DEC's sliding wedge), φ 40° on both, no cohesion: the
//!   strength-reduction factor within 1% of Hoek–Bray's (A + B)·tan φ = 1.27, A and B computed
//!   here from the planes' orientations (not by the solver's limit equilibrium);
//! - `stack_fos`: five stacked cubes on a base, φ 30°: stable at every trial factor (the
//!   factor is `fos.max`);
//! - `hanging_fos`: an L×L×L/20 slab bonded under a fixed roof, gravity 45° off its normal,
//!   c = 3·τ and t = 10·σt: the factor within 1% of (c − tan φ·σt)/τ = 2.42.

use super::harness::run_value;
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use slopedem_solver::dynamics::v3::{cross, dot};
use std::fmt::Write as _;
use std::time::Instant;

const G: f64 = 9.81;
const RHO: f64 = 2600.0;

/// The joint stiffnesses of the sweep, Pa/m.
pub const KN: [f64; 10] = [1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15];
/// A column that turned less than this, rad, stands (above the elastic tilt of soft joints).
const STANDS: f64 = 0.02;
/// A column that turned more than this, rad, toppled.
const TOPPLES: f64 = 0.5;

/// The block sizes of the sweep, m.
pub const SIZES: [f64; 4] = [0.1, 1.0, 10.0, 100.0];

/// One cell: a case at one kn and size.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Cell {
    /// Case name.
    pub case: String,
    /// kn, Pa/m.
    pub kn: f64,
    /// Block size, m.
    pub size: f64,
    /// What the run said (outcome, flag, factor).
    pub verdict: String,
    /// Whether the verdict is the right one.
    pub right: bool,
    /// The measured number (distance, factor, rotation), when the case has one.
    pub value: Option<f64>,
    /// Its reference.
    pub exact: Option<f64>,
    /// Relative error, when the case has a number.
    pub error: Option<f64>,
    /// Steps (summed over a search's trials).
    pub steps: u64,
    /// Wall time, s.
    pub wall_seconds: f64,
    /// The result's warnings that say a cell cannot be right ([`untrusted`]).
    pub warnings: Vec<String>,
}

fn gravity(theta_deg: f64) -> [f64; 3] {
    let t = theta_deg.to_radians();
    [G * t.sin(), 0.0, -G * t.cos()]
}

fn joint(kn: f64, phi: f64) -> Value {
    json!({"kn": kn, "ks": kn / 2.0, "friction_deg": phi})
}

/// A block of `size` (x, y, z) on a wide fixed base, gravity tilted by `theta_deg`.
fn on_base(size: [f64; 3], theta_deg: f64, joint: Value, control: Value, refine: u32) -> Value {
    let w = 40.0 * size[0].max(size[1]);
    let t = size[2].max(size[0]);
    json!({
        "version": 1, "label": "verdict sweep",
        "gravity": gravity(theta_deg),
        "materials": {"rock": {"density": RHO}},
        "joints": {"default": joint},
        "blocks": [
            {"id": "base", "material": "rock", "fixed": true,
             "box": {"center": [0.0, 0.0, -t / 2.0], "size": [w, w, t]}},
            {"id": "b1", "material": "rock",
             "box": {"center": [0.0, 0.0, size[2] / 2.0], "size": size}}
        ],
        "contacts": {"lp_refine": refine},
        "control": control,
    })
}

/// Whether a result warning says the result cannot be trusted: joints too soft for the
/// contact model, an equilibrium settling beyond the failure threshold, a factor of safety
/// whose trials fail by elastic displacement, a block whose elastic rocking on soft joints
/// has no equilibrium where the rigid block stands (each says "cannot be trusted").
pub fn untrusted(w: &str) -> bool {
    w.contains("cannot be trusted")
}

fn warnings_of(r: &slopedem_solver::result::ResultDoc) -> Vec<String> {
    r.diagnostics
        .warnings
        .iter()
        .filter(|w| untrusted(w))
        .cloned()
        .collect()
}

fn b1(
    r: &slopedem_solver::result::ResultDoc,
) -> anyhow::Result<&slopedem_solver::result::BlockResult> {
    super::harness::block(r, "b1")
}

#[allow(clippy::too_many_arguments)]
fn cell(
    case: &str,
    kn: f64,
    size: f64,
    verdict: String,
    right: bool,
    value: Option<f64>,
    exact: Option<f64>,
    r: &slopedem_solver::result::ResultDoc,
    wall: f64,
) -> Cell {
    let steps = r
        .fos
        .as_ref()
        .map_or(r.steps, |f| f.trials.iter().map(|t| t.steps).sum());
    Cell {
        case: case.into(),
        kn,
        size,
        verdict,
        right,
        value,
        exact,
        error: value.zip(exact).map(|(v, e)| ((v - e) / e).abs()),
        steps,
        wall_seconds: wall,
        warnings: warnings_of(r),
    }
}

fn sliding(kn: f64, l: f64) -> anyhow::Result<Cell> {
    let t = 0.5 * l.sqrt();
    let v = on_base(
        [l; 3],
        30.0,
        joint(kn, 20.0),
        json!({"duration": t, "record_every": 100, "initial": "equilibrium"}),
        0,
    );
    let (r, wall) = run_value(&v)?;
    let b = b1(&r)?;
    let th = 30f64.to_radians();
    let exact = 0.5 * G * (th.sin() - 20f64.to_radians().tan() * th.cos()) * r.time * r.time;
    let x = b.displacement[0];
    let ok = b.sliding && ((x - exact) / exact).abs() < 0.01;
    let verdict = format!("{}, flagged {}", r.outcome.as_str(), b.sliding);
    Ok(cell(
        "sliding",
        kn,
        l,
        verdict,
        ok,
        Some(x),
        Some(exact),
        &r,
        wall,
    ))
}

fn sticking(kn: f64, l: f64) -> anyhow::Result<Cell> {
    let v = on_base(
        [l; 3],
        30.0,
        joint(kn, 35.0),
        json!({"duration": 0.5 * l.sqrt(), "record_every": 100, "initial": "equilibrium"}),
        0,
    );
    let (r, wall) = run_value(&v)?;
    let b = b1(&r)?;
    let d = b.displacement.iter().map(|x| x * x).sum::<f64>().sqrt();
    let ok = !b.sliding && b.first_sliding_step.is_none() && d < 1e-6 * l;
    let verdict = format!(
        "moved {:.1e}·L, flagged {}",
        d / l,
        b.first_sliding_step.is_some()
    );
    Ok(cell("sticking", kn, l, verdict, ok, None, None, &r, wall))
}

fn toppling(kn: f64, l: f64) -> anyhow::Result<Cell> {
    // The LP model's threshold with lp_refine 3: tan θc = (1 − 1/24)·b/h, b/h = 1/2.
    let crit = ((1.0 - 1.0 / 24.0) * 0.5f64).atan().to_degrees();
    let mut turns = Vec::new();
    let (mut wall, mut steps) = (0.0, 0u64);
    let mut last = None;
    let mut warnings: Vec<String> = Vec::new();
    for theta in [0.9 * crit, 1.1 * crit] {
        let v = on_base(
            [l, l, 2.0 * l],
            theta,
            joint(kn, 80.0),
            json!({"duration": 2.0 * l.sqrt(), "record_every": 200, "initial": "equilibrium",
                   "damping": {"contact": 0.1}}),
            3,
        );
        let (r, w) = run_value(&v)?;
        wall += w;
        steps += r.steps;
        let rot = b1(&r)?.rotation.iter().map(|x| x * x).sum::<f64>().sqrt();
        turns.push(rot);
        for w in warnings_of(&r) {
            if !warnings.contains(&w) {
                warnings.push(w);
            }
        }
        last = Some(r);
    }
    let r = last.expect("two runs");
    // Stands: turned less than STANDS (the elastic tilt of the softest joints is ~1e-2 rad);
    // topples: turned more than TOPPLES by the end.
    let ok = turns[0] < STANDS && turns[1] > TOPPLES;
    let verdict = format!(
        "turns {:.1e} rad at 0.9·θc, {:.2} rad at 1.1·θc",
        turns[0], turns[1]
    );
    let mut c = cell("toppling", kn, l, verdict, ok, None, None, &r, wall);
    c.steps = steps;
    // Either run's warning says the cell cannot be right (the soft-rocking one is the
    // standing run's).
    c.warnings = warnings;
    Ok(c)
}

fn fos_control(l: f64) -> Value {
    json!({"duration": 2.0 * l.sqrt(), "record_every": 20, "analysis": "fos",
           "damping": {"contact": 0.3},
           "fos": {"tolerance": 0.005, "min": 0.5, "max": 3.0, "failure_displacement": 0.01 * l}})
}

/// Runs the factor-of-safety scene `v` and judges its factor against `exact`: right within 1%.
fn fos_cell(case: &str, kn: f64, l: f64, v: &Value, exact: f64) -> anyhow::Result<Cell> {
    let (r, wall) = run_value(v)?;
    let f = r.fos.as_ref().map_or(f64::NAN, |f| f.factor);
    let ok = ((f - exact) / exact).abs() < 0.01;
    Ok(cell(
        case,
        kn,
        l,
        format!("F = {f:.3}"),
        ok,
        Some(f),
        Some(exact),
        &r,
        wall,
    ))
}

fn planar_fos(kn: f64, l: f64) -> anyhow::Result<Cell> {
    let (psi, phi, h) = (30f64.to_radians(), 20f64.to_radians(), l / 50.0);
    let w = RHO * G * l * l * h;
    let a = l * l;
    let c = (1.3 * w * psi.sin() - w * psi.cos() * phi.tan()) / a;
    let le = (c * a + w * psi.cos() * phi.tan()) / (w * psi.sin());
    let mut j = joint(kn, 20.0);
    j["cohesion"] = json!(c);
    j["tensile_strength"] = json!(c);
    let v = on_base([l, l, h], 30.0, j, fos_control(l), 0);
    fos_cell("planar_fos", kn, l, &v, le)
}

/// The upward unit normal of a plane (the solver's convention, `slope::dip_normal`).
fn up(dip_deg: f64, dip_direction_deg: f64) -> [f64; 3] {
    let n = slopedem_solver::slope::dip_normal(dip_deg, dip_direction_deg);
    [n.x, n.y, n.z]
}

fn unit(a: [f64; 3]) -> [f64; 3] {
    let n = dot(a, a).sqrt();
    a.map(|x| x / n)
}

/// `p + s·d` for each (s, d).
fn at(p: [f64; 3], steps: &[(f64, [f64; 3])]) -> [f64; 3] {
    let mut q = p;
    for (s, d) in steps {
        for k in 0..3 {
            q[k] += s * d[k];
        }
    }
    q
}

/// A convex polyhedron spec from its vertices and faces, each face turned counter-clockwise
/// seen from outside (its Newell normal away from the vertices' mean).
fn polyhedron(vertices: &[[f64; 3]], faces: &[Vec<usize>]) -> Value {
    let n = vertices.len() as f64;
    let mid = [0, 1, 2].map(|k| vertices.iter().map(|v| v[k]).sum::<f64>() / n);
    let faces: Vec<Vec<usize>> = faces
        .iter()
        .map(|f| {
            let mut normal = [0.0; 3];
            for (i, &a) in f.iter().enumerate() {
                let (p, q) = (vertices[a], vertices[f[(i + 1) % f.len()]]);
                normal[0] += (p[1] - q[1]) * (p[2] + q[2]);
                normal[1] += (p[2] - q[2]) * (p[0] + q[0]);
                normal[2] += (p[0] - q[0]) * (p[1] + q[1]);
            }
            let out = [0, 1, 2].map(|k| vertices[f[0]][k] - mid[k]);
            let mut f = f.clone();
            if dot(normal, out) < 0.0 {
                f.reverse();
            }
            f
        })
        .collect();
    json!({"vertices": vertices, "faces": faces})
}

/// The prism over the quadrilateral `q` (in order round it), extruded by `d`.
fn prism(q: [[f64; 3]; 4], d: [f64; 3]) -> Value {
    let mut v = q.to_vec();
    v.extend(q.iter().map(|p| at(*p, &[(1.0, d)])));
    let faces = vec![
        vec![0, 1, 2, 3],
        vec![4, 5, 6, 7],
        vec![0, 1, 5, 4],
        vec![1, 2, 6, 5],
        vec![2, 3, 7, 6],
        vec![3, 0, 4, 7],
    ];
    polyhedron(&v, &faces)
}

/// Hoek & Bray's dry wedge without cohesion (Rock Slope Engineering, the wedge's factor for
/// friction only): FS = A·tan φ_A + B·tan φ_B with
/// A = (cos ψ_a − cos ψ_b·cos θ)/(sin ψ_i·sin² θ), B = (cos ψ_b − cos ψ_a·cos θ)/(sin ψ_i·sin² θ),
/// ψ_a, ψ_b the dips, ψ_i the plunge of the line of intersection, θ the angle between the
/// normals. Returns (A, B).
fn hoek_bray(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    let (na, nb) = (up(a.0, a.1), up(b.0, b.1));
    let l = unit(cross(na, nb));
    let plunge = l[2].abs().asin();
    let ct = dot(na, nb);
    let s2 = 1.0 - ct * ct;
    let (ca, cb) = (a.0.to_radians().cos(), b.0.to_radians().cos());
    (
        (ca - cb * ct) / (plunge.sin() * s2),
        (cb - ca * ct) / (plunge.sin() * s2),
    )
}

fn wedge_fos(kn: f64, l: f64) -> anyhow::Result<Cell> {
    // Planes A (40/130) and B (60/220) through the origin; the wedge {na·p ≥ 0, nb·p ≥ 0} is
    // the tetrahedron with its edge O–U (length L) on their line of intersection (O its lower
    // end) and its back face U–a–b normal to the line, a on A and b on B, L/2 from U. Each
    // fixed block is a prism under its plane's face on its own side of the other plane
    // (extruded along the other plane), so the three blocks meet only on the line.
    let (pa, pb, phi) = ((40.0, 130.0), (60.0, 220.0), 40.0);
    let (na, nb) = (up(pa.0, pa.1), up(pb.0, pb.1));
    let mut dl = unit(cross(na, nb));
    if dl[2] > 0.0 {
        dl = dl.map(|x| -x);
    }
    let mut ua = cross(na, dl);
    if dot(nb, ua) < 0.0 {
        ua = ua.map(|x| -x);
    }
    let mut ub = cross(nb, dl);
    if dot(na, ub) < 0.0 {
        ub = ub.map(|x| -x);
    }
    let o = [0.0; 3];
    let u = at(o, &[(-l, dl)]);
    let (a, b) = (at(u, &[(0.5 * l, ua)]), at(u, &[(0.5 * l, ub)]));
    let wedge = polyhedron(
        &[o, u, a, b],
        &[vec![0, 1, 2], vec![0, 1, 3], vec![0, 2, 3], vec![1, 2, 3]],
    );
    let (lo, hi) = (at(o, &[(0.5 * l, dl)]), at(u, &[(-0.5 * l, dl)]));
    let base = |s: [f64; 3], d: [f64; 3]| {
        prism(
            [lo, hi, at(hi, &[(1.5 * l, s)]), at(lo, &[(1.5 * l, s)])],
            d.map(|x| -x * l),
        )
    };
    let v = json!({
        "version": 1, "label": "verdict sweep: wedge",
        "gravity": [0.0, 0.0, -G],
        "materials": {"rock": {"density": RHO}},
        "joints": {"default": joint(kn, phi)},
        "blocks": [
            {"id": "plane_a", "material": "rock", "fixed": true, "polyhedron": base(ua, ub)},
            {"id": "plane_b", "material": "rock", "fixed": true, "polyhedron": base(ub, ua)},
            {"id": "b1", "material": "rock", "polyhedron": wedge}
        ],
        "control": fos_control(l),
    });
    let (ca, cb) = hoek_bray(pa, pb);
    let le = (ca + cb) * phi.to_radians().tan();
    fos_cell("wedge_fos", kn, l, &v, le)
}

fn stack_fos(kn: f64, l: f64) -> anyhow::Result<Cell> {
    let mut blocks = vec![json!({"id": "base", "material": "rock", "fixed": true,
        "box": {"center": [0.0, 0.0, -l / 2.0], "size": [4.0 * l, 4.0 * l, l]}})];
    for k in 0..5 {
        blocks.push(json!({"id": format!("s{k}"), "material": "rock",
            "box": {"center": [0.0, 0.0, (k as f64 + 0.5) * l], "size": [l, l, l]}}));
    }
    let v = json!({
        "version": 1, "label": "stack", "gravity": [0.0, 0.0, -G],
        "materials": {"rock": {"density": RHO}},
        "joints": {"default": joint(kn, 30.0)},
        "blocks": blocks,
        "control": fos_control(l),
    });
    let (r, wall) = run_value(&v)?;
    let f = r.fos.as_ref();
    let max = 3.0;
    let ok = f.is_some_and(|f| f.bracket == [max, max]);
    let verdict = match f {
        Some(f) if f.bracket == [max, max] => format!("stable at every trial (F ≥ {max})"),
        Some(f) => format!("F = {:.3}", f.factor),
        None => "no fos".into(),
    };
    Ok(cell(
        "stack_fos",
        kn,
        l,
        verdict,
        ok,
        f.map(|f| f.factor),
        Some(max),
        &r,
        wall,
    ))
}

fn hanging_fos(kn: f64, l: f64) -> anyhow::Result<Cell> {
    // Gravity 45° off the normal; the joint carries σt = τ = W·cos 45°/A; c = 3·τ, and a
    // tensile strength of 10·σt, so that the tension cut-off (F ≤ t/σt) does not bind.
    let (b, h) = (l, l / 20.0);
    let tilt = 45f64.to_radians();
    let w = RHO * G * b * b * h;
    let tau = w * tilt.sin() / (b * b);
    let sigma_t = w * tilt.cos() / (b * b);
    let (c, t, phi) = (3.0 * tau, 10.0 * sigma_t, 30f64.to_radians());
    let exact = (c - phi.tan() * sigma_t) / tau;
    let v = json!({
        "version": 1, "label": "hanging slab",
        "gravity": [G * tilt.sin(), 0.0, -G * tilt.cos()],
        "materials": {"rock": {"density": RHO}},
        "joints": {"default": {"kn": kn, "ks": kn / 2.0, "friction_deg": 30.0,
                               "cohesion": c, "tensile_strength": t}},
        "blocks": [
            {"id": "roof", "material": "rock", "fixed": true,
             "box": {"center": [0.0, 0.0, l / 2.0], "size": [5.0 * l, 5.0 * l, l]}},
            {"id": "b1", "material": "rock",
             "box": {"center": [0.0, 0.0, -h / 2.0], "size": [b, b, h]}}
        ],
        "control": fos_control(l),
    });
    fos_cell("hanging_fos", kn, l, &v, exact)
}

/// One case: its cell at (kn, size).
pub type CaseFn = fn(f64, f64) -> anyhow::Result<Cell>;

/// The cases, in report order.
pub const CASES: &[(&str, CaseFn)] = &[
    ("sliding", sliding),
    ("sticking", sticking),
    ("toppling", toppling),
    ("planar_fos", planar_fos),
    ("wedge_fos", wedge_fos),
    ("stack_fos", stack_fos),
    ("hanging_fos", hanging_fos),
];

/// Runs the sweep over `kn` × `sizes`, printing one JSON line per cell.
pub fn sweep(kn: &[f64], sizes: &[f64], cases: &[&str]) -> anyhow::Result<Vec<Cell>> {
    let mut out = Vec::new();
    for &(name, f) in CASES {
        if !cases.is_empty() && !cases.contains(&name) {
            continue;
        }
        for &k in kn {
            for &l in sizes {
                let t0 = Instant::now();
                let c = match f(k, l) {
                    Ok(c) => c,
                    Err(e) => Cell {
                        case: name.into(),
                        kn: k,
                        size: l,
                        verdict: format!("error: {e}"),
                        right: false,
                        value: None,
                        exact: None,
                        error: None,
                        steps: 0,
                        wall_seconds: t0.elapsed().as_secs_f64(),
                        warnings: Vec::new(),
                    },
                };
                println!("{}", serde_json::to_string(&c)?);
                out.push(c);
            }
        }
    }
    Ok(out)
}

/// The sweep as a markdown section.
pub fn markdown(cells: &[Cell]) -> String {
    let wall: f64 = cells.iter().map(|c| c.wall_seconds).sum();
    let mut s = String::new();
    let right = cells.iter().filter(|c| c.right).count();
    let _ = writeln!(s, "## Verdict sweep (issue 12)\n");
    let _ = writeln!(
        s,
        "Generated by `slopedem bench stability --verdicts` ({} cells, {right} right; the cells' wall times sum to {:.0} s, one thread each, on a {}-core machine). kn = ks·2 from 1e6 to 1e15 Pa/m, block sizes 0.1 to 100 m; see `crates/slopedem-bench/src/verdicts.rs` for each case and its formula. A cell marked *warned* is one the result itself says cannot be trusted.\n",
        cells.len(),
        wall,
        std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1)
    );
    let _ = writeln!(
        s,
        "| case | kn | L, m | verdict | right | value | exact | error | steps | wall, s |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    for c in cells {
        let warned = c.warnings.iter().any(|w| untrusted(w));
        let right = match (c.right, !warned) {
            (true, _) => "yes".to_string(),
            (false, false) => "no (warned)".to_string(),
            (false, true) => "**no**".to_string(),
        };
        let f = |x: Option<f64>| x.map_or("—".into(), |v| format!("{v:.4}"));
        let _ = writeln!(
            s,
            "| {} | {:.0e} | {} | {} | {right} | {} | {} | {} | {} | {:.2} |",
            c.case,
            c.kn,
            c.size,
            c.verdict,
            f(c.value),
            f(c.exact),
            c.error.map_or("—".into(), |e| format!("{e:.1e}")),
            c.steps,
            c.wall_seconds
        );
    }
    s
}

/// Cells from the JSON lines of earlier sweeps, in case order (a later line for the same
/// case, kn and size replaces an earlier one; other lines are skipped).
pub fn read_cells(files: &[std::path::PathBuf]) -> anyhow::Result<Vec<Cell>> {
    let mut cells: Vec<Cell> = Vec::new();
    for f in files {
        for line in std::fs::read_to_string(f)?.lines() {
            let Ok(c) = serde_json::from_str::<Cell>(line) else {
                continue;
            };
            match cells
                .iter_mut()
                .find(|x| x.case == c.case && x.kn == c.kn && x.size == c.size)
            {
                Some(x) => *x = c,
                None => cells.push(c),
            }
        }
    }
    let order = |c: &Cell| {
        CASES
            .iter()
            .position(|(n, _)| *n == c.case)
            .unwrap_or(usize::MAX)
    };
    cells.sort_by(|a, b| {
        (order(a), a.kn, a.size)
            .partial_cmp(&(order(b), b.kn, b.size))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    Ok(cells)
}
