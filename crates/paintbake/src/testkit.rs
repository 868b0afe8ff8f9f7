//! Test-only helpers shared by the unit tests of the loader, the asset reader, the scene
//! file, the KTX2 writer and the bake: a small glTF builder, golden files and painting
//! images whose every pixel differs.
//!
//! lib.rs declares it under `#[cfg(test)]`, so nothing outside the unit tests sees it.
//!
//! Golden files follow rust-analyzer's expect-test convention: the expected output is a
//! committed file under `testdata/expect/`, a test fails when its output differs, and
//! running the tests with `UPDATE_EXPECT=1` rewrites the files instead (review the diff,
//! then commit it).

use std::path::{Path, PathBuf};

use base64::Engine;
use image::ImageEncoder;
use serde_json::{Value, json};

use crate::document::Document;
use crate::imaging::LinearImage;

/// A `size`² painting image whose every pixel differs, and differs with `seed`, so that a
/// texel given another painting's value, or a level reduced from the wrong image, shows.
pub fn gradient_image(size: u32, seed: f32) -> LinearImage {
    let pixels = (0..size * size)
        .map(|i| {
            let (x, y) = ((i % size) as f32, (i / size) as f32);
            glam::Vec4::new(
                x / size as f32,
                y / size as f32,
                (x * 0.37 + y * 0.11 + seed).sin() * 0.5 + 0.5,
                1.0,
            )
        })
        .collect();
    LinearImage {
        width: size,
        height: size,
        pixels,
    }
}

/// A glTF document under construction: its JSON and the bytes of its one buffer.
pub struct GltfBuilder {
    pub json: Value,
    pub bin: Vec<u8>,
}

impl Default for GltfBuilder {
    fn default() -> Self {
        Self::new()
    }
}

impl GltfBuilder {
    /// An empty glTF 2.0 document whose default scene 0 has no nodes yet.
    pub fn new() -> Self {
        GltfBuilder {
            json: json!({
                "asset": { "version": "2.0", "generator": "paintbake tests" },
                "scene": 0,
                "scenes": [{ "nodes": [] }]
            }),
            bin: Vec::new(),
        }
    }

    /// Appends `value` to the top-level array `array`; returns its index.
    pub fn push(&mut self, array: &str, value: Value) -> usize {
        if !self.json[array].is_array() {
            self.json[array] = json!([]);
        }
        let list = self.json[array].as_array_mut().expect("an array");
        list.push(value);
        list.len() - 1
    }

