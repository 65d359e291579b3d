//! One import into a run: [`RunImport`], the core every format adapter fills.
//!
//! An adapter reads its file and tells a [`RunImport`] what it finds; the
//! core does the rest, the same way for every format:
//!
//! 1. [`RunImport::begin`] checks the run folder (its name is the run id), the
//!    map against the stream, refuses a stream the run already has (unless
//!    [`ImportOptions::replace`](super::ImportOptions::replace)), loads the
//!    `.cal` and opens a [`RunWriter`] in a scratch folder;
//! 2. [`RunImport::resolve`] takes the file's channel list and gives, in
//!    the order of [`RunImport::columns`], the index of the channel that feeds
//!    each mapped column (or, with no `--map`, the map the names give); an
//!    unmatched file is refused with the channels found and a `--map` that would work;
//! 3. [`RunImport::align`] takes the file's absolute start, if it has one, and
//!    shifts the stream onto an existing run's clock;
//! 4. [`RunImport::push`] takes each sample: its `t_s` (from
//!    [`RunImport::t_s`], which counts from the first sample and refuses time
//!    going backwards, or the adapter's own) and its values in column order,
//!    in the source's units; the core checks them, scales them to SI,
//!    calibrates gauge volts, and writes;
//! 5. [`RunImport::finish`] writes `run.toml` and the event log, copies the
//!    `.cal`, and renames the stream into the run. Dropping a `RunImport`
//!    unfinished leaves the run as it was.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::SystemTime;

use super::map::{self, ChannelInfo, Plan, Target};
use super::meta::{self, MetaSources};
use super::{BiasChoice, ImportError, ImportOptions, ImportSummary, ImportWarning, Stream};
use crate::calibration::{AXES, BIAS_SECONDS, Bias, Calibration, WindOffBias, bias_samples};
use crate::record::{
    CALIBRATION_CAL, EVENTS_CSV, EventKind, EventRow, LoadcellSample, LoadcellUnits, RUN_TOML, RecordError,
    RunId, RunKind, RunMeta, RunWriter, TunnelSample, WriterOptions,
};
use crate::units;

/// The largest shift onto a run's clock accepted without
/// [`ImportOptions::allow_long_shift`]: one day. Streams of one run start
/// seconds or minutes apart; days mean the wrong file or a wrong clock.
pub(super) const MAX_ALIGN_SHIFT_S: f64 = 86_400.0;

/// The scratch folder an import writes into before renaming into place.
const SCRATCH: &str = ".lvm-import.tmp";

/// The formats wtdaq imports.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// LabVIEW Measurement text files (`.lvm`).
    Lvm,
    /// Text tables: CSV, TSV, semicolon-separated.
    Csv,
    /// LabVIEW TDMS binary files.
    Tdms,
}

impl Format {
    /// `lvm`, `csv`, `tdms`: the subcommand, and the `run.toml` key prefix of the source file's name.
    pub fn key(self) -> &'static str {
        match self {
            Format::Lvm => "lvm",
            Format::Csv => "csv",
            Format::Tdms => "tdms",
        }
    }

    /// What such a file is called in the run's `start` event.
    fn described(self) -> &'static str {
        match self {
            Format::Lvm => "LabVIEW file",
            Format::Csv => "table",
            Format::Tdms => "LabVIEW TDMS file",
        }
    }
}

/// The file an import reads.
#[derive(Debug, Clone, PartialEq)]
pub struct Source {
    /// The file.
    pub path: PathBuf,
    /// Its format.
    pub format: Format,
}

impl Source {
    /// `path`, in `format`.
    pub fn new(path: &Path, format: Format) -> Source {
        Source { path: path.to_owned(), format }
    }
}

/// Where in a source file a sample is, for errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Loc {
    /// A text line, 1-based.
    Line(u64),
    /// A sample of a binary file's channels, 0-based.
    Sample(u64),
}

impl std::fmt::Display for Loc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Loc::Line(n) => write!(f, "line {n}"),
            Loc::Sample(n) => write!(f, "sample {n}"),
        }
    }
}

/// A calibration and the state of its bias.
struct Gauge {
    cal: Arc<Calibration>,
    sha256: String,
    bias: BiasState,
    max_si: [f64; 6],
    /// Open saturation episodes: (t_s, samples).
    saturation: [Option<(f64, u64)>; 6],
}

enum BiasState {
    /// Holding the opening window: (loc, t_s, status, gauges).
    Collecting(Vec<(Loc, f64, Option<u32>, [f64; 6])>),
    /// The bias in use, and how it was taken.
    Ready(Bias),
}

