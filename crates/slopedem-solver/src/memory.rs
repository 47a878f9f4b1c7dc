//! Process memory readings, for the set-up trace (`SLOPEDEM_MEMTRACE=1`) and the benchmarks.

/// Peak resident set size of this process (VmHWM), bytes; 0 where /proc is unavailable.
pub fn peak_rss_bytes() -> u64 {
    proc_status_kb("VmHWM:")
}

/// Current resident set size of this process (VmRSS), bytes; 0 where /proc is unavailable.
pub fn rss_bytes() -> u64 {
    proc_status_kb("VmRSS:")
}

/// A `/proc/self/status` field given in kB, as bytes.
fn proc_status_kb(key: &str) -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines().find(|l| l.starts_with(key)).and_then(|l| {
                l.split_whitespace()
                    .nth(1)
                    .and_then(|k| k.parse::<u64>().ok())
            })
        })
        .map(|kb| kb * 1024)
        .unwrap_or(0)
}

/// With `SLOPEDEM_MEMTRACE` set, prints the resident and peak memory (MiB) after a set-up
/// stage to stderr: where the set-up's memory goes (`slopedem bench grid`, README).
pub fn memtrace(stage: &str) {
    if std::env::var_os("SLOPEDEM_MEMTRACE").is_some() {
        eprintln!(
            "memtrace {stage}: rss {} MiB, peak {} MiB",
            rss_bytes() >> 20,
            peak_rss_bytes() >> 20
        );
    }
}
