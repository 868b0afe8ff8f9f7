//! UV-space rasterisation: the surface point behind every atlas texel.
//!
//! Each triangle is rasterised once per bake. A texel whose centre lies inside a UV
//! triangle is an *interior* texel with that triangle's barycentrics. Texels within one
//! texel (in x and y) of a triangle but outside every triangle are *edge* texels: bilinear
//! filtering at points inside the chart reads them, so they get the nearest surface point
//! of the nearest triangle and are baked like interior texels (DESIGN "rasterise once").
//! The atlas is processed in bands of rows in parallel; triangles are binned by row range.

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use super::uv_rule::{Wrap, placements};
use crate::imaging::{ceil_exact, floor_exact};
use crate::mesh::{Mesh, WorldGeometry};

/// One atlas texel with its surface point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Texel {
    /// The texel's column and row in the atlas: 16 bits, since atlases are at most
    /// [`crate::scene::MAX_RESOLUTION`] wide, so that a texel is 32 bytes, not 36 (0.2 GiB
    /// of the 8192² scale bake's peak).
    pub x: u16,
    pub y: u16,
    pub triangle: u32,
    /// Barycentric weights of vertices 1 and 2 (vertex 0 gets `1 - b.x - b.y`).
    pub bary: Vec2,
    pub position: Vec3,
    /// Whether the texel centre lies inside its triangle (not an edge texel).
    pub interior: bool,
}

const _: () = assert!(crate::scene::MAX_RESOLUTION <= 1 << 16);

impl Texel {
    /// Where the texel sits in a `resolution`² atlas: `y × resolution + x`.
    #[inline]
    pub fn atlas_index(&self, resolution: u32) -> usize {
        self.y as usize * resolution as usize + self.x as usize
    }

    /// The unit interpolated shading normal at the texel, computed from its triangle and
    /// barycentrics as its position was. Only the normal map asks for it, so it is not
    /// stored (12 bytes a texel, 0.6 GiB of the 8192² scale bake's peak).
    pub fn normal(&self, geometry: &WorldGeometry) -> Vec3 {
        shading_normal(geometry, self.triangle, self.bary)
    }
}

/// Every texel the bake writes, in row-major order, and the lookup from atlas position.
#[derive(Clone, Debug)]
pub struct TexelGeometry {
    pub resolution: u32,
    pub texels: Vec<Texel>,
    /// `index[y * resolution + x]` is the position in `texels`, or `u32::MAX` for none.
    pub index: Vec<u32>,
    /// Interior texels claimed by more than one triangle (overlapping UVs).
    pub overlapping_texels: usize,
    /// The same texels on further instances of their primitive (a mesh placed by several
    /// nodes): each copy is a surface point of its own whose paint goes to the texel
    /// `copy_of[i]` of `texels`.
    pub copies: Vec<Texel>,
    pub copy_of: Vec<u32>,
}

/// The triangles one atlas holds and how its addresses wrap.
#[derive(Clone, Debug, Default)]
pub struct AtlasTriangles {
    /// The triangles rasterised (those of the material's primary parts).
    pub triangles: Vec<u32>,
    pub wrap: [Wrap; 2],
    /// Instances: (first triangle of the primary part, first triangle of the instance,
    /// triangle count).
    pub instances: Vec<(u32, u32, u32)>,
}

impl AtlasTriangles {
    /// Every triangle of `geometry`, clamped addresses, no instances.
    pub fn all(geometry: &WorldGeometry) -> Self {
        AtlasTriangles {
            triangles: (0..geometry.triangles.len() as u32).collect(),
            ..Default::default()
        }
    }

    /// The triangles of a material's atlas: its primary parts', with their instances.
    pub fn of_material(
        mesh: &Mesh,
        geometry: &WorldGeometry,
        atlas: &super::MaterialAtlas,
    ) -> Self {
        let mut triangles = Vec::new();
        let mut instances = Vec::new();
        for &p in &atlas.parts {
            let first = geometry.part_first_triangle[p];
            let count = mesh.parts[p].triangle_count() as u32;
            match mesh.parts[p].instance_of {
                None => triangles.extend(first..first + count),
                Some(primary) => {
                    instances.push((geometry.part_first_triangle[primary], first, count))
                }
            }
        }
        instances.sort_unstable();
        AtlasTriangles {
            triangles,
            wrap: atlas.wrap,
            instances,
        }
    }
}

const BAND_ROWS: u32 = 32;
/// The entry of [`TexelGeometry::index`] for a position that holds no texel.
pub const NO_TEXEL: u32 = u32::MAX;

