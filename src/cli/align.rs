//! `bake align SOURCE TARGET`: rigid registration (ICP) of two point-set files, printed (or
//! as JSON) in forms to paste into a scene, and optionally applied to the source.

use super::args::AlignArgs;
use super::error::{Error, usage};
use crate::align::{IcpOptions, icp};
use crate::io::points;

pub(super) fn run(a: AlignArgs) -> Result<(), Error> {
    let src = points::load(&a.source)?;
    let dst = points::load(&a.target)?;
    let init = match &a.init {
        Some(s) => parse_init(s).map_err(|e| usage(e.to_string()))?,
        None => glam::DMat4::IDENTITY,
    };
    let opts = IcpOptions {
        method: a.method.into(),
        max_iterations: a.max_iterations,
        max_distance: a.max_distance,
        init,
        tolerance: a.tolerance,
        trim: a.trim,
        coarse_to_fine: a.coarse_to_fine,
        ..Default::default()
    };
    let verbose = a.verbose && !a.json;
    let t0 = std::time::Instant::now();
    let r = icp(&src, &dst, &opts, &|i, s| {
        if verbose {
            eprintln!("iteration {i:3}: inlier fraction {:.6}, RMSE {:.6e}", s.fitness, s.rmse);
        }
    })?;
    let seconds = t0.elapsed().as_secs_f64();
    let (_, rot, t) = r.transform.to_scale_rotation_translation();
    let m = glam::DMat3::from_mat4(r.transform);
    let rows: Vec<[f64; 3]> = (0..3).map(|i| [m.col(0)[i], m.col(1)[i], m.col(2)[i]]).collect();
    let e = crate::math::rotation::to_euler(&m, glam::EulerRot::XYZ).map(f64::to_degrees);
    let q = [rot.w, rot.x, rot.y, rot.z];
    if a.json {
        let j = serde_json::json!({
            "rotation": rows, "translation": t.to_array(), "quaternion": q, "euler_xyz_deg": e,
            "rmse": r.rmse, "inlier_fraction": r.fitness, "iterations": r.iterations, "converged": r.converged,
            "max_distance": r.max_distance, "seconds": seconds,
            "source_points": src.points.len(), "target_points": dst.points.len(),
        });
        println!("{}", serde_json::to_string_pretty(&j).expect("JSON of numbers"));
    } else {
        println!(
            "{} ({} points) -> {} ({} points), {:?}",
            a.source.display(),
            src.points.len(),
            a.target.display(),
            dst.points.len(),
            a.method
        );
        println!("rotation (rows):");
        for row in &rows {
            println!("  [{:+.9}, {:+.9}, {:+.9}]", row[0], row[1], row[2]);
        }
        println!("quaternion [w, x, y, z]: [{:.9}, {:.9}, {:.9}, {:.9}]", q[0], q[1], q[2], q[3]);
        println!("euler XYZ (deg): [{:.6}, {:.6}, {:.6}]", e[0], e[1], e[2]);
        println!("translation: [{:.9}, {:.9}, {:.9}]", t.x, t.y, t.z);
        println!(
            "RMSE {:.6e}, inlier fraction {:.6}, {} iterations, {} ({:.3} s)",
            r.rmse,
            r.fitness,
            r.iterations,
            if r.converged { "converged" } else { "did not converge (iteration limit)" },
            seconds
        );
        println!("\n# paste into the source's [[mesh]]:");
        println!(
            "transform = {{ translation = [{:.9}, {:.9}, {:.9}], rotation = {{ quaternion = [{:.9}, {:.9}, {:.9}, {:.9}] }} }}",
            t.x, t.y, t.z, q[0], q[1], q[2], q[3]
        );
    }
    if let Some(out) = &a.apply {
        let mut obj = String::from("# transformed by bake align\n");
        for p in &src.points {
            let v = r.transform.transform_point3(glam::DVec3::from_array(*p));
            obj.push_str(&format!("v {} {} {}\n", v.x, v.y, v.z));
        }
        for f in src.faces.iter().flatten() {
            obj.push_str(&format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1));
        }
        crate::output::write_atomic(out, obj.as_bytes())?;
    }
    Ok(())
}

/// Parses `--init`.
/// An `--init` that is not a transform.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum InitError {
    #[error("--init: bad number \"{0}\"")]
    BadNumber(String),
    #[error("--init: numbers must be finite")]
    NotFinite,
    #[error(
        "--init: expected 3 (translation), 6 (translation + Euler XYZ degrees) or 16 (row-major 4x4) numbers, found {0}"
    )]
    Count(usize),
}

pub fn parse_init(s: &str) -> Result<glam::DMat4, InitError> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>().map_err(|_| InitError::BadNumber(x.to_string())))
        .collect::<Result<_, _>>()?;
    if v.iter().any(|x| !x.is_finite()) {
        return Err(InitError::NotFinite);
    }
    match v.len() {
        3 => Ok(glam::DMat4::from_translation(glam::DVec3::new(v[0], v[1], v[2]))),
        6 => {
            let q =
                glam::DQuat::from_euler(glam::EulerRot::XYZ, v[3].to_radians(), v[4].to_radians(), v[5].to_radians());
            Ok(glam::DMat4::from_rotation_translation(q, glam::DVec3::new(v[0], v[1], v[2])))
        }
        16 => {
            let m: [f64; 16] = v.try_into().map_err(|v: Vec<f64>| InitError::Count(v.len()))?;
            Ok(glam::DMat4::from_cols_array(&m).transpose())
        }
        n => Err(InitError::Count(n)),
    }
}
