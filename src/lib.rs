//! bake: an offline batch renderer and animation baker.
//!
//! Data flows one way, one module per stage:
//! `scene` (parse, validate, import) → `anim` (evaluate at time t) → `rig` (IK, blend
//! shapes, skinning) → `world` (flatten to world-space triangles for a frame) → `render` (BVH, camera, lights, integrator, film) → `output` (PNG / EXR).
//! `bake` drives the frame loop, `cli` the command line, `bench` the benchmarks,
//! `compare` the image metrics used by golden tests.

pub mod align;
pub mod anim;
pub mod bake;
pub mod bench;
pub mod cli;
pub mod compare;
pub mod farm;
pub mod frames;
pub mod math;
pub mod output;
pub mod post;
pub mod render;
pub mod rig;
pub mod scene;
pub mod world;
