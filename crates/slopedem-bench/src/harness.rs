//! Shared machinery of `slopedem bench accuracy` and `slopedem bench stability`: scene
//! builders, runners (through the public driver, or step by step through the solver's
//! [`Simulation`] where a time history of block states is needed), the reference lumped-point
//! stiffness and its eigenvalues, signal analysis (three-exponential Prony fit, Gaussian
//! low-pass, centroids), convergence orders and report helpers.
//!
//! Nothing here changes the solver: every run goes through [`slopedem_solver::analysis::run`] or
//! [`dynamic::prepare`] followed by [`Simulation::advance`], the step protocol the driver uses.

use nalgebra::{Complex, DMatrix, DVector, Matrix3, Matrix6, Vector3};
use serde::Serialize;
use serde_json::{json, Value};
use slopedem_solver::analysis::{self, dynamic, Control, Observer, Progress, RunError, RunOptions};
use slopedem_solver::dynamics::{Built, Simulation};
use slopedem_solver::result::{EnergyRecord, ResultDoc};
use slopedem_solver::scene::{parse_scene, Scene};
use std::ops::ControlFlow;
use std::time::Instant;

/// Number of cores this machine reports (printed with every benchmark line).
pub fn cores() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// Parses a scene document given as a JSON value (the same parser as `slopedem run`).
pub fn scene_of(v: &Value) -> anyhow::Result<Scene> {
    parse_scene(&v.to_string()).map_err(|e| anyhow::anyhow!("bench scene rejected: {e}"))
}

/// Runs a scene through the public driver with `threads` threads and a wall-clock guard.
pub fn run_scene(
    scene: Scene,
    threads: Option<usize>,
    observer: &mut dyn Observer,
) -> Result<ResultDoc, RunError> {
    let options = RunOptions {
        threads,
        max_wall_seconds: Some(300.0),
        stream_energy: false,
        max_history_records: None,
        interrupt: Default::default(),
    };
    analysis::run(scene, &options, observer)
}

/// Runs a scene document (JSON) on one thread and returns the result and its wall time.
pub fn run_value(v: &Value) -> anyhow::Result<(ResultDoc, f64)> {
    let scene = scene_of(v)?;
    let t0 = Instant::now();
    let doc = run_scene(scene, Some(1), &mut analysis::NoObserver)?;
    Ok((doc, t0.elapsed().as_secs_f64()))
}

/// Collects the energy records of a run (time, kinetic energy).
#[derive(Debug, Default)]
pub struct EnergyTrace {
    /// Record times, s.
    pub time: Vec<f64>,
    /// Kinetic energy at each record, J.
    pub kinetic: Vec<f64>,
}

impl Observer for EnergyTrace {
    fn on_energy(&mut self, _trial: u32, r: &EnergyRecord) {
        self.time.push(r.time);
        self.kinetic.push(r.kinetic);
    }
}

/// Stops a run as soon as its kinetic energy exceeds `threshold` (a block that topples
/// turns potential energy into motion; one that stands keeps only its start-up ringing).
#[derive(Debug)]
pub struct EnergyAlarm {
    /// Kinetic energy that counts as "it went", J.
    pub threshold: f64,
    /// Whether the threshold was crossed.
    pub tripped: bool,
    /// Steps done when the run ended.
    pub steps: u64,
}

impl Observer for EnergyAlarm {
    fn on_energy(&mut self, _trial: u32, r: &EnergyRecord) {
        if r.kinetic > self.threshold {
            self.tripped = true;
        }
    }
    fn on_step(&mut self, p: &Progress) -> Control {
        self.steps = p.step;
        if self.tripped {
            Control::Cancel
        } else {
            Control::Continue
        }
    }
}

/// What a stepped run reports besides the callback's own records.
#[derive(Debug, Clone, Copy)]
pub struct Traced {
    /// Time step, s.
    pub dt: f64,
    /// Reported critical time step, s.
    pub critical_dt: Option<f64>,
    /// Steps taken.
    pub steps: u64,
    /// Lumped points of the model.
    pub lumped_points: usize,
    /// Wall time including set-up, s.
    pub wall_seconds: f64,
}