/// One import into one stream of a run. See the module doc for the order of calls.
pub struct RunImport {
    src: Source,
    run_dir: PathBuf,
    scratch: PathBuf,
    existed: bool,
    done: bool,
    opts: ImportOptions,
    map: Vec<(String, String)>,
    plan: Option<Plan>,
    run_id: RunId,
    user: Option<toml::Table>,
    prior: Option<RunMeta>,
    placeholder: RunMeta,
    writer: Option<RunWriter>,
    /// The mapped channels' names, in column order (for errors).
    names: Vec<String>,
    gauge: Option<Gauge>,
    rate_hz: Option<f64>,
    run_start: Option<(SystemTime, String)>,
    started: Option<SystemTime>,
    offset_s: f64,
    x0: Option<f64>,
    last_x: f64,
    samples: u64,
    t_first: f64,
    t_last: f64,
    events: Vec<EventRow>,
    marks: usize,
    bias_note: Option<String>,
    bias_meta: Vec<(String, toml::Value)>,
    /// Files the adapter keeps beside the stream: (run.toml key, file name, bytes).
    kept: Vec<(String, String, Vec<u8>)>,
    warnings: Vec<ImportWarning>,
}

/// The run id: the run folder's name, which must be a valid run id.
fn run_id_of(run_dir: &Path) -> Result<RunId, ImportError> {
    RunId::parse(&run_dir.file_name().unwrap_or_default().to_string_lossy()).map_err(|e| {
        ImportError::Usage(format!(
            "{}: a run folder's name is its run_id and must be {}",
            run_dir.display(),
            e.expected()
        ))
    })
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ImportError + '_ {
    move |e| RecordError::Io { path: path.to_owned(), source: e }.into()
}

fn diff_s(a: SystemTime, b: SystemTime) -> f64 {
    match a.duration_since(b) {
        Ok(d) => d.as_secs_f64(),
        Err(e) => -e.duration().as_secs_f64(),
    }
}

impl RunImport {
    /// Start importing `src` as stream `opts.stream` of the run in `run_dir`.
    pub fn begin(src: Source, run_dir: &Path, opts: &ImportOptions) -> Result<RunImport, ImportError> {
        let run_id = run_id_of(run_dir)?;
        let calibrated = opts.gauge.is_some();
        let plan =
            if opts.map.is_empty() { None } else { Some(map::plan(opts.stream, &opts.map, calibrated)?) };
        let target = run_dir.join(opts.stream.file());
        if !opts.replace && std::fs::symlink_metadata(&target).is_ok() {
            return Err(ImportError::Usage(format!(
                "{} already exists: the run has a {} stream; nothing was changed (pass --force to replace it)",
                target.display(),
                opts.stream.as_str()
            )));
        }
        let gauge = match &opts.gauge {
            None => None,
            Some(g) => {
                let bytes = std::fs::read(&g.cal).map_err(|e| crate::calibration::CalError {
                    path: g.cal.clone(),
                    message: format!("cannot read: {e}"),
                })?;
                let text = String::from_utf8_lossy(&bytes);
                let cal = Calibration::parse(&text, &g.cal)?;
                let bias = match g.bias {
                    BiasChoice::Start => BiasState::Collecting(Vec::new()),
                    BiasChoice::Given(v) => BiasState::Ready(cal.bias_from(v, None)),
                };
                Some(Gauge {
                    max_si: cal.max_si(),
                    cal: Arc::new(cal),
                    sha256: crate::digest::sha256_hex(&bytes),
                    bias,
                    saturation: [None; 6],
                })
            }
        };
        let user = meta::user_table(opts.run_toml.as_ref())?;
        let prior = if run_dir.join(RUN_TOML).is_file() { Some(RunMeta::load(run_dir)?) } else { None };
        let run_start = prior
            .as_ref()
            .filter(|_| opts.align)
            .and_then(|p| Some((humantime::parse_rfc3339_weak(&p.started_at).ok()?, p.started_at.clone())));
        let placeholder = RunMeta::new(run_id.clone(), RunKind::Model, "unknown");
        Ok(RunImport {
            scratch: run_dir.join(SCRATCH),
            existed: run_dir.exists(),
            run_dir: run_dir.to_owned(),
            src,
            done: false,
            map: opts.map.clone(),
            opts: opts.clone(),
            plan,
            run_id,
            user,
            prior,
            placeholder,
            writer: None,
            names: Vec::new(),
            gauge,
            rate_hz: None,
            run_start,
            started: None,
            offset_s: 0.0,
            x0: None,
            last_x: f64::NEG_INFINITY,
            samples: 0,
            t_first: 0.0,
            t_last: 0.0,
            events: Vec::new(),
            marks: 0,
            bias_note: None,
            bias_meta: Vec::new(),
            kept: Vec::new(),
            warnings: Vec::new(),
        })
    }

