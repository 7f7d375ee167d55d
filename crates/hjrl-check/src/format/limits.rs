//! Resource limits, checked before anything is allocated.

/// Limits on what an input may make the program allocate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Most grid nodes (product over axes).
    pub max_nodes: u64,
    /// Largest file read (certificate, problem, value file), and the largest allocation
    /// bound a check is admitted with (`verify::budget`).
    pub max_bytes: u64,
    /// Most units of work (interval operations) a check is admitted with (`verify::budget`).
    pub max_work: u64,
}

/// Default work limit (proofs-notes/budget.md): admits the shipped 2D presets with every claim.
pub const DEFAULT_MAX_WORK: u64 = 10_000_000_000_000;

/// Default node limit: 2^24 nodes (128 MiB per f64 array).
pub const DEFAULT_MAX_NODES: u64 = 1 << 24;
/// Default file-size limit: 1 GiB.
pub const DEFAULT_MAX_BYTES: u64 = 1 << 30;

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_nodes: DEFAULT_MAX_NODES,
            max_bytes: DEFAULT_MAX_BYTES,
            max_work: DEFAULT_MAX_WORK,
        }
    }
}
