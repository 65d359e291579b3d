//! `daqmx:` sources against the NI-DAQmx stand-in (tests/daqmx_stub), through
//! the real `wtdaq acquire` process: the library is loaded at run time from
//! `WTDAQ_NIDAQMX_LIB`, and each test is its own process so the stand-in's
//! device state and injected faults (environment variables) are its own.
//!
//! What is checked against an independent computation: forces through a
//! real-structure `.cal` (the test reads the `.cal`'s `UserAxis` rows itself),
//! q, T, ρ, v from the transducer volts, the tunnel as block means of the
//! shared clock's scans; and what happens on an overflow (a gap, a restart,
//! the recording goes on), a read timeout (a stall), other error and warning
//! codes, a missing library, a wrong channel count, a reserved device and an
//! unknown channel, and the coerced rate in run.toml.

use crate::support;
use crate::support::daqmx as daqmx_support;

use std::path::Path;
use std::process::Output;

use daqmx_support::{stub_lib, write_feed};
use support::acquire::{count, events, read_loadcell, read_tunnel};

const CAL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/ati/synthetic-gamma-si-65-5-v1.1.cal");

/// The `UserAxis` matrix of a 1.1 `.cal`, read with plain string search (not wtdaq's parser).
fn user_axes(path: &str) -> [[f64; 6]; 6] {
    let text = std::fs::read_to_string(path).unwrap();
    let mut rows = Vec::new();
    for part in text.split("<UserAxis").skip(1) {
        let v = part.split("values=\"").nth(1).unwrap().split('"').next().unwrap();
        let r: Vec<f64> = v.split_whitespace().map(|x| x.parse().unwrap()).collect();
        rows.push([r[0], r[1], r[2], r[3], r[4], r[5]]);
    }
    assert_eq!(rows.len(), 6);
    [rows[0], rows[1], rows[2], rows[3], rows[4], rows[5]]
}

/// `wtdaq acquire` with the stand-in and these extra environment variables.
fn acquire(lc: &str, tn: &str, out: &Path, duration_s: f64, env: &[(&str, &str)], extra: &[&str]) -> Output {
    let mut c = support::cli::cmd();
    c.env("WTDAQ_NIDAQMX_LIB", stub_lib());
    for (k, v) in env {
        c.env(k, v);
    }
    let d = duration_s.to_string();
    let mut args = vec![
        "acquire",
        "--loadcell",
        lc,
        "--tunnel",
        tn,
        "--out",
        out.to_str().unwrap(),
        "--live",
        "off",
        "--quiet",
        "--duration",
        &d,
    ];
    if !extra.contains(&"--model") {
        args.extend(["--model", "sphere", "--diameter", "0.08"]);
    }
    args.extend(extra);
    c.args(&args).output().unwrap()
}

