//! A chain of post passes, from `--pass NAME:key=value,...` or a scene's `[[post]]` tables.
//!
//! Filters run on the linear HDR film (stage "linear", the default for `gaussian`,
//! `bilateral`, `joint-bilateral`; sigma_color in radiance units) or on the 8-bit display
//! image after tone mapping (stage "display": OpenCV's 8-bit semantics, sigma_color on the
//! 0..255 scale). Analysis passes (`harris`, `harris-overlay`, `canny`, `edges-overlay`)
//! always run on the display image: Harris on its grey (0..255 floats), Canny on its 8-bit
//! grey, grey = OpenCV's 0.299 R + 0.587 G + 0.114 B in fixed point.

use super::denoise::{self, Input};
use super::display::{DisplaySettings, from_f32, to_display_u8, to_f32};
use super::overlay::{draw_marks, paint_mask};
use super::{ImageF32, ImageU8, features, filters};
pub use crate::model::post::{Denoiser, Guide, Mark, OidnGuides, OidnQuality, Pass, PostPass, Stage};
use crate::render::film::Image;
use crate::suggest::closest as closest_key;

/// The passes by name.
const PASSES: [&str; 8] =
    ["gaussian", "bilateral", "joint-bilateral", "denoise", "harris", "harris-overlay", "canny", "edges-overlay"];

/// A pass that cannot be built or run as given.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PostError {
    #[error("unknown post pass \"{name}\"{hint} (passes: {})", PASSES.join(", "))]
    UnknownPass { name: String, hint: String },
    #[error("{pass}: unknown parameter `{key}`{hint} (parameters: {allowed})")]
    UnknownParameter { pass: String, key: String, hint: String, allowed: String },
    /// A parameter's value is out of range or of the wrong kind; `message` says what was expected.
    #[error("{pass}: {message}")]
    BadParameter { pass: String, message: String },
    #[error("--pass {spec}: expected key=value, found \"{item}\"")]
    Syntax { spec: String, item: String },
    #[error(
        "{0} needs the renderer's albedo/normal buffers (it runs in a bake, or on an EXR with albedo.* and N.* or denoise.* channels)"
    )]
    MissingGuides(&'static str),
    #[error(
        "denoise needs the renderer's half buffers (it runs in a bake, or on an EXR rendered with [output] aovs = [\"denoise\"]): {0}"
    )]
    MissingDenoiseData(String),
    #[error(transparent)]
    Oidn(#[from] super::oidn::OidnError),
}

