//! Eight f32 lanes in an AVX2 register, and vectors and masks of them, for the lanes of
//! `lanes/mod.rs`. Each operation is the IEEE operation the scalar path does (no fused
//! multiply-adds, comparisons with Rust's NaN rules, `max` as glam's `a > b ? a : b`), so
//! a lane's result is bit for bit the scalar one. The loops the compiler was left to
//! vectorise on its own came out mostly scalar (it unrolls eight iterations and then packs
//! few of them; the saturating float-to-int conversion of the ray offset alone was 555
//! instructions).
//!
//! Only `li_lanes_avx2` (compiled with AVX2 and FMA, called where the CPU has them) makes
//! these values; the operators inline into it.

#![cfg(target_arch = "x86_64")]

use std::arch::x86_64::*;

#[derive(Clone, Copy)]
pub(super) struct F8(pub(super) __m256);

/// A lane mask: all bits set (true) or clear, per lane.
#[derive(Clone, Copy)]
pub(super) struct B8(__m256);

/// Eight vectors, a register per component.
#[derive(Clone, Copy)]
pub(super) struct V3 {
    pub(super) x: F8,
    pub(super) y: F8,
    pub(super) z: F8,
}

// The functions are compiled for AVX2 and FMA (`target_feature`), so that the intrinsics
// inline into them, and they into `li_lanes_avx2`. The operators cannot carry the attribute:
// their `unsafe` blocks rely on values of these types being made only by the functions here,
// which run only inside `li_lanes_avx2`, on a CPU that has AVX2 and FMA.

impl F8 {
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn splat(v: f32) -> F8 {
        F8(_mm256_set1_ps(v))
    }

    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn load(a: &[f32; 8]) -> F8 {
        // SAFETY: `a` is 8 f32s, the 32 bytes an unaligned 256-bit load reads.
        F8(unsafe { _mm256_loadu_ps(a.as_ptr()) })
    }

    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn store(self, a: &mut [f32; 8]) {
        // SAFETY: `a` is 8 f32s, the 32 bytes an unaligned 256-bit store writes.
        unsafe { _mm256_storeu_ps(a.as_mut_ptr(), self.0) }
    }

    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn sqrt(self) -> F8 {
        F8(_mm256_sqrt_ps(self.0))
    }

    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn abs(self) -> F8 {
        F8(_mm256_andnot_ps(_mm256_set1_ps(-0.0), self.0))
    }

    /// `x.copysign(self)` per lane.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn sign_onto(self, x: f32) -> F8 {
        let s = _mm256_and_ps(self.0, _mm256_set1_ps(-0.0));
        F8(_mm256_or_ps(s, _mm256_set1_ps(x.abs())))
    }

    /// glam's `max`: `if a > b { a } else { b }`.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn max_gt(self, b: F8) -> F8 {
        F8(_mm256_max_ps(self.0, b.0))
    }

    /// `f32::min(self, b)` for a `b` that is not NaN: a NaN lane gives `b`.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn min_num(self, b: F8) -> F8 {
        F8(_mm256_min_ps(self.0, b.0))
    }

    /// `f32::max(self, 0.0)` (a NaN lane gives 0).
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn max0(self) -> F8 {
        F8(_mm256_max_ps(self.0, _mm256_setzero_ps()))
    }

    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn cmp<const P: i32>(self, b: F8) -> B8 {
        B8(_mm256_cmp_ps::<P>(self.0, b.0))
    }

    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn gt(self, b: F8) -> B8 {
        self.cmp::<_CMP_GT_OQ>(b)
    }

    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn ge(self, b: F8) -> B8 {
        self.cmp::<_CMP_GE_OQ>(b)
    }

    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn lt(self, b: F8) -> B8 {
        self.cmp::<_CMP_LT_OQ>(b)
    }

    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn le(self, b: F8) -> B8 {
        self.cmp::<_CMP_LE_OQ>(b)
    }

    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn eq(self, b: F8) -> B8 {
        self.cmp::<_CMP_EQ_OQ>(b)
    }

    /// `!=` as Rust has it: true where either is NaN.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn ne(self, b: F8) -> B8 {
        self.cmp::<_CMP_NEQ_UQ>(b)
    }

    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn is_nan(self) -> B8 {
        self.cmp::<_CMP_UNORD_Q>(self)
    }

    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn is_finite(self) -> B8 {
        self.abs().lt(F8::splat(f32::INFINITY))
    }
}

