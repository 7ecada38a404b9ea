//! The loader: scene files and the files they reference in, [`crate::model::Scene`] out.
//! Only the command line imports it; every later stage takes the model.
//!
//! - `toml/`: the TOML scene format, validated with `file:line:column` errors;
//! - `gltf/`: glTF 2.0 import (nodes, clips, materials, primitives, skins);
//! - `obj.rs`: Wavefront OBJ through tobj; `shapes.rs`: built-in shapes;
//! - `points.rs`: point sets (OBJ, PLY, glTF, .npy) for registration;
//! - `usd/`: USD (`.usda`, `.usdc`, `.usdz`) through openusd;
//! - `default_scene.rs`: the scene around a `.glb` given in place of a scene file;
//! - `error.rs`: the located error type.

pub(crate) mod default_scene;
mod error;
pub mod gltf;
pub mod guard;
pub(crate) mod images;
pub(crate) mod obj;
pub mod points;
pub(crate) mod shapes;
pub(crate) mod tangents;
mod toml;
pub mod usd;

use std::path::Path;

pub use error::SceneError;
pub use toml::{load_scene, load_scene_str};

/// Whether a path names a glTF file (`.glb` or `.gltf`, any case): the one such check.
pub fn is_gltf(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("glb") || e.eq_ignore_ascii_case("gltf"))
}
