//! Running sums that exist only where a painting wrote them.
//!
//! A view painting (paper 4.4) colours the part of the mesh its camera sees and its mask
//! lets through (the demo's, about a seventh of the surface); its sums, a mask and a four-lane value per
//! shade, were 36 bytes per surface point over the whole atlas all the same. At 8192² the
//! scale scene's one view painting held 1.8 GiB of sums, most of them zero, and they were
//! the bake's peak. Here the points are grouped in blocks of [`BLOCK`], and a block gets
//! memory the first time a value that is not zero is written into it; a block without
//! reads as zeros, which is exactly what the dense buffer held there, so every sum and
//! every atlas made from them keeps its bits.
//!
//! The points are the atlas's texels and then their instance copies
//! ([`crate::atlas::TexelGeometry::copies`]), and the bake walks each of the two in runs
//! of [`super::accumulate::RUN_TEXELS`]. The copies start on a block boundary of their
//! own, so that every run owns whole blocks and the runs can write in parallel.

use std::marker::PhantomData;
use std::sync::atomic::{AtomicUsize, Ordering};

use bytemuck::Pod;

/// Points per block: 1 KiB of four-lane sums, small enough that a view painting's blocks
/// follow the outline of what it sees. The demo's side view of the vase paints 32% of the
/// texels of a 1024² atlas and writes 41% of the blocks of 64 points (58% of blocks of
/// 256, 37% of blocks of 32); at 8192² a block is a 128th of a row.
pub(super) const BLOCK: usize = 64;

/// A block of points that nothing has been written to.
const NO_BLOCK: u32 = u32::MAX;

/// Sums of one kind (a view painting's mask, or one of its shades) over the surface
/// points: `split` texels, then the copies.
///
/// The written blocks sit one after another in one store, in the order they were first
/// written (which varies with the threads from run to run; no value depends on it). The
/// store is a zeroed block as large as the dense buffer would be, but only
/// the blocks in use are ever touched, and a fresh mapping's untouched pages take no
/// memory; packed together, the blocks in use also fill the huge pages they touch. A
/// block per allocation instead kept its memory after the sums were dropped: glibc keeps
/// freed 4 KiB blocks in its heaps, so the 8192² bake's finish held 0.4 GiB more.
pub(super) struct SparseSums<T> {
    split: usize,
    len: usize,
    /// Per block of points: its place in `store`, in blocks, or [`NO_BLOCK`].
    slots: Vec<u32>,
    store: Vec<T>,
    /// Blocks of `store` handed out.
    used: AtomicUsize,
}

impl<T: Pod + Send> SparseSums<T> {
    /// Zero sums for `texels` texels followed by `copies` instance copies.
    pub(super) fn new(texels: usize, copies: usize) -> Self {
        let blocks = texels.div_ceil(BLOCK) + copies.div_ceil(BLOCK);
        assert!(
            blocks < NO_BLOCK as usize,
            "more blocks than slots can name"
        );
        SparseSums {
            split: texels,
            len: texels + copies,
            slots: vec![NO_BLOCK; blocks],
            store: bytemuck::zeroed_vec(blocks * BLOCK),
            used: AtomicUsize::new(0),
        }
    }

    /// The block and the offset in it of point `i`.
    fn locate(&self, i: usize) -> (usize, usize) {
        if i < self.split {
            (i / BLOCK, i % BLOCK)
        } else {
            let j = i - self.split;
            (self.split.div_ceil(BLOCK) + j / BLOCK, j % BLOCK)
        }
    }

    /// The sum at point `i`.
    pub(super) fn get(&self, i: usize) -> T {
        debug_assert!(i < self.len);
        let (block, at) = self.locate(i);
        match self.slots[block] {
            NO_BLOCK => T::zeroed(),
            slot => self.store[slot as usize * BLOCK + at],
        }
    }

    /// Sets the sum at point `i`.
    pub(super) fn put(&mut self, i: usize, value: T) {
        debug_assert!(i < self.len);
        let (block, at) = self.locate(i);
        let used = self.used.get_mut();
        let Some(slot) = block_to_write(&mut self.slots[block], &value, || {
            *used += 1;
            *used - 1
        }) else {
            return;
        };
        self.store[slot * BLOCK + at] = value;
    }

