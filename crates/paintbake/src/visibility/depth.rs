//! The depth pre-pass: a painting's first-hit buffer ([`GBuffer`]) by rasterising the mesh
//! instead of casting one ray per pixel.
//!
//! The paper finds visible faces with a scan-line id buffer (section 4.2); this is that
//! buffer, kept exact where it matters: coverage is decided at pixel centres by
//! watertight edge functions ([`Edge`]: a centre on a shared edge belongs to exactly one
//! of its two triangles), and each covered pixel's depth is the exact intersection of the
//! pixel's own ray with the triangle's plane, so the buffer holds the same triangle and
//! distance a ray cast through the pixel centre finds (up to which of two faces wins
//! exactly on a shared edge, where both are the same surface). With it, the bake tests
//! most texels against the buffer alone and casts rays only near depth discontinuities
//! (see [`super::VisibilityMethod::DepthPrepass`]).
//!
//! For a perspective camera, a point on a plane with normal n through v0 seen along the
//! unnormalised ray r = forward + x·right + y·up (x, y the image-plane coordinates at unit
//! depth) lies at depth z = n·(v0 − eye) / n·r, so 1/z is affine in (x, y): one multiply-add
//! pair per pixel. For an orthographic camera the depth itself is affine.

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use super::edges::{Edge, covered_run};
use super::hits::RowSpans;
use super::{GBuffer, HitBuffer, LayerFaces, PixelHit, pixel_centre};
use crate::camera::{Camera, Projection};
use crate::imaging::{ceil_exact, floor_exact};
use crate::mesh::WorldGeometry;

/// Rows per band of the image that one worker rasterises; bands are the unit of
/// parallel work, each with its own slice of the buffer, so no pixel is shared.
const BAND_ROWS: u32 = 16;

/// The bounding-box width (pixels between its first and last column) from which an
/// outline's rows are scanned as runs ([`covered_run`]) instead of centre by centre.
const RUN_MIN_WIDTH: u32 = 8;

/// The most centres on a row of a narrow outline's box (one less than `RUN_MIN_WIDTH`
/// between its first and last column), the lanes of its test.
const NARROW: usize = RUN_MIN_WIDTH as usize;

/// Projected triangles per chunk whose joint bounds [`PlaneTriangles::place`] tests before
/// it places the chunk's triangles one by one.
const CHUNK_TRIANGLES: usize = 32;

/// A triangle projected onto the image plane: its outline clipped by the near plane, as
/// fractions of the image's width and height ([`Frame::unit_of_plane`]), and the affine
/// depth function of its plane in image-plane coordinates. Neither depends on the image's
/// size.
#[derive(Clone, Copy)]
struct PlaneTriangle {
    triangle: u32,
    corners: [Vec2; 4],
    count: usize,
    a: f32,
    b: f32,
    c: f32,
}

/// A camera's view of a mesh's triangles on its image plane, made once and rasterised at
/// any image size: a painting's mip levels are one camera at ever smaller sizes, and
/// projecting the mesh for each of them again was most of a small level's first-hit
/// buffer (issue 14). Rasterising from it gives the buffer [`GBuffer::rasterize`] gives,
/// to the bit, because that is how `rasterize` works too.
pub(super) struct PlaneTriangles {
    camera: Camera,
    /// The triangles that project to an outline (not degenerate, not ignored, not clipped
    /// away, not seen edge-on), in index order.
    triangles: Vec<PlaneTriangle>,
    /// Per [`CHUNK_TRIANGLES`] consecutive triangles, the bounds of their outlines
    /// ([`ChunkBounds`]).
    chunks: Vec<ChunkBounds>,
}

/// The bounds of a chunk's outlines as fractions of the image, lower and upper corner.
/// Scaling by a grid's size is monotone, so on any grid they hold the bounds that
/// [`Frame::place`] finds for each triangle of the chunk: a chunk whose bounds hold no
/// pixel centre has no triangle that covers one. On a small mip level that is most
/// chunks, and placing every triangle one by one was most of the level's first-hit
/// buffer (issue 14).
#[derive(Clone, Copy)]
struct ChunkBounds {
    lo: Vec2,
    hi: Vec2,
}

impl ChunkBounds {
    fn of(triangles: &[PlaneTriangle]) -> Self {
        let (mut lo, mut hi) = (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY));
        for corner in triangles.iter().flat_map(|p| &p.corners[..p.count]) {
            // `min` and `max` pass over NaN as `Frame::place`'s own bounds do.
            lo = lo.min(*corner);
            hi = hi.max(*corner);
        }
        ChunkBounds { lo, hi }
    }
}

impl PlaneTriangles {
    /// Projects the triangles of `geometry` that are neither degenerate nor `ignore`d.
    pub(super) fn project(
        geometry: &WorldGeometry,
        camera: &Camera,
        ignore: Option<&[bool]>,
    ) -> Self {
        // Projection reads only the camera's part of the frame, never its pixel grid.
        let frame = Frame::of(camera, 1, 1);
        // Each vertex in camera space once, rather than once per triangle that has it.
        let camera_space: Vec<Vec3> = geometry
            .positions
            .par_iter()
            .map(|&p| frame.to_camera(p))
            .collect();
        let triangles = (0..geometry.triangles.len())
            .into_par_iter()
            .filter(|&t| geometry.face_normals[t] != Vec3::ZERO && !ignore.is_some_and(|ig| ig[t]))
            .filter_map(|t| frame.project(&camera_space, geometry.triangles[t], t as u32))
            .collect::<Vec<_>>();
        let chunks = triangles
            .chunks(CHUNK_TRIANGLES)
            .map(ChunkBounds::of)
            .collect();
        PlaneTriangles {
            camera: *camera,
            triangles,
            chunks,
        }
    }

