//! SIMD levels, run-time detection (once), and forcing a level through `GONIO_SIMD`.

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
    Unknown(String),
    Unsupported(Level),
}

impl std::fmt::Display for LevelError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LevelError::Unknown(s) => write!(
                f,
                "unknown SIMD level '{s}' (expected scalar, sse4, avx2, avx512 or auto)"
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
    pub const ALL: [Level; 5] = [
        Level::Scalar,
        Level::Sse4,
        Level::Avx2,
        Level::Avx512,
        Level::Neon,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Level::Scalar => "scalar",
            Level::Sse4 => "sse4",
            Level::Avx2 => "avx2",
            Level::Avx512 => "avx512",
            Level::Neon => "neon",
        }
    }

    pub fn lanes(self) -> usize {
        match self {
            Level::Scalar => 1,
            Level::Sse4 => 4,
            Level::Avx2 => 8,
            Level::Avx512 => 16,
            Level::Neon => 4,
        }
    }

    /// Does this CPU run the level?
    pub fn supported(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            match self {
                Level::Scalar => true,
                Level::Sse4 => {
                    is_x86_feature_detected!("sse4.1") && is_x86_feature_detected!("popcnt")
                }
                Level::Avx2 => {
                    is_x86_feature_detected!("avx2")
                        && is_x86_feature_detected!("fma")
                        && is_x86_feature_detected!("popcnt")
                }
                Level::Avx512 => {
                    is_x86_feature_detected!("avx512f")
                        && is_x86_feature_detected!("avx512bw")
                        && is_x86_feature_detected!("avx512dq")
                        && is_x86_feature_detected!("avx512vl")
                        && is_x86_feature_detected!("avx2")
                        && is_x86_feature_detected!("fma")
                }
                Level::Neon => false,
            }
        }
        #[cfg(target_arch = "aarch64")]
        {
            matches!(self, Level::Scalar | Level::Neon)
        }
        #[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
        {
            self == Level::Scalar
        }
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

    /// Parse a level name; `auto` is the widest supported one. Refuses levels the CPU lacks.
    pub fn parse(s: &str) -> Result<Level, LevelError> {
        let l = match s.trim().to_ascii_lowercase().as_str() {
            "auto" | "" => return Ok(Level::best()),
            "scalar" => Level::Scalar,
            "sse4" | "sse4.1" | "sse" => Level::Sse4,
            "avx2" => Level::Avx2,
            "avx512" | "avx-512" => Level::Avx512,
            "neon" => Level::Neon,
            other => return Err(LevelError::Unknown(other.to_string())),
        };
        if l.supported() {
            Ok(l)
        } else {
            Err(LevelError::Unsupported(l))
        }
    }

    /// The level to use: `GONIO_SIMD` if set (an error if it names a level this CPU lacks),
    /// else the widest supported.
    pub fn from_env() -> Result<Level, LevelError> {
        match std::env::var("GONIO_SIMD") {
            Ok(v) => Level::parse(&v),
            Err(_) => Ok(Level::best()),
        }
    }
}

impl std::fmt::Display for Level {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
