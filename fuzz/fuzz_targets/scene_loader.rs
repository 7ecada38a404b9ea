//! The scene parser and validator on arbitrary text: it must return Ok or a located error,
//! never panic. Relative mesh paths resolve in a folder that has no meshes.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = bake::io::load_scene_str(std::path::Path::new("/nonexistent/fuzz.toml"), text);
    }
});