    /// Bytes on the heap.
    pub(super) fn heap_bytes(&self) -> usize {
        self.triangles.len() * std::mem::size_of::<PlaneTriangle>()
            + self.chunks.len() * std::mem::size_of::<ChunkBounds>()
    }
}

/// The image-plane coordinates of a frame's pixel centres, by column and by row: the
/// plane coordinate of a centre depends on its column alone (x) or its row alone (y), so
/// the scan and the distance conversion read them instead of dividing per pixel.
struct PixelCentres {
    x: Vec<f32>,
    y: Vec<f32>,
}

impl PixelCentres {
    fn of(frame: &Frame) -> Self {
        PixelCentres {
            x: (0..frame.width)
                .map(|x| frame.plane_of_pixel(x as f32 + 0.5, 0.0).x)
                .collect(),
            y: (0..frame.height)
                .map(|y| frame.plane_of_pixel(0.0, y as f32 + 0.5).y)
                .collect(),
        }
    }
}

/// A triangle ready for scan conversion: its (clipped) outline in pixel coordinates and
/// the affine depth function of its plane.
struct Prepared {
    triangle: u32,
    /// Up to four pixel-space corners (a triangle clipped by the near plane is a quad).
    corners: [Vec2; 4],
    count: usize,
    /// Pixel bounding box, inclusive, clamped to the image.
    min: (u32, u32),
    max: (u32, u32),
    /// Depth at image-plane point (x, y): perspective: 1/z = a + b·x + c·y;
    /// orthographic: z = a + b·x + c·y.
    a: f32,
    b: f32,
    c: f32,
}

impl GBuffer {
    /// The first-hit buffer of `camera` by rasterisation, ignoring `ignore`d and
    /// degenerate triangles: per pixel centre the nearest triangle in front of the camera
    /// and the distance along that pixel's ray (as [`GBuffer::render`] finds by ray casts).
    pub fn rasterize(
        geometry: &WorldGeometry,
        camera: &Camera,
        width: u32,
        height: u32,
        ignore: Option<&[bool]>,
    ) -> Self {
        Self::rasterize_projected(
            &PlaneTriangles::project(geometry, camera, ignore),
            width,
            height,
        )
    }

    /// [`GBuffer::rasterize`] of triangles already projected, at a size of their camera's
    /// image.
    pub(super) fn rasterize_projected(plane: &PlaneTriangles, width: u32, height: u32) -> Self {
        let Some(placed) = plane.place(width, height) else {
            return GBuffer {
                width,
                height,
                triangle: Vec::new(),
                t: Vec::new(),
            };
        };
        let size = width as usize * height as usize;
        let (mut triangle, mut t) = (vec![Self::MISS; size], vec![f32::INFINITY; size]);
        let (frame, centres) = (&placed.frame, &placed.centres);
        let band_pixels = (BAND_ROWS * width) as usize;
        // Band by band in a buffer of the band's own, split into the two arrays with each
        // depth along the axis turned into the distance along its pixel's unit ray.
        triangle
            .par_chunks_mut(band_pixels)
            .zip(t.par_chunks_mut(band_pixels))
            .enumerate()
            .for_each(|(band, (triangles, distances))| {
                let hits = placed.scan_band(band);
                let rows = hits
                    .chunks(width as usize)
                    .zip(&centres.y[band * BAND_ROWS as usize..]);
                for ((row, &qy), (tris, ts)) in rows.zip(
                    triangles
                        .chunks_mut(width as usize)
                        .zip(distances.chunks_mut(width as usize)),
                ) {
                    for (((hit, &qx), tri), t) in row.iter().zip(&centres.x).zip(tris).zip(ts) {
                        *tri = hit.tag;
                        *t = frame.distance(hit.t, Vec2::new(qx, qy));
                    }
                }
            });
        GBuffer {
            width,
            height,
            triangle,
            t,
        }
    }
}

/// Pixels whose directions are computed together when the buffer's hits are finished:
/// eight, the width of an AVX2 register, so that the square roots and divisions of a run
/// of pixels are a few vector instructions instead of a pair per pixel.
const DIRECTION_LANES: usize = 8;

