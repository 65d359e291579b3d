//! Errors and warnings of the TDMS reader.
//!
//! A bad file must say where it is bad: every format error names the file,
//! the segment (counted from 0) and the byte offset in the file where the
//! reader found the problem, and what it expected there. Damage the reader
//! can read around (a last segment cut short by a crash, a data block that
//! is not a whole number of chunks) is a [`TdmsWarning`], not an error.

use std::fmt;
use std::path::PathBuf;

/// An error reading a TDMS file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TdmsError {
    /// The file could not be opened or read.
    #[error("{file}: {source}")]
    Io {
        /// The file.
        file: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not valid TDMS at a place the reader cannot read around.
    #[error("{file}: segment {segment} at byte {offset}: {problem}")]
    Format {
        /// The file.
        file: PathBuf,
        /// The segment, counted from 0.
        segment: usize,
        /// The byte offset in the file.
        offset: u64,
        /// What is wrong.
        problem: Problem,
    },
    /// A channel asked for is not in the file.
    #[error("{file}: no channel {group}/{channel} (the file has: {available})")]
    NoSuchChannel {
        /// The file.
        file: PathBuf,
        /// The group asked for.
        group: String,
        /// The channel asked for.
        channel: String,
        /// The channels the file has, `group/channel, …`.
        available: String,
    },
    /// A channel's values are not of the kind asked for (e.g. strings read as numbers).
    #[error("{file}: channel {group}/{channel} holds {data_type} values, which cannot be read as {wanted}")]
    WrongType {
        /// The file.
        file: PathBuf,
        /// The channel's group.
        group: String,
        /// The channel.
        channel: String,
        /// The channel's type.
        data_type: super::DataType,
        /// What was asked for.
        wanted: &'static str,
    },
}

/// What is wrong at a place in a TDMS file.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum Problem {
    /// A segment does not start with the `TDSm` tag.
    BadTag {
        /// The four bytes found.
        found: [u8; 4],
    },
    /// The metadata ends before the item being read.
    MetadataCutShort {
        /// The item being read.
        reading: &'static str,
    },
    /// A type code that is not a TDMS type.
    UnknownType {
        /// The code.
        code: u32,
    },
    /// A type the reader cannot read in this place.
    UnsupportedType {
        /// The type.
        data_type: super::DataType,
        /// Where it was found.
        context: &'static str,
    },
    /// A length or count larger than the bytes that hold it.
    ImplausibleSize {
        /// What the size is of.
        what: &'static str,
        /// The size in the file.
        size: u64,
        /// The most the file can hold there.
        limit: u64,
    },
    /// An object path that is not `/`, `/'group'` or `/'group'/'channel'`.
    BadPath {
        /// The path.
        path: String,
    },
    /// A string that is not UTF-8.
    NotUtf8 {
        /// What the string is.
        what: &'static str,
    },
    /// The raw data dimension is not 1 (the only one TDMS 2.0 allows).
    BadDimension {
        /// The dimension found.
        dimension: u32,
    },
    /// A raw-data index says "same as before" for an object never seen.
    NoPreviousIndex {
        /// The object's path.
        path: String,
    },
    /// The lead-in's offsets contradict each other.
    BadOffsets {
        /// The next-segment offset.
        next_segment: u64,
        /// The raw-data offset.
        raw_data: u64,
    },
    /// The raw data cannot be laid out as the metadata says.
    BadLayout {
        /// Why.
        why: &'static str,
    },
    /// The segment has raw data but no metadata to describe it, and no earlier segment does.
    NoMetadata,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Problem::BadTag { found } => write!(
                f,
                "expected the segment tag \"TDSm\", found {:?} (not a TDMS file, or a damaged one)",
                String::from_utf8_lossy(found)
            ),
            Problem::MetadataCutShort { reading } => write!(f, "the metadata ends inside the {reading}"),
            Problem::UnknownType { code } => write!(f, "unknown data type code 0x{code:08X}"),
            Problem::UnsupportedType { data_type, context } => {
                write!(f, "data type {data_type} is not supported in {context}")
            }
            Problem::ImplausibleSize { what, size, limit } => {
                write!(f, "{what} is {size}, more than the {limit} the file can hold there")
            }
            Problem::BadPath { path } => {
                write!(f, "object path {path:?} is not /, /'group' or /'group'/'channel'")
            }
            Problem::NotUtf8 { what } => write!(f, "the {what} is not UTF-8"),
            Problem::BadDimension { dimension } => write!(f, "raw data dimension {dimension}, expected 1"),
            Problem::NoPreviousIndex { path } => {
                write!(f, "object {path} reuses the previous raw data index, but no earlier segment gave one")
            }
            Problem::BadOffsets { next_segment, raw_data } => {
                write!(f, "raw data offset {raw_data} is past the next segment offset {next_segment}")
            }
            Problem::BadLayout { why } => write!(f, "raw data layout: {why}"),
            Problem::NoMetadata => {
                f.write_str("raw data without metadata, and no earlier segment has metadata")
            }
        }
    }
}

/// Damage the reader read around, with where it is.
#[derive(Debug, Clone, PartialEq)]
pub struct TdmsWarning {
    /// The segment, counted from 0 (none for a warning about a channel as a whole).
    pub segment: Option<usize>,
    /// The byte offset in the file (none for a warning about a channel as a whole).
    pub offset: Option<u64>,
    /// What was found and what the reader did.
    pub message: String,
}

impl fmt::Display for TdmsWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(segment) = self.segment {
            write!(f, "segment {segment}: ")?;
        }
        if let Some(offset) = self.offset {
            write!(f, "byte {offset}: ")?;
        }
        f.write_str(&self.message)
    }
}
