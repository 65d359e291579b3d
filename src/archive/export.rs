//! `wtdaq export parquet`: CSV runs to the Parquet archive layout.
//!
//! Each CSV is read once, as text, with the same checks as the run readers
//! (every field a finite number where a number belongs, `t_s` never going
//! backwards, `seq` increasing, a partial last line left out and said), and
//! written in batches: memory stays at a few row groups whatever the run's
//! length. Every file is written as `*.partial` and renamed when complete,
//! so a killed export never leaves a truncated file under a final name; the
//! whole archive is written in a hidden staging folder beside `--out` and
//! renamed to it at the end, so a failed export leaves nothing under `--out`
//! and a retry is not refused. An existing archive is never overwritten.
//! Besides the streams, the archive carries the files `run.toml` names
//! (`calibration`, `schedule`, the TDMS properties of an import) and `campaign.toml` with the files it names.

use std::fs::File;
use std::io::Read;
use std::path::{Component, Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use arrow_array::builder::StringBuilder;
use arrow_array::{ArrayRef, Float64Array, Int64Array, RecordBatch, StringArray};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use csv::ByteRecord;
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, Encoding, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::schema::types::ColumnPath;
use rayon::prelude::*;

use super::error::ExportError;
use super::{FORMAT, FORMAT_KEY, RUNS_PARQUET, part_path};
use crate::record::{self, RecordError, RunMeta};

/// The result of an export step.
type AResult<T> = Result<T, ExportError>;

/// Rows per batch handed to the writer.
const BATCH_ROWS: usize = 65_536;
/// Rows per row group (about 16 MB of load-cell values before compression).
const ROW_GROUP_ROWS: usize = 262_144;

/// Largest dictionary of a column chunk, bytes (8192 distinct float64s):
/// a column with more distinct values than that is not quantised, and
/// the rest of its chunk is byte-stream-split instead.
const DICTIONARY_PAGE_BYTES: usize = 64 << 10;

/// How to export.
#[derive(Debug, Clone)]
pub struct ExportOptions {
    /// Where to tell the export's progress (bytes read).
    pub progress: crate::progress::Progress,
    /// zstd level (1 fastest … 22 smallest); 3 is zstd's own default.
    pub zstd_level: i32,
}

impl Default for ExportOptions {
    fn default() -> Self {
        ExportOptions { progress: crate::progress::Progress::none(), zstd_level: 3 }
    }
}

/// What an export wrote.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ExportSummary {
    /// Runs exported.
    pub runs: usize,
    /// Rows written, all streams.
    pub rows: u64,
    /// Bytes of CSV read.
    pub csv_bytes: u64,
    /// Bytes of Parquet written.
    pub parquet_bytes: u64,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// Things worth saying (partial last lines), each naming its file.
    pub warnings: Vec<ExportWarning>,
}

/// Which thing about an export an [`ExportWarning`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExportWarningKind {
    /// A CSV ends in a partial line; it is exported up to its last whole line.
    PartialLastLine,
    /// A file a run names is in neither the run nor the campaign folder; the archive lacks it.
    FileNotCarried,
}

/// Something worth saying about an export: its kind, and the sentence
/// (naming the file) as [`Display`](std::fmt::Display).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ExportWarning {
    /// What it is about.
    pub kind: ExportWarningKind,
    /// The sentence.
    pub message: String,
}

impl std::fmt::Display for ExportWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl crate::warning::Warn for ExportWarning {
    fn kind(&self) -> &'static str {
        match self.kind {
            ExportWarningKind::PartialLastLine => "partial-last-line",
            ExportWarningKind::FileNotCarried => "file-not-carried",
        }
    }
}

/// Which CSV of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Stream {
    Loadcell,
    Tunnel,
    Events,
}

impl Stream {
    fn dir(self) -> &'static str {
        match self {
            Stream::Loadcell => "loadcell",
            Stream::Tunnel => "tunnel",
            Stream::Events => "events",
        }
    }
    fn csv(self) -> &'static str {
        match self {
            Stream::Loadcell => record::LOADCELL_CSV,
            Stream::Tunnel => record::TUNNEL_CSV,
            Stream::Events => record::EVENTS_CSV,
        }
    }
}

