//! The load-cell stream reader: `loadcell.csv` to [`LoadcellSample`]s in SI.
//!
//! The six F/T columns are found by name in either unit set (`fx_n` or
//! `fx_lbf`, `tx_nm` or `tx_lbfin`) and scaled to N and N·m once per value;
//! `status` and the raw gauge volts `g0_v..g5_v` are read where the file
//! has them. Every row is checked as [`super::stream::CsvStream`] checks
//! rows: a malformed one stops the read with its line and column.

use std::path::Path;

use super::ReadWarning;
use super::stream::{CsvStream, stream_accessors};
use crate::record::RecordError;
use crate::units;

/// One load-cell sample, SI, in the load-cell frame B.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadcellSample {
    /// Seconds since the run's first sample.
    pub t_s: f64,
    /// Device sample number.
    pub seq: u64,
    /// Fx, Fy, Fz in N and Tx, Ty, Tz in N·m.
    pub ft: [f64; 6],
    /// Device status word, where recorded.
    pub status: Option<u32>,
    /// Raw gauge volts g0..g5, where recorded (single precision, as on the wire).
    pub gauges_v: Option<[f64; 6]>,
}

/// Where a `loadcell.csv`'s fields are and how its units scale to SI: found
/// once from the header, shared by the exact reader and the fast path.
#[derive(Debug, Clone, Copy)]
pub(super) struct LoadcellColumns {
    /// Column of `t_s`.
    pub(super) t: usize,
    /// Column of `seq`.
    pub(super) seq: usize,
    /// Columns of Fx, Fy, Fz, Tx, Ty, Tz.
    pub(super) ft: [usize; 6],
    /// Factor to N or N·m of each of the six (1 for SI columns).
    pub(super) scale: [f64; 6],
    /// Column of `status`, where recorded.
    pub(super) status: Option<usize>,
    /// Columns of `g0_v`..`g5_v`, where recorded.
    pub(super) gauges: Option<[usize; 6]>,
}

/// Streams the samples of a `loadcell.csv`.
pub struct LoadcellReader {
    pub(super) s: CsvStream,
    pub(super) cols: LoadcellColumns,
}

impl LoadcellReader {
    /// A reader of the same columns over `bytes`, whole lines from the middle of the file.
    pub(super) fn chunk(&self, bytes: Vec<u8>) -> LoadcellReader {
        LoadcellReader { s: self.s.chunk(bytes), cols: self.cols }
    }

    /// Open a `loadcell.csv` and resolve its columns.
    pub fn open(path: &Path) -> Result<LoadcellReader, RecordError> {
        let s = CsvStream::open(path)?;
        let t = s.col_of(&["t_s"])?.0;
        let seq = s.col_of(&["seq"])?.0;
        let mut ft = [0; 6];
        let mut scale = [0.0; 6];
        for (i, axis) in ["fx", "fy", "fz"].iter().enumerate() {
            let (c, k) = s.col_of(&[&format!("{axis}_n"), &format!("{axis}_lbf")])?;
            ft[i] = c;
            scale[i] = if k == 0 { 1.0 } else { units::N_PER_LBF };
        }
        for (i, axis) in ["tx", "ty", "tz"].iter().enumerate() {
            let (c, k) = s.col_of(&[&format!("{axis}_nm"), &format!("{axis}_lbfin")])?;
            ft[3 + i] = c;
            scale[3 + i] = if k == 0 { 1.0 } else { units::NM_PER_LBFIN };
        }
        let status = s.col("status");
        let gauges = (0..6).map(|i| s.col(&format!("g{i}_v"))).collect::<Option<Vec<_>>>().map(|v| {
            let mut g = [0; 6];
            g.copy_from_slice(&v);
            g
        });
        Ok(LoadcellReader { s, cols: LoadcellColumns { t, seq, ft, scale, status, gauges } })
    }

    /// The next sample, or `None` at the end of the file.
    pub fn next_sample(&mut self) -> Result<Option<LoadcellSample>, RecordError> {
        if !self.s.advance()? {
            return Ok(None);
        }
        let t_s = self.s.check_time(self.cols.t)?;
        let seq = self.s.check_seq(self.cols.seq, t_s)?;
        let mut ft = [0.0; 6];
        for i in 0..6 {
            ft[i] = self.s.value(self.cols.ft[i])? * self.cols.scale[i];
        }
        let status = match self.cols.status {
            Some(c) if !self.s.field(c).is_empty() => {
                Some(u32::try_from(self.s.u64(c)?).map_err(|_| self.s.bad(c, "a 32-bit status word"))?)
            }
            _ => None,
        };
        let gauges_v = match self.cols.gauges {
            Some(cols) => {
                let mut g = [0.0; 6];
                for i in 0..6 {
                    // Gauge volts are single precision, as on the wire (docs/contracts.md §2.3).
                    g[i] = self.s.value(cols[i])? as f32 as f64;
                }
                Some(g)
            }
            None => None,
        };
        Ok(Some(LoadcellSample { t_s, seq, ft, status, gauges_v }))
    }

    /// Hand out non-finite loads (NaN, inf) instead of stopping at them, for
    /// a caller that rejects and counts non-physical samples (the
    /// reduction). `t_s` and `seq` are checked as always.
    pub fn lenient(mut self) -> LoadcellReader {
        self.s.lenient = true;
        self
    }
    stream_accessors!();