/// Runs `steps` steps of `scene` on one thread with the solver's own set-up
/// ([`dynamic::prepare`]) and step protocol ([`Simulation::advance`], every step looked at),
/// calling `each(n, built)` after the kick of every step n: positions are then x(n),
/// `blocks.vel` the half-step velocities v(n+½) and `blocks.vel_prev` v(n−½) (v0 at n = 0,
/// when the kick is the opening half step).
pub fn trace(
    scene: &Scene,
    steps: u64,
    mut each: impl FnMut(u64, &Built) + Send,
) -> anyhow::Result<Traced> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    pool.install(|| {
        let t0 = Instant::now();
        let p = dynamic::prepare(scene.clone())?;
        let critical_dt = p.bound.critical_dt;
        let dt = p.dt;
        let mut sim = Simulation::new(p.built, dt);
        loop {
            let n = sim.step();
            let flow = sim.advance(true, |s| {
                each(n, s.built());
                if n == steps {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            });
            if flow.is_break() {
                break;
            }
        }
        Ok(Traced {
            dt,
            critical_dt,
            steps,
            lumped_points: sim.model().n_lps(),
            wall_seconds: t0.elapsed().as_secs_f64(),
        })
    })
}

/// A rectangular block on a large fixed base whose top face is the plane z = 0; gravity is
/// tilted by `theta_deg` about y so that the base acts as an incline rising against +x (the
/// block tends to move along +x). Every field has a plain default (see [`Default`]).
#[derive(Debug, Clone)]
pub struct BlockOnBase {
    /// Block size [x, y, z], m.
    pub size: [f64; 3],
    /// Incline angle, degrees.
    pub theta_deg: f64,
    /// |g|, m/s².
    pub g: f64,
    /// Density, kg/m³.
    pub density: f64,
    /// The joint entry (JSON), e.g. `{"kn": 1e10, "ks": 5e9, "friction_deg": 30}`.
    pub joint: Value,
    /// Initial gap between block and base, m (the contact's max_gap is set above it).
    pub gap: f64,
    /// Initial velocity, m/s.
    pub velocity: [f64; 3],
    /// Initial angular velocity, rad/s.
    pub angular_velocity: [f64; 3],
    /// `contacts.lp_refine`.
    pub lp_refine: u32,
    /// The `control` object (JSON).
    pub control: Value,
}

impl Default for BlockOnBase {
    fn default() -> Self {
        BlockOnBase {
            size: [1.0, 1.0, 1.0],
            theta_deg: 0.0,
            g: 9.81,
            density: 2600.0,
            joint: json!({"kn": 1e10, "ks": 5e9, "friction_deg": 30.0}),
            gap: 0.0,
            velocity: [0.0; 3],
            angular_velocity: [0.0; 3],
            lp_refine: 0,
            control: json!({"duration": 0.1}),
        }
    }
}

impl BlockOnBase {
    /// The scene document.
    pub fn value(&self) -> Value {
        let t = self.theta_deg.to_radians();
        let [sx, sy, sz] = self.size;
        let w = 40.0 * sx.max(sy);
        let tb = sx.max(sy).max(sz);
        json!({
            "version": 1,
            "label": format!("block {sx}x{sy}x{sz} m on a base, incline {} deg", self.theta_deg),
            "gravity": [self.g * t.sin(), 0.0, -self.g * t.cos()],
            "materials": {"rock": {"density": self.density}},
            "joints": {"default": self.joint},
            "blocks": [
                {"id": "base", "material": "rock", "fixed": true,
                 "box": {"center": [0.0, 0.0, -tb / 2.0], "size": [w, w, tb]}},
                {"id": "b1", "material": "rock",
                 "box": {"center": [0.0, 0.0, sz / 2.0 + self.gap], "size": self.size},
                 "velocity": self.velocity, "angular_velocity": self.angular_velocity}
            ],
            "contacts": {"lp_refine": self.lp_refine, "max_gap": if self.gap > 0.0 { 1.5 * self.gap } else { 0.0 }},
            "control": self.control,
        })
    }
}

/// The result of block `id`.
pub fn block<'a>(
    r: &'a ResultDoc,
    id: &str,
) -> anyhow::Result<&'a slopedem_solver::result::BlockResult> {
    r.blocks
        .iter()
        .find(|b| b.id == id)
        .ok_or_else(|| anyhow::anyhow!("block {id} missing from the result"))
}

