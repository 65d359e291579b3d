//! The Net F/T instrument: RDT records over UDP to the client of the last
//! start request, and READCALINFO on its TCP port (docs/contracts.md §2.1).

use std::net::SocketAddr;
use std::sync::Arc;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, UdpSocket};
use tokio::sync::watch;

use super::clock::{Lane, Pacer};
use super::{NETFT_BUFFERED_RECORDS, NETFT_CPF, NETFT_CPT, Shared, TICK};
use crate::protocol::netft::{CalInfo, Command, CountsPerUnit, RdtRecord, decode_request, encode_calinfo};
use crate::sim::faults::{Fate, FaultTally, Injector};
use crate::sim::loadcell::LoadcellGen;
use crate::sim::wire;

/// READCALINFO on the Net F/T's TCP port: a 20-byte request whose first byte
/// is 1 gets the 24-byte reply (docs/contracts.md §2.1).
pub(super) async fn serve_calinfo(listener: TcpListener, mut shutdown: watch::Receiver<bool>) {
    loop {
        let mut sock = tokio::select! {
            r = listener.accept() => match r { Ok((s, _)) => s, Err(_) => continue },
            _ = shutdown.changed() => return,
        };
        tokio::spawn(async move {
            let mut req = [0u8; 20];
            while sock.read_exact(&mut req).await.is_ok() {
                if req[0] != 1 {
                    break;
                }
                let reply = encode_calinfo(&CalInfo {
                    counts: CountsPerUnit {
                        cpf: NETFT_CPF as f64,
                        cpt: NETFT_CPT as f64,
                        force_unit: crate::units::ForceUnit::N,
                        torque_unit: crate::units::TorqueUnit::Nm,
                    },
                    scale: [1; 6],
                });
                if sock.write_all(&reply).await.is_err() {
                    break;
                }
            }
        });
    }
}

/// The client of the last start request: where to send, records per
/// datagram, and how many records it asked for (`None`: until stopped).
#[derive(Clone, Copy)]
struct Client {
    addr: SocketAddr,
    per: u64,
    remaining: Option<u64>,
}

/// The Net F/T's RDT server: its sensor, faults and pace, and the state of
/// its one client.
pub(super) struct NetFtServer {
    /// The UDP socket.
    pub(super) sock: UdpSocket,
    /// The sensor.
    pub(super) lcgen: LoadcellGen,
    /// The stream's faults.
    pub(super) inj: Injector,
    /// Which records are due.
    pub(super) pacer: Pacer,
    /// The clock and the shutdown signal.
    pub(super) shared: Arc<Shared>,
    /// The stream's counts.
    pub(super) tally: Arc<FaultTally>,
    /// Its lane in the clock: where it has sent up to while a client streams.
    pub(super) lane: Lane,
}

/// The server's moving state.
struct NetFtState {
    client: Option<Client>,
    rdt_seq: u32,
    offline_until: Option<f64>,
}

impl NetFtServer {
    /// Serve until the schedule ends or the rig shuts down: streams to the
    /// client of the last start request.
    pub(super) async fn serve(mut self) {
        let mut shutdown = self.shared.shutdown.clone();
        let mut st = NetFtState { client: None, rdt_seq: 0, offline_until: None };
        let mut buf = [0u8; 64];
        let mut out = Vec::new();
        loop {
            tokio::select! {
                r = self.sock.recv_from(&mut buf) => {
                    let Ok((n, from)) = r else { continue };
                    self.request(&buf[..n], from, &mut st);
                    continue;
                }
                _ = tokio::time::sleep(TICK) => {}
                _ = shutdown.changed() => return,
            }
            if self.pacer.done() {
                return;
            }
            self.stream_due(&mut st, &mut out).await;
        }
    }

