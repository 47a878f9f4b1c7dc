//! The scene's static loads as physical quantities (contract 1.1 §2): the phreatic surface and
//! its pore pressure, the seismic body acceleration, and the blocks that hold each bolt end.
//! Shared by set-up ([`crate::dynamics`]: the forces of the step loop and of the equilibrium
//! start) and by the limit-equilibrium check ([`crate::analysis::kinematics`]), so both see the
//! same water and the same loads.

use crate::geometry::{ConvexPolyhedron, Vec3};
use crate::scene::{LoadsSpec, Scene, SceneError, WaterSpec};

/// The phreatic surface of `loads.water`: u = γw·max(0, H(x) − z).
#[derive(Debug, Clone, PartialEq)]
pub struct Phreatic {
    /// Unit weight of water γw, N/m³.
    pub unit_weight: f64,
    /// H as (x, z) points, x increasing (one point for a level).
    points: Vec<[f64; 2]>,
    /// World direction of the profile's x (the slope frame's x axis), horizontal unit vector.
    x_axis: [f64; 2],
}

impl Phreatic {
    /// The phreatic surface of `scene`, or `None` without `loads.water`. In the slope form the
    /// profile's x is the slope's own x (`slope.x_azimuth_deg`), else the world's x.
    pub fn of(scene: &Scene) -> Option<Phreatic> {
        let w: &WaterSpec = scene.loads.as_ref()?.water.as_ref()?;
        let points = match (&w.level, &w.profile) {
            (Some(h), _) => vec![[0.0, *h]],
            (None, Some(p)) => p.clone(),
            (None, None) => return None,
        };
        let az = scene
            .slope
            .as_ref()
            .and_then(|s| s.x_azimuth_deg)
            .unwrap_or(90.0)
            .to_radians();
        let x_axis = if scene.slope.is_some() {
            [az.sin(), az.cos()]
        } else {
            [1.0, 0.0]
        };
        Some(Phreatic {
            unit_weight: w.unit_weight,
            points,
            x_axis,
        })
    }

    /// Phreatic elevation H above the world point `p`, m.
    pub fn head(&self, p: [f64; 3]) -> f64 {
        let x = self.x_axis[0] * p[0] + self.x_axis[1] * p[1];
        let pts = &self.points;
        if x <= pts[0][0] {
            return pts[0][1];
        }
        for w in pts.windows(2) {
            if x <= w[1][0] {
                let t = (x - w[0][0]) / (w[1][0] - w[0][0]);
                return w[0][1] + t * (w[1][1] - w[0][1]);
            }
        }
        pts[pts.len() - 1][1]
    }

    /// Pore pressure at the world point `p`, Pa.
    pub fn pressure(&self, p: [f64; 3]) -> f64 {
        self.unit_weight * (self.head(p) - p[2]).max(0.0)
    }

    /// The water force ∫u dA over the planar convex polygon `polygon`, N (see
    /// [`Phreatic::resultant`]).
    pub fn force_on(&self, polygon: &[Vec3]) -> f64 {
        self.resultant(polygon, Vec3::zeros()).0
    }

    /// The water force ∫u dA over the planar convex polygon `polygon`, N, and its first moment
    /// ∫u·(p − origin) dA, N·m. The pressure is linear where the polygon is wet and within one
    /// piece of the profile, so each triangle of the fan from the polygon's centroid is
    /// integrated by the edge-midpoint rule there (exact for the force, which is linear, and for
    /// the moment, which is quadratic), and subdivided (up to [`Phreatic::MAX_DEPTH`] times)
    /// where the water table or a kink of the profile crosses it.
    pub fn resultant(&self, polygon: &[Vec3], origin: Vec3) -> (f64, [f64; 3]) {
        if polygon.len() < 3 {
            return (0.0, [0.0; 3]);
        }
        let c = polygon.iter().fold(Vec3::zeros(), |s, p| s + p) / polygon.len() as f64;
        let mut sum = (0.0, Vec3::zeros());
        for i in 0..polygon.len() {
            let t = self.triangle([c, polygon[i], polygon[(i + 1) % polygon.len()]], origin, 0);
            sum = (sum.0 + t.0, sum.1 + t.1);
        }
        (sum.0, sum.1.into())
    }

