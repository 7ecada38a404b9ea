//! Eight f32 lanes in an AVX2 register (`F8`) and their masks (`B8`): the width-8 `Real`.
//! Each operation is the IEEE operation `f32` does in `lanes.rs` (no fused multiply-adds,
//! comparisons with Rust's NaN rules, `max` as `a > b ? a : b`), so a lane's result is the
//! width-1 result to the bit.
//!
//! The operations carry no `target_feature` (trait methods cannot): they are
//! `#[inline(always)]`, and inline into the functions that `Avx2::run` and its callers compile
//! with AVX2 and FMA, where the intrinsics inline too. Their `unsafe` blocks rely on one
//! invariant, which the crate keeps: code generic over `Real` runs with `F8` only below a
//! function compiled for AVX2 that was called with an `Avx2` value (which exists only where
//! the CPU has AVX2 and FMA).

#![cfg(target_arch = "x86_64")]

use std::arch::x86_64::*;

use super::lanes::{MAX, Mask, Real};

#[derive(Clone, Copy)]
pub struct F8(__m256);

/// A lane mask: all bits set (true) or clear, per lane.
#[derive(Clone, Copy)]
pub struct B8(__m256);

/// Proof that the CPU has AVX2 and FMA (and that the run-time level allows them).
#[derive(Clone, Copy, Debug)]
pub struct Avx2(());

impl Avx2 {
    pub fn detect() -> Option<Avx2> {
        (super::level() >= super::Level::Avx2).then_some(Avx2(()))
    }
}

macro_rules! avx {
    ($e:expr) => {
        // SAFETY: F8 and B8 values exist only below an `Avx2` proof (see the module's note).
        unsafe { $e }
    };
}

