//! Math the stages share: rotations (Euler orders, Rodrigues, quaternions, slerp, nlerp,
//! Squad), cubic Bézier curves with arc-length parameterisation, CSS-style easing, Hermite
//! splines (all in f64: animation is evaluated in double precision and narrowed to f32 only
//! when world geometry is built), and the sRGB transfer functions.

pub mod bezier;
pub mod rotation;
pub(crate) mod srgb;
pub(crate) mod trig;