impl TexelGeometry {
    /// Rasterises every non-degenerate triangle of `geometry` at `resolution`².
    pub fn rasterize(geometry: &WorldGeometry, resolution: u32) -> Self {
        Self::rasterize_atlas(geometry, resolution, &AtlasTriangles::all(geometry))
    }

    /// Rasterises the non-degenerate triangles of one atlas at `resolution`², wrapping
    /// addresses along repeating axes, and copies the texels of every instance.
    pub fn rasterize_atlas(
        geometry: &WorldGeometry,
        resolution: u32,
        atlas: &AtlasTriangles,
    ) -> Self {
        assert_eq!(
            geometry.uvs.len(),
            geometry.positions.len(),
            "atlas UVs must be assigned first"
        );
        // Scenes and the command line refuse larger atlases before any bake begins.
        assert!(
            resolution <= crate::scene::MAX_RESOLUTION,
            "texel coordinates are 16 bits"
        );
        let scale = resolution as f32;
        let bands = resolution.div_ceil(BAND_ROWS) as usize;
        let mut binned: Vec<Vec<(u32, Vec2)>> = vec![Vec::new(); bands];
        for &t in &atlas.triangles {
            if geometry.face_normals[t as usize] == Vec3::ZERO {
                continue;
            }
            let uv = geometry.triangles[t as usize].map(|i| geometry.uvs[i as usize] * scale);
            let area = (uv[1] - uv[0]).perp_dot(uv[2] - uv[0]);
            if area.is_nan() || area.abs() < 1e-12 {
                continue;
            }
            let (min, max) = (uv[0].min(uv[1]).min(uv[2]), uv[0].max(uv[1]).max(uv[2]));
            for offset in placements(min, max, scale, atlas.wrap) {
                let y_min = min.y + offset.y - 1.0;
                let y_max = max.y + offset.y + 1.0;
                if y_max < 0.0 || y_min >= scale {
                    continue;
                }
                let first = ((y_min.max(0.0) as u32) / BAND_ROWS) as usize;
                let last = ((y_max.clamp(0.0, scale - 1.0) as u32) / BAND_ROWS) as usize;
                for band in binned.iter_mut().take(last.min(bands - 1) + 1).skip(first) {
                    band.push((t, offset));
                }
            }
        }

        let width = resolution as usize;
        // Each band's rows of the index are its own, so the bands fill them in parallel
        // (with NO_TEXEL first: a zeroed block is handed out without being touched).
        let mut index: Vec<u32> = vec![0; width * width];
        let mut index_rows: Vec<&mut [u32]> = index
            .chunks_mut(BAND_ROWS as usize * width.max(1))
            .collect();
        let mut texels: Vec<Texel> = Vec::new();
        let mut overlapping_texels = 0;
        let batch = rayon::current_num_threads().max(1) * 4;
        for (batch_index, batch_bands) in binned.chunks(batch).enumerate() {
            let first_band = batch_index * batch;
            let results: Vec<(Vec<Texel>, usize)> = batch_bands
                .par_iter()
                .enumerate()
                .map(|(i, triangles)| {
                    rasterize_band(geometry, resolution, (first_band + i) as u32, triangles)
                })
                .collect();
            let added: usize = results.iter().map(|(band, _)| band.len()).sum();
            assert!(
                texels.len() + added < NO_TEXEL as usize,
                "more texels than the u32 index can address"
            );
            overlapping_texels += results.iter().map(|(_, overlaps)| overlaps).sum::<usize>();
            // The bands' texels follow one another in band order, as one `extend` after
            // another would put them; copied on one thread, they were half of rasterising
            // an 8192² atlas (2.7 of 5.6 s, most of it faulting in the list's fresh pages).
            let first = texels.len();
            texels.reserve(added);
            let mut slots = &mut texels.spare_capacity_mut()[..added];
            let mut jobs = Vec::with_capacity(results.len());
            let mut start = first;
            let bands = results.iter().zip(&mut index_rows[first_band..]);
            for (band, ((band_texels, _), rows)) in (first_band..).zip(bands) {
                let (slot, rest) = slots.split_at_mut(band_texels.len());
                slots = rest;
                jobs.push((band, band_texels, slot, &mut **rows, start));
                start += band_texels.len();
            }
            jobs.into_par_iter().with_max_len(1).for_each(
                |(band, band_texels, slot, rows, start)| {
                    rows.fill(NO_TEXEL);
                    // A band's texels lie in its own rows, whose index starts here.
                    let origin = band * BAND_ROWS as usize * width;
                    for (i, (t, slot)) in band_texels.iter().zip(slot).enumerate() {
                        slot.write(*t);
                        rows[t.y as usize * width + t.x as usize - origin] = (start + i) as u32;
                    }
                },
            );
            // SAFETY: the loop above wrote every one of the `added` slots after the first
            // `first` texels: the bands' slots split those `added` slots without a gap,
            // one slot per texel of the band.
            unsafe { texels.set_len(first + added) };
        }
        texels.shrink_to_fit();
        let (copies, copy_of) = instance_copies(geometry, &texels, &atlas.instances);
        TexelGeometry {
            resolution,
            texels,
            index,
            overlapping_texels,
            copies,
            copy_of,
        }
    }