impl HitBuffer {
    /// The first-hit buffer of `plane`'s camera at `width` × `height` by rasterisation,
    /// each hit tagged usable where its face is front-facing along the pixel's ray and
    /// paintable at this layer (`faces`). The same hits as [`GBuffer::rasterize`] followed
    /// by the tagging of `super::pixel_hits`, to the bit, in one pass over the pixels
    /// instead of three: the distance along each ray and the ray's direction are made
    /// while the pixel is in cache, and the directions of [`DIRECTION_LANES`] pixels at a
    /// time ([`Camera::ray_lanes`], whose lanes are each [`Camera::ray`]). Each band of
    /// rows is made in a buffer of its own and kept as its rows' spans.
    pub(super) fn rasterize(
        plane: &PlaneTriangles,
        width: u32,
        height: u32,
        geometry: &WorldGeometry,
        faces: &LayerFaces,
    ) -> Self {
        let Some(placed) = plane.place(width, height) else {
            return HitBuffer::from_bands(width, height, Vec::new());
        };
        let camera = &plane.camera;
        // Band by band, each in a buffer of its own that is cut to its rows' spans as
        // soon as it is done: the whole image is never held densely.
        let bands = (0..height.div_ceil(BAND_ROWS) as usize)
            .into_par_iter()
            .map(|band| {
                let mut hits = placed.scan_band(band);
                let y0 = band as u32 * BAND_ROWS;
                for (row, py) in hits.chunks_mut(width as usize).zip(y0..) {
                    placed.finish_row(row, py, camera, geometry, faces);
                }
                RowSpans::of(&hits, width)
            })
            .collect();
        HitBuffer::from_bands(width, height, bands)
    }
}

/// Whether the scan may run its AVX2 build ([`Placed::scan_band`]): a CPU with AVX2 and
/// FMA (the standard library caches the answer).
#[cfg(target_arch = "x86_64")]
fn wide_scan() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

/// A camera's triangles placed on one pixel grid and sorted into bands of rows, ready to
/// be scanned band by band.
struct Placed {
    frame: Frame,
    centres: PixelCentres,
    prepared: Vec<Prepared>,
    /// Per band of [`BAND_ROWS`] rows, the triangles (indices into `prepared`) reaching it.
    per_band: Vec<Vec<u32>>,
}

impl Placed {
    /// Turns the scanned row `py` into the bake's hits: each depth along the axis into
    /// the distance along its pixel's unit ray, and each hit tagged
    /// ([`PixelHit::tagged`]) with its ray's direction, [`DIRECTION_LANES`] pixels at a
    /// time; runs that see nothing are skipped.
    fn finish_row(
        &self,
        row: &mut [PixelHit],
        py: u32,
        camera: &Camera,
        geometry: &WorldGeometry,
        faces: &LayerFaces,
    ) {
        let (width, height) = (self.frame.width, self.frame.height);
        let qy = self.centres.y[py as usize];
        let lanes = row
            .chunks_mut(DIRECTION_LANES)
            .zip(self.centres.x.chunks(DIRECTION_LANES));
        for ((run, xs), first) in lanes.zip((0..).step_by(DIRECTION_LANES)) {
            if run.iter().all(|h| h.is_miss()) {
                continue;
            }
            let (mut u, mut v) = ([0.0; DIRECTION_LANES], [0.0; DIRECTION_LANES]);
            for (i, (u, v)) in u.iter_mut().zip(&mut v).enumerate() {
                let centre = pixel_centre(first + i as u32, py, width, height);
                (*u, *v) = (centre.x, centre.y);
            }
            let (_, directions) = camera.ray_lanes(&u, &v);
            for (i, (hit, &qx)) in run.iter_mut().zip(xs).enumerate() {
                if hit.is_miss() {
                    continue;
                }
                let t = self.frame.distance(hit.t, Vec2::new(qx, qy));
                *hit = PixelHit::tagged(hit.tag, t, directions.get(i), geometry, faces);
            }
        }
    }

    /// Scan-converts band `band`'s triangles into a buffer of the band's rows: per pixel
    /// the nearest triangle and its depth along the view axis (`PixelHit::t`, not yet
    /// the distance along the ray), misses elsewhere.
    fn scan_band(&self, band: usize) -> Vec<PixelHit> {
        #[cfg(target_arch = "x86_64")]
        if wide_scan() {
            // SAFETY: `wide_scan` holds only where the CPU has AVX2 and FMA, every feature
            // `scan_band_avx2` is compiled for.
            return unsafe { self.scan_band_avx2(band) };
        }
        self.scan_band_portable(band)
    }

    /// [`Placed::scan_band`] compiled for AVX2 and FMA: the narrow outlines' eight lanes
    /// in one register, and VEX-encoded code. The same operations in the same order
    /// (Rust never fuses a multiply and an add), so the same buffer to the bit, which the
    /// test `the_avx2_scan_is_the_portable_scan_to_the_bit` checks. One thread, `cargo
    /// bench --bench kernels -- first_hit_buffer`: 10k triangles at 256² 2.72 → 2.24 ms,
    /// the low-poly vase at 1024² 4.10 → 3.47 ms.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn scan_band_avx2(&self, band: usize) -> Vec<PixelHit> {
        self.scan_band_portable(band)
    }

    #[inline(always)]
    fn scan_band_portable(&self, band: usize) -> Vec<PixelHit> {
        let y0 = band as u32 * BAND_ROWS;
        let y1 = (y0 + BAND_ROWS).min(self.frame.height) - 1;
        let mut hits = vec![PixelHit::MISS; ((y1 + 1 - y0) * self.frame.width) as usize];
        for &i in &self.per_band[band] {
            let triangle = &self.prepared[i as usize];
            self.frame.scan(triangle, y0, y1, &self.centres, &mut hits);
        }
        hits
    }
}