/// The Parquet type a CSV column is stored as.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    /// float64, never null: `t_s` and every measurement.
    F64,
    /// int64, never null: `seq`.
    Seq,
    /// int64, null where the field is empty: `status`.
    Status,
    /// utf8: event kind and detail.
    Text,
}

fn kind_of(stream: Stream, name: &str) -> Kind {
    match (stream, name) {
        (_, "t_s") => Kind::F64,
        (Stream::Events, _) => Kind::Text,
        (_, "seq") => Kind::Seq,
        (_, "status") => Kind::Status,
        _ => Kind::F64,
    }
}

enum Column {
    F64(Vec<f64>),
    I64(Vec<i64>),
    OptI64(Vec<Option<i64>>),
    Text(StringBuilder),
}

impl Column {
    fn new(kind: Kind) -> Column {
        match kind {
            Kind::F64 => Column::F64(Vec::with_capacity(BATCH_ROWS)),
            Kind::Seq => Column::I64(Vec::with_capacity(BATCH_ROWS)),
            Kind::Status => Column::OptI64(Vec::with_capacity(BATCH_ROWS)),
            Kind::Text => Column::Text(StringBuilder::new()),
        }
    }
    fn take(&mut self) -> ArrayRef {
        match self {
            Column::F64(v) => Arc::new(Float64Array::from(std::mem::take(v))),
            Column::I64(v) => Arc::new(Int64Array::from(std::mem::take(v))),
            Column::OptI64(v) => Arc::new(Int64Array::from(std::mem::take(v))),
            Column::Text(b) => Arc::new(b.finish()),
        }
    }
}

/// Writer settings: zstd; integers delta-encoded; `t_s` byte-stream-split
/// (every value differs); measurements dictionary-encoded, falling back
/// to byte-stream-split within a column chunk whose dictionary outgrows
/// [`DICTIONARY_PAGE_BYTES`] (an analog reading such as q, which rarely
/// repeats).
///
/// A measurement is quantised by the instrument (a load cell by its
/// counts, 1/40 N on the Gamma's Fx), so a row group of 262 144 samples
/// holds a few hundred distinct values per channel: indices of a few bits
/// each, where byte-stream-split keeps eight bytes per value for zstd to
/// squeeze and to expand again on every read. On the bench campaign this
/// made the archive 3x smaller and its reduction 2x cheaper
/// (docs/performance.md).
fn properties(schema: &Schema, level: i32, source: &str) -> AResult<WriterProperties> {
    let mut b = WriterProperties::builder()
        .set_compression(Compression::ZSTD(zstd(level)?))
        .set_max_row_group_row_count(Some(ROW_GROUP_ROWS))
        .set_dictionary_page_size_limit(DICTIONARY_PAGE_BYTES)
        .set_key_value_metadata(Some(vec![
            KeyValue::new(FORMAT_KEY.to_owned(), FORMAT.to_owned()),
            KeyValue::new("wtdaq.source".to_owned(), source.to_owned()),
        ]));
    for f in schema.fields() {
        let path = ColumnPath::from(f.name().as_str());
        match f.data_type() {
            DataType::Float64 => {
                b = b
                    .set_column_dictionary_enabled(path.clone(), f.name() != "t_s")
                    .set_column_encoding(path, Encoding::BYTE_STREAM_SPLIT);
            }
            DataType::Int64 => {
                b = b
                    .set_column_dictionary_enabled(path.clone(), false)
                    .set_column_encoding(path, Encoding::DELTA_BINARY_PACKED);
            }
            _ => {}
        }
    }
    Ok(b.build())
}

/// The zstd level `level`, checked.
fn zstd(level: i32) -> AResult<ZstdLevel> {
    ZstdLevel::try_new(level).map_err(|source| ExportError::ZstdLevel { level, source })
}

/// The error of an I/O `step` on `path`.
fn io(path: &Path, step: &'static str) -> impl FnOnce(std::io::Error) -> ExportError {
    let path = path.to_owned();
    move |source| ExportError::Io { path, step, source }
}

