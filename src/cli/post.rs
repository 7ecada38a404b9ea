//! `bake post`: a post chain on existing images (PNG or EXR, one file or a numbered
//! sequence), with the same pass code a bake's `[[post]]` runs.

use std::path::PathBuf;

use super::args::PostArgs;
use super::error::{Error, usage};
use crate::model::{ExrPrecision, ImageFormat, ToneMap};
use crate::post::display::DisplaySettings;
use crate::post::pipeline::{self, Stage};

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
            let out = pipeline::process(&passes, &film, None, None, disp).map_err(|e| usage(e.to_string()))?;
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
            let (img, found) = pipeline::process_u8(&passes, &img).map_err(|_| {
                usage("joint-bilateral needs the renderer's albedo/normal buffers; it runs in a bake's [[post]]")
            })?;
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
