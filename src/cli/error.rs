//! The command line's error: every stage's error, and the one function that maps them to
//! exit codes (documented in docs/cli.md):
//!
//! | code | meaning |
//! | --- | --- |
//! | 0 | success |
//! | 1 | a render, I/O or system error: a file that cannot be written or read (an output, an image to compare or post-process, a point file), a bake that failed, a farm job that failed, Open Image Denoise's library missing or failing |
//! | 2 | a usage or scene error: bad arguments, a scene (or a file it references) that does not load, an input whose content is invalid, a registration the inputs do not allow |
//! | 130 | interrupted (Ctrl-C, SIGTERM) |

use crate::align::IcpError;
use crate::align::place::PlaceError;
use crate::bake::BakeError;
use crate::bench::BenchError;
use crate::compare::SizeMismatch;
use crate::io::SceneError;
use crate::io::points::PointsError;
use crate::output::{OutputError, PatternError};
use crate::post::pipeline::PostError;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Arguments that do not fit together or are out of range.
    #[error("error: {0}")]
    Usage(String),
    #[error("error: {0}")]
    Scene(#[from] SceneError),
    #[error("error: {0}")]
    Align(#[from] PlaceError),
    #[error("error: {0}")]
    Icp(#[from] IcpError),
    #[error("error: {0}")]
    Pattern(#[from] PatternError),
    #[error("error: {0}")]
    PostSpec(#[from] PostError),
    /// A file given on the command line that cannot be read as what it should be.
    #[error("error: {0}")]
    Points(#[from] PointsError),
    #[error("error: {0}")]
    Output(#[from] OutputError),
    #[error("error: {0}")]
    Compare(#[from] SizeMismatch),
    #[error("error: {0}")]
    Bake(#[from] BakeError),
    #[error("error: {0}")]
    Bench(#[from] BenchError),
    /// A system facility failed (a thread pool, the current folder, a scheduler command).
    #[error("error: {0}")]
    System(String),
    #[error("interrupted: {0}")]
    Interrupted(String),
}

impl Error {
    /// The process exit code: the one place it is chosen.
    pub fn exit_code(&self) -> i32 {
        match self {
            // Open Image Denoise not installed, or failing: the system's, as a thread pool's.
            Error::PostSpec(PostError::Oidn(_)) => 1,
            Error::Usage(_)
            | Error::Scene(_)
            | Error::Align(_)
            | Error::Icp(_)
            | Error::Pattern(_)
            | Error::PostSpec(_) => 2,
            // A point file that cannot be read is an I/O error; one whose content is not a
            // point set is bad input, as a bad scene is.
            Error::Points(PointsError::Io { .. }) => 1,
            Error::Points(_) | Error::Output(OutputError::Alpha { .. }) => 2,
            Error::Output(_) | Error::Compare(_) | Error::Bake(_) | Error::Bench(_) | Error::System(_) => 1,
            Error::Interrupted(_) => 130,
        }
    }
}

/// A usage error from a message.
pub(super) fn usage(msg: impl Into<String>) -> Error {
    Error::Usage(msg.into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exit_codes_follow_the_table() {
        assert_eq!(usage("x").exit_code(), 2);
        assert_eq!(Error::Icp(IcpError::Diverged).exit_code(), 2);
        assert_eq!(Error::Compare(SizeMismatch { a: (1, 1), b: (2, 2) }).exit_code(), 1);
        assert_eq!(Error::Interrupted("x".into()).exit_code(), 130);
    }
}