/// The error of a Parquet `step` on `path`.
fn pq(path: &Path, step: &'static str) -> impl FnOnce(parquet::errors::ParquetError) -> ExportError {
    let path = path.to_owned();
    move |source| ExportError::Parquet { path, step, source }
}

/// Copy `from` to `to`, making `to`'s folder.
fn copy_into(from: &Path, to: &Path) -> AResult<()> {
    if let Some(d) = to.parent() {
        std::fs::create_dir_all(d).map_err(io(d, "create the folder"))?;
    }
    std::fs::copy(from, to).map_err(|source| ExportError::Copy {
        from: from.to_owned(),
        to: to.to_owned(),
        source,
    })?;
    Ok(())
}

/// A file being written under `<name>.partial`, renamed on [`Partial::commit`]
/// and removed if dropped before (an export that failed half-way).
struct Partial {
    tmp: PathBuf,
    dest: PathBuf,
    done: bool,
}

impl Drop for Partial {
    fn drop(&mut self) {
        if !self.done {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

impl Partial {
    fn create(dest: &Path) -> AResult<(Partial, File)> {
        if dest.exists() {
            return Err(ExportError::Exists { path: dest.to_owned() });
        }
        if let Some(d) = dest.parent() {
            std::fs::create_dir_all(d).map_err(io(d, "create the folder"))?;
        }
        let mut tmp = dest.as_os_str().to_owned();
        tmp.push(".partial");
        let tmp = PathBuf::from(tmp);
        let f = File::options().write(true).create_new(true).open(&tmp).map_err(io(&tmp, "create"))?;
        Ok((Partial { tmp, dest: dest.to_owned(), done: false }, f))
    }
    fn commit(mut self) -> AResult<u64> {
        std::fs::rename(&self.tmp, &self.dest).map_err(|source| ExportError::Rename {
            from: self.tmp.clone(),
            to: self.dest.clone(),
            source,
        })?;
        self.done = true;
        Ok(std::fs::metadata(&self.dest).map_or(0, |m| m.len()))
    }
}

/// What exporting one CSV gave.
struct StreamOut {
    rows: u64,
    csv_bytes: u64,
    parquet_bytes: u64,
    file: PathBuf,
    warning: Option<ExportWarning>,
}

fn bad_field(path: &Path, line: u64, column: &str, expected: &str, found: &[u8]) -> RecordError {
    RecordError::BadField {
        path: path.to_owned(),
        line,
        column: column.to_owned(),
        expected: expected.to_owned(),
        found: String::from_utf8_lossy(found).into_owned(),
    }
}

/// A CSV stream opened for export: a reader up to its last whole line, its
/// header (trimmed, lower-cased, every name present once), its length and
/// what to say about a partial last line.
struct CsvIn {
    rdr: csv::Reader<Box<dyn Read + Send>>,
    headers: Vec<String>,
    len: u64,
    warning: Option<ExportWarning>,
}

impl CsvIn {
    fn open(csv_path: &Path, stream: Stream) -> AResult<CsvIn> {
        // The readers resolve the columns the reduction needs: a file they
        // would refuse is refused here, with their message.
        match stream {
            Stream::Loadcell => {
                record::LoadcellReader::open(csv_path)?;
            }
            Stream::Tunnel => {
                record::TunnelReader::open(csv_path)?;
            }
            Stream::Events => {}
        }
        let mut file = File::open(csv_path).map_err(|e| RecordError::io(csv_path, e))?;
        let len = file.metadata().map_err(|e| RecordError::io(csv_path, e))?.len();
        let whole = record::read::whole_lines_len(&mut file).map_err(|e| RecordError::io(csv_path, e))?;
        let warning = (whole < len).then(|| ExportWarning {
            kind: ExportWarningKind::PartialLastLine,
            message: format!(
                "{}: ends in a partial line ({} bytes, the writer was stopped mid-line); exported up to the last whole line",
                csv_path.display(),
                len - whole
            ),
        });
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(true)
            .buffer_capacity(1 << 17)
            .from_reader(Box::new(file.take(whole)) as Box<dyn Read + Send>);
        let headers: Vec<String> = rdr
            .headers()
            .map_err(|source| ExportError::Header { path: csv_path.to_owned(), source })?
            .iter()
            .map(|h| h.trim().to_ascii_lowercase())
            .collect();
        for (i, h) in headers.iter().enumerate() {
            if h.is_empty() {
                return Err(ExportError::UnnamedColumn { path: csv_path.to_owned(), column: i + 1 });
            }
            if headers[..i].contains(h) {
                return Err(ExportError::DuplicateColumn { path: csv_path.to_owned(), name: h.clone() });
            }
        }
        Ok(CsvIn { rdr, headers, len, warning })
    }
}

/// The Parquet schema of a stream's columns.
fn schema_of(headers: &[String], kinds: &[Kind]) -> SchemaRef {
    Arc::new(Schema::new(
        headers
            .iter()
            .zip(kinds)
            .map(|(h, k)| match k {
                Kind::F64 => Field::new(h, DataType::Float64, false),
                Kind::Seq => Field::new(h, DataType::Int64, false),
                Kind::Status => Field::new(h, DataType::Int64, true),
                Kind::Text => Field::new(h, DataType::Utf8, true),
            })
            .collect::<Vec<_>>(),
    ))
}

/// The columns of the batch being built, and the checks a stream reader
/// makes across rows: every field what its column holds, `t_s` never going
/// backwards and `seq` increasing (not in the event log).
struct Rows<'a> {
    path: &'a Path,
    stream: Stream,
    headers: &'a [String],
    cols: Vec<Column>,
    t_col: Option<usize>,
    seq_col: Option<usize>,
    last_t: f64,
    last_seq: Option<i64>,
}

impl<'a> Rows<'a> {
    fn new(path: &'a Path, stream: Stream, headers: &'a [String], kinds: &[Kind]) -> Rows<'a> {
        Rows {
            path,
            stream,
            headers,
            cols: kinds.iter().map(|k| Column::new(*k)).collect(),
            t_col: headers.iter().position(|h| h == "t_s"),
            seq_col: headers.iter().position(|h| h == "seq" && stream != Stream::Events),
            last_t: f64::NEG_INFINITY,
            last_seq: None,
        }
    }

    fn bad_row(&self, line: u64, message: String) -> RecordError {
        RecordError::BadRow { path: self.path.to_owned(), line, message }
    }

    /// Add row `rec`, line `line` of the file, to the batch.
    fn push(&mut self, rec: &ByteRecord, line: u64) -> Result<(), RecordError> {
        if rec.len() != self.headers.len() {
            let message = format!("{} fields, expected {} as in the header", rec.len(), self.headers.len());
            return Err(self.bad_row(line, message));
        }
        let (path, headers) = (self.path, self.headers);
        let whole = |i: usize, field: &[u8]| {
            parse_i64(field).ok_or_else(|| bad_field(path, line, &headers[i], "a whole number >= 0", field))
        };
        let (mut t, mut seq) = (None, None);
        for (i, col) in self.cols.iter_mut().enumerate() {
            let field = rec[i].trim_ascii();
            match col {
                Column::F64(v) => match fast_float2::parse::<f64, _>(field) {
                    Ok(x) if x.is_finite() => {
                        v.push(x);
                        if self.t_col == Some(i) {
                            t = Some(x);
                        }
                    }
                    _ => return Err(bad_field(path, line, &headers[i], "a finite number", field)),
                },
                Column::I64(v) => {
                    let x = whole(i, field)?;
                    v.push(x);
                    if self.seq_col == Some(i) {
                        seq = Some(x);
                    }
                }
                Column::OptI64(v) => v.push(if field.is_empty() { None } else { Some(whole(i, field)?) }),
                Column::Text(b) => b.append_value(String::from_utf8_lossy(field)),
            }
        }
        if let Some(t) = t {
            if t < self.last_t && self.stream != Stream::Events {
                return Err(self.bad_row(line, format!("`t_s` goes backwards: {t} after {}", self.last_t)));
            }
            self.last_t = t;
        }
        if let Some(s) = seq {
            if let Some(prev) = self.last_seq
                && s <= prev
            {
                return Err(self.bad_row(line, format!("`seq` does not increase: {s} after {prev}")));
            }
            self.last_seq = Some(s);
        }
        Ok(())
    }

    /// The batch so far, as arrays of `schema`; the columns start again empty.
    fn take(&mut self, schema: &SchemaRef, dest: &Path) -> AResult<RecordBatch> {
        let arrays: Vec<ArrayRef> = self.cols.iter_mut().map(Column::take).collect();
        RecordBatch::try_new(schema.clone(), arrays)
            .map_err(|source| ExportError::Batch { path: dest.to_owned(), source })
    }
}

/// Export one CSV stream to one Parquet file, checking it as the readers do.
fn export_stream(
    csv_path: &Path,
    stream: Stream,
    dest: &Path,
    opts: &ExportOptions,
    progress: &(dyn Fn(u64) + Sync),
) -> AResult<StreamOut> {
    let CsvIn { mut rdr, headers, len, warning } = CsvIn::open(csv_path, stream)?;
    let kinds: Vec<Kind> = headers.iter().map(|h| kind_of(stream, h)).collect();
    let schema = schema_of(&headers, &kinds);
    let source = csv_path.file_name().map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    let (partial, out) = Partial::create(dest)?;
    let mut w =
        ArrowWriter::try_new(out, schema.clone(), Some(properties(&schema, opts.zstd_level, &source)?))
            .map_err(pq(dest, "start the Parquet file"))?;
    let mut batch = Rows::new(csv_path, stream, &headers, &kinds);
    let mut rec = ByteRecord::new();
    let (mut rows, mut in_batch, mut reported) = (0u64, 0usize, 0u64);
    let flush = |w: &mut ArrowWriter<File>, batch: &mut Rows<'_>| -> AResult<()> {
        w.write(&batch.take(&schema, dest)?).map_err(pq(dest, "write"))
    };
    loop {
        let more = rdr.read_byte_record(&mut rec).map_err(|source| ExportError::Csv {
            path: csv_path.to_owned(),
            line: source.position().map_or(0, |p| p.line()),
            source,
        })?;
        if !more {
            break;
        }
        batch.push(&rec, rec.position().map_or(rows + 2, |p| p.line()))?;
        rows += 1;
        in_batch += 1;
        if in_batch == BATCH_ROWS {
            flush(&mut w, &mut batch)?;
            in_batch = 0;
            let at = rec.position().map_or(reported, |p| p.byte());
            progress(at.saturating_sub(reported));
            reported = at;
        }
    }
    if in_batch > 0 || rows == 0 {
        flush(&mut w, &mut batch)?;
    }
    w.close().map_err(pq(dest, "finish the Parquet file"))?;
    progress(len.saturating_sub(reported));
    let parquet_bytes = partial.commit()?;
    Ok(StreamOut { rows, csv_bytes: len, parquet_bytes, file: dest.to_owned(), warning })
}

