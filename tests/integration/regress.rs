//! Golden atlases: a small scene baked and compared, atlas by atlas, with the bake
//! committed in `testdata/golden/`, the way a studio's regression suite uses `paintbake
//! diff` (docs/regression.md).
//!
//! A change that moves any texel the paintings cover by more than the tolerance fails here
//! with the material, the level and the figures. When the change is intended, bless the new
//! atlases with `UPDATE_EXPECT=1 cargo test --release -p paintbake-tests --test integration
//! -- regress::` (as rust-analyzer's expect tests do) and commit `testdata/golden/`.

use std::path::PathBuf;

use paintbake::demo::{DemoOptions, write_demo};
use paintbake::diff::{DiffOptions, diff_files};

use paintbake_tests::paths::{scratch_dir, workspace_root};
use paintbake_tests::scenes::bake_default;

/// The golden scene: the demo vase at 96² paintings and a 128² atlas, with its far level
/// and side pattern, so every kind of atlas (shade levels, custom mips, view paintings,
/// coverage) is in the file, small enough to commit (150 KB).
fn golden_options() -> DemoOptions {
    DemoOptions {
        painting_size: 96,
        resolution: 128,
        segments: 32,
        ..Default::default()
    }
}

fn golden_path() -> PathBuf {
    workspace_root().join("testdata/golden/vase.glb")
}

#[test]
fn the_bake_matches_its_golden_atlases() {
    let dir = scratch_dir("regress");
    let scene = write_demo(&dir, &golden_options()).expect("the golden scene is written");
    let baked = dir.join("vase.glb");
    bake_default(&scene, &baked).expect("the golden scene bakes");
    let golden = golden_path();
    if std::env::var_os("UPDATE_EXPECT").is_some() {
        std::fs::create_dir_all(golden.parent().unwrap()).unwrap();
        std::fs::copy(&baked, &golden).unwrap();
        eprintln!("blessed {}", golden.display());
        return;
    }
    assert!(
        golden.is_file(),
        "{} is missing: bless it with UPDATE_EXPECT=1 cargo test --release -p paintbake-tests --test integration -- regress::",
        golden.display()
    );
    let options = DiffOptions {
        flip: false,
        structure: true,
        ..Default::default()
    };
    let report = diff_files(&golden, &baked, &options).expect("the files compare");
    println!("{}", report.summary());
    assert!(
        report.passed(),
        "the bake moved away from its golden atlases (if intended, bless with UPDATE_EXPECT=1):\n{}",
        report.summary()
    );
    // The comparison can fail: against a bake without the side pattern, whose view
    // painting's atlases are then on one side only.
    let other = scratch_dir("regress_other");
    let scene = write_demo(
        &other,
        &DemoOptions {
            side_pattern: false,
            ..golden_options()
        },
    )
    .unwrap();
    bake_default(&scene, &other.join("vase.glb")).unwrap();
    let changed = diff_files(&golden, &other.join("vase.glb"), &options).unwrap();
    assert!(
        !changed.passed(),
        "a bake without the side pattern differs from the golden"
    );
}