    /// Every texel's surface point: the texels, then their copies on other instances.
    pub fn all_points(&self) -> std::borrow::Cow<'_, [Texel]> {
        if self.copies.is_empty() {
            std::borrow::Cow::Borrowed(&self.texels)
        } else {
            let mut all = Vec::with_capacity(self.texels.len() + self.copies.len());
            all.extend_from_slice(&self.texels);
            all.extend_from_slice(&self.copies);
            std::borrow::Cow::Owned(all)
        }
    }

    /// The texels of atlas rows `top..bottom`: a run, since texels are in row-major order.
    pub fn rows(&self, top: u32, bottom: u32) -> std::ops::Range<usize> {
        let start = self.texels.partition_point(|t| u32::from(t.y) < top);
        let end = start + self.texels[start..].partition_point(|t| u32::from(t.y) < bottom);
        start..end
    }

    /// The texels of band `band` of `rows` atlas rows, each with its index and its offset
    /// in that band's slice of a row-major atlas: what a band of an output atlas, filled
    /// in parallel with the others, needs of its texels.
    pub fn band(&self, band: usize, rows: usize) -> impl Iterator<Item = (usize, &Texel, usize)> {
        let top = (band * rows) as u32;
        let range = self.rows(top, top + rows as u32);
        let width = self.resolution as usize;
        range
            .clone()
            .zip(&self.texels[range])
            .map(move |(i, t)| (i, t, (u32::from(t.y) - top) as usize * width + t.x as usize))
    }

    /// The texel at an atlas position, if any.
    pub fn at(&self, x: u32, y: u32) -> Option<&Texel> {
        let i = self.index[(y * self.resolution + x) as usize];
        (i != NO_TEXEL).then(|| &self.texels[i as usize])
    }

    /// Per atlas position: whether it holds a surface texel (interior or rim).
    pub fn surface(&self) -> Vec<bool> {
        surface_mask(&self.index)
    }

    pub fn interior_count(&self) -> usize {
        self.texels.iter().filter(|t| t.interior).count()
    }
}

/// Per atlas position of a position index ([`TexelGeometry::index`]): whether it holds a
/// surface texel. From the index alone, so that the bake can make it after the texels'
/// surface points are dropped; in parallel, as every atlas-sized fill is.
pub fn surface_mask(index: &[u32]) -> Vec<bool> {
    index.par_iter().map(|&i| i != NO_TEXEL).collect()
}

/// The best claim on one texel so far.
#[derive(Clone, Copy)]
struct Claim {
    triangle: u32,
    bary: Vec2,
    /// 0 for interior texels, else the UV distance (in texels) to the triangle.
    distance: f32,
}

