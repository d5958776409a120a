//! The checked SIMD level ([`Isa`]), run-time detection, and [`dispatch`]: the only way from a
//! [`Level`] to a backend token.
//!
//! Each x86 level lists its CPU features once (`x86_levels.rs`); the same list makes both the
//! run-time check and the `#[target_feature]` wrapper the kernel runs in, so the wrapper never
//! enables a feature that the check did not see (and the build scripts' `cfg(gonio_cpu_*)`, so
//! the per-level tests are ignored exactly where the check fails, see [`crate::level_tests`]).

use crate::{Level, LevelError, Scalar, Simd};
use std::sync::OnceLock;

/// A computation written once over any backend. `run` and everything it calls should be
/// `#[inline(always)]` so that it compiles inside the backend's `#[target_feature]` wrapper.
///
/// ```
/// use gonio_simd::{dispatch, Isa, Kernel, Simd};
///
/// /// Sum of a slice, LANES at a time.
/// struct Sum<'a>(&'a [f32]);
/// impl Kernel for Sum<'_> {
///     type Output = f32;
///     #[inline(always)]
///     fn run<S: Simd>(self, s: S) -> f32 {
///         let mut acc = s.splat(0.0);
///         let mut chunks = self.0.chunks_exact(S::LANES);
///         for c in &mut chunks {
///             acc = s.add(acc, s.load(c));
///         }
///         let lanes: f32 = (0..S::LANES).map(|k| s.lane(acc, k)).sum();
///         lanes + chunks.remainder().iter().sum::<f32>()
///     }
/// }
///
/// let xs: Vec<f32> = (0..100).map(|i| i as f32).collect();
/// assert_eq!(dispatch(Isa::best(), Sum(&xs)), 4950.0);
/// ```
pub trait Kernel {
    /// What the kernel returns.
    type Output;
    /// The computation on backend `S`; `s` is the token proving `S` runs on this CPU.
    fn run<S: Simd>(self, s: S) -> Self::Output;
}

/// A [`Level`] this CPU was checked to run: the only way to reach a SIMD backend.
///
/// ```
/// use gonio_simd::{Isa, Level};
///
/// let best = Isa::best();
/// assert!(best.level().supported());
/// assert_eq!(Isa::new(Level::Scalar).unwrap().lanes(), 1);
/// // A level the CPU lacks is an error, never a silent fallback.
/// for l in Level::ALL {
///     assert_eq!(Isa::new(l).is_ok(), l.supported());
/// }
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Isa {
    level: Level,
}

impl Isa {
    /// `level` if this CPU runs it, else [`LevelError::Unsupported`].
    pub fn new(level: Level) -> Result<Isa, LevelError> {
        if level.supported() {
            Ok(Isa { level })
        } else {
            Err(LevelError::Unsupported(level))
        }
    }

    /// The plain-Rust backend, on every CPU.
    pub fn scalar() -> Isa {
        Isa {
            level: Level::Scalar,
        }
    }

    /// The widest level this CPU runs (detected once).
    pub fn best() -> Isa {
        Isa {
            level: Level::best(),
        }
    }

    /// Parse a level name (`scalar`, `sse4`, `avx2`, `avx512`, `neon`, or `auto` for the
    /// widest); unknown names and levels this CPU lacks are errors.
    ///
    /// ```
    /// use gonio_simd::Isa;
    /// assert_eq!(Isa::parse("auto").unwrap(), Isa::best());
    /// assert!(Isa::parse("avx1024").is_err());
    /// ```
    pub fn parse(s: &str) -> Result<Isa, LevelError> {
        match s.trim().to_ascii_lowercase().as_str() {
            "auto" | "" => Ok(Isa::best()),
            name => {
                Isa::new(Level::from_name(name).ok_or_else(|| LevelError::Unknown(name.into()))?)
            }
        }
    }

