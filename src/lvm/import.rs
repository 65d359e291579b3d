//! Import a `.lvm` recording as one stream of a `wtdaq-run/1` run.
//!
//! The user says which LVM channel feeds which run-format column
//! (`--map fx_lbf=Fx,fy_lbf=Fy,…` for the load cell, `q_psf=…,t_f=…,
//! rho_kgm3=…[,v_ms=…]` for the tunnel; the column names carry the units,
//! either set). Rows stream from [`LvmReader`] to [`RunWriter`]: `seq` is
//! 0, 1, 2, … per sample, `t_s` is the sample's X (its X column if the row
//! has one, else `X0 + i·Delta_X`) less the first sample's. Several
//! segments are joined in order; a segment whose X restarts is placed by
//! its header `Date`/`Time`. An empty field in a mapped channel is an
//! error naming the line and channel: the run format has no missing values.
//!
//! Importing the load cell and then the tunnel into the same folder gives a
//! complete run: each import writes only its own stream file (written by
//! a `RunWriter` in a scratch folder and renamed into place), keeps the
//! existing `run.toml` (updating this stream's rate) and merges the event
//! log. A stream the run already has is never replaced unless
//! [`ImportOptions::replace`] says so. When the run already has a start time
//! and the file gives one, the second stream's `t_s` is shifted by the
//! difference so both streams share the run's one clock; a shift of more
//! than a day is refused unless [`ImportOptions::allow_long_shift`] is set.

use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use super::{LvmError, LvmReader};
use crate::record::{
    EVENTS_CSV, LOADCELL_CSV, LoadcellUnits, RUN_TOML, RecordError, RunKind, RunMeta, RunWriter, TUNNEL_CSV,
    WriterOptions,
};

mod clock;
mod map;
mod meta;
mod sample;
mod warning;

pub use map::parse_map;
pub use warning::ImportWarning;

use clock::{SegmentClock, TimeBase};
use map::Plan;
use meta::MetaSources;
use sample::SampleAt;

/// Which stream of the run a file feeds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// `loadcell.csv`.
    Loadcell,
    /// `tunnel.csv`.
    Tunnel,
}

impl Stream {
    /// `loadcell` or `tunnel`.
    pub fn as_str(self) -> &'static str {
        match self {
            Stream::Loadcell => "loadcell",
            Stream::Tunnel => "tunnel",
        }
    }
    fn file(self) -> &'static str {
        match self {
            Stream::Loadcell => LOADCELL_CSV,
            Stream::Tunnel => TUNNEL_CSV,
        }
    }
}

impl FromStr for Stream {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "loadcell" => Ok(Stream::Loadcell),
            "tunnel" => Ok(Stream::Tunnel),
            _ => Err(format!("unknown stream `{s}`; expected `loadcell` or `tunnel`")),
        }
    }
}

/// `run.toml` keys set from the command line (they win over `--run-toml`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MetaOverrides {
    /// `kind`.
    pub kind: Option<RunKind>,
    /// `model`.
    pub model: Option<String>,
    /// `diameter_m`.
    pub diameter_m: Option<f64>,
    /// `alpha_deg`.
    pub alpha_deg: Option<f64>,
    /// `beta_deg`.
    pub beta_deg: Option<f64>,
    /// `tare_run`.
    pub tare_run: Option<String>,
}

/// What to import and how.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportOptions {
    /// The stream written.
    pub stream: Stream,
    /// Run-format column → LVM channel name (or `#k`, channel k of the segment).
    pub map: Vec<(String, String)>,
    /// A `run.toml` to start from (missing keys are derived from the file).
    pub run_toml: Option<PathBuf>,
    /// Import only this segment (0-based); default all, joined.
    pub segment: Option<usize>,
    /// Hours the LVM's local `Date`/`Time` is ahead of UTC (e.g. -5 for EST).
    pub utc_offset_h: f64,
    /// Shift `t_s` onto an existing run's clock (see the module doc).
    pub align: bool,
    /// Replace the stream's file if the run already has one (otherwise refused).
    pub replace: bool,
    /// Allow an alignment shift of more than one day (`MAX_ALIGN_SHIFT_S`; otherwise refused).
    pub allow_long_shift: bool,
    /// `run.toml` keys to set.
    pub meta: MetaOverrides,
}

impl ImportOptions {
    /// Options with the defaults: all segments, UTC, aligned, no overrides.
    pub fn new(stream: Stream, map: Vec<(String, String)>) -> ImportOptions {
        ImportOptions {
            stream,
            map,
            run_toml: None,
            segment: None,
            utc_offset_h: 0.0,
            align: true,
            replace: false,
            allow_long_shift: false,
            meta: MetaOverrides::default(),
        }
    }
}

