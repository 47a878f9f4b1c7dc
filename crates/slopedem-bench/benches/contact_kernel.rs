//! Criterion benchmark of one step on a 10×10×10 grid through the solver's step protocol:
//! a plain step (contact pass, kick and drift fused) and a looked-at step (contact pass with
//! slip bookkeeping, kick with energies, separate drift), so that regressions of the hot loop
//! show. Run: `cargo bench --bench contact_kernel`.

use criterion::{criterion_group, criterion_main, Criterion};
use slopedem_bench::grid::grid_scene;
use slopedem_solver::analysis::dynamic::prepare;
use slopedem_solver::dynamics::Simulation;
use std::ops::ControlFlow;

fn contact_kernel(c: &mut Criterion) {
    let scene = grid_scene(10, 10, 10, 1);
    let p = prepare(scene).expect("grid scene sets up");
    let mut sim = Simulation::new(p.built, p.dt);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let lps = sim.model().n_lps();
    let mut group = c.benchmark_group(format!("grid10_{lps}_lps"));
    group.bench_function("step_1thread", |b| {
        pool.install(|| b.iter(|| sim.advance(false, |_| ControlFlow::<()>::Continue(()))))
    });
    group.bench_function("looked_step_1thread", |b| {
        pool.install(|| b.iter(|| sim.advance(true, |_| ControlFlow::<()>::Continue(()))))
    });
    group.finish();
}

criterion_group!(benches, contact_kernel);
criterion_main!(benches);
