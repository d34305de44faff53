//! Instruction-set levels of the raster path and of the point path, chosen at run time
//! (docs/PERFORMANCE.md, "SIMD levels").
//!
//! One binary runs on any x86-64 and uses what the processor has: the raster path's rows and the
//! point path's batches ([`crate::Texture::eval_many`], [`crate::Texture::eval`]; eight points in
//! lanes, their tile reads gathers at AVX2) are compiled three times, for the x86-64
//! baseline (SSE2), for AVX2 with FMA, and for AVX-512, and each call picks the best level that
//! the processor reports and that [`set_max_level`] or the environment variable `PISTEX_SIMD`
//! (`baseline`, `avx2` or `avx512`) allows. The three compile
//! the same source with the same operations in the same order (Rust does not fuse a multiply and an
//! add unless asked to), so every level renders the same bits; the levels differ in how many
//! values one instruction handles. Other processors run the baseline build.
//!
//! ```
//! use pistex::simd::{self, Level};
//! let best = simd::detected();
//! assert!(best.is_available());
//! assert!(Level::Baseline.is_available());
//! ```

use std::sync::OnceLock;
use std::sync::atomic::{AtomicU8, Ordering};

/// An instruction-set level the raster path is compiled for, lowest first.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Level {
    /// The target's baseline (on x86-64: SSE2, four `f32` lanes).
    Baseline,
    /// x86-64 AVX2 and FMA (eight `f32` lanes).
    Avx2,
    /// x86-64 AVX-512 F, VL, BW and DQ with AVX2 and FMA (sixteen `f32` lanes).
    Avx512,
}

impl Level {
    /// Every level, lowest first.
    pub const ALL: [Self; 3] = [Self::Baseline, Self::Avx2, Self::Avx512];

    /// Whether this processor runs the level.
    #[must_use]
    pub fn is_available(self) -> bool {
        match self {
            Self::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            Self::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            #[cfg(target_arch = "x86_64")]
            Self::Avx512 => {
                Self::Avx2.is_available()
                    && std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512vl")
                    && std::arch::is_x86_feature_detected!("avx512bw")
                    && std::arch::is_x86_feature_detected!("avx512dq")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The level's name, as `PISTEX_SIMD` takes it.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Baseline => "baseline",
            Self::Avx2 => "avx2",
            Self::Avx512 => "avx512",
        }
    }

    /// The level named `name` (see [`Self::name`]; `sse2` is the baseline), if any.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        match name.trim().to_ascii_lowercase().as_str() {
            "baseline" | "sse2" => Some(Self::Baseline),
            "avx2" => Some(Self::Avx2),
            "avx512" => Some(Self::Avx512),
            _ => None,
        }
    }

    /// The best available level not above `self`.
    #[must_use]
    pub fn available_at_most(self) -> Self {
        Self::ALL
            .into_iter()
            .rev()
            .find(|l| *l <= self && l.is_available())
            .unwrap_or(Self::Baseline)
    }
}

impl std::fmt::Display for Level {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The best level this processor runs.
#[must_use]
pub fn detected() -> Level {
    static DETECTED: OnceLock<Level> = OnceLock::new();
    *DETECTED.get_or_init(|| Level::Avx512.available_at_most())
}

/// No cap set by [`set_max_level`].
const UNSET: u8 = u8::MAX;

static MAX_LEVEL: AtomicU8 = AtomicU8::new(UNSET);

/// The cap from `PISTEX_SIMD`, read once (an unknown name caps nothing).
fn env_cap() -> Option<Level> {
    static ENV: OnceLock<Option<Level>> = OnceLock::new();
    *ENV.get_or_init(|| {
        std::env::var("PISTEX_SIMD")
            .ok()
            .and_then(|v| Level::from_name(&v))
    })
}

/// Caps the level of every render, `eval` and `eval_many` that starts after this call, for the whole
/// process (`None`: back to `PISTEX_SIMD`, or to the detected level). For comparing levels in one
/// run; every level renders the same values.
pub fn set_max_level(level: Option<Level>) {
    MAX_LEVEL.store(level.map_or(UNSET, |l| l as u8), Ordering::Relaxed);
}

/// The level renders, `eval` and `eval_many` use now: [`detected`], capped by [`set_max_level`] or else by `PISTEX_SIMD`.
#[must_use]
pub fn level() -> Level {
    let cap = match MAX_LEVEL.load(Ordering::Relaxed) {
        UNSET => env_cap(),
        v => Level::ALL.get(usize::from(v)).copied(),
    };
    cap.map_or_else(detected, Level::available_at_most)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_levels_cap_downwards() {
        for l in Level::ALL {
            assert_eq!(Level::from_name(l.name()), Some(l), "{l}");
            let capped = l.available_at_most();
            assert!(
                capped <= l && capped.is_available(),
                "{l} capped to {capped}"
            );
        }
        assert_eq!(Level::from_name(" SSE2 "), Some(Level::Baseline), "alias");
        assert_eq!(Level::from_name("neon"), None, "unknown name");
        assert!(detected().is_available(), "the detected level runs");
    }
}
