//! `wtdaq acquire` against loopback instruments written here from docs/contracts.md §2:
//! a TCP gauge bridge with corrupted frames and a wrapping sequence, a tunnel
//! with bad checksums, a Net F/T that drops, duplicates, reorders and wraps in
//! both streaming modes (with a READCALINFO peer), an ATI controller and a
//! gauge bridge on pseudo-terminals, a peer that disconnects and comes back, an
//! instrument that never answers, and a replay. Each checks the recording
//! sample for sample against what was sent.

use std::collections::BTreeMap;
use std::io::Write;
use std::net::{TcpListener, UdpSocket};
use std::time::{Duration, Instant};

use crate::support::acquire::*;
use wtdaq::acquire::{Live, acquire};
use wtdaq::calibration::Calibration;
use wtdaq::protocol::gauge;
use wtdaq::protocol::netft::{self, CalInfo, CountsPerUnit, RdtRecord};
use wtdaq::record::RunMeta;
use wtdaq::units::{ForceUnit, TorqueUnit};

#[test]
fn gauge_frames_and_tunnel_text_over_tcp_sample_for_sample() {
    let cal = Calibration::load(FT11712).unwrap();
    const N: u64 = 3000;
    const OFF: u64 = 1100; // wind-off samples before the load comes on
    let first: u32 = u32::MAX - 1200; // the 32-bit sequence wraps mid-run
    let bias = [0.31, -0.12, 0.05, 0.44, -0.27, 0.09];
    let mut truth: BTreeMap<u64, ([f64; 6], [f32; 6])> = BTreeMap::new();
    let mut frames = Vec::new();
    for f in 0..(N / 50) {
        let mut volts = Vec::new();
        for k in f * 50..f * 50 + 50 {
            let mut ft = load_at(k, OFF);
            if (2500..2520).contains(&k) {
                ft[2] = 250.0; // beyond Fz's 200 N rating: one saturation episode
            }
            let noise = if k % 2 == 0 { 1e-4 } else { -1e-4 };
            let g = gauges_for(&cal, ft, bias);
            let g32: [f32; 6] = std::array::from_fn(|i| (g[i] + noise) as f32);
            volts.extend_from_slice(&g32);
            truth.insert(first as u64 + k, (ft, g32));
        }
        let mut bytes = gauge::encode_frame(first.wrapping_add((f * 50) as u32), 6, &volts);
        if f == 10 || f == 35 {
            bytes[10 + 4 * 17] ^= 0x10; // a flipped bit in the volts: CRC fails
            for k in f * 50..f * 50 + 50 {
                truth.remove(&(first as u64 + k));
            }
        }
        frames.push(bytes);
    }
    let bridge = TcpListener::bind("127.0.0.1:0").unwrap();
    let baddr = bridge.local_addr().unwrap();
    let bridge_thread = std::thread::spawn(move || {
        let (mut s, _) = bridge.accept().unwrap();
        // Frames split at awkward places, with garbage between two of them.
        let mut all: Vec<u8> = Vec::new();
        for (i, f) in frames.iter().enumerate() {
            all.extend_from_slice(f);
            if i == 20 {
                all.extend_from_slice(&[0x00, 0xA5, 0x00, 0x5A, 0xFF]);
            }
        }
        for c in all.chunks(997) {
            s.write_all(c).unwrap();
        }
        // The bridge keeps its line open past the 1 s recording (the test's time).
        std::thread::sleep(Duration::from_millis(1500));
    });
    let (mut lines, good) = tunnel_lines(1500, &[100, 700, 701]);
    lines.insert(300, "garbage,1,2\r\n".into());
    let (taddr, tunnel_thread) = tunnel_peer(lines, Duration::from_millis(1500));

    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("sphere-a0");
    let lc = format!("tcp://{baddr}?format=gauge-frames&cal={FT11712}&rate=2000");
    let tun = format!("tcp://{taddr}?format=tunnel-text");
    let (live_tx, mut live_rx) = tokio::sync::broadcast::channel::<Live>(4096);
    let rt = runtime();
    let summary = rt.block_on(acquire(config(&lc, &tun, &run, 0.8), Some(live_tx))).unwrap();
    let mut live = Vec::new();
    while let Ok(f) = live_rx.try_recv() {
        live.push(f);
    }
    bridge_thread.join().unwrap();
    tunnel_thread.join().unwrap();

    // Load cell: every sample of a good frame, in order, with the right loads.
    let (lcs, r) = read_loadcell(&run);
    assert!(r.has_gauges());
    let seqs: Vec<u64> = lcs.iter().map(|s| s.seq).collect();
    assert_eq!(seqs, truth.keys().copied().collect::<Vec<_>>());
    assert!(seqs.iter().any(|&s| s > u32::MAX as u64), "the wrap is crossed");
    for s in &lcs {
        let (ft, g32) = truth[&s.seq];
        for i in 0..6 {
            let tol = if i < 3 { 5e-3 } else { 5e-4 };
            assert!((s.ft[i] - ft[i]).abs() < tol, "seq {} axis {i}: {} vs {}", s.seq, s.ft[i], ft[i]);
        }
        assert_eq!(s.gauges_v.unwrap(), std::array::from_fn(|i| g32[i] as f64));
    }
    check_clock(&lcs.iter().map(|s| (s.t_s, s.seq)).collect::<Vec<_>>(), 2000.0);
    assert_eq!(r.lost(), 100);

    // Tunnel: every good line, the bad ones counted and dropped.
    let (ts, tr) = read_tunnel(&run);
    assert_eq!(ts.len(), good.len());
    for (s, g) in ts.iter().zip(&good) {
        assert_eq!(s.seq, Some(g.seq));
        // Recorded to record::PRECISION: 0.1 mPa, 1 µg/m³, 0.1 mK, 10 µm/s.
        assert!((s.q_pa - g.q_pa).abs() < 0.51e-4 && (s.rho_kgm3 - g.rho_kgm3).abs() < 0.51e-6);
        assert!((s.t_k - g.t_k).abs() < 0.51e-4 && (s.v_ms - g.v_ms).abs() < 0.51e-5);
    }
    check_clock(&ts.iter().map(|s| (s.t_s, s.seq.unwrap())).collect::<Vec<_>>(), 1000.0);
    assert_eq!(tr.lost(), 3);

    // Events say what happened.
    let ev = events(&run);
    assert_eq!(count(&ev, "start"), 1);
    assert_eq!(count(&ev, "stop"), 1);
    assert_eq!(count(&ev, "crc"), 2, "{ev:#?}");
    assert_eq!(count(&ev, "bad_record"), 0, "the false sync's header is impossible only if complete");
    assert_eq!(count(&ev, "bad_line"), 4);
    let gaps: Vec<_> = ev.iter().filter(|e| e.kind == "gap").collect();
    assert_eq!(gaps.len(), 4, "{gaps:#?}");
    assert!(gaps.iter().any(|e| e.detail.contains("loadcell: 50 samples lost")));
    assert!(gaps.iter().any(|e| e.detail.contains("tunnel: 2 samples lost (seq 700..=701)")));
    let sat: Vec<_> = ev.iter().filter(|e| e.kind == "saturation").collect();
    assert_eq!(sat.len(), 1, "{sat:#?}");
    assert!(sat[0].detail.contains("Fz") && sat[0].detail.contains("for 20 samples"), "{}", sat[0].detail);
    let b = ev.iter().find(|e| e.kind == "bias").unwrap();
    assert!(b.detail.contains("mean of 1000 samples"), "{}", b.detail);

    // run.toml: addresses, calibration and its hash, the bias used.
    let meta = RunMeta::load(&run).unwrap();
    // The run keeps its own copy of the calibration it was recorded with (docs/contracts.md §8).
    assert_eq!(meta.calibration.as_deref(), Some("calibration.cal"));
    assert_eq!(meta.extra["calibration_source"].as_str(), Some(FT11712));
    assert_eq!(std::fs::read(run.join("calibration.cal")).unwrap(), std::fs::read(FT11712).unwrap());
    assert_eq!(meta.loadcell_rate_hz, 2000.0);
    let sha: String = wtdaq::digest::sha256_hex(&std::fs::read(FT11712).unwrap());
    assert_eq!(meta.extra["calibration_sha256"].as_str(), Some(sha.as_str()));
    assert_eq!(meta.extra["loadcell_uri"].as_str(), Some(lc.as_str()));
    let bg: Vec<f64> =
        meta.extra["bias_gauges_v"].as_array().unwrap().iter().map(|v| v.as_float().unwrap()).collect();
    for i in 0..6 {
        assert!((bg[i] - bias[i]).abs() < 1e-6, "{bg:?}");
    }
    assert_eq!(summary.recorder.loadcell_rows, truth.len() as u64);
    assert_eq!(summary.recorder.loadcell.crc_errors, 2);

    // Live view: 20 Hz means of what was recorded.
    let lc_frames: Vec<_> = live
        .iter()
        .filter_map(|f| if let Live::Loadcell { t_s, ft, n } = f { Some((*t_s, *ft, *n)) } else { None })
        .collect();
    assert!(lc_frames.len() > 20);
    for (t, ft, n) in &lc_frames[..10] {
        let bin: Vec<_> = lcs.iter().filter(|s| ((s.t_s * 20.0).floor() + 0.5) / 20.0 == *t).collect();
        assert_eq!(bin.len(), *n as usize);
        let mean_fz = bin.iter().map(|s| s.ft[2]).sum::<f64>() / bin.len() as f64;
        assert!((mean_fz - ft[2]).abs() < 1e-6);
    }
    assert!(live.iter().any(|f| matches!(f, Live::Tunnel { .. })));
}