/// Builds a pass from its name and (key, value) parameters.
pub fn build(name: &str, params: &[(String, String)]) -> Result<PostPass, PostError> {
    let names = PASSES;
    let bad = |message: String| PostError::BadParameter { pass: name.to_string(), message };
    let allowed: &[&str] = match name {
        "gaussian" => &["sigma", "stage"],
        "bilateral" => &["d", "sigma_color", "sigma_space", "stage"],
        "joint-bilateral" => &["d", "sigma_color", "sigma_space", "guide", "sigma_value"],
        "harris" => &["block", "ksize", "k", "threshold"],
        "harris-overlay" => &["block", "ksize", "k", "threshold", "mark", "size", "color"],
        "denoise" => &["method", "radius", "outliers", "outlier_threshold", "guides", "quality", "library"],
        "canny" => &["low", "high"],
        "edges-overlay" => &["low", "high", "color"],
        _ => {
            let hint = closest_key(name, &names).map(|s| format!("; did you mean \"{s}\"?")).unwrap_or_default();
            return Err(PostError::UnknownPass { name: name.to_string(), hint });
        }
    };
    for (k, _) in params {
        if !allowed.contains(&k.as_str()) {
            let hint = closest_key(k, allowed).map(|s| format!("; did you mean `{s}`?")).unwrap_or_default();
            return Err(PostError::UnknownParameter {
                pass: name.to_string(),
                key: k.clone(),
                hint,
                allowed: allowed.join(", "),
            });
        }
    }
    let get = |k: &str| params.iter().rev().find(|(p, _)| p == k).map(|(_, v)| v.as_str());
    let num = |k: &str, default: f64, ok: &dyn Fn(f64) -> bool, what: &str| -> Result<f64, PostError> {
        match get(k) {
            None => Ok(default),
            Some(v) => {
                let x: f64 = v.parse().map_err(|_| bad(format!("{k}={v} is not a number")))?;
                if x.is_finite() && ok(x) { Ok(x) } else { Err(bad(format!("{k}={v}: expected {what}"))) }
            }
        }
    };
    let color = |default: [f32; 3]| -> Result<[f32; 3], PostError> {
        match get("color") {
            None => Ok(default),
            Some(v) => {
                let named = match v {
                    "red" => Some([1.0, 0.0, 0.0]),
                    "green" => Some([0.0, 1.0, 0.0]),
                    "blue" => Some([0.0, 0.0, 1.0]),
                    "yellow" => Some([1.0, 1.0, 0.0]),
                    "cyan" => Some([0.0, 1.0, 1.0]),
                    "magenta" => Some([1.0, 0.0, 1.0]),
                    "white" => Some([1.0, 1.0, 1.0]),
                    _ => None,
                };
                if let Some(c) = named {
                    return Ok(c);
                }
                let c: Vec<f32> = v
                    .trim_matches(['[', ']'])
                    .split([';', ' ', '/'])
                    .filter(|s| !s.is_empty())
                    .map(|s| s.parse::<f32>())
                    .collect::<Result<_, _>>()
                    .map_err(|_| bad(format!("color={v}: expected a name (red, green, ...) or r;g;b in 0..1")))?;
                if c.len() != 3 || c.iter().any(|x| !(0.0..=1.0).contains(x)) {
                    return Err(bad(format!("color={v}: expected r;g;b in 0..1")));
                }
                Ok([c[0], c[1], c[2]])
            }
        }
    };
    let stage = match get("stage") {
        None | Some("linear") => Stage::Linear,
        Some("display") => Stage::Display,
        Some(s) => return Err(bad(format!("stage={s}: expected linear or display"))),
    };
    let pos = |x: f64| x > 0.0;
    let pass = match name {
        "gaussian" => Pass::Gaussian { sigma: num("sigma", 2.0, &pos, "a positive sigma")? },
        "bilateral" | "joint-bilateral" => {
            let d = num(
                "d",
                9.0,
                &|x| x.fract() == 0.0 && x <= 101.0,
                "a whole window diameter <= 101 (<= 0: from sigma_space)",
            )? as i32;
            let sigma_color =
                num("sigma_color", if stage == Stage::Display { 25.0 } else { 0.1 }, &pos, "a positive sigma")?;
            let sigma_space = num("sigma_space", 3.0, &pos, "a positive sigma")?;
            if name == "bilateral" {
                Pass::Bilateral { d, sigma_color, sigma_space }
            } else {
                let guide = match get("guide").unwrap_or("albedo-normal") {
                    "albedo" => Guide::Albedo,
                    "normal" => Guide::Normal,
                    "albedo-normal" => Guide::AlbedoNormal,
                    g => return Err(bad(format!("guide={g}: expected albedo, normal or albedo-normal"))),
                };
                let sigma_value = match get("sigma_value") {
                    None => None,
                    Some(_) => Some(num("sigma_value", 1.0, &pos, "a positive sigma in radiance units")?),
                };
                Pass::JointBilateral { d, sigma_color, sigma_space, guide, sigma_value }
            }
        }
        "denoise" => {
            let only = |keys: &[&str], method: &str| match keys.iter().find(|k| get(k).is_some()) {
                Some(k) => Err(bad(format!("`{k}` is not a parameter of method={method}"))),
                None => Ok(()),
            };
            let method = match get("method").unwrap_or("nfor") {
                "nfor" => {
                    only(&["guides", "quality", "library"], "nfor")?;
                    let radius =
                        num("radius", 3.0, &|x| x.fract() == 0.0 && (1.0..=20.0).contains(&x), "a whole radius 1..20")?;
                    let threshold = num("outlier_threshold", 4.0, &|x| x >= 1.0, "a threshold >= 1")?;
                    let outliers = match get("outliers").unwrap_or("keep") {
                        "keep" if get("outlier_threshold").is_some() => {
                            return Err(bad("`outlier_threshold` is for outliers=clamp".into()));
                        }
                        "keep" => None,
                        "clamp" => Some(threshold as f32),
                        o => return Err(bad(format!("outliers={o}: expected keep or clamp"))),
                    };
                    Denoiser::Nfor { radius: radius as usize, outliers }
                }
                "oidn" => {
                    only(&["radius", "outliers", "outlier_threshold"], "oidn")?;
                    let guides = match get("guides").unwrap_or("albedo-normal") {
                        "albedo-normal" => OidnGuides::AlbedoNormal,
                        "albedo" => OidnGuides::Albedo,
                        "none" => OidnGuides::None,
                        g => return Err(bad(format!("guides={g}: expected albedo-normal, albedo or none"))),
                    };
                    let quality = match get("quality").unwrap_or("default") {
                        "default" => OidnQuality::Default,
                        "fast" => OidnQuality::Fast,
                        "balanced" => OidnQuality::Balanced,
                        "high" => OidnQuality::High,
                        q => return Err(bad(format!("quality={q}: expected default, fast, balanced or high"))),
                    };
                    Denoiser::Oidn { guides, quality, library: get("library").map(std::path::PathBuf::from) }
                }
                m => {
                    let hint =
                        closest_key(m, &["nfor", "oidn"]).map(|s| format!(" (did you mean {s}?)")).unwrap_or_default();
                    return Err(bad(format!("method={m}: expected nfor or oidn{hint}")));
                }
            };
            Pass::Denoise { method }
        }
        "harris" | "harris-overlay" => {
            num("ksize", 3.0, &|x| x == 3.0, "3 (the Sobel aperture supported)")?;
            let block = num(
                "block",
                3.0,
                &|x| x.fract() == 0.0 && (1.0..=31.0).contains(&x) && x % 2.0 == 1.0,
                "an odd block size 1..31",
            )? as usize;
            let k = num("k", 0.04, &|x| (0.0..=0.25).contains(&x), "k in 0..0.25 (typically 0.04-0.06)")? as f32;
            let threshold =
                num("threshold", 0.01, &|x| (0.0..1.0).contains(&x), "a fraction of the maximum response in 0..1")?
                    as f32;
            let overlay = if name == "harris-overlay" {
                let mark = match get("mark").unwrap_or("cross") {
                    "cross" => Mark::Cross,
                    "circle" => Mark::Circle,
                    m => return Err(bad(format!("mark={m}: expected cross or circle"))),
                };
                let size = num("size", 3.0, &|x| x.fract() == 0.0 && (1.0..=64.0).contains(&x), "a size 1..64 pixels")?
                    as usize;
                Some((mark, size, color([1.0, 0.0, 0.0])?))
            } else {
                None
            };
            Pass::Harris { block, k, threshold, overlay }
        }
        _ => {
            let low = num("low", 50.0, &|x| x >= 0.0, "a threshold >= 0")?;
            let high = num("high", 150.0, &|x| x >= low, "a threshold >= low")?;
            let overlay = if name == "edges-overlay" { Some(color([0.0, 1.0, 0.0])?) } else { None };
            Pass::Canny { low, high, overlay }
        }
    };
    let stage = match &pass {
        Pass::Harris { .. } | Pass::Canny { .. } => Stage::Display,
        Pass::JointBilateral { .. } | Pass::Denoise { .. } => Stage::Linear,
        _ => stage,
    };
    Ok(PostPass { pass, stage })
}