fn text(o: &Output) -> String {
    format!("{}\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

fn run_toml(dir: &Path) -> toml::Table {
    std::fs::read_to_string(dir.join("run.toml")).unwrap().parse().unwrap()
}

/// The feed's gauge volts at scan k: 1 s at rest (the bias), then smooth loads.
fn gauges_at(k: u64, rest: [f64; 6]) -> [f64; 6] {
    let x = k.saturating_sub(10_000) as f64 / 10_000.0;
    std::array::from_fn(|i| rest[i] + 0.3 * (x * (1.0 + i as f64)).sin() * x.min(1.0))
}

/// q volts that ramp within each block, T volts slow.
fn tunnel_volts(k: u64) -> [f64; 2] {
    [0.5 + 0.001 * (k % 37) as f64 + (k as f64 / 30_000.0).sin(), 0.25 + 0.01 * (k as f64 / 50_000.0)]
}

#[test]
fn forces_tunnel_and_shared_clock_against_an_independent_computation() {
    let dir = tempfile::tempdir().unwrap();
    let feed = dir.path().join("feed.bin");
    let rest = [0.11, -0.07, 0.05, 0.02, -0.13, 0.08];
    // ai0..ai5 gauges, ai6 q, ai7 T: the stand-in plays channel c of each scan.
    write_feed(&feed, 8, 40_000, |k, s| {
        s[..6].copy_from_slice(&gauges_at(k, rest));
        s[6..8].copy_from_slice(&tunnel_volts(k));
    });
    let out = dir.path().join("r1");
    let lc = format!("daqmx:Dev1/ai0:5?rate=10000&cal={CAL}&terminal=rse&range_v=5");
    let tn =
        "daqmx:Dev1/ai6:7?rate=1000&q_pa_per_v=250&q_offset_v=0.02&t_c_per_v=10&t_offset_c=18&p_pa=98000";
    let o = acquire(&lc, tn, &out, 2.5, &[("WTDAQ_STUB_FEED", feed.to_str().unwrap())], &[]);
    assert!(o.status.success(), "{}", text(&o));

    // Forces: F = M (g − bias), the bias the mean of the first 0.5 s (at rest).
    let m = user_axes(CAL);
    let (lc_rows, _) = read_loadcell(&out);
    assert!(lc_rows.len() > 15_000, "{} rows", lc_rows.len());
    for s in lc_rows.iter().step_by(97) {
        let g = gauges_at(s.seq, rest);
        for a in 0..6 {
            let want: f64 = (0..6).map(|j| m[a][j] * (g[j] - rest[j])).sum();
            let tol = 1e-4 * want.abs().max(1.0);
            assert!((s.ft[a] - want).abs() < tol, "seq {} axis {a}: {} vs {want}", s.seq, s.ft[a]);
        }
        let gv = s.gauges_v.expect("raw gauge volts are recorded");
        assert!((gv[0] - g[0]).abs() < 1e-6);
    }
    // The tunnel: each sample the mean of 10 scans of the one clock, then the physics.
    let (tn_rows, _) = read_tunnel(&out);
    assert!(tn_rows.len() > 1500, "{} rows", tn_rows.len());
    for s in tn_rows.iter().step_by(13) {
        let k = s.seq.unwrap();
        let mean = |c: usize| (0..10).map(|i| tunnel_volts(10 * k + i)[c]).sum::<f64>() / 10.0;
        let q = 250.0 * (mean(0) - 0.02);
        let t_k = 18.0 + 10.0 * mean(1) + 273.15;
        let rho = 98_000.0 / (287.052_87 * t_k);
        assert!((s.q_pa - q).abs() < 1e-3, "seq {k}: q {} vs {q}", s.q_pa);
        assert!((s.t_k - t_k).abs() < 1e-3, "seq {k}: T {} vs {t_k}", s.t_k);
        assert!((s.rho_kgm3 - rho).abs() < 1e-5);
        assert!((s.v_ms - (2.0 * q / rho).sqrt()).abs() < 1e-3);
    }
    // One scan counter, one anchor: every tunnel sample's t_s is the mean t_s
    // of the ten load-cell scans it averages, for the whole run.
    assert_eq!(lc_rows[0].seq, 0);
    assert_eq!(tn_rows[0].seq, Some(0));
    let checked = assert_block_centres(&lc_rows, &tn_rows, 10);
    assert_eq!(checked, tn_rows.len(), "every tunnel sample's scans are in loadcell.csv");

    // run.toml: one clock, the wiring, the coerced rate; the .cal kept in the run.
    let meta = run_toml(&out);
    let l = meta["loadcell_daqmx"].as_table().unwrap();
    assert_eq!(l["shared_clock"].as_bool(), Some(true));
    assert_eq!(l["terminal"].as_str(), Some("rse"));
    assert_eq!(l["range_v"].as_float(), Some(5.0));
    assert_eq!(l["channels"].as_array().unwrap().len(), 6);
    assert_eq!(l["clock_hz"].as_float(), Some(10_000.0));
    let t = meta["tunnel_daqmx"].as_table().unwrap();
    assert_eq!((t["shared_clock"].as_bool(), t["samples_averaged"].as_integer()), (Some(true), Some(10)));
    // A block-mean sample sits at the centre of its scans: (10 − 1) / (2 · 10 kHz).
    assert_eq!(t["t_offset_s"].as_float(), Some(9.0 / 20_000.0));
    assert_eq!(l["t_offset_s"].as_float(), Some(0.0));
    assert_eq!(meta["tunnel_rate_hz"].as_float(), Some(1000.0));
    assert_eq!(std::fs::read(out.join("calibration.cal")).unwrap(), std::fs::read(CAL).unwrap());
    let ev = events(&out);
    assert_eq!(count(&ev, "gap") + count(&ev, "error") + count(&ev, "disconnect"), 0, "{ev:#?}");
}

/// Every tunnel sample whose `n` load-cell scans (seq `n·k … n·k + n − 1`)
/// are all recorded has the mean of their `t_s` as its own, to the files'
/// microsecond; how many were checked.
fn assert_block_centres(
    lc: &[wtdaq::record::LoadcellSample],
    tn: &[wtdaq::record::TunnelSample],
    n: u64,
) -> usize {
    let lc_t: std::collections::HashMap<u64, f64> = lc.iter().map(|s| (s.seq, s.t_s)).collect();
    let mut checked = 0;
    for s in tn {
        let k = s.seq.unwrap();
        let ts: Option<Vec<f64>> = (n * k..n * k + n).map(|j| lc_t.get(&j).copied()).collect();
        let Some(ts) = ts else { continue };
        let mean = ts.iter().sum::<f64>() / n as f64;
        // Each t_s is written to 1 µs: the two sides round by at most 0.5 µs each.
        assert!(
            (s.t_s - mean).abs() <= 1.0e-6 + 1e-12,
            "tunnel seq {k}: t_s {} vs its scans' mean {mean}",
            s.t_s
        );
        checked += 1;
    }
    checked
}

#[test]
fn an_overflow_is_a_gap_a_restart_and_the_recording_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r2");
    let lc = format!("daqmx:Dev1/ai0:5?rate=10000&cal={CAL}");
    let tn = "daqmx:Dev1/ai6?rate=1000&q_pa_per_v=250&t_c=20&p_pa=101325";
    let o = acquire(&lc, tn, &out, 3.0, &[("WTDAQ_STUB_FAULTS", "overflow@1.0+0.5")], &[]);
    assert!(o.status.success(), "{}", text(&o));
    let ev = events(&out);
    let gaps: Vec<_> = ev.iter().filter(|e| e.kind == "gap").collect();
    assert_eq!(gaps.len(), 2, "one gap on each stream: {ev:#?}");
    let lost = |stream: &str| -> u64 {
        let g = gaps.iter().find(|e| e.detail.starts_with(stream)).unwrap();
        g.detail.split(": ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap()
    };
    // 0.5 s lost while the buffer overflowed and the task restarted: from the host clock.
    let (l, t) = (lost("loadcell"), lost("tunnel"));
    assert!((3_500..=7_500).contains(&l), "load cell lost {l}");
    assert!((350..=750).contains(&t), "tunnel lost {t}");
    assert_eq!(count(&ev, "reconnect"), 2, "both streams restarted: {ev:#?}");
    assert!(ev.iter().any(|e| e.kind == "disconnect" && e.detail.contains("-200279")), "{ev:#?}");
    let (rows, _) = read_loadcell(&out);
    assert!(rows.windows(2).all(|w| w[1].seq > w[0].seq && w[1].t_s > w[0].t_s));
    let last = rows.last().unwrap();
    assert!(last.t_s > 2.0, "the recording went on after the overflow, to {} s", last.t_s);
    // The gap in seq is the lost count, and times follow seq.
    let jump = rows.windows(2).map(|w| w[1].seq - w[0].seq).max().unwrap();
    assert_eq!(jump - 1, l);
    // The restarted task counts on: both streams stay on the one clock after the gap.
    let (tn_rows, _) = read_tunnel(&out);
    let gap_at = rows.windows(2).find(|w| w[1].seq - w[0].seq > 1).unwrap()[1].seq;
    let after = tn_rows.iter().filter(|s| s.seq.unwrap() * 10 >= gap_at).count();
    assert!(after > 500, "{after} tunnel samples after the restart");
    let checked = assert_block_centres(&rows, &tn_rows, 10);
    assert!(checked + 2 >= tn_rows.len(), "{checked} of {} tunnel samples checked", tn_rows.len());
    let summary = text(&o);
    assert!(summary.contains("lost"), "{summary}");
}

#[test]
fn a_read_timeout_is_a_stall_and_other_codes_are_events() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r3");
    let lc = format!("daqmx:Dev1/ai0:5?rate=10000&cal={CAL}");
    let tn = "daqmx:Dev2/ai0?rate=1000&q_pa_per_v=250&t_c=20&p_pa=101325";
    let faults = "stall@1.0+1.5,error@0.5:200010";
    let o = acquire(&lc, tn, &out, 4.0, &[("WTDAQ_STUB_FAULTS", faults)], &["--stall-timeout", "0.5"]);
    assert!(o.status.success(), "{}", text(&o));
    let ev = events(&out);
    assert!(ev.iter().any(|e| e.kind == "disconnect" && e.detail.contains("-200284")), "{ev:#?}");
    assert!(ev.iter().any(|e| e.kind == "info" && e.detail.contains("warning 200010")), "{ev:#?}");
    let (rows, _) = read_loadcell(&out);
    assert!(rows.last().unwrap().t_s > 2.6, "the load cell came back after the stall");
    assert!(ev.iter().any(|e| e.kind == "gap" && e.detail.starts_with("loadcell")), "{ev:#?}");

    let out = dir.path().join("r4");
    let o = acquire(&lc, tn, &out, 2.0, &[("WTDAQ_STUB_FAULTS", "error@0.7:-200361")], &[]);
    assert!(o.status.success(), "{}", text(&o));
    let ev = events(&out);
    let e = ev.iter().find(|e| e.kind == "error").unwrap_or_else(|| panic!("{ev:#?}"));
    assert!(e.detail.contains("-200361") && e.detail.contains("Stand-in fault injected"), "{}", e.detail);
    assert!(count(&ev, "reconnect") >= 1, "{ev:#?}");
}

#[test]
fn the_coerced_rate_and_separate_devices_go_into_run_toml() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r5");
    let lc = format!("daqmx:Dev1/ai0:5?rate=3000&cal={CAL}&terminal=nrse");
    let tn = "daqmx:Dev2/ai0:1?rate=700&q_pa_per_v=250&t_c_per_v=100&p_pa=101325&terminal=pseudodiff";
    let o = acquire(&lc, tn, &out, 1.5, &[], &[]);
    assert!(o.status.success(), "{}", text(&o));
    let meta = run_toml(&out);
    // The stand-in divides a 20 MHz timebase, as NI devices do.
    let want = 20e6 / (20e6f64 / 3000.0).round();
    assert_eq!(meta["loadcell_daqmx"]["clock_hz"].as_float(), Some(want));
    assert_eq!(meta["loadcell_rate_hz"].as_float(), Some(want));
    assert_eq!(meta["loadcell_daqmx"]["terminal"].as_str(), Some("nrse"));
    assert_eq!(meta["tunnel_daqmx"]["shared_clock"].as_bool(), Some(false));
    assert_eq!(meta["tunnel_daqmx"]["terminal"].as_str(), Some("pseudodiff"));
    assert_eq!(meta["tunnel_rate_hz"].as_float(), Some(20e6 / (20e6f64 / 700.0).round()));
}

