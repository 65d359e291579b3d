//! The types the parallel load-cell reader and its fast path share: one
//! parsed chunk ([`Chunk`]), one sample as binning needs it ([`TimedFt`])
//! and how many rejected samples a read names ([`MAX_REJECTED_KEPT`]).
//!
//! They sit in their own file so that the chunk splitter (`parallel`) and
//! the line parser (`fast`) both depend on it and not on each other: the
//! splitter calls the parser, the parser knows nothing of the splitter.

use super::ReadWarning;

/// How many rejected samples a read keeps to name in its warning (the
/// rest are only counted, so memory stays bounded whatever the file holds).
pub(crate) const MAX_REJECTED_KEPT: usize = 16;

/// One load-cell sample as binning needs it: `t_s` and Fx..Tz (N, N·m).
pub(crate) type TimedFt = (f64, [f64; 6]);

/// One chunk of whole lines of a `loadcell.csv`, parsed (by the fast path
/// or by the exact reader over the chunk), with what the stitching of
/// chunks in file order needs to check order across chunk boundaries.
pub(super) struct Chunk {
    /// The accepted samples, in file order.
    pub(super) samples: Vec<TimedFt>,
    /// Line ends in the chunk (lines it covered).
    pub(super) newlines: u64,
    /// (line in chunk, t_s, seq) of its first sample.
    pub(super) first: Option<(u64, f64, u64)>,
    /// (t_s, seq) of its last sample.
    pub(super) last: Option<(f64, u64)>,
    /// Rows read.
    pub(super) rows: u64,
    /// Gaps inside the chunk, lines counted from the chunk's start.
    pub(super) warnings: Vec<ReadWarning>,
    /// Samples the caller's `accept` refused (non-physical).
    pub(super) rejected: u64,
    /// The first few of them: (line in chunk, t_s, ft).
    pub(super) rejected_first: Vec<(u64, f64, [f64; 6])>,
}
