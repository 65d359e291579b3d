//! The time axis of a recorded stream, checked one timestamp at a time.
//!
//! The reduction bins every sample by its `t_s` (seconds since the run
//! began), so a bin vector is as long as the last timestamp is large: one
//! `t_s` of 1e8 s at the end of a file would ask for a billion bins, and a
//! clock that stands still puts every sample into one bin and moves a
//! plateau's window without a word. A [`TimeAxisGuard`] is fed each
//! timestamp with its file line, before the sample is binned, and says
//! whether to keep it ([`Verdict::Keep`]) or leave it out
//! ([`Verdict::Skip`]); at the end ([`TimeAxisGuard::finish`]) it hands
//! out what it saw ([`TimeAxisReport`]), each issue naming its line, for
//! the run's warnings.
//!
//! The rules, in the order they are checked:
//! - a timestamp that is not finite, negative, or later than
//!   [`MAX_SPAN_S`] is left out (the binner's memory stays bounded whatever
//!   the file holds);
//! - a timestamp before the last kept one is left out (time going back);
//! - a timestamp equal to the last kept one is left out: only the first
//!   sample of a stuck clock is binned, so a stuck stretch cannot weigh one
//!   bin with hundreds of samples (an all-zero clock keeps one sample);
//! - a forward step longer than [`CLOCK_GAP_S`] is kept but said (a clock
//!   that jumped an hour, or a recorder that stopped writing).
//!
//! The guard holds a fixed amount of state (counts and the first lines),
//! whatever the length of the stream.

use std::fmt;
use std::path::{Path, PathBuf};

/// The latest timestamp binned, s (12 hours; a force-test run lasts
/// minutes). Bins are counted from t = 0, so this bounds a stream's bins:
/// 432 000 of them at the default 0.1 s.
pub const MAX_SPAN_S: f64 = 12.0 * 3600.0;

/// A forward step of the clock longer than this (s) is said.
pub const CLOCK_GAP_S: f64 = 60.0;

/// How many clock gaps are kept, with their lines, for the warning.
const GAPS_KEPT: usize = 5;

/// Whether to bin a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Bin it.
    Keep,
    /// Leave it out (the guard counted it).
    Skip,
}

impl Verdict {
    /// Whether the sample is binned.
    pub fn keep(self) -> bool {
        self == Verdict::Keep
    }
}

/// Samples left out for one reason: how many, and the first one.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Skipped {
    /// How many samples.
    pub count: u64,
    /// The first one's line (1-based, the header is line 1).
    pub first_line: u64,
    /// The first one's `t_s`.
    pub first_t_s: f64,
}

impl Skipped {
    fn add(&mut self, line: u64, t_s: f64) {
        if self.count == 0 {
            self.first_line = line;
            self.first_t_s = t_s;
        }
        self.count += 1;
    }
}

/// A forward step of the clock longer than [`CLOCK_GAP_S`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClockGap {
    /// The line of the sample after the step.
    pub line: u64,
    /// The last kept `t_s` before it.
    pub from_s: f64,
    /// Its `t_s`.
    pub to_s: f64,
}

/// What is wrong with a stream's clock, each with its line.
#[derive(Debug, Clone, PartialEq)]
pub enum ClockIssue {
    /// Timestamps that are not finite, negative, or beyond [`MAX_SPAN_S`]: left out.
    OutOfSpan(Skipped),
    /// Timestamps before the last kept one: left out.
    Backward(Skipped),
    /// Timestamps equal to the last kept one (the clock stood still): left out.
    Repeated(Skipped),
    /// Forward steps longer than [`CLOCK_GAP_S`] (the first few, and how many).
    Gaps {
        /// The first five gaps.
        first: Vec<ClockGap>,
        /// How many in all.
        count: u64,
    },
}