macro_rules! binop {
    ($t:ident, $f:ident, $op:ident) => {
        impl std::ops::$t for F8 {
            type Output = F8;
            #[inline(always)]
            fn $f(self, b: F8) -> F8 {
                // SAFETY: a value of these types proves the CPU has AVX2 (see the note above `F8`).
                F8(unsafe { $op(self.0, b.0) })
            }
        }
    };
}
binop!(Add, add, _mm256_add_ps);
binop!(Sub, sub, _mm256_sub_ps);
binop!(Mul, mul, _mm256_mul_ps);
binop!(Div, div, _mm256_div_ps);

impl std::ops::Neg for F8 {
    type Output = F8;
    #[inline(always)]
    fn neg(self) -> F8 {
        // SAFETY: a value of these types proves the CPU has AVX2 (see the note above `F8`).
        F8(unsafe { _mm256_xor_ps(self.0, _mm256_set1_ps(-0.0)) })
    }
}

impl B8 {
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn from_bools(b: &[bool; 8]) -> B8 {
        let m = std::array::from_fn::<i32, 8, _>(|j| -(b[j] as i32));
        // SAFETY: `m` is 8 i32s, the 32 bytes an unaligned 256-bit load reads.
        B8(_mm256_castsi256_ps(unsafe { _mm256_loadu_si256(m.as_ptr().cast()) }))
    }

    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn bits(self) -> u32 {
        _mm256_movemask_ps(self.0) as u32
    }

    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn to_bools(self) -> [bool; 8] {
        let m = self.bits();
        std::array::from_fn(|j| m >> j & 1 != 0)
    }

    /// `if self { a } else { b }` per lane.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn select(self, a: F8, b: F8) -> F8 {
        F8(_mm256_blendv_ps(b.0, a.0, self.0))
    }

    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn select3(self, a: V3, b: V3) -> V3 {
        V3 { x: self.select(a.x, b.x), y: self.select(a.y, b.y), z: self.select(a.z, b.z) }
    }

    /// `==` of two masks (as bools).
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn same(self, b: B8) -> B8 {
        !(self ^ b)
    }
}

impl std::ops::BitAnd for B8 {
    type Output = B8;
    #[inline(always)]
    fn bitand(self, b: B8) -> B8 {
        // SAFETY: a value of these types proves the CPU has AVX2 (see the note above `F8`).
        B8(unsafe { _mm256_and_ps(self.0, b.0) })
    }
}

impl std::ops::BitOr for B8 {
    type Output = B8;
    #[inline(always)]
    fn bitor(self, b: B8) -> B8 {
        // SAFETY: a value of these types proves the CPU has AVX2 (see the note above `F8`).
        B8(unsafe { _mm256_or_ps(self.0, b.0) })
    }
}

impl std::ops::BitXor for B8 {
    type Output = B8;
    #[inline(always)]
    fn bitxor(self, b: B8) -> B8 {
        // SAFETY: a value of these types proves the CPU has AVX2 (see the note above `F8`).
        B8(unsafe { _mm256_xor_ps(self.0, b.0) })
    }
}

impl std::ops::Not for B8 {
    type Output = B8;
    #[inline(always)]
    fn not(self) -> B8 {
        // SAFETY: a value of these types proves the CPU has AVX2 (see the note above `F8`).
        B8(unsafe { _mm256_xor_ps(self.0, _mm256_castsi256_ps(_mm256_set1_epi32(-1))) })
    }
}

impl V3 {
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn dot(self, b: V3) -> F8 {
        self.x * b.x + self.y * b.y + self.z * b.z
    }

    /// Times a scalar per lane (`Vec3 * f32`).
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn scale(self, s: F8) -> V3 {
        V3 { x: self.x * s, y: self.y * s, z: self.z * s }
    }

    /// Divided by a scalar per lane (`Vec3 / f32`).
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn div(self, s: F8) -> V3 {
        V3 { x: self.x / s, y: self.y / s, z: self.z / s }
    }

    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn mul(self, b: V3) -> V3 {
        V3 { x: self.x * b.x, y: self.y * b.y, z: self.z * b.z }
    }

    /// glam's `max_element`.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn max_element(self) -> F8 {
        self.x.max_gt(self.y).max_gt(self.z)
    }

    /// glam's `== Vec3::ZERO`.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn is_zero(self) -> B8 {
        let z = F8::splat(0.0);
        self.x.eq(z) & self.y.eq(z) & self.z.eq(z)
    }

    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn is_nan(self) -> B8 {
        self.x.is_nan() | self.y.is_nan() | self.z.is_nan()
    }

    /// glam's `normalize_or_zero`.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) fn normalize_or_zero(self) -> V3 {
        let rcp = F8::splat(1.0) / self.dot(self).sqrt();
        let ok = rcp.is_finite() & rcp.gt(F8::splat(0.0));
        let z = F8::splat(0.0);
        ok.select3(self.scale(rcp), V3 { x: z, y: z, z })
    }
}

