//! The BSDFs' sampling against their densities (a chi-square goodness-of-fit test, as pbrt
//! and Mitsuba test theirs), their sample weights against f |cos| / pdf, and the glTF
//! material's directional albedo against the exact table of the specification's Appendix B.

use std::f64::consts::PI;

use glam::Vec3;

use super::*;
use crate::simd::lanes::{Mask, Real, V3};

/// SplitMix64 numbers in [0, 1).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f32 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
    }
}

fn frame() -> Frame<f32> {
    Frame::new(Vec3::Z.into(), Vec3::Z.into())
}

/// One-dimensional adaptive Simpson.
fn simpson(f: &dyn Fn(f64) -> f64, a: f64, b: f64, eps: f64, depth: u32) -> f64 {
    #[allow(clippy::too_many_arguments)] // the textbook recursion's state, kept as written
    fn rec(f: &dyn Fn(f64) -> f64, a: f64, b: f64, fa: f64, fm: f64, fb: f64, whole: f64, eps: f64, d: u32) -> f64 {
        let m = 0.5 * (a + b);
        let (lm, rm) = (0.5 * (a + m), 0.5 * (m + b));
        let (flm, frm) = (f(lm), f(rm));
        let left = (m - a) / 6.0 * (fa + 4.0 * flm + fm);
        let right = (b - m) / 6.0 * (fm + 4.0 * frm + fb);
        if d == 0 || (left + right - whole).abs() <= 15.0 * eps {
            left + right + (left + right - whole) / 15.0
        } else {
            rec(f, a, m, fa, flm, fm, left, eps / 2.0, d - 1) + rec(f, m, b, fm, frm, fb, right, eps / 2.0, d - 1)
        }
    }
    let (fa, fm, fb) = (f(a), f(0.5 * (a + b)), f(b));
    rec(f, a, b, fa, fm, fb, (b - a) / 6.0 * (fa + 4.0 * fm + fb), eps, depth)
}

/// The number of chi-square tests below, for the Šidák correction.
const CHI2_TESTS: f64 = 14.0;

/// Samples `n` directions of `bsdf` for `wo` into a θ × φ histogram over the whole sphere,
/// integrates its pdf over each cell, and returns the chi-square test's p-value (cells with an
/// expected count under 5 pooled, as pbrt does).
fn chi2_p_value(bsdf: &Bsdf, wo: Vec3, n: usize, seed: u64) -> f64 {
    chi2_p_value_of(bsdf, bsdf, wo, n, seed)
}

/// Eight samples at once in AVX2 lanes (`Bsdfs::sample` at width 8): lane j samples
/// `bsdfs[j]` with `uc[j]` and `u[j]`; `None` on a CPU without AVX2.
fn sample8(bsdfs: &[Bsdf; 8], wo: Vec3, uc: [f32; 8], u: [(f32, f32); 8]) -> Option<[Option<BsdfSample>; 8]> {
    #[cfg(target_arch = "x86_64")]
    {
        use crate::simd::x8::{Avx2, F8};
        #[target_feature(enable = "avx2,fma")]
        fn go(bsdfs: &[Bsdf; 8], wo: Vec3, uc: [f32; 8], u: [(f32, f32); 8]) -> [Option<BsdfSample>; 8] {
            let mut b = Bsdfs::empty();
            for (j, x) in bsdfs.iter().enumerate() {
                b.set(j, x);
            }
            let fr = Frame::<F8>::new(V3::splat(Vec3::Z), V3::splat(Vec3::Z));
            let lo = fr.local(V3::splat(wo));
            let (u0, u1) = (F8::from_fn(|j| u[j].0), F8::from_fn(|j| u[j].1));
            let s = b.load::<F8>().sample(&fr, lo, F8::from_array(&uc), (u0, u1), Mask::splat(true));
            let (wi, weight, pdf) = (s.wi.lanes(), s.weight.lanes(), s.pdf.to_array());
            std::array::from_fn(|j| {
                let reflection = wi[j].z * wo.z > 0.0;
                s.valid.lane(j).then(|| BsdfSample {
                    wi: wi[j],
                    weight: weight[j],
                    pdf: pdf[j],
                    flags: BsdfFlags { reflection, transmission: !reflection, delta: s.delta.lane(j) },
                })
            })
        }
        // SAFETY: `Avx2::detect` found AVX2 and FMA.
        Avx2::detect().map(|_| unsafe { go(bsdfs, wo, uc, u) })
    }
    #[cfg(not(target_arch = "x86_64"))]
    None
}

