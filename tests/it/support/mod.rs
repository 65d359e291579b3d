//! Test support: a physics-based synthetic wind-tunnel campaign with known truth.
//!
//! The synthesiser is written from the physics, not from the reduction
//! code: a first-order tunnel stepping q through set-points with 1 %
//! turbulence (AR(1), 20 ms), ideal-gas density with a slow temperature
//! drift, a model with coefficients that are functions of Re_eff, the
//! sting's own drag, forces rotated into the load-cell frame by the mount's
//! α and β, electronic noise, vortex shedding at St = 0.2, 60 Hz mains hum,
//! linear thermal drift of the zero, quantisation to the Gamma's resolution,
//! and optionally a gap of lost samples. Each set-point's truth is returned.

#![allow(dead_code)]

pub mod acquire;
pub mod cli;
pub mod daqmx;
pub mod live;
pub mod styles;
pub mod tdms;

use std::path::{Path, PathBuf};
use wtdaq::record::EventKind;

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;
use wtdaq::record::{
    LoadcellSample, LoadcellUnits, RunKind, RunMeta, RunWriter, TunnelSample, WriterOptions,
};

/// Ground truth of a model: coefficients as functions of Re_eff.
#[derive(Clone, Copy)]
pub struct Truth {
    pub cd: fn(f64) -> f64,
    pub cx: f64,
    pub cz: f64,
}

pub const SPHERE: Truth =
    Truth { cd: wtdaq::correlations::sphere_cd_clift_grace_weber_1978, cx: 0.004, cz: -0.03 };
pub const BOX_KITE: Truth = Truth { cd: box_kite_cd, cx: -0.02, cz: 0.05 };

/// A Box-Kite-like CD falling slightly with Re.
pub fn box_kite_cd(re_eff: f64) -> f64 {
    1.25 - 0.04 * (re_eff / 1e5).ln()
}

/// The sting's drag area (CD·S) along the flow and its lift area, m².
pub const STING_CDS_M2: f64 = 6.0e-4;
pub const STING_CZS_M2: f64 = -1.0e-4;

pub const TF: f64 = 1.2515;
const P_PA: f64 = 101_325.0;
const R_AIR: f64 = 287.052_87;

/// What to synthesise.
#[derive(Clone)]
pub struct RunSpec {
    pub run_id: String,
    pub kind: RunKind,
    pub model: String,
    pub truth: Option<Truth>,
    pub d_m: f64,
    pub alpha_deg: f64,
    pub beta_deg: f64,
    pub tare_run: Option<String>,
    pub setpoints_pa: Vec<f64>,
    pub hold_s: f64,
    pub transition_s: f64,
    pub wind_off_s: f64,
    pub closing_wind_off: bool,
    pub loadcell_hz: f64,
    pub tunnel_hz: f64,
    /// Zero drift of Fy_B over the whole run, N (linear in time).
    pub drift_fy_n: f64,
    /// (time, samples) of a gap in the load-cell stream.
    pub gap: Option<(f64, u64)>,
    pub seed: u64,
    pub notes: Option<String>,
}

impl RunSpec {
    pub fn new(run_id: &str, kind: RunKind, model: &str, truth: Option<Truth>) -> RunSpec {
        RunSpec {
            run_id: run_id.into(),
            kind,
            model: model.into(),
            truth,
            d_m: 0.08,
            alpha_deg: 0.0,
            beta_deg: 0.0,
            tare_run: None,
            setpoints_pa: vec![80.0, 250.0, 600.0],
            hold_s: 12.0,
            transition_s: 6.0,
            wind_off_s: 12.0,
            closing_wind_off: true,
            loadcell_hz: 10_000.0,
            tunnel_hz: 1_000.0,
            drift_fy_n: 0.08,
            gap: None,
            seed: 1,
            notes: None,
        }
    }

    /// Total duration, s.
    pub fn duration_s(&self) -> f64 {
        let n = self.setpoints_pa.len() as f64;
        self.wind_off_s
            + n * (self.transition_s + self.hold_s)
            + if self.closing_wind_off { self.transition_s + self.wind_off_s } else { 0.0 }
    }

