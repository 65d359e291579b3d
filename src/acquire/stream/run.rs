//! Driving one instrument: connect, read, reconnect, stop.
//!
//! [`connect_with_retry`] reaches an instrument before the run is created,
//! with backoff, so one that never answers is a clear error and no run
//! folder is written. A [`StreamTask`] then reads the connected source into
//! its [`Pipeline`] and [`Sink`] until the shutdown signal or the end of a
//! replay; when the instrument goes away it keeps what it has, logs a
//! `disconnect`, and reconnects with backoff (a `reconnect` event says how
//! long it was away). An instrument that accepts the connection but never
//! sends is an error once the connect and stall timeouts have both passed.
//!
//! Diagnostics (attempts, retries, reconnects) go to `tracing` at debug and
//! info level, never per sample.

use std::sync::Arc;
use std::time::{Duration, Instant};

use super::{Pipeline, Sink};
use crate::acquire::error::AcquireError;
use crate::acquire::shutdown::{Shutdown, Trigger};
use crate::acquire::source::{Note, Reading, Source, SourceError};
use crate::acquire::status::StreamStats;
use crate::record::EventKind;

/// Connect, retrying with backoff until `timeout`; the error says who did not answer and why.
pub(crate) async fn connect_with_retry<S: Source>(
    src: &mut S,
    timeout: Duration,
    shutdown: &mut Shutdown,
) -> Result<Vec<Note>, AcquireError> {
    let start = Instant::now();
    let mut backoff = Duration::from_millis(50);
    let mut attempt = 1u32;
    loop {
        let mut notes = Vec::new();
        tracing::debug!(source = %src.describe(), attempt, "connecting");
        let r = tokio::select! {
            _ = shutdown.recv() => return Err(AcquireError::StoppedBeforeAnswer { source_name: src.describe() }),
            r = src.connect(&mut notes) => r,
        };
        match r {
            Ok(()) => {
                tracing::info!(source = %src.describe(), attempt, "connected");
                return Ok(notes);
            }
            Err(SourceError::Fatal(message)) => {
                return Err(AcquireError::Fatal { source_name: src.describe(), message });
            }
            Err(e) => {
                if start.elapsed() + backoff >= timeout || src.is_replay() {
                    return Err(AcquireError::NoAnswer {
                        source_name: src.describe(),
                        after_s: start.elapsed().as_secs_f64(),
                        last: e.to_string(),
                    });
                }
                tracing::debug!(source = %src.describe(), attempt, error = %e, retry_in_ms = backoff.as_millis() as u64, "no answer yet");
                tokio::select! {
                    _ = shutdown.recv() => return Err(AcquireError::StoppedBeforeAnswer { source_name: src.describe() }),
                    _ = tokio::time::sleep(backoff) => {}
                }
                backoff = (backoff * 2).min(Duration::from_secs(1));
                attempt += 1;
            }
        }
    }
}

/// Everything one stream's task owns while it runs.
pub(crate) struct StreamTask<S: Source> {
    /// The connected instrument.
    pub src: S,
    /// Its pipeline.
    pub pipe: Pipeline,
    /// Where its samples and events go.
    pub sink: Sink,
    /// Tells the task to stop.
    pub shutdown: Shutdown,
    /// Stops the whole run (a fatal error, an instrument that sends nothing).
    pub trigger: Trigger,
    /// No data for this long means the instrument went away.
    pub stall: Duration,
    /// The stream's counters.
    pub stats: Arc<StreamStats>,
    /// The stream is done once it has recorded up to this run time, s.
    pub until_t_s: Option<f64>,
}

/// Watches for an instrument that accepted the connection and never sent.
struct Silence {
    connected_at: Instant,
    after: Duration,
    watch: bool,
}

/// A read that saw no data for the stall timeout of running time.
struct Stalled;

/// Measures an instrument's silence in time this process ran: ticks come
/// every `tick`; a gap between two ticks far longer than that means the
/// process was stopped (SIGTSTP or SIGSTOP, then SIGCONT) or starved of
/// the CPU, and restarts the count, so that what the instrument sent
/// meanwhile (waiting in the socket) is read, not dropped with a reconnect.
pub(crate) struct Watchdog {
    stall: Duration,
    tick: Duration,
    last: Instant,
    silent: Duration,
}

