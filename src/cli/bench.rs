//! `bake bench <area>`: reads the benchmark's inputs and prints its report (text, or JSON).
//! Default inputs are the repository's files, relative to the current folder: run from a
//! checkout's root, or give the paths.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::args::BenchCommand;
use super::args::RenderOverrides;
use super::error::{Error, usage};
use super::job::{apply_overrides, load, with_threads};
use crate::bench;

/// The shipped Stanford bunny, the default mesh of `bench rays` and `bench align`.
const BUNNY: &str = "scenes/assets/stanford-bunny.obj.gz";

/// A default input, which must exist in the current folder.
fn default_input(rel: &str, flag: &str) -> Result<PathBuf, Error> {
    let p = PathBuf::from(rel);
    if p.exists() {
        Ok(p)
    } else {
        Err(usage(format!("{rel} not found: run from the repository's root, or give {flag}")))
    }
}

fn print<R: Serialize + std::fmt::Display>(r: &R, json: bool) {
    if json {
        println!("{}", serde_json::to_string_pretty(r).expect("reports are JSON"));
    } else {
        println!("{r}");
    }
}

fn obj(path: &Path) -> Result<crate::model::TriMesh, Error> {
    crate::io::obj::load_obj(path, false).map_err(|e| usage(e.to_string()))
}

pub(super) fn run(b: BenchCommand) -> Result<(), Error> {
    match b {
        BenchCommand::Align { points, bunny, big, json } => {
            if points < 3 {
                return Err(usage("--points must be at least 3"));
            }
            let bunny = match bunny {
                Some(b) => b,
                None => vec![
                    default_input("tests/data/icp/bunny_source.npy", "--bunny SOURCE TARGET")?,
                    default_input("tests/data/icp/bunny_target.npy", "--bunny SOURCE TARGET")?,
                ],
            };
            let surface = obj(&default_input(BUNNY, "(no flag: the kd-tree points lie on the bunny)")?)?;
            let (bs, bt) = (crate::io::points::load(&bunny[0])?, crate::io::points::load(&bunny[1])?);
            let big = match &big {
                Some(b) => Some((crate::io::points::load(&b[0])?, crate::io::points::load(&b[1])?)),
                None => None,
            };
            let r = bench::align::run(&surface, points, (&bs, &bt), big.as_ref().map(|(s, t)| (s, t)))?;
            print(&r, json);
            Ok(())
        }
        BenchCommand::Post { denoise, json } => {
            let grey =
                crate::output::read_png_u8(&default_input("tests/data/opencv/camera/input_grey.png", "(none)")?)?;
            let rgb =
                crate::output::read_png_u8(&default_input("tests/data/opencv/astronaut/input_rgb.png", "(none)")?)?;
            let cornell = load(&default_input("scenes/cornell-box/cornell-box.toml", "(none)")?)?;
            let reference = crate::output::read_exr(&default_input("tests/data/reference.exr", "(none)")?)?;
            let r = bench::post::run(&grey, &rgb, &cornell, &reference, &denoise)?;
            print(&r, json);
            Ok(())
        }
        BenchCommand::Skin { vertices, scene, frames, json } => {
            if vertices == 0 || frames == 0 {
                return Err(usage("--vertices and --frames must be at least 1"));
            }
            let scene = match scene.as_deref() {
                Some("none") => None,
                Some(p) => Some(load(Path::new(p))?),
                None => Some(load(&default_input("scenes/cesium-man/cesium-man.toml", "--scene")?)?),
            };
            let r = bench::skin::run(vertices, scene.as_ref(), frames)?;
            print(&r, json);
            Ok(())
        }
        BenchCommand::Anim { nodes, frames, json } => {
            if nodes == 0 || frames == 0 {
                return Err(usage("--nodes and --frames must be at least 1"));
            }
            print(&bench::anim::run(nodes, frames), json);
            Ok(())
        }
        BenchCommand::Rays { mesh, subdivide, threads, reps, seed, build, layout, json } => {
            let mesh = match mesh {
                Some(m) => m,
                None => default_input(BUNNY, "--mesh")?,
            };
            let m = obj(&mesh)?;
            let label = mesh.display().to_string();
            let r = with_threads(Some(threads), || {
                bench::rays::run(&m, &label, subdivide, reps, seed, build.into(), layout.into())
            })?;
            print(&r, json);
            Ok(())
        }
        BenchCommand::Load { scenes, rounds, json } => {
            if rounds == 0 {
                return Err(usage("--rounds must be at least 1"));
            }
            print(&bench::load::run(&scenes, rounds, load)?, json);
            Ok(())
        }
        BenchCommand::Memory { scene, engine, json } => {
            let baseline = bench::memory::rss().0;
            let t0 = std::time::Instant::now();
            let mut s = load(&scene)?;
            let load_s = t0.elapsed().as_secs_f64();
            apply_overrides(
                &mut s,
                &RenderOverrides { spp: None, resolution: None, seed: None, threads: None, engine },
            )?;
            let r = bench::memory::run(&s, &scene.display().to_string(), baseline, load_s);
            print(&r, json);
            Ok(())
        }
        BenchCommand::Render {
            scene,
            spp,
            resolution,
            threads,
            reference,
            reference_stderr,
            save,
            sampler,
            seed,
            adaptive,
            adaptive_min_spp,
            adaptive_metric,
            light_strategy,
            engine,
            json,
        } => {
            let mut s = load(&scene)?;
            apply_overrides(&mut s, &RenderOverrides { spp: None, resolution, seed, threads: None, engine })?;
            if let Some(k) = sampler {
                s.render.sampler = k.into();
            }
            if let Some(m) = adaptive_metric {
                s.render.adaptive_metric = m.into();
            }
            if let Some(l) = light_strategy {
                s.render.light_strategy = l.into();
            }
            if let Some(t) = adaptive {
                // An absolute error is a radiance, with no upper bound.
                let absolute = s.render.adaptive_metric == crate::model::AdaptiveMetric::Absolute;
                if !(t >= 0.0 && (absolute || t <= 1.0)) {
                    return Err(usage(
                        "--adaptive must be a noise threshold in [0, 1] (a radiance >= 0 when absolute)",
                    ));
                }
                s.render.adaptive_threshold = t;
            }
            if let Some(m) = adaptive_min_spp {
                if m < 4 || !m.is_power_of_two() {
                    return Err(usage("--adaptive-min-spp must be a power of two >= 4"));
                }
                s.render.adaptive_min_spp = m;
            }
            let spps = if spp.is_empty() { vec![s.render.spp] } else { spp };
            if spps.contains(&0) {
                return Err(usage("--spp must be at least 1"));
            }
            let reference = reference.as_deref().map(crate::output::read_exr).transpose()?;
            let stderr = reference_stderr.as_deref().map(crate::output::read_exr).transpose()?;
            let r = with_threads(threads, || {
                bench::render::run(&s, &spps, reference.as_ref(), stderr.as_ref(), save.as_deref())
            })??;
            print(&r, json);
            Ok(())
        }
    }
}
