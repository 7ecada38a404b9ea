//! `align`: rigid registration of point sets (ICP), for placing scanned meshes in a scene.
//! Stands beside the render pipeline: `bake align` runs it on two files, and a scene's
//! `align_to` objects are placed with it after loading (`place.rs`). The point sets come
//! from the loader (`io::points`).
//!
//! - `kdtree.rs`: nearest-neighbour queries (kiddo's immutable kd-tree), parallel with rayon.
//! - `icp.rs`: point-to-point (Besl-McKay with the SVD/Kabsch step), point-to-plane,
//!   trimmed ICP, coarse-to-fine subsampling, normal estimation.

mod icp;
pub(crate) mod kdtree;
pub mod place;

pub use icp::{IcpError, IcpOptions, IcpResult, IterationStats, Method, icp};