    /// Subdivisions of a triangle that the water table crosses (4^6 pieces at most).
    pub const MAX_DEPTH: u32 = 6;

    fn triangle(&self, [a, b, c]: [Vec3; 3], origin: Vec3, depth: u32) -> (f64, Vec3) {
        let g = |p: Vec3| self.unit_weight * (self.head(p.into()) - p.z);
        let (ga, gb, gc) = (g(a), g(b), g(c));
        let one_piece = self.one_piece(&[a, b, c]);
        if ga <= 0.0 && gb <= 0.0 && gc <= 0.0 && one_piece {
            return (0.0, Vec3::zeros());
        }
        let linear = ga >= 0.0 && gb >= 0.0 && gc >= 0.0 && one_piece;
        if linear || depth >= Self::MAX_DEPTH {
            let area = 0.5 * (b - a).cross(&(c - a)).norm();
            let mut out = (0.0, Vec3::zeros());
            for m in [(a + b) / 2.0, (b + c) / 2.0, (c + a) / 2.0] {
                let f = area / 3.0 * self.pressure(m.into());
                out = (out.0 + f, out.1 + (m - origin) * f);
            }
            return out;
        }
        let (ab, bc, ca) = ((a + b) / 2.0, (b + c) / 2.0, (c + a) / 2.0);
        let d = depth + 1;
        let mut out = (0.0, Vec3::zeros());
        for t in [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]] {
            let r = self.triangle(t, origin, d);
            out = (out.0 + r.0, out.1 + r.1);
        }
        out
    }

    /// Whether the points lie within one linear piece of the profile.
    fn one_piece(&self, pts: &[Vec3]) -> bool {
        let piece = |p: &Vec3| {
            let x = self.x_axis[0] * p.x + self.x_axis[1] * p.y;
            self.points.iter().filter(|q| q[0] < x).count()
        };
        let first = piece(&pts[0]);
        pts.iter().all(|p| piece(p) == first)
    }
}

/// The water of a scene's joints: its phreatic surface and which joints are drained
/// (`joints.*.drained`; free faces are never contacts, so never wet). Set-up, the slope form
/// and the limit equilibrium all integrate a contact face's water through it.
#[derive(Debug, Clone)]
pub struct JointWater {
    phreatic: Phreatic,
    /// Per joint, in name order.
    drained: Vec<bool>,
}

impl JointWater {
    /// The water of `scene`, or `None` without `loads.water`.
    pub fn of(scene: &Scene) -> Option<JointWater> {
        Some(JointWater {
            phreatic: Phreatic::of(scene)?,
            drained: scene.joints.values().map(|j| j.drained).collect(),
        })
    }

    /// [`Phreatic::resultant`] of a face of joint `joint` (index in name order), or zero for
    /// a drained joint.
    pub fn resultant(&self, joint: u32, polygon: &[Vec3], origin: Vec3) -> (f64, [f64; 3]) {
        if self.drained[joint as usize] {
            return (0.0, [0.0; 3]);
        }
        self.phreatic.resultant(polygon, origin)
    }

    /// The water force ∫u dA on a face of joint `joint`, N (zero for a drained joint).
    pub fn force_on(&self, joint: u32, polygon: &[Vec3]) -> f64 {
        self.resultant(joint, polygon, Vec3::zeros()).0
    }
}

/// The constant body acceleration of `loads.seismic`, m/s²: |g|·(k_h·d + k_v·u), d the
/// horizontal unit vector at `direction_deg` (clockwise from +y; the slope form's default is
/// out of the slope, from the higher ground toward the lower along the profile's x), u = −ĝ.
/// Zero without `loads.seismic`.
pub fn seismic_acceleration(scene: &Scene) -> [f64; 3] {
    let Some(s) = scene.loads.as_ref().and_then(|l| l.seismic.as_ref()) else {
        return [0.0; 3];
    };
    let g = Vec3::from(scene.gravity);
    let gn = g.norm();
    if gn == 0.0 {
        return [0.0; 3];
    }
    let dir = s
        .direction_deg
        .or_else(|| out_of_slope_deg(scene))
        .unwrap_or(90.0)
        .to_radians();
    let d = Vec3::new(dir.sin(), dir.cos(), 0.0);
    (d * (gn * s.horizontal) - g * s.vertical).into()
}

