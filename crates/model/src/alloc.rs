//! Process-wide allocator policy for training and inference.
//!
//! A training step allocates and frees the same activation and gradient buffers every step (candle returns a
//! fresh buffer from every op). glibc's malloc serves blocks above its mmap threshold (128 KiB at start,
//! raised on the fly) with `mmap` and gives them back with `munmap`, and trims the heap's top once more than its
//! trim threshold is free, so the next step page-faults the same memory back in and zeroes it again. Measured
//! (`perf stat -e page-faults kinseg bench --model dual --width 0.125 --size 128x160 --batch 4 --train --runs 20`,
//! 2026-12-21): 246 538 page faults without these settings, about 29 000 with them (28 826–29 027 in three
//! runs), and the median training step 177 → 144 ms (three interleaved pairs on the 2-core development machine).
//! [`retain_freed_memory`] sets the thresholds so that freed blocks stay in the process for reuse. It changes
//! no numerical result; the peak resident memory stays the step's own peak plus fragmentation (measured in
//! `benches/side_by_side.py`).

/// The largest block served from the heap rather than by `mmap` (glibc's ceiling for this setting on 64-bit).
pub const MMAP_THRESHOLD_BYTES: i32 = 32 << 20;
/// Free memory at the heap's top that glibc keeps instead of returning it to the OS.
pub const TRIM_THRESHOLD_BYTES: i32 = 1 << 30;
/// Extra memory requested from the OS whenever the heap grows, so that it grows in few large steps.
pub const TOP_PAD_BYTES: i32 = 64 << 20;

/// Keeps freed memory in the process (glibc on Linux: `mallopt` of the mmap threshold, the trim threshold and
/// the top pad; elsewhere nothing). Call it once, early, from a program's `main`; a library never calls it.
/// Returns whether every setting was taken.
pub fn retain_freed_memory() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        let settings = [
            (libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES),
            (libc::M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES),
            (libc::M_TOP_PAD, TOP_PAD_BYTES),
        ];
        // SAFETY: `mallopt` only changes malloc's tuning parameters; it takes plain integers and is safe to
        // call at any time (glibc serialises it with the arenas' locks).
        #[allow(unsafe_code)]
        settings
            .iter()
            .all(|&(param, value)| unsafe { libc::mallopt(param, value) } == 1)
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    #[test]
    fn glibc_takes_every_setting() {
        // glibc rejects (returns 0) an mmap threshold above its 32 MiB ceiling (half its 64 MiB heap size on
        // 64-bit): the constants must stay inside its limits.
        assert!(retain_freed_memory());
    }
}