/// A Net F/T on UDP: answers the start request with a scripted stream.
fn netft_peer(
    script: Vec<Vec<RdtRecord>>,
    expect_cmd: u16,
) -> (UdpSocket, std::thread::JoinHandle<Vec<u16>>) {
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let peer = sock.try_clone().unwrap();
    let h = std::thread::spawn(move || {
        let mut cmds = Vec::new();
        let mut buf = [0u8; 64];
        peer.set_read_timeout(Some(Duration::from_secs(4))).unwrap();
        let mut started = false;
        while let Ok((n, from)) = peer.recv_from(&mut buf) {
            let (cmd, _) = netft::decode_request(&buf[..n]).unwrap();
            cmds.push(cmd);
            if cmd == expect_cmd && !started {
                started = true;
                for d in &script {
                    let bytes: Vec<u8> = d.iter().flat_map(|r| r.encode()).collect();
                    peer.send_to(&bytes, from).unwrap();
                    // Datagrams paced like a streaming sensor (the subject is the stream's timing).
                    std::thread::sleep(Duration::from_micros(200));
                }
                // A datagram that is not a whole number of records.
                peer.send_to(&[0u8; 40], from).unwrap();
            }
            if cmd == 0 {
                break;
            }
        }
        cmds
    });
    (sock, h)
}

