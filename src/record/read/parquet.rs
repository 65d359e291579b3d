//! Reading a Parquet archive of a campaign (docs/archive.md): its layout
//! (where each run's streams are), the run table and each run's streams,
//! with the checks and unit conversions of the CSV readers, so that a run
//! reduces to the same bins, bit for bit, from either. Writing an archive
//! is the export's (`crate::archive`); reading one is the record layer's,
//! like reading the CSV it was exported from.
//!
//! Only the columns the reduction needs are decoded. A file that is not
//! Parquet (truncated, overwritten, a footer that does not parse) is an
//! error naming the file and saying what to do; so is a column of the wrong
//! type, a null, a non-finite time or tunnel value (naming its row), `t_s`
//! going backwards or `seq` not increasing. A non-finite load is handed on,
//! as the reduction's lenient CSV reader hands it on, to be rejected and
//! counted by the sample limits. Rows are counted so that "line N" in a
//! message is the line the sample had in the CSV (row 1 = line 2).
//!
//! Load-cell batches go to the binning as columns ([`FtBatch`]), which
//! bins them without building one record per sample.

use std::fs::File;
use std::path::{Path, PathBuf};

use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, Int64Type};
use arrow_array::{Array, RecordBatch};
use arrow_schema::DataType;
use parquet::arrow::ProjectionMask;
use parquet::arrow::arrow_reader::{ParquetRecordBatchReader, ParquetRecordBatchReaderBuilder};

use super::positioned::PositionedFile;
use crate::record::{EventRow, ReadWarning, RecordError, RunId, RunMeta, TunnelSample};
use crate::units;

/// The run table of an archive.
pub const RUNS_PARQUET: &str = "runs.parquet";
/// The streams of an archive, each a folder of `run_id=<id>` partitions.
pub const STREAMS: [&str; 3] = ["loadcell", "tunnel", "events"];
/// The one file of each partition.
pub const PART: &str = "part-0.parquet";

/// Whether `dir` is an archive (it holds a `runs.parquet`).
pub fn is_archive(dir: &Path) -> bool {
    dir.join(RUNS_PARQUET).is_file()
}

/// The partition file of `stream` for run `run_id` in archive `root`.
pub fn part_path(root: &Path, stream: &str, run_id: &RunId) -> PathBuf {
    root.join(stream).join(format!("run_id={run_id}")).join(PART)
}

/// The runs of an archive as the reduction's run "folders" (`<archive>/<run_id>`),
/// sorted by run_id; `None` if `dir` is not an archive. An archive of no
/// runs is an error naming its run table.
pub fn run_dirs(dir: &Path) -> Result<Option<Vec<PathBuf>>, RecordError> {
    if !is_archive(dir) {
        return Ok(None);
    }
    let mut ids: Vec<RunId> = read_runs(dir)?.into_iter().map(|m| m.run_id).collect();
    ids.sort();
    if ids.is_empty() {
        return Err(archive_err(&dir.join(RUNS_PARQUET), "holds no runs"));
    }
    Ok(Some(ids.into_iter().map(|id| dir.join(id)).collect()))
}

/// Every file of an archive that results depend on, for provenance.
pub fn input_files(dir: &Path, run_ids: &[&RunId]) -> Vec<PathBuf> {
    let mut files = vec![dir.join(RUNS_PARQUET)];
    for id in run_ids {
        for s in STREAMS {
            let p = part_path(dir, s, id);
            if p.is_file() {
                files.push(p);
            }
        }
    }
    files
}

/// A run of an archive, named the way the reduction names run folders:
/// `<archive>/<run_id>` (a path that need not exist on disk).
#[derive(Debug, Clone, PartialEq)]
pub struct ArchiveRun {
    /// The archive folder.
    pub root: PathBuf,
    /// The run.
    pub run_id: RunId,
}

impl ArchiveRun {
    /// The archive run that `run_dir` names, if its parent folder is an
    /// archive, `run_dir` itself is not a run folder on disk and its name is
    /// a valid run id.
    pub fn of(run_dir: &Path) -> Option<ArchiveRun> {
        let root = run_dir.parent()?;
        if run_dir.join(crate::record::RUN_TOML).is_file() || !is_archive(root) {
            return None;
        }
        let run_id = run_dir.file_name()?.to_str()?.parse().ok()?;
        Some(ArchiveRun { root: root.to_owned(), run_id })
    }
    /// The partition file of `stream`.
    pub fn part(&self, stream: &str) -> PathBuf {
        part_path(&self.root, stream, &self.run_id)
    }
}

/// Rows per decoded batch.
const BATCH_ROWS: usize = 8_192;

