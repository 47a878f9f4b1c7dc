//! Issue 19, item 1: a job with millions of energy records streams them to the store while it
//! runs and keeps none in memory; its finish writes only the summary and the final blocks, so
//! the server stays small and a concurrent submission does not wait on the write lock; and
//! `/result` is assembled from the store and streamed.
//!
//! The real `slopedem serve` binary runs in its own process, so its memory is its own
//! (`VmHWM` of /proc/PID/status: the peak resident set over its whole life). The record count
//! is `SLOPEDEM_STREAM_RECORDS` (default 3,000,000; the figure, 10^7, was measured with
//! it set, see the README).

use super::harness::{spawn_serve, Client};
use serde_json::{json, Value};
use std::time::{Duration, Instant};

/// The server may use at most this much memory, bytes (the issue: under 200 MB at 10^7).
const RSS_BOUND: u64 = 200 << 20;
/// A submission must be answered within this while the big job runs and finishes.
const SUBMIT_BOUND: Duration = Duration::from_secs(1);

/// The server process, killed when the test ends (also when it fails).
struct Serve(std::process::Child);

impl Drop for Serve {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A `VmHWM`/`VmRSS` line of /proc/PID/status, bytes.
fn proc_status_kib(pid: u32, key: &str) -> u64 {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).expect("/proc status");
    let line = text
        .lines()
        .find(|l| l.starts_with(key))
        .unwrap_or_else(|| panic!("{key} in /proc/{pid}/status"));
    let kib: u64 = line
        .split_whitespace()
        .nth(1)
        .and_then(|v| v.parse().ok())
        .expect("a number of kB");
    kib << 10
}

/// The stuck block (it stays on its base) recording every step for `steps` steps.
fn every_step_scene(steps: u64) -> String {
    let mut v: Value =
        serde_json::from_str(include_str!("../../../examples/stuck-block.json")).unwrap();
    v["label"] = "every step".into();
    v["control"]["record_every"] = 1.into();
    v["control"]["max_steps"] = steps.into();
    v["control"]["duration"] = 1e9.into();
    v.to_string()
}

/// Reads `/result` of `id` chunk by chunk (never whole), counting its energy records; returns
/// (records, bytes, the document's last 4 KiB).
async fn stream_result(url: &str, id: &str) -> (u64, u64, String) {
    let mut resp = reqwest::get(format!("{url}/v1/jobs/{id}/result"))
        .await
        .expect("GET /result");
    assert_eq!(resp.status(), 200);
    let (mut records, mut bytes) = (0u64, 0u64);
    let mut tail: Vec<u8> = Vec::new();
    let needle = b"\"kinetic_nonsliding\":";
    while let Some(chunk) = resp.chunk().await.expect("a chunk") {
        bytes += chunk.len() as u64;
        // A needle split across chunks is found in the tail kept from the last one.
        let keep = tail.len().min(needle.len() - 1);
        let mut window = tail[tail.len() - keep..].to_vec();
        window.extend_from_slice(&chunk);
        records += window.windows(needle.len()).filter(|w| w == needle).count() as u64;
        tail.extend_from_slice(&chunk);
        if tail.len() > 8192 {
            tail.drain(..tail.len() - 4096);
        }
    }
    (records, bytes, String::from_utf8_lossy(&tail).into_owned())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_with_millions_of_records_streams_them_and_finishes_in_little_memory() {
    let records: u64 = std::env::var("SLOPEDEM_STREAM_RECORDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3_000_000);
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("slopedem.db");
    let budget = (records + 2).to_string();
    let (child, url) = spawn_serve(&[
        "--db".as_ref(),
        db.as_os_str(),
        "--workers".as_ref(),
        "2".as_ref(),
        "--threads".as_ref(),
        "1".as_ref(),
        "--max-job-records".as_ref(),
        budget.as_ref(),
    ]);
    let pid = child.id();
    let _serve = Serve(child);
    let c = Client::for_url(&url);
    let t0 = Instant::now();
    let id = c.submit(&every_step_scene(records)).await;

    // Submissions every 200 ms through the run and its finish: none may wait a second. The
    // other worker runs them (short jobs), so the store sees writes from both.
    let small = every_step_scene(200);
    let mut slowest = Duration::ZERO;
    let mut posts = 0u32;
    let mut peak_rss = 0u64;
    let job = loop {
        let t = Instant::now();
        let r = c.post("/v1/jobs", &[], Some(&small)).await;
        assert_eq!(r.status, 202, "{}", r.text);
        slowest = slowest.max(t.elapsed());
        posts += 1;
        peak_rss = peak_rss.max(proc_status_kib(pid, "VmRSS:"));
        let job = c.get("/v1/jobs/{id}", &[&id], "").await;
        if job.json["status"] != "queued" && job.json["status"] != "running" {
            break job.json;
        }
        assert!(t0.elapsed() < Duration::from_secs(1800), "{}", job.text);
        tokio::time::sleep(Duration::from_millis(200)).await;
    };
    let run_seconds = t0.elapsed().as_secs_f64();
    assert_eq!(job["status"], "done", "{job}");
    let hwm_run = proc_status_kib(pid, "VmHWM:");

    // The document, assembled from the store and streamed: every record, then the blocks.
    let t1 = Instant::now();
    let (got, bytes, tail) = stream_result(&url, &id).await;
    let result_seconds = t1.elapsed().as_secs_f64();
    let hwm = proc_status_kib(pid, "VmHWM:");
    eprintln!(
        "{}",
        json!({
            "records": records, "run_seconds": run_seconds, "posts": posts,
            "slowest_post_seconds": slowest.as_secs_f64(),
            "peak_rss_mb_sampled": peak_rss >> 20, "vm_hwm_mb_after_run": hwm_run >> 20,
            "result_bytes": bytes, "result_seconds": result_seconds,
            "vm_hwm_mb_after_result": hwm >> 20,
        })
    );
    assert_eq!(
        got,
        records + 1,
        "steps 0..={records} are each recorded once"
    );
    assert!(
        tail.contains("\"blocks\":[") && tail.contains("\"id\":\"b1\"") && tail.ends_with("]}"),
        "{tail}"
    );
    assert!(slowest < SUBMIT_BOUND, "a submission waited {slowest:?}");
    assert!(
        hwm < RSS_BOUND,
        "the server's peak resident set was {} MiB",
        hwm >> 20
    );
}
