//! End to end: the virtual rig (`wtdaq::sim`) recorded by the real
//! acquisition daemon (`wtdaq::acquire`) over loopback, reduced by
//! `wtdaq::reduce`, and compared with the rig's ground truth
//! (`wtdaq::sim::truth`) — the closed loop: simulated
//! truth in, reduced coefficients out, compared within stated bounds.
//!
//! Each run is a short schedule (12 s wind-off, set-points 1.5, 5 and
//! 12 psf held 10 s, 5 s transitions: 74 device seconds) played at ×15, a
//! sting tare and a model on the sting, exactly as `wtdaq demo` records them
//! (`ClockStart::FirstConnect`, recording for `(duration − 2) / speed` host
//! seconds so the closing wind-off is kept).
//!
//! The expected values are the model's own coefficients: the load cell sees
//! model + sting (+ weights, removed by the wind-off zero), the tare run
//! supplies the sting, and `truth::coefficients(model, re_eff)` is what the
//! rig gave the model alone (`sim/loadcell.rs` adds `truth::model_force_n`
//! and `truth::sting_force_n`). The truth Re_eff of a point is the rig's own
//! flow — `TunnelModel` built from the same schedule, air, turbulence and
//! seed as `Rig::start` builds it — averaged over the point's window
//! (1000 instants), through `sim::tunnel::re_eff` (eqs. 3.1, 3.4): the
//! noise-free ρ, v and T the tunnel's noisy transducers then report.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use wtdaq::acquire::{AcquireConfig, AcquireSummary, acquire};
use wtdaq::record::{EventRow, RunKind, RunMeta, read_events};
use wtdaq::reduce::{CampaignResult, PointResult, ReduceOptions, reduce_campaign};
use wtdaq::sim::truth;
use wtdaq::sim::{AirModel, TunnelModel};
use wtdaq::sim::{ClockStart, Faults, LoadcellProtocol, Rig, RigConfig, RigReport, SimSchedule, Transport};
use wtdaq::units;

/// Device seconds per host second. The recording stops 2 device seconds
/// before the rig's schedule ends, measured in host time, so the slack is
/// 2 / SPEED host seconds: at 10 that is 0.2 s, which a 2-core machine busy
/// with other builds still keeps (at 15 it recorded too little under load).
const SPEED: f64 = 10.0;

/// The short campaign schedule (74 device s).
fn schedule() -> SimSchedule {
    SimSchedule {
        wind_off_s: 12.0,
        transition_s: 5.0,
        setpoints: [1.5, 5.0, 12.0].iter().map(|&psf| (units::psf_to_pa(psf), 10.0)).collect(),
    }
}

/// One run of a campaign.
#[derive(Clone)]
struct Spec {
    id: &'static str,
    kind: RunKind,
    model: &'static str,
    alpha_deg: f64,
    beta_deg: f64,
    tare: Option<&'static str>,
    loadcell: LoadcellProtocol,
    seed: u64,
    loadcell_faults: Faults,
    tunnel_faults: Faults,
    speed: f64,
}

impl Spec {
    fn new(
        id: &'static str,
        model: &'static str,
        a: f64,
        b: f64,
        tare: Option<&'static str>,
        seed: u64,
    ) -> Spec {
        Spec {
            id,
            kind: if model == "sting" { RunKind::Tare } else { RunKind::Model },
            model,
            alpha_deg: a,
            beta_deg: b,
            tare,
            loadcell: LoadcellProtocol::GaugeFrames,
            seed,
            loadcell_faults: Faults::none(),
            tunnel_faults: Faults::none(),
            speed: SPEED,
        }
    }
}

/// What recording one run produced.
struct Recorded {
    summary: AcquireSummary,
    /// The rig's counts when the daemon stopped.
    rig: RigReport,
}

/// Record one rig run through the daemon into `campaign/<id>`, as `wtdaq demo` does.
async fn record(campaign: PathBuf, s: Spec) -> Recorded {
    let rig = Rig::start(RigConfig {
        model: s.model.into(),
        alpha_deg: s.alpha_deg,
        beta_deg: s.beta_deg,
        schedule: schedule(),
        speed: s.speed,
        loadcell: s.loadcell,
        tunnel: Transport::Tcp,
        loadcell_faults: s.loadcell_faults,
        tunnel_faults: s.tunnel_faults,
        seed: s.seed,
        cal_path: Some(campaign.join(format!("sim-{}.cal", s.id))),
        clock: ClockStart::FirstConnect,
        ..RigConfig::default()
    })
    .unwrap();
    let mut meta = RunMeta::new(s.id.parse().unwrap(), s.kind, s.model);
    meta.diameter_m = (s.kind == RunKind::Model).then_some(rig.diameter_m);
    meta.alpha_deg = s.alpha_deg;
    meta.beta_deg = s.beta_deg;
    meta.tare_run = s.tare.map(String::from);
    let mut cfg = AcquireConfig::new(&rig.loadcell_uri, &rig.tunnel_uri, &campaign.join(s.id), meta);
    cfg.duration = Some(Duration::from_secs_f64((rig.duration_s - 2.0) / s.speed));
    cfg.signals = false;
    let summary = acquire(cfg, None).await.unwrap();
    let report = rig.report();
    drop(rig);
    Recorded { summary, rig: report }
}