/// Parses `NAME` or `NAME:key=value,key=value` (colours as r;g;b).
pub fn parse(spec: &str) -> Result<PostPass, PostError> {
    let (name, rest) = spec.split_once(':').unwrap_or((spec, ""));
    let mut params = Vec::new();
    for kv in rest.split(',').filter(|s| !s.trim().is_empty()) {
        let (k, v) =
            kv.split_once('=').ok_or_else(|| PostError::Syntax { spec: spec.to_string(), item: kv.to_string() })?;
        params.push((k.trim().to_string(), v.trim().to_string()));
    }
    build(name.trim(), &params)
}

/// What analysis passes found in a frame.
#[derive(Debug, Default, Clone, serde::Serialize)]
pub struct Findings {
    pub corners: Vec<[usize; 2]>,
    pub edge_pixels: usize,
}

/// Auxiliary buffers the guided passes use (film size): albedo and normal (3 channels each)
/// for the joint bilateral, the half buffers for the denoiser.
#[derive(Default, Clone, Copy)]
pub struct Guides<'a> {
    pub albedo: Option<&'a ImageF32>,
    pub normal: Option<&'a ImageF32>,
    pub denoise: Option<&'a Input>,
}

/// Runs the linear-stage passes on film (f32, 1 or 3 channels).
pub fn apply_linear(passes: &[PostPass], img: &ImageF32, guides: &Guides) -> Result<ImageF32, PostError> {
    let mut img = img.clone();
    for p in passes.iter().filter(|p| p.stage == Stage::Linear) {
        img = match &p.pass {
            Pass::Gaussian { sigma } => filters::gaussian_f32(&img, *sigma),
            Pass::Bilateral { d, sigma_color, sigma_space } => {
                filters::bilateral_f32(&img, *d, *sigma_color, *sigma_space)
            }
            Pass::JointBilateral { d, sigma_color, sigma_space, guide, sigma_value } => {
                let missing = || PostError::MissingGuides("joint-bilateral");
                let g = match guide {
                    Guide::Albedo => guides.albedo.ok_or_else(missing)?.clone(),
                    Guide::Normal => guides.normal.ok_or_else(missing)?.clone(),
                    Guide::AlbedoNormal => {
                        let (a, n) = (guides.albedo.ok_or_else(missing)?, guides.normal.ok_or_else(missing)?);
                        let mut g = ImageF32::new(a.width, a.height, 6);
                        for i in 0..a.width * a.height {
                            g.data[i * 6..i * 6 + 3].copy_from_slice(&a.data[i * 3..i * 3 + 3]);
                            g.data[i * 6 + 3..i * 6 + 6].copy_from_slice(&n.data[i * 3..i * 3 + 3]);
                        }
                        g
                    }
                };
                filters::joint_bilateral(&img, &g, *d, *sigma_color, *sigma_space, *sigma_value)
            }
            Pass::Denoise { method: Denoiser::Oidn { guides: which, quality, library } } => {
                let oidn = super::oidn::Oidn::load(library.as_deref())?;
                let missing = || PostError::MissingGuides("denoise with method=oidn");
                let albedo = match which {
                    OidnGuides::None => None,
                    OidnGuides::Albedo | OidnGuides::AlbedoNormal => Some(guides.albedo.ok_or_else(missing)?),
                };
                let normal = match which {
                    OidnGuides::None | OidnGuides::Albedo => None,
                    OidnGuides::AlbedoNormal => Some(guides.normal.ok_or_else(missing)?),
                };
                if img.channels != 3 {
                    return Err(PostError::BadParameter {
                        pass: "denoise".into(),
                        message: format!("method=oidn denoises RGB, not {} channels", img.channels),
                    });
                }
                oidn.denoise(&img, albedo, normal, *quality, rayon::current_num_threads())?
            }
            Pass::Denoise { method: Denoiser::Nfor { radius, outliers } } => {
                let input = guides.denoise.ok_or_else(|| PostError::MissingDenoiseData("none given".into()))?;
                if img.channels != 3 || (input.width, input.height) != (img.width, img.height) {
                    return Err(PostError::MissingDenoiseData(format!(
                        "its buffers are {}x{}, the image {}x{} with {} channels",
                        input.width, input.height, img.width, img.height, img.channels
                    )));
                }
                // The denoiser reads the halves, not the image: it goes first in a chain.
                let settings = denoise::Settings { radius: *radius, outliers: *outliers, ..Default::default() };
                let [r, g, b] = denoise::denoise(input, &settings);
                let mut out = ImageF32::new(img.width, img.height, 3);
                for i in 0..img.width * img.height {
                    out.data[i * 3..i * 3 + 3].copy_from_slice(&[r[i], g[i], b[i]]);
                }
                out
            }
            Pass::Harris { .. } | Pass::Canny { .. } => unreachable!("analysis passes run on the display image"),
        };
    }
    Ok(img)
}

