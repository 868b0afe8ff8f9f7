//! A painting prepared for the tile loop, and the per-triangle texel frames.

use glam::Vec3;

use super::{BakeOptions, PaintingInput};
use crate::atlas::Texel;
use crate::mesh::WorldGeometry;
use crate::sampling::{GridTaps, ImageSampler};
use crate::visibility::{LayerFaces, SceneBvh, Sight, View, ViewProjection, ViewVisibility};

/// A painting prepared for resampling: its visibility tables and first-hit buffer, a
/// filtered reader per image, and which triangles it can paint at all.
pub(super) struct Prepared<'a> {
    /// The view's pixel grid (its largest image).
    pub(super) grid: (u32, u32),
    pub(super) visibility: ViewVisibility,
    pub(super) shades: Vec<(f32, ImageSampler<'a>)>,
    pub(super) mask: Option<ImageSampler<'a>>,
    pub(super) shininess: Option<ImageSampler<'a>>,
    pub(super) bump: Option<ImageSampler<'a>>,
    /// Per triangle: whether any of its points can pass tests 1-2 of
    /// [`crate::visibility`] (paintable, and its projection reaches the image), so that
    /// the texels of every other triangle are skipped at the cost of one byte each.
    pub(super) accept: Vec<bool>,
}

impl<'a> Prepared<'a> {
    /// Prepares `input` with its layer tables `faces` and its camera's `projection` of the
    /// mesh, building its first-hit buffer. The accepted triangles are tested here, or
    /// given (`accept`): those of a larger image of the same view do, since a smaller
    /// image's wider half-pixel margin accepts no triangle that a larger one rejects, and
    /// the table only lets texels be skipped, so accepting more changes no result. A
    /// painting's mip levels share the largest level's table instead of each testing
    /// every triangle again.
    pub(super) fn new(
        input: &'a PaintingInput<'a>,
        geometry: &WorldGeometry,
        bvh: &SceneBvh,
        options: &BakeOptions,
        faces: LayerFaces,
        projection: &ViewProjection,
        accept: Option<Vec<bool>>,
    ) -> Self {
        let visibility = ViewVisibility::with_projection(
            bvh,
            geometry,
            &input.view,
            options.visibility,
            faces,
            Some(projection),
        );
        let accept = accept.unwrap_or_else(|| {
            Self::accepted(
                &input.view,
                &visibility.faces,
                geometry,
                options,
                projection,
            )
        });
        Self::with_table(input, options, visibility, accept)
    }

    /// Prepares `input` with its visibility already made (the first-hit buffer of the
    /// pass that found the seen triangles) from its camera's `projection` of the mesh.
    pub(super) fn with_visibility(
        input: &'a PaintingInput<'a>,
        geometry: &WorldGeometry,
        options: &BakeOptions,
        visibility: ViewVisibility,
        projection: &ViewProjection,
    ) -> Self {
        let accept = Self::accepted(
            &visibility.view,
            &visibility.faces,
            geometry,
            options,
            projection,
        );
        Self::with_table(input, options, visibility, accept)
    }

    /// The triangles whose texels `view` at layer tables `faces` can see at all.
    pub(super) fn accepted(
        view: &View,
        faces: &LayerFaces,
        geometry: &WorldGeometry,
        options: &BakeOptions,
        projection: &ViewProjection,
    ) -> Vec<bool> {
        // Sub-samples lie up to half a texel off their triangle, so only single-sample
        // bakes may drop triangles that project outside the image.
        let frustum = options.samples_per_edge <= 1;
        ViewVisibility::accepted_for(view, faces, geometry, frustum, Some(projection))
    }

    /// The prepared painting of `input` with its visibility and accepted triangles.
    fn with_table(
        input: &'a PaintingInput<'a>,
        options: &BakeOptions,
        visibility: ViewVisibility,
        accept: Vec<bool>,
    ) -> Self {
        let grid = (input.view.width, input.view.height);
        let reader =
            |image: &'a crate::imaging::LinearImage| ImageSampler::new(image, grid, options.filter);
        let images = input.images;
        Prepared {
            grid,
            visibility,
            shades: images.shades.iter().map(|(d, i)| (*d, reader(i))).collect(),
            mask: images.mask.as_ref().map(reader),
            shininess: images.shininess.as_ref().map(reader),
            bump: images.bump.as_ref().map(reader),
            accept,
        }
    }

    /// The painting's mask for a texel: the user's image, or 1 - α/α_m (paper 4.4.2).
    #[inline]
    pub(super) fn mask_weight(
        &self,
        sight: &Sight,
        taps: &GridTaps,
        footprint: f32,
        max_angle: f32,
    ) -> f32 {
        match &self.mask {
            Some(mask) => mask.sample_with(sight, taps, footprint).x,
            None => (1.0 - sight.angle / max_angle).max(0.0),
        }
    }
}

/// Per triangle, the world size of one atlas texel on it (for the footprint filter), and
/// the world offsets of a step of one texel along the atlas's u and v (for sub-samples).
pub(super) struct TexelFrames {
    pub(super) size: Vec<f32>,
    pub(super) du: Vec<Vec3>,
    pub(super) dv: Vec<Vec3>,
}

impl TexelFrames {
    pub(super) fn new(geometry: &WorldGeometry, resolution: u32) -> Self {
        let texel = 1.0 / resolution.max(1) as f32;
        let n = geometry.triangles.len();
        let (mut size, mut du, mut dv) = (vec![0.0; n], vec![Vec3::ZERO; n], vec![Vec3::ZERO; n]);
        if geometry.uvs.len() != geometry.positions.len() {
            return TexelFrames { size, du, dv };
        }
        for (t, tri) in geometry.triangles.iter().enumerate() {
            let [p0, p1, p2] = tri.map(|i| geometry.positions[i as usize]);
            let [a, b, c] = tri.map(|i| geometry.uvs[i as usize]);
            let (e1, e2) = (b - a, c - a);
            let det = e1.perp_dot(e2);
            if det.abs() <= f32::MIN_POSITIVE {
                continue;
            }
            // dP/du and dP/dv from the two edges: [P1-P0 P2-P0] = J [e1 e2].
            let (q1, q2) = (p1 - p0, p2 - p0);
            let dpdu = (q1 * e2.y - q2 * e1.y) / det;
            let dpdv = (q2 * e1.x - q1 * e2.x) / det;
            du[t] = dpdu * texel;
            dv[t] = dpdv * texel;
            let world_area = q1.cross(q2).length();
            size[t] = (world_area / det.abs()).sqrt() * texel;
        }
        TexelFrames { size, du, dv }
    }

    /// The sample points of `texels` for `edge`² samples per texel, sample-major within
    /// each texel: the centre for one sample, a regular grid inside the texel otherwise.
    pub(super) fn samples<'t>(
        &self,
        texels: &'t [Texel],
        edge: u32,
    ) -> std::borrow::Cow<'t, [Texel]> {
        if edge <= 1 {
            return std::borrow::Cow::Borrowed(texels);
        }
        let mut out = Vec::with_capacity(texels.len() * (edge * edge) as usize);
        for t in texels {
            let (du, dv) = (self.du[t.triangle as usize], self.dv[t.triangle as usize]);
            for j in 0..edge {
                for i in 0..edge {
                    let (fu, fv) = (
                        (i as f32 + 0.5) / edge as f32 - 0.5,
                        (j as f32 + 0.5) / edge as f32 - 0.5,
                    );
                    out.push(Texel {
                        position: t.position + du * fu + dv * fv,
                        ..*t
                    });
                }
            }
        }
        std::borrow::Cow::Owned(out)
    }
}
