//! paintbake: bakes painted lighting into texture atlases and glTF.
//!
//! An implementation of Grimm and Kowalski, "Painting Lighting and Viewing Effects": an
//! artist paints an object at several shade values and from several views; paintbake
//! resamples the paintings into per-shade-value atlases of the mesh (BVH ray casts decide
//! visibility), blends them, and writes the artist's own glTF document back with the
//! atlases added: one texture set per painted material in the `PAINTBAKE_painted_shading`
//! extension. See ARCHITECTURE.md for the map.
//!
//! Modules follow the data flow: [`scene`] and [`document`] read the inputs, [`mesh`]
//! poses the asset as a viewer shows it, [`atlas`] gives each painted material its atlas
//! and texels, [`visibility`] decides what each [`painting`] sees through its [`camera`],
//! [`bake`] blends, [`export`] edits the document, [`baker`] strings the core together and
//! [`pipeline`] adds the file IO. `demo` builds the built-in scene in code (with `accuracy`,
//! `bench` and `scale`, behind the `tools` feature, which the CLI turns on), and
//! [`workflow`] is the artist's loop around the bake: `init`, `template` and `coverage`.
//!
//! A bake in memory, from a mesh and a painting to the baked document:
//!
//! ```
//! use glam::{Vec2, Vec3, Vec4};
//! use paintbake::bake::PaintingRole;
//! use paintbake::camera::{Camera, Projection};
//! use paintbake::document::Document;
//! use paintbake::imaging::LinearImage;
//! use paintbake::mesh::Mesh;
//! use paintbake::painting::PaintingImages;
//! use paintbake::visibility::View;
//! use paintbake::{BakeSettings, Painting, bake_document};
//!
//! // A unit quad facing +Z with its own UVs, as an artist's file would bring it.
//! let quad = Mesh::single(
//!     "quad",
//!     vec![Vec3::new(-0.5, -0.5, 0.0), Vec3::new(0.5, -0.5, 0.0), Vec3::new(0.5, 0.5, 0.0), Vec3::new(-0.5, 0.5, 0.0)],
//!     vec![0, 1, 2, 0, 2, 3],
//!     Some(vec![Vec2::new(0.0, 1.0), Vec2::new(1.0, 1.0), Vec2::new(1.0, 0.0), Vec2::new(0.0, 0.0)]),
//! );
//! let glb = paintbake::export::mesh_glb(&quad)?;
//! let document = Document::from_bytes(&glb, "quad.glb".as_ref(), &mut |_| unreachable!())?;
//!
//! // One painting from the front, lit red and dark blue.
//! let camera = Camera::new(Vec3::Z * 2.0, Vec3::ZERO, Vec3::Y, Projection::Orthographic { height: 1.2 }, 1.0)
//!     .expect("a valid camera");
//! let image = |c: Vec4| LinearImage::filled(32, 32, c);
//! let painting = Painting {
//!     name: "front".into(),
//!     role: PaintingRole::Base,
//!     view: View { camera, width: 32, height: 32, layer: 0, occlusion: true },
//!     images: PaintingImages::from_images(
//!         vec![(0.0, image(Vec4::new(0.0, 0.0, 0.2, 1.0))), (1.0, image(Vec4::new(0.8, 0.1, 0.1, 1.0)))],
//!         None,
//!     ),
//! };
//! let settings = BakeSettings { resolution: 64, ..BakeSettings::default() };
//! let baked = bake_document(&document, &[painting], &settings, &|_| {})?;
//!
//! // One painted material (the quad had none, so it gets one) with two shade levels...
//! let material = &baked.materials[0];
//! assert_eq!(material.baked.levels.len(), 2);
//! assert!(material.baked.stats.coverage > 0.99);
//! // ...and the document is the input with the extension added.
//! let ext = &baked.edited.json["materials"][0]["extensions"]["PAINTBAKE_painted_shading"];
//! assert_eq!(ext["shadeLevels"].as_array().unwrap().len(), 2);
//! assert_eq!(baked.edited.json["nodes"], document.json["nodes"]);
//! # Ok::<(), paintbake::Error>(())
//! ```

#[cfg(feature = "tools")]
pub mod accuracy;
pub mod arccos;
pub mod asset;
pub mod atlas;
pub mod bake;
pub mod baker;
#[cfg(feature = "tools")]
pub mod bench;
pub mod bump;
pub mod camera;
// The demo's shapes also serve the library's own unit tests.
#[cfg(any(test, feature = "tools"))]
pub mod demo;
pub mod diff;
pub mod document;
pub mod error;
pub mod export;
pub mod extension;
pub mod imaging;
pub mod io;
pub mod ktx2;
pub mod limits;
pub mod mesh;
pub mod mips;
pub mod painting;
pub mod pipeline;
pub mod render;
pub mod sampling;
#[cfg(feature = "tools")]
pub mod scale;
pub mod scene;
pub mod shading;
#[cfg(test)]
mod testkit;
pub mod visibility;
pub mod workflow;

pub use baker::{BakeSettings, Painting, bake_document};
pub use error::{Error, Result};