fn record(seq: u32, status: u32) -> RdtRecord {
    let k = seq as i64;
    RdtRecord {
        rdt_sequence: seq.wrapping_mul(3),
        ft_sequence: seq,
        status,
        counts: [(k % 1000) as i32 * 100, -((k % 777) as i32), 5000, 12, -34, (k % 50) as i32],
    }
}

/// The record order of a lossy, duplicating, reordering, wrapping sensor:
/// returns (datagrams, the seqs that must be recorded, lost, duplicates).
fn netft_script(per_datagram: usize) -> (Vec<Vec<RdtRecord>>, Vec<u64>, u64, u64) {
    let first = u32::MAX - 100;
    let mut order: Vec<u32> = (0..600u32).map(|k| first.wrapping_add(k)).collect();
    let dropped: Vec<u32> = [10u32, 11, 12, 300].iter().map(|k| first.wrapping_add(*k)).collect();
    order.retain(|s| !dropped.contains(s));
    // Reorder: one record 63 places late, a pair swapped 30 apart.
    let late = order.remove(150);
    order.insert(150 + 63, late);
    order.swap(400, 430);
    // A duplicate of an already-sent record, and one sent twice in a row.
    order.insert(250, order[200]);
    order.insert(501, order[500]);
    let recs: Vec<RdtRecord> = order
        .iter()
        .map(|&s| {
            let k = s.wrapping_sub(first);
            record(s, if (450..460).contains(&k) { 0x0001_0000 } else { 0 })
        })
        .collect();
    let datagrams = recs.chunks(per_datagram).map(|c| c.to_vec()).collect();
    let want: Vec<u64> =
        [0u64..10, 13..300, 301..600].into_iter().flatten().map(|k| first as u64 + k).collect();
    (datagrams, want, 4, 2)
}

