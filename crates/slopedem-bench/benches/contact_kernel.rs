//! Criterion benchmark of one step's contact pass + kick on a 10×10×10 grid (and the drift),
//! so that regressions of the hot loop show. Run: `cargo bench --bench contact_kernel`.

use criterion::{criterion_group, criterion_main, Criterion};
use slopedem_bench::grid::grid_scene;
use slopedem_solver::analysis::dynamic::prepare;
use slopedem_solver::dynamics::{StepMode, Stepper};

fn contact_kernel(c: &mut Criterion) {
    let scene = grid_scene(10, 10, 10, 1);
    let p = prepare(&scene).expect("grid scene sets up");
    let mut model = p.built.model;
    let stepper = Stepper::new(&model, p.built.plan, p.dt);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let lps = model.n_lps();
    let mut group = c.benchmark_group(format!("grid10_{lps}_lps"));
    group.bench_function("forces_and_kick_1thread", |b| {
        pool.install(|| b.iter(|| stepper.forces_and_kick(&mut model, false, StepMode::default())))
    });
    group.bench_function("drift_1thread", |b| {
        pool.install(|| b.iter(|| stepper.drift(&mut model)))
    });
    group.finish();
}

criterion_group!(benches, contact_kernel);
criterion_main!(benches);
