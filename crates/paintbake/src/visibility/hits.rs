//! A view's first-hit buffer as the sight test reads it ([`HitBuffer`]): per pixel one
//! [`PixelHit`], kept row by row from each row's first pixel that sees anything to its
//! last.
//!
//! The bake keeps the buffers of every painting from the seen-triangle pass to the
//! resampling (`bake::stream::VisibilityCache`). Stored whole, the demo's thirteen 768²
//! buffers were 61 MB of fresh memory, first touched page by page, which on this
//! project's virtual machines costs about a millisecond per megabyte. The vase fills about
//! a fifth of its views' pixels, and as row spans its twelve base views' buffers are
//! 13.5 MB instead of 57 MB. A lookup outside a span reads one shared background hit, so
//! it needs no branch.

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use super::{GBuffer, LayerFaces, View};
use crate::mesh::WorldGeometry;

/// A view's first-hit buffer ([`GBuffer`]) as the sight test reads it: per pixel one
/// [`PixelHit`], made once per view instead of once per texel tap, and stored only from
/// each row's first hit to its last (the rest of a row is background).
pub struct HitBuffer {
    pub(super) width: u32,
    pub(super) height: u32,
    /// Per row, where its span lies.
    rows: Vec<RowSpan>,
    /// A background hit (index 0, which every lookup outside a span reads), then the rows'
    /// spans one after another.
    hits: Vec<PixelHit>,
}

/// The stored pixels of one row: columns `first..first + len`, at `offset..` in
/// [`HitBuffer::hits`]. An empty row has `len` 0.
#[derive(Clone, Copy, Debug, PartialEq)]
struct RowSpan {
    first: u32,
    len: u32,
    offset: usize,
}

impl HitBuffer {
    /// The buffer made of `bands`, the row spans of consecutive bands of rows
    /// ([`RowSpans::of`]) from the top; rows that no band holds (an empty image's) are
    /// background.
    pub(super) fn from_bands(width: u32, height: u32, bands: Vec<RowSpans>) -> Self {
        let mut rows = Vec::with_capacity(height as usize);
        let stored: usize = bands.iter().map(|b| b.hits.len()).sum();
        let mut hits = Vec::with_capacity(1 + stored);
        hits.push(PixelHit::MISS);
        for band in bands {
            let base = hits.len();
            rows.extend(band.rows.into_iter().map(|r| RowSpan {
                offset: r.offset + base,
                ..r
            }));
            hits.extend(band.hits);
        }
        debug_assert!(rows.len() <= height as usize);
        let background = RowSpan {
            first: 0,
            len: 0,
            offset: 0,
        };
        rows.resize(height as usize, background);
        HitBuffer {
            width,
            height,
            rows,
            hits,
        }
    }

    /// The buffer of `dense`, `width` × `height` hits in row-major order.
    pub(super) fn from_dense(width: u32, height: u32, dense: &[PixelHit]) -> Self {
        let bands = if width == 0 {
            Vec::new()
        } else {
            dense
                .par_chunks(width as usize)
                .map(|row| RowSpans::of(row, width))
                .collect()
        };
        Self::from_bands(width, height, bands)
    }

    /// The hit of pixel (`x`, `y`), inside the buffer.
    #[inline(always)]
    pub(super) fn get(&self, x: u32, y: u32) -> PixelHit {
        let row = self.rows[y as usize];
        let column = x.wrapping_sub(row.first);
        let index = if column < row.len {
            row.offset + column as usize
        } else {
            0
        };
        self.hits[index]
    }

    /// The triangles the buffer's pixels see, one per pixel that sees any.
    pub fn seen(&self) -> impl Iterator<Item = u32> + '_ {
        self.hits
            .iter()
            .filter(|h| !h.is_miss())
            .map(|h| h.triangle())
    }

    /// Bytes on the heap.
    pub(super) fn heap_bytes(&self) -> usize {
        self.rows.len() * std::mem::size_of::<RowSpan>()
            + self.hits.len() * std::mem::size_of::<PixelHit>()
    }

    /// Every pixel's hit, row-major (for tests that compare buffers).
    #[cfg(test)]
    pub(super) fn dense(&self) -> Vec<PixelHit> {
        (0..self.height)
            .flat_map(|y| (0..self.width).map(move |x| (x, y)))
            .map(|(x, y)| self.get(x, y))
            .collect()
    }
}

/// Rows of a buffer with their spans cut out, offsets counted from the first row's.
pub(super) struct RowSpans {
    rows: Vec<RowSpan>,
    hits: Vec<PixelHit>,
}

impl RowSpans {
    /// The spans of `dense`, whole rows of `width` pixels.
    pub(super) fn of(dense: &[PixelHit], width: u32) -> Self {
        let mut spans = RowSpans {
            rows: Vec::new(),
            hits: Vec::new(),
        };
        for row in dense.chunks(width as usize) {
            let first = row.iter().position(|h| !h.is_miss());
            let last = row.iter().rposition(|h| !h.is_miss());
            let (first, len) = match (first, last) {
                (Some(first), Some(last)) => (first, last + 1 - first),
                _ => (0, 0),
            };
            spans.rows.push(RowSpan {
                first: first as u32,
                len: len as u32,
                offset: spans.hits.len(),
            });
            spans.hits.extend_from_slice(&row[first..first + len]);
        }
        spans
    }
}

