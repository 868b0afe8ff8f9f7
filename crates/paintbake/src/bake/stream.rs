//! The painting-major bake: paintings are loaded, resampled into the running sums of
//! every atlas and dropped a few at a time, so peak memory does not grow with their
//! number (issue 14, item 3).
//!
//! A bake needs to know of each painting, before loading any image, only what decides
//! the sums' layout and the visibility: its [`PaintingSummary`] (name, role, view, shade
//! values, which optional images it has, its first hand-painted level). A
//! [`PaintingSource`] gives those and loads a painting's images on demand: from files
//! ([`crate::pipeline`]) or from memory ([`InMemory`]). The driver [`bake_atlases`]
//! then, for a bounded batch of paintings at a time, loads them in parallel and, for
//! each in scene order, prepares it (layer tables and first-hit buffer, reused from the
//! [`VisibilityCache`] of the seen-triangle pass when it kept them), adds it to every
//! atlas's sums, derives its mip levels and adds those to the atlases of the baked mip
//! levels, and drops it.

use std::borrow::Cow;
use std::time::Instant;

use rayon::prelude::*;

use super::accumulate::{Accumulator, Layout};
use super::prepared::Prepared;
use super::{BakeOptions, Baked, PaintingInput, PaintingRole};
use crate::atlas::TexelGeometry;
use crate::atlas::texels::AtlasTriangles;
use crate::error::Result;
use crate::mesh::WorldGeometry;
use crate::painting::PaintingImages;
use crate::visibility::{
    BYTES_PER_VIEW_PIXEL, LayerFaces, SceneBvh, View, ViewProjection, ViewVisibility, layer_faces,
};

/// What the bake must know of a painting before its images are loaded.
#[derive(Clone, Debug)]
pub struct PaintingSummary {
    pub name: String,
    pub role: PaintingRole,
    /// The view at the painting's own image size (its largest shade image).
    pub view: View,
    /// Its shade values, sorted.
    pub shades: Vec<f32>,
    pub has_shininess: bool,
    pub has_bump: bool,
    /// The lowest hand-painted mip level, if any.
    pub first_hand_painted_level: Option<u32>,
}

impl PaintingSummary {
    /// The summary of a painting in memory.
    pub fn of(input: &PaintingInput) -> Self {
        let images = input.images;
        PaintingSummary {
            name: input.name.to_string(),
            role: input.role,
            view: input.view,
            shades: images.shades.iter().map(|(d, _)| *d).collect(),
            has_shininess: images.shininess.is_some(),
            has_bump: images.bump.is_some(),
            first_hand_painted_level: images.first_hand_painted_level(),
        }
    }

    pub fn is_base(&self) -> bool {
        self.role == PaintingRole::Base
    }
}

/// Where a bake's paintings come from: their summaries up front, their images on demand.
pub trait PaintingSource: Sync {
    fn summaries(&self) -> &[PaintingSummary];
    /// The images of painting `index` (borrowed when they are in memory already).
    fn load(&self, index: usize) -> Result<Cow<'_, PaintingImages>>;
}

/// Paintings already in memory.
pub struct InMemory<'a> {
    images: Vec<&'a PaintingImages>,
    summaries: Vec<PaintingSummary>,
}

impl<'a> InMemory<'a> {
    pub fn new(paintings: &[PaintingInput<'a>]) -> Self {
        InMemory {
            images: paintings.iter().map(|p| p.images).collect(),
            summaries: paintings.iter().map(PaintingSummary::of).collect(),
        }
    }
}

impl PaintingSource for InMemory<'_> {
    fn summaries(&self) -> &[PaintingSummary] {
        &self.summaries
    }

    fn load(&self, index: usize) -> Result<Cow<'_, PaintingImages>> {
        Ok(Cow::Borrowed(self.images[index]))
    }
}

/// The most memory the [`VisibilityCache`] keeps, bytes: the demo's thirteen views fit
/// many times over, while a thousand paintings (or a million triangles) make the bake
/// build their visibility a second time instead of holding it.
pub const VISIBILITY_CACHE_BYTES: usize = 256 << 20;

/// The visibility of the paintings that the seen-triangle pass made, kept (up to
/// [`VISIBILITY_CACHE_BYTES`]) for the bake to reuse: whole (layer tables, first-hit
/// buffer and the mesh as the view's camera projects it) while it fits, and beyond that
/// the layer tables alone, which cost seven rays per face to make for a peeled layer but
/// only bytes per triangle to keep.
#[derive(Default)]
pub struct VisibilityCache {
    entries: Vec<std::sync::Mutex<Option<Cached>>>,
}

