//! Lanes: arithmetic written once over a lane type `F: Real` that is either one `f32` (the
//! width-1 instantiation, any CPU) or eight f32 in an AVX2 register (`x8::F8`), as Mitsuba 3
//! writes its integrators over a `Float` that is a scalar or a SIMD array. The path tracer,
//! its BSDFs, lights and warps are generic over it.
//!
//! The invariant every implementation keeps: lane j of an operation is the IEEE operation of
//! the width-1 type on lane j's operands (no fused multiply-adds, comparisons with Rust's NaN
//! rules, `max`/`min` as `a > b ? a : b` / `a < b ? a : b`), so a frame renders the same bits
//! at every width. Branches on a lane's value become masks and `select`; code that must load
//! per lane (a texel, a tree) goes a lane at a time through `to_array` / `from_array`.
//!
//! Lane arrays are always 8 long (`MAX`); the width-1 type uses element 0.

use std::ops::{Add, BitAnd, BitOr, BitXor, Div, Mul, Neg, Not, Sub};

use glam::Vec3;

/// The most lanes any width has.
pub const MAX: usize = 8;

/// A lane mask: true or false per lane.
pub trait Mask:
    Copy + BitAnd<Output = Self> + BitOr<Output = Self> + BitXor<Output = Self> + Not<Output = Self> + 'static
{
    /// The bits of every lane.
    const ALL: u32;

    fn splat(b: bool) -> Self;
    /// Lane j at bit j.
    fn bits(self) -> u32;
    fn from_bits(b: u32) -> Self;

    #[inline(always)]
    fn any(self) -> bool {
        self.bits() != 0
    }

    #[inline(always)]
    fn none(self) -> bool {
        self.bits() == 0
    }

    /// Lane j's value.
    #[inline(always)]
    fn lane(self, j: usize) -> bool {
        self.bits() >> j & 1 != 0
    }

    /// `==` of two masks, lane by lane.
    #[inline(always)]
    fn same(self, b: Self) -> Self {
        !(self ^ b)
    }
}

/// A lane type: one f32, or several (see the module's invariant).
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Send
    + Sync
    + 'static
{
    type M: Mask;
    /// The number of lanes.
    const W: usize;
    fn splat(v: f32) -> Self;
    /// Lanes from an array (lane j = a[j]).
    fn from_array(a: &[f32; MAX]) -> Self;
    /// The lanes as an array (past W: 0).
    fn to_array(self) -> [f32; MAX];

    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    /// `if self > b { self } else { b }` (glam's `max`; a NaN `self` gives `b`).
    fn max(self, b: Self) -> Self;
    /// `if self < b { self } else { b }`.
    fn min(self, b: Self) -> Self;
    /// The largest integer not above the value (exact).
    fn floor(self) -> Self;
    /// The magnitude of `self` with the sign bit of `sign`.
    fn copysign(self, sign: Self) -> Self;
    fn lt(self, b: Self) -> Self::M;
    fn le(self, b: Self) -> Self::M;
    fn gt(self, b: Self) -> Self::M;
    fn ge(self, b: Self) -> Self::M;
    fn eq(self, b: Self) -> Self::M;
    /// `!=` as Rust has it: true where either is NaN.
    fn ne(self, b: Self) -> Self::M;
    fn is_nan(self) -> Self::M;
    fn is_finite(self) -> Self::M;
    /// `if m { a } else { b }`, per lane.
    fn select(m: Self::M, a: Self, b: Self) -> Self;
    /// `x as i32 as f32` for |x| below 2³¹ (truncation towards zero).
    fn trunc(self) -> Self;
    /// The float whose bits are `self`'s plus `n as i32` (n's magnitude below 2³¹; a NaN `n`
    /// adds 0), `self`'s sign deciding the direction: moved away from zero for a positive `n`.
    /// What `offset_ray_origin` needs.
    fn add_ulps(self, n: Self) -> Self;

    #[inline(always)]
    fn zero() -> Self {
        Self::splat(0.0)
    }

    #[inline(always)]
    fn one() -> Self {
        Self::splat(1.0)
    }

    /// Lane j of the value.
    #[inline(always)]
    fn lane(self, j: usize) -> f32 {
        self.to_array()[j]
    }

    /// Lanes from `f(j)`, a lane at a time.
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f32) -> Self {
        let mut a = [0f32; MAX];
        for (j, e) in a.iter_mut().enumerate().take(Self::W) {
            *e = f(j);
        }
        Self::from_array(&a)
    }

    /// `clamp(lo, hi)` as `max` then `min` (for lo <= hi: a NaN lane gives `hi`).
    #[inline(always)]
    fn clamp(self, lo: Self, hi: Self) -> Self {
        self.max(lo).min(hi)
    }
}

