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

use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::{Duration, SystemTime};

use super::{LvmError, LvmReader, SegmentHeader};
use crate::record::{
    EVENTS_CSV, EventKind, FORMAT, LOADCELL_CSV, LoadcellSample, LoadcellUnits, RUN_TOML, RecordError,
    RunKind, RunMeta, RunWriter, TUNNEL_CSV, TunnelSample, WriterOptions, read_events,
};
use crate::units;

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
    /// Allow an alignment shift of more than [`MAX_ALIGN_SHIFT_S`] (otherwise refused).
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
    /// What the reader noticed (file: line: …).
    pub warnings: Vec<String>,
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

/// Parse `COLUMN=CHANNEL,COLUMN=CHANNEL,…`. A piece without `=` belongs to
/// the channel name before it (names may contain commas).
pub fn parse_map(s: &str) -> Result<Vec<(String, String)>, String> {
    let mut out: Vec<(String, String)> = Vec::new();
    for piece in s.split(',') {
        match piece.split_once('=') {
            Some((c, ch)) if !c.trim().is_empty() && !c.contains(' ') => {
                out.push((c.trim().to_owned(), ch.to_owned()))
            }
            _ => match out.last_mut() {
                Some((_, ch)) => {
                    ch.push(',');
                    ch.push_str(piece);
                }
                None => return Err(format!("`{piece}` is not COLUMN=CHANNEL")),
            },
        }
    }
    for (_, ch) in &mut out {
        *ch = ch.trim().to_owned();
        if ch.is_empty() {
            return Err("a mapping has an empty channel name".into());
        }
    }
    if out.is_empty() {
        return Err("no COLUMN=CHANNEL mappings".into());
    }
    Ok(out)
}

/// Where a mapped channel goes.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Target {
    /// Force/torque axis i, with its scale to SI.
    Ft(usize, f64),
    Status,
    Gauge(usize),
    /// q with its scale to Pa.
    Q(f64),
    /// Temperature, true if °F.
    Temp(bool),
    Rho,
    V,
}

fn target(stream: Stream, column: &str) -> Result<Target, String> {
    const F: [&str; 3] = ["fx", "fy", "fz"];
    const T: [&str; 3] = ["tx", "ty", "tz"];
    let t = match stream {
        Stream::Loadcell => {
            if let Some((axis, unit)) = column.split_once('_') {
                if let Some(i) = F.iter().position(|a| *a == axis) {
                    match unit {
                        "n" => Some(Target::Ft(i, 1.0)),
                        "lbf" => Some(Target::Ft(i, units::N_PER_LBF)),
                        _ => None,
                    }
                } else if let Some(i) = T.iter().position(|a| *a == axis) {
                    match unit {
                        "nm" => Some(Target::Ft(3 + i, 1.0)),
                        "lbfin" => Some(Target::Ft(3 + i, units::NM_PER_LBFIN)),
                        _ => None,
                    }
                } else if column == "status" {
                    Some(Target::Status)
                } else {
                    (0..6).find(|g| column == format!("g{g}_v")).map(Target::Gauge)
                }
            } else {
                (column == "status").then_some(Target::Status)
            }
        }
        Stream::Tunnel => match column {
            "q_pa" => Some(Target::Q(1.0)),
            "q_psf" => Some(Target::Q(units::PA_PER_PSF)),
            "t_c" => Some(Target::Temp(false)),
            "t_f" => Some(Target::Temp(true)),
            "rho_kgm3" => Some(Target::Rho),
            "v_ms" => Some(Target::V),
            _ => None,
        },
    };
    t.ok_or_else(|| match stream {
        Stream::Loadcell => format!(
            "`{column}` is not a load-cell column; expected fx_lbf|fx_n, fy_…, fz_…, tx_lbfin|tx_nm, ty_…, tz_…, status, g0_v … g5_v"
        ),
        Stream::Tunnel => {
            format!("`{column}` is not a tunnel column; expected q_psf|q_pa, t_f|t_c, rho_kgm3, v_ms")
        }
    })
}

/// The resolved mapping: targets in map order.
struct Plan {
    targets: Vec<(String, Target)>,
    imperial: bool,
    status: bool,
    gauges: bool,
}

