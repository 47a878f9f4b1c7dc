//! Deformable blocks (issue 18; the seed's BPEC model, contract 1.1 §7): the scenes and
//! measurements of docs/deformable.md, shared by `slopedem bench deformable` (which writes the
//! wave-speed plot, docs/deformable-wave.svg, and the indentation table of docs/stability.md)
//! and the tests (tests/it/deformable.rs), which hold them to formulas they compute.

use serde_json::{json, Value};
use slopedem_solver::analysis::NoObserver;
use slopedem_solver::result::{Outcome, ResultDoc};
use std::path::Path;
use std::time::Instant;

/// Gravity, m/s².
pub const G: f64 = 9.81;
/// Density of the rock of every scene here, kg/m³.
pub const RHO: f64 = 2600.0;

/// A column of unit deformable cubes on a fixed base, under gravity (−z).
#[derive(Debug, Clone, Copy)]
pub struct Column {
    /// Cubes.
    pub n: usize,
    /// Young's modulus, Pa.
    pub young: f64,
    /// Joint normal stiffness as L·Kn/E (L = 1 m); ks = kn/2.
    pub kn_ratio: f64,
    /// Indentation η.
    pub indent: f64,
    /// Mass damping ratio ζ.
    pub zeta: f64,
    /// Simulated time, s.
    pub duration: f64,
}

impl Column {
    /// The scene.
    pub fn scene(&self) -> Value {
        let kn = self.kn_ratio * self.young;
        let mut blocks = vec![json!({"id": "base", "material": "rock", "fixed": true,
            "box": {"center": [0, 0, -0.5], "size": [3, 3, 1]}})];
        for i in 0..self.n {
            blocks.push(json!({"id": format!("c{i}"), "material": "rock",
                "box": {"center": [0.0, 0.0, i as f64 + 0.5], "size": [1, 1, 1]},
                "deformable": {"young": self.young, "poisson": 0.0, "indent": self.indent}}));
        }
        json!({
            "version": 1,
            "label": format!("column of {} deformable cubes, L·Kn/E {}, η {}", self.n, self.kn_ratio, self.indent),
            "gravity": [0.0, 0.0, -G],
            "materials": {"rock": {"density": RHO}},
            "joints": {"default": {"kn": kn, "ks": 0.5 * kn, "friction_deg": 40.0}},
            "blocks": blocks,
            "control": {"duration": self.duration, "dt_factor": 0.1, "record_every": 1000,
                        "damping": {"mass": self.zeta, "contact": 0.0}}
        })
    }
}

/// What a column run gives.
#[derive(Debug, Clone)]
pub struct ColumnRun {
    /// Vertical displacement of each cube's centroid, m (bottom first).
    pub uz: Vec<f64>,
    /// The run's time step and critical step, s.
    pub dt: f64,
    /// See `dt`.
    pub critical_dt: f64,
    /// Steps run.
    pub steps: u64,
    /// Wall time, s.
    pub wall_seconds: f64,
    /// Outcome.
    pub outcome: Outcome,
    /// Largest speed of a cube at the end, m/s.
    pub max_speed: f64,
}

/// Runs a scene document on all cores (results do not depend on the thread count).
pub fn run_value(scene: &Value) -> ResultDoc {
    let scene = crate::harness::scene_of(scene).expect("bench scene");
    crate::harness::run_scene(scene, None, &mut NoObserver).expect("run")
}

/// Runs a column.
pub fn column(c: &Column) -> ColumnRun {
    let t0 = Instant::now();
    let r = run_value(&c.scene());
    let wall_seconds = t0.elapsed().as_secs_f64();
    let cubes: Vec<_> = (0..c.n)
        .map(|i| {
            r.blocks
                .iter()
                .find(|b| b.id == format!("c{i}"))
                .expect("cube")
        })
        .collect();
    ColumnRun {
        uz: cubes.iter().map(|b| b.displacement[2]).collect(),
        dt: r.dt,
        critical_dt: r.critical_dt.unwrap_or(f64::NAN),
        steps: r.steps,
        wall_seconds,
        outcome: r.outcome,
        max_speed: cubes
            .iter()
            .map(|b| b.velocity.iter().map(|v| v * v).sum::<f64>().sqrt())
            .fold(0.0, f64::max),
    }
}

