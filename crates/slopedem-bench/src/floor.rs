//! The memory-bandwidth floor of the step loop (issue 20): a STREAM triad measured in the
//! benchmark's own process and thread pool, and the bytes one lumped-point step must move at
//! least, derived from the model's layout. `bench grid` and `bench slope --steps` report their
//! ns per LP-step against it, so the figure means the same on any machine.

use rayon::prelude::*;
use std::time::Instant;

/// Elements of each triad array: 2²⁴ doubles (128 MiB), far beyond any last-level cache.
const TRIAD_LEN: usize = 1 << 24;
/// Elements per parallel chunk of the triad.
const TRIAD_CHUNK: usize = 1 << 16;
/// Passes timed; the best counts (STREAM's rule).
const TRIAD_PASSES: usize = 7;

/// Sustained bandwidth of a[i] = b[i] + s·c[i] on the current rayon pool, GB/s (10⁹ bytes),
/// counting 24 bytes per element as STREAM does (two loads, one store).
pub fn triad_gbps() -> f64 {
    let b = vec![1.0f64; TRIAD_LEN];
    let c = vec![2.0f64; TRIAD_LEN];
    let mut a = vec![0.0f64; TRIAD_LEN];
    let s = 3.0;
    let mut best = f64::INFINITY;
    for _ in 0..TRIAD_PASSES {
        let t = Instant::now();
        a.par_chunks_mut(TRIAD_CHUNK)
            .zip(b.par_chunks(TRIAD_CHUNK))
            .zip(c.par_chunks(TRIAD_CHUNK))
            .for_each(|((a, b), c)| {
                for ((a, b), c) in a.iter_mut().zip(b).zip(c) {
                    *a = b + s * c;
                }
            });
        best = best.min(t.elapsed().as_secs_f64());
        std::hint::black_box(&a);
    }
    (24 * TRIAD_LEN) as f64 / best / 1e9
}

/// The floor of one run: bytes the step must read at least once per lumped point (the
/// model's heap: block, contact and LP state, `model_bytes` over `lps`), and the ns per
/// LP-step that moving them at `gbps` takes. A lower bound: writes and re-reads of block
/// state by the contact gather come on top.
pub fn floor(model_bytes: usize, lps: usize, gbps: f64) -> serde_json::Value {
    let bytes = model_bytes as f64 / lps.max(1) as f64;
    serde_json::json!({
        "triad_gbps": gbps,
        "bytes_per_lp_step": bytes,
        "floor_ns_per_lp_step": bytes / gbps,
    })
}