/// Done when: 8 channels at 100 kS/s each (six gauges and q, T on one device,
/// the tunnel averaged to 1 kHz) through the real `acquire` path lose
/// nothing: every scan the stand-in handed out (its own count, written when
/// the task is cleared) is in loadcell.csv once, in order, with its volts,
/// and every whole block of 100 is a tunnel sample. Nothing here is timed.
#[test]
fn eight_channels_at_100_ks_per_channel_lose_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fast");
    let report = dir.path().join("stub-report.txt");
    let lc = format!("daqmx:Dev1/ai0:5?rate=100000&cal={CAL}");
    let tn = "daqmx:Dev1/ai6:7?rate=1000&q_pa_per_v=250&t_c_per_v=10&p_pa=101325";
    let env = [("WTDAQ_STUB_REPORT", report.to_str().unwrap())];
    let o = acquire(&lc, tn, &out, 1.5, &env, &["--queue", "4096"]);
    assert!(o.status.success(), "{}", text(&o));
    let tasks: Vec<u64> = std::fs::read_to_string(&report)
        .unwrap()
        .lines()
        .map(|l| l.strip_prefix("scans ").unwrap().parse().unwrap())
        .collect();
    assert_eq!(tasks.len(), 1, "one task ran both streams, never restarted: {tasks:?}");
    let scans = tasks[0];
    let ev = events(&out);
    for k in ["gap", "overrun", "disconnect", "error"] {
        assert_eq!(count(&ev, k), 0, "{k}: {ev:#?}");
    }
    let (rows, _) = read_loadcell(&out);
    assert!(scans > 100_000, "the stand-in handed out {scans} scans");
    assert_eq!(rows.len() as u64, scans, "every scan read is recorded");
    for (i, s) in rows.iter().enumerate() {
        assert_eq!(s.seq, i as u64);
    }
    // The stand-in's signal, channel c of scan k: 0.1 (c + 1) + 0.01 sin(2π k / 1000).
    for s in rows.iter().step_by(997) {
        let g = s.gauges_v.unwrap();
        for c in 0..6 {
            let want = 0.1 * (c + 1) as f64 + 0.01 * (std::f64::consts::TAU * s.seq as f64 / 1000.0).sin();
            assert!((g[c] - want).abs() < 1e-6, "seq {} g{c}: {} vs {want}", s.seq, g[c]);
        }
    }
    let (tn_rows, _) = read_tunnel(&out);
    assert_eq!(tn_rows.len() as u64, scans / 100, "every whole block of 100 scans is a tunnel sample");
    for (k, s) in tn_rows.iter().enumerate() {
        assert_eq!(s.seq, Some(k as u64));
    }
    let meta = run_toml(&out);
    let rec = meta["recorded"]["loadcell"].as_table().unwrap();
    assert_eq!(rec["samples"].as_integer(), Some(scans as i64), "{rec:?}");
    for k in ["lost", "overrun", "reconnects"] {
        assert_eq!(rec[k].as_integer(), Some(0), "{k}: {rec:?}");
    }
    assert_eq!(assert_block_centres(&rows, &tn_rows, 100), tn_rows.len());
}