/// Record runs two at a time (a tare beside its model), as the demo does.
fn record_all(campaign: &Path, specs: &[Spec]) -> Vec<Recorded> {
    std::fs::create_dir_all(campaign).unwrap();
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    let mut out = Vec::new();
    for chunk in specs.chunks(2) {
        let hs: Vec<_> = chunk.iter().map(|s| rt.spawn(record(campaign.to_owned(), s.clone()))).collect();
        for h in hs {
            out.push(rt.block_on(h).unwrap());
        }
    }
    out
}

/// The rig's true Re_eff over a point's window (see the file comment).
fn truth_re_eff(p: &PointResult, seed: u64, d_m: f64) -> f64 {
    let tf = wtdaq::config::TunnelConfig::ncsu().turbulence_factor;
    let tm = TunnelModel::new(&schedule(), AirModel::default(), RigConfig::default().turbulence_rms, seed);
    let n = 1000;
    (0..n)
        .map(|k| tm.state(p.t_start_s + (p.t_end_s - p.t_start_s) * (k as f64 + 0.5) / n as f64))
        .map(|st| wtdaq::sim::re_eff(&st, d_m, tf) / n as f64)
        .sum()
}

/// Worst errors over a campaign's points.
#[derive(Debug, Default)]
struct Worst {
    cd_rel: f64,
    re_rel: f64,
    cx: f64,
    cz: f64,
}

/// Compare every point with the truth; assert the closed loop's tolerances (docs/e2e.md).
fn check_against_truth(res: &CampaignResult, specs: &[Spec], cd_tol: f64) -> Worst {
    let mut w = Worst::default();
    for p in &res.points {
        let s = specs.iter().find(|s| s.id == p.run_id).unwrap();
        let d = res.runs.iter().find(|r| r.meta.run_id == p.run_id).unwrap().diameter_m.unwrap();
        let re = truth_re_eff(p, s.seed, d);
        // The model's own coefficients at the Re_eff the reduction measured.
        let t = truth::coefficients(&p.model, p.re_eff).unwrap();
        let (e_cd, e_re) = (p.cd / t[1] - 1.0, p.re_eff / re - 1.0);
        println!(
            "{:16} q {:6.1} Pa re_eff {:7.0} (truth {:7.0}, {:+.3} %) cd {:.4} truth {:.4} ({:+.3} %) \
             cx {:+.4}/{:+.4} cz {:+.4}/{:+.4} u_cd {:.4} tare {:?}",
            p.run_id,
            p.q_pa,
            p.re_eff,
            re,
            100.0 * e_re,
            p.cd,
            t[1],
            100.0 * e_cd,
            p.cx,
            t[0],
            p.cz,
            t[2],
            p.u_cd,
            p.tare
        );
        assert!(e_cd.abs() < cd_tol, "{} q {}: cd {} vs truth {}", p.run_id, p.q_pa, p.cd, t[1]);
        assert!(e_re.abs() < 0.005, "{} q {}: re_eff {} vs truth {re}", p.run_id, p.q_pa, p.re_eff);
        assert!((p.cx - t[0]).abs() < 0.01, "{} q {}: cx {} vs {}", p.run_id, p.q_pa, p.cx, t[0]);
        assert!((p.cz - t[2]).abs() < 0.01, "{} q {}: cz {} vs {}", p.run_id, p.q_pa, p.cz, t[2]);
        w.cd_rel = w.cd_rel.max(e_cd.abs());
        w.re_rel = w.re_rel.max(e_re.abs());
        w.cx = w.cx.max((p.cx - t[0]).abs());
        w.cz = w.cz.max((p.cz - t[2]).abs());
    }
    w
}

fn points_of<'a>(res: &'a CampaignResult, run: &str) -> Vec<&'a PointResult> {
    res.points.iter().filter(|p| p.run_id == run).collect()
}

