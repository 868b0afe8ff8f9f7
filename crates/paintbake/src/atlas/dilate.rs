//! Gutter dilation: filling texels outside the covered set from their covered neighbours.
//!
//! Used twice: for texels no painting covers (filled so filtering shows no holes, but kept
//! marked in the coverage output, SPEC "Semantics"), and for the gutter around charts so
//! that bilinear taps and mip levels never read background. The fill grows outwards one
//! ring at a time; each new texel takes the mean of its already-filled 8-neighbours, which
//! continues colours smoothly across the gutter.

use glam::{Vec3, Vec4};
use rayon::prelude::*;

use super::TexelGeometry;
use super::texels::NO_TEXEL;

/// A value an atlas holds that dilation and mip reduction can average: a colour, or one
/// channel. Both do the same arithmetic on either, lane by lane (glam's `Vec4` adds,
/// scales and divides each lane as `f32` does), so a channel filled on its own has the
/// bits it would have as one lane of a colour, at a quarter of the memory. `Zeroable`, so
/// that an atlas of zeros is a zeroed allocation rather than a fill (see `mips`).
pub trait FillValue:
    Copy
    + bytemuck::Zeroable
    + Send
    + Sync
    + std::ops::Add<Output = Self>
    + std::ops::Mul<f32, Output = Self>
    + std::ops::Div<f32, Output = Self>
{
    const ZERO: Self;
}

impl FillValue for Vec4 {
    const ZERO: Self = Vec4::ZERO;
}

impl FillValue for Vec3 {
    const ZERO: Self = Vec3::ZERO;
}

impl FillValue for f32 {
    const ZERO: Self = 0.0;
}

/// Calls `f` with every in-bounds 8-neighbour of texel `i`, rows from the top, left to
/// right: a fixed order, so sums over neighbours round the same on every run (the order
/// [`NEIGHBOURS`] lists; the tests' reference fill uses it).
#[cfg(test)]
fn for_each_neighbour(i: usize, width: usize, height: usize, mut f: impl FnMut(usize)) {
    let (x, y) = (i % width, i / width);
    let (x0, x1) = (x.saturating_sub(1), (x + 1).min(width - 1));
    let (y0, y1) = (y.saturating_sub(1), (y + 1).min(height - 1));
    for ny in y0..=y1 {
        for nx in x0..=x1 {
            if (nx, ny) != (x, y) {
                f(ny * width + nx);
            }
        }
    }
}

/// Fills every texel with `filled[i] == false` that is connected to a filled texel within
/// `max_rings` rings (all of them when `None`). Returns how many texels were filled.
pub fn dilate<T: FillValue>(
    values: &mut [T],
    filled: &mut [bool],
    width: usize,
    height: usize,
    max_rings: Option<usize>,
) -> usize {
    assert_eq!(values.len(), width * height);
    let plan = DilationPlan::new(filled, width, height, max_rings);
    plan.apply(values);
    for &t in &plan.targets {
        filled[t as usize] = true;
    }
    plan.targets.len()
}

/// The order in which a dilation fills texels and which neighbours each one averages.
/// It depends only on which texels are filled, so atlases that share a coverage pattern
/// (the shade levels of one bake) build it once and apply it to each.
///
/// Growing the fill one ring at a time over 8-neighbours reaches each unfilled texel at
/// its chessboard distance to the nearest filled texel (the grid has no obstacles), and a
/// texel of ring k averages exactly its neighbours of rings below k. So the plan is that
/// distance per texel, from the exact two-pass chamfer transform (two sequential sweeps
/// instead of a breadth-first search with per-texel source lists), and the targets
/// sorted by ring, each with the bit mask of its neighbours of lower rings; applying it
/// gathers those neighbours in the fixed neighbour order, which is the sum the
/// ring-by-ring fill forms.
#[derive(Clone, Debug, PartialEq)]
pub struct DilationPlan {
    width: usize,
    /// Texels to fill, ring by ring (in index order within a ring).
    targets: Vec<u32>,
    /// Per target: bit k set when neighbour k (in [`for_each_neighbour`]'s order) is one
    /// of its sources.
    sources: Vec<u8>,
    /// Where each ring's targets start in `targets`, then where the last one ends.
    rings: Vec<u32>,
}