/// Euclidean norm.
pub fn norm3(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// Lumped points of a convex polygon (corners counter-clockwise, in the plane) by the
/// contract's triangle-centroid rule with `refine` subdivisions, computed here from the rule
/// itself (independently of the solver's `contact::lumped`): (position, area) pairs.
pub fn reference_lps(corners: &[[f64; 2]], refine: u32) -> Vec<([f64; 2], f64)> {
    let n = corners.len();
    // Area centroid of the polygon.
    let (mut a, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let (p, q) = (corners[i], corners[(i + 1) % n]);
        let cr = p[0] * q[1] - q[0] * p[1];
        a += cr / 2.0;
        cx += (p[0] + q[0]) * cr / 6.0;
        cy += (p[1] + q[1]) * cr / 6.0;
    }
    let c = [cx / a, cy / a];
    fn leaf(t: [[f64; 2]; 3], depth: u32, out: &mut Vec<([f64; 2], f64)>) {
        if depth == 0 {
            let area = 0.5
                * ((t[1][0] - t[0][0]) * (t[2][1] - t[0][1])
                    - (t[2][0] - t[0][0]) * (t[1][1] - t[0][1]));
            out.push((
                [
                    (t[0][0] + t[1][0] + t[2][0]) / 3.0,
                    (t[0][1] + t[1][1] + t[2][1]) / 3.0,
                ],
                area,
            ));
            return;
        }
        let mid = |p: [f64; 2], q: [f64; 2]| [(p[0] + q[0]) / 2.0, (p[1] + q[1]) / 2.0];
        let (m01, m12, m20) = (mid(t[0], t[1]), mid(t[1], t[2]), mid(t[2], t[0]));
        leaf([t[0], m01, m20], depth - 1, out);
        leaf([m01, t[1], m12], depth - 1, out);
        leaf([m20, m12, t[2]], depth - 1, out);
        leaf([m01, m12, m20], depth - 1, out);
    }
    let mut out = Vec::new();
    for i in 0..n {
        leaf([c, corners[i], corners[(i + 1) % n]], refine, &mut out);
    }
    out
}

/// The 6×6 stiffness K = Σ Jᵀ·k·J of a rigid block on a fixed base through lumped points at
/// arms `r` (from the block's centroid) with areas `a`: k = kn·A·n·nᵀ + ks·A·(1 − n·nᵀ),
/// J = [1, −[r]×] maps (u, θ) to the displacement of the LP. DOF order (ux, uy, uz, θx, θy, θz).
pub fn lp_stiffness(lps: &[([f64; 3], f64)], normal: [f64; 3], kn: f64, ks: f64) -> Matrix6<f64> {
    let n = Vector3::from(normal).normalize();
    let nn = n * n.transpose();
    let mut k6 = Matrix6::zeros();
    for (r, area) in lps {
        let k = nn * (kn * area) + (Matrix3::identity() - nn) * (ks * area);
        let x = Vector3::from(*r).cross_matrix();
        let mut j = nalgebra::Matrix3x6::zeros();
        j.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::identity());
        j.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-x));
        k6 += j.transpose() * k * j;
    }
    k6
}

/// One natural mode of the generalized problem K·φ = ω²·M·φ.
#[derive(Debug, Clone)]
pub struct Mode {
    /// Angular frequency, rad/s.
    pub omega: f64,
    /// Mode shape in (u, θ), scaled to unit mass-weighted norm.
    pub shape: [f64; 6],
    /// Mass-weighted shape (M^½·φ), for classifying the mode by its dominant DOF.
    pub weighted: [f64; 6],
}

/// Natural modes of K with the diagonal mass matrix `m_diag` (m, m, m, Ixx, Iyy, Izz),
/// sorted by frequency: eigenvalues of M^-½·K·M^-½.
pub fn modes(k: &Matrix6<f64>, m_diag: [f64; 6]) -> Vec<Mode> {
    let mh = Matrix6::from_diagonal(&nalgebra::Vector6::from_iterator(
        m_diag.iter().map(|m| 1.0 / m.sqrt()),
    ));
    let a = mh * k * mh;
    let e = nalgebra::SymmetricEigen::new((a + a.transpose()) * 0.5);
    let mut out: Vec<Mode> = (0..6)
        .map(|i| {
            let y = e.eigenvectors.column(i);
            let phi = mh * y;
            let mut shape = [0.0; 6];
            let mut weighted = [0.0; 6];
            for d in 0..6 {
                shape[d] = phi[d];
                weighted[d] = y[d];
            }
            Mode {
                omega: e.eigenvalues[i].max(0.0).sqrt(),
                shape,
                weighted,
            }
        })
        .collect();
    out.sort_by(|a, b| a.omega.total_cmp(&b.omega));
    out
}