fn rasterize_band(
    geometry: &WorldGeometry,
    resolution: u32,
    band: u32,
    triangles: &[(u32, Vec2)],
) -> (Vec<Texel>, usize) {
    let y0 = band * BAND_ROWS;
    let y1 = (y0 + BAND_ROWS).min(resolution);
    let width = resolution as usize;
    let mut claims: Vec<Option<Claim>> = vec![None; width * (y1 - y0) as usize];
    let mut overlaps = 0;
    let scale = resolution as f32;
    for &(t, offset) in triangles {
        let tri = geometry.triangles[t as usize];
        let [a, b, c] = tri.map(|i| geometry.uvs[i as usize] * scale + offset);
        let min = a.min(b).min(c) - Vec2::ONE;
        let max = a.max(b).max(c) + Vec2::ONE;
        let x_start = floor_exact(min.x).max(0.0) as u32;
        let x_end = (ceil_exact(max.x) as i64).clamp(0, resolution as i64) as u32;
        let y_start = (floor_exact(min.y).max(0.0) as u32).max(y0);
        let y_end = (ceil_exact(max.y) as i64).clamp(0, y1 as i64) as u32;
        let inv_area = 1.0 / (b - a).perp_dot(c - a);
        // Each barycentric times its vertex's altitude is the signed distance to the
        // opposite edge's line. A texel centre farther than 1.5 texels outside any edge
        // line is farther than √2 from the triangle, so no edge claim can reach it: most
        // of a large triangle's bounding box is skipped without the nearest-point search.
        let twice_area = (b - a).perp_dot(c - a).abs();
        let altitude = [c - b, a - c, b - a].map(|e| twice_area / e.length().max(1e-30));
        let reach = 1.5;
        for y in y_start..y_end {
            for x in x_start..x_end {
                let p = Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                let b1 = (p - a).perp_dot(c - a) * inv_area;
                let b2 = (b - a).perp_dot(p - a) * inv_area;
                let b0 = 1.0 - b1 - b2;
                let slot = &mut claims[(y - y0) as usize * width + x as usize];
                // A small tolerance keeps texels on shared edges interior for one of the
                // two triangles without leaving cracks between them.
                if b0 >= -1e-6 && b1 >= -1e-6 && b2 >= -1e-6 {
                    match slot {
                        Some(existing) if existing.distance == 0.0 => {
                            let margin = 1e-3;
                            if b0 > margin && b1 > margin && b2 > margin {
                                overlaps += 1;
                            }
                        }
                        _ => {
                            *slot = Some(Claim {
                                triangle: t,
                                bary: Vec2::new(b1, b2),
                                distance: 0.0,
                            })
                        }
                    }
                } else if slot.is_none_or(|s| s.distance > 0.0)
                    && -b0 * altitude[0] < reach
                    && -b1 * altitude[1] < reach
                    && -b2 * altitude[2] < reach
                {
                    // A texel already claimed from inside a triangle is not searched:
                    // an edge claim's distance is never zero, so it could not win.
                    let (bary, nearest) = closest_point_barycentric(p, a, b, c);
                    let d = p - nearest;
                    // Bilinear taps reach one texel in x and y from the sample point.
                    if d.x.abs() < 1.0 && d.y.abs() < 1.0 {
                        let distance = d.length().max(1e-9);
                        if slot.is_none_or(|s| s.distance > distance) {
                            *slot = Some(Claim {
                                triangle: t,
                                bary,
                                distance,
                            });
                        }
                    }
                }
            }
        }
    }

    let mut texels = Vec::with_capacity(claims.iter().filter(|c| c.is_some()).count());
    for (i, claim) in claims.iter().enumerate() {
        let Some(claim) = claim else { continue };
        // Both below the resolution, so below 2¹⁶ (see `Texel::x`).
        let x = (i % width) as u16;
        let y = (y0 as usize + i / width) as u16;
        texels.push(Texel {
            x,
            y,
            triangle: claim.triangle,
            bary: claim.bary,
            position: surface_point(geometry, claim.triangle, claim.bary),
            interior: claim.distance == 0.0,
        });
    }
    (texels, overlaps)
}

/// A per-vertex attribute of triangle `t` interpolated at barycentrics `bary` (weights of
/// vertices 1 and 2).
fn interpolated(attribute: &[Vec3], geometry: &WorldGeometry, t: u32, bary: Vec2) -> Vec3 {
    let tri = geometry.triangles[t as usize];
    let w = [1.0 - bary.x - bary.y, bary.x, bary.y];
    (0..3).map(|k| attribute[tri[k] as usize] * w[k]).sum()
}

/// The surface point of triangle `t` at barycentrics `bary`.
fn surface_point(geometry: &WorldGeometry, t: u32, bary: Vec2) -> Vec3 {
    interpolated(&geometry.positions, geometry, t, bary)
}

/// The unit shading normal of triangle `t` at barycentrics `bary`: the vertex normals
/// interpolated, or the face normal where they cancel out.
fn shading_normal(geometry: &WorldGeometry, t: u32, bary: Vec2) -> Vec3 {
    interpolated(&geometry.normals, geometry, t, bary)
        .try_normalize()
        .unwrap_or(geometry.face_normals[t as usize])
}

/// The texels of every instance: for each texel on a primary part's triangle, the same
/// barycentric point on each instance's corresponding triangle.
fn instance_copies(
    geometry: &WorldGeometry,
    texels: &[Texel],
    instances: &[(u32, u32, u32)],
) -> (Vec<Texel>, Vec<u32>) {
    let mut copies = Vec::new();
    let mut copy_of = Vec::new();
    if instances.is_empty() {
        return (copies, copy_of);
    }
    for (i, texel) in texels.iter().enumerate() {
        // Instances are sorted by their primary's first triangle, and primaries' ranges are
        // disjoint, so the candidates are the group with the last first triangle <= t.
        let end = instances.partition_point(|&(first, _, _)| first <= texel.triangle);
        let Some(&(group, _, _)) = end.checked_sub(1).map(|e| &instances[e]) else {
            continue;
        };
        for &(first, instance, count) in instances[..end].iter().rev().take_while(|i| i.0 == group)
        {
            if texel.triangle >= first + count {
                continue;
            }
            let triangle = texel.triangle - first + instance;
            copies.push(Texel {
                triangle,
                position: surface_point(geometry, triangle, texel.bary),
                ..*texel
            });
            copy_of.push(i as u32);
        }
    }
    (copies, copy_of)
}

