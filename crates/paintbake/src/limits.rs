//! The limits every input is held to before anything is allocated for it
//! (docs/limits.md).
//!
//! A hostile or careless input must end in a clear error (exit 2) that names the value and
//! the limit, never in an allocation the machine cannot satisfy (abort, SIGSEGV) or a run
//! that does not end. Each limit is checked from what is cheap to read first: image
//! headers before pixels, accessor counts before geometry, the bake's memory estimate
//! before its buffers.

use serde_json::Value;

use crate::document::Document;
use crate::error::{Error, Result};

/// The longest side of any image read (paintings, and atlases read back).
pub const MAX_IMAGE_SIDE: u32 = 16384;
/// The most pixels in one image: 8192², 1 GiB as the linear floats the bake holds.
pub const MAX_IMAGE_PIXELS: u64 = 8192 * 8192;
/// The most shade images in one painting. The paper paints two to five; each level costs
/// a sum per atlas texel.
pub const MAX_SHADE_LEVELS: usize = 16;
/// The most paintings in one scene. The bake streams them (`bake::stream`), so memory
/// does not grow with their number; the cap keeps a scene file's typo (a generated list
/// run away) from meaning hours of work. 4000 paintings of 512² bake in minutes.
pub const MAX_PAINTINGS: usize = 4096;
/// The highest occlusion layer. Each layer peels the faces the layers below expose; past
/// a few there is nothing left to paint, and the peeling costs grow with the layer.
pub const MAX_LAYER: u32 = 64;
/// The most triangles in the posed scene, instances counted once each (2^24): beyond it
/// the BVH builder's buffers alone reach gigabytes.
pub const MAX_TRIANGLES: u64 = 1 << 24;
/// The most samples per pixel `render` takes (a 32 × 32 grid).
pub const MAX_RENDER_SPP: u32 = 1024;
/// The most pixels `render` writes (4096², 1 GiB of frame buffers).
pub const MAX_RENDER_PIXELS: u64 = 4096 * 4096;
/// The most primary rays one `render` casts (pixels × samples, 2^30): about ten minutes
/// on two cores.
pub const MAX_RENDER_SAMPLES: u64 = 1 << 30;

/// `size` bytes for messages: "1.5 GiB", "300 MiB".
pub fn human_bytes(size: u64) -> String {
    const GIB: f64 = (1u64 << 30) as f64;
    const MIB: f64 = (1u64 << 20) as f64;
    let s = size as f64;
    if s >= GIB {
        format!("{:.1} GiB", s / GIB)
    } else {
        format!("{:.0} MiB", (s / MIB).max(1.0))
    }
}

/// Parses a memory size: bytes, or a number with K, M, G or T (binary units; an optional
/// trailing `B` or `iB`), e.g. `8G`, `512MiB`, `1.5g`.
pub fn parse_bytes(text: &str) -> std::result::Result<u64, String> {
    let t = text.trim();
    let lower = t.to_ascii_lowercase();
    let stripped = lower
        .strip_suffix("ib")
        .or_else(|| lower.strip_suffix('b'))
        .unwrap_or(&lower);
    let (number, unit) = match stripped
        .char_indices()
        .find(|(_, c)| c.is_ascii_alphabetic())
    {
        Some((i, _)) => (&stripped[..i], &stripped[i..]),
        None => (stripped, ""),
    };
    let scale: u64 = match unit {
        "" => 1,
        "k" => 1 << 10,
        "m" => 1 << 20,
        "g" => 1 << 30,
        "t" => 1 << 40,
        _ => return Err(format!("'{text}': unknown unit (use K, M, G or T)")),
    };
    let value: f64 = number
        .trim()
        .parse()
        .map_err(|_| format!("'{text}' is not a size such as 8G or 512M"))?;
    if !(value.is_finite() && value > 0.0) {
        return Err(format!("'{text}' must be a positive size"));
    }
    Ok((value * scale as f64).min(u64::MAX as f64) as u64)
}

