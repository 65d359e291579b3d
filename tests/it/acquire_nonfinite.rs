//! Hostile instrument data over real loopback sockets: gauge frames whose
//! CRC is good but whose volts are NaN or infinite (during the bias window
//! and mid-run), and a tunnel that sends a 5 KB garbage line and a NaN q.
//! Nothing non-finite may reach the run or the bias, every dropped sample is
//! counted (`bad_records`, in `run.toml`'s `[recorded]` too) and logged, and
//! no event copies the garbage whole.

use std::io::Write;
use std::net::TcpListener;
use std::time::Duration;

use crate::support::acquire::*;
use wtdaq::acquire::acquire;
use wtdaq::protocol::gauge;
use wtdaq::record::RunMeta;

/// A diagonal calibration: 10 N per gauge volt on the forces, 1 N·m per volt on the torques.
const DIAGONAL_CAL: &str = r#"<FTSensor Serial="NF1" BodyStyle="Test" NumGages="6" CalFileVersion="1.1">
<Calibration ForceUnits="N" TorqueUnits="N-m" DistUnits="m">
<UserAxis Name="Fx" values="10 0 0 0 0 0" max="500"/><UserAxis Name="Fy" values="0 10 0 0 0 0" max="500"/>
<UserAxis Name="Fz" values="0 0 10 0 0 0" max="500"/><UserAxis Name="Tx" values="0 0 0 1 0 0" max="50"/>
<UserAxis Name="Ty" values="0 0 0 0 1 0" max="50"/><UserAxis Name="Tz" values="0 0 0 0 0 1" max="50"/>
</Calibration></FTSensor>
"#;