/// The lanes of a mask set (lane indices in increasing order).
#[inline(always)]
pub fn lanes_of(bits: u32) -> impl Iterator<Item = usize> {
    let mut b = bits;
    std::iter::from_fn(move || {
        if b == 0 {
            return None;
        }
        let j = b.trailing_zeros() as usize;
        b &= b - 1;
        Some(j)
    })
}

/// Values a mask can choose between, lane by lane.
pub trait Select<M>: Sized {
    fn select(m: M, a: Self, b: Self) -> Self;
}

impl<F: Real> Select<F::M> for F {
    #[inline(always)]
    fn select(m: F::M, a: F, b: F) -> F {
        F::select(m, a, b)
    }
}

/// Which sides of a per-lane choice some lane takes (`choose!`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sides {
    /// Every lane takes the first.
    First,
    /// Every lane takes the second.
    Second,
    Both,
}

#[inline(always)]
pub fn sides<M: Mask>(m: M) -> Sides {
    match m.bits() {
        b if b == M::ALL => Sides::First,
        0 => Sides::Second,
        _ => Sides::Both,
    }
}

/// `if m { a } else { b }` per lane, computing only the side some lane takes. A macro, not a
/// function of two closures: a closure is compiled on its own, without the AVX2 of the
/// function that calls it, and its lane operations would not inline.
macro_rules! choose {
    ($m:expr, $a:expr, $b:expr $(,)?) => {{
        let m = $m;
        match $crate::simd::lanes::sides(m) {
            $crate::simd::lanes::Sides::First => $a,
            $crate::simd::lanes::Sides::Second => $b,
            $crate::simd::lanes::Sides::Both => $crate::simd::lanes::Select::select(m, $a, $b),
        }
    }};
}
pub(crate) use choose;

/// Vectors in lane arrays, an array per component: what a lane-at-a-time gather writes (a
/// lane's three components) and a lane-at-a-time scatter reads, loaded into (or stored from)
/// `V3` lanes with one load (store) per component.
#[derive(Debug, Clone, Copy)]
pub struct Soa3 {
    pub x: [f32; MAX],
    pub y: [f32; MAX],
    pub z: [f32; MAX],
}

impl Soa3 {
    pub const ZERO: Soa3 = Soa3 { x: [0.0; MAX], y: [0.0; MAX], z: [0.0; MAX] };

    /// Every lane `v`.
    #[inline(always)]
    pub fn splat(v: Vec3) -> Soa3 {
        Soa3 { x: [v.x; MAX], y: [v.y; MAX], z: [v.z; MAX] }
    }

    #[inline(always)]
    pub fn set(&mut self, j: usize, v: Vec3) {
        (self.x[j], self.y[j], self.z[j]) = (v.x, v.y, v.z);
    }

    #[inline(always)]
    pub fn get(&self, j: usize) -> Vec3 {
        Vec3::new(self.x[j], self.y[j], self.z[j])
    }

    #[inline(always)]
    pub fn load<F: Real>(&self) -> V3<F> {
        V3 { x: F::from_array(&self.x), y: F::from_array(&self.y), z: F::from_array(&self.z) }
    }
}

/// Three lanes of vectors, a lane type per component (`V3<f32>` is a `glam::Vec3` whose
/// operations are glam's, operation for operation).
#[derive(Debug, Clone, Copy, Default)]
pub struct V3<F> {
    pub x: F,
    pub y: F,
    pub z: F,
}

