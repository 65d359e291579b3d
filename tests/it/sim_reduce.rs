//! The simulator's samples through the real reduction: a small campaign of
//! virtual runs written with `RunWriter` (no sockets, no daemon: the Net F/T
//! path, F/T biased at wind-off) and reduced by `wtdaq::reduce`, compared
//! with `wtdaq::sim::truth`. Ignored by default (≈ 30 s in the test profile):
//! `cargo test --test it sim_reduce:: -- --ignored --nocapture`. The moment test
//! is short (three set-points) and runs by default.

use std::path::Path;

use wtdaq::record::{
    LoadcellSample, LoadcellUnits, RunKind, RunMeta, RunWriter, TunnelSample, WriterOptions,
};
use wtdaq::sim::LOADCELL_RATE_HZ;
use wtdaq::sim::generators::Rng;
use wtdaq::sim::generators::{LoadcellGen, LoadcellModel};
use wtdaq::sim::generators::{TunnelNoise, report};
use wtdaq::sim::truth;
use wtdaq::sim::{AirModel, SimSchedule, TUNNEL_RATE_HZ, TunnelModel};

/// One virtual run: what is on the sting, where, and the seed.
struct Spec<'a> {
    id: &'a str,
    kind: RunKind,
    model: &'a str,
    d_m: f64,
    alpha_deg: f64,
    beta_deg: f64,
    tare: Option<&'a str>,
    seed: u64,
    /// run.toml `moment_centre_m` (None: key absent, default 0).
    moment_centre_m: Option<f64>,
}

fn write_run(dir: &Path, s: &Spec, sched: &SimSchedule) {
    let mut meta = RunMeta::new(s.id.parse().unwrap(), s.kind, s.model);
    meta.diameter_m = (s.kind == RunKind::Model).then_some(s.d_m);
    meta.alpha_deg = s.alpha_deg;
    meta.beta_deg = s.beta_deg;
    meta.tare_run = s.tare.map(String::from);
    meta.loadcell_rate_hz = LOADCELL_RATE_HZ;
    meta.tunnel_rate_hz = TUNNEL_RATE_HZ;
    meta.started_at = "2026-12-13T00:00:00Z".into();
    if let Some(h) = s.moment_centre_m {
        meta.extra.insert("moment_centre_m".into(), toml::Value::Float(h));
    }
    let opts = WriterOptions { units: LoadcellUnits::Si, ..Default::default() };
    let mut w = RunWriter::create(&dir.join(s.id), &meta, opts).unwrap();
    let tm = TunnelModel::new(sched, AirModel::default(), 0.004, s.seed);
    let lc = LoadcellModel::new(s.model, s.d_m, s.alpha_deg, s.beta_deg, 1.2515, s.seed);
    let mut g = LoadcellGen::new(lc, tm.clone(), s.seed);
    let mut rng = Rng::new(s.seed);
    // The sensor's software bias at wind-off (Net F/T 0x0042: a 100-sample mean).
    let mut bias = [0.0; 6];
    for k in 0..100 {
        let o = g.sample(k);
        for i in 0..6 {
            bias[i] += o.gauges_v[i] / 100.0;
        }
    }
    g.set_bias(&bias);
    let per_tunnel = (LOADCELL_RATE_HZ / TUNNEL_RATE_HZ) as u64;
    for seq in 0..(tm.duration_s() * LOADCELL_RATE_HZ) as u64 {
        let t = seq as f64 / LOADCELL_RATE_HZ;
        let o = g.sample(seq);
        let ft = g.reported_ft(&o.gauges_v);
        w.loadcell(&LoadcellSample { t_s: t, seq, ft, status: None, gauges_v: None }).unwrap();
        if seq % per_tunnel == 0 {
            let c = report(&tm.state(t), AirModel::default().p_pa, &TunnelNoise::default(), &mut rng);
            let t_k = wtdaq::units::degc_to_k(c.t_c);
            let seq_t = Some(seq / per_tunnel);
            w.tunnel(&TunnelSample {
                t_s: t,
                seq: seq_t,
                q_pa: c.q_pa,
                t_k,
                rho_kgm3: c.rho_kgm3,
                v_ms: c.v_ms,
            })
            .unwrap();
        }
    }
    w.finish().unwrap();
}

