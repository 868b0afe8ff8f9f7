//! The depth pre-pass against per-texel ray casts (issue 6: "must agree with the ray casts
//! on at least 99.9% of texels"), on the demo vase, whose handles occlude the body from
//! most views and whose layer-1 views peel them.

use paintbake::demo::{DemoOptions, write_demo};
use paintbake::pipeline::views_of;
use paintbake::scene::Scene;
use paintbake::visibility::{ViewVisibility, VisibilityMethod};

use paintbake_tests::paths::scratch_dir;
use paintbake_tests::scenes::bake_default;

#[test]
fn the_depth_prepass_agrees_with_ray_casts() {
    let dir = scratch_dir("prepass");
    let options = DemoOptions {
        resolution: 512,
        painting_size: 384,
        ..DemoOptions::small()
    };
    let scene_path = write_demo(&dir, &options).unwrap();
    let outcome = bake_default(&scene_path, &dir.join("vase.glb")).unwrap();
    let scene = Scene::load(&scene_path).unwrap();
    let views = views_of(&scene).unwrap();
    let geometry = outcome.mesh.world();
    let bvh = &outcome.bvh;
    let texels = &outcome.texels().texels;
    let (mut differ, mut seen_either, mut taps_differ) = (0usize, 0usize, 0usize);
    let (mut rays_reference, mut rays_prepass) = (0u64, 0u64);
    for (painting, view) in scene.spec.paintings.iter().zip(&views) {
        let before = bvh.rays_cast();
        let reference = ViewVisibility::new(bvh, &geometry, view, VisibilityMethod::RayCast)
            .sights(bvh, &geometry, texels);
        let middle = bvh.rays_cast();
        let prepass = ViewVisibility::new(bvh, &geometry, view, VisibilityMethod::DepthPrepass)
            .sights(bvh, &geometry, texels);
        rays_reference += middle - before;
        rays_prepass += bvh.rays_cast() - middle;
        let mut view_differ = 0;
        let (mut only_reference, mut only_prepass) = (0, 0);
        let mut view_seen = 0;
        for (a, b) in reference.iter().zip(&prepass) {
            if a.is_some() || b.is_some() {
                view_seen += 1;
            }
            match (a, b) {
                (Some(a), Some(b)) => taps_differ += (a.taps != b.taps) as usize,
                (None, None) => {}
                (Some(_), None) => {
                    view_differ += 1;
                    only_reference += 1
                }
                (None, Some(_)) => {
                    view_differ += 1;
                    only_prepass += 1
                }
            }
        }
        println!(
            "  {:<28} layer {}: {view_differ:>5} of {view_seen:>6} seen texels differ ({:.4}%; {only_reference} only by rays, {only_prepass} only by the pre-pass)",
            painting.name,
            view.layer,
            100.0 * view_differ as f64 / view_seen.max(1) as f64
        );
        differ += view_differ;
        seen_either += view_seen;
    }
    let agreement = 1.0 - differ as f64 / seen_either as f64;
    println!(
        "pre-pass vs ray casts: {differ} of {seen_either} texel sights differ, agreement {:.4}%; \
         tap masks differ on {taps_differ}; rays {rays_prepass} vs {rays_reference} ({:.1}%)",
        100.0 * agreement,
        100.0 * rays_prepass as f64 / rays_reference as f64
    );
    assert!(seen_either > 100_000, "the views see {seen_either} texels");
    // Measured: 111 of 837,407 sights differ (99.987%), with 38,328 rays against the
    // reference's 2,968,785 (1.3%). Issue 6 asked for 99.9%; the bounds sit near what
    // is reached, so that a pre-pass that lets more slip through, or casts more rays, fails.
    assert!(
        agreement >= 0.9998,
        "agreement {:.4}% is below 99.98%",
        100.0 * agreement
    );
    assert!(
        rays_prepass * 50 < rays_reference,
        "the pre-pass cast {rays_prepass} rays, the reference {rays_reference} (2% allowed)"
    );
}
