//! The event log reader: `events.csv` to [`EventRow`]s.
//!
//! The log is small (a few rows a minute), so it is read whole. A run
//! without an `events.csv` has no events; a kind this build does not know
//! is kept as [`crate::record::EventKind::Other`], an empty kind refused.

use std::path::Path;

use super::ReadWarning;
use super::stream::CsvStream;
use crate::record::RecordError;

/// One row of `events.csv`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EventRow {
    /// Seconds since the run's first sample.
    pub t_s: f64,
    /// What happened.
    pub kind: crate::record::EventKind,
    /// Free text.
    pub detail: String,
}

/// Read a run's `events.csv`; a run without one has no events.
pub fn read_events(path: &Path) -> Result<(Vec<EventRow>, Vec<ReadWarning>), RecordError> {
    if !path.exists() {
        return Ok((Vec::new(), Vec::new()));
    }
    let mut s = CsvStream::open(path)?;
    let t = s.col_of(&["t_s"])?.0;
    let kind = s.col_of(&["kind"])?.0;
    let detail = s.col("detail");
    let mut out = Vec::new();
    while s.advance()? {
        let t_s = s.f64(t)?;
        let k = String::from_utf8_lossy(s.field(kind)).into_owned();
        if k.is_empty() {
            return Err(s.bad(kind, "an event kind"));
        }
        let d = detail.map(|c| String::from_utf8_lossy(s.field(c)).into_owned()).unwrap_or_default();
        out.push(EventRow { t_s, kind: crate::record::EventKind::from(k.as_str()), detail: d });
    }
    Ok((out, s.warnings))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_with_quoted_detail() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("events.csv");
        std::fs::write(&p, "t_s,kind,detail\n0,start,\n12.5,gap,\"loadcell: 3 samples, seq 10..13\"\n")
            .unwrap();
        let (ev, _) = read_events(&p).unwrap();
        assert_eq!(ev.len(), 2);
        assert_eq!(ev[1].detail, "loadcell: 3 samples, seq 10..13");
        assert!(read_events(&dir.path().join("none.csv")).unwrap().0.is_empty());
    }
}