#[test]
fn non_finite_gauge_volts_with_a_good_crc_never_reach_the_run_or_the_bias() {
    const N: u64 = 2000; // 2 s at 1 kHz; the bias takes the first 500
    let bias = [0.2, -0.1, 0.05, 0.3, -0.2, 0.1];
    let fz_on = 12.0; // N, from sample 1000 on
    // NaN and ±inf samples: three in the bias window, two mid-run.
    let poisoned: [(u64, usize, f32); 5] = [
        (10, 0, f32::NAN),
        (11, 3, f32::NAN),
        (250, 5, f32::INFINITY),
        (1200, 2, f32::NEG_INFINITY),
        (1500, 1, f32::NAN),
    ];
    let mut frames = Vec::new();
    for f in 0..N / 50 {
        let mut volts = Vec::new();
        for k in f * 50..f * 50 + 50 {
            let mut g: [f32; 6] = std::array::from_fn(|i| bias[i] as f32);
            if k >= 1000 {
                g[2] += (fz_on / 10.0) as f32;
            }
            if let Some((_, ch, v)) = poisoned.iter().find(|(s, _, _)| *s == k) {
                g[*ch] = *v;
            }
            volts.extend_from_slice(&g);
        }
        // encode_frame computes a correct CRC over the poisoned volts.
        frames.extend(gauge::encode_frame((f * 50) as u32, 6, &volts));
    }
    let bridge = TcpListener::bind("127.0.0.1:0").unwrap();
    let baddr = bridge.local_addr().unwrap();
    let bridge_thread = std::thread::spawn(move || {
        let Some(mut s) = accept_within(&bridge, Duration::from_secs(10)) else { return };
        for c in frames.chunks(4096) {
            if s.write_all(c).is_err() {
                return;
            }
        }
        // The bridge keeps its line open past the recording (the test's time).
        std::thread::sleep(Duration::from_millis(1200));
    });
    let (mut lines, good) = tunnel_lines(1000, &[]);
    lines[600] = "600,1,nan,68,20,1.2,10\r\n".into(); // a NaN q in place of seq 600
    lines.insert(400, format!("{}\r\n", "garbage-".repeat(640))); // 5 KB without a line end inside
    let (taddr, tunnel_thread) = tunnel_peer(lines, Duration::from_millis(1200));

    let dir = tempfile::tempdir().unwrap();
    let cal = dir.path().join("diagonal.cal");
    std::fs::write(&cal, DIAGONAL_CAL).unwrap();
    let run = dir.path().join("nan-run");
    let lc = format!("tcp://{baddr}?format=gauge-frames&cal={}&rate=1000", cal.display());
    let tun = format!("tcp://{taddr}?format=tunnel-text");
    let summary = runtime().block_on(acquire(config(&lc, &tun, &run, 0.8), None)).unwrap();
    bridge_thread.join().unwrap();
    tunnel_thread.join().unwrap();

    // The load cell: every finite sample, none of the poisoned ones, forces right.
    let (lcs, r) = read_loadcell(&run);
    assert_eq!(lcs.len() as u64, N - poisoned.len() as u64);
    for s in &lcs {
        assert!(poisoned.iter().all(|(k, _, _)| *k != s.seq), "seq {} was recorded", s.seq);
        assert!(s.ft.iter().all(|v| v.is_finite()), "seq {}: {:?}", s.seq, s.ft);
        let want_fz = if s.seq >= 1000 { fz_on } else { 0.0 };
        assert!((s.ft[2] - want_fz).abs() < 1e-5, "seq {}: Fz {} vs {want_fz}", s.seq, s.ft[2]);
        assert!(s.ft[0].abs() < 1e-5 && s.ft[3].abs() < 1e-6, "seq {}: {:?}", s.seq, s.ft);
    }
    assert_eq!(r.lost(), poisoned.len() as u64, "each dropped sample is a one-sample gap");

    // The bias is the mean of 500 finite samples, equal to the true wind-off volts.
    let ev = events(&run);
    let b = ev.iter().find(|e| e.kind == "bias").unwrap();
    assert!(b.detail.contains("mean of 500 samples"), "{}", b.detail);
    let meta = RunMeta::load(&run).unwrap();
    let bg: Vec<f64> =
        meta.extra["bias_gauges_v"].as_array().unwrap().iter().map(|v| v.as_float().unwrap()).collect();
    for i in 0..6 {
        assert!((bg[i] - bias[i] as f32 as f64).abs() < 1e-9, "{bg:?}");
    }

    // Counted and logged, in the summary and in run.toml.
    assert_eq!(summary.recorder.loadcell.bad_records, poisoned.len() as u64);
    assert_eq!(summary.recorder.loadcell.lost, poisoned.len() as u64);
    let rec = meta.extra["recorded"]["loadcell"]["bad_records"].as_integer();
    assert_eq!(rec, Some(poisoned.len() as i64), "{:?}", meta.extra["recorded"]);
    let bad: Vec<_> = ev.iter().filter(|e| e.kind == "bad_record").collect();
    assert_eq!(bad.len(), poisoned.len(), "{bad:#?}");
    assert!(
        bad.iter().any(|e| e.detail.contains("device seq 1200") && e.detail.contains("`g2`")),
        "{bad:#?}"
    );

    // The tunnel: the garbage and the NaN line dropped as bad lines, not copied whole.
    let (ts, _) = read_tunnel(&run);
    assert_eq!(ts.len(), good.len() - 1, "seq 600 with a NaN q is dropped");
    assert!(ts.iter().all(|s| s.seq != Some(600)));
    assert!(ts.iter().all(|s| s.q_pa.is_finite()));
    assert_eq!(summary.recorder.tunnel.bad_lines, 2);
    assert!(ev.iter().any(|e| e.kind == "bad_line" && e.detail.contains("bytes without a line end")));
    assert!(ev.iter().any(|e| e.kind == "bad_line" && e.detail.contains("`q_pa` is `nan`")));
    for e in &ev {
        assert!(e.detail.len() < 400, "an event copies instrument garbage: {} bytes", e.detail.len());
    }
}