/// The column's equivalent modulus between the centroids of cubes `i` < `j`, Pa: the stress
/// at the span's middle, ρ·g·(H − z_mid) (H = n·L), times the span, over the shortening.
pub fn measured_modulus(c: &Column, run: &ColumnRun, i: usize, j: usize) -> f64 {
    let (zi, zj) = (i as f64 + 0.5, j as f64 + 0.5);
    let sigma = RHO * G * (c.n as f64 - 0.5 * (zi + zj));
    sigma * (zj - zi) / (run.uz[i] - run.uz[j])
}

/// A bar of unit deformable cubes along x, without gravity, joints bonded (their tensile
/// strength and cohesion far above the pulse's stress), and a sin² velocity pulse of peak
/// `v0` m/s and half-width `half_width` cubes centred on cube `centre`.
#[derive(Debug, Clone, Copy)]
pub struct Bar {
    /// Cubes.
    pub n: usize,
    /// Young's modulus, Pa.
    pub young: f64,
    /// L·Kn/E of the joints (L = 1 m).
    pub kn_ratio: f64,
    /// Cube at the pulse's centre.
    pub centre: usize,
    /// Half-width of the pulse, cubes.
    pub half_width: f64,
    /// Peak velocity, m/s.
    pub v0: f64,
    /// The two cubes whose velocity histories time the pulse.
    pub gauges: (usize, usize),
    /// Simulated time, s.
    pub duration: f64,
}

impl Bar {
    /// The 40-cube bar of the wave-speed check: the pulse (half-width 6) starts at cube 8;
    /// gauges at 16 and 30 see the right-going half before anything reflected arrives.
    pub fn standard(kn_ratio: f64) -> Bar {
        let young = 1e9;
        let eq = 1.0 / (1.0 / young + 1.0 / (kn_ratio * young));
        let c = (eq / RHO).sqrt();
        Bar {
            n: 40,
            young,
            kn_ratio,
            centre: 8,
            half_width: 6.0,
            v0: 1e-3,
            gauges: (16, 30),
            duration: 30.0 / c,
        }
    }

    /// The scene.
    pub fn scene(&self) -> Value {
        let kn = self.kn_ratio * self.young;
        let blocks: Vec<Value> = (0..self.n)
            .map(|i| {
                let d = (i as f64 - self.centre as f64) / self.half_width;
                let v = if d.abs() < 1.0 {
                    self.v0 * (0.5 * std::f64::consts::PI * d).cos().powi(2)
                } else {
                    0.0
                };
                json!({"id": format!("c{i}"), "material": "rock",
                    "box": {"center": [i as f64 + 0.5, 0.0, 0.0], "size": [1, 1, 1]},
                    "velocity": [v, 0.0, 0.0],
                    "deformable": {"young": self.young, "poisson": 0.0}})
            })
            .collect();
        let (a, b) = self.gauges;
        json!({
            "version": 1,
            "label": format!("P-wave in a bar of {} deformable cubes, L·Kn/E {}", self.n, self.kn_ratio),
            "gravity": [0.0, 0.0, 0.0],
            "materials": {"rock": {"density": RHO}},
            "joints": {"default": {"kn": kn, "ks": 0.5 * kn, "friction_deg": 40.0,
                                   "cohesion": 1e9, "tensile_strength": 1e9}},
            "blocks": blocks,
            "control": {"duration": self.duration, "dt_factor": 0.1, "record_every": 1000,
                        "history": {"blocks": [format!("c{a}"), format!("c{b}")], "every": 1}}
        })
    }
}