/// Rings of at least this many targets are filled in parallel ([`DilationPlan::apply`]);
/// smaller ones (the outer rings of a gutter) are not worth a parallel call's cost.
const PARALLEL_RING: usize = 16 << 10;

/// The 8-neighbour offsets (dx, dy) in [`for_each_neighbour`]'s order: rows from the
/// top, left to right.
const NEIGHBOURS: [(isize, isize); 8] = [
    (-1, -1),
    (0, -1),
    (1, -1),
    (-1, 0),
    (1, 0),
    (-1, 1),
    (0, 1),
    (1, 1),
];

/// The ring of texels a dilation does not fill.
const UNREACHED: u16 = u16::MAX;

impl DilationPlan {
    /// Plans the dilation of `filled` (see [`dilate`]).
    pub fn new(filled: &[bool], width: usize, height: usize, max_rings: Option<usize>) -> Self {
        assert_eq!(filled.len(), width * height);
        assert!(
            width < UNREACHED as usize && height < UNREACHED as usize,
            "dilation rings are counted in 16 bits"
        );
        let mut ring: Vec<u16> = filled
            .iter()
            .map(|&f| if f { 0 } else { UNREACHED })
            .collect();
        if width == 0 || height == 0 || !filled.contains(&true) {
            return DilationPlan {
                width,
                targets: Vec::new(),
                sources: Vec::new(),
                rings: Vec::new(),
            };
        }
        // Forward sweep: the neighbours above and to the left; backward sweep: those below
        // and to the right. With unit steps in all eight directions this is the exact
        // chessboard distance. Each row takes the row before it in one pass that has no
        // dependence from texel to texel, then its own left (right) neighbour in a
        // running minimum: the same exact integer minimum as the texel-by-texel sweep,
        // which has no such independent pass (and the ring map is the exact distance
        // however it is reached, so the plan is the same to the last bit).
        let step = |d: u16| d.saturating_add(1).min(UNREACHED - 1);
        let sweep_row = |row: &mut [u16], before: Option<&[u16]>, rightwards: bool| {
            // Filled texels (0) stay 0: every step is at least 1.
            if let Some(before) = before {
                // One step from the nearest of the three texels above (below), the ends
                // having two: slices of the row before, so that the loop vectorises.
                let last = width - 1;
                row[0] = row[0].min(step(before[0].min(before[1.min(last)])));
                row[last] = row[last].min(step(before[last].min(before[last.saturating_sub(1)])));
                if width > 2 {
                    let (left, centre, right) =
                        (&before[..last - 1], &before[1..last], &before[2..]);
                    for (((d, &l), &c), &r) in
                        row[1..last].iter_mut().zip(left).zip(centre).zip(right)
                    {
                        *d = (*d).min(step(l.min(c).min(r)));
                    }
                }
            }
            // The running minimum of d(x') + |x - x'| over the texels passed so far is x
            // plus the running minimum of d(x') - x': one comparison per texel in the
            // dependency chain rather than an increment, a saturation and a comparison.
            let mut best = i32::MAX;
            let mut run = |(x, d): (usize, &mut u16)| {
                best = best.min(*d as i32 - x as i32);
                *d = (best + x as i32).min(UNREACHED as i32 - 1) as u16;
            };
            if rightwards {
                row.iter_mut().enumerate().for_each(&mut run);
            } else {
                row.iter_mut().rev().enumerate().for_each(&mut run);
            }
        };
        for y in 0..height {
            let (done, rest) = ring.split_at_mut(y * width);
            let before = y.checked_sub(1).map(|up| &done[up * width..]);
            sweep_row(&mut rest[..width], before, true);
        }
        for y in (0..height).rev() {
            let (upto, below) = ring.split_at_mut((y + 1) * width);
            sweep_row(&mut upto[y * width..], below.get(..width), false);
        }
        let limit = max_rings.map_or(UNREACHED as usize - 1, |m| m.min(UNREACHED as usize - 1));
        for d in &mut ring {
            if *d as usize > limit {
                *d = UNREACHED;
            }
        }
        // Counting sort of the targets by ring.
        let mut counts = vec![0u32; limit + 2];
        for &d in &ring {
            if d != 0 && d != UNREACHED {
                counts[d as usize] += 1;
            }
        }
        let mut starts = vec![0u32; limit + 2];
        let mut total = 0;
        for (s, c) in starts.iter_mut().zip(&counts) {
            *s = total;
            total += c;
        }
        // Ring 0 is the filled texels, none of them a target; past the farthest ring
        // that has any, the rest are empty.
        let farthest = counts.iter().rposition(|&c| c > 0).unwrap_or(0);
        let rings: Vec<u32> = starts[1..=farthest.max(1)]
            .iter()
            .copied()
            .chain(std::iter::once(total))
            .collect();
        // Each target goes to its ring's next slot, in index order, with the mask of its
        // neighbours of lower rings: for a row's interior texels from shifted slices of
        // the three rows ([`interior_sources`]), with no division of an index into a row
        // and column per target. Together with the sweeps above this planned a 2048²
        // pattern of 400 square blobs (2.8M targets) twice as fast (94-113 ms → 46-51 ms
        // over five rounds that ran a copy of both versions in turn; their plans compared
        // equal). Serial, like the rest of the plan (applying it is not): the plan cache
        // makes plans while other atlases wait for them, and a thread inside a rayon call
        // steals other jobs while it waits for its own, which could be an atlas waiting
        // for this very plan, on a machine of three threads or more: a deadlock.
        let mut targets = vec![0u32; total as usize];
        let mut sources = vec![0u8; total as usize];
        let mut masks = vec![0u8; width];
        for y in 0..height {
            let row = &ring[y * width..(y + 1) * width];
            if y > 0 && y + 1 < height && width > 2 {
                let up = &ring[(y - 1) * width..y * width];
                let down = &ring[(y + 1) * width..(y + 2) * width];
                interior_sources(up, row, down, &mut masks[1..width - 1]);
            }
            for (x, &own) in row.iter().enumerate() {
                if own == 0 || own == UNREACHED {
                    continue;
                }
                let interior = x > 0 && y > 0 && x + 1 < width && y + 1 < height;
                let mask = match interior {
                    true => masks[x],
                    false => edge_sources(&ring, width, height, x, y, own),
                };
                let slot = &mut starts[own as usize];
                targets[*slot as usize] = (y * width + x) as u32;
                sources[*slot as usize] = mask;
                *slot += 1;
            }
        }
        DilationPlan {
            width,
            targets,
            sources,
            rings,
        }
    }