/// Natural angular frequencies (sorted, rad/s) of the linearised model of a built scene:
/// every lumped point closed, K = Σ Jᵀ·k·J over all LPs (both blocks of each contact, fixed
/// blocks without DOFs), M = blockdiag(m·1, I_world); eigenvalues of M^-½·K·M^-½. Dense, so
/// for up to a few hundred free blocks. Gives the exact stability limit 2/ω_max of the
/// undamped central-difference scheme on the closed system.
pub fn linear_frequencies(built: &Built) -> Vec<f64> {
    let m = &built.model;
    let b = &m.blocks;
    let nf = b.n_free;
    let rot = built.plan.rotation;
    let dof = if rot { 6 } else { 3 };
    let nd = nf * dof;
    let mut k = DMatrix::<f64>::zeros(nd, nd);
    let c = &m.contacts;
    for ci in 0..c.a.len() {
        let (ia, ib) = (c.a[ci] as usize, c.b[ci] as usize);
        let n = Vector3::from(m.normal(ci)).normalize();
        let nn = n * n.transpose();
        for l in c.lp_start[ci] as usize..c.lp_start[ci + 1] as usize {
            let kl = nn * m.lp_kn(ci, l) + (Matrix3::identity() - nn) * m.lp_ks(ci, l);
            let jac = |r: &[f64; 3]| {
                let arm = Vector3::from(*r);
                let mut j = DMatrix::<f64>::zeros(3, dof);
                j.view_mut((0, 0), (3, 3)).copy_from(&Matrix3::identity());
                if rot {
                    j.view_mut((0, 3), (3, 3)).copy_from(&(-arm.cross_matrix()));
                }
                j
            };
            let (ra, rb) = m.arms(ci, l);
            let sides = [(ia, jac(&ra), 1.0), (ib, jac(&rb), -1.0)];
            let kd = DMatrix::from_iterator(3, 3, kl.iter().cloned());
            for (s1, j1, g1) in &sides {
                if *s1 >= nf {
                    continue;
                }
                for (s2, j2, g2) in &sides {
                    if *s2 >= nf {
                        continue;
                    }
                    let blk = j1.transpose() * &kd * j2 * (g1 * g2);
                    let mut v = k.view_mut((s1 * dof, s2 * dof), (dof, dof));
                    v += blk;
                }
            }
        }
    }
    // M^-½, block by block.
    let mut s = DMatrix::<f64>::zeros(nd, nd);
    for i in 0..nf {
        let t = 1.0 / b.mass[i].sqrt();
        for d in 0..3 {
            s[(i * dof + d, i * dof + d)] = t;
        }
        if rot {
            let r = Matrix3::from_row_slice(&slopedem_solver::dynamics::v3::q_to_mat(b.quat[i]));
            let d = Matrix3::from_diagonal(&Vector3::new(
                1.0 / b.inertia[i][0].sqrt(),
                1.0 / b.inertia[i][1].sqrt(),
                1.0 / b.inertia[i][2].sqrt(),
            ));
            let ih = r * d * r.transpose();
            for p in 0..3 {
                for q in 0..3 {
                    s[(i * dof + 3 + p, i * dof + 3 + q)] = ih[(p, q)];
                }
            }
        }
    }
    let a = &s * k * &s;
    let a = (&a + a.transpose()) * 0.5;
    let mut w: Vec<f64> = a
        .symmetric_eigenvalues()
        .iter()
        .map(|l| l.max(0.0).sqrt())
        .collect();
    w.sort_by(|x, y| x.total_cmp(y));
    w
}