/// As `chi2_p_value`, sampling `sampled` and integrating the pdf of `density`, with the
/// samples drawn `width` (1 or 8) at a time.
fn chi2_p_value_of(sampled: &Bsdf, density: &Bsdf, wo: Vec3, n: usize, seed: u64) -> f64 {
    chi2_p_value_at(sampled, density, wo, n, seed, 1)
}

fn chi2_p_value_at(sampled: &Bsdf, density: &Bsdf, wo: Vec3, n: usize, seed: u64, width: usize) -> f64 {
    const TH: usize = 40;
    const PH: usize = 80;
    let fr = frame();
    let bsdf = sampled;
    let mut hist = vec![0f64; TH * PH];
    let mut rng = Rng(seed);
    let mut samples: Vec<Option<BsdfSample>> = Vec::with_capacity(n);
    while samples.len() < n {
        let k = width.min(n - samples.len());
        let nums: Vec<(f32, (f32, f32))> = (0..k).map(|_| (rng.next(), (rng.next(), rng.next()))).collect();
        if width == 8 && k == 8 {
            let got = sample8(&[*bsdf; 8], wo, std::array::from_fn(|j| nums[j].0), std::array::from_fn(|j| nums[j].1))
                .expect("AVX2");
            samples.extend(got);
        } else {
            samples.extend(nums.iter().map(|&(uc, u)| bsdf.sample_f(&fr, wo, uc, u)));
        }
    }
    for s in samples {
        let Some(s) = s else { continue };
        if s.flags.delta {
            continue;
        }
        let theta = (s.wi.z.clamp(-1.0, 1.0) as f64).acos();
        let mut phi = (s.wi.y as f64).atan2(s.wi.x as f64);
        if phi < 0.0 {
            phi += 2.0 * PI;
        }
        let (i, j) = (((theta / PI) * TH as f64) as usize, ((phi / (2.0 * PI)) * PH as f64) as usize);
        hist[i.min(TH - 1) * PH + j.min(PH - 1)] += 1.0;
    }
    let mut expected = vec![0f64; TH * PH];
    for i in 0..TH {
        let (t0, t1) = (i as f64 * PI / TH as f64, (i + 1) as f64 * PI / TH as f64);
        for j in 0..PH {
            let (p0, p1) = (j as f64 * 2.0 * PI / PH as f64, (j + 1) as f64 * 2.0 * PI / PH as f64);
            let inner = |theta: f64| {
                let g = |phi: f64| {
                    let d = Vec3::new(
                        (theta.sin() * phi.cos()) as f32,
                        (theta.sin() * phi.sin()) as f32,
                        theta.cos() as f32,
                    );
                    density.pdf(&fr, wo, d) as f64 * theta.sin()
                };
                simpson(&g, p0, p1, 1e-7, 8)
            };
            expected[i * PH + j] = simpson(&inner, t0, t1, 1e-7, 8) * n as f64;
        }
    }
    crate::render::stats::chi2_p_value(&hist, &expected)
}

fn check_chi2(name: &str, bsdf: Bsdf, wo: Vec3) {
    // Significance 0.01 over all the tests run (Šidák).
    let alpha = 1.0 - (1.0 - 0.01f64).powf(1.0 / CHI2_TESTS);
    let p = chi2_p_value(&bsdf, wo.normalize(), 1_000_000, 7);
    eprintln!("{name}: chi-square p-value {p:.3}");
    assert!(p > alpha, "{name}: chi-square p-value {p:.3e} below {alpha:.3e}: sampling disagrees with the pdf");
    // At width 8 the same samples, so the same histogram and p-value (the AVX2 lanes' test).
    if crate::simd::x8::Avx2::detect().is_some() {
        let p8 = chi2_p_value_at(&bsdf, &bsdf, wo.normalize(), 1_000_000, 7, 8);
        assert_eq!(p.to_bits(), p8.to_bits(), "{name}: 8 lanes sample another distribution ({p8} vs {p})");
    } else {
        eprintln!("{name}: width 8 skipped: this CPU has no AVX2 with FMA");
    }
}

