//! The run's `run.toml` and event log after an import.
//!
//! `run.toml` is the existing run's, with `--run-toml`'s keys on top and the
//! rest derived (run id from the folder, this stream's rate, `started_at`
//! from the file), then the command line's overrides; it is validated as
//! the reader will read it. The event log keeps the run's existing events,
//! adds `start`/`stop` for a new run and a `mark` per change of the
//! `Comment` column.

use std::path::{Path, PathBuf};

use super::{Format, ImportError, ImportOptions, MetaOverrides, Stream};
use crate::record::{EVENTS_CSV, EventKind, EventRow, FORMAT, RUN_TOML, RecordError, RunMeta, read_events};

/// What the meta is made from.
pub(super) struct MetaSources<'a> {
    /// The options.
    pub opts: &'a ImportOptions,
    /// The run's folder.
    pub run_dir: &'a Path,
    /// Its run id.
    pub run_id: &'a str,
    /// `--run-toml`'s table.
    pub user: Option<toml::Table>,
    /// The existing run's meta.
    pub prior: Option<RunMeta>,
    /// The meta of a new run with nothing known.
    pub placeholder: &'a RunMeta,
    /// This stream's rate, Hz.
    pub rate_hz: f64,
    /// The start the file gives.
    pub started_at: Option<String>,
    /// The source file's name.
    pub source: &'a str,
    /// Its format.
    pub format: Format,
}

impl Stream {
    /// The `run.toml` key of this stream's rate.
    fn rate_key(self) -> &'static str {
        match self {
            Stream::Loadcell => "loadcell_rate_hz",
            Stream::Tunnel => "tunnel_rate_hz",
        }
    }

    /// This stream's rate in `m`, Hz.
    pub(super) fn rate_in(self, m: &RunMeta) -> f64 {
        match self {
            Stream::Loadcell => m.loadcell_rate_hz,
            Stream::Tunnel => m.tunnel_rate_hz,
        }
    }

    /// Set this stream's rate in `m`.
    fn set_rate(self, m: &mut RunMeta, rate_hz: f64) {
        match self {
            Stream::Loadcell => m.loadcell_rate_hz = rate_hz,
            Stream::Tunnel => m.tunnel_rate_hz = rate_hz,
        }
    }
}

/// The TDMS properties sidecar of a stream: (`run.toml` key, file name).
pub(super) fn stream_sidecar(stream: Stream) -> (&'static str, &'static str) {
    crate::record::TDMS_PROPERTIES[match stream {
        Stream::Loadcell => 0,
        Stream::Tunnel => 1,
    }]
}

impl MetaSources<'_> {
    /// The run's meta, validated.
    pub(super) fn meta(mut self) -> Result<RunMeta, ImportError> {
        let stream = self.opts.stream;
        let mut meta = match (self.user.take(), self.prior.take()) {
            (Some(user), prior) => self.merged(user, prior)?,
            (None, Some(mut m)) => {
                stream.set_rate(&mut m, self.rate_hz);
                m
            }
            (None, None) => {
                let mut m = self.placeholder.clone();
                if let Some(s) = &self.started_at {
                    m.started_at = s.clone();
                }
                stream.set_rate(&mut m, self.rate_hz);
                m
            }
        };
        apply_overrides(&mut meta, &self.opts.meta);
        // A stream imported again (--force) from another file or format: the
        // keys the earlier import of this stream left name nothing now.
        for f in [Format::Lvm, Format::Csv, Format::Tdms] {
            meta.extra.remove(&format!("{}_{}", f.key(), stream.as_str()));
        }
        meta.extra.remove(stream_sidecar(stream).0);
        meta.extra.insert(format!("{}_{}", self.format.key(), stream.as_str()), self.source.into());
        // Validate what will be written as the reader will.
        Ok(RunMeta::from_table(&meta.to_table(), &self.run_dir.join(RUN_TOML))?)
    }

    /// The existing run's keys, --run-toml's on top, the rest derived.
    fn merged(&self, user: toml::Table, prior: Option<RunMeta>) -> Result<RunMeta, ImportError> {
        let p = self.opts.run_toml.clone().unwrap_or_default();
        let rate_key = self.opts.stream.rate_key();
        let mut t = prior.map(|m| m.to_table()).unwrap_or_default();
        let user_rate = user.contains_key(rate_key);
        t.extend(user);
        if !user_rate {
            t.insert(rate_key.into(), self.rate_hz.into());
        }
        let ph = self.placeholder;
        t.entry("format").or_insert_with(|| FORMAT.into());
        t.entry("run_id").or_insert_with(|| self.run_id.into());
        t.entry("kind").or_insert_with(|| "model".into());
        t.entry("model").or_insert_with(|| "unknown".into());
        t.entry("alpha_deg").or_insert(0.0.into());
        t.entry("beta_deg").or_insert(0.0.into());
        t.entry("loadcell_rate_hz").or_insert(ph.loadcell_rate_hz.into());
        t.entry("tunnel_rate_hz").or_insert(ph.tunnel_rate_hz.into());
        if let Some(s) = &self.started_at {
            t.entry("started_at").or_insert_with(|| s.clone().into());
        }
        let m = RunMeta::from_table(&t, &p)?;
        if m.run_id != self.run_id {
            let message = format!("key `run_id` is `{}` but the run's folder is `{}`", m.run_id, self.run_id);
            return Err(RecordError::Meta { path: p, message }.into());
        }
        Ok(m)
    }
}

/// The command line's `run.toml` keys, over whatever the meta had.
fn apply_overrides(meta: &mut RunMeta, o: &MetaOverrides) {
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
}

/// The run's event log after the import: its existing events, `start`/`stop`
/// (at `t_first_s`/`t_last_s`) if it had none, and `more` (marks, the bias, …);
/// sorted, repeated events dropped. `origin` is `LabVIEW file x.lvm` or the like.
pub(super) fn events(
    run_dir: &Path,
    origin: &str,
    (t_first_s, t_last_s): (f64, f64),
    more: Vec<EventRow>,
) -> Result<Vec<EventRow>, ImportError> {
    let (mut events, _) = read_events(&run_dir.join(EVENTS_CSV))?;
    if events.is_empty() {
        events.push(EventRow {
            t_s: t_first_s,
            kind: EventKind::Start,
            detail: format!("imported from {origin}"),
        });
        events.push(EventRow { t_s: t_last_s, kind: EventKind::Stop, detail: String::new() });
    }
    events.extend(more);
    events.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    events.dedup();
    Ok(events)
}

/// Read `--run-toml`, if given.
pub(super) fn user_table(run_toml: Option<&PathBuf>) -> Result<Option<toml::Table>, ImportError> {
    let Some(p) = run_toml else { return Ok(None) };
    let text = std::fs::read_to_string(p).map_err(|e| RecordError::Io { path: p.clone(), source: e })?;
    let table = text
        .parse::<toml::Table>()
        .map_err(|e| RecordError::Meta { path: p.clone(), message: format!("not valid TOML: {e}") })?;
    Ok(Some(table))
}