/// A run folder that was never created.
fn assert_nothing_written(out: &Path) {
    assert!(!out.exists(), "{} was created", out.display());
}

#[test]
fn setup_errors_come_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("never");
    let lc = format!("daqmx:Dev1/ai0:5?rate=10000&cal={CAL}");
    let tn = "daqmx:Dev1/ai6?rate=1000&q_pa_per_v=250&t_c=20&p_pa=101325";
    // No library.
    let o = acquire(&lc, tn, &out, 1.0, &[("WTDAQ_NIDAQMX_LIB", "/nonexistent/libnidaqmx.so")], &[]);
    let t = text(&o);
    assert!(!o.status.success() && t.contains("install NI-DAQmx") && t.contains("WTDAQ_NIDAQMX_LIB"), "{t}");
    assert_nothing_written(&out);
    // Five channels for a six-gauge calibration.
    let five = format!("daqmx:Dev1/ai0:4?rate=10000&cal={CAL}");
    let o = acquire(&five, tn, &out, 1.0, &[], &[]);
    let t = text(&o);
    assert!(
        !o.status.success() && t.contains("5 channels (Dev1/ai0, Dev1/ai1, Dev1/ai2, Dev1/ai3, Dev1/ai4)"),
        "{t}"
    );
    assert!(t.contains("six gauges"), "{t}");
    assert_nothing_written(&out);
    // A device another program holds.
    let o = acquire(&lc, tn, &out, 1.0, &[("WTDAQ_STUB_RESERVED", "Dev1")], &["--connect-timeout", "0.5"]);
    let t = text(&o);
    assert!(!o.status.success() && t.contains("-50103") && t.contains("reserved"), "{t}");
    assert_nothing_written(&out);
    // A channel the device does not have: NI's own message.
    let bad = format!("daqmx:Dev1/ai20:25?rate=10000&cal={CAL}");
    let o = acquire(&bad, tn, &out, 1.0, &[], &["--connect-timeout", "0.5"]);
    let t = text(&o);
    assert!(!o.status.success() && t.contains("-200170") && t.contains("Dev1/ai20"), "{t}");
    assert_nothing_written(&out);
    // Both streams on one device whose rates do not divide.
    let tn7 = "daqmx:Dev1/ai6?rate=3000&q_pa_per_v=250&t_c=20&p_pa=101325";
    let o = acquire(&lc, tn7, &out, 1.0, &[], &[]);
    let t = text(&o);
    assert!(!o.status.success() && t.contains("whole number of times"), "{t}");
    // The same channel twice.
    let tn0 = "daqmx:Dev1/ai5?rate=1000&q_pa_per_v=250&t_c=20&p_pa=101325";
    let o = acquire(&lc, tn0, &out, 1.0, &[], &[]);
    let t = text(&o);
    assert!(!o.status.success() && t.contains("Dev1/ai5 is named by both"), "{t}");
    assert_nothing_written(&out);
}