#[test]
fn closed_loop_rig_daemon_reduce_recovers_the_truth() {
    let t0 = Instant::now();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("e2e");
    let specs = [
        Spec::new("sting-a0", "sting", 0.0, 0.0, None, 11),
        Spec::new("sphere-a0", "sphere", 0.0, 0.0, Some("sting-a0"), 12),
        Spec::new("sting-a15b10", "sting", 15.0, 10.0, None, 13),
        Spec {
            loadcell: LoadcellProtocol::NetFt,
            ..Spec::new("box-kite-a15b10", "box-kite", 15.0, 10.0, Some("sting-a15b10"), 14)
        },
    ];
    let rec = record_all(&dir, &specs);
    for (s, r) in specs.iter().zip(&rec) {
        let c = &r.summary.recorder;
        println!(
            "{}: {} load-cell + {} tunnel rows, lost {} + {}, overrun {}, stop: {}",
            s.id,
            c.loadcell_rows,
            c.tunnel_rows,
            c.loadcell.lost,
            c.tunnel.lost,
            c.loadcell.overrun,
            c.stop_reason
        );
        assert_eq!(r.rig.loadcell.samples_dropped + r.rig.loadcell.samples_corrupted, 0);
        // ~72 device s at 10 kHz: the daemon kept up with the rig.
        assert!(c.loadcell_rows > 700_000, "{}: {} rows", s.id, c.loadcell_rows);
    }
    let res = reduce_campaign(&dir, &ReduceOptions::default()).unwrap();
    for run in ["sphere-a0", "box-kite-a15b10"] {
        assert_eq!(points_of(&res, run).len(), 3, "{run}: one point per set-point: {:#?}", res.warnings);
    }
    let w = check_against_truth(&res, &specs, 0.01);
    println!("worst: {w:?}; {:.1} s", t0.elapsed().as_secs_f64());
}

/// Play a recorded run back through `replay:` (both streams, `speed=max`)
/// into `out`, with the recorded run's own `run.toml` as the description.
async fn replay(run: PathBuf, out: PathBuf) -> AcquireSummary {
    let meta = RunMeta::load(&run).unwrap();
    let uri = format!("replay:{}?speed=max", run.display());
    let mut cfg = AcquireConfig::new(&uri, &uri, &out, meta);
    cfg.signals = false;
    cfg.duration = Some(Duration::from_secs(60));
    acquire(cfg, None).await.unwrap()
}

#[test]
fn a_recorded_run_replayed_and_recorded_again_reduces_to_the_same_points() {
    let t0 = Instant::now();
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("live"), tmp.path().join("replayed"));
    let specs = [
        Spec::new("sting-a0", "sting", 0.0, 0.0, None, 21),
        Spec::new("sphere-a0", "sphere", 0.0, 0.0, Some("sting-a0"), 22),
    ];
    let rec = record_all(&a, &specs);
    let t_rec = t0.elapsed().as_secs_f64();
    std::fs::create_dir_all(&b).unwrap();
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    for (s, r) in specs.iter().zip(&rec) {
        let again = rt.block_on(replay(a.join(s.id), b.join(s.id)));
        assert!(again.recorder.stop_reason.contains("ended"), "{}", again.recorder.stop_reason);
        assert_eq!(again.recorder.loadcell_rows, r.summary.recorder.loadcell_rows, "{}", s.id);
        assert_eq!(again.recorder.tunnel_rows, r.summary.recorder.tunnel_rows, "{}", s.id);
        assert_eq!(again.recorder.loadcell.lost + again.recorder.tunnel.lost, 0);
        let (ma, mb) = (RunMeta::load(&a.join(s.id)).unwrap(), RunMeta::load(&b.join(s.id)).unwrap());
        assert_eq!(
            (ma.kind, &ma.model, ma.diameter_m, &ma.tare_run),
            (mb.kind, &mb.model, mb.diameter_m, &mb.tare_run)
        );
    }
    let t_replay = t0.elapsed().as_secs_f64() - t_rec;
    // The replay keeps the recorded time axis: each stream's first sample where it was.
    for s in &specs {
        let first = |d: &Path| {
            let run = d.join(s.id);
            let l = wtdaq::record::LoadcellReader::open(&run.join("loadcell.csv")).unwrap().next().unwrap();
            let t = wtdaq::record::TunnelReader::open(&run.join("tunnel.csv")).unwrap().next().unwrap();
            let (l, t) = (l.unwrap(), t.unwrap());
            (l.t_s, l.seq, t.t_s, t.seq)
        };
        assert_eq!(first(&a), first(&b), "{}", s.id);
    }
    let (ra, rb) = (
        reduce_campaign(&a, &ReduceOptions::default()).unwrap(),
        reduce_campaign(&b, &ReduceOptions::default()).unwrap(),
    );
    assert_eq!(points_of(&ra, "sphere-a0").len(), 3, "{:#?}", ra.warnings);
    assert_eq!(ra.points.len(), rb.points.len());
    let rel = |x: f64, y: f64| ((x - y) / y).abs();
    for (p, q) in ra.points.iter().zip(&rb.points) {
        println!(
            "{} q {:.3}/{:.3} cd {:.9}/{:.9} re_eff {:.3}/{:.3} window {:.3}-{:.3} / {:.3}-{:.3}",
            p.run_id,
            p.q_pa,
            q.q_pa,
            p.cd,
            q.cd,
            p.re_eff,
            q.re_eff,
            p.t_start_s,
            p.t_end_s,
            q.t_start_s,
            q.t_end_s
        );
        assert_eq!((&p.run_id, p.point), (&q.run_id, q.point));
        for (x, y, what) in [
            (p.cd, q.cd, "cd"),
            (p.re_eff, q.re_eff, "re_eff"),
            (p.q_pa, q.q_pa, "q_pa"),
            (p.cx, q.cx, "cx"),
            (p.cz, q.cz, "cz"),
            (p.u_cd, q.u_cd, "u_cd"),
        ] {
            assert!(
                rel(x, y) < 1e-9 || (x - y).abs() < 1e-12,
                "{} point {}: {what} {x} vs {y}",
                p.run_id,
                p.point
            );
        }
    }
    for (x, y) in ra.runs.iter().zip(&rb.runs) {
        assert_eq!(
            (x.loadcell.samples, x.tunnel.samples, x.loadcell.bins.len()),
            (y.loadcell.samples, y.tunnel.samples, y.loadcell.bins.len()),
            "{}",
            x.meta.run_id
        );
    }
    check_against_truth(&rb, &specs, 0.01);
    println!("recorded in {t_rec:.1} s, replayed in {t_replay:.1} s");
}