fn parse_i64(field: &[u8]) -> Option<i64> {
    let n = std::str::from_utf8(field).ok()?.parse::<u64>().ok()?;
    i64::try_from(n).ok()
}

/// Write `runs.parquet`: one row per run, the keys of its `run.toml` (with
/// the campaign's defaults) as columns, and the whole table as `run_toml`
/// so that keys wtdaq does not know survive the trip.
fn write_runs(out: &Path, metas: &[RunMeta], opts: &ExportOptions) -> AResult<u64> {
    let run_tomls = metas
        .iter()
        .map(|m| {
            m.to_toml_string()
                .map(Some)
                .map_err(|source| ExportError::RunToml { run_id: m.run_id.to_string(), source })
        })
        .collect::<AResult<Vec<_>>>()?;
    let dest = out.join(RUNS_PARQUET);
    let s = |f: &dyn Fn(&RunMeta) -> Option<String>| -> ArrayRef {
        Arc::new(StringArray::from(metas.iter().map(f).collect::<Vec<_>>()))
    };
    let x = |f: &dyn Fn(&RunMeta) -> Option<f64>| -> ArrayRef {
        Arc::new(Float64Array::from(metas.iter().map(f).collect::<Vec<_>>()))
    };
    let cols: Vec<(&str, DataType, bool, ArrayRef)> = vec![
        ("run_id", DataType::Utf8, false, s(&|m| Some(m.run_id.to_string()))),
        ("format", DataType::Utf8, false, s(&|_| Some(record::FORMAT.to_owned()))),
        ("kind", DataType::Utf8, false, s(&|m| Some(m.kind.as_str().to_owned()))),
        ("model", DataType::Utf8, false, s(&|m| Some(m.model.clone()))),
        ("diameter_m", DataType::Float64, true, x(&|m| m.diameter_m)),
        ("reference_area_m2", DataType::Float64, true, x(&|m| m.reference_area_m2)),
        ("alpha_deg", DataType::Float64, false, x(&|m| Some(m.alpha_deg))),
        ("beta_deg", DataType::Float64, false, x(&|m| Some(m.beta_deg))),
        ("tare_run", DataType::Utf8, true, s(&|m| m.tare_run.clone())),
        ("loadcell_rate_hz", DataType::Float64, false, x(&|m| Some(m.loadcell_rate_hz))),
        ("tunnel_rate_hz", DataType::Float64, false, x(&|m| Some(m.tunnel_rate_hz))),
        ("started_at", DataType::Utf8, false, s(&|m| Some(m.started_at.clone()))),
        ("tunnel", DataType::Utf8, true, s(&|m| m.tunnel.clone())),
        ("calibration", DataType::Utf8, true, s(&|m| m.calibration.clone())),
        ("notes", DataType::Utf8, true, s(&|m| m.notes.clone())),
        ("run_toml", DataType::Utf8, false, Arc::new(StringArray::from(run_tomls))),
    ];
    let schema = Arc::new(Schema::new(
        cols.iter().map(|(n, t, null, _)| Field::new(*n, t.clone(), *null)).collect::<Vec<_>>(),
    ));
    let batch = RecordBatch::try_new(schema.clone(), cols.into_iter().map(|c| c.3).collect())
        .map_err(|source| ExportError::Batch { path: dest.clone(), source })?;
    let (partial, f) = Partial::create(&dest)?;
    let props = WriterProperties::builder()
        .set_compression(Compression::ZSTD(zstd(opts.zstd_level)?))
        .set_key_value_metadata(Some(vec![KeyValue::new(FORMAT_KEY.to_owned(), FORMAT.to_owned())]))
        .build();
    let mut w = ArrowWriter::try_new(f, schema, Some(props)).map_err(pq(&dest, "start the Parquet file"))?;
    w.write(&batch).map_err(pq(&dest, "write"))?;
    w.close().map_err(pq(&dest, "finish the Parquet file"))?;
    partial.commit()
}

