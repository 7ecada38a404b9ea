//! The USD loader on arbitrary bytes, as `.usda` text and as a `.usdc` crate file: it returns
//! a located error or a scene, never panics (the crate's own parser panics are caught and
//! reported as a malformed file, silently, as the binary's panic hook does). Seed with
//! tests/data/usd/assets/handmade/*.usd[ac]; what it found is kept in tests/data/usd/fuzz/.
#![no_main]
use libfuzzer_sys::fuzz_target;

static HOOK: std::sync::Once = std::sync::Once::new();

fuzz_target!(|data: &[u8]| {
    // Over libFuzzer's own hook (which aborts on any panic): guarded panics are errors.
    HOOK.call_once(bake::io::guard::install_panic_hook);
    let dir = std::env::temp_dir().join(format!("bake-fuzz-usd-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let ext = if data.starts_with(b"PXR-USDC") { "usdc" } else { "usda" };
    let path = dir.join(format!("stage.{ext}"));
    if std::fs::write(&path, data).is_ok() {
        let _ = bake::io::usd::import(&path, 0, 0);
    }
});