/// Azimuth out of the slope in the slope form: along the profile's x toward the lower end.
pub fn out_of_slope_deg(scene: &Scene) -> Option<f64> {
    let slope = scene.slope.as_ref()?;
    let az = slope.x_azimuth_deg.unwrap_or(90.0);
    let (first, last) = (slope.surface.first()?, slope.surface.last()?);
    Some(if last[1] <= first[1] { az } else { az + 180.0 }.rem_euclid(360.0))
}

/// The block that holds a bolt end: the one block that contains `p` (inside or on its
/// boundary, within its own length tolerance). Errors (at `path`) when no block or more than
/// one does. `ids` name the blocks.
pub fn holding_block(
    path: &str,
    p: [f64; 3],
    polyhedra: &[ConvexPolyhedron],
    ids: &[String],
) -> Result<usize, SceneError> {
    let p = Vec3::from(p);
    let mut found: Vec<usize> = Vec::new();
    for (i, poly) in polyhedra.iter().enumerate() {
        let tol = poly.tolerance();
        let (lo, hi) = poly.aabb();
        if (0..3).any(|k| p[k] < lo[k] - tol || p[k] > hi[k] + tol) {
            continue;
        }
        if poly
            .faces
            .iter()
            .all(|f| f.normal.dot(&p) - f.offset <= tol)
        {
            found.push(i);
            if found.len() > 1 {
                break;
            }
        }
    }
    match found[..] {
        [i] => Ok(i),
        [] => Err(SceneError::invalid(
            path,
            format!("({}, {}, {}) lies in no block", p.x, p.y, p.z),
        )),
        _ => Err(SceneError::invalid(
            path,
            format!(
                "({}, {}, {}) lies on or in two blocks (\"{}\" and \"{}\"): put the end inside one",
                p.x, p.y, p.z, ids[found[0]], ids[found[1]]
            ),
        )),
    }
}

/// The two blocks of every bolt of `loads` (head, anchor), checked: each end in exactly one
/// block, the two ends in different blocks.
pub fn bolt_blocks(
    loads: &LoadsSpec,
    polyhedra: &[ConvexPolyhedron],
    ids: &[String],
) -> Result<Vec<[usize; 2]>, SceneError> {
    loads
        .bolts
        .iter()
        .enumerate()
        .map(|(k, b)| {
            let path = format!("loads.bolts[{k}]");
            let h = holding_block(&format!("{path}.head"), b.head, polyhedra, ids)?;
            let a = holding_block(&format!("{path}.anchor"), b.anchor, polyhedra, ids)?;
            if h == a {
                return Err(SceneError::invalid(
                    path,
                    format!(
                        "bolt \"{}\": both ends lie in block \"{}\"; a bolt must cross a joint",
                        b.id, ids[h]
                    ),
                ));
            }
            Ok([h, a])
        })
        .collect()
}

/// Where the bar from `head` to `anchor` leaves the convex block `poly` that holds its head
/// (the point of the dowel spring), m.
pub fn crossing_point(poly: &ConvexPolyhedron, head: [f64; 3], anchor: [f64; 3]) -> [f64; 3] {
    let (h, a) = (Vec3::from(head), Vec3::from(anchor));
    let d = a - h;
    let mut t_exit: f64 = 1.0;
    for f in &poly.faces {
        let rate = f.normal.dot(&d);
        if rate > 0.0 {
            t_exit = t_exit.min((f.offset - f.normal.dot(&h)) / rate);
        }
    }
    (h + d * t_exit.clamp(0.0, 1.0)).into()
}

/// A base-motion record (contract 1.1 §3) ready for the step loop: the scaled samples of each
/// component, linear between samples, zero after the record ends.
#[derive(Debug, Clone, PartialEq)]
pub struct BaseRecord {
    /// Sample spacing, s.
    pub dt: f64,
    /// Scaled samples of x, y and z, m/s² (a missing component is empty).
    samples: [Vec<f64>; 3],
    /// Duration, s.
    duration: f64,
}