/// Each lane of the width-8 BSDFs, lanes of every kind mixed, samples and evaluates what
/// width 1 does for it, to the bit.
#[test]
fn eight_lanes_of_mixed_bsdfs_give_each_lane_the_width_1_bits() {
    if crate::simd::x8::Avx2::detect().is_none() {
        eprintln!("skipped: this CPU has no AVX2 with FMA (the width-8 lanes are never taken here)");
        return;
    }
    let kinds = [
        Bsdf::Diffuse(Diffuse { albedo: Vec3::splat(0.5).into() }),
        pbr(0.0, 0.4),
        Bsdf::Pbr(Pbr { base_color: Vec3::ONE.into(), metallic: 1.0, roughness: 0.8, f0: 0.04, multiscatter: true }),
        Bsdf::Conductor(Conductor { eta: Vec3::splat(0.2).into(), k: Vec3::splat(3.0).into(), alpha: 0.2 }),
        Bsdf::Conductor(Conductor { eta: Vec3::splat(0.2).into(), k: Vec3::splat(3.0).into(), alpha: 0.0 }),
        Bsdf::Dielectric(Dielectric { eta: 1.5, alpha: 0.2 }),
        Bsdf::Dielectric(Dielectric { eta: 1.0 / 1.5, alpha: 0.0 }),
        Bsdf::ThinDielectric(ThinDielectric { eta: 1.5, tint: Vec3::new(0.9, 0.8, 0.7).into() }),
    ];
    let fr = frame();
    let mut rng = Rng(11);
    for round in 0..4000 {
        let wo = Vec3::new(rng.next() - 0.5, rng.next() - 0.5, rng.next() - 0.3).normalize();
        let lanes: [Bsdf; 8] = std::array::from_fn(|j| kinds[(j * 3 + round) % kinds.len()]);
        let uc: [f32; 8] = std::array::from_fn(|_| rng.next());
        let u: [(f32, f32); 8] = std::array::from_fn(|_| (rng.next(), rng.next()));
        let got = sample8(&lanes, wo, uc, u).expect("AVX2");
        for j in 0..8 {
            let want = lanes[j].sample_f(&fr, wo, uc[j], u[j]);
            let bits = |s: &Option<BsdfSample>| {
                s.map(|s| (s.wi.to_array().map(f32::to_bits), s.weight.to_array().map(f32::to_bits), s.pdf.to_bits()))
            };
            assert_eq!(bits(&got[j]), bits(&want), "round {round} lane {j}: {:?}", lanes[j]);
        }
    }
}

fn pbr(metallic: f32, roughness: f32) -> Bsdf {
    Bsdf::Pbr(Pbr { base_color: Vec3::new(0.9, 0.6, 0.3).into(), metallic, roughness, f0: 0.04, multiscatter: false })
}

#[test]
fn chi2_detects_a_wrong_density() {
    // Sampling one roughness against the pdf of a slightly different one must fail.
    let wo = Vec3::new(0.4, -0.3, 0.7).normalize();
    let p = chi2_p_value_of(&pbr(0.0, 0.3), &pbr(0.0, 0.33), wo, 1_000_000, 7);
    assert!(p < 1e-6, "p-value {p:.3e}: the test cannot see a 10% roughness error");
}

#[test]
fn chi2_diffuse_and_pbr() {
    let wo = Vec3::new(0.4, -0.3, 0.7);
    check_chi2("diffuse", Bsdf::Diffuse(Diffuse { albedo: Vec3::splat(0.5).into() }), wo);
    for m in [0.0, 1.0] {
        for r in [0.05, 0.3, 1.0] {
            check_chi2(&format!("pbr metallic {m} roughness {r}"), pbr(m, r), wo);
        }
    }
}

