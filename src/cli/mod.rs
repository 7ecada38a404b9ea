//! The command line: `args.rs` (clap), `job.rs` (scene + overrides + limits + frames),
//! `error.rs` (the error type and the one exit-code mapping), and one file per command:
//! the bake (`bake.rs`), `check`, `diff`, `post`, `align`, `farm`, `bench`.

mod align;
pub mod args;
mod bake;
mod bench;
mod check;
mod diff;
mod error;
mod farm;
mod job;
mod limits;
mod post;

pub use args::Cli;
pub use error::Error;

use args::Command;

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<(), Error> {
    let simd = cli.simd.map_or(crate::model::SimdChoice::Auto, Into::into);
    crate::render::cap_simd(simd);
    match cli.command {
        Some(Command::Check { scene, frames }) => check::run(&scene, frames.as_deref()),
        Some(Command::Bench(b)) => bench::run(b),
        Some(Command::Farm(f)) => farm::run(f, cli.simd),
        Some(Command::Post(p)) => {
            let threads = p.threads;
            job::with_threads(threads, move || post::run(p))?
        }
        Some(Command::Align(a)) => {
            let threads = a.threads;
            job::with_threads(threads, move || align::run(a))?
        }
        Some(Command::Diff { a, b, threshold, out }) => diff::run(&a, &b, threshold, out.as_deref()),
        None => bake::run(cli.bake),
    }
}