impl Watchdog {
    /// A gap between ticks beyond this many ticks is time the process did not run.
    const JUMP_TICKS: u32 = 5;

    pub(crate) fn new(stall: Duration, now: Instant) -> Watchdog {
        let tick = (stall / 10).clamp(Duration::from_millis(10), Duration::from_millis(250));
        Watchdog { stall, tick, last: now, silent: Duration::ZERO }
    }

    /// A tick at `now`: true once the silence of running time reaches the stall timeout.
    pub(crate) fn stalled(&mut self, now: Instant) -> bool {
        let dt = now.saturating_duration_since(self.last);
        self.last = now;
        if dt > self.tick * Self::JUMP_TICKS {
            tracing::info!(
                gap_s = dt.as_secs_f64(),
                "the process did not run for a while (stopped or starved): the stall timer restarts"
            );
            self.silent = Duration::ZERO;
        } else {
            self.silent += dt;
        }
        self.silent >= self.stall
    }
}

/// How a reconnect ended.
enum Reconnect {
    /// The instrument is back.
    Back,
    /// The stream is over, with this result.
    Over(Result<(), AcquireError>),
}

/// Drive a connected source until shutdown or its end.
pub(crate) async fn run_stream<S: Source>(task: StreamTask<S>) -> Result<(), AcquireError> {
    task.run().await
}

impl<S: Source> StreamTask<S> {
    /// Read until shutdown, the end of a replay or a fatal error; then drain.
    pub(crate) async fn run(mut self) -> Result<(), AcquireError> {
        let mut readings: Vec<Reading> = Vec::with_capacity(8192);
        let mut notes: Vec<Note> = Vec::new();
        let silence = Silence {
            connected_at: Instant::now(),
            after: self.pipe.cfg.connect_timeout + self.pipe.cfg.stall_timeout,
            watch: !self.src.is_replay(),
        };
        let name = self.pipe.name();
        let mut drain = false;
        let result = loop {
            if let Some(e) = self.silent(&silence) {
                break Err(e);
            }
            // The read is raced against the stall watchdog, which counts only
            // the time this process runs (a Ctrl-Z is not the instrument's silence).
            let mut watchdog = Watchdog::new(self.stall, Instant::now());
            let r = {
                let read = self.src.read(&mut readings, &mut notes);
                tokio::pin!(read);
                let mut tick = tokio::time::interval(watchdog.tick);
                tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
                tick.tick().await;
                loop {
                    tokio::select! {
                        biased;
                        r = &mut read => break Some(Ok(r)),
                        _ = self.shutdown.recv() => break None,
                        now = tick.tick() => if watchdog.stalled(now.into_std()) { break Some(Err(Stalled)) },
                    }
                }
            };
            let Some(r) = r else {
                drain = true;
                break Ok(());
            };
            self.pipe.ingest(&mut readings, Instant::now());
            for n in notes.drain(..) {
                self.pipe.note(n);
            }
            self.sink.send(&mut self.pipe).await;
            if let Some(until) = self.until_t_s
                && self.pipe.has_data()
                && self.pipe.last_t >= until
            {
                tracing::info!(stream = name, until_s = until, "recorded up to the run time asked for");
                break Ok(());
            }
            let why = match r {
                Ok(Ok(true)) => continue,
                Ok(Ok(false)) => {
                    // A replay at its end: this stream is done; the run ends when
                    // both are (or on the other stop conditions).
                    // Stamped at its last sample: the end of its data, not the host's clock.
                    let t = if self.pipe.has_data() { self.pipe.last_t } else { self.pipe.now_t() };
                    self.pipe.event(t, EventKind::Info, format!("{name}: {} ended", self.src.describe()));
                    tracing::info!(stream = name, "source ended");
                    break Ok(());
                }
                Ok(Err(SourceError::Fatal(e))) => {
                    let t = self.pipe.now_t();
                    self.pipe.event(t, EventKind::Error, format!("{name}: {e}"));
                    break Err(self.fail(&e));
                }
                Ok(Err(e)) => e.to_string(),
                Err(Stalled) => format!("no data for {:.1} s", self.stall.as_secs_f64()),
            };
            match self.reconnect(&why, &silence, &mut notes).await {
                Reconnect::Back => {}
                Reconnect::Over(r) => break r,
            }
        };
        if drain {
            // What the instrument delivered before the stop is the run's too.
            self.src.drain(&mut readings, &mut notes).await;
            self.pipe.ingest(&mut readings, Instant::now());
            for n in notes.drain(..) {
                self.pipe.note(n);
            }
        }
        self.pipe.finish();
        self.sink.send(&mut self.pipe).await;
        self.sink.close().await;
        self.src.stop().await;
        tracing::debug!(stream = name, "stream task done");
        result
    }