impl fmt::Display for ClockIssue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = |n: u64| if n == 1 { "" } else { "s" };
        match self {
            ClockIssue::OutOfSpan(k) => write!(
                f,
                "{} sample{} with `t_s` outside 0 to {MAX_SPAN_S} s left out (from line {}, t_s = {:e}); \
                 t_s counts seconds from the start of the run",
                k.count,
                s(k.count),
                k.first_line,
                k.first_t_s
            ),
            ClockIssue::Backward(k) => write!(
                f,
                "{} sample{} with `t_s` going backwards left out (from line {}, t_s = {})",
                k.count,
                s(k.count),
                k.first_line,
                k.first_t_s
            ),
            ClockIssue::Repeated(k) => write!(
                f,
                "the clock stood still: {} sample{} repeating the timestamp before them left out (from line {}, t_s = {})",
                k.count,
                s(k.count),
                k.first_line,
                k.first_t_s
            ),
            ClockIssue::Gaps { first, count } => {
                let shown: Vec<String> = first
                    .iter()
                    .map(|g| format!("line {} ({:.3} s to {:.3} s)", g.line, g.from_s, g.to_s))
                    .collect();
                write!(
                    f,
                    "the clock jumps forward by more than {CLOCK_GAP_S} s {count} time{}: {}",
                    s(*count),
                    shown.join("; ")
                )?;
                if *count > first.len() as u64 {
                    write!(f, "; and {} more", *count - first.len() as u64)?;
                }
                Ok(())
            }
        }
    }
}

/// What a guard saw in one stream.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TimeAxisReport {
    /// The stream's file.
    pub file: PathBuf,
    /// Timestamps checked.
    pub checked: u64,
    /// What is wrong, in the order of [`ClockIssue`]'s variants (empty for a good clock).
    pub issues: Vec<ClockIssue>,
}

impl TimeAxisReport {
    /// Samples left out in all.
    pub fn skipped(&self) -> u64 {
        self.issues
            .iter()
            .map(|i| match i {
                ClockIssue::OutOfSpan(k) | ClockIssue::Backward(k) | ClockIssue::Repeated(k) => k.count,
                ClockIssue::Gaps { .. } => 0,
            })
            .sum()
    }
    /// Whether the clock had nothing wrong.
    pub fn is_clean(&self) -> bool {
        self.issues.is_empty()
    }
}

/// Checks a stream's timestamps as they are read (see the module docs).
#[derive(Debug, Clone)]
pub struct TimeAxisGuard {
    file: PathBuf,
    checked: u64,
    last: Option<f64>,
    out_of_span: Skipped,
    backward: Skipped,
    repeated: Skipped,
    gaps: Vec<ClockGap>,
    gap_count: u64,
}

impl TimeAxisGuard {
    /// A guard for the stream in `file` (named in the report).
    pub fn new(file: &Path) -> TimeAxisGuard {
        TimeAxisGuard {
            file: file.to_owned(),
            checked: 0,
            last: None,
            out_of_span: Skipped::default(),
            backward: Skipped::default(),
            repeated: Skipped::default(),
            gaps: Vec::new(),
            gap_count: 0,
        }
    }

    /// Check the sample at `line` stamped `t_s`: bin it or leave it out.
    pub fn check(&mut self, line: u64, t_s: f64) -> Verdict {
        self.checked += 1;
        if !(t_s.is_finite() && (0.0..=MAX_SPAN_S).contains(&t_s)) {
            self.out_of_span.add(line, t_s);
            return Verdict::Skip;
        }
        if let Some(last) = self.last {
            if t_s < last {
                self.backward.add(line, t_s);
                return Verdict::Skip;
            }
            if t_s == last {
                self.repeated.add(line, t_s);
                return Verdict::Skip;
            }
            if t_s - last > CLOCK_GAP_S {
                self.gap_count += 1;
                if self.gaps.len() < GAPS_KEPT {
                    self.gaps.push(ClockGap { line, from_s: last, to_s: t_s });
                }
            }
        }
        self.last = Some(t_s);
        Verdict::Keep
    }