#[test]
fn chi2_rough_conductor_and_dielectric() {
    let wo = Vec3::new(0.5, 0.2, 0.6);
    for a in [0.05, 0.3] {
        let c = Conductor { eta: Vec3::new(0.2, 0.9, 1.1).into(), k: Vec3::new(3.9, 2.4, 2.1).into(), alpha: a };
        check_chi2(&format!("rough conductor alpha {a}"), Bsdf::Conductor(c), wo);
        // Entering (eta 1.5) and leaving (1/1.5, with total internal reflection) glass: the
        // histogram covers both hemispheres, so reflection and transmission are tested.
        check_chi2(&format!("rough dielectric in, alpha {a}"), Bsdf::Dielectric(Dielectric { eta: 1.5, alpha: a }), wo);
        check_chi2(
            &format!("rough dielectric out, alpha {a}"),
            Bsdf::Dielectric(Dielectric { eta: 1.0 / 1.5, alpha: a }),
            wo,
        );
    }
}

#[test]
fn sample_weights_are_f_cos_over_pdf() {
    let fr = frame();
    let wo = Vec3::new(0.3, 0.1, 0.8).normalize();
    let bsdfs = [
        pbr(0.0, 0.4),
        pbr(1.0, 0.6),
        Bsdf::Pbr(Pbr {
            base_color: Vec3::new(0.9, 0.6, 0.3).into(),
            metallic: 1.0,
            roughness: 0.8,
            f0: 0.04,
            multiscatter: true,
        }),
        Bsdf::Conductor(Conductor { eta: Vec3::splat(0.2).into(), k: Vec3::splat(3.0).into(), alpha: 0.2 }),
        Bsdf::Dielectric(Dielectric { eta: 1.5, alpha: 0.2 }),
        Bsdf::Dielectric(Dielectric { eta: 1.0 / 1.5, alpha: 0.2 }),
    ];
    let mut rng = Rng(3);
    for b in bsdfs {
        for _ in 0..2000 {
            let Some(s) = b.sample_f(&fr, wo, rng.next(), (rng.next(), rng.next())) else { continue };
            let want = b.f(&fr, wo, s.wi) * s.wi.z.abs() / b.pdf(&fr, wo, s.wi);
            // Through a refraction the weight carries the 1/eta² of radiance transport, f too.
            let d = (s.weight - want).abs().max_element() / want.max_element().max(1e-3);
            assert!(d < 2e-3, "{b:?}: weight {} vs f cos / pdf {}", s.weight, want);
            assert!((s.pdf - b.pdf(&fr, wo, s.wi)).abs() <= 1e-3 * s.pdf.max(1.0), "{b:?}: pdf");
        }
    }
}

#[test]
fn smooth_lobes_conserve_energy() {
    // A smooth dielectric reflects F and transmits (1 - F) / eta² of the radiance; a thin one
    // reflects R and transmits 1 - R.
    let fr = frame();
    for eta in [1.5f32, 1.0 / 1.5] {
        let d = Bsdf::Dielectric(Dielectric { eta, alpha: 0.0 });
        let wo = Vec3::new(0.3, 0.0, 0.95).normalize();
        let (f, _, eta_it) = fresnel::dielectric(wo.z, eta);
        let (mut refl, mut trans) = (0.0f64, 0.0f64);
        let n = 20_000;
        let mut rng = Rng(5);
        for _ in 0..n {
            let s = d.sample_f(&fr, wo, rng.next(), (0.5, 0.5)).unwrap();
            if s.flags.reflection { refl += s.weight.x as f64 } else { trans += s.weight.x as f64 }
        }
        assert!((refl / n as f64 - f as f64).abs() < 0.01);
        assert!((trans / n as f64 - ((1.0 - f) / (eta_it * eta_it)) as f64).abs() < 0.01, "{eta}");
    }
    let t = ThinDielectric { eta: 1.5, tint: Vec3::ONE.into() };
    let r = t.reflectance(1.0);
    // Two surfaces of 0.04 with the inter-reflections: 2 R / (1 + R) = 0.0769.
    assert!((r - 0.08 / 1.04).abs() < 1e-5, "{r}");
}