impl PlaneTriangles {
    /// Places the triangles on a `width` × `height` pixel grid, in bands; `None` for an
    /// empty image.
    fn place(&self, width: u32, height: u32) -> Option<Placed> {
        if width == 0 || height == 0 {
            return None;
        }
        let frame = Frame::of(&self.camera, width, height);
        // Chunk by chunk in index order, so the triangles keep the order the depth test's
        // ties are broken in.
        let prepared: Vec<Prepared> = self
            .triangles
            .par_chunks(CHUNK_TRIANGLES)
            .zip(&self.chunks)
            .flat_map_iter(|(triangles, bounds)| {
                let (lo, hi) = (
                    frame.pixel_of_unit(bounds.lo),
                    frame.pixel_of_unit(bounds.hi),
                );
                let any = frame.grid_box(lo, hi).is_some();
                let triangles = if any { triangles } else { &[] };
                triangles.iter().filter_map(|p| frame.place(p))
            })
            .collect();
        let bands = height.div_ceil(BAND_ROWS) as usize;
        let mut per_band: Vec<Vec<u32>> = vec![Vec::new(); bands];
        for (i, p) in prepared.iter().enumerate() {
            let bands = (p.min.1 / BAND_ROWS) as usize..=(p.max.1 / BAND_ROWS) as usize;
            for members in &mut per_band[bands] {
                members.push(i as u32);
            }
        }
        let centres = PixelCentres::of(&frame);
        Some(Placed {
            frame,
            centres,
            prepared,
            per_band,
        })
    }
}

impl Prepared {
    /// The outline's four coverage tests, `None` for an outline without area (which
    /// covers no centre). A triangle's outline is padded with an edge that covers
    /// everything, so every pixel takes the same four tests, without a branch per edge.
    #[inline(always)]
    fn edges(&self) -> Option<[Edge; 4]> {
        // Orientation of the outline in pixel space, so "inside" is the same side of
        // every edge whichever way the triangle winds.
        let corners = &self.corners[..self.count];
        let area: f32 = (0..self.count)
            .map(|i| corners[i].perp_dot(corners[(i + 1) % self.count]))
            .sum();
        if area == 0.0 {
            return None;
        }
        let mut edges = [Edge::EVERYWHERE; 4];
        for (i, edge) in edges.iter_mut().enumerate().take(self.count) {
            *edge = Edge::new(corners[i], corners[(i + 1) % self.count], area.signum());
        }
        Some(edges)
    }
}

/// The camera's frame and the pixel grid, for projecting and scanning.
struct Frame {
    eye: Vec3,
    right: Vec3,
    up: Vec3,
    forward: Vec3,
    perspective: bool,
    /// Half the image extent (at unit depth for perspective).
    half: Vec2,
    width: u32,
    height: u32,
    /// Closest depth a perspective corner may have before the triangle is clipped.
    near: f32,
}

impl Frame {
    fn of(camera: &Camera, width: u32, height: u32) -> Self {
        let forward = camera.forward();
        let (right, up) = (camera.right(), camera.true_up());
        let (perspective, half_height) = match camera.projection {
            Projection::Perspective { fov_y } => (true, (fov_y * 0.5).tan()),
            Projection::Orthographic { height } => (false, height * 0.5),
        };
        // Near clipping only has to keep projections finite; a millionth of the distance
        // to the at point is far below anything a painting resolves.
        let near = (camera.at - camera.eye).length() * 1e-6;
        Frame {
            eye: camera.eye,
            right,
            up,
            forward,
            perspective,
            half: Vec2::new(half_height * camera.aspect, half_height),
            width,
            height,
            near,
        }
    }

    /// Image-plane coordinates (x right, y up, at unit depth for perspective) of a pixel
    /// position given in pixels from the top-left corner.
    fn plane_of_pixel(&self, px: f32, py: f32) -> Vec2 {
        Vec2::new(
            (px / self.width as f32 * 2.0 - 1.0) * self.half.x,
            (1.0 - py / self.height as f32 * 2.0) * self.half.y,
        )
    }

    /// Where an image-plane point lies across the image, 0 to 1 from the top-left corner:
    /// the part of its pixel position that does not depend on the image's size.
    fn unit_of_plane(&self, q: Vec2) -> Vec2 {
        Vec2::new(0.5 + 0.5 * q.x / self.half.x, 0.5 - 0.5 * q.y / self.half.y)
    }

    /// Pixel position of a point at `unit` across the image ([`Frame::unit_of_plane`]).
    fn pixel_of_unit(&self, unit: Vec2) -> Vec2 {
        Vec2::new(unit.x * self.width as f32, unit.y * self.height as f32)
    }

    /// Ray length per unit of depth through the image-plane point `q` (a pixel centre).
    fn stretch(&self, q: Vec2) -> f32 {
        if self.perspective {
            (1.0 + q.length_squared()).sqrt()
        } else {
            1.0
        }
    }

    /// The distance along the unit ray through pixel centre `q` of a hit at `depth` along
    /// the view axis (infinite for a miss).
    #[inline]
    fn distance(&self, depth: f32, q: Vec2) -> f32 {
        if depth.is_finite() {
            depth * self.stretch(q)
        } else {
            f32::INFINITY
        }
    }

    /// Camera-space (x right, y up, z forward) position of a world point.
    fn to_camera(&self, p: Vec3) -> Vec3 {
        let d = p - self.eye;
        Vec3::new(d.dot(self.right), d.dot(self.up), d.dot(self.forward))
    }

