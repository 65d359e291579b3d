//! Instruments and the clock, on real loopback sockets with known truth:
//! instruments that accept the connection and never send are an error and
//! the run says it holds no data; a rig simulated 5 times faster than real
//! time that drops its load cell leaves a gap of exactly the samples it
//! made while away, the load cell stays in step with the tunnel, and every
//! event is stamped on the samples' clock.

use crate::support;
use std::net::TcpListener;
use std::time::{Duration, Instant};

use crate::support::acquire::*;
use wtdaq::acquire::acquire;
use wtdaq::record::RunMeta;
use wtdaq::sim::{ClockStart, Faults, Rig, RigConfig, SimSchedule};

const CAL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/calibration/sim-gamma-si-130-10.cal");

/// A TCP peer that accepts every connection and never sends a byte.
fn silent_peer(hold: Duration) -> (String, std::thread::JoinHandle<()>) {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = l.local_addr().unwrap().to_string();
    let h = std::thread::spawn(move || {
        l.set_nonblocking(true).unwrap();
        let t0 = Instant::now();
        let mut held = Vec::new();
        while t0.elapsed() < hold {
            if let Ok((s, _)) = l.accept() {
                held.push(s);
            }
            // The peer's silence for `hold` is the test's subject; it checks
            // for new connections every 10 ms meanwhile.
            std::thread::sleep(Duration::from_millis(10));
        }
    });
    (addr, h)
}

#[test]
fn instruments_that_connect_and_never_send_are_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let rt = runtime();
    // Both silent; then a silent load cell beside a tunnel that streams.
    let (lc1, h1) = silent_peer(Duration::from_secs(6));
    let (tn1, h2) = silent_peer(Duration::from_secs(6));
    let (lc2, h3) = silent_peer(Duration::from_secs(6));
    let (lines, _) = tunnel_lines(3000, &[]);
    let (tn2, h4) = tunnel_peer(lines, Duration::from_secs(6));
    let runs =
        [("both-silent", lc1, tn1, vec!["loadcell", "tunnel"]), ("lc-silent", lc2, tn2, vec!["loadcell"])];
    rt.block_on(async {
        let mut tasks = Vec::new();
        for (id, lc, tn, _) in &runs {
            let mut c = config(
                &format!("tcp://{lc}?format=gauge-frames&cal={CAL}&rate=10000"),
                &format!("tcp://{tn}?format=tunnel-text&rate=1000"),
                &dir.path().join(id),
                30.0,
            );
            c.connect_timeout = Duration::from_millis(800);
            c.stall_timeout = Duration::from_millis(400);
            tasks.push(tokio::spawn(async move {
                let t0 = Instant::now();
                (acquire(c, None).await, t0.elapsed())
            }));
        }
        for (t, (id, _, _, silent)) in tasks.into_iter().zip(&runs) {
            let (r, took) = t.await.unwrap();
            let e = format!("{:#}", r.expect_err("a run from a silent instrument is an error"));
            assert!(e.contains("accepted the connection but sent no data"), "{id}: {e}");
            // After the connect and stall timeouts (1.2 s), long before --duration.
            assert!(took >= Duration::from_millis(1200) && took < Duration::from_secs(5), "{id}: {took:?}");
            let run = dir.path().join(id);
            let meta = RunMeta::load(&run).unwrap();
            let rec = meta.extra["recorded"].as_table().unwrap();
            let no_data: Vec<&str> =
                rec["no_data"].as_array().unwrap().iter().filter_map(|v| v.as_str()).collect();
            assert_eq!(&no_data, silent, "{id}");
            assert!(rec["stop_reason"].as_str().unwrap().contains("sent no data"), "{id}: {rec:?}");
            assert!(!meta.extra.contains_key("bias_samples"), "{id}: no bias is claimed from no samples");
            let ev = events(&run);
            assert!(
                ev.iter().any(|e| e.kind == "error" && e.detail.contains("sent no data")),
                "{id}: {ev:#?}"
            );
            assert!(ev.iter().all(|e| !e.detail.contains("mean of 0 samples")), "{id}: {ev:#?}");
            assert!(
                ev.iter().any(|e| e.kind == "bias" && e.detail.contains("no bias was taken")),
                "{id}: {ev:#?}"
            );
        }
    });
    for h in [h1, h2, h3, h4] {
        h.join().unwrap();
    }
}

