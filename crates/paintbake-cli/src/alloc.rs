//! The command's allocator: the system allocator, with large blocks advised onto
//! transparent huge pages.
//!
//! A bake's big buffers (texel geometry, running sums, atlases, first-hit buffers) are
//! fresh memory that the kernel hands out and zeroes one 4 KiB page at a time. At 8192²
//! that page-fault path was half of all samples of rasterising and dilating an atlas
//! (`perf record`; `clear_page_erms` alone a quarter). Linux's default transparent huge
//! page mode here is `madvise`: only memory advised with `MADV_HUGEPAGE` gets 2 MiB pages.
//! So every block of at least [`HUGE_BLOCK`] is advised as it is allocated: a block above
//! 32 MiB is a fresh mapping, advised before its first touch; a smaller one comes from
//! glibc's heaps ([`keep_freed_blocks`]), where the advice reaches pages not yet touched
//! and is a no-op on a block handed out again. Growing blocks (see `realloc`) and every
//! other platform are the system allocator's alone.
//!
//! Measured against the same build without it, alternating runs of `paintbake bake`: the
//! 100k-triangle scale scene at 8192², bake stage 44.2-44.3 s → 35.8-39.1 s (three runs
//! each) and whole command 52.7-53.6 s → 44.2-46.8 s, peak memory 11.69 → 11.80 GB; the
//! demo scene at 2048², bake stage 2.53-2.90 s → 2.17-2.28 s. Outputs are byte-identical.

use std::alloc::{GlobalAlloc, Layout, System};

/// Has glibc's malloc keep freed blocks of up to 32 MiB for reuse instead of handing them
/// back to the kernel, which zeroes every page again when the next block asks for it.
///
/// By default glibc maps such blocks fresh and unmaps them when freed, once per painting:
/// each painting's decoded images and first-hit buffers (9.4 MB each at 768²), a quarter
/// of a 1024² bake's kernel time (`clear_page_erms`). With blocks up to 32 MiB (the most
/// glibc allows) taken from its heaps, and a heap's free top kept up to 64 MiB, three
/// alternating runs of `paintbake bake` on the demo scene at 1024² loaded the images in
/// 0.095-0.108 s instead of 0.127-0.203 s and baked in 0.78-0.83 s instead of 0.82-1.01
/// s, with 0.16-0.17 s of system time instead of 0.26-0.57 s. The price is memory held
/// for reuse: the 2048² bake peaked at 924 MB instead of 765 MB, the demo at 444 MB
/// instead of 417 MB; at 8192² (11.9 GB) and with 1000 paintings (353 MB) the peak is
/// unchanged. Larger blocks (atlases from 2048² up) are mapped as before.
///
/// And with one arena (`M_ARENA_MAX`): glibc gives a thread that finds the main arena
/// locked an arena of its own, whose heaps grow in 64 MiB mappings that glibc unmaps as
/// soon as they are empty, so the worker threads' blocks of a few MiB came from fresh
/// pages over and over (`strace` showed 64 MiB heaps mapped and unmapped through the
/// finish). In one arena every thread's blocks come from the main heap, which keeps its
/// free top. A 2048² demo bake spent 0.24 s in the kernel instead of 0.50 s, with 73k
/// page faults instead of 76k and a peak of 488 MB instead of 504 MB; six alternating
/// runs: bake stage 1.722 s instead of 1.773 s (median), 3.25 instead of 3.38 CPU
/// seconds. The threads sharing one lock costs nothing measurable: the bake allocates
/// large blocks, not a block per texel.
///
/// The allocator calls it once, at the process's first allocation: that happens while the
/// runtime starts, before `main` and before any other thread, which glibc asks of mallopt
/// (it changes parameters that every allocation reads without a lock).
fn keep_freed_blocks() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes three of glibc's malloc parameters, and runs before any
    // other thread exists (see above). Its result (1 on success) is a hint's: a refused
    // value leaves glibc's default, which is correct, only slower.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 64 << 20);
        libc::mallopt(libc::M_ARENA_MAX, 1);
    }
}

/// Whether [`keep_freed_blocks`] has run. `Once` neither allocates nor blocks once done,
/// so the allocator may use it.
static TUNED: std::sync::Once = std::sync::Once::new();

/// Blocks from this size up are advised onto huge pages: a few huge pages' worth, so that
/// the advice covers most of the block (only whole 2 MiB pages inside it can be huge).
pub const HUGE_BLOCK: usize = 8 << 20;

/// [`System`], advising blocks of [`HUGE_BLOCK`] and more onto transparent huge pages.
pub struct HugePageAlloc;

