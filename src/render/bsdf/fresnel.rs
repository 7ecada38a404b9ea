//! Fresnel reflectance: exact for dielectrics (with total internal reflection) and for
//! conductors (complex index of refraction, per RGB channel), and Schlick's approximation as
//! the glTF specification's Appendix B writes it.

use glam::Vec3;

/// Unpolarised reflectance of a dielectric interface for `cos_i` (the cosine on the incident
/// side, may be negative: the ray then arrives from the other side) and the relative index
/// `eta` = n_transmitted / n_incident seen from the side the normal points to. Returns
/// (reflectance, cos_t, eta_it) with cos_t the transmitted cosine (sign opposite to cos_i's)
/// and eta_it the relative index for the side actually arrived from (Mitsuba's `fresnel`).
#[inline]
pub fn dielectric(cos_i: f32, eta: f32) -> (f32, f32, f32) {
    let outside = cos_i >= 0.0;
    let eta_it = if outside { eta } else { 1.0 / eta };
    let eta_ti = 1.0 / eta_it;
    let cos_i_abs = cos_i.abs();
    let cos_t2 = 1.0 - (1.0 - cos_i_abs * cos_i_abs) * (eta_ti * eta_ti);
    if cos_t2 <= 0.0 {
        return (1.0, 0.0, eta_it); // total internal reflection
    }
    let cos_t_abs = cos_t2.sqrt();
    let a_s = (cos_i_abs - eta_it * cos_t_abs) / (cos_i_abs + eta_it * cos_t_abs);
    let a_p = (eta_it * cos_i_abs - cos_t_abs) / (eta_it * cos_i_abs + cos_t_abs);
    let r = 0.5 * (a_s * a_s + a_p * a_p);
    let cos_t = if outside { -cos_t_abs } else { cos_t_abs };
    (r, cos_t, eta_it)
}

/// Unpolarised reflectance of a conductor with complex index eta + i k (exterior index 1) at
/// `cos_i` in [0, 1], one channel (pbrt-v4's `FrComplex`, Mitsuba's `fresnel_conductor`).
#[inline]
pub fn conductor_channel(cos_i: f32, eta: f32, k: f32) -> f32 {
    let cos_i = cos_i.clamp(0.0, 1.0);
    let c = C::new(cos_i, 0.0);
    let n = C::new(eta, k);
    let sin2_i = 1.0 - cos_i * cos_i;
    // sin²t = sin²i / n², cos t = sqrt(1 - sin²t).
    let sin2_t = C::new(sin2_i, 0.0).div(n.mul(n));
    let cos_t = C::new(1.0, 0.0).sub(sin2_t).sqrt();
    let r_parl = n.mul(c).sub(cos_t).div(n.mul(c).add(cos_t));
    let r_perp = c.sub(n.mul(cos_t)).div(c.add(n.mul(cos_t)));
    0.5 * (r_parl.norm() + r_perp.norm())
}

/// `conductor_channel` per RGB channel.
#[inline]
pub fn conductor(cos_i: f32, eta: Vec3, k: Vec3) -> Vec3 {
    Vec3::new(
        conductor_channel(cos_i, eta.x, k.x),
        conductor_channel(cos_i, eta.y, k.y),
        conductor_channel(cos_i, eta.z, k.z),
    )
}

/// Schlick's weight (1 - |cos|)^5.
#[inline]
pub fn schlick_weight(cos: f32) -> f32 {
    let m = (1.0 - cos.abs()).clamp(0.0, 1.0);
    let m2 = m * m;
    m2 * m2 * m
}

/// A complex number, just what the conductor Fresnel needs.
#[derive(Clone, Copy, Debug)]
struct C {
    re: f32,
    im: f32,
}

impl C {
    fn new(re: f32, im: f32) -> C {
        C { re, im }
    }
    fn add(self, o: C) -> C {
        C::new(self.re + o.re, self.im + o.im)
    }
    fn sub(self, o: C) -> C {
        C::new(self.re - o.re, self.im - o.im)
    }
    fn mul(self, o: C) -> C {
        C::new(self.re * o.re - self.im * o.im, self.re * o.im + self.im * o.re)
    }
    fn div(self, o: C) -> C {
        let d = o.re * o.re + o.im * o.im;
        C::new((self.re * o.re + self.im * o.im) / d, (self.im * o.re - self.re * o.im) / d)
    }
    fn norm(self) -> f32 {
        self.re * self.re + self.im * self.im
    }
    /// The principal square root (non-negative real part).
    fn sqrt(self) -> C {
        let n = self.norm().sqrt();
        if n == 0.0 {
            return C::new(0.0, 0.0);
        }
        let t1 = (0.5 * (n + self.re.abs())).sqrt();
        let t2 = 0.5 * self.im / t1;
        if self.re >= 0.0 { C::new(t1, t2) } else { C::new(t2.abs(), t1.copysign(self.im)) }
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
