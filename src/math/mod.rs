//! Math the animation stages share: rotations (Euler orders, Rodrigues, quaternions, slerp,
//! nlerp, Squad), cubic Bézier curves with arc-length parameterisation, CSS-style easing,
//! Hermite splines, and homogeneous 2D/3D helpers. All in f64: animation is evaluated in
//! double precision and narrowed to f32 only when world geometry is built.

pub mod bezier;
pub mod homogeneous;
pub mod rotation;
