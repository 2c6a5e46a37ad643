//! What a benchmark says about the machine it ran on and what it used: the
//! CPU's model, and the process's peak memory (which a benchmark can reset
//! between the rows it measures).

/// The CPU's model name, from /proc/cpuinfo where there is one.
pub fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|info| {
            info.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| format!("unknown CPU ({})", std::env::consts::ARCH))
}

/// The most memory this process has held since it started or since the last
/// [`reset_peak_memory`], in MiB (Linux's `VmHWM`), if known.
pub fn peak_memory_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// Starts [`peak_memory_mib`] again from what the process holds now, so each
/// row of a benchmark reports its own peak. Returns whether that worked (it
/// needs Linux's `/proc/self/clear_refs`); where not, peaks are the process's.
pub fn reset_peak_memory() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// The threads a pool of `threads` has (0: one per core).
pub fn resolved_threads(threads: usize) -> usize {
    match threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    }
}