#[test]
fn the_tunnel_constants_can_come_from_the_tunnel_file() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("tunnel.toml");
    let base =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/calibration/ncsu-subsonic.toml"))
            .unwrap();
    std::fs::write(
        &cfg,
        format!("{base}\n[transducers]\nq_pa_per_v = 400.0\nq_offset_v = 0.1\nt_c = 25.0\np_pa = 100000.0\n"),
    )
    .unwrap();
    let out = dir.path().join("r6");
    let lc = format!("daqmx:Dev1/ai0:5?rate=10000&cal={CAL}");
    let tn = format!("daqmx:Dev1/ai6?rate=1000&config={}", cfg.display());
    let o = acquire(&lc, &tn, &out, 1.2, &[], &[]);
    assert!(o.status.success(), "{}", text(&o));
    let (rows, _) = read_tunnel(&out);
    // The stand-in's default signal on ai6: 0.7 + 0.01 sin(2π k / 1000) V, in blocks of 10 scans.
    for s in rows.iter().step_by(50) {
        let k = s.seq.unwrap();
        let v = (0..10)
            .map(|i| 0.7 + 0.01 * (std::f64::consts::TAU * (10 * k + i) as f64 / 1000.0).sin())
            .sum::<f64>()
            / 10.0;
        assert!((s.q_pa - 400.0 * (v - 0.1)).abs() < 1e-3, "seq {k}: {}", s.q_pa);
        assert!((s.t_k - 298.15).abs() < 1e-6);
    }
}