    /// The blocks of the points `first..end` (the texels, or the copies) in runs of
    /// `run` points, each run owning its blocks.
    pub(super) fn runs(&mut self, first: usize, end: usize, run: usize) -> Vec<SparseRun<'_, T>> {
        debug_assert!(run.is_multiple_of(BLOCK) && (first == 0 || first == self.split));
        let (from, _) = self.locate(first);
        let blocks = (end - first).div_ceil(BLOCK);
        let store = Store {
            ptr: self.store.as_mut_ptr(),
            blocks: self.store.len() / BLOCK,
            used: &self.used,
            _store: PhantomData,
        };
        self.slots[from..from + blocks]
            .chunks_mut(run / BLOCK)
            .map(|slots| SparseRun { slots, store })
            .collect()
    }

    /// Forgets the copies (once they are folded into their texels).
    pub(super) fn truncate_to_texels(&mut self) {
        self.slots.truncate(self.split.div_ceil(BLOCK));
        self.len = self.split;
    }

    /// Bytes of the blocks written so far.
    #[cfg(test)]
    pub(super) fn heap_bytes(&mut self) -> usize {
        *self.used.get_mut() * BLOCK * std::mem::size_of::<T>()
    }
}

/// The block a write of `value` lands in, given its block's `slot`: the block the slot
/// has, or a fresh one from `take` (which the slot keeps) the first time a value that is
/// not zero is written there; `None` for a zero written where no block is, which changes
/// nothing a read sees.
#[inline]
fn block_to_write<T: Pod>(
    slot: &mut u32,
    value: &T,
    take: impl FnOnce() -> usize,
) -> Option<usize> {
    match *slot {
        NO_BLOCK if is_zero(value) => None,
        NO_BLOCK => {
            let fresh = take();
            *slot = fresh as u32;
            Some(fresh)
        }
        block => Some(block as usize),
    }
}

/// Whether every byte of `value` is zero. -0.0 is not: it is kept, as a dense buffer
/// would keep it.
fn is_zero<T: Pod>(value: &T) -> bool {
    bytemuck::bytes_of(value).iter().all(|&b| b == 0)
}

/// The store of a [`SparseSums`] as its runs share it: a block is handed out to one run
/// only ([`AtomicUsize::fetch_add`]), which alone reads and writes it from then on.
struct Store<'a, T> {
    ptr: *mut T,
    blocks: usize,
    used: &'a AtomicUsize,
    /// The runs hold the sums mutably borrowed: the store neither moves nor drops.
    _store: PhantomData<&'a mut [T]>,
}

impl<T> Clone for Store<'_, T> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T> Copy for Store<'_, T> {}

// SAFETY: a run writes only the blocks its own slots name, each handed out to exactly one
// slot by the atomic counter, so runs on different threads never touch the same element;
// the `PhantomData` borrow keeps the store alive and in place while any run exists.
unsafe impl<T: Send> Send for Store<'_, T> {}

/// One run's blocks of a [`SparseSums`]: point k of the run is point k of its blocks.
pub(super) struct SparseRun<'a, T> {
    slots: &'a mut [u32],
    store: Store<'a, T>,
}

