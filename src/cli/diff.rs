//! `bake diff A B`: two images (PNG or EXR) compared with the golden-test metric.

use std::path::Path;

use super::error::Error;
use crate::model::{ImageFormat, ToneMap};
use crate::post::display::DisplaySettings;
use crate::render::film::Image;

fn read(p: &Path) -> Result<Image, Error> {
    Ok(match ImageFormat::from_path(&p.to_string_lossy()) {
        Some(ImageFormat::Exr) => crate::output::read_exr(p)?,
        _ => crate::output::read_png(p)?,
    })
}

pub(super) fn run(a: &Path, b: &Path, threshold: f32, out: Option<&Path>) -> Result<(), Error> {
    let (ia, ib) = (read(a)?, read(b)?);
    let d = crate::compare::diff(&ia, &ib, threshold)?;
    println!(
        "{:.3}% of pixels differ by more than {threshold}; max {:.5}, mean {:.6}, RMSE {:.6}",
        d.failing_fraction * 100.0,
        d.max_abs,
        d.mean_abs,
        d.rmse
    );
    if let Some(out) = out {
        let img = crate::compare::diff_image(&ia, &ib);
        let disp = DisplaySettings { tonemap: ToneMap::Clamp, exposure: 0.0 };
        crate::output::write_atomic(out, &crate::output::encode_png(&img, 8, disp)?)?;
    }
    Ok(())
}