    /// Triangle `t` (corners `tri`, whose camera-space positions `camera_space` holds)
    /// as its outline on the image plane and its depth plane; `None` when it is clipped
    /// away or seen edge-on. Reads nothing of the frame's pixel grid.
    fn project(&self, camera_space: &[Vec3], tri: [u32; 3], t: u32) -> Option<PlaneTriangle> {
        let cam = tri.map(|i| camera_space[i as usize]);
        // Clip against z ≥ near (perspective) or z ≥ 0 (orthographic: rays start on the
        // eye plane and go forward).
        let near = if self.perspective { self.near } else { 0.0 };
        let mut clipped = [Vec3::ZERO; 4];
        let mut count = 0;
        for i in 0..3 {
            let (a, b) = (cam[i], cam[(i + 1) % 3]);
            if a.z >= near {
                clipped[count] = a;
                count += 1;
            }
            if (a.z >= near) != (b.z >= near) {
                let s = (near - a.z) / (b.z - a.z);
                clipped[count] = a + (b - a) * s;
                count += 1;
            }
        }
        if count < 3 {
            return None;
        }
        let mut corners = [Vec2::ZERO; 4];
        for (corner, c) in corners.iter_mut().zip(&clipped[..count]) {
            let q = if self.perspective {
                Vec2::new(c.x / c.z, c.y / c.z)
            } else {
                Vec2::new(c.x, c.y)
            };
            *corner = self.unit_of_plane(q);
        }
        // The plane through the triangle, in camera space.
        let n = (cam[1] - cam[0]).cross(cam[2] - cam[0]);
        let (a, b, c) = if self.perspective {
            // 1/z = n·r / n·v0 with r = (x, y, 1).
            let d = n.dot(cam[0]);
            if d.abs() <= f32::MIN_POSITIVE {
                // The plane passes through the eye: seen edge-on, it covers no pixel.
                return None;
            }
            (n.z / d, n.x / d, n.y / d)
        } else {
            // z = (n·v0 − n.x·x − n.y·y) / n.z.
            if n.z.abs() <= f32::MIN_POSITIVE {
                return None;
            }
            (n.dot(cam[0]) / n.z, -n.x / n.z, -n.y / n.z)
        };
        Some(PlaneTriangle {
            triangle: t,
            corners,
            count,
            a,
            b,
            c,
        })
    }