    /// `GONIO_SIMD` if set (an error if it names a level this CPU lacks), else the widest.
    pub fn from_env() -> Result<Isa, LevelError> {
        match std::env::var("GONIO_SIMD") {
            Ok(v) => Isa::parse(&v),
            Err(_) => Ok(Isa::best()),
        }
    }

    /// Every level this CPU runs, narrowest first.
    pub fn available() -> Vec<Isa> {
        Level::ALL
            .into_iter()
            .filter_map(|l| Isa::new(l).ok())
            .collect()
    }

    /// The level.
    pub fn level(self) -> Level {
        self.level
    }

    /// Lanes per vector.
    pub fn lanes(self) -> usize {
        self.level.lanes()
    }

    /// The level's name.
    pub fn name(self) -> &'static str {
        self.level.name()
    }
}

impl std::fmt::Display for Isa {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.level.name())
    }
}

/// Run `k` on `isa`'s backend, inside a `#[target_feature]` function for that instruction set.
#[inline]
pub fn dispatch<K: Kernel>(isa: Isa, k: K) -> K::Output {
    match isa.level {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: an `Isa` exists only for a level whose features `supported()` found, and
        // each wrapper enables exactly those (one list makes both, see `x86_levels.rs`).
        Level::Sse4 => unsafe { x86::run_sse4(k, crate::Sse4::new_unchecked()) },
        #[cfg(target_arch = "x86_64")]
        Level::Avx2 => unsafe { x86::run_avx2(k, crate::Avx2::new_unchecked()) },
        #[cfg(target_arch = "x86_64")]
        Level::Avx512 => unsafe { x86::run_avx512(k, crate::Avx512::new_unchecked()) },
        #[cfg(target_arch = "aarch64")]
        Level::Neon => k.run(crate::Neon::new()),
        // Scalar, and levels of other architectures, which `Isa::new` never accepts here.
        _ => k.run(Scalar),
    }
}

/// Detection, once per process.
pub(crate) fn detect(level: Level) -> bool {
    static FOUND: OnceLock<[bool; 5]> = OnceLock::new();
    let found = FOUND.get_or_init(|| Level::ALL.map(detect_now));
    found[Level::ALL.iter().position(|&l| l == level).unwrap_or(0)]
}

fn detect_now(level: Level) -> bool {
    match level {
        Level::Scalar => true,
        #[cfg(target_arch = "x86_64")]
        Level::Sse4 => x86::has_sse4(),
        #[cfg(target_arch = "x86_64")]
        Level::Avx2 => x86::has_avx2(),
        #[cfg(target_arch = "x86_64")]
        Level::Avx512 => x86::has_avx512(),
        #[cfg(target_arch = "aarch64")]
        Level::Neon => true,
        #[allow(unreachable_patterns)]
        _ => false,
    }
}

/// The feature list of each x86 level, as written in the wrappers and the checks.
#[cfg(target_arch = "x86_64")]
pub const X86_FEATURES: [(Level, &[&str]); 3] = [
    (Level::Sse4, x86::SSE4),
    (Level::Avx2, x86::AVX2),
    (Level::Avx512, x86::AVX512),
];

#[cfg(target_arch = "x86_64")]
mod x86 {
    use crate::Kernel;

    // The feature lists (crates/simd/src/x86_levels.rs, shared with the build scripts that
    // set `cfg(gonio_cpu_<level>)` for the per-level tests).
    include!("x86_levels.rs");

    /// One feature list per level makes the run-time check, the `#[target_feature]` wrapper
    /// and the documented list.
    macro_rules! x86_levels {
        ($($name:ident $list:ident $has:ident $run:ident $token:ident [$($f:tt),+];)+) => {$(
            pub const $list: &[&str] = &[$($f),+];
            pub fn $has() -> bool {
                true $(&& is_x86_feature_detected!($f))+
            }
            $(#[target_feature(enable = $f)])+
            pub unsafe fn $run<K: Kernel>(k: K, t: crate::$token) -> K::Output {
                k.run(t)
            }
        )+};
    }

    with_x86_levels!(x86_levels);
}