/// A loopback peer: accepts one connection, sends `bytes`, holds it open for `hold`.
fn byte_peer(bytes: Vec<u8>, hold: std::time::Duration) -> (String, std::thread::JoinHandle<()>) {
    use std::io::Write;
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let a = l.local_addr().unwrap().to_string();
    let h = std::thread::spawn(move || {
        let Some(mut s) = support::acquire::accept_within(&l, std::time::Duration::from_secs(20)) else {
            return;
        };
        for chunk in bytes.chunks(1 << 16) {
            if s.write_all(chunk).is_err() {
                return;
            }
        }
        std::thread::sleep(hold);
    });
    (a, h)
}

/// `(point, cd, re_eff)` of a reduced campaign's model runs (results.csv).
fn cds(campaign: &Path, extra: &[&str]) -> Vec<(String, f64, f64)> {
    let out = campaign.join("reduced");
    let mut args = vec!["reduce", campaign.to_str().unwrap(), "--out", out.to_str().unwrap()];
    args.extend(extra);
    let o = support::cli::run(&args);
    assert!(o.status.success(), "{}", text(&o));
    let t = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let mut lines = t.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let (p, cd, re) = (col("point"), col("cd"), col("re_eff"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[p].to_owned(), f[cd].parse().unwrap(), f[re].parse().unwrap())
        })
        .collect()
}