    /// A fatal error: stop the run, and the error to return.
    fn fail(&self, e: &str) -> AcquireError {
        let name = self.pipe.name();
        tracing::warn!(stream = name, error = e, "instrument failed");
        self.trigger.stop(&format!("{name} failed: {e}"));
        AcquireError::InstrumentFailed {
            stream: name,
            source_name: self.src.describe(),
            message: e.to_owned(),
        }
    }

    /// The error once the instrument has been connected and silent too long.
    fn silent(&mut self, s: &Silence) -> Option<AcquireError> {
        if !s.watch || self.pipe.has_data() || s.connected_at.elapsed() < s.after {
            return None;
        }
        let name = self.pipe.name();
        let e = AcquireError::NoData {
            stream: name,
            source_name: self.src.describe(),
            after_s: s.connected_at.elapsed().as_secs_f64(),
        };
        let t = self.pipe.now_t();
        self.pipe.event(t, EventKind::Error, e.to_string());
        tracing::warn!(stream = name, "{e}");
        self.trigger.stop(&format!("{name} sent no data"));
        Some(e)
    }

    /// The instrument went away: keep what we have, then reconnect with backoff.
    async fn reconnect(&mut self, why: &str, silence: &Silence, notes: &mut Vec<Note>) -> Reconnect {
        let name = self.pipe.name();
        self.pipe.flush_window(Instant::now());
        let t = self.pipe.now_t();
        self.pipe.event(t, EventKind::Disconnect, format!("{name}: {why}; reconnecting"));
        self.sink.send(&mut self.pipe).await;
        tracing::info!(stream = name, reason = why, "disconnected; reconnecting");
        let lost_at = Instant::now();
        let mut backoff = Duration::from_millis(50);
        loop {
            if let Some(e) = self.silent(silence) {
                return Reconnect::Over(Err(e));
            }
            tokio::select! {
                _ = self.shutdown.recv() => return Reconnect::Over(Ok(())),
                _ = tokio::time::sleep(backoff) => {}
            }
            let c = tokio::select! {
                _ = self.shutdown.recv() => return Reconnect::Over(Ok(())),
                c = self.src.connect(notes) => c,
            };
            match c {
                Ok(()) => {
                    self.pipe.reconnected();
                    StreamStats::add(&self.stats.reconnects, 1);
                    let away_s = lost_at.elapsed().as_secs_f64();
                    let t = self.pipe.now_t();
                    let detail = format!("{name}: {} back after {away_s:.2} s", self.src.describe());
                    self.pipe.event(t, EventKind::Reconnect, detail);
                    for n in notes.drain(..) {
                        self.pipe.note(n);
                    }
                    self.sink.send(&mut self.pipe).await;
                    tracing::info!(stream = name, away_s, "reconnected");
                    return Reconnect::Back;
                }
                Err(SourceError::Fatal(e)) => return Reconnect::Over(Err(self.fail(&e))),
                Err(e) => {
                    tracing::debug!(stream = name, error = %e, retry_in_ms = backoff.as_millis() as u64, "reconnect failed");
                    backoff = (backoff * 2).min(Duration::from_secs(2));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_watchdog_counts_running_time_only() {
        let t0 = Instant::now();
        let stall = Duration::from_secs(2);
        let mut w = Watchdog::new(stall, t0);
        assert_eq!(w.tick, Duration::from_millis(200));
        // 1.8 s of ticks: silent, not yet stalled.
        let mut t = t0;
        for _ in 0..9 {
            t += w.tick;
            assert!(!w.stalled(t));
        }
        // Stopped for 10 s (Ctrl-Z, fg): not counted, the count restarts.
        t += Duration::from_secs(10);
        assert!(!w.stalled(t));
        for _ in 0..9 {
            t += w.tick;
            assert!(!w.stalled(t));
        }
        // 2 s of running silence after the jump: stalled.
        t += w.tick;
        assert!(w.stalled(t));
    }
}