fn archive_err(path: &Path, message: impl Into<String>) -> RecordError {
    RecordError::Archive { path: path.to_owned(), message: message.into() }
}

/// An open Parquet file, projected onto some of its columns.
struct ParquetStream {
    path: PathBuf,
    reader: ParquetRecordBatchReader,
    /// Rows handed out so far.
    rows: u64,
}

/// The top-level column names of a Parquet file and a builder over it.
fn builder(
    path: &Path,
) -> Result<(ParquetRecordBatchReaderBuilder<PositionedFile>, Vec<String>), RecordError> {
    let f = File::open(path).and_then(PositionedFile::new).map_err(|e| RecordError::io(path, e))?;
    let b = ParquetRecordBatchReaderBuilder::try_new(f).map_err(|e| {
        archive_err(
            path,
            format!(
                "not a readable Parquet file ({e}); it may be truncated or damaged: export the campaign again from its CSV runs"
            ),
        )
    })?;
    let names = b.schema().fields().iter().map(|f| f.name().to_ascii_lowercase()).collect();
    Ok((b, names))
}

impl ParquetStream {
    /// Open `path` and decode only `cols` (indices into its columns).
    fn open(
        path: &Path,
        b: ParquetRecordBatchReaderBuilder<PositionedFile>,
        cols: &[usize],
    ) -> Result<ParquetStream, RecordError> {
        let mask = ProjectionMask::roots(b.parquet_schema(), cols.iter().copied());
        let reader = b
            .with_projection(mask)
            .with_batch_size(BATCH_ROWS)
            .build()
            .map_err(|e| archive_err(path, format!("cannot read the Parquet file: {e}")))?;
        Ok(ParquetStream { path: path.to_owned(), reader, rows: 0 })
    }

    fn next_batch(&mut self) -> Result<Option<RecordBatch>, RecordError> {
        match self.reader.next() {
            None => Ok(None),
            Some(Ok(b)) => Ok(Some(b)),
            Some(Err(e)) => Err(archive_err(
                &self.path,
                format!(
                    "cannot decode the rows after row {} ({e}); the file may be damaged: export the campaign again from its CSV runs",
                    self.rows
                ),
            )),
        }
    }

    /// Column `name` of `batch` as float64 values, none null.
    fn f64s_any<'a>(&self, batch: &'a RecordBatch, name: &str) -> Result<&'a [f64], RecordError> {
        let a = column(&self.path, batch, name)?;
        let Some(p) = a.as_primitive_opt::<Float64Type>() else {
            return Err(wrong_type(&self.path, name, a.data_type(), "float64"));
        };
        self.no_nulls(p, name)?;
        Ok(p.values())
    }

    /// Column `name` of `batch` as float64 values, every one finite.
    fn f64s<'a>(&self, batch: &'a RecordBatch, name: &str) -> Result<&'a [f64], RecordError> {
        let v = self.f64s_any(batch, name)?;
        if !all_finite(v)
            && let Some(i) = v.iter().position(|x| !x.is_finite())
        {
            return Err(self.bad_row(i, name, "a finite number", &v[i].to_string()));
        }
        Ok(v)
    }

    /// Column `name` of `batch` as int64 values, every one >= 0.
    fn i64s<'a>(&self, batch: &'a RecordBatch, name: &str) -> Result<&'a [i64], RecordError> {
        let a = column(&self.path, batch, name)?;
        let Some(p) = a.as_primitive_opt::<Int64Type>() else {
            return Err(wrong_type(&self.path, name, a.data_type(), "int64"));
        };
        self.no_nulls(p, name)?;
        let v: &'a [i64] = p.values();
        if v.iter().fold(0, |acc, x| acc | x) < 0
            && let Some(i) = v.iter().position(|x| *x < 0)
        {
            return Err(self.bad_row(i, name, "a whole number >= 0", &v[i].to_string()));
        }
        Ok(v)
    }

    fn no_nulls(&self, a: &dyn Array, name: &str) -> Result<(), RecordError> {
        if a.null_count() > 0 {
            let i = (0..a.len()).find(|&i| a.is_null(i)).unwrap_or(0);
            return Err(self.bad_row(i, name, "a value", "null"));
        }
        Ok(())
    }

    /// The CSV line of row `i` of the current batch.
    fn line(&self, i: usize) -> u64 {
        self.rows + i as u64 + 2
    }

    fn bad_row(&self, i: usize, name: &str, expected: &str, found: &str) -> RecordError {
        RecordError::BadField {
            path: self.path.clone(),
            line: self.line(i),
            column: name.to_owned(),
            expected: expected.to_owned(),
            found: found.to_owned(),
        }
    }
}