enum Cached {
    Whole(Box<Seen>),
    Faces(LayerFaces),
}

/// A painting's visibility and its camera's projection of the mesh, which the
/// visibility was made from: the bake reuses the projection for the triangles the
/// painting can reach and for the first-hit buffers of its mip levels
/// ([`add_levels`]), so that a painting's mesh is projected once per bake.
struct Seen {
    visibility: ViewVisibility,
    projection: ViewProjection,
}

impl Seen {
    /// The visibility of `view`, with its layer tables `faces`.
    fn make(
        geometry: &WorldGeometry,
        bvh: &SceneBvh,
        view: &View,
        options: &BakeOptions,
        faces: LayerFaces,
    ) -> Self {
        let method = options.visibility;
        let projection = ViewProjection::new(geometry, view, method, &faces);
        let visibility =
            ViewVisibility::with_projection(bvh, geometry, view, method, faces, Some(&projection));
        Seen {
            visibility,
            projection,
        }
    }

    fn heap_bytes(&self) -> usize {
        self.visibility.heap_bytes() + self.projection.heap_bytes()
    }
}

impl VisibilityCache {
    /// Painting `index`'s visibility: taken from the cache, completed or made afresh.
    fn visibility(
        cache: Option<&Self>,
        index: usize,
        geometry: &WorldGeometry,
        bvh: &SceneBvh,
        view: &View,
        options: &BakeOptions,
    ) -> Seen {
        let cached = cache
            .and_then(|c| c.entries.get(index))
            .and_then(|e| e.lock().ok()?.take());
        match cached {
            Some(Cached::Whole(seen)) => *seen,
            Some(Cached::Faces(faces)) => Seen::make(geometry, bvh, view, options, faces),
            None => Seen::make(
                geometry,
                bvh,
                view,
                options,
                layer_faces(bvh, geometry, view),
            ),
        }
    }
}

/// The most paintings loaded and prepared at once; the memory estimate
/// ([`crate::limits::BakeSize`]) counts the images of this many.
pub const MAX_BATCH: usize = 4;

/// The most bytes of first-hit buffers ([`BYTES_PER_VIEW_PIXEL`]) that the paintings
/// prepared together may hold; beyond it they are prepared and added one at a time, so
/// that a batch of huge paintings costs no more memory than one.
pub const PREPARED_BYTES: usize = 128 << 20;

/// The loaded paintings of a batch in groups prepared and added together
/// ([`Accumulator::add_batch`]): all of them while their first-hit buffers fit in
/// [`PREPARED_BYTES`], else one at a time.
fn prepare_groups(inputs: &[PaintingInput]) -> Vec<std::ops::Range<usize>> {
    let bytes: usize = inputs
        .iter()
        .map(|p| p.view.width as usize * p.view.height as usize * BYTES_PER_VIEW_PIXEL)
        .sum();
    if bytes <= PREPARED_BYTES {
        std::iter::once(0..inputs.len()).collect()
    } else {
        (0..inputs.len()).map(|k| k..k + 1).collect()
    }
}

/// Paintings loaded and prepared at once: enough to keep both cores busy while images
/// decode, few enough that memory stays bounded.
fn batch_size() -> usize {
    rayon::current_num_threads().clamp(2, MAX_BATCH)
}

