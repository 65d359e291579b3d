//! `replay:PATH?speed=X`: a recorded run played back through the live pipeline.
//!
//! The run's `loadcell.csv` or `tunnel.csv` is read with the ordinary
//! streaming readers and handed over sample by sample at the pace of its own
//! `t_s` divided by `speed` (`speed=1`, the default, is real time;
//! `speed=max` as fast as the pipeline takes them, with back-pressure
//! instead of drops). The samples keep their recorded `seq`, so the new
//! recording's clock spaces them exactly as the original's, and gaps in the
//! original stay gaps. The stream ends with the file; the daemon then stops
//! the run.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use super::source::{Note, OpenError, Reading, Source, SourceError};
use super::stream::StreamKind;
use crate::protocol::tunnel_text::TunnelLine;
use crate::record::{LOADCELL_CSV, LoadcellReader, LoadcellSample, RunMeta, TUNNEL_CSV, TunnelReader};

enum Reader {
    Loadcell(LoadcellReader),
    Tunnel(TunnelReader),
}

/// Plays back one stream of a recorded run.
pub(super) struct ReplaySource {
    dir: PathBuf,
    kind: StreamKind,
    /// `None` = as fast as possible.
    speed: Option<f64>,
    reader: Option<Reader>,
    peeked: Option<(f64, Reading)>,
    start: Option<(Instant, f64)>,
    row: u64,
    describe: String,
    done: bool,
    /// Whether the loadcell file has status and gauge columns.
    pub has_status: bool,
    /// Whether the loadcell file records gauge volts.
    pub has_gauges: bool,
    /// The recorded run's meta.
    pub meta: RunMeta,
    /// Recorded `t_s` of the stream's first sample: the new recording keeps it.
    pub first_t_s: Option<f64>,
}

impl ReplaySource {
    /// The run in `dir` played at `speed` (`None`: as fast as it goes), for
    /// one of the run's streams; `describe` is its address as given.
    pub(super) fn new(
        dir: &Path,
        speed: Option<f64>,
        kind: StreamKind,
        describe: String,
    ) -> Result<ReplaySource, OpenError> {
        let dir = dir.to_path_buf();
        let meta = RunMeta::load(&dir)?;
        let mut r = ReplaySource {
            dir,
            kind,
            speed,
            reader: None,
            peeked: None,
            start: None,
            row: 0,
            describe,
            done: false,
            has_status: false,
            has_gauges: false,
            meta,
            first_t_s: None,
        };
        r.open()?;
        // Peek at the first sample for its time; it is handed over first.
        r.peeked = r.next()?;
        r.first_t_s = r.peeked.as_ref().map(|(t, _)| *t);
        Ok(r)
    }

    /// The nominal rate of the replayed stream.
    pub(super) fn rate_hz(&self) -> f64 {
        match self.kind {
            StreamKind::Loadcell => self.meta.loadcell_rate_hz,
            StreamKind::Tunnel => self.meta.tunnel_rate_hz,
        }
    }

    fn open(&mut self) -> Result<(), SourceError> {
        let fatal = |e: crate::record::RecordError| SourceError::Fatal(format!("replay: {e}"));
        self.reader = Some(match self.kind {
            StreamKind::Loadcell => {
                let r = LoadcellReader::open(&self.dir.join(LOADCELL_CSV)).map_err(fatal)?;
                self.has_status = r.has_status();
                self.has_gauges = r.has_gauges();
                Reader::Loadcell(r)
            }
            StreamKind::Tunnel => {
                Reader::Tunnel(TunnelReader::open(&self.dir.join(TUNNEL_CSV)).map_err(fatal)?)
            }
        });
        Ok(())
    }

    fn next(&mut self) -> Result<Option<(f64, Reading)>, SourceError> {
        if let Some(p) = self.peeked.take() {
            return Ok(Some(p));
        }
        let fatal = |e: crate::record::RecordError| SourceError::Fatal(format!("replay: {e}"));
        let row = self.row;
        self.row += 1;
        Ok(match self.reader.as_mut() {
            None => None,
            Some(Reader::Loadcell(r)) => r.next_sample().map_err(fatal)?.map(|s: LoadcellSample| {
                (s.t_s, Reading::Ft { seq: s.seq, ft_si: s.ft, status: s.status, gauges_v: s.gauges_v })
            }),
            Some(Reader::Tunnel(r)) => r.next_sample().map_err(fatal)?.map(|s| {
                (
                    s.t_s,
                    Reading::Tunnel(TunnelLine {
                        seq: s.seq.unwrap_or(row),
                        q_pa: s.q_pa,
                        t_k: s.t_k,
                        rho_kgm3: s.rho_kgm3,
                        v_ms: s.v_ms,
                    }),
                )
            }),
        })
    }

    fn warnings(&self) -> Vec<String> {
        match &self.reader {
            Some(Reader::Loadcell(r)) => r.warnings().iter().map(|w| w.to_string()).collect(),
            Some(Reader::Tunnel(r)) => r.warnings().iter().map(|w| w.to_string()).collect(),
            None => Vec::new(),
        }
    }
}

impl Source for ReplaySource {
    fn describe(&self) -> String {
        self.describe.clone()
    }

    fn is_replay(&self) -> bool {
        true
    }

    async fn connect(&mut self, _notes: &mut Vec<Note>) -> Result<(), SourceError> {
        if self.reader.is_none() {
            self.open()?;
        }
        Ok(())
    }

    async fn read(&mut self, out: &mut Vec<Reading>, notes: &mut Vec<Note>) -> Result<bool, SourceError> {
        if self.done {
            // Nothing more, ever: wait for the shutdown the end triggered.
            std::future::pending::<()>().await;
        }
        const BATCH: usize = 4096;
        loop {
            let Some((t, r)) = self.next()? else {
                for w in self.warnings() {
                    notes.push(Note::Info(format!("replay: {w}")));
                }
                self.done = true;
                return Ok(false);
            };
            let Some(speed) = self.speed else {
                out.push(r);
                if out.len() >= BATCH {
                    tokio::task::yield_now().await;
                    return Ok(true);
                }
                continue;
            };
            let (i0, t0) = *self.start.get_or_insert((Instant::now(), t));
            let due = i0 + Duration::from_secs_f64(((t - t0) / speed).max(0.0));
            let now = Instant::now();
            if due > now {
                if !out.is_empty() {
                    self.peeked = Some((t, r));
                    return Ok(true);
                }
                tokio::time::sleep_until(due.into()).await;
            }
            out.push(r);
            if out.len() >= BATCH {
                return Ok(true);
            }
        }
    }
}