/// Whether every value is finite, tested without a branch per value (so
/// the loop vectorises); the caller looks for the first bad one only when
/// there is one.
fn all_finite(v: &[f64]) -> bool {
    const EXP: u64 = 0x7ff0_0000_0000_0000;
    v.chunks(1024).all(|c| c.iter().fold(true, |ok, x| ok & (x.to_bits() & EXP != EXP)))
}

fn column<'a>(path: &Path, batch: &'a RecordBatch, name: &str) -> Result<&'a dyn Array, RecordError> {
    let schema = batch.schema();
    let i =
        schema.fields().iter().position(|f| f.name().eq_ignore_ascii_case(name)).ok_or_else(|| {
            RecordError::MissingColumn { path: path.to_owned(), expected: format!("`{name}`") }
        })?;
    Ok(batch.column(i).as_ref())
}

fn wrong_type(path: &Path, name: &str, found: &DataType, expected: &str) -> RecordError {
    archive_err(path, format!("column `{name}` is stored as {found}, expected {expected}"))
}

/// The first of `names` among `cols`: (index, which name).
fn col_of(path: &Path, cols: &[String], names: &[&str]) -> Result<(usize, usize), RecordError> {
    names.iter().enumerate().find_map(|(k, n)| cols.iter().position(|c| c == n).map(|i| (i, k))).ok_or_else(
        || RecordError::MissingColumn {
            path: path.to_owned(),
            expected: names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(" or "),
        },
    )
}

/// `t_s` never backwards, `seq` increasing, gaps recorded: the checks of a CSV stream.
struct Order {
    last_t: f64,
    last_seq: Option<i64>,
    warnings: Vec<ReadWarning>,
}

impl Order {
    fn new() -> Order {
        Order { last_t: f64::NEG_INFINITY, last_seq: None, warnings: Vec::new() }
    }
    /// Check a whole batch: one pass that only compares, for the common
    /// case of times in order and `seq` counting up by one; anything else
    /// goes row by row through [`Order::check`], which names the row or
    /// records the gap.
    fn check_batch(&mut self, s: &ParquetStream, t: &[f64], seq: Option<&[i64]>) -> Result<(), RecordError> {
        let (Some(&t0), Some(&t_end)) = (t.first(), t.last()) else {
            return Ok(());
        };
        let t_ok = t0 >= self.last_t && t.windows(2).fold(true, |ok, w| ok & (w[0] <= w[1]));
        let seq_ok = seq.is_none_or(|q| {
            let first_ok = match (self.last_seq, q.first()) {
                (Some(prev), Some(&q0)) => prev.checked_add(1) == Some(q0),
                _ => true,
            };
            first_ok && q.windows(2).fold(true, |ok, w| ok & (w[0].wrapping_add(1) == w[1]))
        });
        if t_ok && seq_ok {
            self.last_t = t_end;
            if let Some(q) = seq {
                self.last_seq = q.last().copied().or(self.last_seq);
            }
            return Ok(());
        }
        for i in 0..t.len() {
            self.check(s, i, t[i], seq.map(|q| q[i]))?;
        }
        Ok(())
    }

    fn check(&mut self, s: &ParquetStream, i: usize, t: f64, seq: Option<i64>) -> Result<(), RecordError> {
        if t < self.last_t {
            return Err(RecordError::BadRow {
                path: s.path.clone(),
                line: s.line(i),
                message: format!("`t_s` goes backwards: {t} after {}", self.last_t),
            });
        }
        self.last_t = t;
        if let Some(seq) = seq {
            if let Some(prev) = self.last_seq {
                if seq <= prev {
                    return Err(RecordError::BadRow {
                        path: s.path.clone(),
                        line: s.line(i),
                        message: format!("`seq` does not increase: {seq} after {prev}"),
                    });
                }
                if seq > prev + 1 {
                    self.warnings.push(ReadWarning::Gap {
                        path: s.path.clone(),
                        line: s.line(i),
                        t_s: t,
                        after_seq: prev as u64,
                        lost: (seq - prev - 1) as u64,
                    });
                }
            }
            self.last_seq = Some(seq);
        }
        Ok(())
    }
}

/// What a stream read gave besides its samples.
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct StreamSummary {
    /// Rows read.
    pub rows: u64,
    /// Gaps in `seq`, in file order.
    pub warnings: Vec<ReadWarning>,
}

