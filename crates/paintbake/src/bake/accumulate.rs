//! The running sums of one atlas while paintings pass over it one at a time, and how
//! they become the finished atlases (normalisation, fill, dilation).

use std::borrow::Cow;
use std::time::Instant;

use glam::{Vec2, Vec3, Vec4};
use rayon::prelude::*;

use super::chains::finished_colour;
use super::output::{ViewFinish, scalar_atlas, view_atlas};
use super::prepared::{Prepared, TexelFrames};
use super::sparse::{SparseRun, SparseSums};
use super::stream::PaintingSummary;
use super::tiles::{LevelRule, TileContext, base_tile, view_tile};
use super::{BakeOptions, BakeStats, Baked, PaintingStats};
use crate::atlas::dilate::{BAND_ROWS, PlanCache, filled_atlas_from};
use crate::atlas::texels::{NO_TEXEL, surface_mask};
use crate::atlas::{Texel, TexelGeometry};
use crate::mesh::WorldGeometry;
use crate::visibility::SceneBvh;

/// What the sums of a bake hold, decided by the paintings before any is loaded: the
/// union of the base shade values, whether shininess and height are summed, and the view
/// paintings' own shade counts.
#[derive(Clone, Debug)]
pub(super) struct Layout {
    pub(super) levels: Vec<f32>,
    pub(super) with_shininess: bool,
    pub(super) with_bump: bool,
    /// Per painting: its index among the view paintings, for view paintings.
    pub(super) view_slot: Vec<Option<usize>>,
    /// Per view painting: its shade count.
    pub(super) view_shades: Vec<usize>,
}

impl Layout {
    pub(super) fn of(paintings: &[PaintingSummary]) -> Self {
        let base = || paintings.iter().filter(|p| p.is_base());
        let mut levels: Vec<f32> = base().flat_map(|p| p.shades.iter().copied()).collect();
        levels.sort_by(f32::total_cmp);
        levels.dedup();
        let mut view_shades = Vec::new();
        let view_slot = paintings
            .iter()
            .map(|p| {
                (!p.is_base()).then(|| {
                    view_shades.push(p.shades.len());
                    view_shades.len() - 1
                })
            })
            .collect();
        Layout {
            levels,
            with_shininess: base().any(|p| p.has_shininess),
            with_bump: base().any(|p| p.has_bump),
            view_slot,
            view_shades,
        }
    }
}

/// Texels per unit of parallel work: small enough that two cores share an atlas evenly
/// and that a run's texels and sums stay in cache while its painting passes over them.
pub(super) const RUN_TEXELS: usize = 2048;

/// The largest atlas (texels) whose view paintings are finished alongside its shade
/// levels ([`Accumulator::finish`]): 4096², where a view painting's float atlases and
/// their mip levels are about 0.5 GiB.
pub(super) const OVERLAPPED_FINISH_TEXELS: usize = 4096 * 4096;

/// One atlas's running sums: per surface point (texels, then their instance copies)
/// Σ m_j × premultiplied t_j(d) per shade level (alpha: Σ m_j α_j(d)), Σ m_j, and the
/// shininess, height and view-painting sums when the bake has them. A view painting's
/// sums exist only where it wrote ([`SparseSums`]).
///
/// Each shade level (and each shade of a view painting) has a buffer of its own, so that
/// finishing the atlases can drop a level's sums as soon as its atlas is made: at 8192²
/// one level's sums are 0.9 GB, and holding every level's until the last atlas existed
/// was most of the bake's peak.
pub(super) struct Accumulator {
    /// Per shade level, per point.
    sums: Vec<Vec<Vec4>>,
    weight: Vec<f32>,
    shininess: Vec<Vec2>,
    height: Vec<Vec2>,
    view_masks: Vec<SparseSums<f32>>,
    /// Per view painting, per shade of that painting, per point.
    view_values: Vec<Vec<SparseSums<Vec4>>>,
    frames: TexelFrames,
    stats: Vec<PaintingStats>,
    rays: u64,
}