    /// Fills the planned texels of `values`: each takes the mean of its neighbours of
    /// lower rings, summed in the fixed neighbour order.
    ///
    /// A target's sources all lie in lower rings, so the targets of one ring are
    /// independent of each other: a large ring's means are gathered in parallel and then
    /// written, with the same arithmetic and so the same bits as one target at a time.
    pub fn apply<T: FillValue>(&self, values: &mut [T]) {
        self.apply_parallel_from(values, PARALLEL_RING);
    }

    /// [`DilationPlan::apply`], filling rings of `min_parallel` targets or more in parallel.
    fn apply_parallel_from<T: FillValue>(&self, values: &mut [T], min_parallel: usize) {
        let w = self.width as isize;
        let offsets = NEIGHBOURS.map(|(dx, dy)| dy * w + dx);
        let mean = |values: &[T], t: u32, mask: u8| {
            let t = t as isize;
            let mut sum = T::ZERO;
            for (bit, offset) in offsets.iter().enumerate() {
                if mask & (1 << bit) != 0 {
                    sum = sum + values[(t + offset) as usize];
                }
            }
            sum / mask.count_ones() as f32
        };
        let mut means: Vec<T> = Vec::new();
        for ring in self.rings.windows(2) {
            let range = ring[0] as usize..ring[1] as usize;
            let (targets, sources) = (&self.targets[range.clone()], &self.sources[range]);
            if targets.len() < min_parallel {
                for (&t, &mask) in targets.iter().zip(sources) {
                    values[t as usize] = mean(values, t, mask);
                }
                continue;
            }
            let shared: &[T] = values;
            targets
                .par_iter()
                .zip(sources)
                .map(|(&t, &mask)| mean(shared, t, mask))
                .collect_into_vec(&mut means);
            for (&t, &m) in targets.iter().zip(&means) {
                values[t as usize] = m;
            }
        }
    }