impl std::ops::Add for V3 {
    type Output = V3;
    #[inline(always)]
    fn add(self, b: V3) -> V3 {
        V3 { x: self.x + b.x, y: self.y + b.y, z: self.z + b.z }
    }
}

impl std::ops::Sub for V3 {
    type Output = V3;
    #[inline(always)]
    fn sub(self, b: V3) -> V3 {
        V3 { x: self.x - b.x, y: self.y - b.y, z: self.z - b.z }
    }
}

impl std::ops::Neg for V3 {
    type Output = V3;
    #[inline(always)]
    fn neg(self) -> V3 {
        V3 { x: -self.x, y: -self.y, z: -self.z }
    }
}

/// `accel::offset_ray_origin` in lanes, for normals whose components times 256 convert to
/// i32 without saturating (unit normals; a NaN lane converts to 0 as `as i32` does).
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) fn offset_ray_origin(p: V3, n: V3) -> V3 {
    const ORIGIN: f32 = 1.0 / 32.0;
    const FLOAT_SCALE: f32 = 1.0 / 65536.0;
    const INT_SCALE: f32 = 256.0;
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    fn axis(p: F8, n: F8) -> F8 {
        let s = n * F8::splat(INT_SCALE);
        let of = _mm256_andnot_si256(_mm256_castps_si256(s.is_nan().0), _mm256_cvttps_epi32(s.0));
        let bits = _mm256_castps_si256(p.0);
        let neg = _mm256_castps_si256(p.lt(F8::splat(0.0)).0);
        let of = _mm256_blendv_epi8(of, _mm256_sub_epi32(_mm256_setzero_si256(), of), neg);
        let moved = F8(_mm256_castsi256_ps(_mm256_add_epi32(bits, of)));
        p.abs().lt(F8::splat(ORIGIN)).select(p + F8::splat(FLOAT_SCALE) * n, moved)
    }
    V3 { x: axis(p.x, n.x), y: axis(p.y, n.y), z: axis(p.z, n.z) }
}

/// `math::trig::sin_cos_small` in lanes.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) fn sin_cos_small(x: F8) -> (F8, F8) {
    let c = F8::splat;
    let x2 = x * x;
    let s = x * (c(1.0) + x2 * (c(-1.0 / 6.0) + x2 * (c(1.0 / 120.0) + x2 * c(-1.0 / 5040.0))));
    let co = c(1.0) + x2 * (c(-0.5) + x2 * (c(1.0 / 24.0) + x2 * (c(-1.0 / 720.0) + x2 * c(1.0 / 40320.0))));
    (s, co)
}

/// `bsdf::cosine_hemisphere` (Malley's method on `warp::concentric_disk`) in lanes.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) fn cosine_hemisphere(u1: F8, u2: F8) -> V3 {
    let c = F8::splat;
    let (a, b) = (c(2.0) * u1 - c(1.0), c(2.0) * u2 - c(1.0));
    let zero = a.eq(c(0.0)) & b.eq(c(0.0));
    let wide = a.abs().gt(b.abs());
    let ratio = wide.select(b, a) / wide.select(a, b);
    let (s, co) = sin_cos_small(c(std::f32::consts::PI / 4.0) * ratio);
    let x = wide.select(a * co, b * s);
    let y = wide.select(a * s, b * co);
    let x = zero.select(c(0.0), x);
    let y = zero.select(c(0.0), y);
    V3 { x, y, z: (c(1.0) - x * x - y * y).max0().sqrt() }
}

/// `bsdf::basis` (Duff et al.) in lanes.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) fn basis(n: V3) -> (V3, V3) {
    let one = F8::splat(1.0);
    let sign = n.z.sign_onto(1.0);
    let a = F8::splat(-1.0) / (sign + n.z);
    let b = n.x * n.y * a;
    (V3 { x: one + sign * n.x * n.x * a, y: sign * b, z: -sign * n.x }, V3 { x: b, y: sign + n.y * n.y * a, z: -n.y })
}

/// `path::power_heuristic` in lanes.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) fn power_heuristic(a: F8, b: F8) -> F8 {
    let (a2, b2) = (a * a, b * b);
    let s = a2 + b2;
    s.gt(F8::splat(0.0)).select(a2 / s, F8::splat(0.0))
}