/// Copy `campaign.toml` and the files it names (`tunnel`, `models`), so the
/// archive reduces with the same configuration.
fn copy_campaign_config(campaign: &Path, out: &Path, files: &mut Vec<PathBuf>) -> AResult<()> {
    let src = campaign.join(record::CAMPAIGN_TOML);
    if !src.is_file() {
        return Ok(());
    }
    let table = record::read_table(&src)?;
    let mut copies = vec![(src.clone(), out.join(record::CAMPAIGN_TOML))];
    for key in ["tunnel", "models"] {
        let Some(rel) = table.get(key).and_then(|v| v.as_str()) else { continue };
        let rel = Path::new(rel);
        if rel.is_absolute() {
            continue; // resolves the same from the archive
        }
        if rel.components().any(|c| !matches!(c, Component::Normal(_) | Component::CurDir)) {
            return Err(ExportError::Outside {
                path: src.clone(),
                key,
                named: rel.to_owned(),
                outside: "campaign folder",
                what: "its configuration, so copy that file into the campaign and name it from there",
            });
        }
        copies.push((campaign.join(rel), out.join(rel)));
    }
    for (from, to) in copies {
        if to.exists() {
            return Err(ExportError::Exists { path: to });
        }
        copy_into(&from, &to)?;
        files.push(to);
    }
    Ok(())
}