fn check_netft(run: &std::path::Path, want: &[u64], lost: u64, dups: u64, cpu: CountsPerUnit) {
    let (lcs, r) = read_loadcell(run);
    assert!(r.has_status());
    let got: Vec<u64> = lcs.iter().map(|s| s.seq).collect();
    let diff = got.iter().zip(want).position(|(a, b)| a != b);
    assert!(
        got == want,
        "recorded {} samples, expected {}; first difference at {diff:?}",
        got.len(),
        want.len()
    );
    for s in &lcs {
        let rec = record(s.seq as u32, 0);
        let ft = cpu.to_si(&rec.counts);
        for i in 0..6 {
            // Recorded to 1 µN and 0.1 µN·m (record::PRECISION).
            let tol = if i < 3 { 0.51e-6 } else { 0.6e-7 };
            assert!((s.ft[i] - ft[i]).abs() < tol, "seq {} axis {i}", s.seq);
        }
        let k = (s.seq as u32).wrapping_sub(u32::MAX - 100);
        assert_eq!(s.status, Some(if (450..460).contains(&k) { 0x0001_0000 } else { 0 }));
    }
    check_clock(&lcs.iter().map(|s| (s.t_s, s.seq)).collect::<Vec<_>>(), 1000.0);
    assert_eq!(r.lost(), lost);
    let ev = events(run);
    let gap_total: u64 = ev
        .iter()
        .filter(|e| e.kind == "gap" && e.detail.starts_with("loadcell"))
        .map(|e| e.detail.split_whitespace().nth(1).unwrap().parse::<u64>().unwrap())
        .sum();
    assert_eq!(gap_total, lost, "{ev:#?}");
    assert_eq!(count(&ev, "duplicate") as u64, dups, "{ev:#?}");
    assert_eq!(count(&ev, "status"), 2, "{ev:#?}");
    assert_eq!(count(&ev, "bad_record"), 1, "the 40-byte datagram");
}

#[test]
fn netft_realtime_with_readcalinfo() {
    let (script, want, lost, dups) = netft_script(1);
    let (sock, peer) = netft_peer(script, 0x0002);
    let port = sock.local_addr().unwrap().port();
    // READCALINFO on TCP: lbf and lbf-in, so the file is written in imperial units.
    let ci = CalInfo {
        counts: CountsPerUnit {
            cpf: 1_000_000.0,
            cpt: 2_000_000.0,
            force_unit: ForceUnit::Lbf,
            torque_unit: TorqueUnit::LbfIn,
        },
        scale: [1; 6],
    };
    let calinfo = TcpListener::bind("127.0.0.1:0").unwrap();
    let calport = calinfo.local_addr().unwrap().port();
    let ci_thread = std::thread::spawn(move || {
        let (mut s, _) = calinfo.accept().unwrap();
        let mut req = [0u8; 20];
        std::io::Read::read_exact(&mut s, &mut req).unwrap();
        assert_eq!(req[0], 1);
        s.write_all(&netft::encode_calinfo(&ci)).unwrap();
    });
    let (lines, _) = tunnel_lines(300, &[]);
    let (taddr, tt) = tunnel_peer(lines, Duration::from_millis(1200));
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("nft");
    let lc = format!("netft://127.0.0.1:{port}?calport={calport}&rate=1000");
    let tun = format!("tcp://{taddr}?format=tunnel-text");
    runtime().block_on(acquire(config(&lc, &tun, &run, 0.8), None)).unwrap();
    let cmds = peer.join().unwrap();
    ci_thread.join().unwrap();
    tt.join().unwrap();
    assert_eq!(cmds.first(), Some(&0x0002));
    assert_eq!(cmds.last(), Some(&0x0000), "the stream is stopped at the end");
    let head = std::fs::read_to_string(run.join("loadcell.csv")).unwrap();
    assert!(head.starts_with("t_s,seq,fx_lbf,fy_lbf,fz_lbf,tx_lbfin"), "{}", &head[..60]);
    check_netft(&run, &want, lost, dups, ci.counts);
    assert!(events(&run).iter().any(|e| e.kind == "info" && e.detail.contains("READCALINFO")));
}

#[test]
fn netft_buffered_with_counts_from_the_uri_and_bias_command() {
    let (script, want, lost, dups) = netft_script(7);
    let (sock, peer) = netft_peer(script, 0x0003);
    let port = sock.local_addr().unwrap().port();
    let (lines, _) = tunnel_lines(300, &[]);
    let (taddr, tt) = tunnel_peer(lines, Duration::from_millis(1200));
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("nftb");
    let lc = format!(
        "netft://127.0.0.1:{port}?mode=buffered&cpf=1000000&cpt=1000000&force_unit=N&torque_unit=Nm&rate=1000&bias=start"
    );
    let tun = format!("tcp://{taddr}?format=tunnel-text");
    runtime().block_on(acquire(config(&lc, &tun, &run, 0.8), None)).unwrap();
    let cmds = peer.join().unwrap();
    tt.join().unwrap();
    // Bias first, then streaming is started again, as the protocol asks.
    assert_eq!(&cmds[..2], &[0x0042, 0x0003]);
    let cpu = CountsPerUnit { cpf: 1e6, cpt: 1e6, force_unit: ForceUnit::N, torque_unit: TorqueUnit::Nm };
    check_netft(&run, &want, lost, dups, cpu);
}