/// The triangles some painting can paint: those its first-hit buffer shows (or, for
/// views without occlusion culling, every front-facing paintable triangle). Needs the
/// views only, no images; keeps what it made in the returned cache while it fits.
pub fn seen_triangles(
    geometry: &WorldGeometry,
    bvh: &SceneBvh,
    paintings: &[PaintingSummary],
    options: &BakeOptions,
) -> (Vec<bool>, VisibilityCache) {
    let count = geometry.triangles.len();
    let mut seen = vec![false; count];
    let mut cache = VisibilityCache::default();
    let mut kept = 0usize;
    for batch in paintings.chunks(batch_size()) {
        let made: Vec<Seen> = batch
            .par_iter()
            .map(|p| {
                let faces = layer_faces(bvh, geometry, &p.view);
                Seen::make(geometry, bvh, &p.view, options, faces)
            })
            .collect();
        for made in made {
            let v = &made.visibility;
            match &v.buffer {
                Some(buffer) => {
                    for t in buffer.seen() {
                        if (t as usize) < count && v.faces.paintable(t) {
                            seen[t as usize] = true;
                        }
                    }
                }
                None => {
                    for (t, s) in seen.iter_mut().enumerate() {
                        *s |= v.faces.paintable(t as u32);
                    }
                }
            }
            let bytes = made.heap_bytes();
            let faces = v.faces.ignore.len() * 3;
            let entry = if kept + bytes <= VISIBILITY_CACHE_BYTES {
                kept += bytes;
                Some(Cached::Whole(Box::new(made)))
            } else if kept + faces <= VISIBILITY_CACHE_BYTES {
                kept += faces;
                Some(Cached::Faces(made.visibility.faces))
            } else {
                None
            };
            cache.entries.push(std::sync::Mutex::new(entry));
        }
    }
    (seen, cache)
}

/// Seconds of a bake spent loading images, the rest being resampling and output.
#[derive(Clone, Copy, Debug, Default)]
pub struct StreamTimes {
    pub images: f64,
    /// Core-seconds (all threads) spent loading images.
    pub images_cpu: f64,
}

/// Core-seconds this process has run so far, all threads, user and system (Linux's
/// /proc/self/stat, in its 10 ms clock ticks); `None` where /proc does not offer it. On a
/// shared machine a stage's core-seconds, unlike its wall time, do not grow when other
/// processes take the cores.
pub fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name, which is in parentheses and may hold spaces.
    let rest = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    // utime and stime are fields 14 and 15 of the whole line, 12 and 13 here.
    let ticks: u64 = fields.get(11)?.parse::<u64>().ok()? + fields.get(12)?.parse::<u64>().ok()?;
    Some(ticks as f64 / 100.0)
}

/// One atlas's mip levels baked from the paintings' own levels (hand-painted chains):
/// per level from the first hand-painted one, its texels and sums.
struct LevelAtlas {
    level: u32,
    texels: TexelGeometry,
    sums: Accumulator,
}

