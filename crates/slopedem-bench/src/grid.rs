//! `slopedem bench grid` (contract section 3): an A×B×C grid of unit cubes on a fixed base,
//! set-up timed apart from the steps, one JSON line out.

use super::{peak_rss_bytes, rss_bytes, GridArgs};
use serde_json::json;
use slopedem_solver::analysis::stop::SceneStop;
use slopedem_solver::analysis::{dynamic, NoObserver, RunOptions};
use slopedem_solver::dynamics::Simulation;
use slopedem_solver::scene::{
    BlockSpec, BoxSpec, ContactsSpec, Control, Damping, JointSpec, Material, Scene, Stop,
};
use std::collections::BTreeMap;
use std::time::Instant;

/// The benchmark scene: unit cubes (ρ 2600) touching face to face on one fixed base,
/// gravity −9.81 z, kn 1e10, ks 5e9, φ 30°, automatic dt, `steps` steps, no damping.
pub fn grid_scene(nx: usize, ny: usize, nz: usize, steps: u64) -> Scene {
    let mut blocks = Vec::with_capacity(nx * ny * nz + 1);
    blocks.push(BlockSpec {
        id: "base".into(),
        material: "rock".into(),
        fixed: true,
        box_: Some(BoxSpec {
            center: [nx as f64 / 2.0, ny as f64 / 2.0, -0.5],
            size: [nx as f64 + 2.0, ny as f64 + 2.0, 1.0],
            rotation: None,
        }),
        polyhedron: None,
        velocity: None,
        angular_velocity: None,
        deformable: None,
    });
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                blocks.push(BlockSpec {
                    id: format!("g{i}_{j}_{k}"),
                    material: "rock".into(),
                    fixed: false,
                    box_: Some(BoxSpec {
                        center: [i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5],
                        size: [1.0, 1.0, 1.0],
                        rotation: None,
                    }),
                    polyhedron: None,
                    velocity: None,
                    angular_velocity: None,
                    deformable: None,
                });
            }
        }
    }
    let mut materials = BTreeMap::new();
    materials.insert("rock".to_string(), Material { density: 2600.0 });
    let mut joints = BTreeMap::new();
    joints.insert(
        "default".to_string(),
        JointSpec {
            friction_deg: 30.0,
            cohesion: 0.0,
            tensile_strength: 0.0,
            kn: Some(1e10),
            ks: Some(5e9),
            wave: None,
            rock: None,
            infill: None,
            drained: false,
        },
    );
    Scene {
        version: 1,
        label: format!("bench grid {nx}x{ny}x{nz}"),
        gravity: [0.0, 0.0, -9.81],
        materials,
        joints,
        blocks: Some(blocks),
        slope: None,
        contacts: ContactsSpec::default(),
        control: Control {
            duration: f64::MAX,
            max_steps: steps,
            dt: None,
            dt_factor: 0.1,
            damping: Damping::default(),
            stop: Stop::default(),
            record_every: steps.max(1),
            rotation: true,
            analysis: Default::default(),
            fos: None,
            max_wall_seconds: None,
            initial: None,
            history: None,
        },
        loads: None,
    }
}

