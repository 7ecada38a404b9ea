//! bake: an offline batch renderer and animation baker.
//!
//! Data flows one way, one module per stage (docs/architecture.md):
//! `io` (the loader: TOML scenes, glTF, OBJ; only the command line imports it) → `model`
//! (the plain data every stage shares) → `eval` (the pose at time t: animation, IK; the world
//! at time t) → `rig` (skinning, blend shapes) → `render` (accelerator, camera, lights,
//! materials, integrator, film) → `post` (image passes) → `output` (PNG / EXR, exporters).
//! `bake` drives the frame loop, `cli` the command line, `bench` the benchmarks, `compare`
//! the image metrics of the golden tests.

pub mod align;
pub mod anim;
pub(crate) mod bake;
pub(crate) mod bench;
pub mod cli;
pub mod compare;
pub mod eval;
pub mod farm;
pub mod frames;
pub mod io;
pub mod math;
pub mod model;
pub mod output;
mod par;
pub mod post;
pub mod render;
pub mod rig;
pub(crate) mod simd;
mod suggest;