impl Accumulator {
    pub(super) fn new(
        layout: &Layout,
        paintings: &[PaintingSummary],
        geometry: &WorldGeometry,
        texels: &TexelGeometry,
    ) -> Self {
        let (count, copies) = (texels.texels.len(), texels.copies.len());
        let n = count + copies;
        // Zeroed allocations, not `vec![Vec4::ZERO; n]`: the standard library recognises
        // zero only for primitive elements and filled the glam vectors one by one, on this
        // thread, before any painting started. That memset touched every fresh page of
        // the sums (5% of a 2048² demo bake's samples, serial). A zeroed block is fresh
        // memory the kernel hands out as zero, so its pages are first touched by the
        // parallel resampling instead.
        let zeroed = |len: usize| bytemuck::zeroed_vec::<Vec4>(len);
        Accumulator {
            sums: layout.levels.iter().map(|_| zeroed(n)).collect(),
            weight: vec![0.0; n],
            shininess: bytemuck::zeroed_vec(if layout.with_shininess { n } else { 0 }),
            height: bytemuck::zeroed_vec(if layout.with_bump { n } else { 0 }),
            view_masks: layout
                .view_shades
                .iter()
                .map(|_| SparseSums::new(count, copies))
                .collect(),
            view_values: layout
                .view_shades
                .iter()
                .map(|&s| (0..s).map(|_| SparseSums::new(count, copies)).collect())
                .collect(),
            frames: TexelFrames::new(geometry, texels.resolution),
            stats: paintings
                .iter()
                .map(|p| PaintingStats {
                    name: p.name.clone(),
                    texels: 0,
                    seconds: 0.0,
                })
                .collect(),
            rays: 0,
        }
    }

