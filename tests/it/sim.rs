//! Loopback tests of the virtual rig: minimal clients written here (raw tokio
//! sockets, a pseudo-terminal) decode what `wtdaq sim` sends and check the
//! framing, CRCs, checksums, sequence continuity, the injected faults, and
//! that the physics arrive intact (the calibration path gives back the forces
//! of the ground truth).

use crate::support;
use std::time::Duration;

use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpStream, UdpSocket};

use wtdaq::sim::LOADCELL_RATE_HZ;
use wtdaq::sim::{AirModel, TunnelModel};
use wtdaq::sim::{ClockStart, Faults, LoadcellProtocol, Rig, RigConfig, SimSchedule, Transport, truth};

const CRC: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740);

/// A short run: 1 s wind-off, one 300 Pa hold of 2 s after a 0.5 s transition, 0.5 s back, 1 s wind-off (5 s of device time).
fn short() -> SimSchedule {
    SimSchedule { wind_off_s: 1.0, transition_s: 0.5, setpoints: vec![(300.0, 2.0)] }
}

fn cfg(loadcell: LoadcellProtocol, speed: f64) -> RigConfig {
    RigConfig {
        schedule: short(),
        speed,
        loadcell,
        clock: ClockStart::FirstConnect,
        cal_path: Some(tempfile::NamedTempFile::new().unwrap().into_temp_path().keep().unwrap()),
        ..RigConfig::default()
    }
}

/// Read a TCP stream to its end (bounded in time).
async fn read_all(addr: std::net::SocketAddr) -> Vec<u8> {
    let mut s = TcpStream::connect(addr).await.unwrap();
    let mut buf = Vec::new();
    tokio::time::timeout(Duration::from_secs(30), s.read_to_end(&mut buf)).await.unwrap().unwrap();
    buf
}

/// A decoded gauge frame: its first seq and the volts of each sample.
type Frame = (u32, Vec<[f32; 6]>);