/// Refuse an output folder that is not empty.
fn check_out(out: &Path) -> AResult<()> {
    if std::fs::symlink_metadata(out).is_ok() {
        let empty = out.is_dir() && std::fs::read_dir(out).map(|mut d| d.next().is_none()).unwrap_or(false);
        if !empty {
            return Err(ExportError::OutNotEmpty { path: out.to_owned() });
        }
    }
    Ok(())
}

/// The folder an archive `out` is written in before it is complete: a
/// hidden sibling, renamed to `out` at the very end.
fn staging_of(out: &Path) -> PathBuf {
    let name = out.file_name().map_or_else(|| "archive".into(), |n| n.to_string_lossy().into_owned());
    out.with_file_name(format!(".{name}.export-partial"))
}

/// Write an archive with `write` into a staging folder beside `out` and
/// rename it to `out` when every file is written: a failed export leaves
/// nothing under `out` (so a retry is not refused), only the staging
/// folder, which it removes.
fn staged(out: &Path, write: impl FnOnce(&Path) -> AResult<ExportSummary>) -> AResult<ExportSummary> {
    check_out(out)?;
    let stage = staging_of(out);
    if std::fs::symlink_metadata(&stage).is_ok() {
        // A staging folder is only ever this export's own, left by one that was killed.
        std::fs::remove_dir_all(&stage).map_err(io(&stage, "remove an earlier export's leftovers"))?;
    }
    std::fs::create_dir_all(&stage).map_err(io(&stage, "create the folder"))?;
    let done = write(&stage).and_then(|mut sum| {
        if out.is_dir() {
            std::fs::remove_dir(out).map_err(io(out, "replace the empty folder"))?;
        }
        std::fs::rename(&stage, out).map_err(|source| ExportError::Rename {
            from: stage.clone(),
            to: out.to_owned(),
            source,
        })?;
        for f in &mut sum.files {
            if let Ok(rel) = f.strip_prefix(&stage) {
                *f = out.join(rel);
            }
        }
        Ok(sum)
    });
    if done.is_err() {
        let _ = std::fs::remove_dir_all(&stage);
    }
    done
}