    /// The file being imported.
    pub fn path(&self) -> &Path {
        &self.src.path
    }

    /// The options.
    pub fn options(&self) -> &ImportOptions {
        &self.opts
    }

    /// The map in use: the options', or the one the names gave ([`RunImport::resolve`]).
    pub fn map(&self) -> &[(String, String)] {
        &self.map
    }

    /// The run columns in the order [`RunImport::push`] takes their values
    /// (known once the map is: from the options, or after [`RunImport::resolve`]).
    pub fn columns(&self) -> impl Iterator<Item = &str> {
        self.plan.iter().flat_map(|p| p.targets.iter().map(|(c, _)| c.as_str()))
    }

    /// The channels the map names, or (with no `--map`) that name
    /// themselves, among `channels` (skipping `time`, the time channel):
    /// each column's channel index, in column order. Unit labels that
    /// contradict their column are warned of. Refused, with the channels
    /// found and a `--map` that would work, if they cannot be matched.
    pub fn resolve(
        &mut self,
        channels: &[ChannelInfo],
        time: Option<usize>,
    ) -> Result<Vec<usize>, ImportError> {
        let calibrated = self.gauge.is_some();
        let stream = self.opts.stream;
        let refuse = |why: String| {
            let hint = match map::suggest(stream, channels, time, calibrated) {
                Some(m) => format!("; a --map that would work: --map {m}"),
                None => " (too few channels for a stream)".into(),
            };
            ImportError::Usage(format!(
                "{}: {why}. The channels found: {}{hint}",
                self.src.path.display(),
                map::found(channels)
            ))
        };
        if self.plan.is_none() {
            let auto = map::auto_map(stream, channels, time);
            let auto: Vec<_> = if calibrated {
                auto.into_iter().filter(|(c, _)| !matches!(c.as_bytes().first(), Some(b'f' | b't'))).collect()
            } else {
                auto
            };
            if auto.is_empty() {
                return Err(refuse(format!("no channel name says which {} column it is", stream.as_str())));
            }
            let p = map::plan(stream, &auto, calibrated).map_err(|e| {
                refuse(format!("the names alone do not make a {} stream ({e})", stream.as_str()))
            })?;
            self.plan = Some(p);
            self.map = auto;
        }
        let mut out = Vec::with_capacity(self.map.len());
        for (col, source) in &self.map {
            let k = map::find_channel(channels, source)
                .map_err(|e| refuse(format!("--map {col}={source}: {e}")))?;
            if let Some(label) = channels[k].unit.as_ref().or(map::split_unit(&channels[k].name).1.as_ref())
                && let Some(m) = map::unit_mismatch(col, label)
            {
                let w = ImportWarning::UnitLabel {
                    file: self.src.path.clone(),
                    segment: 0,
                    channel: channels[k].name.clone(),
                    label: label.clone(),
                    label_unit: m,
                    column: col.clone(),
                };
                if !self.warnings.contains(&w) {
                    self.warnings.push(w);
                }
            }
            out.push(k);
        }
        self.names = out.iter().map(|&k| channels[k].name.clone()).collect();
        Ok(out)
    }

    /// Set the names of the mapped channels, in column order, for errors
    /// (adapters that resolve channels themselves, as LVM does per segment).
    pub fn set_names(&mut self, names: Vec<String>) {
        self.names = names;
    }

    /// The stream's rate, when the file states it (LVM `Delta_X`, a TDMS
    /// `wf_increment`, `--rate`): written to `run.toml`, and the size of the
    /// bias window, as acquisition's. Without it the rate is the samples' mean.
    pub fn set_rate(&mut self, rate_hz: f64) {
        if rate_hz.is_finite() && rate_hz > 0.0 {
            self.rate_hz = Some(rate_hz);
        }
    }

    /// The file's start (of its first sample), if it gives one: the run's
    /// `started_at` for a new run; for an existing run, the stream is shifted
    /// by the difference onto the run's clock. Call before the first sample.
    pub fn align(&mut self, started: Option<SystemTime>) -> Result<(), ImportError> {
        self.started = started;
        let (Some(s), Some((run_start, run_started_at))) = (started, &self.run_start) else {
            return Ok(());
        };
        let offset_s = diff_s(s, *run_start);
        let usage = |m: String| ImportError::Usage(format!("{}: {m}", self.src.path.display()));
        if offset_s < -1e-3 {
            return Err(usage(format!(
                "this recording starts {:.3} s before the run's started_at ({run_started_at}); import the earlier stream first, or pass --no-align",
                -offset_s,
            )));
        }
        // started_at keeps microseconds: a hair early is the same start.
        let offset_s = offset_s.max(0.0);
        if offset_s > MAX_ALIGN_SHIFT_S && !self.opts.allow_long_shift {
            return Err(usage(format!(
                "this recording starts {offset_s:.0} s ({:.1} days) after the run's started_at ({run_started_at}); that is not one run. Check the file and --utc-offset, pass --no-align to start it at 0, or --allow-long-shift to shift it anyway",
                offset_s / 86_400.0,
            )));
        }
        self.offset_s = offset_s;
        Ok(())
    }

