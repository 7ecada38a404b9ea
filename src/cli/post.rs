//! `bake post`: a post chain on existing images (PNG or EXR, one file or a numbered
//! sequence), with the same pass code a bake's `[[post]]` runs.

use std::path::PathBuf;

use super::args::PostArgs;
use super::error::{Error, usage};
use crate::model::{ExrPrecision, ImageFormat, ToneMap};
use crate::post::display::DisplaySettings;
use crate::post::pipeline::{self, Stage};
use crate::render::film::Image;

/// The renderer's buffers an EXR carries, for the guided passes: `albedo.*` and `N.*` (or,
/// better, the sample-averaged ones of `denoise.*`) and the denoiser's half buffers.
struct Aux {
    albedo: Option<Image>,
    normal: Option<Image>,
    denoise: Option<crate::post::denoise::Input>,
}

impl Aux {
    fn from_exr(path: &std::path::Path, film: &Image) -> Result<Aux, Error> {
        let (w, h, channels) = crate::output::read_exr_channels(path)?;
        let get = |name: &str| channels.iter().find(|(c, _)| c == name).map(|(_, v)| v.as_slice());
        let n = (w * h) as usize;
        let image = |names: [&str; 3]| -> Option<Image> {
            let [a, b, c] = names.map(|k| get(k).filter(|v| v.len() == n));
            let (a, b, c) = (a?, b?, c?);
            let mut img = Image::new(w, h);
            for i in 0..n {
                img.pixels[i] = glam::Vec3::new(a[i], b[i], c[i]);
            }
            Some(img)
        };
        let denoise = crate::post::denoise::Input::from_channels(w as usize, h as usize, get).ok();
        // The denoiser's features are means over the samples, which is what a guide wants
        // (the `N` layer is the normal at the pixel's centre).
        let (albedo, normal) = match &denoise {
            Some(d) => {
                let mean = |k: usize| {
                    let mut img = Image::new(w, h);
                    for i in 0..n {
                        let v = |half: usize| {
                            glam::Vec3::new(
                                d.features[half][k][i],
                                d.features[half][k + 1][i],
                                d.features[half][k + 2][i],
                            )
                        };
                        img.pixels[i] = 0.5 * (v(0) + v(1));
                    }
                    img
                };
                let mut normal = mean(3);
                for p in normal.pixels.iter_mut() {
                    *p = p.normalize_or_zero();
                }
                (Some(mean(0)), Some(normal))
            }
            None => (image(["albedo.R", "albedo.G", "albedo.B"]), image(["N.X", "N.Y", "N.Z"])),
        };
        if (w, h) != (film.width, film.height) {
            return Err(usage(format!("{}: its layers' size differs from its RGB's", path.display())));
        }
        Ok(Aux { albedo, normal, denoise })
    }

    fn borrow(&self) -> pipeline::Aux<'_> {
        pipeline::Aux { albedo: self.albedo.as_ref(), normal: self.normal.as_ref(), denoise: self.denoise.as_ref() }
    }
}

pub(super) fn run(a: PostArgs) -> Result<(), Error> {
    let mut passes = Vec::new();
    if let Some(sc) = &a.scene {
        passes.extend(super::job::load(sc)?.post);
    }
    for p in &a.passes {
        passes.push(pipeline::parse(p).map_err(|e| usage(format!("--pass: {e}")))?);
    }
    if passes.is_empty() {
        return Err(usage("no passes: give --pass NAME:key=value,... or --scene"));
    }
    let pattern_in = crate::output::pattern::has_frame(&a.input);
    let frames: Vec<Option<i64>> = match (&a.frames, pattern_in) {
        (Some(f), true) => {
            crate::frames::parse(f, 1).map_err(|e| usage(format!("--frames: {e}")))?.into_iter().map(Some).collect()
        }
        (None, false) => vec![None],
        (Some(_), false) => {
            return Err(usage(format!("--frames given, but the input \"{}\" has no {{frame}} placeholder", a.input)));
        }
        (None, true) => return Err(usage(format!("the input \"{}\" is a pattern: give --frames", a.input))),
    };
    if frames.len() > 1 && !crate::output::pattern::has_frame(&a.output) {
        return Err(usage("several frames need an output pattern with {frame}"));
    }
    let out_fmt =
        ImageFormat::from_path(&a.output).ok_or_else(|| usage(format!("-o {}: expected .png or .exr", a.output)))?;
    let has_display = passes.iter().any(|p| p.stage == Stage::Display);
    let bar = indicatif::ProgressBar::new(frames.len() as u64);
    if a.quiet || frames.len() == 1 {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let expand = |p: &str, f: Option<i64>| -> Result<PathBuf, Error> {
        Ok(PathBuf::from(match f {
            Some(f) => crate::output::pattern::expand(p, f)?,
            None => p.to_string(),
        }))
    };
    let disp = DisplaySettings { tonemap: ToneMap::Clamp, exposure: 0.0 };
    for f in frames {
        let input = expand(&a.input, f)?;
        let output = expand(&a.output, f)?;
        let is_exr = ImageFormat::from_path(&input.to_string_lossy()) == Some(ImageFormat::Exr);
        let (bytes, found) = if is_exr {
            if out_fmt == ImageFormat::Exr && has_display {
                return Err(usage("display-stage passes (overlays, Harris, Canny) need a PNG output"));
            }
            let film = crate::output::read_exr(&input)?;
            let aux = if passes.iter().any(|p| p.needs_guides()) { Some(Aux::from_exr(&input, &film)?) } else { None };
            let out = match &aux {
                Some(a) => pipeline::process(&passes, &film, a.borrow(), disp),
                None => pipeline::process(&passes, &film, pipeline::Aux::default(), disp),
            }?;
            let bytes = match (out_fmt, &out.display) {
                (ImageFormat::Exr, _) => crate::output::encode_exr(&out.film, ExrPrecision::F32)?,
                (ImageFormat::Png, Some(d)) => crate::output::encode_png_u8(d)?,
                (ImageFormat::Png, None) => crate::output::encode_png(&out.film, 8, disp)?,
            };
            (bytes, out.findings)
        } else {
            // An 8-bit PNG: every pass runs with OpenCV's 8-bit semantics, grey stays grey.
            if out_fmt == ImageFormat::Exr {
                return Err(usage("an 8-bit PNG input gives a PNG output"));
            }
            let img = crate::output::read_png_u8(&input)?;
            let (img, found) = pipeline::process_u8(&passes, &img)?;
            (crate::output::encode_png_u8(&img)?, found)
        };
        crate::output::write_atomic(&output, &bytes)?;
        if let Some(c) = &a.corners {
            let json = serde_json::json!({"frame": f, "image": input.display().to_string(), "count": found.corners.len(), "corners": found.corners});
            let text = serde_json::to_string_pretty(&json).expect("JSON of numbers and names");
            crate::output::write_atomic(&expand(c, f)?, text.as_bytes())?;
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(())
}