/// The memory this process may still allocate, and what limits it: the smallest of the
/// machine's available memory (`MemAvailable`), the address-space limit (`ulimit -v`)
/// less what the process already maps, and the cgroup's memory limit less its use.
/// `None` where none of them can be read.
pub fn available_memory() -> Option<(u64, String)> {
    let mut best: Option<(u64, String)> = None;
    let mut consider = |bytes: u64, what: String| {
        if best.as_ref().is_none_or(|(b, _)| bytes < *b) {
            best = Some((bytes, what));
        }
    };
    let kib_field = |text: &str, key: &str| -> Option<u64> {
        let line = text.lines().find(|l| l.starts_with(key))?;
        line.split_whitespace()
            .nth(1)?
            .parse::<u64>()
            .ok()
            .map(|k| k * 1024)
    };
    if let Ok(meminfo) = std::fs::read_to_string("/proc/meminfo")
        && let Some(available) = kib_field(&meminfo, "MemAvailable:")
    {
        consider(available, "the machine's available memory".into());
    }
    if let Ok(limits) = std::fs::read_to_string("/proc/self/limits")
        && let Some(line) = limits.lines().find(|l| l.starts_with("Max address space"))
        && let Some(soft) = line
            .trim_start_matches("Max address space")
            .split_whitespace()
            .next()
            .and_then(|v| v.parse::<u64>().ok())
    {
        let mapped = std::fs::read_to_string("/proc/self/status")
            .ok()
            .and_then(|s| kib_field(&s, "VmSize:"))
            .unwrap_or(0);
        consider(
            soft.saturating_sub(mapped),
            format!("the address-space limit (ulimit -v {})", soft / 1024),
        );
    }
    if let Ok(max) = std::fs::read_to_string("/sys/fs/cgroup/memory.max")
        && let Ok(max) = max.trim().parse::<u64>()
    {
        let current = std::fs::read_to_string("/sys/fs/cgroup/memory.current")
            .ok()
            .and_then(|c| c.trim().parse::<u64>().ok())
            .unwrap_or(0);
        consider(
            max.saturating_sub(current),
            format!("the cgroup's memory limit ({})", human_bytes(max)),
        );
    }
    best
}

/// What decides a bake's peak memory, known before anything large is allocated.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BakeSize {
    pub resolution: u32,
    /// Materials that may be painted (each gets its own atlases).
    pub materials: u64,
    /// Colour atlases per material (linear RGB floats): the base shade levels, each view
    /// painting's levels, and the normal map when a painting has a bump image.
    pub colour_layers: u64,
    /// One-channel atlases per material: coverage, weight, each view painting's mask, and
    /// shininess and height when a painting has such an image.
    pub scalar_layers: u64,
    /// Pixels of the painting images held at once: the largest batch the stream loads.
    pub painting_pixels: u64,
    /// Triangles of the posed scene, instances counted.
    pub triangles: u64,
}

impl BakeSize {
    /// Bytes per atlas texel while the paintings are resampled, the phase the bake peaks
    /// in: the texel's geometry (32, counted as if every texel were surface) and position
    /// index (4), and the coverage and surface masks (2). The atlases are finished after
    /// the geometry is dropped, one colour atlas at a time beside its sums (12 of the 32).
    const RESAMPLING_TEXEL_BYTES: u64 = 38;
    /// Bytes per atlas texel and colour layer then: its running sums (16).
    const RESAMPLING_COLOUR_BYTES: u64 = 16;
    /// The same per one-channel layer: at most a weighted sum and its weight (8).
    const RESAMPLING_SCALAR_BYTES: u64 = 8;
    /// Bytes per atlas texel once the texels are dropped, while the atlases are encoded:
    /// the surface and coverage masks and the PNG encoders' buffers.
    const EXPORT_TEXEL_BYTES: u64 = 8;
    /// The same per colour layer: the atlas (12, three lanes), the automatic mip levels
    /// above a hand-painted level (up to a third of that) and its 8-bit copy for the
    /// encoder.
    const EXPORT_COLOUR_BYTES: u64 = 18;
    /// The same per one-channel layer (4, its mip levels and 8-bit copy).
    const EXPORT_SCALAR_BYTES: u64 = 6;
    /// Bytes per triangle: world geometry, the BVH and the texel raster's tables.
    const TRIANGLE_BYTES: u64 = 320;
    /// The process without any of the above (code, thread stacks, allocator arenas).
    const BASE_BYTES: u64 = 192 << 20;

    /// Bytes per atlas texel at the bake's peak: the larger of the resampling phase and
    /// the export phase (docs/limits.md has the measurements behind the figures).
    fn texel_bytes(&self) -> u64 {
        let (colour, scalar) = (self.colour_layers, self.scalar_layers);
        let resampling = Self::RESAMPLING_TEXEL_BYTES
            + Self::RESAMPLING_COLOUR_BYTES.saturating_mul(colour)
            + Self::RESAMPLING_SCALAR_BYTES.saturating_mul(scalar);
        let export = Self::EXPORT_TEXEL_BYTES
            + Self::EXPORT_COLOUR_BYTES.saturating_mul(colour)
            + Self::EXPORT_SCALAR_BYTES.saturating_mul(scalar);
        resampling.max(export)
    }

    /// The first-hit buffers of the paintings prepared together
    /// ([`crate::visibility::BYTES_PER_VIEW_PIXEL`]), which [`crate::bake::PREPARED_BYTES`]
    /// bounds; counted per image pixel, so an over-estimate for paintings of several shade
    /// images.
    fn prepared_bytes(&self) -> u64 {
        self.painting_pixels
            .saturating_mul(crate::visibility::BYTES_PER_VIEW_PIXEL as u64)
            .min(crate::bake::PREPARED_BYTES as u64)
    }