/// `N` of a `gap` event's "…: N samples lost (seq …)".
fn gap_samples(e: &EventRow) -> u64 {
    let n = e.detail.split_once(": ").and_then(|(_, r)| r.split_once(" samples lost")).map(|(n, _)| n);
    n.and_then(|n| n.parse().ok()).unwrap_or_else(|| panic!("gap event without a count: {e:?}"))
}

#[test]
fn injected_faults_are_named_in_the_events_and_the_results_still_hold() {
    let t0 = Instant::now();
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("faults");
    // ×10 and 0.5 % of frames each way: about 10 gap events a second, under the
    // daemon's 20 listed per kind per second, so every gap is listed one by one.
    let faulty = Faults { drop_rate: 0.005, corrupt_rate: 0.005, ..Faults::none() };
    let specs = [
        Spec { speed: 10.0, ..Spec::new("sting-a0", "sting", 0.0, 0.0, None, 31) },
        Spec {
            speed: 10.0,
            loadcell_faults: faulty,
            tunnel_faults: Faults { corrupt_rate: 0.0005, ..Faults::none() },
            ..Spec::new("sphere-a0", "sphere", 0.0, 0.0, Some("sting-a0"), 32)
        },
    ];
    let rec = record_all(&dir, &specs);
    let (rig, c) = (&rec[1].rig, &rec[1].summary.recorder);
    println!("rig injected: {rig:?}");
    println!("daemon: loadcell {:?}\n        tunnel {:?}", c.loadcell, c.tunnel);
    assert!(rig.loadcell.units_dropped > 10 && rig.loadcell.units_corrupted > 10, "{rig:?}");
    assert!(rig.tunnel.units_corrupted > 10, "{rig:?}");
    assert_eq!(c.loadcell.overrun + c.tunnel.overrun, 0, "the daemon kept up: only the rig lost samples");

    let (events, _) = read_events(&dir.join("sphere-a0").join("events.csv")).unwrap();
    let of = |kind: &str, stream: &str| -> Vec<&EventRow> {
        events.iter().filter(|e| e.kind == kind && e.detail.starts_with(&format!("{stream}:"))).collect()
    };
    // Beyond 20 events of a kind a second the daemon lists a summary with the
    // number not listed (a burst when the test machine is loaded); at these rates
    // that is rare, and the counts are then checked as a sum.
    let suppressed = |kind: &str, stream: &str| -> u64 {
        let tail = format!(" more `{kind}` events in the last second not listed one by one");
        events
            .iter()
            .filter(|e| {
                e.kind == kind && e.detail.starts_with(&format!("{stream}: ")) && e.detail.contains(&tail)
            })
            .map(|e| e.detail[stream.len() + 2..].split(' ').next().unwrap().parse::<u64>().unwrap())
            .sum()
    };
    let listed = |kind: &str, stream: &str| -> Vec<&EventRow> {
        of(kind, stream).into_iter().filter(|e| !e.detail.contains("not listed one by one")).collect()
    };
    let (lc_gaps, tun_gaps) = (listed("gap", "loadcell"), listed("gap", "tunnel"));
    let lc_lost: u64 = lc_gaps.iter().map(|e| gap_samples(e)).sum();
    let tun_lost: u64 = tun_gaps.iter().map(|e| gap_samples(e)).sum();
    let (crc, bad) = (listed("crc", "loadcell"), listed("bad_line", "tunnel"));
    println!(
        "events: {} load-cell gaps ({lc_lost} samples), {} crc; {} tunnel gaps ({tun_lost} samples), {} bad lines",
        lc_gaps.len(),
        crc.len(),
        tun_gaps.len(),
        bad.len()
    );
    // The events, the daemon's counters and the rig agree.
    assert_eq!(crc.len() as u64 + suppressed("crc", "loadcell"), c.loadcell.crc_errors);
    assert_eq!(bad.len() as u64 + suppressed("bad_line", "tunnel"), c.tunnel.bad_lines);
    for (sum, stream, counted) in
        [(lc_lost, "loadcell", c.loadcell.lost), (tun_lost, "tunnel", c.tunnel.lost)]
    {
        if suppressed("gap", stream) == 0 {
            assert_eq!(sum, counted, "{stream}: the gap events add up to the samples lost");
        } else {
            println!("{stream}: {} gap events summarised", suppressed("gap", stream));
            assert!(sum < counted);
        }
    }
    assert!(bad.iter().all(|e| e.detail.contains("checksum mismatch")), "{bad:#?}");
    let (lc_lost, tun_lost) = (c.loadcell.lost, c.tunnel.lost);
    // A lost frame is 100 samples, dropped or failing its CRC; a bad tunnel line is one sample.
    assert_eq!(lc_lost % 100, 0);
    let (frames_lost, crc_n) = (lc_lost / 100, c.loadcell.crc_errors);
    assert!(frames_lost >= crc_n, "each bad frame is also a gap");
    assert_eq!(tun_lost, c.tunnel.bad_lines, "each bad tunnel line is a one-sample gap");
    // The daemon stops 2 device s before the rig, so the rig may have injected
    // a few faults it never saw (0.01 × 100 frames/s × 2 s ≈ 2 frames; allow 8).
    let drops_seen = frames_lost - crc_n;
    assert!(drops_seen <= rig.loadcell.units_dropped && rig.loadcell.units_dropped - drops_seen <= 8);
    assert!(crc_n <= rig.loadcell.units_corrupted && rig.loadcell.units_corrupted - crc_n <= 8);
    assert!(
        c.tunnel.bad_lines <= rig.tunnel.units_corrupted
            && rig.tunnel.units_corrupted - c.tunnel.bad_lines <= 8
    );
    assert_eq!(rig.loadcell.samples_dropped, 100 * rig.loadcell.units_dropped);

    let res = reduce_campaign(&dir, &ReduceOptions::default()).unwrap();
    println!("warnings: {:#?}", res.warnings);
    let lost_warning = format!("{} load-cell samples lost in ", c.loadcell.lost);
    assert!(
        res.warnings
            .iter()
            .map(ToString::to_string)
            .any(|w| w.contains("sphere-a0") && w.contains(&lost_warning)),
        "reduce names the lost samples: {:#?}",
        res.warnings
    );
    let tun_warning = format!("{} tunnel samples lost in ", c.tunnel.lost);
    assert!(
        res.warnings
            .iter()
            .map(ToString::to_string)
            .any(|w| w.contains("sphere-a0") && w.contains(&tun_warning))
    );
    assert_eq!(points_of(&res, "sphere-a0").len(), 3, "{:#?}", res.warnings);
    // The recorder's final counters reach the run inventory (run.toml [recorded]).
    let inv = &res.runs.iter().find(|r| r.meta.run_id == "sphere-a0").unwrap().inventory;
    assert!(inv.recorder_counts);
    assert_eq!(inv.crc_errors, c.loadcell.crc_errors);
    assert_eq!(
        inv.bad_lines,
        c.loadcell.crc_errors + c.loadcell.bad_records + c.tunnel.bad_lines + c.loadcell.bad_lines
    );
    let w = check_against_truth(&res, &specs, 0.01);
    println!("worst: {w:?}; {:.1} s", t0.elapsed().as_secs_f64());
}