impl BaseRecord {
    /// The record of `scene`, or `None` without `loads.base_motion`.
    pub fn of(scene: &Scene) -> Option<BaseRecord> {
        let b = scene.base_motion()?;
        let a = &b.acceleration;
        let scaled = |v: &Vec<f64>| v.iter().map(|x| x * b.scale).collect();
        Some(BaseRecord {
            dt: b.dt,
            samples: [scaled(&a.x), scaled(&a.y), scaled(&a.z)],
            duration: b.duration(),
        })
    }

    /// Duration of the record, s: the last sample of its longest component.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// The base's acceleration at time `t`, m/s².
    pub fn acceleration(&self, t: f64) -> [f64; 3] {
        let x = t / self.dt;
        let (k, f) = (x.floor(), x - x.floor());
        if k < 0.0 {
            return [0.0; 3];
        }
        let k = k as usize;
        let mut out = [0.0; 3];
        for (o, s) in out.iter_mut().zip(&self.samples) {
            let at = |i: usize| s.get(i).copied().unwrap_or(0.0);
            *o = at(k) + f * (at(k + 1) - at(k));
        }
        out
    }

    /// Peaks of the base's acceleration, velocity and displacement magnitudes (pga, pgv, pgd;
    /// m/s², m/s, m), the record integrated exactly (piecewise-linear acceleration, quadratic
    /// velocity, cubic displacement), from rest, up to the record's end, evaluated at the
    /// samples and at 8 points within every interval.
    pub fn peaks(&self) -> (f64, f64, f64) {
        let n = self.samples.iter().map(Vec::len).max().unwrap_or(0);
        let h = self.dt;
        let norm = |a: [f64; 3]| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        let (mut v, mut d) = ([0.0; 3], [0.0; 3]);
        let mut peaks = [norm(self.acceleration(0.0)), 0.0f64, 0.0f64];
        for k in 0..n.saturating_sub(1) {
            let a0 = self.acceleration(k as f64 * h);
            let a1 = self.acceleration((k + 1) as f64 * h);
            // The state at a fraction r of the interval: a linear, v quadratic, d cubic.
            let at = |r: f64| {
                let s = r * h;
                let mut out = [[0.0; 3]; 3];
                for c in 0..3 {
                    let jerk = (a1[c] - a0[c]) / h;
                    out[0][c] = a0[c] + r * (a1[c] - a0[c]);
                    out[1][c] = v[c] + a0[c] * s + 0.5 * jerk * s * s;
                    out[2][c] = d[c] + v[c] * s + 0.5 * a0[c] * s * s + jerk * s * s * s / 6.0;
                }
                out
            };
            for j in 1..=PEAK_POINTS {
                let state = at(j as f64 / PEAK_POINTS as f64);
                for (p, x) in peaks.iter_mut().zip(state) {
                    *p = p.max(norm(x));
                }
            }
            let end = at(1.0);
            (v, d) = (end[1], end[2]);
        }
        (peaks[0], peaks[1], peaks[2])
    }
}

/// Points per record interval at which [`BaseRecord::peaks`] looks for the peaks.
const PEAK_POINTS: usize = 8;

/// An acceleration record read from text (`slopedem run --record x=FILE`): one value per
/// line, or `time,accel` per line (CSV, an optional header line; times equally spaced), `#`
/// comments and blank lines skipped.
#[derive(Debug, Clone, PartialEq)]
pub struct TextRecord {
    /// The sample spacing the times give, s (`None` for one value per line).
    pub dt: Option<f64>,
    /// The samples, in the file's unit.
    pub samples: Vec<f64>,
}