/// What a bar run gives: the gauges' velocity histories and the pulse's speed.
#[derive(Debug, Clone)]
pub struct WaveRun {
    /// Times of the history records, s.
    pub time: Vec<f64>,
    /// Velocity (x) of the first and second gauge, m/s.
    pub v: [Vec<f64>; 2],
    /// Time of each gauge's velocity peak, s (parabola through the largest sample and its
    /// neighbours).
    pub peak: [f64; 2],
    /// Gauge distance over the time between the peaks, m/s.
    pub speed: f64,
    /// Time step, s.
    pub dt: f64,
}

/// Runs a bar.
pub fn wave(bar: &Bar) -> WaveRun {
    let r = run_value(&bar.scene());
    let h = |k: usize| &r.histories[&format!("c{k}")];
    let (a, b) = bar.gauges;
    let time: Vec<f64> = h(a).iter().map(|x| x.time).collect();
    let v = [a, b].map(|k| h(k).iter().map(|x| x.velocity[0]).collect::<Vec<f64>>());
    // Each half of the split pulse peaks near v0/2.
    let peak = [0, 1].map(|k| peak_time(&time, &v[k], 0.25 * bar.v0));
    WaveRun {
        speed: (b - a) as f64 / (peak[1] - peak[0]),
        time,
        v,
        peak,
        dt: r.dt,
    }
}

/// Time of the first velocity peak above `threshold` (the pulse's first passage, before any
/// reflection), refined by the parabola through the largest sample and its neighbours.
fn peak_time(t: &[f64], v: &[f64], threshold: f64) -> f64 {
    let start = v.iter().position(|&x| x > threshold).unwrap_or(1).max(1);
    let k = (start..v.len() - 1)
        .find(|&i| v[i] >= v[i - 1] && v[i] >= v[i + 1])
        .unwrap_or(v.len() - 2);
    let (a, b, c) = (v[k - 1], v[k], v[k + 1]);
    let curvature = a - 2.0 * b + c;
    let shift = if curvature < 0.0 {
        0.5 * (a - c) / curvature
    } else {
        0.0
    };
    t[k] + shift * (t[k + 1] - t[k])
}

/// A 1 m block sliding on a 30° incline (φ 20°, joints kn 1e10), rigid or deformable with
/// modulus `young`, after `duration` s.
pub fn incline(young: Option<f64>, duration: f64) -> Value {
    let t = 30f64.to_radians();
    let mut block = json!({"id": "b1", "material": "rock",
        "box": {"center": [0, 0, 0.5], "size": [1, 1, 1]}});
    if let Some(e) = young {
        block["deformable"] = json!({"young": e, "poisson": 0.25});
    }
    json!({
        "version": 1,
        "label": "block on a 30 degree incline",
        "gravity": [G * t.sin(), 0.0, -G * t.cos()],
        "materials": {"rock": {"density": RHO}},
        "joints": {"default": {"kn": 1e10, "ks": 5e9, "friction_deg": 20.0}},
        "blocks": [
            {"id": "base", "material": "rock", "fixed": true,
             "box": {"center": [0, 0, -0.5], "size": [40, 4, 1]}},
            block
        ],
        "control": {"duration": duration, "dt_factor": 0.1, "record_every": 100}
    })
}

/// The L·Kn/E of the eq. (10) check.
pub const EQ10_RATIOS: [f64; 3] = [1.0, 10.0, 100.0];

/// The column of the eq. (10) check: 20 cubes, ζ 0.03 (its first mode near critical).
pub fn eq10_column(ratio: f64) -> Column {
    Column {
        n: 20,
        young: 1e9,
        kn_ratio: ratio,
        indent: 0.0,
        zeta: 0.03,
        duration: 0.6,
    }
}

/// The ten-cube column of the settlement and indentation checks.
pub fn ten_cubes(kn_ratio: f64, indent: f64) -> Column {
    Column {
        n: 10,
        young: 1e9,
        kn_ratio,
        indent,
        zeta: 0.1,
        duration: 0.2,
    }
}

/// The continuum settlement of the top cube's centroid of `c`, ρg(H·z − z²/2)/E, m.
pub fn continuum_top(c: &Column) -> f64 {
    let (h, z) = (c.n as f64, c.n as f64 - 0.5);
    RHO * G * (h * z - 0.5 * z * z) / c.young
}