    /// A projected triangle on this frame's pixel grid; `None` when it covers no pixel
    /// centre's bounding box.
    fn place(&self, p: &PlaneTriangle) -> Option<Prepared> {
        let mut corners = [Vec2::ZERO; 4];
        for (corner, unit) in corners.iter_mut().zip(&p.corners[..p.count]) {
            *corner = self.pixel_of_unit(*unit);
        }
        let (mut lo, mut hi) = (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY));
        for c in &corners[..p.count] {
            lo = lo.min(*c);
            hi = hi.max(*c);
        }
        if !(lo.is_finite() && hi.is_finite()) {
            return None;
        }
        let (x0, y0, x1, y1) = self.grid_box(lo, hi)?;
        Some(Prepared {
            triangle: p.triangle,
            corners,
            count: p.count,
            min: (x0 as u32, y0 as u32),
            max: (x1 as u32, y1 as u32),
            a: p.a,
            b: p.b,
            c: p.c,
        })
    }

    /// The first and last pixel column and row whose centres (at i + 0.5) lie inside the
    /// pixel-space box `lo`..`hi` and the image, or `None` where no centre does.
    #[inline]
    fn grid_box(&self, lo: Vec2, hi: Vec2) -> Option<(f32, f32, f32, f32)> {
        let first = |v: f32| ceil_exact(v - 0.5).max(0.0);
        let last = |v: f32, n: u32| floor_exact(v - 0.5).min(n as f32 - 1.0);
        let (x0, y0) = (first(lo.x), first(lo.y));
        let (x1, y1) = (last(hi.x, self.width), last(hi.y, self.height));
        (!(x0 > x1 || y0 > y1)).then_some((x0, y0, x1, y1))
    }

    /// Writes the pixels of rows y0..=y1 that `p` covers and is nearest at.
    #[inline(always)]
    fn scan(&self, p: &Prepared, y0: u32, y1: u32, centres: &PixelCentres, hits: &mut [PixelHit]) {
        let (ya, yb) = (p.min.1.max(y0), p.max.1.min(y1));
        if ya > yb {
            return;
        }
        let Some(edges) = p.edges() else {
            return;
        };
        // Narrow outlines test every centre of their box; wider ones take each row's run
        // from where the edges cross it ([`covered_run`]), a few tests per edge and row
        // but none for the box's centres outside the outline.
        if p.max.0 - p.min.0 >= RUN_MIN_WIDTH {
            for y in ya..=yb {
                let row = &mut hits[((y - y0) * self.width) as usize..];
                let qy = centres.y[y as usize];
                let row_edges = edges.map(|e| e.along_row(y as f32 + 0.5));
                if let Some((first, last)) = covered_run(&row_edges, p.min.0, p.max.0) {
                    for x in first..=last {
                        self.depth_test(p, centres.x[x as usize], qy, &mut row[x as usize]);
                    }
                }
            }
            return;
        }
        // A narrow box's row is at most `RUN_MIN_WIDTH` centres, tested together as lanes
        // that the compiler makes vector instructions of: the same tests and the same
        // depths, centre by centre, as testing them one at a time.
        let x0 = p.min.0 as usize;
        let used = (p.max.0 - p.min.0) as usize + 1;
        let px: [f32; NARROW] = std::array::from_fn(|i| (x0 + i) as f32 + 0.5);
        let qx: [f32; NARROW] =
            std::array::from_fn(|i| centres.x.get(x0 + i).copied().unwrap_or(0.0));
        for y in ya..=yb {
            let row = &mut hits[((y - y0) * self.width) as usize + x0..];
            let qy = centres.y[y as usize];
            let mut covered = [true; NARROW];
            for edge in edges.map(|e| e.along_row(y as f32 + 0.5)) {
                for (covered, &px) in covered.iter_mut().zip(&px) {
                    *covered &= edge.covers(px);
                }
            }
            let depth: [f32; NARROW] = std::array::from_fn(|i| self.depth_at(p, qx[i], qy));
            for ((hit, &covered), &z) in row[..used].iter_mut().zip(&covered).zip(&depth) {
                if covered {
                    Self::keep_nearer(p, z, hit);
                }
            }
        }
    }

    /// Keeps `p` at the pixel whose centre is `(qx, qy)` on the image plane where it is
    /// nearer than what the pixel holds (and in front of the eye).
    #[inline(always)]
    fn depth_test(&self, p: &Prepared, qx: f32, qy: f32, hit: &mut PixelHit) {
        Self::keep_nearer(p, self.depth_at(p, qx, qy), hit);
    }

    /// The depth along the view axis of `p`'s plane at the image-plane point `(qx, qy)`,
    /// NaN where the plane lies behind the eye there (which no depth test keeps).
    #[inline(always)]
    fn depth_at(&self, p: &Prepared, qx: f32, qy: f32) -> f32 {
        let affine = p.a + p.b * qx + p.c * qy;
        if self.perspective {
            if affine <= 0.0 {
                f32::NAN
            } else {
                1.0 / affine
            }
        } else {
            affine
        }
    }

    /// Keeps `p` at `hit` where its depth `z` is nearer than what the pixel holds and in
    /// front of the eye.
    #[inline(always)]
    fn keep_nearer(p: &Prepared, z: f32, hit: &mut PixelHit) {
        if z < hit.t && z >= 0.0 {
            *hit = PixelHit {
                t: z,
                tag: p.triangle,
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::visibility::{BvhPreset, SceneBvh, View};

    /// Compares the rasterised buffer with ray casts through every pixel centre.
    fn agreement(geometry: &WorldGeometry, camera: &Camera, size: u32) -> (usize, f32) {
        let bvh = SceneBvh::build(geometry, BvhPreset::MediumBuild);
        let cast = GBuffer::render(&bvh, camera, size, size, None);
        let raster = GBuffer::rasterize(geometry, camera, size, size, None);
        let mut differ = 0;
        let mut worst_t = 0f32;
        for i in 0..cast.triangle.len() {
            if cast.triangle[i] != raster.triangle[i] {
                differ += 1;
            } else if cast.triangle[i] != GBuffer::MISS {
                worst_t = worst_t.max((cast.t[i] - raster.t[i]).abs() / cast.t[i]);
            }
        }
        (differ, worst_t)
    }

    /// A perspective and an orthographic camera looking at the unit sphere from outside.
    fn sphere_cameras() -> [Camera; 2] {
        [
            Projection::Perspective { fov_y: 0.9 },
            Projection::Orthographic { height: 2.5 },
        ]
        .map(|projection| {
            Camera::new(
                Vec3::new(0.4, 0.7, 3.0),
                Vec3::ZERO,
                Vec3::Y,
                projection,
                1.0,
            )
            .unwrap()
        })
    }

    #[test]
    fn rasterised_buffer_matches_ray_casts() {
        let sphere = crate::demo::uv_sphere(24, 1.0).world();
        for camera in sphere_cameras() {
            let projection = camera.projection;
            let (differ, worst_t) = agreement(&sphere, &camera, 128);
            // Only pixel centres exactly on a shared edge may pick the other face.
            assert!(
                differ <= 8,
                "{projection:?}: {differ} of 16384 pixels differ"
            );
            assert!(worst_t < 1e-4, "{projection:?}: relative t error {worst_t}");
        }
    }

    /// Pixels that see nothing or a face the view cannot paint while their eight
    /// neighbours all see paintable faces: a pixel centre slipping through the crack
    /// between two triangles of a closed surface (to the background, or to the inside of
    /// the wall behind).
    fn pinholes(g: &GBuffer, faces: &crate::visibility::LayerFaces) -> Vec<(u32, u32)> {
        let seen = |x: u32, y: u32| {
            let t = g.triangle[(y * g.width + x) as usize];
            t != GBuffer::MISS && faces.paintable(t)
        };
        let mut found = Vec::new();
        for y in 1..g.height - 1 {
            for x in 1..g.width - 1 {
                let ring = (y - 1..=y + 1)
                    .flat_map(|j| (x - 1..=x + 1).map(move |i| (i, j)))
                    .all(|(i, j)| (i, j) == (x, y) || seen(i, j));
                if !seen(x, y) && ring {
                    found.push((x, y));
                }
            }
        }
        found
    }

    /// The demo's truth paintings are rendered from these buffers
    /// ([`crate::render::view_hits`]). Edge functions expanded per triangle let the view
    /// along the vase's axis see through 37 pixel centres lying on shared edges, and
    /// casting rays lets two of the handle views see through one pixel each; the
    /// rasteriser's canonical edges ([`Edge`]) leave no crack.
    #[test]
    fn the_demo_views_see_no_pinholes() {
        let geometry = crate::demo::vase_mesh(96).world();
        let bvh = SceneBvh::build(&geometry, BvhPreset::MediumBuild);
        let mut cast_pinholes = 0;
        for demo in crate::demo::demo_views() {
            let view = demo.view(768);
            let faces = crate::visibility::layer_faces(&bvh, &geometry, &view);
            let ignore = Some(&faces.ignore[..]);
            let raster = GBuffer::rasterize(&geometry, &view.camera, 768, 768, ignore);
            assert_eq!(pinholes(&raster, &faces), Vec::new(), "view {}", demo.name);
            let cast = GBuffer::render(&bvh, &view.camera, 768, 768, ignore);
            cast_pinholes += pinholes(&cast, &faces).len();
        }
        // The ray casts' own cracks, so that this test keeps showing what it guards.
        assert!(
            cast_pinholes > 0,
            "pinholes() found none of the ray casts' cracks"
        );
    }

    /// The one-pass hits of `view` are the buffer's hits tagged by `pixel_hits`, to the
    /// bit; returns how many hits were usable and how many not.
    fn compare_one_pass_hits(
        geometry: &WorldGeometry,
        bvh: &SceneBvh,
        view: &View,
    ) -> (usize, usize) {
        let faces = crate::visibility::layer_faces(bvh, geometry, view);
        let plane = PlaneTriangles::project(geometry, &view.camera, Some(&faces.ignore));
        let (width, height) = (view.width, view.height);
        let one_pass = HitBuffer::rasterize(&plane, width, height, geometry, &faces);
        let buffer = GBuffer::rasterize_projected(&plane, width, height);
        let tagged = super::super::pixel_hits(&buffer, view, geometry, &faces);
        let bits = |h: &PixelHit| (h.t.to_bits(), h.tag);
        let one_pass = one_pass.dense();
        assert_eq!(one_pass.len(), tagged.len());
        for (i, (a, b)) in one_pass.iter().zip(&tagged).enumerate() {
            assert_eq!(bits(a), bits(b), "pixel {i} of {:?}", view.camera);
        }
        let usable = tagged.iter().filter(|h| h.usable()).count();
        let unusable = tagged
            .iter()
            .filter(|h| !h.is_miss() && !h.usable())
            .count();
        (usable, unusable)
    }

    /// The bake's one-pass hits ([`HitBuffer::rasterize`]) are those of the rasterised
    /// buffer tagged by `pixel_hits`: for every demo view in perspective and orthographic
    /// (layer-1 views among them, with peeled faces), at a width that is not a multiple
    /// of the direction lanes, and from inside a sphere, where every face seen faces away.
    #[test]
    fn one_pass_hits_are_the_rasterised_buffers_tagged_hits() {
        let (width, height) = (203, 157);
        let aspect = width as f32 / height as f32;
        let vase = crate::demo::vase_mesh(48).world();
        let bvh = SceneBvh::build(&vase, BvhPreset::MediumBuild);
        let mut usable = 0;
        for demo in crate::demo::demo_views() {
            let base = demo.view(8);
            let (eye, at, up) = (base.camera.eye, base.camera.at, base.camera.up);
            for projection in [
                base.camera.projection,
                Projection::Orthographic { height: 1.6 },
            ] {
                let view = View {
                    camera: Camera::new(eye, at, up, projection, aspect).unwrap(),
                    width,
                    height,
                    ..base
                };
                usable += compare_one_pass_hits(&vase, &bvh, &view).0;
            }
        }
        let sphere = crate::demo::uv_sphere(24, 1.0).world();
        let bvh = SceneBvh::build(&sphere, BvhPreset::MediumBuild);
        let inside = Camera::new(
            Vec3::new(0.0, 0.1, 0.2),
            Vec3::new(0.0, 0.0, -1.0),
            Vec3::Y,
            Projection::Perspective { fov_y: 1.6 },
            aspect,
        )
        .unwrap();
        let view = View {
            camera: inside,
            width,
            height,
            layer: 0,
            occlusion: true,
        };
        let (_, facing_away) = compare_one_pass_hits(&sphere, &bvh, &view);
        // Both tags occur, so that the comparison covers the facing test.
        assert!(
            usable > 100_000 && facing_away == (width * height) as usize,
            "{usable} {facing_away}"
        );
    }

    #[test]
    fn a_camera_inside_the_mesh_clips_at_the_near_plane() {
        let sphere = crate::demo::uv_sphere(24, 1.0).world();
        let camera = Camera::new(
            Vec3::new(0.0, 0.0, 0.2),
            Vec3::new(0.0, 0.0, -1.0),
            Vec3::Y,
            Projection::Perspective { fov_y: 1.6 },
            1.0,
        )
        .unwrap();
        let (differ, worst_t) = agreement(&sphere, &camera, 96);
        assert!(differ <= 8, "{differ} of 9216 pixels differ");
        assert!(worst_t < 1e-4, "relative t error {worst_t}");
    }

    /// The demo vase from one of its views, projected, and a perspective and an
    /// orthographic camera on a sphere (whose triangles' chunks are long thin rings).
    fn projected_meshes() -> Vec<PlaneTriangles> {
        let vase = crate::demo::vase_mesh(48).world();
        let sphere = crate::demo::uv_sphere(24, 1.0).world();
        let mut planes: Vec<PlaneTriangles> = crate::demo::demo_views()[..3]
            .iter()
            .map(|v| PlaneTriangles::project(&vase, &v.view(64).camera, None))
            .collect();
        for camera in sphere_cameras() {
            planes.push(PlaneTriangles::project(&sphere, &camera, None));
        }
        planes
    }

    /// Skipping the chunks whose bounds hold no pixel centre keeps every triangle that
    /// placing each one finds, in the same order, at every size of a mip chain and at odd
    /// sizes; and at small sizes it does skip chunks.
    #[test]
    fn chunks_skip_no_triangle_that_covers_a_centre() {
        let mut skipped = 0;
        for plane in projected_meshes() {
            for (width, height) in [
                (1, 1),
                (2, 2),
                (3, 5),
                (12, 12),
                (48, 48),
                (97, 61),
                (384, 384),
            ] {
                let placed = plane.place(width, height).expect("a grid");
                let one_by_one: Vec<u32> = plane
                    .triangles
                    .iter()
                    .filter_map(|p| placed.frame.place(p))
                    .map(|p| p.triangle)
                    .collect();
                let kept: Vec<u32> = placed.prepared.iter().map(|p| p.triangle).collect();
                assert_eq!(kept, one_by_one, "at {width}x{height}");
                skipped += plane
                    .chunks
                    .iter()
                    .filter(|c| {
                        let frame = &placed.frame;
                        frame
                            .grid_box(frame.pixel_of_unit(c.lo), frame.pixel_of_unit(c.hi))
                            .is_none()
                    })
                    .count();
            }
        }
        assert!(skipped > 100, "{skipped} chunks skipped");
    }

    /// The AVX2 build of the scan makes every band of every buffer the portable build
    /// makes, to the bit. On an x86-64 CPU without AVX2 and FMA the test refuses to pass
    /// instead of comparing a build with itself.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx2_scan_is_the_portable_scan_to_the_bit() {
        assert!(
            wide_scan(),
            "this CPU has no AVX2 and FMA: the AVX2 scan cannot be compared here"
        );
        let bits = |h: &[PixelHit]| h.iter().map(|h| (h.tag, h.t.to_bits())).collect::<Vec<_>>();
        let mut covered = 0;
        for plane in projected_meshes() {
            for size in [5, 64, 333] {
                let placed = plane.place(size, size).expect("a grid");
                for band in 0..placed.per_band.len() {
                    let portable = placed.scan_band_portable(band);
                    // SAFETY: the CPU has AVX2 and FMA (asserted above).
                    let wide = unsafe { placed.scan_band_avx2(band) };
                    assert_eq!(bits(&portable), bits(&wide), "band {band} at {size}");
                    covered += portable.iter().filter(|h| !h.is_miss()).count();
                }
            }
        }
        assert!(covered > 100_000, "{covered} pixels covered");
    }

    /// The scan of every placed triangle, narrow ones in lanes, writes exactly what
    /// testing each centre of its box one by one writes: same pixels, same depths.
    #[test]
    fn narrow_outlines_in_lanes_cover_what_centre_by_centre_tests_cover() {
        let mut narrow = 0;
        for plane in projected_meshes() {
            for size in [7, 64, 301] {
                let placed = plane.place(size, size).expect("a grid");
                let (frame, centres) = (&placed.frame, &placed.centres);
                for p in &placed.prepared {
                    let (y0, y1) = (p.min.1, p.max.1);
                    let rows = (y1 + 1 - y0) as usize;
                    let mut lanes = vec![PixelHit::MISS; rows * size as usize];
                    frame.scan(p, y0, y1, centres, &mut lanes);
                    // The reference: the box's centres one at a time, as the scan did
                    // before it took lanes.
                    let mut alone = vec![PixelHit::MISS; rows * size as usize];
                    let edges = p.edges().unwrap_or([Edge::EVERYWHERE; 4]);
                    for y in y0..=y1 {
                        let row = edges.map(|e| e.along_row(y as f32 + 0.5));
                        for x in p.min.0..=p.max.0 {
                            if p.edges().is_some() && row.iter().all(|e| e.covers(x as f32 + 0.5)) {
                                let i = ((y - y0) * size + x) as usize;
                                frame.depth_test(
                                    p,
                                    centres.x[x as usize],
                                    centres.y[y as usize],
                                    &mut alone[i],
                                );
                            }
                        }
                    }
                    let bits = |h: &[PixelHit]| {
                        h.iter().map(|h| (h.tag, h.t.to_bits())).collect::<Vec<_>>()
                    };
                    assert_eq!(
                        bits(&lanes),
                        bits(&alone),
                        "triangle {} at {size}",
                        p.triangle
                    );
                    narrow += (p.max.0 - p.min.0 < RUN_MIN_WIDTH) as usize;
                }
            }
        }
        assert!(narrow > 1000, "{narrow} narrow outlines");
    }
}