    /// The set-point q at time t, Pa (0 in the wind-off windows).
    fn target(&self, t: f64) -> f64 {
        let step = self.transition_s + self.hold_s;
        if t < self.wind_off_s {
            return 0.0;
        }
        let k = ((t - self.wind_off_s) / step) as usize;
        self.setpoints_pa.get(k).copied().unwrap_or(0.0)
    }

    fn temperature_k(&self, t: f64) -> f64 {
        293.15 + 0.8 * t / self.duration_s()
    }
}

/// The truth at one set-point (middle of its hold).
#[derive(Debug, Clone, Copy)]
pub struct PointTruth {
    pub q_pa: f64,
    pub re_eff: f64,
    pub cd: f64,
    pub cx: f64,
    pub cz: f64,
}

fn sutherland(t_k: f64) -> f64 {
    1.458e-6 * t_k.powf(1.5) / (t_k + 110.4)
}

/// Direction cosines ᴮC_O = R_Z(β) R_X(α), written out (thesis eq. 3.9).
fn body_from_tunnel(a_deg: f64, b_deg: f64) -> [[f64; 3]; 3] {
    let (sa, ca) = a_deg.to_radians().sin_cos();
    let (sb, cb) = b_deg.to_radians().sin_cos();
    [[cb, sb * ca, sb * sa], [-sb, cb * ca, cb * sa], [0.0, -sa, ca]]
}

