//! The event rate limiter: at most [`EVENTS_PER_SECOND`] events of one kind
//! are logged one by one each second; the rest are counted and summarised.
//!
//! Why: a noisy line (a corrupt cable) can produce thousands of `bad_line`
//! events a second; listing each would bury the run's events and cost the
//! recorder more than the samples. The counters keep every one.

use std::time::{Duration, Instant};

use super::EVENTS_PER_SECOND;
use crate::record::EventKind;

/// Per-kind counts in the current one-second window.
#[derive(Default)]
pub(super) struct Limiter {
    window_start: Option<Instant>,
    /// (kind, logged this window, suppressed this window).
    counts: Vec<(EventKind, u32, u64)>,
}

impl Limiter {
    /// Whether an event of `kind` may be logged now; counts those that may not,
    /// and puts the suppressed counts of a window that ended into `summary`.
    pub(super) fn allow(
        &mut self,
        kind: &EventKind,
        now: Instant,
        summary: &mut Vec<(EventKind, u64)>,
    ) -> bool {
        let start = *self.window_start.get_or_insert(now);
        if now.duration_since(start) >= Duration::from_secs(1) {
            self.window_start = Some(now);
            self.drain(summary);
        }
        let i = match self.counts.iter().position(|(k, _, _)| k == kind) {
            Some(i) => i,
            None => {
                self.counts.push((kind.clone(), 0, 0));
                self.counts.len() - 1
            }
        };
        let entry = &mut self.counts[i];
        entry.1 += 1;
        if entry.1 > EVENTS_PER_SECOND {
            entry.2 += 1;
            false
        } else {
            true
        }
    }

    /// Put every suppressed count into `summary` and start afresh.
    pub(super) fn drain(&mut self, summary: &mut Vec<(EventKind, u64)>) {
        for (k, n, sup) in self.counts.iter_mut() {
            if *sup > 0 {
                summary.push((k.clone(), *sup));
            }
            *n = 0;
            *sup = 0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_new_second_reports_what_the_last_suppressed() {
        let mut l = Limiter::default();
        let t0 = Instant::now();
        let mut summary = Vec::new();
        let allowed = (0..30).filter(|_| l.allow(&EventKind::Gap, t0, &mut summary)).count();
        assert_eq!(allowed, EVENTS_PER_SECOND as usize);
        assert!(l.allow(&EventKind::Crc, t0, &mut summary), "kinds are limited separately");
        assert!(summary.is_empty());
        assert!(l.allow(&EventKind::Gap, t0 + Duration::from_millis(1001), &mut summary));
        assert_eq!(summary, vec![(EventKind::Gap, 10)]);
    }
}