    /// How many texels the plan fills.
    pub fn len(&self) -> usize {
        self.targets.len()
    }

    pub fn is_empty(&self) -> bool {
        self.targets.is_empty()
    }
}

/// Per texel of a row but its two ends, the mask of its neighbours (rows `up`, `row`,
/// `down`) of lower rings than its own, in [`NEIGHBOURS`]'s order: shifted slices of the
/// three rows, so that the loop vectorises.
fn interior_sources(up: &[u16], row: &[u16], down: &[u16], masks: &mut [u8]) {
    let n = masks.len();
    fn shifted(r: &[u16], n: usize) -> [&[u16]; 3] {
        [&r[..n], &r[1..n + 1], &r[2..n + 2]]
    }
    let [ul, uc, ur] = shifted(up, n);
    let [ml, mc, mr] = shifted(row, n);
    let [dl, dc, dr] = shifted(down, n);
    for k in 0..n {
        let own = mc[k];
        let below = |r: &[u16], bit: u32| ((r[k] < own) as u8) << bit;
        masks[k] = below(ul, 0)
            | below(uc, 1)
            | below(ur, 2)
            | below(ml, 3)
            | below(mr, 4)
            | below(dl, 5)
            | below(dc, 6)
            | below(dr, 7);
    }
}

/// The mask of texel (`x`, `y`)'s neighbours of rings below `own`, for a texel on the
/// atlas's border, where some neighbours do not exist.
fn edge_sources(ring: &[u16], width: usize, height: usize, x: usize, y: usize, own: u16) -> u8 {
    let mut mask = 0u8;
    for (bit, (dx, dy)) in NEIGHBOURS.iter().enumerate() {
        let (nx, ny) = (x as isize + dx, y as isize + dy);
        if nx >= 0
            && ny >= 0
            && (nx as usize) < width
            && (ny as usize) < height
            && ring[ny as usize * width + nx as usize] < own
        {
            mask |= 1 << bit;
        }
    }
    mask
}

/// An atlas with `value(i)` at texel i where it is defined, filled from the defined texels
/// outwards over uncovered surface texels and the whole gutter, so filtering never shows
/// holes; `fallback` where nothing at all was defined.
pub fn filled_atlas<T: FillValue>(
    texels: &TexelGeometry,
    fallback: T,
    value: impl Fn(usize) -> Option<T> + Sync,
) -> Vec<T> {
    filled_atlas_planned(texels, fallback, value, &PlanCache::default())
}

/// Dilation plans of one bake, by the coverage pattern they fill from: the shade levels,
/// view paintings and scalar atlases of a bake mostly share one pattern, and planning a
/// dilation costs more than applying it.
#[derive(Default)]
pub struct PlanCache {
    plans: std::sync::Mutex<Vec<(Vec<bool>, PlanSlot)>>,
}

