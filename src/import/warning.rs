//! What an import noticed that is not an error: [`ImportWarning`].
//!
//! The reader's own warnings (a cut-short last line, Latin-1, a `Samples`
//! count that differs, …; a format's reader without a warning type of its
//! own gives a [`ImportWarning::Note`]) and the importer's (a unit label that
//! contradicts the column it is mapped to, a load at the cell's rating). They are values so callers and
//! tests can tell them apart; `Display` gives the line printed, which names
//! the file.

use std::path::PathBuf;

use crate::import::lvm::LvmWarning;

/// Something an import noticed; printed as `FILE: …`.
#[derive(Debug, Clone, PartialEq)]
pub enum ImportWarning {
    /// The reader noticed something in the file.
    Reader {
        /// The `.lvm` file.
        file: PathBuf,
        /// What.
        warning: LvmWarning,
    },
    /// Something else the reader or the import noticed.
    Note {
        /// The source file.
        file: PathBuf,
        /// What, in words.
        message: String,
    },
    /// A channel's unit label is a known unit other than the one its column names.
    UnitLabel {
        /// The `.lvm` file.
        file: PathBuf,
        /// The segment (0-based).
        segment: usize,
        /// The channel.
        channel: String,
        /// Its `Y_Unit_Label`.
        label: String,
        /// The unit the label names.
        label_unit: &'static str,
        /// The run-format column it is mapped to.
        column: String,
    },
}

impl crate::warning::Warn for ImportWarning {
    fn kind(&self) -> &'static str {
        match self {
            ImportWarning::Reader { .. } => "reader",
            ImportWarning::Note { .. } => "note",
            ImportWarning::UnitLabel { .. } => "unit-label",
        }
    }
}

impl std::fmt::Display for ImportWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ImportWarning::Reader { file, warning } => write!(f, "{}: {warning}", file.display()),
            ImportWarning::Note { file, message } => write!(f, "{}: {message}", file.display()),
            ImportWarning::UnitLabel { file, segment, channel, label, label_unit, column } => write!(
                f,
                "{}: segment {segment}: channel `{channel}` is labelled `{label}` ({label_unit}) but is mapped to {column}",
                file.display()
            ),
        }
    }
}