/// A frame after its post passes: the film (what EXR receives), the display image when
/// display-stage passes ran (what PNG receives then), and what analysis passes found.
pub struct Processed {
    pub film: Image,
    pub display: Option<ImageU8>,
    pub findings: Findings,
}

/// The renderer's buffers of a frame, for the guided passes.
#[derive(Default, Clone, Copy)]
pub struct Aux<'a> {
    pub albedo: Option<&'a Image>,
    pub normal: Option<&'a Image>,
    pub denoise: Option<&'a Input>,
}

/// The denoiser's input from a frame's `denoise` layer.
pub fn denoise_input(layer: &crate::render::film::Layer, width: u32, height: u32) -> Result<Input, PostError> {
    let get = |name: &str| layer.channels.iter().find(|(c, _)| *c == name).map(|(_, v)| v.as_slice());
    Input::from_channels(width as usize, height as usize, get).map_err(|e| PostError::MissingDenoiseData(e.to_string()))
}

/// Runs `passes` on a frame: the linear-stage ones on the film (guided by `aux` where they
/// need it), then the display-stage ones on its tone-mapped 8-bit image.
pub fn process(passes: &[PostPass], film: &Image, aux: Aux, display: DisplaySettings) -> Result<Processed, PostError> {
    if passes.is_empty() {
        return Ok(Processed { film: film.clone(), display: None, findings: Findings::default() });
    }
    let (a, n) = (aux.albedo.map(to_f32), aux.normal.map(to_f32));
    let guides = Guides { albedo: a.as_ref(), normal: n.as_ref(), denoise: aux.denoise };
    let lin = apply_linear(passes, &to_f32(film), &guides)?;
    let film = from_f32(&lin);
    let (display, findings) = if passes.iter().any(|p| p.stage == Stage::Display) {
        let (d, f) = apply_display(passes, &to_display_u8(&film, display));
        (Some(d), f)
    } else {
        (None, Findings::default())
    };
    Ok(Processed { film, display, findings })
}