    /// Adds painting `index` (prepared as `painting`) to every surface point.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn add(
        &mut self,
        index: usize,
        painting: &Prepared,
        layout: &Layout,
        geometry: &WorldGeometry,
        texels: &TexelGeometry,
        bvh: &SceneBvh,
        options: &BakeOptions,
    ) {
        self.add_batch(&[(index, painting)], layout, geometry, texels, bvh, options);
    }

    /// Adds the paintings of `batch` (index and prepared painting, in scene order) to
    /// every surface point. Each run of points takes the whole batch before the next
    /// run: its texels and sums are read from memory once per batch instead of once per
    /// painting, and every point still adds its paintings in scene order, so the sums
    /// are those of adding them one at a time, to the bit.
    pub(super) fn add_batch(
        &mut self,
        batch: &[(usize, &Prepared)],
        layout: &Layout,
        geometry: &WorldGeometry,
        texels: &TexelGeometry,
        bvh: &SceneBvh,
        options: &BakeOptions,
    ) {
        let clock = Instant::now();
        let rays_before = bvh.rays_cast();
        let count = texels.texels.len();
        let rules: Vec<Vec<LevelRule>> = batch
            .iter()
            .map(|(_, p)| {
                let shades: Vec<f32> = p.shades.iter().map(|(d, _)| *d).collect();
                LevelRule::for_levels(&shades, &layout.levels)
            })
            .collect();
        let edge = options.samples_per_edge.clamp(1, 4);
        let frames = &self.frames;
        let wide = super::tiles::wide_instructions(options.wide_instructions);
        let shared: Vec<Shared> = rules
            .iter()
            .map(|rules| Shared {
                geometry,
                bvh,
                frames,
                edge,
                rules,
                options,
                wide,
            })
            .collect();
        let mut painted = vec![0usize; batch.len()];
        let mut busy = vec![0f64; batch.len()];
        // The texels, then their instance copies, each with its own slice of the sums.
        for (points, first) in [(&texels.texels[..], 0), (&texels.copies[..], count)] {
            if points.is_empty() {
                continue;
            }
            let end = first + points.len();
            let runs = points.len().div_ceil(RUN_TEXELS);
            let sums = split_columns(&mut self.sums, first, end, runs);
            let weight = self.weight[first..end].chunks_mut(RUN_TEXELS);
            let shininess = split_runs(&mut self.shininess, first, end, runs);
            let height = split_runs(&mut self.height, first, end, runs);
            let mut views: Vec<Vec<ViewRun>> = (0..runs).map(|_| Vec::new()).collect();
            for (masks, values) in self.view_masks.iter_mut().zip(self.view_values.iter_mut()) {
                let masks = masks.runs(first, end, RUN_TEXELS);
                let mut values: Vec<_> = values
                    .iter_mut()
                    .map(|v| v.runs(first, end, RUN_TEXELS).into_iter())
                    .collect();
                for (run, masks) in views.iter_mut().zip(masks) {
                    let values = values.iter_mut().filter_map(Iterator::next).collect();
                    run.push((masks, values));
                }
            }
            let run_sums: Vec<RunSums> = sums
                .into_iter()
                .zip(weight)
                .zip(shininess)
                .zip(height)
                .zip(views)
                .map(|((((sums, weight), shininess), height), views)| RunSums {
                    sums,
                    weight,
                    shininess,
                    height,
                    views,
                })
                .collect();
            let per_run: Vec<(Vec<usize>, Vec<f64>)> = points
                .par_chunks(RUN_TEXELS)
                .zip(run_sums.into_par_iter())
                .map(|(run, mut sums)| {
                    let mut painted = vec![0usize; batch.len()];
                    let mut busy = vec![0f64; batch.len()];
                    for (b, &(index, painting)) in batch.iter().enumerate() {
                        let clock = Instant::now();
                        let context = shared[b].context(run);
                        painted[b] += match layout.view_slot[index] {
                            None => base_tile(
                                painting,
                                &context,
                                &mut sums.sums,
                                sums.weight,
                                sums.shininess.as_deref_mut(),
                                sums.height
                                    .as_deref_mut()
                                    .filter(|_| painting.bump.is_some()),
                            ),
                            Some(slot) => {
                                let (masks, values) = &mut sums.views[slot];
                                view_tile(painting, &context, masks, values)
                            }
                        };
                        busy[b] += clock.elapsed().as_secs_f64();
                    }
                    (painted, busy)
                })
                .collect();
            for (run_painted, run_busy) in per_run {
                for b in 0..batch.len() {
                    painted[b] += run_painted[b];
                    busy[b] += run_busy[b];
                }
            }
        }
        // The batch's wall time, shared out by the time each painting kept a core busy.
        let seconds = clock.elapsed().as_secs_f64();
        let total_busy: f64 = busy.iter().sum();
        for (b, &(index, _)) in batch.iter().enumerate() {
            let stats = &mut self.stats[index];
            stats.texels += painted[b];
            stats.seconds += if total_busy > 0.0 {
                seconds * busy[b] / total_busy
            } else {
                seconds / batch.len() as f64
            };
        }
        self.rays += bvh.rays_cast() - rays_before;
    }

    /// The finished atlases: instance copies folded into their texels, then per level the
    /// normalised sums, filled over uncovered texels and dilated over the gutter. Every
    /// buffer of sums is dropped as soon as the atlases made from it exist. The colour
    /// atlases (three lanes) are made beside their four-lane sums, one at a time
    /// ([`filled_atlas_from`]); a view painting's atlases from its sparse sums.
    ///
    /// Texels given owned are dropped, all but their position index, once the atlases
    /// that need their surface points (coverage, shininess, height, normals) are made and
    /// before the colour atlases are: at 8192² that is 2.6 GB gone before 5.4 GB of
    /// colour atlases exist.
    pub(super) fn finish(
        mut self,
        layout: &Layout,
        paintings: &[PaintingSummary],
        geometry: &WorldGeometry,
        texels: Cow<'_, TexelGeometry>,
        first_hand_painted: Option<u32>,
        options: &BakeOptions,
    ) -> Baked {
        let texel_count = texels.texels.len();
        // Instance copies add to the texel they copy; from here on only the texels count.
        if !texels.copies.is_empty() {
            let fold = |values: &mut Vec<Vec4>| {
                for (c, &owner) in texels.copy_of.iter().enumerate() {
                    let add = values[texel_count + c];
                    values[owner as usize] += add;
                }
                values.truncate(texel_count);
            };
            self.sums.iter_mut().for_each(fold);
            for (c, &owner) in texels.copy_of.iter().enumerate() {
                let (from, to) = (texel_count + c, owner as usize);
                let add = self.weight[from];
                self.weight[to] += add;
                if layout.with_shininess {
                    let add = self.shininess[from];
                    self.shininess[to] += add;
                }
                if layout.with_bump {
                    let add = self.height[from];
                    self.height[to] += add;
                }
                for mask in &mut self.view_masks {
                    let add = mask.get(from);
                    mask.put(to, (mask.get(to) + add).min(1.0));
                }
            }
            self.weight.truncate(texel_count);
            self.view_masks
                .iter_mut()
                .for_each(SparseSums::truncate_to_texels);
            for values in self.view_values.iter_mut().flatten() {
                for (c, &owner) in texels.copy_of.iter().enumerate() {
                    let add = values.get(texel_count + c);
                    values.put(owner as usize, values.get(owner as usize) + add);
                }
                values.truncate_to_texels();
            }
        }
        let default_shininess = options.shininess / 255.0;
        let resolution = texels.resolution;
        let size = (resolution * resolution) as usize;
        let mut covered = vec![false; size];
        let sums = &self.sums;
        let band = BAND_ROWS * resolution as usize;
        // Per band of rows: (covered, uncovered) interior texels.
        let (covered_count, uncovered) = covered
            .par_chunks_mut(band)
            .enumerate()
            .map(|(b, covered)| {
                let mut counts = (0, 0);
                for (i, t, at) in texels.band(b, BAND_ROWS) {
                    let is_covered = sums.iter().any(|level| level[i].w > options.min_weight);
                    if t.interior {
                        if is_covered {
                            counts.0 += 1;
                        } else {
                            counts.1 += 1;
                        }
                    }
                    covered[at] = is_covered;
                }
                counts
            })
            .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));

        let plans = PlanCache::default();
        let shininess = layout.with_shininess.then(|| {
            let sums = std::mem::take(&mut self.shininess);
            scalar_atlas(
                &texels,
                &sums,
                default_shininess,
                options.min_weight,
                &plans,
            )
        });
        let height = layout.with_bump.then(|| {
            let sums = std::mem::take(&mut self.height);
            scalar_atlas(&texels, &sums, 0.0, options.min_weight, &plans)
        });
        let normals = height
            .as_ref()
            .map(|height| crate::bump::normal_map(geometry, &texels, height, options.bump_depth));
        let (overlapping_texels, instance_points) =
            (texels.overlapping_texels, texels.copies.len());
        // From here on only where each texel sits is needed.
        let index: Cow<[u32]> = match texels {
            Cow::Owned(texels) => Cow::Owned(texels.index),
            Cow::Borrowed(texels) => Cow::Borrowed(&texels.index),
        };
        let surface = surface_mask(&index);
        // The weight atlas is spread out of its sums only now: beside the surface points
        // and every sum it was the 8192² bake's peak.
        let weight = &self.weight;
        let atlas_weight = options.weight_atlas.then(|| {
            let mut atlas_weight = vec![0f32; size];
            atlas_weight
                .par_chunks_mut(band)
                .zip(index.par_chunks(band))
                .for_each(|(atlas_weight, index)| {
                    for (out, &i) in atlas_weight.iter_mut().zip(index) {
                        if i != NO_TEXEL {
                            *out = weight[i as usize];
                        }
                    }
                });
            atlas_weight
        });
        drop(std::mem::take(&mut self.weight));
        let side = resolution as usize;
        let level_sums = std::mem::take(&mut self.sums);
        // One level after another, each filled band by band in parallel: a level's atlas
        // exists beside its sums until it is made (0.75 GiB and 0.8 GiB at 8192²), so
        // levels made two at a time were the 8192² bake's peak. They share one dilation
        // plan, which the first makes while the others would have waited for it anyway;
        // their automatic mip levels share another (one coverage weighs them all).
        let finish_levels = || {
            let mip_plans = PlanCache::default();
            layout
                .levels
                .iter()
                .zip(level_sums)
                .map(|(&shade, sums)| {
                    // The level's sums are dropped as soon as its atlas exists.
                    let atlas = filled_atlas_from(
                        &index,
                        side,
                        &sums,
                        Vec3::splat(0.5),
                        |sum: &Vec4| (sum.w > options.min_weight).then(|| sum.truncate() / sum.w),
                        &plans,
                    );
                    drop(sums);
                    finished_colour(
                        shade,
                        atlas,
                        &covered,
                        resolution,
                        first_hand_painted,
                        options.compact_colour,
                        &mip_plans,
                    )
                })
                .collect::<Vec<_>>()
        };

        // Each view painting's sums are dropped as soon as its atlases are made.
        let view_sums: Vec<(SparseSums<f32>, Vec<SparseSums<Vec4>>)> =
            std::mem::take(&mut self.view_masks)
                .into_iter()
                .zip(std::mem::take(&mut self.view_values))
                .collect();
        let jobs: Vec<_> = paintings
            .iter()
            .zip(&layout.view_slot)
            .filter(|(_, slot)| slot.is_some())
            .map(|(p, _)| p)
            .zip(view_sums)
            .collect();
        let finish = ViewFinish {
            surface: &surface,
            first_hand_painted,
            compact: options.compact_colour,
        };
        let finish_views = || {
            jobs.into_par_iter()
                .map(|(p, (masks, values))| {
                    view_atlas(p, &index, side, masks, values, &finish, &plans)
                })
                .collect::<Vec<_>>()
        };
        // Both finishes spend much of their time making dilation plans, each on one thread,
        // so side by side they keep both cores busy. The view paintings' atlases then exist
        // beside the levels' sums and atlases, which only small atlases can afford: at
        // 8192² that would be the bake's peak.
        let (levels, views) = if size <= OVERLAPPED_FINISH_TEXELS {
            rayon::join(finish_levels, finish_views)
        } else {
            let levels = finish_levels();
            (levels, finish_views())
        };

        let surface_texels = covered_count + uncovered;
        Baked {
            resolution,
            levels,
            shininess,
            height,
            normals,
            views,
            weight: atlas_weight,
            covered,
            surface,
            stats: BakeStats {
                surface_texels,
                covered_texels: covered_count,
                coverage: if surface_texels > 0 {
                    covered_count as f64 / surface_texels as f64
                } else {
                    0.0
                },
                uncovered_texels: uncovered,
                overlapping_texels,
                instance_points,
                rays_cast: self.rays,
                tile_instructions: super::tiles::instructions_name(options.wide_instructions),
                paintings: self.stats,
            },
        }
    }
}