fn plan(stream: Stream, map: &[(String, String)]) -> Result<Plan, ImportError> {
    let mut targets: Vec<(String, Target)> = Vec::new();
    for (col, _) in map {
        let t = target(stream, col).map_err(ImportError::Usage)?;
        let same = |a: &Target, b: &Target| match (a, b) {
            (Target::Ft(i, _), Target::Ft(j, _)) => i == j,
            (Target::Gauge(i), Target::Gauge(j)) => i == j,
            (Target::Q(_), Target::Q(_)) | (Target::Temp(_), Target::Temp(_)) => true,
            (a, b) => a == b,
        };
        if let Some((other, _)) = targets.iter().find(|(_, u)| same(u, &t)) {
            return Err(ImportError::Usage(format!(
                "`{col}` and `{other}` are the same quantity; map it once"
            )));
        }
        targets.push((col.clone(), t));
    }
    let has = |f: &dyn Fn(&Target) -> bool| targets.iter().any(|(_, t)| f(t));
    let need: Vec<&str> = match stream {
        Stream::Loadcell => ["fx", "fy", "fz", "tx", "ty", "tz"]
            .iter()
            .enumerate()
            .filter(|(i, _)| !has(&|t| matches!(t, Target::Ft(j, _) if j == i)))
            .map(|(_, a)| *a)
            .collect(),
        Stream::Tunnel => [
            ("q_psf or q_pa", has(&|t| matches!(t, Target::Q(_)))),
            ("t_f or t_c", has(&|t| matches!(t, Target::Temp(_)))),
            ("rho_kgm3", has(&|t| matches!(t, Target::Rho))),
        ]
        .iter()
        .filter(|(_, ok)| !ok)
        .map(|(n, _)| *n)
        .collect(),
    };
    if !need.is_empty() {
        return Err(ImportError::Usage(format!(
            "--map has no channel for {} (a {} stream needs them)",
            need.join(", "),
            stream.as_str()
        )));
    }
    let gauges = (0..6).filter(|g| has(&|t| *t == Target::Gauge(*g))).count();
    if gauges != 0 && gauges != 6 {
        return Err(ImportError::Usage("map all six gauge columns g0_v … g5_v, or none".into()));
    }
    let imperial = targets.iter().any(|(_, t)| matches!(t, Target::Ft(0, k) if *k != 1.0));
    let status = has(&|t| *t == Target::Status);
    Ok(Plan { targets, imperial, status, gauges: gauges == 6 })
}

