//! What a report says about itself, typed (besides the reduction's
//! [`Warning`](crate::reduce::Warning)s).

use std::fmt;

/// Which thing about a report a [`ReportWarning`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReportWarningKind {
    /// The runs' schedules name different full-scale bodies; the default axis is drawn.
    FullScaleBodies,
    /// A reference label is cut to its cap.
    LabelCut,
    /// A reference citation is cut to its cap.
    CitationCut,
}

/// Something the report says about itself: its kind, and the sentence
/// (naming the file or the runs) as [`Display`](fmt::Display).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReportWarning {
    /// What it is about.
    pub kind: ReportWarningKind,
    /// The sentence.
    pub message: String,
}

impl fmt::Display for ReportWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl crate::warning::Warn for ReportWarning {
    fn kind(&self) -> &'static str {
        match self.kind {
            ReportWarningKind::FullScaleBodies => "full-scale-bodies",
            ReportWarningKind::LabelCut => "label-cut",
            ReportWarningKind::CitationCut => "citation-cut",
        }
    }
}
