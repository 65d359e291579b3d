//! A whole campaign at once: many files into run folders, named in one table.
//!
//! A ten-year archive is hundreds of files, each one stream of one run with
//! its own model, attitude and tare. The manifest (`--runs runs.csv`) is a
//! CSV table with a header; each row imports one file:
//!
//! | column | meaning |
//! |---|---|
//! | `file` | the file, relative to the manifest's folder (required) |
//! | `run_id` | the run folder under the campaign (required) |
//! | `stream` | `loadcell` or `tunnel` (default: the command line's, else `loadcell`) |
//! | `format` | `lvm`, `csv` or `tdms` (default: the subcommand's) |
//! | `map` | `COLUMN=SOURCE,…` (quote it: it has commas) |
//! | `kind`, `model`, `diameter_m`, `alpha_deg`, `beta_deg`, `tare_run` | `run.toml` keys |
//! | `cal`, `bias` | gauge volts through a `.cal` (`bias`: `start` or six volts) |
//! | `rate_hz`, `time_column`, `delimiter`, `decimal_comma` | CSV options |
//! | `segment`, `utc_offset_h` | LVM options (`utc_offset_h` also for CSV timestamps) |
//! | `run_toml` | a `run.toml` to start from |
//!
//! An empty cell takes the command line's value. Rows import in order (the
//! load cell before the tunnel of the same run puts both on one clock). A
//! row that fails is a named error and the others still import; a run whose
//! earlier row failed is not given its later ones (a half run would reduce
//! wrongly). Progress is told in bytes of input through [`Progress`].

use std::path::{Path, PathBuf};

use super::csv::{CsvOptions, import_csv, parse_delimiter};
use super::lvm::import_lvm;
use super::{BiasChoice, Format, GaugeOptions, ImportError, ImportOptions, ImportSummary, Stream};
use crate::progress::{Progress, Unit};
use crate::record::RunKind;

/// What the command line says for cells the manifest leaves empty.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignDefaults {
    /// The format of rows without one.
    pub format: Format,
    /// The import options (stream, map, calibration, run.toml keys, replace, …).
    pub opts: ImportOptions,
    /// The CSV options.
    pub csv: CsvOptions,
}

/// One row of the manifest, as it names its import.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignRow {
    /// The manifest line.
    pub line: u64,
    /// The file imported.
    pub file: PathBuf,
    /// The run.
    pub run_id: String,
    /// The stream.
    pub stream: Stream,
}

/// What one row gave.
#[derive(Debug)]
pub struct CampaignOutcome {
    /// The row.
    pub row: CampaignRow,
    /// The import, or why it failed.
    pub result: Result<ImportSummary, ImportError>,
}

const COLUMNS: [&str; 21] = [
    "file",
    "run_id",
    "stream",
    "format",
    "map",
    "kind",
    "model",
    "diameter_m",
    "alpha_deg",
    "beta_deg",
    "tare_run",
    "cal",
    "bias",
    "rate_hz",
    "time_column",
    "delimiter",
    "decimal_comma",
    "segment",
    "utc_offset_h",
    "run_toml",
    "notes",
];

fn manifest_err(path: &Path, line: u64, message: impl Into<String>) -> ImportError {
    ImportError::Csv(super::csv::CsvError::Bad { path: path.to_owned(), line, message: message.into() })
}

/// A manifest row's cells by column name.
struct Cells<'a> {
    header: &'a [String],
    rec: &'a csv::StringRecord,
}

impl Cells<'_> {
    fn get(&self, key: &str) -> Option<&str> {
        let k = self.header.iter().position(|h| h == key)?;
        self.rec.get(k).map(str::trim).filter(|s| !s.is_empty())
    }
}

fn num(key: &str, v: &str) -> Result<f64, ImportError> {
    v.parse::<f64>()
        .ok()
        .filter(|x| x.is_finite())
        .ok_or_else(|| ImportError::Usage(format!("`{key}` is `{v}`; expected a number")))
}