    /// The shift onto the run's clock, s (0 until [`RunImport::align`] finds one).
    pub fn offset_s(&self) -> f64 {
        self.offset_s
    }

    /// `t_s` of a sample whose time in the file is `x_s` (any origin, s):
    /// counted from the first sample, on the run's clock. Refused if time goes backwards.
    pub fn t_s(&mut self, at: Loc, x_s: f64) -> Result<f64, ImportError> {
        check_time(x_s, self.last_x).map_err(|e| self.at(at, e.to_string()))?;
        self.last_x = x_s;
        let x0 = *self.x0.get_or_insert(x_s);
        Ok(x_s - x0 + self.offset_s)
    }

    /// An error at `at` of the file.
    pub fn at(&self, at: Loc, message: impl Into<String>) -> ImportError {
        ImportError::At { path: self.src.path.clone(), at, message: message.into() }
    }

    /// Note a warning of the reader's.
    pub fn warn(&mut self, w: ImportWarning) {
        self.warnings.push(w);
    }

    /// Keep `bytes` in the run as the file `name` (a plain file name), named in
    /// `run.toml` by `key` (`key = "name"`), written with the stream and
    /// renamed into place with it (so a failed import leaves no such file).
    /// An existing file of that name is replaced: it belongs to the stream.
    pub fn keep_file(&mut self, key: &str, name: &str, bytes: Vec<u8>) {
        self.kept.retain(|(k, _, _)| k != key);
        self.kept.push((key.to_owned(), name.to_owned(), bytes));
    }

    /// A `mark` event at `t_s` (a comment the file carries).
    pub fn mark(&mut self, t_s: f64, text: String) {
        self.events.push(EventRow { t_s, kind: EventKind::Mark, detail: text });
        self.marks += 1;
    }

    fn writer(&mut self) -> Result<&mut RunWriter, ImportError> {
        if self.writer.is_none() {
            let Some(plan) = &self.plan else {
                return Err(ImportError::Usage(
                    "the channels were not resolved before the first sample".into(),
                ));
            };
            let _ = std::fs::remove_dir_all(&self.scratch);
            let wopts = WriterOptions {
                units: if plan.imperial { LoadcellUnits::Imperial } else { LoadcellUnits::Si },
                status: plan.status,
                gauges: plan.gauges,
            };
            self.writer = Some(RunWriter::create(&self.scratch, &self.placeholder, wopts)?);
        }
        Ok(self.writer.as_mut().expect("just created"))
    }

    /// One sample at `at` of the file: its `t_s` and the mapped columns'
    /// values in [`RunImport::columns`] order, in the source's units
    /// (`None`: the field is empty, which is refused).
    pub fn push(&mut self, at: Loc, t_s: f64, values: &[Option<f64>]) -> Result<(), ImportError> {
        self.writer()?;
        let plan = self.plan.as_ref().expect("a writer means a plan");
        let mut v = Values::default();
        convert(plan, &self.names, values, &mut v).map_err(|e| self.at(at, e.to_string()))?;
        if self.samples == 0 {
            self.t_first = t_s;
        }
        self.samples += 1;
        self.t_last = t_s;
        let seq = self.samples - 1;
        match self.opts.stream {
            Stream::Loadcell if self.gauge.is_some() => self.gauge_sample(at, t_s, v.status, v.gauges_v),
            Stream::Loadcell => {
                let s = loadcell_sample(plan, t_s, seq, &v);
                Ok(self.writer()?.loadcell(&s)?)
            }
            Stream::Tunnel => {
                let s = tunnel_sample(t_s, seq, &v).map_err(|e| self.at(at, e.to_string()))?;
                Ok(self.writer()?.tunnel(&s)?)
            }
        }
    }

    /// A [`LineMaker`] for this import: for adapters that format chunks of a large file on several
    /// threads and hand the lines over with [`RunImport::push_lines`]. Not
    /// for gauge volts through a `.cal` (the bias window and saturation
    /// episodes run through the samples in order): `None` then.
    pub fn line_maker(&mut self) -> Result<Option<LineMaker>, ImportError> {
        if self.gauge.is_some() {
            return Ok(None);
        }
        let wopts = self.writer()?.options();
        let plan = self.plan.clone().expect("a writer means a plan");
        Ok(Some(LineMaker {
            path: self.src.path.clone(),
            plan,
            names: self.names.clone(),
            stream: self.opts.stream,
            wopts,
            offset_s: self.offset_s,
        }))
    }