/// A sampled series fitted by y(n) = A·ρⁿ + Re(B·ζⁿ): the kinetic energy of one damped
/// (or undamped) linear mode of the leapfrog scheme has exactly this form, with ρ = |z|²
/// and ζ = z², z the scheme's root per step. The recurrence y(n+3k) = c2·y(n+2k) +
/// c1·y(n+k) + c0·y(n) is fitted by least squares over every n (stride k chosen so that the
/// oscillation turns by about a quarter turn per stride, which keeps the fit well
/// conditioned), and z is recovered from the complex root of the companion matrix.
/// Returns (θ, ln|z|): the phase and log-modulus of z per step.
pub fn prony_mode(y: &[f64], stride: usize) -> Option<(f64, f64)> {
    let k = stride.max(1);
    if y.len() < 3 * k + 20 {
        return None;
    }
    let scale = y.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    if !(scale > 0.0 && scale.is_finite()) {
        return None;
    }
    let rows = y.len() - 3 * k;
    let mut a = DMatrix::<f64>::zeros(rows, 3);
    let mut rhs = DVector::<f64>::zeros(rows);
    for n in 0..rows {
        a[(n, 0)] = y[n + 2 * k] / scale;
        a[(n, 1)] = y[n + k] / scale;
        a[(n, 2)] = y[n] / scale;
        rhs[n] = y[n + 3 * k] / scale;
    }
    let sol = a.svd(true, true).solve(&rhs, 1e-14).ok()?;
    let comp = Matrix3::new(sol[0], sol[1], sol[2], 1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
    let roots = comp.complex_eigenvalues();
    let best: Option<Complex<f64>> = roots
        .iter()
        .cloned()
        .filter(|r| r.im > 0.0)
        .max_by(|a, b| a.im.total_cmp(&b.im));
    let r = best?;
    let phase = r.im.atan2(r.re);
    let modulus = r.norm();
    Some((phase / (2.0 * k as f64), modulus.ln() / (2.0 * k as f64)))
}

/// The stride for [`prony_mode`] given the expected phase per step θ of the mode.
pub fn prony_stride(theta: f64) -> usize {
    ((std::f64::consts::PI / (4.0 * theta)).round() as usize).max(1)
}

/// Gaussian low-pass of a series sampled every `dt` (standard deviation `sigma` in time,
/// truncated at 5σ). The output starts 5σ before the first sample (a causal signal is zero
/// before it) and ends 5σ before the last, so that no output sample uses data past the end.
/// Convolution adds the kernel's centroid (zero: it is symmetric, and both ends are shifted
/// alike) to the centroid of a signal, so centroid differences are unchanged.
pub fn gaussian_lowpass(y: &[f64], dt: f64, sigma: f64) -> Vec<f64> {
    let s = sigma / dt;
    let w = (5.0 * s).ceil() as isize;
    let ker: Vec<f64> = (-w..=w)
        .map(|j| (-((j as f64).powi(2)) / (2.0 * s * s)).exp())
        .collect();
    let n = y.len() as isize;
    (-w..(n - w))
        .map(|i| {
            let mut acc = 0.0;
            for j in -w..=w {
                let p = i - j;
                if p >= 0 && p < n {
                    acc += ker[(j + w) as usize] * y[p as usize];
                }
            }
            acc
        })
        .collect()
}

/// Centroid Σ tₙ·yₙ / Σ yₙ of a series sampled at tₙ = t0 + n·dt.
pub fn centroid(y: &[f64], t0: f64, dt: f64) -> f64 {
    let (mut a, mut b) = (0.0, 0.0);
    for (n, v) in y.iter().enumerate() {
        a += (t0 + n as f64 * dt) * v;
        b += v;
    }
    a / b
}

/// Observed order: least-squares slope of ln(error) against ln(x), over the points whose
/// error is above `floor` (round-off); None with fewer than two such points.
pub fn observed_order(points: &[(f64, f64)], floor: f64) -> Option<f64> {
    let p: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, e)| *x > 0.0 && e.is_finite() && *e > floor)
        .map(|(x, e)| (x.ln(), e.ln()))
        .collect();
    if p.len() < 2 {
        return None;
    }
    let n = p.len() as f64;
    let mx = p.iter().map(|q| q.0).sum::<f64>() / n;
    let my = p.iter().map(|q| q.1).sum::<f64>() / n;
    let sxy: f64 = p.iter().map(|q| (q.0 - mx) * (q.1 - my)).sum();
    let sxx: f64 = p.iter().map(|q| (q.0 - mx) * (q.0 - mx)).sum();
    if sxx == 0.0 {
        None
    } else {
        Some(sxy / sxx)
    }
}

/// A Markdown table from a header and rows.
pub fn md_table(header: &[&str], rows: &[Vec<String>]) -> String {
    let mut s = String::new();
    s.push_str(&format!("| {} |\n", header.join(" | ")));
    s.push_str(&format!(
        "|{}\n",
        header.iter().map(|_| " --- |").collect::<String>()
    ));
    for r in rows {
        s.push_str(&format!("| {} |\n", r.join(" | ")));
    }
    s
}

/// A number in engineering-friendly short form (4 significant digits).
pub fn sci(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if !x.is_finite() {
        format!("{x}")
    } else if (1e-3..1e4).contains(&x.abs()) {
        format!("{:.4}", x)
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    } else {
        format!("{x:.3e}")
    }
}

/// One JSON line to stdout (flushed), for machine-readable benchmark output.
pub fn print_line<T: Serialize>(v: &T) {
    use std::io::Write;
    let s = serde_json::to_string(v).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"));
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{s}");
    let _ = out.flush();
}