#[test]
fn ati_controller_and_gauge_bridge_on_pseudo_terminals() {
    use serialport::{SerialPort, TTYPort};
    let (mut lc_master, lc_slave) = TTYPort::pair().unwrap();
    let (mut tun_master, tun_slave) = TTYPort::pair().unwrap();
    let lc_path = lc_slave.name().unwrap();
    let tun_path = tun_slave.name().unwrap();
    // ATI controller lines: status + counts, one malformed line (which takes a number).
    let mut sent = Vec::new();
    let mut text = String::new();
    for k in 0..800u64 {
        if k == 123 {
            text.push_str("0, 1, 2, x, 4, 5, 6\r\n");
            continue;
        }
        let rec = wtdaq::protocol::ati_ascii::AsciiRecord {
            status: if k == 400 { 3 } else { 0 },
            counts: [k as i32 * 10, -(k as i32), 1000, 7, -7, (k % 9) as i32],
        };
        text.push_str(&wtdaq::protocol::ati_ascii::format_line(&rec));
        sent.push((k, rec));
    }
    let (tlines, good) = tunnel_lines(400, &[55]);
    let writer = std::thread::spawn(move || {
        // The recorder opens and configures the port in its own time; nothing outside it says when, so the writer starts after 300 ms.
        std::thread::sleep(Duration::from_millis(300));
        let tun_text = tlines.concat();
        let (mut a, mut b) = (text.as_bytes().chunks(512), tun_text.as_bytes().chunks(512));
        loop {
            let (x, y) = (a.next(), b.next());
            if x.is_none() && y.is_none() {
                break;
            }
            if let Some(x) = x {
                lc_master.write_all(x).unwrap();
            }
            if let Some(y) = y {
                tun_master.write_all(y).unwrap();
            }
            // Paced like a serial line, not all at once.
            std::thread::sleep(Duration::from_millis(3));
        }
        // Both instruments keep their lines open past the recording (the test's time).
        std::thread::sleep(Duration::from_millis(1200));
        drop((lc_master, tun_master));
    });
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("pty");
    let lc = format!(
        "serial://{lc_path}?baud=115200&format=ati-ascii&cpf=100&cpt=1000&force_unit=N&torque_unit=Nm&rate=1000"
    );
    let tun = format!("serial://{tun_path}?baud=115200&format=tunnel-text");
    runtime().block_on(acquire(config(&lc, &tun, &run, 1.2), None)).unwrap();
    writer.join().unwrap();
    drop((lc_slave, tun_slave));
    let (lcs, r) = read_loadcell(&run);
    assert_eq!(lcs.len(), sent.len());
    for (s, (k, rec)) in lcs.iter().zip(&sent) {
        assert_eq!(s.seq, *k, "lines are numbered as they arrive; the bad one leaves a gap");
        assert_eq!(s.status, Some(rec.status));
        assert!((s.ft[0] - rec.counts[0] as f64 / 100.0).abs() < 1e-9);
        assert!((s.ft[5] - rec.counts[5] as f64 / 1000.0).abs() < 1e-12);
    }
    assert_eq!(r.lost(), 1);
    let (ts, _) = read_tunnel(&run);
    let got: Vec<u64> = ts.iter().map(|s| s.seq.unwrap()).collect();
    assert!(
        got == good.iter().map(|g| g.seq).collect::<Vec<_>>(),
        "tunnel: {} of {} recorded",
        got.len(),
        good.len()
    );
    let ev = events(&run);
    assert_eq!(count(&ev, "bad_line"), 2, "{ev:#?}");
    assert_eq!(count(&ev, "status"), 2);
}

