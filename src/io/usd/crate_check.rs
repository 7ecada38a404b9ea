//! A check of a `.usdc` (crate) file's table of contents and section headers before openusd
//! reads it. openusd 0.6 allocates the counts and sizes these headers declare before it
//! compares them with the file, and a failed allocation aborts the process (it is not a
//! panic the loader's guard can catch). Every count checked here bounds an allocation
//! openusd makes while opening: a section must lie inside the file, a compressed block inside
//! its section, an uncompressed size within LZ4's largest ratio (255:1) of its block, and an
//! integer count within what the block can hold (at least 2 bits per integer before LZ4).
//! Layout as openusd reads it (version 0.4 and later): `usdc/reader.rs`, `CrateFile::open`.
//! Not covered: array values, which openusd reads when a field is asked for (a count there
//! larger than memory still aborts: tests/usd_reference.rs, ignored with the reason).

const MAGIC: &[u8; 8] = b"PXR-USDC";
/// Bootstrap: magic, version (8 bytes), TOC offset, reserved.
const BOOTSTRAP: usize = 32;
/// A TOC entry: name (16 bytes, NUL-padded), start, size.
const ENTRY: usize = 32;

/// Whether `bytes` are a crate file (else the caller lets openusd decide what they are).
pub fn is_crate(bytes: &[u8]) -> bool {
    bytes.starts_with(MAGIC)
}

/// `Err(what is wrong)` when a header of a crate file declares more than the file holds.
pub fn check(bytes: &[u8]) -> Result<(), String> {
    let len = bytes.len() as u64;
    let u64_at = |pos: u64, end: u64, what: &str| -> Result<u64, String> {
        if pos.checked_add(8).is_none_or(|e| e > end) {
            return Err(format!("{what} at byte {pos} runs past its end ({end})"));
        }
        let p = pos as usize;
        Ok(u64::from_le_bytes(bytes[p..p + 8].try_into().expect("8 bytes")))
    };
    if bytes.len() < BOOTSTRAP {
        return Err(format!("a crate file of {len} bytes has no room for its {BOOTSTRAP}-byte header"));
    }
    if (bytes[8], bytes[9]) < (0, 4) {
        return Ok(()); // openusd refuses these itself (a guarded error)
    }
    let toc = u64_at(16, len, "the TOC offset")?;
    let count = u64_at(toc, len, "the section count")?;
    if count == 0 || count >= 64 || toc + 8 + count * ENTRY as u64 > len {
        return Err(format!("the table of contents at byte {toc} declares {count} sections the file cannot hold"));
    }
    for k in 0..count {
        let at = (toc + 8 + k * ENTRY as u64) as usize;
        let raw = &bytes[at..at + 16];
        let name = String::from_utf8_lossy(&raw[..raw.iter().position(|&b| b == 0).unwrap_or(16)]).into_owned();
        let start = u64_at(at as u64 + 16, len, "a section start")?;
        let size = u64_at(at as u64 + 24, len, "a section size")?;
        let end = start.checked_add(size).filter(|e| *e <= len).ok_or_else(|| {
            format!("section {name} (bytes {start}..+{size}) runs past the end of the {len}-byte file")
        })?;
        section(&name, start, end, &u64_at).map_err(|e| format!("section {name}: {e}"))?;
    }
    Ok(())
}

/// Checks one section's leading counts and compressed blocks.
fn section(
    name: &str,
    start: u64,
    end: u64,
    u64_at: &dyn Fn(u64, u64, &str) -> Result<u64, String>,
) -> Result<(), String> {
    // A compressed block: its size, then that many bytes; returns (size, where the next begins).
    let block = |pos: u64| -> Result<(u64, u64), String> {
        let c = u64_at(pos, end, "a compressed block's size")?;
        let next = (pos + 8).checked_add(c).filter(|n| *n <= end).ok_or_else(|| {
            format!("a compressed block of {c} bytes at byte {pos} runs past the section's end ({end})")
        })?;
        Ok((c, next))
    };
    let max_bytes = |c: u64| c.saturating_mul(255).saturating_add(16);
    let max_ints = |c: u64| max_bytes(c).saturating_mul(4);
    let too_many = |what: &str, n: u64, most: u64| -> Result<(), String> {
        if n > most { Err(format!("declares {n} {what}; its data can hold at most {most}")) } else { Ok(()) }
    };
    // The count that leads every section.
    let n = u64_at(start, end, "the count")?;
    let mut pos = start + 8;
    match name {
        "TOKENS" => {
            let raw = u64_at(pos, end, "the uncompressed size")?;
            let (c, _) = block(pos + 8)?;
            too_many("bytes of tokens", raw, max_bytes(c))?;
            too_many("tokens", n, raw.saturating_add(1))
        }
        "STRINGS" => too_many("strings", n, (end - pos) / 4),
        "FIELDS" => {
            let (c1, next) = block(pos)?;
            let (c2, _) = block(next)?;
            too_many("fields", n, max_ints(c1))?;
            too_many("field values", n, max_bytes(c2) / 8)
        }
        "FIELDSETS" => too_many("field set entries", n, max_ints(block(pos)?.0)),
        "PATHS" | "SPECS" => {
            let encoded = if name == "PATHS" {
                let m = u64_at(pos, end, "the encoded path count")?;
                pos += 8;
                m
            } else {
                n
            };
            let (c, mut next) = block(pos)?;
            for _ in 1..3 {
                next = block(next)?.1;
            }
            too_many(if name == "PATHS" { "paths" } else { "specs" }, n.max(encoded), max_ints(c))
        }
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(p: &str) -> Vec<u8> {
        std::fs::read(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/usd").join(p)).unwrap()
    }

    #[test]
    fn real_crate_files_pass_and_the_fuzzers_find_does_not() {
        for f in [
            "assets/blender/CesiumMan/CesiumMan.usdc",
            "assets/blender/BoxAnimated/BoxAnimated.usdc",
            "assets/handmade/instancer.usdc",
        ] {
            let b = data(f);
            assert!(is_crate(&b), "{f}");
            assert_eq!(check(&b), Ok(()), "{f}");
        }
        let e = check(&data("fuzz/alloc_from_token_count.usdc")).unwrap_err();
        assert!(e.contains("TOKENS"), "{e}");
        // Truncation anywhere in the tables is an error, never an out-of-range read.
        let b = data("assets/handmade/instancer.usdc");
        for cut in [0, 31, 32, b.len() / 2, b.len() - 1] {
            let _ = check(&b[..cut]);
        }
        assert!(check(&b[..b.len() - 1]).is_err(), "the TOC sits at the end");
    }
}