impl<F: Real> V3<F> {
    #[inline(always)]
    pub fn new(x: F, y: F, z: F) -> Self {
        V3 { x, y, z }
    }

    #[inline(always)]
    pub fn zero() -> Self {
        Self::splat(Vec3::ZERO)
    }

    /// Every lane `v`.
    #[inline(always)]
    pub fn splat(v: Vec3) -> Self {
        V3 { x: F::splat(v.x), y: F::splat(v.y), z: F::splat(v.z) }
    }

    /// Lane j = a[j].
    #[inline(always)]
    pub fn from_lanes(a: &[Vec3; MAX]) -> Self {
        V3 { x: F::from_fn(|j| a[j].x), y: F::from_fn(|j| a[j].y), z: F::from_fn(|j| a[j].z) }
    }

    /// Lanes from `f(j)`, a lane at a time.
    #[inline(always)]
    pub fn from_fn(mut f: impl FnMut(usize) -> Vec3) -> Self {
        let mut a = [Vec3::ZERO; MAX];
        for (j, e) in a.iter_mut().enumerate().take(F::W) {
            *e = f(j);
        }
        Self::from_lanes(&a)
    }

    /// The lanes as vectors (past W: zero).
    #[inline(always)]
    pub fn lanes(self) -> [Vec3; MAX] {
        let s = self.soa();
        std::array::from_fn(|j| s.get(j))
    }

    /// The lanes in lane arrays (past W: zero).
    #[inline(always)]
    pub fn soa(self) -> Soa3 {
        Soa3 { x: self.x.to_array(), y: self.y.to_array(), z: self.z.to_array() }
    }

    /// Lane j.
    #[inline(always)]
    pub fn lane(self, j: usize) -> Vec3 {
        Vec3::new(self.x.lane(j), self.y.lane(j), self.z.lane(j))
    }

    #[inline(always)]
    pub fn dot(self, b: Self) -> F {
        self.x * b.x + self.y * b.y + self.z * b.z
    }

    #[inline(always)]
    pub fn cross(self, b: Self) -> Self {
        V3 { x: self.y * b.z - b.y * self.z, y: self.z * b.x - b.z * self.x, z: self.x * b.y - b.x * self.y }
    }

    #[inline(always)]
    pub fn length_squared(self) -> F {
        self.dot(self)
    }

    #[inline(always)]
    pub fn length(self) -> F {
        self.dot(self).sqrt()
    }

    /// glam's `normalize`: times 1 / length.
    #[inline(always)]
    pub fn normalize(self) -> Self {
        self * (F::one() / self.length())
    }

    /// glam's `normalize_or_zero`.
    #[inline(always)]
    pub fn normalize_or_zero(self) -> Self {
        let rcp = F::one() / self.length();
        let ok = rcp.is_finite() & rcp.gt(F::zero());
        Self::select(ok, self * rcp, Self::zero())
    }

    /// glam's `max_element`: max(max(x, y), z) with `a > b ? a : b`.
    #[inline(always)]
    pub fn max_element(self) -> F {
        self.x.max(self.y).max(self.z)
    }

    /// Component-wise `max`.
    #[inline(always)]
    pub fn max(self, b: Self) -> Self {
        V3 { x: self.x.max(b.x), y: self.y.max(b.y), z: self.z.max(b.z) }
    }

    /// glam's `== Vec3::ZERO`.
    #[inline(always)]
    pub fn is_zero(self) -> F::M {
        let z = F::zero();
        self.x.eq(z) & self.y.eq(z) & self.z.eq(z)
    }

    #[inline(always)]
    pub fn is_nan(self) -> F::M {
        self.x.is_nan() | self.y.is_nan() | self.z.is_nan()
    }

    #[inline(always)]
    pub fn is_finite(self) -> F::M {
        self.x.is_finite() & self.y.is_finite() & self.z.is_finite()
    }

