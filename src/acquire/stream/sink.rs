//! The sending end of the recorder queue, with overrun accounting.
//!
//! A live instrument cannot be paused: when the recorder falls behind and
//! its bounded queue is full, a [`Sink`] drops the batch rather than block
//! the reading side, *counts* the dropped samples (`overrun`) and, once
//! there is room again, logs one `overrun` event saying how many were lost
//! from when. Events are never dropped silently either: they wait in a
//! backlog (up to [`BACKLOG`]) and any beyond it are counted in that event.
//! A replay is lossless instead: it waits for room.

use std::collections::VecDeque;
use std::sync::Arc;

use tokio::sync::mpsc;
use tokio::sync::mpsc::error::TrySendError;

use super::{Event, Msg, Pipeline, StreamKind};
use crate::acquire::status::StreamStats;
use crate::record::EventKind;

/// The sending end of the recorder queue, with overrun accounting.
pub(crate) struct Sink {
    tx: mpsc::Sender<Msg>,
    stats: Arc<StreamStats>,
    kind: StreamKind,
    lossless: bool,
    backlog: VecDeque<Msg>,
    dropped: u64,
    dropped_from_t: f64,
    events_lost: u64,
}

/// Events held back while the queue is full, at most.
pub(crate) const BACKLOG: usize = 10_000;

impl Sink {
    /// A sink for one stream; `lossless` waits for room instead of dropping (replays).
    pub(crate) fn new(
        tx: mpsc::Sender<Msg>,
        stats: Arc<StreamStats>,
        kind: StreamKind,
        lossless: bool,
    ) -> Sink {
        Sink {
            tx,
            stats,
            kind,
            lossless,
            backlog: VecDeque::new(),
            dropped: 0,
            dropped_from_t: 0.0,
            events_lost: 0,
        }
    }

    fn retry_backlog(&mut self) {
        while let Some(m) = self.backlog.pop_front() {
            match self.tx.try_send(m) {
                Ok(()) => {}
                Err(TrySendError::Full(m)) => {
                    self.backlog.push_front(m);
                    return;
                }
                Err(TrySendError::Closed(_)) => return,
            }
        }
        if self.dropped > 0 {
            let e = Event {
                t_s: self.dropped_from_t,
                kind: EventKind::Overrun,
                detail: format!(
                    "{}: {} samples dropped from t = {:.3} s: the recorder queue was full{}",
                    self.kind.name(),
                    self.dropped,
                    self.dropped_from_t,
                    if self.events_lost > 0 {
                        format!(" ({} events lost too)", self.events_lost)
                    } else {
                        String::new()
                    }
                ),
            };
            if self.tx.try_send(Msg::Event(e)).is_ok() {
                self.dropped = 0;
                self.events_lost = 0;
            }
        }
    }

    /// Send what the pipeline has ready.
    pub(crate) async fn send(&mut self, p: &mut Pipeline) {
        for e in p.events.drain(..) {
            if self.backlog.len() >= BACKLOG {
                self.events_lost += 1;
            } else {
                self.backlog.push_back(Msg::Event(e));
            }
        }
        if let Some(b) = p.bias_msg.take() {
            self.backlog.push_back(b);
        }
        let batch = match self.kind {
            StreamKind::Loadcell if !p.loadcell.is_empty() => {
                let n = p.loadcell.len();
                let t = p.loadcell[0].t_s;
                Some((Msg::Loadcell(std::mem::replace(&mut p.loadcell, Vec::with_capacity(n))), n, t))
            }
            StreamKind::Tunnel if !p.tunnel.is_empty() => {
                let n = p.tunnel.len();
                let t = p.tunnel[0].t_s;
                Some((Msg::Tunnel(std::mem::replace(&mut p.tunnel, Vec::with_capacity(n))), n, t))
            }
            _ => None,
        };
        if self.lossless {
            while let Some(m) = self.backlog.pop_front() {
                let _ = self.tx.send(m).await;
            }
            if let Some((m, n, _)) = batch {
                let _ = self.tx.send(m).await;
                StreamStats::add(&self.stats.samples, n as u64);
            }
            return;
        }
        self.retry_backlog();
        if let Some((m, n, t)) = batch {
            if !self.backlog.is_empty() {
                self.drop_batch(n, t);
            } else {
                match self.tx.try_send(m) {
                    Ok(()) => StreamStats::add(&self.stats.samples, n as u64),
                    Err(TrySendError::Full(_)) => self.drop_batch(n, t),
                    Err(TrySendError::Closed(_)) => {}
                }
            }
        }
    }

    fn drop_batch(&mut self, n: usize, t: f64) {
        if self.dropped == 0 {
            self.dropped_from_t = t;
        }
        self.dropped += n as u64;
        StreamStats::add(&self.stats.overrun, n as u64);
    }

    /// At the end: wait until everything held back is in the queue.
    pub(crate) async fn close(mut self) {
        while let Some(m) = self.backlog.pop_front() {
            if self.tx.send(m).await.is_err() {
                return;
            }
        }
        if self.dropped > 0 {
            self.retry_backlog();
            if self.dropped > 0 {
                let e = Event {
                    t_s: self.dropped_from_t,
                    kind: EventKind::Overrun,
                    detail: format!(
                        "{}: {} samples dropped from t = {:.3} s: the recorder queue was full",
                        self.kind.name(),
                        self.dropped,
                        self.dropped_from_t
                    ),
                };
                let _ = self.tx.send(Msg::Event(e)).await;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::acquire::source::Reading;
    use crate::acquire::stream::tests::{ft, pipe};
    use std::time::Instant;

    #[tokio::test]
    async fn a_full_queue_drops_counts_and_reports() {
        let (tx, mut rx) = mpsc::channel::<Msg>(1);
        let (mut p, stats) = pipe(StreamKind::Loadcell);
        let mut sink = Sink::new(tx, stats.clone(), StreamKind::Loadcell, false);
        let now = Instant::now();
        for b in 0..3u64 {
            let mut r: Vec<Reading> = (b * 10..b * 10 + 10).map(ft).collect();
            p.ingest(&mut r, now);
            sink.send(&mut p).await;
        }
        // One batch fitted; two were dropped and counted.
        assert_eq!(stats.snapshot().samples, 10);
        assert_eq!(stats.snapshot().overrun, 20);
        assert!(matches!(rx.recv().await, Some(Msg::Loadcell(v)) if v.len() == 10));
        // Once there is room, the overrun is logged.
        let mut r: Vec<Reading> = (30..40).map(ft).collect();
        p.ingest(&mut r, now);
        sink.send(&mut p).await;
        match rx.recv().await {
            Some(Msg::Event(e)) => {
                assert_eq!(e.kind, EventKind::Overrun);
                assert!(e.detail.contains("20 samples dropped"), "{}", e.detail);
            }
            other => panic!("{other:?}"),
        }
    }
}