/// Decoded gauge frames and the bad-CRC count.
fn decode_frames(b: &[u8]) -> (Vec<Frame>, usize) {
    let (mut out, mut bad, mut i) = (Vec::new(), 0, 0);
    while i + 12 <= b.len() {
        if b[i] != 0xA5 || b[i + 1] != 0x5A {
            i += 1;
            continue;
        }
        assert_eq!(b[i + 2], 1, "version");
        let c = b[i + 3] as usize;
        assert_eq!(c, 6);
        let seq = u32::from_le_bytes(b[i + 4..i + 8].try_into().unwrap());
        let n = u16::from_le_bytes(b[i + 8..i + 10].try_into().unwrap()) as usize;
        let end = i + 10 + 4 * c * n;
        assert!(end + 2 <= b.len(), "truncated frame");
        let crc = u16::from_le_bytes(b[end..end + 2].try_into().unwrap());
        if crc != CRC.checksum(&b[i + 2..end]) {
            bad += 1;
            i += 1; // resynchronise on the next sync
            continue;
        }
        let samples = (0..n)
            .map(|k| {
                std::array::from_fn(|ch| {
                    let o = i + 10 + 4 * (k * c + ch);
                    f32::from_le_bytes(b[o..o + 4].try_into().unwrap())
                })
            })
            .collect();
        out.push((seq, samples));
        i = end + 2;
    }
    (out, bad)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn gauge_frames_carry_calibrated_truth_and_injected_faults() {
    let mut c = cfg(LoadcellProtocol::GaugeFrames, 10.0);
    c.alpha_deg = 10.0;
    c.beta_deg = 5.0;
    c.loadcell_faults = Faults { drop_rate: 0.03, corrupt_rate: 0.05, ..Faults::none() };
    let rig = Rig::start(c).unwrap();
    let cal_path = rig.cal_path.clone().unwrap();
    assert!(rig.loadcell_uri.ends_with(&format!("cal={}", cal_path.display())));
    assert!(rig.loadcell_uri.starts_with("tcp://127.0.0.1:"), "{}", rig.loadcell_uri);
    assert!(rig.loadcell_uri.contains("?format=gauge-frames&cal="), "{}", rig.loadcell_uri);
    let bytes = read_all(rig.loadcell_addr.unwrap()).await;
    let (frames, bad) = decode_frames(&bytes);
    let report = rig.shutdown();
    let lc = report.loadcell;
    assert_eq!(bad as u64, lc.units_corrupted, "every corrupted frame fails its CRC");
    assert!(lc.units_corrupted > 0 && lc.units_dropped > 0, "{lc:?}");
    // Sequence: starts at 0 (first connect starts the clock), gaps only where frames were lost.
    assert_eq!(frames[0].0, 0);
    let mut gaps = 0u64;
    let mut expect = 0u64;
    for (seq, s) in &frames {
        assert!(*seq as u64 >= expect, "sequence went backwards");
        gaps += *seq as u64 - expect;
        expect = *seq as u64 + s.len() as u64;
    }
    let end = (5.0 * LOADCELL_RATE_HZ) as u64;
    assert!(expect <= end && expect > end - 1000, "the stream runs to the end of the schedule");
    assert_eq!(gaps + (end - expect), lc.samples_dropped + lc.samples_corrupted);
    assert_eq!(lc.samples_sent + lc.samples_dropped, end);

    // The calibration path: the URI's .cal turns volts back into the truth's forces.
    let cal = wtdaq::calibration::Calibration::load(&cal_path).unwrap();
    let window = |t0: f64, t1: f64| {
        let mut sum = [0.0; 6];
        let mut n = 0.0;
        for (seq, s) in &frames {
            for (k, g) in s.iter().enumerate() {
                let t = (*seq as f64 + k as f64) / LOADCELL_RATE_HZ;
                if t >= t0 && t < t1 {
                    for i in 0..6 {
                        sum[i] += g[i] as f64;
                    }
                    n += 1.0;
                }
            }
        }
        (sum.map(|x| x / n), n)
    };
    let (bias, nb) = window(0.0, 0.9);
    let (hold, nh) = window(2.0, 3.4);
    assert!(nb > 7000.0 && nh > 11000.0, "{nb} {nh}");
    let ft_b = cal.apply(&hold, &bias);
    let f_o = wtdaq::frames::to_tunnel([ft_b[0], ft_b[1], ft_b[2]], 10.0, 5.0);
    // Truth over the same window, from the rig's own public physics.
    let tm = TunnelModel::new(&short(), AirModel::default(), 0.004, 1);
    let (mut q, mut re) = (0.0, 0.0);
    let m = 1400;
    for k in 0..m {
        let st = tm.state(2.0 + 1.4 * k as f64 / m as f64);
        q += st.q_pa / m as f64;
        re += wtdaq::sim::re_eff(&st, 0.08, 1.2515) / m as f64;
    }
    let model = truth::model_force_n("sphere", q, re, 0.08).unwrap();
    let sting = truth::sting_force_n(q, 10.0, 5.0);
    for i in 0..3 {
        let want = model[i] + sting[i];
        assert!((f_o[i] - want).abs() < 0.005, "axis {i}: measured {f_o:?}, truth {want} (q {q})");
    }
}

/// Check a tunnel line's checksum; `Some(fields)` when it is good.
fn tunnel_fields(line: &str) -> Option<Vec<f64>> {
    let (body, hh) = line.split_once('*')?;
    let x = body.bytes().fold(0u8, |a, b| a ^ b);
    if u8::from_str_radix(hh.trim(), 16).ok()? != x {
        return None;
    }
    body.split(',').map(|f| f.parse::<f64>().ok()).collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tunnel_text_checksums_sequence_and_physics() {
    let mut c = cfg(LoadcellProtocol::GaugeText, 10.0);
    c.tunnel_faults = Faults { drop_rate: 0.01, corrupt_rate: 0.02, ..Faults::none() };
    let rig = Rig::start(c).unwrap();
    assert!(rig.tunnel_uri.ends_with("?format=tunnel-text"), "{}", rig.tunnel_uri);
    // The tunnel client connects first and starts the clock (seq 0); the load
    // cell's client comes once the first tunnel byte has arrived.
    let mut ts = TcpStream::connect(rig.tunnel_addr.unwrap()).await.unwrap();
    let mut tun = vec![0u8; 1];
    ts.read_exact(&mut tun).await.unwrap();
    let lc_task = tokio::spawn(read_all(rig.loadcell_addr.unwrap()));
    tokio::time::timeout(Duration::from_secs(30), ts.read_to_end(&mut tun)).await.unwrap().unwrap();
    let lc = lc_task.await.unwrap();
    let report = rig.shutdown();
    let text = String::from_utf8(tun).unwrap();
    let (mut bad, mut prev, mut gaps, mut n) = (0u64, None::<u64>, 0u64, 0u64);
    let mut hold = Vec::new();
    for line in text.lines() {
        let Some(f) = tunnel_fields(line) else {
            bad += 1;
            continue;
        };
        assert_eq!(f.len(), 7, "{line}");
        let seq = f[0] as u64;
        match prev {
            Some(p) => {
                assert!(seq > p);
                gaps += seq - p - 1;
            }
            None => gaps += seq,
        }
        prev = Some(seq);
        n += 1;
        let (q_psf, q_pa, t_f, t_c, rho, v) = (f[1], f[2], f[3], f[4], f[5], f[6]);
        assert!((wtdaq::units::psf_to_pa(q_psf) - q_pa).abs() < 0.01, "{line}");
        assert!((wtdaq::units::degc_to_degf(t_c) - t_f).abs() < 0.002, "{line}");
        let rho_ideal = 100_900.0 / (287.052_87 * wtdaq::units::degc_to_k(t_c));
        assert!((rho - rho_ideal).abs() < 2e-5, "ideal gas: {line}");
        if q_pa > 1.0 {
            assert!((v - (2.0 * q_pa / rho).sqrt()).abs() < 1e-3, "{line}");
        }
        let t = seq as f64 / 1000.0;
        if (2.0..3.4).contains(&t) {
            hold.push(q_pa);
        }
        if !(0.95..4.6).contains(&t) {
            assert!(q_pa.abs() < 0.5, "wind off at both ends: {line}");
        }
    }
    let t = report.tunnel;
    assert_eq!(bad, t.units_corrupted, "corrupted lines fail their checksum");
    assert!(t.units_corrupted > 0 && t.units_dropped > 0);
    let last = prev.unwrap();
    assert_eq!(gaps + (4999 - last), t.samples_dropped + t.units_corrupted);
    assert_eq!(n + bad + t.samples_dropped, 5000);
    let mean = hold.iter().sum::<f64>() / hold.len() as f64;
    assert!((mean / 300.0 - 1.0).abs() < 0.01, "held q {mean}");

    // Gauge text: seq and six volts a line, continuous (no faults asked on the
    // load cell) from the moment its client connected.
    let text = String::from_utf8(lc).unwrap();
    let mut expect = text.split(',').next().unwrap().parse::<u64>().unwrap();
    assert!(expect < 5000, "connected within 0.5 s of device time: {expect}");
    for line in text.lines() {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f.len(), 7, "{line}");
        assert_eq!(f[0].parse::<u64>().unwrap(), expect);
        assert!(f[1..].iter().all(|g| g.parse::<f64>().unwrap().abs() < 10.0));
        expect += 1;
    }
    assert_eq!(expect, 50_000);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn disconnect_drops_the_client_and_seq_jumps_on_reconnect() {
    let mut c = cfg(LoadcellProtocol::GaugeFrames, 10.0);
    c.loadcell_faults = Faults { disconnect_at_s: Some(1.5), disconnect_for_s: 0.5, ..Faults::none() };
    let rig = Rig::start(c).unwrap();
    let addr = rig.loadcell_addr.unwrap();
    let first = read_all(addr).await;
    let (f1, bad1) = decode_frames(&first);
    let last1 = f1.last().map(|(s, v)| *s as u64 + v.len() as u64).unwrap();
    assert_eq!(last1, 15_000, "the connection drops at 1.5 s");
    let second = read_all(addr).await;
    let (f2, bad2) = decode_frames(&second);
    let report = rig.shutdown();
    assert_eq!(bad1 + bad2, 0);
    let jump = f2[0].0 as u64 - last1;
    let lc = report.loadcell;
    assert_eq!(lc.disconnects, 1);
    assert_eq!(lc.connections, 2);
    assert_eq!(lc.samples_lost_offline, jump);
    assert!(jump >= 5000, "away for 0.5 s of device time: {jump}");
    let last2 = f2.last().map(|(s, v)| *s as u64 + v.len() as u64).unwrap();
    assert_eq!(last2, 50_000);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn netft_rdt_streams_biases_and_reports_calinfo() {
    let mut c = cfg(LoadcellProtocol::NetFt, 2.5);
    c.loadcell_faults = Faults { drop_rate: 0.02, corrupt_rate: 0.02, ..Faults::none() };
    let rig = Rig::start(c).unwrap();
    assert!(
        rig.loadcell_uri.ends_with("?mode=buffered&cpf=1000000&cpt=1000000&force_unit=N&torque_unit=Nm"),
        "{}",
        rig.loadcell_uri
    );
    // READCALINFO.
    let mut t = TcpStream::connect(rig.netft_calinfo_addr.unwrap()).await.unwrap();
    let mut req = [0u8; 20];
    req[0] = 1;
    t.write_all(&req).await.unwrap();
    let mut rep = [0u8; 24];
    t.read_exact(&mut rep).await.unwrap();
    assert_eq!(&rep[0..4], &[0x12, 0x34, 2, 3], "header, N, N-m");
    assert_eq!(u32::from_be_bytes(rep[4..8].try_into().unwrap()), 1_000_000);
    assert_eq!(u32::from_be_bytes(rep[8..12].try_into().unwrap()), 1_000_000);

    let u = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    u.connect(rig.loadcell_addr.unwrap()).await.unwrap();
    let request = |cmd: u16, n: u32| {
        let mut b = [0u8; 8];
        b[0..2].copy_from_slice(&0x1234u16.to_be_bytes());
        b[2..4].copy_from_slice(&cmd.to_be_bytes());
        b[4..8].copy_from_slice(&n.to_be_bytes());
        b
    };
    // Real-time mode for a counted 20 records: one record per datagram.
    u.send(&request(0x0002, 20)).await.unwrap();
    let mut buf = vec![0u8; 4096];
    let mut rt_records = 0;
    while let Ok(Ok(n)) = tokio::time::timeout(Duration::from_millis(200), u.recv(&mut buf)).await {
        assert!(n == 36 || n == 31, "one record (or a truncated one) per datagram: {n}");
        rt_records += 1;
        if rt_records == 20 {
            break;
        }
    }
    assert!((15..=20).contains(&rt_records), "{rt_records}");
    // Bias at wind-off, then buffered streaming to the end.
    u.send(&request(0x0042, 0)).await.unwrap();
    u.send(&request(0x0003, 0)).await.unwrap();
    let (mut bad, mut prev, mut gaps) = (0u64, None::<u32>, 0u64);
    let mut wind_off = Vec::new();
    let mut hold = Vec::new();
    while let Ok(Ok(n)) = tokio::time::timeout(Duration::from_millis(500), u.recv(&mut buf)).await {
        if n % 36 != 0 {
            bad += 1;
            continue;
        }
        for r in buf[..n].chunks(36) {
            let w = |i: usize| u32::from_be_bytes(r[i..i + 4].try_into().unwrap());
            let ft_seq = w(4);
            assert_eq!(w(8), 0, "status healthy");
            if let Some(p) = prev {
                assert!(ft_seq.wrapping_sub(p) as i32 > 0, "in order");
                gaps += (ft_seq.wrapping_sub(p) - 1) as u64;
            }
            prev = Some(ft_seq);
            let fy = w(16) as i32 as f64 / 1e6;
            let t = ft_seq as f64 / 1e4;
            if t < 0.9 {
                wind_off.push(fy);
            } else if (2.0..3.4).contains(&t) {
                hold.push(fy);
            }
        }
    }
    let report = rig.shutdown();
    let lc = report.loadcell;
    assert!(bad > 0 && bad <= lc.units_corrupted, "truncated datagrams: {bad} of {}", lc.units_corrupted);
    assert!(gaps > 0);
    let mean = |v: &Vec<f64>| v.iter().sum::<f64>() / v.len() as f64;
    assert!(mean(&wind_off).abs() < 0.01, "biased at wind-off: {}", mean(&wind_off));
    // At α = β = 0 the drag is Fy: sphere plus sting at about 300 Pa.
    let want = truth::model_force_n("sphere", 300.0, 1.8e5, 0.08).unwrap()[1]
        + truth::sting_force_n(300.0, 0.0, 0.0)[1];
    assert!((mean(&hold) / want - 1.0).abs() < 0.03, "Fy {} vs {want}", mean(&hold));
    // The sample noise is the Gamma's resolution, 1/40 N (thesis Table 3.2).
    let sd = (hold.iter().map(|f| (f - mean(&hold)).powi(2)).sum::<f64>() / hold.len() as f64).sqrt();
    assert!((0.6 / 40.0..3.0 / 40.0).contains(&sd), "Fy noise {sd} N");
}

/// Read lines from a pty slave until `n` lines or the time runs out.
fn read_pty_lines(path: &str, n: usize) -> Vec<String> {
    use std::io::BufRead;
    let port = serialport::new(path, 921_600).timeout(Duration::from_millis(2000)).open_native().unwrap();
    let mut r = std::io::BufReader::new(port);
    let mut out = Vec::new();
    let mut line = String::new();
    while out.len() < n {
        line.clear();
        match r.read_line(&mut line) {
            Ok(0) | Err(_) => break,
            Ok(_) => out.push(line.clone()),
        }
    }
    out
}

#[test]
fn ati_ascii_and_tunnel_text_on_pseudo_terminals() {
    let mut c = cfg(LoadcellProtocol::AtiAscii, 2.0);
    c.tunnel = Transport::Pty;
    c.clock = ClockStart::Immediate;
    let rig = Rig::start(c).unwrap();
    let lpath = rig.loadcell_uri.strip_prefix("serial://").unwrap().split('?').next().unwrap().to_string();
    let tpath = rig.tunnel_uri.strip_prefix("serial://").unwrap().split('?').next().unwrap().to_string();
    assert!(rig.loadcell_uri.contains("format=ati-ascii&cpf=1000&cpt=20000"), "{}", rig.loadcell_uri);
    assert!(rig.tunnel_uri.contains("format=tunnel-text"), "{}", rig.tunnel_uri);
    let t = std::thread::spawn(move || read_pty_lines(&tpath, 200));
    let lines = read_pty_lines(&lpath, 2000);
    let tlines = t.join().unwrap();
    rig.shutdown();
    assert!(lines.len() >= 1000, "{}", lines.len());
    // The first line may be cut (the reader came mid-stream); the rest are whole.
    for l in &lines[1..] {
        assert!(l.ends_with("\r\n"), "{l:?}");
        let f: Vec<i64> = l.trim_end().split(',').map(|x| x.trim().parse().unwrap()).collect();
        assert_eq!(f.len(), 7, "{l:?}");
        assert_eq!(f[0], 0, "status");
        // Wind-off F/T counts: the weights and gauge offsets, well within range.
        assert!(f[1..4].iter().all(|c| c.abs() < 130 * 1000));
    }
    assert!(tlines.len() >= 100);
    let mut prev = None;
    for l in &tlines[1..] {
        let f = tunnel_fields(l.trim_end()).unwrap_or_else(|| panic!("bad line {l:?}"));
        if let Some(p) = prev {
            assert_eq!(f[0], p + 1.0);
        }
        prev = Some(f[0]);
    }
}

#[test]
fn cli_reads_a_plan_schedule_prints_uris_and_runs_to_the_end() {
    use std::io::{BufRead, Read};
    let dir = tempfile::tempdir().unwrap();
    let sched = dir.path().join("plan.toml");
    std::fs::write(
        &sched,
        "format = \"wtdaq-schedule/1\"\nwind_off_s = 1.0\ntransition_s = 0.5\n\n\
         [[setpoint]]\nq_pa = 57.456\nhold_s = 1.0\n\n[[setpoint]]\nq_pa = 200.0\nhold_s = 1.0\n",
    )
    .unwrap();
    let mut child = std::process::Command::new(support::cli::bin())
        .args(["sim", "--model", "box-kite", "--speed", "10", "--wait-for-client", "--schedule"])
        .arg(&sched)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = std::io::BufReader::new(child.stdout.take().unwrap());
    let mut kv = std::collections::BTreeMap::new();
    for _ in 0..3 {
        let mut l = String::new();
        out.read_line(&mut l).unwrap();
        let (k, v) = l.trim_end().split_once('=').unwrap();
        kv.insert(k.to_string(), v.to_string());
    }
    assert_eq!(kv["duration-s"], "5.5");
    assert!(kv["loadcell-uri"].contains("format=gauge-frames&cal="), "{kv:?}");
    let addr = kv["tunnel-uri"].strip_prefix("tcp://").unwrap().split('?').next().unwrap().to_string();
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    let mut text = String::new();
    s.read_to_string(&mut text).unwrap();
    assert_eq!(text.lines().count(), 5500, "5.5 s of tunnel at 1 kHz");
    let status = child.wait().unwrap();
    let mut err = String::new();
    child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    assert!(status.success(), "{err}");
    assert!(err.contains("schedule complete"), "{err}");
}

#[test]
fn cli_names_the_bad_schedule_file() {
    let dir = tempfile::tempdir().unwrap();
    let sched = dir.path().join("bad.toml");
    std::fs::write(&sched, "format = \"wtdaq-schedule/1\"\nwind_off_s = 1.0\n").unwrap();
    let o = support::cli::cmd().args(["sim", "--schedule"]).arg(&sched).output().unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.toml"), "{err}");
    let o = support::cli::cmd().args(["sim", "--model", "teapot"]).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("teapot"));
    let o = support::cli::cmd().args(["sim", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&o.stdout);
    assert!(help.contains("Examples:") && help.contains("wtdaq sim --model box-kite"), "{help}");
    let o = support::cli::cmd().args(["sim", "--drop-rate", "1.5"]).output().unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("probability"));
}

/// Mean gauges of a run over device-time windows, and the mean reported tunnel channels.
fn run_means(
    model: &str,
    d: f64,
    a: f64,
    b: f64,
    sched: &SimSchedule,
    windows: &[(f64, f64)],
) -> Vec<([f64; 6], [f64; 4])> {
    use wtdaq::sim::generators::Rng;
    use wtdaq::sim::generators::{LoadcellGen, LoadcellModel};
    use wtdaq::sim::generators::{TunnelNoise, report};
    let tm = TunnelModel::new(sched, AirModel::default(), 0.004, 11);
    let mut g = LoadcellGen::new(LoadcellModel::new(model, d, a, b, 1.2515, 11), tm.clone(), 5);
    let mut rng = Rng::new(3);
    windows
        .iter()
        .map(|&(t0, t1)| {
            let (s0, s1) = ((t0 * 1e4) as u64, (t1 * 1e4) as u64);
            let mut sum = [0.0; 6];
            for s in s0..s1 {
                let o = g.sample(s);
                for i in 0..6 {
                    sum[i] += o.gauges_v[i];
                }
            }
            let n = (s1 - s0) as f64;
            // Tunnel: q, T, rho, v means of the reported channels.
            let mut tun = [0.0; 4];
            let m = ((t1 - t0) * 1e3) as u64;
            for k in 0..m {
                let c = report(&tm.state(t0 + k as f64 / 1e3), 100_900.0, &TunnelNoise::default(), &mut rng);
                for (i, x) in [c.q_pa, c.t_c, c.rho_kgm3, c.v_ms].into_iter().enumerate() {
                    tun[i] += x / m as f64;
                }
            }
            (sum.map(|x| x / n), tun)
        })
        .collect()
}

#[test]
fn closed_loop_coefficients_through_tare_rotation_and_calibration() {
    // Every other thesis set-point (four), short holds; model and tare at α = 20°, β = 10°.
    let full = SimSchedule::default_thesis();
    let sched = SimSchedule {
        wind_off_s: 2.0,
        transition_s: 1.0,
        setpoints: full.setpoints.iter().step_by(2).map(|&(q, _)| (q, 3.0)).collect(),
    };
    let (a, b, d) = (20.0, 10.0, 0.08);
    let mut windows = vec![(0.0, 1.9)];
    windows.extend(sched.holds().iter().map(|&(t0, t1, _)| (t0 + 0.3, t1)));
    let cal = wtdaq::calibration::Calibration::parse(&wtdaq::sim::sim_cal_xml(), "sim.cal").unwrap();
    for model in ["sphere", "box-kite", "ted1"] {
        let run = run_means(model, d, a, b, &sched, &windows);
        let tare = run_means("sting", 0.0127, a, b, &sched, &windows);
        for p in 1..windows.len() {
            let fm = cal.apply(&run[p].0, &run[0].0);
            let ft = cal.apply(&tare[p].0, &tare[0].0);
            let (q, t_c, rho, v) = (run[p].1[0], run[p].1[1], run[p].1[2], run[p].1[3]);
            // Tare at the same q: scale the sting's force by the q ratio of the two runs.
            let qt = tare[p].1[0];
            let fb: [f64; 3] = std::array::from_fn(|i| fm[i] - ft[i] * q / qt);
            let fo = wtdaq::frames::to_tunnel(fb, a, b);
            let s = wtdaq::air::disc_area(d);
            let c: [f64; 3] = fo.map(|f| f / (q * s));
            let mu = wtdaq::air::sutherland_mu_air(t_c + 273.15);
            let re_eff = 1.2515 * wtdaq::air::reynolds(rho, v, d, mu);
            let want = truth::coefficients(model, re_eff).unwrap();
            assert!(
                (c[1] / want[1] - 1.0).abs() < 0.01,
                "{model} q {q:.1}: cd {} vs truth {}",
                c[1],
                want[1]
            );
            assert!(
                (c[0] - want[0]).abs() < 0.01 && (c[2] - want[2]).abs() < 0.01,
                "{model} q {q:.1}: {c:?} vs {want:?}"
            );
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn same_seed_same_bytes() {
    let run = |seed: u64| async move {
        let mut c = cfg(LoadcellProtocol::GaugeFrames, 20.0);
        c.seed = seed;
        c.loadcell_faults = Faults { drop_rate: 0.01, corrupt_rate: 0.01, ..Faults::none() };
        let rig = Rig::start(c).unwrap();
        let b = read_all(rig.loadcell_addr.unwrap()).await;
        rig.shutdown();
        b
    };
    let (a, b) = (run(4).await, run(4).await);
    assert_eq!(a.len(), b.len());
    assert!(a == b, "a seeded run is reproducible byte for byte");
    assert!(run(5).await != a);
}

/// The rig paces itself to its slowest reader: while the load cell's client
/// reads nothing (TCP's flow control holds the rig's writes), the tunnel is
/// held back instead of running through its schedule by the host's clock;
/// once the load cell is read again both streams run to the end of the
/// schedule with every sample, none skipped for having been late.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_rig_waits_for_its_slowest_reader() {
    let mut c = cfg(LoadcellProtocol::GaugeFrames, 40.0);
    // 60 device s: 1.5 host s at 40 times real time.
    c.schedule = SimSchedule { wind_off_s: 20.0, transition_s: 5.0, setpoints: vec![(300.0, 10.0)] };
    let rig = Rig::start(c).unwrap();
    // The tunnel's client starts the clock (seq 0) and reads all along.
    let mut ts = TcpStream::connect(rig.tunnel_addr.unwrap()).await.unwrap();
    let mut tun = vec![0u8; 1];
    ts.read_exact(&mut tun).await.unwrap();
    let started = std::time::Instant::now();
    let tun_task = tokio::spawn(async move {
        tokio::time::timeout(Duration::from_secs(60), ts.read_to_end(&mut tun)).await.unwrap().unwrap();
        tun
    });
    // The load cell's client takes little at a time and, for now, nothing.
    let sock = tokio::net::TcpSocket::new_v4().unwrap();
    sock.set_recv_buffer_size(64 * 1024).unwrap();
    let mut lc = sock.connect(rig.loadcell_addr.unwrap()).await.unwrap();
    // Twice the schedule's host time: by the host's clock the tunnel is through.
    tokio::time::sleep(Duration::from_secs(3)).await;
    let tunnel_sent = rig.tunnel_counts().samples_sent;
    let loadcell_sent = rig.loadcell_counts().samples_sent;
    assert!(started.elapsed() >= Duration::from_secs(3));
    eprintln!(
        "while the load cell was not read: tunnel {tunnel_sent} of 60000, load cell {loadcell_sent} of 600000"
    );
    assert!(tunnel_sent < 60_000, "the tunnel waited for the load cell's reader");
    assert!(loadcell_sent < 600_000, "the load cell's reader held it back");
    let mut frames = Vec::new();
    tokio::time::timeout(Duration::from_secs(60), lc.read_to_end(&mut frames)).await.unwrap().unwrap();
    let tun = tun_task.await.unwrap();
    let report = rig.shutdown();
    // Every tunnel line, in order, from the first to the last of the schedule.
    let seqs: Vec<u64> =
        String::from_utf8(tun).unwrap().lines().map(|l| tunnel_fields(l).unwrap()[0] as u64).collect();
    assert_eq!(seqs.first(), Some(&0));
    assert!(seqs.windows(2).all(|w| w[1] == w[0] + 1), "no tunnel sample skipped");
    assert_eq!(seqs.last(), Some(&59_999));
    // Every load-cell frame, in order, to the end.
    let (f, bad) = decode_frames(&frames);
    assert_eq!(bad, 0);
    assert!(f.windows(2).all(|w| w[1].0 as usize == w[0].0 as usize + w[0].1.len()), "no frame skipped");
    let last = f.last().map(|(s, v)| *s as u64 + v.len() as u64).unwrap();
    assert_eq!(last, 600_000);
    assert_eq!(report.loadcell.samples_lost_offline + report.tunnel.samples_lost_offline, 0);
    // While held, the tunnel was at most the slack (0.1 s of host time: 4
    // device s at speed 40) and one chunk (20 ms of host time: 0.8 device s)
    // ahead of the load cell's samples made (those TCP took and the write it
    // was blocked in).
    let loadcell_s = (f[0].0 as u64 + loadcell_sent) as f64 / 10_000.0;
    let ahead_s = tunnel_sent as f64 / 1000.0 - loadcell_s;
    assert!(ahead_s <= 4.8 + 1e-9, "the tunnel ran {ahead_s} s ahead of the load cell");
}
