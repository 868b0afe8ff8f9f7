//! The scene file (SPEC "Scene file"): TOML, or the same structure as JSON.
//!
//! Parsing is strict: unknown fields and wrong types are errors that name the file and
//! the field path (via `serde_path_to_error`), and [`Scene::validate`] checks the values
//! the types cannot (shade values in [0,1] and unique, cameras that can be built, the
//! view-painting parameters of paper eq. 4, files that exist). Paths in a [`Scene`] are
//! resolved against the scene file's folder.

use std::path::{Path, PathBuf};

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::camera::Projection;
use crate::error::{Error, Result};

/// Where the atlas UVs come from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum UvSource {
    /// Per material, its own UVs when their charts do not overlap (SPEC's UV rule),
    /// otherwise a new set from xatlas.
    #[default]
    Auto,
    /// The materials' own UVs; an error naming the material when they cannot hold an
    /// atlas.
    Existing,
    /// Always a new set from xatlas; the artist's sets stay as they are.
    Xatlas,
}

/// How the runtime blends the two bracketing shade levels (paper section 4.1.1).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BlendMode {
    /// Each colour channel's shade value picks its own bracket.
    #[default]
    PerChannel,
    /// One blend weight from the averaged RGB shade value.
    Luminance,
}

impl BlendMode {
    pub fn as_str(self) -> &'static str {
        match self {
            BlendMode::PerChannel => "per_channel",
            BlendMode::Luminance => "luminance",
        }
    }
}

/// Base coat or view-dependent painting (paper section 3).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PaintingKind {
    #[default]
    Base,
    View,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AtlasSection {
    #[serde(default)]
    pub uv: UvSource,
    #[serde(default = "default_resolution")]
    pub resolution: u32,
    #[serde(default = "default_padding")]
    pub padding: u32,
    /// The materials to paint, by name (an unnamed material is `material_N`, primitives
    /// without one are `painted`); absent: every material some painting sees. The others
    /// pass through untouched.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub materials: Option<Vec<String>>,
}