/// Runs the grid benchmark and prints its JSON line.
pub fn bench_grid(args: &GridArgs) -> anyhow::Result<()> {
    let threads = args.threads.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let line = pool.install(|| -> anyhow::Result<serde_json::Value> {
        let t0 = Instant::now();
        let mut scene = grid_scene(args.nx, args.ny, args.nz, args.steps);
        if args.equilibrium {
            scene.control.initial = Some(slopedem_solver::scene::Initial::Equilibrium);
        }
        if args.water {
            // A water table above the whole grid: every contact face is wet.
            scene.loads = Some(slopedem_solver::scene::LoadsSpec {
                water: Some(slopedem_solver::scene::WaterSpec {
                    unit_weight: 9810.0,
                    level: Some(args.nz as f64 + 1.0),
                    profile: None,
                }),
                ..Default::default()
            });
        }
        slopedem_solver::scene::validate_scene(&scene)?;
        slopedem_solver::memory::memtrace("scene generated");
        // The bench owns its scene: set-up takes the block list and releases it.
        let mut p = dynamic::prepare(scene)?;
        slopedem_solver::memory::memtrace("prepared (time step chosen)");
        if args.full_plan {
            p.built.force_full_plan(p.dt);
        }
        let setup_seconds = t0.elapsed().as_secs_f64();
        let blocks = p.built.model.blocks.n_free;
        let contacts = p.built.model.n_contacts();
        let lps = p.built.model.n_lps();
        let plan = p.built.plan;
        let (model_blocks, model_contacts, model_lps) = p.built.model.heap_bytes();
        let rss_after_setup = rss_bytes();
        let initial = p.built.start.as_ref().map(|s| s.report.clone());
        let dt = p.dt;
        let mut line = json!({
            "bench": "grid",
            "nx": args.nx, "ny": args.ny, "nz": args.nz,
            "blocks": blocks,
            "contacts": contacts,
            "lumped_points": lps,
            "threads": threads,
            "cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
            "full_plan": args.full_plan,
            "plan": format!("{plan:?}"),
            "dt": dt,
            "setup_seconds": setup_seconds,
            "rss_after_setup_bytes": rss_after_setup,
            "model_bytes": { "blocks": model_blocks, "contacts": model_contacts, "lumped_points": model_lps,
                             "total": model_blocks + model_contacts + model_lps },
            "initial": initial,
        });
        let timed = timed_steps(p, args.steps)?;
        let ns_per_block_step = timed["step_seconds"].as_f64().unwrap_or(0.0) * 1e9
            / (timed["steps"].as_u64().unwrap_or(0).max(1) as f64 * blocks.max(1) as f64);
        if let (Some(o), Some(t)) = (line.as_object_mut(), timed.as_object()) {
            o.extend(t.clone());
            o.insert("ns_per_block_step".into(), json!(ns_per_block_step));
        }
        Ok(line)
    })?;
    println!("{line}");
    Ok(())
}

/// `steps` of a prepared scene timed like the grid's (no stop rule, a record at the start and
/// the end), with the floor they are judged against: `{steps, step_seconds, ns_per_lp_step,
/// floor, floor_ratio, state_hash, peak_rss_bytes}` (the peak before the triad's arrays).
pub fn timed_steps(mut p: dynamic::Prepared, steps: u64) -> anyhow::Result<serde_json::Value> {
    p.scene.control.max_steps = steps;
    p.scene.control.duration = f64::MAX;
    p.scene.control.record_every = steps.max(1);
    p.scene.control.stop = Stop {
        mode: slopedem_solver::scene::StopMode::None,
        ..Stop::default()
    };
    let lps = p.built.model.n_lps();
    let (b, c, l) = p.built.model.heap_bytes();
    let t = Instant::now();
    let mut rule = SceneStop::new(p.scene.control.stop);
    let sim = Simulation::new(p.built, p.dt);
    let run = dynamic::drive(
        &p.scene,
        sim,
        &mut rule,
        0,
        &RunOptions::default(),
        &mut NoObserver,
        t,
    )?;
    let step_seconds = t.elapsed().as_secs_f64();
    let done = run.end.steps;
    let ns = step_seconds * 1e9 / (done.max(1) as f64 * lps.max(1) as f64);
    let peak_rss = peak_rss_bytes();
    let floor = crate::floor::floor(b + c + l, lps, crate::floor::triad_gbps());
    let ratio = ns / floor["floor_ns_per_lp_step"].as_f64().unwrap_or(f64::NAN);
    Ok(json!({
        "steps": done,
        "step_seconds": step_seconds,
        "ns_per_lp_step": ns,
        "floor": floor,
        "floor_ratio": ratio,
        "state_hash": state_hash(&run.built.model),
        "outcome": run.end.outcome.as_str(),
        "peak_rss_bytes": peak_rss,
    }))
}

/// SHA-256 (first 16 hex digits) of the bits of every free block's position, orientation and
/// velocity: equal across thread counts when the solver is deterministic.
pub fn state_hash(m: &slopedem_solver::dynamics::Model) -> String {
    use sha2::{Digest, Sha256};
    let b = &m.blocks;
    let mut h = Sha256::new();
    for i in 0..b.n_free {
        for x in b.pos[i]
            .iter()
            .chain(&b.quat[i])
            .chain(&b.vel[i])
            .chain(&b.ang_mom[i])
        {
            h.update(x.to_bits().to_le_bytes());
        }
    }
    h.finalize()
        .iter()
        .take(8)
        .map(|b| format!("{b:02x}"))
        .collect()
}
