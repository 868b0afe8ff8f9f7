//! Fuzzes the glTF loader with the bytes as a .glb or .gltf from memory, then the bake's
//! first steps on what it loads (see `checks::mesh`).

#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../checks.rs"]
mod checks;

fuzz_target!(|data: &[u8]| checks::mesh(data));