/// A pattern's plan, made by the first atlas that asks for it while any other atlas of
/// that pattern waits for it.
type PlanSlot = std::sync::Arc<std::sync::OnceLock<std::sync::Arc<DilationPlan>>>;

impl PlanCache {
    /// The plan for `filled` (a `resolution²` pattern), made once per pattern. The cache
    /// is locked only to find or add the pattern's slot; the plan is made outside the
    /// lock, so that atlases of different patterns plan at the same time. Making a plan
    /// calls no rayon work ([`DilationPlan::new`] is serial), so the thread that makes it
    /// never runs another atlas's job, one that might wait for this same slot, meanwhile.
    pub fn plan(&self, filled: &[bool], resolution: usize) -> std::sync::Arc<DilationPlan> {
        let slot = {
            let mut plans = self.plans.lock().expect("plan cache poisoned");
            match plans.iter().find(|(pattern, _)| pattern == filled) {
                Some((_, slot)) => slot.clone(),
                None => {
                    let slot = PlanSlot::default();
                    plans.push((filled.to_vec(), slot.clone()));
                    slot
                }
            }
        };
        slot.get_or_init(|| {
            std::sync::Arc::new(DilationPlan::new(filled, resolution, resolution, None))
        })
        .clone()
    }
}

/// [`filled_atlas`] with dilation plans shared through `cache`.
pub fn filled_atlas_planned<T: FillValue>(
    texels: &TexelGeometry,
    fallback: T,
    value: impl Fn(usize) -> Option<T> + Sync,
    cache: &PlanCache,
) -> Vec<T> {
    let resolution = texels.resolution as usize;
    let (mut atlas, filled) = defined_values(texels, fallback, value);
    cache.plan(&filled, resolution).apply(&mut atlas);
    atlas
}

/// [`filled_atlas_planned`] from values that are not the atlas's own type, knowing of the
/// texels only where each sits: `index` is [`TexelGeometry::index`] (the texel at each
/// position of a `resolution²` atlas, or none), `values[i]` belongs to texel i, and
/// `define` turns it into the atlas's value there (or leaves the texel undefined), so the
/// texels' surface points need not exist any more (2.6 GB at 8192²). The atlas is a buffer
/// of its own, filled band by band in parallel. The colour atlases come from four-lane
/// sums (Σ m × colour and Σ m) but keep three lanes, so they cannot be made in their
/// sums' buffer; the caller drops the sums once the atlas exists.
pub fn filled_atlas_from<S: Sync, T: FillValue>(
    index: &[u32],
    resolution: usize,
    values: &[S],
    fallback: T,
    define: impl Fn(&S) -> Option<T> + Sync,
    cache: &PlanCache,
) -> Vec<T> {
    filled_atlas_with(index, resolution, fallback, |i| define(&values[i]), cache)
}

/// [`filled_atlas_from`] with texel i's value, if defined, from `value(i)`: for values
/// that are not a slice (the sparse sums of a view painting).
pub fn filled_atlas_with<T: FillValue>(
    index: &[u32],
    resolution: usize,
    fallback: T,
    value: impl Fn(usize) -> Option<T> + Sync,
    cache: &PlanCache,
) -> Vec<T> {
    let size = resolution * resolution;
    assert_eq!(index.len(), size, "one index entry per atlas position");
    // Zeroed, then each band writes every one of its positions: a fresh block's pages are
    // first touched by the parallel bands.
    let mut atlas: Vec<T> = bytemuck::zeroed_vec(size);
    let mut filled = vec![false; size];
    let band = BAND_ROWS * resolution.max(1);
    atlas
        .par_chunks_mut(band)
        .zip(filled.par_chunks_mut(band).zip(index.par_chunks(band)))
        .for_each(|(atlas, (filled, index))| {
            for ((out, filled), &i) in atlas.iter_mut().zip(filled).zip(index) {
                let defined = if i == NO_TEXEL {
                    None
                } else {
                    value(i as usize)
                };
                *filled = defined.is_some();
                *out = defined.unwrap_or(fallback);
            }
        });
    cache.plan(&filled, resolution).apply(&mut atlas);
    atlas
}