/// Bakes every painting of `source` into each of `atlases` (the triangles and texels of
/// one painted material each), with the hand-painted mip chains when paintings have
/// hand-painted levels ([`super::chains`] describes them). Returns one
/// [`Baked`] per atlas and the seconds spent loading images.
///
/// The texels are taken, not borrowed: an atlas's surface points (2.6 GB at 8192²) are
/// dropped as soon as the atlases that need them (coverage, shininess, height, normals)
/// are made, before its colour atlases, and its position index once those exist
/// ([`Baked::surface`] keeps which texels were surface).
pub fn bake_atlases(
    geometry: &WorldGeometry,
    bvh: &SceneBvh,
    source: &dyn PaintingSource,
    options: &BakeOptions,
    atlases: Vec<(&AtlasTriangles, TexelGeometry)>,
    cache: Option<&VisibilityCache>,
) -> Result<(Vec<Baked>, StreamTimes)> {
    let paintings = source.summaries();
    if atlases.is_empty() {
        return Ok((Vec::new(), StreamTimes::default()));
    }
    let layout = Layout::of(paintings);
    let first = paintings
        .iter()
        .filter_map(|p| p.first_hand_painted_level)
        .min();
    let mut sums: Vec<Accumulator> = atlases
        .iter()
        .map(|(_, texels)| Accumulator::new(&layout, paintings, geometry, texels))
        .collect();
    // The baked mip levels: the paintings' levels carry neither bump nor shininess.
    let level_paintings: Vec<PaintingSummary> = paintings
        .iter()
        .map(|p| PaintingSummary {
            has_shininess: false,
            has_bump: false,
            ..p.clone()
        })
        .collect();
    let level_layout = Layout::of(&level_paintings);
    let res = atlases.first().map_or(0, |(_, t)| t.resolution);
    let count = crate::mips::level_count(res);
    let mut levels: Vec<Vec<LevelAtlas>> = atlases
        .iter()
        .map(|(triangles, _)| {
            let Some(first) = first else {
                return Vec::new();
            };
            // The levels' texels are made in parallel: the small ones are too few for
            // the rasteriser's bands to keep two cores busy.
            (first.max(1)..count)
                .into_par_iter()
                .map(|level| {
                    let texels = TexelGeometry::rasterize_atlas(
                        geometry,
                        crate::mips::level_size(res, level),
                        triangles,
                    );
                    let sums = Accumulator::new(&level_layout, &level_paintings, geometry, &texels);
                    LevelAtlas {
                        level,
                        texels,
                        sums,
                    }
                })
                .collect()
        })
        .collect();

    let mut times = StreamTimes::default();
    let indices: Vec<usize> = (0..paintings.len()).collect();
    for batch in indices.chunks(batch_size()) {
        let clock = Instant::now();
        let cpu = process_cpu_seconds();
        let loaded: Vec<Cow<PaintingImages>> = batch
            .par_iter()
            .map(|&i| source.load(i))
            .collect::<Result<_>>()?;
        times.images += clock.elapsed().as_secs_f64();
        if let (Some(before), Some(after)) = (cpu, process_cpu_seconds()) {
            times.images_cpu += after - before;
        }
        let inputs: Vec<PaintingInput> = batch
            .iter()
            .zip(&loaded)
            .map(|(&index, images)| {
                let summary = &paintings[index];
                PaintingInput {
                    name: &summary.name,
                    role: summary.role,
                    view: summary.view,
                    images,
                }
            })
            .collect();
        for group in prepare_groups(&inputs) {
            let mut prepared = Vec::with_capacity(group.len());
            let mut for_levels = Vec::with_capacity(group.len());
            for k in group.clone() {
                let (index, view) = (batch[k], &inputs[k].view);
                let seen = VisibilityCache::visibility(cache, index, geometry, bvh, view, options);
                let faces = first.map(|_| seen.visibility.faces.clone());
                prepared.push(Prepared::with_visibility(
                    &inputs[k],
                    geometry,
                    options,
                    seen.visibility,
                    &seen.projection,
                ));
                for_levels.push(faces.map(|faces| (faces, seen.projection)));
            }
            let pairs: Vec<(usize, &Prepared)> =
                group.clone().map(|k| batch[k]).zip(&prepared).collect();
            for (acc, (_, texels)) in sums.iter_mut().zip(&atlases) {
                acc.add_batch(&pairs, &layout, geometry, texels, bvh, options);
            }
            drop(pairs);
            drop(prepared);
            for (k, for_levels) in group.zip(for_levels) {
                if let (Some(first), Some((faces, projection))) = (first, for_levels) {
                    add_levels(
                        batch[k],
                        &inputs[k],
                        first,
                        count,
                        &faces,
                        &projection,
                        geometry,
                        bvh,
                        options,
                        &level_layout,
                        &mut levels,
                    );
                }
            }
        }
    }

    let mut baked: Vec<Baked> = sums
        .into_iter()
        .zip(atlases)
        .map(|(acc, (_, texels))| {
            acc.finish(
                &layout,
                paintings,
                geometry,
                Cow::Owned(texels),
                first,
                options,
            )
        })
        .collect();
    // Without hand-painted levels every atlas's list of baked levels is empty.
    for (baked, levels) in baked.iter_mut().zip(levels) {
        for level in levels {
            // A baked level is a chain's level itself: it has no automatic levels.
            let at_level = level.sums.finish(
                &level_layout,
                &level_paintings,
                geometry,
                Cow::Owned(level.texels),
                None,
                options,
            );
            debug_assert_eq!(
                at_level.resolution,
                crate::mips::level_size(res, level.level)
            );
            for (atlas, baked_level) in baked.levels.iter_mut().zip(at_level.levels) {
                atlas.mips.push(baked_level.texels);
            }
            for (view, baked_view) in baked.views.iter_mut().zip(at_level.views) {
                view.mask_mips.push(baked_view.mask);
                for (atlas, baked_level) in view.levels.iter_mut().zip(baked_view.levels) {
                    atlas.mips.push(baked_level.texels);
                }
            }
        }
    }
    Ok((baked, times))
}