impl<T: Pod> SparseRun<'_, T> {
    /// The sum at point `k` of the run.
    #[inline]
    pub(super) fn get(&self, k: usize) -> T {
        match self.slots[k / BLOCK] {
            NO_BLOCK => T::zeroed(),
            // SAFETY: the slot was handed out to this run by `put`, so it lies inside the
            // store and no other run accesses it (see `Store`).
            slot => unsafe { *self.store.ptr.add(slot as usize * BLOCK + k % BLOCK) },
        }
    }

    /// Sets the sum at point `k` of the run.
    #[inline]
    pub(super) fn put(&mut self, k: usize, value: T) {
        let store = self.store;
        let Some(slot) = block_to_write(&mut self.slots[k / BLOCK], &value, || {
            let slot = store.used.fetch_add(1, Ordering::Relaxed);
            // Every slot takes at most one block and there are as many blocks as slots,
            // so the store cannot run out.
            assert!(slot < store.blocks, "sparse sums out of blocks");
            slot
        }) else {
            return;
        };
        // SAFETY: as in `get`: `slot` is this run's alone and inside the store.
        unsafe { *self.store.ptr.add(slot * BLOCK + k % BLOCK) = value };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec4;

    /// Sparse sums read as the dense buffer they stand for: zero where nothing was
    /// written, and what was written elsewhere, in the texels and in the copies, through
    /// the whole sums and through their runs alike; zeros written allocate nothing.
    #[test]
    fn sparse_sums_read_back_what_a_dense_buffer_would() {
        let (texels, copies) = (5 * BLOCK + 17, BLOCK + 3);
        let mut sparse = SparseSums::<Vec4>::new(texels, copies);
        let mut dense = vec![Vec4::ZERO; texels + copies];
        let written = [3, BLOCK * 2 + 1, texels - 1, texels, texels + BLOCK + 2];
        for (n, &i) in written.iter().enumerate() {
            let value = Vec4::splat(n as f32 + 0.5);
            sparse.put(i, value);
            dense[i] = value;
        }
        sparse.put(4 * BLOCK, Vec4::ZERO);
        assert_eq!(
            sparse.heap_bytes(),
            5 * BLOCK * 16,
            "zeros allocate no block"
        );
        // -0.0 is not zero to the bit: it is kept as the dense buffer kept it.
        sparse.put(4 * BLOCK, Vec4::new(-0.0, 0.0, 0.0, 0.0));
        dense[4 * BLOCK] = Vec4::new(-0.0, 0.0, 0.0, 0.0);
        let bits = |v: Vec4| v.to_array().map(f32::to_bits);
        for (i, d) in dense.iter().enumerate() {
            assert_eq!(bits(sparse.get(i)), bits(*d), "point {i}");
        }
        // Runs of the copies start at their own first point.
        let run = 2 * BLOCK;
        let mut runs = sparse.runs(texels, texels + copies, run);
        assert_eq!(runs.len(), copies.div_ceil(run));
        assert_eq!(runs[0].get(BLOCK + 2), dense[texels + BLOCK + 2]);
        runs[0].put(1, Vec4::ONE);
        dense[texels + 1] = Vec4::ONE;
        let runs = sparse.runs(0, texels, run);
        assert_eq!(runs.len(), texels.div_ceil(run));
        assert_eq!(runs[2].get(1), dense[2 * run + 1]);
        assert_eq!(sparse.get(texels + 1), Vec4::ONE);
        sparse.truncate_to_texels();
        assert_eq!(
            sparse.heap_bytes(),
            6 * BLOCK * 16,
            "the copies' blocks stay stored"
        );
        for (i, d) in dense[..texels].iter().enumerate() {
            assert_eq!(bits(sparse.get(i)), bits(*d), "point {i}");
        }
    }

    /// Runs written at the same time from rayon's threads, each taking blocks from the
    /// shared store as it needs them, read back as one dense buffer written serially.
    #[test]
    fn runs_written_in_parallel_keep_their_own_blocks() {
        use rayon::prelude::*;
        let (texels, run) = (40 * BLOCK + 5, 4 * BLOCK);
        let value =
            |i: usize| (i.is_multiple_of(7) && !i.is_multiple_of(3)).then_some(i as f32 + 0.25);
        let mut sparse = SparseSums::<f32>::new(texels, 0);
        sparse
            .runs(0, texels, run)
            .into_par_iter()
            .enumerate()
            .for_each(|(r, mut points)| {
                // Every other run writes nothing at all.
                if r % 2 == 1 {
                    return;
                }
                for k in 0..run.min(texels - r * run) {
                    if let Some(v) = value(r * run + k) {
                        let before = points.get(k);
                        points.put(k, before + v);
                    }
                }
            });
        for i in 0..texels {
            let expected = value(i).filter(|_| (i / run) % 2 == 0).unwrap_or(0.0);
            assert_eq!(sparse.get(i).to_bits(), expected.to_bits(), "point {i}");
        }
        let written_runs = texels.div_ceil(run).div_ceil(2);
        assert!(sparse.heap_bytes() <= written_runs * run * 4);
    }
}