    /// The estimated peak of the bake, bytes.
    pub fn estimate(&self) -> u64 {
        let texels = self.resolution as u64 * self.resolution as u64;
        texels
            .saturating_mul(self.texel_bytes())
            .saturating_mul(self.materials.max(1))
            .saturating_add(self.painting_pixels.saturating_mul(16))
            .saturating_add(self.prepared_bytes())
            .saturating_add(self.triangles.saturating_mul(Self::TRIANGLE_BYTES))
            .saturating_add(Self::BASE_BYTES)
    }
}

/// Refuses a bake whose estimated peak memory exceeds `budget` (from `--max-memory`) or,
/// without one, what [`available_memory`] finds. `what` names the setting that decided
/// the resolution (`--resolution` or the scene's `atlas.resolution`).
pub fn check_bake_memory(size: &BakeSize, budget: Option<u64>, what: &str) -> Result<()> {
    let estimate = size.estimate();
    let (limit, source) = match budget {
        Some(b) => (b, "--max-memory".to_string()),
        None => match available_memory() {
            Some(found) => found,
            None => return Ok(()),
        },
    };
    if estimate <= limit {
        return Ok(());
    }
    Err(Error::invalid(
        what,
        format!(
            "a {r}² bake of {m} material(s) with {c} colour and {s} one-channel atlases each, {p} painting pixels and {t} triangles needs about {e} at its peak, more than the {a} allowed by {source}; lower the resolution, or pass --max-memory SIZE if the estimate is wrong for this machine",
            r = size.resolution,
            m = size.materials.max(1),
            c = size.colour_layers,
            s = size.scalar_layers,
            p = size.painting_pixels,
            t = size.triangles,
            e = human_bytes(estimate),
            a = human_bytes(limit),
        ),
    ))
}