    /// Forget every sample pushed so far (an adapter starting the file again
    /// another way): the stream is written afresh from the next sample.
    pub fn discard_samples(&mut self) {
        self.writer = None;
        let _ = std::fs::remove_dir_all(&self.scratch);
        (self.samples, self.t_first, self.t_last) = (0, 0.0, 0.0);
        (self.x0, self.last_x) = (None, f64::NEG_INFINITY);
    }

    /// Append `n` lines made by this import's [`LineMaker`], in file order:
    /// samples `t_s` `t_first_s` … `t_last_s`, the last at `last_x_s` in the
    /// file. The first line's time must have been checked with
    /// [`RunImport::t_s`] (which refuses time going backwards across chunks).
    pub fn push_lines(
        &mut self,
        lines: &[u8],
        n: u64,
        (t_first_s, t_last_s): (f64, f64),
        last_x_s: f64,
    ) -> Result<(), ImportError> {
        if n == 0 {
            return Ok(());
        }
        let tunnel = self.opts.stream == Stream::Tunnel;
        self.writer()?.append_lines(tunnel, lines, n)?;
        if self.samples == 0 {
            self.t_first = t_first_s;
        }
        self.samples += n;
        self.t_last = t_last_s;
        self.last_x = last_x_s;
        Ok(())
    }

    /// Columns of samples, as binary formats read them: `x_s[i]` is sample
    /// `first + i`'s time in the file (s, any origin), `columns[c][i]` its
    /// value of column c (in [`RunImport::columns`] order).
    pub fn push_columns(&mut self, first: u64, x_s: &[f64], columns: &[&[f64]]) -> Result<(), ImportError> {
        let mut row = vec![None; columns.len()];
        for (i, &x) in x_s.iter().enumerate() {
            let at = Loc::Sample(first + i as u64);
            for (c, col) in columns.iter().enumerate() {
                row[c] = col.get(i).copied();
            }
            let t = self.t_s(at, x)?;
            self.push(at, t, &row)?;
        }
        Ok(())
    }

    /// A gauge sample: held for the bias window, or calibrated and written.
    fn gauge_sample(
        &mut self,
        at: Loc,
        t_s: f64,
        status: Option<u32>,
        g: [f64; 6],
    ) -> Result<(), ImportError> {
        let rate = self.rate_hz;
        let t_first = self.t_first;
        let gauge = self.gauge.as_mut().expect("a gauge sample has a calibration");
        match &mut gauge.bias {
            BiasState::Ready(b) => {
                let b = *b;
                self.calibrated(at, t_s, status, g, &b)
            }
            BiasState::Collecting(held) => {
                let full = match rate {
                    Some(r) => held.len() >= bias_samples(r),
                    None => t_s - t_first >= BIAS_SECONDS - 1e-9,
                };
                if full {
                    let b = self.finish_bias(false)?;
                    self.calibrated(at, t_s, status, g, &b)
                } else {
                    held.push((at, t_s, status, g));
                    Ok(())
                }
            }
        }
    }

    /// Average the held window into the bias, note it, and write the held samples.
    fn finish_bias(&mut self, short: bool) -> Result<Bias, ImportError> {
        let gauge = self.gauge.as_mut().expect("a bias has a calibration");
        let BiasState::Collecting(held) = &mut gauge.bias else {
            return Err(ImportError::Usage("the bias was taken twice".into()));
        };
        let held = std::mem::take(held);
        let cal = gauge.cal.clone();
        let Some(w) = WindOffBias::of(&cal, held.iter().map(|h| (&h.3, None))) else {
            return Err(ImportError::Usage(format!(
                "{}: no gauge samples to take a bias from",
                self.src.path.display()
            )));
        };
        gauge.bias = BiasState::Ready(w.bias);
        let (t0, t1) = (held.first().map_or(0.0, |h| h.1), held.last().map_or(0.0, |h| h.1));
        self.events.push(EventRow { t_s: t0, kind: EventKind::Bias, detail: w.describe(short) });
        self.bias_note = Some(format!(
            "start: mean of the {} samples of the opening wind-off window, t_s {t0:.6} … {t1:.6} s",
            w.samples
        ));
        self.bias_meta = vec![
            ("bias".into(), "start".into()),
            ("bias_gauges_v".into(), toml::Value::Array(w.mean_v.iter().map(|v| (*v).into()).collect())),
            ("bias_samples".into(), (w.samples as i64).into()),
            ("bias_window_s".into(), toml::Value::Array(vec![t0.into(), t1.into()])),
        ];
        for (at, t, status, g) in held {
            self.calibrated(at, t, status, g, &w.bias)?;
        }
        Ok(w.bias)
    }

