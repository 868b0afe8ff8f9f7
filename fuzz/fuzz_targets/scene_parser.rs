//! Fuzzes the scene-file parser: the bytes as TOML and as JSON, the TOML round trip of
//! every scene that parses, and its validation (see `checks::scene`).

#![no_main]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;

#[path = "../checks.rs"]
mod checks;

/// A scratch folder with the stand-in files the seeds name, made once per process.
fn scene_dir() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("paintbake-fuzz-{}", std::process::id()));
        checks::write_scene_files(&dir);
        dir
    })
}

fuzz_target!(|data: &[u8]| checks::scene(data, scene_dir()));