    /// A request datagram: start (real-time or buffered), stop, or set bias.
    fn request(&mut self, datagram: &[u8], from: SocketAddr, st: &mut NetFtState) {
        let request = decode_request(datagram).ok();
        let (shared, pacer) = (&self.shared, &mut self.pacer);
        match request.and_then(|(code, count)| Some((Command::from_code(code)?, count))) {
            Some((Command::Stop, _)) => {
                st.client = None;
                self.lane.idle();
            }
            Some((cmd @ (Command::RealTime | Command::Buffered), count)) => {
                shared.clock.anchor_now();
                FaultTally::add(&self.tally.connections, 1);
                let per = if cmd == Command::Buffered { NETFT_BUFFERED_RECORDS } else { 1 };
                st.client = Some(Client { addr: from, per, remaining: (count > 0).then_some(count as u64) });
                pacer.next = pacer.next.max(shared.clock.seq_due(pacer.rate).min(pacer.end));
                st.rdt_seq = 0;
                if st.offline_until.is_none() {
                    self.lane.at(pacer.next, pacer.rate);
                }
            }
            Some((Command::SetBias, _)) => {
                // The sensor biases on its filtered reading: the mean of
                // the next 100 samples (10 ms).
                let at = pacer.next.max(shared.clock.seq_due(pacer.rate));
                let mut g = [0.0; 6];
                for k in 0..100 {
                    let o = self.lcgen.sample(at + k);
                    for i in 0..6 {
                        g[i] += o.gauges_v[i] / 100.0;
                    }
                }
                self.lcgen.set_bias(&g);
            }
            _ => {}
        }
    }

    /// Send the records that have fallen due, minding the disconnect fault.
    async fn stream_due(&mut self, st: &mut NetFtState, out: &mut Vec<u8>) {
        let (shared, pacer, tally) = (&self.shared, &mut self.pacer, &self.tally);
        let Some(client) = st.client else {
            // Not streaming: the sensor keeps sampling, nobody hears it.
            self.lane.idle();
            pacer.next = pacer.next.max(shared.clock.seq_due(pacer.rate).min(pacer.end));
            return;
        };
        if let Some(until) = st.offline_until {
            if shared.clock.device_s() < until {
                return;
            }
            st.offline_until = None;
            let from = pacer.next;
            pacer.next = shared.clock.seq_due(pacer.rate).min(pacer.end).max(from);
            FaultTally::add(&tally.samples_lost_offline, pacer.next - from);
            self.lane.at(pacer.next, pacer.rate);
        }
        if pacer.disconnect_now() {
            pacer.disconnect_seq = None;
            FaultTally::add(&tally.disconnects, 1);
            self.lane.idle();
            st.offline_until = Some(pacer.next as f64 / pacer.rate + pacer.offline_s);
            return;
        }
        let r = pacer.due(&shared.clock);
        let r = match client.remaining {
            Some(rem) => r.start..r.end.min(r.start + rem),
            None => r,
        };
        let mut s = r.start;
        while s < r.end {
            let e = (s + client.per).min(r.end);
            let fate = self.inj.fate(e - s, tally);
            out.clear();
            for q in s..e {
                let o = self.lcgen.sample(q);
                let ft = self.lcgen.reported_ft(&o.gauges_v);
                let counts = wire::to_counts(&ft, NETFT_CPF as f64, NETFT_CPT as f64);
                st.rdt_seq = st.rdt_seq.wrapping_add(1);
                out.extend_from_slice(
                    &RdtRecord { rdt_sequence: st.rdt_seq, ft_sequence: q as u32, status: 0, counts }
                        .encode(),
                );
            }
            match fate {
                Fate::Drop => {}
                Fate::Corrupt => {
                    let _ = self.sock.send_to(&out[..out.len() - 5], client.addr).await;
                }
                Fate::Send => {
                    let _ = self.sock.send_to(out, client.addr).await;
                }
            }
            s = e;
        }
        pacer.next = r.end;
        self.lane.at(pacer.next, pacer.rate);
        if let Some(Client { remaining: Some(rem), .. }) = st.client.as_mut() {
            *rem -= r.end - r.start;
            if *rem == 0 {
                st.client = None;
                self.lane.idle();
            }
        }
    }
}