/// Copy the files each run's `run.toml` names (`calibration`, `schedule`,
/// `tdms_loadcell_properties`, `tdms_tunnel_properties`, and the `schedule.toml` the recorder keeps beside it), so the archive's
/// runs find them as the run folders' did: a file of the run folder goes to
/// `<archive>/<run_id>/`, a file of the campaign folder to `<archive>/`.
/// Absolute paths resolve the same from the archive and are left as they are.
fn copy_named_files(
    run_dirs: &[PathBuf],
    metas: &[RunMeta],
    out: &Path,
    sum: &mut ExportSummary,
) -> AResult<()> {
    for (dir, m) in run_dirs.iter().zip(metas) {
        let mut named: Vec<(&str, String)> = Vec::new();
        if let Some(c) = &m.calibration {
            named.push(("calibration", c.clone()));
        }
        match m.extra.get("schedule").and_then(|v| v.as_str()) {
            Some(s) => named.push(("schedule", s.to_owned())),
            None if dir.join(record::SCHEDULE_COPY).is_file() => {
                named.push(("schedule", record::SCHEDULE_COPY.to_owned()))
            }
            None => {}
        }
        for (key, _) in record::TDMS_PROPERTIES {
            if let Some(f) = m.extra.get(key).and_then(|v| v.as_str()) {
                named.push((key, f.to_owned()));
            }
        }
        for (key, rel) in named {
            let rel = Path::new(&rel);
            if rel.is_absolute() {
                continue;
            }
            if rel.components().any(|c| !matches!(c, Component::Normal(_) | Component::CurDir)) {
                return Err(ExportError::Outside {
                    path: dir.join(record::RUN_TOML),
                    key,
                    named: rel.to_owned(),
                    outside: "run and campaign folders",
                    what: "it, so copy it into the run folder and name it from there",
                });
            }
            let in_run = dir.join(rel);
            let (from, to) = if in_run.is_file() {
                (in_run, out.join(m.run_id.as_str()).join(rel))
            } else {
                match dir.parent().map(|p| p.join(rel)).filter(|p| p.is_file()) {
                    Some(from) => (from, out.join(rel)),
                    None => {
                        sum.warnings.push(ExportWarning {
                            kind: ExportWarningKind::FileNotCarried,
                            message: format!(
                                "{}: key `{key}` names `{}`, which is neither in the run folder nor in the campaign folder; the archive does not carry it",
                                dir.join(record::RUN_TOML).display(),
                                rel.display()
                            ),
                        });
                        continue;
                    }
                }
            };
            if to.is_file() && sum.files.contains(&to) {
                continue; // one campaign file named by several runs
            }
            record::check_regular_file(&from)?;
            copy_into(&from, &to)?;
            sum.files.push(to);
        }
    }
    sum.files.sort();
    Ok(())
}