/// The options of one row: the defaults with its cells on top.
fn row_options(
    c: &Cells,
    base: &Path,
    d: &CampaignDefaults,
) -> Result<(Format, ImportOptions, CsvOptions), ImportError> {
    let usage = |m: String| ImportError::Usage(m);
    let mut o = d.opts.clone();
    let mut csv = d.csv.clone();
    let format = match c.get("format") {
        None => d.format,
        Some("lvm") => Format::Lvm,
        Some("csv" | "tsv" | "txt") => Format::Csv,
        Some("tdms") => Format::Tdms,
        Some(f) => return Err(usage(format!("`format` is `{f}`; expected lvm, csv or tdms"))),
    };
    if let Some(s) = c.get("stream") {
        o.stream = s.parse()?;
    }
    if let Some(m) = c.get("map") {
        o.map = super::parse_map(m)?;
    }
    if let Some(k) = c.get("kind") {
        o.meta.kind = Some(match k {
            "model" => RunKind::Model,
            "tare" => RunKind::Tare,
            _ => return Err(usage(format!("`kind` is `{k}`; expected model or tare"))),
        });
    }
    if let Some(m) = c.get("model") {
        o.meta.model = Some(m.to_owned());
    }
    for (key, slot) in [
        ("diameter_m", &mut o.meta.diameter_m),
        ("alpha_deg", &mut o.meta.alpha_deg),
        ("beta_deg", &mut o.meta.beta_deg),
    ] {
        if let Some(v) = c.get(key) {
            *slot = Some(num(key, v)?);
        }
    }
    if let Some(t) = c.get("tare_run") {
        o.meta.tare_run = Some(t.to_owned());
    }
    if let Some(cal) = c.get("cal") {
        let bias = o.gauge.as_ref().map_or(BiasChoice::Start, |g| g.bias);
        o.gauge = Some(GaugeOptions { cal: base.join(cal), bias });
    }
    if let Some(b) = c.get("bias") {
        let Some(g) = o.gauge.as_mut() else {
            return Err(usage("`bias` without `cal`: a bias is for gauge volts through a .cal".into()));
        };
        g.bias = b.parse()?;
    }
    if let Some(r) = c.get("rate_hz") {
        csv.rate_hz = Some(num("rate_hz", r)?);
        csv.time_column = None;
    }
    if let Some(t) = c.get("time_column") {
        csv.time_column = Some(t.to_owned());
        csv.rate_hz = None;
    }
    if let Some(dl) = c.get("delimiter") {
        csv.delimiter = Some(parse_delimiter(dl)?);
    }
    if let Some(v) = c.get("decimal_comma") {
        csv.decimal_comma = match v {
            "true" | "yes" | "1" => true,
            "false" | "no" | "0" => false,
            _ => return Err(usage(format!("`decimal_comma` is `{v}`; expected true or false"))),
        };
    }
    if let Some(s) = c.get("segment") {
        o.segment = Some(
            s.parse()
                .map_err(|_| usage(format!("`segment` is `{s}`; expected a segment number (0, 1, …)")))?,
        );
    }
    if let Some(u) = c.get("utc_offset_h") {
        o.utc_offset_h = num("utc_offset_h", u)?;
    }
    if let Some(r) = c.get("run_toml") {
        o.run_toml = Some(base.join(r));
    }
    Ok((format, o, csv))
}

/// What one row is imported with.
struct RowCx<'a> {
    runs: &'a Path,
    base: &'a Path,
    campaign: &'a Path,
    defaults: &'a CampaignDefaults,
    line: u64,
}

/// Import one row (refused if an earlier row of its run failed).
fn import_row(
    cx: &RowCx,
    cells: &Cells,
    file: &Path,
    run_id: &str,
    failed_runs: &[(String, u64)],
) -> Result<ImportSummary, ImportError> {
    let at = |e: ImportError| ImportError::Usage(format!("{}: line {}: {e}", cx.runs.display(), cx.line));
    if file.as_os_str().is_empty() {
        return Err(at(ImportError::Usage("the `file` cell is empty".into())));
    }
    if run_id.is_empty() {
        return Err(at(ImportError::Usage("the `run_id` cell is empty".into())));
    }
    if let Some((_, l)) = failed_runs.iter().find(|(r, _)| r == run_id) {
        return Err(at(ImportError::Usage(format!(
            "not imported: the row at line {l} of run `{run_id}` failed, and half a run would reduce wrongly"
        ))));
    }
    let (format, opts, csv) = row_options(cells, cx.base, cx.defaults).map_err(at)?;
    let dir = cx.campaign.join(run_id);
    match format {
        Format::Lvm => import_lvm(file, &dir, &opts),
        Format::Csv => import_csv(file, &dir, &opts, &csv),
        Format::Tdms => super::tdms::import_tdms(file, &dir, &opts),
    }
}