#[test]
fn gauge_text_on_a_pseudo_terminal_without_bias() {
    use serialport::{SerialPort, TTYPort};
    let cal = Calibration::load(FT11712).unwrap();
    let (mut master, slave) = TTYPort::pair().unwrap();
    let path = slave.name().unwrap();
    let mut text = String::new();
    let mut truth = Vec::new();
    for k in 0..500u64 {
        let ft = load_at(k, 0);
        let g = gauges_for(&cal, ft, [0.0; 6]);
        text.push_str(&format!("{k},{},{},{},{},{},{},1.25\r\n", g[0], g[1], g[2], g[3], g[4], g[5]));
        truth.push(ft);
    }
    let at = text[200..].find('\n').unwrap() + 201;
    text.insert_str(at, "1,2,3\r\n");
    let writer = std::thread::spawn(move || {
        // The recorder opens and configures the port in its own time; nothing outside it says when, so the writer starts after 300 ms.
        std::thread::sleep(Duration::from_millis(300));
        for c in text.as_bytes().chunks(300) {
            master.write_all(c).unwrap();
            // Paced like a serial line, not all at once.
            std::thread::sleep(Duration::from_millis(2));
        }
        // The bridge keeps its line open past the recording (the test's time).
        std::thread::sleep(Duration::from_millis(1600));
    });
    let (lines, _) = tunnel_lines(200, &[]);
    let (taddr, tt) = tunnel_peer(lines, Duration::from_millis(1600));
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("gt");
    let lc = format!("serial://{path}?baud=921600&format=gauge-text&cal={FT11712}&bias=none&rate=1000");
    let tun = format!("tcp://{taddr}?format=tunnel-text");
    runtime().block_on(acquire(config(&lc, &tun, &run, 1.5), None)).unwrap();
    writer.join().unwrap();
    tt.join().unwrap();
    let (lcs, _) = read_loadcell(&run);
    assert_eq!(lcs.len(), 500);
    for (s, ft) in lcs.iter().zip(&truth) {
        for i in 0..6 {
            // Recorded to 1 µN and 0.1 µN·m (record::PRECISION).
            let tol = if i < 3 { 0.51e-6 } else { 0.6e-7 };
            assert!((s.ft[i] - ft[i]).abs() < tol, "seq {} axis {i}", s.seq);
        }
    }
    let meta = RunMeta::load(&run).unwrap();
    assert_eq!(meta.extra["bias"].as_str(), Some("none"));
    assert_eq!(count(&events(&run), "bad_line"), 1);
}

#[test]
fn a_tunnel_that_goes_away_and_comes_back_is_reconnected() {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let taddr = l.local_addr().unwrap().to_string();
    let peer = std::thread::spawn(move || {
        // First connection: seqs 0..300, then the tunnel computer reboots.
        let (mut s, _) = l.accept().unwrap();
        for k in 0..300 {
            s.write_all(wtdaq::protocol::tunnel_text::format_line(&tunnel_sample(k)).as_bytes()).unwrap();
        }
        // The reboot's timing is the test's subject: the line drops 50 ms
        // after the last line, and the peer is back 450 ms later. (With
        // 300 ms, a first burst read 25 ms late on a loaded machine put the
        // second burst within the 25 ms the assertion below allows.)
        std::thread::sleep(Duration::from_millis(50));
        drop(s);
        // Back after a while, counting afresh from 0.
        std::thread::sleep(Duration::from_millis(450));
        let (mut s, _) = l.accept().unwrap();
        for k in 0..300 {
            s.write_all(wtdaq::protocol::tunnel_text::format_line(&tunnel_sample(k)).as_bytes()).unwrap();
        }
        std::thread::sleep(Duration::from_millis(1200));
    });
    let (script, _, _, _) = netft_script(1);
    let (sock, nft) = netft_peer(script, 0x0002);
    let port = sock.local_addr().unwrap().port();
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("recon");
    let lc = format!("netft://127.0.0.1:{port}?cpf=1e6&cpt=1e6&rate=1000");
    let tun = format!("tcp://{taddr}?format=tunnel-text");
    runtime().block_on(acquire(config(&lc, &tun, &run, 1.3), None)).unwrap();
    peer.join().unwrap();
    nft.join().unwrap();
    let (ts, r) = read_tunnel(&run);
    assert_eq!(ts.len(), 600, "both connections' samples are kept");
    let seqs: Vec<u64> = ts.iter().map(|s| s.seq.unwrap()).collect();
    assert_eq!(&seqs[..300], &(0..300).collect::<Vec<_>>()[..]);
    // The second segment continues after the first, leaving the outage as a gap.
    assert!(seqs[300] > 300, "{}", seqs[300]);
    assert!(seqs.windows(2).all(|w| w[1] > w[0]));
    // The first burst arrived at once (t = 0 .. 0.3 s by its sequence); the
    // second came about 500 ms of wall time later, and its samples are
    // placed there, with the seq gap matching the time gap.
    assert!(ts[300].t_s > ts[299].t_s + 0.025, "the outage shows in time: {} → {}", ts[299].t_s, ts[300].t_s);
    let gap_s = ts[300].t_s - ts[299].t_s;
    assert!(((seqs[300] - seqs[299]) as f64 / 1000.0 - gap_s).abs() < 2e-6);
    for (s, k) in ts[300..].iter().zip(0..) {
        // Recorded to 0.1 mPa (record::PRECISION).
        assert!((s.q_pa - tunnel_sample(k).q_pa).abs() < 0.51e-4);
    }
    assert_eq!(r.lost(), seqs[300] - 300);
    let ev = events(&run);
    assert!(ev.iter().any(|e| e.kind == "gap" && e.detail.contains("while disconnected")), "{ev:#?}");
    assert_eq!(count(&ev, "disconnect"), 1, "{ev:#?}");
    assert_eq!(count(&ev, "reconnect"), 1, "{ev:#?}");
}