/// `slopedem bench deformable`: runs every check of docs/deformable.md, prints one JSON line
/// each (with the core count), writes docs/deformable-wave.svg and the generated sections of
/// docs/deformable.md and docs/stability.md.
pub fn bench_deformable(out_dir: &Path) -> anyhow::Result<()> {
    let cores = crate::harness::cores();
    let line = |v: Value| println!("{v}");
    let mut checks = String::from("| check | computed | formula | error |\n|---|---|---|---|\n");
    // Self-weight settlement.
    let c = ten_cubes(1e5, 0.0);
    let r = column(&c);
    let want = continuum_top(&c);
    let got = -r.uz[c.n - 1];
    line(
        json!({"bench": "deformable", "check": "settlement", "cores": cores, "settlement_m": got,
        "continuum_m": want, "dt": r.dt, "steps": r.steps, "wall_seconds": r.wall_seconds}),
    );
    checks.push_str(&format!(
        "| ten 1 m cubes, E 1 GPa, kn 1e14: top centroid settles | {got:.5e} m | ρg(Hz − z²/2)/E = {want:.5e} m | {:.1e} |\n",
        (got - want).abs() / want
    ));
    // Eq. (10).
    for ratio in EQ10_RATIOS {
        let c = eq10_column(ratio);
        let r = column(&c);
        let e = measured_modulus(&c, &r, 4, 14);
        let want = 1.0 / (1.0 / c.young + 1.0 / (ratio * c.young));
        line(
            json!({"bench": "deformable", "check": "eq10", "cores": cores, "kn_ratio": ratio,
            "modulus_pa": e, "eq10_pa": want, "dt": r.dt, "steps": r.steps, "wall_seconds": r.wall_seconds}),
        );
        checks.push_str(&format!(
            "| 20 cubes, L·Kn/E = {ratio}: E_q between cubes 4 and 14 | {e:.5e} Pa | 1/E_q = 1/E + 1/(L·Kn): {want:.5e} Pa | {:.1e} |\n",
            (e - want).abs() / want
        ));
    }
    // Wave speed.
    let mut waves = Vec::new();
    for ratio in [1.0, 10.0] {
        let bar = Bar::standard(ratio);
        let w = wave(&bar);
        let eq = 1.0 / (1.0 / bar.young + 1.0 / (ratio * bar.young));
        let c = (eq / RHO).sqrt();
        line(
            json!({"bench": "deformable", "check": "wave", "cores": cores, "kn_ratio": ratio,
            "speed": w.speed, "expected": c, "dt": w.dt}),
        );
        checks.push_str(&format!(
            "| P-wave through 40 cubes, L·Kn/E = {ratio}: peak-to-peak speed, cubes 16 → 30 | {:.2} m/s | sqrt(E_q/ρ) = {c:.2} m/s | {:.1e} |\n",
            w.speed, (w.speed - c).abs() / c
        ));
        waves.push((ratio, c, bar, w));
    }
    wave_svg(&waves, &out_dir.join("deformable-wave.svg"))?;
    // The rigid limit.
    let t = 0.5;
    let x = |young| {
        let r = run_value(&incline(young, t));
        r.blocks
            .iter()
            .find(|b| b.id == "b1")
            .expect("b1")
            .displacement[0]
    };
    let (xr, xd) = (x(None), x(Some(1e13)));
    line(
        json!({"bench": "deformable", "check": "rigid_limit", "cores": cores, "rigid_m": xr, "deformable_m": xd}),
    );
    checks.push_str(&format!(
        "| block sliding 0.5 s on 30° (φ 20°), E 1e13 Pa | {xd:.6} m | the rigid block's {xr:.6} m | {:.1e} |\n",
        (xd - xr).abs() / xr
    ));
    // The seed's warning.
    let mut table = String::from("| column of ten cubes, E 1 GPa | automatic dt | critical dt | steps for 0.2 s | wall | top settlement | vs continuum |\n|---|---|---|---|---|---|---|\n");
    for (name, c) in [
        ("L·Kn/E = 100, LPs on the faces", ten_cubes(100.0, 0.0)),
        ("η = 0.1, K_n = E/(η·L)", ten_cubes(100.0, 0.1)),
    ] {
        let r = column(&c);
        let got = -r.uz[c.n - 1];
        let want = continuum_top(&c);
        line(
            json!({"bench": "deformable", "check": "indent", "cores": cores, "case": name,
            "dt": r.dt, "critical_dt": r.critical_dt, "steps": r.steps, "wall_seconds": r.wall_seconds,
            "settlement_m": got, "continuum_m": want, "outcome": r.outcome.as_str()}),
        );
        table.push_str(&format!(
            "| {name} | {:.3e} s | {:.3e} s | {} | {:.2} s | {got:.5e} m | {:+.2}% |\n",
            r.dt,
            r.critical_dt,
            r.steps,
            r.wall_seconds,
            100.0 * (got - want) / want
        ));
    }
    table.push_str(&format!(
        "\nMeasured on {cores} cores by `slopedem bench deformable`.\n"
    ));
    checks.push_str(&format!(
        "\nMeasured on {cores} cores by `slopedem bench deformable`.\n"
    ));
    replace_section(&out_dir.join("deformable.md"), &checks)?;
    replace_section(&out_dir.join("stability.md"), &table)?;
    Ok(())
}