/// The point of triangle abc nearest to p, and its barycentrics (weights of b and c).
pub fn closest_point_barycentric(p: Vec2, a: Vec2, b: Vec2, c: Vec2) -> (Vec2, Vec2) {
    // Candidates: the three edges (inside points are handled by the caller).
    let mut best = (f32::INFINITY, Vec2::ZERO, Vec2::ZERO);
    for (start, end, w_start, w_end) in [
        (a, b, Vec2::ZERO, Vec2::X),
        (b, c, Vec2::X, Vec2::Y),
        (c, a, Vec2::Y, Vec2::ZERO),
    ] {
        let edge = end - start;
        let len2 = edge.length_squared();
        let s = if len2 > 0.0 {
            ((p - start).dot(edge) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let q = start + edge * s;
        let d2 = (p - q).length_squared();
        if d2 < best.0 {
            best = (d2, w_start.lerp(w_end, s), q);
        }
    }
    (best.1, best.2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Mesh;

    /// The texel geometry is the largest thing of a bake besides its sums, and the memory
    /// estimate counts it at this size ([`crate::limits::BakeSize`]).
    #[test]
    fn a_texel_is_32_bytes() {
        assert_eq!(std::mem::size_of::<Texel>(), 32);
    }

    /// Texels sit at their column and row: the last column and row of the largest atlas
    /// fit the 16-bit coordinates.
    #[test]
    fn atlas_index_is_row_major() {
        let texel = |x: u16, y: u16| Texel {
            x,
            y,
            triangle: 0,
            bary: Vec2::ZERO,
            position: Vec3::ZERO,
            interior: true,
        };
        let max = crate::scene::MAX_RESOLUTION;
        let last = (max - 1) as u16;
        assert_eq!(texel(3, 2).atlas_index(10), 23);
        assert_eq!(
            texel(last, last).atlas_index(max),
            max as usize * max as usize - 1
        );
    }

    fn quad(uv_scale: f32) -> WorldGeometry {
        let positions = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ];
        let uvs = vec![
            Vec2::new(0.25, 0.25),
            Vec2::new(0.25 + 0.5 * uv_scale, 0.25),
            Vec2::new(0.25 + 0.5 * uv_scale, 0.25 + 0.5 * uv_scale),
            Vec2::new(0.25, 0.25 + 0.5 * uv_scale),
        ];
        Mesh::single("quad", positions, vec![0, 1, 2, 0, 2, 3], Some(uvs)).world()
    }

    #[test]
    fn a_quad_covers_its_texels_exactly_once_with_a_one_texel_rim() {
        let g = TexelGeometry::rasterize(&quad(1.0), 64);
        // The quad spans texels 16..48 in both axes: 32² interior texels.
        assert_eq!(g.interior_count(), 32 * 32);
        // The rim is one texel wide on each side, corners included.
        assert_eq!(g.texels.len(), 34 * 34);
        assert_eq!(g.overlapping_texels, 0);
        let t = g.at(16, 16).unwrap();
        assert!(t.interior);
        // Texel centre (16.5, 16.5)/64 maps back to surface point ((16.5/64 - 0.25) * 2, ...).
        let expected = (16.5 / 64.0 - 0.25) * 2.0;
        assert!((t.position - Vec3::new(expected, expected, 0.0)).length() < 1e-5);
        let rim = g.at(15, 20).unwrap();
        assert!(!rim.interior);
        assert!(
            rim.position.x.abs() < 1e-6,
            "edge texels clamp onto the surface"
        );
    }

    #[test]
    fn degenerate_triangles_get_no_texels() {
        let positions = vec![Vec3::ZERO, Vec3::X, Vec3::X * 2.0];
        let uvs = vec![Vec2::ZERO, Vec2::new(0.5, 0.0), Vec2::new(0.5, 0.5)];
        let g = TexelGeometry::rasterize(
            &Mesh::single("line", positions, vec![0, 1, 2], Some(uvs)).world(),
            32,
        );
        assert!(g.texels.is_empty());
    }
}
