//! What the live console says before recording, typed.

use std::fmt;

/// Which thing about a recording a [`ConsoleWarning`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConsoleWarningKind {
    /// No `--tare-run`: live points are flagged "no tare".
    NoTareRun,
    /// The tare run is not yet in the campaign folder.
    TareRunMissing,
    /// The run named as tare run is not a tare run.
    NotATareRun,
    /// The tare run cannot be read: the run is recorded, live points are untared.
    TareRunUnreadable,
    /// The campaign's tunnel or model file cannot be read: the console uses the built-in ones.
    CampaignUnreadable,
}

/// Something the operator should know before recording (the pre-flight
/// prints it): its kind, and the sentence as [`Display`](fmt::Display).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConsoleWarning {
    /// What it is about.
    pub kind: ConsoleWarningKind,
    /// The sentence.
    pub message: String,
}

impl fmt::Display for ConsoleWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl crate::warning::Warn for ConsoleWarning {
    fn kind(&self) -> &'static str {
        match self.kind {
            ConsoleWarningKind::NoTareRun => "no-tare-run",
            ConsoleWarningKind::TareRunMissing => "tare-run-missing",
            ConsoleWarningKind::NotATareRun => "not-a-tare-run",
            ConsoleWarningKind::TareRunUnreadable => "tare-run-unreadable",
            ConsoleWarningKind::CampaignUnreadable => "campaign-unreadable",
        }
    }
}