/// The paintings' mip levels of painting `index` from the first hand-painted level on,
/// added to the sums of that level of every atlas: the first made directly
/// ([`PaintingImages::at_level`]), each further one derived from the one above
/// ([`PaintingImages::next_level`]). The layer tables `faces` and the mesh's
/// `projection` (those of level 0) depend on the mesh and camera only, so every level
/// reuses them.
#[allow(clippy::too_many_arguments)]
fn add_levels(
    index: usize,
    input: &PaintingInput,
    first: u32,
    count: u32,
    faces: &LayerFaces,
    projection: &ViewProjection,
    geometry: &WorldGeometry,
    bvh: &SceneBvh,
    options: &BakeOptions,
    layout: &Layout,
    levels: &mut [Vec<LevelAtlas>],
) {
    // Each level's images are made from the level above, so in order; after that the
    // levels are independent (every level has sums of its own) and are baked in
    // parallel. One level's sums still take the paintings one after another, in order,
    // so every sum is the same to the bit.
    let mut chain: Vec<(u32, PaintingImages)> = Vec::new();
    for level in first.max(1)..count {
        let images = match chain.last() {
            None => input.images.at_level(level),
            Some((_, above)) => input.images.next_level(level, above),
        };
        chain.push((level, images));
    }
    let level_view = |images: &PaintingImages| {
        let (width, height) = images.size();
        View {
            width,
            height,
            ..input.view
        }
    };
    // Every level shares the largest one's accepted triangles (`Prepared::new`).
    debug_assert!(chain.windows(2).all(|w| w[1].1.size() <= w[0].1.size()));
    let accept = chain.first().map(|(_, images)| {
        Prepared::accepted(&level_view(images), faces, geometry, options, projection)
    });
    let mut targets: Vec<Vec<&mut LevelAtlas>> = chain.iter().map(|_| Vec::new()).collect();
    for atlas in levels
        .iter_mut()
        .flat_map(|atlas_levels| atlas_levels.iter_mut())
    {
        if let Some(k) = chain.iter().position(|(level, _)| *level == atlas.level) {
            targets[k].push(atlas);
        }
    }
    chain
        .par_iter()
        .zip(targets)
        .for_each(|((_, images), targets)| {
            let level_input = PaintingInput {
                name: input.name,
                role: input.role,
                view: level_view(images),
                images,
            };
            let prepared = Prepared::new(
                &level_input,
                geometry,
                bvh,
                options,
                faces.clone(),
                projection,
                accept.clone(),
            );
            for l in targets {
                l.sums
                    .add(index, &prepared, layout, geometry, &l.texels, bvh, options);
            }
        });
}