/// One decoded batch of a load-cell stream, column by column, as stored.
///
/// Channel `c` of row `i` in SI is `ft[c][i] * scale[c]`: the same
/// multiplication as on the CSV path (×1 for a column already in N or
/// N·m, which changes no bit), left to the one pass that bins the batch
/// rather than a pass of its own. The loads may be non-finite: like a
/// lenient CSV reader, the archive hands them on for the sample limits to
/// reject and count.
pub(crate) struct FtBatch<'a> {
    /// CSV line of the batch's first row (row 1 of the file is line 2).
    pub first_line: u64,
    /// `t_s`, finite and never decreasing (checked).
    pub t_s: &'a [f64],
    /// Fx, Fy, Fz, Tx, Ty, Tz as stored (lbf, lbf·in, N or N·m), each as long as `t_s`.
    pub ft: [&'a [f64]; 6],
    /// To N and N·m, per channel.
    pub scale: [f64; 6],
}

impl FtBatch<'_> {
    /// Row `i` as one sample's six channels, in N and N·m.
    pub(crate) fn row(&self, i: usize) -> [f64; 6] {
        [0, 1, 2, 3, 4, 5].map(|c| self.ft[c][i] * self.scale[c])
    }
}

/// Read an archived load-cell stream, handing `sink` each decoded batch
/// (`t_s` and Fx..Tz as Parquet stores them, with their factors to SI),
/// in file order.
pub(crate) fn read_loadcell(
    path: &Path,
    sink: &mut dyn FnMut(&FtBatch<'_>),
) -> Result<StreamSummary, RecordError> {
    let (b, cols) = builder(path)?;
    let mut idx = vec![col_of(path, &cols, &["t_s"])?.0, col_of(path, &cols, &["seq"])?.0];
    let mut scale = [1.0; 6];
    for (i, (axis, si, other, k)) in [
        ("fx", "_n", "_lbf", units::N_PER_LBF),
        ("fy", "_n", "_lbf", units::N_PER_LBF),
        ("fz", "_n", "_lbf", units::N_PER_LBF),
        ("tx", "_nm", "_lbfin", units::NM_PER_LBFIN),
        ("ty", "_nm", "_lbfin", units::NM_PER_LBFIN),
        ("tz", "_nm", "_lbfin", units::NM_PER_LBFIN),
    ]
    .into_iter()
    .enumerate()
    {
        let (c, which) = col_of(path, &cols, &[&format!("{axis}{si}"), &format!("{axis}{other}")])?;
        idx.push(c);
        scale[i] = if which == 1 { k } else { 1.0 };
    }
    let names: Vec<String> = idx.iter().map(|&c| cols[c].clone()).collect();
    let mut s = ParquetStream::open(path, b, &idx)?;
    let mut order = Order::new();
    while let Some(batch) = s.next_batch()? {
        let t = s.f64s(&batch, &names[0])?;
        let seq = s.i64s(&batch, &names[1])?;
        order.check_batch(&s, t, Some(seq))?;
        let mut ft: [&[f64]; 6] = [&[]; 6];
        for (c, name) in ft.iter_mut().zip(&names[2..]) {
            *c = s.f64s_any(&batch, name)?;
        }
        sink(&FtBatch { first_line: s.line(0), t_s: t, ft, scale });
        s.rows += batch.num_rows() as u64;
    }
    Ok(StreamSummary { rows: s.rows, warnings: order.warnings })
}

/// Read an archived tunnel stream, handing `sink` each sample in SI.
pub(crate) fn read_tunnel(
    path: &Path,
    sink: &mut dyn FnMut(&TunnelSample),
) -> Result<StreamSummary, RecordError> {
    let (b, cols) = builder(path)?;
    let t_c = col_of(path, &cols, &["t_s"])?.0;
    let seq_c = cols.iter().position(|c| c == "seq");
    let (q_c, qk) = col_of(path, &cols, &["q_pa", "q_psf"])?;
    let (temp_c, tk) = col_of(path, &cols, &["t_c", "t_f"])?;
    let rho_c = col_of(path, &cols, &["rho_kgm3"])?.0;
    let v_c = cols.iter().position(|c| c == "v_ms");
    let q_scale = if qk == 0 { 1.0 } else { units::PA_PER_PSF };
    let idx: Vec<usize> =
        [Some(t_c), seq_c, Some(q_c), Some(temp_c), Some(rho_c), v_c].into_iter().flatten().collect();
    let mut s = ParquetStream::open(path, b, &idx)?;
    let mut order = Order::new();
    while let Some(batch) = s.next_batch()? {
        let t = s.f64s(&batch, &cols[t_c])?;
        let seq = seq_c.map(|c| s.i64s(&batch, &cols[c])).transpose()?;
        let q = s.f64s(&batch, &cols[q_c])?;
        let temp = s.f64s(&batch, &cols[temp_c])?;
        let rho = s.f64s(&batch, &cols[rho_c])?;
        let v = v_c.map(|c| s.f64s(&batch, &cols[c])).transpose()?;
        order.check_batch(&s, t, seq)?;
        for i in 0..batch.num_rows() {
            let q_pa = q[i] * q_scale;
            let t_k = if tk == 1 { units::degf_to_k(temp[i]) } else { units::degc_to_k(temp[i]) };
            if t_k <= 0.0 {
                return Err(s.bad_row(
                    i,
                    &cols[temp_c],
                    "a temperature above absolute zero",
                    &temp[i].to_string(),
                ));
            }
            let rho_kgm3 = rho[i];
            if rho_kgm3 <= 0.0 {
                return Err(s.bad_row(i, &cols[rho_c], "a positive density", &rho_kgm3.to_string()));
            }
            let v_ms = match v {
                Some(v) => v[i],
                None => crate::air::speed_from_q(q_pa, rho_kgm3),
            };
            sink(&TunnelSample { t_s: t[i], seq: seq.map(|v| v[i] as u64), q_pa, t_k, rho_kgm3, v_ms });
        }
        s.rows += batch.num_rows() as u64;
    }
    Ok(StreamSummary { rows: s.rows, warnings: order.warnings })
}

/// Read a string column of one batch (kind, detail, run_toml): nulls read as "".
fn strings(path: &Path, batch: &RecordBatch, name: &str) -> Result<Vec<String>, RecordError> {
    let a = column(path, batch, name)?;
    let Some(s) = a.as_string_opt::<i32>() else {
        return Err(wrong_type(path, name, a.data_type(), "utf8"));
    };
    Ok((0..s.len()).map(|i| if s.is_null(i) { String::new() } else { s.value(i).to_owned() }).collect())
}

/// Read an archived event log; a run without one has no events.
pub(crate) fn read_events(path: &Path) -> Result<Vec<EventRow>, RecordError> {
    if !path.exists() {
        return Ok(Vec::new());
    }
    let (b, cols) = builder(path)?;
    let t_c = col_of(path, &cols, &["t_s"])?.0;
    let kind_c = col_of(path, &cols, &["kind"])?.0;
    let detail_c = cols.iter().position(|c| c == "detail");
    let idx: Vec<usize> = [Some(t_c), Some(kind_c), detail_c].into_iter().flatten().collect();
    let mut s = ParquetStream::open(path, b, &idx)?;
    let mut out = Vec::new();
    while let Some(batch) = s.next_batch()? {
        let t = s.f64s(&batch, &cols[t_c])?;
        let kind = strings(path, &batch, &cols[kind_c])?;
        let detail = detail_c.map(|c| strings(path, &batch, &cols[c])).transpose()?;
        for i in 0..batch.num_rows() {
            if kind[i].is_empty() {
                return Err(s.bad_row(i, &cols[kind_c], "an event kind", ""));
            }
            out.push(EventRow {
                t_s: t[i],
                kind: crate::record::EventKind::from(kind[i].as_str()),
                detail: detail.as_ref().map_or_else(String::new, |d| d[i].clone()),
            });
        }
        s.rows += batch.num_rows() as u64;
    }
    Ok(out)
}

/// Every run of an archive, from `runs.parquet` (its `run_toml` column).
pub(crate) fn read_runs(root: &Path) -> Result<Vec<RunMeta>, RecordError> {
    let path = root.join(RUNS_PARQUET);
    let (b, cols) = builder(&path)?;
    let c = col_of(&path, &cols, &["run_toml"])?.0;
    let mut s = ParquetStream::open(&path, b, &[c])?;
    let mut out = Vec::new();
    while let Some(batch) = s.next_batch()? {
        for (i, text) in strings(&path, &batch, "run_toml")?.into_iter().enumerate() {
            let table = text.parse::<toml::Table>().map_err(|e| {
                archive_err(
                    &path,
                    format!("row {}: column `run_toml` is not valid TOML: {e}", s.rows + i as u64 + 1),
                )
            })?;
            out.push(RunMeta::from_table(&table, &path)?);
        }
        s.rows += batch.num_rows() as u64;
    }
    Ok(out)
}

/// The `run.toml` of one archived run.
pub(crate) fn read_meta(run: &ArchiveRun) -> Result<RunMeta, RecordError> {
    let path = run.root.join(RUNS_PARQUET);
    read_runs(&run.root)?
        .into_iter()
        .find(|m| m.run_id == run.run_id)
        .ok_or_else(|| archive_err(&path, format!("has no run `{}`", run.run_id)))
}