    #[inline(always)]
    pub fn select(m: F::M, a: Self, b: Self) -> Self {
        V3 { x: F::select(m, a.x, b.x), y: F::select(m, a.y, b.y), z: F::select(m, a.z, b.z) }
    }
}

impl<F: Real> Select<F::M> for V3<F> {
    #[inline(always)]
    fn select(m: F::M, a: Self, b: Self) -> Self {
        V3::select(m, a, b)
    }
}

impl<M: Copy, A: Select<M>, B: Select<M>> Select<M> for (A, B) {
    #[inline(always)]
    fn select(m: M, a: Self, b: Self) -> Self {
        (A::select(m, a.0, b.0), B::select(m, a.1, b.1))
    }
}

impl<F: Real> Add for V3<F> {
    type Output = Self;
    #[inline(always)]
    fn add(self, b: Self) -> Self {
        V3 { x: self.x + b.x, y: self.y + b.y, z: self.z + b.z }
    }
}

impl<F: Real> Sub for V3<F> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, b: Self) -> Self {
        V3 { x: self.x - b.x, y: self.y - b.y, z: self.z - b.z }
    }
}

impl<F: Real> Neg for V3<F> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        V3 { x: -self.x, y: -self.y, z: -self.z }
    }
}

/// Component by component.
impl<F: Real> Mul for V3<F> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, b: Self) -> Self {
        V3 { x: self.x * b.x, y: self.y * b.y, z: self.z * b.z }
    }
}

/// Component by component.
impl<F: Real> Div for V3<F> {
    type Output = Self;
    #[inline(always)]
    fn div(self, b: Self) -> Self {
        V3 { x: self.x / b.x, y: self.y / b.y, z: self.z / b.z }
    }
}

/// Every component times the lane's scalar (glam's `Vec3 * f32`).
impl<F: Real> Mul<F> for V3<F> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, s: F) -> Self {
        V3 { x: self.x * s, y: self.y * s, z: self.z * s }
    }
}

/// Every component divided by the lane's scalar (glam's `Vec3 / f32`).
impl<F: Real> Div<F> for V3<F> {
    type Output = Self;
    #[inline(always)]
    fn div(self, s: F) -> Self {
        V3 { x: self.x / s, y: self.y / s, z: self.z / s }
    }
}

impl From<Vec3> for V3<f32> {
    #[inline(always)]
    fn from(v: Vec3) -> Self {
        V3 { x: v.x, y: v.y, z: v.z }
    }
}

impl From<V3<f32>> for Vec3 {
    #[inline(always)]
    fn from(v: V3<f32>) -> Self {
        Vec3::new(v.x, v.y, v.z)
    }
}

impl Mask for bool {
    const ALL: u32 = 1;

    #[inline(always)]
    fn splat(b: bool) -> bool {
        b
    }
    #[inline(always)]
    fn bits(self) -> u32 {
        self as u32
    }
    #[inline(always)]
    fn from_bits(b: u32) -> bool {
        b & 1 != 0
    }
}

/// One lane: the width-1 instantiation, the reference every wider type equals lane by lane.
impl Real for f32 {
    type M = bool;
    const W: usize = 1;