/// What an import did.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportSummary {
    /// The stream file written.
    pub written: PathBuf,
    /// Samples written.
    pub samples: u64,
    /// Segments read.
    pub segments: usize,
    /// `t_s` of the first and last sample.
    pub t_first_s: f64,
    /// `t_s` of the last sample.
    pub t_last_s: f64,
    /// The stream's rate written to `run.toml`, Hz.
    pub rate_hz: f64,
    /// The run's `started_at`.
    pub started_at: String,
    /// Shift applied to put this stream on the run's clock, s.
    pub offset_s: f64,
    /// `mark` events written from the `Comment` column.
    pub marks: usize,
    /// What the reader and the mapping noticed (each names the file).
    pub warnings: Vec<ImportWarning>,
}

/// An import failed.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// The `.lvm` file is unreadable or malformed (names file and line).
    #[error(transparent)]
    Lvm(#[from] LvmError),
    /// The run could not be written or its `run.toml` is invalid.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The options do not fit the file.
    #[error("{0}")]
    Usage(String),
}

/// The largest shift onto a run's clock accepted without
/// [`ImportOptions::allow_long_shift`]: one day. Streams of one run start
/// seconds or minutes apart; days mean the wrong file or a wrong clock.
pub(super) const MAX_ALIGN_SHIFT_S: f64 = 86_400.0;

/// The scratch folder an import writes into before renaming into place.
const SCRATCH: &str = ".lvm-import.tmp";

/// What every step of one import is done with: the file and the options.
struct Cx<'a> {
    lvm: &'a Path,
    opts: &'a ImportOptions,
}

impl Cx<'_> {
    /// The data at `line` of the file cannot be imported: `message` says why.
    fn at(&self, line: u64, message: impl Into<String>) -> ImportError {
        ImportError::Lvm(LvmError::bad(self.lvm, line, message))
    }

    /// The file does not fit the options or the run: `message` says why.
    fn usage(&self, message: impl std::fmt::Display) -> ImportError {
        ImportError::Usage(format!("{}: {message}", self.lvm.display()))
    }
}

/// Import `lvm` as stream `opts.stream` of the run in `run_dir`.
pub fn import_lvm(lvm: &Path, run_dir: &Path, opts: &ImportOptions) -> Result<ImportSummary, ImportError> {
    let scratch = run_dir.join(SCRATCH);
    let existed = run_dir.exists();
    let r = import_into(&Cx { lvm, opts }, run_dir, &scratch);
    let _ = std::fs::remove_dir_all(&scratch);
    if r.is_err() && !existed {
        // Only if empty: a folder this import created and left nothing in.
        let _ = std::fs::remove_dir(run_dir);
    }
    r
}

/// The run id: the run folder's name, which must be a valid run id.
fn run_id_of(run_dir: &Path) -> Result<crate::record::RunId, ImportError> {
    crate::record::RunId::parse(&run_dir.file_name().unwrap_or_default().to_string_lossy()).map_err(|e| {
        ImportError::Usage(format!(
            "{}: a run folder's name is its run_id and must be {}",
            run_dir.display(),
            e.expected()
        ))
    })
}

/// Refuse to replace the stream's file unless the options say so.
fn refuse_existing(run_dir: &Path, opts: &ImportOptions) -> Result<(), ImportError> {
    let target = run_dir.join(opts.stream.file());
    if !opts.replace && std::fs::symlink_metadata(&target).is_ok() {
        return Err(ImportError::Usage(format!(
            "{} already exists: the run has a {} stream; nothing was changed (pass --force to replace it)",
            target.display(),
            opts.stream.as_str()
        )));
    }
    Ok(())
}

fn import_into(cx: &Cx, run_dir: &Path, scratch: &Path) -> Result<ImportSummary, ImportError> {
    let (lvm, opts) = (cx.lvm, cx.opts);
    let run_id = run_id_of(run_dir)?;
    let plan = map::plan(opts.stream, &opts.map)?;
    refuse_existing(run_dir, opts)?;
    let mut rdr = LvmReader::open(lvm)?;
    // The meta: --run-toml's, an existing run's, or derived once the first sample's time is known.
    let user = meta::user_table(opts.run_toml.as_ref())?;
    let prior = if run_dir.join(RUN_TOML).is_file() { Some(RunMeta::load(run_dir)?) } else { None };

    let _ = std::fs::remove_dir_all(scratch);
    let wopts = WriterOptions {
        units: if plan.imperial { LoadcellUnits::Imperial } else { LoadcellUnits::Si },
        status: plan.status,
        gauges: plan.gauges,
    };
    let placeholder = RunMeta::new(run_id.clone(), RunKind::Model, "unknown");
    let mut w = RunWriter::create(scratch, &placeholder, wopts)?;
    let time = TimeBase::new(cx, rdr.header().clone(), prior.as_ref().map(|p| p.started_at.as_str()));
    let s = stream_rows(cx, &mut rdr, &mut w, &plan, time)?;
    s.check(cx)?;

    let t_first = s.time.offset_s;
    let rate_hz = s
        .rate
        .or_else(|| {
            (s.samples > 1 && s.t_last > t_first).then(|| (s.samples - 1) as f64 / (s.t_last - t_first))
        })
        .unwrap_or(opts.stream.rate_in(&placeholder));
    let started = s.time.started.or_else(|| std::fs::metadata(lvm).and_then(|m| m.modified()).ok());
    let source = lvm.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let meta = MetaSources {
        opts,
        run_dir,
        run_id: &run_id,
        user,
        prior,
        placeholder: &placeholder,
        rate_hz,
        started_at: started.map(|s| humantime::format_rfc3339_micros(s).to_string()),
        source: &source,
    }
    .meta()?;
    w.update_meta(&meta)?;
    let marks = s.marks.len();
    for e in meta::events(run_dir, &source, (t_first, s.t_last), s.marks)? {
        w.event(e.t_s, &e.kind, &e.detail)?;
    }
    w.finish()?;
    move_into_place(scratch, run_dir, opts.stream)?;

    let mut warnings: Vec<ImportWarning> = rdr
        .warnings()
        .iter()
        .map(|w| ImportWarning::Reader { file: lvm.to_owned(), warning: w.clone() })
        .collect();
    let mut unit_warnings = s.unit_warnings;
    unit_warnings.dedup();
    warnings.extend(unit_warnings);
    Ok(ImportSummary {
        written: run_dir.join(opts.stream.file()),
        samples: s.samples,
        segments: s.segments,
        t_first_s: t_first,
        t_last_s: s.t_last,
        rate_hz,
        started_at: meta.started_at.clone(),
        offset_s: s.time.offset_s,
        marks,
        warnings,
    })
}

