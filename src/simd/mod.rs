//! The SIMD level, chosen once at run time, so that one release binary runs on any x86-64
//! and takes the fast paths where the CPU has them: AVX-512 (F, BW, DQ, VL), AVX2 with FMA,
//! or the portable code. Every vectorised kernel (BVH traversal, the path tracer's lanes,
//! post filters) asks here.
//!
//! `cap` lowers the level for the whole process (a level the CPU lacks is never taken): the
//! command line's `--simd` and the scene's `[render] simd` call it before rendering, so the
//! portable paths can be run and tested on a machine that has the fast ones.
//!
//! `lanes.rs` is the lane abstraction the path tracer is written over, `x8.rs` its AVX2 type.

pub mod lanes;
pub mod x8;

use std::sync::OnceLock;
use std::sync::atomic::{AtomicU8, Ordering};

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    Portable,
    Avx2,
    Avx512,
}

impl Level {
    pub fn name(self) -> &'static str {
        match self {
            Level::Portable => "portable",
            Level::Avx2 => "avx2",
            Level::Avx512 => "avx512",
        }
    }

    fn from_u8(v: u8) -> Level {
        match v {
            0 => Level::Portable,
            1 => Level::Avx2,
            _ => Level::Avx512,
        }
    }
}

/// What this CPU has.
fn detected() -> Level {
    static DETECTED: OnceLock<Level> = OnceLock::new();
    *DETECTED.get_or_init(|| {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            if has!("avx512f")
                && has!("avx512bw")
                && has!("avx512dq")
                && has!("avx512vl")
                && has!("avx2")
                && has!("fma")
            {
                return Level::Avx512;
            }
            if has!("avx2") && has!("fma") {
                return Level::Avx2;
            }
        }
        Level::Portable
    })
}

/// The process's cap on the level (no cap: `Avx512`).
static CAP: AtomicU8 = AtomicU8::new(Level::Avx512 as u8);

/// Caps the level for the rest of the process (`None`: no cap, the CPU's best).
pub fn cap(level: Option<Level>) {
    CAP.store(level.unwrap_or(Level::Avx512) as u8, Ordering::Relaxed);
}

/// Lowers the cap to `level` if it is above it.
pub fn lower(level: Level) {
    CAP.fetch_min(level as u8, Ordering::Relaxed);
}

/// The level to run at: the CPU's, capped by `cap`.
#[inline]
pub fn level() -> Level {
    detected().min(Level::from_u8(CAP.load(Ordering::Relaxed)))
}

/// The CPU's own level, whatever the cap (for tests that compare the paths).
pub fn cpu_level() -> Level {
    detected()
}