    #[inline(always)]
    fn splat(v: f32) -> f32 {
        v
    }
    #[inline(always)]
    fn from_array(a: &[f32; MAX]) -> f32 {
        a[0]
    }
    #[inline(always)]
    fn to_array(self) -> [f32; MAX] {
        let mut a = [0.0; MAX];
        a[0] = self;
        a
    }
    #[inline(always)]
    fn sqrt(self) -> f32 {
        f32::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> f32 {
        f32::abs(self)
    }
    #[inline(always)]
    fn max(self, b: f32) -> f32 {
        if self > b { self } else { b }
    }
    #[inline(always)]
    fn min(self, b: f32) -> f32 {
        if self < b { self } else { b }
    }
    #[inline(always)]
    fn floor(self) -> f32 {
        // Without SSE4.1 `f32::floor` is a libm call: truncate, then step down where that
        // went up (negative non-integers). Beyond 2²³ every f32 is an integer already.
        if self.abs() < 8_388_608.0 {
            // (The sign kept for zeros: floor(-0.0) is -0.0, as roundps gives it.)
            let t = (self as i32 as f32).copysign(self);
            if t > self { t - 1.0 } else { t }
        } else {
            self
        }
    }
    #[inline(always)]
    fn copysign(self, sign: f32) -> f32 {
        f32::copysign(self, sign)
    }
    #[inline(always)]
    fn lt(self, b: f32) -> bool {
        self < b
    }
    #[inline(always)]
    fn le(self, b: f32) -> bool {
        self <= b
    }
    #[inline(always)]
    fn gt(self, b: f32) -> bool {
        self > b
    }
    #[inline(always)]
    fn ge(self, b: f32) -> bool {
        self >= b
    }
    #[inline(always)]
    fn eq(self, b: f32) -> bool {
        self == b
    }
    #[inline(always)]
    fn ne(self, b: f32) -> bool {
        self != b
    }
    #[inline(always)]
    fn is_nan(self) -> bool {
        f32::is_nan(self)
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        self.abs() < f32::INFINITY
    }
    #[inline(always)]
    fn select(m: bool, a: f32, b: f32) -> f32 {
        if m { a } else { b }
    }
    #[inline(always)]
    fn trunc(self) -> f32 {
        self as i32 as f32
    }
    #[inline(always)]
    fn add_ulps(self, n: f32) -> f32 {
        let of = n as i32;
        let bits = self.to_bits() as i32;
        f32::from_bits(bits.wrapping_add(if self < 0.0 { of.wrapping_neg() } else { of }) as u32)
    }
}

/// `accel::offset_ray_origin` in lanes: the point moved off the surface along `n` by a few
/// ULPs (or a fixed amount near the origin).
#[inline(always)]
pub fn offset_ray_origin<F: Real>(p: V3<F>, n: V3<F>) -> V3<F> {
    const ORIGIN: f32 = 1.0 / 32.0;
    const FLOAT_SCALE: f32 = 1.0 / 65536.0;
    const INT_SCALE: f32 = 256.0;
    #[inline(always)]
    fn axis<F: Real>(p: F, n: F) -> F {
        let moved = p.add_ulps(n * F::splat(INT_SCALE));
        F::select(p.abs().lt(F::splat(ORIGIN)), p + F::splat(FLOAT_SCALE) * n, moved)
    }
    V3 { x: axis(p.x, n.x), y: axis(p.y, n.y), z: axis(p.z, n.z) }
}

/// The power heuristic (β = 2) for the density `a` of the technique used against `b`'s.
#[inline(always)]
pub fn power_heuristic<F: Real>(a: F, b: F) -> F {
    let (a2, b2) = (a * a, b * b);
    let s = a2 + b2;
    F::select(s.gt(F::zero()), a2 / s, F::zero())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scalar_floor_is_exact() {
        for x in [-2.5f32, -2.0, -0.5, -0.0, 0.0, 0.3, 1.0, 1.7, 8_388_607.5, -8_388_607.5, 1e9, -1e9] {
            assert_eq!(Real::floor(x), x.floor(), "{x}");
        }
    }

    #[test]
    fn add_ulps_moves_away_from_zero_for_positive_counts() {
        assert_eq!(1.0f32.add_ulps(1.0), f32::from_bits(1.0f32.to_bits() + 1));
        assert_eq!((-1.0f32).add_ulps(1.0), f32::from_bits((-1.0f32).to_bits() - 1));
        assert_eq!(1.0f32.add_ulps(f32::NAN), 1.0);
    }

    #[test]
    fn choose_takes_one_side_when_every_lane_does() {
        let (mut a, mut b) = (0, 0);
        let side = |n: &mut u32, v: f32| {
            *n += 1;
            v
        };
        let v: f32 = choose!(true, side(&mut a, 1.0), side(&mut b, 2.0));
        assert_eq!((v, a, b), (1.0, 1, 0));
        let v: f32 = choose!(false, side(&mut a, 1.0), side(&mut b, 2.0));
        assert_eq!((v, a, b), (2.0, 1, 1));
    }
}