/// One run's slices of an accumulator's sums: per shade level its sums, and per view
/// painting its masks and per shade its values.
struct RunSums<'a> {
    sums: Vec<&'a mut [Vec4]>,
    weight: &'a mut [f32],
    shininess: Option<&'a mut [Vec2]>,
    height: Option<&'a mut [Vec2]>,
    views: Vec<ViewRun<'a>>,
}

/// One run's blocks of a view painting's sums: its masks, and per shade its values.
type ViewRun<'a> = (SparseRun<'a, f32>, Vec<SparseRun<'a, Vec4>>);

/// What every run of one painting's pass shares.
struct Shared<'a> {
    geometry: &'a WorldGeometry,
    bvh: &'a SceneBvh,
    frames: &'a TexelFrames,
    edge: u32,
    rules: &'a [LevelRule],
    options: &'a BakeOptions,
    /// [`super::tiles::wide_instructions`], asked once per batch of paintings.
    wide: bool,
}

impl Shared<'_> {
    fn context<'c>(&'c self, run: &'c [Texel]) -> TileContext<'c> {
        TileContext {
            geometry: self.geometry,
            bvh: self.bvh,
            frames: self.frames,
            texels: run,
            samples: self.frames.samples(run, self.edge),
            edge: self.edge,
            per_texel: (self.edge * self.edge) as usize,
            rules: self.rules,
            max_angle: self.options.max_angle_deg.to_radians(),
            min_weight: self.options.min_weight,
            default_shininess: self.options.shininess / 255.0,
            wide: self.wide,
        }
    }
}