/// Import every row of the manifest `runs` into run folders under `campaign`.
/// A malformed manifest is an error before anything is imported; a row
/// that fails is its [`CampaignOutcome`]'s error.
pub fn import_campaign(
    runs: &Path,
    campaign: &Path,
    defaults: &CampaignDefaults,
    progress: &Progress,
) -> Result<Vec<CampaignOutcome>, ImportError> {
    let base = runs.parent().unwrap_or(Path::new("."));
    let bytes =
        std::fs::read(runs).map_err(|e| super::csv::CsvError::Io { path: runs.to_owned(), source: e })?;
    let text = String::from_utf8_lossy(bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(&bytes)).into_owned();
    let first = text.lines().next().unwrap_or("");
    let delim = if first.contains('\t') {
        b'\t'
    } else if first.contains(';') && !first.contains(',') {
        b';'
    } else {
        b','
    };
    let mut rdr = csv::ReaderBuilder::new()
        .delimiter(delim)
        .has_headers(true)
        .flexible(false)
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let header: Vec<String> = rdr
        .headers()
        .map_err(|e| manifest_err(runs, 1, format!("{e}")))?
        .iter()
        .map(|h| h.trim().to_ascii_lowercase())
        .collect();
    for h in &header {
        if !COLUMNS.contains(&h.as_str()) {
            return Err(manifest_err(
                runs,
                1,
                format!("unknown column `{h}`; the columns are {}", COLUMNS.join(", ")),
            ));
        }
    }
    for need in ["file", "run_id"] {
        if !header.iter().any(|h| h == need) {
            return Err(manifest_err(
                runs,
                1,
                format!("no `{need}` column (a manifest needs file and run_id)"),
            ));
        }
    }
    let mut rows = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            manifest_err(runs, line, format!("{e}"))
        })?;
        let line = rec.position().map_or(0, |p| p.line());
        rows.push((line, rec));
    }
    if rows.is_empty() {
        return Err(manifest_err(runs, 1, "the manifest has no rows"));
    }
    let files: Vec<Option<PathBuf>> = rows
        .iter()
        .map(|(_, r)| Cells { header: &header, rec: r }.get("file").map(|f| base.join(f)))
        .collect();
    let total: u64 = files.iter().flatten().filter_map(|f| std::fs::metadata(f).ok()).map(|m| m.len()).sum();
    let task = progress.task("importing", total, Unit::Bytes);
    let mut out: Vec<CampaignOutcome> = Vec::with_capacity(rows.len());
    let mut failed_runs: Vec<(String, u64)> = Vec::new();
    for ((line, rec), file) in rows.iter().zip(files) {
        let cells = Cells { header: &header, rec };
        let run_id = cells.get("run_id").unwrap_or("").to_owned();
        let stream = cells.get("stream").and_then(|s| s.parse().ok()).unwrap_or(defaults.opts.stream);
        let file = file.unwrap_or_default();
        let row = CampaignRow { line: *line, file: file.clone(), run_id: run_id.clone(), stream };
        let result = import_row(
            &RowCx { runs, base, campaign, defaults, line: *line },
            &cells,
            &file,
            &run_id,
            &failed_runs,
        );
        if result.is_err() && !failed_runs.iter().any(|(r, _)| *r == run_id) {
            failed_runs.push((run_id.clone(), *line));
        }
        task.inc(std::fs::metadata(&file).map_or(0, |m| m.len()));
        out.push(CampaignOutcome { row, result });
    }
    task.finish();
    Ok(out)
}