/// The virtual rig's signals for `model`: gauge volts (as f32, what a gauge
/// frame carries) and the tunnel's 1 kHz samples as its transducers report them.
struct RigSignals {
    gauges: Vec<[f32; 6]>,
    tunnel: Vec<wtdaq::protocol::tunnel_text::TunnelLine>,
}

/// Transducer constants of the played rig: q = K_Q (V − V0_Q), T_c = T0_C + K_T V.
const K_Q: f64 = 250.0;
const V0_Q: f64 = 0.01;
const K_T: f64 = 50.0;
const T0_C: f64 = 0.0;

fn rig_signals(model: &str, seed: u64) -> (RigSignals, f64, f64) {
    use wtdaq::protocol::tunnel_text::TunnelLine;
    use wtdaq::sim::generators::{LoadcellGen, LoadcellModel, Rng, TunnelNoise, report};
    use wtdaq::sim::{AirModel, SimSchedule, TunnelModel};
    let schedule =
        SimSchedule { wind_off_s: 10.0, transition_s: 3.0, setpoints: vec![(150.0, 10.0), (400.0, 10.0)] };
    let air = AirModel::default();
    let tunnel = TunnelModel::new(&schedule, air, 0.004, seed);
    let lc = LoadcellModel::new(model, 0.08, 0.0, 0.0, 1.2515, seed);
    let mut lcgen = LoadcellGen::new(lc, tunnel.clone(), seed);
    let n = (tunnel.duration_s() * 10_000.0) as u64;
    let mut rng = Rng::new(seed + 100);
    let noise = TunnelNoise::default();
    let tn = (0..n / 10)
        .map(|k| {
            let ch = report(&tunnel.state(k as f64 / 1000.0), air.p_pa, &noise, &mut rng);
            // What the transducers' volts say, back through their constants.
            let (vq, vt) = (ch.q_pa / K_Q + V0_Q, (ch.t_c - T0_C) / K_T);
            let q_pa = K_Q * (vq - V0_Q);
            let t_k = T0_C + K_T * vt + 273.15;
            let rho = air.p_pa / (287.052_87 * t_k);
            TunnelLine { seq: k, q_pa, t_k, rho_kgm3: rho, v_ms: (2.0 * q_pa / rho).max(0.0).sqrt() }
        })
        .collect();
    let gauges = (0..n).map(|k| lcgen.sample(k).gauges_v.map(|v| v as f32)).collect();
    (RigSignals { gauges, tunnel: tn }, tunnel.duration_s(), air.p_pa)
}

const SIM_CAL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/calibration/sim-gamma-si-130-10.cal");

/// Record the rig's signals through `daqmx:` (the stand-in playing them 10 times faster than real time).
fn record_daqmx(sig: &RigSignals, duration_s: f64, p_pa: f64, run: &Path, extra: &[&str]) {
    let feed = run.with_extension("feed");
    std::fs::create_dir_all(run.parent().unwrap()).unwrap();
    write_feed(&feed, 8, sig.gauges.len() as u64, |k, s| {
        for i in 0..6 {
            s[i] = sig.gauges[k as usize][i] as f64;
        }
        let t = &sig.tunnel[(k / 10) as usize];
        s[6] = t.q_pa / K_Q + V0_Q;
        s[7] = (t.t_k - 273.15 - T0_C) / K_T;
    });
    let speed = 10.0;
    let lc = format!("daqmx:Dev1/ai0:5?rate=10000&cal={SIM_CAL}");
    let tn = format!(
        "daqmx:Dev1/ai6:7?rate=1000&q_pa_per_v={K_Q}&q_offset_v={V0_Q}&t_c_per_v={K_T}&t_offset_c={T0_C}&p_pa={p_pa}"
    );
    let host_s = duration_s / speed + 0.3;
    let env = [("WTDAQ_STUB_FEED", feed.to_str().unwrap()), ("WTDAQ_STUB_SPEED", "10")];
    let o = acquire(&lc, &tn, run, host_s, &env, extra);
    assert!(o.status.success(), "{}", text(&o));
    std::fs::remove_file(&feed).unwrap();
}

