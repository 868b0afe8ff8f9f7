//! The command's allocator: the system allocator, with large blocks advised onto
//! transparent huge pages.
//!
//! A bake's big buffers (texel geometry, running sums, atlases, first-hit buffers) are
//! fresh memory that the kernel hands out and zeroes one 4 KiB page at a time. At 8192²
//! that page-fault path was half of all samples of rasterising and dilating an atlas
//! (`perf record`; `clear_page_erms` alone a quarter). Linux's default transparent huge
//! page mode here is `madvise`: only memory advised with `MADV_HUGEPAGE` gets 2 MiB pages.
//! So every block of at least [`HUGE_BLOCK`] is advised as it is allocated, before it is
//! first touched; smaller blocks, growing blocks (see `realloc`) and every other platform
//! are the system allocator's alone.
//!
//! Measured against the same build without it, alternating runs of `paintbake bake`: the
//! 100k-triangle scale scene at 8192², bake stage 44.2-44.3 s → 35.8-39.1 s (three runs
//! each) and whole command 52.7-53.6 s → 44.2-46.8 s, peak memory 11.69 → 11.80 GB; the
//! demo scene at 2048², bake stage 2.53-2.90 s → 2.17-2.28 s. Outputs are byte-identical.

use std::alloc::{GlobalAlloc, Layout, System};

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
        // SAFETY: forwarded with the caller's guarantees about `layout`.
        let ptr = unsafe { System.alloc(layout) };
        advise(ptr, layout.size());
        ptr
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: as for `alloc`. The system's zeroed blocks of this size are fresh
        // mappings that are not touched until used, so the advice still comes first.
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

    /// The test binary runs on this allocator too (main.rs sets it): a large vector's
    /// pages are advised (`hg`, whatever the system's huge page mode), allocated or
    /// zeroed; a small one's are not.
    #[test]
    fn large_blocks_are_advised_onto_huge_pages() {
        // The small block first, so that it cannot land in a large one's freed pages.
        let small = vec![1u8; 64 << 10];
        assert!(!advised(&mapping_of(small.as_ptr() as usize + 1024)));
        let large = vec![1u8; 4 * super::HUGE_BLOCK];
        let middle = large.as_ptr() as usize + large.len() / 2;
        assert!(advised(&mapping_of(middle)), "{}", mapping_of(middle));
        let zeroed = vec![0u64; super::HUGE_BLOCK];
        let middle = zeroed.as_ptr() as usize + zeroed.len() * 4;
        assert!(advised(&mapping_of(middle)), "{}", mapping_of(middle));
    }
}
