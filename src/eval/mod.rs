//! Evaluation: the scene at a time t. `pose.rs` evaluates the animation and solves IK;
//! `world.rs` deforms the meshes for that pose and flattens them into the world-space
//! triangles, materials, camera and lights the renderer takes; `framing.rs` places a camera
//! on the animated bounds (the default scene of a `.glb`); `instancing.rs` decides which
//! objects are placed as instances of a shared mesh instead, and holds their placements.

pub(crate) mod framing;
pub mod instancing;
pub mod pose;
pub mod world;

pub use pose::pose;
pub use world::{ATTR_NORMALS, ATTR_TANGENTS, ATTR_UV0, ATTR_UV1, World, WorldTriangle};
