//! SIMD levels: names, lane counts, and whether this CPU runs them ([`crate::Isa`] is the
//! checked form that reaches a backend).

use std::sync::OnceLock;

/// An instruction-set level and its lane count.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Level {
    /// Plain Rust, 1 lane.
    Scalar,
    /// SSE4.1, 4 lanes (x86_64).
    Sse4,
    /// AVX2 + FMA, 8 lanes (x86_64).
    Avx2,
    /// AVX-512 F/BW/DQ/VL, 16 lanes (x86_64).
    Avx512,
    /// NEON, 4 lanes (aarch64).
    Neon,
}

/// A level was asked for that is unknown or that this CPU lacks.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LevelError {
    /// The name is not a level.
    Unknown(String),
    /// The level exists but this CPU does not run it.
    Unsupported(Level),
}

impl std::fmt::Display for LevelError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LevelError::Unknown(s) => write!(
                f,
                "unknown SIMD level '{s}' (expected scalar, sse4, avx2, avx512, neon or auto)"
            ),
            LevelError::Unsupported(l) => write!(
                f,
                "this CPU lacks {} (available: {})",
                l.name(),
                Level::available()
                    .iter()
                    .map(|l| l.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        }
    }
}

impl std::error::Error for LevelError {}

impl Level {
    /// Every level, on any architecture.
    pub const ALL: [Level; 5] = [
        Level::Scalar,
        Level::Sse4,
        Level::Avx2,
        Level::Avx512,
        Level::Neon,
    ];

    /// The level's name as `--simd` and `GONIO_SIMD` take it.
    pub fn name(self) -> &'static str {
        match self {
            Level::Scalar => "scalar",
            Level::Sse4 => "sse4",
            Level::Avx2 => "avx2",
            Level::Avx512 => "avx512",
            Level::Neon => "neon",
        }
    }

    /// Lanes per vector.
    pub fn lanes(self) -> usize {
        match self {
            Level::Scalar => 1,
            Level::Sse4 => 4,
            Level::Avx2 => 8,
            Level::Avx512 => 16,
            Level::Neon => 4,
        }
    }

    /// Does this CPU run the level? (Detected once; an x86 level checks every feature its
    /// `#[target_feature]` wrapper enables, [`crate::X86_FEATURES`].)
    pub fn supported(self) -> bool {
        crate::isa::detect(self)
    }

    /// The levels this CPU runs, narrowest first (by lane count).
    pub fn available() -> Vec<Level> {
        Level::ALL.into_iter().filter(|l| l.supported()).collect()
    }

    /// The widest level this CPU runs (detected once).
    pub fn best() -> Level {
        static BEST: OnceLock<Level> = OnceLock::new();
        *BEST.get_or_init(|| *Level::available().last().unwrap_or(&Level::Scalar))
    }

    /// The level of a name (`scalar`, `sse4`/`sse4.1`/`sse`, `avx2`, `avx512`/`avx-512`,
    /// `neon`), whether or not this CPU runs it; [`crate::Isa::parse`] also takes `auto` and
    /// checks support.
    ///
    /// ```
    /// use gonio_simd::Level;
    /// assert_eq!(Level::from_name("AVX2"), Some(Level::Avx2));
    /// assert_eq!(Level::from_name("auto"), None);
    /// ```
    pub fn from_name(s: &str) -> Option<Level> {
        Some(match s.trim().to_ascii_lowercase().as_str() {
            "scalar" => Level::Scalar,
            "sse4" | "sse4.1" | "sse" => Level::Sse4,
            "avx2" => Level::Avx2,
            "avx512" | "avx-512" => Level::Avx512,
            "neon" => Level::Neon,
            _ => return None,
        })
    }
}

impl std::fmt::Display for Level {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
