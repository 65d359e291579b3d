//! The byte-stream instruments: a TCP server that takes one client at a
//! time, and a serial instrument on a pseudo-terminal served from a thread.
//! Both pace a [`super::source::Source`] through device time and apply the
//! disconnect fault the way their transport would show it.

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use tokio::io::AsyncWriteExt;
use tokio::net::TcpListener;

use super::clock::{Lane, Pacer, tick};
use super::error::RigError;
use super::source::{Source, produce};
use super::{Shared, TICK};
use crate::sim::faults::{FaultTally, Injector};

/// One stream of the rig: what it says, its faults, its pace through device
/// time, the clock it shares and where it counts what it did.
pub(super) struct Stream {
    /// The samples' encoding.
    pub(super) src: Box<dyn Source>,
    /// The stream's faults.
    pub(super) inj: Injector,
    /// Which samples are due.
    pub(super) pacer: Pacer,
    /// The clock and the shutdown signal.
    pub(super) shared: Arc<Shared>,
    /// The stream's counts.
    pub(super) tally: Arc<FaultTally>,
}

/// A byte-stream instrument on TCP: one client at a time; a new client may
/// connect after the previous one left (or was disconnected by a fault).
/// While it serves a client, its lane holds the rig's clock back to what
/// the client has taken (a write completes when TCP's flow control lets it).
pub(super) async fn serve_tcp(listener: TcpListener, stream: Stream) {
    let Stream { mut src, mut inj, mut pacer, shared, tally } = stream;
    let lane = Lane::new(shared.clone(), pacer.lane);
    let mut shutdown = shared.shutdown.clone();
    let mut offline_from: Option<u64> = None;
    let mut out = Vec::new();
    'accept: loop {
        // Wait for a client, but not past the end of the schedule.
        let end_s = pacer.end as f64 / pacer.rate;
        let mut sock = loop {
            tokio::select! {
                r = listener.accept() => match r { Ok((s, _)) => break s, Err(_) => continue },
                _ = tokio::time::sleep(Duration::from_millis(20)) => {
                    if shared.clock.anchor.get().is_some() && shared.clock.device_s() >= end_s {
                        return;
                    }
                }
                _ = shutdown.changed() => return,
            }
        };
        let _ = sock.set_nodelay(true);
        shared.clock.anchor_now();
        FaultTally::add(&tally.connections, 1);
        let due = shared.clock.seq_due(pacer.rate).min(pacer.end);
        let start = due.max(pacer.next);
        if let Some(from) = offline_from.take() {
            FaultTally::add(&tally.samples_lost_offline, start.saturating_sub(from));
        }
        pacer.next = start;
        lane.at(pacer.next, pacer.rate);
        loop {
            if pacer.done() {
                lane.idle();
                let _ = sock.shutdown().await;
                return;
            }
            if pacer.disconnect_now() {
                pacer.disconnect_seq = None;
                FaultTally::add(&tally.disconnects, 1);
                lane.idle();
                drop(sock);
                offline_from = Some(pacer.next);
                // Stay away for the fault's duration of device time.
                let back = pacer.next as f64 / pacer.rate + pacer.offline_s;
                while shared.clock.device_s() < back {
                    if !tick(&mut shutdown).await {
                        return;
                    }
                }
                continue 'accept;
            }
            let r = pacer.due(&shared.clock);
            if r.is_empty() {
                if !tick(&mut shutdown).await {
                    return;
                }
                continue;
            }
            out.clear();
            produce(src.as_mut(), &mut inj, &tally, r.clone(), &mut out);
            pacer.next = r.end;
            let w = tokio::select! {
                w = sock.write_all(&out) => w,
                _ = shutdown.changed() => return,
            };
            if w.is_err() {
                // The client left; wait for the next.
                lane.idle();
                offline_from = Some(pacer.next);
                continue 'accept;
            }
            lane.at(pacer.next, pacer.rate);
            // The rig's other servers share this thread: let them send theirs
            // before this stream makes its next chunk (one that is behind
            // would otherwise make chunk after chunk and starve them).
            tokio::task::yield_now().await;
        }
    }
}

/// Without Unix pseudo-terminals (Windows) the `pty` transport is refused;
/// the virtual rig serves over TCP there.
#[cfg(not(unix))]
pub(super) fn spawn_pty(stream: Stream) -> Result<(String, std::thread::JoinHandle<()>), RigError> {
    drop(stream);
    Err(RigError::NoPty)
}

/// A serial instrument on a pseudo-terminal, served from a thread of its own
/// (pty writes block). Returns the slave's path for `serial://` URIs.
#[cfg(unix)]
pub(super) fn spawn_pty(stream: Stream) -> Result<(String, std::thread::JoinHandle<()>), RigError> {
    let Stream { mut src, mut inj, mut pacer, shared, tally } = stream;
    use std::io::Write;
    let pty = |what| move |source| RigError::Pty { what, source };
    let (mut master, slave) = serialport::TTYPort::pair().map_err(pty("opening a pseudo-terminal pair"))?;
    let name = serialport::SerialPort::name(&slave).ok_or(RigError::PtyUnnamed)?;
    serialport::SerialPort::set_timeout(&mut master, Duration::from_millis(20))
        .map_err(pty("setting the pseudo-terminal's timeout"))?;
    let t = std::thread::Builder::new()
        .name("wtdaq-sim-pty".into())
        .spawn(move || {
            let _slave = slave; // held open so the master stays writable before a reader comes
            // A pty cannot tell when a reader opens it: its clock starts now.
            shared.clock.anchor_now();
            let lane = Lane::new(shared.clone(), pacer.lane);
            lane.at(pacer.next, pacer.rate);
            let stopped = || shared.stop_flag.load(Ordering::Acquire);
            let mut out = Vec::new();
            FaultTally::add(&tally.connections, 1);
            while !stopped() && !pacer.done() {
                if pacer.disconnect_now() {
                    // A serial line cannot hang up: the instrument falls silent.
                    pacer.disconnect_seq = None;
                    FaultTally::add(&tally.disconnects, 1);
                    lane.idle();
                    let from = pacer.next;
                    let back = pacer.next as f64 / pacer.rate + pacer.offline_s;
                    while shared.clock.device_s() < back && !stopped() {
                        std::thread::sleep(TICK);
                    }
                    pacer.next = shared.clock.seq_due(pacer.rate).min(pacer.end).max(from);
                    FaultTally::add(&tally.samples_lost_offline, pacer.next - from);
                    lane.at(pacer.next, pacer.rate);
                    continue;
                }
                let r = pacer.due(&shared.clock);
                if r.is_empty() {
                    std::thread::sleep(TICK);
                    continue;
                }
                out.clear();
                produce(src.as_mut(), &mut inj, &tally, r.clone(), &mut out);
                pacer.next = r.end;
                // Nobody reading: the line's buffer fills and the bytes are lost,
                // as on a real serial line with no listener.
                let _ = master.write_all(&out);
                lane.at(pacer.next, pacer.rate);
            }
            lane.idle();
            // Let a reader drain what is buffered before the pty closes.
            let until = Instant::now() + Duration::from_millis(500);
            while !stopped() && Instant::now() < until {
                std::thread::sleep(TICK);
            }
        })
        .map_err(super::error::io("start a pseudo-terminal's thread"))?;
    Ok((name, t))
}
