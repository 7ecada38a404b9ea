//! The USD loader on arbitrary bytes, as `.usda` text and as a `.usdc` crate file: it returns
//! a located error or a scene, never panics (the crate's own parser panics are caught and
//! reported as a malformed file). Seed with tests/data/usd/assets/handmade/*.usd[ac].
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let dir = std::env::temp_dir().join(format!("bake-fuzz-usd-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let ext = if data.starts_with(b"PXR-USDC") { "usdc" } else { "usda" };
    let path = dir.join(format!("stage.{ext}"));
    if std::fs::write(&path, data).is_ok() {
        let _ = bake::io::usd::import(&path, 0, 0);
    }
});