    /// What the guard saw.
    pub fn finish(self) -> TimeAxisReport {
        let mut issues = Vec::new();
        for (k, make) in [
            (self.out_of_span, ClockIssue::OutOfSpan as fn(Skipped) -> ClockIssue),
            (self.backward, ClockIssue::Backward),
            (self.repeated, ClockIssue::Repeated),
        ] {
            if k.count > 0 {
                issues.push(make(k));
            }
        }
        if self.gap_count > 0 {
            issues.push(ClockIssue::Gaps { first: self.gaps, count: self.gap_count });
        }
        TimeAxisReport { file: self.file, checked: self.checked, issues }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(ts: &[f64]) -> (Vec<bool>, TimeAxisReport) {
        let mut g = TimeAxisGuard::new(Path::new("run/tunnel.csv"));
        let kept = ts.iter().enumerate().map(|(i, &t)| g.check(i as u64 + 2, t).keep()).collect();
        (kept, g.finish())
    }

    #[test]
    fn a_good_clock_is_kept_whole_and_clean() {
        let ts: Vec<f64> = (0..1000).map(|i| i as f64 * 0.1).collect();
        let (kept, rep) = run(&ts);
        assert!(kept.iter().all(|&k| k));
        assert!(rep.is_clean(), "{:?}", rep.issues);
        assert_eq!(rep.checked, 1000);
    }

    #[test]
    fn an_absurd_jump_is_left_out_with_its_line() {
        let mut ts: Vec<f64> = (0..100).map(|i| i as f64 * 0.1).collect();
        ts.push(1e8 + 9.9);
        let (kept, rep) = run(&ts);
        assert!(!kept[100], "the sample at 1e8 s would ask for a billion bins");
        assert!(kept[..100].iter().all(|&k| k));
        assert_eq!(rep.skipped(), 1);
        let text = rep.issues[0].to_string();
        assert!(text.contains("line 102") && text.contains("outside 0 to 43200"), "{text}");
        for bad in [f64::NAN, f64::INFINITY, -0.5] {
            let (kept, rep) = run(&[0.0, bad, 0.2]);
            assert_eq!(kept, [true, false, true], "{bad}");
            assert!(matches!(rep.issues[0], ClockIssue::OutOfSpan(k) if k.first_line == 3));
        }
    }

    #[test]
    fn a_stuck_clock_keeps_its_first_sample_only() {
        let mut ts: Vec<f64> = (0..50).map(|i| i as f64 * 0.1).collect();
        ts.extend(std::iter::repeat_n(5.0, 1000));
        ts.extend((51..60).map(|i| i as f64 * 0.1));
        let (kept, rep) = run(&ts);
        assert_eq!(kept.iter().filter(|&&k| k).count(), 50 + 1 + 9);
        assert_eq!(rep.issues.len(), 1);
        let ClockIssue::Repeated(k) = rep.issues[0] else { panic!("{:?}", rep.issues) };
        assert_eq!((k.count, k.first_line), (999, 53));
        assert!(rep.issues[0].to_string().contains("stood still"), "{}", rep.issues[0]);
    }

    #[test]
    fn an_all_zero_clock_keeps_one_sample() {
        let (kept, rep) = run(&[0.0; 500]);
        assert_eq!(kept.iter().filter(|&&k| k).count(), 1);
        assert!(matches!(rep.issues[..], [ClockIssue::Repeated(k)] if k.count == 499 && k.first_line == 3));
    }

    #[test]
    fn backward_steps_are_left_out() {
        let (kept, rep) = run(&[0.0, 0.1, 0.2, 0.15, 0.05, 0.3]);
        assert_eq!(kept, [true, true, true, false, false, true]);
        assert!(matches!(rep.issues[..], [ClockIssue::Backward(k)] if k.count == 2 && k.first_line == 5));
    }

    #[test]
    fn an_hour_long_gap_is_kept_and_said_with_its_line() {
        let mut ts: Vec<f64> = (0..10).map(|i| i as f64 * 0.1).collect();
        ts.extend((0..10).map(|i| 3600.9 + i as f64 * 0.1));
        let (kept, rep) = run(&ts);
        assert!(kept.iter().all(|&k| k));
        let [ClockIssue::Gaps { first, count }] = &rep.issues[..] else { panic!("{:?}", rep.issues) };
        assert_eq!((*count, first[0].line), (1, 12));
        let text = rep.issues[0].to_string();
        assert!(text.contains("line 12") && text.contains("3600.900"), "{text}");
    }

    #[test]
    fn many_gaps_keep_bounded_state() {
        let ts: Vec<f64> = (0..200).map(|i| i as f64 * 61.0).collect();
        let (kept, rep) = run(&ts);
        assert!(kept.iter().all(|&k| k));
        let [ClockIssue::Gaps { first, count }] = &rep.issues[..] else { panic!("{:?}", rep.issues) };
        assert_eq!((first.len(), *count), (GAPS_KEPT, 199));
        assert!(rep.issues[0].to_string().contains("and 194 more"));
    }
}