#[test]
#[ignore = "slow (≈ 30 s): the simulator through the reduction"]
fn reduction_of_simulated_runs_recovers_the_truth() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("sim-campaign");
    std::fs::create_dir_all(&dir).unwrap();
    let full = SimSchedule::default_thesis();
    let sched = SimSchedule {
        wind_off_s: 12.0,
        transition_s: 4.0,
        setpoints: full.setpoints.iter().map(|&(q, _)| (q, 12.0)).collect(),
    };
    let specs = [
        Spec {
            id: "sting-a0",
            kind: RunKind::Tare,
            model: "sting",
            d_m: 0.0127,
            alpha_deg: 0.0,
            beta_deg: 0.0,
            tare: None,
            seed: 1,
            moment_centre_m: None,
        },
        Spec {
            id: "sphere-a0",
            kind: RunKind::Model,
            model: "sphere",
            d_m: 0.08,
            alpha_deg: 0.0,
            beta_deg: 0.0,
            tare: Some("sting-a0"),
            seed: 2,
            moment_centre_m: None,
        },
        Spec {
            id: "sting-a20b10",
            kind: RunKind::Tare,
            model: "sting",
            d_m: 0.0127,
            alpha_deg: 20.0,
            beta_deg: 10.0,
            tare: None,
            seed: 3,
            moment_centre_m: None,
        },
        Spec {
            id: "ted2-a20b10",
            kind: RunKind::Model,
            model: "ted2",
            d_m: 0.08,
            alpha_deg: 20.0,
            beta_deg: 10.0,
            tare: Some("sting-a20b10"),
            seed: 4,
            moment_centre_m: None,
        },
    ];
    std::thread::scope(|sc| {
        for s in &specs {
            let (dir, sched) = (&dir, &sched);
            sc.spawn(move || write_run(dir, s, sched));
        }
    });
    let res = wtdaq::reduce::reduce_campaign(&dir, &Default::default()).unwrap();
    assert_eq!(res.points.len(), 16, "eight points from each model run: {:?}", res.warnings);
    for p in &res.points {
        let t = truth::coefficients(&p.model, p.re_eff).unwrap();
        println!(
            "{} q {:6.1} re_eff {:.0} cd {:.4} truth {:.4} ({:+.3} %) cx {:+.4}/{:+.4} cz {:+.4}/{:+.4}",
            p.run_id,
            p.q_pa,
            p.re_eff,
            p.cd,
            t[1],
            100.0 * (p.cd / t[1] - 1.0),
            p.cx,
            t[0],
            p.cz,
            t[2]
        );
        assert!((p.cd / t[1] - 1.0).abs() < 0.005, "{} q {}: cd {} vs {}", p.run_id, p.q_pa, p.cd, t[1]);
        assert!(
            (p.cx - t[0]).abs() < 0.003 && (p.cz - t[2]).abs() < 0.003,
            "{} q {}: {p:?}",
            p.run_id,
            p.q_pa
        );
        assert!(p.drift_corrected);
        // Re_eff against the rig's own flow over the point's window.
        let seed = specs.iter().find(|s| s.id == p.run_id).unwrap().seed;
        let tm = TunnelModel::new(&sched, AirModel::default(), 0.004, seed);
        let n = 1000;
        let re: f64 = (0..n)
            .map(|k| tm.state(p.t_start_s + (p.t_end_s - p.t_start_s) * (k as f64 + 0.5) / n as f64))
            .map(|st| wtdaq::sim::re_eff(&st, 0.08, 1.2515) / n as f64)
            .sum();
        assert!(
            (p.re_eff / re - 1.0).abs() < 0.005,
            "{} q {}: re_eff {} vs {re}",
            p.run_id,
            p.q_pa,
            p.re_eff
        );
    }
}

/// Height of a model's centre above the load cell's origin in the simulator, m.
fn arm_m(d_m: f64) -> f64 {
    truth::STING_LENGTH_M + d_m / 2.0
}

