//! glibc's allocator set up for tensor buffers.
//!
//! A ViT forward allocates and frees buffers of one to a few megabytes in every op. glibc serves
//! blocks above its mmap threshold (128 KiB at start, raised to at most 32 MiB as large blocks
//! are freed) with fresh `mmap`s and returns freed heap tops above its trim threshold to the
//! system, so such a process page-faults each op's output in again. In the DINOv2 criterion
//! bench that was 64–81 ms a forward against 45–52 ms with the thresholds raised (in turn, one
//! sitting; `docs/results/performance.md`); `skil describe`, whose thresholds had already
//! risen, gained 4 %.
//!
//! There is no crate for this: it is two `mallopt` calls. Raising the trim threshold alone made the same
//! bench slower (118 ms): both are needed. Other allocators and other C libraries are left as
//! they are.

/// Largest block glibc serves from its heap instead of a fresh `mmap`: 32 MiB, the most glibc
/// accepts on 64-bit systems (a ViT-S attention score tensor at 224² is 1.6 MB).
pub const MMAP_THRESHOLD: usize = 32 << 20;
/// Free memory at the heap's top glibc keeps instead of returning it to the system (1 GiB).
pub const TRIM_THRESHOLD: usize = 1 << 30;

/// Raises glibc's mmap and trim thresholds to [`MMAP_THRESHOLD`] and [`TRIM_THRESHOLD`], so
/// freed tensor buffers are reused instead of mapped and faulted in again; returns whether it
/// did (false on other C libraries, or when glibc refused). Call it once, early in `main`
/// (the `skil` binary and the benches do). The cost is memory a run has freed staying in the
/// process, up to the trim threshold.
pub fn keep_freed_tensor_buffers() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        let to_int = |v: usize| libc::c_int::try_from(v).unwrap_or(libc::c_int::MAX);
        // SAFETY: `mallopt` only sets two of glibc's allocator parameters; it is called with
        // valid option constants and values, and takes effect for later allocations.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, to_int(MMAP_THRESHOLD)) == 1
                && libc::mallopt(libc::M_TRIM_THRESHOLD, to_int(TRIM_THRESHOLD)) == 1
        }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        false
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn glibc_takes_the_thresholds() {
        #[cfg(all(target_os = "linux", target_env = "gnu"))]
        assert!(super::keep_freed_tensor_buffers());
    }
}
