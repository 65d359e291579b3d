//! The time base of an import: `t_s` of every sample, and the run's start.
//!
//! A sample's X is its X column, or `X0 + i·Delta_X`. Segments are joined
//! in order: one whose X carries on is taken as it is, one whose X restarts
//! is placed by its header `Date`/`Time` against the first segment's. `t_s`
//! counts from the first sample. The first sample also gives the run's
//! start (an absolute X, else the channel's or file's `Date`/`Time` in the
//! lab's local time), handed to the import core, which shifts `t_s` onto an
//! existing run's clock ([`RunImport::align`]).

use std::time::{Duration, SystemTime};

use super::{Cx, ImportError};
use crate::import::RunImport;
use crate::import::lvm::{FileHeader, Row, SegmentHeader};

/// A LabVIEW `Date` (`YYYY/MM/DD`) and `Time` (`HH:MM:SS.fraction`, either
/// decimal mark) as a time, reading the wall clock as UTC. Dates before 1970
/// (LabVIEW writes 1903/12/31 for "none") give `None`.
pub(crate) fn lv_datetime(date: &str, time: &str) -> Option<SystemTime> {
    let d: Vec<u32> = date.trim().split(['/', '-']).map(|p| p.parse().ok()).collect::<Option<_>>()?;
    let [y, mo, da] = d.as_slice() else { return None };
    let time = time.trim().replace(',', ".");
    let (hms, frac) = time.split_once('.').unwrap_or((&time, ""));
    let t: Vec<u32> = hms.split(':').map(|p| p.parse().ok()).collect::<Option<_>>()?;
    let [h, mi, s] = t.as_slice() else { return None };
    if !frac.chars().all(|c| c.is_ascii_digit()) {
        return None;
    }
    let frac: String = frac.chars().take(9).collect();
    let text = format!(
        "{y:04}-{mo:02}-{da:02}T{h:02}:{mi:02}:{s:02}{}{frac}Z",
        if frac.is_empty() { "" } else { "." }
    );
    humantime::parse_rfc3339_weak(&text).ok()
}

/// Seconds from the LabVIEW epoch (1904-01-01 UTC) to the Unix epoch.
const LV_EPOCH_TO_UNIX_S: f64 = 2_082_844_800.0;

fn add_s(t: SystemTime, s: f64) -> Option<SystemTime> {
    if s >= 0.0 {
        t.checked_add(Duration::try_from_secs_f64(s).ok()?)
    } else {
        t.checked_sub(Duration::try_from_secs_f64(-s).ok()?)
    }
}

fn diff_s(a: SystemTime, b: SystemTime) -> f64 {
    match a.duration_since(b) {
        Ok(d) => d.as_secs_f64(),
        Err(e) => -e.duration().as_secs_f64(),
    }
}

/// The header `Date`/`Time` of channel `ch`, if both are given and valid.
fn header_start(seg: &SegmentHeader, ch: usize) -> Option<SystemTime> {
    let c = &seg.channels[ch];
    match (&c.date, &c.time) {
        (Some(d), Some(t)) => lv_datetime(d, t),
        _ => None,
    }
}

/// The absolute time of the first sample of channel `ch`, whose X is `x`.
fn start_time(file: &FileHeader, seg: &SegmentHeader, ch: usize, x: f64, utc_h: f64) -> Option<SystemTime> {
    if file.time_pref.as_deref() == Some("Absolute") && x > 1e8 {
        // X is a LabVIEW timestamp: seconds since 1904, UTC.
        return add_s(SystemTime::UNIX_EPOCH, x - LV_EPOCH_TO_UNIX_S);
    }
    let base = header_start(seg, ch).or_else(|| lv_datetime(file.date.as_deref()?, file.time.as_deref()?))?;
    add_s(base, x - utc_h * 3600.0)
}

/// The clock of one segment: the channel that gives the time and how its X is placed.
pub(super) struct SegmentClock<'a> {
    seg: &'a SegmentHeader,
    /// The segment's number in the file.
    this: usize,
    /// The channel whose X is the time.
    ch: usize,
    /// The header's `Date`/`Time` of that channel.
    start_hdr: Option<SystemTime>,
    /// Added to X, decided at the segment's first row.
    offset: Option<f64>,
}