/// Export run folders (`run_dirs`) into archive `out`.
fn export_runs(run_dirs: &[PathBuf], out: &Path, opts: &ExportOptions) -> AResult<ExportSummary> {
    let metas: Vec<RunMeta> = run_dirs.iter().map(|r| RunMeta::load(r)).collect::<Result<_, _>>()?;
    let jobs: Vec<(PathBuf, Stream, PathBuf)> = run_dirs
        .iter()
        .zip(&metas)
        .flat_map(|(dir, m)| {
            [Stream::Loadcell, Stream::Tunnel, Stream::Events]
                .into_iter()
                .map(move |s| (dir.join(s.csv()), s, part_path(out, s.dir(), &m.run_id)))
        })
        .filter(|(csv, s, _)| *s != Stream::Events || csv.is_file())
        .collect();
    let total: u64 = jobs.iter().filter_map(|(p, _, _)| std::fs::metadata(p).ok()).map(|m| m.len()).sum();
    let bar = opts.progress.task("exporting", total, crate::progress::Unit::Bytes);
    let done = AtomicU64::new(0);
    let progress = |n: u64| {
        let d = done.fetch_add(n, Ordering::Relaxed) + n;
        bar.set_position(d.min(total));
    };
    // Largest first, so the two cores finish together.
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(std::fs::metadata(&jobs[i].0).map_or(0, |m| m.len())));
    let outs: Vec<StreamOut> = order
        .par_iter()
        .map(|&i| {
            let (csv, s, dest) = &jobs[i];
            export_stream(csv, *s, dest, opts, &progress)
        })
        .collect::<AResult<_>>()?;
    bar.finish();
    let mut sum = ExportSummary { runs: metas.len(), ..Default::default() };
    for o in outs {
        sum.rows += o.rows;
        sum.csv_bytes += o.csv_bytes;
        sum.parquet_bytes += o.parquet_bytes;
        sum.files.push(o.file);
        sum.warnings.extend(o.warning);
    }
    sum.parquet_bytes += write_runs(out, &metas, opts)?;
    sum.files.push(out.join(RUNS_PARQUET));
    copy_named_files(run_dirs, &metas, out, &mut sum)?;
    Ok(sum)
}

/// Export a campaign folder of CSV runs into a new archive folder `out`.
pub fn export_campaign(campaign: &Path, out: &Path, opts: &ExportOptions) -> AResult<ExportSummary> {
    if super::is_archive(campaign) {
        return Err(ExportError::AlreadyAnArchive { path: campaign.to_owned() });
    }
    let (run_dirs, _) = record::find_run_folders(campaign)?;
    staged(out, |stage| {
        let mut sum = export_runs(&run_dirs, stage, opts)?;
        copy_campaign_config(campaign, stage, &mut sum.files)?;
        Ok(sum)
    })
}

/// Export one run folder into a new archive folder `out` holding that run
/// alone (what `wtdaq acquire --export-parquet` writes beside the CSV).
pub fn export_run(run_dir: &Path, out: &Path, opts: &ExportOptions) -> AResult<ExportSummary> {
    if !run_dir.join(record::RUN_TOML).is_file() {
        return Err(ExportError::NotARun { path: run_dir.to_owned() });
    }
    staged(out, |stage| export_runs(&[run_dir.to_owned()], stage, opts))
}
