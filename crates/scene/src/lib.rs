//! Scene input: the TOML scene file, mesh loaders (OBJ, OBJ.gz, PLY ascii and binary), lights
//! and the camera.
//!
//! Triangle indexing (stable, documented): the faces of each mesh in file order, meshes
//! concatenated in the order listed, each polygon fan-split `(v0, vk, vk+1)`. Degenerate
//! triangles keep their index (the engine ignores them as occluders and shades them as
//! receivers with the query's normal).
//!
//! A light emits into the half-space that `(v1 − v0) × (v2 − v0)` points to.
//!
//! Every error names the file and the line (or element) it comes from.

pub mod error;
pub mod gltf;
pub mod mesh;
pub mod mitsuba;
pub mod mtl;
pub mod npz;
pub mod obj;
pub mod ply;
pub mod scene;

pub use error::SceneError;
pub use mesh::Mesh;
pub use scene::{AoSettings, Camera, Light, Scene, DEFAULT_HEMISPHERE_RINGS};
