//! Transparent huge pages for the build's large arrays.
//!
//! The build writes some 15 MB of fresh memory for a mesh of 100k triangles (references,
//! binary nodes, the collapse's table, the 8-wide nodes, the leaf records). Mapped 4 KiB at a
//! time, that is nearly 4,000 page faults, and on a virtual machine a fault costs
//! microseconds (~3 µs on the 2-core machine of the benchmarks, measured with a throwaway C
//! loop): milliseconds of the dragon's ~20 ms build. A 2 MiB huge page is one fault for 512
//! of those pages (only whole, aligned 2 MiB pages inside an array can be huge, so an array
//! of a few MiB gets one or two). Linux maps huge pages only
//! for memory that asks for them when its policy (`/sys/kernel/mm/transparent_hugepage/enabled`)
//! is `madvise`, the default of many distributions, so the arrays ask with
//! `madvise(MADV_HUGEPAGE)` before they are first written. Embree's allocator does the same
//! for its BVH memory.
//!
//! A hint only: where the OS has no huge pages to give, or is not Linux, nothing changes, and
//! the contents of the memory are never affected.

/// The size of a transparent huge page on x86-64 and most aarch64 kernels.
const HUGE_PAGE: usize = 2 << 20;

/// Asks the OS to back the memory of `v`'s capacity with huge pages where it can: the kernel
/// uses one for each whole 2 MiB-aligned page of the advised range. Call it before the memory
/// is first written (pages already mapped stay as they are until the kernel's background
/// collapse, if any). Arrays smaller than one huge page are left alone.
pub(crate) fn advise_huge_pages<T>(v: &mut Vec<T>) {
    let bytes = v.capacity() * size_of::<T>();
    if bytes < HUGE_PAGE {
        return;
    }
    advise(v.as_mut_ptr().cast::<u8>(), bytes);
}

/// Advises the 4 KiB pages that hold `bytes` bytes at `ptr`. Rounded outward, not inward:
/// glibc's large allocations start a few bytes into their mapping, and with the mapping's
/// first page advised too, the aligned huge page that starts there can be used.
#[cfg(target_os = "linux")]
fn advise(ptr: *mut u8, bytes: usize) {
    const PAGE: usize = 4096;
    let start = (ptr as usize) / PAGE * PAGE;
    let end = (ptr as usize + bytes).next_multiple_of(PAGE);
    if end > start {
        // SAFETY: [start, end) are mapped pages of this process, the ones holding the array
        // (the first and last may also hold neighbouring data). MADV_HUGEPAGE changes only
        // how the kernel backs them, never their contents, so every allocation in them stays
        // valid. A failure (an old kernel, THP disabled) is ignored: the hint is optional.
        unsafe {
            libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn advise(_ptr: *mut u8, _bytes: usize) {}

#[cfg(test)]
mod tests {
    use super::*;

    /// The advice leaves the contents alone, whether the memory was written before or after.
    #[test]
    fn advice_keeps_the_contents() {
        let mut v: Vec<u64> = (0..1_000_000).collect();
        advise_huge_pages(&mut v);
        assert!(v.iter().enumerate().all(|(i, &x)| x == i as u64));
        let mut w: Vec<u64> = Vec::with_capacity(1_000_000);
        advise_huge_pages(&mut w);
        w.extend(0..1_000_000u64);
        assert!(w.iter().enumerate().all(|(i, &x)| x == i as u64));
        let mut small = vec![7u8; 100];
        advise_huge_pages(&mut small);
        assert_eq!(small, vec![7u8; 100]);
    }
}