/// Rows of the atlas per unit of parallel work in [`defined_values`] and in the bake's
/// output loops.
pub const BAND_ROWS: usize = 16;

/// The atlas with `value(i)` at texel i where it is defined and `fallback` elsewhere, and
/// which texels are defined. Filled band by band in parallel, straight into the atlas (no
/// second atlas-sized buffer, a gigabyte at 8192²): on one core the fill was half the time
/// of making an atlas at 2048².
fn defined_values<T: FillValue>(
    texels: &TexelGeometry,
    fallback: T,
    value: impl Fn(usize) -> Option<T> + Sync,
) -> (Vec<T>, Vec<bool>) {
    let resolution = texels.resolution as usize;
    // Zeroed, then each band sets its own fallback: `vec![fallback; ..]` would fill the
    // whole atlas on this thread first, touching every fresh page serially.
    let mut atlas: Vec<T> = bytemuck::zeroed_vec(resolution * resolution);
    let mut filled = vec![false; resolution * resolution];
    let band = BAND_ROWS * resolution.max(1);
    atlas
        .par_chunks_mut(band)
        .zip(filled.par_chunks_mut(band))
        .enumerate()
        .for_each(|(b, (atlas, filled))| {
            atlas.fill(fallback);
            for (i, _, at) in texels.band(b, BAND_ROWS) {
                if let Some(v) = value(i) {
                    atlas[at] = v;
                    filled[at] = true;
                }
            }
        });
    (atlas, filled)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fills_outward_from_the_covered_texels() {
        let (w, h) = (5, 3);
        let mut values = vec![Vec4::ZERO; w * h];
        let mut filled = vec![false; w * h];
        values[7] = Vec4::ONE;
        filled[7] = true;
        assert_eq!(dilate(&mut values, &mut filled, w, h, Some(1)), 8);
        assert!(filled.iter().filter(|f| !**f).count() == 6);
        assert_eq!(dilate(&mut values, &mut filled, w, h, None), 6);
        assert!(values.iter().all(|v| *v == Vec4::ONE));
    }

    #[test]
    fn nothing_to_fill_from_leaves_everything_alone() {
        let mut values = vec![Vec4::ZERO; 4];
        let mut filled = vec![false; 4];
        assert_eq!(dilate(&mut values, &mut filled, 2, 2, None), 0);
    }

    /// The ring-by-ring breadth-first fill the plan stands for, written out plainly.
    fn reference_fill(values: &mut [Vec4], filled: &[bool], width: usize, height: usize) {
        let mut filled = filled.to_vec();
        loop {
            let ring: Vec<usize> = (0..filled.len())
                .filter(|&i| {
                    let mut any = false;
                    if !filled[i] {
                        for_each_neighbour(i, width, height, |n| any |= filled[n]);
                    }
                    any
                })
                .collect();
            if ring.is_empty() {
                break;
            }
            let new: Vec<Vec4> = ring
                .iter()
                .map(|&i| {
                    let (mut sum, mut count) = (Vec4::ZERO, 0);
                    for_each_neighbour(i, width, height, |n| {
                        if filled[n] {
                            sum += values[n];
                            count += 1;
                        }
                    });
                    sum / count as f32
                })
                .collect();
            for (&i, v) in ring.iter().zip(new) {
                values[i] = v;
                filled[i] = true;
            }
        }
    }

    #[test]
    fn the_plan_fills_exactly_like_the_ring_by_ring_reference() {
        let (w, h) = (37, 23);
        let mut state = 12345u32;
        let mut next = || {
            state = state.wrapping_mul(1664525).wrapping_add(1013904223);
            state >> 8
        };
        let filled: Vec<bool> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                (x as i32 - 12).pow(2) + (y as i32 - 9).pow(2) < 30 || next() % 97 == 0
            })
            .collect();
        let values: Vec<Vec4> = (0..w * h)
            .map(|_| Vec4::new(next() as f32, next() as f32, next() as f32, 1.0) / 1e6)
            .collect();
        let mut expected = values.clone();
        reference_fill(&mut expected, &filled, w, h);
        let plan = DilationPlan::new(&filled, w, h, None);
        let mut got = values.clone();
        plan.apply(&mut got);
        assert_eq!(got, expected, "bit-identical to the breadth-first fill");
        // Every ring filled in parallel, as the large rings of a large atlas are.
        let mut parallel = values.clone();
        plan.apply_parallel_from(&mut parallel, 1);
        assert_eq!(parallel, expected, "filled in parallel");
    }

    /// The bake fills its one-channel atlases (shininess, height, view masks) as `f32`:
    /// each must come out as the bits of that channel filled as a lane of a colour.
    #[test]
    fn a_channel_filled_alone_has_the_bits_of_its_lane_in_a_colour_fill() {
        let (w, h) = (23, 17);
        let filled: Vec<bool> = (0..w * h).map(|i| i % 11 == 3 || i % 13 == 0).collect();
        let colours: Vec<Vec4> = (0..w * h)
            .map(|i| Vec4::new(i as f32 / 7.0, 1.0 / (i as f32 + 3.0), 0.1, 1.0))
            .collect();
        let plan = DilationPlan::new(&filled, w, h, None);
        let mut colour_fill = colours.clone();
        plan.apply(&mut colour_fill);
        for lane in 0..2 {
            let mut channel: Vec<f32> = colours.iter().map(|c| c[lane]).collect();
            plan.apply(&mut channel);
            let from_colour: Vec<u32> = colour_fill.iter().map(|c| c[lane].to_bits()).collect();
            let alone: Vec<u32> = channel.iter().map(|v| v.to_bits()).collect();
            assert_eq!(alone, from_colour, "lane {lane}");
        }
        assert!(plan.len() > (w * h) / 2, "most of the atlas is filled");
    }

    /// The demo vase's atlas rasterised at an odd and an even size: charts, gutters and
    /// rows with no texel at all.
    fn real_rasterisations() -> Vec<(u32, TexelGeometry)> {
        let geometry = crate::demo::scale_mesh(2000).world();
        [37, 64]
            .map(|resolution| (resolution, TexelGeometry::rasterize(&geometry, resolution)))
            .into()
    }

    /// Values per texel, a third of them with no weight (w = 0): `scale` times the texel's
    /// number in x, a pattern in y and w.
    fn texel_values(texels: &TexelGeometry, scale: f32) -> Vec<Vec4> {
        (0..texels.texels.len())
            .map(|i| Vec4::new(i as f32 * scale, (i % 5) as f32, 0.5, (i % 3) as f32))
            .collect()
    }

    /// The atlas made from the position index alone is the atlas made from the texels, to
    /// the bit, on a real rasterisation (charts, gutters, rows with no texel at all).
    #[test]
    fn an_atlas_made_from_the_index_is_the_atlas_made_from_the_texels() {
        for (resolution, texels) in real_rasterisations() {
            let values = texel_values(&texels, 1.0);
            let define = |v: Vec4| (v.w > 0.0).then(|| v / v.w);
            let fallback = Vec4::splat(0.25);
            let beside = filled_atlas_planned(
                &texels,
                fallback,
                |i| define(values[i]),
                &PlanCache::default(),
            );
            let from_index = filled_atlas_with(
                &texels.index,
                resolution as usize,
                fallback,
                |i| define(values[i]),
                &PlanCache::default(),
            );
            let bits = |a: &[Vec4]| -> Vec<[u32; 4]> {
                a.iter().map(|v| v.to_array().map(f32::to_bits)).collect()
            };
            assert_eq!(bits(&from_index), bits(&beside), "{resolution}²");
            let gutter = texels.surface().iter().filter(|&&s| !s).count();
            assert!(gutter > 0 && texels.texels.len() > 100, "a real atlas");
        }
    }

    /// A three-lane atlas made from four-lane values has, lane for lane, the bits of the
    /// four-lane atlas: what lets the colour atlases drop their alpha with every output
    /// unchanged. On a real rasterisation.
    #[test]
    fn a_three_lane_atlas_from_four_lane_values_keeps_their_bits() {
        for (resolution, texels) in real_rasterisations() {
            let values = texel_values(&texels, 0.37);
            let four_lanes = filled_atlas_planned(
                &texels,
                Vec3::splat(0.5).extend(1.0),
                |i| {
                    let v = values[i];
                    (v.w > 0.0).then(|| (v.truncate() / v.w).extend(1.0))
                },
                &PlanCache::default(),
            );
            let three_lanes = filled_atlas_from(
                &texels.index,
                resolution as usize,
                &values,
                Vec3::splat(0.5),
                |v: &Vec4| (v.w > 0.0).then(|| v.truncate() / v.w),
                &PlanCache::default(),
            );
            let rgb = |a: &[Vec4]| -> Vec<[u32; 3]> {
                a.iter()
                    .map(|v| v.truncate().to_array().map(f32::to_bits))
                    .collect()
            };
            let bits = |a: &[Vec3]| -> Vec<[u32; 3]> {
                a.iter().map(|v| v.to_array().map(f32::to_bits)).collect()
            };
            assert_eq!(bits(&three_lanes), rgb(&four_lanes), "{resolution}²");
            assert!(
                four_lanes.iter().all(|v| v.w == 1.0),
                "alpha is 1 everywhere"
            );
            let undefined = values.iter().filter(|v| v.w == 0.0).count();
            assert!(
                undefined > 0 && texels.texels.len() > 100,
                "a real atlas, with holes"
            );
        }
    }

    /// Atlases one texel wide or tall, where a row has no texel on one side or the other.
    #[test]
    fn thin_atlases_fill_like_the_reference() {
        for (w, h) in [(1, 9), (9, 1), (2, 7), (1, 1)] {
            let filled: Vec<bool> = (0..w * h).map(|i| i % 4 == 1 || w * h == 1).collect();
            let values: Vec<Vec4> = (0..w * h).map(|i| Vec4::splat(i as f32 + 0.25)).collect();
            let mut expected = values.clone();
            reference_fill(&mut expected, &filled, w, h);
            let mut got = values.clone();
            DilationPlan::new(&filled, w, h, None).apply(&mut got);
            assert_eq!(got, expected, "{w}×{h}");
        }
    }

    /// Atlases asking for plans at the same time get one plan per pattern, and each
    /// pattern's own.
    #[test]
    fn the_plan_cache_makes_one_plan_per_pattern_under_concurrent_requests() {
        let size = 64;
        let pattern =
            |k: usize| -> Vec<bool> { (0..size * size).map(|i| i % (7 + k) == 0).collect() };
        let patterns = [pattern(0), pattern(1)];
        let cache = PlanCache::default();
        let plans: Vec<(usize, std::sync::Arc<DilationPlan>)> = (0..16)
            .into_par_iter()
            .map(|j| (j % 2, cache.plan(&patterns[j % 2], size)))
            .collect();
        for (k, plan) in &plans {
            let first = &plans.iter().find(|(p, _)| p == k).unwrap().1;
            assert!(
                std::sync::Arc::ptr_eq(plan, first),
                "pattern {k} planned twice"
            );
            assert_eq!(**plan, DilationPlan::new(&patterns[*k], size, size, None));
        }
        assert!(!std::sync::Arc::ptr_eq(&plans[0].1, &plans[1].1));
        assert_eq!(cache.plans.lock().unwrap().len(), 2);
    }
}
