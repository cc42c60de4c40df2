//! Which vector instructions the engine uses: the widest this CPU has, or fewer when asked.
//!
//! Every code path gives the same bits: the kernels do the same IEEE operations in the same
//! order at every width, and nothing is compiled with fused multiply-add (the kernels enable
//! `avx2` or `avx512f` alone, not `fma`). The width only changes the speed; `tests/simd.rs` and
//! `tests/test_normals.py` compare the paths bit for bit.
//!
//! - [`Simd::Baseline`]: the portable build (SSE2 on x86-64, NEON on aarch64).
//! - [`Simd::Avx2`]: the closed loop's steps compiled for AVX2 (`ClosedLoop::run_steps_avx2`:
//!   three-operand instructions, no FMA) and the lanes stream's AVX2 normals kernel.
//! - [`Simd::Avx512`]: the lanes stream's AVX-512 kernel (the steps as under AVX2).
//!
//! (The AVX2 copy of the steps runs about 19% fewer instructions. On the Intel AVX-512 machine
//! of issue 19 it was no faster and was dropped; on the AMD EPYC of issue 26 it takes 0.86 of
//! the portable steps' time without noise (S1) and 0.88 with it (S2), timed in pairs, so it is
//! back: see docs/engine.md.)
//!
//! The environment variable `LYLATHERM_SIMD` (`baseline`, `avx2` or `avx512`), read once,
//! caps the level (another value is reported on stderr and ignored), and [`set_simd`] changes it at run time (for tests and benchmarks).

use std::sync::atomic::{AtomicU8, Ordering};

/// A level of vector instructions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Simd {
    /// The portable build.
    Baseline = 1,
    /// x86-64 with AVX2.
    Avx2 = 2,
    /// x86-64 with AVX-512F.
    Avx512 = 3,
}

impl Simd {
    /// Every level, lowest first.
    pub const ALL: [Simd; 3] = [Simd::Baseline, Simd::Avx2, Simd::Avx512];

    /// The level's name (as `LYLATHERM_SIMD` spells it).
    pub fn name(self) -> &'static str {
        match self {
            Simd::Baseline => "baseline",
            Simd::Avx2 => "avx2",
            Simd::Avx512 => "avx512",
        }
    }

    /// The level named `name`.
    pub fn from_name(name: &str) -> Option<Simd> {
        Simd::ALL.into_iter().find(|s| s.name() == name)
    }

    fn from_u8(v: u8) -> Option<Simd> {
        Simd::ALL.into_iter().find(|&s| s as u8 == v)
    }
}

/// The widest level this CPU has.
pub fn widest() -> Simd {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("avx2") {
            return Simd::Avx512;
        }
        if std::is_x86_feature_detected!("avx2") {
            return Simd::Avx2;
        }
    }
    Simd::Baseline
}

/// 0 until the level is first read.
static SELECTED: AtomicU8 = AtomicU8::new(0);

/// The level in use: the widest this CPU has, capped by `LYLATHERM_SIMD` or [`set_simd`].
#[inline]
pub fn simd() -> Simd {
    match Simd::from_u8(SELECTED.load(Ordering::Relaxed)) {
        Some(s) => s,
        None => {
            let cap = std::env::var("LYLATHERM_SIMD").ok().and_then(|v| {
                let level = Simd::from_name(v.trim());
                if level.is_none() {
                    // Read lazily inside a computation, so it cannot raise: say it, and use the widest.
                    eprintln!(
                        "lylatherm: LYLATHERM_SIMD = {v:?} is not a vector level (allowed \"baseline\", \"avx2\", \"avx512\"); using {}",
                        widest().name()
                    );
                }
                level
            });
            let level = cap.map_or(widest(), |c| c.min(widest()));
            SELECTED.store(level as u8, Ordering::Relaxed);
            level
        }
    }
}

/// Uses `level`, or the widest this CPU has if it has less; returns the level now in use.
pub fn set_simd(level: Simd) -> Simd {
    let level = level.min(widest());
    SELECTED.store(level as u8, Ordering::Relaxed);
    level
}