    /// Calibrate gauge volts `g` with bias `b` and write the sample.
    fn calibrated(
        &mut self,
        at: Loc,
        t_s: f64,
        status: Option<u32>,
        g: [f64; 6],
        b: &Bias,
    ) -> Result<(), ImportError> {
        let gauge = self.gauge.as_mut().expect("a calibrated sample has a calibration");
        let ft = gauge.cal.convert(&g, None, b);
        if let Some(i) = ft.iter().position(|v| !v.is_finite()) {
            return Err(self.at(at, format!("calibrated {} is not a finite number", AXES[i])));
        }
        let mut ended = Vec::new();
        for i in 0..6 {
            let sat = ft[i].abs() >= gauge.max_si[i];
            match (&mut gauge.saturation[i], sat) {
                (Some((_, n)), true) => *n += 1,
                (s @ None, true) => *s = Some((t_s, 1)),
                (s @ Some(_), false) => ended.extend(s.take().map(|e| (i, e))),
                (None, false) => {}
            }
        }
        for (i, e) in ended {
            self.saturation_event(i, e);
        }
        let seq = self.writer.as_ref().map_or(0, |w| w.samples().0);
        let s = LoadcellSample { t_s, seq, ft, status, gauges_v: Some(g) };
        Ok(self.writer()?.loadcell(&s)?)
    }

    fn saturation_event(&mut self, i: usize, (t0, n): (f64, u64)) {
        let Some(g) = &self.gauge else { return };
        let unit = if i < 3 { "N" } else { "N·m" };
        let detail =
            format!("{} at or beyond its rated load ({} {unit}) for {n} samples", AXES[i], g.max_si[i]);
        self.warnings.push(ImportWarning::Note {
            file: self.src.path.clone(),
            message: format!("t_s {t0:.6} s: {detail}"),
        });
        self.events.push(EventRow { t_s: t0, kind: EventKind::Saturation, detail });
    }

    /// Finish: `run.toml`, events, the `.cal`, and the stream renamed into the run.
    /// `segments` is how many segments (or groups) were read (1 for a plain table).
    pub fn finish(mut self, segments: usize) -> Result<ImportSummary, ImportError> {
        if self.samples == 0 {
            return Err(ImportError::Usage(format!("{}: no data rows to import", self.src.path.display())));
        }
        if matches!(self.gauge.as_ref().map(|g| &g.bias), Some(BiasState::Collecting(_))) {
            self.finish_bias(true)?;
        }
        if let Some(g) = self.gauge.as_mut() {
            let open: Vec<_> = (0..6).filter_map(|i| g.saturation[i].take().map(|e| (i, e))).collect();
            for (i, e) in open {
                self.saturation_event(i, e);
            }
        }
        let (t_first, t_last, n) = (self.t_first, self.t_last, self.samples);
        let rate_hz = self
            .rate_hz
            .or_else(|| (n > 1 && t_last > t_first).then(|| (n - 1) as f64 / (t_last - t_first)))
            .unwrap_or(self.opts.stream.rate_in(&self.placeholder));
        let started =
            self.started.or_else(|| std::fs::metadata(&self.src.path).and_then(|m| m.modified()).ok());
        let source = self.src.path.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        let mut meta = MetaSources {
            opts: &self.opts,
            run_dir: &self.run_dir,
            run_id: &self.run_id,
            user: self.user.take(),
            prior: self.prior.take(),
            placeholder: &self.placeholder,
            rate_hz,
            started_at: started.map(|s| humantime::format_rfc3339_micros(s).to_string()),
            source: &source,
            format: self.src.format,
        }
        .meta()?;
        let kept_cal = self.keep_calibration(&mut meta)?;
        let kept = std::mem::take(&mut self.kept);
        for (key, name, bytes) in &kept {
            let path = self.scratch.join(name);
            std::fs::write(&path, bytes).map_err(io(&path))?;
            meta.extra.insert(key.clone(), name.clone().into());
        }
        let origin = format!("{} {source}", self.src.format.described());
        let events =
            meta::events(&self.run_dir, &origin, (t_first, t_last), std::mem::take(&mut self.events))?;
        let w = self.writer.as_mut().expect("a sample was written");
        w.update_meta(&meta)?;
        for e in events {
            w.event(e.t_s, &e.kind, &e.detail)?;
        }
        self.writer.take().expect("a sample was written").finish()?;
        let stream = self.opts.stream;
        std::fs::create_dir_all(&self.run_dir).map_err(io(&self.run_dir))?;
        let mut names = vec![stream.file(), EVENTS_CSV, RUN_TOML];
        if kept_cal {
            names.push(CALIBRATION_CAL);
        }
        names.extend(kept.iter().map(|(_, name, _)| name.as_str()));
        for name in names {
            let (from, to) = (self.scratch.join(name), self.run_dir.join(name));
            std::fs::rename(&from, &to).map_err(io(&to))?;
        }
        // An earlier import's sidecar for this stream that this one does not
        // replace belongs to a file the stream no longer comes from.
        let (_, sidecar) = meta::stream_sidecar(stream);
        if !kept.iter().any(|(_, name, _)| name == sidecar) {
            let old = self.run_dir.join(sidecar);
            if old.is_file() {
                std::fs::remove_file(&old).map_err(io(&old))?;
            }
        }
        self.done = true;
        Ok(ImportSummary {
            written: self.run_dir.join(stream.file()),
            samples: n,
            segments,
            t_first_s: t_first,
            t_last_s: t_last,
            rate_hz,
            started_at: meta.started_at.clone(),
            offset_s: self.offset_s,
            marks: self.marks,
            bias: self.bias_note.take(),
            warnings: std::mem::take(&mut self.warnings),
        })
    }