    /// Appends `bytes` to the buffer (4-byte aligned) as a buffer view.
    pub fn view(&mut self, bytes: &[u8], stride: Option<usize>) -> usize {
        self.bin.resize(self.bin.len().next_multiple_of(4), 0);
        let mut view =
            json!({ "buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len() });
        if let Some(stride) = stride {
            view["byteStride"] = json!(stride);
        }
        self.bin.extend_from_slice(bytes);
        self.push("bufferViews", view)
    }

    /// An accessor of `count` elements of `kind` ("VEC3", ...) with GL component type
    /// `component`, read from `bytes` (tightly packed unless `stride` says otherwise).
    pub fn accessor(
        &mut self,
        bytes: &[u8],
        component: u32,
        kind: &str,
        count: usize,
        stride: Option<usize>,
    ) -> usize {
        let view = self.view(bytes, stride);
        self.push(
            "accessors",
            json!({ "bufferView": view, "componentType": component, "count": count, "type": kind }),
        )
    }

    /// A float accessor of `kind` holding `values` (count = values / components).
    pub fn floats(&mut self, values: &[f32], kind: &str) -> usize {
        let components = match kind {
            "SCALAR" => 1,
            "VEC2" => 2,
            "VEC3" => 3,
            "VEC4" | "MAT2" => 4,
            "MAT3" => 9,
            "MAT4" => 16,
            other => panic!("unknown accessor type {other}"),
        };
        assert_eq!(values.len() % components, 0, "whole elements");
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.accessor(&bytes, 5126, kind, values.len() / components, None)
    }

    /// A POSITION accessor with the min and max glTF requires.
    pub fn positions(&mut self, points: &[[f32; 3]]) -> usize {
        let flat: Vec<f32> = points.iter().flatten().copied().collect();
        let index = self.floats(&flat, "VEC3");
        let min: Vec<f32> = (0..3)
            .map(|c| points.iter().map(|p| p[c]).fold(f32::INFINITY, f32::min))
            .collect();
        let max: Vec<f32> = (0..3)
            .map(|c| {
                points
                    .iter()
                    .map(|p| p[c])
                    .fold(f32::NEG_INFINITY, f32::max)
            })
            .collect();
        self.json["accessors"][index]["min"] = json!(min);
        self.json["accessors"][index]["max"] = json!(max);
        index
    }

    /// An UNSIGNED_SHORT index accessor.
    pub fn indices(&mut self, indices: &[u16]) -> usize {
        let bytes: Vec<u8> = indices.iter().flat_map(|i| i.to_le_bytes()).collect();
        self.accessor(&bytes, 5123, "SCALAR", indices.len(), None)
    }

    /// A node placed at the root of the default scene; returns its index.
    pub fn root_node(&mut self, node: Value) -> usize {
        let index = self.push("nodes", node);
        self.json["scenes"][0]["nodes"]
            .as_array_mut()
            .expect("scene 0 lists its nodes")
            .push(json!(index));
        index
    }

    /// The JSON with the buffer declared as a base64 data URI.
    pub fn gltf_json(&self) -> Value {
        let mut json = self.json.clone();
        if !self.bin.is_empty() {
            let data = base64::engine::general_purpose::STANDARD.encode(&self.bin);
            json["buffers"] = json!([{
                "byteLength": self.bin.len(),
                "uri": format!("data:application/octet-stream;base64,{data}")
            }]);
        }
        json
    }

    /// The document as the loader reads it from a .gltf file (no external files).
    pub fn document(&self) -> Document {
        let bytes = serde_json::to_vec(&self.gltf_json()).expect("JSON serialises");
        Document::from_bytes(&bytes, Path::new("test.gltf"), &mut |uri| {
            panic!("the test document names no external file, but {uri} was asked for")
        })
        .unwrap_or_else(|e| panic!("the test document does not load: {e}"))
    }
}

/// A PNG of `width` × `height` RGBA texels all equal to `rgba`, as a data URI.
pub fn png_data_uri(width: u32, height: u32, rgba: [u8; 4]) -> String {
    let mut png = Vec::new();
    let pixels: Vec<u8> = (0..width * height).flat_map(|_| rgba).collect();
    image::codecs::png::PngEncoder::new(&mut png)
        .write_image(&pixels, width, height, image::ExtendedColorType::Rgba8)
        .expect("PNG encodes");
    let data = base64::engine::general_purpose::STANDARD.encode(&png);
    format!("data:image/png;base64,{data}")
}

/// A number for dumps: four decimals, and no negative zero, so that a value that rounds
/// to zero (such as cos(π/2) in single precision) does not make a golden file depend on
/// the sign of its rounding error.
pub fn num(x: f32) -> String {
    let s = format!("{x:.4}");
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

/// The folder of golden files.
pub fn expect_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../testdata/expect")
}

/// Whether the run rewrites golden files (`UPDATE_EXPECT=1`).
pub fn updating() -> bool {
    std::env::var("UPDATE_EXPECT").is_ok_and(|v| v == "1")
}

/// Compares `actual` with the golden file `relative` (under `testdata/expect/`), or
/// rewrites the file when `UPDATE_EXPECT=1`. A missing golden file fails too, so that a
/// new case cannot pass before its output was looked at and blessed.
pub fn assert_golden(relative: &str, actual: &str) {
    if let Some(message) = golden_mismatch(relative, actual) {
        panic!("{message}");
    }
}

/// What [`assert_golden`] would panic with, or `None` when the output matches (or was
/// just written), for tests that check many golden files and report them all.
pub fn golden_mismatch(relative: &str, actual: &str) -> Option<String> {
    let path = expect_dir().join(relative);
    if updating() {
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).expect("the golden folder can be made");
        }
        let unchanged = std::fs::read_to_string(&path).is_ok_and(|old| old == actual);
        if !unchanged {
            std::fs::write(&path, actual).expect("the golden file can be written");
            eprintln!("UPDATE_EXPECT=1: rewrote {}", path.display());
        }
        return None;
    }
    match std::fs::read_to_string(&path) {
        Err(e) => Some(format!(
            "golden file {} cannot be read ({e}); run the test with UPDATE_EXPECT=1 to \
             create it, then review and commit it. The output was:\n{actual}",
            path.display()
        )),
        Ok(expected) if expected != actual => Some(format!(
            "the output differs from the golden file {} (run with UPDATE_EXPECT=1 to \
             bless it after checking the change):\n{}",
            path.display(),
            line_diff(&expected, actual)
        )),
        Ok(_) => None,
    }
}

/// The lines that differ, `-` expected and `+` actual, with their line numbers; enough to
/// see a change without a diff library.
fn line_diff(expected: &str, actual: &str) -> String {
    let (e, a): (Vec<&str>, Vec<&str>) = (expected.lines().collect(), actual.lines().collect());
    let mut out = String::new();
    let mut shown = 0;
    for i in 0..e.len().max(a.len()) {
        let (old, new) = (e.get(i), a.get(i));
        if old == new {
            continue;
        }
        if let Some(old) = old {
            out.push_str(&format!("{:>5} - {old}\n", i + 1));
        }
        if let Some(new) = new {
            out.push_str(&format!("{:>5} + {new}\n", i + 1));
        }
        shown += 1;
        if shown == 40 {
            out.push_str("      ... (more lines differ)\n");
            break;
        }
    }
    out
}
