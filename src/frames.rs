//! Frame-range syntax, shared by the CLI (`--frames`) and the scene file (`output.frames`).
//!
//! - `A..B`: half-open, as in Rust: `0..120` is 120 frames, 0 to 119.
//! - `A..=B`: inclusive.
//! - `N`: one frame.
//! - comma lists of the above: `1,5,10..20`.
//! - a step K (`--step K`) keeps every K-th frame of each range, starting at its first.
//!
//! Frames are rendered in the order given; a frame listed twice is rendered once.

/// Most frames one list may name (a bound on memory for absurd requests).
pub const MAX_FRAMES: u64 = 10_000_000;

/// A frame list that cannot be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameListError {
    #[error("the step must be at least 1")]
    ZeroStep,
    #[error("empty item in frame list \"{0}\"")]
    EmptyItem(String),
    #[error("cannot read \"{0}\" as frames: expected N, A..B (half-open), A..=B (inclusive), or a comma list of these")]
    Syntax(String),
    #[error("frame number too large")]
    TooLarge,
    #[error("frame range \"{0}\" is empty (A..B runs from A up to but not including B; A..=B includes B)")]
    EmptyRange(String),
    #[error("frame range \"{0}\" has more than 10 million frames")]
    LongRange(String),
    #[error("frame list \"{0}\" has more than {MAX_FRAMES} frames")]
    TooMany(String),
}

/// Parses a frame list. `step` must be at least 1.
pub fn parse(spec: &str, step: u32) -> Result<Vec<i64>, FrameListError> {
    if step == 0 {
        return Err(FrameListError::ZeroStep);
    }
    let mut out = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for part in spec.split(',') {
        let part = part.trim();
        if part.is_empty() {
            return Err(FrameListError::EmptyItem(spec.to_string()));
        }
        let (a, b) = if let Some((a, b)) = part.split_once("..=") {
            (num(a, part)?, num(b, part)?.checked_add(1).ok_or(FrameListError::TooLarge)?)
        } else if let Some((a, b)) = part.split_once("..") {
            (num(a, part)?, num(b, part)?)
        } else {
            let n = num(part, part)?;
            (n, n + 1)
        };
        if b <= a {
            return Err(FrameListError::EmptyRange(part.to_string()));
        }
        if (b - a) as u64 > 10_000_000 {
            return Err(FrameListError::LongRange(part.to_string()));
        }
        if out.len() as u64 + ((b - a) as u64).div_ceil(step as u64) > MAX_FRAMES {
            return Err(FrameListError::TooMany(spec.to_string()));
        }
        let mut f = a;
        while f < b {
            if seen.insert(f) {
                out.push(f);
            }
            f += step as i64;
        }
    }
    Ok(out)
}

fn num(s: &str, part: &str) -> Result<i64, FrameListError> {
    s.trim().parse::<i64>().map_err(|_| FrameListError::Syntax(part.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_open_and_inclusive() {
        assert_eq!(parse("0..120", 1).unwrap().len(), 120);
        assert_eq!(parse("0..120", 1).unwrap().last(), Some(&119));
        assert_eq!(parse("0..=3", 1).unwrap(), vec![0, 1, 2, 3]);
        assert_eq!(parse("7", 1).unwrap(), vec![7]);
    }

    #[test]
    fn lists_steps_and_duplicates() {
        assert_eq!(parse("1,3,5..8", 1).unwrap(), vec![1, 3, 5, 6, 7]);
        assert_eq!(parse("0..10", 3).unwrap(), vec![0, 3, 6, 9]);
        assert_eq!(parse("2,0..4", 1).unwrap(), vec![2, 0, 1, 3]);
        assert_eq!(parse("-2..1", 1).unwrap(), vec![-2, -1, 0]);
    }

    #[test]
    fn errors_explain_the_syntax() {
        assert!(parse("5..5", 1).unwrap_err().to_string().contains("empty"));
        assert!(parse("a..b", 1).unwrap_err().to_string().contains("A..B"));
        assert!(parse("1,,2", 1).is_err());
        assert!(parse("0..4", 0).is_err());
        assert!(parse("0..9000000,9000000..18000000", 1).unwrap_err().to_string().contains("more than"));
    }
}
