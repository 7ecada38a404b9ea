//! Output path patterns: `out/frame_{frame:04}.png` → `out/frame_0007.png`.
//!
//! The only placeholder is `{frame}`, optionally zero-padded as `{frame:0N}` (Rust's and
//! Python's format syntax). `{{` and `}}` write literal braces.

/// A pattern the expansion cannot read, or one that does not fit what is written to it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PatternError {
    #[error("unclosed `{{` at byte {at} in \"{pattern}\"")]
    Unclosed { pattern: String, at: usize },
    #[error("bad placeholder `{{{spec}}}`: expected `{{frame}}` or `{{frame:0N}}` with N a width such as 4")]
    BadWidth { spec: String },
    #[error("unknown placeholder `{{{spec}}}`: the only one is `{{frame}}` (or `{{frame:04}}`)")]
    Unknown { spec: String },
    #[error("unmatched `}}` in \"{pattern}\" (write `}}}}` for a literal brace)")]
    Unmatched { pattern: String },
    #[error("\"{pattern}\": expected a path ending in {expected}")]
    Extension { pattern: String, expected: &'static str },
    #[error("\"{pattern}\" has no {{mesh}} placeholder, but the scene has {meshes} meshes")]
    NoMesh { pattern: String, meshes: usize },
    #[error("\"{pattern}\" has no {{frame}} placeholder, but {samples} frames or times are exported")]
    NoFrame { pattern: String, samples: usize },
}

/// Checks a pattern's placeholders; the error says what was expected.
pub fn check(pattern: &str) -> Result<(), PatternError> {
    expand(pattern, 0).map(|_| ())
}

/// Whether the pattern contains a frame placeholder (without one, every frame overwrites the last).
pub fn has_frame(pattern: &str) -> bool {
    expand(pattern, 0).ok() != expand(pattern, 1).ok()
}

/// Substitutes the frame number.
pub fn expand(pattern: &str, frame: i64) -> Result<String, PatternError> {
    let mut out = String::with_capacity(pattern.len() + 8);
    let mut chars = pattern.char_indices().peekable();
    while let Some((i, c)) = chars.next() {
        match c {
            '{' if chars.peek().map(|p| p.1) == Some('{') => {
                chars.next();
                out.push('{');
            }
            '}' if chars.peek().map(|p| p.1) == Some('}') => {
                chars.next();
                out.push('}');
            }
            '{' => {
                let rest = &pattern[i + 1..];
                let end =
                    rest.find('}').ok_or_else(|| PatternError::Unclosed { pattern: pattern.to_string(), at: i })?;
                let spec = &rest[..end];
                for _ in 0..spec.chars().count() + 1 {
                    chars.next();
                }
                let width = match spec {
                    "frame" => 0,
                    s if s.starts_with("frame:") => {
                        let w = &s[6..];
                        let digits = w.strip_prefix('0').unwrap_or(w);
                        digits
                            .parse::<usize>()
                            .ok()
                            .filter(|n| *n <= 32)
                            .ok_or_else(|| PatternError::BadWidth { spec: spec.to_string() })?
                    }
                    _ => return Err(PatternError::Unknown { spec: spec.to_string() }),
                };
                if frame < 0 {
                    out.push_str(&format!("-{:0width$}", -frame, width = width.saturating_sub(1)));
                } else {
                    out.push_str(&format!("{frame:0width$}"));
                }
            }
            '}' => {
                return Err(PatternError::Unmatched { pattern: pattern.to_string() });
            }
            c => out.push(c),
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expands_padded_and_plain() {
        assert_eq!(expand("out/f_{frame:04}.png", 7).unwrap(), "out/f_0007.png");
        assert_eq!(expand("f{frame}.exr", 123).unwrap(), "f123.exr");
        assert_eq!(expand("{{x}}_{frame:3}", 5).unwrap(), "{x}_005");
        assert!(has_frame("a{frame}"));
        assert!(!has_frame("a.png"));
    }

    #[test]
    fn rejects_bad_placeholders() {
        assert!(check("f_{frme}.png").unwrap_err().to_string().contains("unknown placeholder"));
        assert!(check("f_{frame.png").is_err());
        assert!(check("f_}.png").is_err());
    }
}