/// The markers of the section `slopedem bench deformable` writes into a document.
const SECTION: (&str, &str) = ("<!-- bench deformable -->", "<!-- /bench deformable -->");

/// Replaces the text between the markers of [`SECTION`] in `path` with `body`.
fn replace_section(path: &Path, body: &str) -> anyhow::Result<()> {
    let (open, close) = SECTION;
    let text = std::fs::read_to_string(path)?;
    let (Some(a), Some(b)) = (text.find(open), text.find(close)) else {
        anyhow::bail!("{} has no {open} … {close} section", path.display());
    };
    let out = format!("{}{open}\n{body}{}", &text[..a], &text[b..]);
    std::fs::write(path, out)?;
    Ok(())
}

/// The generated section of `text`, from its heading line to the closing marker (for a
/// writer that regenerates the rest of the document: `slopedem bench stability`).
pub fn generated_section(text: &str) -> Option<String> {
    let (open, close) = SECTION;
    let a = text.find(open)?;
    let b = text[a..].find(close)? + a + close.len();
    // Back to the heading that introduces it.
    let start = text[..a].rfind("\n## ").map(|h| h + 1).unwrap_or(a);
    Some(format!("\n{}\n", &text[start..b]))
}

/// docs/deformable-wave.svg: each bar's two gauge velocities against time in units of L/c
/// (c = sqrt(E_q/ρ)), so that at the right speed the peaks sit 14 apart.
fn wave_svg(waves: &[(f64, f64, Bar, WaveRun)], path: &Path) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let root = SVGBackend::new(path, (900, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "P-wave through 40 deformable cubes: gauge velocity / v0 against t·c/L",
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0f64..30.0, -0.2f64..0.7)?;
    chart
        .configure_mesh()
        .x_desc("t · sqrt(E_q/ρ) / L")
        .y_desc("v / v0")
        .draw()?;
    let colours = [BLUE, RED];
    for (k, (ratio, c, bar, w)) in waves.iter().enumerate() {
        for g in 0..2 {
            let pts = w.time.iter().zip(&w.v[g]).map(|(t, v)| (t * c, v / bar.v0));
            let series = chart.draw_series(LineSeries::new(pts, colours[k].stroke_width(2)))?;
            if g == 0 {
                series
                    .label(format!(
                        "L·Kn/E = {ratio}: cubes {} and {}",
                        bar.gauges.0, bar.gauges.1
                    ))
                    .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colours[k]));
            }
        }
        // Where the peaks belong: the pulse's centre plus the distance at speed c.
        for gauge in [bar.gauges.0, bar.gauges.1] {
            let t = (gauge - bar.centre) as f64;
            chart.draw_series(LineSeries::new([(t, -0.2), (t, 0.7)], BLACK.mix(0.3)))?;
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