#[test]
fn an_instrument_that_never_answers_is_a_clear_error_and_writes_nothing() {
    // A port with nobody listening.
    let dead = TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap();
    let (lines, _) = tunnel_lines(10, &[]);
    let (taddr, _tt) = tunnel_peer(lines, Duration::from_millis(10));
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("dead");
    let mut cfg = config(
        &format!("tcp://{dead}?format=gauge-frames&cal={FT11712}"),
        &format!("tcp://{taddr}?format=tunnel-text"),
        &run,
        1.0,
    );
    cfg.connect_timeout = Duration::from_millis(600);
    let t0 = Instant::now();
    let e = format!("{:#}", runtime().block_on(acquire(cfg, None)).unwrap_err());
    assert!(t0.elapsed() < Duration::from_secs(3));
    assert!(e.contains(&dead.to_string()) && e.contains("no answer after"), "{e}");
    assert!(!run.join("run.toml").exists());
    // And a silent Net F/T (UDP: nobody sends data).
    let silent = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut cfg = config(
        &format!("netft://{}?cpf=1&cpt=1", silent.local_addr().unwrap()),
        &format!("tcp://{taddr}?format=tunnel-text"),
        &run,
        1.0,
    );
    cfg.connect_timeout = Duration::from_millis(700);
    let e = format!("{:#}", runtime().block_on(acquire(cfg, None)).unwrap_err());
    assert!(e.contains("no RDT data") || e.contains("no answer"), "{e}");
}

#[test]
fn replay_plays_a_run_back_sample_for_sample() {
    // Record a run first (gauge frames + tunnel), then replay it.
    let cal = Calibration::load(FT11712).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("orig");
    {
        let (a, h) = gauge_frame_peer(&cal, [0.1; 6], Duration::from_millis(900));
        let (lines, _) = tunnel_lines(800, &[10]);
        let (taddr, tt) = tunnel_peer(lines, Duration::from_millis(900));
        let lc = format!("tcp://{a}?format=gauge-frames&cal={FT11712}&rate=1000");
        runtime()
            .block_on(acquire(config(&lc, &format!("tcp://{taddr}?format=tunnel-text"), &src, 0.6), None))
            .unwrap();
        h.join().unwrap();
        tt.join().unwrap();
    }
    let (orig_lc, _) = read_loadcell(&src);
    let (orig_tun, _) = read_tunnel(&src);
    assert_eq!(orig_lc.len(), 1000, "{:#?}", events(&src));
    for (speed, name) in [("max", "fast"), ("4", "x4")] {
        let out = dir.path().join(name);
        let uri = format!("replay:{}?speed={speed}", src.display());
        let t0 = Instant::now();
        let s = runtime().block_on(acquire(config(&uri, &uri, &out, 30.0), None)).unwrap();
        let took = t0.elapsed().as_secs_f64();
        assert!(s.recorder.stop_reason.contains("ended"), "{}", s.recorder.stop_reason);
        let (lcs, r) = read_loadcell(&out);
        assert!(r.has_gauges());
        assert_eq!(lcs.len(), orig_lc.len());
        for (a, b) in lcs.iter().zip(&orig_lc) {
            assert_eq!(a.seq, b.seq);
            assert_eq!(a.gauges_v, b.gauges_v);
            for i in 0..6 {
                assert!((a.ft[i] - b.ft[i]).abs() < 1e-12);
            }
            assert!((a.t_s - lcs[0].t_s - (b.t_s - orig_lc[0].t_s)).abs() < 2e-6);
        }
        let (ts, tr) = read_tunnel(&out);
        assert_eq!(ts.len(), orig_tun.len());
        assert_eq!(tr.lost(), 1, "the original's gap is still a gap");
        for (a, b) in ts.iter().zip(&orig_tun) {
            assert_eq!(a.seq, b.seq);
            assert!((a.q_pa - b.q_pa).abs() < 1e-9);
        }
        let recorded_s = orig_lc.last().unwrap().t_s - orig_lc[0].t_s;
        if speed == "4" {
            assert!(took > recorded_s / 4.0 * 0.8, "x4 took {took} s for {recorded_s} s of data");
        } else {
            assert!(took < 5.0);
        }
    }
}