/// Advises the pages wholly inside `ptr..ptr + size` onto huge pages. The advice is a
/// hint: its failure (a kernel without transparent huge pages) changes nothing.
#[cfg(target_os = "linux")]
fn advise(ptr: *mut u8, size: usize) {
    if ptr.is_null() || size < HUGE_BLOCK {
        return;
    }
    let page = 4096;
    let start = (ptr as usize).next_multiple_of(page);
    let end = (ptr as usize + size) / page * page;
    if end > start {
        // SAFETY: `start..end` lies inside the block the system allocator just returned,
        // which this process owns; MADV_HUGEPAGE only sets a flag on those pages'
        // mapping and neither moves nor changes their contents.
        unsafe {
            libc::madvise(start as *mut libc::c_void, end - start, libc::MADV_HUGEPAGE);
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn advise(_ptr: *mut u8, _size: usize) {}

// SAFETY: every method forwards to `System` with the caller's arguments and returns what
// it returned; `advise` only hints at how the returned pages are backed.
unsafe impl GlobalAlloc for HugePageAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        TUNED.call_once(keep_freed_blocks);
        // SAFETY: forwarded with the caller's guarantees about `layout`.
        let ptr = unsafe { System.alloc(layout) };
        advise(ptr, layout.size());
        ptr
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        TUNED.call_once(keep_freed_blocks);
        // SAFETY: as for `alloc`. A fresh mapping's zeroed pages are not touched until
        // used, so the advice still comes first; a block from the heaps is zeroed by
        // glibc, as `alloc`'s blocks are by their first use.
        let ptr = unsafe { System.alloc_zeroed(layout) };
        advise(ptr, layout.size());
        ptr
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from this allocator, that is from `System`, with `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: forwarded with the caller's guarantees about `ptr`, `layout` and
        // `new_size`. A growing block is not advised: the system moves a large block by
        // remapping its pages to a new address, which splits any huge page the two
        // addresses do not share an alignment for (growing the texel list this way made
        // rasterising a 2048² atlas 0.1 s slower).
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    /// The mapping that holds `address`, as /proc/self/smaps describes it.
    fn mapping_of(address: usize) -> String {
        let smaps = std::fs::read_to_string("/proc/self/smaps").expect("Linux has smaps");
        let mut current: Option<String> = None;
        for line in smaps.lines() {
            let range = line.split_whitespace().next().unwrap_or("");
            if let Some((from, to)) = range.split_once('-')
                && let (Ok(from), Ok(to)) = (
                    usize::from_str_radix(from, 16),
                    usize::from_str_radix(to, 16),
                )
            {
                if let Some(found) = current.take() {
                    return found;
                }
                if (from..to).contains(&address) {
                    current = Some(String::new());
                }
                continue;
            }
            if let Some(text) = current.as_mut() {
                text.push_str(line);
                text.push('\n');
            }
        }
        current.expect("the address is mapped")
    }

    fn advised(text: &str) -> bool {
        text.lines()
            .find_map(|l| l.strip_prefix("VmFlags:"))
            .is_some_and(|flags| flags.split_whitespace().any(|f| f == "hg"))
    }

    /// The test binary runs on this allocator too (main.rs sets it). One test, so that no
    /// other test's large blocks move glibc's counters while it reads them.
    ///
    /// A large vector's pages are advised (`hg`, whatever the system's huge page mode),
    /// allocated or zeroed; a small one's are not. With `keep_freed_blocks` in effect (the
    /// allocator's first allocation ran it, before the tests started), a 16 MiB block
    /// comes from one of glibc's heaps, which keep freed blocks, and not from a mapping of
    /// its own, which glibc unmaps when the block is freed (by default from 128 KiB up,
    /// rising only with the blocks freed so far); glibc counts the bytes of such mappings
    /// (`hblkhd`). The binary's other tests allocate far less at a time.
    #[test]
    fn large_blocks_are_advised_and_kept() {
        // The small block first, so that it cannot land in a large one's freed pages.
        let small = vec![1u8; 64 << 10];
        assert!(!advised(&mapping_of(small.as_ptr() as usize + 1024)));
        let large = vec![1u8; 4 * super::HUGE_BLOCK];
        let middle = large.as_ptr() as usize + large.len() / 2;
        assert!(advised(&mapping_of(middle)), "{}", mapping_of(middle));
        let zeroed = vec![0u64; super::HUGE_BLOCK];
        let middle = zeroed.as_ptr() as usize + zeroed.len() * 4;
        assert!(advised(&mapping_of(middle)), "{}", mapping_of(middle));

        #[cfg(target_env = "gnu")]
        {
            // SAFETY: mallinfo2 only reads glibc's allocation counters.
            let mapped = || unsafe { libc::mallinfo2() }.hblkhd;
            let before = mapped();
            let block = vec![1u8; 16 << 20];
            let after = mapped();
            assert!(
                after < before + block.len(),
                "{before} → {after} bytes mapped alone"
            );
            let larger = vec![1u8; 40 << 20];
            assert!(
                mapped() >= after + larger.len(),
                "larger blocks are still mapped"
            );
        }
    }
}
