//! Frame lists, shards and output patterns on arbitrary text: never panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let (list, rest) = text.split_once('|').unwrap_or((text, ""));
        if let Ok(frames) = bake::frames::parse(list, 1 + (rest.len() as u32 % 5)) {
            if let Ok((k, n)) = bake::farm::parse_shard(rest) {
                let _ = bake::farm::shard(&frames, k, n);
            }
            let _ = bake::farm::format_frames(&frames);
        }
        let _ = bake::output::pattern::expand(rest, list.len() as i64 - 3);
    }
});