    /// Copy the `.cal` into the scratch folder and name it in `meta`; true if copied.
    /// A run that already keeps a different `.cal` is refused unless replacing.
    fn keep_calibration(&mut self, meta: &mut RunMeta) -> Result<bool, ImportError> {
        let (Some(g), Some(opts)) = (&self.gauge, &self.opts.gauge) else { return Ok(false) };
        let existing = self.run_dir.join(CALIBRATION_CAL);
        if let Ok(bytes) = std::fs::read(&existing)
            && crate::digest::sha256_hex(&bytes) != g.sha256
            && !self.opts.replace
        {
            return Err(ImportError::Usage(format!(
                "{} already exists and differs from {}: the run was recorded with another calibration; nothing was changed (pass --force to replace it)",
                existing.display(),
                opts.cal.display()
            )));
        }
        let copy = self.scratch.join(CALIBRATION_CAL);
        std::fs::copy(&opts.cal, &copy).map_err(io(&copy))?;
        meta.calibration = Some(CALIBRATION_CAL.into());
        meta.extra.insert("calibration_source".into(), opts.cal.to_string_lossy().into_owned().into());
        meta.extra.insert("calibration_sha256".into(), g.sha256.clone().into());
        let bias_meta = match opts.bias {
            BiasChoice::Start => std::mem::take(&mut self.bias_meta),
            BiasChoice::Given(v) => {
                self.bias_note = Some(format!("given: [{}] V", v.map(|x| format!("{x}")).join(", ")));
                vec![
                    ("bias".into(), "given".into()),
                    ("bias_gauges_v".into(), toml::Value::Array(v.iter().map(|x| (*x).into()).collect())),
                ]
            }
        };
        for (k, v) in bias_meta {
            meta.extra.insert(k, v);
        }
        Ok(true)
    }
}

impl Drop for RunImport {
    fn drop(&mut self) {
        drop(self.writer.take());
        let _ = std::fs::remove_dir_all(&self.scratch);
        if !self.done && !self.existed {
            // Only if empty: a folder this import created and left nothing in.
            let _ = std::fs::remove_dir(&self.run_dir);
        }
    }
}

/// Turns one sample of a file into its line of the stream's CSV, with the
/// checks and conversions of [`RunImport::push`] and [`RunImport::t_s`]
/// (the same functions, in the same order, so an error is the same error):
/// what threads formatting chunks of one large file share. Made by
/// [`RunImport::line_maker`].
#[derive(Debug, Clone)]
pub struct LineMaker {
    path: PathBuf,
    plan: Plan,
    names: Vec<String>,
    stream: Stream,
    wopts: WriterOptions,
    offset_s: f64,
}

impl LineMaker {
    /// Append the line of sample `seq` to `out` and return its `t_s`: the
    /// sample at `at` of the file, its time `x_s` in the file, after a
    /// sample at `last_x_s` (−∞ for none), in a file whose first sample is
    /// at `x0_s`; its values in [`RunImport::columns`] order.
    pub fn line(
        &self,
        at: Loc,
        (x_s, last_x_s, x0_s): (f64, f64, f64),
        seq: u64,
        values: &[Option<f64>],
        out: &mut Vec<u8>,
    ) -> Result<f64, ImportError> {
        let err = |e: SampleError| ImportError::At { path: self.path.clone(), at, message: e.to_string() };
        check_time(x_s, last_x_s).map_err(err)?;
        let t_s = x_s - x0_s + self.offset_s;
        let mut v = Values::default();
        convert(&self.plan, &self.names, values, &mut v).map_err(err)?;
        match self.stream {
            Stream::Loadcell => {
                crate::record::format_loadcell(out, &loadcell_sample(&self.plan, t_s, seq, &v), &self.wopts)
            }
            Stream::Tunnel => {
                crate::record::format_tunnel(out, &tunnel_sample(t_s, seq, &v).map_err(err)?, seq)
            }
        }
        Ok(t_s)
    }
}