/// Runs `passes` on an 8-bit image with OpenCV's 8-bit semantics (every pass at the display
/// stage; grey stays grey). The guided passes need a render's buffers, and the denoisers the
/// linear film: both are refused.
pub fn process_u8(passes: &[PostPass], img: &ImageU8) -> Result<(ImageU8, Findings), PostError> {
    if let Some(p) = passes.iter().find(|p| p.needs_guides()) {
        return Err(PostError::MissingGuides(p.name()));
    }
    if let Some(p) = passes.iter().find(|p| matches!(p.pass, Pass::Denoise { .. })) {
        return Err(PostError::BadParameter {
            pass: p.name().into(),
            message: "it denoises the linear HDR film, not an 8-bit image: give it an EXR".into(),
        });
    }
    let as_display: Vec<PostPass> = passes.iter().map(|p| PostPass { stage: Stage::Display, ..p.clone() }).collect();
    Ok(apply_display(&as_display, img))
}

/// OpenCV's BGR2GRAY / RGB2GRAY in fixed point (coefficients 0.299, 0.587, 0.114 in 1/2^14).
pub fn grey_u8(img: &ImageU8) -> ImageU8 {
    if img.channels == 1 {
        return img.clone();
    }
    let data = img
        .data
        .chunks_exact(3)
        .map(|p| ((p[0] as u32 * 4899 + p[1] as u32 * 9617 + p[2] as u32 * 1868 + (1 << 13)) >> 14) as u8)
        .collect();
    ImageU8 { width: img.width, height: img.height, channels: 1, data }
}

/// Runs the display-stage passes on an 8-bit image (grey or RGB), in order.
pub fn apply_display(passes: &[PostPass], img: &ImageU8) -> (ImageU8, Findings) {
    let mut img = img.clone();
    let mut found = Findings::default();
    for p in passes.iter().filter(|p| p.stage == Stage::Display) {
        match &p.pass {
            Pass::Gaussian { sigma } => img = filters::gaussian_u8(&img, *sigma),
            Pass::Bilateral { d, sigma_color, sigma_space } => {
                img = filters::bilateral_u8(&img, *d, *sigma_color, *sigma_space)
            }
            Pass::JointBilateral { .. } | Pass::Denoise { .. } => unreachable!("guided passes run on the linear film"),
            Pass::Harris { block, k, threshold, overlay } => {
                let g = grey_u8(&img).to_f32();
                let r = features::harris(&g, *block, *k, false);
                found.corners = features::harris_corners(&r, img.width, img.height, *threshold);
                if let Some((mark, size, color)) = overlay {
                    img = overlay_u8(&img, |f| draw_marks(f, &found.corners, *mark, *size, *color));
                }
            }
            Pass::Canny { low, high, overlay } => {
                let e = features::canny(&grey_u8(&img), *low, *high);
                found.edge_pixels = e.data.iter().filter(|&&v| v != 0).count();
                match overlay {
                    Some(color) => img = overlay_u8(&img, |f| paint_mask(f, &e.data, *color)),
                    None => img = e,
                }
            }
        }
    }
    (img, found)
}