/// If an LVM unit label is a recognised unit other than the one `column`
/// names, what it is. Labels are free text, so this is a warning only.
fn unit_mismatch(column: &str, label: &str) -> Option<&'static str> {
    let l = label.trim().to_ascii_lowercase().replace(['·', ' ', '.'], "-");
    let sets: [(&[&str], &'static str, &[&str]); 5] = [
        (&["n", "newton", "newtons"], "newtons", &["_n"]),
        (&["lbf", "lb", "lbs", "pound", "pounds"], "pounds-force", &["_lbf"]),
        (&["n-m", "nm", "n*m"], "newton-metres", &["_nm"]),
        (&["lbf-in", "lb-in", "in-lb", "in-lbf", "lbfin"], "pound-force inches", &["_lbfin"]),
        (&["pa", "pascal", "pascals"], "pascals", &["_pa"]),
    ];
    let more: [(&[&str], &'static str, &[&str]); 3] = [
        (&["psf", "lb/ft^2", "lbf/ft^2", "lb/ft2"], "psf", &["_psf"]),
        (&["c", "°c", "degc", "deg-c", "celsius"], "degrees Celsius", &["_c"]),
        (&["f", "°f", "degf", "deg-f", "fahrenheit"], "degrees Fahrenheit", &["_f"]),
    ];
    let (_, what, suffixes) =
        sets.iter().chain(more.iter()).find(|(names, _, _)| names.contains(&l.as_str()))?;
    let known = ["_n", "_lbf", "_nm", "_lbfin", "_pa", "_psf", "_c", "_f"];
    let col_suffix = known.iter().filter(|k| column.ends_with(*k)).max_by_key(|k| k.len())?;
    (!suffixes.contains(col_suffix)).then_some(*what)
}

/// A LabVIEW `Date` (`YYYY/MM/DD`) and `Time` (`HH:MM:SS.fraction`, either
/// decimal mark) as a time, reading the wall clock as UTC. Dates before 1970
/// (LabVIEW writes 1903/12/31 for "none") give `None`.
pub fn lv_datetime(date: &str, time: &str) -> Option<SystemTime> {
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

/// The absolute time of the first sample of channel `ch`, whose X is `x`.
fn start_time(
    r_header: &super::FileHeader,
    seg: &SegmentHeader,
    ch: usize,
    x: f64,
    utc_h: f64,
) -> Option<SystemTime> {
    if r_header.time_pref.as_deref() == Some("Absolute") && x > 1e8 {
        // X is a LabVIEW timestamp: seconds since 1904, UTC.
        return add_s(SystemTime::UNIX_EPOCH, x - LV_EPOCH_TO_UNIX_S);
    }
    let c = &seg.channels[ch];
    let base = match (&c.date, &c.time) {
        (Some(d), Some(t)) => lv_datetime(d, t),
        _ => None,
    }
    .or_else(|| lv_datetime(r_header.date.as_deref()?, r_header.time.as_deref()?))?;
    add_s(base, x - utc_h * 3600.0)
}

fn data_err(path: &Path, line: u64, message: String) -> ImportError {
    ImportError::Lvm(LvmError::Bad { path: path.to_owned(), line, message })
}

/// The largest shift onto a run's clock accepted without
/// [`ImportOptions::allow_long_shift`]: one day. Streams of one run start
/// seconds or minutes apart; days mean the wrong file or a wrong clock.
pub const MAX_ALIGN_SHIFT_S: f64 = 86_400.0;

/// The scratch folder an import writes into before renaming into place.
const SCRATCH: &str = ".lvm-import.tmp";

/// Import `lvm` as stream `opts.stream` of the run in `run_dir`.
pub fn import_lvm(lvm: &Path, run_dir: &Path, opts: &ImportOptions) -> Result<ImportSummary, ImportError> {
    let scratch = run_dir.join(SCRATCH);
    let existed = run_dir.exists();
    let r = import_into(lvm, run_dir, &scratch, opts);
    let _ = std::fs::remove_dir_all(&scratch);
    if r.is_err() && !existed {
        // Only if empty: a folder this import created and left nothing in.
        let _ = std::fs::remove_dir(run_dir);
    }
    r
}

fn import_into(
    lvm: &Path,
    run_dir: &Path,
    scratch: &Path,
    opts: &ImportOptions,
) -> Result<ImportSummary, ImportError> {
    let run_id = crate::record::RunId::parse(&run_dir.file_name().unwrap_or_default().to_string_lossy())
        .map_err(|e| {
            ImportError::Usage(format!(
                "{}: a run folder's name is its run_id and must be {}",
                run_dir.display(),
                e.expected()
            ))
        })?;
    let plan = plan(opts.stream, &opts.map)?;
    let target = run_dir.join(opts.stream.file());
    if !opts.replace && std::fs::symlink_metadata(&target).is_ok() {
        return Err(ImportError::Usage(format!(
            "{} already exists: the run has a {} stream; nothing was changed (pass --replace to replace it)",
            target.display(),
            opts.stream.as_str()
        )));
    }
    let mut rdr = LvmReader::open(lvm)?;
    let fheader = rdr.header().clone();

    // The meta: an existing run's, or --run-toml's, or derived; fixed up once
    // the first sample's time is known.
    let existing = run_dir.join(RUN_TOML).is_file();
    let base_table: Option<toml::Table> = match &opts.run_toml {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).map_err(|e| RecordError::Io { path: p.clone(), source: e })?;
            Some(text.parse::<toml::Table>().map_err(|e| RecordError::Meta {
                path: p.clone(),
                message: format!("not valid TOML: {e}"),
            })?)
        }
        None => None,
    };
    let prior = if existing { Some(RunMeta::load(run_dir)?) } else { None };

    let _ = std::fs::remove_dir_all(scratch);
    let wopts = WriterOptions {
        units: if plan.imperial { LoadcellUnits::Imperial } else { LoadcellUnits::Si },
        status: plan.status,
        gauges: plan.gauges,
    };
    let placeholder = RunMeta::new(run_id.clone(), RunKind::Model, "unknown");
    let mut w = RunWriter::create(scratch, &placeholder, wopts)?;

    let mut samples = 0u64;
    let mut segments = 0usize;
    let mut t0_abs: Option<f64> = None; // X of the first sample
    let mut last_abs = f64::NEG_INFINITY;
    let mut started: Option<SystemTime> = None;
    let mut first_seg_start: Option<SystemTime> = None;
    let mut rate: Option<f64> = None;
    let mut offset_s = 0.0;
    let mut marks: Vec<(f64, String)> = Vec::new();
    let mut last_comment: Option<String> = None;
    let mut t_last = 0.0;
    let mut seg_no = 0usize;
    let mut unit_warnings: Vec<String> = Vec::new();
    while let Some(seg) = rdr.next_segment()? {
        let this = seg_no;
        seg_no += 1;
        if opts.segment.is_some_and(|k| k != this) {
            continue;
        }
        let seg = seg.clone();
        segments += 1;
        // Resolve the map in this segment.
        let mut chans = Vec::with_capacity(opts.map.len());
        for (col, name) in &opts.map {
            let i = seg
                .find(name)
                .map_err(|m| data_err(lvm, seg.line, format!("segment {this}: --map {col}={name}: {m}")))?;
            chans.push(i);
        }
        let tch = chans[0];
        for ((col, _), &c) in opts.map.iter().zip(&chans) {
            if let Some(label) = &seg.channels[c].unit
                && let Some(m) = unit_mismatch(col, label)
            {
                unit_warnings.push(format!(
                    "{}: segment {this}: channel `{}` is labelled `{label}` ({m}) but is mapped to {col}",
                    lvm.display(),
                    seg.channels[c].name
                ));
            }
        }
        for &c in &chans[1..] {
            let (a, b) = (&seg.channels[tch], &seg.channels[c]);
            if a.dx.zip(b.dx).is_some_and(|(p, q)| (p - q).abs() > 1e-12 * p.abs().max(q.abs()))
                || a.x0.zip(b.x0).is_some_and(|(p, q)| (p - q).abs() > 1e-9 * p.abs().max(q.abs()).max(1.0))
            {
                return Err(data_err(
                    lvm,
                    seg.line,
                    format!(
                        "segment {this}: channels `{}` and `{}` have different X0/Delta_X; they cannot be rows of one stream",
                        a.name, b.name
                    ),
                ));
            }
        }
        if rate.is_none() {
            rate = seg.channels[tch].dx.filter(|d| *d > 0.0).map(|d| 1.0 / d);
        }
        let seg_start_hdr = {
            let c = &seg.channels[tch];
            match (&c.date, &c.time) {
                (Some(d), Some(t)) => lv_datetime(d, t),
                _ => None,
            }
        };
        let mut seg_offset: Option<f64> = None;
        while let Some(row) = rdr.next_row()? {
            let Some(x) = seg.x_of(tch, row) else {
                return Err(data_err(
                    lvm,
                    row.line,
                    format!(
                        "no time for channel `{}`: the row has no X value and the segment header no X0/Delta_X",
                        seg.channels[tch].name
                    ),
                ));
            };
            let off = match seg_offset {
                Some(o) => o,
                None => {
                    // First row of the segment: continue, or place by the header's Date/Time.
                    let o = if x > last_abs || t0_abs.is_none() {
                        0.0
                    } else {
                        match (seg_start_hdr, first_seg_start) {
                            (Some(s), Some(f)) if diff_s(s, f) + x > last_abs => diff_s(s, f),
                            _ => {
                                return Err(data_err(
                                    lvm,
                                    row.line,
                                    format!(
                                        "segment {this}: its X restarts at {x} (the previous segment reached {last_abs}) and its Date/Time does not place it later; import it on its own with --segment {this}"
                                    ),
                                ));
                            }
                        }
                    };
                    seg_offset = Some(o);
                    o
                }
            };
            let abs = x + off;
            if abs < last_abs {
                return Err(data_err(
                    lvm,
                    row.line,
                    format!(
                        "time goes backwards: X = {abs} after {last_abs} (channel `{}`)",
                        seg.channels[tch].name
                    ),
                ));
            }
            last_abs = abs;
            if t0_abs.is_none() {
                t0_abs = Some(abs);
                first_seg_start = seg_start_hdr;
                started = start_time(&fheader, &seg, tch, x, opts.utc_offset_h);
                if opts.align
                    && let (Some(p), Some(s)) = (&prior, started)
                    && let Ok(run_start) = humantime::parse_rfc3339_weak(&p.started_at)
                {
                    offset_s = diff_s(s, run_start);
                    if offset_s < -1e-3 {
                        return Err(ImportError::Usage(format!(
                            "{}: this recording starts {:.3} s before the run's started_at ({}); import the earlier stream first, or pass --no-align",
                            lvm.display(),
                            -offset_s,
                            p.started_at
                        )));
                    }
                    // started_at keeps microseconds: a hair early is the same start.
                    offset_s = offset_s.max(0.0);
                    if offset_s > MAX_ALIGN_SHIFT_S && !opts.allow_long_shift {
                        return Err(ImportError::Usage(format!(
                            "{}: this recording starts {offset_s:.0} s ({:.1} days) after the run's started_at ({}); that is not one run. Check the file and --utc-offset, pass --no-align to start it at 0, or --allow-long-shift to shift it anyway",
                            lvm.display(),
                            offset_s / 86_400.0,
                            p.started_at
                        )));
                    }
                }
            }
            let t_s = abs - t0_abs.unwrap_or(abs) + offset_s;
            let mut ft = [0.0; 6];
            let mut gauges = [0.0; 6];
            let (mut status, mut q, mut temp, mut rho, mut v) = (None, 0.0, 0.0, 0.0, None);
            for ((col, t), &c) in plan.targets.iter().zip(&chans) {
                let val = match row.values[c] {
                    Some(v) if v.is_finite() => v,
                    Some(v) => {
                        return Err(data_err(
                            lvm,
                            row.line,
                            format!(
                                "channel `{}` (column {col}) is {v}; the run format needs finite numbers",
                                seg.channels[c].name
                            ),
                        ));
                    }
                    None => {
                        return Err(data_err(
                            lvm,
                            row.line,
                            format!(
                                "channel `{}` (column {col}) is empty; the run format has no missing values",
                                seg.channels[c].name
                            ),
                        ));
                    }
                };
                match *t {
                    Target::Ft(i, k) => ft[i] = val * k,
                    Target::Gauge(i) => gauges[i] = val,
                    Target::Status => {
                        if val < 0.0 || val.fract() != 0.0 || val > u32::MAX as f64 {
                            return Err(data_err(
                                lvm,
                                row.line,
                                format!(
                                    "channel `{}` (column status) is {val}; expected a 32-bit status word",
                                    seg.channels[c].name
                                ),
                            ));
                        }
                        status = Some(val as u32)
                    }
                    Target::Q(k) => q = val * k,
                    Target::Temp(f) => temp = if f { units::degf_to_k(val) } else { units::degc_to_k(val) },
                    Target::Rho => rho = val,
                    Target::V => v = Some(val),
                }
            }
            match opts.stream {
                Stream::Loadcell => w.loadcell(&LoadcellSample {
                    t_s,
                    seq: samples,
                    ft,
                    status,
                    gauges_v: plan.gauges.then_some(gauges),
                })?,
                Stream::Tunnel => {
                    if temp <= 0.0 || rho <= 0.0 {
                        return Err(data_err(
                            lvm,
                            row.line,
                            format!("temperature {temp} K and density {rho} kg/m³ must both be positive"),
                        ));
                    }
                    w.tunnel(&TunnelSample {
                        t_s,
                        seq: Some(samples),
                        q_pa: q,
                        t_k: temp,
                        rho_kgm3: rho,
                        v_ms: v.unwrap_or_else(|| crate::air::speed_from_q(q, rho)),
                    })?
                }
            }
            if row.comment.is_some() && row.comment != last_comment {
                marks.push((t_s, row.comment.clone().unwrap_or_default()));
            }
            last_comment = row.comment.clone();
            samples += 1;
            t_last = t_s;
        }
    }
    if segments == 0 {
        return Err(match opts.segment {
            Some(k) => ImportError::Usage(format!(
                "{}: there is no segment {k}; the file has {seg_no}",
                lvm.display()
            )),
            None => {
                ImportError::Usage(format!("{}: the file has no segments after its header", lvm.display()))
            }
        });
    }
    if samples == 0 {
        return Err(ImportError::Usage(format!("{}: no data rows to import", lvm.display())));
    }
    let t_first = offset_s;
    let rate_hz = rate
        .or_else(|| (samples > 1 && t_last > t_first).then(|| (samples - 1) as f64 / (t_last - t_first)))
        .unwrap_or(match opts.stream {
            Stream::Loadcell => placeholder.loadcell_rate_hz,
            Stream::Tunnel => placeholder.tunnel_rate_hz,
        });
    let started = started.or_else(|| std::fs::metadata(lvm).and_then(|m| m.modified()).ok());
    let started_str = started.map(|s| humantime::format_rfc3339_micros(s).to_string());

    // The meta.
    let rate_key = match opts.stream {
        Stream::Loadcell => "loadcell_rate_hz",
        Stream::Tunnel => "tunnel_rate_hz",
    };
    let source_key = format!("lvm_{}", opts.stream.as_str());
    let source = lvm.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let mut meta = match (base_table, prior) {
        (Some(user), prior) => {
            // The existing run's keys, --run-toml's on top, the rest derived.
            let p = opts.run_toml.clone().unwrap_or_default();
            let mut t = prior.map(|m| m.to_table()).unwrap_or_default();
            let user_rate = user.contains_key(rate_key);
            t.extend(user);
            if !user_rate {
                t.insert(rate_key.into(), rate_hz.into());
            }
            t.entry("format").or_insert_with(|| FORMAT.into());
            t.entry("run_id").or_insert_with(|| run_id.to_string().into());
            t.entry("kind").or_insert_with(|| "model".into());
            t.entry("model").or_insert_with(|| "unknown".into());
            t.entry("alpha_deg").or_insert(0.0.into());
            t.entry("beta_deg").or_insert(0.0.into());
            t.entry("loadcell_rate_hz").or_insert(placeholder.loadcell_rate_hz.into());
            t.entry("tunnel_rate_hz").or_insert(placeholder.tunnel_rate_hz.into());
            if let Some(s) = &started_str {
                t.entry("started_at").or_insert_with(|| s.clone().into());
            }
            let m = RunMeta::from_table(&t, &p)?;
            if m.run_id != run_id {
                return Err(RecordError::Meta {
                    path: p,
                    message: format!("key `run_id` is `{}` but the run's folder is `{run_id}`", m.run_id),
                }
                .into());
            }
            m
        }
        (None, Some(mut m)) => {
            match opts.stream {
                Stream::Loadcell => m.loadcell_rate_hz = rate_hz,
                Stream::Tunnel => m.tunnel_rate_hz = rate_hz,
            }
            m
        }
        (None, None) => {
            let mut m = placeholder.clone();
            if let Some(s) = &started_str {
                m.started_at = s.clone();
            }
            match opts.stream {
                Stream::Loadcell => m.loadcell_rate_hz = rate_hz,
                Stream::Tunnel => m.tunnel_rate_hz = rate_hz,
            }
            m
        }
    };
    let o = &opts.meta;
    if let Some(k) = o.kind {
        meta.kind = k;
    }
    if let Some(m) = &o.model {
        meta.model = m.clone();
    }
    if o.diameter_m.is_some() {
        meta.diameter_m = o.diameter_m;
    }
    if let Some(a) = o.alpha_deg {
        meta.alpha_deg = a;
    }
    if let Some(b) = o.beta_deg {
        meta.beta_deg = b;
    }
    if o.tare_run.is_some() {
        meta.tare_run = o.tare_run.clone();
    }
    meta.extra.insert(source_key, source.clone().into());
    // Validate what will be written as the reader will.
    let meta = RunMeta::from_table(&meta.to_table(), &run_dir.join(RUN_TOML))?;
    w.update_meta(&meta)?;

    // Events: the run's existing log, plus start/stop for a new run, plus marks.
    let (mut events, _) = read_events(&run_dir.join(EVENTS_CSV))?;
    if events.is_empty() {
        events.push(crate::record::EventRow {
            t_s: t_first,
            kind: EventKind::Start,
            detail: format!("imported from LabVIEW file {source}"),
        });
        events.push(crate::record::EventRow { t_s: t_last, kind: EventKind::Stop, detail: String::new() });
    }
    let nmarks = marks.len();
    for (t, c) in marks {
        events.push(crate::record::EventRow { t_s: t, kind: EventKind::Mark, detail: c });
    }
    events.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    events.dedup();
    for e in &events {
        w.event(e.t_s, &e.kind, &e.detail)?;
    }
    w.finish()?;

    std::fs::create_dir_all(run_dir).map_err(|e| RecordError::Io { path: run_dir.to_owned(), source: e })?;
    for name in [opts.stream.file(), EVENTS_CSV, RUN_TOML] {
        let (from, to) = (scratch.join(name), run_dir.join(name));
        std::fs::rename(&from, &to).map_err(|e| RecordError::Io { path: to.clone(), source: e })?;
    }
    let mut warnings: Vec<String> =
        rdr.warnings().iter().map(|w| format!("{}: {w}", lvm.display())).collect();
    unit_warnings.dedup();
    warnings.extend(unit_warnings);
    Ok(ImportSummary {
        written: run_dir.join(opts.stream.file()),
        samples,
        segments,
        t_first_s: t_first,
        t_last_s: t_last,
        rate_hz,
        started_at: meta.started_at.clone(),
        offset_s,
        marks: nmarks,
        warnings,
    })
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

    #[test]
    fn unit_labels_that_contradict_the_column() {
        assert_eq!(unit_mismatch("fx_n", "lbf"), Some("pounds-force"));
        assert_eq!(unit_mismatch("fx_lbf", "Newtons"), Some("newtons"));
        assert_eq!(unit_mismatch("tx_lbfin", "N·m"), Some("newton-metres"));
        assert_eq!(unit_mismatch("t_c", "deg F"), Some("degrees Fahrenheit"));
        assert_eq!(unit_mismatch("q_psf", "Pa"), Some("pascals"));
        for (col, label) in [("fx_lbf", "lbf"), ("tx_lbfin", "in-lb"), ("t_f", "°F"), ("q_pa", "Pa")] {
            assert_eq!(unit_mismatch(col, label), None, "{col} {label}");
        }
        assert_eq!(unit_mismatch("rho_kgm3", "psf"), None, "no unit in the column name to contradict");
        assert_eq!(unit_mismatch("fx_n", "Volts"), None, "an unknown label says nothing");
    }

    #[test]
    fn plans_check_the_columns() {
        let m = |s: &str| parse_map(s).unwrap();
        assert!(plan(Stream::Loadcell, &m("fx_n=a,fy_n=b,fz_n=c,tx_nm=d,ty_nm=e")).is_err());
        let p = plan(
            Stream::Loadcell,
            &m("fx_lbf=a,fy_lbf=b,fz_lbf=c,tx_lbfin=d,ty_lbfin=e,tz_lbfin=f,status=g"),
        )
        .unwrap();
        assert!(p.imperial && p.status && !p.gauges);
        let e = plan(Stream::Tunnel, &m("q_psf=a,q_pa=b,t_c=c,rho_kgm3=d")).err().unwrap().to_string();
        assert!(e.contains("same quantity"), "{e}");
        let e = plan(Stream::Loadcell, &m("fx_n=a,fy_n=b,fz_n=c,tx_nm=d,ty_nm=e,tz_nm=f,g0_v=g"))
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("all six gauge"), "{e}");
    }
}