/// Write a run into `campaign/<run_id>/` and return its set-points' truth.
pub fn write_run(campaign: &Path, spec: &RunSpec) -> Vec<PointTruth> {
    let dir = campaign.join(&spec.run_id);
    let mut meta = RunMeta::new(spec.run_id.parse().unwrap(), spec.kind, &spec.model);
    meta.diameter_m = (spec.kind == RunKind::Model).then_some(spec.d_m);
    meta.alpha_deg = spec.alpha_deg;
    meta.beta_deg = spec.beta_deg;
    meta.tare_run = spec.tare_run.clone();
    meta.loadcell_rate_hz = spec.loadcell_hz;
    meta.tunnel_rate_hz = spec.tunnel_hz;
    meta.started_at = "2019-03-14T10:00:00Z".into();
    meta.notes = spec.notes.clone();
    let mut w = RunWriter::create(
        &dir,
        &meta,
        WriterOptions { units: LoadcellUnits::Imperial, ..Default::default() },
    )
    .expect("create run");
    let mut rng = StdRng::seed_from_u64(spec.seed);
    let dt = 1.0 / spec.loadcell_hz;
    let n = (spec.duration_s() * spec.loadcell_hz) as u64;
    let tn_every = (spec.loadcell_hz / spec.tunnel_hz).round() as u64;
    let tau_q = 1.2; // tunnel response, s
    let tau_turb = 0.02;
    let phi_turb = (-dt / tau_turb).exp();
    let phi_el = (-dt / 0.001f64).exp();
    let area = std::f64::consts::PI * spec.d_m * spec.d_m / 4.0;
    let cbo = body_from_tunnel(spec.alpha_deg, spec.beta_deg);
    let res = [0.025, 0.025, 0.05, 0.00125, 0.00125, 0.00125];
    let mut q = 0.0f64;
    let mut turb = 0.0f64;
    let mut el = [0.0f64; 6];
    let mut phase = 0.0f64;
    let gap = spec.gap.map(|(t, k)| ((t * spec.loadcell_hz) as u64, k));
    for i in 0..n {
        let t = i as f64 * dt;
        q += (spec.target(t) - q) * (dt / tau_q);
        turb = phi_turb * turb
            + (1.0 - phi_turb * phi_turb).sqrt() * 0.01 * rng.sample::<f64, _>(StandardNormal);
        let q_inst = (q * (1.0 + turb)).max(0.0);
        let t_k = spec.temperature_k(t);
        let rho = P_PA / (R_AIR * t_k);
        let v = (2.0 * q_inst / rho).sqrt();
        let mu = sutherland(t_k);
        let re_eff = TF * rho * v * spec.d_m / mu;
        // Tunnel-frame loads: model + sting.
        let mut f_o = [0.0, STING_CDS_M2 * q_inst, STING_CZS_M2 * q_inst];
        if let Some(tr) = spec.truth
            && q_inst > 0.0
        {
            let cd = (tr.cd)(re_eff.max(1.0));
            f_o[0] += tr.cx * q_inst * area;
            f_o[1] += cd * q_inst * area;
            f_o[2] += tr.cz * q_inst * area;
        }
        let mut f_b = [0.0; 3];
        for r in 0..3 {
            f_b[r] = (0..3).map(|c| cbo[r][c] * f_o[c]).sum();
        }
        // Moments about the cell: the model 0.15 m upstream along the sting (body y).
        let arm = [0.0, -0.15, 0.0];
        let t_b = [
            arm[1] * f_b[2] - arm[2] * f_b[1],
            arm[2] * f_b[0] - arm[0] * f_b[2],
            arm[0] * f_b[1] - arm[1] * f_b[0],
        ];
        // Vortex shedding (St 0.2) across the flow, mains hum, electronic noise, drift.
        phase += 2.0 * std::f64::consts::PI * 0.2 * v / spec.d_m * dt;
        let shed = 0.03 * f_o[1].abs() * phase.sin();
        let hum = 0.004 * (2.0 * std::f64::consts::PI * 60.0 * t).sin();
        let drift = spec.drift_fy_n * t / spec.duration_s();
        let mut ft = [f_b[0] + shed, f_b[1], f_b[2] + 0.5 * shed, t_b[0], t_b[1], t_b[2]];
        for c in 0..6 {
            // Electronic noise about the size of the resolution, as on a real Gamma.
            let sigma = 0.6 * res[c];
            el[c] = phi_el * el[c]
                + (1.0 - phi_el * phi_el).sqrt() * sigma * rng.sample::<f64, _>(StandardNormal);
            ft[c] += el[c] + if c < 3 { hum } else { 0.0 };
        }
        ft[1] += drift;
        ft[0] += 0.3 * drift;
        let ft = std::array::from_fn(|c| (ft[c] / res[c]).round() * res[c]);
        let lost = gap.is_some_and(|(g0, k)| i >= g0 && i < g0 + k);
        if !lost {
            w.loadcell(&LoadcellSample { t_s: t, seq: i, ft, status: None, gauges_v: None }).expect("write");
        }
        if i % tn_every == 0 {
            let q_meas = q_inst * (1.0 + 0.002 * rng.sample::<f64, _>(StandardNormal));
            w.tunnel(&TunnelSample {
                t_s: t,
                seq: Some(i / tn_every),
                q_pa: q_meas,
                t_k,
                rho_kgm3: rho,
                v_ms: v,
            })
            .expect("write");
        }
    }
    w.event(0.0, &EventKind::Start, "synthetic run").unwrap();
    w.event(spec.duration_s(), &EventKind::Stop, "").unwrap();
    w.finish().unwrap();

    // Truth at each set-point: steady q, conditions in the middle of the hold.
    spec.setpoints_pa
        .iter()
        .enumerate()
        .map(|(k, &qs)| {
            let t = spec.wind_off_s
                + k as f64 * (spec.transition_s + spec.hold_s)
                + spec.transition_s
                + spec.hold_s / 2.0;
            let t_k = spec.temperature_k(t);
            let rho = P_PA / (R_AIR * t_k);
            let v = (2.0 * qs / rho).sqrt();
            let re_eff = TF * rho * v * spec.d_m / sutherland(t_k);
            let (cd, cx, cz) = spec.truth.map_or((0.0, 0.0, 0.0), |tr| ((tr.cd)(re_eff), tr.cx, tr.cz));
            PointTruth { q_pa: qs, re_eff, cd, cx, cz }
        })
        .collect()
}