/// Done when: the simulator's load cell and tunnel, played by the stand-in as
/// gauge and transducer volts and recorded through `daqmx:`, reduce to the
/// same C_D as the same signals sent as gauge frames and tunnel lines; with
/// the sting-alone run subtracted, to the simulator's truth.
#[test]
fn a_daqmx_run_of_the_virtual_rig_reduces_to_the_same_cd_as_gauge_frames() {
    use wtdaq::protocol::gauge::encode_frame;
    use wtdaq::protocol::tunnel_text::format_line;

    let (sig, duration_s, p_pa) = rig_signals("sphere", 7);
    let dir = tempfile::tempdir().unwrap();
    let c_daqmx = dir.path().join("daqmx");
    record_daqmx(&sig, duration_s, p_pa, &c_daqmx.join("sphere-a0"), &[]);

    // The same samples as gauge frames and tunnel lines over loopback TCP.
    let mut frames = Vec::new();
    for (f, chunk) in sig.gauges.chunks(250).enumerate() {
        let v: Vec<f32> = chunk.iter().flatten().copied().collect();
        frames.extend(encode_frame((f * 250) as u32, 6, &v));
    }
    let lines: String = sig.tunnel.iter().map(format_line).collect();
    let hold = std::time::Duration::from_secs(6);
    let (ga, gh) = byte_peer(frames, hold);
    let (ta, th) = byte_peer(lines.into_bytes(), hold);
    let c_frames = dir.path().join("frames");
    let o = acquire(
        &format!("tcp://{ga}?format=gauge-frames&cal={SIM_CAL}&rate=10000"),
        &format!("tcp://{ta}?format=tunnel-text&rate=1000"),
        &c_frames.join("sphere-a0"),
        5.0,
        &[],
        &["--stall-timeout", "30", "--queue", "100000"],
    );
    assert!(o.status.success(), "{}", text(&o));
    gh.join().unwrap();
    th.join().unwrap();

    let (a, b) = (cds(&c_daqmx, &[]), cds(&c_frames, &[]));
    assert_eq!(a.len(), 2, "two steady points: {a:?}");
    assert_eq!(a.len(), b.len(), "{a:?} vs {b:?}");
    for ((pa, cda, rea), (pb, cdb, reb)) in a.iter().zip(&b) {
        assert_eq!(pa, pb);
        // The same samples, but the daqmx run is stopped by the host clock: its closing
        // wind-off holds the feed's last scan a few seconds longer, which moves the
        // closing zero (drift correction) a little; 0.3 % was seen.
        assert!(
            (cda - cdb).abs() < 5e-3 * cdb.abs().max(0.1),
            "point {pa}: C_D {cda} via daqmx, {cdb} via frames"
        );
        assert!((rea / reb - 1.0).abs() < 1e-4, "point {pa}: Re_eff {rea} vs {reb}");
    }

    // With the sting alone recorded the same way and subtracted: the simulator's truth.
    let (tare, _, _) = rig_signals("sting", 8);
    record_daqmx(&tare, duration_s, p_pa, &c_daqmx.join("sting-a0"), &["--kind", "tare", "--model", "sting"]);
    let _ = std::fs::remove_dir_all(c_daqmx.join("reduced"));
    let t = cds(&c_daqmx, &["--tare", "sphere-a0=sting-a0"]);
    assert_eq!(t.len(), 2, "{t:?}");
    for (p, cd, re) in &t {
        let truth = wtdaq::sim::truth::coefficients("sphere", *re).unwrap()[1];
        assert!(
            (cd - truth).abs() < 0.03 * truth,
            "point {p}: C_D {cd} against the simulator's truth {truth}"
        );
    }
}
