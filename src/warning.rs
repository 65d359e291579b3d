//! Warnings: what is worth saying about work that went on.
//!
//! A warning never stops the work (an error does). Each layer says its
//! warnings in a type of its own, each kind a variant or a kind field:
//! the reduction's [`reduce::Warning`](crate::reduce::Warning), the
//! planner's [`plan::PlanWarning`](crate::plan::PlanWarning), the report's
//! [`report::ReportWarning`](crate::report::ReportWarning), the export's
//! [`archive::ExportWarning`](crate::archive::ExportWarning), the live
//! console's [`acquire::ConsoleWarning`](crate::acquire::ConsoleWarning)
//! and the importers' [`import::ImportWarning`](crate::import::ImportWarning).
//! Every one is a [`Warn`]: a short stable [`kind`](Warn::kind) for a
//! program (a test, the report page's `data-kind`), and its sentence as
//! [`Display`](fmt::Display), which names the file, the run or the
//! set-point it is about.
//!
//! A person sees a warning in one way, [`line()`]: `warning: ` and the
//! sentence, on stderr for every subcommand and in the live console's
//! pre-flight; the report page lists the sentences.

use std::fmt;

/// A typed warning (see the module docs).
pub trait Warn: fmt::Display {
    /// A short stable name of the kind, e.g. `blockage`.
    fn kind(&self) -> &'static str;
}

/// The line a warning is shown as: `warning: SENTENCE`.
pub fn line(w: &dyn fmt::Display) -> String {
    format!("warning: {w}")
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_warning_line_is_the_sentence_after_warning() {
        assert_eq!(super::line(&"x.csv: ends in a partial line"), "warning: x.csv: ends in a partial line");
    }
}