impl Default for AtlasSection {
    fn default() -> Self {
        AtlasSection {
            uv: UvSource::Auto,
            resolution: default_resolution(),
            padding: default_padding(),
            materials: None,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShadingSection {
    #[serde(default)]
    pub blend: BlendMode,
    /// alpha_m of the automatic mask (paper section 4.4.2), in degrees.
    #[serde(default = "default_max_angle")]
    pub max_angle_deg: f32,
    /// The default specular exponent where no shininess image covers a texel; written as
    /// the extension's `shininessFactor`. Not in SPEC's example; documented in
    /// docs/conventions.md.
    #[serde(default = "default_shininess")]
    pub shininess: f32,
    /// How far, in scene units, a bump image value of 1 raises the surface above a value
    /// of 0 (default 0.01). Bump images are heights; their slopes tilt the normal.
    #[serde(default = "default_bump_depth")]
    pub bump_depth: f32,
}

impl Default for ShadingSection {
    fn default() -> Self {
        ShadingSection {
            blend: BlendMode::PerChannel,
            max_angle_deg: default_max_angle(),
            shininess: default_shininess(),
            bump_depth: default_bump_depth(),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    pub eye: [f32; 3],
    pub at: [f32; 3],
    #[serde(default = "default_up")]
    pub up: [f32; 3],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fov_y_deg: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ortho_height: Option<f32>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShadeSpec {
    pub value: f32,
    pub image: String,
}

impl CameraSpec {
    /// A perspective camera with vertical field of view `fov_y_deg`.
    pub fn perspective(eye: [f32; 3], at: [f32; 3], up: [f32; 3], fov_y_deg: f32) -> Self {
        CameraSpec {
            eye,
            at,
            up,
            fov_y_deg: Some(fov_y_deg),
            ortho_height: None,
        }
    }
}

impl ShadeSpec {
    pub fn new(value: f32, image: impl Into<String>) -> Self {
        ShadeSpec {
            value,
            image: image.into(),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MipSpec {
    pub level: u32,
    pub value: f32,
    pub image: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaintingSpec {
    pub name: String,
    #[serde(default)]
    pub kind: PaintingKind,
    #[serde(default)]
    pub layer: u32,
    pub camera: CameraSpec,
    pub shades: Vec<ShadeSpec>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mask: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bump: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shininess: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cutoff: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub falloff: Option<f32>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub mips: Vec<MipSpec>,
    /// Whether other faces occlude this painting (the paper's plants turn it off).
    #[serde(default = "default_true")]
    pub occlusion: bool,
}

impl PaintingSpec {
    /// A layer-0 base-coat painting with the scene file's defaults for everything else
    /// (the automatic mask, occlusion on, no bump, shininess or hand-painted levels):
    /// what a scene file gets from `name`, `camera` and `shades` alone. Other paintings
    /// start from it with struct update syntax.
    pub fn base(name: impl Into<String>, camera: CameraSpec, shades: Vec<ShadeSpec>) -> Self {
        PaintingSpec {
            name: name.into(),
            kind: PaintingKind::Base,
            layer: 0,
            camera,
            shades,
            mask: None,
            bump: None,
            shininess: None,
            cutoff: None,
            falloff: None,
            mips: Vec::new(),
            occlusion: default_true(),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LightType {
    Point,
    Directional,
    Spot,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightSpec {
    #[serde(rename = "type")]
    pub kind: LightType,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position: Option<[f32; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub direction: Option<[f32; 3]>,
    #[serde(default = "default_white")]
    pub color: [f32; 3],
    /// Scales `color` and `specular` (not in SPEC's example; docs/conventions.md).
    #[serde(default = "default_one")]
    pub intensity: f32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub specular: Option<[f32; 3]>,
    #[serde(default = "default_attenuation")]
    pub attenuation: [f32; 3],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cone_deg: Option<[f32; 2]>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AmbientSpec {
    pub color: [f32; 3],
}

/// The scene file exactly as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    pub mesh: String,
    #[serde(default)]
    pub atlas: AtlasSection,
    #[serde(default)]
    pub shading: ShadingSection,
    #[serde(default, rename = "painting")]
    pub paintings: Vec<PaintingSpec>,
    #[serde(default, rename = "light", skip_serializing_if = "Vec::is_empty")]
    pub lights: Vec<LightSpec>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ambient: Option<AmbientSpec>,
}

fn default_resolution() -> u32 {
    1024
}
fn default_padding() -> u32 {
    4
}
fn default_max_angle() -> f32 {
    85.0
}
fn default_shininess() -> f32 {
    32.0
}
fn default_bump_depth() -> f32 {
    0.01
}
fn default_up() -> [f32; 3] {
    [0.0, 1.0, 0.0]
}
fn default_white() -> [f32; 3] {
    [1.0, 1.0, 1.0]
}
fn default_attenuation() -> [f32; 3] {
    [1.0, 0.0, 0.0]
}
fn default_one() -> f32 {
    1.0
}
fn default_true() -> bool {
    true
}

/// The largest atlas side accepted; beyond this a single RGBA8 level exceeds 1 GiB.
pub const MAX_RESOLUTION: u32 = 16384;

/// A validated scene with paths resolved against the scene file's folder.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The scene file itself, for messages.
    pub file: PathBuf,
    pub spec: SceneFile,
    pub mesh_path: PathBuf,
}

impl SceneFile {
    /// Parses TOML, or JSON when `path` ends in `.json`. `path` names the file in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self> {
        let is_json = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"));
        if is_json {
            let mut de = serde_json::Deserializer::from_str(text);
            serde_path_to_error::deserialize(&mut de).map_err(|e| {
                let field = e.path().to_string();
                scene_error(
                    path,
                    painting_of(&field, text, true),
                    &field,
                    e.into_inner().to_string(),
                )
            })
        } else {
            let de = toml::Deserializer::parse(text)
                .map_err(|e| scene_error(path, None, "", e.to_string().trim_end().to_string()))?;
            serde_path_to_error::deserialize(de).map_err(|e| {
                let field = e.path().to_string();
                let message = e.into_inner().message().to_string();
                scene_error(path, painting_of(&field, text, false), &field, message)
            })
        }
    }

    /// Serialises as TOML (the form `paintbake demo` and `init` write).
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("scene files always serialise")
    }
}

/// The painting name for a field path like `painting[2].camera`, looked up leniently in
/// the raw text so that errors can name the painting even when parsing failed.
fn painting_of(field: &str, text: &str, json: bool) -> Option<String> {
    let rest = field.strip_prefix("painting[")?;
    let index: usize = rest.split(']').next()?.parse().ok()?;
    let value: Option<serde_json::Value> = if json {
        serde_json::from_str(text).ok()
    } else {
        toml::from_str::<toml::Value>(text)
            .ok()
            .and_then(|v| serde_json::to_value(v).ok())
    };
    value?
        .get("painting")?
        .get(index)?
        .get("name")?
        .as_str()
        .map(str::to_string)
}

fn scene_error(
    file: &Path,
    painting: Option<String>,
    field: &str,
    message: impl Into<String>,
) -> Error {
    Error::Scene {
        file: file.to_path_buf(),
        painting,
        field: if field.is_empty() || field == "." {
            "(file)".into()
        } else {
            field.to_string()
        },
        message: message.into(),
    }
}

impl Scene {
    /// Reads, parses and validates a scene file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = read_scene_text(path)?;
        let spec = SceneFile::parse(&text, path)?;
        Scene::validate(spec, path)
    }

    /// Validates a parsed scene; `path` is where it lives (relative paths resolve there).
    pub fn validate(spec: SceneFile, path: &Path) -> Result<Self> {
        Scene::validate_with(spec, path, true)
    }

    /// Reads a scene like [`Scene::load`], except that painting images (shades, masks,
    /// bump, shininess, mips) need not exist yet: `paintbake template` creates missing
    /// ones and `paintbake coverage` counts them as unpainted. The mesh must exist.
    pub fn load_allowing_missing_images(path: &Path) -> Result<Self> {
        let text = read_scene_text(path)?;
        let spec = SceneFile::parse(&text, path)?;
        Scene::validate_with(spec, path, false)
    }

    fn validate_with(spec: SceneFile, path: &Path, images_must_exist: bool) -> Result<Self> {
        let dir = path.parent().unwrap_or(Path::new("."));
        let err = |painting: Option<&str>, field: String, message: String| {
            scene_error(path, painting.map(str::to_string), &field, message)
        };
        // One path policy for every file a scene names (docs/limits.md): relative, inside
        // the scene's folder once links are resolved, and a regular file.
        let exists = |field: String, painting: Option<&str>, file: &str| -> Result<()> {
            check_scene_path(dir, file, true).map_err(|m| err(painting, field, m))
        };

        exists("mesh".into(), None, &spec.mesh)?;
        // Painting images must exist only when they are to be read; the path policy holds
        // either way.
        let image_exists = |field: String, painting: Option<&str>, file: &str| -> Result<()> {
            check_scene_path(dir, file, images_must_exist).map_err(|m| err(painting, field, m))
        };
        if spec.paintings.len() > crate::limits::MAX_PAINTINGS {
            return Err(err(
                None,
                "painting".into(),
                format!(
                    "the scene has {} paintings, more than the limit of {}",
                    spec.paintings.len(),
                    crate::limits::MAX_PAINTINGS
                ),
            ));
        }
        let atlas = &spec.atlas;
        if !(16..=MAX_RESOLUTION).contains(&atlas.resolution) {
            return Err(err(
                None,
                "atlas.resolution".into(),
                format!("{} is outside 16..={MAX_RESOLUTION}", atlas.resolution),
            ));
        }
        if atlas.padding > atlas.resolution / 8 {
            return Err(err(
                None,
                "atlas.padding".into(),
                format!(
                    "{} texels is more than an eighth of the atlas",
                    atlas.padding
                ),
            ));
        }
        let max_angle = spec.shading.max_angle_deg;
        if !(max_angle > 0.0 && max_angle <= 90.0) {
            return Err(err(
                None,
                "shading.max_angle_deg".into(),
                format!("{max_angle} is outside (0, 90]"),
            ));
        }
        let shininess = spec.shading.shininess;
        if !(shininess.is_finite() && shininess >= 0.0) {
            return Err(err(
                None,
                "shading.shininess".into(),
                format!("{shininess} must be a finite number >= 0"),
            ));
        }
        let bump_depth = spec.shading.bump_depth;
        if !(bump_depth.is_finite() && bump_depth > 0.0) {
            return Err(err(
                None,
                "shading.bump_depth".into(),
                format!("{bump_depth} must be a finite number > 0"),
            ));
        }
        if !spec.paintings.iter().any(|p| p.kind == PaintingKind::Base) {
            return Err(err(
                None,
                "painting".into(),
                "the scene needs at least one base painting".into(),
            ));
        }

        let mut names = std::collections::HashSet::new();
        for (i, p) in spec.paintings.iter().enumerate() {
            let at = |f: &str| format!("painting[{i}].{f}");
            let name = Some(p.name.as_str());
            if p.name.trim().is_empty() {
                return Err(err(
                    None,
                    at("name"),
                    "a painting needs a non-empty name".into(),
                ));
            }
            if !names.insert(p.name.as_str()) {
                return Err(err(
                    name,
                    at("name"),
                    "the name is used by another painting".into(),
                ));
            }
            camera_projection(&p.camera)
                .map_err(|(f, m)| err(name, at(&format!("camera.{f}")), m))?;
            if p.shades.is_empty() {
                return Err(err(
                    name,
                    at("shades"),
                    "a painting needs at least one shade image".into(),
                ));
            }
            if p.shades.len() > crate::limits::MAX_SHADE_LEVELS {
                return Err(err(
                    name,
                    at("shades"),
                    format!(
                        "{} shade images, more than the limit of {} per painting (each costs a sum per atlas texel)",
                        p.shades.len(),
                        crate::limits::MAX_SHADE_LEVELS
                    ),
                ));
            }
            if p.layer > crate::limits::MAX_LAYER {
                return Err(err(
                    name,
                    at("layer"),
                    format!(
                        "layer {} is beyond the limit of {} (each layer peels the faces the layers below expose; past a few nothing is left to paint)",
                        p.layer,
                        crate::limits::MAX_LAYER
                    ),
                ));
            }
            if p.mips.len() > crate::limits::MAX_SHADE_LEVELS * 15 {
                return Err(err(
                    name,
                    at("mips"),
                    format!(
                        "{} hand-painted mip levels, more than {} (15 levels of the largest atlas for each of at most {} shade values)",
                        p.mips.len(),
                        crate::limits::MAX_SHADE_LEVELS * 15,
                        crate::limits::MAX_SHADE_LEVELS
                    ),
                ));
            }
            let mut seen: Vec<f32> = Vec::new();
            for (j, shade) in p.shades.iter().enumerate() {
                let field = at(&format!("shades[{j}].value"));
                if !(0.0..=1.0).contains(&shade.value) {
                    return Err(err(
                        name,
                        field,
                        format!("shade value {} is outside [0, 1]", shade.value),
                    ));
                }
                if seen.contains(&shade.value) {
                    return Err(err(
                        name,
                        field,
                        format!("shade value {} is repeated", shade.value),
                    ));
                }
                seen.push(shade.value);
                image_exists(at(&format!("shades[{j}].image")), name, &shade.image)?;
            }
            for (field, file) in [
                ("mask", &p.mask),
                ("bump", &p.bump),
                ("shininess", &p.shininess),
            ] {
                if let Some(file) = file {
                    image_exists(at(field), name, file)?;
                }
            }
            match p.kind {
                PaintingKind::Base => {
                    for (field, value) in [("cutoff", p.cutoff), ("falloff", p.falloff)] {
                        if value.is_some() {
                            return Err(err(
                                name,
                                at(field),
                                "only view paintings (kind = \"view\") take this".into(),
                            ));
                        }
                    }
                }
                PaintingKind::View => {
                    let cutoff = p.cutoff.ok_or_else(|| {
                        err(
                            name,
                            at("cutoff"),
                            "view paintings need a cutoff d_m".into(),
                        )
                    })?;
                    if !(cutoff > 0.0 && cutoff < 1.0) {
                        return Err(err(
                            name,
                            at("cutoff"),
                            format!("{cutoff} is outside (0, 1)"),
                        ));
                    }
                    let falloff = p.falloff.ok_or_else(|| {
                        err(
                            name,
                            at("falloff"),
                            "view paintings need a falloff f".into(),
                        )
                    })?;
                    if !(falloff > 1.0 && falloff.is_finite()) {
                        return Err(err(
                            name,
                            at("falloff"),
                            format!("{falloff} must be greater than 1"),
                        ));
                    }
                }
            }
            for (j, mip) in p.mips.iter().enumerate() {
                if mip.level == 0 {
                    return Err(err(
                        name,
                        at(&format!("mips[{j}].level")),
                        "level 0 is the shade image itself; mips start at 1".into(),
                    ));
                }
                if !p.shades.iter().any(|s| s.value == mip.value) {
                    return Err(err(
                        name,
                        at(&format!("mips[{j}].value")),
                        format!("no shade image has value {}", mip.value),
                    ));
                }
                image_exists(at(&format!("mips[{j}].image")), name, &mip.image)?;
            }
        }

        for (i, light) in spec.lights.iter().enumerate() {
            validate_light(light).map_err(|(f, m)| err(None, format!("light[{i}].{f}"), m))?;
        }
        if let Some(ambient) = &spec.ambient
            && ambient.color.iter().any(|c| !c.is_finite() || *c < 0.0)
        {
            return Err(err(
                None,
                "ambient.color".into(),
                "colours must be finite and >= 0".into(),
            ));
        }

        Ok(Scene {
            file: path.to_path_buf(),
            mesh_path: dir.join(&spec.mesh),
            spec,
        })
    }

    /// The folder relative paths resolve against.
    pub fn dir(&self) -> &Path {
        self.file.parent().unwrap_or(Path::new("."))
    }

    /// A scene-relative path made absolute.
    pub fn resolve(&self, relative: &str) -> PathBuf {
        self.dir().join(relative)
    }

    /// An error about painting `index`'s field, for checks made after loading images.
    pub fn painting_error(&self, index: usize, field: &str, message: impl Into<String>) -> Error {
        scene_error(
            &self.file,
            Some(self.spec.paintings[index].name.clone()),
            &format!("painting[{index}].{field}"),
            message,
        )
    }
}

/// The largest scene file read, bytes: far more than any real scene, and a guard against
/// reading a huge file named by mistake into memory.
pub const MAX_SCENE_BYTES: u64 = 16 << 20;

/// Reads a scene file's text, refusing what is not a regular file (a folder, a pipe, a
/// device) or is too large, with a message that says which.
fn read_scene_text(path: &Path) -> Result<String> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if let Some(kind) = not_a_file(&meta) {
        return Err(Error::invalid(
            path.display().to_string(),
            format!("is {kind}, not a scene file"),
        ));
    }
    if meta.len() > MAX_SCENE_BYTES {
        return Err(Error::invalid(
            path.display().to_string(),
            format!(
                "is {} bytes, more than the {MAX_SCENE_BYTES} a scene file may have",
                meta.len()
            ),
        ));
    }
    std::fs::read_to_string(path).map_err(|e| Error::io(path, e))
}

/// What a path is when it is not a regular file ("a folder", "a pipe", ...).
pub fn not_a_file(meta: &std::fs::Metadata) -> Option<&'static str> {
    use std::os::unix::fs::FileTypeExt;
    let t = meta.file_type();
    if t.is_file() {
        None
    } else if t.is_dir() {
        Some("a folder")
    } else if t.is_fifo() {
        Some("a named pipe")
    } else if t.is_socket() {
        Some("a socket")
    } else if t.is_block_device() || t.is_char_device() {
        Some("a device")
    } else {
        Some("not a regular file")
    }
}

/// The path policy for files a scene (or a glTF document) names, relative to `dir`: not
/// empty, not absolute, no `..`, inside `dir` once every symbolic link is resolved, and,
/// when `must_exist`, an existing regular file. The message says which rule failed.
pub fn check_scene_path(
    dir: &Path,
    file: &str,
    must_exist: bool,
) -> std::result::Result<(), String> {
    use std::path::Component;
    if file.is_empty() {
        return Err("an empty path names no file".into());
    }
    let relative = Path::new(file);
    if relative.is_absolute() {
        return Err(format!(
            "'{file}' is an absolute path; paths in a scene are relative to its folder and stay inside it (copy the file into the folder)"
        ));
    }
    if relative
        .components()
        .any(|c| !matches!(c, Component::Normal(_) | Component::CurDir))
    {
        return Err(format!(
            "'{file}' leaves the scene's folder; paths in a scene stay inside it (copy the file into the folder)"
        ));
    }
    let dir = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    let full = dir.join(relative);
    match std::fs::metadata(&full) {
        Ok(meta) => {
            crate::document::inside_folder(dir, &full)?;
            match not_a_file(&meta) {
                Some(kind) if must_exist => {
                    Err(format!("'{}' is {kind}, not a file", full.display()))
                }
                _ => Ok(()),
            }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound && !must_exist => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            // A dangling link is not the same as a missing file.
            match std::fs::symlink_metadata(&full) {
                Ok(_) => Err(format!(
                    "'{}' is a symbolic link to a file that does not exist",
                    full.display()
                )),
                Err(_) => Err(format!("file '{}' does not exist", full.display())),
            }
        }
        // ELOOP: too many levels of symbolic links.
        Err(e) if e.raw_os_error() == Some(40) => {
            Err(format!("'{}' is a loop of symbolic links", full.display()))
        }
        Err(e) => Err(format!("'{}' cannot be read: {e}", full.display())),
    }
}

/// The projection of a camera spec, or the offending field and why.
pub fn camera_projection(
    c: &CameraSpec,
) -> std::result::Result<Projection, (&'static str, String)> {
    let finite = |v: &[f32; 3]| v.iter().all(|x| x.is_finite());
    for (field, v) in [("eye", &c.eye), ("at", &c.at), ("up", &c.up)] {
        if !finite(v) {
            return Err((field, "values must be finite".into()));
        }
    }
    let (eye, at, up) = (Vec3::from(c.eye), Vec3::from(c.at), Vec3::from(c.up));
    let forward = at - eye;
    if forward.length() <= 1e-6 * (eye.length() + 1.0) {
        return Err(("at", "eye and at are the same point".into()));
    }
    if forward.normalize().cross(up).length() <= 1e-6 {
        return Err((
            "up",
            "up is zero or parallel to the viewing direction".into(),
        ));
    }
    match (c.fov_y_deg, c.ortho_height) {
        (Some(fov), None) if fov > 0.0 && fov < 180.0 => Ok(Projection::Perspective {
            fov_y: fov.to_radians(),
        }),
        (Some(fov), None) => Err(("fov_y_deg", format!("{fov} is outside (0, 180)"))),
        (None, Some(h)) if h > 0.0 && h.is_finite() => Ok(Projection::Orthographic { height: h }),
        (None, Some(h)) => Err(("ortho_height", format!("{h} must be positive"))),
        (Some(_), Some(_)) => Err((
            "ortho_height",
            "give fov_y_deg or ortho_height, not both".into(),
        )),
        (None, None) => Err((
            "fov_y_deg",
            "give fov_y_deg (perspective) or ortho_height (orthographic)".into(),
        )),
    }
}

fn validate_light(light: &LightSpec) -> std::result::Result<(), (&'static str, String)> {
    let nonzero = |v: Option<[f32; 3]>,
                   field: &'static str|
     -> std::result::Result<(), (&'static str, String)> {
        match v {
            None => Err((
                field,
                format!("a {:?} light needs a {field}", light.kind).to_lowercase(),
            )),
            Some(v) if v.iter().any(|x| !x.is_finite()) => {
                Err((field, "values must be finite".into()))
            }
            Some(v) if field == "direction" && Vec3::from(v) == Vec3::ZERO => {
                Err((field, "the direction is zero".into()))
            }
            // The lighting divides the direction by its length, and a length that
            // overflows or underflows single precision would make it zero: a light that
            // silently lights nothing.
            Some(v) if field == "direction" && Vec3::from(v).normalize_or_zero() == Vec3::ZERO => {
                Err((
                    field,
                    "the direction's length is outside single precision's range; scale it \
                     to about 1"
                        .into(),
                ))
            }
            Some(_) => Ok(()),
        }
    };
    match light.kind {
        LightType::Point => nonzero(light.position, "position")?,
        LightType::Directional => nonzero(light.direction, "direction")?,
        LightType::Spot => {
            nonzero(light.position, "position")?;
            nonzero(light.direction, "direction")?;
            match light.cone_deg {
                Some([inner, outer]) if 0.0 <= inner && inner <= outer && outer < 90.0 => {}
                Some(_) => return Err(("cone_deg", "need 0 <= inner <= outer < 90".into())),
                None => {
                    return Err((
                        "cone_deg",
                        "a spot light needs cone_deg = [inner, outer]".into(),
                    ));
                }
            }
        }
    }
    for (field, v) in [("color", Some(light.color)), ("specular", light.specular)] {
        if let Some(v) = v
            && v.iter().any(|x| !x.is_finite() || *x < 0.0)
        {
            return Err((field, "colours must be finite and >= 0".into()));
        }
    }
    if !(light.intensity.is_finite() && light.intensity >= 0.0) {
        return Err(("intensity", "must be a finite number >= 0".into()));
    }
    let [c0, c1, c2] = light.attenuation;
    if [c0, c1, c2].iter().any(|c| !c.is_finite() || *c < 0.0) || c0 + c1 + c2 <= 0.0 {
        return Err((
            "attenuation",
            "c0, c1, c2 must be >= 0 and not all zero".into(),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests;