    /// Whether the file records raw gauge volts.
    pub fn has_gauges(&self) -> bool {
        self.cols.gauges.is_some()
    }
    /// Whether the file records device status words.
    pub fn has_status(&self) -> bool {
        self.cols.status.is_some()
    }
}

impl Iterator for LoadcellReader {
    type Item = Result<LoadcellSample, RecordError>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_sample().transpose()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::read::testfile::{HEAD, file};

    fn read_all(text: &str) -> Result<(Vec<LoadcellSample>, Vec<ReadWarning>), RecordError> {
        let (_d, p) = file(text);
        let mut r = LoadcellReader::open(&p)?;
        let mut v = Vec::new();
        while let Some(s) = r.next_sample()? {
            v.push(s);
        }
        Ok((v, r.warnings().to_vec()))
    }

    #[test]
    fn reads_lbf_as_newtons() {
        let (v, w) = read_all(&format!("{HEAD}0.0,0,1,2,3,1,0,0\n0.0001,1,1,2,3,0,0,2\n")).unwrap();
        assert_eq!(v.len(), 2);
        assert!(w.is_empty());
        assert!((v[0].ft[0] - 4.448_221_615_260_5).abs() < 1e-12);
        assert!((v[1].ft[5] - 2.0 * 0.112_984_829_027_616_7).abs() < 1e-12);
    }

    #[test]
    fn columns_by_name_any_order_si_units() {
        let (v, _) =
            read_all("seq,t_s,tz_nm,ty_nm,tx_nm,fz_n,fy_n,fx_n,status\n5,0.5,6,5,4,3,2,1,0\n").unwrap();
        assert_eq!(v[0].ft, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(v[0].seq, 5);
        assert_eq!(v[0].status, Some(0));
    }

    #[test]
    fn whitespace_around_fields_and_names_is_ignored() {
        let (v, _) = read_all(
            " seq , t_s ,tz_nm,ty_nm,tx_nm,fz_n,fy_n, fx_n ,status\n 5 ,\t0.5 , 6,5 ,4,3,2, 1 , 0 \n6,0.6,6,5,4,3,2,1,\n",
        )
        .unwrap();
        assert_eq!(v[0].ft, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!((v[0].seq, v[0].t_s, v[0].status), (5, 0.5, Some(0)));
        assert_eq!(v[1].status, None);
        let e = read_all(&format!("{HEAD}0.0,0,1,2, x ,1,0,0\n")).unwrap_err().to_string();
        assert!(e.contains("column `fz_lbf`: expected a finite number, found `x`"), "{e}");
    }

    #[test]
    fn partial_last_line_is_dropped_and_said() {
        let (v, w) =
            read_all(&format!("{HEAD}0.0,0,1,2,3,1,0,0\n0.0001,1,1,2,3,0,0,2\n0.0002,2,1,2.")).unwrap();
        assert_eq!(v.len(), 2);
        assert!(matches!(w[0], ReadWarning::PartialLastLine { bytes: 13, .. }), "{w:?}");
    }

    #[test]
    fn gaps_are_reported_not_shifted() {
        let (v, w) = read_all(&format!("{HEAD}0.0,0,1,2,3,1,0,0\n0.0004,4,1,2,3,0,0,2\n")).unwrap();
        assert_eq!(v[1].t_s, 0.0004);
        match &w[0] {
            ReadWarning::Gap { line, lost, after_seq, .. } => {
                assert_eq!((*line, *lost, *after_seq), (3, 3, 0));
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn malformed_input_names_file_line_and_column() {
        let cases = [
            (
                "t_s,seq,fx_lbf,fy_lbf,fz_lbf,tx_lbfin,ty_lbfin\n0,0,1,2,3,4,5\n",
                "missing column `tz_nm` or `tz_lbfin`",
            ),
            (
                &*format!("{HEAD}0.0,0,1,2,3,1,0,0\n0.1,1,1,x2,3,1,0,0\n"),
                "line 3, column `fy_lbf`: expected a finite number, found `x2`",
            ),
            (
                &*format!("{HEAD}0.0,0,1,2,NaN,1,0,0\n"),
                "line 2, column `fz_lbf`: expected a finite number, found `NaN`",
            ),
            (&*format!("{HEAD}0.0,0,1,2,,1,0,0\n"), "column `fz_lbf`: expected a finite number, found ``"),
            (&*format!("{HEAD}0.2,0,1,2,3,1,0,0\n0.1,1,1,2,3,1,0,0\n"), "line 3: `t_s` goes backwards"),
            (&*format!("{HEAD}0.1,3,1,2,3,1,0,0\n0.2,3,1,2,3,1,0,0\n"), "line 3: `seq` does not increase"),
            (&*format!("{HEAD}0.1,-3,1,2,3,1,0,0\n"), "column `seq`: expected a whole number"),
            (&*format!("{HEAD}0.1,3,1,2,3,1,0\n"), "line 2: 7 fields, expected 8"),
        ];
        for (text, want) in cases {
            let e = read_all(text).unwrap_err().to_string();
            assert!(e.contains("loadcell.csv") && e.contains(want), "got: {e}\nwanted: {want}");
        }
    }
}