/// Rename the stream's file, the event log and `run.toml` from the scratch folder into the run.
fn move_into_place(scratch: &Path, run_dir: &Path, stream: Stream) -> Result<(), ImportError> {
    std::fs::create_dir_all(run_dir).map_err(|e| RecordError::Io { path: run_dir.to_owned(), source: e })?;
    for name in [stream.file(), EVENTS_CSV, RUN_TOML] {
        let (from, to) = (scratch.join(name), run_dir.join(name));
        std::fs::rename(&from, &to).map_err(|e| RecordError::Io { path: to.clone(), source: e })?;
    }
    Ok(())
}

/// What streaming the rows gave.
struct Streamed {
    /// Samples written.
    samples: u64,
    /// Segments imported.
    segments: usize,
    /// Segments in the file.
    seg_no: usize,
    /// `t_s` of the last sample.
    t_last: f64,
    /// The rate `Delta_X` gives, Hz.
    rate: Option<f64>,
    /// `(t_s, comment)` where the `Comment` column changes.
    marks: Vec<(f64, String)>,
    /// Unit labels that contradict their columns.
    unit_warnings: Vec<ImportWarning>,
    /// The time base, with the start and the shift it found.
    time: TimeBase,
}

impl Streamed {
    /// Refuse an import that read nothing.
    fn check(&self, cx: &Cx) -> Result<(), ImportError> {
        if self.segments == 0 {
            return Err(match cx.opts.segment {
                Some(k) => cx.usage(format!("there is no segment {k}; the file has {}", self.seg_no)),
                None => cx.usage("the file has no segments after its header"),
            });
        }
        if self.samples == 0 {
            return Err(cx.usage("no data rows to import"));
        }
        Ok(())
    }
}

/// Stream every chosen segment's rows from `rdr` into `w`.
fn stream_rows<R: BufRead>(
    cx: &Cx,
    rdr: &mut LvmReader<R>,
    w: &mut RunWriter,
    plan: &Plan,
    time: TimeBase,
) -> Result<Streamed, ImportError> {
    let mut s = Streamed {
        samples: 0,
        segments: 0,
        seg_no: 0,
        t_last: 0.0,
        rate: None,
        marks: Vec::new(),
        unit_warnings: Vec::new(),
        time,
    };
    let mut last_comment: Option<String> = None;
    while let Some(seg) = rdr.next_segment()? {
        let this = s.seg_no;
        s.seg_no += 1;
        if cx.opts.segment.is_some_and(|k| k != this) {
            continue;
        }
        let seg = seg.clone();
        s.segments += 1;
        let map::Mapped { time: tch, all: chans } = map::resolve(cx, &seg, this, &mut s.unit_warnings)?;
        if s.rate.is_none() {
            s.rate = seg.channels[tch].dx.filter(|d| *d > 0.0).map(|d| 1.0 / d);
        }
        let mut clock = SegmentClock::new(&seg, this, tch);
        while let Some(row) = rdr.next_row()? {
            let t_s = s.time.t_s(cx, &mut clock, row)?;
            sample::write(cx, plan, w, &SampleAt { seg: &seg, chans: &chans, row, t_s, seq: s.samples })?;
            if row.comment.is_some() && row.comment != last_comment {
                s.marks.push((t_s, row.comment.clone().unwrap_or_default()));
            }
            last_comment = row.comment.clone();
            s.samples += 1;
            s.t_last = t_s;
        }
    }
    Ok(s)
}
