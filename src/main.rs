//! The `bake` binary: parse arguments, run, map errors to exit codes (see `cli`).

use clap::Parser;

fn main() {
    keep_freed_memory();
    die_quietly_on_a_closed_pipe();
    bake::io::guard::install_panic_hook();
    let cli = match bake::cli::Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            // Help and version are not errors; clap's other errors are usage errors (2).
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            std::process::exit(code);
        }
    };
    if let Err(e) = bake::cli::run(cli) {
        eprintln!("{e}");
        std::process::exit(e.exit_code());
    }
}

/// Rust ignores SIGPIPE, so a write to a pipe whose reader has gone (`bake bench --json | head`)
/// fails, and `println!` panics on the failure. Restoring the default makes bake end as other
/// Unix tools do there: silently, by the signal (status 141). A bake cut off this way has
/// written each finished frame whole; its temporary files are cleared by the next bake.
fn die_quietly_on_a_closed_pipe() {
    #[cfg(unix)]
    // SAFETY: resetting a signal's disposition to the default has no preconditions; called
    // before any other thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// glibc serves each allocation above 128 KB-32 MB (its adaptive threshold) with a fresh
/// mmap and unmaps it on free, so every frame's film, padded planes and filter outputs
/// were page-faulted in again (4 KB at a time) on each use. Serving them from the heap, and
/// not trimming it, keeps the memory for the next frame. The cost is a resident size that
/// stays at its peak, which suits a batch renderer.
fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets allocator parameters; called before any other thread starts.
    unsafe {
        // 32 MB is glibc's upper limit for the threshold; larger blocks are still mapped.
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, i32::MAX);
    }
}