#[test]
fn a_sped_up_rig_that_drops_the_load_cell_leaves_a_gap_in_step_with_the_tunnel() {
    let dir = tempfile::tempdir().unwrap();
    let rig = Rig::start(RigConfig {
        speed: 5.0,
        seed: 7,
        schedule: SimSchedule { wind_off_s: 3.0, transition_s: 1.0, setpoints: vec![(300.0, 12.0)] },
        loadcell_faults: Faults { disconnect_at_s: Some(10.0), disconnect_for_s: 2.0, ..Faults::none() },
        clock: ClockStart::FirstConnect,
        ..RigConfig::default()
    })
    .unwrap();
    let run = dir.path().join("fast");
    let mut c = config(&rig.loadcell_uri, &rig.tunnel_uri, &run, (rig.duration_s - 2.0) / 5.0);
    c.stall_timeout = Duration::from_secs(1);
    let s = runtime().block_on(acquire(c, None)).unwrap();
    let duration_s = rig.duration_s;
    let truth = rig.shutdown().loadcell;
    assert_eq!((truth.disconnects, truth.connections), (1, 2));
    let ev = events(&run);
    let lc_ev = |k: &str| {
        ev.iter().filter(|e| e.kind == k && e.detail.starts_with("loadcell")).cloned().collect::<Vec<_>>()
    };
    let (disc, reco, gap) = (lc_ev("disconnect"), lc_ev("reconnect"), lc_ev("gap"));
    assert_eq!((disc.len(), reco.len(), gap.len()), (1, 1, 1), "{ev:#?}");
    // Stamped on the data's clock (not at 10 / 5 = 2 host seconds).
    assert!((disc[0].t_s - 10.0).abs() < 0.3, "disconnect at {} s: {ev:#?}", disc[0].t_s);
    // (The socket is accepted at once by the listener's backlog; the data come back at 12 s.)
    let back_s = 10.0 + truth.samples_lost_offline as f64 / 10_000.0;
    assert!(reco[0].t_s >= disc[0].t_s && reco[0].t_s <= back_s + 0.01, "reconnect at {} s", reco[0].t_s);
    // The gap is exactly what the device made while it was away.
    assert_eq!(s.recorder.loadcell.lost, truth.samples_lost_offline, "{ev:#?}");
    assert!(
        gap[0].detail.contains(&format!("{} samples lost", truth.samples_lost_offline)),
        "{}",
        gap[0].detail
    );
    assert!((gap[0].t_s - 10.0).abs() < 1e-3, "the gap starts at the first missing sample: {}", gap[0].t_s);
    // In step: both streams' times follow their device numbers on one axis
    // (device time = seq / rate), before and after the outage alike.
    let (lcs, _) = read_loadcell(&run);
    let (tns, _) = read_tunnel(&run);
    let off_lc: Vec<f64> = lcs.iter().map(|s| s.t_s - s.seq as f64 / 10_000.0).collect();
    let off_tn: Vec<f64> = tns.iter().map(|s| s.t_s - s.seq.unwrap() as f64 / 1000.0).collect();
    let spread =
        |v: &[f64]| v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread(&off_lc) < 1e-6 && spread(&off_tn) < 1e-6, "{} {}", spread(&off_lc), spread(&off_tn));
    assert!((off_lc[0] - off_tn[0]).abs() < 0.05, "load cell {} s vs tunnel {} s", off_lc[0], off_tn[0]);
    let last = lcs.last().unwrap();
    assert!(last.t_s > duration_s - 3.0, "the load cell reached {} s of {duration_s} s", last.t_s);
    assert!((last.t_s - tns.last().unwrap().t_s).abs() < 0.3, "both streams end together");
}

#[test]
fn the_end_of_a_replay_is_stamped_at_its_last_sample() {
    let dir = tempfile::tempdir().unwrap();
    let src = support::tiny_run(&dir.path().join("c"));
    let uri = format!("replay:{}?speed=max", src.display());
    let run = dir.path().join("replayed");
    let mut c = config(&uri, &uri, &run, 60.0);
    c.duration = None;
    runtime().block_on(acquire(c, None)).unwrap();
    let ev = events(&run);
    let (lcs, _) = read_loadcell(&run);
    let (tns, _) = read_tunnel(&run);
    for (name, last) in [("loadcell", lcs.last().unwrap().t_s), ("tunnel", tns.last().unwrap().t_s)] {
        let end = ev
            .iter()
            .find(|e| e.kind == "info" && e.detail.starts_with(name) && e.detail.ends_with("ended"))
            .unwrap_or_else(|| panic!("no end event for {name}: {ev:#?}"));
        // Replayed in well under a second of host time, the data run 6 s.
        assert!(
            last > 5.0 && (end.t_s - last).abs() < 1e-9,
            "{name}: ended at {} s, last sample {last} s",
            end.t_s
        );
    }
}