/// [`bake_atlases`] without mip chains (callers that bake level 0 only).
pub(super) fn bake_level0(
    geometry: &WorldGeometry,
    bvh: &SceneBvh,
    source: &dyn PaintingSource,
    options: &BakeOptions,
    atlases: &[(&AtlasTriangles, &TexelGeometry)],
    cache: Option<&VisibilityCache>,
) -> Result<Vec<Baked>> {
    let paintings = source.summaries();
    let layout = Layout::of(paintings);
    let mut sums: Vec<Accumulator> = atlases
        .iter()
        .map(|(_, texels)| Accumulator::new(&layout, paintings, geometry, texels))
        .collect();
    for (index, summary) in paintings.iter().enumerate() {
        let images = source.load(index)?;
        let input = PaintingInput {
            name: &summary.name,
            role: summary.role,
            view: summary.view,
            images: &images,
        };
        let seen = VisibilityCache::visibility(cache, index, geometry, bvh, &summary.view, options);
        let prepared =
            Prepared::with_visibility(&input, geometry, options, seen.visibility, &seen.projection);
        for (acc, (_, texels)) in sums.iter_mut().zip(atlases) {
            acc.add(index, &prepared, &layout, geometry, texels, bvh, options);
        }
    }
    Ok(sums
        .into_iter()
        .zip(atlases)
        .map(|(acc, (_, texels))| {
            acc.finish(
                &layout,
                paintings,
                geometry,
                Cow::Borrowed(*texels),
                None,
                options,
            )
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bake::{ColourTexels, ShadeAtlas, ViewEffect, bake};
    use crate::testkit::gradient_image;
    use crate::visibility::BvhPreset;
    use glam::Vec3;

    /// The demo vase with its own lathe UVs at a few thousand triangles, its 128² texels
    /// and its BVH, with gradient paintings from the demo's views (the last a view
    /// painting): two shades each, and a hand-painted level 2 when `hand_painted`.
    struct Painted {
        geometry: WorldGeometry,
        bvh: SceneBvh,
        texels: TexelGeometry,
        views: Vec<(View, bool)>,
        images: Vec<PaintingImages>,
        names: Vec<String>,
    }

    impl Painted {
        fn new(hand_painted: bool) -> Self {
            let geometry = crate::demo::scale_mesh(4000).world();
            let bvh = SceneBvh::build(&geometry, BvhPreset::MediumBuild);
            let texels = TexelGeometry::rasterize(&geometry, 128);
            let mut views: Vec<(View, bool)> = crate::demo::demo_views()
                .iter()
                .map(|v| (v.view(64), false))
                .collect();
            views.push((crate::demo::side_pattern_view().view(64), true));
            let images: Vec<PaintingImages> = (0..views.len())
                .map(|i| {
                    let shades = vec![
                        (0.0, gradient_image(64, i as f32)),
                        (1.0, gradient_image(64, i as f32 + 0.5)),
                    ];
                    let mut images = PaintingImages::from_images(shades, None);
                    if hand_painted {
                        images.mips = vec![(2, 1.0, gradient_image(16, i as f32 + 0.25))];
                    }
                    images
                })
                .collect();
            let names = (0..views.len()).map(|i| format!("view_{i}")).collect();
            Painted {
                geometry,
                bvh,
                texels,
                views,
                images,
                names,
            }
        }

        fn inputs(&self) -> Vec<PaintingInput<'_>> {
            self.views
                .iter()
                .zip(&self.images)
                .zip(&self.names)
                .map(|((&(view, is_view), images), name)| PaintingInput {
                    name,
                    role: if is_view {
                        PaintingRole::View(ViewEffect {
                            eye: view.camera.eye,
                            at: view.camera.at,
                            cutoff: 0.9,
                            falloff: 4.0,
                        })
                    } else {
                        PaintingRole::Base
                    },
                    view,
                    images,
                })
                .collect()
        }

        /// The streamed bake of every painting into the one atlas.
        fn bake_atlases(&self, options: &BakeOptions) -> Baked {
            let inputs = self.inputs();
            let source = InMemory::new(&inputs);
            let triangles = AtlasTriangles::default();
            let (mut baked, _) = bake_atlases(
                &self.geometry,
                &self.bvh,
                &source,
                options,
                vec![(&triangles, self.texels.clone())],
                None,
            )
            .expect("paintings in memory load");
            baked.pop().expect("one atlas")
        }
    }

    /// The streamed bake adds a loaded batch run by run ([`Accumulator::add_batch`]); the
    /// one-at-a-time bake adds each painting over the whole atlas before the next. Both
    /// must give the same atlases to the bit, base coat and view painting alike.
    #[test]
    fn a_batch_adds_exactly_what_its_paintings_add_one_at_a_time() {
        let painted = Painted::new(false);
        let (geometry, bvh, texels) = (&painted.geometry, &painted.bvh, &painted.texels);
        let inputs = painted.inputs();
        let options = BakeOptions {
            weight_atlas: true,
            ..Default::default()
        };
        let one_at_a_time = bake(geometry, texels, bvh, &inputs, &options, &|_| {});
        assert!(batch_size() >= 2 && prepare_groups(&inputs[..2]).len() == 1);
        let batched = painted.bake_atlases(&options);
        let bits = |v: &[Vec3]| -> Vec<[u32; 3]> {
            v.iter().map(|t| t.to_array().map(f32::to_bits)).collect()
        };
        let bits1 = |v: &[f32]| -> Vec<u32> { v.iter().map(|x| x.to_bits()).collect() };
        assert_eq!(batched.levels.len(), 2);
        for (a, b) in one_at_a_time.levels.iter().zip(&batched.levels) {
            assert!(
                bits(&a.texels.linear()) == bits(&b.texels.linear()),
                "shade {} differs",
                a.shade
            );
        }
        let (a, b) = (&one_at_a_time.weight, &batched.weight);
        assert!(a.as_deref().map(bits1) == b.as_deref().map(bits1) && a.is_some());
        assert_eq!(one_at_a_time.covered, batched.covered);
        assert_eq!(batched.views.len(), 1);
        let (a, b) = (&one_at_a_time.views[0], &batched.views[0]);
        assert!(bits1(&a.mask) == bits1(&b.mask), "the view mask differs");
        for (a, b) in a.levels.iter().zip(&b.levels) {
            assert!(
                bits(&a.texels.linear()) == bits(&b.texels.linear()),
                "view shade {}",
                a.shade
            );
        }
        // The paintings did paint: the comparison is not of two empty atlases.
        assert!(batched.covered.iter().filter(|&&c| c).count() > 5000);
        assert!(b.mask.iter().any(|&m| m > 0.0));
    }

    /// A compact bake holds, atlas by atlas and level by level, the bytes
    /// [`ColourTexels::compact`] makes of what the linear bake holds: making each atlas's
    /// automatic levels as soon as it is filled, and compacting it then, changes no value,
    /// base coat and view painting alike.
    #[test]
    fn a_compact_bake_holds_the_bytes_of_the_linear_one() {
        let painted = Painted::new(true);
        let linear = painted.bake_atlases(&BakeOptions::default());
        let compact = painted.bake_atlases(&BakeOptions {
            compact_colour: true,
            ..Default::default()
        });
        let res = linear.resolution;
        let same = |a: &ShadeAtlas, b: &ShadeAtlas| {
            assert_eq!(a.mips.len(), b.mips.len(), "shade {}", a.shade);
            // Level 1 is automatic, levels 2.. are baked from the hand-painted level.
            assert_eq!(a.mips.len() as u32, crate::mips::level_count(res) - 1);
            let levels = std::iter::once(&a.texels).chain(&a.mips);
            let compacted = std::iter::once(&b.texels).chain(&b.mips);
            for (level, (a, b)) in levels.zip(compacted).enumerate() {
                let side = crate::mips::level_size(res, level as u32) as usize;
                assert!(matches!(a, ColourTexels::Linear(_)));
                assert!(matches!(b, ColourTexels::Srgb8(_)));
                let expected = ColourTexels::compact(&a.linear(), side);
                assert!(*b == expected, "level {level} differs");
            }
        };
        assert_eq!(linear.levels.len(), 2);
        for (a, b) in linear.levels.iter().zip(&compact.levels) {
            same(a, b);
        }
        let (a, b) = (&linear.views[0], &compact.views[0]);
        assert_eq!(a.mask, b.mask);
        assert_eq!(a.mask_mips, b.mask_mips);
        assert_eq!(a.mask_mips.len(), a.levels[0].mips.len());
        for (a, b) in a.levels.iter().zip(&b.levels) {
            same(a, b);
        }
    }

    /// The tile loops' AVX2 build ([`super::super::tiles`]) makes every atlas, mip level,
    /// view mask and weight of the portable build to the bit. On an x86-64 CPU without
    /// AVX2 and FMA both bakes would run the portable build, so the test refuses to pass
    /// there instead of comparing a build with itself.
    #[test]
    fn wide_instructions_change_no_bit() {
        #[cfg(target_arch = "x86_64")]
        assert!(
            super::super::tiles::wide_instructions(true),
            "this CPU has no AVX2 and FMA: the AVX2 build cannot be compared here"
        );
        let painted = Painted::new(true);
        let bake = |wide_instructions| {
            painted.bake_atlases(&BakeOptions {
                weight_atlas: true,
                wide_instructions,
                ..Default::default()
            })
        };
        let (portable, wide) = (bake(false), bake(true));
        let bits = |levels: &[ShadeAtlas]| -> Vec<Vec<u32>> {
            levels
                .iter()
                .flat_map(|level| std::iter::once(&level.texels).chain(&level.mips))
                .map(|texels| {
                    texels
                        .linear()
                        .iter()
                        .flat_map(|t| t.to_array().map(f32::to_bits))
                        .collect()
                })
                .collect()
        };
        let bits1 = |v: &[f32]| -> Vec<u32> { v.iter().map(|x| x.to_bits()).collect() };
        assert!(
            bits(&portable.levels) == bits(&wide.levels),
            "a shade level differs"
        );
        assert!(portable.weight.as_deref().map(bits1) == wide.weight.as_deref().map(bits1));
        assert_eq!(portable.covered, wide.covered);
        let (a, b) = (&portable.views[0], &wide.views[0]);
        assert!(bits1(&a.mask) == bits1(&b.mask), "the view mask differs");
        assert!(bits(&a.levels) == bits(&b.levels), "a view level differs");
        // What is compared was painted: covered texels, a view mask, automatic mip levels.
        assert!(wide.covered.iter().filter(|&&c| c).count() > 5000);
        assert!(b.mask.iter().any(|&m| m > 0.0));
        assert!(!wide.levels[0].mips.is_empty());
    }
}
