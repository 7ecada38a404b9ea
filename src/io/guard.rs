//! Running a third-party parser that may panic on a malformed file (openusd indexes and
//! allocates by counts read from the file; the gltf crate is guarded the same way): the
//! panic becomes the loader's error, and while the guard is up the process's panic hook
//! (installed once by the binary with [`install_panic_hook`]) keeps quiet, so a user sees one
//! located error rather than a panic message and a backtrace.

use std::cell::Cell;
use std::panic::{AssertUnwindSafe, catch_unwind};

thread_local! {
    /// Depth of guarded calls on this thread (guards may nest: a `[[usd]]` scene).
    static GUARDED: Cell<u32> = const { Cell::new(0) };
}

/// Runs `f`; a panic inside it is returned as `Err(message)`.
pub fn guarded<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    GUARDED.with(|g| g.set(g.get() + 1));
    let out = catch_unwind(AssertUnwindSafe(f));
    GUARDED.with(|g| g.set(g.get() - 1));
    out.map_err(|payload| {
        payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown".into())
    })
}

/// Installs a panic hook that is silent for panics inside [`guarded`] (they are reported as
/// errors) and runs the hook that was there before for every other panic.
pub fn install_panic_hook() {
    let before = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if GUARDED.with(|g| g.get()) == 0 {
            before(info);
        }
    }));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_is_an_error_with_its_message_and_the_guard_comes_down() {
        assert_eq!(guarded(|| 7), Ok(7));
        let e = guarded(|| -> u32 { panic!("count {} too large", 9) }).unwrap_err();
        assert_eq!(e, "count 9 too large");
        let e = guarded(|| -> Vec<u8> { Vec::with_capacity(usize::MAX) }).unwrap_err();
        assert!(e.contains("capacity overflow"), "{e}");
        assert_eq!(GUARDED.with(|g| g.get()), 0);
    }
}
