//! What the reader notices that is not an error: [`LvmWarning`].
//!
//! A recording cut short, a Latin-1 line, a `Samples` count that the rows
//! do not match, a newer writer, a skipped special block: none of these
//! stops the reading, but each is worth telling whoever imports the file.
//! They are values, not text, so a caller (or a test) can tell them apart;
//! their `Display` is the sentence printed.

/// Something the reader noticed that is not an error.
#[derive(Debug, Clone, PartialEq)]
pub enum LvmWarning {
    /// The file ends in a line without its newline (the writer was stopped); it was not read.
    PartialLastLine {
        /// Its line number.
        line: u64,
        /// Its length in bytes.
        bytes: usize,
    },
    /// A line is not UTF-8 and was read as Latin-1 (said once per file).
    Latin1 {
        /// The first such line.
        line: u64,
    },
    /// A channel's non-empty values differ from its declared `Samples`.
    SamplesDiffer {
        /// Line of the segment header.
        line: u64,
        /// The channel.
        channel: String,
        /// `Samples` in the header.
        declared: u64,
        /// Non-empty values read.
        read: u64,
    },
    /// The writer is newer than this reader knows.
    WriterVersion {
        /// The `Writer_Version` line.
        line: u64,
        /// Its value.
        version: String,
    },
    /// A special block was skipped.
    SpecialBlock {
        /// Its first line.
        line: u64,
        /// Lines inside it.
        lines: u64,
    },
}

impl std::fmt::Display for LvmWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LvmWarning::PartialLastLine { line, bytes } => write!(
                f,
                "line {line}: the file ends in a partial line ({bytes} bytes, no newline; the writer was stopped?), not read"
            ),
            LvmWarning::Latin1 { line } => {
                write!(f, "line {line}: not UTF-8, read as Latin-1 (and so is every such line)")
            }
            LvmWarning::SamplesDiffer { line, channel, declared, read } => write!(
                f,
                "segment at line {line}: channel `{channel}` declares {declared} samples, {read} values read"
            ),
            LvmWarning::WriterVersion { line, version } => {
                write!(f, "line {line}: Writer_Version {version} is newer than 2; read as version 2")
            }
            LvmWarning::SpecialBlock { line, lines } => {
                write!(f, "line {line}: special block of {lines} lines skipped")
            }
        }
    }
}
