//! Terminal progress bars for the library's long tasks (`wtdaq::progress`).
//!
//! The library only counts; this file decides how a count looks on stderr.
//! Several tasks may run at once (the demo records runs in parallel), so all
//! bars of one command share an `indicatif::MultiProgress`.

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use wtdaq::progress::{Drawer, Progress, TaskDrawer, Unit};

/// Bars on stderr when `show`, nothing otherwise (`--quiet`).
pub fn bars(show: bool) -> Progress {
    if show { Progress::to(Bars(MultiProgress::new())) } else { Progress::none() }
}

struct Bars(MultiProgress);
/// A bar, and whether it stays on screen when its task is over (the demo's
/// recordings do; a reduction's or an export's bar is cleared).
struct Bar(ProgressBar, bool);

fn template(unit: Unit) -> &'static str {
    match unit {
        Unit::Bytes => "{msg} [{bar:40}] {bytes}/{total_bytes} {bytes_per_sec} eta {eta}",
        Unit::Figures => "{msg} [{bar:40}] {pos}/{len} figures",
        Unit::Seconds => "{msg:>16} [{bar:30}] {pos}/{len} s device time",
    }
}

fn style(unit: Unit) -> ProgressStyle {
    // The templates above are constants; a bad one is a bug caught by the
    // unit test below, and falls back to the default style rather than panic.
    ProgressStyle::with_template(template(unit))
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ")
}

impl Drawer for Bars {
    fn task(&self, label: &str, total: u64, unit: Unit) -> Box<dyn TaskDrawer> {
        let b = self.0.add(ProgressBar::new(total));
        b.set_style(style(unit));
        b.set_message(label.to_owned());
        Box::new(Bar(b, unit == Unit::Seconds))
    }
}

impl TaskDrawer for Bar {
    fn set_position(&self, pos: u64) {
        self.0.set_position(pos);
    }
    fn inc(&self, n: u64) {
        self.0.inc(n);
    }
    fn finish(&self) {
        if self.1 { self.0.finish() } else { self.0.finish_and_clear() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_unit_has_a_valid_template() {
        for u in [Unit::Bytes, Unit::Figures, Unit::Seconds] {
            assert!(ProgressStyle::with_template(template(u)).is_ok(), "{u:?}");
        }
    }
}
