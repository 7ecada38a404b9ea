//! Fresnel reflectance: exact for dielectrics (with total internal reflection) and for
//! conductors (complex index of refraction, per RGB channel), and Schlick's approximation as
//! the glTF specification's Appendix B writes it.

use crate::simd::lanes::{Real, V3};

/// Unpolarised reflectance of a dielectric interface for `cos_i` (the cosine on the incident
/// side, may be negative: the ray then arrives from the other side) and the relative index
/// `eta` = n_transmitted / n_incident seen from the side the normal points to. Returns
/// (reflectance, cos_t, eta_it) with cos_t the transmitted cosine (sign opposite to cos_i's)
/// and eta_it the relative index for the side actually arrived from (Mitsuba's `fresnel`).
#[inline(always)]
pub fn dielectric<F: Real>(cos_i: F, eta: F) -> (F, F, F) {
    let one = F::one();
    let outside = cos_i.ge(F::zero());
    let eta_it = F::select(outside, eta, one / eta);
    let eta_ti = one / eta_it;
    let cos_i_abs = cos_i.abs();
    let cos_t2 = one - (one - cos_i_abs * cos_i_abs) * (eta_ti * eta_ti);
    // Total internal reflection where cos_t2 <= 0: (1, 0, eta_it).
    let tir = cos_t2.le(F::zero());
    let cos_t_abs = cos_t2.sqrt();
    let a_s = (cos_i_abs - eta_it * cos_t_abs) / (cos_i_abs + eta_it * cos_t_abs);
    let a_p = (eta_it * cos_i_abs - cos_t_abs) / (eta_it * cos_i_abs + cos_t_abs);
    let r = F::splat(0.5) * (a_s * a_s + a_p * a_p);
    let cos_t = F::select(outside, -cos_t_abs, cos_t_abs);
    (F::select(tir, one, r), F::select(tir, F::zero(), cos_t), eta_it)
}

/// Unpolarised reflectance of a conductor with complex index eta + i k (exterior index 1) at
/// `cos_i` in [0, 1], one channel (pbrt-v4's `FrComplex`, Mitsuba's `fresnel_conductor`).
#[inline(always)]
pub fn conductor_channel<F: Real>(cos_i: F, eta: F, k: F) -> F {
    let cos_i = cos_i.clamp(F::zero(), F::one());
    let c = C::new(cos_i, F::zero());
    let n = C::new(eta, k);
    let sin2_i = F::one() - cos_i * cos_i;
    // sin²t = sin²i / n², cos t = sqrt(1 - sin²t).
    let sin2_t = C::new(sin2_i, F::zero()).div(n.mul(n));
    let cos_t = C::new(F::one(), F::zero()).sub(sin2_t).sqrt();
    let r_parl = n.mul(c).sub(cos_t).div(n.mul(c).add(cos_t));
    let r_perp = c.sub(n.mul(cos_t)).div(c.add(n.mul(cos_t)));
    F::splat(0.5) * (r_parl.norm() + r_perp.norm())
}

/// `conductor_channel` per RGB channel.
#[inline(always)]
pub fn conductor<F: Real>(cos_i: F, eta: V3<F>, k: V3<F>) -> V3<F> {
    V3::new(
        conductor_channel(cos_i, eta.x, k.x),
        conductor_channel(cos_i, eta.y, k.y),
        conductor_channel(cos_i, eta.z, k.z),
    )
}

/// Schlick's weight (1 - |cos|)^5.
#[inline(always)]
pub fn schlick_weight<F: Real>(cos: F) -> F {
    let m = (F::one() - cos.abs()).clamp(F::zero(), F::one());
    let m2 = m * m;
    m2 * m2 * m
}

/// A complex number, just what the conductor Fresnel needs.
#[derive(Clone, Copy, Debug)]
struct C<F> {
    re: F,
    im: F,
}

impl<F: Real> C<F> {
    #[inline(always)]
    fn new(re: F, im: F) -> Self {
        C { re, im }
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        C::new(self.re + o.re, self.im + o.im)
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        C::new(self.re - o.re, self.im - o.im)
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        C::new(self.re * o.re - self.im * o.im, self.re * o.im + self.im * o.re)
    }
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        let d = o.re * o.re + o.im * o.im;
        C::new((self.re * o.re + self.im * o.im) / d, (self.im * o.re - self.re * o.im) / d)
    }
    #[inline(always)]
    fn norm(self) -> F {
        self.re * self.re + self.im * self.im
    }
    /// The principal square root (non-negative real part).
    #[inline(always)]
    fn sqrt(self) -> Self {
        let n = self.norm().sqrt();
        let t1 = (F::splat(0.5) * (n + self.re.abs())).sqrt();
        let t2 = F::splat(0.5) * self.im / t1;
        let pos = self.re.ge(F::zero());
        let r = C::new(F::select(pos, t1, t2.abs()), F::select(pos, t2, t1.copysign(self.im)));
        let zero = n.eq(F::zero());
        C::new(F::select(zero, F::zero(), r.re), F::select(zero, F::zero(), r.im))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dielectric_fresnel_is_exact() {
        // Normal incidence: ((n-1)/(n+1))^2 = 0.04 for glass, from either side.
        let (r, cos_t, _) = dielectric(1.0, 1.5);
        assert!((r - 0.04).abs() < 1e-6 && (cos_t + 1.0).abs() < 1e-6);
        let (r, _, eta_it) = dielectric(-1.0, 1.5);
        assert!((r - 0.04).abs() < 1e-6 && (eta_it - 1.0 / 1.5).abs() < 1e-6);
        // Total internal reflection beyond the critical angle (41.8 degrees inside glass).
        assert_eq!(dielectric(-(50f32.to_radians().cos()), 1.5).0, 1.0);
        // Brewster's angle: the p-polarised part vanishes, R = rs / 2.
        let tb = 1.5f32.atan();
        let (r, _, _) = dielectric(tb.cos(), 1.5);
        let ti = tb;
        let tt = (ti.sin() / 1.5).asin();
        let rs = ((ti - tt).sin() / (ti + tt).sin()).powi(2);
        assert!((r - rs / 2.0).abs() < 1e-5, "{r} vs {}", rs / 2.0);
    }

    #[test]
    fn conductor_fresnel_matches_the_closed_forms() {
        // Normal incidence: ((n-1)^2 + k^2) / ((n+1)^2 + k^2).
        for (n, k) in [(0.143f32, 3.983f32), (1.6575, 9.2238), (1.5, 0.0)] {
            let want = ((n - 1.0).powi(2) + k * k) / ((n + 1.0).powi(2) + k * k);
            assert!((conductor_channel(1.0, n, k) - want).abs() < 1e-5, "{n} {k}");
        }
        // Grazing: 1. With k = 0 it is the dielectric one.
        assert!((conductor_channel(0.0, 0.2, 3.9) - 1.0).abs() < 1e-5);
        for c in [0.1f32, 0.5, 0.9] {
            assert!((conductor_channel(c, 1.5, 0.0) - dielectric(c, 1.5).0).abs() < 1e-5);
        }
    }
}