impl<'a> SegmentClock<'a> {
    /// The clock of segment `seg` (number `this`), timed by channel `ch`.
    pub(super) fn new(seg: &'a SegmentHeader, this: usize, ch: usize) -> Self {
        SegmentClock { seg, this, ch, start_hdr: header_start(seg, ch), offset: None }
    }
}

/// The time base of the whole import.
pub(super) struct TimeBase {
    file: FileHeader,
    /// X of the first sample (after placing).
    t0_abs: Option<f64>,
    /// The last sample's placed X.
    last_abs: f64,
    /// The first segment's header `Date`/`Time`.
    first_seg_start: Option<SystemTime>,
    /// The absolute time of the first sample, if the file gives one.
    started: Option<SystemTime>,
    /// Shift onto the run's clock, s.
    offset_s: f64,
}

impl TimeBase {
    /// The time base of a file with header `file`.
    pub(super) fn new(file: FileHeader) -> TimeBase {
        TimeBase {
            file,
            t0_abs: None,
            last_abs: f64::NEG_INFINITY,
            first_seg_start: None,
            started: None,
            offset_s: 0.0,
        }
    }

    /// `t_s` of `row` of the segment `sc` times.
    pub(super) fn t_s(
        &mut self,
        cx: &Cx,
        run: &mut RunImport,
        sc: &mut SegmentClock,
        row: &Row,
    ) -> Result<f64, ImportError> {
        let name = &sc.seg.channels[sc.ch].name;
        let Some(x) = sc.seg.x_of(sc.ch, row) else {
            return Err(cx.at(
                row.line,
                format!(
                    "no time for channel `{name}`: the row has no X value and the segment header no X0/Delta_X"
                ),
            ));
        };
        let off = match sc.offset {
            Some(o) => o,
            None => *sc.offset.insert(self.place(cx, sc, x, row.line)?),
        };
        let abs = x + off;
        if abs < self.last_abs {
            let last = self.last_abs;
            return Err(
                cx.at(row.line, format!("time goes backwards: X = {abs} after {last} (channel `{name}`)"))
            );
        }
        self.last_abs = abs;
        if self.t0_abs.is_none() {
            self.t0_abs = Some(abs);
            self.first_seg_start = sc.start_hdr;
            self.started = start_time(&self.file, sc.seg, sc.ch, x, cx.opts.utc_offset_h);
            run.align(self.started)?;
            self.offset_s = run.offset_s();
        }
        Ok(abs - self.t0_abs.unwrap_or(abs) + self.offset_s)
    }

    /// The offset of a segment whose first X is `x`: 0 if it carries on,
    /// else the difference of its header start and the first segment's.
    fn place(&self, cx: &Cx, sc: &SegmentClock, x: f64, line: u64) -> Result<f64, ImportError> {
        if x > self.last_abs || self.t0_abs.is_none() {
            return Ok(0.0);
        }
        match (sc.start_hdr, self.first_seg_start) {
            (Some(s), Some(f)) if diff_s(s, f) + x > self.last_abs => Ok(diff_s(s, f)),
            _ => {
                let (this, last) = (sc.this, self.last_abs);
                Err(cx.at(
                    line,
                    format!(
                        "segment {this}: its X restarts at {x} (the previous segment reached {last}) and its Date/Time does not place it later; import it on its own with --segment {this}"
                    ),
                ))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labview_dates_and_times() {
        let t = lv_datetime("2013/02/19", "09:51:39,1970510124996275989").unwrap();
        assert_eq!(humantime::format_rfc3339_nanos(t).to_string(), "2013-02-19T09:51:39.197051012Z");
        let t = lv_datetime("2016/08/11", "15:37:48").unwrap();
        assert_eq!(humantime::format_rfc3339(t).to_string(), "2016-08-11T15:37:48Z");
        assert!(lv_datetime("1903/12/31", "19:00:00").is_none(), "LabVIEW's 'no time'");
        assert!(lv_datetime("2016/13/11", "15:37:48").is_none());
        assert!(lv_datetime("yesterday", "15:37:48").is_none());
        assert!(lv_datetime("2016/08/11", "15:37:48.5x").is_none());
    }
}