/// Reads a [`TextRecord`]; errors name the line.
pub fn parse_record(text: &str) -> Result<TextRecord, String> {
    let mut times = Vec::new();
    let mut samples = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line
            .split([',', ';', '\t', ' '])
            .filter(|f| !f.is_empty())
            .collect();
        let numbers: Result<Vec<f64>, _> = fields.iter().map(|f| f.parse::<f64>()).collect();
        let Ok(numbers) = numbers else {
            if samples.is_empty() && times.is_empty() {
                continue; // a header line
            }
            return Err(format!("line {}: not a number: {line:?}", n + 1));
        };
        match numbers[..] {
            [a] if times.is_empty() => samples.push(a),
            [t, a] if times.len() == samples.len() => {
                times.push(t);
                samples.push(a);
            }
            _ => {
                return Err(format!(
                    "line {}: give one value, or time,accel, on every line",
                    n + 1
                ))
            }
        }
        if let Some(x) = numbers.iter().find(|x| !x.is_finite()) {
            return Err(format!("line {}: {x} is not finite", n + 1));
        }
    }
    if samples.is_empty() {
        return Err("no samples".into());
    }
    let dt = match times.len() {
        0 => None,
        1 => return Err("a time,accel record needs at least two lines".into()),
        _ => {
            let dt = (times[times.len() - 1] - times[0]) / (times.len() - 1) as f64;
            if dt.is_nan() || dt <= 0.0 {
                return Err("times must increase".into());
            }
            if let Some(k) = (0..times.len())
                .find(|&k| ((times[k] - times[0]) - k as f64 * dt).abs() > 1e-6 * dt)
            {
                return Err(format!(
                    "time {} is not on the record's spacing {dt} s: resample it",
                    times[k]
                ));
            }
            if times[0].abs() > 1e-9 * dt {
                return Err(format!("the record starts at t = {}, not 0", times[0]));
            }
            Some(dt)
        }
    };
    Ok(TextRecord { dt, samples })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(x: Vec<f64>, dt: f64) -> BaseRecord {
        BaseRecord {
            dt,
            duration: (x.len() - 1) as f64 * dt,
            samples: [x, Vec::new(), Vec::new()],
        }
    }

    #[test]
    fn a_step_of_acceleration_integrates_to_its_velocity_and_displacement() {
        // 2 m/s² for 1 s (samples at 0.1 s), then a ramp to 0 over 0.1 s.
        let mut x = vec![2.0; 11];
        x.push(0.0);
        let r = record(x, 0.1);
        let (pga, pgv, pgd) = r.peaks();
        let v = 2.0 * 1.0 + 0.5 * 2.0 * 0.1;
        // d = ½·2·1² + (the ramp: v0·h + ½a0h² − a0h²/6 with a0 = 2, h = 0.1, v0 = 2).
        let d = 1.0 + 2.0 * 0.1 + 0.5 * 2.0 * 0.01 - 2.0 * 0.01 / 6.0;
        assert_eq!(pga, 2.0);
        assert!((pgv - v).abs() < 1e-12, "{pgv} vs {v}");
        assert!((pgd - d).abs() < 1e-12, "{pgd} vs {d}");
        assert_eq!(r.acceleration(0.05), [2.0, 0.0, 0.0]);
        assert!((r.acceleration(1.05)[0] - 1.0).abs() < 1e-12);
        assert_eq!(r.acceleration(5.0), [0.0; 3]);
    }

    #[test]
    fn records_are_read_from_one_value_per_line_or_time_accel_csv() {
        let one = parse_record("# g\n0.0\n0.1\n\n-0.2\n").unwrap();
        assert_eq!(
            one,
            TextRecord {
                dt: None,
                samples: vec![0.0, 0.1, -0.2]
            }
        );
        let csv = parse_record("time,accel\n0,0\n0.01,1.5\n0.02,-1\n").unwrap();
        assert_eq!(csv.samples, vec![0.0, 1.5, -1.0]);
        assert!((csv.dt.unwrap() - 0.01).abs() < 1e-15);
        assert!(parse_record("0,0\n0.01,1\n0.03,2\n")
            .unwrap_err()
            .contains("spacing"));
        assert!(parse_record("0\nx\n").unwrap_err().contains("line 2"));
        assert!(parse_record("0\n1e999\n")
            .unwrap_err()
            .contains("not finite"));
        assert!(parse_record("").is_err());
    }
}