/// Draws on an 8-bit image through a float RGB copy (colours in 0..1); grey becomes RGB.
fn overlay_u8(img: &ImageU8, draw: impl FnOnce(&mut ImageF32)) -> ImageU8 {
    let mut f = ImageF32::new(img.width, img.height, 3);
    for i in 0..img.width * img.height {
        for k in 0..3 {
            f.data[i * 3 + k] = img.data[i * img.channels + if img.channels == 3 { k } else { 0 }] as f32 / 255.0;
        }
    }
    draw(&mut f);
    ImageU8 {
        width: img.width,
        height: img.height,
        channels: 3,
        data: f.data.iter().map(|v| (v * 255.0 + 0.5) as u8).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_passes_with_suggestions() {
        let p = parse("bilateral:d=9,sigma_color=25,sigma_space=3,stage=display").unwrap();
        assert_eq!(
            p,
            PostPass { pass: Pass::Bilateral { d: 9, sigma_color: 25.0, sigma_space: 3.0 }, stage: Stage::Display }
        );
        assert!(parse("gausian").unwrap_err().to_string().contains("did you mean \"gaussian\""));
        assert!(parse("canny:lo=3").unwrap_err().to_string().contains("did you mean `low`"));
        assert!(parse("canny:low=200,high=100").unwrap_err().to_string().contains(">= low"));
        assert_eq!(parse("harris-overlay:color=0;1;0").unwrap().stage, Stage::Display);
    }

    #[test]
    fn denoise_parses_each_method_with_its_own_parameters() {
        assert_eq!(
            parse("denoise").unwrap().pass,
            Pass::Denoise { method: Denoiser::Nfor { radius: 3, outliers: None } }
        );
        assert_eq!(
            parse("denoise:method=oidn,guides=albedo,quality=high,library=/l/libOpenImageDenoise.so.2").unwrap().pass,
            Pass::Denoise {
                method: Denoiser::Oidn {
                    guides: OidnGuides::Albedo,
                    quality: OidnQuality::High,
                    library: Some("/l/libOpenImageDenoise.so.2".into())
                }
            }
        );
        let p = parse("denoise:method=oidn,guides=none").unwrap();
        assert!(!p.needs_guides(), "no guide asked for, none needed");
        assert!(parse("denoise:method=oidn").unwrap().needs_guides());
        assert!(parse("denoise:method=oidn,radius=2").unwrap_err().to_string().contains("`radius` is not a parameter"));
        assert_eq!(
            parse("denoise:outliers=clamp").unwrap().pass,
            Pass::Denoise { method: Denoiser::Nfor { radius: 3, outliers: Some(4.0) } }
        );
        assert_eq!(
            parse("denoise:outliers=clamp,outlier_threshold=2").unwrap().pass,
            Pass::Denoise { method: Denoiser::Nfor { radius: 3, outliers: Some(2.0) } }
        );
        assert!(parse("denoise:outlier_threshold=2").unwrap_err().to_string().contains("outliers=clamp"));
        assert!(parse("denoise:outliers=drop").unwrap_err().to_string().contains("expected keep or clamp"));
        assert!(parse("denoise:method=oidn,outliers=clamp").unwrap_err().to_string().contains("not a parameter"));
        assert!(parse("denoise:library=x").unwrap_err().to_string().contains("method=nfor"));
        assert!(parse("denoise:method=oidm").unwrap_err().to_string().contains("did you mean oidn"));
        assert!(parse("denoise:method=oidn,guides=normal").unwrap_err().to_string().contains("albedo-normal"));
        // An 8-bit image has no guides to give.
        let img = ImageU8 { width: 1, height: 1, channels: 3, data: vec![0; 3] };
        let e = process_u8(&[parse("denoise:method=oidn").unwrap()], &img).unwrap_err();
        assert!(e.to_string().starts_with("denoise needs"), "{e}");
        // Nor has it a linear film, which a denoiser without guides still needs.
        let e = process_u8(&[parse("denoise:method=oidn,guides=none").unwrap()], &img).unwrap_err();
        assert!(e.to_string().contains("give it an EXR"), "{e}");
    }

    #[test]
    fn grey_conversion_is_opencvs() {
        let img = ImageU8 { width: 2, height: 1, channels: 3, data: vec![255, 0, 0, 10, 200, 30] };
        // cv2.cvtColor(RGB2GRAY): 76 for pure red, 0.299*10+0.587*200+0.114*30 = 123.8 -> 124
        assert_eq!(grey_u8(&img).data, vec![76, 124]);
    }
}
