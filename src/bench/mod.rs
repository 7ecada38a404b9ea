//! `bake bench <area>`: benchmark procedures that return their figures as reports (printed
//! by their `Display` impls, or as JSON). Timings are for comparing ratios against peers
//! measured in the same run; build with `--release`. The procedures take loaded data: the
//! command line reads the inputs (`cli::bench`).
//!
//! - `rays.rs`: the ray-traversal procedure of `docs/bench-rays.md` (bunny, bunny-1m;
//!   primary and incoherent rays), identical to the Embree peer script so the numbers compare;
//! - `render.rs`: samples/s and wall time of a scene, optionally RMSE against a reference;
//! - `memory.rs`: what a scene's frame holds, part by part, and the peak resident set;
//! - `load.rs`: scene loading times, several scenes in turn in one process;
//! - `post.rs`: the post filters and the denoiser; `anim.rs`: animation evaluation;
//!   `skin.rs`: skinning and the per-frame split of a skinned scene; `align.rs`: kd-tree
//!   and ICP.

pub mod align;
pub mod anim;
pub mod load;
pub mod memory;
pub mod post;
pub mod rays;
pub mod render;
pub mod skin;

use std::time::Instant;

use crate::align::IcpError;
use crate::output::OutputError;
use crate::post::pipeline::PostError;

/// What stops a benchmark.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error(transparent)]
    Post(#[from] PostError),
    #[error(transparent)]
    Icp(#[from] IcpError),
    #[error(transparent)]
    Compare(#[from] crate::compare::SizeMismatch),
    #[error("cannot start a thread pool: {0}")]
    ThreadPool(#[from] rayon::ThreadPoolBuildError),
    #[error("the render was cancelled")]
    Cancelled,
    #[error("frame {0}: the triangle count changed; a refit is impossible")]
    TriangleCountChanged(i64),
    #[error("{what} must be at least {min}")]
    TooSmall { what: &'static str, min: usize },
}

/// SplitMix64: the k-th output (k = 0, 1, ...) for `seed`.
fn splitmix(seed: u64, k: u64) -> u64 {
    crate::render::sampler::mix64(seed.wrapping_add((k + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15)))
}

fn unit_f64(x: u64) -> f64 {
    (x >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Median of 5 timings in milliseconds, after a warm-up run (as the OpenCV peer script times).
fn median_ms(f: &dyn Fn()) -> f64 {
    f();
    let mut t: Vec<f64> = (0..5)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[2]
}

/// A thread pool of `n` workers.
fn pool(n: usize) -> Result<rayon::ThreadPool, BenchError> {
    Ok(rayon::ThreadPoolBuilder::new().num_threads(n).build()?)
}
