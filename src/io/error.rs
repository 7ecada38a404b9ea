//! Scene errors that point at the user's file: path, line, column, what was expected.
//!
//! Every problem found while reading a scene becomes a [`SceneError`] carrying a byte span
//! into the source; the span is turned into `line:column` when the error is displayed, so
//! messages look like a compiler's (`scene.toml:12:7: unknown key ...`).

use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};

/// A problem in a scene file, located in its source text.
#[derive(Debug, Clone)]
pub struct SceneError {
    pub file: PathBuf,
    /// 1-based line and column; `None` when the problem has no place in the text
    /// (a file that cannot be read at all).
    pub line_col: Option<(usize, usize)>,
    pub message: String,
    /// The offending source line, shown under the message.
    pub snippet: Option<String>,
}

impl SceneError {
    pub fn at(file: &Path, source: &str, span: Option<Range<usize>>, message: impl Into<String>) -> Self {
        let (line_col, snippet) = match span {
            Some(span) => {
                let (line, col) = line_col(source, span.start);
                let text = source.lines().nth(line - 1).unwrap_or("").to_string();
                (Some((line, col)), Some(text))
            }
            None => (None, None),
        };
        SceneError { file: file.to_path_buf(), line_col, message: message.into(), snippet }
    }

    pub fn whole_file(file: &Path, message: impl Into<String>) -> Self {
        SceneError { file: file.to_path_buf(), line_col: None, message: message.into(), snippet: None }
    }
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line_col {
            Some((l, c)) => write!(f, "{}:{}:{}: {}", self.file.display(), l, c, self.message)?,
            None => write!(f, "{}: {}", self.file.display(), self.message)?,
        }
        if let (Some(snippet), Some((l, c))) = (&self.snippet, self.line_col) {
            let gutter = l.to_string();
            write!(
                f,
                "\n{} | {}\n{} | {}^",
                gutter,
                snippet,
                " ".repeat(gutter.len()),
                " ".repeat(c.saturating_sub(1))
            )?;
        }
        Ok(())
    }
}

impl std::error::Error for SceneError {}

/// 1-based line and column (in characters) of a byte offset.
pub fn line_col(source: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(source.len());
    let before = &source[..floor_char_boundary(source, offset)];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |s| s.chars().count()) + 1;
    (line, col)
}

fn floor_char_boundary(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// Rewrites serde's "unknown field `x`, expected one of `a`, `b`" into a message with a
/// suggestion; other messages pass through unchanged.
pub fn explain_serde_message(msg: &str) -> String {
    let msg = msg.trim();
    if let Some((wrong, tail)) = msg.strip_prefix("unknown field `").and_then(|r| r.split_once('`')) {
        let valid: Vec<&str> = tail.split('`').skip(1).step_by(2).collect();
        let mut out = format!("unknown key `{wrong}`");
        if let Some(k) = crate::suggest::closest(wrong, &valid) {
            out.push_str(&format!("; did you mean `{k}`?"));
        }
        if !valid.is_empty() {
            out.push_str(&format!(" (valid keys here: {})", valid.join(", ")));
        }
        return out;
    }
    if let Some((wrong, tail)) = msg.strip_prefix("unknown variant `").and_then(|r| r.split_once('`')) {
        let valid: Vec<&str> = tail.split('`').skip(1).step_by(2).collect();
        let mut out = format!("unknown value \"{wrong}\"");
        if let Some(k) = crate::suggest::closest(wrong, &valid) {
            out.push_str(&format!("; did you mean \"{k}\"?"));
        }
        out.push_str(&format!(" (expected one of: {})", valid.join(", ")));
        return out;
    }
    // serde names Rust types; say what a TOML author writes instead.
    let mut out = msg.to_string();
    for (rust, toml) in [
        ("expected i64", "expected an integer"),
        ("expected u64", "expected a non-negative integer"),
        ("expected u32", "expected a non-negative integer"),
        ("expected f64", "expected a number"),
        ("expected a sequence", "expected an array"),
        ("expected an array of length 3", "expected an array of 3 numbers"),
        ("expected a boolean", "expected true or false"),
    ] {
        out = out.replace(rust, toml);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_and_column_are_one_based() {
        let s = "a = 1\nbb = 2\n";
        assert_eq!(line_col(s, 0), (1, 1));
        assert_eq!(line_col(s, 6), (2, 1));
        assert_eq!(line_col(s, 8), (2, 3));
    }

    #[test]
    fn rewrites_unknown_field() {
        let m = explain_serde_message("unknown field `sppp`, expected one of `spp`, `seed`");
        assert!(m.contains("did you mean `spp`"), "{m}");
    }
}