/// Why a sample is refused: the message of an [`ImportError::At`].
#[derive(Debug, thiserror::Error)]
enum SampleError {
    /// The time is NaN or infinite.
    #[error("the time is {0}; expected a finite number of seconds")]
    TimeNotFinite(f64),
    /// The time is before the previous sample's.
    #[error("time goes backwards: {x_s} s after {last_x_s} s")]
    Backwards { x_s: f64, last_x_s: f64 },
    /// A channel's value cannot be imported.
    #[error("channel `{name}` (column {column}) is {what}")]
    Channel { name: String, column: String, what: String },
    /// A tunnel sample's temperature or density is not positive.
    #[error("temperature {t_k} K and density {rho_kgm3} kg/m³ must both be positive")]
    NotPositive { t_k: f64, rho_kgm3: f64 },
}

/// A sample's time in the file, `x_s`, after one at `last_x_s`: finite, and not earlier.
fn check_time(x_s: f64, last_x_s: f64) -> Result<(), SampleError> {
    if !x_s.is_finite() {
        return Err(SampleError::TimeNotFinite(x_s));
    }
    if x_s < last_x_s {
        return Err(SampleError::Backwards { x_s, last_x_s });
    }
    Ok(())
}

/// The mapped values (in [`RunImport::columns`] order, named `names` for
/// errors), checked and in SI, into `out` (filled in place: returned by
/// value, its 150 bytes were copied out by a `memcpy` call for every row).
#[inline]
fn convert(
    plan: &Plan,
    names: &[String],
    values: &[Option<f64>],
    out: &mut Values,
) -> Result<(), SampleError> {
    for (i, (col, t)) in plan.targets.iter().enumerate() {
        let name = names.get(i).map_or(col.as_str(), |s| s.as_str());
        let channel = |column: &str, what: String| SampleError::Channel {
            name: name.to_owned(),
            column: column.to_owned(),
            what,
        };
        let bad = |what: String| channel(col, what);
        let val = match values.get(i).copied().flatten() {
            Some(v) if v.is_finite() => v,
            Some(v) => return Err(bad(format!("{v}; the run format needs finite numbers"))),
            None => return Err(bad("empty; the run format has no missing values".into())),
        };
        match *t {
            Target::Ft(i, k) => out.ft[i] = val * k,
            Target::Gauge(i) => out.gauges_v[i] = val,
            Target::Status => {
                if val < 0.0 || val.fract() != 0.0 || val > u32::MAX as f64 {
                    return Err(channel("status", format!("{val}; expected a 32-bit status word")));
                }
                out.status = Some(val as u32)
            }
            Target::Q(k) => out.q_pa = val * k,
            Target::Temp(f) => out.t_k = if f { units::degf_to_k(val) } else { units::degc_to_k(val) },
            Target::Rho => out.rho_kgm3 = val,
            Target::V => out.v_ms = Some(val),
        }
    }
    Ok(())
}

/// The load-cell sample of converted values (gauge volts kept when mapped).
fn loadcell_sample(plan: &Plan, t_s: f64, seq: u64, v: &Values) -> LoadcellSample {
    LoadcellSample { t_s, seq, ft: v.ft, status: v.status, gauges_v: plan.gauges.then_some(v.gauges_v) }
}

/// The tunnel sample of converted values: temperature and density must be positive.
fn tunnel_sample(t_s: f64, seq: u64, v: &Values) -> Result<TunnelSample, SampleError> {
    if v.t_k <= 0.0 || v.rho_kgm3 <= 0.0 {
        return Err(SampleError::NotPositive { t_k: v.t_k, rho_kgm3: v.rho_kgm3 });
    }
    Ok(TunnelSample {
        t_s,
        seq: Some(seq),
        q_pa: v.q_pa,
        t_k: v.t_k,
        rho_kgm3: v.rho_kgm3,
        v_ms: v.v_ms.unwrap_or_else(|| crate::air::speed_from_q(v.q_pa, v.rho_kgm3)),
    })
}

/// The mapped quantities of one sample, in SI.
#[derive(Debug, Default)]
struct Values {
    ft: [f64; 6],
    gauges_v: [f64; 6],
    status: Option<u32>,
    q_pa: f64,
    t_k: f64,
    rho_kgm3: f64,
    v_ms: Option<f64>,
}