/// The triangles of a document's default scene with every instance counted, from the
/// accessor counts alone (nothing is read from the buffers), saturating.
pub fn document_triangles(doc: &Document) -> u64 {
    let json = &doc.json;
    let accessor_count = |index: &Value| -> u64 {
        index
            .as_u64()
            .and_then(|i| json["accessors"][i as usize]["count"].as_u64())
            .unwrap_or(0)
    };
    let mesh_triangles = |mesh: u64| -> u64 {
        json["meshes"][mesh as usize]["primitives"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|p| {
                let count = if p["indices"].is_null() {
                    accessor_count(&p["attributes"]["POSITION"])
                } else {
                    accessor_count(&p["indices"])
                };
                match p["mode"].as_u64().unwrap_or(4) {
                    4 => count / 3,
                    5 | 6 => count.saturating_sub(2),
                    _ => 0,
                }
            })
            .fold(0u64, u64::saturating_add)
    };
    let Some(scene) = doc.default_scene() else {
        return 0;
    };
    let nodes = json["nodes"].as_array().map_or(0, Vec::len);
    let mut visited = vec![false; nodes];
    let mut stack: Vec<u64> = json["scenes"][scene]["nodes"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(Value::as_u64)
        .collect();
    let mut total = 0u64;
    while let Some(n) = stack.pop() {
        let Some(seen) = visited.get_mut(n as usize) else {
            continue;
        };
        if *seen {
            continue;
        }
        *seen = true;
        let node = &json["nodes"][n as usize];
        if let Some(mesh) = node["mesh"].as_u64() {
            // EXT_mesh_gpu_instancing places the mesh once per instance.
            let instances = node["extensions"]["EXT_mesh_gpu_instancing"]["attributes"]
                .as_object()
                .and_then(|a| a.values().next())
                .map_or(1, |a| accessor_count(a).max(1));
            total = total.saturating_add(mesh_triangles(mesh).saturating_mul(instances));
        }
        stack.extend(
            node["children"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(Value::as_u64),
        );
    }
    total
}

/// Refuses a document with more than [`MAX_TRIANGLES`] triangles after instancing, before
/// its geometry is expanded.
pub fn check_triangles(doc: &Document) -> Result<()> {
    let triangles = document_triangles(doc);
    if triangles > MAX_TRIANGLES {
        return Err(doc.error(format!(
            "the scene has {triangles} triangles with its instances placed, more than the limit of {MAX_TRIANGLES}; decimate the mesh or instance fewer copies"
        )));
    }
    Ok(())
}

/// Checks an image's size (from its header) against [`MAX_IMAGE_SIDE`] and
/// [`MAX_IMAGE_PIXELS`]; the message names both the size and the limit.
pub fn check_image_size(width: u32, height: u32) -> std::result::Result<(), String> {
    if width == 0 || height == 0 {
        return Err(format!("the image is empty ({width}x{height})"));
    }
    if width > MAX_IMAGE_SIDE || height > MAX_IMAGE_SIDE {
        return Err(format!(
            "the image is {width}x{height}, beyond the limit of {MAX_IMAGE_SIDE} pixels a side"
        ));
    }
    let pixels = width as u64 * height as u64;
    if pixels > MAX_IMAGE_PIXELS {
        return Err(format!(
            "the image is {width}x{height} ({pixels} pixels), beyond the limit of {MAX_IMAGE_PIXELS} pixels (8192²)"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_in_binary_units() {
        assert_eq!(parse_bytes("8G"), Ok(8 << 30));
        assert_eq!(parse_bytes("512MiB"), Ok(512 << 20));
        assert_eq!(parse_bytes("1.5g"), Ok(3 << 29));
        assert_eq!(parse_bytes("4096"), Ok(4096));
        assert!(parse_bytes("0").is_err());
        assert!(parse_bytes("-1G").is_err());
        assert!(parse_bytes("8Q").is_err());
        assert!(parse_bytes("lots").is_err());
    }

    #[test]
    fn the_estimate_grows_with_texels_layers_and_materials() {
        let base = BakeSize {
            resolution: 1024,
            materials: 1,
            colour_layers: 1,
            scalar_layers: 2,
            ..Default::default()
        };
        let double = BakeSize {
            resolution: 2048,
            ..base
        };
        let more = BakeSize {
            materials: 3,
            ..base
        };
        assert!(double.estimate() > 3 * (base.estimate() - BakeSize::BASE_BYTES));
        assert!(more.estimate() > base.estimate());
        let colour = BakeSize {
            colour_layers: 2,
            ..base
        };
        let scalar = BakeSize {
            scalar_layers: 3,
            ..base
        };
        assert!(colour.estimate() > scalar.estimate() && scalar.estimate() > base.estimate());
        // The 16384² bake needs more than the project's 24 GiB machines have.
        let huge = BakeSize {
            resolution: 16384,
            materials: 1,
            colour_layers: 3,
            scalar_layers: 2,
            ..Default::default()
        };
        assert!(
            huge.estimate() > 24 << 30,
            "{}",
            human_bytes(huge.estimate())
        );
        let err = check_bake_memory(&huge, Some(2 << 30), "--resolution")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("--resolution") && err.contains("16384²") && err.contains("2.0 GiB"),
            "{err}"
        );
        assert!(check_bake_memory(&base, Some(2 << 30), "--resolution").is_ok());
    }

    /// The figures are calibrated on docs/limits.md's measurement: the scale scene at
    /// 8192² (`scale scene DIR 100000`, five colour and three one-channel atlases, 3.2M
    /// painting pixels, 99,880 triangles) peaked at 5,340 MiB under `/usr/bin/time`,
    /// baked as the command line bakes it (compact colour atlases, 32-byte texels, one
    /// malloc arena, each view's projection kept with its visibility, first-hit buffers
    /// as row spans). The estimate must stay above that, and not far above it. It is 1.76
    /// times the peak (9.2 GiB): it counts every atlas
    /// texel as a surface texel (81% are here), and a view painting's sums as if it saw
    /// the whole surface, its worst case (this scene's view painting wrote about 22% of
    /// its blocks, 410 MiB of sums instead of 1,844). With `--exr`, `--ktx2` or `--mtoon`
    /// the export holds the colour atlases as floats, as every bake did before the tenth
    /// pass of docs/performance.md, when this one peaked at 6,105 MiB (1.59 times under
    /// the estimate).
    #[test]
    fn the_estimate_lies_a_little_above_the_measured_8192_peak() {
        let scale_scene = BakeSize {
            resolution: 8192,
            materials: 1,
            colour_layers: 5,
            scalar_layers: 3,
            painting_pixels: 3_194_880,
            triangles: 99_880,
        };
        let measured: u64 = 5_340 << 20;
        let estimate = scale_scene.estimate();
        assert!(
            estimate > measured && estimate < measured * 180 / 100,
            "{} against {}",
            human_bytes(estimate),
            human_bytes(measured)
        );
    }

    #[test]
    fn image_sizes_name_the_limit() {
        assert!(check_image_size(8192, 8192).is_ok());
        let side = check_image_size(20000, 10).unwrap_err();
        assert!(
            side.contains("20000x10") && side.contains("16384"),
            "{side}"
        );
        let pixels = check_image_size(16384, 8193).unwrap_err();
        assert!(pixels.contains("67108864"), "{pixels}");
        assert!(check_image_size(0, 5).is_err());
    }
}
