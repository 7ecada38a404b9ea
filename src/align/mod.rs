//! `align`: rigid registration of point sets (ICP), for placing scanned meshes in a scene.
//! Stands beside the render pipeline; the scene loader uses it for `align_to`.
//!
//! - `points.rs`: point sets from OBJ, PLY (ASCII, binary little-endian), glTF and `.npy`.
//! - `kdtree.rs`: nearest-neighbour queries (kiddo's immutable kd-tree), parallel with rayon.
//! - `icp.rs`: point-to-point (Besl-McKay with the SVD/Kabsch step), point-to-plane,
//!   trimmed ICP, coarse-to-fine subsampling, normal estimation.

pub mod icp;
pub mod kdtree;
pub mod points;

pub use icp::{IcpOptions, IcpResult, Method, icp};