macro_rules! binop {
    ($t:ident, $f:ident, $op:ident) => {
        impl std::ops::$t for F8 {
            type Output = F8;
            #[inline(always)]
            fn $f(self, b: F8) -> F8 {
                F8(avx!($op(self.0, b.0)))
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
        F8(avx!(_mm256_xor_ps(self.0, _mm256_set1_ps(-0.0))))
    }
}

macro_rules! maskop {
    ($t:ident, $f:ident, $op:ident) => {
        impl std::ops::$t for B8 {
            type Output = B8;
            #[inline(always)]
            fn $f(self, b: B8) -> B8 {
                B8(avx!($op(self.0, b.0)))
            }
        }
    };
}
maskop!(BitAnd, bitand, _mm256_and_ps);
maskop!(BitOr, bitor, _mm256_or_ps);
maskop!(BitXor, bitxor, _mm256_xor_ps);

impl std::ops::Not for B8 {
    type Output = B8;
    #[inline(always)]
    fn not(self) -> B8 {
        B8(avx!(_mm256_xor_ps(self.0, _mm256_castsi256_ps(_mm256_set1_epi32(-1)))))
    }
}

impl Mask for B8 {
    const ALL: u32 = 0xFF;

    #[inline(always)]
    fn splat(b: bool) -> B8 {
        B8(avx!(_mm256_castsi256_ps(_mm256_set1_epi32(-(b as i32)))))
    }
    #[inline(always)]
    fn bits(self) -> u32 {
        avx!(_mm256_movemask_ps(self.0)) as u32
    }
    #[inline(always)]
    fn from_bits(b: u32) -> B8 {
        avx!({
            let lane = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
            let m = _mm256_and_si256(_mm256_set1_epi32(b as i32), lane);
            B8(_mm256_castsi256_ps(_mm256_cmpeq_epi32(m, lane)))
        })
    }
}

impl F8 {
    #[inline(always)]
    fn cmp<const P: i32>(self, b: F8) -> B8 {
        B8(avx!(_mm256_cmp_ps::<P>(self.0, b.0)))
    }
}

impl Real for F8 {
    type M = B8;
    const W: usize = 8;

    #[inline(always)]
    fn splat(v: f32) -> F8 {
        F8(avx!(_mm256_set1_ps(v)))
    }
    #[inline(always)]
    fn from_array(a: &[f32; MAX]) -> F8 {
        // (`a` is 8 f32s, the 32 bytes an unaligned load reads.)
        F8(avx!(_mm256_loadu_ps(a.as_ptr())))
    }
    #[inline(always)]
    fn to_array(self) -> [f32; MAX] {
        let mut a = [0f32; MAX];
        // (`a` is 8 f32s, the 32 bytes an unaligned store writes.)
        avx!(_mm256_storeu_ps(a.as_mut_ptr(), self.0));
        a
    }
    #[inline(always)]
    fn sqrt(self) -> F8 {
        F8(avx!(_mm256_sqrt_ps(self.0)))
    }
    #[inline(always)]
    fn abs(self) -> F8 {
        F8(avx!(_mm256_andnot_ps(_mm256_set1_ps(-0.0), self.0)))
    }
    #[inline(always)]
    fn max(self, b: F8) -> F8 {
        // maxps: the first operand where it is greater, else the second (NaN: the second).
        F8(avx!(_mm256_max_ps(self.0, b.0)))
    }
    #[inline(always)]
    fn min(self, b: F8) -> F8 {
        F8(avx!(_mm256_min_ps(self.0, b.0)))
    }
    #[inline(always)]
    fn floor(self) -> F8 {
        F8(avx!(_mm256_floor_ps(self.0)))
    }
    #[inline(always)]
    fn copysign(self, sign: F8) -> F8 {
        avx!({
            let s = _mm256_set1_ps(-0.0);
            F8(_mm256_or_ps(_mm256_andnot_ps(s, self.0), _mm256_and_ps(s, sign.0)))
        })
    }
    #[inline(always)]
    fn lt(self, b: F8) -> B8 {
        self.cmp::<_CMP_LT_OQ>(b)
    }
    #[inline(always)]
    fn le(self, b: F8) -> B8 {
        self.cmp::<_CMP_LE_OQ>(b)
    }
    #[inline(always)]
    fn gt(self, b: F8) -> B8 {
        self.cmp::<_CMP_GT_OQ>(b)
    }
    #[inline(always)]
    fn ge(self, b: F8) -> B8 {
        self.cmp::<_CMP_GE_OQ>(b)
    }
    #[inline(always)]
    fn eq(self, b: F8) -> B8 {
        self.cmp::<_CMP_EQ_OQ>(b)
    }
    #[inline(always)]
    fn ne(self, b: F8) -> B8 {
        self.cmp::<_CMP_NEQ_UQ>(b)
    }
    #[inline(always)]
    fn is_nan(self) -> B8 {
        self.cmp::<_CMP_UNORD_Q>(self)
    }
    #[inline(always)]
    fn is_finite(self) -> B8 {
        self.abs().lt(F8::splat(f32::INFINITY))
    }
    #[inline(always)]
    fn select(m: B8, a: F8, b: F8) -> F8 {
        F8(avx!(_mm256_blendv_ps(b.0, a.0, m.0)))
    }
    #[inline(always)]
    fn trunc(self) -> F8 {
        F8(avx!(_mm256_cvtepi32_ps(_mm256_cvttps_epi32(self.0))))
    }
    #[inline(always)]
    fn add_ulps(self, n: F8) -> F8 {
        avx!({
            // cvttps gives i32::MIN for NaN, where `as i32` gives 0: masked to 0.
            let of = _mm256_andnot_si256(_mm256_castps_si256(n.is_nan().0), _mm256_cvttps_epi32(n.0));
            let neg = _mm256_castps_si256(self.lt(F8::splat(0.0)).0);
            let of = _mm256_blendv_epi8(of, _mm256_sub_epi32(_mm256_setzero_si256(), of), neg);
            F8(_mm256_castsi256_ps(_mm256_add_epi32(_mm256_castps_si256(self.0), of)))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::lanes::{V3, offset_ray_origin};
    use super::*;
    use glam::Vec3;

    /// Every operation, lane by lane, against the width-1 type on awkward values.
    #[target_feature(enable = "avx2,fma")]
    fn ops_match_f32(a: [f32; 8], b: [f32; 8]) {
        let (x, y) = (F8::from_array(&a), F8::from_array(&b));
        let same = |name: &str, v: F8, f: &dyn Fn(f32, f32) -> f32| {
            let v = v.to_array();
            for j in 0..8 {
                let want = f(a[j], b[j]);
                assert!(
                    v[j].to_bits() == want.to_bits() || (v[j].is_nan() && want.is_nan()),
                    "{name} lane {j}: {} {} gives {} (f32: {want})",
                    a[j],
                    b[j],
                    v[j]
                );
            }
        };
        same("add", x + y, &|p, q| p + q);
        same("div", x / y, &|p, q| p / q);
        same("max", x.max(y), &|p, q| Real::max(p, q));
        same("min", x.min(y), &|p, q| Real::min(p, q));
        same("sqrt", x.sqrt(), &|p, _| p.sqrt());
        same("floor", x.floor(), &|p, _| Real::floor(p));
        same("copysign", x.copysign(y), &|p, q| p.copysign(q));
        same("select lt", F8::select(x.lt(y), x, y), &|p, q| if p < q { p } else { q });
        same("select ne", F8::select(x.ne(y), x, y), &|p, q| if p != q { p } else { q });
        same("select finite", F8::select(x.is_finite(), x, y), &|p, q| if p.is_finite() { p } else { q });
        let m = x.ge(y).bits();
        assert_eq!(B8::from_bits(m).bits(), m);
        for j in 0..8 {
            assert_eq!(m >> j & 1 != 0, a[j] >= b[j]);
        }
        let (p, n) = (V3::new(x, y, x), V3::new(y, x, y) * F8::splat(1e-3));
        let got = offset_ray_origin(p, n).lanes();
        for j in 0..8 {
            let want: Vec3 = offset_ray_origin(
                V3::<f32>::from(Vec3::new(a[j], b[j], a[j])),
                V3::<f32>::from(Vec3::new(b[j], a[j], b[j]) * 1e-3),
            )
            .into();
            assert!(
                got[j].to_array().iter().zip(want.to_array()).all(|(g, w)| g.to_bits() == w.to_bits() || g.is_nan())
            );
        }
    }

    #[test]
    fn every_operation_is_the_scalar_one_lane_by_lane() {
        if Avx2::detect().is_none() {
            eprintln!("skipped: this CPU has no AVX2 (the width-8 lanes are never taken here)");
            return;
        }
        let a = [1.5, -2.25, 0.0, -0.0, f32::NAN, f32::INFINITY, 3e-39, -7.5];
        let b = [0.5, 3.0, -0.0, 1.0, 2.0, f32::NAN, -1e30, -7.5];
        // SAFETY: the CPU has AVX2 and FMA (checked above).
        unsafe {
            ops_match_f32(a, b);
            ops_match_f32(b, a);
        }
    }
}