/// A first-hit buffer pixel's hit: the distance along its ray, the triangle it sees and
/// whether that face can hold this view's colour (front-facing along the pixel's ray, and
/// paintable at this layer), in one 8-byte record so that a tap reads one array: the
/// taps' cache misses were the hot spot of the sight test. The world point the halo test
/// compares is the pixel's ray at that distance (`visibility::halo`), with the very
/// expressions of the buffer's own pass, so the test's results are unchanged.
#[derive(Clone, Copy, Debug)]
pub(super) struct PixelHit {
    /// Distance along the pixel's ray ([`GBuffer::t`]).
    pub(super) t: f32,
    /// The triangle seen, with [`PixelHit::USABLE`] set when its face is usable;
    /// [`GBuffer::MISS`] for background. Triangle indices stay below
    /// [`crate::limits::MAX_TRIANGLES`] (2²⁴), so the top bit is free.
    pub(super) tag: u32,
}

impl PixelHit {
    pub(super) const USABLE: u32 = 1 << 31;

    /// A background pixel.
    pub(super) const MISS: PixelHit = PixelHit {
        t: f32::INFINITY,
        tag: GBuffer::MISS,
    };

    #[inline]
    pub(super) fn is_miss(self) -> bool {
        self.tag == GBuffer::MISS
    }

    /// The triangle seen (not to be asked of a miss).
    #[inline]
    pub(super) fn triangle(self) -> u32 {
        self.tag & !Self::USABLE
    }

    #[inline]
    pub(super) fn usable(self) -> bool {
        self.tag & Self::USABLE != 0
    }

    /// The hit of a pixel whose ray, of unit `direction`, first meets `triangle` at
    /// distance `t`: usable where the face is front-facing along the ray and paintable at
    /// this layer (`faces`). The one rule for the rasterised and the ray-cast buffers.
    // `!(a >= 0)` rather than `a < 0`: a NaN normal must count as facing away, as it did.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    #[inline]
    pub(super) fn tagged(
        triangle: u32,
        t: f32,
        direction: Vec3,
        geometry: &WorldGeometry,
        faces: &LayerFaces,
    ) -> Self {
        let facing = geometry.face_normals[triangle as usize].dot(direction);
        let usable = !(facing >= 0.0) && faces.paintable(triangle);
        PixelHit {
            t,
            tag: triangle | if usable { Self::USABLE } else { 0 },
        }
    }
}

/// The image coordinates of pixel (`px`, `py`)'s centre in a `width` × `height` buffer:
/// one expression for the buffer's pass and the halo test's points, so that both make
/// the very same rays.
#[inline]
pub(super) fn pixel_centre(px: u32, py: u32, width: u32, height: u32) -> Vec2 {
    Vec2::new(
        (px as f32 + 0.5) / width as f32,
        (py as f32 + 0.5) / height as f32,
    )
}

/// The [`PixelHit`] of every pixel of `g` (background pixels get a miss): how the
/// ray-cast reference's buffer is tagged. The depth pre-pass makes the same hits in its
/// own pass over the pixels ([`HitBuffer::rasterize`]), which a test holds to this.
pub(super) fn pixel_hits(
    g: &GBuffer,
    view: &View,
    geometry: &WorldGeometry,
    state: &LayerFaces,
) -> Vec<PixelHit> {
    const _: () = assert!(crate::limits::MAX_TRIANGLES <= PixelHit::USABLE as u64);
    let mut hits = vec![PixelHit::MISS; g.triangle.len()];
    if g.width == 0 {
        return hits;
    }
    // Row by row, so that a pixel's coordinates are counted rather than divided out of
    // its index (two integer divisions were most of this loop's time).
    let width = g.width as usize;
    hits.par_chunks_mut(width)
        .zip(g.triangle.par_chunks(width).zip(g.t.par_chunks(width)))
        .enumerate()
        .for_each(|(py, (row, (triangles, distances)))| {
            for (px, (out, (&hit, &t))) in row
                .iter_mut()
                .zip(triangles.iter().zip(distances))
                .enumerate()
            {
                if hit == GBuffer::MISS {
                    continue;
                }
                let pixel_uv = pixel_centre(px as u32, py as u32, g.width, g.height);
                let (_, direction) = view.camera.ray(pixel_uv);
                *out = PixelHit::tagged(hit, t, direction, geometry, state);
            }
        });
    hits
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Row spans give back every pixel: hits at a row's ends and in its middle, background
    /// inside a span, rows that see nothing, and an image without columns.
    #[test]
    fn row_spans_give_back_every_pixel() {
        let hit = |tag: u32| PixelHit { t: tag as f32, tag };
        let miss = PixelHit::MISS;
        let dense = [
            [miss, hit(1), miss, hit(2), miss],
            [miss, miss, miss, miss, miss],
            [hit(3), miss, miss, miss, hit(4)],
            [miss, miss, hit(5), miss, miss],
        ]
        .concat();
        let buffer = HitBuffer::from_dense(5, 4, &dense);
        let bits = |h: &PixelHit| (h.t.to_bits(), h.tag);
        let back: Vec<_> = buffer.dense().iter().map(bits).collect();
        assert_eq!(back, dense.iter().map(bits).collect::<Vec<_>>());
        // The spans hold 3 + 0 + 5 + 1 pixels, after the shared background hit.
        assert_eq!(buffer.heap_bytes(), 4 * 16 + (1 + 9) * 8);
        assert_eq!(buffer.seen().collect::<Vec<_>>(), [1, 2, 3, 4, 5]);

        let empty = HitBuffer::from_dense(0, 3, &[]);
        assert_eq!(empty.rows.len(), 3);
        assert!(empty.dense().is_empty());
    }
}
