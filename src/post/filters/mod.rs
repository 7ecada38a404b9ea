//! Gaussian and bilateral filters, OpenCV-compatible.
//!
//! - `kernel.rs`: tap counts and taps, the bilateral window;
//! - `pad.rs`: REFLECT_101 padding into planes;
//! - `separable.rs`: the Gaussian (separable convolution);
//! - `bilateral_u8.rs`, `bilateral_f32.rs`: the bilateral and joint bilateral filters;
//! - `fastexp.rs`: the exponentials their weights use.
//!
//! Every vectorised loop runs at the level `crate::simd` chose: with AVX-512 where it has an
//! AVX-512 form, else compiled again for AVX2 and FMA (the same operations, so the same
//! output), else portable.

mod bilateral_f32;
mod bilateral_u8;
mod fastexp;
mod kernel;
mod pad;
mod separable;
#[cfg(test)]
mod tests;

pub use bilateral_f32::{bilateral_f32, joint_bilateral};
pub use bilateral_u8::bilateral_u8;
pub(super) use fastexp::exp_neg;
pub use kernel::{gaussian_kernel, gaussian_kernel_fixed, gaussian_ksize};
pub use separable::{gaussian_f32, gaussian_u8};
