//! The template manifest: what `paintbake template` last wrote, so that it never
//! overwrites an image the artist has changed.
//!
//! Paper section 3: the artist's images "initially contain a grey-scale rendering of the
//! model", and as paintings accumulate the system writes new images showing what is
//! covered. paintbake refreshes a template only while it is still exactly what it wrote:
//! `.paintbake-templates.json` beside the scene records, per written file (by its
//! scene-relative path), a hash of the bytes written and the image size. A file whose
//! bytes hash differently was changed by someone (the artist) and is kept; a file with no
//! entry was not written by paintbake and is kept too; a missing file is written.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The manifest's file name, in the scene's folder.
pub const FILE_NAME: &str = ".paintbake-templates.json";

const VERSION: u32 = 1;

/// What the manifest knows about every file `template` wrote.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    pub version: u32,
    /// Keyed by the path relative to the scene's folder, with `/` separators.
    pub files: BTreeMap<String, Entry>,
}

impl Default for Manifest {
    fn default() -> Self {
        Manifest {
            version: VERSION,
            files: BTreeMap::new(),
        }
    }
}

/// One written file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Entry {
    /// `xxh3:` and sixteen hex digits of the bytes written (`fnv1a64:` in manifests
    /// written before December 2026, still read: [`same_content`]).
    pub hash: String,
    pub bytes: u64,
    pub width: u32,
    pub height: u32,
}

/// Where a file stands relative to what `template` last wrote.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FileState {
    /// No such file: it is written.
    Missing,
    /// Exactly what `template` wrote last time: it may be refreshed, and as a painting it
    /// is still unpainted.
    Untouched,
    /// Changed since `template` wrote it: kept unless forced, and painted.
    Edited,
    /// Not written by `template` (no entry): kept unless forced, and painted.
    Foreign,
}

impl FileState {
    /// Whether `template` may write the file without `--force`.
    pub fn writable(self) -> bool {
        matches!(self, FileState::Missing | FileState::Untouched)
    }

    /// Whether the file holds the artist's work (for a painting image: it paints).
    pub fn painted(self) -> bool {
        matches!(self, FileState::Edited | FileState::Foreign)
    }
}

impl Manifest {
    /// The manifest's path for a scene folder.
    pub fn path(scene_dir: &Path) -> PathBuf {
        scene_dir.join(FILE_NAME)
    }

    /// Reads the manifest of a scene folder; an absent manifest is an empty one.
    pub fn load(scene_dir: &Path) -> Result<Self> {
        let path = Manifest::path(scene_dir);
        let text = match std::fs::read_to_string(&path) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Manifest::default()),
            Err(e) => return Err(Error::io(&path, e)),
        };
        let manifest: Manifest = serde_json::from_str(&text).map_err(|e| {
            Error::invalid(
                path.display().to_string(),
                format!(
                    "not a paintbake template manifest ({e}); remove it, and every existing image will be kept as the artist's"
                ),
            )
        })?;
        if manifest.version != VERSION {
            return Err(Error::invalid(
                path.display().to_string(),
                format!(
                    "manifest version {} is not {VERSION}; remove it, and every existing image will be kept as the artist's",
                    manifest.version
                ),
            ));
        }
        Ok(manifest)
    }

    /// The state of the file at `key` whose current bytes are `current` (`None`: missing).
    pub fn state(&self, key: &str, current: Option<&[u8]>) -> FileState {
        match (current, self.files.get(key)) {
            (None, _) => FileState::Missing,
            (Some(_), None) => FileState::Foreign,
            (Some(bytes), Some(entry)) => {
                if entry.bytes == bytes.len() as u64 && same_content(&entry.hash, bytes) {
                    FileState::Untouched
                } else {
                    FileState::Edited
                }
            }
        }
    }

    /// Records that `bytes` (an image of `width` × `height`) were written to `key`.
    pub fn record(&mut self, key: &str, bytes: &[u8], width: u32, height: u32) {
        self.files.insert(
            key.to_string(),
            Entry {
                hash: content_hash(bytes),
                bytes: bytes.len() as u64,
                width,
                height,
            },
        );
    }

    /// The image size last written to `key`, if any.
    pub fn size_of(&self, key: &str) -> Option<(u32, u32)> {
        self.files.get(key).map(|e| (e.width, e.height))
    }

    pub fn to_json(&self) -> Vec<u8> {
        let mut bytes = serde_json::to_vec_pretty(self).expect("manifests serialise");
        bytes.push(b'\n');
        bytes
    }
}

/// The 64-bit XXH3 hash of `bytes`, as `xxh3:` and sixteen hex digits: what manifests
/// record. It detects changes, which is all the manifest needs; it is not meant to resist
/// forgery.
pub fn content_hash(bytes: &[u8]) -> String {
    format!("xxh3:{:016x}", xxhash_rust::xxh3::xxh3_64(bytes))
}

/// Whether `bytes` hash to `recorded`, a hash as a manifest holds it. Manifests written
/// before XXH3 (up to December 2026) hold 64-bit FNV-1a hashes (`fnv1a64:`), which are
/// still recognised, so upgrading paintbake never turns untouched files into edited ones.
pub fn same_content(recorded: &str, bytes: &[u8]) -> bool {
    if let Some(hex) = recorded.strip_prefix("fnv1a64:") {
        return hex == format!("{:016x}", fnv1a64(bytes));
    }
    recorded == content_hash(bytes)
}

/// The 64-bit FNV-1a hash, for manifests written before XXH3.
fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        hash ^= b as u64;
        hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
    hash
}

/// A scene-relative path as a manifest key: `/` separators, no `./` prefix.
pub fn key_of(relative: &str) -> String {
    let unified = relative.replace('\\', "/");
    unified.trim_start_matches("./").to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_follow_the_recorded_bytes() {
        let mut m = Manifest::default();
        assert_eq!(m.state("a.png", None), FileState::Missing);
        assert_eq!(m.state("a.png", Some(b"x")), FileState::Foreign);
        m.record("a.png", b"template", 4, 4);
        assert_eq!(m.state("a.png", Some(b"template")), FileState::Untouched);
        assert_eq!(m.state("a.png", Some(b"painted!")), FileState::Edited);
        assert_eq!(m.size_of("a.png"), Some((4, 4)));
        assert!(FileState::Untouched.writable() && !FileState::Edited.writable());
        assert_ne!(content_hash(b"ab"), content_hash(b"ba"));
        assert!(same_content(&content_hash(b"ab"), b"ab"));
        assert!(!same_content(&content_hash(b"ab"), b"ba"));
        assert_eq!(key_of("./paintings\\a.png"), "paintings/a.png");
    }

    /// A manifest written before XXH3 holds FNV-1a hashes; its untouched files stay
    /// untouched after an upgrade. The hashes are the FNV-1a test vectors of "foobar" and
    /// of the empty string, not values this code computed.
    #[test]
    fn manifests_with_fnv_hashes_are_still_read() {
        let json = r#"{"version": 1, "files": {
            "a.png": {"hash": "fnv1a64:85944171f73967e8", "bytes": 6, "width": 1, "height": 1},
            "b.png": {"hash": "fnv1a64:cbf29ce484222325", "bytes": 0, "width": 1, "height": 1}}}"#;
        let m: Manifest = serde_json::from_str(json).unwrap();
        assert_eq!(m.state("a.png", Some(b"foobar")), FileState::Untouched);
        assert_eq!(m.state("a.png", Some(b"foobaz")), FileState::Edited);
        assert_eq!(m.state("b.png", Some(b"")), FileState::Untouched);
        assert!(!same_content("md5:85944171f73967e8", b"foobar"));
    }
}