/// The Appendix B table: E(μ) for baseColor (0.9, 0.6, 0.3), every roughness, metallic 0 and 1.
#[test]
fn pbr_directional_albedo_matches_appendix_b() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/gltf-pbr/albedo_table.json");
    let t: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let mu: Vec<f64> = t["mu"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    let fr = frame();
    let mut worst = 0.0f64;
    for case in t["cases"].as_array().unwrap() {
        let r = case["roughness"].as_f64().unwrap() as f32;
        for (m, key) in [(0.0f32, "metallic_0"), (1.0, "metallic_1")] {
            let b = pbr(m, r);
            for k in [0usize, 4, 12, 31] {
                let want = &case[key]["E_baseColor"][k];
                let c = mu[k] as f32;
                let wo = Vec3::new((1.0 - c * c).sqrt(), 0.0, c);
                // A stratified grid in u, the lobe choice by a scrambled uc: E = mean weight.
                let q = 384;
                let mut sum = glam::DVec3::ZERO;
                let mut rng = Rng(k as u64 * 31 + 7);
                for a in 0..q {
                    for bb in 0..q {
                        let u = ((a as f32 + rng.next()) / q as f32, (bb as f32 + rng.next()) / q as f32);
                        if let Some(s) = b.sample_f(&fr, wo, rng.next(), u) {
                            sum += s.weight.as_dvec3();
                        }
                    }
                }
                let e = sum / (q * q) as f64;
                for ch in 0..3 {
                    let w = want[ch].as_f64().unwrap();
                    let rel = (e[ch] - w).abs() / w;
                    worst = worst.max(rel);
                    assert!(rel < 0.01, "roughness {r} metallic {m} mu {c}: E {e:?} vs {w} (channel {ch})");
                }
            }
        }
    }
    eprintln!("pbr directional albedo: largest relative error {worst:.2e} over 56 cases");
}

/// With the option on, the rough metal gains what single scattering loses: Kulla-Conty puts
/// the white metal's albedo back near 1 (Blender's Multiscatter GGX does the same job; the
/// Cycles table in tests/data/gltf-pbr/cycles_compare.json shows by how much a Blender
/// render of the reference spheres is brighter).
#[test]
fn multiscatter_restores_the_rough_metals_energy() {
    let fr = frame();
    for r in [0.5f32, 0.75, 1.0] {
        let mut e = [0.0f64; 2];
        for (i, ms) in [false, true].into_iter().enumerate() {
            let b = Bsdf::Pbr(Pbr {
                base_color: Vec3::ONE.into(),
                metallic: 1.0,
                roughness: r,
                f0: 0.04,
                multiscatter: ms,
            });
            let wo = Vec3::new(0.6, 0.0, 0.8);
            let q = 256;
            let mut rng = Rng(9);
            let mut sum = 0.0f64;
            for a in 0..q {
                for bb in 0..q {
                    let u = ((a as f32 + rng.next()) / q as f32, (bb as f32 + rng.next()) / q as f32);
                    if let Some(s) = b.sample_f(&fr, wo, rng.next(), u) {
                        sum += s.weight.x as f64;
                    }
                }
            }
            e[i] = sum / (q * q) as f64;
        }
        assert!(
            e[1] > e[0] && (e[1] - 1.0).abs() < 0.02,
            "roughness {r}: single {:.3}, with multiscatter {:.3}",
            e[0],
            e[1]
        );
    }
}

#[test]
fn the_kinds_are_listed_in_the_order_of_their_discriminants() {
    // `Bsdfs` keeps a lane mask per kind at index `kind as usize`.
    for (i, k) in Kind::ALL.iter().enumerate() {
        assert_eq!(*k as usize, i, "{k:?}");
    }
}