/// Per run of `RUN_TEXELS` points of `first..end`, its slice of each of `columns` (the
/// buffers of one kind of sum, a level or a shade each).
fn split_columns<T>(
    columns: &mut [Vec<T>],
    first: usize,
    end: usize,
    runs: usize,
) -> Vec<Vec<&mut [T]>> {
    let mut split: Vec<Vec<&mut [T]>> = (0..runs)
        .map(|_| Vec::with_capacity(columns.len()))
        .collect();
    for column in columns {
        for (run, slice) in split
            .iter_mut()
            .zip(column[first..end].chunks_mut(RUN_TEXELS))
        {
            run.push(slice);
        }
    }
    split
}

/// Per run of `RUN_TEXELS` points of `first..end`, its slice of `values`, or `None` for
/// every run when the bake keeps no such sums (`values` is empty).
fn split_runs(
    values: &mut [Vec2],
    first: usize,
    end: usize,
    runs: usize,
) -> Vec<Option<&mut [Vec2]>> {
    if values.is_empty() {
        return (0..runs).map(|_| None).collect();
    }
    values[first..end]
        .chunks_mut(RUN_TEXELS)
        .map(Some)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bake::{PaintingInput, PaintingRole, ViewEffect};
    use crate::painting::PaintingImages;
    use crate::testkit::gradient_image;
    use crate::visibility::BvhPreset;

    impl Accumulator {
        /// Bytes of the view paintings' sums in use, and what dense buffers would take.
        fn view_bytes(&mut self) -> (usize, usize) {
            let sums = self.view_values.iter_mut().flatten();
            let masks = self.view_masks.iter_mut();
            let used = sums.map(SparseSums::heap_bytes).sum::<usize>()
                + masks.map(SparseSums::heap_bytes).sum::<usize>();
            let points = self.weight.len();
            let dense = self.view_masks.len() * points * 4
                + self.view_values.iter().flatten().count() * points * 16;
            (used, dense)
        }
    }

    /// A view painting that sees a side of the vase keeps sums for about what it sees:
    /// the texels it leaves at zero take no memory, so its sums are well under the dense
    /// buffers they replace, and not empty.
    #[test]
    fn a_view_painting_keeps_sums_only_where_it_painted() {
        let geometry = crate::demo::scale_mesh(4000).world();
        let bvh = SceneBvh::build(&geometry, BvhPreset::MediumBuild);
        let texels = TexelGeometry::rasterize(&geometry, 1024);
        let view = crate::demo::side_pattern_view().view(64);
        let images = PaintingImages::from_images(
            vec![
                (0.0, gradient_image(64, 0.0)),
                (1.0, gradient_image(64, 0.5)),
            ],
            None,
        );
        let input = PaintingInput {
            name: "side",
            role: PaintingRole::View(ViewEffect {
                eye: view.camera.eye,
                at: view.camera.at,
                cutoff: 0.9,
                falloff: 4.0,
            }),
            view,
            images: &images,
        };
        let options = BakeOptions::default();
        let summaries = [PaintingSummary::of(&input)];
        let layout = Layout::of(&summaries);
        let mut sums = Accumulator::new(&layout, &summaries, &geometry, &texels);
        assert_eq!(
            sums.view_bytes().0,
            0,
            "nothing is held before the painting"
        );
        let faces = crate::visibility::layer_faces(&bvh, &geometry, &view);
        let projection =
            crate::visibility::ViewProjection::new(&geometry, &view, options.visibility, &faces);
        let prepared = Prepared::new(&input, &geometry, &bvh, &options, faces, &projection, None);
        sums.add(0, &prepared, &layout, &geometry, &texels, &bvh, &options);
        let (used, dense) = sums.view_bytes();
        let painted = sums.stats[0].texels;
        assert!(
            painted > 1000,
            "the view paints the vase ({painted} texels)"
        );
        let fraction = used as f64 / dense as f64;
        let painted_fraction = painted as f64 / texels.texels.len() as f64;
        // 0.41 of the blocks hold the 0.32 of the texels painted, at 1024²: every painted
        // texel's block is in use, and the blocks follow the painted area closely.
        assert!(
            fraction >= painted_fraction && fraction < 0.45,
            "{used} of {dense} bytes ({fraction:.3}) for {painted} of {} texels",
            texels.texels.len()
        );
    }
}