#[test]
fn a_silent_net_ft_is_restarted_and_keeps_its_numbers() {
    // The sensor streams 200 records, goes quiet (a cable pulled), and when
    // asked again resumes with the counter it reached meanwhile.
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let port = sock.local_addr().unwrap().port();
    let peer = std::thread::spawn(move || {
        sock.set_read_timeout(Some(Duration::from_secs(3))).unwrap();
        let mut buf = [0u8; 64];
        let mut t_first: Option<Instant> = None;
        let mut resumed_at = None;
        while let Ok((n, from)) = sock.recv_from(&mut buf) {
            let (cmd, _) = netft::decode_request(&buf[..n]).unwrap();
            match (cmd, t_first) {
                (0x0002, None) => {
                    t_first = Some(Instant::now());
                    for k in 0..200u32 {
                        sock.send_to(&record(1000 + k, 0).encode(), from).unwrap();
                    }
                }
                (0x0002, Some(t0)) if resumed_at.is_none() => {
                    let s0 = 1000 + (t0.elapsed().as_secs_f64() * 1000.0) as u32;
                    resumed_at = Some(s0);
                    for k in 0..200u32 {
                        sock.send_to(&record(s0 + k, 0).encode(), from).unwrap();
                    }
                }
                (0, _) => break,
                _ => {}
            }
        }
        resumed_at
    });
    // A tunnel that keeps streaming, so only the load cell goes quiet.
    let tl = TcpListener::bind("127.0.0.1:0").unwrap();
    let taddr = tl.local_addr().unwrap().to_string();
    let tunnel = std::thread::spawn(move || {
        let Some(mut s) = accept_within(&tl, Duration::from_secs(5)) else { return };
        for k in 0..1500 {
            let l = wtdaq::protocol::tunnel_text::format_line(&tunnel_sample(k));
            if s.write_all(l.as_bytes()).is_err() {
                return;
            }
            // Real-time pacing, 1 kHz (the test's time).
            std::thread::sleep(Duration::from_millis(1));
        }
    });
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("quiet");
    let mut cfg = config(
        &format!("netft://127.0.0.1:{port}?cpf=1e6&cpt=1e6&rate=1000"),
        &format!("tcp://{taddr}?format=tunnel-text"),
        &run,
        1.2,
    );
    cfg.stall_timeout = Duration::from_millis(300);
    runtime().block_on(acquire(cfg, None)).unwrap();
    let s0 = peer.join().unwrap().expect("the sensor was asked to stream again") as u64;
    tunnel.join().unwrap();
    let (lcs, r) = read_loadcell(&run);
    let seqs: Vec<u64> = lcs.iter().map(|s| s.seq).collect();
    let want: Vec<u64> = (1000..1200).chain(s0..s0 + 200).collect();
    assert_eq!(seqs, want, "the device's numbers are kept across the restart");
    assert_eq!(r.lost(), s0 - 1200);
    check_clock(&lcs.iter().map(|s| (s.t_s, s.seq)).collect::<Vec<_>>(), 1000.0);
    let ev = events(&run);
    let lc_ev = |k: &str| ev.iter().filter(|e| e.kind == k && e.detail.starts_with("loadcell")).count();
    // Quiet again after its 200 records: a second disconnect, not answered.
    assert_eq!((lc_ev("disconnect"), lc_ev("reconnect")), (2, 1), "{ev:#?}");
    let gap =
        ev.iter().find(|e| e.kind == "gap" && e.detail.contains("while disconnected")).expect("a gap event");
    assert!(
        gap.detail.contains(&format!("{} samples lost (seq 1200..={})", s0 - 1200, s0 - 1)),
        "{}",
        gap.detail
    );
    assert!(ev.iter().any(|e| e.kind == "disconnect" && e.detail.contains("no data for 0.3 s")));
}