#[test]
fn moment_coefficients_recover_the_simulated_couple() {
    // A short campaign (three set-points held 9 s): a pitched and yawed
    // sting and TED II, whose moment centre is set at the model's centre in
    // run.toml, so the reduction must transfer the moments up the sting
    // (M - r x F) and rotate them to the tunnel frame to find the truth.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("moments");
    std::fs::create_dir_all(&dir).unwrap();
    let full = SimSchedule::default_thesis();
    let n = full.setpoints.len();
    let sched = SimSchedule {
        wind_off_s: 6.0,
        transition_s: 3.0,
        setpoints: [1, n / 2, n - 1].iter().map(|&i| (full.setpoints[i].0, 9.0)).collect(),
    };
    let d = 0.08;
    let specs = [
        Spec {
            id: "sting-a20b10",
            kind: RunKind::Tare,
            model: "sting",
            d_m: 0.0127,
            alpha_deg: 20.0,
            beta_deg: 10.0,
            tare: None,
            seed: 11,
            moment_centre_m: None,
        },
        Spec {
            id: "ted2-a20b10",
            kind: RunKind::Model,
            model: "ted2",
            d_m: d,
            alpha_deg: 20.0,
            beta_deg: 10.0,
            tare: Some("sting-a20b10"),
            seed: 12,
            moment_centre_m: Some(arm_m(d)),
        },
    ];
    std::thread::scope(|sc| {
        for s in &specs {
            let (dir, sched) = (&dir, &sched);
            sc.spawn(move || write_run(dir, s, sched));
        }
    });
    let res = wtdaq::reduce::reduce_campaign(&dir, &Default::default()).unwrap();
    assert_eq!(res.points.len(), 3, "{:?}", res.warnings);
    let cm_true = truth::moment_coefficients("ted2").unwrap();
    for p in &res.points {
        let cm = [p.cmx, p.cmy, p.cmz];
        let u = [p.u_cmx, p.u_cmy, p.u_cmz];
        println!("q {:6.1} cm {cm:?} ± {u:?} truth {cm_true:?}", p.q_pa);
        assert_eq!(p.moment_centre_m, arm_m(d));
        for i in 0..3 {
            assert!(
                (cm[i] - cm_true[i]).abs() < 0.002_f64.max(u[i]),
                "q {}: cm[{i}] {} vs truth {} (U {})",
                p.q_pa,
                cm[i],
                cm_true[i],
                u[i]
            );
            assert!(u[i] > 0.0 && u[i] < 0.01, "U(cm[{i}]) = {}", u[i]);
        }
    }
    // The same runs with the moment centre at the balance's origin (run.toml
    // key removed): the moment now also holds the model force's arm,
    // r x C_F / d with r = (0, 0, arm) rotated to the tunnel frame.
    let toml_path = dir.join("ted2-a20b10").join("run.toml");
    let text = std::fs::read_to_string(&toml_path).unwrap();
    let kept: Vec<&str> = text.lines().filter(|l| !l.starts_with("moment_centre_m")).collect();
    std::fs::write(&toml_path, kept.join("\n") + "\n").unwrap();
    let res0 = wtdaq::reduce::reduce_campaign(&dir, &Default::default()).unwrap();
    for p in &res0.points {
        assert_eq!(p.moment_centre_m, 0.0);
        let c = truth::coefficients("ted2", p.re_eff).unwrap();
        let r = wtdaq::frames::to_tunnel([0.0, 0.0, arm_m(d)], 20.0, 10.0);
        let rxc = [r[1] * c[2] - r[2] * c[1], r[2] * c[0] - r[0] * c[2], r[0] * c[1] - r[1] * c[0]];
        for i in 0..3 {
            let expect = cm_true[i] + rxc[i] / d;
            assert!(
                (p.cm(i) - expect).abs() < 0.01 * expect.abs().max(0.5),
                "q {}: cm[{i}] about the origin {} vs {expect}",
                p.q_pa,
                p.cm(i)
            );
        }
    }
}