/// The closed-loop campaign: a tare and a model at two attitudes.
/// Returns (run_id, truths) of the model runs.
pub fn standard_campaign(dir: &Path) -> Vec<(String, Vec<PointTruth>)> {
    let mut specs = Vec::new();
    let mut tare0 = RunSpec::new("sting-a0", RunKind::Tare, "sting", None);
    tare0.setpoints_pa = vec![40.0, 80.0, 250.0, 600.0];
    tare0.seed = 11;
    let mut sphere = RunSpec::new("sphere-a0", RunKind::Model, "sphere", Some(SPHERE));
    sphere.setpoints_pa = vec![40.0, 80.0, 250.0, 600.0];
    sphere.tare_run = Some("sting-a0".into());
    sphere.gap = Some((12.0 + 2.0 * 18.0 + 10.0, 500));
    sphere.seed = 12;
    sphere.notes = Some("validation sphere <script>alert(1)</script> & co".into());
    let mut tare1 = RunSpec::new("sting-a10b5", RunKind::Tare, "sting", None);
    tare1.alpha_deg = 10.0;
    tare1.beta_deg = 5.0;
    tare1.seed = 13;
    let mut kite = RunSpec::new("boxkite-a10b5", RunKind::Model, "box-kite", Some(BOX_KITE));
    kite.alpha_deg = 10.0;
    kite.beta_deg = 5.0;
    kite.tare_run = Some("sting-a10b5".into());
    kite.seed = 14;
    kite.drift_fy_n = -0.12;
    specs.extend([tare0, sphere, tare1, kite]);
    let out: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> =
            specs.iter().map(|sp| s.spawn(move || (sp.clone(), write_run(dir, sp)))).collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    out.into_iter().filter(|(s, _)| s.kind == RunKind::Model).map(|(s, t)| (s.run_id, t)).collect()
}

/// A small campaign: a tare `sting` (seed `tare_seed`) and the model run
/// `model` tared by it, both with the load cell at `loadcell_hz` (low, to
/// stay fast). Returns the model's set-points' truth.
pub fn tare_and_model(dir: &Path, loadcell_hz: f64, tare_seed: u64, mut model: RunSpec) -> Vec<PointTruth> {
    let mut tare = RunSpec::new("sting", RunKind::Tare, "sting", None);
    tare.loadcell_hz = loadcell_hz;
    tare.seed = tare_seed;
    write_run(dir, &tare);
    model.loadcell_hz = loadcell_hz;
    model.tare_run = Some("sting".into());
    write_run(dir, &model)
}

/// A one-set-point sphere run `src` of 6 s at 1 kHz in `campaign`: the
/// smallest recorded run, for replaying or refusing. Returns its folder.
pub fn tiny_run(campaign: &Path) -> PathBuf {
    let mut s = RunSpec::new("src", RunKind::Model, "sphere", Some(SPHERE));
    s.loadcell_hz = 1000.0;
    s.tunnel_hz = 100.0;
    s.setpoints_pa = vec![250.0];
    s.hold_s = 2.0;
    s.wind_off_s = 1.0;
    s.transition_s = 1.0;
    write_run(campaign, &s);
    campaign.join("src")
}

/// Write a `wtdaq-schedule/1` file: 11 s wind-off, 4 s transitions, and the
/// set-points as (q Pa, hold s).
pub fn write_schedule(path: &Path, setpoints: &[(f64, f64)]) {
    let mut s = String::from("format = \"wtdaq-schedule/1\"\nwind_off_s = 11.0\ntransition_s = 4.0\n");
    for (q, hold) in setpoints {
        s.push_str(&format!("[[setpoint]]\nq_pa = {q}\nhold_s = {hold}\n"));
    }
    std::fs::write(path, s).unwrap();
}

/// A fresh temporary campaign folder named `name`.
/// A small sting tare and a sphere model run (500 Hz / 50 Hz, seeds `seeds`)
/// written into `dir`; the sphere's truth.
pub fn small_sting_and_sphere(dir: &Path, seeds: (u64, u64)) -> Vec<PointTruth> {
    let mut tare = RunSpec::new("sting-a0", wtdaq::record::RunKind::Tare, "sting", None);
    tare.loadcell_hz = 500.0;
    tare.tunnel_hz = 50.0;
    tare.seed = seeds.0;
    let mut sphere = RunSpec::new("sphere-a0", wtdaq::record::RunKind::Model, "sphere", Some(SPHERE));
    sphere.loadcell_hz = 500.0;
    sphere.tunnel_hz = 50.0;
    sphere.tare_run = Some("sting-a0".into());
    sphere.seed = seeds.1;
    write_run(dir, &tare);
    write_run(dir, &sphere)
}

pub fn campaign_dir(name: &str) -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join(name);
    std::fs::create_dir_all(&dir).unwrap();
    (tmp, dir)
}
